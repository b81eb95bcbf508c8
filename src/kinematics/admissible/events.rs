//! The candidate arm angles where joints reach their limits (eq. 56,
//! Appendix D), sorted around the circle, and the arcs between them
//! classified by crossings.

use super::intervals::{JointBound, LimitSide, MAX_EVENTS};
use super::joint_fns::{JointFunctions, ATAN_JOINT};
use crate::kinematics::lanes::Lanes;
use core::f64::consts::PI;

impl JointFunctions {
    /// Classifies the arcs between the sorted candidates `ev` (arc i runs
    /// from `ev[i]` to `ev[i + 1]`, cyclically; `width` their widths) into
    /// `adm` by crossings: the joints are evaluated once, inside one arc,
    /// and each candidate after it toggles its own joint, since a joint
    /// crosses its limit at each root of its limit equation and nowhere
    /// else (a tangency gives a double root: two toggles). The arc is the
    /// one across ±π, whose joints `at_pi` holds (`outside_mask_doubt` at
    /// λ = π, computed before the candidates are known), unless a
    /// candidate lies within [`NARROW_ARC_RAD`] of ±π or a joint is in
    /// doubt at π (at a tangency to its limit, where rounding may lose the
    /// double root): then the widest arc, at its midpoint. Valid only
    /// without singular passes, where a joint jumps instead. Around the
    /// circle every joint must toggle an even number of times; if not (a
    /// root lost or gained to rounding) it returns false and `adm` is to
    /// be ignored. No alloc.
    #[inline(always)]
    pub(super) fn classify_by_crossings<L: Lanes>(
        &self,
        isa: L::Isa,
        ev: &[Event],
        width: &[f64],
        adm: &mut [bool],
        at_pi: (u8, bool),
    ) -> bool {
        let n = ev.len().min(width.len()).min(adm.len());
        if n == 0 {
            return false;
        }
        let next = |i: usize| if i + 1 < n { i + 1 } else { 0 };
        // λ = π lies inside the last arc (ev[n − 1] to ev[0] + 2π; λ of a
        // candidate is in [−π, π])
        let clear =
            (ev[0].lam + PI >= NARROW_ARC_RAD) & (PI - ev[n - 1].lam >= NARROW_ARC_RAD) & !at_pi.1;
        let (w0, start) = if clear {
            (n - 1, at_pi.0)
        } else {
            let mut w0 = 0;
            for i in 1..n {
                // a select, not a branch: which arc is widest varies from pose to pose
                w0 = core::hint::select_unpredictable(width[i] > width[w0], i, w0);
            }
            let (c, s) = arc_midpoint(&ev[w0], &ev[next(w0)], width[w0]);
            (w0, self.outside_mask::<L>(isa, c, s))
        };
        let mut out = start;
        let mut i = w0;
        for _ in 0..n {
            // An arc this narrow lies within the rounding of its ends' roots
            // (near a tangency, or where two joints reach limits together),
            // where the crossings' verdict and the midpoint's can differ:
            // the midpoint's is taken, as elsewhere in this module.
            adm[i] = if width[i] < NARROW_ARC_RAD {
                let (c, s) = arc_midpoint(&ev[i], &ev[next(i)], width[i]);
                self.outside_mask::<L>(isa, c, s) == 0
            } else {
                out == 0
            };
            i = next(i);
            out ^= 1u8 << (ev[i].bound.joint & 7);
        }
        out == start
    }

