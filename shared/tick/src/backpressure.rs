//! Lockstep's hold on a robot: it does not begin tick `k` until the recorder is within
//! `LOCKSTEP_LEAD` ticks of it. Without it, a recorder that is descheduled while the roles run at
//! tens of kHz would see its buffer overflow and lose rows; with it, the run waits for the record.

use teleop_scenario::Mode;
use teleop_scenario::topology::RECORDED;
use teleop_transport::ChannelError;
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::RecordedSample;
use teleop_transport::port::{Inbox, WaitError};
use teleop_transport::service::{LOCKSTEP_LEAD, Session};

/// How long one wait for the recorder lasts before the robot looks again (a stop request
/// interrupts it at once).
const LOOK_AGAIN_NS: u64 = 100_000_000;

/// The recorder's progress as a robot last heard it; nothing in realtime, where a tick takes a
/// millisecond and the recorder is never the slower.
pub struct Backpressure {
    inbox: Option<Inbox<RecordedSample>>,
    recorded: u64,
}

impl Backpressure {
    /// Subscribes to `RECORDED` in lockstep.
    pub fn open(session: &Session, mode: Mode) -> Result<Self, ChannelError> {
        let inbox = match mode {
            Mode::Lockstep => Some(session.open::<RecordedSample>(RECORDED)?.subscriber(4)?),
            Mode::Realtime => None,
        };
        Ok(Backpressure { inbox, recorded: 0 })
    }

    /// Returns once tick `k` is within `LOCKSTEP_LEAD` of the recorder. A check of one number
    /// while it is; otherwise it blocks on the recorder's word.
    pub fn wait(&mut self, k: u64) -> Result<(), WaitError> {
        let Some(inbox) = &mut self.inbox else {
            return Ok(());
        };
        while k >= self.recorded + LOCKSTEP_LEAD {
            let until = monotonic_ns() + LOOK_AGAIN_NS;
            if let Some(ticks) = inbox.wait_in_place(until, |s, _| s.ticks)? {
                self.recorded = self.recorded.max(ticks);
            }
        }
        Ok(())
    }
}
