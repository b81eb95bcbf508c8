//! The ROS 2 adapter (feature `ros`): a thin layer between ros2-client
//! (pure-Rust DDS) and the pure core.
//!
//! - [`messages`]: wire structs mirroring the standard `.msg` files;
//! - [`convert`]: every conversion between wire, parameter, QoS and domain types;
//! - [`args`]: the standard `--ros-args` command line and ROS name resolution;
//! - [`params`]: params YAML files and the parameter services;
//! - [`tf`]: targets in any TF frame (`/tf`, `/tf_static`);
//! - [`tf_publisher`]: `armangle tf-static` / `tf-moving`;
//! - [`robot_description`]: the robot from the `robot_description` topic;
//! - [`node`]: the parts of `armangle_node` (control thread start-up,
//!   endpoints, subscription tasks, the I/O thread, diagnostics);
//! - [`sim_node`]: the parts of `srs_sim` (its endpoints and simulation loop);
//! - [`security`]: SROS2 enclaves from `ROS_SECURITY_*` and `--enclave`;
//!   [`keystore`] makes them (feature `security`).
//!
//! This module also builds the DDS context from the environment
//! ([`context_from_env`]: `ROS_DOMAIN_ID`, `ROS_AUTOMATIC_DISCOVERY_RANGE`,
//! `ROS_SECURITY_*`), which ros2-client does not read itself. The real-time control thread
//! never touches anything here: poses travel ros → hand-off → control →
//! hand-off → ros.

pub mod args;
pub mod clock;
pub mod convert;
pub mod graph;
#[cfg(feature = "security")]
pub mod keystore;
pub mod messages;
pub mod node;
pub mod params;
pub mod robot_description;
pub mod security;
pub mod sim_node;
pub mod tf;
pub mod tf_publisher;

use crate::config::topics::TopicConfig;
use args::NodeIdentity;
use messages::MessageType;
use ros2_client::{Context, Name, Node, Publisher, Subscription};
use std::net::{IpAddr, Ipv4Addr};
use std::time::{Duration, Instant};

/// Why the ROS side could not start.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// `ROS_DOMAIN_ID` is not an integer in [0, 232].
    #[error("ROS_DOMAIN_ID='{0}' is not an integer in [0, 232]")]
    DomainId(String),
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE` has an unknown value.
    #[error(
        "ROS_AUTOMATIC_DISCOVERY_RANGE='{0}' is not one of SUBNET, LOCALHOST, OFF, SYSTEM_DEFAULT"
    )]
    DiscoveryRange(String),
    /// A name did not resolve.
    #[error(transparent)]
    Args(#[from] args::ArgsError),
    /// Parameters were refused.
    #[error(transparent)]
    Params(#[from] params::ParamsError),
    /// No secured participant under `ROS_SECURITY_STRATEGY=Enforce`.
    #[error("DDS security (ROS_SECURITY_STRATEGY=Enforce): {0}")]
    Security(#[from] security::SecurityError),
    /// ros2-client could not create an entity.
    #[error("ros2-client: {what}: {detail}")]
    Create {
        /// What was being created.
        what: String,
        /// The cause, formatted.
        detail: String,
    },
}

impl RosError {
    /// Wraps a ros2-client creation error.
    pub fn create(what: impl Into<String>, e: impl std::fmt::Debug) -> Self {
        RosError::Create {
            what: what.into(),
            detail: format!("{e:?}"),
        }
    }
}

/// The discovery range of `ROS_AUTOMATIC_DISCOVERY_RANGE`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Unset, `SUBNET` or `SYSTEM_DEFAULT`: all interfaces.
    Subnet,
    /// `LOCALHOST` (and `OFF`, treated the same): 127.0.0.1 only.
    Localhost,
}

/// The DDS-relevant environment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RosEnv {
    /// `ROS_DOMAIN_ID`, default 0.
    pub domain_id: u16,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE`.
    pub range: DiscoveryRange,
}

