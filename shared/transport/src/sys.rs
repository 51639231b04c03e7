//! Every system call of the workspace, on `nix`: clocks and deadline sleeps, bounded waits on
//! descriptors, the termination handler, CPU affinity, realtime scheduling and locked memory, and
//! starting, signalling and reaping child processes. Nothing else calls `libc`; the few `unsafe`
//! blocks nix cannot hide are here. (The futex calls are `rustix`'s, here and in futex_event.rs:
//! nix has none.)

use std::io;
use std::os::fd::{AsRawFd, BorrowedFd, FromRawFd, OwnedFd, RawFd};
use std::os::unix::process::CommandExt;
use std::process::{Child, Command};
use std::sync::atomic::{AtomicI32, AtomicU32, Ordering};

use nix::errno::Errno;
use nix::fcntl::{FcntlArg, FdFlag, OFlag, fcntl};
use nix::sched::{CpuSet, sched_getaffinity, sched_setaffinity};
use nix::sys::resource::{UsageWho, getrusage};
use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, kill, sigaction};
use nix::sys::time::TimeSpec;
use nix::sys::wait::{Id, WaitPidFlag, WaitStatus, waitid};
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};
use nix::unistd::{Pid, getppid};

// ---------------------------------------------------------------------------------------------
// Clocks.

fn ns_of(ts: TimeSpec) -> u64 {
    ts.tv_sec() as u64 * 1_000_000_000 + ts.tv_nsec() as u64
}

fn timespec(ns: u64) -> TimeSpec {
    TimeSpec::new(
        (ns / 1_000_000_000) as libc::time_t,
        (ns % 1_000_000_000) as libc::c_long,
    )
}

/// CLOCK_MONOTONIC, ns.
pub fn monotonic_ns() -> u64 {
    // Cannot fail for a clock every Linux has.
    clock_gettime(ClockId::CLOCK_MONOTONIC).map_or(0, ns_of)
}

/// CPU time of the calling thread, ns.
pub fn thread_cpu_ns() -> u64 {
    clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID).map_or(0, ns_of)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (TIMER_ABSTIME, so lateness never
/// accumulates). Returns early, without error, when a signal handler runs.
pub fn sleep_until(deadline_ns: u64) {
    let _ = clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &timespec(deadline_ns),
    );
}

