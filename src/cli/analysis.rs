//! The analysis subcommands of `armangle` (`plot profile`, `plot path`,
//! `stats`, `placement`): argument handling and printing only; the work is in
//! `crate::analysis`.

use super::args::{PlacementArgs, PlanArgs, PlotPathArgs, PlotProfileArgs, StatsArgs};
use super::pose::{
    bound_text, check_margin, check_step, kind, parse_branch, parse_list, resolve_pose,
};
use crate::analysis::path::{
    compute_map, hysteresis_path, interpolate, limit_curves, local_optimization_path, planned_path,
    LimitCurve, MapConfig, PathEnd, TrackedPath,
};
use crate::analysis::placement::{
    best_overall, place_for_box, place_for_poses, Placement, PlacementConfig,
};
use crate::analysis::plot;
use crate::analysis::poses::{parse_pose_list, PoseSpec};
use crate::analysis::stats::run_stats;
use crate::config::load_robot_preset;
use crate::control::plan::PlanParams;
use crate::kinematics::{RobotModel, TaskParams};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::Path;
use std::time::{Duration, Instant};

/// A `\r` progress line on stderr (only on a terminal), redrawn when the
/// whole percentage changes.
fn progress_line(enabled: bool) -> impl Fn(&str, usize, usize) + Sync {
    let enabled = enabled && std::io::stderr().is_terminal();
    let last = std::sync::Mutex::new((String::new(), usize::MAX));
    move |stage: &str, done: usize, total: usize| {
        if !enabled {
            return;
        }
        let pct = (100 * done).checked_div(total).unwrap_or(100);
        let mut l = last.lock().unwrap_or_else(|e| e.into_inner());
        if l.0 == stage && l.1 == pct {
            return;
        }
        *l = (stage.to_string(), pct);
        eprint!("\r{stage}: {pct:3}% ({done}/{total})\x1b[K");
        if done >= total {
            eprintln!();
        }
    }
}

fn load_robot(name: &str, no_limits: bool) -> Result<RobotModel, String> {
    let r = load_robot_preset(name).map_err(|e| e.to_string())?;
    Ok(if no_limits {
        r.without_position_limits()
    } else {
        r
    })
}

fn read_poses(path: &Path, robot: &RobotModel) -> Result<Vec<TaskParams>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_pose_list(&text)
        .map_err(|e| format!("{}: {e}", path.display()))?
        .iter()
        .enumerate()
        .map(|(i, s)| {
            s.to_params(robot)
                .map_err(|e| format!("{}: pose {}: {e}", path.display(), i + 1))
        })
        .collect()
}

fn pose_arg(what: &str, s: &str, robot: &RobotModel) -> Result<TaskParams, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|t| t.trim().parse::<f64>()).collect();
    let v = v.map_err(|e| format!("--{what}: {e} in '{s}'"))?;
    PoseSpec::from_values(&v)
        .and_then(|p| p.to_params(robot))
        .map_err(|e| format!("--{what}: {e}"))
}

fn json_out<T: Serialize>(v: &T) -> Result<(), String> {
    use std::io::Write;
    let text = serde_json::to_string_pretty(v).map_err(|e| e.to_string())?;
    // A closed pipe (`| head`) is not an error worth a panic.
    match writeln!(std::io::stdout().lock(), "{text}") {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(format!("stdout: {e}")),
        _ => Ok(()),
    }
}

// ------------------------------------------------------------ plot profile

