//! Shared helpers for the Rust tests: seeded random poses and joints.
#![allow(dead_code)]

pub mod paths;

use armangle::kinematics::{Branch, Joints, RobotModel, TaskParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random reachable p (r_ref strictly inside the elbow's range, not at the
/// degenerate ends), with every angle over its full range.
pub fn random_params(robot: &RobotModel, r: &mut ChaCha8Rng) -> TaskParams {
    let rmin = (robot.d_se_m - robot.d_ew_m).abs() + 0.02;
    let rmax = robot.d_se_m + robot.d_ew_m - 1e-3;
    TaskParams {
        r_ref_m: r.gen_range(rmin..rmax),
        gamma_ref_rad: r.gen_range(-PI..PI),
        beta_ref_rad: r.gen_range(1e-3..PI - 1e-3),
        gamma_ee_rad: r.gen_range(-PI..PI),
        beta_ee_rad: r.gen_range(1e-3..PI - 1e-3),
        psi_ee_rad: r.gen_range(-PI..PI),
    }
}

pub fn random_joints(r: &mut ChaCha8Rng) -> Joints {
    Joints::from_fn(|_, _| r.gen_range(-PI..PI))
}

pub fn random_branch(r: &mut ChaCha8Rng) -> Branch {
    Branch::ALL[r.gen_range(0..8)]
}

pub fn ang_err(a: f64, b: f64) -> f64 {
    armangle::kinematics::rotation::wrap_angle(a - b).abs()
}

pub fn robots() -> [RobotModel; 3] {
    [
        RobotModel::kuka_iiwa14_r820(),
        RobotModel::kuka_iiwa7_r800(),
        RobotModel::kuka_lwr4plus(),
    ]
}

// The closed-loop tests' robot, margin and poses.

pub fn robot() -> RobotModel {
    RobotModel::kuka_iiwa14_r820()
}

pub fn margin() -> f64 {
    armangle::control::SafetyParams::default().limit_margin_rad
}

pub fn wrap(a: f64) -> f64 {
    armangle::kinematics::rotation::wrap_angle(a)
}

/// Position \[m\] and orientation \[rad\] error of the TCP at q against `target`.
pub fn pose_error(robot: &RobotModel, q: &Joints, target: &nalgebra::Isometry3<f64>) -> (f64, f64) {
    let t = armangle::kinematics::reference::chain(robot, q).t_base_tcp;
    let dp = (t.translation.vector - target.translation.vector).norm();
    let da = t.rotation.angle_to(&target.rotation);
    (dp, da)
}

/// A random configuration on the standard branch, ≥ 10° inside every limit
/// and ≥ ~11° away from the shoulder, elbow and wrist singularities.
pub fn random_standard_config(robot: &RobotModel, r: &mut ChaCha8Rng) -> Joints {
    let lim = |i: usize| robot.limits.position_rad[i] - 10f64.to_radians();
    Joints::from_fn(|i, _| match i {
        1 | 5 => r.gen_range(0.2..lim(i)),
        3 => -r.gen_range(0.3..lim(i)),
        _ => r.gen_range(-lim(i)..lim(i)),
    })
}

pub fn pose_of(robot: &RobotModel, q: &Joints) -> nalgebra::Isometry3<f64> {
    armangle::kinematics::fk(robot, q, 0.0).unwrap().t_base_tcp
}
