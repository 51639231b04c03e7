//! An iceoryx2 event whose listener sleeps on a futex word, with an absolute CLOCK_MONOTONIC
//! deadline when bounded.
//!
//! iceoryx2-cal builds every shared-memory event from `EventImpl<State, Mgmt, Storage, Handle,
//! Waiter>`: the management segment (`State`: the counting bit set of event ids, a notification
//! state machine and a `Mgmt` value of the trigger's choosing) plus a trigger that wakes the
//! listener. `SemaphoreShmCountingBitSet` plugs in a POSIX semaphore whose timed wait spins
//! (try_wait + sched_yield, then 100 µs naps). This module plugs in a trigger of its own into the
//! same `EventImpl`, so everything else (naming, cleanup of dead nodes, event ids, the
//! notification state machine) stays iceoryx2's code:
//!
//! * `Mgmt` is a [`WakeWord`]: `pending` (0/1, the futex word) and `sleepers`;
//! * the notifier sets `pending` to 1 and calls `FUTEX_WAKE` only when it turned 0 into 1 while a
//!   listener sleeps (as glibc's `sem_post` skips the wake without waiters);
//! * the listener takes `pending` (swap to 0) or sleeps in `futex_waitv` on two words, `pending`
//!   and the process's count of termination requests (`sys::stop_word`), with an absolute
//!   CLOCK_MONOTONIC timeout: one system call per sleep, no timer to arm or disarm. A stop request
//!   changes the count and wakes it, so the wait ends however close to the sleep the request
//!   landed and whichever thread took the signal (each listener's wait ends once per request).
//!   A signal handler installed without SA_RESTART also ends the sleep with EINTR. On a kernel
//!   without `futex_waitv` (before Linux 5.16) the sleep is `FUTEX_WAIT_BITSET` on `pending`
//!   alone, cut into slices of `STOP_SLICE_NS` after each of which the count is looked at again.
//!
//! The event's word is a shared (not `FUTEX_PRIVATE_FLAG`) futex: notifier and listener live in
//! different processes and map the segment at different addresses. The count is private.

use core::fmt::Debug;
use core::marker::PhantomData;
use core::mem::MaybeUninit;
use core::num::NonZeroU32;
use core::ptr::NonNull;
use core::sync::atomic::Ordering::{Relaxed, SeqCst};
use core::sync::atomic::{AtomicBool, AtomicU32 as LocalU32};
use core::time::Duration;

use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_concurrency::atomic::AtomicU32;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_cal::dynamic_storage::{DynamicStorage, posix_shared_memory};
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    FileName, ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError, Path,
};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};
use rustix::io::Errno;
use rustix::thread::futex;
use rustix::time::{ClockId, Timespec, clock_gettime};

use super::sys;

/// The event of `FutexIpc` (kind.rs): iceoryx2-cal's shared-memory event with the counting bit
/// set of `SemaphoreShmCountingBitSet` and a futex trigger.
pub type FutexShmCountingBitSet = EventImpl<
    RelocatableCountingBitSet,
    WakeWord,
    Storage,
    FutexNotifier<RelocatableCountingBitSet, Storage>,
    FutexWaiter<RelocatableCountingBitSet, Storage>,
>;

/// The management segment of one listener (as for the semaphore event).
pub type Storage = posix_shared_memory::Storage<State<RelocatableCountingBitSet, WakeWord>>;

/// The trigger's part of the management segment.
#[derive(Debug, ZeroCopySend)]
#[repr(C)]
pub struct WakeWord {
    /// 1: notified since the listener last looked. The futex word.
    pending: AtomicU32,
    /// Listener threads between announcing a sleep and returning from it; notifiers skip the
    /// wake-up system call while it is 0.
    sleepers: AtomicU32,
}

/// Wakes a listener that sleeps in `FUTEX_WAIT_BITSET` with any bitset.
const MATCH_ANY: NonZeroU32 = NonZeroU32::MAX;

/// A shared futex: the word lies in memory that several processes map.
const SHARED: futex::Flags = futex::Flags::empty();

