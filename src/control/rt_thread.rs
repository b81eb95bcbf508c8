//! The dedicated real-time thread that runs [`PathFollower::step`] at 1 kHz.
//!
//! Named `armangle-rt`; where permitted it switches to `SCHED_FIFO`, locks
//! memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`) and pins itself to a CPU,
//! and reports how that went ([`RtSetupReport`]) so the caller can log a
//! clear warning and carry on without. It sleeps with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` to absolute deadlines,
//! measures compute time and period error into fixed-size histograms and
//! counts overruns; after an overrun the next deadline is re-anchored to
//! now + period ([`next_deadline`]), so a slow cycle never causes a burst of
//! catch-up cycles. Inside the loop nothing allocates, locks, logs or
//! publishes: all I/O goes through [`super::handoff`], whose
//! [`Doorbell`] wakes the I/O thread once per cycle (a non-blocking
//! `FUTEX_WAKE`, the loop's one system call besides its sleep and clock reads).

use super::follow::PathFollower;
use super::handoff::{
    channels, CycleRecord, Doorbell, RosSide, RtSide, TimingStats, TimingSummary,
    DEFAULT_RECORD_CAPACITY,
};
use super::{CycleOutput, SafetyParams, TuningParams};
use crate::kinematics::{RobotModel, SweepGrid};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Name of the real-time thread.
pub const THREAD_NAME: &str = "armangle-rt";
/// Rate at which the profile and timing snapshots are published \[Hz\].
pub const SNAPSHOT_RATE_HZ: f64 = 10.0;

/// Monotonic time \[ns\] (`CLOCK_MONOTONIC`), the clock of every `*_ns` stamp
/// in [`super::TargetSample`], [`super::JointSample`] and
/// [`super::CycleInput`]. No alloc, no locks.
#[allow(clippy::unnecessary_cast)] // time_t / c_long are not i64 everywhere
pub fn now_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    (ts.tv_sec as i64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as i64)
}

/// CPU time \[ns\] the calling thread has consumed
/// (`CLOCK_THREAD_CPUTIME_ID`). No alloc, no locks.
#[allow(clippy::unnecessary_cast)] // time_t / c_long are not i64 everywhere
pub fn thread_cpu_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid, writable timespec; the thread CPU clock exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts);
    }
    (ts.tv_sec as i64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as i64)
}

/// Who lost the period slots a cycle skipped: `(platform, own)`.
///
/// A cycle scheduled at `deadline_ns` woke at `wake_ns`, finished at
/// `done_ns` and used `cpu_ns` of CPU time. Slots passed before the wake-up
/// were lost by the platform (the thread was not woken in time). Slots
/// passed during the cycle are its own if its CPU time exceeded a period,
/// else the platform's (it was preempted or its CPU was taken away). After
/// an overrun [`next_deadline`] re-anchors the grid to the cycle's end, so
/// the time to the next deadline exceeds the slots counted here by the
/// overrun's fraction of a period (< 1 period per overrun). Pure.
pub fn lost_slots(
    deadline_ns: i64,
    wake_ns: i64,
    done_ns: i64,
    cpu_ns: i64,
    period_ns: i64,
) -> (u64, u64) {
    let p = period_ns.max(1);
    let late_slots = (wake_ns - deadline_ns).max(0) / p;
    // slots whose start passed while the cycle ran: (deadline + k·p) in
    // (wake, done], beyond those already counted as late
    let total_slots = (done_ns - deadline_ns).max(0) / p;
    let during = (total_slots - late_slots).max(0);
    if cpu_ns >= p {
        (late_slots as u64, during as u64)
    } else {
        ((late_slots + during) as u64, 0)
    }
}

/// `t_ns` [ns] as a `timespec` (seconds and nanoseconds, the latter in
/// 0..1e9 also for negative times). Pure.
pub(crate) fn timespec_from_ns(t_ns: i64) -> libc::timespec {
    libc::timespec {
        tv_sec: t_ns.div_euclid(1_000_000_000) as libc::time_t,
        tv_nsec: t_ns.rem_euclid(1_000_000_000) as libc::c_long,
    }
}

