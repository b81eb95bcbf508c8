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

/// `rosgraph_msgs/Clock`: `builtin_interfaces/Time clock`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Clock {
    /// The simulated time.
    pub clock: Time,
}
message!(Clock, "rosgraph_msgs", "Clock");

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
    /// x \[m\].
    pub x: f64,
    /// y \[m\].
    pub y: f64,
    /// z \[m\].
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
    /// Position \[m\].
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

/// `nav_msgs/Path`: `std_msgs/Header header`, `geometry_msgs/PoseStamped[] poses`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    /// The frame of every pose, and the path's stamp.
    pub header: Header,
    /// The poses in order; their stamps are their times.
    pub poses: Vec<PoseStamped>,
}
message!(Path, "nav_msgs", "Path");

/// `sensor_msgs/JointState`: `Header header`, `string[] name`,
/// `float64[] position`, `float64[] velocity`, `float64[] effort`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions \[rad\].
    pub position: Vec<f64>,
    /// Velocities \[rad/s\] (may be empty).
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
    /// Positions \[rad\].
    pub positions: Vec<f64>,
    /// Velocities \[rad/s\].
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

/// `std_msgs/ColorRGBA`: `float32 r, g, b, a`, each in [0, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ColorRGBA {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity (0 = invisible).
    pub a: f32,
}

/// `sensor_msgs/CompressedImage`: `std_msgs/Header header`, `string format`,
/// `uint8[] data`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp and frame.
    pub header: Header,
    /// Encoding, e.g. `jpeg` or `png`.
    pub format: String,
    /// The compressed image.
    pub data: Vec<u8>,
}

/// `visualization_msgs/UVCoordinate`: `float32 u, v`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UVCoordinate {
    /// Horizontal texture coordinate, [0, 1].
    pub u: f32,
    /// Vertical texture coordinate, [0, 1].
    pub v: f32,
}

/// `visualization_msgs/MeshFile`: `string filename`, `uint8[] data`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MeshFile {
    /// File name (its extension tells the format).
    pub filename: String,
    /// The file's bytes.
    pub data: Vec<u8>,
}

/// `visualization_msgs/Marker` as of ROS 2 Jazzy, fields in `.msg` order:
/// `header`, `ns`, `id`, `type`, `action`, `pose`, `scale`, `color`,
/// `lifetime`, `frame_locked`, `points`, `colors`, `texture_resource`,
/// `texture`, `uv_coordinates`, `text`, `mesh_resource`, `mesh_file`,
/// `mesh_use_embedded_materials`. (Humble and older lack the texture and
/// mesh-file fields; this struct is the Jazzy layout.)
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Marker {
    /// Stamp and the frame the marker is drawn in.
    pub header: Header,
    /// Namespace; (`ns`, `id`) names the marker.
    pub ns: String,
    /// Id within the namespace.
    pub id: i32,
    /// Shape: [`Marker::ARROW`] … [`Marker::TRIANGLE_LIST`].
    #[serde(rename = "type")]
    pub type_: i32,
    /// [`Marker::ADD`], [`Marker::DELETE`] or [`Marker::DELETEALL`].
    pub action: i32,
    /// Pose of the marker in `header.frame_id`.
    pub pose: Pose,
    /// Size \[m\]; meaning per type (line width in `x` for lines, text height
    /// in `z` for text).
    pub scale: Vector3,
    /// Colour (of the whole marker unless `colors` is given).
    pub color: ColorRGBA,
    /// Automatic deletion after this long; zero = never.
    pub lifetime: Duration,
    /// Re-transform into its frame every frame.
    pub frame_locked: bool,
    /// Points of list and strip types \[m\], in the marker's pose.
    pub points: Vec<Point>,
    /// Per-point colours: empty or as many as `points`.
    pub colors: Vec<ColorRGBA>,
    /// Texture URI (`embedded://name` for `texture`).
    pub texture_resource: String,
    /// Embedded texture.
    pub texture: CompressedImage,
    /// Texture coordinates per vertex.
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text of [`Marker::TEXT_VIEW_FACING`].
    pub text: String,
    /// Mesh URI of [`Marker::MESH_RESOURCE`].
    pub mesh_resource: String,
    /// Embedded mesh file.
    pub mesh_file: MeshFile,
    /// Use the mesh's own materials.
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    /// `int32 ARROW=0`.
    pub const ARROW: i32 = 0;
    /// `int32 CUBE=1`.
    pub const CUBE: i32 = 1;
    /// `int32 SPHERE=2`.
    pub const SPHERE: i32 = 2;
    /// `int32 CYLINDER=3`.
    pub const CYLINDER: i32 = 3;
    /// `int32 LINE_STRIP=4`.
    pub const LINE_STRIP: i32 = 4;
    /// `int32 LINE_LIST=5`.
    pub const LINE_LIST: i32 = 5;
    /// `int32 CUBE_LIST=6`.
    pub const CUBE_LIST: i32 = 6;
    /// `int32 SPHERE_LIST=7`.
    pub const SPHERE_LIST: i32 = 7;
    /// `int32 POINTS=8`.
    pub const POINTS: i32 = 8;
    /// `int32 TEXT_VIEW_FACING=9`.
    pub const TEXT_VIEW_FACING: i32 = 9;
    /// `int32 MESH_RESOURCE=10`.
    pub const MESH_RESOURCE: i32 = 10;
    /// `int32 TRIANGLE_LIST=11`.
    pub const TRIANGLE_LIST: i32 = 11;
    /// `int32 ADD=0` (also `MODIFY`).
    pub const ADD: i32 = 0;
    /// `int32 DELETE=2`.
    pub const DELETE: i32 = 2;
    /// `int32 DELETEALL=3`.
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/MarkerArray`: `Marker[] markers`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MarkerArray {
    /// The markers, processed in order.
    pub markers: Vec<Marker>,
}
message!(MarkerArray, "visualization_msgs", "MarkerArray");

/// `geometry_msgs/Transform`: `Vector3 translation`, `Quaternion rotation`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation \[m\].
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`: `std_msgs/Header header`,
/// `string child_frame_id`, `Transform transform` (the child frame's pose
/// in `header.frame_id`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// The child frame's pose in the parent frame.
    pub transform: Transform,
}

/// `tf2_msgs/TFMessage`: `geometry_msgs/TransformStamped[] transforms`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}
message!(TFMessage, "tf2_msgs", "TFMessage");

/// `std_msgs/String`: `string data`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMessage {
    /// The text.
    pub data: String,
}
message!(StringMessage, "std_msgs", "String");
