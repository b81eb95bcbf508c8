//! A pure simulated 7-DOF arm for tests and the `srs_sim` binary: follows
//! joint position commands within the velocity and acceleration limits, with
//! optional seeded measurement noise and a fixed command latency, and counts
//! every received command that violates a limit.
//!
//! No clock, no I/O: the caller advances time with [`SimArm::step`]. After
//! construction nothing allocates.

use crate::kinematics::{Joints, RobotModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Most cycles of command latency the delay line holds.
pub const MAX_LATENCY_CYCLES: usize = 64;

/// Ticks without a new command over which the sender's last velocity is
/// still fed forward (commands that arrive two or three in one tick leave
/// the ticks between them empty).
pub const REFERENCE_HOLD_TICKS: u32 = 4;

/// Tolerance \[rad\] on the hard position limits: |q_i| > q_max_i + this is a
/// violation.
pub const POSITION_TOLERANCE_RAD: f64 = 1e-9;
/// Relative tolerance on the velocity limits: |Δq_i|/period > v_max_i·(1 + this)
/// is a violation.
pub const VELOCITY_TOLERANCE_REL: f64 = 1e-6;

/// Configuration of a [`SimArm`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// Initial (home) configuration \[rad\].
    pub home_rad: Joints,
    /// Nominal command period \[s\]: command-to-command differences are divided
    /// by it for the velocity check.
    pub nominal_period_s: f64,
    /// Commands take effect this many received commands later (≤
    /// [`MAX_LATENCY_CYCLES`]; larger values are capped).
    pub latency_cycles: usize,
    /// Standard deviation of the Gaussian noise on measured positions \[rad\] (0: none).
    pub noise_std_rad: f64,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl Default for SimConfig {
    /// Home `[0, 30°, 0, −60°, 0, 60°, 0]` (non-singular, standard branch),
    /// 1 ms, no latency, no noise.
    fn default() -> Self {
        SimConfig {
            home_rad: Joints::from([
                0.0,
                30f64.to_radians(),
                0.0,
                -60f64.to_radians(),
                0.0,
                60f64.to_radians(),
                0.0,
            ]),
            nominal_period_s: 0.001,
            latency_cycles: 0,
            noise_std_rad: 0.0,
            seed: 1,
        }
    }
}

/// Counts of limit-violating commands received.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Violations {
    /// Commands with some |q_i| > q_max_i (+ [`POSITION_TOLERANCE_RAD`]).
    pub position: u64,
    /// Commands with some |q_i − q_prev_i| / period > v_max_i·(1 + [`VELOCITY_TOLERANCE_REL`])
    /// that are also that far from where the arm stands.
    pub velocity: u64,
    /// Commands containing NaN or an infinity (ignored by the arm).
    pub non_finite: u64,
}

impl Violations {
    /// Sum of all counts.
    pub fn total(&self) -> u64 {
        self.position + self.velocity + self.non_finite
    }
}

/// The simulated arm. Fixed size; no alloc after [`SimArm::new`].
#[derive(Clone, Debug)]
pub struct SimArm {
    q_max_rad: [f64; 7],
    v_max_rad_s: [f64; 7],
    a_max_rad_s2: [f64; 7],
    cfg: SimConfig,
    q_rad: Joints,
    v_rad_s: Joints,
    last_received: Option<Joints>,
    delay: [Joints; MAX_LATENCY_CYCLES + 1],
    delay_head: usize,
    delay_len: usize,
    applied: Option<Joints>,
    applied_prev: Option<Joints>,
    /// The sender's cycle count of each queued command, of the applied one
    /// and of the one applied before it.
    delay_cycles: [u64; MAX_LATENCY_CYCLES + 1],
    sent_cycles: u64,
    applied_cycle: u64,
    applied_prev_cycle: u64,
    /// The sender's velocity between its two newest applied commands
    /// \[rad/s\], and the ticks it is still fed forward.
    reference_v: Joints,
    reference_hold: u32,
    rng: ChaCha8Rng,
    violations: Violations,
    commands: u64,
    max_speed_ratio: f64,
    frozen: bool,
}

