//! The sweep over the admissible intervals: μ on the grid, the peaks of
//! each interval, and the global one.

use super::kernels::{for_each_inner_peak, mu2_many};
use super::refine::{quartic_peak, refine_update, refine_vertex};
use super::types::{
    Found, Peak, PeakKind, Sample, SweepGrid, SweepResult, FOUND_CAP, MAX_PEAKS,
    PEAKS_PER_INTERVAL, SPI_STEPS,
};
use crate::kinematics::admissible::{below, AdmissibleSet, ArmAngleInterval, MAX_INTERVALS};
#[cfg(target_arch = "x86_64")]
use crate::kinematics::lanes::{Avx2Fma, Avx512};
use crate::kinematics::lanes::{Isa, Portable};
use crate::kinematics::manipulability::NullSpaceCoeffs;
use core::f64::consts::PI;

/// Sweeps μ over the admissible set on `grid`, writes the profile, finds every
/// local maximum (interior ones refined below the grid step, so the chosen
/// λ* moves continuously with the pose: by one μ evaluation at the maximum
/// of the quartic through five grid samples, or, next to an interval end,
/// by up to four steps of successive parabolic interpolation) and the
/// global maximum. Nothing outside the intervals is evaluated. Runs as
/// AVX-512 or AVX2+FMA code when the CPU has it (detected at run time),
/// else portable code, with the same results bit for bit (see
/// [`NullSpaceCoeffs::mu_slice`] on the cost of the portable code). No alloc.
pub fn sweep(
    coeffs: &NullSpaceCoeffs,
    set: &AdmissibleSet,
    grid: &SweepGrid,
    out: &mut SweepResult,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(isa) = Avx512::detect() {
            // SAFETY: `isa` exists, so detection found AVX-512F, the
            // feature `sweep_avx512` is compiled with.
            return unsafe { sweep_avx512(isa, coeffs, set, grid, out) };
        }
        if let Some(isa) = Avx2Fma::detect() {
            // SAFETY: `isa` exists, so detection found AVX2 and FMA, the
            // features `sweep_avx2` is compiled with.
            return unsafe { sweep_avx2(isa, coeffs, set, grid, out) };
        }
    }
    sweep_isa(Portable, coeffs, set, grid, out)
}

