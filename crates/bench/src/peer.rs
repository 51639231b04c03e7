//! The ponger: the loop that answers pings, run by `teleop bench-peer` (the other process, started
//! by the pinger with its half of every transport) or by a thread of the pinger's own process.
//!
//! Control goes over the peer's stdin and stdout, one line each way, between rounds only:
//! `round <transport> <payload> <first seq>` → `go`, the round, → `done <answered> <cpu ns>`;
//! `quit` (or the end of stdin) ends the process.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::os::fd::RawFd;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::mpsc;

use anyhow::{Context, Result, anyhow, bail};
use teleop_transport::clock::tighten_timer_slack;
use teleop_transport::{shutdown, sys};

use super::payload::Size;
use super::thread_cpu_ns;
use super::transport::{
    FLAG_LAST, FLAG_WARMUP, IoxSessions, Stamp, ThreadEnd, Transport, Which, iox_end, ponger_fd_end,
};

/// How long a ponger waits for the next ping before it calls the pinger gone.
pub const SILENCE_NS: u64 = 5_000_000_000;

/// What a round cost the ponger.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Served {
    /// Pings answered, warm-up not counted.
    pub answered: u64,
    /// CPU time of the ponger's thread during the round, ns.
    pub cpu_ns: u64,
}

/// Answers pings from `first_seq` on until the one flagged last.
pub fn serve(end: &mut dyn Transport, first_seq: u64) -> Result<Served> {
    let cpu = thread_cpu_ns();
    let mut answered = 0;
    let mut seq = first_seq;
    loop {
        let Some((ping, at)) = end.recv(seq, SILENCE_NS)? else {
            bail!("ping {seq} did not arrive");
        };
        end.send(&Stamp {
            seq,
            flags: ping.flags,
            sent_ns: 0,
            echo: [ping.sent_ns, at],
        })?;
        if ping.flags & FLAG_WARMUP == 0 {
            answered += 1;
        }
        seq += 1;
        if ping.flags & FLAG_LAST != 0 {
            break;
        }
    }
    Ok(Served {
        answered,
        cpu_ns: thread_cpu_ns().saturating_sub(cpu),
    })
}

/// The ponger's side, wherever it runs.
pub trait Ponger {
    /// Tells the ponger to answer `which` at `size` from `first_seq`; returns once it waits.
    fn start(&mut self, which: Which, size: Size, first_seq: u64) -> Result<()>;
    /// Waits for the ponger's account of the round.
    fn finish(&mut self) -> Result<Served>;
}

// ---------------------------------------------------------------------------------------------
// The other process.

/// `teleop bench-peer`: the arguments the pinger hands its peer.
#[derive(Debug, Clone, clap::Args)]
pub struct PeerArgs {
    /// The run id (hex).
    #[arg(long, value_parser = parse_hex)]
    pub run_id: u64,
    /// The inherited descriptors: udp, unix, ping pipe read end, pong pipe write end.
    #[arg(long, value_delimiter = ',')]
    pub fds: Vec<RawFd>,
    /// The payload sizes (bytes).
    #[arg(long, value_delimiter = ',', value_parser = Size::parse)]
    pub payload: Vec<Size>,
    /// The transports.
    #[arg(long, value_delimiter = ',', value_parser = Which::parse)]
    pub transport: Vec<Which>,
    /// The spin budget of `iceoryx2-spin`, ns.
    #[arg(long)]
    pub spin_ns: u64,
    /// Where the pinger's zenoh sessions listen, `<transport>=<locator>` (feature `net`).
    #[arg(long)]
    pub locator: Vec<String>,
}

fn parse_hex(s: &str) -> Result<u64, String> {
    u64::from_str_radix(s, 16).map_err(|e| e.to_string())
}

