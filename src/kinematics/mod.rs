//! Closed-form kinematics of a 7-DOF S-R-S arm (the paper's Sections 3 and 4).
//!
//! Pure, allocation-free and fixed-size: every function takes an immutable
//! [`RobotModel`] by reference and returns values or fills caller-owned outputs.
//! One module per mapping of the paper:
//!
//! | module | mapping | equations |
//! |---|---|---|
//! | [`tsp`] | task space projection / surjection, pose ↔ p | 15–28 |
//! | [`elbow`] | r_ref → the elbow triangle θ_S, θ_W, \|q4\| | 31–38 |
//! | [`ik`](mod@ik) | (p, λ, branch) → q | 29–44, App. B |
//! | [`fk`](mod@fk) | q → (p, λ, branch) | 45–48 |
//! | [`manipulability`] | μ(q) and μ(p, λ) | 7, 11, App. A |
//! | [`admissible`] | joint limits → admissible λ intervals | 49–59, App. C, D |
//! | [`sweep`] | μ on a λ grid, peaks, refinement | Sec. 5.2.1, eq. 69 |
//!
//! plus [`reference`](mod@reference) (chained transforms and the geometric Jacobian, the
//! independent references the closed forms are tested against), [`batch`] and
//! [`sampling`] (Section 4.3).
//!
//! # Joint convention (stated once, here)
//! Joint values follow KUKA's convention as in the vendor URDF used by
//! ros2_control drivers: axes A1 z, A2 y, A3 z, **A4 −y**, A5 z, A6 y, A7 z;
//! zero is the arm stretched straight up. The paper's derivation takes joint 4
//! about +y, so its q4 is our −q4; everything else coincides. In this
//! convention the paper's *standard configuration* (eq. 30: q2 ≥ 0, q4 ≥ 0,
//! q6 ≥ 0 in its signs) is `q2 ≥ 0, q4 ≤ 0, q6 ≥ 0`, which is
//! [`Branch::STANDARD`]. Appendix A's μ² polynomial holds as printed in this
//! convention (verified against the Jacobian determinant in the tests).

pub mod admissible;
pub mod batch;
pub mod elbow;
pub mod error;
pub mod fk;
pub mod ik;
mod lanes;
pub mod manipulability;
pub mod reference;
pub mod robot;
pub mod rotation;
pub mod sampling;
pub mod sweep;
pub mod trig;
pub mod tsp;

pub use admissible::{
    AdmissibleSet, ArmAngleInterval, JointBound, LimitSide, PositionLimits, MAX_INTERVALS,
};
pub use elbow::{elbow_triangle, ElbowTriangle};
pub use error::KinError;
pub use fk::{fk, ArmState};
pub use ik::{ik, Branch, Sign};
pub use manipulability::{mu_from_joints, NullSpaceCoeffs};
pub use robot::{JointLimits, RobotModel, Tool};
pub use sweep::{Peak, SweepGrid, SweepResult, MAX_GRID_POINTS, MAX_PEAKS};
pub use tsp::{
    project, project_with_triangle, project_with_trig, surject, ParamTrig, ProjectionWithTriangle,
    TaskParams,
};

/// Seven joint values \[rad\], KUKA convention.
pub type Joints = nalgebra::SVector<f64, 7>;
