//! The joints as closed-form functions of the arm angle along the
//! self-motion (Appendix B), their derivatives and limit tests.

use super::intervals::{
    JointBound, LimitSide, PositionLimits, SINGULAR_DERIVATIVE, SINGULAR_PASS_RAD,
};
use crate::kinematics::elbow::ElbowTriangle;
use crate::kinematics::ik::Branch;
use crate::kinematics::lanes::{Lanes, Portable};
use crate::kinematics::robot::RobotModel;
use crate::kinematics::tsp::{ParamTrig, TaskParams};
use crate::kinematics::Joints;

/// A joint within this of its limit in cos q (x/ρ for an atan joint: q
/// within 1e-12/sin(limit) rad) has its verdict at the crossings' start
/// point in doubt (see [`JointFunctions::classify_by_crossings`]): far
/// above rounding (~1e-16), and met only at a tangency to the limit or in
/// a constructed pose.
const NEAR_LIMIT: f64 = 1e-12;

/// Joint of lane j of [`AtanJoints`]: q1, q3, q5, q7.
pub(super) const ATAN_JOINT: [u8; 4] = [1, 3, 5, 7];

/// The four joints `q = off + atan2(y·(sλ, cλ), x·(sλ, cλ, 1))`, |q| ≤
/// lim (eqs. A2, A4, A6, A8: y has no constant term), lane j joint
/// [`ATAN_JOINT`]`[j]`: arrays per quantity, so that the four joints'
/// tests and limit equations run as one vector each.
#[derive(Clone, Copy, Debug)]
pub(super) struct AtanJoints {
    /// y's coefficients of sλ and cλ: `y[k][j]`.
    pub(super) y: [[f64; 4]; 2],
    /// x's coefficients of sλ, cλ and 1.
    pub(super) x: [[f64; 4]; 3],
    off: [f64; 4],
    pub(super) cos_off: [f64; 4],
    pub(super) sin_off: [f64; 4],
    lim: [f64; 4],
    pub(super) cos_lim: [f64; 4],
    pub(super) sin_lim: [f64; 4],
    /// Bit j: |wrap(off)| ≤ lim, the verdict where (x, y) = 0 and the
    /// angle is off.
    off_inside: u32,
    /// Bit j: position limit < π (a limit ≥ π never bounds).
    pub(super) limited: u32,
}

// The joint functions' arithmetic is fused (`mul_add`): fewer operations,
// and the same bits on every target (a fused multiply-add rounds once
// wherever it runs; the portable build calls libm's for it).
impl AtanJoints {
    /// (x, y) of lane j at the arm angle (c, s): q = off + atan2(y, x).
    #[inline(always)]
    fn xy(&self, j: usize, c: f64, s: f64) -> (f64, f64) {
        let (x, y) = (&self.x, &self.y);
        (
            x[0][j].mul_add(s, x[1][j].mul_add(c, x[2][j])),
            y[0][j].mul_add(s, y[1][j] * c),
        )
    }

    /// Bit j set where lane j is beyond its limit at the arm angle (c, s),
    /// never for an unlimited joint: (x, y) rotated by off has angle q,
    /// within the limit iff its x is at least ρ·cos lim; at (x, y) = 0 (or
    /// NaN) the angle is off. And bit j of the second word where the
    /// verdict is in doubt: a limited joint within [`NEAR_LIMIT`] of its
    /// limit (in x/ρ), or with ρ ≤ [`NEAR_LIMIT`] or NaN. In vectors of `L`.
    #[inline(always)]
    fn outside_bits<L: Lanes>(&self, isa: L::Isa, c: f64, s: f64) -> (u32, u32) {
        let (c, s) = (L::splat(isa, c), L::splat(isa, s));
        let (mut inside, mut clear) = (0, 0);
        let eps = L::splat(isa, NEAR_LIMIT);
        let mut g = 0;
        while g < 4 {
            // N divides 4 (1, 2 or 4 lanes: never V8 here).
            debug_assert!(g + L::N <= 4);
            // SAFETY: g + N ≤ 4: every lane read is in the arrays.
            let ld = |a: &[f64; 4]| unsafe { L::load(isa, a.as_ptr().add(g), L::N) };
            let x = ld(&self.x[0]).mul_add(s, ld(&self.x[1]).mul_add(c, ld(&self.x[2])));
            let y = ld(&self.y[0]).mul_add(s, ld(&self.y[1]).mul(c));
            // rotate (x, y) by off: the angle becomes off + atan2(y, x)
            let (co, so) = (ld(&self.cos_off), ld(&self.sin_off));
            let xr = x.mul_add(co, y.mul(so).neg());
            let yr = x.mul_add(so, y.mul(co));
            let rho = xr.mul_add(xr, yr.mul(yr)).sqrt();
            let pos = rho.gt_mask(L::splat(isa, 0.0));
            let edge = rho.mul(ld(&self.cos_lim));
            let ge = xr.ge_mask(edge);
            let lanes = (1 << L::N) - 1;
            inside |= (((pos & ge) | (!pos & (self.off_inside >> g))) & lanes) << g;
            // |xr − ρ·cos lim| > ε·ρ and ρ > ε (false with a NaN)
            let (d, band) = (xr.sub(edge), eps.mul(rho));
            let far = (d.gt_mask(band) | band.neg().gt_mask(d)) & rho.gt_mask(eps);
            clear |= far << g;
            g += L::N;
        }
        (!inside & self.limited & 0xf, !clear & self.limited & 0xf)
    }
}

