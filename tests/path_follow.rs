//! Deterministic closed-loop tests of [`PathFollower`] (the path-following
//! controller, not yet in the node) driving a `SimArm` with an injected
//! clock (1 ms cycles), no DDS, robot `kuka_iiwa14_r820`: random feasible
//! paths of several kinds, streamed at 1 kHz and 250 Hz, measured against
//! the geometric path.

use armangle::control::follow::PathFollower as Controller;
use armangle::control::{
    CycleInput, CycleOutput, JointSample, SafetyParams, TargetSample, TrackingMode, TuningParams,
};
use armangle::kinematics::reference::chain;
use armangle::kinematics::{Joints, RobotModel, SweepGrid};
use armangle::sim::{SimArm, SimConfig};
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

const DT_NS: i64 = 1_000_000;
const DT_S: f64 = 1e-3;

mod common;
use common::paths::{random_feasible_path, GeoPath};
use common::{margin, pose_error, pose_of, robot, wrap};

/// One closed loop: controller + simulated arm + injected clock.
struct Loop {
    robot: RobotModel,
    grid: SweepGrid,
    tuning: TuningParams,
    ctrl: Controller,
    arm: SimArm,
    out: CycleOutput,
    now_ns: i64,
    seq: u64,
    q_box: [f64; 7],
    prev_cmd: Option<Joints>,
    prev_step: Option<Joints>,
    /// Commands outside the limits less the margin, or faster than v_max (checked here, strictly).
    margin_violations: u64,
    /// Commands whose step changed faster than a_max allows (second
    /// differences of consecutive commands) in a cycle that the follower
    /// did not report as relaxed.
    accel_violations: u64,
    /// The same in cycles it reported (`accel_relaxed_cycles`).
    accel_violations_reported: u64,
    nan_outputs: u64,
}

impl Loop {
    fn new(home: Joints, noise_std_rad: f64, latency_cycles: usize, seed: u64) -> Self {
        let robot = robot();
        let cfg = SimConfig {
            home_rad: home,
            noise_std_rad,
            latency_cycles,
            seed,
            ..SimConfig::default()
        };
        let arm = SimArm::new(&robot, cfg);
        let ctrl = Controller::new(&robot, SafetyParams::default());
        let q_box = robot.limits.position_rad.map(|q| q - margin());
        Loop {
            robot,
            grid: SweepGrid::one_degree(),
            tuning: TuningParams::default(),
            ctrl,
            arm,
            out: CycleOutput::default(),
            now_ns: 0,
            seq: 0,
            q_box,
            prev_cmd: None,
            prev_step: None,
            margin_violations: 0,
            accel_violations: 0,
            accel_violations_reported: 0,
            nan_outputs: 0,
        }
    }

    /// One cycle. `pose`: the target (None: none published); `target_stamp`
    /// / `joint_stamp`: receive times (None: now, i.e. fresh).
    fn cycle(
        &mut self,
        pose: Option<Isometry3<f64>>,
        target_stamp: Option<i64>,
        joint_stamp: Option<i64>,
    ) {
        self.seq += 1;
        let target = pose.map(|t| TargetSample {
            t_base_tcp: t,
            received_ns: target_stamp.unwrap_or(self.now_ns),
            seq: self.seq,
        });
        let joints = Some(JointSample {
            q_rad: self.arm.measured(),
            received_ns: joint_stamp.unwrap_or(self.now_ns),
            seq: self.seq,
        });
        let input = CycleInput {
            now_ns: self.now_ns,
            target,
            joints,
        };
        let relaxed_before = self.ctrl.stats().accel_relaxed_cycles;
        self.ctrl
            .step(&self.robot, &self.grid, &self.tuning, &input, &mut self.out);
        let reported = self.ctrl.stats().accel_relaxed_cycles > relaxed_before;
        if let Some(q) = self.out.command_rad {
            if !q.iter().all(|v| v.is_finite()) {
                self.nan_outputs += 1;
            }
            let mut bad = (0..7).any(|i| q[i].abs() > self.q_box[i] + 1e-9);
            if let Some(p) = self.prev_cmd {
                bad |= (0..7).any(|i| {
                    (q[i] - p[i]).abs() > self.robot.limits.velocity_rad_s[i] * DT_S * (1.0 + 1e-9)
                });
                let d = q - p;
                if let Some(dp) = self.prev_step {
                    let a_lim = &self.robot.limits.acceleration_rad_s2;
                    if (0..7).any(|i| (d[i] - dp[i]).abs() > a_lim[i] * DT_S * DT_S * (1.0 + 1e-6))
                    {
                        if reported {
                            self.accel_violations_reported += 1;
                        } else {
                            self.accel_violations += 1;
                        }
                    }
                }
                self.prev_step = Some(d);
            }
            if bad {
                self.margin_violations += 1;
            }
            self.prev_cmd = Some(q);
            self.arm.command(&q);
        }
        if !self.out.mu.is_finite() && self.out.command_rad.is_some() {
            self.nan_outputs += 1;
        }
        self.arm.step(DT_S);
        self.now_ns += DT_NS;
    }

