//! One control cycle: the sequence of the steps below, and the hold.

use super::state::{
    PathFollower, FOLLOWING_ERROR_HOLD_S, FOLLOWING_ERROR_TRIP_S, FOLLOWING_SAMPLE_AGE_MAX_S,
};

use crate::control::step::{plausible_joints, sanitize, RESYNC_MIN_GAP_NS, RESYNC_THRESHOLD_RAD};
use crate::control::{
    ControlState, CycleInput, CycleOutput, HoldReason, JointSample, TuningParams,
};
use crate::kinematics::{Branch, RobotModel, SweepGrid};

impl PathFollower {
    /// One control cycle; fills every field of `out`. Pure: no alloc, no
    /// locks, no clock, no panic.
    ///
    /// Sequence: (1) start-up: on the first plausible joint sample lock the
    /// branch, start the path at the measured pose and command the measured
    /// q; (2) validity of the inputs (joint-state and target age); a new
    /// target is appended to the path if it is reachable with an admissible
    /// arm angle, else rejected with its reason; (3) the wanted pace along
    /// the path (the target's schedule, a catch-up term, braking reserves
    /// before the end of the known path and before look-ahead points that
    /// the joints must pass more slowly) and the wanted step of λ toward the
    /// goal (jerk-limited under the tuning's rate and acceleration); (4) the
    /// step problem of [`crate::control::motion`]: the largest step along the path up
    /// to the wanted one and the λ step closest to the wanted one inside
    /// every joint's position, velocity and acceleration limits; (5) IK on
    /// the locked branch at the new path point (the tool on the path by
    /// construction); (6) the admissible set, sweep and peak selection with
    /// hysteresis there, for the next λ goal; (7) last safety net: finite,
    /// |q_i| ≤ q_max_i − margin, |Δq_i| ≤ v_max_i·dt (counted; should never
    /// act). While holding, (3) wants no progress and λ at rest, so the arm
    /// brakes on the path.
    pub fn step(
        &mut self,
        robot: &RobotModel,
        grid: &SweepGrid,
        tuning: &TuningParams,
        input: &CycleInput,
        out: &mut CycleOutput,
    ) {
        let tuning = sanitize(tuning);
        self.sweep_valid = false;
        if let Some(t) = &input.target {
            self.last_target_seq = t.seq;
        }
        let period_ns = ((self.safety.cycle_period_s * 1e9) as i64).max(1);
        let running_ns = self.clock.advance(input.now_ns, period_ns);
        let joints_age_s = input.joints.map_or(f64::INFINITY, |js| {
            self.joints_age
                .age_s(js.seq, js.received_ns, input.now_ns, running_ns)
        });
        let target_age_s = input.target.map_or(f64::INFINITY, |t| {
            self.target_age
                .age_s(t.seq, t.received_ns, input.now_ns, running_ns)
        });
        let fresh = input.joints.filter(|js| {
            joints_age_s <= tuning.joint_state_timeout_s && plausible_joints(robot, &js.q_rad)
        });
        let following_halt = self.supervise_arm(fresh, running_ns, joints_age_s);
        let Some(branch) = self.branch.or_else(|| self.start_up(robot, grid, input)) else {
            self.fill_waiting(out);
            return;
        };
        self.stats.cycles += 1;

        let following_hold = self
            .following_hold_until_ns
            .is_some_and(|until| running_ns < until);
        let hold = self
            .check_inputs(&tuning, input, joints_age_s, target_age_s)
            .and_then(|t| {
                if following_hold {
                    return Err(HoldReason::FollowingError);
                }
                self.ingest(robot, &t, branch);
                self.rejected.map_or(Ok(()), Err)
            });
        if following_halt {
            self.hold_at_command(robot, branch, HoldReason::FollowingError, input.now_ns, out);
            return;
        }
        if hold == Err(HoldReason::StaleJointState) {
            // The node sends nothing while the joint states are stale, so the
            // arm holds the last command it got: so does the controller, at
            // rest, and it continues from there when they return.
            self.hold_at_command(
                robot,
                branch,
                HoldReason::StaleJointState,
                input.now_ns,
                out,
            );
            return;
        }
        let moved = if self.joint_move.is_some() || self.pending_jump.is_some() {
            self.reposition(robot, grid, &tuning, input.now_ns, hold.is_ok(), branch)
        } else {
            self.flush_held_back(robot, branch, input.now_ns);
            let r = self.advance(robot, grid, &tuning, input.now_ns, hold.is_ok(), branch);
            self.q_want = self.q_path;
            r
        };
        let state = match (hold, moved) {
            (Err(r), _) | (Ok(()), Err(r)) => ControlState::Holding(r),
            (Ok(()), Ok(())) => ControlState::Tracking,
        };
        self.safety_net();
        self.fill(robot, branch, state, input.now_ns, out);
    }

