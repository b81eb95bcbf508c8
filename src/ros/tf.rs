//! Targets in any TF frame: `/tf` and `/tf_static` feed a
//! [`TransformBuffer`], and a target pose in `header.frame_id` is expressed
//! in the base frame with the transform base ← frame at the target's stamp
//! (the latest one when the stamp is zero), as tf2's message filter does.
//!
//! A target stamped after the newest transform of its chain waits (one
//! slot, the newest such target) until a transform covers it, at most
//! [`TF_WAIT_NS`]; a target in a frame with no connection to the base frame
//! is refused at once. A target in the base frame itself (with or without a
//! leading `/`) needs no transform. Runs in the ROS I/O tasks, never in the
//! real-time thread.

use super::convert::{self, TargetRejection};
use super::messages::{PoseStamped, TFMessage};
use crate::tf::{frame_name, LookupTime, TfLookupError, TransformBuffer};
use nalgebra::Isometry3;

/// Longest wait of a target for a transform at its stamp \[ns\]: several
/// periods of a 10 Hz `/tf` publisher.
pub const TF_WAIT_NS: i64 = 500_000_000;

/// What became of a target.
#[derive(Clone, Debug, PartialEq)]
pub enum TargetOutcome {
    /// The TCP pose in the base frame.
    Ready(Isometry3<f64>),
    /// Waiting for a transform at its stamp (see [`TargetFrames::poll`]).
    Waiting,
    /// Refused.
    Rejected(TargetRejection),
}

/// What a `TFMessage` brought.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TfUpdate {
    /// Transforms stored.
    pub stored: u64,
    /// Transforms refused, with the first reason.
    pub refused: u64,
    /// The first refusal's text.
    pub first_error: Option<String>,
}

#[derive(Clone, Debug)]
struct Pending {
    frame: String,
    stamp_ns: u64,
    t_frame_tcp: Isometry3<f64>,
    /// When the current run of waiting targets began (monotonic \[ns\]).
    waiting_since_ns: i64,
}

/// The transform buffer and the target waiting for it.
#[derive(Debug)]
pub struct TargetFrames {
    buffer: TransformBuffer,
    base_frame: String,
    pending: Option<Pending>,
}

impl TargetFrames {
    /// Targets are wanted in `base_frame`.
    pub fn new(base_frame: &str) -> Self {
        TargetFrames {
            buffer: TransformBuffer::default(),
            base_frame: frame_name(base_frame).to_string(),
            pending: None,
        }
    }

    /// Stores every transform of a `/tf` (`is_static` false) or
    /// `/tf_static` message; refused ones (bad values, loops) are counted.
    pub fn add_tf(&mut self, msg: &TFMessage, is_static: bool) -> TfUpdate {
        let mut u = TfUpdate::default();
        for t in &msg.transforms {
            let stamp = (!is_static).then(|| convert::stamp_ns(&t.header.stamp).unwrap_or(0));
            let r = convert::isometry_from_transform(&t.transform)
                .map_err(|e| {
                    format!(
                        "transform {} <- {}: {e}",
                        t.header.frame_id, t.child_frame_id
                    )
                })
                .and_then(|iso| {
                    self.buffer
                        .insert(&t.header.frame_id, &t.child_frame_id, &iso, stamp)
                        .map_err(|e| e.to_string())
                });
            match r {
                Ok(()) => u.stored += 1,
                Err(e) => {
                    u.refused += 1;
                    u.first_error.get_or_insert(e);
                }
            }
        }
        u
    }

    /// The pose of `source` in the base frame at `time`.
    pub fn base_from(
        &self,
        source: &str,
        time: LookupTime,
    ) -> Result<Isometry3<f64>, TfLookupError> {
        self.buffer.lookup(&self.base_frame, source, time)
    }

    fn rejection(&self, frame: &str, e: &TfLookupError) -> TargetRejection {
        TargetRejection::NoTransform {
            frame: frame.to_string(),
            base: self.base_frame.clone(),
            reason: e.to_string(),
        }
    }

