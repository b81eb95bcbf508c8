//! After a joint-state gap (a driver or simulator restart) the controller
//! re-locks onto the measured joints: the first command after the gap is
//! where the arm is, not where the old command was.

use armangle::control::follow::PathFollower as Controller;
use armangle::control::*;
use armangle::kinematics::*;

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
    let mut seq = 0;
    let mut run = |c: &mut Controller, k: i64, q: Option<Joints>, out: &mut CycleOutput| {
        seq += 1;
        let now = k * 1_000_000;
        let input = CycleInput {
            now_ns: now,
            target: Some(TargetSample {
                t_base_tcp: target,
                received_ns: now,
                seq,
            }),
            joints: q.map(|q| JointSample {
                q_rad: q,
                received_ns: now,
                seq,
            }),
        };
        c.step(&robot, &grid, &tuning, &input, out);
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
    // a short gap while the arm follows the (braking) commands does not re-lock
    for k in 3000..3150 {
        run(&mut c, k, None, &mut out);
    }
    run(&mut c, 3150, Some(out.command_rad.unwrap()), &mut out);
    assert_eq!(c.stats().resyncs, 1);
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
