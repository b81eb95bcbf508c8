//! Topic names and QoS of both nodes (`msg_config/topics.yaml`).
//!
//! Every QoS entry carries its `reason`, which validation requires. Names are
//! ROS names as a user writes them: absolute (`/joint_states`), relative to
//! the node namespace (`target_pose`) or private (`~/arm_angle`); the ROS
//! adapter resolves and remaps them once at start-up. Pure: the mapping to
//! ros2-client's `QosProfile` lives in `crate::ros::convert`.

use serde::Deserialize;
use std::path::{Path, PathBuf};

/// DDS reliability.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReliabilityConfig {
    /// Samples may be lost; matches both reliable and best-effort peers when
    /// used by a reader.
    BestEffort,
    /// Lost samples are repaired. A reliable writer matches every reader.
    /// Our writers never wait for a full window: `publish` fails at once and
    /// the sample is counted as dropped.
    Reliable,
}

/// DDS durability.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DurabilityConfig {
    /// Only live samples.
    Volatile,
    /// Late joiners get the last `history_depth` samples.
    TransientLocal,
}

/// One QoS profile with the reason it was chosen.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QosConfig {
    /// Reliability.
    pub reliability: ReliabilityConfig,
    /// Durability; default volatile.
    #[serde(default = "volatile")]
    pub durability: DurabilityConfig,
    /// Keep-last depth, [1, 1000].
    pub history_depth: u32,
    /// Why this profile (required, non-empty).
    pub reason: String,
}

fn volatile() -> DurabilityConfig {
    DurabilityConfig::Volatile
}

/// A topic: name and QoS.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicConfig {
    /// ROS name (absolute, relative or `~/private`).
    pub name: String,
    /// QoS of our endpoint on it.
    pub qos: QosConfig,
}

/// `armangle_node`'s topics.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeTopics {
    /// Sub: target poses (`geometry_msgs/PoseStamped`).
    pub target_pose: TopicConfig,
    /// Sub: the path the targets will run along (`nav_msgs/Path`).
    pub target_path: TopicConfig,
    /// Sub: measured joints (`sensor_msgs/JointState`).
    pub joint_states: TopicConfig,
    /// Pub: 1 kHz commands as `std_msgs/Float64MultiArray`.
    pub commands_float64_multi_array: TopicConfig,
    /// Pub: 1 kHz commands as `trajectory_msgs/JointTrajectory`.
    pub commands_joint_trajectory: TopicConfig,
    /// Pub: `diagnostic_msgs/DiagnosticArray`.
    pub diagnostics: TopicConfig,
    /// Pub: λ \[rad\] (`std_msgs/Float64`).
    pub arm_angle: TopicConfig,
    /// Pub: μ (`std_msgs/Float64`).
    pub manipulability: TopicConfig,
    /// Pub: the tracking figures (`std_msgs/Float64MultiArray`, see
    /// `ros::convert::tracking_multi_array`).
    pub tracking_error: TopicConfig,
    /// Pub: μ on the λ grid (`std_msgs/Float64MultiArray`).
    pub null_space_profile: TopicConfig,
    /// Pub: the null space for RViz (`visualization_msgs/MarkerArray`).
    pub markers: TopicConfig,
    /// Sub: moving transforms (`tf2_msgs/TFMessage`).
    pub tf: TopicConfig,
    /// Sub: static transforms (`tf2_msgs/TFMessage`).
    pub tf_static: TopicConfig,
    /// Sub: the URDF with `robot:=robot_description` (`std_msgs/String`).
    pub robot_description: TopicConfig,
    /// Sub: simulated time (`rosgraph_msgs/Clock`), only with `use_sim_time`.
    pub clock: TopicConfig,
}

/// `srs_sim`'s topics.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimTopics {
    /// Sub: `std_msgs/Float64MultiArray` commands.
    pub commands_float64_multi_array: TopicConfig,
    /// Sub: `trajectory_msgs/JointTrajectory` commands.
    pub commands_joint_trajectory: TopicConfig,
    /// Pub: `sensor_msgs/JointState` at `rate_hz`.
    pub joint_states: TopicConfig,
    /// Pub: `diagnostic_msgs/DiagnosticArray`.
    pub diagnostics: TopicConfig,
    /// Pub: the limit-violation count (`std_msgs/Float64`).
    pub limit_violations: TopicConfig,
}

/// `armangle demo-targets`' topics.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoTopics {
    /// Pub: target poses.
    pub target_pose: TopicConfig,
}

/// `armangle tf-static` / `armangle tf-moving` topics.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TfPublisherTopics {
    /// Pub: static transforms (`tf2_msgs/TFMessage`).
    pub tf_static: TopicConfig,
    /// Pub: moving transforms (`tf2_msgs/TFMessage`).
    pub tf: TopicConfig,
}

