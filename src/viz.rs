//! What the null space looks like: the geometry behind the `~/markers`
//! topic, drawn the way the paper's Figure 1 draws it — the elbow circle
//! coloured by μ (dark red = poor → green = best, inadmissible arcs grey and
//! translucent), the shoulder–wrist axis, the current elbow, the chosen and
//! the global optimum, and the arm's links — all in the base frame \[m\].
//!
//! Pure and ROS-free; the ROS adapter turns a [`NullSpaceScene`] into a
//! visualization_msgs/MarkerArray. Runs on the I/O side (it allocates).

use crate::kinematics::ik::elbow_triangle;
use crate::kinematics::reference::chain;
use crate::kinematics::rotation::rot_z;
use crate::kinematics::{Joints, KinError, RobotModel, TaskParams};
use nalgebra::Vector3;

/// A colour, components in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgba {
    /// Red.
    pub r: f32,
    /// Green.
    pub g: f32,
    /// Blue.
    pub b: f32,
    /// Opacity.
    pub a: f32,
}

/// Colour of inadmissible arm angles: grey, translucent.
pub const INADMISSIBLE: Rgba = Rgba {
    r: 0.5,
    g: 0.5,
    b: 0.5,
    a: 0.25,
};

/// μ relative to `mu_best` mapped from dark red (0) to green (1), opaque.
pub fn mu_color(mu: f64, mu_best: f64) -> Rgba {
    if !mu.is_finite() {
        return INADMISSIBLE;
    }
    let t = if mu_best > 0.0 {
        (mu / mu_best).clamp(0.0, 1.0)
    } else {
        0.0
    } as f32;
    // dark red (0.45, 0, 0) → amber (0.9, 0.6, 0) → green (0, 0.8, 0); the
    // green channel rises monotonically with μ.
    let (r, g) = if t < 0.5 {
        let u = 2.0 * t;
        (0.45 + 0.45 * u, 0.6 * u)
    } else {
        let u = 2.0 * t - 1.0;
        (0.9 * (1.0 - u), 0.6 + 0.2 * u)
    };
    Rgba {
        r,
        g,
        b: 0.0,
        a: 1.0,
    }
}

/// Elbow position E(λ) \[m\] in the base frame for pose p: on the circle of
/// radius r_SE·sin θ_S about the shoulder–wrist axis, along −x_L (eq. 19).
pub fn elbow_at(
    robot: &RobotModel,
    p: &TaskParams,
    lambda_rad: f64,
) -> Result<Vector3<f64>, KinError> {
    let tri = elbow_triangle(robot, p.r_ref_m)?;
    let [cs, ss, _, _] = tri.cs_sn;
    let r_base_l = p.r_base_ref() * rot_z(lambda_rad);
    let dir = r_base_l * Vector3::new(-ss, 0.0, cs);
    Ok(robot.shoulder_base_m() + dir * robot.d_se_m)
}

/// Base, shoulder, elbow, wrist and flange of joints `q` \[m\], base frame
/// (the arm's links as a polyline; the base is the origin).
pub fn arm_points(robot: &RobotModel, q: &Joints) -> [Vector3<f64>; 5] {
    let ch = chain(robot, q);
    [
        Vector3::zeros(),
        ch.p_shoulder_m,
        ch.p_elbow_m,
        ch.p_wrist_m,
        ch.p_flange_m,
    ]
}

/// One picture of the null space.
#[derive(Clone, Debug, PartialEq)]
pub struct NullSpaceScene {
    /// Points on the elbow circle, one per profile sample (closed: the first
    /// point is repeated at the end).
    pub circle_m: Vec<Vector3<f64>>,
    /// Their colours ([`mu_color`], or [`INADMISSIBLE`]).
    pub circle_colors: Vec<Rgba>,
    /// Shoulder S and wrist W \[m\].
    pub axis_m: [Vector3<f64>; 2],
    /// Elbow of the commanded joints, FK(q) \[m\].
    pub elbow_current_m: Vector3<f64>,
    /// Elbow at the λ the controller moves toward \[m\].
    pub elbow_goal_m: Option<Vector3<f64>>,
    /// Elbow at the global optimum, when it differs from the goal \[m\].
    pub elbow_global_m: Option<Vector3<f64>>,
    /// Base, shoulder, elbow, wrist, flange of the commanded joints \[m\].
    pub arm_m: [Vector3<f64>; 5],
    /// Short label: λ, μ and the state.
    pub label: String,
}

/// Builds the scene for target `p` from the profile samples (λ \[rad\], μ;
/// NaN = inadmissible), the commanded joints and the controller's goal and
/// global-best arm angles.
pub fn build_scene(
    robot: &RobotModel,
    p: &TaskParams,
    q_cmd: &Joints,
    profile: &[(f64, f64)],
    lambda_goal_rad: Option<f64>,
    lambda_global_rad: Option<f64>,
    label: String,
) -> Result<NullSpaceScene, KinError> {
    let mu_best = profile
        .iter()
        .map(|s| s.1)
        .filter(|m| m.is_finite())
        .fold(0.0, f64::max);
    let mut circle_m = Vec::with_capacity(profile.len() + 1);
    let mut circle_colors = Vec::with_capacity(profile.len() + 1);
    for &(lam, mu) in profile {
        circle_m.push(elbow_at(robot, p, lam)?);
        circle_colors.push(mu_color(mu, mu_best));
    }
    if let (Some(&c0), Some(&k0)) = (circle_m.first(), circle_colors.first()) {
        circle_m.push(c0);
        circle_colors.push(k0);
    }
    let arm_m = arm_points(robot, q_cmd);
    let wrist = robot.shoulder_base_m() + p.r_base_ref().column(2) * p.r_ref_m;
    let goal = lambda_goal_rad.map(|l| elbow_at(robot, p, l)).transpose()?;
    let global = match (lambda_global_rad, lambda_goal_rad) {
        (Some(g), Some(l)) if crate::kinematics::rotation::wrap_angle(g - l).abs() < 1e-3 => None,
        (Some(g), _) => Some(elbow_at(robot, p, g)?),
        _ => None,
    };
    Ok(NullSpaceScene {
        circle_m,
        circle_colors,
        axis_m: [robot.shoulder_base_m(), wrist],
        elbow_current_m: arm_m[2],
        elbow_goal_m: goal,
        elbow_global_m: global,
        arm_m,
        label,
    })
}
