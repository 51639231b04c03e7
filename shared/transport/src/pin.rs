//! Publisher pinning: each channel's subscribers take samples only from the publisher announced
//! for it. A role announces its publishers' ids in its ready word; the supervisor keeps the
//! table and hands it out in every start sample; a role keeps the latest table it has seen on its
//! board of announcements, which its pinned inboxes consult.
//!
//! The board is looked at again only when a sample's publisher does not match: a restarted
//! role's new publisher is announced in the very start sample that starts it, so by the time its
//! first sample can arrive that start sample is in the board's inbox (the supervisor sent it
//! before the restarted role could publish). Looking again is a non-blocking receive: no
//! allocation, no lock, no logging on the 1 kHz path. Until it looks again, the previously
//! announced publisher's samples are still taken; in a restart that publisher is dead.

use std::cell::RefCell;
use std::rc::Rc;

use super::payload::{Pins, StartSample, publisher_id_value};
use super::port::Inbox;

/// A role's announcements, shared by its pinned inboxes (one thread: `Rc<RefCell<_>>`, which
/// takes no lock).
pub type Board = Rc<RefCell<Announcements>>;

/// The latest table of announced publishers a role has seen, and the subscriber on
/// `supervisor/start` that brings newer ones.
pub struct Announcements {
    start: Inbox<StartSample>,
    pins: Pins,
}

impl Announcements {
    /// A board holding `pins` (from the role's own start sample), kept up to date from `start`.
    pub fn board(start: Inbox<StartSample>, pins: Pins) -> Board {
        Rc::new(RefCell::new(Announcements { start, pins }))
    }

    /// The publisher announced for channel `channel` (its index in `Channel::ALL`), as iceoryx2's
    /// `u128`; 0: none.
    pub fn pin(&self, channel: usize) -> u128 {
        self.pins
            .get(channel)
            .map_or(0, |&id| publisher_id_value(id))
    }

    /// The table as it stands.
    pub fn pins(&self) -> Pins {
        self.pins
    }

    /// Takes every start sample that has arrived since (without waiting) and keeps the latest
    /// table. Whether there was one.
    pub fn refresh(&mut self) -> bool {
        let mut newer = false;
        // A transport error here leaves the table as it was: the sample then counts as foreign,
        // which is what an unverifiable publisher is.
        while let Ok(Some((start, _))) = self.start.try_receive() {
            self.pins = start.pins;
            newer = true;
        }
        newer
    }
}

/// The pid of the process that created publisher `id`: iceoryx2's system-wide ids
/// (`UniqueSystemId`, the run's service type's) hold it.
pub fn publisher_pid(id: super::payload::PublisherId) -> u32 {
    use iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
    UniqueSystemId::from(publisher_id_value(id)).pid().value() as u32
}
