//! The transports under test, each one small type behind one trait: the runtime's iceoryx2 path
//! and three variants of it, UDP on 127.0.0.1, a Unix datagram socket pair, a pair of pipes, and
//! two threads handing a buffer over a standard channel; with the feature `net`, zenoh over TCP
//! and over UDP on loopback (`super::net`).
//!
//! Every transport moves whole messages of one size. The pinger's end and the ponger's end of a
//! transport are the same type; which end it is only decides who creates what.

use std::io;
use std::os::fd::{AsRawFd, OwnedFd, RawFd};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use teleop_transport::clock::{Readiness, monotonic_ns, wait_readable};
use teleop_transport::kind::{Ipc, Kind, Runtime};
use teleop_transport::payload::{BilateralSample, Header};
use teleop_transport::port::{Inbox, Outbox, WaitError};
use teleop_transport::service::{Service, Session, Settings};
use teleop_transport::{shutdown, sys};

use super::payload::{BenchPayload, Blob1K, Blob4K, Blob16K, Blob64K, Prefix, Size};

/// A warm-up sample, first in a round: sent and answered, not recorded (it follows another
/// transport's round, with cold caches).
pub const FLAG_WARMUP: u32 = 1 << 8;
/// The last sample of a round: the ponger reports once it has answered it.
pub const FLAG_LAST: u32 = 1 << 9;

/// What a message carries, whatever its size.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stamp {
    /// Sequence number (the header's tick).
    pub seq: u64,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// CLOCK_MONOTONIC when the sender handed it to the transport, ns (set by `send`).
    pub sent_ns: u64,
    /// A pong's echo: the ping's `sent_ns` and its arrival at the ponger.
    pub echo: [u64; 2],
}

/// One end of a transport.
pub trait Transport {
    /// Sends a whole message carrying `stamp` (its `sent_ns` is stamped here, last).
    fn send(&mut self, stamp: &Stamp) -> Result<()>;
    /// Waits up to `timeout_ns` for the message of sequence number `seq`; returns its stamp and
    /// CLOCK_MONOTONIC at its arrival. `None`: silence, or a later message (one was lost).
    fn recv(&mut self, seq: u64, timeout_ns: u64) -> Result<Option<(Stamp, u64)>>;
    /// Waits until CLOCK_MONOTONIC `until_ns` for the other end to hear this one. Only zenoh
    /// needs it: its sessions learn of each other's subscribers after they connect, and a
    /// message sent before that is dropped, not queued.
    fn ready(&mut self, _until_ns: u64) -> Result<()> {
        Ok(())
    }
}

/// The transports, in the order reports list them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Which {
    /// `teleop run`'s path: `Outbox::publish`, `Inbox::wait_for` on the runtime's service type
    /// (futex events: one `FUTEX_WAIT_BITSET` to an absolute deadline).
    Iceoryx2,
    /// The same channel code on iceoryx2's default service type, whose event is a Unix datagram
    /// socket (iceoryx2's own waits): the runtime's path before the semaphore and futex events.
    Iceoryx2Socket,
    /// The runtime's path, polling (with `sched_yield`) for a bounded time before blocking.
    Iceoryx2Spin,
    /// The runtime's path, the message written and read where it lies in shared memory
    /// (`Outbox::publish_in_place`, `Inbox::wait_in_place`): no copy at all.
    Iceoryx2Zc,
    /// UDP on 127.0.0.1 (64 KiB goes as two datagrams: one may carry at most 65 507 bytes).
    Udp,
    /// A Unix datagram socket pair.
    Unix,
    /// Two pipes.
    Pipe,
    /// Two threads of one process, a buffer handed over a `std::sync::mpsc` channel (no copy).
    Threads,
    /// zenoh over TCP on 127.0.0.1: the project's link session (`net::config`), one publisher
    /// and one FIFO subscriber each way.
    #[cfg(feature = "net")]
    ZenohTcp,
    /// The same over zenoh's UDP link.
    #[cfg(feature = "net")]
    ZenohUdp,
}

/// The names of the zenoh transports, known to builds without them too (to say what is missing).
pub const ZENOH_NAMES: [&str; 2] = ["zenoh-tcp", "zenoh-udp"];

