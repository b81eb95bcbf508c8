//! The jerk-limited 7-DOF joint filter: a thin wrapper around rsruckig 3.x
//! (time-optimal, jerk-limited state-to-state trajectories, re-planned every
//! cycle from the filter's own state).
//!
//! Everything rsruckig needs is built in [`JointFilter::new`] with fixed-size
//! (stack) storage, `DOF = 7`. rsruckig's `update` allocates only when it
//! formats an error message; the inputs are therefore sanitized here
//! (finite, target velocity strictly inside the limits, target acceleration
//! zero) so that its validation never fails, and a calculator failure (rare
//! numerical corner) falls back to an allocation-free acceleration-limited
//! step ([`FilterStatus::Fallback`]).

use crate::kinematics::{JointLimits, Joints};
use rsruckig::prelude::*;

/// Number of joints.
const N: usize = 7;

/// Fraction of the velocity limit that a target velocity may use: rsruckig
/// rejects target velocities beyond the limit, and a target at exactly the
/// limit leaves no room to correct position errors.
pub const TARGET_VELOCITY_FRACTION: f64 = 0.9;

/// How one filter update went. `Copy`, no payload.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FilterStatus {
    /// The trajectory is still moving toward its target.
    Working,
    /// The target state is reached.
    Finished,
    /// rsruckig failed; an acceleration-limited step was taken instead.
    Fallback,
}

/// The filter's kinematic state, per joint: position [rad], velocity [rad/s],
/// acceleration [rad/s²].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState {
    /// Position [rad].
    pub q_rad: Joints,
    /// Velocity [rad/s].
    pub v_rad_s: Joints,
    /// Acceleration [rad/s²].
    pub a_rad_s2: Joints,
}

/// A jerk-limited 7-DOF filter stepping once per control cycle.
///
/// Fixed-size; [`JointFilter::track`] and [`JointFilter::brake`] make no heap
/// allocation (verified by `tests/alloc_free.rs`), take no locks and read no
/// clock that affects the result (rsruckig's `std` build times itself with
/// `Instant::now`, informational only).
pub struct JointFilter {
    otg: Ruckig<N, ThrowErrorHandler>,
    input: InputParameter<N>,
    output: OutputParameter<N>,
    state: JointState,
    v_max_rad_s: [f64; N],
    a_max_rad_s2: [f64; N],
    dt_s: f64,
    fallbacks: u64,
}

impl core::fmt::Debug for JointFilter {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("JointFilter")
            .field("state", &self.state)
            .field("dt_s", &self.dt_s)
            .finish_non_exhaustive()
    }
}

fn to_arr(j: &Joints) -> [f64; N] {
    core::array::from_fn(|i| j[i])
}

impl JointFilter {
    /// A filter at rest at `q0_rad` with the robot's velocity, acceleration and
    /// jerk limits, stepping `dt_s` [s] per update. Allocates (once).
    pub fn new(limits: &JointLimits, dt_s: f64, q0_rad: &Joints) -> Self {
        let mut input = InputParameter::<N>::new(None);
        let output = OutputParameter::<N>::new(None);
        input.max_velocity.copy_from_slice(&limits.velocity_rad_s);
        input
            .max_acceleration
            .copy_from_slice(&limits.acceleration_rad_s2);
        input.max_jerk.copy_from_slice(&limits.jerk_rad_s3);
        input.synchronization = Synchronization::Time;
        let mut f = JointFilter {
            otg: Ruckig::<N, ThrowErrorHandler>::new(None, dt_s),
            input,
            output,
            state: JointState {
                q_rad: *q0_rad,
                v_rad_s: Joints::zeros(),
                a_rad_s2: Joints::zeros(),
            },
            v_max_rad_s: limits.velocity_rad_s,
            a_max_rad_s2: limits.acceleration_rad_s2,
            dt_s,
            fallbacks: 0,
        };
        f.reset(q0_rad);
        f
    }

    /// Puts the filter at rest at `q_rad` (zero velocity and acceleration).
    /// No alloc.
    pub fn reset(&mut self, q_rad: &Joints) {
        self.set_state(&JointState {
            q_rad: *q_rad,
            v_rad_s: Joints::zeros(),
            a_rad_s2: Joints::zeros(),
        });
    }

    /// Overwrites the filter state (e.g. after a safety clamp changed the
    /// command); the next update re-plans from it. Non-finite entries are
    /// replaced by the previous position resp. zero. No alloc.
    pub fn set_state(&mut self, s: &JointState) {
        for i in 0..N {
            let q = if s.q_rad[i].is_finite() {
                s.q_rad[i]
            } else {
                self.state.q_rad[i]
            };
            self.state.q_rad[i] = if q.is_finite() { q } else { 0.0 };
            self.state.v_rad_s[i] = if s.v_rad_s[i].is_finite() {
                s.v_rad_s[i]
            } else {
                0.0
            };
            self.state.a_rad_s2[i] = if s.a_rad_s2[i].is_finite() {
                s.a_rad_s2[i]
            } else {
                0.0
            };
        }
    }

