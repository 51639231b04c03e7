//! The `link` role of a site (docs/sites.md §1): carries the run's channels between this site's
//! iceoryx2 services and zenoh. It sends every channel this site's roles publish and republishes
//! every channel the other site's roles publish, so that each site's roles and recorder see the
//! whole run. It also answers and sends the four-timestamp pings of the clock estimate and, on
//! the master site, hands out tick 0's time.
//!
//! Two threads, each with its own iceoryx2 node: the outbound one sleeps on the local robot's
//! bilateral channel (the one whose consumer is across the network) and sends; the inbound one
//! sleeps on zenoh's queue and republishes. The link's own code on the sample path neither
//! allocates nor locks (but to warn of dropped samples, at most once a second); zenoh copies
//! each message into a buffer of its own.
//!
//! The outbound side counts what its own subscribers' buffers dropped before it could send it
//! (`Drops`, from the gaps in each publisher's sequence numbers), for `LinkSample::dropped_local`:
//! the peer cannot see that loss, since the wire numbers only what the link sent.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use bytemuck::{Pod, Zeroable};
use teleop_scenario::Channel;
use teleop_scenario::topology::{Carries, LINK_FIGURES, LINK_HOPS, READY, SITE_READY, START};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::{
    BilateralSample, ContactSample, ForceSample, HopSample, KinematicsSample, LinkSample, Payload,
    Pins, PublisherId, READY_LINK, ReadySample, StartSample, TelemetrySample,
};
use teleop_transport::port::{Inbox, Outbox};
use teleop_transport::service::{RECORDER_BUFFER, Session};
use teleop_transport::shutdown;
use teleop_wire::clock::{ClockEstimator, Ping, Timestamps};
use teleop_wire::{Received, Receiver, Sender, Stream};
use tracing::{debug, error, info, warn};
use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::Sample;

use super::config::{Credentials, Endpoint, session_config};
use super::layouts;
use super::{Site, key};

/// The link ended normally (asked to stop).
pub const EXIT_STOPPED: i32 = 0;
/// The peer runs another scenario or another build's wire format.
pub const EXIT_MISMATCH: i32 = 2;
/// No peer answered within `--wait-s`.
pub const EXIT_NO_PEER: i32 = 3;

/// Pings a second: the estimate's window of `PING_WINDOW` then spans 12.8 s, enough pings to
/// find fast ones under a few ms of jitter (a 16-ping window erred by ~280 µs at ±2 ms).
const PING_EVERY_NS: u64 = 50_000_000;
/// Pings the clock estimate looks at.
const PING_WINDOW: usize = 256;
/// How long the outbound side sleeps at most: what a quiet channel (telemetry after the
/// robot's last tick) waits to be sent.
const DRAIN_EVERY_NS: u64 = 2_000_000;
/// A hello a handshake sends this often until the peer has heard it.
const HELLO_EVERY: Duration = Duration::from_millis(50);
/// Samples held before the start at most (beyond it they are lost, and counted so by the
/// sequence numbers): in lockstep a robot runs at most `LOCKSTEP_LEAD` ticks ahead.
const HELD_MAX: usize = 8 * 8192;
/// Samples of a local channel the outbound side may have unread: as much slack as the
/// recorder's. iceoryx2 drops the oldest of a full buffer before the link numbers them, so a
/// 64-sample buffer lost ticks (sent < 4 per tick, the peer's lost 0) whenever a loaded machine
/// kept the link from running for 64 ms; such drops are counted now (`Drops`), but not undone.
const OUTGOING_BUFFER: usize = RECORDER_BUFFER;
/// Samples zenoh queues for the inbound thread: 8 channels for more than 100 ticks.
const QUEUE: usize = 1024;

/// What the link is given by its supervisor.
#[derive(Debug, Clone)]
pub struct LinkArgs {
    /// Which site this is.
    pub site: Site,
    /// The run id.
    pub run_id: u64,
    /// The resolved scenario's hash (both sites must agree).
    pub scenario_hash: u64,
    /// Where to meet the peer.
    pub endpoint: Endpoint,
    /// How long to wait for the peer.
    pub wait_s: f64,
    /// TLS credentials, for a `tls/` endpoint.
    pub credentials: Option<Credentials>,
    /// The resolved scenario file (for its tick count in reports).
    pub scenario: PathBuf,
}

/// The handshake message: format version, the site, whether it has heard the peer, and the
/// hashes that must match.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
struct Hello {
    magic: [u8; 4],
    version: u16,
    site: u8,
    /// `NOT_HEARD`, `HEARD`, or `ANSWER` (a running link's reply, which nobody answers).
    heard: u8,
    scenario: u64,
    layouts: u64,
}

const HELLO_MAGIC: [u8; 4] = *b"TLHI";
/// `Hello::heard`: the sender has not heard the peer yet (a link starting, or restarted).
const NOT_HEARD: u8 = 0;
/// `Hello::heard`: the sender, in its handshake, has heard the peer.
const HEARD: u8 = 1;
/// `Hello::heard`: a running link's answer to a handshake's hello. Running links never answer
/// it, so two running links cannot keep answering each other.
const ANSWER: u8 = 2;

/// The four payload layouts in one number: a build whose payloads differ is refused at the
/// handshake rather than sample by sample.
const LAYOUTS: u64 = layouts::KINEMATICS
    ^ layouts::FORCE.rotate_left(16)
    ^ layouts::BILATERAL.rotate_left(32)
    ^ layouts::TELEMETRY.rotate_left(48);

