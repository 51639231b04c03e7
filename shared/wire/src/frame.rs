//! One frame on the wire (docs/sites.md §2): a fixed 40-byte little-endian header, then the payload
//! bytes exactly as the iceoryx2 sample holds them (`#[repr(C)]`, `Pod`). Encoding writes into
//! the caller's buffer and decoding reads out of it: nothing allocates on the sample path.
//!
//! Every way a frame can be refused is a `DecodeError` variant, which the caller counts in a
//! `Rejections` (the `rejected` figure of `summary.json`'s `link`).

use core::marker::PhantomData;

use bytemuck::Pod;

/// The first four bytes of every frame, `b"TLOP"`: tells a teleop frame from anything else that
/// reaches the socket.
pub const MAGIC: [u8; 4] = *b"TLOP";

/// The version of this header's layout and meaning. A change to the header (not to a payload:
/// that is the layout hash's job) increments it.
pub const FORMAT_VERSION: u16 = 1;

/// Bytes before the payload. A multiple of 8, so that the payload's `f64`s are aligned wherever
/// the frame buffer is.
pub const HEADER_LEN: usize = 40;

/// The header's fields, in wire order (offsets in bytes, all little-endian):
///
/// | offset | size | field |
/// | --- | --- | --- |
/// | 0 | 4 | magic `b"TLOP"` |
/// | 4 | 2 | format version |
/// | 6 | 2 | reserved, 0 (ignored on receipt) |
/// | 8 | 8 | layout hash of the payload type |
/// | 16 | 8 | stream: the channel's stable id from the topology |
/// | 24 | 8 | sequence number, per stream from 0 |
/// | 32 | 8 | sender's CLOCK_MONOTONIC at sending, ns |
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WireHeader {
    /// Format version.
    pub version: u16,
    /// Layout hash of the payload type (`layout_hash!`).
    pub layout: u64,
    /// The channel's stable id (`ChannelSpec::stream`).
    pub stream: u64,
    /// Sequence number.
    pub seq: u64,
    /// Sender's CLOCK_MONOTONIC at sending, ns (in the sender's clock: convert with the offset).
    pub send_ns: u64,
}

fn u16_at(buf: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([buf[at], buf[at + 1]])
}

fn u64_at(buf: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&buf[at..at + 8]);
    u64::from_le_bytes(b)
}

impl WireHeader {
    /// Writes the header into `buf[..HEADER_LEN]` (the caller checked the length).
    fn write(&self, buf: &mut [u8]) {
        buf[0..4].copy_from_slice(&MAGIC);
        buf[4..6].copy_from_slice(&self.version.to_le_bytes());
        buf[6..8].copy_from_slice(&0u16.to_le_bytes());
        buf[8..16].copy_from_slice(&self.layout.to_le_bytes());
        buf[16..24].copy_from_slice(&self.stream.to_le_bytes());
        buf[24..32].copy_from_slice(&self.seq.to_le_bytes());
        buf[32..40].copy_from_slice(&self.send_ns.to_le_bytes());
    }

    /// Reads and checks a frame's header (length, magic, version) without knowing its payload
    /// type: lets a receiver route a frame by `stream` before decoding it.
    pub fn read(buf: &[u8]) -> Result<WireHeader, DecodeError> {
        if buf.len() < HEADER_LEN {
            return Err(DecodeError::Short {
                needed: HEADER_LEN,
                got: buf.len(),
            });
        }
        let magic = [buf[0], buf[1], buf[2], buf[3]];
        if magic != MAGIC {
            return Err(DecodeError::BadMagic { got: magic });
        }
        let version = u16_at(buf, 4);
        if version != FORMAT_VERSION {
            return Err(DecodeError::Version {
                got: version,
                expected: FORMAT_VERSION,
            });
        }
        Ok(WireHeader {
            version,
            layout: u64_at(buf, 8),
            stream: u64_at(buf, 16),
            seq: u64_at(buf, 24),
            send_ns: u64_at(buf, 32),
        })
    }
}

/// What a stream carries and how it is named on the wire: its payload type, the type's layout
/// hash and the channel's stable id. Both sites build it from the same topology entry.
#[derive(Debug)]
pub struct Stream<T> {
    /// The channel's stable id (`ChannelSpec::stream`).
    pub id: u64,
    /// `layout_hash!` of `T`.
    pub layout: u64,
    payload: PhantomData<fn() -> T>,
}

impl<T> Clone for Stream<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Stream<T> {}

