//! Inverse kinematics (p, λ, branch) → q (Sec. 3.3, eqs. 29–44, App. B).
//!
//! The elbow triangle S-E-W gives q4 and the two adjoint angles; the shoulder
//! joints are the ZYZ angles of `R_b_3 = R_b_r · rot_z(λ) · rot_y(−θ_S)` (eq. 39)
//! and the wrist joints those of `R_4_7 = rot_y(−θ_W) · rot_z(−λ) · R_r_7`
//! (eq. 41). θ_S is the triangle's angle **at the shoulder** and θ_W the one
//! **at the wrist**: that is how Appendix B uses them; eqs. 35–39 swap the
//! names and lose the factor 2 and the squares (OCR), see [`elbow_triangle`].
//! Expanding these products gives exactly Appendix B, eqs. A2–A8.

pub use super::elbow::{elbow_triangle, ElbowTriangle, REACH_TOL_M};
use super::error::KinError;
use super::robot::RobotModel;
use super::rotation::{rot_y, rot_z, wrap_angle, zyz_from_matrix};
use super::tsp::TaskParams;
use super::Joints;
use core::f64::consts::PI;

/// The sign of one of q2, q4, q6 on a configuration branch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Sign {
    /// q ≥ 0.
    Pos,
    /// q < 0.
    Neg,
}

impl Sign {
    /// +1.0 or −1.0.
    #[inline]
    pub fn value(self) -> f64 {
        match self {
            Sign::Pos => 1.0,
            Sign::Neg => -1.0,
        }
    }
    fn of(q: f64) -> Sign {
        if q < 0.0 {
            Sign::Neg
        } else {
            Sign::Pos
        }
    }
}

/// One of the 8 configuration branches: the signs of q2 (shoulder), q4
/// (elbow) and q6 (wrist), KUKA convention. Branches are related by the
/// equivalences of eq. 29, (q1, q2, q3) ~ (q1+π, −q2, q3+π) and likewise for
/// (q3, q4, q5) and (q5, q6, q7): all 8 put the elbow at the same point for a
/// given (p, λ), so μ is the same on every branch; the joint limits are not.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Branch {
    /// Sign of q2.
    pub shoulder: Sign,
    /// Sign of q4.
    pub elbow: Sign,
    /// Sign of q6.
    pub wrist: Sign,
}

impl Branch {
    /// The paper's standard configuration (eq. 30) in KUKA signs: q2 ≥ 0, q4 ≤ 0, q6 ≥ 0.
    pub const STANDARD: Branch = Branch {
        shoulder: Sign::Pos,
        elbow: Sign::Neg,
        wrist: Sign::Pos,
    };

    /// All 8 branches; `ALL[b.index()] == b`.
    pub const ALL: [Branch; 8] = {
        let mut out = [Branch::STANDARD; 8];
        let mut i = 0;
        while i < 8 {
            out[i] = Branch::from_index(i as u8);
            i += 1;
        }
        out
    };

    /// Index 0..8: bit 0 shoulder flipped, bit 1 elbow flipped, bit 2 wrist flipped
    /// (relative to [`Branch::STANDARD`]).
    pub const fn from_index(i: u8) -> Branch {
        Branch {
            shoulder: if i & 1 == 0 { Sign::Pos } else { Sign::Neg },
            elbow: if i & 2 == 0 { Sign::Neg } else { Sign::Pos },
            wrist: if i & 4 == 0 { Sign::Pos } else { Sign::Neg },
        }
    }

    /// Inverse of [`Branch::from_index`].
    pub fn index(self) -> u8 {
        self.shoulder_flipped() as u8
            | (self.elbow_flipped() as u8) << 1
            | (self.wrist_flipped() as u8) << 2
    }

    /// The branch of a joint vector: the signs of q2, q4, q6. At exactly
    /// q4 = 0 (stretched elbow) the elbow counts as standard (≤ 0).
    pub fn of_joints(q: &Joints) -> Branch {
        Branch {
            shoulder: Sign::of(q[1]),
            elbow: if q[3] > 0.0 { Sign::Pos } else { Sign::Neg },
            wrist: Sign::of(q[5]),
        }
    }

    /// As [`Branch::of_joints`], except that a branch joint (q2, q4, q6)
    /// within `threshold_rad` of 0 counts as on the standard side, so that
    /// sensor noise at a singular start (the all-zero "candle") does not
    /// decide the branch.
    pub fn of_joints_near_singular(q: &Joints, threshold_rad: f64) -> Branch {
        let b = Branch::of_joints(q);
        let std = Branch::STANDARD;
        Branch {
            shoulder: if q[1].abs() < threshold_rad {
                std.shoulder
            } else {
                b.shoulder
            },
            elbow: if q[3].abs() < threshold_rad {
                std.elbow
            } else {
                b.elbow
            },
            wrist: if q[5].abs() < threshold_rad {
                std.wrist
            } else {
                b.wrist
            },
        }
    }

    /// True if the shoulder is flipped relative to the standard branch.
    #[inline]
    pub fn shoulder_flipped(self) -> bool {
        self.shoulder == Sign::Neg
    }
    /// True if the elbow is flipped (q4 > 0).
    #[inline]
    pub fn elbow_flipped(self) -> bool {
        self.elbow == Sign::Pos
    }
    /// True if the wrist is flipped (q6 < 0).
    #[inline]
    pub fn wrist_flipped(self) -> bool {
        self.wrist == Sign::Neg
    }

