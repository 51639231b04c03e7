//! The namespace harness (`common::netns`): the relay in namespace A forwards UDP and TCP to an
//! echo in namespace B across the veth, holding each unit at least its configured delay; a pair
//! leaves no namespace and no process behind, whether dropped, unwound or killed with its test.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::os::unix::process::ExitStatusExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::common;

use common::netns::{self, Hosts, Pair, Side};
use teleop_relay::uninterrupted;

/// The relay is another package's binary: `cargo build --release -p teleop-relay` (or
/// `cargo test --workspace --release`) puts it beside `teleop`.
fn relay_binary() -> PathBuf {
    let path = std::path::Path::new(env!("CARGO_BIN_EXE_teleop")).with_file_name("teleop-relay");
    assert!(
        path.exists(),
        "{} is missing: build it with `cargo build --release -p teleop-relay`",
        path.display()
    );
    path
}

/// A running relay; SIGTERMed and reaped when dropped (before its namespace, being declared
/// after it), so that a failing test leaves none.
struct Relay {
    child: Child,
    listen: SocketAddr,
}

impl Drop for Relay {
    fn drop(&mut self) {
        let _ = teleop_transport::sys::send_signal(self.child.id() as i32, libc::SIGTERM);
        let _ = self.child.wait();
    }
}

/// Starts the relay on side A, listening on A's address and forwarding to `target`. Spawned
/// from the test's own thread: the relay ends with the thread that started it (PDEATHSIG).
fn relay(hosts: &Hosts, proto: &str, target: SocketAddr, delay_ms: u32) -> Relay {
    let mut child = hosts
        .command(Side::A, relay_binary())
        .arg(proto)
        .args([
            "--listen",
            &SocketAddr::new(hosts.addr(Side::A).into(), 0).to_string(),
        ])
        .args(["--target", &target.to_string()])
        .args(["--delay-ms", &delay_ms.to_string(), "--seed", "7"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let listen = line
        .trim()
        .strip_prefix("listening ")
        .unwrap_or_else(|| panic!("relay said {line:?}"))
        .parse()
        .unwrap();
    Relay { child, listen }
}

/// Each unit waits `DELAY_MS` in the relay each way, without jitter: every round trip takes at
/// least twice that, whatever else the machine adds (no upper bound: the machine is shared).
const DELAY_MS: u32 = 15;
const ROUNDS: u32 = 10;

#[test]
fn udp_crosses_the_veth_through_the_relay_and_takes_at_least_its_delay() {
    let hosts = Hosts::new("udp");
    let b = hosts.addr(Side::B);
    let echo = hosts.enter(Side::B, || UdpSocket::bind((b, 0)).unwrap());
    let echo_addr = echo.local_addr().unwrap();
    // The echo reports who sent each datagram: the relay's address on A proves the veth path.
    let (seen_tx, seen) = mpsc::channel::<IpAddr>();
    std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        while let Ok((n, from)) = echo.recv_from(&mut buf) {
            let _ = seen_tx.send(from.ip());
            let _ = echo.send_to(&buf[..n], from);
        }
    });
    let r = relay(&hosts, "udp", echo_addr, DELAY_MS);
    let client = hosts.enter(Side::B, || UdpSocket::bind((b, 0)).unwrap());
    client.connect(r.listen).unwrap();
    // A hang guard only: a lost datagram fails the test instead of blocking it.
    client
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let mut buf = [0u8; 64];
    for i in 0..ROUNDS {
        let sent = Instant::now();
        client.send(&i.to_le_bytes()).unwrap();
        let n = uninterrupted::recv(&client, &mut buf).unwrap();
        let round_trip = sent.elapsed();
        assert_eq!(&buf[..n], &i.to_le_bytes());
        let least = Duration::from_millis(2 * u64::from(DELAY_MS));
        assert!(round_trip >= least, "{i}: {round_trip:?} < {least:?}");
        assert_eq!(seen.recv().unwrap(), IpAddr::from(hosts.addr(Side::A)));
    }
}

