//! Task Space Projection and Surjection (Sec. 3.2, eqs. 15–28).
//!
//! p = [r_ref, γ_ref, β_ref, γ_EE, β_EE, ψ_EE] (eq. 20): the shoulder→wrist
//! vector in spherical coordinates about the base z axis, and the flange
//! orientation relative to the reference frame R as ZYZ Euler angles.
//! Frames (active): `R_b_r = rot_z(γ_ref) · rot_y(β_ref)` (eq. 17) and
//! `R_r_7 = rot_z(γ_EE) · rot_y(β_EE) · rot_z(ψ_EE)` (eq. 18).

use super::elbow::{elbow_triangle_cs_sn, ElbowTriangle};
use super::error::KinError;
use super::robot::RobotModel;
use super::rotation::{rot_y, rot_z, wrap_angle, zyz_matrix, SINGULAR_SIN};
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
    /// p as the vector of eq. 20: [r_ref, γ_ref, β_ref, γ_EE, β_EE, ψ_EE].
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.r_ref_m,
            self.gamma_ref_rad,
            self.beta_ref_rad,
            self.gamma_ee_rad,
            self.beta_ee_rad,
            self.psi_ee_rad,
        ]
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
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
    let (p, trig, _) = project_with_triangle(robot, t_base_tcp, gamma_ref_hint_rad)?;
    Ok((p, trig))
}

/// [`project_with_trig`], also returning the elbow triangle of r_ref (what
/// [`elbow_triangle`](super::elbow::elbow_triangle) returns for `p.r_ref_m`,
/// bit for bit, or its error): the front end of a control cycle. Its seven
/// angles (five of p, θ_S and θ_W) are taken as one batch of atan2 in
/// vector lanes. Runs as AVX2 code when the CPU has it (detected at run
/// time), else portable code, with the same results bit for bit. Errors:
/// those of [`project`]. No alloc.
pub fn project_with_triangle(
    robot: &RobotModel,
    t_base_tcp: &Isometry3<f64>,
    gamma_ref_hint_rad: f64,
) -> Result<ProjectionWithTriangle, KinError> {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(isa) = super::lanes::Avx2Fma::detect() {
            // SAFETY: `isa` exists, so detection found AVX2 and FMA, the
            // features `project_avx2` is compiled with.
            return unsafe { project_avx2(isa, robot, t_base_tcp, gamma_ref_hint_rad) };
        }
    }
    project_quaternion(robot, t_base_tcp, gamma_ref_hint_rad)
}

/// What [`project_with_triangle`] returns: p, the sines and cosines of its
/// angles, and the elbow triangle of r_ref or why it has none.
pub type ProjectionWithTriangle = (TaskParams, ParamTrig, Result<ElbowTriangle, KinError>);

// Compiled for AVX2 so that the batch of atan2 runs in vector lanes and its
// selections are blends: as portable code they are branches, which go
// either way from pose to pose. No fused operation: the same bits. `_isa`
// proves the CPU has the features.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn project_avx2(
    _isa: super::lanes::Avx2Fma,
    robot: &RobotModel,
    t_base_tcp: &Isometry3<f64>,
    gamma_ref_hint_rad: f64,
) -> Result<ProjectionWithTriangle, KinError> {
    project_quaternion(robot, t_base_tcp, gamma_ref_hint_rad)
}

#[inline(always)]
fn project_quaternion(
    robot: &RobotModel,
    t_base_tcp: &Isometry3<f64>,
    gamma_ref_hint_rad: f64,
) -> Result<ProjectionWithTriangle, KinError> {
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
    let (p, trig, _) =
        project_parts_checked(robot, p_base_tcp_m, r_base_tcp, gamma_ref_hint_rad, false)?;
    Ok((p, trig))
}

