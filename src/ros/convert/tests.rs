//! Tests of the conversions.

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
    let scene2 = build_scene(&robot, &p, &q, &profile, Some(0.3), Some(0.3), "x".into()).unwrap();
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
