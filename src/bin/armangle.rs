//! `armangle`: the command-line tool for the closed-form null-space analysis.
//!
//! ```text
//! armangle profile --robot kuka_lwr4plus --p-red 0.6,0.7,1.4,0.7
//! armangle profile --pose 0.5,0.1,0.6,0,1,0,0 --json
//! ```

use armangle::config::load_robot_preset;
use armangle::kinematics::admissible::admissible_set;
use armangle::kinematics::reference::chain;
use armangle::kinematics::sweep::{sweep, PeakKind};
use armangle::kinematics::tsp::project_parts;
use armangle::kinematics::{
    Branch, Joints, KinError, NullSpaceCoeffs, RobotModel, SweepGrid, SweepResult, TaskParams,
};
use clap::{Args, Parser, Subcommand};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::Serialize;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "armangle",
    version,
    about = "Closed-form arm-angle (null-space) analysis for 7-DOF S-R-S arms"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// μ(λ) of one pose: admissible intervals with their bounding joints, local maxima, global maximum.
    ///
    /// Example: armangle profile --robot kuka_lwr4plus --p-red 0.6,0.7,1.4,0.7
    Profile(ProfileArgs),
    /// Pictures (PNG/SVG): μ(λ) of one pose (Fig. 10) or the null-space map along a path (Fig. 11).
    ///
    /// Example: armangle plot profile --robot kuka_lwr4plus --no-limits --p-red 0.6,0.7,1.4,0.7 --out fig10.png
    #[command(subcommand)]
    Plot(PlotCmd),
    /// The arm angle planned along a path: dynamic programming over the (s, λ) grid for the
    /// largest Σ μ under the joint limits (with margin) and the joints' velocity limits; λ(s),
    /// μ(s), mean μ, and where the path is blocked, by which joint.
    ///
    /// Example: armangle plan --robot kuka_lwr4plus --poses path.csv --duration-s 2
    Plan(PlanArgs),
    /// Sections 4.3–4.5 on N samples: CDFs of normalized μ for the three sampling strategies
    /// (Fig. 7), local optima per pose (Table 1), μ against each parameter (Fig. 8).
    ///
    /// Example: armangle stats --robot kuka_lwr4plus --samples 1000000 --out-dir stats/
    Stats(StatsArgs),
    /// Section 5.1: best overall configuration (eq. 64), best placement for task poses (eq. 66)
    /// and for a box workspace (eq. 68).
    ///
    /// Example: armangle placement --robot kuka_lwr4plus --box 0.4,0.4,0.3 --out placement.png
    Placement(PlacementArgs),
    /// This machine's wake-up latency at the node's rate and real-time setup (a built-in
    /// cyclictest): the floor under the node's period error.
    ///
    /// Example: armangle rt-latency --seconds 20 --cpu 1
    RtLatency(RtLatencyArgs),
    /// Publish the built-in demo target sequence on /target_pose (ROS 2).
    ///
    /// Example: armangle demo-targets --ros-args -p robot:=kuka_iiwa14_r820
    #[cfg(feature = "ros")]
    #[command(disable_help_flag = true)]
    DemoTargets(DemoArgs),
    /// Publish a static transform on /tf_static until interrupted (like static_transform_publisher).
    ///
    /// Example: armangle tf-static --parent world --child camera --xyz 0.5,0,1.2 --rpy 0,1.57,0
    #[cfg(feature = "ros")]
    #[command(disable_help_flag = true)]
    TfStatic(DemoArgs),
    /// Publish a transform moving at constant velocity on /tf until interrupted.
    ///
    /// Example: armangle tf-moving --parent world --child mover --rate-hz 10 --velocity 0.01,0,0
    #[cfg(feature = "ros")]
    #[command(disable_help_flag = true)]
    TfMoving(DemoArgs),
}

