//! `armangle`: the command-line tool for the closed-form null-space analysis.
//!
//! ```text
//! armangle profile --robot kuka_lwr4plus --p-red 0.6,0.7,1.4,0.7
//! armangle profile --pose 0.5,0.1,0.6,0,1,0,0 --json
//! ```

use armangle::cli::args::{
    PlacementArgs, PlanArgs, PlotCmd, ProfileArgs, RtLatencyArgs, StatsArgs,
};
use armangle::cli::{analysis, profile, rt_latency};
#[cfg(feature = "ros")]
use armangle::cli::{args::DemoArgs, ros_tools};
use clap::{Parser, Subcommand};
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
    /// Count joint states and commands once a second, as JSON lines (ROS 2).
    ///
    /// Example: armangle watch --seconds 10
    #[cfg(feature = "ros")]
    #[command(disable_help_flag = true)]
    Watch(DemoArgs),
    /// An SROS2 keystore and its enclaves, without the ROS 2 CLI.
    ///
    /// Example: armangle keystore create ks && armangle keystore enclave ks /armangle_node
    #[cfg(feature = "security")]
    #[command(subcommand)]
    Keystore(armangle::cli::keystore::KeystoreCmd),
}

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
        Cmd::Profile(a) => profile::profile(a),
        Cmd::Plot(PlotCmd::Profile(a)) => analysis::plot_profile(a),
        Cmd::Plot(PlotCmd::Path(a)) => analysis::plot_path(a),
        Cmd::Plan(a) => analysis::plan(a),
        Cmd::Stats(a) => analysis::stats(a),
        Cmd::Placement(a) => analysis::placement(a),
        Cmd::RtLatency(a) => rt_latency::rt_latency(a),
        #[cfg(feature = "ros")]
        Cmd::DemoTargets(d) => ros_tools::demo_targets(d.rest),
        #[cfg(feature = "ros")]
        Cmd::TfStatic(d) => ros_tools::tf_publisher(d.rest, false),
        #[cfg(feature = "ros")]
        Cmd::TfMoving(d) => ros_tools::tf_publisher(d.rest, true),
        #[cfg(feature = "ros")]
        Cmd::Watch(d) => armangle::cli::watch::run(d.rest),
        #[cfg(feature = "security")]
        Cmd::Keystore(k) => armangle::cli::keystore::keystore(k),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
