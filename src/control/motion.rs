//! Motion along the path and in the null space as one small linear problem
//! per cycle (the step problem of [`super::follow::PathFollower`]).
//!
//! The command is q = IK(x(s), λ) on the locked branch, so the tool is on
//! the path by construction; the only freedoms are the step Δs along the
//! path and the step Δλ of the arm angle. To first order
//!
//! ```text
//! q_next − q_cmd = e + a·Δs + b·Δλ,   a = ∂q/∂s (elbow held still), b = ∂q/∂λ
//! ```
//!
//! (e: the offset of the command from the path's configuration, zero while
//! tracking). Every joint's limits on the next step are an interval on the
//! left side: its velocity limit, its acceleration limit (against the last
//! step), and its position limit with a braking reserve (the joint can still
//! stop before q_max − margin at a share of its acceleration). So each joint
//! is a band between two parallel lines in the (Δs, Δλ) plane, and the
//! feasible steps are a convex polygon ([`StepProblem`]). Its largest Δs up
//! to the wanted one is the time scaling (slower along the path, never off
//! it); among the steps with that Δs the one closest to the wanted Δλ moves
//! the elbow toward its goal. Solved exactly by a 2-variable LP
//! ([`maximize`]) and a 1-D clamp. No alloc, no panics.

/// Most constraints of one LP (7 joint bands = 14 half-planes, plus bounds).
pub const MAX_HALF_PLANES: usize = 24;

/// A half-plane `a·x + b·y ≤ c`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct HalfPlane {
    /// Coefficient of x.
    pub a: f64,
    /// Coefficient of y.
    pub b: f64,
    /// Right side.
    pub c: f64,
}

/// Relative slack of the feasibility tests (the LP's own rounding).
const EPS: f64 = 1e-12;

/// Maximizes `cx·x + cy·y` over the half-planes and the box
/// `x ∈ [x_lo, x_hi]`, `y ∈ [y_lo, y_hi]` (incremental 2-D LP: each violated
/// constraint moves the optimum onto its line, where a 1-D LP over the
/// earlier ones finds it; O(n²), n ≤ [`MAX_HALF_PLANES`]). Ties go to the
/// smaller |y| first, then to larger x. `None` when infeasible. No alloc.
pub fn maximize(
    cx: f64,
    cy: f64,
    planes: &[HalfPlane],
    x_box: (f64, f64),
    y_box: (f64, f64),
) -> Option<(f64, f64)> {
    let (x_lo, x_hi) = x_box;
    let (y_lo, y_hi) = y_box;
    if !(x_lo <= x_hi && y_lo <= y_hi) {
        return None;
    }
    let pick = |c: f64, lo: f64, hi: f64, pref: f64| {
        if c > 0.0 {
            hi
        } else if c < 0.0 {
            lo
        } else {
            pref.clamp(lo, hi)
        }
    };
    let mut x = pick(cx, x_lo, x_hi, x_hi);
    let mut y = pick(cy, y_lo, y_hi, 0.0);
    for (k, h) in planes.iter().enumerate() {
        let scale = h.a.abs().max(h.b.abs()).max(1e-300);
        if h.a * x + h.b * y <= h.c + EPS * scale.max(h.c.abs()) {
            continue;
        }
        // On the line a·x + b·y = c: point p0 + t·d with d ⟂ (a, b).
        let n2 = h.a * h.a + h.b * h.b;
        if !(n2 > 0.0) || !n2.is_finite() {
            return None; // 0 ≤ c violated: infeasible
        }
        let (px, py) = (h.a * h.c / n2, h.b * h.c / n2);
        let (dx, dy) = (-h.b, h.a);
        let (mut t_lo, mut t_hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut clip = |ga: f64, gc: f64| -> bool {
            // ga·t ≤ gc
            if ga.abs() <= 1e-300 {
                return gc >= -EPS;
            }
            let t = gc / ga;
            if ga > 0.0 {
                t_hi = t_hi.min(t);
            } else {
                t_lo = t_lo.max(t);
            }
            true
        };
        let mut ok = clip(dx, x_hi - px)
            && clip(-dx, px - x_lo)
            && clip(dy, y_hi - py)
            && clip(-dy, py - y_lo);
        for g in planes.iter().take(k) {
            if !ok {
                break;
            }
            let s = g.a.abs().max(g.b.abs()).max(g.c.abs()).max(1e-300);
            ok = clip(g.a * dx + g.b * dy, g.c - g.a * px - g.b * py + EPS * s);
        }
        if !ok || t_lo > t_hi + EPS * (t_lo.abs().max(t_hi.abs()).max(1.0)) {
            return None;
        }
        let t_hi2 = t_hi.max(t_lo);
        let cd = cx * dx + cy * dy;
        let t = if cd > 0.0 {
            t_hi2
        } else if cd < 0.0 {
            t_lo
        } else {
            // tie: the point of the segment with the smallest |y|
            if dy.abs() > 0.0 {
                (-py / dy).clamp(t_lo, t_hi2)
            } else if dx > 0.0 {
                t_hi2
            } else {
                t_lo
            }
        };
        if !t.is_finite() {
            return None;
        }
        x = px + t * dx;
        y = py + t * dy;
    }
    (x.is_finite() && y.is_finite()).then_some((x, y))
}

/// One joint's linearized step: `lo ≤ a·Δs + b·Δλ ≤ hi` \[rad\].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct JointBand {
    /// ∂q/∂s \[rad/m\].
    pub a: f64,
    /// ∂q/∂λ \[1\].
    pub b: f64,
    /// Lowest allowed step \[rad\].
    pub lo: f64,
    /// Highest allowed step \[rad\].
    pub hi: f64,
}

