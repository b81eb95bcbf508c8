//! The arm-angle planner (`control::plan`) judged against independent
//! references:
//!
//! - its tables: admissibility of every grid cell against IK and the joint
//!   limits, the rate bound ω against central differences of IK;
//! - traps: on a fixed seeded set of random feasible paths per preset
//!   (iiwa 14, LWR4+), it reaches the end of every path that has a connected
//!   admissible λ path on the grid (brute force: the reachable sets over all
//!   pairs of cells, admissibility from IK), and reports every other one
//!   with the brute force's blocking sample and joint; prints how many the
//!   greedy rule (global peak with hysteresis) and local optimization get
//!   trapped on;
//! - quality: its mean μ against the greedy rule's on the paths both finish
//!   (≥ on 95 %, never more than 1 % below), with the ratio's distribution;
//! - optimality: on small random grids its result equals an exhaustive
//!   search's, exactly.
//!
//! `cargo test --release --test plan -- --nocapture` prints the figures.

mod common;

use armangle::analysis::path::{
    compute_map, hysteresis_path, local_optimization_path, MapConfig, PathEnd,
};
use armangle::control::plan::{BlockCause, PlanEnd, PlanParams, Planner, Start};
use armangle::kinematics::{
    ik, mu_from_joints, Branch, JointBound, LimitSide, RobotModel, SweepGrid, TaskParams,
};
use common::paths::random_param_waypoints;
use common::rng;
use rand::Rng;
use std::f64::consts::PI;

/// Samples along each path, and its duration \[s\].
const N_S: usize = 100;
const DURATION_S: f64 = 2.0;
/// Paths per preset.
const PATHS: usize = 200;
/// Largest joint motion between a path's two ends \[rad\].
const REACH_RAD: f64 = 2.5;

/// A cell's joints from IK against the limits less the margin: the
/// joints beyond (with side), and whether one is within 1e-9 rad of its
/// limit (rounding may then decide either way).
fn ik_cell(
    robot: &RobotModel,
    p: &TaskParams,
    lambda: f64,
    margin: f64,
) -> ([Option<LimitSide>; 7], bool) {
    let mut out = [None; 7];
    let Ok(q) = ik(robot, p, lambda, Branch::STANDARD) else {
        return ([Some(LimitSide::Upper); 7], true);
    };
    let mut border = false;
    for i in 0..7 {
        let lim = robot.limits.position_rad[i] - margin;
        if (q[i].abs() - lim).abs() < 1e-9 {
            border = true;
        }
        if q[i] > lim {
            out[i] = Some(LimitSide::Upper);
        } else if q[i] < -lim {
            out[i] = Some(LimitSide::Lower);
        }
    }
    (out, border)
}

/// The circular distance of two cells and whether one of the arcs of that
/// length between them lies in `ok`.
fn arc_ok(m: usize, a: usize, b: usize, ok: &dyn Fn(usize) -> bool) -> (usize, bool) {
    let fwd = (b + m - a) % m;
    let bwd = (a + m - b) % m;
    let d = fwd.min(bwd);
    let along = |len: usize, dir: isize| {
        (0..=len).all(|t| ok(((a as isize + dir * t as isize).rem_euclid(m as isize)) as usize))
    };
    let pass = (fwd == d && along(fwd, 1)) || (bwd == d && along(bwd, -1));
    (d, pass)
}

/// The transition rule of the planner, written out: cell a at row k to cell
/// b at row k + 1.
#[allow(clippy::too_many_arguments)]
fn step_allowed(
    m: usize,
    step: f64,
    dt: f64,
    adm_k: &[bool],
    adm_k1: &[bool],
    rate_k: &[f64],
    rate_k1: &[f64],
    a: usize,
    b: usize,
) -> Option<usize> {
    if !(adm_k[a] && adm_k1[b]) {
        return None;
    }
    let fwd = (b + m - a) % m;
    let d = fwd.min(m - fwd);
    if d as f64 * step > dt * rate_k[a].min(rate_k1[b]) {
        return None;
    }
    arc_ok(m, a, b, &|j| adm_k[j] || adm_k1[j]).1.then_some(d)
}

