//! ROS parameters: loading standard params YAML files (`/**:` or
//! `<node>:` → `ros__parameters:`), layering them with `-p` overrides over
//! the typed defaults, and serving the result through ros2-client's
//! parameter services (list / get / set / describe), every set validated by
//! the typed config's `check()` with the rejection reason returned.
//! Read-only parameters reject any change with `read-only at run time: <name>`.
//!
//! Layering, lowest first: the struct defaults, the node's default params
//! file (`msg_config/<node>.params.yaml`), each `--params-file`, each `-p`.

use super::args::{NodeIdentity, RosArgs};
use super::convert;
use super::RosError;
use crate::config::node::{NodeConfigError, NodeParams, SimParams};
use crate::config::param_spec::ParamSpec;
use futures::StreamExt;
use ros2_client::parameters::raw;
use ros2_client::qos::{History, WhenFull};
use ros2_client::rcl_interfaces as rcl;
use ros2_client::{
    Name, Node, NodeOptions, Parameter, ParameterValue, QosProfile, Server, ServiceMapping,
    ServiceTypeName,
};
use serde::{de::DeserializeOwned, Serialize};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use yaml_serde::{Mapping, Value};

/// A typed parameter struct served as ROS parameters (field = parameter).
pub trait ParamSchema:
    Serialize + DeserializeOwned + Clone + Default + PartialEq + Send + Sync + 'static
{
    /// The parameter table (name, range, read-only, description), which
    /// the read-only set, the checks and the descriptors come from.
    const PARAMS: &'static [ParamSpec<Self>];
    /// Names that cannot change at run time (the table's read-only rows).
    const READ_ONLY: &'static [&'static str];
    /// Range checks (cheap, no I/O); the error text is the rejection reason.
    fn check(&self) -> Result<(), NodeConfigError>;
}

impl ParamSchema for NodeParams {
    const PARAMS: &'static [ParamSpec<Self>] = NodeParams::PARAMS;
    const READ_ONLY: &'static [&'static str] = NodeParams::READ_ONLY;
    fn check(&self) -> Result<(), NodeConfigError> {
        NodeParams::check(self)
    }
}

impl ParamSchema for SimParams {
    const PARAMS: &'static [ParamSpec<Self>] = SimParams::PARAMS;
    const READ_ONLY: &'static [&'static str] = SimParams::READ_ONLY;
    fn check(&self) -> Result<(), NodeConfigError> {
        SimParams::check(self)
    }
}

/// Why parameters could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// File could not be read.
    #[error("cannot read params file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Not YAML, or not shaped like a ROS params file.
    #[error("params file {origin}: {what}")]
    Format {
        /// File name.
        origin: String,
        /// What is wrong.
        what: String,
    },
    /// The layered values do not fit the node's schema or ranges.
    #[error("{origin}: {source}")]
    Invalid {
        /// Which layer (file, `-p`) was last applied.
        origin: String,
        /// The cause.
        source: NodeConfigError,
    },
}

/// True if a params-file section key addresses this node: `/**`, `**`,
/// `<name>`, `/<ns>/<name>` (with or without the leading `/`), `/**/<name>`.
pub fn section_matches(key: &str, id: &NodeIdentity) -> bool {
    let fqn = id.fully_qualified_name();
    key == "/**"
        || key == "**"
        || key == id.name
        || key == fqn
        || key == fqn.trim_start_matches('/')
        || key == format!("/**/{}", id.name)
}

fn flatten(prefix: &str, m: &Mapping, out: &mut Mapping, origin: &str) -> Result<(), ParamsError> {
    for (k, v) in m {
        let k = k.as_str().ok_or_else(|| ParamsError::Format {
            origin: origin.into(),
            what: format!("parameter name {k:?} is not a string"),
        })?;
        let name = if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Mapping(sub) => flatten(&name, sub, out, origin)?,
            _ => {
                out.insert(Value::String(name), v.clone());
            }
        }
    }
    Ok(())
}

