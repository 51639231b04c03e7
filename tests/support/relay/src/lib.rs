//! A relay between a listen address and a target that holds each TCP segment or UDP datagram for
//! a seeded delay with uniform jitter and, on UDP, drops a seeded share of datagrams: the delay,
//! jitter and loss that netem would add, for a kernel without netem (issue 11's tests).
//!
//! Every draw is a pure function of the seed, the direction and the unit's index, so a test can
//! compute exactly which datagrams a run drops (`Config::dropped`). Threads block on their socket,
//! a condition variable or a channel: nothing polls.

#![deny(missing_docs)]

mod stays;
pub mod uninterrupted;
pub use stays::Stays;

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Which way a unit travels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From the listen side's peer to the target.
    ToTarget = 0,
    /// From the target back to the listen side's peer.
    ToClient = 1,
}

impl Direction {
    /// `to-target` or `to-client`.
    pub fn name(self) -> &'static str {
        match self {
            Direction::ToTarget => "to-target",
            Direction::ToClient => "to-client",
        }
    }
}

/// What the relay adds, both directions alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Mean hold, ns.
    pub delay_ns: u64,
    /// Each unit is held `delay ± jitter`, uniformly (ns, at most `delay_ns`).
    pub jitter_ns: u64,
    /// Probability that a UDP datagram is dropped, 0..=1 (TCP loses nothing: it would
    /// retransmit).
    pub loss: f64,
    /// Seeds every draw.
    pub seed: u64,
    /// UDP only: datagrams leave in the order they came, each no earlier than its draw (jitter
    /// as a network's queues make it, which rarely reorder); without it they may overtake each
    /// other.
    pub keep_order: bool,
}

/// The splitmix64 finaliser (Steele, Lea, Flood, "Fast splittable pseudorandom number
/// generators", OOPSLA 2014): a bijective mix with full avalanche, so consecutive indices give
/// independent-looking draws.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Keeps the delay draws independent of the loss draws of the same unit.
const DELAY_STREAM: u64 = 1;
const LOSS_STREAM: u64 = 2;

impl Config {
    /// A uniform draw in `[0, 1)` for one unit: `(seed, stream, direction, connection, index)`.
    fn uniform(&self, stream: u64, dir: Direction, conn: u64, index: u64) -> f64 {
        let mut h = splitmix64(self.seed);
        for word in [stream, dir as u64, conn, index] {
            h = splitmix64(h ^ word);
        }
        // The top 53 bits: every value exactly representable, 1.0 excluded.
        (h >> 11) as f64 / (1u64 << 53) as f64
    }

    /// How long unit `index` of connection `conn` (0 on UDP) going `dir` is held:
    /// `delay − jitter + u · 2 · jitter`, `u` uniform in `[0, 1)`.
    pub fn hold(&self, dir: Direction, conn: u64, index: u64) -> Duration {
        let u = self.uniform(DELAY_STREAM, dir, conn, index);
        let spread = (u * (2 * self.jitter_ns) as f64) as u64;
        // Saturating: a `Config` built in code may break the CLI's `jitter ≤ delay` rule.
        Duration::from_nanos(self.delay_ns.saturating_sub(self.jitter_ns) + spread)
    }

    /// Whether UDP datagram `index` (counted from 0 per direction) going `dir` is dropped.
    pub fn dropped(&self, dir: Direction, index: u64) -> bool {
        self.loss > 0.0 && self.uniform(LOSS_STREAM, dir, 0, index) < self.loss
    }
}

/// One held unit: when it is due, its arrival index (breaks ties in arrival order), its bytes.
type Held = Reverse<(Instant, u64, Instant, Vec<u8>)>;

/// Units waiting for their time, earliest first. UDP units may overtake each other (as on a real
/// network with jitter); TCP keeps its own order (`pipe`).
struct Schedule {
    queue: Mutex<BinaryHeap<Held>>,
    ready: Condvar,
}

impl Schedule {
    fn new() -> Arc<Self> {
        Arc::new(Schedule {
            queue: Mutex::new(BinaryHeap::new()),
            ready: Condvar::new(),
        })
    }

    fn push(&self, due: Instant, index: u64, arrival: Instant, bytes: Vec<u8>) {
        self.queue
            .lock()
            .unwrap()
            .push(Reverse((due, index, arrival, bytes)));
        self.ready.notify_one();
    }

