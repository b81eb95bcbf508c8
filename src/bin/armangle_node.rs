//! `armangle_node`: 1 kHz redundancy resolution for a 7-DOF S-R-S arm.
//!
//! ```text
//!  tokio (ROS I/O)                         armangle-rt (SCHED_FIFO, 1 kHz)
//!  target_pose, /joint_states ──latest──►  control::step()
//!  parameter services ────────tuning────►
//!  armangle-io thread  ◄──────SPSC ring──  CycleRecord (every cycle)
//!    publishes commands (1 kHz), telemetry, profile, /diagnostics,
//!    ~/markers (built here from the telemetry and the latest target)
//! ```
//! The real-time thread ([`armangle::rt::thread`]) never publishes,
//! awaits, logs or locks; subscriptions validate and hand over the latest
//! value; the `armangle-io` thread drains every cycle record and publishes.
//!
//! Usage: `armangle_node [--ros-args -p name:=value --params-file FILE -r __ns:=/ns -r from:=to ...]`.

use armangle::config::node::{CommandInterface, NodeParams, NodeSettings};
use armangle::config::topics::TopicsConfig;
use armangle::control::{ControlState, HoldReason, JointSample, TargetSample, TuningParams};
use armangle::kinematics::{project, Joints, RobotModel, SweepGrid};
use armangle::ros::args::RosArgs;
use armangle::ros::convert::{self, TargetRejection};
use armangle::ros::messages::{
    Clock, DiagnosticArray, DiagnosticStatus, Float64, Float64MultiArray, JointState,
    JointTrajectory, MarkerArray, PoseStamped, TFMessage,
};
use armangle::ros::tf::{TargetFrames, TargetOutcome};
use armangle::ros::{self as ros, params, RosError, Throttle};
use armangle::rt::clock::now_ns;
use armangle::rt::doorbell::Doorbell;
use armangle::rt::handoff::{CycleRecord, ProfileSnapshot};
use armangle::rt::sched::{RtOptions, RtSetupReport, SetupOutcome};
use armangle::rt::timing::TimingStats;
use armangle::viz;
use futures::StreamExt;
use log::{error, info, warn};
use ros2_client::{NodeName, Publisher, Subscription};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const NODE: &str = "armangle_node";
const USAGE: &str = "usage: armangle_node [--ros-args [-p name:=value] [--params-file FILE] [-r __ns:=/ns] [-r __node:=name] [-r from:=to] [--log-level LEVEL]]\n\
parameters: see msg_config/armangle_node.params.yaml";
/// Longest sleep of the I/O thread \[ns\] between rings of the control
/// thread's doorbell (one per cycle): it still notices a stalled control
/// thread and keeps its own publish schedule.
const IO_IDLE_NS: i64 = 2_000_000;
/// No cycle record for this long → the control thread is reported stalled \[ns\].
const STALL_NS: i64 = 200_000_000;
/// Lifetime of the `~/markers` markers, in publish periods: they vanish that
/// long after the last message (node stopped), and never flicker in between.
const MARKER_LIFETIME_PERIODS: f64 = 10.0;

fn main() {
    let malloc_tuned = armangle::rt::sched::tune_malloc();
    let args = match RosArgs::parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) => {
            eprintln!("armangle_node: {e}\n{USAGE}");
            std::process::exit(2);
        }
    };
    if args.app_args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return;
    }
    if let Some(a) = args.app_args.first() {
        eprintln!("armangle_node: unexpected argument '{a}'\n{USAGE}");
        std::process::exit(2);
    }
    ros::init_logging(args.log_filter());
    if !malloc_tuned {
        warn!("malloc not tuned (mallopt refused or not glibc): RSS may creep under load");
    }
    if let Err(e) = run(&args) {
        error!("armangle_node: {e}");
        std::process::exit(1);
    }
}

/// Counters written by the subscription tasks and read for diagnostics.
#[derive(Default)]
struct Counters {
    targets_received: AtomicU64,
    rejected_frame: AtomicU64,
    rejected_quaternion: AtomicU64,
    rejected_nonfinite: AtomicU64,
    rejected_stale: AtomicU64,
    joint_states_received: AtomicU64,
    rejected_joint_state: AtomicU64,
    tf_transforms_received: AtomicU64,
    tf_transforms_rejected: AtomicU64,
}

fn get(a: &AtomicU64) -> u64 {
    a.load(Ordering::Relaxed)
}

fn bump(a: &AtomicU64) -> u64 {
    a.fetch_add(1, Ordering::Relaxed) + 1
}

