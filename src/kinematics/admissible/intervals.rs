//! The results: arm-angle intervals, their bounding joint limits, the
//! admissible set (eq. 59), and the position limits they come from.

use crate::kinematics::robot::RobotModel;
use core::f64::consts::PI;

/// Most intervals an admissible set can hold (22 candidates bound ≤ 11 arcs).
pub const MAX_INTERVALS: usize = 11;
pub(super) const MAX_EVENTS: usize = 22;

/// |β_ref − θ_S| (|β_EE − θ_W|) \[rad\] below which the self-motion passes
/// through the shoulder (wrist) singularity q2 = 0 (q6 = 0), where the
/// branch's q1, q3 (q5, q7) jump by π; the jump is then an arc end. Above
/// it, they swing continuously (however fast) and their limit roots are
/// found as usual: the root test `x cos c0 + y sin c0 > 0` needs |(x, y)|
/// well above rounding, which holds down to ~1e-12 rad.
pub(super) const SINGULAR_PASS_RAD: f64 = 1e-9;

/// Magnitude that [`JointFunctions::lambda_derivatives`](super::JointFunctions::lambda_derivatives) reports for a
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
    pub(super) ends_cs: [[f64; 2]; 2],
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
    crate::kinematics::rotation::wrap_angle(a - b).abs()
}

/// The admissible arm angles of one pose on one branch: sorted, disjoint
/// intervals in fixed capacity ([`MAX_INTERVALS`]). May be empty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdmissibleSet {
    pub(super) intervals: [ArmAngleInterval; MAX_INTERVALS],
    pub(super) len: u8,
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
    pub(super) fn clear(&mut self) {
        for iv in &mut self.intervals {
            *iv = ArmAngleInterval::EMPTY;
        }
        self.len = 0;
    }

    pub(super) fn push(&mut self, iv: ArmAngleInterval) {
        if (self.len as usize) < MAX_INTERVALS {
            self.intervals[self.len as usize] = iv;
            self.len += 1;
        }
    }
}

/// A model's joint position limits q^max − margin (eq. 49) with their sines
/// and cosines, for [`admissible_set_prepared`](super::admissible_set_prepared): built once per model and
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
        let sc: [(f64, f64); 7] =
            core::array::from_fn(|j| crate::kinematics::trig::sin_cos_any(lim_rad[j]));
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
