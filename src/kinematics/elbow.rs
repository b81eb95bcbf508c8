//! The elbow triangle S-E-W (Sec. 3.3, eqs. 31–38): from the shoulder–wrist
//! distance r_ref, the angles at the shoulder and the wrist and |q4|, which
//! the task-space projection, the inverse kinematics and the admissible
//! intervals all start from.

use super::error::KinError;
use super::robot::RobotModel;

/// The elbow triangle S-E-W for a shoulder–wrist distance (eqs. 31–38).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ElbowTriangle {
    /// Angle at the shoulder between S→W and S→E \[rad\] (Appendix B's θ_S).
    pub theta_s_rad: f64,
    /// Angle at the wrist between W→S and W→E \[rad\] (Appendix B's θ_W).
    pub theta_w_rad: f64,
    /// |q4| = θ_S + θ_W = π − ∠SEW \[rad\] (eq. 34).
    pub q4_abs_rad: f64,
    /// cos θ_S, sin θ_S, cos θ_W, sin θ_W (precomputed, algebraic).
    pub cs_sn: [f64; 4],
}

/// Tolerance \[m\] within which r_ref at the ends of its range is clamped.
pub const REACH_TOL_M: f64 = 1e-12;

/// Solves the elbow triangle for r_ref \[m\] by the law of cosines (eqs. 33–38,
/// here with their squares and factors 2 restored:
/// `r_EW² = r_ref² + r_SE² − 2 r_ref r_SE cos θ_S` and symmetrically for θ_W).
/// Errors: [`KinError::OutOfReach`], [`KinError::TooClose`], [`KinError::NonFinite`].
/// The stretched arm (r_ref = r_SE + r_EW) is valid: θ_S = θ_W = q4 = 0. No alloc.
pub fn elbow_triangle(robot: &RobotModel, r_ref_m: f64) -> Result<ElbowTriangle, KinError> {
    let cs_sn = elbow_triangle_cs_sn(robot, r_ref_m)?;
    let [cs, ss, cw, sw] = cs_sn;
    Ok(ElbowTriangle::from_angles(
        cs_sn,
        super::trig::atan2(ss, cs),
        super::trig::atan2(sw, cw),
    ))
}

/// The algebraic part of [`elbow_triangle`]: `[cos θ_S, sin θ_S, cos θ_W,
/// sin θ_W]`, with its errors; for a caller that takes the two angles'
/// atan2 together with others (the projection). No alloc.
#[inline(always)]
pub(crate) fn elbow_triangle_cs_sn(robot: &RobotModel, r_ref_m: f64) -> Result<[f64; 4], KinError> {
    if !r_ref_m.is_finite() {
        return Err(KinError::NonFinite);
    }
    let (a, b) = (robot.d_se_m, robot.d_ew_m);
    if r_ref_m > a + b + REACH_TOL_M {
        return Err(KinError::OutOfReach);
    }
    if r_ref_m < (a - b).abs() - REACH_TOL_M || r_ref_m <= 0.0 {
        return Err(KinError::TooClose);
    }
    let r = r_ref_m.clamp((a - b).abs(), a + b);
    let cs = ((r * r + a * a - b * b) / (2.0 * r * a)).clamp(-1.0, 1.0);
    let cw = ((r * r + b * b - a * a) / (2.0 * r * b)).clamp(-1.0, 1.0);
    let ss = (1.0 - cs * cs).max(0.0).sqrt();
    let sw = (1.0 - cw * cw).max(0.0).sqrt();
    Ok([cs, ss, cw, sw])
}

impl ElbowTriangle {
    /// The triangle from its cosines and sines (`cs_sn`, as in the field)
    /// and θ_S, θ_W \[rad\] (atan2 of them). No alloc.
    #[inline(always)]
    pub(crate) fn from_angles(cs_sn: [f64; 4], theta_s_rad: f64, theta_w_rad: f64) -> Self {
        ElbowTriangle {
            theta_s_rad,
            theta_w_rad,
            q4_abs_rad: theta_s_rad + theta_w_rad,
            cs_sn,
        }
    }
}