/// The publishers the I/O thread owns.
struct Outputs {
    commands_array: Option<Publisher<Float64MultiArray>>,
    commands_traj: Option<Publisher<JointTrajectory>>,
    diagnostics: Publisher<DiagnosticArray>,
    arm_angle: Publisher<Float64>,
    manipulability: Publisher<Float64>,
    tracking_error: Publisher<Float64MultiArray>,
    profile: Publisher<Float64MultiArray>,
    markers: Publisher<MarkerArray>,
}

/// Static facts the I/O thread reports.
struct IoContext {
    joint_names: [String; 7],
    robot_name: String,
    cycle_period_s: f64,
    grid_start_rad: f64,
    grid_step_rad: f64,
    grid_len: usize,
    telemetry_period_ns: i64,
    profile_period_ns: i64,
    diagnostics_period_ns: i64,
    markers_period_ns: i64,
    realtime: String,
    robot: Arc<RobotModel>,
    base_frame: String,
    /// The name of our `/diagnostics` status.
    status_name: String,
}

fn run(args: &RosArgs) -> Result<(), Box<dyn std::error::Error>> {
    let id = args.identity(NODE)?;
    let p: NodeParams =
        params::load_layered(args, &id, NODE, Some(&params::default_params_file(NODE)))?;
    let topics = TopicsConfig::load_default()?;
    let t = &topics.armangle_node;
    let Some(settings) = ros::robot_description::node_settings(&p, &id, &t.robot_description)?
    else {
        info!("stopped while waiting for robot_description");
        return Ok(());
    };
    info!(
        "{}: robot {} (base frame '{}'), period {} us, grid {:.4} deg, commands as {:?}",
        id.fully_qualified_name(),
        settings.robot.name,
        settings.base_frame,
        p.cycle_period_us,
        settings.sweep_step_rad.to_degrees(),
        settings.command_interface
    );

    // ---- the real-time thread first: it pre-faults and locks memory
    let grid = SweepGrid::new(settings.sweep_step_rad)
        .map_err(|e| format!("sweep grid step {} rad refused", e.0))?;
    let (grid_start_rad, grid_step_rad, grid_len) = (grid.lambda(0), grid.step_rad(), grid.len());
    let opts = RtOptions {
        fifo_priority: (settings.realtime_priority > 0).then_some(settings.realtime_priority),
        lock_memory: settings.lock_memory,
        cpu: settings.cpu_affinity,
        cpu_latency_us: settings.cpu_dma_latency_us,
        deadline_spin_ns: settings.deadline_spin_ns,
        cache_warm_up: settings.cache_warm_up,
        inject_slow_cycle: None,
    };
    let rt = armangle::rt::thread::spawn(
        Arc::new(settings.robot.clone()),
        grid,
        settings.safety,
        settings.tuning,
        opts,
    )?;
    let realtime = realtime_text(&rt.setup, &settings);
    let warning = rt.setup.warning();
    if warning.is_empty() {
        info!("control thread: {realtime}");
    } else {
        warn!("control thread: {warning}");
    }
    // The node's other threads (DDS, I/O, ROS) start after this and inherit
    // the mask: the pinned control thread keeps its CPU's caches.
    if let (Some(cpu), SetupOutcome::Ok) = (settings.cpu_affinity, rt.setup.affinity) {
        match armangle::rt::sched::keep_off_cpu(cpu) {
            SetupOutcome::Ok => info!("other threads kept off CPU {cpu}"),
            SetupOutcome::Failed(e) => {
                warn!(
                    "cannot keep the other threads off CPU {cpu}: {}",
                    errno_name(e)
                )
            }
            SetupOutcome::NotRequested => {}
        }
    }
    let stop_rt = Arc::clone(&rt.stop);
    let doorbell = Arc::clone(&rt.doorbell);
    let rt_join = rt.join;
    let io_side = rt.io;
    let (target_in, joints_in, tuning_in) = (io_side.target, io_side.joints, io_side.tuning);
    let (records, profile_out, timing_out) = (io_side.records, io_side.profile, io_side.timing);

    // ---- ROS node
    let (ctx, env) = ros::context_from_env()?;
    info!("ROS_DOMAIN_ID={} discovery={:?}", env.domain_id, env.range);
    let shared = Arc::new(Mutex::new(p.clone()));
    let tuning_in = Mutex::new(tuning_in);
    let on_change = Box::new(move |np: &NodeParams| {
        let tp: TuningParams = np.tuning();
        if let Ok(mut t) = tuning_in.lock() {
            t.write(tp);
        }
        info!("tuning updated: {tp:?}");
    });
    let opts = params::node_options(Arc::clone(&shared), on_change);
    let mut node = ctx
        .new_node(
            NodeName::new(&id.namespace, &id.name).map_err(|e| RosError::create("node name", e))?,
            opts,
        )
        .map_err(|e| RosError::create("node", e))?;
    ros::attach_rosout(&node);
    let param_services = params::ParameterServices::new(&mut node, Arc::clone(&shared))?;

    let (target_sub, n_target) = ros::subscription::<PoseStamped>(&mut node, &id, &t.target_pose)?;
    let (joint_sub, n_joints) = ros::subscription::<JointState>(&mut node, &id, &t.joint_states)?;
    let (tf_sub, n_tf) = ros::subscription::<TFMessage>(&mut node, &id, &t.tf)?;
    let (tf_static_sub, n_tf_static) =
        ros::subscription::<TFMessage>(&mut node, &id, &t.tf_static)?;
    let (commands_array, commands_traj, n_cmd) = match settings.command_interface {
        CommandInterface::Float64MultiArray => {
            let (p, n) = ros::publisher::<Float64MultiArray>(
                &mut node,
                &id,
                &t.commands_float64_multi_array,
            )?;
            (Some(p), None, n)
        }
        CommandInterface::JointTrajectory => {
            let (p, n) =
                ros::publisher::<JointTrajectory>(&mut node, &id, &t.commands_joint_trajectory)?;
            (None, Some(p), n)
        }
    };
    let (diagnostics, n_diag) = ros::publisher::<DiagnosticArray>(&mut node, &id, &t.diagnostics)?;
    let (arm_angle, n_arm) = ros::publisher::<Float64>(&mut node, &id, &t.arm_angle)?;
    let (manipulability, n_mu) = ros::publisher::<Float64>(&mut node, &id, &t.manipulability)?;
    let (tracking_error, n_track) =
        ros::publisher::<Float64MultiArray>(&mut node, &id, &t.tracking_error)?;
    let (profile, n_prof) =
        ros::publisher::<Float64MultiArray>(&mut node, &id, &t.null_space_profile)?;
    let (markers, n_markers) = ros::publisher::<MarkerArray>(&mut node, &id, &t.markers)?;
    ros::clock::use_sim_time(p.use_sim_time);
    let clock_sub = if p.use_sim_time {
        let (s, n) = ros::subscription::<Clock>(&mut node, &id, &t.clock)?;
        info!("use_sim_time: stamps from {n}");
        Some(s)
    } else {
        None
    };
    info!(
        "sub {n_target}, {n_joints}, {n_tf}, {n_tf_static}; pub {n_cmd}, {n_diag}, {n_arm}, {n_mu}, {n_track}, {n_prof}, {n_markers}"
    );

    let rt_tokio = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("armangle-ros")
        .enable_all()
        .build()?;
    // No ros2-client spinner: it only serves graph events this node does not
    // use, and it would subscribe /clock with the wrong type.
    let node = Arc::new(node);
    rt_tokio.spawn(param_services.serve(Arc::clone(&node)));
    rt_tokio.spawn(ros::graph::reannounce(ctx.clone()));
    if let Some(s) = clock_sub {
        rt_tokio.spawn(ros::clock::follow(s));
    }
    let counters = Arc::new(Counters::default());
    // The I/O thread's own copy of the latest target (for ~/markers).
    let (target_io_in, target_io_out) = triple_buffer::triple_buffer(&None);
    rt_tokio.spawn(target_task(
        target_sub,
        [tf_sub, tf_static_sub],
        target_in,
        target_io_in,
        settings.base_frame.clone(),
        Arc::clone(&shared),
        Arc::clone(&counters),
    ));
    rt_tokio.spawn(joint_task(
        joint_sub,
        joints_in,
        settings.robot.joint_names.clone(),
        settings.robot.joint_signs,
        Arc::clone(&counters),
    ));

    // ---- I/O thread
    let stop_io = Arc::new(AtomicBool::new(false));
    let ctx_io = IoContext {
        joint_names: settings.robot.joint_names.clone(),
        robot_name: settings.robot.name.clone(),
        cycle_period_s: settings.safety.cycle_period_s,
        grid_start_rad,
        grid_step_rad,
        grid_len,
        telemetry_period_ns: (1e9 / settings.telemetry_rate_hz) as i64,
        profile_period_ns: (1e9 / settings.profile_rate_hz) as i64,
        diagnostics_period_ns: (1e9 / settings.diagnostics_rate_hz) as i64,
        markers_period_ns: (1e9 / settings.markers_rate_hz) as i64,
        realtime,
        robot: Arc::new(settings.robot.clone()),
        base_frame: settings.base_frame.clone(),
        status_name: ros::diagnostic_name(&id),
    };
    let outputs = Outputs {
        commands_array,
        commands_traj,
        diagnostics,
        arm_angle,
        manipulability,
        tracking_error,
        profile,
        markers,
    };
    let io_stop = Arc::clone(&stop_io);
    let io_counters = Arc::clone(&counters);
    let io = std::thread::Builder::new()
        .name("armangle-io".into())
        .spawn(move || {
            let mut ring = IoRing {
                records,
                profile: profile_out,
                timing: timing_out,
                target: target_io_out,
            };
            io_loop(
                &mut ring,
                &outputs,
                &ctx_io,
                &io_counters,
                &io_stop,
                &doorbell,
            )
        })?;

    rt_tokio.block_on(ros::wait_for_signal());
    info!("shutting down: stopping the control thread");
    stop_rt.store(true, Ordering::Relaxed);
    match rt_join.join() {
        Ok(exit) => info!(
            "control thread stopped after {} cycles: compute p50/p99/max {}/{}/{} us (CPU time {}/{}/{} us), period error p50/p99/p99.9/max {}/{}/{}/{} us, {} overruns, period slots lost {} to the platform and {} to own overruns, {} records dropped, {} warm-ups ({} late)",
            exit.timing.cycles,
            exit.timing.compute.p50_ns / 1000,
            exit.timing.compute.p99_ns / 1000,
            exit.timing.compute.max_ns / 1000,
            exit.timing.compute_cpu.p50_ns / 1000,
            exit.timing.compute_cpu.p99_ns / 1000,
            exit.timing.compute_cpu.max_ns / 1000,
            exit.timing.period_error.p50_ns / 1000,
            exit.timing.period_error.p99_ns / 1000,
            exit.timing.period_error.p99_9_ns / 1000,
            exit.timing.period_error.max_ns / 1000,
            exit.timing.overruns,
            exit.timing.slots_lost_platform,
            exit.timing.slots_lost_own,
            exit.timing.dropped_records,
            exit.timing.warm_ups,
            exit.timing.warm_ups_late
        ),
        Err(_) => error!("control thread panicked"),
    }
    stop_io.store(true, Ordering::Relaxed);
    if io.join().is_err() {
        error!("I/O thread panicked");
    }
    drop(node);
    rt_tokio.shutdown_timeout(Duration::from_millis(500));
    Ok(())
}

