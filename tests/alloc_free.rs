//! The real-time path makes no heap allocation: a counting global allocator
//! counts every allocation (and reallocation) made by the test's own thread
//! while armed, and the test fails on any.
//!
//! Covered: `project` + `admissible_set` + `NullSpaceCoeffs` + `sweep`, and
//! the cycle's form (`project_with_triangle` + `admissible_set_prepared`)
//! (kinematics), `Controller::step` over thousands of cycles with moving
//! targets, target jumps, NaN / unreachable / stale targets and stale joint
//! states (after one warm-up cycle), and the real-time side of the hand-offs.

use armangle::control::step::Controller;
use armangle::control::{
    ControlState, CycleInput, CycleOutput, JointSample, SafetyParams, TargetSample, TuningParams,
};
use armangle::kinematics::admissible::{admissible_set, admissible_set_prepared};
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::{
    fk, project, project_with_triangle, Branch, Joints, NullSpaceCoeffs, PositionLimits,
    RobotModel, SweepGrid, SweepResult,
};
use armangle::rt::handoff::{channels, CycleRecord};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    // Per thread, so that tests running in parallel do not see each other.
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // try_with: thread-locals may be gone during thread teardown
    if ARMED.try_with(|a| a.get()).unwrap_or(false) {
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
        // ALLOC_TRACE=1 prints where it happened (disarmed meanwhile, since
        // printing allocates).
        ARMED.with(|a| a.set(false));
        if std::env::var_os("ALLOC_TRACE").is_some() {
            eprintln!(
                "allocation while armed:\n{}",
                std::backtrace::Backtrace::force_capture()
            );
        }
        ARMED.with(|a| a.set(true));
    }
}

