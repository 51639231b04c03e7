//! The wire format between two sites (docs/sites.md §2): a payload's bytes exactly as the iceoryx2
//! sample holds them, behind a fixed header (magic, version, layout hash, stream, sequence, send
//! time); the receiver's sequence tracking; and the four-timestamp clock offset estimator.
//!
//! Pure and allocation-free on the sample path: the `link` process owns the sockets and the
//! iceoryx2 ports and calls into this crate to frame, check and count.

#![deny(missing_docs)]

// The payload is copied byte for byte and the format is little-endian: a big-endian host would
// need a byte swap per field, which nothing here does.
#[cfg(target_endian = "big")]
compile_error!(
    "teleop-wire frames payloads as they lie in memory and supports little-endian targets only"
);

pub mod clock;
pub mod frame;
pub mod layout;
pub mod receiver;
pub mod sequence;

pub use frame::{
    DecodeError, EncodeError, FORMAT_VERSION, Frame, HEADER_LEN, MAGIC, Rejections, Sender, Stream,
    WireHeader, decode, encode,
};
pub use receiver::{Received, Receiver};
pub use sequence::{Arrival, Sequence};
