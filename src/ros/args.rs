//! The standard ROS 2 command-line arguments, parsed here because
//! ros2-client does not: `--ros-args ... [--]` sections with
//! `-r/--remap [node:]from:=to` (including `__ns:=` and `__node:=`/`__name:=`),
//! `-p/--param [node:]name:=value` (value parsed as YAML, as rcl does),
//! `--params-file FILE`, `--log-level [logger:=]LEVEL` and the accepted but
//! ignored `--enable-/--disable-{rosout,stdout,external-lib}-logs`,
//! `-e/--enclave X`. Everything outside `--ros-args` is returned untouched
//! as application arguments. Also: ROS name validation and resolution
//! (`~/x`, `x`, `/x`, remapping), done once at start-up.

use std::path::PathBuf;

/// A bad command line or name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArgsError {
    /// An option needs a value.
    #[error("--ros-args: {0} needs a value")]
    MissingValue(String),
    /// Not of the form `from:=to` / `name:=value`.
    #[error("--ros-args: '{arg}' after {option} is not of the form name:=value")]
    NotAssignment {
        /// The option (`-r`, `-p`).
        option: String,
        /// The argument.
        arg: String,
    },
    /// An unknown option inside `--ros-args`.
    #[error("--ros-args: unknown argument '{0}'")]
    Unknown(String),
    /// A name that is not a valid ROS name.
    #[error("invalid ROS {kind} '{name}': {why}")]
    BadName {
        /// `node name`, `namespace` or `topic name`.
        kind: &'static str,
        /// The name.
        name: String,
        /// Why.
        why: &'static str,
    },
}

/// One `-r from:=to` rule.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Remap {
    /// Only for this node (`node:from:=to`), or all nodes.
    pub node: Option<String>,
    /// Name to match (as written; resolved at match time).
    pub from: String,
    /// Replacement.
    pub to: String,
}

/// One `-p name:=value`.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamOverride {
    /// Only for this node (`node:name:=value`), or all nodes.
    pub node: Option<String>,
    /// Parameter name.
    pub name: String,
    /// The value, parsed as YAML (`1` → int, `1.0` → float, `[1, 2]` → list,
    /// `true` → bool, anything else a string).
    pub value: yaml_serde::Value,
}

/// The parsed command line.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __node:=` / `-r __name:=`, with an optional node filter.
    pub node_name: Vec<(Option<String>, String)>,
    /// `-r __ns:=`, with an optional node filter.
    pub namespace: Vec<(Option<String>, String)>,
    /// Topic remaps, in command-line order (the first match wins).
    pub remaps: Vec<Remap>,
    /// `-p` overrides, in order (the last one wins).
    pub params: Vec<ParamOverride>,
    /// `--params-file` files, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level` values (`LEVEL` or `logger:=LEVEL`).
    pub log_levels: Vec<String>,
    /// `-e/--enclave` (the last one wins): the SROS2 enclave, see
    /// [`crate::ros::security`].
    pub enclave: Option<String>,
    /// Arguments outside `--ros-args` sections (without `argv[0]`).
    pub app_args: Vec<String>,
}

/// What `RosArgs` resolve to for one node.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeIdentity {
    /// Base name, e.g. `armangle_node`.
    pub name: String,
    /// Absolute namespace, `/` or `/a/b` (no trailing slash).
    pub namespace: String,
    /// Remaps that apply to this node.
    pub remaps: Vec<Remap>,
}

fn split_assignment<'a>(
    option: &str,
    arg: &'a str,
) -> Result<(Option<&'a str>, &'a str, &'a str), ArgsError> {
    let (lhs, rhs) = arg
        .split_once(":=")
        .ok_or_else(|| ArgsError::NotAssignment {
            option: option.into(),
            arg: arg.into(),
        })?;
    // `node:name` prefix (a single ':' before ':=')
    let (node, name) = match lhs.split_once(':') {
        Some((n, rest)) => (Some(n), rest),
        None => (None, lhs),
    };
    if name.is_empty() {
        return Err(ArgsError::NotAssignment {
            option: option.into(),
            arg: arg.into(),
        });
    }
    Ok((node, name, rhs))
}

/// Parses `-p` values the way rcl does: as a YAML scalar or list; an empty
/// value is the empty string.
pub fn parse_param_value(text: &str) -> yaml_serde::Value {
    if text.is_empty() {
        return yaml_serde::Value::String(String::new());
    }
    match yaml_serde::from_str::<yaml_serde::Value>(text) {
        Ok(yaml_serde::Value::Null) | Err(_) => yaml_serde::Value::String(text.to_string()),
        Ok(v) => v,
    }
}

