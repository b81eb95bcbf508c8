//! The configuration, joint bands and look-ahead at points of the path.

use super::state::{
    joint_diff, Lookahead, PathFollower, Realized, LOOKAHEAD_FRACTIONS, LOOKAHEAD_MIN_M,
    PATH_SPEED_MAX_M_S, SCHEDULE_DELAY_MAX_S, SCHEDULE_DELAY_PERIODS,
};

use crate::control::motion::{
    braking_capability, step_interval, JointBand, JointStepLimits, LimitKind, Step,
};
use crate::control::step::swing_caps;
use crate::control::TuningParams;
use crate::kinematics::fk::arm_angle_of_elbow;
use crate::kinematics::{ik, project_with_triangle, Branch, Joints, RobotModel};

impl PathFollower {
    /// The λ rate per path length \[rad/m\] that makes the joint motion
    /// `a + b·κ` least in the velocity-weighted sense (Σ (q̇_i / v_max_i)²).
    pub(super) fn least_motion_lambda_rate(&self, a: &Joints, b: &Joints) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..7 {
            let w = 1.0 / (self.v_max_rad_s[i] * self.v_max_rad_s[i]).max(1e-12);
            num += w * a[i] * b[i];
            den += w * b[i] * b[i];
        }
        if den > 1e-12 && (num / den).is_finite() {
            -num / den
        } else {
            0.0
        }
    }

    /// [`crate::control::step::swing_caps`] at λ for this cycle's joint functions:
    /// the wanted elbow swing alone slows where the self-motion turns joints
    /// fast (next to a singular shoulder or wrist).
    pub(super) fn swing_caps(&self, lambda_rad: f64, tuning: &TuningParams) -> (f64, f64, f64) {
        swing_caps(
            &self.joint_fns,
            lambda_rad,
            tuning,
            &self.v_max_rad_s,
            &self.a_max_rad_s2,
            &self.j_max_rad_s3,
        )
    }

    /// The path point and configuration a step leads to (`None`: no
    /// projection or IK there). No alloc.
    pub(super) fn realize(
        &self,
        robot: &RobotModel,
        elbow: &nalgebra::Vector3<f64>,
        step: &Step,
        branch: Branch,
    ) -> Option<Realized> {
        let pose = self.path.pose_at(self.s_m + step.ds_m);
        let (p, trig, tri) = project_with_triangle(robot, &pose, self.gamma_ref_prev_rad).ok()?;
        let tri = tri.ok()?;
        let lambda0 = if step.ds_m > 0.0 {
            arm_angle_of_elbow(robot, &p, elbow).unwrap_or(self.lambda_rad)
        } else {
            self.lambda_rad
        };
        let lambda = lambda0 + step.dlambda_rad;
        let q = if step.ds_m == 0.0 && step.dlambda_rad == 0.0 {
            // at rest: exactly the same command, no IK rounding
            self.q_path
        } else {
            ik(robot, &p, lambda, branch).ok()?
        };
        Some(Realized {
            p,
            trig,
            tri,
            lambda,
            q,
        })
    }

    /// How far \[s\] the schedule runs behind the newest target.
    #[inline]
    pub(super) fn schedule_delay_s(&self) -> f64 {
        (SCHEDULE_DELAY_PERIODS * self.stream_period_s).clamp(0.0, SCHEDULE_DELAY_MAX_S)
    }

    /// The configuration at path length `s_m` with the elbow held as close
    /// as possible to `elbow_base_m` (`None`: unreachable there).
    pub(super) fn config_at(
        &self,
        robot: &RobotModel,
        s_m: f64,
        elbow_base_m: &nalgebra::Vector3<f64>,
        branch: Branch,
    ) -> Option<Joints> {
        let pose = self.path.pose_at(s_m);
        let (p, _, tri) = project_with_triangle(robot, &pose, self.gamma_ref_prev_rad).ok()?;
        tri.ok()?;
        let lambda = arm_angle_of_elbow(robot, &p, elbow_base_m).unwrap_or(self.lambda_rad);
        ik(robot, &p, lambda, branch).ok()
    }

    /// The joints' bands of the step problem, with the acceleration shares
    /// relaxed by `accel_factor`. No alloc.
    pub(super) fn bands(
        &self,
        a: &Joints,
        b: &Joints,
        e: &Joints,
        accel_factor: f64,
        kinds: &mut [(LimitKind, LimitKind); 7],
    ) -> [JointBand; 7] {
        let dt = self.safety.cycle_period_s;
        let mut bands = [JointBand::default(); 7];
        let (a7, b7): ([f64; 7], [f64; 7]) = ((*a).into(), (*b).into());
        for (i, (band, kind)) in bands.iter_mut().zip(kinds.iter_mut()).enumerate() {
            let lim = JointStepLimits {
                q_lo_rad: self.q_range_rad[i].0,
                q_hi_rad: self.q_range_rad[i].1,
                v_max_rad_s: self.v_max_rad_s[i],
                a_max_rad_s2: self.a_max_rad_s2[i],
                braking_rad_s2: braking_capability(i, &a7, &b7, &self.a_max_rad_s2, {
                    let (px, py) = (
                        (a[i] * self.ds_prev_m).abs(),
                        (b[i] * self.dlambda_prev_rad).abs(),
                    );
                    if px + py > 0.0 {
                        px / (px + py)
                    } else {
                        1.0
                    }
                }),
            };
            let ((lo, klo), (hi, khi)) = step_interval(
                &lim,
                &self.shares,
                self.q_cmd[i],
                self.d_prev[i],
                dt,
                accel_factor,
            );
            *band = JointBand {
                a: a[i],
                b: b[i],
                lo: lo - e[i],
                hi: hi - e[i],
            };
            *kind = (klo, khi);
        }
        bands
    }

    /// Evaluates one look-ahead point (in turn): the highest path speed the
    /// joints' velocity limits allow there with the elbow held. No alloc.
    pub(super) fn update_lookahead(
        &mut self,
        robot: &RobotModel,
        branch: Branch,
        elbow: &nalgebra::Vector3<f64>,
        b: &Joints,
        speed_m_s: f64,
        decel_m_s2: f64,
    ) {
        let j = self.lookahead_next % LOOKAHEAD_FRACTIONS.len();
        self.lookahead_next = (j + 1) % LOOKAHEAD_FRACTIONS.len();
        let end = self.path.end_m();
        let horizon = (speed_m_s * speed_m_s / (2.0 * decel_m_s2)).max(LOOKAHEAD_MIN_M);
        let s_j = self.s_m + LOOKAHEAD_FRACTIONS.get(j).copied().unwrap_or(1.0) * horizon;
        let Some(slot) = self.lookahead.get_mut(j) else {
            return;
        };
        if s_j >= end - 1e-9 {
            slot.valid = false;
            return;
        }
        let h = 1e-4f64.min(end - s_j);
        let q1 = self.config_at(robot, s_j, elbow, branch);
        let q2 = self.config_at(robot, s_j + h, elbow, branch);
        let speed_max = match (q1, q2) {
            (Some(q1), Some(q2)) => {
                let a = joint_diff(&q2, &q1) / h;
                let a = a + b * self.least_motion_lambda_rate(&a, b);
                let mut v = PATH_SPEED_MAX_M_S;
                for i in 0..7 {
                    if a[i].abs() > 1e-9 {
                        v = v.min(self.shares.velocity * self.v_max_rad_s[i] / a[i].abs());
                    }
                }
                v
            }
            _ => 0.0,
        };
        if let Some(slot) = self.lookahead.get_mut(j) {
            *slot = Lookahead {
                s_m: s_j,
                speed_max_m_s: speed_max,
                valid: true,
            };
        }
    }
}