struct Brute {
    /// The first sample no λ path reaches, and the joint beyond its limit
    /// there at the most cells reachable before it.
    block: Option<(usize, Option<JointBound>)>,
    /// Cells where IK and the planner's admissibility differ, away from a
    /// limit / at one.
    mismatches: usize,
    borderline: usize,
}

fn brute_force(robot: &RobotModel, params: &[TaskParams], pl: &Planner, margin: f64) -> Brute {
    let m = pl.n_lambda();
    let step = 2.0 * PI / m as f64;
    let n = params.len();
    let mut cells = Vec::with_capacity(n);
    let (mut mismatches, mut borderline) = (0, 0);
    for (k, p) in params.iter().enumerate() {
        let row: Vec<_> = (0..m)
            .map(|j| ik_cell(robot, p, pl.lambda_of(j), margin))
            .collect();
        for (j, (ex, border)) in row.iter().enumerate() {
            let ok = ex.iter().all(|e| e.is_none());
            if ok != pl.row_admissible(k)[j] {
                if *border {
                    borderline += 1;
                } else {
                    mismatches += 1;
                }
            }
        }
        cells.push(row);
    }
    let adm: Vec<Vec<bool>> = cells
        .iter()
        .map(|r| {
            r.iter()
                .map(|(ex, _)| ex.iter().all(|e| e.is_none()))
                .collect()
        })
        .collect();
    let blame = |k: usize, before: &[bool]| -> Option<JointBound> {
        let mut count = [[0u32; 2]; 7];
        for j in (0..m).filter(|&j| before[j]) {
            for (i, e) in cells[k][j].0.iter().enumerate() {
                if let Some(side) = e {
                    count[i][(*side == LimitSide::Upper) as usize] += 1;
                }
            }
        }
        let mut best: Option<(usize, usize, u32)> = None;
        for (i, sides) in count.iter().enumerate() {
            for (sd, &n) in sides.iter().enumerate() {
                if n > best.map_or(0, |b| b.2) {
                    best = Some((i, sd, n));
                }
            }
        }
        best.map(|(i, sd, _)| JointBound {
            joint: i as u8 + 1,
            side: if sd == 1 {
                LimitSide::Upper
            } else {
                LimitSide::Lower
            },
        })
    };
    let mut reach = adm[0].clone();
    if !reach.iter().any(|&r| r) {
        return Brute {
            block: Some((0, blame(0, &vec![true; m]))),
            mismatches,
            borderline,
        };
    }
    for k in 0..n - 1 {
        let dt = pl.row_s_dt(k).1;
        let (rk, rk1) = (pl.row_rate(k), pl.row_rate(k + 1));
        let mut next = vec![false; m];
        for a in (0..m).filter(|&a| reach[a]) {
            for (b, nb) in next.iter_mut().enumerate() {
                if !*nb && step_allowed(m, step, dt, &adm[k], &adm[k + 1], rk, rk1, a, b).is_some()
                {
                    *nb = true;
                }
            }
        }
        if !next.iter().any(|&r| r) {
            return Brute {
                block: Some((k + 1, blame(k + 1, &reach))),
                mismatches,
                borderline,
            };
        }
        reach = next;
    }
    Brute {
        block: None,
        mismatches,
        borderline,
    }
}

