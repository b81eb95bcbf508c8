//! The parts of `srs_sim`, the simulated arm: its endpoints, and the
//! simulation loop that feeds the commands to the pure
//! [`crate::sim::SimArm`] and publishes `/joint_states`, the limit
//! violations and `/diagnostics`. `src/bin/srs_sim.rs` wires them to the
//! node and its parameters.
//!
//! Log records keep the binary's target `srs_sim`, so that
//! `--log-level srs_sim:=LEVEL` filters them as before.

use crate::config::node::SimSettings;
use crate::config::topics::SimTopics;
use crate::kinematics::Joints;
use crate::ros::args::NodeIdentity;
use crate::ros::convert::{self, CommandRejection};
use crate::ros::messages::{
    DiagnosticArray, DiagnosticStatus, Float64, Float64MultiArray, JointState, JointTrajectory,
};
use crate::ros::{self as ros, RosError, Throttle};
use crate::rt::clock::{now_ns, sleep_until_ns};
use crate::sim::{command_periods, Pacer, SimArm, SimConfig};
use log::{info, warn};
use ros2_client::{Node, Publisher, Subscription};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The node's default name.
pub const NODE: &str = "srs_sim";

/// The log target of every record below (the binary's own).
const LOG: &str = "srs_sim";

/// The command-line help.
pub const USAGE: &str = "usage: srs_sim [--ros-args [-p name:=value] [--params-file FILE] [-r __ns:=/ns] [-r __node:=name] [-r from:=to] [--log-level LEVEL]]\n\
parameters: robot, home_deg, latency_ms, noise_rad, rate_hz, seed, realtime_priority, freeze (see msg_config/srs_sim.params.yaml)";

/// The endpoints the simulation thread owns.
pub struct Io {
    cmd_array: Subscription<Float64MultiArray>,
    cmd_traj: Subscription<JointTrajectory>,
    joint_states: Publisher<JointState>,
    diagnostics: Publisher<DiagnosticArray>,
    limit_violations: Publisher<Float64>,
    /// The name of our `/diagnostics` status.
    status_name: String,
}

impl Io {
    /// Creates the subscriptions and publishers of `topics` on `node` and
    /// logs their resolved names (`rate_hz`: the joint states' rate).
    pub fn new(
        node: &mut Node,
        id: &NodeIdentity,
        t: &SimTopics,
        rate_hz: f64,
    ) -> Result<Self, RosError> {
        let (cmd_array, n1) =
            ros::subscription::<Float64MultiArray>(node, id, &t.commands_float64_multi_array)?;
        let (cmd_traj, n2) =
            ros::subscription::<JointTrajectory>(node, id, &t.commands_joint_trajectory)?;
        let (joint_states, n3) = ros::publisher::<JointState>(node, id, &t.joint_states)?;
        let (diagnostics, n4) = ros::publisher::<DiagnosticArray>(node, id, &t.diagnostics)?;
        let (limit_violations, n5) = ros::publisher::<Float64>(node, id, &t.limit_violations)?;
        info!(target: LOG, "sub {n1}, {n2}; pub {n3} at {rate_hz} Hz, {n4}, {n5}");
        Ok(Io {
            cmd_array,
            cmd_traj,
            joint_states,
            diagnostics,
            limit_violations,
            status_name: ros::diagnostic_name(id),
        })
    }
}

/// The simulated arm's configuration from the validated parameters (1 ms
/// nominal command period).
pub fn sim_config(s: &SimSettings) -> SimConfig {
    SimConfig {
        home_rad: Joints::from(s.home_rad),
        nominal_period_s: 0.001,
        latency_cycles: s.latency_cycles,
        noise_std_rad: s.noise_rad,
        seed: s.seed,
    }
}

/// Starts the thread `srs_sim-loop` (SCHED_FIFO if `realtime_priority` >
/// 0): the arm of `settings`, stepped at `rate_hz` until `stop`; `freeze`
/// is the settable parameter of that name.
pub fn spawn_loop(
    settings: &SimSettings,
    io: Io,
    stop: Arc<AtomicBool>,
    freeze: Arc<AtomicBool>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    let arm = SimArm::new(&settings.robot, sim_config(settings));
    let names = settings.robot.joint_names.clone();
    let hw = settings.robot.name.clone();
    let rate = settings.rate_hz;
    let prio = settings.realtime_priority;
    std::thread::Builder::new()
        .name("srs_sim-loop".into())
        .spawn(move || {
            match &set_fifo(prio) {
                Ok(s) => info!(target: LOG, "simulation loop: {s}"),
                Err(s) => warn!(target: LOG, "simulation loop: {s}"),
            }
            sim_loop(arm, io, names, hw, rate, &stop, &freeze)
        })
}

