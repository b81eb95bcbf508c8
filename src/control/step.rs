//! One 1 kHz control cycle: target pose → arm angle with hysteresis → IK on
//! the locked branch → jerk-limited joint command (the online redundancy
//! resolution of Sec. 5.2, with the admissible intervals of Sec. 3.5 and the
//! sweep of Sec. 5.2.1).
//!
//! [`Controller::step`] is pure: no allocation, no locks, no I/O, no clock
//! (time comes in as [`CycleInput::now_ns`]), no panics. All state is fixed
//! size and built in [`Controller::new`].

use super::selection::{Candidate, PeakSelector};
use super::trajectory::{
    FilterStatus, JointFilter, JointState, LambdaFilter, LAMBDA_JERK_PER_ACCEL,
};
use super::{
    ControlState, CycleInput, CycleOutput, HoldReason, SafetyParams, TargetSample, TrackingStatus,
    TuningParams,
};
use crate::kinematics::admissible::{admissible_set_into, JointFunctions, PositionLimits};
use crate::kinematics::fk::{arm_angle_of_elbow, elbow_position_base_m, fk};
use crate::kinematics::rotation::wrap_angle;
use crate::kinematics::sweep::sweep;
use crate::kinematics::{
    ik, mu_from_joints, project_with_triangle, AdmissibleSet, Branch, Joints, NullSpaceCoeffs,
    RobotModel, SweepGrid, SweepResult, TaskParams, MAX_PEAKS,
};
use nalgebra::{Matrix3, Vector3};

/// Fraction of each joint's velocity limit that the elbow swing (λ motion
/// alone) may use, so the jerk-limited filter keeps headroom and the end
/// effector stays on the pose while the elbow moves.
pub const SWING_VELOCITY_FRACTION: f64 = 0.5;
/// Fraction of each joint's acceleration limit the elbow swing may use.
pub const SWING_ACCELERATION_FRACTION: f64 = 0.5;
/// Fraction of each joint's jerk limit the elbow swing may use (lower: the
/// λ̇·λ̈ and λ̇³ terms of the joint jerk are not in the estimate).
pub const SWING_JERK_FRACTION: f64 = 0.3;
/// How far inside its interval \[rad\] the λ goal is kept (peaks at an interval
/// end lie exactly on a joint limit less the margin).
pub const GOAL_END_BUFFER_RAD: f64 = 0.01;

/// Target samples further apart than this \[ns\] are not interpolated.
pub const INTERP_MAX_PERIOD_NS: i64 = 100_000_000;
/// Target steps longer than this \[m\] are jumps, not a stream.
pub const INTERP_MAX_STEP_M: f64 = 0.05;
/// Target rotations larger than this \[rad\] are jumps, not a stream.
pub const INTERP_MAX_STEP_RAD: f64 = 0.2;

/// A joint-state gap at least this long \[ns\] (a restart, not a late
/// delivery) lets the controller re-lock onto the measured joints.
pub const RESYNC_MIN_GAP_NS: i64 = 200_000_000;

/// After a joint-state gap, a measured joint farther than this \[rad\] from the
/// command re-locks the controller onto the measured joints (as at start-up).
pub const RESYNC_THRESHOLD_RAD: f64 = 0.5 * core::f64::consts::PI / 180.0;

/// Counters of rare events, for diagnostics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct ControllerStats {
    /// Cycles run (excluding [`ControlState::Waiting`]).
    pub cycles: u64,
    /// Cycles in which the final position/velocity clamp changed the command
    /// (should stay 0; a non-zero count means the filter was overridden).
    pub clamped_cycles: u64,
    /// Of those, cycles in which some joint was outside q_max − margin.
    pub clamped_position: u64,
    /// Of those, cycles in which some joint stepped faster than v_max.
    pub clamped_velocity: u64,
    /// Re-locks onto the measured joints after a joint-state gap.
    pub resyncs: u64,
    /// Cycles in which rsruckig failed and the fallback step was used.
    pub filter_fallbacks: u64,
    /// Filter updates that ran rsruckig (the others passed a feasible
    /// reference through unchanged).
    pub filter_replans: u64,
    /// Cycles in which the current λ was inadmissible and moved to the
    /// nearest admissible arm angle.
    pub lambda_projections: u64,
    /// Cycles in which the IK solution at the planned λ lay outside the
    /// limits less margin and was clamped into them (the command then leaves
    /// the pose: a limit the target motion drives into).
    pub ik_clamped_cycles: u64,
}

