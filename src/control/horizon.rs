//! The planned arm angle along the path ahead, handed to the follower.
//!
//! [`HorizonPlanner`] runs the dynamic program of [`crate::control::plan`]
//! over poses ahead of the arm (a path a sender announced, or the target
//! stream extrapolated) and writes a [`LambdaPlan`]: the poses and the λ
//! planned at each. The plan is made off the real-time thread and handed
//! over whole; [`crate::control::follow::PathFollower`] then takes the
//! planned λ a short lead ahead of the point of the plan nearest to its own
//! path point as its λ goal, in place of the greedy peak, while the plan is
//! fresh, of its branch, near the path and inside the admissible interval
//! that holds λ. Switching between plans needs no hysteresis of its own:
//! every plan starts at the arm's λ, and the motion penalty of the
//! objective is the price of leaving the way the arm is going.

use crate::control::plan::{
    PlanEnd, PlanError, PlanParams, PlanSetupError, PlanSummary, Planner, Start,
};
use crate::kinematics::{project, Branch, RobotModel, SweepGrid};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// Most samples a plan holds.
pub const PLAN_CAPACITY: usize = 256;
/// Grid cells of λ one planned sample step may move at the rate cap.
pub const CELLS_PER_SAMPLE: f64 = 3.0;
/// Metres of pose distance one radian of orientation counts as, to find the
/// plan sample nearest to a pose (pure rotations have one position).
pub const ROTATION_WEIGHT_M_PER_RAD: f64 = 0.1;
/// A pose farther than this (in the weighted distance) from every sample
/// is not on the plan's path \[m\].
pub const ON_PLAN_MAX_M: f64 = 0.01;

/// A plan: poses (TCP in the base frame) at times from its first sample and
/// the arm angle planned at each. Fixed size, `Copy`: a triple buffer hands
/// it over.
#[derive(Clone, Copy, Debug)]
pub struct LambdaPlan {
    /// 0: no plan. Every new plan has a new id.
    pub id: u64,
    /// When it was made \[ns, the controller's clock\].
    pub made_ns: i64,
    /// The IK branch it is planned on.
    pub branch: Branch,
    /// Samples planned (up to the blocking point of a blocked path).
    pub len: usize,
    /// TCP positions \[m\], base frame.
    pub p_base_m: [[f64; 3]; PLAN_CAPACITY],
    /// TCP orientations (unit quaternion i, j, k, w), base frame.
    pub q_base_xyzw: [[f64; 4]; PLAN_CAPACITY],
    /// Time of each sample from the first \[s\].
    pub t_s: [f64; PLAN_CAPACITY],
    /// The planned arm angle \[rad\].
    pub lambda_rad: [f64; PLAN_CAPACITY],
    /// μ there.
    pub mu: [f64; PLAN_CAPACITY],
    /// How the plan ended (its blocking sample and joint, if any).
    pub end: PlanEnd,
    /// Mean μ over the planned samples.
    pub mean_mu: f64,
}

impl Default for LambdaPlan {
    fn default() -> Self {
        LambdaPlan {
            id: 0,
            made_ns: 0,
            branch: Branch::STANDARD,
            len: 0,
            p_base_m: [[0.0; 3]; PLAN_CAPACITY],
            q_base_xyzw: [[0.0, 0.0, 0.0, 1.0]; PLAN_CAPACITY],
            t_s: [0.0; PLAN_CAPACITY],
            lambda_rad: [0.0; PLAN_CAPACITY],
            mu: [0.0; PLAN_CAPACITY],
            end: PlanEnd::Completed,
            mean_mu: 0.0,
        }
    }
}

impl LambdaPlan {
    /// Sample `k`'s pose.
    pub fn pose(&self, k: usize) -> Option<Isometry3<f64>> {
        let p = self.p_base_m.get(k)?;
        let q = self.q_base_xyzw.get(k)?;
        let rot =
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
        Some(Isometry3::from_parts(
            Vector3::new(p[0], p[1], p[2]).into(),
            rot,
        ))
    }