fn errno_name(e: i32) -> String {
    match e {
        libc::EPERM => "EPERM".into(),
        libc::ENOMEM => "ENOMEM".into(),
        libc::EINVAL => "EINVAL".into(),
        libc::EAGAIN => "EAGAIN".into(),
        libc::ESRCH => "ESRCH".into(),
        _ => format!("errno {e}"),
    }
}

/// The `realtime` diagnostics value, e.g. `SCHED_FIFO 80, mlockall` or
/// `no SCHED_FIFO (EPERM): normal scheduling, no mlockall (EPERM)`.
fn realtime_text(s: &RtSetupReport, settings: &NodeSettings) -> String {
    let (prio, cpu) = (settings.realtime_priority, settings.cpu_affinity);
    let mut parts = vec![match s.fifo {
        SetupOutcome::Ok => format!("SCHED_FIFO {prio}"),
        SetupOutcome::Failed(e) => format!("no SCHED_FIFO ({}): normal scheduling", errno_name(e)),
        SetupOutcome::NotRequested => "normal scheduling (realtime_priority 0)".into(),
    }];
    match s.mlock {
        SetupOutcome::Ok => parts.push("mlockall".into()),
        SetupOutcome::Failed(e) => parts.push(format!("no mlockall ({})", errno_name(e))),
        SetupOutcome::NotRequested => {}
    }
    match (s.affinity, cpu) {
        (SetupOutcome::Ok, Some(c)) => parts.push(format!("pinned to CPU {c}")),
        (SetupOutcome::Failed(e), Some(c)) => {
            parts.push(format!("not pinned to CPU {c} ({})", errno_name(e)))
        }
        _ => {}
    }
    match (s.cpu_latency, settings.cpu_dma_latency_us) {
        (SetupOutcome::Ok, Some(us)) => parts.push(format!("cpu_dma_latency {us} us")),
        (SetupOutcome::Failed(e), Some(_)) => {
            parts.push(format!("no cpu_dma_latency ({})", errno_name(e)))
        }
        _ => {}
    }
    if settings.deadline_spin_ns > 0 {
        parts.push(format!(
            "spins {} us before each deadline",
            settings.deadline_spin_ns / 1000
        ));
    }
    if settings.cache_warm_up {
        parts.push("warm-up step in the spin".into());
    }
    parts.join(", ")
}