impl RosArgs {
    /// Parses the arguments after `argv[0]`.
    pub fn parse<I, S>(args: I) -> Result<Self, ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(a) = it.next() {
            if !in_ros {
                if a == "--ros-args" {
                    in_ros = true;
                } else {
                    out.app_args.push(a);
                }
                continue;
            }
            let mut value = |opt: &str| {
                it.next()
                    .ok_or_else(|| ArgsError::MissingValue(opt.to_string()))
            };
            match a.as_str() {
                "--" => in_ros = false,
                "--ros-args" => {}
                "-r" | "--remap" => {
                    let v = value(&a)?;
                    let (node, from, to) = split_assignment(&a, &v)?;
                    let node = node.map(str::to_string);
                    match from {
                        "__ns" => out.namespace.push((node, to.to_string())),
                        "__node" | "__name" => out.node_name.push((node, to.to_string())),
                        _ => out.remaps.push(Remap {
                            node,
                            from: from.to_string(),
                            to: to.to_string(),
                        }),
                    }
                }
                "-p" | "--param" => {
                    let v = value(&a)?;
                    let (node, name, val) = split_assignment(&a, &v)?;
                    out.params.push(ParamOverride {
                        node: node.map(str::to_string),
                        name: name.to_string(),
                        value: parse_param_value(val),
                    });
                }
                "--params-file" => out.params_files.push(PathBuf::from(value(&a)?)),
                "--log-level" => out.log_levels.push(value(&a)?),
                "-e" | "--enclave" => out.enclave = Some(value(&a)?),
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                _ => return Err(ArgsError::Unknown(a)),
            }
        }
        Ok(out)
    }

    /// The identity of the node whose default name is `default_name`, in the
    /// root namespace unless `-r __ns:=` says otherwise. Validates the names.
    pub fn identity(&self, default_name: &str) -> Result<NodeIdentity, ArgsError> {
        let applies = |n: &Option<String>| n.as_deref().is_none_or(|n| n == default_name);
        let name = self
            .node_name
            .iter()
            .rev()
            .find(|(n, _)| applies(n))
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| default_name.to_string());
        validate_token(&name).map_err(|why| ArgsError::BadName {
            kind: "node name",
            name: name.clone(),
            why,
        })?;
        let ns = self
            .namespace
            .iter()
            .rev()
            .find(|(n, _)| applies(n))
            .map(|(_, v)| v.clone())
            .unwrap_or_else(|| "/".to_string());
        let namespace = normalize_namespace(&ns)?;
        let remaps = self
            .remaps
            .iter()
            .filter(|r| applies(&r.node))
            .cloned()
            .collect();
        Ok(NodeIdentity {
            name,
            namespace,
            remaps,
        })
    }

    /// The `-p` overrides that apply to the node `default_name` (also matched
    /// against the final name `name`).
    pub fn params_for<'a>(
        &'a self,
        default_name: &'a str,
        name: &'a str,
    ) -> impl Iterator<Item = &'a ParamOverride> + 'a {
        self.params.iter().filter(move |p| {
            p.node
                .as_deref()
                .is_none_or(|n| n == default_name || n == name)
        })
    }

    /// An env_logger filter from `--log-level` (`debug`, `info`,
    /// `armangle:=debug`), if any was given.
    pub fn log_filter(&self) -> Option<String> {
        if self.log_levels.is_empty() {
            return None;
        }
        let parts: Vec<String> = self
            .log_levels
            .iter()
            .map(|l| match l.split_once(":=") {
                Some((logger, level)) => format!("{logger}={}", level.to_lowercase()),
                None => l.to_lowercase(),
            })
            .collect();
        Some(parts.join(","))
    }
}

fn validate_token(t: &str) -> Result<(), &'static str> {
    if t.is_empty() {
        return Err("empty");
    }
    if t.starts_with(|c: char| c.is_ascii_digit()) {
        return Err("starts with a digit");
    }
    if !t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err("only letters, digits and '_' are allowed");
    }
    if t.contains("__") {
        return Err("'__' is not allowed");
    }
    Ok(())
}

/// `/`, `/a/b` (a relative `a/b` becomes `/a/b`, a trailing `/` is dropped).
pub fn normalize_namespace(ns: &str) -> Result<String, ArgsError> {
    let body = ns.trim_start_matches('/').trim_end_matches('/');
    if body.is_empty() {
        return Ok("/".into());
    }
    for tok in body.split('/') {
        validate_token(tok).map_err(|why| ArgsError::BadName {
            kind: "namespace",
            name: ns.to_string(),
            why,
        })?;
    }
    Ok(format!("/{body}"))
}

