//! Seeded stress: arbitrary f64 inputs (NaN, ±inf, subnormals, huge values,
//! non-unit quaternions) through the whole real-time kinematics path. The
//! invariants: no panic; every result is finite or a `KinError`; every peak
//! the sweep reports is admissible (IK there is within the limits).

use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::*;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};

fn wild(r: &mut rand_chacha::ChaCha8Rng) -> f64 {
    match r.gen_range(0..10) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => f64::from_bits(r.gen()), // any bit pattern
        4 => r.gen_range(-1e6..1e6),
        5 => 0.0,
        6 => r.gen_range(-1e-300..1e-300),
        _ => r.gen_range(-1.5..1.5),
    }
}

#[test]
fn arbitrary_inputs_never_panic_or_produce_non_finite_output() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let mut out = SweepResult::default();
    let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(0xF022);
    let mut reached = 0;
    for i in 0..200_000 {
        // half plausible poses, half wild ones
        let plausible = i % 2 == 0;
        let v: [f64; 8] = core::array::from_fn(|_| {
            if plausible {
                r.gen_range(-1.0..1.0)
            } else {
                wild(&mut r)
            }
        });
        let q = Quaternion::new(v[3], v[4], v[5], v[6]);
        let rot = UnitQuaternion::new_unchecked(if plausible { q.normalize() } else { q });
        let pose = Isometry3::from_parts(Translation3::new(v[0], v[1], v[2] + 0.4), rot);
        let lambda = v[7] * 4.0;
        let b = Branch::ALL[i % 8];
        let Ok(p) = project(&robot, &pose, 0.0) else {
            continue;
        };
        assert!(p.is_finite(), "{p:?} from {pose:?}");
        if let Ok(q) = ik(&robot, &p, lambda, b) {
            assert!(q.iter().all(|x| x.is_finite()));
            let s = fk(&robot, &q, p.gamma_ref_rad).unwrap();
            assert!(s.lambda_rad.is_finite() && s.params.is_finite());
        }
        if let Ok(c) = NullSpaceCoeffs::new(&robot, &p) {
            assert!(c.mu_at(lambda).is_finite() || !lambda.is_finite());
            if let Ok(set) = admissible_set(&robot, &p, b, 0.03) {
                for iv in set.intervals() {
                    assert!(
                        iv.lo_rad.is_finite() && iv.hi_rad.is_finite() && iv.lo_rad <= iv.hi_rad
                    );
                }
                sweep(&c, &set, &grid, &mut out);
                for pk in out.peaks() {
                    assert!(pk.mu.is_finite() && pk.lambda_rad.is_finite());
                    let q = ik(&robot, &p, pk.lambda_rad, b).unwrap();
                    let ok =
                        (0..7).all(|j| q[j].abs() <= robot.limits.position_rad[j] - 0.03 + 1e-9);
                    assert!(ok, "peak {pk:?} violates limits: {q:?}");
                    reached += 1;
                }
            }
        }
    }
    assert!(
        reached > 10_000,
        "the stress must reach the sweep often ({reached})"
    );
}
