//! The receding horizon: what the planner thread plans over, each time.
//!
//! Two sources of the path ahead, in this order:
//! - an announced path ([`AnnouncedPath`], from a `nav_msgs/Path`), when the
//!   arm's tool and the newest target are both on it: the [`PATH_HORIZON_S`]
//!   of it ahead of the tool;
//! - otherwise the target stream, extrapolated for [`STREAM_HORIZON_S`] at
//!   the twist between its two newest samples, while it moves; a plan over
//!   that guess is handed over only when the greedy rule would be trapped
//!   within it ([`HorizonPlanner::greedy_blocked_at`]), since on a guessed
//!   path the greedy peak is the better bet for μ.
//!
//! With neither (a target at rest, a stale stream, an arm not tracking) the
//! plan is empty and the follower keeps its greedy rule. [`Receding::replan`]
//! allocates nothing; [`AnnouncedPath::new`] allocates, once per message.

use crate::control::horizon::{
    extrapolate_into, HorizonPlanner, LambdaPlan, ON_PLAN_MAX_M, ROTATION_WEIGHT_M_PER_RAD,
};
use crate::control::plan::{PlanError, PlanParams, PlanSetupError, PlanSummary, Start};
use crate::kinematics::{fk, Branch, Joints, RobotModel, SweepGrid};
use nalgebra::Isometry3;

/// Spacing of an announced path's resampled poses \[s\].
pub const PATH_RESAMPLE_DT_S: f64 = 0.01;
/// Most resampled poses of an announced path (10 min at 100 Hz).
pub const PATH_MAX_SAMPLES: usize = 60_000;
/// Speed at which an announced path without stamps is timed: its poses'
/// weighted distance over this \[m/s\].
pub const UNSTAMPED_SPEED_M_S: f64 = 0.1;
/// How far ahead of the tool an announced path is planned \[s\].
pub const PATH_HORIZON_S: f64 = 2.0;
/// How far ahead the stream is extrapolated \[s\].
pub const STREAM_HORIZON_S: f64 = 1.0;
/// Spacing of the extrapolated poses \[s\].
pub const STREAM_STEP_S: f64 = 0.01;
/// A stream whose two newest samples are farther apart, or whose newest is
/// older than this, is not extrapolated \[s\].
pub const STREAM_GAP_MAX_S: f64 = 0.5;
/// A stream slower than this (position speed plus
/// [`ROTATION_WEIGHT_M_PER_RAD`]·angular speed) is at rest \[m/s\].
pub const STREAM_AT_REST_M_S: f64 = 1e-3;
/// Poses the planner is given at most per plan: the horizon at the
/// resampling or extrapolation step, and one more.
pub const HORIZON_POSES: usize = 256;

/// The weighted distance between two poses: position \[m\] plus
/// [`ROTATION_WEIGHT_M_PER_RAD`]·angle.
fn pose_distance(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
        + ROTATION_WEIGHT_M_PER_RAD * a.rotation.angle_to(&b.rotation)
}

/// Why an announced path was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AnnouncedPathError {
    /// No poses.
    #[error("the path has no poses")]
    Empty,
    /// A stamp earlier than the one before it.
    #[error("pose {index}'s stamp is earlier than the one before it")]
    TimesDecrease {
        /// The pose's index.
        index: usize,
    },
    /// Longer than [`PATH_MAX_SAMPLES`] resampled poses.
    #[error("the path lasts {duration_s:.1} s, more than {max_s:.0} s")]
    TooLong {
        /// Its duration \[s\].
        duration_s: f64,
        /// The longest accepted \[s\].
        max_s: f64,
    },
    /// A NaN or infinite pose or stamp.
    #[error("the path has a NaN or infinite pose or stamp")]
    NonFinite,
}

/// A path the target stream will run along, in the base frame, resampled
/// every [`PATH_RESAMPLE_DT_S`] of its timing.
#[derive(Clone, Debug)]
pub struct AnnouncedPath {
    poses: Vec<Isometry3<f64>>,
}

