//! The step along the path and of λ inside the joint limits, and the
//! joint-space move to a target that jumped.

use super::state::{
    joint_diff, Lookahead, PathFollower, Realized, ACCEL_RELAXATIONS, BLOCKED_AFTER_CYCLES,
    CATCH_UP_TIME_S, CURVATURE_SHARE, LAMBDA_ACCEL_BOUND_RAD_S2, LAMBDA_RATE_BOUND_RAD_S,
    LINEARIZATION_ITERATIONS, LOOKAHEAD_MIN_M, PATH_DECEL_MAX_M_S2, PATH_DECEL_SHARE,
    PATH_SPEED_MAX_M_S, PLAN_POSITION_MARGIN_RAD, PROBE_MIN_M, REST_STEP_RAD,
};

use crate::control::motion::{LimitKind, Step, StepProblem};
use crate::control::reposition::JointMove;
use crate::control::{HoldReason, Limiter, TrackingMode, TuningParams};
use crate::kinematics::fk::elbow_position_base_m;
use crate::kinematics::{ik, project_with_triangle, Branch, Joints, RobotModel, SweepGrid};
use nalgebra::{Isometry3, Vector3};

/// The λ step the filter asks for, and the window λ may step in this cycle.
#[derive(Clone, Copy, Debug)]
struct LambdaWish {
    /// λ after the filter's step \[rad\].
    next_rad: f64,
    /// The filter's acceleration cap \[rad/s²\].
    accel_cap_rad_s2: f64,
    /// The step's window \[rad\]: the rate and acceleration bounds, narrowed
    /// by the braking reserves before the admissible interval's ends.
    lo_rad: f64,
    hi_rad: f64,
}

/// The first-order model of one step: q(s + Δs, λ + Δλ) ≈ q + a·Δs + b·Δλ.
#[derive(Clone, Copy, Debug)]
struct Slopes {
    /// ∂q/∂s with the elbow held \[rad/m\].
    a: Joints,
    /// ∂q/∂λ \[rad/rad\].
    b: Joints,
    /// Whether the path ahead had a configuration.
    reachable_ahead: bool,
}

/// The speed along the path that the step aims at.
#[derive(Clone, Copy, Debug)]
struct SpeedPlan {
    /// The λ rate per path length that moves the joints least \[rad/m\].
    kappa_rad_m: f64,
    /// The schedule's speed with its catch-up \[m/s\].
    sched_m_s: f64,
    /// The braking reserves' cap \[m/s\], and whether an unreachable point
    /// ahead set it.
    cap_m_s: f64,
    cap_limiter: Limiter,
    /// The wanted Δs \[m\].
    ds_want_m: f64,
}

/// What the step problem is solved for: the wanted Δs, Δλ and κ.
#[derive(Clone, Copy, Debug)]
struct Want {
    ds_m: f64,
    dlambda_rad: f64,
    kappa_rad_m: f64,
}

/// The step problem of a cycle with what built its bands.
struct Problem {
    prob: StepProblem,
    kinds: [(LimitKind, LimitKind); 7],
    slopes: Slopes,
    /// The path configuration's offset from the command \[rad\].
    e_rad: Joints,
    want: Want,
}

/// The geometry a cycle's steps are realized with.
#[derive(Clone, Copy)]
struct Realizer<'a> {
    robot: &'a RobotModel,
    elbow_base_m: Vector3<f64>,
    branch: Branch,
}

