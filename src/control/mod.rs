//! The pure control core: one 1 kHz cycle of redundancy resolution.
//!
//! `step()` takes the latest target and joint state, runs the closed-form
//! kinematics (projection → admissible intervals → sweep), chooses the arm
//! angle with hysteresis, moves λ under rate/acceleration limits, solves IK on
//! the locked branch and passes the result through a jerk-limited 7-DOF
//! ruckig filter. No allocation, no locks, no I/O, no clocks: time comes in
//! as `now_ns`. [`crate::rt::thread`] runs it on a dedicated real-time
//! thread with wait-free hand-offs ([`crate::rt::handoff`]).
//!
//! INTERFACE CONTRACT (shared with the ROS adapter, `src/ros/` and
//! `src/bin/armangle_node.rs`): the types in this file are the boundary.
//! Change them only together with their users.

pub mod follow;
pub mod horizon;
pub mod motion;
pub mod path;
pub mod plan;
pub mod receding;
pub mod reposition;
pub mod selection;
pub mod step;
pub mod trajectory;

use crate::kinematics::{AdmissibleSet, Branch, Joints, KinError};
pub use motion::LimitKind;
use nalgebra::Isometry3;

/// A validated target pose (finite, unit quaternion, right frame — the ROS
/// side checks these before handing it over), TCP in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetSample {
    /// The TCP pose in the robot's base frame.
    pub t_base_tcp: Isometry3<f64>,
    /// Monotonic receive time \[ns\] (same clock as [`CycleInput::now_ns`]).
    pub received_ns: i64,
    /// Incremented by the ROS side for every accepted target.
    pub seq: u64,
}

/// A joint state already matched by name into A1..A7 order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSample {
    /// Measured positions \[rad\].
    pub q_rad: Joints,
    /// Monotonic receive time \[ns\].
    pub received_ns: i64,
    /// Incremented for every accepted joint state.
    pub seq: u64,
}

/// Everything one cycle reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleInput {
    /// Monotonic time of this cycle \[ns\].
    pub now_ns: i64,
    /// Latest accepted target, if one ever arrived.
    pub target: Option<TargetSample>,
    /// Latest accepted joint state, if one ever arrived.
    pub joints: Option<JointSample>,
}

/// Tuning parameters, settable at run time within validated ranges.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TuningParams {
    /// h: switch peaks only if μ_new ≥ (1 + h)·μ_tracked. Default 0.05, range [0, 1].
    pub hysteresis_ratio: f64,
    /// How long that condition must hold \[s\]. Default 0.05, range [0, 10].
    pub dwell_time_s: f64,
    /// Max |dλ/dt| \[rad/s\]. Default 45°/s.
    pub lambda_rate_max_rad_s: f64,
    /// Max |d²λ/dt²| [rad/s²]. Default 90°/s².
    pub lambda_accel_max_rad_s2: f64,
    /// A target older than this is stale → hold \[s\]. Default 0.5.
    pub target_timeout_s: f64,
    /// A joint state older than this (on the controller's running clock) is
    /// stale → hold \[s\]. Default 0.25: 250 missed 1 kHz samples, well above
    /// the pauses of 100-160 ms a virtual machine imposes, still a quarter
    /// second to notice a dead driver.
    pub joint_state_timeout_s: f64,
}

impl Default for TuningParams {
    fn default() -> Self {
        TuningParams {
            hysteresis_ratio: 0.05,
            dwell_time_s: 0.05,
            lambda_rate_max_rad_s: 45f64.to_radians(),
            lambda_accel_max_rad_s2: 90f64.to_radians(),
            target_timeout_s: 0.5,
            joint_state_timeout_s: 0.25,
        }
    }
}

/// Safety parameters: fixed at start-up, read-only at run time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyParams {
    /// Every joint limit is tightened by this \[rad\] (≥ 0). Default 2°.
    pub limit_margin_rad: f64,
    /// Cycle period \[s\]. Default 0.001.
    pub cycle_period_s: f64,
    /// Largest distance \[rad\] per joint between the measured joints and
    /// the last command; beyond it the arm is not following (blocked,
    /// stopped, drives off): the controller holds at the measured joints.
    /// Default 5° each.
    pub following_error_rad: [f64; 7],
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            limit_margin_rad: 2f64.to_radians(),
            cycle_period_s: 0.001,
            following_error_rad: [5f64.to_radians(); 7],
        }
    }
}

