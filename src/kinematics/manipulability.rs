//! Closed-form manipulability (Sec. 3.1, eq. 11, Appendix A).
//!
//! μ² = det(J Jᵀ) as the trigonometric polynomial A1 of q2..q6, exact as
//! printed in the KUKA convention of this crate. Two forms:
//! [`mu_from_joints`] evaluates A1 on a joint vector, and [`NullSpaceCoeffs`]
//! evaluates it along the self-motion of a fixed pose with no trigonometry per
//! λ, by substituting Appendix B's expressions for the cosines.

use super::elbow::{elbow_triangle, ElbowTriangle};
use super::error::KinError;
#[cfg(target_arch = "x86_64")]
use super::lanes::{Avx2Fma, Avx512};
use super::lanes::{Isa, Lanes, Portable};
use super::robot::RobotModel;
use super::tsp::{ParamTrig, TaskParams};
use super::Joints;

/// μ² by Appendix A, eq. A1, from q2..q6 (q1 and q7 do not matter, Sec.
/// 3.1.1–3.1.2) and r_SE, r_EW. No alloc.
#[inline]
pub fn mu_squared_from_joints(robot: &RobotModel, q: &Joints) -> f64 {
    let (rse, rew) = (robot.d_se_m, robot.d_ew_m);
    let (s2, c2) = q[1].sin_cos();
    let c3 = q[2].cos();
    let (s4, c4) = q[3].sin_cos();
    let c5 = q[4].cos();
    let (s6, c6) = q[5].sin_cos();
    let (c2s, c3s, c4s, c5s, c6s) = (c2 * c2, c3 * c3, c4 * c4, c5 * c5, c6 * c6);
    let sum = rse * rse * c5s * c6s * (c2s + c4s - c2s * c4s - 1.0)
        + rew * rew * c2s * c3s * (c4s + c6s - c4s * c6s - 1.0)
        + (rse * rse + 2.0 * rse * rew * c4) * (c2s + c6s - c2s * c6s - 1.0)
        + (rse * rse * s4 * s6 * c4 * c5 * c6 + rse * rew * s4 * s6 * c5 * c6) * (1.0 - c2s)
        + ((rse * rew + rew * rew * c4) * s2 * s4 * c2 * c3 + rew * rew * c2s - rew * rew)
            * (1.0 - c6s);
    2.0 * rse * rse * rew * rew * (c4s - 1.0) * sum
}

/// μ = sqrt(max(0, μ²)) by Appendix A. No alloc.
#[inline]
pub fn mu_from_joints(robot: &RobotModel, q: &Joints) -> f64 {
    mu_squared_from_joints(robot, q).max(0.0).sqrt()
}

/// Per-pose coefficients that turn A1 into a function of (cos λ, sin λ) only.
///
/// With Appendix B on the standard branch (μ is the same on all 8):
/// `c2 = a2 + b2·cλ`, `s2·c3 = p3·cλ + q3`, `c6 = a6 + b6·cg`,
/// `s6·c5 = p5·cg + q5`, where `cg = cos(γ_EE − λ)`, and q4 is constant.
/// Precomputing these makes the λ loop pure arithmetic (no trigonometry),
/// which is what lets a whole 1° sweep run in well under a microsecond.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NullSpaceCoeffs {
    /// c2 = a2 + b2 cλ (eq. A3): a2 = cβ_ref cθ_S, b2 = sβ_ref sθ_S.
    pub a2: f64,
    /// See `a2`.
    pub b2: f64,
    /// s2 c3 = p3 cλ + q3 (eq. A4's cosine argument): p3 = sβ_ref cθ_S.
    pub p3: f64,
    /// q3 = −cβ_ref sθ_S.
    pub q3: f64,
    /// c6 = a6 + b6 cg (eq. A7): a6 = cβ_EE cθ_W, b6 = sβ_EE sθ_W.
    pub a6: f64,
    /// See `a6`.
    pub b6: f64,
    /// s6 c5 = p5 cg + q5 (eq. A6): p5 = sβ_EE cθ_W.
    pub p5: f64,
    /// q5 = −cβ_EE sθ_W.
    pub q5: f64,
    /// cos γ_EE, sin γ_EE: cg = cγ cλ + sγ sλ.
    pub cos_gamma_ee: f64,
    /// See `cos_gamma_ee`.
    pub sin_gamma_ee: f64,
    /// Constants of A1 that depend on q4 and the link lengths only.
    k: [f64; 6],
    /// The fused kernel's form of A1 (see [`NullSpaceCoeffs::mu_squared_lanes`]):
    /// `[e2, e1, e0, g2, g1, g0, k]`, α′ = e2·cg² + e1·cg + e0 and
    /// β′ = g2·cλ² + g1·cλ + g0 (cg = cos(γ_EE − λ)) and k ≥ 0, the
    /// coefficients of A1 completed to squares.
    fused: [f64; 7],
    /// The elbow triangle of this pose.
    pub triangle: ElbowTriangle,
}

