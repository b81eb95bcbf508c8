//! Typed parameters of the two ROS nodes, `armangle_node` and `srs_sim`
//! (the `ros__parameters` of `msg_config/*.params.yaml`), with validation
//! into domain types.
//!
//! Units are in the field names; every field has the default stated in its
//! doc comment, so an empty parameter file is valid. [`NodeParams::check`]
//! is the cheap range check used for run-time parameter changes;
//! [`NodeParams::validate`] also loads the robot. Pure: no ROS types here
//! (the adapter in `crate::ros::params` maps these to ROS parameters).

use super::robot::{load_robot_preset, RobotConfigError};
use crate::control::{SafetyParams, TuningParams};
use crate::kinematics::sweep::{SweepGrid, MAX_GRID_POINTS};
use crate::kinematics::RobotModel;
use serde::{Deserialize, Serialize};

/// Why a node parameter set was refused. The `Display` text is what a
/// rejected `set_parameters` call returns as its reason.
#[derive(Debug, thiserror::Error)]
pub enum NodeConfigError {
    /// A number outside its range.
    #[error("{name} = {value} out of range {range}")]
    OutOfRange {
        /// Parameter name.
        name: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The allowed range, e.g. `[0, 1]`.
        range: &'static str,
    },
    /// A value that is wrong for another reason.
    #[error("{name}: {what}")]
    Invalid {
        /// Parameter name.
        name: &'static str,
        /// What is wrong.
        what: String,
    },
    /// The robot could not be loaded.
    #[error("robot: {0}")]
    Robot(#[from] RobotConfigError),
    /// Parameter values that do not fit the schema (unknown name, wrong type).
    #[error("parameters of {node}: {}", super::yaml_error_text(.source))]
    Schema {
        /// Node name.
        node: String,
        /// The cause.
        source: yaml_serde::Error,
    },
}

fn in_range(
    name: &'static str,
    v: f64,
    lo: f64,
    hi: f64,
    range: &'static str,
) -> Result<(), NodeConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(NodeConfigError::OutOfRange {
            name,
            value: v.to_string(),
            range,
        })
    }
}

fn int_in_range(
    name: &'static str,
    v: i64,
    lo: i64,
    hi: i64,
    range: &'static str,
) -> Result<(), NodeConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(NodeConfigError::OutOfRange {
            name,
            value: v.to_string(),
            range,
        })
    }
}

/// Which message type and topic carry the joint commands.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandInterface {
    /// `std_msgs/Float64MultiArray` (ros2_control forward_command_controller).
    #[default]
    Float64MultiArray,
    /// `trajectory_msgs/JointTrajectory` with one point
    /// (ros2_control joint_trajectory_controller).
    JointTrajectory,
}

