//! `armangle_node`: 1 kHz redundancy resolution for a 7-DOF S-R-S arm.
//!
//! ```text
//!  tokio (ROS I/O)                         armangle-rt (SCHED_FIFO, 1 kHz)
//!  target_pose, /joint_states ──latest──►  control::step()
//!  parameter services ────────tuning────►
//!  armangle-plan (50 Hz) ──────plan─────►
//!  armangle-io thread  ◄──────SPSC ring──  CycleRecord (every cycle)
//!    publishes commands (1 kHz), telemetry, profile, /diagnostics,
//!    ~/markers (built here from the telemetry and the latest target)
//! ```
//! The real-time thread ([`armangle::rt::thread`]) never publishes,
//! awaits, logs or locks; subscriptions validate and hand over the latest
//! value; the `armangle-io` thread drains every cycle record and publishes.
//! This file only wires the parts of [`armangle::ros::node`] together.
//!
//! Usage: `armangle_node [--ros-args -p name:=value --params-file FILE -r __ns:=/ns -r from:=to ...]`.

use armangle::config::node::NodeParams;
use armangle::config::topics::TopicsConfig;
use armangle::ros::args::RosArgs;
use armangle::ros::node::control::{start_control_thread, startup_text, stop_threads};
use armangle::ros::node::counters::Counters;
use armangle::ros::node::io::{IoContext, IoRing, IoThread};
use armangle::ros::node::{endpoints, planner, tasks};
use armangle::ros::{self as ros, params};
use log::{error, info, warn};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const NODE: &str = "armangle_node";
const USAGE: &str = "usage: armangle_node [--ros-args [-p name:=value] [--params-file FILE] [-r __ns:=/ns] [-r __node:=name] [-r from:=to] [--log-level LEVEL]]\n\
parameters: see msg_config/armangle_node.params.yaml";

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
    info!("{}", startup_text(&id.fully_qualified_name(), &settings));

    // ---- the real-time thread first: it pre-faults and locks memory
    let control = start_control_thread(&settings)?;
    // The I/O thread's facts are read before the handles move out of `control`.
    let ctx_io = IoContext::new(&settings, &control, ros::diagnostic_name(&id));
    let rt = control.handles;
    let (stop_rt, doorbell, rt_join, io_side) = (rt.stop, rt.doorbell, rt.join, rt.io);

    // ---- ROS node
    let (ctx, env) = ros::context_from_env()?;
    info!("ROS_DOMAIN_ID={} discovery={:?}", env.domain_id, env.range);
    let shared = Arc::new(Mutex::new(p.clone()));
    let (mut node, param_services) =
        endpoints::create_node(&ctx, &id, Arc::clone(&shared), io_side.tuning)?;
    let ep = endpoints::create(
        &mut node,
        &id,
        t,
        settings.command_interface,
        p.use_sim_time,
    )?;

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
    if let Some(s) = ep.clock {
        rt_tokio.spawn(ros::clock::follow(s));
    }
    let counters = Arc::new(Counters::default());
    // The I/O thread's own copy of the latest target (for ~/markers).
    let (target_io_in, target_io_out) = triple_buffer::triple_buffer(&None);
    let (planner, feeds) = planner::start(&settings, Arc::clone(&shared), io_side.plan)?;
    rt_tokio.spawn(tasks::target_task(
        ep.target,
        ep.target_path,
        [ep.tf, ep.tf_static],
        tasks::TargetOutputs {
            control: io_side.target,
            io: target_io_in,
            planner: feeds.stream,
            path: feeds.path,
        },
        settings.base_frame.clone(),
        Arc::clone(&shared),
        Arc::clone(&counters),
    ));
    rt_tokio.spawn(tasks::joint_task(
        ep.joints,
        io_side.joints,
        settings.robot.joint_names.clone(),
        settings.robot.joint_signs,
        Arc::clone(&counters),
    ));

    // ---- I/O thread
    let ring = IoRing {
        records: io_side.records,
        profile: io_side.profile,
        timing: io_side.timing,
        target: target_io_out,
        feedback: feeds.feedback,
        plan_status: Arc::clone(&planner.status),
    };
    let io = IoThread::spawn(ring, ep.outputs, ctx_io, counters, doorbell)?;

    rt_tokio.block_on(ros::wait_for_signal());
    stop_threads(stop_rt, rt_join, io, planner);
    drop(node);
    rt_tokio.shutdown_timeout(Duration::from_millis(500));
    Ok(())
}
