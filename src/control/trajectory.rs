//! The jerk-limited 7-DOF joint filter (a thin wrapper around rsruckig 3.x)
//! and the 1-DOF jerk-limited follower of the arm angle.
//!
//! [`JointFilter::track`]: a reference that can be reached exactly in one
//! cycle within the velocity, acceleration and jerk limits, with the
//! command then moving as the reference does (backward differences of both),
//! is passed through unchanged, so a feasible reference (e.g. the elbow
//! swing, whose λ profile is jerk-limited and capped by the joint limits) is
//! followed without lag. Otherwise rsruckig's `Trackig` re-plans a
//! time-optimal, jerk-limited trajectory every cycle, per joint without time
//! synchronization: for a smooth reference well inside the limits, in the
//! frame that moves with it, where it is a fixed state that is reached in
//! finite time, after which the pass-through takes over again (measured on
//! `cargo bench --bench controller`: rsruckig runs in about 10 % of the
//! cycles); else toward the reference state in the fixed frame, inside the
//! position box. [`JointFilter::brake`] tracks, at rest, the end point of
//! each joint's fastest stop (clamped into the box). Everything rsruckig needs
//! is built and warmed up in [`JointFilter::new`] with fixed-size (stack)
//! storage, `DOF = 7`, so no update allocates; rsruckig allocates only to
//! format an error message, and a failure falls back to an allocation-free
//! acceleration-limited step ([`FilterStatus::Fallback`]).

use crate::kinematics::{JointLimits, Joints};
use rsruckig::prelude::*;

/// Share of the jerk limit that the hand-over from rsruckig to the
/// pass-through may cost: the command's velocity and acceleration must match
/// the reference's to within this share of one cycle's jerk-limited change.
pub const PASS_THROUGH_JERK_SHARE: f64 = 0.05;

/// A joint is planned in the reference's moving frame only while the
/// reference's speed and acceleration stay within this share of the limits.
pub const FRAME_LIMIT_SHARE: f64 = 0.95;

/// A joint is planned in the reference's moving frame only while the
/// reference's jerk (third difference of its positions) stays within this
/// share of the jerk limit.
pub const FRAME_JERK_SHARE: f64 = 0.25;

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

/// A joint's planning frame for one update of [`JointFilter`]: the
/// reference extrapolated over the cycle, the joint's state relative to it at
/// the cycle's start, and the limits shifted into it.
#[derive(Clone, Copy, Debug)]
struct Frame {
    /// Frame position \[rad\] at the cycle's start and end.
    q_then_rad: f64,
    q_now_rad: f64,
    /// Frame velocity \[rad/s\] and acceleration [rad/s²] at the cycle's end.
    v_rad_s: f64,
    a_rad_s2: f64,
    /// The joint's velocity and acceleration relative to the frame at the
    /// cycle's start.
    v_rel_rad_s: f64,
    a_rel_rad_s2: f64,
    /// The shifted limits.
    v_lo_rad_s: f64,
    v_hi_rad_s: f64,
    a_lo_rad_s2: f64,
    a_hi_rad_s2: f64,
    j_max_rad_s3: f64,
    /// The relative state is inside the shifted limits, and safe in them.
    usable: bool,
}