/// Sleeps until the absolute monotonic time `deadline_ns` (retrying on
/// signals). No alloc.
pub fn sleep_until_ns(deadline_ns: i64) {
    let ts = timespec_from_ns(deadline_ns);
    loop {
        // SAFETY: ts is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Sleeps until `spin_ns` before `deadline_ns`, then busy-waits to it;
/// returns the time \[ns\] it went on (never before the deadline). With
/// `spin_ns` 0 it only sleeps. No alloc.
pub fn wait_for_deadline(deadline_ns: i64, spin_ns: i64) -> i64 {
    if spin_ns <= 0 {
        sleep_until_ns(deadline_ns);
        return now_ns();
    }
    sleep_until_ns(deadline_ns.saturating_sub(spin_ns));
    spin_until_ns(deadline_ns)
}

/// Busy-waits until `deadline_ns` and returns the time \[ns\] it went on
/// (at or after the deadline; at once if already past). No alloc.
fn spin_until_ns(deadline_ns: i64) -> i64 {
    loop {
        let t = now_ns();
        if t >= deadline_ns {
            return t;
        }
        core::hint::spin_loop();
    }
}

/// The deadline policy: given the deadline the cycle was scheduled for and
/// the time it finished \[ns\], the next deadline and whether this cycle
/// overran. On time: previous + period (no drift). Overrun (finished at or
/// after previous + period): now + period, skipping the missed slots instead
/// of running them back to back. Pure.
pub fn next_deadline(scheduled_ns: i64, finished_ns: i64, period_ns: i64) -> (i64, bool) {
    let nominal = scheduled_ns.saturating_add(period_ns);
    if finished_ns >= nominal {
        (finished_ns.saturating_add(period_ns), true)
    } else {
        (nominal, false)
    }
}

/// Bins of 1 µs; larger values land in the last bin (the maximum is exact).
const HIST_BINS: usize = 2048;

/// A fixed-size histogram of durations \[ns\] with 1 µs bins. No alloc.
#[derive(Clone, Debug)]
pub struct Histogram {
    bins: [u64; HIST_BINS],
    count: u64,
    max_ns: i64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            bins: [0; HIST_BINS],
            count: 0,
            max_ns: 0,
        }
    }
}

