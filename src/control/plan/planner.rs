//! The planner's tables and their rows: each path sample's admissible
//! cells, μ and arm-angle rate bound.

use super::relax::RelaxWork;
use super::types::{PlanParams, PlanSetupError, RowState};
use crate::kinematics::admissible::{admissible_set_into, JointFunctions, PositionLimits};
use crate::kinematics::ik::elbow_triangle;
use crate::kinematics::{
    AdmissibleSet, KinError, NullSpaceCoeffs, RobotModel, SweepGrid, TaskParams,
};
use core::f64::consts::PI;

/// The planner's tables and work space: capacity × m cells, allocated once.
#[derive(Clone, Debug)]
pub struct Planner {
    pub(super) params: PlanParams,
    limits: PositionLimits,
    v_max_rad_s: [f64; 7],
    pub(super) m: usize,
    pub(super) step_rad: f64,
    pub(super) cap: usize,
    pub(super) cos: Vec<f64>,
    pub(super) sin: Vec<f64>,
    pub(super) mu: Vec<f64>,
    pub(super) adm: Vec<bool>,
    pub(super) rate: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) dt: Vec<f64>,
    pub(super) state: Vec<RowState>,
    pub(super) jf: Vec<JointFunctions>,
    pub(super) back: Vec<u16>,
    pub(super) v_prev: Vec<f64>,
    pub(super) v_cur: Vec<f64>,
    pub(super) m_prev: Vec<f64>,
    pub(super) m_cur: Vec<f64>,
    pub(super) out_cell: Vec<u16>,
    pub(super) out_lambda: Vec<f64>,
    pub(super) out_mu: Vec<f64>,
    pub(super) out_s: Vec<f64>,
    pub(super) out_dt: Vec<f64>,
    pub(super) out_len: usize,
    pub(super) dstep: Vec<f64>,
    pub(super) work: RelaxWork,
    set_work: AdmissibleSet,
}

