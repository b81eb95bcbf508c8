//! The ROS 2 subcommands of `armangle` (`demo-targets`, `tf-static`,
//! `tf-moving`): each parses its own arguments (with `--ros-args`); help
//! goes to stdout.

/// Runs `armangle demo-targets` with its own arguments.
pub fn demo_targets(rest: Vec<String>) -> Result<(), String> {
    let wants_help = rest
        .iter()
        .take_while(|a| *a != "--ros-args")
        .any(|a| a == "-h" || a == "--help");
    match super::demo_targets::run(rest) {
        // clap's help text comes back as a usage "error"
        Err(super::demo_targets::DemoError::Usage(text)) if wants_help => {
            println!("{text}");
            Ok(())
        }
        r => r.map_err(|e| e.to_string()),
    }
}

/// Runs `armangle tf-static` (or `tf-moving`) with its own arguments.
pub fn tf_publisher(rest: Vec<String>, moving: bool) -> Result<(), String> {
    use crate::ros::tf_publisher::{run_moving, run_static, TfPublisherError};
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