/// Which limit shaped a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LimitKind {
    /// The joint's position limit less the margin (with its braking reserve).
    Position,
    /// The joint's velocity limit.
    Velocity,
    /// The joint's acceleration limit.
    Acceleration,
}

/// The limits of one joint for the next step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointStepLimits {
    /// Position range q_lo ≤ q ≤ q_hi \[rad\] (the limits less the margin,
    /// and for the joints whose sign sets the branch, its singular edge).
    pub q_lo_rad: f64,
    /// See `q_lo_rad`.
    pub q_hi_rad: f64,
    /// Velocity limit \[rad/s\].
    pub v_max_rad_s: f64,
    /// Acceleration limit [rad/s²].
    pub a_max_rad_s2: f64,
    /// The deceleration [rad/s²] this joint can get without taking any
    /// other joint past its acceleration limit (≤ `a_max_rad_s2`; see
    /// [`braking_capability`]): its braking reserve assumes a share of it.
    pub braking_rad_s2: f64,
}

/// How fast joint `i`'s step can shrink [rad/s²] when the step problem
/// brakes it by moving only along the path or only in λ, the other joints
/// following in proportion (`a`, `b`: the bands' ∂q/∂s and ∂q/∂λ): the
/// better of the two, each limited by the joint whose acceleration limit it
/// reaches first; braking along the path counts only for the share
/// `path_share` of the joint's motion that comes from the path (slowing the
/// path cannot brake what λ drives). No alloc.
pub fn braking_capability(
    i: usize,
    a: &[f64; 7],
    b: &[f64; 7],
    a_max: &[f64; 7],
    path_share: f64,
) -> f64 {
    let along = |g: &[f64; 7]| -> f64 {
        let gi = g.get(i).copied().unwrap_or(0.0).abs();
        if gi <= 1e-12 {
            return 0.0;
        }
        let mut cap = f64::INFINITY;
        for (gj, aj) in g.iter().zip(a_max) {
            if gj.abs() > 1e-12 {
                cap = cap.min(aj * gi / gj.abs());
            }
        }
        cap
    };
    let own = a_max.get(i).copied().unwrap_or(0.0);
    (path_share.clamp(0.0, 1.0) * along(a))
        .max(along(b))
        .min(own)
        .max(0.05 * own)
}