/// The greedy rule run under the planner's rate bound on the same grid:
/// each sample λ moves toward the cell of the greedy rule's goal (as far as
/// the transition rule allows, else the least step that keeps it
/// admissible). The cells, or `None` where no step is allowed (trapped).
fn greedy_on_grid(pl: &Planner, goals: &[f64], n: usize) -> Option<Vec<usize>> {
    let m = pl.n_lambda();
    let step = 2.0 * PI / m as f64;
    let cell = |l: f64| (((l + PI) / step).round() as i64).rem_euclid(m as i64) as usize;
    let mut cur = cell(*goals.first()?);
    if !pl.row_admissible(0)[cur] {
        return None;
    }
    let mut out = vec![cur];
    for k in 0..n - 1 {
        let goal = cell(*goals.get(k + 1)?);
        let fwd = (goal + m - cur) % m;
        let (dir, dist) = if fwd <= m - fwd {
            (1, fwd)
        } else {
            (-1, m - fwd)
        };
        let (s_dt, rk, rk1) = (pl.row_s_dt(k).1, pl.row_rate(k), pl.row_rate(k + 1));
        let (ak, ak1) = (pl.row_admissible(k), pl.row_admissible(k + 1));
        let at = |d: isize| ((cur as isize + d).rem_euclid(m as isize)) as usize;
        let ok = |b: usize| step_allowed(m, step, s_dt, ak, ak1, rk, rk1, cur, b).is_some();
        let toward = (0..=dist as isize)
            .rev()
            .map(|d| at(dir * d))
            .find(|&b| ok(b));
        let any = || {
            (1..=(m / 2) as isize)
                .flat_map(|d| [at(d), at(-d)])
                .find(|&b| ok(b))
        };
        cur = toward.or_else(any)?;
        out.push(cur);
    }
    Some(out)
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    s[((s.len() - 1) as f64 * q).round() as usize]
}