impl NodeIdentity {
    /// `/ns/name`.
    pub fn fully_qualified_name(&self) -> String {
        join(&self.namespace, &self.name)
    }

    /// Expands a topic name without remapping: `/x` stays, `~/x` becomes
    /// `<ns>/<node>/x`, `x` becomes `<ns>/x`. Validates every token.
    pub fn expand(&self, name: &str) -> Result<String, ArgsError> {
        let bad = |why| ArgsError::BadName {
            kind: "topic name",
            name: name.to_string(),
            why,
        };
        let full = if let Some(rest) = name.strip_prefix("~/") {
            join(&self.fully_qualified_name(), rest)
        } else if name == "~" {
            self.fully_qualified_name()
        } else if name.starts_with('/') {
            name.to_string()
        } else {
            join(&self.namespace, name)
        };
        let body = full
            .strip_prefix('/')
            .ok_or(bad("not absolute after expansion"))?;
        if body.is_empty() || body.ends_with('/') {
            return Err(bad("empty token"));
        }
        for tok in body.split('/') {
            validate_token(tok).map_err(bad)?;
        }
        Ok(full)
    }

    /// The absolute, remapped name of topic `name` (the first remap whose
    /// expanded `from` equals the expanded `name` wins).
    pub fn resolve(&self, name: &str) -> Result<String, ArgsError> {
        let full = self.expand(name)?;
        for r in &self.remaps {
            if self.expand(&r.from).is_ok_and(|f| f == full) {
                return self.expand(&r.to);
            }
        }
        Ok(full)
    }
}

fn join(ns: &str, rest: &str) -> String {
    if ns == "/" {
        format!("/{rest}")
    } else {
        format!("{ns}/{rest}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> RosArgs {
        RosArgs::parse(s.split_whitespace()).unwrap()
    }

    #[test]
    fn full_command_line() {
        let a = parse("app1 --ros-args -r __ns:=/robot1 -r __node:=arm -p hysteresis_ratio:=0.1 -p robot:=kuka_lwr4plus --params-file f.yaml -r target_pose:=/goal -- app2");
        assert_eq!(a.app_args, ["app1", "app2"]);
        let id = a.identity("armangle_node").unwrap();
        assert_eq!(id.fully_qualified_name(), "/robot1/arm");
        assert_eq!(id.resolve("target_pose").unwrap(), "/goal");
        assert_eq!(id.resolve("~/arm_angle").unwrap(), "/robot1/arm/arm_angle");
        assert_eq!(id.resolve("/joint_states").unwrap(), "/joint_states");
        assert_eq!(a.params[0].value, yaml_serde::Value::from(0.1));
        assert_eq!(a.params[1].value, yaml_serde::Value::from("kuka_lwr4plus"));
        assert_eq!(a.params_files, [PathBuf::from("f.yaml")]);
        assert_eq!(a.enclave, None);
    }

    #[test]
    fn enclave_last_wins() {
        let a = parse("--ros-args -e /first --enclave /armangle_node");
        assert_eq!(a.enclave.as_deref(), Some("/armangle_node"));
        assert!(matches!(
            RosArgs::parse(["--ros-args", "-e"]),
            Err(ArgsError::MissingValue(_))
        ));
    }

    #[test]
    fn defaults_and_root_namespace() {
        let id = parse("").identity("armangle_node").unwrap();
        assert_eq!(id.resolve("target_pose").unwrap(), "/target_pose");
        assert_eq!(
            id.resolve("~/manipulability").unwrap(),
            "/armangle_node/manipulability"
        );
    }

    #[test]
    fn node_specific_rules() {
        let a = parse("--ros-args -r srs_sim:__ns:=/sim -p other:x:=1");
        assert_eq!(a.identity("armangle_node").unwrap().namespace, "/");
        assert_eq!(a.identity("srs_sim").unwrap().namespace, "/sim");
        assert_eq!(a.params_for("armangle_node", "armangle_node").count(), 0);
    }

    #[test]
    fn errors() {
        assert!(matches!(
            RosArgs::parse(["--ros-args", "-p"]),
            Err(ArgsError::MissingValue(_))
        ));
        assert!(matches!(
            RosArgs::parse(["--ros-args", "-p", "x"]),
            Err(ArgsError::NotAssignment { .. })
        ));
        assert!(matches!(
            RosArgs::parse(["--ros-args", "--bogus"]),
            Err(ArgsError::Unknown(_))
        ));
        assert!(parse("--ros-args -r __ns:=/9bad").identity("n").is_err());
        assert!(parse("").identity("n").unwrap().resolve("a//b").is_err());
    }
}
