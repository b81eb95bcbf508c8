//! The doorbell from the real-time thread to the I/O thread: a counter
//! and a `FUTEX_WAKE` that never blocks.

use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};

/// A wake-up call from the real-time thread to one waiting thread, so the
/// I/O thread publishes each cycle's command as soon as it is pushed
/// instead of at a fixed phase after the deadline.
///
/// [`Doorbell::ring`] never blocks: a counter increment and, only while the
/// other side sleeps, one `FUTEX_WAKE` (a non-blocking system call; the
/// kernel holds its futex-bucket spinlock for the wake-up itself). A ring
/// is never lost: [`Doorbell::wait`] sleeps only while the counter still
/// has the value the caller saw before it last looked for work.
#[derive(Debug, Default)]
pub struct Doorbell {
    seq: AtomicU32,
    sleeping: AtomicBool,
}

impl Doorbell {
    /// A doorbell nobody has rung.
    pub fn new() -> Self {
        Self::default()
    }

    /// The ring count, to pass to [`Doorbell::wait`] *before* looking for
    /// work (so a ring in between ends the wait at once).
    #[inline]
    pub fn seen(&self) -> u32 {
        self.seq.load(Ordering::SeqCst)
    }

    /// Wakes the waiter, if any. Wait-free, no alloc, never blocks.
    #[inline]
    pub fn ring(&self) {
        self.seq.fetch_add(1, Ordering::SeqCst);
        if self.sleeping.load(Ordering::SeqCst) {
            futex_wake(&self.seq);
        }
    }

    /// Sleeps until a ring after `seen` or the absolute CLOCK_MONOTONIC
    /// time `deadline_ns`, whichever is first (spurious returns possible:
    /// callers re-check their work). Not for the real-time thread.
    pub fn wait(&self, seen: u32, deadline_ns: i64) {
        self.sleeping.store(true, Ordering::SeqCst);
        if self.seq.load(Ordering::SeqCst) == seen {
            futex_wait_until(&self.seq, seen, deadline_ns);
        }
        self.sleeping.store(false, Ordering::SeqCst);
    }
}

#[cfg(target_os = "linux")]
fn futex_wake(a: &AtomicU32) {
    // SAFETY: a valid, aligned u32 for the call; FUTEX_WAKE only reads it.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            a.as_ptr(),
            libc::FUTEX_WAKE | libc::FUTEX_PRIVATE_FLAG,
            1i32,
        );
    }
}

#[cfg(target_os = "linux")]
fn futex_wait_until(a: &AtomicU32, seen: u32, deadline_ns: i64) {
    let ts = super::clock::timespec_from_ns(deadline_ns);
    // FUTEX_WAIT_BITSET takes an absolute CLOCK_MONOTONIC timeout; it
    // returns at once (EAGAIN) if the value is no longer `seen`, and on a
    // signal (EINTR) or the timeout: the caller's loop re-checks.
    // SAFETY: a valid u32 and timespec for the duration of the call.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            a.as_ptr(),
            libc::FUTEX_WAIT_BITSET | libc::FUTEX_PRIVATE_FLAG,
            seen,
            &ts as *const libc::timespec,
            core::ptr::null::<u32>(),
            libc::FUTEX_BITSET_MATCH_ANY,
        );
    }
}

#[cfg(not(target_os = "linux"))]
fn futex_wake(_: &AtomicU32) {}

#[cfg(not(target_os = "linux"))]
fn futex_wait_until(_: &AtomicU32, _: u32, deadline_ns: i64) {
    // no futex: poll at 100 µs
    let now = super::clock::now_ns();
    super::clock::sleep_until_ns(deadline_ns.min(now + 100_000));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::clock::now_ns;

    #[test]
    fn doorbell_wakes_a_waiter_and_never_loses_a_ring() {
        use std::sync::Arc;
        let bell = Arc::new(Doorbell::new());
        // a ring between `seen` and `wait` ends the wait at once
        let seen = bell.seen();
        bell.ring();
        let t0 = now_ns();
        bell.wait(seen, t0 + 2_000_000_000);
        assert!(now_ns() - t0 < 1_000_000_000);
        // no ring: the wait ends at its deadline, not before
        let seen = bell.seen();
        let t0 = now_ns();
        bell.wait(seen, t0 + 20_000_000);
        assert!(now_ns() - t0 >= 19_000_000);
        // a ring from another thread wakes a sleeping waiter
        let (b2, got) = (Arc::clone(&bell), Arc::new(AtomicU32::new(0)));
        let g2 = Arc::clone(&got);
        let waiter = std::thread::spawn(move || {
            for _ in 0..100 {
                let seen = b2.seen();
                if g2.load(Ordering::SeqCst) == 100 {
                    break;
                }
                b2.wait(seen, now_ns() + 5_000_000_000);
            }
        });
        let t0 = now_ns();
        for _ in 0..100 {
            std::thread::sleep(std::time::Duration::from_micros(200));
            got.fetch_add(1, Ordering::SeqCst);
            bell.ring();
        }
        waiter.join().unwrap();
        // 100 rings in ~20 ms + wake-ups, nowhere near one 5 s timeout
        assert!(now_ns() - t0 < 4_000_000_000);
    }
}
