//! Unit tests: the candidates' sort, the interval ends, the crossings
//! against the midpoints, the joint tests against IK, and the vector lanes
//! against the portable ones.

use super::events::{sorted_by_lambda, Candidates, Event, EV_PADDED, NARROW_ARC_RAD};
use super::intervals::{AdmissibleSet, JointBound, LimitSide, PositionLimits, MAX_EVENTS};
use super::joint_fns::JointFunctions;
use super::set::{admissible_set, admissible_set_into, admissible_set_lanes, admissible_set_with};
#[cfg(target_arch = "x86_64")]
use super::set::{admissible_set_avx2, admissible_set_avx512};
use crate::kinematics::elbow::elbow_triangle;
use crate::kinematics::error::KinError;
use crate::kinematics::ik::Branch;
use crate::kinematics::lanes::Portable;
#[cfg(target_arch = "x86_64")]
use crate::kinematics::lanes::{Avx2Fma, Avx512};
use crate::kinematics::robot::RobotModel;
use crate::kinematics::tsp::TaskParams;
use crate::kinematics::Joints;
use core::f64::consts::PI;

use rand::{Rng, SeedableRng};

fn random_pose(rng: &mut impl Rng, robot: &RobotModel) -> TaskParams {
    let (lo, hi) = crate::kinematics::sampling::r_ref_range_m(robot);
    TaskParams {
        r_ref_m: rng.gen_range(lo..hi),
        gamma_ref_rad: rng.gen_range(-3.2..3.2),
        beta_ref_rad: rng.gen_range(0.0..3.2),
        gamma_ee_rad: rng.gen_range(-3.2..3.2),
        beta_ee_rad: rng.gen_range(0.0..3.2),
        psi_ee_rad: rng.gen_range(-3.2..3.2),
    }
}

/// The rank sort against the standard library's stable sort, on
/// candidate sets of every size with exact ties (repeated directions,
/// ±0 and ±π among them), each candidate tagged by its index.
#[test]
fn candidates_sort_as_a_stable_sort_does() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    let special = [0.0, -0.0, PI, -PI, 1.0, -1.0];
    for k in 0..20_000 {
        let n = k % (MAX_EVENTS + 1);
        let mut raw = Candidates {
            c: [0.0; EV_PADDED],
            s: [0.0; EV_PADDED],
            bound: [Event::ZERO.bound; EV_PADDED],
            singular: rng.gen::<u32>() & ((1 << MAX_EVENTS) - 1),
        };
        for i in 0..n {
            let lam = match rng.gen_range(0..4) {
                // a copy of an earlier candidate: an exact tie
                0 if i > 0 => {
                    let j = rng.gen_range(0..i);
                    raw.c[i] = raw.c[j];
                    raw.s[i] = raw.s[j];
                    None
                }
                1 => Some(special[rng.gen_range(0..special.len())]),
                _ => Some(rng.gen_range(-PI..PI)),
            };
            if let Some(l) = lam {
                (raw.s[i], raw.c[i]) = l.sin_cos();
                // −0: sin −0 = −0, so the tie with +0 is exact in λ
            }
            raw.bound[i] = JointBound {
                joint: i as u8,
                side: LimitSide::Upper,
            };
        }
        // unused slots hold junk, which must not matter
        for i in n..EV_PADDED {
            (raw.c[i], raw.s[i]) = (rng.gen_range(-1.0..1.0), f64::NAN);
        }
        let mut want: Vec<(f64, u8, bool)> = (0..n)
            .map(|i| {
                let lam = crate::kinematics::trig::atan2_nonzero_fma(raw.s[i], raw.c[i]);
                (lam, i as u8, raw.singular & (1 << i) != 0)
            })
            .collect();
        want.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        let mut out = [Event::ZERO; MAX_EVENTS];
        assert_eq!(sorted_by_lambda(&raw, n, &mut out), n);
        let got: Vec<(f64, u8, bool)> = out[..n]
            .iter()
            .map(|e| (e.lam, e.bound.joint, e.singular))
            .collect();
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(&want) {
            assert!(
                g.0.to_bits() == w.0.to_bits() && g.1 == w.1 && g.2 == w.2,
                "n = {n}: {got:?} against {want:?}"
            );
        }
        for e in &out[..n] {
            let i = e.bound.joint as usize;
            assert_eq!(
                (e.c.to_bits(), e.s.to_bits()),
                (raw.c[i].to_bits(), raw.s[i].to_bits())
            );
        }
    }
}

