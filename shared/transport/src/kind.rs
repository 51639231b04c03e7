//! How a subscriber sleeps until its publisher wakes it: the iceoryx2 service type of a session.
//!
//! `Ipc` is iceoryx2's default: the event is a Unix datagram socket, so a wait is `ppoll` on its
//! descriptor with a nanosecond timeout (iceoryx2's own timeouts are millisecond-coarse here).
//! `SemIpc` is the same service with a POSIX semaphore (a futex) as the event: no descriptor, and
//! iceoryx2's timed wait on it spins, so a bounded wait blocks in `sem_wait` and lets a one-shot
//! per-thread POSIX timer interrupt it at the deadline.

use core::fmt::Debug;
use std::cell::Cell;
use std::sync::Once;
use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

use super::clock::{Readiness, monotonic_ns, wait_readable};

/// An iceoryx2 service type and the way its listeners wait.
pub trait Kind: iceoryx2::service::Service + 'static {
    /// A short name, for reports.
    const NAME: &'static str;

    /// Blocks until `listener` is notified (and consumes the notification), `timeout_ns` passes
    /// (`None`: never) or a signal arrives. Sleeps in the kernel.
    fn wait(listener: &Listener<Self>, timeout_ns: Option<u64>) -> Readiness;

    /// The listener's descriptor, if its event is descriptor-based (to wait on several at once).
    fn fd(listener: &Listener<Self>) -> Option<i32>;
}

/// iceoryx2's default inter-process service: socket events.
pub type Ipc = ipc::Service;

/// The service type of `teleop run` (and the default of every channel type): semaphore events.
/// `teleop bench` measured a hop through it cheaper than through socket events, at the median
/// and in the tail (README, "Latency benchmark").
pub type Runtime = SemIpc;

impl Kind for Ipc {
    const NAME: &'static str = "socket-event";

    fn wait(listener: &Listener<Self>, timeout_ns: Option<u64>) -> Readiness {
        let fd = Self::fd(listener).unwrap_or(-1);
        let r = wait_readable(&[fd], timeout_ns);
        if let Readiness::Ready(_) = r {
            let _ = listener.try_wait(|_| {});
        }
        r
    }

    fn fd(listener: &Listener<Self>) -> Option<i32> {
        // SAFETY: the descriptor stays valid while the listener lives; it is never closed here.
        Some(unsafe { listener.file_descriptor().native_handle() })
    }
}

/// iceoryx2's inter-process service with a semaphore event: every associated type as in
/// `iceoryx2::service::ipc::Service` except `Event`.
#[derive(Debug, Clone)]
pub struct SemIpc {}

impl iceoryx2::service::Service for SemIpc {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = event::SemaphoreShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<SemIpc> for SemIpc {}

impl Kind for SemIpc {
    const NAME: &'static str = "semaphore-event";

    fn wait(listener: &Listener<Self>, timeout_ns: Option<u64>) -> Readiness {
        let Some(timeout) = timeout_ns else {
            return match listener.blocking_wait(|_| {}) {
                Ok(_) => Readiness::Ready(1),
                Err(_) => Readiness::Interrupted,
            };
        };
        if listener.try_wait(|_| {}).is_ok_and(|n| n > 0) {
            return Readiness::Ready(1);
        }
        let Some(fired) = alarm::arm(monotonic_ns() + timeout) else {
            return Readiness::Interrupted;
        };
        let r = listener.blocking_wait(|_| {});
        alarm::disarm();
        match r {
            Ok(_) => Readiness::Ready(1),
            Err(_) if alarm::fired() != fired => Readiness::Timeout,
            Err(_) => Readiness::Interrupted,
        }
    }

    fn fd(_: &Listener<Self>) -> Option<i32> {
        None
    }
}

/// A one-shot per-thread timer that interrupts a blocking call with a signal at a deadline.
mod alarm {
    use super::*;

    /// Counts expirations; the handler only increments it.
    static FIRED: AtomicU64 = AtomicU64::new(0);
    static INSTALL: Once = Once::new();

    thread_local! {
        static TIMER: Cell<Option<libc::timer_t>> = const { Cell::new(None) };
    }

    extern "C" fn on_alarm(_: libc::c_int) {
        FIRED.fetch_add(1, Ordering::SeqCst);
    }

    fn signal() -> libc::c_int {
        libc::SIGRTMIN() + 4
    }

    /// Expirations so far.
    pub fn fired() -> u64 {
        FIRED.load(Ordering::SeqCst)
    }

    fn timer() -> Option<libc::timer_t> {
        INSTALL.call_once(|| {
            // SAFETY: a zeroed sigaction with a valid handler; no SA_RESTART, so a blocked
            // sem_wait returns EINTR.
            unsafe {
                let mut sa: libc::sigaction = core::mem::zeroed();
                sa.sa_sigaction = on_alarm as *const () as libc::sighandler_t;
                libc::sigemptyset(&mut sa.sa_mask);
                libc::sigaction(signal(), &sa, core::ptr::null_mut());
            }
        });
        TIMER.with(|t| {
            if t.get().is_none() {
                // SAFETY: a sigevent aimed at this thread; timer_create writes the id.
                unsafe {
                    let mut ev: libc::sigevent = core::mem::zeroed();
                    ev.sigev_notify = libc::SIGEV_THREAD_ID;
                    ev.sigev_signo = signal();
                    ev.sigev_notify_thread_id = libc::gettid();
                    let mut id: libc::timer_t = core::ptr::null_mut();
                    if libc::timer_create(libc::CLOCK_MONOTONIC, &mut ev, &mut id) == 0 {
                        t.set(Some(id));
                    }
                }
            }
            t.get()
        })
    }

    fn set(id: libc::timer_t, value_ns: u64, interval_ns: u64, flags: libc::c_int) {
        let ts = |ns: u64| libc::timespec {
            tv_sec: (ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (ns % 1_000_000_000) as libc::c_long,
        };
        let spec = libc::itimerspec {
            it_interval: ts(interval_ns),
            it_value: ts(value_ns),
        };
        // SAFETY: a timer of this thread and a valid itimerspec.
        unsafe { libc::timer_settime(id, flags, &spec, core::ptr::null_mut()) };
    }

    /// Arms the timer for the absolute CLOCK_MONOTONIC `deadline_ns`; returns the expiration
    /// count before. It repeats every 200 µs after the deadline, so that a signal that lands just
    /// before the blocking call starts only delays the timeout, never loses it.
    pub fn arm(deadline_ns: u64) -> Option<u64> {
        let id = timer()?;
        let before = fired();
        set(id, deadline_ns.max(1), 200_000, libc::TIMER_ABSTIME);
        Some(before)
    }

    /// Stops the timer.
    pub fn disarm() {
        if let Some(id) = TIMER.with(|t| t.get()) {
            set(id, 0, 0, 0);
        }
    }
}
