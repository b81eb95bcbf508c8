//! A path-following controller (same inputs and outputs as
//! [`super::step::Controller`], which the node runs; this one is not in the
//! node yet): the target stream as a path → the arm angle's goal with
//! hysteresis → the largest step along the path and toward that goal that
//! the joint limits allow → IK on the locked branch (the online redundancy
//! resolution of Sec. 5.2, with the admissible intervals of Sec. 3.5 and the
//! sweep of Sec. 5.2.1).
//!
//! The tool's pose is a hard constraint: every command is IK(x(s), λ) at a
//! point x(s) of the target's path ([`super::path`]). The arm angle λ and
//! the pace along the path are the only freedoms; both are chosen each
//! cycle by [`super::motion`] inside every joint's position (with a braking
//! reserve), velocity and acceleration limits. When the limits cannot keep
//! the target's pace the command falls behind on the path and catches up
//! later; when an interval closes ahead it stops on the path.
//!
//! [`PathFollower::step`] is pure: no allocation, no locks, no I/O, no clock
//! (time comes in as [`CycleInput::now_ns`]), no panics. All state is fixed
//! size and built in [`PathFollower::new`].

use super::horizon::{LambdaPlan, ON_PLAN_MAX_M};
use super::motion::{
    braking_capability, step_interval, JointBand, JointStepLimits, LimitKind, LimitShares, Step,
    StepProblem,
};
use super::path::{chord_length_m, PathBuffer, MIN_SEGMENT_M};
use super::reposition::JointMove;
use super::selection::PeakSelector;
use super::step::{
    plausible_joints, sanitize, select_in_interval, swing_caps, RunningClock, SampleAge,
    RESYNC_MIN_GAP_NS, RESYNC_THRESHOLD_RAD,
};
use super::trajectory::LambdaFilter;
use super::{
    ControlState, CycleInput, CycleOutput, HoldReason, Limiter, SafetyParams, TargetSample,
    TrackingMode, TrackingStatus, TuningParams,
};
use crate::kinematics::admissible::{admissible_set_into, JointFunctions, PositionLimits};
use crate::kinematics::fk::{arm_angle_of_elbow, elbow_position_base_m, fk};
use crate::kinematics::rotation::wrap_angle;
use crate::kinematics::sweep::sweep;
use crate::kinematics::{
    ik, mu_from_joints, project_with_triangle, AdmissibleSet, Branch, Joints, NullSpaceCoeffs,
    RobotModel, SweepGrid, SweepResult, TaskParams,
};
use nalgebra::{Isometry3, Matrix3};

/// Distance \[rad\] the commands keep from the configurations where the
/// locked branch is singular (q2, q4 or q6 = 0); a start closer than this
/// to one of them locks that joint's standard side.
pub const BRANCH_EDGE_MARGIN_RAD: f64 = 0.05;

/// Distance \[rad\] the planned steps keep inside the position range.
const PLAN_POSITION_MARGIN_RAD: f64 = 1e-6;

/// Highest speed along the path \[m/s of path length\] (a jump in the target
/// is followed as a straight path at no more than this).
pub const PATH_SPEED_MAX_M_S: f64 = 1.0;

/// A target sample farther from the one before (path length, \[m\]) than
/// this speed \[m/s\] times the time between them plus [`JUMP_MIN_M`] is a
/// jump: a new goal with no path to it, reached by a joint-space move
/// ([`super::reposition`]).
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
const FOLLOWING_SAMPLE_AGE_MAX_S: f64 = 0.02;

/// Largest joint step \[rad\] of a command that counts as at rest.
const REST_STEP_RAD: f64 = 1e-7;

/// Time \[s\] in which a lag behind the target's schedule is to be made up.
pub const CATCH_UP_TIME_S: f64 = 0.1;

/// Longest delay \[s\] behind the newest target that the schedule keeps (the
/// stream's period, so that the path ahead is known).
pub const SCHEDULE_DELAY_MAX_S: f64 = 0.1;

/// Share of each joint's acceleration limit that braking along the path
/// may use (the rest is left to λ and to the path's curvature).
const PATH_DECEL_SHARE: f64 = 0.6;

/// Highest deceleration along the path \[m/s²\] the braking reserves assume.
const PATH_DECEL_MAX_M_S2: f64 = 20.0;

/// Per-sample decay of the stream period's peak hold.
const STREAM_PERIOD_DECAY: f64 = 0.995;

/// The schedule runs this many stream periods behind the newest target.
const SCHEDULE_DELAY_PERIODS: f64 = 1.5;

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
const LAMBDA_RATE_BOUND_RAD_S: f64 = 3.0;
const LAMBDA_ACCEL_BOUND_RAD_S2: f64 = 30.0;

/// Share of each joint's acceleration limit the path's curvature may take
/// at the current speed (joint acceleration ṡ²·∂²q/∂s²).
const CURVATURE_SHARE: f64 = 0.35;

/// Probe distance \[m of path\] for ∂q/∂s when the path is at rest.
const PROBE_MIN_M: f64 = 1e-5;

/// Look-ahead points (fractions of the braking distance) checked in turn,
/// one per cycle.
const LOOKAHEAD_FRACTIONS: [f64; 3] = [0.35, 0.7, 1.2];

/// Shortest look-ahead distance \[m of path\].
const LOOKAHEAD_MIN_M: f64 = 0.002;

/// Most re-solves of a step whose real joint motion left a band.
const LINEARIZATION_ITERATIONS: usize = 4;

/// Relaxations of the acceleration bands tried, in order, when no step
/// fits the planned shares (∞: velocity and position only).
const ACCEL_RELAXATIONS: [f64; 3] = [4.0, 16.0, f64::INFINITY];

/// Counters of rare events, for diagnostics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct FollowerStats {
    /// Cycles run (excluding [`ControlState::Waiting`]).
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
struct Lookahead {
    s_m: f64,
    speed_max_m_s: f64,
    valid: bool,
}