    /// The sample nearest to `pose` by position plus
    /// [`ROTATION_WEIGHT_M_PER_RAD`]·angle, searched from `hint` over the
    /// next 32 samples and the 4 before it (every sample without a hint),
    /// with that distance \[m\]. `None` for an empty plan. No alloc.
    pub fn nearest(&self, pose: &Isometry3<f64>, hint: Option<usize>) -> Option<(usize, f64)> {
        let n = self.len.min(PLAN_CAPACITY);
        if n == 0 {
            return None;
        }
        let (lo, hi) = match hint {
            Some(h) => (h.saturating_sub(4).min(n - 1), (h + 33).min(n)),
            None => (0, n),
        };
        let x = pose.translation.vector;
        let r = pose.rotation;
        let mut best: Option<(usize, f64)> = None;
        for k in lo..hi {
            let (Some(p), Some(q)) = (self.p_base_m.get(k), self.q_base_xyzw.get(k)) else {
                break;
            };
            let dx = ((x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2) + (x[2] - p[2]).powi(2)).sqrt();
            // angle between unit quaternions: 2·acos|⟨a, b⟩|
            let dot = (r.i * q[0] + r.j * q[1] + r.k * q[2] + r.w * q[3])
                .abs()
                .min(1.0);
            let d = dx + ROTATION_WEIGHT_M_PER_RAD * 2.0 * dot.acos();
            if best.is_none_or(|(_, b)| d < b) {
                best = Some((k, d));
            }
        }
        best
    }

    /// The planned λ \[rad\] `lead_s` after sample `k` (linear between
    /// samples, along the shorter arc), or at the plan's last sample.
    pub fn lambda_after(&self, k: usize, lead_s: f64) -> Option<f64> {
        let n = self.len.min(PLAN_CAPACITY);
        if k >= n {
            return None;
        }
        let t = self.t_s.get(k)? + lead_s.max(0.0);
        let mut j = k;
        while j + 1 < n && self.t_s.get(j + 1).is_some_and(|&tj| tj <= t) {
            j += 1;
        }
        let l0 = *self.lambda_rad.get(j)?;
        if j + 1 >= n {
            return Some(l0);
        }
        let (t0, t1) = (self.t_s[j], self.t_s[j + 1]);
        let u = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d = crate::kinematics::rotation::wrap_angle(self.lambda_rad[j + 1] - l0);
        Some(l0 + u * d)
    }
}

impl LambdaPlan {
    /// Where the planned λ turns \[rad, unwrapped from sample `k`'s\]: the
    /// λ at the last sample, within `ahead_s` of sample `k`, before the
    /// plan's λ first moves against its first direction of motion (the
    /// plan's λ at `k` + `ahead_s` if it never does). A goal there lets the
    /// λ filter run at its rate toward it and brake in time for the turn;
    /// a goal only a lead ahead would keep it braking.
    pub fn lambda_turn(&self, k: usize, ahead_s: f64) -> Option<f64> {
        let n = self.len.min(PLAN_CAPACITY);
        let t0 = *self.t_s.get(k)?;
        let mut lam = *self.lambda_rad.get(k)?;
        let mut dir = 0.0f64;
        let mut j = k;
        while j + 1 < n && self.t_s[j + 1] - t0 <= ahead_s {
            let d = crate::kinematics::rotation::wrap_angle(
                self.lambda_rad[j + 1] - self.lambda_rad[j],
            );
            if d != 0.0 {
                if dir != 0.0 && d.signum() != dir {
                    break;
                }
                dir = d.signum();
            }
            lam += d;
            j += 1;
        }
        Some(lam)
    }
}

/// The path ahead of a stream without an announced path: the newest pose
/// moved on at the twist between the two newest samples (`prev`, `dt_s`
/// before `last`), one pose every `step_s` for `horizon_s`, into `poses`
/// and `times_s` (from 0, `last` first). Returns how many were written
/// (up to the shorter slice). A stream at rest extrapolates to rest. No
/// alloc.
pub fn extrapolate_into(
    last: &Isometry3<f64>,
    prev: &Isometry3<f64>,
    dt_s: f64,
    horizon_s: f64,
    step_s: f64,
    poses: &mut [Isometry3<f64>],
    times_s: &mut [f64],
) -> usize {
    let cap = poses.len().min(times_s.len());
    if cap == 0 || !(step_s > 0.0 && horizon_s.is_finite()) {
        return 0;
    }
    let (v, w) = if dt_s > 0.0 && dt_s.is_finite() {
        (
            (last.translation.vector - prev.translation.vector) / dt_s,
            // ω in the newest sample's frame: R_last = R_prev · exp(ω̂ dt)
            (prev.rotation.inverse() * last.rotation).scaled_axis() / dt_s,
        )
    } else {
        (Vector3::zeros(), Vector3::zeros())
    };
    let n = ((horizon_s.max(0.0) / step_s).floor() as usize + 1).min(cap);
    for k in 0..n {
        let t = k as f64 * step_s;
        let rot = last.rotation * UnitQuaternion::from_scaled_axis(w * t);
        poses[k] = Isometry3::from_parts((last.translation.vector + v * t).into(), rot);
        times_s[k] = t;
    }
    n
}