impl SimArm {
    /// An arm at rest at `cfg.home_rad` with the robot's limits.
    pub fn new(robot: &RobotModel, cfg: SimConfig) -> Self {
        let mut cfg = cfg;
        cfg.latency_cycles = cfg.latency_cycles.min(MAX_LATENCY_CYCLES);
        SimArm {
            q_max_rad: robot.limits.position_rad,
            v_max_rad_s: robot.limits.velocity_rad_s,
            a_max_rad_s2: robot.limits.acceleration_rad_s2,
            cfg,
            q_rad: cfg.home_rad,
            v_rad_s: Joints::zeros(),
            last_received: None,
            delay: [cfg.home_rad; MAX_LATENCY_CYCLES + 1],
            delay_head: 0,
            delay_len: 0,
            applied: None,
            applied_prev: None,
            delay_cycles: [0; MAX_LATENCY_CYCLES + 1],
            sent_cycles: 0,
            applied_cycle: 0,
            applied_prev_cycle: 0,
            reference_v: Joints::zeros(),
            reference_hold: 0,
            rng: ChaCha8Rng::seed_from_u64(cfg.seed),
            violations: Violations::default(),
            commands: 0,
            max_speed_ratio: 0.0,
            frozen: false,
        }
    }

    /// Freezes the arm where it is (a blocked arm, or its drives off: it
    /// stops at once and stays, whatever it is commanded) or releases it
    /// (it then tracks the newest command from rest). Commands are still
    /// received and checked meanwhile. No alloc.
    pub fn set_frozen(&mut self, frozen: bool) {
        self.frozen = frozen;
        if frozen {
            self.v_rad_s = Joints::zeros();
        }
    }

    /// Whether the arm is frozen.
    #[inline]
    pub fn frozen(&self) -> bool {
        self.frozen
    }

    /// Receives one position command \[rad\]: checks it against the limits
    /// (counting violations) and queues it behind the latency. A non-finite
    /// command is counted and ignored. No alloc.
    pub fn command(&mut self, q_cmd_rad: &Joints) {
        self.command_after(q_cmd_rad, 1)
    }

    /// As [`SimArm::command`] for a command sent `periods` (≥ 1) nominal
    /// periods after the previous one received (the sender's cycle count:
    /// commands lost in between do not make the next one look too fast).
    pub fn command_after(&mut self, q_cmd_rad: &Joints, periods: u64) {
        let periods_u = periods.max(1);
        let periods = periods_u as f64;
        self.commands += 1;
        if !q_cmd_rad.iter().all(|v| v.is_finite()) {
            self.violations.non_finite += 1;
            return;
        }
        if (0..7).any(|i| q_cmd_rad[i].abs() > self.q_max_rad[i] + POSITION_TOLERANCE_RAD) {
            self.violations.position += 1;
        }
        if let Some(prev) = self.last_received {
            // Too fast: beyond v_max from the previous command over the
            // sender's cycles, and beyond v_max over one period from where
            // the arm stands (a command back to the arm cannot move it fast).
            let (mut from_prev, mut from_arm) = (0.0f64, 0.0f64);
            for i in 0..7 {
                let v = self.v_max_rad_s[i];
                let p = self.cfg.nominal_period_s;
                from_prev = from_prev.max((q_cmd_rad[i] - prev[i]).abs() / (p * periods) / v);
                from_arm = from_arm.max((q_cmd_rad[i] - self.q_rad[i]).abs() / p / v);
            }
            let ratio = from_prev.min(from_arm);
            self.max_speed_ratio = self.max_speed_ratio.max(ratio);
            if ratio > 1.0 + VELOCITY_TOLERANCE_REL {
                self.violations.velocity += 1;
            }
        }
        self.last_received = Some(*q_cmd_rad);
        // delay line: push, and pop once more than `latency_cycles` are queued
        let cap = MAX_LATENCY_CYCLES + 1;
        let tail = (self.delay_head + self.delay_len) % cap;
        self.sent_cycles = self.sent_cycles.saturating_add(periods_u);
        if let Some(slot) = self.delay.get_mut(tail) {
            *slot = *q_cmd_rad;
        }
        if let Some(slot) = self.delay_cycles.get_mut(tail) {
            *slot = self.sent_cycles;
        }
        self.delay_len += 1;
        if self.delay_len > self.cfg.latency_cycles {
            self.applied = self.delay.get(self.delay_head).copied();
            self.applied_cycle = self.delay_cycles.get(self.delay_head).copied().unwrap_or(0);
            self.delay_head = (self.delay_head + 1) % cap;
            self.delay_len -= 1;
        }
    }

