//! The link model of docs/delay.md §1 on hand-checked sequences.

use super::*;

impl Validate for u64 {
    fn is_valid(&self) -> bool {
        *self != u64::MAX
    }
    fn corrupt(&mut self, _: f64) {
        *self = u64::MAX;
    }
}

fn link(start: u64, end: u64, effect: Effect, seed: u64) -> Link<u64> {
    Link::new(vec![Impairment { start, end, effect }], 5, seed)
}

fn delay(ticks: u64, jitter: u64) -> Effect {
    Effect::Delay { ticks, jitter }
}

/// What the consumer holds at each tick (the last sample delivered).
fn held(link: &mut Link<u64>, ticks: std::ops::Range<u64>) -> Vec<u64> {
    let mut last = None;
    ticks
        .map(|k| {
            if let Some(s) = link.deliver(k, k).sample {
                last = Some(s);
            }
            last.expect("the tick-0 sample is there from tick 0")
        })
        .collect()
}

#[test]
fn delay_uses_the_sample_of_k_minus_d_and_tick_zero_before() {
    let mut link = link(0, u64::MAX, delay(3, 0), 1);
    let got: Vec<_> = (0..8).map(|k| link.deliver(k, 100 + k)).collect();
    let samples: Vec<_> = got.iter().map(|a| a.sample).collect();
    // Today's semantics (docs/model.md §3.5): ticks 0-3 use the tick-0 sample, then k - 3.
    let want = [100, 0, 0, 0, 101, 102, 103, 104].map(|s| Some(s).filter(|&s| s > 0));
    assert_eq!(samples, want);
    let ages: Vec<_> = got.iter().map(|a| a.age).collect();
    assert_eq!(ages, [0, 1, 2, 3, 3, 3, 3, 3]);
    assert!(got.iter().all(|a| a.overdue == 0), "{got:?}");
}

#[test]
fn a_delay_window_delays_the_samples_published_in_it_and_keeps_order() {
    // Samples 5, 6, 7 arrive at 8, 9, 10, but sample 8 arrives at 8: they are never delivered.
    let mut link = link(5, 8, delay(3, 0), 1);
    assert_eq!(held(&mut link, 0..10), [0, 1, 2, 3, 4, 4, 4, 4, 8, 9]);
}

#[test]
fn a_link_without_impairments_passes_everything() {
    let mut link: Link<u64> = Link::new(Vec::new(), 5, 1);
    assert!((0..50).all(|k| link.deliver(k, k) == Arrival::fresh(k)));
}

#[test]
fn jitter_is_seeded_within_its_bound_and_never_reorders() {
    let run = |seed| {
        let mut link = link(0, u64::MAX, delay(10, 20), seed);
        (0..5_000).map(|k| link.deliver(k, k)).collect::<Vec<_>>()
    };
    let (a, b, c) = (run(1), run(1), run(2));
    assert_eq!(a, b, "same seed, same arrivals");
    assert_ne!(a, c, "another seed, other arrivals");
    let mut newest = 0;
    for (k, arrival) in a.iter().enumerate().skip(1) {
        assert!(arrival.age >= 10 || k < 10, "tick {k}: {arrival:?}");
        assert!(arrival.age <= 30, "tick {k}: {arrival:?}");
        assert_eq!(arrival.overdue, 0, "tick {k}");
        if let Some(s) = arrival.sample {
            assert!(s > newest, "tick {k}: {s} after {newest}");
            newest = s;
        }
    }
    // In-order delivery discards what a newer sample overtook: with J = 20 most samples.
    let fresh = a.iter().filter(|x| x.sample.is_some()).count();
    assert!((500..4_000).contains(&fresh), "{fresh} of 5000");
}

#[test]
fn without_jitter_a_zero_bound_changes_nothing() {
    let mut plain = link(0, u64::MAX, delay(7, 0), 3);
    let mut zero: Link<u64> = Link::new(
        vec![
            Impairment {
                start: 0,
                end: u64::MAX,
                effect: delay(7, 0),
            },
            Impairment {
                start: 0,
                end: u64::MAX,
                effect: delay(0, 0),
            },
        ],
        5,
        3,
    );
    assert!((0..500).all(|k| plain.deliver(k, k) == zero.deliver(k, k)));
}

/// In realtime a late sample is never recorded: the tick that would have used it holds the
/// last value, rather than read an old or default slot of the ring.
#[test]
fn a_sample_that_never_arrived_is_missing_not_stale() {
    let mut link = link(0, u64::MAX, delay(3, 0), 1);
    let got: Vec<_> = (0..10)
        .map(|k| {
            if k == 2 || k == 6 {
                link.take(k)
            } else {
                link.deliver(k, 100 + k)
            }
        })
        .collect();
    let samples: Vec<_> = got.iter().map(|a| a.sample).collect();
    // Tick 2's sample was due at 5, tick 6's at 9: both never came.
    let want = [
        Some(100),
        None,
        None,
        None,
        Some(101),
        None,
        Some(103),
        Some(104),
        Some(105),
        None,
    ];
    assert_eq!(samples, want);
    assert_eq!(link.missing, 2);
    // The watchdog sees one tick of silence at 5 and at 9.
    assert_eq!(got[5].overdue, 1);
    assert_eq!(got[9].overdue, 1);
    assert_eq!(got[8].overdue, 0);
}