impl AcosJoint {
    /// cos q at the arm angle (c, s).
    #[inline(always)]
    fn at(&self, c: f64, s: f64) -> f64 {
        self.bc.mul_add(c, self.bs.mul_add(s, self.a))
    }
}

/// `|q| = acos(a + bc·c + bs·s)`, |q| ≤ lim; `side` is the limit hit.
#[derive(Clone, Copy, Debug)]
pub(super) struct AcosJoint {
    pub(super) a: f64,
    pub(super) bc: f64,
    pub(super) bs: f64,
    pub(super) cos_lim: f64,
    /// Position limit ≥ π: never bounds.
    pub(super) unlimited: bool,
    pub(super) joint: u8,
    pub(super) side: LimitSide,
}

/// The six λ-dependent joints of one pose and branch, in closed form.
#[derive(Clone, Copy, Debug)]
pub struct JointFunctions {
    pub(super) atan: AtanJoints,
    pub(super) acos: [AcosJoint; 2],
    pub(super) unlimited: [bool; 7],
    /// (cos λ, sin λ) where the self-motion passes through q2 = 0, resp.
    /// q6 = 0 (within [`SINGULAR_PASS_RAD`]).
    pub(super) singular_pass: [Option<(f64, f64)>; 2],
}

impl JointFunctions {
    /// A placeholder for storage that [`admissible_set_into`] fills.
    pub(crate) const ZERO: JointFunctions = JointFunctions {
        atan: AtanJoints {
            y: [[0.0; 4]; 2],
            x: [[0.0; 4]; 3],
            off: [0.0; 4],
            cos_off: [1.0; 4],
            sin_off: [0.0; 4],
            lim: [0.0; 4],
            cos_lim: [1.0; 4],
            sin_lim: [0.0; 4],
            off_inside: 0,
            limited: 0,
        },
        acos: [AcosJoint {
            a: 0.0,
            bc: 0.0,
            bs: 0.0,
            cos_lim: 1.0,
            unlimited: false,
            joint: 0,
            side: LimitSide::Upper,
        }; 2],
        unlimited: [false; 7],
        singular_pass: [None; 2],
    };

    /// Builds the closed forms (App. B) of q1, q2, q3, q5, q6, q7 as functions
    /// of λ for pose p on `branch`, with limits q^max − `margin_rad`. No alloc.
    #[inline(always)]
    pub fn new(
        robot: &RobotModel,
        p: &TaskParams,
        tri: &ElbowTriangle,
        branch: Branch,
        margin_rad: f64,
    ) -> Self {
        Self::from_parts(
            &PositionLimits::new(robot, margin_rad),
            p,
            &p.trig(),
            tri,
            branch,
        )
    }