impl<T: Pod> Stream<T> {
    /// The stream `id` carrying `T`, whose layout hash is `layout`.
    pub const fn new(id: u64, layout: u64) -> Self {
        Stream {
            id,
            layout,
            payload: PhantomData,
        }
    }

    /// Bytes of one frame of this stream.
    pub const fn frame_len(&self) -> usize {
        HEADER_LEN + core::mem::size_of::<T>()
    }
}

/// The caller's buffer cannot hold the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a frame of {needed} bytes does not fit a buffer of {got}")]
pub struct EncodeError {
    /// Bytes the frame takes.
    pub needed: usize,
    /// Bytes the buffer has.
    pub got: usize,
}

/// Writes one frame of `stream` into `buf` and returns its length: `buf[..len]` is what goes on
/// the wire.
pub fn encode<T: Pod>(
    stream: &Stream<T>,
    seq: u64,
    send_ns: u64,
    payload: &T,
    buf: &mut [u8],
) -> Result<usize, EncodeError> {
    let len = stream.frame_len();
    if buf.len() < len {
        return Err(EncodeError {
            needed: len,
            got: buf.len(),
        });
    }
    WireHeader {
        version: FORMAT_VERSION,
        layout: stream.layout,
        stream: stream.id,
        seq,
        send_ns,
    }
    .write(buf);
    buf[HEADER_LEN..len].copy_from_slice(bytemuck::bytes_of(payload));
    Ok(len)
}

/// A decoded frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame<T> {
    /// Sequence number.
    pub seq: u64,
    /// Sender's CLOCK_MONOTONIC at sending, ns, in the sender's clock.
    pub send_ns: u64,
    /// The payload, bit for bit as sent.
    pub payload: T,
}

/// Why a received frame was refused. Each is counted (`Rejections`), none is fatal: a link keeps
/// receiving after any of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Fewer bytes than a header, or than the header and this stream's payload.
    #[error("frame too short: {got} bytes, {needed} needed")]
    Short {
        /// Bytes needed.
        needed: usize,
        /// Bytes received.
        got: usize,
    },
    /// More bytes than the header and this stream's payload.
    #[error("frame too long: {got} bytes, {expected} expected")]
    Long {
        /// Bytes of a frame of this stream.
        expected: usize,
        /// Bytes received.
        got: usize,
    },
    /// Not a teleop frame.
    #[error("not a teleop frame (magic {got:02x?})")]
    BadMagic {
        /// The first four bytes.
        got: [u8; 4],
    },
    /// A teleop frame of another format version: the peer runs another build.
    #[error("wire format version {got}, this build speaks {expected}")]
    Version {
        /// The frame's version.
        got: u16,
        /// Ours.
        expected: u16,
    },
    /// The payload type's layout differs: the peer was built from another payload struct.
    #[error("payload layout {got:#018x}, this build expects {expected:#018x}")]
    Layout {
        /// The frame's layout hash.
        got: u64,
        /// Ours.
        expected: u64,
    },
    /// A frame of another channel reached this stream's receiver.
    #[error("frame of stream {got} on stream {expected}")]
    Channel {
        /// The frame's stream id.
        got: u64,
        /// This receiver's.
        expected: u64,
    },
}

/// Decodes one frame of `stream` from exactly `buf` (a whole datagram or message).
///
/// Checks in order: length of the header, magic, version, layout, stream, length of the frame;
/// the first that fails is the error.
pub fn decode<T: Pod>(stream: &Stream<T>, buf: &[u8]) -> Result<Frame<T>, DecodeError> {
    let header = WireHeader::read(buf)?;
    if header.layout != stream.layout {
        return Err(DecodeError::Layout {
            got: header.layout,
            expected: stream.layout,
        });
    }
    if header.stream != stream.id {
        return Err(DecodeError::Channel {
            got: header.stream,
            expected: stream.id,
        });
    }
    let len = stream.frame_len();
    if buf.len() < len {
        return Err(DecodeError::Short {
            needed: len,
            got: buf.len(),
        });
    }
    if buf.len() > len {
        return Err(DecodeError::Long {
            expected: len,
            got: buf.len(),
        });
    }
    Ok(Frame {
        seq: header.seq,
        send_ns: header.send_ns,
        // The buffer need not be aligned for `T`: read it by copy.
        payload: bytemuck::pod_read_unaligned(&buf[HEADER_LEN..len]),
    })
}

/// One stream's sending side: numbers its frames from 0.
#[derive(Debug, Clone, Copy)]
pub struct Sender<T> {
    stream: Stream<T>,
    next_seq: u64,
}