#[derive(Serialize)]
struct JsonPlotProfile {
    robot: String,
    branch: &'static str,
    p: [f64; 6],
    out: String,
    peaks: Vec<(f64, f64, &'static str)>,
    global: Option<(f64, f64)>,
    inadmissible_deg: Vec<(f64, f64, String, String)>,
}

pub fn plot_profile(a: PlotProfileArgs) -> Result<(), String> {
    plot::check_output(&a.out)?;
    check_step(a.step_deg)?;
    let (robot, p, branch) = resolve_pose(&a.pose, a.no_limits)?;
    let margin_rad = check_margin(a.margin_deg, &robot)?;
    let title = format!(
        "{}  p_red = [{:.3}, {:.3}, {:.3}, {:.3}]  branch {}",
        robot.name,
        p.r_ref_m,
        p.beta_ref_rad,
        p.gamma_ee_rad,
        p.beta_ee_rad,
        branch.label()
    );
    let d = plot::profile_data(
        &robot,
        &p,
        branch,
        margin_rad,
        a.step_deg.to_radians(),
        title,
    )?;
    plot::plot_profile(&a.out, &d)?;
    let ranges = plot::inadmissible_ranges_deg(&d.set);
    if a.json {
        return json_out(&JsonPlotProfile {
            robot: robot.name.clone(),
            branch: branch.label(),
            p: p.to_array(),
            out: a.out.display().to_string(),
            peaks: d
                .peaks
                .iter()
                .map(|pk| (pk.lambda_rad.to_degrees(), pk.mu, kind(pk.kind)))
                .collect(),
            global: d
                .global
                .and_then(|g| d.peaks.get(g))
                .map(|g| (g.lambda_rad.to_degrees(), g.mu)),
            inadmissible_deg: ranges,
        });
    }
    println!(
        "wrote {} ({} local maxima, {} inadmissible ranges)",
        a.out.display(),
        d.peaks.len(),
        ranges.len()
    );
    for (i, pk) in d.peaks.iter().enumerate() {
        println!(
            "  λ {:>8.2}°  μ {:.6}  {}{}",
            pk.lambda_rad.to_degrees(),
            pk.mu,
            kind(pk.kind),
            if Some(i) == d.global {
                "  <- global"
            } else {
                ""
            }
        );
    }
    for iv in d.set.intervals() {
        println!(
            "  admissible [{:.2}°, {:.2}°]  bounded by {} / {}",
            iv.lo_rad.to_degrees(),
            iv.hi_rad.to_degrees(),
            bound_text(iv.lo_bound),
            bound_text(iv.hi_bound)
        );
    }
    Ok(())
}

// ------------------------------------------------------------ plot path

#[derive(Serialize)]
struct JsonTiming {
    n_s: usize,
    n_lambda: usize,
    runs: usize,
    min_ms: f64,
    median_ms: f64,
}

#[derive(Serialize)]
struct JsonPath<'a> {
    robot: String,
    branch: &'static str,
    out: String,
    interpolation: &'static str,
    waypoints: Vec<[f64; 6]>,
    map_compute: JsonTiming,
    mu_max: f64,
    limit_curves: &'a [crate::analysis::path::LimitCurve],
    paths: &'a [TrackedPath],
}

fn end_text(e: &PathEnd) -> String {
    match *e {
        PathEnd::Completed => "reaches s = 1".into(),
        PathEnd::JointLimit { s, joint, upper } => format!(
            "stops at the {} limit of A{joint} at s = {s:.2}",
            if upper { "upper" } else { "lower" }
        ),
        PathEnd::NoAdmissible { s } => format!("stops at s = {s:.2}: no admissible λ nearby"),
    }
}

/// The waypoints of `plot path` and `plan`: --start and --end, or --poses.
fn path_waypoints(
    start: &Option<String>,
    end: &Option<String>,
    poses: &Option<std::path::PathBuf>,
    robot: &RobotModel,
) -> Result<Vec<TaskParams>, String> {
    Ok(match (start, end, poses) {
        (Some(s), Some(e), None) => {
            vec![pose_arg("start", s, robot)?, pose_arg("end", e, robot)?]
        }
        (None, None, Some(f)) => {
            let w = read_poses(f, robot)?;
            if w.len() < 2 {
                return Err(format!("{}: a path needs at least 2 poses", f.display()));
            }
            w
        }
        _ => return Err("give --start and --end, or --poses FILE (see --help)".into()),
    })
}

