//! Replays a fixed set of random feasible target paths (seeded: lines with a
//! turn at 1 kHz and 250 Hz, fast lines, circles with a twist at 250 Hz,
//! pure rotations; iiwa 14, default parameters, 1 ms cycles, the simulated
//! arm, no DDS) through three controllers and prints, for each, the
//! distance of the flange from the target's geometric path, the mean μ
//! along the path, the lag and the limit violations:
//!
//! - (a) `PathFollower`, the node's controller;
//! - (b) a fixed-λ closed-form IK follower: each cycle IK of the newest
//!   target at the start's arm angle, sent unfiltered (exact on the path,
//!   ignores μ and every joint limit);
//! - (c) `step::Controller`, the per-pose rule (best λ of each cycle's pose,
//!   then a jerk-limited joint filter);
//! - (d) `PathFollower` with the node's planner (`control::receding`,
//!   replanned at 50 Hz from the follower's λ) over the path announced
//!   ahead, as a path message gives it: 2 s ahead of the tool;
//! - (e) the same without an announced path: over the stream extrapolated
//!   1 s from its two newest samples, handed over only against a trap.
//!
//! `cargo bench --bench paths [-- N]` (N paths, default 100;
//! `PATHS_VERBOSE=1`: every run).

#[path = "../tests/common/mod.rs"]
mod common;

use armangle::control::follow::PathFollower;
use armangle::control::horizon::LambdaPlan;
use armangle::control::plan::PlanParams;
use armangle::control::receding::{
    AnnouncedPath, PlanFeedback, Receding, StreamPair, StreamSample,
};
use armangle::control::step::Controller;
use armangle::control::{
    CycleInput, CycleOutput, JointSample, SafetyParams, TargetSample, TuningParams,
};
use armangle::kinematics::reference::chain;
use armangle::kinematics::{ik, mu_from_joints, project, Branch, Joints, RobotModel, SweepGrid};
use armangle::sim::{SimArm, SimConfig};
use common::paths::{random_feasible_path, stream_at, GeoPath};
use common::{margin, pose_error, robot};
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const DT_NS: i64 = 1_000_000;
const DT_S: f64 = 1e-3;
/// Time after the stream's end within which the end pose counts as reached \[s\].
const SETTLE_S: f64 = 3.0;

/// What a controller does with a cycle's input.
trait Drive {
    fn step(&mut self, robot: &RobotModel, input: &CycleInput) -> Option<Joints>;
    /// Counters, for the verbose listing.
    fn stats(&self) -> String {
        String::new()
    }
}

struct Follower(PathFollower, SweepGrid, TuningParams, CycleOutput);
/// The follower with the node's planner ([`Receding`], replanned every
/// [`REPLAN_CYCLES`] as the planner thread does): over the announced path
/// (as from a path message), or, without one, over the extrapolated stream.
struct Planned {
    f: Follower,
    receding: Receding,
    plan: Box<LambdaPlan>,
    path: Option<AnnouncedPath>,
    stream: StreamPair,
    cycle: u64,
}
/// A planner thread at 50 Hz.
const REPLAN_CYCLES: u64 = 20;
/// Announced samples: one every 10 ms of the stream's schedule.
const ANNOUNCE_EVERY: usize = 10;

impl Planned {
    fn new(robot: &RobotModel, path: &common::paths::TestPath, announced: bool) -> Self {
        let n = (path.seconds / DT_S) as usize;
        // the stream's samples, then its end held for a second (a path
        // that ends rests there)
        let hold = (1.0 / DT_S) as usize;
        let ks: Vec<usize> = (0..=n + hold)
            .step_by(ANNOUNCE_EVERY)
            .chain([n + hold])
            .collect();
        let poses: Vec<_> = ks.iter().map(|&k| stream_at(path, n, k)).collect();
        let times: Vec<f64> = ks.iter().map(|&k| k as f64 * DT_S).collect();
        let grid = SweepGrid::one_degree();
        let params = PlanParams {
            lambda_rate_max_rad_s: TuningParams::default().lambda_rate_max_rad_s,
            ..PlanParams::default()
        };
        Planned {
            f: Follower(
                PathFollower::new(robot, SafetyParams::default()),
                grid.clone(),
                TuningParams::default(),
                CycleOutput::default(),
            ),
            receding: Receding::new(robot, &grid, params).expect("planner"),
            plan: Box::default(),
            path: announced.then(|| AnnouncedPath::new(&poses, Some(&times)).expect("path")),
            stream: StreamPair::default(),
            cycle: 0,
        }
    }
}