/// Asks the kernel for 1 ns timer slack: halves the median wake-up lateness here.
pub fn tighten_timer_slack() {
    let _ = nix::sys::prctl::set_timerslack(1);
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
/// Sleeps in the kernel (`ppoll`, nanosecond timeout); allocates nothing.
pub fn wait_readable(fds: &[RawFd], timeout_ns: Option<u64>) -> Readiness {
    // libc's pollfd rather than nix's PollFd: the callers hold iceoryx2 listeners' descriptors
    // as plain numbers, and PollFd wants a BorrowedFd for each.
    let mut pfds = [libc::pollfd {
        fd: -1,
        events: 0,
        revents: 0,
    }; 16];
    let n = fds.len().min(16);
    for (p, &fd) in pfds.iter_mut().zip(&fds[..n]) {
        p.fd = fd;
        p.events = libc::POLLIN;
    }
    let ts = timeout_ns.map(timespec);
    let tsp = ts
        .as_ref()
        .map_or(core::ptr::null(), |t| t.as_ref() as *const libc::timespec);
    // SAFETY: `pfds[..n]` is an initialised array of pollfd that ppoll may write `revents` of;
    // `tsp` is null or points to `ts`, alive until the call returns; a null mask keeps ours. A
    // descriptor that is closed or not ours only comes back as POLLNVAL: no memory is touched.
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

// ---------------------------------------------------------------------------------------------
// Termination requests.

static TERMINATION: AtomicI32 = AtomicI32::new(0);

/// Termination requests so far, a (process-private) futex word: a listener's wait sleeps on it
/// as well as on its own event (futex_event.rs), expecting the count it last saw. A request
/// that lands at any moment, on any thread, then ends the wait: before the sleep the kernel finds
/// the word changed and does not sleep; during it the handler's wake ends it. Flag and EINTR
/// alone cannot do this: a request after the caller's last look at the flag but before the
/// sleep, or one handled on another thread, left an unbounded wait asleep.
static STOPS: AtomicU32 = AtomicU32::new(0);

extern "C" fn record_termination(signal: libc::c_int) {
    // The flag first: whoever sees the count change finds the flag set.
    TERMINATION.store(signal, Ordering::SeqCst);
    STOPS.fetch_add(1, Ordering::SeqCst);
    // Every sleeper (the count is an `int` to the kernel: not u32::MAX, which reads as -1 and
    // wakes one). A raw system call on a static: nothing that could fail, allocate or lock.
    let all = i32::MAX as u32;
    let _ = rustix::thread::futex::wake(&STOPS, rustix::thread::futex::Flags::PRIVATE, all);
}

/// The count of termination requests so far, and the futex word that holds it (see `STOPS`).
pub fn stop_word() -> &'static AtomicU32 {
    &STOPS
}

/// Makes SIGINT and SIGTERM only record themselves (see `termination_requested`) and wake the
/// waits on channels (`stop_word`). Without SA_RESTART, so that `ppoll` and `clock_nanosleep`
/// return on them too (those are bounded, and their callers look at the flag each time).
pub fn catch_termination() {
    let action = SigAction::new(
        SigHandler::Handler(record_termination),
        SaFlags::empty(),
        SigSet::empty(),
    );
    for signal in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler does two atomic operations on statics and one futex wake on one of
        // them (a plain system call), all async-signal-safe, and touches nothing else; replacing
        // the previous disposition breaks no handler of ours (iceoryx2's own handling is disabled
        // on every node).
        let _ = unsafe { sigaction(signal, &action) };
    }
}