impl AnnouncedPath {
    /// The path through `poses` (TCP in the base frame) at `stamps_s` (any
    /// origin, non-decreasing), or timed at [`UNSTAMPED_SPEED_M_S`] without
    /// stamps; linear in position and spherical in orientation between
    /// poses. Allocates.
    pub fn new(
        poses: &[Isometry3<f64>],
        stamps_s: Option<&[f64]>,
    ) -> Result<Self, AnnouncedPathError> {
        let Some(first) = poses.first() else {
            return Err(AnnouncedPathError::Empty);
        };
        let finite = |p: &Isometry3<f64>| {
            p.translation.vector.iter().all(|v| v.is_finite())
                && p.rotation.coords.iter().all(|v| v.is_finite())
        };
        if !poses.iter().all(finite) {
            return Err(AnnouncedPathError::NonFinite);
        }
        let mut t_s = Vec::with_capacity(poses.len());
        match stamps_s {
            Some(st) if st.len() == poses.len() => {
                for (k, s) in st.iter().enumerate() {
                    if !s.is_finite() {
                        return Err(AnnouncedPathError::NonFinite);
                    }
                    if k > 0 && *s < st[k - 1] {
                        return Err(AnnouncedPathError::TimesDecrease { index: k });
                    }
                    t_s.push(s - st[0]);
                }
            }
            _ => {
                let mut t = 0.0;
                t_s.push(0.0);
                for w in poses.windows(2) {
                    t += pose_distance(&w[0], &w[1]) / UNSTAMPED_SPEED_M_S;
                    t_s.push(t);
                }
            }
        }
        let duration_s = t_s.last().copied().unwrap_or(0.0);
        let n = (duration_s / PATH_RESAMPLE_DT_S).ceil() as usize + 1;
        if n > PATH_MAX_SAMPLES {
            return Err(AnnouncedPathError::TooLong {
                duration_s,
                max_s: (PATH_MAX_SAMPLES - 1) as f64 * PATH_RESAMPLE_DT_S,
            });
        }
        let mut out = Vec::with_capacity(n);
        let mut j = 0usize;
        for k in 0..n {
            let t = (k as f64 * PATH_RESAMPLE_DT_S).min(duration_s);
            // the last pose at a time wins over earlier ones with that stamp
            while j + 1 < t_s.len() && t_s[j + 1] <= t {
                j += 1;
            }
            let pose = match (poses.get(j), poses.get(j + 1)) {
                (Some(a), Some(b)) if t_s[j + 1] > t_s[j] => {
                    let u = (t - t_s[j]) / (t_s[j + 1] - t_s[j]);
                    // opposite orientations have no one slerp: the nearer pose
                    a.try_lerp_slerp(b, u, 1e-12)
                        .unwrap_or(if u < 0.5 { *a } else { *b })
                }
                (Some(a), _) => *a,
                _ => *first,
            };
            out.push(pose);
        }
        Ok(AnnouncedPath { poses: out })
    }

    /// Number of resampled poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether it has no poses (never, once built).
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Its duration \[s\].
    pub fn duration_s(&self) -> f64 {
        self.poses.len().saturating_sub(1) as f64 * PATH_RESAMPLE_DT_S
    }

    /// The resampled pose `k`.
    pub fn pose(&self, k: usize) -> Option<&Isometry3<f64>> {
        self.poses.get(k)
    }

    /// The resampled pose nearest to `pose` by the weighted distance, and
    /// that distance \[m\]: searched from `hint` over the next 5 s and the
    /// 0.5 s before, then over the whole path if that finds nothing within
    /// [`ON_PLAN_MAX_M`]. No alloc.
    pub fn nearest(&self, pose: &Isometry3<f64>, hint: Option<usize>) -> (usize, f64) {
        let scan = |lo: usize, hi: usize| {
            let mut best = (lo, f64::INFINITY);
            for (k, p) in self.poses.iter().enumerate().take(hi).skip(lo) {
                let d = pose_distance(p, pose);
                if d < best.1 {
                    best = (k, d);
                }
            }
            best
        };
        let n = self.poses.len();
        if let Some(h) = hint.filter(|&h| h < n) {
            let found = scan(h.saturating_sub(50), (h + 501).min(n));
            if found.1 <= ON_PLAN_MAX_M {
                return found;
            }
        }
        scan(0, n)
    }
}