/// The notifier's end of the trigger.
#[derive(Debug)]
pub struct FutexNotifier<E, S> {
    word: WordRef,
    _marker: PhantomData<fn() -> (E, S)>,
}

/// The listener's end of the trigger.
#[derive(Debug)]
pub struct FutexWaiter<E, S> {
    word: WordRef,
    /// The count of termination requests (`sys::stop_word`) this listener's waits last saw: a
    /// wait that finds it grown returns at once, interrupted, and takes the new count, so each
    /// request ends one wait (not every wait after it).
    stops_seen: LocalU32,
    _marker: PhantomData<fn() -> (E, S)>,
}

/// Whether `futex_waitv` (Linux 5.16) is there: cleared at its first ENOSYS.
static WAITV: AtomicBool = AtomicBool::new(true);

/// Without `futex_waitv`, how long one sleep lasts at most before the count of termination
/// requests is looked at again, ns: how late, at worst, a request that lands just before a sleep
/// is seen there. A sleeper wakes 20 times a second at most for it.
pub const STOP_SLICE_NS: u64 = 50_000_000;

/// Makes every later wait of this process sleep as on a kernel without `futex_waitv`: for the
/// tests of that path.
#[doc(hidden)]
pub fn without_futex_waitv() {
    WAITV.store(false, Relaxed);
}

/// The `WakeWord` in the management segment of the iceoryx2-cal `Handle` (notifier) or
/// `Waiter` (listener) that owns the trigger end holding this. Both declare the trigger end
/// before the `Storage` that maps the segment, so it is dropped before the segment is unmapped.
/// Should their builder fail after making the trigger end, it is dropped unused (neither end
/// implements `Drop`).
#[derive(Debug)]
struct WordRef(NonNull<WakeWord>);

// SAFETY: a `WakeWord` is two atomics, made for access from any thread (and process); the
// pointer itself is only read through `get`.
unsafe impl Send for WordRef {}
// SAFETY: as above; `get` hands out shared references only.
unsafe impl Sync for WordRef {}

impl WordRef {
    fn get(&self) -> &WakeWord {
        // SAFETY: the pointer came from a reference into the management segment (`open`,
        // `create`) and is only used by the trigger end while its owner keeps the segment
        // mapped (see the type's comment); the word is never accessed mutably after `create`.
        unsafe { self.0.as_ref() }
    }
}

impl<E, S> Abandonable for FutexNotifier<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E, S> Abandonable for FutexWaiter<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, S: DynamicStorage<State<E, WakeWord>>> HandlerInterface<E, WakeWord, S>
    for FutexNotifier<E, S>
{
    fn open(_: &FileName, _: &Configuration, mgmt: &WakeWord) -> Result<Self, NotifierOpenError> {
        Ok(Self {
            // `mgmt` is `storage.get().handle` of the `Handle` being opened (iceoryx2-cal
            // event/common.rs, `HandleBuilder::open`), which will own this value.
            word: WordRef(NonNull::from(mgmt)),
            _marker: PhantomData,
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        // SeqCst pairs with the listener's `sleepers` increment: either the listener sees
        // `pending == 1` before it sleeps (the kernel compares the word under its lock), or this
        // load sees the sleeper and wakes it.
        let w = self.word.get();
        if w.pending.swap(1, SeqCst) == 0 && w.sleepers.load(SeqCst) != 0 {
            futex::wake(&w.pending, SHARED, i32::MAX as u32)
                .map_err(|_| NotifierNotifyError::InternalFailure)?;
        }
        Ok(())
    }
}

impl<E: EventState, S: DynamicStorage<State<E, WakeWord>>> WaiterInterface<E, WakeWord, S>
    for FutexWaiter<E, S>
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(_: &FileName, _: &Configuration) -> Result<bool, NamedConceptRemoveError> {
        // Nothing outside the management segment, which iceoryx2-cal removes.
        Ok(true)
    }

    fn remove_path_hint(_: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _: &FileName,
        _: &Configuration,
        mgmt: &mut MaybeUninit<WakeWord>,
    ) -> Result<Self, ListenerCreateError> {
        let word = mgmt.write(WakeWord {
            pending: AtomicU32::new(0),
            sleepers: AtomicU32::new(0),
        });
        Ok(Self {
            // `mgmt` is `handle` of the `State` being initialised in the segment of the `Waiter`
            // under construction (iceoryx2-cal event/common.rs, `WaiterBuilder::create`), which
            // will own this value.
            word: WordRef(NonNull::from(&*word)),
            // None seen: a request that came before the listener ends its first wait (whose
            // caller then finds the flag set).
            stops_seen: LocalU32::new(0),
            _marker: PhantomData,
        })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.word.get().pending.store(0, SeqCst);
        Ok(())
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        self.word.get().pending.store(0, SeqCst);
        Ok(())
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.sleep(None)
    }

    /// Sleeps until notified or `timeout` from now; iceoryx2's API is relative, the sleep is
    /// absolute, so a spurious wake-up or a retry never stretches it.
    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        let deadline =
            monotonic_ns().saturating_add(timeout.as_nanos().min(u64::MAX as u128) as u64);
        self.sleep(Some(deadline))
    }
}

