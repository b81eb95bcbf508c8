//! Wait-free hand-offs between the ROS side and the real-time thread.
//!
//! In (latest value wins, triple buffers): the target, the joint state and
//! the tuning. Out: every cycle's [`CycleRecord`] through an SPSC ring
//! (`rtrb`; a full ring drops the record and counts it), and, at a lower
//! rate, the latest null-space profile and timing statistics through triple
//! buffers. From the planner thread, the latest [`LambdaPlan`] (a triple
//! buffer of its own). The real-time side only ever *tries*: nothing here blocks,
//! allocates (after [`channels`]) or locks.

use super::timing::TimingStats;
use crate::control::horizon::LambdaPlan;
use crate::control::{CycleInput, CycleOutput, JointSample, TargetSample, TuningParams};
use crate::kinematics::{SweepGrid, SweepResult, MAX_GRID_POINTS};

/// Capacity of the null-space profile snapshot (= the largest sweep grid).
pub const PROFILE_CAPACITY: usize = MAX_GRID_POINTS;

/// Default capacity of the cycle-record ring: 0.5 s at 1 kHz.
pub const DEFAULT_RECORD_CAPACITY: usize = 512;

/// One cycle's output plus the real-time thread's timing. `Copy`, fixed size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleRecord {
    /// What the controller produced.
    pub output: CycleOutput,
    /// Monotonic time of the cycle \[ns\] ([`super::clock::now_ns`] clock).
    pub now_ns: i64,
    /// Time spent in reading inputs + `step()` \[ns\].
    pub compute_ns: i64,
    /// Wake-up time minus the deadline \[ns\] (≥ 0 normally).
    pub period_error_ns: i64,
    /// Overruns so far (a cycle ended after the next deadline).
    pub overruns: u64,
    /// Cycle number, from 0.
    pub cycle: u64,
    /// Records dropped so far because the ring was full.
    pub dropped_records: u64,
    /// Period slots lost so far to the platform
    /// ([`TimingStats::slots_lost_platform`]).
    pub slots_lost_platform: u64,
    /// Period slots lost so far to own overruns
    /// ([`TimingStats::slots_lost_own`]).
    pub slots_lost_own: u64,
}

/// The latest null-space profile: μ on the sweep grid, NaN where λ is
/// inadmissible. Fixed-size arrays; entries `n..` are unused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileSnapshot {
    /// Number of valid entries.
    pub n: usize,
    /// Grid arm angles λ_k \[rad\] in the target's frame R.
    pub lambda_rad: [f64; PROFILE_CAPACITY],
    /// μ(λ_k); NaN where inadmissible.
    pub mu: [f64; PROFILE_CAPACITY],
    /// Current λ of the command \[rad\].
    pub lambda_current_rad: f64,
    /// λ the controller moves toward \[rad\].
    pub lambda_goal_rad: f64,
    /// Monotonic time of the cycle it came from \[ns\].
    pub stamp_ns: i64,
    /// Cycle it came from.
    pub cycle: u64,
    /// `seq` of the target it belongs to.
    pub target_seq: u64,
    /// False when the controller had no valid target (then `n == 0`).
    pub valid: bool,
}

impl Default for ProfileSnapshot {
    fn default() -> Self {
        ProfileSnapshot {
            n: 0,
            lambda_rad: [f64::NAN; PROFILE_CAPACITY],
            mu: [f64::NAN; PROFILE_CAPACITY],
            lambda_current_rad: f64::NAN,
            lambda_goal_rad: f64::NAN,
            stamp_ns: 0,
            cycle: 0,
            target_seq: 0,
            valid: false,
        }
    }
}