/// The parameters a ROS params YAML text gives node `id`: wildcard sections
/// first, then node-specific ones, later values winning; nested mappings are
/// flattened with `.`. Sections for other nodes are ignored.
pub fn params_from_yaml(
    text: &str,
    origin: &str,
    id: &NodeIdentity,
) -> Result<Mapping, ParamsError> {
    let doc: Value = yaml_serde::from_str(text).map_err(|e| ParamsError::Format {
        origin: origin.into(),
        what: crate::config::yaml_error_text(&e),
    })?;
    let top = match doc {
        Value::Mapping(m) => m,
        Value::Null => return Ok(Mapping::new()),
        _ => {
            return Err(ParamsError::Format {
                origin: origin.into(),
                what: "top level must be a mapping of node names".into(),
            })
        }
    };
    let mut out = Mapping::new();
    for wildcard_pass in [true, false] {
        for (k, v) in &top {
            let key = k.as_str().ok_or_else(|| ParamsError::Format {
                origin: origin.into(),
                what: format!("node key {k:?} is not a string"),
            })?;
            let is_wild = key == "/**" || key == "**";
            if is_wild != wildcard_pass || !section_matches(key, id) {
                continue;
            }
            let params = v
                .get("ros__parameters")
                .and_then(Value::as_mapping)
                .ok_or_else(|| ParamsError::Format {
                    origin: origin.into(),
                    what: format!("section '{key}' has no 'ros__parameters:' mapping"),
                })?;
            flatten("", params, &mut out, origin)?;
        }
    }
    Ok(out)
}

