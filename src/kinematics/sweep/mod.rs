//! The arm-angle sweep: μ on a λ grid inside the admissible intervals, all
//! local maxima, the global one, refined below the grid step (Sec. 5.2.1,
//! eq. 69).
//!
//! The grid's sines and cosines are tabulated once ([`SweepGrid`]), so with
//! [`NullSpaceCoeffs`](super::NullSpaceCoeffs) the inner loop is trigonometry-free arithmetic, run
//! in explicit vector lanes (`super::lanes`). Interval endpoints are always
//! samples, so gaps and intervals narrower than the step are represented
//! exactly.
//!
//! Files: `types` (the grid, the peaks, the result), `kernels` (the inner
//! loops in vector lanes), `scan` (the sweep over the intervals) and
//! `refine` (a peak refined below the grid step).

mod kernels;
mod refine;
mod scan;
#[cfg(test)]
mod tests;
mod types;

pub use scan::sweep;
pub use types::{BadGridStep, Peak, PeakKind, SweepGrid, SweepResult, MAX_GRID_POINTS, MAX_PEAKS};
