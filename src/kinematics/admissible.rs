//! Admissible arm-angle intervals from the joint limits (Sec. 3.5, eqs. 49–59,
//! Appendices C and D).
//!
//! Joint 4 bounds r_ref (eqs. 51–53). For the other six, each joint is, along
//! the self-motion of a fixed pose and branch, one of two closed forms in
//! u = (cos λ, sin λ) (Appendix B):
//! - q2, q6: `|q| = acos(a + b_c·cλ + b_s·sλ)` (eqs. A10, A14);
//! - q1, q3, q5, q7: `q = off + atan2(y(u), x(u))` with x, y affine in u
//!   (eqs. A2, A4, A6, A8; `off` holds γ_ref or ψ_EE and the π's of eq. 29).
//!
//! Setting q = ±q^max turns either form into one equation
//! `a·sin λ + b·cos λ = d`, solved in closed form for its (at most) two
//! roots, which are the candidates λ_i^lim of eq. 56 (≤ 4 per atan joint,
//! 2 per acos joint, 20 in all). Two more candidates, not in the paper, are
//! the arm angles where the self-motion passes exactly through the shoulder
//! or wrist singularity (min |q2| = |β_ref − θ_S| or min |q6| = |β_EE − θ_W|
//! is 0): there a fixed branch's q1, q3 (q5, q7) jump by π, which can take
//! a joint beyond its limit without any root. Appendix D's printed
//! expressions are partly unreadable; these are re-derived from Appendix B and tested against
//! dense brute-force sampling. Instead of the derivative-sign test of
//! eq. 57, the arcs between consecutive candidates are classified by
//! crossings: the joints are evaluated once, at λ = π (a few
//! multiplications and one square root per joint, no inverse trigonometry,
//! in vector lanes, before the candidates are known; inside the widest arc
//! instead if a candidate or a joint's limit is too near π), and each
//! candidate toggles its own joint, since a joint crosses its limit at each
//! root of its limit equation and nowhere else.
//! At a singular pass, or where the toggles do not add up around the circle
//! (a root lost or gained to rounding), every arc is classified at its
//! midpoint instead, as are arcs narrower than the roots' rounding; that is
//! exact, since no joint crosses a limit inside an arc, and it stays right
//! at the shoulder and wrist singularities (q2 = 0, q6 = 0), where eq. 57's
//! derivatives do not exist. Both give the same sets (tested). Admissible
//! arcs are merged into maximal intervals (eq. 59), each end labelled with
//! the joint limit that bounds it.

use super::elbow::{elbow_triangle, ElbowTriangle};
use super::error::KinError;
use super::ik::Branch;
#[cfg(target_arch = "x86_64")]
use super::lanes::{Avx2Fma, Avx512, V4};
use super::lanes::{Lanes, Portable};
use super::robot::RobotModel;
use super::tsp::{ParamTrig, TaskParams};
use super::Joints;
use core::f64::consts::PI;

/// Most intervals an admissible set can hold (22 candidates bound ≤ 11 arcs).
pub const MAX_INTERVALS: usize = 11;
const MAX_EVENTS: usize = 22;

/// |β_ref − θ_S| (|β_EE − θ_W|) \[rad\] below which the self-motion passes
/// through the shoulder (wrist) singularity q2 = 0 (q6 = 0), where the
/// branch's q1, q3 (q5, q7) jump by π; the jump is then an arc end. Above
/// it, they swing continuously (however fast) and their limit roots are
/// found as usual: the root test `x cos c0 + y sin c0 > 0` needs |(x, y)|
/// well above rounding, which holds down to ~1e-12 rad.
const SINGULAR_PASS_RAD: f64 = 1e-9;

/// Magnitude that [`JointFunctions::lambda_derivatives`] reports for a
/// derivative that is infinite or undefined (a joint function through its
/// singularity): large enough to stop any λ motion that divides by it.
pub const SINGULAR_DERIVATIVE: f64 = 1e12;

/// Which limit of a joint bounds an interval end.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LimitSide {
    /// q = −q^max.
    Lower,
    /// q = +q^max.
    Upper,
}

/// The joint limit at an interval end: joint number 1..=7 and side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct JointBound {
    /// Joint number, 1-based as in the paper (1, 2, 3, 5, 6 or 7).
    pub joint: u8,
    /// Which of ±q^max.
    pub side: LimitSide,
}

/// The limit as KUKA names the joints, with an ASCII sign: `A3-` (the lower
/// limit of A3), `A5+`. The one label of the text output, the plots and the
/// diagnostics.
impl core::fmt::Display for JointBound {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let sign = if self.side == LimitSide::Upper {
            '+'
        } else {
            '-'
        };
        write!(f, "A{}{sign}", self.joint)
    }
}

/// One admissible arc `[lo_rad, hi_rad]` of the arm angle, with
/// −π ≤ lo < π and lo < hi ≤ lo + 2π (an arc across ±π has hi > π).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmAngleInterval {
    /// Start \[rad\], in [−π, π).
    pub lo_rad: f64,
    /// End \[rad\], in (lo, lo + 2π].
    pub hi_rad: f64,
    /// Limit at `lo_rad`; `None` for the whole circle.
    pub lo_bound: Option<JointBound>,
    /// Limit at `hi_rad`; `None` for the whole circle.
    pub hi_bound: Option<JointBound>,
    /// (cos, sin) of `lo_rad` and of `hi_rad`, as the limit equations gave
    /// them (eq. 56's roots are found as directions; λ is their atan2), so
    /// that the sweep evaluates μ at the ends without trigonometry.
    ends_cs: [[f64; 2]; 2],
}

impl ArmAngleInterval {
    const EMPTY: ArmAngleInterval = ArmAngleInterval {
        lo_rad: 0.0,
        hi_rad: 0.0,
        lo_bound: None,
        hi_bound: None,
        ends_cs: [[1.0, 0.0]; 2],
    };

    /// Width \[rad\].
    #[inline]
    pub fn width_rad(&self) -> f64 {
        self.hi_rad - self.lo_rad
    }

    /// (cos, sin) of `lo_rad` and of `hi_rad` (unit vectors to rounding).
    #[inline]
    pub fn ends_cos_sin(&self) -> [[f64; 2]; 2] {
        self.ends_cs
    }

    /// True for the unbounded whole circle.
    #[inline]
    pub fn is_full_circle(&self) -> bool {
        self.lo_bound.is_none() && self.hi_bound.is_none()
    }

    /// If λ (any representative) lies in the arc, its representative in
    /// `[lo_rad, hi_rad]`.
    #[inline]
    pub fn unwrap_into(&self, lambda_rad: f64) -> Option<f64> {
        let mut l = lambda_rad;
        while l < self.lo_rad {
            l += 2.0 * PI;
        }
        while l > self.lo_rad + 2.0 * PI {
            l -= 2.0 * PI;
        }
        (l <= self.hi_rad).then_some(l)
    }

