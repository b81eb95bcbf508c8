//! Typed, validated configuration loaded from YAML (`msg_config/`).

pub mod node;
pub mod robot;
pub mod topics;

pub use robot::{load_robot, load_robot_preset, RobotConfig, RobotConfigError};