    /// The candidates into `out` (see [`sorted_by_lambda`]); returns their
    /// number.
    #[inline(always)]
    pub(super) fn events<L: Lanes>(&self, isa: L::Isa, out: &mut Candidates) -> usize {
        // Every limit equation a·sλ + b·cλ = d in a lane of its own, solved
        // in vectors of `L`: lanes 0..4 the atan joints' upper limits, 4..8
        // their lower ones, 8 and 9 the acos joints, 10 and 11 none (all
        // zero: no root). An atan joint's root is its limit only where
        // x·cos c0 + y·sin c0 > 0, a form p·(sλ, cλ, 1) per lane (at the
        // other root the angle is c0 + π); an acos lane has p = (0, 0, 1).
        const LN: usize = 12;
        let at = &self.atan;
        let (mut a, mut b, mut d) = ([0.0; LN], [0.0; LN], [0.0; LN]);
        let mut p = [[0.0; LN]; 3];
        for (side, sign) in [1.0, -1.0].into_iter().enumerate() {
            let mut g = 0;
            while g < 4 {
                debug_assert!(g + L::N <= 4 && 4 * side + g + L::N <= 8);
                // SAFETY: g + N ≤ 4 in the arrays read, 4·side + g + N ≤ 8
                // in those written (N divides 4: 1, 2 or 4 lanes).
                let ld = |v: &[f64; 4]| unsafe { L::load(isa, v.as_ptr().add(g), L::N) };
                // SAFETY: as above: lanes 4·side + g..4·side + g + N ≤ 8 < 12.
                let st = |v: L, to: &mut [f64; LN]| unsafe {
                    v.store(to.as_mut_ptr().add(4 * side + g), L::N)
                };
                // sin and cos of c0 = ±lim − off, by the angle-difference identities
                let sl = ld(&at.sin_lim).mul(L::splat(isa, sign));
                let (cl, so, co) = (ld(&at.cos_lim), ld(&at.sin_off), ld(&at.cos_off));
                let (sc, cc) = (sl.mul_add(co, cl.mul(so).neg()), cl.mul_add(co, sl.mul(so)));
                // atan2(y, x) = c0  ⇔  y cos c0 − x sin c0 = 0  ∧  x cos c0 + y sin c0 > 0
                let (x0, x1, x2) = (ld(&at.x[0]), ld(&at.x[1]), ld(&at.x[2]));
                let (y0, y1) = (ld(&at.y[0]), ld(&at.y[1]));
                st(y0.mul_add(cc, x0.mul(sc).neg()), &mut a);
                st(y1.mul_add(cc, x1.mul(sc).neg()), &mut b);
                st(x2.mul(sc), &mut d);
                st(x0.mul_add(cc, y0.mul(sc)), &mut p[0]);
                st(x1.mul_add(cc, y1.mul(sc)), &mut p[1]);
                st(x2.mul(cc), &mut p[2]);
                g += L::N;
            }
        }
        for (t, j) in (8..10).zip(&self.acos) {
            (a[t], b[t], d[t]) = (j.bs, j.bc, j.cos_lim - j.a);
            p[2][t] = 1.0;
        }
        // lanes with a limit: bit t
        let limited = at.limited
            | (at.limited << 4)
            | (((!self.acos[0].unlimited as u32) | ((!self.acos[1].unlimited as u32) << 1)) << 8);
        // both roots of each lane, and whether each is kept (bit t)
        let mut root = [[0.0; LN]; 4];
        let mut keep = [0u32; 2];
        let mut g = 0;
        while g < LN {
            debug_assert!(g + L::N <= LN);
            // SAFETY: g + N ≤ 12 (N divides 4, so 12): every lane read or
            // written is in the arrays.
            let ld = |v: &[f64; LN]| unsafe { L::load(isa, v.as_ptr().add(g), L::N) };
            let (a, b, d) = (ld(&a), ld(&b), ld(&d));
            let ([(c1, s1), (c2, s2)], ok) = solve_linear_trig_lanes(a, b, d);
            let (p0, p1, p2) = (ld(&p[0]), ld(&p[1]), ld(&p[2]));
            let zero = L::splat(isa, 0.0);
            keep[0] |= (ok & p0.mul_add(s1, p1.mul_add(c1, p2)).gt_mask(zero)) << g;
            keep[1] |= (ok & p0.mul_add(s2, p1.mul_add(c2, p2)).gt_mask(zero)) << g;
            for (k, v) in [c1, s1, c2, s2].into_iter().enumerate() {
                // SAFETY: as above.
                unsafe { v.store(root[k].as_mut_ptr().add(g), L::N) };
            }
            g += L::N;
        }
        let keep = [keep[0] & limited, keep[1] & limited];
        // Appended in joint order (upper, then lower limit), each root
        // written and kept only if it passes its tests, which go either way
        // from pose to pose (a branch on them mispredicts). At most 20
        // roots: out[n] is always in bounds.
        let mut n = 0;
        let mut push = |t: usize, bound: JointBound| {
            for r in 0..2 {
                let i = n.min(MAX_EVENTS - 1);
                (out.c[i], out.s[i], out.bound[i]) = (root[2 * r][t], root[2 * r + 1][t], bound);
                n += ((keep[r] >> t) & 1) as usize;
            }
        };
        for (j, &joint) in ATAN_JOINT.iter().enumerate() {
            for (t, side) in [(j, LimitSide::Upper), (j + 4, LimitSide::Lower)] {
                push(t, JointBound { joint, side });
            }
        }
        for (t, j) in (8..10).zip(&self.acos) {
            push(
                t,
                JointBound {
                    joint: j.joint,
                    side: j.side,
                },
            );
        }
        for (k, sp) in self.singular_pass.iter().enumerate() {
            let pair = if k == 0 { [1u8, 3] } else { [5, 7] };
            if let Some((c, s)) = *sp {
                if n < MAX_EVENTS && pair.iter().any(|&j| !self.unlimited[j as usize - 1]) {
                    (out.c[n], out.s[n]) = (c, s);
                    // relabelled from the adjacent inadmissible arc
                    out.bound[n] = JointBound {
                        joint: pair[1],
                        side: LimitSide::Upper,
                    };
                    out.singular |= 1 << n;
                    n += 1;
                }
            }
        }
        n
    }
}

