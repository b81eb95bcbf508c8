//! The jerk-limited 7-DOF joint filter (a thin wrapper around rsruckig 3.x)
//! and the 1-DOF jerk-limited follower of the arm angle.
//!
//! [`JointFilter::track`]: a reference that can be reached exactly in one
//! cycle within the velocity, acceleration and jerk limits (finite
//! differences from the filter state) is passed through unchanged, so a
//! feasible reference — e.g. the elbow swing, whose λ profile is jerk-limited
//! and capped by the joint limits — is followed without lag. Otherwise
//! rsruckig's `Trackig` re-plans every cycle a time-optimal, jerk-limited
//! trajectory toward the moving target state (position, velocity,
//! acceleration), per joint without time synchronization and inside the
//! position box. [`JointFilter::brake`] tracks, at rest, the end point of
//! each joint's fastest stop (clamped into the box). Everything rsruckig needs
//! is built and warmed up in [`JointFilter::new`] with fixed-size (stack)
//! storage, `DOF = 7`, so no update allocates; rsruckig allocates only to
//! format an error message, and a failure falls back to an allocation-free
//! acceleration-limited step ([`FilterStatus::Fallback`]).

use crate::kinematics::{JointLimits, Joints};
use rsruckig::prelude::*;

/// Number of joints.
const N: usize = 7;

