//! The arm angle planned along a path: dynamic programming over the
//! (s, λ) grid (the null-space map of Sec. 5.2.2, Figure 11, searched as
//! a whole instead of followed greedily; the method of Ferrentino et al.'s
//! dynamic-programming framework for redundant robots along prescribed
//! paths).
//!
//! Grid: the path samples k = 0..n−1 × the sweep's λ grid (λ_j = −π + j·Δλ
//! on the circle, j = 0..m−1, so a step across ±π is one cell). A node
//! (k, j) is admissible where every joint limit less the margin holds, from
//! the closed-form intervals (eqs. 49–59). A transition k → k+1 from cell j
//! to cell j′, d cells apart on the circle, is allowed where
//!
//! - j is admissible at k and j′ at k+1, and every cell on the short arc
//!   between them is admissible at k or at k+1 (λ moves continuously: it
//!   cannot jump over a gap of both poses);
//! - d·Δλ ≤ Δt_k · min(ω_k(j), ω_{k+1}(j′)), where ω is the arm-angle rate
//!   at which no joint exceeds its velocity limit (share `velocity_share`)
//!   through the self-motion, from the closed-form slopes dq/dλ, capped by
//!   `lambda_rate_max_rad_s`.
//!
//! Objective: maximize Σ_k μ(k, j_k) − w·Σ_k d_k·Δλ (w: `motion_penalty`),
//! ties to the least motion Σ d_k. The joint motion along the path itself is
//! not part of the bound (the follower's time scaling takes it), nor is
//! acceleration: the plan reports its peak λ acceleration
//! ([`PlanSummary::peak_lambda_accel_rad_s2`]) for the tracking filter.
//!
//! Where no continuation exists, the plan reports the first sample k where
//! every λ path is blocked, and the joint that blocks it: the joint beyond
//! its limit, at pose k, at the most of the cells reachable at k − 1 (ties
//! to the lower joint number). The plan up to k − 1 is kept.
//!
//! [`Planner`] holds fixed tables for up to `capacity` samples, allocated
//! once by [`Planner::new`]; [`Planner::set_sample`] fills one row and
//! [`Planner::plan`] searches, both without allocation, so that a planner
//! thread can replan every few milliseconds. Rows are addressed in a ring
//! (the plan may start at any row and wrap), for a receding horizon.

use crate::kinematics::admissible::{admissible_set_into, JointFunctions, PositionLimits};
use crate::kinematics::ik::elbow_triangle;
use crate::kinematics::{
    AdmissibleSet, Branch, JointBound, KinError, NullSpaceCoeffs, RobotModel, SweepGrid, TaskParams,
};
use core::f64::consts::PI;

/// Parameters of the planner.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanParams {
    /// IK branch (locked along the path).
    pub branch: Branch,
    /// Margin subtracted from every joint position limit \[rad\].
    pub margin_rad: f64,
    /// Share of the joint velocity limits the self-motion may use, in (0, 1].
    pub velocity_share: f64,
    /// Cap on |dλ/dt| \[rad/s\], > 0.
    pub lambda_rate_max_rad_s: f64,
    /// w: objective units of μ given up per radian of λ motion, ≥ 0.
    pub motion_penalty: f64,
}

impl Default for PlanParams {
    /// The standard branch, the controller's margin (2°), 97 % of the
    /// velocity limits, 3 rad/s (the follower's λ rate bound), w = 1e-6
    /// per rad: it decides only between paths whose Σ μ differ by less than
    /// a millionth per radian of motion.
    fn default() -> Self {
        PlanParams {
            branch: Branch::STANDARD,
            margin_rad: 2f64.to_radians(),
            velocity_share: 0.97,
            lambda_rate_max_rad_s: 3.0,
            motion_penalty: 1e-6,
        }
    }
}

/// Why a planner could not be set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanSetupError {
    /// Capacity 0, or the grid has more than 65,535 points.
    BadSize,
    /// A parameter out of its range (the name).
    BadParam(&'static str),
}

impl core::fmt::Display for PlanSetupError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanSetupError::BadSize => f.write_str("planner size out of range"),
            PlanSetupError::BadParam(p) => write!(f, "planner parameter {p} out of range"),
        }
    }
}

