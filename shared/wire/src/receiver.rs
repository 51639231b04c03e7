//! One stream's receiving side, as the `link` process uses it per arriving message: decode,
//! refuse and count what does not belong, drop what is stale, hand on the rest. Its counters are
//! the per-direction figures of `summary.json`'s `link` (received, lost, reordered, rejected).

use bytemuck::Pod;

use crate::frame::{DecodeError, Frame, Rejections, Stream, decode};
use crate::sequence::{Arrival, Sequence};

/// Decodes and orders the frames of one stream.
#[derive(Debug, Clone, Copy)]
pub struct Receiver<T> {
    stream: Stream<T>,
    /// Sequence numbers of the frames that decoded.
    pub sequence: Sequence,
    /// Frames refused, by cause.
    pub rejections: Rejections,
}

/// What became of one arriving message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Received<T> {
    /// Newer than everything delivered: hand it on. `lost` frames were skipped before it.
    Deliver {
        /// The frame.
        frame: Frame<T>,
        /// Sequence numbers skipped since the previous delivery.
        lost: u64,
    },
    /// A valid frame, but not newer than the newest delivered: dropped (counted in `sequence`).
    Stale,
    /// Not a frame of this stream: refused (counted in `rejections`).
    Rejected(DecodeError),
}

impl<T: Pod> Receiver<T> {
    /// The receiver of `stream`, expecting its sequence numbers from 0.
    pub const fn new(stream: Stream<T>) -> Self {
        Receiver {
            stream,
            sequence: Sequence::new(),
            rejections: Rejections {
                short: 0,
                long: 0,
                magic: 0,
                version: 0,
                layout: 0,
                channel: 0,
            },
        }
    }

    /// Takes one message (exactly the bytes that arrived).
    pub fn receive(&mut self, bytes: &[u8]) -> Received<T> {
        match decode(&self.stream, bytes) {
            Err(e) => {
                self.rejections.count(&e);
                Received::Rejected(e)
            }
            Ok(frame) => match self.sequence.observe(frame.seq) {
                Arrival::Delivered { lost } => Received::Deliver { frame, lost },
                Arrival::Stale => Received::Stale,
            },
        }
    }

    /// Messages taken: delivered, stale and rejected.
    pub fn received(&self) -> u64 {
        self.sequence.delivered + self.sequence.stale + self.rejections.total()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Sender;

    const STREAM: Stream<[u64; 2]> = Stream::new(5, 0x1234);

    #[test]
    fn a_mixed_arrival_is_sorted_and_counted() {
        let mut sender = Sender::new(STREAM);
        let mut frames = Vec::new();
        for i in 0..6u64 {
            let mut buf = [0u8; 64];
            let len = sender.encode(&[i, i * 10], 100 + i, &mut buf).unwrap();
            frames.push(buf[..len].to_vec());
        }
        let mut receiver = Receiver::new(STREAM);
        let mut other_channel = frames[0].clone();
        other_channel[16] = 4;
        // 0, 2 (1 lost), 1 (late), 2 (duplicate), garbage, another channel, 5 (3 and 4 lost).
        let arrivals = [
            &frames[0][..],
            &frames[2],
            &frames[1],
            &frames[2],
            b"hello",
            &other_channel,
            &frames[5],
        ];
        let outcomes: Vec<Received<[u64; 2]>> =
            arrivals.iter().map(|b| receiver.receive(b)).collect();
        assert!(
            matches!(outcomes[0], Received::Deliver { lost: 0, frame } if frame.payload == [0, 0])
        );
        assert!(matches!(outcomes[1], Received::Deliver { lost: 1, frame } if frame.seq == 2));
        assert_eq!(outcomes[2], Received::Stale);
        assert_eq!(outcomes[3], Received::Stale);
        assert!(matches!(
            outcomes[4],
            Received::Rejected(DecodeError::Short { .. })
        ));
        assert_eq!(
            outcomes[5],
            Received::Rejected(DecodeError::Channel {
                got: 4,
                expected: 5
            })
        );
        assert!(
            matches!(outcomes[6], Received::Deliver { lost: 2, frame } if frame.send_ns == 105)
        );
        let s = receiver.sequence;
        assert_eq!((s.delivered, s.lost, s.stale), (3, 3, 2));
        assert_eq!(
            (receiver.rejections.short, receiver.rejections.channel),
            (1, 1)
        );
        assert_eq!(receiver.received(), 7);
    }
}
