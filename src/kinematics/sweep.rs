//! The arm-angle sweep: μ on a λ grid inside the admissible intervals, all
//! local maxima, the global one, refined below the grid step (Sec. 5.2.1,
//! eq. 69).
//!
//! The grid's sines and cosines are tabulated once ([`SweepGrid`]), so with
//! [`NullSpaceCoeffs`] the inner loop is trigonometry-free arithmetic, run
//! in explicit vector lanes (`super::lanes`). Interval endpoints are always
//! samples, so gaps and intervals narrower than the step are represented
//! exactly.

use super::admissible::{below, AdmissibleSet, ArmAngleInterval, MAX_INTERVALS};
#[cfg(target_arch = "x86_64")]
use super::lanes::{Avx2Fma, Avx512};
use super::lanes::{Isa, Lanes, Portable};
use super::manipulability::NullSpaceCoeffs;
use super::trig::sin_cos_fma_lanes;
use core::f64::consts::PI;

/// Most peaks kept per interval (μ(λ) has at most a handful; see Table 1).
const PEAKS_PER_INTERVAL: usize = 12;

/// Most grid points: a step of at least 0.25°.
pub const MAX_GRID_POINTS: usize = 1440;
/// Most peaks a [`SweepResult`] holds; further ones (rare) are dropped, the
/// lowest first, and [`SweepResult::truncated`] is set.
pub const MAX_PEAKS: usize = 32;

/// The λ grid λ_k = −π + k·step, k = 0..n, with tabulated cos and sin.
/// Build once; immutable afterwards.
#[derive(Clone, Debug)]
pub struct SweepGrid {
    n: usize,
    step_rad: f64,
    /// 1/step \[1/rad\]: grid positions by a multiplication, not a division.
    per_rad: f64,
    cos: [f64; MAX_GRID_POINTS],
    sin: [f64; MAX_GRID_POINTS],
}

/// A grid step that does not divide the circle into 4..=[`MAX_GRID_POINTS`] parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BadGridStep(pub f64);

impl SweepGrid {
    /// A grid with n = round(2π / step) points (the step is adjusted to 2π/n).
    /// 1° gives 360 points. Errors if n is outside 4..=[`MAX_GRID_POINTS`].
    pub fn new(step_rad: f64) -> Result<Self, BadGridStep> {
        if !(step_rad.is_finite() && step_rad > 0.0) {
            return Err(BadGridStep(step_rad));
        }
        let n = (2.0 * PI / step_rad).round();
        if !(4.0..=MAX_GRID_POINTS as f64).contains(&n) {
            return Err(BadGridStep(step_rad));
        }
        let n = n as usize;
        let step = 2.0 * PI / n as f64;
        let mut g = SweepGrid {
            n,
            step_rad: step,
            per_rad: n as f64 / (2.0 * PI),
            cos: [0.0; MAX_GRID_POINTS],
            sin: [0.0; MAX_GRID_POINTS],
        };
        for k in 0..n {
            let (s, c) = g.lambda(k).sin_cos();
            g.cos[k] = c;
            g.sin[k] = s;
        }
        Ok(g)
    }

    /// The default 1° grid.
    pub fn one_degree() -> Self {
        match Self::new(1f64.to_radians()) {
            Ok(g) => g,
            Err(_) => unreachable!("1° is a valid step"),
        }
    }

    /// Number of grid points n.
    #[inline]
    pub fn len(&self) -> usize {
        self.n
    }

    /// Always false (n ≥ 4).
    #[inline]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Step \[rad\].
    #[inline]
    pub fn step_rad(&self) -> f64 {
        self.step_rad
    }

    /// λ_k \[rad\].
    #[inline]
    pub fn lambda(&self, k: usize) -> f64 {
        -PI + k as f64 * self.step_rad
    }
}

/// Where a peak lies in its interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PeakKind {
    /// A local maximum inside the interval (refined below the grid step).
    Interior,
    /// At the interval's lower end (μ rises toward the limit).
    AtLowerEnd,
    /// At the interval's upper end.
    AtUpperEnd,
}

/// One local maximum of μ(λ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Arm angle \[rad\] (within its interval's `[lo, hi]` representation).
    pub lambda_rad: f64,
    /// μ at the peak.
    pub mu: f64,
    /// Index of the interval in the [`AdmissibleSet`].
    pub interval: u8,
    /// Interior or at a limit.
    pub kind: PeakKind,
}

impl Peak {
    const NONE: Peak = Peak {
        lambda_rad: 0.0,
        mu: 0.0,
        interval: 0,
        kind: PeakKind::Interior,
    };
}

