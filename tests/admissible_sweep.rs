//! The admissible intervals and the sweep against brute force (Sec. 3.5 and
//! 5.2.1), seeded; and the paper's reproductions (Sec. 4.5, 5.1.1, Fig. 10).

mod common;
use armangle::kinematics::admissible::{admissible_set, LimitSide};
use armangle::kinematics::reference::mu_reference;
use armangle::kinematics::sampling::uniform_parameter;
use armangle::kinematics::sweep::{sweep, PeakKind};
use armangle::kinematics::{
    ik, AdmissibleSet, Branch, Joints, KinError, NullSpaceCoeffs, RobotModel, SweepGrid,
    SweepResult, TaskParams,
};
use common::*;
use rand::Rng;
use std::f64::consts::PI;

const MARGIN: f64 = 0.0;

fn within_limits(robot: &RobotModel, q: &Joints, margin: f64, tol: f64) -> bool {
    (0..7).all(|i| {
        robot.limits.position_rad[i] >= PI
            || q[i].abs() <= robot.limits.position_rad[i] - margin + tol
    })
}

/// λ at 0.01° over the whole circle.
fn fine_grid() -> impl Iterator<Item = f64> {
    (0..36_000).map(|k| -PI + (k as f64) * (2.0 * PI / 36_000.0))
}

/// A pose whose admissible set is interesting: reachable with q4 in limits.
fn random_reachable(robot: &RobotModel, r: &mut rand_chacha::ChaCha8Rng) -> TaskParams {
    let rmin = robot.r_ref_min_m(0.0) + 1e-3;
    let mut p = random_params(robot, r);
    p.r_ref_m = r.gen_range(rmin..robot.r_ref_max_m() - 1e-3);
    p
}

#[test]
fn intervals_agree_with_brute_force_sampling() {
    let mut total = 0usize;
    let mut nonempty = 0usize;
    let mut cut = 0usize;
    for robot in robots() {
        let mut r = rng(11);
        for i in 0..120 {
            let p = random_reachable(&robot, &mut r);
            let b = Branch::ALL[i % 8];
            let set = admissible_set(&robot, &p, b, MARGIN).unwrap();
            nonempty += !set.is_empty() as usize;
            cut += (set.intervals().len() > 1
                || set
                    .intervals()
                    .first()
                    .is_some_and(|iv| !iv.is_full_circle())) as usize;
            let step = 2.0 * PI / 36_000.0;
            for lam in fine_grid() {
                total += 1;
                let q = ik(&robot, &p, lam, b).unwrap();
                let ok = within_limits(&robot, &q, MARGIN, 1e-9);
                let inside = set.intervals().iter().any(|iv| {
                    iv.unwrap_into(lam)
                        .is_some_and(|l| l > iv.lo_rad + 1e-9 && l < iv.hi_rad - 1e-9)
                        || (iv.is_full_circle())
                });
                if inside {
                    assert!(
                        ok,
                        "{}: λ={lam} inside {:?} but q={q:?} violates limits",
                        robot.name,
                        set.intervals()
                    );
                }
                if ok {
                    let near = set
                        .intervals()
                        .iter()
                        .any(|iv| iv.nearest(lam).0 <= step + 1e-12);
                    assert!(
                        near,
                        "{}: admissible λ={lam} not in {:?}, p={p:?} b={b:?}",
                        robot.name,
                        set.intervals()
                    );
                }
            }
            // every bounded end is a limit of the joint it names
            for iv in set.intervals() {
                for (lam, bound) in [(iv.lo_rad, iv.lo_bound), (iv.hi_rad, iv.hi_bound)] {
                    let Some(bound) = bound else { continue };
                    let q = ik(&robot, &p, lam, b).unwrap();
                    let j = bound.joint as usize - 1;
                    let lim = robot.limits.position_rad[j] - MARGIN;
                    let want = if bound.side == LimitSide::Upper {
                        lim
                    } else {
                        -lim
                    };
                    assert!(
                        (q[j] - want).abs() < 1e-7,
                        "{}: end λ={lam} says A{} {:?} but q={}",
                        robot.name,
                        bound.joint,
                        bound.side,
                        q[j]
                    );
                }
            }
        }
    }
    eprintln!("{total} samples, {nonempty} non-empty sets, {cut} cut by limits");
    assert!(total >= 100_000);
    assert!(cut > 100, "the sample should exercise limits");
}

