//! What a new user meets first in `armangle`: arguments that start with `-`,
//! range checks that name the option, help text without markdown escapes,
//! one-line errors that do not echo a foreign file, and output on stdout.

use std::process::{Command, Output};

fn armangle(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armangle"))
        .args(args)
        .output()
        .expect("run armangle")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Fails with one line on stderr that starts with "error" and contains
/// every one of `needles`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let o = armangle(args);
    let err = stderr(&o);
    assert!(!o.status.success(), "{args:?} succeeded: {}", stdout(&o));
    assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("error"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err:?} lacks {n:?}");
    }
}

const POSE: [&str; 4] = ["--robot", "kuka_lwr4plus", "--p-red", "0.6,0.7,1.4,0.7"];

fn profile(extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = ["profile"]
        .iter()
        .chain(POSE.iter())
        .map(|s| s.to_string())
        .collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn run(v: &[String]) -> Output {
    let a: Vec<&str> = v.iter().map(String::as_str).collect();
    armangle(&a)
}

#[test]
fn every_branch_label_is_accepted_with_a_space_or_an_equals_sign() {
    for label in ["+++", "++-", "+-+", "+--", "-++", "-+-", "--+", "---"] {
        for args in [
            profile(&["--branch", label, "--json"]),
            profile(&[&format!("--branch={label}"), "--json"]),
        ] {
            let o = run(&args);
            assert!(o.status.success(), "{args:?}: {}", stderr(&o));
            let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            assert_eq!(j["branch"], label, "{args:?}");
        }
    }
    // a bad label is still refused, by our own check
    fails_with(
        &["profile", "--p-red", "0.6,0.7,1.4,0.7", "--branch", "-+"],
        &["--branch", "'-+'"],
    );
}

#[test]
fn help_shows_both_forms_of_a_branch_starting_with_a_minus() {
    for cmd in [
        &["profile", "--help"][..],
        &["plot", "profile", "--help"],
        &["plot", "path", "--help"],
        &["placement", "--help"],
    ] {
        let o = armangle(cmd);
        assert!(o.status.success());
        let h = stdout(&o);
        assert!(
            h.contains("`--branch --+`") && h.contains("`--branch=--+`"),
            "{cmd:?}: {h}"
        );
    }
}

#[test]
fn negative_numbers_reach_the_range_checks() {
    fails_with(
        &profile(&["--step-deg", "-1"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        &["--step-deg -1", "[0.25, 90]"],
    );
    let plot_profile = |extra: &[&str]| {
        let mut v = vec!["plot", "profile"];
        v.extend(POSE);
        v.extend(["--out", "unused.png"]);
        v.extend(extra.iter().copied());
        v.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    for args in [
        plot_profile(&["--step-deg", "-1"]),
        plot_profile(&["--step-deg", "0"]),
        plot_profile(&["--step-deg", "100"]),
    ] {
        fails_with(
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
            &["--step-deg", "[0.25, 90]"],
        );
    }
}

#[test]
fn the_margin_is_checked_by_name_on_every_command() {
    let path = [
        "plot",
        "path",
        "--robot",
        "kuka_lwr4plus",
        "--start",
        "0.47,-1.7,0.8,-2.64,1.62,0.49",
        "--end",
        "0.7,0.82,2.34,-3.11,1.0,0.92",
        "--out",
        "unused.png",
    ];
    let commands: Vec<Vec<&str>> = vec![
        ["profile"].iter().chain(POSE.iter()).copied().collect(),
        ["plot", "profile", "--out", "unused.png"]
            .iter()
            .chain(POSE.iter())
            .copied()
            .collect(),
        path.to_vec(),
        vec![
            "placement",
            "--robot",
            "kuka_lwr4plus",
            "--out",
            "unused.png",
        ],
    ];
    for c in &commands {
        for (m, needles) in [
            ("-5", &["--margin-deg -5", "≥ 0"][..]),
            ("nan", &["--margin-deg NaN", "≥ 0"]),
            // every LWR4+ limit is ±120° or more: 120 leaves A2 nothing
            ("120", &["--margin-deg 120", "below 120", "A2"]),
            ("200", &["--margin-deg 200", "below 120", "A2"]),
        ] {
            let mut a = c.clone();
            a.extend(["--margin-deg", m]);
            fails_with(&a, needles);
        }
    }
    // a margin in range is taken
    let o = run(&profile(&["--margin-deg", "20", "--json"]));
    assert!(o.status.success(), "{}", stderr(&o));
    // where the margin makes the pose unreachable, the error says it counts
    fails_with(
        &profile(&["--margin-deg", "119"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        &["q4", "--margin-deg 119"],
    );
}

#[test]
fn the_table_step_must_be_positive() {
    for v in ["0", "-10", "nan", "400"] {
        fails_with(
            &profile(&["--table-every-deg", v])
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
            &["--table-every-deg", "(0, 360]"],
        );
    }
    let o = run(&profile(&["--table-every-deg", "90"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("μ(λ) every 90°"));
}

#[test]
fn a_file_that_is_no_robot_gives_a_short_error_that_says_so() {
    let dir = std::env::temp_dir().join(format!("armangle-front-door-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // like /etc/passwd: plain text, read by YAML as one long string
    let passwd = dir.join("passwd");
    let line = "daemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n";
    std::fs::write(&passwd, line.repeat(40)).unwrap();
    let list = dir.join("list.yaml");
    std::fs::write(&list, "- 1\n- 2\n").unwrap();
    let binary = dir.join("binary");
    std::fs::write(&binary, [0x7f, b'E', b'L', b'F', 0xff, 0xfe, 0, 1]).unwrap();
    for (f, what) in [
        (&passwd, "plain text"),
        (&list, "a list"),
        (&binary, "not UTF-8"),
    ] {
        let fs = f.to_str().unwrap();
        let args = ["profile", "--robot", fs, "--p-red", "0.6,0.7,1.4,0.7"];
        fails_with(&args, &["not a robot YAML file", what, fs]);
        let err = stderr(&armangle(&args));
        assert!(err.len() < 300, "{} characters: {err}", err.len());
        assert!(!err.contains("daemon:x:1"), "{err}");
    }
    // a robot file with a wrong field keeps serde's message with line and column
    let bad = dir.join("bad_robot.yaml");
    let text =
        include_str!("../msg_config/robots/kuka_lwr4plus.yaml").replacen("name:", "nmae:", 1);
    std::fs::write(&bad, text).unwrap();
    fails_with(
        &[
            "profile",
            "--robot",
            bad.to_str().unwrap(),
            "--p-red",
            "0.6,0.7,1.4,0.7",
        ],
        &["unknown field `nmae`", "line ", "column "],
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn help_text_has_no_markdown_escapes() {
    let mut pages = vec![vec!["--help"]];
    for c in ["profile", "plan", "stats", "placement", "rt-latency"] {
        pages.push(vec![c, "--help"]);
    }
    pages.push(vec!["plot", "profile", "--help"]);
    pages.push(vec!["plot", "path", "--help"]);
    for p in &pages {
        let o = armangle(p);
        assert!(o.status.success(), "{p:?}");
        let h = stdout(&o);
        assert!(!h.contains("\\[") && !h.contains("\\]"), "{p:?}: {h}");
    }
    let h = stdout(&armangle(&["profile", "--help"]));
    assert!(h.contains("x,y,z in m"), "{h}");
    let h = stdout(&armangle(&["rt-latency", "--help"]));
    assert!(
        h.contains("cycle_period_us") && !h.contains("cycle_period_s "),
        "{h}"
    );
}

#[test]
fn rt_latency_refuses_a_cpu_it_may_not_use_before_measuring() {
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cpu = (n + 3).to_string();
    let t = std::time::Instant::now();
    let o = armangle(&[
        "rt-latency",
        "--seconds",
        "5",
        "--priority",
        "0",
        "--no-mlock",
        "--cpu",
        &cpu,
    ]);
    assert!(!o.status.success(), "{}", stdout(&o));
    assert_eq!(stdout(&o), "", "measured anyway");
    assert!(t.elapsed().as_secs_f64() < 4.0, "measured anyway");
    let err = stderr(&o);
    assert!(
        err.starts_with("error") && err.contains(&format!("--cpu {cpu}")),
        "{err}"
    );
}

#[test]
fn profile_text_labels_limits_as_kuka_joints() {
    let o = armangle(&[
        "profile",
        "--robot",
        "kuka_lwr4plus",
        "--p-red",
        "0.6,0.7,1.4,0.7",
    ]);
    assert!(o.status.success());
    let t = stdout(&o);
    assert!(t.contains("A3- / A5-") && t.contains("A5- / A3+"), "{t}");
}

#[cfg(feature = "ros")]
#[test]
fn demo_targets_list_goes_to_stdout_without_log_decoration() {
    let o = armangle(&["demo-targets", "--list"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 6, "{out}");
    assert!(lines.iter().all(|l| l.starts_with("waypoint ")), "{out}");
    assert!(!stderr(&o).contains("waypoint"), "{}", stderr(&o));
}
