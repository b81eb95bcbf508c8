//! Refinement of a grid peak below the grid step (eq. 69).

use super::types::{Found, Sample};

/// The maximum of the quartic through five samples `f` at t = −2..=2 (in
/// grid steps) around a grid peak at t = `s` ∈ {−1, 0, 1} (f at s is above
/// its left and not below its right neighbour), searched in [s − 1, s + 1]
/// by one Newton step on the quartic's derivative from the parabola vertex
/// of the three samples around s; NaN if the quartic is not concave there.
/// Its error in λ is O(step⁴), so one μ evaluation at it refines a peak as
/// far as two parabola steps, which need two evaluations in a row.
#[inline(always)]
pub(super) fn quartic_peak(f: [f64; 5], s: i32) -> f64 {
    let [fm2, fm1, f0, f1, f2] = f;
    // 24·p(t) = 24·f0 + c1 t + c2 t² + c3 t³ + c4 t⁴ through t = −2..=2:
    // the Newton step −p′/p″ and the sign of p″ do not change with the
    // scale, so the coefficients keep the factor 24 and need no division.
    let c1 = 2.0 * (fm2 - 8.0 * fm1 + 8.0 * f1 - f2);
    let c2 = -fm2 + 16.0 * fm1 - 30.0 * f0 + 16.0 * f1 - f2;
    let c3 = 2.0 * (-fm2 + 2.0 * fm1 - 2.0 * f1 + f2);
    let c4 = fm2 - 4.0 * fm1 + 6.0 * f0 - 4.0 * f1 + f2;
    let s = s.clamp(-1, 1);
    let k = (s + 2) as usize; // index of the peak sample in f
    let (a, b, c) = (f[k - 1], f[k], f[k + 1]);
    let d2 = a - 2.0 * b + c;
    if d2.is_nan() || d2 >= 0.0 {
        return f64::NAN;
    }
    let (lo, hi) = (s as f64 - 1.0, s as f64 + 1.0);
    let t = (s as f64 + 0.5 * (a - c) / d2).clamp(lo, hi);
    // One Newton step: the quartic's own error (O(step⁴)) dominates after
    // it. Against a golden-section search (the refinement test), one, two
    // and three steps gave the same median errors (6e-16 in μ, 6e-8 rad
    // in λ), and each further step is a division on the peak's path.
    let g = c1 + t * (2.0 * c2 + t * (3.0 * c3 + t * 4.0 * c4));
    let h = 2.0 * c2 + t * (6.0 * c3 + t * 12.0 * c4);
    if h.is_nan() || h >= 0.0 {
        return f64::NAN;
    }
    (t - g / h).clamp(lo, hi)
}

/// Vertex of the parabola through three points (λ ascending), clamped to
/// the outer two.
#[inline(always)]
fn parabola_vertex(a: Sample, b: Sample, c: Sample) -> f64 {
    let (x1, x2, x3) = (a.lambda, b.lambda, c.lambda);
    let (f1, f2, f3) = (a.mu, b.mu, c.mu);
    let num = (x2 - x1).powi(2) * (f2 - f3) - (x2 - x3).powi(2) * (f2 - f1);
    let den = (x2 - x1) * (f2 - f3) - (x2 - x3) * (f2 - f1);
    if den.abs() < 1e-300 || !num.is_finite() {
        return x2;
    }
    (x2 - 0.5 * num / den).clamp(x1, x3)
}

/// One step of successive parabolic interpolation on μ² over a found
/// peak's bracketing triple (a < b < c, μ²(b) ≥ μ²(a), μ²(c)): the λ to
/// evaluate next. A peak that is not refining (an end, or converged: the
/// vertex is b itself) gets b's λ and is left unchanged by
/// [`refine_update`].
#[inline(always)]
pub(super) fn refine_vertex(f: &mut Found) -> f64 {
    let [a, b, c] = f.tri;
    if !f.active {
        return b.lambda;
    }
    let v = parabola_vertex(a, b, c);
    if (v - b.lambda).abs() < 1e-13 {
        f.active = false;
        return b.lambda;
    }
    v
}

/// Takes μ²(v) = `mu_sq` at the vertex v from [`refine_vertex`]: keeps the
/// best point seen and shrinks the bracket around the better of b and v.
#[inline(always)]
pub(super) fn refine_update(f: &mut Found, v: f64, mu_sq: f64) {
    if !f.active {
        return;
    }
    let [mut a, mut b, mut c] = f.tri;
    let s = Sample {
        lambda: v,
        mu: mu_sq,
    };
    if s.mu > f.best.mu {
        f.best = s;
    }
    if v < b.lambda {
        if s.mu >= b.mu {
            c = b;
            b = s;
        } else {
            a = s;
        }
    } else if s.mu >= b.mu {
        a = b;
        b = s;
    } else {
        c = s;
    }
    f.tri = [a, b, c];
}
