//! The search: the dynamic program over the rows, the path back from the
//! best end cell, and the summary of the plan or of its block.

use super::planner::Planner;
use super::relax::{relax_row, RowPair};
use super::types::{BlockCause, PlanEnd, PlanError, PlanSummary, RowState, Start};
use crate::kinematics::JointBound;
use core::f64::consts::PI;

impl Planner {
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
