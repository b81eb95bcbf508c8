//! The robot from the `robot_description` topic (`std_msgs/String`, the
//! URDF as `robot_state_publisher` serves it): with
//! `robot:=robot_description[#base=LINK,tip=LINK]` the node waits for the
//! first description before anything else starts, and loads it with the URDF
//! loader ([`crate::config::urdf`]). Later descriptions are not applied: the
//! model is immutable while the node runs.

use super::args::NodeIdentity;
use super::messages::StringMessage;
use super::{context_from_env, subscription, RosError};
use crate::config::node::{NodeParams, NodeSettings};
use crate::config::topics::TopicConfig;
use crate::config::urdf::{description_source, robot_from_description, ChainSelection};
use futures::StreamExt;
use std::time::Duration;

/// How often the wait for the description is logged \[s\].
const WAIT_LOG_PERIOD_S: u64 = 10;

/// The node's settings: [`NodeParams::validate`] for a preset or URDF file;
/// for the `robot_description` source, the description received on `topic`
/// first. `Ok(None)` if SIGINT or SIGTERM came while waiting.
pub fn node_settings(
    p: &NodeParams,
    id: &NodeIdentity,
    topic: &TopicConfig,
) -> Result<Option<NodeSettings>, Box<dyn std::error::Error>> {
    let Some(sel) = description_source(&p.robot) else {
        return Ok(Some(p.validate()?));
    };
    let sel = sel?;
    // parameter errors first: no point in waiting for a robot then
    p.check()?;
    let Some(text) = wait_for_description(id, topic, &sel)? else {
        return Ok(None);
    };
    let robot = robot_from_description(&text, &sel)?;
    log::info!(
        "robot_description: robot {} ({} bytes of URDF), joints {:?}",
        robot.name,
        text.len(),
        robot.joint_names
    );
    Ok(Some(p.validate_with_robot(robot)?))
}

/// Waits for the first `std_msgs/String` on `topic` (resolved and remapped
/// for `id`); `None` on SIGINT or SIGTERM.
pub fn wait_for_description(
    id: &NodeIdentity,
    topic: &TopicConfig,
    sel: &ChainSelection,
) -> Result<Option<String>, RosError> {
    let (ctx, _) = context_from_env()?;
    let mut node = super::tool_node(&ctx, id)?;
    let (sub, resolved) = subscription::<StringMessage>(&mut node, id, topic)?;
    log::info!(
        "waiting for the robot's URDF on {resolved} (chain base {}, tip {})",
        sel.base.as_deref().unwrap_or("<root link>"),
        sel.tip.as_deref().unwrap_or("<end of the arm>")
    );
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| RosError::create("tokio runtime", e))?;
    let text = rt.block_on(async {
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        let signal = super::wait_for_signal();
        futures::pin_mut!(signal);
        let period = Duration::from_secs(WAIT_LOG_PERIOD_S);
        let mut tick = tokio::time::interval_at(tokio::time::Instant::now() + period, period);
        loop {
            tokio::select! {
                m = stream.next() => match m {
                    Some(Ok((msg, _))) => return Some(msg.data),
                    Some(Err(e)) => log::warn!("{resolved}: read error {e:?}"),
                    None => return None,
                },
                _ = &mut signal => return None,
                _ = tick.tick() => log::info!("still waiting for the robot's URDF on {resolved}"),
            }
        }
    });
    Ok(text)
}
