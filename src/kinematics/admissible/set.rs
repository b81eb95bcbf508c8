//! The admissible set of a pose (eqs. 49–59): the candidates' arcs merged
//! into maximal intervals, on the widest vector lanes the CPU has.

use super::events::{arc_midpoint, sorted_by_lambda, Candidates, Event, EV_PADDED};
use super::intervals::{
    below, AdmissibleSet, ArmAngleInterval, JointBound, PositionLimits, MAX_EVENTS,
};
use super::joint_fns::JointFunctions;
use crate::kinematics::elbow::{elbow_triangle, ElbowTriangle};
use crate::kinematics::error::KinError;
use crate::kinematics::ik::Branch;
#[cfg(target_arch = "x86_64")]
use crate::kinematics::lanes::{Avx2Fma, Avx512, V4};
use crate::kinematics::lanes::{Lanes, Portable};
use crate::kinematics::robot::RobotModel;
use crate::kinematics::tsp::{ParamTrig, TaskParams};
use core::f64::consts::PI;

/// The admissible set 𝒜 of eq. 50 for pose p on `branch`, with every limit
/// tightened by `margin_rad` ≥ 0.
///
/// Errors: [`KinError::OutOfReach`] / [`KinError::TooClose`] if r_ref has no
/// elbow triangle, [`KinError::ElbowLimit`] if |q4| exceeds its limit
/// (eqs. 52–53), [`KinError::NonFinite`]. An empty set is `Ok` and
/// [`AdmissibleSet::is_empty`]. No alloc.
pub fn admissible_set(
    robot: &RobotModel,
    p: &TaskParams,
    branch: Branch,
    margin_rad: f64,
) -> Result<AdmissibleSet, KinError> {
    if !(p.is_finite() && margin_rad.is_finite()) {
        return Err(KinError::NonFinite);
    }
    let tri = elbow_triangle(robot, p.r_ref_m)?;
    Ok(admissible_set_with(robot, p, &tri, branch, margin_rad)?.0)
}

/// As [`admissible_set`] with a precomputed triangle; also returns the joint
/// functions for reuse. No alloc.
pub fn admissible_set_with(
    robot: &RobotModel,
    p: &TaskParams,
    tri: &ElbowTriangle,
    branch: Branch,
    margin_rad: f64,
) -> Result<(AdmissibleSet, JointFunctions), KinError> {
    admissible_set_prepared(
        &PositionLimits::new(robot, margin_rad),
        p,
        &p.trig(),
        tri,
        branch,
    )
}

/// As [`admissible_set_with`], from prepared limits and the sines and
/// cosines of p's angles (see [`JointFunctions::from_parts`]): the form for
/// a control cycle. Runs as AVX-512 or AVX2 code (with FMA) when the CPU
/// has it (detected at run time), else portable code, with the same
/// results bit for bit (the fused operations are explicit `mul_add`s,
/// which libm computes in the portable build). No alloc.
#[inline]
pub fn admissible_set_prepared(
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
) -> Result<(AdmissibleSet, JointFunctions), KinError> {
    let mut set = AdmissibleSet::default();
    let mut jf = JointFunctions::ZERO;
    admissible_set_into(limits, p, trig, tri, branch, &mut set, &mut jf)?;
    Ok((set, jf))
}

/// As [`admissible_set_prepared`], written into `set` and `jf` instead of
/// returned, so that a caller with its own storage (a control loop) gets the
/// ~0.8 kB result without a copy (a returned one is copied twice, by
/// library calls). `jf` may hold any joint functions (from an earlier call,
/// or [`JointFunctions::new`]); it is overwritten. On `Err`, `set` is empty
/// and `jf` is unchanged. No alloc.
pub fn admissible_set_into(
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf: &mut JointFunctions,
) -> Result<(), KinError> {
    #[cfg(target_arch = "x86_64")]
    {
        if let Some(isa) = Avx512::detect() {
            // SAFETY: `isa` exists, so detection found AVX-512F, AVX2 and
            // FMA, the features `admissible_set_avx512` is compiled with.
            return unsafe { admissible_set_avx512(isa, limits, p, trig, tri, branch, set, jf) };
        }
        if let Some(isa) = Avx2Fma::detect() {
            // SAFETY: `isa` exists, so detection found AVX2 and FMA, the
            // features `admissible_set_avx2` is compiled with.
            return unsafe { admissible_set_avx2(isa, limits, p, trig, tri, branch, set, jf) };
        }
    }
    admissible_set_lanes::<true, f64>(Portable, limits, p, trig, tri, branch, set, jf)
}