impl PathFollower {
    /// Moves along the path and in the null space by one step; see
    /// [`crate::control::motion`]. `moving`: whether progress along the path is
    /// wanted (false while holding: brake on the path). No alloc.
    pub(super) fn advance(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        now_ns: i64,
        moving: bool,
        branch: Branch,
    ) -> Result<(), HoldReason> {
        let dt = self.safety.cycle_period_s;
        if self.p_cur.is_none() {
            // The start pose had no projection (a singular start): wait for
            // a configuration with one.
            return Err(HoldReason::Unreachable(
                crate::kinematics::KinError::NonFinite,
            ));
        }
        let s = self.s_m;
        let end = self.path.end_m();
        let room = (end - s).max(0.0);
        let (s_nom, v_nom) = self.schedule_pace(now_ns, dt);
        let v_probe = if moving { v_nom.max(0.0) } else { 0.0 };
        let mut wish = self.lambda_wish(tuning, moving, dt);
        let geo = Realizer {
            robot,
            elbow_base_m: elbow_position_base_m(robot, &self.q_path),
            branch,
        };
        let slopes = self.slopes(&geo, room, v_probe, dt);
        self.reserve_interval_ends(&slopes.b, &mut wish, dt);
        let plan = self.speed_plan(&geo, &slopes, s_nom, v_nom, moving, dt);

        // The step problem, relaxing the acceleration bands only if needed.
        let e_rad = joint_diff(&self.q_path, &self.q_cmd);
        let mut kinds = [(LimitKind::Velocity, LimitKind::Velocity); 7];
        let mut pb = Problem {
            prob: StepProblem {
                bands: self.bands(&slopes.a, &slopes.b, &e_rad, 1.0, &mut kinds),
                ds_max_m: if slopes.reachable_ahead { room } else { 0.0 },
                dlambda_rad: (wish.lo_rad, wish.hi_rad),
            },
            kinds,
            slopes,
            e_rad,
            want: Want {
                ds_m: plan.ds_want_m,
                dlambda_rad: (wish.next_rad - self.lambda_rad).clamp(wish.lo_rad, wish.hi_rad),
                kappa_rad_m: plan.kappa_rad_m,
            },
        };
        let step = match pb.solve() {
            Some(step) => Some(step),
            None => self.solve_relaxed(&mut pb, false),
        };
        let Some(step) = step else {
            // Not even velocity and position fit: the command stays at the
            // path's configuration and the safety net walks it there.
            self.stats.infeasible_cycles += 1;
            self.ds_prev_m = 0.0;
            self.dlambda_prev_rad = 0.0;
            self.lambda_filter.set_rate(0.0, 0.0);
            self.lambda_goal_rate_prev = 0.0;
            return Ok(());
        };
        let Some(real) = self.realize(robot, &geo.elbow_base_m, &step, branch) else {
            self.stats.ik_failures += 1;
            self.ds_prev_m = 0.0;
            return Ok(());
        };
        let (step, real) = self.refine_step(&geo, &mut pb, step, real);
        let s_new = s + step.ds_m;
        self.commit_step(
            robot,
            grid,
            tuning,
            now_ns,
            branch,
            &step,
            real,
            &wish,
            plan.kappa_rad_m,
            s_new,
        );
        self.report_motion(moving, end - s_new, &pb, &step, &plan);
        Ok(())
    }

    /// The path length the target's schedule asks for now \[m\], and its
    /// speed \[m/s\] averaged over one stream period (the piecewise-linear
    /// schedule's speed steps at every sample).
    fn schedule_pace(&self, now_ns: i64, dt: f64) -> (f64, f64) {
        let t_s = now_ns.saturating_sub(self.origin_ns) as f64 * 1e-9 - self.schedule_delay_s();
        let (s_nom, _) = self.path.nominal_at(t_s);
        let half = 0.5 * self.stream_period_s.max(dt);
        let v_nom = (self.path.nominal_at(t_s + half).0 - self.path.nominal_at(t_s - half).0)
            / (2.0 * half);
        (s_nom, v_nom)
    }

    /// The wanted λ step: toward the goal, or to rest while holding, by the
    /// λ filter within the swing caps; and the window of the rate and
    /// acceleration bounds around the last step.
    fn lambda_wish(&mut self, tuning: &TuningParams, moving: bool, dt: f64) -> LambdaWish {
        let v_l = self.lambda_goal_rate_prev;
        let a_l = tuning.lambda_accel_max_rad_s2;
        let lambda_target = if moving {
            self.lambda_goal_rad
        } else {
            self.lambda_rad + v_l * v_l.abs() / (2.0 * a_l)
        };
        let (rate_cap, accel_cap, jerk_cap) = self.swing_caps(self.lambda_rad, tuning);
        let next_rad = self.lambda_filter.step(
            self.lambda_rad,
            lambda_target,
            rate_cap,
            accel_cap,
            jerk_cap,
        );
        let dl_max = LAMBDA_RATE_BOUND_RAD_S * dt;
        let dl_acc = LAMBDA_ACCEL_BOUND_RAD_S2 * dt * dt;
        LambdaWish {
            next_rad,
            accel_cap_rad_s2: accel_cap,
            lo_rad: (self.dlambda_prev_rad - dl_acc).max(-dl_max),
            hi_rad: (self.dlambda_prev_rad + dl_acc).min(dl_max),
        }
    }

