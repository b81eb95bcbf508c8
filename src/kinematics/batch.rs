//! Batch evaluation of μ for N samples on all cores (Sec. 4.2, eq. 60).
//!
//! Structure-of-arrays in, one μ per sample out; with the `parallel`
//! feature rayon splits the work into chunks, without it the chunks run
//! one after the other on the calling thread (same results). Each sample costs the coefficients of one [`NullSpaceCoeffs`]
//! and one μ²: no matrices.

use super::admissible::{JointFunctions, PositionLimits};
use super::elbow::{elbow_triangle, REACH_TOL_M};
use super::ik::Branch;
use super::lanes::Pair;
#[cfg(target_arch = "x86_64")]
use super::lanes::{Avx2Fma, Avx512};
use super::manipulability::NullSpaceCoeffs;
use super::robot::RobotModel;
use super::tsp::TaskParams;
#[cfg(feature = "parallel")]
use rayon::prelude::*;

/// Samples per rayon task.
const CHUNK: usize = 4096;

/// Reduced-parameter inputs (eq. 22), all slices of equal length.
#[derive(Clone, Copy, Debug)]
pub struct BatchInput<'a> {
    /// r_ref \[m\].
    pub r_ref_m: &'a [f64],
    /// β_ref \[rad\].
    pub beta_ref_rad: &'a [f64],
    /// γ_EE \[rad\].
    pub gamma_ee_rad: &'a [f64],
    /// β_EE \[rad\].
    pub beta_ee_rad: &'a [f64],
    /// λ \[rad\].
    pub lambda_rad: &'a [f64],
}

/// A vector of `n` zeros for batch inputs and outputs, backed by
/// transparent huge pages where the OS offers them (Linux with
/// `/sys/kernel/mm/transparent_hugepage/enabled` set to `madvise` or
/// `always`); elsewhere, or for buffers under [`HUGE_MIN_BYTES`], an
/// ordinary `vec![0.0; n]`. A batch streams each of its six arrays through
/// memory once; with 4 KiB pages each array costs a TLB miss every 512
/// samples, and in a virtual machine every miss is a two-level page walk.
/// The parameter samplers of [`super::sampling`]
/// allocate this way. Allocates.
pub fn batch_buffer(n: usize) -> Vec<f64> {
    let mut v = huge_capacity(n);
    v.resize(n, 0.0);
    v
}

/// Buffers from this size up are advised as huge pages (one 2 MiB page
/// and a half: below it, little of the buffer covers a whole page).
pub const HUGE_MIN_BYTES: usize = 3 << 20;

