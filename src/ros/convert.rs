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

// ---------------------------------------------------------------- time

/// ROS time now ([`super::clock`]: wall or simulated) as a
/// `builtin_interfaces/Time` (header stamps).
pub fn stamp_now() -> Time {
    time_from_ns(super::clock::now_ns())
}

/// Nanoseconds since the epoch → `builtin_interfaces/Time` (clamped to its
/// range; negatives give zero).
pub fn time_from_ns(ns: i64) -> Time {
    let ns = ns.max(0);
    Time {
        sec: (ns / 1_000_000_000).min(i32::MAX as i64) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

/// `builtin_interfaces/Time` → nanoseconds since the epoch.
pub fn time_to_ns(t: &Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

/// Refuses a target whose non-zero `stamp` is older than `timeout_s` by the
/// ROS time `now_ns`: a replayed or delayed target must not count as fresh.
/// A zero stamp means "now"; a stamp ahead of the clock is accepted.
pub fn check_target_stamp(
    stamp: &Time,
    now_ns: i64,
    timeout_s: f64,
) -> Result<(), TargetRejection> {
    if stamp.sec == 0 && stamp.nanosec == 0 {
        return Ok(());
    }
    let age_s = (now_ns - time_to_ns(stamp)) as f64 * 1e-9;
    if age_s > timeout_s {
        return Err(TargetRejection::Stale { age_s, timeout_s });
    }
    Ok(())
}

/// A `builtin_interfaces/Duration` of `s` \[s\] (≥ 0; negatives clamp to 0).
pub fn duration_from_secs(s: f64) -> Duration {
    let s = s.max(0.0);
    let sec = s.floor();
    Duration {
        sec: sec.min(i32::MAX as f64) as i32,
        nanosec: (((s - sec) * 1e9).round() as u32).min(999_999_999),
    }
}

/// A header stamped now in `frame_id`.
pub fn header_now(frame_id: &str) -> Header {
    Header {
        stamp: stamp_now(),
        frame_id: frame_id.to_string(),
    }
}

// ---------------------------------------------------------------- target pose

/// How far from unit norm a quaternion may be and still be normalized.
pub const QUATERNION_NORM_TOL: f64 = 1e-3;

/// Why a target pose was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TargetRejection {
    /// `header.frame_id` is not the base frame.
    #[error("target frame '{got}' is not the base frame '{expected}'")]
    Frame {
        /// The received frame.
        got: String,
        /// The required frame.
        expected: String,
    },
    /// No transform from `header.frame_id` into the base frame (yet).
    #[error("no transform from the target frame '{frame}' into the base frame '{base}': {reason}")]
    NoTransform {
        /// The received frame.
        frame: String,
        /// The base frame.
        base: String,
        /// Why the lookup failed.
        reason: String,
    },
    /// A stamp older than `target_timeout_s` by the node's ROS clock.
    #[error("target stamp is {age_s:.3} s old, older than target_timeout_s {timeout_s} s")]
    Stale {
        /// Age of the stamp \[s\].
        age_s: f64,
        /// The bound \[s\].
        timeout_s: f64,
    },
    /// NaN or infinity in position or orientation.
    #[error("target pose contains NaN or infinity")]
    NonFinite,
    /// |q| differs from 1 by more than [`QUATERNION_NORM_TOL`].
    #[error("target quaternion norm {norm} is not within {QUATERNION_NORM_TOL} of 1")]
    Quaternion {
        /// The norm received.
        norm: f64,
    },
}

/// `geometry_msgs/PoseStamped` → TCP pose in the base frame, validated: frame
/// must equal `base_frame` (either with or without a leading `/`), all
/// values finite, quaternion within 1e-3 of unit norm (then normalized).
pub fn target_from_pose_stamped(
    msg: &PoseStamped,
    base_frame: &str,
) -> Result<Isometry3<f64>, TargetRejection> {
    let t = pose_in_header_frame(msg)?;
    if msg.header.frame_id.is_empty()
        || crate::tf::frame_name(&msg.header.frame_id) != crate::tf::frame_name(base_frame)
    {
        return Err(TargetRejection::Frame {
            got: msg.header.frame_id.clone(),
            expected: base_frame.to_string(),
        });
    }
    Ok(t)
}

/// `geometry_msgs/PoseStamped` → the pose in `header.frame_id`, validated as
/// [`target_from_pose_stamped`] except for the frame (which must only be
/// non-empty).
pub fn pose_in_header_frame(msg: &PoseStamped) -> Result<Isometry3<f64>, TargetRejection> {
    if crate::tf::frame_name(&msg.header.frame_id).is_empty() {
        if !pose_is_finite(&msg.pose) {
            return Err(TargetRejection::NonFinite);
        }
        return Err(TargetRejection::Frame {
            got: msg.header.frame_id.clone(),
            expected: "a named frame".to_string(),
        });
    }
    isometry_from_pose(&msg.pose)
}

fn pose_is_finite(pose: &Pose) -> bool {
    let (p, o) = (&pose.position, &pose.orientation);
    [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        .iter()
        .all(|v| v.is_finite())
}

/// A `nav_msgs/Path` in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PathInFrame {
    /// The path's frame.
    pub frame: String,
    /// The poses in it.
    pub poses: Vec<Isometry3<f64>>,
    /// Their stamps \[s\] (`None` unless every pose is stamped).
    pub stamps_s: Option<Vec<f64>>,
}

/// `nav_msgs/Path` → its frame, its poses and their stamps. Each pose's own
/// frame must be empty or the path's; every pose is validated as a target
/// is.
pub fn path_in_header_frame(msg: &Path) -> Result<PathInFrame, TargetRejection> {
    let frame = crate::tf::frame_name(&msg.header.frame_id);
    if frame.is_empty() {
        return Err(TargetRejection::Frame {
            got: msg.header.frame_id.clone(),
            expected: "a named frame".to_string(),
        });
    }
    let mut poses = Vec::with_capacity(msg.poses.len());
    let mut stamps = Vec::with_capacity(msg.poses.len());
    for p in &msg.poses {
        let own = crate::tf::frame_name(&p.header.frame_id);
        if !own.is_empty() && own != frame {
            return Err(TargetRejection::Frame {
                got: p.header.frame_id.clone(),
                expected: msg.header.frame_id.clone(),
            });
        }
        poses.push(isometry_from_pose(&p.pose)?);
        stamps.push(stamp_ns(&p.header.stamp).map(|ns| ns as f64 * 1e-9));
    }
    Ok(PathInFrame {
        frame: frame.to_string(),
        poses,
        stamps_s: stamps.into_iter().collect(),
    })
}

/// A `geometry_msgs/Pose` as an isometry: finite, quaternion within
/// [`QUATERNION_NORM_TOL`] of unit norm (then normalized).
fn isometry_from_pose(pose: &Pose) -> Result<Isometry3<f64>, TargetRejection> {
    if !pose_is_finite(pose) {
        return Err(TargetRejection::NonFinite);
    }
    let (p, o) = (&pose.position, &pose.orientation);
    let q = NaQuaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOL {
        return Err(TargetRejection::Quaternion { norm });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(p.x, p.y, p.z),
        UnitQuaternion::new_normalize(q),
    ))
}

/// A header stamp in nanoseconds; `None` for the zero stamp ("latest" in
/// tf2) and for stamps before the epoch.
pub fn stamp_ns(t: &Time) -> Option<u64> {
    if t.sec < 0 || (t.sec == 0 && t.nanosec == 0) {
        return None;
    }
    Some(t.sec as u64 * 1_000_000_000 + u64::from(t.nanosec))
}

/// `geometry_msgs/Transform` → isometry: finite values, quaternion within
/// 1e-3 of unit norm (then normalized).
pub fn isometry_from_transform(t: &Transform) -> Result<Isometry3<f64>, String> {
    let (v, o) = (&t.translation, &t.rotation);
    if ![v.x, v.y, v.z, o.x, o.y, o.z, o.w]
        .iter()
        .all(|x| x.is_finite())
    {
        return Err("NaN or infinity in the transform".into());
    }
    let q = NaQuaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOL {
        return Err(format!(
            "rotation quaternion norm {norm} is not within {QUATERNION_NORM_TOL} of 1"
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(v.x, v.y, v.z),
        UnitQuaternion::new_normalize(q),
    ))
}

/// Isometry → `geometry_msgs/TransformStamped` of `child` in `parent` at `stamp`.
pub fn transform_stamped(
    parent: &str,
    child: &str,
    t_parent_child: &Isometry3<f64>,
    stamp: Time,
) -> TransformStamped {
    let v = t_parent_child.translation.vector;
    let q = t_parent_child.rotation.quaternion();
    TransformStamped {
        header: Header {
            stamp,
            frame_id: parent.to_string(),
        },
        child_frame_id: child.to_string(),
        transform: Transform {
            translation: Vector3 {
                x: v.x,
                y: v.y,
                z: v.z,
            },
            rotation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    }
}

/// TCP pose → `geometry_msgs/PoseStamped` in `frame_id`, stamped now.
pub fn pose_stamped_from_isometry(t: &Isometry3<f64>, frame_id: &str) -> PoseStamped {
    let q = t.rotation.quaternion();
    PoseStamped {
        header: header_now(frame_id),
        pose: Pose {
            position: Point {
                x: t.translation.x,
                y: t.translation.y,
                z: t.translation.z,
            },
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
    }
}

// ---------------------------------------------------------------- joint states

/// Why a joint state was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum JointStateRejection {
    /// `position` and `name` differ in length.
    #[error("joint state has {names} names but {positions} positions")]
    LengthMismatch {
        /// `name.len()`.
        names: usize,
        /// `position.len()`.
        positions: usize,
    },
    /// A configured joint is not in the message.
    #[error("joint state lacks joint '{0}'")]
    MissingJoint(String),
    /// A position of a configured joint is NaN or infinite.
    #[error("joint state position of '{0}' is not finite")]
    NonFinite(String),
}

/// Matches `sensor_msgs/JointState` names to the robot's A1..A7 order. Other
/// joints in the message are ignored; order does not matter.
#[derive(Clone, Debug)]
pub struct JointMatcher {
    names: [String; 7],
}

impl JointMatcher {
    /// For the robot's joint names A1..A7.
    pub fn new(names: &[String; 7]) -> Self {
        JointMatcher {
            names: names.clone(),
        }
    }

    /// The positions \[rad\] of the 7 joints in A1..A7 order, and the
    /// velocities if the message carries them for every joint.
    pub fn positions(
        &self,
        msg: &JointState,
    ) -> Result<(Joints, Option<Joints>), JointStateRejection> {
        if msg.position.len() != msg.name.len() {
            return Err(JointStateRejection::LengthMismatch {
                names: msg.name.len(),
                positions: msg.position.len(),
            });
        }
        let has_vel = msg.velocity.len() == msg.name.len();
        let mut q = Joints::zeros();
        let mut v = Joints::zeros();
        for (i, want) in self.names.iter().enumerate() {
            let k = msg
                .name
                .iter()
                .position(|n| n == want)
                .ok_or_else(|| JointStateRejection::MissingJoint(want.clone()))?;
            let x = msg.position[k];
            if !x.is_finite() {
                return Err(JointStateRejection::NonFinite(want.clone()));
            }
            q[i] = x;
            if has_vel {
                v[i] = msg.velocity[k];
            }
        }
        let vel = (has_vel && v.iter().all(|x| x.is_finite())).then_some(v);
        Ok((q, vel))
    }
}

/// A `sensor_msgs/JointState` with names, positions \[rad\] and velocities \[rad/s\].
pub fn joint_state(names: &[String; 7], q: &[f64; 7], v: &[f64; 7]) -> JointState {
    JointState {
        header: header_now(""),
        name: names.to_vec(),
        position: q.to_vec(),
        velocity: v.to_vec(),
        effort: Vec::new(),
    }
}

// ---------------------------------------------------------------- commands

/// Joint command → `std_msgs/Float64MultiArray`: 7 values in A1..A7 order
/// (what forward_command_controller reads; it ignores the layout), and one
/// layout dimension `{label: "cycle=<n>", size: 7, stride: 7}` naming the
/// control cycle it came from, so a receiver that misses messages (best-effort
/// transport) can still judge the velocity between the ones it got.
pub fn command_multi_array(q: &Joints, cycle: u64) -> Float64MultiArray {
    Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: format!("{CYCLE_LABEL_PREFIX}{cycle}"),
                size: 7,
                stride: 7,
            }],
            data_offset: 0,
        },
        data: q.iter().copied().collect(),
    }
}

