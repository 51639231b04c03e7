//! How a subscriber sleeps until its publisher wakes it: the iceoryx2 service type of a session.
//!
//! `Ipc` is iceoryx2's default: the event is a Unix datagram socket and a wait is iceoryx2's own
//! (millisecond-coarse timeouts here); only `teleop bench` uses it, for comparison.
//! `FutexIpc` is the same service with a futex word in the event's shared management segment
//! (futex_event.rs): no descriptor; a bounded wait is one `futex_waitv` system call with an
//! absolute CLOCK_MONOTONIC deadline (no timer to arm), an unbounded one the same call without a
//! timeout. Both sleep in the kernel and return on a signal handled without SA_RESTART; a futex
//! wait also returns on every termination request (SIGINT, SIGTERM) it has not yet returned for,
//! wherever it landed (just before the sleep, on another thread), which an unbounded wait needs.
//! `Ipc`'s waits lack that, which only matters unbounded: `teleop bench` bounds every wait.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

use super::clock::{Readiness, monotonic_ns};
use super::futex_event::FutexShmCountingBitSet;

/// An iceoryx2 service type and the way its listeners wait.
pub trait Kind: iceoryx2::service::Service + 'static {
    /// A short name, for reports.
    const NAME: &'static str;

    /// Blocks until `listener` is notified (and consumes the notification), CLOCK_MONOTONIC
    /// reaches `deadline_ns` (`None`: never) or a signal handler runs; `FutexIpc` also returns
    /// `Interrupted` for a termination request that came after this listener's last
    /// `Interrupted`, even one that came before the call. Sleeps in the kernel. `Timeout` only
    /// once the deadline has passed.
    fn wait_until(listener: &Listener<Self>, deadline_ns: Option<u64>) -> Readiness;

    /// As `wait_until`, `timeout_ns` from now.
    fn wait(listener: &Listener<Self>, timeout_ns: Option<u64>) -> Readiness {
        Self::wait_until(
            listener,
            timeout_ns.map(|t| monotonic_ns().saturating_add(t)),
        )
    }
}

/// iceoryx2's default inter-process service: socket events.
pub type Ipc = ipc::Service;

/// The service type of `teleop run` (and the default of every channel type): futex events.
pub type Runtime = FutexIpc;

impl Kind for Ipc {
    const NAME: &'static str = "socket-event";

    /// iceoryx2's own waits: a socket receive, whose timeout is millisecond-coarse here. Only
    /// `teleop bench` uses this kind, to compare, and it never waits to a deadline shorter than
    /// its silence bound.
    fn wait_until(listener: &Listener<Self>, deadline_ns: Option<u64>) -> Readiness {
        wait_on(listener, deadline_ns)
    }
}

/// iceoryx2's inter-process service with a futex event: every associated type as in
/// `iceoryx2::service::ipc::Service` except `Event`.
#[derive(Debug, Clone)]
pub struct FutexIpc {}

impl iceoryx2::service::Service for FutexIpc {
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
    type Event = FutexShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<FutexIpc> for FutexIpc {}

impl Kind for FutexIpc {
    const NAME: &'static str = "futex-event";

    fn wait_until(listener: &Listener<Self>, deadline_ns: Option<u64>) -> Readiness {
        wait_on(listener, deadline_ns)
    }
}

/// iceoryx2's listener waits, to a deadline: unbounded without one, the time left with one
/// (which the futex event turns back into the absolute deadline).
fn wait_on<S: iceoryx2::service::Service>(
    listener: &Listener<S>,
    deadline_ns: Option<u64>,
) -> Readiness {
    let drained = match deadline_ns {
        None => listener.blocking_wait(|_| {}),
        Some(deadline) => match deadline.checked_sub(monotonic_ns()) {
            Some(left) if left > 0 => listener.timed_wait(|_| {}, Duration::from_nanos(left)),
            _ => listener.try_wait(|_| {}),
        },
    };
    match drained {
        Ok(n) if n > 0 => Readiness::Ready(1),
        // Nothing drained: the deadline passed, or a wake-up whose events an earlier wait
        // already took (the caller looks at its subscriber and waits again).
        Ok(_) => match deadline_ns {
            Some(deadline) if monotonic_ns() >= deadline => Readiness::Timeout,
            _ => Readiness::Ready(1),
        },
        Err(_) => Readiness::Interrupted,
    }
}
