//! Robot presets: `msg_config/robots/<name>.yaml` → [`RobotModel`].
//!
//! Adding a robot is adding one YAML file: pass its path, or its name when it
//! lies in `$ARMANGLE_CONFIG_DIR/robots/` or this repository's
//! `msg_config/robots/`. The three shipped presets are also compiled in.

use crate::kinematics::robot::{
    JointLimits, RobotModel, Tool, DEFAULT_ACCEL_PER_VEL, DEFAULT_JERK_PER_ACCEL,
};
use nalgebra::{Rotation3, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Link lengths \[m\].
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinksConfig {
    /// Base to shoulder.
    pub d_bs_m: f64,
    /// Shoulder to elbow.
    pub d_se_m: f64,
    /// Elbow to wrist.
    pub d_ew_m: f64,
    /// Wrist to flange.
    pub d_wf_m: f64,
}

/// A tool on the flange.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ToolConfig {
    /// TCP offset along the flange z axis \[m\].
    #[serde(default)]
    pub length_m: f64,
    /// TCP rotation relative to the flange, roll-pitch-yaw (x-y-z fixed axes) \[deg\].
    #[serde(default)]
    pub rpy_deg: [f64; 3],
}

/// One robot preset file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Preset name.
    pub name: String,
    /// Base TF frame.
    pub base_frame: String,
    /// Joint names A1..A7.
    pub joint_names: [String; 7],
    /// Link lengths.
    pub links: LinksConfig,
    /// Symmetric position limits ±q^max \[deg\], each in (0, 180].
    pub position_limit_deg: [f64; 7],
    /// Velocity limits [deg/s].
    pub velocity_limit_deg_s: [f64; 7],
    /// Acceleration limits [deg/s²]; default 5 × velocity.
    #[serde(default)]
    pub acceleration_limit_deg_s2: Option<[f64; 7]>,
    /// Jerk limits [deg/s³]; default 20 × acceleration.
    #[serde(default)]
    pub jerk_limit_deg_s3: Option<[f64; 7]>,
    /// Optional tool.
    #[serde(default)]
    pub tool: Option<ToolConfig>,
}

/// Why a robot configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum RobotConfigError {
    /// File could not be read.
    #[error("cannot read robot file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// YAML did not match the schema.
    #[error("robot file {origin}: {}", super::yaml_error_text(.source))]
    Parse {
        /// File or preset name.
        origin: String,
        /// The cause.
        source: yaml_serde::Error,
    },
    /// Some other file: not text, or text whose top level is not a mapping.
    #[error(
        "robot file {origin}: not a robot YAML file ({found}, not a mapping of name, \
         base_frame, joint_names, links, position_limit_deg, velocity_limit_deg_s)"
    )]
    NotRobotFile {
        /// File name.
        origin: String,
        /// What the file holds instead.
        found: &'static str,
    },
    /// A value is out of range.
    #[error("robot {name}: {what}")]
    Invalid {
        /// Robot name.
        name: String,
        /// What is wrong.
        what: String,
    },
    /// A URDF robot description that cannot be read or is no S-R-S arm
    /// ([`super::urdf`]).
    #[error("robot URDF {origin}: {what}")]
    Urdf {
        /// The file (and chain selection).
        origin: String,
        /// What is wrong.
        what: String,
    },
    /// No preset of that name.
    #[error("unknown robot '{0}' (known: kuka_iiwa14_r820, kuka_iiwa7_r800, kuka_lwr4plus, a path to a YAML file, or urdf:PATH)")]
    Unknown(String),
}

/// Largest accepted link (and tool) length \[m\].
pub const LINK_MAX_M: f64 = 10.0;
/// Smallest accepted upper-arm / forearm length \[m\].
pub const LINK_MIN_M: f64 = 1e-3;