impl std::error::Error for PlanSetupError {}

/// Why a plan call was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanError {
    /// `n` is 0 or above the capacity, or `first` is beyond it.
    BadRange,
    /// A row of the range was never filled.
    RowNotSet(usize),
}

impl core::fmt::Display for PlanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanError::BadRange => f.write_str("plan range out of the planner's capacity"),
            PlanError::RowNotSet(r) => write!(f, "plan row {r} not set"),
        }
    }
}

impl std::error::Error for PlanError {}

/// Where the plan starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// Any admissible arm angle of the first sample (an arm not yet there).
    Free,
    /// The grid cell nearest to this arm angle \[rad\] (the arm's λ).
    Lambda(f64),
}

/// What blocks the path at a sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BlockCause {
    /// This joint's limit (less the margin).
    JointLimit(JointBound),
    /// The pose has no arm angle at all on the branch (r_ref out of reach,
    /// or |q4| beyond its limit: [`KinError`]).
    Unreachable(KinError),
    /// A row given as raw tables ([`Planner::set_row`]): no joints to ask.
    Unlabelled,
}

/// How a plan ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlanEnd {
    /// Every sample has its arm angle.
    Completed,
    /// No λ path continues to sample `sample` (index within the plan),
    /// path parameter `s`.
    Blocked {
        /// Index within the plan (0 = its first sample).
        sample: usize,
        /// The sample's path parameter.
        s: f64,
        /// What blocks it.
        cause: BlockCause,
    },
}

/// The result of [`Planner::plan`] (the path itself: [`Planner::lambda_rad`],
/// [`Planner::mu`], [`Planner::cells`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanSummary {
    /// How it ended.
    pub end: PlanEnd,
    /// Samples planned (all of them when completed; those before the block
    /// otherwise).
    pub len: usize,
    /// Σ μ − w·Σ|Δλ| over the planned samples.
    pub score: f64,
    /// Mean μ over the planned samples (0 if none).
    pub mean_mu: f64,
    /// Σ d_k: λ motion in grid cells.
    pub motion_cells: u64,
    /// Largest |d²λ/dt²| of the planned path [rad/s²] (second differences
    /// over the sample times).
    pub peak_lambda_accel_rad_s2: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum RowState {
    Unset,
    Ok,
    Unreachable(KinError),
    Raw,
}

/// The planner's tables and work space: capacity × m cells, allocated once.
#[derive(Clone, Debug)]
pub struct Planner {
    params: PlanParams,
    limits: PositionLimits,
    v_max_rad_s: [f64; 7],
    m: usize,
    step_rad: f64,
    cap: usize,
    cos: Vec<f64>,
    sin: Vec<f64>,
    mu: Vec<f64>,
    adm: Vec<bool>,
    rate: Vec<f64>,
    s: Vec<f64>,
    dt: Vec<f64>,
    state: Vec<RowState>,
    jf: Vec<JointFunctions>,
    back: Vec<u16>,
    v_prev: Vec<f64>,
    v_cur: Vec<f64>,
    m_prev: Vec<f64>,
    m_cur: Vec<f64>,
    out_cell: Vec<u16>,
    out_lambda: Vec<f64>,
    out_mu: Vec<f64>,
    out_s: Vec<f64>,
    out_dt: Vec<f64>,
    out_len: usize,
    dstep: Vec<f64>,
    work: RelaxWork,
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
    /// such rows are [`BlockCause::Unlabelled`]. No alloc.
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

