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

/// The projection's sines and cosines (read off its vectors) against those
/// of its angles, including poses with the wrist on the base axis and the
/// flange axis along R's z axis (the gimbal cases of eqs. 25d, 25e).
#[test]
fn projection_trig_equals_trig_of_its_angles() {
    use armangle::kinematics::project_with_trig;
    let mut worst = 0.0f64;
    for robot in robots() {
        let mut r = rng(7);
        for i in 0..N {
            let mut p = random_params(&robot, &mut r);
            match i % 10 {
                0 => p.beta_ref_rad = 0.0,
                1 => p.beta_ref_rad = PI,
                2 => p.beta_ee_rad = 0.0,
                3 => p.beta_ee_rad = PI,
                _ => {}
            }
            let pose = surject(&robot, &p);
            let (q, t) = project_with_trig(&robot, &pose, 0.3).unwrap();
            assert_eq!(q, project(&robot, &pose, 0.3).unwrap());
            let want = q.trig();
            for (name, (s, c), (s0, c0)) in [
                ("γ_ref", t.gamma_ref, want.gamma_ref),
                ("β_ref", t.beta_ref, want.beta_ref),
                ("γ_EE", t.gamma_ee, want.gamma_ee),
                ("β_EE", t.beta_ee, want.beta_ee),
                ("ψ_EE", t.psi_ee, want.psi_ee),
            ] {
                let e = (s - s0).abs().max((c - c0).abs());
                worst = worst.max(e);
                assert!(e < 1e-12, "{name}: ({s}, {c}) vs ({s0}, {c0}) at {q:?}");
            }
        }
    }
    println!("worst sin/cos difference {worst:e}");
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

/// The closed-form λ-derivatives of the joints (`JointFunctions::
/// lambda_derivatives`) against central differences of IK, away from the
/// shoulder and wrist singularities (where they grow without bound).
#[test]
fn lambda_derivatives_match_central_differences_of_ik() {
    use armangle::kinematics::admissible::admissible_set_with;
    use armangle::kinematics::{elbow_triangle, Branch};
    let h = 1e-3;
    let mut checked = 0usize;
    let mut worst = [0.0f64; 3];
    for robot in robots() {
        let mut r = rng(11);
        for i in 0..N {
            let p = random_params(&robot, &mut r);
            let lambda = r.gen_range(-PI..PI);
            let b = Branch::ALL[i % 8];
            let tri = elbow_triangle(&robot, p.r_ref_m).unwrap();
            // unlimited margin: the joint functions exist whatever the limits
            let Ok((_, jf)) = admissible_set_with(&robot, &p, &tri, b, 0.0) else {
                continue;
            };
            let q0 = ik(&robot, &p, lambda, b).unwrap();
            if q0[1].sin().abs() < 0.1 || q0[5].sin().abs() < 0.1 {
                continue;
            }
            // central differences at step hh, per joint: [q', q'', q''']
            let fd = |hh: f64| {
                let q = |k: f64| ik(&robot, &p, lambda + k * hh, b).unwrap();
                let (qp1, qm1, qp2, qm2) = (q(1.0), q(-1.0), q(2.0), q(-2.0));
                let df = |a: f64, c: f64| armangle::kinematics::rotation::wrap_angle(a - c);
                core::array::from_fn::<[f64; 3], 7, _>(|j| {
                    [
                        df(qp1[j], qm1[j]) / (2.0 * hh),
                        (df(qp1[j], q0[j]) - df(q0[j], qm1[j])) / (hh * hh),
                        // (q(2h) − 2q(h) + 2q(−h) − q(−2h)) / 2h³, in wrapped steps
                        (df(qp2[j], qp1[j]) - df(qp1[j], q0[j]) - df(q0[j], qm1[j])
                            + df(qm1[j], qm2[j]))
                            / (2.0 * hh * hh * hh),
                    ]
                })
            };
            // Richardson: truncation O(h⁴) instead of O(h²)
            let (fa, fb) = (fd(h), fd(0.5 * h));
            let d = jf.lambda_derivatives(lambda);
            for j in 0..7 {
                // A2 and A6 are given for |q|
                let sign = if j == 1 || j == 5 {
                    q0[j].signum()
                } else {
                    1.0
                };
                for k in 0..3 {
                    let fd = (4.0 * fb[j][k] - fa[j][k]) / 3.0;
                    let e = (sign * d[k][j] - fd).abs() / (1.0 + fd.abs());
                    worst[k] = worst[k].max(e);
                    assert!(
                        e < [1e-8, 1e-6, 2e-4][k],
                        "d{}q{}/dλ: closed form {} vs central difference {fd} at {p:?} λ={lambda} {b:?}",
                        k + 1,
                        j + 1,
                        sign * d[k][j]
                    );
                }
            }
            checked += 1;
        }
    }
    eprintln!("λ-derivatives: {checked} samples, worst relative error {worst:?}");
    assert!(
        checked > 100_000,
        "too few samples away from the singularities: {checked}"
    );
}

/// The two-joint elbow position equals the chained-transform elbow.
#[test]
fn elbow_position_equals_chain_elbow() {
    for robot in robots() {
        let mut r = rng(12);
        for _ in 0..N {
            let q = random_joints(&mut r);
            let a = armangle::kinematics::fk::elbow_position_base_m(&robot, &q);
            let b = chain(&robot, &q).p_elbow_m;
            assert!((a - b).norm() < 1e-14, "{a:?} vs {b:?} at {q:?}");
        }
    }
}