/// The redundancy-resolution controller. Construct once; then call
/// [`PathFollower::step`] every cycle.
pub struct PathFollower {
    safety: SafetyParams,
    /// |q_i| ≤ q_box_i = q_max_i − margin \[rad\].
    q_box_rad: [f64; 7],
    /// The range each joint's steps keep to \[rad\]: the box, and on the
    /// locked branch's side of the singular configurations (q2, q4, q6 = 0)
    /// by [`BRANCH_EDGE_MARGIN_RAD`], where the branch's IK turns a joint by
    /// π at once.
    q_range_rad: [(f64, f64); 7],
    /// The same limits with their sines and cosines, for the admissible set.
    limits: PositionLimits,
    v_max_rad_s: [f64; 7],
    a_max_rad_s2: [f64; 7],
    j_max_rad_s3: [f64; 7],
    shares: LimitShares,
    /// Locked at the first joint sample.
    branch: Option<Branch>,
    selector: PeakSelector,
    /// Shapes the wanted λ motion toward the goal.
    lambda_filter: LambdaFilter,
    /// The target's path and the controller's position on it \[m\].
    path: PathBuffer,
    s_m: f64,
    /// Last step along the path \[m\].
    ds_prev_m: f64,
    /// Last step of λ \[rad\] (relative to the elbow held still).
    dlambda_prev_rad: f64,
    /// The goal-seeking part of λ's last rate \[rad/s\].
    lambda_goal_rate_prev: f64,
    /// The least joint motion per path length \[rad/m\] of the last cycle.
    a_prev: Option<Joints>,
    /// The configuration at the current path point and λ (IK), which the
    /// command equals unless the safety net acted.
    q_path: Joints,
    /// Task parameters of the current path point, and λ there \[rad\].
    p_cur: Option<TaskParams>,
    lambda_rad: f64,
    /// λ goal \[rad\] in the frame of `p_cur`.
    lambda_goal_rad: f64,
    mu_best_reachable: f64,
    /// What the command is to be this cycle (before the safety net): the
    /// path's configuration, or a joint-space move's.
    q_want: Joints,
    /// A joint-space move to a target that jumped, under way.
    joint_move: Option<JointMove>,
    /// A target that jumped (pose, time on the schedule \[s\]), waiting for
    /// the arm to come to rest.
    pending_jump: Option<(Isometry3<f64>, f64)>,
    /// The samples within the deadband of the path's end since the last one
    /// added, and since when \[s\].
    held_back: HeldBack,
    held_since_s: f64,
    /// Schedule time \[s\] of the last sample added to the path.
    last_push_t_s: Option<f64>,
    /// The last command output \[rad\] and its last step \[rad\].
    q_cmd: Joints,
    d_prev: Joints,
    gamma_ref_prev_rad: f64,
    r_base_ref_prev: Option<Matrix3<f64>>,
    sweep: SweepResult,
    sweep_valid: bool,
    /// The admissible set at the current path point and its joint functions.
    adm_set: AdmissibleSet,
    joint_fns: JointFunctions,
    /// Scratch for checking new targets.
    check_set: AdmissibleSet,
    check_fns: JointFunctions,
    lookahead: [Lookahead; 3],
    lookahead_next: usize,
    blocked_for: u32,
    last_target_seq: u64,
    /// The seq of the last target handled, and why it was rejected, if it was.
    ingested_seq: Option<u64>,
    rejected: Option<HoldReason>,
    /// Time origin of the path's schedule [ns, wall clock].
    origin_ns: i64,
    /// Estimated period of the target stream \[s\].
    stream_period_s: f64,
    last_target_received_ns: Option<i64>,
    /// Since when [ns, running clock] no fresh joint state has arrived
    /// (`None`: fresh now).
    stale_since_ns: Option<i64>,
    /// The controller's running clock \[ns\]; see [`RunningClock`].
    clock: RunningClock,
    /// Ages of the latest joint and target samples on that clock.
    joints_age: SampleAge,
    target_age: SampleAge,
    tracking: TrackingStatus,
    stats: FollowerStats,
    /// Until when [ns, running clock] the controller holds after a
    /// following error.
    following_hold_until_ns: Option<i64>,
    /// Since when [ns, running clock] the measured joints have been beyond
    /// the following-error bound.
    following_over_since_ns: Option<i64>,
    /// Until when [ns, running clock] the following error allows the
    /// braking distance after a joint-state gap, and that allowance \[rad\].
    following_grace_until_ns: Option<i64>,
    return_allow_rad: [f64; 7],
    /// The latest plan handed over, and the sample last found nearest.
    plan: Box<LambdaPlan>,
    plan_hint: Option<usize>,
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
struct Realized {
    p: TaskParams,
    trig: crate::kinematics::tsp::ParamTrig,
    tri: crate::kinematics::ElbowTriangle,
    lambda: f64,
    q: Joints,
}

/// The samples held back within the deadband, summed relative to the path's
/// newest pose (translation, rotation vector): their mean is the pose that
/// joins the path, so that noise below the deadband averages out.
#[derive(Clone, Copy, Debug, Default)]
struct HeldBack {
    n: u32,
    sum_m: nalgebra::Vector3<f64>,
    sum_rotvec_rad: nalgebra::Vector3<f64>,
    sum_t_s: f64,
}

impl HeldBack {
    fn clear(&mut self) {
        *self = HeldBack::default();
    }

    fn is_empty(&self) -> bool {
        self.n == 0
    }

    fn add(&mut self, reference: &Isometry3<f64>, pose: &Isometry3<f64>, t_s: f64) {
        self.n += 1;
        self.sum_m += pose.translation.vector - reference.translation.vector;
        self.sum_rotvec_rad += (reference.rotation.inverse() * pose.rotation).scaled_axis();
        self.sum_t_s += t_s;
    }

    /// The mean pose and time, relative to the same `reference`.
    fn mean(&self, reference: &Isometry3<f64>) -> Option<(Isometry3<f64>, f64)> {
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
fn joint_diff(a: &Joints, b: &Joints) -> Joints {
    Joints::from_fn(|i, _| wrap_angle(a[i] - b[i]))
}

/// Position \[m\] and orientation \[rad\] distance between two poses.
#[inline]
fn pose_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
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

    /// One control cycle; fills every field of `out`. Pure: no alloc, no
    /// locks, no clock, no panic.
    ///
    /// Sequence: (1) start-up: on the first plausible joint sample lock the
    /// branch, start the path at the measured pose and command the measured
    /// q; (2) validity of the inputs (joint-state and target age); a new
    /// target is appended to the path if it is reachable with an admissible
    /// arm angle, else rejected with its reason; (3) the wanted pace along
    /// the path (the target's schedule, a catch-up term, braking reserves
    /// before the end of the known path and before look-ahead points that
    /// the joints must pass more slowly) and the wanted step of λ toward the
    /// goal (jerk-limited under the tuning's rate and acceleration); (4) the
    /// step problem of [`super::motion`]: the largest step along the path up
    /// to the wanted one and the λ step closest to the wanted one inside
    /// every joint's position, velocity and acceleration limits; (5) IK on
    /// the locked branch at the new path point (the tool on the path by
    /// construction); (6) the admissible set, sweep and peak selection with
    /// hysteresis there, for the next λ goal; (7) last safety net: finite,
    /// |q_i| ≤ q_max_i − margin, |Δq_i| ≤ v_max_i·dt (counted; should never
    /// act). While holding, (3) wants no progress and λ at rest, so the arm
    /// brakes on the path.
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
        // Joint states back after a gap (no command was sent meanwhile): the
        // arm braked by itself when the commands stopped, so it may stand up
        // to its braking distance past the last command, to which it
        // returns; the controller continues from that command. Farther off
        // (a restarted driver or simulator, a moved arm): re-lock onto the
        // measured joints as at start-up.
        // (A restart takes longer than RESYNC_MIN_GAP_NS; after a shorter
        // gap the following error below judges.)
        if let (Some(t0), Some(js), true) = (self.stale_since_ns, fresh, self.branch.is_some()) {
            let restart_long = running_ns.saturating_sub(t0) >= RESYNC_MIN_GAP_NS;
            if restart_long
                && (0..7).any(|i| (js.q_rad[i] - self.q_cmd[i]).abs() > self.return_allow_rad[i])
            {
                self.branch = None;
                self.stats.resyncs += 1;
            } else {
                self.following_grace_until_ns =
                    Some(running_ns.saturating_add((FOLLOWING_ERROR_HOLD_S * 1e9) as i64));
            }
        }
        if fresh.is_none() && self.stale_since_ns.is_none() {
            // (within the grace of an earlier gap the arm may still be
            // braking from then: the larger allowance stays)
            let dt = self.safety.cycle_period_s;
            let keep = self
                .following_grace_until_ns
                .is_some_and(|until| running_ns < until);
            for i in 0..7 {
                let v = self.d_prev[i] / dt;
                let allow =
                    RESYNC_THRESHOLD_RAD + 1.5 * v * v / (2.0 * self.a_max_rad_s2[i].max(1e-9));
                self.return_allow_rad[i] = if keep {
                    allow.max(self.return_allow_rad[i])
                } else {
                    allow
                };
            }
        }
        // The arm does not follow (blocked, stopped, drives off): hold at
        // the measured joints, re-locked there, for a while. Judged on
        // recent samples only (an old one lags the commands), with the
        // braking allowance for a while after a gap.
        let recent = joints_age_s <= FOLLOWING_SAMPLE_AGE_MAX_S;
        let mut following_halt = false;
        if let (Some(js), true) = (fresh, self.branch.is_some() && recent) {
            let grace = self
                .following_grace_until_ns
                .is_some_and(|until| running_ns < until);
            let off = (0..7).any(|i| {
                let bound = self.safety.following_error_rad[i];
                let allow = if grace {
                    bound.max(self.return_allow_rad[i])
                } else {
                    bound
                };
                (js.q_rad[i] - self.q_cmd[i]).abs() > allow
            });
            // Beyond the bound the command stops where it is at once (it
            // never runs away from the arm); an arm that catches up within
            // FOLLOWING_ERROR_TRIP_S resumes without a jump, one that does
            // not is re-locked onto.
            match (off, self.following_over_since_ns) {
                (false, _) => self.following_over_since_ns = None,
                (true, None) => {
                    self.following_over_since_ns = Some(running_ns);
                    following_halt = true;
                }
                (true, Some(t0)) => {
                    if running_ns.saturating_sub(t0) >= (FOLLOWING_ERROR_TRIP_S * 1e9) as i64 {
                        self.branch = None;
                        self.stats.following_errors += 1;
                        self.following_over_since_ns = None;
                        self.following_hold_until_ns =
                            Some(running_ns.saturating_add((FOLLOWING_ERROR_HOLD_S * 1e9) as i64));
                    } else {
                        following_halt = true;
                    }
                }
            }
        }
        self.stale_since_ns = match (fresh, self.stale_since_ns) {
            (Some(_), _) => None,
            (None, Some(t0)) => Some(t0),
            (None, None) => Some(running_ns),
        };
        let Some(branch) = self.branch.or_else(|| self.start_up(robot, grid, input)) else {
            self.fill_waiting(out);
            return;
        };
        self.stats.cycles += 1;

        let following_hold = self
            .following_hold_until_ns
            .is_some_and(|until| running_ns < until);
        let hold = self
            .check_inputs(&tuning, input, joints_age_s, target_age_s)
            .and_then(|t| {
                if following_hold {
                    return Err(HoldReason::FollowingError);
                }
                self.ingest(robot, &t, branch);
                self.rejected.map_or(Ok(()), Err)
            });
        if following_halt {
            self.halt();
            self.q_want = self.q_cmd;
            self.safety_net();
            self.fill(
                robot,
                branch,
                ControlState::Holding(HoldReason::FollowingError),
                input.now_ns,
                out,
            );
            return;
        }
        if hold == Err(HoldReason::StaleJointState) {
            // The node sends nothing while the joint states are stale, so the
            // arm holds the last command it got: so does the controller, at
            // rest, and it continues from there when they return.
            self.halt();
            self.q_want = self.q_cmd;
            self.safety_net();
            self.fill(
                robot,
                branch,
                ControlState::Holding(HoldReason::StaleJointState),
                input.now_ns,
                out,
            );
            return;
        }
        let moved = if self.joint_move.is_some() || self.pending_jump.is_some() {
            self.reposition(robot, grid, &tuning, input.now_ns, hold.is_ok(), branch)
        } else {
            self.flush_held_back(robot, branch, input.now_ns);
            let r = self.advance(robot, grid, &tuning, input.now_ns, hold.is_ok(), branch);
            self.q_want = self.q_path;
            r
        };
        let state = match (hold, moved) {
            (Err(r), _) | (Ok(()), Err(r)) => ControlState::Holding(r),
            (Ok(()), Ok(())) => ControlState::Tracking,
        };
        self.safety_net();
        self.fill(robot, branch, state, input.now_ns, out);
    }

