//! Offline analyses built on the kinematics core (Sections 4.3–5.1): bounded
//! local optimization and the paper's best-configuration search.

pub mod optimize;
