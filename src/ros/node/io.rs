//! The node's `armangle-io` thread: it drains every cycle record of the
//! control thread, woken by its doorbell, publishes each command at once,
//! and the telemetry, the null-space profile, `~/markers` and
//! `/diagnostics` at their own rates.

use super::control::ControlThread;
use super::counters::Counters;
use super::diagnostics::{self, IoCounts, STALL_NS};
use super::planner::PlanStatus;
use crate::config::node::NodeSettings;
use crate::control::receding::PlanFeedback;
use crate::control::{ControlState, HoldReason, TargetSample};
use crate::kinematics::{project, RobotModel};
use crate::ros::convert;
use crate::ros::messages::{
    DiagnosticArray, Float64, Float64MultiArray, JointTrajectory, MarkerArray,
};
use crate::ros::Throttle;
use crate::rt::clock::now_ns;
use crate::rt::doorbell::Doorbell;
use crate::rt::handoff::{CycleRecord, ProfileSnapshot};
use crate::rt::timing::TimingStats;
use crate::viz;
use log::warn;
use ros2_client::Publisher;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Longest sleep of the I/O thread \[ns\] between rings of the control
/// thread's doorbell (one per cycle): it still notices a stalled control
/// thread and keeps its own publish schedule.
pub const IO_IDLE_NS: i64 = 2_000_000;
/// Lifetime of the `~/markers` markers, in publish periods: they vanish that
/// long after the last message (node stopped), and never flicker in between.
pub const MARKER_LIFETIME_PERIODS: f64 = 10.0;

/// The publishers the I/O thread owns.
pub struct Outputs {
    /// Commands as `Float64MultiArray` (one of the two command publishers).
    pub commands_array: Option<Publisher<Float64MultiArray>>,
    /// Commands as `JointTrajectory`.
    pub commands_traj: Option<Publisher<JointTrajectory>>,
    /// `/diagnostics`.
    pub diagnostics: Publisher<DiagnosticArray>,
    /// The arm angle λ \[rad\].
    pub arm_angle: Publisher<Float64>,
    /// The manipulability μ.
    pub manipulability: Publisher<Float64>,
    /// The tracking error.
    pub tracking_error: Publisher<Float64MultiArray>,
    /// The null-space profile μ(λ).
    pub profile: Publisher<Float64MultiArray>,
    /// `~/markers`.
    pub markers: Publisher<MarkerArray>,
}

/// Static facts the I/O thread reports.
pub struct IoContext {
    /// The robot's joint names, A1..A7.
    pub joint_names: [String; 7],
    /// The robot's name (the diagnostics' hardware id).
    pub robot_name: String,
    /// The control period \[s\].
    pub cycle_period_s: f64,
    /// The sweep grid's first arm angle \[rad\].
    pub grid_start_rad: f64,
    /// The sweep grid's step \[rad\].
    pub grid_step_rad: f64,
    /// The sweep grid's number of points.
    pub grid_len: usize,
    /// Publish period of the telemetry \[ns\].
    pub telemetry_period_ns: i64,
    /// Publish period of the profile \[ns\].
    pub profile_period_ns: i64,
    /// Publish period of `/diagnostics` \[ns\].
    pub diagnostics_period_ns: i64,
    /// Publish period of `~/markers` \[ns\].
    pub markers_period_ns: i64,
    /// The `realtime` diagnostics value.
    pub realtime: String,
    /// The robot model (joint directions, markers).
    pub robot: Arc<RobotModel>,
    /// The frame of the markers.
    pub base_frame: String,
    /// The name of our `/diagnostics` status.
    pub status_name: String,
}

impl IoContext {
    /// The facts of `settings` and of the started `control` thread, with
    /// `status_name` as the name of the `/diagnostics` status.
    pub fn new(settings: &NodeSettings, control: &ControlThread, status_name: String) -> Self {
        IoContext {
            joint_names: settings.robot.joint_names.clone(),
            robot_name: settings.robot.name.clone(),
            cycle_period_s: settings.safety.cycle_period_s,
            grid_start_rad: control.grid_start_rad,
            grid_step_rad: control.grid_step_rad,
            grid_len: control.grid_len,
            telemetry_period_ns: (1e9 / settings.telemetry_rate_hz) as i64,
            profile_period_ns: (1e9 / settings.profile_rate_hz) as i64,
            diagnostics_period_ns: (1e9 / settings.diagnostics_rate_hz) as i64,
            markers_period_ns: (1e9 / settings.markers_rate_hz) as i64,
            realtime: control.realtime.clone(),
            robot: Arc::new(settings.robot.clone()),
            base_frame: settings.base_frame.clone(),
            status_name,
        }
    }
}

/// The I/O thread's ends of the hand-offs.
pub struct IoRing {
    /// Every cycle's record.
    pub records: rtrb::Consumer<CycleRecord>,
    /// The latest null-space profile.
    pub profile: triple_buffer::Output<ProfileSnapshot>,
    /// The latest timing statistics.
    pub timing: triple_buffer::Output<TimingStats>,
    /// The latest valid target (a copy of what the control thread gets).
    pub target: triple_buffer::Output<Option<TargetSample>>,
    /// The planner's view of the latest cycle.
    pub feedback: triple_buffer::Input<Option<PlanFeedback>>,
    /// The planner's latest report.
    pub plan_status: Arc<std::sync::Mutex<PlanStatus>>,
}