    /// Stops every motion at once, keeping the command (the arm is at rest
    /// at it). No alloc.
    fn halt(&mut self) {
        self.ds_prev_m = 0.0;
        self.dlambda_prev_rad = 0.0;
        self.lambda_goal_rate_prev = 0.0;
        self.lambda_filter.reset();
        self.a_prev = None;
        if let Some(mv) = self.joint_move.as_mut() {
            mv.halt();
        }
    }

    /// Locks the branch and the start configuration on the first plausible
    /// joint sample; the path starts at the measured pose, at rest.
    fn start_up(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        input: &CycleInput,
    ) -> Option<Branch> {
        let js = input.joints?;
        if !plausible_joints(robot, &js.q_rad) {
            return None;
        }
        let branch = Branch::of_joints_near_singular(&js.q_rad, BRANCH_EDGE_MARGIN_RAD);
        self.branch = Some(branch);
        self.q_range_rad = core::array::from_fn(|i| {
            let b = self.q_box_rad[i];
            let m = BRANCH_EDGE_MARGIN_RAD.min(b);
            let positive = match i {
                1 => Some(!branch.shoulder_flipped()),
                3 => Some(branch.elbow_flipped()),
                5 => Some(!branch.wrist_flipped()),
                _ => None,
            };
            // a hair inside, so that rounding and the linearization's
            // second-order error stay inside the box
            let r = match positive {
                Some(true) => (m, b),
                Some(false) => (-b, -m),
                None => (-b, b),
            };
            (
                r.0 + PLAN_POSITION_MARGIN_RAD,
                r.1 - PLAN_POSITION_MARGIN_RAD,
            )
        });
        self.q_cmd = js.q_rad;
        self.q_path = js.q_rad;
        self.q_want = js.q_rad;
        self.joint_move = None;
        self.pending_jump = None;
        self.held_back.clear();
        self.last_push_t_s = None;
        self.d_prev = Joints::zeros();
        self.ds_prev_m = 0.0;
        self.dlambda_prev_rad = 0.0;
        self.a_prev = None;
        self.lambda_goal_rate_prev = 0.0;
        self.lambda_filter.reset();
        self.selector.reset();
        self.lookahead = [Lookahead::default(); 3];
        self.blocked_for = 0;
        self.ingested_seq = None;
        self.rejected = None;
        self.origin_ns = input.now_ns;
        self.stream_period_s = 0.0;
        self.last_target_received_ns = None;
        self.r_base_ref_prev = None;
        self.s_m = 0.0;
        self.p_cur = None;
        if let Ok(st) = fk(robot, &js.q_rad, self.gamma_ref_prev_rad) {
            self.gamma_ref_prev_rad = st.params.gamma_ref_rad;
            self.path.reset(&st.t_base_tcp, 0.0, 0.0);
            self.path.annotate(0, Some(js.q_rad), None);
            if let Ok((p, trig, Ok(tri))) =
                project_with_triangle(robot, &st.t_base_tcp, self.gamma_ref_prev_rad)
            {
                self.lambda_rad =
                    arm_angle_of_elbow(robot, &p, &elbow_position_base_m(robot, &js.q_rad))
                        .unwrap_or(st.lambda_rad);
                self.lambda_goal_rad = self.lambda_rad;
                self.p_cur = Some(p);
                self.select_goal(robot, grid, None, 0, &p, &trig, tri, branch);
            }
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

    /// A new target sample: appended to the path if it is reachable with an
    /// admissible arm angle on the locked branch, else rejected (its reason
    /// kept in `rejected`). A sample that jumps ([`JUMP_SPEED_M_S`]) waits
    /// for a joint-space move; one within [`PATH_DEADBAND_M`] of the path's
    /// end is held back; while blocked, one that comes back within
    /// [`RESUME_WITHIN_M`] of the arm restarts the path from the arm's
    /// pose. No alloc.
    fn ingest(&mut self, robot: &RobotModel, t: &TargetSample, branch: Branch) {
        if self.ingested_seq == Some(t.seq) {
            return;
        }
        self.ingested_seq = Some(t.seq);
        let gap_s = self
            .last_target_received_ns
            .map_or(0.0, |prev| t.received_ns.saturating_sub(prev) as f64 * 1e-9);
        self.last_target_received_ns = Some(t.received_ns);
        let check = project_with_triangle(robot, &t.t_base_tcp, self.gamma_ref_prev_rad).and_then(
            |(p, trig, tri)| {
                let tri = tri?;
                admissible_set_into(
                    &self.limits,
                    &p,
                    &trig,
                    &tri,
                    branch,
                    &mut self.check_set,
                    &mut self.check_fns,
                )
            },
        );
        self.rejected = match check {
            Err(e) => Some(HoldReason::Unreachable(e)),
            Ok(()) if self.check_set.is_empty() => Some(HoldReason::NoAdmissibleArmAngle),
            Ok(()) => None,
        };
        if self.rejected.is_some() {
            self.stats.rejected_targets += 1;
            return;
        }
        let t_s = t.received_ns.saturating_sub(self.origin_ns) as f64 * 1e-9;
        let reference = match &self.pending_jump {
            Some((pose, _)) => Some(*pose),
            None => self.path.newest().map(|x| x.t_base_tcp),
        };
        let stream_gap_s = if gap_s.is_finite() && (0.0..=STREAM_GAP_MAX_S).contains(&gap_s) {
            gap_s
        } else {
            0.0
        };
        let jump = reference.is_some_and(|r| {
            chord_length_m(&r, &t.t_base_tcp) > JUMP_SPEED_M_S * stream_gap_s + JUMP_MIN_M
        });
        if jump || self.pending_jump.is_some() {
            // the newest sample near a pending jump replaces it
            self.pending_jump = Some((t.t_base_tcp, t_s));
            return;
        }
        let here = self.path.pose_at(self.s_m);
        if self.blocked_for >= BLOCKED_AFTER_CYCLES
            && chord_length_m(&here, &t.t_base_tcp) <= RESUME_WITHIN_M
        {
            // the target came back to the arm: the path resumes from here
            self.held_back.clear();
            self.path.shortcut(self.s_m, &t.t_base_tcp, t_s);
            self.lookahead = [Lookahead::default(); 3];
            self.annotate_newest(robot, branch);
            return;
        }
        let d = reference.map_or(f64::INFINITY, |r| chord_length_m(&r, &t.t_base_tcp));
        if d >= MIN_SEGMENT_M && d < PATH_DEADBAND_M {
            if self.held_back.is_empty() {
                self.held_since_s = t_s;
            }
            if let Some(r) = reference {
                self.held_back.add(&r, &t.t_base_tcp, t_s);
            }
            return;
        }
        self.held_back.clear();
        self.push_sample(robot, branch, &t.t_base_tcp, t_s);
    }

    /// Adds a sample to the path (a pose within [`MIN_SEGMENT_M`] of the
    /// newest only confirms it) and keeps the stream period's estimate.
    fn push_sample(&mut self, robot: &RobotModel, branch: Branch, pose: &Isometry3<f64>, t_s: f64) {
        if !self.path.push(pose, t_s, self.s_m) {
            return;
        }
        if let Some(prev) = self.last_push_t_s {
            let gap_s = t_s - prev;
            if gap_s > 0.0 && gap_s <= SCHEDULE_DELAY_MAX_S {
                // peak hold with a slow decay: late samples must not run the
                // schedule off the end of the known path
                self.stream_period_s = gap_s.max(STREAM_PERIOD_DECAY * self.stream_period_s);
            }
        }
        self.last_push_t_s = Some(t_s);
        self.annotate_newest(robot, branch);
    }

    /// Adds the held-back sample once the stream has settled within the
    /// deadband. No alloc.
    fn flush_held_back(&mut self, robot: &RobotModel, branch: Branch, now_ns: i64) {
        let Some(reference) = self.path.newest() else {
            return;
        };
        let Some((pose, t_s)) = self.held_back.mean(&reference.t_base_tcp) else {
            return;
        };
        let t_now_s = now_ns.saturating_sub(self.origin_ns) as f64 * 1e-9;
        if t_now_s - self.held_since_s >= SETTLE_S {
            self.held_back.clear();
            self.push_sample(robot, branch, &pose, t_s);
        }
    }

    /// The configuration at the newest sample (the elbow held where it is
    /// now), and from it the speed limit at the sample before: the joints'
    /// velocity limits over ∂q/∂s and their acceleration limits over the
    /// curvature ∂²q/∂s² (second differences over the three newest samples),
    /// each after the least-motion share of λ. No alloc.
    fn annotate_newest(&mut self, robot: &RobotModel, branch: Branch) {
        let n = self.path.len();
        let Some(newest) = self.path.newest() else {
            return;
        };
        let elbow = elbow_position_base_m(robot, &self.q_path);
        let q = self.config_at(robot, newest.s_m, &elbow, branch);
        self.path
            .annotate(n - 1, Some(q.unwrap_or(Joints::repeat(f64::NAN))), None);
        if n < 3 {
            return;
        }
        let (p1, p2, p3) = (self.path.sample(n - 3), self.path.sample(n - 2), newest);
        let (h1, h2) = (p2.s_m - p1.s_m, p3.s_m - p2.s_m);
        if !(h1 > 1e-12 && h2 > 1e-12) {
            return;
        }
        if !(p1.q_rad[0].is_finite() && p2.q_rad[0].is_finite()) {
            return;
        }
        let v = match q {
            Some(q3) => {
                let d1 = joint_diff(&p2.q_rad, &p1.q_rad) / h1;
                let d2 = joint_diff(&q3, &p2.q_rad) / h2;
                let [b1, _, _] = self.joint_fns.lambda_derivatives(self.lambda_rad);
                let b = Joints::from_fn(|i, _| {
                    if (i == 1 || i == 5) && self.q_path[i] < 0.0 {
                        -b1[i]
                    } else {
                        b1[i]
                    }
                });
                let slope = (d1 + d2) * 0.5;
                let slope = slope + b * self.least_motion_lambda_rate(&slope, &b);
                let curv = (d2 - d1) * (2.0 / (h1 + h2));
                let curv = curv + b * self.least_motion_lambda_rate(&curv, &b);
                let mut v = PATH_SPEED_MAX_M_S;
                for i in 0..7 {
                    if slope[i].abs() > 1e-9 {
                        v = v.min(self.shares.velocity * self.v_max_rad_s[i] / slope[i].abs());
                    }
                    if curv[i].abs() > 1e-9 {
                        v = v.min((CURVATURE_SHARE * self.a_max_rad_s2[i] / curv[i].abs()).sqrt());
                    }
                }
                v
            }
            // unreachable with the elbow held there: stop before it
            None => 0.0,
        };
        self.path.annotate(n - 2, None, Some(v));
    }

    /// The λ rate per path length \[rad/m\] that makes the joint motion
    /// `a + b·κ` least in the velocity-weighted sense (Σ (q̇_i / v_max_i)²).
    fn least_motion_lambda_rate(&self, a: &Joints, b: &Joints) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..7 {
            let w = 1.0 / (self.v_max_rad_s[i] * self.v_max_rad_s[i]).max(1e-12);
            num += w * a[i] * b[i];
            den += w * b[i] * b[i];
        }
        if den > 1e-12 && (num / den).is_finite() {
            -num / den
        } else {
            0.0
        }
    }

    /// [`super::step::swing_caps`] at λ for this cycle's joint functions:
    /// the wanted elbow swing alone slows where the self-motion turns joints
    /// fast (next to a singular shoulder or wrist).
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

    /// The path point and configuration a step leads to (`None`: no
    /// projection or IK there). No alloc.
    fn realize(
        &self,
        robot: &RobotModel,
        elbow: &nalgebra::Vector3<f64>,
        step: &Step,
        branch: Branch,
    ) -> Option<Realized> {
        let pose = self.path.pose_at(self.s_m + step.ds_m);
        let (p, trig, tri) = project_with_triangle(robot, &pose, self.gamma_ref_prev_rad).ok()?;
        let tri = tri.ok()?;
        let lambda0 = if step.ds_m > 0.0 {
            arm_angle_of_elbow(robot, &p, elbow).unwrap_or(self.lambda_rad)
        } else {
            self.lambda_rad
        };
        let lambda = lambda0 + step.dlambda_rad;
        let q = if step.ds_m == 0.0 && step.dlambda_rad == 0.0 {
            // at rest: exactly the same command, no IK rounding
            self.q_path
        } else {
            ik(robot, &p, lambda, branch).ok()?
        };
        Some(Realized {
            p,
            trig,
            tri,
            lambda,
            q,
        })
    }

    /// How far \[s\] the schedule runs behind the newest target.
    #[inline]
    fn schedule_delay_s(&self) -> f64 {
        (SCHEDULE_DELAY_PERIODS * self.stream_period_s).clamp(0.0, SCHEDULE_DELAY_MAX_S)
    }

    /// The configuration at path length `s_m` with the elbow held as close
    /// as possible to `elbow_base_m` (`None`: unreachable there).
    fn config_at(
        &self,
        robot: &RobotModel,
        s_m: f64,
        elbow_base_m: &nalgebra::Vector3<f64>,
        branch: Branch,
    ) -> Option<Joints> {
        let pose = self.path.pose_at(s_m);
        let (p, _, tri) = project_with_triangle(robot, &pose, self.gamma_ref_prev_rad).ok()?;
        tri.ok()?;
        let lambda = arm_angle_of_elbow(robot, &p, elbow_base_m).unwrap_or(self.lambda_rad);
        ik(robot, &p, lambda, branch).ok()
    }

    /// The joints' bands of the step problem, with the acceleration shares
    /// relaxed by `accel_factor`. No alloc.
    fn bands(
        &self,
        a: &Joints,
        b: &Joints,
        e: &Joints,
        accel_factor: f64,
        kinds: &mut [(LimitKind, LimitKind); 7],
    ) -> [JointBand; 7] {
        let dt = self.safety.cycle_period_s;
        let mut bands = [JointBand::default(); 7];
        let (a7, b7): ([f64; 7], [f64; 7]) = ((*a).into(), (*b).into());
        for (i, (band, kind)) in bands.iter_mut().zip(kinds.iter_mut()).enumerate() {
            let lim = JointStepLimits {
                q_lo_rad: self.q_range_rad[i].0,
                q_hi_rad: self.q_range_rad[i].1,
                v_max_rad_s: self.v_max_rad_s[i],
                a_max_rad_s2: self.a_max_rad_s2[i],
                braking_rad_s2: braking_capability(i, &a7, &b7, &self.a_max_rad_s2, {
                    let (px, py) = (
                        (a[i] * self.ds_prev_m).abs(),
                        (b[i] * self.dlambda_prev_rad).abs(),
                    );
                    if px + py > 0.0 {
                        px / (px + py)
                    } else {
                        1.0
                    }
                }),
            };
            let ((lo, klo), (hi, khi)) = step_interval(
                &lim,
                &self.shares,
                self.q_cmd[i],
                self.d_prev[i],
                dt,
                accel_factor,
            );
            *band = JointBand {
                a: a[i],
                b: b[i],
                lo: lo - e[i],
                hi: hi - e[i],
            };
            *kind = (klo, khi);
        }
        bands
    }

    /// Evaluates one look-ahead point (in turn): the highest path speed the
    /// joints' velocity limits allow there with the elbow held. No alloc.
    fn update_lookahead(
        &mut self,
        robot: &RobotModel,
        branch: Branch,
        elbow: &nalgebra::Vector3<f64>,
        b: &Joints,
        speed_m_s: f64,
        decel_m_s2: f64,
    ) {
        let j = self.lookahead_next % LOOKAHEAD_FRACTIONS.len();
        self.lookahead_next = (j + 1) % LOOKAHEAD_FRACTIONS.len();
        let end = self.path.end_m();
        let horizon = (speed_m_s * speed_m_s / (2.0 * decel_m_s2)).max(LOOKAHEAD_MIN_M);
        let s_j = self.s_m + LOOKAHEAD_FRACTIONS.get(j).copied().unwrap_or(1.0) * horizon;
        let Some(slot) = self.lookahead.get_mut(j) else {
            return;
        };
        if s_j >= end - 1e-9 {
            slot.valid = false;
            return;
        }
        let h = 1e-4f64.min(end - s_j);
        let q1 = self.config_at(robot, s_j, elbow, branch);
        let q2 = self.config_at(robot, s_j + h, elbow, branch);
        let speed_max = match (q1, q2) {
            (Some(q1), Some(q2)) => {
                let a = joint_diff(&q2, &q1) / h;
                let a = a + b * self.least_motion_lambda_rate(&a, b);
                let mut v = PATH_SPEED_MAX_M_S;
                for i in 0..7 {
                    if a[i].abs() > 1e-9 {
                        v = v.min(self.shares.velocity * self.v_max_rad_s[i] / a[i].abs());
                    }
                }
                v
            }
            _ => 0.0,
        };
        if let Some(slot) = self.lookahead.get_mut(j) {
            *slot = Lookahead {
                s_m: s_j,
                speed_max_m_s: speed_max,
                valid: true,
            };
        }
    }

    /// Moves along the path and in the null space by one step; see
    /// [`super::motion`]. `moving`: whether progress along the path is
    /// wanted (false while holding: brake on the path). No alloc.
    #[allow(clippy::too_many_lines)]
    fn advance(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        now_ns: i64,
        moving: bool,
        branch: Branch,
    ) -> Result<(), HoldReason> {
        let dt = self.safety.cycle_period_s;
        if self.p_cur.is_none() {
            // The start pose had no projection (a singular start): wait for
            // a configuration with one.
            return Err(HoldReason::Unreachable(
                crate::kinematics::KinError::NonFinite,
            ));
        }
        let s = self.s_m;
        let end = self.path.end_m();
        let room = (end - s).max(0.0);

        // The pace the target's schedule asks for.
        let t_now_s = now_ns.saturating_sub(self.origin_ns) as f64 * 1e-9;
        let delay_s = self.schedule_delay_s();
        let (s_nom, _) = self.path.nominal_at(t_now_s - delay_s);
        // the schedule's speed averaged over one stream period (the
        // piecewise-linear schedule's speed steps at every sample)
        let half = 0.5 * self.stream_period_s.max(dt);
        let v_nom = (self.path.nominal_at(t_now_s - delay_s + half).0
            - self.path.nominal_at(t_now_s - delay_s - half).0)
            / (2.0 * half);
        let v_probe = if moving { v_nom.max(0.0) } else { 0.0 };

        // The wanted λ step: toward the goal, or to rest while holding.
        let v_l = self.lambda_goal_rate_prev;
        let a_l = tuning.lambda_accel_max_rad_s2;
        let lambda_target = if moving {
            self.lambda_goal_rad
        } else {
            self.lambda_rad + v_l * v_l.abs() / (2.0 * a_l)
        };
        let (rate_cap, accel_cap, jerk_cap) = self.swing_caps(self.lambda_rad, tuning);
        let lambda_next = self.lambda_filter.step(
            self.lambda_rad,
            lambda_target,
            rate_cap,
            accel_cap,
            jerk_cap,
        );
        let dl_max = LAMBDA_RATE_BOUND_RAD_S * dt;
        let dl_acc = LAMBDA_ACCEL_BOUND_RAD_S2 * dt * dt;
        let mut dl_lo = (self.dlambda_prev_rad - dl_acc).max(-dl_max);
        let mut dl_hi = (self.dlambda_prev_rad + dl_acc).min(dl_max);

        // ∂q/∂s with the elbow held, and ∂q/∂λ.
        let elbow = elbow_position_base_m(robot, &self.q_path);
        // Probe over about the step to come (the last one), so that the
        // difference quotient is the step's own slope.
        let h = if self.ds_prev_m > PROBE_MIN_M {
            self.ds_prev_m
        } else {
            (v_probe * dt).max(PROBE_MIN_M)
        }
        .min(room);
        // ∂q/∂λ at the middle of the expected λ step; A2 and A6 are given
        // as derivatives of |q|.
        let [d1, d2, _] = self.joint_fns.lambda_derivatives(self.lambda_rad);
        let half_step = 0.5 * self.dlambda_prev_rad;
        let b = Joints::from_fn(|i, _| {
            let d = d1[i] + d2[i] * half_step;
            if i == 1 || i == 5 {
                d * if self.q_path[i] < 0.0 { -1.0 } else { 1.0 }
            } else {
                d
            }
        });
        // ∂q/∂s from repeating the last step (the model then passes exactly
        // through it, cross terms included: steps change little from cycle
        // to cycle), or, from rest, from a probe with the elbow held.
        let mut a = Joints::zeros();
        let mut reachable_ahead = true;
        let repeat = Step {
            ds_m: self.ds_prev_m,
            dlambda_rad: self.dlambda_prev_rad,
        };
        if self.ds_prev_m > PROBE_MIN_M && self.ds_prev_m <= room {
            match self.realize(robot, &elbow, &repeat, branch) {
                Some(r) => {
                    a = (joint_diff(&r.q, &self.q_path) - b * self.dlambda_prev_rad)
                        / self.ds_prev_m
                }
                None => reachable_ahead = false,
            }
        } else if h > 1e-12 {
            match self.config_at(robot, s + h, &elbow, branch) {
                Some(q) => a = joint_diff(&q, &self.q_path) / h,
                None => reachable_ahead = false,
            }
        }

        // The admissible interval's ends (closed form) seen coming: λ can
        // still stop before them at a share of the deceleration every joint
        // allows (where a joint's ∂q/∂λ vanishes at its extreme, its own
        // band alone would see the limit too late).
        if let Some(iv) = self
            .adm_set
            .containing(self.lambda_rad)
            .and_then(|i| self.adm_set.intervals().get(i).copied())
            .filter(|iv| !iv.is_full_circle())
        {
            let l = iv.unwrap_into(self.lambda_rad).unwrap_or(self.lambda_rad);
            let mut alpha = f64::INFINITY;
            for i in 0..7 {
                if b[i].abs() > 1e-9 {
                    alpha = alpha.min(self.a_max_rad_s2[i] / b[i].abs());
                }
            }
            let alpha = (self.shares.braking * alpha).min(LAMBDA_ACCEL_BOUND_RAD_S2);
            let reserve = |d: f64| {
                let d = (d - PLAN_POSITION_MARGIN_RAD).max(0.0);
                d.min(dt * alpha * ((dt * dt + 2.0 * d / alpha).sqrt() - dt))
            };
            dl_hi = dl_hi.min(reserve(iv.hi_rad - l)).max(dl_lo);
            dl_lo = dl_lo.max(-reserve(l - iv.lo_rad)).min(dl_hi);
        }
        let dlambda_want = (lambda_next - self.lambda_rad).clamp(dl_lo, dl_hi);

        // Braking reserves: before the end of the known path and before
        // look-ahead points the joints must pass more slowly. Estimated
        // along the joint motion per path length with the λ rate that
        // makes it least (velocity-weighted), which the step problem can
        // always choose.
        let kappa = self.least_motion_lambda_rate(&a, &b);
        let a_eff = a + b * kappa;
        let mut decel = PATH_DECEL_MAX_M_S2;
        for i in 0..7 {
            if a_eff[i].abs() > 1e-9 {
                decel = decel.min(PATH_DECEL_SHARE * self.a_max_rad_s2[i] / a_eff[i].abs());
            }
        }
        let speed_now = self.ds_prev_m / dt;
        // The schedule's speed plus a catch-up that arrives in finite time
        // (as fast as the braking reserve allows, not exponentially).
        let behind = s_nom - s;
        let catch_up = if behind > 0.0 {
            (2.0 * decel * behind)
                .sqrt()
                .min(behind / dt)
                .max(behind / CATCH_UP_TIME_S)
        } else {
            behind / CATCH_UP_TIME_S
        };
        let speed_sched = if moving {
            (v_nom + catch_up).clamp(0.0, PATH_SPEED_MAX_M_S)
        } else {
            0.0
        };
        if moving && reachable_ahead {
            self.update_lookahead(robot, branch, &elbow, &b, speed_now.max(speed_sched), decel);
        }
        // A joint that the path drives into its position limit slaves λ to
        // the path there (Δλ = −a_j/b_j·Δs keeps it at the limit), so every
        // joint's motion per path length grows: arrive no faster than that
        // slaved motion allows, and brake gently once on it.
        let mut slide_cap = f64::INFINITY;
        let slide_horizon = 1.5 * speed_now * speed_now / (2.0 * decel) + LOOKAHEAD_MIN_M;
        for j in 0..7 {
            let push = a[j] + b[j] * kappa;
            if push.abs() < 1e-9 || b[j].abs() < 1e-6 {
                continue;
            }
            let (lo, hi) = self.q_range_rad[j];
            let room_j = if push > 0.0 {
                hi - self.q_cmd[j]
            } else {
                self.q_cmd[j] - lo
            }
            .max(0.0);
            let dist_s = room_j / push.abs();
            if dist_s > slide_horizon {
                continue;
            }
            let k_slide = -a[j] / b[j];
            let mut v_sl = (0.5 * LAMBDA_RATE_BOUND_RAD_S / k_slide.abs()).min(PATH_SPEED_MAX_M_S);
            let mut d_sl = PATH_DECEL_MAX_M_S2;
            for i in 0..7 {
                let ai = a[i] + b[i] * k_slide;
                if ai.abs() > 1e-9 {
                    v_sl = v_sl.min(self.shares.velocity * self.v_max_rad_s[i] / ai.abs());
                    d_sl = d_sl.min(PATH_DECEL_SHARE * self.a_max_rad_s2[i] / ai.abs());
                }
            }
            slide_cap = slide_cap.min((v_sl * v_sl + 2.0 * decel * dist_s).sqrt());
            if dist_s <= 1e-9 {
                decel = decel.min(d_sl);
            }
        }
        // the fastest speed from which a stop within `d` is possible in
        // whole cycles at `decel`
        let stop_speed = |d: f64| decel * ((dt * dt + 2.0 * d.max(0.0) / decel).sqrt() - dt);
        let v_limit = (speed_now + 2.0 * decel * dt).min(PATH_SPEED_MAX_M_S);
        let mut speed_cap = stop_speed(room)
            .min(self.path.speed_cap_m_s(s, decel, v_limit))
            .min(slide_cap);
        // The joints' acceleration along the path's curvature: ṡ²·|∂a/∂s|.
        if let Some(a_prev) = self.a_prev.filter(|_| self.ds_prev_m > 1e-7) {
            let curv = (a_eff - a_prev) / self.ds_prev_m;
            for i in 0..7 {
                if curv[i].abs() > 1e-9 {
                    speed_cap = speed_cap
                        .min((CURVATURE_SHARE * self.a_max_rad_s2[i] / curv[i].abs()).sqrt());
                }
            }
        }
        self.a_prev = Some(a_eff);
        let mut cap_limiter = Limiter::None;
        for la in self.lookahead.iter().filter(|l| l.valid && l.s_m > s) {
            let cap = la.speed_max_m_s + stop_speed(la.s_m - s);
            if cap < speed_cap {
                speed_cap = cap;
                cap_limiter = if la.speed_max_m_s > 0.0 {
                    Limiter::None
                } else {
                    Limiter::Unreachable
                };
            }
        }
        // The wanted speed changes no faster than the path can decelerate
        // (a new sample raises the braking reserve's cap in a step).
        let speed_want = speed_sched.min(speed_now + 2.0 * decel * dt).min(speed_cap);
        let ds_want = speed_want.max(0.0) * dt;

        // The step problem, relaxing the acceleration bands only if needed.
        let e = joint_diff(&self.q_path, &self.q_cmd);
        let mut kinds = [(LimitKind::Velocity, LimitKind::Velocity); 7];
        let mut prob = StepProblem {
            bands: self.bands(&a, &b, &e, 1.0, &mut kinds),
            ds_max_m: if reachable_ahead { room } else { 0.0 },
            dlambda_rad: (dl_lo, dl_hi),
        };
        let mut step = prob.solve(ds_want, dlambda_want, kappa);
        if step.is_none() {
            for f in ACCEL_RELAXATIONS {
                prob.bands = self.bands(&a, &b, &e, f, &mut kinds);
                step = prob.solve(ds_want, dlambda_want, kappa);
                if step.is_some() {
                    self.stats.accel_relaxed_cycles += 1;
                    break;
                }
            }
        }
        let Some(step) = step else {
            // Not even velocity and position fit: the command stays at the
            // path's configuration and the safety net walks it there.
            self.stats.infeasible_cycles += 1;
            self.ds_prev_m = 0.0;
            self.dlambda_prev_rad = 0.0;
            self.lambda_filter.set_rate(0.0, 0.0);
            self.lambda_goal_rate_prev = 0.0;
            return Ok(());
        };

        // The new path point and configuration; where the step's real joint
        // motion leaves a band (the linearization's second-order error), the
        // slopes are corrected from it and the step is solved once more.
        let Some(mut real) = self.realize(robot, &elbow, &step, branch) else {
            self.stats.ik_failures += 1;
            self.ds_prev_m = 0.0;
            return Ok(());
        };
        let mut step = step;
        for _ in 0..LINEARIZATION_ITERATIONS {
            let act = joint_diff(&real.q, &self.q_path);
            let missed = prob.bands.iter().enumerate().any(|(i, bd)| {
                let tol = 1e-3 * (bd.hi - bd.lo).abs();
                act[i] < bd.lo - tol || act[i] > bd.hi + tol
            });
            if !missed {
                break;
            }
            self.stats.step_corrections += 1;
            for (i, bd) in prob.bands.iter_mut().enumerate() {
                // secant update: the error shared by the two slopes in
                // proportion to their parts of the step
                let (ax, by) = (bd.a * step.ds_m, bd.b * step.dlambda_rad);
                let err = act[i] - ax - by;
                let wsum = ax.abs() + by.abs();
                if wsum > 0.0 {
                    if step.ds_m > 1e-12 {
                        bd.a += err * (ax.abs() / wsum) / step.ds_m;
                    }
                    if step.dlambda_rad.abs() > 1e-15 {
                        bd.b += err * (by.abs() / wsum) / step.dlambda_rad;
                    }
                }
            }
            let mut st2 = prob.solve(ds_want, dlambda_want, kappa);
            if st2.is_none() {
                // the corrected slopes may leave no step within the planned
                // shares: relax as above, keeping the slopes
                for f in ACCEL_RELAXATIONS {
                    let fresh = self.bands(&a, &b, &e, f, &mut kinds);
                    for (bd, fr) in prob.bands.iter_mut().zip(fresh.iter()) {
                        bd.lo = fr.lo;
                        bd.hi = fr.hi;
                    }
                    st2 = prob.solve(ds_want, dlambda_want, kappa);
                    if st2.is_some() {
                        self.stats.accel_relaxed_cycles += 1;
                        break;
                    }
                }
            }
            let Some(st2) = st2 else {
                break;
            };
            let Some(r2) = self.realize(robot, &elbow, &st2, branch) else {
                break;
            };
            step = st2;
            real = r2;
        }
        let Realized {
            p: p_new,
            trig,
            tri,
            lambda: lambda_new,
            q: q_new,
        } = real;
        let s_new = s + step.ds_m;
        // The follower shapes the goal-seeking part of λ's motion only.
        let v_goal = (step.dlambda_rad - kappa * step.ds_m) / dt;
        // Where the step problem changed its step, the follower continues
        // from the rate λ really took (its acceleration kept within the
        // follower's own cap, so that it can always plan from this state);
        // otherwise it keeps its own state, whose rate is the one at the
        // cycle's end, not the step's mean.
        if ((step.dlambda_rad - kappa * step.ds_m) - (lambda_next - self.lambda_rad)).abs() > 1e-10
        {
            self.lambda_filter.set_rate(
                v_goal,
                ((v_goal - self.lambda_goal_rate_prev) / dt).clamp(-accel_cap, accel_cap),
            );
        }
        self.lambda_goal_rate_prev = v_goal;
        self.s_m = s_new;
        self.ds_prev_m = step.ds_m;
        self.dlambda_prev_rad = step.dlambda_rad;
        self.q_path = q_new;
        self.lambda_rad = lambda_new;
        self.p_cur = Some(p_new);
        self.select_goal(
            robot,
            grid,
            Some(tuning),
            now_ns,
            &p_new,
            &trig,
            tri,
            branch,
        );

        // How the motion went.
        let remaining = (end - s_new).max(0.0);
        let ahead = moving && remaining > 1e-6;
        if ahead && step.ds_m <= 1e-9 {
            self.blocked_for = self.blocked_for.saturating_add(1);
        } else {
            self.blocked_for = 0;
        }
        let lp_cut = step.ds_m < 0.98 * ds_want - 1e-12;
        let joint_limiter = || match prob.binding_joint(&Step {
            ds_m: step.ds_m,
            dlambda_rad: step.dlambda_rad,
        }) {
            Some(j) => {
                let (klo, khi) = kinds
                    .get(j)
                    .copied()
                    .unwrap_or((LimitKind::Velocity, LimitKind::Velocity));
                let band = prob.bands.get(j).copied().unwrap_or_default();
                let d = band.a * step.ds_m + band.b * step.dlambda_rad;
                let k = if (band.hi - d).abs() <= (d - band.lo).abs() {
                    khi
                } else {
                    klo
                };
                Limiter::Joint(j as u8, k)
            }
            None => Limiter::None,
        };
        let (mode, limiter) = if !ahead {
            (TrackingMode::OnSchedule, Limiter::None)
        } else if self.blocked_for >= BLOCKED_AFTER_CYCLES {
            let l = if !reachable_ahead || cap_limiter == Limiter::Unreachable {
                Limiter::Unreachable
            } else {
                joint_limiter()
            };
            (TrackingMode::Blocked, l)
        } else if lp_cut {
            (TrackingMode::Slowed, joint_limiter())
        } else if speed_cap < speed_sched && cap_limiter == Limiter::Unreachable {
            (TrackingMode::Slowed, Limiter::Unreachable)
        } else {
            (TrackingMode::OnSchedule, Limiter::None)
        };
        match mode {
            TrackingMode::Slowed => self.stats.slowed_cycles += 1,
            TrackingMode::Blocked => self.stats.blocked_cycles += 1,
            TrackingMode::OnSchedule | TrackingMode::Repositioning => {}
        }
        self.tracking.mode = mode;
        self.tracking.limiter = limiter;
        Ok(())
    }

    /// A cycle of a jump's handling: brake on the path to rest, then a
    /// joint-space move to the jump's target at the best arm angle there
    /// (braking on its line while holding); when it ends, the path starts at
    /// that target, holding the samples that arrived meanwhile. No alloc.
    fn reposition(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        now_ns: i64,
        moving: bool,
        branch: Branch,
    ) -> Result<(), HoldReason> {
        let dt = self.safety.cycle_period_s;
        if let Some(mut mv) = self.joint_move {
            let go = moving && self.pending_jump.is_none();
            self.q_want = mv.step(go, dt);
            self.joint_move = if mv.done() || (mv.at_rest() && self.pending_jump.is_some()) {
                None
            } else {
                Some(mv)
            };
            return Ok(());
        }
        let Some((pose, t_s)) = self.pending_jump else {
            return Ok(());
        };
        if self.d_prev.amax() > REST_STEP_RAD || self.ds_prev_m > 0.0 {
            let r = self.advance(robot, grid, tuning, now_ns, false, branch);
            self.q_want = self.q_path;
            return r;
        }
        self.q_want = self.q_cmd;
        if !moving {
            return Ok(());
        }
        self.pending_jump = None;
        self.start_move(robot, grid, now_ns, &pose, t_s, branch)
    }

    /// Starts the joint-space move from the command (at rest) to `pose`, at
    /// the arm angle of the global peak of μ among the admissible ones
    /// there; the path restarts at `pose`. No alloc.
    fn start_move(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        now_ns: i64,
        pose: &Isometry3<f64>,
        t_s: f64,
        branch: Branch,
    ) -> Result<(), HoldReason> {
        let (p, trig, tri) = project_with_triangle(robot, pose, self.gamma_ref_prev_rad)
            .map_err(HoldReason::Unreachable)?;
        let tri = tri.map_err(HoldReason::Unreachable)?;
        self.select_goal(robot, grid, None, now_ns, &p, &trig, tri, branch);
        let peak = if self.sweep_valid {
            self.sweep.global_peak()
        } else {
            None
        };
        let peak = peak.ok_or(HoldReason::NoAdmissibleArmAngle)?;
        let q1 = ik(robot, &p, peak.lambda_rad, branch).map_err(HoldReason::Unreachable)?;
        // (IK's angles in (−π, π] are the joints' own: every range is inside)
        self.joint_move = Some(JointMove::new(
            &self.q_cmd,
            &q1,
            &self.v_max_rad_s,
            &self.a_max_rad_s2,
            &self.j_max_rad_s3,
        ));
        self.stats.repositions += 1;
        self.path.reset(pose, 0.0, t_s);
        self.path.annotate(0, Some(q1), None);
        self.held_back.clear();
        self.last_push_t_s = Some(t_s);
        self.s_m = 0.0;
        self.ds_prev_m = 0.0;
        self.dlambda_prev_rad = 0.0;
        self.a_prev = None;
        self.lambda_goal_rate_prev = 0.0;
        self.lambda_filter.reset();
        self.selector.reset();
        self.lookahead = [Lookahead::default(); 3];
        self.blocked_for = 0;
        self.q_path = q1;
        self.lambda_rad = peak.lambda_rad;
        self.lambda_goal_rad = peak.lambda_rad;
        self.p_cur = Some(p);
        self.q_want = self.q_cmd;
        Ok(())
    }

    /// The admissible set, the sweep and the peak selection at path point
    /// `p` (λ = `self.lambda_rad`): the λ goal for the next cycle, inside
    /// the interval that holds λ (or the nearest one). `tuning` `None`: no
    /// selection (start-up). No alloc.
    #[allow(clippy::too_many_arguments)]
    fn select_goal(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: Option<&TuningParams>,
        now_ns: i64,
        p: &TaskParams,
        trig: &crate::kinematics::tsp::ParamTrig,
        tri: crate::kinematics::ElbowTriangle,
        branch: Branch,
    ) {
        // Keep the stored peak angles in step with a turning frame R.
        let r_base_ref = p.r_base_ref();
        if let Some(r_prev) = self.r_base_ref_prev {
            let m = r_prev.transpose() * r_base_ref;
            self.selector.shift_frame(m[(1, 0)].atan2(m[(0, 0)]));
        }
        self.r_base_ref_prev = Some(r_base_ref);
        self.gamma_ref_prev_rad = p.gamma_ref_rad;
        let lambda_now = self.lambda_rad;
        self.lambda_goal_rad = lambda_now;
        self.mu_best_reachable = f64::NAN;
        if admissible_set_into(
            &self.limits,
            p,
            trig,
            &tri,
            branch,
            &mut self.adm_set,
            &mut self.joint_fns,
        )
        .is_err()
            || self.adm_set.is_empty()
        {
            return;
        }
        let coeffs = NullSpaceCoeffs::with_trig(robot, trig, tri);
        sweep(&coeffs, &self.adm_set, grid, &mut self.sweep);
        self.sweep_valid = true;
        let Some(tuning) = tuning else {
            return;
        };
        let set = &self.adm_set;
        let found = match set.containing(lambda_now) {
            Some(i) => Some((i, lambda_now)),
            None => set.nearest(lambda_now),
        };
        let Some((iv_index, _)) = found else {
            return;
        };
        let Some(iv) = set.intervals().get(iv_index).copied() else {
            return;
        };
        let lambda_in = iv.unwrap_into(lambda_now).unwrap_or(lambda_now);

        let (goal, mu_best) = select_in_interval(
            &mut self.selector,
            &self.sweep,
            &coeffs,
            (iv_index, &iv),
            lambda_in,
            now_ns,
            tuning,
        );
        // The goal in the unwrapped frame of the current λ.
        self.lambda_goal_rad = lambda_now + (goal - lambda_in);
        self.mu_best_reachable = mu_best;
        if let Some(planned) = self.planned_goal(now_ns, branch, &iv) {
            self.lambda_goal_rad = lambda_now + (planned - lambda_in);
            self.stats.planned_cycles += 1;
        }
    }

    /// The plan's λ goal in the frame of interval `iv` (see
    /// [`PathFollower::set_plan`]), if the plan applies. No alloc.
    fn planned_goal(
        &mut self,
        now_ns: i64,
        branch: Branch,
        iv: &crate::kinematics::admissible::ArmAngleInterval,
    ) -> Option<f64> {
        let plan = &*self.plan;
        let age_s = now_ns.saturating_sub(plan.made_ns) as f64 * 1e-9;
        if plan.id == 0
            || plan.len == 0
            || plan.branch != branch
            || age_s.is_nan()
            || age_s > PLAN_MAX_AGE_S
        {
            return None;
        }
        let pose = self.path.pose_at(self.s_m);
        let found = plan.nearest(&pose, self.plan_hint);
        let (k, d) = found?;
        if d > ON_PLAN_MAX_M {
            self.plan_hint = None;
            return None;
        }
        self.plan_hint = Some(k);
        if k + 1 >= plan.len {
            // past the plan's end it has nothing to say: the greedy peak
            return None;
        }
        iv.unwrap_into(plan.lambda_turn(k, PLAN_LOOK_AHEAD_S)?)
    }

    /// Last safety net on the wanted configuration: finite, inside the
    /// margin box (or no farther out than the last command, for a start in
    /// the margin band), and |Δq_i| ≤ v_max_i·dt from the last command. The
    /// box clamp moves a value toward the last command and the step clamp
    /// keeps it between the two, so neither can undo the other.
    fn safety_net(&mut self) {
        let dt = self.safety.cycle_period_s;
        let mut clamped = false;
        let (mut pos_hit, mut vel_hit) = (false, false);
        let mut q_out = self.q_cmd;
        for i in 0..7 {
            let last = self.q_cmd[i];
            let target = self.q_want[i];
            // the same angle unwrapped next to the last command (IK wraps)
            let mut q = if (target - last).abs() <= core::f64::consts::PI {
                target
            } else {
                last + wrap_angle(target - last)
            };
            if !q.is_finite() {
                q = last;
                clamped = true;
            }
            let hi = self.q_box_rad[i].max(last);
            let lo = (-self.q_box_rad[i]).min(last);
            let step_max = self.v_max_rad_s[i] * dt;
            let q_in = q.clamp(lo, hi);
            pos_hit |= q_in != q;
            vel_hit |= (q_in - last).abs() > step_max;
            // exactly q_in when no step clamp is needed
            let q_safe = if (q_in - last).abs() <= step_max {
                q_in
            } else {
                last + (q_in - last).clamp(-step_max, step_max)
            };
            clamped |= q_safe != q;
            q_out[i] = q_safe;
        }
        if clamped {
            self.stats.clamped_cycles += 1;
            self.stats.clamped_position += pos_hit as u64;
            self.stats.clamped_velocity += vel_hit as u64;
        }
        self.d_prev = q_out - self.q_cmd;
        self.q_cmd = q_out;
    }

    fn fill_waiting(&self, out: &mut CycleOutput) {
        *out = CycleOutput {
            switches: self.selector.switches(),
            target_seq: self.last_target_seq,
            ..CycleOutput::default()
        };
    }

    fn fill(
        &mut self,
        robot: &RobotModel,
        branch: Branch,
        state: ControlState,
        now_ns: i64,
        out: &mut CycleOutput,
    ) {
        let q = self.q_cmd;
        let dt = self.safety.cycle_period_s;
        let tracking = self.p_cur.is_some();
        let lambda_rad = match self.p_cur {
            Some(p) => arm_angle_of_elbow(robot, &p, &elbow_position_base_m(robot, &q))
                .unwrap_or(self.lambda_rad),
            None => f64::NAN,
        };
        let global = if self.sweep_valid {
            self.sweep.global_peak()
        } else {
            None
        };
        let mut ts = self.tracking;
        if !matches!(state, ControlState::Tracking) {
            ts.mode = TrackingMode::OnSchedule;
            ts.limiter = Limiter::None;
        }
        let off_path = self.joint_move.is_some() || self.pending_jump.is_some();
        if off_path && matches!(state, ControlState::Tracking) {
            ts.mode = TrackingMode::Repositioning;
            ts.limiter = Limiter::None;
        }
        if let Ok(st) = fk(robot, &q, self.gamma_ref_prev_rad) {
            let on_path = self.path.pose_at(self.s_m);
            (ts.path_error_m, ts.path_error_rad) = if self.joint_move.is_some() {
                (f64::NAN, f64::NAN)
            } else {
                pose_distance(&st.t_base_tcp, &on_path)
            };
            if let Some(newest) = self.path.newest() {
                (ts.target_error_m, ts.target_error_rad) =
                    pose_distance(&st.t_base_tcp, &newest.t_base_tcp);
            }
        }
        let t_now_s = now_ns.saturating_sub(self.origin_ns) as f64 * 1e-9;
        let delay_s = self.schedule_delay_s();
        let remaining = (self.path.end_m() - self.s_m).max(0.0);
        ts.remaining_m = remaining;
        ts.lag_s = if remaining > 1e-9 {
            (t_now_s - delay_s - self.path.nominal_time_of(self.s_m)).max(0.0)
        } else {
            0.0
        };
        ts.path_speed_m_s = self.ds_prev_m / dt;
        self.tracking = ts;
        *out = CycleOutput {
            command_rad: Some(q),
            command_velocity_rad_s: self.d_prev / dt,
            state,
            lambda_rad,
            lambda_goal_rad: if tracking {
                self.lambda_goal_rad
            } else {
                f64::NAN
            },
            mu: mu_from_joints(robot, &q),
            mu_best_reachable: self.mu_best_reachable,
            mu_best_global: global.map_or(f64::NAN, |g| g.mu),
            lambda_best_global_rad: global.map_or(f64::NAN, |g| g.lambda_rad),
            branch,
            intervals: if self.sweep_valid {
                self.adm_set
            } else {
                AdmissibleSet::default()
            },
            switches: self.selector.switches(),
            target_seq: self.last_target_seq,
            tracking: ts,
        };
    }
}