/// The signal that asked this process to stop, if one did.
pub fn termination_requested() -> Option<i32> {
    match TERMINATION.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

// ---------------------------------------------------------------------------------------------
// CPUs.

/// The CPUs this process may run on.
pub fn allowed_cpus() -> Vec<usize> {
    match sched_getaffinity(Pid::from_raw(0)) {
        Ok(set) => (0..CpuSet::count())
            .filter(|&c| set.is_set(c).unwrap_or(false))
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// `0-1,4`: a CPU list as the kernel writes one.
fn cpu_list(cpus: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < cpus.len() {
        let mut j = i;
        while j + 1 < cpus.len() && cpus[j + 1] == cpus[j] + 1 {
            j += 1;
        }
        out.push(if i == j {
            cpus[i].to_string()
        } else {
            format!("{}-{}", cpus[i], cpus[j])
        });
        i = j + 1;
    }
    out.join(",")
}

/// Parses a `--pin` value: `off`, or a CPU this process may use. The error says why not.
pub fn parse_pin(value: &str) -> Result<Option<usize>, String> {
    if value == "off" {
        return Ok(None);
    }
    let cpu: usize = value
        .parse()
        .map_err(|_| format!("expected a CPU number or `off`, got `{value}`"))?;
    let allowed = allowed_cpus();
    if !allowed.contains(&cpu) {
        return Err(format!(
            "CPU {cpu} is not one this process may run on (allowed: {})",
            cpu_list(&allowed)
        ));
    }
    Ok(Some(cpu))
}

fn one_cpu(cpu: usize) -> io::Result<CpuSet> {
    let mut set = CpuSet::new();
    set.set(cpu)?;
    Ok(set)
}

/// The calling thread pinned to one CPU; its former CPU set comes back when this drops.
pub struct Pinned(Option<CpuSet>);

/// Pins the calling thread to `cpu` (`None`: leaves it where it is) until the guard drops.
pub fn pin_thread(cpu: Option<usize>) -> io::Result<Pinned> {
    let Some(cpu) = cpu else {
        return Ok(Pinned(None));
    };
    let old = sched_getaffinity(Pid::from_raw(0))?;
    sched_setaffinity(Pid::from_raw(0), &one_cpu(cpu)?)
        .map_err(|e| io::Error::other(format!("pinning to CPU {cpu}: {e}")))?;
    Ok(Pinned(Some(old)))
}

impl Drop for Pinned {
    fn drop(&mut self) {
        if let Some(old) = &self.0 {
            let _ = sched_setaffinity(Pid::from_raw(0), old);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Realtime scheduling and locked memory.

/// The SCHED_FIFO priorities Linux accepts (`sched_get_priority_min/max(SCHED_FIFO)`).
pub const FIFO_PRIORITIES: core::ops::RangeInclusive<i32> = 1..=99;

/// A process's scheduling policy as the kernel reports it (`sched_getscheduler`,
/// `sched_getparam`): what was granted, whatever was asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scheduling {
    /// SCHED_FIFO at this priority.
    Fifo(i32),
    /// SCHED_RR at this priority.
    RoundRobin(i32),
    /// SCHED_OTHER, SCHED_BATCH or SCHED_IDLE: the time-sharing classes.
    Other,
}

impl std::fmt::Display for Scheduling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Scheduling::Fifo(p) => write!(f, "fifo:{p}"),
            Scheduling::RoundRobin(p) => write!(f, "rr:{p}"),
            Scheduling::Other => f.write_str("other"),
        }
    }
}

/// Puts process `pid` (0: the calling thread) under SCHED_FIFO at `priority`. Threads it starts
/// afterwards inherit the policy; its other threads keep theirs. The error is the kernel's
/// (EPERM without CAP_SYS_NICE or an RLIMIT_RTPRIO that high; EINVAL for a priority outside
/// `FIFO_PRIORITIES`).
pub fn set_fifo(pid: i32, priority: i32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is an initialised sched_param that the call only reads, alive until it
    // returns; a pid that is not ours or not alive comes back as ESRCH/EPERM, touching nothing.
    let r = unsafe { libc::sched_setscheduler(pid, libc::SCHED_FIFO, &param) };
    if r < 0 {
        return Err(Errno::last().into());
    }
    Ok(())
}

/// The scheduling of process `pid` (0: the calling thread).
pub fn scheduling_of(pid: i32) -> io::Result<Scheduling> {
    // SAFETY: takes a plain pid and returns a number; no memory is passed.
    let policy = unsafe { libc::sched_getscheduler(pid) };
    if policy < 0 {
        return Err(Errno::last().into());
    }
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid, writable sched_param, the one thing the call writes.
    if unsafe { libc::sched_getparam(pid, &mut param) } < 0 {
        return Err(Errno::last().into());
    }
    // SCHED_RESET_ON_FORK may be or-ed into the policy.
    Ok(match policy & !libc::SCHED_RESET_ON_FORK {
        libc::SCHED_FIFO => Scheduling::Fifo(param.sched_priority),
        libc::SCHED_RR => Scheduling::RoundRobin(param.sched_priority),
        _ => Scheduling::Other,
    })
}

/// Locks every page of this process in memory, now and as it maps more
/// (`mlockall(MCL_CURRENT | MCL_FUTURE)`), so that no tick waits for a page fault to disk.
/// Without CAP_IPC_LOCK under a finite RLIMIT_MEMLOCK it does not try: MCL_FUTURE would make
/// every later mapping past the limit fail (iceoryx2's shared memory among them), which is
/// worse than running unlocked.
pub fn lock_memory() -> io::Result<()> {
    use nix::sys::mman::{MlockAllFlags, mlockall};
    use nix::sys::resource::{RLIM_INFINITY, Resource, getrlimit};
    let (limit, _) = getrlimit(Resource::RLIMIT_MEMLOCK)?;
    if limit != RLIM_INFINITY && !has_ipc_lock() {
        return Err(io::Error::other(format!(
            "RLIMIT_MEMLOCK is {} KiB and there is no CAP_IPC_LOCK",
            limit / 1024
        )));
    }
    Ok(mlockall(
        MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE,
    )?)
}

/// Whether this process holds CAP_IPC_LOCK (bit 14 of `CapEff` in /proc/self/status).
fn has_ipc_lock() -> bool {
    const CAP_IPC_LOCK: u32 = 14;
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("CapEff:"))?;
            u64::from_str_radix(line.split_whitespace().nth(1)?, 16).ok()
        })
        .is_some_and(|caps| caps & (1 << CAP_IPC_LOCK) != 0)
}

