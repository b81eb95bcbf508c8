//! A tf2-style transform buffer: a tree of frames, each child frame with a
//! time-sorted history of its pose in its parent frame (static transforms
//! timeless), looked up through the tree to the common ancestor with
//! interpolation (lerp + slerp) between the two samples that bracket the
//! requested time.
//!
//! Storage, chaining and interpolation are the `transforms` crate's
//! [`transforms::Registry`]; this module adds tf2's behaviour where the two
//! differ, so that the ROS adapter can feed it `/tf` and `/tf_static` as they
//! come:
//! - a frame that changes parent is re-parented (tf2 stores the parent per
//!   sample), dropping that frame's own history;
//! - a frame that turns from static to dynamic (or back) starts afresh;
//! - a lookup at [`LookupTime::Latest`] uses the newest instant every edge
//!   of the chain covers (tf2's "time zero");
//! - frame names lose one leading `/` (`/world` is `world`).
//!
//! Pure: no ROS types, no clock; times are nanoseconds of whatever clock
//! stamps the transforms (ROS time). Not for the real-time thread: inserts
//! and lookups allocate.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use transforms::errors::RegistryError;
use transforms::geometry::{Quaternion as TfQuaternion, Transform, Vector3 as TfVector3};
use transforms::time::{Stamp, Timestamp};
use transforms::Registry;

/// History kept per dynamic frame, before its newest sample \[s\] (tf2's
/// default cache time).
pub const DEFAULT_HISTORY_S: f64 = 10.0;

/// When a transform is wanted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LookupTime {
    /// The newest instant the whole chain covers (tf2's time zero).
    Latest,
    /// This instant \[ns\].
    At(u64),
}

/// Why a transform could not be stored.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TfInsertError {
    /// Empty frame name, or parent = child.
    #[error("transform {parent} <- {child}: {what}")]
    BadFrames {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// What is wrong.
        what: &'static str,
    },
    /// NaN or infinity, or a quaternion far from unit norm.
    #[error("transform {parent} <- {child}: {what}")]
    BadValues {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// What is wrong.
        what: String,
    },
    /// The edge would close a loop in the tree.
    #[error("transform {parent} <- {child} would close a loop in the frame tree")]
    Cycle {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
    },
}

/// Why a lookup failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TfLookupError {
    /// No transform names this frame yet.
    #[error("frame '{0}' is unknown (no transform received for it yet)")]
    UnknownFrame(String),
    /// Both frames are known but in different trees.
    #[error("no chain of transforms connects '{target}' and '{source_frame}'")]
    Disconnected {
        /// Target frame.
        target: String,
        /// Source frame.
        source_frame: String,
    },
    /// The time asked for is after the newest sample of an edge on the chain
    /// (a later transform may still arrive).
    #[error(
        "transform of '{frame}' at {requested_ns} ns not received yet (newest {newest_ns} ns)"
    )]
    NotYet {
        /// The edge's child frame.
        frame: String,
        /// The time asked for \[ns\].
        requested_ns: u64,
        /// That edge's newest sample \[ns\].
        newest_ns: u64,
    },
    /// The time asked for is before the oldest sample kept (or the edge has
    /// no sample at all).
    #[error("transform of '{frame}' at {requested_ns} ns no longer (or never) in the buffer")]
    TooOld {
        /// The edge's child frame.
        frame: String,
        /// The time asked for \[ns\].
        requested_ns: u64,
    },
    /// The edges of the chain cover no common instant.
    #[error("the transforms between '{target}' and '{source_frame}' cover no common instant")]
    NoCommonTime {
        /// Target frame.
        target: String,
        /// Source frame.
        source_frame: String,
    },
    /// Composing or interpolating failed (overflow).
    #[error("transform {target} <- {source_frame}: {what}")]
    Numeric {
        /// Target frame.
        target: String,
        /// Source frame.
        source_frame: String,
        /// What failed.
        what: String,
    },
}

impl TfLookupError {
    /// Whether waiting for newer transforms may make the lookup succeed.
    pub fn may_resolve_later(&self) -> bool {
        matches!(
            self,
            TfLookupError::UnknownFrame(_)
                | TfLookupError::Disconnected { .. }
                | TfLookupError::NotYet { .. }
                | TfLookupError::NoCommonTime { .. }
        )
    }
}

/// `frame` without one leading `/` (tf2 frame ids carry none).
pub fn frame_name(frame: &str) -> &str {
    frame.strip_prefix('/').unwrap_or(frame)
}

