//! The inner loops in vector lanes: μ² on a run of grid points, and the
//! grid's inner local maxima.

use crate::kinematics::lanes::{Isa, Lanes};
use crate::kinematics::manipulability::NullSpaceCoeffs;
use crate::kinematics::trig::sin_cos_fma_lanes;

/// Calls `f(j)`, in increasing j, for every j in 1..len−1 with
/// `v[j] > v[j−1] && v[j] ≥ v[j+1]`, comparing in the widest lanes of
/// `isa`; `v` holds no NaN (μ² is clamped at 0, NaN included).
#[inline(always)]
pub(super) fn for_each_inner_peak<S: Isa>(isa: S, v: &[f64], f: impl FnMut(usize)) {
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
pub(super) fn mu2_many<S: Isa>(isa: S, c: &NullSpaceCoeffs, lam: &[f64], out: &mut [f64]) {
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
