//! Independent references: forward kinematics by chained transforms and the
//! geometric Jacobian, μ = sqrt(det(J Jᵀ)) (eq. 11).
//!
//! Deliberately generic (one rotation per joint, no closed forms) so the
//! closed-form mappings can be tested, and benchmarked, against them.

use super::robot::RobotModel;
use super::rotation::{rot_y, rot_z};
use super::Joints;
use nalgebra::{Isometry3, Matrix3, Matrix6, SMatrix, Translation3, UnitQuaternion, Vector3};

/// Every frame of the chain for one joint vector, all in the base frame.
#[derive(Clone, Copy, Debug)]
pub struct ChainFrames {
    /// Rotation of link i (after joint i+1 turned), i = 0..7.
    pub r_base_link: [Matrix3<f64>; 7],
    /// Joint axes in the base frame (A4 is −y of link 3).
    pub axis_base: [Vector3<f64>; 7],
    /// A point on each joint axis \[m\].
    pub point_base_m: [Vector3<f64>; 7],
    /// Shoulder S \[m\].
    pub p_shoulder_m: Vector3<f64>,
    /// Elbow E \[m\].
    pub p_elbow_m: Vector3<f64>,
    /// Wrist W \[m\].
    pub p_wrist_m: Vector3<f64>,
    /// Flange origin \[m\].
    pub p_flange_m: Vector3<f64>,
    /// TCP pose.
    pub t_base_tcp: Isometry3<f64>,
}

/// Forward kinematics by chaining one elementary rotation per joint
/// (A1 z, A2 y, A3 z, A4 −y, A5 z, A6 y, A7 z). No alloc.
pub fn chain(robot: &RobotModel, q: &Joints) -> ChainFrames {
    let ey = Vector3::y();
    let ez = Vector3::z();
    let r1 = rot_z(q[0]);
    let r2 = r1 * rot_y(q[1]);
    let r3 = r2 * rot_z(q[2]);
    let r4 = r3 * rot_y(-q[3]);
    let r5 = r4 * rot_z(q[4]);
    let r6 = r5 * rot_y(q[5]);
    let r7 = r6 * rot_z(q[6]);
    let s = robot.shoulder_base_m();
    let e = s + r3 * ez * robot.d_se_m;
    let w = e + r4 * ez * robot.d_ew_m;
    let f = w + r7 * ez * robot.d_wf_m;
    let tcp = f + r7 * ez * robot.tool.length_m;
    let r_tcp = r7 * robot.tool.r_flange_tcp;
    ChainFrames {
        r_base_link: [r1, r2, r3, r4, r5, r6, r7],
        axis_base: [ez, r1 * ey, r2 * ez, -(r3 * ey), r4 * ez, r5 * ey, r6 * ez],
        point_base_m: [Vector3::zeros(), s, s, e, e, w, w],
        p_shoulder_m: s,
        p_elbow_m: e,
        p_wrist_m: w,
        p_flange_m: f,
        t_base_tcp: Isometry3::from_parts(
            Translation3::from(tcp),
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
                r_tcp,
            )),
        ),
    }
}

/// Geometric Jacobian at the TCP in the base frame, rows [v; ω]. No alloc.
pub fn jacobian(robot: &RobotModel, q: &Joints) -> SMatrix<f64, 6, 7> {
    let c = chain(robot, q);
    let tcp = c.t_base_tcp.translation.vector;
    let mut j = SMatrix::<f64, 6, 7>::zeros();
    for i in 0..7 {
        let a = c.axis_base[i];
        let v = a.cross(&(tcp - c.point_base_m[i]));
        j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&a);
    }
    j
}

/// Yoshikawa manipulability by the definition, sqrt(det(J Jᵀ)) (eq. 11). No alloc.
pub fn mu_reference(robot: &RobotModel, q: &Joints) -> f64 {
    let j = jacobian(robot, q);
    let jjt: Matrix6<f64> = j * j.transpose();
    jjt.determinant().max(0.0).sqrt()
}