impl Histogram {
    /// Adds one sample \[ns\] (negative values count as their magnitude).
    pub fn record(&mut self, ns: i64) {
        let ns = ns.saturating_abs();
        let bin = ((ns / 1000) as usize).min(HIST_BINS - 1);
        if let Some(b) = self.bins.get_mut(bin) {
            *b += 1;
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// The q-quantile (0..=1) \[ns\], upper edge of its bin, at most the max.
    pub fn quantile_ns(&self, q: f64) -> i64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut acc = 0;
        for (i, b) in self.bins.iter().enumerate() {
            acc += b;
            if acc >= rank {
                return (((i as i64) + 1) * 1000).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// p50, p99, p99.9 and max.
    pub fn summary(&self) -> TimingSummary {
        TimingSummary {
            p50_ns: self.quantile_ns(0.5),
            p99_ns: self.quantile_ns(0.99),
            p99_9_ns: self.quantile_ns(0.999),
            max_ns: self.max_ns,
        }
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.count
    }
}

/// What the real-time thread should try to set up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct RtOptions {
    /// `SCHED_FIFO` priority (1..=99), or `None` to stay `SCHED_OTHER`.
    pub fifo_priority: Option<i32>,
    /// Lock all current and future memory of the process (`mlockall`).
    pub lock_memory: bool,
    /// Pin the thread to this CPU.
    pub cpu: Option<usize>,
    /// Hold a PM QoS request for this CPU wake-up latency \[µs\] while the
    /// loop runs (`/dev/cpu_dma_latency`, as cyclictest does), so idle CPUs
    /// stay in shallow idle states; `None` leaves the system's setting.
    pub cpu_latency_us: Option<i32>,
    /// Wake this long \[ns\] before each deadline and busy-wait to it (0 =
    /// sleep to the deadline): the sleep's wake-up latency, up to this
    /// much, no longer delays the cycle; costs as much CPU time per cycle.
    pub deadline_spin_ns: i64,
    /// Cache warm-up (needs `deadline_spin_ns` > 0): right after waking,
    /// before spinning to the deadline, run the step once on a shadow
    /// controller with the latest inputs, output discarded, so that the
    /// real step finds its code and data in the caches and TLBs, which
    /// sleeping leaves cold on a VM (the host reuses the idle core). Costs
    /// one more step of CPU time per cycle; a warm-up that ends after the
    /// deadline delays that cycle (counted in [`TimingStats::warm_ups_late`]).
    pub cache_warm_up: bool,
    /// Fault injection (tests, `faults.sh`): `(cycle, ns)` makes that cycle
    /// busy-wait `ns` after its step, an overrun on purpose. `None` in
    /// production.
    pub inject_slow_cycle: Option<(u64, i64)>,
}

/// How one real-time setup step went. `Copy`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetupOutcome {
    /// Not asked for.
    NotRequested,
    /// Done.
    Ok,
    /// Refused; the OS error number (`EPERM`: no privilege — run with
    /// CAP_SYS_NICE / CAP_IPC_LOCK or an rtprio/memlock limit).
    Failed(i32),
}

impl SetupOutcome {
    /// True if requested but refused.
    pub fn failed(&self) -> bool {
        matches!(self, SetupOutcome::Failed(_))
    }
}

/// How the real-time setup went, for the caller to log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtSetupReport {
    /// `SCHED_FIFO`.
    pub fifo: SetupOutcome,
    /// `mlockall`.
    pub mlock: SetupOutcome,
    /// CPU affinity.
    pub affinity: SetupOutcome,
    /// The PM QoS CPU latency request.
    pub cpu_latency: SetupOutcome,
}

impl RtSetupReport {
    /// A one-line description of every failed step ("" if none failed), for
    /// a warning log.
    pub fn warning(&self) -> String {
        let mut parts = Vec::new();
        let name = |e: i32| std::io::Error::from_raw_os_error(e).to_string();
        if let SetupOutcome::Failed(e) = self.fifo {
            parts.push(format!(
                "SCHED_FIFO refused ({}): running with normal scheduling",
                name(e)
            ));
        }
        if let SetupOutcome::Failed(e) = self.mlock {
            parts.push(format!("mlockall refused ({}): memory may page", name(e)));
        }
        if let SetupOutcome::Failed(e) = self.affinity {
            parts.push(format!("CPU pinning refused ({})", name(e)));
        }
        if let SetupOutcome::Failed(e) = self.cpu_latency {
            parts.push(format!(
                "/dev/cpu_dma_latency refused ({}): CPUs may enter deep idle states",
                name(e)
            ));
        }
        parts.join("; ")
    }
}

/// Why the real-time thread could not be started.
#[derive(Debug, thiserror::Error)]
pub enum RtSpawnError {
    /// The OS refused to create the thread.
    #[error("cannot spawn the real-time thread: {0}")]
    Spawn(#[from] std::io::Error),
    /// The thread ended before reporting its setup.
    #[error("the real-time thread ended during setup")]
    SetupLost,
}

/// What the real-time thread returns when stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtExit {
    /// Final timing statistics.
    pub timing: TimingStats,
}

/// Everything the ROS side needs to talk to the running real-time thread.
pub struct RtHandles {
    /// The hand-offs (inputs to write, records/profile/timing to read).
    pub io: RosSide,
    /// Set to true to stop the loop (checked once per cycle).
    pub stop: Arc<AtomicBool>,
    /// Rung at the end of every cycle, after its record (and any profile
    /// or timing snapshot) is pushed: the I/O thread waits on it instead
    /// of polling.
    pub doorbell: Arc<Doorbell>,
    /// The thread; joins with the final statistics.
    pub join: JoinHandle<RtExit>,
    /// How the real-time setup went.
    pub setup: RtSetupReport,
}

impl RtHandles {
    /// Requests a stop and joins the thread.
    pub fn stop_and_join(self) -> std::thread::Result<RtExit> {
        self.stop.store(true, Ordering::Relaxed);
        self.join.join()
    }
}

/// Bytes of heap [`tune_malloc`] reserves at start-up.
pub const HEAP_RESERVE_BYTES: usize = 16 << 20;

/// Tunes glibc's malloc for a long-running real-time process (call first in
/// `main`, before any thread starts), following the Linux real-time wiki's
/// pattern for dynamic memory: one heap, reserved and touched up front,
/// never handed back, nothing mmapped per allocation. Returns false where
/// the platform refuses (or is not glibc), harmless either way.
///
/// - One arena, no mmap for large blocks, no trimming: every allocation
///   comes from the one brk heap, which only ever grows.
/// - [`HEAP_RESERVE_BYTES`] of it are allocated, touched and freed here, so
///   the heap starts that large (the node's peak heap in use is about
///   12 MB). With `mlockall` it is all resident and locked from the start;
///   afterwards the DDS threads allocate without page faults, the RSS
///   stays flat unless the heap in use outgrows the reserve, and no munmap
///   sends TLB-shootdown IPIs to the control thread's CPU.
///
/// Without this the RSS creeps up although the heap in use does not grow:
/// the heap's high-water mark follows the peaks of the DDS traffic, under
/// `mlockall` page by page.
pub fn tune_malloc() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only sets allocator parameters; the reserve is a
        // plain malloc/free pair whose pages are written within bounds.
        unsafe {
            let ok = libc::mallopt(libc::M_ARENA_MAX, 1) == 1
                && libc::mallopt(libc::M_MMAP_MAX, 0) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX) == 1;
            if !ok {
                return false;
            }
            let p = libc::malloc(HEAP_RESERVE_BYTES) as *mut u8;
            if p.is_null() {
                return false;
            }
            let mut off = 0;
            while off < HEAP_RESERVE_BYTES {
                core::ptr::write_volatile(p.add(off), 0);
                off += 4096;
            }
            libc::free(p.cast());
            true
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

/// Restricts the calling thread (and the threads it starts afterwards) to
/// the CPUs it may use now, less `cpu`: called by the node's main thread
/// after pinning the control thread to `cpu` and before starting DDS, so
/// the node's own threads do not share that CPU's caches. `NotRequested`
/// (nothing changed) if `cpu` is the only CPU allowed.
pub fn keep_off_cpu(cpu: usize) -> SetupOutcome {
    if cpu >= libc::CPU_SETSIZE as usize {
        return SetupOutcome::Failed(libc::EINVAL);
    }
    // SAFETY: cpu_set_t is plain data; CPU_* are bounds-checked above and
    // the set is passed with its own size.
    unsafe {
        let mut set: libc::cpu_set_t = core::mem::zeroed();
        let size = core::mem::size_of::<libc::cpu_set_t>();
        if libc::sched_getaffinity(0, size, &mut set) != 0 {
            return SetupOutcome::Failed(errno());
        }
        libc::CPU_CLR(cpu, &mut set);
        if libc::CPU_COUNT(&set) == 0 {
            return SetupOutcome::NotRequested;
        }
        if libc::sched_setaffinity(0, size, &set) == 0 {
            SetupOutcome::Ok
        } else {
            SetupOutcome::Failed(errno())
        }
    }
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

/// Opens `/dev/cpu_dma_latency` and writes `us` (binary i32): the kernel
/// keeps the request while the file stays open and drops it on close.
fn request_cpu_latency(us: i32) -> Result<std::fs::File, i32> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/cpu_dma_latency")
        .map_err(|e| e.raw_os_error().unwrap_or(libc::EIO))?;
    f.write_all(&us.to_ne_bytes())
        .map_err(|e| e.raw_os_error().unwrap_or(libc::EIO))?;
    Ok(f)
}

/// Applies `opts` to the calling thread (and, for mlockall and the latency
/// request, to the process); returns the report and the latency request's
/// file, to be held while the loop runs.
fn apply_setup(opts: &RtOptions) -> (RtSetupReport, Option<std::fs::File>) {
    let (cpu_latency, latency_file) = match opts.cpu_latency_us {
        None => (SetupOutcome::NotRequested, None),
        Some(us) => match request_cpu_latency(us) {
            Ok(f) => (SetupOutcome::Ok, Some(f)),
            Err(e) => (SetupOutcome::Failed(e), None),
        },
    };
    let mlock = if opts.lock_memory {
        // SAFETY: plain syscall with constant flags.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            SetupOutcome::Ok
        } else {
            SetupOutcome::Failed(errno())
        }
    } else {
        SetupOutcome::NotRequested
    };
    let affinity = match opts.cpu {
        None => SetupOutcome::NotRequested,
        Some(cpu) if cpu >= libc::CPU_SETSIZE as usize => SetupOutcome::Failed(libc::EINVAL),
        Some(cpu) => {
            // SAFETY: cpu_set_t is plain data; CPU_SET is bounds-checked above.
            unsafe {
                let mut set: libc::cpu_set_t = core::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                if libc::sched_setaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
                    SetupOutcome::Ok
                } else {
                    SetupOutcome::Failed(errno())
                }
            }
        }
    };
    let fifo = match opts.fifo_priority {
        None => SetupOutcome::NotRequested,
        Some(prio) => {
            let param = libc::sched_param {
                sched_priority: prio,
            };
            // SAFETY: valid param for the calling thread.
            let rc = unsafe {
                libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param)
            };
            if rc == 0 {
                SetupOutcome::Ok
            } else {
                SetupOutcome::Failed(rc)
            }
        }
    };
    (
        RtSetupReport {
            fifo,
            mlock,
            affinity,
            cpu_latency,
        },
        latency_file,
    )
}

