//! Wire structs: the standard ROS 2 `.msg` definitions, field by field, in
//! declaration order (CDR serializes fields in order, so order is the
//! contract). Each struct names its `.msg` file; [`MessageType`] gives the
//! DDS type name. Off the real-time path: variable-length arrays are `Vec`.
//!
//! Conversions to and from the domain types live in [`super::convert`].

use ros2_client::{Message, MessageTypeName};
use serde::{Deserialize, Serialize};

/// A wire struct's ROS package and type name, for topic creation.
pub trait MessageType: Message {
    /// `(package, type)`, e.g. `("std_msgs", "Float64")`.
    const TYPE: (&'static str, &'static str);

    /// The [`MessageTypeName`] ros2-client wants.
    fn type_name() -> MessageTypeName {
        MessageTypeName::new(Self::TYPE.0, Self::TYPE.1)
    }
}

macro_rules! message {
    ($t:ty, $pkg:literal, $name:literal) => {
        impl Message for $t {}
        impl MessageType for $t {
            const TYPE: (&'static str, &'static str) = ($pkg, $name);
        }
    };
}

/// `builtin_interfaces/Time`: `int32 sec`, `uint32 nanosec`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds since the epoch.
    pub sec: i32,
    /// Nanoseconds within the second, < 1e9.
    pub nanosec: u32,
}

/// `builtin_interfaces/Duration`: `int32 sec`, `uint32 nanosec`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, < 1e9.
    pub nanosec: u32,
}

/// `std_msgs/Header`: `builtin_interfaces/Time stamp`, `string frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: String,
}

/// `geometry_msgs/Point`: `float64 x, y, z`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x [m].
    pub x: f64,
    /// y [m].
    pub y: f64,
    /// z [m].
    pub z: f64,
}

/// `geometry_msgs/Quaternion`: `float64 x, y, z, w` (default w = 1 in the
/// .msg file; `Default` here mirrors that).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/Vector3`: `float64 x, y, z`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Pose`: `Point position`, `Quaternion orientation`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position [m].
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseStamped`: `std_msgs/Header header`, `Pose pose`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose in `header.frame_id`.
    pub pose: Pose,
}
message!(PoseStamped, "geometry_msgs", "PoseStamped");

/// `sensor_msgs/JointState`: `Header header`, `string[] name`,
/// `float64[] position`, `float64[] velocity`, `float64[] effort`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions [rad].
    pub position: Vec<f64>,
    /// Velocities [rad/s] (may be empty).
    pub velocity: Vec<f64>,
    /// Efforts [N·m] (may be empty).
    pub effort: Vec<f64>,
}
message!(JointState, "sensor_msgs", "JointState");

/// `std_msgs/Float64`: `float64 data`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The value.
    pub data: f64,
}
message!(Float64, "std_msgs", "Float64");

/// `std_msgs/MultiArrayDimension`: `string label`, `uint32 size`, `uint32 stride`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Size of the dimension.
    pub size: u32,
    /// Stride of the dimension.
    pub stride: u32,
}

/// `std_msgs/MultiArrayLayout`: `MultiArrayDimension[] dim`, `uint32 data_offset`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions, outermost first.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding elements at the front of `data`.
    pub data_offset: u32,
}

/// `std_msgs/Float64MultiArray`: `MultiArrayLayout layout`, `float64[] data`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Layout of `data`.
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}
message!(Float64MultiArray, "std_msgs", "Float64MultiArray");

/// `trajectory_msgs/JointTrajectoryPoint`: `float64[] positions, velocities,
/// accelerations, effort`, `builtin_interfaces/Duration time_from_start`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Positions [rad].
    pub positions: Vec<f64>,
    /// Velocities [rad/s].
    pub velocities: Vec<f64>,
    /// Accelerations [rad/s²].
    pub accelerations: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
    /// When to reach this point, from `header.stamp`.
    pub time_from_start: Duration,
}

/// `trajectory_msgs/JointTrajectory`: `Header header`, `string[] joint_names`,
/// `JointTrajectoryPoint[] points`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Stamp (zero = start now).
    pub header: Header,
    /// Joint names, the order of every point's arrays.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<JointTrajectoryPoint>,
}
message!(JointTrajectory, "trajectory_msgs", "JointTrajectory");

/// `diagnostic_msgs/KeyValue`: `string key`, `string value`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus`: `byte level`, `string name`,
/// `string message`, `string hardware_id`, `KeyValue[] values`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`DiagnosticStatus::OK`], `WARN`, `ERROR` or `STALE`.
    pub level: u8,
    /// Component name.
    pub name: String,
    /// Human-readable summary.
    pub message: String,
    /// Hardware identifier.
    pub hardware_id: String,
    /// Key/value details.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// `byte OK=0`.
    pub const OK: u8 = 0;
    /// `byte WARN=1`.
    pub const WARN: u8 = 1;
    /// `byte ERROR=2`.
    pub const ERROR: u8 = 2;
    /// `byte STALE=3`.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/DiagnosticArray`: `Header header`, `DiagnosticStatus[] status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}
message!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");