#[test]
fn interval_end_directions_are_those_of_their_angles() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut ends = 0;
    for k in 0..4000 {
        let p = random_pose(&mut rng, &robot);
        let Ok(set) = admissible_set(&robot, &p, Branch::ALL[k % 8], [0.0, 0.05][k % 2]) else {
            continue;
        };
        for iv in set.intervals() {
            let [lo, hi] = iv.ends_cos_sin();
            for ([c, s], lam) in [(lo, iv.lo_rad), (hi, iv.hi_rad)] {
                let (ws, wc) = lam.sin_cos();
                assert!(
                    (c - wc).abs() < 1e-12 && (s - ws).abs() < 1e-12,
                    "case {k}: ({c}, {s}) at λ = {lam}"
                );
                ends += !iv.is_full_circle() as usize;
            }
        }
    }
    assert!(ends > 2000, "{ends}");
}

/// Classifying the arcs by crossings gives the sets that classifying
/// every arc at its midpoint gives, on all branches, with and without a
/// margin, on the three presets and on a robot with two joints
/// unlimited; among the cases, limits met right at λ = ±π, where the
/// crossings start from another arc.
#[test]
fn crossings_classify_as_the_midpoints_do() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(47);
    let mut partly = RobotModel::kuka_iiwa14_r820();
    partly.limits.position_rad[0] = PI; // q1 unlimited
    partly.limits.position_rad[5] = PI; // q6 unlimited
    let robots = [
        RobotModel::kuka_iiwa14_r820(),
        RobotModel::kuka_iiwa7_r800(),
        RobotModel::kuka_lwr4plus(),
        partly,
    ];
    let (mut compared, mut bounded, mut at_pi) = (0, 0, 0);
    for k in 0..200_000 {
        let robot = &robots[k % 4];
        let (b, m) = (Branch::ALL[(k / 4) % 8], [0.0, 0.05][(k / 32) % 2]);
        // Every other pose from joints with one or two of them exactly at
        // a limit (less the margin): candidates at a configuration's own
        // λ, coincident ones when two joints are at limits together.
        let p = if k % 8 < 4 {
            random_pose(&mut rng, robot)
        } else {
            let mut q = Joints::from_fn(|i, _| {
                let l = robot.limits.position_rad[i].min(3.0);
                rng.gen_range(-l..l)
            });
            for _ in 0..rng.gen_range(1..=2) {
                let i = [0, 1, 2, 4, 5, 6][rng.gen_range(0..6)];
                let l = robot.limits.position_rad[i] - m;
                q[i] = if rng.gen_bool(0.5) { l } else { -l };
            }
            let t = crate::kinematics::reference::chain(robot, &q).t_base_tcp;
            match crate::kinematics::tsp::project(robot, &t, 0.0) {
                Ok(p) => p,
                Err(_) => continue,
            }
        };
        let Ok(tri) = elbow_triangle(robot, p.r_ref_m) else {
            continue;
        };
        let (mut lim, trig) = (PositionLimits::new(robot, m), p.trig());
        if k % 8 == 3 {
            // one joint's limit set to its angle at λ = π − δ: a
            // candidate at (or within δ of) ±π
            let d = [0.0, 1e-9, 3e-7, -3e-7][(k / 8) % 4];
            let i = [0, 1, 2, 4, 5, 6][(k / 32) % 6];
            if let Ok(q) = crate::kinematics::ik::ik(robot, &p, PI - d, b) {
                let l = q[i].abs();
                if l > 0.1 && l < 3.0 {
                    let (sn, cs) = l.sin_cos();
                    (lim.lim_rad[i], lim.sin_lim[i], lim.cos_lim[i]) = (l, sn, cs);
                    lim.unlimited[i] = false;
                }
            }
        }
        let run = |crossings: bool| {
            let (mut set, mut jf) = (AdmissibleSet::default(), JointFunctions::ZERO);
            let r = if crossings {
                admissible_set_lanes::<true, f64>(
                    Portable, &lim, &p, &trig, &tri, b, &mut set, &mut jf,
                )
            } else {
                admissible_set_lanes::<false, f64>(
                    Portable, &lim, &p, &trig, &tri, b, &mut set, &mut jf,
                )
            };
            r.map(|()| set)
        };
        let want = run(false);
        assert_eq!(run(true), want, "case {k}");
        compared += 1;
        at_pi += want.as_ref().is_ok_and(|s| {
            s.intervals().iter().any(|iv| {
                !iv.is_full_circle()
                    && [iv.lo_rad, iv.hi_rad]
                        .iter()
                        .any(|e| PI - e.abs() < NARROW_ARC_RAD)
            })
        }) as usize;
        bounded += want.is_ok_and(|s| !s.is_empty() && !s.intervals()[0].is_full_circle()) as usize;
    }
    assert!(
        compared > 150_000 && bounded > 50_000 && at_pi > 2000,
        "{compared} {bounded} {at_pi}"
    );
}

