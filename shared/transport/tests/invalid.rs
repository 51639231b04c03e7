//! Received samples that this build cannot read are rejected and counted, never handed on.

use teleop_transport::payload::TelemetrySample;
use teleop_transport::service::{Session, remove_run_files};
use teleop_transport::sys;

/// Removes the run's files however the test ends.
struct Cleanup(u64);

impl Drop for Cleanup {
    fn drop(&mut self) {
        remove_run_files(self.0);
    }
}

fn coded(health: u32, trip: u32) -> TelemetrySample {
    TelemetrySample {
        health,
        trip,
        ..TelemetrySample::default()
    }
}

#[test]
fn a_telemetry_sample_with_an_unknown_health_code_is_rejected_and_counted() {
    let id = sys::monotonic_ns() ^ (u64::from(std::process::id()) << 40);
    let _cleanup = Cleanup(id);
    let session = Session::new(id, "test").unwrap();
    let service = session
        .create::<TelemetrySample>("master/telemetry")
        .unwrap();
    let mut inbox = service.subscriber(64).unwrap();
    let mut out = service.publisher().unwrap();
    // An unknown health, an unknown trip, a trip code on a robot not tripped; then a safe
    // state, a known trip and a nominal sample.
    for (k, (health, trip)) in [(3, 0), (2, 99), (0, 2), (1, 0), (2, 3), (0, 0)]
        .into_iter()
        .enumerate()
    {
        out.publish(k as u64, coded(health, trip), 0).unwrap();
    }
    let mut taken = Vec::new();
    while let Some((s, _)) = inbox.try_receive().unwrap() {
        taken.push((s.header.tick, s.health, s.trip));
    }
    assert_eq!(taken, [(3, 1, 0), (4, 2, 3), (5, 0, 0)]);
    assert_eq!(inbox.invalid, 3);
    assert_eq!((inbox.other_run, inbox.foreign), (0, 0));

    // The zero-copy read rejects them alike.
    out.publish(6, coded(7, 0), 0).unwrap();
    out.publish(7, coded(1, 0), 0).unwrap();
    let read = inbox
        .wait_in_place(u64::MAX, |s, _| (s.header.tick, s.health))
        .unwrap();
    assert_eq!(read, Some((7, 1)));
    assert_eq!(inbox.invalid, 4);
}