/// Targets in any TF frame: `/tf` and `/tf_static` feed the buffer in this
/// same task (no lock), each target is expressed in the base frame
/// ([`TargetFrames`]) before it is handed to the control thread.
async fn target_task(
    sub: Subscription<PoseStamped>,
    [tf_sub, tf_static_sub]: [Subscription<TFMessage>; 2],
    mut input: triple_buffer::Input<Option<TargetSample>>,
    mut input_io: triple_buffer::Input<Option<TargetSample>>,
    base_frame: String,
    params: Arc<Mutex<NodeParams>>,
    c: Arc<Counters>,
) {
    let mut throttle = Throttle::new(Duration::from_secs(1));
    let mut read_err_throttle = Throttle::new(Duration::from_secs(1));
    let mut tf_throttle = Throttle::new(Duration::from_secs(1));
    let mut frames = TargetFrames::new(&base_frame);
    let mut seq = 0u64;
    let stream = sub.async_stream();
    let tf_stream = tf_sub.async_stream();
    let tf_static_stream = tf_static_sub.async_stream();
    futures::pin_mut!(stream, tf_stream, tf_static_stream);
    // a waiting target is refused within TF_WAIT_NS even if no /tf comes
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        let outcome = tokio::select! {
            r = stream.next() => match r {
                None => return,
                Some(Ok((msg, _))) => {
                    let timeout_s = params.lock().map(|g| g.target_timeout_s).unwrap_or(0.5);
                    match convert::check_target_stamp(&msg.header.stamp, ros::clock::now_ns(), timeout_s) {
                        Ok(()) => frames.target(&msg, now_ns()),
                        Err(e) => TargetOutcome::Rejected(e),
                    }
                }
                Some(Err(e)) => {
                    // (corrupted samples can arrive at the sender's rate)
                    if let Some(s) = read_err_throttle.ready() {
                        warn!("target_pose read error: {e:?} (+{s} suppressed messages)");
                    }
                    continue;
                }
            },
            r = tf_stream.next() => {
                tf_update(&mut frames, r, false, &c, &mut tf_throttle);
                poll_outcome(&mut frames)
            }
            r = tf_static_stream.next() => {
                tf_update(&mut frames, r, true, &c, &mut tf_throttle);
                poll_outcome(&mut frames)
            }
            _ = tick.tick(), if frames.waiting() => poll_outcome(&mut frames),
        };
        match outcome {
            TargetOutcome::Waiting => {}
            TargetOutcome::Ready(t_base_tcp) => {
                seq += 1;
                let sample = Some(TargetSample {
                    t_base_tcp,
                    received_ns: now_ns(),
                    seq,
                });
                input.write(sample);
                input_io.write(sample);
                bump(&c.targets_received);
            }
            TargetOutcome::Rejected(e) => {
                let n = match e {
                    TargetRejection::Frame { .. } | TargetRejection::NoTransform { .. } => {
                        bump(&c.rejected_frame)
                    }
                    TargetRejection::Quaternion { .. } => bump(&c.rejected_quaternion),
                    TargetRejection::NonFinite => bump(&c.rejected_nonfinite),
                    TargetRejection::Stale { .. } => bump(&c.rejected_stale),
                };
                if let Some(s) = throttle.ready() {
                    warn!("rejected target: {e} (this kind: {n}; +{s} suppressed messages)");
                }
            }
        }
    }
}