#[derive(Args)]
struct RtLatencyArgs {
    /// How long to measure, in seconds.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Period in µs (the node's cycle_period_us, 1000 µs by default).
    #[arg(long, default_value_t = 1000)]
    period_us: u32,
    /// SCHED_FIFO priority, 1..=99; 0 = normal scheduling (the node's realtime_priority).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(0..=99))]
    priority: i32,
    /// Pin the thread to this CPU (the node's cpu_affinity); default: not pinned.
    #[arg(long)]
    cpu: Option<usize>,
    /// Hold this /dev/cpu_dma_latency request, in µs; -1 = leave the system setting
    /// (the node's cpu_dma_latency_us).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true,
          value_parser = clap::value_parser!(i32).range(-1..=10000))]
    cpu_dma_latency_us: i32,
    /// Wake this long (µs) before each deadline and busy-wait to it (the node's deadline_spin_us).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=500))]
    spin_us: u32,
    /// Do not lock memory (mlockall), unlike the node's default lock_memory.
    #[arg(long)]
    no_mlock: bool,
    /// Machine-readable JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum PlotCmd {
    /// μ(λ) of one pose like Figure 10: inadmissible ranges shaded and labelled by the
    /// bounding joint, local maxima marked, the global one highlighted.
    ///
    /// Example: armangle plot profile --robot kuka_lwr4plus --p-red 0.6,0.7,1.4,0.7 --out fig10.png
    Profile(PlotProfileArgs),
    /// μ(s, λ) along a path like Figure 11: heat map, joint-limit boundaries labelled by joint,
    /// the local-optimization path and the global-with-hysteresis path.
    ///
    /// The path interpolates p linearly (eq. 70 read as p(s) = (1−s)·p_start + s·p_end; the
    /// periodic angles along the shorter arc), piecewise through the poses of --poses.
    ///
    /// Example: armangle plot path --robot kuka_lwr4plus --start 0.47,-1.7,0.8,-2.64,1.62,0.49 --end 0.7,0.82,2.34,-3.11,1.0,0.92 --out fig11.png
    Path(PlotPathArgs),
}

#[derive(Args)]
struct PlotProfileArgs {
    #[command(flatten)]
    pose: PoseArgs,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    margin_deg: f64,
    /// Ignore joint position limits (nothing is shaded).
    #[arg(long)]
    no_limits: bool,
    /// Grid step in degrees (360 / step = 4..1440 steps).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    step_deg: f64,
    /// Output picture (.png or .svg).
    #[arg(long, default_value = "profile.png")]
    out: std::path::PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PlotPathArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_iiwa14_r820")]
    robot: String,
    /// Start pose: x,y,z,qx,qy,qz,qw (TCP in the base frame) or p (6 numbers, eq. 20).
    #[arg(
        long,
        allow_hyphen_values = true,
        requires = "end",
        conflicts_with = "poses"
    )]
    start: Option<String>,
    /// End pose, same forms as --start.
    #[arg(long, allow_hyphen_values = true, requires = "start")]
    end: Option<String>,
    /// CSV or JSON file of ≥ 2 poses (one per line / entry, 7 or 6 numbers), passed in order.
    #[arg(long)]
    poses: Option<std::path::PathBuf>,
    /// Branch as the signs of q2, q4, q6: +-+ (the standard one), +++, ++-, +--, -++, -+-,
    /// --+ or ---. Labels starting with '-' are taken as they are: `--branch --+` and
    /// `--branch=--+` both work.
    #[arg(long, default_value = "+-+", allow_hyphen_values = true)]
    branch: String,
    /// Samples along s.
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Samples of λ over [−180°, 180°] (361 = 1°).
    #[arg(long, default_value_t = 361)]
    lambda_steps: usize,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    margin_deg: f64,
    /// Ignore joint position limits.
    #[arg(long)]
    no_limits: bool,
    /// Hysteresis ratio h: switch peaks when another is ≥ (1 + h)·better.
    #[arg(long, default_value_t = 0.05)]
    hysteresis: f64,
    /// Duration of the path in s (uniform pace) for the planned path's velocity bounds.
    #[arg(long, default_value_t = 2.0)]
    duration_s: f64,
    /// Samples the switching condition must hold before switching.
    #[arg(long, default_value_t = 3)]
    dwell: usize,
    /// Output picture (.png or .svg).
    #[arg(long, default_value = "path.png")]
    out: std::path::PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    json: bool,
}

