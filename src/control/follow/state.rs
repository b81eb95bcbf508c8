//! The follower's constants, state and construction, and its accessors.

use crate::control::horizon::LambdaPlan;
use crate::control::motion::LimitShares;
use crate::control::path::PathBuffer;
use crate::control::reposition::JointMove;
use crate::control::selection::PeakSelector;
use crate::control::step::{RunningClock, SampleAge, RESYNC_THRESHOLD_RAD};
use crate::control::trajectory::LambdaFilter;
use crate::control::{HoldReason, SafetyParams, TrackingStatus};
use crate::kinematics::admissible::{JointFunctions, PositionLimits};
use crate::kinematics::rotation::wrap_angle;
use crate::kinematics::{AdmissibleSet, Branch, Joints, RobotModel, SweepResult, TaskParams};
use nalgebra::{Isometry3, Matrix3};

/// Distance \[rad\] the commands keep from the configurations where the
/// locked branch is singular (q2, q4 or q6 = 0); a start closer than this
/// to one of them locks that joint's standard side.
pub const BRANCH_EDGE_MARGIN_RAD: f64 = 0.05;

/// Distance \[rad\] the planned steps keep inside the position range.
pub(super) const PLAN_POSITION_MARGIN_RAD: f64 = 1e-6;

/// Highest speed along the path \[m/s of path length\] (a jump in the target
/// is followed as a straight path at no more than this).
pub const PATH_SPEED_MAX_M_S: f64 = 1.0;

/// A target sample farther from the one before (path length, \[m\]) than
/// this speed \[m/s\] times the time between them plus [`JUMP_MIN_M`] is a
/// jump: a new goal with no path to it, reached by a joint-space move
/// ([`crate::control::reposition`]).
pub const JUMP_SPEED_M_S: f64 = 2.0;

/// See [`JUMP_SPEED_M_S`] \[m\].
pub const JUMP_MIN_M: f64 = 0.002;

/// Samples further apart in time than this \[s\] are not one stream: the
/// later one is a jump unless it is within [`JUMP_MIN_M`] of the earlier.
pub const STREAM_GAP_MAX_S: f64 = 0.5;

/// A target sample closer than this \[m of path length\] to the path's
/// newest one is held back: sample-to-sample noise below it does not
/// become part of the path.
pub const PATH_DEADBAND_M: f64 = 1e-3;

/// A held-back sample joins the path once the stream has stayed within
/// [`PATH_DEADBAND_M`] of the path's end this long \[s\] (so a target that
/// stops is reached exactly).
pub const SETTLE_S: f64 = 0.05;

/// How long \[s\] the controller holds at the measured joints after the
/// following error tripped, before it takes targets again.
pub const FOLLOWING_ERROR_HOLD_S: f64 = 1.0;

/// How long \[s\] the measured joints may stay beyond the following-error
/// bound (the command stopped meanwhile) before the controller re-locks
/// onto them.
pub const FOLLOWING_ERROR_TRIP_S: f64 = 0.5;

/// Oldest plan \[s\] the follower takes its λ goal from: a planner that
/// stopped replanning hands the goal back to the greedy rule.
pub const PLAN_MAX_AGE_S: f64 = 0.2;

/// How far ahead \[s\] of the nearest plan sample the follower looks for
/// the planned λ's next turn, its goal ([`LambdaPlan::lambda_turn`]).
pub const PLAN_LOOK_AHEAD_S: f64 = 1.0;

/// Oldest joint sample \[s\] the following error is judged on.
pub(super) const FOLLOWING_SAMPLE_AGE_MAX_S: f64 = 0.02;

/// Largest joint step \[rad\] of a command that counts as at rest.
pub(super) const REST_STEP_RAD: f64 = 1e-7;

/// Time \[s\] in which a lag behind the target's schedule is to be made up.
pub const CATCH_UP_TIME_S: f64 = 0.1;

/// Longest delay \[s\] behind the newest target that the schedule keeps (the
/// stream's period, so that the path ahead is known).
pub const SCHEDULE_DELAY_MAX_S: f64 = 0.1;

/// Share of each joint's acceleration limit that braking along the path
/// may use (the rest is left to λ and to the path's curvature).
pub(super) const PATH_DECEL_SHARE: f64 = 0.6;

/// Highest deceleration along the path \[m/s²\] the braking reserves assume.
pub(super) const PATH_DECEL_MAX_M_S2: f64 = 20.0;

