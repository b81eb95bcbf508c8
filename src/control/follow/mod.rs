//! The node's controller (same inputs and outputs as the per-pose rule
//! [`super::step::Controller`], kept as the benchmarks' baseline): the
//! target stream as a path → the arm angle's goal with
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
//! (time comes in as [`CycleInput::now_ns`](super::CycleInput::now_ns)), no panics. All state is fixed
//! size and built in [`PathFollower::new`].
//!
//! The files follow the cycle's steps: `state` holds the constants, the
//! state and its construction; `cycle` runs one cycle; `ingest` handles the
//! start-up, the inputs' validity and the target samples joining the path;
//! `path_point` evaluates the configuration, joint bands and look-ahead at
//! points of the path; `advance` takes the step along the path and of λ
//! (and the joint-space move to a target that jumped); `goal` chooses λ's
//! goal; `output` applies the last safety net and fills the output.

mod advance;
mod cycle;
mod goal;
mod ingest;
mod output;
mod path_point;
mod state;

pub use state::{
    FollowerStats, PathFollower, BLOCKED_AFTER_CYCLES, BRANCH_EDGE_MARGIN_RAD, CATCH_UP_TIME_S,
    FOLLOWING_ERROR_HOLD_S, FOLLOWING_ERROR_TRIP_S, JUMP_MIN_M, JUMP_SPEED_M_S, PATH_DEADBAND_M,
    PATH_SPEED_MAX_M_S, PLAN_LOOK_AHEAD_S, PLAN_MAX_AGE_S, RESUME_WITHIN_M, SCHEDULE_DELAY_MAX_S,
    SETTLE_S, STREAM_GAP_MAX_S,
};