/// An empty vector with capacity for `n` values whose memory is advised as
/// transparent huge pages before it is first touched, as
/// [`batch_buffer`]'s; fill it with `push` or `resize`.
pub(crate) fn huge_capacity(n: usize) -> Vec<f64> {
    let v: Vec<f64> = Vec::with_capacity(n);
    let bytes = n * core::mem::size_of::<f64>();
    #[cfg(target_os = "linux")]
    if bytes >= HUGE_MIN_BYTES {
        const PAGE: usize = 2 << 20;
        let start = v.as_ptr() as usize;
        let lo = start.next_multiple_of(PAGE);
        let hi = (start + bytes) / PAGE * PAGE;
        if hi > lo {
            // SAFETY: [lo, hi) lies inside the vector's own allocation;
            // MADV_HUGEPAGE only sets how the kernel backs those pages
            // (no data is discarded), and a failure (THP off, old kernel)
            // leaves ordinary pages, which is fine.
            unsafe {
                libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = bytes;
    v
}

/// Slices of unequal length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LengthMismatch;

impl core::fmt::Display for LengthMismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("batch slices of unequal length")
    }
}

impl std::error::Error for LengthMismatch {}

impl<'a> BatchInput<'a> {
    fn len(&self) -> Result<usize, LengthMismatch> {
        let n = self.r_ref_m.len();
        let all = [
            self.beta_ref_rad.len(),
            self.gamma_ee_rad.len(),
            self.beta_ee_rad.len(),
            self.lambda_rad.len(),
        ];
        if all.iter().all(|&l| l == n) {
            Ok(n)
        } else {
            Err(LengthMismatch)
        }
    }
}

#[inline(always)]
fn one(
    robot: &RobotModel,
    limits: &PositionLimits,
    inp: &BatchInput,
    i: usize,
    branch: Option<Branch>,
) -> (f64, bool) {
    let p = TaskParams::from_reduced([
        inp.r_ref_m[i],
        inp.beta_ref_rad[i],
        inp.gamma_ee_rad[i],
        inp.beta_ee_rad[i],
    ]);
    let Ok(tri) = elbow_triangle(robot, p.r_ref_m) else {
        return (f64::NAN, false);
    };
    let trig = p.trig();
    let c = NullSpaceCoeffs::with_trig(robot, &trig, tri);
    let (s, cl) = super::trig::sin_cos(inp.lambda_rad[i]);
    let mu = c.mu_squared(cl, s).max(0.0).sqrt();
    // a match, not a closure: a closure need not be inlined into the FMA
    // build, and outside it each mul_add would be a libm call
    let adm = match branch {
        Some(b) => {
            tri.q4_abs_rad <= robot.limits.position_rad[3]
                && JointFunctions::from_parts(limits, &p, &trig, &tri, b).admissible_at(cl, s)
        }
        None => false,
    };
    (mu, adm)
}

/// The first stage of μ for one sample, without branches: the elbow
/// triangle by the laws of cosines and sines (eqs. 33–38) without inverse
/// trigonometry, branch-free sines and cosines, and A1 completed to squares
/// ([`NullSpaceCoeffs::mu_squared_squares`]) in homogeneous form, every
/// quantity that carries 1/r multiplied by r so that no 1/r is formed.
/// Returns `[X′, Y′, A, B, K, r⁴/(gκ)², √h]`, from which [`mu_stage2`]
/// forms μ = √h·√(((X′A)² + (Y′B)² + K·X′²Y′²)/(X′Y′·r⁴/(gκ)²)) (see
/// there). Written so that a loop over it vectorizes, and for short
/// dependency chains: the loop is bound by their latency and by its
/// multiplies.
#[inline(always)]
fn mu_stage1(
    robot: &RobotModel,
    r: f64,
    beta_ref: f64,
    gamma_ee: f64,
    beta_ee: f64,
    lambda: f64,
) -> [f64; 7] {
    let (a, b) = (robot.d_se_m, robot.d_ew_m);
    // The elbow's interior angle φ = π − θ_S − θ_W has sin φ = √h·κ by
    // Heron's formula (well conditioned at both reach limits, unlike
    // √(1 − c²)), κ = 1/(2ab); q4 = −(θ_S + θ_W) has c4 = −cos φ = (r² −
    // a² − b²)·κ (law of cosines) and s4² = sin² φ. The law of sines gives
    // r·sθ_S = b·sin φ, r·sθ_W = a·sin φ, and the law of cosines r·cθ_S =
    // (r² + a² − b²)/(2a) =: P, r·cθ_W = (r² + b² − a²)/(2b) =: Q. The
    // floor on r keeps r⁴ and r⁸ below from underflowing where a = b lets
    // r reach 0; it changes no r of a robot with a ≠ b.
    let kappa = 0.5 / (a * b);
    let r = r.max(1e-30);
    let r2 = r * r;
    let h = ((a + b - r) * (a + b + r) * ((r - a + b) * (r + a - b))).max(0.0);
    let rh = h.sqrt();
    let c4 = r2.mul_add(kappa, -(a * a + b * b) * kappa);
    let p = r2.mul_add(0.5 / a, (a * a - b * b) * (0.5 / a));
    let q = r2.mul_add(0.5 / b, (b * b - a * a) * (0.5 / b));
    // r·sθ_S = b·sin φ = √h·(bκ), r·sθ_W = √h·(aκ)
    let (bs, as_) = (rh * (b * kappa), rh * (a * kappa));
    // The two sine/cosine pairs, and below the two cosines, each as one
    // `Pair` in lockstep: the loop's constants outnumber the registers, so
    // each use is a reload, which two evaluations step by step share (one
    // broadcast for two operations).
    let (Pair(sb, sbe), Pair(cb, cbe)) = super::trig::sin_cos_fma_lanes(Pair(beta_ref, beta_ee));
    // γ_EE and λ enter only through cos λ and cos(γ_EE − λ): two cosines
    // instead of two sine/cosine pairs and their angle-difference products.
    let Pair(cl, cg) = super::trig::cos_fma_lanes(Pair(lambda, gamma_ee - lambda));
    // r·c2 = cβ·P + sβ cλ·(r·sθ_S) (A3), r·c6 = cβ_EE·Q + sβ_EE cg·(r·sθ_W)
    // (A7); X′ = r²·s2², Y′ = r²·s6²
    let (x, y) = (sb * cl, sbe * cg);
    let c2r = bs.mul_add(x, cb * p);
    let c6r = as_.mul_add(y, cbe * q);
    let xp = c2r.mul_add(-c2r, r2);
    let yp = c6r.mul_add(-c6r, r2);
    // u = √k1·s2c3 = √k1·(sβ cθ_S cλ − cβ sθ_S) (A4), w = √k0·s6c5 (A6),
    // with √k0 = g·a·s4², √k1 = g·b·s4² (g = √2·a·b), h0 = g·sin φ·(a·c4 +
    // b)/2, h1 = g·sin φ·(a + b·c4)/2: r²·α′ = r²·(w·c6 + h0·s6²) = g·sin φ
    // ·A and r²·β′ = g·sin φ·B with A = (a·sin φ)·(x_W)·(r·c6) + (a·c4 +
    // b)/2·Y′, x_W = r·(sβ_EE cθ_W cg − cβ_EE sθ_W), and B alike. The
    // factor a·sin φ = r·sθ_W is `as_`.
    let xw = y.mul_add(q, -(cbe * as_));
    let xs = x.mul_add(p, -(cb * bs));
    let h0 = c4.mul_add(0.5 * a, 0.5 * b);
    let h1 = c4.mul_add(0.5 * b, 0.5 * a);
    let aa = (as_ * xw).mul_add(c6r, h0 * yp);
    let bb = (bs * xs).mul_add(c2r, h1 * xp);
    // k = k2 + k5 − h0² − h1² = g²·sin² φ·K, K = (a² + b²)(3 − c4²)/4 +
    // ab·c4 (see `NullSpaceCoeffs::mu_squared_squares`)
    let s2 = a * a + b * b;
    let kk = c4.mul_add(c4.mul_add(-0.25 * s2, a * b), 0.75 * s2);
    // r⁴/(gκ)², the denominator's other factor: gκ = √2·a·b·κ = 1/√2
    let r4c = r2 * (r2 * 2.0);
    [xp, yp, aa, bb, kk, r4c, rh]
}

/// The second stage of μ for one sample: μ from [`mu_stage1`]'s values, NaN
/// when r has no elbow triangle. With X = X′/r², Y = Y′/r², α′ =
/// g·sin φ·A/r², β′ = g·sin φ·B/r² and d = X·Y, the μ² of
/// [`NullSpaceCoeffs::mu_squared_squares`], ((X·α′)² + (Y·β′)²)/d + k·d,
/// becomes g²·sin² φ·((X′A)² + (Y′B)² + K·D′²)/(D′·r⁴) with D′ = X′Y′ =
/// d·r⁴, and sin φ = √h·κ: one division and one square root. d's floor [`D_FLOOR`] in the
/// quotient is D′'s floor D_FLOOR·r⁴ (R/max(D′, F) + K·D′ = (R + K·D′·
/// max(D′, F))/max(D′, F)); the result is clamped at 0 as there.
#[inline(always)]
fn mu_stage2(robot: &RobotModel, r: f64, st: [f64; 7]) -> f64 {
    let (a, b) = (robot.d_se_m, robot.d_ew_m);
    let reach = (r <= a + b + REACH_TOL_M) & (r >= (a - b).abs() - REACH_TOL_M) & (r > 0.0);
    let [xp, yp, aa, bb, kk, r4c, rh] = st;
    let (xa, yb) = (xp * aa, yp * bb);
    let dp = xp * yp;
    // the floor D_FLOOR·r⁴ = (D_FLOOR/2)·r4c
    let dm = dp.max((0.5 * super::manipulability::D_FLOOR) * r4c);
    let num = (kk * dp).mul_add(dm, xa.mul_add(xa, yb * yb));
    let mu = rh * (num / (dm * r4c)).max(0.0).sqrt();
    // NaN out of reach by OR-ing a quiet NaN's bits into μ ≥ 0, not by a
    // select: with one, the vectorized loop loaded its inputs masked
    let nan = (!reach as u64).wrapping_neg() & f64::NAN.to_bits();
    f64::from_bits(mu.to_bits() | nan)
}

/// Samples per block of the two-stage loop (its staging arrays, 7 × 8 × 64
/// bytes, stay in L1).
const BLOCK: usize = 64;

// The kernel's fused multiply-adds make every path give the same bits; the
// cost is that this portable path is slow on x86-64 CPUs without FMA (a
// libm call each), which only pre-2013 parts are.
#[inline(always)]
fn mu_chunk_portable(
    robot: &RobotModel,
    r: &[f64],
    br: &[f64],
    ge: &[f64],
    be: &[f64],
    l: &[f64],
    out: &mut [f64],
) {
    let n = out
        .len()
        .min(r.len())
        .min(br.len())
        .min(ge.len())
        .min(be.len())
        .min(l.len());
    let (r, br, ge, be, l, out) = (
        &r[..n],
        &br[..n],
        &ge[..n],
        &be[..n],
        &l[..n],
        &mut out[..n],
    );
    // Two loops per block instead of one: a sample's dependency chain
    // (square root, coefficients, then the division and square root of μ)
    // is long, and one loop of ~340 instructions per 4 samples leaves the
    // out-of-order window little room to overlap iterations; each of two
    // shorter loops leaves it more, while a third loop (the sines and
    // cosines apart) costs more than it gains.
    let mut st = [[0.0f64; BLOCK]; 7];
    let mut b0 = 0;
    while b0 < n {
        let m = (n - b0).min(BLOCK);
        let (r, br, ge, be, l) = (
            &r[b0..b0 + m],
            &br[b0..b0 + m],
            &ge[b0..b0 + m],
            &be[b0..b0 + m],
            &l[b0..b0 + m],
        );
        for i in 0..m {
            let v = mu_stage1(robot, r[i], br[i], ge[i], be[i], l[i]);
            for (k, x) in v.into_iter().enumerate() {
                st[k][i] = x;
            }
        }
        let out = &mut out[b0..b0 + m];
        for i in 0..m {
            let v = core::array::from_fn(|k| st[k][i]);
            out[i] = mu_stage2(robot, r[i], v);
        }
        b0 += m;
    }
}

/// [`mu_chunk_portable`] compiled with AVX-512F/DQ; `_isa` proves the
/// CPU has them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
#[allow(clippy::too_many_arguments)]
fn mu_chunk_avx512(
    _isa: Avx512,
    robot: &RobotModel,
    r: &[f64],
    br: &[f64],
    ge: &[f64],
    be: &[f64],
    l: &[f64],
    out: &mut [f64],
) {
    mu_chunk_portable(robot, r, br, ge, be, l, out)
}

/// [`mu_chunk_portable`] compiled with AVX2 and FMA; `_isa` proves the
/// CPU has them.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn mu_chunk_avx2(
    _isa: Avx2Fma,
    robot: &RobotModel,
    r: &[f64],
    br: &[f64],
    ge: &[f64],
    be: &[f64],
    l: &[f64],
    out: &mut [f64],
) {
    mu_chunk_portable(robot, r, br, ge, be, l, out)
}

