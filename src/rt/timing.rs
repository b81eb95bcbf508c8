//! Timing of the real-time loop: the deadline policy ([`next_deadline`]),
//! the attribution of lost period slots ([`lost_slots`]), fixed-size
//! duration histograms and the statistics handed to the ROS side.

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

/// Percentiles of a timing distribution \[ns\].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct TimingSummary {
    /// Median \[ns\] (1 µs resolution).
    pub p50_ns: i64,
    /// 99th percentile \[ns\] (1 µs resolution).
    pub p99_ns: i64,
    /// 99.9th percentile \[ns\] (1 µs resolution).
    pub p99_9_ns: i64,
    /// Maximum \[ns\] (exact).
    pub max_ns: i64,
}

/// Timing statistics of the real-time loop since it started.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct TimingStats {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that ended after the next deadline.
    pub overruns: u64,
    /// Records dropped because the ring was full.
    pub dropped_records: u64,
    /// Compute time per cycle (wall time: includes any time the thread was
    /// preempted or its CPU was taken away).
    pub compute: TimingSummary,
    /// CPU time per cycle (`CLOCK_THREAD_CPUTIME_ID`: the work itself).
    pub compute_cpu: TimingSummary,
    /// |wake-up − deadline|.
    pub period_error: TimingSummary,
    /// Period slots skipped because the thread was not running when it
    /// should have been: it woke a period or more late, or it overran while
    /// its cycle used less CPU time than one period (preempted, or its
    /// virtual CPU descheduled). The platform's doing, not the cycle's.
    pub slots_lost_platform: u64,
    /// Period slots skipped because a cycle's own CPU time exceeded the
    /// period (too much work per cycle).
    pub slots_lost_own: u64,
    /// Cycles in which the controller's final clamp overrode the filter.
    pub clamped_cycles: u64,
    /// Cycles whose step needed the acceleration bands relaxed.
    pub accel_relaxed_cycles: u64,
    /// Times the following error tripped.
    pub following_errors: u64,
    /// Cycles whose λ goal came from the planner's plan.
    pub planned_cycles: u64,
    /// Cache warm-up steps run ([`super::sched::RtOptions::cache_warm_up`]).
    pub warm_ups: u64,
    /// Of those, warm-ups that ended after their deadline (and so delayed
    /// the cycle): the deadline spin is too short for a cold step.
    pub warm_ups_late: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