/// Everything one sweep found. Fixed capacity; fill with [`sweep`].
#[derive(Clone, Debug)]
pub struct SweepResult {
    /// μ² at the admissible grid points (the `ranges`); the entries at the
    /// others are stale, hidden by [`SweepResult::mu_sq_at_grid`], so that
    /// the sweep writes no NaN over the gaps.
    profile_mu_sq: [f64; MAX_GRID_POINTS],
    /// The admissible grid indices, per interval `k0..k1` (unwrapped: an
    /// interval across +π has k1 > n_grid, its indices taken mod n_grid).
    ranges: [(u16, u16); MAX_INTERVALS],
    /// Number of intervals in `ranges`.
    n_ranges: u8,
    /// Number of grid points of the sweep's grid.
    pub n_grid: usize,
    peaks: [Peak; MAX_PEAKS],
    n_peaks: u8,
    /// Index into `peaks()` of the global maximum.
    pub global: Option<u8>,
    /// Number of μ evaluations made (grid, endpoints, refinement).
    pub evaluations: u32,
    /// True if more than [`MAX_PEAKS`] peaks were found and some were dropped.
    pub truncated: bool,
    /// Scratch space (kept here so the sweep neither allocates nor clears
    /// large stack arrays per call).
    scratch: Scratch,
}

/// The sweep's working storage, see [`SweepResult`].
#[derive(Clone, Debug)]
struct Scratch {
    /// One interval's inner samples when it wraps past +π.
    samples: [f64; MAX_GRID_POINTS + 3],
    /// Peaks found on the grid, in interval order, before refinement.
    found: [Found; FOUND_CAP],
    /// λ and μ² of the batched scalar evaluations (interval ends, refinement).
    lam: [f64; FOUND_CAP],
    mu_sq: [f64; FOUND_CAP],
}

/// Most successive-parabolic-interpolation steps for a peak without a
/// quartic (next to an interval end); fewer once every such peak has
/// converged.
const SPI_STEPS: usize = 4;

/// Most grid peaks held before refinement (interior ones plus up to two
/// ends per interval; more are dropped, the lowest first).
const FOUND_CAP: usize = 2 * MAX_PEAKS;

/// A peak found on the grid: its interval, kind, bracketing samples (all
/// three the same for an end) and the best sample seen while refining.
#[derive(Clone, Copy, Debug)]
struct Found {
    interval: u8,
    kind: PeakKind,
    /// Interior peak of a full-circle interval: λ* is wrapped to (−π, π].
    wrap: bool,
    /// Still refining (the last parabola step moved).
    active: bool,
    /// λ of the maximum of the quartic through five grid samples around
    /// the peak ([`quartic_peak`]); NaN where the interval has no such five
    /// (a neighbour is an interval end): two parabola steps refine instead.
    quartic: f64,
    /// μ evaluations made to refine it.
    evals: u8,
    tri: [Sample; 3],
    best: Sample,
}

impl Found {
    const NONE: Found = Found {
        interval: 0,
        kind: PeakKind::Interior,
        wrap: false,
        active: false,
        quartic: f64::NAN,
        evals: 0,
        tri: [Sample::ZERO; 3],
        best: Sample::ZERO,
    };
}

impl Default for SweepResult {
    fn default() -> Self {
        SweepResult {
            profile_mu_sq: [f64::NAN; MAX_GRID_POINTS],
            ranges: [(0, 0); MAX_INTERVALS],
            n_ranges: 0,
            n_grid: 0,
            peaks: [Peak::NONE; MAX_PEAKS],
            n_peaks: 0,
            global: None,
            evaluations: 0,
            truncated: false,
            scratch: Scratch {
                samples: [0.0; MAX_GRID_POINTS + 3],
                found: [Found::NONE; FOUND_CAP],
                lam: [0.0; FOUND_CAP],
                mu_sq: [0.0; FOUND_CAP],
            },
        }
    }
}

impl SweepResult {
    /// μ at grid point k (NaN if inadmissible or out of range).
    #[inline]
    pub fn mu_at_grid(&self, k: usize) -> f64 {
        self.mu_sq_at_grid(k).sqrt()
    }

    /// μ² at grid point k, as the sweep computed and compared it (NaN if
    /// inadmissible or out of range).
    #[inline]
    pub fn mu_sq_at_grid(&self, k: usize) -> f64 {
        let n = self.n_grid;
        let inside = k < n
            && self.ranges[..self.n_ranges as usize]
                .iter()
                .any(|&(k0, k1)| {
                    let (k0, k1) = (k0 as usize, k1 as usize);
                    (k0..k1).contains(&k) || (k0..k1).contains(&(k + n))
                });
        if inside {
            self.profile_mu_sq[k]
        } else {
            f64::NAN
        }
    }

