//! Invariant-checking fuzz harness, shared by the cargo-fuzz targets in
//! `tests/fuzz/fuzz_targets/` and by the replay test
//! `tests/fuzz_regressions.rs` (both include this file with `#[path]`).
//!
//! Every entry point takes raw bytes and panics if, and only if, an invariant
//! of the code under test is broken (a panic inside the code under test is a
//! failure too). The bytes are decoded by [`Bytes`] into structured inputs:
//! plausible values most of the time, arbitrary bit patterns (NaN, ±inf,
//! subnormals, huge values) some of the time, so the fuzzer reaches both the
//! normal paths and the rejection paths.
//!
//! | target | code under test | invariants |
//! |---|---|---|
//! | `kinematics` | `project`, `surject`, `ik`, `fk`, `NullSpaceCoeffs`, `admissible_set`, `sweep`, `SweepGrid::new` | no panic; finite outputs; TSP∘TSS round trip; q of every admissible λ and of every peak within limits − margin |
//! | `controller` | `Controller::step` over a sequence of cycles | no panic; commands finite, inside the margin box (or no farther out than the last one), steps ≤ v_max·dt |
//! | `ros_args` | `RosArgs::parse`, `identity`, `resolve`, `normalize_namespace`, `validate_change` | no panic; resolved names valid and absolute; read-only (safety) parameters never change through a set request |
//! | `params_file` | `params_from_yaml`, `load_layered` (defaults + params file + `-p`) | no panic; a loaded set passes `check()` and survives a dump/reload round trip |
//! | `config` | `RobotConfig::from_yaml`/`validate`, `TopicsConfig::from_yaml`, `NodeParams`/`SimParams` | no panic; a validated robot is physically sane and usable by the kinematics and the controller |
#![allow(dead_code)]

use armangle::config::robot::RobotConfig;
use armangle::config::topics::TopicsConfig;
use armangle::control::follow::PathFollower as Controller;
use armangle::control::{
    CycleInput, CycleOutput, JointSample, SafetyParams, TargetSample, TuningParams,
};
use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::sweep::sweep;
use armangle::kinematics::*;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// A fuzz target: its name and entry point.
pub type Target = (&'static str, fn(&[u8]));

/// The fuzz targets.
#[cfg(feature = "ros")]
pub const TARGETS: &[Target] = &[
    ("kinematics", kinematics),
    ("controller", controller),
    ("ros_args", ros_args),
    ("params_file", params_file),
    ("config", config),
];

/// The fuzz targets: name and entry point (without the ROS adapter).
#[cfg(not(feature = "ros"))]
pub const TARGETS: &[Target] = &[
    ("kinematics", kinematics),
    ("controller", controller),
    ("config", config),
];

/// A reader of fuzz bytes; past the end it yields zeros, so every input decodes.
pub struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Bytes<'a> {
    /// Reads from the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Bytes { data, pos: 0 }
    }
    /// True once every byte was consumed.
    pub fn is_empty(&self) -> bool {
        self.pos >= self.data.len()
    }
    /// The next byte (0 past the end).
    pub fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    /// The next little-endian u32.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    /// The next little-endian u64.
    pub fn u64(&mut self) -> u64 {
        (self.u32() as u64) | ((self.u32() as u64) << 32)
    }
    /// A value in [lo, hi] from 32 bits.
    pub fn unit(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.u32() as f64 / u32::MAX as f64)
    }
    /// A plausible value in [lo, hi] (7 times in 8) or any f64 bit pattern /
    /// special value (1 time in 8).
    pub fn f64_in(&mut self, lo: f64, hi: f64) -> f64 {
        let tag = self.u8();
        match tag {
            0..=223 => self.unit(lo, hi),
            224..=231 => f64::from_bits(self.u64()),
            232..=235 => f64::NAN,
            236..=239 => f64::INFINITY,
            240..=243 => f64::NEG_INFINITY,
            244..=247 => 0.0,
            248..=251 => self.unit(-1e-300, 1e-300),
            _ => self.unit(-1e9, 1e9),
        }
    }
    /// The rest as (lossy) UTF-8 text.
    pub fn rest_text(&mut self) -> String {
        let s = String::from_utf8_lossy(self.data.get(self.pos..).unwrap_or(&[])).into_owned();
        self.pos = self.data.len();
        s
    }
}

/// One of the shipped robot presets.
pub fn robot_of(b: u8) -> RobotModel {
    match b % 3 {
        0 => RobotModel::kuka_iiwa14_r820(),
        1 => RobotModel::kuka_iiwa7_r800(),
        _ => RobotModel::kuka_lwr4plus(),
    }
}