/// The peer process: opens its end of every transport, then answers rounds until told to quit.
pub fn main(args: &PeerArgs) -> Result<()> {
    // As the pinger: before the first zenoh session and any other thread.
    #[cfg(feature = "net")]
    if args.transport.iter().any(|w| w.is_zenoh()) {
        teleop_link::config::use_one_worker()?;
    }
    shutdown::install();
    tighten_timer_slack();
    let fds: [RawFd; 4] = args
        .fds
        .clone()
        .try_into()
        .map_err(|_| anyhow!("--fds takes four descriptors"))?;
    // Adopted once, here: the pinger handed them to this process alone.
    let fds = fds
        .map(sys::adopt_inherited)
        .into_iter()
        .collect::<std::io::Result<Vec<_>>>()
        .context("the inherited descriptors")?;
    let fds: [std::os::fd::OwnedFd; 4] = fds.try_into().expect("four descriptors");
    let sessions = IoxSessions::join(args.run_id, "bench-ponger")?;
    // Declared before the ends, so closed after them, when `main` returns: no zenoh task is
    // left to outlive the process's work.
    #[cfg(feature = "net")]
    let zenoh = super::net::ZenohSessions::connect(&args.locator)?;
    #[cfg(not(feature = "net"))]
    if !args.locator.is_empty() {
        bail!("--locator needs a build with `--features net`");
    }
    let mut ends: HashMap<(Which, Size), Box<dyn Transport>> = HashMap::new();
    for &which in args.transport.iter().filter(|w| w.is_ipc()) {
        for &size in &args.payload {
            let end: Box<dyn Transport> = match which {
                Which::Udp | Which::Unix | Which::Pipe => {
                    Box::new(ponger_fd_end(which, &fds, size.bytes())?)
                }
                #[cfg(feature = "net")]
                Which::ZenohTcp | Which::ZenohUdp => Box::new(zenoh.end(which, size, false)?),
                _ => iox_end(&sessions, which, size, false, args.spin_ns)?,
            };
            ends.insert((which, size), end);
        }
    }
    // "ready" promises the pinger that its pings will be heard: a zenoh end waits until the
    // pinger's subscribers are known to its session.
    let until = teleop_transport::clock::monotonic_ns() + 10_000_000_000;
    for end in ends.values_mut() {
        end.ready(until)?;
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready")?;
    out.flush()?;
    for line in std::io::stdin().lock().lines() {
        let line = line?;
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["round", which, size, first] => {
                let key = (
                    Which::parse(which).map_err(anyhow::Error::msg)?,
                    Size::parse(size).map_err(anyhow::Error::msg)?,
                );
                let end = ends
                    .get_mut(&key)
                    .ok_or_else(|| anyhow!("no end for {which} {size}"))?;
                writeln!(out, "go")?;
                out.flush()?;
                let served = serve(end.as_mut(), first.parse()?)?;
                writeln!(out, "done {} {}", served.answered, served.cpu_ns)?;
                out.flush()?;
            }
            ["quit"] => break,
            _ => bail!("unknown command `{line}`"),
        }
    }
    Ok(())
}

/// The running peer process, seen from the pinger.
pub struct PeerProcess {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    /// User + system CPU of the whole process (set-up included), s, once reaped.
    pub cpu_s: Option<f64>,
}

impl PeerProcess {
    /// Starts `teleop bench-peer` (this executable), handing it `fds` (their close-on-exec flag
    /// cleared in the child only), pinned to `cpu` if given; it dies with the pinger. Returns
    /// once it has opened every end.
    pub fn spawn(
        run_id: u64,
        fds: [RawFd; 4],
        payloads: &[Size],
        transports: &[Which],
        locators: &[String],
        spin_ns: u64,
        cpu: Option<usize>,
    ) -> Result<PeerProcess> {
        let exe = std::env::current_exe().context("locating the teleop executable")?;
        let list = |v: Vec<String>| v.join(",");
        let mut command = Command::new(exe);
        command
            .arg("bench-peer")
            .arg("--run-id")
            .arg(format!("{run_id:016x}"))
            .arg("--fds")
            .arg(list(fds.iter().map(|f| f.to_string()).collect()))
            .arg("--payload")
            .arg(list(
                payloads.iter().map(|s| s.bytes().to_string()).collect(),
            ))
            .arg("--transport")
            .arg(list(
                transports.iter().map(|w| w.name().to_string()).collect(),
            ))
            .arg("--spin-ns")
            .arg(spin_ns.to_string())
            .args(locators.iter().flat_map(|l| ["--locator", l.as_str()]))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped());
        let setup = sys::ChildSetup {
            cpu,
            inherit: fds.to_vec(),
            ..sys::ChildSetup::default()
        };
        let mut child = sys::spawn(&mut command, &setup).with_context(|| match cpu {
            Some(cpu) => format!("starting the bench peer on CPU {cpu}"),
            None => "starting the bench peer".to_string(),
        })?;
        let stdin = child.stdin.take().expect("piped stdin");
        let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
        let mut peer = PeerProcess {
            child,
            stdin,
            stdout,
            cpu_s: None,
        };
        peer.expect("ready")?;
        Ok(peer)
    }

    fn line(&mut self) -> Result<String> {
        let mut line = String::new();
        if self.stdout.read_line(&mut line)? == 0 {
            bail!("the bench peer ended");
        }
        Ok(line.trim().to_string())
    }

    fn expect(&mut self, word: &str) -> Result<()> {
        let line = self.line()?;
        if line != word {
            bail!("the bench peer said `{line}`, expected `{word}`");
        }
        Ok(())
    }

    /// Asks the peer to quit, waits for it (SIGKILL after 2 s) and records its CPU time.
    pub fn stop(&mut self) {
        let _ = writeln!(self.stdin, "quit");
        let _ = self.stdin.flush();
        let pid = self.child.id() as i32;
        let until = std::time::Instant::now() + std::time::Duration::from_secs(2);
        let exit = loop {
            if let Some(e) = sys::reap(pid, false) {
                break Some(e);
            }
            if std::time::Instant::now() > until {
                // Said aloud: a peer that does not end by itself (a zenoh thread, say) is a bug.
                tracing::warn!("the bench peer did not quit within 2 s; killing it");
                let _ = sys::send_signal(pid, libc::SIGKILL);
                break sys::reap(pid, true);
            }
            std::thread::sleep(std::time::Duration::from_millis(2));
        };
        self.cpu_s = exit.map(|e| e.cpu_s);
    }
}

