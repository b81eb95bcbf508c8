//! Real-time set-up of a thread and of the process: `SCHED_FIFO`,
//! `mlockall`, CPU pinning, the PM QoS CPU latency request, glibc malloc
//! tuning and stack prefaulting. Every step reports how it went
//! ([`RtSetupReport`]) so the caller can log a clear warning and carry on
//! without.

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
    /// deadline delays that cycle (counted in [`super::timing::TimingStats::warm_ups_late`]).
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

/// Switches the calling thread to `SCHED_FIFO` at priority `prio` (1..=99);
/// `Failed` carries the error number (`EPERM` without CAP_SYS_NICE or an
/// rtprio limit).
pub fn set_fifo(prio: i32) -> SetupOutcome {
    let param = libc::sched_param {
        sched_priority: prio,
    };
    // SAFETY: valid param for the calling thread.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        SetupOutcome::Ok
    } else {
        SetupOutcome::Failed(rc)
    }
}

/// Applies `opts` to the calling thread (and, for mlockall and the latency
/// request, to the process); returns the report and the latency request's
/// file, to be held while the loop runs.
pub(crate) fn apply_setup(opts: &RtOptions) -> (RtSetupReport, Option<std::fs::File>) {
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
        Some(prio) => set_fifo(prio),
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
pub(crate) fn prefault_stack() {
    let buf = [0u8; STACK_PREFAULT_BYTES];
    std::hint::black_box(&buf);
}

#[cfg(test)]
mod tests {
    use super::*;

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
