//! The null-space map along a path of poses (Section 5.2.2, Figure 11):
//! μ(s, λ) on an s × λ grid, the joint-limit boundaries λ(s, q_max) labelled
//! by joint, and the arm-angle paths that two selection rules take through it:
//! local optimization (hill-climbing from the start's best peak, stopped at a
//! joint limit as in the paper) and global peak selection with hysteresis
//! ([`crate::control::selection::PeakSelector`]).
//!
//! The path is the paper's direct interpolation in parameter space, eq. 70 as
//! intended: p(s) = (1 − s)·p_start + s·p_end (the printed
//! `s·p_start + (s − 1)·p_end` is a typo), piecewise between consecutive
//! waypoints, angles γ_ref, γ_EE, ψ_EE along the shorter arc. Pure; allocates
//! (offline use).

use crate::control::selection::{Candidate, PeakSelector};
use crate::kinematics::admissible::admissible_set;
use crate::kinematics::rotation::wrap_angle;
use crate::kinematics::sweep::sweep;
use crate::kinematics::{
    AdmissibleSet, Branch, JointBound, LimitSide, NullSpaceCoeffs, RobotModel, SweepGrid,
    SweepResult, TaskParams,
};
use core::f64::consts::PI;
use serde::Serialize;
use std::time::{Duration, Instant};

/// p(s) on the polyline through `waypoints` (≥ 1), s ∈ [0, 1] spread evenly
/// over the segments: eq. 70, p = (1 − t)·p_a + t·p_b on each segment, the
/// periodic angles (γ_ref, γ_EE, ψ_EE) along the shorter arc.
pub fn interpolate(waypoints: &[TaskParams], s: f64) -> TaskParams {
    let Some(first) = waypoints.first() else {
        return TaskParams::from_reduced([f64::NAN; 4]);
    };
    if waypoints.len() == 1 {
        return *first;
    }
    let segs = (waypoints.len() - 1) as f64;
    let x = (s.clamp(0.0, 1.0) * segs).min(segs);
    let k = (x.floor() as usize).min(waypoints.len() - 2);
    let t = x - k as f64;
    let (a, b) = (&waypoints[k], &waypoints[k + 1]);
    let lin = |u: f64, v: f64| (1.0 - t) * u + t * v;
    let arc = |u: f64, v: f64| wrap_angle(u + t * wrap_angle(v - u));
    TaskParams {
        r_ref_m: lin(a.r_ref_m, b.r_ref_m),
        gamma_ref_rad: arc(a.gamma_ref_rad, b.gamma_ref_rad),
        beta_ref_rad: lin(a.beta_ref_rad, b.beta_ref_rad),
        gamma_ee_rad: arc(a.gamma_ee_rad, b.gamma_ee_rad),
        beta_ee_rad: lin(a.beta_ee_rad, b.beta_ee_rad),
        psi_ee_rad: arc(a.psi_ee_rad, b.psi_ee_rad),
    }
}

/// Grid and limits of a path map.
#[derive(Clone, Copy, Debug)]
pub struct MapConfig {
    /// Samples along s ∈ [0, 1] (both ends included), ≥ 2.
    pub n_s: usize,
    /// Samples of λ ∈ [−π, π] (both ends included), ≥ 3.
    pub n_lambda: usize,
    /// IK branch.
    pub branch: Branch,
    /// Margin subtracted from every joint limit \[rad\].
    pub margin_rad: f64,
}

impl Default for MapConfig {
    /// 100 × 361 (1° in λ), the standard branch, no margin.
    fn default() -> Self {
        MapConfig {
            n_s: 100,
            n_lambda: 361,
            branch: Branch::STANDARD,
            margin_rad: 0.0,
        }
    }
}