impl RobotConfig {
    /// Parses YAML text (`origin` names it in errors).
    pub fn from_yaml(text: &str, origin: &str) -> Result<Self, RobotConfigError> {
        use yaml_serde::Value;
        yaml_serde::from_str(text).map_err(|source| {
            // Where the top level is no mapping, the schema's message would
            // quote the whole file (e.g. `--robot /etc/passwd`): say what it is.
            let found = match yaml_serde::from_str::<Value>(text) {
                Ok(Value::Null) => Some("it is empty"),
                Ok(Value::String(_)) => Some("its top level is plain text"),
                Ok(Value::Bool(_) | Value::Number(_)) => Some("its top level is a single value"),
                Ok(Value::Sequence(_)) => Some("its top level is a list"),
                Ok(Value::Mapping(_) | Value::Tagged(_)) | Err(_) => None,
            };
            match found {
                Some(found) => RobotConfigError::NotRobotFile {
                    origin: origin.to_string(),
                    found,
                },
                None => RobotConfigError::Parse {
                    origin: origin.to_string(),
                    source,
                },
            }
        })
    }

    /// Validates and converts to the immutable model.
    pub fn validate(&self) -> Result<RobotModel, RobotConfigError> {
        self.check_links()?;
        self.check_names()?;
        let limits = self.limits()?;
        let tool = self.tool_model()?;
        let l = &self.links;
        Ok(RobotModel {
            name: self.name.clone(),
            base_frame: self.base_frame.clone(),
            joint_names: self.joint_names.clone(),
            d_bs_m: l.d_bs_m,
            d_se_m: l.d_se_m,
            d_ew_m: l.d_ew_m,
            d_wf_m: l.d_wf_m,
            tool,
            limits,
            joint_signs: [1.0; 7],
        })
    }

    /// The error `what` of this robot.
    fn bad(&self, what: String) -> RobotConfigError {
        RobotConfigError::Invalid {
            name: self.name.clone(),
            what,
        }
    }

    /// The link lengths, within [`LINK_MIN_M`]..[`LINK_MAX_M`] (the base and
    /// flange offsets may be 0).
    fn check_links(&self) -> Result<(), RobotConfigError> {
        let l = &self.links;
        // Bounded so that the closed forms stay well conditioned (a fuzzed
        // 1e57 m link made FK fail on a "validated" robot); any real arm is
        // far inside.
        for (n, v) in [("d_bs_m", l.d_bs_m), ("d_wf_m", l.d_wf_m)] {
            if !(v.is_finite() && (0.0..=LINK_MAX_M).contains(&v)) {
                return Err(self.bad(format!("links.{n} = {v} must be in [0, {LINK_MAX_M}] m")));
            }
        }
        for (n, v) in [("d_se_m", l.d_se_m), ("d_ew_m", l.d_ew_m)] {
            if !(v.is_finite() && (LINK_MIN_M..=LINK_MAX_M).contains(&v)) {
                return Err(self.bad(format!(
                    "links.{n} = {v} must be in [{LINK_MIN_M}, {LINK_MAX_M}] m"
                )));
            }
        }
        Ok(())
    }

    /// The robot's, the base frame's and the joints' names: not empty, the
    /// joints' distinct.
    fn check_names(&self) -> Result<(), RobotConfigError> {
        if self.name.is_empty() || self.base_frame.is_empty() {
            return Err(self.bad("name and base_frame must not be empty".into()));
        }
        if self.joint_names.iter().any(|n| n.is_empty()) {
            return Err(self.bad("joint names must not be empty".into()));
        }
        for i in 0..7 {
            for j in 0..i {
                if self.joint_names[i] == self.joint_names[j] {
                    return Err(self.bad(format!(
                        "joint name '{}' appears twice",
                        self.joint_names[i]
                    )));
                }
            }
        }
        Ok(())
    }