    /// The current state (after the last update).
    #[inline]
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// How often rsruckig failed and the fallback step was used.
    #[inline]
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    fn load_current(&mut self) {
        self.input
            .current_position
            .copy_from_slice(&to_arr(&self.state.q_rad));
        self.input
            .current_velocity
            .copy_from_slice(&to_arr(&self.state.v_rad_s));
        self.input
            .current_acceleration
            .copy_from_slice(&to_arr(&self.state.a_rad_s2));
    }

    fn run(&mut self) -> FilterStatus {
        match self.otg.update(&self.input, &mut self.output) {
            Ok(RuckigResult::Working) => self.take_output(FilterStatus::Working),
            Ok(RuckigResult::Finished) => self.take_output(FilterStatus::Finished),
            _ => {
                self.fallbacks += 1;
                self.otg.reset();
                FilterStatus::Fallback
            }
        }
    }

    fn take_output(&mut self, st: FilterStatus) -> FilterStatus {
        let ok = self
            .output
            .new_position
            .iter()
            .chain(self.output.new_velocity.iter())
            .all(|v| v.is_finite());
        if !ok {
            self.fallbacks += 1;
            self.otg.reset();
            return FilterStatus::Fallback;
        }
        for (i, ((p, v), a)) in self
            .output
            .new_position
            .iter()
            .zip(self.output.new_velocity.iter())
            .zip(self.output.new_acceleration.iter())
            .enumerate()
            .take(N)
        {
            self.state.q_rad[i] = *p;
            self.state.v_rad_s[i] = *v;
            self.state.a_rad_s2[i] = if a.is_finite() { *a } else { 0.0 };
        }
        st
    }

    /// One step toward the target position `q_target_rad` [rad], arriving with
    /// velocity `v_target_rad_s` [rad/s] (the feed-forward). Non-finite target
    /// entries hold the current position; target velocities are clamped to
    /// ±[`TARGET_VELOCITY_FRACTION`]·v_max. No alloc.
    pub fn track(&mut self, q_target_rad: &Joints, v_target_rad_s: &Joints) -> FilterStatus {
        self.input.control_interface = ControlInterface::Position;
        self.load_current();
        for i in 0..N {
            let q = if q_target_rad[i].is_finite() {
                q_target_rad[i]
            } else {
                self.state.q_rad[i]
            };
            let vlim = TARGET_VELOCITY_FRACTION * self.v_max_rad_s[i];
            let v = if v_target_rad_s[i].is_finite() {
                v_target_rad_s[i].clamp(-vlim, vlim)
            } else {
                0.0
            };
            self.input.target_position[i] = q;
            self.input.target_velocity[i] = v;
            self.input.target_acceleration[i] = 0.0;
        }
        let st = self.run();
        if st == FilterStatus::Fallback {
            self.fallback_step(Some(q_target_rad));
        }
        st
    }

    /// One step of a time-optimal, jerk-limited stop (target velocity and
    /// acceleration zero, position free). No alloc.
    pub fn brake(&mut self) -> FilterStatus {
        self.input.control_interface = ControlInterface::Velocity;
        self.load_current();
        // target_position is ignored by the velocity interface; leaving it
        // unchanged lets rsruckig skip re-planning while the stop proceeds.
        for i in 0..N {
            self.input.target_velocity[i] = 0.0;
            self.input.target_acceleration[i] = 0.0;
        }
        let st = self.run();
        if st == FilterStatus::Fallback {
            self.fallback_step(None);
        }
        st
    }

    /// Acceleration-limited (not jerk-limited) step toward `target` or, with
    /// `None`, to a stop. Used only when rsruckig fails.
    fn fallback_step(&mut self, target: Option<&Joints>) {
        let dt = self.dt_s;
        for i in 0..N {
            let (q, v) = (self.state.q_rad[i], self.state.v_rad_s[i]);
            let (vm, am) = (self.v_max_rad_s[i], self.a_max_rad_s2[i]);
            let v_des = match target.map(|t| t[i]).filter(|t| t.is_finite()) {
                Some(t) => {
                    let e = t - q;
                    // fastest speed from which a stop within |e| is still possible
                    let v_stop = am * ((dt * dt + 2.0 * e.abs() / am).sqrt() - dt);
                    e.signum() * v_stop.min(vm).min(e.abs() / dt)
                }
                None => 0.0,
            };
            let v_new = v_des.clamp(v - am * dt, v + am * dt).clamp(-vm, vm);
            self.state.q_rad[i] = q + v_new * dt;
            self.state.a_rad_s2[i] = (v_new - v) / dt;
            self.state.v_rad_s[i] = v_new;
        }
    }
}