pub fn plot_path(a: PlotPathArgs) -> Result<(), String> {
    plot::check_output(&a.out)?;
    let robot = load_robot(&a.path.robot, a.no_limits)?;
    let branch = parse_branch(&a.path.branch)?;
    let margin_rad = check_margin(a.margin_deg, &robot)?;
    if !(a.hysteresis.is_finite() && a.hysteresis >= 0.0) {
        return Err(format!("--hysteresis must be ≥ 0, got {}", a.hysteresis));
    }
    if a.path.steps < 2 || a.lambda_steps < 3 || a.path.steps > 100_000 || a.lambda_steps > 100_000
    {
        return Err(format!(
            "--steps must be in 2..=100000 and --lambda-steps in 3..=100000, got {} and {}",
            a.path.steps, a.lambda_steps
        ));
    }
    let waypoints = path_waypoints(&a.path.start, &a.path.end, &a.path.poses, &robot)?;
    let cfg = MapConfig {
        n_s: a.path.steps,
        n_lambda: a.lambda_steps,
        branch,
        margin_rad,
    };
    let map = compute_map(&robot, &waypoints, cfg)?;
    let timing = time_map(&robot, &waypoints, cfg);
    let curves = limit_curves(&map);
    let plan = PlanParams {
        branch,
        margin_rad,
        ..PlanParams::default()
    };
    let paths = [
        local_optimization_path(&robot, &map),
        hysteresis_path(&robot, &map, a.hysteresis, a.dwell),
        planned_path(&robot, &map.s, &map.params, a.duration_s, plan)?.0,
    ];
    let title = format!(
        "{}: μ(s, λ) along the path, branch {}",
        robot.name,
        branch.label()
    );
    plot::plot_path(&a.out, &title, &map, &curves, &paths)?;
    if a.json {
        return json_out(&JsonPath {
            robot: robot.name.clone(),
            branch: branch.label(),
            out: a.out.display().to_string(),
            interpolation: "linear in p (eq. 70 as p(s) = (1-s) p_start + s p_end), periodic angles along the shorter arc",
            waypoints: waypoints.iter().map(TaskParams::to_array).collect(),
            map_compute: timing,
            mu_max: map.mu_max(),
            limit_curves: &curves,
            paths: &paths,
        });
    }
    print_path_summary(&timing, &curves, &paths);
    println!("wrote {}", a.out.display());
    Ok(())
}

/// The map arithmetic alone (no drawing), timed over repeated runs.
fn time_map(robot: &RobotModel, waypoints: &[TaskParams], cfg: MapConfig) -> JsonTiming {
    // Time the map arithmetic alone over repeated runs (no drawing).
    let runs = 21;
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            let m = compute_map(robot, waypoints, cfg);
            let d = t.elapsed();
            std::hint::black_box(m).ok();
            d
        })
        .collect();
    times.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    JsonTiming {
        n_s: cfg.n_s,
        n_lambda: cfg.n_lambda,
        runs,
        min_ms: ms(times[0]),
        median_ms: ms(times[runs / 2]),
    }
}

/// The text summary of `plot path`: the map's timing, the joint-limit
/// curves and each path's mean μ and end.
fn print_path_summary(timing: &JsonTiming, curves: &[LimitCurve], paths: &[TrackedPath]) {
    println!(
        "map μ(s, λ) {} × {}: computed in {:.3} ms (median of {}; min {:.3} ms; drawing excluded)",
        timing.n_s, timing.n_lambda, timing.median_ms, timing.runs, timing.min_ms
    );
    let mut joints: Vec<u8> = curves.iter().map(|c| c.joint).collect();
    joints.sort();
    joints.dedup();
    println!(
        "joint-limit boundaries: {} curves (joints {:?})",
        curves.len(),
        joints
    );
    for p in paths {
        println!(
            "{:<24} mean μ {:.5} over {} samples, {}{}",
            p.rule,
            p.mean_mu,
            p.points.len(),
            end_text(&p.end),
            if p.rule.starts_with("global") {
                format!(", {} switches", p.switches)
            } else {
                String::new()
            }
        );
    }
}

// ------------------------------------------------------------ plan

#[derive(Serialize)]
struct JsonPlanSample {
    s: f64,
    lambda_deg: f64,
    mu: f64,
}

#[derive(Serialize)]
struct JsonPlan {
    robot: String,
    branch: &'static str,
    steps: usize,
    duration_s: f64,
    margin_deg: f64,
    end: PathEnd,
    /// The pose without arm angles on the branch, if that is what blocks.
    unreachable: Option<String>,
    mean_mu: f64,
    motion_deg: f64,
    peak_lambda_accel_deg_s2: f64,
    plan_ms: f64,
    samples: Vec<JsonPlanSample>,
}

