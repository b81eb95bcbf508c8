//! The built-in demo: a sequence of TCP target poses for the default robot,
//! published as `geometry_msgs/PoseStamped` in the robot's base frame
//! (`armangle demo-targets`).
//!
//! The waypoints are chosen, not hand-typed: a deterministic grid of
//! standard-branch configurations is mapped through FK, and for every pose
//! the admissible arm-angle set (Sec. 3.5, eq. 50, with the node's 2° margin)
//! and the μ(λ) sweep (Sec. 5.2.1) are computed. Poses whose admissible set
//! is cut by joint limits score higher, the more intervals and μ peaks they
//! have; a diverse subset is picked greedily. Between waypoints the pose
//! moves along FK of a minimum-jerk joint-space interpolation, so every
//! intermediate target is reachable on the standard branch with a non-empty
//! admissible set and the target moves smoothly (C² in time); at each
//! waypoint it dwells so the controller can settle on a peak.

use crate::config::load_robot_preset;
use crate::config::topics::TopicsConfig;
use crate::kinematics::admissible::admissible_set;
use crate::kinematics::sweep::{sweep, PeakKind};
use crate::kinematics::{
    fk, project, Branch, Joints, NullSpaceCoeffs, RobotModel, SweepGrid, SweepResult,
};
use crate::ros::args::RosArgs;
use crate::ros::{convert, messages::PoseStamped, RosError};
use clap::Parser;
use nalgebra::Isometry3;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// `armangle demo-targets` options (besides `--ros-args`).
#[derive(Parser, Debug, Clone)]
#[command(
    name = "armangle demo-targets",
    about = "Publish the built-in demo target sequence"
)]
pub struct DemoOptions {
    /// Robot preset name or YAML path (must match the node's).
    #[arg(long, default_value = "kuka_iiwa14_r820")]
    pub robot: String,
    /// Number of waypoints besides the home pose.
    #[arg(long, default_value_t = 6)]
    pub waypoints: usize,
    /// Seconds to move between waypoints.
    #[arg(long, default_value_t = 4.0)]
    pub move_s: f64,
    /// Seconds to dwell at each waypoint.
    #[arg(long, default_value_t = 5.0)]
    pub dwell_s: f64,
    /// Publish rate, in Hz.
    #[arg(long, default_value_t = 50.0)]
    pub rate_hz: f64,
    /// Passes through the sequence; 0 = until interrupted.
    #[arg(long, default_value_t = 1)]
    pub loops: u32,
    /// Print the waypoints (joints, pose, intervals, peaks) and exit without ROS.
    #[arg(long)]
    pub list: bool,
}

/// One chosen waypoint.
#[derive(Clone, Debug)]
pub struct Waypoint {
    /// The configuration it was made from \[rad\] (standard branch).
    pub q_rad: Joints,
    /// Its TCP pose in the base frame.
    pub t_base_tcp: Isometry3<f64>,
    /// Admissible intervals, as text ([`convert::intervals_text`]).
    pub intervals: String,
    /// Number of admissible intervals.
    pub n_intervals: usize,
    /// Number of μ peaks (interior local maxima).
    pub n_interior_peaks: usize,
    /// Number of μ peaks at interval ends (μ rising into a joint limit).
    pub n_end_peaks: usize,
}

/// The joint-limit margin the demo assumes (the node's default) \[deg\].
pub const DEMO_MARGIN_DEG: f64 = 2.0;

fn deg(v: [f64; 7]) -> Joints {
    Joints::from(v.map(f64::to_radians))
}

/// The node's and simulator's default home configuration.
pub fn home_q() -> Joints {
    deg([0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0])
}

/// Analyses the pose of `q` on the standard branch; `None` if unreachable
/// or without admissible arm angle.
pub fn analyse(
    robot: &RobotModel,
    grid: &SweepGrid,
    q: &Joints,
    out: &mut SweepResult,
) -> Option<Waypoint> {
    let st = fk(robot, q, 0.0).ok()?;
    let p = project(robot, &st.t_base_tcp, st.params.gamma_ref_rad).ok()?;
    let set = admissible_set(robot, &p, Branch::STANDARD, DEMO_MARGIN_DEG.to_radians()).ok()?;
    if set.is_empty() {
        return None;
    }
    let coeffs = NullSpaceCoeffs::new(robot, &p).ok()?;
    sweep(&coeffs, &set, grid, out);
    let interior = out
        .peaks()
        .iter()
        .filter(|pk| pk.kind == PeakKind::Interior)
        .count();
    Some(Waypoint {
        q_rad: *q,
        t_base_tcp: st.t_base_tcp,
        intervals: convert::intervals_text(&set),
        n_intervals: set.intervals().len(),
        n_interior_peaks: interior,
        n_end_peaks: out.peaks().len() - interior,
    })
}

