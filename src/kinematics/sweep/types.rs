//! The λ grid, the peaks and the sweep's result, and the scratch the sweep
//! works in.

use crate::kinematics::admissible::MAX_INTERVALS;
use core::f64::consts::PI;

/// Most peaks kept per interval (μ(λ) has at most a handful; see Table 1).
pub(super) const PEAKS_PER_INTERVAL: usize = 12;

/// Most grid points: a step of at least 0.25°.
pub const MAX_GRID_POINTS: usize = 1440;
/// Most peaks a [`SweepResult`] holds; further ones (rare) are dropped, the
/// lowest first, and [`SweepResult::truncated`] is set.
pub const MAX_PEAKS: usize = 32;

/// The λ grid λ_k = −π + k·step, k = 0..n, with tabulated cos and sin.
/// Build once; immutable afterwards.
#[derive(Clone, Debug)]
pub struct SweepGrid {
    pub(super) n: usize,
    pub(super) step_rad: f64,
    /// 1/step \[1/rad\]: grid positions by a multiplication, not a division.
    pub(super) per_rad: f64,
    pub(super) cos: [f64; MAX_GRID_POINTS],
    pub(super) sin: [f64; MAX_GRID_POINTS],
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
    /// Index of the interval in the [`AdmissibleSet`](crate::kinematics::admissible::AdmissibleSet).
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

/// Everything one sweep found. Fixed capacity; fill with [`sweep`](fn@super::sweep).
#[derive(Clone, Debug)]
pub struct SweepResult {
    /// μ² at the admissible grid points (the `ranges`); the entries at the
    /// others are stale, hidden by [`SweepResult::mu_sq_at_grid`], so that
    /// the sweep writes no NaN over the gaps.
    pub(super) profile_mu_sq: [f64; MAX_GRID_POINTS],
    /// The admissible grid indices, per interval `k0..k1` (unwrapped: an
    /// interval across +π has k1 > n_grid, its indices taken mod n_grid).
    pub(super) ranges: [(u16, u16); MAX_INTERVALS],
    /// Number of intervals in `ranges`.
    pub(super) n_ranges: u8,
    /// Number of grid points of the sweep's grid.
    pub n_grid: usize,
    peaks: [Peak; MAX_PEAKS],
    pub(super) n_peaks: u8,
    /// Index into `peaks()` of the global maximum.
    pub global: Option<u8>,
    /// Number of μ evaluations made (grid, endpoints, refinement).
    pub evaluations: u32,
    /// True if more than [`MAX_PEAKS`] peaks were found and some were dropped.
    pub truncated: bool,
    /// Scratch space (kept here so the sweep neither allocates nor clears
    /// large stack arrays per call).
    pub(super) scratch: Scratch,
}

/// The sweep's working storage, see [`SweepResult`].
#[derive(Clone, Debug)]
pub(super) struct Scratch {
    /// One interval's inner samples when it wraps past +π.
    pub(super) samples: [f64; MAX_GRID_POINTS + 3],
    /// Peaks found on the grid, in interval order, before refinement.
    pub(super) found: [Found; FOUND_CAP],
    /// λ and μ² of the batched scalar evaluations (interval ends, refinement).
    pub(super) lam: [f64; FOUND_CAP],
    pub(super) mu_sq: [f64; FOUND_CAP],
}

/// Most successive-parabolic-interpolation steps for a peak without a
/// quartic (next to an interval end); fewer once every such peak has
/// converged.
pub(super) const SPI_STEPS: usize = 4;

/// Most grid peaks held before refinement (interior ones plus up to two
/// ends per interval; more are dropped, the lowest first).
pub(super) const FOUND_CAP: usize = 2 * MAX_PEAKS;

/// A peak found on the grid: its interval, kind, bracketing samples (all
/// three the same for an end) and the best sample seen while refining.
#[derive(Clone, Copy, Debug)]
pub(super) struct Found {
    pub(super) interval: u8,
    pub(super) kind: PeakKind,
    /// Interior peak of a full-circle interval: λ* is wrapped to (−π, π].
    pub(super) wrap: bool,
    /// Still refining (the last parabola step moved).
    pub(super) active: bool,
    /// λ of the maximum of the quartic through five grid samples around
    /// the peak ([`quartic_peak`]); NaN where the interval has no such five
    /// (a neighbour is an interval end): two parabola steps refine instead.
    pub(super) quartic: f64,
    /// μ evaluations made to refine it.
    pub(super) evals: u8,
    pub(super) tri: [Sample; 3],
    pub(super) best: Sample,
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

    pub(super) fn push_peak(&mut self, p: Peak) {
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

/// One sample of μ² along an interval.
#[derive(Clone, Copy, Debug)]
pub(super) struct Sample {
    pub(super) lambda: f64,
    pub(super) mu: f64,
}

impl Sample {
    const ZERO: Sample = Sample {
        lambda: 0.0,
        mu: 0.0,
    };
}