impl<E, S> FutexWaiter<E, S> {
    /// Takes the notification or sleeps until one comes, CLOCK_MONOTONIC passes `deadline_ns`
    /// (`None`: never), a termination request this listener has not answered yet comes (or came)
    /// or a signal handler runs. Ok on a notification and on the deadline alike (iceoryx2 tells
    /// them apart by the number of events drained); `InterruptSignal` on the rest.
    fn sleep(&self, deadline_ns: Option<u64>) -> Result<(), ListenerWaitError> {
        let w = self.word.get();
        let stop = sys::stop_word();
        loop {
            if w.pending.swap(0, SeqCst) != 0 {
                return Ok(());
            }
            // A request since this listener's last interrupted wait, however close to the sleep
            // it landed: the caller is to look at the flag.
            let stops = stop.load(SeqCst);
            if stops != self.stops_seen.swap(stops, Relaxed) {
                return Err(ListenerWaitError::InterruptSignal);
            }
            w.sleepers.fetch_add(1, SeqCst);
            let r = sleep_on(&w.pending, stop, stops, deadline_ns);
            w.sleepers.fetch_sub(1, SeqCst);
            match r {
                // Woken (by a notification or a request), a word was no longer what the sleep
                // expected, a slice ended, or spuriously: look again.
                Ok(()) | Err(Errno::AGAIN) => continue,
                Err(Errno::TIMEDOUT) => return Ok(()),
                Err(Errno::INTR) => {
                    self.stops_seen.store(stop.load(SeqCst), Relaxed);
                    return Err(ListenerWaitError::InterruptSignal);
                }
                Err(_) => return Err(ListenerWaitError::InternalFailure),
            }
        }
    }
}

/// One sleep while `pending` is 0 and `stop` is `stops`, until CLOCK_MONOTONIC `deadline_ns`
/// (`None`: none). The kernel compares both words under its lock before it sleeps, so a
/// notification or a termination request that changed either is never slept through (without
/// `futex_waitv` it compares `pending` only, and the sleep lasts a slice at most). `TIMEDOUT`
/// only once the deadline has passed.
fn sleep_on(
    pending: &AtomicU32,
    stop: &LocalU32,
    stops: u32,
    deadline_ns: Option<u64>,
) -> Result<(), Errno> {
    if WAITV.load(Relaxed) {
        let mut waits = [futex::Wait::new(), futex::Wait::new()];
        waits[0].val = 0;
        waits[0].uaddr = futex::WaitPtr::new(pending.as_ptr().cast());
        waits[0].flags = futex::WaitFlags::SIZE_U32;
        waits[1].val = u64::from(stops);
        waits[1].uaddr = futex::WaitPtr::new(stop.as_ptr().cast());
        waits[1].flags = futex::WaitFlags::SIZE_U32 | futex::WaitFlags::PRIVATE;
        // The timeout is absolute, on the clock named.
        let timeout = deadline_ns.map(timespec);
        match futex::waitv(
            &waits,
            futex::WaitvFlags::empty(),
            timeout.as_ref(),
            ClockId::Monotonic,
        ) {
            Err(Errno::NOSYS) => WAITV.store(false, Relaxed),
            r => return r.map(|_| ()),
        }
    }
    // One word only: the sleep ends within a slice, and the caller looks at the count again.
    let slice_end = monotonic_ns().saturating_add(STOP_SLICE_NS);
    let (until, sliced) = match deadline_ns {
        Some(d) if d <= slice_end => (d, false),
        _ => (slice_end, true),
    };
    // FUTEX_WAIT_BITSET takes an absolute timeout, CLOCK_MONOTONIC without
    // FUTEX_CLOCK_REALTIME.
    match futex::wait_bitset(pending, SHARED, 0, Some(&timespec(until)), MATCH_ANY) {
        Err(Errno::TIMEDOUT) if sliced => Ok(()),
        r => r,
    }
}