/// The redundancy-resolution controller. Construct once; then call
/// [`Controller::step`] every cycle.
pub struct Controller {
    safety: SafetyParams,
    /// |q_i| ≤ q_box_i = q_max_i − margin \[rad\].
    q_box_rad: [f64; 7],
    /// The same limits with their sines and cosines, for the admissible set.
    limits: PositionLimits,
    v_max_rad_s: [f64; 7],
    a_max_rad_s2: [f64; 7],
    j_max_rad_s3: [f64; 7],
    /// Locked at the first joint sample.
    branch: Option<Branch>,
    filter: JointFilter,
    selector: PeakSelector,
    /// The jerk-limited λ follower.
    lambda_filter: LambdaFilter,
    /// IK solution commanded to the filter last cycle; `Some` only while
    /// tracking continuously.
    q_des_prev: Option<Joints>,
    /// Its velocity estimate \[rad/s\] (for the acceleration feed-forward).
    v_des_prev: Option<Joints>,
    /// The last command output \[rad\].
    q_cmd: Joints,
    gamma_ref_prev_rad: f64,
    r_base_ref_prev: Option<Matrix3<f64>>,
    sweep: SweepResult,
    sweep_valid: bool,
    /// The admissible set of the last tracking cycle (its plan's) and its
    /// joint functions, filled in place: a returned pair is ~0.8 kB to copy.
    adm_set: AdmissibleSet,
    joint_fns: JointFunctions,
    last_target_seq: u64,
    /// Since when [ns, running clock] no fresh joint state has arrived
    /// (`None`: fresh now).
    stale_since_ns: Option<i64>,
    /// The controller's running clock \[ns\]; see [`RunningClock`].
    clock: RunningClock,
    /// Ages of the latest joint and target samples on that clock.
    joints_age: SampleAge,
    target_age: SampleAge,
    /// The newest target sample and the one before (for interpolation).
    target_cur: Option<TargetSample>,
    target_prev: Option<TargetSample>,
    stats: ControllerStats,
}

impl core::fmt::Debug for Controller {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Controller")
            .field("branch", &self.branch)
            .field("q_cmd", &self.q_cmd)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// What the tracking branch of a cycle determined (besides the command).
/// The plan's admissible set is the controller's `adm_set`.
struct Plan {
    p: TaskParams,
    lambda_goal_rad: f64,
    mu_best_reachable: f64,
}

/// The elbow position E \[m\] of a joint vector, in the base frame.
#[inline]
fn elbow_position_of(robot: &RobotModel, q: &Joints) -> Vector3<f64> {
    elbow_position_base_m(robot, q)
}

/// Replaces out-of-range tuning values with the defaults (the ROS side
/// validates too; this keeps the core total).
pub(crate) fn sanitize(t: &TuningParams) -> TuningParams {
    let d = TuningParams::default();
    let pos = |v: f64, d: f64| if v.is_finite() && v > 0.0 { v } else { d };
    TuningParams {
        hysteresis_ratio: if (0.0..=1.0).contains(&t.hysteresis_ratio) {
            t.hysteresis_ratio
        } else {
            d.hysteresis_ratio
        },
        dwell_time_s: if (0.0..=10.0).contains(&t.dwell_time_s) {
            t.dwell_time_s
        } else {
            d.dwell_time_s
        },
        lambda_rate_max_rad_s: pos(t.lambda_rate_max_rad_s, d.lambda_rate_max_rad_s),
        lambda_accel_max_rad_s2: pos(t.lambda_accel_max_rad_s2, d.lambda_accel_max_rad_s2),
        target_timeout_s: pos(t.target_timeout_s, d.target_timeout_s),
        joint_state_timeout_s: pos(t.joint_state_timeout_s, d.joint_state_timeout_s),
    }
}

/// Most running time [cycle periods] one step may add to [`RunningClock`].
const RUNNING_CLOCK_MAX_STEP_PERIODS: i64 = 2;

/// The controller's own running time [ns]: wall time, except that a gap
/// between two steps counts as at most
/// [`RUNNING_CLOCK_MAX_STEP_PERIODS`] periods.
///
/// Why: input ages are judged on this clock. When the whole machine pauses
/// (a VM descheduled for 100 ms, the node stopped with SIGSTOP), the
/// publishers paused as well; on the wall clock every input would look stale
/// on waking and the node would brake for nothing. Time the controller did
/// not run is no evidence that a sender died. A sender that is really gone
/// is still detected after `timeout` of running time. No alloc.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RunningClock {
    running_ns: i64,
    last_now_ns: Option<i64>,
}

impl RunningClock {
    /// Advances to wall time `now_ns` and returns the running time \[ns\].
    pub(crate) fn advance(&mut self, now_ns: i64, period_ns: i64) -> i64 {
        if let Some(prev) = self.last_now_ns {
            let max_step = period_ns.saturating_mul(RUNNING_CLOCK_MAX_STEP_PERIODS);
            self.running_ns = self
                .running_ns
                .saturating_add(now_ns.saturating_sub(prev).clamp(0, max_step));
        }
        self.last_now_ns = Some(now_ns);
        self.running_ns
    }
}

/// Age of the latest sample of one input on the [`RunningClock`]: its wall
/// age when the controller first saw it, plus the running time since.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SampleAge {
    seq: Option<u64>,
    /// Running-clock time \[ns\] at which the sample's age was zero.
    origin_ns: i64,
}