/// Why the controller is holding its last command.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HoldReason {
    /// No target received yet (holding the start-up configuration).
    NoTarget,
    /// The target is older than the timeout.
    StaleTarget,
    /// Joint states are missing or older than the timeout.
    StaleJointState,
    /// The target pose cannot be reached (kinematic error).
    Unreachable(KinError),
    /// The target's admissible arm-angle set is empty on the locked branch.
    NoAdmissibleArmAngle,
    /// The measured joints were farther from the command than the
    /// following-error bound: holding at the measured joints for a while.
    FollowingError,
}

/// The controller's state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControlState {
    /// No joint state yet: nothing is commanded.
    Waiting,
    /// Following the target.
    Tracking,
    /// Holding the last valid command, and why.
    Holding(HoldReason),
}

impl ControlState {
    /// Short text for diagnostics, e.g. `holding: stale target`.
    pub fn describe(&self) -> &'static str {
        match self {
            ControlState::Waiting => "waiting for joint states",
            ControlState::Tracking => "tracking",
            ControlState::Holding(HoldReason::NoTarget) => "holding: no target yet",
            ControlState::Holding(HoldReason::StaleTarget) => "holding: stale target",
            ControlState::Holding(HoldReason::StaleJointState) => {
                "holding: joint states missing or stale"
            }
            ControlState::Holding(HoldReason::Unreachable(_)) => "holding: target unreachable",
            ControlState::Holding(HoldReason::NoAdmissibleArmAngle) => {
                "holding: no admissible arm angle"
            }
            ControlState::Holding(HoldReason::FollowingError) => {
                "holding: the arm does not follow the commands (following error)"
            }
        }
    }
}

/// How the motion along the path went in a cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum TrackingMode {
    /// On the target's schedule (or not moving).
    #[default]
    OnSchedule,
    /// Slower along the path than the target: a joint limit sets the pace.
    Slowed,
    /// Stopped on the path although the target is ahead.
    Blocked,
    /// A joint-space move to a target that jumped (no path to it): the tool
    /// is on no path until the move ends.
    Repositioning,
}

/// What limits the motion along the path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Limiter {
    /// Nothing: the target's own speed.
    #[default]
    None,
    /// A joint's limit (joint index 0..7 = A1..A7).
    Joint(u8, LimitKind),
    /// The path ahead leaves the reachable workspace (or a singularity
    /// where IK fails).
    Unreachable,
}

/// The tracking figures of a cycle. All distances are of the flange (the
/// TCP) computed from the command by forward kinematics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingStatus {
    /// Mode.
    pub mode: TrackingMode,
    /// What sets the pace when slowed or blocked.
    pub limiter: Limiter,
    /// Position \[m\] and orientation \[rad\] error of the command against
    /// the path point it is on (0 up to rounding, unless the safety net acted).
    pub path_error_m: f64,
    /// See `path_error_m`.
    pub path_error_rad: f64,
    /// Error against the newest accepted target \[m\], \[rad\].
    pub target_error_m: f64,
    /// See `target_error_m`.
    pub target_error_rad: f64,
    /// How far behind the target's schedule the command is \[s\].
    pub lag_s: f64,
    /// The path length still ahead to the newest target \[m\].
    pub remaining_m: f64,
    /// Speed along the path \[m/s\] (path length per second).
    pub path_speed_m_s: f64,
}

impl Default for TrackingStatus {
    fn default() -> Self {
        TrackingStatus {
            mode: TrackingMode::OnSchedule,
            limiter: Limiter::None,
            path_error_m: f64::NAN,
            path_error_rad: f64::NAN,
            target_error_m: f64::NAN,
            target_error_rad: f64::NAN,
            lag_s: f64::NAN,
            remaining_m: f64::NAN,
            path_speed_m_s: 0.0,
        }
    }
}