// The whole sweep, not only its μ loop, is compiled per target: the profile
// fill, the peak scan and the endpoint/refinement arithmetic (whose
// rounding to grid indices is a libm call on baseline x86-64) all gain.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) fn sweep_avx512(
    isa: Avx512,
    coeffs: &NullSpaceCoeffs,
    set: &AdmissibleSet,
    grid: &SweepGrid,
    out: &mut SweepResult,
) {
    sweep_isa(isa, coeffs, set, grid, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) fn sweep_avx2(
    isa: Avx2Fma,
    coeffs: &NullSpaceCoeffs,
    set: &AdmissibleSet,
    grid: &SweepGrid,
    out: &mut SweepResult,
) {
    sweep_isa(isa, coeffs, set, grid, out)
}

/// The sweep, calling the μ kernel of instruction set `isa`. Three
/// phases: the μ² of every bounded interval's ends (and midpoint, when no
/// grid point falls inside) in one batch, at the ends' directions from the
/// admissible set (no sine or cosine); per interval the profile and its
/// grid peaks; the refinement of all interior peaks, each round one batch
/// (usually one round). Batching turns a dozen scalar evaluations into a
/// few vector ones.
#[inline(always)]
pub(super) fn sweep_isa<S: Isa>(
    isa: S,
    coeffs: &NullSpaceCoeffs,
    set: &AdmissibleSet,
    grid: &SweepGrid,
    out: &mut SweepResult,
) {
    let n = grid.n;
    out.n_grid = n;
    out.n_peaks = 0;
    out.global = None;
    out.truncated = false;
    out.evaluations = 0;
    let ivs = set.intervals();
    // Phase 1: interval ends (3 slots per interval: lo, hi, midpoint), at
    // the directions the admissible set found them as: no trigonometry.
    let (mut ends_c, mut ends_s) = ([0.0f64; 3 * MAX_INTERVALS], [0.0f64; 3 * MAX_INTERVALS]);
    let mut ranges = [(0usize, 0usize); MAX_INTERVALS];
    for (i, iv) in ivs.iter().enumerate() {
        let (k0, k1) = if iv.is_full_circle() {
            (0, n)
        } else {
            grid_range(iv, grid)
        };
        ranges[i] = (k0, k1);
        let [[c0, s0], [c1, s1]] = iv.ends_cos_sin();
        // The midpoint is sampled only when no grid point falls inside: the
        // arc is then narrower than the step (≤ π/2), so the normalized sum
        // of the end directions is its middle direction, with norm ≥ √2.
        let (cm, sm) = if k1 == k0 {
            let (c, s) = (c0 + c1, s0 + s1);
            let inv = 1.0 / (c * c + s * s).sqrt();
            (c * inv, s * inv)
        } else {
            (c0, s0)
        };
        ends_c[3 * i..3 * i + 3].copy_from_slice(&[c0, c1, cm]);
        ends_s[3 * i..3 * i + 3].copy_from_slice(&[s0, s1, sm]);
    }
    // The grid points outside the ranges are not written (see
    // `mu_sq_at_grid`): filling the gaps with NaN cost a loop per gap,
    // whose variable counts mispredict, or one over the whole grid.
    for (r, &(k0, k1)) in out.ranges.iter_mut().zip(&ranges[..ivs.len()]) {
        // k1 ≤ 2n ≤ 2·MAX_GRID_POINTS < 2^16
        *r = (k0 as u16, k1 as u16);
    }
    out.n_ranges = ivs.len() as u8;
    let m = 3 * ivs.len();
    let mut ends_mu = [0.0f64; 3 * MAX_INTERVALS];
    coeffs.mu_slice_isa(isa, &ends_c[..m], &ends_s[..m], &mut ends_mu[..m]);
    // Phase 2: profiles and grid peaks.
    let mut nf = 0usize;
    for (i, iv) in ivs.iter().enumerate() {
        let e = [ends_mu[3 * i], ends_mu[3 * i + 1], ends_mu[3 * i + 2]];
        scan_interval(isa, coeffs, iv, i as u8, ranges[i], e, grid, out, &mut nf);
    }
    // Phase 3: every interior peak at once, one μ² evaluation each at its
    // quartic maximum; a peak without one (next to an interval end) takes
    // steps of successive parabolic interpolation instead (see
    // `refine_vertex`), further rounds run only while such a peak moves.
    // Each round is a latency-bound chain (sine/cosine, then μ²), so one
    // round instead of two saves a whole chain per pose.
    let sc = &mut out.scratch;
    let mut spi = false;
    for j in 0..nf {
        let f = &mut sc.found[j];
        f.evals += f.active as u8;
        sc.lam[j] = if f.active && f.quartic.is_finite() {
            f.quartic
        } else {
            spi |= f.active;
            refine_vertex(f)
        };
    }
    mu2_many(isa, coeffs, &sc.lam[..nf], &mut sc.mu_sq[..nf]);
    for j in 0..nf {
        let f = &mut sc.found[j];
        if f.active && f.quartic.is_finite() {
            if sc.mu_sq[j] > f.best.mu {
                f.best = Sample {
                    lambda: sc.lam[j],
                    mu: sc.mu_sq[j],
                };
            }
            f.active = false;
        } else {
            refine_update(f, sc.lam[j], sc.mu_sq[j]);
        }
    }
    // More parabola steps while any such peak still moves (at most 4 in all).
    let mut steps = 1;
    while spi && steps < SPI_STEPS {
        for j in 0..nf {
            let f = &mut sc.found[j];
            f.evals += f.active as u8;
            sc.lam[j] = refine_vertex(f);
        }
        mu2_many(isa, coeffs, &sc.lam[..nf], &mut sc.mu_sq[..nf]);
        spi = false;
        for j in 0..nf {
            refine_update(&mut sc.found[j], sc.lam[j], sc.mu_sq[j]);
            spi |= sc.found[j].active;
        }
        steps += 1;
    }
    // The global maximum is tracked as the peaks are appended (the first
    // of the highest, as a scan of `peaks()` finds it): one loop fewer,
    // whose pose-dependent count mispredicts its exit. Only if the list
    // overflowed (peaks replaced, never in practice) is it scanned after.
    let mut best: Option<(usize, f64)> = None;
    for j in 0..nf {
        let f = out.scratch.found[j];
        // An end is never refined: its best is its own sample (tri[1]) and
        // its evals 0, so no branch on the kind (which mispredicts).
        out.evaluations += f.evals as u32;
        let (l, mu2) = (f.best.lambda, f.best.mu);
        let (i, mu) = (out.n_peaks as usize, mu2.sqrt());
        out.push_peak(Peak {
            lambda_rad: if f.wrap {
                crate::kinematics::rotation::wrap_angle(l)
            } else {
                l
            },
            mu,
            interval: f.interval,
            kind: f.kind,
        });
        note_best(&mut best, i, mu);
    }
    if out.truncated {
        best = None;
        for (i, p) in out.peaks().iter().enumerate() {
            note_best(&mut best, i, p.mu);
        }
    }
    out.global = best.map(|b| b.0 as u8);
}

/// Takes peak `i` with `mu` as the best so far if it is the first or
/// higher than the best: over the peaks in order, the first of the highest.
#[inline(always)]
fn note_best(best: &mut Option<(usize, f64)>, i: usize, mu: f64) {
    if best.is_none_or(|b| mu > b.1) {
        *best = Some((i, mu));
    }
}

/// Appends a grid peak to the found list; when full, it replaces the lowest
/// if higher, and the result is marked truncated.
#[inline(always)]
fn note_found(found: &mut [Found; FOUND_CAP], truncated: &mut bool, nf: &mut usize, f: Found) {
    if *nf < FOUND_CAP {
        found[*nf] = f;
        *nf += 1;
        return;
    }
    *truncated = true;
    let mut low = 0;
    for j in 1..FOUND_CAP {
        if found[j].tri[1].mu < found[low].tri[1].mu {
            low = j;
        }
    }
    if f.tri[1].mu > found[low].tri[1].mu {
        found[low] = f;
    }
}

/// Grid indices strictly inside (lo, hi), as an unwrapped range k0..k1
/// (k may exceed n for an arc across +π; use k mod n).
#[inline(always)]
fn grid_range(iv: &ArmAngleInterval, grid: &SweepGrid) -> (usize, usize) {
    let n = grid.n as f64;
    let eps = 1e-12;
    // (a product: positions within 1e-12 of a grid point are decided by
    // the tests below, not by how a/b round)
    let a = (iv.lo_rad + PI) * grid.per_rad;
    let b = (iv.hi_rad + PI) * grid.per_rad;
    let mut k0 = (a + eps).ceil();
    if (k0 - a) * grid.step_rad < eps {
        k0 += 1.0;
    }
    let mut k1 = (b - eps).floor() + 1.0;
    if (b - (k1 - 1.0)) * grid.step_rad < eps {
        k1 -= 1.0;
    }
    let k0 = k0.max(0.0);
    let k1 = k1.min(k0 + n).max(k0);
    (k0 as usize, k1 as usize)
}

/// The profile of one interval on its grid range `(k0, k1)` (from
/// [`grid_range`]) and its grid peaks, appended to the found list; `ends`
/// holds μ² at the interval's lo, hi and midpoint.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scan_interval<S: Isa>(
    isa: S,
    coeffs: &NullSpaceCoeffs,
    iv: &ArmAngleInterval,
    index: u8,
    (k0, k1): (usize, usize),
    ends: [f64; 3],
    grid: &SweepGrid,
    out: &mut SweepResult,
    nf: &mut usize,
) {
    let n = grid.n;
    let full = iv.is_full_circle();
    // μ on the (at most two) contiguous table slices of this interval.
    let mut k = k0;
    while k < k1 {
        let start = below(k, n);
        let len = (k1 - k).min(n - start);
        let (c, s) = (&grid.cos[start..start + len], &grid.sin[start..start + len]);
        coeffs.mu_slice_isa(isa, c, s, &mut out.profile_mu_sq[start..start + len]);
        k += len;
    }
    out.evaluations += (k1 - k0) as u32;
    let step = grid.step_rad;
    if full {
        // Cyclic comparisons on the profile itself: the two ends with their
        // wrapped neighbours, the rest in vector lanes (a scalar loop would
        // take a branch per sample). In increasing i.
        let p = &out.profile_mu_sq[..n];
        let mut hits = [0usize; MAX_PEAKS];
        let mut nh = 0;
        let mut note = |i: usize| {
            if nh < MAX_PEAKS {
                hits[nh] = i;
                nh += 1;
            }
        };
        if p[0] > p[n - 1] && p[0] >= p[1] {
            note(0);
        }
        for_each_inner_peak(isa, p, &mut note);
        if p[n - 1] > p[n - 2] && p[n - 1] >= p[0] {
            note(n - 1);
        }
        for &i in &hits[..nh] {
            let lam = grid.lambda(i);
            let p = &out.profile_mu_sq;
            let at = |d: usize| p[(i + n + d - 2) % n];
            let quartic = if n >= 5 {
                lam + step * quartic_peak([at(0), at(1), at(2), at(3), at(4)], 0)
            } else {
                f64::NAN
            };
            let tri = [
                Sample {
                    lambda: lam - step,
                    mu: p[if i == 0 { n - 1 } else { i - 1 }],
                },
                Sample {
                    lambda: lam,
                    mu: p[i],
                },
                Sample {
                    lambda: lam + step,
                    mu: p[if i + 1 == n { 0 } else { i + 1 }],
                },
            ];
            note_found(
                &mut out.scratch.found,
                &mut out.truncated,
                nf,
                Found {
                    interval: index,
                    kind: PeakKind::Interior,
                    wrap: true,
                    active: true,
                    quartic,
                    evals: 0,
                    tri,
                    best: tri[1],
                },
            );
        }
        return;
    }
    // Bounded arc: samples [lo end, grid points, hi end] (plus the midpoint
    // when no grid point falls inside).
    let inner = k1 - k0;
    let m = if inner == 0 { 3 } else { inner + 2 };
    let lam_at = |i: usize| -> f64 {
        if i == 0 {
            iv.lo_rad
        } else if i == m - 1 {
            iv.hi_rad
        } else if inner == 0 {
            0.5 * (iv.lo_rad + iv.hi_rad)
        } else {
            let kk = k0 + i - 1;
            grid.lambda(below(kk, n)) + if kk >= n { 2.0 * PI } else { 0.0 }
        }
    };
    // Sample indices and kinds of the peaks; few, so a small local array.
    let mut hits = [(0usize, PeakKind::Interior); PEAKS_PER_INTERVAL];
    let mut nh = 0;
    let [mu_lo, mu_hi, mu_mid] = ends;
    if inner == 0 {
        out.evaluations += 3;
    } else {
        out.evaluations += 2;
        if k1 > n {
            // the inner samples, contiguous: copied when the arc wraps past +π
            let first = n - k0;
            out.scratch.samples[..first].copy_from_slice(&out.profile_mu_sq[k0..n]);
            out.scratch.samples[first..inner].copy_from_slice(&out.profile_mu_sq[..k1 - n]);
        }
    }
    let mid = [mu_mid];
    // disjoint borrows: the samples read, the found list written
    let (found, truncated) = (&mut out.scratch.found, &mut out.truncated);
    let inner_vals: &[f64] = if inner == 0 {
        &mid
    } else if k1 <= n {
        &out.profile_mu_sq[k0..k1]
    } else {
        &out.scratch.samples[..inner]
    };
    let mi = inner_vals.len();
    // sample i of [lo, inner.., hi]
    let v = |i: usize| -> f64 {
        if i == 0 {
            mu_lo
        } else if i == m - 1 {
            mu_hi
        } else {
            inner_vals[i - 1]
        }
    };
    let mut note = |i: usize, kind: PeakKind| {
        if nh < PEAKS_PER_INTERVAL {
            hits[nh] = (i, kind);
            nh += 1;
        }
    };
    if mu_lo >= inner_vals[0] {
        note(0, PeakKind::AtLowerEnd);
    }
    if inner_vals[0] > mu_lo && inner_vals[0] >= v(2) {
        note(1, PeakKind::Interior);
    }
    // Interior samples j = 1..mi−1: vector compares, peaks as mask bits.
    for_each_inner_peak(isa, inner_vals, |j| note(j + 1, PeakKind::Interior));
    if mi > 1 && inner_vals[mi - 1] > inner_vals[mi - 2] && inner_vals[mi - 1] >= mu_hi {
        note(mi, PeakKind::Interior);
    }
    if mu_hi > inner_vals[mi - 1] {
        note(m - 1, PeakKind::AtUpperEnd);
    }
    // One pass over the peaks, each written straight into the found list
    // (no staging arrays to initialize per interval).
    for &(i, kind) in &hits[..nh] {
        // Samples 1..=m−2 are grid points one step apart: five of them
        // around i (shifted inward near an end) if i's neighbours are.
        let quartic = if kind == PeakKind::Interior && i >= 2 && i + 3 <= m && m >= 7 {
            let c = i.clamp(3, m - 4);
            let s = i as i32 - c as i32;
            let f = [v(c - 2), v(c - 1), v(c), v(c + 1), v(c + 2)];
            lam_at(c) + step * quartic_peak(f, s)
        } else {
            f64::NAN
        };
        let smp = |j: usize| Sample {
            lambda: lam_at(j),
            mu: v(j),
        };
        let tri = if kind == PeakKind::Interior {
            [smp(i - 1), smp(i), smp(i + 1)]
        } else {
            [smp(i); 3]
        };
        note_found(
            found,
            truncated,
            nf,
            Found {
                interval: index,
                kind,
                wrap: false,
                active: kind == PeakKind::Interior,
                quartic,
                evals: 0,
                tri,
                best: tri[1],
            },
        );
    }
}
