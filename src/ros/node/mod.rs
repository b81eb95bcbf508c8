//! The parts of `armangle_node`, wired together by `src/bin/armangle_node.rs`.
//!
//! ```text
//!  tokio (ROS I/O)                         armangle-rt (SCHED_FIFO, 1 kHz)
//!  target_pose, /joint_states ──latest──►  control::step()
//!  parameter services ────────tuning────►
//!  armangle-plan (50 Hz) ──────plan─────►
//!  armangle-io thread  ◄──────SPSC ring──  CycleRecord (every cycle)
//!    publishes commands (1 kHz), telemetry, profile, /diagnostics,
//!    ~/markers (built here from the telemetry and the latest target)
//! ```
//!
//! - [`control`]: starts the real-time thread and describes its set-up;
//! - [`endpoints`]: the node's subscriptions and publishers;
//! - [`tasks`]: the subscription tasks (targets in TF frames, joint states);
//! - [`io`]: the `armangle-io` thread, which drains every cycle record and
//!   publishes;
//! - [`planner`]: the `armangle-plan` thread, which replans the arm angle
//!   along the path ahead at 50 Hz;
//! - [`diagnostics`]: the `/diagnostics` status and its values;
//! - [`counters`]: what the subscription tasks count for diagnostics.

pub mod control;
pub mod counters;
pub mod diagnostics;
pub mod endpoints;
pub mod io;
pub mod planner;
pub mod tasks;