/// The waiting target as an outcome (`Waiting` while it still waits or none does).
fn poll_outcome(frames: &mut TargetFrames) -> TargetOutcome {
    match frames.poll(now_ns()) {
        None => TargetOutcome::Waiting,
        Some(Ok(t)) => TargetOutcome::Ready(t),
        Some(Err(e)) => TargetOutcome::Rejected(e),
    }
}

fn tf_update<E: std::fmt::Debug, I>(
    frames: &mut TargetFrames,
    r: Option<Result<(TFMessage, I), E>>,
    is_static: bool,
    c: &Counters,
    throttle: &mut Throttle,
) {
    let topic = if is_static { "/tf_static" } else { "/tf" };
    match r {
        Some(Ok((msg, _))) => {
            let u = frames.add_tf(&msg, is_static);
            c.tf_transforms_received
                .fetch_add(u.stored, Ordering::Relaxed);
            if u.refused > 0 {
                c.tf_transforms_rejected
                    .fetch_add(u.refused, Ordering::Relaxed);
                if let (Some(s), Some(e)) = (throttle.ready(), u.first_error) {
                    warn!(
                        "{topic}: refused {} transforms: {e} (+{s} suppressed messages)",
                        u.refused
                    );
                }
            }
        }
        Some(Err(e)) => {
            if let Some(s) = throttle.ready() {
                warn!("{topic} read error: {e:?} (+{s} suppressed messages)");
            }
        }
        // the subscription ended: only at shutdown
        None => {}
    }
}

