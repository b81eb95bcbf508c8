//! Random feasible target paths and the distance from a pose to a path,
//! shared by the closed-loop path tests and the path benchmark.

use super::{margin, pose_of, random_standard_config};
use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::{project, Branch, Joints, RobotModel};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// A path of poses, sampled finely: the reference for "off the path".
pub struct GeoPath {
    poses: Vec<Isometry3<f64>>,
}

impl GeoPath {
    pub fn new(f: &dyn Fn(f64) -> Isometry3<f64>, n: usize) -> Self {
        GeoPath {
            poses: (0..=n).map(|k| f(k as f64 / n as f64)).collect(),
        }
    }

    /// Distance \[m\] from `t` to the nearest point of the path (a polyline
    /// through the fine samples), and the orientation error \[rad\] there.
    pub fn distance(&self, t: &Isometry3<f64>) -> (f64, f64) {
        let x = t.translation.vector;
        let mut best = (f64::INFINITY, 0.0);
        for w in self.poses.windows(2) {
            let (a, b) = (w[0].translation.vector, w[1].translation.vector);
            let ab = b - a;
            let u = if ab.norm_squared() > 0.0 {
                ((x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = (a + ab * u - x).norm();
            if d < best.0 - 1e-12 {
                let r = w[0].rotation.slerp(&w[1].rotation, u);
                best = (d, r.angle_to(&t.rotation));
            } else if d <= best.0 + 1e-12 {
                let r = w[0].rotation.slerp(&w[1].rotation, u);
                best.1 = best.1.min(r.angle_to(&t.rotation));
            }
        }
        best
    }
}

/// A path u ∈ [0, 1] → pose, with its start configuration and how it is
/// streamed.
pub struct TestPath {
    /// 0, 1: a line with a turn (1 kHz, 250 Hz), 2: a fast line, 3: a
    /// circle with a twist (250 Hz), 4: a pure rotation.
    pub kind: usize,
    pub q0: Joints,
    pub f: Box<dyn Fn(f64) -> Isometry3<f64>>,
    /// Duration of the stream \[s\] and a new sample every `every` cycles.
    pub seconds: f64,
    pub every: usize,
}

/// The next random path of `kind` whose every pose (41 checked) has
/// admissible arm angles on the standard branch (`None` after 10,000 tries).
pub fn random_feasible_path(
    robot: &RobotModel,
    r: &mut ChaCha8Rng,
    kind: usize,
) -> Option<TestPath> {
    for _ in 0..10_000 {
        let q0 = random_standard_config(robot, r);
        let a = pose_of(robot, &q0);
        let dp = Vector3::new(
            r.gen_range(-0.15..0.15),
            r.gen_range(-0.15..0.15),
            r.gen_range(-0.1..0.1),
        );
        let turn = UnitQuaternion::from_euler_angles(
            r.gen_range(-0.4..0.4),
            r.gen_range(-0.4..0.4),
            r.gen_range(-0.4..0.4),
        );
        let (a_pos, a_rot) = (a.translation.vector, a.rotation);
        let f: Box<dyn Fn(f64) -> Isometry3<f64>> = match kind {
            // circle of radius 0.08 m with a ±20° twist about the tool axis
            3 => Box::new(move |u: f64| {
                let ang = 2.0 * PI * u;
                let c = Vector3::new(0.08 * (ang.cos() - 1.0), 0.08 * ang.sin(), 0.0);
                let tw = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.35 * ang.sin());
                Isometry3::from_parts(Translation3::from(a_pos + c), a_rot * tw)
            }),
            4 => Box::new(move |u: f64| {
                Isometry3::from_parts(Translation3::from(a_pos), a_rot.slerp(&(a_rot * turn), u))
            }),
            _ => Box::new(move |u: f64| {
                Isometry3::from_parts(
                    Translation3::from(a_pos + dp * u),
                    a_rot.slerp(&(a_rot * turn), u),
                )
            }),
        };
        let ok = (0..=40).all(|j| {
            project(robot, &f(j as f64 / 40.0), 0.0)
                .ok()
                .and_then(|p| admissible_set(robot, &p, Branch::STANDARD, margin()).ok())
                .is_some_and(|s| !s.is_empty())
        });
        if !ok {
            continue;
        }
        let (seconds, every) = match kind {
            0 => (2.0, 1),
            1 => (2.0, 4),
            2 => (0.4, 1),
            3 => (3.0, 4),
            _ => (1.0, 1),
        };
        return Some(TestPath {
            kind,
            q0,
            f,
            seconds,
            every,
        });
    }
    None
}

/// The target at cycle `k` of a stream of `n` cycles: u from 0 to 1 with a
/// smooth (cosine) start and stop.
pub fn stream_at(p: &TestPath, n: usize, k: usize) -> Isometry3<f64> {
    (p.f)(0.5 * (1.0 - (PI * (k.min(n) as f64) / n as f64).cos()))
}

/// The waypoints (p at both ends, eq. 20) of a random path in parameter
/// space for the planner's tests: a random configuration on the standard
/// branch and one moved from it by up to `reach_rad` per joint (clamped
/// inside the limits). Every p between them is reachable (r_ref and the q4
/// limit are intervals), though not every one has admissible arm angles.
pub fn random_param_waypoints(
    robot: &RobotModel,
    r: &mut ChaCha8Rng,
    reach_rad: f64,
) -> [armangle::kinematics::TaskParams; 2] {
    loop {
        let q0 = random_standard_config(robot, r);
        let lim = |i: usize| robot.limits.position_rad[i] - 10f64.to_radians();
        let q1 = Joints::from_fn(|i, _| {
            let q = q0[i] + r.gen_range(-reach_rad..reach_rad);
            match i {
                1 | 5 => q.clamp(0.2, lim(i)),
                3 => q.clamp(-lim(i), -0.3),
                _ => q.clamp(-lim(i), lim(i)),
            }
        });
        let (Ok(a), Ok(b)) = (
            project(robot, &pose_of(robot, &q0), 0.0),
            project(robot, &pose_of(robot, &q1), 0.0),
        ) else {
            continue;
        };
        return [a, b];
    }
}