    /// Advances the arm by `dt_s` \[s\]. A command reachable within the
    /// velocity and acceleration limits is reached exactly (an ideal position
    /// controller); otherwise each joint follows the sender's velocity (over
    /// the commands' cycle counts, and for [`REFERENCE_HOLD_TICKS`] ticks
    /// without a new command) plus a correction that could still stop
    /// within the remaining error, limited in velocity and acceleration.
    /// No alloc.
    pub fn step(&mut self, dt_s: f64) {
        let Some(target) = self.applied else { return };
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        if self.frozen {
            // released, it starts from rest toward the newest command
            self.applied_prev = Some(target);
            self.applied_prev_cycle = self.applied_cycle;
            self.reference_hold = 0;
            return;
        }
        // The sender's own velocity: over the cycles between its commands
        // (several may arrive in one tick), and held for a few ticks
        // without a new one.
        let reference_v = match self.applied_prev {
            Some(p) if self.applied_cycle != self.applied_prev_cycle => {
                let cycles = self
                    .applied_cycle
                    .saturating_sub(self.applied_prev_cycle)
                    .max(1);
                self.reference_v = (target - p) / (dt_s * cycles as f64);
                self.reference_hold = REFERENCE_HOLD_TICKS;
                self.reference_v
            }
            Some(_) if self.reference_hold > 0 => {
                self.reference_hold -= 1;
                self.reference_v
            }
            _ => Joints::zeros(),
        };
        self.applied_prev_cycle = self.applied_cycle;
        for i in 0..7 {
            let (q, v) = (self.q_rad[i], self.v_rad_s[i]);
            let (vm, am) = (self.v_max_rad_s[i], self.a_max_rad_s2[i]);
            let e = target[i] - q;
            let v_exact = e / dt_s;
            let tol = 1.0 + VELOCITY_TOLERANCE_REL;
            let v_des = if v_exact.abs() <= vm * tol && (v_exact - v).abs() <= am * dt_s * tol {
                v_exact
            } else {
                let v_stop = am * ((dt_s * dt_s + 2.0 * e.abs() / am).sqrt() - dt_s);
                let v_ff = if reference_v[i].is_finite() {
                    reference_v[i].clamp(-vm, vm)
                } else {
                    0.0
                };
                v_ff + e.signum() * v_stop.min(e.abs() / dt_s)
            };
            let v_new = v_des.clamp(v - am * dt_s, v + am * dt_s).clamp(-vm, vm);
            self.q_rad[i] = q + v_new * dt_s;
            self.v_rad_s[i] = v_new;
        }
        self.applied_prev = Some(target);
    }

    /// The measured positions \[rad\]: the true ones plus seeded Gaussian noise.
    /// No alloc.
    pub fn measured(&mut self) -> Joints {
        let sd = self.cfg.noise_std_rad;
        if sd <= 0.0 {
            return self.q_rad;
        }
        let mut q = self.q_rad;
        for v in q.iter_mut() {
            // Box–Muller
            let u1: f64 = self.rng.gen_range(f64::MIN_POSITIVE..1.0);
            let u2: f64 = self.rng.gen_range(0.0..1.0);
            *v += sd * (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos();
        }
        q
    }

    /// The true positions \[rad\].
    #[inline]
    pub fn position(&self) -> Joints {
        self.q_rad
    }

    /// The true velocities \[rad/s\].
    #[inline]
    pub fn velocity(&self) -> Joints {
        self.v_rad_s
    }

    /// Violations counted so far.
    #[inline]
    pub fn violations(&self) -> Violations {
        self.violations
    }

    /// Commands received so far.
    #[inline]
    pub fn commands_received(&self) -> u64 {
        self.commands
    }

    /// Largest max_i |Δq_i|/(period·v_max_i) seen between consecutive commands.
    #[inline]
    pub fn max_speed_ratio(&self) -> f64 {
        self.max_speed_ratio
    }

    /// The configuration.
    #[inline]
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }
}

/// Sender cycles from the tagged command `last_cycle` to the tagged command
/// `cycle` (1 when either is untagged or the tag did not advance), the
/// periods a command's velocity is judged over: a lost message must not
/// make the next one look too fast.
#[inline]
pub fn command_periods(cycle: Option<u64>, last_cycle: Option<u64>) -> u64 {
    match (cycle, last_cycle) {
        (Some(c), Some(p)) if c > p => c - p,
        _ => 1,
    }
}

/// Up to this much lateness \[ns\] a [`Pacer`] catches up cycle by cycle
/// (so short hiccups, e.g. a slow publish, do not lower the rate); beyond
/// it, it re-anchors.
pub const MAX_CATCH_UP_NS: i64 = 20_000_000;