/// Per-sample decay of the stream period's peak hold.
pub(super) const STREAM_PERIOD_DECAY: f64 = 0.995;

/// The schedule runs this many stream periods behind the newest target.
pub(super) const SCHEDULE_DELAY_PERIODS: f64 = 1.5;

/// Cycles without progress (while the target is ahead) before the state is
/// `blocked`.
pub const BLOCKED_AFTER_CYCLES: u32 = 100;

/// While blocked, a target that comes back within this distance \[m of path
/// length\] of the arm's pose starts the path anew from there (the chord to
/// it is then within a few µm of any smooth path through both).
pub const RESUME_WITHIN_M: f64 = 0.005;

/// Largest rate \[rad/s\] and acceleration [rad/s²] of λ (relative to the
/// elbow held still) the step problem considers: a bound on the
/// linearization's reach, far above what the joints allow in practice.
pub(super) const LAMBDA_RATE_BOUND_RAD_S: f64 = 3.0;
pub(super) const LAMBDA_ACCEL_BOUND_RAD_S2: f64 = 30.0;

/// Share of each joint's acceleration limit the path's curvature may take
/// at the current speed (joint acceleration ṡ²·∂²q/∂s²).
pub(super) const CURVATURE_SHARE: f64 = 0.35;

/// Probe distance \[m of path\] for ∂q/∂s when the path is at rest.
pub(super) const PROBE_MIN_M: f64 = 1e-5;

/// Look-ahead points (fractions of the braking distance) checked in turn,
/// one per cycle.
pub(super) const LOOKAHEAD_FRACTIONS: [f64; 3] = [0.35, 0.7, 1.2];

/// Shortest look-ahead distance \[m of path\].
pub(super) const LOOKAHEAD_MIN_M: f64 = 0.002;

/// Most re-solves of a step whose real joint motion left a band.
pub(super) const LINEARIZATION_ITERATIONS: usize = 4;

/// Relaxations of the acceleration bands tried, in order, when no step
/// fits the planned shares (∞: velocity and position only).
pub(super) const ACCEL_RELAXATIONS: [f64; 3] = [4.0, 16.0, f64::INFINITY];

/// Counters of rare events, for diagnostics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct FollowerStats {
    /// Cycles run (excluding [`ControlState::Waiting`](crate::control::ControlState::Waiting)).
    pub cycles: u64,
    /// Cycles in which the final position/velocity clamp changed the command
    /// (the command then leaves the path; should stay 0).
    pub clamped_cycles: u64,
    /// Of those, cycles in which some joint was outside q_max − margin.
    pub clamped_position: u64,
    /// Of those, cycles in which some joint stepped faster than v_max.
    pub clamped_velocity: u64,
    /// Re-locks onto the measured joints after a joint-state gap.
    pub resyncs: u64,
    /// Cycles whose step needed the acceleration bands relaxed (the joints'
    /// acceleration limits may then be exceeded; should stay 0).
    pub accel_relaxed_cycles: u64,
    /// Cycles in which no step fitted even the velocity and position limits
    /// (the command then moves toward the path's configuration within the
    /// velocity limits only).
    pub infeasible_cycles: u64,
    /// Cycles in which IK failed at the chosen path point (the command stays).
    pub ik_failures: u64,
    /// Cycles in which the motion was slower than the target's schedule.
    pub slowed_cycles: u64,
    /// Cycles blocked on the path.
    pub blocked_cycles: u64,
    /// Re-solves of a step after its real joint motion left a band (the
    /// linearization's error, large next to singularities).
    pub step_corrections: u64,
    /// Target samples not added to the path (unreachable, or no admissible
    /// arm angle on the locked branch).
    pub rejected_targets: u64,
    /// Joint-space moves started for a target that jumped.
    pub repositions: u64,
    /// Times the following error tripped (measured joints too far from the
    /// command).
    pub following_errors: u64,
    /// Cycles whose λ goal came from a plan ([`PathFollower::set_plan`]).
    pub planned_cycles: u64,
}

/// A look-ahead point: path length \[m\] and the highest path speed \[m/s\]
/// the joints' velocity limits allow there with the elbow held (0:
/// unreachable).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Lookahead {
    pub(super) s_m: f64,
    pub(super) speed_max_m_s: f64,
    pub(super) valid: bool,
}