pub fn plan(a: PlanArgs) -> Result<(), String> {
    use crate::control::plan::{Planner, Start};
    use crate::kinematics::SweepGrid;
    let robot = load_robot(&a.path.robot, false)?;
    let branch = parse_branch(&a.path.branch)?;
    let margin_rad = check_margin(a.margin_deg, &robot)?;
    if a.path.steps < 2 || a.path.steps > 100_000 {
        return Err(format!(
            "--steps must be in 2..=100000, got {}",
            a.path.steps
        ));
    }
    if !(a.duration_s.is_finite() && a.duration_s > 0.0) {
        return Err(format!("--duration-s must be > 0, got {}", a.duration_s));
    }
    let params = PlanParams {
        branch,
        margin_rad,
        velocity_share: a.velocity_share,
        lambda_rate_max_rad_s: a
            .lambda_rate_max_deg_s
            .map_or(PlanParams::default().lambda_rate_max_rad_s, f64::to_radians),
        ..PlanParams::default()
    };
    let waypoints = path_waypoints(&a.path.start, &a.path.end, &a.path.poses, &robot)?;
    let grid = SweepGrid::one_degree();
    let mut pl = Planner::new(&robot, &grid, a.path.steps, params).map_err(|e| format!("--{e}"))?;
    let dt = a.duration_s / (a.path.steps - 1) as f64;
    let t0 = Instant::now();
    for k in 0..a.path.steps {
        let s = k as f64 / (a.path.steps - 1) as f64;
        pl.set_sample(&robot, k, &interpolate(&waypoints, s), s, dt);
    }
    let sum = pl
        .plan(0, a.path.steps, Start::Free)
        .map_err(|e| e.to_string())?;
    let plan_ms = t0.elapsed().as_secs_f64() * 1e3;
    let (end, unreachable) = plan_end(sum.end);
    let samples: Vec<JsonPlanSample> = pl
        .s()
        .iter()
        .zip(pl.lambda_rad())
        .zip(pl.mu())
        .map(|((&s, &l), &mu)| JsonPlanSample {
            s,
            lambda_deg: l.to_degrees(),
            mu,
        })
        .collect();
    let motion_deg = sum.motion_cells as f64 * grid.step_rad().to_degrees();
    if a.json {
        return json_out(&JsonPlan {
            robot: robot.name.clone(),
            branch: branch.label(),
            steps: a.path.steps,
            duration_s: a.duration_s,
            margin_deg: a.margin_deg,
            end,
            unreachable,
            mean_mu: sum.mean_mu,
            motion_deg,
            peak_lambda_accel_deg_s2: sum.peak_lambda_accel_rad_s2.to_degrees(),
            plan_ms,
            samples,
        });
    }
    println!(
        "{}, branch {}: {} samples over {} s, 1° grid, margin {}°",
        robot.name,
        branch.label(),
        a.path.steps,
        a.duration_s,
        a.margin_deg
    );
    let blocked = blocked_text(&end, unreachable.as_deref());
    println!(
        "planned path {blocked}; mean μ {:.5} over {} samples, λ moves {motion_deg:.0}° in all, peak λ acceleration {:.0}°/s²; planned in {plan_ms:.3} ms",
        sum.mean_mu,
        samples.len(),
        sum.peak_lambda_accel_rad_s2.to_degrees()
    );
    println!("{:>8} {:>9} {:>9}", "s", "λ [deg]", "μ");
    let every = a.table_every.max(1);
    for (k, x) in samples.iter().enumerate() {
        if k % every == 0 || k + 1 == samples.len() {
            println!("{:>8.3} {:>9.1} {:>9.5}", x.s, x.lambda_deg, x.mu);
        }
    }
    Ok(())
}

/// How a plan ended, as a path end and, when a pose was unreachable, why.
fn plan_end(e: crate::control::plan::PlanEnd) -> (PathEnd, Option<String>) {
    use crate::control::plan::{BlockCause, PlanEnd};
    match e {
        PlanEnd::Completed => (PathEnd::Completed, None),
        PlanEnd::Blocked { s, cause, .. } => match cause {
            BlockCause::JointLimit(b) => (
                PathEnd::JointLimit {
                    s,
                    joint: b.joint,
                    upper: b.side == crate::kinematics::LimitSide::Upper,
                },
                None,
            ),
            BlockCause::Unreachable(e) => (PathEnd::NoAdmissible { s }, Some(e.to_string())),
            BlockCause::Unlabelled => (PathEnd::NoAdmissible { s }, None),
        },
    }
}

/// Where and why the planned path stops (`reaches s = 1` if it does not).
fn blocked_text(end: &PathEnd, unreachable: Option<&str>) -> String {
    match (end, unreachable) {
        (PathEnd::JointLimit { s, joint, upper }, _) => format!(
            "blocked at s = {s:.3} by the {} limit of A{joint}",
            if *upper { "upper" } else { "lower" }
        ),
        (PathEnd::NoAdmissible { s }, Some(e)) => format!("blocked at s = {s:.3}: {e}"),
        (PathEnd::NoAdmissible { s }, None) => format!("blocked at s = {s:.3}"),
        (PathEnd::Completed, _) => "reaches s = 1".into(),
    }
}

// ------------------------------------------------------------ stats

