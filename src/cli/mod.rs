//! The subcommands of `armangle`: their arguments ([`args`]), the shared
//! option parsing ([`pose`]) and one module per group of subcommands.

pub mod analysis;
pub mod args;
#[cfg(feature = "ros")]
pub mod demo_targets;
#[cfg(feature = "security")]
pub mod keystore;
pub mod pose;
pub mod profile;
#[cfg(feature = "ros")]
pub mod ros_tools;
pub mod rt_latency;
#[cfg(feature = "ros")]
pub mod watch;