/// Runs the link; returns its exit code.
pub fn run(args: &LinkArgs) -> Result<i32> {
    shutdown::install();
    let config = session_config(&args.endpoint, args.wait_s, args.credentials.as_ref())?;
    let session = match zenoh::open(config).wait() {
        Ok(s) => s,
        Err(e) => {
            let code = match &args.endpoint {
                Endpoint::Connect(_) => EXIT_NO_PEER,
                Endpoint::Listen(_) => 1,
            };
            error!(
                "{} {}: {e}",
                match &args.endpoint {
                    Endpoint::Connect(_) => "no peer answered at",
                    Endpoint::Listen(_) => "cannot listen at",
                },
                args.endpoint.locator()
            );
            return Ok(code);
        }
    };
    debug!(endpoint = args.endpoint.locator(), "zenoh session open");
    let from_peer = session
        .declare_subscriber(key(args.site.other(), "**"))
        .with(zenoh::handlers::FifoChannel::new(QUEUE))
        .wait()
        .map_err(|e| anyhow!("subscribing to the peer: {e}"))?;
    if let Err(code) = handshake(&session, &from_peer, args) {
        return Ok(code);
    }
    info!("handshake: the peer runs the same scenario and build");
    let iox = Session::new(args.run_id, "link")?;
    let stop = Arc::new(AtomicBool::new(false));
    let started = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicU64::new(0));
    let dropped = Arc::new(AtomicU64::new(0));
    let t0 = Arc::new(AtomicU64::new(0));
    let (to_main, from_inbound) = mpsc::channel();
    let inbound = {
        let (session, stop, sent, args) =
            (session.clone(), stop.clone(), sent.clone(), args.clone());
        let (started, dropped, t0) = (started.clone(), dropped.clone(), t0.clone());
        std::thread::Builder::new()
            .name("link-in".into())
            .spawn(move || {
                let flags = Flags {
                    stop: &stop,
                    started: &started,
                    sent: &sent,
                    dropped: &dropped,
                    t0: &t0,
                };
                inbound(&args, &session, from_peer, flags, to_main)
            })
            .context("starting the link's inbound thread")?
    };
    let flags = Flags {
        stop: &stop,
        started: &started,
        sent: &sent,
        dropped: &dropped,
        t0: &t0,
    };
    let result = outbound(args, &iox, &session, &from_inbound, flags);
    stop.store(true, Ordering::SeqCst);
    let inbound = inbound
        .join()
        .map_err(|_| anyhow!("the inbound thread panicked"))?;
    // Says goodbye so the peer need not wait out its silence to know.
    if put(&session, &key(args.site, "bye"), &[0]).is_ok() {
        info!("said bye to the peer");
    }
    let _ = session.close().wait();
    result?;
    inbound?;
    Ok(EXIT_STOPPED)
}

/// Exchanges hellos until both ends have heard each other with matching hashes; `Err(code)`
/// when the peer differs or never answers.
fn handshake(
    session: &zenoh::Session,
    from_peer: &zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    args: &LinkArgs,
) -> Result<(), i32> {
    let until = std::time::Instant::now() + Duration::from_secs_f64(args.wait_s);
    let mut heard = false;
    info!(
        site = args.site.name(),
        endpoint = args.endpoint.locator(),
        wait_s = args.wait_s,
        "handshake: saying hello until the peer answers"
    );
    loop {
        say_hello(session, args, if heard { HEARD } else { NOT_HEARD });
        match from_peer.recv_timeout(HELLO_EVERY) {
            Ok(Some(sample)) if sample.key_expr().as_str().ends_with("/hello") => {
                let bytes = sample.payload().to_bytes();
                // zenoh's buffer need not be aligned for `Hello`: read it by copy.
                let Ok(peer) = bytemuck::try_pod_read_unaligned::<Hello>(&bytes) else {
                    error!(
                        "the peer's hello is not this build's ({} bytes)",
                        bytes.len()
                    );
                    return Err(EXIT_MISMATCH);
                };
                if peer.magic != HELLO_MAGIC
                    || peer.version != teleop_wire::FORMAT_VERSION
                    || peer.layouts != LAYOUTS
                {
                    error!(
                        "the peer at {} runs another wire format (version {}, layouts {:016x}; ours {}, {:016x})",
                        args.endpoint.locator(),
                        peer.version,
                        peer.layouts,
                        teleop_wire::FORMAT_VERSION,
                        LAYOUTS
                    );
                    return Err(EXIT_MISMATCH);
                }
                if peer.scenario != args.scenario_hash {
                    error!(
                        "the peer at {} runs another scenario (its hash {:016x}, ours {:016x})",
                        args.endpoint.locator(),
                        peer.scenario,
                        args.scenario_hash
                    );
                    // The peer learns it from our hello too.
                    say_hello(session, args, if heard { HEARD } else { NOT_HEARD });
                    return Err(EXIT_MISMATCH);
                }
                if peer.site == args.site as u8 {
                    error!(
                        "the peer at {} is a {} site too",
                        args.endpoint.locator(),
                        args.site.name()
                    );
                    return Err(EXIT_MISMATCH);
                }
                if peer.heard != NOT_HEARD {
                    // It has heard us; this answer tells it we heard it (the inbound thread
                    // answers any hello after this, should this one be lost).
                    say_hello(session, args, HEARD);
                    return Ok(());
                }
                if !heard {
                    info!("handshake: heard the peer's hello, answering");
                }
                heard = true;
            }
            Ok(_) => {}
            Err(_) => return Err(1),
        }
        if std::time::Instant::now() >= until {
            error!(
                "no peer answered at {} within {} s",
                args.endpoint.locator(),
                args.wait_s
            );
            return Err(EXIT_NO_PEER);
        }
        if shutdown::requested().is_some() {
            return Err(EXIT_STOPPED);
        }
    }
}

/// Sends this end's hello; `heard`: whether it has heard the peer's (`NOT_HEARD`, `HEARD`,
/// `ANSWER`).
fn say_hello(session: &zenoh::Session, args: &LinkArgs, heard: u8) {
    let hello = Hello {
        magic: HELLO_MAGIC,
        version: teleop_wire::FORMAT_VERSION,
        site: args.site as u8,
        heard,
        scenario: args.scenario_hash,
        layouts: LAYOUTS,
    };
    // A lost hello is sent again; a session that is closing ends the handshake elsewhere.
    let _ = put(
        session,
        &key(args.site, "hello"),
        bytemuck::bytes_of(&hello),
    );
}

/// What the two threads share.
#[derive(Clone, Copy)]
struct Flags<'a> {
    /// The link is ending.
    stop: &'a AtomicBool,
    /// The site's supervisor has sent the link its start: it has read the link's ready words and
    /// pinned its subscribers to the link's publishers, so republishing may begin.
    started: &'a AtomicBool,
    /// Samples sent to the peer.
    sent: &'a AtomicU64,
    /// Samples of this site's channels that the outbound side's subscribers dropped
    /// (`LinkSample::dropped_local`).
    dropped: &'a AtomicU64,
    /// On the master site, tick 0's time once its supervisor has said it (0 before): the
    /// inbound thread sends it with its pings.
    t0: &'a AtomicU64,
}

/// What the inbound thread tells the outbound one.
enum Told {
    /// The ids of its publishers, by channel: announced in the link's ready words.
    Outputs(Pins),
    /// The other site's roles are all ready.
    PeerReady,
    /// Tick 0's time from the master site, in this host's clock.
    StartAt(u64),
}

