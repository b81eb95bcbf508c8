//! The platform's wake-up latency ([`measure_wake_latency`]): the control
//! thread's set-up and wake-up loop with no work, as cyclictest measures it.

use super::clock::{now_ns, wait_for_deadline};
use super::sched::{apply_setup, prefault_stack, RtOptions, RtSetupReport};
use super::thread::{RtSpawnError, THREAD_NAME};
use super::timing::{next_deadline, Histogram};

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
/// error: a thread, set up as [`super::thread::spawn`] sets up the control thread (`opts`:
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
    use crate::rt::sched::SetupOutcome;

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
}