    /// ∂q/∂s with the elbow held, and ∂q/∂λ, at the current path point.
    fn slopes(&self, geo: &Realizer<'_>, room: f64, v_probe: f64, dt: f64) -> Slopes {
        // Probe over about the step to come (the last one), so that the
        // difference quotient is the step's own slope.
        let h = if self.ds_prev_m > PROBE_MIN_M {
            self.ds_prev_m
        } else {
            (v_probe * dt).max(PROBE_MIN_M)
        }
        .min(room);
        // ∂q/∂λ at the middle of the expected λ step; A2 and A6 are given
        // as derivatives of |q|.
        let [d1, d2, _] = self.joint_fns.lambda_derivatives(self.lambda_rad);
        let half_step = 0.5 * self.dlambda_prev_rad;
        let b = Joints::from_fn(|i, _| {
            let d = d1[i] + d2[i] * half_step;
            if i == 1 || i == 5 {
                d * if self.q_path[i] < 0.0 { -1.0 } else { 1.0 }
            } else {
                d
            }
        });
        // ∂q/∂s from repeating the last step (the model then passes exactly
        // through it, cross terms included: steps change little from cycle
        // to cycle), or, from rest, from a probe with the elbow held.
        let mut a = Joints::zeros();
        let mut reachable_ahead = true;
        let repeat = Step {
            ds_m: self.ds_prev_m,
            dlambda_rad: self.dlambda_prev_rad,
        };
        if self.ds_prev_m > PROBE_MIN_M && self.ds_prev_m <= room {
            match self.realize(geo.robot, &geo.elbow_base_m, &repeat, geo.branch) {
                Some(r) => {
                    a = (joint_diff(&r.q, &self.q_path) - b * self.dlambda_prev_rad)
                        / self.ds_prev_m
                }
                None => reachable_ahead = false,
            }
        } else if h > 1e-12 {
            match self.config_at(geo.robot, self.s_m + h, &geo.elbow_base_m, geo.branch) {
                Some(q) => a = joint_diff(&q, &self.q_path) / h,
                None => reachable_ahead = false,
            }
        }
        Slopes {
            a,
            b,
            reachable_ahead,
        }
    }

    /// The admissible interval's ends (closed form) seen coming: narrows
    /// the λ window so that λ can still stop before them at a share of the
    /// deceleration every joint allows (where a joint's ∂q/∂λ vanishes at
    /// its extreme, its own band alone would see the limit too late).
    fn reserve_interval_ends(&self, b: &Joints, wish: &mut LambdaWish, dt: f64) {
        let Some(iv) = self
            .adm_set
            .containing(self.lambda_rad)
            .and_then(|i| self.adm_set.intervals().get(i).copied())
            .filter(|iv| !iv.is_full_circle())
        else {
            return;
        };
        let l = iv.unwrap_into(self.lambda_rad).unwrap_or(self.lambda_rad);
        let mut alpha = f64::INFINITY;
        for i in 0..7 {
            if b[i].abs() > 1e-9 {
                alpha = alpha.min(self.a_max_rad_s2[i] / b[i].abs());
            }
        }
        let alpha = (self.shares.braking * alpha).min(LAMBDA_ACCEL_BOUND_RAD_S2);
        let reserve = |d: f64| {
            let d = (d - PLAN_POSITION_MARGIN_RAD).max(0.0);
            d.min(dt * alpha * ((dt * dt + 2.0 * d / alpha).sqrt() - dt))
        };
        wish.hi_rad = wish.hi_rad.min(reserve(iv.hi_rad - l)).max(wish.lo_rad);
        wish.lo_rad = wish.lo_rad.max(-reserve(l - iv.lo_rad)).min(wish.hi_rad);
    }

