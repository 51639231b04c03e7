//! Removes what a dead role left in iceoryx2 (its node, its ports) off the watch loop: the
//! removal takes tens of milliseconds a death, in which the loop must go on reaping, draining
//! and deciding. A thread with a node of its own blocks on a channel of deaths, removes, answers
//! with the count and wakes the supervisor's inbox; `decide` holds the dead role's restart (and
//! the death's report entry) until that answer.

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use teleop_scenario::Process;
use teleop_transport::service::Session;
use tracing::info;

/// How long dropping the handle waits for the thread to finish the removals handed to it.
const FINISH_WITHIN: Duration = Duration::from_secs(2);

/// A role process that ended uncleanly: its dead nodes are to be removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Death {
    /// Which role.
    pub process: Process,
    /// The dead process.
    pub pid: u32,
}

/// The thread's handle; the thread ends when it is dropped.
pub struct Cleaner {
    deaths: Option<Sender<Death>>,
    answers: Receiver<(Death, usize)>,
    /// Handed over, not answered yet.
    handed: Vec<Death>,
    /// Could not be handed over: the thread has ended.
    orphans: Vec<Death>,
    thread: Option<JoinHandle<()>>,
}

/// Starts the thread for run `run_id`; returns once it can remove nodes and wake the supervisor.
pub fn start(run_id: u64) -> Result<Cleaner> {
    spawn(move || {
        // A node of its own: iceoryx2's nodes and ports may not cross threads.
        let session = Session::new(run_id, "supervisor-cleaner")?;
        let waker = session.inbox_waker()?;
        let wake = move || {
            let _ = waker.wake();
        };
        Ok((move || session.clean_dead_nodes(), wake))
    })
}

/// Starts the thread: `set_up` (run on it) gives what removes a run's dead nodes, returning how
/// many, and what wakes the watch loop.
fn spawn<S, C, W>(set_up: S) -> Result<Cleaner>
where
    S: FnOnce() -> Result<(C, W)> + Send + 'static,
    C: FnMut() -> usize,
    W: FnMut(),
{
    let (ready_tx, ready_rx) = mpsc::channel();
    let (deaths, todo) = mpsc::channel::<Death>();
    let (answer, answers) = mpsc::channel();
    let thread = std::thread::Builder::new()
        .name("cleaner".into())
        .spawn(move || {
            let (mut clean, mut wake) = match set_up() {
                Ok(tools) => {
                    let _ = ready_tx.send(Ok(()));
                    tools
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            // Blocks until a death comes; ends once the supervisor drops its end.
            while let Ok(death) = todo.recv() {
                let began = Instant::now();
                let cleaned = clean();
                info!(
                    process = death.process.name(),
                    pid = death.pid,
                    cleaned,
                    took_ms = began.elapsed().as_secs_f64() * 1e3,
                    "removed the dead nodes after the {}",
                    death.process.name()
                );
                if answer.send((death, cleaned)).is_err() {
                    return;
                }
                // After the answer is in the channel: the loop it wakes finds it.
                wake();
            }
        })
        .context("starting the cleaner thread")?;
    ready_rx
        .recv()
        .map_err(|_| anyhow!("the cleaner thread ended at start"))??;
    Ok(Cleaner {
        deaths: Some(deaths),
        answers,
        handed: Vec::new(),
        orphans: Vec::new(),
        thread: Some(thread),
    })
}

impl Cleaner {
    /// Hands `death` over to the thread; never waits.
    pub fn hand(&mut self, death: Death) {
        match self.deaths.as_ref().map(|d| d.send(death)) {
            Some(Ok(())) => self.handed.push(death),
            _ => self.orphans.push(death),
        }
    }

    /// The deaths answered since the last call, each with how many dead nodes were removed, in
    /// the order handed over; a death the thread can no longer answer (it ended) comes back with
    /// `None`, for the caller to remove its nodes itself. Allocates only when there is an answer.
    pub fn answers(&mut self) -> Vec<(Death, Option<usize>)> {
        let mut out: Vec<_> = self.orphans.drain(..).map(|d| (d, None)).collect();
        loop {
            match self.answers.try_recv() {
                Ok((death, cleaned)) => {
                    if let Some(i) = self.handed.iter().position(|d| *d == death) {
                        self.handed.remove(i);
                    }
                    out.push((death, Some(cleaned)));
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    out.extend(self.handed.drain(..).map(|d| (d, None)));
                    break;
                }
            }
        }
        out
    }
}

impl Drop for Cleaner {
    fn drop(&mut self) {
        // Its channel closed, the thread finishes what it was handed and ends.
        self.deaths = None;
        // Joined only if it ends soon: a removal stuck in iceoryx2 must not hold up the exit.
        let until = Instant::now() + FINISH_WITHIN;
        loop {
            match self
                .answers
                .recv_timeout(until.saturating_duration_since(Instant::now()))
            {
                Ok(_) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    if let Some(t) = self.thread.take() {
                        let _ = t.join();
                    }
                    return;
                }
                Err(RecvTimeoutError::Timeout) => return,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SLAVE: Death = Death {
        process: Process::Slave,
        pid: 12,
    };
    const MASTER: Death = Death {
        process: Process::Master,
        pid: 11,
    };

    /// A cleaner whose every removal lasts until the test sends it the count it gives, and which
    /// says on the second channel each time it wakes the loop.
    fn held() -> (Cleaner, Sender<usize>, Receiver<()>) {
        let (release, removals) = mpsc::channel::<usize>();
        let (woke, wakes) = mpsc::channel();
        let cleaner = spawn(move || {
            let clean = move || removals.recv().unwrap_or(0);
            let wake = move || {
                let _ = woke.send(());
            };
            Ok((clean, wake))
        })
        .unwrap();
        (cleaner, release, wakes)
    }

    #[test]
    fn deaths_are_handed_over_without_waiting_and_answered_in_order_once_removed() {
        let (mut cleaner, release, wakes) = held();
        // Both handed over while the first removal is held: handing over never waits for one
        // (were it to, this test would never get past here).
        cleaner.hand(SLAVE);
        cleaner.hand(MASTER);
        assert!(cleaner.answers().is_empty());
        release.send(3).unwrap();
        // The loop is woken only once the answer can be read.
        wakes.recv().unwrap();
        assert_eq!(cleaner.answers(), vec![(SLAVE, Some(3))]);
        assert!(cleaner.answers().is_empty());
        release.send(0).unwrap();
        wakes.recv().unwrap();
        assert_eq!(cleaner.answers(), vec![(MASTER, Some(0))]);
    }

    #[test]
    fn a_death_the_thread_cannot_answer_comes_back_to_the_caller() {
        // A removal that ends the thread (unwinding without the panic message: it is expected).
        let fail = || -> usize { std::panic::resume_unwind(Box::new("the removal failed")) };
        let mut cleaner = spawn(move || Ok((fail, || {}))).unwrap();
        cleaner.hand(SLAVE);
        let _ = cleaner.thread.take().unwrap().join();
        assert_eq!(cleaner.answers(), vec![(SLAVE, None)]);
        // Nor can anything more be handed to it.
        cleaner.hand(MASTER);
        assert_eq!(cleaner.answers(), vec![(MASTER, None)]);
    }
}