/// A pose: plausible (around the workspace, unit quaternion) or wild.
pub fn pose(b: &mut Bytes) -> Isometry3<f64> {
    let mode = b.u8();
    let t = Vector3::new(
        b.f64_in(-1.5, 1.5),
        b.f64_in(-1.5, 1.5),
        b.f64_in(-1.0, 2.0),
    );
    let q = Quaternion::new(
        b.f64_in(-1.0, 1.0),
        b.f64_in(-1.0, 1.0),
        b.f64_in(-1.0, 1.0),
        b.f64_in(-1.0, 1.0),
    );
    // 3 in 4: normalized (as the ROS side hands it over); else raw.
    let rot = if mode & 3 != 0 {
        UnitQuaternion::new_normalize(q)
    } else {
        UnitQuaternion::new_unchecked(q)
    };
    Isometry3::from_parts(Translation3::from(t), rot)
}

/// Joint values within ±`scale`·limit (scale > 1 reaches past the limits).
pub fn joints_in(b: &mut Bytes, robot: &RobotModel, scale: f64) -> Joints {
    Joints::from_fn(|i, _| b.unit(-scale, scale) * robot.limits.position_rad[i])
}

fn finite7(q: &Joints) -> bool {
    q.iter().all(|v| v.is_finite())
}