fn mu_chunk(
    robot: &RobotModel,
    r: &[f64],
    br: &[f64],
    ge: &[f64],
    be: &[f64],
    l: &[f64],
    out: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(isa) = Avx512::detect() {
            // SAFETY: `isa` exists, so detection found AVX-512F and
            // AVX-512DQ, the features `mu_chunk_avx512` is compiled with.
            return unsafe { mu_chunk_avx512(isa, robot, r, br, ge, be, l, out) };
        }
        if let Some(isa) = Avx2Fma::detect() {
            // SAFETY: `isa` exists, so detection found AVX2 and FMA, the
            // features `mu_chunk_avx2` is compiled with.
            return unsafe { mu_chunk_avx2(isa, robot, r, br, ge, be, l, out) };
        }
    }
    mu_chunk_portable(robot, r, br, ge, be, l, out)
}

/// μ for every sample into `mu_out` (NaN where r_ref is unreachable), on all
/// cores. With γ_ref = ψ_EE = 0, which μ does not depend on.
///
/// ```
/// use armangle::kinematics::batch::{batch_buffer, evaluate_mu, BatchInput};
/// use armangle::kinematics::{sampling::uniform_parameter, RobotModel};
///
/// let robot = RobotModel::kuka_iiwa14_r820();
/// let s = uniform_parameter(&robot, 100_000, 7); // eq. 63, seeded
/// let mut mu = batch_buffer(s.len()); // zeros, on huge pages where Linux offers them
/// let inp = BatchInput {
///     r_ref_m: &s.r_ref_m,
///     beta_ref_rad: &s.beta_ref_rad,
///     gamma_ee_rad: &s.gamma_ee_rad,
///     beta_ee_rad: &s.beta_ee_rad,
///     lambda_rad: &s.lambda_rad,
/// };
/// evaluate_mu(&robot, inp, &mut mu)?;
/// assert!(mu.iter().all(|m| (0.0..0.2).contains(m)));
/// # Ok::<(), armangle::kinematics::batch::LengthMismatch>(())
/// ```
pub fn evaluate_mu(
    robot: &RobotModel,
    inp: BatchInput,
    mu_out: &mut [f64],
) -> Result<(), LengthMismatch> {
    let n = inp.len()?;
    if mu_out.len() != n {
        return Err(LengthMismatch);
    }
    #[cfg(feature = "parallel")]
    let chunks = mu_out.par_chunks_mut(CHUNK);
    #[cfg(not(feature = "parallel"))]
    let chunks = mu_out.chunks_mut(CHUNK);
    chunks.enumerate().for_each(|(ci, chunk)| {
        let a = ci * CHUNK;
        let b = a + chunk.len();
        mu_chunk(
            robot,
            &inp.r_ref_m[a..b],
            &inp.beta_ref_rad[a..b],
            &inp.gamma_ee_rad[a..b],
            &inp.beta_ee_rad[a..b],
            &inp.lambda_rad[a..b],
            chunk,
        );
    });
    Ok(())
}

