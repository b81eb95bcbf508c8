//! After a joint-state gap (a driver or simulator restart) the controller
//! re-locks onto the measured joints: the first command after the gap is
//! where the arm is, not where the old command was.

use armangle::control::follow::PathFollower as Controller;
use armangle::control::*;
use armangle::kinematics::*;

/// Cycle `k` (1 ms cycles) with `target` and the joints `q` (none: stale),
/// both received now.
fn input_at(k: i64, target: &nalgebra::Isometry3<f64>, q: Option<Joints>) -> CycleInput {
    let now = k * 1_000_000;
    let seq = k as u64 + 1;
    CycleInput {
        now_ns: now,
        target: Some(TargetSample {
            t_base_tcp: *target,
            received_ns: now,
            seq,
        }),
        joints: q.map(|q| JointSample {
            q_rad: q,
            received_ns: now,
            seq,
        }),
    }
}

#[test]
fn restart_of_the_arm_relocks_without_a_jump() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let tuning = TuningParams::default();
    let mut c = Controller::new(&robot, SafetyParams::default());
    let mut out = CycleOutput::default();
    let q0 = Joints::from([0.3, 0.6, -0.2, -1.2, 0.4, 0.9, 0.1]);
    let target = reference::chain(
        &robot,
        &Joints::from([0.35, 0.55, -0.2, -1.25, 0.4, 0.95, 0.1]),
    )
    .t_base_tcp;
    let run = |c: &mut Controller, k: i64, q: Option<Joints>, out: &mut CycleOutput| {
        c.step(&robot, &grid, &tuning, &input_at(k, &target, q), out);
    };
    for k in 0..500 {
        run(&mut c, k, Some(q0), &mut out);
    }
    assert_eq!(out.state, ControlState::Tracking);
    // the arm restarts at its home while no joint states arrive for 300 ms
    for k in 500..800 {
        run(&mut c, k, None, &mut out);
    }
    assert_eq!(
        out.state,
        ControlState::Holding(HoldReason::StaleJointState)
    );
    let home = Joints::from([
        0.0,
        30f64.to_radians(),
        0.0,
        -60f64.to_radians(),
        0.0,
        60f64.to_radians(),
        0.0,
    ]);
    run(&mut c, 800, Some(home), &mut out);
    let cmd = out.command_rad.unwrap();
    // at most one cycle's motion away from the measured joints
    for i in 0..7 {
        assert!(
            (cmd[i] - home[i]).abs() <= robot.limits.velocity_rad_s[i] * 1e-3,
            "first command after the gap {cmd:?} is not at the measured {home:?}"
        );
    }
    assert_eq!(c.stats().resyncs, 1);
    // and it keeps going from there, smoothly
    let mut prev = cmd;
    for k in 801..3000 {
        run(&mut c, k, Some(prev), &mut out);
        let q = out.command_rad.unwrap();
        for i in 0..7 {
            assert!((q[i] - prev[i]).abs() <= robot.limits.velocity_rad_s[i] * 1e-3 * (1.0 + 1e-9));
        }
        prev = q;
    }
    assert_eq!(out.state, ControlState::Tracking);
}

/// Joint-state gaps of 100 ms to 2 s in the middle of a full-speed move,
/// with an arm that holds the last command it got (no command is sent while
/// the joint states are stale): the first command after the gap continues
/// from the last one sent, within one cycle at the velocity limits, and
/// nothing re-locks.
#[test]
fn a_gap_during_motion_continues_from_the_last_command_sent() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let tuning = TuningParams::default();
    let mut c = Controller::new(&robot, SafetyParams::default());
    let mut out = CycleOutput::default();
    let q0 = Joints::from([0.3, 0.6, -0.2, -1.2, 0.4, 0.9, 0.1]);
    let v_cycle = robot.limits.velocity_rad_s.map(|v| v * 1e-3 * (1.0 + 1e-9));
    let mut k = 0i64;
    let mut arm = q0;
    let run = |c: &mut Controller,
               k: i64,
               target: &nalgebra::Isometry3<f64>,
               q: Option<Joints>,
               out: &mut CycleOutput| {
        c.step(&robot, &grid, &tuning, &input_at(k, target, q), out);
    };
    let start = reference::chain(&robot, &q0).t_base_tcp;
    for _ in 0..500 {
        run(&mut c, k, &start, Some(arm), &mut out);
        arm = out.command_rad.unwrap();
        k += 1;
    }
    assert_eq!(out.state, ControlState::Tracking);
    let mut sign = 1.0;
    for gap_ms in [100, 260, 300, 450, 600, 2000] {
        // a goal 40 degrees away on A1: a joint-space move
        let mut q1 = arm;
        q1[0] += sign * 40f64.to_radians();
        sign = -sign;
        let goal = reference::chain(&robot, &q1).t_base_tcp;
        // into the move, at a third of some joint's velocity limit
        let mut moving = false;
        for _ in 0..3000 {
            run(&mut c, k, &goal, Some(arm), &mut out);
            arm = out.command_rad.unwrap();
            k += 1;
            moving = (0..7).any(|i| {
                out.command_velocity_rad_s[i].abs() > 0.3 * robot.limits.velocity_rad_s[i]
            });
            if moving {
                break;
            }
        }
        assert!(
            moving,
            "not in motion before the {gap_ms} ms gap: {:?}",
            out.tracking
        );
        // the arm holds the last command it got; no joint states meanwhile
        let last_sent = arm;
        for _ in 0..gap_ms {
            run(&mut c, k, &goal, None, &mut out);
            k += 1;
        }
        run(&mut c, k, &goal, Some(last_sent), &mut out);
        k += 1;
        let first = out.command_rad.unwrap();
        for i in 0..7 {
            assert!(
                (first[i] - last_sent[i]).abs() <= v_cycle[i],
                "{gap_ms} ms gap: first command {first:?} does not continue from the last one sent {last_sent:?}"
            );
        }
        arm = first;
        // and it reaches the goal smoothly
        for _ in 0..5000 {
            run(&mut c, k, &goal, Some(arm), &mut out);
            let q = out.command_rad.unwrap();
            for i in 0..7 {
                assert!(
                    (q[i] - arm[i]).abs() <= v_cycle[i],
                    "{gap_ms} ms gap: a step after it"
                );
            }
            arm = q;
            k += 1;
        }
        let reached = reference::chain(&robot, &arm).t_base_tcp;
        assert!(
            (reached.translation.vector - goal.translation.vector).norm() < 1e-6,
            "{gap_ms} ms gap: goal not reached"
        );
    }
    assert_eq!(c.stats().resyncs, 0);
}