/// Prefix of the command layout label that carries the control cycle.
pub const CYCLE_LABEL_PREFIX: &str = "cycle=";

/// The control cycle named by a command's layout (see
/// [`command_multi_array`]), if any.
pub fn command_cycle(msg: &Float64MultiArray) -> Option<u64> {
    msg.layout
        .dim
        .first()?
        .label
        .strip_prefix(CYCLE_LABEL_PREFIX)?
        .parse()
        .ok()
}

/// Joint command → `trajectory_msgs/JointTrajectory` with one point reached
/// `time_from_start_s` after now (header stamp zero = "start now").
pub fn command_trajectory(
    names: &[String; 7],
    q: &Joints,
    v: &Joints,
    time_from_start_s: f64,
) -> JointTrajectory {
    JointTrajectory {
        header: Header::default(),
        joint_names: names.to_vec(),
        points: vec![JointTrajectoryPoint {
            positions: q.iter().copied().collect(),
            velocities: v.iter().copied().collect(),
            accelerations: Vec::new(),
            effort: Vec::new(),
            time_from_start: duration_from_secs(time_from_start_s),
        }],
    }
}

/// Why a command (on the simulator side) was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CommandRejection {
    /// Not 7 values / no point / missing joint.
    #[error("command shape: {0}")]
    Shape(String),
    /// NaN or infinity.
    #[error("command contains NaN or infinity")]
    NonFinite,
}