/// Relative amount by which the filter's velocity limits are lowered, so
/// that rounding in the sampled trajectory can never make one cycle's step
/// exceed v_max·dt.
pub const VELOCITY_ROUNDING_MARGIN: f64 = 1e-6;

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
    tracker: Trackig<N, IgnoreErrorHandler>,
    track_input: InputParameter<N>,
    target: TargetState<N>,
    output: OutputParameter<N>,
    state: JointState,
    /// |q_i| ≤ this [rad] (the box the tracker keeps the trajectory in).
    q_box_rad: [f64; N],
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
    /// jerk limits, keeping tracked trajectories inside |q_i| ≤ `q_box_rad[i]`,
    /// stepping `dt_s` [s] per update. Allocates (once).
    pub fn new(limits: &JointLimits, q_box_rad: [f64; N], dt_s: f64, q0_rad: &Joints) -> Self {
        let mut input = InputParameter::<N>::new(None);
        input.max_velocity.copy_from_slice(
            &limits
                .velocity_rad_s
                .map(|v| v * (1.0 - VELOCITY_ROUNDING_MARGIN)),
        );
        input
            .max_acceleration
            .copy_from_slice(&limits.acceleration_rad_s2);
        input.max_jerk.copy_from_slice(&limits.jerk_rad_s3);
        input.synchronization = Synchronization::None;
        // No rsruckig position limits: when its repair of a limit-violating
        // profile fails it formats the whole input (allocates) and errs. The
        // box is kept instead by clamping the target into it with a velocity
        // from which a stop inside it is possible; the controller's final
        // clamp covers the rest.
        let mut f = JointFilter {
            tracker: Trackig::new(None, dt_s),
            track_input: input,
            target: TargetState::new(None),
            output: OutputParameter::new(None),
            state: JointState {
                q_rad: *q0_rad,
                v_rad_s: Joints::zeros(),
                a_rad_s2: Joints::zeros(),
            },
            q_box_rad,
            v_max_rad_s: limits.velocity_rad_s,
            a_max_rad_s2: limits.acceleration_rad_s2,
            dt_s,
            fallbacks: 0,
        };
        // Warm up both generators once (their first update sizes internal
        // storage), then start from rest at q0.
        let q_in = Joints::from_fn(|i, _| q0_rad[i].clamp(-q_box_rad[i], q_box_rad[i]));
        f.reset(&q_in);
        f.track(&q_in, &Joints::zeros(), &Joints::zeros());
        f.brake();
        f.fallbacks = 0;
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
        self.tracker.reset();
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

    fn take_output(&mut self, st: FilterStatus) -> FilterStatus {
        let ok = self
            .output
            .new_position
            .iter()
            .chain(self.output.new_velocity.iter())
            .all(|v| v.is_finite());
        if !ok {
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

    /// One step toward the moving target: position `q_target_rad` [rad],
    /// velocity `v_target_rad_s` [rad/s] and acceleration `a_target_rad_s2`
    /// [rad/s²] (the feed-forward). The target is clamped into the reachable
    /// set and the trajectory stays inside the position box (widened to the
    /// current position if that lies outside). Non-finite target entries hold
    /// the current position, resp. are zero. No alloc.
    pub fn track(
        &mut self,
        q_target_rad: &Joints,
        v_target_rad_s: &Joints,
        a_target_rad_s2: &Joints,
    ) -> FilterStatus {
        let fin = |v: f64, d: f64| if v.is_finite() { v } else { d };
        let q_now = to_arr(&self.state.q_rad);
        let (mut hi, mut lo) = (self.q_box_rad, self.q_box_rad.map(|q| -q));
        for i in 0..N {
            hi[i] = hi[i].max(q_now[i]);
            lo[i] = lo[i].min(q_now[i]);
        }
        self.track_input.current_position.copy_from_slice(&q_now);
        self.track_input
            .current_velocity
            .copy_from_slice(&to_arr(&self.state.v_rad_s));
        self.track_input
            .current_acceleration
            .copy_from_slice(&to_arr(&self.state.a_rad_s2));
        for i in 0..N {
            let q = fin(q_target_rad[i], q_now[i]).clamp(lo[i], hi[i]);
            let (am, jm) = (
                self.track_input.max_acceleration[i],
                self.track_input.max_jerk[i],
            );
            // a target velocity from which the box can still be kept, either way
            let cap = rsruckig::brake::velocity_cap_third_order(hi[i] - q, -am, jm)
                .min(rsruckig::brake::velocity_cap_third_order(q - lo[i], am, jm));
            let cap = if cap.is_finite() { cap.max(0.0) } else { 0.0 };
            let v = fin(v_target_rad_s[i], 0.0).clamp(-cap, cap);
            self.target.position[i] = q;
            self.target.velocity[i] = v;
            self.target.acceleration[i] = if v == 0.0 {
                0.0
            } else {
                fin(a_target_rad_s2[i], 0.0)
            };
        }
        if self.pass_through() {
            return FilterStatus::Working;
        }
        let st = match self
            .tracker
            .update(&self.target, &self.track_input, &mut self.output)
        {
            Ok(RuckigResult::Working) => self.take_output(FilterStatus::Working),
            Ok(RuckigResult::Finished) => self.take_output(FilterStatus::Finished),
            _ => FilterStatus::Fallback,
        };
        if st == FilterStatus::Fallback {
            self.fallbacks += 1;
            self.tracker.reset();
            self.fallback_step(Some(q_target_rad));
        }
        st
    }

    /// If the target position can be reached exactly in one cycle within the
    /// velocity, acceleration and jerk limits (by finite differences from
    /// the current state), takes it: a feasible reference is followed without
    /// lag. Otherwise leaves the state alone and returns false.
    fn pass_through(&mut self) -> bool {
        let dt = self.dt_s;
        let mut next = self.state;
        for i in 0..N {
            let q = self.target.position[i];
            let v = (q - self.state.q_rad[i]) / dt;
            let a = (v - self.state.v_rad_s[i]) / dt;
            let j = (a - self.state.a_rad_s2[i]) / dt;
            let feasible = v.abs() <= self.track_input.max_velocity[i]
                && a.abs() <= self.track_input.max_acceleration[i]
                && j.abs() <= self.track_input.max_jerk[i];
            if !feasible {
                return false;
            }
            next.q_rad[i] = q;
            next.v_rad_s[i] = v;
            next.a_rad_s2[i] = a;
        }
        self.state = next;
        self.tracker.reset();
        true
    }

    /// One step of a time-optimal, jerk-limited stop: each joint tracks, at
    /// rest, the point where its own fastest stop would end (clamped into the
    /// position box, so a stop never crosses it). No alloc.
    pub fn brake(&mut self) -> FilterStatus {
        let mut q_stop = self.state.q_rad;
        for i in 0..N {
            let (v, a) = (self.state.v_rad_s[i], self.state.a_rad_s2[i]);
            let (am, jm) = (
                self.track_input.max_acceleration[i],
                self.track_input.max_jerk[i],
            );
            let fwd = rsruckig::brake::stop_distance_third_order(v, a, -am, jm);
            let bwd = rsruckig::brake::stop_distance_third_order(-v, -a, -am, jm);
            let d = fwd - bwd;
            if d.is_finite() {
                q_stop[i] += d;
            }
        }
        self.track(&q_stop, &Joints::zeros(), &Joints::zeros())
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

/// Jerk limit of the arm angle per unit of its acceleration limit [1/s]:
/// full λ acceleration is reached in 0.1 s.
pub const LAMBDA_JERK_PER_ACCEL: f64 = 10.0;

/// A 1-DOF jerk-limited, time-optimal follower of the arm angle λ (rsruckig,
/// position interface toward the goal at rest). Its position is re-based
/// every cycle on the caller's current λ (which may shift with the pose);
/// velocity and acceleration are its own state. Fixed-size, no alloc after
/// [`LambdaFilter::new`].
pub struct LambdaFilter {
    otg: Ruckig<1, ThrowErrorHandler>,
    input: InputParameter<1>,
    output: OutputParameter<1>,
    v_rad_s: f64,
    a_rad_s2: f64,
    dt_s: f64,
}

impl core::fmt::Debug for LambdaFilter {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("LambdaFilter")
            .field("v_rad_s", &self.v_rad_s)
            .field("a_rad_s2", &self.a_rad_s2)
            .finish_non_exhaustive()
    }
}

impl LambdaFilter {
    /// A follower at rest, stepping `dt_s` [s]. Allocates (once).
    pub fn new(dt_s: f64) -> Self {
        let mut f = LambdaFilter {
            otg: Ruckig::new(None, dt_s),
            input: InputParameter::new(None),
            output: OutputParameter::new(None),
            v_rad_s: 0.0,
            a_rad_s2: 0.0,
            dt_s,
        };
        f.input.synchronization = Synchronization::None;
        f.step(0.0, 0.1, 1.0, 1.0, 10.0);
        f.reset();
        f
    }

    /// Zero velocity and acceleration. No alloc.
    pub fn reset(&mut self) {
        self.v_rad_s = 0.0;
        self.a_rad_s2 = 0.0;
        self.otg.reset();
    }

    /// Rate [rad/s] after the last step.
    #[inline]
    pub fn rate_rad_s(&self) -> f64 {
        self.v_rad_s
    }

    /// One cycle from λ = `x_rad` toward `goal_rad` (arriving at rest) with
    /// |λ̇| ≤ `v_max`, |λ̈| ≤ `a_max`, |λ⃛| ≤ `j_max` (positive; a current rate
    /// above a lowered `v_max` is braked). Returns the new λ [rad]. Falls back
    /// to [`second_order_step`] if rsruckig fails. No alloc.
    pub fn step(&mut self, x_rad: f64, goal_rad: f64, v_max: f64, a_max: f64, j_max: f64) -> f64 {
        let pos = |v: f64, d: f64| if v.is_finite() && v > 0.0 { v } else { d };
        if !(x_rad.is_finite() && goal_rad.is_finite()) {
            self.reset();
            return x_rad;
        }
        let (vm, am, jm) = (pos(v_max, 1e-9), pos(a_max, 1e-9), pos(j_max, 1e-9));
        self.input.current_position[0] = x_rad;
        self.input.current_velocity[0] = self.v_rad_s;
        self.input.current_acceleration[0] = self.a_rad_s2;
        self.input.target_position[0] = goal_rad;
        self.input.target_velocity[0] = 0.0;
        self.input.target_acceleration[0] = 0.0;
        self.input.max_velocity[0] = vm;
        self.input.max_acceleration[0] = am;
        self.input.max_jerk[0] = jm;
        let ok = matches!(
            self.otg.update(&self.input, &mut self.output),
            Ok(RuckigResult::Working | RuckigResult::Finished)
        );
        let (x, v, a) = (
            self.output.new_position[0],
            self.output.new_velocity[0],
            self.output.new_acceleration[0],
        );
        if ok && x.is_finite() && v.is_finite() && a.is_finite() {
            self.v_rad_s = v;
            self.a_rad_s2 = a;
            x
        } else {
            self.otg.reset();
            let (x1, v1) = second_order_step(x_rad, self.v_rad_s, goal_rad, vm, am, self.dt_s);
            self.a_rad_s2 = 0.0;
            self.v_rad_s = v1;
            x1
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
        let mut f = JointFilter::new(&robot.limits, robot.limits.position_rad, 0.001, &q0);
        let target = Joints::from([0.5, -0.3, 0.2, -1.0, 0.1, 0.7, -0.4]);
        let mut prev = q0;
        for _ in 0..5000 {
            let st = f.track(&target, &Joints::zeros(), &Joints::zeros());
            assert_ne!(st, FilterStatus::Fallback);
            let q = f.state().q_rad;
            for i in 0..7 {
                assert!((q[i] - prev[i]).abs() <= robot.limits.velocity_rad_s[i] * 0.001);
            }
            prev = q;
        }
        assert!((f.state().q_rad - target).norm() < 1e-9);
        assert!(f.state().v_rad_s.norm() < 1e-9);
    }

    #[test]
    fn feasible_reference_passes_through_exactly() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut f = JointFilter::new(
            &robot.limits,
            robot.limits.position_rad,
            0.001,
            &Joints::zeros(),
        );
        // a smooth, slow reference: q = 0.1·(1 − cos t)
        for k in 1..3000 {
            let t = k as f64 * 0.001;
            let q = Joints::repeat(0.1 * (1.0 - t.cos()));
            f.track(
                &q,
                &Joints::repeat(0.1 * t.sin()),
                &Joints::repeat(0.1 * t.cos()),
            );
            assert!((f.state().q_rad - q).amax() < 1e-12, "lag at {t}");
        }
    }

    #[test]
    fn brakes_to_a_stop() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let mut f = JointFilter::new(
            &robot.limits,
            robot.limits.position_rad,
            0.001,
            &Joints::zeros(),
        );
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
        let mut f = JointFilter::new(
            &robot.limits,
            robot.limits.position_rad,
            0.001,
            &Joints::zeros(),
        );
        let t = Joints::repeat(f64::NAN);
        f.track(
            &t,
            &Joints::repeat(f64::INFINITY),
            &Joints::repeat(f64::NAN),
        );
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
