//! Benchmark of one node cycle's computation, `Controller::step`, in a hot
//! closed loop (controller + `SimArm`, injected 1 ms clock, no DDS) on
//! `kuka_iiwa14_r820`, with a moving target: smooth joint-space segments
//! between seeded random configurations, through FK, so the pose, the elbow
//! and the chosen peak all move. Baseline run alongside: the kinematics
//! cycle alone (projection + coefficients + admissible set + 1° sweep) on the
//! same targets.
//!
//! Prints the per-step time distribution (p50 / p99 / max) and the ratio to
//! the baseline, and the same step paced at 1 ms with a sleep in between,
//! as in the node (run it with and without `/dev/cpu_dma_latency` held at
//! 0 to see what the CPU's idle state costs the next step). The node's own
//! figure (`bench_node.sh`) adds what a hot loop hides: wake-up on a cold
//! cache, preemption, hand-offs.
//!
//! Last, hostile input: a new target of a random kind (reachable, anywhere,
//! out of reach, wrist on the base axis, stretched arm) every 1..20 cycles,
//! run three times identically; the per-cycle least of the three is the
//! step's own worst case, free of the interruptions that set a single run's
//! maximum.
//!
//! Run: `cargo bench --bench controller`.

use armangle::control::step::Controller;
use armangle::control::{
    CycleInput, CycleOutput, JointSample, SafetyParams, TargetSample, TuningParams,
};
use armangle::kinematics::admissible::admissible_set_prepared;
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::{
    elbow_triangle, fk, project_with_trig, Branch, Joints, NullSpaceCoeffs, PositionLimits,
    RobotModel, SweepGrid, SweepResult,
};
use armangle::rt::clock::{now_ns, sleep_until_ns};
use armangle::sim::{SimArm, SimConfig};
use criterion::black_box;
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use std::time::Instant;

const DT_NS: i64 = 1_000_000;
const SEGMENT_CYCLES: usize = 8000;
const SEGMENTS: usize = 8;
/// Cycles of the paced round (10 s at 1 ms).
const PACED_CYCLES: usize = 10_000;
/// Cycles of the hostile-input round.
const HOSTILE_CYCLES: usize = 200_000;

/// A seeded random configuration on the standard branch, well inside the limits.
fn random_config(robot: &RobotModel, r: &mut rand_chacha::ChaCha8Rng) -> Joints {
    let lim = |i: usize| robot.limits.position_rad[i] - 0.35;
    Joints::from_fn(|i, _| match i {
        1 | 5 => r.gen_range(0.25..lim(i)),
        3 => -r.gen_range(0.4..lim(i)),
        _ => r.gen_range(-lim(i)..lim(i)),
    })
}

/// The target stream: cosine-blended joint-space segments through FK.
fn targets(robot: &RobotModel) -> Vec<Isometry3<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut a = SimConfig::default().home_rad;
    let mut out = Vec::with_capacity(SEGMENTS * SEGMENT_CYCLES);
    for _ in 0..SEGMENTS {
        let b = random_config(robot, &mut rng);
        for k in 0..SEGMENT_CYCLES {
            let s = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / SEGMENT_CYCLES as f64).cos();
            let q = a + (b - a) * s;
            out.push(fk(robot, &q, 0.0).unwrap().t_base_tcp);
        }
        a = b;
    }
    out
}

/// Cycle k's input: target t and the arm's measured joints, both fresh.
fn cycle_input(k: usize, t: &Isometry3<f64>, arm: &mut SimArm) -> CycleInput {
    let now_ns = k as i64 * DT_NS;
    CycleInput {
        now_ns,
        target: Some(TargetSample {
            t_base_tcp: *t,
            received_ns: now_ns,
            seq: k as u64,
        }),
        joints: Some(JointSample {
            q_rad: arm.measured(),
            received_ns: now_ns,
            seq: k as u64,
        }),
    }
}

/// Kinds of hostile target in [`hostile_round`].
const HOSTILE_KINDS: [&str; 5] = [
    "reachable, random configuration",
    "random position in a 3 m cube, random orientation",
    "out of reach (5 m away)",
    "wrist on the base axis",
    "stretched arm",
];

/// A target of kind `kind` for [`hostile_round`].
fn hostile_target(
    robot: &RobotModel,
    kind: usize,
    r: &mut rand_chacha::ChaCha8Rng,
) -> Isometry3<f64> {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    let rot = UnitQuaternion::from_euler_angles(
        r.gen_range(-3.1..3.1),
        r.gen_range(-1.5..1.5),
        r.gen_range(-3.1..3.1),
    );
    match kind {
        0 => fk(robot, &random_config(robot, r), 0.0).unwrap().t_base_tcp,
        1 => Isometry3::from_parts(
            Translation3::new(
                r.gen_range(-1.5..1.5),
                r.gen_range(-1.5..1.5),
                r.gen_range(-0.5..2.5),
            ),
            rot,
        ),
        2 => Isometry3::from_parts(Translation3::new(5.0, 0.0, 0.5), rot),
        3 => {
            // the wrist straight above the shoulder: only z and the flange offset along the tool axis
            let z = robot.d_bs_m + r.gen_range(0.3..0.75);
            let t = Isometry3::from_parts(Translation3::new(0.0, 0.0, z), rot);
            let w = t.rotation * Vector3::z() * robot.d_wt_m();
            Isometry3::from_parts(Translation3::from(t.translation.vector + w), rot)
        }
        _ => {
            let mut q = random_config(robot, r);
            q[3] = 0.0;
            fk(robot, &q, 0.0).unwrap().t_base_tcp
        }
    }
}