/// `armangle plan`.
#[derive(Args)]
struct PlanArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_iiwa14_r820")]
    robot: String,
    /// Start pose: x,y,z,qx,qy,qz,qw (TCP in the base frame) or p (6 numbers, eq. 20).
    #[arg(
        long,
        allow_hyphen_values = true,
        requires = "end",
        conflicts_with = "poses"
    )]
    start: Option<String>,
    /// End pose, same forms as --start.
    #[arg(long, allow_hyphen_values = true, requires = "start")]
    end: Option<String>,
    /// CSV or JSON file of ≥ 2 poses (one per line / entry, 7 or 6 numbers), passed in order;
    /// the path interpolates p between them (as `plot path`).
    #[arg(long)]
    poses: Option<std::path::PathBuf>,
    /// Branch as the signs of q2, q4, q6 (see `plot path`).
    #[arg(long, default_value = "+-+", allow_hyphen_values = true)]
    branch: String,
    /// Samples along s.
    #[arg(long, default_value_t = 100)]
    steps: usize,
    /// Duration of the path in s (uniform pace): sets how far λ may move between samples.
    #[arg(long, default_value_t = 2.0)]
    duration_s: f64,
    /// Safety margin subtracted from every joint limit, in degrees (the node's default is 2).
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
    margin_deg: f64,
    /// Share of the joint velocity limits the elbow's motion may use, in (0, 1].
    #[arg(long, default_value_t = 0.97)]
    velocity_share: f64,
    /// Cap on the arm angle's rate, in degrees per second (default 3 rad/s, about 172°/s).
    #[arg(long)]
    lambda_rate_max_deg_s: Option<f64>,
    /// Print every this many samples in the table (all go to --json).
    #[arg(long, default_value_t = 10)]
    table_every: usize,
    /// Machine-readable JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct StatsArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_lwr4plus")]
    robot: String,
    /// Samples per sampling strategy (Fig. 7, 8).
    #[arg(long, default_value_t = 1_000_000)]
    samples: usize,
    /// Poses for the local-optima count (Table 1); default: --samples.
    #[arg(long)]
    optima_samples: Option<usize>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Directory for cdf.png, histograms.png, local_optima.png and summary.json.
    #[arg(long, default_value = "armangle-stats")]
    out_dir: std::path::PathBuf,
    /// Picture format: png or svg.
    #[arg(long, default_value = "png")]
    format: String,
    /// No progress line on stderr.
    #[arg(long)]
    no_progress: bool,
    /// Print the JSON summary instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PlacementArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_lwr4plus")]
    robot: String,
    /// CSV or JSON file of task poses (7 or 6 numbers each) for eq. 66.
    #[arg(long)]
    poses: Option<std::path::PathBuf>,
    /// Box workspace Δx,Δy,Δz in m for eq. 68 (V = [−Δx/2, Δx/2] × [−Δy/2, Δy/2] × [0, Δz]).
    #[arg(long, allow_hyphen_values = true)]
    r#box: Option<String>,
    /// Grid points per box axis (the integral of eq. 68 as a mean).
    #[arg(long, default_value = "4,4,3")]
    box_grid: String,
    /// Local runs for the best overall configuration (eq. 64; the paper uses 1000).
    #[arg(long, default_value_t = 1000)]
    starts: usize,
    /// Random candidates batch-evaluated before the local searches.
    #[arg(long, default_value_t = 200_000)]
    candidates: usize,
    /// Local searches started from the best candidates (eqs. 66, 68).
    #[arg(long, default_value_t = 16)]
    local_starts: usize,
    /// Branch for the joint-limit checks, as the signs of q2, q4, q6: +-+ (the standard one), +++, ++-, +--, -++, -+-,
    /// --+ or ---. Labels starting with '-' are taken as they are: `--branch --+` and
    /// `--branch=--+` both work.
    #[arg(long, default_value = "+-+", allow_hyphen_values = true)]
    branch: String,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    margin_deg: f64,
    /// Ignore joint limits in eqs. 66 and 68 (eq. 64 always ignores them).
    #[arg(long)]
    no_limits: bool,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output picture (.png or .svg).
    #[arg(long, default_value = "placement.png")]
    out: std::path::PathBuf,
    /// No progress line on stderr.
    #[arg(long)]
    no_progress: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