    /// The local maxima, in interval order and increasing λ within each.
    #[inline]
    pub fn peaks(&self) -> &[Peak] {
        &self.peaks[..self.n_peaks as usize]
    }

    /// The global maximum, if any λ is admissible.
    #[inline]
    pub fn global_peak(&self) -> Option<Peak> {
        self.global.map(|g| self.peaks[g as usize])
    }

    /// The best peak inside interval `interval`.
    pub fn best_in_interval(&self, interval: usize) -> Option<Peak> {
        self.peaks()
            .iter()
            .filter(|p| p.interval as usize == interval)
            .copied()
            .max_by(|a, b| a.mu.total_cmp(&b.mu))
    }

    fn push_peak(&mut self, p: Peak) {
        if (self.n_peaks as usize) < MAX_PEAKS {
            self.peaks[self.n_peaks as usize] = p;
            self.n_peaks += 1;
            return;
        }
        self.truncated = true;
        // replace the lowest if this one is better
        if let Some((i, low)) = self
            .peaks()
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.mu.total_cmp(&b.1.mu))
        {
            if p.mu > low.mu {
                self.peaks[i] = p;
            }
        }
    }
}

/// Calls `f(j)`, in increasing j, for every j in 1..len−1 with
/// `v[j] > v[j−1] && v[j] ≥ v[j+1]`, comparing in the widest lanes of
/// `isa`; `v` holds no NaN (μ² is clamped at 0, NaN included).
#[inline(always)]
fn for_each_inner_peak<S: Isa>(isa: S, v: &[f64], f: impl FnMut(usize)) {
    #[inline(always)]
    fn run<L: Lanes>(isa: L::Isa, v: &[f64], mut f: impl FnMut(usize)) {
        /// Samples per step.
        const B: usize = 16;
        /// The rises into j..j + B: bit i set where v[j+i] > v[j+i−1]. A
        /// function, not a closure (see `NullSpaceCoeffs::mu_lanes`).
        ///
        /// # Safety
        /// j ≥ 1 and j + B ≤ p's length: every lane read is in it.
        #[inline(always)]
        unsafe fn rises<L: Lanes>(isa: L::Isa, p: *const f64, j: usize) -> u32 {
            let mut m = 0;
            let mut i = 0;
            while i < B {
                // SAFETY: the contract: lanes j + i − 1..j + i + N, with
                // i + N ≤ B (N divides B), lie in j − 1..j + B ⊆ 0..len.
                m |= unsafe {
                    L::load(isa, p.add(j + i), L::N).gt_mask(L::load(isa, p.add(j + i - 1), L::N))
                } << i;
                i += L::N;
            }
            m
        }
        // With no NaN, v[j] ≥ v[j+1] is "no rise into j + 1": a peak is a
        // rise not followed by one, so each step compares each sample once
        // (one compare per vector instead of two), and peaks, rare (~4 in
        // 360 samples), cost one branch per step. A step of B rises finds
        // the peaks among its first B − 1 samples.
        let (p, len) = (v.as_ptr(), v.len());
        let mut j = 1;
        if len > B {
            while j + B <= len {
                debug_assert!(j >= 1 && j + B <= len && B.is_multiple_of(L::N));
                // SAFETY: j ≥ 1 and j + B ≤ len.
                let u = unsafe { rises::<L>(isa, p, j) };
                let mut bits = u & !(u >> 1) & ((1 << (B - 1)) - 1);
                while bits != 0 {
                    f(j + bits.trailing_zeros() as usize);
                    bits &= bits - 1;
                }
                j += B - 1;
            }
            // The rest (j..len − 1, fewer than B − 1 samples) as one more
            // step, the one ending at len: it starts at w = len − B < j
            // (≥ 1), and its bits before j, already seen, are dropped. No
            // partial vectors, whose count goes either way from call to call.
            let w = len - B;
            debug_assert!(w >= 1 && w + B == len);
            // SAFETY: w ≥ 1 and w + B = len.
            let u = unsafe { rises::<L>(isa, p, w) };
            let mut bits = u & !(u >> 1) & ((1 << (B - 1)) - 1) & (u32::MAX << (j - w));
            while bits != 0 {
                f(w + bits.trailing_zeros() as usize);
                bits &= bits - 1;
            }
            return;
        }
        // Short: the rises into 1..len in partial vectors (bit i − 1 for i).
        if len < 3 {
            return;
        }
        let mut u = 0u32;
        while j < len {
            let k = (len - j).min(L::N);
            debug_assert!(j >= 1 && k <= L::N && j + k <= len);
            // SAFETY: j − 1 + k < j + k ≤ len: every lane read is in v.
            let r = unsafe { L::load(isa, p.add(j), k).gt_mask(L::load(isa, p.add(j - 1), k)) };
            u |= (r & ((1 << k) - 1)) << (j - 1);
            j += k;
        }
        // peaks at 1..=len − 2: bits 0..len − 3
        let mut bits = u & !(u >> 1) & ((1 << (len - 2)) - 1);
        while bits != 0 {
            f(1 + bits.trailing_zeros() as usize);
            bits &= bits - 1;
        }
    }
    run::<S::Wide>(isa, v, f)
}