/// `std_msgs/Float64MultiArray` → 7 joint positions (exactly 7 finite values,
/// after `layout.data_offset`).
pub fn joints_from_multi_array(msg: &Float64MultiArray) -> Result<[f64; 7], CommandRejection> {
    let d = msg
        .data
        .get(msg.layout.data_offset as usize..)
        .unwrap_or(&[]);
    let q: [f64; 7] = d
        .try_into()
        .map_err(|_| CommandRejection::Shape(format!("{} values, expected 7", d.len())))?;
    if !q.iter().all(|x| x.is_finite()) {
        return Err(CommandRejection::NonFinite);
    }
    Ok(q)
}

/// `trajectory_msgs/JointTrajectory` → the last point's positions, matched
/// by name to `names`.
pub fn joints_from_trajectory(
    msg: &JointTrajectory,
    names: &[String; 7],
) -> Result<[f64; 7], CommandRejection> {
    let pt = msg
        .points
        .last()
        .ok_or_else(|| CommandRejection::Shape("no points".into()))?;
    if pt.positions.len() != msg.joint_names.len() {
        return Err(CommandRejection::Shape(format!(
            "{} names but {} positions",
            msg.joint_names.len(),
            pt.positions.len()
        )));
    }
    let mut q = [0.0; 7];
    for (i, want) in names.iter().enumerate() {
        let k = msg
            .joint_names
            .iter()
            .position(|n| n == want)
            .ok_or_else(|| CommandRejection::Shape(format!("missing joint '{want}'")))?;
        q[i] = pt.positions[k];
    }
    if !q.iter().all(|x| x.is_finite()) {
        return Err(CommandRejection::NonFinite);
    }
    Ok(q)
}

