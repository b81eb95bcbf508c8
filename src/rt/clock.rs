//! The clocks of the real-time layer and absolute sleeps: `CLOCK_MONOTONIC`
//! (every `*_ns` stamp of the controller's inputs), the thread's CPU clock,
//! and `clock_nanosleep(TIMER_ABSTIME)` to absolute deadlines, optionally
//! finished by a busy-wait.

/// Monotonic time \[ns\] (`CLOCK_MONOTONIC`), the clock of every `*_ns` stamp
/// in [`crate::control::TargetSample`], [`crate::control::JointSample`] and
/// [`crate::control::CycleInput`]. No alloc, no locks.
#[allow(clippy::unnecessary_cast)] // time_t / c_long are not i64 everywhere
pub fn now_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    (ts.tv_sec as i64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as i64)
}

/// CPU time \[ns\] the calling thread has consumed
/// (`CLOCK_THREAD_CPUTIME_ID`). No alloc, no locks.
#[allow(clippy::unnecessary_cast)] // time_t / c_long are not i64 everywhere
pub fn thread_cpu_ns() -> i64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid, writable timespec; the thread CPU clock exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts);
    }
    (ts.tv_sec as i64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as i64)
}

/// `t_ns` [ns] as a `timespec` (seconds and nanoseconds, the latter in
/// 0..1e9 also for negative times). Pure.
pub(crate) fn timespec_from_ns(t_ns: i64) -> libc::timespec {
    libc::timespec {
        tv_sec: t_ns.div_euclid(1_000_000_000) as libc::time_t,
        tv_nsec: t_ns.rem_euclid(1_000_000_000) as libc::c_long,
    }
}

/// Sleeps until the absolute monotonic time `deadline_ns` (retrying on
/// signals). No alloc.
pub fn sleep_until_ns(deadline_ns: i64) {
    let ts = timespec_from_ns(deadline_ns);
    loop {
        // SAFETY: ts is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                core::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Sleeps until `spin_ns` before `deadline_ns`, then busy-waits to it;
/// returns the time \[ns\] it went on (never before the deadline). With
/// `spin_ns` 0 it only sleeps. No alloc.
pub fn wait_for_deadline(deadline_ns: i64, spin_ns: i64) -> i64 {
    if spin_ns <= 0 {
        sleep_until_ns(deadline_ns);
        return now_ns();
    }
    sleep_until_ns(deadline_ns.saturating_sub(spin_ns));
    spin_until_ns(deadline_ns)
}

/// Busy-waits until `deadline_ns` and returns the time \[ns\] it went on
/// (at or after the deadline; at once if already past). No alloc.
pub(crate) fn spin_until_ns(deadline_ns: i64) -> i64 {
    loop {
        let t = now_ns();
        if t >= deadline_ns {
            return t;
        }
        core::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_is_monotonic_and_sleep_absolute() {
        let a = now_ns();
        sleep_until_ns(a + 2_000_000);
        let b = now_ns();
        assert!(b >= a + 2_000_000);
    }
}
