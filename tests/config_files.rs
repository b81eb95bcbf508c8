//! Loads and validates every file in `msg_config/`: robot presets through
//! `armangle::config::load_robot`, the node params files through the ROS
//! params loader into the typed node config, and `topics.yaml`. A new file
//! that no loader claims fails the test.

use armangle::config::node::{NodeParams, SimParams};
use armangle::config::topics::TopicsConfig;
use armangle::config::{load_robot, load_robot_preset};
use std::path::{Path, PathBuf};

fn config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("msg_config")
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

#[test]
fn every_robot_preset_loads_and_validates() {
    let robots = files(&config_dir().join("robots"));
    assert!(robots.len() >= 3, "{robots:?}");
    for f in robots {
        assert_eq!(
            f.extension().and_then(|e| e.to_str()),
            Some("yaml"),
            "{}",
            f.display()
        );
        let m = load_robot(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(
            f.file_stem().unwrap().to_str().unwrap(),
            m.name,
            "file name = robot name"
        );
        // the name also resolves as a preset
        assert_eq!(load_robot_preset(&m.name).unwrap(), m);
    }
}

#[test]
fn topics_yaml_validates() {
    let t = TopicsConfig::load(&config_dir().join("topics.yaml")).unwrap();
    assert_eq!(
        t.armangle_node.commands_float64_multi_array.name,
        "forward_position_controller/commands"
    );
    assert_eq!(t.armangle_node.joint_states.name, "joint_states");
    assert_eq!(t.armangle_node.target_pose.name, "target_pose");
    assert_eq!(t.armangle_node.arm_angle.name, "~/arm_angle");
    assert!(TopicsConfig::from_yaml(armangle::config::topics::BUILTIN_TOPICS, "builtin").is_ok());
}

/// `-r __ns:=/ns` alone must move a whole arm: every name the three
/// programs use is relative, but `/diagnostics` (diagnostic_aggregator
/// listens there) and `/clock` (one simulated time for the whole graph).
#[test]
fn every_topic_of_an_arm_is_relative() {
    let t = TopicsConfig::load(&config_dir().join("topics.yaml")).unwrap();
    let n = &t.armangle_node;
    let s = &t.srs_sim;
    let all = [
        &n.target_pose,
        &n.target_path,
        &n.joint_states,
        &n.commands_float64_multi_array,
        &n.commands_joint_trajectory,
        &n.arm_angle,
        &n.manipulability,
        &n.tracking_error,
        &n.null_space_profile,
        &n.markers,
        &s.commands_float64_multi_array,
        &s.commands_joint_trajectory,
        &s.joint_states,
        &s.limit_violations,
        &t.demo_targets.target_pose,
    ];
    for topic in all {
        assert!(!topic.name.starts_with('/'), "{} is absolute", topic.name);
    }
    assert_eq!(n.diagnostics.name, "/diagnostics");
    assert_eq!(s.diagnostics.name, "/diagnostics");
    assert_eq!(n.clock.name, "/clock");
    // the node and the simulator meet on the same names
    assert_eq!(n.joint_states.name, s.joint_states.name);
    assert_eq!(
        n.commands_float64_multi_array.name,
        s.commands_float64_multi_array.name
    );
    assert_eq!(
        n.commands_joint_trajectory.name,
        s.commands_joint_trajectory.name
    );
    assert_eq!(n.target_pose.name, t.demo_targets.target_pose.name);
}

/// Without the ROS loader: the `/**` section deserializes into the typed
/// parameters (unknown names refused) and validates.
#[test]
fn params_files_parse_as_typed_config() {
    fn section(f: &str) -> yaml_serde::Value {
        let text = std::fs::read_to_string(config_dir().join(f)).unwrap();
        let doc: yaml_serde::Value = yaml_serde::from_str(&text).unwrap();
        doc["/**"]["ros__parameters"].clone()
    }
    let p: NodeParams = yaml_serde::from_value(section("armangle_node.params.yaml")).unwrap();
    p.validate().unwrap();
    let s: SimParams = yaml_serde::from_value(section("srs_sim.params.yaml")).unwrap();
    s.validate().unwrap();
}

#[cfg(feature = "ros")]
mod params_files {
    use super::*;
    use armangle::ros::args::RosArgs;
    use armangle::ros::params::{load_layered, params_from_file};

    #[test]
    fn node_params_file_validates_and_equals_the_defaults() {
        let args = RosArgs::default();
        let id = args.identity("armangle_node").unwrap();
        let f = config_dir().join("armangle_node.params.yaml");
        // every key is a known parameter (deny_unknown_fields) ...
        assert!(!params_from_file(&f, &id).unwrap().is_empty());
        let p: NodeParams = load_layered(&args, &id, "armangle_node", Some(&f)).unwrap();
        p.validate().unwrap();
        // ... and the file documents the built-in defaults
        assert_eq!(p, NodeParams::default());
    }

    #[test]
    fn sim_params_file_validates_and_equals_the_defaults() {
        let args = RosArgs::default();
        let id = args.identity("srs_sim").unwrap();
        let f = config_dir().join("srs_sim.params.yaml");
        let p: SimParams = load_layered(&args, &id, "srs_sim", Some(&f)).unwrap();
        p.validate().unwrap();
        assert_eq!(p, SimParams::default());
    }

    #[test]
    fn cli_overrides_layer_over_the_file() {
        let args = RosArgs::parse([
            "--ros-args",
            "-p",
            "hysteresis_ratio:=0.2",
            "-p",
            "robot:=kuka_lwr4plus",
        ])
        .unwrap();
        let id = args.identity("armangle_node").unwrap();
        let f = config_dir().join("armangle_node.params.yaml");
        let p: NodeParams = load_layered(&args, &id, "armangle_node", Some(&f)).unwrap();
        assert_eq!(p.hysteresis_ratio, 0.2);
        assert_eq!(p.validate().unwrap().robot.name, "kuka_lwr4plus");
        let bad = RosArgs::parse(["--ros-args", "-p", "hysteresis_ratio:=7.0"]).unwrap();
        let e = load_layered::<NodeParams>(&bad, &id, "armangle_node", Some(&f))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("hysteresis_ratio") && e.contains("[0, 1]"),
            "{e}"
        );
    }
}