// ---------------------------------------------------------------- telemetry

/// A scalar → `std_msgs/Float64`.
pub fn float64(x: f64) -> Float64 {
    Float64 { data: x }
}

/// The labels of `~/tracking_error`'s entries, in order.
pub const TRACKING_LABELS: [&str; 8] = [
    "path_error_m",
    "path_error_rad",
    "target_error_m",
    "target_error_rad",
    "lag_s",
    "remaining_m",
    "path_speed_m_s",
    "mode",
];

/// `~/tracking_error`: the flange's error against the path point it is on
/// and against the newest target (position \[m\], orientation \[rad\]), the
/// lag behind the target's schedule \[s\], the path length still ahead
/// \[m\], the speed along the path \[m/s\] and the mode (0 on schedule,
/// 1 slowed, 2 blocked, 3 repositioning), one labelled dimension per entry
/// ([`TRACKING_LABELS`]).
pub fn tracking_multi_array(t: &crate::control::TrackingStatus) -> Float64MultiArray {
    use crate::control::TrackingMode;
    let mode = match t.mode {
        TrackingMode::OnSchedule => 0.0,
        TrackingMode::Slowed => 1.0,
        TrackingMode::Blocked => 2.0,
        TrackingMode::Repositioning => 3.0,
    };
    Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: TRACKING_LABELS.join(","),
                size: TRACKING_LABELS.len() as u32,
                stride: TRACKING_LABELS.len() as u32,
            }],
            data_offset: 0,
        },
        data: vec![
            t.path_error_m,
            t.path_error_rad,
            t.target_error_m,
            t.target_error_rad,
            t.lag_s,
            t.remaining_m,
            t.path_speed_m_s,
            mode,
        ],
    }
}

/// The label of `null_space_profile`'s single dimension:
/// `lambda_rad: start=<λ_0> step=<Δλ>`, so that sample k is at
/// λ_k = start + k·step \[rad\].
pub fn profile_label(start_rad: f64, step_rad: f64) -> String {
    format!("lambda_rad: start={start_rad:.9} step={step_rad:.9}")
}

/// μ on the λ grid → `std_msgs/Float64MultiArray`: one dimension,
/// `label` = [`profile_label`], `size` = `stride` = n, `data_offset` 0;
/// `data[k]` = μ(λ_k), NaN where λ_k is inadmissible.
pub fn profile_multi_array(start_rad: f64, step_rad: f64, mu: &[f64]) -> Float64MultiArray {
    let n = mu.len() as u32;
    Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: profile_label(start_rad, step_rad),
                size: n,
                stride: n,
            }],
            data_offset: 0,
        },
        data: mu.to_vec(),
    }
}