/// [`project_parts_trig`] with the elbow triangle; `is_rotation_known` skips
/// the rotation test (the caller has shown that it would pass).
#[inline(always)]
fn project_parts_checked(
    robot: &RobotModel,
    p_base_tcp_m: &Vector3<f64>,
    r_base_tcp: &Matrix3<f64>,
    gamma_ref_hint_rad: f64,
    is_rotation_known: bool,
) -> Result<ProjectionWithTriangle, KinError> {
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
    // (sin, cos) of β_ref by r_ref, which is computed alongside horiz, and
    // not by `unit`, whose second root would follow horiz's on the path to
    // m (eq. 27) and the angles: a square root less in the chain
    let inv_r = 1.0 / r_ref_m;
    let beta_ref = core::hint::select_unpredictable(
        r_ref_m > 0.0,
        (horiz * inv_r, r_sw_base.z * inv_r),
        (0.0, 1.0),
    );
    let on_axis = horiz <= BASE_AXIS_EPS_M;
    let gamma_ref = if on_axis {
        super::trig::sin_cos_any(gamma_ref_hint_rad)
    } else {
        (r_sw_base.y / horiz, r_sw_base.x / horiz)
    }; // eq. 25d
       // R_b_r = rot_z(γ_ref) · rot_y(β_ref) (eq. 17), from the sines and cosines
    let ((sg, cg), (sb, cb)) = (gamma_ref, beta_ref);
    let r_base_ref = Matrix3::new(cg * cb, -sg, cg * sb, sg * cb, cg, sg * sb, -sb, 0.0, cb);
    let m = r_base_ref.transpose() * r_base_flange; // eq. 27 (A_7R^T)
                                                    // ZYZ angles of m (eq. 25e) as `zyz_from_matrix(m, 0)` takes them: sin β_EE
                                                    // computed alike, so that both take the same branch.
    let sb_ee = (m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)]).sqrt();
    let gimbal = sb_ee <= SINGULAR_SIN;
    let up = m[(2, 2)] > 0.0;
    let tri = elbow_triangle_cs_sn(robot, r_ref_m);
    let [cs, ss, cw, sw] = *tri.as_ref().unwrap_or(&[1.0, 0.0, 1.0, 0.0]);
    // The seven angles in one batch (eqs. 25c–e, and θ_S, θ_W of eqs.
    // 33–38); lane 5 is the gimbal case's rotation about z (m ≈ rot_z(a+c)
    // when cos β_EE > 0, else rot_z(a)·rot_y(π)·rot_z(c)).
    let (gy, gx) = if up {
        (m[(1, 0)], m[(0, 0)])
    } else {
        (-m[(1, 0)], -m[(0, 0)])
    };
    let [beta_ref_rad, gamma_ref_atan, beta_ee_rad, gamma_ee_atan, psi_ee_atan, z_rad, theta_s, theta_w] =
        super::trig::atan2_many(
            [horiz, r_sw_base.y, sb_ee, m[(1, 2)], m[(2, 1)], gy, ss, sw],
            [
                r_sw_base.z,
                r_sw_base.x,
                m[(2, 2)],
                m[(0, 2)],
                -m[(2, 0)],
                gx,
                cs,
                cw,
            ],
        );
    let gamma_ref_rad = if on_axis {
        gamma_ref_hint_rad
    } else {
        gamma_ref_atan
    };
    let beta_ee = unit(sb_ee, m[(2, 2)]);
    let (gamma_ee_rad, psi_ee_rad, gamma_ee, psi_ee) = if gimbal {
        // Only γ_EE + ψ_EE (or their difference) is defined: γ_EE takes the
        // whole rotation about z and ψ_EE = 0 (documented above), as
        // `zyz_from_matrix(m, 0)`'s (0, b, c) turned into (±c, b, 0).
        let g = if up {
            wrap_angle(z_rad)
        } else {
            -wrap_angle(0.0 - z_rad)
        };
        (g, 0.0, super::trig::sin_cos_any(g), (0.0, 1.0))
    } else {
        (
            gamma_ee_atan,
            psi_ee_atan,
            (m[(1, 2)] / sb_ee, m[(0, 2)] / sb_ee),
            unit(m[(2, 1)], -m[(2, 0)]),
        )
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
        tri.map(|cs_sn| ElbowTriangle::from_angles(cs_sn, theta_s, theta_w)),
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
    use core::f64::consts::PI;
    use nalgebra::{Quaternion, Translation3, UnitQuaternion};
    use rand::{Rng, SeedableRng};

    /// Random TCP poses of the iiwa 14: anywhere in a box around the arm
    /// (some out of reach, some too close), and one in four from p with
    /// the wrist on the base axis and/or β_EE ∈ {0, π} (the gimbal case).
    fn random_poses(n: usize, seed: u64) -> Vec<Isometry3<f64>> {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let ang = |rng: &mut rand_chacha::ChaCha8Rng| rng.gen_range(-PI..PI);
        (0..n)
            .map(|i| {
                if i % 4 == 0 {
                    let pick = |rng: &mut rand_chacha::ChaCha8Rng, v: f64| {
                        [0.0, PI, v][rng.gen_range(0..3)]
                    };
                    let p = TaskParams {
                        r_ref_m: rng.gen_range(0.05..0.9),
                        gamma_ref_rad: ang(&mut rng),
                        beta_ref_rad: {
                            let v = ang(&mut rng).abs();
                            pick(&mut rng, v)
                        },
                        gamma_ee_rad: ang(&mut rng),
                        beta_ee_rad: {
                            let v = ang(&mut rng).abs();
                            pick(&mut rng, v)
                        },
                        psi_ee_rad: ang(&mut rng),
                    };
                    surject(&robot, &p)
                } else {
                    let q = UnitQuaternion::from_euler_angles(
                        ang(&mut rng),
                        ang(&mut rng),
                        ang(&mut rng),
                    );
                    let v = Translation3::new(
                        rng.gen_range(-1.2..1.2),
                        rng.gen_range(-1.2..1.2),
                        rng.gen_range(-0.9..1.6),
                    );
                    Isometry3::from_parts(v, q)
                }
            })
            .collect()
    }

    /// The batched projection gives, bit for bit, what the scalar forms
    /// give: β_ref, γ_ref by `atan2` (eq. 25c–d), the ZYZ angles by
    /// `zyz_from_matrix(·, 0)` with γ_EE taking the whole rotation in the
    /// gimbal case, and the triangle (or its error) by `elbow_triangle`.
    #[test]
    fn batched_angles_equal_the_scalar_forms() {
        use super::super::elbow::elbow_triangle;
        use super::super::rotation::zyz_from_matrix;
        use super::super::trig::atan2;
        let robot = RobotModel::kuka_iiwa14_r820();
        let (mut gimbal, mut axis, mut no_tri) = (0, 0, 0);
        for t in random_poses(40_000, 11) {
            let Ok((p, trig, tri)) = project_with_triangle(&robot, &t, 0.3) else {
                continue;
            };
            let r_base_flange =
                t.rotation.to_rotation_matrix().into_inner() * robot.tool.r_flange_tcp.transpose();
            let r_sw = t.translation.vector
                - r_base_flange.column(2) * robot.d_wt_m()
                - robot.shoulder_base_m();
            let horiz = (r_sw.x * r_sw.x + r_sw.y * r_sw.y).sqrt();
            assert_eq!(p.beta_ref_rad.to_bits(), atan2(horiz, r_sw.z).to_bits());
            let g = if horiz > BASE_AXIS_EPS_M {
                atan2(r_sw.y, r_sw.x)
            } else {
                axis += 1;
                0.3
            };
            assert_eq!(p.gamma_ref_rad.to_bits(), g.to_bits());
            let r_base_ref = Matrix3::new(
                trig.gamma_ref.1 * trig.beta_ref.1,
                -trig.gamma_ref.0,
                trig.gamma_ref.1 * trig.beta_ref.0,
                trig.gamma_ref.0 * trig.beta_ref.1,
                trig.gamma_ref.1,
                trig.gamma_ref.0 * trig.beta_ref.0,
                -trig.beta_ref.0,
                0.0,
                trig.beta_ref.1,
            );
            let m = r_base_ref.transpose() * r_base_flange;
            let (a, b, c) = zyz_from_matrix(&m, 0.0);
            let sb = (m[(0, 2)] * m[(0, 2)] + m[(1, 2)] * m[(1, 2)]).sqrt();
            let want = if sb > SINGULAR_SIN {
                (a, b, c)
            } else {
                gimbal += 1;
                (if m[(2, 2)] > 0.0 { c } else { -c }, b, 0.0)
            };
            let got = (p.gamma_ee_rad, p.beta_ee_rad, p.psi_ee_rad);
            assert_eq!(
                [got.0.to_bits(), got.1.to_bits(), got.2.to_bits()],
                [want.0.to_bits(), want.1.to_bits(), want.2.to_bits()],
                "{got:?} {want:?}"
            );
            let reference = elbow_triangle(&robot, p.r_ref_m);
            no_tri += reference.is_err() as usize;
            assert_eq!(tri, reference);
        }
        assert!(
            gimbal > 2000 && axis > 2000 && no_tri > 2000,
            "{gimbal} {axis} {no_tri}"
        );
    }

    /// The AVX2 build of the projection gives the portable one's bits.
    #[test]
    fn dispatched_projection_equals_the_portable_one_bit_for_bit() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let bits = |r: Result<ProjectionWithTriangle, KinError>| {
            r.map(|(p, t, tri)| {
                let tri = tri.map(|x| {
                    let [a, b, c, d] = x.cs_sn;
                    [x.theta_s_rad, x.theta_w_rad, x.q4_abs_rad, a, b, c, d].map(f64::to_bits)
                });
                let pv = [p.r_ref_m, p.gamma_ref_rad, p.beta_ref_rad, p.gamma_ee_rad];
                let tv = [t.gamma_ref, t.beta_ref, t.gamma_ee, t.beta_ee, t.psi_ee];
                (
                    pv.map(f64::to_bits),
                    [p.beta_ee_rad, p.psi_ee_rad].map(f64::to_bits),
                    tv.map(|(s, c)| [s.to_bits(), c.to_bits()]),
                    tri,
                )
            })
        };
        for t in random_poses(20_000, 12) {
            assert_eq!(
                bits(project_with_triangle(&robot, &t, -0.4)),
                bits(project_quaternion(&robot, &t, -0.4))
            );
        }
    }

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
