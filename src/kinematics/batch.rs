//! Batch evaluation of μ for N samples on all cores (Sec. 4.2, eq. 60).
//!
//! Structure-of-arrays in, one μ per sample out; rayon splits the work into
//! chunks. Each sample costs the coefficients of one [`NullSpaceCoeffs`]
//! and one μ²: no matrices.

use super::admissible::{JointFunctions, PositionLimits};
use super::ik::{elbow_triangle, Branch};
use super::manipulability::NullSpaceCoeffs;
use super::robot::RobotModel;
use super::tsp::TaskParams;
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

/// Slices of unequal length.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LengthMismatch;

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
/// trigonometry, branch-free sines and cosines, and the coefficients of
/// [`NullSpaceCoeffs::from_cos_sin_q4`] with A3–A7 substituted; returns
/// the four quantities linear in cos λ and cos(γ_EE − λ), `[c2, u, c6, w]`
/// (c2 = a2 + b2·cλ, u = √k1·s2c3, c6 = a6 + b6·cg, w = √k0·s6c5), then
/// h0, h1 and k of [`NullSpaceCoeffs::mu_squared_squares`]. Written so
/// that a loop over it vectorizes, and for short dependency chains: the
/// loop is bound by their latency.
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
    // The triangle as two short parallel chains, not a serial division →
    // square root (5–7 % off the batch here): 1/r, and sin φ of the elbow's
    // interior angle φ = π − θ_S − θ_W by Heron's formula (well conditioned
    // at both reach limits, unlike √(1 − c²)): sin φ = √h·κ with κ =
    // 1/(2ab). Then q4 = −(θ_S + θ_W) has c4 = −cos φ = (r² − a² − b²)·κ
    // (law of cosines) and s4 = −sin φ, and the law of sines gives sθ_S =
    // b·sin φ/r and sθ_W = a·sin φ/r.
    let kappa = 0.5 / (a * b);
    let r2 = r * r;
    let h = ((a + b - r) * (a + b + r) * ((r - a + b) * (r + a - b))).max(0.0);
    let rh = h.sqrt();
    let c4 = ((r2 - a * a - b * b) * kappa).clamp(-1.0, 1.0);
    let inv_r = 1.0 / r;
    let cs = ((r2 + a * a - b * b) * inv_r * (0.5 / a)).clamp(-1.0, 1.0);
    let cw = ((r2 + b * b - a * a) * inv_r * (0.5 / b)).clamp(-1.0, 1.0);
    // sθ_S = √h·ks, sθ_W = √h·kw
    let ks = kappa * b * inv_r;
    let kw = kappa * a * inv_r;
    let (sb, cb) = super::trig::sin_cos_fma(beta_ref);
    let (sbe, cbe) = super::trig::sin_cos_fma(beta_ee);
    // γ_EE and λ enter only through cos λ and cos(γ_EE − λ): two cosines
    // instead of two sine/cosine pairs and their angle-difference products.
    let cl = super::trig::cos_fma(lambda);
    let cg = super::trig::cos_fma(gamma_ee - lambda);
    // The coefficients of `from_cos_sin_q4` (s4² = h·κ² needs no root; g =
    // √2·a·b, √k0 = g·a·s4², √k1 = g·b·s4²), each output arranged as
    // √h·x + y with x, y free of √h: the square root, the longest latency
    // in the loop, is then one fused operation from every output instead
    // of three or four.
    let s4s = h * (kappa * kappa);
    let g = core::f64::consts::SQRT_2 * a * b;
    let (sk0, sk1) = (g * a * s4s, g * b * s4s);
    // c2 = cβ cθ_S + sβ sθ_S cλ (A3), u = √k1·(sβ cθ_S cλ − cβ sθ_S) (A4);
    // the products grouped so that sβ·cλ (and below sβ_EE·cg) is shared
    // and the constants fold: the loop's multiply ports are its other limit
    let (x, y) = (sb * cl, sbe * cg);
    let c2 = rh.mul_add(ks * x, cb * cs);
    let u = rh.mul_add(-(sk1 * ks) * cb, (sk1 * cs) * x);
    // c6 = cβ_EE cθ_W + sβ_EE sθ_W cg (A7), w = √k0·(sβ_EE cθ_W cg − cβ_EE sθ_W) (A6)
    let c6 = rh.mul_add(kw * y, cbe * cw);
    let w = rh.mul_add(-(sk0 * kw) * cbe, (sk0 * cw) * y);
    // h0 = k3/(2√k0) = g·sin φ·(a·c4 + b)/2, h1 = k4/(2√k1) = g·sin φ·(a +
    // b·c4)/2, and k = k2 + k5 − h0² − h1² = 2a²b²·(1 − c4²)·((a² + b²)·
    // (3 − c4²)/4 + ab·c4) (see `NullSpaceCoeffs::mu_squared_squares`)
    let gk = 0.5 * g * kappa;
    let h0 = rh * (gk * a).mul_add(c4, gk * b);
    let h1 = rh * (gk * b).mul_add(c4, gk * a);
    let e = 2.0 * a * a * b * b;
    let es = e * (a * a + b * b);
    let k = c4.mul_add(-c4, 1.0) * (-0.25 * es).mul_add(c4, e * a * b).mul_add(c4, 0.75 * es);
    [c2, u, c6, w, h0, h1, k]
}

