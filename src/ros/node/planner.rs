//! The node's `armangle-plan` thread: it replans the arm angle along the
//! path ahead ([`crate::control::receding`]) every [`REPLAN_PERIOD_NS`],
//! and hands each plan to the control thread through its triple buffer.
//! Normal scheduling: a late plan only means the follower's greedy rule
//! for a while (plans go stale after `PLAN_MAX_AGE_S`).

use crate::config::node::{NodeParams, NodeSettings};
use crate::control::horizon::LambdaPlan;
use crate::control::plan::{BlockCause, PlanEnd, PlanParams};
use crate::control::receding::{AnnouncedPath, PlanFeedback, PlanSource, Receding, StreamPair};
use crate::kinematics::{RobotModel, SweepGrid};
use crate::rt::clock::{now_ns, sleep_until_ns};
use log::warn;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Replanning period \[ns\]: 50 Hz.
pub const REPLAN_PERIOD_NS: i64 = 20_000_000;

/// What the planner thread reports for `/diagnostics`.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanStatus {
    /// Where the current plan's poses came from.
    pub source: PlanSource,
    /// The time its poses span \[s\].
    pub horizon_s: f64,
    /// When it was made \[ns, monotonic\] (0: never).
    pub made_ns: i64,
    /// Mean μ over its samples (NaN without a plan).
    pub mean_mu: f64,
    /// `none`, or where every λ path ahead is blocked and by what
    /// (e.g. `A2+ at 0.120 m ahead`).
    pub blocked_ahead: String,
    /// Plans made so far.
    pub plans: u64,
    /// Longest replanning time so far \[ns\].
    pub compute_max_ns: i64,
    /// The announced path's duration \[s\] (0 without one).
    pub path_duration_s: f64,
}

impl Default for PlanStatus {
    fn default() -> Self {
        PlanStatus {
            source: PlanSource::None,
            horizon_s: 0.0,
            made_ns: 0,
            mean_mu: f64::NAN,
            blocked_ahead: "none".into(),
            plans: 0,
            compute_max_ns: 0,
            path_duration_s: 0.0,
        }
    }
}

/// The text of a plan's blocking point: `none`, `A2+ at 0.120 m ahead`.
pub fn blocked_text(end: &PlanEnd) -> String {
    match end {
        PlanEnd::Completed => "none".into(),
        PlanEnd::Blocked { s, cause, .. } => {
            let what = match cause {
                BlockCause::JointLimit(b) => b.to_string(),
                BlockCause::Unreachable(e) => format!("unreachable ({e})"),
                BlockCause::Unlabelled => "no arm angle".into(),
            };
            format!("{what} at {s:.3} m ahead")
        }
    }
}

/// The planner thread's ends of its hand-offs.
pub struct PlannerInputs {
    /// The arm's latest cycle (written by the I/O thread).
    pub feedback: triple_buffer::Output<Option<PlanFeedback>>,
    /// The newest targets (written by the target task).
    pub stream: triple_buffer::Output<StreamPair>,
    /// The announced path, in the base frame (written by the target task).
    pub path: triple_buffer::Output<Option<Arc<AnnouncedPath>>>,
    /// The parameters in force (the λ rate cap).
    pub params: Arc<Mutex<NodeParams>>,
    /// Where the plans go (read by the control thread).
    pub plan: triple_buffer::Input<LambdaPlan>,
}

/// The other threads' ends of the planner's inputs.
pub struct PlannerFeeds {
    /// The newest targets (for the target task).
    pub stream: triple_buffer::Input<StreamPair>,
    /// The announced path (for the target task).
    pub path: triple_buffer::Input<Option<Arc<AnnouncedPath>>>,
    /// The arm's latest cycle (for the I/O thread).
    pub feedback: triple_buffer::Input<Option<PlanFeedback>>,
}

/// Starts the planner for the node's `settings`, with the parameters in
/// force in `params`, handing its plans to `plan`; returns the thread and
/// the ends its inputs are written to.
pub fn start(
    settings: &NodeSettings,
    params: Arc<Mutex<NodeParams>>,
    plan: triple_buffer::Input<LambdaPlan>,
) -> Result<(PlannerThread, PlannerFeeds), Box<dyn std::error::Error>> {
    let (stream_in, stream) = triple_buffer::triple_buffer(&StreamPair::default());
    let (path_in, path) = triple_buffer::triple_buffer(&None);
    let (feedback_in, feedback) = triple_buffer::triple_buffer(&None);
    let grid = SweepGrid::new(settings.sweep_step_rad)
        .map_err(|e| format!("sweep grid step {} rad refused", e.0))?;
    let inputs = PlannerInputs {
        feedback,
        stream,
        path,
        params,
        plan,
    };
    let thread = PlannerThread::spawn(Arc::new(settings.robot.clone()), grid, inputs)?;
    Ok((
        thread,
        PlannerFeeds {
            stream: stream_in,
            path: path_in,
            feedback: feedback_in,
        },
    ))
}

