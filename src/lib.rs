//! # armangle
//!
//! Closed-form redundancy resolution for 7-DOF S-R-S arms (KUKA LBR iiwa 7 /
//! 14, LWR4+), after "Efficient Closed-Form Task Space Manipulability for a
//! 7-DOF Serial Robot" (Robotics 2019).
//!
//! - [`kinematics`]: pure, allocation-free closed forms (projection, IK, FK,
//!   manipulability, admissible arm-angle intervals, the sweep, batch).
//! - [`control`]: the pure controller step (selection, motion, planning).
//! - [`rt`]: the OS layer: clocks, real-time set-up, hand-offs, the 1 kHz thread.
//! - [`config`]: typed, validated YAML configuration (robot presets).
//! - [`tf`]: a tf2-style transform buffer (frame tree, history, interpolation).
//!
//! The core builds without the default features: `ros` (the ROS 2
//! adapter), `cli` (the `armangle` tool), `analysis` (statistics,
//! placement, plots) and `parallel` (the batch on all CPUs).
//!
//! # Example: the null space of one pose
//! ```
//! use armangle::kinematics::{admissible::admissible_set, sweep::sweep, *};
//!
//! let robot = RobotModel::kuka_iiwa14_r820();
//! // a TCP pose in the base frame (here made from task parameters, eq. 28)
//! let p = TaskParams { r_ref_m: 0.6, gamma_ref_rad: 0.2, beta_ref_rad: 1.1,
//!                      gamma_ee_rad: 0.5, beta_ee_rad: 1.3, psi_ee_rad: 0.0 };
//! let t_base_tcp = surject(&robot, &p);
//!
//! let p = project(&robot, &t_base_tcp, 0.0).unwrap();            // eqs. 25–27
//! let set = admissible_set(&robot, &p, Branch::STANDARD, 0.0).unwrap(); // eqs. 49–59
//! let coeffs = NullSpaceCoeffs::new(&robot, &p).unwrap();        // App. A + B
//! let grid = SweepGrid::one_degree();
//! let mut result = SweepResult::default();                       // fixed capacity
//! sweep(&coeffs, &set, &grid, &mut result);                      // Sec. 5.2.1
//!
//! let best = result.global_peak().unwrap();
//! let q = ik(&robot, &p, best.lambda_rad, Branch::STANDARD).unwrap(); // eqs. 39–42
//! assert!((mu_from_joints(&robot, &q) - best.mu).abs() < 1e-9);
//! for iv in set.intervals() {
//!     println!("λ ∈ [{:.1}°, {:.1}°] bounded by {:?} / {:?}",
//!              iv.lo_rad.to_degrees(), iv.hi_rad.to_degrees(), iv.lo_bound, iv.hi_bound);
//! }
//! ```

pub mod analysis;
#[cfg(feature = "cli")]
pub mod cli;
pub mod config;
pub mod control;
pub mod kinematics;
#[cfg(feature = "ros")]
pub mod ros;
pub mod rt;
pub mod sim;
pub mod tf;
pub mod viz;