/// Shares of the limits the plan may use: the rest absorbs the
/// linearization's second-order error and the braking reserve's
/// discretization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LimitShares {
    /// Of the velocity limits.
    pub velocity: f64,
    /// Of the acceleration limits, per step.
    pub acceleration: f64,
    /// Of the acceleration limits, for the braking reserve before a
    /// position limit (lower than `acceleration`, so a joint on its braking
    /// curve can follow it).
    pub braking: f64,
}

impl Default for LimitShares {
    fn default() -> Self {
        LimitShares {
            velocity: 0.97,
            acceleration: 0.9,
            braking: 0.45,
        }
    }
}

/// The interval \[rad\] that joint i's next step may take, with the kind of
/// limit that sets each end: position `q` \[rad\], last step `d_prev`
/// \[rad\], acceleration relaxed by `accel_factor` (1: the planned share).
pub fn step_interval(
    lim: &JointStepLimits,
    shares: &LimitShares,
    q: f64,
    d_prev: f64,
    dt_s: f64,
    accel_factor: f64,
) -> ((f64, LimitKind), (f64, LimitKind)) {
    let v = shares.velocity * lim.v_max_rad_s * dt_s;
    let a = shares.acceleration * lim.a_max_rad_s2 * dt_s * dt_s * accel_factor;
    let brake = shares.braking * lim.braking_rad_s2.min(lim.a_max_rad_s2);
    // distance to the box; a start outside it may not move farther out
    let up = (lim.q_hi_rad - q).max(0.0);
    let down = (q - lim.q_lo_rad).max(0.0);
    let reserve = |dist: f64| dist.min(dt_s * (2.0 * brake * dist).sqrt());
    let mut hi = (v, LimitKind::Velocity);
    let mut lo = (-v, LimitKind::Velocity);
    let tighter_hi = |cur: (f64, LimitKind), val: f64, k: LimitKind| {
        if val < cur.0 {
            (val, k)
        } else {
            cur
        }
    };
    let tighter_lo = |cur: (f64, LimitKind), val: f64, k: LimitKind| {
        if val > cur.0 {
            (val, k)
        } else {
            cur
        }
    };
    if accel_factor.is_finite() {
        hi = tighter_hi(hi, d_prev + a, LimitKind::Acceleration);
        lo = tighter_lo(lo, d_prev - a, LimitKind::Acceleration);
    }
    hi = tighter_hi(hi, reserve(up), LimitKind::Position);
    lo = tighter_lo(lo, -reserve(down), LimitKind::Position);
    (lo, hi)
}

/// The step problem of one cycle: the joints' bands and the bounds on Δs.
#[derive(Clone, Copy, Debug)]
pub struct StepProblem {
    /// Per joint.
    pub bands: [JointBand; 7],
    /// Δs ∈ [0, ds_max] \[m\] (ds_max: the path left, and the speed caps).
    pub ds_max_m: f64,
    /// Δλ ∈ this interval \[rad\].
    pub dlambda_rad: (f64, f64),
}

/// The chosen step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// Along the path \[m\].
    pub ds_m: f64,
    /// Of the arm angle \[rad\].
    pub dlambda_rad: f64,
}

impl StepProblem {
    fn planes(&self, out: &mut [HalfPlane; MAX_HALF_PLANES]) -> usize {
        let mut n = 0;
        for b in &self.bands {
            if let Some(h) = out.get_mut(n) {
                *h = HalfPlane {
                    a: b.a,
                    b: b.b,
                    c: b.hi,
                };
            }
            if let Some(h) = out.get_mut(n + 1) {
                *h = HalfPlane {
                    a: -b.a,
                    b: -b.b,
                    c: -b.lo,
                };
            }
            n += 2;
        }
        n.min(MAX_HALF_PLANES)
    }