impl ProfileSnapshot {
    /// The valid (λ \[rad\], μ) pairs.
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.lambda_rad
            .iter()
            .zip(self.mu.iter())
            .take(self.n)
            .map(|(l, m)| (*l, *m))
    }

    /// Overwrites `self` from a sweep on `grid` (or marks it invalid). No alloc.
    pub fn fill_from(
        &mut self,
        grid: &SweepGrid,
        sweep: Option<&SweepResult>,
        out: &CycleOutput,
        now_ns: i64,
        cycle: u64,
    ) {
        self.stamp_ns = now_ns;
        self.cycle = cycle;
        self.target_seq = out.target_seq;
        self.lambda_current_rad = out.lambda_rad;
        self.lambda_goal_rad = out.lambda_goal_rad;
        match sweep {
            Some(s) => {
                let n = s.n_grid.min(grid.len()).min(PROFILE_CAPACITY);
                self.n = n;
                self.valid = true;
                for (k, (l, m)) in self
                    .lambda_rad
                    .iter_mut()
                    .zip(self.mu.iter_mut())
                    .enumerate()
                    .take(n)
                {
                    *l = grid.lambda(k);
                    *m = s.mu_at_grid(k);
                }
            }
            None => {
                self.n = 0;
                self.valid = false;
            }
        }
    }
}

/// The ROS side's ends: writers of the inputs, readers of the outputs.
pub struct RosSide {
    /// Latest target (`None` withdraws it → the controller holds).
    pub target: triple_buffer::Input<Option<TargetSample>>,
    /// Latest joint state.
    pub joints: triple_buffer::Input<Option<JointSample>>,
    /// Tuning parameters.
    pub tuning: triple_buffer::Input<TuningParams>,
    /// The planner thread's latest plan (an empty one withdraws it).
    pub plan: triple_buffer::Input<LambdaPlan>,
    /// Every cycle's record, in order (drain it regularly).
    pub records: rtrb::Consumer<CycleRecord>,
    /// Latest null-space profile (about 10 Hz).
    pub profile: triple_buffer::Output<ProfileSnapshot>,
    /// Latest timing statistics (about 10 Hz).
    pub timing: triple_buffer::Output<TimingStats>,
}

impl RosSide {
    /// Publishes a new target. Wait-free.
    pub fn set_target(&mut self, t: Option<TargetSample>) {
        self.target.write(t);
    }
    /// Publishes a new joint state. Wait-free.
    pub fn set_joints(&mut self, j: Option<JointSample>) {
        self.joints.write(j);
    }
    /// Publishes new tuning parameters. Wait-free.
    pub fn set_tuning(&mut self, t: TuningParams) {
        self.tuning.write(t);
    }
    /// Pops the oldest pending record, if any. Wait-free.
    pub fn pop_record(&mut self) -> Option<CycleRecord> {
        self.records.pop().ok()
    }
    /// The newest profile if one arrived since the last call. Wait-free.
    pub fn new_profile(&mut self) -> Option<&ProfileSnapshot> {
        if self.profile.updated() {
            Some(self.profile.read())
        } else {
            None
        }
    }
    /// The newest timing statistics. Wait-free.
    pub fn timing(&mut self) -> TimingStats {
        *self.timing.read()
    }
}

/// The real-time side's ends. Every method is wait-free and allocation-free.
pub struct RtSide {
    target: triple_buffer::Output<Option<TargetSample>>,
    joints: triple_buffer::Output<Option<JointSample>>,
    tuning: triple_buffer::Output<TuningParams>,
    plan: triple_buffer::Output<LambdaPlan>,
    records: rtrb::Producer<CycleRecord>,
    profile: triple_buffer::Input<ProfileSnapshot>,
    timing: triple_buffer::Input<TimingStats>,
    dropped: u64,
}

impl RtSide {
    /// The latest inputs as a [`CycleInput`] for time `now_ns`, and the tuning.
    pub fn read_inputs(&mut self, now_ns: i64) -> (CycleInput, TuningParams) {
        let input = CycleInput {
            now_ns,
            target: *self.target.read(),
            joints: *self.joints.read(),
        };
        (input, *self.tuning.read())
    }

    /// The newest plan if one arrived since the last call. Wait-free.
    pub fn new_plan(&mut self) -> Option<&LambdaPlan> {
        if self.plan.updated() {
            Some(self.plan.read())
        } else {
            None
        }
    }

    /// Pushes a record (filling in `dropped_records`); a full ring drops it
    /// and counts. Returns false if dropped.
    pub fn push_record(&mut self, mut rec: CycleRecord) -> bool {
        rec.dropped_records = self.dropped;
        match self.records.push(rec) {
            Ok(()) => true,
            Err(_) => {
                self.dropped += 1;
                false
            }
        }
    }