impl RosEnv {
    /// Reads and validates `ROS_DOMAIN_ID` and `ROS_AUTOMATIC_DISCOVERY_RANGE`.
    pub fn from_env() -> Result<Self, RosError> {
        Self::from_values(
            std::env::var("ROS_DOMAIN_ID").ok().as_deref(),
            std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE")
                .ok()
                .as_deref(),
        )
    }

    /// As [`Self::from_env`] from given values (empty = unset).
    pub fn from_values(domain: Option<&str>, range: Option<&str>) -> Result<Self, RosError> {
        let domain_id = match domain.map(str::trim).filter(|s| !s.is_empty()) {
            None => 0,
            Some(s) => s
                .parse::<u16>()
                .ok()
                .filter(|d| *d <= 232)
                .ok_or_else(|| RosError::DomainId(s.to_string()))?,
        };
        let range = match range.map(str::trim).filter(|s| !s.is_empty()) {
            None | Some("SUBNET") | Some("SYSTEM_DEFAULT") => DiscoveryRange::Subnet,
            Some("LOCALHOST") | Some("OFF") => DiscoveryRange::Localhost,
            Some(other) => return Err(RosError::DiscoveryRange(other.to_string())),
        };
        Ok(RosEnv { domain_id, range })
    }
}

/// The participant builder on `env.domain_id`; with
/// [`DiscoveryRange::Localhost`] the participant uses and advertises only
/// 127.0.0.1, so no traffic leaves this machine.
fn participant_builder(env: RosEnv) -> ros2_client::dds::rustdds::DomainParticipantBuilder {
    let mut b = ros2_client::dds::rustdds::DomainParticipantBuilder::new(env.domain_id);
    if env.range == DiscoveryRange::Localhost {
        b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]);
    }
    b
}

/// An unsecured DDS context on `env.domain_id` (see [`participant_builder`]).
pub fn context_for(env: RosEnv) -> Result<Context, RosError> {
    let dp = participant_builder(env)
        .build()
        .map_err(|e| RosError::create("DDS domain participant", e))?;
    Context::from_domain_participant(dp).map_err(|e| RosError::create("context", e))
}

/// A DDS context secured with the enclave in `dir` (key not encrypted, as
/// sros2 makes them); the error is RustDDS', formatted.
#[cfg(feature = "security")]
pub fn secured_context_for(env: RosEnv, dir: &std::path::Path) -> Result<Context, String> {
    use ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles;
    let files = DomainParticipantSecurityConfigFiles::with_ros_default_names(dir, String::new());
    let dp = participant_builder(env)
        .builtin_security(files)
        .build()
        .map_err(|e| format!("{e:?}"))?;
    Context::from_domain_participant(dp).map_err(|e| format!("{e:?}"))
}

/// The context `plan` asks for: unsecured for [`security::SecurityPlan::Off`],
/// unsecured with a warning for a Permissive fallback, secured otherwise
/// (a refused enclave is an error under Enforce, a warning and an unsecured
/// context under Permissive).
pub fn context_with_plan(env: RosEnv, plan: &security::SecurityPlan) -> Result<Context, RosError> {
    use security::{SecurityError, SecurityPlan, Strategy};
    let fallback = |e: &SecurityError| {
        log::warn!(
            "ROS_SECURITY_ENABLE=true but {e}: starting UNSECURED (ROS_SECURITY_STRATEGY is Permissive; Enforce refuses to start)"
        );
        context_for(env)
    };
    match plan {
        SecurityPlan::Off => context_for(env),
        SecurityPlan::Unsecured(e) => fallback(e),
        SecurityPlan::Enclave {
            name,
            dir,
            strategy,
        } => {
            #[cfg(feature = "security")]
            let r = secured_context_for(env, dir);
            #[cfg(not(feature = "security"))]
            let r: Result<Context, String> = Err(SecurityError::NotBuilt.to_string());
            match r {
                Ok(ctx) => {
                    log::info!("DDS security: enclave {name} ({})", dir.display());
                    Ok(ctx)
                }
                Err(detail) => {
                    let e = SecurityError::Refused {
                        enclave: name.clone(),
                        dir: dir.clone(),
                        detail,
                    };
                    match strategy {
                        Strategy::Enforce => Err(e.into()),
                        Strategy::Permissive => fallback(&e),
                    }
                }
            }
        }
    }
}