/// μ(s, λ) along a path with the admissible sets.
#[derive(Clone, Debug)]
pub struct PathMap {
    /// The grid configuration.
    pub config: MapConfig,
    /// s_i.
    pub s: Vec<f64>,
    /// λ_k \[rad\].
    pub lambda_rad: Vec<f64>,
    /// p(s_i).
    pub params: Vec<TaskParams>,
    /// μ, row-major `mu[i * n_lambda + k]`, NaN where p(s_i) is unreachable
    /// or beyond the q4 limit (joint limits otherwise ignored).
    pub mu: Vec<f64>,
    /// λ_k admissible at s_i (all joint limits on the branch).
    pub admissible: Vec<bool>,
    /// The admissible set at s_i; `None` if p(s_i) has no elbow triangle or
    /// violates the q4 limit.
    pub sets: Vec<Option<AdmissibleSet>>,
    /// Wall time of [`compute_map`]'s arithmetic (no drawing).
    pub compute_time: Duration,
}

impl PathMap {
    /// μ at (i, k).
    pub fn mu_at(&self, i: usize, k: usize) -> f64 {
        self.mu[i * self.config.n_lambda + k]
    }
    /// Largest finite admissible μ of the map (0 if none).
    pub fn mu_max(&self) -> f64 {
        self.mu
            .iter()
            .copied()
            .filter(|m| m.is_finite())
            .fold(0.0, f64::max)
    }
}

/// Computes the map for the path through `waypoints`. Timed (only this
/// arithmetic, single-threaded): `compute_time`. Errors if the grid is
/// degenerate or there are no waypoints.
pub fn compute_map(
    robot: &RobotModel,
    waypoints: &[TaskParams],
    cfg: MapConfig,
) -> Result<PathMap, String> {
    if waypoints.is_empty() {
        return Err("no poses".into());
    }
    if cfg.n_s < 2 || cfg.n_lambda < 3 || cfg.n_s * cfg.n_lambda > 50_000_000 {
        return Err(format!(
            "map size {} × {} must be at least 2 × 3 (and reasonable)",
            cfg.n_s, cfg.n_lambda
        ));
    }
    let (ns, nl) = (cfg.n_s, cfg.n_lambda);
    let s: Vec<f64> = (0..ns).map(|i| i as f64 / (ns - 1) as f64).collect();
    let lambda_rad: Vec<f64> = (0..nl)
        .map(|k| -PI + 2.0 * PI * k as f64 / (nl - 1) as f64)
        .collect();
    let mut mu = vec![f64::NAN; ns * nl];
    let mut admissible = vec![false; ns * nl];
    let mut sets = Vec::with_capacity(ns);
    let mut params = Vec::with_capacity(ns);
    let t0 = Instant::now();
    let cos: Vec<f64> = lambda_rad.iter().map(|l| l.cos()).collect();
    let sin: Vec<f64> = lambda_rad.iter().map(|l| l.sin()).collect();
    for i in 0..ns {
        let p = interpolate(waypoints, s[i]);
        params.push(p);
        let row = &mut mu[i * nl..(i + 1) * nl];
        let set = match NullSpaceCoeffs::new(robot, &p) {
            Ok(c) => {
                c.mu_slice(&cos, &sin, row);
                for m in row.iter_mut() {
                    *m = m.sqrt();
                }
                admissible_set(robot, &p, cfg.branch, cfg.margin_rad).ok()
            }
            Err(_) => None,
        };
        if let Some(set) = &set {
            let arow = &mut admissible[i * nl..(i + 1) * nl];
            for (a, &l) in arow.iter_mut().zip(&lambda_rad) {
                *a = set.containing(l).is_some();
            }
        }
        sets.push(set);
    }
    let compute_time = t0.elapsed();
    Ok(PathMap {
        config: cfg,
        s,
        lambda_rad,
        params,
        mu,
        admissible,
        sets,
        compute_time,
    })
}

/// One joint-limit boundary λ(s, q_j = ±q_j^max): a polyline of (s, λ \[rad\]).
#[derive(Clone, Debug, Serialize)]
pub struct LimitCurve {
    /// Joint number 1..=7.
    pub joint: u8,
    /// Which limit.
    #[serde(serialize_with = "ser_side")]
    pub side: LimitSide,
    /// (s, λ \[rad\]) points, increasing s, λ in [−π, π).
    pub points: Vec<(f64, f64)>,
}

