//! Bounded derivative-free local optimization and multi-start maximization.
//!
//! Nelder–Mead with a hard iteration cap that reports how it ended (guideline
//! 5: bounded numerics). Used for the best overall configuration (eq. 64) and
//! robot placement (eqs. 66, 68).

use crate::kinematics::{manipulability::mu_from_joints, Joints, RobotModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How a local search ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Termination {
    /// The simplex shrank below the tolerance.
    Converged,
    /// The iteration cap was reached first.
    IterationCap,
}

/// Result of one local maximization.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalMax<const N: usize> {
    /// Arg max.
    pub x: [f64; N],
    /// f(x).
    pub value: f64,
    /// Iterations used.
    pub iterations: usize,
    /// How it ended.
    pub termination: Termination,
}

/// Maximizes `f` from `x0` with initial simplex size `step` by Nelder–Mead,
/// at most `max_iter` iterations, until the spread of f over the simplex is
/// below `tol`. No alloc.
pub fn nelder_mead_max<const N: usize>(
    f: impl Fn(&[f64; N]) -> f64,
    x0: [f64; N],
    step: f64,
    tol: f64,
    max_iter: usize,
) -> LocalMax<N> {
    // Minimize g = −f on a simplex of N+1 points, stored in a fixed array.
    let g = |x: &[f64; N]| {
        let v = -f(x);
        if v.is_finite() {
            v
        } else {
            f64::INFINITY
        }
    };
    let mut pts = [[0.0; N]; 33];
    let mut val = [0.0; 33];
    assert!(N < 33, "at most 32 dimensions");
    pts[0] = x0;
    for i in 0..N {
        let mut p = x0;
        p[i] += step;
        pts[i + 1] = p;
    }
    for i in 0..=N {
        val[i] = g(&pts[i]);
    }
    let mut it = 0;
    let mut termination = Termination::IterationCap;
    while it < max_iter {
        it += 1;
        // order
        let mut idx: [usize; 33] = core::array::from_fn(|i| i);
        idx[..=N].sort_by(|&a, &b| val[a].total_cmp(&val[b]));
        let best = idx[0];
        let worst = idx[N];
        let second = idx[N - 1];
        if (val[worst] - val[best]).abs() < tol {
            termination = Termination::Converged;
            break;
        }
        let mut c = [0.0; N];
        for &i in &idx[..N] {
            for d in 0..N {
                c[d] += pts[i][d] / N as f64;
            }
        }
        let lerp =
            |t: f64| -> [f64; N] { core::array::from_fn(|d| c[d] + t * (pts[worst][d] - c[d])) };
        let xr = lerp(-1.0);
        let fr = g(&xr);
        if fr < val[best] {
            let xe = lerp(-2.0);
            let fe = g(&xe);
            if fe < fr {
                pts[worst] = xe;
                val[worst] = fe;
            } else {
                pts[worst] = xr;
                val[worst] = fr;
            }
        } else if fr < val[second] {
            pts[worst] = xr;
            val[worst] = fr;
        } else {
            let xc = if fr < val[worst] {
                lerp(-0.5)
            } else {
                lerp(0.5)
            };
            let fc = g(&xc);
            if fc < val[worst].min(fr) {
                pts[worst] = xc;
                val[worst] = fc;
            } else {
                let b = pts[best];
                for i in 0..=N {
                    if i != best {
                        for d in 0..N {
                            pts[i][d] = b[d] + 0.5 * (pts[i][d] - b[d]);
                        }
                        val[i] = g(&pts[i]);
                    }
                }
            }
        }
    }
    let mut bi = 0;
    for i in 1..=N {
        if val[i] < val[bi] {
            bi = i;
        }
    }
    LocalMax {
        x: pts[bi],
        value: -val[bi],
        iterations: it,
        termination,
    }
}

/// One optimum of the best overall configuration search (eq. 64).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BestConfiguration {
    /// Joint vector (q1 = q7 = 0; they do not affect μ).
    pub q_rad: Joints,
    /// μ there.
    pub mu: f64,
}

/// max_q μ(q) (eq. 64) by multi-start Nelder–Mead over q2..q6 from `starts`
/// seeded random points; joint limits ignored, as in the paper. Returns every
/// local result, best first.
pub fn best_overall_configuration(
    robot: &RobotModel,
    starts: usize,
    seed: u64,
) -> Vec<BestConfiguration> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let f = |x: &[f64; 5]| {
        mu_from_joints(
            robot,
            &Joints::from([0.0, x[0], x[1], x[2], x[3], x[4], 0.0]),
        )
    };
    let mut out: Vec<BestConfiguration> = (0..starts)
        .map(|_| {
            let x0: [f64; 5] = core::array::from_fn(|_| {
                rng.gen_range(-core::f64::consts::PI..core::f64::consts::PI)
            });
            let r = nelder_mead_max(f, x0, 0.3, 1e-13, 4000);
            let q = Joints::from([0.0, r.x[0], r.x[1], r.x[2], r.x[3], r.x[4], 0.0])
                .map(crate::kinematics::rotation::wrap_angle);
            BestConfiguration {
                q_rad: q,
                mu: r.value,
            }
        })
        .collect();
    out.sort_by(|a, b| b.mu.total_cmp(&a.mu));
    out
}
