//! `armangle tf-static` and `armangle tf-moving`: transform publishers for
//! users without a ROS installation (and for the tests).
//!
//! - `tf-static` publishes one transform the way `static_transform_publisher`
//!   does: one `tf2_msgs/TFMessage` on `/tf_static`, transient local, keep
//!   last 1, and keeps running (so that late joiners get it) until SIGINT or
//!   SIGTERM.
//! - `tf-moving` publishes the same transform on `/tf` at `--rate-hz`,
//!   moving at a constant linear velocity `v` and angular velocity `ω`
//!   (both in the parent frame) from its pose at `--start-time-s`:
//!   `t(s) = xyz + v·(s − s₀)`, `R(s) = exp([ω]·(s − s₀))·R(rpy)`, stamped
//!   with the wall clock `s` \[s\]. Between two samples, tf2's lerp + slerp
//!   reproduce this motion exactly.

use super::args::RosArgs;
use super::messages::TFMessage;
use super::{convert, RosError};
use crate::config::topics::TopicsConfig;
use clap::Parser;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// The transform options shared by both commands.
#[derive(Parser, Debug, Clone)]
pub struct TransformOptions {
    /// Parent frame.
    #[arg(long)]
    pub parent: String,
    /// Child frame.
    #[arg(long)]
    pub child: String,
    /// The child's origin in the parent frame: x,y,z in m.
    #[arg(long, value_parser = parse3, allow_hyphen_values = true, default_value = "0,0,0")]
    pub xyz: [f64; 3],
    /// The child's orientation as fixed-axis roll, pitch, yaw in rad (R = Rz(yaw)·Ry(pitch)·Rx(roll)).
    #[arg(long, value_parser = parse3, allow_hyphen_values = true, conflicts_with = "quat")]
    pub rpy: Option<[f64; 3]>,
    /// The child's orientation as a unit quaternion x,y,z,w.
    #[arg(long, value_parser = parse4, allow_hyphen_values = true)]
    pub quat: Option<[f64; 4]>,
}

/// `armangle tf-static` options (besides `--ros-args`).
#[derive(Parser, Debug, Clone)]
#[command(
    name = "armangle tf-static",
    about = "Publish a static transform on /tf_static until interrupted"
)]
pub struct StaticOptions {
    #[command(flatten)]
    pub transform: TransformOptions,
}

/// `armangle tf-moving` options (besides `--ros-args`).
#[derive(Parser, Debug, Clone)]
#[command(
    name = "armangle tf-moving",
    about = "Publish a transform moving at constant velocity on /tf until interrupted"
)]
pub struct MovingOptions {
    #[command(flatten)]
    pub transform: TransformOptions,
    /// Publish rate in Hz, in (0, 1000].
    #[arg(long, default_value_t = 10.0)]
    pub rate_hz: f64,
    /// Linear velocity of the child's origin in the parent frame: vx,vy,vz in m/s.
    #[arg(long, value_parser = parse3, allow_hyphen_values = true, default_value = "0,0,0")]
    pub velocity: [f64; 3],
    /// Angular velocity of the child in the parent frame: wx,wy,wz in rad/s.
    #[arg(long, value_parser = parse3, allow_hyphen_values = true, default_value = "0,0,0")]
    pub angular_velocity: [f64; 3],
    /// Wall-clock time (s since the epoch) at which the child is at --xyz / --rpy;
    /// default: the start of the command.
    #[arg(long)]
    pub start_time_s: Option<f64>,
}

fn parse_n<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("'{x}': {e}")))
        .collect::<Result<_, _>>()?;
    let a: [f64; N] = v
        .try_into()
        .map_err(|v: Vec<f64>| format!("{} values given, {N} needed", v.len()))?;
    if a.iter().all(|x| x.is_finite()) {
        Ok(a)
    } else {
        Err("values must be finite".into())
    }
}

fn parse3(s: &str) -> Result<[f64; 3], String> {
    parse_n::<3>(s)
}

fn parse4(s: &str) -> Result<[f64; 4], String> {
    parse_n::<4>(s)
}

