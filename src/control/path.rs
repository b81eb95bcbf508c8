//! The target's path: the stream of target poses as one continuous curve,
//! which [`super::follow::PathFollower`] follows at a rate of its own (time
//! scaling).
//!
//! The geometry is parametrized by a path length s \[m\]: each segment's
//! length is its chord, |Δp| + [`ROTATION_LENGTH_M_PER_RAD`]·|Δθ|, so pure
//! rotations have length too and the parametrization does not depend on
//! when the samples arrived. Between samples the position is a chordal
//! Catmull-Rom (cubic Hermite) curve and the orientation a cubic Hermite
//! curve in the tangent space of the segment's first rotation, both through
//! every sample and continuous in their first derivative: a 50–250 Hz stream
//! becomes the smooth path the sender meant, with no acceleration spike at
//! the samples. The timing is kept apart: each sample's arrival time gives
//! the nominal schedule s_nom(t) (piecewise linear), which the controller
//! follows when the limits allow it and falls behind when they do not.
//!
//! Fixed capacity ([`PATH_CAPACITY`] samples), no alloc, no panics.

use crate::kinematics::Joints;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Most samples the path holds. Samples behind the controller's position are
/// dropped; when the samples ahead fill it, the newest one is replaced (the
/// path's last segment then shortcuts the samples in between).
pub const PATH_CAPACITY: usize = 512;

/// Path length \[m\] per radian of rotation: a pure 1 rad turn is as long as
/// a 0.2 m move.
pub const ROTATION_LENGTH_M_PER_RAD: f64 = 0.2;

/// Samples closer than this \[m of path length\] to the newest one add no
/// segment (they only move the newest sample's time).
pub const MIN_SEGMENT_M: f64 = 1e-9;

/// One sample of the path: a pose, its path length \[m\] and its arrival time \[s\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathSample {
    /// The TCP pose in the base frame.
    pub t_base_tcp: Isometry3<f64>,
    /// Path length from the path's origin \[m\].
    pub s_m: f64,
    /// Arrival time \[s\] on the caller's clock.
    pub t_s: f64,
    /// The caller's annotation: the configuration there \[rad\] (NaN: none).
    pub q_rad: Joints,
    /// The caller's annotation: the highest speed along the path there
    /// \[m/s\] (∞: no limit known).
    pub speed_max_m_s: f64,
    /// The tangent (see `PathBuffer::tangent`) fixed when the follower
    /// entered the segment that ends here, so that later samples do not
    /// change the geometry under it.
    frozen_tangent: Option<(Vector3<f64>, Vector3<f64>)>,
}

impl PathSample {
    fn zero() -> PathSample {
        PathSample {
            t_base_tcp: Isometry3::identity(),
            s_m: 0.0,
            t_s: 0.0,
            q_rad: Joints::repeat(f64::NAN),
            speed_max_m_s: f64::INFINITY,
            frozen_tangent: None,
        }
    }
}

/// Length \[m\] of the straight chord between two poses.
#[inline]
pub fn chord_length_m(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (b.translation.vector - a.translation.vector).norm()
        + ROTATION_LENGTH_M_PER_RAD * a.rotation.angle_to(&b.rotation)
}

/// The path: a ring of samples in order of s. Fixed size, no alloc.
#[derive(Clone, Debug)]
pub struct PathBuffer {
    samples: [PathSample; PATH_CAPACITY],
    /// Ring index of the oldest sample.
    head: usize,
    len: usize,
    /// Latest time \[s\] the target was seen at the newest sample's pose
    /// (a stationary target confirms it; the next move starts from then).
    confirmed_t_s: f64,
}

impl Default for PathBuffer {
    fn default() -> Self {
        PathBuffer {
            samples: [PathSample::zero(); PATH_CAPACITY],
            head: 0,
            len: 0,
            confirmed_t_s: 0.0,
        }
    }
}