/// A pause of the whole machine (the controller, the arm and the target
/// sender all stopped for 300 ms, as when a VM is descheduled) is no
/// evidence that a sender died: input ages count the controller's running
/// time, so it keeps tracking after the pause. A sender that is really gone
/// is still detected after the timeout of running time.
#[test]
fn machine_pause_is_not_staleness_but_a_dead_sender_is() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let tuning = TuningParams::default();
    let mut c = Controller::new(&robot, SafetyParams::default());
    let mut out = CycleOutput::default();
    let q0 = Joints::from([0.3, 0.6, -0.2, -1.2, 0.4, 0.9, 0.1]);
    let target = reference::chain(&robot, &q0).t_base_tcp;
    // (wall time [ns], newest sample's sequence number and receive time)
    let step = |c: &mut Controller, now: i64, seq: u64, stamp: i64, out: &mut CycleOutput| {
        let input = CycleInput {
            now_ns: now,
            target: Some(TargetSample {
                t_base_tcp: target,
                received_ns: stamp,
                seq,
            }),
            joints: Some(JointSample {
                q_rad: out.command_rad.unwrap_or(q0),
                received_ns: stamp,
                seq,
            }),
        };
        c.step(&robot, &grid, &tuning, &input, out);
    };
    let ms = 1_000_000i64;
    for k in 0..300 {
        step(&mut c, k * ms, k as u64, k * ms, &mut out);
    }
    assert_eq!(out.state, ControlState::Tracking);
    // the pause: nothing runs from 300 ms to 600 ms; on waking the newest
    // samples are still those of 299 ms (the senders resume a little later)
    for k in 600..605 {
        step(&mut c, k * ms, 299, 299 * ms, &mut out);
        assert_eq!(out.state, ControlState::Tracking, "at {k} ms");
    }
    // fresh samples again, then the senders die while the controller runs
    for k in 605..700 {
        step(&mut c, k * ms, k as u64, k * ms, &mut out);
    }
    assert_eq!(out.state, ControlState::Tracking);
    let timeout_ms = (tuning.joint_state_timeout_s * 1e3).round() as i64;
    for k in 700..(700 + timeout_ms + 2) {
        step(&mut c, k * ms, 699, 699 * ms, &mut out);
    }
    assert_eq!(
        out.state,
        ControlState::Holding(HoldReason::StaleJointState),
        "a joint-state sender silent for {timeout_ms} ms of running time"
    );
    // a sample that arrives already old is judged by its wall age
    step(&mut c, 900 * ms, 10_000, 100 * ms, &mut out);
    assert_eq!(
        out.state,
        ControlState::Holding(HoldReason::StaleJointState)
    );
}

/// A start at the all-zero "candle" configuration with sensor noise of
/// either sign locks the standard branch both times.
#[test]
fn a_candle_start_locks_the_standard_branch_whatever_the_noise() {
    use armangle::kinematics::Branch;
    let robot = RobotModel::kuka_iiwa14_r820();
    for noise in [1e-4, -1e-4] {
        let mut c = Controller::new(&robot, SafetyParams::default());
        let mut out = CycleOutput::default();
        let input = CycleInput {
            now_ns: 0,
            target: None,
            joints: Some(JointSample {
                q_rad: Joints::repeat(noise),
                received_ns: 0,
                seq: 1,
            }),
        };
        c.step(
            &robot,
            &SweepGrid::one_degree(),
            &TuningParams::default(),
            &input,
            &mut out,
        );
        assert_eq!(c.branch(), Some(Branch::STANDARD), "noise {noise}");
    }
}
