//! A joint-space move from rest to rest, for a target that jumps: a new goal
//! with no path to it. The configuration moves on the straight line from
//! q₀ to q₁ in joint space (inside the position box and on the locked
//! branch, because both ends are and both sets are convex), timed by the
//! quintic σ(u) = 10u³ − 15u⁴ + 6u⁵, whose phase u advances at a rate
//! r ∈ [0, 1] of the nominal one, so that the move can brake on its line
//! and resume.
//!
//! Bounds (per joint i, Δ_i = q₁ − q₀, duration T): max σ′ = 15/8,
//! max σ″ = 10/√3, max σ‴ = 60, so with rate r and its change ṙ,
//! q̇ = Δ·σ′·r/T, q̈ = Δ·(σ″·r²/T² + σ′·ṙ/T). T is chosen so that Δ·σ′/T
//! is within [`VELOCITY_SHARE`] of v_max and Δ·σ″/T² within
//! [`ACCELERATION_SHARE`] of a_max; ṙ is bounded so that Δ·σ′·ṙ/T stays
//! within [`BRAKING_SHARE`] of a_max. Pure, fixed size, no alloc.

use crate::kinematics::Joints;

/// Share of each joint's velocity limit the move may use.
pub const VELOCITY_SHARE: f64 = 0.95;
/// Share of each joint's acceleration limit the nominal profile may use.
pub const ACCELERATION_SHARE: f64 = 0.5;
/// Share of each joint's acceleration limit that changes of the phase rate
/// (braking and resuming) may use.
pub const BRAKING_SHARE: f64 = 0.4;
/// Share of each joint's jerk limit the nominal profile may use.
pub const JERK_SHARE: f64 = 0.95;

const SIGMA_D1_MAX: f64 = 1.875;
const SIGMA_D2_MAX: f64 = 5.773_502_691_896_258; // 10/√3
const SIGMA_D3_MAX: f64 = 60.0;

/// σ(u) = 10u³ − 15u⁴ + 6u⁵ on [0, 1].
#[inline]
fn sigma(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// A rest-to-rest move along a straight line in joint space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointMove {
    q0_rad: Joints,
    q1_rad: Joints,
    duration_s: f64,
    /// Phase in [0, 1].
    u: f64,
    /// Phase rate relative to the nominal one, in [0, 1].
    rate: f64,
    /// Largest change of `rate` per second.
    rate_dot_max: f64,
}

impl JointMove {
    /// The move from `q0_rad` (at rest) to `q1_rad` within the given limits
    /// (per joint, positive), starting at rate 0 (it speeds up when stepped
    /// with `go`). Non-finite or non-positive limits give a move that never
    /// starts.
    pub fn new(
        q0_rad: &Joints,
        q1_rad: &Joints,
        v_max_rad_s: &[f64; 7],
        a_max_rad_s2: &[f64; 7],
        j_max_rad_s3: &[f64; 7],
    ) -> JointMove {
        let mut t = 0.0f64;
        for i in 0..7 {
            let d = (q1_rad[i] - q0_rad[i]).abs();
            let (v, a, j) = (v_max_rad_s[i], a_max_rad_s2[i], j_max_rad_s3[i]);
            if d == 0.0 {
                continue;
            }
            if !(v > 0.0 && a > 0.0 && j > 0.0) {
                t = f64::INFINITY;
                continue;
            }
            t = t
                .max(SIGMA_D1_MAX * d / (VELOCITY_SHARE * v))
                .max((SIGMA_D2_MAX * d / (ACCELERATION_SHARE * a)).sqrt())
                .max((SIGMA_D3_MAX * d / (JERK_SHARE * j)).cbrt());
        }
        let mut rate_dot_max = f64::INFINITY;
        for i in 0..7 {
            let d = (q1_rad[i] - q0_rad[i]).abs();
            if d > 0.0 {
                rate_dot_max =
                    rate_dot_max.min(BRAKING_SHARE * a_max_rad_s2[i] * t / (SIGMA_D1_MAX * d));
            }
        }
        JointMove {
            q0_rad: *q0_rad,
            q1_rad: *q1_rad,
            duration_s: t,
            u: if t == 0.0 { 1.0 } else { 0.0 },
            rate: 0.0,
            rate_dot_max: if rate_dot_max.is_finite() {
                rate_dot_max
            } else {
                0.0
            },
        }
    }