/// A node for a command-line tool: no parameter services, no `/rosout`.
pub fn tool_node(ctx: &Context, id: &NodeIdentity) -> Result<Node, RosError> {
    ctx.new_node(
        ros2_client::NodeName::new(&id.namespace, &id.name)
            .map_err(|e| RosError::create("node name", e))?,
        ros2_client::NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false),
    )
    .map_err(|e| RosError::create("node", e))
}

/// The context of this process: [`RosEnv::from_env`], and the security of
/// `ROS_SECURITY_*` and this process' `--enclave` ([`security::plan`]).
pub fn context_from_env() -> Result<(Context, RosEnv), RosError> {
    let env = RosEnv::from_env()?;
    let plan = security::plan(
        &security::SecurityVars::from_env(),
        security::enclave_from_process_args().as_deref(),
    )?;
    Ok((context_with_plan(env, &plan)?, env))
}

/// The ros2-client [`Name`] of an absolute, already resolved topic name.
pub fn absolute_name(resolved: &str) -> Result<Name, RosError> {
    Name::parse(resolved).map_err(|e| RosError::create(format!("topic name {resolved}"), e))
}

/// A publisher on the resolved, remapped name of `topic`, with its
/// configured QoS.
pub fn publisher<M: MessageType>(
    node: &mut Node,
    id: &NodeIdentity,
    topic: &TopicConfig,
) -> Result<(Publisher<M>, String), RosError> {
    let resolved = id.resolve(&topic.name)?;
    let qos = convert::qos_profile(&topic.qos);
    let t = node
        .create_topic(&absolute_name(&resolved)?, M::type_name(), &qos)
        .map_err(|e| RosError::create(format!("topic {resolved}"), e))?;
    let p = node
        .create_publisher(&t, Some(qos))
        .map_err(|e| RosError::create(format!("publisher {resolved}"), e))?;
    Ok((p, resolved))
}

/// A subscription on the resolved, remapped name of `topic`, with its
/// configured QoS.
pub fn subscription<M: MessageType + 'static>(
    node: &mut Node,
    id: &NodeIdentity,
    topic: &TopicConfig,
) -> Result<(Subscription<M>, String), RosError> {
    let resolved = id.resolve(&topic.name)?;
    let qos = convert::qos_profile(&topic.qos);
    let t = node
        .create_topic(&absolute_name(&resolved)?, M::type_name(), &qos)
        .map_err(|e| RosError::create(format!("topic {resolved}"), e))?;
    let s = node
        .create_subscription(&t, Some(qos))
        .map_err(|e| RosError::create(format!("subscription {resolved}"), e))?;
    Ok((s, resolved))
}

/// Lets one message through per `period`, counting the suppressed ones
/// (throttled warnings).
#[derive(Debug)]
pub struct Throttle {
    period: Duration,
    last: Option<Instant>,
    suppressed: u64,
}

impl Throttle {
    /// At most one message per `period`.
    pub fn new(period: Duration) -> Self {
        Throttle {
            period,
            last: None,
            suppressed: 0,
        }
    }

    /// `Some(n)` if a message may be emitted now, `n` = how many were
    /// suppressed since the last one; `None` otherwise.
    pub fn ready(&mut self) -> Option<u64> {
        let now = Instant::now();
        if self
            .last
            .is_none_or(|t| now.duration_since(t) >= self.period)
        {
            self.last = Some(now);
            let n = self.suppressed;
            self.suppressed = 0;
            Some(n)
        } else {
            self.suppressed += 1;
            None
        }
    }
}

/// One log record on its way to `/rosout`.
struct RosoutRecord {
    level: ros2_client::log::LogLevel,
    msg: String,
    file: String,
    line: u32,
}

/// Hand-off from the logger to the `/rosout` thread: bounded, `try_send`
/// only, so logging never blocks on DDS (a full queue drops the record).
static ROSOUT: std::sync::OnceLock<std::sync::mpsc::SyncSender<RosoutRecord>> =
    std::sync::OnceLock::new();

