//! Keeps this process's nodes visible in the ROS graph.
//!
//! ros2-client announces its nodes on `ros_discovery_info` (transient
//! local, keep last 1) only when an endpoint is created, all within the
//! first moments of start-up. With several participants starting at once,
//! a reader that matches during that burst sometimes never gets the last
//! announcement (rclpy then lists the DDS endpoints but not the node, for
//! good). Announcing the same content again, from a writer of our own, a few
//! times after start-up and then every 30 s, lets every reader catch up.

use ros2_client::builtin_topics::ros_discovery;
use ros2_client::dds::rustdds::TopicKind;
use ros2_client::entities_info::ParticipantEntitiesInfo;
use ros2_client::Context;
use std::time::Duration;

/// Delays of the re-announcements after start-up \[s\]; then every
/// [`PERIOD_S`].
const AFTER_START_S: [f64; 6] = [0.5, 1.0, 2.0, 4.0, 8.0, 16.0];
/// Period of the re-announcements after the first ones \[s\].
const PERIOD_S: f64 = 30.0;

/// Re-announces `ctx`'s nodes until the task is dropped. Logs and returns
/// if the writer cannot be created (the nodes then rely on ros2-client's
/// own announcements).
pub async fn reannounce(ctx: Context) {
    let dp = ctx.domain_participant();
    let created = dp
        .create_topic(
            ros_discovery::TOPIC_NAME.to_string(),
            ros_discovery::TYPE_NAME.to_string(),
            &ros_discovery::QOS_PUB,
            TopicKind::NoKey,
        )
        .and_then(|topic| {
            dp.create_publisher(&ros_discovery::QOS_PUB)?
                .create_datawriter_no_key_cdr::<ParticipantEntitiesInfo>(&topic, None)
        });
    let writer = match created {
        Ok(w) => w,
        Err(e) => {
            log::warn!("no graph re-announcements: {e:?}");
            return;
        }
    };
    let delays = AFTER_START_S
        .iter()
        .scan(0.0, |prev, &t| {
            let d = t - *prev;
            *prev = t;
            Some(d)
        })
        .chain(std::iter::repeat(PERIOD_S));
    for d in delays {
        tokio::time::sleep(Duration::from_secs_f64(d)).await;
        if let Err(e) = writer.write(ctx.participant_entities_info(), None) {
            log::debug!("graph re-announcement failed: {e:?}");
        }
    }
}