/// μ and admissibility (all seven joint limits on `branch`, γ_ref = ψ_EE = 0)
/// for every sample, on all cores.
pub fn evaluate_mu_admissible(
    robot: &RobotModel,
    inp: BatchInput,
    branch: Branch,
    mu_out: &mut [f64],
    admissible_out: &mut [bool],
) -> Result<(), LengthMismatch> {
    let n = inp.len()?;
    if mu_out.len() != n || admissible_out.len() != n {
        return Err(LengthMismatch);
    }
    // the limits' sines and cosines once, not per sample
    let limits = PositionLimits::new(robot, 0.0);
    #[cfg(feature = "parallel")]
    let chunks = mu_out
        .par_chunks_mut(CHUNK)
        .zip(admissible_out.par_chunks_mut(CHUNK));
    #[cfg(not(feature = "parallel"))]
    let chunks = mu_out
        .chunks_mut(CHUNK)
        .zip(admissible_out.chunks_mut(CHUNK));
    chunks.enumerate().for_each(|(ci, (m, a))| {
        let chunk = AdmissibleChunk {
            robot,
            limits: &limits,
            inp: &inp,
            branch,
            base: ci * CHUNK,
        };
        chunk.run(m, a)
    });
    Ok(())
}

/// One chunk of [`evaluate_mu_admissible`]: the model, limits, inputs,
/// branch, and the index of the chunk's first sample.
#[derive(Clone, Copy)]
struct AdmissibleChunk<'a> {
    robot: &'a RobotModel,
    limits: &'a PositionLimits,
    inp: &'a BatchInput<'a>,
    branch: Branch,
    base: usize,
}

