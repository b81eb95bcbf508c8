//! The OS layer of the real-time side: clocks and absolute sleeps
//! ([`clock`]), the thread and process set-up (`SCHED_FIFO`, `mlockall`,
//! CPU pinning, malloc; [`sched`]), the wait-free hand-offs between the ROS
//! side and the control loop ([`handoff`]) with the [`doorbell`] that wakes
//! the I/O thread, the loop's timing statistics ([`timing`]), the 1 kHz
//! real-time thread itself ([`thread`]) and the platform's wake-up latency
//! ([`latency`]). The pure controller it runs lives in [`crate::control`],
//! which knows nothing of this module.

pub mod clock;
pub mod doorbell;
pub mod handoff;
pub mod latency;
pub mod sched;
pub mod thread;
pub mod timing;