impl Which {
    /// Every transport on this host alone: the default set. The zenoh ones are asked for by name
    /// (they need `--features net`, and a session each side).
    pub const ALL: [Which; 8] = [
        Which::Iceoryx2,
        Which::Iceoryx2Socket,
        Which::Iceoryx2Spin,
        Which::Iceoryx2Zc,
        Which::Udp,
        Which::Unix,
        Which::Pipe,
        Which::Threads,
    ];

    /// The name in reports, `summary.json` and `--transport`.
    pub fn name(self) -> &'static str {
        match self {
            Which::Iceoryx2 => "iceoryx2",
            Which::Iceoryx2Socket => "iceoryx2-socket",
            Which::Iceoryx2Spin => "iceoryx2-spin",
            Which::Iceoryx2Zc => "iceoryx2-zc",
            Which::Udp => "udp",
            Which::Unix => "unix",
            Which::Pipe => "pipe",
            Which::Threads => "threads",
            #[cfg(feature = "net")]
            Which::ZenohTcp => ZENOH_NAMES[0],
            #[cfg(feature = "net")]
            Which::ZenohUdp => ZENOH_NAMES[1],
        }
    }

    /// The zenoh transports of this build.
    #[cfg(feature = "net")]
    pub const ZENOH: [Which; 2] = [Which::ZenohTcp, Which::ZenohUdp];

    /// Every transport `--transport` takes in this build.
    pub fn known() -> Vec<Which> {
        #[allow(unused_mut)]
        let mut all = Which::ALL.to_vec();
        #[cfg(feature = "net")]
        all.extend(Which::ZENOH);
        all
    }

    /// Whether it goes through zenoh.
    pub fn is_zenoh(self) -> bool {
        ZENOH_NAMES.contains(&self.name())
    }

    /// The transport called `name`.
    pub fn parse(name: &str) -> Result<Which, String> {
        let known = Which::known();
        if let Some(w) = known.iter().find(|w| w.name() == name.trim()) {
            return Ok(*w);
        }
        if ZENOH_NAMES.contains(&name.trim()) {
            return Err(format!(
                "transport `{}` needs zenoh: build with `--features net` \
                 (cargo build --release --features net)",
                name.trim()
            ));
        }
        Err(format!(
            "unknown transport `{name}`: one of {}",
            known
                .iter()
                .map(|w| w.name())
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }

    /// The socket baselines the iceoryx2 paths are compared against.
    pub fn is_socket(self) -> bool {
        matches!(self, Which::Udp | Which::Unix)
    }

    /// Whether the ponger runs in the other process.
    pub fn is_ipc(self) -> bool {
        self != Which::Threads
    }
}

// ---------------------------------------------------------------------------------------------
// Bytes: the layout of the `#[repr(C)]` payloads, for the transports that move bytes.

pub(super) fn encode(buf: &mut [u8], stamp: &Stamp) {
    let header = Header {
        tick: stamp.seq,
        flags: stamp.flags,
        ..Header::default()
    };
    let echo = stamp.echo;
    Prefix { header, echo }.write(buf);
}

pub(super) fn stamp_send_time(buf: &mut [u8]) {
    let at = std::mem::offset_of!(Header, publish_ns);
    buf[at..at + 8].copy_from_slice(bytemuck::bytes_of(&monotonic_ns()));
}

pub(super) fn decode(buf: &[u8]) -> Stamp {
    let Prefix { header, echo } = Prefix::read(buf);
    Stamp {
        seq: header.tick,
        sent_ns: header.publish_ns,
        flags: header.flags,
        echo,
    }
}

/// An end that moves bytes through descriptors: a socket (datagrams) or a pair of pipes.
pub struct FdEnd {
    rx: OwnedFd,
    tx: OwnedFd,
    buf: Vec<u8>,
    /// Datagram sockets: the most bytes one datagram may carry. Pipes: `None` (a byte stream).
    datagram: Option<usize>,
}

/// The most a UDP datagram carries over IPv4.
pub const UDP_MAX: usize = 65_507;

impl FdEnd {
    /// An end reading `rx`, writing `tx` (for a socket, two handles of the one socket).
    pub fn new(rx: OwnedFd, tx: OwnedFd, bytes: usize, datagram: Option<usize>) -> Self {
        FdEnd {
            rx,
            tx,
            buf: vec![0; bytes],
            datagram,
        }
    }

    /// An end over one socket, which it both reads and writes.
    fn socket(fd: &OwnedFd, bytes: usize, datagram: usize) -> io::Result<Self> {
        Ok(FdEnd::new(
            fd.try_clone()?,
            fd.try_clone()?,
            bytes,
            Some(datagram),
        ))
    }

    fn write_all(&self, bytes: &[u8]) -> Result<()> {
        sys::write_all(&self.tx, bytes).map_err(|e| anyhow!("writing: {e}"))
    }

    fn read_into(&mut self, from: usize) -> Result<usize> {
        let n = sys::read(&self.rx, &mut self.buf[from..]).map_err(|e| anyhow!("reading: {e}"))?;
        if n == 0 && self.datagram.is_none() {
            bail!("the pipe was closed");
        }
        Ok(n)
    }
}

impl Transport for FdEnd {
    fn send(&mut self, stamp: &Stamp) -> Result<()> {
        encode(&mut self.buf, stamp);
        stamp_send_time(&mut self.buf);
        match self.datagram {
            Some(max) => {
                let chunks = self.buf.len().div_ceil(max);
                let chunk = self.buf.len().div_ceil(chunks);
                for part in self.buf.chunks(chunk) {
                    self.write_all(part)?;
                }
                Ok(())
            }
            None => self.write_all(&self.buf),
        }
    }

    fn recv(&mut self, seq: u64, timeout_ns: u64) -> Result<Option<(Stamp, u64)>> {
        let until = monotonic_ns() + timeout_ns;
        loop {
            if let Some(signal) = shutdown::requested() {
                bail!("stopped by signal {signal}");
            }
            let Some(left) = until.checked_sub(monotonic_ns()).filter(|&l| l > 0) else {
                return Ok(None);
            };
            match wait_readable(&[self.rx.as_raw_fd()], Some(left)) {
                Readiness::Ready(_) => break,
                Readiness::Timeout => return Ok(None),
                Readiness::Interrupted => {}
            }
        }
        // The rest of a message follows at once: plain blocking reads.
        let mut got = 0;
        while got < self.buf.len() {
            got += self.read_into(got)?;
        }
        let at = monotonic_ns();
        let stamp = decode(&self.buf);
        Ok((stamp.seq == seq).then_some((stamp, at)))
    }
}

/// An end of the in-process transport: the one buffer goes back and forth by pointer.
pub struct ThreadEnd {
    tx: SyncSender<Box<[u8]>>,
    rx: Receiver<Box<[u8]>>,
    buf: Option<Box<[u8]>>,
    bytes: usize,
}

/// Both ends of the in-process transport for messages of `bytes`.
pub fn thread_pair(bytes: usize) -> (ThreadEnd, ThreadEnd) {
    let (a_tx, b_rx) = std::sync::mpsc::sync_channel(1);
    let (b_tx, a_rx) = std::sync::mpsc::sync_channel(1);
    let end = |tx, rx| ThreadEnd {
        tx,
        rx,
        buf: None,
        bytes,
    };
    (end(a_tx, a_rx), end(b_tx, b_rx))
}

impl Transport for ThreadEnd {
    fn send(&mut self, stamp: &Stamp) -> Result<()> {
        let mut buf = self
            .buf
            .take()
            .unwrap_or_else(|| vec![0; self.bytes].into_boxed_slice());
        encode(&mut buf, stamp);
        stamp_send_time(&mut buf);
        self.tx
            .send(buf)
            .map_err(|_| anyhow!("the other thread is gone"))
    }

    fn recv(&mut self, seq: u64, timeout_ns: u64) -> Result<Option<(Stamp, u64)>> {
        match self.rx.recv_timeout(Duration::from_nanos(timeout_ns)) {
            Ok(buf) => {
                let at = monotonic_ns();
                let stamp = decode(&buf);
                self.buf = Some(buf);
                Ok((stamp.seq == seq).then_some((stamp, at)))
            }
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => bail!("the other thread is gone"),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// iceoryx2 through the project's channel module.

/// The settings of the benchmark's services: one publisher and one subscriber each, and a small
/// buffer (the publisher's shared memory holds that many samples per subscriber: 64 KiB each).
pub const SETTINGS: Settings = Settings {
    history: 0,
    max_buffer: 4,
    max_publishers: 1,
    max_subscribers: 1,
    event: None,
    event_id_max: Settings::RUN.event_id_max,
};

/// An iceoryx2 end: an `Outbox` and an `Inbox` of the runtime's channel module.
pub struct IoxEnd<T: BenchPayload, S: Kind> {
    outbox: Outbox<T, S>,
    inbox: Inbox<T, S>,
    msg: T,
    in_place: bool,
    _services: [Service<T, S>; 2],
}

/// The service name of one direction of `which` at `size`.
pub fn service_channel(which: Which, size: Size, direction: &str) -> String {
    format!("bench/{}/{}/{direction}", which.name(), size.name())
}

impl<T: BenchPayload, S: Kind> IoxEnd<T, S> {
    /// The pinger's end creates both services; the ponger's end opens them.
    fn new(
        session: &Session<S>,
        which: Which,
        size: Size,
        pinger: bool,
        spin_ns: u64,
    ) -> Result<Self> {
        let (ping, pong) = (
            service_channel(which, size, "ping"),
            service_channel(which, size, "pong"),
        );
        let [ping, pong]: [Service<T, S>; 2] = if pinger {
            [
                session.create_with(&ping, &SETTINGS)?,
                session.create_with(&pong, &SETTINGS)?,
            ]
        } else {
            [
                session.open_with(&ping, &SETTINGS)?,
                session.open_with(&pong, &SETTINGS)?,
            ]
        };
        let (out, inn) = if pinger {
            (&ping, &pong)
        } else {
            (&pong, &ping)
        };
        let outbox = out.publisher()?;
        let mut inbox = inn.subscriber(SETTINGS.max_buffer)?;
        inbox.set_spin(spin_ns);
        Ok(IoxEnd {
            outbox,
            inbox,
            msg: T::default(),
            in_place: which == Which::Iceoryx2Zc,
            _services: [ping, pong],
        })
    }
}

impl<T: BenchPayload, S: Kind> Transport for IoxEnd<T, S> {
    fn send(&mut self, stamp: &Stamp) -> Result<()> {
        if self.in_place {
            let echo = stamp.echo;
            return Ok(self
                .outbox
                .publish_in_place(stamp.seq, stamp.flags, |m| m.set_echo(echo))?);
        }
        self.msg.set_echo(stamp.echo);
        // As the roles do: the body by value, the header stamped by `publish`.
        Ok(self.outbox.publish(stamp.seq, self.msg, stamp.flags)?)
    }

    fn recv(&mut self, seq: u64, timeout_ns: u64) -> Result<Option<(Stamp, u64)>> {
        let stamp_of = |msg: &T, latency: u64| {
            let h = msg.header();
            let stamp = Stamp {
                seq: h.tick,
                flags: h.flags,
                sent_ns: h.publish_ns,
                echo: msg.echo(),
            };
            (stamp, h.publish_ns + latency)
        };
        let until = monotonic_ns() + timeout_ns;
        if self.in_place {
            return match self.inbox.wait_in_place(until, stamp_of) {
                Ok(got) => Ok(got.filter(|(s, _)| s.seq == seq)),
                Err(WaitError::Stopped(signal)) => bail!("stopped by signal {signal}"),
                Err(WaitError::Transport(e)) => Err(e.into()),
            };
        }
        match self.inbox.wait_for(seq, Some(until)) {
            Ok(Some((msg, latency))) => Ok(Some(stamp_of(&msg, latency))),
            Ok(None) => Ok(None),
            Err(WaitError::Stopped(signal)) => bail!("stopped by signal {signal}"),
            Err(WaitError::Transport(e)) => Err(e.into()),
        }
    }
}

/// The sessions an end of the iceoryx2 transports needs (one node per service type).
pub struct IoxSessions {
    /// The runtime's service type.
    pub runtime: Session<Runtime>,
    /// iceoryx2's default, socket events.
    pub ipc: Session<Ipc>,
}

impl IoxSessions {
    /// Joins run `run_id` as `name`.
    pub fn join(run_id: u64, name: &str) -> Result<Self> {
        Ok(IoxSessions {
            runtime: Session::join(run_id, name)?,
            ipc: Session::join(run_id, name)?,
        })
    }
}

fn iox_sized<S: Kind>(
    session: &Session<S>,
    which: Which,
    size: Size,
    pinger: bool,
    spin_ns: u64,
) -> Result<Box<dyn Transport>> {
    Ok(match size {
        Size::Bilateral => Box::new(IoxEnd::<BilateralSample, S>::new(
            session, which, size, pinger, spin_ns,
        )?),
        Size::K1 => Box::new(IoxEnd::<Blob1K, S>::new(
            session, which, size, pinger, spin_ns,
        )?),
        Size::K4 => Box::new(IoxEnd::<Blob4K, S>::new(
            session, which, size, pinger, spin_ns,
        )?),
        Size::K16 => Box::new(IoxEnd::<Blob16K, S>::new(
            session, which, size, pinger, spin_ns,
        )?),
        Size::K64 => Box::new(IoxEnd::<Blob64K, S>::new(
            session, which, size, pinger, spin_ns,
        )?),
    })
}

/// An end of one of the iceoryx2 transports.
pub fn iox_end(
    sessions: &IoxSessions,
    which: Which,
    size: Size,
    pinger: bool,
    spin_ns: u64,
) -> Result<Box<dyn Transport>> {
    match which {
        Which::Iceoryx2 | Which::Iceoryx2Zc => iox_sized(&sessions.runtime, which, size, pinger, 0),
        Which::Iceoryx2Socket => iox_sized(&sessions.ipc, which, size, pinger, 0),
        Which::Iceoryx2Spin => iox_sized(&sessions.runtime, which, size, pinger, spin_ns),
        _ => bail!("{} is not an iceoryx2 transport", which.name()),
    }
}

/// The descriptors of the byte transports between the two processes, created by the pinger; the
/// ponger inherits its half.
pub struct FdPairs {
    /// UDP sockets bound to 127.0.0.1, connected to each other: (pinger, ponger).
    pub udp: (OwnedFd, OwnedFd),
    /// A Unix datagram socket pair: (pinger, ponger).
    pub unix: (OwnedFd, OwnedFd),
    /// The ping pipe: (read end for the ponger, write end for the pinger).
    pub ping: (OwnedFd, OwnedFd),
    /// The pong pipe: (read end for the pinger, write end for the ponger).
    pub pong: (OwnedFd, OwnedFd),
}

impl FdPairs {
    /// Creates every pair (close-on-exec; the launcher clears it on the ponger's half).
    pub fn create() -> Result<Self> {
        let a = std::net::UdpSocket::bind("127.0.0.1:0")?;
        let b = std::net::UdpSocket::bind("127.0.0.1:0")?;
        a.connect(b.local_addr()?)?;
        b.connect(a.local_addr()?)?;
        let (ua, ub) = std::os::unix::net::UnixDatagram::pair()?;
        Ok(FdPairs {
            udp: (a.into(), b.into()),
            unix: (ua.into(), ub.into()),
            ping: sys::pipe()?,
            pong: sys::pipe()?,
        })
    }

    /// The ponger's descriptors, in the order `ponger_fd_end` takes them: udp, unix, ping read,
    /// pong write.
    pub fn ponger_fds(&self) -> [RawFd; 4] {
        [
            self.udp.1.as_raw_fd(),
            self.unix.1.as_raw_fd(),
            self.ping.0.as_raw_fd(),
            self.pong.1.as_raw_fd(),
        ]
    }

    /// The ponger's descriptors duplicated, in `ponger_fds` order: for a ponger in this process.
    pub fn ponger_owned(&self) -> io::Result<[OwnedFd; 4]> {
        Ok([
            self.udp.1.try_clone()?,
            self.unix.1.try_clone()?,
            self.ping.0.try_clone()?,
            self.pong.1.try_clone()?,
        ])
    }

    /// The pinger's end of `which` for messages of `bytes` (descriptors duplicated, so that
    /// every size has an end of its own).
    pub fn pinger_end(&self, which: Which, bytes: usize) -> Result<FdEnd> {
        Ok(match which {
            Which::Udp => FdEnd::socket(&self.udp.0, bytes, UDP_MAX)?,
            Which::Unix => FdEnd::socket(&self.unix.0, bytes, usize::MAX)?,
            Which::Pipe => FdEnd::new(
                self.pong.0.try_clone()?,
                self.ping.1.try_clone()?,
                bytes,
                None,
            ),
            _ => bail!("{} is not a descriptor transport", which.name()),
        })
    }
}

/// The ponger's end of `which` over its descriptors `fds`, in `FdPairs::ponger_fds` order
/// (duplicated, so that every size has an end of its own).
pub fn ponger_fd_end(which: Which, fds: &[OwnedFd; 4], bytes: usize) -> Result<FdEnd> {
    Ok(match which {
        Which::Udp => FdEnd::socket(&fds[0], bytes, UDP_MAX)?,
        Which::Unix => FdEnd::socket(&fds[1], bytes, usize::MAX)?,
        Which::Pipe => FdEnd::new(fds[2].try_clone()?, fds[3].try_clone()?, bytes, None),
        _ => bail!("{} is not a descriptor transport", which.name()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back() {
        for w in Which::known() {
            assert_eq!(Which::parse(w.name()), Ok(w));
        }
        assert!(Which::parse("tcp").is_err());
        // Without the feature the zenoh names are refused with what to do about it.
        if cfg!(not(feature = "net")) {
            for name in ZENOH_NAMES {
                assert!(Which::parse(name).unwrap_err().contains("--features net"));
            }
        }
    }

    #[test]
    fn the_byte_layout_matches_the_repr_c_header() {
        use teleop_transport::payload::Payload;
        let size = std::mem::size_of::<BilateralSample>();
        let mut buf = vec![0u8; size];
        let stamp = Stamp {
            seq: 7,
            flags: FLAG_LAST,
            sent_ns: 0,
            echo: [11, 13],
        };
        encode(&mut buf, &stamp);
        let sample: BilateralSample = bytemuck::pod_read_unaligned(&buf);
        assert_eq!(sample.header().tick, 7);
        assert_eq!(sample.header().flags, FLAG_LAST);
        assert_eq!(sample.echo(), [11, 13]);
        assert_eq!(decode(&buf), stamp);
    }

    #[test]
    fn every_in_process_message_arrives_in_order_with_its_stamps() {
        let (mut a, mut b) = thread_pair(4096);
        let ponger = std::thread::spawn(move || {
            for seq in 0..100 {
                let (s, at) = b.recv(seq, 1_000_000_000).unwrap().unwrap();
                assert!(at >= s.sent_ns);
                b.send(&Stamp {
                    seq,
                    echo: [s.sent_ns, at],
                    ..Stamp::default()
                })
                .unwrap();
            }
        });
        let mut last = 0;
        for seq in 0..100 {
            a.send(&Stamp {
                seq,
                ..Stamp::default()
            })
            .unwrap();
            let (s, at) = a.recv(seq, 1_000_000_000).unwrap().unwrap();
            // Monotonic all along: ping sent <= ping arrived <= pong sent <= pong arrived.
            assert!(last <= s.echo[0] && s.echo[0] <= s.echo[1]);
            assert!(s.echo[1] <= s.sent_ns && s.sent_ns <= at);
            last = at;
        }
        ponger.join().unwrap();
    }

    #[test]
    fn a_udp_message_larger_than_a_datagram_arrives_whole() {
        let pairs = FdPairs::create().unwrap();
        let mut a = pairs.pinger_end(Which::Udp, 65536).unwrap();
        let ponger = pairs.ponger_owned().unwrap();
        let mut b = ponger_fd_end(Which::Udp, &ponger, 65536).unwrap();
        a.send(&Stamp {
            seq: 3,
            echo: [5, 6],
            ..Stamp::default()
        })
        .unwrap();
        let (s, _) = b.recv(3, 1_000_000_000).unwrap().unwrap();
        assert_eq!((s.seq, s.echo), (3, [5, 6]));
        let mut p = pairs.pinger_end(Which::Pipe, 65536).unwrap();
        let mut q = ponger_fd_end(Which::Pipe, &ponger, 65536).unwrap();
        let writer = std::thread::spawn(move || {
            p.send(&Stamp {
                seq: 9,
                ..Stamp::default()
            })
            .unwrap();
            p
        });
        let (s, _) = q.recv(9, 1_000_000_000).unwrap().unwrap();
        assert_eq!(s.seq, 9);
        writer.join().unwrap();
    }
}
