//! The node's subscription tasks (on tokio): targets, expressed in the
//! base frame through `/tf` and `/tf_static`, and joint states. Each
//! validates what it receives and hands the latest value to the control
//! thread; refusals are counted and logged at most once a second.

use super::counters::{bump, Counters};
use crate::config::node::NodeParams;
use crate::control::receding::{AnnouncedPath, StreamPair, StreamSample};
use crate::control::{JointSample, TargetSample};
use crate::kinematics::Joints;
use crate::ros::convert::{self, TargetRejection};
use crate::ros::messages::{JointState, Path, PoseStamped, TFMessage};
use crate::ros::tf::{TargetFrames, TargetOutcome};
use crate::ros::{self as ros, Throttle};
use crate::rt::clock::now_ns;
use crate::tf::{LookupTime, TfLookupError};
use futures::StreamExt;
use log::{info, warn};
use ros2_client::Subscription;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Where the target task hands what it receives.
pub struct TargetOutputs {
    /// The control thread's target.
    pub control: triple_buffer::Input<Option<TargetSample>>,
    /// The I/O thread's copy (for `~/markers`).
    pub io: triple_buffer::Input<Option<TargetSample>>,
    /// The planner's newest two targets.
    pub planner: triple_buffer::Input<StreamPair>,
    /// The planner's announced path (`None`: withdrawn).
    pub path: triple_buffer::Input<Option<Arc<AnnouncedPath>>>,
}

/// Targets in any TF frame: `/tf` and `/tf_static` feed the buffer in this
/// same task (no lock), each target is expressed in the base frame
/// ([`TargetFrames`]) before it is handed to the control thread, the I/O
/// thread and the planner; paths on `~/target_path` likewise, to the
/// planner.
pub async fn target_task(
    sub: Subscription<PoseStamped>,
    path_sub: Subscription<Path>,
    [tf_sub, tf_static_sub]: [Subscription<TFMessage>; 2],
    mut outputs: TargetOutputs,
    base_frame: String,
    params: Arc<Mutex<NodeParams>>,
    c: Arc<Counters>,
) {
    let mut throttle = Throttle::new(Duration::from_secs(1));
    let mut read_err_throttle = Throttle::new(Duration::from_secs(1));
    let mut tf_throttle = Throttle::new(Duration::from_secs(1));
    let mut path_throttle = Throttle::new(Duration::from_secs(1));
    let mut frames = TargetFrames::new(&base_frame);
    let mut seq = 0u64;
    let mut pair = StreamPair::default();
    let stream = sub.async_stream();
    let path_stream = path_sub.async_stream();
    let tf_stream = tf_sub.async_stream();
    let tf_static_stream = tf_static_sub.async_stream();
    futures::pin_mut!(stream, path_stream, tf_stream, tf_static_stream);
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
            r = path_stream.next() => {
                match r {
                    Some(Ok((msg, _))) => take_path(&frames, &msg, &mut outputs.path, &c, &mut path_throttle),
                    Some(Err(e)) => {
                        if let Some(s) = path_throttle.ready() {
                            warn!("target_path read error: {e:?} (+{s} suppressed messages)");
                        }
                    }
                    None => {}
                }
                continue;
            }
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
                outputs.control.write(sample);
                outputs.io.write(sample);
                pair = pair.push(StreamSample {
                    pose: t_base_tcp,
                    received_ns: sample.map_or(0, |t| t.received_ns),
                    seq,
                });
                outputs.planner.write(pair);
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

/// A path on `~/target_path`, expressed in the base frame at its stamp (the
/// latest transform for a zero stamp or one not yet covered), handed to
/// the planner; a path without poses withdraws the announced one.
fn take_path(
    frames: &TargetFrames,
    msg: &Path,
    out: &mut triple_buffer::Input<Option<Arc<AnnouncedPath>>>,
    c: &Counters,
    throttle: &mut Throttle,
) {
    if msg.poses.is_empty() {
        out.write(None);
        info!("target_path: empty path, the announced path is withdrawn");
        return;
    }
    let r = convert::path_in_header_frame(msg)
        .map_err(|e| e.to_string())
        .and_then(
            |convert::PathInFrame {
                 frame,
                 poses,
                 stamps_s,
             }| {
                let time =
                    convert::stamp_ns(&msg.header.stamp).map_or(LookupTime::Latest, LookupTime::At);
                let t_base_frame = match frames.base_from(&frame, time) {
                    Err(TfLookupError::NotYet { .. }) => {
                        frames.base_from(&frame, LookupTime::Latest)
                    }
                    r => r,
                }
                .map_err(|e| format!("no transform from '{frame}' into the base frame: {e}"))?;
                let in_base: Vec<_> = poses.iter().map(|p| t_base_frame * p).collect();
                AnnouncedPath::new(&in_base, stamps_s.as_deref()).map_err(|e| e.to_string())
            },
        );
    match r {
        Ok(p) => {
            bump(&c.paths_received);
            info!(
                "target_path: {} poses over {:.2} s announced",
                msg.poses.len(),
                p.duration_s()
            );
            out.write(Some(Arc::new(p)));
        }
        Err(e) => {
            let n = bump(&c.rejected_path);
            if let Some(s) = throttle.ready() {
                warn!("rejected target_path: {e} (total {n}; +{s} suppressed messages)");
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

/// Feeds one `/tf` or `/tf_static` message (or read error) to the buffer,
/// counting stored and refused transforms.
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

/// Joint states matched by name into A1..A7 order, in the closed-form
/// convention, handed to the control thread.
pub async fn joint_task(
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
