//! A trap path for the greedy arm-angle rule, as the node would see it
//! (`tests/fixtures/trap_paths/`): the arm at rest at the simulator's home,
//! the target at the path's first pose (held: the follower repositions to
//! the global μ peak there), then the path streamed at 100 Hz, then its end
//! held. Deterministic closed loop (`PathFollower` + `SimArm`, 1 ms cycles,
//! no DDS), driven twice:
//!
//! - greedy (no plan): the admissible interval holding λ splits ahead and
//!   one part closes; λ, following the greedy peak, is in that part and
//!   cannot leave it in time, so the follower stops on the path, blocked,
//!   short of the end;
//! - planned: the node's planner (`control::receding`, replanned every 20
//!   cycles from the follower's last output, as the planner thread does)
//!   over the announced path moves λ to the side that continues, and the
//!   end is reached on the path;
//! - the same planner without the announced path, over the extrapolated
//!   stream: reported, with the guarantees of every run (on the path, the
//!   safety net idle).

use armangle::config::robot::load_robot_preset;
use armangle::control::follow::PathFollower;
use armangle::control::horizon::{HorizonPlanner, LambdaPlan, ROTATION_WEIGHT_M_PER_RAD};
use armangle::control::plan::{PlanEnd, PlanParams, Start};
use armangle::control::receding::{
    AnnouncedPath, PlanFeedback, Receding, StreamPair, StreamSample,
};
use armangle::control::{
    CycleInput, CycleOutput, JointSample, SafetyParams, TargetSample, TrackingMode, TuningParams,
};
use armangle::kinematics::reference::chain;
use armangle::kinematics::{mu_from_joints, RobotModel, SweepGrid};
use armangle::sim::{SimArm, SimConfig};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

const DT_NS: i64 = 1_000_000;
const DT_S: f64 = 1e-3;
/// Cycles per stream sample (100 Hz at 1 kHz).
const EVERY: usize = 10;
/// Cycles without a target before the first one (the node starts that way).
const PRE_CYCLES: usize = 100;
/// Replanning period in cycles (a 50 Hz planner thread).
const REPLAN_CYCLES: usize = 20;
/// Announced samples of the end held, appended to the path (a path that
/// ends rests there).
const END_HOLD_ANNOUNCED: usize = 100;
/// On the path: commands within this distance \[m\] and angle \[rad\].
const ON_PATH_M: f64 = 0.5e-3;
const ON_PATH_RAD: f64 = 0.005;

#[derive(Deserialize)]
struct Pose {
    p: [f64; 3],
    q_xyzw: [f64; 4],
}

#[derive(Deserialize)]
struct Sample {
    t_s: f64,
    p: [f64; 3],
    q_xyzw: [f64; 4],
}

#[derive(Deserialize)]
struct Fixture {
    robot: String,
    rate_hz: f64,
    start_hold_s: f64,
    end_hold_s: f64,
    start: Pose,
    samples: Vec<Sample>,
}

fn iso(p: &[f64; 3], q: &[f64; 4]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(Vector3::from(*p)),
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
    )
}

struct Trap {
    robot: RobotModel,
    poses: Vec<Isometry3<f64>>,
    start_hold_cycles: usize,
    end_hold_cycles: usize,
}

