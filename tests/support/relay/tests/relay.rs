//! The relay as the tests of issue 11 will use it: a separate process over loopback. The bounds
//! hold on any machine: a hold is never shorter than `delay − jitter`, a seeded run drops exactly
//! the datagrams `Config::dropped` names, `--keep-order` keeps UDP's order under jitter, TCP bytes
//! arrive whole and in order, and the relay ends
//! on SIGTERM and with its parent.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use teleop_relay::{Config, Direction, uninterrupted};

const RELAY: &str = env!("CARGO_BIN_EXE_teleop-relay");

/// A running relay; SIGTERMed and reaped when dropped, so a failing test leaves none.
struct Relay {
    child: Child,
    listen: SocketAddr,
}

impl Drop for Relay {
    fn drop(&mut self) {
        let _ = kill(Pid::from_raw(self.child.id() as i32), Signal::SIGTERM);
        let _ = self.child.wait();
    }
}

fn listening(out: ChildStdout) -> SocketAddr {
    let mut line = String::new();
    BufReader::new(out).read_line(&mut line).unwrap();
    line.trim()
        .strip_prefix("listening ")
        .unwrap_or_else(|| panic!("relay said {line:?}"))
        .parse()
        .unwrap()
}

fn relay(proto: &str, target: SocketAddr, extra: &[&str]) -> Relay {
    let mut child = Command::new(RELAY)
        .args([
            proto,
            "--listen",
            "127.0.0.1:0",
            "--target",
            &target.to_string(),
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let listen = listening(child.stdout.take().unwrap());
    Relay { child, listen }
}

/// Waits up to `limit` for `child` to end.
fn wait_for(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let start = Instant::now();
    while start.elapsed() < limit {
        if let Some(status) = child.try_wait().unwrap() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

#[test]
fn udp_echo_through_the_relay_takes_at_least_the_configured_delay_each_way() {
    let echo = UdpSocket::bind("127.0.0.1:0").unwrap();
    let echo_addr = echo.local_addr().unwrap();
    std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        while let Ok((n, from)) = echo.recv_from(&mut buf) {
            let _ = echo.send_to(&buf[..n], from);
        }
    });
    // 20 ms ± 5 ms each way: a round trip of at least 30 ms.
    let r = relay(
        "udp",
        echo_addr,
        &["--delay-ms", "20", "--jitter-ms", "5", "--seed", "3"],
    );
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client.connect(r.listen).unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let config = Config {
        delay_ns: 20_000_000,
        jitter_ns: 5_000_000,
        loss: 0.0,
        seed: 3,
        keep_order: false,
    };
    let mut buf = [0u8; 64];
    for i in 0u32..20 {
        let sent = Instant::now();
        client.send(&i.to_le_bytes()).unwrap();
        let n = uninterrupted::recv(&client, &mut buf).unwrap();
        let round_trip = sent.elapsed();
        assert_eq!(&buf[..n], &i.to_le_bytes());
        // One datagram in flight at a time: the i-th each way, held for exactly its draw (a
        // lower bound whatever else the machine adds).
        let holds = config.hold(Direction::ToTarget, 0, i.into())
            + config.hold(Direction::ToClient, 0, i.into());
        assert!(round_trip >= holds, "{i}: {round_trip:?} < {holds:?}");
        assert!(holds >= Duration::from_millis(30), "{holds:?}");
    }
    // The draws spread (uniform on 15..25 ms each way), so the bound above is not one number.
    let first = config.hold(Direction::ToTarget, 0, 0);
    assert!((1..20).any(|i| config.hold(Direction::ToTarget, 0, i) != first));
}

/// Tells the sink that the test has sent everything.
const END: u32 = u32::MAX;

/// A UDP socket for the relay to forward to, whose reads give up after 10 s.
fn sink() -> (UdpSocket, SocketAddr) {
    let sink = UdpSocket::bind("127.0.0.1:0").unwrap();
    sink.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let addr = sink.local_addr().unwrap();
    (sink, addr)
}

/// Sends the indices `0..n` through `relay` (whose draws `config` names), 0.2 ms apart, then
/// the end marker; returns the indices `sink` received, in the order they came.
fn send_through(relay: &Relay, config: &Config, sink: UdpSocket, n: u32) -> Vec<u32> {
    // Read while sending: a socket buffer holds a few hundred small datagrams only, and one
    // that overflows would lose datagrams of its own.
    let reader = std::thread::spawn(move || {
        let mut received = Vec::new();
        let mut buf = [0u8; 16];
        loop {
            let len = uninterrupted::recv(&sink, &mut buf).expect("the end marker never came");
            assert_eq!(len, 4);
            match u32::from_le_bytes(buf[..4].try_into().unwrap()) {
                END => return received,
                i => received.push(i),
            }
        }
    });
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    for i in 0..n {
        client.send_to(&i.to_le_bytes(), relay.listen).unwrap();
        std::thread::sleep(Duration::from_micros(200));
    }
    // The end marker goes through the relay too, after everything else (neither caller's relay
    // lets a datagram overtake another): sent again under the next index for as long as the
    // seed drops it, so no sleep has to outwait the relay.
    for i in n.. {
        client.send_to(&END.to_le_bytes(), relay.listen).unwrap();
        if !config.dropped(Direction::ToTarget, i.into()) {
            break;
        }
    }
    reader.join().unwrap()
}

#[test]
fn a_seeded_udp_run_drops_exactly_the_datagrams_the_seed_names() {
    let (sink, sink_addr) = sink();
    let seed = 42;
    let loss = 0.2;
    let r = relay(
        "udp",
        sink_addr,
        &["--delay-ms", "1", "--loss", "0.2", "--seed", "42"],
    );
    let config = Config {
        delay_ns: 1_000_000,
        jitter_ns: 0,
        loss,
        seed,
        keep_order: false,
    };
    let n = 400u32;
    // No jitter: each datagram is held the same 1 ms from its arrival, so none overtakes
    // another, the end marker none either.
    let mut received = send_through(&r, &config, sink, n);
    received.sort();
    let expected: Vec<u32> = (0..n)
        .filter(|&i| !config.dropped(Direction::ToTarget, i as u64))
        .collect();
    assert_eq!(received, expected);
    // And the seed's share is near the rate: binomial σ = √(400 · 0.2 · 0.8) = 8; 5σ.
    let lost = (n as usize - expected.len()) as f64;
    assert!((lost - 80.0).abs() < 40.0, "{lost}");
}

#[test]
fn with_keep_order_udp_datagrams_leave_in_the_order_they_came_under_jitter() {
    let (sink, sink_addr) = sink();
    // 5 ± 5 ms: held anywhere in 0..10 ms, while the datagrams come 0.2 ms apart, so without
    // the rule most would overtake others. And 10 % lost, which must not disturb the order.
    let r = relay(
        "udp",
        sink_addr,
        &[
            "--delay-ms",
            "5",
            "--jitter-ms",
            "5",
            "--loss",
            "0.1",
            "--seed",
            "9",
            "--keep-order",
        ],
    );
    let config = Config {
        delay_ns: 5_000_000,
        jitter_ns: 5_000_000,
        loss: 0.1,
        seed: 9,
        keep_order: true,
    };
    let n = 400u32;
    // The end marker last, in order too.
    let received = send_through(&r, &config, sink, n);
    let expected: Vec<u32> = (0..n)
        .filter(|&i| !config.dropped(Direction::ToTarget, i as u64))
        .collect();
    // Not sorted first: the order itself is what is checked.
    assert_eq!(received, expected);
    // The draws would have reordered them: some datagram is held more than 0.2 ms longer than
    // the next one (most are), which without the rule would let the next overtake it.
    assert!((0..u64::from(n) - 1).any(|i| {
        config.hold(Direction::ToTarget, 0, i)
            > config.hold(Direction::ToTarget, 0, i + 1) + Duration::from_millis(1)
    }));
}

/// The byte at offset `i` of the test stream: not periodic in any chunk size used.
fn pattern(i: usize) -> u8 {
    (i.wrapping_mul(7) % 251) as u8
}

#[test]
fn tcp_bytes_arrive_complete_and_in_order_under_jitter() {
    let server = TcpListener::bind("127.0.0.1:0").unwrap();
    let server_addr = server.local_addr().unwrap();
    std::thread::spawn(move || {
        let (mut conn, _) = server.accept().unwrap();
        let mut back = conn.try_clone().unwrap();
        // Echo until the client's end arrives, then end ours.
        std::io::copy(&mut conn, &mut back).unwrap();
        back.shutdown(std::net::Shutdown::Write).unwrap();
    });
    // Jitter as large as the delay: units that would overtake each other if order were not kept.
    let r = relay(
        "tcp",
        server_addr,
        &["--delay-ms", "3", "--jitter-ms", "3", "--seed", "5"],
    );
    let conn = TcpStream::connect(r.listen).unwrap();
    let mut writer = conn.try_clone().unwrap();
    let total = 1 << 20;
    let send = std::thread::spawn(move || {
        let mut at = 0;
        let mut chunk = 1;
        while at < total {
            let len = chunk.min(total - at);
            let bytes: Vec<u8> = (at..at + len).map(pattern).collect();
            writer.write_all(&bytes).unwrap();
            at += len;
            // Chunks of 1 B to ~64 KiB.
            chunk = (chunk * 3 + 1) % 65_521 + 1;
        }
        writer.shutdown(std::net::Shutdown::Write).unwrap();
    });
    let mut back = Vec::new();
    let mut reader = conn;
    reader
        .set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    reader.read_to_end(&mut back).unwrap();
    send.join().unwrap();
    assert_eq!(back.len(), total);
    let first_wrong = back.iter().enumerate().find(|&(i, &b)| b != pattern(i));
    assert_eq!(first_wrong, None);
}

#[test]
fn a_tcp_hop_takes_at_least_the_configured_delay() {
    let server = TcpListener::bind("127.0.0.1:0").unwrap();
    let server_addr = server.local_addr().unwrap();
    std::thread::spawn(move || {
        let (mut conn, _) = server.accept().unwrap();
        let mut buf = [0u8; 1];
        while conn.read_exact(&mut buf).is_ok() {
            conn.write_all(&buf).unwrap();
        }
    });
    let r = relay(
        "tcp",
        server_addr,
        &["--delay-ms", "15", "--jitter-ms", "5"],
    );
    let mut conn = TcpStream::connect(r.listen).unwrap();
    conn.set_nodelay(true).unwrap();
    for i in 0u8..5 {
        let sent = Instant::now();
        conn.write_all(&[i]).unwrap();
        let mut b = [0u8; 1];
        conn.read_exact(&mut b).unwrap();
        assert_eq!(b[0], i);
        assert!(
            sent.elapsed() >= Duration::from_millis(20),
            "{:?}",
            sent.elapsed()
        );
    }
}

#[test]
fn sigterm_ends_the_relay_with_exit_0() {
    let mut r = relay("udp", "127.0.0.1:9".parse().unwrap(), &[]);
    kill(Pid::from_raw(r.child.id() as i32), Signal::SIGTERM).unwrap();
    let status = wait_for(&mut r.child, Duration::from_secs(5)).expect("relay still running");
    assert!(status.success(), "{status:?}");
}

#[test]
fn the_relay_ends_when_its_parent_dies() {
    // A shell starts the relay, says its pid and waits; killing the shell orphans the relay.
    let mut shell = Command::new("sh")
        .args([
            "-c",
            r#""$0" udp --listen 127.0.0.1:0 --target 127.0.0.1:9 & echo "pid $!"; wait"#,
            RELAY,
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(shell.stdout.take().unwrap());
    let mut pid = None;
    let mut listening = false;
    while pid.is_none() || !listening {
        let mut line = String::new();
        assert!(
            out.read_line(&mut line).unwrap() > 0,
            "the shell ended early"
        );
        if let Some(p) = line.trim().strip_prefix("pid ") {
            pid = Some(p.parse::<i32>().unwrap());
        }
        listening |= line.starts_with("listening ");
    }
    let pid = pid.unwrap();
    shell.kill().unwrap();
    shell.wait().unwrap();
    // Gone, or a zombie that its new parent has yet to reap: either way it no longer runs.
    let ended = || match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
    };
    let start = Instant::now();
    while !ended() && start.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let still = !ended();
    if still {
        let _ = kill(Pid::from_raw(pid), Signal::SIGKILL);
    }
    assert!(!still, "relay {pid} outlived its parent");
}

#[test]
fn bad_arguments_are_refused_with_exit_2() {
    let out = Command::new(RELAY)
        .args([
            "udp",
            "--listen",
            "127.0.0.1:0",
            "--target",
            "127.0.0.1:9",
            "--delay-ms",
            "1",
            "--jitter-ms",
            "2",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("jitter"), "{err}");
}

#[test]
fn wire_frames_over_a_lossy_jittered_hop_are_all_accounted_for() {
    use teleop_wire::{Received, Receiver, Sender, Stream};
    const STREAM: Stream<[u64; 4]> = Stream::new(4, 0xfeed);
    let (sink, sink_addr) = sink();
    // Sent every ms, held 10 ± 5 ms: frames overtake each other; 5 % dropped.
    let config = Config {
        delay_ns: 10_000_000,
        jitter_ns: 5_000_000,
        loss: 0.05,
        seed: 11,
        keep_order: false,
    };
    let r = relay(
        "udp",
        sink_addr,
        &[
            "--delay-ms",
            "10",
            "--jitter-ms",
            "5",
            "--loss",
            "0.05",
            "--seed",
            "11",
        ],
    );
    let reader = std::thread::spawn(move || {
        let mut receiver = Receiver::new(STREAM);
        let mut buf = [0u8; 128];
        loop {
            let n = uninterrupted::recv(&sink, &mut buf).expect("the end marker never came");
            if &buf[..n] == b"end" {
                return receiver;
            }
            if let Received::Rejected(e) = receiver.receive(&buf[..n]) {
                panic!("{e}");
            }
        }
    });
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut sender = Sender::new(STREAM);
    let n = 300u64;
    let mut buf = [0u8; 128];
    for i in 0..n {
        let len = sender.encode(&[i; 4], i, &mut buf).unwrap();
        client.send_to(&buf[..len], r.listen).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(400));
    client.send_to(b"end", sink_addr).unwrap();
    let receiver = reader.join().unwrap();

    let dropped = (0..n)
        .filter(|&i| config.dropped(Direction::ToTarget, i))
        .count() as u64;
    let s = receiver.sequence;
    eprintln!("{s:?}, dropped by the relay {dropped}");
    // Every frame that crossed was either delivered or found stale...
    assert_eq!(s.delivered + s.stale, n - dropped);
    // ...every number up to the newest delivered was delivered or lost...
    assert_eq!(s.delivered + s.lost, s.newest().unwrap() + 1);
    // ...and with 10 ms of jitter against 1 ms spacing, some overtook others.
    assert!(s.stale > 0, "{s:?}");
    assert_eq!(receiver.rejections.total(), 0);
}

#[test]
fn clock_pings_through_a_jittered_relay_bound_the_offset_of_one_clock() {
    use teleop_wire::clock::{ClockEstimator, PING_LAYOUT, Ping, Timestamps};
    use teleop_wire::{Sender, Stream, decode};
    const PINGS: Stream<Ping> = Stream::new(1 << 32, PING_LAYOUT);
    let base = Instant::now();
    let now = move || base.elapsed().as_nanos() as u64;

    let server = UdpSocket::bind("127.0.0.1:0").unwrap();
    let server_addr = server.local_addr().unwrap();
    std::thread::spawn(move || {
        let mut sender = Sender::new(PINGS);
        let (mut buf, mut out) = ([0u8; 128], [0u8; 128]);
        while let Ok((n, from)) = server.recv_from(&mut buf) {
            let t2 = now();
            let request = decode(&PINGS, &buf[..n]).unwrap().payload;
            let t3 = now();
            let len = sender
                .encode(&request.answer(t2, t3), t3, &mut out)
                .unwrap();
            let _ = server.send_to(&out[..len], from);
        }
    });
    // The issue's set-up: 10 ± 2 ms each way.
    let r = relay(
        "udp",
        server_addr,
        &["--delay-ms", "10", "--jitter-ms", "2", "--seed", "9"],
    );
    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client.connect(r.listen).unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let mut sender = Sender::new(PINGS);
    let mut estimator = ClockEstimator::new();
    let mut buf = [0u8; 128];
    for id in 0..24 {
        let t1 = now();
        let len = sender.encode(&Ping::request(id, t1), t1, &mut buf).unwrap();
        client.send(&buf[..len]).unwrap();
        let n = uninterrupted::recv(&client, &mut buf).unwrap();
        let t4 = now();
        let reply = decode(&PINGS, &buf[..n]).unwrap().payload;
        estimator.add(Timestamps::of(&reply, t4)).unwrap();
    }
    let e = estimator.estimate().unwrap();
    eprintln!("{e:?}");
    // One clock: the truth is 0, and the method bounds the error by half the round trip...
    assert!(e.offset_ns.unsigned_abs() <= e.uncertainty_ns + 1, "{e:?}");
    // ...which the relay makes at least 8 ms (16 ms both ways at the least).
    assert!(e.uncertainty_ns >= 8_000_000, "{e:?}");
}
