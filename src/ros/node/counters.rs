//! Counters written by the subscription tasks and read for diagnostics.

use std::sync::atomic::{AtomicU64, Ordering};

/// Counters written by the subscription tasks and read for diagnostics.
/// Relaxed atomics: each is a statistic on its own.
#[derive(Debug, Default)]
pub struct Counters {
    /// Targets accepted and handed to the control thread.
    pub targets_received: AtomicU64,
    /// Targets refused for their frame (or no transform to the base frame).
    pub rejected_frame: AtomicU64,
    /// Targets refused for a non-unit quaternion.
    pub rejected_quaternion: AtomicU64,
    /// Targets refused for a NaN or infinite value.
    pub rejected_nonfinite: AtomicU64,
    /// Targets refused as stale.
    pub rejected_stale: AtomicU64,
    /// Paths accepted on `~/target_path`.
    pub paths_received: AtomicU64,
    /// Paths refused (frame, stamps, values, length).
    pub rejected_path: AtomicU64,
    /// Joint states accepted.
    pub joint_states_received: AtomicU64,
    /// Joint states refused.
    pub rejected_joint_state: AtomicU64,
    /// Transforms stored from `/tf` and `/tf_static`.
    pub tf_transforms_received: AtomicU64,
    /// Transforms refused from `/tf` and `/tf_static`.
    pub tf_transforms_rejected: AtomicU64,
}

/// The counter's value.
pub fn get(a: &AtomicU64) -> u64 {
    a.load(Ordering::Relaxed)
}

/// Increments the counter and returns its new value.
pub fn bump(a: &AtomicU64) -> u64 {
    a.fetch_add(1, Ordering::Relaxed) + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bump_returns_the_new_value() {
        let c = Counters::default();
        assert_eq!(bump(&c.rejected_stale), 1);
        assert_eq!(bump(&c.rejected_stale), 2);
        assert_eq!(get(&c.rejected_stale), 2);
        assert_eq!(get(&c.targets_received), 0);
    }
}