/// Switches the calling thread to SCHED_FIFO `prio` (0: leave it alone).
fn set_fifo(prio: i32) -> Result<String, String> {
    if prio <= 0 {
        return Ok("normal scheduling (realtime_priority 0)".into());
    }
    match crate::rt::sched::set_fifo(prio) {
        crate::rt::sched::SetupOutcome::Failed(rc) => Err(format!(
            "no SCHED_FIFO ({}): normal scheduling",
            std::io::Error::from_raw_os_error(rc)
        )),
        _ => Ok(format!("SCHED_FIFO {prio}")),
    }
}

/// Counters kept by the simulation loop besides [`SimArm::violations`].
#[derive(Default)]
struct LoopStats {
    malformed: u64,
    /// Control cycle of the last tagged command received.
    last_cycle: Option<u64>,
    last_command: Option<Joints>,
    published: u64,
    publish_failures: u64,
    /// How the commands arrived since the last diagnostics: the most
    /// drained in one tick, the longest time between ticks that drained
    /// any \[ns\], and when the last one did.
    window: Delivery,
    last_arrival_ns: Option<i64>,
}

/// How commands arrived over one diagnostics period (bunched or late
/// commands move an arm that applies the newest at its tick off the path).
#[derive(Clone, Copy, Debug, Default)]
struct Delivery {
    burst_max: u32,
    gap_max_ns: i64,
}

impl LoopStats {
    /// Records one tick that drained `n` commands at `now_ns`.
    fn arrivals(&mut self, n: u32, now_ns: i64) {
        if n == 0 {
            return;
        }
        self.window.burst_max = self.window.burst_max.max(n);
        if let Some(t) = self.last_arrival_ns {
            self.window.gap_max_ns = self.window.gap_max_ns.max(now_ns - t);
        }
        self.last_arrival_ns = Some(now_ns);
    }
}

/// Hands one received command (`cycle`: its sender's tag) to the arm,
/// counting and logging (throttled) malformed and limit-violating ones.
fn feed(
    arm: &mut SimArm,
    r: Result<[f64; 7], CommandRejection>,
    cycle: Option<u64>,
    stats: &mut LoopStats,
    throttle: &mut Throttle,
) {
    let periods = command_periods(cycle, stats.last_cycle);
    let last_cycle = stats.last_cycle;
    if cycle.is_some() {
        stats.last_cycle = cycle;
    }
    let before = arm.violations();
    let q = match r {
        Ok(q) => Joints::from(q),
        // let the arm count it as a non-finite command
        Err(CommandRejection::NonFinite) => Joints::from_element(f64::NAN),
        Err(e) => {
            stats.malformed += 1;
            if let Some(n) = throttle.ready() {
                warn!(target: LOG, "ignoring malformed command: {e} (+{n} suppressed messages)");
            }
            return;
        }
    };
    let prev = stats
        .last_command
        .replace(q)
        .unwrap_or_else(|| arm.position());
    arm.command_after(&q, periods);
    let after = arm.violations();
    if after != before {
        if let Some(n) = throttle.ready() {
            let what = if after.non_finite > before.non_finite {
                "non-finite values"
            } else if after.position > before.position {
                "position limit"
            } else {
                "velocity limit"
            };
            let deg: Vec<String> = q.iter().map(|x| format!("{:.3}", x.to_degrees())).collect();
            let prev: Vec<String> = prev
                .iter()
                .map(|x| format!("{:.3}", x.to_degrees()))
                .collect();
            warn!(target: LOG, "limit violation ({what}): command [{}] deg (cycle {cycle:?}) after [{}] deg (cycle {last_cycle:?}), judged over {periods} period(s), total {} (+{n} suppressed messages)", deg.join(", "), prev.join(", "), after.total());
        }
    }
}