#[cfg(feature = "ros")]
#[derive(Args)]
struct DemoArgs {
    /// Arguments passed through to the demo publisher (e.g. --ros-args ...).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    rest: Vec<String>,
}

/// The pose options shared by `profile` and `plot profile`.
#[derive(Args)]
struct PoseArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_iiwa14_r820")]
    robot: String,
    /// TCP pose in the base frame: x,y,z in m, then the quaternion qx,qy,qz,qw.
    #[arg(long, allow_hyphen_values = true, conflicts_with_all = ["p", "p_red", "joints"])]
    pose: Option<String>,
    /// Full parameter vector p (eq. 20): r_ref in m, then γ_ref, β_ref, γ_EE, β_EE, ψ_EE in rad.
    #[arg(long, allow_hyphen_values = true, conflicts_with_all = ["p_red", "joints"])]
    p: Option<String>,
    /// Reduced vector p_red (eq. 22): r_ref in m, then β_ref, γ_EE, β_EE in rad; γ_ref = ψ_EE = 0.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "joints")]
    p_red: Option<String>,
    /// Joint vector A1..A7 in degrees: profile the pose it reaches, on its branch.
    #[arg(long, allow_hyphen_values = true)]
    joints: Option<String>,
    /// Branch as the signs of q2, q4, q6: +-+ (the standard one), +++, ++-, +--, -++, -+-,
    /// --+ or ---. Labels starting with '-' are taken as they are: `--branch --+` and
    /// `--branch=--+` both work.
    #[arg(long, default_value = "+-+", allow_hyphen_values = true)]
    branch: String,
}

#[derive(Args)]
struct ProfileArgs {
    #[command(flatten)]
    pose: PoseArgs,
    /// Grid step in degrees (360 / step = 4..1440 steps).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    step_deg: f64,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    margin_deg: f64,
    /// Ignore joint position limits (the paper's Table 1 / Figure 10 setting).
    #[arg(long)]
    no_limits: bool,
    /// Print μ every this many degrees in the table (all samples go to --csv/--json).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    table_every_deg: f64,
    /// Machine-readable JSON.
    #[arg(long, conflicts_with = "csv")]
    json: bool,
    /// CSV of the profile: lambda_deg,mu,admissible.
    #[arg(long)]
    csv: bool,
}

fn parse_list<const N: usize>(what: &str, s: &str) -> Result<[f64; N], String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|t| t.trim().parse::<f64>()).collect();
    let v = v.map_err(|e| format!("--{what}: {e} in '{s}'"))?;
    if v.len() != N || v.iter().any(|x| !x.is_finite()) {
        return Err(format!(
            "--{what} needs {N} finite comma-separated numbers, got '{s}'"
        ));
    }
    let mut a = [0.0; N];
    a.copy_from_slice(&v);
    Ok(a)
}

fn parse_branch(s: &str) -> Result<Branch, String> {
    Branch::ALL
        .into_iter()
        .find(|b| b.label() == s)
        .ok_or_else(|| format!("--branch must be three signs of q2,q4,q6 like +-+, got '{s}'"))
}

/// `--margin-deg` in radians: finite, ≥ 0 (a negative margin would widen
/// the limits beyond the robot's) and below the smallest position limit, so
/// that every joint keeps a non-empty range.
fn check_margin(margin_deg: f64, robot: &RobotModel) -> Result<f64, String> {
    if !(margin_deg.is_finite() && margin_deg >= 0.0) {
        return Err(format!(
            "--margin-deg {margin_deg} must be ≥ 0 (it is subtracted from every joint limit)"
        ));
    }
    let (j, lim) = robot.limits.position_rad.iter().copied().enumerate().fold(
        (0, f64::INFINITY),
        |a, (j, l)| if l < a.1 { (j, l) } else { a },
    );
    let lim_deg = (lim.to_degrees() * 1e6).round() / 1e6;
    if margin_deg >= lim_deg {
        return Err(format!(
            "--margin-deg {margin_deg} must be below {lim_deg}° for {}: A{} (limit ±{lim_deg}°) \
             would keep no range",
            robot.name,
            j + 1
        ));
    }
    Ok(margin_deg.to_radians())
}