    /// A new target, received at `now_ns` (monotonic). It supersedes a
    /// waiting one, unless that one has waited [`TF_WAIT_NS`] already:
    /// then this one is refused.
    pub fn target(&mut self, msg: &PoseStamped, now_ns: i64) -> TargetOutcome {
        let t_frame_tcp = match convert::pose_in_header_frame(msg) {
            Ok(t) => t,
            Err(e) => return TargetOutcome::Rejected(e),
        };
        let frame = frame_name(&msg.header.frame_id);
        let stamp = convert::stamp_ns(&msg.header.stamp);
        let time = stamp.map_or(LookupTime::Latest, LookupTime::At);
        let since = self.pending.take().map(|p| p.waiting_since_ns);
        match self.buffer.lookup(&self.base_frame, frame, time) {
            Ok(t_base_frame) => TargetOutcome::Ready(t_base_frame * t_frame_tcp),
            Err(e @ TfLookupError::NotYet { .. }) => match (stamp, since) {
                (_, Some(s)) if now_ns - s >= TF_WAIT_NS => {
                    TargetOutcome::Rejected(self.rejection(frame, &e))
                }
                (Some(stamp_ns), since) => {
                    self.pending = Some(Pending {
                        frame: frame.to_string(),
                        stamp_ns,
                        t_frame_tcp,
                        waiting_since_ns: since.unwrap_or(now_ns),
                    });
                    TargetOutcome::Waiting
                }
                (None, _) => TargetOutcome::Rejected(self.rejection(frame, &e)),
            },
            Err(e) => TargetOutcome::Rejected(self.rejection(frame, &e)),
        }
    }

    /// The waiting target, once its transform has arrived (`Ok`) or it has
    /// waited too long (`Err`); `None` while it waits or when none does.
    /// Call after each `/tf` message and now and then.
    pub fn poll(&mut self, now_ns: i64) -> Option<Result<Isometry3<f64>, TargetRejection>> {
        let p = self.pending.take()?;
        match self
            .buffer
            .lookup(&self.base_frame, &p.frame, LookupTime::At(p.stamp_ns))
        {
            Ok(t_base_frame) => Some(Ok(t_base_frame * p.t_frame_tcp)),
            Err(TfLookupError::NotYet { .. }) if now_ns - p.waiting_since_ns < TF_WAIT_NS => {
                self.pending = Some(p);
                None
            }
            Err(e) => Some(Err(self.rejection(&p.frame, &e))),
        }
    }

