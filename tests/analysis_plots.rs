//! The analysis pictures are produced and not blank (PNG size, pixels that
//! vary where data is drawn), the 100 × 361 path map computes in under 5 ms,
//! and the CLI rejects bad input with one line and a non-zero exit.

use armangle::analysis::path::{
    compute_map, hysteresis_path, limit_curves, local_optimization_path, MapConfig, PathEnd,
};
use armangle::analysis::plot;
use armangle::analysis::stats::{
    bivariate_histograms, compare_strategies, local_optima_distribution, no_progress, sample_mu,
    Strategy,
};
use armangle::kinematics::sampling::{r_ref_range_m, uniform_parameter};
use armangle::kinematics::{Branch, RobotModel, TaskParams};
use std::collections::HashSet;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

fn out_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("armangle-plots-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// RGB pixels of a PNG file: (width, height, rgb bytes).
fn read_png(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
    let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let rgb: Vec<u8> = buf[..info.buffer_size()]
        .chunks(ch)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, rgb)
}

/// Distinct colours and the share of non-white pixels in a sub-rectangle
/// (fractions of the image size).
fn region_stats(w: u32, h: u32, rgb: &[u8], x: (f64, f64), y: (f64, f64)) -> (usize, f64) {
    let mut colours = HashSet::new();
    let (mut n, mut ink) = (0usize, 0usize);
    for py in (y.0 * h as f64) as u32..(y.1 * h as f64) as u32 {
        for px in (x.0 * w as f64) as u32..(x.1 * w as f64) as u32 {
            let i = 3 * (py * w + px) as usize;
            let c = (rgb[i], rgb[i + 1], rgb[i + 2]);
            colours.insert(c);
            n += 1;
            if c != (255, 255, 255) {
                ink += 1;
            }
        }
    }
    (colours.len(), ink as f64 / n.max(1) as f64)
}

fn has_colour(rgb: &[u8], f: impl Fn(u8, u8, u8) -> bool) -> usize {
    rgb.chunks(3).filter(|p| f(p[0], p[1], p[2])).count()
}

#[test]
fn profile_plot_png_and_svg_show_the_data() {
    let robot = RobotModel::kuka_lwr4plus();
    let p = TaskParams::from_reduced([0.6, 0.7, 1.4, 0.7]);
    let d = plot::profile_data(
        &robot,
        &p,
        Branch::STANDARD,
        0.0,
        0.5f64.to_radians(),
        "Fig. 10".into(),
    )
    .unwrap();
    assert!(d.global.is_some());
    let ranges = plot::inadmissible_ranges_deg(&d.set);
    assert!(!ranges.is_empty());
    // the plot's limit labels are the text output's: KUKA joint, ASCII sign
    for (_, _, l1, l2) in &ranges {
        for l in [l1, l2].into_iter().filter(|l| !l.is_empty()) {
            let b = l.as_bytes();
            assert!(
                b.len() == 3
                    && b[0] == b'A'
                    && (b'1'..=b'7').contains(&b[1])
                    && b"+-".contains(&b[2]),
                "limit label {l:?}"
            );
        }
    }
    assert!(
        ranges.iter().any(|r| r.2 == "A5-" || r.3 == "A5-"),
        "{ranges:?}"
    );
    let f = out_dir().join("profile.png");
    plot::plot_profile(&f, &d).unwrap();
    let (w, h, rgb) = read_png(&f);
    assert_eq!((w, h), (1000, 600));
    let (colours, ink) = region_stats(w, h, &rgb, (0.1, 0.95), (0.1, 0.85));
    assert!(
        colours > 20 && ink > 0.05,
        "plot area looks blank: {colours} colours, {ink:.3} ink"
    );
    // the μ line (blue), the shaded inadmissible ranges (light red), the global peak (red)
    assert!(has_colour(&rgb, |r, g, b| b > 200 && r < 60 && g < 60) > 500);
    assert!(
        has_colour(&rgb, |r, g, b| r > 230
            && g > 180
            && g < 225
            && b > 170
            && b < 215)
            > 2000
    );
    assert!(has_colour(&rgb, |r, g, b| r > 230 && g < 30 && b < 30) > 100);
    let s = out_dir().join("profile.svg");
    plot::plot_profile(&s, &d).unwrap();
    let text = std::fs::read_to_string(&s).unwrap();
    assert!(text.contains("<svg") && text.contains("<polyline") && text.len() > 10_000);
    assert!(plot::plot_profile(&out_dir().join("profile.jpg"), &d).is_err());
}