impl SampleAge {
    /// Age \[s\] of the sample (`seq`, `received_ns`) at wall time `now_ns`,
    /// running time `running_ns`; never negative.
    pub(crate) fn age_s(
        &mut self,
        seq: u64,
        received_ns: i64,
        now_ns: i64,
        running_ns: i64,
    ) -> f64 {
        if self.seq != Some(seq) {
            self.seq = Some(seq);
            let wall_age_ns = now_ns.saturating_sub(received_ns).max(0);
            self.origin_ns = running_ns.saturating_sub(wall_age_ns);
        }
        running_ns.saturating_sub(self.origin_ns).max(0) as f64 * 1e-9
    }
}

/// Joints a real arm can report: finite, each within one turn beyond its
/// limit. Anything else is a broken sensor or message; starting on it
/// (the fuzzer's 6e85 rad) made the start-up command overflow.
pub(crate) fn plausible_joints(robot: &RobotModel, q: &Joints) -> bool {
    (0..7).all(|i| {
        q[i].is_finite() && q[i].abs() <= robot.limits.position_rad[i] + core::f64::consts::TAU
    })
}

/// Limits of λ̇ \[rad/s\], λ̈ [rad/s²] and λ⃛ [rad/s³] such that the joint
/// motion of the swing alone stays within fractions of the joint limits:
/// with q′, q″, q‴ the λ-derivatives of the joints along the self-motion
/// (closed form, [`JointFunctions::lambda_derivatives`]),
/// `|q′|λ̇ ≤ fv·v_max`, `|q′|λ̈ + |q″|λ̇² ≤ fa·a_max` and
/// `|q′|λ⃛ + 3|q″|λ̇λ̈ + |q‴|λ̇³ ≤ fj·j_max`, each budget split between its
/// terms. The filter's pass-through then follows the swing exactly, so the
/// TCP stays on the pose. No alloc.
pub(crate) fn swing_caps(
    joint_fns: &JointFunctions,
    lambda_rad: f64,
    tuning: &TuningParams,
    v_max_rad_s: &[f64; 7],
    a_max_rad_s2: &[f64; 7],
    j_max_rad_s3: &[f64; 7],
) -> (f64, f64, f64) {
    let mut rate = tuning.lambda_rate_max_rad_s;
    let mut accel = tuning.lambda_accel_max_rad_s2;
    let mut jerk = LAMBDA_JERK_PER_ACCEL * tuning.lambda_accel_max_rad_s2;
    let [q1, q2, q3] = joint_fns.lambda_derivatives(lambda_rad);
    let tiny = 1e-9;
    for i in 0..7 {
        let (d1, d2, d3) = (q1[i].abs(), q2[i].abs(), q3[i].abs());
        let (v, a, j) = (
            SWING_VELOCITY_FRACTION * v_max_rad_s[i],
            SWING_ACCELERATION_FRACTION * a_max_rad_s2[i],
            SWING_JERK_FRACTION * j_max_rad_s3[i],
        );
        if d1 > tiny {
            rate = rate.min(v / d1);
            accel = accel.min(0.5 * a / d1);
            jerk = jerk.min(j / (3.0 * d1));
        }
        if d2 > tiny {
            rate = rate.min((0.5 * a / d2).sqrt());
        }
        if d3 > tiny {
            rate = rate.min((j / (3.0 * d3)).cbrt());
        }
        if d2 > tiny && rate > 0.0 {
            accel = accel.min(j / (9.0 * d2 * rate));
        }
    }
    (rate, accel, jerk)
}

/// The λ goal \[rad\] and the best μ of the admissible interval
/// `(index, interval)` that holds `lambda_rad` (unwrapped into it): the
/// interval's peaks of `sweep` as candidates of the hysteresis `selector`,
/// the goal kept [`GOAL_END_BUFFER_RAD`] inside the interval's ends (a peak
/// at an end sits exactly on a joint limit less the margin, and the end
/// moves with the pose), in the unwrapped frame of `lambda_rad`. Without
/// candidates, λ itself. No alloc.
pub(crate) fn select_in_interval(
    selector: &mut PeakSelector,
    sweep: &SweepResult,
    coeffs: &NullSpaceCoeffs,
    (iv_index, iv): (usize, &crate::kinematics::admissible::ArmAngleInterval),
    lambda_rad: f64,
    now_ns: i64,
    tuning: &TuningParams,
) -> (f64, f64) {
    let mut cands = [Candidate {
        lambda_rad: 0.0,
        mu: 0.0,
    }; MAX_PEAKS];
    let mut n = 0;
    for pk in sweep
        .peaks()
        .iter()
        .filter(|pk| pk.interval as usize == iv_index)
    {
        if let Some(c) = cands.get_mut(n) {
            *c = Candidate {
                lambda_rad: pk.lambda_rad,
                mu: pk.mu,
            };
            n += 1;
        }
    }
    let dwell_ns = (tuning.dwell_time_s * 1e9) as i64;
    let sel = selector.update(
        cands.get(..n).unwrap_or(&[]),
        now_ns,
        tuning.hysteresis_ratio,
        dwell_ns,
    );
    let (goal_raw, mu_best) = match sel {
        Some(s) => (s.goal.lambda_rad, s.best.mu),
        None => (lambda_rad, coeffs.mu_at(lambda_rad)),
    };
    let goal = if iv.is_full_circle() {
        lambda_rad + wrap_angle(goal_raw - lambda_rad)
    } else {
        let b = GOAL_END_BUFFER_RAD.min(0.5 * iv.width_rad());
        // In an interval narrower than 2·b, lo + b can round above hi − b,
        // and `clamp` panics on min > max (found by fuzzing).
        let lo = iv.lo_rad + b;
        let hi = (iv.hi_rad - b).max(lo);
        iv.unwrap_into(goal_raw).unwrap_or(goal_raw).clamp(lo, hi)
    };
    (goal, mu_best)
}

