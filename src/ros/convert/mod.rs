//! Every conversion between the wire structs ([`super::messages`]), ROS
//! parameter values, ros2-client QoS and the domain types, in one place.
//!
//! Inbound conversions validate (finite values, unit quaternions, frames,
//! joint names) and return a typed rejection; outbound ones allocate the
//! `Vec`s the wire format needs (off the real-time path).

use super::messages::*;
use crate::config::topics::{DurabilityConfig, QosConfig, ReliabilityConfig};
use crate::kinematics::{AdmissibleSet, Joints};
use crate::viz::{NullSpaceScene, Rgba};
use nalgebra::{Isometry3, Quaternion as NaQuaternion, Translation3, UnitQuaternion};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::{ParameterValue, QosProfile};
use yaml_serde::Value;

mod commands;
mod joints;
mod markers;
mod params;
mod pose;
mod telemetry;
#[cfg(test)]
mod tests;
mod time;

pub use commands::*;
pub use joints::*;
pub use markers::*;
pub use params::*;
pub use pose::*;
pub use telemetry::*;
pub use time::*;