/// The Figure 11 style example of the CLI help: the local optimization runs
/// into the q2 limit near s = 0.4, as in the paper.
fn example_path() -> Vec<TaskParams> {
    let p = |v: [f64; 6]| TaskParams {
        r_ref_m: v[0],
        gamma_ref_rad: v[1],
        beta_ref_rad: v[2],
        gamma_ee_rad: v[3],
        beta_ee_rad: v[4],
        psi_ee_rad: v[5],
    };
    vec![
        p([0.47, -1.7, 0.8, -2.64, 1.62, 0.49]),
        p([0.7, 0.82, 2.34, -3.11, 1.0, 0.92]),
    ]
}

#[test]
fn path_map_is_fast_and_its_plot_shows_map_limits_and_paths() {
    let robot = RobotModel::kuka_lwr4plus();
    let w = example_path();
    let cfg = MapConfig::default();
    assert_eq!((cfg.n_s, cfg.n_lambda), (100, 361));
    let map = compute_map(&robot, &w, cfg).unwrap();
    let best = (0..10)
        .map(|_| compute_map(&robot, &w, cfg).unwrap().compute_time)
        .min()
        .unwrap();
    eprintln!(
        "100 × 361 map: {:.3} ms (best of 10)",
        best.as_secs_f64() * 1e3
    );
    assert!(best < Duration::from_millis(5), "map took {best:?}");
    let curves = limit_curves(&map);
    let joints: HashSet<u8> = curves.iter().map(|c| c.joint).collect();
    assert!(joints.contains(&2), "boundaries of joints {joints:?}");
    let local = local_optimization_path(&robot, &map);
    let hyst = hysteresis_path(&robot, &map, 0.05, 3);
    eprintln!(
        "local: {:?} mean {:.4}; hysteresis: {:?} mean {:.4}, {} switches",
        local.end, local.mean_mu, hyst.end, hyst.mean_mu, hyst.switches
    );
    match local.end {
        PathEnd::JointLimit { s, joint, .. } => {
            assert_eq!(joint, 2);
            assert!((s - 0.4).abs() < 0.05, "s = {s}");
        }
        e => panic!("local optimization should hit the q2 limit, got {e:?}"),
    }
    assert_eq!(hyst.end, PathEnd::Completed);
    assert!(hyst.switches >= 1);
    // every point of both paths is admissible where it is
    for p in local.points.iter().chain(&hyst.points) {
        let i = (p.0 * 99.0).round() as usize;
        let set = map.sets[i].as_ref().unwrap();
        assert!(
            set.containing(p.1).is_some()
                || set
                    .nearest(p.1)
                    .is_some_and(|(_, l)| (l - p.1).abs() < 1e-6)
        );
    }
    let f = out_dir().join("path.png");
    plot::plot_path(&f, "Fig. 11", &map, &curves, &[local, hyst]).unwrap();
    let (wd, h, rgb) = read_png(&f);
    assert_eq!((wd, h), (1100, 700));
    let (colours, ink) = region_stats(wd, h, &rgb, (0.1, 0.85), (0.1, 0.9));
    assert!(
        colours > 200 && ink > 0.9,
        "heat map looks blank: {colours} colours, {ink:.3} ink"
    );
    assert!(
        has_colour(&rgb, |r, g, b| r > 200 && g < 40 && b < 40) > 500,
        "no limit curves"
    );
    assert!(
        has_colour(&rgb, |r, g, b| r < 50 && g > 70 && g < 110 && b > 230) > 100,
        "no local path"
    );
    assert!(
        has_colour(&rgb, |r, g, b| r > 240 && g > 120 && g < 160 && b < 20) > 100,
        "no hysteresis path"
    );
}