/// Admissible intervals as text, degrees with one decimal and the bounding
/// limits, e.g. `[-170.2, 35.1] (A5-, A2+); [60.0, 120.5] (A2+, A3-)`;
/// `full circle` if unbounded, `none` if empty.
pub fn intervals_text(set: &AdmissibleSet) -> String {
    if set.is_empty() {
        return "none".into();
    }
    let bound = |b: Option<crate::kinematics::JointBound>| match b {
        None => "-".to_string(),
        Some(b) => b.to_string(),
    };
    set.intervals()
        .iter()
        .map(|iv| {
            if iv.is_full_circle() {
                "full circle".to_string()
            } else {
                format!(
                    "[{:.1}, {:.1}] ({}, {})",
                    iv.lo_rad.to_degrees(),
                    iv.hi_rad.to_degrees(),
                    bound(iv.lo_bound),
                    bound(iv.hi_bound)
                )
            }
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// One `diagnostic_msgs/DiagnosticStatus` inside a `DiagnosticArray`
/// stamped now.
pub fn diagnostic_array(
    level: u8,
    name: &str,
    message: &str,
    hardware_id: &str,
    values: Vec<(&str, String)>,
) -> DiagnosticArray {
    DiagnosticArray {
        header: header_now(""),
        status: vec![DiagnosticStatus {
            level,
            name: name.to_string(),
            message: message.to_string(),
            hardware_id: hardware_id.to_string(),
            values: values
                .into_iter()
                .map(|(k, v)| KeyValue {
                    key: k.to_string(),
                    value: v,
                })
                .collect(),
        }],
    }
}

// ---------------------------------------------------------------- markers

/// Namespaces and ids of the `~/markers` array. Each element has its own
/// namespace (so RViz can toggle it) and a fixed id; (ns, id) pairs are
/// unique and stable from message to message.
pub mod marker_ns {
    /// Elbow circle, `LINE_STRIP`, per-point μ colours (id 1).
    pub const ELBOW_CIRCLE: (&str, i32) = ("elbow_circle", 1);
    /// Shoulder–wrist axis, `LINE_STRIP` of 2 points (id 2).
    pub const AXIS: (&str, i32) = ("shoulder_wrist_axis", 2);
    /// Elbow of the commanded joints, `SPHERE` (id 3).
    pub const ELBOW_CURRENT: (&str, i32) = ("elbow_current", 3);
    /// Elbow at the λ the controller moves toward, `SPHERE` (id 4).
    pub const ELBOW_GOAL: (&str, i32) = ("elbow_goal", 4);
    /// Elbow at the global optimum when it differs from the goal, `SPHERE` (id 5).
    pub const ELBOW_GLOBAL: (&str, i32) = ("elbow_global_optimum", 5);
    /// λ, μ and the state, `TEXT_VIEW_FACING` (id 6).
    pub const LABEL: (&str, i32) = ("label", 6);
    /// Base–shoulder–elbow–wrist–flange, `LINE_STRIP` of 5 points (id 7).
    pub const ARM: (&str, i32) = ("arm", 7);
}

/// Where and how long the markers of one `~/markers` message live.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerFrame {
    /// Frame of every marker (the robot's base frame).
    pub frame_id: String,
    /// Header stamp of every marker.
    pub stamp: Time,
    /// Lifetime of every added marker: they vanish this long after the last
    /// message (e.g. when the node stops).
    pub lifetime: Duration,
}

fn color(c: Rgba) -> ColorRGBA {
    ColorRGBA {
        r: c.r,
        g: c.g,
        b: c.b,
        a: c.a,
    }
}

fn point(v: &nalgebra::Vector3<f64>) -> Point {
    Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn rgba(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

/// Width \[m\] of the elbow-circle line.
const CIRCLE_WIDTH_M: f64 = 0.01;
/// Width \[m\] of the arm's link line.
const ARM_WIDTH_M: f64 = 0.02;
/// Width \[m\] of the shoulder–wrist axis line.
const AXIS_WIDTH_M: f64 = 0.006;
/// Diameter \[m\] of the current-elbow sphere.
const ELBOW_DIAMETER_M: f64 = 0.05;
/// Diameter \[m\] of the optimum spheres.
const OPTIMUM_DIAMETER_M: f64 = 0.04;
/// Text height \[m\] of the label.
const LABEL_HEIGHT_M: f64 = 0.04;
/// Height \[m\] of the label above the current elbow.
const LABEL_OFFSET_M: f64 = 0.12;

fn marker(f: &MarkerFrame, (ns, id): (&str, i32), type_: i32) -> Marker {
    Marker {
        header: Header {
            stamp: f.stamp,
            frame_id: f.frame_id.clone(),
        },
        ns: ns.to_string(),
        id,
        type_,
        action: Marker::ADD,
        lifetime: f.lifetime,
        ..Default::default()
    }
}

fn line_strip(
    f: &MarkerFrame,
    key: (&str, i32),
    pts: &[nalgebra::Vector3<f64>],
    width_m: f64,
    c: ColorRGBA,
) -> Marker {
    Marker {
        points: pts.iter().map(point).collect(),
        scale: Vector3 {
            x: width_m,
            y: 0.0,
            z: 0.0,
        },
        color: c,
        ..marker(f, key, Marker::LINE_STRIP)
    }
}

fn sphere(
    f: &MarkerFrame,
    key: (&str, i32),
    at: &nalgebra::Vector3<f64>,
    d_m: f64,
    c: ColorRGBA,
) -> Marker {
    Marker {
        pose: Pose {
            position: point(at),
            orientation: Quaternion::default(),
        },
        scale: Vector3 {
            x: d_m,
            y: d_m,
            z: d_m,
        },
        color: c,
        ..marker(f, key, Marker::SPHERE)
    }
}

/// The `DELETEALL` that opens every `~/markers` array: whatever the previous
/// message drew and this one does not (an optimum that now coincides with the
/// goal, the circle of a withdrawn target) disappears.
fn delete_all(f: &MarkerFrame) -> Marker {
    Marker {
        action: Marker::DELETEALL,
        ..marker(f, ("", 0), Marker::ARROW)
    }
}

/// The arm, the current elbow and the label (markers shared by both arrays).
fn arm_markers(f: &MarkerFrame, arm_m: &[nalgebra::Vector3<f64>; 5], label: &str) -> [Marker; 3] {
    let elbow = arm_m[2];
    let mut text = marker(f, marker_ns::LABEL, Marker::TEXT_VIEW_FACING);
    text.pose.position = point(&(elbow + nalgebra::Vector3::new(0.0, 0.0, LABEL_OFFSET_M)));
    text.scale.z = LABEL_HEIGHT_M;
    text.color = rgba(1.0, 1.0, 1.0, 1.0);
    text.text = label.to_string();
    [
        line_strip(
            f,
            marker_ns::ARM,
            arm_m,
            ARM_WIDTH_M,
            rgba(0.8, 0.8, 0.85, 1.0),
        ),
        sphere(
            f,
            marker_ns::ELBOW_CURRENT,
            &elbow,
            ELBOW_DIAMETER_M,
            rgba(1.0, 1.0, 1.0, 1.0),
        ),
        text,
    ]
}

/// A [`NullSpaceScene`] → `visualization_msgs/MarkerArray` in `f.frame_id`
/// (the base frame; the scene is in it already): a `DELETEALL` first, then
/// the elbow circle (`LINE_STRIP`, one colour per point: `colors.len() ==
/// points.len()`), the shoulder–wrist axis, the arm's links, the current
/// elbow, the goal elbow and (if present) the global optimum as spheres, and
/// the label — namespaces and ids per [`marker_ns`].
pub fn scene_marker_array(scene: &NullSpaceScene, f: &MarkerFrame) -> MarkerArray {
    let mut markers = Vec::with_capacity(8);
    markers.push(delete_all(f));
    let mut circle = line_strip(
        f,
        marker_ns::ELBOW_CIRCLE,
        &scene.circle_m,
        CIRCLE_WIDTH_M,
        rgba(1.0, 1.0, 1.0, 1.0),
    );
    circle.colors = scene.circle_colors.iter().copied().map(color).collect();
    markers.push(circle);
    markers.push(line_strip(
        f,
        marker_ns::AXIS,
        &scene.axis_m,
        AXIS_WIDTH_M,
        rgba(0.0, 0.6, 1.0, 1.0),
    ));
    markers.extend(arm_markers(f, &scene.arm_m, &scene.label));
    if let Some(g) = &scene.elbow_goal_m {
        markers.push(sphere(
            f,
            marker_ns::ELBOW_GOAL,
            g,
            OPTIMUM_DIAMETER_M,
            rgba(0.1, 0.3, 1.0, 1.0),
        ));
    }
    if let Some(g) = &scene.elbow_global_m {
        markers.push(sphere(
            f,
            marker_ns::ELBOW_GLOBAL,
            g,
            OPTIMUM_DIAMETER_M,
            rgba(1.0, 0.0, 1.0, 1.0),
        ));
    }
    MarkerArray { markers }
}

/// When there is no null space to draw (no valid target or profile): a
/// `DELETEALL`, then only the arm's links `arm_m` (base, shoulder, elbow,
/// wrist, flange \[m\], e.g. [`crate::viz::arm_points`]), the current elbow and
/// the label.
pub fn arm_marker_array(
    arm_m: &[nalgebra::Vector3<f64>; 5],
    label: &str,
    f: &MarkerFrame,
) -> MarkerArray {
    let mut markers = Vec::with_capacity(4);
    markers.push(delete_all(f));
    markers.extend(arm_markers(f, arm_m, label));
    MarkerArray { markers }
}

/// The `~/markers` label: `lambda = <λ> deg`, `mu = <μ>` and the state, one
/// per line (λ with two decimals, μ with five; `n/a` when undefined).
pub fn marker_label(lambda_rad: f64, mu: f64, state: &str) -> String {
    let lam = if lambda_rad.is_finite() {
        format!("{:.2}", lambda_rad.to_degrees())
    } else {
        "n/a".into()
    };
    let mu = if mu.is_finite() {
        format!("{mu:.5}")
    } else {
        "n/a".into()
    };
    format!("lambda = {lam} deg\nmu = {mu}\n{state}")
}

// ---------------------------------------------------------------- QoS

/// Topic QoS config → ros2-client profile. Reliable writers fail at once when
/// the window is full (they never block the I/O thread).
pub fn qos_profile(c: &QosConfig) -> QosProfile {
    let reliability = match c.reliability {
        ReliabilityConfig::BestEffort => Reliability::BestEffort,
        ReliabilityConfig::Reliable => Reliability::Reliable {
            when_full: WhenFull::Fail,
        },
    };
    let durability = match c.durability {
        DurabilityConfig::Volatile => Durability::Volatile,
        DurabilityConfig::TransientLocal => Durability::TransientLocal,
    };
    QosProfile::subscription_default()
        .reliability(reliability)
        .durability(durability)
        .history(History::KeepLast {
            depth: c.history_depth as usize,
        })
}

// ---------------------------------------------------------------- parameters

/// A YAML value (from a typed params struct) → ROS parameter value. Integers
/// → Integer, floats → Double, lists by their element type (a list mixing
/// ints and floats → DoubleArray). `None` for maps and nulls.
pub fn yaml_to_parameter(v: &Value) -> Option<ParameterValue> {
    Some(match v {
        Value::Bool(b) => ParameterValue::Boolean(*b),
        Value::Number(n) if n.is_i64() => ParameterValue::Integer(n.as_i64()?),
        Value::Number(n) => ParameterValue::Double(n.as_f64()?),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Sequence(s) => {
            if s.iter().all(Value::is_bool) {
                ParameterValue::BooleanArray(s.iter().filter_map(Value::as_bool).collect())
            } else if s.iter().all(Value::is_i64) {
                ParameterValue::IntegerArray(s.iter().filter_map(Value::as_i64).collect())
            } else if s.iter().all(Value::is_number) {
                ParameterValue::DoubleArray(s.iter().filter_map(Value::as_f64).collect())
            } else if s.iter().all(Value::is_string) {
                ParameterValue::StringArray(
                    s.iter()
                        .filter_map(|x| x.as_str().map(str::to_string))
                        .collect(),
                )
            } else {
                return None;
            }
        }
        _ => return None,
    })
}

/// A ROS parameter value → YAML value (for typed deserialization). `None`
/// for `NotSet`.
pub fn parameter_to_yaml(p: &ParameterValue) -> Option<Value> {
    Some(match p {
        ParameterValue::NotSet => return None,
        ParameterValue::Boolean(b) => Value::Bool(*b),
        ParameterValue::Integer(i) => Value::from(*i),
        ParameterValue::Double(d) => Value::from(*d),
        ParameterValue::String(s) => Value::String(s.clone()),
        ParameterValue::ByteArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::from(*x)).collect())
        }
        ParameterValue::BooleanArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::Bool(*x)).collect())
        }
        ParameterValue::IntegerArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::from(*x)).collect())
        }
        ParameterValue::DoubleArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::from(*x)).collect())
        }
        ParameterValue::StringArray(b) => {
            Value::Sequence(b.iter().map(|x| Value::String(x.clone())).collect())
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_carry_their_cycle() {
        let q = Joints::from([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]);
        let m = command_multi_array(&q, 123_456);
        assert_eq!(m.data.len(), 7);
        assert_eq!(command_cycle(&m), Some(123_456));
        assert_eq!(joints_from_multi_array(&m).unwrap()[6], 0.7);
        assert_eq!(
            command_cycle(&Float64MultiArray {
                layout: MultiArrayLayout::default(),
                data: vec![]
            }),
            None
        );
    }

    fn pose(frame: &str, q: [f64; 4]) -> PoseStamped {
        PoseStamped {
            header: Header {
                frame_id: frame.into(),
                ..Default::default()
            },
            pose: Pose {
                position: Point {
                    x: 0.5,
                    y: 0.0,
                    z: 0.6,
                },
                orientation: Quaternion {
                    x: q[0],
                    y: q[1],
                    z: q[2],
                    w: q[3],
                },
            },
        }
    }

    #[test]
    fn target_validation() {
        assert!(target_from_pose_stamped(&pose("world", [0.0, 1.0, 0.0, 0.0]), "world").is_ok());
        let t = target_from_pose_stamped(&pose("world", [0.0, 1.0005, 0.0, 0.0]), "world").unwrap();
        assert!((t.rotation.quaternion().norm() - 1.0).abs() < 1e-12);
        assert!(matches!(
            target_from_pose_stamped(&pose("world", [0.0, 1.1, 0.0, 0.0]), "world"),
            Err(TargetRejection::Quaternion { .. })
        ));
        assert!(matches!(
            target_from_pose_stamped(&pose("base", [0.0, 0.0, 0.0, 1.0]), "world"),
            Err(TargetRejection::Frame { .. })
        ));
        // the base frame with or without a leading '/'; never an empty frame
        assert!(target_from_pose_stamped(&pose("/world", [0.0, 0.0, 0.0, 1.0]), "world").is_ok());
        assert!(target_from_pose_stamped(&pose("world", [0.0, 0.0, 0.0, 1.0]), "/world").is_ok());
        assert!(matches!(
            target_from_pose_stamped(&pose("", [0.0, 0.0, 0.0, 1.0]), ""),
            Err(TargetRejection::Frame { .. })
        ));
        assert_eq!(
            target_from_pose_stamped(&pose("world", [f64::NAN, 0.0, 0.0, 1.0]), "world"),
            Err(TargetRejection::NonFinite)
        );
    }

    #[test]
    fn joints_by_name() {
        let names: [String; 7] = core::array::from_fn(|i| format!("joint_a{}", i + 1));
        let m = JointMatcher::new(&names);
        let mut js = JointState {
            name: names.iter().rev().cloned().collect(),
            position: (0..7).map(|i| i as f64).collect(),
            ..Default::default()
        };
        let (q, v) = m.positions(&js).unwrap();
        assert_eq!(q[0], 6.0);
        assert!(v.is_none());
        js.position.pop();
        assert!(matches!(
            m.positions(&js),
            Err(JointStateRejection::LengthMismatch { .. })
        ));
        js.name.pop();
        assert!(matches!(
            m.positions(&js),
            Err(JointStateRejection::MissingJoint(_))
        ));
    }

    #[test]
    fn parameter_round_trip() {
        for p in [
            ParameterValue::Double(1.5),
            ParameterValue::Integer(3),
            ParameterValue::String("a".into()),
            ParameterValue::DoubleArray(vec![1.0, 2.5]),
        ] {
            assert_eq!(yaml_to_parameter(&parameter_to_yaml(&p).unwrap()), Some(p));
        }
    }

    #[test]
    fn durations() {
        assert_eq!(
            duration_from_secs(1.25),
            Duration {
                sec: 1,
                nanosec: 250_000_000
            }
        );
    }

    fn marker_frame() -> MarkerFrame {
        MarkerFrame {
            frame_id: "world".into(),
            stamp: Time { sec: 5, nanosec: 7 },
            lifetime: duration_from_secs(0.5),
        }
    }

    fn all_finite(m: &Marker) -> bool {
        let p = &m.pose.position;
        let o = &m.pose.orientation;
        let s = &m.scale;
        let c = &m.color;
        [p.x, p.y, p.z, o.x, o.y, o.z, o.w, s.x, s.y, s.z]
            .iter()
            .all(|v| v.is_finite())
            && [c.r, c.g, c.b, c.a].iter().all(|v| v.is_finite())
            && m.points
                .iter()
                .all(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
            && m.colors
                .iter()
                .all(|c| [c.r, c.g, c.b, c.a].iter().all(|v| (0.0..=1.0).contains(v)))
    }

    #[test]
    fn scene_markers() {
        use crate::kinematics::{ik, Branch, RobotModel, TaskParams};
        use crate::viz::{arm_points, build_scene, INADMISSIBLE};
        let robot = RobotModel::kuka_lwr4plus();
        let p = TaskParams::from_reduced([0.6, 0.7, 1.4, 0.7]);
        let q = ik(&robot, &p, 0.3, Branch::STANDARD).unwrap();
        // 72 samples, a third inadmissible
        let profile: Vec<(f64, f64)> = (0..72)
            .map(|k| {
                let l = -std::f64::consts::PI + k as f64 * 5f64.to_radians();
                (
                    l,
                    if k % 3 == 0 {
                        f64::NAN
                    } else {
                        0.1 + 0.001 * k as f64
                    },
                )
            })
            .collect();
        let label = marker_label(0.3, 0.12, "tracking");
        let scene = build_scene(&robot, &p, &q, &profile, Some(0.3), Some(2.0), label).unwrap();
        let f = marker_frame();
        let a = scene_marker_array(&scene, &f);
        assert_eq!(a.markers[0].action, Marker::DELETEALL);
        assert_eq!(
            a.markers.len(),
            8,
            "delete-all + 7 elements with a distinct global optimum"
        );
        let mut keys: Vec<(String, i32)> = a.markers[1..]
            .iter()
            .map(|m| (m.ns.clone(), m.id))
            .collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), a.markers.len() - 1, "(ns, id) unique");
        let mut ids: Vec<i32> = a.markers[1..].iter().map(|m| m.id).collect();
        ids.sort();
        ids.dedup();
        assert_eq!(ids.len(), a.markers.len() - 1, "ids unique");
        for m in &a.markers {
            assert_eq!(m.header.frame_id, "world");
            assert_eq!(m.header.stamp, f.stamp);
            assert!(all_finite(m), "non-finite values in {}", m.ns);
            assert!(m.colors.is_empty() || m.colors.len() == m.points.len());
        }
        let by = |key: (&str, i32)| {
            a.markers
                .iter()
                .find(|m| m.ns == key.0 && m.id == key.1)
                .unwrap()
        };
        let circle = by(marker_ns::ELBOW_CIRCLE);
        assert_eq!(circle.type_, Marker::LINE_STRIP);
        assert_eq!(circle.points.len(), profile.len() + 1);
        assert_eq!(circle.colors.len(), circle.points.len());
        assert_eq!(circle.lifetime, f.lifetime);
        for (k, c) in circle.colors.iter().take(profile.len()).enumerate() {
            assert_eq!(
                *c == color(INADMISSIBLE),
                profile[k].1.is_nan(),
                "grey exactly where inadmissible (sample {k})"
            );
        }
        let arm = by(marker_ns::ARM);
        assert_eq!(arm.points.len(), 5);
        let pts = arm_points(&robot, &q);
        assert!((arm.points[2].x - pts[2].x).abs() < 1e-15);
        let e = by(marker_ns::ELBOW_CURRENT);
        assert_eq!(e.type_, Marker::SPHERE);
        assert_eq!(e.pose.position, point(&scene.elbow_current_m));
        assert_eq!(by(marker_ns::AXIS).points.len(), 2);
        let text = by(marker_ns::LABEL);
        assert_eq!(text.type_, Marker::TEXT_VIEW_FACING);
        assert!(text.text.contains("lambda = 17.19 deg") && text.text.contains("tracking"));
        assert_eq!(
            by(marker_ns::ELBOW_GOAL).pose.position,
            point(&scene.elbow_goal_m.unwrap())
        );
        by(marker_ns::ELBOW_GLOBAL);

        // goal = global optimum: no separate global marker
        let scene2 =
            build_scene(&robot, &p, &q, &profile, Some(0.3), Some(0.3), "x".into()).unwrap();
        let a2 = scene_marker_array(&scene2, &f);
        assert_eq!(a2.markers.len(), 7);
        assert!(!a2.markers.iter().any(|m| m.ns == marker_ns::ELBOW_GLOBAL.0));

        // no null space: arm, elbow and label only
        let a3 = arm_marker_array(&pts, &marker_label(f64::NAN, f64::NAN, "waiting"), &f);
        assert_eq!(a3.markers.len(), 4);
        assert_eq!(a3.markers[0].action, Marker::DELETEALL);
        assert!(a3.markers.iter().all(all_finite));
        assert!(a3.markers[3].text.contains("lambda = n/a deg"));
    }
}
