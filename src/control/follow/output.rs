//! The last safety net and the cycle's output.

use super::state::{pose_distance, PathFollower};

use crate::control::{ControlState, CycleOutput, Limiter, TrackingMode};
use crate::kinematics::fk::{arm_angle_of_elbow, elbow_position_base_m, fk};
use crate::kinematics::rotation::wrap_angle;
use crate::kinematics::{mu_from_joints, AdmissibleSet, Branch, RobotModel};

impl PathFollower {
    /// Last safety net on the wanted configuration: finite, inside the
    /// margin box (or no farther out than the last command, for a start in
    /// the margin band), and |Δq_i| ≤ v_max_i·dt from the last command. The
    /// box clamp moves a value toward the last command and the step clamp
    /// keeps it between the two, so neither can undo the other.
    pub(super) fn safety_net(&mut self) {
        let dt = self.safety.cycle_period_s;
        let mut clamped = false;
        let (mut pos_hit, mut vel_hit) = (false, false);
        let mut q_out = self.q_cmd;
        for i in 0..7 {
            let last = self.q_cmd[i];
            let target = self.q_want[i];
            // the same angle unwrapped next to the last command (IK wraps)
            let mut q = if (target - last).abs() <= core::f64::consts::PI {
                target
            } else {
                last + wrap_angle(target - last)
            };
            if !q.is_finite() {
                q = last;
                clamped = true;
            }
            let hi = self.q_box_rad[i].max(last);
            let lo = (-self.q_box_rad[i]).min(last);
            let step_max = self.v_max_rad_s[i] * dt;
            let q_in = q.clamp(lo, hi);
            pos_hit |= q_in != q;
            vel_hit |= (q_in - last).abs() > step_max;
            // exactly q_in when no step clamp is needed
            let q_safe = if (q_in - last).abs() <= step_max {
                q_in
            } else {
                last + (q_in - last).clamp(-step_max, step_max)
            };
            clamped |= q_safe != q;
            q_out[i] = q_safe;
        }
        if clamped {
            self.stats.clamped_cycles += 1;
            self.stats.clamped_position += pos_hit as u64;
            self.stats.clamped_velocity += vel_hit as u64;
        }
        self.d_prev = q_out - self.q_cmd;
        self.q_cmd = q_out;
    }

    pub(super) fn fill_waiting(&self, out: &mut CycleOutput) {
        *out = CycleOutput {
            switches: self.selector.switches(),
            target_seq: self.last_target_seq,
            ..CycleOutput::default()
        };
    }

    pub(super) fn fill(
        &mut self,
        robot: &RobotModel,
        branch: Branch,
        state: ControlState,
        now_ns: i64,
        out: &mut CycleOutput,
    ) {
        let q = self.q_cmd;
        let dt = self.safety.cycle_period_s;
        let tracking = self.p_cur.is_some();
        let lambda_rad = match self.p_cur {
            Some(p) => arm_angle_of_elbow(robot, &p, &elbow_position_base_m(robot, &q))
                .unwrap_or(self.lambda_rad),
            None => f64::NAN,
        };
        let global = if self.sweep_valid {
            self.sweep.global_peak()
        } else {
            None
        };
        let mut ts = self.tracking;
        if !matches!(state, ControlState::Tracking) {
            ts.mode = TrackingMode::OnSchedule;
            ts.limiter = Limiter::None;
        }
        let off_path = self.joint_move.is_some() || self.pending_jump.is_some();
        if off_path && matches!(state, ControlState::Tracking) {
            ts.mode = TrackingMode::Repositioning;
            ts.limiter = Limiter::None;
        }
        if let Ok(st) = fk(robot, &q, self.gamma_ref_prev_rad) {
            let on_path = self.path.pose_at(self.s_m);
            (ts.path_error_m, ts.path_error_rad) = if self.joint_move.is_some() {
                (f64::NAN, f64::NAN)
            } else {
                pose_distance(&st.t_base_tcp, &on_path)
            };
            if let Some(newest) = self.path.newest() {
                (ts.target_error_m, ts.target_error_rad) =
                    pose_distance(&st.t_base_tcp, &newest.t_base_tcp);
            }
        }
        let t_now_s = now_ns.saturating_sub(self.origin_ns) as f64 * 1e-9;
        let delay_s = self.schedule_delay_s();
        let remaining = (self.path.end_m() - self.s_m).max(0.0);
        ts.remaining_m = remaining;
        ts.lag_s = if remaining > 1e-9 {
            (t_now_s - delay_s - self.path.nominal_time_of(self.s_m)).max(0.0)
        } else {
            0.0
        };
        ts.path_speed_m_s = self.ds_prev_m / dt;
        self.tracking = ts;
        *out = CycleOutput {
            command_rad: Some(q),
            command_velocity_rad_s: self.d_prev / dt,
            state,
            lambda_rad,
            lambda_goal_rad: if tracking {
                self.lambda_goal_rad
            } else {
                f64::NAN
            },
            mu: mu_from_joints(robot, &q),
            mu_best_reachable: self.mu_best_reachable,
            mu_best_global: global.map_or(f64::NAN, |g| g.mu),
            lambda_best_global_rad: global.map_or(f64::NAN, |g| g.lambda_rad),
            branch,
            intervals: if self.sweep_valid {
                self.adm_set
            } else {
                AdmissibleSet::default()
            },
            switches: self.selector.switches(),
            target_seq: self.last_target_seq,
            tracking: ts,
        };
    }
}