impl Drive for Planned {
    fn step(&mut self, robot: &RobotModel, input: &CycleInput) -> Option<Joints> {
        if let Some(t) = input.target {
            if self.stream.newest.is_none_or(|s| s.seq != t.seq) {
                self.stream = self.stream.push(StreamSample {
                    pose: t.t_base_tcp,
                    received_ns: t.received_ns,
                    seq: t.seq,
                });
            }
        }
        if self.cycle.is_multiple_of(REPLAN_CYCLES) {
            let o = &self.f.3;
            let fb = PlanFeedback::from_output(o);
            self.receding.replan(
                robot,
                &fb,
                self.path.as_ref(),
                &self.stream,
                input.now_ns,
                &mut self.plan,
            );
            self.f.0.set_plan(&self.plan);
        }
        self.cycle += 1;
        self.f.step(robot, input)
    }
    fn stats(&self) -> String {
        self.f.stats()
    }
}
struct PerPose(Controller, SweepGrid, TuningParams, CycleOutput);
/// IK at a fixed arm angle, unfiltered.
struct FixedLambda {
    lambda_rad: Option<f64>,
}

impl Drive for Follower {
    fn step(&mut self, robot: &RobotModel, input: &CycleInput) -> Option<Joints> {
        self.0.step(robot, &self.1, &self.2, input, &mut self.3);
        self.3.command_rad
    }
    fn stats(&self) -> String {
        format!("{:?} {:?}", self.0.stats(), self.3.tracking)
    }
}

impl Drive for PerPose {
    fn step(&mut self, robot: &RobotModel, input: &CycleInput) -> Option<Joints> {
        self.0.step(robot, &self.1, &self.2, input, &mut self.3);
        self.3.command_rad
    }
}

impl Drive for FixedLambda {
    fn step(&mut self, robot: &RobotModel, input: &CycleInput) -> Option<Joints> {
        let js = input.joints?;
        let t = input.target?;
        let l = *self.lambda_rad.get_or_insert_with(|| {
            armangle::kinematics::fk(robot, &js.q_rad, 0.0).map_or(0.0, |s| s.lambda_rad)
        });
        let p = project(robot, &t.t_base_tcp, 0.0).ok()?;
        ik(robot, &p, l, Branch::STANDARD).ok()
    }
}

#[derive(Default, Clone)]
struct Run {
    max_off_m: f64,
    max_off_rad: f64,
    mu_sum: f64,
    mu_n: u64,
    /// Time from the stream's end until the end pose is reached (1e-6 m),
    /// NaN if not within [`SETTLE_S`].
    lag_s: f64,
    /// Commands beyond position (less the margin) or velocity limits.
    pv_violations: u64,
    /// Commands beyond the acceleration limits.
    a_violations: u64,
    stats: String,
}