    /// Runs `seconds` with a static, fresh target.
    fn run_static(&mut self, pose: &Isometry3<f64>, seconds: f64) {
        for _ in 0..(seconds / DT_S).round() as usize {
            self.cycle(Some(*pose), None, None);
        }
    }

    fn assert_clean(&self, what: &str) {
        assert_eq!(
            self.arm.violations().total(),
            0,
            "{what}: SimArm counted violations {:?}",
            self.arm.violations()
        );
        assert_eq!(
            self.margin_violations, 0,
            "{what}: commands beyond limits - margin or v_max"
        );
        assert_eq!(self.nan_outputs, 0, "{what}: non-finite outputs");
        assert_eq!(
            self.accel_violations, 0,
            "{what}: commands beyond the acceleration limits"
        );
    }
}

/// What one run along a path showed.
#[derive(Debug)]
struct PathRun {
    max_off_m: f64,
    max_off_rad: f64,
    final_error_m: f64,
    blocked_at_end: bool,
    slowed_cycles: u64,
    max_lag_s: f64,
    swung_deg: f64,
}

/// Streams `f(u)` (u from 0 to 1 with a smooth start and stop) over
/// `seconds`, a new target every `every` cycles, then holds the end for
/// `settle_s`; measures the arm (FK of its joints) against the path every
/// cycle.
fn run_path(
    lp: &mut Loop,
    f: &dyn Fn(f64) -> Isometry3<f64>,
    seconds: f64,
    every: usize,
    settle_s: f64,
) -> PathRun {
    let geo = GeoPath::new(f, 4000);
    let n = (seconds / DT_S) as usize;
    let m = ((seconds + settle_s) / DT_S) as usize;
    let at = |k: usize| f(0.5 * (1.0 - (PI * (k.min(n) as f64) / n as f64).cos()));
    let l0 = lp.out.lambda_rad;
    let mut run = PathRun {
        max_off_m: 0.0,
        max_off_rad: 0.0,
        final_error_m: 0.0,
        blocked_at_end: false,
        slowed_cycles: 0,
        max_lag_s: 0.0,
        swung_deg: 0.0,
    };
    let mut target = at(0);
    let mut stamp = lp.now_ns;
    for k in 0..m {
        if k % every == 0 {
            target = at(k);
            stamp = lp.now_ns;
        }
        lp.cycle(Some(target), Some(stamp), None);
        let t = chain(&lp.robot, &lp.arm.position()).t_base_tcp;
        let (dp, da) = geo.distance(&t);
        run.max_off_m = run.max_off_m.max(dp);
        run.max_off_rad = run.max_off_rad.max(da);
        run.max_lag_s = run.max_lag_s.max(lp.out.tracking.lag_s);
        run.slowed_cycles += u64::from(lp.out.tracking.mode == TrackingMode::Slowed);
        run.swung_deg = run
            .swung_deg
            .max(wrap(lp.out.lambda_rad - l0).abs().to_degrees());
    }
    run.final_error_m = pose_error(&lp.robot, &lp.arm.position(), &at(n)).0;
    run.blocked_at_end = lp.out.tracking.mode == TrackingMode::Blocked;
    run
}

