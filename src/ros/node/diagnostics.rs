//! The node's `/diagnostics` status: its level, its message and its
//! key/value pairs, from the latest cycle record and the timing statistics.

use super::counters::{get, Counters};
use super::planner::PlanStatus;
use crate::control::{ControlState, CycleOutput, HoldReason, TrackingMode};
use crate::ros::convert;
use crate::ros::messages::DiagnosticStatus;
use crate::rt::handoff::CycleRecord;
use crate::rt::timing::TimingStats;

/// No cycle record for this long → the control thread is reported stalled \[ns\].
pub const STALL_NS: i64 = 200_000_000;

/// The `hold_reason` value: `none` unless holding.
pub fn hold_reason_text(s: &ControlState) -> String {
    match s {
        ControlState::Waiting | ControlState::Tracking => "none".into(),
        ControlState::Holding(HoldReason::NoTarget) => "no_target".into(),
        ControlState::Holding(HoldReason::StaleTarget) => "stale_target".into(),
        ControlState::Holding(HoldReason::StaleJointState) => "stale_joint_state".into(),
        ControlState::Holding(HoldReason::Unreachable(e)) => format!("unreachable: {e}"),
        ControlState::Holding(HoldReason::NoAdmissibleArmAngle) => "no_admissible_arm_angle".into(),
        ControlState::Holding(HoldReason::FollowingError) => "following_error".into(),
    }
}

/// The `state` value.
pub fn state_text(s: &ControlState) -> &'static str {
    match s {
        ControlState::Waiting => "waiting",
        ControlState::Tracking => "tracking",
        ControlState::Holding(_) => "holding",
    }
}

/// An angle \[rad\] as degrees with 3 decimals.
pub fn deg(x: f64) -> String {
    format!("{:.3}", x.to_degrees())
}

/// The status level and message: ERROR when the control thread stalled
/// (no record for [`STALL_NS`]) or a following error holds the arm; OK
/// while tracking on schedule (or repositioning) with no step relaxed or
/// clamped; WARN otherwise.
pub fn status(rec: &CycleRecord, timing: &TimingStats, stalled: bool) -> (u8, String) {
    if stalled {
        return (
            DiagnosticStatus::ERROR,
            "control thread stalled: no cycle for 200 ms".to_string(),
        );
    }
    let o = &rec.output;
    let acted = timing.accel_relaxed_cycles > 0 || timing.clamped_cycles > 0;
    let level = match (o.state, o.tracking.mode) {
        (ControlState::Tracking, TrackingMode::OnSchedule | TrackingMode::Repositioning)
            if !acted =>
        {
            DiagnosticStatus::OK
        }
        (ControlState::Holding(HoldReason::FollowingError), _) => DiagnosticStatus::ERROR,
        _ => DiagnosticStatus::WARN,
    };
    let text = match (o.state, o.tracking.mode) {
        (
            ControlState::Tracking,
            TrackingMode::Slowed | TrackingMode::Blocked | TrackingMode::Repositioning,
        ) => o.tracking.describe().to_string(),
        _ => o.state.describe().to_string(),
    };
    (level, text)
}

/// What the I/O thread itself counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IoCounts {
    /// Commands published.
    pub commands_published: u64,
    /// Command publications that failed.
    pub publish_failures: u64,
}

/// The status's key/value pairs, in their published order.
pub fn values(
    rec: &CycleRecord,
    timing: &TimingStats,
    c: &Counters,
    io: IoCounts,
    plan: &PlanStatus,
    realtime: &str,
) -> Vec<(&'static str, String)> {
    let mut v = controller_values(&rec.output);
    v.extend(plan_values(rec, timing, plan));
    v.extend(timing_values(rec, timing, io));
    v.extend(input_values(c, io, timing, &rec.output, realtime));
    v
}