/// A candidate λ where one joint reaches one of its limits, or where a
/// branch's q1, q3 or q5, q7 jump by π at a singular pass (`singular`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Event {
    pub(super) lam: f64,
    pub(super) c: f64,
    pub(super) s: f64,
    pub(super) bound: JointBound,
    pub(super) singular: bool,
}

impl Event {
    /// All-zero bits, so that arrays of it are set by plain vector stores.
    pub(super) const ZERO: Event = Event {
        lam: 0.0,
        c: 0.0,
        s: 0.0,
        bound: JointBound {
            joint: 0,
            side: LimitSide::Lower,
        },
        singular: false,
    };
}

/// Lanes of the candidates' vector loops in [`sorted_by_lambda`].
const EV_LANES: usize = 4;
/// [`MAX_EVENTS`] rounded up to whole vectors of [`EV_LANES`].
pub(super) const EV_PADDED: usize = MAX_EVENTS.div_ceil(EV_LANES) * EV_LANES;

/// The candidates as [`JointFunctions::events`] finds them, in arrays (so
/// that their λ are computed in whole vectors), unsorted. Slots from the
/// count on are unused.
pub(super) struct Candidates {
    /// cos λ.
    pub(super) c: [f64; EV_PADDED],
    /// sin λ.
    pub(super) s: [f64; EV_PADDED],
    /// The joint limit each one is a root of.
    pub(super) bound: [JointBound; EV_PADDED],
    /// Bit i set: candidate i is a singular pass.
    pub(super) singular: u32,
}