/// Draws the null space of `target` for `~/markers`: the scene of
/// [`viz::build_scene`] (circle coloured by the latest `profile`, λ goal and
/// global optimum of `rec`) while tracking, else just the commanded arm. The
/// target is projected with `gamma_hint` (the last γ_ref, used only with the
/// wrist on the base axis), which is updated. `None` without a command.
pub fn markers_message(
    ctx: &IoContext,
    rec: &CycleRecord,
    target: Option<&TargetSample>,
    profile: &[(f64, f64)],
    gamma_hint: &mut f64,
) -> Option<MarkerArray> {
    let o = &rec.output;
    let q = o.command_rad?;
    let f = convert::MarkerFrame {
        frame_id: ctx.base_frame.clone(),
        stamp: convert::stamp_now(),
        lifetime: convert::duration_from_secs(
            MARKER_LIFETIME_PERIODS * ctx.markers_period_ns as f64 * 1e-9,
        ),
    };
    let label = convert::marker_label(o.lambda_rad, o.mu, o.state.describe());
    let finite = |x: f64| x.is_finite().then_some(x);
    let scene = match (o.state, target) {
        (ControlState::Tracking, Some(t)) if !profile.is_empty() => {
            project(&ctx.robot, &t.t_base_tcp, *gamma_hint)
                .ok()
                .and_then(|p| {
                    *gamma_hint = p.gamma_ref_rad;
                    viz::build_scene(
                        &ctx.robot,
                        &p,
                        &q,
                        profile,
                        finite(o.lambda_goal_rad),
                        finite(o.lambda_best_global_rad),
                        label.clone(),
                    )
                    .ok()
                })
        }
        _ => None,
    };
    Some(match scene {
        Some(s) => convert::scene_marker_array(&s, &f),
        None => convert::arm_marker_array(&viz::arm_points(&ctx.robot, &q), &label, &f),
    })
}

/// The running `armangle-io` thread.
pub struct IoThread {
    stop: Arc<AtomicBool>,
    join: std::thread::JoinHandle<()>,
}

impl IoThread {
    /// Starts the `armangle-io` thread running [`io_loop`] on these
    /// hand-offs and publishers.
    pub fn spawn(
        mut ring: IoRing,
        outputs: Outputs,
        ctx: IoContext,
        counters: Arc<Counters>,
        doorbell: Arc<Doorbell>,
    ) -> std::io::Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let stop_io = Arc::clone(&stop);
        let join = std::thread::Builder::new()
            .name("armangle-io".into())
            .spawn(move || io_loop(&mut ring, &outputs, &ctx, &counters, &stop_io, &doorbell))?;
        Ok(IoThread { stop, join })
    }

    /// Stops the loop and joins the thread; false if it panicked.
    pub fn stop_and_join(self) -> bool {
        self.stop.store(true, Ordering::Relaxed);
        self.join.join().is_ok()
    }
}

/// The I/O loop's state between wake-ups.
struct IoState {
    last: Option<CycleRecord>,
    last_record_ns: i64,
    counts: IoCounts,
    fail_throttle: Throttle,
    next_tel: i64,
    next_prof: i64,
    next_diag: i64,
    next_markers: i64,
    /// ~/markers: the latest profile as (λ, μ) pairs (empty = none valid).
    marker_profile: Vec<(f64, f64)>,
    gamma_hint: f64,
    nan_profile: Vec<f64>,
    profile_pending: Option<Float64MultiArray>,
}

impl IoState {
    fn new(ctx: &IoContext) -> Self {
        let start = now_ns();
        IoState {
            last: None,
            last_record_ns: start,
            counts: IoCounts::default(),
            fail_throttle: Throttle::new(Duration::from_secs(5)),
            next_tel: start,
            next_prof: start,
            next_diag: start + ctx.diagnostics_period_ns,
            next_markers: start,
            marker_profile: Vec::new(),
            gamma_hint: 0.0,
            nan_profile: vec![f64::NAN; ctx.grid_len],
            profile_pending: None,
        }
    }

    /// Publishes the record's command, unless it has none or the joint
    /// states went stale.
    fn publish_command(&mut self, rec: &CycleRecord, out: &Outputs, ctx: &IoContext) {
        // Without fresh joint states the arm (or its driver) may have
        // restarted elsewhere: send nothing rather than a stale hold —
        // a position controller keeps its last command anyway, and the
        // controller re-locks onto the measured joints when they return.
        let joints_stale = rec.output.state == ControlState::Holding(HoldReason::StaleJointState);
        let (Some(q), false) = (rec.output.command_rad, joints_stale) else {
            return;
        };
        // the closed-form convention → the robot's joint directions
        let q = ctx.robot.to_robot_joints(&q);
        let v = ctx
            .robot
            .to_robot_joints(&rec.output.command_velocity_rad_s);
        let r = match (&out.commands_array, &out.commands_traj) {
            (Some(p), _) => p
                .publish(convert::command_multi_array(&q, rec.cycle))
                .map_err(|e| format!("{e:?}")),
            (None, Some(p)) => p
                .publish(convert::command_trajectory(
                    &ctx.joint_names,
                    &q,
                    &v,
                    ctx.cycle_period_s,
                ))
                .map_err(|e| format!("{e:?}")),
            (None, None) => Ok(()),
        };
        match r {
            Ok(()) => self.counts.commands_published += 1,
            Err(e) => {
                self.counts.publish_failures += 1;
                if let Some(n) = self.fail_throttle.ready() {
                    warn!("command publish failed: {e} (+{n} suppressed)");
                }
            }
        }
    }

