//! The arm angle's goal: the peak selection with hysteresis, or a plan.

use super::state::{PathFollower, PLAN_LOOK_AHEAD_S, PLAN_MAX_AGE_S};

use crate::control::horizon::ON_PLAN_MAX_M;
use crate::control::step::select_in_interval;
use crate::control::TuningParams;
use crate::kinematics::admissible::admissible_set_into;
use crate::kinematics::sweep::sweep;
use crate::kinematics::{Branch, NullSpaceCoeffs, RobotModel, SweepGrid, TaskParams};

impl PathFollower {
    /// The admissible set, the sweep and the peak selection at path point
    /// `p` (λ = `self.lambda_rad`): the λ goal for the next cycle, inside
    /// the interval that holds λ (or the nearest one). `tuning` `None`: no
    /// selection (start-up). No alloc.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn select_goal(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: Option<&TuningParams>,
        now_ns: i64,
        p: &TaskParams,
        trig: &crate::kinematics::tsp::ParamTrig,
        tri: crate::kinematics::ElbowTriangle,
        branch: Branch,
    ) {
        // Keep the stored peak angles in step with a turning frame R.
        let r_base_ref = p.r_base_ref();
        if let Some(r_prev) = self.r_base_ref_prev {
            let m = r_prev.transpose() * r_base_ref;
            self.selector.shift_frame(m[(1, 0)].atan2(m[(0, 0)]));
        }
        self.r_base_ref_prev = Some(r_base_ref);
        self.gamma_ref_prev_rad = p.gamma_ref_rad;
        let lambda_now = self.lambda_rad;
        self.lambda_goal_rad = lambda_now;
        self.mu_best_reachable = f64::NAN;
        if admissible_set_into(
            &self.limits,
            p,
            trig,
            &tri,
            branch,
            &mut self.adm_set,
            &mut self.joint_fns,
        )
        .is_err()
            || self.adm_set.is_empty()
        {
            return;
        }
        let coeffs = NullSpaceCoeffs::with_trig(robot, trig, tri);
        sweep(&coeffs, &self.adm_set, grid, &mut self.sweep);
        self.sweep_valid = true;
        let Some(tuning) = tuning else {
            return;
        };
        let set = &self.adm_set;
        let found = match set.containing(lambda_now) {
            Some(i) => Some((i, lambda_now)),
            None => set.nearest(lambda_now),
        };
        let Some((iv_index, _)) = found else {
            return;
        };
        let Some(iv) = set.intervals().get(iv_index).copied() else {
            return;
        };
        let lambda_in = iv.unwrap_into(lambda_now).unwrap_or(lambda_now);

        let (goal, mu_best) = select_in_interval(
            &mut self.selector,
            &self.sweep,
            &coeffs,
            (iv_index, &iv),
            lambda_in,
            now_ns,
            tuning,
        );
        // The goal in the unwrapped frame of the current λ.
        self.lambda_goal_rad = lambda_now + (goal - lambda_in);
        self.mu_best_reachable = mu_best;
        if let Some(planned) = self.planned_goal(now_ns, branch, &iv) {
            self.lambda_goal_rad = lambda_now + (planned - lambda_in);
            self.stats.planned_cycles += 1;
        }
    }

    /// The plan's λ goal in the frame of interval `iv` (see
    /// [`PathFollower::set_plan`]), if the plan applies. No alloc.
    fn planned_goal(
        &mut self,
        now_ns: i64,
        branch: Branch,
        iv: &crate::kinematics::admissible::ArmAngleInterval,
    ) -> Option<f64> {
        let plan = &*self.plan;
        let age_s = now_ns.saturating_sub(plan.made_ns) as f64 * 1e-9;
        if plan.id == 0
            || plan.len == 0
            || plan.branch != branch
            || age_s.is_nan()
            || age_s > PLAN_MAX_AGE_S
        {
            return None;
        }
        let pose = self.path.pose_at(self.s_m);
        let found = plan.nearest(&pose, self.plan_hint);
        let (k, d) = found?;
        if d > ON_PLAN_MAX_M {
            self.plan_hint = None;
            return None;
        }
        self.plan_hint = Some(k);
        if k + 1 >= plan.len {
            // past the plan's end it has nothing to say: the greedy peak
            return None;
        }
        iv.unwrap_into(plan.lambda_turn(k, PLAN_LOOK_AHEAD_S)?)
    }
}
