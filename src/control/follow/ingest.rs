//! Start-up, the validity of the inputs, and target samples joining the path.

use super::state::{
    joint_diff, Lookahead, PathFollower, BLOCKED_AFTER_CYCLES, BRANCH_EDGE_MARGIN_RAD,
    CURVATURE_SHARE, JUMP_MIN_M, JUMP_SPEED_M_S, PATH_DEADBAND_M, PATH_SPEED_MAX_M_S,
    PLAN_POSITION_MARGIN_RAD, RESUME_WITHIN_M, SCHEDULE_DELAY_MAX_S, SETTLE_S, STREAM_GAP_MAX_S,
    STREAM_PERIOD_DECAY,
};

use crate::control::path::{chord_length_m, MIN_SEGMENT_M};
use crate::control::step::plausible_joints;
use crate::control::{CycleInput, HoldReason, TargetSample, TuningParams};
use crate::kinematics::admissible::admissible_set_into;
use crate::kinematics::fk::{arm_angle_of_elbow, elbow_position_base_m, fk};
use crate::kinematics::{project_with_triangle, Branch, Joints, RobotModel, SweepGrid};
use nalgebra::Isometry3;

impl PathFollower {
    /// Locks the branch and the start configuration on the first plausible
    /// joint sample; the path starts at the measured pose, at rest.
    pub(super) fn start_up(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        input: &CycleInput,
    ) -> Option<Branch> {
        let js = input.joints?;
        if !plausible_joints(robot, &js.q_rad) {
            return None;
        }
        let branch = Branch::of_joints_near_singular(&js.q_rad, BRANCH_EDGE_MARGIN_RAD);
        self.branch = Some(branch);
        self.q_range_rad = core::array::from_fn(|i| {
            let b = self.q_box_rad[i];
            let m = BRANCH_EDGE_MARGIN_RAD.min(b);
            let positive = match i {
                1 => Some(!branch.shoulder_flipped()),
                3 => Some(branch.elbow_flipped()),
                5 => Some(!branch.wrist_flipped()),
                _ => None,
            };
            // a hair inside, so that rounding and the linearization's
            // second-order error stay inside the box
            let r = match positive {
                Some(true) => (m, b),
                Some(false) => (-b, -m),
                None => (-b, b),
            };
            (
                r.0 + PLAN_POSITION_MARGIN_RAD,
                r.1 - PLAN_POSITION_MARGIN_RAD,
            )
        });
        self.q_cmd = js.q_rad;
        self.q_path = js.q_rad;
        self.q_want = js.q_rad;
        self.joint_move = None;
        self.pending_jump = None;
        self.held_back.clear();
        self.last_push_t_s = None;
        self.d_prev = Joints::zeros();
        self.ds_prev_m = 0.0;
        self.dlambda_prev_rad = 0.0;
        self.a_prev = None;
        self.lambda_goal_rate_prev = 0.0;
        self.lambda_filter.reset();
        self.selector.reset();
        self.lookahead = [Lookahead::default(); 3];
        self.blocked_for = 0;
        self.ingested_seq = None;
        self.rejected = None;
        self.origin_ns = input.now_ns;
        self.stream_period_s = 0.0;
        self.last_target_received_ns = None;
        self.r_base_ref_prev = None;
        self.s_m = 0.0;
        self.p_cur = None;
        if let Ok(st) = fk(robot, &js.q_rad, self.gamma_ref_prev_rad) {
            self.gamma_ref_prev_rad = st.params.gamma_ref_rad;
            self.path.reset(&st.t_base_tcp, 0.0, 0.0);
            self.path.annotate(0, Some(js.q_rad), None);
            if let Ok((p, trig, Ok(tri))) =
                project_with_triangle(robot, &st.t_base_tcp, self.gamma_ref_prev_rad)
            {
                self.lambda_rad =
                    arm_angle_of_elbow(robot, &p, &elbow_position_base_m(robot, &js.q_rad))
                        .unwrap_or(st.lambda_rad);
                self.lambda_goal_rad = self.lambda_rad;
                self.p_cur = Some(p);
                self.select_goal(robot, grid, None, 0, &p, &trig, tri, branch);
            }
        }
        Some(branch)
    }