impl Controller {
    /// A controller for `robot` with the given safety parameters (invalid
    /// values are replaced by the defaults). Allocates once (the filter);
    /// afterwards [`Controller::step`] never allocates.
    pub fn new(robot: &RobotModel, safety: SafetyParams) -> Controller {
        let d = SafetyParams::default();
        let safety = SafetyParams {
            limit_margin_rad: if safety.limit_margin_rad.is_finite()
                && safety.limit_margin_rad >= 0.0
            {
                safety.limit_margin_rad
            } else {
                d.limit_margin_rad
            },
            cycle_period_s: if safety.cycle_period_s.is_finite() && safety.cycle_period_s > 0.0 {
                safety.cycle_period_s
            } else {
                d.cycle_period_s
            },
            following_error_rad: safety.following_error_rad,
        };
        let q_box_rad = robot
            .limits
            .position_rad
            .map(|q| (q - safety.limit_margin_rad).max(0.0));
        Controller {
            safety,
            q_box_rad,
            limits: PositionLimits::new(robot, safety.limit_margin_rad),
            v_max_rad_s: robot.limits.velocity_rad_s,
            a_max_rad_s2: robot.limits.acceleration_rad_s2,
            j_max_rad_s3: robot.limits.jerk_rad_s3,
            branch: None,
            filter: JointFilter::new(
                &robot.limits,
                q_box_rad,
                safety.cycle_period_s,
                &Joints::zeros(),
            ),
            selector: PeakSelector::new(),
            lambda_filter: LambdaFilter::new(safety.cycle_period_s),
            q_des_prev: None,
            v_des_prev: None,
            q_cmd: Joints::zeros(),
            gamma_ref_prev_rad: 0.0,
            r_base_ref_prev: None,
            sweep: SweepResult::default(),
            sweep_valid: false,
            adm_set: AdmissibleSet::default(),
            joint_fns: JointFunctions::ZERO,
            last_target_seq: 0,
            stale_since_ns: None,
            clock: RunningClock::default(),
            joints_age: SampleAge::default(),
            target_age: SampleAge::default(),
            target_cur: None,
            target_prev: None,
            stats: ControllerStats::default(),
        }
    }

    /// The safety parameters in use (after validation).
    #[inline]
    pub fn safety(&self) -> &SafetyParams {
        &self.safety
    }

    /// The locked configuration branch (`None` before the first joint sample).
    #[inline]
    pub fn branch(&self) -> Option<Branch> {
        self.branch
    }

    /// The sweep of the last cycle that computed one (μ per grid point of the
    /// `grid` passed to [`Controller::step`], NaN where inadmissible), or
    /// `None` if the last cycle did not (waiting or holding). No alloc.
    #[inline]
    pub fn last_sweep(&self) -> Option<&SweepResult> {
        self.sweep_valid.then_some(&self.sweep)
    }

    /// Rate of the arm angle \[rad/s\] as the λ follower commands it.
    #[inline]
    pub fn lambda_rate_rad_s(&self) -> f64 {
        self.lambda_filter.rate_rad_s()
    }

    /// The IK solution \[rad\] given to the jerk-limited filter in the last
    /// cycle (`None` while holding or waiting).
    #[inline]
    pub fn last_ik_solution(&self) -> Option<Joints> {
        self.q_des_prev
    }

    /// Rare-event counters.
    #[inline]
    pub fn stats(&self) -> ControllerStats {
        ControllerStats {
            filter_replans: self.filter.replans(),
            ..self.stats
        }
    }

    /// The filter's current kinematic state (command position, velocity,
    /// acceleration).
    #[inline]
    pub fn filter_state(&self) -> &JointState {
        self.filter.state()
    }