/// The running `armangle-plan` thread.
pub struct PlannerThread {
    stop: Arc<AtomicBool>,
    join: std::thread::JoinHandle<()>,
    /// Its latest report.
    pub status: Arc<Mutex<PlanStatus>>,
}

impl PlannerThread {
    /// Starts the thread for `robot` on `grid` (the follower's margin and
    /// velocity share: [`PlanParams::default`]).
    pub fn spawn(
        robot: Arc<RobotModel>,
        grid: SweepGrid,
        mut inputs: PlannerInputs,
    ) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let status = Arc::new(Mutex::new(PlanStatus::default()));
        let (stop_t, status_t) = (Arc::clone(&stop), Arc::clone(&status));
        let join = std::thread::Builder::new()
            .name("armangle-plan".into())
            .spawn(move || {
                let params = plan_params(&inputs.params);
                match Receding::new(&robot, &grid, params) {
                    Ok(mut r) => planner_loop(&robot, &mut r, &mut inputs, &status_t, &stop_t),
                    Err(e) => warn!("no planner: {e}; the greedy rule chooses the arm angle"),
                }
            })?;
        Ok(PlannerThread { stop, join, status })
    }

    /// Stops the loop and joins the thread; false if it panicked.
    pub fn stop_and_join(self) -> bool {
        self.stop.store(true, Ordering::Relaxed);
        self.join.join().is_ok()
    }
}

/// The plan parameters for the tuning in force.
fn plan_params(params: &Mutex<NodeParams>) -> PlanParams {
    let rate = params
        .lock()
        .map(|p| p.tuning().lambda_rate_max_rad_s)
        .unwrap_or(PlanParams::default().lambda_rate_max_rad_s);
    PlanParams {
        lambda_rate_max_rad_s: rate,
        ..PlanParams::default()
    }
}

/// Replans every [`REPLAN_PERIOD_NS`] until `stop`. An empty plan is
/// handed over once, when the previous one was not empty.
fn planner_loop(
    robot: &RobotModel,
    r: &mut Receding,
    inputs: &mut PlannerInputs,
    status: &Mutex<PlanStatus>,
    stop: &AtomicBool,
) {
    let mut next = now_ns();
    let mut handed_empty = true;
    let mut st = PlanStatus::default();
    while !stop.load(Ordering::Relaxed) {
        next += REPLAN_PERIOD_NS;
        let now = now_ns();
        if next < now {
            next = now + REPLAN_PERIOD_NS;
        }
        sleep_until_ns(next);
        let p = PlanParams {
            branch: r.params().branch,
            ..plan_params(&inputs.params)
        };
        if let Err(e) = r.set_params(robot, p) {
            warn!("planner parameters refused: {e}");
        }
        let fb = *inputs.feedback.read();
        let stream = *inputs.stream.read();
        let path = inputs.path.read().clone();
        let Some(fb) = fb else { continue };
        let t0 = now_ns();
        let out: &mut LambdaPlan = inputs.plan.input_buffer_mut();
        let rp = r.replan(robot, &fb, path.as_deref(), &stream, t0, out);
        let empty = out.len == 0;
        let (mean_mu, end) = (out.mean_mu, out.end);
        if !(empty && handed_empty) {
            inputs.plan.publish();
        }
        handed_empty = empty;
        st.compute_max_ns = st.compute_max_ns.max(now_ns() - t0);
        st.source = if empty { PlanSource::None } else { rp.source };
        st.path_duration_s = path.as_ref().map_or(0.0, |p| p.duration_s());
        if empty {
            st.horizon_s = 0.0;
            st.mean_mu = f64::NAN;
            st.blocked_ahead = "none".into();
        } else {
            st.plans += 1;
            st.made_ns = t0;
            st.horizon_s = rp.horizon_s;
            st.mean_mu = mean_mu;
            st.blocked_ahead = blocked_text(&end);
        }
        if let Ok(mut g) = status.lock() {
            g.clone_from(&st);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::admissible::{JointBound, LimitSide};

    #[test]
    fn blocked_points_name_the_joint() {
        assert_eq!(blocked_text(&PlanEnd::Completed), "none");
        let end = PlanEnd::Blocked {
            sample: 3,
            s: 0.12,
            cause: BlockCause::JointLimit(JointBound {
                joint: 2,
                side: LimitSide::Upper,
            }),
        };
        assert_eq!(blocked_text(&end), "A2+ at 0.120 m ahead");
    }
}