/// The `/diagnostics` status of the arm: level, message and values.
fn status(
    arm: &SimArm,
    stats: &LoopStats,
    rate_hz: f64,
) -> (u8, String, Vec<(&'static str, String)>) {
    let viol = arm.violations();
    let (level, message) = if viol.total() > 0 {
        (
            DiagnosticStatus::ERROR,
            format!("{} limit-violating commands", viol.total()),
        )
    } else if arm.frozen() {
        (
            DiagnosticStatus::WARN,
            "frozen: the arm stands still".to_string(),
        )
    } else {
        (DiagnosticStatus::OK, "ok".to_string())
    };
    let values = vec![
        ("limit_violations", viol.total().to_string()),
        ("commands_received", arm.commands_received().to_string()),
        ("position_violations", viol.position.to_string()),
        ("velocity_violations", viol.velocity.to_string()),
        ("nonfinite_commands", viol.non_finite.to_string()),
        ("malformed_commands", stats.malformed.to_string()),
        ("max_speed_ratio", format!("{:.4}", arm.max_speed_ratio())),
        ("joint_states_published", stats.published.to_string()),
        ("publish_failures", stats.publish_failures.to_string()),
        ("rate_hz", format!("{rate_hz}")),
        ("frozen", arm.frozen().to_string()),
        // since the previous diagnostics
        ("command_burst_max", stats.window.burst_max.to_string()),
        (
            "command_gap_ms_max",
            format!("{:.1}", stats.window.gap_max_ns as f64 * 1e-6),
        ),
    ];
    (level, message, values)
}

/// The loop: at each deadline, apply `freeze`, drain the queued commands,
/// step the arm and publish its joint states (and, at 10 Hz and 1 Hz, the
/// violation count and the diagnostics), until `stop`.
fn sim_loop(
    mut arm: SimArm,
    io: Io,
    names: [String; 7],
    hw: String,
    rate_hz: f64,
    stop: &AtomicBool,
    freeze: &AtomicBool,
) {
    let mut pacer = Pacer::new(rate_hz, now_ns());
    let dt = pacer.period_s();
    let mut stats = LoopStats::default();
    let mut cmd_throttle = Throttle::new(Duration::from_secs(1));
    let mut pub_throttle = Throttle::new(Duration::from_secs(5));
    let mut next_counter = pacer.deadline_ns();
    let mut next_diag = pacer.deadline_ns();
    while !stop.load(Ordering::Relaxed) {
        sleep_until_ns(pacer.deadline_ns());
        let frozen = freeze.load(Ordering::Relaxed);
        if frozen != arm.frozen() {
            arm.set_frozen(frozen);
            info!(
                target: LOG,
                "{}",
                if frozen {
                    "frozen: the arm stands still"
                } else {
                    "released"
                }
            );
        }
        // drain every queued command in arrival order (the velocity check
        // compares consecutive commands)
        let before = arm.commands_received();
        while let Ok(Some((m, _))) = io.cmd_array.take() {
            feed(
                &mut arm,
                convert::joints_from_multi_array(&m),
                convert::command_cycle(&m),
                &mut stats,
                &mut cmd_throttle,
            );
        }
        while let Ok(Some((m, _))) = io.cmd_traj.take() {
            feed(
                &mut arm,
                convert::joints_from_trajectory(&m, &names),
                None,
                &mut stats,
                &mut cmd_throttle,
            );
        }
        let drained = arm.commands_received().saturating_sub(before);
        stats.arrivals(u32::try_from(drained).unwrap_or(u32::MAX), now_ns());
        arm.step(dt);
        let q: [f64; 7] = arm.measured().into();
        let v: [f64; 7] = arm.velocity().into();
        match io
            .joint_states
            .publish(convert::joint_state(&names, &q, &v))
        {
            Ok(()) => stats.published += 1,
            Err(e) => {
                stats.publish_failures += 1;
                if let Some(n) = pub_throttle.ready() {
                    warn!(target: LOG, "joint_states publish failed: {e:?} (+{n} suppressed)");
                }
            }
        }
        let now = now_ns();
        if now >= next_counter {
            next_counter = now + 100_000_000;
            let _ = io
                .limit_violations
                .publish(convert::float64(arm.violations().total() as f64));
        }
        if now >= next_diag {
            next_diag = now + 1_000_000_000;
            let (level, message, values) = status(&arm, &stats, rate_hz);
            stats.window = Delivery::default();
            let _ = io.diagnostics.publish(convert::diagnostic_array(
                level,
                &io.status_name,
                &message,
                &hw,
                values,
            ));
        }
        // After a long stall (stopped, starved) the pacer re-anchors instead
        // of a burst of joint states, but the arm's own time runs on,
        // without publishing: a frozen arm would be left, after a stall
        // during an elbow swing, far behind the commands it already received.
        for _ in 0..pacer.advance(now) {
            arm.step(dt);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::RobotModel;

    fn arm() -> SimArm {
        SimArm::new(&RobotModel::kuka_iiwa14_r820(), SimConfig::default())
    }

    fn value<'a>(values: &'a [(&str, String)], key: &str) -> &'a str {
        &values.iter().find(|(k, _)| *k == key).unwrap().1
    }

    #[test]
    fn malformed_commands_are_counted_and_not_applied() {
        let (mut a, mut stats) = (arm(), LoopStats::default());
        let mut th = Throttle::new(Duration::from_secs(1));
        feed(
            &mut a,
            Err(CommandRejection::Shape("3 values".into())),
            Some(5),
            &mut stats,
            &mut th,
        );
        assert_eq!((stats.malformed, a.commands_received()), (1, 0));
        assert_eq!(stats.last_cycle, Some(5), "the tag still counts");
        assert_eq!(stats.last_command, None);
    }

    #[test]
    fn non_finite_commands_count_as_violations() {
        let (mut a, mut stats) = (arm(), LoopStats::default());
        let mut th = Throttle::new(Duration::from_secs(1));
        feed(
            &mut a,
            Err(CommandRejection::NonFinite),
            None,
            &mut stats,
            &mut th,
        );
        assert_eq!(a.violations().non_finite, 1);
        assert_eq!(stats.malformed, 0);
        let (level, message, values) = status(&a, &stats, 1000.0);
        assert_eq!(level, DiagnosticStatus::ERROR);
        assert_eq!(message, "1 limit-violating commands");
        assert_eq!(value(&values, "nonfinite_commands"), "1");
    }

    #[test]
    fn a_lost_tagged_command_widens_the_velocity_check() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let (mut a, mut stats) = (arm(), LoopStats::default());
        let mut th = Throttle::new(Duration::from_secs(1));
        let mut q: [f64; 7] = a.position().into();
        feed(&mut a, Ok(q), Some(1), &mut stats, &mut th);
        // two cycles' worth of motion, tagged two cycles later (one lost)
        q[2] += robot.limits.velocity_rad_s[2] * 0.001 * 1.9;
        feed(&mut a, Ok(q), Some(3), &mut stats, &mut th);
        assert_eq!(a.violations().total(), 0);
        assert_eq!(stats.last_cycle, Some(3));
        // the same step untagged is judged over one period: too fast
        q[2] += robot.limits.velocity_rad_s[2] * 0.001 * 1.9;
        feed(&mut a, Ok(q), None, &mut stats, &mut th);
        assert_eq!(a.violations().velocity, 1);
        assert_eq!(
            stats.last_cycle,
            Some(3),
            "an untagged command keeps the tag"
        );
    }

    #[test]
    fn delivery_counts_bursts_and_gaps_between_arrivals() {
        let mut stats = LoopStats::default();
        stats.arrivals(1, 1_000_000);
        stats.arrivals(0, 2_000_000);
        stats.arrivals(0, 30_000_000);
        // 12 commands queued over a 30 ms stall arrive in one tick
        stats.arrivals(12, 31_000_000);
        stats.arrivals(1, 32_000_000);
        let a = arm();
        let (_, _, values) = status(&a, &stats, 1000.0);
        assert_eq!(value(&values, "command_burst_max"), "12");
        assert_eq!(value(&values, "command_gap_ms_max"), "30.0");
    }

    #[test]
    fn status_reports_ok_frozen_and_the_counters() {
        let (mut a, mut stats) = (arm(), LoopStats::default());
        stats.published = 7;
        let (level, message, values) = status(&a, &stats, 500.0);
        assert_eq!((level, message.as_str()), (DiagnosticStatus::OK, "ok"));
        assert_eq!(value(&values, "joint_states_published"), "7");
        assert_eq!(value(&values, "rate_hz"), "500");
        assert_eq!(value(&values, "frozen"), "false");
        a.set_frozen(true);
        let (level, message, values) = status(&a, &stats, 500.0);
        assert_eq!(level, DiagnosticStatus::WARN);
        assert_eq!(message, "frozen: the arm stands still");
        assert_eq!(value(&values, "frozen"), "true");
        assert_eq!(values.len(), 13);
    }

    #[test]
    fn priority_zero_leaves_scheduling_alone() {
        assert_eq!(
            set_fifo(0),
            Ok("normal scheduling (realtime_priority 0)".to_string())
        );
    }
}