/// Why a transform publisher could not run.
#[derive(Debug, thiserror::Error)]
pub enum TfPublisherError {
    /// Bad command line.
    #[error("{0}")]
    Usage(String),
    /// Topic configuration refused.
    #[error("config: {0}")]
    Config(String),
    /// ROS setup failed.
    #[error(transparent)]
    Ros(#[from] RosError),
}

impl TransformOptions {
    /// The child's pose in the parent frame.
    pub fn t_parent_child(&self) -> Result<Isometry3<f64>, TfPublisherError> {
        let r = match (self.rpy, self.quat) {
            (Some([r, p, y]), _) => UnitQuaternion::from_euler_angles(r, p, y),
            (None, Some([x, y, z, w])) => {
                let q = Quaternion::new(w, x, y, z);
                if (q.norm() - 1.0).abs() > convert::QUATERNION_NORM_TOL {
                    return Err(TfPublisherError::Usage(format!(
                        "--quat norm {} is not within {} of 1",
                        q.norm(),
                        convert::QUATERNION_NORM_TOL
                    )));
                }
                UnitQuaternion::new_normalize(q)
            }
            (None, None) => UnitQuaternion::identity(),
        };
        let [x, y, z] = self.xyz;
        let (p, c) = (
            crate::tf::frame_name(&self.parent),
            crate::tf::frame_name(&self.child),
        );
        if p.is_empty() || c.is_empty() || p == c {
            return Err(TfPublisherError::Usage(
                "--parent and --child must be two different, non-empty frames".into(),
            ));
        }
        Ok(Isometry3::from_parts(Translation3::new(x, y, z), r))
    }
}

impl MovingOptions {
    /// The child's pose in the parent frame `dt_s` \[s\] after the start time.
    pub fn pose_at(&self, t_start: &Isometry3<f64>, dt_s: f64) -> Isometry3<f64> {
        let v = Vector3::from(self.velocity);
        let w = Vector3::from(self.angular_velocity);
        Isometry3::from_parts(
            Translation3::from(t_start.translation.vector + v * dt_s),
            UnitQuaternion::from_scaled_axis(w * dt_s) * t_start.rotation,
        )
    }
}

fn parse<T: Parser>(name: &str, args: Vec<String>) -> Result<(RosArgs, T), TfPublisherError> {
    let ros_args = RosArgs::parse(args).map_err(|e| TfPublisherError::Usage(e.to_string()))?;
    let opts = T::try_parse_from(
        std::iter::once(name.to_string()).chain(ros_args.app_args.iter().cloned()),
    )
    .map_err(|e| TfPublisherError::Usage(e.to_string()))?;
    Ok((ros_args, opts))
}

fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// A node and a publisher on `/tf_static` or `/tf` (`is_static`).
fn publisher(
    ros_args: &RosArgs,
    node_name: &str,
    is_static: bool,
) -> Result<(ros2_client::Node, ros2_client::Publisher<TFMessage>, String), TfPublisherError> {
    let topics =
        TopicsConfig::load_default().map_err(|e| TfPublisherError::Config(e.to_string()))?;
    let id = ros_args.identity(node_name).map_err(RosError::from)?;
    let (ctx, env) = super::context_from_env()?;
    log::info!("ROS_DOMAIN_ID={} discovery={:?}", env.domain_id, env.range);
    let mut node = super::tool_node(&ctx, &id)?;
    let t = &topics.tf_publisher;
    let topic = if is_static { &t.tf_static } else { &t.tf };
    let (p, name) = super::publisher::<TFMessage>(&mut node, &id, topic)?;
    Ok((node, p, name))
}

fn runtime() -> Result<tokio::runtime::Runtime, TfPublisherError> {
    Ok(tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| RosError::create("tokio runtime", e))?)
}

/// Runs `armangle tf-static [options] [--ros-args ...]` until SIGINT/SIGTERM.
pub fn run_static(args: Vec<String>) -> Result<(), TfPublisherError> {
    let (ros_args, opts) = parse::<StaticOptions>("armangle tf-static", args)?;
    super::init_logging(ros_args.log_filter());
    let o = &opts.transform;
    let t = o.t_parent_child()?;
    let (node, publisher, name) = publisher(&ros_args, "armangle_tf_static", true)?;
    let msg = TFMessage {
        transforms: vec![convert::transform_stamped(
            crate::tf::frame_name(&o.parent),
            crate::tf::frame_name(&o.child),
            &t,
            convert::time_from_ns(wall_ns() as i64),
        )],
    };
    publisher
        .publish(msg)
        .map_err(|e| RosError::create(format!("publish on {name}"), e))?;
    log::info!(
        "static transform {} <- {} on {name}: xyz {:?}, quaternion (x, y, z, w) ({:.6}, {:.6}, {:.6}, {:.6})",
        o.parent,
        o.child,
        o.xyz,
        t.rotation.i,
        t.rotation.j,
        t.rotation.k,
        t.rotation.w
    );
    runtime()?.block_on(super::wait_for_signal());
    drop(publisher);
    drop(node);
    Ok(())
}