impl NullSpaceCoeffs {
    /// Coefficients for pose p. Errors: those of [`elbow_triangle`]. No alloc.
    pub fn new(robot: &RobotModel, p: &TaskParams) -> Result<Self, KinError> {
        let tri = elbow_triangle(robot, p.r_ref_m)?;
        Ok(Self::with_triangle(robot, p, tri))
    }

    /// As [`NullSpaceCoeffs::new`] with a precomputed triangle.
    pub fn with_triangle(robot: &RobotModel, p: &TaskParams, tri: ElbowTriangle) -> Self {
        let sc = super::trig::sin_cos_any;
        let (b, be, ge) = (sc(p.beta_ref_rad), sc(p.beta_ee_rad), sc(p.gamma_ee_rad));
        let mut c = Self::from_cos_sin(robot, tri.cs_sn, [b.1, b.0, be.1, be.0, ge.1, ge.0]);
        c.triangle = tri;
        c
    }

    /// As [`NullSpaceCoeffs::with_triangle`], from the sines and cosines of
    /// p's angles (see [`super::tsp::project_with_trig`]). No alloc.
    pub fn with_trig(robot: &RobotModel, trig: &ParamTrig, tri: ElbowTriangle) -> Self {
        let (b, be, ge) = (trig.beta_ref, trig.beta_ee, trig.gamma_ee);
        let mut c = Self::from_cos_sin(robot, tri.cs_sn, [b.1, b.0, be.1, be.0, ge.1, ge.0]);
        c.triangle = tri;
        c
    }

    /// The coefficients from cos/sin of θ_S, θ_W (`tri_cs_sn` =
    /// [cθ_S, sθ_S, cθ_W, sθ_W]) and of β_ref, β_EE, γ_EE (`ang_cs_sn` =
    /// [cβ_ref, sβ_ref, cβ_EE, sβ_EE, cγ_EE, sγ_EE]); `triangle` is left with
    /// angles NaN-free but only its `cs_sn` meaningful. Branch-free, for batch
    /// kernels. No alloc.
    #[inline(always)]
    pub fn from_cos_sin(robot: &RobotModel, tri_cs_sn: [f64; 4], ang_cs_sn: [f64; 6]) -> Self {
        let [cs, ss, cw, sw] = tri_cs_sn;
        // q4 = −(θ_S + θ_W) on the standard branch (KUKA sign).
        let c4 = cs * cw - ss * sw;
        let s4 = -(ss * cw + cs * sw);
        Self::from_cos_sin_q4(robot, tri_cs_sn, [c4, s4], ang_cs_sn)
    }

