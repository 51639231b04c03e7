//! The transport of docs/runtime.md §1: one iceoryx2 publish-subscribe service per channel
//! of the topology, fixed-size payloads, an event per channel so that subscribers sleep until
//! data arrives; and, in `sys`, every system call of the workspace (clocks, signals, processes).
//!
//! Only the process drivers use this; the model and the controllers know nothing of it.

pub mod clock;
#[allow(unsafe_code)] // the futex word shared between processes, as iceoryx2's event traits require
pub mod futex_event;
pub mod kind;
#[allow(unsafe_code)]
// iceoryx2's `type_name`, unsafe to implement, called as the derive declares it
pub mod payload;
pub mod pin;
#[allow(unsafe_code)] // a loaned sample written in full before `assume_init`
pub mod port;
pub mod service;
pub mod shutdown;
pub mod stale;
#[allow(unsafe_code)] // the system calls nix and rustix do not wrap, each with its SAFETY note
pub mod sys;

use std::fmt;

/// An iceoryx2 operation that failed, with what was being done.
#[derive(Debug, Clone)]
pub struct ChannelError {
    /// What was being done.
    pub what: String,
    /// iceoryx2's account.
    pub detail: String,
}

impl ChannelError {
    /// Wraps an iceoryx2 error.
    pub fn new(what: &str, detail: impl fmt::Debug) -> Self {
        ChannelError {
            what: what.to_string(),
            detail: format!("{detail:?}"),
        }
    }
}

impl fmt::Display for ChannelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.what, self.detail)
    }
}

impl std::error::Error for ChannelError {}
