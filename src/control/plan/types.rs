//! The planner's parameters, errors, start and results.

use crate::kinematics::{Branch, JointBound, KinError};

/// Parameters of the planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanParams {
    /// IK branch (locked along the path).
    pub branch: Branch,
    /// Margin subtracted from every joint position limit \[rad\].
    pub margin_rad: f64,
    /// Share of the joint velocity limits the self-motion may use, in (0, 1].
    pub velocity_share: f64,
    /// Cap on |dλ/dt| \[rad/s\], > 0.
    pub lambda_rate_max_rad_s: f64,
    /// w: objective units of μ given up per radian of λ motion, ≥ 0.
    pub motion_penalty: f64,
}

impl Default for PlanParams {
    /// The standard branch, the controller's margin (2°), 97 % of the
    /// velocity limits, 3 rad/s (the follower's λ rate bound), w = 1e-6
    /// per rad: it decides only between paths whose Σ μ differ by less than
    /// a millionth per radian of motion.
    fn default() -> Self {
        PlanParams {
            branch: Branch::STANDARD,
            margin_rad: 2f64.to_radians(),
            velocity_share: 0.97,
            lambda_rate_max_rad_s: 3.0,
            motion_penalty: 1e-6,
        }
    }
}

/// Why a planner could not be set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanSetupError {
    /// Capacity 0, or the grid has more than 65,535 points.
    BadSize,
    /// A parameter out of its range (the name).
    BadParam(&'static str),
}

impl core::fmt::Display for PlanSetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanSetupError::BadSize => f.write_str("planner size out of range"),
            PlanSetupError::BadParam(p) => write!(f, "planner parameter {p} out of range"),
        }
    }
}

impl std::error::Error for PlanSetupError {}

/// Why a plan call was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanError {
    /// `n` is 0 or above the capacity, or `first` is beyond it.
    BadRange,
    /// A row of the range was never filled.
    RowNotSet(usize),
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanError::BadRange => f.write_str("plan range out of the planner's capacity"),
            PlanError::RowNotSet(r) => write!(f, "plan row {r} not set"),
        }
    }
}

impl std::error::Error for PlanError {}

/// Where the plan starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// Any admissible arm angle of the first sample (an arm not yet there).
    Free,
    /// The grid cell nearest to this arm angle \[rad\] (the arm's λ).
    Lambda(f64),
}

/// What blocks the path at a sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BlockCause {
    /// This joint's limit (less the margin).
    JointLimit(JointBound),
    /// The pose has no arm angle at all on the branch (r_ref out of reach,
    /// or |q4| beyond its limit: [`KinError`]).
    Unreachable(KinError),
    /// A row given as raw tables ([`Planner::set_row`](super::Planner::set_row)): no joints to ask.
    Unlabelled,
}

/// How a plan ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanEnd {
    /// Every sample has its arm angle.
    Completed,
    /// No λ path continues to sample `sample` (index within the plan),
    /// path parameter `s`.
    Blocked {
        /// Index within the plan (0 = its first sample).
        sample: usize,
        /// The sample's path parameter.
        s: f64,
        /// What blocks it.
        cause: BlockCause,
    },
}

/// The result of [`Planner::plan`](super::Planner::plan) (the path itself: [`Planner::lambda_rad`](super::Planner::lambda_rad),
/// [`Planner::mu`](super::Planner::mu), [`Planner::cells`](super::Planner::cells)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanSummary {
    /// How it ended.
    pub end: PlanEnd,
    /// Samples planned (all of them when completed; those before the block
    /// otherwise).
    pub len: usize,
    /// Σ μ − w·Σ|Δλ| over the planned samples.
    pub score: f64,
    /// Mean μ over the planned samples (0 if none).
    pub mean_mu: f64,
    /// Σ d_k: λ motion in grid cells.
    pub motion_cells: u64,
    /// Largest |d²λ/dt²| of the planned path [rad/s²] (second differences
    /// over the sample times).
    pub peak_lambda_accel_rad_s2: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum RowState {
    Unset,
    Ok,
    Unreachable(KinError),
    Raw,
}