fn run(robot: &RobotModel, path: &common::paths::TestPath, ctrl: &mut dyn Drive) -> Run {
    let geo = GeoPath::new(path.f.as_ref(), 1000);
    let n = (path.seconds / DT_S) as usize;
    let m = n + (SETTLE_S / DT_S) as usize;
    let mut arm = SimArm::new(
        robot,
        SimConfig {
            home_rad: path.q0,
            ..SimConfig::default()
        },
    );
    let q_box = robot.limits.position_rad.map(|q| q - margin());
    let end = stream_at(path, n, n);
    let mut out = Run {
        lag_s: f64::NAN,
        ..Run::default()
    };
    let (mut prev, mut prev_d): (Option<Joints>, Option<Joints>) = (None, None);
    let (mut target, mut stamp, mut seq) = (stream_at(path, n, 0), 0i64, 0u64);
    for k in 0..m {
        let now = k as i64 * DT_NS;
        if k % path.every == 0 {
            target = stream_at(path, n, k);
            stamp = now;
            seq += 1;
        }
        let input = CycleInput {
            now_ns: now,
            target: Some(TargetSample {
                t_base_tcp: target,
                received_ns: stamp,
                seq,
            }),
            joints: Some(JointSample {
                q_rad: arm.measured(),
                received_ns: now,
                seq: k as u64 + 1,
            }),
        };
        if let Some(q) = ctrl.step(robot, &input) {
            if let Some(p) = prev {
                let d = q - p;
                let pv = (0..7).any(|i| {
                    q[i].abs() > q_box[i] + 1e-9
                        || d[i].abs() > robot.limits.velocity_rad_s[i] * DT_S * (1.0 + 1e-9)
                });
                out.pv_violations += u64::from(pv);
                if let Some(dp) = prev_d {
                    out.a_violations += u64::from((0..7).any(|i| {
                        (d[i] - dp[i]).abs()
                            > robot.limits.acceleration_rad_s2[i] * DT_S * DT_S * (1.0 + 1e-6)
                    }));
                }
                prev_d = Some(d);
            }
            prev = Some(q);
            arm.command(&q);
        }
        arm.step(DT_S);
        let q = arm.position();
        if k % 4 == 0 {
            let t: Isometry3<f64> = chain(robot, &q).t_base_tcp;
            let (dp, da) = geo.distance(&t);
            out.max_off_m = out.max_off_m.max(dp);
            out.max_off_rad = out.max_off_rad.max(da);
            out.mu_sum += mu_from_joints(robot, &q);
            out.mu_n += 1;
        }
        if k >= n && out.lag_s.is_nan() && pose_error(robot, &q, &end).0 < 1e-6 {
            out.lag_s = (k - n) as f64 * DT_S;
        }
    }
    out.stats = ctrl.stats();
    out
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(((v.len() as f64 - 1.0) * p).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

fn main() {
    let n_paths: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(100);
    let robot = robot();
    let mut r = ChaCha8Rng::seed_from_u64(2024);
    let paths: Vec<_> = (0..n_paths)
        .filter_map(|k| random_feasible_path(&robot, &mut r, k % 5))
        .collect();
    println!(
        "{} random feasible paths (iiwa 14, 1 ms cycles, simulated arm)\n",
        paths.len()
    );
    println!(
        "{:<28} {:>12} {:>12} {:>9} {:>12} {:>10} {:>10} {:>10} {:>9} {:>9} {:>9}",
        "controller",
        "off max mm",
        "off p50 mm",
        "> 0.5 mm",
        "off max deg",
        "mean μ",
        "μ all done",
        "lag p50 s",
        "not done",
        "pos/vel",
        "accel"
    );
    let mut all: Vec<Vec<Run>> = Vec::new();
    for which in 0..5 {
        let mut runs = Vec::new();
        for p in &paths {
            let safety = SafetyParams::default();
            let grid = SweepGrid::one_degree();
            let tuning = TuningParams::default();
            let mut d: Box<dyn Drive> = match which {
                0 => Box::new(Follower(
                    PathFollower::new(&robot, safety),
                    grid,
                    tuning,
                    CycleOutput::default(),
                )),
                1 => Box::new(FixedLambda { lambda_rad: None }),
                3 => Box::new(Planned::new(&robot, p, true)),
                4 => Box::new(Planned::new(&robot, p, false)),
                _ => Box::new(PerPose(
                    Controller::new(&robot, safety),
                    grid,
                    tuning,
                    CycleOutput::default(),
                )),
            };
            runs.push(run(&robot, p, d.as_mut()));
        }
        all.push(runs);
    }
    // the runs every controller finished (end pose reached)
    let done_by_all: Vec<bool> = (0..paths.len())
        .map(|k| all.iter().all(|runs| runs[k].lag_s.is_finite()))
        .collect();
    for (which, runs) in all.iter().enumerate() {
        let name = [
            "(a) PathFollower",
            "(b) fixed-λ IK, unfiltered",
            "(c) per-pose rule",
            "(d) PathFollower, planned λ",
            "(e) planned, extrapolated",
        ][which];
        if std::env::var_os("PATHS_VERBOSE").is_some() {
            for (k, (x, p)) in runs.iter().zip(&paths).enumerate() {
                println!(
                    "  run {k} kind {}: mean μ {:.5}, off {:.4} mm {:.4} deg, lag {:.3} s, violations {}/{} {}",
                    p.kind,
                    x.mu_sum / x.mu_n as f64,
                    x.max_off_m * 1e3,
                    x.max_off_rad.to_degrees(),
                    x.lag_s,
                    x.pv_violations,
                    x.a_violations,
                    x.stats
                );
            }
        }
        let mut off: Vec<f64> = runs.iter().map(|x| x.max_off_m * 1e3).collect();
        let off_max = off.iter().cloned().fold(0.0, f64::max);
        let off_p50 = percentile(&mut off, 0.5);
        let off_runs = runs
            .iter()
            .filter(|x| x.max_off_m > 0.5e-3 || x.max_off_rad > 0.005)
            .count();
        let deg_max = runs
            .iter()
            .map(|x| x.max_off_rad.to_degrees())
            .fold(0.0, f64::max);
        let mean_mu = |sel: &dyn Fn(usize) -> bool| {
            let (mut sum, mut n) = (0.0, 0.0);
            for (k, x) in runs.iter().enumerate().filter(|(k, _)| sel(*k)) {
                let _ = k;
                sum += x.mu_sum;
                n += x.mu_n as f64;
            }
            sum / n
        };
        let mu = mean_mu(&|_| true);
        let mu_done = mean_mu(&|k| done_by_all[k]);
        let mut lags: Vec<f64> = runs
            .iter()
            .map(|x| x.lag_s)
            .filter(|x| x.is_finite())
            .collect();
        let not_done = runs.len() - lags.len();
        let lag_p50 = percentile(&mut lags, 0.5);
        let pv: u64 = runs.iter().map(|x| u64::from(x.pv_violations > 0)).sum();
        let acc: u64 = runs.iter().map(|x| u64::from(x.a_violations > 0)).sum();
        println!(
            "{name:<28} {off_max:>12.4} {off_p50:>12.4} {off_runs:>9} {deg_max:>12.4} {mu:>10.5} {mu_done:>10.5} {lag_p50:>10.3} {not_done:>9} {pv:>9} {acc:>9}"
        );
    }
    println!(
        "\noff: the flange's largest distance from the target's path per run (FK of the simulated arm; \"> 0.5 mm\": runs beyond 0.5 mm or 0.005 rad); \
         mean μ: over all runs and cycles (\"μ all done\": over the runs every controller finished); lag: time after the stream's end until the end pose is \
         reached to 1e-6 m (p50 of the runs that did, within {SETTLE_S} s; \"not done\" counts the \
         others); pos/vel, accel: runs with any command beyond the position (less the margin) or \
         velocity limits, or beyond the acceleration limits."
    );
}
