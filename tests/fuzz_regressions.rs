//! Replays every committed fuzz input through the same invariant checks as
//! the cargo-fuzz targets (`tests/fuzz/harness/mod.rs`), with no fuzz
//! toolchain: `tests/fuzz/regressions/<target>/*` (inputs that once found a
//! bug) and `tests/fuzz/seeds/<target>/*` (the starting corpus). A target
//! directory naming an unknown target fails the test, and so does a target
//! without any committed input, so a renamed target cannot silently stop
//! being replayed.

#[path = "fuzz/harness/mod.rs"]
mod harness;

use std::path::{Path, PathBuf};

fn inputs(kind: &str, target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz")
        .join(kind)
        .join(target);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn replay(target: &str, f: fn(&[u8])) -> usize {
    let mut n = 0;
    for kind in ["regressions", "seeds"] {
        for p in inputs(kind, target) {
            let data = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let r = std::panic::catch_unwind(|| f(&data));
            assert!(r.is_ok(), "fuzz input {} breaks an invariant (see the panic above)", p.display());
            n += 1;
        }
    }
    n
}

fn known(target: &str) -> Option<fn(&[u8])> {
    harness::TARGETS.iter().find(|(n, _)| *n == target).map(|(_, f)| *f)
}

#[test]
fn every_committed_fuzz_input_holds_the_invariants() {
    let mut total = 0;
    for (name, f) in harness::TARGETS {
        let n = replay(name, *f);
        assert!(n > 0, "fuzz target {name} has no committed seed or regression input");
        eprintln!("{name}: {n} inputs replayed");
        total += n;
    }
    assert!(total > 0);
}

#[test]
fn every_input_directory_names_a_target() {
    for kind in ["regressions", "seeds"] {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz").join(kind);
        let Ok(rd) = std::fs::read_dir(&dir) else { continue };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            // ros_args/params_file exist only with the ros feature
            let ros_only = matches!(name.as_str(), "ros_args" | "params_file");
            assert!(
                known(&name).is_some() || (ros_only && cfg!(not(feature = "ros"))),
                "{}/{name} is not a fuzz target",
                dir.display()
            );
        }
    }
}

/// The harness really checks something: its robot-model check refuses a
/// model with a NaN limit and accepts a shipped preset.
#[test]
fn the_harness_detects_a_broken_model() {
    let mut robot = armangle::kinematics::RobotModel::kuka_iiwa14_r820();
    robot.limits.position_rad[2] = f64::NAN;
    let r = std::panic::catch_unwind(|| harness::check_robot(&robot));
    assert!(r.is_err(), "check_robot accepted a NaN limit");
    harness::check_robot(&armangle::kinematics::RobotModel::kuka_iiwa14_r820());
}