/// Touches `STACK_PREFAULT_BYTES` of stack so that its pages are resident
/// (and locked, with mlockall) before the loop starts.
const STACK_PREFAULT_BYTES: usize = 256 * 1024;
#[inline(never)]
fn prefault_stack() {
    let buf = [0u8; STACK_PREFAULT_BYTES];
    std::hint::black_box(&buf);
}

/// The loop's persistent state, boxed so the thread's stack stays small.
struct Loop {
    robot: Arc<RobotModel>,
    grid: SweepGrid,
    safety: SafetyParams,
    ctrl: PathFollower,
    out: CycleOutput,
    rt: RtSide,
    compute: Histogram,
    compute_cpu: Histogram,
    period_error: Histogram,
    overruns: u64,
    slots_lost_platform: u64,
    slots_lost_own: u64,
    cycle: u64,
    inject_slow_cycle: Option<(u64, i64)>,
    deadline_spin_ns: i64,
    doorbell: Arc<Doorbell>,
    /// The warm-up's controller and output ([`RtOptions::cache_warm_up`]):
    /// a second instance fed the same inputs, so it runs the same code
    /// paths on the same shared data (robot, grid).
    shadow: Option<Box<(PathFollower, CycleOutput)>>,
    warm_ups: u64,
    warm_ups_late: u64,
}