    /// As [`JointFunctions::new`], from prepared limits and the sines and
    /// cosines of p's angles (`trig`, from [`TaskParams::trig`] or
    /// [`crate::kinematics::tsp::project_with_trig`]). No alloc.
    #[inline(always)]
    pub fn from_parts(
        limits: &PositionLimits,
        p: &TaskParams,
        trig: &ParamTrig,
        tri: &ElbowTriangle,
        branch: Branch,
    ) -> Self {
        let [cs, ss, cw, sw] = tri.cs_sn;
        let (sb, cb) = trig.beta_ref;
        let (sbe, cbe) = trig.beta_ee;
        let (sg, cg) = trig.gamma_ee;
        let off = branch.offsets_rad();
        let unlimited = limits.unlimited;
        // sin/cos of each offset: γ_ref or ψ_EE (or 0) plus 0 or π, so two
        // pairs serve all four joints (a π flips both signs).
        let (s_gr, c_gr) = trig.gamma_ref;
        let (s_ps, c_ps) = trig.psi_ee;
        let flip = |o: f64| if o != 0.0 { -1.0 } else { 1.0 };
        let lane = |j: usize| ATAN_JOINT[j] as usize - 1;
        let lim: [f64; 4] = core::array::from_fn(|j| limits.lim_rad[lane(j)]);
        let cos_lim: [f64; 4] = core::array::from_fn(|j| limits.cos_lim[lane(j)]);
        let cos_off = [
            flip(off[0]) * c_gr,
            flip(off[1]),
            flip(off[2]),
            flip(off[3]) * c_ps,
        ];
        // Coefficients of sλ, cλ, 1 of A2, A4, A6, A8 (lanes q1, q3, q5, q7).
        // Wrist terms use cos(γ_EE − λ) = cγ cλ + sγ sλ and sin(γ_EE − λ) =
        // sγ cλ − cγ sλ.
        let atan = AtanJoints {
            y: [
                [-ss, sb, -sbe * cg, sw * cg],
                [0.0, 0.0, sbe * sg, -sw * sg],
            ],
            x: [
                [0.0, 0.0, sbe * cw * sg, -cbe * sw * sg],
                [-cb * ss, sb * cs, sbe * cw * cg, -cbe * sw * cg],
                [sb * cs, -cb * ss, -cbe * sw, sbe * cw],
            ],
            off: [
                p.gamma_ref_rad + off[0],
                off[1],
                off[2],
                p.psi_ee_rad + off[3],
            ],
            cos_off,
            sin_off: [flip(off[0]) * s_gr, 0.0, 0.0, flip(off[3]) * s_ps],
            lim,
            cos_lim,
            sin_lim: core::array::from_fn(|j| limits.sin_lim[lane(j)]),
            // |wrap(off)| ≤ l ⇔ cos(off) ≥ cos l for 0 ≤ l ≤ π (no fmod)
            off_inside: (0..4)
                .map(|j| ((lim[j] >= 0.0 && cos_off[j] >= cos_lim[j]) as u32) << j)
                .sum(),
            limited: (0..4).map(|j| (!unlimited[lane(j)] as u32) << j).sum(),
        };
        let side = |flipped: bool| {
            if flipped {
                LimitSide::Lower
            } else {
                LimitSide::Upper
            }
        };
        let acos = [
            AcosJoint {
                a: cb * cs,
                bc: sb * ss,
                bs: 0.0,
                cos_lim: limits.cos_lim[1],
                unlimited: unlimited[1],
                joint: 2,
                side: side(branch.shoulder_flipped()),
            }, // A10
            AcosJoint {
                a: cbe * cw,
                bc: sbe * sw * cg,
                bs: sbe * sw * sg,
                cos_lim: limits.cos_lim[5],
                unlimited: unlimited[5],
                joint: 6,
                side: side(branch.wrist_flipped()),
            }, // A14
        ];
        // On the self-motion cos q2 = cos β_ref cos θ_S + sin β_ref sin θ_S cos λ
        // (A10), so min |q2| = |β_ref − θ_S|, reached at λ = 0; likewise
        // min |q6| = |β_EE − θ_W| at λ = γ_EE (A14). If the minimum is 0
        // (a pose made at a singular configuration), q1/q3 (q5/q7) of a
        // fixed branch jump by π there without crossing a limit root.
        let pass = |beta: f64, theta: f64, r: f64, c: f64, s: f64| {
            ((beta - theta).abs() < SINGULAR_PASS_RAD && r > 1e-12).then_some((c, s))
        };
        let singular_pass = [
            pass(p.beta_ref_rad, tri.theta_s_rad, sb * ss, 1.0, 0.0),
            pass(p.beta_ee_rad, tri.theta_w_rad, sbe * sw, cg, sg),
        ];
        JointFunctions {
            atan,
            acos,
            unlimited,
            singular_pass,
        }
    }