/// `--step-deg` of a λ grid: 360° in 4..1440 steps.
fn check_step(step_deg: f64) -> Result<(), String> {
    if (0.25..=90.0).contains(&step_deg) && SweepGrid::new(step_deg.to_radians()).is_ok() {
        Ok(())
    } else {
        Err(format!(
            "--step-deg {step_deg} must be in [0.25, 90] (360° in 4..1440 steps)"
        ))
    }
}

#[derive(Serialize)]
struct JsonBound {
    joint: u8,
    side: &'static str,
}

#[derive(Serialize)]
struct JsonInterval {
    lo_deg: f64,
    hi_deg: f64,
    lo_bound: Option<JsonBound>,
    hi_bound: Option<JsonBound>,
}

#[derive(Serialize)]
struct JsonPeak {
    lambda_deg: f64,
    mu: f64,
    interval: u8,
    kind: &'static str,
}

#[derive(Serialize)]
struct JsonProfile {
    robot: String,
    branch: &'static str,
    p: [f64; 6],
    q4_deg: f64,
    intervals: Vec<JsonInterval>,
    peaks: Vec<JsonPeak>,
    global: Option<JsonPeak>,
    lambda_deg: Vec<f64>,
    mu: Vec<Option<f64>>,
}

fn bound(b: Option<armangle::kinematics::JointBound>) -> Option<JsonBound> {
    b.map(|b| JsonBound {
        joint: b.joint,
        side: if b.side == armangle::kinematics::LimitSide::Upper {
            "+"
        } else {
            "-"
        },
    })
}

fn kind(k: PeakKind) -> &'static str {
    match k {
        PeakKind::Interior => "interior",
        PeakKind::AtLowerEnd => "at lower limit",
        PeakKind::AtUpperEnd => "at upper limit",
    }
}

/// `A3-`, `A5+` (as in the plots), or `-` for no bound.
fn bound_text(b: Option<armangle::kinematics::JointBound>) -> String {
    b.map_or_else(|| "-".into(), |b| b.to_string())
}

/// The robot (limits dropped with `no_limits`), the pose and the branch the
/// pose options select (`--joints` sets the branch of the joints).
fn resolve_pose(a: &PoseArgs, no_limits: bool) -> Result<(RobotModel, TaskParams, Branch), String> {
    let mut robot: RobotModel = load_robot_preset(&a.robot).map_err(|e| e.to_string())?;
    if no_limits {
        robot = robot.without_position_limits();
    }
    let mut branch = parse_branch(&a.branch)?;
    let p = if let Some(s) = &a.pose {
        let v = parse_list::<7>("pose", s)?;
        let q = Quaternion::new(v[6], v[3], v[4], v[5]);
        if (q.norm() - 1.0).abs() > 1e-3 {
            return Err(format!("--pose quaternion norm {:.6} is not 1", q.norm()));
        }
        let r = UnitQuaternion::from_quaternion(q)
            .to_rotation_matrix()
            .into_inner();
        project_parts(&robot, &Vector3::new(v[0], v[1], v[2]), &r, 0.0)
            .map_err(|e| e.to_string())?
    } else if let Some(s) = &a.p {
        let v = parse_list::<6>("p", s)?;
        TaskParams {
            r_ref_m: v[0],
            gamma_ref_rad: v[1],
            beta_ref_rad: v[2],
            gamma_ee_rad: v[3],
            beta_ee_rad: v[4],
            psi_ee_rad: v[5],
        }
    } else if let Some(s) = &a.p_red {
        TaskParams::from_reduced(parse_list::<4>("p-red", s)?)
    } else if let Some(s) = &a.joints {
        let q = Joints::from(parse_list::<7>("joints", s)?.map(f64::to_radians));
        branch = Branch::of_joints(&q);
        let t = chain(&robot, &q).t_base_tcp;
        armangle::kinematics::project(&robot, &t, 0.0).map_err(|e| e.to_string())?
    } else {
        return Err("give a pose: --pose, --p, --p-red or --joints (see --help)".into());
    };
    Ok((robot, p, branch))
}