impl<T: Pod> Sender<T> {
    /// The sender of `stream`; its first frame has sequence number 0.
    pub const fn new(stream: Stream<T>) -> Self {
        Sender {
            stream,
            next_seq: 0,
        }
    }

    /// Frames `payload` into `buf` with the next sequence number; returns the frame's length.
    /// A frame that does not fit uses no sequence number.
    pub fn encode(
        &mut self,
        payload: &T,
        send_ns: u64,
        buf: &mut [u8],
    ) -> Result<usize, EncodeError> {
        let len = encode(&self.stream, self.next_seq, send_ns, payload, buf)?;
        self.next_seq += 1;
        Ok(len)
    }

    /// Frames sent so far.
    pub fn sent(&self) -> u64 {
        self.next_seq
    }
}

/// Refused frames, by cause.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejections {
    /// `DecodeError::Short`.
    pub short: u64,
    /// `DecodeError::Long`.
    pub long: u64,
    /// `DecodeError::BadMagic`.
    pub magic: u64,
    /// `DecodeError::Version`.
    pub version: u64,
    /// `DecodeError::Layout`.
    pub layout: u64,
    /// `DecodeError::Channel`.
    pub channel: u64,
}

impl Rejections {
    /// Counts one refusal.
    pub fn count(&mut self, error: &DecodeError) {
        let counter = match error {
            DecodeError::Short { .. } => &mut self.short,
            DecodeError::Long { .. } => &mut self.long,
            DecodeError::BadMagic { .. } => &mut self.magic,
            DecodeError::Version { .. } => &mut self.version,
            DecodeError::Layout { .. } => &mut self.layout,
            DecodeError::Channel { .. } => &mut self.channel,
        };
        *counter += 1;
    }

