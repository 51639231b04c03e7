//! Time for the 1 kHz path: CLOCK_MONOTONIC, absolute-deadline sleeps, and nanosecond-bounded
//! waits on descriptors (for the socket-event service type `Ipc`, whose listener has one; the
//! runtime's futex events have none). The calls themselves live in `sys`.

pub use super::sys::{Readiness, monotonic_ns, sleep_until, tighten_timer_slack, wait_readable};
