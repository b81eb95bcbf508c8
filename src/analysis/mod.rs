//! Offline analyses built on the kinematics core (Sections 4.3–5.2): bounded
//! local optimization, the paper's best-configuration and placement searches,
//! sampling statistics, the null-space map along a path and their plots.
//! Pure of ROS; builds with `--no-default-features`.

pub mod optimize;
pub mod path;
pub mod placement;
pub mod plot;
pub mod poses;
pub mod stats;