/// `armangle_node`'s parameters (ROS names = field names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeParams {
    /// Robot preset name or YAML path (`load_robot_preset`). Read-only.
    /// Default `kuka_iiwa14_r820`.
    pub robot: String,
    /// Frame targets must be given in; empty = the robot's `base_frame`.
    /// Read-only. Default empty.
    pub base_frame: String,
    /// Joint-limit margin \[deg\], [0, 20]. Read-only. Default 2.
    pub limit_margin_deg: f64,
    /// Following-error bound per joint A1..A7 \[deg\], each in (0, 90]:
    /// measured joints farther than this from the last command make the
    /// node hold at the measured joints. Read-only. Default 5 each.
    pub following_error_deg: Vec<f64>,
    /// Control cycle period \[µs\], [250, 20000]. Read-only. Default 1000.
    pub cycle_period_us: i64,
    /// Arm-angle sweep grid step \[deg\], [0.25, 10]. Read-only. Default 1.
    pub sweep_step_deg: f64,
    /// Peak-switch hysteresis h, [0, 1]. Default 0.05.
    pub hysteresis_ratio: f64,
    /// Peak-switch dwell time \[s\], [0, 10]. Default 0.05.
    pub dwell_time_s: f64,
    /// Max |dλ/dt| [deg/s], (0, 720]. Default 45.
    pub lambda_rate_max_deg_s: f64,
    /// Max |d²λ/dt²| [deg/s²], (0, 7200]. Default 90.
    pub lambda_accel_max_deg_s2: f64,
    /// Target staleness timeout \[s\], (0, 3600]. Default 0.5.
    pub target_timeout_s: f64,
    /// Joint-state staleness timeout \[s\], (0, 10]. Default 0.25.
    pub joint_state_timeout_s: f64,
    /// Stamp published headers with, and judge target stamps by, the time
    /// on `/clock` (`rosgraph_msgs/Clock`) instead of the wall clock; the
    /// control loop keeps its own clock. Read-only. Default false.
    pub use_sim_time: bool,
    /// Command message type. Read-only. Default `float64_multi_array`.
    pub command_interface: CommandInterface,
    /// SCHED_FIFO priority of the control thread, [0, 99]; 0 = normal
    /// scheduling. Read-only. Default 80.
    pub realtime_priority: i64,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) at start-up. Read-only. Default true.
    pub lock_memory: bool,
    /// CPU the control thread is pinned to, [-1, 1023]; -1 = not pinned.
    /// When pinned, the node's other threads are kept off that CPU.
    /// Read-only. Default -1.
    pub cpu_affinity: i64,
    /// CPU wake-up latency \[µs\] requested through `/dev/cpu_dma_latency`
    /// while the control loop runs, [-1, 10000]; -1 = no request. 0 keeps
    /// idle CPUs polling instead of halting, which shortens the control
    /// thread's wake-up (most in a VM). Read-only. Default 0.
    pub cpu_dma_latency_us: i64,
    /// The control thread wakes this long \[µs\] before each deadline and
    /// busy-waits to it, [0, 500]: hides that much wake-up latency for as
    /// much CPU time per cycle. Read-only. Default 0 (sleep to the deadline).
    pub deadline_spin_us: i64,
    /// In the deadline spin, run the control step once on a shadow
    /// controller with the latest inputs (output discarded), so that the
    /// real step finds code and data in the caches; needs
    /// `deadline_spin_us` > 0, at least the step's cold time (about 20 µs).
    /// Costs one more step of CPU time per cycle. Read-only. Default false.
    pub cache_warm_up: bool,
    /// Rate of `~/arm_angle` and `~/manipulability` \[Hz\], (0, 1000].
    /// Read-only. Default 100.
    pub telemetry_rate_hz: f64,
    /// Rate of `~/null_space_profile` \[Hz\], (0, 100]. Read-only. Default 10.
    pub profile_rate_hz: f64,
    /// Rate of `/diagnostics` \[Hz\], (0, 100]. Read-only. Default 1.
    pub diagnostics_rate_hz: f64,
    /// Rate of `~/markers` \[Hz\], (0, 100]. Read-only. Default 20.
    pub markers_rate_hz: f64,
}

impl Default for NodeParams {
    fn default() -> Self {
        NodeParams {
            robot: "kuka_iiwa14_r820".into(),
            base_frame: String::new(),
            limit_margin_deg: 2.0,
            following_error_deg: vec![5.0; 7],
            cycle_period_us: 1000,
            sweep_step_deg: 1.0,
            hysteresis_ratio: 0.05,
            dwell_time_s: 0.05,
            lambda_rate_max_deg_s: 45.0,
            lambda_accel_max_deg_s2: 90.0,
            target_timeout_s: 0.5,
            joint_state_timeout_s: 0.25,
            use_sim_time: false,
            command_interface: CommandInterface::Float64MultiArray,
            realtime_priority: 80,
            lock_memory: true,
            cpu_affinity: -1,
            cpu_dma_latency_us: 0,
            deadline_spin_us: 0,
            cache_warm_up: false,
            telemetry_rate_hz: 100.0,
            profile_rate_hz: 10.0,
            diagnostics_rate_hz: 1.0,
            markers_rate_hz: 20.0,
        }
    }
}