/// The outbound side, on the main thread: says ready, waits for the start, then sends.
fn outbound(
    args: &LinkArgs,
    iox: &Session,
    session: &zenoh::Session,
    from_inbound: &mpsc::Receiver<Told>,
    flags: Flags,
) -> Result<()> {
    let Flags {
        stop,
        started,
        sent,
        dropped,
        t0,
    } = flags;
    let mut start_in = iox.open::<StartSample>(START)?.subscriber(4)?;
    let mut site_ready = iox.open::<ReadySample>(SITE_READY)?.quiet_subscriber(2)?;
    let mut ready = iox.open::<ReadySample>(READY)?.publisher()?;
    let mut out = Outgoing::open(iox, session, args.site, OUTGOING_BUFFER)?;
    let pid = std::process::id();
    ready.publish(
        0,
        ReadySample {
            pid,
            process: READY_LINK,
            ..ReadySample::default()
        },
        0,
    )?;
    let outputs = match from_inbound.recv() {
        Ok(Told::Outputs(p)) => p,
        _ => return Err(anyhow!("the inbound thread ended before opening its ports")),
    };
    // The master site starts once the slave site's roles are ready (the slave site's link
    // passes its supervisor's word on); the slave site starts at the master site's t0. The
    // inbound thread pings meanwhile, so that t0 is converted with an estimate.
    let mut ours_ready = false;
    let t0_ns = loop {
        if !ours_ready && matches!(site_ready.try_receive(), Ok(Some(_))) {
            ours_ready = true;
            info!("ready: this site's roles are ready");
        }
        if ours_ready && args.site == Site::Slave {
            put(session, &key(args.site, "ready"), &[1])?;
        }
        match from_inbound.recv_timeout(Duration::from_millis(20)) {
            Ok(Told::PeerReady) if args.site == Site::Master => {
                info!("ready: the other site's roles are ready");
                break 0;
            }
            Ok(Told::StartAt(t0)) if args.site == Site::Slave => {
                info!(
                    t0_ns = t0,
                    "ready: the master site's start time, in this host's clock"
                );
                break t0;
            }
            Ok(_) => {}
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(anyhow!("the inbound thread ended before the start"));
            }
        }
        if shutdown::requested().is_some() {
            return Ok(());
        }
    };
    for process in args.site.other().processes() {
        let word = ReadySample {
            pid,
            process: process.index() as u32,
            outputs,
            t0_ns,
            ..ReadySample::default()
        };
        ready.publish(0, word, 0)?;
    }
    let start = loop {
        match start_in.wait_for(0, Some(monotonic_ns() + PING_EVERY_NS)) {
            Ok(Some((s, _))) if s.to_pid == 0 || s.to_pid == pid => break s,
            Ok(_) => {}
            Err(_) => return Ok(()),
        }
        if shutdown::requested().is_some() {
            return Ok(());
        }
    };
    drop(ready);
    info!(t0_ns = start.t0_ns, "start: carrying the run's channels");
    out.pin(&start.pins);
    started.store(true, Ordering::SeqCst);
    if args.site == Site::Master {
        t0.store(start.t0_ns, Ordering::SeqCst);
    }
    loop {
        out.wait(DRAIN_EVERY_NS);
        let stopping = shutdown::requested().is_some();
        out.send_all(sent, dropped)?;
        if stopping || stop.load(Ordering::SeqCst) {
            // Drops seen within a second of the last warning have not been said yet.
            out.warn_drops(monotonic_ns(), true);
            return Ok(());
        }
    }
}

/// One local channel the link sends: its subscriber, its wire sender, and the count of what the
/// subscriber's buffer dropped.
struct Local<T: Payload> {
    channel: Channel,
    inbox: Inbox<T>,
    sender: Sender<T>,
    drops: Drops,
}

impl<T: Payload> Local<T> {
    fn new(channel: Channel, inbox: Inbox<T>, layout: u64) -> Self {
        Local {
            channel,
            inbox,
            sender: Sender::new(stream(channel, layout)),
            drops: Drops::default(),
        }
    }

    /// Sends everything that has arrived on `wire`; returns the samples sent and the samples the
    /// buffer dropped before them.
    fn send(&mut self, wire: &Wire, buf: &mut [u8]) -> Result<(u64, u64)> {
        let (mut sent, mut dropped) = (0, 0);
        while let Some((sample, _)) = self.inbox.try_receive()? {
            dropped += self.drops.took(
                self.inbox.last_origin,
                sample.header().seq,
                self.inbox.rejected(),
            );
            let len = self.sender.encode(&sample, monotonic_ns(), buf)?;
            send(wire, &buf[..len])?;
            sent += 1;
        }
        Ok((sent, dropped))
    }
}

/// Samples a subscriber's buffer dropped, counted from the sequence numbers of the samples
/// taken from it. iceoryx2 drops the oldest sample of a full buffer (safe overflow) without a
/// word to either end, so a link that fell behind would otherwise lose this site's samples
/// unseen: the wire numbers only what the link sent, so the peer counts none of them lost.
#[derive(Debug, Clone, Copy, Default)]
struct Drops {
    /// The publisher and sequence number of the last sample taken; `None` before the first.
    last: Option<(PublisherId, u64)>,
    /// The inbox's `rejected()` when that sample was taken.
    rejected: u64,
    /// Samples dropped so far.
    dropped: u64,
}

impl Drops {
    /// Books the sample numbered `seq` taken from publisher `origin`, the inbox having rejected
    /// `rejected` samples so far; returns how many were dropped just before it.
    fn took(&mut self, origin: PublisherId, seq: u64, rejected: u64) -> u64 {
        let dropped = match self.last {
            // A sample the inbox read and refused (unreadable, another run's) used a number of
            // the publisher's too: it left the buffer, it was not dropped from it. A pinned inbox
            // refuses another publisher's before that check, so those are this publisher's.
            Some((from, last)) if from == origin => {
                skipped(last, seq).saturating_sub(rejected.saturating_sub(self.rejected))
            }
            // The first sample (a restarted link finds the roles' numbering well under way), or
            // another publisher's (a restarted role, pinned anew): a new stream.
            _ => 0,
        };
        self.last = Some((origin, seq));
        self.rejected = rejected;
        self.dropped += dropped;
        dropped
    }
}

/// The numbers skipped between a publisher's sample `last` and the next one taken of it, `seq`:
/// `Outbox` numbers each publisher's samples 0, 1, 2, … with no gap of its own, so every number
/// skipped is a sample that never reached the taker. A number that does not go forward is a new
/// stream (a restarted publisher numbers from 0 again), not a drop.
fn skipped(last: u64, seq: u64) -> u64 {
    seq.saturating_sub(last).saturating_sub(1)
}

