//! Time for the 1 kHz path: CLOCK_MONOTONIC, absolute-deadline sleeps and nanosecond-bounded
//! waits on file descriptors. iceoryx2's own timeouts round up to milliseconds here, so deadline
//! waits go through `ppoll` on the listener's descriptor instead.

/// CLOCK_MONOTONIC, ns.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn timespec(ns: u64) -> libc::timespec {
    libc::timespec {
        tv_sec: (ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (ns % 1_000_000_000) as libc::c_long,
    }
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (TIMER_ABSTIME, so lateness never
/// accumulates). Returns early, without error, when a signal arrives.
pub fn sleep_until(deadline_ns: u64) {
    let ts = timespec(deadline_ns);
    // SAFETY: a valid timespec; the remainder pointer may be null for TIMER_ABSTIME.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            core::ptr::null_mut(),
        )
    };
}

/// Asks the kernel for 1 ns timer slack: halves the median wake-up lateness here.
pub fn tighten_timer_slack() {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
}

/// What a bounded wait on descriptors ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readiness {
    /// Bit `i` set: descriptor `i` is readable.
    Ready(u64),
    /// The deadline passed.
    Timeout,
    /// A signal arrived.
    Interrupted,
}

/// Blocks until one of `fds` (at most 16) is readable or `timeout_ns` passes (`None`: forever).
/// Sleeps in the kernel; allocates nothing.
pub fn wait_readable(fds: &[i32], timeout_ns: Option<u64>) -> Readiness {
    let mut pfds = [libc::pollfd {
        fd: -1,
        events: 0,
        revents: 0,
    }; 16];
    let n = fds.len().min(16);
    for (p, &fd) in pfds.iter_mut().zip(&fds[..n]) {
        *p = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
    }
    let ts = timeout_ns.map(timespec);
    let tsp = ts
        .as_ref()
        .map_or(core::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: `pfds[..n]` is a valid array of pollfd; `tsp` is null or points to `ts`.
    let r = unsafe { libc::ppoll(pfds.as_mut_ptr(), n as libc::nfds_t, tsp, core::ptr::null()) };
    match r {
        r if r < 0 => Readiness::Interrupted,
        0 => Readiness::Timeout,
        _ => Readiness::Ready(pfds[..n].iter().enumerate().fold(0, |mask, (i, p)| {
            if p.revents & (libc::POLLIN | libc::POLLERR | libc::POLLHUP) != 0 {
                mask | 1 << i
            } else {
                mask
            }
        })),
    }
}
