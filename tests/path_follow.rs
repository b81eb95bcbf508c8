//! Deterministic closed-loop tests of [`PathFollower`] (the node's
//! controller) driving a `SimArm` with an injected clock (1 ms cycles), no
//! DDS, robot `kuka_iiwa14_r820`: random feasible paths of several kinds,
//! streamed at 1 kHz and 250 Hz, measured against the geometric path; with
//! the greedy rule alone and with the node's planner over the extrapolated
//! stream ([`Receding`], replanned every 20 cycles as the planner thread
//! does at 50 Hz).

use armangle::control::follow::PathFollower as Controller;
use armangle::control::horizon::LambdaPlan;
use armangle::control::plan::PlanParams;
use armangle::control::receding::{PlanFeedback, Receding, StreamPair, StreamSample};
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
    /// The node's planner over the extrapolated stream, when planned.
    planner: Option<Planner>,
}

/// The planner thread's part, run in the loop every [`REPLAN_CYCLES`].
struct Planner {
    receding: Receding,
    plan: Box<LambdaPlan>,
    stream: StreamPair,
    cycle: u64,
}

/// The planner thread's period, in cycles.
const REPLAN_CYCLES: u64 = 20;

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
            planner: None,
        }
    }

    /// The same loop with the node's planner (tuning's λ rate cap).
    fn planned(mut self) -> Self {
        let params = PlanParams {
            lambda_rate_max_rad_s: self.tuning.lambda_rate_max_rad_s,
            ..PlanParams::default()
        };
        self.planner = Some(Planner {
            receding: Receding::new(&self.robot, &self.grid, params).expect("planner"),
            plan: Box::default(),
            stream: StreamPair::default(),
            cycle: 0,
        });
        self
    }

    /// The planner's step before a cycle: a new target joins the stream,
    /// and every [`REPLAN_CYCLES`] it replans from the last output.
    fn replan(&mut self, target: Option<&TargetSample>) {
        let Some(p) = self.planner.as_mut() else {
            return;
        };
        if let Some(t) = target {
            if p.stream
                .newest
                .is_none_or(|n| n.received_ns != t.received_ns)
            {
                p.stream = p.stream.push(StreamSample {
                    pose: t.t_base_tcp,
                    received_ns: t.received_ns,
                    seq: t.seq,
                });
            }
        }
        if p.cycle.is_multiple_of(REPLAN_CYCLES) {
            let o = &self.out;
            let fb = PlanFeedback::from_output(o);
            p.receding
                .replan(&self.robot, &fb, None, &p.stream, self.now_ns, &mut p.plan);
            self.ctrl.set_plan(&p.plan);
        }
        p.cycle += 1;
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
        self.replan(target.as_ref());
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
    /// Mean μ of the arm over the motion and the hold.
    mean_mu: f64,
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
        mean_mu: 0.0,
    };
    let mut mu_sum = 0.0;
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
        mu_sum += armangle::kinematics::mu_from_joints(&lp.robot, &lp.arm.position());
    }
    run.mean_mu = mu_sum / m.max(1) as f64;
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

/// The tool pointing down (flange z along −z of the base), turned `yaw_rad`
/// about the vertical, at `p`.
fn down(p: [f64; 3], yaw_rad: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        nalgebra::Translation3::new(p[0], p[1], p[2]),
        nalgebra::UnitQuaternion::from_euler_angles(PI, 0.0, yaw_rad),
    )
}

/// The motion streams new users try first (tool down, smooth start and
/// stop): a 0.24 m line with a 35° turn in 3 s and in 1 s, a 0.1 m circle
/// with a ±20° twist in 6 s, and a line at 0.7 m height passing 0.14 m from
/// the base axis in 3 s.
#[allow(clippy::type_complexity)]
fn first_streams() -> Vec<(&'static str, Box<dyn Fn(f64) -> Isometry3<f64>>, f64)> {
    let line = |u: f64| down([0.55, -0.12 + 0.24 * u, 0.35], 35f64.to_radians() * u);
    vec![
        ("line 3 s", Box::new(line), 3.0),
        ("line 1 s", Box::new(line), 1.0),
        (
            "circle 6 s",
            Box::new(|u: f64| {
                let a = 2.0 * PI * u;
                down(
                    [0.6 + 0.1 * a.cos(), 0.1 * a.sin(), 0.4],
                    20f64.to_radians() * a.sin(),
                )
            }),
            6.0,
        ),
        (
            "line near the base axis 3 s",
            Box::new(|u: f64| down([-0.2 + 0.4 * u, 0.14, 0.7], 0.0)),
            3.0,
        ),
    ]
}

/// The node's planner over the extrapolated stream (no announced path)
/// does no worse than the greedy rule alone on the first streams, at
/// 250 Hz from the simulator's home: the same guarantees (on the path, end
/// reached, no violation), and a mean μ at least the greedy one's. (It
/// hands a plan over only against a trap it sees coming, which none of
/// these streams has: an ungated plan over the guessed path lost 0.2 % of
/// μ on the 3 s line.)
#[test]
fn the_extrapolating_planner_does_no_worse_than_the_greedy_rule() {
    let home = SimConfig::default().home_rad;
    for (name, f, seconds) in first_streams() {
        let mut runs = Vec::new();
        for planned in [false, true] {
            let mut lp = Loop::new(home, 0.0, 0, 1);
            if planned {
                lp = lp.planned();
            }
            // a jump to the start: the repositioning move, then rest
            lp.run_static(&f(0.0), 4.0);
            let e0 = pose_error(&lp.robot, &lp.arm.position(), &f(0.0)).0;
            assert!(
                e0 < 1e-9,
                "{name}: the jump to the start ended {e0:.3e} m away"
            );
            let run = run_path(&mut lp, f.as_ref(), seconds, 4, 2.0);
            lp.assert_clean(name);
            let st = lp.ctrl.stats();
            println!(
                "{name} {}: {run:?}, planned cycles {}",
                if planned { "planned" } else { "greedy" },
                st.planned_cycles
            );
            assert_eq!(st.clamped_cycles, 0, "{name}: safety net acted");
            if st.accel_relaxed_cycles == 0 {
                assert!(
                    run.max_off_m <= 0.5e-3 && run.max_off_rad <= 0.005,
                    "{name}: off the path by {:.3} mm / {:.4} rad",
                    run.max_off_m * 1e3,
                    run.max_off_rad
                );
            }
            assert!(
                run.blocked_at_end || run.final_error_m < 1e-6,
                "{name}: end missed by {:.3e} m",
                run.final_error_m
            );
            assert!(planned || st.planned_cycles == 0, "{name}: planned cycles");
            runs.push(run);
        }
        let (g, p) = (&runs[0], &runs[1]);
        assert!(
            !p.blocked_at_end || g.blocked_at_end,
            "{name}: blocked only with the planner"
        );
        assert!(
            p.mean_mu >= g.mean_mu,
            "{name}: mean μ {:.6} planned < {:.6} greedy",
            p.mean_mu,
            g.mean_mu
        );
    }
}