    /// The speed the step aims at: the schedule's with a catch-up, capped
    /// by braking reserves before the end of the known path and before
    /// look-ahead points the joints must pass more slowly, by the slaved
    /// motion at a position limit and by the joints' acceleration along the
    /// path's curvature. Evaluates one look-ahead point.
    fn speed_plan(
        &mut self,
        geo: &Realizer<'_>,
        slopes: &Slopes,
        s_nom: f64,
        v_nom: f64,
        moving: bool,
        dt: f64,
    ) -> SpeedPlan {
        let s = self.s_m;
        let room = (self.path.end_m() - s).max(0.0);
        // Estimated along the joint motion per path length with the λ rate
        // that makes it least (velocity-weighted), which the step problem
        // can always choose.
        let kappa = self.least_motion_lambda_rate(&slopes.a, &slopes.b);
        let a_eff = slopes.a + slopes.b * kappa;
        let mut decel = PATH_DECEL_MAX_M_S2;
        for i in 0..7 {
            if a_eff[i].abs() > 1e-9 {
                decel = decel.min(PATH_DECEL_SHARE * self.a_max_rad_s2[i] / a_eff[i].abs());
            }
        }
        let speed_now = self.ds_prev_m / dt;
        // The schedule's speed plus a catch-up that arrives in finite time
        // (as fast as the braking reserve allows, not exponentially).
        let behind = s_nom - s;
        let catch_up = if behind > 0.0 {
            (2.0 * decel * behind)
                .sqrt()
                .min(behind / dt)
                .max(behind / CATCH_UP_TIME_S)
        } else {
            behind / CATCH_UP_TIME_S
        };
        let speed_sched = if moving {
            (v_nom + catch_up).clamp(0.0, PATH_SPEED_MAX_M_S)
        } else {
            0.0
        };
        if moving && slopes.reachable_ahead {
            self.update_lookahead(
                geo.robot,
                geo.branch,
                &geo.elbow_base_m,
                &slopes.b,
                speed_now.max(speed_sched),
                decel,
            );
        }
        let (slide_cap, decel) = self.slide_cap(slopes, kappa, speed_now, decel);
        // the fastest speed from which a stop within `d` is possible in
        // whole cycles at `decel`
        let stop_speed = |d: f64| decel * ((dt * dt + 2.0 * d.max(0.0) / decel).sqrt() - dt);
        let v_limit = (speed_now + 2.0 * decel * dt).min(PATH_SPEED_MAX_M_S);
        let mut speed_cap = stop_speed(room)
            .min(self.path.speed_cap_m_s(s, decel, v_limit))
            .min(slide_cap);
        // The joints' acceleration along the path's curvature: ṡ²·|∂a/∂s|.
        if let Some(a_prev) = self.a_prev.filter(|_| self.ds_prev_m > 1e-7) {
            let curv = (a_eff - a_prev) / self.ds_prev_m;
            for i in 0..7 {
                if curv[i].abs() > 1e-9 {
                    speed_cap = speed_cap
                        .min((CURVATURE_SHARE * self.a_max_rad_s2[i] / curv[i].abs()).sqrt());
                }
            }
        }
        self.a_prev = Some(a_eff);
        let mut cap_limiter = Limiter::None;
        for la in self.lookahead.iter().filter(|l| l.valid && l.s_m > s) {
            let cap = la.speed_max_m_s + stop_speed(la.s_m - s);
            if cap < speed_cap {
                speed_cap = cap;
                cap_limiter = if la.speed_max_m_s > 0.0 {
                    Limiter::None
                } else {
                    Limiter::Unreachable
                };
            }
        }
        // The wanted speed changes no faster than the path can decelerate
        // (a new sample raises the braking reserve's cap in a step).
        let speed_want = speed_sched.min(speed_now + 2.0 * decel * dt).min(speed_cap);
        SpeedPlan {
            kappa_rad_m: kappa,
            sched_m_s: speed_sched,
            cap_m_s: speed_cap,
            cap_limiter,
            ds_want_m: speed_want.max(0.0) * dt,
        }
    }

