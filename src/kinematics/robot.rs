//! The immutable robot model: link lengths, joint limits, tool, names.
//!
//! Built once from validated configuration ([`crate::config`]); every
//! kinematic function takes it by shared reference.

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// Per-joint limits, KUKA joint order A1..A7. Position limits are symmetric,
/// |q_i| ≤ `position_rad[i]`, as on KUKA arms and in the paper (Sec. 3.5).
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    /// q_i^max \[rad\], each in (0, π).
    pub position_rad: [f64; 7],
    /// Velocity limit \[rad/s\], > 0.
    pub velocity_rad_s: [f64; 7],
    /// Acceleration limit [rad/s²], > 0.
    pub acceleration_rad_s2: [f64; 7],
    /// Jerk limit [rad/s³], > 0.
    pub jerk_rad_s3: [f64; 7],
}

/// A tool rigidly attached to the flange: the TCP lies `length_m` along the
/// flange z axis (the last joint axis, so μ is unaffected, Sec. 3.1.2) and is
/// rotated by the constant `r_flange_tcp` (the paper's A_7T, active form).
#[derive(Clone, Debug, PartialEq)]
pub struct Tool {
    /// l_T \[m\], along the flange z axis.
    pub length_m: f64,
    /// Rotation from the TCP frame to the flange frame (active), R_7T.
    pub r_flange_tcp: Matrix3<f64>,
}

impl Default for Tool {
    fn default() -> Self {
        Tool {
            length_m: 0.0,
            r_flange_tcp: Matrix3::identity(),
        }
    }
}

/// An S-R-S arm. Geometry (eqs. 15, 16, 31, 32): shoulder S at height `d_bs_m`
/// above the base origin on the A1 axis, elbow E `d_se_m` from S, wrist W
/// `d_ew_m` from E, flange `d_wf_m` beyond W on the A7 axis.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    /// Preset name, e.g. `kuka_iiwa14_r820`.
    pub name: String,
    /// TF frame of the base, in which target poses must be given.
    pub base_frame: String,
    /// Joint names A1..A7 as used on `/joint_states` and by controllers.
    pub joint_names: [String; 7],
    /// Base to shoulder, l_B + l_1 \[m\] (eq. 15).
    pub d_bs_m: f64,
    /// Shoulder to elbow, r_SE \[m\] (eq. 31).
    pub d_se_m: f64,
    /// Elbow to wrist, r_EW \[m\] (eq. 32).
    pub d_ew_m: f64,
    /// Wrist to flange, l_6 + l_7 \[m\] (eq. 16).
    pub d_wf_m: f64,
    /// Tool mounted on the flange.
    pub tool: Tool,
    /// Joint limits.
    pub limits: JointLimits,
    /// Direction of each joint on the robot's interface (`/joint_states`,
    /// commands) against the closed-form convention (A1 z, A2 y, A3 z, A4 −y,
    /// A5 z, A6 y, A7 z): the robot's value is `joint_signs[i] · q[i]`. All
    /// +1 for the presets; a URDF whose joint turns about the opposite axis
    /// gets −1 there ([`crate::config::urdf`]). Limits are symmetric, so they
    /// read the same in both conventions.
    pub joint_signs: [f64; 7],
}

impl RobotModel {
    /// Largest shoulder–wrist distance, the stretched arm r_ref(0) \[m\] (eq. 52).
    #[inline]
    pub fn r_ref_max_m(&self) -> f64 {
        self.d_se_m + self.d_ew_m
    }

    /// Shoulder–wrist distance at a given |q4| \[m\] (eq. 51, with the factor 2
    /// that the OCR of eqs. 33 and 46 lost).
    #[inline]
    pub fn r_ref_at_q4(&self, q4_abs_rad: f64) -> f64 {
        let (a, b) = (self.d_se_m, self.d_ew_m);
        // cos(π − q4) = −cos q4
        (a * a + b * b + 2.0 * a * b * q4_abs_rad.cos())
            .max(0.0)
            .sqrt()
    }

    /// Smallest r_ref allowed by the q4 limit less `margin_rad` \[m\] (eqs. 52–53).
    #[inline]
    pub fn r_ref_min_m(&self, margin_rad: f64) -> f64 {
        self.r_ref_at_q4((self.limits.position_rad[3] - margin_rad).max(0.0))
    }