/// The planner behind [`LambdaPlan`]s: tables for [`PLAN_CAPACITY`]
/// samples, allocated once by [`HorizonPlanner::new`]; planning allocates
/// nothing.
#[derive(Clone, Debug)]
pub struct HorizonPlanner {
    planner: Planner,
    next_id: u64,
    /// The input sample of each planned one.
    index: Box<[usize; PLAN_CAPACITY]>,
    /// Rows of the last plan.
    rows: usize,
}

impl HorizonPlanner {
    /// A planner for `robot` on `grid` (allocates its tables).
    pub fn new(
        robot: &RobotModel,
        grid: &SweepGrid,
        params: PlanParams,
    ) -> Result<Self, PlanSetupError> {
        Ok(HorizonPlanner {
            planner: Planner::new(robot, grid, PLAN_CAPACITY, params)?,
            next_id: 1,
            index: Box::new([0; PLAN_CAPACITY]),
            rows: 0,
        })
    }

    /// The branch it plans on.
    pub fn branch(&self) -> Branch {
        self.planner.params().branch
    }

    /// The λ of the admissible cell of the first row within two cells of
    /// `lambda_rad`, nearest to it.
    fn nearest_admissible(&self, lambda_rad: f64) -> Option<f64> {
        let m = self.planner.n_lambda();
        let step = 2.0 * core::f64::consts::PI / m.max(1) as f64;
        let x = (lambda_rad + core::f64::consts::PI) / step;
        if !x.is_finite() {
            return None;
        }
        let j0 = x.round() as i64;
        let adm = self.planner.row_admissible(0);
        [0i64, -1, 1, -2, 2].iter().find_map(|d| {
            let j = (j0 + d).rem_euclid(m as i64) as usize;
            adm.get(j)
                .copied()
                .unwrap_or(false)
                .then(|| self.planner.lambda_of(j))
        })
    }

    /// Where the greedy rule would be trapped on the last plan's samples:
    /// the first sample (index within the plan) at which the admissible run
    /// of cells holding its λ has closed, or `None` if it gets through. The
    /// rule as the follower runs it, on the grid: from the cell nearest to
    /// `start_lambda_rad`, each sample step moves λ toward the best μ of the
    /// run that holds it, by at most the λ rate cap, stepping off cells that
    /// close under it. No alloc.
    pub fn greedy_blocked_at(&self, start_lambda_rad: f64) -> Option<usize> {
        let pl = &self.planner;
        let m = pl.n_lambda();
        if m == 0 || self.rows == 0 {
            return None;
        }
        let step = 2.0 * core::f64::consts::PI / m as f64;
        let x = (self.nearest_admissible(start_lambda_rad)? + core::f64::consts::PI) / step;
        let mut j = (x.round() as i64).rem_euclid(m as i64) as usize;
        let rate = pl.params().lambda_rate_max_rad_s;
        for k in 1..self.rows {
            let (_, dt) = pl.row_s_dt(k - 1);
            let reach = ((rate * dt.max(0.0)) / step + 1e-9).floor() as usize;
            let adm = pl.row_admissible(k);
            let mu = pl.row_mu(k);
            let ok = |c: usize| adm.get(c).copied().unwrap_or(false);
            let cell = |from: usize, d: i64| (from as i64 + d).rem_euclid(m as i64) as usize;
            // the cell it can stand on: its own, or the nearest within reach
            let Some(d0) = (0..=reach as i64)
                .flat_map(|d| [d, -d])
                .find(|&d| ok(cell(j, d)))
            else {
                return Some(k);
            };
            j = cell(j, d0);
            let left = reach.saturating_sub(d0.unsigned_abs() as usize) as i64;
            // the best μ of the run holding j (its peak), and a step toward it
            let mut best = (0i64, mu.get(j).copied().unwrap_or(f64::NAN));
            for dir in [-1i64, 1] {
                for d in 1..m as i64 {
                    let c = cell(j, dir * d);
                    if !ok(c) {
                        break;
                    }
                    let v = mu.get(c).copied().unwrap_or(f64::NAN);
                    if best.1.is_nan() || v > best.1 {
                        best = (dir * d, v);
                    }
                }
            }
            j = cell(j, best.0.clamp(-left, left));
        }
        None
    }

