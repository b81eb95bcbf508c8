//! Deterministic closed-loop tests: `Controller::step` driving a `SimArm` in
//! one process with an injected clock (1 ms cycles), no DDS, robot
//! `kuka_iiwa14_r820`. Test poses are found programmatically from seeded
//! random configurations.
//!
//! Every run also checks, every cycle, that the command is finite, inside the
//! limits less the margin and within the velocity limits, and at the end that
//! the `SimArm` counted zero violations.

use armangle::control::follow::PathFollower as Controller;
use armangle::control::{
    ControlState, CycleInput, CycleOutput, HoldReason, JointSample, SafetyParams, TargetSample,
    TrackingMode, TuningParams,
};
use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::reference::{chain, mu_reference};
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::{
    fk, ik, project, Branch, Joints, NullSpaceCoeffs, RobotModel, SweepGrid, SweepResult,
    TaskParams,
};
use armangle::sim::{SimArm, SimConfig};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

const DT_NS: i64 = 1_000_000;
const DT_S: f64 = 1e-3;

mod common;
use common::{margin, pose_error, pose_of, random_standard_config, robot, wrap};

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
    /// As the node: no command reaches the arm while the joint states are
    /// stale (and none counts for the checks below). On in every test.
    node_like: bool,
    /// The arm takes no command (a blocked or stopped arm).
    frozen: bool,
    /// Commands outside the limits less the margin, or faster than v_max (checked here, strictly).
    margin_violations: u64,
    /// Commands whose step changed faster than a_max allows (second
    /// differences of consecutive commands).
    accel_violations: u64,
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
            node_like: true,
            frozen: false,
            margin_violations: 0,
            accel_violations: 0,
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
        self.ctrl
            .step(&self.robot, &self.grid, &self.tuning, &input, &mut self.out);
        let sent = !(self.node_like
            && self.out.state == ControlState::Holding(HoldReason::StaleJointState));
        if !sent {
            // the receiver's next command comes after a gap: its step is
            // judged against v_max·dt, its change of step is not
            self.prev_step = None;
        }
        if let Some(q) = self.out.command_rad.filter(|_| sent) {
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
                        self.accel_violations += 1;
                    }
                }
                self.prev_step = Some(d);
            }
            if bad {
                self.margin_violations += 1;
            }
            self.prev_cmd = Some(q);
            if !self.frozen {
                self.arm.command(&q);
            }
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

    /// As [`Loop::assert_clean`], except that commands beyond the
    /// acceleration limits are allowed in the cycles the controller reported
    /// as relaxed (`accel_relaxed_cycles`), and no more of them.
    fn assert_clean_but_reported(&self, what: &str) {
        assert_eq!(
            self.arm.violations().total(),
            0,
            "{what}: {:?} {:?}",
            self.arm.violations(),
            self.ctrl.stats()
        );
        assert_eq!(
            self.margin_violations, 0,
            "{what}: commands beyond limits - margin or v_max"
        );
        assert_eq!(self.nan_outputs, 0, "{what}: non-finite outputs");
        let reported = self.ctrl.stats().accel_relaxed_cycles;
        assert!(
            self.accel_violations <= reported,
            "{what}: {} commands beyond the acceleration limits, {reported} reported",
            self.accel_violations
        );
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

/// Brute force over the reachable interval: from λ_s walk in 0.01° steps
/// both ways while ik(p, λ) exists and every joint is inside its limit less
/// the margin; the best μ by the Jacobian definition (eq. 11).
fn brute_force_best_mu(
    robot: &RobotModel,
    p: &TaskParams,
    branch: Branch,
    lambda_s: f64,
) -> (f64, f64) {
    let step = 0.01f64.to_radians();
    let ok =
        |q: &Joints| (0..7).all(|i| q[i].abs() <= robot.limits.position_rad[i] - margin() + 1e-9);
    let mut best = (f64::NEG_INFINITY, lambda_s);
    if let Ok(q) = ik(robot, p, lambda_s, branch) {
        best = (mu_reference(robot, &q), lambda_s);
    }
    for dir in [1.0, -1.0] {
        for k in 1..=36_000 {
            let l = lambda_s + dir * k as f64 * step;
            let Ok(q) = ik(robot, p, l, branch) else {
                break;
            };
            if !ok(&q) {
                break;
            }
            let mu = mu_reference(robot, &q);
            if mu > best.0 {
                best = (mu, l);
            }
        }
    }
    best
}

fn sweep_of(
    robot: &RobotModel,
    p: &TaskParams,
    branch: Branch,
    grid: &SweepGrid,
) -> Option<(armangle::kinematics::AdmissibleSet, SweepResult)> {
    let set = admissible_set(robot, p, branch, margin()).ok()?;
    if set.is_empty() {
        return None;
    }
    let c = NullSpaceCoeffs::new(robot, p).ok()?;
    let mut res = SweepResult::default();
    sweep(&c, &set, grid, &mut res);
    Some((set, res))
}

/// (a) + (b) + (c): from the default home, several seeded random targets;
/// the TCP converges to 0.1 mm / 0.01°, μ is within 1% of the brute-force
/// optimum of the reachable interval, and nothing violates a limit.
#[test]
fn converges_to_the_best_reachable_arm_angle() {
    let robot = robot();
    let mut r = ChaCha8Rng::seed_from_u64(11);
    let mut tested = 0;
    while tested < 6 {
        let q_t = random_standard_config(&robot, &mut r);
        let pose = pose_of(&robot, &q_t);
        let mut lp = Loop::new(SimConfig::default().home_rad, 0.0, 0, 1);
        lp.run_static(&pose, 15.0);
        assert_eq!(
            lp.out.state,
            ControlState::Tracking,
            "target {tested}: {:?}",
            lp.out.state
        );
        let q = lp.arm.position();
        let (dp, da) = pose_error(&robot, &q, &pose);
        assert!(dp < 1e-4, "target {tested}: position error {dp} m");
        assert!(
            da < 0.01f64.to_radians(),
            "target {tested}: orientation error {} deg",
            da.to_degrees()
        );
        assert!(
            lp.arm.velocity().norm() < 1e-6,
            "target {tested}: not at rest: |v| = {:.3e}, λ̇ = {:.3e}, λ = {:.3}°, goal {:.3}°, {:?}",
            lp.arm.velocity().norm(),
            lp.ctrl.lambda_rate_rad_s(),
            lp.out.lambda_rad.to_degrees(),
            lp.out.lambda_goal_rad.to_degrees(),
            lp.ctrl.stats()
        );

        let p = project(&robot, &pose, 0.0).unwrap();
        let lambda_s = lp.out.lambda_rad;
        let (mu_bf, lambda_bf) = brute_force_best_mu(&robot, &p, Branch::STANDARD, lambda_s);
        let mu = lp.out.mu;
        assert!(
            mu >= 0.99 * mu_bf,
            "target {tested}: μ = {mu} at λ = {:.2}°, brute force {mu_bf} at {:.2}°",
            lambda_s.to_degrees(),
            lambda_bf.to_degrees()
        );
        assert!(
            (lp.out.mu_best_reachable - mu_bf).abs() <= 0.01 * mu_bf,
            "reported best reachable μ"
        );
        assert!(lp.out.mu_best_global >= lp.out.mu_best_reachable - 1e-12);
        lp.assert_clean("convergence");
        tested += 1;
    }
}

/// Finds a pose (from seeded random configurations) whose interval holding
/// some admissible λ has two peaks at least `min_sep` apart with
/// μ_best / μ_second within [1, ratio_max]; returns (pose, p, λ_best,
/// λ_second).
fn find_two_peak_pose(
    seed: u64,
    ratio_max: f64,
    min_sep_rad: f64,
) -> (Isometry3<f64>, TaskParams, f64, f64) {
    let robot = robot();
    let grid = SweepGrid::one_degree();
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..200_000 {
        let q = random_standard_config(&robot, &mut r);
        let pose = pose_of(&robot, &q);
        let Ok(p) = project(&robot, &pose, 0.0) else {
            continue;
        };
        let Some((_set, res)) = sweep_of(&robot, &p, Branch::STANDARD, &grid) else {
            continue;
        };
        let peaks = res.peaks();
        for a in peaks {
            for b in peaks {
                if a.interval != b.interval || a.mu < b.mu || a.lambda_rad == b.lambda_rad {
                    continue;
                }
                let sep = wrap(a.lambda_rad - b.lambda_rad).abs();
                // both peaks interior and clear of the interval ends, so that noise
                // moves them smoothly
                let interior = matches!(a.kind, armangle::kinematics::sweep::PeakKind::Interior)
                    && matches!(b.kind, armangle::kinematics::sweep::PeakKind::Interior);
                if interior && sep >= min_sep_rad && a.mu / b.mu <= ratio_max && b.mu > 0.02 {
                    return (pose, p, a.lambda_rad, b.lambda_rad);
                }
            }
        }
    }
    panic!("no pose with two near-equal peaks found");
}

/// (d): two peaks within h of each other, a noisy and slightly wobbling
/// target: at most one switch in 10 s. (The elbow swings at full rate while
/// the path creeps with the noise's mean: a command beyond the acceleration
/// limits is allowed only in a cycle the follower reports as relaxed.)
#[test]
fn near_equal_peaks_do_not_chatter() {
    let robot = robot();
    let (pose, p, l_best, l_second) = find_two_peak_pose(21, 1.01, 20f64.to_radians());
    // start at the second peak, exactly on the pose
    let home = ik(&robot, &p, l_second, Branch::STANDARD).unwrap();
    let mut lp = Loop::new(home, 0.0, 0, 3);
    let mut r = ChaCha8Rng::seed_from_u64(5);
    let mut goals = Vec::new();
    for k in 0..10_000 {
        let t = k as f64 * DT_S;
        let mut pz = pose;
        // 0.2 mm noise, 0.5 mm wobble, 0.02° orientation noise
        pz.translation.vector += Vector3::new(
            r.gen_range(-2e-4..2e-4) + 5e-4 * (2.0 * PI * 0.3 * t).sin(),
            r.gen_range(-2e-4..2e-4),
            r.gen_range(-2e-4..2e-4),
        );
        let e = 0.02f64.to_radians();
        pz.rotation = UnitQuaternion::from_euler_angles(
            r.gen_range(-e..e),
            r.gen_range(-e..e),
            r.gen_range(-e..e),
        ) * pz.rotation;
        lp.cycle(Some(pz), None, None);
        if k % 100 == 0 {
            goals.push(lp.out.lambda_goal_rad);
        }
    }
    assert_eq!(lp.out.state, ControlState::Tracking);
    assert!(
        lp.out.switches <= 1,
        "{} switches in 10 s (peaks at {:.1}° and {:.1}°)",
        lp.out.switches,
        l_best.to_degrees(),
        l_second.to_degrees()
    );
    lp.assert_clean_but_reported("near-equal peaks");
}

/// (e): static pose, the elbow swings from its start (exactly on the pose)
/// to the best peak ≥ 40° away: the TCP stays within 1 mm and 0.1° all the
/// time.
#[test]
fn elbow_swing_keeps_the_end_effector_on_the_pose() {
    let robot = robot();
    let grid = SweepGrid::one_degree();
    let mut r = ChaCha8Rng::seed_from_u64(31);
    let mut swings = 0;
    for _ in 0..100_000 {
        if swings == 3 {
            break;
        }
        let q = random_standard_config(&robot, &mut r);
        let pose = pose_of(&robot, &q);
        let Ok(p) = project(&robot, &pose, 0.0) else {
            continue;
        };
        let Some((set, res)) = sweep_of(&robot, &p, Branch::STANDARD, &grid) else {
            continue;
        };
        let l0 = fk(&robot, &q, 0.0).unwrap().lambda_rad;
        let Some(iv) = set.containing(l0) else {
            continue;
        };
        let Some(best) = res.best_in_interval(iv) else {
            continue;
        };
        let dist = wrap(best.lambda_rad - l0);
        if dist.abs() < 40f64.to_radians() {
            continue;
        }
        // a well-conditioned path: shoulder, elbow and wrist clear of their
        // singularities all the way (near one, q1/q3 or q5/q7 turn so fast
        // that the swing must slow down abruptly)
        let clear = (0..=200).all(|k| {
            let l = l0 + dist * k as f64 / 200.0;
            ik(&robot, &p, l, Branch::STANDARD)
                .is_ok_and(|q| q[1].abs() > 0.15 && q[3].abs() > 0.2 && q[5].abs() > 0.15)
        });
        if !clear {
            continue;
        }
        let mut lp = Loop::new(q, 0.0, 0, 1);
        let (mut max_dp, mut max_da) = (0.0f64, 0.0f64);
        for _ in 0..6000 {
            lp.cycle(Some(pose), None, None);
            let (dp, da) = pose_error(&robot, &lp.arm.position(), &pose);
            max_dp = max_dp.max(dp);
            max_da = max_da.max(da);
        }
        let swung = wrap(lp.out.lambda_rad - l0).abs();
        assert!(
            swung > 39f64.to_radians(),
            "the elbow swung only {:.1}°",
            swung.to_degrees()
        );
        assert!(
            wrap(lp.out.lambda_rad - best.lambda_rad).abs() < 0.011,
            "did not reach the best peak (goals stay GOAL_END_BUFFER_RAD inside the interval)"
        );
        assert!(
            max_dp < 1e-3,
            "TCP left the pose by {:.3} mm during the swing",
            max_dp * 1e3
        );
        assert!(
            max_da < 0.1f64.to_radians(),
            "TCP turned by {:.4}° during the swing",
            max_da.to_degrees()
        );
        lp.assert_clean("swing");
        swings += 1;
    }
    assert_eq!(swings, 3, "not enough swing poses found");
}

/// The wrist passes over the shoulder axis (γ_ref jumps by π): the current λ
/// is derived from the elbow, so the elbow does not flip; the TCP tracks
/// the moving target closely throughout.
#[test]
fn wrist_over_the_shoulder_axis_keeps_the_elbow() {
    let robot = robot();
    // A line of TCP positions whose wrist passes exactly over the base axis,
    // flange pointing down (turned by ψ about z), at a height z: search for
    // one whose every pose has a non-empty admissible set on `branch`.
    let grid = SweepGrid::one_degree();
    // On the standard branch no arm angle is admissible with the wrist on the
    // base axis (iiwa limits, 2° margin); the shoulder-flipped branch has them.
    let branch = Branch::from_index(1);
    let d = robot.d_wt_m();
    let line = |z: f64, rot: UnitQuaternion<f64>| {
        // wrist = tcp − d·z_flange
        let zf = rot * Vector3::z();
        move |x: f64| {
            Isometry3::from_parts(Translation3::from(Vector3::new(x, 0.0, z) + zf * d), rot)
        }
    };
    let mut r = ChaCha8Rng::seed_from_u64(51);
    let mut found = None;
    for _ in 0..5000 {
        // the wrist must stay ≥ r_ref_min(q4 limit) ≈ 0.42 m from the shoulder
        let z = robot.d_bs_m + r.gen_range(0.45..0.75);
        let rot = UnitQuaternion::from_euler_angles(
            r.gen_range(-PI..PI),
            r.gen_range(-PI..PI),
            r.gen_range(-PI..PI),
        );
        let at = line(z, rot);
        let ok = (0..=60).all(|k| {
            let x = -0.12 + 0.004 * k as f64;
            let r = project(&robot, &at(x), 0.0)
                .ok()
                .and_then(|p| sweep_of(&robot, &p, branch, &grid));
            r.is_some()
        });
        if ok {
            found = Some((z, rot));
            break;
        }
    }
    let (z, rot) = found.expect("no admissible line over the shoulder axis");
    let at = line(z, rot);
    let p0 = project(&robot, &at(-0.12), 0.0).unwrap();
    let (set, res) = sweep_of(&robot, &p0, branch, &grid).unwrap();
    let l_start = res
        .global_peak()
        .map(|g| g.lambda_rad)
        .unwrap_or(0.5 * (set.intervals()[0].lo_rad + set.intervals()[0].hi_rad));
    let home = ik(&robot, &p0, l_start, branch).unwrap();
    // the reference frame R really turns over: γ_ref jumps by π at x = 0
    let g = |x: f64| project(&robot, &at(x), 0.0).unwrap().gamma_ref_rad;
    assert!((wrap(g(0.001) - g(-0.001)).abs() - PI).abs() < 1e-6);
    let mut lp = Loop::new(home, 0.0, 0, 1);
    lp.run_static(&at(-0.12), 4.0);
    let (mut max_dp, mut max_da) = (0.0f64, 0.0f64);
    let mut elbow_prev = chain(&robot, &lp.arm.position()).p_elbow_m;
    let mut max_elbow_step = 0.0f64;
    let n = 4000;
    for k in 0..=n {
        // 0.24 m in 4 s with a smooth (cosine) start and stop, passing x = 0
        // exactly at k = n/2
        let x = -0.12 + 0.24 * 0.5 * (1.0 - (PI * k as f64 / n as f64).cos());
        lp.cycle(Some(at(x)), None, None);
        assert_eq!(lp.out.state, ControlState::Tracking, "k = {k}");
        let q = lp.arm.position();
        // off the line (lag along it does not count)
        let t = chain(&robot, &q).t_base_tcp;
        let x_on = t.translation.vector.x - (rot * Vector3::z() * d).x;
        let (dp, da) = pose_error(&robot, &q, &at(x_on.clamp(-0.12, 0.12)));
        max_dp = max_dp.max(dp);
        max_da = max_da.max(da);
        let e = chain(&robot, &q).p_elbow_m;
        max_elbow_step = max_elbow_step.max((e - elbow_prev).norm());
        elbow_prev = e;
    }
    assert!(
        max_dp < 0.5e-3 && max_da < 0.005,
        "off the path by {max_dp} m, {} deg",
        max_da.to_degrees()
    );
    assert!(
        max_elbow_step < 1e-3,
        "elbow moved {max_elbow_step} m in one cycle"
    );
    lp.assert_clean("shoulder axis");
}

/// A fault case: its name, the cycles that cause it, the state it must end in.
type Case<'a> = (&'a str, Box<dyn Fn(&mut Loop, i64) + 'a>, ControlState);

/// (c) + recovery, scripted: target jumps, NaN, unreachable, stale target,
/// stale joint states, withdrawn target; after each, the controller holds
/// without jumping and recovers by itself.
#[test]
fn bad_inputs_hold_smoothly_and_recover() {
    let robot = robot();
    let mut r = ChaCha8Rng::seed_from_u64(41);
    let a = pose_of(&robot, &random_standard_config(&robot, &mut r));
    let b = pose_of(&robot, &random_standard_config(&robot, &mut r));
    let mut lp = Loop::new(SimConfig::default().home_rad, 1e-5, 2, 9);
    // start-up: no target → hold at the measured configuration, no jump
    for _ in 0..200 {
        lp.cycle(None, None, None);
    }
    assert_eq!(lp.out.state, ControlState::Holding(HoldReason::NoTarget));
    assert!((lp.out.command_rad.unwrap() - SimConfig::default().home_rad).norm() < 1e-3);
    lp.run_static(&a, 6.0);
    assert_eq!(lp.out.state, ControlState::Tracking);
    // jump to b and back while moving
    lp.run_static(&b, 0.3);
    lp.run_static(&a, 6.0);
    let converged = |lp: &Loop, pose: &Isometry3<f64>| {
        let (dp, da) = pose_error(&robot, &lp.arm.position(), pose);
        dp < 1e-4 && da < 0.01f64.to_radians()
    };
    assert!(converged(&lp, &a));

    let mut nan = a;
    nan.translation.vector.x = f64::NAN;
    let far = Isometry3::from_parts(Translation3::new(1.5, 0.3, 0.5), a.rotation);
    let cases: [Case; 5] = [
        (
            "NaN target",
            Box::new(|lp, _| lp.cycle(Some(nan), None, None)),
            ControlState::Holding(HoldReason::Unreachable(
                armangle::kinematics::KinError::NonFinite,
            )),
        ),
        (
            "unreachable target",
            Box::new(|lp, _| lp.cycle(Some(far), None, None)),
            ControlState::Holding(HoldReason::Unreachable(
                armangle::kinematics::KinError::OutOfReach,
            )),
        ),
        (
            "stale target",
            Box::new(|lp, t0| lp.cycle(Some(b), Some(t0), None)),
            ControlState::Holding(HoldReason::StaleTarget),
        ),
        (
            "stale joints",
            Box::new(|lp, t0| lp.cycle(Some(b), None, Some(t0))),
            ControlState::Holding(HoldReason::StaleJointState),
        ),
        (
            "no target",
            Box::new(|lp, _| lp.cycle(None, None, None)),
            ControlState::Holding(HoldReason::NoTarget),
        ),
    ];
    for (name, bad, expect) in cases.iter() {
        // in motion toward b when the bad input starts
        lp.run_static(&b, 0.2);
        // stamps old enough to be stale at once
        let t0 = lp.now_ns - 600 * DT_NS;
        let q_before = lp.out.command_rad.unwrap();
        for _ in 0..1500 {
            bad(&mut lp, t0);
        }
        assert_eq!(lp.out.state, *expect, "{name}");
        // braked to a stop near where it was
        assert!(lp.arm.velocity().norm() < 1e-9, "{name}: still moving");
        assert!(
            (lp.out.command_rad.unwrap() - q_before).amax() < 0.5,
            "{name}: drifted while holding"
        );
        // recovery
        lp.run_static(&a, 8.0);
        assert_eq!(lp.out.state, ControlState::Tracking, "{name}: no recovery");
        assert!(converged(&lp, &a), "{name}: not converged after recovery");
    }
    lp.assert_clean("bad inputs");
}

/// Seeded stress: random sequences of reachable poses (static, jumping,
/// moving), NaN, unreachable, stale and withdrawn targets, stale joints,
/// with noise and latency; zero violations, no NaN, and recovery at the end.
#[test]
fn seeded_stress_has_no_violations() {
    let robot = robot();
    let mut r = ChaCha8Rng::seed_from_u64(1234);
    let mut blocked = 0;
    for seq in 0..16 {
        let noise = if seq % 2 == 0 { 0.0 } else { 2e-5 };
        let mut lp = Loop::new(SimConfig::default().home_rad, noise, seq % 4, seq as u64);
        let mut current = pose_of(&robot, &random_standard_config(&robot, &mut r));
        for _event in 0..8 {
            let cycles = r.gen_range(100..1500);
            let next = pose_of(&robot, &random_standard_config(&robot, &mut r));
            let t0 = lp.now_ns;
            match r.gen_range(0..8) {
                0 | 1 => lp.run_static(&current, cycles as f64 * DT_S),
                2 => {
                    current = next;
                    lp.run_static(&current, cycles as f64 * DT_S);
                }
                3 => {
                    // straight-line interpolation toward the next pose,
                    // streamed at 1 kHz or (held in between) at 100 Hz
                    let every = if r.gen_bool(0.5) { 1 } else { 10 };
                    for k in 0..cycles {
                        let s = (k / every * every) as f64 / cycles as f64;
                        let t = Translation3::from(
                            current.translation.vector.lerp(&next.translation.vector, s),
                        );
                        let q = current.rotation.slerp(&next.rotation, s);
                        lp.cycle(Some(Isometry3::from_parts(t, q)), None, None);
                    }
                    current = next;
                }
                4 => {
                    let mut nan = current;
                    nan.translation.vector[r.gen_range(0..3)] = f64::NAN;
                    for _ in 0..cycles {
                        lp.cycle(Some(nan), None, None);
                    }
                }
                5 => {
                    let mut far = current;
                    far.translation.vector *= r.gen_range(1.6..3.0);
                    for _ in 0..cycles {
                        lp.cycle(Some(far), None, None);
                    }
                }
                6 => {
                    for _ in 0..cycles {
                        lp.cycle(Some(next), Some(t0), None);
                    }
                }
                _ => {
                    for _ in 0..cycles {
                        if r.gen_bool(0.5) {
                            lp.cycle(Some(current), None, Some(t0));
                        } else {
                            lp.cycle(None, None, None);
                        }
                    }
                }
            }
        }
        lp.run_static(&current, 8.0);
        // a long elbow swing (slowed where the joints move fast per degree
        // of λ) may still be under way: give it up to 20 s more
        for _ in 0..200 {
            let off = wrap(lp.out.lambda_rad - lp.out.lambda_goal_rad).abs();
            if off.is_nan() || off <= 1e-4 {
                break;
            }
            lp.run_static(&current, 0.1);
        }
        assert_eq!(
            lp.out.state,
            ControlState::Tracking,
            "sequence {seq}: no recovery"
        );
        let (dp, da) = pose_error(&robot, &lp.arm.position(), &current);
        let tr = lp.out.tracking;
        // A streamed straight line between two random poses may cross where
        // no admissible arm angle continues it: the arm then stops on it.
        let blocked_on_path = tr.mode == TrackingMode::Blocked && tr.path_error_m < 1e-9;
        assert!(
            (dp < 1e-4 && da < 0.01f64.to_radians()) || blocked_on_path,
            "sequence {seq}: neither converged ({dp} m, {da} rad) nor blocked on the path: {tr:?} {:?}",
            lp.ctrl.stats()
        );
        blocked += usize::from(blocked_on_path);
        lp.assert_clean_but_reported(&format!("stress sequence {seq}"));
        // The final clamp is a safety net; it may act in rare corner cases
        // (the tracker following a fallback plan), never often.
        assert!(
            lp.ctrl.stats().clamped_cycles <= 5,
            "sequence {seq}: the final clamp acted often: {:?}",
            lp.ctrl.stats()
        );
    }
    println!("{blocked} of 16 sequences ended blocked on a path");
    assert!(blocked <= 4, "{blocked} of 16 sequences ended blocked");
}

/// Joint-state gaps of 100 ms to 2 s during a full-speed joint-space move
/// and during motion along a path, with the node's behaviour of sending
/// nothing while the joint states are stale: the first command after the
/// gap continues from the last one sent and from the arm (which held it),
/// within the velocity and acceleration limits, for every gap length.
#[test]
fn joint_state_gaps_continue_from_the_last_command() {
    let robot = robot();
    let mut r = ChaCha8Rng::seed_from_u64(61);
    for gap_ms in [100i64, 260, 300, 450, 600, 2000] {
        // a distant target: a joint-space move at full speed
        let a = pose_of(&robot, &random_standard_config(&robot, &mut r));
        let mut lp = Loop::new(SimConfig::default().home_rad, 0.0, 0, 1);
        lp.run_static(&a, 0.8);
        let v = lp.arm.velocity().amax();
        assert!(v > 0.3, "gap {gap_ms} ms: not moving fast ({v:.3} rad/s)");
        let mut last_sent = lp.out.command_rad.unwrap();
        let t0 = lp.now_ns;
        for _ in 0..gap_ms {
            lp.cycle(Some(a), None, Some(t0));
            if lp.out.state != ControlState::Holding(HoldReason::StaleJointState) {
                last_sent = lp.out.command_rad.unwrap();
            }
        }
        lp.run_static(&a, 0.001);
        let first = lp.out.command_rad.unwrap();
        for i in 0..7 {
            let step = (first[i] - last_sent[i]).abs();
            assert!(
                step <= robot.limits.velocity_rad_s[i] * DT_S,
                "gap {gap_ms} ms: A{} steps {step:.2e} rad after the gap",
                i + 1
            );
        }
        lp.run_static(&a, 8.0);
        let (dp, _) = pose_error(&robot, &lp.arm.position(), &a);
        assert!(dp < 1e-6, "gap {gap_ms} ms: target not reached ({dp} m)");
        lp.assert_clean(&format!("gap {gap_ms} ms"));
    }
}

/// A start inside the margin band (A2 1° from its hardware limit, A4 on the
/// singular side of the branch margin): without a target nothing moves for
/// 5 s; with one, the arm leaves the band as part of its motion.
#[test]
fn a_start_inside_the_margin_band_does_not_move() {
    let robot = robot();
    let mut home = SimConfig::default().home_rad;
    home[1] = robot.limits.position_rad[1] - 1f64.to_radians();
    home[3] = -0.02;
    let mut lp = Loop::new(home, 0.0, 0, 1);
    for _ in 0..5000 {
        lp.cycle(None, None, None);
        assert_eq!(lp.out.command_rad, Some(home), "moved without a target");
    }
    assert_eq!(lp.out.state, ControlState::Holding(HoldReason::NoTarget));
    let mut r = ChaCha8Rng::seed_from_u64(62);
    let a = pose_of(&robot, &random_standard_config(&robot, &mut r));
    lp.run_static(&a, 8.0);
    let (dp, _) = pose_error(&robot, &lp.arm.position(), &a);
    assert!(dp < 1e-6, "target not reached ({dp} m)");
    // (the start itself lies outside the margin box, so the box check of
    // assert_clean does not apply; the arm's hardware limits do)
    assert_eq!(lp.arm.violations().total(), 0, "{:?}", lp.arm.violations());
    assert_eq!(lp.nan_outputs, 0);
    assert_eq!(lp.accel_violations, 0);
}

/// An arm that stops taking commands in the middle of a full-speed move
/// (blocked, drives off): the command moves only while within the
/// following-error bound of the measured joints and stops at once beyond
/// it, the controller then re-locks onto the measured joints and says why;
/// when the arm takes commands again the command is within the bound of
/// where it stands, and the arm reaches the target.
#[test]
fn an_arm_that_stops_following_is_not_run_away_from() {
    let robot = robot();
    let bound = SafetyParams::default().following_error_rad;
    let mut r = ChaCha8Rng::seed_from_u64(63);
    let a = pose_of(&robot, &random_standard_config(&robot, &mut r));
    let mut lp = Loop::new(SimConfig::default().home_rad, 0.0, 0, 1);
    lp.run_static(&a, 0.8);
    assert!(lp.arm.velocity().amax() > 0.3, "not moving fast");
    lp.frozen = true;
    let mut held = false;
    let mut prev_cmd = lp.out.command_rad.unwrap();
    for _ in 0..2000 {
        let q_arm = lp.arm.measured();
        lp.cycle(Some(a), None, None);
        let q_cmd = lp.out.command_rad.unwrap();
        let holding = lp.out.state == ControlState::Holding(HoldReason::FollowingError);
        if !holding {
            // moving only while within the bound of the arm it measured
            for i in 0..7 {
                let v_dt = robot.limits.velocity_rad_s[i] * DT_S;
                assert!(
                    (q_cmd[i] - q_arm[i]).abs() <= bound[i] + v_dt,
                    "A{}: the command ran {:.3} rad away from the arm",
                    i + 1,
                    (q_cmd[i] - q_arm[i]).abs()
                );
            }
        } else if !held {
            // the first cycle beyond the bound: the command stops there
            assert_eq!(q_cmd, prev_cmd, "the command moved beyond the bound");
        }
        held |= holding;
        prev_cmd = q_cmd;
    }
    assert!(held, "no following-error hold reported");
    assert!(lp.ctrl.stats().following_errors >= 1);
    lp.frozen = false;
    let q_arm = lp.arm.position();
    lp.cycle(Some(a), None, None);
    let first = lp.out.command_rad.unwrap();
    for i in 0..7 {
        assert!(
            (first[i] - q_arm[i]).abs() <= bound[i] + robot.limits.velocity_rad_s[i] * DT_S,
            "A{} is {:.3} rad from the arm when it follows again",
            i + 1,
            (first[i] - q_arm[i]).abs()
        );
    }
    lp.run_static(&a, 10.0);
    let (dp, _) = pose_error(&robot, &lp.arm.position(), &a);
    assert!(dp < 1e-6, "target not reached ({dp} m)");
    // (the arm judges its commands' speed as if they came one period apart:
    // the two seconds it took none make the first one after look fast)
    assert_eq!(lp.arm.violations().position, 0, "{:?}", lp.arm.violations());
}