/// μ² at each of `lam` into `out` (the shorter length), by the fused sine/cosine and
/// μ² ([`NullSpaceCoeffs::mu_squared_fma`]), in the widest lanes of `isa`.
#[inline(always)]
fn mu2_many<S: Isa>(isa: S, c: &NullSpaceCoeffs, lam: &[f64], out: &mut [f64]) {
    #[inline(always)]
    fn run<L: Lanes>(isa: L::Isa, c: &NullSpaceCoeffs, lam: &[f64], out: &mut [f64]) {
        // a loop, not a closure, as in `NullSpaceCoeffs::mu_slice_isa`
        let n = lam.len().min(out.len());
        let mut i = 0;
        // The lane count a constant in the loop (no tail test), then one
        // partial vector. A function, not a closure (see `mu_lanes`).
        ///
        /// # Safety
        /// k ≤ N, and i + k is at most the length of `lam` and of `out`.
        #[inline(always)]
        unsafe fn one<L: Lanes>(
            isa: L::Isa,
            c: &NullSpaceCoeffs,
            lam: &[f64],
            out: &mut [f64],
            i: usize,
            k: usize,
        ) {
            debug_assert!(k <= L::N && i + k <= lam.len() && i + k <= out.len());
            // SAFETY: the contract: lanes i..i + k are within both slices
            // (lanes k.. are neither read nor written).
            unsafe {
                let (s, co) = sin_cos_fma_lanes(L::load(isa, lam.as_ptr().add(i), k));
                let r = c.mu_squared_lanes(co, s);
                r.store(out.as_mut_ptr().add(i), k);
            }
        }
        while i + L::N <= n {
            // SAFETY: i + N ≤ n, the shorter length.
            unsafe { one::<L>(isa, c, lam, out, i, L::N) };
            i += L::N;
        }
        if i < n {
            // SAFETY: n − i < N lanes, ending at n, the shorter length.
            unsafe { one::<L>(isa, c, lam, out, i, n - i) };
        }
    }
    run::<S::Wide>(isa, c, lam, out)
}

/// One sample of μ² along an interval.
#[derive(Clone, Copy, Debug)]
struct Sample {
    lambda: f64,
    mu: f64,
}