/// `armangle_node`'s validated settings, in domain types and SI units.
#[derive(Clone, Debug)]
pub struct NodeSettings {
    /// The robot model.
    pub robot: RobotModel,
    /// Frame targets must be given in.
    pub base_frame: String,
    /// Run-time tunable parameters.
    pub tuning: TuningParams,
    /// Start-up-only safety parameters.
    pub safety: SafetyParams,
    /// The sweep grid step \[rad\] (a divisor of 2π, see [`SweepGrid::new`]).
    pub sweep_step_rad: f64,
    /// Command message type.
    pub command_interface: CommandInterface,
    /// SCHED_FIFO priority, 0 = none.
    pub realtime_priority: i32,
    /// mlockall at start-up.
    pub lock_memory: bool,
    /// CPU to pin the control thread to.
    pub cpu_affinity: Option<usize>,
    /// PM QoS CPU latency request \[µs\], if any.
    pub cpu_dma_latency_us: Option<i32>,
    /// Busy-wait before each deadline \[ns\].
    pub deadline_spin_ns: i64,
    /// Warm-up step in the deadline spin.
    pub cache_warm_up: bool,
    /// Telemetry, profile and diagnostics rates \[Hz\].
    pub telemetry_rate_hz: f64,
    /// Null-space profile rate \[Hz\].
    pub profile_rate_hz: f64,
    /// Diagnostics rate \[Hz\].
    pub diagnostics_rate_hz: f64,
    /// `~/markers` rate \[Hz\].
    pub markers_rate_hz: f64,
}