    /// A joint that the path drives into its position limit slaves λ to the
    /// path there (Δλ = −a_j/b_j·Δs keeps it at the limit), so every joint's
    /// motion per path length grows: arrive no faster than that slaved
    /// motion allows, and brake gently once on it. Returns the speed cap
    /// \[m/s\] and the path deceleration \[m/s²\] to plan with.
    fn slide_cap(&self, slopes: &Slopes, kappa: f64, speed_now: f64, decel: f64) -> (f64, f64) {
        let (a, b) = (&slopes.a, &slopes.b);
        let mut decel_out = decel;
        let mut slide_cap = f64::INFINITY;
        let slide_horizon = 1.5 * speed_now * speed_now / (2.0 * decel) + LOOKAHEAD_MIN_M;
        for j in 0..7 {
            let push = a[j] + b[j] * kappa;
            if push.abs() < 1e-9 || b[j].abs() < 1e-6 {
                continue;
            }
            let (lo, hi) = self.q_range_rad[j];
            let room_j = if push > 0.0 {
                hi - self.q_cmd[j]
            } else {
                self.q_cmd[j] - lo
            }
            .max(0.0);
            let dist_s = room_j / push.abs();
            if dist_s > slide_horizon {
                continue;
            }
            let k_slide = -a[j] / b[j];
            let mut v_sl = (0.5 * LAMBDA_RATE_BOUND_RAD_S / k_slide.abs()).min(PATH_SPEED_MAX_M_S);
            let mut d_sl = PATH_DECEL_MAX_M_S2;
            for i in 0..7 {
                let ai = a[i] + b[i] * k_slide;
                if ai.abs() > 1e-9 {
                    v_sl = v_sl.min(self.shares.velocity * self.v_max_rad_s[i] / ai.abs());
                    d_sl = d_sl.min(PATH_DECEL_SHARE * self.a_max_rad_s2[i] / ai.abs());
                }
            }
            slide_cap = slide_cap.min((v_sl * v_sl + 2.0 * decel_out * dist_s).sqrt());
            if dist_s <= 1e-9 {
                decel_out = decel_out.min(d_sl);
            }
        }
        (slide_cap, decel_out)
    }

    /// Solves with the acceleration bands relaxed step by step; with
    /// `keep_slopes`, only the bands' bounds are renewed (the slopes stay
    /// corrected). Counts a relaxed cycle when one fits.
    fn solve_relaxed(&mut self, pb: &mut Problem, keep_slopes: bool) -> Option<Step> {
        for f in ACCEL_RELAXATIONS {
            let fresh = self.bands(&pb.slopes.a, &pb.slopes.b, &pb.e_rad, f, &mut pb.kinds);
            if keep_slopes {
                for (bd, fr) in pb.prob.bands.iter_mut().zip(fresh.iter()) {
                    bd.lo = fr.lo;
                    bd.hi = fr.hi;
                }
            } else {
                pb.prob.bands = fresh;
            }
            if let Some(step) = pb.solve() {
                self.stats.accel_relaxed_cycles += 1;
                return Some(step);
            }
        }
        None
    }

    /// Where the step's real joint motion leaves a band (the
    /// linearization's second-order error), corrects the slopes from it and
    /// solves once more, up to [`LINEARIZATION_ITERATIONS`] times.
    fn refine_step(
        &mut self,
        geo: &Realizer<'_>,
        pb: &mut Problem,
        mut step: Step,
        mut real: Realized,
    ) -> (Step, Realized) {
        for _ in 0..LINEARIZATION_ITERATIONS {
            let act = joint_diff(&real.q, &self.q_path);
            let missed = pb.prob.bands.iter().enumerate().any(|(i, bd)| {
                let tol = 1e-3 * (bd.hi - bd.lo).abs();
                act[i] < bd.lo - tol || act[i] > bd.hi + tol
            });
            if !missed {
                break;
            }
            self.stats.step_corrections += 1;
            for (i, bd) in pb.prob.bands.iter_mut().enumerate() {
                // secant update: the error shared by the two slopes in
                // proportion to their parts of the step
                let (ax, by) = (bd.a * step.ds_m, bd.b * step.dlambda_rad);
                let err = act[i] - ax - by;
                let wsum = ax.abs() + by.abs();
                if wsum > 0.0 {
                    if step.ds_m > 1e-12 {
                        bd.a += err * (ax.abs() / wsum) / step.ds_m;
                    }
                    if step.dlambda_rad.abs() > 1e-15 {
                        bd.b += err * (by.abs() / wsum) / step.dlambda_rad;
                    }
                }
            }
            // the corrected slopes may leave no step within the planned
            // shares: relax as for the first solve, keeping the slopes
            let st2 = match pb.solve() {
                Some(st) => Some(st),
                None => self.solve_relaxed(pb, true),
            };
            let Some(st2) = st2 else {
                break;
            };
            let Some(r2) = self.realize(geo.robot, &geo.elbow_base_m, &st2, geo.branch) else {
                break;
            };
            step = st2;
            real = r2;
        }
        (step, real)
    }