fn traps_and_quality(robot: RobotModel, seed: u64) {
    let margin = PlanParams::default().margin_rad;
    let grid = SweepGrid::one_degree();
    let mut pl = Planner::new(&robot, &grid, N_S, PlanParams::default()).unwrap();
    let dt = DURATION_S / (N_S - 1) as f64;
    let mut r = rng(seed);
    let (mut connected, mut blocked) = (0, 0);
    let (mut greedy_trapped, mut local_trapped) = (0, 0);
    let (mut greedy_trapped_connected, mut local_trapped_connected) = (0, 0);
    let mut ratios = Vec::new();
    let mut ratios_unbounded = Vec::new();
    let mut bounded_trapped_connected = 0;
    let (mut mismatches, mut borderline) = (0, 0);
    let mut blocked_joints = std::collections::BTreeMap::new();
    let mut blocked_at = Vec::new();
    let mut done = 0;
    while done < PATHS {
        let wps = random_param_waypoints(&robot, &mut r, REACH_RAD);
        let cfg = MapConfig {
            n_s: N_S,
            n_lambda: 361,
            branch: Branch::STANDARD,
            margin_rad: margin,
        };
        let map = compute_map(&robot, &wps, cfg).unwrap();
        // feasible: every sample reachable
        if map.sets.iter().any(|s| s.is_none()) {
            continue;
        }
        done += 1;
        for k in 0..N_S {
            pl.set_sample(&robot, k, &map.params[k], map.s[k], dt);
        }
        let res = pl.plan(0, N_S, Start::Free).unwrap();
        let bf = brute_force(&robot, &map.params, &pl, margin);
        mismatches += bf.mismatches;
        borderline += bf.borderline;
        // the planned path obeys the rule, and its μ is IK's
        let step = grid.step_rad();
        for (k, (&c, &mu)) in pl.cells().iter().zip(pl.mu()).enumerate() {
            let q = ik(
                &robot,
                &map.params[k],
                pl.lambda_of(c as usize),
                Branch::STANDARD,
            )
            .unwrap();
            let mu_ik = mu_from_joints(&robot, &q);
            assert!(
                (mu - mu_ik).abs() <= 1e-9 * mu_ik.max(1e-3),
                "μ {mu} vs IK {mu_ik}"
            );
            if k > 0 {
                let a = pl.cells()[k - 1] as usize;
                assert!(
                    step_allowed(
                        grid.len(),
                        step,
                        dt,
                        pl.row_admissible(k - 1),
                        pl.row_admissible(k),
                        pl.row_rate(k - 1),
                        pl.row_rate(k),
                        a,
                        c as usize
                    )
                    .is_some(),
                    "path {done}: step {k} from cell {a} to {c} not allowed"
                );
            }
        }
        let greedy = hysteresis_path(&robot, &map, 0.05, 3);
        let local = local_optimization_path(&robot, &map);
        let g_trapped = greedy.end != PathEnd::Completed;
        let l_trapped = local.end != PathEnd::Completed;
        greedy_trapped += g_trapped as usize;
        local_trapped += l_trapped as usize;
        match bf.block {
            None => {
                connected += 1;
                greedy_trapped_connected += g_trapped as usize;
                local_trapped_connected += l_trapped as usize;
                assert_eq!(
                    res.end,
                    PlanEnd::Completed,
                    "path {done}: a connected path exists, the planner says {res:?}"
                );
                assert_eq!(pl.cells().len(), N_S);
                if !g_trapped {
                    ratios_unbounded.push(res.mean_mu / greedy.mean_mu);
                }
                let goals: Vec<f64> = greedy.points.iter().map(|p| p.1).collect();
                match greedy_on_grid(&pl, &goals, N_S) {
                    Some(c) if !g_trapped => {
                        let mean = (0..N_S).map(|k| pl.row_mu(k)[c[k]]).sum::<f64>() / N_S as f64;
                        ratios.push(res.mean_mu / mean);
                    }
                    _ => bounded_trapped_connected += 1,
                }
            }
            Some((k, joint)) => {
                blocked += 1;
                let PlanEnd::Blocked { sample, cause, .. } = res.end else {
                    panic!(
                        "path {done}: blocked at sample {k} by brute force, the planner completes"
                    );
                };
                assert_eq!(sample, k, "path {done}: blocking sample");
                let want = joint.map(BlockCause::JointLimit);
                assert_eq!(
                    Some(cause),
                    want,
                    "path {done}: blocking joint at sample {k}"
                );
                *blocked_joints
                    .entry(format!("{}", joint.unwrap()))
                    .or_insert(0) += 1;
                blocked_at.push(k);
            }
        }
    }
    assert_eq!(
        mismatches, 0,
        "admissibility differs from IK away from the limits"
    );
    let n_r = ratios.len();
    let at_least = ratios.iter().filter(|&&x| x >= 1.0).count();
    let below_1pc = ratios.iter().filter(|&&x| x < 0.99).count();
    println!(
        "{}: {PATHS} paths ({N_S} samples, {DURATION_S} s, 1° grid, margin 2°): {connected} with a connected admissible λ path \
         (planner reaches the end of all), {blocked} without (planner's blocking sample and joint = brute force's in all: {blocked_joints:?}, at samples {blocked_at:?}); \
         {borderline} cells within 1e-9 rad of a limit",
        robot.name
    );
    println!(
        "  trapped: greedy rule {greedy_trapped} of {PATHS} ({greedy_trapped_connected} of the {connected} connected), \
         local optimization {local_trapped} ({local_trapped_connected} of the connected)"
    );
    if !ratios_unbounded.is_empty() {
        let u = &ratios_unbounded;
        println!(
            "  mean μ planner / greedy rule as drawn (λ jumps to its goal at once, refined peaks) on the {} paths both finish: \
             min {:.4} p5 {:.4} median {:.4} p95 {:.4} max {:.4}; ≥ 1 on {}, < 0.99 on {}",
            u.len(),
            quantile(u, 0.0),
            quantile(u, 0.05),
            quantile(u, 0.5),
            quantile(u, 0.95),
            quantile(u, 1.0),
            u.iter().filter(|&&x| x >= 1.0).count(),
            u.iter().filter(|&&x| x < 0.99).count()
        );
    }
    println!(
        "  the greedy rule under the planner's rate bound on the grid: trapped on {bounded_trapped_connected} of the connected paths"
    );
    if n_r > 0 {
        println!(
            "  mean μ planner / greedy rule under the rate bound on the {n_r} paths both finish: min {:.6} p5 {:.4} median {:.4} p95 {:.4} max {:.4}; \
             ≥ 1 on {at_least} ({:.1} %), < 0.99 on {below_1pc}",
            quantile(&ratios, 0.0),
            quantile(&ratios, 0.05),
            quantile(&ratios, 0.5),
            quantile(&ratios, 0.95),
            quantile(&ratios, 1.0),
            100.0 * at_least as f64 / n_r as f64
        );
    }
    assert!(
        connected > PATHS / 4 && blocked > 5,
        "the set should hold both kinds"
    );
    assert!(
        at_least as f64 >= 0.95 * n_r as f64,
        "planner below the greedy rule on {} of {n_r}",
        n_r - at_least
    );
    assert_eq!(below_1pc, 0, "planner more than 1 % below the greedy rule");
}

