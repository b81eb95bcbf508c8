//! Optimal robot placement (Section 5.1): the best overall configuration
//! (eq. 64), the best placement for a set of task poses (eq. 66) and for a
//! box-shaped workspace (eq. 68).
//!
//! All three are multi-start local optimizations ([`nelder_mead_max`]) whose
//! starts are the best of a massive pre-evaluation of random candidates with
//! [`evaluate_mu`] (the paper's "massive multi-start point pre-evaluation").
//! Seeded and pure; allocates (offline use).

use super::optimize::{best_overall_configuration, nelder_mead_max};
use super::stats::Progress;
use crate::kinematics::admissible::admissible_set;
use crate::kinematics::batch::{evaluate_mu, BatchInput};
use crate::kinematics::rotation::wrap_angle;
use crate::kinematics::sampling::{r_ref_range_m, uniform_parameter};
use crate::kinematics::tsp::{project, surject};
use crate::kinematics::{Branch, Joints, NullSpaceCoeffs, RobotModel, TaskParams};
use core::f64::consts::PI;
use nalgebra::{Isometry3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// Distinct optima closer than this in every joint \[rad\] are the same.
const SAME_OPTIMUM_RAD: f64 = 1e-2;

/// Result of the best overall configuration search (eq. 64).
#[derive(Clone, Debug, Serialize)]
pub struct OverallBest {
    /// μ_max found in joint space.
    pub mu_max: f64,
    /// Distinct joint vectors \[rad\] (q1 = q7 = 0) reaching μ_max within 1e-6.
    pub optima_rad: Vec<[f64; 7]>,
    /// The same optima up to the shoulder and wrist flips of eq. 29
    /// ((q2, q3) → (−q2, q3 + π), (q5, q6) → (q5 + π, −q6), which change
    /// only q1, q7 by π): the paper's "8 equally good global optima".
    pub distinct_configurations: Vec<[f64; 7]>,
    /// Fraction of the local runs that reached μ_max (paper: 83 %).
    pub converged_fraction: f64,
    /// Local runs made.
    pub starts: usize,
    /// μ_max of the same problem in parameter space (p_red, λ), joint limits
    /// ignored, from the best of `candidates` batch-evaluated samples (the
    /// paper: "the same problem can be formulated in parameter space and
    /// does yield the same result").
    pub mu_max_parameter_space: f64,
    /// (p_red, λ) of that optimum.
    pub parameter_space_optimum: [f64; 5],
}

/// Eq. 64: multi-start Nelder–Mead over q2..q6 (joint limits ignored), the
/// equivalent optima that reach the best value, and the parameter-space
/// formulation seeded by a batch pre-evaluation of `candidates` samples.
pub fn best_overall(
    robot: &RobotModel,
    starts: usize,
    candidates: usize,
    seed: u64,
    progress: Progress,
) -> OverallBest {
    let runs = best_overall_configuration(robot, starts.max(1), seed);
    progress("eq. 64 joint space", starts, starts);
    let mu_max = runs.first().map(|r| r.mu).unwrap_or(0.0);
    let globals: Vec<_> = runs.iter().filter(|r| r.mu > mu_max - 1e-6).collect();
    let mut optima: Vec<[f64; 7]> = Vec::new();
    for g in &globals {
        let v: [f64; 7] = core::array::from_fn(|j| g.q_rad[j]);
        if !optima.iter().any(|o| {
            o.iter()
                .zip(&v)
                .all(|(a, b)| wrap_angle(a - b).abs() < SAME_OPTIMUM_RAD)
        }) {
            optima.push(v);
        }
    }
    let same = |o: &[f64; 7], v: &[f64; 7]| {
        o.iter()
            .zip(v)
            .all(|(a, b)| wrap_angle(a - b).abs() < SAME_OPTIMUM_RAD)
    };
    let mut distinct: Vec<[f64; 7]> = Vec::new();
    for o in &optima {
        let mut c = *o;
        if c[1] < 0.0 {
            c[1] = -c[1];
            c[2] = wrap_angle(c[2] + PI);
        }
        if c[5] < 0.0 {
            c[5] = -c[5];
            c[4] = wrap_angle(c[4] + PI);
        }
        if !distinct.iter().any(|d| same(d, &c)) {
            distinct.push(c);
        }
    }
    let free = robot.without_position_limits();
    let rmin = (robot.d_se_m - robot.d_ew_m).abs() + 1e-6;
    let rmax = robot.r_ref_max_m() - 1e-9;
    let f = |x: &[f64; 5]| {
        if !(rmin..=rmax).contains(&x[0]) {
            return f64::NEG_INFINITY;
        }
        NullSpaceCoeffs::new(&free, &TaskParams::from_reduced([x[0], x[1], x[2], x[3]]))
            .map(|c| c.mu_at(x[4]))
            .unwrap_or(f64::NEG_INFINITY)
    };
    let seeds = pre_evaluate_reduced(
        &free,
        candidates,
        16,
        seed ^ 0x5eed,
        &[[0.0; 5]],
        rmin,
        rmax,
        progress,
    );
    let best = seeds
        .par_iter()
        .map(|x0| nelder_mead_max(f, *x0, 0.1, 1e-14, 4000))
        .max_by(|a, b| a.value.total_cmp(&b.value));
    let (mu_p, x_p) = best.map(|b| (b.value, b.x)).unwrap_or((0.0, [0.0; 5]));
    OverallBest {
        mu_max,
        optima_rad: optima,
        distinct_configurations: distinct,
        converged_fraction: globals.len() as f64 / runs.len().max(1) as f64,
        starts: runs.len(),
        mu_max_parameter_space: mu_p,
        parameter_space_optimum: x_p,
    }
}

/// Draws `candidates` random x = (r_ref, β_ref, γ_EE, β_EE, λ) (uniform
/// parameter sampling, r_ref in [rmin, rmax]), evaluates the mean μ of
/// x + Δ_i over all `offsets` Δ_i with [`evaluate_mu`] in blocks, and returns
/// the `keep` best candidates (all offsets reachable), best first.
#[allow(clippy::too_many_arguments)]
fn pre_evaluate_reduced(
    robot: &RobotModel,
    candidates: usize,
    keep: usize,
    seed: u64,
    offsets: &[[f64; 5]],
    rmin: f64,
    rmax: f64,
    progress: Progress,
) -> Vec<[f64; 5]> {
    let k = offsets.len().max(1);
    let block = (1 << 20) / k + 1;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut scored: Vec<(f64, [f64; 5])> = Vec::new();
    let mut done = 0;
    while done < candidates {
        let m = block.min(candidates - done);
        let s = uniform_parameter(robot, m, rng.gen());
        let xs: Vec<[f64; 5]> = (0..m)
            .map(|j| {
                [
                    rmin + (rmax - rmin) * rng.gen::<f64>(),
                    s.beta_ref_rad[j],
                    s.gamma_ee_rad[j],
                    s.beta_ee_rad[j],
                    s.lambda_rad[j],
                ]
            })
            .collect();
        let mut cols: [Vec<f64>; 5] = core::array::from_fn(|_| Vec::with_capacity(m * k));
        for x in &xs {
            for d in offsets {
                for c in 0..5 {
                    cols[c].push(x[c] + d[c]);
                }
            }
        }
        let mut mu = vec![0.0; m * k];
        let inp = BatchInput {
            r_ref_m: &cols[0],
            beta_ref_rad: &cols[1],
            gamma_ee_rad: &cols[2],
            beta_ee_rad: &cols[3],
            lambda_rad: &cols[4],
        };
        let _ = evaluate_mu(robot, inp, &mut mu);
        for (j, x) in xs.iter().enumerate() {
            let ok = (0..k).all(|i| (rmin..=rmax).contains(&cols[0][j * k + i]));
            let mean = mu[j * k..(j + 1) * k].iter().sum::<f64>() / k as f64;
            if ok && mean.is_finite() {
                scored.push((mean, *x));
            }
        }
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        scored.truncate(keep * 32);
        done += m;
        progress("pre-evaluation", done, candidates);
    }
    scored.into_iter().map(|s| s.1).collect()
}

/// Settings of the placement searches.
#[derive(Clone, Copy, Debug)]
pub struct PlacementConfig {
    /// Random candidates batch-evaluated before the local searches.
    pub candidates: usize,
    /// Local searches from the best candidates.
    pub starts: usize,
    /// Seed.
    pub seed: u64,
    /// IK branch for the joint-limit check.
    pub branch: Branch,
    /// Require every pose to be admissible at λ (all joint limits).
    pub respect_limits: bool,
    /// Margin on every joint limit \[rad\].
    pub margin_rad: f64,
    /// Box grid points per axis (eq. 68's integral as a mean over a grid).
    pub box_grid: [usize; 3],
}

impl Default for PlacementConfig {
    fn default() -> Self {
        PlacementConfig {
            candidates: 200_000,
            starts: 16,
            seed: 1,
            branch: Branch::STANDARD,
            respect_limits: true,
            margin_rad: 0.0,
            box_grid: [4, 4, 3],
        }
    }
}

/// A placement result: the reference pose, λ and the μ it achieves.
#[derive(Clone, Debug, Serialize)]
pub struct Placement {
    /// p of the reference pose (the first task pose, or the box origin).
    pub p: [f64; 6],
    /// The common arm angle \[rad\].
    pub lambda_rad: f64,
    /// Mean μ over the poses / box grid.
    pub mean_mu: f64,
    /// Smallest μ.
    pub min_mu: f64,
    /// μ per pose (task poses) or per grid point (box).
    pub mu: Vec<f64>,
    /// The reference pose in the robot base frame: x, y, z \[m\], qx, qy, qz, qw.
    pub t_base_reference: [f64; 7],
    /// Where to mount the robot: the base in the reference pose's frame,
    /// x, y, z \[m\], qx, qy, qz, qw.
    pub t_reference_base: [f64; 7],
    /// Joints \[rad\] at the reference pose.
    pub q_reference_rad: [f64; 7],
    /// The p of every pose / grid point (for pictures).
    #[serde(skip)]
    pub params: Vec<TaskParams>,
}

fn iso7(t: &Isometry3<f64>) -> [f64; 7] {
    let v = t.translation.vector;
    let q = t.rotation;
    [v.x, v.y, v.z, q.i, q.j, q.k, q.w]
}

/// μ of every p at λ; None if one is unreachable or (with limits) λ is
/// inadmissible for it.
fn mu_all(
    robot: &RobotModel,
    ps: &[TaskParams],
    lambda: f64,
    cfg: &PlacementConfig,
) -> Option<Vec<f64>> {
    let rmin = r_ref_range_m(robot).0;
    ps.iter()
        .map(|p| {
            if cfg.respect_limits {
                if p.r_ref_m < rmin {
                    return None;
                }
                let set = admissible_set(robot, p, cfg.branch, cfg.margin_rad).ok()?;
                set.containing(lambda)?;
            }
            NullSpaceCoeffs::new(robot, p).ok().map(|c| c.mu_at(lambda))
        })
        .collect()
}

/// The search objective: the mean over the poses of μ where the pose is
/// reachable and (with limits) λ admissible, else minus a distance to
/// feasibility (the angle to the nearest admissible λ, or 1 + the r_ref
/// excess for an unreachable pose), so that the local search is pulled into
/// the feasible region. Equals the mean μ exactly when all are feasible.
fn soft_objective(
    robot: &RobotModel,
    ps: &[TaskParams],
    lambda: f64,
    cfg: &PlacementConfig,
) -> f64 {
    let (rmin, rmax) = r_ref_range_m(robot);
    let rmin = if cfg.respect_limits {
        rmin
    } else {
        (robot.d_se_m - robot.d_ew_m).abs()
    };
    let mut sum = 0.0;
    for p in ps {
        if !(rmin..=rmax).contains(&p.r_ref_m) {
            sum -= 1.0 + (p.r_ref_m - p.r_ref_m.clamp(rmin, rmax)).abs();
            continue;
        }
        let Ok(c) = NullSpaceCoeffs::new(robot, p) else {
            sum -= 1.0;
            continue;
        };
        if cfg.respect_limits {
            match admissible_set(robot, p, cfg.branch, cfg.margin_rad) {
                Ok(set) => match set.nearest(lambda) {
                    Some((_, l)) => {
                        let d = wrap_angle(l - lambda).abs();
                        if d > 0.0 {
                            sum -= 0.1 + d;
                            continue;
                        }
                    }
                    None => {
                        sum -= 1.0;
                        continue;
                    }
                },
                Err(_) => {
                    sum -= 1.0;
                    continue;
                }
            }
        }
        sum += c.mu_at(lambda);
    }
    if ps.is_empty() {
        f64::NEG_INFINITY
    } else {
        sum / ps.len() as f64
    }
}

/// Runs the local searches from `seeds` (the best `cfg.starts` by the soft
/// objective) and returns the best strictly feasible result.
fn multi_start<const N: usize>(
    seeds: Vec<[f64; N]>,
    f: impl Fn(&[f64; N]) -> f64 + Sync,
    feasible: impl Fn(&[f64; N]) -> bool + Sync,
    cfg: &PlacementConfig,
    iters: usize,
) -> Option<[f64; N]> {
    let mut scored: Vec<(f64, [f64; N])> = seeds.par_iter().map(|x| (f(x), *x)).collect();
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    scored.truncate(cfg.starts.max(1));
    let mut res: Vec<_> = scored
        .par_iter()
        .map(|(_, x0)| nelder_mead_max(&f, *x0, 0.1, 1e-12, iters))
        .collect();
    res.sort_by(|a, b| b.value.total_cmp(&a.value));
    res.into_iter().map(|r| r.x).find(|x| feasible(x))
}

fn finish_placement(
    robot: &RobotModel,
    p_ref: TaskParams,
    lambda: f64,
    ps: Vec<TaskParams>,
    cfg: &PlacementConfig,
) -> Result<Placement, String> {
    let mu = mu_all(robot, &ps, lambda, cfg)
        .ok_or("no feasible placement found (try more --candidates or --no-limits)")?;
    let t = surject(robot, &p_ref);
    let q: Joints =
        crate::kinematics::ik(robot, &p_ref, lambda, cfg.branch).map_err(|e| e.to_string())?;
    Ok(Placement {
        p: p_ref.to_array(),
        lambda_rad: wrap_angle(lambda),
        mean_mu: mu.iter().sum::<f64>() / mu.len().max(1) as f64,
        min_mu: mu.iter().copied().fold(f64::INFINITY, f64::min),
        mu,
        t_base_reference: iso7(&t),
        t_reference_base: iso7(&t.inverse()),
        q_reference_rad: core::array::from_fn(|j| q[j]),
        params: ps,
    })
}

/// Eq. 66: the p (of the first pose) and λ that maximize the mean μ of all
/// task poses p + Δp_i, Δp_i = p_i − p_1 (parameter-space offsets, angles
/// wrapped), each pose reachable and, with `respect_limits`, admissible at λ.
/// γ_ref and ψ_EE of the first pose are chosen to centre the offsets (they
/// do not affect μ). Errors on no poses or no feasible placement.
pub fn place_for_poses(
    robot: &RobotModel,
    poses: &[TaskParams],
    cfg: &PlacementConfig,
    progress: Progress,
) -> Result<Placement, String> {
    let first = *poses.first().ok_or("no task poses")?;
    let d: Vec<[f64; 6]> = poses
        .iter()
        .map(|p| {
            [
                p.r_ref_m - first.r_ref_m,
                wrap_angle(p.gamma_ref_rad - first.gamma_ref_rad),
                p.beta_ref_rad - first.beta_ref_rad,
                wrap_angle(p.gamma_ee_rad - first.gamma_ee_rad),
                p.beta_ee_rad - first.beta_ee_rad,
                wrap_angle(p.psi_ee_rad - first.psi_ee_rad),
            ]
        })
        .collect();
    let k = d.len() as f64;
    let g0 = -d.iter().map(|o| o[1]).sum::<f64>() / k;
    let psi0 = -d.iter().map(|o| o[5]).sum::<f64>() / k;
    let build = |x: &[f64; 5]| -> Vec<TaskParams> {
        d.iter()
            .map(|o| TaskParams {
                r_ref_m: x[0] + o[0],
                gamma_ref_rad: g0 + o[1],
                beta_ref_rad: x[1] + o[2],
                gamma_ee_rad: x[2] + o[3],
                beta_ee_rad: x[3] + o[4],
                psi_ee_rad: psi0 + o[5],
            })
            .collect()
    };
    let (rmin, rmax) = if cfg.respect_limits {
        r_ref_range_m(robot)
    } else {
        (
            (robot.d_se_m - robot.d_ew_m).abs() + 1e-6,
            robot.r_ref_max_m(),
        )
    };
    let offsets: Vec<[f64; 5]> = d.iter().map(|o| [o[0], o[2], o[3], o[4], 0.0]).collect();
    let seeds = pre_evaluate_reduced(
        robot,
        cfg.candidates,
        cfg.starts,
        cfg.seed,
        &offsets,
        rmin,
        rmax,
        progress,
    );
    let f = |x: &[f64; 5]| soft_objective(robot, &build(x), x[4], cfg);
    let ok = |x: &[f64; 5]| mu_all(robot, &build(x), x[4], cfg).is_some();
    let best = multi_start(seeds, f, ok, cfg, 3000)
        .ok_or("no feasible placement found (try more --candidates or --no-limits)")?;
    progress("local searches", cfg.starts, cfg.starts);
    let x = best;
    let ps = build(&x);
    finish_placement(robot, ps[0], x[4], ps, cfg)
}

/// The box grid offsets \[m\] in the base frame: V = [−dx/2, dx/2] ×
/// [−dy/2, dy/2] × [0, dz] (Section 5.1.3), `n` points per axis (ends included).
pub fn box_grid(size_m: [f64; 3], n: [usize; 3]) -> Vec<Vector3<f64>> {
    let t = |i: usize, n: usize| {
        if n <= 1 {
            0.5
        } else {
            i as f64 / (n - 1) as f64
        }
    };
    let mut v = Vec::new();
    for ix in 0..n[0].max(1) {
        for iy in 0..n[1].max(1) {
            for iz in 0..n[2].max(1) {
                v.push(Vector3::new(
                    size_m[0] * (t(ix, n[0]) - 0.5),
                    size_m[1] * (t(iy, n[1]) - 0.5),
                    size_m[2] * t(iz, n[2]),
                ));
            }
        }
    }
    v
}

/// The poses of the box grid for origin p0: TSP(TSS(p0) + δ) for every grid
/// offset δ (translations in the base frame, orientation of p0).
fn box_params(
    robot: &RobotModel,
    p0: &TaskParams,
    grid: &[Vector3<f64>],
) -> Option<Vec<TaskParams>> {
    let t0 = surject(robot, p0);
    grid.iter()
        .map(|d| {
            let t =
                Isometry3::from_parts(Translation3::from(t0.translation.vector + d), t0.rotation);
            project(robot, &t, p0.gamma_ref_rad).ok()
        })
        .collect()
}

/// Eq. 68: the box origin p0 and λ that maximize the mean μ over a grid of
/// the box of `size_m` = (Δx, Δy, Δz) \[m\], every grid pose reachable and,
/// with `respect_limits`, admissible at λ. Pre-evaluates `cfg.candidates`
/// random origins with [`evaluate_mu`], then Nelder–Mead over
/// (r_ref, γ_ref, β_ref, γ_EE, β_EE, ψ_EE, λ) from the best.
pub fn place_for_box(
    robot: &RobotModel,
    size_m: [f64; 3],
    cfg: &PlacementConfig,
    progress: Progress,
) -> Result<Placement, String> {
    if !size_m.iter().all(|v| v.is_finite() && *v >= 0.0) {
        return Err(format!("box size {size_m:?} must be finite and ≥ 0"));
    }
    let grid = box_grid(size_m, cfg.box_grid);
    let g = grid.len();
    let (rmin, rmax) = r_ref_range_m(robot);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let block = ((1 << 20) / g).max(1);
    let mut scored: Vec<(f64, [f64; 7])> = Vec::new();
    let mut done = 0;
    while done < cfg.candidates {
        let m = block.min(cfg.candidates - done);
        let s = uniform_parameter(robot, m, rng.gen());
        let cand: Vec<[f64; 7]> = (0..m)
            .map(|j| {
                [
                    s.r_ref_m[j],
                    -PI + 2.0 * PI * rng.gen::<f64>(),
                    s.beta_ref_rad[j],
                    s.gamma_ee_rad[j],
                    s.beta_ee_rad[j],
                    -PI + 2.0 * PI * rng.gen::<f64>(),
                    s.lambda_rad[j],
                ]
            })
            .collect();
        let ps: Vec<Option<Vec<TaskParams>>> = cand
            .par_iter()
            .map(|x| box_params(robot, &x_to_p(x), &grid))
            .collect();
        let mut cols: [Vec<f64>; 5] = core::array::from_fn(|_| vec![f64::NAN; m * g]);
        for (j, pv) in ps.iter().enumerate() {
            if let Some(pv) = pv {
                for (i, p) in pv.iter().enumerate() {
                    let r = p.r_ref_m;
                    cols[0][j * g + i] = if (rmin..=rmax).contains(&r) {
                        r
                    } else {
                        f64::NAN
                    };
                    cols[1][j * g + i] = p.beta_ref_rad;
                    cols[2][j * g + i] = p.gamma_ee_rad;
                    cols[3][j * g + i] = p.beta_ee_rad;
                    cols[4][j * g + i] = cand[j][6];
                }
            }
        }
        let mut mu = vec![f64::NAN; m * g];
        let inp = BatchInput {
            r_ref_m: &cols[0],
            beta_ref_rad: &cols[1],
            gamma_ee_rad: &cols[2],
            beta_ee_rad: &cols[3],
            lambda_rad: &cols[4],
        };
        let _ = evaluate_mu(robot, inp, &mut mu);
        for (j, x) in cand.iter().enumerate() {
            let mean = mu[j * g..(j + 1) * g].iter().sum::<f64>() / g as f64;
            if mean.is_finite() {
                scored.push((mean, *x));
            }
        }
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        scored.truncate(cfg.starts.max(1) * 32);
        done += m;
        progress("pre-evaluation", done, cfg.candidates);
    }
    let f = |x: &[f64; 7]| match box_params(robot, &x_to_p(x), &grid) {
        Some(ps) => soft_objective(robot, &ps, x[6], cfg),
        None => f64::NEG_INFINITY,
    };
    let ok = |x: &[f64; 7]| {
        box_params(robot, &x_to_p(x), &grid)
            .is_some_and(|ps| mu_all(robot, &ps, x[6], cfg).is_some())
    };
    let seeds: Vec<[f64; 7]> = scored.into_iter().map(|s| s.1).collect();
    let best = multi_start(seeds, f, ok, cfg, 2000).ok_or(
        "no feasible box placement found (try more --candidates, --local-starts, a smaller box or --no-limits)",
    )?;
    progress("local searches", cfg.starts, cfg.starts);
    let p0 = x_to_p(&best);
    let ps = box_params(robot, &p0, &grid).ok_or("box pose unreachable")?;
    finish_placement(robot, p0, best[6], ps, cfg)
}

fn x_to_p(x: &[f64; 7]) -> TaskParams {
    TaskParams {
        r_ref_m: x[0],
        gamma_ref_rad: x[1],
        beta_ref_rad: x[2],
        gamma_ee_rad: x[3],
        beta_ee_rad: x[4],
        psi_ee_rad: x[5],
    }
}