    /// Blocks until the earliest unit is due, and returns it with its arrival.
    fn pop(&self) -> (Instant, Vec<u8>) {
        let mut queue = self.queue.lock().unwrap();
        loop {
            let wait = match queue.peek() {
                None => None,
                Some(Reverse((due, _, _, _))) => {
                    let now = Instant::now();
                    if *due <= now {
                        let (_, _, arrival, bytes) = queue.pop().unwrap().0;
                        return (arrival, bytes);
                    }
                    Some(*due - now)
                }
            };
            queue = match wait {
                None => self.ready.wait(queue).unwrap(),
                // Woken early by a push (maybe of an earlier unit): look again.
                Some(d) => self.ready.wait_timeout(queue, d).unwrap().0,
            };
        }
    }
}

/// The largest UDP payload.
const DATAGRAM_MAX: usize = 65_536;

/// Relays UDP between the peer that sends to `listen` and `target`, forever. One peer pair: the
/// listen side answers whoever sent to it last (a link has exactly one peer). Each datagram's
/// stay is recorded in `stays`.
pub fn run_udp(
    config: Config,
    listen: UdpSocket,
    target: SocketAddr,
    stays: Arc<Stays>,
) -> std::io::Result<()> {
    let any: SocketAddr = if target.is_ipv4() {
        "0.0.0.0:0".parse().unwrap()
    } else {
        "[::]:0".parse().unwrap()
    };
    let upstream = Arc::new(UdpSocket::bind(any)?);
    upstream.connect(target)?;
    let listen = Arc::new(listen);
    let client: Arc<Mutex<Option<SocketAddr>>> = Arc::new(Mutex::new(None));

    let to_target = Schedule::new();
    let to_client = Schedule::new();

    // Receivers: stamp, draw, queue.
    {
        let (listen, to_target, client) = (listen.clone(), to_target.clone(), client.clone());
        std::thread::spawn(move || {
            let mut buf = vec![0u8; DATAGRAM_MAX];
            let mut index = 0u64;
            let mut last_due = Instant::now();
            loop {
                let Ok((n, from)) = listen.recv_from(&mut buf) else {
                    continue;
                };
                let now = Instant::now();
                *client.lock().unwrap() = Some(from);
                if !config.dropped(Direction::ToTarget, index) {
                    let mut due = now + config.hold(Direction::ToTarget, 0, index);
                    if config.keep_order {
                        due = due.max(last_due);
                        last_due = due;
                    }
                    to_target.push(due, index, now, buf[..n].to_vec());
                }
                index += 1;
            }
        });
    }
    {
        let (upstream, to_client) = (upstream.clone(), to_client.clone());
        std::thread::spawn(move || {
            let mut buf = vec![0u8; DATAGRAM_MAX];
            let mut index = 0u64;
            let mut last_due = Instant::now();
            loop {
                // A connected UDP socket reports an earlier ICMP "port unreachable" as an error
                // here: the target is not up yet, which is no datagram.
                let Ok(n) = upstream.recv(&mut buf) else {
                    continue;
                };
                let now = Instant::now();
                if !config.dropped(Direction::ToClient, index) {
                    let mut due = now + config.hold(Direction::ToClient, 0, index);
                    if config.keep_order {
                        due = due.max(last_due);
                        last_due = due;
                    }
                    to_client.push(due, index, now, buf[..n].to_vec());
                }
                index += 1;
            }
        });
    }
    // Senders: each datagram at its time. A send that fails is a datagram lost, as on a network.
    {
        let (listen, to_client, stays) = (listen.clone(), to_client.clone(), stays.clone());
        std::thread::spawn(move || {
            loop {
                let (arrival, bytes) = to_client.pop();
                if let Some(peer) = *client.lock().unwrap()
                    && listen.send_to(&bytes, peer).is_ok()
                {
                    stays.record(Direction::ToClient, arrival);
                }
            }
        });
    }
    loop {
        let (arrival, bytes) = to_target.pop();
        if upstream.send(&bytes).is_ok() {
            stays.record(Direction::ToTarget, arrival);
        }
    }
}

