//! Publisher pinning at the transport: a channel's service has room for one publisher, and a
//! pinned subscriber takes samples only from the announced one, counting any other's as
//! foreign. The services here are created with room for two publishers (as they were before
//! pinning), so that a second publisher gets in and its samples can be shown rejected.

use teleop_transport::payload::{KinematicsSample, Pins, StartSample};
use teleop_transport::pin::{Announcements, publisher_pid};
use teleop_transport::service::{Session, Settings, remove_run_files};
use teleop_transport::sys;

/// Removes the run's files however the test ends.
struct Cleanup(u64);

impl Drop for Cleanup {
    fn drop(&mut self) {
        remove_run_files(self.0);
    }
}

fn run_id(salt: u64) -> u64 {
    sys::monotonic_ns() ^ (u64::from(std::process::id()) << 40) ^ salt
}

/// Room for a second publisher: what a run's channel had before pinning.
const TWO: Settings = Settings {
    max_publishers: 2,
    ..Settings::RUN
};

fn sample(x: f64) -> KinematicsSample {
    KinematicsSample {
        x: [x, 0.0, 0.0, 0.0, 0.0, 0.0],
        ..KinematicsSample::default()
    }
}

/// Everything the inbox takes now, as (tick, x).
fn taken(inbox: &mut teleop_transport::port::Inbox<KinematicsSample>) -> Vec<(u64, f64)> {
    let mut out = Vec::new();
    while let Some((s, _)) = inbox.try_receive().unwrap() {
        out.push((s.header.tick, s.x[0]));
    }
    out
}

#[test]
fn a_pinned_subscriber_takes_the_announced_publisher_only_and_counts_the_other() {
    let id = run_id(1);
    let _cleanup = Cleanup(id);
    let owner = Session::new(id, "owner").unwrap();
    let intruder = Session::new(id, "intruder").unwrap();
    let service = owner
        .create_with::<KinematicsSample>("test/pin", &TWO)
        .unwrap();
    let mut inbox = service.subscriber(64).unwrap();
    let mut a = service.publisher().unwrap();
    let mut b = intruder
        .open_with::<KinematicsSample>("test/pin", &TWO)
        .unwrap()
        .publisher()
        .unwrap();
    assert_ne!(a.id(), b.id());
    // The ids name the process that made them: the pid the report gives.
    assert_eq!(publisher_pid(a.id()), std::process::id());
    inbox.pin(a.id());
    for k in 0..5 {
        a.publish(k, sample(1.0), 0).unwrap();
        // B forges the same run id and tick, 5 cm off.
        b.publish(k, sample(1.05), 0).unwrap();
    }
    let got = taken(&mut inbox);
    assert_eq!(got, (0..5).map(|k| (k, 1.0)).collect::<Vec<_>>());
    assert_eq!(inbox.foreign, 5);
    assert_eq!(inbox.other_run, 0);
    let first = inbox.last_foreign.unwrap();
    assert_eq!((first.tick, first.publisher), (0, b.id()));
    assert_eq!(inbox.last_origin, a.id());
}

#[test]
fn before_an_announcement_nothing_is_taken() {
    let id = run_id(2);
    let _cleanup = Cleanup(id);
    let session = Session::new(id, "owner").unwrap();
    let service = session
        .create_with::<KinematicsSample>("test/pin", &TWO)
        .unwrap();
    let mut inbox = service.subscriber(64).unwrap();
    inbox.pin([0, 0]);
    let mut a = service.publisher().unwrap();
    a.publish(0, sample(1.0), 0).unwrap();
    assert!(taken(&mut inbox).is_empty());
    assert_eq!(inbox.foreign, 1);
}

#[test]
fn a_run_channel_refuses_a_second_publisher() {
    let id = run_id(3);
    let _cleanup = Cleanup(id);
    let owner = Session::new(id, "owner").unwrap();
    let intruder = Session::new(id, "intruder").unwrap();
    let service = owner.create::<KinematicsSample>("master/handle").unwrap();
    let _a = service.publisher().unwrap();
    let opened = intruder.open::<KinematicsSample>("master/handle").unwrap();
    let refused = opened
        .publisher()
        .err()
        .expect("a second publisher was created");
    assert!(
        format!("{refused}").contains("ExceedsMaxSupportedPublishers"),
        "{refused}"
    );
    // Nor can it open the service asking for more room.
    assert!(
        intruder
            .open_with::<KinematicsSample>("master/handle", &TWO)
            .is_err()
    );
    assert_eq!(service.publishers(), vec![_a.id()]);
}

#[test]
fn a_board_takes_a_newly_announced_publisher_from_the_next_start_sample() {
    let id = run_id(4);
    let _cleanup = Cleanup(id);
    let session = Session::new(id, "role").unwrap();
    let start = session.create::<StartSample>("supervisor/start").unwrap();
    let mut announce = start.publisher().unwrap();
    let service = session
        .create_with::<KinematicsSample>("test/pin", &TWO)
        .unwrap();
    let mut inbox = service.subscriber(64).unwrap();
    let mut old = service.publisher().unwrap();
    let mut new = service.publisher().unwrap();
    const CHANNEL: usize = 0;
    let mut pins = Pins::default();
    pins[CHANNEL] = old.id();
    inbox.pin_to(
        Announcements::board(start.subscriber(4).unwrap(), pins),
        CHANNEL,
    );
    old.publish(0, sample(1.0), 0).unwrap();
    new.publish(0, sample(2.0), 0).unwrap();
    assert_eq!(taken(&mut inbox), vec![(0, 1.0)]);
    assert_eq!(inbox.foreign, 1);
    // The new publisher announced (a restart): its samples are taken, and once the board has
    // taken the announcement (at the first mismatch after it: the table is looked at lazily,
    // and a restart's old publisher is dead), the old one's are not.
    pins[CHANNEL] = new.id();
    announce
        .publish(
            0,
            StartSample {
                pins,
                ..StartSample::default()
            },
            0,
        )
        .unwrap();
    new.publish(1, sample(2.0), 0).unwrap();
    assert_eq!(taken(&mut inbox), vec![(1, 2.0)]);
    assert_eq!(inbox.foreign, 1);
    old.publish(2, sample(1.0), 0).unwrap();
    new.publish(2, sample(2.0), 0).unwrap();
    assert_eq!(taken(&mut inbox), vec![(2, 2.0)]);
    assert_eq!(inbox.foreign, 2);
}