    /// Takes the step: the new path point, configuration and arm angle,
    /// the λ filter's state, and the goal there.
    #[allow(clippy::too_many_arguments)]
    fn commit_step(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        now_ns: i64,
        branch: Branch,
        step: &Step,
        real: Realized,
        wish: &LambdaWish,
        kappa: f64,
        s_new: f64,
    ) {
        let dt = self.safety.cycle_period_s;
        let Realized {
            p: p_new,
            trig,
            tri,
            lambda: lambda_new,
            q: q_new,
        } = real;
        // The follower shapes the goal-seeking part of λ's motion only.
        let v_goal = (step.dlambda_rad - kappa * step.ds_m) / dt;
        // Where the step problem changed its step, the follower continues
        // from the rate λ really took (its acceleration kept within the
        // follower's own cap, so that it can always plan from this state);
        // otherwise it keeps its own state, whose rate is the one at the
        // cycle's end, not the step's mean.
        if ((step.dlambda_rad - kappa * step.ds_m) - (wish.next_rad - self.lambda_rad)).abs()
            > 1e-10
        {
            let cap = wish.accel_cap_rad_s2;
            self.lambda_filter.set_rate(
                v_goal,
                ((v_goal - self.lambda_goal_rate_prev) / dt).clamp(-cap, cap),
            );
        }
        self.lambda_goal_rate_prev = v_goal;
        self.s_m = s_new;
        self.ds_prev_m = step.ds_m;
        self.dlambda_prev_rad = step.dlambda_rad;
        self.q_path = q_new;
        self.lambda_rad = lambda_new;
        self.p_cur = Some(p_new);
        self.select_goal(
            robot,
            grid,
            Some(tuning),
            now_ns,
            &p_new,
            &trig,
            tri,
            branch,
        );
    }

    /// How the motion went: on schedule, slowed or blocked, and by what.
    fn report_motion(
        &mut self,
        moving: bool,
        remaining_m: f64,
        pb: &Problem,
        step: &Step,
        plan: &SpeedPlan,
    ) {
        let ahead = moving && remaining_m.max(0.0) > 1e-6;
        if ahead && step.ds_m <= 1e-9 {
            self.blocked_for = self.blocked_for.saturating_add(1);
        } else {
            self.blocked_for = 0;
        }
        let lp_cut = step.ds_m < 0.98 * plan.ds_want_m - 1e-12;
        let joint_limiter = || match pb.prob.binding_joint(step) {
            Some(j) => {
                let (klo, khi) = pb
                    .kinds
                    .get(j)
                    .copied()
                    .unwrap_or((LimitKind::Velocity, LimitKind::Velocity));
                let band = pb.prob.bands.get(j).copied().unwrap_or_default();
                let d = band.a * step.ds_m + band.b * step.dlambda_rad;
                let k = if (band.hi - d).abs() <= (d - band.lo).abs() {
                    khi
                } else {
                    klo
                };
                Limiter::Joint(j as u8, k)
            }
            None => Limiter::None,
        };
        let (mode, limiter) = if !ahead {
            (TrackingMode::OnSchedule, Limiter::None)
        } else if self.blocked_for >= BLOCKED_AFTER_CYCLES {
            let l = if !pb.slopes.reachable_ahead || plan.cap_limiter == Limiter::Unreachable {
                Limiter::Unreachable
            } else {
                joint_limiter()
            };
            (TrackingMode::Blocked, l)
        } else if lp_cut {
            (TrackingMode::Slowed, joint_limiter())
        } else if plan.cap_m_s < plan.sched_m_s && plan.cap_limiter == Limiter::Unreachable {
            (TrackingMode::Slowed, Limiter::Unreachable)
        } else {
            (TrackingMode::OnSchedule, Limiter::None)
        };
        match mode {
            TrackingMode::Slowed => self.stats.slowed_cycles += 1,
            TrackingMode::Blocked => self.stats.blocked_cycles += 1,
            TrackingMode::OnSchedule | TrackingMode::Repositioning => {}
        }
        self.tracking.mode = mode;
        self.tracking.limiter = limiter;
    }
}