/// Loads [`params_from_yaml`] from a file.
pub fn params_from_file(path: &Path, id: &NodeIdentity) -> Result<Mapping, ParamsError> {
    let text = std::fs::read_to_string(path).map_err(|source| ParamsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    params_from_yaml(&text, &path.display().to_string(), id)
}

/// `value` with `overrides` laid over it, deserialized into `T` (unknown
/// names and wrong types are refused there) and range-checked.
fn apply_layer<T: ParamSchema>(
    base: &T,
    overrides: &Mapping,
    origin: &str,
) -> Result<T, ParamsError> {
    let mut m = to_mapping(base);
    for (k, v) in overrides {
        m.insert(k.clone(), v.clone());
    }
    let t: T =
        yaml_serde::from_value(Value::Mapping(m)).map_err(|source| ParamsError::Invalid {
            origin: origin.into(),
            source: NodeConfigError::Schema {
                node: origin.into(),
                source,
            },
        })?;
    Ok(t)
}

fn to_mapping<T: Serialize>(t: &T) -> Mapping {
    match yaml_serde::to_value(t) {
        Ok(Value::Mapping(m)) => m,
        _ => Mapping::new(),
    }
}

/// The node's parameters from defaults, `default_file` (skipped if `None`
/// or missing), the `--params-file`s and the `-p`s of `args`.
pub fn load_layered<T: ParamSchema>(
    args: &RosArgs,
    id: &NodeIdentity,
    default_node_name: &str,
    default_file: Option<&Path>,
) -> Result<T, ParamsError> {
    let mut t = T::default();
    if let Some(f) = default_file.filter(|f| f.is_file()) {
        t = apply_layer(&t, &params_from_file(f, id)?, &f.display().to_string())?;
    }
    for f in &args.params_files {
        t = apply_layer(&t, &params_from_file(f, id)?, &f.display().to_string())?;
    }
    let mut cli = Mapping::new();
    for p in args.params_for(default_node_name, &id.name) {
        cli.insert(Value::String(p.name.clone()), p.value.clone());
    }
    if !cli.is_empty() {
        t = apply_layer(&t, &cli, "-p overrides")?;
    }
    t.check().map_err(|source| ParamsError::Invalid {
        origin: "parameters".into(),
        source,
    })?;
    Ok(t)
}

/// The default params file of `node`: `$ARMANGLE_CONFIG_DIR/<node>.params.yaml`,
/// else this repository's `msg_config/<node>.params.yaml`.
pub fn default_params_file(node: &str) -> PathBuf {
    let file = format!("{node}.params.yaml");
    if let Ok(d) = std::env::var("ARMANGLE_CONFIG_DIR") {
        let p = Path::new(&d).join(&file);
        if p.is_file() {
            return p;
        }
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("msg_config")
        .join(file)
}

/// The ROS parameter list of `t` (name, value), in field order.
pub fn to_ros_parameters<T: Serialize>(t: &T) -> Vec<(String, ParameterValue)> {
    to_mapping(t)
        .iter()
        .filter_map(|(k, v)| Some((k.as_str()?.to_string(), convert::yaml_to_parameter(v)?)))
        .collect()
}

/// The live parameter values shared between the parameter services and the
/// node. Locked only on the ROS side (services, I/O), never by the control
/// thread.
pub type SharedParams<T> = Arc<Mutex<T>>;

/// Validates one requested change of parameter `name` against `current`:
/// read-only names may only be "set" to their current value; the candidate
/// must deserialize and pass `check()`. Returns the new struct.
pub fn validate_change<T: ParamSchema>(
    current: &T,
    name: &str,
    value: &ParameterValue,
) -> Result<T, String> {
    let m = to_mapping(current);
    let key = Value::String(name.to_string());
    let Some(old) = m.get(&key) else {
        return Err(format!("unknown parameter: {name}"));
    };
    let new = convert::parameter_to_yaml(value)
        .ok_or_else(|| format!("{name}: unsupported parameter type"))?;
    if T::READ_ONLY.contains(&name) {
        if convert::yaml_to_parameter(old).as_ref() == Some(value) {
            return Ok(current.clone());
        }
        return Err(format!("read-only at run time: {name}"));
    }
    let mut over = Mapping::new();
    over.insert(key, new);
    let t = apply_layer(current, &over, name).map_err(|e| match e {
        ParamsError::Invalid {
            source: NodeConfigError::Schema { source, .. },
            ..
        } => format!("{name}: {source}"),
        other => other.to_string(),
    })?;
    t.check().map_err(|e| e.to_string())?;
    Ok(t)
}

/// NodeOptions (rosout on; ros2-client's own parameter services off, as
/// [`ParameterServices`] serves them) that declare every field of `shared`
/// as a parameter, validate
/// sets with [`validate_change`], store accepted values in `shared` and then
/// call `on_change` with the new struct (on the ROS spinner's task: keep it
/// short and non-blocking, e.g. a wait-free hand-off).
pub fn node_options<T: ParamSchema>(
    shared: SharedParams<T>,
    on_change: Box<dyn Fn(&T) + Send + Sync>,
) -> NodeOptions {
    let current = shared.lock().map(|g| g.clone()).unwrap_or_default();
    // ros2-client's own six servers stay off: `ParameterServices` serves
    // those names, and two servers on one service both answer, so a client
    // took whichever reply came first (the built-in describe knows nothing
    // of read-only parameters or ranges).
    let mut opts = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(false);
    for (name, value) in to_ros_parameters(&current) {
        opts = opts.declare_parameter(&name, value);
    }
    let v_shared = Arc::clone(&shared);
    opts.parameter_validator(Box::new(move |name, value| {
        let cur = v_shared
            .lock()
            .map_err(|_| "parameter store poisoned".to_string())?
            .clone();
        validate_change(&cur, name, value).map(|_| ())
    }))
    .parameter_set_action(Box::new(move |name, value| {
        let mut g = shared
            .lock()
            .map_err(|_| "parameter store poisoned".to_string())?;
        let new = validate_change(&*g, name, value)?;
        if new != *g {
            *g = new;
            on_change(&g);
        }
        Ok(())
    }))
}

/// The six `rcl_interfaces` parameter services of a node (list, get,
/// get_types, set, set_atomically, describe), served by [`Self::serve`] on
/// the node's local parameter API, so every set runs the validator and set
/// action of [`node_options`] and `/parameter_events` is published.
/// `describe_parameters` reports `read_only`, a description and the range.
pub struct ParameterServices<T: ParamSchema> {
    list: Server<rcl::ListParametersRequest, rcl::ListParametersResponse>,
    get: Server<rcl::GetParametersRequest, rcl::GetParametersResponse>,
    get_types: Server<rcl::GetParameterTypesRequest, rcl::GetParameterTypesResponse>,
    set: Server<rcl::SetParametersRequest, rcl::SetParametersResponse>,
    set_atomically: Server<rcl::SetParametersRequest, rcl::SetParametersAtomicallyResponse>,
    describe: Server<rcl::DescribeParametersRequest, rcl::DescribeParametersResponse>,
    shared: SharedParams<T>,
}

impl<T: ParamSchema> ParameterServices<T> {
    /// Creates the servers under `<node fqn>/<service>`.
    pub fn new(node: &mut Node, shared: SharedParams<T>) -> Result<Self, RosError> {
        // Reliable (what rclpy/rclcpp clients use) and keep-last 10: a short
        // burst of requests is answered in full.
        let qos = QosProfile::subscription_default()
            .reliability_reliable(WhenFull::Wait(std::time::Duration::from_millis(10)))
            .history(History::KeepLast { depth: 10 });
        let fqn = node.fully_qualified_name();
        macro_rules! server {
            ($name:literal, $ty:literal) => {{
                let name = Name::new(&fqn, $name)
                    .map_err(|e| RosError::create(concat!("service name ", $name), e))?;
                node.create_server(
                    ServiceMapping::Enhanced,
                    &name,
                    &ServiceTypeName::new("rcl_interfaces", $ty),
                    qos.clone(),
                    qos.clone(),
                )
                .map_err(|e| RosError::create(concat!("service ", $name), e))?
            }};
        }
        Ok(ParameterServices {
            list: server!("list_parameters", "ListParameters"),
            get: server!("get_parameters", "GetParameters"),
            get_types: server!("get_parameter_types", "GetParameterTypes"),
            set: server!("set_parameters", "SetParameters"),
            set_atomically: server!("set_parameters_atomically", "SetParametersAtomically"),
            describe: server!("describe_parameters", "DescribeParameters"),
            shared,
        })
    }

    fn descriptor(node: &Node, name: &str) -> raw::ParameterDescriptor {
        let value = node.get_parameter(name);
        let ptype = value
            .as_ref()
            .map(ParameterValue::to_parameter_type_raw)
            .unwrap_or(0);
        let spec = T::PARAMS.iter().find(|p| p.name == name);
        let (floating_point_range, integer_range) =
            match (spec.and_then(|p| p.range.bounds()), &value) {
                (Some((lo, hi)), Some(ParameterValue::Double(_))) => (
                    vec![raw::FloatingPointRange {
                        from_value: lo,
                        to_value: hi,
                        step: 0.0,
                    }],
                    vec![],
                ),
                (Some((lo, hi)), Some(ParameterValue::Integer(_))) => (
                    vec![],
                    vec![raw::IntegerRange {
                        from_value: lo as i64,
                        to_value: hi as i64,
                        step: 1,
                    }],
                ),
                _ => (vec![], vec![]),
            };
        let read_only = T::READ_ONLY.contains(&name);
        raw::ParameterDescriptor {
            name: name.to_string(),
            r#type: ptype,
            description: spec.map(ParamSpec::describe).unwrap_or_default(),
            additional_constraints: if read_only {
                "read-only at run time".into()
            } else {
                String::new()
            },
            read_only,
            dynamic_typing: false,
            floating_point_range,
            integer_range,
        }
    }

    fn list_names(node: &Node, req: &rcl::ListParametersRequest) -> rcl::ListParametersResult {
        let within = |rest: &str| req.depth == 0 || (rest.matches('.').count() as u64) < req.depth;
        let names: Vec<String> = node
            .list_parameters()
            .into_iter()
            .filter(|n| {
                if req.prefixes.is_empty() {
                    within(n)
                } else {
                    req.prefixes.iter().any(|p| {
                        n == p
                            || n.strip_prefix(p.as_str())
                                .and_then(|r| r.strip_prefix('.'))
                                .is_some_and(within)
                    })
                }
            })
            .collect();
        let mut prefixes: Vec<String> = names
            .iter()
            .filter_map(|n| n.rsplit_once('.').map(|(p, _)| p.to_string()))
            .collect();
        prefixes.dedup();
        rcl::ListParametersResult { names, prefixes }
    }

    /// Answers requests until the node goes away (run it on the ROS runtime).
    pub async fn serve(self, node: Arc<Node>) {
        let mut list = self.list.receive_request_stream();
        let mut get = self.get.receive_request_stream();
        let mut get_types = self.get_types.receive_request_stream();
        let mut set = self.set.receive_request_stream();
        let mut set_atomically = self.set_atomically.receive_request_stream();
        let mut describe = self.describe.receive_request_stream();
        loop {
            futures::select! {
                r = list.select_next_some() => if let Ok((id, req)) = r {
                    let result = Self::list_names(&node, &req);
                    let _ = self.list.async_send_response(id, rcl::ListParametersResponse { result }).await;
                },
                r = get.select_next_some() => if let Ok((id, req)) = r {
                    let values = req.names.iter().map(|n| raw::ParameterValue::from(node.get_parameter(n).unwrap_or(ParameterValue::NotSet))).collect();
                    let _ = self.get.async_send_response(id, rcl::GetParametersResponse { values }).await;
                },
                r = get_types.select_next_some() => if let Ok((id, req)) = r {
                    let values = req.names.iter().map(|n| node.get_parameter(n).as_ref().map(ParameterValue::to_parameter_type_raw).unwrap_or(0)).collect();
                    let _ = self.get_types.async_send_response(id, rcl::GetParameterTypesResponse { values }).await;
                },
                r = set.select_next_some() => if let Ok((id, req)) = r {
                    let results = req.parameter.into_iter().map(Parameter::from).map(|p| {
                        let r = node.set_parameter(&p.name, p.value);
                        if let Err(e) = &r { log::warn!("parameter {} refused: {e}", p.name); } else { log::info!("parameter {} set", p.name); }
                        raw::SetParametersResult::from(r)
                    }).collect();
                    let _ = self.set.async_send_response(id, rcl::SetParametersResponse { results }).await;
                },
                r = set_atomically.select_next_some() => if let Ok((id, req)) = r {
                    let params: Vec<Parameter> = req.parameter.into_iter().map(Parameter::from).collect();
                    // validate all against the chained candidate first: all or nothing
                    let check = {
                        let cur = self.shared.lock().map(|g| g.clone()).map_err(|_| "parameter store poisoned".to_string());
                        cur.and_then(|c| params.iter().try_fold(c, |acc, p| validate_change(&acc, &p.name, &p.value)))
                    };
                    let result = match check {
                        Err(e) => Err(e),
                        Ok(_) => params.into_iter().try_for_each(|p| node.set_parameter(&p.name, p.value)),
                    };
                    let _ = self.set_atomically.async_send_response(id, rcl::SetParametersAtomicallyResponse { result: result.into() }).await;
                },
                r = describe.select_next_some() => if let Ok((id, req)) = r {
                    let values = req.names.iter().map(|n| Self::descriptor(&node, n)).collect();
                    let _ = self.describe.async_send_response(id, rcl::DescribeParametersResponse { values }).await;
                },
                complete => break,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every simulator parameter but `freeze` is read-only at run time (as
    /// the README says), `realtime_priority` included.
    #[test]
    fn every_simulator_parameter_but_freeze_is_read_only() {
        for p in SimParams::PARAMS {
            assert_eq!(
                SimParams::READ_ONLY.contains(&p.name),
                p.name != "freeze",
                "srs_sim parameter {}: read-only is wrong",
                p.name
            );
        }
    }

    fn id() -> NodeIdentity {
        RosArgs::default().identity("armangle_node").unwrap()
    }

    #[test]
    fn sections_and_layering() {
        let y = "/**:\n  ros__parameters:\n    hysteresis_ratio: 0.2\n    dwell_time_s: 1\narmangle_node:\n  ros__parameters:\n    hysteresis_ratio: 0.3\nsrs_sim:\n  ros__parameters:\n    noise_rad: 0.01\n";
        let m = params_from_yaml(y, "t", &id()).unwrap();
        let p = apply_layer(&NodeParams::default(), &m, "t").unwrap();
        assert_eq!(p.hysteresis_ratio, 0.3);
        assert_eq!(p.dwell_time_s, 1.0);
    }

    #[test]
    fn unknown_and_bad_sections() {
        let m = params_from_yaml("/**:\n  ros__parameters:\n    bogus: 1\n", "t", &id()).unwrap();
        assert!(apply_layer(&NodeParams::default(), &m, "t").is_err());
        assert!(params_from_yaml("/**:\n  foo: 1\n", "t", &id()).is_err());
    }

    #[test]
    fn run_time_changes() {
        let p = NodeParams::default();
        assert_eq!(
            validate_change(&p, "robot", &ParameterValue::String("x".into())).unwrap_err(),
            "read-only at run time: robot"
        );
        assert!(validate_change(
            &p,
            "robot",
            &ParameterValue::String("kuka_iiwa14_r820".into())
        )
        .is_ok());
        let e = validate_change(&p, "hysteresis_ratio", &ParameterValue::Double(3.0)).unwrap_err();
        assert!(e.contains("[0, 1]"), "{e}");
        let ok = validate_change(&p, "hysteresis_ratio", &ParameterValue::Double(0.5)).unwrap();
        assert_eq!(ok.hysteresis_ratio, 0.5);
        assert!(validate_change(&p, "dwell_time_s", &ParameterValue::String("x".into())).is_err());
    }

    #[test]
    fn ros_parameter_types() {
        let ps = to_ros_parameters(&NodeParams::default());
        let get = |n: &str| {
            ps.iter()
                .find(|(k, _)| k == n)
                .map(|(_, v)| v.clone())
                .unwrap()
        };
        assert_eq!(get("limit_margin_deg"), ParameterValue::Double(2.0));
        assert_eq!(get("cycle_period_us"), ParameterValue::Integer(1000));
        assert_eq!(get("lock_memory"), ParameterValue::Boolean(true));
        assert_eq!(
            get("command_interface"),
            ParameterValue::String("float64_multi_array".into())
        );
        let sp = to_ros_parameters(&SimParams::default());
        assert!(matches!(
            sp.iter().find(|(k, _)| k == "home_deg").unwrap().1,
            ParameterValue::DoubleArray(_)
        ));
    }
}