/// At most one warning of dropped samples this often.
const WARN_DROPS_EVERY_NS: u64 = 1_000_000_000;

/// The local channels the link sends.
struct Outgoing {
    /// The channel whose consumer is across the network: the link sleeps on it.
    hot: Local<BilateralSample>,
    kinematics: Vec<Local<KinematicsSample>>,
    forces: Vec<Local<ForceSample>>,
    telemetry: Vec<Local<TelemetrySample>>,
    contact: Vec<Local<ContactSample>>,
    /// Per channel (`Channel::ALL` order), the publisher of its samples from this site.
    wires: Vec<Wire>,
    buf: [u8; 512],
    /// `dropped()` when the last warning said it.
    warned: u64,
    /// When the last warning was, CLOCK_MONOTONIC ns (0: none yet).
    warned_ns: u64,
}

/// The wire stream of `channel`, carrying `T` of layout `layout`.
fn stream<T: Pod>(channel: Channel, layout: u64) -> Stream<T> {
    Stream::new(channel.spec().stream, layout)
}

impl Outgoing {
    /// Subscribes to each of `site`'s channels with room for `buffer` unread samples, and
    /// declares the wires.
    fn open(iox: &Session, session: &zenoh::Session, site: Site, buffer: usize) -> Result<Self> {
        // A driver's channels stay at its robot's site: they never cross.
        let local = |c: &Channel| {
            site.processes().contains(&c.spec().producer) && c.driven_robot().is_none()
        };
        let mut hot = None;
        let (mut kinematics, mut forces, mut telemetry) = (Vec::new(), Vec::new(), Vec::new());
        let mut contact = Vec::new();
        for c in Channel::ALL.iter().filter(|c| local(c)) {
            let c = *c;
            match c.spec().carries {
                Carries::Bilateral => {
                    let inbox = iox.open_channel(c)?.subscriber(buffer)?;
                    hot = Some(Local::new(c, inbox, layouts::BILATERAL));
                }
                Carries::Kinematics => kinematics.push(Local::new(
                    c,
                    iox.open_channel(c)?.quiet_subscriber(buffer)?,
                    layouts::KINEMATICS,
                )),
                Carries::Force => forces.push(Local::new(
                    c,
                    iox.open_channel(c)?.quiet_subscriber(buffer)?,
                    layouts::FORCE,
                )),
                Carries::Telemetry => telemetry.push(Local::new(
                    c,
                    iox.open_channel(c)?.quiet_subscriber(buffer)?,
                    layouts::TELEMETRY,
                )),
                Carries::Contact => contact.push(Local::new(
                    c,
                    iox.open_channel(c)?.quiet_subscriber(buffer)?,
                    layouts::CONTACT,
                )),
                Carries::JointState | Carries::JointCommand => {}
            }
        }
        Ok(Outgoing {
            hot: hot.ok_or_else(|| anyhow!("a site without a robot"))?,
            kinematics,
            forces,
            telemetry,
            contact,
            wires: Channel::ALL
                .into_iter()
                .map(|c| declare(session, data_key(site, c)))
                .collect::<Result<_>>()?,
            buf: [0; 512],
            warned: 0,
            warned_ns: 0,
        })
    }

    /// Takes samples from the producers the start sample announced only.
    fn pin(&mut self, pins: &Pins) {
        fn pin<T: Payload>(local: &mut Local<T>, pins: &Pins) {
            local.inbox.pin(pins[local.channel.index()]);
        }
        pin(&mut self.hot, pins);
        self.kinematics.iter_mut().for_each(|l| pin(l, pins));
        self.forces.iter_mut().for_each(|l| pin(l, pins));
        self.telemetry.iter_mut().for_each(|l| pin(l, pins));
        self.contact.iter_mut().for_each(|l| pin(l, pins));
    }

    fn wait(&self, timeout_ns: u64) {
        let _ = self.hot.inbox.wait_wakeup(Some(timeout_ns));
    }

    /// Sends everything that has arrived, the bilateral sample first; adds what it sent to
    /// `sent` and what the subscribers had dropped to `dropped`.
    fn send_all(&mut self, sent: &AtomicU64, dropped: &AtomicU64) -> Result<()> {
        let (mut n, mut lost) = (0, 0);
        let (wires, buf) = (&self.wires, &mut self.buf);
        let mut add = |(s, d): (u64, u64)| {
            n += s;
            lost += d;
        };
        add(self.hot.send(&wires[self.hot.channel.index()], buf)?);
        // Published beside the bilateral sample, for the same robot's next step.
        for l in &mut self.contact {
            add(l.send(&wires[l.channel.index()], buf)?);
        }
        for l in &mut self.kinematics {
            add(l.send(&wires[l.channel.index()], buf)?);
        }
        for l in &mut self.forces {
            add(l.send(&wires[l.channel.index()], buf)?);
        }
        for l in &mut self.telemetry {
            add(l.send(&wires[l.channel.index()], buf)?);
        }
        sent.fetch_add(n, Ordering::Relaxed);
        if lost > 0 {
            dropped.fetch_add(lost, Ordering::Relaxed);
            self.warn_drops(monotonic_ns(), false);
        }
        Ok(())
    }

    /// Samples the subscribers dropped, all channels, so far.
    fn dropped(&self) -> u64 {
        self.hot.drops.dropped
            + self.kinematics.iter().map(|l| l.drops.dropped).sum::<u64>()
            + self.forces.iter().map(|l| l.drops.dropped).sum::<u64>()
            + self.telemetry.iter().map(|l| l.drops.dropped).sum::<u64>()
            + self.contact.iter().map(|l| l.drops.dropped).sum::<u64>()
    }