async fn joint_task(
    sub: Subscription<JointState>,
    mut input: triple_buffer::Input<Option<JointSample>>,
    names: [String; 7],
    signs: [f64; 7],
    c: Arc<Counters>,
) {
    let matcher = convert::JointMatcher::new(&names);
    let mut throttle = Throttle::new(Duration::from_secs(1));
    let mut seq = 0u64;
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    while let Some(r) = stream.next().await {
        let msg = match r {
            Ok((m, _)) => m,
            Err(e) => {
                warn!("joint_states read error: {e:?}");
                continue;
            }
        };
        match matcher.positions(&msg) {
            Ok((q_robot, _)) => {
                seq += 1;
                input.write(Some(JointSample {
                    // the robot's joint directions → the closed-form convention
                    q_rad: Joints::from_fn(|i, _| signs[i] * q_robot[i]),
                    received_ns: now_ns(),
                    seq,
                }));
                bump(&c.joint_states_received);
            }
            Err(e) => {
                let n = bump(&c.rejected_joint_state);
                if let Some(s) = throttle.ready() {
                    warn!("rejected joint state: {e} (total {n}; +{s} suppressed messages)");
                }
            }
        }
    }
}

/// The I/O thread's ends of the hand-offs.
struct IoRing {
    records: rtrb::Consumer<CycleRecord>,
    profile: triple_buffer::Output<ProfileSnapshot>,
    timing: triple_buffer::Output<TimingStats>,
    /// The latest valid target (a copy of what the control thread gets).
    target: triple_buffer::Output<Option<TargetSample>>,
}

fn hold_reason_text(s: &ControlState) -> String {
    match s {
        ControlState::Waiting | ControlState::Tracking => "none".into(),
        ControlState::Holding(HoldReason::NoTarget) => "no_target".into(),
        ControlState::Holding(HoldReason::StaleTarget) => "stale_target".into(),
        ControlState::Holding(HoldReason::StaleJointState) => "stale_joint_state".into(),
        ControlState::Holding(HoldReason::Unreachable(e)) => format!("unreachable: {e}"),
        ControlState::Holding(HoldReason::NoAdmissibleArmAngle) => "no_admissible_arm_angle".into(),
        ControlState::Holding(HoldReason::FollowingError) => "following_error".into(),
    }
}

fn state_text(s: &ControlState) -> &'static str {
    match s {
        ControlState::Waiting => "waiting",
        ControlState::Tracking => "tracking",
        ControlState::Holding(_) => "holding",
    }
}

fn deg(x: f64) -> String {
    format!("{:.3}", x.to_degrees())
}

/// Draws the null space of `target` for `~/markers`: the scene of
/// [`viz::build_scene`] (circle coloured by the latest `profile`, λ goal and
/// global optimum of `rec`) while tracking, else just the commanded arm. The
/// target is projected with `gamma_hint` (the last γ_ref, used only with the
/// wrist on the base axis), which is updated. `None` without a command.
fn markers_message(
    ctx: &IoContext,
    rec: &CycleRecord,
    target: Option<&TargetSample>,
    profile: &[(f64, f64)],
    gamma_hint: &mut f64,
) -> Option<MarkerArray> {
    let o = &rec.output;
    let q = o.command_rad?;
    let f = convert::MarkerFrame {
        frame_id: ctx.base_frame.clone(),
        stamp: convert::stamp_now(),
        lifetime: convert::duration_from_secs(
            MARKER_LIFETIME_PERIODS * ctx.markers_period_ns as f64 * 1e-9,
        ),
    };
    let label = convert::marker_label(o.lambda_rad, o.mu, o.state.describe());
    let finite = |x: f64| x.is_finite().then_some(x);
    let scene = match (o.state, target) {
        (ControlState::Tracking, Some(t)) if !profile.is_empty() => {
            project(&ctx.robot, &t.t_base_tcp, *gamma_hint)
                .ok()
                .and_then(|p| {
                    *gamma_hint = p.gamma_ref_rad;
                    viz::build_scene(
                        &ctx.robot,
                        &p,
                        &q,
                        profile,
                        finite(o.lambda_goal_rad),
                        finite(o.lambda_best_global_rad),
                        label.clone(),
                    )
                    .ok()
                })
        }
        _ => None,
    };
    Some(match scene {
        Some(s) => convert::scene_marker_array(&s, &f),
        None => convert::arm_marker_array(&viz::arm_points(&ctx.robot, &q), &label, &f),
    })
}