    /// One control cycle; fills every field of `out`. Pure: no alloc, no
    /// locks, no clock, no panic.
    ///
    /// Sequence: (1) start-up: on the first finite joint sample lock the
    /// branch and command the measured q at zero velocity; (2) validity of
    /// the inputs (joint-state and target age, reachability, admissible set)
    /// else hold = brake smoothly; (3) current λ from the elbow of the last
    /// commanded IK solution, projected on the target's elbow circle; (4)
    /// peak of the interval containing λ, with hysteresis; (5) λ moved toward
    /// it by a jerk-limited, time-optimal follower under the tuning's rate and
    /// acceleration limits, capped further so that the swing alone uses at
    /// most fixed fractions of each joint's velocity, acceleration and jerk
    /// limits (from dq/dλ, d²q/dλ², d³q/dλ³ in closed form), and
    /// kept inside the interval; (6) IK on the locked branch, then the
    /// jerk-limited 7-DOF filter with velocity and acceleration feed-forward
    /// (a feasible reference passes through exactly, so the TCP stays on the
    /// pose during a swing); (7) last safety net: finite,
    /// |q_i| ≤ q_max_i − margin, |Δq_i| ≤ v_max_i·dt.
    pub fn step(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        input: &CycleInput,
        out: &mut CycleOutput,
    ) {
        let tuning = sanitize(tuning);
        self.sweep_valid = false;
        if let Some(t) = &input.target {
            self.last_target_seq = t.seq;
        }
        // After a joint-state gap (driver or simulator restart, cable, ...)
        // the arm may be far from the last command: re-lock onto the measured
        // joints as at start-up, so the next command starts where the arm is.
        let period_ns = ((self.safety.cycle_period_s * 1e9) as i64).max(1);
        let running_ns = self.clock.advance(input.now_ns, period_ns);
        let joints_age_s = input.joints.map_or(f64::INFINITY, |js| {
            self.joints_age
                .age_s(js.seq, js.received_ns, input.now_ns, running_ns)
        });
        let target_age_s = input.target.map_or(f64::INFINITY, |t| {
            self.target_age
                .age_s(t.seq, t.received_ns, input.now_ns, running_ns)
        });
        let fresh = input.joints.filter(|js| {
            joints_age_s <= tuning.joint_state_timeout_s && plausible_joints(robot, &js.q_rad)
        });
        // Only a gap of restart length counts: after a brief late delivery the
        // measured joints lag the commands, and re-locking there would step
        // the command backwards.
        let gap_ns = self
            .stale_since_ns
            .map_or(0, |t0| running_ns.saturating_sub(t0));
        if let (true, Some(js)) = (gap_ns >= RESYNC_MIN_GAP_NS && self.branch.is_some(), fresh) {
            let q = self.filter.state().q_rad;
            if (0..7).any(|i| (js.q_rad[i] - q[i]).abs() > RESYNC_THRESHOLD_RAD) {
                self.branch = None;
                self.stats.resyncs += 1;
            }
        }
        self.stale_since_ns = match (fresh, self.stale_since_ns) {
            (Some(_), _) => None,
            (None, Some(t0)) => Some(t0),
            (None, None) => Some(running_ns),
        };
        let Some(branch) = self.branch.or_else(|| self.start_up(robot, input)) else {
            self.fill_waiting(out);
            return;
        };
        self.stats.cycles += 1;

        let result = self
            .check_inputs(&tuning, input, joints_age_s, target_age_s)
            .map(|t| self.interpolate_target(input.now_ns, t))
            .and_then(|t| self.track(robot, grid, &tuning, input.now_ns, &t, branch));
        let (state, plan) = match result {
            Ok(plan) => (ControlState::Tracking, Some(plan)),
            Err(reason) => {
                self.hold();
                (ControlState::Holding(reason), None)
            }
        };
        self.safety_net();
        self.fill(robot, branch, state, plan.as_ref(), out);
    }

    /// Locks the branch and the start configuration on the first finite joint sample.
    fn start_up(&mut self, robot: &RobotModel, input: &CycleInput) -> Option<Branch> {
        let js = input.joints?;
        if !plausible_joints(robot, &js.q_rad) {
            return None;
        }
        let branch = Branch::of_joints(&js.q_rad);
        self.branch = Some(branch);
        self.filter.reset(&js.q_rad);
        self.q_cmd = js.q_rad;
        self.q_des_prev = None;
        self.v_des_prev = None;
        self.lambda_filter.reset();
        self.selector.reset();
        if let Ok(st) = fk(robot, &js.q_rad, 0.0) {
            self.gamma_ref_prev_rad = st.params.gamma_ref_rad;
        }
        Some(branch)
    }

    /// The target to track, or why not.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: NaN must count as stale
    /// The ages \[s\] are on the running clock ([`RunningClock`]).
    fn check_inputs(
        &self,
        tuning: &TuningParams,
        input: &CycleInput,
        joints_age_s: f64,
        target_age_s: f64,
    ) -> Result<TargetSample, HoldReason> {
        // `!(age <= timeout)` is also true for NaN: fail safe.
        match &input.joints {
            Some(_) if joints_age_s <= tuning.joint_state_timeout_s => {}
            _ => return Err(HoldReason::StaleJointState),
        }
        let t = input.target.ok_or(HoldReason::NoTarget)?;
        if !(target_age_s <= tuning.target_timeout_s) {
            return Err(HoldReason::StaleTarget);
        }
        Ok(t)
    }

