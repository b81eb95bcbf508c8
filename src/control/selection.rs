//! Peak selection with hysteresis (the online use of the sweep, Sec. 5.2):
//! which local maximum of μ(λ) the controller moves toward.
//!
//! The candidates are the peaks of the one admissible interval that holds the
//! current arm angle (the caller filters them). The selector keeps tracking
//! "its" peak, matched across cycles by proximity of λ (peaks move
//! continuously with the pose), and switches to another peak only after
//! `μ_other ≥ (1 + h)·μ_tracked` has held continuously for the dwell time,
//! so two nearly equal peaks cannot make the elbow oscillate. A challenger
//! must be strictly better, so exact ties (also with h = 0) keep the tracked
//! peak. A tracked peak that vanishes (no candidate within
//! [`PEAK_MATCH_MAX_RAD`]) is replaced like any other: the goal stays where
//! it was for the dwell time, and the change counts as a switch. Pure,
//! `Copy`, no alloc, no clock (time is passed in).

use crate::kinematics::rotation::wrap_angle;

/// One candidate peak: arm angle \[rad\] in the current frame R and its μ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Arm angle of the peak \[rad\].
    pub lambda_rad: f64,
    /// Manipulability at the peak.
    pub mu: f64,
}

/// What [`PeakSelector::update`] decided this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Selection {
    /// The tracked peak: the arm angle to move toward \[rad\] and its μ.
    pub goal: Candidate,
    /// The best candidate of this cycle (may differ from `goal` inside the
    /// hysteresis band or during the dwell).
    pub best: Candidate,
    /// True if this cycle acquired a peak without history (start, after a
    /// hold, after [`PeakSelector::reset`]).
    pub acquired: bool,
    /// True if this cycle switched to a better peak (hysteresis + dwell met).
    pub switched: bool,
}

/// The hysteresis state: the tracked peak and a pending challenger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeakSelector {
    /// λ of the tracked peak \[rad\], in the frame of the last update.
    tracked_rad: Option<f64>,
    /// λ of the challenger \[rad\] and since when \[ns\] it beats the tracked peak.
    challenger: Option<(f64, i64)>,
    /// Deliberate switches so far.
    switches: u64,
    /// How far the tracked peak may move between updates \[rad\].
    match_max_rad: f64,
}

impl Default for PeakSelector {
    fn default() -> Self {
        Self::new()
    }
}

/// The farthest a tracked peak can move between two updates and still be
/// the same peak \[rad\] (10°): peaks move continuously with the pose, by far
/// less than this in one control cycle; beyond it the peak has vanished.
pub const PEAK_MATCH_MAX_RAD: f64 = 10.0 * core::f64::consts::PI / 180.0;

/// Angular distance \[rad\] in [0, π].
#[inline]
fn ang_dist(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

/// Index of the candidate nearest (in angle) to λ.
fn nearest(cands: &[Candidate], lambda_rad: f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, c) in cands.iter().enumerate() {
        let d = ang_dist(c.lambda_rad, lambda_rad);
        if best.is_none_or(|b| d < b.1) {
            best = Some((i, d));
        }
    }
    best.map(|b| b.0)
}

/// Index of the best (highest μ) candidate, skipping `except`.
fn best_except(cands: &[Candidate], except: Option<usize>) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (i, c) in cands.iter().enumerate() {
        if Some(i) == except || !c.mu.is_finite() {
            continue;
        }
        if best.is_none_or(|b| c.mu > b.1) {
            best = Some((i, c.mu));
        }
    }
    best.map(|b| b.0)
}

impl PeakSelector {
    /// A selector without history: the next update acquires the best peak.
    pub const fn new() -> Self {
        PeakSelector {
            tracked_rad: None,
            challenger: None,
            switches: 0,
            match_max_rad: PEAK_MATCH_MAX_RAD,
        }
    }

    /// A selector for updates far apart (samples along a path rather than
    /// control cycles), where a peak may move by up to `match_max_rad`
    /// \[rad\] between two updates and still be the tracked one; π matches
    /// the nearest peak whatever its distance.
    pub const fn with_match_max_rad(match_max_rad: f64) -> Self {
        PeakSelector {
            match_max_rad,
            ..Self::new()
        }
    }

    /// Forgets the tracked peak and any challenger (keeps the switch count):
    /// the next update acquires the best candidate directly.
    pub fn reset(&mut self) {
        self.tracked_rad = None;
        self.challenger = None;
    }

    /// True if a peak is being tracked.
    #[inline]
    pub fn is_tracking(&self) -> bool {
        self.tracked_rad.is_some()
    }

    /// Deliberate switches made so far.
    #[inline]
    pub fn switches(&self) -> u64 {
        self.switches
    }