/// One target of the stream, as the controller received it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamSample {
    /// TCP pose in the base frame.
    pub pose: Isometry3<f64>,
    /// When it arrived \[ns, the controller's clock\].
    pub received_ns: i64,
    /// Its sequence number.
    pub seq: u64,
}

/// The newest two targets of the stream, as the controller got them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamPair {
    /// The newest.
    pub newest: Option<StreamSample>,
    /// The one before it.
    pub previous: Option<StreamSample>,
}

impl StreamPair {
    /// The pair after `s` arrived.
    pub fn push(&self, s: StreamSample) -> StreamPair {
        StreamPair {
            newest: Some(s),
            previous: self.newest,
        }
    }
}

/// What the planner needs of the arm's latest cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanFeedback {
    /// The latest command \[rad\] (`None` before the first).
    pub command_rad: Option<Joints>,
    /// Its arm angle λ \[rad\].
    pub lambda_rad: f64,
    /// The locked branch.
    pub branch: Branch,
    /// Whether the follower tracks a path (not holding, not repositioning).
    pub tracking: bool,
}

impl PlanFeedback {
    /// What the planner needs of a cycle's output.
    pub fn from_output(o: &crate::control::CycleOutput) -> Self {
        PlanFeedback {
            command_rad: o.command_rad,
            lambda_rad: o.lambda_rad,
            branch: o.branch,
            tracking: o.state == crate::control::ControlState::Tracking
                && o.tracking.mode != crate::control::TrackingMode::Repositioning,
        }
    }
}

/// Where a plan's poses came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanSource {
    /// No plan: the follower's greedy rule.
    None,
    /// The announced path.
    Path,
    /// The extrapolated stream.
    Stream,
}

impl PlanSource {
    /// `none`, `path` or `stream`.
    pub fn name(&self) -> &'static str {
        match self {
            PlanSource::None => "none",
            PlanSource::Path => "path",
            PlanSource::Stream => "stream",
        }
    }
}

/// What one [`Receding::replan`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Replan {
    /// Where the poses came from (`None`: no poses to plan over).
    pub source: PlanSource,
    /// The time the poses span \[s\].
    pub horizon_s: f64,
    /// The planner's result (`None` without poses).
    pub result: Option<Result<PlanSummary, PlanError>>,
    /// Planned over the stream but emptied: the greedy rule gets through.
    pub withheld: bool,
}

/// The planner thread's state: the horizon planner and the poses of one
/// horizon, allocated once.
#[derive(Clone, Debug)]
pub struct Receding {
    planner: HorizonPlanner,
    grid: SweepGrid,
    params: PlanParams,
    poses: Box<[Isometry3<f64>; HORIZON_POSES]>,
    times_s: Box<[f64; HORIZON_POSES]>,
    /// The announced path's sample nearest to the tool last time.
    tool_hint: Option<usize>,
    target_hint: Option<usize>,
    /// γ_ref hint of the forward kinematics.
    gamma_hint_rad: f64,
}

impl Receding {
    /// A receding horizon for `robot` on `grid` (allocates its tables).
    pub fn new(
        robot: &RobotModel,
        grid: &SweepGrid,
        params: PlanParams,
    ) -> Result<Self, PlanSetupError> {
        Ok(Receding {
            planner: HorizonPlanner::new(robot, grid, params)?,
            grid: grid.clone(),
            params,
            poses: Box::new([Isometry3::identity(); HORIZON_POSES]),
            times_s: Box::new([0.0; HORIZON_POSES]),
            tool_hint: None,
            target_hint: None,
            gamma_hint_rad: 0.0,
        })
    }

    /// The parameters it plans with.
    pub fn params(&self) -> &PlanParams {
        &self.params
    }

