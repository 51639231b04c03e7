//! The two ends of a channel. `Outbox::publish` stamps the header, sends and wakes the
//! subscribers; `Inbox::wait_for` sleeps until exactly tick `k` arrives or its deadline passes
//! (optionally polling for a bounded time first). Neither allocates nor logs.
//!
//! An inbox may be pinned (`Inbox::pin`): it then takes samples from one publisher only, the one
//! announced for its channel, and counts any other's as `foreign` without handing them on. It
//! never hands on a sample it cannot read either (`Payload::is_valid`), counting it `invalid`.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;

use super::ChannelError;
use super::clock::{Readiness, monotonic_ns, wait_readable};
use super::kind::{Kind, Runtime};
use super::payload::{Header, Payload, PublisherId, publisher_id, publisher_id_value};
use super::pin::Board;
use super::shutdown;

/// The publishing end.
pub struct Outbox<T: Payload, S: Kind = Runtime> {
    publisher: Publisher<S, T, ()>,
    notifier: Notifier<S>,
    run_id: u64,
    seq: u64,
}

impl<T: Payload, S: Kind> Outbox<T, S> {
    pub(super) fn new(publisher: Publisher<S, T, ()>, notifier: Notifier<S>, run_id: u64) -> Self {
        Outbox {
            publisher,
            notifier,
            run_id,
            seq: 0,
        }
    }

    /// The publisher's iceoryx2 id: what a role announces for its output channel.
    pub fn id(&self) -> PublisherId {
        publisher_id(self.publisher.id().value())
    }

    /// Publishes `body` as the sample of tick `tick` and wakes the subscribers.
    pub fn publish(&mut self, tick: u64, mut body: T, flags: u32) -> Result<(), ChannelError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| ChannelError::new("loaning a sample", e))?;
        self.stamp(body.header_mut(), tick, flags);
        sample
            .write_payload(body)
            .send()
            .map_err(|e| ChannelError::new("sending a sample", e))?;
        self.sent()
    }

    /// Publishes a sample that arrived from another site as its own: its tick and flags as
    /// sent, `publish_ns` the sender's time in this host's clock, `hop_ns` the network hop.
    pub fn republish(
        &mut self,
        mut body: T,
        publish_ns: u64,
        hop_ns: u32,
    ) -> Result<(), ChannelError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| ChannelError::new("loaning a sample", e))?;
        let (tick, flags) = (body.header().tick, body.header().flags);
        let header = body.header_mut();
        self.stamp(header, tick, flags);
        header.publish_ns = publish_ns;
        header.hop_ns = hop_ns;
        sample
            .write_payload(body)
            .send()
            .map_err(|e| ChannelError::new("sending a sample", e))?;
        self.sent()
    }

    /// Fills in the header of the next sample; the publish time is taken last, just before
    /// the send.
    fn stamp(&self, header: &mut Header, tick: u64, flags: u32) {
        header.run_id = self.run_id;
        header.tick = tick;
        header.seq = self.seq;
        header.flags = flags;
        header.hop_ns = 0;
        header.publish_ns = monotonic_ns();
    }

    /// After a send: wakes the subscribers and counts the sample.
    fn sent(&mut self) -> Result<(), ChannelError> {
        self.notifier
            .notify()
            .map_err(|e| ChannelError::new("notifying", e))?;
        self.seq += 1;
        Ok(())
    }
}

impl<T: Payload, S: Kind> Outbox<T, S> {
    /// Publishes the sample of tick `tick` without copying it: `fill` writes it where it lies
    /// in shared memory. That memory holds whatever an earlier sample left there, so `fill` must
    /// set every field the subscribers read (the header is stamped here).
    pub fn publish_in_place(
        &mut self,
        tick: u64,
        flags: u32,
        fill: impl FnOnce(&mut T),
    ) -> Result<(), ChannelError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| ChannelError::new("loaning a sample", e))?;
        // Not the safe `Publisher::loan`: it writes a default value over the chunk first, a
        // copy of the whole payload (64 KiB in the benchmark) that this path exists to avoid.
        // SAFETY: the chunk's bytes are initialized: it lies in a POSIX shared-memory object
        // that iceoryx2 created anew and sized with `ftruncate`, which reads as zeros, and
        // after that holds the bytes an earlier sample wrote. Any bytes are a valid `T`
        // (`Payload: Pod`).
        let mut sample = unsafe { sample.assume_init() };
        let payload = sample.payload_mut();
        fill(payload);
        self.stamp(payload.header_mut(), tick, flags);
        sample
            .send()
            .map_err(|e| ChannelError::new("sending a sample", e))?;
        self.sent()
    }
}

/// Why a wait ended without the sample.
#[derive(Debug)]
pub enum WaitError {
    /// SIGINT or SIGTERM arrived.
    Stopped(i32),
    /// The transport failed.
    Transport(ChannelError),
}

/// A received sample and its latency at this subscriber (receive minus publish time, ns).
pub type Received<T> = (T, u64);