    /// [`NullSpaceCoeffs::from_cos_sin`] with cos q4 and sin q4 given
    /// (`q4_cs_sn`), for kernels that get them from r_ref directly. No alloc.
    #[inline(always)]
    pub(crate) fn from_cos_sin_q4(
        robot: &RobotModel,
        tri_cs_sn: [f64; 4],
        q4_cs_sn: [f64; 2],
        ang_cs_sn: [f64; 6],
    ) -> Self {
        let [cs, ss, cw, sw] = tri_cs_sn;
        let [c4, s4] = q4_cs_sn;
        let [cb, sb, cbe, sbe, cge, sge] = ang_cs_sn;
        let (rse, rew) = (robot.d_se_m, robot.d_ew_m);
        let pre = 2.0 * rse * rse * rew * rew * (c4 * c4 - 1.0);
        let s4s = s4 * s4;
        let k = [
            pre * rse * rse * (-s4s), // × c5² c6² s2²   (term 1: c2²+c4²−c2²c4²−1 = −s2² s4²)
            pre * rew * rew * (-s4s), // × c2² c3² s6²   (term 2)
            pre * -(rse * rse + 2.0 * rse * rew * c4), // × s2² s6²       (term 3)
            pre * (rse * rse * c4 + rse * rew) * s4, // × s6c5 c6 s2²   (term 4)
            pre * (rse * rew + rew * rew * c4) * s4, // × c2 s2c3 s6²   (term 5a)
            pre * -(rew * rew),       // × s2² s6²       (term 5b)
        ];
        // k0 = g²·rse²·s4², k1 = g²·rew²·s4² with g² = −pre = 2·rse²·rew²·s4²,
        // so √k0 = √2·rse²·rew·s4², √k1 = √2·rse·rew²·s4², k3/√k0 =
        // −√2·rse·rew·s4·(rse·c4 + rew) and k4/√k1 = −√2·rse·rew·s4·(rse +
        // rew·c4): no square root, and exact where s4 = 0.
        let g = core::f64::consts::SQRT_2 * rse * rew;
        let (sk0, sk1) = (g * rse * s4s, g * rew * s4s);
        // w = √k0·s6c5 = f0·cg + f1 and u = √k1·s2c3 = f2·cλ + f3 (A6, A4)
        let (f0, f1) = (sk0 * (sbe * cw), sk0 * (-cbe * sw));
        let (f2, f3) = (sk1 * (sb * cs), sk1 * (-cb * ss));
        // half of k3/√k0 and of k4/√k1: the shifts that complete the squares
        let h0 = -0.5 * g * s4 * (rse * c4 + rew);
        let h1 = -0.5 * g * s4 * (rse + rew * c4);
        // α′ = w·c6 + h0·s6² and β′ = c2·u + h1·s2², expanded in cg and cλ
        // with c6 = a6 + b6·cg, c2 = a2 + b2·cλ (A7, A3)
        let (a2, b2, a6, b6) = (cb * cs, sb * ss, cbe * cw, sbe * sw);
        let fused = [
            b6 * (f0 - h0 * b6),
            f0 * a6 + f1 * b6 - 2.0 * h0 * a6 * b6,
            f1 * a6 + h0 * (1.0 - a6 * a6),
            b2 * (f2 - h1 * b2),
            f2 * a2 + f3 * b2 - 2.0 * h1 * a2 * b2,
            f3 * a2 + h1 * (1.0 - a2 * a2),
            // k2 + k5 − h0² − h1², in closed form: g²·s4²·((rse² + rew²)·
            // (3 − c4²)/4 + rse·rew·c4), ≥ 0 since 3 − c4² ≥ 2 and c4 ≥ −1
            g * g * s4s * ((rse * rse + rew * rew) * (0.75 - 0.25 * c4 * c4) + rse * rew * c4),
        ];
        NullSpaceCoeffs {
            fused,
            a2,
            b2,
            p3: sb * cs,
            q3: -cb * ss,
            a6,
            b6,
            p5: sbe * cw,
            q5: -cbe * sw,
            cos_gamma_ee: cge,
            sin_gamma_ee: sge,
            k,
            triangle: ElbowTriangle {
                theta_s_rad: 0.0,
                theta_w_rad: 0.0,
                q4_abs_rad: 0.0,
                cs_sn: tri_cs_sn,
            },
        }
    }

