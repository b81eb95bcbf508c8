//! Typed, validated configuration loaded from YAML (`msg_config/`).

pub mod robot;

pub use robot::{load_robot, load_robot_preset, RobotConfig, RobotConfigError};