    /// The target to track, or why not.
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // deliberate: NaN must count as stale
    /// The ages \[s\] are on the running clock ([`RunningClock`](crate::control::step::RunningClock)).
    pub(super) fn check_inputs(
        &self,
        tuning: &TuningParams,
        input: &CycleInput,
        joints_age_s: f64,
        target_age_s: f64,
    ) -> Result<TargetSample, HoldReason> {
        // `!(age <= timeout)` is also true for NaN: fail safe.
        match &input.joints {
            Some(_) if joints_age_s <= tuning.joint_state_timeout_s => {}
            _ => return Err(HoldReason::StaleJointState),
        }
        let t = input.target.ok_or(HoldReason::NoTarget)?;
        if !(target_age_s <= tuning.target_timeout_s) {
            return Err(HoldReason::StaleTarget);
        }
        Ok(t)
    }

    /// A new target sample: appended to the path if it is reachable with an
    /// admissible arm angle on the locked branch, else rejected (its reason
    /// kept in `rejected`). A sample that jumps ([`JUMP_SPEED_M_S`]) waits
    /// for a joint-space move; one within [`PATH_DEADBAND_M`] of the path's
    /// end is held back; while blocked, one that comes back within
    /// [`RESUME_WITHIN_M`] of the arm restarts the path from the arm's
    /// pose. No alloc.
    pub(super) fn ingest(&mut self, robot: &RobotModel, t: &TargetSample, branch: Branch) {
        if self.ingested_seq == Some(t.seq) {
            return;
        }
        self.ingested_seq = Some(t.seq);
        let gap_s = self
            .last_target_received_ns
            .map_or(0.0, |prev| t.received_ns.saturating_sub(prev) as f64 * 1e-9);
        self.last_target_received_ns = Some(t.received_ns);
        let check = project_with_triangle(robot, &t.t_base_tcp, self.gamma_ref_prev_rad).and_then(
            |(p, trig, tri)| {
                let tri = tri?;
                admissible_set_into(
                    &self.limits,
                    &p,
                    &trig,
                    &tri,
                    branch,
                    &mut self.check_set,
                    &mut self.check_fns,
                )
            },
        );
        self.rejected = match check {
            Err(e) => Some(HoldReason::Unreachable(e)),
            Ok(()) if self.check_set.is_empty() => Some(HoldReason::NoAdmissibleArmAngle),
            Ok(()) => None,
        };
        if self.rejected.is_some() {
            self.stats.rejected_targets += 1;
            return;
        }
        let t_s = t.received_ns.saturating_sub(self.origin_ns) as f64 * 1e-9;
        let reference = match &self.pending_jump {
            Some((pose, _)) => Some(*pose),
            None => self.path.newest().map(|x| x.t_base_tcp),
        };
        let stream_gap_s = if gap_s.is_finite() && (0.0..=STREAM_GAP_MAX_S).contains(&gap_s) {
            gap_s
        } else {
            0.0
        };
        let jump = reference.is_some_and(|r| {
            chord_length_m(&r, &t.t_base_tcp) > JUMP_SPEED_M_S * stream_gap_s + JUMP_MIN_M
        });
        if jump || self.pending_jump.is_some() {
            // the newest sample near a pending jump replaces it
            self.pending_jump = Some((t.t_base_tcp, t_s));
            return;
        }
        let here = self.path.pose_at(self.s_m);
        if self.blocked_for >= BLOCKED_AFTER_CYCLES
            && chord_length_m(&here, &t.t_base_tcp) <= RESUME_WITHIN_M
        {
            // the target came back to the arm: the path resumes from here
            self.held_back.clear();
            self.path.shortcut(self.s_m, &t.t_base_tcp, t_s);
            self.lookahead = [Lookahead::default(); 3];
            self.annotate_newest(robot, branch);
            return;
        }
        let d = reference.map_or(f64::INFINITY, |r| chord_length_m(&r, &t.t_base_tcp));
        if d >= MIN_SEGMENT_M && d < PATH_DEADBAND_M {
            if self.held_back.is_empty() {
                self.held_since_s = t_s;
            }
            if let Some(r) = reference {
                self.held_back.add(&r, &t.t_base_tcp, t_s);
            }
            return;
        }
        self.held_back.clear();
        self.push_sample(robot, branch, &t.t_base_tcp, t_s);
    }