    /// The step: the largest Δs ≤ `ds_want` that some Δλ allows (or the
    /// smallest allowed one, if that is larger), and with it the Δλ closest
    /// to `dlambda_want + kappa·Δs` (`kappa` \[rad/m\]: the λ motion that
    /// goes with progress along the path). `None` when no step fits (the
    /// acceleration bands then need relaxing). No alloc.
    pub fn solve(&self, ds_want_m: f64, dlambda_want_rad: f64, kappa: f64) -> Option<Step> {
        let mut planes = [HalfPlane::default(); MAX_HALF_PLANES];
        let n = self.planes(&mut planes);
        let planes = planes.get(..n).unwrap_or(&[]);
        let xb = (0.0, self.ds_max_m.max(0.0));
        let yb = self.dlambda_rad;
        let (x_hi, y_at_hi) = maximize(1.0, 0.0, planes, xb, yb)?;
        let x = if x_hi <= ds_want_m {
            x_hi
        } else {
            let (x_lo, _) = maximize(-1.0, 0.0, planes, xb, yb)?;
            ds_want_m.max(x_lo).min(x_hi)
        };
        // Δλ's interval at this Δs
        let (mut lo, mut hi) = yb;
        for b in &self.bands {
            let (l, h) = (b.lo - b.a * x, b.hi - b.a * x);
            if b.b.abs() > 1e-12 {
                let (l, h) = if b.b > 0.0 {
                    (l / b.b, h / b.b)
                } else {
                    (h / b.b, l / b.b)
                };
                lo = lo.max(l);
                hi = hi.min(h);
            }
        }
        let y_want = dlambda_want_rad + kappa * x;
        let y = if lo <= hi {
            y_want.clamp(lo, hi)
        } else if x == x_hi {
            y_at_hi
        } else {
            // rounding at a vertex: take the LP's own point for this Δs
            let fixed = [
                HalfPlane {
                    a: 1.0,
                    b: 0.0,
                    c: x,
                },
                HalfPlane {
                    a: -1.0,
                    b: 0.0,
                    c: -x,
                },
            ];
            let mut all = [HalfPlane::default(); MAX_HALF_PLANES];
            let m = (n + 2).min(MAX_HALF_PLANES);
            for (k, h) in all.iter_mut().enumerate().take(m) {
                *h = if k < 2 {
                    fixed.get(k).copied().unwrap_or_default()
                } else {
                    planes.get(k - 2).copied().unwrap_or_default()
                };
            }
            maximize(0.0, 0.0, all.get(..m).unwrap_or(&[]), xb, yb).map_or(y_at_hi, |p| p.1)
        };
        Some(Step {
            ds_m: x,
            dlambda_rad: y,
        })
    }