fn ser_side<S: serde::Serializer>(s: &LimitSide, ser: S) -> Result<S::Ok, S::Error> {
    ser.serialize_str(if *s == LimitSide::Upper { "+" } else { "-" })
}

/// Largest jump of λ \[rad\] between neighbouring s samples still taken to be
/// the same boundary.
const CURVE_JOIN_RAD: f64 = 0.25;

/// The boundaries of the admissible region, from the interval ends of the
/// admissible sets along the map, joined across s by joint, side and
/// proximity (a curve breaks where it crosses ±π or jumps).
pub fn limit_curves(map: &PathMap) -> Vec<LimitCurve> {
    let mut curves: Vec<(LimitCurve, usize)> = Vec::new(); // with last s index
    for (i, set) in map.sets.iter().enumerate() {
        let Some(set) = set else { continue };
        let mut ends: Vec<(JointBound, f64)> = Vec::new();
        for iv in set.intervals() {
            if let Some(b) = iv.lo_bound {
                ends.push((b, wrap_angle(iv.lo_rad)));
            }
            if let Some(b) = iv.hi_bound {
                ends.push((b, wrap_angle(iv.hi_rad)));
            }
        }
        for (b, l) in ends {
            let l = if l >= PI { l - 2.0 * PI } else { l };
            let open = curves.iter_mut().find(|(c, last)| {
                *last + 1 == i
                    && c.joint == b.joint
                    && c.side == b.side
                    && c.points
                        .last()
                        .is_some_and(|&(_, pl)| (pl - l).abs() < CURVE_JOIN_RAD)
            });
            match open {
                Some((c, last)) => {
                    c.points.push((map.s[i], l));
                    *last = i;
                }
                None => curves.push((
                    LimitCurve {
                        joint: b.joint,
                        side: b.side,
                        points: vec![(map.s[i], l)],
                    },
                    i,
                )),
            }
        }
    }
    curves.into_iter().map(|(c, _)| c).collect()
}

/// How a tracked arm-angle path ended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PathEnd {
    /// Reached s = 1.
    Completed,
    /// Stopped at a joint limit at `s` (joint number, "+"/"-").
    JointLimit {
        /// Where.
        s: f64,
        /// Which joint.
        joint: u8,
        /// Upper limit?
        upper: bool,
    },
    /// No admissible arm angle near the previous one at `s` (or the pose is
    /// unreachable).
    NoAdmissible {
        /// Where.
        s: f64,
    },
}

/// An arm-angle path through the map.
#[derive(Clone, Debug, Serialize)]
pub struct TrackedPath {
    /// Which rule.
    pub rule: &'static str,
    /// (s, λ \[rad\], μ) per s sample reached.
    pub points: Vec<(f64, f64, f64)>,
    /// How it ended.
    pub end: PathEnd,
    /// Deliberate peak switches (hysteresis rule only).
    pub switches: u64,
    /// Mean μ over the points reached.
    pub mean_mu: f64,
}

fn finish(
    rule: &'static str,
    points: Vec<(f64, f64, f64)>,
    end: PathEnd,
    switches: u64,
) -> TrackedPath {
    let mean_mu = if points.is_empty() {
        0.0
    } else {
        points.iter().map(|p| p.2).sum::<f64>() / points.len() as f64
    };
    TrackedPath {
        rule,
        points,
        end,
        switches,
        mean_mu,
    }
}

/// Hill-climbs μ from λ0 inside [lo, hi] (step halving, hard cap). Returns
/// the λ reached and which end it stopped against, if any (−1 lo, +1 hi).
fn climb(c: &NullSpaceCoeffs, lo: f64, hi: f64, l0: f64) -> (f64, i8) {
    let mut l = l0.clamp(lo, hi);
    let mut m = c.mu_at(l);
    let mut h = 0.5f64.to_radians();
    for _ in 0..20_000 {
        if h < 1e-7 {
            break;
        }
        let up = (l + h).min(hi);
        let dn = (l - h).max(lo);
        let (mu_up, mu_dn) = (c.mu_at(up), c.mu_at(dn));
        if mu_up > m && mu_up >= mu_dn {
            l = up;
            m = mu_up;
        } else if mu_dn > m {
            l = dn;
            m = mu_dn;
        } else {
            h *= 0.5;
        }
    }
    let eps = 1e-6;
    let end = if l >= hi - eps && c.mu_at(hi - 1e-4) < m {
        1
    } else if l <= lo + eps && c.mu_at(lo + 1e-4) < m {
        -1
    } else {
        0
    };
    (l, end)
}