/// The redundancy-resolution controller. Construct once; then call
/// [`PathFollower::step`] every cycle.
pub struct PathFollower {
    pub(super) safety: SafetyParams,
    /// |q_i| ≤ q_box_i = q_max_i − margin \[rad\].
    pub(super) q_box_rad: [f64; 7],
    /// The range each joint's steps keep to \[rad\]: the box, and on the
    /// locked branch's side of the singular configurations (q2, q4, q6 = 0)
    /// by [`BRANCH_EDGE_MARGIN_RAD`], where the branch's IK turns a joint by
    /// π at once.
    pub(super) q_range_rad: [(f64, f64); 7],
    /// The same limits with their sines and cosines, for the admissible set.
    pub(super) limits: PositionLimits,
    pub(super) v_max_rad_s: [f64; 7],
    pub(super) a_max_rad_s2: [f64; 7],
    pub(super) j_max_rad_s3: [f64; 7],
    pub(super) shares: LimitShares,
    /// Locked at the first joint sample.
    pub(super) branch: Option<Branch>,
    pub(super) selector: PeakSelector,
    /// Shapes the wanted λ motion toward the goal.
    pub(super) lambda_filter: LambdaFilter,
    /// The target's path and the controller's position on it \[m\].
    pub(super) path: PathBuffer,
    pub(super) s_m: f64,
    /// Last step along the path \[m\].
    pub(super) ds_prev_m: f64,
    /// Last step of λ \[rad\] (relative to the elbow held still).
    pub(super) dlambda_prev_rad: f64,
    /// The goal-seeking part of λ's last rate \[rad/s\].
    pub(super) lambda_goal_rate_prev: f64,
    /// The least joint motion per path length \[rad/m\] of the last cycle.
    pub(super) a_prev: Option<Joints>,
    /// The configuration at the current path point and λ (IK), which the
    /// command equals unless the safety net acted.
    pub(super) q_path: Joints,
    /// Task parameters of the current path point, and λ there \[rad\].
    pub(super) p_cur: Option<TaskParams>,
    pub(super) lambda_rad: f64,
    /// λ goal \[rad\] in the frame of `p_cur`.
    pub(super) lambda_goal_rad: f64,
    pub(super) mu_best_reachable: f64,
    /// What the command is to be this cycle (before the safety net): the
    /// path's configuration, or a joint-space move's.
    pub(super) q_want: Joints,
    /// A joint-space move to a target that jumped, under way.
    pub(super) joint_move: Option<JointMove>,
    /// A target that jumped (pose, time on the schedule \[s\]), waiting for
    /// the arm to come to rest.
    pub(super) pending_jump: Option<(Isometry3<f64>, f64)>,
    /// The samples within the deadband of the path's end since the last one
    /// added, and since when \[s\].
    pub(super) held_back: HeldBack,
    pub(super) held_since_s: f64,
    /// Schedule time \[s\] of the last sample added to the path.
    pub(super) last_push_t_s: Option<f64>,
    /// The last command output \[rad\] and its last step \[rad\].
    pub(super) q_cmd: Joints,
    pub(super) d_prev: Joints,
    pub(super) gamma_ref_prev_rad: f64,
    pub(super) r_base_ref_prev: Option<Matrix3<f64>>,
    pub(super) sweep: SweepResult,
    pub(super) sweep_valid: bool,
    /// The admissible set at the current path point and its joint functions.
    pub(super) adm_set: AdmissibleSet,
    pub(super) joint_fns: JointFunctions,
    /// Scratch for checking new targets.
    pub(super) check_set: AdmissibleSet,
    pub(super) check_fns: JointFunctions,
    pub(super) lookahead: [Lookahead; 3],
    pub(super) lookahead_next: usize,
    pub(super) blocked_for: u32,
    pub(super) last_target_seq: u64,
    /// The seq of the last target handled, and why it was rejected, if it was.
    pub(super) ingested_seq: Option<u64>,
    pub(super) rejected: Option<HoldReason>,
    /// Time origin of the path's schedule [ns, wall clock].
    pub(super) origin_ns: i64,
    /// Estimated period of the target stream \[s\].
    pub(super) stream_period_s: f64,
    pub(super) last_target_received_ns: Option<i64>,
    /// Since when [ns, running clock] no fresh joint state has arrived
    /// (`None`: fresh now).
    pub(super) stale_since_ns: Option<i64>,
    /// The controller's running clock \[ns\]; see [`RunningClock`].
    pub(super) clock: RunningClock,
    /// Ages of the latest joint and target samples on that clock.
    pub(super) joints_age: SampleAge,
    pub(super) target_age: SampleAge,
    pub(super) tracking: TrackingStatus,
    pub(super) stats: FollowerStats,
    /// Until when [ns, running clock] the controller holds after a
    /// following error.
    pub(super) following_hold_until_ns: Option<i64>,
    /// Since when [ns, running clock] the measured joints have been beyond
    /// the following-error bound.
    pub(super) following_over_since_ns: Option<i64>,
    /// Until when [ns, running clock] the following error allows the
    /// braking distance after a joint-state gap, and that allowance \[rad\].
    pub(super) following_grace_until_ns: Option<i64>,
    pub(super) return_allow_rad: [f64; 7],
    /// The latest plan handed over, and the sample last found nearest.
    pub(super) plan: Box<LambdaPlan>,
    pub(super) plan_hint: Option<usize>,
}

