//! The clock estimator over a real loopback UDP socket, pings framed by the wire format: both
//! ends read the same CLOCK_MONOTONIC, so the offset must come out within its uncertainty of
//! zero (the check of the estimator that docs/sites.md §4 asks for, on one host).

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use teleop_relay::uninterrupted;
use teleop_wire::clock::{ClockEstimator, PING_LAYOUT, Ping, Timestamps, WINDOW};
use teleop_wire::{Sender, Stream, decode};

/// Not a topology channel: the pings' own stream id.
const PINGS: Stream<Ping> = Stream::new(1 << 32, PING_LAYOUT);

#[test]
fn loopback_pings_give_an_offset_near_zero() {
    let base = Instant::now();
    // CLOCK_MONOTONIC (std's `Instant` on Linux), ns since the test began.
    let now = move || base.elapsed().as_nanos() as u64;

    let server = UdpSocket::bind("127.0.0.1:0").unwrap();
    let server_addr = server.local_addr().unwrap();
    server
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let echo = std::thread::spawn(move || {
        let mut sender = Sender::new(PINGS);
        let mut buf = [0u8; 128];
        let mut out = [0u8; 128];
        while let Ok((n, from)) = uninterrupted::recv_from(&server, &mut buf) {
            let t2 = now();
            let request = decode(&PINGS, &buf[..n]).unwrap().payload;
            if request.id == u64::MAX {
                break;
            }
            let reply = request.answer(t2, now());
            let len = sender.encode(&reply, reply.t3_ns, &mut out).unwrap();
            server.send_to(&out[..len], from).unwrap();
        }
    });

    let client = UdpSocket::bind("127.0.0.1:0").unwrap();
    client.connect(server_addr).unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut sender = Sender::new(PINGS);
    let mut estimator = ClockEstimator::new();
    let mut pings = Vec::new();
    let mut buf = [0u8; 128];
    for id in 0..40 {
        let t1 = now();
        let len = sender.encode(&Ping::request(id, t1), t1, &mut buf).unwrap();
        client.send(&buf[..len]).unwrap();
        let n = uninterrupted::recv(&client, &mut buf).unwrap();
        let t4 = now();
        let reply = decode(&PINGS, &buf[..n]).unwrap().payload;
        assert_eq!(reply.id, id);
        let t = Timestamps::of(&reply, t4);
        pings.push(t);
        estimator.add(t).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let len = sender
        .encode(
            &Ping {
                id: u64::MAX,
                ..Ping::default()
            },
            0,
            &mut buf,
        )
        .unwrap();
    client.send(&buf[..len]).unwrap();
    echo.join().unwrap();

    let e = estimator.estimate().unwrap();
    eprintln!(
        "{e:?}, round trip p50 {:?} p99 {:?} ns",
        estimator.round_trip_p50(),
        estimator.round_trip_p99()
    );
    // Guaranteed by the method: one clock, so the truth is 0.
    assert!(e.offset_ns.unsigned_abs() <= e.uncertainty_ns + 1, "{e:?}");
    // And it is the median of the window's offsets kept inside the window's intersection, on
    // the real clock, whatever the machine made the round trips.
    let window = &pings[pings.len() - WINDOW..];
    let lower = window
        .iter()
        .map(|t| t.t3 as i64 - t.t4 as i64)
        .max()
        .unwrap();
    let upper = window
        .iter()
        .map(|t| t.t2 as i64 - t.t1 as i64)
        .min()
        .unwrap();
    assert!(lower <= upper, "one clock: the pings' intervals all hold 0");
    let mut offsets: Vec<i64> = window.iter().map(Timestamps::offset_ns).collect();
    offsets.sort();
    assert_eq!(
        e.offset_ns,
        offsets[WINDOW / 2].clamp(lower, upper),
        "{e:?}"
    );
    let fastest = window.iter().map(|t| t.round_trip_ns().unwrap()).min();
    assert_eq!(Some(e.round_trip_ns), fastest, "{e:?}");
}