#[test]
fn a_restarted_consumer_starts_with_nothing_due_from_before() {
    let mut link = link(0, u64::MAX, delay(2, 0), 1);
    // A consumer restarted at tick 10 has not seen ticks 8 and 9.
    let a = link.deliver(10, 110);
    assert_eq!((a.sample, a.overdue), (None, 1));
    assert_eq!(link.deliver(11, 111).sample, None);
    let a = link.deliver(12, 112);
    assert_eq!((a.sample, a.age, a.overdue), (Some(110), 2, 0));
}

#[test]
fn corrupted_samples_are_rejected_and_counted() {
    let mut link = link(2, 5, Effect::Corrupt(1e300), 1);
    let got: Vec<_> = (0..7).map(|k| link.deliver(k, k).sample).collect();
    assert_eq!(got, [Some(0), Some(1), None, None, None, Some(5), Some(6)]);
    assert_eq!(link.invalid, 3);
}

fn losses(seed: u64, probability: f64, burst: u64) -> Vec<bool> {
    let mut link = link(0, u64::MAX, Effect::Drop { probability, burst }, seed);
    (0..20_000)
        .map(|k| link.deliver(k, k).sample.is_none())
        .collect()
}

#[test]
fn drops_are_seeded_and_near_their_probability() {
    let count = |v: Vec<bool>| v.into_iter().filter(|&l| l).count();
    let (a, b, c) = (
        count(losses(1, 0.2, 1)),
        count(losses(1, 0.2, 1)),
        count(losses(2, 0.2, 1)),
    );
    assert_eq!(a, b, "same seed, same drops");
    assert_ne!(a, c, "another seed, other drops");
    // 20 % of 20 000 with a binomial σ of 57: ±6σ.
    assert!((3_650..4_350).contains(&a), "{a} drops");
}

#[test]
fn a_burst_loses_consecutive_samples_at_the_same_long_run_rate() {
    let lost = losses(1, 0.05, 10);
    let total = lost.iter().filter(|&&l| l).count();
    // 5 % of 20 000 = 1000; bursts of 10 make the count lumpy (about 100 bursts, σ ≈ 100).
    assert!((500..1_600).contains(&total), "{total} lost");
    // Every run of losses is at least a burst long, except where bursts are cut by tick 0.
    let mut run = 0;
    let mut runs = Vec::new();
    for l in lost {
        if l {
            run += 1;
        } else if run > 0 {
            runs.push(run);
            run = 0;
        }
    }
    assert!(runs.iter().skip(1).all(|&r| r >= 10), "{runs:?}");
}

#[test]
fn a_consumer_that_skips_ticks_sees_the_same_losses() {
    let sequential = losses(4, 0.1, 7);
    let mut link = link(
        0,
        u64::MAX,
        Effect::Drop {
            probability: 0.1,
            burst: 7,
        },
        4,
    );
    for k in (0..20_000).filter(|k| k % 13 != 5) {
        let lost = link.deliver(k, k).sample.is_none();
        assert_eq!(lost, sequential[k as usize], "tick {k}");
    }
}

#[test]
fn a_loss_under_delay_grows_the_age_past_the_delay() {
    let mut link: Link<u64> = Link::new(
        vec![
            Impairment {
                start: 0,
                end: u64::MAX,
                effect: delay(4, 0),
            },
            Impairment {
                start: 10,
                end: 13,
                effect: Effect::Drop {
                    probability: 1.0,
                    burst: 1,
                },
            },
        ],
        5,
        1,
    );
    let got: Vec<_> = (0..20).map(|k| link.deliver(k, k)).collect();
    // Samples 10, 11, 12 are lost; they were due at 14, 15, 16.
    let overdue: Vec<_> = got.iter().map(|a| a.overdue).collect();
    assert_eq!(
        overdue,
        [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3, 0, 0, 0]
    );
    assert_eq!(link.dropped, 3);
}

#[test]
fn a_sample_the_network_delivered_late_is_used_with_its_age() {
    let mut link: Link<u64> = Link::new(Vec::new(), 5, 1);
    assert_eq!(link.deliver(0, 100).sample, Some(100));
    // Ticks 1-4 got nothing; at tick 5 the sample of tick 3 is the newest that arrived.
    for k in 1..5 {
        assert_eq!(link.take(k).sample, None);
    }
    let late = link.deliver_late(5, 3, 103);
    assert_eq!((late.sample, late.age, late.overdue), (Some(103), 2, 2));
    // Held after: it ages; an older sample arriving later still is not newer.
    let next = link.deliver_late(6, 2, 102);
    assert_eq!((next.sample, next.age), (None, 3));
    // With a configured delay on top, the later of the two arrivals counts.
    let mut delayed = link_with_delay();
    delayed.deliver(0, 100);
    assert_eq!(delayed.deliver_late(4, 3, 103).sample, None);
    assert_eq!(delayed.take(5).sample, Some(103));
}

fn link_with_delay() -> Link<u64> {
    link(0, u64::MAX, delay(2, 0), 1)
}