    /// Warns of the drops not yet said, unless a warning was less than a second ago (`last`:
    /// the link is ending, say them now): a link behind by a buffer drops every sample until it
    /// catches up, and a warning each would make the link further behind.
    fn warn_drops(&mut self, now: u64, last: bool) {
        let total = self.dropped();
        if total == self.warned
            || (!last && self.warned_ns != 0 && now < self.warned_ns + WARN_DROPS_EVERY_NS)
        {
            return;
        }
        // Once a second at most: the list may allocate.
        let mut channels = Vec::new();
        let mut name = |c: Channel, d: &Drops| {
            if d.dropped > 0 {
                channels.push(format!("{} {}", c.name(), d.dropped));
            }
        };
        name(self.hot.channel, &self.hot.drops);
        self.kinematics
            .iter()
            .for_each(|l| name(l.channel, &l.drops));
        self.forces.iter().for_each(|l| name(l.channel, &l.drops));
        self.telemetry
            .iter()
            .for_each(|l| name(l.channel, &l.drops));
        self.contact.iter().for_each(|l| name(l.channel, &l.drops));
        warn!(
            dropped = total - self.warned,
            total,
            channels = channels.join(", "),
            "the link fell behind: its subscribers' buffers dropped samples of this site's \
             channels before it could send them"
        );
        (self.warned, self.warned_ns) = (total, now);
    }
}

/// The pings of the inbound thread. They leave when a sample of the peer's has just arrived,
/// as its answers to the peer's pings do, not behind this site's own burst of samples: on a
/// queue that keeps order, a ping at the end of a burst waits for the burst, and the
/// estimate would take that wait for clock offset.
struct Pinger {
    id: u64,
    next_ns: u64,
    ping: Wire,
    start: Wire,
}

impl Pinger {
    fn new(session: &zenoh::Session, site: Site) -> Result<Self> {
        Ok(Pinger {
            id: 0,
            next_ns: 0,
            ping: declare(session, key(site, "ping"))?,
            start: declare(session, key(site, "start"))?,
        })
    }

    /// How long until the next ping is due, ms (at least 1).
    fn wait_ms(&self, now: u64) -> u64 {
        (self.next_ns.saturating_sub(now) / 1_000_000).max(1)
    }

    /// A ping request if one is due (faster before the start, so that the slave site converts
    /// t0 with more of them); on the master site, also tick 0's time `t0_ns` once known (every
    /// ping carries it, so a lost one or a restarted peer link still learns it).
    fn ping_if_due(&mut self, started: bool, t0_ns: u64, now: u64) -> Result<()> {
        if now < self.next_ns {
            return Ok(());
        }
        self.id += 1;
        let ping = Ping::request(self.id, monotonic_ns());
        send(&self.ping, bytemuck::bytes_of(&ping))?;
        if t0_ns != 0 {
            send(&self.start, &t0_ns.to_le_bytes())?;
        }
        self.next_ns = now
            + if started {
                PING_EVERY_NS
            } else {
                PING_EVERY_NS / 2
            };
        Ok(())
    }
}

/// A message of a key that is said a few times a run (hello, ready, bye): not worth a
/// declared publisher.
fn put(session: &zenoh::Session, key: &str, bytes: &[u8]) -> Result<()> {
    session
        .put(key, bytes.to_vec())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| anyhow!("sending on {key}: {e}"))
}

/// A zenoh publisher of one key, with `put`'s settings. Declared once: zenoh resolves its route
/// then, where a put by key resolved it for every message (a quarter of the link's CPU).
type Wire = zenoh::pubsub::Publisher<'static>;

fn declare(session: &zenoh::Session, key: String) -> Result<Wire> {
    session
        .declare_publisher(key.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(|e| anyhow!("declaring the publisher of {key}: {e}"))
}

fn send(wire: &Wire, bytes: &[u8]) -> Result<()> {
    wire.put(bytes.to_vec())
        .wait()
        .map_err(|e| anyhow!("sending on {}: {e}", wire.key_expr()))
}

/// The key of `channel`'s samples from `site`.
fn data_key(site: Site, channel: Channel) -> String {
    key(site, &format!("data/{}", channel.name()))
}

/// The peer's channels, each with its wire receiver and the local publisher that republishes it.
struct Incoming {
    kinematics: Vec<(
        Channel,
        Receiver<KinematicsSample>,
        Outbox<KinematicsSample>,
    )>,
    forces: Vec<(Channel, Receiver<ForceSample>, Outbox<ForceSample>)>,
    bilateral: Vec<(Channel, Receiver<BilateralSample>, Outbox<BilateralSample>)>,
    telemetry: Vec<(Channel, Receiver<TelemetrySample>, Outbox<TelemetrySample>)>,
    contact: Vec<(Channel, Receiver<ContactSample>, Outbox<ContactSample>)>,
    /// Messages that named no stream of the peer's.
    unknown: u64,
}

impl Incoming {
    fn open(iox: &Session, site: Site) -> Result<Self> {
        let remote = |c: &Channel| {
            site.other().processes().contains(&c.spec().producer) && c.driven_robot().is_none()
        };
        let mut me = Incoming {
            kinematics: Vec::new(),
            forces: Vec::new(),
            bilateral: Vec::new(),
            telemetry: Vec::new(),
            contact: Vec::new(),
            unknown: 0,
        };
        for c in Channel::ALL.iter().filter(|c| remote(c)) {
            let c = *c;
            match c.spec().carries {
                Carries::Kinematics => me.kinematics.push((
                    c,
                    Receiver::new(stream(c, layouts::KINEMATICS)),
                    iox.open_channel(c)?.publisher()?,
                )),
                Carries::Force => me.forces.push((
                    c,
                    Receiver::new(stream(c, layouts::FORCE)),
                    iox.open_channel(c)?.publisher()?,
                )),
                Carries::Bilateral => me.bilateral.push((
                    c,
                    Receiver::new(stream(c, layouts::BILATERAL)),
                    iox.open_channel(c)?.publisher()?,
                )),
                Carries::Telemetry => me.telemetry.push((
                    c,
                    Receiver::new(stream(c, layouts::TELEMETRY)),
                    iox.open_channel(c)?.publisher()?,
                )),
                Carries::Contact => me.contact.push((
                    c,
                    Receiver::new(stream(c, layouts::CONTACT)),
                    iox.open_channel(c)?.publisher()?,
                )),
                Carries::JointState | Carries::JointCommand => {}
            }
        }
        Ok(me)
    }

    fn outputs(&self) -> Pins {
        let mut pins = Pins::default();
        for (c, _, o) in &self.kinematics {
            pins[c.index()] = o.id();
        }
        for (c, _, o) in &self.forces {
            pins[c.index()] = o.id();
        }
        for (c, _, o) in &self.bilateral {
            pins[c.index()] = o.id();
        }
        for (c, _, o) in &self.telemetry {
            pins[c.index()] = o.id();
        }
        for (c, _, o) in &self.contact {
            pins[c.index()] = o.id();
        }
        pins
    }

    /// Republishes one data message of `channel`; first hands a bilateral sample's tick and
    /// hop to `report` (for the other site, whose sample it is).
    fn take(
        &mut self,
        channel: &str,
        bytes: &[u8],
        clock: &ClockEstimator,
        now: u64,
        report: &mut impl FnMut(Channel, u64, u32) -> Result<()>,
    ) -> Result<()> {
        fn carry<T: Payload>(
            list: &mut [(Channel, Receiver<T>, Outbox<T>)],
            channel: &str,
            bytes: &[u8],
            clock: &ClockEstimator,
            now: u64,
            report: &mut impl FnMut(Channel, u64, u32) -> Result<()>,
        ) -> Result<bool> {
            let Some((c, receiver, outbox)) = list.iter_mut().find(|(c, _, _)| c.name() == channel)
            else {
                return Ok(false);
            };
            if let Received::Deliver { frame, .. } = receiver.receive(bytes) {
                let sent_local = clock.to_local(frame.send_ns);
                let hop = now
                    .saturating_sub(sent_local)
                    .min(u64::from(u32::MAX))
                    .max(1) as u32;
                if c.spec().carries == Carries::Bilateral {
                    // Before the republish: the robot's answer to this sample, and so the other
                    // site's row of this tick, cannot reach the other site ahead of the report.
                    report(*c, frame.payload.header().tick, hop)?;
                }
                let published = clock.to_local(frame.payload.header().publish_ns);
                outbox.republish(frame.payload, published, hop)?;
            }
            Ok(true)
        }
        let known = carry(&mut self.bilateral, channel, bytes, clock, now, report)?
            || carry(&mut self.kinematics, channel, bytes, clock, now, report)?
            || carry(&mut self.forces, channel, bytes, clock, now, report)?
            || carry(&mut self.telemetry, channel, bytes, clock, now, report)?
            || carry(&mut self.contact, channel, bytes, clock, now, report)?;
        if !known {
            self.unknown += 1;
        }
        Ok(())
    }

    /// The peer's link started again: its streams' sequence numbers start again from 0.
    fn restart(&mut self) {
        fn reset<T: Pod, O>(list: &mut [(Channel, Receiver<T>, O)]) {
            for (_, r, _) in list {
                r.sequence.restart();
            }
        }
        reset(&mut self.kinematics);
        reset(&mut self.forces);
        reset(&mut self.bilateral);
        reset(&mut self.telemetry);
        reset(&mut self.contact);
    }

    /// The counts of `LinkSample`.
    fn figures(&self, f: &mut LinkSample) {
        fn add<T: Pod, O>(list: &[(Channel, Receiver<T>, O)], f: &mut LinkSample) {
            for (_, r, _) in list {
                f.received += r.received();
                f.lost += r.sequence.lost;
                f.reordered += r.sequence.stale;
                f.rejected += r.rejections.total();
            }
        }
        (f.received, f.lost, f.reordered, f.rejected) = (0, 0, 0, self.unknown);
        f.received += self.unknown;
        add(&self.kinematics, f);
        add(&self.forces, f);
        add(&self.bilateral, f);
        add(&self.telemetry, f);
        add(&self.contact, f);
    }
}

/// `hop` on the wire: the network hop of one of the peer's bilateral samples, as this link
/// measured it on receipt, sent back so that the peer's `latency.hlog` has it too.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct HopReport {
    /// The sample's tick.
    tick: u64,
    /// The hop, ns.
    hop_ns: u32,
    /// The bilateral channel's `Channel::index`.
    channel: u32,
}