/// Which publishers an inbox takes samples from.
enum Pin {
    /// Any (the control services, the benchmark).
    Any,
    /// This one only; `[0, 0]`: none yet (nothing is taken before the publisher is announced).
    Only(PublisherId),
    /// The one a role's board of announcements names for channel `.1`; on a mismatch the board
    /// is looked at again before the sample counts as foreign (see `pin::Announcements`).
    Board(Board, usize),
}

/// A sample rejected because its publisher was not the announced one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Foreign {
    /// The tick its header claims.
    pub tick: u64,
    /// Its publisher (from iceoryx2's connection, not from the sample's bytes).
    pub publisher: PublisherId,
}

/// The subscribing end.
pub struct Inbox<T: Payload, S: Kind = Runtime> {
    subscriber: Subscriber<S, T, ()>,
    listener: Option<Listener<S>>,
    run_id: u64,
    /// Poll this long (yielding the CPU between polls) before blocking, ns; 0: block at once.
    spin_ns: u64,
    /// A sample of a later tick than the one waited for, kept for its turn.
    pending: Option<Received<T>>,
    pin: Pin,
    /// Samples rejected because their header did not belong to this run (reported with the
    /// channel's rejected samples).
    pub other_run: u64,
    /// Samples rejected because they could not be read (`Payload::is_valid`: a code this build
    /// does not know; reported with the channel's rejected samples).
    pub invalid: u64,
    /// Samples rejected because their publisher was not the one announced for the channel.
    pub foreign: u64,
    /// The first sample of the latest burst of those (a burst: samples of one foreign
    /// publisher, until another's).
    pub last_foreign: Option<Foreign>,
    /// The publisher of the last sample taken.
    pub last_origin: PublisherId,
}

impl<T: Payload, S: Kind> Inbox<T, S> {
    /// Samples this inbox refused before any reader saw them: another run's (`other_run`) and
    /// unreadable ones (`invalid`); a channel reports them as its consumer's rejections.
    pub fn rejected(&self) -> u64 {
        self.other_run + self.invalid
    }

    pub(super) fn new(
        subscriber: Subscriber<S, T, ()>,
        listener: Listener<S>,
        run_id: u64,
    ) -> Self {
        Inbox {
            subscriber,
            listener: Some(listener),
            run_id,
            spin_ns: 0,
            pending: None,
            pin: Pin::Any,
            other_run: 0,
            invalid: 0,
            foreign: 0,
            last_foreign: None,
            last_origin: [0, 0],
        }
    }

    pub(super) fn without_listener(subscriber: Subscriber<S, T, ()>, run_id: u64) -> Self {
        Inbox {
            subscriber,
            listener: None,
            run_id,
            spin_ns: 0,
            pending: None,
            pin: Pin::Any,
            other_run: 0,
            invalid: 0,
            foreign: 0,
            last_foreign: None,
            last_origin: [0, 0],
        }
    }

    /// From now on, takes samples from `publisher` only (`[0, 0]`: from nobody, until pinned
    /// again); a sample held back for its tick stays.
    pub fn pin(&mut self, publisher: PublisherId) {
        self.pin = Pin::Only(publisher);
    }

    /// From now on, takes samples only from the publisher `board` announces for channel
    /// `channel` (its index in `Channel::ALL`).
    pub fn pin_to(&mut self, board: Board, channel: usize) {
        self.pin = Pin::Board(board, channel);
    }

    /// Whether a sample published by `origin` is taken; counts and keeps it if not.
    fn admits(&mut self, origin: u128, header: &Header) -> bool {
        let admitted = match &self.pin {
            Pin::Any => true,
            Pin::Only(id) => publisher_id_value(*id) == origin,
            Pin::Board(board, channel) => {
                // Single-threaded, and nothing else holds the board across a receive: the
                // borrow cannot fail.
                let mut board = board.borrow_mut();
                board.pin(*channel) == origin || (board.refresh() && board.pin(*channel) == origin)
            }
        };
        if !admitted {
            self.foreign += 1;
            let publisher = publisher_id(origin);
            if self.last_foreign.is_none_or(|f| f.publisher != publisher) {
                self.last_foreign = Some(Foreign {
                    tick: header.tick,
                    publisher,
                });
            }
        }
        admitted
    }

    /// Makes `wait_for` poll for up to `spin_ns` (yielding the CPU between polls) before it
    /// blocks. 0, the default, blocks at once.
    pub fn set_spin(&mut self, spin_ns: u64) {
        self.spin_ns = spin_ns;
    }

