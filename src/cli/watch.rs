//! `armangle watch`: once a second, how many joint states and commands
//! arrived and the last joint positions, as one JSON line on stdout; a DDS
//! peer of the node's own kind, so it also runs inside an SROS2 enclave.

use crate::config::topics::TopicsConfig;
use crate::ros::args::RosArgs;
use crate::ros::messages::{Float64MultiArray, JointState};
use crate::ros::RosError;
use clap::Parser;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `armangle watch` options (besides `--ros-args`).
#[derive(Parser, Debug)]
#[command(
    name = "armangle watch",
    about = "Count joint states and commands once a second (JSON lines)"
)]
struct WatchOptions {
    /// Stop after this many seconds; 0 = until interrupted.
    #[arg(long, default_value_t = 0.0)]
    seconds: f64,
}

/// Runs `armangle watch [--seconds S] [--ros-args ...]`.
pub fn run(args: Vec<String>) -> Result<(), String> {
    let ros_args = RosArgs::parse(args).map_err(|e| e.to_string())?;
    let opts = match WatchOptions::try_parse_from(
        std::iter::once("armangle watch".to_string()).chain(ros_args.app_args.iter().cloned()),
    ) {
        Ok(o) => o,
        Err(e) if e.kind() == clap::error::ErrorKind::DisplayHelp => {
            print!("{}", e.render());
            return Ok(());
        }
        Err(e) => return Err(e.to_string()),
    };
    crate::ros::init_logging(ros_args.log_filter());
    watch(&ros_args, &opts).map_err(|e| e.to_string())
}

fn watch(ros_args: &RosArgs, opts: &WatchOptions) -> Result<(), RosError> {
    let topics = TopicsConfig::load_default().map_err(|e| RosError::create("topics", e))?;
    let id = ros_args.identity("armangle_watch")?;
    let (ctx, _) = crate::ros::context_from_env()?;
    let mut node = crate::ros::tool_node(&ctx, &id)?;
    // the endpoints of the peers that consume these topics, so the QoS match
    let (js, _) =
        crate::ros::subscription::<JointState>(&mut node, &id, &topics.armangle_node.joint_states)?;
    let (cmd, _) = crate::ros::subscription::<Float64MultiArray>(
        &mut node,
        &id,
        &topics.srs_sim.commands_float64_multi_array,
    )?;
    let stop = Arc::new(AtomicBool::new(false));
    stop_on_signals(Arc::clone(&stop));
    let t0 = Instant::now();
    let mut next = t0 + Duration::from_secs(1);
    let (mut n_js, mut n_cmd) = (0u64, 0u64);
    let mut q: Vec<f64> = Vec::new();
    while !stop.load(Ordering::Relaxed)
        && (opts.seconds <= 0.0 || t0.elapsed().as_secs_f64() < opts.seconds)
    {
        while let Ok(Some((m, _))) = js.take() {
            n_js += 1;
            q = m.position;
        }
        while let Ok(Some(_)) = cmd.take() {
            n_cmd += 1;
        }
        let now = Instant::now();
        if now >= next {
            let line = serde_json::json!({
                "t_s": t0.elapsed().as_secs_f64(),
                "joint_states": n_js,
                "commands": n_cmd,
                "q": q,
            });
            println!("{line}");
            (n_js, n_cmd) = (0, 0);
            next += Duration::from_secs(1);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

static STOP: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();

extern "C" fn on_signal(_: libc::c_int) {
    if let Some(s) = STOP.get() {
        s.store(true, Ordering::Relaxed);
    }
}

/// Sets `flag` on SIGINT and SIGTERM (a lost handler only means the
/// default action, an immediate exit, which loses nothing here).
fn stop_on_signals(flag: Arc<AtomicBool>) {
    let _ = STOP.set(flag);
    let handler = on_signal as extern "C" fn(libc::c_int);
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only loads a set OnceLock and stores to an
        // atomic, both async-signal-safe.
        unsafe {
            libc::signal(sig, handler as libc::sighandler_t);
        }
    }
}
