//! Joint commands out (and back in, for the simulator).

use super::*;

/// Joint command → `std_msgs/Float64MultiArray`: 7 values in A1..A7 order
/// (what forward_command_controller reads; it ignores the layout), and one
/// layout dimension `{label: "cycle=<n>", size: 7, stride: 7}` naming the
/// control cycle it came from, so a receiver that misses messages (best-effort
/// transport) can still judge the velocity between the ones it got.
pub fn command_multi_array(q: &Joints, cycle: u64) -> Float64MultiArray {
    Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![MultiArrayDimension {
                label: format!("{CYCLE_LABEL_PREFIX}{cycle}"),
                size: 7,
                stride: 7,
            }],
            data_offset: 0,
        },
        data: q.iter().copied().collect(),
    }
}

/// Prefix of the command layout label that carries the control cycle.
pub const CYCLE_LABEL_PREFIX: &str = "cycle=";

/// The control cycle named by a command's layout (see
/// [`command_multi_array`]), if any.
pub fn command_cycle(msg: &Float64MultiArray) -> Option<u64> {
    msg.layout
        .dim
        .first()?
        .label
        .strip_prefix(CYCLE_LABEL_PREFIX)?
        .parse()
        .ok()
}

/// Joint command → `trajectory_msgs/JointTrajectory` with one point reached
/// `time_from_start_s` after now (header stamp zero = "start now").
pub fn command_trajectory(
    names: &[String; 7],
    q: &Joints,
    v: &Joints,
    time_from_start_s: f64,
) -> JointTrajectory {
    JointTrajectory {
        header: Header::default(),
        joint_names: names.to_vec(),
        points: vec![JointTrajectoryPoint {
            positions: q.iter().copied().collect(),
            velocities: v.iter().copied().collect(),
            accelerations: Vec::new(),
            effort: Vec::new(),
            time_from_start: duration_from_secs(time_from_start_s),
        }],
    }
}

/// Why a command (on the simulator side) was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CommandRejection {
    /// Not 7 values / no point / missing joint.
    #[error("command shape: {0}")]
    Shape(String),
    /// NaN or infinity.
    #[error("command contains NaN or infinity")]
    NonFinite,
}

/// `std_msgs/Float64MultiArray` → 7 joint positions (exactly 7 finite values,
/// after `layout.data_offset`).
pub fn joints_from_multi_array(msg: &Float64MultiArray) -> Result<[f64; 7], CommandRejection> {
    let d = msg
        .data
        .get(msg.layout.data_offset as usize..)
        .unwrap_or(&[]);
    let q: [f64; 7] = d
        .try_into()
        .map_err(|_| CommandRejection::Shape(format!("{} values, expected 7", d.len())))?;
    if !q.iter().all(|x| x.is_finite()) {
        return Err(CommandRejection::NonFinite);
    }
    Ok(q)
}

/// `trajectory_msgs/JointTrajectory` → the last point's positions, matched
/// by name to `names`.
pub fn joints_from_trajectory(
    msg: &JointTrajectory,
    names: &[String; 7],
) -> Result<[f64; 7], CommandRejection> {
    let pt = msg
        .points
        .last()
        .ok_or_else(|| CommandRejection::Shape("no points".into()))?;
    if pt.positions.len() != msg.joint_names.len() {
        return Err(CommandRejection::Shape(format!(
            "{} names but {} positions",
            msg.joint_names.len(),
            pt.positions.len()
        )));
    }
    let mut q = [0.0; 7];
    for (i, want) in names.iter().enumerate() {
        let k = msg
            .joint_names
            .iter()
            .position(|n| n == want)
            .ok_or_else(|| CommandRejection::Shape(format!("missing joint '{want}'")))?;
        q[i] = pt.positions[k];
    }
    if !q.iter().all(|x| x.is_finite()) {
        return Err(CommandRejection::NonFinite);
    }
    Ok(q)
}
