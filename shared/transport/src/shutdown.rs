//! Termination requests. iceoryx2's signal handling is disabled on every node (its handler would
//! swallow SIGINT/SIGTERM for the rest of the process); ours only records the signal, and the
//! blocking waits of the 1 kHz path return on it (`ppoll`, `clock_nanosleep` are never restarted).

use std::sync::atomic::{AtomicI32, Ordering};

static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn record(signal: libc::c_int) {
    SIGNAL.store(signal, Ordering::SeqCst);
}

/// Installs the handler for SIGINT and SIGTERM (no SA_RESTART).
pub fn install() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction with a valid handler and an empty mask.
        unsafe {
            let mut sa: libc::sigaction = core::mem::zeroed();
            sa.sa_sigaction = record as *const () as libc::sighandler_t;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(signal, &sa, core::ptr::null_mut());
        }
    }
}

/// The signal that asked us to stop, if any.
pub fn requested() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

extern "C" fn child_ended(_: libc::c_int) {}

/// Makes a child's death interrupt the supervisor's blocking wait (SIGCHLD without SA_RESTART),
/// so that it is seen at once rather than at the next wake-up.
pub fn wake_on_child_exit() {
    // SAFETY: a zeroed sigaction with a valid no-op handler and an empty mask.
    unsafe {
        let mut sa: libc::sigaction = core::mem::zeroed();
        sa.sa_sigaction = child_ended as *const () as libc::sighandler_t;
        sa.sa_flags = libc::SA_NOCLDSTOP;
        libc::sigemptyset(&mut sa.sa_mask);
        libc::sigaction(libc::SIGCHLD, &sa, core::ptr::null_mut());
    }
}
