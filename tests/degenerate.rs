//! The degenerate cases of the kinematics: each has a defined behaviour and
//! never produces a NaN or an infinity.

use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::reference::chain;
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::*;
use std::f64::consts::PI;

fn all_finite(q: &Joints) -> bool {
    q.iter().all(|v| v.is_finite())
}

/// IK, FK, μ and the sweep of p on every branch are finite, and IK reaches
/// the pose.
fn check_finite_everywhere(robot: &RobotModel, p: &TaskParams) {
    let target = surject(robot, p);
    let grid = SweepGrid::one_degree();
    let mut out = SweepResult::default();
    let c = NullSpaceCoeffs::new(robot, p).unwrap();
    for k in 0..360 {
        let lam = -PI + k as f64 * PI / 180.0;
        let mu = c.mu_at(lam);
        assert!(mu.is_finite() && mu >= 0.0, "μ({lam}) = {mu} at {p:?}");
        for b in Branch::ALL {
            let q = ik(robot, p, lam, b).unwrap();
            assert!(all_finite(&q), "{q:?}");
            let t = chain(robot, &q).t_base_tcp;
            assert!(
                (t.translation.vector - target.translation.vector).norm() < 1e-9,
                "pose error at {p:?} λ={lam}"
            );
            assert!(t.rotation.angle_to(&target.rotation) < 1e-8);
            let s = fk(robot, &q, p.gamma_ref_rad).unwrap();
            assert!(s.lambda_rad.is_finite() && s.params.is_finite());
        }
    }
    for b in Branch::ALL {
        if let Ok(set) = admissible_set(robot, p, b, 0.0) {
            sweep(&c, &set, &grid, &mut out);
            assert!(out
                .peaks()
                .iter()
                .all(|pk| pk.mu.is_finite() && pk.lambda_rad.is_finite()));
        }
    }
}

#[test]
fn stretched_arm_has_zero_manipulability_and_a_lambda_free_elbow() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let p = TaskParams {
        r_ref_m: robot.r_ref_max_m(),
        beta_ref_rad: 1.0,
        gamma_ee_rad: 0.3,
        beta_ee_rad: 0.8,
        ..Default::default()
    };
    check_finite_everywhere(&robot, &p);
    let c = NullSpaceCoeffs::new(&robot, &p).unwrap();
    assert!(c.mu_at(0.4) < 1e-9, "the stretched arm is singular");
    // λ moves no point of the arm: the elbow stays on the shoulder–wrist line
    let e0 = chain(&robot, &ik(&robot, &p, 0.0, Branch::STANDARD).unwrap()).p_elbow_m;
    let e1 = chain(&robot, &ik(&robot, &p, 2.0, Branch::STANDARD).unwrap()).p_elbow_m;
    assert!((e0 - e1).norm() < 1e-9);
    // beyond the stretched arm: a defined error, no NaN
    let far = TaskParams {
        r_ref_m: robot.r_ref_max_m() + 1e-6,
        ..p
    };
    assert_eq!(
        ik(&robot, &far, 0.0, Branch::STANDARD),
        Err(KinError::OutOfReach)
    );
    assert_eq!(
        NullSpaceCoeffs::new(&robot, &far).err(),
        Some(KinError::OutOfReach)
    );
    let near = TaskParams {
        r_ref_m: 0.001,
        ..p
    };
    assert_eq!(
        ik(&robot, &near, 0.0, Branch::STANDARD),
        Err(KinError::TooClose)
    );
}

#[test]
fn wrist_on_the_base_axis_uses_the_gamma_ref_hint() {
    let robot = RobotModel::kuka_iiwa14_r820();
    for beta in [0.0, PI] {
        for hint in [-2.0, 0.0, 1.3] {
            let p = TaskParams {
                r_ref_m: 0.6,
                gamma_ref_rad: hint,
                beta_ref_rad: beta,
                gamma_ee_rad: 0.4,
                beta_ee_rad: 1.1,
                psi_ee_rad: 0.2,
            };
            check_finite_everywhere(&robot, &p);
            let pose = surject(&robot, &p);
            let back = project(&robot, &pose, hint).unwrap();
            assert!(
                (back.gamma_ref_rad - hint).abs() < 1e-12,
                "the hint fixes γ_ref on the axis"
            );
            // FK(IK) keeps λ in the hinted frame
            let q = ik(&robot, &p, 0.7, Branch::STANDARD).unwrap();
            let s = fk(&robot, &q, hint).unwrap();
            assert!(
                armangle::kinematics::rotation::wrap_angle(s.lambda_rad - 0.7).abs() < 1e-9,
                "λ {}",
                s.lambda_rad
            );
        }
    }
}