    /// μ² at the arm angle with cosine `cl` and sine `sl` (A1 with A3–A7
    /// substituted). Branch-free, one division. Terms 1 and 2 of A1 carry
    /// c5² = (s6c5)²/s6² and c3² = (s2c3)²/s2², ratios of quantities that
    /// vanish together at the wrist/shoulder singularity; they are put over
    /// the common denominator d = s2²·s6², floored at [`D_FLOOR`]. Where
    /// the self-motion passes exactly through q2 = 0 or q6 = 0 (d = 0 at a
    /// grid point) the numerator is rounding noise (~1e-32); the floor
    /// keeps its quotient negligible instead of ~1e264, so that point
    /// counts the other terms only (c3² resp. c5² is 0/0 there, its limit
    /// unknowable from one point). No alloc.
    #[inline(always)]
    pub fn mu_squared(&self, cl: f64, sl: f64) -> f64 {
        let c2 = self.a2 + self.b2 * cl;
        let s2c3 = self.p3 * cl + self.q3;
        let cg = self.cos_gamma_ee * cl + self.sin_gamma_ee * sl;
        let c6 = self.a6 + self.b6 * cg;
        let s6c5 = self.p5 * cg + self.q5;
        let s2s = (1.0 - c2 * c2).max(0.0);
        let s6s = (1.0 - c6 * c6).max(0.0);
        let k = &self.k;
        let a = s6c5 * c6 * s2s;
        let b = c2 * s2c3 * s6s;
        let ratio = (k[0] * a * a + k[1] * b * b) / (s2s * s6s).max(D_FLOOR);
        ratio + (k[2] + k[5]) * s2s * s6s + k[3] * a + k[4] * b
    }

    /// [`NullSpaceCoeffs::mu_squared`] with its products and sums fused
    /// (`f64::mul_add`): fewer operations for the throughput-bound SIMD
    /// loops, and the same bits on every target (a fused multiply-add rounds
    /// once wherever it runs). Differs from `mu_squared` by rounding only,
    /// and is clamped at 0 (μ² ≥ 0). Fast only where FMA is in hardware, so scalar code keeps
    /// `mu_squared`. No alloc.
    #[inline(always)]
    pub fn mu_squared_fma(&self, cl: f64, sl: f64) -> f64 {
        self.mu_squared_lanes(cl, sl)
    }

    /// [`NullSpaceCoeffs::mu_squared_fma`] on every lane, the same bits per lane.
    ///
    /// The same A1 as [`NullSpaceCoeffs::mu_squared`] in fewer operations
    /// (the loop is bound by their count: 16 multiplies and fused
    /// multiply-adds and one division per lane, against 18 for the form of
    /// `mu_squared`): A1 completed to squares, see
    /// [`NullSpaceCoeffs::mu_squared_squares`], with α′ and β′ quadratics
    /// in cos(γ_EE − λ) and cos λ whose coefficients the pose fixes.
    #[inline(always)]
    pub(crate) fn mu_squared_lanes<L: Lanes>(&self, cl: L, sl: L) -> L {
        let (v, isa) = (L::splat, cl.isa());
        let f = &self.fused;
        let one = v(isa, 1.0);
        let cg = v(isa, self.cos_gamma_ee).mul_add(cl, v(isa, self.sin_gamma_ee).mul(sl));
        let c2 = v(isa, self.b2).mul_add(cl, v(isa, self.a2));
        let c6 = v(isa, self.b6).mul_add(cg, v(isa, self.a6));
        let alpha = v(isa, f[0])
            .mul_add(cg, v(isa, f[1]))
            .mul_add(cg, v(isa, f[2]));
        let beta = v(isa, f[3])
            .mul_add(cl, v(isa, f[4]))
            .mul_add(cl, v(isa, f[5]));
        Self::mu_squared_squares(
            c2.neg().mul_add(c2, one),
            c6.neg().mul_add(c6, one),
            alpha,
            beta,
            v(isa, f[6]),
        )
    }