/// Runs `armangle tf-moving [options] [--ros-args ...]` until SIGINT/SIGTERM.
pub fn run_moving(args: Vec<String>) -> Result<(), TfPublisherError> {
    let (ros_args, opts) = parse::<MovingOptions>("armangle tf-moving", args)?;
    if !(opts.rate_hz > 0.0 && opts.rate_hz <= 1000.0) {
        return Err(TfPublisherError::Usage("need 0 < --rate-hz <= 1000".into()));
    }
    super::init_logging(ros_args.log_filter());
    let o = &opts.transform;
    let t_start = o.t_parent_child()?;
    let start_ns = match opts.start_time_s {
        Some(s) if s.is_finite() && s >= 0.0 => (s * 1e9).round() as u64,
        Some(_) => {
            return Err(TfPublisherError::Usage(
                "--start-time-s must be >= 0".into(),
            ))
        }
        None => wall_ns(),
    };
    let (node, publisher, name) = publisher(&ros_args, "armangle_tf_moving", false)?;
    let (parent, child) = (
        crate::tf::frame_name(&o.parent).to_string(),
        crate::tf::frame_name(&o.child).to_string(),
    );
    log::info!(
        "moving transform {parent} <- {child} on {name} at {} Hz: v {:?} m/s, w {:?} rad/s from t = {:.3} s",
        opts.rate_hz,
        opts.velocity,
        opts.angular_velocity,
        start_ns as f64 * 1e-9
    );
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz);
    let mut failures = 0u64;
    runtime()?.block_on(async {
        let signal = super::wait_for_signal();
        futures::pin_mut!(signal);
        let mut tick = tokio::time::interval(period);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        loop {
            tokio::select! {
                _ = &mut signal => break,
                _ = tick.tick() => {
                    let now = wall_ns();
                    let dt_s = (now as i128 - start_ns as i128) as f64 * 1e-9;
                    let msg = TFMessage {
                        transforms: vec![convert::transform_stamped(
                            &parent,
                            &child,
                            &opts.pose_at(&t_start, dt_s),
                            convert::time_from_ns(now as i64),
                        )],
                    };
                    if publisher.publish(msg).is_err() {
                        failures += 1;
                    }
                }
            }
        }
    });
    if failures > 0 {
        log::warn!("{failures} transforms could not be published");
    }
    drop(publisher);
    drop(node);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_and_motion() {
        let (_, o) = parse::<MovingOptions>(
            "armangle tf-moving",
            "--parent world --child mover --xyz 0.1,-0.2,0.3 --rpy 0,0,1.5 --velocity 0.02,0,0 --angular-velocity 0,0,-0.1"
                .split(' ')
                .map(String::from)
                .collect(),
        )
        .unwrap();
        let t0 = o.transform.t_parent_child().unwrap();
        assert!((t0.rotation.angle() - 1.5).abs() < 1e-12);
        let t = o.pose_at(&t0, 2.0);
        assert!((t.translation.vector - Vector3::new(0.14, -0.2, 0.3)).norm() < 1e-12);
        assert!((t.rotation.euler_angles().2 - 1.3).abs() < 1e-12);
        // --rpy and --quat exclude each other; a quaternion must be unit
        assert!(parse::<StaticOptions>(
            "armangle tf-static",
            "--parent a --child b --rpy 0,0,0 --quat 0,0,0,1"
                .split(' ')
                .map(String::from)
                .collect()
        )
        .is_err());
        let (_, s) = parse::<StaticOptions>(
            "armangle tf-static",
            "--parent a --child b --quat 0,0,0,2"
                .split(' ')
                .map(String::from)
                .collect(),
        )
        .unwrap();
        assert!(s.transform.t_parent_child().is_err());
        let (_, s) = parse::<StaticOptions>(
            "armangle tf-static",
            "--parent a --child /a"
                .split(' ')
                .map(String::from)
                .collect(),
        )
        .unwrap();
        assert!(s.transform.t_parent_child().is_err());
    }
}