/// The second stage of μ for one sample: μ from [`mu_stage1`]'s values, NaN
/// when r has no elbow triangle.
#[inline(always)]
fn mu_stage2(robot: &RobotModel, r: f64, st: [f64; 7]) -> f64 {
    let (a, b) = (robot.d_se_m, robot.d_ew_m);
    let reach = (r <= a + b + super::ik::REACH_TOL_M)
        & (r >= (a - b).abs() - super::ik::REACH_TOL_M)
        & (r > 0.0);
    let [c2, u, c6, w, h0, h1, k] = st;
    let (x, y) = (c2.mul_add(-c2, 1.0), c6.mul_add(-c6, 1.0));
    // α′ = w·c6 + h0·s6², β′ = c2·u + h1·s2² (`mu_squared_squares` clamps at 0)
    let (alpha, beta) = (h0.mul_add(y, w * c6), h1.mul_add(x, c2 * u));
    let mu = NullSpaceCoeffs::mu_squared_squares(x, y, alpha, beta, k).sqrt();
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
    // Two loops per block instead of one (7–12 % faster here, alternated):
    // a sample's dependency chain (square root, coefficients, then the
    // division and square root of μ) is long, and one loop of ~340
    // instructions per 4 samples leaves the out-of-order window little room
    // to overlap iterations; each of two shorter loops leaves it more. Three
    // loops (the sines and cosines apart) were slower.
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

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn mu_chunk_avx512(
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

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn mu_chunk_avx2(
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
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
        {
            // SAFETY: the features were detected at run time.
            return unsafe { mu_chunk_avx512(robot, r, br, ge, be, l, out) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected at run time.
            return unsafe { mu_chunk_avx2(robot, r, br, ge, be, l, out) };
        }
    }
    mu_chunk_portable(robot, r, br, ge, be, l, out)
}

/// μ for every sample into `mu_out` (NaN where r_ref is unreachable), on all
/// cores. With γ_ref = ψ_EE = 0, which μ does not depend on.
pub fn evaluate_mu(
    robot: &RobotModel,
    inp: BatchInput,
    mu_out: &mut [f64],
) -> Result<(), LengthMismatch> {
    let n = inp.len()?;
    if mu_out.len() != n {
        return Err(LengthMismatch);
    }
    mu_out
        .par_chunks_mut(CHUNK)
        .enumerate()
        .for_each(|(ci, chunk)| {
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
    mu_out
        .par_chunks_mut(CHUNK)
        .zip(admissible_out.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(ci, (m, a))| {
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
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features were detected at run time.
                return unsafe { self.run_fma(m, a) };
            }
        }
        self.run_portable(m, a)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn run_fma(self, m: &mut [f64], a: &mut [bool]) {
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
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
            {
                got.fill(0.0);
                // SAFETY: the features were detected at run time.
                unsafe { mu_chunk_avx512(&robot, &r, &br, &ge, &be, &l, &mut got) };
                assert!(same(&got, &want), "avx512 path");
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                got.fill(0.0);
                // SAFETY: the features were detected at run time.
                unsafe { mu_chunk_avx2(&robot, &r, &br, &ge, &be, &l, &mut got) };
                assert!(same(&got, &want), "avx2 path");
            }
        }
    }
}