    /// Plans with `params` from now on (rebuilds the planner's tables, so
    /// it allocates, when they change).
    pub fn set_params(
        &mut self,
        robot: &RobotModel,
        params: PlanParams,
    ) -> Result<(), PlanSetupError> {
        if params != self.params {
            self.planner = HorizonPlanner::new(robot, &self.grid, params)?;
            self.params = params;
        }
        Ok(())
    }

    /// Replans into `out` at `now_ns`: over the announced `path` ahead of
    /// the tool when the tool and the newest target are on it, else over
    /// the extrapolated `stream` while it moves (emptied again, `withheld`,
    /// unless the greedy rule would be trapped within it), else an empty
    /// plan (`out.len == 0`). Plans on the feedback's branch from its λ. Allocates only when the branch changes.
    pub fn replan(
        &mut self,
        robot: &RobotModel,
        fb: &PlanFeedback,
        path: Option<&AnnouncedPath>,
        stream: &StreamPair,
        now_ns: i64,
        out: &mut LambdaPlan,
    ) -> Replan {
        let (newest, previous) = (stream.newest.as_ref(), stream.previous.as_ref());
        let none = Replan {
            source: PlanSource::None,
            horizon_s: 0.0,
            result: None,
            withheld: false,
        };
        out.len = 0;
        out.id = 0;
        let (Some(q), true, true) = (fb.command_rad, fb.tracking, fb.lambda_rad.is_finite()) else {
            return none;
        };
        if fb.branch != self.params.branch {
            let p = PlanParams {
                branch: fb.branch,
                ..self.params
            };
            if self.set_params(robot, p).is_err() {
                return none;
            }
        }
        let Ok(arm) = fk(robot, &q, self.gamma_hint_rad) else {
            return none;
        };
        self.gamma_hint_rad = arm.params.gamma_ref_rad;
        let (source, n) = match self.path_ahead(path, &arm.t_base_tcp, newest) {
            Some(n) => (PlanSource::Path, n),
            None => match self.stream_ahead(newest, previous, now_ns) {
                Some(n) => (PlanSource::Stream, n),
                None => return none,
            },
        };
        let (Some(poses), Some(times)) = (self.poses.get(..n), self.times_s.get(..n)) else {
            return none;
        };
        let result = self.planner.plan(
            robot,
            poses,
            times,
            Start::Lambda(fb.lambda_rad),
            now_ns,
            out,
        );
        if result.is_err() {
            out.len = 0;
        }
        // a guessed future is worth following only to escape a trap the
        // greedy rule would walk into; otherwise its μ is the greedy's to lose
        let withheld =
            source == PlanSource::Stream && self.planner.greedy_blocked_at(fb.lambda_rad).is_none();
        if withheld {
            out.len = 0;
            out.id = 0;
        }
        Replan {
            source,
            horizon_s: times.last().copied().unwrap_or(0.0),
            result: Some(result),
            withheld,
        }
    }

    /// Fills the horizon from the announced path ahead of `tool`; how many
    /// poses, or `None` when the tool or the newest target is off it.
    fn path_ahead(
        &mut self,
        path: Option<&AnnouncedPath>,
        tool: &Isometry3<f64>,
        newest: Option<&StreamSample>,
    ) -> Option<usize> {
        let path = path?;
        let (k0, d) = path.nearest(tool, self.tool_hint);
        let on_path = d <= ON_PLAN_MAX_M;
        self.tool_hint = on_path.then_some(k0);
        let (kt, dt) = path.nearest(&newest?.pose, self.target_hint);
        self.target_hint = (dt <= ON_PLAN_MAX_M).then_some(kt);
        if !on_path || dt > ON_PLAN_MAX_M {
            return None;
        }
        let steps = (PATH_HORIZON_S / PATH_RESAMPLE_DT_S).round() as usize + 1;
        let mut n = 0;
        for (i, k) in (k0..path.len()).take(steps.min(HORIZON_POSES)).enumerate() {
            self.poses[i] = *path.pose(k)?;
            self.times_s[i] = i as f64 * PATH_RESAMPLE_DT_S;
            n = i + 1;
        }
        (n > 0).then_some(n)
    }