impl NodeParams {
    /// Parameters that cannot change after start-up (safety and structure).
    pub const READ_ONLY: &'static [&'static str] = &[
        "robot",
        "base_frame",
        "limit_margin_deg",
        "following_error_deg",
        "cycle_period_us",
        "sweep_step_deg",
        "use_sim_time",
        "command_interface",
        "realtime_priority",
        "lock_memory",
        "cpu_affinity",
        "cpu_dma_latency_us",
        "deadline_spin_us",
        "cache_warm_up",
        "telemetry_rate_hz",
        "profile_rate_hz",
        "diagnostics_rate_hz",
        "markers_rate_hz",
    ];

    /// Range checks of every field; no file access. The error names the
    /// parameter and its range.
    pub fn check(&self) -> Result<(), NodeConfigError> {
        self.check_controller()?;
        self.check_realtime()?;
        self.check_rates()
    }

    /// The robot, the cycle, the sweep grid and the controller's tuning and
    /// safety limits.
    fn check_controller(&self) -> Result<(), NodeConfigError> {
        if self.robot.is_empty() {
            return Err(NodeConfigError::Invalid {
                name: "robot",
                what: "must not be empty".into(),
            });
        }
        in_range(
            "limit_margin_deg",
            self.limit_margin_deg,
            0.0,
            20.0,
            "[0, 20]",
        )?;
        int_in_range(
            "cycle_period_us",
            self.cycle_period_us,
            250,
            20_000,
            "[250, 20000]",
        )?;
        in_range(
            "sweep_step_deg",
            self.sweep_step_deg,
            0.25,
            10.0,
            "[0.25, 10]",
        )?;
        let n = (360.0 / self.sweep_step_deg).round();
        if n > MAX_GRID_POINTS as f64 {
            return Err(NodeConfigError::Invalid {
                name: "sweep_step_deg",
                what: format!("gives {n} > {MAX_GRID_POINTS} grid points"),
            });
        }
        in_range(
            "hysteresis_ratio",
            self.hysteresis_ratio,
            0.0,
            1.0,
            "[0, 1]",
        )?;
        in_range("dwell_time_s", self.dwell_time_s, 0.0, 10.0, "[0, 10]")?;
        if self.following_error_deg.len() != 7
            || !self
                .following_error_deg
                .iter()
                .all(|&v| v.is_finite() && v > 0.0 && v <= 90.0)
        {
            return Err(NodeConfigError::Invalid {
                name: "following_error_deg",
                what: format!(
                    "needs 7 values in (0, 90], got {:?}",
                    self.following_error_deg
                ),
            });
        }
        positive(
            "lambda_rate_max_deg_s",
            self.lambda_rate_max_deg_s,
            720.0,
            "(0, 720]",
        )?;
        positive(
            "lambda_accel_max_deg_s2",
            self.lambda_accel_max_deg_s2,
            7200.0,
            "(0, 7200]",
        )?;
        positive(
            "target_timeout_s",
            self.target_timeout_s,
            3600.0,
            "(0, 3600]",
        )?;
        positive(
            "joint_state_timeout_s",
            self.joint_state_timeout_s,
            10.0,
            "(0, 10]",
        )?;
        Ok(())
    }

    /// The real-time thread's set-up.
    fn check_realtime(&self) -> Result<(), NodeConfigError> {
        int_in_range(
            "realtime_priority",
            self.realtime_priority,
            0,
            99,
            "[0, 99]",
        )?;
        int_in_range("cpu_affinity", self.cpu_affinity, -1, 1023, "[-1, 1023]")?;
        int_in_range(
            "cpu_dma_latency_us",
            self.cpu_dma_latency_us,
            -1,
            10_000,
            "[-1, 10000]",
        )?;
        int_in_range(
            "deadline_spin_us",
            self.deadline_spin_us,
            0,
            500,
            "[0, 500]",
        )?;
        if self.cache_warm_up && self.deadline_spin_us == 0 {
            return Err(NodeConfigError::Invalid {
                name: "cache_warm_up",
                what: "needs deadline_spin_us > 0: the warm-up step runs in the deadline spin"
                    .into(),
            });
        }
        Ok(())
    }

    /// The publish rates.
    fn check_rates(&self) -> Result<(), NodeConfigError> {
        positive(
            "telemetry_rate_hz",
            self.telemetry_rate_hz,
            1000.0,
            "(0, 1000]",
        )?;
        positive("profile_rate_hz", self.profile_rate_hz, 100.0, "(0, 100]")?;
        positive(
            "diagnostics_rate_hz",
            self.diagnostics_rate_hz,
            100.0,
            "(0, 100]",
        )?;
        positive("markers_rate_hz", self.markers_rate_hz, 100.0, "(0, 100]")?;
        Ok(())
    }

    /// The run-time tunables in SI units (call after [`Self::check`]).
    pub fn tuning(&self) -> TuningParams {
        TuningParams {
            hysteresis_ratio: self.hysteresis_ratio,
            dwell_time_s: self.dwell_time_s,
            lambda_rate_max_rad_s: self.lambda_rate_max_deg_s.to_radians(),
            lambda_accel_max_rad_s2: self.lambda_accel_max_deg_s2.to_radians(),
            target_timeout_s: self.target_timeout_s,
            joint_state_timeout_s: self.joint_state_timeout_s,
        }
    }

    /// Checks everything, loads the robot, and converts to domain types.
    pub fn validate(&self) -> Result<NodeSettings, NodeConfigError> {
        self.check()?;
        let robot = load_robot_preset(&self.robot)?;
        self.validate_with_robot(robot)
    }

    /// As [`Self::validate`] with the robot already loaded (from the
    /// `robot_description` topic, see [`super::urdf::description_source`]).
    pub fn validate_with_robot(&self, robot: RobotModel) -> Result<NodeSettings, NodeConfigError> {
        self.check()?;
        let step = self.sweep_step_deg.to_radians();
        let grid = SweepGrid::new(step).map_err(|e| NodeConfigError::Invalid {
            name: "sweep_step_deg",
            what: format!("bad grid step {} rad", e.0),
        })?;
        let base_frame = if self.base_frame.is_empty() {
            robot.base_frame.clone()
        } else {
            self.base_frame.clone()
        };
        Ok(NodeSettings {
            base_frame,
            tuning: self.tuning(),
            safety: SafetyParams {
                limit_margin_rad: self.limit_margin_deg.to_radians(),
                cycle_period_s: self.cycle_period_us as f64 * 1e-6,
                following_error_rad: core::array::from_fn(|i| {
                    self.following_error_deg[i].to_radians()
                }),
            },
            sweep_step_rad: grid.step_rad(),
            command_interface: self.command_interface,
            realtime_priority: self.realtime_priority as i32,
            lock_memory: self.lock_memory,
            cpu_affinity: usize::try_from(self.cpu_affinity).ok(),
            cpu_dma_latency_us: i32::try_from(self.cpu_dma_latency_us)
                .ok()
                .filter(|&us| us >= 0),
            deadline_spin_ns: self.deadline_spin_us * 1000,
            cache_warm_up: self.cache_warm_up,
            telemetry_rate_hz: self.telemetry_rate_hz,
            profile_rate_hz: self.profile_rate_hz,
            diagnostics_rate_hz: self.diagnostics_rate_hz,
            markers_rate_hz: self.markers_rate_hz,
            robot,
        })
    }
}