    /// The λ-derivatives of the joints along the self-motion at arm angle
    /// `lambda_rad`: `[dq/dλ, d²q/dλ², d³q/dλ³]`, per joint (q4, constant
    /// on the self-motion, is 0), differentiated from the closed forms of
    /// App. B: `q = off + atan2(u, v)` with u, v affine in (sin λ, cos λ)
    /// for A1, A3, A5, A7, and `|q| = acos(w)`, w likewise, for A2, A6 (eqs.
    /// A10, A14). For A2 and A6 they are those of |q| (callers use
    /// magnitudes). Where a joint function is singular (q2 = 0 or q6 = 0,
    /// where the self-motion turns q1, q3, resp. q5, q7 by π at once) the
    /// affected entries are [`SINGULAR_DERIVATIVE`], large and finite.
    /// Tested against central differences of [`crate::kinematics::ik::ik`]. No alloc.
    pub fn lambda_derivatives(&self, lambda_rad: f64) -> [Joints; 3] {
        let (s, c) = crate::kinematics::trig::sin_cos_any(lambda_rad);
        let mut d = [Joints::zeros(); 3];
        let big = SINGULAR_DERIVATIVE;
        let clip = |v: f64| {
            if v.is_finite() {
                v.clamp(-big, big)
            } else {
                big
            }
        };
        let at = &self.atan;
        for (j, &joint) in ATAN_JOINT.iter().enumerate() {
            let i = joint as usize - 1;
            let (y, x) = (
                [at.y[0][j], at.y[1][j], 0.0],
                [at.x[0][j], at.x[1][j], at.x[2][j]],
            );
            // u = y·(s, c, 1), v = x·(s, c, 1); then u2 = −(u − y2), u3 = −u1.
            let u = y[0] * s + y[1] * c + y[2];
            let v = x[0] * s + x[1] * c + x[2];
            let u1 = y[0] * c - y[1] * s;
            let v1 = x[0] * c - x[1] * s;
            let (u2, v2) = (y[2] - u, x[2] - v);
            let (u3, v3) = (-u1, -v1);
            // q' = N/D with N = u'v − uv', D = u² + v²; n_k, d_k: k-th derivatives
            let n0 = u1 * v - u * v1;
            let n1 = u2 * v - u * v2;
            let n2 = u3 * v + u2 * v1 - u1 * v2 - u * v3;
            let d0 = u * u + v * v;
            let d1 = 2.0 * (u * u1 + v * v1);
            let d2 = 2.0 * (u1 * u1 + u * u2 + v1 * v1 + v * v2);
            if d0 <= f64::MIN_POSITIVE {
                d[0][i] = big;
                d[1][i] = big;
                d[2][i] = big;
                continue;
            }
            let inv = 1.0 / d0;
            d[0][i] = clip(n0 * inv);
            d[1][i] = clip((n1 - n0 * d1 * inv) * inv);
            d[2][i] = clip(
                (n2 - 2.0 * n1 * d1 * inv - n0 * d2 * inv + 2.0 * n0 * d1 * d1 * inv * inv) * inv,
            );
        }
        for j in &self.acos {
            // joint numbers are 1..=7 once built; the zero value has 0
            let Some(i) = (j.joint as usize).checked_sub(1).filter(|&i| i < 7) else {
                continue;
            };
            let w = j.a + j.bc * c + j.bs * s;
            let w1 = j.bs * c - j.bc * s;
            let w2 = j.a - w;
            let w3 = -w1;
            let g = 1.0 - w * w;
            if g <= f64::MIN_POSITIVE {
                d[0][i] = big;
                d[1][i] = big;
                d[2][i] = big;
                continue;
            }
            // q = acos(w), g = 1 − w²: q' = −w1·g^(−1/2),
            // q'' = −w2·g^(−1/2) − w·w1²·g^(−3/2),
            // q''' = −w3·g^(−1/2) − (w1³ + 3·w·w1·w2)·g^(−3/2) − 3·w²·w1³·g^(−5/2)
            let r = 1.0 / g.sqrt();
            let r3 = r * r * r;
            d[0][i] = clip(-w1 * r);
            d[1][i] = clip(-w2 * r - w * w1 * w1 * r3);
            d[2][i] = clip(
                -w3 * r
                    - (w1 * w1 * w1 + 3.0 * w * w1 * w2) * r3
                    - 3.0 * w * w * w1 * w1 * w1 * r3 * r * r,
            );
        }
        d
    }

