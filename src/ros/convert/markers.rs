//! The null-space scene as RViz markers.

use super::*;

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

pub(super) fn color(c: Rgba) -> ColorRGBA {
    ColorRGBA {
        r: c.r,
        g: c.g,
        b: c.b,
        a: c.a,
    }
}

pub(super) fn point(v: &nalgebra::Vector3<f64>) -> Point {
    Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

pub(super) fn rgba(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

/// Width \[m\] of the elbow-circle line.
pub(super) const CIRCLE_WIDTH_M: f64 = 0.01;
/// Width \[m\] of the arm's link line.
pub(super) const ARM_WIDTH_M: f64 = 0.02;
/// Width \[m\] of the shoulder–wrist axis line.
pub(super) const AXIS_WIDTH_M: f64 = 0.006;
/// Diameter \[m\] of the current-elbow sphere.
pub(super) const ELBOW_DIAMETER_M: f64 = 0.05;
/// Diameter \[m\] of the optimum spheres.
pub(super) const OPTIMUM_DIAMETER_M: f64 = 0.04;
/// Text height \[m\] of the label.
pub(super) const LABEL_HEIGHT_M: f64 = 0.04;
/// Height \[m\] of the label above the current elbow.
pub(super) const LABEL_OFFSET_M: f64 = 0.12;

pub(super) fn marker(f: &MarkerFrame, (ns, id): (&str, i32), type_: i32) -> Marker {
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

pub(super) fn line_strip(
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

pub(super) fn sphere(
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
pub(super) fn delete_all(f: &MarkerFrame) -> Marker {
    Marker {
        action: Marker::DELETEALL,
        ..marker(f, ("", 0), Marker::ARROW)
    }
}

/// The arm, the current elbow and the label (markers shared by both arrays).
pub(super) fn arm_markers(
    f: &MarkerFrame,
    arm_m: &[nalgebra::Vector3<f64>; 5],
    label: &str,
) -> [Marker; 3] {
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