impl Problem {
    fn solve(&self) -> Option<Step> {
        self.prob
            .solve(self.want.ds_m, self.want.dlambda_rad, self.want.kappa_rad_m)
    }
}

impl PathFollower {
    /// A cycle of a jump's handling: brake on the path to rest, then a
    /// joint-space move to the jump's target at the best arm angle there
    /// (braking on its line while holding); when it ends, the path starts at
    /// that target, holding the samples that arrived meanwhile. No alloc.
    pub(super) fn reposition(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        now_ns: i64,
        moving: bool,
        branch: Branch,
    ) -> Result<(), HoldReason> {
        let dt = self.safety.cycle_period_s;
        if let Some(mut mv) = self.joint_move {
            let go = moving && self.pending_jump.is_none();
            self.q_want = mv.step(go, dt);
            self.joint_move = if mv.done() || (mv.at_rest() && self.pending_jump.is_some()) {
                None
            } else {
                Some(mv)
            };
            return Ok(());
        }
        let Some((pose, t_s)) = self.pending_jump else {
            return Ok(());
        };
        if self.d_prev.amax() > REST_STEP_RAD || self.ds_prev_m > 0.0 {
            let r = self.advance(robot, grid, tuning, now_ns, false, branch);
            self.q_want = self.q_path;
            return r;
        }
        self.q_want = self.q_cmd;
        if !moving {
            return Ok(());
        }
        self.pending_jump = None;
        self.start_move(robot, grid, now_ns, &pose, t_s, branch)
    }

    /// Starts the joint-space move from the command (at rest) to `pose`, at
    /// the arm angle of the global peak of μ among the admissible ones
    /// there; the path restarts at `pose`. No alloc.
    fn start_move(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        now_ns: i64,
        pose: &Isometry3<f64>,
        t_s: f64,
        branch: Branch,
    ) -> Result<(), HoldReason> {
        let (p, trig, tri) = project_with_triangle(robot, pose, self.gamma_ref_prev_rad)
            .map_err(HoldReason::Unreachable)?;
        let tri = tri.map_err(HoldReason::Unreachable)?;
        self.select_goal(robot, grid, None, now_ns, &p, &trig, tri, branch);
        let peak = if self.sweep_valid {
            self.sweep.global_peak()
        } else {
            None
        };
        let peak = peak.ok_or(HoldReason::NoAdmissibleArmAngle)?;
        let q1 = ik(robot, &p, peak.lambda_rad, branch).map_err(HoldReason::Unreachable)?;
        // (IK's angles in (−π, π] are the joints' own: every range is inside)
        self.joint_move = Some(JointMove::new(
            &self.q_cmd,
            &q1,
            &self.v_max_rad_s,
            &self.a_max_rad_s2,
            &self.j_max_rad_s3,
        ));
        self.stats.repositions += 1;
        self.path.reset(pose, 0.0, t_s);
        self.path.annotate(0, Some(q1), None);
        self.held_back.clear();
        self.last_push_t_s = Some(t_s);
        self.s_m = 0.0;
        self.ds_prev_m = 0.0;
        self.dlambda_prev_rad = 0.0;
        self.a_prev = None;
        self.lambda_goal_rate_prev = 0.0;
        self.lambda_filter.reset();
        self.selector.reset();
        self.lookahead = [Lookahead::default(); 3];
        self.blocked_for = 0;
        self.q_path = q1;
        self.lambda_rad = peak.lambda_rad;
        self.lambda_goal_rad = peak.lambda_rad;
        self.p_cur = Some(p);
        self.q_want = self.q_cmd;
        Ok(())
    }
}
