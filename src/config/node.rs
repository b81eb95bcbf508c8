//! Typed parameters of the two ROS nodes, `armangle_node` and `srs_sim`
//! (the `ros__parameters` of `msg_config/*.params.yaml`), with validation
//! into domain types.
//!
//! Units are in the field names; every field has the default stated in its
//! doc comment, so an empty parameter file is valid. The ranges, read-only
//! flags and descriptions are in one table per node ([`NodeParams::PARAMS`],
//! [`SimParams::PARAMS`]; rows of [`ParamSpec`]): the checks, the read-only
//! sets and the ROS parameter descriptors are made from them.
//! [`NodeParams::check`] is the cheap range check used for run-time
//! parameter changes; [`NodeParams::validate`] also loads the robot. Pure:
//! no ROS types here (the adapter in `crate::ros::params` maps these to ROS
//! parameters).

use super::param_spec::{
    check_all, count_read_only, not_empty, read_only_names, ParamNum, ParamRange, ParamSpec,
};
use super::robot::load_robot_preset;
use crate::control::{SafetyParams, TuningParams};
use crate::kinematics::sweep::{SweepGrid, MAX_GRID_POINTS};
use crate::kinematics::RobotModel;
use serde::{Deserialize, Serialize};

pub use super::param_spec::NodeConfigError;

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