/// A kernel error as the summary states it: `EPERM: Operation not permitted`.
pub fn errno_text(e: &io::Error) -> String {
    match e.raw_os_error() {
        Some(n) => Errno::from_raw(n).to_string(),
        None => e.to_string(),
    }
}

// ---------------------------------------------------------------------------------------------
// Child processes.

/// What a child gets between fork and exec.
#[derive(Debug, Clone, Default)]
pub struct ChildSetup {
    /// Pin it to this CPU.
    pub cpu: Option<usize>,
    /// Descriptors it inherits (their close-on-exec flag is cleared in the child only).
    pub inherit: Vec<RawFd>,
    /// What it gets when this process dies: SIGKILL unless set (a site's link takes SIGTERM,
    /// to clean up after its killed supervisor).
    pub parent_death_signal: Option<i32>,
    /// Ask for SCHED_FIFO at this priority before exec, so that every thread the child starts
    /// inherits it. Not granted, the child starts all the same: read back what it got with
    /// `scheduling_of` (and learn why with `set_fifo` on its pid).
    pub fifo_priority: Option<i32>,
}

/// Starts `command` as a child that gets SIGKILL when this process dies (whatever kills it),
/// set up as `setup` says. A CPU it may not be pinned to fails the start, with the reason.
pub fn spawn(command: &mut Command, setup: &ChildSetup) -> io::Result<Child> {
    let parent = Pid::this();
    // Prepared before the fork: the child must not allocate.
    let cpu = setup.cpu.map(one_cpu).transpose()?;
    let inherit = setup.inherit.clone();
    let fifo = setup
        .fifo_priority
        .map(|p| libc::sched_param { sched_priority: p });
    let death_signal = match setup.parent_death_signal {
        Some(n) => Signal::try_from(n).map_err(io::Error::from)?,
        None => Signal::SIGKILL,
    };
    // SAFETY: the closure runs in the forked child before exec. It calls only prctl, getppid,
    // fcntl, sched_setaffinity and sched_setscheduler (async-signal-safe system calls, through
    // nix's thin wrappers or libc directly, that allocate nothing and take no lock), on data
    // prepared before the fork (`fifo` is a plain struct the call only reads). The descriptors
    // in `inherit` are the caller's, open across the fork; borrowing them for one fcntl is sound.
    unsafe {
        command.pre_exec(move || {
            nix::sys::prctl::set_pdeathsig(death_signal)?;
            // The parent may have died before prctl took effect: then nobody waits for us.
            if getppid() != parent {
                return Err(io::Error::from(Errno::ESRCH));
            }
            for &fd in &inherit {
                fcntl(
                    BorrowedFd::borrow_raw(fd),
                    FcntlArg::F_SETFD(FdFlag::empty()),
                )?;
            }
            if let Some(set) = &cpu {
                sched_setaffinity(Pid::from_raw(0), set)?;
            }
            if let Some(param) = &fifo {
                // Refused (no permission), the child runs as it would have: the parent reads
                // back what it got.
                let _ = libc::sched_setscheduler(0, libc::SCHED_FIFO, param);
            }
            Ok(())
        });
    }
    command.spawn()
}

/// How a child ended, with what the kernel measured of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit {
    /// Exit code, if it exited.
    pub code: Option<i32>,
    /// The signal that killed it, if one did.
    pub signal: Option<i32>,
    /// User + system CPU time, s.
    pub cpu_s: f64,
    /// Peak resident set, KiB.
    pub max_rss_kib: u64,
}

fn seconds(t: libc::timeval) -> f64 {
    t.tv_sec as f64 + t.tv_usec as f64 * 1e-6
}