impl Loop {
    fn timing(&self) -> TimingStats {
        let st = self.ctrl.stats();
        TimingStats {
            cycles: self.cycle,
            overruns: self.overruns,
            dropped_records: self.rt.dropped_records(),
            compute: self.compute.summary(),
            compute_cpu: self.compute_cpu.summary(),
            period_error: self.period_error.summary(),
            slots_lost_platform: self.slots_lost_platform,
            slots_lost_own: self.slots_lost_own,
            clamped_cycles: st.clamped_cycles,
            accel_relaxed_cycles: st.accel_relaxed_cycles,
            following_errors: st.following_errors,
            warm_ups: self.warm_ups,
            warm_ups_late: self.warm_ups_late,
        }
    }

    /// Waits for `deadline_ns` as [`wait_for_deadline`] does, running the
    /// warm-up step (if enabled) between the wake-up and the spin; returns
    /// the time the cycle goes on. No alloc.
    fn wait_and_warm_up(&mut self, deadline_ns: i64) -> i64 {
        let spin_ns = self.deadline_spin_ns;
        let Some(sh) = self.shadow.as_mut().filter(|_| spin_ns > 0) else {
            return wait_for_deadline(deadline_ns, spin_ns);
        };
        sleep_until_ns(deadline_ns.saturating_sub(spin_ns));
        let (input, tuning) = self.rt.read_inputs(now_ns());
        sh.0.step(&self.robot, &self.grid, &tuning, &input, &mut sh.1);
        self.warm_ups += 1;
        if now_ns() > deadline_ns {
            self.warm_ups_late += 1;
        }
        spin_until_ns(deadline_ns)
    }