/// `armangle_node`'s parameters (ROS names = field names). Their ranges,
/// read-only flags and descriptions are in [`NodeParams::PARAMS`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeParams {
    /// Robot preset name or YAML path (`load_robot_preset`).
    /// Default `kuka_iiwa14_r820`.
    pub robot: String,
    /// Frame targets must be given in; empty = the robot's `base_frame`.
    /// Default empty.
    pub base_frame: String,
    /// Joint-limit margin \[deg\]. Default 2.
    pub limit_margin_deg: f64,
    /// Following-error bound per joint A1..A7 \[deg\]:
    /// measured joints farther than this from the last command make the
    /// node hold at the measured joints. Default 5 each.
    pub following_error_deg: Vec<f64>,
    /// Control cycle period \[µs\]. Default 1000.
    pub cycle_period_us: i64,
    /// Arm-angle sweep grid step \[deg\]. Default 1.
    pub sweep_step_deg: f64,
    /// Peak-switch hysteresis h. Default 0.05.
    pub hysteresis_ratio: f64,
    /// Peak-switch dwell time \[s\]. Default 0.05.
    pub dwell_time_s: f64,
    /// Max |dλ/dt| [deg/s]. Default 45.
    pub lambda_rate_max_deg_s: f64,
    /// Max |d²λ/dt²| [deg/s²]. Default 90.
    pub lambda_accel_max_deg_s2: f64,
    /// Target staleness timeout \[s\]. Default 0.5.
    pub target_timeout_s: f64,
    /// Joint-state staleness timeout \[s\]. Default 0.25.
    pub joint_state_timeout_s: f64,
    /// Stamp published headers with, and judge target stamps by, the time
    /// on `/clock` (`rosgraph_msgs/Clock`) instead of the wall clock; the
    /// control loop keeps its own clock. Default false.
    pub use_sim_time: bool,
    /// Command message type. Default `float64_multi_array`.
    pub command_interface: CommandInterface,
    /// SCHED_FIFO priority of the control thread; 0 = normal
    /// scheduling. Default 80.
    pub realtime_priority: i64,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) at start-up. Default true.
    pub lock_memory: bool,
    /// CPU the control thread is pinned to; -1 = not pinned.
    /// When pinned, the node's other threads are kept off that CPU.
    /// Default -1.
    pub cpu_affinity: i64,
    /// CPU wake-up latency \[µs\] requested through `/dev/cpu_dma_latency`
    /// while the control loop runs; -1 = no request. 0 keeps
    /// idle CPUs polling instead of halting, which shortens the control
    /// thread's wake-up (most in a VM). Default 0.
    pub cpu_dma_latency_us: i64,
    /// The control thread wakes this long \[µs\] before each deadline and
    /// busy-waits to it: hides that much wake-up latency for as
    /// much CPU time per cycle. Default 0 (sleep to the deadline).
    pub deadline_spin_us: i64,
    /// In the deadline spin, run the control step once on a shadow
    /// controller with the latest inputs (output discarded), so that the
    /// real step finds code and data in the caches; needs
    /// `deadline_spin_us` > 0, at least the step's cold time (about 20 µs).
    /// Costs one more step of CPU time per cycle. Default false.
    pub cache_warm_up: bool,
    /// Rate of `~/arm_angle` and `~/manipulability` \[Hz\].
    /// Default 100.
    pub telemetry_rate_hz: f64,
    /// Rate of `~/null_space_profile` \[Hz\]. Default 10.
    pub profile_rate_hz: f64,
    /// Rate of `/diagnostics` \[Hz\]. Default 1.
    pub diagnostics_rate_hz: f64,
    /// Rate of `~/markers` \[Hz\]. Default 20.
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
    /// The parameter table: name, range, read-only, description; the
    /// checks run in its order.
    pub const PARAMS: &'static [ParamSpec<NodeParams>] = NODE_PARAMS;

    /// Parameters that cannot change after start-up (safety and structure).
    pub const READ_ONLY: &'static [&'static str] = &NODE_READ_ONLY;

    /// Range checks of every field; no file access. The error names the
    /// parameter and its range.
    pub fn check(&self) -> Result<(), NodeConfigError> {
        check_all(Self::PARAMS, self)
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

/// `srs_sim`'s parameters (ROS names = field names). Their ranges,
/// read-only flags and descriptions are in [`SimParams::PARAMS`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Robot preset name or YAML path. Default `kuka_iiwa14_r820`.
    pub robot: String,
    /// Start configuration \[deg\], A1..A7, within the limits.
    /// Default `[0, 30, 0, -60, 0, 60, 0]` (non-singular, standard branch).
    pub home_deg: Vec<f64>,
    /// Command-to-motion latency \[ms\] (applied as whole command
    /// cycles of 1 ms, see `crate::sim::SimConfig::latency_cycles`).
    /// Default 0.
    pub latency_ms: f64,
    /// Standard deviation of Gaussian noise on published positions \[rad\].
    /// Default 0.
    pub noise_rad: f64,
    /// `/joint_states` publish and simulation rate \[Hz\].
    /// Default 1000.
    pub rate_hz: f64,
    /// Seed of the noise generator. Default 1.
    pub seed: i64,
    /// SCHED_FIFO priority of the simulation loop thread; 0 =
    /// normal scheduling. Below the controller's 80 by default: the sim
    /// stands in for hardware and must not starve the controller.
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
    /// The parameter table: name, range, read-only, description; the
    /// checks run in its order.
    pub const PARAMS: &'static [ParamSpec<SimParams>] = SIM_PARAMS;

    /// Parameters that cannot change after start-up.
    pub const READ_ONLY: &'static [&'static str] = &SIM_READ_ONLY;

    /// Range checks; no file access.
    pub fn check(&self) -> Result<(), NodeConfigError> {
        check_all(Self::PARAMS, self)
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

/// A row of a table below (`value`: the field its range applies to).
macro_rules! row {
    ($t:ty, $name:literal, $range:expr, $ro:expr, $desc:literal, $value:expr) => {
        row!($t, $name, $range, $ro, $desc, $value, None)
    };
    ($t:ty, $name:literal, $range:expr, $ro:expr, $desc:literal, $value:expr, $extra:expr) => {
        ParamSpec::<$t> {
            name: $name,
            range: $range,
            read_only: $ro,
            description: $desc,
            value: $value,
            extra: $extra,
        }
    };
}

use ParamRange::{Closed, LeftOpen};

/// Read-only at run time.
const RO: bool = true;
/// Settable at run time.
const RW: bool = false;

/// `armangle_node`'s parameters, in the order of their checks.
const NODE_PARAMS: &[ParamSpec<NodeParams>] = &[
    row!(NodeParams, "robot", ParamRange::None, RO,
        "robot preset name or YAML path", |_| ParamNum::None,
        Some(|p| not_empty("robot", &p.robot))),
    row!(NodeParams, "base_frame", ParamRange::None, RO,
        "frame target poses must be given in; empty = the robot's base_frame",
        |_| ParamNum::None),
    row!(NodeParams, "limit_margin_deg", Closed(0.0, 20.0), RO,
        "joint limits are tightened by this [deg]",
        |p| ParamNum::Float(p.limit_margin_deg)),
    row!(NodeParams, "cycle_period_us", Closed(250.0, 20_000.0), RO,
        "control cycle period [us]", |p| ParamNum::Int(p.cycle_period_us)),
    row!(NodeParams, "sweep_step_deg", Closed(0.25, 10.0), RO,
        "arm-angle sweep grid step [deg]", |p| ParamNum::Float(p.sweep_step_deg),
        Some(check_grid_points)),
    row!(NodeParams, "hysteresis_ratio", Closed(0.0, 1.0), RW,
        "switch peaks only if mu_new >= (1 + h) mu_tracked",
        |p| ParamNum::Float(p.hysteresis_ratio)),
    row!(NodeParams, "dwell_time_s", Closed(0.0, 10.0), RW,
        "how long the switch condition must hold [s]", |p| ParamNum::Float(p.dwell_time_s)),
    row!(NodeParams, "following_error_deg", ParamRange::EachLeftOpen(7, 0.0, 90.0), RO,
        "per joint A1..A7: the node holds at the measured joints when they are farther than this from the last command [deg]",
        |p| ParamNum::Floats(&p.following_error_deg)),
    row!(NodeParams, "lambda_rate_max_deg_s", LeftOpen(0.0, 720.0), RW,
        "max arm-angle rate [deg/s]", |p| ParamNum::Float(p.lambda_rate_max_deg_s)),
    row!(NodeParams, "lambda_accel_max_deg_s2", LeftOpen(0.0, 7200.0), RW,
        "max arm-angle acceleration [deg/s^2]", |p| ParamNum::Float(p.lambda_accel_max_deg_s2)),
    row!(NodeParams, "target_timeout_s", LeftOpen(0.0, 3600.0), RW,
        "hold when the target is older than this [s]", |p| ParamNum::Float(p.target_timeout_s)),
    row!(NodeParams, "joint_state_timeout_s", LeftOpen(0.0, 10.0), RW,
        "hold when joint states are older than this [s]",
        |p| ParamNum::Float(p.joint_state_timeout_s)),
    row!(NodeParams, "use_sim_time", ParamRange::None, RO,
        "stamp headers with, and judge target stamps by, the time on /clock instead of the wall clock",
        |_| ParamNum::None),
    row!(NodeParams, "command_interface", ParamRange::None, RO,
        "float64_multi_array or joint_trajectory", |_| ParamNum::None),
    row!(NodeParams, "realtime_priority", Closed(0.0, 99.0), RO,
        "SCHED_FIFO priority of the control thread, 0 = normal scheduling",
        |p| ParamNum::Int(p.realtime_priority)),
    row!(NodeParams, "lock_memory", ParamRange::None, RO, "mlockall at start-up",
        |_| ParamNum::None),
    row!(NodeParams, "cpu_affinity", Closed(-1.0, 1023.0), RO,
        "CPU the control thread is pinned to (the other threads keep off it), -1 = none",
        |p| ParamNum::Int(p.cpu_affinity)),
    row!(NodeParams, "cpu_dma_latency_us", Closed(-1.0, 10_000.0), RO,
        "CPU wake-up latency requested via /dev/cpu_dma_latency while running [us], -1 = none",
        |p| ParamNum::Int(p.cpu_dma_latency_us)),
    row!(NodeParams, "deadline_spin_us", Closed(0.0, 500.0), RO,
        "the control thread wakes this long before each deadline and busy-waits to it [us]",
        |p| ParamNum::Int(p.deadline_spin_us)),
    row!(NodeParams, "cache_warm_up", ParamRange::None, RO,
        "run the step once on a shadow controller in the deadline spin, so the real step finds warm caches (needs deadline_spin_us > 0)",
        |_| ParamNum::None, Some(check_warm_up_spin)),
    row!(NodeParams, "telemetry_rate_hz", LeftOpen(0.0, 1000.0), RO,
        "rate of ~/arm_angle and ~/manipulability [Hz]",
        |p| ParamNum::Float(p.telemetry_rate_hz)),
    row!(NodeParams, "profile_rate_hz", LeftOpen(0.0, 100.0), RO,
        "rate of ~/null_space_profile [Hz]", |p| ParamNum::Float(p.profile_rate_hz)),
    row!(NodeParams, "diagnostics_rate_hz", LeftOpen(0.0, 100.0), RO,
        "rate of /diagnostics [Hz]", |p| ParamNum::Float(p.diagnostics_rate_hz)),
    row!(NodeParams, "markers_rate_hz", LeftOpen(0.0, 100.0), RO,
        "rate of ~/markers (visualization_msgs/MarkerArray for RViz) [Hz]",
        |p| ParamNum::Float(p.markers_rate_hz)),
];

const NODE_READ_ONLY: [&str; count_read_only(NODE_PARAMS)] = read_only_names(NODE_PARAMS);

/// The sweep grid of `sweep_step_deg` fits [`MAX_GRID_POINTS`].
fn check_grid_points(p: &NodeParams) -> Result<(), NodeConfigError> {
    let n = (360.0 / p.sweep_step_deg).round();
    if n > MAX_GRID_POINTS as f64 {
        return Err(NodeConfigError::Invalid {
            name: "sweep_step_deg",
            what: format!("gives {n} > {MAX_GRID_POINTS} grid points"),
        });
    }
    Ok(())
}

/// The warm-up step runs in the deadline spin, so it needs one.
fn check_warm_up_spin(p: &NodeParams) -> Result<(), NodeConfigError> {
    if p.cache_warm_up && p.deadline_spin_us == 0 {
        return Err(NodeConfigError::Invalid {
            name: "cache_warm_up",
            what: "needs deadline_spin_us > 0: the warm-up step runs in the deadline spin".into(),
        });
    }
    Ok(())
}

/// `srs_sim`'s parameters, in the order of their checks.
const SIM_PARAMS: &[ParamSpec<SimParams>] = &[
    row!(
        SimParams,
        "robot",
        ParamRange::None,
        RO,
        "robot preset name or YAML path",
        |_| ParamNum::None,
        Some(|p| not_empty("robot", &p.robot))
    ),
    row!(
        SimParams,
        "home_deg",
        ParamRange::None,
        RO,
        "start configuration A1..A7 [deg]",
        |_| ParamNum::None,
        Some(check_home)
    ),
    row!(
        SimParams,
        "latency_ms",
        Closed(0.0, 64.0),
        RO,
        "command-to-motion latency [ms], whole 1 ms cycles",
        |p| ParamNum::Float(p.latency_ms)
    ),
    row!(
        SimParams,
        "noise_rad",
        Closed(0.0, 0.1),
        RO,
        "std. dev. of Gaussian noise on published positions [rad]",
        |p| ParamNum::Float(p.noise_rad)
    ),
    row!(
        SimParams,
        "rate_hz",
        Closed(1.0, 2000.0),
        RO,
        "/joint_states and simulation rate [Hz]",
        |p| ParamNum::Float(p.rate_hz)
    ),
    row!(
        SimParams,
        "seed",
        ParamRange::None,
        RO,
        "noise seed",
        |_| ParamNum::None
    ),
    row!(
        SimParams,
        "realtime_priority",
        Closed(0.0, 99.0),
        RO,
        "SCHED_FIFO priority of the simulation loop, 0 = normal scheduling",
        |p| ParamNum::Int(p.realtime_priority)
    ),
    row!(
        SimParams,
        "freeze",
        ParamRange::None,
        RW,
        "the arm stands still whatever it is commanded (blocked, drives off); settable",
        |_| ParamNum::None
    ),
];

const SIM_READ_ONLY: [&str; count_read_only(SIM_PARAMS)] = read_only_names(SIM_PARAMS);

/// `home_deg` has seven finite values (its limits need the robot, see
/// [`SimParams::validate`]).
fn check_home(p: &SimParams) -> Result<(), NodeConfigError> {
    if p.home_deg.len() != 7 || !p.home_deg.iter().all(|v| v.is_finite()) {
        return Err(NodeConfigError::Invalid {
            name: "home_deg",
            what: format!("needs 7 finite values, got {:?}", p.home_deg),
        });
    }
    Ok(())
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

    /// Every field of both structs has exactly one row, and no row lacks a field.
    #[test]
    fn the_tables_cover_every_field() {
        fn names<T: Serialize>(t: &T) -> Vec<String> {
            let v = yaml_serde::to_value(t).unwrap();
            let mut n: Vec<String> = v
                .as_mapping()
                .unwrap()
                .keys()
                .map(|k| k.as_str().unwrap().to_string())
                .collect();
            n.sort();
            n
        }
        fn rows<T>(t: &[ParamSpec<T>]) -> Vec<String> {
            let mut n: Vec<String> = t.iter().map(|p| p.name.to_string()).collect();
            n.sort();
            n
        }
        assert_eq!(names(&NodeParams::default()), rows(NodeParams::PARAMS));
        assert_eq!(names(&SimParams::default()), rows(SimParams::PARAMS));
        assert_eq!(NodeParams::READ_ONLY.len(), 18);
        assert_eq!(
            SimParams::READ_ONLY,
            [
                "robot",
                "home_deg",
                "latency_ms",
                "noise_rad",
                "rate_hz",
                "seed",
                "realtime_priority"
            ]
        );
    }

    #[test]
    fn range_errors_keep_their_text() {
        let e = |p: NodeParams| p.check().unwrap_err().to_string();
        let d = NodeParams::default;
        assert_eq!(
            e(NodeParams {
                cycle_period_us: 100,
                ..d()
            }),
            "cycle_period_us = 100 out of range [250, 20000]"
        );
        assert_eq!(
            e(NodeParams {
                lambda_rate_max_deg_s: 0.0,
                ..d()
            }),
            "lambda_rate_max_deg_s = 0 out of range (0, 720]"
        );
        assert_eq!(
            e(NodeParams {
                sweep_step_deg: f64::NAN,
                ..d()
            }),
            "sweep_step_deg = NaN out of range [0.25, 10]"
        );
        assert_eq!(
            e(NodeParams {
                following_error_deg: vec![5.0; 6],
                ..d()
            }),
            "following_error_deg: needs 7 values in (0, 90], got [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]"
        );
        assert_eq!(
            e(NodeParams {
                robot: String::new(),
                ..d()
            }),
            "robot: must not be empty"
        );
        let s = SimParams {
            rate_hz: 0.5,
            ..SimParams::default()
        };
        assert_eq!(
            s.check().unwrap_err().to_string(),
            "rate_hz = 0.5 out of range [1, 2000]"
        );
        let s = SimParams {
            home_deg: vec![0.0; 3],
            ..SimParams::default()
        };
        assert_eq!(
            s.check().unwrap_err().to_string(),
            "home_deg: needs 7 finite values, got [0.0, 0.0, 0.0]"
        );
    }

    #[test]
    fn unknown_field_is_refused() {
        let r: Result<NodeParams, _> = yaml_serde::from_str("hysteresis: 0.1");
        assert!(r.is_err());
    }
}
