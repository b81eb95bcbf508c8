//! Offline analyses built on the kinematics core (Sections 4.3–5.2): bounded
//! local optimization, the paper's best-configuration and placement searches,
//! sampling statistics, the null-space map along a path and their plots.
//! Pure of ROS. The statistics, the placement searches and the plots need
//! the `analysis` feature (rayon, plotters); the rest builds with
//! `--no-default-features`.

pub mod optimize;
pub mod path;
#[cfg(feature = "analysis")]
pub mod placement;
#[cfg(feature = "analysis")]
pub mod plot;
pub mod poses;
#[cfg(feature = "analysis")]
pub mod stats;