fn load(name: &str) -> Trap {
    let path = format!(
        "{}/tests/fixtures/trap_paths/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let fx: Fixture = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    assert_eq!(fx.rate_hz, 100.0, "{name}: a 100 Hz stream");
    for (k, s) in fx.samples.iter().enumerate() {
        assert!(
            (s.t_s - k as f64 / fx.rate_hz).abs() < 1e-9,
            "{name}: sample {k} off the 100 Hz grid"
        );
    }
    let poses: Vec<_> = fx.samples.iter().map(|s| iso(&s.p, &s.q_xyzw)).collect();
    let seconds = (poses.len() - 1) as f64 / fx.rate_hz;
    assert!((2.0..=8.0).contains(&seconds), "{name}: {seconds} s long");
    let step = |w: &[Isometry3<f64>]| (w[1].translation.vector - w[0].translation.vector).norm();
    let fastest = poses.windows(2).map(step).fold(0.0, f64::max) * fx.rate_hz;
    assert!(fastest <= 0.3, "{name}: the tool at {fastest} m/s");
    // a smooth start and stop: the first and last steps at under 1 cm/s
    let ends = [step(&poses[..2]), step(&poses[poses.len() - 2..])];
    assert!(
        ends.iter().all(|d| d * fx.rate_hz < 0.01),
        "{name}: no smooth start or stop ({ends:?} m)"
    );
    let start = iso(&fx.start.p, &fx.start.q_xyzw);
    assert!(
        pose_gap(&start, &poses[0]) < 1e-12,
        "{name}: start is not the first sample"
    );
    Trap {
        robot: load_robot_preset(&fx.robot).expect("robot preset"),
        poses,
        start_hold_cycles: (fx.start_hold_s / DT_S).round() as usize,
        end_hold_cycles: (fx.end_hold_s / DT_S).round() as usize,
    }
}

/// Position plus weighted angle between two poses \[m\] (the plan's metric).
fn pose_gap(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
        + ROTATION_WEIGHT_M_PER_RAD * a.rotation.angle_to(&b.rotation)
}

/// Distance \[m\] from `t` to the polyline through the samples, and the
/// orientation error \[rad\] there (slerp between samples).
fn off_path(poses: &[Isometry3<f64>], t: &Isometry3<f64>) -> (f64, f64) {
    let x = t.translation.vector;
    let mut best = (f64::INFINITY, f64::INFINITY);
    for w in poses.windows(2) {
        let (a, b) = (w[0].translation.vector, w[1].translation.vector);
        let ab = b - a;
        let u = if ab.norm_squared() > 0.0 {
            ((x - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = (a + ab * u - x).norm();
        let da = w[0].rotation.slerp(&w[1].rotation, u).angle_to(&t.rotation);
        if d < best.0 - 1e-12 {
            best = (d, da);
        } else if d <= best.0 + 1e-12 {
            best.1 = best.1.min(da);
        }
    }
    best
}

/// What one drive along the trap showed.
#[derive(Debug)]
struct Run {
    /// The arm at the start pose, done repositioning, when the stream began.
    settled: bool,
    /// λ when the stream began \[rad\].
    lambda_start_rad: f64,
    /// Largest distance of a command, or of the arm, from the path during
    /// the stream and the end hold \[m\], \[rad\].
    off_m: f64,
    off_rad: f64,
    /// The arm's error to the end pose at the end of the hold \[m\], \[rad\].
    end_m: f64,
    end_rad: f64,
    mode: TrackingMode,
    limiter: String,
    /// The sample nearest to the arm at the end, and the tool's distance
    /// along the path to it \[m\].
    stop_sample: usize,
    stop_along_m: f64,
    /// When the follower first reported `Blocked`, from the stream's start \[s\].
    blocked_at_s: Option<f64>,
    /// Mean μ of the commands over the stream and the end hold, and over
    /// the cycles before the first `Blocked` (all of them if never).
    mean_mu: f64,
    mean_mu_moving: f64,
    planned_cycles: u64,
    clamped_cycles: u64,
}

/// How λ is chosen in a drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Planning {
    /// The follower's greedy rule alone.
    Greedy,
    /// The node's planner with the path announced.
    Announced,
    /// The node's planner over the stream alone.
    Stream,
}

fn drive(trap: &Trap, planning: Planning) -> Run {
    let robot = &trap.robot;
    let poses = &trap.poses;
    let n = poses.len();
    let grid = SweepGrid::one_degree();
    let tuning = TuningParams::default();
    let mut f = PathFollower::new(robot, SafetyParams::default());
    let mut out = CycleOutput::default();
    let mut arm = SimArm::new(robot, SimConfig::default());
    let mut receding = Receding::new(
        robot,
        &grid,
        PlanParams {
            lambda_rate_max_rad_s: tuning.lambda_rate_max_rad_s,
            ..PlanParams::default()
        },
    )
    .expect("planner");
    let mut plan: Box<LambdaPlan> = Box::default();
    let mut stream = StreamPair::default();
    let announced: Vec<_> = poses
        .iter()
        .copied()
        .chain(std::iter::repeat_n(poses[n - 1], END_HOLD_ANNOUNCED))
        .collect();
    let announced_t: Vec<f64> = (0..announced.len()).map(|k| k as f64 * 0.01).collect();
    let path = AnnouncedPath::new(&announced, Some(&announced_t)).expect("path");
    let along: Vec<f64> = std::iter::once(0.0)
        .chain(poses.windows(2).scan(0.0, |s, w| {
            *s += (w[1].translation.vector - w[0].translation.vector).norm();
            Some(*s)
        }))
        .collect();
    let stream0 = PRE_CYCLES + trap.start_hold_cycles;
    let total = stream0 + n * EVERY + trap.end_hold_cycles;
    let mut run = Run {
        settled: false,
        lambda_start_rad: f64::NAN,
        off_m: 0.0,
        off_rad: 0.0,
        end_m: f64::NAN,
        end_rad: f64::NAN,
        mode: TrackingMode::OnSchedule,
        limiter: String::new(),
        stop_sample: 0,
        stop_along_m: 0.0,
        blocked_at_s: None,
        mean_mu: 0.0,
        mean_mu_moving: 0.0,
        planned_cycles: 0,
        clamped_cycles: 0,
    };
    let (mut target, mut stamp, mut seq) = (None, 0i64, 0u64);
    let (mut mu_sum, mut mu_n, mut mu_moving_sum, mut mu_moving_n) = (0.0, 0u64, 0.0, 0u64);
    for k in 0..total {
        let now = k as i64 * DT_NS;
        if k >= PRE_CYCLES && (k - PRE_CYCLES).is_multiple_of(EVERY) {
            let i = k.saturating_sub(stream0) / EVERY;
            target = Some(poses[i.min(n - 1)]);
            stamp = now;
            seq += 1;
        }
        if k == stream0 {
            run.settled = out.tracking.mode != TrackingMode::Repositioning
                && out
                    .command_rad
                    .is_some_and(|q| pose_gap(&chain(robot, &q).t_base_tcp, &poses[0]) < 1e-6);
            run.lambda_start_rad = out.lambda_rad;
        }
        // the planner thread: the newest two targets, and a replan every
        // REPLAN_CYCLES from the last output
        if let (Some(t), true) = (target, stamp == now) {
            stream = stream.push(StreamSample {
                pose: t,
                received_ns: stamp,
                seq,
            });
        }
        if planning != Planning::Greedy && k.is_multiple_of(REPLAN_CYCLES) {
            let fb = PlanFeedback::from_output(&out);
            let announced = (planning == Planning::Announced).then_some(&path);
            receding.replan(robot, &fb, announced, &stream, now, &mut plan);
            f.set_plan(&plan);
        }
        let input = CycleInput {
            now_ns: now,
            target: target.map(|t| TargetSample {
                t_base_tcp: t,
                received_ns: stamp,
                seq,
            }),
            joints: Some(JointSample {
                q_rad: arm.measured(),
                received_ns: now,
                seq: k as u64 + 1,
            }),
        };
        f.step(robot, &grid, &tuning, &input, &mut out);
        if let Some(q) = out.command_rad {
            arm.command(&q);
        }
        arm.step(DT_S);
        if k >= stream0 {
            let q = out.command_rad.expect("a command");
            for t in [
                chain(robot, &q).t_base_tcp,
                chain(robot, &arm.position()).t_base_tcp,
            ] {
                let (dp, da) = off_path(poses, &t);
                run.off_m = run.off_m.max(dp);
                run.off_rad = run.off_rad.max(da);
            }
            if out.tracking.mode == TrackingMode::Blocked && run.blocked_at_s.is_none() {
                run.blocked_at_s = Some((k - stream0) as f64 * DT_S);
            }
            let mu = mu_from_joints(robot, &q);
            mu_sum += mu;
            mu_n += 1;
            if run.blocked_at_s.is_none() {
                mu_moving_sum += mu;
                mu_moving_n += 1;
            }
        }
    }
    let t = chain(robot, &arm.position()).t_base_tcp;
    run.end_m = (t.translation.vector - poses[n - 1].translation.vector).norm();
    run.end_rad = t.rotation.angle_to(&poses[n - 1].rotation);
    run.mode = out.tracking.mode;
    run.limiter = format!("{:?}", out.tracking.limiter);
    run.stop_sample = (0..n)
        .min_by(|&a, &b| pose_gap(&poses[a], &t).total_cmp(&pose_gap(&poses[b], &t)))
        .unwrap_or(0);
    run.stop_along_m = along[run.stop_sample];
    run.mean_mu = mu_sum / mu_n as f64;
    run.mean_mu_moving = mu_moving_sum / mu_moving_n.max(1) as f64;
    run.planned_cycles = f.stats().planned_cycles;
    run.clamped_cycles = f.stats().clamped_cycles;
    run
}

/// The plan over the whole path from the λ the repositioning reached
/// (a connected admissible λ path on the 1° grid, with the controller's
/// margin, within the λ rate cap).
fn whole_path_plan(trap: &Trap, lambda_rad: f64) -> PlanEnd {
    let grid = SweepGrid::one_degree();
    let mut planner = HorizonPlanner::new(
        &trap.robot,
        &grid,
        PlanParams {
            lambda_rate_max_rad_s: TuningParams::default().lambda_rate_max_rad_s,
            ..PlanParams::default()
        },
    )
    .expect("planner");
    let ts: Vec<f64> = (0..trap.poses.len()).map(|k| k as f64 * 0.01).collect();
    let mut plan: Box<LambdaPlan> = Box::default();
    let sum = planner
        .plan(
            &trap.robot,
            &trap.poses,
            &ts,
            Start::Lambda(lambda_rad),
            0,
            &mut plan,
        )
        .expect("plan");
    sum.end
}

fn check(name: &str) {
    let trap = load(name);
    let greedy = drive(&trap, Planning::Greedy);
    let planned = drive(&trap, Planning::Announced);
    let streamed = drive(&trap, Planning::Stream);
    let length_m = trap
        .poses
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum::<f64>();
    println!(
        "{name}: path {length_m:.4} m long\n  greedy  {greedy:?}\n  planned {planned:?}\n  stream  {streamed:?}"
    );

    for (what, r) in [
        ("greedy", &greedy),
        ("planned", &planned),
        ("stream", &streamed),
    ] {
        assert!(
            r.settled,
            "{name} {what}: not at the start pose when the stream began"
        );
        assert_eq!(r.clamped_cycles, 0, "{name} {what}: the safety net acted");
        assert!(
            r.off_m <= ON_PATH_M && r.off_rad <= ON_PATH_RAD,
            "{name} {what}: a command {:.4} mm / {:.5} rad off the path",
            r.off_m * 1e3,
            r.off_rad
        );
    }
    assert_eq!(
        whole_path_plan(&trap, greedy.lambda_start_rad),
        PlanEnd::Completed,
        "{name}: no admissible λ path from the start's λ to the end"
    );

    // greedy: stopped on the path, blocked, well short of the end
    assert_eq!(
        greedy.mode,
        TrackingMode::Blocked,
        "{name}: greedy not blocked"
    );
    assert!(
        greedy.end_m > 10.0 * ON_PATH_M,
        "{name}: greedy reached the end ({:.4} mm)",
        greedy.end_m * 1e3
    );
    assert!(
        greedy.stop_sample + 10 < trap.poses.len(),
        "{name}: greedy stopped at the end"
    );

    // planned: the end pose reached, on the path, with no less μ
    assert!(
        planned.end_m <= ON_PATH_M && planned.end_rad <= ON_PATH_RAD,
        "{name}: planned missed the end pose by {:.4} mm / {:.5} rad ({:?} {})",
        planned.end_m * 1e3,
        planned.end_rad,
        planned.mode,
        planned.limiter
    );
    assert_eq!(planned.blocked_at_s, None, "{name}: planned was blocked");
    assert!(
        planned.mean_mu >= greedy.mean_mu_moving,
        "{name}: planned mean μ {:.5} below greedy's {:.5} before it was blocked",
        planned.mean_mu,
        greedy.mean_mu_moving
    );
    assert!(
        planned.planned_cycles > 0,
        "{name}: the plan was never used"
    );
}

#[test]
fn iiwa14_trap_path_needs_the_plan() {
    check("iiwa14_split_interval");
}

#[test]
fn lwr4plus_trap_path_needs_the_plan() {
    check("lwr4plus_split_interval");
}
