//! Forward kinematics q → (p, λ, branch) (Sec. 3.4, eqs. 45–48).

use super::elbow::elbow_triangle;
use super::error::KinError;
use super::ik::Branch;
use super::reference::chain;
use super::robot::RobotModel;
use super::rotation::{rot_y, rot_z};
use super::tsp::{project, TaskParams};
use super::Joints;
use core::f64::consts::PI;
use nalgebra::{Isometry3, Vector3};

/// Where the arm is, in the paper's parameters and in Cartesian terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState {
    /// Task parameters p of the TCP pose.
    pub params: TaskParams,
    /// Arm angle λ ∈ (−π, π] \[rad\], relative to the reference frame R of `params`.
    pub lambda_rad: f64,
    /// Configuration branch (signs of q2, q4, q6).
    pub branch: Branch,
    /// TCP pose in the base frame.
    pub t_base_tcp: Isometry3<f64>,
    /// Elbow position E in the base frame \[m\].
    pub p_elbow_base_m: Vector3<f64>,
}

/// Forward kinematics (eqs. 45–48).
///
/// p comes from the projection of the chained-transform pose (so FK and TSP
/// agree by construction); λ from eq. 47 in matrix form:
/// `rot_z(λ) = R_b_rᵀ · R_b_3 · rot_z(π·[elbow flipped]) · rot_y(θ_S)`, which is
/// defined even for the stretched arm. `gamma_ref_hint_rad` is as in
/// [`project`]: when the wrist is on the base axis it fixes R and thereby λ.
/// Errors: [`KinError::NonFinite`]. No alloc.
pub fn fk(robot: &RobotModel, q: &Joints, gamma_ref_hint_rad: f64) -> Result<ArmState, KinError> {
    if !q.iter().all(|v| v.is_finite()) {
        return Err(KinError::NonFinite);
    }
    let c = chain(robot, q);
    let params = project(robot, &c.t_base_tcp, gamma_ref_hint_rad)?;
    let tri = elbow_triangle(robot, params.r_ref_m)?;
    let branch = Branch::of_joints(q);
    let flip = if branch.elbow_flipped() { PI } else { 0.0 };
    let r_base_l = c.r_base_link[2] * rot_z(flip) * rot_y(tri.theta_s_rad); // eq. 47b
    let m = params.r_base_ref().transpose() * r_base_l; // = rot_z(λ)
    let lambda_rad = m[(1, 0)].atan2(m[(0, 0)]);
    Ok(ArmState {
        params,
        lambda_rad,
        branch,
        t_base_tcp: c.t_base_tcp,
        p_elbow_base_m: c.p_elbow_m,
    })
}

/// The elbow position E \[m\] of joint vector q, in the base frame: only A1
/// and A2 move it (A3 turns about the upper arm), so
/// `E = S + d_SE·(cos q1 sin q2, sin q1 sin q2, cos q2)` with S on the base
/// axis at d_BS (eq. 45's chain up to the elbow, without its matrices).
/// Equals [`chain`]'s elbow (tested). No alloc.
#[inline]
pub fn elbow_position_base_m(robot: &RobotModel, q: &Joints) -> Vector3<f64> {
    let (s1, c1) = q[0].sin_cos();
    let (s2, c2) = q[1].sin_cos();
    robot.shoulder_base_m() + robot.d_se_m * Vector3::new(c1 * s2, s1 * s2, c2)
}

/// The arm angle λ \[rad\] at which the elbow of target `p` comes closest to a
/// given elbow position \[m\] (both in the base frame): the angle of the elbow's
/// projection on the circle of `p`. Lets a controller keep the physical elbow
/// continuous when R jumps (wrist crossing the base axis). Returns `None` when
/// the projection is degenerate (elbow on the shoulder–wrist line). No alloc.
pub fn arm_angle_of_elbow(
    robot: &RobotModel,
    p: &TaskParams,
    p_elbow_base_m: &Vector3<f64>,
) -> Option<f64> {
    let e = p.r_base_ref().transpose() * (p_elbow_base_m - robot.shoulder_base_m());
    // The elbow lies along −x_L, with x_L = rot_z(λ)·x in frame R.
    let h = e.x.hypot(e.y);
    if h < 1e-9 {
        return None;
    }
    Some((-e.y).atan2(-e.x))
}