/// After a longer stall the arm is moved through the lost time in cycle
/// steps, up to this long \[s\] (enough to cross any joint's range at its
/// limits), as a real arm keeps moving while its driver process is starved.
pub const MAX_STALL_CATCH_UP_S: f64 = 10.0;

/// Absolute deadlines of a fixed-rate loop. Time comes in as arguments
/// (any monotonic clock in ns), so the pacing is testable without a clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pacer {
    period_ns: i64,
    deadline_ns: i64,
    max_stall_steps: i64,
}

impl Pacer {
    /// A loop at `rate_hz` (> 0) whose first deadline is one period after
    /// `now_ns`.
    pub fn new(rate_hz: f64, now_ns: i64) -> Self {
        let period_ns = (1e9 / rate_hz).round() as i64;
        Pacer {
            period_ns,
            deadline_ns: now_ns + period_ns,
            max_stall_steps: (MAX_STALL_CATCH_UP_S * rate_hz) as i64,
        }
    }

    /// The period \[ns\].
    #[inline]
    pub fn period_ns(&self) -> i64 {
        self.period_ns
    }

    /// The period \[s\].
    #[inline]
    pub fn period_s(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }

    /// The deadline of the next cycle \[ns\].
    #[inline]
    pub fn deadline_ns(&self) -> i64 {
        self.deadline_ns
    }

    /// Moves to the next deadline after a cycle that ended at `now_ns`.
    /// Returns how many extra steps the arm is to take: 0, unless the loop
    /// is more than [`MAX_CATCH_UP_NS`] late (stopped, starved), when it
    /// re-anchors one period after `now_ns` instead of a burst of cycles
    /// and the arm's own time runs on through the lost periods (at most
    /// [`MAX_STALL_CATCH_UP_S`]).
    pub fn advance(&mut self, now_ns: i64) -> u64 {
        self.deadline_ns += self.period_ns;
        if now_ns <= self.deadline_ns + MAX_CATCH_UP_NS {
            return 0;
        }
        let lost = (now_ns - self.deadline_ns) / self.period_ns;
        self.deadline_ns = now_ns + self.period_ns;
        lost.clamp(0, self.max_stall_steps) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_periods_count_the_sender_cycles_between_tags() {
        assert_eq!(command_periods(Some(7), Some(4)), 3);
        assert_eq!(command_periods(Some(4), Some(4)), 1);
        assert_eq!(command_periods(Some(3), Some(4)), 1);
        assert_eq!(command_periods(None, Some(4)), 1);
        assert_eq!(command_periods(Some(4), None), 1);
    }

    #[test]
    fn pacer_catches_up_short_delays_and_reanchors_after_a_stall() {
        let mut p = Pacer::new(1000.0, 0);
        assert_eq!((p.period_ns(), p.deadline_ns()), (1_000_000, 1_000_000));
        assert!((p.period_s() - 1e-3).abs() < 1e-15);
        // on time, and late by less than the catch-up window: cycle by cycle
        assert_eq!(p.advance(1_000_100), 0);
        assert_eq!(p.deadline_ns(), 2_000_000);
        assert_eq!(p.advance(2_000_000 + MAX_CATCH_UP_NS), 0);
        assert_eq!(p.deadline_ns(), 3_000_000);
        // a 100 ms stall: re-anchored, the arm stepped through the lost time
        let now = 3_000_000 + 100_000_000;
        assert_eq!(p.advance(now), 99);
        assert_eq!(p.deadline_ns(), now + 1_000_000);
        // a stall longer than the arm catches up through
        let now = p.deadline_ns() + 60_000_000_000;
        assert_eq!(p.advance(now), (MAX_STALL_CATCH_UP_S * 1000.0) as u64);
        assert_eq!(p.deadline_ns(), now + 1_000_000);
    }

    #[test]
    fn counts_violations() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut s = SimArm::new(&robot, SimConfig::default());
        let home = s.position();
        s.command(&home);
        let mut q = home;
        q[0] += robot.limits.velocity_rad_s[0] * 0.001 * 0.999;
        s.command(&q);
        assert_eq!(s.violations().total(), 0);
        q[0] += robot.limits.velocity_rad_s[0] * 0.001 * 1.01;
        s.command(&q);
        assert_eq!(s.violations().velocity, 1);
        let mut far = q;
        far[1] = 3.0;
        s.command(&far);
        assert_eq!(s.violations().position, 1);
        s.command(&Joints::repeat(f64::NAN));
        assert_eq!(s.violations().non_finite, 1);
    }