#[test]
fn no_unclaimed_files() {
    let known = [
        "armangle_node.params.yaml",
        "srs_sim.params.yaml",
        "topics.yaml",
    ];
    for f in files(&config_dir()) {
        let name = f.file_name().unwrap().to_str().unwrap().to_string();
        assert!(
            known.contains(&name.as_str()),
            "msg_config/{name} is loaded by no test: add it here"
        );
    }
}

/// The config fuzz target starts from copies of the shipped files
/// (`tests/fuzz/seeds/config/`): each seed must equal its source, and every
/// robot preset and `topics.yaml` must have one, so the fuzzer starts from
/// what ships. To refresh: copy the file from `msg_config/` over the seed.
#[test]
fn fuzz_config_seeds_are_the_shipped_files() {
    let seeds = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz/seeds/config");
    let mut sources = files(&config_dir().join("robots"));
    sources.push(config_dir().join("topics.yaml"));
    for src in &sources {
        let name = src.file_name().unwrap();
        let seed = seeds.join(name);
        let want = std::fs::read(src).unwrap();
        let got = std::fs::read(&seed)
            .unwrap_or_else(|e| panic!("{}: {e} (copy {} there)", seed.display(), src.display()));
        assert!(
            got == want,
            "{} differs from {}: copy the source over the seed",
            seed.display(),
            src.display()
        );
    }
    for s in files(&seeds) {
        assert!(
            sources.iter().any(|src| src.file_name() == s.file_name()),
            "{} has no source in msg_config/",
            s.display()
        );
    }
}
