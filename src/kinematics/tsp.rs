//! Task Space Projection and Surjection (Sec. 3.2, eqs. 15–28).
//!
//! p = [r_ref, γ_ref, β_ref, γ_EE, β_EE, ψ_EE] (eq. 20): the shoulder→wrist
//! vector in spherical coordinates about the base z axis, and the flange
//! orientation relative to the reference frame R as ZYZ Euler angles.
//! Frames (active): `R_b_r = rot_z(γ_ref) · rot_y(β_ref)` (eq. 17) and
//! `R_r_7 = rot_z(γ_EE) · rot_y(β_EE) · rot_z(ψ_EE)` (eq. 18).

use super::error::KinError;
use super::robot::RobotModel;
use super::rotation::{rot_y, rot_z, zyz_from_matrix, zyz_matrix, SINGULAR_SIN};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// The task-space parameter vector p (eq. 20). Angles \[rad\], r_ref \[m\].
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TaskParams {
    /// Shoulder–wrist distance r_ref \[m\] (eq. 25b).
    pub r_ref_m: f64,
    /// Azimuth of the wrist about the base z axis, γ_ref ∈ (−π, π] (eq. 25d).
    pub gamma_ref_rad: f64,
    /// Polar angle of the wrist from the base z axis, β_ref ∈ [0, π] (eq. 25c).
    pub beta_ref_rad: f64,
    /// First ZYZ angle of the flange in frame R, γ_EE (eq. 25e).
    pub gamma_ee_rad: f64,
    /// Second ZYZ angle, β_EE ∈ [0, π] (eq. 25e).
    pub beta_ee_rad: f64,
    /// Third ZYZ angle, ψ_EE (eq. 25e).
    pub psi_ee_rad: f64,
}

impl TaskParams {
    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        [
            self.r_ref_m,
            self.gamma_ref_rad,
            self.beta_ref_rad,
            self.gamma_ee_rad,
            self.beta_ee_rad,
            self.psi_ee_rad,
        ]
        .iter()
        .all(|v| v.is_finite())
    }

    /// The reduced vector p_red = [r_ref, β_ref, γ_EE, β_EE] (eq. 22) that μ depends on.
    pub fn reduced(&self) -> [f64; 4] {
        [
            self.r_ref_m,
            self.beta_ref_rad,
            self.gamma_ee_rad,
            self.beta_ee_rad,
        ]
    }

    /// Builds p from p_red with γ_ref = ψ_EE = 0 (the paper's Figure 10 style).
    pub fn from_reduced(p_red: [f64; 4]) -> Self {
        TaskParams {
            r_ref_m: p_red[0],
            gamma_ref_rad: 0.0,
            beta_ref_rad: p_red[1],
            gamma_ee_rad: p_red[2],
            beta_ee_rad: p_red[3],
            psi_ee_rad: 0.0,
        }
    }

    /// Reference frame R in the base frame, `R_b_r` (eq. 17, active).
    #[inline]
    pub fn r_base_ref(&self) -> Matrix3<f64> {
        rot_z(self.gamma_ref_rad) * rot_y(self.beta_ref_rad)
    }
}

/// Sines and cosines of p's five angles: what the closed forms downstream
/// of the projection (eqs. A1–A14) use of them. [`TaskParams::trig`]
/// computes them from p; [`project_with_trig`] takes them from the
/// projection's vectors directly, with no trigonometric call.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamTrig {
    /// (sin, cos) of γ_ref.
    pub gamma_ref: (f64, f64),
    /// (sin, cos) of β_ref.
    pub beta_ref: (f64, f64),
    /// (sin, cos) of γ_EE.
    pub gamma_ee: (f64, f64),
    /// (sin, cos) of β_EE.
    pub beta_ee: (f64, f64),
    /// (sin, cos) of ψ_EE.
    pub psi_ee: (f64, f64),
}

impl TaskParams {
    /// The sines and cosines of p's angles. No alloc.
    #[inline]
    pub fn trig(&self) -> ParamTrig {
        let sc = super::trig::sin_cos_any;
        ParamTrig {
            gamma_ref: sc(self.gamma_ref_rad),
            beta_ref: sc(self.beta_ref_rad),
            gamma_ee: sc(self.gamma_ee_rad),
            beta_ee: sc(self.beta_ee_rad),
            psi_ee: sc(self.psi_ee_rad),
        }
    }
}

/// Below this horizontal distance \[m\] the wrist is taken to be on the base z
/// axis, where γ_ref (and with it the frame of λ) is undefined.
pub const BASE_AXIS_EPS_M: f64 = 1e-9;

