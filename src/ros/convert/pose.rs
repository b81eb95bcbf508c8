//! Targets, paths and transforms: poses in and out, validated.

use super::*;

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

pub(super) fn pose_is_finite(pose: &Pose) -> bool {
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
pub(super) fn isometry_from_pose(pose: &Pose) -> Result<Isometry3<f64>, TargetRejection> {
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