    /// Plans over the `n` rows `first, first + 1, …` (modulo the capacity)
    /// from `start`: the DP of the module header, then the path back from
    /// the best end cell. The row of each sample gives its pose, its s and
    /// the time to the next sample. Errors only on a bad range or a row
    /// never set; a blocked path is a [`PlanEnd::Blocked`] result. No alloc.
    pub fn plan(&mut self, first: usize, n: usize, start: Start) -> Result<PlanSummary, PlanError> {
        if n == 0 || n > self.cap || first >= self.cap {
            return Err(PlanError::BadRange);
        }
        let slot = |k: usize| (first + k) % self.cap;
        for k in 0..n {
            if self.state[slot(k)] == RowState::Unset {
                return Err(PlanError::RowNotSet(slot(k)));
            }
        }
        let m = self.m;
        let w_cell = self.params.motion_penalty * self.step_rad;
        // sample 0
        let r0 = slot(0);
        let start_cell = match start {
            Start::Free => None,
            Start::Lambda(l) => {
                let x = ((l + PI) / self.step_rad).round();
                Some(if x.is_finite() {
                    (x as i64).rem_euclid(m as i64) as usize
                } else {
                    0
                })
            }
        };
        let mut any = false;
        for j in 0..m {
            let ok = self.adm[r0 * m + j] && start_cell.is_none_or(|c| c == j);
            self.v_prev[j] = if ok {
                self.mu[r0 * m + j]
            } else {
                f64::NEG_INFINITY
            };
            self.m_prev[j] = 0.0;
            any |= ok;
        }
        if !any {
            // the cells "reachable before" sample 0: the start cell, or all
            for j in 0..m {
                self.v_prev[j] = if start_cell.is_none_or(|c| c == j) {
                    0.0
                } else {
                    f64::NEG_INFINITY
                };
            }
            let cause = self.block_cause(r0);
            self.out_len = 0;
            return Ok(self.summary(
                PlanEnd::Blocked {
                    sample: 0,
                    s: self.s[r0],
                    cause,
                },
                0,
            ));
        }
        for k in 0..n - 1 {
            let (ra, rb) = (slot(k), slot(k + 1));
            let (oa, ob) = (ra * m, rb * m);
            let any = relax_row(
                &RowPair {
                    dt: self.dt[ra],
                    w_cell,
                    dstep: &self.dstep,
                    adm_a: &self.adm[oa..oa + m],
                    adm_b: &self.adm[ob..ob + m],
                    rate_a: &self.rate[oa..oa + m],
                    rate_b: &self.rate[ob..ob + m],
                    mu_b: &self.mu[ob..ob + m],
                    v_prev: &self.v_prev,
                    m_prev: &self.m_prev,
                },
                &mut self.work,
                &mut self.v_cur,
                &mut self.m_cur,
                &mut self.back[ob..ob + m],
            );
            if !any {
                let cause = self.block_cause(rb);
                let len = k + 1;
                self.trace_back(first, len);
                return Ok(self.summary(
                    PlanEnd::Blocked {
                        sample: k + 1,
                        s: self.s[rb],
                        cause,
                    },
                    len,
                ));
            }
            core::mem::swap(&mut self.v_prev, &mut self.v_cur);
            core::mem::swap(&mut self.m_prev, &mut self.m_cur);
        }
        self.trace_back(first, n);
        Ok(self.summary(PlanEnd::Completed, n))
    }

    /// The best cell of `v_prev` (score, then least motion, then lowest j).
    fn best_end(&self) -> Option<usize> {
        let mut best: Option<usize> = None;
        for j in 0..self.m {
            let v = self.v_prev[j];
            if v == f64::NEG_INFINITY {
                continue;
            }
            best = match best {
                Some(b)
                    if !(v > self.v_prev[b]
                        || (v == self.v_prev[b] && self.m_prev[j] < self.m_prev[b])) =>
                {
                    Some(b)
                }
                _ => Some(j),
            };
        }
        best
    }

    /// Writes the path ending at the best cell of `v_prev` (sample len − 1).
    fn trace_back(&mut self, first: usize, len: usize) {
        self.out_len = 0;
        let Some(mut j) = self.best_end() else {
            return;
        };
        let m = self.m;
        for k in (0..len).rev() {
            let r = (first + k) % self.cap;
            self.out_cell[k] = j as u16;
            self.out_lambda[k] = self.lambda_of(j);
            self.out_mu[k] = self.mu[r * m + j];
            self.out_s[k] = self.s[r];
            self.out_dt[k] = self.dt[r];
            if k > 0 {
                j = self.back[r * m + j] as usize;
            }
        }
        self.out_len = len;
    }