    fn run(&mut self, stop: &AtomicBool) {
        let period_ns = ((self.safety.cycle_period_s * 1e9).round() as i64).max(1);
        let snapshot_every = ((1.0 / SNAPSHOT_RATE_HZ) / self.safety.cycle_period_s)
            .round()
            .max(1.0) as u64;
        let mut deadline = now_ns().saturating_add(period_ns);
        while !stop.load(Ordering::Relaxed) {
            let wake = self.wait_and_warm_up(deadline);
            let cpu0 = thread_cpu_ns();
            // The compute window starts after the CPU-clock read: that read
            // is a real system call (no vDSO), slow right after the sleep,
            // and it is instrumentation, not the cycle's work.
            let start = now_ns();
            let period_error_ns = wake - deadline;
            let tuning: TuningParams;
            let input;
            (input, tuning) = self.rt.read_inputs(wake);
            self.ctrl
                .step(&self.robot, &self.grid, &tuning, &input, &mut self.out);
            if let Some((c, ns)) = self.inject_slow_cycle {
                if c == self.cycle {
                    while now_ns() < start.saturating_add(ns) {
                        core::hint::spin_loop();
                    }
                }
            }
            let done = now_ns();
            let cpu_ns = thread_cpu_ns() - cpu0;
            let compute_ns = done - start;
            self.compute.record(compute_ns);
            self.compute_cpu.record(cpu_ns);
            self.period_error.record(period_error_ns);
            let (platform, own) = lost_slots(deadline, wake, done, cpu_ns, period_ns);
            self.slots_lost_platform += platform;
            self.slots_lost_own += own;
            let (next, overran) = next_deadline(deadline, done, period_ns);
            if overran {
                self.overruns += 1;
            }
            self.rt.push_record(CycleRecord {
                slots_lost_platform: self.slots_lost_platform,
                slots_lost_own: self.slots_lost_own,
                output: self.out,
                now_ns: wake,
                compute_ns,
                period_error_ns,
                overruns: self.overruns,
                cycle: self.cycle,
                dropped_records: 0,
            });
            if self.cycle.is_multiple_of(snapshot_every) {
                self.rt.publish_profile(
                    &self.grid,
                    self.ctrl.last_sweep(),
                    &self.out,
                    wake,
                    self.cycle,
                );
                let t = self.timing();
                self.rt.publish_timing(t);
            }
            self.cycle += 1;
            deadline = next;
            // after every push: the woken reader finds them all
            self.doorbell.ring();
        }
    }
}

/// Starts the real-time thread running [`PathFollower::step`] every
/// `safety.cycle_period_s` and returns the ROS side's handles once the
/// thread has reported its setup ([`RtHandles::setup`]; a refused step is
/// not an error: the loop runs anyway). Allocates (before the loop only).
pub fn spawn(
    robot: Arc<RobotModel>,
    grid: SweepGrid,
    safety: SafetyParams,
    tuning: TuningParams,
    opts: RtOptions,
) -> Result<RtHandles, RtSpawnError> {
    let (io, rt) = channels(tuning, DEFAULT_RECORD_CAPACITY);
    let stop = Arc::new(AtomicBool::new(false));
    let stop_rt = Arc::clone(&stop);
    let doorbell = Arc::new(Doorbell::new());
    let doorbell_rt = Arc::clone(&doorbell);
    let (tx, rx) = std::sync::mpsc::sync_channel::<RtSetupReport>(1);
    let join = std::thread::Builder::new()
        .name(THREAD_NAME.to_string())
        .spawn(move || {
            // the latency request lasts as long as the loop (dropped below)
            let (setup, latency_request) = apply_setup(&opts);
            let ctrl = PathFollower::new(&robot, safety);
            let shadow = opts
                .cache_warm_up
                .then(|| Box::new((PathFollower::new(&robot, safety), CycleOutput::default())));
            let safety = *ctrl.safety();
            let mut lp = Box::new(Loop {
                robot,
                grid,
                safety,
                ctrl,
                out: CycleOutput::default(),
                rt,
                compute: Histogram::default(),
                compute_cpu: Histogram::default(),
                period_error: Histogram::default(),
                overruns: 0,
                slots_lost_platform: 0,
                slots_lost_own: 0,
                cycle: 0,
                inject_slow_cycle: opts.inject_slow_cycle,
                deadline_spin_ns: opts.deadline_spin_ns.max(0),
                doorbell: doorbell_rt,
                shadow,
                warm_ups: 0,
                warm_ups_late: 0,
            });
            prefault_stack();
            let _ = tx.send(setup);
            drop(tx);
            lp.run(&stop_rt);
            drop(latency_request);
            RtExit {
                timing: lp.timing(),
            }
        })?;
    let setup = rx.recv().map_err(|_| RtSpawnError::SetupLost)?;
    Ok(RtHandles {
        io,
        stop,
        doorbell,
        join,
        setup,
    })
}