    /// Targets arriving slower than the cycle (a planner at 100 Hz, say) are
    /// a staircase in time; the filter would lag behind its steps. Between
    /// two samples of a stream the target is therefore interpolated (lerp of
    /// the position, slerp of the rotation) from the previous sample to the
    /// newest over one sample period — a delay of one period (10 ms at
    /// 100 Hz), exact at the end of a motion, and a no-op at 1 kHz. A jump
    /// (over [`INTERP_MAX_STEP_M`] or [`INTERP_MAX_STEP_RAD`]) or a gap over
    /// [`INTERP_MAX_PERIOD_NS`] is taken as it is. No alloc.
    fn interpolate_target(&mut self, now_ns: i64, t: TargetSample) -> TargetSample {
        if self.target_cur.is_none_or(|c| c.seq != t.seq) {
            self.target_prev = self.target_cur;
            self.target_cur = Some(t);
        }
        let Some(prev) = self.target_prev else {
            return t;
        };
        let period_ns = t.received_ns.saturating_sub(prev.received_ns);
        let dp = (t.t_base_tcp.translation.vector - prev.t_base_tcp.translation.vector).norm();
        let dr = prev.t_base_tcp.rotation.angle_to(&t.t_base_tcp.rotation);
        if !(period_ns > 0
            && period_ns <= INTERP_MAX_PERIOD_NS
            && dp <= INTERP_MAX_STEP_M
            && dr <= INTERP_MAX_STEP_RAD)
        {
            return t;
        }
        // saturating: arbitrary receive times must not overflow (found by fuzzing)
        let since_ns = now_ns.saturating_sub(t.received_ns);
        let alpha = (since_ns as f64 / period_ns as f64).clamp(0.0, 1.0);
        let (a, b) = (&prev.t_base_tcp, &t.t_base_tcp);
        let Some(rot) = a.rotation.try_slerp(&b.rotation, alpha, 1e-12) else {
            return t;
        };
        let pos = a.translation.vector.lerp(&b.translation.vector, alpha);
        TargetSample {
            t_base_tcp: nalgebra::Isometry3::from_parts(pos.into(), rot),
            ..t
        }
    }

    /// Holding: brake smoothly (or, if the command lies in the margin band,
    /// move it smoothly inside) and forget the λ history.
    fn hold(&mut self) {
        self.q_des_prev = None;
        self.v_des_prev = None;
        self.lambda_filter.reset();
        // The selector keeps its tracked peak: after a short hold (a late
        // joint state, a stale target) the node goes on with the same peak
        // instead of re-acquiring the best one and swinging the elbow
        // without hysteresis.
        let q = self.filter.state().q_rad;
        let inside = (0..7).all(|i| q[i].abs() <= self.q_box_rad[i]);
        let st = if inside {
            self.filter.brake()
        } else {
            let q_in = Joints::from_fn(|i, _| q[i].clamp(-self.q_box_rad[i], self.q_box_rad[i]));
            self.filter.track(&q_in, &Joints::zeros(), &Joints::zeros())
        };
        if st == FilterStatus::Fallback {
            self.stats.filter_fallbacks += 1;
        }
    }

    /// The tracking part of a cycle; on `Err` the caller holds. An `Err`
    /// may leave the selector history (frame) and the plan storage
    /// (`adm_set`, `joint_fns`) changed; the latter is read only through an
    /// `Ok` plan.
    fn track(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        now_ns: i64,
        target: &TargetSample,
        branch: Branch,
    ) -> Result<Plan, HoldReason> {
        let (p, trig, tri) =
            project_with_triangle(robot, &target.t_base_tcp, self.gamma_ref_prev_rad)
                .map_err(HoldReason::Unreachable)?;
        let tri = tri.map_err(HoldReason::Unreachable)?;
        let coeffs = NullSpaceCoeffs::with_trig(robot, &trig, tri);
        admissible_set_into(
            &self.limits,
            &p,
            &trig,
            &tri,
            branch,
            &mut self.adm_set,
            &mut self.joint_fns,
        )
        .map_err(HoldReason::Unreachable)?;
        let set = &self.adm_set;
        if set.is_empty() {
            return Err(HoldReason::NoAdmissibleArmAngle);
        }
        sweep(&coeffs, set, grid, &mut self.sweep);
        self.sweep_valid = true;

        // Keep the stored peak angles in step with a turning frame R.
        let r_base_ref = p.r_base_ref();
        if let Some(r_prev) = self.r_base_ref_prev {
            let m = r_prev.transpose() * r_base_ref;
            self.selector.shift_frame(m[(1, 0)].atan2(m[(0, 0)]));
        }
        self.r_base_ref_prev = Some(r_base_ref);
        self.gamma_ref_prev_rad = p.gamma_ref_rad;

        let (iv_index, lambda_now) = self.current_lambda(robot, &p)?;
        let set = &self.adm_set;
        let iv = *set
            .intervals()
            .get(iv_index)
            .ok_or(HoldReason::NoAdmissibleArmAngle)?;

        let (lambda_goal, mu_best_reachable) = select_in_interval(
            &mut self.selector,
            &self.sweep,
            &coeffs,
            (iv_index, &iv),
            lambda_now,
            now_ns,
            tuning,
        );

        let (rate_cap, accel_cap, jerk_cap) = self.swing_caps(lambda_now, tuning);
        let mut lambda_next =
            self.lambda_filter
                .step(lambda_now, lambda_goal, rate_cap, accel_cap, jerk_cap);
        if !iv.is_full_circle() && !(iv.lo_rad..=iv.hi_rad).contains(&lambda_next) {
            lambda_next = lambda_next.clamp(iv.lo_rad, iv.hi_rad);
            self.lambda_filter.reset();
        }

        let q_des = ik(robot, &p, lambda_next, branch).map_err(HoldReason::Unreachable)?;
        let q_clamped =
            Joints::from_fn(|i, _| q_des[i].clamp(-self.q_box_rad[i], self.q_box_rad[i]));
        if (0..7).any(|i| q_clamped[i] != q_des[i]) {
            self.stats.ik_clamped_cycles += 1;
        }
        let q_des = q_clamped;
        self.filter_toward(&q_des);
        Ok(Plan {
            p,
            lambda_goal_rad: lambda_goal,
            mu_best_reachable,
        })
    }