impl core::fmt::Debug for PathFollower {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PathFollower")
            .field("branch", &self.branch)
            .field("q_cmd", &self.q_cmd)
            .field("s_m", &self.s_m)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// Where a step leads: the path point's task parameters (with their
/// trigonometry and elbow triangle), the arm angle and the configuration.
pub(super) struct Realized {
    pub(super) p: TaskParams,
    pub(super) trig: crate::kinematics::tsp::ParamTrig,
    pub(super) tri: crate::kinematics::ElbowTriangle,
    pub(super) lambda: f64,
    pub(super) q: Joints,
}

/// The samples held back within the deadband, summed relative to the path's
/// newest pose (translation, rotation vector): their mean is the pose that
/// joins the path, so that noise below the deadband averages out.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct HeldBack {
    n: u32,
    sum_m: nalgebra::Vector3<f64>,
    sum_rotvec_rad: nalgebra::Vector3<f64>,
    sum_t_s: f64,
}

impl HeldBack {
    pub(super) fn clear(&mut self) {
        *self = HeldBack::default();
    }

    pub(super) fn is_empty(&self) -> bool {
        self.n == 0
    }

    pub(super) fn add(&mut self, reference: &Isometry3<f64>, pose: &Isometry3<f64>, t_s: f64) {
        self.n += 1;
        self.sum_m += pose.translation.vector - reference.translation.vector;
        self.sum_rotvec_rad += (reference.rotation.inverse() * pose.rotation).scaled_axis();
        self.sum_t_s += t_s;
    }

    /// The mean pose and time, relative to the same `reference`.
    pub(super) fn mean(&self, reference: &Isometry3<f64>) -> Option<(Isometry3<f64>, f64)> {
        if self.n == 0 {
            return None;
        }
        let k = 1.0 / f64::from(self.n);
        let rot = reference.rotation
            * nalgebra::UnitQuaternion::from_scaled_axis(self.sum_rotvec_rad * k);
        let pos = reference.translation.vector + self.sum_m * k;
        Some((
            Isometry3::from_parts(nalgebra::Translation3::from(pos), rot),
            self.sum_t_s * k,
        ))
    }
}

/// Joint differences wrapped to (−π, π] (IK returns wrapped angles).
#[inline]
pub(super) fn joint_diff(a: &Joints, b: &Joints) -> Joints {
    Joints::from_fn(|i, _| wrap_angle(a[i] - b[i]))
}

/// Position \[m\] and orientation \[rad\] distance between two poses.
#[inline]
pub(super) fn pose_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