#[test]
fn traps_and_quality_iiwa14() {
    traps_and_quality(RobotModel::kuka_iiwa14_r820(), 2601);
}

#[test]
fn traps_and_quality_lwr4plus() {
    traps_and_quality(RobotModel::kuka_lwr4plus(), 2602);
}

/// ω against central differences of IK (away from the singularities and
/// from where the fastest joint changes), and the cap.
#[test]
fn rate_bound_matches_ik_differences() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let par = PlanParams::default();
    let mut pl = Planner::new(&robot, &grid, 1, par).unwrap();
    let mut r = rng(77);
    let (mut checked, mut capped) = (0, 0);
    for _ in 0..40 {
        let [p, _] = random_param_waypoints(&robot, &mut r, 0.5);
        pl.set_sample(&robot, 0, &p, 0.0, 0.01);
        for j in (0..grid.len()).step_by(7) {
            let l = pl.lambda_of(j);
            let h = 1e-6;
            let (Ok(a), Ok(b)) = (
                ik(&robot, &p, l + h, Branch::STANDARD),
                ik(&robot, &p, l - h, Branch::STANDARD),
            ) else {
                continue;
            };
            let mut w = par.lambda_rate_max_rad_s;
            let mut jumpy = false;
            for i in 0..7 {
                let dq = armangle::kinematics::rotation::wrap_angle(a[i] - b[i]) / (2.0 * h);
                jumpy |= dq.abs() > 50.0;
                if dq.abs() > 0.0 {
                    w = w.min(par.velocity_share * robot.limits.velocity_rad_s[i] / dq.abs());
                }
            }
            if jumpy {
                continue;
            }
            let got = pl.row_rate(0)[j];
            assert!(
                (got - w).abs() <= 1e-5 * w.max(1e-3),
                "ω {got} vs IK differences {w}"
            );
            checked += 1;
            capped += (got == par.lambda_rate_max_rad_s) as usize;
        }
    }
    assert!(checked > 1000 && capped < checked, "{checked} {capped}");
}