/// env_logger on stderr, plus a copy of our own info-and-above records to
/// `/rosout` once [`attach_rosout`] has run (DDS-internal crates excluded,
/// which also rules out feedback loops).
struct DualLogger {
    inner: env_logger::Logger,
}

impl log::Log for DualLogger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        self.inner.enabled(m)
    }

    fn log(&self, r: &log::Record) {
        if is_known_teardown_noise(r) {
            // Logged at debug level instead: still there with RUST_LOG=debug.
            let d = log::Record::builder()
                .args(*r.args())
                .level(log::Level::Debug)
                .target(r.target())
                .module_path(r.module_path())
                .file(r.file())
                .line(r.line())
                .build();
            if self.inner.matches(&d) {
                self.inner.log(&d);
            }
            return;
        }
        if !self.inner.matches(r) {
            return;
        }
        self.inner.log(r);
        let t = r.target();
        if r.level() > log::Level::Info || t.starts_with("rustdds") || t.starts_with("ros2_client")
        {
            return;
        }
        if let Some(tx) = ROSOUT.get() {
            let level = match r.level() {
                log::Level::Error => ros2_client::log::LogLevel::Error,
                log::Level::Warn => ros2_client::log::LogLevel::Warn,
                _ => ros2_client::log::LogLevel::Info,
            };
            let _ = tx.try_send(RosoutRecord {
                level,
                msg: r.args().to_string(),
                file: r.file().unwrap_or("").to_string(),
                line: r.line().unwrap_or(0),
            });
        }
    }

    fn flush(&self) {
        self.inner.flush()
    }
}

/// The name of a node's status on `/diagnostics`: its fully qualified name
/// without the leading `/` (`armangle_node`, `left/armangle_node`), so that
/// the arms of one graph stay apart on the one shared topic.
pub fn diagnostic_name(id: &args::NodeIdentity) -> String {
    id.fully_qualified_name()
        .trim_start_matches('/')
        .to_string()
}

/// The two ERROR records that the DDS stack writes at every teardown, and
/// that mean nothing went wrong:
///
/// - rustdds' `UDPListener` leaves its multicast group on drop with the
///   unspecified interface, which fails (EADDRNOTAVAIL) where the group was
///   joined on specific interfaces (loopback only, as the launch scripts
///   run); closing the socket, right after, leaves the group anyway.
/// - ros2-client's `Node` tells its spinner to stop on drop; the channel is
///   closed when the spinner has already ended (its runtime is gone), or
///   full when a stop is already queued: either way nothing is left to stop.
///
/// Matched by target and message prefix only, so that any other error of
/// these crates stays an error.
fn is_known_teardown_noise(r: &log::Record) -> bool {
    if r.level() != log::Level::Error {
        return false;
    }
    let t = r.target();
    let msg = || r.args().to_string();
    (t == "rustdds::network::udp_listener" && msg().starts_with("leave_multicast_group:"))
        || (t == "ros2_client::node" && msg().starts_with("Cannot notify spin task to stop:"))
}

/// Sets up logging to stderr: `RUST_LOG` if set, else `--log-level`, else
/// `info`. Records also go to `/rosout` after [`attach_rosout`].
pub fn init_logging(filter_from_args: Option<String>) {
    let mut b = env_logger::Builder::new();
    b.target(env_logger::Target::Stderr);
    match std::env::var("RUST_LOG") {
        Ok(f) if !f.is_empty() => {
            b.parse_filters(&f);
        }
        _ => {
            b.parse_filters(&filter_from_args.unwrap_or_else(|| "info".into()));
        }
    }
    let inner = b.build();
    let max = inner.filter();
    if log::set_boxed_logger(Box::new(DualLogger { inner })).is_ok() {
        log::set_max_level(max);
    }
}