fn io_loop(
    ring: &mut IoRing,
    out: &Outputs,
    ctx: &IoContext,
    c: &Counters,
    stop: &AtomicBool,
    doorbell: &Doorbell,
) {
    let mut last: Option<CycleRecord> = None;
    let mut last_record_ns = now_ns();
    let mut commands_published = 0u64;
    let mut publish_failures = 0u64;
    let mut fail_throttle = Throttle::new(Duration::from_secs(5));
    let start = now_ns();
    let (mut next_tel, mut next_prof, mut next_diag, mut next_markers) =
        (start, start, start + ctx.diagnostics_period_ns, start);
    // ~/markers: the latest profile as (λ, μ) pairs (empty = none valid).
    let mut marker_profile: Vec<(f64, f64)> = Vec::new();
    let mut gamma_hint = 0.0;
    let nan_profile = vec![f64::NAN; ctx.grid_len];
    let mut profile_pending: Option<Float64MultiArray> = None;
    let mut seen = doorbell.seen();
    while !stop.load(Ordering::Relaxed) {
        // a command is published as soon as its cycle ends
        doorbell.wait(seen, now_ns() + IO_IDLE_NS);
        // before draining: a ring after this ends the next wait at once
        seen = doorbell.seen();
        let now = now_ns();
        // every cycle's command, in order
        while let Ok(rec) = ring.records.pop() {
            // Without fresh joint states the arm (or its driver) may have
            // restarted elsewhere: send nothing rather than a stale hold —
            // a position controller keeps its last command anyway, and the
            // controller re-locks onto the measured joints when they return.
            let joints_stale =
                rec.output.state == ControlState::Holding(HoldReason::StaleJointState);
            if let (Some(q), false) = (rec.output.command_rad, joints_stale) {
                // the closed-form convention → the robot's joint directions
                let q = ctx.robot.to_robot_joints(&q);
                let v = ctx
                    .robot
                    .to_robot_joints(&rec.output.command_velocity_rad_s);
                let r = match (&out.commands_array, &out.commands_traj) {
                    (Some(p), _) => p
                        .publish(convert::command_multi_array(&q, rec.cycle))
                        .map_err(|e| format!("{e:?}")),
                    (None, Some(p)) => p
                        .publish(convert::command_trajectory(
                            &ctx.joint_names,
                            &q,
                            &v,
                            ctx.cycle_period_s,
                        ))
                        .map_err(|e| format!("{e:?}")),
                    (None, None) => Ok(()),
                };
                match r {
                    Ok(()) => commands_published += 1,
                    Err(e) => {
                        publish_failures += 1;
                        if let Some(n) = fail_throttle.ready() {
                            warn!("command publish failed: {e} (+{n} suppressed)");
                        }
                    }
                }
            }
            last = Some(rec);
            last_record_ns = now;
        }
        if let Some(snap) = ring.profile.updated().then(|| ring.profile.read()) {
            let data: &[f64] = if snap.valid && snap.n > 0 {
                &snap.mu[..snap.n]
            } else {
                &nan_profile
            };
            let start = if snap.valid && snap.n > 0 {
                snap.lambda_rad[0]
            } else {
                ctx.grid_start_rad
            };
            profile_pending = Some(convert::profile_multi_array(start, ctx.grid_step_rad, data));
            marker_profile.clear();
            if snap.valid {
                marker_profile.extend(snap.points());
            }
        }
        let Some(rec) = last else { continue };
        if now >= next_tel {
            next_tel = now + ctx.telemetry_period_ns;
            // λ is undefined while holding without a target frame: publish
            // only defined values (the state says why on /diagnostics).
            if rec.output.lambda_rad.is_finite() {
                let _ = out
                    .arm_angle
                    .publish(convert::float64(rec.output.lambda_rad));
            }
            if rec.output.mu.is_finite() {
                let _ = out.manipulability.publish(convert::float64(rec.output.mu));
            }
            if rec.output.command_rad.is_some() {
                let _ = out
                    .tracking_error
                    .publish(convert::tracking_multi_array(&rec.output.tracking));
            }
        }
        if now >= next_prof {
            if let Some(m) = profile_pending.take() {
                next_prof = now + ctx.profile_period_ns;
                let _ = out.profile.publish(m);
            }
        }
        if now >= next_markers {
            // on a fixed grid (no drift below the rate); after a stall, restart
            next_markers += ctx.markers_period_ns;
            if next_markers <= now {
                next_markers = now + ctx.markers_period_ns;
            }
            let target = *ring.target.read();
            if let Some(m) =
                markers_message(ctx, &rec, target.as_ref(), &marker_profile, &mut gamma_hint)
            {
                let _ = out.markers.publish(m);
            }
        }
        if now >= next_diag {
            next_diag = now + ctx.diagnostics_period_ns;
            let timing = *ring.timing.read();
            let stalled = now - last_record_ns > STALL_NS;
            let o = &rec.output;
            let (level, message) = if stalled {
                (
                    DiagnosticStatus::ERROR,
                    "control thread stalled: no cycle for 200 ms".to_string(),
                )
            } else {
                use armangle::control::TrackingMode;
                let acted = timing.accel_relaxed_cycles > 0 || timing.clamped_cycles > 0;
                let level = match (o.state, o.tracking.mode) {
                    (
                        ControlState::Tracking,
                        TrackingMode::OnSchedule | TrackingMode::Repositioning,
                    ) if !acted => DiagnosticStatus::OK,
                    (ControlState::Holding(HoldReason::FollowingError), _) => {
                        DiagnosticStatus::ERROR
                    }
                    _ => DiagnosticStatus::WARN,
                };
                let text = match (o.state, o.tracking.mode) {
                    (
                        ControlState::Tracking,
                        TrackingMode::Slowed | TrackingMode::Blocked | TrackingMode::Repositioning,
                    ) => o.tracking.describe().to_string(),
                    _ => o.state.describe().to_string(),
                };
                (level, text)
            };
            let us = |ns: i64| format!("{:.1}", ns as f64 / 1000.0);
            let values = vec![
                ("state", state_text(&o.state).to_string()),
                ("hold_reason", hold_reason_text(&o.state)),
                ("lambda_deg", deg(o.lambda_rad)),
                ("lambda_goal_deg", deg(o.lambda_goal_rad)),
                ("mu", format!("{:.6}", o.mu)),
                ("mu_best_reachable", format!("{:.6}", o.mu_best_reachable)),
                ("mu_best_global", format!("{:.6}", o.mu_best_global)),
                ("lambda_best_global_deg", deg(o.lambda_best_global_rad)),
                ("branch", o.branch.label().to_string()),
                ("intervals_deg", convert::intervals_text(&o.intervals)),
                ("switches", o.switches.to_string()),
                ("tracking", o.tracking.describe().to_string()),
                (
                    "path_error_mm",
                    format!("{:.4}", o.tracking.path_error_m * 1e3),
                ),
                ("path_error_deg", deg(o.tracking.path_error_rad)),
                (
                    "target_error_mm",
                    format!("{:.3}", o.tracking.target_error_m * 1e3),
                ),
                ("path_lag_s", format!("{:.3}", o.tracking.lag_s)),
                (
                    "accel_relaxed_cycles",
                    timing.accel_relaxed_cycles.to_string(),
                ),
                ("safety_net_cycles", timing.clamped_cycles.to_string()),
                ("following_errors", timing.following_errors.to_string()),
                ("cycle_compute_us_p50", us(timing.compute.p50_ns)),
                ("cycle_compute_us_p99", us(timing.compute.p99_ns)),
                ("cycle_compute_us_max", us(timing.compute.max_ns)),
                ("cycle_cpu_us_p50", us(timing.compute_cpu.p50_ns)),
                ("cycle_cpu_us_p99", us(timing.compute_cpu.p99_ns)),
                ("cycle_cpu_us_max", us(timing.compute_cpu.max_ns)),
                ("period_error_us_p50", us(timing.period_error.p50_ns)),
                ("period_error_us_p99", us(timing.period_error.p99_ns)),
                ("period_error_us_p99_9", us(timing.period_error.p99_9_ns)),
                ("period_error_us_max", us(timing.period_error.max_ns)),
                ("overruns", rec.overruns.to_string()),
                // (from the record: consistent with `cycle` and
                // `commands_published` at this instant)
                ("slots_lost_platform", rec.slots_lost_platform.to_string()),
                ("slots_lost_own", rec.slots_lost_own.to_string()),
                ("cycle", (rec.cycle + 1).to_string()),
                // that cycle's monotonic time: the clock against which
                // `cycle` plus the lost slots must account for every period
                ("cycle_time_s", format!("{:.6}", rec.now_ns as f64 * 1e-9)),
                ("commands_published", commands_published.to_string()),
                ("records_dropped", rec.dropped_records.to_string()),
                ("rejected_frame", get(&c.rejected_frame).to_string()),
                (
                    "rejected_quaternion",
                    get(&c.rejected_quaternion).to_string(),
                ),
                ("rejected_nonfinite", get(&c.rejected_nonfinite).to_string()),
                ("rejected_stale", get(&c.rejected_stale).to_string()),
                (
                    "rejected_joint_state",
                    get(&c.rejected_joint_state).to_string(),
                ),
                ("targets_received", get(&c.targets_received).to_string()),
                (
                    "tf_transforms_received",
                    get(&c.tf_transforms_received).to_string(),
                ),
                (
                    "tf_transforms_rejected",
                    get(&c.tf_transforms_rejected).to_string(),
                ),
                (
                    "joint_states_received",
                    get(&c.joint_states_received).to_string(),
                ),
                ("publish_failures", publish_failures.to_string()),
                ("cycles", timing.cycles.to_string()),
                ("target_seq", o.target_seq.to_string()),
                ("realtime", ctx.realtime.clone()),
            ];
            let _ = out.diagnostics.publish(convert::diagnostic_array(
                level,
                &ctx.status_name,
                &message,
                &ctx.robot_name,
                values,
            ));
        }
    }
}