/// The joints' limit tests (`outside_mask`, four of them in vector
/// lanes) against the joint angles of IK, per joint, on all branches
/// and on a robot with two joints unlimited.
#[test]
fn joint_tests_match_the_angles_of_ik() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    let limited = RobotModel::kuka_iiwa14_r820();
    let mut partly = limited.clone();
    partly.limits.position_rad[2] = PI; // q3 unlimited
    partly.limits.position_rad[5] = PI; // q6 unlimited
    let margin = 0.01;
    let (mut ins, mut outs) = ([0; 7], [0; 7]);
    for k in 0..20_000 {
        let robot = if k % 2 == 0 { &limited } else { &partly };
        let p = random_pose(&mut rng, robot);
        let Ok(tri) = elbow_triangle(robot, p.r_ref_m) else {
            continue;
        };
        let b = Branch::ALL[k % 8];
        let jf = JointFunctions::new(robot, &p, &tri, b, margin);
        let lam = rng.gen_range(-PI..PI);
        let Ok(q) = crate::kinematics::ik::ik(robot, &p, lam, b) else {
            continue;
        };
        let (s, c) = lam.sin_cos();
        let mask = jf.outside_mask::<f64>(Portable, c, s);
        assert_eq!(jf.admissible_at(c, s), mask == 0, "case {k}");
        for i in [0, 1, 2, 4, 5, 6] {
            let lim = robot.limits.position_rad[i] - margin;
            if robot.limits.position_rad[i] >= PI {
                assert_eq!(mask & (1 << (i + 1)), 0, "case {k}: q{} unlimited", i + 1);
                continue;
            }
            if (q[i].abs() - lim).abs() < 1e-9 {
                continue; // on the limit: either verdict is right
            }
            let out = q[i].abs() > lim;
            assert_eq!(
                mask & (1 << (i + 1)) != 0,
                out,
                "case {k}: q{} = {}",
                i + 1,
                q[i]
            );
            if out {
                outs[i] += 1;
            } else {
                ins[i] += 1;
            }
        }
    }
    for i in [0, 1, 4, 6] {
        assert!(
            ins[i] > 1000 && outs[i] > 500,
            "q{}: {ins:?} {outs:?}",
            i + 1
        );
    }
}

#[test]
// the test carries the failed call's set in the Err, to check it
#[allow(clippy::result_large_err)]
fn simd_paths_equal_the_portable_one_bit_for_bit() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut nonempty = 0;
    let mut errors = 0;
    // Each path writes into storage that starts as the full circle; on
    // Err it must be left empty.
    type Out = Result<AdmissibleSet, (KinError, AdmissibleSet)>;
    let call =
        |f: &dyn Fn(&mut AdmissibleSet, &mut JointFunctions) -> Result<(), KinError>| -> Out {
            let (mut set, mut jf) = (AdmissibleSet::full_circle(), JointFunctions::ZERO);
            match f(&mut set, &mut jf) {
                Ok(()) => Ok(set),
                Err(e) => Err((e, set)),
            }
        };
    for k in 0..4000 {
        let p = random_pose(&mut rng, &robot);
        let Ok(tri) = elbow_triangle(&robot, p.r_ref_m) else {
            continue;
        };
        let (b, m) = (Branch::ALL[k % 8], [0.0, 0.05][k % 2]);
        let (lim, trig) = (PositionLimits::new(&robot, m), p.trig());
        let want = call(&|s, j| {
            admissible_set_lanes::<true, f64>(Portable, &lim, &p, &trig, &tri, b, s, j)
        });
        if let Err((_, s)) = &want {
            assert!(s.is_empty(), "case {k}: a failed call leaves the set empty");
            errors += 1;
        }
        let got = admissible_set_with(&robot, &p, &tri, b, m).map(|r| r.0);
        assert_eq!(got, want.map_err(|e| e.0), "dispatched, case {k}");
        let got = call(&|s, j| admissible_set_into(&lim, &p, &trig, &tri, b, s, j));
        assert_eq!(got, want, "into, case {k}");
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(isa) = Avx512::detect() {
                // SAFETY: `isa` exists, so detection found AVX-512F,
                // AVX2 and FMA.
                let got = call(&|s, j| unsafe {
                    admissible_set_avx512(isa, &lim, &p, &trig, &tri, b, s, j)
                });
                assert_eq!(got, want, "avx512, case {k}");
            }
            if let Some(isa) = Avx2Fma::detect() {
                // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                let got = call(&|s, j| unsafe {
                    admissible_set_avx2(isa, &lim, &p, &trig, &tri, b, s, j)
                });
                assert_eq!(got, want, "avx2, case {k}");
            }
        }
        nonempty += want.is_ok_and(|s| !s.is_empty()) as usize;
    }
    assert!(errors > 0, "no elbow-limit case among the poses");
    assert!(nonempty > 500, "{nonempty}");
}
