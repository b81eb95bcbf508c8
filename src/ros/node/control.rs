//! Starting the node's real-time control thread, and the texts that
//! describe its set-up and its run.

use super::io::IoThread;
use super::planner::PlannerThread;
use crate::config::node::NodeSettings;
use crate::kinematics::SweepGrid;
use crate::rt::sched::{keep_off_cpu, RtOptions, RtSetupReport, SetupOutcome};
use crate::rt::thread::{spawn, RtExit, RtHandles};
use crate::rt::timing::TimingStats;
use log::{error, info, warn};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The running control thread and what the I/O thread reports about it.
pub struct ControlThread {
    /// The thread's hand-offs, stop flag, doorbell and join handle.
    pub handles: RtHandles,
    /// The `realtime` diagnostics value ([`realtime_text`]).
    pub realtime: String,
    /// The sweep grid's first arm angle \[rad\].
    pub grid_start_rad: f64,
    /// The sweep grid's step \[rad\].
    pub grid_step_rad: f64,
    /// The sweep grid's number of points.
    pub grid_len: usize,
}

/// Starts the control thread for `settings` before anything else, since it
/// pre-faults and locks memory; logs how its real-time set-up went; then
/// keeps the calling thread, and so the threads it starts afterwards (DDS,
/// I/O, ROS), off the control thread's CPU when that one is pinned, so the
/// control thread keeps its CPU's caches.
pub fn start_control_thread(
    settings: &NodeSettings,
) -> Result<ControlThread, Box<dyn std::error::Error>> {
    let grid = SweepGrid::new(settings.sweep_step_rad)
        .map_err(|e| format!("sweep grid step {} rad refused", e.0))?;
    let (grid_start_rad, grid_step_rad, grid_len) = (grid.lambda(0), grid.step_rad(), grid.len());
    let opts = RtOptions {
        fifo_priority: (settings.realtime_priority > 0).then_some(settings.realtime_priority),
        lock_memory: settings.lock_memory,
        cpu: settings.cpu_affinity,
        cpu_latency_us: settings.cpu_dma_latency_us,
        deadline_spin_ns: settings.deadline_spin_ns,
        cache_warm_up: settings.cache_warm_up,
        inject_slow_cycle: None,
    };
    let handles = spawn(
        Arc::new(settings.robot.clone()),
        grid,
        settings.safety,
        settings.tuning,
        opts,
    )?;
    let realtime = realtime_text(&handles.setup, settings);
    let warning = handles.setup.warning();
    if warning.is_empty() {
        info!("control thread: {realtime}");
    } else {
        warn!("control thread: {warning}");
    }
    if let (Some(cpu), SetupOutcome::Ok) = (settings.cpu_affinity, handles.setup.affinity) {
        match keep_off_cpu(cpu) {
            SetupOutcome::Ok => info!("other threads kept off CPU {cpu}"),
            SetupOutcome::Failed(e) => {
                warn!(
                    "cannot keep the other threads off CPU {cpu}: {}",
                    errno_name(e)
                )
            }
            SetupOutcome::NotRequested => {}
        }
    }
    Ok(ControlThread {
        handles,
        realtime,
        grid_start_rad,
        grid_step_rad,
        grid_len,
    })
}

/// The start-up log line of node `fqn` with these settings.
pub fn startup_text(fqn: &str, settings: &NodeSettings) -> String {
    format!(
        "{fqn}: robot {} (base frame '{}'), period {} us, grid {:.4} deg, commands as {:?}",
        settings.robot.name,
        settings.base_frame,
        (settings.safety.cycle_period_s * 1e6).round(),
        settings.sweep_step_rad.to_degrees(),
        settings.command_interface
    )
}

/// Stops the control thread (logging its final statistics), then the I/O
/// and planner threads, which read from it.
pub fn stop_threads(
    stop: Arc<AtomicBool>,
    join: std::thread::JoinHandle<RtExit>,
    io: IoThread,
    planner: PlannerThread,
) {
    info!("shutting down: stopping the control thread");
    stop.store(true, Ordering::Relaxed);
    match join.join() {
        Ok(exit) => info!("{}", exit_summary(&exit.timing)),
        Err(_) => error!("control thread panicked"),
    }
    if !io.stop_and_join() {
        error!("I/O thread panicked");
    }
    if !planner.stop_and_join() {
        error!("planner thread panicked");
    }
}

/// The symbolic name of the error numbers the set-up returns (`errno N`
/// for others).
pub fn errno_name(e: i32) -> String {
    match e {
        libc::EPERM => "EPERM".into(),
        libc::ENOMEM => "ENOMEM".into(),
        libc::EINVAL => "EINVAL".into(),
        libc::EAGAIN => "EAGAIN".into(),
        libc::ESRCH => "ESRCH".into(),
        _ => format!("errno {e}"),
    }
}