/// Hostile input, hot: every 1..20 cycles a new target of a random kind
/// (jumps anywhere, out of reach, singular), the arm following the
/// commands; returns each cycle's (kind of its target, step time \[ns\]).
/// Panics if the arm sees a limit violation.
fn hostile_round(robot: &RobotModel, grid: &SweepGrid, tuning: &TuningParams) -> Vec<(usize, u64)> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let mut ctrl = Controller::new(robot, SafetyParams::default());
    let mut arm = SimArm::new(robot, SimConfig::default());
    let mut out = CycleOutput::default();
    let mut times = Vec::with_capacity(HOSTILE_CYCLES);
    let mut t = fk(robot, &SimConfig::default().home_rad, 0.0)
        .unwrap()
        .t_base_tcp;
    let mut kind = 0;
    for k in 0..HOSTILE_CYCLES {
        // a new target every 1..20 cycles
        if rng.gen_range(0..20) == 0 || k == 0 {
            kind = rng.gen_range(0..HOSTILE_KINDS.len());
            t = hostile_target(robot, kind, &mut rng);
        }
        let input = cycle_input(k, &t, &mut arm);
        let t0 = Instant::now();
        ctrl.step(robot, grid, tuning, black_box(&input), &mut out);
        times.push((kind, t0.elapsed().as_nanos() as u64));
        follow(&mut arm, &out);
    }
    assert_eq!(
        arm.violations().total(),
        0,
        "hostile input must not violate a limit"
    );
    times
}

/// The arm takes the cycle's command (if any) and moves on by one cycle.
fn follow(arm: &mut SimArm, out: &CycleOutput) {
    if let Some(q) = out.command_rad {
        arm.command(&q);
    }
    arm.step(1e-3);
}