    /// Signed distance \[rad\] from λ to the arc (0 inside), and the nearest
    /// point of the arc.
    pub fn nearest(&self, lambda_rad: f64) -> (f64, f64) {
        if let Some(l) = self.unwrap_into(lambda_rad) {
            return (0.0, l);
        }
        let d_lo = angle_dist(lambda_rad, self.lo_rad);
        let d_hi = angle_dist(lambda_rad, self.hi_rad);
        if d_lo <= d_hi {
            (d_lo, self.lo_rad)
        } else {
            (d_hi, self.hi_rad)
        }
    }
}

fn angle_dist(a: f64, b: f64) -> f64 {
    super::rotation::wrap_angle(a - b).abs()
}

/// The admissible arm angles of one pose on one branch: sorted, disjoint
/// intervals in fixed capacity ([`MAX_INTERVALS`]). May be empty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdmissibleSet {
    intervals: [ArmAngleInterval; MAX_INTERVALS],
    len: u8,
}

impl Default for AdmissibleSet {
    fn default() -> Self {
        AdmissibleSet {
            intervals: [ArmAngleInterval::EMPTY; MAX_INTERVALS],
            len: 0,
        }
    }
}

impl AdmissibleSet {
    /// The intervals, sorted by `lo_rad`.
    #[inline]
    pub fn intervals(&self) -> &[ArmAngleInterval] {
        &self.intervals[..self.len as usize]
    }

    /// True if no arm angle is admissible.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The whole circle, unbounded.
    pub fn full_circle() -> Self {
        let mut s = Self::default();
        s.intervals[0] = ArmAngleInterval {
            lo_rad: -PI,
            hi_rad: PI,
            lo_bound: None,
            hi_bound: None,
            ends_cs: [[-1.0, 0.0]; 2],
        };
        s.len = 1;
        s
    }

    /// Index of the interval that contains λ, if any.
    pub fn containing(&self, lambda_rad: f64) -> Option<usize> {
        self.intervals()
            .iter()
            .position(|iv| iv.unwrap_into(lambda_rad).is_some())
    }

    /// The interval nearest to λ and the nearest admissible arm angle in it.
    pub fn nearest(&self, lambda_rad: f64) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64, f64)> = None;
        for (i, iv) in self.intervals().iter().enumerate() {
            let (d, l) = iv.nearest(lambda_rad);
            if best.is_none_or(|b| d < b.1) {
                best = Some((i, d, l));
            }
        }
        best.map(|(i, _, l)| (i, l))
    }

    /// Total admissible measure \[rad\].
    pub fn total_width_rad(&self) -> f64 {
        self.intervals().iter().map(|i| i.width_rad()).sum()
    }

    /// Empties the set in place (an assignment of `default()` is built
    /// on the stack and copied by a library call).
    fn clear(&mut self) {
        for iv in &mut self.intervals {
            *iv = ArmAngleInterval::EMPTY;
        }
        self.len = 0;
    }

    fn push(&mut self, iv: ArmAngleInterval) {
        if (self.len as usize) < MAX_INTERVALS {
            self.intervals[self.len as usize] = iv;
            self.len += 1;
        }
    }
}

/// A model's joint position limits q^max − margin (eq. 49) with their sines
/// and cosines, for [`admissible_set_prepared`]: built once per model and
/// margin (a controller's are fixed) instead of in every cycle. No alloc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionLimits {
    /// q^max_i − margin \[rad\].
    pub lim_rad: [f64; 7],
    /// sin of `lim_rad`.
    pub sin_lim: [f64; 7],
    /// cos of `lim_rad`.
    pub cos_lim: [f64; 7],
    /// q^max_i ≥ π: the joint never bounds λ.
    pub unlimited: [bool; 7],
}

impl PositionLimits {
    /// The limits of `robot` tightened by `margin_rad`.
    pub fn new(robot: &RobotModel, margin_rad: f64) -> Self {
        let lim_rad = core::array::from_fn(|j| robot.limits.position_rad[j] - margin_rad);
        let sc: [(f64, f64); 7] = core::array::from_fn(|j| super::trig::sin_cos_any(lim_rad[j]));
        PositionLimits {
            lim_rad,
            sin_lim: sc.map(|v| v.0),
            // as the acos joints' test always did: libm's cosine
            cos_lim: core::array::from_fn(|j| {
                if j == 1 || j == 5 {
                    lim_rad[j].cos()
                } else {
                    sc[j].1
                }
            }),
            unlimited: core::array::from_fn(|j| robot.limits.position_rad[j] >= PI),
        }
    }
}

/// Joint of lane j of [`AtanJoints`]: q1, q3, q5, q7.
const ATAN_JOINT: [u8; 4] = [1, 3, 5, 7];