impl PathBuffer {
    /// Number of samples.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// No sample yet.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The k-th sample from the oldest (k < len; else the newest or zero).
    #[inline]
    pub fn sample(&self, k: usize) -> PathSample {
        let k = k.min(self.len.saturating_sub(1));
        self.samples
            .get((self.head + k) % PATH_CAPACITY)
            .copied()
            .unwrap_or(PathSample::zero())
    }

    /// The newest sample, if any.
    #[inline]
    pub fn newest(&self) -> Option<PathSample> {
        (self.len > 0).then(|| self.sample(self.len - 1))
    }

    /// Path length of the newest sample \[m\] (0 when empty).
    #[inline]
    pub fn end_m(&self) -> f64 {
        self.newest().map_or(0.0, |s| s.s_m)
    }

    /// Path length of the oldest sample \[m\].
    #[inline]
    pub fn start_m(&self) -> f64 {
        self.sample(0).s_m
    }

    fn slot(&mut self, k: usize) -> Option<&mut PathSample> {
        self.samples.get_mut((self.head + k) % PATH_CAPACITY)
    }

    /// Sets the annotations of the k-th sample from the oldest.
    pub fn annotate(&mut self, k: usize, q_rad: Option<Joints>, speed_max_m_s: Option<f64>) {
        if k < self.len {
            if let Some(x) = self.slot(k) {
                if let Some(q) = q_rad {
                    x.q_rad = q;
                }
                if let Some(v) = speed_max_m_s {
                    x.speed_max_m_s = v;
                }
            }
        }
    }

    /// The highest speed \[m/s\], up to `v_limit_m_s`, at path length `s_m`
    /// from which every sample ahead can still be passed at no more than its
    /// `speed_max_m_s` and the end reached at rest, decelerating at
    /// `decel_m_s2` (a backward pass over the samples ahead, as in
    /// time-optimal path parameterization). Samples farther than
    /// v_limit²/(2·decel) ahead cannot bring the cap below `v_limit_m_s`, so
    /// the pass starts there. No alloc.
    pub fn speed_cap_m_s(&self, s_m: f64, decel_m_s2: f64, v_limit_m_s: f64) -> f64 {
        if self.len < 2 || !(decel_m_s2 > 0.0) {
            return 0.0;
        }
        let v_limit = v_limit_m_s.max(0.0);
        let horizon = v_limit * v_limit / (2.0 * decel_m_s2);
        let k0 = self.segment_of(s_m);
        let last = self.len - 1;
        // the pass starts at the first sample beyond the horizon (at
        // v_limit), or at the end (at rest)
        let (mut j, mut v) = if self.sample(last).s_m <= s_m + horizon {
            (last, 0.0f64)
        } else {
            ((self.segment_of(s_m + horizon) + 1).min(last), v_limit)
        };
        while j > k0 + 1 {
            let ds = (self.sample(j).s_m - self.sample(j - 1).s_m).max(0.0);
            v = (v * v + 2.0 * decel_m_s2 * ds).sqrt();
            j -= 1;
            v = v.min(self.sample(j).speed_max_m_s);
        }
        let next = (k0 + 1).min(last);
        v = v.min(self.sample(next).speed_max_m_s);
        let d = (self.sample(next).s_m - s_m).max(0.0);
        let here = self.sample(k0);
        let own = if here.s_m >= s_m {
            here.speed_max_m_s
        } else {
            f64::INFINITY
        };
        (v * v + 2.0 * decel_m_s2 * d).sqrt().min(v_limit).min(own)
    }

    /// A path of one sample: the pose `t_base_tcp` at path length `s_m`, time `t_s`.
    pub fn reset(&mut self, t_base_tcp: &Isometry3<f64>, s_m: f64, t_s: f64) {
        self.head = 0;
        self.len = 1;
        self.confirmed_t_s = t_s;
        if let Some(x) = self.samples.first_mut() {
            *x = PathSample {
                t_base_tcp: *t_base_tcp,
                s_m,
                t_s,
                ..PathSample::zero()
            };
        }
    }

