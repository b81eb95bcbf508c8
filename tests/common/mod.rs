//! Shared helpers for the Rust tests: seeded random poses and joints.
#![allow(dead_code)]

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