/// The largest amount \[rad\] by which `q` exceeds the limits less `margin`.
pub fn limit_excess(robot: &RobotModel, q: &Joints, margin: f64) -> f64 {
    (0..7)
        .map(|i| q[i].abs() - (robot.limits.position_rad[i] - margin))
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Tolerance \[rad\] on the joint limits at an interval end (the ends are the
/// roots of the limit equations, computed in closed form).
pub const END_TOL_RAD: f64 = 1e-7;
/// The same at a shoulder or wrist singularity (see [`kinematics`]).
pub const SINGULAR_END_TOL_RAD: f64 = 1e-5;

/// Tolerance \[rad\] on q1/q3 (q5/q7) next to a singular shoulder (wrist):
/// from a rotation matrix with entries rounded to ε, q1 and q3 are separable
/// only to about ε/|sin q2| (a fuzz input had |q6| = 2.5e-12, so 9e-5), and
/// never better than [`SINGULAR_END_TOL_RAD`]. The interval end's λ itself
/// carries a few ε of absolute error, and q1 (q7) moves at up to about
/// 1/|sin q2| per radian of λ there: a fuzz input (an A6 end inside the q1
/// swing of a shoulder pass, |q2| = 4.9e-10) was off by 23 ε/|sin q2|. So
/// 64 ε/|sin q2|.
pub fn singular_tol_rad(q: &armangle::kinematics::Joints) -> f64 {
    let s = q[1].sin().abs().min(q[5].sin().abs());
    SINGULAR_END_TOL_RAD.max(64.0 * f64::EPSILON / s)
}

/// Kinematics core: projection, surjection, IK/FK, μ, admissible set, sweep.
pub fn kinematics(data: &[u8]) {
    let mut b = Bytes::new(data);
    let robot = robot_of(b.u8());
    let pose = pose(&mut b);
    let hint = b.f64_in(-4.0, 4.0);
    let lambda = b.f64_in(-7.0, 7.0);
    let branch = Branch::from_index(b.u8() & 7);
    let margin = b.f64_in(0.0, 0.2);
    let step = b.f64_in(0.004, 0.2);
    let grid = match SweepGrid::new(step) {
        Ok(g) => {
            assert!(
                g.len() >= 4 && g.len() <= MAX_GRID_POINTS,
                "grid {}",
                g.len()
            );
            assert!(g.step_rad().is_finite() && g.step_rad() > 0.0);
            g
        }
        Err(_) => SweepGrid::one_degree(),
    };
    // Also a pose made from joints (always reachable): exercises the
    // admissible set on poses that have one.
    let q_seed = joints_in(&mut b, &robot, 1.0);
    let use_fk_pose = b.u8() & 1 == 0;
    let pose = if use_fk_pose {
        fk(&robot, &q_seed, hint.clamp(-4.0, 4.0))
            .map(|s| s.t_base_tcp)
            .unwrap_or(pose)
    } else {
        pose
    };

    let Ok(p) = project(&robot, &pose, hint) else {
        return;
    };
    assert!(p.is_finite(), "project gave non-finite {p:?} for {pose:?}");
    assert!(p.r_ref_m >= 0.0, "r_ref < 0: {p:?}");
    assert!(
        (0.0..=core::f64::consts::PI).contains(&p.beta_ref_rad),
        "β_ref out of [0, π]: {p:?}"
    );
    // TSS ∘ TSP is the identity on poses (within the workspace scale).
    let pos = pose.translation.vector;
    if pos.norm() < 10.0 {
        let back = surject(&robot, &p);
        let dp = (back.translation.vector - pos).norm();
        // project() accepts rotations within 1e-6 of orthonormal; surject()
        // returns an exact one, which moves the TCP by up to that much of d_wt.
        let non_unit = (pose.rotation.quaternion().norm_squared() - 1.0).abs();
        let tol = 1e-8 + 2.0 * non_unit * (robot.d_wt_m() + 1.0);
        assert!(
            dp < tol,
            "surject(project(pose)) off by {dp} m: {pose:?} → {p:?}"
        );
    }

    if let Ok(q) = ik(&robot, &p, lambda, branch) {
        assert!(
            finite7(&q),
            "ik gave non-finite {q:?} for {p:?}, λ={lambda}"
        );
        assert!(q.iter().all(|v| v.abs() <= core::f64::consts::PI + 1e-12));
        let s = fk(&robot, &q, p.gamma_ref_rad).expect("fk of a finite q");
        assert!(
            s.params.is_finite() && s.lambda_rad.is_finite(),
            "fk: {s:?}"
        );
        // IK reaches the pose.
        let dp = (s.t_base_tcp.translation.vector - surject(&robot, &p).translation.vector).norm();
        // 1 µm, or more next to a gimbal configuration (sin q2 or sin q6 a few
        // orders of magnitude above rotation::SINGULAR_SIN): the ZYZ
        // extraction splits the angles with ~eps/sin error, times the arm's
        // reach (measured: 2e-7 m; 3e-6 m at sin q2 = 1.3e-12).
        let reach_m = robot.d_bs_m + robot.d_se_m + robot.d_ew_m + robot.d_wt_m();
        let tol_m = 1e-6f64.max(singular_tol_rad(&q) * reach_m);
        assert!(
            dp < tol_m,
            "fk(ik(p)) misses the pose by {dp} m: {p:?} λ={lambda}"
        );
    }
    let Ok(coeffs) = NullSpaceCoeffs::new(&robot, &p) else {
        return;
    };
    if lambda.is_finite() {
        let mu = coeffs.mu_at(lambda);
        assert!(mu.is_finite() && mu >= 0.0, "μ({lambda}) = {mu} for {p:?}");
    }
    let Ok(set) = admissible_set(&robot, &p, branch, margin) else {
        return;
    };
    let mut prev_hi = f64::NEG_INFINITY;
    for iv in set.intervals() {
        assert!(
            iv.lo_rad.is_finite() && iv.hi_rad.is_finite() && iv.lo_rad <= iv.hi_rad,
            "bad interval {iv:?}"
        );
        assert!(
            iv.lo_rad >= prev_hi,
            "intervals overlap or unsorted: {:?}",
            set.intervals()
        );
        prev_hi = iv.hi_rad;
        if iv.is_full_circle() {
            continue;
        }
        // Every λ of an admissible interval gives q within limits − margin.
        for (k, tol) in [
            (0.0, END_TOL_RAD),
            (0.25, 1e-9),
            (0.5, 1e-9),
            (0.75, 1e-9),
            (1.0, END_TOL_RAD),
        ] {
            let l = iv.lo_rad + k * iv.width_rad();
            let q = ik(&robot, &p, l, branch).expect("ik inside an admissible interval");
            let ex = limit_excess(&robot, &q, margin);
            // At the shoulder/wrist singularity (q2 or q6 ≈ 0) only q1 + q3
            // (q5 + q7) is defined and each is ill-conditioned in λ: the
            // closed-form interval end and IK's split then agree to ~1e-5.
            // Inside the swing itself (intervals there can be ~1e-11 wide, a
            // fuzz input) the same holds at interior points.
            let singular = q[1].abs() < 1e-6 || q[5].abs() < 1e-6;
            let tol = if singular {
                singular_tol_rad(&q).max(tol)
            } else {
                tol
            };
            assert!(
                ex <= tol,
                "λ={l} (k={k}) of admissible {iv:?} violates a limit by {ex} rad: q={q:?}, p={p:?}, branch {}, margin {margin}",
                branch.label()
            );
        }
    }
    let mut out = SweepResult::default();
    sweep(&coeffs, &set, &grid, &mut out);
    for pk in out.peaks() {
        assert!(
            pk.mu.is_finite() && pk.lambda_rad.is_finite(),
            "peak {pk:?}"
        );
        assert!((pk.interval as usize) < set.intervals().len());
        let q = ik(&robot, &p, pk.lambda_rad, branch).expect("ik at a peak");
        let ex = limit_excess(&robot, &q, margin);
        let singular = q[1].abs() < 1e-6 || q[5].abs() < 1e-6;
        let tol = if singular {
            singular_tol_rad(&q)
        } else {
            END_TOL_RAD
        };
        assert!(
            ex <= tol,
            "peak {pk:?} violates a limit by {ex} rad: q={q:?}"
        );
    }
    if let Some(g) = out.global_peak() {
        assert!(
            out.peaks().iter().all(|pk| pk.mu <= g.mu),
            "global peak is not the best"
        );
    }
}

/// The controller over a sequence of cycles with arbitrary inputs (targets,
/// joint states, clock, tuning). Checks every command of every cycle.
pub fn controller(data: &[u8]) {
    let mut b = Bytes::new(data);
    let robot = robot_of(b.u8());
    let safety = SafetyParams {
        limit_margin_rad: b.f64_in(0.0, 0.2),
        cycle_period_s: match b.u8() % 4 {
            0 => 0.001,
            1 => 0.002,
            2 => 0.0005,
            _ => b.f64_in(0.00025, 0.02),
        },
        // (not drawn from the input, so that the committed inputs keep
        // their meaning)
        following_error_rad: SafetyParams::default().following_error_rad,
    };
    let mut ctl = Controller::new(&robot, safety);
    let sp = *ctl.safety();
    assert!(sp.limit_margin_rad.is_finite() && sp.limit_margin_rad >= 0.0);
    assert!(sp.cycle_period_s.is_finite() && sp.cycle_period_s > 0.0);
    let dt = sp.cycle_period_s;
    let period_ns = ((dt * 1e9) as i64).max(1);
    let q_box: [f64; 7] =
        core::array::from_fn(|i| (robot.limits.position_rad[i] - sp.limit_margin_rad).max(0.0));
    let grid = if b.u8() & 1 == 0 {
        SweepGrid::one_degree()
    } else {
        SweepGrid::new(b.unit(0.005, 0.2)).unwrap_or_else(|_| SweepGrid::one_degree())
    };
    let mut tuning = TuningParams::default();
    let mut out = CycleOutput::default();
    let mut input = CycleInput {
        now_ns: b.u64() as i64 & 0x0000_ffff_ffff_ffff,
        target: None,
        joints: None,
    };
    let (mut tseq, mut jseq) = (0u64, 0u64);
    // The "arm": follows the commands (as srs_sim does), unless overridden.
    let mut arm: Option<Joints> = None;
    let mut prev_cmd: Option<Joints> = None;
    let mut echo = true;
    let mut cycles = 0usize;
    while !b.is_empty() && cycles < 2000 {
        let op = b.u8();
        match op % 16 {
            // a reachable target near/away from the arm
            0..=2 => {
                let q = joints_in(&mut b, &robot, 0.95);
                if let Ok(s) = fk(&robot, &q, 0.0) {
                    tseq += 1;
                    input.target = Some(TargetSample {
                        t_base_tcp: s.t_base_tcp,
                        received_ns: input.now_ns,
                        seq: tseq,
                    });
                }
            }
            // a small step of the current target (a stream)
            3 => {
                if let Some(t) = &mut input.target {
                    let d = Vector3::new(
                        b.unit(-0.01, 0.01),
                        b.unit(-0.01, 0.01),
                        b.unit(-0.01, 0.01),
                    );
                    t.t_base_tcp.translation.vector += d;
                    tseq += 1;
                    t.seq = tseq;
                    t.received_ns = input.now_ns;
                }
            }
            // any pose (unreachable, wild, non-unit)
            4 => {
                tseq += 1;
                input.target = Some(TargetSample {
                    t_base_tcp: pose(&mut b),
                    received_ns: input.now_ns,
                    seq: tseq,
                });
            }
            // joint state: a jump to somewhere (within or past the limits), or NaN
            5 => {
                let scale = [0.9, 1.0, 1.05, 2.0][(b.u8() & 3) as usize];
                let mut q = joints_in(&mut b, &robot, scale);
                if b.u8() < 16 {
                    q[(b.u8() % 7) as usize] = b.f64_in(-4.0, 4.0);
                }
                arm = Some(q);
            }
            // stop / resume the joint-state stream (echo of the commands)
            6 => echo = !echo,
            7 => input.joints = None,
            // clock: a jump (restart length, stale), backwards, or arbitrary
            8 => {
                let dt_ns: i64 = match b.u8() % 6 {
                    0 => 250_000_000,
                    1 => 600_000_000,
                    2 => -(b.u32() as i64),
                    3 => b.u64() as i64 >> (b.u8() % 64),
                    4 => 0,
                    _ => b.u32() as i64,
                };
                input.now_ns = input.now_ns.saturating_add(dt_ns);
            }
            // arbitrary receive times
            9 => {
                let r = b.u64() as i64;
                if let Some(t) = &mut input.target {
                    t.received_ns = r;
                }
                if let Some(j) = &mut input.joints {
                    j.received_ns = b.u64() as i64;
                }
            }
            // tuning (the core sanitizes out-of-range values)
            10 => {
                tuning = TuningParams {
                    hysteresis_ratio: b.f64_in(0.0, 1.0),
                    dwell_time_s: b.f64_in(0.0, 1.0),
                    lambda_rate_max_rad_s: b.f64_in(0.0, 12.0),
                    lambda_accel_max_rad_s2: b.f64_in(0.0, 120.0),
                    target_timeout_s: b.f64_in(0.0, 2.0),
                    joint_state_timeout_s: b.f64_in(0.0, 1.0),
                }
            }
            // otherwise: run some cycles
            _ => {}
        }
        let n = 1 + (b.u8() % 32) as usize;
        for _ in 0..n {
            cycles += 1;
            input.now_ns = input.now_ns.saturating_add(period_ns);
            if echo {
                if let Some(q) = arm {
                    jseq += 1;
                    input.joints = Some(JointSample {
                        q_rad: q,
                        received_ns: input.now_ns,
                        seq: jseq,
                    });
                }
            }
            let resyncs_before = ctl.stats().resyncs;
            let following_before = ctl.stats().following_errors;
            let was_waiting = prev_cmd.is_none();
            ctl.step(&robot, &grid, &tuning, &input, &mut out);
            // (a re-lock and a following-error hold both command the measured joints)
            let relocked = ctl.stats().resyncs != resyncs_before
                || ctl.stats().following_errors != following_before
                || was_waiting;
            match out.command_rad {
                None => {
                    assert!(
                        matches!(out.state, armangle::control::ControlState::Waiting),
                        "no command outside Waiting: {:?}",
                        out.state
                    );
                    assert!(prev_cmd.is_none(), "the command disappeared after start-up");
                }
                Some(q) => {
                    assert!(finite7(&q), "non-finite command {q:?}");
                    assert!(
                        finite7(&out.command_velocity_rad_s),
                        "non-finite velocity {:?}",
                        out.command_velocity_rad_s
                    );
                    assert!(out.mu.is_finite(), "μ of a finite command is {}", out.mu);
                    for i in 0..7 {
                        let step_max = robot.limits.velocity_rad_s[i] * dt;
                        match (prev_cmd, relocked) {
                            (Some(p), false) => {
                                let hi = q_box[i].max(p[i].abs());
                                assert!(
                                    q[i].abs() <= hi + 4.0 * f64::EPSILON * hi.max(1.0),
                                    "A{} command {} beyond max(box {}, last |{}|)",
                                    i + 1,
                                    q[i],
                                    q_box[i],
                                    p[i]
                                );
                                assert!(
                                    // (+ rounding at the magnitude of q: a start far out, e.g. 1e9 rad)
                                    (q[i] - p[i]).abs() <= step_max * (1.0 + 1e-9) + 4.0 * f64::EPSILON * p[i].abs().max(1.0),
                                    "A{} stepped {} > v_max·dt = {step_max} (from {} to {}, box {}, state {:?}, dt {dt}, stats {:?})",
                                    i + 1,
                                    (q[i] - p[i]).abs(),
                                    p[i],
                                    q[i],
                                    q_box[i],
                                    out.state,
                                    ctl.stats()
                                );
                            }
                            _ => {
                                // (re)start: within one step of the measured joints
                                let m = input
                                    .joints
                                    .map(|j| j.q_rad)
                                    .expect("a start needs a joint state");
                                assert!(
                                    (q[i] - m[i]).abs() <= step_max * (1.0 + 1e-9) + 1e-15,
                                    "A{} start command {} is not at the measured {}",
                                    i + 1,
                                    q[i],
                                    m[i]
                                );
                            }
                        }
                    }
                    if echo && arm.is_some_and(|a| (0..7).all(|i| a[i].abs() <= q_box[i])) {
                        arm = Some(q);
                    }
                    prev_cmd = Some(q);
                }
            }
            for iv in out.intervals.intervals() {
                assert!(iv.lo_rad.is_finite() && iv.hi_rad.is_finite() && iv.lo_rad <= iv.hi_rad);
            }
        }
    }
}

/// The standard ROS 2 arguments: parsing, node identity, name resolution,
/// and run-time parameter set requests (read-only safety parameters).
#[cfg(feature = "ros")]
pub fn ros_args(data: &[u8]) {
    use armangle::config::node::{NodeParams, SimParams};
    use armangle::ros::args::{normalize_namespace, RosArgs};
    use armangle::ros::params::validate_change;
    use ros2_client::ParameterValue;

    let mut b = Bytes::new(data);
    let sel = b.u8();
    let text = b.rest_text();
    // arguments separated by NUL (or newline), as argv would be
    let args: Vec<&str> = text.split(['\0', '\n']).collect();
    let parsed = RosArgs::parse(args.iter().copied());
    if let Ok(ra) = &parsed {
        let n_ros: usize =
            ra.node_name.len() + ra.namespace.len() + ra.remaps.len() + ra.params.len();
        assert!(
            n_ros + ra.params_files.len() + ra.log_levels.len() + ra.app_args.len() <= args.len()
        );
        let _ = ra.log_filter();
        for default in ["armangle_node", "srs_sim"] {
            let Ok(id) = ra.identity(default) else {
                continue;
            };
            assert!(
                !id.name.is_empty() && !id.name.contains('/'),
                "node name {:?}",
                id.name
            );
            assert!(
                id.namespace.starts_with('/'),
                "namespace {:?}",
                id.namespace
            );
            assert!(
                id.namespace == "/" || !id.namespace.ends_with('/'),
                "namespace {:?}",
                id.namespace
            );
            assert_eq!(
                normalize_namespace(&id.namespace).as_deref(),
                Ok(id.namespace.as_str()),
                "namespace normalization is not idempotent"
            );
            let fqn = id.fully_qualified_name();
            assert!(
                fqn.starts_with('/') && fqn.ends_with(&id.name),
                "fqn {fqn:?}"
            );
            let _ = ra.params_for(default, &id.name).count();
            let names = [
                "target_pose",
                "~/arm_angle",
                "/joint_states",
                "~",
                "/diagnostics",
            ];
            for name in names.iter().copied().chain(args.iter().copied().take(8)) {
                if let Ok(r) = id.resolve(name) {
                    assert!(
                        r.starts_with('/') && r.len() > 1 && !r.ends_with('/'),
                        "resolved {name:?} to {r:?}"
                    );
                    assert!(!r.contains("//"), "resolved {name:?} to {r:?}");
                    assert!(
                        r[1..].split('/').all(|t| !t.is_empty()
                            && !t.starts_with(|c: char| c.is_ascii_digit())
                            && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')),
                        "resolved {name:?} to invalid {r:?}"
                    );
                }
            }
        }
    }
    let _ = normalize_namespace(&text);

    // A run-time set request: name and value from the input.
    let pick = |k: u8, list: &[&'static str]| -> String {
        if k < 200 {
            list.get(k as usize % list.len().max(1))
                .copied()
                .unwrap_or("robot")
                .to_string()
        } else {
            args.first().copied().unwrap_or("").to_string()
        }
    };
    let mut vb = Bytes::new(data.get(1..).unwrap_or(&[]));
    let value = match vb.u8() % 10 {
        0 => ParameterValue::NotSet,
        1 => ParameterValue::Boolean(vb.u8() & 1 == 1),
        2 => ParameterValue::Integer(vb.u64() as i64 >> (vb.u8() % 64)),
        3 | 4 => ParameterValue::Double(vb.f64_in(-100.0, 1000.0)),
        5 => ParameterValue::String(args.get(1).copied().unwrap_or("").to_string()),
        6 => ParameterValue::DoubleArray(
            (0..(vb.u8() % 9))
                .map(|_| vb.f64_in(-200.0, 200.0))
                .collect(),
        ),
        7 => ParameterValue::IntegerArray(
            (0..(vb.u8() % 9)).map(|_| vb.u32() as i64 - 1000).collect(),
        ),
        8 => ParameterValue::StringArray(args.iter().take(3).map(|s| s.to_string()).collect()),
        _ => ParameterValue::ByteArray(data.iter().take(4).copied().collect()),
    };
    if sel & 1 == 0 {
        let cur = NodeParams::default();
        let name = pick(
            sel >> 1,
            &NodeParams::PARAMS
                .iter()
                .map(|p| p.name)
                .collect::<Vec<_>>(),
        );
        check_change(&cur, &name, &value, validate_change(&cur, &name, &value));
    } else {
        let cur = SimParams::default();
        let name = pick(
            sel >> 1,
            &SimParams::PARAMS.iter().map(|p| p.name).collect::<Vec<_>>(),
        );
        check_change(&cur, &name, &value, validate_change(&cur, &name, &value));
    }

    #[cfg(feature = "ros")]
    fn check_change<T: armangle::ros::params::ParamSchema + std::fmt::Debug>(
        cur: &T,
        name: &str,
        value: &ros2_client::ParameterValue,
        r: Result<T, String>,
    ) {
        let Ok(new) = r else {
            return;
        };
        assert!(
            new.check().is_ok(),
            "accepted {name} = {value:?} fails check(): {new:?}"
        );
        let before = yaml_serde::to_value(cur).expect("serialize");
        let after = yaml_serde::to_value(&new).expect("serialize");
        for ro in T::READ_ONLY {
            assert_eq!(
                before.get(*ro),
                after.get(*ro),
                "read-only {ro} changed by a set of {name} = {value:?}"
            );
        }
        // only the named parameter may change
        if let (Some(bm), Some(am)) = (before.as_mapping(), after.as_mapping()) {
            for (k, v) in bm {
                if k.as_str() != Some(name) {
                    assert_eq!(Some(v), am.get(k), "{k:?} changed by a set of {name}");
                }
            }
        }
    }
}

/// A per-process scratch file for the params-file target.
#[cfg(feature = "ros")]
fn scratch(tag: &str) -> std::path::PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        std::path::PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    dir.join(format!("armangle-fuzz-{}-{tag}.yaml", std::process::id()))
}

/// Params files and their layering under `-p` overrides. Input: arguments
/// (NUL-separated) up to the first 0x01 byte, then the YAML text.
#[cfg(feature = "ros")]
pub fn params_file(data: &[u8]) {
    use armangle::config::node::{NodeParams, SimParams};
    use armangle::ros::args::RosArgs;
    use armangle::ros::params::{load_layered, params_from_yaml, ParamSchema};

    let split = data.iter().position(|&c| c == 1).unwrap_or(0);
    let (arg_bytes, yaml_bytes) = data.split_at(split);
    let yaml = String::from_utf8_lossy(yaml_bytes.get(1..).unwrap_or(&[])).into_owned();
    let arg_text = String::from_utf8_lossy(arg_bytes).into_owned();
    let mut argv = vec!["--ros-args"];
    argv.extend(arg_text.split('\0').filter(|s| !s.is_empty()));
    let Ok(mut ra) = RosArgs::parse(argv.iter().copied()) else {
        return;
    };
    // Only our scratch file is read (a fuzzed path could name a device).
    let file = scratch("params");
    if std::fs::write(&file, yaml.as_bytes()).is_err() {
        return;
    }
    ra.params_files = vec![file.clone()];

    fn one<T: ParamSchema + std::fmt::Debug>(
        ra: &RosArgs,
        yaml: &str,
        node: &str,
        file: &std::path::Path,
    ) {
        let Ok(id) = ra.identity(node) else {
            return;
        };
        if let Ok(m) = params_from_yaml(yaml, "fuzz", &id) {
            assert!(
                m.keys().all(|k| k.as_str().is_some()),
                "non-string parameter name"
            );
            assert!(
                m.values().all(|v| !v.is_mapping()),
                "params not flattened: {m:?}"
            );
        }
        let Ok(t) = load_layered::<T>(ra, &id, node, None) else {
            return;
        };
        assert!(
            t.check().is_ok(),
            "load_layered returned a set that fails check(): {t:?}"
        );
        // Dump and reload: the same values (what `ros2 param dump` + load does).
        let mut sec = yaml_serde::Mapping::new();
        sec.insert(
            "ros__parameters".into(),
            yaml_serde::to_value(&t).expect("serialize"),
        );
        let mut top = yaml_serde::Mapping::new();
        top.insert("/**".into(), yaml_serde::Value::Mapping(sec));
        let dumped = yaml_serde::to_string(&top).expect("dump");
        let f2 = file.with_extension("dump.yaml");
        if std::fs::write(&f2, &dumped).is_err() {
            return;
        }
        let plain = RosArgs {
            params_files: vec![f2.clone()],
            ..RosArgs::default()
        };
        let back = load_layered::<T>(&plain, &id, node, None);
        let _ = std::fs::remove_file(&f2);
        match back {
            Ok(t2) => assert_eq!(
                t, t2,
                "params dump/reload changed the values; dump:\n{dumped}"
            ),
            Err(e) => panic!("params dump does not load back: {e}\n{dumped}"),
        }
    }
    one::<NodeParams>(&ra, &yaml, "armangle_node", &file);
    one::<SimParams>(&ra, &yaml, "srs_sim", &file);
    let _ = std::fs::remove_file(&file);
}

/// Configuration files: robot presets, topics, node/sim parameter structs.
/// The same text goes to every parser.
pub fn config(data: &[u8]) {
    use armangle::config::node::{NodeParams, SimParams};
    let text = String::from_utf8_lossy(data);
    if let Ok(rc) = RobotConfig::from_yaml(&text, "fuzz") {
        if let Ok(robot) = rc.validate() {
            check_robot(&robot);
        }
    }
    if let Ok(tc) = TopicsConfig::from_yaml(&text, "fuzz") {
        assert!(
            tc.validate().is_ok(),
            "from_yaml accepted what validate refuses"
        );
        let n = &tc.armangle_node;
        for t in [
            &n.target_pose,
            &n.joint_states,
            &n.diagnostics,
            &tc.srs_sim.joint_states,
        ] {
            assert!(!t.name.is_empty());
            assert!((1..=1000).contains(&t.qos.history_depth));
        }
    }
    // Node/sim parameter structs straight from YAML (as a ros__parameters body).
    if let Ok(np) = yaml_serde::from_str::<NodeParams>(&text) {
        if np.check().is_ok() && is_preset(&np.robot) {
            let s = np
                .validate()
                .expect("checked params with a preset robot validate");
            assert!(s.safety.limit_margin_rad.is_finite() && s.safety.limit_margin_rad >= 0.0);
            assert!(s.safety.cycle_period_s > 0.0 && s.safety.cycle_period_s <= 0.02);
            assert!(SweepGrid::new(s.sweep_step_rad).is_ok());
        }
    }
    if let Ok(sp) = yaml_serde::from_str::<SimParams>(&text) {
        if sp.check().is_ok() && is_preset(&sp.robot) {
            let _ = sp.validate();
        }
    }
}

fn is_preset(name: &str) -> bool {
    armangle::config::robot::BUILTIN_PRESETS
        .iter()
        .any(|(n, _)| *n == name)
}

/// A validated robot model is physically sane and the core can use it.
pub fn check_robot(robot: &RobotModel) {
    for v in [
        robot.d_bs_m,
        robot.d_se_m,
        robot.d_ew_m,
        robot.d_wf_m,
        robot.tool.length_m,
    ] {
        assert!(v.is_finite() && v >= 0.0, "link length {v} in {robot:?}");
    }
    assert!(robot.d_se_m > 0.0 && robot.d_ew_m > 0.0);
    let l = &robot.limits;
    for i in 0..7 {
        for v in [
            l.position_rad[i],
            l.velocity_rad_s[i],
            l.acceleration_rad_s2[i],
            l.jerk_rad_s3[i],
        ] {
            assert!(
                v.is_finite() && v > 0.0,
                "limit {v} of A{} in {robot:?}",
                i + 1
            );
        }
        assert!(l.position_rad[i] <= core::f64::consts::PI + 1e-12);
    }
    assert!(robot.tool.r_flange_tcp.iter().all(|v| v.is_finite()));
    // The core works on it: FK at a few configurations, then IK back.
    for k in [0.0, 0.3, -0.7] {
        let q = Joints::from_fn(|i, _| k * l.position_rad[i]);
        let s = fk(robot, &q, 0.0).expect("fk on a validated robot");
        assert!(s.params.is_finite() && s.lambda_rad.is_finite(), "fk {s:?}");
    }
    let mut ctl = Controller::new(robot, SafetyParams::default());
    let grid = SweepGrid::one_degree();
    let mut out = CycleOutput::default();
    let q0 = Joints::from_fn(|i, _| 0.3 * l.position_rad[i]);
    let target = fk(
        robot,
        &Joints::from_fn(|i, _| -0.2 * l.position_rad[i]),
        0.0,
    )
    .map(|s| s.t_base_tcp)
    .ok();
    for k in 1..=5i64 {
        let input = CycleInput {
            now_ns: k * 1_000_000,
            target: target.map(|t| TargetSample {
                t_base_tcp: t,
                received_ns: k * 1_000_000,
                seq: 1,
            }),
            joints: Some(JointSample {
                q_rad: q0,
                received_ns: k * 1_000_000,
                seq: k as u64,
            }),
        };
        ctl.step(robot, &grid, &TuningParams::default(), &input, &mut out);
        let q = out.command_rad.expect("a command after a joint state");
        assert!(
            finite7(&q),
            "non-finite command on a validated robot: {q:?}"
        );
    }
}