    /// Records dropped so far.
    #[inline]
    pub fn dropped_records(&self) -> u64 {
        self.dropped
    }

    /// Writes the profile in place and publishes it.
    pub fn publish_profile(
        &mut self,
        grid: &SweepGrid,
        sweep: Option<&SweepResult>,
        out: &CycleOutput,
        now_ns: i64,
        cycle: u64,
    ) {
        self.profile
            .input_buffer_mut()
            .fill_from(grid, sweep, out, now_ns, cycle);
        self.profile.publish();
    }

    /// Publishes timing statistics.
    pub fn publish_timing(&mut self, t: TimingStats) {
        self.timing.write(t);
    }
}

/// Creates all hand-offs (allocates, once): the ROS side's and the real-time
/// side's ends, with `tuning` as the initial tuning and a record ring of
/// `record_capacity` (≥ 1) entries.
pub fn channels(tuning: TuningParams, record_capacity: usize) -> (RosSide, RtSide) {
    let (t_in, t_out) = triple_buffer::triple_buffer(&None);
    let (j_in, j_out) = triple_buffer::triple_buffer(&None);
    let (u_in, u_out) = triple_buffer::triple_buffer(&tuning);
    let (plan_in, plan_out) = triple_buffer::triple_buffer(&LambdaPlan::default());
    let (r_prod, r_cons) = rtrb::RingBuffer::new(record_capacity.max(1));
    let (p_in, p_out) = triple_buffer::triple_buffer(&ProfileSnapshot::default());
    let (s_in, s_out) = triple_buffer::triple_buffer(&TimingStats::default());
    (
        RosSide {
            target: t_in,
            joints: j_in,
            tuning: u_in,
            plan: plan_in,
            records: r_cons,
            profile: p_out,
            timing: s_out,
        },
        RtSide {
            target: t_out,
            joints: j_out,
            tuning: u_out,
            plan: plan_out,
            records: r_prod,
            profile: p_in,
            timing: s_in,
            dropped: 0,
        },
    )
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Joints;

    #[test]
    fn latest_value_and_ring_drop() {
        let (mut ros, mut rt) = channels(TuningParams::default(), 2);
        let (inp, _) = rt.read_inputs(5);
        assert!(inp.target.is_none() && inp.joints.is_none());
        ros.set_joints(Some(JointSample {
            q_rad: Joints::zeros(),
            received_ns: 1,
            seq: 1,
        }));
        ros.set_joints(Some(JointSample {
            q_rad: Joints::zeros(),
            received_ns: 2,
            seq: 2,
        }));
        let (inp, _) = rt.read_inputs(5);
        assert_eq!(inp.joints.map(|j| j.seq), Some(2));
        assert_eq!(inp.now_ns, 5);
        let out = CycleOutput::default();
        let rec = CycleRecord {
            slots_lost_platform: 0,
            slots_lost_own: 0,
            output: out,
            now_ns: 0,
            compute_ns: 0,
            period_error_ns: 0,
            overruns: 0,
            cycle: 0,
            dropped_records: 0,
        };
        assert!(rt.push_record(rec));
        assert!(rt.push_record(rec));
        assert!(!rt.push_record(rec));
        assert_eq!(rt.dropped_records(), 1);
        assert!(ros.pop_record().is_some());
        assert!(rt.push_record(rec));
        ros.pop_record();
        assert_eq!(ros.pop_record().map(|r| r.dropped_records), Some(1));
        let grid = SweepGrid::one_degree();
        rt.publish_profile(&grid, None, &out, 7, 3);
        let p = ros.new_profile().copied().unwrap();
        assert!(!p.valid);
        assert_eq!(p.cycle, 3);
        assert!(ros.new_profile().is_none());
        assert!(rt.new_plan().is_none());
        ros.plan.write(LambdaPlan {
            id: 7,
            ..LambdaPlan::default()
        });
        assert_eq!(rt.new_plan().map(|p| p.id), Some(7));
        assert!(rt.new_plan().is_none());
    }
}
