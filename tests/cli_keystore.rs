//! `armangle keystore` from the command line: the sros2 layout, the
//! restricted permissions, and the refusals.
#![cfg(feature = "security")]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn armangle(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armangle"))
        .args(args)
        .output()
        .expect("armangle runs")
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armangle-cli-ks-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn create_and_enclaves() {
    let ks = tmp("ok");
    let o = armangle(&["keystore", "create", s(&ks)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = armangle(&[
        "keystore",
        "enclave",
        s(&ks),
        "/demo",
        "--publish",
        "/target_pose",
        "--publish",
        "/arm/*",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let dir = ks.join("enclaves/demo");
    for f in armangle::ros::security::ENCLAVE_FILES {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let perms = std::fs::read_to_string(dir.join("permissions.xml")).unwrap();
    let publish = &perms[perms.find("<publish>").unwrap()..perms.find("</publish>").unwrap()];
    for t in [
        "rt/target_pose",
        "rt/arm/*",
        "ros_discovery_info",
        "rt/rosout",
    ] {
        assert!(
            publish.contains(&format!("<topic>{t}</topic>")),
            "{t}: {publish}"
        );
    }
    assert!(!publish.contains("<topic>rt/*</topic>"), "{publish}");
    std::fs::remove_dir_all(&ks).unwrap();
}

#[test]
fn refusals_say_why() {
    let ks = tmp("bad");
    let o = armangle(&["keystore", "enclave", s(&ks), "/x"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("is not a keystore") && e.contains("keystore create"),
        "{e}"
    );
    assert!(armangle(&["keystore", "create", s(&ks)]).status.success());
    let o = armangle(&["keystore", "enclave", s(&ks), "/a/../b"]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("enclave name '/a/../b'"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for p in [&["keystore", "--help"][..], &["watch", "--help"]] {
        assert!(armangle(p).status.success(), "{p:?}");
    }
    std::fs::remove_dir_all(&ks).unwrap();
}
