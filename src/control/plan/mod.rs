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
//!
//! Files: `types` (parameters, errors, results), `planner` (the tables and
//! their rows), `search` (the DP and the path back) and `relax` (one DP
//! step in vector lanes).

mod planner;
mod relax;
mod search;
#[cfg(test)]
mod tests;
mod types;

pub use planner::Planner;
pub use types::{BlockCause, PlanEnd, PlanError, PlanParams, PlanSetupError, PlanSummary, Start};