impl TrackingStatus {
    /// Short text, e.g. `slowed: A1 velocity` or `blocked: A3 limit ahead`.
    pub fn describe(&self) -> &'static str {
        const SLOW_V: [&str; 7] = [
            "slowed: A1 velocity",
            "slowed: A2 velocity",
            "slowed: A3 velocity",
            "slowed: A4 velocity",
            "slowed: A5 velocity",
            "slowed: A6 velocity",
            "slowed: A7 velocity",
        ];
        const SLOW_A: [&str; 7] = [
            "slowed: A1 acceleration",
            "slowed: A2 acceleration",
            "slowed: A3 acceleration",
            "slowed: A4 acceleration",
            "slowed: A5 acceleration",
            "slowed: A6 acceleration",
            "slowed: A7 acceleration",
        ];
        const SLOW_P: [&str; 7] = [
            "slowed: A1 limit ahead",
            "slowed: A2 limit ahead",
            "slowed: A3 limit ahead",
            "slowed: A4 limit ahead",
            "slowed: A5 limit ahead",
            "slowed: A6 limit ahead",
            "slowed: A7 limit ahead",
        ];
        const BLOCK_P: [&str; 7] = [
            "blocked: A1 limit ahead",
            "blocked: A2 limit ahead",
            "blocked: A3 limit ahead",
            "blocked: A4 limit ahead",
            "blocked: A5 limit ahead",
            "blocked: A6 limit ahead",
            "blocked: A7 limit ahead",
        ];
        let pick = |t: &[&'static str; 7], j: u8| t.get(j as usize).copied().unwrap_or("slowed");
        match (self.mode, self.limiter) {
            (TrackingMode::OnSchedule, _) => "on schedule",
            (TrackingMode::Slowed, Limiter::Joint(j, LimitKind::Velocity)) => pick(&SLOW_V, j),
            (TrackingMode::Slowed, Limiter::Joint(j, LimitKind::Acceleration)) => pick(&SLOW_A, j),
            (TrackingMode::Slowed, Limiter::Joint(j, LimitKind::Position)) => pick(&SLOW_P, j),
            (TrackingMode::Slowed, Limiter::Unreachable) => "slowed: unreachable ahead",
            (TrackingMode::Slowed, Limiter::None) => "slowed",
            (TrackingMode::Blocked, Limiter::Joint(j, _)) => pick(&BLOCK_P, j),
            (TrackingMode::Blocked, Limiter::Unreachable) => "blocked: unreachable ahead",
            (TrackingMode::Blocked, Limiter::None) => "blocked",
            (TrackingMode::Repositioning, _) => "repositioning: joint-space move to a new target",
        }
    }
}

/// What one cycle produced; `Copy`, fixed size (the profile is sent
/// separately at a lower rate, see [`crate::rt::thread`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleOutput {
    /// Joint position command \[rad\], within limits less margin; `None` only
    /// while [`ControlState::Waiting`].
    pub command_rad: Option<Joints>,
    /// Velocity of the command \[rad/s\] (from the ruckig filter).
    pub command_velocity_rad_s: Joints,
    /// Controller state.
    pub state: ControlState,
    /// Current arm angle λ of the command \[rad\], w.r.t. the target's frame R.
    pub lambda_rad: f64,
    /// λ the controller is moving toward \[rad\].
    pub lambda_goal_rad: f64,
    /// μ of the commanded configuration.
    pub mu: f64,
    /// Best μ in the admissible interval that holds the current λ.
    pub mu_best_reachable: f64,
    /// Best μ over all admissible intervals.
    pub mu_best_global: f64,
    /// λ of the global best \[rad\].
    pub lambda_best_global_rad: f64,
    /// The locked branch.
    pub branch: Branch,
    /// The admissible intervals of the current target on the locked branch.
    pub intervals: AdmissibleSet,
    /// Number of peak switches so far.
    pub switches: u64,
    /// `seq` of the target used.
    pub target_seq: u64,
    /// Motion along the path ([`follow::PathFollower`]; the default from
    /// [`step::Controller`]).
    pub tracking: TrackingStatus,
}

impl Default for CycleOutput {
    /// The output of a [`ControlState::Waiting`] cycle: no command, NaN for
    /// every undefined quantity.
    fn default() -> Self {
        CycleOutput {
            command_rad: None,
            command_velocity_rad_s: Joints::zeros(),
            state: ControlState::Waiting,
            lambda_rad: f64::NAN,
            lambda_goal_rad: f64::NAN,
            mu: f64::NAN,
            mu_best_reachable: f64::NAN,
            mu_best_global: f64::NAN,
            lambda_best_global_rad: f64::NAN,
            branch: Branch::STANDARD,
            intervals: AdmissibleSet::default(),
            switches: 0,
            target_seq: 0,
            tracking: TrackingStatus::default(),
        }
    }
}