    fn summary(&self, end: PlanEnd, len: usize) -> PlanSummary {
        let score = if len > 0 {
            self.best_end().map_or(0.0, |j| self.v_prev[j])
        } else {
            0.0
        };
        let cells = self.cells();
        let mut motion = 0u64;
        let mut peak = 0.0f64;
        let mut v_last: Option<f64> = None;
        for k in 1..cells.len() {
            let d = self.signed_cells(cells[k - 1] as usize, cells[k] as usize);
            motion += d.unsigned_abs();
            let t = self.out_dt[k - 1];
            let v = if t > 0.0 {
                d as f64 * self.step_rad / t
            } else {
                0.0
            };
            if let Some(vl) = v_last {
                let tm = 0.5 * (t + self.out_dt[k - 2]);
                if tm > 0.0 {
                    peak = peak.max((v - vl).abs() / tm);
                }
            }
            v_last = Some(v);
        }
        let mean_mu = if len > 0 {
            self.mu().iter().sum::<f64>() / len as f64
        } else {
            0.0
        };
        PlanSummary {
            end,
            len,
            score,
            mean_mu,
            motion_cells: motion,
            peak_lambda_accel_rad_s2: peak,
        }
    }

    /// Signed shortest step from cell a to cell b, in cells.
    fn signed_cells(&self, a: usize, b: usize) -> i64 {
        let m = self.m as i64;
        let d = (b as i64 - a as i64).rem_euclid(m);
        if d > m / 2 {
            d - m
        } else {
            d
        }
    }

    /// The joint that blocks row `rb`: the joint beyond its limit at the most
    /// of the cells reachable before it (finite `v_prev`).
    fn block_cause(&self, rb: usize) -> BlockCause {
        match self.state[rb] {
            RowState::Unreachable(e) => return BlockCause::Unreachable(e),
            RowState::Raw | RowState::Unset => return BlockCause::Unlabelled,
            RowState::Ok => {}
        }
        let jf = &self.jf[rb];
        let mut count = [[0u32; 2]; 7];
        for j in 0..self.m {
            if self.v_prev[j] == f64::NEG_INFINITY {
                continue;
            }
            let ex = jf.limits_exceeded(self.cos[j], self.sin[j]);
            for (i, e) in ex.iter().enumerate() {
                if let Some(side) = e {
                    count[i][(*side == crate::kinematics::LimitSide::Upper) as usize] += 1;
                }
            }
        }
        let mut best: Option<(usize, usize, u32)> = None;
        for (i, c) in count.iter().enumerate() {
            for (sd, &n) in c.iter().enumerate() {
                if n > 0 && best.is_none_or(|b| n > b.2) {
                    best = Some((i, sd, n));
                }
            }
        }
        match best {
            Some((i, sd, _)) => BlockCause::JointLimit(JointBound {
                joint: i as u8 + 1,
                side: if sd == 1 {
                    crate::kinematics::LimitSide::Upper
                } else {
                    crate::kinematics::LimitSide::Lower
                },
            }),
            None => BlockCause::Unlabelled,
        }
    }
}

/// One row pair's inputs for [`relax_row`].
struct RowPair<'a> {
    dt: f64,
    w_cell: f64,
    /// d·Δλ for d = 0..=m/2.
    dstep: &'a [f64],
    adm_a: &'a [bool],
    adm_b: &'a [bool],
    rate_a: &'a [f64],
    rate_b: &'a [f64],
    mu_b: &'a [f64],
    v_prev: &'a [f64],
    m_prev: &'a [f64],
}

/// Work space of [`relax_row`]: the source row's cells padded by m/2 on
/// each side with their wrapped copies (so that j ± d needs no modulo), and
/// one lane per target cell. Allocated once.
#[derive(Clone, Debug)]
struct RelaxWork {
    src_v: Vec<f64>,
    src_m: Vec<f64>,
    src_lim: Vec<f64>,
    uni: Vec<f64>,
    best: Vec<f64>,
    best_m: Vec<f64>,
    best_d: Vec<f64>,
    /// The passes write here and swap (a store of a select of the same
    /// address becomes a masked store, which is slow on some CPUs).
    next: Vec<f64>,
    next_m: Vec<f64>,
    next_d: Vec<f64>,
    open_up: Vec<f64>,
    open_down: Vec<f64>,
    lim_b: Vec<f64>,
}