    /// The first joint found beyond its limit at the arm angle (c, s), with
    /// the side it exceeds; `None` if all are within. Used only to label an
    /// interval end at a singular pass.
    pub(super) fn first_violation(&self, c: f64, s: f64) -> Option<JointBound> {
        let at = &self.atan;
        for (j, &joint) in ATAN_JOINT.iter().enumerate() {
            if self.unlimited[joint as usize - 1] {
                continue;
            }
            let (x, y) = at.xy(j, c, s);
            let q = crate::kinematics::rotation::wrap_angle(at.off[j] + y.atan2(x));
            if q.abs() > at.lim[j] {
                let side = if q > 0.0 {
                    LimitSide::Upper
                } else {
                    LimitSide::Lower
                };
                return Some(JointBound { joint, side });
            }
        }
        for j in &self.acos {
            if !self.unlimited[j.joint as usize - 1] && j.a + j.bc * c + j.bs * s < j.cos_lim {
                return Some(JointBound {
                    joint: j.joint,
                    side: j.side,
                });
            }
        }
        None
    }

    /// The joints beyond their limit at the arm angle with cosine `c` and
    /// sine `s`, indexed A1..A7 (A4, constant on the self-motion, is never
    /// set), with the side each exceeds; `None` where a joint is within its
    /// limit or unlimited. Evaluates the angles themselves (atan2, acos): for
    /// reports, not for a cycle. No alloc.
    pub fn limits_exceeded(&self, c: f64, s: f64) -> [Option<LimitSide>; 7] {
        let mut out = [None; 7];
        let at = &self.atan;
        for (j, &joint) in ATAN_JOINT.iter().enumerate() {
            let i = joint as usize - 1;
            if self.unlimited[i] {
                continue;
            }
            let (x, y) = at.xy(j, c, s);
            let q = crate::kinematics::rotation::wrap_angle(at.off[j] + y.atan2(x));
            if q.abs() > at.lim[j] {
                out[i] = Some(if q > 0.0 {
                    LimitSide::Upper
                } else {
                    LimitSide::Lower
                });
            }
        }
        for j in &self.acos {
            let Some(i) = (j.joint as usize).checked_sub(1).filter(|&i| i < 7) else {
                continue;
            };
            if !self.unlimited[i] && j.at(c, s) < j.cos_lim {
                out[i] = Some(j.side);
            }
        }
        out
    }