impl Sample {
    const ZERO: Sample = Sample {
        lambda: 0.0,
        mu: 0.0,
    };
}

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
fn sweep_avx512(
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
fn sweep_avx2(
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
fn sweep_isa<S: Isa>(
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
                super::rotation::wrap_angle(l)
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

/// The maximum of the quartic through five samples `f` at t = −2..=2 (in
/// grid steps) around a grid peak at t = `s` ∈ {−1, 0, 1} (f at s is above
/// its left and not below its right neighbour), searched in [s − 1, s + 1]
/// by one Newton step on the quartic's derivative from the parabola vertex
/// of the three samples around s; NaN if the quartic is not concave there.
/// Its error in λ is O(step⁴), so one μ evaluation at it refines a peak as
/// far as two parabola steps, which need two evaluations in a row.
#[inline(always)]
fn quartic_peak(f: [f64; 5], s: i32) -> f64 {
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
fn refine_vertex(f: &mut Found) -> f64 {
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
fn refine_update(f: &mut Found, v: f64, mu_sq: f64) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::admissible::admissible_set;
    use crate::kinematics::{Branch, RobotModel, TaskParams};
    use rand::{Rng, SeedableRng};

    fn same(a: &SweepResult, b: &SweepResult) -> bool {
        let bits = |r: &SweepResult| {
            (0..r.n_grid)
                .map(|k| r.mu_sq_at_grid(k).to_bits())
                .collect::<Vec<_>>()
        };
        a.n_grid == b.n_grid
            && bits(a) == bits(b)
            && a.peaks() == b.peaks()
            && a.global == b.global
            && a.evaluations == b.evaluations
            && a.truncated == b.truncated
    }

    /// The vector peak scan against the definition, sample by sample, in
    /// every instruction set the CPU has: all lengths up to 80 (so every
    /// split into whole steps and a final overlapping one), values from a
    /// small set so that plateaus and ties abound.
    #[test]
    fn inner_peaks_are_the_samples_above_left_and_not_below_right() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
        // each instruction set's scan, run by its `#[target_feature]` entry
        type Scan = Box<dyn Fn(&[f64], &mut Vec<usize>)>;
        let mut isas: Vec<(&str, Scan)> = vec![(
            "portable",
            Box::new(|v, got| for_each_inner_peak(Portable, v, |j| got.push(j))),
        )];
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(isa) = Avx512::detect() {
                // SAFETY: `isa` exists, so detection found AVX-512F.
                isas.push((
                    "avx512",
                    Box::new(move |v, got| unsafe { avx512_peaks(isa, v, got) }),
                ));
            }
            if let Some(isa) = Avx2Fma::detect() {
                // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                isas.push((
                    "avx2",
                    Box::new(move |v, got| unsafe { avx2_peaks(isa, v, got) }),
                ));
            }
        }
        let mut peaks = 0;
        for k in 0..20_000 {
            let len: usize = k % 81;
            let levels = 2 + k % 5;
            let v: Vec<f64> = (0..len).map(|_| rng.gen_range(0..levels) as f64).collect();
            let want: Vec<usize> = (1..len.saturating_sub(1))
                .filter(|&j| v[j] > v[j - 1] && v[j] >= v[j + 1])
                .collect();
            peaks += want.len();
            for (name, scan) in &isas {
                let mut got = Vec::new();
                scan(&v, &mut got);
                assert_eq!(got, want, "{name}, {v:?}");
            }
        }
        assert!(peaks > 50_000, "{peaks}");
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn avx2_peaks(isa: Avx2Fma, v: &[f64], got: &mut Vec<usize>) {
        for_each_inner_peak(isa, v, |j| got.push(j))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn avx512_peaks(isa: Avx512, v: &[f64], got: &mut Vec<usize>) {
        for_each_inner_peak(isa, v, |j| got.push(j))
    }

    #[test]
    fn simd_paths_equal_the_portable_one_bit_for_bit() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let (lo, hi) = crate::kinematics::sampling::r_ref_range_m(&robot);
        let mut checked = 0;
        for k in 0..3000 {
            let p = TaskParams {
                r_ref_m: rng.gen_range(lo..hi),
                gamma_ref_rad: rng.gen_range(-3.2..3.2),
                beta_ref_rad: rng.gen_range(0.0..3.2),
                gamma_ee_rad: rng.gen_range(-3.2..3.2),
                beta_ee_rad: rng.gen_range(0.0..3.2),
                psi_ee_rad: rng.gen_range(-3.2..3.2),
            };
            let Ok(c) = NullSpaceCoeffs::new(&robot, &p) else {
                continue;
            };
            // joint limits on and off (full-circle intervals), three grids
            let set = if k % 4 == 0 {
                AdmissibleSet::full_circle()
            } else {
                match admissible_set(&robot, &p, Branch::ALL[k % 8], 0.0) {
                    Ok(s) => s,
                    Err(_) => continue,
                }
            };
            let grid = SweepGrid::new([1.0f64, 0.25, 7.0][k % 3].to_radians()).unwrap();
            let mut want = SweepResult::default();
            sweep_isa(Portable, &c, &set, &grid, &mut want);
            let mut got = SweepResult::default();
            sweep(&c, &set, &grid, &mut got);
            assert!(same(&got, &want), "dispatched path, case {k}");
            #[cfg(target_arch = "x86_64")]
            {
                if let Some(isa) = Avx512::detect() {
                    let mut got = SweepResult::default();
                    // SAFETY: `isa` exists, so detection found AVX-512F.
                    unsafe { sweep_avx512(isa, &c, &set, &grid, &mut got) };
                    assert!(same(&got, &want), "avx512 path, case {k}");
                }
                if let Some(isa) = Avx2Fma::detect() {
                    let mut got = SweepResult::default();
                    // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                    unsafe { sweep_avx2(isa, &c, &set, &grid, &mut got) };
                    assert!(same(&got, &want), "avx2 path, case {k}");
                }
            }
            checked += !set.is_empty() as usize;
        }
        assert!(checked > 1000, "{checked}");
    }
}