/// Exhaustive search over every cell sequence of small random grids (with
/// the transition rule written out) against the DP: the same score, the
/// same motion, the same end; the DP's path scores what it claims. μ on a
/// dyadic grid so that many sums tie exactly.
#[test]
fn dp_equals_exhaustive_search() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut r = rng(4242);
    let mut tested = (0, 0, 0); // completed, blocked, with ties
    for case in 0..3000 {
        let m = r.gen_range(4..=7usize);
        let n = r.gen_range(1..=5usize);
        let grid = SweepGrid::new(2.0 * PI / m as f64).unwrap();
        let step = grid.step_rad();
        let par = PlanParams {
            motion_penalty: [0.0, 1.0 / 64.0, 0.3][r.gen_range(0..3)] / step,
            ..PlanParams::default()
        };
        let mut pl = Planner::new(&robot, &grid, n, par).unwrap();
        let dyadic = r.gen_bool(0.5);
        let mut rows = Vec::new();
        for k in 0..n {
            let mu: Vec<f64> = (0..m)
                .map(|_| {
                    if dyadic {
                        r.gen_range(0..8) as f64 / 8.0
                    } else {
                        r.gen_range(0.0..1.0)
                    }
                })
                .collect();
            let adm: Vec<bool> = (0..m).map(|_| r.gen_bool(0.75)).collect();
            let rate: Vec<f64> = (0..m).map(|_| r.gen_range(0.0..2.5) * step).collect();
            let dt = [1.0, 0.5, 2.0][r.gen_range(0..3)];
            pl.set_row(k, k as f64, dt, &mu, &adm, &rate);
            rows.push((mu, adm, rate, dt));
        }
        let start = if r.gen_bool(0.3) {
            Some(r.gen_range(0..m))
        } else {
            None
        };
        let st = start.map_or(Start::Free, |c| Start::Lambda(pl.lambda_of(c)));
        let res = pl.plan(0, n, st).unwrap();
        // exhaustive: every sequence, as far as it gets; the best of the
        // longest reach, by score then least motion
        let w_cell = par.motion_penalty * step;
        let mut best: Option<(usize, f64, u64)> = None; // reach, score, motion
        let mut ties = 0;
        let total = m.pow(n as u32);
        for code in 0..total {
            let seq: Vec<usize> = (0..n).map(|k| code / m.pow(k as u32) % m).collect();
            if start.is_some_and(|c| c != seq[0]) || !rows[0].1[seq[0]] {
                continue;
            }
            let (mut score, mut motion, mut reach) = (rows[0].0[seq[0]], 0u64, 1);
            for k in 0..n - 1 {
                let (a, b) = (&rows[k], &rows[k + 1]);
                match step_allowed(m, step, a.3, &a.1, &b.1, &a.2, &b.2, seq[k], seq[k + 1]) {
                    Some(d) => {
                        score = score - w_cell * d as f64 + b.0[seq[k + 1]];
                        motion += d as u64;
                        reach += 1;
                    }
                    None => break,
                }
            }
            let better = match best {
                None => true,
                Some((br, bs, bm)) => {
                    if reach == br && score == bs && motion == bm {
                        ties += 1;
                    }
                    reach > br || (reach == br && (score > bs || (score == bs && motion < bm)))
                }
            };
            if better {
                best = Some((reach, score, motion));
            }
        }
        match best {
            None => {
                assert!(
                    matches!(res.end, PlanEnd::Blocked { sample: 0, .. }),
                    "case {case}: {res:?}"
                );
                tested.1 += 1;
            }
            Some((reach, score, motion)) => {
                if reach == n {
                    assert_eq!(res.end, PlanEnd::Completed, "case {case}");
                    tested.0 += 1;
                } else {
                    assert!(
                        matches!(res.end, PlanEnd::Blocked { sample, .. } if sample == reach),
                        "case {case}: exhaustive reach {reach}, {res:?}"
                    );
                    tested.1 += 1;
                }
                assert_eq!(res.len, reach, "case {case}");
                assert_eq!(res.score, score, "case {case}: score");
                assert_eq!(res.motion_cells, motion, "case {case}: motion");
                // the DP's own path scores as claimed
                let c = pl.cells();
                let mut s = rows[0].0[c[0] as usize];
                for k in 1..c.len() {
                    let d = step_allowed(
                        m,
                        step,
                        rows[k - 1].3,
                        &rows[k - 1].1,
                        &rows[k].1,
                        &rows[k - 1].2,
                        &rows[k].2,
                        c[k - 1] as usize,
                        c[k] as usize,
                    )
                    .expect("the DP's step is allowed");
                    s = s - w_cell * d as f64 + rows[k].0[c[k] as usize];
                }
                assert_eq!(s, score, "case {case}: the path's own score");
                tested.2 += (ties > 0) as usize;
            }
        }
    }
    println!("exhaustive search: {tested:?} (completed, blocked, with exact ties)");
    assert!(
        tested.0 > 500 && tested.1 > 200 && tested.2 > 200,
        "{tested:?}"
    );
}
