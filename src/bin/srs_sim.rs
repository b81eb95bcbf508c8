//! `srs_sim`: a simulated 7-DOF arm for armangle_node.
//!
//! Subscribes to joint position commands (`/forward_position_controller/commands`,
//! `std_msgs/Float64MultiArray`, and `/joint_trajectory_controller/joint_trajectory`,
//! `trajectory_msgs/JointTrajectory`), tracks them with the pure
//! [`armangle::sim::SimArm`] within the robot's velocity and acceleration
//! limits, and publishes `/joint_states` at `rate_hz` (default 1 kHz) from a
//! dedicated thread sleeping to absolute deadlines. Every command that
//! violates a limit is counted (and logged, throttled); counts are on
//! `/diagnostics` (1 Hz) and `~/limit_violations` (10 Hz).
//!
//! Usage: `srs_sim [--ros-args -p name:=value --params-file FILE -r __ns:=/ns ...]`.

use armangle::config::node::SimParams;
use armangle::config::topics::TopicsConfig;
use armangle::kinematics::Joints;
use armangle::ros::args::RosArgs;
use armangle::ros::convert::{self, CommandRejection};
use armangle::ros::messages::{
    DiagnosticArray, DiagnosticStatus, Float64, Float64MultiArray, JointState, JointTrajectory,
};
use armangle::ros::{self as ros, params, RosError, Throttle};
use armangle::rt::clock::{now_ns, sleep_until_ns};
use armangle::sim::{SimArm, SimConfig};
use log::{error, info, warn};
use ros2_client::{NodeName, Publisher, Subscription};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const NODE: &str = "srs_sim";
/// Up to this much lateness the loop catches up cycle by cycle (so short
/// hiccups, e.g. a slow publish, do not lower the 1 kHz rate); beyond it,
/// it re-anchors \[ns\].
const MAX_CATCH_UP_NS: i64 = 20_000_000;
/// After a longer stall the arm is moved through the lost time in cycle
/// steps, up to this long \[s\] (enough to cross any joint's range at its
/// limits), as a real arm keeps moving while its driver process is starved.
const MAX_STALL_CATCH_UP_S: f64 = 10.0;
const USAGE: &str = "usage: srs_sim [--ros-args [-p name:=value] [--params-file FILE] [-r __ns:=/ns] [-r __node:=name] [-r from:=to] [--log-level LEVEL]]\n\
parameters: robot, home_deg, latency_ms, noise_rad, rate_hz, seed, realtime_priority, freeze (see msg_config/srs_sim.params.yaml)";

fn main() {
    let args = match RosArgs::parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("srs_sim: {e}\n{USAGE}");
            std::process::exit(2);
        }
    };
    if args.app_args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return;
    }
    if let Some(a) = args.app_args.first() {
        eprintln!("srs_sim: unexpected argument '{a}'\n{USAGE}");
        std::process::exit(2);
    }
    ros::init_logging(args.log_filter());
    if let Err(e) = run(&args) {
        error!("srs_sim: {e}");
        std::process::exit(1);
    }
}

/// The endpoints the simulation thread owns.
struct Io {
    cmd_array: Subscription<Float64MultiArray>,
    cmd_traj: Subscription<JointTrajectory>,
    joint_states: Publisher<JointState>,
    diagnostics: Publisher<DiagnosticArray>,
    limit_violations: Publisher<Float64>,
    /// The name of our `/diagnostics` status.
    status_name: String,
}