    /// The fastest arm-angle rate \[rad/s\] at each arm angle
    /// (`cos_tab[k]`, `sin_tab[k]`) at which no joint exceeds its velocity
    /// limit `v_max_rad_s` from the self-motion alone: `min(cap, min_i v_i /
    /// |dq_i/dλ|)`, with the first λ-derivatives of App. B's closed forms (as
    /// [`JointFunctions::lambda_derivatives`]; A4 does not move). 0 where a
    /// joint function is singular. Over the shortest of the three slices;
    /// AVX2 code where the CPU has it. No alloc.
    pub fn lambda_rate_limit_slice(
        &self,
        cos_tab: &[f64],
        sin_tab: &[f64],
        v_max_rad_s: &[f64; 7],
        cap_rad_s: f64,
        out: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features were detected at run time.
                return unsafe {
                    self.lambda_rate_limit_avx2(cos_tab, sin_tab, v_max_rad_s, cap_rad_s, out)
                };
            }
        }
        self.lambda_rate_limit_body(cos_tab, sin_tab, v_max_rad_s, cap_rad_s, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn lambda_rate_limit_avx2(
        &self,
        cos_tab: &[f64],
        sin_tab: &[f64],
        v_max_rad_s: &[f64; 7],
        cap_rad_s: f64,
        out: &mut [f64],
    ) {
        self.lambda_rate_limit_body(cos_tab, sin_tab, v_max_rad_s, cap_rad_s, out)
    }

    // j indexes the coefficient arrays of one lane each
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    fn lambda_rate_limit_body(
        &self,
        cos_tab: &[f64],
        sin_tab: &[f64],
        v_max_rad_s: &[f64; 7],
        cap_rad_s: f64,
        out: &mut [f64],
    ) {
        let at = &self.atan;
        let v_atan: [f64; 4] = core::array::from_fn(|j| v_max_rad_s[ATAN_JOINT[j] as usize - 1]);
        // the zero value's acos joints (joint 0) do not bound
        let v_acos: [f64; 2] = core::array::from_fn(|m| {
            let j = &self.acos[m];
            match (j.joint as usize).checked_sub(1) {
                Some(i) if i < 7 => v_max_rad_s[i],
                _ => f64::INFINITY,
            }
        });
        let (ac, ab) = (&self.acos[0], &self.acos[1]);
        // the least of the squared rates v_i² / q_i'² as a fraction
        // num / den, compared by cross-multiplication: one division and one
        // square root per arm angle
        let cap2 = cap_rad_s * cap_rad_s;
        for ((o, &c), &s) in out.iter_mut().zip(cos_tab).zip(sin_tab) {
            let (mut num, mut den) = (cap2, 1.0);
            for j in 0..4 {
                // q = off + atan2(u, v): q' = (u'v − uv') / (u² + v²)
                let u = at.y[0][j] * s + at.y[1][j] * c;
                let v = at.x[0][j] * s + at.x[1][j] * c + at.x[2][j];
                let u1 = at.y[0][j] * c - at.y[1][j] * s;
                let v1 = at.x[0][j] * c - at.x[1][j] * s;
                let n0 = u1 * v - u * v1;
                let d0 = u * u + v * v;
                let vd = v_atan[j] * d0;
                let (nj, dj) = if d0 > f64::MIN_POSITIVE {
                    (vd * vd, n0 * n0)
                } else {
                    (0.0, 1.0)
                };
                if nj * den < num * dj {
                    (num, den) = (nj, dj);
                }
            }
            for (j, vj) in [ac, ab].into_iter().zip(v_acos) {
                // |q| = acos(w): q'² = w'² / (1 − w²)
                let w = j.a + j.bc * c + j.bs * s;
                let w1 = j.bs * c - j.bc * s;
                let g = 1.0 - w * w;
                let (nj, dj) = if g > f64::MIN_POSITIVE {
                    (vj * vj * g, w1 * w1)
                } else {
                    (0.0, 1.0)
                };
                if nj * den < num * dj {
                    (num, den) = (nj, dj);
                }
            }
            *o = (num / den).sqrt();
        }
    }

    /// True if every joint is within its limit at the arm angle with cosine
    /// `c` and sine `s`. No alloc, no inverse trigonometry.
    #[inline(always)]
    pub fn admissible_at(&self, c: f64, s: f64) -> bool {
        self.outside_mask::<f64>(Portable, c, s) == 0
    }

    /// The joints beyond their limit at the arm angle with cosine `c` and
    /// sine `s`, as bit `joint` (1..=7) set (never an unlimited joint; NaN
    /// counts as inside for q2 and q6, as angle off for the others), the
    /// four atan joints in vectors of `L`.
    #[inline(always)]
    pub(super) fn outside_mask<L: Lanes>(&self, isa: L::Isa, c: f64, s: f64) -> u8 {
        self.outside_mask_doubt::<L>(isa, c, s).0
    }

    /// [`JointFunctions::outside_mask`], and whether a limited joint is so
    /// close to its limit there ([`NEAR_LIMIT`], or singular, or NaN) that
    /// rounding may have decided its verdict.
    #[inline(always)]
    pub(super) fn outside_mask_doubt<L: Lanes>(&self, isa: L::Isa, c: f64, s: f64) -> (u8, bool) {
        // lane j is joint 2j + 1: bit j to bit 2j + 1
        let (b, doubt) = self.atan.outside_bits::<L>(isa, c, s);
        let mut m = (((b & 1) << 1) | ((b & 2) << 2) | ((b & 4) << 3) | ((b & 8) << 4)) as u8;
        let mut doubt = doubt != 0;
        for j in &self.acos {
            let w = j.at(c, s);
            let limited = !self.unlimited[j.joint as usize - 1];
            m |= (((w < j.cos_lim) & limited) as u8) << j.joint;
            // (a NaN w is in doubt too)
            let far = (w - j.cos_lim).abs() > NEAR_LIMIT;
            doubt |= !far & limited;
        }
        (m, doubt)
    }
}