/// The candidates `raw[..n]` with λ filled in, sorted by λ into `out[..n]`
/// (returns `n`, at most [`MAX_EVENTS`]); equal λ keep their order, as in
/// a stable sort.
///
/// Without a branch that depends on the data: λ by the branch-free atan2
/// (the directions are unit vectors) in whole vectors, and each
/// candidate's place is its rank, the number of candidates before it in
/// (λ, index) order, counted by vector compares: a comparison sort's
/// branches would go either way from pose to pose. Slots of `raw` from `n`
/// on are read but ignored.
#[inline(always)]
pub(super) fn sorted_by_lambda(raw: &Candidates, n: usize, out: &mut [Event; MAX_EVENTS]) -> usize {
    let n = n.min(MAX_EVENTS);
    let chunks = n.div_ceil(EV_LANES);
    // λ, and +∞ beyond n, so that those slots rank after every candidate
    let mut key = [f64::INFINITY; EV_PADDED];
    for k in 0..chunks {
        for l in 0..EV_LANES {
            let i = k * EV_LANES + l;
            let lam = crate::kinematics::trig::atan2_nonzero_fma(raw.s[i], raw.c[i]);
            key[i] = if i < n { lam } else { f64::INFINITY };
        }
    }
    // rank[i] = #{j : (λ_j, j) < (λ_i, i)}, one candidate j at a time
    // against whole vectors of i; in f64, indices included, since LLVM
    // packs boolean lanes through scalar code
    let index: [f64; EV_PADDED] = core::array::from_fn(|i| i as f64);
    let mut rank = [0.0f64; EV_PADDED];
    for j in 0..n {
        let (kj, jf) = (key[j], j as f64);
        for k in 0..chunks {
            for l in 0..EV_LANES {
                let i = k * EV_LANES + l;
                let before = (kj < key[i]) | ((kj == key[i]) & (jf < index[i]));
                rank[i] += if before { 1.0 } else { 0.0 };
            }
        }
    }
    for i in 0..n {
        // The rank as an integer from the low mantissa bits of 2^52 + rank
        // (exact for 0 ≤ rank < 2^52), not by `as`, whose saturating
        // conversion to usize costs ~10 instructions here. The ranks are a
        // permutation of 0..n (no λ is NaN: the directions are finite); the
        // bound only keeps the index in range regardless.
        let r = ((rank[i] + 4_503_599_627_370_496.0).to_bits() & 0xff) as usize;
        out[r.min(MAX_EVENTS - 1)] = Event {
            lam: key[i],
            c: raw.c[i],
            s: raw.s[i],
            bound: raw.bound[i],
            singular: raw.singular & (1 << i) != 0,
        };
    }
    n
}

/// Arcs narrower than this \[rad\] are classified at their midpoint even
/// by crossings (see [`JointFunctions::classify_by_crossings`]).
pub(super) const NARROW_ARC_RAD: f64 = 1e-6;

/// The middle direction (cos, sin) of the arc of width `w` \[rad\] from
/// candidate `a` to candidate `b`: the normalized sum of their directions
/// (negated for arcs wider than π), no trigonometry except near w = π,
/// where that sum vanishes.
#[inline(always)]
pub(super) fn arc_midpoint(a: &Event, b: &Event, w: f64) -> (f64, f64) {
    let (sc, ss) = (a.c + b.c, a.s + b.s);
    let norm = (sc * sc + ss * ss).sqrt();
    if (w - PI).abs() > 1e-3 && norm > 1e-6 {
        let k = if w < PI { 1.0 / norm } else { -1.0 / norm };
        (sc * k, ss * k)
    } else {
        let (s, c) = crate::kinematics::trig::sin_cos(a.lam + 0.5 * w);
        (c, s)
    }
}

/// Roots (cos λ, sin λ) of `a·sin λ + b·cos λ = d` (equal at tangency) per
/// lane, and whether they exist (bit i for lane i); computed either way,
/// without a branch.
#[inline(always)]
fn solve_linear_trig_lanes<L: Lanes>(a: L, b: L, d: L) -> ([(L, L); 2], u32) {
    let isa = a.isa();
    let r2 = a.mul_add(a, b.mul(b));
    let disc = d.neg().mul_add(d, r2);
    let ok = r2.ge_mask(L::splat(isa, 1e-24)) & disc.ge_mask(L::splat(isa, 0.0));
    let k = disc.max(L::splat(isa, 0.0)).sqrt();
    let inv = L::splat(isa, 1.0).div(r2); // one division for the four quotients
    let (bd, ad) = (b.mul(d), a.mul(d));
    (
        [
            (a.mul_add(k, bd).mul(inv), b.neg().mul_add(k, ad).mul(inv)),
            (a.neg().mul_add(k, bd).mul(inv), b.mul_add(k, ad).mul(inv)),
        ],
        ok,
    )
}