/// The four joints `q = off + atan2(y·(sλ, cλ), x·(sλ, cλ, 1))`, |q| ≤
/// lim (eqs. A2, A4, A6, A8: y has no constant term), lane j joint
/// [`ATAN_JOINT`]`[j]`: arrays per quantity, so that the four joints'
/// tests and limit equations run as one vector each.
#[derive(Clone, Copy, Debug)]
struct AtanJoints {
    /// y's coefficients of sλ and cλ: `y[k][j]`.
    y: [[f64; 4]; 2],
    /// x's coefficients of sλ, cλ and 1.
    x: [[f64; 4]; 3],
    off: [f64; 4],
    cos_off: [f64; 4],
    sin_off: [f64; 4],
    lim: [f64; 4],
    cos_lim: [f64; 4],
    sin_lim: [f64; 4],
    /// Bit j: |wrap(off)| ≤ lim, the verdict where (x, y) = 0 and the
    /// angle is off.
    off_inside: u32,
    /// Bit j: position limit < π (a limit ≥ π never bounds).
    limited: u32,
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
struct AcosJoint {
    a: f64,
    bc: f64,
    bs: f64,
    cos_lim: f64,
    /// Position limit ≥ π: never bounds.
    unlimited: bool,
    joint: u8,
    side: LimitSide,
}

/// The six λ-dependent joints of one pose and branch, in closed form.
#[derive(Clone, Copy, Debug)]
pub struct JointFunctions {
    atan: AtanJoints,
    acos: [AcosJoint; 2],
    unlimited: [bool; 7],
    /// (cos λ, sin λ) where the self-motion passes through q2 = 0, resp.
    /// q6 = 0 (within [`SINGULAR_PASS_RAD`]).
    singular_pass: [Option<(f64, f64)>; 2],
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
    /// [`super::tsp::project_with_trig`]). No alloc.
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
    /// Tested against central differences of [`super::ik::ik`]. No alloc.
    pub fn lambda_derivatives(&self, lambda_rad: f64) -> [Joints; 3] {
        let (s, c) = super::trig::sin_cos_any(lambda_rad);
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
    fn first_violation(&self, c: f64, s: f64) -> Option<JointBound> {
        let at = &self.atan;
        for (j, &joint) in ATAN_JOINT.iter().enumerate() {
            if self.unlimited[joint as usize - 1] {
                continue;
            }
            let (x, y) = at.xy(j, c, s);
            let q = super::rotation::wrap_angle(at.off[j] + y.atan2(x));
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
            let q = super::rotation::wrap_angle(at.off[j] + y.atan2(x));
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
    fn outside_mask<L: Lanes>(&self, isa: L::Isa, c: f64, s: f64) -> u8 {
        self.outside_mask_doubt::<L>(isa, c, s).0
    }

    /// [`JointFunctions::outside_mask`], and whether a limited joint is so
    /// close to its limit there ([`NEAR_LIMIT`], or singular, or NaN) that
    /// rounding may have decided its verdict.
    #[inline(always)]
    fn outside_mask_doubt<L: Lanes>(&self, isa: L::Isa, c: f64, s: f64) -> (u8, bool) {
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

    /// Classifies the arcs between the sorted candidates `ev` (arc i runs
    /// from `ev[i]` to `ev[i + 1]`, cyclically; `width` their widths) into
    /// `adm` by crossings: the joints are evaluated once, inside one arc,
    /// and each candidate after it toggles its own joint, since a joint
    /// crosses its limit at each root of its limit equation and nowhere
    /// else (a tangency gives a double root: two toggles). The arc is the
    /// one across ±π, whose joints `at_pi` holds (`outside_mask_doubt` at
    /// λ = π, computed before the candidates are known), unless a
    /// candidate lies within [`NARROW_ARC_RAD`] of ±π or a joint is in
    /// doubt at π (at a tangency to its limit, where rounding may lose the
    /// double root): then the widest arc, at its midpoint. Valid only
    /// without singular passes, where a joint jumps instead. Around the
    /// circle every joint must toggle an even number of times; if not (a
    /// root lost or gained to rounding) it returns false and `adm` is to
    /// be ignored. No alloc.
    #[inline(always)]
    fn classify_by_crossings<L: Lanes>(
        &self,
        isa: L::Isa,
        ev: &[Event],
        width: &[f64],
        adm: &mut [bool],
        at_pi: (u8, bool),
    ) -> bool {
        let n = ev.len().min(width.len()).min(adm.len());
        if n == 0 {
            return false;
        }
        let next = |i: usize| if i + 1 < n { i + 1 } else { 0 };
        // λ = π lies inside the last arc (ev[n − 1] to ev[0] + 2π; λ of a
        // candidate is in [−π, π])
        let clear =
            (ev[0].lam + PI >= NARROW_ARC_RAD) & (PI - ev[n - 1].lam >= NARROW_ARC_RAD) & !at_pi.1;
        let (w0, start) = if clear {
            (n - 1, at_pi.0)
        } else {
            let mut w0 = 0;
            for i in 1..n {
                // a select, not a branch: which arc is widest varies from pose to pose
                w0 = core::hint::select_unpredictable(width[i] > width[w0], i, w0);
            }
            let (c, s) = arc_midpoint(&ev[w0], &ev[next(w0)], width[w0]);
            (w0, self.outside_mask::<L>(isa, c, s))
        };
        let mut out = start;
        let mut i = w0;
        for _ in 0..n {
            // An arc this narrow lies within the rounding of its ends' roots
            // (near a tangency, or where two joints reach limits together),
            // where the crossings' verdict and the midpoint's can differ:
            // the midpoint's is taken, as elsewhere in this module.
            adm[i] = if width[i] < NARROW_ARC_RAD {
                let (c, s) = arc_midpoint(&ev[i], &ev[next(i)], width[i]);
                self.outside_mask::<L>(isa, c, s) == 0
            } else {
                out == 0
            };
            i = next(i);
            out ^= 1u8 << (ev[i].bound.joint & 7);
        }
        out == start
    }

    /// The candidates into `out` (see [`sorted_by_lambda`]); returns their
    /// number.
    #[inline(always)]
    fn events<L: Lanes>(&self, isa: L::Isa, out: &mut Candidates) -> usize {
        // Every limit equation a·sλ + b·cλ = d in a lane of its own, solved
        // in vectors of `L`: lanes 0..4 the atan joints' upper limits, 4..8
        // their lower ones, 8 and 9 the acos joints, 10 and 11 none (all
        // zero: no root). An atan joint's root is its limit only where
        // x·cos c0 + y·sin c0 > 0, a form p·(sλ, cλ, 1) per lane (at the
        // other root the angle is c0 + π); an acos lane has p = (0, 0, 1).
        const LN: usize = 12;
        let at = &self.atan;
        let (mut a, mut b, mut d) = ([0.0; LN], [0.0; LN], [0.0; LN]);
        let mut p = [[0.0; LN]; 3];
        for (side, sign) in [1.0, -1.0].into_iter().enumerate() {
            let mut g = 0;
            while g < 4 {
                debug_assert!(g + L::N <= 4 && 4 * side + g + L::N <= 8);
                // SAFETY: g + N ≤ 4 in the arrays read, 4·side + g + N ≤ 8
                // in those written (N divides 4: 1, 2 or 4 lanes).
                let ld = |v: &[f64; 4]| unsafe { L::load(isa, v.as_ptr().add(g), L::N) };
                // SAFETY: as above: lanes 4·side + g..4·side + g + N ≤ 8 < 12.
                let st = |v: L, to: &mut [f64; LN]| unsafe {
                    v.store(to.as_mut_ptr().add(4 * side + g), L::N)
                };
                // sin and cos of c0 = ±lim − off, by the angle-difference identities
                let sl = ld(&at.sin_lim).mul(L::splat(isa, sign));
                let (cl, so, co) = (ld(&at.cos_lim), ld(&at.sin_off), ld(&at.cos_off));
                let (sc, cc) = (sl.mul_add(co, cl.mul(so).neg()), cl.mul_add(co, sl.mul(so)));
                // atan2(y, x) = c0  ⇔  y cos c0 − x sin c0 = 0  ∧  x cos c0 + y sin c0 > 0
                let (x0, x1, x2) = (ld(&at.x[0]), ld(&at.x[1]), ld(&at.x[2]));
                let (y0, y1) = (ld(&at.y[0]), ld(&at.y[1]));
                st(y0.mul_add(cc, x0.mul(sc).neg()), &mut a);
                st(y1.mul_add(cc, x1.mul(sc).neg()), &mut b);
                st(x2.mul(sc), &mut d);
                st(x0.mul_add(cc, y0.mul(sc)), &mut p[0]);
                st(x1.mul_add(cc, y1.mul(sc)), &mut p[1]);
                st(x2.mul(cc), &mut p[2]);
                g += L::N;
            }
        }
        for (t, j) in (8..10).zip(&self.acos) {
            (a[t], b[t], d[t]) = (j.bs, j.bc, j.cos_lim - j.a);
            p[2][t] = 1.0;
        }
        // lanes with a limit: bit t
        let limited = at.limited
            | (at.limited << 4)
            | (((!self.acos[0].unlimited as u32) | ((!self.acos[1].unlimited as u32) << 1)) << 8);
        // both roots of each lane, and whether each is kept (bit t)
        let mut root = [[0.0; LN]; 4];
        let mut keep = [0u32; 2];
        let mut g = 0;
        while g < LN {
            debug_assert!(g + L::N <= LN);
            // SAFETY: g + N ≤ 12 (N divides 4, so 12): every lane read or
            // written is in the arrays.
            let ld = |v: &[f64; LN]| unsafe { L::load(isa, v.as_ptr().add(g), L::N) };
            let (a, b, d) = (ld(&a), ld(&b), ld(&d));
            let ([(c1, s1), (c2, s2)], ok) = solve_linear_trig_lanes(a, b, d);
            let (p0, p1, p2) = (ld(&p[0]), ld(&p[1]), ld(&p[2]));
            let zero = L::splat(isa, 0.0);
            keep[0] |= (ok & p0.mul_add(s1, p1.mul_add(c1, p2)).gt_mask(zero)) << g;
            keep[1] |= (ok & p0.mul_add(s2, p1.mul_add(c2, p2)).gt_mask(zero)) << g;
            for (k, v) in [c1, s1, c2, s2].into_iter().enumerate() {
                // SAFETY: as above.
                unsafe { v.store(root[k].as_mut_ptr().add(g), L::N) };
            }
            g += L::N;
        }
        let keep = [keep[0] & limited, keep[1] & limited];
        // Appended in joint order (upper, then lower limit), each root
        // written and kept only if it passes its tests, which go either way
        // from pose to pose (a branch on them mispredicts). At most 20
        // roots: out[n] is always in bounds.
        let mut n = 0;
        let mut push = |t: usize, bound: JointBound| {
            for r in 0..2 {
                let i = n.min(MAX_EVENTS - 1);
                (out.c[i], out.s[i], out.bound[i]) = (root[2 * r][t], root[2 * r + 1][t], bound);
                n += ((keep[r] >> t) & 1) as usize;
            }
        };
        for (j, &joint) in ATAN_JOINT.iter().enumerate() {
            for (t, side) in [(j, LimitSide::Upper), (j + 4, LimitSide::Lower)] {
                push(t, JointBound { joint, side });
            }
        }
        for (t, j) in (8..10).zip(&self.acos) {
            push(
                t,
                JointBound {
                    joint: j.joint,
                    side: j.side,
                },
            );
        }
        for (k, sp) in self.singular_pass.iter().enumerate() {
            let pair = if k == 0 { [1u8, 3] } else { [5, 7] };
            if let Some((c, s)) = *sp {
                if n < MAX_EVENTS && pair.iter().any(|&j| !self.unlimited[j as usize - 1]) {
                    (out.c[n], out.s[n]) = (c, s);
                    // relabelled from the adjacent inadmissible arc
                    out.bound[n] = JointBound {
                        joint: pair[1],
                        side: LimitSide::Upper,
                    };
                    out.singular |= 1 << n;
                    n += 1;
                }
            }
        }
        n
    }
}
/// A candidate λ where one joint reaches one of its limits, or where a
/// branch's q1, q3 or q5, q7 jump by π at a singular pass (`singular`).
#[derive(Clone, Copy, Debug)]
struct Event {
    lam: f64,
    c: f64,
    s: f64,
    bound: JointBound,
    singular: bool,
}

impl Event {
    /// All-zero bits, so that arrays of it are set by plain vector stores.
    const ZERO: Event = Event {
        lam: 0.0,
        c: 0.0,
        s: 0.0,
        bound: JointBound {
            joint: 0,
            side: LimitSide::Lower,
        },
        singular: false,
    };
}

/// Lanes of the candidates' vector loops in [`sorted_by_lambda`].
const EV_LANES: usize = 4;
/// [`MAX_EVENTS`] rounded up to whole vectors of [`EV_LANES`].
const EV_PADDED: usize = MAX_EVENTS.div_ceil(EV_LANES) * EV_LANES;

/// The candidates as [`JointFunctions::events`] finds them, in arrays (so
/// that their λ are computed in whole vectors), unsorted. Slots from the
/// count on are unused.
struct Candidates {
    /// cos λ.
    c: [f64; EV_PADDED],
    /// sin λ.
    s: [f64; EV_PADDED],
    /// The joint limit each one is a root of.
    bound: [JointBound; EV_PADDED],
    /// Bit i set: candidate i is a singular pass.
    singular: u32,
}

/// The candidates `raw[..n]` with λ filled in, sorted by λ into `out[..n]`
/// (returns `n`, at most [`MAX_EVENTS`]); equal λ keep their order, as in
/// a stable sort.
///
/// Without a branch that depends on the data: λ by the branch-free atan2
/// (the directions are unit vectors) in whole vectors, and each
/// candidate's place is its rank, the number of candidates before it in
/// (λ, index) order, counted by vector compares: a comparison sort's
/// branches would go either way from pose to pose. Slots of `raw` from `n`
/// on are read but ignored.
#[inline(always)]
fn sorted_by_lambda(raw: &Candidates, n: usize, out: &mut [Event; MAX_EVENTS]) -> usize {
    let n = n.min(MAX_EVENTS);
    let chunks = n.div_ceil(EV_LANES);
    // λ, and +∞ beyond n, so that those slots rank after every candidate
    let mut key = [f64::INFINITY; EV_PADDED];
    for k in 0..chunks {
        for l in 0..EV_LANES {
            let i = k * EV_LANES + l;
            let lam = super::trig::atan2_nonzero_fma(raw.s[i], raw.c[i]);
            key[i] = if i < n { lam } else { f64::INFINITY };
        }
    }
    // rank[i] = #{j : (λ_j, j) < (λ_i, i)}, one candidate j at a time
    // against whole vectors of i; in f64, indices included, since LLVM
    // packs boolean lanes through scalar code
    let index: [f64; EV_PADDED] = core::array::from_fn(|i| i as f64);
    let mut rank = [0.0f64; EV_PADDED];
    for j in 0..n {
        let (kj, jf) = (key[j], j as f64);
        for k in 0..chunks {
            for l in 0..EV_LANES {
                let i = k * EV_LANES + l;
                let before = (kj < key[i]) | ((kj == key[i]) & (jf < index[i]));
                rank[i] += if before { 1.0 } else { 0.0 };
            }
        }
    }
    for i in 0..n {
        // The rank as an integer from the low mantissa bits of 2^52 + rank
        // (exact for 0 ≤ rank < 2^52), not by `as`, whose saturating
        // conversion to usize costs ~10 instructions here. The ranks are a
        // permutation of 0..n (no λ is NaN: the directions are finite); the
        // bound only keeps the index in range regardless.
        let r = ((rank[i] + 4_503_599_627_370_496.0).to_bits() & 0xff) as usize;
        out[r.min(MAX_EVENTS - 1)] = Event {
            lam: key[i],
            c: raw.c[i],
            s: raw.s[i],
            bound: raw.bound[i],
            singular: raw.singular & (1 << i) != 0,
        };
    }
    n
}

/// A joint within this of its limit in cos q (x/ρ for an atan joint: q
/// within 1e-12/sin(limit) rad) has its verdict at the crossings' start
/// point in doubt (see [`JointFunctions::classify_by_crossings`]): far
/// above rounding (~1e-16), and met only at a tangency to the limit or in
/// a constructed pose.
const NEAR_LIMIT: f64 = 1e-12;

/// Arcs narrower than this \[rad\] are classified at their midpoint even
/// by crossings (see [`JointFunctions::classify_by_crossings`]).
const NARROW_ARC_RAD: f64 = 1e-6;

/// k mod n for k < 2n, by a compare instead of an integer division (which
/// takes ~15 cycles and sits on the arc walk's and the peak bookkeeping's
/// paths).
#[inline(always)]
pub(crate) fn below(k: usize, n: usize) -> usize {
    debug_assert!(k < 2 * n);
    if k >= n {
        k - n
    } else {
        k
    }
}

/// The middle direction (cos, sin) of the arc of width `w` \[rad\] from
/// candidate `a` to candidate `b`: the normalized sum of their directions
/// (negated for arcs wider than π), no trigonometry except near w = π,
/// where that sum vanishes.
#[inline(always)]
fn arc_midpoint(a: &Event, b: &Event, w: f64) -> (f64, f64) {
    let (sc, ss) = (a.c + b.c, a.s + b.s);
    let norm = (sc * sc + ss * ss).sqrt();
    if (w - PI).abs() > 1e-3 && norm > 1e-6 {
        let k = if w < PI { 1.0 / norm } else { -1.0 / norm };
        (sc * k, ss * k)
    } else {
        let (s, c) = super::trig::sin_cos(a.lam + 0.5 * w);
        (c, s)
    }
}

/// Roots (cos λ, sin λ) of `a·sin λ + b·cos λ = d` (equal at tangency) per
/// lane, and whether they exist (bit i for lane i); computed either way,
/// without a branch.
#[inline(always)]
fn solve_linear_trig_lanes<L: Lanes>(a: L, b: L, d: L) -> ([(L, L); 2], u32) {
    let isa = a.isa();
    let r2 = a.mul_add(a, b.mul(b));
    let disc = d.neg().mul_add(d, r2);
    let ok = r2.ge_mask(L::splat(isa, 1e-24)) & disc.ge_mask(L::splat(isa, 0.0));
    let k = disc.max(L::splat(isa, 0.0)).sqrt();
    let inv = L::splat(isa, 1.0).div(r2); // one division for the four quotients
    let (bd, ad) = (b.mul(d), a.mul(d));
    (
        [
            (a.mul_add(k, bd).mul(inv), b.neg().mul_add(k, ad).mul(inv)),
            (a.neg().mul_add(k, bd).mul(inv), b.mul_add(k, ad).mul(inv)),
        ],
        ok,
    )
}

/// The admissible set 𝒜 of eq. 50 for pose p on `branch`, with every limit
/// tightened by `margin_rad` ≥ 0.
///
/// Errors: [`KinError::OutOfReach`] / [`KinError::TooClose`] if r_ref has no
/// elbow triangle, [`KinError::ElbowLimit`] if |q4| exceeds its limit
/// (eqs. 52–53), [`KinError::NonFinite`]. An empty set is `Ok` and
/// [`AdmissibleSet::is_empty`]. No alloc.
pub fn admissible_set(
    robot: &RobotModel,
    p: &TaskParams,
    branch: Branch,
    margin_rad: f64,
) -> Result<AdmissibleSet, KinError> {
    if !(p.is_finite() && margin_rad.is_finite()) {
        return Err(KinError::NonFinite);
    }
    let tri = elbow_triangle(robot, p.r_ref_m)?;
    Ok(admissible_set_with(robot, p, &tri, branch, margin_rad)?.0)
}

/// As [`admissible_set`] with a precomputed triangle; also returns the joint
/// functions for reuse. No alloc.
pub fn admissible_set_with(
    robot: &RobotModel,
    p: &TaskParams,
    tri: &ElbowTriangle,
    branch: Branch,
    margin_rad: f64,
) -> Result<(AdmissibleSet, JointFunctions), KinError> {
    admissible_set_prepared(
        &PositionLimits::new(robot, margin_rad),
        p,
        &p.trig(),
        tri,
        branch,
    )
}

/// As [`admissible_set_with`], from prepared limits and the sines and
/// cosines of p's angles (see [`JointFunctions::from_parts`]): the form for
/// a control cycle. Runs as AVX-512 or AVX2 code (with FMA) when the CPU
/// has it (detected at run time), else portable code, with the same
/// results bit for bit (the fused operations are explicit `mul_add`s,
/// which libm computes in the portable build). No alloc.
#[inline]
pub fn admissible_set_prepared(
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
) -> Result<(AdmissibleSet, JointFunctions), KinError> {
    let mut set = AdmissibleSet::default();
    let mut jf = JointFunctions::ZERO;
    admissible_set_into(limits, p, trig, tri, branch, &mut set, &mut jf)?;
    Ok((set, jf))
}

/// As [`admissible_set_prepared`], written into `set` and `jf` instead of
/// returned, so that a caller with its own storage (a control loop) gets the
/// ~0.8 kB result without a copy (a returned one is copied twice, by
/// library calls). `jf` may hold any joint functions (from an earlier call,
/// or [`JointFunctions::new`]); it is overwritten. On `Err`, `set` is empty
/// and `jf` is unchanged. No alloc.
pub fn admissible_set_into(
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf: &mut JointFunctions,
) -> Result<(), KinError> {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(isa) = Avx512::detect() {
            // SAFETY: `isa` exists, so detection found AVX-512F, AVX2 and
            // FMA, the features `admissible_set_avx512` is compiled with.
            return unsafe { admissible_set_avx512(isa, limits, p, trig, tri, branch, set, jf) };
        }
        if let Some(isa) = Avx2Fma::detect() {
            // SAFETY: `isa` exists, so detection found AVX2 and FMA, the
            // features `admissible_set_avx2` is compiled with.
            return unsafe { admissible_set_avx2(isa, limits, p, trig, tri, branch, set, jf) };
        }
    }
    admissible_set_lanes::<true, f64>(Portable, limits, p, trig, tri, branch, set, jf)
}

// Compiled per target so that the joints' tests and limit equations and
// the candidates' atan2 run as vector code (in four lanes with AVX-512 too:
// the joints' vectors hold four values).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn admissible_set_avx512(
    isa: Avx512,
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf: &mut JointFunctions,
) -> Result<(), KinError> {
    admissible_set_lanes::<true, V4>(isa.avx2_fma(), limits, p, trig, tri, branch, set, jf)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
fn admissible_set_avx2(
    isa: Avx2Fma,
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf: &mut JointFunctions,
) -> Result<(), KinError> {
    admissible_set_lanes::<true, V4>(isa, limits, p, trig, tri, branch, set, jf)
}

/// The admissible set, the joints' vector work in lanes of `L`, whose
/// token `isa` proves the CPU runs them (vector code inside a function
/// compiled with `L`'s features; `f64` is the portable code). `CROSSINGS`
/// = false classifies every arc at its midpoint (the reference of the
/// default, by crossings, in tests).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn admissible_set_lanes<const CROSSINGS: bool, L: Lanes>(
    isa: L::Isa,
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf_out: &mut JointFunctions,
) -> Result<(), KinError> {
    set.clear();
    if !limits.unlimited[3] && tri.q4_abs_rad > limits.lim_rad[3] {
        return Err(KinError::ElbowLimit);
    }
    *jf_out = JointFunctions::from_parts(limits, p, trig, tri, branch);
    let jf = &*jf_out;
    // the joints at λ = π, for the crossings: independent of the
    // candidates, so it runs alongside their search and sort
    let at_pi = jf.outside_mask_doubt::<L>(isa, -1.0, 0.0);
    // (initialized by plain vector stores; only the slots that `events`
    // fills are used)
    let mut raw = Candidates {
        c: [0.0; EV_PADDED],
        s: [0.0; EV_PADDED],
        bound: [Event::ZERO.bound; EV_PADDED],
        singular: 0,
    };
    let n = jf.events::<L>(isa, &mut raw);
    let mut ev = [Event::ZERO; MAX_EVENTS];
    let n = sorted_by_lambda(&raw, n, &mut ev);
    let ev = &ev[..n];
    if ev.is_empty() {
        if jf.admissible_at(1.0, 0.0) {
            *set = AdmissibleSet::full_circle();
        }
        return Ok(());
    }
    // Arcs between consecutive candidates (cyclic); arc i runs ev[i] → ev[i+1].
    let mut width = [0.0; MAX_EVENTS];
    for i in 0..n {
        width[i] = if i + 1 < n {
            ev[i + 1].lam - ev[i].lam
        } else {
            ev[0].lam + 2.0 * PI - ev[i].lam
        };
    }
    let mut adm = [false; MAX_EVENTS];
    let (mut mid_c, mut mid_s) = ([0.0; MAX_EVENTS], [0.0; MAX_EVENTS]);
    let singular = jf.singular_pass.iter().any(Option::is_some);
    // By crossings (one evaluation of the joints), else, at a singular pass
    // or if the crossings do not add up, each arc at its midpoint.
    if !CROSSINGS
        || singular
        || !jf.classify_by_crossings::<L>(isa, ev, &width[..n], &mut adm[..n], at_pi)
    {
        for i in 0..n {
            let b = if i + 1 < n { &ev[i + 1] } else { &ev[0] };
            (mid_c[i], mid_s[i]) = arc_midpoint(&ev[i], b, width[i]);
        }
        for i in 0..n {
            adm[i] = jf.admissible_at(mid_c[i], mid_s[i]);
        }
    }
    // Zero-width arcs (coincident candidates) neither split nor extend an interval.
    const ZERO_WIDTH: f64 = 1e-14;
    let real = |i: usize| width[i] > ZERO_WIDTH;
    let Some(start) = (0..n).find(|&i| real(i) && !adm[i]) else {
        *set = AdmissibleSet::full_circle();
        return Ok(());
    };
    // Walk once around from the first inadmissible arc; the walk ends on that
    // arc again, which closes the last open run.
    // An end at a singular pass takes the label of the joint that the
    // jump puts beyond its limit, seen at the adjacent inadmissible arc.
    let label = |e: &Event, bad_arc: usize| {
        if e.singular {
            jf.first_violation(mid_c[bad_arc], mid_s[bad_arc])
                .unwrap_or(e.bound)
        } else {
            e.bound
        }
    };
    let mut run_lo: Option<(f64, JointBound, [f64; 2])> = None;
    let mut last_bad = start;
    for step in 1..=n {
        let idx = start + step;
        let i = below(idx, n);
        if !real(i) {
            continue;
        }
        let lam = ev[i].lam + if idx >= n { 2.0 * PI } else { 0.0 };
        if adm[i] {
            if run_lo.is_none() {
                run_lo = Some((lam, label(&ev[i], last_bad), [ev[i].c, ev[i].s]));
            }
        } else {
            last_bad = i;
            if let Some((lo, lo_b, lo_cs)) = run_lo.take() {
                set.push(make_interval(
                    (lo, lo_b, lo_cs),
                    (lam, label(&ev[i], i), [ev[i].c, ev[i].s]),
                ));
            }
        }
    }
    let k = set.len as usize;
    let iv = &mut set.intervals[..k];
    for i in 1..k {
        let mut j = i;
        while j > 0 && iv[j - 1].lo_rad > iv[j].lo_rad {
            iv.swap(j - 1, j);
            j -= 1;
        }
    }
    Ok(())
}

/// An interval from its ends: (λ, bound, (cos λ, sin λ)) each.
fn make_interval(
    (lo, lo_b, lo_cs): (f64, JointBound, [f64; 2]),
    (hi, hi_b, hi_cs): (f64, JointBound, [f64; 2]),
) -> ArmAngleInterval {
    // normalize lo into [−π, π), keep the width
    let w = hi - lo;
    let mut l = lo;
    while l >= PI {
        l -= 2.0 * PI;
    }
    while l < -PI {
        l += 2.0 * PI;
    }
    ArmAngleInterval {
        lo_rad: l,
        hi_rad: l + w,
        lo_bound: Some(lo_b),
        hi_bound: Some(hi_b),
        ends_cs: [lo_cs, hi_cs],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_pose(rng: &mut impl Rng, robot: &RobotModel) -> TaskParams {
        let (lo, hi) = super::super::sampling::r_ref_range_m(robot);
        TaskParams {
            r_ref_m: rng.gen_range(lo..hi),
            gamma_ref_rad: rng.gen_range(-3.2..3.2),
            beta_ref_rad: rng.gen_range(0.0..3.2),
            gamma_ee_rad: rng.gen_range(-3.2..3.2),
            beta_ee_rad: rng.gen_range(0.0..3.2),
            psi_ee_rad: rng.gen_range(-3.2..3.2),
        }
    }

    /// The rank sort against the standard library's stable sort, on
    /// candidate sets of every size with exact ties (repeated directions,
    /// ±0 and ±π among them), each candidate tagged by its index.
    #[test]
    fn candidates_sort_as_a_stable_sort_does() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let special = [0.0, -0.0, PI, -PI, 1.0, -1.0];
        for k in 0..20_000 {
            let n = k % (MAX_EVENTS + 1);
            let mut raw = Candidates {
                c: [0.0; EV_PADDED],
                s: [0.0; EV_PADDED],
                bound: [Event::ZERO.bound; EV_PADDED],
                singular: rng.gen::<u32>() & ((1 << MAX_EVENTS) - 1),
            };
            for i in 0..n {
                let lam = match rng.gen_range(0..4) {
                    // a copy of an earlier candidate: an exact tie
                    0 if i > 0 => {
                        let j = rng.gen_range(0..i);
                        raw.c[i] = raw.c[j];
                        raw.s[i] = raw.s[j];
                        None
                    }
                    1 => Some(special[rng.gen_range(0..special.len())]),
                    _ => Some(rng.gen_range(-PI..PI)),
                };
                if let Some(l) = lam {
                    (raw.s[i], raw.c[i]) = l.sin_cos();
                    // −0: sin −0 = −0, so the tie with +0 is exact in λ
                }
                raw.bound[i] = JointBound {
                    joint: i as u8,
                    side: LimitSide::Upper,
                };
            }
            // unused slots hold junk, which must not matter
            for i in n..EV_PADDED {
                (raw.c[i], raw.s[i]) = (rng.gen_range(-1.0..1.0), f64::NAN);
            }
            let mut want: Vec<(f64, u8, bool)> = (0..n)
                .map(|i| {
                    let lam = crate::kinematics::trig::atan2_nonzero_fma(raw.s[i], raw.c[i]);
                    (lam, i as u8, raw.singular & (1 << i) != 0)
                })
                .collect();
            want.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
            let mut out = [Event::ZERO; MAX_EVENTS];
            assert_eq!(sorted_by_lambda(&raw, n, &mut out), n);
            let got: Vec<(f64, u8, bool)> = out[..n]
                .iter()
                .map(|e| (e.lam, e.bound.joint, e.singular))
                .collect();
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    g.0.to_bits() == w.0.to_bits() && g.1 == w.1 && g.2 == w.2,
                    "n = {n}: {got:?} against {want:?}"
                );
            }
            for e in &out[..n] {
                let i = e.bound.joint as usize;
                assert_eq!(
                    (e.c.to_bits(), e.s.to_bits()),
                    (raw.c[i].to_bits(), raw.s[i].to_bits())
                );
            }
        }
    }