    /// A1 completed to squares: μ² = ((X·α′)² + (Y·β′)²)/d + k·d with
    /// X = s2², Y = s6², d = X·Y, α′ = w·c6 + h0·Y, β′ = c2·u + h1·X (w =
    /// √k0·s6c5, u = √k1·s2c3, h0 and h1 half of k3/√k0 and k4/√k1), k =
    /// k2 + k5 − h0² − h1² ≥ 0 (A1's terms 1–5, with A6 and A4 for w and
    /// u). Expanding the squares gives back (A² + B²)/d + (k2 + k5)·d +
    /// (k3/√k0)·A + (k4/√k1)·B with A = w·c6·X, B = c2·u·Y, the form of
    /// [`NullSpaceCoeffs::mu_squared`]; here every term is ≥ 0, so nothing
    /// cancels. d is floored at [`D_FLOOR`] in the quotient as there, and
    /// the result clamped at 0 (X, Y may round to −1e-16). For kernels of
    /// their own (the batch) as well. No alloc.
    #[inline(always)]
    pub(crate) fn mu_squared_squares<L: Lanes>(x: L, y: L, alpha: L, beta: L, k: L) -> L {
        let a = x.mul(alpha);
        let b = y.mul(beta);
        let d = x.mul(y);
        let isa = x.isa();
        let ratio = a.mul_add(a, b.mul(b)).div(d.max(L::splat(isa, D_FLOOR)));
        k.mul_add(d, ratio).max(L::splat(isa, 0.0))
    }

    /// μ at arm angle λ \[rad\] (computes its sine and cosine). No alloc.
    #[inline]
    pub fn mu_at(&self, lambda_rad: f64) -> f64 {
        let (s, c) = super::trig::sin_cos_any(lambda_rad);
        self.mu_squared(c, s).max(0.0).sqrt()
    }

    /// Fills `out[i] = μ²(cos_tab[i], sin_tab[i])` (μ², not μ: the sweep
    /// compares μ², which orders like μ and saves a square root) over the
    /// shortest of the three slices, by [`NullSpaceCoeffs::mu_squared_fma`]
    /// (the loop is bound by its arithmetic, which fusing cuts by a third).
    /// Uses AVX-512 or AVX2+FMA when the CPU has them (detected at run
    /// time), else portable code, with the same results bit for bit; the
    /// portable code is slow on x86-64 CPUs without FMA (pre-2013), where
    /// each fused operation is a libm call. No alloc.
    #[inline]
    pub fn mu_slice(&self, cos_tab: &[f64], sin_tab: &[f64], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        {
            if let Some(isa) = Avx512::detect() {
                // SAFETY: `isa` exists, so detection found AVX-512F, the
                // feature `mu_slice_avx512` is compiled with.
                return unsafe { self.mu_slice_avx512(isa, cos_tab, sin_tab, out) };
            }
            if let Some(isa) = Avx2Fma::detect() {
                // SAFETY: `isa` exists, so detection found AVX2 and FMA,
                // the features `mu_slice_avx2` is compiled with.
                return unsafe { self.mu_slice_avx2(isa, cos_tab, sin_tab, out) };
            }
        }
        self.mu_slice_isa(Portable, cos_tab, sin_tab, out)
    }