/// Whether `channel` (a `Channel::index`) is a bilateral channel that `site`'s roles publish.
fn ours(site: Site, channel: u32) -> bool {
    Channel::ALL.get(channel as usize).is_some_and(|c| {
        c.spec().carries == Carries::Bilateral && site.processes().contains(&c.spec().producer)
    })
}

/// The inbound side: republishes the peer's samples (reporting their hops back), passes on the
/// hops the peer reports of ours, answers its pings, takes its answers to
/// ours, and publishes the link's figures once a second.
fn inbound(
    args: &LinkArgs,
    session: &zenoh::Session,
    from_peer: zenoh::pubsub::Subscriber<FifoChannelHandler<Sample>>,
    flags: Flags,
    to_main: mpsc::Sender<Told>,
) -> Result<()> {
    let Flags {
        stop,
        started,
        sent,
        dropped,
        t0,
    } = flags;
    let mut pinger = Pinger::new(session, args.site)?;
    let pong = declare(session, key(args.site, "pong"))?;
    // Samples that arrive before this site's start (in lockstep the master site may begin
    // first) are held, in order, and republished once the subscribers are pinned to the link.
    let mut held: Vec<(String, Vec<u8>)> = Vec::new();
    let mut flushed = false;
    let iox = Session::new(args.run_id, "link-in")?;
    let mut incoming = Incoming::open(&iox, args.site)?;
    let mut figures_out = iox.open::<LinkSample>(LINK_FIGURES)?.publisher()?;
    let mut hops_out = iox.open::<HopSample>(LINK_HOPS)?.publisher()?;
    let hop_wire = declare(session, key(args.site, "hop"))?;
    let mut report = |channel: Channel, tick: u64, hop_ns: u32| {
        let hop = HopReport {
            tick,
            hop_ns,
            channel: channel.index() as u32,
        };
        send(&hop_wire, bytemuck::bytes_of(&hop))
    };
    let _ = to_main.send(Told::Outputs(incoming.outputs()));
    let mut clock = ClockEstimator::with_window(PING_WINDOW);
    let mut told_start = false;
    // Whether the peer's link is in a handshake again (restarted): said once per restart.
    let mut peer_restarting = false;
    let mut estimated = false;
    let mut figures = LinkSample::default();
    let mut next_figures = monotonic_ns() + 1_000_000_000;
    let other = args.site.other();
    let prefix = key(other, "");
    loop {
        let wait = pinger
            .wait_ms(monotonic_ns())
            .min(if flushed { 100 } else { 5 });
        let arrived = from_peer.recv_timeout(Duration::from_millis(wait));
        let now = monotonic_ns();
        pinger.ping_if_due(flushed, t0.load(Ordering::SeqCst), now)?;
        if !flushed && started.load(Ordering::SeqCst) {
            flushed = true;
            for (channel, bytes) in held.drain(..) {
                incoming.take(&channel, &bytes, &clock, monotonic_ns(), &mut report)?;
            }
            held = Vec::new();
        }
        match arrived {
            Ok(Some(sample)) => {
                figures.last_heard_ns = now;
                let bytes = sample.payload().to_bytes();
                let what = sample
                    .key_expr()
                    .as_str()
                    .strip_prefix(prefix.as_str())
                    .unwrap_or("");
                if let Some(channel) = what.strip_prefix("data/") {
                    if flushed {
                        incoming.take(channel, &bytes, &clock, now, &mut report)?;
                    } else if held.len() < HELD_MAX {
                        held.push((channel.to_string(), bytes.to_vec()));
                    }
                } else if what == "hop" {
                    match bytemuck::try_pod_read_unaligned::<HopReport>(&bytes) {
                        // Only hops of this site's own bilateral samples have a tag here.
                        Ok(h) if ours(args.site, h.channel) => {
                            let sample = HopSample {
                                channel: h.channel,
                                hop_ns: h.hop_ns,
                                ..HopSample::default()
                            };
                            hops_out.publish(h.tick, sample, 0)?;
                        }
                        _ => incoming.unknown += 1,
                    }
                } else if what == "ping" {
                    if let Ok(p) = bytemuck::try_pod_read_unaligned::<Ping>(&bytes) {
                        let answer = p.answer(now, monotonic_ns());
                        send(&pong, bytemuck::bytes_of(&answer))?;
                    }
                } else if what == "pong" {
                    if let Ok(p) = bytemuck::try_pod_read_unaligned::<Ping>(&bytes) {
                        // A ping the estimator refuses is counted there.
                        let _ = clock.add(Timestamps::of(&p, now));
                    }
                } else if what == "start" && !told_start {
                    if let Ok(t0) = bytemuck::try_pod_read_unaligned::<u64>(&bytes) {
                        told_start = true;
                        let _ = to_main.send(Told::StartAt(clock.to_local(t0)));
                    }
                } else if what == "ready" {
                    let _ = to_main.send(Told::PeerReady);
                } else if what == "hello" {
                    let heard = bytemuck::try_pod_read_unaligned::<Hello>(&bytes)
                        .map_or(ANSWER, |h| h.heard);
                    if heard == NOT_HEARD {
                        // A peer link starting again (restarted): its streams number from 0.
                        incoming.restart();
                        if !peer_restarting {
                            warn!("the peer's link started again: its streams number from 0");
                        }
                    }
                    peer_restarting = heard == NOT_HEARD;
                    if heard != ANSWER {
                        say_hello(session, args, ANSWER);
                    }
                } else if what == "bye" {
                    // The peer ended its run: what it sent has all arrived (one session, in
                    // order). Silence from now on is the robots' watchdogs' to act on.
                    info!("the peer said bye");
                }
            }
            Ok(None) => {}
            Err(_) => return Ok(()),
        }
        if now >= next_figures || stop.load(Ordering::SeqCst) {
            incoming.figures(&mut figures);
            figures.sent = sent.load(Ordering::Relaxed);
            figures.dropped_local = dropped.load(Ordering::Relaxed);
            if let Some(e) = clock.estimate() {
                figures.offset_ns = e.offset_ns;
                figures.uncertainty_ns = e.uncertainty_ns;
            }
            figures.round_trip_p50_ns = clock.round_trip_p50().unwrap_or(0);
            figures.round_trip_p99_ns = clock.round_trip_p99().unwrap_or(0);
            figures.pings = clock.accepted();
            figures_out.publish(0, figures, 0)?;
            next_figures = now + 1_000_000_000;
            let stopping = stop.load(Ordering::SeqCst);
            if !estimated && figures.pings > 0 {
                estimated = true;
                clock_said(&figures, "clock estimate: the first");
            } else if stopping {
                clock_said(&figures, "clock estimate: the last");
            } else {
                debug!(
                    offset_us = figures.offset_ns as f64 / 1e3,
                    uncertainty_us = figures.uncertainty_ns as f64 / 1e3,
                    pings = figures.pings,
                    sent = figures.sent,
                    received = figures.received,
                    lost = figures.lost,
                    dropped_local = figures.dropped_local,
                    "link figures"
                );
            }
            if stopping {
                return Ok(());
            }
        }
    }
}

