//! `armangle rt-latency`: the built-in wake-up latency measurement runs the
//! requested number of periods, never wakes early, and rejects bad input
//! with a one-line error.

use std::process::Command;

fn armangle(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_armangle"))
        .args(args)
        .output()
        .expect("run armangle")
}

#[test]
fn measures_every_period_and_reports_ordered_quantiles() {
    // unprivileged settings, so the test means the same as any user
    let out = armangle(&[
        "rt-latency",
        "--seconds",
        "0.3",
        "--priority",
        "0",
        "--cpu-dma-latency-us",
        "-1",
        "--no-mlock",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["cycles"], 300);
    assert_eq!(v["early_wakes"], 0);
    // absolute deadlines one period apart: 300 of them take at least 0.3 s
    assert!(v["wall_s"].as_f64().unwrap() >= 0.299, "{v}");
    let q = [
        "period_error_us_p50",
        "period_error_us_p99",
        "period_error_us_p99_9",
        "period_error_us_max",
    ]
    .map(|k| v[k].as_f64().unwrap());
    assert!(q[0] >= 0.0 && q.windows(2).all(|w| w[0] <= w[1]), "{v}");
    assert_eq!(v["setup_warning"], "");
}

#[test]
fn bad_arguments_give_one_line_and_a_failure() {
    for args in [
        &["rt-latency", "--seconds", "0"][..],
        &["rt-latency", "--seconds", "nan"],
        &["rt-latency", "--priority", "100"],
        &["rt-latency", "--period-us", "0"],
        &["rt-latency", "--spin-us", "600"],
    ] {
        let out = armangle(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error"), "{args:?}: {err}");
    }
}