/// Reaps child `pid` if it has ended (`block`: waits until it does). None while it runs, or
/// once it has been reaped already.
pub fn reap(pid: i32, block: bool) -> Option<Exit> {
    let mut status = 0;
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    let flags = if block { 0 } else { libc::WNOHANG };
    // wait4 because it is the one call that gives the child's own rusage (nix has no wrapper).
    loop {
        // SAFETY: `status` and `usage` are valid, writable out-parameters of the types wait4
        // expects; it writes nothing else.
        let r = unsafe { libc::wait4(pid, &mut status, flags, usage.as_mut_ptr()) };
        if r == pid {
            break;
        }
        if r < 0 && Errno::last() == Errno::EINTR {
            continue;
        }
        return None;
    }
    // SAFETY: zero-initialised, and filled in by the wait4 that returned the pid.
    let usage = unsafe { usage.assume_init() };
    Some(Exit {
        code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
        signal: libc::WIFSIGNALED(status).then(|| libc::WTERMSIG(status)),
        cpu_s: seconds(usage.ru_utime) + seconds(usage.ru_stime),
        max_rss_kib: usage.ru_maxrss as u64,
    })
}

/// Blocks until some child of this process has ended, without reaping it (`waitid` with
/// WNOWAIT: the owner of the child reaps it, with its rusage). Returns its pid; `None` when this
/// process has no child at all.
pub fn wait_any_exit() -> Option<i32> {
    loop {
        match waitid(Id::All, WaitPidFlag::WEXITED | WaitPidFlag::WNOWAIT) {
            Ok(WaitStatus::Exited(pid, _)) | Ok(WaitStatus::Signaled(pid, _, _)) => {
                return Some(pid.as_raw());
            }
            Err(Errno::EINTR) | Ok(_) => continue,
            Err(_) => return None,
        }
    }
}

/// Sends signal number `signal` to process `pid`.
pub fn send_signal(pid: i32, signal: i32) -> io::Result<()> {
    let signal = Signal::try_from(signal)?;
    Ok(kill(Pid::from_raw(pid), signal)?)
}

/// This process's own CPU time (s) and peak resident set (KiB).
pub fn self_usage() -> (f64, u64) {
    match getrusage(UsageWho::RUSAGE_SELF) {
        Ok(u) => {
            let s = |t: nix::sys::time::TimeVal| t.tv_sec() as f64 + t.tv_usec() as f64 * 1e-6;
            (s(u.user_time()) + s(u.system_time()), u.max_rss() as u64)
        }
        Err(_) => (f64::NAN, 0),
    }
}

// ---------------------------------------------------------------------------------------------
// Descriptors.

/// A pipe, both ends close-on-exec: (read end, write end).
pub fn pipe() -> io::Result<(OwnedFd, OwnedFd)> {
    Ok(nix::unistd::pipe2(OFlag::O_CLOEXEC)?)
}

/// Takes ownership of descriptor `fd`, inherited from the parent, which named it on the command
/// line. Fails unless it is open in this process.
pub fn adopt_inherited(fd: RawFd) -> io::Result<OwnedFd> {
    // Asked through /proc: borrowing a bare number for fcntl would itself be unsafe.
    if !std::path::Path::new(&format!("/proc/self/fd/{fd}")).exists() {
        return Err(Errno::EBADF.into());
    }
    // SAFETY: the descriptor is open (checked above) and nothing else in this process owns it:
    // the parent handed it over for this process alone, and it is adopted once, at start-up.
    Ok(unsafe { OwnedFd::from_raw_fd(fd) })
}

/// Reads what `fd` has, up to `buf.len()` bytes; 0 at the end of a pipe. EINTR retried.
pub fn read(fd: &OwnedFd, buf: &mut [u8]) -> io::Result<usize> {
    loop {
        match nix::unistd::read(fd, buf) {
            Err(Errno::EINTR) => continue,
            r => return Ok(r?),
        }
    }
}

/// Writes all of `bytes` to `fd`. EINTR retried.
pub fn write_all(fd: &OwnedFd, mut bytes: &[u8]) -> io::Result<()> {
    while !bytes.is_empty() {
        match nix::unistd::write(fd, bytes) {
            Err(Errno::EINTR) => continue,
            Err(e) => return Err(e.into()),
            Ok(n) => bytes = &bytes[n..],
        }
    }
    Ok(())
}

