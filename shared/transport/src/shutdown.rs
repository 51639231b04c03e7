//! Termination requests. iceoryx2's signal handling is disabled on every node (its handler would
//! swallow SIGINT/SIGTERM for the rest of the process); ours only records the signal and wakes
//! the channels' futex waits, and the loops check `requested()` each time their wait returns. A
//! futex wait returns on a request whenever it landed (before the sleep too, and on any thread:
//! futex_event.rs); `clock_nanosleep` and `ppoll` return on the signal itself (the handler is
//! installed without SA_RESTART), and their callers bound them.

/// Installs the handler for SIGINT and SIGTERM.
pub fn install() {
    super::sys::catch_termination();
}

/// The signal that asked us to stop, if any.
pub fn requested() -> Option<i32> {
    super::sys::termination_requested()
}