impl Ponger for PeerProcess {
    fn start(&mut self, which: Which, size: Size, first_seq: u64) -> Result<()> {
        writeln!(
            self.stdin,
            "round {} {} {first_seq}",
            which.name(),
            size.bytes()
        )?;
        self.stdin.flush()?;
        self.expect("go")
    }

    fn finish(&mut self) -> Result<Served> {
        let line = self.line()?;
        match line.split_whitespace().collect::<Vec<_>>().as_slice() {
            ["done", answered, cpu] => Ok(Served {
                answered: answered.parse()?,
                cpu_ns: cpu.parse()?,
            }),
            _ => bail!("the bench peer said `{line}`"),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// A thread of the pinger's process.

enum Control {
    Round(Size, u64),
    Quit,
}

enum Reply {
    Go,
    Done(Result<Served, String>),
}

/// The ponger thread of the in-process transport.
pub struct PongerThread {
    commands: mpsc::Sender<Control>,
    replies: mpsc::Receiver<Reply>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl PongerThread {
    /// Starts the thread with its ends (one per size).
    pub fn spawn(ends: Vec<(Size, ThreadEnd)>) -> PongerThread {
        let (commands, command_rx) = mpsc::channel();
        let (reply_tx, replies) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("bench-ponger".into())
            .spawn(move || {
                let mut ends: HashMap<Size, ThreadEnd> = ends.into_iter().collect();
                while let Ok(Control::Round(size, first)) = command_rx.recv() {
                    let Some(end) = ends.get_mut(&size) else {
                        let _ = reply_tx.send(Reply::Done(Err(format!("no end for {size}"))));
                        continue;
                    };
                    let _ = reply_tx.send(Reply::Go);
                    let served = serve(end, first).map_err(|e| format!("{e:#}"));
                    let _ = reply_tx.send(Reply::Done(served));
                }
            })
            .expect("spawning the ponger thread");
        PongerThread {
            commands,
            replies,
            handle: Some(handle),
        }
    }

    /// Ends the thread.
    pub fn stop(&mut self) {
        let _ = self.commands.send(Control::Quit);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Ponger for PongerThread {
    fn start(&mut self, _: Which, size: Size, first_seq: u64) -> Result<()> {
        self.commands
            .send(Control::Round(size, first_seq))
            .map_err(|_| anyhow!("the ponger thread is gone"))?;
        match self.replies.recv() {
            Ok(Reply::Go) => Ok(()),
            Ok(Reply::Done(Err(e))) => bail!("{e}"),
            _ => bail!("the ponger thread is gone"),
        }
    }

    fn finish(&mut self) -> Result<Served> {
        match self.replies.recv() {
            Ok(Reply::Done(r)) => r.map_err(anyhow::Error::msg),
            _ => bail!("the ponger thread is gone"),
        }
    }
}