    /// Adds a sample to the path (a pose within [`MIN_SEGMENT_M`] of the
    /// newest only confirms it) and keeps the stream period's estimate.
    fn push_sample(&mut self, robot: &RobotModel, branch: Branch, pose: &Isometry3<f64>, t_s: f64) {
        if !self.path.push(pose, t_s, self.s_m) {
            return;
        }
        if let Some(prev) = self.last_push_t_s {
            let gap_s = t_s - prev;
            if gap_s > 0.0 && gap_s <= SCHEDULE_DELAY_MAX_S {
                // peak hold with a slow decay: late samples must not run the
                // schedule off the end of the known path
                self.stream_period_s = gap_s.max(STREAM_PERIOD_DECAY * self.stream_period_s);
            }
        }
        self.last_push_t_s = Some(t_s);
        self.annotate_newest(robot, branch);
    }

    /// Adds the held-back sample once the stream has settled within the
    /// deadband. No alloc.
    pub(super) fn flush_held_back(&mut self, robot: &RobotModel, branch: Branch, now_ns: i64) {
        let Some(reference) = self.path.newest() else {
            return;
        };
        let Some((pose, t_s)) = self.held_back.mean(&reference.t_base_tcp) else {
            return;
        };
        let t_now_s = now_ns.saturating_sub(self.origin_ns) as f64 * 1e-9;
        if t_now_s - self.held_since_s >= SETTLE_S {
            self.held_back.clear();
            self.push_sample(robot, branch, &pose, t_s);
        }
    }

    /// The configuration at the newest sample (the elbow held where it is
    /// now), and from it the speed limit at the sample before: the joints'
    /// velocity limits over ∂q/∂s and their acceleration limits over the
    /// curvature ∂²q/∂s² (second differences over the three newest samples),
    /// each after the least-motion share of λ. No alloc.
    fn annotate_newest(&mut self, robot: &RobotModel, branch: Branch) {
        let n = self.path.len();
        let Some(newest) = self.path.newest() else {
            return;
        };
        let elbow = elbow_position_base_m(robot, &self.q_path);
        let q = self.config_at(robot, newest.s_m, &elbow, branch);
        self.path
            .annotate(n - 1, Some(q.unwrap_or(Joints::repeat(f64::NAN))), None);
        if n < 3 {
            return;
        }
        let (p1, p2, p3) = (self.path.sample(n - 3), self.path.sample(n - 2), newest);
        let (h1, h2) = (p2.s_m - p1.s_m, p3.s_m - p2.s_m);
        if !(h1 > 1e-12 && h2 > 1e-12) {
            return;
        }
        if !(p1.q_rad[0].is_finite() && p2.q_rad[0].is_finite()) {
            return;
        }
        let v = match q {
            Some(q3) => {
                let d1 = joint_diff(&p2.q_rad, &p1.q_rad) / h1;
                let d2 = joint_diff(&q3, &p2.q_rad) / h2;
                let [b1, _, _] = self.joint_fns.lambda_derivatives(self.lambda_rad);
                let b = Joints::from_fn(|i, _| {
                    if (i == 1 || i == 5) && self.q_path[i] < 0.0 {
                        -b1[i]
                    } else {
                        b1[i]
                    }
                });
                let slope = (d1 + d2) * 0.5;
                let slope = slope + b * self.least_motion_lambda_rate(&slope, &b);
                let curv = (d2 - d1) * (2.0 / (h1 + h2));
                let curv = curv + b * self.least_motion_lambda_rate(&curv, &b);
                let mut v = PATH_SPEED_MAX_M_S;
                for i in 0..7 {
                    if slope[i].abs() > 1e-9 {
                        v = v.min(self.shares.velocity * self.v_max_rad_s[i] / slope[i].abs());
                    }
                    if curv[i].abs() > 1e-9 {
                        v = v.min((CURVATURE_SHARE * self.a_max_rad_s2[i] / curv[i].abs()).sqrt());
                    }
                }
                v
            }
            // unreachable with the elbow held there: stop before it
            None => 0.0,
        };
        self.path.annotate(n - 2, None, Some(v));
    }
}
