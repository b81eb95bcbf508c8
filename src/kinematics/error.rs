//! Small `Copy` errors of the real-time path.

/// Why a kinematic mapping has no answer. `Copy`, no payload on the heap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KinError {
    /// An input contained NaN or an infinity.
    NonFinite,
    /// The wrist is farther from the shoulder than the stretched arm reaches
    /// (r_ref > r_SE + r_EW).
    OutOfReach,
    /// The wrist is closer to the shoulder than the folded arm allows
    /// (r_ref < |r_SE − r_EW|).
    TooClose,
    /// r_ref is reachable, but only with |q4| beyond its limit (eqs. 51–53).
    ElbowLimit,
    /// No arm angle satisfies all joint limits for this pose and branch.
    NoAdmissibleArmAngle,
    /// A rotation matrix was not orthonormal (tolerance 1e-6).
    NotARotation,
}

impl core::fmt::Display for KinError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let s = match self {
            KinError::NonFinite => "input is not finite",
            KinError::OutOfReach => "pose out of reach (wrist beyond the stretched arm)",
            KinError::TooClose => "pose too close (wrist inside the folded arm)",
            KinError::ElbowLimit => "shoulder-wrist distance needs q4 beyond its limit",
            KinError::NoAdmissibleArmAngle => "no arm angle satisfies the joint limits",
            KinError::NotARotation => "orientation is not a rotation",
        };
        f.write_str(s)
    }
}

impl std::error::Error for KinError {}