/// Starts the thread that publishes log records to `/rosout` through
/// `node`'s rosout writer (enabled by [`params::node_options`]). Call once.
pub fn attach_rosout(node: &Node) {
    use ros2_client::RosoutRaw;
    let (tx, rx) = std::sync::mpsc::sync_channel::<RosoutRecord>(256);
    if ROSOUT.set(tx).is_err() {
        return;
    }
    let handle = node.logging_handle();
    let name = node.base_name().to_string();
    let _ = std::thread::Builder::new()
        .name("rosout".into())
        .spawn(move || {
            while let Ok(r) = rx.recv() {
                handle.rosout_raw(
                    ros2_client::builtin_interfaces::Time::now(),
                    r.level,
                    &name,
                    &r.msg,
                    &r.file,
                    "",
                    r.line,
                );
            }
        });
}

/// Resolves on SIGINT or SIGTERM (falls back to Ctrl-C alone if the
/// handlers cannot be installed). Used by every binary's shutdown.
pub async fn wait_for_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    match (
        signal(SignalKind::interrupt()),
        signal(SignalKind::terminate()),
    ) {
        (Ok(mut i), Ok(mut t)) => {
            tokio::select! { _ = i.recv() => {}, _ = t.recv() => {} }
        }
        _ => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn env_values() {
        assert_eq!(
            RosEnv::from_values(None, None).unwrap(),
            RosEnv {
                domain_id: 0,
                range: DiscoveryRange::Subnet
            }
        );
        assert_eq!(
            RosEnv::from_values(Some("42"), Some("LOCALHOST")).unwrap(),
            RosEnv {
                domain_id: 42,
                range: DiscoveryRange::Localhost
            }
        );
        assert!(RosEnv::from_values(Some("300"), None).is_err());
        assert!(RosEnv::from_values(None, Some("bogus")).is_err());
    }

    /// A `DualLogger` at `filter` writing to a buffer.
    fn captured(filter: &str) -> (DualLogger, std::sync::Arc<std::sync::Mutex<Vec<u8>>>) {
        #[derive(Clone)]
        struct Buf(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
        impl std::io::Write for Buf {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                self.0.lock().unwrap().extend_from_slice(b);
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let buf = Buf(Default::default());
        let mut b = env_logger::Builder::new();
        b.target(env_logger::Target::Pipe(Box::new(buf.clone())));
        b.parse_filters(filter);
        (DualLogger { inner: b.build() }, buf.0)
    }

    fn emit(l: &DualLogger, level: log::Level, target: &str, msg: std::fmt::Arguments) {
        use log::Log;
        l.log(
            &log::Record::builder()
                .level(level)
                .target(target)
                .args(msg)
                .build(),
        );
    }

    #[test]
    fn teardown_noise_is_debug_other_errors_stay() {
        let (l, out) = captured("info");
        let udp = "rustdds::network::udp_listener";
        let node = "ros2_client::node";
        emit(
            &l,
            log::Level::Error,
            udp,
            format_args!("leave_multicast_group: Os {{ code: 99 }}"),
        );
        emit(
            &l,
            log::Level::Error,
            node,
            format_args!("Cannot notify spin task to stop: Closed(..)"),
        );
        assert_eq!(String::from_utf8_lossy(&out.lock().unwrap()), "");
        // other errors of the same modules, and of anyone else, are still errors
        emit(
            &l,
            log::Level::Error,
            udp,
            format_args!("UDP receive error"),
        );
        emit(&l, log::Level::Error, node, format_args!("spinner failed"));
        emit(
            &l,
            log::Level::Error,
            "armangle_node",
            format_args!("leave_multicast_group: x"),
        );
        let text = String::from_utf8_lossy(&out.lock().unwrap()).to_string();
        assert_eq!(text.matches("ERROR").count(), 3, "{text}");
        // and the demoted records are there at debug level
        let (l, out) = captured("debug");
        emit(
            &l,
            log::Level::Error,
            udp,
            format_args!("leave_multicast_group: Os {{ code: 99 }}"),
        );
        let text = String::from_utf8_lossy(&out.lock().unwrap()).to_string();
        assert!(
            text.contains("DEBUG") && text.contains("leave_multicast_group"),
            "{text}"
        );
    }
}