// Compiled per target so that the joints' tests and limit equations and
// the candidates' atan2 run as vector code (in four lanes with AVX-512 too:
// the joints' vectors hold four values).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub(super) fn admissible_set_avx512(
    isa: Avx512,
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf: &mut JointFunctions,
) -> Result<(), KinError> {
    admissible_set_lanes::<true, V4>(isa.avx2_fma(), limits, p, trig, tri, branch, set, jf)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub(super) fn admissible_set_avx2(
    isa: Avx2Fma,
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf: &mut JointFunctions,
) -> Result<(), KinError> {
    admissible_set_lanes::<true, V4>(isa, limits, p, trig, tri, branch, set, jf)
}

/// The admissible set, the joints' vector work in lanes of `L`, whose
/// token `isa` proves the CPU runs them (vector code inside a function
/// compiled with `L`'s features; `f64` is the portable code). `CROSSINGS`
/// = false classifies every arc at its midpoint (the reference of the
/// default, by crossings, in tests).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn admissible_set_lanes<const CROSSINGS: bool, L: Lanes>(
    isa: L::Isa,
    limits: &PositionLimits,
    p: &TaskParams,
    trig: &ParamTrig,
    tri: &ElbowTriangle,
    branch: Branch,
    set: &mut AdmissibleSet,
    jf_out: &mut JointFunctions,
) -> Result<(), KinError> {
    set.clear();
    if !limits.unlimited[3] && tri.q4_abs_rad > limits.lim_rad[3] {
        return Err(KinError::ElbowLimit);
    }
    *jf_out = JointFunctions::from_parts(limits, p, trig, tri, branch);
    let jf = &*jf_out;
    // the joints at λ = π, for the crossings: independent of the
    // candidates, so it runs alongside their search and sort
    let at_pi = jf.outside_mask_doubt::<L>(isa, -1.0, 0.0);
    // (initialized by plain vector stores; only the slots that `events`
    // fills are used)
    let mut raw = Candidates {
        c: [0.0; EV_PADDED],
        s: [0.0; EV_PADDED],
        bound: [Event::ZERO.bound; EV_PADDED],
        singular: 0,
    };
    let n = jf.events::<L>(isa, &mut raw);
    let mut ev = [Event::ZERO; MAX_EVENTS];
    let n = sorted_by_lambda(&raw, n, &mut ev);
    let ev = &ev[..n];
    if ev.is_empty() {
        if jf.admissible_at(1.0, 0.0) {
            *set = AdmissibleSet::full_circle();
        }
        return Ok(());
    }
    // Arcs between consecutive candidates (cyclic); arc i runs ev[i] → ev[i+1].
    let mut width = [0.0; MAX_EVENTS];
    for i in 0..n {
        width[i] = if i + 1 < n {
            ev[i + 1].lam - ev[i].lam
        } else {
            ev[0].lam + 2.0 * PI - ev[i].lam
        };
    }
    let mut adm = [false; MAX_EVENTS];
    let (mut mid_c, mut mid_s) = ([0.0; MAX_EVENTS], [0.0; MAX_EVENTS]);
    let singular = jf.singular_pass.iter().any(Option::is_some);
    // By crossings (one evaluation of the joints), else, at a singular pass
    // or if the crossings do not add up, each arc at its midpoint.
    if !CROSSINGS
        || singular
        || !jf.classify_by_crossings::<L>(isa, ev, &width[..n], &mut adm[..n], at_pi)
    {
        for i in 0..n {
            let b = if i + 1 < n { &ev[i + 1] } else { &ev[0] };
            (mid_c[i], mid_s[i]) = arc_midpoint(&ev[i], b, width[i]);
        }
        for i in 0..n {
            adm[i] = jf.admissible_at(mid_c[i], mid_s[i]);
        }
    }
    // Zero-width arcs (coincident candidates) neither split nor extend an interval.
    const ZERO_WIDTH: f64 = 1e-14;
    let real = |i: usize| width[i] > ZERO_WIDTH;
    let Some(start) = (0..n).find(|&i| real(i) && !adm[i]) else {
        *set = AdmissibleSet::full_circle();
        return Ok(());
    };
    // Walk once around from the first inadmissible arc; the walk ends on that
    // arc again, which closes the last open run.
    // An end at a singular pass takes the label of the joint that the
    // jump puts beyond its limit, seen at the adjacent inadmissible arc.
    let label = |e: &Event, bad_arc: usize| {
        if e.singular {
            jf.first_violation(mid_c[bad_arc], mid_s[bad_arc])
                .unwrap_or(e.bound)
        } else {
            e.bound
        }
    };
    let mut run_lo: Option<(f64, JointBound, [f64; 2])> = None;
    let mut last_bad = start;
    for step in 1..=n {
        let idx = start + step;
        let i = below(idx, n);
        if !real(i) {
            continue;
        }
        let lam = ev[i].lam + if idx >= n { 2.0 * PI } else { 0.0 };
        if adm[i] {
            if run_lo.is_none() {
                run_lo = Some((lam, label(&ev[i], last_bad), [ev[i].c, ev[i].s]));
            }
        } else {
            last_bad = i;
            if let Some((lo, lo_b, lo_cs)) = run_lo.take() {
                set.push(make_interval(
                    (lo, lo_b, lo_cs),
                    (lam, label(&ev[i], i), [ev[i].c, ev[i].s]),
                ));
            }
        }
    }
    let k = set.len as usize;
    let iv = &mut set.intervals[..k];
    for i in 1..k {
        let mut j = i;
        while j > 0 && iv[j - 1].lo_rad > iv[j].lo_rad {
            iv.swap(j - 1, j);
            j -= 1;
        }
    }
    Ok(())
}

/// An interval from its ends: (λ, bound, (cos λ, sin λ)) each.
fn make_interval(
    (lo, lo_b, lo_cs): (f64, JointBound, [f64; 2]),
    (hi, hi_b, hi_cs): (f64, JointBound, [f64; 2]),
) -> ArmAngleInterval {
    // normalize lo into [−π, π), keep the width
    let w = hi - lo;
    let mut l = lo;
    while l >= PI {
        l -= 2.0 * PI;
    }
    while l < -PI {
        l += 2.0 * PI;
    }
    ArmAngleInterval {
        lo_rad: l,
        hi_rad: l + w,
        lo_bound: Some(lo_b),
        hi_bound: Some(hi_b),
        ends_cs: [lo_cs, hi_cs],
    }
}