/// Logs the clock estimate of `f` at info.
fn clock_said(f: &LinkSample, what: &str) {
    info!(
        offset_us = f.offset_ns as f64 / 1e3,
        uncertainty_us = f.uncertainty_ns as f64 / 1e3,
        round_trip_p50_us = f.round_trip_p50_ns as f64 / 1e3,
        round_trip_p99_us = f.round_trip_p99_ns as f64 / 1e3,
        pings = f.pings,
        "{what}"
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_transport::service::remove_run_files;

    const A: PublisherId = [1, 0];
    const B: PublisherId = [2, 0];

    /// What `Drops` counts over samples taken as (publisher, seq, the inbox's rejections so far):
    /// the drops before each, and the total.
    fn drops(taken: &[(PublisherId, u64, u64)]) -> (Vec<u64>, u64) {
        let mut d = Drops::default();
        let each = taken
            .iter()
            .map(|&(origin, seq, rejected)| d.took(origin, seq, rejected))
            .collect();
        (each, d.dropped)
    }

    #[test]
    fn numbers_skipped_between_two_samples() {
        assert_eq!(skipped(4, 5), 0, "consecutive");
        assert_eq!(skipped(4, 9), 4, "5..=8 never taken");
        assert_eq!(skipped(4, 4), 0, "the same number again");
        assert_eq!(skipped(4, 0), 0, "backwards: a new stream");
        assert_eq!(skipped(u64::MAX, 0), 0);
        assert_eq!(skipped(0, u64::MAX), u64::MAX - 1);
    }

    #[test]
    fn gaps_in_one_publisher_s_numbers_are_drops() {
        let consecutive: Vec<_> = (0..5).map(|s| (A, s, 0)).collect();
        assert_eq!(drops(&consecutive), (vec![0; 5], 0));
        assert_eq!(
            drops(&[(A, 0, 0), (A, 1, 0), (A, 5, 0), (A, 6, 0), (A, 16, 0)]),
            (vec![0, 0, 3, 0, 9], 12)
        );
    }

    #[test]
    fn a_restarted_publisher_starts_a_new_stream_not_a_drop() {
        // Numbers going backwards: the publisher numbers from 0 again; a gap after counts.
        assert_eq!(
            drops(&[(A, 7, 0), (A, 8, 0), (A, 0, 0), (A, 1, 0), (A, 3, 0)]),
            (vec![0, 0, 0, 0, 1], 1)
        );
        // Another publisher (pinned anew), even numbering ahead of the first's.
        assert_eq!(
            drops(&[(A, 7, 0), (B, 20, 0), (B, 21, 0), (A, 9, 0)]),
            (vec![0, 0, 0, 0], 0)
        );
    }

    #[test]
    fn the_first_sample_counts_nothing_before_it() {
        // A restarted link meets the roles' numbering well under way.
        assert_eq!(drops(&[(A, 50_000, 0), (A, 50_001, 0)]), (vec![0, 0], 0));
    }

    #[test]
    fn a_sample_the_inbox_refused_is_not_a_drop() {
        // 2 was read and refused (unreadable): the gap 1 → 3 is no drop; of 4, 5 and 6 one more
        // was refused and two dropped.
        assert_eq!(
            drops(&[(A, 0, 0), (A, 1, 0), (A, 3, 1), (A, 7, 2)]),
            (vec![0, 0, 0, 2], 2)
        );
        // Refusals counted before the first sample are not taken off a later gap.
        assert_eq!(drops(&[(A, 0, 5), (A, 3, 5)]), (vec![0, 2], 2));
    }

    /// Removes the run's files however the test ends.
    struct Cleanup(u64);

    impl Drop for Cleanup {
        fn drop(&mut self) {
            remove_run_files(self.0);
        }
    }

    /// A zenoh session that meets nobody: its subscribers get its own puts only.
    fn alone() -> zenoh::Session {
        let mut config = zenoh::Config::default();
        for (key, value) in [
            ("mode", "\"peer\""),
            ("scouting/multicast/enabled", "false"),
            ("scouting/gossip/enabled", "false"),
            ("listen/endpoints", "[]"),
            ("connect/endpoints", "[]"),
        ] {
            config.insert_json5(key, value).unwrap();
        }
        zenoh::open(config).wait().unwrap()
    }

    /// The link's outbound side over the run's real services, a master site's, with subscriber
    /// buffers of four: samples published faster than it drains are dropped by iceoryx2 and
    /// counted, the rest sent, and a restarted role's new numbering is no drop.
    #[test]
    fn an_overfilled_subscriber_s_drops_are_counted_and_the_rest_sent() {
        let run_id = monotonic_ns() ^ (u64::from(std::process::id()) << 40);
        let _cleanup = Cleanup(run_id);
        let supervisor = Session::new(run_id, "supervisor").unwrap();
        let _services: Vec<_> = Channel::ALL
            .into_iter()
            .map(|c| supervisor.create_channel(c).unwrap())
            .collect();
        let zenoh = alone();
        let on_wire = zenoh
            .declare_subscriber(key(Site::Master, "data/**"))
            .with(zenoh::handlers::FifoChannel::new(64))
            .wait()
            .unwrap();
        let link = Session::new(run_id, "link").unwrap();
        let mut out = Outgoing::open(&link, &zenoh, Site::Master, 4).unwrap();
        let roles = Session::new(run_id, "roles").unwrap();
        let (hot, handle) = (Channel::MasterToSlave, Channel::MasterHandle);
        let mut to_slave = roles
            .open_channel::<BilateralSample>(hot)
            .unwrap()
            .publisher()
            .unwrap();
        let open_handle = || {
            roles
                .open_channel::<KinematicsSample>(handle)
                .unwrap()
                .publisher()
                .unwrap()
        };
        let mut x = open_handle();
        let mut pins = Pins::default();
        (pins[hot.index()], pins[handle.index()]) = (to_slave.id(), x.id());
        out.pin(&pins);
        let (sent, dropped) = (AtomicU64::new(0), AtomicU64::new(0));
        let publish = |to_slave: &mut Outbox<BilateralSample>,
                       x: &mut Outbox<KinematicsSample>,
                       ticks: std::ops::Range<u64>| {
            for k in ticks {
                to_slave.publish(k, BilateralSample::default(), 0).unwrap();
                x.publish(k, KinematicsSample::default(), 0).unwrap();
            }
        };
        let counts = |sent: &AtomicU64, dropped: &AtomicU64| {
            (
                sent.load(Ordering::Relaxed),
                dropped.load(Ordering::Relaxed),
            )
        };
        // Tick 0, taken as it comes: where each publisher's numbering starts.
        publish(&mut to_slave, &mut x, 0..1);
        out.send_all(&sent, &dropped).unwrap();
        assert_eq!(counts(&sent, &dropped), (2, 0));
        // Ten ticks into buffers of four before the link drains: iceoryx2 keeps the newest four
        // of each channel and drops the oldest six.
        publish(&mut to_slave, &mut x, 1..11);
        out.send_all(&sent, &dropped).unwrap();
        assert_eq!(counts(&sent, &dropped), (2 + 2 * 4, 2 * 6));
        assert_eq!(
            (out.hot.drops.dropped, out.kinematics[0].drops.dropped),
            (6, 6)
        );
        // The handle's role restarted: its new publisher numbers from 0 and is pinned anew.
        drop(x);
        let mut x = open_handle();
        pins[handle.index()] = x.id();
        out.pin(&pins);
        publish(&mut to_slave, &mut x, 11..13);
        out.send_all(&sent, &dropped).unwrap();
        assert_eq!(counts(&sent, &dropped), (10 + 2 * 2, 12));
        assert_eq!(out.dropped(), 12);
        // What was sent went out on the wire: the newest four of the overfilled ticks.
        let mut peer = Receiver::new(stream::<BilateralSample>(hot, layouts::BILATERAL));
        let mut ticks = Vec::new();
        while let Ok(Some(sample)) = on_wire.try_recv() {
            if sample.key_expr().as_str().ends_with(hot.name())
                && let Received::Deliver { frame, .. } = peer.receive(&sample.payload().to_bytes())
            {
                ticks.push(frame.payload.header.tick);
            }
        }
        assert_eq!(ticks, [0, 7, 8, 9, 10, 11, 12]);
        // The drops were said at once; more within the second wait for it, or for the end.
        assert_eq!(out.warned, 12);
        out.hot.drops.dropped += 1;
        out.warn_drops(out.warned_ns + WARN_DROPS_EVERY_NS - 1, false);
        assert_eq!(out.warned, 12, "within a second of the last warning");
        out.warn_drops(out.warned_ns + WARN_DROPS_EVERY_NS, false);
        assert_eq!(out.warned, 13, "a second later");
        out.hot.drops.dropped += 1;
        out.warn_drops(out.warned_ns + 1, true);
        assert_eq!(out.warned, 14, "at the end, whenever it comes");
    }
}