    /// The loop of [`NullSpaceCoeffs::mu_slice`] in the widest lanes of
    /// instruction set `isa`, for a caller compiled for that set itself
    /// (the sweep); elsewhere the lanes' operations are calls. No alloc.
    #[inline(always)]
    pub(crate) fn mu_slice_isa<S: Isa>(
        &self,
        isa: S,
        cos_tab: &[f64],
        sin_tab: &[f64],
        out: &mut [f64],
    ) {
        // Explicit lanes: left to itself, LLVM vectorizes a blocked version
        // of this loop across blocks, with gathers and scatters.
        self.mu_lanes::<S::Wide>(isa, cos_tab, sin_tab, out)
    }

    #[inline(always)]
    fn mu_lanes<L: Lanes>(&self, isa: L::Isa, cos_tab: &[f64], sin_tab: &[f64], out: &mut [f64]) {
        // (A loop, not a closure: a closure is not inlined for sure, and
        // outside the caller's target features the lanes' intrinsics become
        // calls.)
        let n = out.len().min(cos_tab.len()).min(sin_tab.len());
        if n < L::N {
            // SAFETY: n < N lanes from 0, within all three slices.
            unsafe { self.mu_lanes_at::<L>(isa, cos_tab, sin_tab, out, 0, n) };
            return;
        }
        // Full vectors only, the lane count a constant (no tail test), and
        // then one more, ending at n: it overlaps the one before (its lanes
        // get the same bits again), or repeats it when N divides n. No
        // partial vector, so no branch on n mod N, which goes either way
        // from slice to slice.
        let mut i = 0;
        while i + L::N <= n {
            // SAFETY: i + N ≤ n, within all three slices.
            unsafe { self.mu_lanes_at::<L>(isa, cos_tab, sin_tab, out, i, L::N) };
            i += L::N;
        }
        // (one lane, N = 1, divides every n: nothing is left)
        if L::N > 1 {
            // SAFETY: N ≤ n: lanes n − N..n, within all three slices.
            unsafe { self.mu_lanes_at::<L>(isa, cos_tab, sin_tab, out, n - L::N, L::N) };
        }
    }

    /// μ² at `k` ≤ N entries from `i` of the tables into `out`.
    ///
    /// # Safety
    /// k ≤ N, and i + k is at most the length of each of the three slices.
    #[inline(always)]
    unsafe fn mu_lanes_at<L: Lanes>(
        &self,
        isa: L::Isa,
        cos_tab: &[f64],
        sin_tab: &[f64],
        out: &mut [f64],
        i: usize,
        k: usize,
    ) {
        debug_assert!(
            k <= L::N && i + k <= out.len() && i + k <= cos_tab.len() && i + k <= sin_tab.len()
        );
        // SAFETY: the contract: lanes i..i + k (k ≤ N; the others are
        // neither read nor written) are in all three slices, so the
        // offsets stay inside them and the loads and the store access only
        // their elements.
        unsafe {
            let c = L::load(isa, cos_tab.as_ptr().add(i), k);
            let s = L::load(isa, sin_tab.as_ptr().add(i), k);
            let r = self.mu_squared_lanes(c, s);
            r.store(out.as_mut_ptr().add(i), k);
        }
    }

    #[cfg(test)]
    fn mu_slice_portable(&self, cos_tab: &[f64], sin_tab: &[f64], out: &mut [f64]) {
        self.mu_slice_isa(Portable, cos_tab, sin_tab, out)
    }

    /// [`NullSpaceCoeffs::mu_slice_isa`] compiled with AVX-512F; `isa`
    /// proves the CPU has it.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn mu_slice_avx512(&self, isa: Avx512, cos_tab: &[f64], sin_tab: &[f64], out: &mut [f64]) {
        self.mu_slice_isa(isa, cos_tab, sin_tab, out)
    }

    /// [`NullSpaceCoeffs::mu_slice_isa`] compiled with AVX2 and FMA;
    /// `isa` proves the CPU has them.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn mu_slice_avx2(&self, isa: Avx2Fma, cos_tab: &[f64], sin_tab: &[f64], out: &mut [f64]) {
        self.mu_slice_isa(isa, cos_tab, sin_tab, out)
    }
}

