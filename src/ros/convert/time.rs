//! The header stamps and durations.

use super::*;

/// ROS time now ([`super::clock`]: wall or simulated) as a
/// `builtin_interfaces/Time` (header stamps).
pub fn stamp_now() -> Time {
    time_from_ns(crate::ros::clock::now_ns())
}

/// Nanoseconds since the epoch → `builtin_interfaces/Time` (clamped to its
/// range; negatives give zero).
pub fn time_from_ns(ns: i64) -> Time {
    let ns = ns.max(0);
    Time {
        sec: (ns / 1_000_000_000).min(i32::MAX as i64) as i32,
        nanosec: (ns % 1_000_000_000) as u32,
    }
}

/// `builtin_interfaces/Time` → nanoseconds since the epoch.
pub fn time_to_ns(t: &Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

/// Refuses a target whose non-zero `stamp` is older than `timeout_s` by the
/// ROS time `now_ns`: a replayed or delayed target must not count as fresh.
/// A zero stamp means "now"; a stamp ahead of the clock is accepted.
pub fn check_target_stamp(
    stamp: &Time,
    now_ns: i64,
    timeout_s: f64,
) -> Result<(), TargetRejection> {
    if stamp.sec == 0 && stamp.nanosec == 0 {
        return Ok(());
    }
    let age_s = (now_ns - time_to_ns(stamp)) as f64 * 1e-9;
    if age_s > timeout_s {
        return Err(TargetRejection::Stale { age_s, timeout_s });
    }
    Ok(())
}

/// A `builtin_interfaces/Duration` of `s` \[s\] (≥ 0; negatives clamp to 0).
pub fn duration_from_secs(s: f64) -> Duration {
    let s = s.max(0.0);
    let sec = s.floor();
    Duration {
        sec: sec.min(i32::MAX as f64) as i32,
        nanosec: (((s - sec) * 1e9).round() as u32).min(999_999_999),
    }
}

/// A header stamped now in `frame_id`.
pub fn header_now(frame_id: &str) -> Header {
    Header {
        stamp: stamp_now(),
        frame_id: frame_id.to_string(),
    }
}