/// Task Space Projection TSP: pose → p (eqs. 25–27).
///
/// `t_base_tcp` is the TCP pose in the base frame. `gamma_ref_hint_rad` is
/// used as γ_ref when the wrist lies on the base axis (β_ref ∈ {0, π}), where
/// eq. 25d is undefined; pass the previous cycle's γ_ref to keep λ
/// continuous. Likewise when β_EE ∈ {0, π}, γ_EE takes the whole rotation
/// about z and ψ_EE = 0. Errors: [`KinError::NonFinite`],
/// [`KinError::NotARotation`] (tolerance 1e-6), [`KinError::OutOfReach`] when
/// the distance overflows. Note eq. 25c is a polar angle,
/// `atan2(‖(x, y)‖, z)`; the printed arctan is an OCR error. No alloc.
pub fn project(
    robot: &RobotModel,
    t_base_tcp: &Isometry3<f64>,
    gamma_ref_hint_rad: f64,
) -> Result<TaskParams, KinError> {
    Ok(project_with_trig(robot, t_base_tcp, gamma_ref_hint_rad)?.0)
}

/// [`project`], also returning the sines and cosines of p's angles, read
/// off the projection's vectors (the components of r_SW and of the
/// flange frame in R, normalized) instead of computed from the angles:
/// they agree with [`TaskParams::trig`] to rounding. No alloc.
pub fn project_with_trig(
    robot: &RobotModel,
    t_base_tcp: &Isometry3<f64>,
    gamma_ref_hint_rad: f64,
) -> Result<(TaskParams, ParamTrig), KinError> {
    let q = &t_base_tcp.rotation;
    let r_base_tcp = q.to_rotation_matrix().into_inner();
    // nalgebra's matrix of q is |q|²·R(q/|q|): its RᵀR − I and det − 1 are
    // |q|⁴ − 1 and |q|⁶ − 1, below 3e-7 when ||q|² − 1| < 1e-7, so the
    // 1e-6 test of `is_rotation` would pass; it runs only otherwise.
    let unit = (q.coords.norm_squared() - 1.0).abs() < 1e-7;
    project_parts_checked(
        robot,
        &t_base_tcp.translation.vector,
        &r_base_tcp,
        gamma_ref_hint_rad,
        unit,
    )
}

/// [`project`] from a TCP position \[m\] and rotation matrix, both in the base frame.
pub fn project_parts(
    robot: &RobotModel,
    p_base_tcp_m: &Vector3<f64>,
    r_base_tcp: &Matrix3<f64>,
    gamma_ref_hint_rad: f64,
) -> Result<TaskParams, KinError> {
    Ok(project_parts_trig(robot, p_base_tcp_m, r_base_tcp, gamma_ref_hint_rad)?.0)
}

/// (sin, cos) of atan2(y, x), by normalizing; (0, 1) for the origin, as
/// atan2(0, 0) = 0.
#[inline(always)]
fn unit(y: f64, x: f64) -> (f64, f64) {
    let n = (x * x + y * y).sqrt();
    if n > 0.0 {
        (y / n, x / n)
    } else {
        (0.0, 1.0)
    }
}

/// [`project_with_trig`] from a TCP position \[m\] and rotation matrix.
pub fn project_parts_trig(
    robot: &RobotModel,
    p_base_tcp_m: &Vector3<f64>,
    r_base_tcp: &Matrix3<f64>,
    gamma_ref_hint_rad: f64,
) -> Result<(TaskParams, ParamTrig), KinError> {
    project_parts_checked(robot, p_base_tcp_m, r_base_tcp, gamma_ref_hint_rad, false)
}