fn positive(
    name: &'static str,
    v: f64,
    hi: f64,
    range: &'static str,
) -> Result<(), NodeConfigError> {
    if v.is_finite() && v > 0.0 && v <= hi {
        Ok(())
    } else {
        Err(NodeConfigError::OutOfRange {
            name,
            value: v.to_string(),
            range,
        })
    }
}

/// `srs_sim`'s parameters (ROS names = field names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Robot preset name or YAML path. Read-only. Default `kuka_iiwa14_r820`.
    pub robot: String,
    /// Start configuration \[deg\], A1..A7, within the limits. Read-only.
    /// Default `[0, 30, 0, -60, 0, 60, 0]` (non-singular, standard branch).
    pub home_deg: Vec<f64>,
    /// Command-to-motion latency \[ms\], [0, 64] (applied as whole command
    /// cycles of 1 ms, see `crate::sim::SimConfig::latency_cycles`).
    /// Read-only. Default 0.
    pub latency_ms: f64,
    /// Standard deviation of Gaussian noise on published positions \[rad\],
    /// [0, 0.1]. Read-only. Default 0.
    pub noise_rad: f64,
    /// `/joint_states` publish and simulation rate \[Hz\], [1, 2000]. Read-only.
    /// Default 1000.
    pub rate_hz: f64,
    /// Seed of the noise generator. Read-only. Default 1.
    pub seed: i64,
    /// SCHED_FIFO priority of the simulation loop thread, [0, 99]; 0 =
    /// normal scheduling. Below the controller's 80 by default: the sim
    /// stands in for hardware and must not starve the controller. Read-only.
    /// Default 70.
    pub realtime_priority: i64,
    /// While true the arm stands still whatever it is commanded, as a
    /// blocked arm or one with its drives off; commands are still received
    /// and checked. The one parameter settable at run time (for tests of
    /// the node's following-error guard). Default false.
    pub freeze: bool,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            robot: "kuka_iiwa14_r820".into(),
            home_deg: vec![0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0],
            latency_ms: 0.0,
            noise_rad: 0.0,
            rate_hz: 1000.0,
            seed: 1,
            realtime_priority: 70,
            freeze: false,
        }
    }
}