    /// Nominal duration \[s\] (at rate 1 throughout, the ramps of the rate
    /// not counted).
    #[inline]
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The end configuration \[rad\].
    #[inline]
    pub fn goal(&self) -> Joints {
        self.q1_rad
    }

    /// Whether the end has been reached (exactly `goal()`).
    #[inline]
    pub fn done(&self) -> bool {
        self.u >= 1.0
    }

    /// Whether the move is at rest (braked to rate 0, or done).
    #[inline]
    pub fn at_rest(&self) -> bool {
        self.done() || self.rate == 0.0
    }

    /// Stops at once (the rate to 0), where the move is.
    pub fn halt(&mut self) {
        self.rate = 0.0;
    }

    /// One cycle of `dt_s`: the rate ramps toward 1 (`go`) or 0 (brake),
    /// the phase advances; returns the configuration \[rad\].
    pub fn step(&mut self, go: bool, dt_s: f64) -> Joints {
        if self.done() {
            return self.q1_rad;
        }
        let dr = self.rate_dot_max * dt_s;
        self.rate = if go {
            (self.rate + dr).min(1.0)
        } else {
            (self.rate - dr).max(0.0)
        };
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return self.q0_rad + (self.q1_rad - self.q0_rad) * sigma(self.u);
        }
        self.u = (self.u + self.rate * dt_s / self.duration_s).min(1.0);
        if self.done() {
            return self.q1_rad;
        }
        self.q0_rad + (self.q1_rad - self.q0_rad) * sigma(self.u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: [f64; 7] = [1.48, 1.48, 1.74, 1.30, 2.27, 2.36, 2.36];
    const A: [f64; 7] = [7.0, 7.0, 8.7, 6.5, 11.3, 11.8, 11.8];
    const J: [f64; 7] = [70.0, 70.0, 87.0, 65.0, 113.0, 118.0, 118.0];

    /// Every step within v_max·dt, every second difference within a_max·dt²,
    /// ending exactly at the goal, with a brake and resume in the middle.
    #[test]
    fn stays_within_limits_and_ends_on_goal() {
        let dt = 1e-3;
        let q0 = Joints::from_column_slice(&[0.1, 0.5, -0.2, -1.2, 0.3, 0.8, 0.0]);
        let q1 = Joints::from_column_slice(&[-1.9, 0.9, 0.7, -0.4, -1.0, 1.5, 2.4]);
        let mut m = JointMove::new(&q0, &q1, &V, &A, &J);
        let (mut prev, mut d_prev) = (q0, Joints::zeros());
        let mut k = 0;
        while !m.done() {
            let go = !(600..1400).contains(&k);
            let q = m.step(go, dt);
            let d = q - prev;
            for i in 0..7 {
                assert!(
                    d[i].abs() <= V[i] * dt * (1.0 + 1e-9),
                    "velocity, joint {i}"
                );
                assert!(
                    (d[i] - d_prev[i]).abs() <= A[i] * dt * dt * (1.0 + 1e-6),
                    "acceleration, joint {i} at {k}: {}",
                    (d[i] - d_prev[i]) / (dt * dt)
                );
                // on the line between the ends
                let lo = q0[i].min(q1[i]) - 1e-12;
                let hi = q0[i].max(q1[i]) + 1e-12;
                assert!((lo..=hi).contains(&q[i]));
            }
            if k == 1399 {
                assert!(m.at_rest(), "braked to rest within 800 cycles");
                assert!(d.amax() == 0.0);
            }
            prev = q;
            d_prev = d;
            k += 1;
            assert!(k < 100_000);
        }
        assert_eq!(prev, q1);
        // at rest at the end (the quintic's end velocity is zero)
        assert!(d_prev.amax() < 1e-5);
    }

    #[test]
    fn zero_move_is_done() {
        let q = Joints::repeat(0.3);
        let mut m = JointMove::new(&q, &q, &V, &A, &J);
        assert!(m.done());
        assert_eq!(m.step(true, 1e-3), q);
    }
}