    /// Supervises the arm through its joint states: a return after a gap
    /// (continue, or re-lock farther off), the braking allowance a gap
    /// leaves, and the following error. Returns whether the command must
    /// stop where it is this cycle. No alloc.
    fn supervise_arm(
        &mut self,
        fresh: Option<JointSample>,
        running_ns: i64,
        joints_age_s: f64,
    ) -> bool {
        // Joint states back after a gap (no command was sent meanwhile): the
        // arm braked by itself when the commands stopped, so it may stand up
        // to its braking distance past the last command, to which it
        // returns; the controller continues from that command. Farther off
        // (a restarted driver or simulator, a moved arm): re-lock onto the
        // measured joints as at start-up.
        // (A restart takes longer than RESYNC_MIN_GAP_NS; after a shorter
        // gap the following error below judges.)
        if let (Some(t0), Some(js), true) = (self.stale_since_ns, fresh, self.branch.is_some()) {
            let restart_long = running_ns.saturating_sub(t0) >= RESYNC_MIN_GAP_NS;
            if restart_long
                && (0..7).any(|i| (js.q_rad[i] - self.q_cmd[i]).abs() > self.return_allow_rad[i])
            {
                self.branch = None;
                self.stats.resyncs += 1;
            } else {
                self.following_grace_until_ns =
                    Some(running_ns.saturating_add((FOLLOWING_ERROR_HOLD_S * 1e9) as i64));
            }
        }
        if fresh.is_none() && self.stale_since_ns.is_none() {
            // (within the grace of an earlier gap the arm may still be
            // braking from then: the larger allowance stays)
            let dt = self.safety.cycle_period_s;
            let keep = self
                .following_grace_until_ns
                .is_some_and(|until| running_ns < until);
            for i in 0..7 {
                let v = self.d_prev[i] / dt;
                let allow =
                    RESYNC_THRESHOLD_RAD + 1.5 * v * v / (2.0 * self.a_max_rad_s2[i].max(1e-9));
                self.return_allow_rad[i] = if keep {
                    allow.max(self.return_allow_rad[i])
                } else {
                    allow
                };
            }
        }
        // The arm does not follow (blocked, stopped, drives off): hold at
        // the measured joints, re-locked there, for a while. Judged on
        // recent samples only (an old one lags the commands), with the
        // braking allowance for a while after a gap.
        let recent = joints_age_s <= FOLLOWING_SAMPLE_AGE_MAX_S;
        let mut following_halt = false;
        if let (Some(js), true) = (fresh, self.branch.is_some() && recent) {
            let grace = self
                .following_grace_until_ns
                .is_some_and(|until| running_ns < until);
            let off = (0..7).any(|i| {
                let bound = self.safety.following_error_rad[i];
                let allow = if grace {
                    bound.max(self.return_allow_rad[i])
                } else {
                    bound
                };
                (js.q_rad[i] - self.q_cmd[i]).abs() > allow
            });
            // Beyond the bound the command stops where it is at once (it
            // never runs away from the arm); an arm that catches up within
            // FOLLOWING_ERROR_TRIP_S resumes without a jump, one that does
            // not is re-locked onto.
            match (off, self.following_over_since_ns) {
                (false, _) => self.following_over_since_ns = None,
                (true, None) => {
                    self.following_over_since_ns = Some(running_ns);
                    following_halt = true;
                }
                (true, Some(t0)) => {
                    if running_ns.saturating_sub(t0) >= (FOLLOWING_ERROR_TRIP_S * 1e9) as i64 {
                        self.branch = None;
                        self.stats.following_errors += 1;
                        self.following_over_since_ns = None;
                        self.following_hold_until_ns =
                            Some(running_ns.saturating_add((FOLLOWING_ERROR_HOLD_S * 1e9) as i64));
                    } else {
                        following_halt = true;
                    }
                }
            }
        }
        self.stale_since_ns = match (fresh, self.stale_since_ns) {
            (Some(_), _) => None,
            (None, Some(t0)) => Some(t0),
            (None, None) => Some(running_ns),
        };
        following_halt
    }

    /// Holds at rest at the last command for `reason`. No alloc.
    fn hold_at_command(
        &mut self,
        robot: &RobotModel,
        branch: Branch,
        reason: HoldReason,
        now_ns: i64,
        out: &mut CycleOutput,
    ) {
        self.halt();
        self.q_want = self.q_cmd;
        self.safety_net();
        self.fill(robot, branch, ControlState::Holding(reason), now_ns, out);
    }

    /// Stops every motion at once, keeping the command (the arm is at rest
    /// at it). No alloc.
    fn halt(&mut self) {
        self.ds_prev_m = 0.0;
        self.dlambda_prev_rad = 0.0;
        self.lambda_goal_rate_prev = 0.0;
        self.lambda_filter.reset();
        self.a_prev = None;
        if let Some(mv) = self.joint_move.as_mut() {
            mv.halt();
        }
    }
}
