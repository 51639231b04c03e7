//! The benchmark's messages: the runtime's 4-channel sample and byte blobs of fixed sizes, all
//! `#[repr(C)]` payloads for iceoryx2 and the same bytes for every other transport.
//!
//! Every message starts with the channel `Header` (tick = sequence number, `publish_ns` = send
//! time, `flags`), followed by the two echo stamps a pong carries back: the ping's send time and
//! its arrival at the ponger.

use std::fmt;
use std::mem::{offset_of, size_of};

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use teleop_transport::payload::{BilateralSample, Header, Payload};

/// Bytes of the header.
pub const HEADER_BYTES: usize = size_of::<Header>();
/// Bytes of header and echo stamps: the smallest message.
pub const STAMP_BYTES: usize = size_of::<Prefix>();

/// The start of every message, as the transports that move bytes read and write it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct Prefix {
    /// The channel header.
    pub header: Header,
    /// The echo stamps.
    pub echo: [u64; 2],
}

// The echo of every payload lies where `Prefix::echo` does, so one codec reads them all.
const _: () = assert!(offset_of!(Prefix, echo) == HEADER_BYTES && STAMP_BYTES == 56);
const _: () = assert!(offset_of!(BilateralSample, x) == HEADER_BYTES);

impl Prefix {
    /// The prefix of a message's bytes (at any alignment).
    pub fn read(bytes: &[u8]) -> Prefix {
        bytemuck::pod_read_unaligned(&bytes[..STAMP_BYTES])
    }

    /// Writes the prefix over the start of a message's bytes.
    pub fn write(&self, bytes: &mut [u8]) {
        bytes[..STAMP_BYTES].copy_from_slice(bytemuck::bytes_of(self));
    }
}

/// A payload the benchmark can send: a channel payload with room for the echo stamps.
pub trait BenchPayload: Payload {
    /// The echo stamps.
    fn echo(&self) -> [u64; 2];
    /// Sets the echo stamps.
    fn set_echo(&mut self, echo: [u64; 2]);
}

impl BenchPayload for BilateralSample {
    // The echo rides in `x` (bit patterns of u64 stamps; every bit pattern is a valid f64).
    fn echo(&self) -> [u64; 2] {
        [self.x[0].to_bits(), self.x[1].to_bits()]
    }
    fn set_echo(&mut self, echo: [u64; 2]) {
        (self.x[0], self.x[1]) = (f64::from_bits(echo[0]), f64::from_bits(echo[1]));
    }
}

macro_rules! blob {
    ($name:ident, $bytes:expr, $type_name:literal, $doc:literal) => {
        #[doc = $doc]
        #[repr(C)]
        #[derive(Debug, Clone, Copy, Pod, Zeroable, ZeroCopySend)]
        #[type_name($type_name)]
        pub struct $name {
            /// Header.
            pub header: Header,
            /// Echo stamps.
            pub echo: [u64; 2],
            /// Filler up to the size.
            pub filler: [u8; $bytes - STAMP_BYTES],
        }

        // Not derived: `Default` stops at arrays of 32.
        impl Default for $name {
            fn default() -> Self {
                Zeroable::zeroed()
            }
        }

        impl Payload for $name {
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }

        impl BenchPayload for $name {
            fn echo(&self) -> [u64; 2] {
                self.echo
            }
            fn set_echo(&mut self, echo: [u64; 2]) {
                self.echo = echo;
            }
        }

        const _: () = assert!(
            size_of::<$name>() == $bytes
                && std::mem::align_of::<$name>() == 8
                && offset_of!($name, echo) == HEADER_BYTES
        );
    };
}

blob!(Blob1K, 1024, "teleop::bench::Blob1K", "1 KiB in all.");
blob!(Blob4K, 4096, "teleop::bench::Blob4K", "4 KiB in all.");
blob!(Blob16K, 16384, "teleop::bench::Blob16K", "16 KiB in all.");
blob!(Blob64K, 65536, "teleop::bench::Blob64K", "64 KiB in all.");

/// The message sizes the benchmark knows (iceoryx2 needs a type per size).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Size {
    /// `BilateralSample`, the real 4-channel message (288 bytes).
    Bilateral,
    /// 1 KiB.
    K1,
    /// 4 KiB.
    K4,
    /// 16 KiB.
    K16,
    /// 64 KiB.
    K64,
}

impl Size {
    /// Every size, smallest first.
    pub const ALL: [Size; 5] = [Size::Bilateral, Size::K1, Size::K4, Size::K16, Size::K64];
    /// The default set: the 4-channel message, 4 KiB and 64 KiB.
    pub const DEFAULT: [Size; 3] = [Size::Bilateral, Size::K4, Size::K64];

    /// Bytes of the whole message.
    pub fn bytes(self) -> usize {
        match self {
            Size::Bilateral => size_of::<BilateralSample>(),
            Size::K1 => 1024,
            Size::K4 => 4096,
            Size::K16 => 16384,
            Size::K64 => 65536,
        }
    }

    /// The name in reports and `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Size::Bilateral => "4ch-288B",
            Size::K1 => "1KiB",
            Size::K4 => "4KiB",
            Size::K16 => "16KiB",
            Size::K64 => "64KiB",
        }
    }

    /// Parses `288`, `4ch`, `bilateral`, `1024`, `1k`, `4KiB`, `64k`, ...
    pub fn parse(s: &str) -> Result<Size, String> {
        let t = s.trim().to_ascii_lowercase();
        let t = t.trim_end_matches("ib").trim_end_matches('b');
        let found = match t {
            "4ch" | "bilateral" | "4ch-288" => Some(Size::Bilateral),
            "1k" => Some(Size::K1),
            "4k" => Some(Size::K4),
            "16k" => Some(Size::K16),
            "64k" => Some(Size::K64),
            n => n
                .parse::<usize>()
                .ok()
                .and_then(|n| Size::ALL.into_iter().find(|s| s.bytes() == n)),
        };
        found.ok_or_else(|| {
            format!(
                "unknown payload size `{s}`: one of {} (bytes), or 4ch, 1k, 4k, 16k, 64k",
                Size::ALL.map(|s| s.bytes().to_string()).join(", ")
            )
        })
    }
}

impl fmt::Display for Size {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_what_they_say() {
        assert_eq!(Size::Bilateral.bytes(), 288);
        assert_eq!(size_of::<Blob4K>(), Size::K4.bytes());
        assert_eq!(size_of::<Blob64K>(), Size::K64.bytes());
        for s in Size::ALL {
            assert_eq!(Size::parse(&s.bytes().to_string()), Ok(s));
            assert_eq!(Size::parse(s.name()), Ok(s));
        }
        assert_eq!(Size::parse("4k"), Ok(Size::K4));
        assert_eq!(Size::parse("64KiB"), Ok(Size::K64));
        assert!(Size::parse("100").is_err());
    }

    #[test]
    fn echo_stamps_round_trip_through_every_payload() {
        let echo = [1_234_567_890_123, 9_876_543_210_987];
        let mut b = BilateralSample::default();
        b.set_echo(echo);
        assert_eq!(b.echo(), echo);
        let mut k = Blob64K::default();
        k.set_echo(echo);
        assert_eq!(k.echo(), echo);
        // Read back from the bytes, as the byte transports do.
        assert_eq!(Prefix::read(bytemuck::bytes_of(&b)).echo, echo);
        assert_eq!(Prefix::read(bytemuck::bytes_of(&k)).echo, echo);
    }
}