pub fn stats(a: StatsArgs) -> Result<(), String> {
    let fmt = a.format.to_ascii_lowercase();
    if fmt != "png" && fmt != "svg" {
        return Err(format!("--format must be png or svg, got '{}'", a.format));
    }
    if a.samples == 0 || a.samples > 200_000_000 {
        return Err(format!("--samples must be in 1..=2e8, got {}", a.samples));
    }
    plot::init_font()?;
    let robot = load_robot(&a.robot, false)?;
    std::fs::create_dir_all(&a.out_dir)
        .map_err(|e| format!("--out-dir {}: {e}", a.out_dir.display()))?;
    let progress = progress_line(!a.no_progress);
    let t = Instant::now();
    let r = run_stats(
        &robot,
        a.samples,
        a.optima_samples.unwrap_or(a.samples),
        a.seed,
        &progress,
    );
    let secs = t.elapsed().as_secs_f64();
    let f = |n: &str| a.out_dir.join(format!("{n}.{fmt}"));
    plot::plot_cdf(&f("cdf"), &r.sampling)?;
    plot::plot_histograms(&f("histograms"), &r.histograms)?;
    plot::plot_local_optima(&f("local_optima"), &r.local_optima)?;
    let summary = a.out_dir.join("summary.json");
    std::fs::write(
        &summary,
        serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", summary.display()))?;
    if a.json {
        return json_out(&r);
    }
    println!(
        "{}: {} samples per strategy, {} poses for Table 1, seed {} ({secs:.1} s)",
        r.robot, r.samples, r.local_optima.n, r.seed
    );
    println!(
        "average normalized manipulability (μ / {:.4}, the largest encountered):",
        r.sampling.normalizer
    );
    for s in &r.sampling.strategies {
        println!(
            "  {:<30} {:5.1} %   (paper {:.0} %)",
            s.strategy.label(),
            s.mean_normalized_percent,
            s.paper_mean_percent
        );
    }
    println!("local optima of μ(λ) per pose (Table 1; joint limits ignored):");
    for k in 1..=4 {
        println!(
            "  {k}: {:5.1} %   (paper {:.0} %)",
            r.local_optima.percent[k],
            r.local_optima.paper_percent_1_to_4[k - 1]
        );
    }
    let rest: f64 = r.local_optima.percent[5..].iter().sum::<f64>() + r.local_optima.percent[0];
    println!("  other (0 or ≥ 5): {rest:.2} %");
    println!("highest μ mode per parameter (Fig. 8):");
    for (name, x, m) in &r.histogram_peaks {
        println!("  {name:<9} at {x:>7.3}: mode μ {m:.4}");
    }
    println!(
        "wrote {}, {}, {}, {}",
        f("cdf").display(),
        f("histograms").display(),
        f("local_optima").display(),
        summary.display()
    );
    Ok(())
}

// ------------------------------------------------------------ placement

#[derive(Serialize)]
struct JsonPlacement<'a> {
    robot: String,
    out: String,
    best_overall: &'a crate::analysis::placement::OverallBest,
    task_poses: Option<&'a Placement>,
    r#box: Option<(&'a Placement, [f64; 3])>,
}

fn print_placement(title: &str, p: &Placement) {
    println!("{title}");
    println!(
        "  p = [{:.4} m, {:.2}°, {:.2}°, {:.2}°, {:.2}°, {:.2}°], λ = {:.2}°",
        p.p[0],
        p.p[1].to_degrees(),
        p.p[2].to_degrees(),
        p.p[3].to_degrees(),
        p.p[4].to_degrees(),
        p.p[5].to_degrees(),
        p.lambda_rad.to_degrees()
    );
    println!(
        "  mean μ {:.5}, min μ {:.5} over {} poses",
        p.mean_mu,
        p.min_mu,
        p.mu.len()
    );
    let t = p.t_base_reference;
    println!(
        "  reference pose in the base frame: x,y,z = {:.4}, {:.4}, {:.4} m  q = {:.4}, {:.4}, {:.4}, {:.4}",
        t[0], t[1], t[2], t[3], t[4], t[5], t[6]
    );
    let b = p.t_reference_base;
    println!(
        "  mount the base at (reference frame): x,y,z = {:.4}, {:.4}, {:.4} m  q = {:.4}, {:.4}, {:.4}, {:.4}",
        b[0], b[1], b[2], b[3], b[4], b[5], b[6]
    );
    let q: Vec<String> = p
        .q_reference_rad
        .iter()
        .map(|q| format!("{:.1}", q.to_degrees()))
        .collect();
    println!("  joints at the reference pose [°]: {}", q.join(", "));
}