#[test]
fn shoulder_and_wrist_singularities_q2_q6_zero() {
    let robot = RobotModel::kuka_iiwa14_r820();
    // β_ref = θ_S and λ = 0 puts the upper arm on the base axis: q2 = 0
    let r = 0.6;
    let tri = elbow_triangle(&robot, r).unwrap();
    let p = TaskParams {
        r_ref_m: r,
        beta_ref_rad: tri.theta_s_rad,
        gamma_ee_rad: 0.0,
        beta_ee_rad: tri.theta_w_rad,
        ..Default::default()
    };
    let q = ik(&robot, &p, 0.0, Branch::STANDARD).unwrap();
    assert!(q[1].abs() < 1e-7, "q2 = {}", q[1]);
    assert!(q[5].abs() < 1e-7, "q6 = {}", q[5]);
    check_finite_everywhere(&robot, &p);
    assert!(mu_from_joints(&robot, &q).is_finite());
}

#[test]
fn empty_set_and_non_finite_input_are_errors_not_nans() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut p = TaskParams {
        r_ref_m: 0.6,
        beta_ref_rad: 1.0,
        gamma_ee_rad: 0.2,
        beta_ee_rad: 1.0,
        ..Default::default()
    };
    p.beta_ref_rad = f64::NAN;
    assert_eq!(
        ik(&robot, &p, 0.0, Branch::STANDARD),
        Err(KinError::NonFinite)
    );
    assert_eq!(
        admissible_set(&robot, &p, Branch::STANDARD, 0.0),
        Err(KinError::NonFinite)
    );
    let pose = nalgebra::Isometry3::translation(f64::INFINITY, 0.0, 0.0);
    assert_eq!(project(&robot, &pose, 0.0), Err(KinError::NonFinite));
    assert_eq!(
        fk(&robot, &Joints::from_element(f64::NAN), 0.0).err(),
        Some(KinError::NonFinite)
    );
    // r_ref below the q4 limit: the r_ref bound of eq. 53
    let p = TaskParams {
        r_ref_m: robot.r_ref_min_m(0.0) - 1e-3,
        beta_ref_rad: 1.0,
        ..Default::default()
    };
    assert_eq!(
        admissible_set(&robot, &p, Branch::STANDARD, 0.0),
        Err(KinError::ElbowLimit)
    );
    // an empty set sweeps to no peaks
    let set = AdmissibleSet::default();
    let mut out = SweepResult::default();
    let c = NullSpaceCoeffs::new(
        &robot,
        &TaskParams {
            r_ref_m: 0.6,
            beta_ref_rad: 1.0,
            ..Default::default()
        },
    )
    .unwrap();
    sweep(&c, &set, &SweepGrid::one_degree(), &mut out);
    assert!(out.peaks().is_empty() && out.global_peak().is_none());
    assert!((0..360).all(|k| out.mu_at_grid(k).is_nan()));
}

/// A grid point exactly on a shoulder (q2 = 0) or wrist (q6 = 0)
/// singularity: there A1's ratio terms are 0/0 with a rounding-noise
/// numerator, which a vanishing floor would turn into μ² ≈ 1e264, so that
/// the sweep would choose the singular configuration as its global
/// maximum. The global maximum must match the chained-transform Jacobian's
/// maximum over a 0.05° grid (from below: that point itself counts low).
#[test]
fn a_grid_point_on_a_singularity_does_not_become_the_global_maximum() {
    use armangle::kinematics::reference::mu_reference;
    let grid = SweepGrid::one_degree();
    let mut out = SweepResult::default();
    let mut checked = 0;
    for robot in [RobotModel::kuka_iiwa14_r820(), RobotModel::kuka_lwr4plus()] {
        let robot = robot.without_position_limits();
        let (a, b) = (robot.d_se_m, robot.d_ew_m);
        for i in 0..60 {
            let r = (a - b).abs() + 0.02 + (a + b - (a - b).abs() - 0.04) * i as f64 / 59.0;
            let tri = elbow_triangle(&robot, r).unwrap();
            // λ = 0 is a grid point: q2 = 0 there (shoulder), resp. q6 = 0
            // with γ_EE = 0 (wrist)
            let shoulder = TaskParams {
                r_ref_m: r,
                beta_ref_rad: tri.theta_s_rad,
                gamma_ee_rad: 0.3 + 0.01 * i as f64,
                beta_ee_rad: 1.0,
                ..Default::default()
            };
            let wrist = TaskParams {
                r_ref_m: r,
                beta_ref_rad: 0.9,
                gamma_ee_rad: 0.0,
                beta_ee_rad: tri.theta_w_rad,
                ..Default::default()
            };
            for p in [shoulder, wrist] {
                let c = NullSpaceCoeffs::new(&robot, &p).unwrap();
                sweep(&c, &AdmissibleSet::full_circle(), &grid, &mut out);
                let got = out.global_peak().unwrap().mu;
                let want = (0..7200)
                    .map(|k| {
                        let lam = -PI + k as f64 * (2.0 * PI / 7200.0);
                        mu_reference(&robot, &ik(&robot, &p, lam, Branch::STANDARD).unwrap())
                    })
                    .fold(0.0f64, f64::max);
                assert!(
                    got <= want * (1.0 + 1e-6) && got >= want * (1.0 - 1e-3),
                    "global μ {got:e}, reference maximum {want:e} at {p:?}"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 240);
}
