//! Admissible arm-angle intervals from the joint limits (Sec. 3.5, eqs. 49–59,
//! Appendices C and D).
//!
//! Joint 4 bounds r_ref (eqs. 51–53). For the other six, each joint is, along
//! the self-motion of a fixed pose and branch, one of two closed forms in
//! u = (cos λ, sin λ) (Appendix B):
//! - q2, q6: `|q| = acos(a + b_c·cλ + b_s·sλ)` (eqs. A10, A14);
//! - q1, q3, q5, q7: `q = off + atan2(y(u), x(u))` with x, y affine in u
//!   (eqs. A2, A4, A6, A8; `off` holds γ_ref or ψ_EE and the π's of eq. 29).
//!
//! Setting q = ±q^max turns either form into one equation
//! `a·sin λ + b·cos λ = d`, solved in closed form for its (at most) two
//! roots, which are the candidates λ_i^lim of eq. 56 (≤ 4 per atan joint,
//! 2 per acos joint, 20 in all). Two more candidates, not in the paper, are
//! the arm angles where the self-motion passes exactly through the shoulder
//! or wrist singularity (min |q2| = |β_ref − θ_S| or min |q6| = |β_EE − θ_W|
//! is 0): there a fixed branch's q1, q3 (q5, q7) jump by π, which can take
//! a joint beyond its limit without any root. Appendix D's printed
//! expressions are partly unreadable; these are re-derived from Appendix B and tested against
//! dense brute-force sampling. Instead of the derivative-sign test of
//! eq. 57, the arcs between consecutive candidates are classified by
//! crossings: the joints are evaluated once, at λ = π (a few
//! multiplications and one square root per joint, no inverse trigonometry,
//! in vector lanes, before the candidates are known; inside the widest arc
//! instead if a candidate or a joint's limit is too near π), and each
//! candidate toggles its own joint, since a joint crosses its limit at each
//! root of its limit equation and nowhere else.
//! At a singular pass, or where the toggles do not add up around the circle
//! (a root lost or gained to rounding), every arc is classified at its
//! midpoint instead, as are arcs narrower than the roots' rounding; that is
//! exact, since no joint crosses a limit inside an arc, and it stays right
//! at the shoulder and wrist singularities (q2 = 0, q6 = 0), where eq. 57's
//! derivatives do not exist. Both give the same sets (tested). Admissible
//! arcs are merged into maximal intervals (eq. 59), each end labelled with
//! the joint limit that bounds it.
//!
//! Files: `intervals` (the interval and set types and the position
//! limits), `joint_fns` (the joint functions of λ, their derivatives and
//! limit tests), `events` (the candidates and the classification of the
//! arcs by crossings) and `set` (the admissible set of a pose).

mod events;
mod intervals;
mod joint_fns;
mod set;
#[cfg(test)]
mod tests;

pub(crate) use intervals::below;
pub use intervals::{
    AdmissibleSet, ArmAngleInterval, JointBound, LimitSide, PositionLimits, MAX_INTERVALS,
    SINGULAR_DERIVATIVE,
};
pub use joint_fns::JointFunctions;
pub use set::{admissible_set, admissible_set_into, admissible_set_prepared, admissible_set_with};