pub fn placement(a: PlacementArgs) -> Result<(), String> {
    plot::check_output(&a.out)?;
    let robot = load_robot(&a.robot, false)?;
    let margin_rad = check_margin(a.margin_deg, &robot)?;
    let (box_size, g) = box_options(&a)?;
    let branch = parse_branch(&a.branch)?;
    plot::init_font()?;
    let cfg = PlacementConfig {
        candidates: a.candidates,
        starts: a.local_starts,
        seed: a.seed,
        branch,
        respect_limits: !a.no_limits,
        margin_rad,
        box_grid: [g[0] as usize, g[1] as usize, g[2] as usize],
    };
    let poses = a
        .poses
        .as_deref()
        .map(|f| read_poses(f, &robot))
        .transpose()?;
    let progress = progress_line(!a.no_progress);
    let overall = best_overall(&robot, a.starts, a.candidates, a.seed, &progress);
    let tasks = match &poses {
        Some(ps) => Some(place_for_poses(&robot, ps, &cfg, &progress)?),
        None => None,
    };
    let boxed = match box_size {
        Some(b) => Some((place_for_box(&robot, b, &cfg, &progress)?, b)),
        None => None,
    };
    let panels = plot::placement_panels(
        &robot,
        &overall,
        tasks.as_ref(),
        boxed.as_ref().map(|(p, b)| (p, *b)),
    );
    plot::plot_placement(&a.out, &robot, &panels)?;
    if a.json {
        return json_out(&JsonPlacement {
            robot: robot.name.clone(),
            out: a.out.display().to_string(),
            best_overall: &overall,
            task_poses: tasks.as_ref(),
            r#box: boxed.as_ref().map(|(p, b)| (p, *b)),
        });
    }
    print_overall(&overall);
    if let Some(t) = &tasks {
        print_placement("best placement for the task poses (eq. 66):", t);
    }
    if let Some((b, s)) = &boxed {
        print_placement(
            &format!(
                "best placement for the box {:.3} × {:.3} × {:.3} m (eq. 68):",
                s[0], s[1], s[2]
            ),
            b,
        );
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

/// The box options of `placement`: the box size (if any) and its grid,
/// checked along with the search counts.
fn box_options(a: &PlacementArgs) -> Result<(Option<[f64; 3]>, [f64; 3]), String> {
    let box_size = a
        .r#box
        .as_deref()
        .map(|s| parse_list::<3>("box", s))
        .transpose()?;
    if let Some(b) = box_size {
        if b.iter().any(|v| *v < 0.0) {
            return Err(format!("--box sizes must be ≥ 0, got {b:?}"));
        }
    }
    let g = parse_list::<3>("box-grid", &a.box_grid)?;
    if g.iter().any(|v| *v < 1.0 || *v > 20.0 || v.fract() != 0.0) {
        return Err(format!(
            "--box-grid needs three integers in 1..=20, got '{}'",
            a.box_grid
        ));
    }
    if a.starts == 0 || a.local_starts == 0 || a.candidates == 0 {
        return Err("--starts, --local-starts and --candidates must be ≥ 1".into());
    }
    Ok((box_size, g))
}

/// The text report of the best overall configuration (eq. 64).
fn print_overall(overall: &crate::analysis::placement::OverallBest) {
    println!(
        "best overall configuration (eq. 64, joint limits ignored): μ_max = {:.5}",
        overall.mu_max
    );
    println!(
        "  {} equivalent optima up to the shoulder/wrist flips of eq. 29 (paper: 8), {} joint vectors with q1 = q7 = 0;",
        overall.distinct_configurations.len(),
        overall.optima_rad.len(),
    );
    println!(
        "  {:.0} % of {} runs reached it (paper: 83 %)",
        100.0 * overall.converged_fraction,
        overall.starts
    );
    for q in &overall.distinct_configurations {
        let v: Vec<String> = q
            .iter()
            .map(|x| format!("{:7.2}", x.to_degrees()))
            .collect();
        println!("  q [°] = {}", v.join(" "));
    }
    println!(
        "  parameter space (batch pre-evaluation + Nelder–Mead): μ_max = {:.5} at r_ref {:.4} m, λ {:.2}°",
        overall.mu_max_parameter_space,
        overall.parameter_space_optimum[0],
        overall.parameter_space_optimum[4].to_degrees()
    );
}