    /// Fills the horizon from the stream extrapolated at its newest twist;
    /// how many poses, or `None` when it rests, has a gap or went stale.
    fn stream_ahead(
        &mut self,
        newest: Option<&StreamSample>,
        previous: Option<&StreamSample>,
        now_ns: i64,
    ) -> Option<usize> {
        let (a, b) = (newest?, previous?);
        let dt_s = (a.received_ns - b.received_ns) as f64 * 1e-9;
        let age_s = (now_ns - a.received_ns) as f64 * 1e-9;
        if !(dt_s > 0.0 && dt_s <= STREAM_GAP_MAX_S && age_s <= STREAM_GAP_MAX_S) {
            return None;
        }
        if pose_distance(&a.pose, &b.pose) / dt_s < STREAM_AT_REST_M_S {
            return None;
        }
        let n = extrapolate_into(
            &a.pose,
            &b.pose,
            dt_s,
            STREAM_HORIZON_S,
            STREAM_STEP_S,
            &mut self.poses[..],
            &mut self.times_s[..],
        );
        (n > 0).then_some(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::ik;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, yaw),
        )
    }

    #[test]
    fn an_announced_path_is_resampled_at_its_stamps() {
        let a = pose(0.5, 0.0, 0.4, 0.0);
        let b = pose(0.5, 0.2, 0.4, 0.4);
        let p = AnnouncedPath::new(&[a, b], Some(&[10.0, 11.0])).unwrap();
        assert_eq!(p.len(), 101);
        assert!((p.duration_s() - 1.0).abs() < 1e-12);
        let mid = p.pose(50).unwrap();
        assert!((mid.translation.vector - Vector3::new(0.5, 0.1, 0.4)).norm() < 1e-12);
        assert!((mid.rotation.angle_to(&a.rotation) - 0.2).abs() < 1e-9);
        assert_eq!(p.nearest(&pose(0.5, 0.149, 0.4, 0.3), None).0, 75);
        // the hint's window finds the same sample
        assert_eq!(p.nearest(&pose(0.5, 0.149, 0.4, 0.3), Some(70)).0, 75);
    }

    #[test]
    fn an_unstamped_path_is_timed_by_its_length() {
        let p = AnnouncedPath::new(&[pose(0.5, 0.0, 0.4, 0.0), pose(0.5, 0.1, 0.4, 0.0)], None)
            .unwrap();
        assert!((p.duration_s() - 1.0).abs() < 1e-12, "{}", p.duration_s());
    }

    #[test]
    fn bad_paths_are_refused() {
        let a = pose(0.5, 0.0, 0.4, 0.0);
        assert_eq!(
            AnnouncedPath::new(&[], None).unwrap_err(),
            AnnouncedPathError::Empty
        );
        assert_eq!(
            AnnouncedPath::new(&[a, a], Some(&[1.0, 0.5])).unwrap_err(),
            AnnouncedPathError::TimesDecrease { index: 1 }
        );
        assert!(matches!(
            AnnouncedPath::new(&[a, a], Some(&[0.0, 1e6])).unwrap_err(),
            AnnouncedPathError::TooLong { .. }
        ));
        assert_eq!(
            AnnouncedPath::new(&[a, a], Some(&[0.0, f64::NAN])).unwrap_err(),
            AnnouncedPathError::NonFinite
        );
    }

    /// An arm on `p` at its global μ peak (the plan of one sample, from any λ).
    fn feedback(robot: &RobotModel, p: &Isometry3<f64>) -> PlanFeedback {
        let grid = SweepGrid::one_degree();
        let mut h = HorizonPlanner::new(robot, &grid, PlanParams::default()).unwrap();
        let mut plan = LambdaPlan::default();
        h.plan(robot, &[*p], &[0.0], Start::Free, 0, &mut plan)
            .unwrap();
        let lambda = plan.lambda_rad[0];
        let proj = crate::kinematics::project(robot, p, 0.0).unwrap();
        let q = ik(robot, &proj, lambda, Branch::STANDARD).unwrap();
        PlanFeedback {
            command_rad: Some(q),
            lambda_rad: lambda,
            branch: Branch::STANDARD,
            tracking: true,
        }
    }

    #[test]
    fn the_pair_keeps_the_newest_two() {
        let s = |seq| StreamSample {
            pose: nalgebra::Isometry3::identity(),
            received_ns: seq as i64,
            seq,
        };
        let p = StreamPair::default().push(s(1)).push(s(2)).push(s(3));
        assert_eq!(p.newest.map(|x| x.seq), Some(3));
        assert_eq!(p.previous.map(|x| x.seq), Some(2));
    }

    #[test]
    fn replan_takes_the_path_the_stream_the_rest_in_that_order() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let grid = SweepGrid::one_degree();
        let mut r = Receding::new(&robot, &grid, PlanParams::default()).unwrap();
        let mut plan = LambdaPlan::default();
        let a = pose(0.5, -0.1, 0.4, 0.0);
        let b = pose(0.5, 0.3, 0.4, 0.0);
        let fb = feedback(&robot, &a);
        let path = AnnouncedPath::new(&[a, b], Some(&[0.0, 4.0])).unwrap();
        let s = |p: Isometry3<f64>, ms: i64, seq| StreamSample {
            pose: p,
            received_ns: ms * 1_000_000,
            seq,
        };
        let newest = s(pose(0.5, -0.099, 0.4, 0.0), 1010, 2);
        let previous = s(a, 1000, 1);
        let now = 1_015_000_000;
        let out = r.replan(
            &robot,
            &fb,
            Some(&path),
            &StreamPair {
                newest: Some(newest),
                previous: Some(previous),
            },
            now,
            &mut plan,
        );
        assert_eq!(out.source, PlanSource::Path);
        assert!((out.horizon_s - PATH_HORIZON_S).abs() < 1e-9, "{out:?}");
        assert!(matches!(out.result, Some(Ok(_))));
        assert!(plan.len > 10 && plan.made_ns == now);
        // the plan starts at the arm's λ (the nearest admissible cell)
        assert!(
            (plan.lambda_rad[0] - fb.lambda_rad).abs() <= 1f64.to_radians(),
            "{}",
            plan.lambda_rad[0]
        );
        // a target off the announced path: the stream instead, planned but
        // not handed over while the greedy rule gets through the horizon
        let away = s(pose(0.6, 0.0, 0.4, 0.0), 1010, 2);
        let away_prev = s(pose(0.599, 0.0, 0.4, 0.0), 1000, 1);
        let out = r.replan(
            &robot,
            &fb,
            Some(&path),
            &StreamPair {
                newest: Some(away),
                previous: Some(away_prev),
            },
            now,
            &mut plan,
        );
        assert_eq!(
            (out.source, out.withheld, plan.len),
            (PlanSource::Stream, true, 0)
        );
        assert_eq!(r.planner.greedy_blocked_at(fb.lambda_rad), None);
        assert!(r.planner.min_sample_dt_s() > 0.0);
        // a stream at rest, or stale: no plan
        let out = r.replan(
            &robot,
            &fb,
            None,
            &StreamPair {
                newest: Some(previous),
                previous: Some(previous),
            },
            now,
            &mut plan,
        );
        assert_eq!((out.source, plan.len), (PlanSource::None, 0));
        let late = now + 600_000_000;
        let out = r.replan(
            &robot,
            &fb,
            None,
            &StreamPair {
                newest: Some(away),
                previous: Some(away_prev),
            },
            late,
            &mut plan,
        );
        assert_eq!((out.source, plan.len), (PlanSource::None, 0));
        // an arm that does not track: no plan
        let idle = PlanFeedback {
            tracking: false,
            ..fb
        };
        let out = r.replan(
            &robot,
            &idle,
            Some(&path),
            &StreamPair {
                newest: Some(newest),
                previous: Some(previous),
            },
            now,
            &mut plan,
        );
        assert_eq!((out.source, plan.len), (PlanSource::None, 0));
    }
}
