//! Termination requests. iceoryx2's signal handling is disabled on every node (its handler would
//! swallow SIGINT/SIGTERM for the rest of the process); ours only records the signal, and the
//! loops check `requested()` each time their wait returns (the handler is installed without
//! SA_RESTART, so `clock_nanosleep`, `ppoll` and the futex wait return on it).

/// Installs the handler for SIGINT and SIGTERM.
pub fn install() {
    super::sys::catch_termination();
}

/// The signal that asked us to stop, if any.
pub fn requested() -> Option<i32> {
    super::sys::termination_requested()
}