    /// The joint limits in radians, acceleration and jerk defaulting to
    /// multiples of the velocity limits.
    fn limits(&self) -> Result<JointLimits, RobotConfigError> {
        let check = |what: &str, v: &[f64; 7], max: f64| -> Result<(), RobotConfigError> {
            for (i, x) in v.iter().enumerate() {
                if !(x.is_finite() && *x > 0.0 && *x <= max) {
                    return Err(self.bad(format!("{what}[A{}] = {x} must be in (0, {max}]", i + 1)));
                }
            }
            Ok(())
        };
        check("position_limit_deg", &self.position_limit_deg, 180.0)?;
        check("velocity_limit_deg_s", &self.velocity_limit_deg_s, 1e4)?;
        let vel = self.velocity_limit_deg_s.map(f64::to_radians);
        let acc = match self.acceleration_limit_deg_s2 {
            Some(a) => {
                check("acceleration_limit_deg_s2", &a, 1e6)?;
                a.map(f64::to_radians)
            }
            None => vel.map(|v| v * DEFAULT_ACCEL_PER_VEL),
        };
        let jerk = match self.jerk_limit_deg_s3 {
            Some(j) => {
                check("jerk_limit_deg_s3", &j, 1e8)?;
                j.map(f64::to_radians)
            }
            None => acc.map(|a| a * DEFAULT_JERK_PER_ACCEL),
        };
        Ok(JointLimits {
            position_rad: self.position_limit_deg.map(f64::to_radians),
            velocity_rad_s: vel,
            acceleration_rad_s2: acc,
            jerk_rad_s3: jerk,
        })
    }

    /// The tool (none: the flange), its length bounded as the links'.
    fn tool_model(&self) -> Result<Tool, RobotConfigError> {
        let Some(t) = &self.tool else {
            return Ok(Tool::default());
        };
        if !(0.0..=LINK_MAX_M).contains(&t.length_m) || !t.rpy_deg.iter().all(|v| v.is_finite()) {
            return Err(self.bad(format!(
                "tool.length_m must be in [0, {LINK_MAX_M}] m and tool.rpy_deg finite"
            )));
        }
        let [r, p, y] = t.rpy_deg.map(f64::to_radians);
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), y)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), r);
        Ok(Tool {
            length_m: t.length_m,
            r_flange_tcp: *rot.matrix(),
        })
    }
}

/// The presets shipped in `msg_config/robots/`, compiled in.
pub const BUILTIN_PRESETS: [(&str, &str); 3] = [
    (
        "kuka_iiwa14_r820",
        include_str!("../../msg_config/robots/kuka_iiwa14_r820.yaml"),
    ),
    (
        "kuka_iiwa7_r800",
        include_str!("../../msg_config/robots/kuka_iiwa7_r800.yaml"),
    ),
    (
        "kuka_lwr4plus",
        include_str!("../../msg_config/robots/kuka_lwr4plus.yaml"),
    ),
];

/// Loads and validates a robot YAML file.
pub fn load_robot(path: &Path) -> Result<RobotModel, RobotConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::InvalidData {
            RobotConfigError::NotRobotFile {
                origin: path.display().to_string(),
                found: "it is not UTF-8 text",
            }
        } else {
            RobotConfigError::Io {
                path: path.to_path_buf(),
                source,
            }
        }
    })?;
    RobotConfig::from_yaml(&text, &path.display().to_string())?.validate()
}

/// Resolves `name_or_path`: an existing file; else `<name>.yaml` in
/// `$ARMANGLE_CONFIG_DIR/robots/`, then in this repository's
/// `msg_config/robots/`; else a compiled-in preset.
///
/// `urdf:PATH[#base=LINK,tip=LINK]` loads a URDF robot description instead
/// ([`super::urdf::load_robot_urdf`]).
pub fn load_robot_preset(name_or_path: &str) -> Result<RobotModel, RobotConfigError> {
    if let Some(spec) = name_or_path.strip_prefix(super::urdf::URDF_PREFIX) {
        return super::urdf::load_robot_urdf(spec);
    }
    if super::urdf::description_source(name_or_path).is_some() {
        return Err(RobotConfigError::Urdf {
            origin: name_or_path.to_string(),
            what: "the robot_description topic is read by armangle_node only; give urdf:PATH here"
                .into(),
        });
    }
    let p = Path::new(name_or_path);
    if p.is_file() {
        return load_robot(p);
    }
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Ok(d) = std::env::var("ARMANGLE_CONFIG_DIR") {
        dirs.push(PathBuf::from(d).join("robots"));
    }
    dirs.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("msg_config/robots"));
    for d in dirs {
        let f = d.join(format!("{name_or_path}.yaml"));
        if f.is_file() {
            return load_robot(&f);
        }
    }
    for (name, text) in BUILTIN_PRESETS {
        if name == name_or_path {
            return RobotConfig::from_yaml(text, name)?.validate();
        }
    }
    Err(RobotConfigError::Unknown(name_or_path.to_string()))
}
