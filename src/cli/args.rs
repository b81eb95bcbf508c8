//! The arguments of `armangle`'s subcommands (clap derive).

use clap::{Args, Subcommand};

#[derive(Args)]
pub struct RtLatencyArgs {
    /// How long to measure, in seconds.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Period in µs (the node's cycle_period_us, 1000 µs by default).
    #[arg(long, default_value_t = 1000)]
    pub period_us: u32,
    /// SCHED_FIFO priority, 1..=99; 0 = normal scheduling (the node's realtime_priority).
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub priority: i32,
    /// Pin the thread to this CPU (the node's cpu_affinity); default: not pinned.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Hold this /dev/cpu_dma_latency request, in µs; -1 = leave the system setting
    /// (the node's cpu_dma_latency_us).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true,
          value_parser = clap::value_parser!(i32).range(-1..=10000))]
    pub cpu_dma_latency_us: i32,
    /// Wake this long (µs) before each deadline and busy-wait to it (the node's deadline_spin_us).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=500))]
    pub spin_us: u32,
    /// Do not lock memory (mlockall), unlike the node's default lock_memory.
    #[arg(long)]
    pub no_mlock: bool,
    /// Machine-readable JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Subcommand)]
pub enum PlotCmd {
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
pub struct PlotProfileArgs {
    #[command(flatten)]
    pub pose: PoseArgs,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub margin_deg: f64,
    /// Ignore joint position limits (nothing is shaded).
    #[arg(long)]
    pub no_limits: bool,
    /// Grid step in degrees (360 / step = 4..1440 steps).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub step_deg: f64,
    /// Output picture (.png or .svg).
    #[arg(long, default_value = "profile.png")]
    pub out: std::path::PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct PlotPathArgs {
    #[command(flatten)]
    pub path: PathSpecArgs,
    /// Samples of λ over [−180°, 180°] (361 = 1°).
    #[arg(long, default_value_t = 361)]
    pub lambda_steps: usize,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub margin_deg: f64,
    /// Ignore joint position limits.
    #[arg(long)]
    pub no_limits: bool,
    /// Hysteresis ratio h: switch peaks when another is ≥ (1 + h)·better.
    #[arg(long, default_value_t = 0.05)]
    pub hysteresis: f64,
    /// Duration of the path in s (uniform pace) for the planned path's velocity bounds.
    #[arg(long, default_value_t = 2.0)]
    pub duration_s: f64,
    /// Samples the switching condition must hold before switching.
    #[arg(long, default_value_t = 3)]
    pub dwell: usize,
    /// Output picture (.png or .svg).
    #[arg(long, default_value = "path.png")]
    pub out: std::path::PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `armangle plan`.
#[derive(Args)]
pub struct PlanArgs {
    #[command(flatten)]
    pub path: PathSpecArgs,
    /// Duration of the path in s (uniform pace): sets how far λ may move between samples.
    #[arg(long, default_value_t = 2.0)]
    pub duration_s: f64,
    /// Safety margin subtracted from every joint limit, in degrees (the node's default is 2).
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
    pub margin_deg: f64,
    /// Share of the joint velocity limits the elbow's motion may use, in (0, 1].
    #[arg(long, default_value_t = 0.97)]
    pub velocity_share: f64,
    /// Cap on the arm angle's rate, in degrees per second (default 3 rad/s, about 172°/s).
    #[arg(long)]
    pub lambda_rate_max_deg_s: Option<f64>,
    /// Print every this many samples in the table (all go to --json).
    #[arg(long, default_value_t = 10)]
    pub table_every: usize,
    /// Machine-readable JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct StatsArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_lwr4plus")]
    pub robot: String,
    /// Samples per sampling strategy (Fig. 7, 8).
    #[arg(long, default_value_t = 1_000_000)]
    pub samples: usize,
    /// Poses for the local-optima count (Table 1); default: --samples.
    #[arg(long)]
    pub optima_samples: Option<usize>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory for cdf.png, histograms.png, local_optima.png and summary.json.
    #[arg(long, default_value = "armangle-stats")]
    pub out_dir: std::path::PathBuf,
    /// Picture format: png or svg.
    #[arg(long, default_value = "png")]
    pub format: String,
    /// No progress line on stderr.
    #[arg(long)]
    pub no_progress: bool,
    /// Print the JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct PlacementArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_lwr4plus")]
    pub robot: String,
    /// CSV or JSON file of task poses (7 or 6 numbers each) for eq. 66.
    #[arg(long)]
    pub poses: Option<std::path::PathBuf>,
    /// Box workspace Δx,Δy,Δz in m for eq. 68 (V = [−Δx/2, Δx/2] × [−Δy/2, Δy/2] × [0, Δz]).
    #[arg(long, allow_hyphen_values = true)]
    pub r#box: Option<String>,
    /// Grid points per box axis (the integral of eq. 68 as a mean).
    #[arg(long, default_value = "4,4,3")]
    pub box_grid: String,
    /// Local runs for the best overall configuration (eq. 64; the paper uses 1000).
    #[arg(long, default_value_t = 1000)]
    pub starts: usize,
    /// Random candidates batch-evaluated before the local searches.
    #[arg(long, default_value_t = 200_000)]
    pub candidates: usize,
    /// Local searches started from the best candidates (eqs. 66, 68).
    #[arg(long, default_value_t = 16)]
    pub local_starts: usize,
    /// Branch for the joint-limit checks, as the signs of q2, q4, q6: +-+ (the standard one), +++, ++-, +--, -++, -+-,
    /// --+ or ---. Labels starting with '-' are taken as they are: `--branch --+` and
    /// `--branch=--+` both work.
    #[arg(long, default_value = "+-+", allow_hyphen_values = true)]
    pub branch: String,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub margin_deg: f64,
    /// Ignore joint limits in eqs. 66 and 68 (eq. 64 always ignores them).
    #[arg(long)]
    pub no_limits: bool,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output picture (.png or .svg).
    #[arg(long, default_value = "placement.png")]
    pub out: std::path::PathBuf,
    /// No progress line on stderr.
    #[arg(long)]
    pub no_progress: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[cfg(feature = "ros")]
#[derive(Args)]
pub struct DemoArgs {
    /// Arguments passed through to the demo publisher (e.g. --ros-args ...).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

/// The pose options shared by `profile` and `plot profile`.
#[derive(Args)]
pub struct PoseArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_iiwa14_r820")]
    pub robot: String,
    /// TCP pose in the base frame: x,y,z in m, then the quaternion qx,qy,qz,qw.
    #[arg(long, allow_hyphen_values = true, conflicts_with_all = ["p", "p_red", "joints"])]
    pub pose: Option<String>,
    /// Full parameter vector p (eq. 20): r_ref in m, then γ_ref, β_ref, γ_EE, β_EE, ψ_EE in rad.
    #[arg(long, allow_hyphen_values = true, conflicts_with_all = ["p_red", "joints"])]
    pub p: Option<String>,
    /// Reduced vector p_red (eq. 22): r_ref in m, then β_ref, γ_EE, β_EE in rad; γ_ref = ψ_EE = 0.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "joints")]
    pub p_red: Option<String>,
    /// Joint vector A1..A7 in degrees: profile the pose it reaches, on its branch.
    #[arg(long, allow_hyphen_values = true)]
    pub joints: Option<String>,
    /// Branch as the signs of q2, q4, q6: +-+ (the standard one), +++, ++-, +--, -++, -+-,
    /// --+ or ---. Labels starting with '-' are taken as they are: `--branch --+` and
    /// `--branch=--+` both work.
    #[arg(long, default_value = "+-+", allow_hyphen_values = true)]
    pub branch: String,
}

#[derive(Args)]
pub struct ProfileArgs {
    #[command(flatten)]
    pub pose: PoseArgs,
    /// Grid step in degrees (360 / step = 4..1440 steps).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub step_deg: f64,
    /// Safety margin subtracted from every joint limit, in degrees: ≥ 0 and below the
    /// smallest limit, so that every joint keeps a range.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub margin_deg: f64,
    /// Ignore joint position limits (the paper's Table 1 / Figure 10 setting).
    #[arg(long)]
    pub no_limits: bool,
    /// Print μ every this many degrees in the table (all samples go to --csv/--json).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
    pub table_every_deg: f64,
    /// Machine-readable JSON.
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// CSV of the profile: lambda_deg,mu,admissible.
    #[arg(long)]
    pub csv: bool,
}

/// The path options shared by `plot path` and `plan`: the robot, the
/// branch, the poses and the samples along s.
#[derive(Args)]
pub struct PathSpecArgs {
    /// Robot preset name or path to a robot YAML file.
    #[arg(long, default_value = "kuka_iiwa14_r820")]
    pub robot: String,
    /// Start pose: x,y,z,qx,qy,qz,qw (TCP in the base frame) or p (6 numbers, eq. 20).
    #[arg(
        long,
        allow_hyphen_values = true,
        requires = "end",
        conflicts_with = "poses"
    )]
    pub start: Option<String>,
    /// End pose, same forms as --start.
    #[arg(long, allow_hyphen_values = true, requires = "start")]
    pub end: Option<String>,
    /// CSV or JSON file of ≥ 2 poses (one per line / entry, 7 or 6 numbers), passed in order.
    #[arg(long)]
    pub poses: Option<std::path::PathBuf>,
    /// Branch as the signs of q2, q4, q6: +-+ (the standard one), +++, ++-, +--, -++, -+-,
    /// --+ or ---. Labels starting with '-' are taken as they are: `--branch --+` and
    /// `--branch=--+` both work.
    #[arg(long, default_value = "+-+", allow_hyphen_values = true)]
    pub branch: String,
    /// Samples along s.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
}
