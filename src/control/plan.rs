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
    AdmissibleSet, Branch, JointBound, KinError, NullSpaceCoeffs, RobotModel, SweepGrid,
    TaskParams,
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
    m_prev: Vec<u64>,
    m_cur: Vec<u64>,
    out_cell: Vec<u16>,
    out_lambda: Vec<f64>,
    out_mu: Vec<f64>,
    out_s: Vec<f64>,
    out_dt: Vec<f64>,
    out_len: usize,
    set_work: AdmissibleSet,
}

impl Planner {
    /// A planner for paths of up to `capacity` samples on `grid`, for
    /// `robot` (its joint position limits less the margin and its velocity
    /// limits are taken now). Allocates every table (about 40·m bytes per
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
            m_prev: vec![0; m],
            m_cur: vec![0; m],
            out_cell: vec![0; capacity],
            out_lambda: vec![0.0; capacity],
            out_mu: vec![0.0; capacity],
            out_s: vec![0.0; capacity],
            out_dt: vec![0.0; capacity],
            out_len: 0,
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

    /// Fills row `row` from pose p (eq. 20) at path parameter `s`, with
    /// `dt_s` ≥ 0 the time \[s\] from this sample to the next: μ on the grid
    /// (App. A), admissibility from the closed-form intervals (eqs. 49–59)
    /// and ω from the closed-form slopes. A pose without arm angles on the
    /// branch (out of reach, q4 beyond its limit) is stored as such (every
    /// cell blocked). Ignored for `row` ≥ capacity. No alloc.
    pub fn set_sample(&mut self, robot: &RobotModel, row: usize, p: &TaskParams, s: f64, dt_s: f64) {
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
        self.adm.get(row * self.m..(row + 1) * self.m).unwrap_or(&[])
    }

    /// ω of row `row` per grid cell \[rad/s\].
    pub fn row_rate(&self, row: usize) -> &[f64] {
        self.rate.get(row * self.m..(row + 1) * self.m).unwrap_or(&[])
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

    fn circ(&self, j: usize, d: isize) -> usize {
        (j as isize + d).rem_euclid(self.m as isize) as usize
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
            self.m_prev[j] = 0;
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
        let half = m / 2;
        for k in 0..n - 1 {
            let (ra, rb) = (slot(k), slot(k + 1));
            let dt = self.dt[ra];
            let (oa, ob) = (ra * m, rb * m);
            let mut any = false;
            for jt in 0..m {
                self.v_cur[jt] = f64::NEG_INFINITY;
                if !self.adm[ob + jt] {
                    continue;
                }
                let mut best = f64::NEG_INFINITY;
                let mut best_m = u64::MAX;
                let mut best_j = jt;
                let mut consider = |j: usize, d: usize, v_prev: &[f64], m_prev: &[u64]| {
                    let v = v_prev[j] - w_cell * d as f64;
                    let mm = m_prev[j] + d as u64;
                    if v > best || (v == best && mm < best_m) {
                        best = v;
                        best_m = mm;
                        best_j = j;
                    }
                };
                if self.adm[oa + jt] && self.v_prev[jt] > f64::NEG_INFINITY {
                    consider(jt, 0, &self.v_prev, &self.m_prev);
                }
                let limit_b = dt * self.rate[ob + jt];
                let (mut up, mut down) = (true, true);
                let mut d = 1;
                while d <= half && (up || down) && d as f64 * self.step_rad <= limit_b {
                    let lim = d as f64 * self.step_rad;
                    for (dir, open) in [(1isize, &mut up), (-1isize, &mut down)] {
                        if !*open {
                            continue;
                        }
                        let j = self.circ(jt, dir * d as isize);
                        let (a, b) = (self.adm[oa + j], self.adm[ob + j]);
                        if !(a || b) {
                            *open = false;
                            continue;
                        }
                        if a && self.v_prev[j] > f64::NEG_INFINITY && lim <= dt * self.rate[oa + j]
                        {
                            consider(j, d, &self.v_prev, &self.m_prev);
                        }
                    }
                    d += 1;
                }
                if best > f64::NEG_INFINITY {
                    self.v_cur[jt] = best + self.mu[ob + jt];
                    self.m_cur[jt] = best_m;
                    self.back[ob + jt] = best_j as u16;
                    any = true;
                }
            }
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
                Some(b) if !(v > self.v_prev[b] || (v == self.v_prev[b] && self.m_prev[j] < self.m_prev[b])) => Some(b),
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
            motion += d.unsigned_abs() as u64;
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