    /// The joint whose band is tightest against a step of `ds_m` further
    /// along the path (at Δλ free): the joint that limits progress, if any
    /// band is active at `step`. No alloc.
    pub fn binding_joint(&self, step: &Step) -> Option<usize> {
        let mut best: Option<(usize, f64)> = None;
        for (i, b) in self.bands.iter().enumerate() {
            let d = b.a * step.ds_m + b.b * step.dlambda_rad;
            let span = (b.hi - b.lo).abs().max(1e-15);
            let slack = (b.hi - d).min(d - b.lo) / span;
            if slack < 1e-6 && b.a.abs() > 1e-9 && best.is_none_or(|(_, s)| slack < s) {
                best = Some((i, slack));
            }
        }
        best.map(|(i, _)| i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn feasible(p: &[HalfPlane], x: f64, y: f64) -> bool {
        p.iter().all(|h| h.a * x + h.b * y <= h.c + 1e-9)
    }

    /// The LP against brute force: the best of all vertices (pairwise
    /// intersections of the lines and the box edges) that are feasible.
    #[test]
    fn lp_matches_brute_force() {
        let mut r = ChaCha8Rng::seed_from_u64(5);
        let mut solved = 0;
        for _ in 0..20_000 {
            let n = r.gen_range(0..14);
            let mut p = [HalfPlane::default(); MAX_HALF_PLANES];
            for h in p.iter_mut().take(n) {
                let ang: f64 = r.gen_range(0.0..core::f64::consts::TAU);
                *h = HalfPlane {
                    a: ang.cos(),
                    b: ang.sin(),
                    c: r.gen_range(-0.3..1.0),
                };
            }
            let p = &p[..n];
            let (cx, cy) = (r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0));
            let res = maximize(cx, cy, p, (-1.0, 1.0), (-1.0, 1.0));
            let mut lines: Vec<HalfPlane> = p.to_vec();
            for (a, b, c) in [
                (1.0, 0.0, 1.0),
                (-1.0, 0.0, 1.0),
                (0.0, 1.0, 1.0),
                (0.0, -1.0, 1.0),
            ] {
                lines.push(HalfPlane { a, b, c });
            }
            let mut best = f64::NEG_INFINITY;
            for i in 0..lines.len() {
                for j in i + 1..lines.len() {
                    let (g, h) = (lines[i], lines[j]);
                    let det = g.a * h.b - g.b * h.a;
                    if det.abs() < 1e-12 {
                        continue;
                    }
                    let x = (g.c * h.b - g.b * h.c) / det;
                    let y = (g.a * h.c - g.c * h.a) / det;
                    if lines.iter().all(|l| l.a * x + l.b * y <= l.c + 1e-9) {
                        best = best.max(cx * x + cy * y);
                    }
                }
            }
            match res {
                Some((x, y)) => {
                    assert!(feasible(p, x, y) && x.abs() <= 1.0 + 1e-9 && y.abs() <= 1.0 + 1e-9);
                    assert!((cx * x + cy * y - best).abs() < 1e-7, "not optimal");
                    solved += 1;
                }
                None => assert!(best == f64::NEG_INFINITY, "feasible vertex missed"),
            }
        }
        assert!(solved > 5000, "{solved}");
    }

    #[test]
    fn step_is_time_scaled_when_a_joint_limits_it() {
        let mut bands = [JointBand {
            a: 0.0,
            b: 0.0,
            lo: -1.0,
            hi: 1.0,
        }; 7];
        // joint 0 moves 2 rad per m of path and may step 0.001 rad; λ does
        // not reach it
        bands[0] = JointBand {
            a: 2.0,
            b: 0.0,
            lo: -0.001,
            hi: 0.001,
        };
        // joint 1 couples both
        bands[1] = JointBand {
            a: 1.0,
            b: 1.0,
            lo: -0.0002,
            hi: 0.0002,
        };
        let pr = StepProblem {
            bands,
            ds_max_m: 1.0,
            dlambda_rad: (-0.01, 0.01),
        };
        let st = pr.solve(0.01, 0.0, 0.0).unwrap();
        assert!((st.ds_m - 0.0005).abs() < 1e-9, "{st:?}");
        // λ compensates joint 1: ds + dλ ≤ 0.0002
        assert!(st.ds_m + st.dlambda_rad <= 0.0002 + 1e-9);
        assert_eq!(pr.binding_joint(&st), Some(0));
        // slow enough: the wanted step, and λ as wanted where it fits
        let st = pr.solve(0.0001, 0.00005, 0.0).unwrap();
        assert_eq!(st.ds_m, 0.0001);
        assert!((st.dlambda_rad - 0.00005).abs() < 1e-15);
    }

    #[test]
    fn braking_reserve_stops_before_the_box() {
        let lim = JointStepLimits {
            q_lo_rad: -1.0,
            q_hi_rad: 1.0,
            v_max_rad_s: 2.0,
            a_max_rad_s2: 10.0,
            braking_rad_s2: 10.0,
        };
        let sh = LimitShares::default();
        let dt = 0.001;
        // drive at the joint's highest allowed step until it stops
        let (mut q, mut d) = (0.0, 0.0);
        for _ in 0..5000 {
            let (_, (hi, _)) = step_interval(&lim, &sh, q, d, dt, 1.0);
            let (lo, _) = step_interval(&lim, &sh, q, d, dt, 1.0).0;
            assert!(lo <= hi, "band empty at q = {q}, step {d}");
            d = hi;
            q += d;
            assert!(q <= 1.0 + 1e-12);
        }
        assert!(q > 1.0 - 1e-6, "stopped short: {q}");
        // a start beyond the box may not move out, may move in
        let ((lo, _), (hi, _)) = step_interval(&lim, &sh, 1.1, 0.0, dt, 1.0);
        assert_eq!(hi, 0.0);
        assert!(lo < 0.0);
    }
}