/// Picks `n` waypoints (deterministic): limit-cut admissible sets with
/// several peaks, spread out in joint space.
pub fn choose_waypoints(robot: &RobotModel, n: usize) -> Vec<Waypoint> {
    let grid = SweepGrid::one_degree();
    let mut out = SweepResult::default();
    let mut cands: Vec<(f64, Waypoint)> = Vec::new();
    let lim = robot.limits.position_rad;
    for a1 in [-60.0, -20.0, 20.0, 60.0] {
        for a2 in [25.0, 45.0, 65.0] {
            for a3 in [-70.0, -20.0, 20.0, 70.0] {
                for a4 in [-35.0, -65.0, -95.0] {
                    for a5 in [-70.0, 0.0, 70.0] {
                        for a6 in [35.0, 65.0, 95.0] {
                            let q = deg([a1, a2, a3, a4, a5, a6, 0.0]);
                            if q.iter()
                                .zip(lim)
                                .any(|(x, l)| x.abs() > l - DEMO_MARGIN_DEG.to_radians())
                            {
                                continue;
                            }
                            let Some(w) = analyse(robot, &grid, &q, &mut out) else {
                                continue;
                            };
                            let cut = !w.intervals.starts_with("full");
                            if !cut {
                                continue;
                            }
                            let score = 2.0 * w.n_interior_peaks.min(3) as f64
                                + w.n_intervals.min(3) as f64
                                + 0.5 * w.n_end_peaks.min(2) as f64;
                            cands.push((score, w));
                        }
                    }
                }
            }
        }
    }
    // greedy: best score first, then maximize the distance to those taken
    let mut chosen: Vec<Waypoint> = Vec::new();
    let home = home_q();
    while chosen.len() < n && !cands.is_empty() {
        let mut best: Option<(f64, usize)> = None;
        for (i, (score, w)) in cands.iter().enumerate() {
            let d = chosen
                .iter()
                .map(|c| (c.q_rad - w.q_rad).norm())
                .chain(std::iter::once((home - w.q_rad).norm()))
                .fold(f64::INFINITY, f64::min);
            let v = score + 2.0 * d.min(1.5);
            if best.is_none_or(|(b, _)| v > b) {
                best = Some((v, i));
            }
        }
        let Some((_, i)) = best else { break };
        chosen.push(cands.swap_remove(i).1);
    }
    chosen
}

/// Minimum-jerk time scaling s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ on [0, 1].
pub fn min_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

/// The target pose `t` seconds into one pass: home → w1 → … → wn → home, each
/// move `move_s` long followed by `dwell_s`; `None` after the pass.
pub fn pose_at(
    robot: &RobotModel,
    path: &[Joints],
    move_s: f64,
    dwell_s: f64,
    t: f64,
) -> Option<Isometry3<f64>> {
    let seg = move_s + dwell_s;
    let k = (t / seg).floor();
    if t < 0.0 || k as usize + 1 >= path.len() {
        return None;
    }
    let k = k as usize;
    let local = t - k as f64 * seg;
    let s = if move_s > 0.0 {
        min_jerk(local / move_s)
    } else {
        1.0
    };
    let q = path[k] + (path[k + 1] - path[k]) * s;
    fk(robot, &q, 0.0).ok().map(|st| st.t_base_tcp)
}

/// Why the demo could not run.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Bad command line.
    #[error("{0}")]
    Usage(String),
    /// Robot or topic configuration refused.
    #[error("config: {0}")]
    Config(String),
    /// ROS setup failed.
    #[error(transparent)]
    Ros(#[from] RosError),
}

/// Runs `armangle demo-targets [options] [--ros-args ...]`: publishes the
/// sequence on `/target_pose` (remappable) at `--rate-hz` and returns when
/// done or on SIGINT/SIGTERM.
pub fn run(args: Vec<String>) -> Result<(), DemoError> {
    let ros_args = RosArgs::parse(args).map_err(|e| DemoError::Usage(e.to_string()))?;
    let opts = DemoOptions::try_parse_from(
        std::iter::once("armangle demo-targets".to_string())
            .chain(ros_args.app_args.iter().cloned()),
    )
    .map_err(|e| DemoError::Usage(e.to_string()))?;
    if !(opts.rate_hz > 0.0 && opts.rate_hz <= 1000.0 && opts.move_s >= 0.0 && opts.dwell_s >= 0.0)
    {
        return Err(DemoError::Usage(
            "need 0 < --rate-hz <= 1000, --move-s >= 0, --dwell-s >= 0".into(),
        ));
    }
    crate::ros::init_logging(ros_args.log_filter());
    let robot = load_robot_preset(&opts.robot).map_err(|e| DemoError::Config(e.to_string()))?;
    let wps = choose_waypoints(&robot, opts.waypoints);
    print_waypoints(&wps, opts.list);
    if opts.list {
        return Ok(());
    }
    let mut path = vec![home_q()];
    path.extend(wps.iter().map(|w| w.q_rad));
    path.push(home_q());

    let topics = TopicsConfig::load_default().map_err(|e| DemoError::Config(e.to_string()))?;
    let id = ros_args
        .identity("armangle_demo_targets")
        .map_err(RosError::from)?;
    let (ctx, env) = crate::ros::context_from_env()?;
    log::info!("ROS_DOMAIN_ID={} discovery={:?}", env.domain_id, env.range);
    let mut node = crate::ros::tool_node(&ctx, &id)?;
    let (publisher, name) =
        crate::ros::publisher::<PoseStamped>(&mut node, &id, &topics.demo_targets.target_pose)?;
    let (stop, worker) = stop_on_signal()?;
    let pass_s = (path.len() - 1) as f64 * (opts.move_s + opts.dwell_s);
    log::info!(
        "publishing {} waypoints on {name} at {} Hz, {:.0} s per pass",
        wps.len(),
        opts.rate_hz,
        pass_s
    );
    // give discovery a moment so the first poses are not lost
    std::thread::sleep(Duration::from_millis(1000));
    publish_passes(&publisher, &robot, &path, &opts, &stop);
    drop(publisher);
    drop(node);
    drop(worker); // detached: it ends with the process
    Ok(())
}

