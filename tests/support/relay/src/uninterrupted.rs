//! Receives on a UDP socket with a read timeout, again when the call was interrupted: Linux does
//! not restart such a receive after the process was stopped and resumed (signal(7), "Interruption
//! of system calls … by stop signals"), which a shared CI machine does to a test now and then.
//! For the tests that talk through the relay.

use std::io::{ErrorKind, Result};
use std::net::{SocketAddr, UdpSocket};

/// `socket.recv(buf)`, retried on `EINTR`.
pub fn recv(socket: &UdpSocket, buf: &mut [u8]) -> Result<usize> {
    loop {
        match socket.recv(buf) {
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

/// `socket.recv_from(buf)`, retried on `EINTR`.
pub fn recv_from(socket: &UdpSocket, buf: &mut [u8]) -> Result<(usize, SocketAddr)> {
    loop {
        match socket.recv_from(buf) {
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}
