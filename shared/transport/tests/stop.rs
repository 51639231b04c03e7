//! A stop request (SIGINT, SIGTERM) ends a wait on a channel whenever it lands: before the wait
//! (after the caller last looked at the stop flag), during it, and on another thread than the
//! waiting one; and it ends one wait, not every later one. Each test runs in a process of its
//! own (the stop flag is the process's), so that no stop is on record when a test begins. A wait
//! that missed its stop would sleep forever: only the test harness's timeout ends that.

use std::process::Command;

use nix::sys::signal::{Signal, raise};
use teleop_transport::clock::Readiness;
use teleop_transport::futex_event::without_futex_waitv;
use teleop_transport::payload::KinematicsSample;
use teleop_transport::port::{Inbox, Outbox, WaitError};
use teleop_transport::service::{Session, remove_run_files};
use teleop_transport::{shutdown, sys};

/// Set in the process that runs a test's body.
const CHILD: &str = "TELEOP_STOP_TEST_CHILD";

/// Runs `body` in a child process of this test binary that runs test `name` alone.
fn isolated(name: &str, body: impl FnOnce()) {
    if std::env::var_os(CHILD).is_some() {
        body();
        return;
    }
    let status = Command::new(std::env::current_exe().unwrap())
        .args([name, "--exact", "--test-threads=1", "--nocapture"])
        .env(CHILD, "1")
        .status()
        .unwrap();
    assert!(status.success(), "{name}: {status}");
}

/// Removes the run's files however the test ends.
struct Cleanup(u64);

impl Drop for Cleanup {
    fn drop(&mut self) {
        remove_run_files(self.0);
    }
}

/// The ends of a channel of a session of its own.
struct Channel {
    inbox: Inbox<KinematicsSample>,
    outbox: Outbox<KinematicsSample>,
    _session: Session,
    _cleanup: Cleanup,
}

fn channel() -> Channel {
    let id = sys::monotonic_ns() ^ (u64::from(std::process::id()) << 40);
    let cleanup = Cleanup(id);
    let session = Session::new(id, "test").unwrap();
    let service = session.create::<KinematicsSample>("test/stop").unwrap();
    Channel {
        inbox: service.subscriber(16).unwrap(),
        outbox: service.publisher().unwrap(),
        _session: session,
        _cleanup: cleanup,
    }
}

/// The caller has looked at the flag (nothing yet) and is about to sleep: the signal lands now,
/// on this very thread, so that its handler has run before the wait begins.
fn stop_just_before_an_unbounded_wait() {
    let c = channel();
    shutdown::install();
    assert_eq!(shutdown::requested(), None);
    raise(Signal::SIGTERM).unwrap();
    assert_eq!(c.inbox.wait_wakeup(None), Readiness::Interrupted);
    assert_eq!(shutdown::requested(), Some(libc::SIGTERM));
}

/// A thread sleeps in an unbounded `wait_for`; the signal goes to the process, and this thread
/// (running, not the sleeper) takes it.
fn stop_on_another_thread() {
    shutdown::install();
    let (tid_tx, tid_rx) = std::sync::mpsc::channel();
    let waiter = std::thread::spawn(move || {
        // The ports are not `Send`: the waiter makes its own.
        let mut c = channel();
        tid_tx.send(nix::unistd::gettid().as_raw()).unwrap();
        // Tick 0 never comes: only the stop ends this.
        match c.inbox.wait_for(0, None) {
            Err(WaitError::Stopped(signal)) => signal,
            other => panic!("{other:?}"),
        }
    });
    let tid = tid_rx.recv().unwrap();
    // Until the waiter sleeps in the kernel, in a futex wait (`futex` 202 or `futex_waitv` 449).
    let syscall = format!("/proc/self/task/{tid}/syscall");
    while !std::fs::read_to_string(&syscall)
        .is_ok_and(|s| s.starts_with("202 ") || s.starts_with("449 "))
    {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    sys::send_signal(std::process::id() as i32, libc::SIGTERM).unwrap();
    assert_eq!(waiter.join().unwrap(), libc::SIGTERM);
}

#[test]
fn a_stop_landing_just_before_an_unbounded_wait_ends_it() {
    isolated(
        "a_stop_landing_just_before_an_unbounded_wait_ends_it",
        stop_just_before_an_unbounded_wait,
    );
}

#[test]
fn a_stop_handled_on_another_thread_ends_an_unbounded_wait_for() {
    isolated(
        "a_stop_handled_on_another_thread_ends_an_unbounded_wait_for",
        stop_on_another_thread,
    );
}

#[test]
fn without_futex_waitv_a_stop_landing_just_before_an_unbounded_wait_ends_it() {
    isolated(
        "without_futex_waitv_a_stop_landing_just_before_an_unbounded_wait_ends_it",
        || {
            without_futex_waitv();
            stop_just_before_an_unbounded_wait();
        },
    );
}

#[test]
fn without_futex_waitv_a_stop_handled_on_another_thread_ends_an_unbounded_wait_for() {
    isolated(
        "without_futex_waitv_a_stop_handled_on_another_thread_ends_an_unbounded_wait_for",
        || {
            without_futex_waitv();
            stop_on_another_thread();
        },
    );
}

/// What the supervisor relies on: after a stop it goes on waiting (for its children to end),
/// and those waits must sleep, not return at once for the stop already answered.
#[test]
fn a_stop_ends_one_wait_and_the_next_sleeps_until_its_deadline_or_a_sample() {
    isolated(
        "a_stop_ends_one_wait_and_the_next_sleeps_until_its_deadline_or_a_sample",
        || {
            let mut c = channel();
            shutdown::install();
            raise(Signal::SIGTERM).unwrap();
            assert_eq!(c.inbox.wait_wakeup(None), Readiness::Interrupted);
            assert_eq!(c.inbox.wait_wakeup(Some(5_000_000)), Readiness::Timeout);
            c.outbox.publish(0, KinematicsSample::default(), 0).unwrap();
            assert_eq!(c.inbox.wait_wakeup(None), Readiness::Ready(1));
            // A second request ends a wait again.
            raise(Signal::SIGINT).unwrap();
            assert_eq!(c.inbox.wait_wakeup(None), Readiness::Interrupted);
            assert_eq!(shutdown::requested(), Some(libc::SIGINT));
        },
    );
}