    #[test]
    fn a_frozen_arm_stands_still_and_resumes_from_rest() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut s = SimArm::new(&robot, SimConfig::default());
        let mut q = s.position();
        let dq = 0.5 * robot.limits.velocity_rad_s[0] * 0.001;
        for _ in 0..100 {
            q[0] += dq;
            s.command(&q);
            s.step(0.001);
        }
        assert!(s.velocity()[0] > 0.0);
        s.set_frozen(true);
        let held = s.position();
        for _ in 0..100 {
            q[0] += dq;
            s.command(&q);
            s.step(0.001);
        }
        assert_eq!(s.position(), held);
        assert_eq!(s.velocity(), Joints::zeros());
        assert_eq!(s.commands_received(), 200);
        s.set_frozen(false);
        s.step(0.001);
        // from rest, within the acceleration limit toward the newest command
        let a = robot.limits.acceleration_rad_s2[0];
        assert!(s.velocity()[0] > 0.0 && s.velocity()[0] <= a * 0.001 * (1.0 + 1e-9));
        // a command back to where the arm stands is not too fast, one as far elsewhere is
        s.set_frozen(true);
        s.command(&held);
        assert_eq!(s.violations().velocity, 0);
        let mut away = held;
        away[0] -= held[0] - q[0];
        s.command(&away);
        assert_eq!(s.violations().velocity, 1);
    }

    #[test]
    fn commands_three_to_a_tick_are_followed_along_their_line() {
        // Commands on a straight joint line at up to 0.8 of the slowest
        // joint's speed, arriving three in one tick every third tick: the
        // arm follows the sender's velocity and stays near the line.
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut s = SimArm::new(&robot, SimConfig::default());
        let q0 = s.position();
        let dir = Joints::from_column_slice(&[1.0, -0.6, 0.9, 0.4, -1.0, 0.7, 1.0]);
        let v_line = (0..7)
            .map(|i| robot.limits.velocity_rad_s[i] / dir[i].abs())
            .fold(f64::INFINITY, f64::min);
        let s_of = |t: f64| 0.4 * v_line * (t - (t / 0.4).sin() * 0.4).max(0.0);
        let mut worst_off = 0.0f64;
        for k in 0..1000u32 {
            let t = f64::from(k) * 1e-3;
            if k % 3 == 2 {
                for j in (0..3).rev() {
                    s.command(&(q0 + dir * s_of(t - f64::from(j) * 1e-3)));
                }
            }
            s.step(0.001);
            let dq = s.position() - q0;
            let along = dq.dot(&dir) / dir.norm_squared();
            worst_off = worst_off.max((dq - dir * along).norm());
        }
        assert!(
            worst_off < 1e-4,
            "off the commands' line by {worst_off} rad"
        );
        assert_eq!(s.violations().total(), 0);
    }

    #[test]
    fn lost_commands_do_not_count_as_fast_ones() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut s = SimArm::new(&robot, SimConfig::default());
        let mut q = s.position();
        s.command_after(&q, 1);
        // two cycles' worth of motion, sent two cycles later (one lost)
        q[2] += robot.limits.velocity_rad_s[2] * 0.001 * 1.9;
        s.command_after(&q, 2);
        assert_eq!(s.violations().total(), 0);
        // the same step within one cycle is too fast
        q[2] += robot.limits.velocity_rad_s[2] * 0.001 * 1.9;
        s.command_after(&q, 1);
        assert_eq!(s.violations().velocity, 1);
    }

    #[test]
    fn tracks_with_latency() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let cfg = SimConfig {
            latency_cycles: 5,
            ..SimConfig::default()
        };
        let mut s = SimArm::new(&robot, cfg);
        let mut target = s.position();
        target[2] = 0.3;
        for k in 0..5 {
            s.command(&target);
            s.step(0.001);
            assert_eq!(s.position(), cfg.home_rad, "moved before latency at {k}");
        }
        for _ in 0..3000 {
            s.command(&target);
            s.step(0.001);
        }
        assert!((s.position() - target).norm() < 1e-9);
        assert!(s.velocity().norm() < 1e-9);
    }

    #[test]
    fn noise_is_seeded() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let cfg = SimConfig {
            noise_std_rad: 1e-3,
            ..SimConfig::default()
        };
        let mut a = SimArm::new(&robot, cfg);
        let mut b = SimArm::new(&robot, cfg);
        assert_eq!(a.measured(), b.measured());
        assert_ne!(a.measured(), a.position());
    }
}