    /// The current λ and the index of the admissible interval holding it:
    /// the elbow of the last commanded IK solution (or, after start-up or
    /// a hold, of the command) projected on this target's circle, moved to
    /// the nearest admissible angle (counted) when outside every interval.
    fn current_lambda(
        &mut self,
        robot: &RobotModel,
        p: &TaskParams,
    ) -> Result<(usize, f64), HoldReason> {
        // Current λ: the elbow of the last commanded IK solution (or, after
        // start-up/hold, of the command) projected on this target's circle.
        // Using the IK solution rather than the filtered command keeps the
        // filter's lag out of the λ dynamics.
        let q_ref = self.q_des_prev.unwrap_or(self.filter.state().q_rad);
        let lambda_now = arm_angle_of_elbow(robot, p, &elbow_position_of(robot, &q_ref))
            .or_else(|| {
                fk(robot, &q_ref, p.gamma_ref_rad)
                    .ok()
                    .map(|s| s.lambda_rad)
            })
            .unwrap_or(0.0);
        let set = &self.adm_set;
        match set.containing(lambda_now) {
            Some(i) => Ok((
                i,
                set.intervals()
                    .get(i)
                    .and_then(|iv| iv.unwrap_into(lambda_now))
                    .unwrap_or(lambda_now),
            )),
            None => {
                let (i, l) = set
                    .nearest(lambda_now)
                    .ok_or(HoldReason::NoAdmissibleArmAngle)?;
                self.stats.lambda_projections += 1;
                self.lambda_filter.reset();
                self.selector.reset();
                Ok((i, l))
            }
        }
    }

    /// Feeds the IK reference to the joint filter, with feed-forward
    /// velocity and acceleration by backward differences; a jump (faster
    /// than the velocity limits) carries none.
    fn filter_toward(&mut self, q_des: &Joints) {
        let dt = self.safety.cycle_period_s;
        let q_des = *q_des;
        let (v_ff, a_ff) = match self.q_des_prev {
            Some(prev) => {
                let v = (q_des - prev) / dt;
                if (0..7).all(|i| v[i].abs() <= self.v_max_rad_s[i]) {
                    let a = match self.v_des_prev {
                        Some(vp) => (v - vp) / dt,
                        None => Joints::zeros(),
                    };
                    (v, a)
                } else {
                    (Joints::zeros(), Joints::zeros())
                }
            }
            None => (Joints::zeros(), Joints::zeros()),
        };
        if self.filter.track(&q_des, &v_ff, &a_ff) == FilterStatus::Fallback {
            self.stats.filter_fallbacks += 1;
        }
        self.v_des_prev = Some(v_ff);
        self.q_des_prev = Some(q_des);
    }

    /// [`swing_caps`] at λ for this cycle's joint functions.
    fn swing_caps(&self, lambda_rad: f64, tuning: &TuningParams) -> (f64, f64, f64) {
        swing_caps(
            &self.joint_fns,
            lambda_rad,
            tuning,
            &self.v_max_rad_s,
            &self.a_max_rad_s2,
            &self.j_max_rad_s3,
        )
    }