#[test]
fn tcp_crosses_the_veth_through_the_relay_and_takes_at_least_its_delay() {
    let hosts = Hosts::new("tcp");
    let b = hosts.addr(Side::B);
    let listener = hosts.enter(Side::B, || TcpListener::bind((b, 0)).unwrap());
    let echo_addr = listener.local_addr().unwrap();
    let echo = std::thread::spawn(move || {
        let (mut conn, from) = listener.accept().unwrap();
        let mut buf = [0u8; 64];
        loop {
            match conn.read(&mut buf) {
                Ok(0) | Err(_) => return from.ip(),
                Ok(n) => conn.write_all(&buf[..n]).unwrap(),
            }
        }
    });
    let r = relay(&hosts, "tcp", echo_addr, DELAY_MS);
    let mut client = hosts.enter(Side::B, || TcpStream::connect(r.listen).unwrap());
    client.set_nodelay(true).unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    for i in 0..ROUNDS {
        let sent = Instant::now();
        client.write_all(&i.to_le_bytes()).unwrap();
        // One message in flight at a time, so these four bytes are all that comes back.
        let mut back = [0u8; 4];
        client.read_exact(&mut back).unwrap();
        let round_trip = sent.elapsed();
        assert_eq!(back, i.to_le_bytes());
        let least = Duration::from_millis(2 * u64::from(DELAY_MS));
        assert!(round_trip >= least, "{i}: {round_trip:?} < {least:?}");
    }
    client.shutdown(std::net::Shutdown::Write).unwrap();
    // The echo's peer is the relay's connection from A: the bytes crossed the veth.
    assert_eq!(echo.join().unwrap(), IpAddr::from(hosts.addr(Side::A)));
}

/// Whether `child` was ended by SIGKILL (the harness's cleanup), reaping it.
fn killed(child: &mut Child) -> bool {
    child.wait().unwrap().signal() == Some(libc::SIGKILL)
}

/// `sleep` inside `side` of `pair`: a process that would outlive the test if nothing ended it.
fn sleeper(pair: &Pair, side: Side) -> Child {
    let child = pair
        .command(side, "sleep")
        .arg("600")
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id();
    // It is in the namespace once `ip netns exec` has exec'd `sleep`.
    common::wait_until("sleep to start", Duration::from_secs(10), || {
        std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|c| c.trim() == "sleep")
    });
    child
}

#[test]
#[cfg_attr(
    teleop_no_netns,
    ignore = "no network namespaces here (not root, or no `ip`)"
)]
fn a_dropped_pair_leaves_no_namespace_and_no_process_even_after_a_panic() {
    if let Err(reason) = netns::available() {
        panic!("netns unavailable: {reason}");
    }
    // Dropped normally.
    let pair = Pair::new("drop").unwrap();
    let names = [
        pair.name(Side::A).to_string(),
        pair.name(Side::B).to_string(),
    ];
    assert!(names.iter().all(|n| netns::exists(n)), "{names:?} not made");
    let mut inside = sleeper(&pair, Side::A);
    drop(pair);
    for n in &names {
        assert!(!netns::exists(n), "{n} left after drop");
    }
    assert!(
        killed(&mut inside),
        "the process in A outlived its namespace"
    );

    // Unwound by a panic while a process runs in each side.
    let mut made = Vec::new();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let pair = Pair::new("panic").unwrap();
        made.push((pair.name(Side::A).to_string(), sleeper(&pair, Side::A)));
        made.push((pair.name(Side::B).to_string(), sleeper(&pair, Side::B)));
        panic!("a test failing with its sites running");
    }));
    assert!(result.is_err());
    assert_eq!(made.len(), 2);
    for (name, mut inside) in made {
        assert!(!netns::exists(&name), "{name} left after a panic");
        assert!(
            killed(&mut inside),
            "the process in {name} outlived the panic"
        );
    }
}

#[test]
#[cfg_attr(
    teleop_no_netns,
    ignore = "no network namespaces here (not root, or no `ip`)"
)]
fn a_new_pair_removes_the_namespaces_of_a_dead_test_run() {
    if let Err(reason) = netns::available() {
        panic!("netns unavailable: {reason}");
    }
    // No sweep of a parallel test may take the stale namespace before its process is inside.
    let sweep = netns::sweep_lock();
    // A pid that just ended stands for a test run that was killed before its Drop ran.
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = gone.id();
    gone.wait().unwrap();
    let stale = format!("tlp-stale-{dead}-0-a");
    let out = Command::new("ip")
        .args(["netns", "add", &stale])
        .output()
        .unwrap();
    assert!(out.status.success(), "{out:?}");
    // With a process still inside, as a killed run would leave its sites.
    let mut inside = Command::new("ip")
        .args(["netns", "exec", &stale, "sleep", "600"])
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let pid = inside.id();
    common::wait_until("sleep to start", Duration::from_secs(10), || {
        std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|c| c.trim() == "sleep")
    });
    drop(sweep);

    let _pair = Pair::new("fresh").unwrap();
    assert!(!netns::exists(&stale), "{stale} outlived its run");
    assert!(
        killed(&mut inside),
        "the stale run's process outlived its namespace"
    );
}