/// The number of an owned descriptor, to hand to a child or to `wait_readable`.
pub fn raw(fd: &OwnedFd) -> RawFd {
    fd.as_raw_fd()
}

/// Whether this process runs as root (effective uid 0): what making network namespaces needs.
pub fn is_root() -> bool {
    nix::unistd::geteuid().is_root()
}

/// Moves the calling thread (only it) into the network namespace whose file is open at
/// `namespace` (setns(2) with CLONE_NEWNET).
pub fn enter_network_namespace(namespace: BorrowedFd<'_>) -> io::Result<()> {
    nix::sched::setns(namespace, nix::sched::CloneFlags::CLONE_NEWNET).map_err(io::Error::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pin_refuses_a_cpu_this_process_may_not_use() {
        let allowed = allowed_cpus();
        assert!(!allowed.is_empty());
        assert_eq!(parse_pin("off"), Ok(None));
        assert_eq!(parse_pin(&allowed[0].to_string()), Ok(Some(allowed[0])));
        let e = parse_pin("4096").unwrap_err();
        assert!(e.contains("CPU 4096") && e.contains("allowed"), "{e}");
        let beyond = allowed.iter().max().unwrap() + 1;
        assert!(parse_pin(&beyond.to_string()).is_err());
        assert!(
            parse_pin("x")
                .unwrap_err()
                .contains("expected a CPU number")
        );
    }

    #[test]
    fn a_child_asking_for_fifo_gets_what_the_kernel_grants() {
        let mut c = Command::new("sleep");
        c.arg("5");
        #[allow(clippy::zombie_processes)] // reaped below
        let pid = spawn(
            &mut c,
            &ChildSetup {
                fifo_priority: Some(7),
                ..ChildSetup::default()
            },
        )
        .unwrap()
        .id() as i32;
        let granted = scheduling_of(pid).unwrap();
        // Asked again by pid: the same answer, or the kernel's reason for refusing it.
        match set_fifo(pid, 7) {
            Ok(()) => assert_eq!(granted, Scheduling::Fifo(7)),
            Err(e) => {
                assert_eq!(granted, Scheduling::Other);
                assert_eq!(e.raw_os_error(), Some(libc::EPERM), "{e}");
            }
        }
        send_signal(pid, libc::SIGKILL).unwrap();
        reap(pid, true).unwrap();
    }

    #[test]
    fn a_priority_out_of_range_is_refused_by_the_kernel() {
        assert!(!FIFO_PRIORITIES.contains(&0) && !FIFO_PRIORITIES.contains(&100));
        let e = set_fifo(0, 100).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::EINVAL), "{e}");
        assert_eq!(errno_text(&e), "EINVAL: Invalid argument");
    }

    #[test]
    fn cpu_lists_read_like_the_kernels() {
        assert_eq!(cpu_list(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
        assert_eq!(cpu_list(&[3]), "3");
    }

    #[test]
    fn a_child_that_cannot_be_pinned_fails_to_start() {
        let mut c = Command::new("true");
        let e = spawn(
            &mut c,
            &ChildSetup {
                cpu: Some(CpuSet::count() - 1),
                ..ChildSetup::default()
            },
        )
        .unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::EINVAL), "{e}");
    }

    #[test]
    fn a_reaped_child_reports_its_signal_and_usage() {
        let mut c = Command::new("sleep");
        c.arg("5");
        // Reaped below through `reap`, which clippy cannot see.
        #[allow(clippy::zombie_processes)]
        let pid = spawn(&mut c, &ChildSetup::default()).unwrap().id() as i32;
        assert_eq!(reap(pid, false), None);
        send_signal(pid, libc::SIGKILL).unwrap();
        let exit = reap(pid, true).unwrap();
        assert_eq!((exit.code, exit.signal), (None, Some(libc::SIGKILL)));
        assert!(exit.max_rss_kib > 0);
        assert_eq!(reap(pid, false), None);
    }
}
