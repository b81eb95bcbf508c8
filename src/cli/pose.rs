//! Parsing and checking the options shared by the subcommands: number
//! lists, branches, margins, grid steps and the pose options.

use super::args::PoseArgs;
use crate::analysis::poses::PoseSpec;
use crate::config::load_robot_preset;
use crate::kinematics::reference::chain;
use crate::kinematics::sweep::PeakKind;
use crate::kinematics::{Branch, Joints, RobotModel, SweepGrid, TaskParams};

/// `N` finite comma-separated numbers of option `--what`.
pub fn parse_list<const N: usize>(what: &str, s: &str) -> Result<[f64; N], String> {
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

/// A branch label (`+-+`) of `--branch`.
pub fn parse_branch(s: &str) -> Result<Branch, String> {
    Branch::ALL
        .into_iter()
        .find(|b| b.label() == s)
        .ok_or_else(|| format!("--branch must be three signs of q2,q4,q6 like +-+, got '{s}'"))
}

/// `--margin-deg` in radians: finite, ≥ 0 (a negative margin would widen
/// the limits beyond the robot's) and below the smallest position limit, so
/// that every joint keeps a non-empty range.
pub fn check_margin(margin_deg: f64, robot: &RobotModel) -> Result<f64, String> {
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
pub fn check_step(step_deg: f64) -> Result<(), String> {
    if (0.25..=90.0).contains(&step_deg) && SweepGrid::new(step_deg.to_radians()).is_ok() {
        Ok(())
    } else {
        Err(format!(
            "--step-deg {step_deg} must be in [0.25, 90] (360° in 4..1440 steps)"
        ))
    }
}

/// A peak's kind as the text output names it.
pub fn kind(k: PeakKind) -> &'static str {
    match k {
        PeakKind::Interior => "interior",
        PeakKind::AtLowerEnd => "at lower limit",
        PeakKind::AtUpperEnd => "at upper limit",
    }
}

/// `A3-`, `A5+` (as in the plots), or `-` for no bound.
pub fn bound_text(b: Option<crate::kinematics::JointBound>) -> String {
    b.map_or_else(|| "-".into(), |b| b.to_string())
}

/// The robot (limits dropped with `no_limits`), the pose and the branch the
/// pose options select (`--joints` sets the branch of the joints).
pub fn resolve_pose(
    a: &PoseArgs,
    no_limits: bool,
) -> Result<(RobotModel, TaskParams, Branch), String> {
    let mut robot: RobotModel = load_robot_preset(&a.robot).map_err(|e| e.to_string())?;
    if no_limits {
        robot = robot.without_position_limits();
    }
    let mut branch = parse_branch(&a.branch)?;
    let p = if let Some(s) = &a.pose {
        PoseSpec::Pose(parse_list::<7>("pose", s)?)
            .to_params(&robot)
            .map_err(|e| format!("--pose {e}"))?
    } else if let Some(s) = &a.p {
        PoseSpec::Params(parse_list::<6>("p", s)?).to_params(&robot)?
    } else if let Some(s) = &a.p_red {
        TaskParams::from_reduced(parse_list::<4>("p-red", s)?)
    } else if let Some(s) = &a.joints {
        let q = Joints::from(parse_list::<7>("joints", s)?.map(f64::to_radians));
        branch = Branch::of_joints(&q);
        let t = chain(&robot, &q).t_base_tcp;
        crate::kinematics::project(&robot, &t, 0.0).map_err(|e| e.to_string())?
    } else {
        return Err("give a pose: --pose, --p, --p-red or --joints (see --help)".into());
    };
    Ok((robot, p, branch))
}