/// Prints the waypoints: on stdout with `--list` (the command's output,
/// for pipes), else as log records.
fn print_waypoints(wps: &[Waypoint], list: bool) {
    for (i, w) in wps.iter().enumerate() {
        let t = &w.t_base_tcp.translation;
        let qd: Vec<String> = w
            .q_rad
            .iter()
            .map(|x| format!("{:.0}", x.to_degrees()))
            .collect();
        let line = format!(
            "waypoint {}: q = [{}] deg, p = ({:.3}, {:.3}, {:.3}) m, {} peaks (+{} at limits), intervals {}",
            i + 1,
            qd.join(", "),
            t.x,
            t.y,
            t.z,
            w.n_interior_peaks,
            w.n_end_peaks,
            w.intervals
        );
        if list {
            println!("{line}");
        } else {
            log::info!("{line}");
        }
    }
}

/// A flag set on SIGINT or SIGTERM, by a thread of its own (detached: it
/// ends with the process).
fn stop_on_signal() -> Result<(Arc<AtomicBool>, std::thread::JoinHandle<()>), DemoError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| RosError::create("tokio runtime", e))?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop_sig = Arc::clone(&stop);
    let worker = std::thread::Builder::new()
        .name("demo-ros".into())
        .spawn(move || {
            rt.block_on(async move {
                use tokio::signal::unix::{signal, SignalKind};
                if let (Ok(mut i), Ok(mut t)) = (
                    signal(SignalKind::interrupt()),
                    signal(SignalKind::terminate()),
                ) {
                    tokio::select! { _ = i.recv() => {}, _ = t.recv() => {} }
                    stop_sig.store(true, Ordering::Relaxed);
                }
            })
        })
        .map_err(|e| RosError::create("thread", e))?;
    Ok((stop, worker))
}

/// Publishes the poses along `path` at `opts.rate_hz`, `opts.loops` times
/// (0: until `stop`).
fn publish_passes(
    publisher: &ros2_client::Publisher<PoseStamped>,
    robot: &RobotModel,
    path: &[Joints],
    opts: &DemoOptions,
    stop: &AtomicBool,
) {
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz);
    let mut pass = 0u32;
    'outer: while opts.loops == 0 || pass < opts.loops {
        let t0 = Instant::now();
        let mut next = t0;
        loop {
            if stop.load(Ordering::Relaxed) {
                break 'outer;
            }
            let t = t0.elapsed().as_secs_f64();
            let Some(pose) = pose_at(robot, path, opts.move_s, opts.dwell_s, t) else {
                break;
            };
            if let Err(e) = publisher.publish(convert::pose_stamped_from_isometry(
                &pose,
                &robot.base_frame,
            )) {
                log::warn!("target publish failed: {e:?}");
            }
            next += period;
            if let Some(d) = next.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
        pass += 1;
        log::info!("pass {pass} done");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waypoints_are_cut_by_limits_and_have_peaks() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let w = choose_waypoints(&robot, 6);
        assert_eq!(w.len(), 6);
        assert!(w.iter().all(|w| !w.intervals.starts_with("full")));
        assert!(
            w.iter().filter(|w| w.n_interior_peaks >= 2).count() >= 3,
            "{w:#?}"
        );
    }

    #[test]
    fn path_is_continuous_and_ends() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let path = vec![
            home_q(),
            deg([30.0, 45.0, 20.0, -65.0, 0.0, 65.0, 0.0]),
            home_q(),
        ];
        let mut prev = pose_at(&robot, &path, 1.0, 0.5, 0.0).unwrap();
        let mut t = 0.0;
        while let Some(p) = pose_at(&robot, &path, 1.0, 0.5, t) {
            assert!((p.translation.vector - prev.translation.vector).norm() < 0.03);
            prev = p;
            t += 0.01;
        }
        assert!(t > 2.9 && t < 3.1);
    }
}
