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
            assert!(
                r.is_ok(),
                "fuzz input {} breaks an invariant (see the panic above)",
                p.display()
            );
            n += 1;
        }
    }
    n
}

fn known(target: &str) -> Option<fn(&[u8])> {
    harness::TARGETS
        .iter()
        .find(|(n, _)| *n == target)
        .map(|(_, f)| *f)
}

#[test]
fn every_committed_fuzz_input_holds_the_invariants() {
    let mut total = 0;
    for (name, f) in harness::TARGETS {
        let n = replay(name, *f);
        assert!(
            n > 0,
            "fuzz target {name} has no committed seed or regression input"
        );
        eprintln!("{name}: {n} inputs replayed");
        total += n;
    }
    assert!(total > 0);
}

#[test]
fn every_input_directory_names_a_target() {
    for kind in ["regressions", "seeds"] {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fuzz")
            .join(kind);
        let Ok(rd) = std::fs::read_dir(&dir) else {
            continue;
        };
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

/// The bugs the fuzzers found, as plain tests (their inputs are in
/// tests/fuzz/regressions/ too).
#[test]
fn fuzz_findings_stay_fixed() {
    use armangle::kinematics::admissible::admissible_set;
    use armangle::kinematics::*;
    let robot = RobotModel::kuka_iiwa14_r820();
    let q0 = Joints::from([0.3, 0.5, -0.2, -1.0, 0.4, 0.6, 0.1]);
    let p = fk(&robot, &q0, 0.0).unwrap().params;
    // IK at a huge (finite) arm angle gave NaN joints: the fast sin/cos
    // was used outside its range.
    for l in [-4.98e190, 1e300, f64::MAX, 1e17] {
        let q = ik(&robot, &p, l, Branch::STANDARD).unwrap();
        assert!(q.iter().all(|v| v.is_finite()), "λ={l:e}: {q:?}");
        assert!(NullSpaceCoeffs::new(&robot, &p)
            .unwrap()
            .mu_at(l)
            .is_finite());
    }
    // A huge margin must not overflow an integer inside sin/cos (debug
    // builds) or give garbage limits: nothing is admissible.
    let set = admissible_set(&robot, &p, Branch::STANDARD, 1e300);
    assert!(set.map_or(true, |s| s.is_empty()));
}