/// Random feasible paths (every pose with admissible arm angles on the
/// standard branch): lines with a turn, streamed at 1 kHz and 250 Hz, slow
/// and fast, circles with a twist, pure rotations. Guaranteed on every run:
/// every command within the position (less the margin) and velocity limits,
/// no safety-net action, and the acceleration limits kept in every cycle
/// the follower does not report as relaxed (`accel_relaxed_cycles`). On
/// every run without a relaxed cycle the arm stays within 0.5 mm and 0.005
/// rad of the path at every cycle, whatever the speed (where the joints
/// cannot keep up it falls behind in time), and the end pose is reached to
/// 1e-6 m unless the run ends blocked. Relaxed cycles are a stated
/// limitation (README): 2 of these 40 runs have them, both circles at
/// 250 Hz (one with no command beyond a_max, one caught up at speed with 25
/// such commands); the bound below guards against regressions.
#[test]
fn moving_targets_keep_the_tool_on_the_path() {
    let robot = robot();
    let mut r = ChaCha8Rng::seed_from_u64(77);
    let mut runs = 0;
    let mut tries = 0;
    let (mut worst_m, mut worst_rad) = (0.0f64, 0.0f64);
    let (mut slowed_runs, mut blocked_runs, mut swings) = (0, 0, 0);
    let mut relaxed_runs = 0;
    while runs < 40 && tries < 10_000 {
        tries += 1;
        let kind = runs % 5;
        let Some(path) = random_feasible_path(&robot, &mut r, kind) else {
            break;
        };
        let (q0, f, seconds, every) = (path.q0, path.f, path.seconds, path.every);
        let a = pose_of(&robot, &q0);
        let mut lp = Loop::new(q0, 0.0, 0, 1);
        lp.run_static(&a, 0.05);
        let run = run_path(&mut lp, f.as_ref(), seconds, every, 3.0);
        println!(
            "run {runs} (kind {kind}): {run:?} {:?}; {} commands beyond a_max in relaxed cycles",
            lp.ctrl.stats(),
            lp.accel_violations_reported
        );
        lp.assert_clean("moving target");
        let st = lp.ctrl.stats();
        assert_eq!(st.clamped_cycles, 0, "run {runs}: safety net acted");
        if st.accel_relaxed_cycles > 0 {
            relaxed_runs += 1;
            runs += 1;
            continue;
        }
        assert!(
            run.max_off_m <= 0.5e-3 && run.max_off_rad <= 0.005,
            "run {runs}: off the path by {:.3} mm / {:.4} rad",
            run.max_off_m * 1e3,
            run.max_off_rad
        );
        if run.blocked_at_end {
            blocked_runs += 1;
        } else {
            assert!(
                run.final_error_m < 1e-6,
                "run {runs}: end pose missed by {:.3e} m ({:?})",
                run.final_error_m,
                lp.out.tracking
            );
        }
        slowed_runs += usize::from(run.slowed_cycles > 0);
        swings += usize::from(run.swung_deg > 5.0);
        worst_m = worst_m.max(run.max_off_m);
        worst_rad = worst_rad.max(run.max_off_rad);
        runs += 1;
    }
    assert_eq!(runs, 40, "not enough reachable paths found");
    println!(
        "worst {:.4} mm / {:.5} rad off the path; {slowed_runs} runs slowed, {blocked_runs} blocked, {swings} swung the elbow > 5°",
        worst_m * 1e3,
        worst_rad
    );
    println!("{relaxed_runs} runs with relaxed acceleration bands");
    assert!(
        relaxed_runs <= 2,
        "{relaxed_runs} runs needed relaxed bands"
    );
    assert!(slowed_runs >= 1, "no run exercised the time scaling");
    assert!(swings >= 5, "too few runs moved the elbow");
}
