//! The node itself, with its parameter services, and its subscriptions and
//! publishers, on the names and QoS of `msg_config/topics.yaml` after
//! remapping.

use super::io::Outputs;
use crate::config::node::{CommandInterface, NodeParams};
use crate::config::topics::NodeTopics;
use crate::control::TuningParams;
use crate::ros::args::NodeIdentity;
use crate::ros::messages::{
    Clock, DiagnosticArray, Float64, Float64MultiArray, JointState, JointTrajectory, MarkerArray,
    Path, PoseStamped, TFMessage,
};
use crate::ros::params::{self, ParameterServices, SharedParams};
use crate::ros::{self as ros, RosError};
use log::info;
use ros2_client::{Context, Node, NodeName, Subscription};
use std::sync::{Arc, Mutex};

/// The node `id` with `/rosout` and its parameter services on `shared`;
/// every accepted parameter change writes the new tuning to `tuning` (the
/// control thread's input).
pub fn create_node(
    ctx: &Context,
    id: &NodeIdentity,
    shared: SharedParams<NodeParams>,
    tuning: triple_buffer::Input<TuningParams>,
) -> Result<(Node, ParameterServices<NodeParams>), RosError> {
    let tuning_in = Mutex::new(tuning);
    let on_change = Box::new(move |np: &NodeParams| {
        let tp: TuningParams = np.tuning();
        if let Ok(mut t) = tuning_in.lock() {
            t.write(tp);
        }
        info!("tuning updated: {tp:?}");
    });
    let opts = params::node_options(Arc::clone(&shared), on_change);
    let mut node = ctx
        .new_node(
            NodeName::new(&id.namespace, &id.name).map_err(|e| RosError::create("node name", e))?,
            opts,
        )
        .map_err(|e| RosError::create("node", e))?;
    ros::attach_rosout(&node);
    let param_services = ParameterServices::new(&mut node, shared)?;
    Ok((node, param_services))
}

/// Everything the node subscribes to, and the I/O thread's publishers.
pub struct Endpoints {
    /// Target poses.
    pub target: Subscription<PoseStamped>,
    /// The path the targets will run along.
    pub target_path: Subscription<Path>,
    /// Measured joints.
    pub joints: Subscription<JointState>,
    /// `/tf`.
    pub tf: Subscription<TFMessage>,
    /// `/tf_static`.
    pub tf_static: Subscription<TFMessage>,
    /// `/clock`, with `use_sim_time` only.
    pub clock: Option<Subscription<Clock>>,
    /// The publishers.
    pub outputs: Outputs,
}

/// Creates the node's endpoints (commands on the topic of
/// `command_interface`), sets the stamps' clock to `/clock` when
/// `use_sim_time`, and logs the resolved names.
pub fn create(
    node: &mut Node,
    id: &NodeIdentity,
    t: &NodeTopics,
    command_interface: CommandInterface,
    use_sim_time: bool,
) -> Result<Endpoints, RosError> {
    let (target, n_target) = ros::subscription::<PoseStamped>(node, id, &t.target_pose)?;
    let (target_path, n_path) = ros::subscription::<Path>(node, id, &t.target_path)?;
    let (joints, n_joints) = ros::subscription::<JointState>(node, id, &t.joint_states)?;
    let (tf, n_tf) = ros::subscription::<TFMessage>(node, id, &t.tf)?;
    let (tf_static, n_tf_static) = ros::subscription::<TFMessage>(node, id, &t.tf_static)?;
    let (commands_array, commands_traj, n_cmd) = match command_interface {
        CommandInterface::Float64MultiArray => {
            let (p, n) =
                ros::publisher::<Float64MultiArray>(node, id, &t.commands_float64_multi_array)?;
            (Some(p), None, n)
        }
        CommandInterface::JointTrajectory => {
            let (p, n) = ros::publisher::<JointTrajectory>(node, id, &t.commands_joint_trajectory)?;
            (None, Some(p), n)
        }
    };
    let (diagnostics, n_diag) = ros::publisher::<DiagnosticArray>(node, id, &t.diagnostics)?;
    let (arm_angle, n_arm) = ros::publisher::<Float64>(node, id, &t.arm_angle)?;
    let (manipulability, n_mu) = ros::publisher::<Float64>(node, id, &t.manipulability)?;
    let (tracking_error, n_track) =
        ros::publisher::<Float64MultiArray>(node, id, &t.tracking_error)?;
    let (profile, n_prof) = ros::publisher::<Float64MultiArray>(node, id, &t.null_space_profile)?;
    let (markers, n_markers) = ros::publisher::<MarkerArray>(node, id, &t.markers)?;
    ros::clock::use_sim_time(use_sim_time);
    let clock = if use_sim_time {
        let (s, n) = ros::subscription::<Clock>(node, id, &t.clock)?;
        info!("use_sim_time: stamps from {n}");
        Some(s)
    } else {
        None
    };
    info!(
        "sub {n_target}, {n_path}, {n_joints}, {n_tf}, {n_tf_static}; pub {n_cmd}, {n_diag}, {n_arm}, {n_mu}, {n_track}, {n_prof}, {n_markers}"
    );
    Ok(Endpoints {
        target,
        target_path,
        joints,
        tf,
        tf_static,
        clock,
        outputs: Outputs {
            commands_array,
            commands_traj,
            diagnostics,
            arm_angle,
            manipulability,
            tracking_error,
            profile,
            markers,
        },
    })
}