/// The frame tree with its history.
#[derive(Debug)]
pub struct TransformBuffer {
    registry: Registry,
}

impl Default for TransformBuffer {
    fn default() -> Self {
        Self::new(DEFAULT_HISTORY_S)
    }
}

fn to_tf(t: &Isometry3<f64>) -> (TfVector3, TfQuaternion) {
    let v = t.translation.vector;
    let q = t.rotation.quaternion();
    (
        TfVector3::new(v.x, v.y, v.z),
        TfQuaternion::from_wxyz(q.w, q.i, q.j, q.k),
    )
}

fn from_tf(t: &Transform) -> Isometry3<f64> {
    let v = t.translation();
    let q = t.rotation();
    Isometry3::from_parts(
        Translation3::new(v.x, v.y, v.z),
        // composition can drift the norm by rounding: renormalize
        UnitQuaternion::new_normalize(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

impl TransformBuffer {
    /// An empty buffer keeping `history_s` \[s\] (> 0) of each dynamic frame.
    pub fn new(history_s: f64) -> Self {
        let age = std::time::Duration::from_secs_f64(history_s.max(0.0));
        TransformBuffer {
            registry: Registry::with_max_age(age),
        }
    }

    /// Stores `t_parent_child` (the child frame's pose in the parent frame),
    /// static when `stamp_ns` is `None`, else a sample at that time \[ns\].
    /// A sample at an already stored time replaces it.
    pub fn insert(
        &mut self,
        parent: &str,
        child: &str,
        t_parent_child: &Isometry3<f64>,
        stamp_ns: Option<u64>,
    ) -> Result<(), TfInsertError> {
        let (parent, child) = (frame_name(parent), frame_name(child));
        let frames = |what| TfInsertError::BadFrames {
            parent: parent.into(),
            child: child.into(),
            what,
        };
        if parent.is_empty() || child.is_empty() {
            return Err(frames("empty frame name"));
        }
        if parent == child {
            return Err(frames("a frame cannot be its own parent"));
        }
        let (v, q) = to_tf(t_parent_child);
        let stamp = match stamp_ns {
            None => Stamp::Static,
            Some(ns) => Stamp::At(Timestamp::from_nanos(ns)),
        };
        let make = || {
            Transform::new(parent, child, v, q, stamp).map_err(|e| TfInsertError::BadValues {
                parent: parent.into(),
                child: child.into(),
                what: e.to_string(),
            })
        };
        match self.registry.add_transform(make()?) {
            Ok(()) => Ok(()),
            Err(RegistryError::ReparentingNotSupported { .. }) => self
                .registry
                .reparent_frame(make()?)
                .map_err(|e| self.insert_error(parent, child, e)),
            Err(RegistryError::StaticDynamicConflict) => {
                self.registry.remove_frame(child);
                self.registry
                    .add_transform(make()?)
                    .map_err(|e| self.insert_error(parent, child, e))
            }
            Err(e) => Err(self.insert_error(parent, child, e)),
        }
    }

    fn insert_error(&self, parent: &str, child: &str, e: RegistryError) -> TfInsertError {
        match e {
            RegistryError::CycleDetected => TfInsertError::Cycle {
                parent: parent.into(),
                child: child.into(),
            },
            other => TfInsertError::BadValues {
                parent: parent.into(),
                child: child.into(),
                what: other.to_string(),
            },
        }
    }

    /// `t_target_source`: the pose of `source` in `target` at `time`, which
    /// maps `source` coordinates into `target` ones. Equal frames give the
    /// identity, known or not.
    pub fn lookup(
        &self,
        target: &str,
        source: &str,
        time: LookupTime,
    ) -> Result<Isometry3<f64>, TfLookupError> {
        let (target, source) = (frame_name(target), frame_name(source));
        if target == source {
            return Ok(Isometry3::identity());
        }
        let at = match time {
            LookupTime::At(ns) => Timestamp::from_nanos(ns),
            LookupTime::Latest => match self.registry.latest_common_time(target, source) {
                Ok(Stamp::At(t)) => t,
                // all static: any instant
                Ok(Stamp::Static) => Timestamp::from_nanos(0),
                Err(e) => return Err(lookup_error(target, source, e)),
            },
        };
        self.registry
            .get_transform(target, source, at)
            .map(|t| from_tf(&t))
            .map_err(|e| lookup_error(target, source, e))
    }
}

fn lookup_error(target: &str, source: &str, e: RegistryError) -> TfLookupError {
    match e {
        RegistryError::UnknownFrame(f) => TfLookupError::UnknownFrame(f),
        RegistryError::Disconnected { .. } => TfLookupError::Disconnected {
            target: target.into(),
            source_frame: source.into(),
        },
        RegistryError::NotFoundAt {
            frame,
            requested,
            covered,
            ..
        } => match covered {
            Some((_, end)) if requested > end => TfLookupError::NotYet {
                frame,
                requested_ns: requested.as_nanos(),
                newest_ns: end.as_nanos(),
            },
            _ => TfLookupError::TooOld {
                frame,
                requested_ns: requested.as_nanos(),
            },
        },
        RegistryError::NoCommonTime { .. } => TfLookupError::NoCommonTime {
            target: target.into(),
            source_frame: source.into(),
        },
        other => TfLookupError::Numeric {
            target: target.into(),
            source_frame: source.into(),
            what: other.to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Unit, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_iso(rng: &mut ChaCha8Rng) -> Isometry3<f64> {
        let v = Vector3::new(
            rng.gen_range(-2.0..2.0),
            rng.gen_range(-2.0..2.0),
            rng.gen_range(-2.0..2.0),
        );
        let q = UnitQuaternion::new_normalize(Quaternion::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ));
        Isometry3::from_parts(Translation3::from(v), q)
    }

    fn close(a: &Isometry3<f64>, b: &Isometry3<f64>, tol: f64) -> bool {
        (a.translation.vector - b.translation.vector).norm() < tol
            && a.rotation.angle_to(&b.rotation) < tol
    }

    /// A random tree: frame i > 0 hangs from a random earlier frame.
    #[test]
    fn chains_match_direct_composition_of_random_static_transforms() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..50 {
            let n = 8;
            let mut parent = vec![0usize; n];
            let mut t_parent = vec![Isometry3::identity(); n];
            let mut buf = TransformBuffer::default();
            for i in 1..n {
                parent[i] = rng.gen_range(0..i);
                t_parent[i] = random_iso(&mut rng);
                let p = format!("f{}", parent[i]);
                // both spellings of a name must be one frame
                let p = if rng.gen_bool(0.3) {
                    format!("/{p}")
                } else {
                    p
                };
                buf.insert(&p, &format!("f{i}"), &t_parent[i], None)
                    .unwrap();
            }
            // root pose of each frame by direct composition
            let t_root = |mut i: usize| {
                let mut t = Isometry3::identity();
                while i != 0 {
                    t = t_parent[i] * t;
                    i = parent[i];
                }
                t
            };
            for _ in 0..20 {
                let (a, b) = (rng.gen_range(0..n), rng.gen_range(0..n));
                let want = t_root(a).inverse() * t_root(b);
                for time in [LookupTime::Latest, LookupTime::At(123_456_789)] {
                    let got = buf
                        .lookup(&format!("f{a}"), &format!("/f{b}"), time)
                        .unwrap();
                    assert!(close(&got, &want, 1e-12), "f{a} <- f{b}: {got} vs {want}");
                }
            }
        }
    }

    /// A frame moving at constant linear and angular velocity: lerp + slerp
    /// between bracketing samples are exact, so a lookup at any instant
    /// between samples must give the motion's own pose there.
    #[test]
    fn interpolates_between_bracketing_samples() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..20 {
            let t_world_table = random_iso(&mut rng);
            let start = random_iso(&mut rng);
            let v = Vector3::new(rng.gen_range(-1.0..1.0), 0.3, -0.2);
            let axis = Unit::new_normalize(Vector3::new(0.2, rng.gen_range(-1.0..1.0), 0.9));
            let w = rng.gen_range(-1.0..1.0);
            let pose = |t_s: f64| {
                Isometry3::from_parts(
                    Translation3::from(start.translation.vector + v * t_s),
                    UnitQuaternion::from_axis_angle(&axis, w * t_s) * start.rotation,
                )
            };
            let t_mover_cam = random_iso(&mut rng);
            let mut buf = TransformBuffer::default();
            buf.insert("world", "table", &t_world_table, None).unwrap();
            buf.insert("mover", "cam", &t_mover_cam, None).unwrap();
            let t0 = 1_000_000_000_000u64;
            for k in 0..30u64 {
                let t = t0 + k * 100_000_000; // 10 Hz
                buf.insert("table", "mover", &pose(k as f64 * 0.1), Some(t))
                    .unwrap();
            }
            for _ in 0..20 {
                let dt_s: f64 = rng.gen_range(0.0..2.9);
                let at = t0 + (dt_s * 1e9).round() as u64;
                let t_s = (at - t0) as f64 * 1e-9;
                let want = t_world_table * pose(t_s) * t_mover_cam;
                let got = buf.lookup("world", "cam", LookupTime::At(at)).unwrap();
                assert!(close(&got, &want, 1e-9), "at {t_s}: {got} vs {want}");
                // and the inverse direction
                let inv = buf.lookup("cam", "world", LookupTime::At(at)).unwrap();
                assert!(close(&inv, &want.inverse(), 1e-9));
            }
            // latest: the newest sample
            let got = buf.lookup("world", "cam", LookupTime::Latest).unwrap();
            assert!(close(
                &got,
                &(t_world_table * pose(2.9) * t_mover_cam),
                1e-9
            ));
            // after the newest sample: not yet; before the oldest: too old
            let late = buf.lookup("world", "cam", LookupTime::At(t0 + 3_000_000_000));
            assert!(
                matches!(late, Err(TfLookupError::NotYet { .. })),
                "{late:?}"
            );
            assert!(late.unwrap_err().may_resolve_later());
            let early = buf.lookup("world", "cam", LookupTime::At(t0 - 1));
            assert!(
                matches!(early, Err(TfLookupError::TooOld { .. })),
                "{early:?}"
            );
            assert!(!early.unwrap_err().may_resolve_later());
        }
    }

    #[test]
    fn history_is_bounded() {
        let mut buf = TransformBuffer::new(10.0);
        let t = Isometry3::translation(1.0, 0.0, 0.0);
        for k in 0..=200u64 {
            buf.insert("world", "m", &t, Some(k * 100_000_000)).unwrap();
        }
        // newest 20 s: the first 10 s are gone, the last 10 s are there
        assert!(buf
            .lookup("world", "m", LookupTime::At(10_000_000_000))
            .is_ok());
        assert!(matches!(
            buf.lookup("world", "m", LookupTime::At(9_900_000_000)),
            Err(TfLookupError::TooOld { .. })
        ));
    }

    #[test]
    fn unknown_disconnected_and_equal_frames() {
        let mut buf = TransformBuffer::default();
        let t = Isometry3::translation(0.0, 1.0, 0.0);
        buf.insert("world", "table", &t, None).unwrap();
        buf.insert("map", "odom", &t, None).unwrap();
        assert_eq!(
            buf.lookup("world", "camera", LookupTime::Latest),
            Err(TfLookupError::UnknownFrame("camera".into()))
        );
        assert!(matches!(
            buf.lookup("world", "odom", LookupTime::Latest),
            Err(TfLookupError::Disconnected { .. })
        ));
        assert_eq!(
            buf.lookup("/world", "world", LookupTime::At(5)).unwrap(),
            Isometry3::identity()
        );
        assert_eq!(
            buf.lookup("nowhere", "/nowhere", LookupTime::Latest)
                .unwrap(),
            Isometry3::identity()
        );
    }

    #[test]
    fn reparenting_kind_changes_and_bad_input() {
        let mut buf = TransformBuffer::default();
        let a = Isometry3::translation(1.0, 0.0, 0.0);
        let b = Isometry3::translation(0.0, 2.0, 0.0);
        buf.insert("world", "cam", &a, None).unwrap();
        buf.insert("table", "cam", &b, None).unwrap(); // re-parented
        buf.insert("world", "table", &a, None).unwrap();
        let got = buf.lookup("world", "cam", LookupTime::Latest).unwrap();
        assert!(close(&got, &(a * b), 1e-12));
        // static → dynamic
        buf.insert("table", "cam", &a, Some(1_000)).unwrap();
        let got = buf.lookup("world", "cam", LookupTime::At(1_000)).unwrap();
        assert!(close(&got, &(a * a), 1e-12));
        // a loop, an empty name, a self edge are refused; the tree stays
        assert!(matches!(
            buf.insert("cam", "world", &a, None),
            Err(TfInsertError::Cycle { .. })
        ));
        assert!(buf.insert("", "x", &a, None).is_err());
        assert!(buf.insert("x", "/x", &a, None).is_err());
        let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
        assert!(matches!(
            buf.insert("world", "y", &nan, None),
            Err(TfInsertError::BadValues { .. })
        ));
        assert!(buf.lookup("world", "cam", LookupTime::At(1_000)).is_ok());
    }
}