impl PathFollower {
    /// A controller for `robot` with the given safety parameters (invalid
    /// values are replaced by the defaults). Allocates once (the λ
    /// follower, the plan's slot); afterwards [`PathFollower::step`] and
    /// [`PathFollower::set_plan`] never allocate.
    pub fn new(robot: &RobotModel, safety: SafetyParams) -> PathFollower {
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
            following_error_rad: core::array::from_fn(|i| {
                let e = safety.following_error_rad[i];
                if e.is_finite() && e > 0.0 {
                    e
                } else {
                    d.following_error_rad[i]
                }
            }),
        };
        let q_box_rad = robot
            .limits
            .position_rad
            .map(|q| (q - safety.limit_margin_rad).max(0.0));
        PathFollower {
            safety,
            q_box_rad,
            q_range_rad: core::array::from_fn(|i| (-q_box_rad[i], q_box_rad[i])),
            limits: PositionLimits::new(robot, safety.limit_margin_rad),
            v_max_rad_s: robot.limits.velocity_rad_s,
            a_max_rad_s2: robot.limits.acceleration_rad_s2,
            j_max_rad_s3: robot.limits.jerk_rad_s3,
            shares: LimitShares::default(),
            branch: None,
            selector: PeakSelector::new(),
            lambda_filter: LambdaFilter::new(safety.cycle_period_s),
            path: PathBuffer::default(),
            s_m: 0.0,
            ds_prev_m: 0.0,
            dlambda_prev_rad: 0.0,
            a_prev: None,
            lambda_goal_rate_prev: 0.0,
            q_path: Joints::zeros(),
            p_cur: None,
            lambda_rad: 0.0,
            lambda_goal_rad: 0.0,
            mu_best_reachable: f64::NAN,
            q_want: Joints::zeros(),
            joint_move: None,
            pending_jump: None,
            held_back: HeldBack::default(),
            held_since_s: 0.0,
            last_push_t_s: None,
            q_cmd: Joints::zeros(),
            d_prev: Joints::zeros(),
            gamma_ref_prev_rad: 0.0,
            r_base_ref_prev: None,
            sweep: SweepResult::default(),
            sweep_valid: false,
            adm_set: AdmissibleSet::default(),
            joint_fns: JointFunctions::ZERO,
            check_set: AdmissibleSet::default(),
            check_fns: JointFunctions::ZERO,
            lookahead: [Lookahead::default(); 3],
            lookahead_next: 0,
            blocked_for: 0,
            last_target_seq: 0,
            ingested_seq: None,
            rejected: None,
            origin_ns: 0,
            stream_period_s: 0.0,
            last_target_received_ns: None,
            stale_since_ns: None,
            clock: RunningClock::default(),
            joints_age: SampleAge::default(),
            target_age: SampleAge::default(),
            tracking: TrackingStatus::default(),
            stats: FollowerStats::default(),
            following_hold_until_ns: None,
            following_over_since_ns: None,
            following_grace_until_ns: None,
            return_allow_rad: [RESYNC_THRESHOLD_RAD; 7],
            plan: Box::default(),
            plan_hint: None,
        }
    }

    /// Hands over a plan of the arm angle along the path ahead
    /// ([`crate::control::horizon`]): while it is fresh (made within
    /// [`PLAN_MAX_AGE_S`] of the cycle), of the locked branch and the path
    /// point is on it, the λ goal is where the plan's λ next turns, within
    /// [`PLAN_LOOK_AHEAD_S`] of the nearest sample, where that is inside the
    /// admissible interval holding λ; otherwise the greedy peak. Copies it
    /// (no alloc).
    pub fn set_plan(&mut self, plan: &LambdaPlan) {
        if plan.id != self.plan.id {
            self.plan_hint = None;
        }
        *self.plan = *plan;
    }

    /// Drops the plan: the λ goal is the greedy peak again.
    pub fn clear_plan(&mut self) {
        self.plan.id = 0;
        self.plan.len = 0;
        self.plan_hint = None;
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
    /// `grid` passed to [`PathFollower::step`], NaN where inadmissible), or
    /// `None` if the last cycle did not. No alloc.
    #[inline]
    pub fn last_sweep(&self) -> Option<&SweepResult> {
        self.sweep_valid.then_some(&self.sweep)
    }

    /// Rate of the arm angle \[rad/s\] relative to the elbow held still, as
    /// last commanded.
    #[inline]
    pub fn lambda_rate_rad_s(&self) -> f64 {
        self.dlambda_prev_rad / self.safety.cycle_period_s
    }

    /// The configuration \[rad\] at the current path point and arm angle (the
    /// command, unless the safety net acted); `None` before start-up.
    #[inline]
    pub fn last_ik_solution(&self) -> Option<Joints> {
        self.p_cur.map(|_| self.q_path)
    }

    /// The path being followed and the position on it \[m\].
    #[inline]
    pub fn path(&self) -> (&PathBuffer, f64) {
        (&self.path, self.s_m)
    }

    /// Rare-event counters.
    #[inline]
    pub fn stats(&self) -> FollowerStats {
        self.stats
    }
}