/// Relays every TCP connection accepted on `listen` to a new connection to `target`, forever.
/// Each segment's stay is recorded in `stays`.
pub fn run_tcp(
    config: Config,
    listen: TcpListener,
    target: SocketAddr,
    stays: Arc<Stays>,
) -> std::io::Result<()> {
    for (conn, accepted) in (0u64..).zip(listen.incoming()) {
        let Ok(client) = accepted else { continue };
        // A target that is not there: close the client's connection, as a refused hop would.
        let Ok(server) = TcpStream::connect(target) else {
            continue;
        };
        let _ = client.set_nodelay(true);
        let _ = server.set_nodelay(true);
        let ends = (client.try_clone()?, server.try_clone()?);
        pipe(config, conn, Direction::ToTarget, ends, stays.clone());
        pipe(
            config,
            conn,
            Direction::ToClient,
            (server, client),
            stays.clone(),
        );
    }
    Ok(())
}

/// Carries `from` to `to` with each segment (one `read`) held for its draw, order kept: a
/// segment is never due before the one ahead of it (`due = max(arrival + hold, previous due)`).
fn pipe(
    config: Config,
    conn: u64,
    dir: Direction,
    (mut from, mut to): (TcpStream, TcpStream),
    stays: Arc<Stays>,
) {
    let (tx, rx) = mpsc::channel::<(Instant, Instant, Vec<u8>)>();
    std::thread::spawn(move || {
        let mut buf = vec![0u8; 65_536];
        let mut previous = Instant::now();
        for index in 0u64.. {
            let n = match from.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            let arrival = Instant::now();
            let due = (arrival + config.hold(dir, conn, index)).max(previous);
            previous = due;
            if tx.send((due, arrival, buf[..n].to_vec())).is_err() {
                break;
            }
        }
        // Dropping `tx` tells the writer that the stream ended once it has written the rest.
    });
    std::thread::spawn(move || {
        while let Ok((due, arrival, bytes)) = rx.recv() {
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            if to.write_all(&bytes).is_err() {
                break;
            }
            stays.record(dir, arrival);
        }
        // The end of the stream travels too, after its last byte.
        let _ = to.shutdown(Shutdown::Write);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> Config {
        Config {
            delay_ns: 10_000_000,
            jitter_ns: 2_000_000,
            loss: 0.01,
            seed: 7,
            keep_order: false,
        }
    }

    #[test]
    fn holds_stay_within_delay_plus_or_minus_jitter_and_spread_over_it() {
        let c = config();
        let holds: Vec<u64> = (0..10_000)
            .map(|i| c.hold(Direction::ToTarget, 0, i).as_nanos() as u64)
            .collect();
        assert!(holds.iter().all(|&h| (8_000_000..12_000_000).contains(&h)));
        let mean = holds.iter().sum::<u64>() as f64 / holds.len() as f64;
        // Uniform on ±2 ms: σ of the mean of 10 000 is 2 ms / √3 / 100 ≈ 12 µs.
        assert!((mean - 10e6).abs() < 60e3, "{mean}");
    }

    #[test]
    fn draws_are_a_function_of_seed_direction_and_index() {
        let c = config();
        assert_eq!(
            c.hold(Direction::ToClient, 3, 9),
            c.hold(Direction::ToClient, 3, 9)
        );
        assert_ne!(
            c.hold(Direction::ToClient, 3, 9),
            c.hold(Direction::ToTarget, 3, 9)
        );
        let other = Config { seed: 8, ..c };
        let a: Vec<bool> = (0..2000)
            .map(|i| c.dropped(Direction::ToTarget, i))
            .collect();
        let b: Vec<bool> = (0..2000)
            .map(|i| other.dropped(Direction::ToTarget, i))
            .collect();
        assert_ne!(a, b);
    }

    #[test]
    fn the_loss_rate_is_the_configured_one() {
        let c = Config {
            loss: 0.05,
            ..config()
        };
        let n = 100_000;
        let lost = (0..n)
            .filter(|&i| c.dropped(Direction::ToTarget, i))
            .count() as f64;
        // Binomial: σ = √(n p (1 − p)) ≈ 69; 5σ.
        assert!((lost - 5000.0).abs() < 350.0, "{lost}");
        let none = Config { loss: 0.0, ..c };
        assert!((0..n).all(|i| !none.dropped(Direction::ToTarget, i)));
    }

    #[test]
    fn no_jitter_holds_exactly_the_delay() {
        let c = Config {
            jitter_ns: 0,
            ..config()
        };
        assert!((0..100).all(|i| c.hold(Direction::ToClient, 1, i) == Duration::from_millis(10)));
    }
}