/// The `realtime` diagnostics value, e.g. `SCHED_FIFO 80, mlockall` or
/// `no SCHED_FIFO (EPERM): normal scheduling, no mlockall (EPERM)`.
pub fn realtime_text(s: &RtSetupReport, settings: &NodeSettings) -> String {
    let (prio, cpu) = (settings.realtime_priority, settings.cpu_affinity);
    let mut parts = vec![match s.fifo {
        SetupOutcome::Ok => format!("SCHED_FIFO {prio}"),
        SetupOutcome::Failed(e) => format!("no SCHED_FIFO ({}): normal scheduling", errno_name(e)),
        SetupOutcome::NotRequested => "normal scheduling (realtime_priority 0)".into(),
    }];
    match s.mlock {
        SetupOutcome::Ok => parts.push("mlockall".into()),
        SetupOutcome::Failed(e) => parts.push(format!("no mlockall ({})", errno_name(e))),
        SetupOutcome::NotRequested => {}
    }
    match (s.affinity, cpu) {
        (SetupOutcome::Ok, Some(c)) => parts.push(format!("pinned to CPU {c}")),
        (SetupOutcome::Failed(e), Some(c)) => {
            parts.push(format!("not pinned to CPU {c} ({})", errno_name(e)))
        }
        _ => {}
    }
    match (s.cpu_latency, settings.cpu_dma_latency_us) {
        (SetupOutcome::Ok, Some(us)) => parts.push(format!("cpu_dma_latency {us} us")),
        (SetupOutcome::Failed(e), Some(_)) => {
            parts.push(format!("no cpu_dma_latency ({})", errno_name(e)))
        }
        _ => {}
    }
    if settings.deadline_spin_ns > 0 {
        parts.push(format!(
            "spins {} us before each deadline",
            settings.deadline_spin_ns / 1000
        ));
    }
    if settings.cache_warm_up {
        parts.push("warm-up step in the spin".into());
    }
    parts.join(", ")
}

/// The log line of a stopped control thread's final statistics.
pub fn exit_summary(t: &TimingStats) -> String {
    format!(
        "control thread stopped after {} cycles: compute p50/p99/max {}/{}/{} us (CPU time {}/{}/{} us), period error p50/p99/p99.9/max {}/{}/{}/{} us, {} overruns, period slots lost {} to the platform and {} to own overruns, {} records dropped, {} warm-ups ({} late)",
        t.cycles,
        t.compute.p50_ns / 1000,
        t.compute.p99_ns / 1000,
        t.compute.max_ns / 1000,
        t.compute_cpu.p50_ns / 1000,
        t.compute_cpu.p99_ns / 1000,
        t.compute_cpu.max_ns / 1000,
        t.period_error.p50_ns / 1000,
        t.period_error.p99_ns / 1000,
        t.period_error.p99_9_ns / 1000,
        t.period_error.max_ns / 1000,
        t.overruns,
        t.slots_lost_platform,
        t.slots_lost_own,
        t.dropped_records,
        t.warm_ups,
        t.warm_ups_late
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::node::NodeParams;

    fn settings() -> NodeSettings {
        NodeParams::default()
            .validate()
            .expect("default parameters")
    }

    #[test]
    fn realtime_text_names_each_refused_step() {
        let mut s = settings();
        s.realtime_priority = 80;
        s.cpu_affinity = Some(1);
        s.cpu_dma_latency_us = Some(0);
        let report = RtSetupReport {
            fifo: SetupOutcome::Failed(libc::EPERM),
            mlock: SetupOutcome::Ok,
            affinity: SetupOutcome::Failed(libc::EINVAL),
            cpu_latency: SetupOutcome::Ok,
        };
        assert_eq!(
            realtime_text(&report, &s),
            "no SCHED_FIFO (EPERM): normal scheduling, mlockall, \
             not pinned to CPU 1 (EINVAL), cpu_dma_latency 0 us"
        );
    }

    #[test]
    fn realtime_text_without_requests() {
        let mut s = settings();
        s.realtime_priority = 0;
        s.cpu_affinity = None;
        s.cpu_dma_latency_us = None;
        s.deadline_spin_ns = 0;
        s.cache_warm_up = false;
        let report = RtSetupReport {
            fifo: SetupOutcome::NotRequested,
            mlock: SetupOutcome::NotRequested,
            affinity: SetupOutcome::NotRequested,
            cpu_latency: SetupOutcome::NotRequested,
        };
        assert_eq!(
            realtime_text(&report, &s),
            "normal scheduling (realtime_priority 0)"
        );
        assert_eq!(errno_name(12345), "errno 12345");
    }

    #[test]
    fn exit_summary_in_microseconds() {
        let mut t = TimingStats {
            cycles: 1000,
            overruns: 2,
            ..TimingStats::default()
        };
        t.compute.p50_ns = 12_345;
        let s = exit_summary(&t);
        assert!(
            s.starts_with(
                "control thread stopped after 1000 cycles: compute p50/p99/max 12/0/0 us"
            ),
            "{s}"
        );
        assert!(s.contains("2 overruns"), "{s}");
    }
}