impl RelaxWork {
    fn new(m: usize) -> Self {
        let ext = m + 2 * (m / 2);
        RelaxWork {
            src_v: vec![f64::NEG_INFINITY; ext],
            src_m: vec![0.0; ext],
            src_lim: vec![0.0; ext],
            uni: vec![0.0; ext],
            best: vec![f64::NEG_INFINITY; m],
            best_m: vec![0.0; m],
            best_d: vec![0.0; m],
            next: vec![f64::NEG_INFINITY; m],
            next_m: vec![0.0; m],
            next_d: vec![0.0; m],
            open_up: vec![0.0; m],
            open_down: vec![0.0; m],
            lim_b: vec![0.0; m],
        }
    }
}

/// The DP step from row a to row b: every cell of b takes the best allowed
/// predecessor of a (score, then least motion, then the first found in the
/// order d = 0, +1, −1, +2, −2, …). Motion counts are whole numbers held
/// as f64 (exact). Returns whether any cell of b is reached. Branch-free
/// over the target cells, one pass per step length d (AVX2 code where the
/// CPU has it). All row slices have the grid's length m. No alloc.
fn relax_row(
    r: &RowPair<'_>,
    w: &mut RelaxWork,
    v_cur: &mut [f64],
    m_cur: &mut [f64],
    back: &mut [u16],
) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected at run time.
            return unsafe { relax_row_avx2(r, w, v_cur, m_cur, back) };
        }
    }
    relax_row_body(r, w, v_cur, m_cur, back)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn relax_row_avx2(
    r: &RowPair<'_>,
    w: &mut RelaxWork,
    v_cur: &mut [f64],
    m_cur: &mut [f64],
    back: &mut [u16],
) -> bool {
    relax_row_body(r, w, v_cur, m_cur, back)
}

/// The source cells d away in one direction, aligned with the targets.
struct Sources<'a> {
    v: &'a [f64],
    m: &'a [f64],
    lim: &'a [f64],
    uni: &'a [f64],
}

/// One step length d of a pass.
#[derive(Clone, Copy)]
struct Step {
    /// d·Δλ \[rad\].
    lim: f64,
    /// d.
    df: f64,
    /// w·d·Δλ.
    pen: f64,
}