/// One cycle of a time-optimal second-order (rate- and acceleration-limited)
/// follower of a scalar: from position `x` with rate `v`, toward `goal`,
/// with |rate| ≤ `v_max` and |rate change| ≤ `a_max`·`dt_s`. Arrives exactly
/// (no chatter) and decelerates at `a_max` when `v_max` drops below the
/// current rate. Returns the new (position, rate). Used for the arm angle λ
/// [rad, rad/s]. Non-finite inputs stop the motion. Pure, no alloc.
pub fn second_order_step(
    x: f64,
    v: f64,
    goal: f64,
    v_max: f64,
    a_max: f64,
    dt_s: f64,
) -> (f64, f64) {
    if !(x.is_finite()
        && goal.is_finite()
        && v_max.is_finite()
        && a_max.is_finite()
        && dt_s.is_finite())
        || dt_s <= 0.0
    {
        return (x, 0.0);
    }
    let v = if v.is_finite() { v } else { 0.0 };
    let (vm, am) = (v_max.max(0.0), a_max.max(1e-12));
    let e = goal - x;
    // fastest rate from which a stop within |e| is still possible in discrete steps:
    // v·dt + v²/(2a) = |e|
    let v_stop = am * ((dt_s * dt_s + 2.0 * e.abs() / am).sqrt() - dt_s);
    let v_des = e.signum() * v_stop.min(vm).min(e.abs() / dt_s);
    let v_new = v_des.clamp(v - am * dt_s, v + am * dt_s);
    (x + v_new * dt_s, v_new)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::RobotModel;

    #[test]
    fn reaches_target_within_limits() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let q0 = Joints::zeros();
        let mut f = JointFilter::new(&robot.limits, 0.001, &q0);
        let target = Joints::from([0.5, -0.3, 0.2, -1.0, 0.1, 0.7, -0.4]);
        let mut prev = q0;
        let mut finished = false;
        for _ in 0..5000 {
            let st = f.track(&target, &Joints::zeros());
            assert_ne!(st, FilterStatus::Fallback);
            let q = f.state().q_rad;
            for i in 0..7 {
                assert!(
                    (q[i] - prev[i]).abs() <= robot.limits.velocity_rad_s[i] * 0.001 * (1.0 + 1e-9)
                );
            }
            prev = q;
            if st == FilterStatus::Finished {
                finished = true;
                break;
            }
        }
        assert!(finished);
        assert!((f.state().q_rad - target).norm() < 1e-9);
    }

    #[test]
    fn brakes_to_a_stop() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut f = JointFilter::new(&robot.limits, 0.001, &Joints::zeros());
        let mut s = *f.state();
        s.v_rad_s = Joints::repeat(0.5);
        f.set_state(&s);
        for _ in 0..2000 {
            assert_ne!(f.brake(), FilterStatus::Fallback);
        }
        assert!(f.state().v_rad_s.norm() < 1e-9);
    }

    #[test]
    fn non_finite_target_holds() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut f = JointFilter::new(&robot.limits, 0.001, &Joints::zeros());
        let t = Joints::repeat(f64::NAN);
        f.track(&t, &Joints::repeat(f64::INFINITY));
        assert!(f.state().q_rad.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn second_order_reaches_goal_within_limits() {
        let (vm, am, dt) = (0.8, 1.5, 0.001);
        let (mut x, mut v) = (0.0, 0.0);
        let mut t_arrive = None;
        for k in 0..10_000 {
            let (x1, v1) = second_order_step(x, v, 1.0, vm, am, dt);
            assert!(v1.abs() <= vm + 1e-12);
            assert!((v1 - v).abs() <= am * dt + 1e-12);
            assert!(x1 <= 1.0 + 1e-12, "overshoot");
            x = x1;
            v = v1;
            if t_arrive.is_none() && x == 1.0 && v == 0.0 {
                t_arrive = Some(k as f64 * dt);
            }
        }
        // time-optimal: 1/vm + vm/am = 1.25 + 0.533 s
        let t = t_arrive.expect("arrives exactly");
        assert!((t - (1.0 / vm + vm / am)).abs() < 0.01, "t = {t}");
    }

    #[test]
    fn second_order_decelerates_when_rate_cap_drops() {
        let (x, v) = second_order_step(0.0, 1.0, 10.0, 0.1, 2.0, 0.001);
        assert!((v - 0.998).abs() < 1e-12);
        assert!(x > 0.0);
    }
}