#[test]
fn stats_plots_are_not_blank() {
    let robot = RobotModel::kuka_lwr4plus();
    let n = 50_000;
    let mu = [0u64, 1, 2].map(|i| sample_mu(&robot, Strategy::ALL[i as usize], n, i, &no_progress));
    let c = compare_strategies(&mu, 100);
    let dir = out_dir();
    plot::plot_cdf(&dir.join("cdf.png"), &c).unwrap();
    let s = uniform_parameter(&robot, n, 2);
    let hists = bivariate_histograms(&s, &mu[2], r_ref_range_m(&robot), 40, 40);
    plot::plot_histograms(&dir.join("hist.png"), &hists).unwrap();
    let d = local_optima_distribution(&robot, 5_000, 3, &no_progress);
    plot::plot_local_optima(&dir.join("optima.png"), &d).unwrap();
    let (w, h, rgb) = read_png(&dir.join("cdf.png"));
    assert_eq!((w, h), (900, 600));
    type IsLine = fn(u8, u8, u8) -> bool;
    let lines: [(&str, IsLine); 3] = [
        ("joint", |r, g, b| r > 180 && g < 60 && b < 60),
        ("naive", |r, g, b| g > 120 && r < 60 && b < 60),
        ("uniform", |r, g, b| b > 200 && r < 60 && g < 90),
    ];
    for (name, f) in lines {
        assert!(has_colour(&rgb, f) > 300, "no {name} CDF line");
    }
    let (w, h, rgb) = read_png(&dir.join("hist.png"));
    assert_eq!((w, h), (1500, 900));
    // the first panel (r_ref) is a filled heat map
    let (colours, ink) = region_stats(w, h, &rgb, (0.06, 0.3), (0.1, 0.4));
    assert!(colours > 30 && ink > 0.9, "{colours} colours, {ink:.3} ink");
    let (w, h, rgb) = read_png(&dir.join("optima.png"));
    assert_eq!((w, h), (800, 500));
    assert!(
        has_colour(&rgb, |r, g, b| b > 150 && r < 120 && g < 120) > 2000,
        "no bars"
    );
}

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_armangle"))
}

#[test]
fn cli_writes_pictures_and_rejects_bad_input_in_one_line() {
    let dir = out_dir();
    let ok = cli()
        .args([
            "plot",
            "profile",
            "--robot",
            "kuka_lwr4plus",
            "--p-red",
            "0.6,0.7,1.4,0.7",
            "--json",
            "--out",
        ])
        .arg(dir.join("cli_profile.png"))
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert!(j["global"][1].as_f64().unwrap() > 0.1);
    let ok = cli()
        .args([
            "plot",
            "path",
            "--robot",
            "kuka_lwr4plus",
            "--start",
            "0.47,-1.7,0.8,-2.64,1.62,0.49",
            "--end",
            "0.7,0.82,2.34,-3.11,1.0,0.92",
            "--out",
        ])
        .arg(dir.join("cli_path.svg"))
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let text = String::from_utf8_lossy(&ok.stdout);
    assert!(text.contains("100 × 361") && text.contains(" ms"), "{text}");
    for args in [
        vec!["plot", "profile", "--robot", "kuka_lwr4plus"],
        vec![
            "plot",
            "profile",
            "--p-red",
            "0.6,0.7,1.4",
            "--out",
            "x.png",
        ],
        vec![
            "plot",
            "profile",
            "--p-red",
            "0.6,0.7,1.4,0.7",
            "--out",
            "x.jpg",
        ],
        vec![
            "plot",
            "profile",
            "--robot",
            "no_such_robot",
            "--p-red",
            "0.6,0.7,1.4,0.7",
        ],
        vec!["plot", "path", "--start", "0.5,0,1,0,1,0"],
        vec![
            "plot",
            "path",
            "--start",
            "0.5,0,1,0,1,0",
            "--end",
            "0.5,0,1,0,1",
        ],
        vec!["plot", "path", "--poses", "/nonexistent.csv"],
        vec!["stats", "--samples", "0"],
        vec!["stats", "--format", "gif"],
        vec!["placement", "--box", "0.4,0.4"],
        vec!["placement", "--out", "p.txt"],
        vec!["placement", "--box-grid", "0,1,2"],
    ] {
        let o = cli().args(&args).current_dir(&dir).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error"), "{args:?}: {err}");
    }
    // no font: a clear one-line error
    let o = cli()
        .args(["plot", "profile", "--p-red", "0.6,0.7,1.4,0.7", "--out"])
        .arg(dir.join("nofont.png"))
        .env("ARMANGLE_FONT", "/nonexistent/font.ttf")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("ARMANGLE_FONT") && err.trim_end().lines().count() == 1,
        "{err}"
    );
    // every new command documents an example
    for sub in [
        vec!["plot", "profile"],
        vec!["plot", "path"],
        vec!["stats"],
        vec!["placement"],
    ] {
        let o = cli().args(&sub).arg("--help").output().unwrap();
        assert!(o.status.success());
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("Example: armangle"),
            "{sub:?}"
        );
    }
}