    /// Shortest time between planned samples \[s\]: [`CELLS_PER_SAMPLE`]
    /// grid cells at the λ rate cap, so that a sample step can hold a
    /// fraction of the rate (the grid moves λ by whole cells).
    pub fn min_sample_dt_s(&self) -> f64 {
        let step = 2.0 * core::f64::consts::PI / self.planner.n_lambda().max(1) as f64;
        CELLS_PER_SAMPLE * step / self.planner.params().lambda_rate_max_rad_s
    }

    /// Plans λ along `poses` at times `t_s` (from the first, increasing)
    /// from `start`, and writes the plan, made at `now_ns`, into `out`.
    /// Samples closer than [`HorizonPlanner::min_sample_dt_s`] to the last
    /// one taken are skipped (the last pose is always taken), up to
    /// [`PLAN_CAPACITY`] samples. Poses without a projection end the path
    /// before them. No alloc.
    pub fn plan(
        &mut self,
        robot: &RobotModel,
        poses: &[Isometry3<f64>],
        t_s: &[f64],
        start: Start,
        now_ns: i64,
        out: &mut LambdaPlan,
    ) -> Result<PlanSummary, PlanError> {
        let n = poses.len().min(t_s.len());
        let min_dt = self.min_sample_dt_s();
        // the input samples taken: the first, every one at least min_dt
        // after the last taken, and the last
        let mut taken = 0usize;
        let mut last_t = f64::NEG_INFINITY;
        let mut s = 0.0;
        let mut hint = 0.0;
        let mut prev: Option<usize> = None;
        for k in 0..n {
            if taken >= PLAN_CAPACITY {
                break;
            }
            if k + 1 < n && k > 0 && t_s[k] - last_t < min_dt {
                continue;
            }
            let Ok(p) = project(robot, &poses[k], hint) else {
                break;
            };
            hint = p.gamma_ref_rad;
            if let Some(j) = prev {
                s += (poses[k].translation.vector - poses[j].translation.vector).norm()
                    + ROTATION_WEIGHT_M_PER_RAD * poses[k].rotation.angle_to(&poses[j].rotation);
                // the time from the previous sample taken to this one
                self.planner
                    .set_sample_dt(taken - 1, (t_s[k] - t_s[j]).max(0.0));
            }
            self.planner.set_sample(robot, taken, &p, s, 0.0);
            self.index[taken] = k;
            taken += 1;
            last_t = t_s[k];
            prev = Some(k);
        }
        let used = taken;
        self.rows = used;
        if used == 0 {
            out.len = 0;
            return Err(PlanError::BadRange);
        }
        // a λ at an interval's end may round to a cell just outside it
        let start = match start {
            Start::Lambda(l) => Start::Lambda(self.nearest_admissible(l).unwrap_or(l)),
            free => free,
        };
        let sum = self.planner.plan(0, used, start)?;
        out.id = self.next_id;
        self.next_id += 1;
        out.made_ns = now_ns;
        out.branch = self.planner.params().branch;
        out.len = sum.len.min(used);
        out.end = sum.end;
        out.mean_mu = sum.mean_mu;
        for k in 0..out.len {
            let i = self.index[k];
            let (Some(pose), Some(&l), Some(&m)) = (
                poses.get(i),
                self.planner.lambda_rad().get(k),
                self.planner.mu().get(k),
            ) else {
                out.len = k;
                break;
            };
            let v = pose.translation.vector;
            out.p_base_m[k] = [v[0], v[1], v[2]];
            let q = pose.rotation;
            out.q_base_xyzw[k] = [q.i, q.j, q.k, q.w];
            out.t_s[k] = t_s[i];
            out.lambda_rad[k] = l;
            out.mu[k] = m;
        }
        Ok(sum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{fk, ik, Joints};

    fn line(robot: &RobotModel) -> (Vec<Isometry3<f64>>, Vec<f64>) {
        let q0 = Joints::from([0.2, 0.7, -0.3, -1.3, 0.4, 0.8, 0.1]);
        let mut q1 = q0;
        q1[0] += 0.3;
        q1[5] -= 0.2;
        let poses = (0..=200)
            .map(|k| {
                let q = q0 + (q1 - q0) * (k as f64 / 200.0);
                crate::kinematics::reference::chain(robot, &q).t_base_tcp
            })
            .collect();
        (poses, (0..=200).map(|k| k as f64 * 0.01).collect())
    }

    /// A map whose run holding λ forks: from sample 10 on the cells of the
    /// μ peak close, the ones left of them stay open.
    fn fork(hp: &mut HorizonPlanner, closes: bool) {
        let m = hp.planner.n_lambda();
        for k in 0..20 {
            let mu: Vec<f64> = (0..m)
                .map(|j| 0.1 - (j as f64 - 180.0).abs() * 1e-4)
                .collect();
            let adm: Vec<bool> = (0..m)
                .map(|j| (100..=200).contains(&j) && !(closes && k >= 10 && j >= 150))
                .collect();
            hp.planner
                .set_row(k, k as f64 * 0.01, 0.1, &mu, &adm, &vec![1.0; m]);
        }
        hp.rows = 20;
    }

    #[test]
    fn the_greedy_rule_is_caught_where_its_run_closes() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let grid = SweepGrid::one_degree();
        let params = PlanParams {
            lambda_rate_max_rad_s: 0.5,
            ..PlanParams::default()
        };
        let mut hp = HorizonPlanner::new(&robot, &grid, params).unwrap();
        let start = hp.planner.lambda_of(140);
        fork(&mut hp, false);
        assert_eq!(hp.greedy_blocked_at(start), None);
        fork(&mut hp, true);
        // 0.5 rad/s for 0.1 s: 2 cells a step, from 140 to 158 by sample 9
        assert_eq!(hp.greedy_blocked_at(start), Some(10));
        // the plan stays left of the closing cells and gets through
        let sum = hp.planner.plan(0, 20, Start::Lambda(start)).unwrap();
        assert_eq!(sum.end, PlanEnd::Completed);
        assert!(hp.planner.cells().iter().skip(10).all(|&c| c < 150));
        // a start already past the fork's reach is blocked at once
        assert_eq!(hp.greedy_blocked_at(hp.planner.lambda_of(199)), Some(10));
    }

    #[test]
    fn a_plan_is_admissible_rate_bounded_and_spaced() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let grid = SweepGrid::one_degree();
        let params = PlanParams {
            lambda_rate_max_rad_s: 0.8,
            ..PlanParams::default()
        };
        let mut hp = HorizonPlanner::new(&robot, &grid, params).unwrap();
        let (poses, times) = line(&robot);
        let mut plan = LambdaPlan::default();
        let sum = hp
            .plan(&robot, &poses, &times, Start::Free, 7, &mut plan)
            .unwrap();
        assert_eq!(sum.end, PlanEnd::Completed);
        assert_eq!(plan.made_ns, 7);
        let dt_min = hp.min_sample_dt_s();
        assert!((dt_min - 3.0 * 1f64.to_radians() / 0.8).abs() < 1e-12);
        assert_eq!(plan.t_s[plan.len - 1], 2.0, "the last pose is always taken");
        for k in 0..plan.len {
            let pose = plan.pose(k).unwrap();
            let p = project(&robot, &pose, 0.0).unwrap();
            let q = ik(&robot, &p, plan.lambda_rad[k], Branch::STANDARD).unwrap();
            let margin = params.margin_rad;
            for i in 0..7 {
                assert!(
                    q[i].abs() <= robot.limits.position_rad[i] - margin + 1e-9,
                    "sample {k} A{}",
                    i + 1
                );
            }
            // its λ is the arm angle of that configuration
            let l = fk(&robot, &q, 0.0).unwrap().lambda_rad;
            assert!(crate::kinematics::rotation::wrap_angle(l - plan.lambda_rad[k]).abs() < 1e-9);
            if k > 0 {
                let dt = plan.t_s[k] - plan.t_s[k - 1];
                assert!(
                    k == plan.len - 1 || dt >= dt_min - 1e-12,
                    "samples {dt} s apart"
                );
                let dl = crate::kinematics::rotation::wrap_angle(
                    plan.lambda_rad[k] - plan.lambda_rad[k - 1],
                );
                assert!(dl.abs() <= 0.8 * dt + 1e-9, "λ rate {} rad/s", dl / dt);
            }
        }
    }