/// [`project_parts_trig`]; `is_rotation_known` skips the rotation test
/// (the caller has shown that it would pass).
#[inline(always)]
fn project_parts_checked(
    robot: &RobotModel,
    p_base_tcp_m: &Vector3<f64>,
    r_base_tcp: &Matrix3<f64>,
    gamma_ref_hint_rad: f64,
    is_rotation_known: bool,
) -> Result<(TaskParams, ParamTrig), KinError> {
    if !(p_base_tcp_m.iter().all(|v| v.is_finite())
        && r_base_tcp.iter().all(|v| v.is_finite())
        && gamma_ref_hint_rad.is_finite())
    {
        return Err(KinError::NonFinite);
    }
    if !(is_rotation_known || super::rotation::is_rotation(r_base_tcp, 1e-6)) {
        return Err(KinError::NotARotation);
    }
    // Flange orientation, then the wrist (eq. 16): the TCP sits l_T along the
    // flange z axis, the flange d_wf beyond the wrist.
    let r_base_flange = r_base_tcp * robot.tool.r_flange_tcp.transpose();
    let z_flange = r_base_flange.column(2).into_owned();
    let r_sw_base = p_base_tcp_m - z_flange * robot.d_wt_m() - robot.shoulder_base_m(); // eq. 26
    let r_ref_m = r_sw_base.norm(); // eq. 25b
    if !r_ref_m.is_finite() {
        // finite inputs so large that the distance overflows
        return Err(KinError::OutOfReach);
    }
    // (x² + y² ≤ r_ref², which did not overflow: no need for libm's hypot)
    let horiz = (r_sw_base.x * r_sw_base.x + r_sw_base.y * r_sw_base.y).sqrt();
    let beta_ref_rad = super::trig::atan2(horiz, r_sw_base.z); // eq. 25c (polar angle)
    let beta_ref = unit(horiz, r_sw_base.z);
    let (gamma_ref_rad, gamma_ref) = if horiz > BASE_AXIS_EPS_M {
        (
            super::trig::atan2(r_sw_base.y, r_sw_base.x),
            (r_sw_base.y / horiz, r_sw_base.x / horiz),
        )
    } else {
        (
            gamma_ref_hint_rad,
            super::trig::sin_cos_any(gamma_ref_hint_rad),
        )
    }; // eq. 25d
       // R_b_r = rot_z(γ_ref) · rot_y(β_ref) (eq. 17), from the sines and cosines
    let ((sg, cg), (sb, cb)) = (gamma_ref, beta_ref);
    let r_base_ref = Matrix3::new(cg * cb, -sg, cg * sb, sg * cb, cg, sg * sb, -sb, 0.0, cb);
    let r_ref_flange = r_base_ref.transpose() * r_base_flange; // eq. 27 (A_7R^T)
    let (gamma_ee_rad, beta_ee_rad, psi_ee_rad) = zyz_from_matrix(&r_ref_flange, 0.0);
    // In the gimbal case zyz_from_matrix returned (0, b, γ+ψ); give the
    // rotation to γ_EE instead, so ψ_EE = 0 (documented above).
    // The same sin β_EE as `zyz_from_matrix` computes, so both take the same branch.
    let m = &r_ref_flange;
    let sb_ee = (m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)]).sqrt();
    let beta_ee = unit(sb_ee, m[(2, 2)]);
    let (gamma_ee_rad, psi_ee_rad, gamma_ee, psi_ee) = if sb_ee > SINGULAR_SIN {
        (
            gamma_ee_rad,
            psi_ee_rad,
            (m[(1, 2)] / sb_ee, m[(0, 2)] / sb_ee),
            unit(m[(2, 1)], -m[(2, 0)]),
        )
    } else {
        let g = if m[(2, 2)] > 0.0 {
            psi_ee_rad
        } else {
            -psi_ee_rad
        };
        (g, 0.0, super::trig::sin_cos_any(g), (0.0, 1.0))
    };
    Ok((
        TaskParams {
            r_ref_m,
            gamma_ref_rad,
            beta_ref_rad,
            gamma_ee_rad,
            beta_ee_rad,
            psi_ee_rad,
        },
        ParamTrig {
            gamma_ref,
            beta_ref,
            gamma_ee,
            beta_ee,
            psi_ee,
        },
    ))
}

/// Task Space Surjection TSS: p → TCP pose in the base frame (eq. 28). No alloc.
pub fn surject(robot: &RobotModel, p: &TaskParams) -> Isometry3<f64> {
    let r_base_ref = p.r_base_ref();
    let r_base_flange = r_base_ref * zyz_matrix(p.gamma_ee_rad, p.beta_ee_rad, p.psi_ee_rad); // eq. 28c
    let p_wrist = robot.shoulder_base_m() + r_base_ref.column(2) * p.r_ref_m;
    let p_tcp = p_wrist + r_base_flange.column(2) * robot.d_wt_m(); // eq. 28b
    let r_base_tcp = r_base_flange * robot.tool.r_flange_tcp;
    Isometry3::from_parts(
        Translation3::from(p_tcp),
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            r_base_tcp,
        )),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Quaternion, Translation3, UnitQuaternion};
    use rand::{Rng, SeedableRng};

    /// The quaternion-norm shortcut of `project_with_trig` gives what the
    /// matrix test gives: the same verdict and the same bits, for unit
    /// quaternions and for ones off unit norm by 1e-10 up to 1e-4 (around
    /// the 1e-6 tolerance of `is_rotation`, where both paths must reject).
    #[test]
    fn quaternion_shortcut_equals_the_matrix_test() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut accepted, mut rejected) = (0, 0);
        for i in 0..20_000 {
            let q = Quaternion::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0f64),
            );
            let off = if i % 4 == 0 {
                0.0
            } else {
                10f64.powf(rng.gen_range(-10.0..-4.0)) * if i % 2 == 0 { 1.0 } else { -1.0 }
            };
            let q = q.normalize() * (1.0 + off).sqrt();
            let uq = UnitQuaternion::new_unchecked(q);
            let t = Isometry3::from_parts(
                Translation3::new(
                    rng.gen_range(-0.6..0.6),
                    rng.gen_range(-0.6..0.6),
                    rng.gen_range(0.0..1.2),
                ),
                uq,
            );
            let fast = project_with_trig(&robot, &t, 0.2);
            let slow = project_parts_trig(
                &robot,
                &t.translation.vector,
                &uq.to_rotation_matrix().into_inner(),
                0.2,
            );
            match (fast, slow) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(a.0, b.0);
                    accepted += 1;
                }
                (Err(a), Err(b)) => {
                    assert_eq!(a, b);
                    rejected += (a == KinError::NotARotation) as usize;
                }
                (a, b) => panic!("shortcut {a:?}, matrix test {b:?} at |q|² − 1 = {off:e}"),
            }
        }
        assert!(
            accepted > 5000 && rejected > 5000,
            "{accepted} / {rejected}"
        );
    }
}
