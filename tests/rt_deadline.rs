//! The real control thread's deadline policy under an injected slow cycle:
//! the overrun is counted, the next deadline is re-anchored to the end of
//! the slow cycle plus one period, and the missed slots are skipped — no
//! burst of catch-up cycles. (The pure policy is unit-tested in
//! `armangle::rt::timing`'s tests; this runs the thread itself, under normal
//! scheduling, so it holds without real-time privileges.)

use armangle::control::{SafetyParams, TuningParams};
use armangle::kinematics::{RobotModel, SweepGrid};
use armangle::rt::handoff::CycleRecord;
use armangle::rt::sched::RtOptions;
use armangle::rt::thread::{spawn, RtHandles};
use std::sync::Arc;

/// The control thread for the iiwa 14 with default parameters, under
/// normal scheduling (no privileges needed), with `opts`.
fn start(opts: RtOptions) -> RtHandles {
    spawn(
        Arc::new(RobotModel::kuka_iiwa14_r820()),
        SweepGrid::one_degree(),
        SafetyParams::default(),
        TuningParams::default(),
        opts,
    )
    .expect("spawn")
}

/// Every cycle record the running loop pushes during `ms` milliseconds.
fn drain_for(h: &mut RtHandles, ms: u64) -> Vec<CycleRecord> {
    let mut recs = Vec::new();
    let t_end = std::time::Instant::now() + std::time::Duration::from_millis(ms);
    while std::time::Instant::now() < t_end {
        while let Some(r) = h.io.pop_record() {
            recs.push(r);
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    recs
}

#[test]
fn a_slow_cycle_is_counted_and_followed_by_no_catch_up_burst() {
    const SLOW_CYCLE: u64 = 200;
    const SLOW_NS: i64 = 5_500_000;
    let period_ns = (SafetyParams::default().cycle_period_s * 1e9).round() as i64;
    let mut h = start(RtOptions {
        inject_slow_cycle: Some((SLOW_CYCLE, SLOW_NS)),
        ..RtOptions::default()
    });
    let recs = drain_for(&mut h, 600);
    let _ = h.stop_and_join();
    let i = recs
        .iter()
        .position(|r| r.cycle == SLOW_CYCLE)
        .expect("the slow cycle ran");
    let (slow, next) = (&recs[i], recs.get(i + 1).expect("a cycle after it"));
    assert!(
        slow.compute_ns >= SLOW_NS,
        "the injected cycle was not slow"
    );
    assert!(
        slow.overruns > recs[i - 1].overruns,
        "the overrun was not counted: {} -> {}",
        recs[i - 1].overruns,
        slow.overruns
    );
    assert_eq!(next.cycle, SLOW_CYCLE + 1, "records are consecutive");
    // re-anchored: the next wake-up is a full period after the slow cycle
    // ended (a catch-up policy would wake at once, several times)
    let done = slow.now_ns + slow.compute_ns;
    assert!(
        next.now_ns - done >= period_ns - 50_000,
        "woke {} us after the slow cycle ended (period {} us)",
        (next.now_ns - done) / 1000,
        period_ns / 1000
    );
    // and no burst: within the 5.5 ms after the slow cycle ended at most
    // 5.5 cycles' worth of wake-ups (plus one for a late sleep)
    let burst = recs
        .iter()
        .filter(|r| r.now_ns > done && r.now_ns <= done + SLOW_NS)
        .count();
    assert!(
        burst <= 6,
        "{burst} cycles in the {} ms after it",
        SLOW_NS / 1_000_000
    );
}

#[test]
fn spinning_to_the_deadline_never_starts_a_cycle_early() {
    let mut h = start(RtOptions {
        deadline_spin_ns: 300_000,
        ..RtOptions::default()
    });
    let recs = drain_for(&mut h, 300);
    let exit = h.stop_and_join().expect("join");
    assert!(recs.len() > 100, "{} cycles in 300 ms", recs.len());
    // the spin ends at the deadline, not when the early sleep does
    let early: Vec<_> = recs.iter().filter(|r| r.period_error_ns < 0).collect();
    assert!(
        early.is_empty(),
        "{} cycles began before their deadline",
        early.len()
    );
    // and the loop still keeps its period: no cycle is lost to the spin
    let span = recs.last().unwrap().cycle - recs[0].cycle + 1;
    assert_eq!(span as usize, recs.len(), "records are consecutive");
    assert!(exit.timing.cycles >= recs.len() as u64);
}

#[test]
fn cache_warm_up_runs_before_every_cycle_and_leaves_the_cycles_on_time() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let mut h = start(RtOptions {
        deadline_spin_ns: 300_000,
        cache_warm_up: true,
        ..RtOptions::default()
    });
    // a tracking controller, so that the warm-up runs the whole step
    let q0 = armangle::kinematics::Joints::from([0.1, 0.5, -0.2, -1.2, 0.3, 0.8, 0.0]);
    let mut q1 = q0;
    q1[0] += 0.05;
    q1[3] += 0.05;
    let now_ns = armangle::rt::clock::now_ns;
    h.io.set_target(Some(armangle::control::TargetSample {
        t_base_tcp: armangle::kinematics::reference::chain(&robot, &q1).t_base_tcp,
        received_ns: now_ns(),
        seq: 1,
    }));
    // fresh joint states (the measured arm at its start), as srs_sim would send
    let mut recs = Vec::new();
    for seq in 1..=60 {
        h.io.set_joints(Some(armangle::control::JointSample {
            q_rad: q0,
            received_ns: now_ns(),
            seq,
        }));
        recs.extend(drain_for(&mut h, 5));
    }
    let exit = h.stop_and_join().expect("join");
    assert!(recs.len() > 100, "{} cycles in 300 ms", recs.len());
    let t = exit.timing;
    assert_eq!(t.warm_ups, t.cycles, "one warm-up step before every cycle");
    assert!(
        recs.iter().all(|r| r.period_error_ns >= 0),
        "a cycle began before its deadline"
    );
    let span = recs.last().unwrap().cycle - recs[0].cycle + 1;
    assert_eq!(span as usize, recs.len(), "records are consecutive");
    // the real controller, not the shadow, produced the commands: it tracks
    let last = recs.last().unwrap().output;
    assert_eq!(
        last.state,
        armangle::control::ControlState::Tracking,
        "{:?}",
        last.state
    );
    assert!(last.command_rad.is_some());
}
