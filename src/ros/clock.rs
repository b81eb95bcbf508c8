//! The ROS clock of this process: the wall clock, or with `use_sim_time` the
//! latest `rosgraph_msgs/Clock` received on `/clock` (zero until one
//! arrives, as rclcpp's). It stamps every header the process publishes and
//! judges the age of target stamps; the control loop keeps its own
//! monotonic clock either way.

use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

/// Whether [`now_ns`] reads the simulated time.
static SIMULATED: AtomicBool = AtomicBool::new(false);
/// The latest simulated time \[ns since the epoch\].
static SIM_NOW_NS: AtomicI64 = AtomicI64::new(0);

/// Switches the process to simulated time (set once at start-up).
pub fn use_sim_time(on: bool) {
    SIMULATED.store(on, Ordering::Release);
}

/// True when the process runs on simulated time.
pub fn is_simulated() -> bool {
    SIMULATED.load(Ordering::Acquire)
}

/// Records a `/clock` sample \[ns since the epoch\].
pub fn set_sim_now_ns(ns: i64) {
    SIM_NOW_NS.store(ns, Ordering::Release);
}

/// ROS time now \[ns since the epoch\]: the wall clock, or the latest
/// `/clock` sample with `use_sim_time`.
pub fn now_ns() -> i64 {
    if is_simulated() {
        SIM_NOW_NS.load(Ordering::Acquire)
    } else {
        wall_now_ns()
    }
}

/// Wall-clock time \[ns since the epoch\].
pub fn wall_now_ns() -> i64 {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)
}

/// Follows `/clock`: records each sample's time until the subscription ends.
pub async fn follow(sub: ros2_client::Subscription<super::messages::Clock>) {
    use futures::StreamExt;
    let stream = sub.async_stream();
    futures::pin_mut!(stream);
    while let Some(r) = stream.next().await {
        if let Ok((m, _)) = r {
            set_sim_now_ns(super::convert::time_to_ns(&m.clock));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_time_replaces_the_wall_clock_only_when_on() {
        let wall = now_ns();
        assert!(wall > 1_600_000_000_000_000_000, "wall clock {wall}");
        set_sim_now_ns(42);
        assert!(now_ns() >= wall, "sim time must not be read while off");
        use_sim_time(true);
        assert_eq!(now_ns(), 42);
        use_sim_time(false);
        assert!(now_ns() >= wall);
    }
}