    /// Whether a target waits for its transform.
    pub fn waiting(&self) -> bool {
        self.pending.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::super::messages::*;
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn tf(parent: &str, child: &str, t: &Isometry3<f64>, stamp_ns: u64) -> TFMessage {
        TFMessage {
            transforms: vec![convert::transform_stamped(
                parent,
                child,
                t,
                convert::time_from_ns(stamp_ns as i64),
            )],
        }
    }

    fn target(frame: &str, t: &Isometry3<f64>, stamp_ns: u64) -> PoseStamped {
        let mut m = convert::pose_stamped_from_isometry(t, frame);
        m.header.stamp = convert::time_from_ns(stamp_ns as i64);
        m
    }

    fn ready(o: TargetOutcome) -> Isometry3<f64> {
        match o {
            TargetOutcome::Ready(t) => t,
            other => panic!("not ready: {other:?}"),
        }
    }

    #[test]
    fn static_chain_and_base_frame() {
        let mut f = TargetFrames::new("world");
        let t_world_table = Isometry3::from_parts(
            Translation3::new(0.5, -0.2, 0.7),
            UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        );
        let t_table_camera = Isometry3::from_parts(
            Translation3::new(0.0, 0.3, 0.4),
            UnitQuaternion::from_euler_angles(3.0, -0.4, 1.0),
        );
        let tcp = Isometry3::from_parts(
            Translation3::new(0.1, 0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.5, 0.0, 0.0),
        );
        // the camera frame is unknown: refused at once
        assert!(matches!(
            f.target(&target("camera", &tcp, 5), 0),
            TargetOutcome::Rejected(TargetRejection::NoTransform { .. })
        ));
        let u = f.add_tf(&tf("/world", "table", &t_world_table, 0), true);
        assert_eq!((u.stored, u.refused), (1, 0));
        f.add_tf(&tf("table", "camera", &t_table_camera, 0), true);
        let want = t_world_table * t_table_camera * tcp;
        for stamp in [0, 1_700_000_000_000_000_000] {
            let got = ready(f.target(&target("camera", &tcp, stamp), 0));
            assert!((got.translation.vector - want.translation.vector).norm() < 1e-12);
            assert!(got.rotation.angle_to(&want.rotation) < 1e-12);
        }
        // the base frame needs no transform, with or without '/'
        for frame in ["world", "/world"] {
            let got = ready(f.target(&target(frame, &tcp, 0), 0));
            assert_eq!(got.translation, tcp.translation);
            assert!(got.rotation.angle_to(&tcp.rotation) < 1e-15);
        }
        // an empty frame stays refused
        assert!(matches!(
            f.target(&target("", &tcp, 0), 0),
            TargetOutcome::Rejected(TargetRejection::Frame { .. })
        ));
        // a bad transform is counted, the good ones stay
        let mut bad = tf("world", "x", &t_world_table, 0);
        bad.transforms[0].transform.rotation.w = 3.0;
        let u = f.add_tf(&bad, true);
        assert_eq!((u.stored, u.refused), (0, 1));
        assert!(u.first_error.unwrap().contains("norm"));
    }

    #[test]
    fn moving_frame_at_the_stamp_and_waiting() {
        let mut f = TargetFrames::new("world");
        let pose = |t_s: f64| Isometry3::translation(0.1 * t_s, 0.0, 1.0);
        let t0 = 1_000_000_000_000u64;
        for k in 0..5u64 {
            f.add_tf(
                &tf(
                    "world",
                    "mover",
                    &pose(k as f64 * 0.1),
                    t0 + k * 100_000_000,
                ),
                false,
            );
        }
        let tcp = Isometry3::translation(0.0, 0.2, 0.0);
        // between samples: interpolated at the stamp, not the latest
        let got = ready(f.target(&target("mover", &tcp, t0 + 250_000_000), 0));
        assert!((got.translation.vector - Vector3::new(0.025, 0.2, 1.0)).norm() < 1e-12);
        // zero stamp: the latest
        let got = ready(f.target(&target("mover", &tcp, 0), 0));
        assert!((got.translation.vector - Vector3::new(0.04, 0.2, 1.0)).norm() < 1e-12);
        // after the newest sample: waits, then resolves when it arrives
        let late = t0 + 450_000_000;
        assert_eq!(
            f.target(&target("mover", &tcp, late), 1_000),
            TargetOutcome::Waiting
        );
        assert_eq!(f.poll(2_000), None);
        assert!(f.waiting());
        f.add_tf(&tf("world", "mover", &pose(0.5), t0 + 500_000_000), false);
        let got = f.poll(3_000).unwrap().unwrap();
        assert!((got.translation.vector - Vector3::new(0.045, 0.2, 1.0)).norm() < 1e-12);
        assert!(!f.waiting());
        // no newer transform: refused after the wait, also while newer
        // targets keep superseding the waiting one
        let later = t0 + 900_000_000;
        assert_eq!(
            f.target(&target("mover", &tcp, later), 0),
            TargetOutcome::Waiting
        );
        assert_eq!(
            f.target(&target("mover", &tcp, later + 1), TF_WAIT_NS / 2),
            TargetOutcome::Waiting
        );
        assert!(matches!(
            f.target(&target("mover", &tcp, later + 2), TF_WAIT_NS),
            TargetOutcome::Rejected(TargetRejection::NoTransform { .. })
        ));
        assert_eq!(
            f.target(&target("mover", &tcp, later + 3), TF_WAIT_NS + 1),
            TargetOutcome::Waiting
        );
        assert!(matches!(
            f.poll(2 * TF_WAIT_NS + 1),
            Some(Err(TargetRejection::NoTransform { .. }))
        ));
        // too old: refused at once
        assert!(matches!(
            f.target(&target("mover", &tcp, t0 - 1), 0),
            TargetOutcome::Rejected(_)
        ));
    }
}
