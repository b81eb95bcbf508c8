//! Property tests of the closed forms against independent references, seeded,
//! 1e5 samples each (Sections 3.1–3.4 of the paper).

mod common;
use armangle::kinematics::reference::{chain, jacobian, mu_reference};
use armangle::kinematics::{
    fk, ik, manipulability::mu_squared_from_joints, mu_from_joints, project, surject,
    NullSpaceCoeffs, RobotModel,
};
use common::*;
use nalgebra::Matrix6;
use std::f64::consts::PI;

const N: usize = 100_000;

#[test]
fn tsp_of_tss_is_identity() {
    for robot in robots() {
        let mut r = rng(1);
        for _ in 0..N {
            let p = random_params(&robot, &mut r);
            let pose = surject(&robot, &p);
            let q = project(&robot, &pose, 0.0).unwrap();
            assert!((q.r_ref_m - p.r_ref_m).abs() < 1e-12, "{p:?} {q:?}");
            for (a, b) in [
                (q.gamma_ref_rad, p.gamma_ref_rad),
                (q.beta_ref_rad, p.beta_ref_rad),
                (q.gamma_ee_rad, p.gamma_ee_rad),
                (q.beta_ee_rad, p.beta_ee_rad),
                (q.psi_ee_rad, p.psi_ee_rad),
            ] {
                assert!(ang_err(a, b) < 1e-9, "{p:?} -> {q:?}");
            }
        }
    }
}

#[test]
fn fk_of_ik_is_identity_on_every_branch() {
    for robot in robots() {
        let mut r = rng(2);
        for i in 0..N {
            let p = random_params(&robot, &mut r);
            let lambda = r.gen_range(-PI..PI);
            let b = armangle::kinematics::Branch::ALL[i % 8];
            let q = ik(&robot, &p, lambda, b).unwrap();
            let s = fk(&robot, &q, p.gamma_ref_rad).unwrap();
            assert_eq!(s.branch, b, "{p:?} λ={lambda} q={q:?}");
            assert!(
                ang_err(s.lambda_rad, lambda) < 1e-9,
                "λ {} vs {lambda}",
                s.lambda_rad
            );
            assert!((s.params.r_ref_m - p.r_ref_m).abs() < 1e-9);
            for (a, c) in [
                (s.params.gamma_ref_rad, p.gamma_ref_rad),
                (s.params.beta_ref_rad, p.beta_ref_rad),
                (s.params.gamma_ee_rad, p.gamma_ee_rad),
                (s.params.beta_ee_rad, p.beta_ee_rad),
                (s.params.psi_ee_rad, p.psi_ee_rad),
            ] {
                assert!(ang_err(a, c) < 1e-9, "{p:?} -> {:?}", s.params);
            }
        }
    }
}

#[test]
fn ik_then_chained_fk_reaches_the_target_pose() {
    for robot in robots() {
        let mut r = rng(3);
        for i in 0..N {
            let p = random_params(&robot, &mut r);
            let target = surject(&robot, &p);
            let lambda = r.gen_range(-PI..PI);
            let q = ik(&robot, &p, lambda, armangle::kinematics::Branch::ALL[i % 8]).unwrap();
            let got = chain(&robot, &q).t_base_tcp;
            let dp = (got.translation.vector - target.translation.vector).norm();
            let dr = got.rotation.angle_to(&target.rotation);
            assert!(dp < 1e-12 && dr < 1e-9, "dp={dp} dr={dr}");
        }
    }
}

#[test]
fn closed_form_mu_equals_jacobian_determinant() {
    for robot in robots() {
        let mut r = rng(4);
        let mut worst = 0.0f64;
        for _ in 0..N {
            let q = random_joints(&mut r);
            let reference = {
                let j = jacobian(&robot, &q);
                let m: Matrix6<f64> = j * j.transpose();
                m.determinant()
            };
            let closed = mu_squared_from_joints(&robot, &q);
            // relative to the scale of μ² (ill-conditioned near singularities)
            let scale = (robot.d_se_m * robot.d_ew_m).powi(3) * 0.1;
            let err = (closed - reference).abs() / reference.abs().max(scale);
            worst = worst.max(err);
            assert!(err < 1e-9, "q={q:?} closed={closed} ref={reference}");
        }
        eprintln!("{}: worst relative μ² error {worst:e}", robot.name);
    }
}

#[test]
fn mu_relative_error_against_jacobian_is_below_1e9() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut r = rng(5);
    for _ in 0..N {
        let q = random_joints(&mut r);
        let a = mu_from_joints(&robot, &q);
        let b = mu_reference(&robot, &q);
        // relative 1e-9 for μ ≥ 0.01 (7% of the arm's best): below that the
        // reference determinant loses digits (dμ = dμ²/2μ), and μ² is
        // compared directly by closed_form_mu_equals_jacobian_determinant.
        assert!((a - b).abs() <= 1e-9 * b.max(1e-2), "{a} vs {b}");
    }
}

#[test]
fn null_space_coefficients_match_mu_of_ik() {
    for robot in robots() {
        let mut r = rng(6);
        for i in 0..N {
            let p = random_params(&robot, &mut r);
            let lambda = r.gen_range(-PI..PI);
            let q = ik(&robot, &p, lambda, armangle::kinematics::Branch::ALL[i % 8]).unwrap();
            let a = NullSpaceCoeffs::new(&robot, &p).unwrap().mu_at(lambda);
            let b = mu_reference(&robot, &q);
            assert!(
                (a - b).abs() <= 1e-9 * b.max(1e-3),
                "{a} vs {b} at {p:?} λ={lambda}"
            );
        }
    }
}

use rand::Rng;