/// `armangle plot path` draws and prints the planned path beside the two
/// rules (three mean μ; on the LWR4+ example the plan reaches the end where
/// local optimization stops, with a mean μ above the greedy rule's), and
/// `armangle plan` prints λ(s), μ(s) and the blocking point.
#[test]
fn plan_and_plot_path_show_the_planned_path() {
    let ends = [
        "--robot",
        "kuka_lwr4plus",
        "--start",
        "0.47,-1.7,0.8,-2.64,1.62,0.49",
        "--end",
        "0.7,0.82,2.34,-3.11,1.0,0.92",
    ];
    let f = out_dir().join("path_planned.png");
    let o = cli()
        .args(["plot", "path"])
        .args(ends)
        .args(["--out", f.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let mean = |rule: &str| -> f64 {
        let l = text
            .lines()
            .find(|l| l.starts_with(rule))
            .unwrap_or_else(|| panic!("no {rule} line in {text}"));
        l.split("mean μ ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let (local, greedy, planned) = (
        mean("local optimization"),
        mean("global with hysteresis"),
        mean("planned"),
    );
    assert!(text.contains("stops at the upper limit of A2"), "{text}");
    assert!(
        text.lines()
            .any(|l| l.starts_with("planned") && l.contains("reaches s = 1")),
        "{text}"
    );
    assert!(
        planned > greedy && greedy > local,
        "{local} {greedy} {planned}"
    );
    let (wd, h, rgb) = read_png(&f);
    assert_eq!((wd, h), (1100, 700));
    // white pixels inside the chart, below the legend: the planned path
    // (none without it)
    let white = |wd: u32, h: u32, rgb: &[u8]| {
        (0..h as usize)
            .filter(|&y| y as f64 > 0.25 * h as f64 && (y as f64) < 0.9 * h as f64)
            .flat_map(|y| (0..wd as usize).map(move |x| (x, y)))
            .filter(|&(x, _)| x as f64 > 0.1 * wd as f64 && (x as f64) < 0.85 * wd as f64)
            .filter(|&(x, y)| {
                let i = 3 * (y * wd as usize + x);
                rgb[i] > 250 && rgb[i + 1] > 250 && rgb[i + 2] > 250
            })
            .count()
    };
    let with_plan = white(wd, h, &rgb);
    let robot = RobotModel::kuka_lwr4plus();
    let map = compute_map(&robot, &example_path(), MapConfig::default()).unwrap();
    let rules = [
        local_optimization_path(&robot, &map),
        hysteresis_path(&robot, &map, 0.05, 3),
    ];
    let f2 = out_dir().join("path_rules_only.png");
    plot::plot_path(&f2, "rules", &map, &limit_curves(&map), &rules).unwrap();
    let (w2, h2, rgb2) = read_png(&f2);
    let without = white(w2, h2, &rgb2);
    assert!(
        with_plan > 300 && without < 30,
        "white pixels: {with_plan} with the plan, {without} without"
    );

    let o = cli().arg("plan").args(ends).arg("--json").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["end"]["kind"], "completed", "{v}");
    let samples = v["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 100);
    let mu: Vec<f64> = samples.iter().map(|x| x["mu"].as_f64().unwrap()).collect();
    let m = mu.iter().sum::<f64>() / mu.len() as f64;
    assert!((m - v["mean_mu"].as_f64().unwrap()).abs() < 1e-12);
    // λ moves at most the velocity-bound step between samples (≤ 3 rad/s · 20 ms)
    for w in samples.windows(2) {
        let d = w[1]["lambda_deg"].as_f64().unwrap() - w[0]["lambda_deg"].as_f64().unwrap();
        let d = (d + 180.0).rem_euclid(360.0) - 180.0;
        assert!(
            d.abs() <= 3.0f64.to_degrees() * 2.0 / 99.0 + 1e-9,
            "step {d}°"
        );
    }
    // a wider margin closes the way at the end: blocked by the upper limit of A2
    let o = cli()
        .arg("plan")
        .args(ends)
        .args(["--margin-deg", "12"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(
        text.contains("blocked at s = 1.000 by the upper limit of A2"),
        "{text}"
    );
}
