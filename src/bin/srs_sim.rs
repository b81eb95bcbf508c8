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
//! This file only wires the parts of [`armangle::ros::sim_node`] together.
//!
//! Usage: `srs_sim [--ros-args -p name:=value --params-file FILE -r __ns:=/ns ...]`.

use armangle::config::node::SimParams;
use armangle::config::topics::TopicsConfig;
use armangle::ros::args::RosArgs;
use armangle::ros::sim_node::{self, Io, NODE, USAGE};
use armangle::ros::{self as ros, params, RosError};
use log::{error, info};
use ros2_client::NodeName;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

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

fn run(args: &RosArgs) -> Result<(), Box<dyn std::error::Error>> {
    let id = args.identity(NODE)?;
    let p: SimParams =
        params::load_layered(args, &id, NODE, Some(&params::default_params_file(NODE)))?;
    let settings = p.validate()?;
    let topics = TopicsConfig::load_default()?;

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
    let io = Io::new(&mut node, &id, &topics.srs_sim, settings.rate_hz)?;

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
    let sim = sim_node::spawn_loop(&settings, io, Arc::clone(&stop), freeze)?;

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