    #[test]
    fn interval_end_directions_are_those_of_their_angles() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut ends = 0;
        for k in 0..4000 {
            let p = random_pose(&mut rng, &robot);
            let Ok(set) = admissible_set(&robot, &p, Branch::ALL[k % 8], [0.0, 0.05][k % 2]) else {
                continue;
            };
            for iv in set.intervals() {
                let [lo, hi] = iv.ends_cos_sin();
                for ([c, s], lam) in [(lo, iv.lo_rad), (hi, iv.hi_rad)] {
                    let (ws, wc) = lam.sin_cos();
                    assert!(
                        (c - wc).abs() < 1e-12 && (s - ws).abs() < 1e-12,
                        "case {k}: ({c}, {s}) at λ = {lam}"
                    );
                    ends += !iv.is_full_circle() as usize;
                }
            }
        }
        assert!(ends > 2000, "{ends}");
    }

    /// Classifying the arcs by crossings gives the sets that classifying
    /// every arc at its midpoint gives, on all branches, with and without a
    /// margin, on the three presets and on a robot with two joints
    /// unlimited; among the cases, limits met right at λ = ±π, where the
    /// crossings start from another arc.
    #[test]
    fn crossings_classify_as_the_midpoints_do() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(47);
        let mut partly = RobotModel::kuka_iiwa14_r820();
        partly.limits.position_rad[0] = PI; // q1 unlimited
        partly.limits.position_rad[5] = PI; // q6 unlimited
        let robots = [
            RobotModel::kuka_iiwa14_r820(),
            RobotModel::kuka_iiwa7_r800(),
            RobotModel::kuka_lwr4plus(),
            partly,
        ];
        let (mut compared, mut bounded, mut at_pi) = (0, 0, 0);
        for k in 0..200_000 {
            let robot = &robots[k % 4];
            let (b, m) = (Branch::ALL[(k / 4) % 8], [0.0, 0.05][(k / 32) % 2]);
            // Every other pose from joints with one or two of them exactly at
            // a limit (less the margin): candidates at a configuration's own
            // λ, coincident ones when two joints are at limits together.
            let p = if k % 8 < 4 {
                random_pose(&mut rng, robot)
            } else {
                let mut q = Joints::from_fn(|i, _| {
                    let l = robot.limits.position_rad[i].min(3.0);
                    rng.gen_range(-l..l)
                });
                for _ in 0..rng.gen_range(1..=2) {
                    let i = [0, 1, 2, 4, 5, 6][rng.gen_range(0..6)];
                    let l = robot.limits.position_rad[i] - m;
                    q[i] = if rng.gen_bool(0.5) { l } else { -l };
                }
                let t = super::super::reference::chain(robot, &q).t_base_tcp;
                match super::super::tsp::project(robot, &t, 0.0) {
                    Ok(p) => p,
                    Err(_) => continue,
                }
            };
            let Ok(tri) = elbow_triangle(robot, p.r_ref_m) else {
                continue;
            };
            let (mut lim, trig) = (PositionLimits::new(robot, m), p.trig());
            if k % 8 == 3 {
                // one joint's limit set to its angle at λ = π − δ: a
                // candidate at (or within δ of) ±π
                let d = [0.0, 1e-9, 3e-7, -3e-7][(k / 8) % 4];
                let i = [0, 1, 2, 4, 5, 6][(k / 32) % 6];
                if let Ok(q) = super::super::ik::ik(robot, &p, PI - d, b) {
                    let l = q[i].abs();
                    if l > 0.1 && l < 3.0 {
                        let (sn, cs) = l.sin_cos();
                        (lim.lim_rad[i], lim.sin_lim[i], lim.cos_lim[i]) = (l, sn, cs);
                        lim.unlimited[i] = false;
                    }
                }
            }
            let run = |crossings: bool| {
                let (mut set, mut jf) = (AdmissibleSet::default(), JointFunctions::ZERO);
                let r = if crossings {
                    admissible_set_lanes::<true, f64>(
                        Portable, &lim, &p, &trig, &tri, b, &mut set, &mut jf,
                    )
                } else {
                    admissible_set_lanes::<false, f64>(
                        Portable, &lim, &p, &trig, &tri, b, &mut set, &mut jf,
                    )
                };
                r.map(|()| set)
            };
            let want = run(false);
            assert_eq!(run(true), want, "case {k}");
            compared += 1;
            at_pi += want.as_ref().is_ok_and(|s| {
                s.intervals().iter().any(|iv| {
                    !iv.is_full_circle()
                        && [iv.lo_rad, iv.hi_rad]
                            .iter()
                            .any(|e| PI - e.abs() < NARROW_ARC_RAD)
                })
            }) as usize;
            bounded +=
                want.is_ok_and(|s| !s.is_empty() && !s.intervals()[0].is_full_circle()) as usize;
        }
        assert!(
            compared > 150_000 && bounded > 50_000 && at_pi > 2000,
            "{compared} {bounded} {at_pi}"
        );
    }

    /// The joints' limit tests (`outside_mask`, four of them in vector
    /// lanes) against the joint angles of IK, per joint, on all branches
    /// and on a robot with two joints unlimited.
    #[test]
    fn joint_tests_match_the_angles_of_ik() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let limited = RobotModel::kuka_iiwa14_r820();
        let mut partly = limited.clone();
        partly.limits.position_rad[2] = PI; // q3 unlimited
        partly.limits.position_rad[5] = PI; // q6 unlimited
        let margin = 0.01;
        let (mut ins, mut outs) = ([0; 7], [0; 7]);
        for k in 0..20_000 {
            let robot = if k % 2 == 0 { &limited } else { &partly };
            let p = random_pose(&mut rng, robot);
            let Ok(tri) = elbow_triangle(robot, p.r_ref_m) else {
                continue;
            };
            let b = Branch::ALL[k % 8];
            let jf = JointFunctions::new(robot, &p, &tri, b, margin);
            let lam = rng.gen_range(-PI..PI);
            let Ok(q) = super::super::ik::ik(robot, &p, lam, b) else {
                continue;
            };
            let (s, c) = lam.sin_cos();
            let mask = jf.outside_mask::<f64>(Portable, c, s);
            assert_eq!(jf.admissible_at(c, s), mask == 0, "case {k}");
            for i in [0, 1, 2, 4, 5, 6] {
                let lim = robot.limits.position_rad[i] - margin;
                if robot.limits.position_rad[i] >= PI {
                    assert_eq!(mask & (1 << (i + 1)), 0, "case {k}: q{} unlimited", i + 1);
                    continue;
                }
                if (q[i].abs() - lim).abs() < 1e-9 {
                    continue; // on the limit: either verdict is right
                }
                let out = q[i].abs() > lim;
                assert_eq!(
                    mask & (1 << (i + 1)) != 0,
                    out,
                    "case {k}: q{} = {}",
                    i + 1,
                    q[i]
                );
                if out {
                    outs[i] += 1;
                } else {
                    ins[i] += 1;
                }
            }
        }
        for i in [0, 1, 4, 6] {
            assert!(
                ins[i] > 1000 && outs[i] > 500,
                "q{}: {ins:?} {outs:?}",
                i + 1
            );
        }
    }

    #[test]
    // the test carries the failed call's set in the Err, to check it
    #[allow(clippy::result_large_err)]
    fn simd_paths_equal_the_portable_one_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut nonempty = 0;
        let mut errors = 0;
        // Each path writes into storage that starts as the full circle; on
        // Err it must be left empty.
        type Out = Result<AdmissibleSet, (KinError, AdmissibleSet)>;
        let call =
            |f: &dyn Fn(&mut AdmissibleSet, &mut JointFunctions) -> Result<(), KinError>| -> Out {
                let (mut set, mut jf) = (AdmissibleSet::full_circle(), JointFunctions::ZERO);
                match f(&mut set, &mut jf) {
                    Ok(()) => Ok(set),
                    Err(e) => Err((e, set)),
                }
            };
        for k in 0..4000 {
            let p = random_pose(&mut rng, &robot);
            let Ok(tri) = elbow_triangle(&robot, p.r_ref_m) else {
                continue;
            };
            let (b, m) = (Branch::ALL[k % 8], [0.0, 0.05][k % 2]);
            let (lim, trig) = (PositionLimits::new(&robot, m), p.trig());
            let want = call(&|s, j| {
                admissible_set_lanes::<true, f64>(Portable, &lim, &p, &trig, &tri, b, s, j)
            });
            if let Err((_, s)) = &want {
                assert!(s.is_empty(), "case {k}: a failed call leaves the set empty");
                errors += 1;
            }
            let got = admissible_set_with(&robot, &p, &tri, b, m).map(|r| r.0);
            assert_eq!(got, want.map_err(|e| e.0), "dispatched, case {k}");
            let got = call(&|s, j| admissible_set_into(&lim, &p, &trig, &tri, b, s, j));
            assert_eq!(got, want, "into, case {k}");
            #[cfg(target_arch = "x86_64")]
            {
                if let Some(isa) = Avx512::detect() {
                    // SAFETY: `isa` exists, so detection found AVX-512F,
                    // AVX2 and FMA.
                    let got = call(&|s, j| unsafe {
                        admissible_set_avx512(isa, &lim, &p, &trig, &tri, b, s, j)
                    });
                    assert_eq!(got, want, "avx512, case {k}");
                }
                if let Some(isa) = Avx2Fma::detect() {
                    // SAFETY: `isa` exists, so detection found AVX2 and FMA.
                    let got = call(&|s, j| unsafe {
                        admissible_set_avx2(isa, &lim, &p, &trig, &tri, b, s, j)
                    });
                    assert_eq!(got, want, "avx2, case {k}");
                }
            }
            nonempty += want.is_ok_and(|s| !s.is_empty()) as usize;
        }
        assert!(errors > 0, "no elbow-limit case among the poses");
        assert!(nonempty > 500, "{nonempty}");
    }
}