    /// All refusals.
    pub fn total(&self) -> u64 {
        self.short + self.long + self.magic + self.version + self.layout + self.channel
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::{Pod, Zeroable};
    use proptest::prelude::*;

    #[repr(C)]
    #[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
    struct Sample {
        tick: u64,
        x: [f64; 3],
        flags: u32,
        reserved: u32,
    }

    const LAYOUT: u64 = crate::layout_hash!(Sample as "test::Sample" {
        tick: u64, x: [f64; 3], flags: u32, reserved: u32
    });
    const STREAM: Stream<Sample> = Stream::new(4, LAYOUT);

    fn sample() -> Sample {
        Sample {
            tick: 7,
            x: [1.5, -2.25, f64::MIN_POSITIVE],
            flags: 2,
            reserved: 0,
        }
    }

    fn framed() -> Vec<u8> {
        let mut buf = vec![0u8; STREAM.frame_len()];
        let len = encode(&STREAM, 9, 123_456_789, &sample(), &mut buf).unwrap();
        assert_eq!(len, HEADER_LEN + 40);
        buf
    }

    #[test]
    fn a_frame_decodes_to_what_was_encoded() {
        let frame = decode(&STREAM, &framed()).unwrap();
        assert_eq!(
            frame,
            Frame {
                seq: 9,
                send_ns: 123_456_789,
                payload: sample()
            }
        );
    }

    #[test]
    fn the_header_is_little_endian_at_the_documented_offsets() {
        let buf = framed();
        assert_eq!(&buf[0..4], b"TLOP");
        assert_eq!(&buf[4..6], &[1, 0]);
        assert_eq!(&buf[6..8], &[0, 0]);
        assert_eq!(buf[8..16], LAYOUT.to_le_bytes());
        assert_eq!(buf[16..24], 4u64.to_le_bytes());
        assert_eq!(buf[24..32], 9u64.to_le_bytes());
        assert_eq!(buf[32..40], 123_456_789u64.to_le_bytes());
        // The payload exactly as it lies in memory.
        assert_eq!(&buf[40..], bytemuck::bytes_of(&sample()));
    }

    #[test]
    fn an_unaligned_buffer_decodes_too() {
        let mut shifted = vec![0u8; STREAM.frame_len() + 1];
        shifted[1..].copy_from_slice(&framed());
        assert_eq!(decode(&STREAM, &shifted[1..]).unwrap().payload, sample());
    }

    #[test]
    fn a_buffer_too_small_is_refused_and_uses_no_sequence_number() {
        let mut sender = Sender::new(STREAM);
        let mut small = [0u8; 60];
        assert_eq!(
            sender.encode(&sample(), 0, &mut small),
            Err(EncodeError {
                needed: 80,
                got: 60
            })
        );
        assert_eq!(sender.sent(), 0);
        let mut buf = [0u8; 128];
        let len = sender.encode(&sample(), 0, &mut buf).unwrap();
        assert_eq!(decode(&STREAM, &buf[..len]).unwrap().seq, 0);
        let len = sender.encode(&sample(), 0, &mut buf).unwrap();
        assert_eq!(decode(&STREAM, &buf[..len]).unwrap().seq, 1);
        assert_eq!(sender.sent(), 2);
    }

    #[test]
    fn short_frames_are_refused() {
        let buf = framed();
        assert_eq!(
            decode(&STREAM, &buf[..10]),
            Err(DecodeError::Short {
                needed: HEADER_LEN,
                got: 10
            })
        );
        assert_eq!(
            decode(&STREAM, &buf[..buf.len() - 1]),
            Err(DecodeError::Short {
                needed: 80,
                got: 79
            })
        );
        assert_eq!(
            decode(&STREAM, &[]),
            Err(DecodeError::Short {
                needed: HEADER_LEN,
                got: 0
            })
        );
    }

    #[test]
    fn long_frames_are_refused() {
        let mut buf = framed();
        buf.push(0);
        assert_eq!(
            decode(&STREAM, &buf),
            Err(DecodeError::Long {
                expected: 80,
                got: 81
            })
        );
    }

    #[test]
    fn bad_magic_is_refused() {
        let mut buf = framed();
        buf[0] = b'X';
        assert_eq!(
            decode(&STREAM, &buf),
            Err(DecodeError::BadMagic { got: *b"XLOP" })
        );
    }

    #[test]
    fn another_version_is_refused() {
        let mut buf = framed();
        buf[4..6].copy_from_slice(&2u16.to_le_bytes());
        assert_eq!(
            decode(&STREAM, &buf),
            Err(DecodeError::Version {
                got: 2,
                expected: 1
            })
        );
    }

    #[test]
    fn another_layout_is_refused() {
        let other = Stream::<Sample>::new(4, LAYOUT ^ 1);
        assert_eq!(
            decode(&other, &framed()),
            Err(DecodeError::Layout {
                got: LAYOUT,
                expected: LAYOUT ^ 1
            })
        );
    }

    #[test]
    fn another_channel_is_refused() {
        let other = Stream::<Sample>::new(5, LAYOUT);
        assert_eq!(
            decode(&other, &framed()),
            Err(DecodeError::Channel {
                got: 4,
                expected: 5
            })
        );
    }

    #[test]
    fn rejections_count_each_cause() {
        let mut r = Rejections::default();
        let good = framed();
        let mut bad_magic = good.clone();
        bad_magic[1] = 0;
        let mut bad_version = good.clone();
        bad_version[4] = 9;
        let mut long = good.clone();
        long.push(1);
        let inputs: [&[u8]; 6] = [&good[..3], &long, &bad_magic, &bad_version, &good, &good];
        let streams = [
            STREAM,
            STREAM,
            STREAM,
            STREAM,
            Stream::new(4, 0),
            Stream::new(0, LAYOUT),
        ];
        for (buf, stream) in inputs.iter().zip(&streams) {
            r.count(&decode(stream, buf).unwrap_err());
        }
        assert_eq!(
            r,
            Rejections {
                short: 1,
                long: 1,
                magic: 1,
                version: 1,
                layout: 1,
                channel: 1
            }
        );
        assert_eq!(r.total(), 6);
    }

    #[test]
    fn the_header_alone_routes_a_frame() {
        let h = WireHeader::read(&framed()).unwrap();
        assert_eq!((h.stream, h.seq, h.layout), (4, 9, LAYOUT));
    }

    proptest! {
        #[test]
        fn any_payload_round_trips_bit_for_bit(
            tick: u64,
            bits in proptest::array::uniform3(any::<u64>()),
            flags: u32,
            reserved: u32,
            seq: u64,
            send_ns: u64,
            stream: u64,
            layout: u64,
        ) {
            // Any bit pattern, NaNs included: compare bytes, not floats.
            let s = Sample { tick, x: bits.map(f64::from_bits), flags, reserved };
            let st = Stream::<Sample>::new(stream, layout);
            let mut buf = [0u8; 100];
            let len = encode(&st, seq, send_ns, &s, &mut buf).unwrap();
            let f = decode(&st, &buf[..len]).unwrap();
            prop_assert_eq!(f.seq, seq);
            prop_assert_eq!(f.send_ns, send_ns);
            prop_assert_eq!(bytemuck::bytes_of(&f.payload), bytemuck::bytes_of(&s));
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..120)) {
            let _ = decode(&STREAM, &bytes);
        }
    }
}
