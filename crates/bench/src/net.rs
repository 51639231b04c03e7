//! The zenoh transports of `teleop bench` (feature `net`): pinger and ponger each open a session
//! of the project's link configuration (`teleop_link::config`) on a loopback TCP or UDP endpoint
//! and publish the same bytes as the socket transports, with the QoS `teleop site`'s link uses.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::shutdown;
use zenoh::Wait;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;

use super::payload::Size;
use super::transport::{Stamp, Transport, Which, decode, encode, service_channel, stamp_send_time};
use teleop_link::config::{Endpoint, session_config};

/// Messages a subscriber's FIFO holds: one ping (or pong) is in flight at a time, so this only
/// has to be more than one.
const QUEUE: usize = 16;

/// How long the ponger's session retries its connection, and either side waits for the other's
/// subscribers, s.
pub const WAIT_S: f64 = 10.0;

/// The longest single blocking wait: a signal does not interrupt zenoh's channel, so a wait is
/// cut into slices this long to notice one.
const SLICE: Duration = Duration::from_millis(100);

/// The zenoh sessions of one side, one per zenoh transport of the run (each its own endpoint,
/// so that TCP's messages never ride the UDP link or the other way round). Closed on drop, so
/// that no zenoh task outlives the bench.
#[derive(Default)]
pub struct ZenohSessions {
    sessions: BTreeMap<Which, zenoh::Session>,
}

/// A loopback locator of `which` on `port`.
fn locator(which: Which, port: u16) -> String {
    let proto = if which == Which::ZenohUdp {
        "udp"
    } else {
        "tcp"
    };
    format!("{proto}/127.0.0.1:{port}")
}

/// A port of `which`'s protocol free on 127.0.0.1 now: the kernel's pick for port 0, released
/// at once for the pinger's session to listen on. (Another process could take it in between;
/// the listening session then fails at once, `listen/exit_on_failure`.)
fn free_port(which: Which) -> Result<u16> {
    let port = if which == Which::ZenohUdp {
        std::net::UdpSocket::bind("127.0.0.1:0")?
            .local_addr()?
            .port()
    } else {
        std::net::TcpListener::bind("127.0.0.1:0")?
            .local_addr()?
            .port()
    };
    Ok(port)
}

fn open(endpoint: &Endpoint) -> Result<zenoh::Session> {
    let config = session_config(endpoint, WAIT_S, None)?;
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("zenoh session at {}: {e}", endpoint.locator()))
}

impl ZenohSessions {
    /// The pinger's sessions: one listening on a free loopback port per zenoh transport in
    /// `transports`. Returns them and the `--locator` arguments of the ponger
    /// (`<transport>=<locator>`).
    pub fn listen(transports: &[Which]) -> Result<(Self, Vec<String>)> {
        let mut sessions = ZenohSessions::default();
        let mut locators = Vec::new();
        for &which in transports.iter().filter(|w| w.is_zenoh()) {
            let at = locator(which, free_port(which)?);
            let session = open(&Endpoint::Listen(at.clone()))?;
            sessions.sessions.insert(which, session);
            locators.push(format!("{}={at}", which.name()));
        }
        Ok((sessions, locators))
    }

    /// The ponger's sessions, connected to the pinger's `locators` (`<transport>=<locator>`).
    pub fn connect(locators: &[String]) -> Result<Self> {
        let mut sessions = ZenohSessions::default();
        for arg in locators {
            let (name, at) = arg
                .split_once('=')
                .ok_or_else(|| anyhow!("--locator takes <transport>=<locator>, got `{arg}`"))?;
            let which = Which::parse(name).map_err(anyhow::Error::msg)?;
            let session = open(&Endpoint::Connect(at.to_string()))?;
            sessions.sessions.insert(which, session);
        }
        Ok(sessions)
    }

    /// The end of `which` at `size`: the pinger publishes pings and hears pongs, the ponger the
    /// other way round.
    pub fn end(&self, which: Which, size: Size, pinger: bool) -> Result<ZenohEnd> {
        let session = self
            .sessions
            .get(&which)
            .ok_or_else(|| anyhow!("no zenoh session for {}", which.name()))?;
        let (ping, pong) = (
            service_channel(which, size, "ping"),
            service_channel(which, size, "pong"),
        );
        let (out, inn) = if pinger { (ping, pong) } else { (pong, ping) };
        // What the link's `put` sets: no batching (express), a full queue blocks the sender
        // rather than drops (no priority: the session's low-latency transport has no QoS).
        let publisher = session
            .declare_publisher(out)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| anyhow!("zenoh publisher of {}: {e}", which.name()))?;
        let subscriber = session
            .declare_subscriber(inn)
            .with(FifoChannel::new(QUEUE))
            .wait()
            .map_err(|e| anyhow!("zenoh subscriber of {}: {e}", which.name()))?;
        Ok(ZenohEnd {
            publisher,
            subscriber,
            bytes: size.bytes(),
        })
    }
}

impl Drop for ZenohSessions {
    fn drop(&mut self) {
        for (_, session) in std::mem::take(&mut self.sessions) {
            let _ = session.close().wait();
        }
    }
}

/// One end of a zenoh transport: a publisher one way, a FIFO subscriber the other.
pub struct ZenohEnd {
    publisher: Publisher<'static>,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    bytes: usize,
}

impl Transport for ZenohEnd {
    fn send(&mut self, stamp: &Stamp) -> Result<()> {
        // A fresh buffer each time, allocated before the send time is stamped: zenoh takes the
        // vector as it is, without a copy.
        let mut buf = vec![0; self.bytes];
        encode(&mut buf, stamp);
        stamp_send_time(&mut buf);
        self.publisher
            .put(buf)
            .wait()
            .map_err(|e| anyhow!("zenoh put: {e}"))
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
            let sample = self
                .subscriber
                .recv_timeout(Duration::from_nanos(left).min(SLICE))
                .map_err(|e| anyhow!("the zenoh subscriber closed: {e}"))?;
            let Some(sample) = sample else { continue };
            let at = monotonic_ns();
            let bytes = sample.payload().to_bytes();
            if bytes.len() != self.bytes {
                bail!(
                    "a zenoh message of {} bytes, expected {}",
                    bytes.len(),
                    self.bytes
                );
            }
            let stamp = decode(&bytes);
            return Ok((stamp.seq == seq).then_some((stamp, at)));
        }
    }

    fn ready(&mut self, until_ns: u64) -> Result<()> {
        // The listener first, then the status: a subscriber that appears in between is told by
        // the listener.
        let listener = self
            .publisher
            .matching_listener()
            .with(FifoChannel::new(4))
            .wait()
            .map_err(|e| anyhow!("zenoh matching listener: {e}"))?;
        let matched = self
            .publisher
            .matching_status()
            .wait()
            .map_err(|e| anyhow!("zenoh matching status: {e}"))?;
        if matched.matching() {
            return Ok(());
        }
        loop {
            if let Some(signal) = shutdown::requested() {
                bail!("stopped by signal {signal}");
            }
            let Some(left) = until_ns.checked_sub(monotonic_ns()).filter(|&l| l > 0) else {
                bail!(
                    "no zenoh subscriber of `{}` within {WAIT_S} s",
                    self.publisher.key_expr()
                );
            };
            let status = listener
                .recv_timeout(Duration::from_nanos(left).min(SLICE))
                .map_err(|e| anyhow!("zenoh matching listener: {e}"))
                .context("waiting for the other end")?;
            if status.is_some_and(|s| s.matching()) {
                return Ok(());
            }
        }
    }
}