    /// Appends a pose that arrived at `t_s`. `s_now_m`: the follower's
    /// position; samples before the segment holding it are dropped (one is
    /// kept behind it, for the tangent). Returns whether a segment was added
    /// (false for a pose within [`MIN_SEGMENT_M`] of the newest, which only
    /// confirms it: the next move is timed from then, after a wait segment
    /// of zero length). No alloc.
    pub fn push(&mut self, t_base_tcp: &Isometry3<f64>, t_s: f64, s_now_m: f64) -> bool {
        let Some(last) = self.newest() else {
            self.reset(t_base_tcp, 0.0, t_s);
            return true;
        };
        let ds = chord_length_m(&last.t_base_tcp, t_base_tcp);
        let t_s = t_s.max(self.confirmed_t_s);
        if !(ds.is_finite()) || ds < MIN_SEGMENT_M {
            self.confirmed_t_s = t_s;
            return false;
        }
        // The follower on the newest segment: its end tangent stays.
        let k_last = self.len - 1;
        if k_last >= 1 && s_now_m > self.sample(k_last - 1).s_m {
            let tan = self.tangent(k_last);
            if let Some(x) = self.slot(k_last) {
                x.frozen_tangent.get_or_insert(tan);
            }
        }
        // Drop what lies wholly behind the follower, keeping one sample
        // before the segment that holds it.
        while self.len >= 3 && self.sample(2).s_m <= s_now_m {
            self.head = (self.head + 1) % PATH_CAPACITY;
            self.len -= 1;
        }
        if self.confirmed_t_s > last.t_s && self.len < PATH_CAPACITY - 1 {
            self.append(PathSample {
                t_s: self.confirmed_t_s,
                ..last
            });
        }
        self.confirmed_t_s = t_s;
        let new = PathSample {
            t_base_tcp: *t_base_tcp,
            s_m: last.s_m + ds,
            t_s,
            ..PathSample::zero()
        };
        if self.len == PATH_CAPACITY {
            // Full of samples ahead: the newest is replaced (its segment
            // now runs from the one before it).
            let prev = self.sample(self.len - 2);
            let k = self.len - 1;
            if let Some(x) = self.slot(k) {
                *x = PathSample {
                    s_m: prev.s_m + chord_length_m(&prev.t_base_tcp, t_base_tcp),
                    ..new
                };
            }
            return true;
        }
        self.append(new);
        true
    }

    fn append(&mut self, x: PathSample) {
        if self.len < PATH_CAPACITY {
            self.len += 1;
            let k = self.len - 1;
            if let Some(slot) = self.slot(k) {
                *slot = x;
            }
        }
    }