    /// Sleeps until the listener is woken (consuming the wake-up), `timeout_ns` passes or a
    /// signal arrives; without a listener, sleeps out the timeout.
    pub fn wait_wakeup(&self, timeout_ns: Option<u64>) -> Readiness {
        match &self.listener {
            Some(listener) => S::wait(listener, timeout_ns),
            None => wait_readable(&[], timeout_ns),
        }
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
            let origin = sample.origin().value();
            if !self.admits(origin, payload.header()) {
                continue;
            }
            if payload.header().run_id != self.run_id {
                self.other_run += 1;
                continue;
            }
            if !payload.is_valid() {
                self.invalid += 1;
                continue;
            }
            self.last_origin = publisher_id(origin);
            return Ok(Some((payload, latency)));
        }
    }

    /// Waits until CLOCK_MONOTONIC `until_ns` for the next sample of this run, of whatever
    /// tick, and hands it to `read` where it lies in shared memory (no copy), with its latency.
    /// Not to be mixed with `wait_for` on one inbox (it ignores a sample `wait_for` holds back).
    pub fn wait_in_place<R>(
        &mut self,
        until_ns: u64,
        read: impl FnOnce(&T, u64) -> R,
    ) -> Result<Option<R>, WaitError> {
        loop {
            while let Some(sample) = self
                .subscriber
                .receive()
                .map_err(|e| WaitError::Transport(ChannelError::new("receiving", e)))?
            {
                let payload = sample.payload();
                let latency = monotonic_ns().saturating_sub(payload.header().publish_ns);
                let origin = sample.origin().value();
                if !self.admits(origin, payload.header()) {
                    continue;
                }
                if payload.header().run_id != self.run_id {
                    self.other_run += 1;
                    continue;
                }
                if !payload.is_valid() {
                    self.invalid += 1;
                    continue;
                }
                self.last_origin = publisher_id(origin);
                return Ok(Some(read(payload, latency)));
            }
            if let Some(signal) = shutdown::requested() {
                return Err(WaitError::Stopped(signal));
            }
            if monotonic_ns() >= until_ns {
                return Ok(None);
            }
            self.sleep_until(Some(until_ns));
        }
    }

    /// Waits for the sample of tick `tick` until CLOCK_MONOTONIC `deadline_ns` (`None`: for as
    /// long as it takes; a peer that is gone is the supervisor's to notice, and it stops the
    /// run). `Ok(None)`: the deadline passed, or a later tick arrived first (realtime: the
    /// caller holds the last value).
    pub fn wait_for(
        &mut self,
        tick: u64,
        deadline_ns: Option<u64>,
    ) -> Result<Option<Received<T>>, WaitError> {
        self.wait_for_tick(tick, deadline_ns, false)
    }

    /// `wait_for`, but a wait that ends without tick `tick`'s sample hands back the newest
    /// sample of an earlier tick that arrived meanwhile (instead of dropping it as too old): on
    /// two sites a real network delivers every sample late, and the newest that arrived is the
    /// one to use (docs/sites.md §5).
    pub fn wait_for_newest(
        &mut self,
        tick: u64,
        deadline_ns: Option<u64>,
    ) -> Result<Option<Received<T>>, WaitError> {
        self.wait_for_tick(tick, deadline_ns, true)
    }

    /// The wait of `wait_for` and `wait_for_newest`; `keep_older`: hand back the newest sample
    /// of an earlier tick when the wait ends without `tick`'s.
    fn wait_for_tick(
        &mut self,
        tick: u64,
        deadline_ns: Option<u64>,
        keep_older: bool,
    ) -> Result<Option<Received<T>>, WaitError> {
        let mut spin_until = (self.spin_ns > 0).then(|| monotonic_ns() + self.spin_ns);
        let mut older: Option<Received<T>> = None;
        loop {
            while let Some((payload, latency)) = self.try_receive().map_err(WaitError::Transport)? {
                let k = payload.header().tick;
                if k == tick {
                    return Ok(Some((payload, latency)));
                } else if k > tick {
                    self.pending = Some((payload, latency));
                    return Ok(older);
                }
                // A sample of a tick already given up on (held as late): too old for
                // `wait_for`, the newest that arrived for `wait_for_newest`.
                if keep_older {
                    older = Some((payload, latency));
                }
            }
            if let Some(signal) = shutdown::requested() {
                return Err(WaitError::Stopped(signal));
            }
            if deadline_ns.is_some_and(|d| monotonic_ns() >= d) {
                return Ok(older);
            }
            if let Some(until) = spin_until {
                if monotonic_ns() < until {
                    std::thread::yield_now();
                    continue;
                }
                spin_until = None;
            }
            self.sleep_until(deadline_ns);
        }
    }

    /// One sleep of a wait: on the listener until it is woken or `deadline_ns` passes; a
    /// quiet subscriber (nothing wakes it) looks again after at most a millisecond.
    fn sleep_until(&self, deadline_ns: Option<u64>) {
        match &self.listener {
            Some(listener) => {
                S::wait_until(listener, deadline_ns);
            }
            None => {
                let left = deadline_ns.map_or(QUIET_LOOK_NS, |d| {
                    d.saturating_sub(monotonic_ns()).min(QUIET_LOOK_NS)
                });
                wait_readable(&[], Some(left));
            }
        }
    }
}

/// How often a subscriber without a listener looks for samples while it waits.
const QUIET_LOOK_NS: u64 = 1_000_000;