/// The filter's kinematic state, per joint: position \[rad\], velocity \[rad/s\],
/// acceleration [rad/s²].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointState {
    /// Position \[rad\].
    pub q_rad: Joints,
    /// Velocity \[rad/s\].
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
    /// The reference state to reach (position, velocity, acceleration).
    target: TargetState<N>,
    /// The reference in the planning frame (see `track_step`).
    rel_target: TargetState<N>,
    /// Position \[rad\] of the planning frame at the end of the current update
    /// (the reference, or 0 for a joint planned in the fixed frame).
    q_frame_rad: [f64; N],
    /// Velocity \[rad/s\] of that frame in the current update.
    v_frame_rad_s: [f64; N],
    /// Acceleration [rad/s²] of that frame in the current update.
    a_frame_rad_s2: [f64; N],
    /// The filter's velocity limits \[rad/s\] (before the frame shifts them).
    v_lim_rad_s: [f64; N],
    /// Its acceleration limits [rad/s²] (likewise).
    a_lim_rad_s2: [f64; N],
    /// Its jerk limits [rad/s³] (likewise).
    j_lim_rad_s3: [f64; N],
    /// Longest stop \[rad\] from any state within the limits (full speed and
    /// acceleration): farther from the box edges a stop always fits.
    stop_far_rad: [f64; N],
    /// The reference position \[rad\] of the last update (NaN: none).
    ref_q_prev_rad: [f64; N],
    /// Its backward-difference velocity \[rad/s\] (NaN: none).
    ref_v_prev_rad_s: [f64; N],
    /// Its backward-difference acceleration [rad/s²] (NaN: none).
    ref_a_prev_rad_s2: [f64; N],
    output: OutputParameter<N>,
    state: JointState,
    /// Backward differences of the output positions [rad/s, rad/s²]: the
    /// velocity and acceleration the command stream itself shows (rsruckig's
    /// state is the analytic one, which differs by O(a·dt)).
    fd_v_rad_s: Joints,
    fd_a_rad_s2: Joints,
    /// |q_i| ≤ this \[rad\] (the box the tracker keeps the trajectory in).
    q_box_rad: [f64; N],
    v_max_rad_s: [f64; N],
    a_max_rad_s2: [f64; N],
    dt_s: f64,
    fallbacks: u64,
    replans: u64,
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
    /// stepping `dt_s` \[s\] per update. Allocates (once).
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
        let v_lim_rad_s: [f64; N] = core::array::from_fn(|i| input.max_velocity[i]);
        // asymmetric velocity limits, set per update (sized once, here)
        input.min_velocity = Some(DataArrayOrVec::new(None, 0.0));
        input.min_acceleration = Some(DataArrayOrVec::new(None, 0.0));
        for i in 0..N {
            if let Some(m) = input.min_velocity.as_mut() {
                m[i] = -v_lim_rad_s[i];
            }
            if let Some(m) = input.min_acceleration.as_mut() {
                m[i] = -limits.acceleration_rad_s2[i];
            }
        }
        // No rsruckig position limits: when its repair of a limit-violating
        // profile fails it formats the whole input (allocates) and errs. The
        // box is kept instead by clamping the target into it with a velocity
        // from which a stop inside it is possible; the controller's final
        // clamp covers the rest.
        let mut f = JointFilter {
            tracker: Trackig::new(None, dt_s),
            track_input: input,
            target: TargetState::new(None),
            rel_target: TargetState::new(None),
            q_frame_rad: [0.0; N],
            v_frame_rad_s: [0.0; N],
            a_frame_rad_s2: [0.0; N],
            v_lim_rad_s,
            a_lim_rad_s2: limits.acceleration_rad_s2,
            j_lim_rad_s3: limits.jerk_rad_s3,
            stop_far_rad: core::array::from_fn(|i| {
                let (v, a, j) = (
                    v_lim_rad_s[i],
                    limits.acceleration_rad_s2[i],
                    limits.jerk_rad_s3[i],
                );
                rsruckig::brake::stop_distance_third_order(v, a, -a, j)
            }),
            ref_q_prev_rad: [f64::NAN; N],
            ref_v_prev_rad_s: [f64::NAN; N],
            ref_a_prev_rad_s2: [f64::NAN; N],
            output: OutputParameter::new(None),
            state: JointState {
                q_rad: *q0_rad,
                v_rad_s: Joints::zeros(),
                a_rad_s2: Joints::zeros(),
            },
            fd_v_rad_s: Joints::zeros(),
            fd_a_rad_s2: Joints::zeros(),
            q_box_rad,
            v_max_rad_s: limits.velocity_rad_s,
            a_max_rad_s2: limits.acceleration_rad_s2,
            dt_s,
            fallbacks: 0,
            replans: 0,
        };
        // Warm up both generators once (their first update sizes internal
        // storage), then start from rest at q0.
        let q_in = Joints::from_fn(|i, _| q0_rad[i].clamp(-q_box_rad[i], q_box_rad[i]));
        f.reset(&q_in);
        f.track(&q_in, &Joints::zeros(), &Joints::zeros());
        f.brake();
        f.fallbacks = 0;
        f.replans = 0;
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
        self.fd_v_rad_s = self.state.v_rad_s;
        self.fd_a_rad_s2 = self.state.a_rad_s2;
        // as if the reference had led here, so a reference continuing
        // smoothly from this state passes through at once
        self.ref_q_prev_rad = to_arr(&self.state.q_rad);
        self.ref_v_prev_rad_s = to_arr(&self.state.v_rad_s);
        self.ref_a_prev_rad_s2 = to_arr(&self.state.a_rad_s2);
    }

    /// The current state (after the last update).
    #[inline]
    pub fn state(&self) -> &JointState {
        &self.state
    }

    /// How many updates ran rsruckig (the others passed the reference
    /// through).
    #[inline]
    pub fn replans(&self) -> u64 {
        self.replans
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
            // back from the moving frame: it is at the reference now
            self.state.q_rad[i] = self.q_frame_rad[i] + *p;
            self.state.v_rad_s[i] = self.v_frame_rad_s[i] + *v;
            self.state.a_rad_s2[i] = self.a_frame_rad_s2[i] + if a.is_finite() { *a } else { 0.0 };
        }
        st
    }

    /// One step toward the moving target: position `q_target_rad` \[rad\],
    /// velocity `v_target_rad_s` \[rad/s\] and acceleration `a_target_rad_s2`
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
        let q_before = self.state.q_rad;
        let st = self.track_step(q_target_rad, v_target_rad_s, a_target_rad_s2);
        let v = (self.state.q_rad - q_before) / self.dt_s;
        self.fd_a_rad_s2 = (v - self.fd_v_rad_s) / self.dt_s;
        self.fd_v_rad_s = v;
        st
    }

    fn track_step(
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
        for i in 0..N {
            self.target.position[i] = fin(q_target_rad[i], q_now[i]).clamp(lo[i], hi[i]);
        }
        // The reference's own backward differences, for the pass-through.
        let dt = self.dt_s;
        let mut ref_v = [0.0; N];
        let mut ref_a = [0.0; N];
        let mut ref_j = [0.0; N];
        for i in 0..N {
            ref_v[i] = (self.target.position[i] - self.ref_q_prev_rad[i]) / dt;
            ref_a[i] = (ref_v[i] - self.ref_v_prev_rad_s[i]) / dt;
            ref_j[i] = (ref_a[i] - self.ref_a_prev_rad_s2[i]) / dt;
            self.ref_a_prev_rad_s2[i] = ref_a[i];
            self.ref_q_prev_rad[i] = self.target.position[i];
            self.ref_v_prev_rad_s[i] = ref_v[i];
        }
        // The pass-through needs only the positions; the velocity caps below
        // (two cube roots per joint) only when rsruckig runs.
        if self.pass_through(&ref_v, &ref_a, &hi, &lo) {
            return FilterStatus::Working;
        }
        self.replans += 1;
        for i in 0..N {
            let q = self.target.position[i];
            let (am, jm) = (self.a_lim_rad_s2[i], self.j_lim_rad_s3[i]);
            // a target velocity from which the box can still be kept, either way
            let cap = rsruckig::brake::velocity_cap_third_order(hi[i] - q, -am, jm)
                .min(rsruckig::brake::velocity_cap_third_order(q - lo[i], am, jm));
            let cap = if cap.is_finite() { cap.max(0.0) } else { 0.0 };
            let v = fin(v_target_rad_s[i], 0.0).clamp(-cap, cap);
            self.target.velocity[i] = v;
            self.target.acceleration[i] = if v == 0.0 {
                0.0
            } else {
                fin(a_target_rad_s2[i], 0.0)
            };
        }
        // Per joint, plan in the frame that moves with the reference,
        // extrapolated from its backward differences by its velocity,
        // acceleration and jerk: there the reference is the fixed state 0,
        // which rsruckig reaches in finite time and then keeps, after which
        // the pass-through takes over. Planned toward the moving reference
        // itself, the gap closes only asymptotically (16 mrad at 1 rad/s
        // still 11 mrad after 0.5 s, measured), and the filter would never
        // hand back. In the frame the limits shift by the frame's own
        // velocity, acceleration and jerk, less what these change by within
        // one cycle, so the cycle's step keeps every limit. The frame's plan
        // beyond this cycle assumes the reference keeps accelerating, so its
        // end state may be unsafe in absolute terms (unable to stop
        // accelerating before the speed limit). Such a joint, and one whose
        // frame is unusable (see `frame`), is planned toward the reference
        // state in the fixed frame, as rsruckig's tracking does, which keeps
        // a safe state safe.
        let frames: [Frame; N] =
            core::array::from_fn(|i| self.frame(i, ref_v[i], ref_a[i], ref_j[i]));
        let mut moving: [bool; N] = core::array::from_fn(|i| frames[i].usable);
        let start = self.state;
        let mut st = self.plan(&frames, &moving, &q_now);
        if st == FilterStatus::Fallback && moving.iter().any(|&m| m) {
            // a shifted band rsruckig found no profile in: plan as it tracks
            moving = [false; N];
            self.state = start;
            st = self.plan(&frames, &moving, &q_now);
        }
        if st != FilterStatus::Fallback {
            let mut again = false;
            for (i, m) in moving.iter_mut().enumerate() {
                if *m && !self.state_is_safe(i) {
                    *m = false;
                    again = true;
                }
            }
            if again {
                self.state = start;
                st = self.plan(&frames, &moving, &q_now);
            }
        }
        if st == FilterStatus::Fallback {
            self.fallbacks += 1;
            self.tracker.reset();
            self.fallback_step(Some(q_target_rad));
        }
        st
    }

    /// The moving frame of joint `i` for this update (see `track_step`),
    /// from the reference state in `target`. Updates the reference
    /// acceleration history. No alloc.
    fn frame(&self, i: usize, v_bd_rad_s: f64, a_bd_rad_s2: f64, j_bd_rad_s3: f64) -> Frame {
        let dt = self.dt_s;
        let (vl, al, jl) = (
            self.v_lim_rad_s[i],
            self.a_lim_rad_s2[i],
            self.j_lim_rad_s3[i],
        );
        // NaN (no history) counts as not smooth
        let smooth = j_bd_rad_s3.abs() <= FRAME_JERK_SHARE * jl;
        let jr = if smooth { j_bd_rad_s3 } else { 0.0 };
        // The reference's state now, from its backward differences (for a
        // cubic v_bd = v − a·dt/2 + j·dt²/6 and a_bd = a − j·dt).
        let a_now = a_bd_rad_s2 + jr * dt;
        let v_now = v_bd_rad_s + 0.5 * a_bd_rad_s2 * dt + jr * dt * dt / 3.0;
        // strictly inside the limits, so that 0 stays inside the shifted ones
        // (`max(0.0)` also maps a NaN bound to 0: `clamp` panics on NaN
        // bounds, found by fuzzing with overflowing differences)
        let slack_a = jr.abs() * dt;
        let a_cap = (0.999 * al - slack_a).max(0.0);
        let ar = a_now.clamp(-a_cap, a_cap);
        let slack_v = ar.abs() * dt + 0.5 * jr.abs() * dt * dt;
        let v_cap = (0.999 * vl - slack_v).max(0.0);
        let vr = v_now.clamp(-v_cap, v_cap);
        // the frame one cycle ago (τ = −dt)
        let q_then =
            self.target.position[i] - vr * dt + 0.5 * ar * dt * dt - jr * dt * dt * dt / 6.0;
        let v_rel = self.state.v_rad_s[i] - (vr - ar * dt + 0.5 * jr * dt * dt);
        let a_rel = self.state.a_rad_s2[i] - (ar - jr * dt);
        let j_max = jl - jr.abs();
        let (v_lo, v_hi) = (-vl - vr + slack_v, vl - vr - slack_v);
        let (a_lo, a_hi) = (-al - ar + slack_a, al - ar - slack_a);
        // inside the shifted limits, and able to stop accelerating (at the
        // frame's jerk limit) before leaving the velocity band
        let v_end = v_rel + a_rel * a_rel.abs() / (2.0 * j_max);
        // Away from the box edges only: the frame's plan does not see the
        // box, which the fixed frame's target caps keep.
        let q = self.state.q_rad[i];
        let clear = self.q_box_rad[i] - q.abs() >= self.stop_far_rad[i];
        // And only for a feasible reference, well inside the limits (a jump
        // is not one): with the frame itself near a limit the shifted band
        // collapses, where rsruckig finds no profile. And only for a smooth
        // one: a frame extrapolated from a noisy reference (1e-7 of target
        // noise reads as hundreds of rad/s³) makes each plan chase the noise
        // at full jerk (measured: 0.36 mrad of command motion instead of
        // 9 µrad), where the fixed frame filters it.
        let feasible = smooth
            && ar == a_now
            && vr == v_now
            && ar.abs() <= FRAME_LIMIT_SHARE * al
            && vr.abs() <= FRAME_LIMIT_SHARE * vl
            && jr.abs() < 0.5 * jl;
        let usable = clear
            && feasible
            && (v_lo..=v_hi).contains(&v_rel)
            && (v_lo..=v_hi).contains(&v_end)
            && (a_lo..=a_hi).contains(&a_rel);
        Frame {
            q_then_rad: q_then,
            q_now_rad: self.target.position[i],
            v_rad_s: vr,
            a_rad_s2: ar,
            v_rel_rad_s: v_rel,
            a_rel_rad_s2: a_rel,
            v_lo_rad_s: v_lo,
            v_hi_rad_s: v_hi,
            a_lo_rad_s2: a_lo,
            a_hi_rad_s2: a_hi,
            j_max_rad_s3: j_max,
            usable,
        }
    }

    /// One rsruckig update, joint `i` planned in its moving frame where
    /// `moving[i]`, else in the fixed frame; writes the new state. No alloc.
    fn plan(&mut self, frames: &[Frame; N], moving: &[bool; N], q_now: &[f64; N]) -> FilterStatus {
        for i in 0..N {
            let f = &frames[i];
            let (v_lo, a_lo);
            if moving[i] {
                self.q_frame_rad[i] = f.q_now_rad;
                self.v_frame_rad_s[i] = f.v_rad_s;
                self.a_frame_rad_s2[i] = f.a_rad_s2;
                self.track_input.current_position[i] = q_now[i] - f.q_then_rad;
                self.track_input.current_velocity[i] = f.v_rel_rad_s;
                self.track_input.current_acceleration[i] = f.a_rel_rad_s2;
                self.track_input.max_velocity[i] = f.v_hi_rad_s;
                self.track_input.max_acceleration[i] = f.a_hi_rad_s2;
                self.track_input.max_jerk[i] = f.j_max_rad_s3;
                (v_lo, a_lo) = (f.v_lo_rad_s, f.a_lo_rad_s2);
                self.rel_target.position[i] = 0.0;
                self.rel_target.velocity[i] = 0.0;
                self.rel_target.acceleration[i] = 0.0;
            } else {
                let (vl, al) = (self.v_lim_rad_s[i], self.a_lim_rad_s2[i]);
                self.q_frame_rad[i] = 0.0;
                self.v_frame_rad_s[i] = 0.0;
                self.a_frame_rad_s2[i] = 0.0;
                self.track_input.current_position[i] = q_now[i];
                self.track_input.current_velocity[i] = self.state.v_rad_s[i];
                self.track_input.current_acceleration[i] = self.state.a_rad_s2[i];
                self.track_input.max_velocity[i] = vl;
                self.track_input.max_acceleration[i] = al;
                self.track_input.max_jerk[i] = self.j_lim_rad_s3[i];
                (v_lo, a_lo) = (-vl, -al);
                self.rel_target.position[i] = self.target.position[i];
                self.rel_target.velocity[i] = self.target.velocity[i];
                self.rel_target.acceleration[i] = self.target.acceleration[i];
            }
            if let Some(m) = self.track_input.min_velocity.as_mut() {
                m[i] = v_lo;
            }
            if let Some(m) = self.track_input.min_acceleration.as_mut() {
                m[i] = a_lo;
            }
        }
        // reset: the tracker's fallback trajectory would be in an older frame
        self.tracker.reset();
        match self
            .tracker
            .update(&self.rel_target, &self.track_input, &mut self.output)
        {
            Ok(RuckigResult::Working) => self.take_output(FilterStatus::Working),
            Ok(RuckigResult::Finished) => self.take_output(FilterStatus::Finished),
            _ => FilterStatus::Fallback,
        }
    }

    /// True if joint `i`'s state is within its velocity and acceleration
    /// limits and its acceleration can be brought to 0 (at the jerk limit)
    /// before the speed passes its limit.
    fn state_is_safe(&self, i: usize) -> bool {
        let (v, a) = (self.state.v_rad_s[i], self.state.a_rad_s2[i]);
        let vl = self.v_lim_rad_s[i];
        let v_end = v + a * a.abs() / (2.0 * self.j_lim_rad_s3[i]);
        v.abs() <= vl && a.abs() <= self.a_lim_rad_s2[i] && v_end.abs() <= vl
    }

    /// If the target position can be reached exactly in one cycle within the
    /// velocity, acceleration and jerk limits, and the command then moves as
    /// the reference does, takes it: a feasible reference is followed
    /// without lag. Both are judged on backward differences (the command
    /// stream's velocity, acceleration and jerk as the arm sees them, against
    /// the reference's `ref_v`, `ref_a`), not on rsruckig's analytic state:
    /// that differs from them by O(a·dt), which alone reads as a jerk of order
    /// a/dt, so a filter once in rsruckig would never hand back. Without the
    /// second condition a filter arriving at a resting reference would snap
    /// onto it with its approach speed, overshoot and cycle around it.
    /// Otherwise leaves the state alone and returns false.
    fn pass_through(
        &mut self,
        ref_v: &[f64; N],
        ref_a: &[f64; N],
        hi: &[f64; N],
        lo: &[f64; N],
    ) -> bool {
        let dt = self.dt_s;
        let mut next = self.state;
        for i in 0..N {
            let q = self.target.position[i];
            let v = (q - self.state.q_rad[i]) / dt;
            let a = (v - self.fd_v_rad_s[i]) / dt;
            let j = (a - self.fd_a_rad_s2[i]) / dt;
            let jl = self.j_lim_rad_s3[i];
            let (vl, al) = (self.v_lim_rad_s[i], self.a_lim_rad_s2[i]);
            // and safe: the acceleration can be brought to 0 before the speed
            // passes its limit, and a stop still fits into the box
            let v_end = v + a * a.abs() / (2.0 * jl);
            let mut feasible = v.abs() <= vl && a.abs() <= al && j.abs() <= jl && v_end.abs() <= vl;
            if feasible && (hi[i] - q < self.stop_far_rad[i] || q - lo[i] < self.stop_far_rad[i]) {
                let fwd = rsruckig::brake::stop_distance_third_order(v, a, -al, jl);
                let bwd = rsruckig::brake::stop_distance_third_order(-v, -a, -al, jl);
                feasible = fwd <= hi[i] - q && bwd <= q - lo[i];
            }
            // mismatches that cost at most 5 % of the jerk limit next cycle
            let locked = (v - ref_v[i]).abs() <= PASS_THROUGH_JERK_SHARE * jl * dt * dt
                && (a - ref_a[i]).abs() <= PASS_THROUGH_JERK_SHARE * jl * dt;
            if !(feasible && locked) {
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
            let (am, jm) = (self.a_lim_rad_s2[i], self.j_lim_rad_s3[i]);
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
    /// A follower at rest, stepping `dt_s` \[s\]. Allocates (once).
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

    /// Replaces the follower's rate \[rad/s\] and acceleration [rad/s²] by
    /// the ones the arm angle really took (the step problem may have changed
    /// the wanted step). No alloc.
    pub fn set_rate(&mut self, v_rad_s: f64, a_rad_s2: f64) {
        let ok = |x: f64| if x.is_finite() { x } else { 0.0 };
        self.v_rad_s = ok(v_rad_s);
        self.a_rad_s2 = ok(a_rad_s2);
    }

    /// Rate \[rad/s\] after the last step.
    #[inline]
    pub fn rate_rad_s(&self) -> f64 {
        self.v_rad_s
    }

    /// One cycle from λ = `x_rad` toward `goal_rad` (arriving at rest) with
    /// |λ̇| ≤ `v_max`, |λ̈| ≤ `a_max`, |λ⃛| ≤ `j_max` (positive; a current rate
    /// above a lowered `v_max` is braked). Returns the new λ \[rad\]. Falls back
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

    /// A 1 kHz filter with the iiwa 14's limits and box, at rest at `q0`.
    fn iiwa14_filter(q0: &Joints) -> JointFilter {
        let robot = RobotModel::kuka_iiwa14_r820();
        JointFilter::new(&robot.limits, robot.limits.position_rad, 0.001, q0)
    }

    #[test]
    fn reaches_target_within_limits() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let q0 = Joints::zeros();
        let mut f = iiwa14_filter(&q0);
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

    /// A reference moving at constant speed, started 10 mrad away: planned
    /// in the reference's moving frame the filter reaches it in finite time
    /// and then passes it through exactly (planned toward the moving
    /// reference itself, it still lagged by 7 mrad after 0.5 s).
    #[test]
    fn moving_reference_is_caught_exactly_then_passed_through() {
        let mut f = iiwa14_filter(&Joints::repeat(-0.01));
        let v = 0.5;
        let mut replans_at_half = 0;
        for k in 0..1000 {
            let t = k as f64 * 0.001;
            let q = Joints::repeat(v * t);
            f.track(&q, &Joints::repeat(v), &Joints::zeros());
            if k == 500 {
                replans_at_half = f.replans();
            }
            if k >= 500 {
                let lag = (f.state().q_rad - q).amax();
                assert_eq!(lag, 0.0, "lag {lag} rad after {t} s");
            }
        }
        assert!(replans_at_half > 0, "the start needs a plan");
        assert_eq!(
            f.replans(),
            replans_at_half,
            "rsruckig ran again after the catch"
        );
    }

    #[test]
    fn feasible_reference_passes_through_exactly() {
        let mut f = iiwa14_filter(&Joints::zeros());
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
        let mut f = iiwa14_filter(&Joints::zeros());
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
        let mut f = iiwa14_filter(&Joints::zeros());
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