/// `srs_sim`'s validated settings.
#[derive(Clone, Debug)]
pub struct SimSettings {
    /// The simulated robot.
    pub robot: RobotModel,
    /// Start configuration \[rad\].
    pub home_rad: [f64; 7],
    /// Latency \[s\].
    pub latency_s: f64,
    /// Latency in 1 ms command cycles.
    pub latency_cycles: usize,
    /// Noise standard deviation \[rad\].
    pub noise_rad: f64,
    /// Rate \[Hz\].
    pub rate_hz: f64,
    /// Noise seed.
    pub seed: u64,
    /// SCHED_FIFO priority of the loop thread, 0 = none.
    pub realtime_priority: i32,
    /// The arm starts frozen.
    pub freeze: bool,
}

impl SimParams {
    /// Parameters that cannot change after start-up.
    pub const READ_ONLY: &'static [&'static str] = &[
        "robot",
        "home_deg",
        "latency_ms",
        "noise_rad",
        "rate_hz",
        "seed",
        "realtime_priority",
    ];

    /// Range checks; no file access.
    pub fn check(&self) -> Result<(), NodeConfigError> {
        if self.robot.is_empty() {
            return Err(NodeConfigError::Invalid {
                name: "robot",
                what: "must not be empty".into(),
            });
        }
        if self.home_deg.len() != 7 || !self.home_deg.iter().all(|v| v.is_finite()) {
            return Err(NodeConfigError::Invalid {
                name: "home_deg",
                what: format!("needs 7 finite values, got {:?}", self.home_deg),
            });
        }
        in_range("latency_ms", self.latency_ms, 0.0, 64.0, "[0, 64]")?;
        in_range("noise_rad", self.noise_rad, 0.0, 0.1, "[0, 0.1]")?;
        in_range("rate_hz", self.rate_hz, 1.0, 2000.0, "[1, 2000]")?;
        int_in_range(
            "realtime_priority",
            self.realtime_priority,
            0,
            99,
            "[0, 99]",
        )?;
        Ok(())
    }

    /// Checks, loads the robot, checks `home_deg` against its limits.
    pub fn validate(&self) -> Result<SimSettings, NodeConfigError> {
        self.check()?;
        let robot = load_robot_preset(&self.robot)?;
        let mut home_rad = [0.0; 7];
        for (i, (h, lim)) in self
            .home_deg
            .iter()
            .zip(robot.limits.position_rad)
            .enumerate()
        {
            home_rad[i] = h.to_radians();
            if home_rad[i].abs() > lim {
                return Err(NodeConfigError::Invalid {
                    name: "home_deg",
                    what: format!("A{} = {h}° outside ±{:.1}°", i + 1, lim.to_degrees()),
                });
            }
        }
        Ok(SimSettings {
            robot,
            home_rad,
            latency_s: self.latency_ms * 1e-3,
            latency_cycles: self.latency_ms.round() as usize,
            noise_rad: self.noise_rad,
            rate_hz: self.rate_hz,
            seed: self.seed as u64,
            realtime_priority: self.realtime_priority as i32,
            freeze: self.freeze,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        let s = NodeParams::default().validate().unwrap();
        assert_eq!(s.base_frame, "world");
        assert!(SimParams::default().validate().is_ok());
    }

    #[test]
    fn out_of_range_names_the_range() {
        let p = NodeParams {
            hysteresis_ratio: 2.0,
            ..Default::default()
        };
        assert_eq!(
            p.check().unwrap_err().to_string(),
            "hysteresis_ratio = 2 out of range [0, 1]"
        );
    }

    #[test]
    fn cache_warm_up_needs_a_deadline_spin() {
        let p = NodeParams {
            cache_warm_up: true,
            ..Default::default()
        };
        let e = p.check().unwrap_err().to_string();
        assert!(
            e.contains("cache_warm_up") && e.contains("deadline_spin_us"),
            "{e}"
        );
        let ok = NodeParams {
            deadline_spin_us: 50,
            ..p
        };
        assert!(ok.validate().unwrap().cache_warm_up);
    }

    #[test]
    fn unknown_field_is_refused() {
        let r: Result<NodeParams, _> = yaml_serde::from_str("hysteresis: 0.1");
        assert!(r.is_err());
    }
}