    /// Constant offsets \[rad\] that eq. 29 adds to q1, q3, q5, q7 on this branch.
    #[inline]
    pub fn offsets_rad(self) -> [f64; 4] {
        let (s, e, w) = (
            self.shoulder_flipped(),
            self.elbow_flipped(),
            self.wrist_flipped(),
        );
        let pi = |b: bool| if b { PI } else { 0.0 };
        [pi(s), pi(s ^ e), pi(e ^ w), pi(w)]
    }

    /// A short label such as `+-+` (signs of q2, q4, q6).
    pub fn label(self) -> &'static str {
        const L: [&str; 8] = ["+-+", "--+", "+++", "-++", "+--", "---", "++-", "-+-"];
        L[self.index() as usize & 7]
    }
}

/// Inverse kinematics (eqs. 39–42, App. B) on a given branch (eq. 29).
///
/// Returns q wrapped to (−π, π]; joint limits are *not* checked (see
/// [`super::admissible`]). At q2 = 0 or q6 = 0 (only the sum of the
/// neighbouring joints is defined) q1 resp. q5 keeps its generic value and
/// q3 resp. q7 takes the rest, so the pose is still exact. Errors: those of
/// [`elbow_triangle`], and [`KinError::NonFinite`]. No alloc.
pub fn ik(
    robot: &RobotModel,
    p: &TaskParams,
    lambda_rad: f64,
    branch: Branch,
) -> Result<Joints, KinError> {
    if !(p.is_finite() && lambda_rad.is_finite()) {
        return Err(KinError::NonFinite);
    }
    let tri = elbow_triangle(robot, p.r_ref_m)?;
    let r_base_ref = p.r_base_ref();
    let r_base_l = r_base_ref * rot_z(lambda_rad); // eq. 19
    let r_base_3 = r_base_l * rot_y(-tri.theta_s_rad); // eq. 39
    let (q1, q2, q3) = zyz_from_matrix(&r_base_3, p.gamma_ref_rad); // eq. 40
                                                                    // Standard branch: R_b_4 = R_b_3 · rot_y(−q4) with q4 = −(θ_S + θ_W).
    let r_base_4 = r_base_l * rot_y(tri.theta_w_rad);
    let r_ref_7 = super::rotation::zyz_matrix(p.gamma_ee_rad, p.beta_ee_rad, p.psi_ee_rad);
    let r_4_7 = r_base_4.transpose() * r_base_ref * r_ref_7; // eq. 41
    let (q5, q6, q7) = zyz_from_matrix(&r_4_7, 0.0); // eq. 42
    let q = Joints::from([q1, q2, q3, -tri.q4_abs_rad, q5, q6, q7]);
    let mut q = apply_branch(&q, branch);
    // Degenerate q2 = 0 (shoulder) or q6 = 0 (wrist): only q1 + q3, resp.
    // q5 + q7, is defined (see `zyz_from_matrix`); keep the hinted split
    // if it is within the limits, else split within them.
    let lim = &robot.limits.position_rad;
    // (|q| or π − |q| below the threshold is sin q below it, without a sin
    // on the hot path; q2, q6 ∈ [−π, π])
    let singular = |v: f64| {
        let t = super::rotation::SINGULAR_SIN;
        v.abs() <= t || PI - v.abs() <= t
    };
    for (a, b, c) in [(0, 1, 2), (4, 5, 6)] {
        if singular(q[b]) {
            (q[a], q[c]) = split_within_limits(q[a], q[c], lim[a], lim[c]);
        }
    }
    Ok(q)
}

/// `(x, y)` with the same sum `x + y` modulo 2π, within `|x| ≤ lim_x`,
/// `|y| ≤ lim_y`: unchanged if already within, else the sum wrapped to
/// (−π, π] and split in proportion to the limits, which is as far from both
/// limits as possible (both need `lim_x + lim_y ≥ π`, true of every preset).
fn split_within_limits(x: f64, y: f64, lim_x: f64, lim_y: f64) -> (f64, f64) {
    if x.abs() <= lim_x && y.abs() <= lim_y {
        return (x, y);
    }
    let sum = wrap_angle(x + y);
    let w = lim_x / (lim_x + lim_y);
    if w.is_finite() {
        (sum * w, sum - sum * w)
    } else {
        (x, y)
    }
}

/// Maps a standard-branch solution to `branch` by the equivalences of eq. 29.
#[inline]
pub fn apply_branch(q_std: &Joints, branch: Branch) -> Joints {
    let off = branch.offsets_rad();
    let s2 = if branch.shoulder_flipped() { -1.0 } else { 1.0 };
    let s4 = if branch.elbow_flipped() { -1.0 } else { 1.0 };
    let s6 = if branch.wrist_flipped() { -1.0 } else { 1.0 };
    Joints::from([
        wrap_angle(q_std[0] + off[0]),
        s2 * q_std[1],
        wrap_angle(q_std[2] + off[1]),
        s4 * q_std[3],
        wrap_angle(q_std[4] + off[2]),
        s6 * q_std[5],
        wrap_angle(q_std[6] + off[3]),
    ])
}
