//! The two ends of a channel. `Outbox::publish` stamps the header, sends and wakes the
//! subscribers; `Inbox::wait_for` sleeps until exactly tick `k` arrives or its deadline passes.
//! Neither allocates nor logs.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::ChannelError;
use super::clock::{Readiness, monotonic_ns, wait_readable};
use super::payload::Payload;
use super::service::Ipc;
use super::shutdown;

/// The publishing end.
pub struct Outbox<T: Payload> {
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    run_id: u64,
    seq: u64,
}

impl<T: Payload> Outbox<T> {
    pub(super) fn new(
        publisher: Publisher<Ipc, T, ()>,
        notifier: Notifier<Ipc>,
        run_id: u64,
    ) -> Self {
        Outbox {
            publisher,
            notifier,
            run_id,
            seq: 0,
        }
    }

    /// Publishes `body` as the sample of tick `tick` and wakes the subscribers.
    pub fn publish(&mut self, tick: u64, mut body: T, flags: u32) -> Result<(), ChannelError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| ChannelError::new("loaning a sample", e))?;
        let header = body.header_mut();
        header.run_id = self.run_id;
        header.tick = tick;
        header.seq = self.seq;
        header.flags = flags;
        header.publish_ns = monotonic_ns();
        sample
            .write_payload(body)
            .send()
            .map_err(|e| ChannelError::new("sending a sample", e))?;
        self.notifier
            .notify()
            .map_err(|e| ChannelError::new("notifying", e))?;
        self.seq += 1;
        Ok(())
    }
}

/// Why a wait ended without the sample.
#[derive(Debug)]
pub enum WaitError {
    /// SIGINT or SIGTERM arrived.
    Stopped(i32),
    /// Nothing arrived within the lockstep timeout: the peer is gone.
    Silent,
    /// The transport failed.
    Transport(ChannelError),
}

/// A received sample and its latency at this subscriber (receive minus publish time, ns).
pub type Received<T> = (T, u64);

/// The subscribing end.
pub struct Inbox<T: Payload> {
    subscriber: Subscriber<Ipc, T, ()>,
    listener: Option<Listener<Ipc>>,
    run_id: u64,
    /// A sample of a later tick than the one waited for, kept for its turn.
    pending: Option<Received<T>>,
    /// Samples of earlier ticks that arrived after their tick was given up on.
    pub stale: u64,
    /// Samples rejected because their header did not belong to this run.
    pub foreign: u64,
}

impl<T: Payload> Inbox<T> {
    pub(super) fn new(
        subscriber: Subscriber<Ipc, T, ()>,
        listener: Listener<Ipc>,
        run_id: u64,
    ) -> Self {
        Inbox {
            subscriber,
            listener: Some(listener),
            run_id,
            pending: None,
            stale: 0,
            foreign: 0,
        }
    }

    pub(super) fn without_listener(subscriber: Subscriber<Ipc, T, ()>, run_id: u64) -> Self {
        Inbox {
            subscriber,
            listener: None,
            run_id,
            pending: None,
            stale: 0,
            foreign: 0,
        }
    }

    /// The listener's descriptor, for waiting on several inboxes at once.
    pub fn fd(&self) -> Option<i32> {
        // SAFETY: the descriptor stays valid while the listener lives; it is never closed here.
        self.listener
            .as_ref()
            .map(|l| unsafe { l.file_descriptor().native_handle() })
    }

    /// Consumes pending wake-ups, so that the next wait sleeps until new data.
    pub fn clear_wakeups(&self) {
        if let Some(l) = &self.listener {
            let _ = l.try_wait(|_| {});
        }
    }

    /// The next sample of this run, if one is there.
    pub fn try_receive(&mut self) -> Result<Option<Received<T>>, ChannelError> {
        if let Some(p) = self.pending.take() {
            return Ok(Some(p));
        }
        loop {
            let Some(sample) = self
                .subscriber
                .receive()
                .map_err(|e| ChannelError::new("receiving", e))?
            else {
                return Ok(None);
            };
            let payload = *sample.payload();
            let latency = monotonic_ns().saturating_sub(payload.header().publish_ns);
            if payload.header().run_id != self.run_id {
                self.foreign += 1;
                continue;
            }
            return Ok(Some((payload, latency)));
        }
    }

    /// Waits for the sample of tick `tick`. Returns `Ok(None)` when CLOCK_MONOTONIC passes
    /// `deadline_ns` first (realtime: the caller holds the last value); without a deadline it
    /// waits up to `silence_ns` for anything to arrive and then reports the peer silent.
    pub fn wait_for(
        &mut self,
        tick: u64,
        deadline_ns: Option<u64>,
        silence_ns: u64,
    ) -> Result<Option<Received<T>>, WaitError> {
        loop {
            while let Some((payload, latency)) = self.try_receive().map_err(WaitError::Transport)? {
                let k = payload.header().tick;
                if k == tick {
                    return Ok(Some((payload, latency)));
                } else if k > tick {
                    self.pending = Some((payload, latency));
                    return Ok(None);
                }
                self.stale += 1;
            }
            if let Some(signal) = shutdown::requested() {
                return Err(WaitError::Stopped(signal));
            }
            let timeout = match deadline_ns {
                Some(deadline) => match deadline.checked_sub(monotonic_ns()) {
                    Some(left) if left > 0 => left,
                    _ => return Ok(None),
                },
                None => silence_ns,
            };
            let fd = self.fd().unwrap_or(-1);
            match wait_readable(&[fd], Some(timeout)) {
                Readiness::Ready(_) => self.clear_wakeups(),
                Readiness::Timeout if deadline_ns.is_none() => return Err(WaitError::Silent),
                Readiness::Timeout | Readiness::Interrupted => {}
            }
        }
    }
}
