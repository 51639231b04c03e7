//! `teleop-relay tcp|udp --listen ADDR --target ADDR [--delay-ms D] [--jitter-ms J] [--loss P]
//! [--seed S]`: the test helper relay as a process, so that a test can start it (in a network
//! namespace too) between two sites. Prints `listening ADDR` once bound (port 0 picks one).
//!
//! It ends with exit 0 on SIGTERM, SIGINT or SIGHUP, and when the thread that started it dies
//! (PR_SET_PDEATHSIG): a test that fails or panics leaves no relay behind. Ending, it prints
//! on stderr how long it held the units of each direction (`held to-target: …`): its own share
//! of the hop a benchmark measured through it.
//!
//! Its own tests start it by `CARGO_BIN_EXE_teleop-relay`; another package's tests find it in
//! the target directory beside their own binaries (`target/release/teleop-relay`), which
//! `cargo test --workspace` builds.

use std::io::Write;
use std::net::{SocketAddr, TcpListener, UdpSocket};

use clap::{Parser, ValueEnum};
use nix::sys::signal::{SigSet, Signal};
use std::sync::Arc;
use teleop_relay::{Config, Stays};

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Proto {
    Tcp,
    Udp,
}

/// Forwards TCP (order kept) or UDP between --listen and --target, holding each segment or
/// datagram for delay ± jitter (uniform, seeded) and dropping a seeded share of UDP datagrams.
#[derive(Debug, Parser)]
#[command(name = "teleop-relay")]
struct Args {
    /// What to relay.
    proto: Proto,
    /// Where the client connects or sends (port 0: any free port).
    #[arg(long)]
    listen: SocketAddr,
    /// Where the relay forwards to.
    #[arg(long)]
    target: SocketAddr,
    /// UDP: keep the datagrams' order (jitter as queues make it); without it they may overtake
    /// each other.
    #[arg(long)]
    keep_order: bool,
    /// Mean hold, ms, each direction.
    #[arg(long, default_value_t = 0.0)]
    delay_ms: f64,
    /// Uniform jitter, ± ms (at most the delay).
    #[arg(long, default_value_t = 0.0)]
    jitter_ms: f64,
    /// Share of UDP datagrams dropped, each direction, 0..=1.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Seeds the delay and loss draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn main() {
    let args = Args::parse();
    // A mistake in the arguments is a mistake in the test: say which and stop.
    let fail = |msg: String| -> ! {
        eprintln!("teleop-relay: {msg}");
        std::process::exit(2)
    };
    if !(args.delay_ms >= 0.0 && args.jitter_ms >= 0.0 && args.jitter_ms <= args.delay_ms) {
        fail(format!(
            "need 0 ≤ jitter ≤ delay, got delay {} ms, jitter {} ms",
            args.delay_ms, args.jitter_ms
        ));
    }
    if !(0.0..=1.0).contains(&args.loss) {
        fail(format!("--loss {} is not in 0..=1", args.loss));
    }
    let config = Config {
        delay_ns: (args.delay_ms * 1e6).round() as u64,
        jitter_ns: (args.jitter_ms * 1e6).round() as u64,
        loss: args.loss,
        seed: args.seed,
        keep_order: args.keep_order,
    };

    // Before any thread exists, so that every thread inherits the mask and the signals stay
    // pending for `wait` below instead of killing the process mid-write.
    let mut signals = SigSet::empty();
    for s in [Signal::SIGTERM, Signal::SIGINT, Signal::SIGHUP] {
        signals.add(s);
    }
    if let Err(e) = signals.thread_block() {
        fail(format!("blocking signals: {e}"));
    }
    let parent = nix::unistd::getppid();
    if let Err(e) = nix::sys::prctl::set_pdeathsig(Signal::SIGTERM) {
        fail(format!("PR_SET_PDEATHSIG: {e}"));
    }
    // The parent may have died before prctl took effect: then no signal will come.
    if nix::unistd::getppid() != parent {
        std::process::exit(0);
    }

    let announce = |addr: std::io::Result<SocketAddr>| {
        let addr = addr.unwrap_or_else(|e| fail(format!("local address: {e}")));
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening {addr}");
        let _ = out.flush();
    };
    let target = args.target;
    let stays = Arc::new(Stays::default());
    let held = stays.clone();
    match args.proto {
        Proto::Udp => {
            let socket = UdpSocket::bind(args.listen)
                .unwrap_or_else(|e| fail(format!("binding udp {}: {e}", args.listen)));
            announce(socket.local_addr());
            std::thread::spawn(move || {
                if let Err(e) = teleop_relay::run_udp(config, socket, target, stays) {
                    fail(format!("udp relay to {target}: {e}"));
                }
            });
        }
        Proto::Tcp => {
            let listener = TcpListener::bind(args.listen)
                .unwrap_or_else(|e| fail(format!("binding tcp {}: {e}", args.listen)));
            announce(listener.local_addr());
            std::thread::spawn(move || {
                if let Err(e) = teleop_relay::run_tcp(config, listener, target, stays) {
                    fail(format!("tcp relay to {target}: {e}"));
                }
            });
        }
    }

    // Blocks until one of the signals arrives; then the process ends with everything in it.
    match signals.wait() {
        Ok(_) => {
            eprintln!("teleop-relay: held {}", held.report());
            std::process::exit(0)
        }
        Err(e) => fail(format!("waiting for a signal: {e}")),
    }
}