/// The whole `topics.yaml`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TopicsConfig {
    /// `armangle_node`.
    pub armangle_node: NodeTopics,
    /// `srs_sim`.
    pub srs_sim: SimTopics,
    /// `armangle demo-targets`.
    pub demo_targets: DemoTopics,
    /// `armangle tf-static` / `tf-moving`.
    pub tf_publisher: TfPublisherTopics,
}

/// Why `topics.yaml` was refused.
#[derive(Debug, thiserror::Error)]
pub enum TopicsConfigError {
    /// File could not be read.
    #[error("cannot read topics file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// YAML did not match the schema.
    #[error("topics file {origin}: {}", super::yaml_error_text(.source))]
    Parse {
        /// File name.
        origin: String,
        /// The cause.
        source: yaml_serde::Error,
    },
    /// A bad entry.
    #[error("topics file: {topic}: {what}")]
    Invalid {
        /// Topic key.
        topic: String,
        /// What is wrong.
        what: String,
    },
}

/// The shipped `msg_config/topics.yaml`, compiled in.
pub const BUILTIN_TOPICS: &str = include_str!("../../msg_config/topics.yaml");

impl TopicConfig {
    fn check(&self, key: &str) -> Result<(), TopicsConfigError> {
        let bad = |what: String| TopicsConfigError::Invalid {
            topic: key.to_string(),
            what,
        };
        let body = self
            .name
            .strip_prefix("~/")
            .or_else(|| self.name.strip_prefix('/'))
            .unwrap_or(&self.name);
        let token_ok = |t: &str| {
            !t.is_empty()
                && !t.starts_with(|c: char| c.is_ascii_digit())
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !t.contains("__")
        };
        if !body.split('/').all(token_ok) {
            return Err(bad(format!(
                "'{}' is not a valid ROS topic name",
                self.name
            )));
        }
        if !(1..=1000).contains(&self.qos.history_depth) {
            return Err(bad(format!(
                "history_depth = {} out of range [1, 1000]",
                self.qos.history_depth
            )));
        }
        if self.qos.reason.trim().is_empty() {
            return Err(bad("qos.reason must say why this QoS was chosen".into()));
        }
        Ok(())
    }
}

impl TopicsConfig {
    /// Parses and validates YAML text.
    pub fn from_yaml(text: &str, origin: &str) -> Result<Self, TopicsConfigError> {
        let c: TopicsConfig =
            yaml_serde::from_str(text).map_err(|source| TopicsConfigError::Parse {
                origin: origin.to_string(),
                source,
            })?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every name and QoS entry.
    pub fn validate(&self) -> Result<(), TopicsConfigError> {
        let n = &self.armangle_node;
        let s = &self.srs_sim;
        for (k, t) in [
            ("armangle_node.target_pose", &n.target_pose),
            ("armangle_node.target_path", &n.target_path),
            ("armangle_node.joint_states", &n.joint_states),
            (
                "armangle_node.commands_float64_multi_array",
                &n.commands_float64_multi_array,
            ),
            (
                "armangle_node.commands_joint_trajectory",
                &n.commands_joint_trajectory,
            ),
            ("armangle_node.diagnostics", &n.diagnostics),
            ("armangle_node.arm_angle", &n.arm_angle),
            ("armangle_node.manipulability", &n.manipulability),
            ("armangle_node.tracking_error", &n.tracking_error),
            ("armangle_node.null_space_profile", &n.null_space_profile),
            ("armangle_node.markers", &n.markers),
            (
                "srs_sim.commands_float64_multi_array",
                &s.commands_float64_multi_array,
            ),
            (
                "srs_sim.commands_joint_trajectory",
                &s.commands_joint_trajectory,
            ),
            ("srs_sim.joint_states", &s.joint_states),
            ("srs_sim.diagnostics", &s.diagnostics),
            ("srs_sim.limit_violations", &s.limit_violations),
            ("demo_targets.target_pose", &self.demo_targets.target_pose),
            ("armangle_node.tf", &n.tf),
            ("armangle_node.tf_static", &n.tf_static),
            ("armangle_node.robot_description", &n.robot_description),
            ("tf_publisher.tf_static", &self.tf_publisher.tf_static),
            ("tf_publisher.tf", &self.tf_publisher.tf),
        ] {
            t.check(k)?;
        }
        Ok(())
    }

    /// Loads a topics file.
    pub fn load(path: &Path) -> Result<Self, TopicsConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| TopicsConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_yaml(&text, &path.display().to_string())
    }

    /// `$ARMANGLE_CONFIG_DIR/topics.yaml` if it exists, else the compiled-in
    /// default.
    pub fn load_default() -> Result<Self, TopicsConfigError> {
        if let Ok(d) = std::env::var("ARMANGLE_CONFIG_DIR") {
            let p = Path::new(&d).join("topics.yaml");
            if p.is_file() {
                return Self::load(&p);
            }
        }
        Self::from_yaml(BUILTIN_TOPICS, "built-in topics.yaml")
    }
}