/// The controller's state, arm angle, μ and tracking.
fn controller_values(o: &CycleOutput) -> Vec<(&'static str, String)> {
    vec![
        ("state", state_text(&o.state).to_string()),
        ("hold_reason", hold_reason_text(&o.state)),
        ("lambda_deg", deg(o.lambda_rad)),
        ("lambda_goal_deg", deg(o.lambda_goal_rad)),
        ("mu", format!("{:.6}", o.mu)),
        ("mu_best_reachable", format!("{:.6}", o.mu_best_reachable)),
        ("mu_best_global", format!("{:.6}", o.mu_best_global)),
        ("lambda_best_global_deg", deg(o.lambda_best_global_rad)),
        ("branch", o.branch.label().to_string()),
        ("intervals_deg", convert::intervals_text(&o.intervals)),
        ("switches", o.switches.to_string()),
        ("tracking", o.tracking.describe().to_string()),
        (
            "path_error_mm",
            format!("{:.4}", o.tracking.path_error_m * 1e3),
        ),
        ("path_error_deg", deg(o.tracking.path_error_rad)),
        (
            "target_error_mm",
            format!("{:.3}", o.tracking.target_error_m * 1e3),
        ),
        ("path_lag_s", format!("{:.3}", o.tracking.lag_s)),
    ]
}

/// The planner's status.
fn plan_values(
    rec: &CycleRecord,
    timing: &TimingStats,
    plan: &PlanStatus,
) -> Vec<(&'static str, String)> {
    let plan_age_ms =
        if plan.made_ns > 0 && plan.source != crate::control::receding::PlanSource::None {
            format!("{:.1}", (rec.now_ns - plan.made_ns).max(0) as f64 * 1e-6)
        } else {
            "nan".into()
        };
    vec![
        ("plan_source", plan.source.name().to_string()),
        ("plan_horizon_s", format!("{:.3}", plan.horizon_s)),
        ("plan_age_ms", plan_age_ms),
        ("plan_mean_mu_ahead", format!("{:.6}", plan.mean_mu)),
        ("plan_blocked_ahead", plan.blocked_ahead.clone()),
        ("planned_cycles", timing.planned_cycles.to_string()),
        ("plans_made", plan.plans.to_string()),
        (
            "plan_compute_us_max",
            format!("{:.1}", plan.compute_max_ns as f64 / 1000.0),
        ),
        ("target_path_s", format!("{:.2}", plan.path_duration_s)),
    ]
}

/// The control thread's counters and timing.
fn timing_values(
    rec: &CycleRecord,
    timing: &TimingStats,
    io: IoCounts,
) -> Vec<(&'static str, String)> {
    let us = |ns: i64| format!("{:.1}", ns as f64 / 1000.0);
    vec![
        (
            "accel_relaxed_cycles",
            timing.accel_relaxed_cycles.to_string(),
        ),
        ("safety_net_cycles", timing.clamped_cycles.to_string()),
        ("following_errors", timing.following_errors.to_string()),
        ("cycle_compute_us_p50", us(timing.compute.p50_ns)),
        ("cycle_compute_us_p99", us(timing.compute.p99_ns)),
        ("cycle_compute_us_max", us(timing.compute.max_ns)),
        ("cycle_cpu_us_p50", us(timing.compute_cpu.p50_ns)),
        ("cycle_cpu_us_p99", us(timing.compute_cpu.p99_ns)),
        ("cycle_cpu_us_max", us(timing.compute_cpu.max_ns)),
        ("period_error_us_p50", us(timing.period_error.p50_ns)),
        ("period_error_us_p99", us(timing.period_error.p99_ns)),
        ("period_error_us_p99_9", us(timing.period_error.p99_9_ns)),
        ("period_error_us_max", us(timing.period_error.max_ns)),
        ("overruns", rec.overruns.to_string()),
        // (from the record: consistent with `cycle` and
        // `commands_published` at this instant)
        ("slots_lost_platform", rec.slots_lost_platform.to_string()),
        ("slots_lost_own", rec.slots_lost_own.to_string()),
        ("cycle", (rec.cycle + 1).to_string()),
        // that cycle's monotonic time: the clock against which
        // `cycle` plus the lost slots must account for every period
        ("cycle_time_s", format!("{:.6}", rec.now_ns as f64 * 1e-9)),
        ("commands_published", io.commands_published.to_string()),
        ("records_dropped", rec.dropped_records.to_string()),
    ]
}

