//! Batch evaluation (Sec. 4.2) against per-sample references, and the
//! sampling generators of Sec. 4.3.

use armangle::kinematics::batch::{
    evaluate_mu, evaluate_mu_admissible, BatchInput, LengthMismatch,
};
use armangle::kinematics::reference::mu_reference;
use armangle::kinematics::sampling::{
    joint_uniform, naive_parameter, r_ref_range_m, uniform_parameter,
};
use armangle::kinematics::{admissible::admissible_set, ik, Branch, RobotModel, TaskParams};

#[test]
fn batch_mu_equals_the_jacobian_determinant_per_sample() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let n = 100_000;
    let s = uniform_parameter(&robot, n, 5);
    let inp = BatchInput {
        r_ref_m: &s.r_ref_m,
        beta_ref_rad: &s.beta_ref_rad,
        gamma_ee_rad: &s.gamma_ee_rad,
        beta_ee_rad: &s.beta_ee_rad,
        lambda_rad: &s.lambda_rad,
    };
    let mut mu = vec![0.0; n];
    evaluate_mu(&robot, inp, &mut mu).unwrap();
    for i in (0..n).step_by(7) {
        let p = TaskParams::from_reduced([
            s.r_ref_m[i],
            s.beta_ref_rad[i],
            s.gamma_ee_rad[i],
            s.beta_ee_rad[i],
        ]);
        let q = ik(&robot, &p, s.lambda_rad[i], Branch::STANDARD).unwrap();
        let r = mu_reference(&robot, &q);
        assert!(
            (mu[i] - r).abs() <= 1e-9 * r.max(1e-2),
            "sample {i}: {} vs {r}",
            mu[i]
        );
    }
    // out of reach → NaN, not garbage
    let r = [robot.r_ref_max_m() + 0.1];
    let z = [0.0];
    let mut o = [0.0];
    evaluate_mu(
        &robot,
        BatchInput {
            r_ref_m: &r,
            beta_ref_rad: &z,
            gamma_ee_rad: &z,
            beta_ee_rad: &z,
            lambda_rad: &z,
        },
        &mut o,
    )
    .unwrap();
    assert!(o[0].is_nan());
    let mut short = vec![0.0; n - 1];
    assert_eq!(evaluate_mu(&robot, inp, &mut short), Err(LengthMismatch));
}

/// At both ends of the elbow triangle's range (stretched arm, elbow folded
/// back), where the batch kernel's Heron formula and a √(1 − cos²) differ
/// most, every preset's batch μ equals the Jacobian determinant.
#[test]
fn batch_mu_at_the_reach_limits_equals_the_jacobian_determinant() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    for robot in [
        RobotModel::kuka_iiwa14_r820(),
        RobotModel::kuka_iiwa7_r800(),
        RobotModel::kuka_lwr4plus(),
    ] {
        let (a, b) = (robot.d_se_m, robot.d_ew_m);
        let mut v: [Vec<f64>; 5] = Default::default();
        for end in [a + b, (a - b).abs()] {
            let inward = if end > a { -1.0 } else { 1.0 };
            for d in [0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2] {
                let r = end + inward * d;
                if r < 1e-4 {
                    continue; // a = b: the folded elbow puts the wrist on the shoulder
                }
                for _ in 0..200 {
                    v[0].push(r);
                    for x in &mut v[1..] {
                        x.push(rng.gen_range(-3.2..3.2));
                    }
                }
            }
        }
        let n = v[0].len();
        let mut mu = vec![0.0; n];
        let inp = BatchInput {
            r_ref_m: &v[0],
            beta_ref_rad: &v[1],
            gamma_ee_rad: &v[2],
            beta_ee_rad: &v[3],
            lambda_rad: &v[4],
        };
        evaluate_mu(&robot, inp, &mut mu).unwrap();
        for i in 0..n {
            let p = TaskParams::from_reduced([v[0][i], v[1][i], v[2][i], v[3][i]]);
            let q = ik(&robot, &p, v[4][i], Branch::STANDARD).unwrap();
            let r = mu_reference(&robot, &q);
            // μ² = det(J Jᵀ) compared absolutely (μ of a rounding-noise
            // determinant at the stretched arm is ~1e-9 either way), μ
            // relatively where it is not small
            let sq = (mu[i] * mu[i] - r * r).abs();
            assert!(
                sq <= 1e-14 && (r <= 1e-3 || (mu[i] - r).abs() <= 1e-9 * r),
                "r_ref {}: {} vs {r}",
                v[0][i],
                mu[i]
            );
        }
    }
}

#[test]
fn batch_admissibility_matches_the_interval_sets() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let n = 20_000;
    let s = uniform_parameter(&robot, n, 6);
    let inp = BatchInput {
        r_ref_m: &s.r_ref_m,
        beta_ref_rad: &s.beta_ref_rad,
        gamma_ee_rad: &s.gamma_ee_rad,
        beta_ee_rad: &s.beta_ee_rad,
        lambda_rad: &s.lambda_rad,
    };
    let (mut mu, mut adm) = (vec![0.0; n], vec![false; n]);
    evaluate_mu_admissible(&robot, inp, Branch::STANDARD, &mut mu, &mut adm).unwrap();
    let mut agree = 0;
    let mut some = 0;
    for (i, &a) in adm.iter().enumerate() {
        let p = TaskParams::from_reduced([
            s.r_ref_m[i],
            s.beta_ref_rad[i],
            s.gamma_ee_rad[i],
            s.beta_ee_rad[i],
        ]);
        let inside = admissible_set(&robot, &p, Branch::STANDARD, 0.0)
            .map(|set| set.containing(s.lambda_rad[i]).is_some())
            .unwrap_or(false);
        agree += (inside == a) as usize;
        some += a as usize;
    }
    // equal except for samples within rounding of an interval end
    assert!(agree >= n - 2, "{agree} of {n} agree");
    assert!(some > n / 20, "only {some} admissible");
}

#[test]
fn samplers_cover_their_ranges() {
    let robot = RobotModel::kuka_lwr4plus();
    let (rmin, rmax) = r_ref_range_m(&robot);
    assert!((rmax - 0.79).abs() < 1e-12 && rmin > 0.3 && rmin < 0.5);
    let u = uniform_parameter(&robot, 50_000, 1);
    let nv = naive_parameter(&robot, 50_000, 1);
    for s in [&u, &nv] {
        assert!(s.r_ref_m.iter().all(|&r| (rmin..=rmax).contains(&r)));
        assert!(s
            .lambda_rad
            .iter()
            .all(|&l| (-std::f64::consts::PI..std::f64::consts::PI).contains(&l)));
    }
    // eq. 63a makes r² uniform: its mean is the midpoint of [rmin², rmax²]
    let m2: f64 = u.r_ref_m.iter().map(|r| r * r).sum::<f64>() / 50_000.0;
    assert!((m2 - 0.5 * (rmin * rmin + rmax * rmax)).abs() < 2e-3);
    // eq. 63d makes cos β_EE uniform on [−1, 1]
    let mc: f64 = u.beta_ee_rad.iter().map(|b| b.cos()).sum::<f64>() / 50_000.0;
    assert!(mc.abs() < 1e-2);
    let q = joint_uniform(1000, 3);
    assert!(q.iter().flatten().all(|v| v.abs() <= std::f64::consts::PI));
    // seeded: the same seed gives the same samples
    assert_eq!(
        uniform_parameter(&robot, 10, 9).r_ref_m,
        uniform_parameter(&robot, 10, 9).r_ref_m
    );
}