fn run(args: &RosArgs) -> Result<(), Box<dyn std::error::Error>> {
    let id = args.identity(NODE)?;
    let p: SimParams =
        params::load_layered(args, &id, NODE, Some(&params::default_params_file(NODE)))?;
    let settings = p.validate()?;
    let topics = TopicsConfig::load_default()?;
    let t = &topics.srs_sim;

    let (ctx, env) = ros::context_from_env()?;
    info!(
        "{}: ROS_DOMAIN_ID={} discovery={:?}",
        id.fully_qualified_name(),
        env.domain_id,
        env.range
    );
    let shared = Arc::new(Mutex::new(p.clone()));
    // `freeze`, the one settable parameter, reaches the simulation loop wait-free.
    let freeze = Arc::new(AtomicBool::new(settings.freeze));
    let freeze_set = Arc::clone(&freeze);
    let opts = params::node_options(
        Arc::clone(&shared),
        Box::new(move |p: &SimParams| freeze_set.store(p.freeze, Ordering::Relaxed)),
    );
    let mut node = ctx
        .new_node(
            NodeName::new(&id.namespace, &id.name).map_err(|e| RosError::create("node name", e))?,
            opts,
        )
        .map_err(|e| RosError::create("node", e))?;
    ros::attach_rosout(&node);
    let param_services = params::ParameterServices::new(&mut node, shared)?;

    let (cmd_array, n1) =
        ros::subscription::<Float64MultiArray>(&mut node, &id, &t.commands_float64_multi_array)?;
    let (cmd_traj, n2) =
        ros::subscription::<JointTrajectory>(&mut node, &id, &t.commands_joint_trajectory)?;
    let (joint_states, n3) = ros::publisher::<JointState>(&mut node, &id, &t.joint_states)?;
    let (diagnostics, n4) = ros::publisher::<DiagnosticArray>(&mut node, &id, &t.diagnostics)?;
    let (limit_violations, n5) = ros::publisher::<Float64>(&mut node, &id, &t.limit_violations)?;
    info!(
        "sub {n1}, {n2}; pub {n3} at {} Hz, {n4}, {n5}",
        settings.rate_hz
    );

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    // No ros2-client spinner: it only serves graph events this node does not
    // use, and it would subscribe /clock with the wrong type.
    let node = Arc::new(node);
    rt.spawn(param_services.serve(Arc::clone(&node)));
    rt.spawn(ros::graph::reannounce(ctx.clone()));

    let stop = Arc::new(AtomicBool::new(false));
    let stop_sim = Arc::clone(&stop);
    let io = Io {
        cmd_array,
        cmd_traj,
        joint_states,
        diagnostics,
        limit_violations,
        status_name: ros::diagnostic_name(&id),
    };
    let cfg = SimConfig {
        home_rad: Joints::from(settings.home_rad),
        nominal_period_s: 0.001,
        latency_cycles: settings.latency_cycles,
        noise_std_rad: settings.noise_rad,
        seed: settings.seed,
    };
    let arm = SimArm::new(&settings.robot, cfg);
    let names = settings.robot.joint_names.clone();
    let hw = settings.robot.name.clone();
    let rate = settings.rate_hz;
    let prio = settings.realtime_priority;
    let sim = std::thread::Builder::new()
        .name("srs_sim-loop".into())
        .spawn(move || {
            let rt = set_fifo(prio);
            match &rt {
                Ok(s) => info!("simulation loop: {s}"),
                Err(s) => warn!("simulation loop: {s}"),
            }
            sim_loop(arm, io, names, hw, rate, &stop_sim, &freeze)
        })?;

    rt.block_on(ros::wait_for_signal());
    info!("shutting down");
    stop.store(true, Ordering::Relaxed);
    if sim.join().is_err() {
        error!("simulation thread panicked");
    }
    drop(node);
    rt.shutdown_timeout(Duration::from_millis(500));
    Ok(())
}

/// Switches the calling thread to SCHED_FIFO `prio` (0: leave it alone).
fn set_fifo(prio: i32) -> Result<String, String> {
    if prio <= 0 {
        return Ok("normal scheduling (realtime_priority 0)".into());
    }
    match armangle::rt::sched::set_fifo(prio) {
        armangle::rt::sched::SetupOutcome::Failed(rc) => Err(format!(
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
}

fn feed(
    arm: &mut SimArm,
    r: Result<[f64; 7], CommandRejection>,
    cycle: Option<u64>,
    stats: &mut LoopStats,
    throttle: &mut Throttle,
) {
    // Sender cycles since the previous command received (1 when untagged):
    // a lost message must not make the next one look too fast.
    let periods = match (cycle, stats.last_cycle) {
        (Some(c), Some(p)) if c > p => c - p,
        _ => 1,
    };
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
                warn!("ignoring malformed command: {e} (+{n} suppressed messages)");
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
            warn!("limit violation ({what}): command [{}] deg (cycle {cycle:?}) after [{}] deg (cycle {last_cycle:?}), judged over {periods} period(s), total {} (+{n} suppressed messages)", deg.join(", "), prev.join(", "), after.total());
        }
    }
}

fn sim_loop(
    mut arm: SimArm,
    io: Io,
    names: [String; 7],
    hw: String,
    rate_hz: f64,
    stop: &AtomicBool,
    freeze: &AtomicBool,
) {
    let period_ns = (1e9 / rate_hz).round() as i64;
    let dt = period_ns as f64 * 1e-9;
    let mut stats = LoopStats::default();
    let mut cmd_throttle = Throttle::new(Duration::from_secs(1));
    let mut pub_throttle = Throttle::new(Duration::from_secs(5));
    let mut deadline = now_ns() + period_ns;
    let mut next_counter = deadline;
    let mut next_diag = deadline;
    while !stop.load(Ordering::Relaxed) {
        sleep_until_ns(deadline);
        let frozen = freeze.load(Ordering::Relaxed);
        if frozen != arm.frozen() {
            arm.set_frozen(frozen);
            info!(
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
                    warn!("joint_states publish failed: {e:?} (+{n} suppressed)");
                }
            }
        }
        let now = now_ns();
        let viol = arm.violations();
        if now >= next_counter {
            next_counter = now + 100_000_000;
            let _ = io
                .limit_violations
                .publish(convert::float64(viol.total() as f64));
        }
        if now >= next_diag {
            next_diag = now + 1_000_000_000;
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
            ];
            let _ = io.diagnostics.publish(convert::diagnostic_array(
                level,
                &io.status_name,
                &message,
                &hw,
                values,
            ));
        }
        deadline += period_ns;
        if now > deadline + MAX_CATCH_UP_NS {
            // Long stall (stopped, starved): re-anchor instead of a burst of
            // joint states, but let the arm's own time run on, without
            // publishing: a frozen arm would be left, after a stall during
            // an elbow swing, far behind the commands it already received.
            let lost = (now - deadline) / period_ns;
            let max_steps = (MAX_STALL_CATCH_UP_S * rate_hz) as i64;
            for _ in 0..lost.clamp(0, max_steps) {
                arm.step(dt);
            }
            deadline = now + period_ns;
        }
    }
}
