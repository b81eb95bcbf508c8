//! The dedicated real-time thread that runs [`PathFollower::step`] at 1 kHz.
//!
//! Named `armangle-rt`; where permitted it switches to `SCHED_FIFO`, locks
//! memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`) and pins itself to a CPU
//! ([`super::sched`]), and reports how that went ([`RtSetupReport`]) so the
//! caller can log a clear warning and carry on without. It sleeps with
//! `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` to absolute deadlines,
//! measures compute time and period error into fixed-size histograms and
//! counts overruns; after an overrun the next deadline is re-anchored to
//! now + period ([`next_deadline`]), so a slow cycle never causes a burst of
//! catch-up cycles. Inside the loop nothing allocates, locks, logs or
//! publishes: all I/O goes through [`super::handoff`], whose
//! [`Doorbell`] wakes the I/O thread once per cycle (a non-blocking
//! `FUTEX_WAKE`, the loop's one system call besides its sleep and clock reads).

use super::clock::{now_ns, sleep_until_ns, spin_until_ns, thread_cpu_ns, wait_for_deadline};
use super::doorbell::Doorbell;
use super::handoff::{channels, CycleRecord, RosSide, RtSide, DEFAULT_RECORD_CAPACITY};
use super::sched::{apply_setup, prefault_stack, RtOptions, RtSetupReport};
use super::timing::{lost_slots, next_deadline, Histogram, TimingStats};
use crate::control::follow::PathFollower;
use crate::control::{CycleOutput, SafetyParams, TuningParams};
use crate::kinematics::{RobotModel, SweepGrid};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
/// Name of the real-time thread.
pub const THREAD_NAME: &str = "armangle-rt";
/// Rate at which the profile and timing snapshots are published \[Hz\].
pub const SNAPSHOT_RATE_HZ: f64 = 10.0;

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
            planned_cycles: st.planned_cycles,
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
            if let Some(plan) = self.rt.new_plan() {
                self.ctrl.set_plan(plan);
                if let Some(sh) = self.shadow.as_mut() {
                    sh.0.set_plan(plan);
                }
            }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::sched::SetupOutcome;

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
}