/// One step length d, both directions (+d, then −d), for every target: an
/// arc stays open while its cells are admissible in either row; a source
/// within both rate bounds replaces the best (`cur` → `next`) if better.
/// Equal-length slices, no bounds checks and no branches in the loop, so
/// that it runs as vector code.
#[inline(always)]
fn relax_pass(
    src: [Sources<'_>; 2],
    lim_b: &[f64],
    st: Step,
    open: (&mut [f64], &mut [f64]),
    cur: (&[f64], &[f64], &[f64]),
    next: (&mut [f64], &mut [f64], &mut [f64]),
) {
    let [up, dn] = src;
    let it = open
        .0
        .iter_mut()
        .zip(open.1.iter_mut())
        .zip(
            next.0
                .iter_mut()
                .zip(next.1.iter_mut())
                .zip(next.2.iter_mut()),
        )
        .zip(cur.0.iter().zip(cur.1).zip(cur.2))
        .zip(lim_b)
        .zip(up.v.iter().zip(up.m).zip(up.lim).zip(up.uni))
        .zip(dn.v.iter().zip(dn.m).zip(dn.lim).zip(dn.uni));
    for ((((((ou, od), ((nv, nm), nd)), ((&b0, &m0), &d0)), &lb), u), dw) in it {
        let (mut b, mut bm, mut bd) = (b0, m0, d0);
        let mut take = |o: &mut f64, s: (((&f64, &f64), &f64), &f64), signed_d: f64| {
            let (((&sv, &sm), &sl), &un) = s;
            let on = *o * un;
            *o = on;
            let v = sv - st.pen;
            let mm = sm + st.df;
            // `&`, `|`: no short circuit, every lane computes the same
            let ok = (on > 0.0) & (st.lim <= lb) & (st.lim <= sl);
            let better = ok & ((v > b) | ((v == b) & (mm < bm)));
            b = if better { v } else { b };
            bm = if better { mm } else { bm };
            bd = if better { signed_d } else { bd };
        };
        take(ou, u, st.df);
        take(od, dw, -st.df);
        *nv = b;
        *nm = bm;
        *nd = bd;
    }
}

#[inline(always)]
fn relax_row_body(
    r: &RowPair<'_>,
    w: &mut RelaxWork,
    v_cur: &mut [f64],
    m_cur: &mut [f64],
    back: &mut [u16],
) -> bool {
    let m = v_cur.len();
    let half = m / 2;
    let ok_len = |l: usize| l >= m;
    if !(w.src_v.len() >= m + 2 * half
        && [w.best.len(), w.next.len(), w.lim_b.len(), w.open_up.len()]
            .into_iter()
            .all(ok_len)
        && [r.adm_a.len(), r.adm_b.len(), r.rate_a.len(), r.rate_b.len()]
            .into_iter()
            .all(ok_len)
        && [
            r.mu_b.len(),
            r.v_prev.len(),
            r.m_prev.len(),
            m_cur.len(),
            back.len(),
        ]
        .into_iter()
        .all(ok_len)
        && r.dstep.len() > half)
    {
        return false;
    }
    let mut lim_max = 0.0f64;
    for ((lb, &b), &rb) in w.lim_b[..m]
        .iter_mut()
        .zip(&r.adm_b[..m])
        .zip(&r.rate_b[..m])
    {
        let l = if b { r.dt * rb } else { -1.0 };
        *lb = l;
        lim_max = lim_max.max(l);
    }
    let mut pad = 0;
    while pad < half && r.dstep[pad + 1] <= lim_max {
        pad += 1;
    }
    // the source row, padded: ext index i holds cell (i + m − pad) mod m
    for (i0, j0, len) in [(0, m - pad, pad), (pad, 0, m), (pad + m, 0, pad)] {
        let (i1, j1) = (i0 + len, j0 + len);
        let dst = w.src_v[i0..i1]
            .iter_mut()
            .zip(&mut w.src_m[i0..i1])
            .zip(&mut w.src_lim[i0..i1])
            .zip(&mut w.uni[i0..i1]);
        let src = r.adm_a[j0..j1]
            .iter()
            .zip(&r.adm_b[j0..j1])
            .zip(&r.v_prev[j0..j1])
            .zip(&r.m_prev[j0..j1])
            .zip(&r.rate_a[j0..j1]);
        for ((((sv, sm), sl), su), ((((&a, &b), &vp), &mp), &ra)) in dst.zip(src) {
            *sv = if a { vp } else { f64::NEG_INFINITY };
            *sm = mp;
            *sl = r.dt * ra;
            *su = if a | b { 1.0 } else { 0.0 };
        }
    }
    // d = 0: the cell itself
    {
        let it = w.best[..m]
            .iter_mut()
            .zip(&mut w.best_m[..m])
            .zip(&mut w.best_d[..m])
            .zip(&mut w.open_up[..m])
            .zip(&mut w.open_down[..m])
            .zip(
                r.adm_b[..m]
                    .iter()
                    .zip(&w.src_v[pad..pad + m])
                    .zip(&w.src_m[pad..pad + m]),
            );
        for (((((bv, bm), bd), ou), od), ((&b, &v), &sm)) in it {
            let ok = b & (v > f64::NEG_INFINITY);
            *bv = if ok { v } else { f64::NEG_INFINITY };
            *bm = if ok { sm } else { f64::INFINITY };
            *bd = 0.0;
            *ou = if b { 1.0 } else { 0.0 };
            *od = *ou;
        }
    }
    for d in 1..=pad {
        let lim = r.dstep[d];
        let (up, down) = (pad + d, pad - d);
        relax_pass(
            [
                Sources {
                    v: &w.src_v[up..up + m],
                    m: &w.src_m[up..up + m],
                    lim: &w.src_lim[up..up + m],
                    uni: &w.uni[up..up + m],
                },
                Sources {
                    v: &w.src_v[down..down + m],
                    m: &w.src_m[down..down + m],
                    lim: &w.src_lim[down..down + m],
                    uni: &w.uni[down..down + m],
                },
            ],
            &w.lim_b[..m],
            Step {
                lim,
                df: d as f64,
                pen: r.w_cell * d as f64,
            },
            (&mut w.open_up[..m], &mut w.open_down[..m]),
            (&w.best[..m], &w.best_m[..m], &w.best_d[..m]),
            (&mut w.next[..m], &mut w.next_m[..m], &mut w.next_d[..m]),
        );
        core::mem::swap(&mut w.best, &mut w.next);
        core::mem::swap(&mut w.best_m, &mut w.next_m);
        core::mem::swap(&mut w.best_d, &mut w.next_d);
    }
    let mut any = false;
    let mi = m as i64;
    let it = v_cur[..m]
        .iter_mut()
        .zip(&mut m_cur[..m])
        .zip(&mut back[..m])
        .zip(w.best[..m].iter().zip(&w.best_m[..m]).zip(&w.best_d[..m]))
        .zip(&r.mu_b[..m]);
    for (jt, ((((vc, mc), bk), ((&bv, &bm), &bd)), &mu)) in it.enumerate() {
        let reached = bv > f64::NEG_INFINITY;
        *vc = if reached { bv + mu } else { f64::NEG_INFINITY };
        *mc = bm;
        let j = jt as i64 + bd as i64;
        let j = if j < 0 {
            j + mi
        } else if j >= mi {
            j - mi
        } else {
            j
        };
        // unreached cells' entries are never read
        *bk = j as u16;
        any |= reached;
    }
    any
}

#[cfg(test)]
mod tests {
    use super::*;

    fn planner(m: usize, cap: usize) -> Planner {
        let grid = SweepGrid::new(2.0 * PI / m as f64).unwrap();
        Planner::new(
            &RobotModel::kuka_iiwa14_r820(),
            &grid,
            cap,
            PlanParams::default(),
        )
        .unwrap()
    }

    #[test]
    fn a_step_across_pi_is_one_cell() {
        let mut p = planner(8, 4);
        let step = 2.0 * PI / 8.0;
        let rate = [step * 1.01; 8];
        let mut a0 = [false; 8];
        a0[7] = true;
        let mut a1 = [false; 8];
        a1[0] = true;
        p.set_row(0, 0.0, 1.0, &[1.0; 8], &a0, &rate);
        p.set_row(1, 1.0, 1.0, &[1.0; 8], &a1, &rate);
        let r = p.plan(0, 2, Start::Free).unwrap();
        assert_eq!(r.end, PlanEnd::Completed);
        assert_eq!(p.cells(), &[7, 0]);
        assert_eq!(r.motion_cells, 1);
        // too slow for the step: blocked at the second sample
        let slow = [step * 0.99; 8];
        p.set_row(0, 0.0, 1.0, &[1.0; 8], &a0, &slow);
        let r = p.plan(0, 2, Start::Free).unwrap();
        assert!(matches!(r.end, PlanEnd::Blocked { sample: 1, .. }), "{r:?}");
        assert_eq!(p.cells(), &[7]);
    }

    #[test]
    fn ties_go_to_the_least_motion_and_the_ring_wraps() {
        let mut p = planner(8, 3);
        let rate = [10.0; 8];
        let adm = [true; 8];
        // flat μ: staying put is the plan; rows 2, 0, 1 in ring order
        for r in 0..3 {
            p.set_row(r, r as f64, 1.0, &[0.5; 8], &adm, &rate);
        }
        let r = p.plan(2, 3, Start::Lambda(p.lambda_of(3))).unwrap();
        assert_eq!(r.end, PlanEnd::Completed);
        assert_eq!(p.cells(), &[3, 3, 3]);
        assert_eq!(p.s(), &[2.0, 0.0, 1.0]);
        assert_eq!(r.score, 1.5);
        assert!(p.plan(0, 4, Start::Free).is_err());
    }
}