    /// Shoulder position S in the base frame \[m\] (eq. 15).
    #[inline]
    pub fn shoulder_base_m(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.d_bs_m)
    }

    /// Wrist-to-TCP offset along the flange z axis, l_6 + l_7 + l_T \[m\] (eq. 16).
    #[inline]
    pub fn d_wt_m(&self) -> f64 {
        self.d_wf_m + self.tool.length_m
    }

    /// The flange-to-TCP transform.
    pub fn t_flange_tcp(&self) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_matrix(&self.tool.r_flange_tcp);
        Isometry3::from_parts(Translation3::new(0.0, 0.0, self.tool.length_m), rot)
    }

    /// The KUKA LBR iiwa 14 R820 with default dynamic limits, without loading
    /// a file (tests, examples). Equal to `msg_config/robots/kuka_iiwa14_r820.yaml`.
    pub fn kuka_iiwa14_r820() -> Self {
        preset(
            "kuka_iiwa14_r820",
            [0.360, 0.420, 0.400, 0.126],
            [170., 120., 170., 120., 170., 120., 175.],
            [85., 85., 100., 75., 130., 135., 135.],
        )
    }

    /// The KUKA LBR iiwa 7 R800 (see [`RobotModel::kuka_iiwa14_r820`]).
    pub fn kuka_iiwa7_r800() -> Self {
        preset(
            "kuka_iiwa7_r800",
            [0.340, 0.400, 0.400, 0.126],
            [170., 120., 170., 120., 170., 120., 175.],
            [98., 98., 100., 130., 140., 180., 180.],
        )
    }

    /// The KUKA LWR4+, the paper's robot (see [`RobotModel::kuka_iiwa14_r820`]).
    pub fn kuka_lwr4plus() -> Self {
        preset(
            "kuka_lwr4plus",
            [0.3105, 0.400, 0.390, 0.078],
            [170., 120., 170., 120., 170., 120., 170.],
            [110., 110., 128., 128., 204., 184., 184.],
        )
    }

    /// Joint values in the robot's interface convention from closed-form
    /// ones (see [`RobotModel::joint_signs`]). No alloc.
    #[inline]
    pub fn to_robot_joints(&self, q: &crate::kinematics::Joints) -> crate::kinematics::Joints {
        crate::kinematics::Joints::from_fn(|i, _| self.joint_signs[i] * q[i])
    }

    /// Closed-form joint values from the robot's interface convention (the
    /// inverse of [`RobotModel::to_robot_joints`]). No alloc.
    #[inline]
    pub fn from_robot_joints(&self, q: &crate::kinematics::Joints) -> crate::kinematics::Joints {
        self.to_robot_joints(q)
    }

    /// Whether every joint turns as in the closed-form convention.
    #[inline]
    pub fn signs_are_identity(&self) -> bool {
        self.joint_signs.iter().all(|s| *s == 1.0)
    }

    /// This model with all position limits opened to ±π, which
    /// [`super::admissible`] treats as "no limit": the paper's "joint limits
    /// ignored" analyses (Sec. 4.3–4.5).
    pub fn without_position_limits(&self) -> Self {
        let mut m = self.clone();
        m.limits.position_rad = [core::f64::consts::PI; 7];
        m
    }
}

/// Default acceleration limit as a multiple of the velocity limit [1/s]:
/// reaching full speed takes 0.2 s, well inside what KUKA arms do under
/// position control.
pub const DEFAULT_ACCEL_PER_VEL: f64 = 5.0;
/// Default jerk limit as a multiple of the acceleration limit [1/s]: reaching
/// full acceleration takes 0.05 s.
pub const DEFAULT_JERK_PER_ACCEL: f64 = 20.0;

fn preset(name: &str, lengths: [f64; 4], pos_deg: [f64; 7], vel_deg: [f64; 7]) -> RobotModel {
    let velocity_rad_s = vel_deg.map(f64::to_radians);
    let acceleration_rad_s2 = velocity_rad_s.map(|v| v * DEFAULT_ACCEL_PER_VEL);
    RobotModel {
        name: name.to_string(),
        base_frame: "world".to_string(),
        joint_names: core::array::from_fn(|i| format!("joint_a{}", i + 1)),
        d_bs_m: lengths[0],
        d_se_m: lengths[1],
        d_ew_m: lengths[2],
        d_wf_m: lengths[3],
        tool: Tool::default(),
        limits: JointLimits {
            position_rad: pos_deg.map(f64::to_radians),
            velocity_rad_s,
            acceleration_rad_s2,
            jerk_rad_s3: acceleration_rad_s2.map(|a| a * DEFAULT_JERK_PER_ACCEL),
        },
        joint_signs: [1.0; 7],
    }
}