impl Planner {
    /// A planner for paths of up to `capacity` samples on `grid`, for
    /// `robot` (its joint position limits less the margin and its velocity
    /// limits are taken now). Allocates every table (about 20·m bytes per
    /// sample). Errors on an empty capacity or a parameter out of range.
    pub fn new(
        robot: &RobotModel,
        grid: &SweepGrid,
        capacity: usize,
        params: PlanParams,
    ) -> Result<Planner, PlanSetupError> {
        let m = grid.len();
        if capacity == 0 || m > u16::MAX as usize || capacity > 1_000_000 {
            return Err(PlanSetupError::BadSize);
        }
        if !(params.margin_rad.is_finite() && params.margin_rad >= 0.0) {
            return Err(PlanSetupError::BadParam("margin_rad"));
        }
        if !(params.velocity_share > 0.0 && params.velocity_share <= 1.0) {
            return Err(PlanSetupError::BadParam("velocity_share"));
        }
        if !(params.lambda_rate_max_rad_s > 0.0 && params.lambda_rate_max_rad_s.is_finite()) {
            return Err(PlanSetupError::BadParam("lambda_rate_max_rad_s"));
        }
        if !(params.motion_penalty >= 0.0 && params.motion_penalty.is_finite()) {
            return Err(PlanSetupError::BadParam("motion_penalty"));
        }
        let cells = capacity * m;
        let (sin, cos): (Vec<f64>, Vec<f64>) = (0..m).map(|j| grid.lambda(j).sin_cos()).unzip();
        Ok(Planner {
            params,
            limits: PositionLimits::new(robot, params.margin_rad),
            v_max_rad_s: core::array::from_fn(|i| {
                params.velocity_share * robot.limits.velocity_rad_s[i]
            }),
            m,
            step_rad: grid.step_rad(),
            cap: capacity,
            cos,
            sin,
            mu: vec![f64::NAN; cells],
            adm: vec![false; cells],
            rate: vec![0.0; cells],
            s: vec![0.0; capacity],
            dt: vec![0.0; capacity],
            state: vec![RowState::Unset; capacity],
            jf: vec![JointFunctions::ZERO; capacity],
            back: vec![0; cells],
            v_prev: vec![f64::NEG_INFINITY; m],
            v_cur: vec![f64::NEG_INFINITY; m],
            m_prev: vec![0.0; m],
            m_cur: vec![0.0; m],
            out_cell: vec![0; capacity],
            out_lambda: vec![0.0; capacity],
            out_mu: vec![0.0; capacity],
            out_s: vec![0.0; capacity],
            out_dt: vec![0.0; capacity],
            out_len: 0,
            dstep: (0..=m / 2).map(|d| d as f64 * grid.step_rad()).collect(),
            work: RelaxWork::new(m),
            set_work: AdmissibleSet::default(),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &PlanParams {
        &self.params
    }

    /// Rows the tables hold.
    pub fn capacity(&self) -> usize {
        self.cap
    }

    /// Grid points m.
    pub fn n_lambda(&self) -> usize {
        self.m
    }

    /// λ_j \[rad\] of grid cell j.
    pub fn lambda_of(&self, j: usize) -> f64 {
        -PI + j as f64 * self.step_rad
    }

    /// Sets the time \[s\] from row `row`'s sample to the next (as
    /// `dt_s` of [`Planner::set_sample`]), for a caller that learns it only
    /// with the next sample. Ignored for `row` ≥ capacity. No alloc.
    pub fn set_sample_dt(&mut self, row: usize, dt_s: f64) {
        if let Some(d) = self.dt.get_mut(row) {
            *d = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        }
    }

    /// Fills row `row` from pose p (eq. 20) at path parameter `s`, with
    /// `dt_s` ≥ 0 the time \[s\] from this sample to the next: μ on the grid
    /// (App. A), admissibility from the closed-form intervals (eqs. 49–59)
    /// and ω from the closed-form slopes. A pose without arm angles on the
    /// branch (out of reach, q4 beyond its limit) is stored as such (every
    /// cell blocked). Ignored for `row` ≥ capacity. No alloc.
    pub fn set_sample(
        &mut self,
        robot: &RobotModel,
        row: usize,
        p: &TaskParams,
        s: f64,
        dt_s: f64,
    ) {
        if row >= self.cap {
            return;
        }
        let (m, lo, hi) = (self.m, row * self.m, (row + 1) * self.m);
        self.s[row] = s;
        self.dt[row] = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        let (Some(mu), Some(adm), Some(rate)) = (
            self.mu.get_mut(lo..hi),
            self.adm.get_mut(lo..hi),
            self.rate.get_mut(lo..hi),
        ) else {
            return;
        };
        adm.fill(false);
        let fail = |e: KinError| RowState::Unreachable(e);
        let tri = if p.is_finite() {
            elbow_triangle(robot, p.r_ref_m)
        } else {
            Err(KinError::NonFinite)
        };
        let tri = match tri {
            Ok(t) => t,
            Err(e) => {
                self.state[row] = fail(e);
                return;
            }
        };
        let trig = p.trig();
        let Some(jf) = self.jf.get_mut(row) else {
            return;
        };
        if let Err(e) = admissible_set_into(
            &self.limits,
            p,
            &trig,
            &tri,
            self.params.branch,
            &mut self.set_work,
            jf,
        ) {
            self.state[row] = fail(e);
            return;
        }
        NullSpaceCoeffs::with_trig(robot, &trig, tri).mu_slice(&self.cos, &self.sin, mu);
        for x in mu.iter_mut() {
            *x = x.max(0.0).sqrt();
        }
        jf.lambda_rate_limit_slice(
            &self.cos,
            &self.sin,
            &self.v_max_rad_s,
            self.params.lambda_rate_max_rad_s,
            rate,
        );
        let per_rad = 1.0 / self.step_rad;
        for iv in self.set_work.intervals() {
            // grid cells λ_j ∈ [lo, hi], decided at the edges as `unwrap_into`
            let mut a = ((iv.lo_rad + PI) * per_rad).ceil() as i64;
            let mut b = ((iv.hi_rad + PI) * per_rad).floor() as i64;
            let at = |j: i64| -PI + j as f64 * self.step_rad;
            if at(a - 1) >= iv.lo_rad {
                a -= 1;
            } else if at(a) < iv.lo_rad {
                a += 1;
            }
            if at(b + 1) <= iv.hi_rad {
                b += 1;
            } else if at(b) > iv.hi_rad {
                b -= 1;
            }
            let mut j = a;
            while j <= b && j < a + m as i64 {
                if let Some(x) = adm.get_mut(j.rem_euclid(m as i64) as usize) {
                    *x = true;
                }
                j += 1;
            }
        }
        self.state[row] = RowState::Ok;
    }

    /// Fills row `row` from raw tables (for tests and callers with their own
    /// map): μ, admissibility and ω \[rad/s\] per grid cell (slices of the
    /// grid's length; shorter ones leave the rest inadmissible). Blocks on
    /// such rows are [`BlockCause::Unlabelled`](super::types::BlockCause::Unlabelled). No alloc.
    pub fn set_row(
        &mut self,
        row: usize,
        s: f64,
        dt_s: f64,
        mu: &[f64],
        admissible: &[bool],
        rate_rad_s: &[f64],
    ) {
        if row >= self.cap {
            return;
        }
        let (lo, hi) = (row * self.m, (row + 1) * self.m);
        self.s[row] = s;
        self.dt[row] = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        if let (Some(dm), Some(da), Some(dr)) = (
            self.mu.get_mut(lo..hi),
            self.adm.get_mut(lo..hi),
            self.rate.get_mut(lo..hi),
        ) {
            for j in 0..dm.len() {
                let (x, a, r) = (mu.get(j), admissible.get(j), rate_rad_s.get(j));
                dm[j] = x.copied().unwrap_or(f64::NAN);
                da[j] = a.copied().unwrap_or(false) && x.is_some_and(|x| x.is_finite());
                dr[j] = r.copied().filter(|r| *r >= 0.0).unwrap_or(0.0);
            }
        }
        self.state[row] = RowState::Raw;
    }

    /// μ of row `row` per grid cell (NaN where unset or unreachable).
    pub fn row_mu(&self, row: usize) -> &[f64] {
        self.mu.get(row * self.m..(row + 1) * self.m).unwrap_or(&[])
    }

    /// Admissibility of row `row` per grid cell.
    pub fn row_admissible(&self, row: usize) -> &[bool] {
        self.adm
            .get(row * self.m..(row + 1) * self.m)
            .unwrap_or(&[])
    }

    /// ω of row `row` per grid cell \[rad/s\].
    pub fn row_rate(&self, row: usize) -> &[f64] {
        self.rate
            .get(row * self.m..(row + 1) * self.m)
            .unwrap_or(&[])
    }

    /// Path parameter and step time of row `row`.
    pub fn row_s_dt(&self, row: usize) -> (f64, f64) {
        (
            self.s.get(row).copied().unwrap_or(f64::NAN),
            self.dt.get(row).copied().unwrap_or(f64::NAN),
        )
    }

    /// The grid cells of the last plan, one per planned sample.
    pub fn cells(&self) -> &[u16] {
        self.out_cell.get(..self.out_len).unwrap_or(&[])
    }

    /// λ(s) \[rad\] of the last plan, in [−π, π), one per planned sample.
    pub fn lambda_rad(&self) -> &[f64] {
        self.out_lambda.get(..self.out_len).unwrap_or(&[])
    }

    /// μ(s) of the last plan.
    pub fn mu(&self) -> &[f64] {
        self.out_mu.get(..self.out_len).unwrap_or(&[])
    }

    /// s of the last plan's samples.
    pub fn s(&self) -> &[f64] {
        self.out_s.get(..self.out_len).unwrap_or(&[])
    }
}