/// The global peak of the pose at s_0 (1° sweep), or None.
fn start_peak(robot: &RobotModel, map: &PathMap, i: usize) -> Option<(NullSpaceCoeffs, f64, f64)> {
    let set = map.sets.get(i)?.as_ref()?;
    let c = NullSpaceCoeffs::new(robot, map.params.get(i)?).ok()?;
    let mut res = Box::<SweepResult>::default();
    sweep(&c, set, &SweepGrid::one_degree(), &mut res);
    let g = res.global_peak()?;
    Some((c, g.lambda_rad, g.mu))
}

/// The path chosen by local optimization (Figure 11's blue line): start at
/// the best peak of p(0), then at every s hill-climb μ from the previous λ
/// inside the admissible interval that holds it; stop where the climb runs
/// into a joint limit (the paper stops its line there) or λ leaves the
/// admissible set.
pub fn local_optimization_path(robot: &RobotModel, map: &PathMap) -> TrackedPath {
    let rule = "local optimization";
    let Some((_, mut lam, mu0)) = start_peak(robot, map, 0) else {
        return finish(rule, vec![], PathEnd::NoAdmissible { s: 0.0 }, 0);
    };
    let mut pts = vec![(0.0, wrap_angle(lam), mu0)];
    for i in 1..map.s.len() {
        let s = map.s[i];
        let (Some(set), Ok(c)) = (&map.sets[i], NullSpaceCoeffs::new(robot, &map.params[i])) else {
            return finish(rule, pts, PathEnd::NoAdmissible { s }, 0);
        };
        let Some(ii) = set.containing(lam) else {
            // The limit swept over the elbow: report the nearest bound.
            let end = set
                .nearest(lam)
                .and_then(|(ii, l)| {
                    let iv = set.intervals()[ii];
                    let b = if (l - iv.lo_rad).abs() < (l - iv.hi_rad).abs() {
                        iv.lo_bound
                    } else {
                        iv.hi_bound
                    };
                    b.map(|b| PathEnd::JointLimit {
                        s,
                        joint: b.joint,
                        upper: b.side == LimitSide::Upper,
                    })
                })
                .unwrap_or(PathEnd::NoAdmissible { s });
            return finish(rule, pts, end, 0);
        };
        let iv = set.intervals()[ii];
        let l0 = iv.unwrap_into(lam).unwrap_or(lam);
        let (l, end) = climb(&c, iv.lo_rad, iv.hi_rad, l0);
        lam = l;
        pts.push((s, wrap_angle(l), c.mu_at(l)));
        let bound = match end {
            1 => iv.hi_bound,
            -1 => iv.lo_bound,
            _ => None,
        };
        if let Some(b) = bound {
            return finish(
                rule,
                pts,
                PathEnd::JointLimit {
                    s,
                    joint: b.joint,
                    upper: b.side == LimitSide::Upper,
                },
                0,
            );
        }
    }
    finish(rule, pts, PathEnd::Completed, 0)
}