    #[test]
    fn nearest_sample_by_position_and_orientation() {
        let robot = RobotModel::kuka_iiwa14_r820();
        let grid = SweepGrid::one_degree();
        let mut hp = HorizonPlanner::new(&robot, &grid, PlanParams::default()).unwrap();
        let (mut poses, times) = line(&robot);
        // a pure rotation: one position, the orientation tells the samples apart
        let p0 = poses[0];
        for (k, p) in poses.iter_mut().enumerate() {
            let turn = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4 * k as f64 / 200.0);
            *p = Isometry3::from_parts(p0.translation, p0.rotation * turn);
        }
        let mut plan = LambdaPlan::default();
        hp.plan(&robot, &poses, &times, Start::Free, 0, &mut plan)
            .unwrap();
        for k in 0..plan.len {
            let pose = plan.pose(k).unwrap();
            assert_eq!(plan.nearest(&pose, None).map(|x| x.0), Some(k));
            assert_eq!(
                plan.nearest(&pose, Some(k.saturating_sub(3))).map(|x| x.0),
                Some(k)
            );
        }
        let far = Isometry3::translation(5.0, 0.0, 0.0) * p0;
        assert!(plan.nearest(&far, None).unwrap().1 > ON_PLAN_MAX_M);
    }

    #[test]
    fn extrapolation_continues_the_twist() {
        let a = Isometry3::from_parts(
            Vector3::new(0.5, 0.1, 0.6).into(),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
        );
        let w = Vector3::new(0.2, -0.5, 0.9);
        let v = Vector3::new(0.1, -0.05, 0.02);
        let at = |t: f64| {
            Isometry3::from_parts(
                (a.translation.vector + v * t).into(),
                a.rotation * UnitQuaternion::from_scaled_axis(w * t),
            )
        };
        let mut poses = [Isometry3::identity(); 64];
        let mut times = [0.0; 64];
        let n = extrapolate_into(&at(0.01), &at(0.0), 0.01, 0.5, 0.01, &mut poses, &mut times);
        assert_eq!(n, 51);
        for k in 0..n {
            let want = at(0.01 + times[k]);
            assert!((poses[k].translation.vector - want.translation.vector).norm() < 1e-12);
            assert!(poses[k].rotation.angle_to(&want.rotation) < 1e-12);
        }
        // more than fits: as many as fit
        assert_eq!(
            extrapolate_into(&a, &a, 0.01, 5.0, 0.01, &mut poses, &mut times),
            64
        );
    }

    #[test]
    fn the_turn_is_where_the_planned_lambda_reverses() {
        let mut plan = LambdaPlan {
            id: 1,
            len: 30,
            ..LambdaPlan::default()
        };
        for k in 0..30 {
            plan.t_s[k] = 0.05 * k as f64;
            // up by 0.1 rad per sample until sample 10, holding at 12..14, then down
            plan.lambda_rad[k] = if k <= 10 {
                3.0 + 0.1 * k as f64
            } else if k < 15 {
                4.0
            } else {
                4.0 - 0.1 * (k - 14) as f64
            };
        }
        // unwrapped across +π: 3.0 + 1.0 = 4.0, not 4.0 − 2π
        let turn = plan.lambda_turn(0, 10.0).unwrap();
        assert!((turn - 4.0).abs() < 1e-12, "{turn}");
        // within 0.25 s only five samples are seen
        assert!((plan.lambda_turn(0, 0.25).unwrap() - 3.5).abs() < 1e-12);
        // from the hold, the motion down, for the 0.5 s looked at
        assert!((plan.lambda_turn(12, 0.5).unwrap() - 3.2).abs() < 1e-9);
    }
}