/// What arrived and was refused, and the real-time set-up.
fn input_values(
    c: &Counters,
    io: IoCounts,
    timing: &TimingStats,
    o: &CycleOutput,
    realtime: &str,
) -> Vec<(&'static str, String)> {
    vec![
        ("rejected_frame", get(&c.rejected_frame).to_string()),
        (
            "rejected_quaternion",
            get(&c.rejected_quaternion).to_string(),
        ),
        ("rejected_nonfinite", get(&c.rejected_nonfinite).to_string()),
        ("rejected_stale", get(&c.rejected_stale).to_string()),
        (
            "rejected_joint_state",
            get(&c.rejected_joint_state).to_string(),
        ),
        ("targets_received", get(&c.targets_received).to_string()),
        ("paths_received", get(&c.paths_received).to_string()),
        ("rejected_path", get(&c.rejected_path).to_string()),
        (
            "tf_transforms_received",
            get(&c.tf_transforms_received).to_string(),
        ),
        (
            "tf_transforms_rejected",
            get(&c.tf_transforms_rejected).to_string(),
        ),
        (
            "joint_states_received",
            get(&c.joint_states_received).to_string(),
        ),
        ("publish_failures", io.publish_failures.to_string()),
        ("cycles", timing.cycles.to_string()),
        ("target_seq", o.target_seq.to_string()),
        ("realtime", realtime.to_string()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(output: CycleOutput) -> CycleRecord {
        CycleRecord {
            output,
            now_ns: 1_500_000_000,
            compute_ns: 0,
            period_error_ns: 0,
            overruns: 3,
            cycle: 41,
            dropped_records: 0,
            slots_lost_platform: 0,
            slots_lost_own: 0,
        }
    }

    #[test]
    fn a_stall_is_an_error_whatever_the_state() {
        let rec = record(CycleOutput::default());
        let (level, msg) = status(&rec, &TimingStats::default(), true);
        assert_eq!(level, DiagnosticStatus::ERROR);
        assert!(msg.contains("stalled"), "{msg}");
    }

    #[test]
    fn holding_warns_and_a_following_error_is_an_error() {
        let mut out = CycleOutput {
            state: ControlState::Holding(HoldReason::NoTarget),
            ..CycleOutput::default()
        };
        let t = TimingStats::default();
        assert_eq!(status(&record(out), &t, false).0, DiagnosticStatus::WARN);
        out.state = ControlState::Holding(HoldReason::FollowingError);
        assert_eq!(status(&record(out), &t, false).0, DiagnosticStatus::ERROR);
        assert_eq!(hold_reason_text(&out.state), "following_error");
        assert_eq!(state_text(&out.state), "holding");
    }

    #[test]
    fn values_are_complete_and_in_order() {
        let rec = record(CycleOutput::default());
        let c = Counters::default();
        super::super::counters::bump(&c.rejected_stale);
        let io = IoCounts {
            commands_published: 7,
            publish_failures: 1,
        };
        let plan = PlanStatus::default();
        let v = values(
            &rec,
            &TimingStats::default(),
            &c,
            io,
            &plan,
            "SCHED_FIFO 80",
        );
        let keys: Vec<&str> = v.iter().map(|(k, _)| *k).collect();
        assert_eq!(keys.first(), Some(&"state"));
        assert_eq!(keys.last(), Some(&"realtime"));
        assert_eq!(keys.len(), 60);
        let get = |k: &str| v.iter().find(|(n, _)| *n == k).map(|(_, x)| x.as_str());
        assert_eq!(get("cycle"), Some("42"));
        assert_eq!(get("overruns"), Some("3"));
        assert_eq!(get("cycle_time_s"), Some("1.500000"));
        assert_eq!(get("commands_published"), Some("7"));
        assert_eq!(get("publish_failures"), Some("1"));
        assert_eq!(get("rejected_stale"), Some("1"));
        assert_eq!(get("realtime"), Some("SCHED_FIFO 80"));
        assert_eq!(get("plan_source"), Some("none"));
        assert_eq!(get("plan_age_ms"), Some("nan"));
        assert_eq!(get("plan_blocked_ahead"), Some("none"));
    }
}