/// The path chosen by global peak selection with hysteresis: at every s the
/// peaks of the admissible interval that holds the current λ (1° sweep,
/// refined) are the candidates; [`PeakSelector`] keeps the tracked peak and
/// switches only when another is ≥ (1 + h)·better for `dwell_samples`
/// consecutive samples. Where a limit pushes λ out of its interval, λ follows
/// to the nearest admissible value if within 5°, else the path stops. The
/// samples are far apart, so the tracked peak is the nearest one, however far
/// it moved.
pub fn hysteresis_path(
    robot: &RobotModel,
    map: &PathMap,
    hysteresis_ratio: f64,
    dwell_samples: usize,
) -> TrackedPath {
    let rule = "global with hysteresis";
    let grid = SweepGrid::one_degree();
    let mut res = Box::<SweepResult>::default();
    let mut sel = PeakSelector::with_match_max_rad(core::f64::consts::PI);
    let mut lam: Option<f64> = None;
    let mut pts = Vec::with_capacity(map.s.len());
    let mut cands: Vec<Candidate> = Vec::with_capacity(crate::kinematics::MAX_PEAKS);
    for i in 0..map.s.len() {
        let s = map.s[i];
        let (Some(set), Ok(c)) = (&map.sets[i], NullSpaceCoeffs::new(robot, &map.params[i])) else {
            return finish(rule, pts, PathEnd::NoAdmissible { s }, sel.switches());
        };
        sweep(&c, set, &grid, &mut res);
        cands.clear();
        match lam {
            None => cands.extend(res.peaks().iter().map(|p| Candidate {
                lambda_rad: p.lambda_rad,
                mu: p.mu,
            })),
            Some(l) => {
                let ii = match set.containing(l) {
                    Some(ii) => ii,
                    None => match set.nearest(l) {
                        Some((ii, ln)) if wrap_angle(ln - l).abs() < 5f64.to_radians() => ii,
                        _ => return finish(rule, pts, PathEnd::NoAdmissible { s }, sel.switches()),
                    },
                };
                cands.extend(
                    res.peaks()
                        .iter()
                        .filter(|p| p.interval as usize == ii)
                        .map(|p| Candidate {
                            lambda_rad: p.lambda_rad,
                            mu: p.mu,
                        }),
                );
            }
        }
        let Some(d) = sel.update(&cands, i as i64, hysteresis_ratio, dwell_samples as i64) else {
            return finish(rule, pts, PathEnd::NoAdmissible { s }, sel.switches());
        };
        lam = Some(d.goal.lambda_rad);
        pts.push((s, wrap_angle(d.goal.lambda_rad), d.goal.mu));
    }
    finish(rule, pts, PathEnd::Completed, sel.switches())
}

/// The planned arm-angle path ([`crate::control::plan`]) through the poses
/// p(s_i) of `params` at the path parameters `s`, the path taking
/// `duration_s` \[s\] at a uniform pace, from any admissible start: the
/// dynamic program over the 1° grid under the joints' velocity limits.
/// Returns the path as [`TrackedPath`] (rule "planned") with the plan's
/// summary. Allocates its planner (offline use).
pub fn planned_path(
    robot: &RobotModel,
    s: &[f64],
    params: &[TaskParams],
    duration_s: f64,
    plan: crate::control::plan::PlanParams,
) -> Result<(TrackedPath, crate::control::plan::PlanSummary), String> {
    use crate::control::plan::{BlockCause, PlanEnd, Planner, Start};
    let n = params.len().min(s.len());
    if n == 0 {
        return Err("no poses".into());
    }
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(format!(
            "the path's duration must be > 0 s, got {duration_s}"
        ));
    }
    let grid = SweepGrid::one_degree();
    let mut pl = Planner::new(robot, &grid, n, plan).map_err(|e| e.to_string())?;
    let dt = duration_s / (n.max(2) - 1) as f64;
    for (k, (p, &sk)) in params.iter().zip(s).enumerate() {
        pl.set_sample(robot, k, p, sk, dt);
    }
    let sum = pl.plan(0, n, Start::Free).map_err(|e| e.to_string())?;
    let points: Vec<(f64, f64, f64)> = pl
        .s()
        .iter()
        .zip(pl.lambda_rad())
        .zip(pl.mu())
        .map(|((&s, &l), &m)| (s, l, m))
        .collect();
    let end = match sum.end {
        PlanEnd::Completed => PathEnd::Completed,
        PlanEnd::Blocked { s, cause, .. } => match cause {
            BlockCause::JointLimit(b) => PathEnd::JointLimit {
                s,
                joint: b.joint,
                upper: b.side == LimitSide::Upper,
            },
            BlockCause::Unreachable(_) | BlockCause::Unlabelled => PathEnd::NoAdmissible { s },
        },
    };
    Ok((finish("planned", points, end, 0), sum))
}