// SAFETY: every method forwards to `System` with the caller's arguments
// unchanged, so this allocator keeps `System`'s guarantees.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract for `l`.
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller upholds `GlobalAlloc::alloc_zeroed`'s contract for `l`.
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        // SAFETY: `p` was allocated by `System` (every allocation goes
        // there) with layout `l`; the caller upholds the rest.
        unsafe { System.realloc(p, l, n) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: `p` was allocated by `System` with layout `l`.
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` with counting armed on this thread; returns the allocations made.
fn count_allocs<R>(f: impl FnOnce() -> R) -> (u64, R) {
    let before = ALLOCS.with(|n| n.get());
    ARMED.with(|a| a.set(true));
    let r = f();
    ARMED.with(|a| a.set(false));
    (ALLOCS.with(|n| n.get()) - before, r)
}

#[test]
fn the_counter_counts() {
    let (n, v) = count_allocs(|| vec![1u8; 16]);
    assert!(n >= 1, "the counting allocator does not see allocations");
    drop(v);
}

fn pose_of(robot: &RobotModel, q: &Joints) -> Isometry3<f64> {
    fk(robot, q, 0.0).unwrap().t_base_tcp
}

fn config(k: usize) -> Joints {
    let t = k as f64 * 0.37;
    Joints::from([
        0.8 * t.sin(),
        0.5 + 0.3 * (1.3 * t).cos(),
        0.6 * (0.7 * t).sin(),
        -1.2 + 0.4 * (0.9 * t).sin(),
        0.5 * (1.1 * t).cos(),
        0.7 + 0.3 * (0.5 * t).sin(),
        0.4 * t.cos(),
    ])
}

#[test]
fn kinematics_cycle_is_allocation_free() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let poses: Vec<Isometry3<f64>> = (0..500).map(|k| pose_of(&robot, &config(k))).collect();
    let mut res = SweepResult::default();
    let margin = 2f64.to_radians();
    let limits = PositionLimits::new(&robot, margin);
    let (n, peaks) = count_allocs(|| {
        let mut peaks = 0usize;
        let mut hint = 0.0;
        for pose in &poses {
            let Ok(p) = project(&robot, pose, hint) else {
                continue;
            };
            hint = p.gamma_ref_rad;
            for b in Branch::ALL {
                let Ok(set) = admissible_set(&robot, &p, b, margin) else {
                    continue;
                };
                let Ok(c) = NullSpaceCoeffs::new(&robot, &p) else {
                    continue;
                };
                sweep(&c, &set, &grid, &mut res);
                peaks += res.peaks().len();
            }
            // the control cycle's form: prepared limits, trig from the projection
            let Ok((p, trig, Ok(tri))) = project_with_triangle(&robot, pose, hint) else {
                continue;
            };
            let c = NullSpaceCoeffs::with_trig(&robot, &trig, tri);
            for b in Branch::ALL {
                let Ok((set, _)) = admissible_set_prepared(&limits, &p, &trig, &tri, b) else {
                    continue;
                };
                sweep(&c, &set, &grid, &mut res);
                peaks += res.peaks().len();
            }
        }
        peaks
    });
    assert!(peaks > 100, "the loop did real work");
    assert_eq!(n, 0, "kinematics allocated {n} times");
}

#[test]
fn controller_step_is_allocation_free() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let tuning = TuningParams::default();
    let home = Joints::from([
        0.0,
        30f64.to_radians(),
        0.0,
        -60f64.to_radians(),
        0.0,
        60f64.to_radians(),
        0.0,
    ]);
    let base = pose_of(&robot, &home);
    let mut ctrl = Controller::new(&robot, SafetyParams::default());
    let mut out = CycleOutput::default();
    let (mut ros, mut rt) = channels(tuning, 64);
    let dt_ns = 1_000_000i64;
    let mut q_meas = home;
    // Warm-up: start-up and the first tracking cycle.
    let mut now = 0i64;
    let js = |q: Joints, now: i64| {
        Some(JointSample {
            q_rad: q,
            received_ns: now,
            seq: now as u64,
        })
    };
    ctrl.step(
        &robot,
        &grid,
        &tuning,
        &CycleInput {
            now_ns: now,
            target: None,
            joints: js(q_meas, now),
        },
        &mut out,
    );
    now += dt_ns;
    let t0 = TargetSample {
        t_base_tcp: base,
        received_ns: now,
        seq: 1,
    };
    ctrl.step(
        &robot,
        &grid,
        &tuning,
        &CycleInput {
            now_ns: now,
            target: Some(t0),
            joints: js(q_meas, now),
        },
        &mut out,
    );
    assert_eq!(out.state, ControlState::Tracking);

    let cycles = 12_000;
    let mut states = [0u32; 3];
    let (n, ()) = count_allocs(|| {
        for k in 0..cycles {
            now += dt_ns;
            // from cycle 4000 to 6000 the target is streamed at 100 Hz (held in between)
            let tk = if (4000..6000).contains(&k) {
                (k / 10 * 10) as f64 * 1e-3
            } else {
                k as f64 * 1e-3
            };
            // a moving target (circle + rotation), with a jump, a NaN, an
            // unreachable and a stale phase, and a stale joint phase
            let mut pose = base;
            pose.translation.vector += Vector3::new(
                0.05 * (tk * 2.0).sin(),
                0.05 * (tk * 2.0).cos() - 0.05,
                0.02 * tk.sin(),
            );
            pose.rotation =
                UnitQuaternion::from_euler_angles(0.2 * tk.sin(), 0.0, 0.1 * tk) * pose.rotation;
            let mut stamp = now;
            match k {
                1000..=1001 => pose.translation.vector.x += 0.15,
                1500..=1600 => pose.translation = Translation3::new(f64::NAN, 0.0, 0.5),
                2000..=2100 => pose.translation = Translation3::new(2.0, 0.0, 0.5),
                2500..=3200 => stamp = 2_500 * dt_ns,
                _ => {}
            }
            let target = Some(TargetSample {
                t_base_tcp: pose,
                received_ns: stamp,
                seq: k as u64,
            });
            let jstamp = if (3500..3900).contains(&k) {
                3_500 * dt_ns
            } else {
                now
            };
            if let Some(q) = out.command_rad {
                q_meas = q;
            }
            ros.set_target(target);
            ros.set_joints(Some(JointSample {
                q_rad: q_meas,
                received_ns: jstamp,
                seq: k as u64,
            }));
            let (input, tun) = rt.read_inputs(now);
            ctrl.step(&robot, &grid, &tun, &input, &mut out);
            rt.push_record(CycleRecord {
                slots_lost_platform: 0,
                slots_lost_own: 0,
                output: out,
                now_ns: now,
                compute_ns: 0,
                period_error_ns: 0,
                overruns: 0,
                cycle: k as u64,
                dropped_records: 0,
            });
            if k % 100 == 0 {
                rt.publish_profile(&grid, ctrl.last_sweep(), &out, now, k as u64);
            }
            let s = match out.state {
                ControlState::Tracking => 0,
                ControlState::Holding(_) => 1,
                ControlState::Waiting => 2,
            };
            states[s] += 1;
        }
    });
    assert!(
        states[0] > 3000 && states[1] > 500,
        "both tracking and holding were exercised: {states:?}"
    );
    assert_eq!(
        n, 0,
        "Controller::step allocated {n} times in {cycles} cycles"
    );
}

/// The same for [`armangle::control::follow::PathFollower`]: a moving
/// target streamed at 1 kHz and at 100 Hz, with a jump, an unreachable and a
/// stale phase; warm-up outside the counted window.
#[test]
fn path_follower_step_is_allocation_free() {
    use armangle::control::follow::PathFollower;
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let tuning = TuningParams::default();
    let home = Joints::from([
        0.0,
        30f64.to_radians(),
        0.0,
        -60f64.to_radians(),
        0.0,
        60f64.to_radians(),
        0.0,
    ]);
    let base = pose_of(&robot, &home);
    let mut ctrl = PathFollower::new(&robot, SafetyParams::default());
    let mut out = CycleOutput::default();
    let dt_ns = 1_000_000i64;
    let mut now = 0i64;
    let run = |ctrl: &mut PathFollower, out: &mut CycleOutput, k: i64, now: i64| {
        let tk = if (2000..3000).contains(&k) {
            (k / 10 * 10) as f64 * 1e-3
        } else {
            k as f64 * 1e-3
        };
        let mut pose = base;
        pose.translation.vector += Vector3::new(
            0.05 * (tk * 2.0).sin(),
            0.05 * (tk * 2.0).cos() - 0.05,
            0.02 * tk.sin(),
        );
        pose.rotation =
            UnitQuaternion::from_euler_angles(0.2 * tk.sin(), 0.0, 0.1 * tk) * pose.rotation;
        let mut stamp = now;
        match k {
            1000..=1001 => pose.translation.vector.x += 0.15,
            1500..=1600 => pose.translation = Translation3::new(2.0, 0.0, 0.5),
            3500..=4000 => stamp = 3_500 * dt_ns,
            _ => {}
        }
        let input = CycleInput {
            now_ns: now,
            target: (k > 0).then_some(TargetSample {
                t_base_tcp: pose,
                received_ns: stamp,
                seq: k as u64,
            }),
            joints: Some(JointSample {
                q_rad: out.command_rad.unwrap_or(home),
                received_ns: now,
                seq: k as u64,
            }),
        };
        ctrl.step(&robot, &grid, &tuning, &input, out);
    };
    for k in 0..50 {
        run(&mut ctrl, &mut out, k, now);
        now += dt_ns;
    }
    assert_eq!(out.state, ControlState::Tracking);
    let (n, ()) = count_allocs(|| {
        for k in 50..6000 {
            run(&mut ctrl, &mut out, k, now);
            now += dt_ns;
        }
    });
    assert_eq!(n, 0, "PathFollower::step allocated {n} times");
    assert!(out.command_rad.is_some());
}

/// The arm-angle planner after set-up: filling its rows from poses (a
/// moving window over a ring of rows, as a receding horizon does) and
/// planning over them, from a free start and from a given λ, completed and
/// blocked, allocate nothing.
#[test]
fn planner_is_allocation_free_after_set_up() {
    use armangle::control::plan::{PlanEnd, PlanParams, Planner, Start};
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let params: Vec<_> = (0..600)
        .map(|k| project(&robot, &pose_of(&robot, &config(k)), 0.0).unwrap())
        .collect();
    let n = 200;
    let mut pl = Planner::new(&robot, &grid, n, PlanParams::default()).unwrap();
    for (k, p) in params.iter().take(n).enumerate() {
        pl.set_sample(&robot, k, p, k as f64, 0.01);
    }
    pl.plan(0, n, Start::Free).unwrap();
    let (allocs, ends) = count_allocs(|| {
        let (mut completed, mut blocked, mut mu) = (0, 0, 0.0);
        for (shift, p) in params.iter().enumerate().skip(n) {
            // the newest sample replaces the oldest row
            let first = (shift + 1) % n;
            // one pose out of reach blocks the plans while it is in the window
            let mut p = *p;
            if shift == 300 {
                p.r_ref_m = 5.0;
            }
            pl.set_sample(&robot, shift % n, &p, shift as f64, 0.01);
            let start = if shift % 2 == 0 {
                Start::Free
            } else {
                Start::Lambda(0.3)
            };
            let Ok(r) = pl.plan(first, n, start) else {
                continue;
            };
            mu += pl.mu().iter().sum::<f64>() + pl.lambda_rad().len() as f64;
            match r.end {
                PlanEnd::Completed => completed += 1,
                PlanEnd::Blocked { .. } => blocked += 1,
            }
        }
        (completed, blocked, mu)
    });
    assert_eq!(allocs, 0, "the planner allocated {allocs} times");
    assert_eq!(
        ends.0 + ends.1,
        params.len() - n,
        "every plan ran: {ends:?}"
    );
    assert!(ends.0 > 0 && ends.1 > 0, "both ends exercised: {ends:?}");
}

#[test]
fn horizon_plans_and_the_planned_follower_are_allocation_free() {
    use armangle::control::follow::PathFollower;
    use armangle::control::horizon::{HorizonPlanner, LambdaPlan};
    use armangle::control::plan::{PlanParams, Start};
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let q0 = config(0);
    let mut q1 = q0;
    q1[0] += 0.2;
    q1[3] += 0.1;
    // a joint-space line sampled every 10 ms for 2 s
    let poses: Vec<_> = (0..=200)
        .map(|k| pose_of(&robot, &(q0 + (q1 - q0) * (k as f64 / 200.0))))
        .collect();
    let times: Vec<f64> = (0..=200).map(|k| k as f64 * 0.01).collect();
    let mut hp = HorizonPlanner::new(&robot, &grid, PlanParams::default()).unwrap();
    let mut plan = Box::<LambdaPlan>::default();
    let mut f = PathFollower::new(&robot, SafetyParams::default());
    let tuning = TuningParams::default();
    let mut out = CycleOutput::default();
    let (allocs, planned) = count_allocs(|| {
        let mut q = q0;
        for k in 0..3000usize {
            let now = k as i64 * 1_000_000;
            if k.is_multiple_of(20) {
                let i = (k / 10).min(200);
                let ok = hp
                    .plan(
                        &robot,
                        &poses[i..],
                        &times[i..],
                        Start::Lambda(out.lambda_rad),
                        now,
                        &mut plan,
                    )
                    .is_ok();
                if ok {
                    f.set_plan(&plan);
                }
            }
            let input = CycleInput {
                now_ns: now,
                target: Some(TargetSample {
                    t_base_tcp: poses[(k / 10).min(200)],
                    received_ns: now,
                    seq: k as u64 + 1,
                }),
                joints: Some(JointSample {
                    q_rad: q,
                    received_ns: now,
                    seq: k as u64 + 1,
                }),
            };
            f.step(&robot, &grid, &tuning, &input, &mut out);
            if let Some(c) = out.command_rad {
                q = c;
            }
        }
        f.stats().planned_cycles
    });
    assert_eq!(
        allocs, 0,
        "planning or the planned follower allocated {allocs} times"
    );
    assert!(planned > 500, "the plan was used in {planned} cycles");
}

/// The node's planner thread replans as the node does (over the announced
/// path, then over the extrapolated stream) without allocating, and the
/// follower takes its plans.
#[test]
fn receding_replans_are_allocation_free() {
    use armangle::control::follow::PathFollower;
    use armangle::control::horizon::LambdaPlan;
    use armangle::control::plan::PlanParams;
    use armangle::control::receding::{
        AnnouncedPath, PlanFeedback, PlanSource, Receding, StreamPair, StreamSample,
    };
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let q0 = config(0);
    let mut q1 = q0;
    q1[0] += 0.2;
    q1[3] += 0.1;
    let poses: Vec<_> = (0..=200)
        .map(|k| pose_of(&robot, &(q0 + (q1 - q0) * (k as f64 / 200.0))))
        .collect();
    let times: Vec<f64> = (0..=200).map(|k| k as f64 * 0.01).collect();
    let path = AnnouncedPath::new(&poses, Some(&times)).unwrap();
    let mut r = Receding::new(&robot, &grid, PlanParams::default()).unwrap();
    let mut plan = Box::<LambdaPlan>::default();
    let mut f = PathFollower::new(&robot, SafetyParams::default());
    let tuning = TuningParams::default();
    let mut out = CycleOutput::default();
    let (allocs, (from_path, from_stream)) = count_allocs(|| {
        let (mut q, mut pair) = (q0, StreamPair::default());
        let (mut from_path, mut from_stream) = (0u32, 0u32);
        for k in 0..3000usize {
            let now = k as i64 * 1_000_000;
            let target = TargetSample {
                t_base_tcp: poses[(k / 10).min(200)],
                received_ns: now,
                seq: k as u64 / 10 + 1,
            };
            if k.is_multiple_of(10) {
                pair = pair.push(StreamSample {
                    pose: target.t_base_tcp,
                    received_ns: now,
                    seq: target.seq,
                });
            }
            if k.is_multiple_of(20) {
                let fb = PlanFeedback {
                    command_rad: out.command_rad,
                    lambda_rad: out.lambda_rad,
                    branch: out.branch,
                    tracking: out.command_rad.is_some(),
                };
                // the first half with the announced path, then without
                let announced = (k < 1500).then_some(&path);
                match r
                    .replan(&robot, &fb, announced, &pair, now, &mut plan)
                    .source
                {
                    PlanSource::Path => from_path += 1,
                    PlanSource::Stream => from_stream += 1,
                    PlanSource::None => {}
                }
                f.set_plan(&plan);
            }
            let input = CycleInput {
                now_ns: now,
                target: Some(target),
                joints: Some(JointSample {
                    q_rad: q,
                    received_ns: now,
                    seq: k as u64 + 1,
                }),
            };
            f.step(&robot, &grid, &tuning, &input, &mut out);
            if let Some(c) = out.command_rad {
                q = c;
            }
        }
        (from_path, from_stream)
    });
    assert_eq!(allocs, 0, "{allocs} heap allocations while replanning");
    assert!(from_path > 20, "only {from_path} plans over the path");
    assert!(from_stream > 20, "only {from_stream} plans over the stream");
}