    /// Index k of the segment [k, k+1] holding s (clamped to the path).
    fn segment_of(&self, s_m: f64) -> usize {
        if self.len < 2 {
            return 0;
        }
        let (mut lo, mut hi) = (0usize, self.len - 1);
        // invariant: sample(lo).s ≤ s < sample(hi).s, or s outside: clamped
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.sample(mid).s_m <= s_m {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Tangent at sample k: d(position)/ds \[1\] and the body-frame rate of
    /// the rotation d(θ)/ds \[rad/m\] (chord-weighted average of the two
    /// adjacent chords; one-sided at the ends).
    fn tangent(&self, k: usize) -> (Vector3<f64>, Vector3<f64>) {
        if let Some(t) = self.sample(k).frozen_tangent {
            return t;
        }
        let chord = |a: usize| -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
            if a + 1 >= self.len {
                return None;
            }
            let (p, q) = (self.sample(a), self.sample(a + 1));
            let ds = q.s_m - p.s_m;
            if ds <= 0.0 {
                return None;
            }
            let dp = q.t_base_tcp.translation.vector - p.t_base_tcp.translation.vector;
            let dr = (p.t_base_tcp.rotation.inverse() * q.t_base_tcp.rotation).scaled_axis();
            Some((dp / ds, dr / ds, ds))
        };
        let before = if k == 0 { None } else { chord(k - 1) };
        let after = chord(k);
        match (before, after) {
            (Some((p0, r0, d0)), Some((p1, r1, d1))) => {
                // weights: the other chord's length (chordal Catmull-Rom)
                let w = 1.0 / (d0 + d1);
                ((p0 * d1 + p1 * d0) * w, (r0 * d1 + r1 * d0) * w)
            }
            (Some((p, r, _)), None) | (None, Some((p, r, _))) => (p, r),
            (None, None) => (Vector3::zeros(), Vector3::zeros()),
        }
    }

    /// The pose at path length `s_m` (clamped to the path); the identity
    /// when empty. No alloc.
    pub fn pose_at(&self, s_m: f64) -> Isometry3<f64> {
        if self.len == 0 {
            return Isometry3::identity();
        }
        let first = self.sample(0);
        let last = self.sample(self.len - 1);
        if self.len == 1 || !(s_m > first.s_m) {
            return first.t_base_tcp;
        }
        if s_m >= last.s_m {
            return last.t_base_tcp;
        }
        let k = self.segment_of(s_m);
        let (a, b) = (self.sample(k), self.sample(k + 1));
        let ds = b.s_m - a.s_m;
        if !(ds > 0.0) {
            return b.t_base_tcp;
        }
        let u = ((s_m - a.s_m) / ds).clamp(0.0, 1.0);
        let (ma_p, ma_r) = self.tangent(k);
        let (mb_p, mb_r) = self.tangent(k + 1);
        let (u2, u3) = (u * u, u * u * u);
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = u3 - 2.0 * u2 + u;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = u3 - u2;
        let pa = a.t_base_tcp.translation.vector;
        let pb = b.t_base_tcp.translation.vector;
        let pos = pa * h00 + ma_p * (h10 * ds) + pb * h01 + mb_p * (h11 * ds);
        let omega = (a.t_base_tcp.rotation.inverse() * b.t_base_tcp.rotation).scaled_axis();
        let h = ma_r * (h10 * ds) + omega * h01 + mb_r * (h11 * ds);
        let rot = a.t_base_tcp.rotation * UnitQuaternion::from_scaled_axis(h);
        Isometry3::from_parts(Translation3::from(pos), rot)
    }

    /// The nominal path length \[m\] at time `t_s`: linear in time between the
    /// samples' arrival times, the newest sample's after it, the oldest's
    /// before it. Also returns the nominal speed \[m/s\] there.
    pub fn nominal_at(&self, t_s: f64) -> (f64, f64) {
        if self.len == 0 {
            return (0.0, 0.0);
        }
        let last = self.sample(self.len - 1);
        if !(t_s < last.t_s) {
            return (last.s_m, 0.0);
        }
        let first = self.sample(0);
        if !(t_s > first.t_s) {
            return (first.s_m, 0.0);
        }
        let (mut lo, mut hi) = (0usize, self.len - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.sample(mid).t_s <= t_s {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (self.sample(lo), self.sample(hi));
        let dt = b.t_s - a.t_s;
        if !(dt > 0.0) {
            return (b.s_m, 0.0);
        }
        let v = (b.s_m - a.s_m) / dt;
        (a.s_m + v * (t_s - a.t_s), v)
    }

    /// The nominal time \[s\] at which the schedule passes path length `s_m`
    /// (the inverse of [`PathBuffer::nominal_at`]).
    pub fn nominal_time_of(&self, s_m: f64) -> f64 {
        if self.len == 0 {
            return 0.0;
        }
        let k = self.segment_of(s_m);
        let a = self.sample(k);
        if self.len == 1 {
            return a.t_s;
        }
        let b = self.sample(k + 1);
        let ds = b.s_m - a.s_m;
        if !(ds > 0.0) {
            return b.t_s;
        }
        a.t_s + (b.t_s - a.t_s) * ((s_m - a.s_m) / ds).clamp(0.0, 1.0)
    }

    /// Drops every sample after the one at or before `s_m` and appends
    /// `t_base_tcp` as the new end: the path from `s_m` on becomes the
    /// straight chord from the pose there to the given one. No alloc.
    pub fn shortcut(&mut self, s_m: f64, t_base_tcp: &Isometry3<f64>, t_s: f64) {
        if self.len == 0 {
            self.reset(t_base_tcp, 0.0, t_s);
            return;
        }
        let here = self.pose_at(s_m);
        let k = self.segment_of(s_m);
        let t_here = self.nominal_time_of(s_m);
        self.len = k + 1;
        let s0 = self.sample(k).s_m;
        if s_m > s0 {
            self.len += 1;
            let j = self.len - 1;
            if let Some(x) = self.slot(j) {
                *x = PathSample {
                    t_base_tcp: here,
                    s_m,
                    t_s: t_here,
                    ..PathSample::zero()
                };
            }
        }
        self.push(t_base_tcp, t_s, s_m);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    }

    #[test]
    fn passes_through_the_samples_and_stays_on_a_line() {
        let mut p = PathBuffer::default();
        for k in 0..50 {
            let u = k as f64 * 0.01;
            assert!(p.push(&pose(u, 2.0 * u, 0.5, 0.3 * u), u, 0.0));
        }
        for k in 0..50 {
            let s = p.sample(k);
            let q = p.pose_at(s.s_m);
            assert!((q.translation.vector - s.t_base_tcp.translation.vector).norm() < 1e-12);
            assert!(q.rotation.angle_to(&s.t_base_tcp.rotation) < 1e-12);
        }
        // between samples: on the line, and the yaw on the straight turn
        let mut s = 0.0;
        while s < p.end_m() {
            let q = p.pose_at(s);
            let v = q.translation.vector;
            assert!((v.y - 2.0 * v.x).abs() < 1e-12 && (v.z - 0.5).abs() < 1e-12);
            let (_, _, yaw) = q.rotation.euler_angles();
            assert!((yaw - 0.3 * v.x).abs() < 1e-9, "{yaw} vs {}", 0.3 * v.x);
            s += 0.0007;
        }
    }

    #[test]
    fn a_sampled_circle_is_followed_closely_and_smoothly() {
        let mut p = PathBuffer::default();
        let r = 0.1;
        for k in 0..=200 {
            let a = k as f64 * 0.02;
            p.push(
                &pose(r * a.cos(), r * a.sin(), 0.4, 0.0),
                k as f64 * 0.004,
                0.0,
            );
        }
        // interior segments (the end tangents are one-sided chords)
        let mut s = p.sample(1).s_m;
        let s_last = p.sample(p.len() - 2).s_m;
        let mut prev: Option<Vector3<f64>> = None;
        let mut prev_d: Option<Vector3<f64>> = None;
        let h = 1e-4;
        while s < s_last {
            let v = p.pose_at(s).translation.vector;
            let radial = (v.x.hypot(v.y) - r).abs();
            assert!(radial < 1e-7, "off the circle by {radial} m at s = {s}");
            if let Some(pv) = prev {
                let d = (v - pv) / h;
                if let Some(pd) = prev_d {
                    // C1: no kink between consecutive steps
                    assert!((d - pd).norm() < 0.05, "kink at s = {s}");
                }
                prev_d = Some(d);
            }
            prev = Some(v);
            s += h;
        }
    }

    #[test]
    fn nominal_schedule_and_its_inverse() {
        let mut p = PathBuffer::default();
        p.push(&pose(0.0, 0.0, 0.0, 0.0), 1.0, 0.0);
        p.push(&pose(0.1, 0.0, 0.0, 0.0), 2.0, 0.0);
        p.push(&pose(0.3, 0.0, 0.0, 0.0), 3.0, 0.0);
        let (s, v) = p.nominal_at(2.5);
        assert!((s - 0.2).abs() < 1e-12 && (v - 0.2).abs() < 1e-12);
        assert!((p.nominal_time_of(0.2) - 2.5).abs() < 1e-12);
        assert_eq!(p.nominal_at(9.0), (p.end_m(), 0.0));
        // a repeated pose confirms the newest; the next move starts then
        assert!(!p.push(&pose(0.3, 0.0, 0.0, 0.0), 4.0, 0.0));
        assert_eq!(p.len(), 3);
        assert_eq!(p.nominal_at(3.5), (p.end_m(), 0.0));
        assert!(p.push(&pose(0.4, 0.0, 0.0, 0.0), 5.0, 0.0));
        assert_eq!(p.len(), 5);
        let (s, v) = p.nominal_at(4.5);
        assert!((s - 0.35).abs() < 1e-12 && (v - 0.1).abs() < 1e-12);
        // the wait segment keeps the path C0 and passes through the pose
        assert!((p.pose_at(0.3).translation.x - 0.3).abs() < 1e-15);
    }

    #[test]
    fn old_samples_are_dropped_and_a_full_ring_keeps_the_newest() {
        let mut p = PathBuffer::default();
        for k in 0..2 * PATH_CAPACITY {
            p.push(&pose(k as f64 * 0.001, 0.0, 0.0, 0.0), k as f64, 0.0);
        }
        assert_eq!(p.len(), PATH_CAPACITY);
        let last = (2 * PATH_CAPACITY - 1) as f64 * 0.001;
        assert!((p.newest().unwrap().t_base_tcp.translation.x - last).abs() < 1e-12);
        assert!((p.pose_at(p.end_m()).translation.x - last).abs() < 1e-12);
        // the follower far along: everything behind it goes
        let s_now = p.sample(PATH_CAPACITY - 3).s_m;
        p.push(&pose(1.0, 0.0, 0.0, 0.0), 1e4, s_now);
        assert!(p.len() <= 5, "{}", p.len());
        assert!(p.start_m() <= s_now);
    }

    #[test]
    fn speed_cap_is_the_backward_pass() {
        let mut p = PathBuffer::default();
        for k in 0..100 {
            p.push(&pose(k as f64 * 0.01, 0.0, 0.0, 0.0), k as f64, 0.0);
        }
        // a 0.05 m/s limit at sample 50 (s = 0.5 m); the end at s = 0.99 m
        p.annotate(50, None, Some(0.05));
        let d = 2.0;
        let at = |s: f64| {
            let via_limit = (0.05f64 * 0.05 + 2.0 * d * (0.5 - s)).sqrt();
            let via_end = (2.0 * d * (0.99 - s)).sqrt();
            if s <= 0.5 {
                via_limit.min(via_end)
            } else {
                via_end
            }
        };
        for s in [0.0, 0.123, 0.45, 0.5, 0.77, 0.98] {
            let full = p.speed_cap_m_s(s, d, 1e9);
            assert!((full - at(s)).abs() < 1e-12, "s = {s}: {full} vs {}", at(s));
            // a limit shortens the pass without changing a cap below it
            for lim in [0.01, 0.06, 0.3, 1.0, 5.0] {
                let c = p.speed_cap_m_s(s, d, lim);
                assert!(
                    (c - full.min(lim)).abs() < 1e-12,
                    "s = {s}, limit {lim}: {c}"
                );
            }
        }
    }

    #[test]
    fn shortcut_keeps_the_pose_at_the_cut() {
        let mut p = PathBuffer::default();
        for k in 0..10 {
            p.push(&pose(k as f64 * 0.01, 0.0, 0.0, 0.0), k as f64, 0.0);
        }
        let s = 0.0345;
        let here = p.pose_at(s);
        p.shortcut(s, &pose(0.0345, 0.1, 0.0, 0.0), 20.0);
        let q = p.pose_at(s);
        assert!((q.translation.vector - here.translation.vector).norm() < 1e-12);
        let end = p.pose_at(p.end_m());
        assert!((end.translation.y - 0.1).abs() < 1e-12);
        assert!((p.end_m() - s - 0.1).abs() < 1e-12);
    }
}