    /// Takes a new profile snapshot, if one arrived: the next profile
    /// message and the markers' (λ, μ) pairs.
    fn take_profile(
        &mut self,
        profile: &mut triple_buffer::Output<ProfileSnapshot>,
        ctx: &IoContext,
    ) {
        let Some(snap) = profile.updated().then(|| profile.read()) else {
            return;
        };
        let data: &[f64] = if snap.valid && snap.n > 0 {
            &snap.mu[..snap.n]
        } else {
            &self.nan_profile
        };
        let start = if snap.valid && snap.n > 0 {
            snap.lambda_rad[0]
        } else {
            ctx.grid_start_rad
        };
        self.profile_pending = Some(convert::profile_multi_array(start, ctx.grid_step_rad, data));
        self.marker_profile.clear();
        if snap.valid {
            self.marker_profile.extend(snap.points());
        }
    }
}

/// Publishes λ, μ and the tracking error of `rec`, each only when defined.
fn publish_telemetry(rec: &CycleRecord, out: &Outputs) {
    // λ is undefined while holding without a target frame: publish
    // only defined values (the state says why on /diagnostics).
    if rec.output.lambda_rad.is_finite() {
        let _ = out
            .arm_angle
            .publish(convert::float64(rec.output.lambda_rad));
    }
    if rec.output.mu.is_finite() {
        let _ = out.manipulability.publish(convert::float64(rec.output.mu));
    }
    if rec.output.command_rad.is_some() {
        let _ = out
            .tracking_error
            .publish(convert::tracking_multi_array(&rec.output.tracking));
    }
}

/// The I/O thread's loop, until `stop`: waits on the `doorbell` (at most
/// [`IO_IDLE_NS`]), publishes every new record's command in order, then
/// whatever is due of the telemetry, the profile, the markers and the
/// diagnostics.
pub fn io_loop(
    ring: &mut IoRing,
    out: &Outputs,
    ctx: &IoContext,
    c: &Counters,
    stop: &AtomicBool,
    doorbell: &Doorbell,
) {
    let mut st = IoState::new(ctx);
    let mut seen = doorbell.seen();
    while !stop.load(Ordering::Relaxed) {
        // a command is published as soon as its cycle ends
        doorbell.wait(seen, now_ns() + IO_IDLE_NS);
        // before draining: a ring after this ends the next wait at once
        seen = doorbell.seen();
        let now = now_ns();
        // every cycle's command, in order
        while let Ok(rec) = ring.records.pop() {
            st.publish_command(&rec, out, ctx);
            st.last = Some(rec);
            st.last_record_ns = now;
        }
        st.take_profile(&mut ring.profile, ctx);
        let Some(rec) = st.last else { continue };
        ring.feedback
            .write(Some(PlanFeedback::from_output(&rec.output)));
        if now >= st.next_tel {
            st.next_tel = now + ctx.telemetry_period_ns;
            publish_telemetry(&rec, out);
        }
        if now >= st.next_prof {
            if let Some(m) = st.profile_pending.take() {
                st.next_prof = now + ctx.profile_period_ns;
                let _ = out.profile.publish(m);
            }
        }
        if now >= st.next_markers {
            // on a fixed grid (no drift below the rate); after a stall, restart
            st.next_markers += ctx.markers_period_ns;
            if st.next_markers <= now {
                st.next_markers = now + ctx.markers_period_ns;
            }
            let target = *ring.target.read();
            if let Some(m) = markers_message(
                ctx,
                &rec,
                target.as_ref(),
                &st.marker_profile,
                &mut st.gamma_hint,
            ) {
                let _ = out.markers.publish(m);
            }
        }
        if now >= st.next_diag {
            st.next_diag = now + ctx.diagnostics_period_ns;
            let timing = *ring.timing.read();
            let stalled = now - st.last_record_ns > STALL_NS;
            let (level, message) = diagnostics::status(&rec, &timing, stalled);
            let plan = ring
                .plan_status
                .lock()
                .map(|g| g.clone())
                .unwrap_or_default();
            let values = diagnostics::values(&rec, &timing, c, st.counts, &plan, &ctx.realtime);
            let _ = out.diagnostics.publish(convert::diagnostic_array(
                level,
                &ctx.status_name,
                &message,
                &ctx.robot_name,
                values,
            ));
        }
    }
}