impl AdmissibleChunk<'_> {
    /// μ into `m` and the verdicts into `a` for samples `base..base +
    /// m.len()`. The joint functions' arithmetic is fused (`mul_add`), so
    /// this runs as FMA code where the CPU has it (detected at run time),
    /// with the same results as the portable code.
    fn run(self, m: &mut [f64], a: &mut [bool]) {
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(isa) = Avx2Fma::detect() {
                // SAFETY: `isa` exists, so detection found AVX2 and FMA,
                // the features `run_fma` is compiled with.
                return unsafe { self.run_fma(isa, m, a) };
            }
        }
        self.run_portable(m, a)
    }

    /// `run_portable` compiled with AVX2 and FMA; `_isa` proves the CPU
    /// has them.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_fma(self, _isa: Avx2Fma, m: &mut [f64], a: &mut [bool]) {
        self.run_portable(m, a)
    }

    #[inline(always)]
    fn run_portable(self, m: &mut [f64], a: &mut [bool]) {
        let c = self;
        for (j, (m, a)) in m.iter_mut().zip(a.iter_mut()).enumerate() {
            (*m, *a) = one(c.robot, c.limits, c.inp, c.base + j, Some(c.branch));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Random inputs, some out of reach, over wide angle ranges.
    fn inputs(n: usize) -> [Vec<f64>; 5] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut v: [Vec<f64>; 5] = Default::default();
        for _ in 0..n {
            v[0].push(rng.gen_range(-0.05..0.9));
            for a in &mut v[1..] {
                a.push(rng.gen_range(-20.0..20.0));
            }
        }
        v
    }

    fn same(a: &[f64], b: &[f64]) -> bool {
        a.iter()
            .zip(b)
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
    }

    /// The kB of huge pages backing the mapping that holds `addr`, from
    /// /proc/self/smaps.
    #[cfg(target_os = "linux")]
    fn huge_kb_at(addr: usize) -> Option<usize> {
        let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
        let mut inside = false;
        for line in smaps.lines() {
            let first = line.split_whitespace().next().unwrap_or("");
            if let Some((lo, hi)) = first.split_once('-') {
                if let (Ok(lo), Ok(hi)) =
                    (usize::from_str_radix(lo, 16), usize::from_str_radix(hi, 16))
                {
                    inside = lo <= addr && addr < hi;
                    continue;
                }
            }
            if inside {
                if let Some(kb) = line.strip_prefix("AnonHugePages:") {
                    return kb.trim().trim_end_matches("kB").trim().parse().ok();
                }
            }
        }
        None
    }

    #[test]
    fn batch_buffers_are_zeros_on_huge_pages_where_the_os_offers_them() {
        for n in [0, 1, 1000, 20 << 20] {
            let v = batch_buffer(n);
            assert_eq!(v.len(), n);
            assert!(v.iter().all(|&x| x.to_bits() == 0));
        }
        #[cfg(target_os = "linux")]
        {
            let thp = std::fs::read_to_string("/sys/kernel/mm/transparent_hugepage/enabled")
                .unwrap_or_default();
            // 160 MiB, as one array of a 2e7-sample batch
            let v = batch_buffer(20 << 20);
            let mid = v.as_ptr() as usize + v.len() * 4;
            let kb = huge_kb_at(mid).expect("the buffer's mapping in smaps");
            if thp.contains("[madvise]") || thp.contains("[always]") {
                // not all: the kernel may fall back where memory is fragmented
                assert!(kb >= 16 << 10, "{kb} kB of huge pages, THP {thp}");
            } else {
                assert_eq!(kb, 0, "THP {thp}");
            }
        }
    }

    #[test]
    fn simd_paths_equal_the_portable_one_bit_for_bit() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let n = 20_011; // not a multiple of any vector width
        let [r, br, ge, be, l] = inputs(n);
        let mut want = vec![0.0; n];
        mu_chunk_portable(&robot, &r, &br, &ge, &be, &l, &mut want);
        assert!(want.iter().any(|v| v.is_nan()) && want.iter().any(|v| *v > 0.0));
        let mut got = vec![0.0; n];
        mu_chunk(&robot, &r, &br, &ge, &be, &l, &mut got);
        assert!(same(&got, &want), "dispatched path");
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(isa) = Avx512::detect() {
                got.fill(0.0);
                // SAFETY: `isa` exists, so detection found AVX-512F/DQ.
                unsafe { mu_chunk_avx512(isa, &robot, &r, &br, &ge, &be, &l, &mut got) };
                assert!(same(&got, &want), "avx512 path");
            }
            if let Some(isa) = Avx2Fma::detect() {
                got.fill(0.0);
                // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                unsafe { mu_chunk_avx2(isa, &robot, &r, &br, &ge, &be, &l, &mut got) };
                assert!(same(&got, &want), "avx2 path");
            }
        }
    }
}