/// CLOCK_MONOTONIC, ns.
pub fn monotonic_ns() -> u64 {
    let t = clock_gettime(ClockId::Monotonic);
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

fn timespec(ns: u64) -> Timespec {
    Timespec {
        tv_sec: (ns / 1_000_000_000) as i64,
        tv_nsec: (ns % 1_000_000_000) as i64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::SemanticString;
    use iceoryx2_cal::event::{
        Event, EventId, Listener, ListenerBuilder, NamedConceptBuilder, Notifier, NotifierBuilder,
    };
    use std::time::Instant;

    type Ev = FutexShmCountingBitSet;

    fn name(test: &str) -> FileName {
        FileName::new(format!("protowait_{test}_{}", std::process::id()).as_bytes()).unwrap()
    }

    #[test]
    fn a_notification_before_the_wait_ends_it_at_once() {
        let n = name("before");
        let listener = <Ev as Event<_>>::ListenerBuilder::new(&n).create().unwrap();
        let notifier = <Ev as Event<_>>::NotifierBuilder::new(&n).open().unwrap();
        notifier.notify(EventId::new(0)).unwrap();
        // Had the wait missed the pending notification, it would sleep the minute out and
        // drain nothing.
        assert_eq!(
            listener
                .timed_wait(|_| {}, Duration::from_secs(60))
                .unwrap(),
            1
        );
        // Consumed: the next wait times out.
        assert_eq!(
            listener
                .timed_wait(|_| {}, Duration::from_micros(300))
                .unwrap(),
            0
        );
    }

    #[test]
    fn a_timed_wait_ends_at_its_deadline() {
        let n = name("deadline");
        let listener = <Ev as Event<_>>::ListenerBuilder::new(&n).create().unwrap();
        for _ in 0..20 {
            let t = Instant::now();
            assert_eq!(
                listener
                    .timed_wait(|_| {}, Duration::from_micros(300))
                    .unwrap(),
                0
            );
            // Never before its deadline. (How soon after it is a benchmark's business; this
            // bound only catches a wait that never ends.)
            let e = t.elapsed();
            assert!(e >= Duration::from_micros(300), "{e:?}");
            assert!(e < Duration::from_secs(10), "{e:?}");
        }
    }

    #[test]
    fn a_notification_wakes_a_sleeping_listener() {
        let n = name("wake");
        let listener = <Ev as Event<_>>::ListenerBuilder::new(&n).create().unwrap();
        let notifier = <Ev as Event<_>>::NotifierBuilder::new(&n).open().unwrap();
        let t = Instant::now();
        std::thread::scope(|s| {
            s.spawn(|| {
                std::thread::sleep(Duration::from_millis(20));
                notifier.notify(EventId::new(3)).unwrap();
            });
            let mut ids = vec![];
            assert_eq!(listener.blocking_wait(|a| ids.push(a.id)).unwrap(), 1);
            assert_eq!(ids, [EventId::new(3)]);
        });
        assert!(t.elapsed() >= Duration::from_millis(20));
    }
}