/// The floor of A1's common denominator d = s2²·s6² (see
/// [`NullSpaceCoeffs::mu_squared`]). A nonzero d is at least ~5e-32 (each
/// factor is 1 − c² of a rounded c: 0 or ≥ 2.2e-16), so the floor changes
/// the value only where d is 0, or where s2² s6² < 1e-20 with both
/// nonzero: within 1e-5 rad of a singularity of one joint and 1e-10 of the
/// other, where the two ratio terms are below max(k0, k1)·5e-5 anyway.
pub const D_FLOOR: f64 = 1e-20;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn simd_paths_equal_the_portable_one_bit_for_bit() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
        let (lo, hi) = super::super::sampling::r_ref_range_m(&robot);
        for k in 0..500 {
            let p = TaskParams {
                r_ref_m: rng.gen_range(lo..hi),
                beta_ref_rad: rng.gen_range(0.0..3.2),
                gamma_ee_rad: rng.gen_range(-3.2..3.2),
                beta_ee_rad: rng.gen_range(0.0..3.2),
                ..Default::default()
            };
            let c = NullSpaceCoeffs::new(&robot, &p).unwrap();
            // the squares' remainder in closed form, against k2 + k5 − h0² −
            // h1² from A1's coefficients (h0 = k3/(2√k0), h1 = k4/(2√k1)),
            // and ≥ 0
            let (h0, h1) = (
                c.k[3] / (2.0 * c.k[0].sqrt()),
                c.k[4] / (2.0 * c.k[1].sqrt()),
            );
            let rem = c.k[2] + c.k[5] - h0 * h0 - h1 * h1;
            assert!(c.fused[6] >= 0.0, "case {k}: {}", c.fused[6]);
            assert!(
                (c.fused[6] - rem).abs() <= 1e-12 * c.k[2].abs(),
                "case {k}: {} vs {rem}",
                c.fused[6]
            );
            // lengths around the vector width, and the singular cos λ = ±1
            let n = 1 + k % 37;
            let (cs, sn): (Vec<f64>, Vec<f64>) = (0..n)
                .map(|i| {
                    let l = if i == 0 {
                        0.0
                    } else {
                        rng.gen_range(-3.2..3.2)
                    };
                    let (s, c) = f64::sin_cos(l);
                    (c, s)
                })
                .unzip();
            let mut want = vec![0.0; n];
            c.mu_slice_portable(&cs, &sn, &mut want);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            let mut got = vec![0.0; n];
            c.mu_slice(&cs, &sn, &mut got);
            assert_eq!(bits(&got), bits(&want), "dispatched, case {k}");
            #[cfg(target_arch = "x86_64")]
            {
                if let Some(isa) = Avx512::detect() {
                    // SAFETY: `isa` exists, so detection found AVX-512F.
                    unsafe { c.mu_slice_avx512(isa, &cs, &sn, &mut got) };
                    assert_eq!(bits(&got), bits(&want), "avx512, case {k}");
                }
                if let Some(isa) = Avx2Fma::detect() {
                    // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                    unsafe { c.mu_slice_avx2(isa, &cs, &sn, &mut got) };
                    assert_eq!(bits(&got), bits(&want), "avx2, case {k}");
                }
            }
            // fused and unfused μ² agree to rounding of A1's terms (~1e-2 m⁴
            // on this arm), which cancel where μ is small
            for i in 0..n {
                // each entry is the scalar kernel's (the slice's vectors,
                // overlapping at its end, write every entry once or twice)
                let scalar = c.mu_squared_fma(cs[i], sn[i]);
                assert_eq!(want[i].to_bits(), scalar.to_bits(), "entry {i} of {n}");
                let u = c.mu_squared(cs[i], sn[i]).max(0.0);
                assert!(
                    (want[i] - u).abs() <= 1e-13 + 1e-12 * u,
                    "{} vs {u}",
                    want[i]
                );
            }
        }
    }
}