fn profile(a: ProfileArgs) -> Result<(), String> {
    check_step(a.step_deg)?;
    if !(a.table_every_deg.is_finite() && a.table_every_deg > 0.0 && a.table_every_deg <= 360.0) {
        return Err(format!(
            "--table-every-deg {} must be in (0, 360]",
            a.table_every_deg
        ));
    }
    let (robot, p, branch) = resolve_pose(&a.pose, a.no_limits)?;
    let margin = check_margin(a.margin_deg, &robot)?;
    let grid = SweepGrid::new(a.step_deg.to_radians())
        .map_err(|_| format!("--step-deg {}: no grid", a.step_deg))?;
    let coeffs = NullSpaceCoeffs::new(&robot, &p).map_err(|e: KinError| e.to_string())?;
    let set = admissible_set(&robot, &p, branch, margin).map_err(|e| {
        if a.margin_deg > 0.0 {
            format!("{e} (the limits less --margin-deg {})", a.margin_deg)
        } else {
            e.to_string()
        }
    })?;
    let mut res = SweepResult::default();
    sweep(&coeffs, &set, &grid, &mut res);
    let n = grid.len();
    let lam_deg: Vec<f64> = (0..n).map(|k| grid.lambda(k).to_degrees()).collect();
    let mu_all: Vec<f64> = (0..n).map(|k| coeffs.mu_at(grid.lambda(k))).collect();
    let admissible: Vec<bool> = (0..n).map(|k| res.mu_at_grid(k).is_finite()).collect();
    let pv = [
        p.r_ref_m,
        p.gamma_ref_rad,
        p.beta_ref_rad,
        p.gamma_ee_rad,
        p.beta_ee_rad,
        p.psi_ee_rad,
    ];
    if a.csv {
        println!("lambda_deg,mu,admissible");
        for k in 0..n {
            println!("{:.6},{:.9},{}", lam_deg[k], mu_all[k], admissible[k] as u8);
        }
        return Ok(());
    }
    let jpeak = |pk: &armangle::kinematics::Peak| JsonPeak {
        lambda_deg: pk.lambda_rad.to_degrees(),
        mu: pk.mu,
        interval: pk.interval,
        kind: kind(pk.kind),
    };
    if a.json {
        let j = JsonProfile {
            robot: robot.name.clone(),
            branch: branch.label(),
            p: pv,
            q4_deg: -coeffs.triangle.q4_abs_rad.to_degrees()
                * if branch.elbow_flipped() { -1.0 } else { 1.0 },
            intervals: set
                .intervals()
                .iter()
                .map(|iv| JsonInterval {
                    lo_deg: iv.lo_rad.to_degrees(),
                    hi_deg: iv.hi_rad.to_degrees(),
                    lo_bound: bound(iv.lo_bound),
                    hi_bound: bound(iv.hi_bound),
                })
                .collect(),
            peaks: res.peaks().iter().map(jpeak).collect(),
            global: res.global_peak().as_ref().map(jpeak),
            lambda_deg: lam_deg,
            mu: (0..n)
                .map(|k| Some(res.mu_at_grid(k)).filter(|v| v.is_finite()))
                .collect(),
        };
        println!(
            "{}",
            serde_json::to_string_pretty(&j).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!(
        "robot   {}   branch {} (signs of q2, q4, q6)",
        robot.name,
        branch.label()
    );
    println!(
        "p       r_ref {:.4} m  γ_ref {:.2}°  β_ref {:.2}°  γ_EE {:.2}°  β_EE {:.2}°  ψ_EE {:.2}°",
        p.r_ref_m,
        p.gamma_ref_rad.to_degrees(),
        p.beta_ref_rad.to_degrees(),
        p.gamma_ee_rad.to_degrees(),
        p.beta_ee_rad.to_degrees(),
        p.psi_ee_rad.to_degrees()
    );
    println!("|q4|    {:.2}°", coeffs.triangle.q4_abs_rad.to_degrees());
    println!();
    if set.is_empty() {
        println!("admissible λ: none (every arm angle violates a joint limit on this branch)");
    } else {
        println!(
            "admissible λ intervals ({:.2}° in all):",
            set.total_width_rad().to_degrees()
        );
        println!(
            "  {:>9} {:>9} {:>8}  bounded by",
            "from °", "to °", "width °"
        );
        for iv in set.intervals() {
            println!(
                "  {:>9.3} {:>9.3} {:>8.3}  {} / {}",
                iv.lo_rad.to_degrees(),
                iv.hi_rad.to_degrees(),
                iv.width_rad().to_degrees(),
                bound_text(iv.lo_bound),
                bound_text(iv.hi_bound)
            );
        }
    }
    println!();
    println!("local maxima of μ:");
    println!("  {:>9} {:>9} {:>8}  where", "λ °", "μ", "interval");
    let g = res.global;
    for (i, pk) in res.peaks().iter().enumerate() {
        let star = if Some(i as u8) == g {
            "  <- global"
        } else {
            ""
        };
        println!(
            "  {:>9.3} {:>9.6} {:>8}  {}{}",
            pk.lambda_rad.to_degrees(),
            pk.mu,
            pk.interval,
            kind(pk.kind),
            star
        );
    }
    println!();
    println!("μ(λ) every {}° ('x' = inadmissible):", a.table_every_deg);
    let every = ((a.table_every_deg / grid.step_rad().to_degrees()).round() as usize).max(1);
    let mx = mu_all.iter().cloned().fold(1e-12, f64::max);
    for k in (0..n).step_by(every) {
        let bar = "#".repeat((40.0 * mu_all[k] / mx).round() as usize);
        println!(
            "  {:>8.1}  {:.6} {} {}",
            lam_deg[k],
            mu_all[k],
            if admissible[k] { ' ' } else { 'x' },
            bar
        );
    }
    Ok(())
}

#[path = "armangle_cli/analysis.rs"]
mod cli_plot;

fn main() -> ExitCode {
    // Die quietly on a closed pipe (`armangle profile ... | head`) instead of
    // panicking inside println!.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            // one line: clap's first line, without the usage block
            let text = e.render().to_string();
            eprintln!("{}", text.lines().next().unwrap_or("error: bad arguments"));
            return ExitCode::from(2);
        }
    };
    let r = match cli.cmd {
        Cmd::Profile(a) => profile(a),
        Cmd::Plot(PlotCmd::Profile(a)) => cli_plot::plot_profile(a),
        Cmd::Plot(PlotCmd::Path(a)) => cli_plot::plot_path(a),
        Cmd::Plan(a) => cli_plot::plan(a),
        Cmd::Stats(a) => cli_plot::stats(a),
        Cmd::Placement(a) => cli_plot::placement(a),
        Cmd::RtLatency(a) => rt_latency(a),
        #[cfg(feature = "ros")]
        Cmd::DemoTargets(d) => demo_targets(d.rest),
        #[cfg(feature = "ros")]
        Cmd::TfStatic(d) => tf_publisher(d.rest, false),
        #[cfg(feature = "ros")]
        Cmd::TfMoving(d) => tf_publisher(d.rest, true),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `armangle rt-latency`: the node's wake-up loop with no work
/// ([`measure_wake_latency`]), reported as period error.
fn rt_latency(a: RtLatencyArgs) -> Result<(), String> {
    use armangle::rt::latency::measure_wake_latency;
    use armangle::rt::sched::RtOptions;
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 86_400.0) {
        return Err(format!("--seconds {} must be in (0, 86400]", a.seconds));
    }
    if a.period_us == 0 {
        return Err("--period-us must be positive".into());
    }
    if let Some(cpu) = a.cpu {
        let allowed = allowed_cpus();
        if !allowed.contains(&cpu) {
            return Err(format!(
                "--cpu {cpu}: this process may run on CPUs {} only",
                cpu_list_text(&allowed)
            ));
        }
    }
    let period_ns = i64::from(a.period_us) * 1000;
    let cycles = ((a.seconds * 1e9 / period_ns as f64).round() as u64).max(1);
    let opts = RtOptions {
        fifo_priority: (a.priority > 0).then_some(a.priority),
        lock_memory: !a.no_mlock,
        cpu: a.cpu,
        cpu_latency_us: (a.cpu_dma_latency_us >= 0).then_some(a.cpu_dma_latency_us),
        deadline_spin_ns: i64::from(a.spin_us) * 1000,
        cache_warm_up: false,
        inject_slow_cycle: None,
    };
    let t0 = std::time::Instant::now();
    let w = measure_wake_latency(opts, period_ns, cycles).map_err(|e| e.to_string())?;
    let wall_s = t0.elapsed().as_secs_f64();
    let h = &w.lateness;
    let us = |q: f64| h.quantile_ns(q) as f64 / 1e3;
    let max_us = h.summary().max_ns as f64 / 1e3;
    let warning = w.setup.warning();
    if a.json {
        let v = serde_json::json!({
            "cycles": h.count(),
            "wall_s": wall_s,
            "wakeups_per_s": h.count() as f64 / wall_s,
            "period_error_us_p50": us(0.5),
            "period_error_us_p99": us(0.99),
            "period_error_us_p99_9": us(0.999),
            "period_error_us_max": max_us,
            "early_wakes": w.early_wakes,
            "setup_warning": warning,
        });
        println!("{v}");
    } else {
        println!(
            "{} wake-ups in {wall_s:.1} s ({:.1}/s); period error p50 {:.0} µs, p99 {:.0} µs, \
             p99.9 {:.0} µs, max {max_us:.0} µs",
            h.count(),
            h.count() as f64 / wall_s,
            us(0.5),
            us(0.99),
            us(0.999)
        );
        if !warning.is_empty() {
            println!("setup: {warning}");
        }
    }
    Ok(())
}

/// The CPUs this process may run on (its affinity mask).
fn allowed_cpus() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity
    // writes at most size_of::<cpu_set_t>() bytes into it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return (0..std::thread::available_parallelism().map_or(1, |n| n.get())).collect();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// `0-3,6` for [0, 1, 2, 3, 6].
fn cpu_list_text(cpus: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let mut j = i;
        while j + 1 < cpus.len() && cpus[j + 1] == cpus[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            cpus[i].to_string()
        } else {
            format!("{}-{}", cpus[i], cpus[j])
        });
        i = j + 1;
    }
    if parts.is_empty() {
        "(none)".into()
    } else {
        parts.join(",")
    }
}

#[cfg(feature = "ros")]
fn demo_targets(rest: Vec<String>) -> Result<(), String> {
    let wants_help = rest
        .iter()
        .take_while(|a| *a != "--ros-args")
        .any(|a| a == "-h" || a == "--help");
    match armangle::ros::demo_targets::run(rest) {
        // clap's help text comes back as a usage "error"
        Err(armangle::ros::demo_targets::DemoError::Usage(text)) if wants_help => {
            println!("{text}");
            Ok(())
        }
        r => r.map_err(|e| e.to_string()),
    }
}

#[cfg(feature = "ros")]
fn tf_publisher(rest: Vec<String>, moving: bool) -> Result<(), String> {
    use armangle::ros::tf_publisher::{run_moving, run_static, TfPublisherError};
    let wants_help = rest
        .iter()
        .take_while(|a| *a != "--ros-args")
        .any(|a| a == "-h" || a == "--help");
    let r = if moving {
        run_moving(rest)
    } else {
        run_static(rest)
    };
    match r {
        // clap's help text comes back as a usage "error"
        Err(TfPublisherError::Usage(text)) if wants_help => {
            println!("{text}");
            Ok(())
        }
        r => r.map_err(|e| e.to_string()),
    }
}