/// What [`measure_wake_latency`] measured.
#[derive(Clone, Debug)]
pub struct WakeLatency {
    /// How the real-time setup went.
    pub setup: RtSetupReport,
    /// `wake − deadline` of every cycle \[ns\].
    pub lateness: Box<Histogram>,
    /// Cycles that woke before their deadline (0 unless the clock is broken).
    pub early_wakes: u64,
}

/// The platform's wake-up latency, the baseline for the node's period
/// error: a thread, set up as [`spawn`] sets up the control thread (`opts`:
/// FIFO, mlockall, CPU, latency request, deadline spin), runs the same
/// wake-up loop for `cycles` periods of `period_ns` with no work and
/// records each wake-up's lateness (`wake − deadline`), as cyclictest does.
/// It is the platform's state at the time, not a strict bound: on a VM a
/// busy guest can be served better than this loop alone. Blocks for about
/// `cycles · period_ns`. Allocates (before the loop only).
pub fn measure_wake_latency(
    opts: RtOptions,
    period_ns: i64,
    cycles: u64,
) -> Result<WakeLatency, RtSpawnError> {
    let period_ns = period_ns.max(1);
    let join = std::thread::Builder::new()
        .name(THREAD_NAME.to_string())
        .spawn(move || {
            let (setup, latency_request) = apply_setup(&opts);
            let mut lateness = Box::<Histogram>::default();
            let mut early_wakes = 0;
            prefault_stack();
            let spin_ns = opts.deadline_spin_ns.max(0);
            let mut deadline = now_ns().saturating_add(period_ns);
            for _ in 0..cycles {
                let wake = wait_for_deadline(deadline, spin_ns);
                lateness.record(wake - deadline);
                early_wakes += u64::from(wake < deadline);
                // the node's policy: after an overrun, re-anchor to now
                deadline = next_deadline(deadline, now_ns(), period_ns).0;
            }
            drop(latency_request);
            WakeLatency {
                setup,
                lateness,
                early_wakes,
            }
        })?;
    join.join().map_err(|_| RtSpawnError::SetupLost)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wake_latency_counts_every_cycle_and_never_wakes_early() {
        let opts = RtOptions {
            deadline_spin_ns: 200_000,
            ..RtOptions::default()
        };
        let w = measure_wake_latency(opts, 1_000_000, 50).expect("thread");
        assert_eq!(w.setup.fifo, SetupOutcome::NotRequested);
        assert_eq!(w.early_wakes, 0);
        let h = &w.lateness;
        assert_eq!(h.count(), 50);
        let (p50, p99) = (h.quantile_ns(0.5), h.quantile_ns(0.99));
        assert!(0 <= p50 && p50 <= p99 && p99 <= h.summary().max_ns);
    }

    #[test]
    fn deadline_policy_skips_missed_slots() {
        let period = 1_000_000;
        // cycle k scheduled at `deadline` takes `work[k]` ns; cycle 3 is slow (3.5 periods)
        let work = [200_000, 200_000, 200_000, 3_500_000, 200_000, 200_000];
        let mut deadline = 0i64;
        let mut wakes = Vec::new();
        let mut overruns = 0;
        for w in work {
            let wake = deadline; // an ideal sleep wakes at the deadline
            wakes.push(wake);
            let done = wake + w;
            let (next, over) = next_deadline(deadline, done, period);
            overruns += over as u32;
            deadline = next;
        }
        assert_eq!(overruns, 1);
        // on time: exactly one period apart
        assert_eq!(&wakes[..4], &[0, 1_000_000, 2_000_000, 3_000_000]);
        // after the slow cycle (done at 6.5 ms): re-anchored to done + period, then periodic again
        assert_eq!(wakes[4], 7_500_000);
        assert_eq!(wakes[5], 8_500_000);
        // no catch-up burst: no two wakes closer than one period
        assert!(wakes.windows(2).all(|w| w[1] - w[0] >= period));
    }

    #[test]
    fn lost_slots_are_attributed() {
        let p = 1_000_000;
        // on time, fast: nothing lost
        assert_eq!(lost_slots(0, 10_000, 50_000, 40_000, p), (0, 0));
        // woke 3.2 periods late: 3 slots lost before the wake-up (platform)
        assert_eq!(lost_slots(0, 3_200_000, 3_240_000, 40_000, p), (3, 0));
        // woke on time, ran 5.5 ms of wall time on 40 µs of CPU: preempted
        assert_eq!(lost_slots(0, 10_000, 5_510_000, 40_000, p), (5, 0));
        // woke on time, used 2.5 ms of CPU: its own overrun
        assert_eq!(lost_slots(0, 10_000, 2_510_000, 2_500_000, p), (0, 2));
        // late by 2 periods, then its own 1.5 ms of CPU
        assert_eq!(lost_slots(0, 2_100_000, 3_600_000, 1_500_000, p), (2, 1));
        // a clock oddity (wake before the deadline) counts nothing
        assert_eq!(lost_slots(1_000, 0, 500, 100, p), (0, 0));
    }

    #[test]
    fn histogram_percentiles() {
        let mut h = Histogram::default();
        for k in 0..100 {
            h.record(k * 1000 + 500);
        }
        h.record(10_000_000);
        let s = h.summary();
        assert_eq!(s.max_ns, 10_000_000);
        assert_eq!(s.p50_ns, 51_000);
        assert_eq!(s.p99_ns, 100_000);
        // rank ceil(0.999 · 101) = 101: the outlier, in the last bin
        assert_eq!(s.p99_9_ns, 2_048_000);
        let mut g = Histogram::default();
        for k in 0..2000 {
            g.record(k * 1000 + 500);
        }
        // rank 1998 of 2000 samples, one per 1 µs bin
        assert_eq!(g.summary().p99_9_ns, 1_998_000);
    }

    #[test]
    fn clock_is_monotonic_and_sleep_absolute() {
        let a = now_ns();
        sleep_until_ns(a + 2_000_000);
        let b = now_ns();
        assert!(b >= a + 2_000_000);
    }

    #[test]
    fn thread_runs_and_stops() {
        let robot = Arc::new(RobotModel::kuka_iiwa14_r820());
        let h = spawn(
            robot,
            SweepGrid::one_degree(),
            SafetyParams::default(),
            TuningParams::default(),
            RtOptions {
                fifo_priority: Some(80),
                lock_memory: false,
                cpu: None,
                cpu_latency_us: Some(0),
                deadline_spin_ns: 0,
                cache_warm_up: false,
                inject_slow_cycle: None,
            },
        )
        .unwrap();
        // without privileges FIFO fails; either way the loop runs
        assert_ne!(h.setup.fifo, SetupOutcome::NotRequested);
        assert_ne!(h.setup.cpu_latency, SetupOutcome::NotRequested);
        let mut h = h;
        std::thread::sleep(std::time::Duration::from_millis(50));
        let mut n = 0;
        while h.io.pop_record().is_some() {
            n += 1;
        }
        assert!(n > 10, "only {n} records");
        let exit = h.stop_and_join().unwrap();
        assert!(exit.timing.cycles > 10);
    }

    /// The CPUs a thread may run on.
    fn allowed_cpus() -> Vec<usize> {
        // SAFETY: plain data out-parameter of its own size.
        unsafe {
            let mut set: libc::cpu_set_t = core::mem::zeroed();
            assert_eq!(
                libc::sched_getaffinity(0, core::mem::size_of::<libc::cpu_set_t>(), &mut set),
                0
            );
            (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect()
        }
    }

    #[test]
    fn keep_off_cpu_removes_only_that_cpu_and_is_inherited() {
        std::thread::spawn(|| {
            let before = allowed_cpus();
            let cpu = before[0];
            let outcome = keep_off_cpu(cpu);
            let after = allowed_cpus();
            if before.len() == 1 {
                assert_eq!(outcome, SetupOutcome::NotRequested);
                assert_eq!(after, before);
            } else {
                assert_eq!(outcome, SetupOutcome::Ok);
                let expect: Vec<usize> = before.iter().copied().filter(|&c| c != cpu).collect();
                assert_eq!(after, expect);
                // a thread started now inherits the mask
                let child = std::thread::spawn(allowed_cpus).join().unwrap();
                assert_eq!(child, expect);
            }
            assert_eq!(
                keep_off_cpu(libc::CPU_SETSIZE as usize),
                SetupOutcome::Failed(libc::EINVAL)
            );
        })
        .join()
        .unwrap();
    }
}