/// Poses made at (or next to) the shoulder or wrist singularity: the
/// self-motion then passes through q2 = 0 or q6 = 0, where a fixed branch's
/// q1, q3 (q5, q7) jump by π, possibly from inside to beyond a limit without
/// crossing it (found by fuzzing: tests/fuzz/regressions/kinematics/
/// q7-limit-missed-near-wrist-singularity-909a050e). Checked against brute
/// force as above, at distances to the singularity from 0 to 1e-6 rad, so
/// both the jump and the fast but continuous swing next to it are covered.
#[test]
fn intervals_agree_with_brute_force_through_singular_passes() {
    let mut r = rng(23);
    let mut ends_at_jump = 0usize;
    for robot in robots() {
        for &eps in &[0.0, 1e-14, 1e-12, 1e-10, 1e-9, 1e-8, 1e-6] {
            for k in 0..16 {
                // β_EE = θ_W + ε (β_ref = θ_S + ε): min |q6| (|q2|) = ε exactly.
                let mut p = random_reachable(&robot, &mut r);
                let tri = armangle::kinematics::elbow_triangle(&robot, p.r_ref_m).unwrap();
                if k % 2 == 0 {
                    p.beta_ee_rad = tri.theta_w_rad + eps;
                } else {
                    p.beta_ref_rad = tri.theta_s_rad + eps;
                }
                for b in [
                    Branch::ALL[r.gen_range(0..8)],
                    Branch::ALL[r.gen_range(0..8)],
                ] {
                    let Ok(set) = admissible_set(&robot, &p, b, MARGIN) else {
                        continue;
                    };
                    let step = 2.0 * PI / 36_000.0;
                    for lam in fine_grid() {
                        let q = ik(&robot, &p, lam, b).unwrap();
                        let ok = within_limits(&robot, &q, MARGIN, 1e-9);
                        let inside = set.intervals().iter().any(|iv| {
                            iv.is_full_circle()
                                || iv
                                    .unwrap_into(lam)
                                    .is_some_and(|l| l > iv.lo_rad + 1e-9 && l < iv.hi_rad - 1e-9)
                        });
                        assert!(
                            !inside || ok,
                            "{} ε={eps}: λ={lam} inside {:?} but q={q:?} violates limits",
                            robot.name,
                            set.intervals()
                        );
                        let near = set
                            .intervals()
                            .iter()
                            .any(|iv| iv.nearest(lam).0 <= step + 1e-12);
                        assert!(
                            !ok || near,
                            "{} ε={eps}: admissible λ={lam} not in {:?}, p={p:?} b={b:?}",
                            robot.name,
                            set.intervals()
                        );
                    }
                    // An end at a jump is labelled with the joint the jump puts
                    // beyond its limit: that joint is out just outside the end.
                    for iv in set.intervals().iter().filter(|iv| !iv.is_full_circle()) {
                        for (lam, dir, bound) in [
                            (iv.lo_rad, -1.0, iv.lo_bound),
                            (iv.hi_rad, 1.0, iv.hi_bound),
                        ] {
                            let bound = bound.unwrap();
                            let qe = ik(&robot, &p, lam, b).unwrap();
                            let j = bound.joint as usize - 1;
                            let lim = robot.limits.position_rad[j] - MARGIN;
                            let want = if bound.side == LimitSide::Upper {
                                lim
                            } else {
                                -lim
                            };
                            if (qe[j] - want).abs() < 1e-6 {
                                continue;
                            }
                            // For 0 < ε ≪ 1 the gaps the fast swing cuts are
                            // about ε wide, inside the band where IK itself
                            // splits q5 + q7 at the singularity (|q6| ≤ 1e-12),
                            // so IK cannot see them; only brute force above.
                            if eps != 0.0 {
                                continue;
                            }
                            // With ε = 0 the pass is singular only up to the
                            // rounding of FK and projection (~1e-11 rad): the
                            // limit may be hit inside the swing by the named
                            // joint or by its partner (q1 ↔ q3, q5 ↔ q7).
                            let partner = match j {
                                0 => 2,
                                2 => 0,
                                4 => 6,
                                6 => 4,
                                _ => j,
                            };
                            // (only at offsets that stay in the gap, since a
                            // swing can leave intervals ~1e-12 wide, and where
                            // IK does not split at the singularity itself)
                            let outside: Vec<Joints> = (0..=8)
                                .map(|e| lam + dir * 1e-15 * 10f64.powi(e))
                                .filter(|&l| set.containing(l).is_none())
                                .map(|l| ik(&robot, &p, l, b).unwrap())
                                .filter(|qo| qo[1].abs() > 1e-11 && qo[5].abs() > 1e-11)
                                .collect();
                            if outside.is_empty() {
                                continue;
                            }
                            ends_at_jump += 1;
                            let beyond = outside.iter().any(|qo| {
                                [j, partner]
                                    .iter()
                                    .any(|&k| qo[k].abs() > robot.limits.position_rad[k] - MARGIN)
                            });
                            assert!(
                                beyond,
                                "{} ε={eps}: end λ={lam} says A{} {:?}; q there {}, never beyond just outside",
                                robot.name,
                                bound.joint,
                                bound.side,
                                qe[j],
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!("{ends_at_jump} interval ends at a singular jump checked");
    assert!(
        ends_at_jump > 0,
        "the sample should reach a jump that bounds an interval"
    );
}

#[test]
fn empty_set_and_elbow_limit_are_reported() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut p = TaskParams {
        r_ref_m: 0.3,
        beta_ref_rad: 1.0,
        ..Default::default()
    };
    assert_eq!(
        admissible_set(&robot, &p, Branch::STANDARD, 0.0),
        Err(KinError::ElbowLimit)
    );
    p.r_ref_m = 0.9;
    assert_eq!(
        admissible_set(&robot, &p, Branch::STANDARD, 0.0),
        Err(KinError::OutOfReach)
    );
    p.r_ref_m = f64::NAN;
    assert_eq!(
        admissible_set(&robot, &p, Branch::STANDARD, 0.0),
        Err(KinError::NonFinite)
    );
    // a margin eating a whole limit leaves nothing
    let p = TaskParams {
        r_ref_m: 0.7,
        beta_ref_rad: 1.0,
        beta_ee_rad: 1.0,
        ..Default::default()
    };
    let set = admissible_set(&robot, &p, Branch::STANDARD, 1.9).unwrap_or_default();
    assert!(set.is_empty());
}

fn brute_force_best(robot: &RobotModel, p: &TaskParams, b: Branch, set: &AdmissibleSet) -> f64 {
    let c = NullSpaceCoeffs::new(robot, p).unwrap();
    let mut best = f64::NEG_INFINITY;
    for lam in fine_grid() {
        if set.containing(lam).is_some() {
            let q = ik(robot, p, lam, b).unwrap();
            if within_limits(robot, &q, MARGIN, 1e-9) {
                best = best.max(c.mu_at(lam));
            }
        }
    }
    // the interval ends are admissible too
    for iv in set.intervals() {
        best = best.max(c.mu_at(iv.lo_rad)).max(c.mu_at(iv.hi_rad));
    }
    best
}

#[test]
fn sweep_global_maximum_matches_brute_force() {
    let grid = SweepGrid::one_degree();
    let mut out = SweepResult::default();
    let mut checked = 0;
    for robot in robots() {
        let mut r = rng(12);
        for i in 0..100 {
            let p = random_reachable(&robot, &mut r);
            let b = Branch::ALL[i % 8];
            let set = admissible_set(&robot, &p, b, MARGIN).unwrap();
            let c = NullSpaceCoeffs::new(&robot, &p).unwrap();
            sweep(&c, &set, &grid, &mut out);
            if set.is_empty() {
                assert!(out.global_peak().is_none());
                continue;
            }
            let g = out.global_peak().unwrap();
            let bf = brute_force_best(&robot, &p, b, &set);
            assert!(
                (g.mu - bf).abs() <= 1e-6 * bf,
                "{}: sweep {} vs brute force {bf} at {p:?} {b:?}",
                robot.name,
                g.mu
            );
            // the reported peak is real: μ there is the closed form's and the Jacobian's
            let q = ik(&robot, &p, g.lambda_rad, b).unwrap();
            assert!((mu_reference(&robot, &q) - g.mu).abs() < 1e-9);
            assert!(within_limits(&robot, &q, MARGIN, 1e-9));
            checked += 1;
        }
    }
    assert!(checked > 150);
}

/// Case `i` of a seeded series: a random reachable pose on branch i mod 8,
/// with its admissible set, or the full circle every `full_every`-th case.
fn random_case(
    robot: &RobotModel,
    r: &mut rand_chacha::ChaCha8Rng,
    i: usize,
    full_every: usize,
) -> (AdmissibleSet, NullSpaceCoeffs) {
    let p = random_reachable(robot, r);
    let set = if i.is_multiple_of(full_every) {
        AdmissibleSet::full_circle()
    } else {
        admissible_set(robot, &p, Branch::ALL[i % 8], MARGIN).unwrap()
    };
    (set, NullSpaceCoeffs::new(robot, &p).unwrap())
}

/// The published profile: at every grid point, μ where λ_k lies strictly
/// inside an interval (equal to the closed form evaluated there), NaN
/// elsewhere, with one result buffer reused across poses, grids and
/// branches (so nothing of an earlier sweep may survive).
#[test]
fn profile_is_mu_inside_the_intervals_and_nan_outside() {
    let mut out = SweepResult::default();
    let mut checked = [0usize; 2];
    for robot in robots() {
        let mut r = rng(21);
        for i in 0..300 {
            let grid = SweepGrid::new([1.0f64, 0.25, 5.0][i % 3].to_radians()).unwrap();
            let (set, c) = random_case(&robot, &mut r, i, 7);
            sweep(&c, &set, &grid, &mut out);
            assert_eq!(out.n_grid, grid.len());
            for k in 0..grid.len() {
                let lam = grid.lambda(k);
                let inside = set.intervals().iter().any(|iv| {
                    iv.is_full_circle()
                        || iv
                            .unwrap_into(lam)
                            .is_some_and(|l| l - iv.lo_rad > 1e-9 && iv.hi_rad - l > 1e-9)
                });
                let on_end = set.intervals().iter().any(|iv| {
                    !iv.is_full_circle()
                        && [iv.lo_rad, iv.hi_rad].iter().any(|e| {
                            let d = (lam - e).rem_euclid(2.0 * PI);
                            d.min(2.0 * PI - d) <= 1e-9
                        })
                });
                if on_end {
                    continue; // a grid point on an end: either way is right
                }
                let v = out.mu_at_grid(k);
                if inside {
                    let want = c.mu_at(lam);
                    assert!(
                        (v - want).abs() <= 1e-10 * want.max(1e-3),
                        "{} case {i}: k={k} profile {v} vs μ {want}",
                        robot.name
                    );
                } else {
                    assert!(v.is_nan(), "{} case {i}: k={k} outside but {v}", robot.name);
                }
                checked[inside as usize] += 1;
            }
        }
    }
    assert!(checked[0] > 10_000 && checked[1] > 10_000, "{checked:?}");
}

/// The maximum of μ on [a, b] by golden-section search.
fn golden_max(c: &NullSpaceCoeffs, mut a: f64, mut b: f64) -> (f64, f64) {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    while b - a > 1e-12 {
        let (x1, x2) = (b - g * (b - a), a + g * (b - a));
        if c.mu_at(x1) < c.mu_at(x2) {
            a = x1;
        } else {
            b = x2;
        }
    }
    let x = 0.5 * (a + b);
    (x, c.mu_at(x))
}

/// Interior peaks are refined to the local maximum: against a
/// golden-section search between each peak's grid neighbours (in intervals
/// cut by limits and on the full circle), the median error is at rounding
/// level in μ and 1e-6 rad in λ, and 99 % are within 2e-6 in μ. (Sharp
/// peaks near a singular wrist or shoulder make the tail; a bracket holding
/// a second peak spoils a few references.)
#[test]
fn interior_peaks_are_refined_to_the_local_maximum() {
    let grid = SweepGrid::one_degree();
    let step = grid.step_rad();
    let mut out = SweepResult::default();
    let (mut mu_err, mut lam_err) = (Vec::new(), Vec::new());
    for robot in robots() {
        let mut r = rng(33);
        for i in 0..300 {
            let (set, c) = random_case(&robot, &mut r, i, 3);
            sweep(&c, &set, &grid, &mut out);
            for pk in out
                .peaks()
                .iter()
                .filter(|pk| pk.kind == PeakKind::Interior)
            {
                let iv = set.intervals()[pk.interval as usize];
                let (mut lo, mut hi) = (pk.lambda_rad - step, pk.lambda_rad + step);
                if !iv.is_full_circle() {
                    let off = iv.unwrap_into(pk.lambda_rad).unwrap() - pk.lambda_rad;
                    lo = lo.max(iv.lo_rad - off);
                    hi = hi.min(iv.hi_rad - off);
                }
                let (lam, mu) = golden_max(&c, lo, hi);
                if lam - lo < 1e-9 || hi - lam < 1e-9 {
                    continue; // no interior maximum of the bracket's own
                }
                mu_err.push((pk.mu - mu).abs() / mu);
                lam_err.push(ang_err(pk.lambda_rad, lam));
            }
        }
    }
    assert!(
        mu_err.len() > 500,
        "{} interior peaks checked",
        mu_err.len()
    );
    let q = |v: &mut Vec<f64>, f: f64| {
        v.sort_by(f64::total_cmp);
        v[((v.len() - 1) as f64 * f) as usize]
    };
    let (mu50, mu99, lam50) = (
        q(&mut mu_err, 0.5),
        q(&mut mu_err, 0.99),
        q(&mut lam_err, 0.5),
    );
    assert!(mu50 <= 1e-13, "median relative μ error {mu50:e}");
    assert!(mu99 <= 2e-6, "99th-percentile relative μ error {mu99:e}");
    assert!(lam50 <= 1e-6, "median λ error {lam50:e} rad");
}

#[test]
fn refined_peak_moves_continuously_with_the_pose() {
    // A slowly moving pose: λ* must not jump in grid steps.
    let robot = RobotModel::kuka_iiwa14_r820().without_position_limits();
    let grid = SweepGrid::one_degree();
    let mut out = SweepResult::default();
    let full = AdmissibleSet::full_circle();
    let mut prev: Option<f64> = None;
    for k in 0..200 {
        let p = TaskParams::from_reduced([0.6 + 1e-4 * k as f64, 1.2, 0.4, 1.1]);
        let c = NullSpaceCoeffs::new(&robot, &p).unwrap();
        sweep(&c, &full, &grid, &mut out);
        let g = out.global_peak().unwrap();
        if let Some(l) = prev {
            let d = ang_err(g.lambda_rad, l);
            assert!(
                d < 0.2f64.to_radians(),
                "λ* jumped by {}° at step {k}",
                d.to_degrees()
            );
        }
        prev = Some(g.lambda_rad);
    }
}

fn count_maxima_full_circle(
    robot: &RobotModel,
    p: &TaskParams,
    grid: &SweepGrid,
    out: &mut SweepResult,
) -> usize {
    let c = NullSpaceCoeffs::new(robot, p).unwrap();
    sweep(&c, &AdmissibleSet::full_circle(), grid, out);
    out.peaks()
        .iter()
        .filter(|pk| pk.kind == PeakKind::Interior)
        .count()
}

#[test]
fn figure_10_pose_has_four_maxima_without_limits() {
    let robot = RobotModel::kuka_lwr4plus().without_position_limits();
    let p = TaskParams::from_reduced([0.6, 0.7, 1.4, 0.7]);
    let mut out = SweepResult::default();
    let n = count_maxima_full_circle(&robot, &p, &SweepGrid::one_degree(), &mut out);
    let peaks: Vec<_> = out
        .peaks()
        .iter()
        .map(|p| (p.lambda_rad.to_degrees(), p.mu))
        .collect();
    eprintln!("Figure 10 peaks: {peaks:?}");
    assert_eq!(n, 4, "{peaks:?}");
}

#[test]
fn figure_10_pose_has_a_narrow_q5_gap_near_80_degrees() {
    let robot = RobotModel::kuka_lwr4plus();
    let p = TaskParams::from_reduced([0.6, 0.7, 1.4, 0.7]);
    let mut found = None;
    for b in Branch::ALL {
        let set = admissible_set(&robot, &p, b, 0.0).unwrap();
        let iv = set.intervals();
        eprintln!(
            "{}: {:?}",
            b.label(),
            iv.iter()
                .map(|i| (
                    i.lo_rad.to_degrees(),
                    i.hi_rad.to_degrees(),
                    i.lo_bound,
                    i.hi_bound
                ))
                .collect::<Vec<_>>()
        );
        for w in iv.windows(2) {
            let gap = (w[1].lo_rad - w[0].hi_rad).to_degrees();
            let at = w[0].hi_rad.to_degrees();
            if gap < 1.0 && (at - 80.0).abs() < 10.0 {
                found = Some((b, gap, w[0].hi_bound, w[1].lo_bound));
            }
        }
    }
    let (b, gap, hb, lb) = found.expect("a gap narrower than 1° near λ = 80°");
    eprintln!("gap {gap}° on {} bounded by {hb:?} / {lb:?}", b.label());
    assert!((gap - 0.6).abs() < 0.3, "gap {gap}°");
    assert_eq!(hb.unwrap().joint, 5);
    assert_eq!(lb.unwrap().joint, 5);
}

#[test]
fn table_1_distribution_of_local_maxima() {
    // r_ref spans its range under the q4 limit (eq. 52); the maxima are
    // counted with all joint limits ignored, as in the paper.
    let limited = RobotModel::kuka_lwr4plus();
    let robot = limited.without_position_limits();
    let n = 100_000;
    let s = uniform_parameter(&limited, n, 61);
    let grid = SweepGrid::one_degree();
    let mut out = SweepResult::default();
    let mut hist = [0usize; 8];
    for i in 0..n {
        let p = TaskParams::from_reduced([
            s.r_ref_m[i],
            s.beta_ref_rad[i],
            s.gamma_ee_rad[i],
            s.beta_ee_rad[i],
        ]);
        let k = count_maxima_full_circle(&robot, &p, &grid, &mut out);
        hist[k.min(7)] += 1;
    }
    let pct: Vec<f64> = hist.iter().map(|&h| 100.0 * h as f64 / n as f64).collect();
    eprintln!("local maxima 0..7: {pct:.1?} (paper: 1:20 2:41 3:27 4:12)");
    for (k, paper) in [(1, 20.0), (2, 41.0), (3, 27.0), (4, 12.0)] {
        assert!(
            (pct[k] - paper).abs() <= 6.0,
            "{k} maxima: {:.1}% vs paper {paper}%",
            pct[k]
        );
    }
}