    /// Re-expresses the stored arm angles after the reference frame R turned
    /// by `delta_rad` about the shoulder–wrist axis (`R_newᵀ·R_old ≈
    /// rot_z(−δ)`): an elbow at λ in the old frame is at λ − δ in the new one.
    pub fn shift_frame(&mut self, delta_rad: f64) {
        if !delta_rad.is_finite() {
            return;
        }
        if let Some(t) = self.tracked_rad.as_mut() {
            *t = wrap_angle(*t - delta_rad);
        }
        if let Some((c, _)) = self.challenger.as_mut() {
            *c = wrap_angle(*c - delta_rad);
        }
    }

    /// One decision. `cands` are the peaks of the interval that holds the
    /// current λ; `hysteresis_ratio` is h ≥ 0, `dwell_ns` the time the
    /// switching condition must hold \[ns\], `now_ns` the cycle time \[ns\].
    /// Returns `None` (and forgets the tracked peak) if there is no finite
    /// candidate. No alloc.
    pub fn update(
        &mut self,
        cands: &[Candidate],
        now_ns: i64,
        hysteresis_ratio: f64,
        dwell_ns: i64,
    ) -> Option<Selection> {
        let best_i = best_except(cands, None)?;
        let best = *cands.get(best_i)?;
        let Some(tracked) = self.tracked_rad else {
            self.tracked_rad = Some(best.lambda_rad);
            self.challenger = None;
            return Some(Selection {
                goal: best,
                best,
                acquired: true,
                switched: false,
            });
        };
        // The tracked peak of this cycle, if it still exists; else the goal
        // stays at its last λ until a replacement has waited the dwell.
        let ti = nearest(cands, tracked).filter(|&i| {
            cands.get(i).is_some_and(|c| {
                c.mu.is_finite() && ang_dist(c.lambda_rad, tracked) <= self.match_max_rad
            })
        });
        let mut goal = match ti.and_then(|i| cands.get(i)) {
            Some(c) => *c,
            None => Candidate {
                lambda_rad: tracked,
                mu: f64::NAN,
            },
        };
        let h = if hysteresis_ratio.is_finite() {
            hysteresis_ratio.max(0.0)
        } else {
            0.0
        };
        let mut switched = false;
        match best_except(cands, ti).and_then(|i| cands.get(i).copied()) {
            Some(other)
                if ti.is_none() || (other.mu > goal.mu && other.mu >= (1.0 + h) * goal.mu) =>
            {
                // The same challenger as before (nearest to its stored λ)?
                let same = self
                    .challenger
                    .and_then(|(l, _)| nearest(cands, l))
                    .is_some_and(|i| {
                        cands
                            .get(i)
                            .is_some_and(|c| c.lambda_rad == other.lambda_rad)
                    });
                let since = match self.challenger {
                    Some((_, s)) if same => s,
                    _ => now_ns,
                };
                if now_ns.saturating_sub(since) >= dwell_ns.max(0) {
                    goal = other;
                    self.challenger = None;
                    self.switches += 1;
                    switched = true;
                } else {
                    self.challenger = Some((other.lambda_rad, since));
                }
            }
            _ => self.challenger = None,
        }
        self.tracked_rad = Some(goal.lambda_rad);
        Some(Selection {
            goal,
            best,
            acquired: false,
            switched,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(l: f64, mu: f64) -> Candidate {
        Candidate { lambda_rad: l, mu }
    }
    const MS: i64 = 1_000_000;

    #[test]
    fn acquires_best_directly() {
        let mut s = PeakSelector::new();
        let r = s
            .update(&[c(0.0, 1.0), c(1.0, 2.0)], 0, 0.05, 50 * MS)
            .unwrap();
        assert!(r.acquired);
        assert_eq!(r.goal.lambda_rad, 1.0);
    }

    #[test]
    fn keeps_tracked_inside_band() {
        let mut s = PeakSelector::new();
        s.update(&[c(0.0, 1.0)], 0, 0.05, 0);
        // A second peak appears 4% better: inside the band, never switch.
        for k in 0..10_000 {
            let r = s
                .update(
                    &[c(0.001 * (k % 3) as f64, 1.0), c(2.0, 1.04)],
                    k * MS,
                    0.05,
                    50 * MS,
                )
                .unwrap();
            assert!(r.goal.lambda_rad < 0.01);
            assert_eq!(r.best.lambda_rad, 2.0);
        }
        assert_eq!(s.switches(), 0);
    }

    #[test]
    fn switches_after_dwell_only() {
        let mut s = PeakSelector::new();
        s.update(&[c(0.0, 1.0)], 0, 0.05, 0);
        let cands = [c(0.0, 1.0), c(2.0, 1.2)];
        for k in 1..50 {
            let r = s.update(&cands, k * MS, 0.05, 50 * MS).unwrap();
            assert!(!r.switched, "switched early at {k} ms");
            assert_eq!(r.goal.lambda_rad, 0.0);
        }
        let r = s.update(&cands, 51 * MS, 0.05, 50 * MS).unwrap();
        assert!(r.switched);
        assert_eq!(r.goal.lambda_rad, 2.0);
        assert_eq!(s.switches(), 1);
        // and stays there
        let r = s.update(&cands, 52 * MS, 0.05, 50 * MS).unwrap();
        assert_eq!(r.goal.lambda_rad, 2.0);
    }

    #[test]
    fn interrupted_condition_restarts_dwell() {
        let mut s = PeakSelector::new();
        s.update(&[c(0.0, 1.0)], 0, 0.05, 0);
        for k in 1..40 {
            s.update(&[c(0.0, 1.0), c(2.0, 1.2)], k * MS, 0.05, 50 * MS);
        }
        // condition breaks for one cycle
        s.update(&[c(0.0, 1.0), c(2.0, 1.01)], 40 * MS, 0.05, 50 * MS);
        for k in 41..90 {
            let r = s
                .update(&[c(0.0, 1.0), c(2.0, 1.2)], k * MS, 0.05, 50 * MS)
                .unwrap();
            assert!(!r.switched, "k = {k}");
        }
        assert!(
            s.update(&[c(0.0, 1.0), c(2.0, 1.2)], 91 * MS, 0.05, 50 * MS)
                .unwrap()
                .switched
        );
    }

    #[test]
    fn tracks_moving_peak_and_frame_shift() {
        let mut s = PeakSelector::new();
        s.update(&[c(0.5, 1.0), c(-2.0, 0.99)], 0, 0.05, 0);
        // the tracked peak drifts; the other rises to just below the band
        for k in 1..100 {
            let l = 0.5 + 0.01 * k as f64;
            let r = s
                .update(&[c(-2.0, 1.04), c(l, 1.0)], k * MS, 0.05, 0)
                .unwrap();
            assert_eq!(r.goal.lambda_rad, l);
        }
        // R turns by π: the same physical peaks now sit at λ − π.
        s.shift_frame(core::f64::consts::PI);
        let l = wrap_angle(1.49 - core::f64::consts::PI);
        let r = s
            .update(
                &[c(wrap_angle(-2.0 - core::f64::consts::PI), 1.04), c(l, 1.0)],
                100 * MS,
                0.05,
                0,
            )
            .unwrap();
        assert_eq!(r.goal.lambda_rad, l);
    }

    #[test]
    fn a_vanished_peak_is_replaced_after_the_dwell_and_counted() {
        let mut s = PeakSelector::new();
        s.update(&[c(0.5, 1.0), c(-1.0, 0.9)], 0, 0.05, 0);
        // The tracked peak is gone; the only one left is far away and worse.
        for k in 1..=50 {
            let r = s.update(&[c(-1.0, 0.9)], k * MS, 0.05, 50 * MS).unwrap();
            assert!(!r.switched, "switched before the dwell at {k} ms");
            assert_eq!(r.goal.lambda_rad, 0.5, "the goal jumped at {k} ms");
        }
        let r = s.update(&[c(-1.0, 0.9)], 51 * MS, 0.05, 50 * MS).unwrap();
        assert!(r.switched);
        assert_eq!(r.goal.lambda_rad, -1.0);
        assert_eq!(s.switches(), 1);
    }

    #[test]
    fn a_peak_that_moves_less_than_the_match_bound_is_the_same_peak() {
        let mut s = PeakSelector::new();
        s.update(&[c(0.5, 1.0), c(-1.0, 0.9)], 0, 0.05, 0);
        let l = 0.5 + 0.9 * PEAK_MATCH_MAX_RAD;
        let r = s
            .update(&[c(l, 1.0), c(-1.0, 0.9)], MS, 0.05, 50 * MS)
            .unwrap();
        assert_eq!(r.goal.lambda_rad, l);
        assert!(!r.switched);
        assert_eq!(s.switches(), 0);
    }

    #[test]
    fn exact_ties_keep_the_tracked_peak_even_without_hysteresis() {
        let mut s = PeakSelector::new();
        s.update(&[c(0.5, 1.0)], 0, 0.0, 0);
        for k in 1..1000 {
            let r = s
                .update(&[c(-1.0, 1.0), c(0.5, 1.0)], k * MS, 0.0, 10 * MS)
                .unwrap();
            assert_eq!(r.goal.lambda_rad, 0.5, "flipped at {k} ms");
        }
        assert_eq!(s.switches(), 0);
        // strictly better with h = 0 still switches after the dwell
        for k in 1000..1011 {
            s.update(&[c(-1.0, 1.0 + 1e-9), c(0.5, 1.0)], k * MS, 0.0, 10 * MS);
        }
        assert_eq!(s.switches(), 1);
    }

    #[test]
    fn no_candidates_is_none() {
        let mut s = PeakSelector::new();
        assert!(s.update(&[], 0, 0.05, 0).is_none());
        assert!(s.update(&[c(0.0, f64::NAN)], 0, 0.05, 0).is_none());
    }
}