fn quantile(sorted: &[u64], q: f64) -> u64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let robot = RobotModel::kuka_iiwa14_r820();
    let grid = SweepGrid::one_degree();
    let tuning = TuningParams::default();
    let targets = targets(&robot);

    let mut times = Vec::with_capacity(targets.len());
    let mut tracking = 0usize;
    let mut replans = 0u64;
    for round in 0..2 {
        times.clear();
        tracking = 0;
        let mut ctrl = Controller::new(&robot, SafetyParams::default());
        let mut arm = SimArm::new(&robot, SimConfig::default());
        let mut out = CycleOutput::default();
        for (k, t) in targets.iter().enumerate() {
            let input = cycle_input(k, t, &mut arm);
            let t0 = Instant::now();
            ctrl.step(&robot, &grid, &tuning, black_box(&input), &mut out);
            let dt = t0.elapsed().as_nanos() as u64;
            if round == 1 {
                times.push(dt);
            }
            tracking += usize::from(out.state == armangle::control::ControlState::Tracking);
            follow(&mut arm, &out);
        }
        assert_eq!(
            arm.violations().total(),
            0,
            "the benchmark loop must be clean"
        );
        replans = ctrl.stats().filter_replans;
    }
    times.sort_unstable();

    // The path follower on the same targets and the same simulated arm.
    let mut ftimes = Vec::with_capacity(targets.len());
    for round in 0..2 {
        ftimes.clear();
        let mut ctrl =
            armangle::control::follow::PathFollower::new(&robot, SafetyParams::default());
        let mut arm = SimArm::new(&robot, SimConfig::default());
        let mut out = CycleOutput::default();
        for (k, t) in targets.iter().enumerate() {
            let input = cycle_input(k, t, &mut arm);
            let t0 = Instant::now();
            ctrl.step(&robot, &grid, &tuning, black_box(&input), &mut out);
            let dt = t0.elapsed().as_nanos() as u64;
            if round == 1 {
                ftimes.push(dt);
            }
            follow(&mut arm, &out);
        }
    }
    ftimes.sort_unstable();

    // Paced: the same loop over the first PACED_CYCLES targets, but each step
    // starts at an absolute 1 ms deadline after sleeping, as in the node. The
    // difference to the hot loop is what sleeping costs the step (cold
    // caches and TLB, a parked CPU), without DDS or the other threads.
    let mut paced = Vec::with_capacity(PACED_CYCLES);
    // the paced times split by whether rsruckig planned in that cycle
    let (mut paced_plan, mut paced_pass) = (Vec::new(), Vec::new());
    {
        let mut ctrl = Controller::new(&robot, SafetyParams::default());
        let mut arm = SimArm::new(&robot, SimConfig::default());
        let mut out = CycleOutput::default();
        let mut deadline = now_ns() + DT_NS;
        for (k, t) in targets.iter().take(PACED_CYCLES).enumerate() {
            sleep_until_ns(deadline);
            deadline += DT_NS;
            let input = cycle_input(k, t, &mut arm);
            let plans0 = ctrl.stats().filter_replans;
            let t0 = Instant::now();
            ctrl.step(&robot, &grid, &tuning, black_box(&input), &mut out);
            let dt = t0.elapsed().as_nanos() as u64;
            paced.push(dt);
            if ctrl.stats().filter_replans > plans0 {
                paced_plan.push(dt);
            } else {
                paced_pass.push(dt);
            }
            follow(&mut arm, &out);
        }
    }
    paced.sort_unstable();
    paced_plan.sort_unstable();
    paced_pass.sort_unstable();

    // Baseline: the kinematics cycle alone on the same targets.
    let mut res = SweepResult::default();
    let limits = PositionLimits::new(&robot, 0.0);
    let mut base = Vec::with_capacity(targets.len());
    for _ in 0..2 {
        base.clear();
        let mut hint = 0.0;
        for t in &targets {
            let t0 = Instant::now();
            if let Ok((p, trig)) = project_with_trig(&robot, black_box(t), hint) {
                hint = p.gamma_ref_rad;
                if let Ok(tri) = elbow_triangle(&robot, p.r_ref_m) {
                    let c = NullSpaceCoeffs::with_trig(&robot, &trig, tri);
                    if let Ok((set, _)) =
                        admissible_set_prepared(&limits, &p, &trig, &tri, Branch::STANDARD)
                    {
                        sweep(&c, &set, &grid, &mut res);
                        black_box(res.global_peak());
                    }
                }
            }
            base.push(t0.elapsed().as_nanos() as u64);
        }
    }
    base.sort_unstable();

    let f = |v: &[u64], q: f64| quantile(v, q) as f64 / 1e3;
    println!(
        "=== controller step, {} cycles ({} tracking), hot loop ===",
        times.len(),
        tracking
    );
    // one line of p50 / p99 / max of sorted step times
    let row = |label: &str, v: &[u64], note: &str| {
        println!(
            "{label:<18} p50 {:7.2} µs   p99 {:7.2} µs   max {:8.2} µs   {note}",
            f(v, 0.5),
            f(v, 0.99),
            f(v, 1.0)
        )
    };
    row(
        "Controller::step",
        &times,
        "(node goal: p99 ≤ 20 µs incl. wake-up)",
    );
    row(
        "PathFollower::step",
        &ftimes,
        "(the same targets; goal p99 ≤ 10 µs)",
    );
    row(
        "paced at 1 ms",
        &paced,
        &format!("({} cycles, sleeping between steps)", paced.len()),
    );
    if !paced_plan.is_empty() {
        row(
            "  rsruckig planned",
            &paced_plan,
            &format!("({} cycles)", paced_plan.len()),
        );
    }
    if !paced_pass.is_empty() {
        row(
            "  passed through",
            &paced_pass,
            &format!("({} cycles)", paced_pass.len()),
        );
    }
    row("kinematics cycle", &base, "(baseline)");
    println!(
        "rsruckig ran in {:.1} % of the cycles (the others passed the reference through)",
        100.0 * replans as f64 / times.len() as f64
    );
    println!(
        "ratio step / kinematics at p50: {:.1} ×",
        f(&times, 0.5) / f(&base, 0.5)
    );
    // Three identical runs (seeded input, injected clock: the same steps);
    // per cycle the least of the three times: a cycle slow in all three is
    // slow by its computation, one slow once was interrupted.
    let runs: Vec<_> = (0..3)
        .map(|_| hostile_round(&robot, &grid, &tuning))
        .collect();
    let hostile: Vec<(usize, u64)> = (0..runs[0].len())
        .map(|i| (runs[0][i].0, runs.iter().map(|r| r[i].1).min().unwrap_or(0)))
        .collect();
    let mut all: Vec<u64> = hostile.iter().map(|h| h.1).collect();
    all.sort_unstable();
    let mut first: Vec<u64> = runs[0].iter().map(|h| h.1).collect();
    first.sort_unstable();
    println!(
        "=== hostile input, {} cycles: a new target of a random kind every 1..20 cycles ===",
        all.len()
    );
    row("one run", &first, "");
    row("least of 3 runs", &all, "(the step's own worst case)");
    for (kind, name) in HOSTILE_KINDS.iter().enumerate() {
        let mut v: Vec<u64> = hostile
            .iter()
            .filter(|h| h.0 == kind)
            .map(|h| h.1)
            .collect();
        if v.is_empty() {
            continue;
        }
        v.sort_unstable();
        row(&format!("  {name:<50}"), &v, "");
    }
}
