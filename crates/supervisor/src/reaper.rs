//! Sees a role's death at once, whatever the watch loop is waiting in: a thread blocks in
//! `waitid` (WNOWAIT: the watch loop still reaps, with the child's rusage) and notifies the
//! supervisor's inbox event, a notification that no signal arriving just before the wait loses.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use teleop_transport::service::Session;
use teleop_transport::sys;

/// Bumped whenever a child is started or reaped: what the thread waits for between deaths.
static CHANGES: (Mutex<u64>, Condvar) = (Mutex::new(0), Condvar::new());

/// Tells the thread that the set of children changed (a spawn or a reap).
pub fn children_changed() {
    let (count, changed) = &CHANGES;
    *count.lock().unwrap_or_else(|e| e.into_inner()) += 1;
    changed.notify_all();
}

/// Waits until `children_changed` is called after `seen`, or `timeout` passes.
fn wait_for_change(seen: u64, timeout: Duration) {
    let (count, changed) = &CHANGES;
    let guard = count.lock().unwrap_or_else(|e| e.into_inner());
    let _ = changed.wait_timeout_while(guard, timeout, |c| *c == seen);
}

fn changes() -> u64 {
    *CHANGES.0.lock().unwrap_or_else(|e| e.into_inner())
}

/// The running thread; stops when dropped (after every child has been reaped, or it is left
/// blocked until the supervisor exits).
pub struct Reaper {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    done: mpsc::Receiver<()>,
}

/// Starts the thread for run `run_id`; returns once it can wake the supervisor.
pub fn start(run_id: u64) -> Result<Reaper> {
    let stop = Arc::new(AtomicBool::new(false));
    let (ready_tx, ready_rx) = mpsc::channel();
    let (done_tx, done) = mpsc::channel();
    let flag = stop.clone();
    let thread = std::thread::Builder::new()
        .name("reaper".into())
        .spawn(move || {
            // A node of its own: iceoryx2's ports of this service type may not cross threads.
            let waker = Session::new(run_id, "supervisor-reaper")
                .map_err(anyhow::Error::from)
                .and_then(|s| Ok((s.inbox_waker()?, s)));
            let (waker, _session) = match waker {
                Ok(w) => {
                    let _ = ready_tx.send(Ok(()));
                    w
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            while !flag.load(Ordering::SeqCst) {
                let seen = changes();
                match sys::wait_any_exit() {
                    // Until the watch loop reaps it, waitid would return the same child again.
                    Some(_) => {
                        let _ = waker.wake();
                        wait_for_change(seen, Duration::from_millis(20));
                    }
                    // No child: wait for one to start.
                    None => wait_for_change(seen, Duration::from_millis(100)),
                }
            }
            let _ = done_tx.send(());
        })
        .context("starting the reaper thread")?;
    ready_rx
        .recv()
        .map_err(|_| anyhow!("the reaper thread ended at start"))??;
    Ok(Reaper {
        stop,
        thread: Some(thread),
        done,
    })
}

impl Drop for Reaper {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        children_changed();
        // Joined only if it ends soon: with a child left unreaped it stays blocked in waitid.
        if self.done.recv_timeout(Duration::from_millis(200)).is_ok()
            && let Some(t) = self.thread.take()
        {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use std::process::Command;

    use teleop_scenario::topology::READY;
    use teleop_transport::clock::Readiness;
    use teleop_transport::payload::ReadySample;
    use teleop_transport::service::remove_run_files;

    use super::*;

    /// Removes the run's files however the test ends.
    struct Files(u64);

    impl Drop for Files {
        fn drop(&mut self) {
            remove_run_files(self.0);
        }
    }

    #[test]
    fn a_childs_death_wakes_the_supervisor_inbox() {
        let run_id = sys::monotonic_ns() ^ (u64::from(std::process::id()) << 32) ^ 0x5eed;
        let _files = Files(run_id);
        let session = Session::new(run_id, "supervisor").unwrap();
        // The supervisor's inbox listener is the ready service's.
        let service = session.create::<ReadySample>(READY).unwrap();
        let inbox = service.subscriber(8).unwrap();
        let reaper = start(run_id).unwrap();
        let mut sleeper = Command::new("sleep");
        sleeper.arg("10");
        // Reaped below through `sys::reap`, which clippy cannot see.
        #[allow(clippy::zombie_processes)]
        let pid = sys::spawn(&mut sleeper, &sys::ChildSetup::default())
            .unwrap()
            .id() as i32;
        children_changed();
        assert_eq!(inbox.wait_wakeup(Some(20_000_000)), Readiness::Timeout);
        sys::send_signal(pid, libc::SIGKILL).unwrap();
        // Without the reaper's notification this wait would run out (Timeout).
        let woke = inbox.wait_wakeup(Some(2_000_000_000));
        sys::reap(pid, true);
        children_changed();
        drop(reaper);
        assert!(matches!(woke, Readiness::Ready(_)), "{woke:?}");
    }
}
