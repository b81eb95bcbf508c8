//! # armangle
//!
//! Closed-form redundancy resolution for 7-DOF S-R-S arms (KUKA LBR iiwa 7 /
//! 14, LWR4+), after "Efficient Closed-Form Task Space Manipulability for a
//! 7-DOF Serial Robot" (Robotics 2019).
//!
//! - [`kinematics`]: pure, allocation-free closed forms (projection, IK, FK,
//!   manipulability, admissible arm-angle intervals, the sweep, batch).
//! - [`config`]: typed, validated YAML configuration (robot presets).
//!
//! The core builds without the default `ros` feature.

pub mod analysis;
pub mod config;
pub mod control;
pub mod kinematics;
pub mod sim;
#[cfg(feature = "ros")]
pub mod ros;