    /// Last safety net on the filter output: finite, inside the margin box
    /// (or no farther out than the last command, for a start in the margin
    /// band), and |Δq_i| ≤ v_max_i·dt from the last command. The box clamp
    /// moves a value toward the last command and the step clamp keeps it
    /// between the two, so neither can undo the other.
    fn safety_net(&mut self) {
        let dt = self.safety.cycle_period_s;
        let mut s = *self.filter.state();
        let mut clamped = false;
        let (mut pos_hit, mut vel_hit) = (false, false);
        for i in 0..7 {
            let last = self.q_cmd[i];
            let mut q = s.q_rad[i];
            if !q.is_finite() {
                q = last;
            }
            let hi = self.q_box_rad[i].max(last);
            let lo = (-self.q_box_rad[i]).min(last);
            let step_max = self.v_max_rad_s[i] * dt;
            let q_in = q.clamp(lo, hi);
            pos_hit |= q_in != q;
            vel_hit |= (q_in - last).abs() > step_max;
            // exactly q_in when no step clamp is needed (last + (q − last) may round)
            let q_safe = if (q_in - last).abs() <= step_max {
                q_in
            } else {
                last + (q_in - last).clamp(-step_max, step_max)
            };
            if q_safe != s.q_rad[i] {
                clamped = true;
                s.q_rad[i] = q_safe;
                s.v_rad_s[i] = (q_safe - last) / dt;
                s.a_rad_s2[i] = 0.0;
            }
            if !s.v_rad_s[i].is_finite() {
                s.v_rad_s[i] = 0.0;
                clamped = true;
            }
        }
        if clamped {
            self.stats.clamped_cycles += 1;
            self.stats.clamped_position += pos_hit as u64;
            self.stats.clamped_velocity += vel_hit as u64;
            self.filter.set_state(&s);
        }
        self.q_cmd = s.q_rad;
    }

    fn fill_waiting(&self, out: &mut CycleOutput) {
        *out = CycleOutput {
            switches: self.selector.switches(),
            target_seq: self.last_target_seq,
            ..CycleOutput::default()
        };
    }

    fn fill(
        &self,
        robot: &RobotModel,
        branch: Branch,
        state: ControlState,
        plan: Option<&Plan>,
        out: &mut CycleOutput,
    ) {
        let q = self.q_cmd;
        let (lambda_rad, lambda_goal_rad, mu_best_reachable, intervals) = match plan {
            Some(pl) => {
                let l = arm_angle_of_elbow(robot, &pl.p, &elbow_position_of(robot, &q))
                    .unwrap_or(f64::NAN);
                (l, pl.lambda_goal_rad, pl.mu_best_reachable, self.adm_set)
            }
            None => (f64::NAN, f64::NAN, f64::NAN, AdmissibleSet::default()),
        };
        let global = if plan.is_some() {
            self.sweep.global_peak()
        } else {
            None
        };
        *out = CycleOutput {
            command_rad: Some(q),
            command_velocity_rad_s: self.filter.state().v_rad_s,
            state,
            lambda_rad,
            lambda_goal_rad,
            mu: mu_from_joints(robot, &q),
            mu_best_reachable,
            mu_best_global: global.map_or(f64::NAN, |g| g.mu),
            lambda_best_global_rad: global.map_or(f64::NAN, |g| g.lambda_rad),
            branch,
            intervals,
            switches: self.selector.switches(),
            target_seq: self.last_target_seq,
            tracking: TrackingStatus::default(),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::JointSample;
    use crate::kinematics::surject;

    fn home() -> Joints {
        Joints::from([0.0, 0.5, 0.0, -1.0, 0.0, 0.6, 0.0])
    }

    #[test]
    fn waits_then_starts_without_jump() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let grid = SweepGrid::one_degree();
        let mut c = Controller::new(&robot, SafetyParams::default());
        let mut out = CycleOutput::default();
        let tuning = TuningParams::default();
        let mut input = CycleInput {
            now_ns: 0,
            target: None,
            joints: None,
        };
        c.step(&robot, &grid, &tuning, &input, &mut out);
        assert_eq!(out.state, ControlState::Waiting);
        assert!(out.command_rad.is_none());
        input.joints = Some(JointSample {
            q_rad: home(),
            received_ns: 0,
            seq: 1,
        });
        input.now_ns = 1_000_000;
        c.step(&robot, &grid, &tuning, &input, &mut out);
        assert_eq!(out.state, ControlState::Holding(HoldReason::NoTarget));
        assert_eq!(out.command_rad, Some(home()));
        // a target at the current pose: tracking, no jump
        let st = fk(&robot, &home(), 0.0).unwrap();
        let t = surject(&robot, &st.params);
        input.target = Some(TargetSample {
            t_base_tcp: t,
            received_ns: 1_000_000,
            seq: 1,
        });
        for k in 2..100 {
            input.now_ns = k * 1_000_000;
            input.joints = Some(JointSample {
                q_rad: home(),
                received_ns: input.now_ns,
                seq: k as u64,
            });
            c.step(&robot, &grid, &tuning, &input, &mut out);
            assert_eq!(out.state, ControlState::Tracking);
        }
        assert!(out.command_rad.is_some());
        assert!(c.last_sweep().is_some());
    }
}
