//! The offset between the two sites' CLOCK_MONOTONIC clocks, from four-timestamp pings (NTP's
//! on-wire method, RFC 5905 §8), the bound on it that a window of pings proves, and the round
//! trip's distribution.
//!
//! A ping: the client stamps `t1` and sends; the server stamps `t2` on receipt and `t3` on its
//! reply; the client stamps `t4` on receipt. With `θ` the server's clock minus the client's and
//! `d1`, `d2` the one-way delays, `t2 = t1 + d1 + θ` and `t4 = t3 + d2 − θ`, so (RFC 5905 §8)
//!
//! ```text
//! offset     = ((t2 − t1) + (t3 − t4)) / 2 = θ + (d1 − d2) / 2
//! round trip = (t4 − t1) − (t3 − t2)       = d1 + d2
//! ```
//!
//! Both delays are ≥ 0, so every ping proves `t3 − t4 ≤ θ ≤ t2 − t1`, and the window of pings
//! proves the intersection of those intervals, `[max(t3 − t4), min(t2 − t1)]`: the smallest
//! delay seen each way, from whichever pings had them (Paxson's independent minima). That bound
//! is never looser than the one ping with the smallest round trip (NTP's minimum filter,
//! RFC 5905 §10), which needs both of its delays small at once.
//!
//! The estimate is the median of the window's offsets, kept inside that bound. Each ping errs by
//! `(d1 − d2) / 2`; where the two ways' delays are alike in distribution (one path, jitter each
//! way) the errors cancel in the median, to tens of µs under 10 ± 2 ms of jitter where the
//! fastest ping alone errs by hundreds. A way that is slower for good (a queue only one way
//! builds) biases the median by half the difference of the typical delays, but never out of
//! the bound. The intersection assumes the clocks do not drift apart within the window; when
//! they have (the intervals no longer meet), the estimate is the fastest ping's.

use bytemuck::{Pod, Zeroable};
use hdrhistogram::Histogram;

/// Pings the estimate is made from by default: the newest this many. Short enough to follow a
/// drifting clock pair (a few seconds at a few pings a second), long enough that some crossed
/// an idle network each way. Under jitter a longer window tightens the estimate (`with_window`;
/// `the_intersection_beats_the_minimum_filter_under_jitter` measures both).
pub const WINDOW: usize = 16;

/// The ping on the wire, both ways: the client sends it with `t1_ns`; the server echoes it with
/// `t2_ns` and `t3_ns` filled in. `t4` never travels: the client stamps it on receipt.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct Ping {
    /// The client's number for this ping: tells a reply from a late reply to an older one.
    pub id: u64,
    /// Client's clock at sending, ns.
    pub t1_ns: u64,
    /// Server's clock at receipt, ns (0 in the request).
    pub t2_ns: u64,
    /// Server's clock at replying, ns (0 in the request).
    pub t3_ns: u64,
}

impl Ping {
    /// The client's request number `id`, sent at `t1_ns`.
    pub fn request(id: u64, t1_ns: u64) -> Ping {
        Ping {
            id,
            t1_ns,
            ..Ping::default()
        }
    }

    /// The server's reply to this request: received at `t2_ns`, sent at `t3_ns` (stamp `t3`
    /// as late as possible, just before sending, so the server's own time is excluded).
    pub fn answer(self, t2_ns: u64, t3_ns: u64) -> Ping {
        Ping {
            t2_ns,
            t3_ns,
            ..self
        }
    }
}

/// `Ping`'s layout hash, for its `Stream`.
pub const PING_LAYOUT: u64 = crate::layout_hash!(Ping as "teleop::Ping" {
    id: u64,
    t1_ns: u64,
    t2_ns: u64,
    t3_ns: u64,
});

/// One completed ping's four timestamps, ns: `t1`, `t4` on the client's clock, `t2`, `t3` on the
/// server's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timestamps {
    /// Client sends.
    pub t1: u64,
    /// Server receives.
    pub t2: u64,
    /// Server replies.
    pub t3: u64,
    /// Client receives.
    pub t4: u64,
}

/// Timestamps that no real ping produces (a clock stepped back, a corrupted or forged reply).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "ping timestamps out of order: t1 {} t2 {} t3 {} t4 {} (need t1 ≤ t4, t2 ≤ t3, t3 − t2 ≤ t4 − t1)",
    .0.t1, .0.t2, .0.t3, .0.t4
)]
pub struct BadPing(pub Timestamps);

impl Timestamps {
    /// The completed ping of `reply` received at `t4`.
    pub fn of(reply: &Ping, t4: u64) -> Self {
        Timestamps {
            t1: reply.t1_ns,
            t2: reply.t2_ns,
            t3: reply.t3_ns,
            t4,
        }
    }

    /// `((t2 − t1) + (t3 − t4)) / 2`: the server's clock minus the client's, ns (RFC 5905 §8).
    pub fn offset_ns(&self) -> i64 {
        let [t1, t2, t3, t4] = [self.t1, self.t2, self.t3, self.t4].map(i128::from);
        (((t2 - t1) + (t3 - t4)) / 2) as i64
    }

    /// `(t4 − t1) − (t3 − t2)`: time on the wire both ways, ns (RFC 5905 §8); `None` when the
    /// timestamps cannot come from a real ping.
    pub fn round_trip_ns(&self) -> Option<u64> {
        let client = self.t4.checked_sub(self.t1)?;
        let server = self.t3.checked_sub(self.t2)?;
        client.checked_sub(server)
    }
}

/// The clock offset as estimated now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Estimate {
    /// The server's (remote) clock minus the client's (local), ns.
    pub offset_ns: i64,
    /// The true offset is within `offset_ns ± uncertainty_ns`: the distance to the far end of
    /// the window's intersection (at most the smallest round trip).
    pub uncertainty_ns: u64,
    /// The window's smallest round trip, ns.
    pub round_trip_ns: u64,
}

impl Estimate {
    /// A time on the remote clock, on the local one: `remote − offset` (saturating at the
    /// ends of `u64`).
    pub fn to_local(&self, remote_ns: u64) -> u64 {
        (i128::from(remote_ns) - i128::from(self.offset_ns)).clamp(0, i128::from(u64::MAX)) as u64
    }

    /// The one-way latency of a sample sent at `remote_send_ns` (remote clock) and received at
    /// `local_recv_ns` (local clock), ns. Within `± uncertainty_ns` of the truth; may come out
    /// slightly negative on a fast hop.
    pub fn one_way_ns(&self, remote_send_ns: u64, local_recv_ns: u64) -> i64 {
        (i128::from(local_recv_ns) - i128::from(self.to_local(remote_send_ns))) as i64
    }
}

/// Round trips above this saturate the histogram: 60 s, far past any link's timeout.
const ROUND_TRIP_MAX_NS: u64 = 60_000_000_000;

/// What one ping proves: `t3 − t4 ≤ θ ≤ t2 − t1`, and its round trip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Bounds {
    /// `t3 − t4`, ns.
    lower: i64,
    /// `t2 − t1`, ns.
    upper: i64,
    /// `d1 + d2`, ns.
    round_trip: u64,
}

impl Bounds {
    /// The middle of `lower..=upper` and its half-width, ns.
    fn middle(&self) -> (i64, u64) {
        let (lower, upper) = (i128::from(self.lower), i128::from(self.upper));
        (((lower + upper) / 2) as i64, ((upper - lower) / 2) as u64)
    }
}

/// The client's estimator: fed completed pings, it answers the current estimate and the round
/// trip's percentiles.
#[derive(Debug, Clone)]
pub struct ClockEstimator {
    /// The newest pings, a ring of the window's length (allocated once).
    window: Vec<Option<Bounds>>,
    /// Room to take the window's median in (allocated once, as long as the window).
    offsets: Vec<i64>,
    /// The estimate of the window as it is now.
    current: Option<Estimate>,
    /// Where the next ping goes in `window`.
    next: usize,
    /// Every accepted ping's round trip, ns (3 significant digits).
    round_trips: Histogram<u64>,
    /// Pings accepted.
    accepted: u64,
    /// Pings refused (`BadPing`).
    rejected: u64,
}

impl Default for ClockEstimator {
    fn default() -> Self {
        Self::new()
    }
}

impl ClockEstimator {
    /// An estimator over the newest `WINDOW` pings that has seen none.
    pub fn new() -> Self {
        Self::with_window(WINDOW)
    }

    /// An estimator over the newest `window` pings (at least 1). Allocates its ring and its
    /// histogram here, never in `add`.
    pub fn with_window(window: usize) -> Self {
        ClockEstimator {
            window: vec![None; window.max(1)],
            offsets: Vec::with_capacity(window.max(1)),
            current: None,
            next: 0,
            round_trips: Histogram::new_with_bounds(1, ROUND_TRIP_MAX_NS, 3)
                .expect("static histogram bounds are valid"),
            accepted: 0,
            rejected: 0,
        }
    }

    /// Takes one completed ping into the window (evicting the oldest once it is full); refuses
    /// impossible timestamps.
    pub fn add(&mut self, t: Timestamps) -> Result<(), BadPing> {
        let Some(round_trip) = t.round_trip_ns() else {
            self.rejected += 1;
            return Err(BadPing(t));
        };
        let [t1, t2, t3, t4] = [t.t1, t.t2, t.t3, t.t4].map(i128::from);
        self.window[self.next] = Some(Bounds {
            lower: (t3 - t4) as i64,
            upper: (t2 - t1) as i64,
            round_trip,
        });
        self.next = (self.next + 1) % self.window.len();
        self.round_trips.saturating_record(round_trip);
        self.accepted += 1;
        self.current = self.estimate_now();
        Ok(())
    }

    /// The median of the window's offsets within its intersection
    /// `[max(t3 − t4), min(t2 − t1)]`; the ping with the smallest round trip (the newest of
    /// equals) when the intervals do not meet; `None` before the first ping.
    pub fn estimate(&self) -> Option<Estimate> {
        self.current
    }

    /// A time on the remote clock, on the local one, by the current estimate; before the first
    /// ping, the remote time itself (no offset known yet).
    pub fn to_local(&self, remote_ns: u64) -> u64 {
        self.current.map_or(remote_ns, |e| e.to_local(remote_ns))
    }

    fn estimate_now(&mut self) -> Option<Estimate> {
        // Newest first, so that of equal round trips the newest wins.
        let n = self.window.len();
        let newest_first = (0..n).filter_map(|i| self.window[(self.next + n - 1 - i) % n]);
        let fastest = newest_first.clone().reduce(|best, p| {
            if p.round_trip < best.round_trip {
                p
            } else {
                best
            }
        })?;
        let meet = newest_first.clone().fold(fastest, |acc, p| Bounds {
            lower: acc.lower.max(p.lower),
            upper: acc.upper.min(p.upper),
            ..acc
        });
        if meet.lower > meet.upper {
            let (offset_ns, uncertainty_ns) = fastest.middle();
            return Some(Estimate {
                offset_ns,
                uncertainty_ns,
                round_trip_ns: fastest.round_trip,
            });
        }
        self.offsets.clear();
        self.offsets.extend(newest_first.map(|p| p.middle().0));
        let half = self.offsets.len() / 2;
        let median = *self.offsets.select_nth_unstable(half).1;
        let offset_ns = median.clamp(meet.lower, meet.upper);
        // The truth lies anywhere in the intersection: the bound reaches its far end.
        let (middle, half_width) = meet.middle();
        Some(Estimate {
            offset_ns,
            uncertainty_ns: half_width + middle.abs_diff(offset_ns),
            round_trip_ns: fastest.round_trip,
        })
    }

    /// The round trip at quantile `q` (0..=1) over every accepted ping, ns; `None` before the
    /// first.
    pub fn round_trip_quantile(&self, q: f64) -> Option<u64> {
        (self.accepted > 0).then(|| self.round_trips.value_at_quantile(q))
    }

    /// The median round trip, ns.
    pub fn round_trip_p50(&self) -> Option<u64> {
        self.round_trip_quantile(0.50)
    }

    /// The 99th percentile round trip, ns.
    pub fn round_trip_p99(&self) -> Option<u64> {
        self.round_trip_quantile(0.99)
    }

    /// Pings accepted.
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Pings refused as impossible.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic uniform draw in `0..n` (xorshift64*): tests need no random crate.
    struct Draw(u64);
    impl Draw {
        fn below(&mut self, n: u64) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) % n
        }
    }

    /// The ping of a client whose clock reads `t` and a server whose clock reads `t + theta`:
    /// sent at client time `t1`, `d1` to the server, `hold` there, `d2` back (all ns).
    fn ping(t1: u64, theta: i64, d1: u64, hold: u64, d2: u64) -> Timestamps {
        let t2 = (t1 as i64 + d1 as i64 + theta) as u64;
        let t3 = t2 + hold;
        let t4 = (t3 as i64 - theta + d2 as i64) as u64;
        Timestamps { t1, t2, t3, t4 }
    }

    #[test]
    fn the_formulas_on_one_worked_ping() {
        // θ = 1000, d1 = 50, hold 10, d2 = 70.
        let t = ping(100, 1000, 50, 10, 70);
        assert_eq!(
            t,
            Timestamps {
                t1: 100,
                t2: 1150,
                t3: 1160,
                t4: 230
            }
        );
        // ((1150 − 100) + (1160 − 230)) / 2 = 990 = θ + (50 − 70) / 2
        assert_eq!(t.offset_ns(), 990);
        // (230 − 100) − (1160 − 1150) = 120 = d1 + d2
        assert_eq!(t.round_trip_ns(), Some(120));
    }

    #[test]
    fn remote_times_convert_by_the_estimate_once_there_is_one() {
        let mut c = ClockEstimator::new();
        assert_eq!(c.to_local(5_000), 5_000, "no ping yet: no offset");
        // θ = 1000 with equal delays: the estimate is exact.
        c.add(ping(100, 1000, 60, 10, 60)).unwrap();
        assert_eq!(c.estimate().unwrap().offset_ns, 1000);
        assert_eq!(c.to_local(5_000), 4_000);
        assert_eq!(c.to_local(10), 0, "saturates at the clock's start");
    }

    #[test]
    fn asymmetric_delays_bias_the_estimate_by_half_the_difference_within_the_bound() {
        let mut c = ClockEstimator::new();
        let theta = -2_500_000;
        c.add(ping(10_000_000, theta, 3_000_000, 20_000, 1_000_000))
            .unwrap();
        let e = c.estimate().unwrap();
        assert_eq!(e.offset_ns, theta + 1_000_000);
        assert_eq!(e.uncertainty_ns, 2_000_000);
        assert!((e.offset_ns - theta).unsigned_abs() <= e.uncertainty_ns);
    }

    #[test]
    fn jittered_asymmetric_pings_stay_within_the_bound_and_tighten_it() {
        for (theta, seed) in [(3_700_000i64, 1u64), (-12_000_000_000, 2), (0, 3)] {
            let mut draw = Draw(0x9e37_79b9_7f4a_7c15 ^ seed);
            let mut c = ClockEstimator::new();
            let mut t1 = 1_000_000_000u64;
            let mut tightest = u64::MAX;
            for _ in 0..200 {
                // 200 µs base each way, the forward path 0..1 ms slower, 0..300 µs jitter on
                // each, 5..55 µs in the server.
                let d1 = 200_000 + draw.below(1_000_000) + draw.below(300_000);
                let d2 = 200_000 + draw.below(300_000);
                let t = ping(t1, theta, d1, 5_000 + draw.below(50_000), d2);
                tightest = tightest.min(t.round_trip_ns().unwrap());
                c.add(t).unwrap();
                let e = c.estimate().unwrap();
                // Integer halving may lose half a nanosecond.
                assert!(
                    (e.offset_ns - theta).unsigned_abs() <= e.uncertainty_ns + 1,
                    "θ {theta}: {e:?}"
                );
                t1 += 250_000_000;
            }
            let e = c.estimate().unwrap();
            // The window's best is near the best seen (16 of 200 pings).
            assert!(e.round_trip_ns < 2 * tightest, "{e:?} vs {tightest}");
            assert_eq!(c.accepted(), 200);
        }
    }

    /// The minimum filter's estimate: the window's ping with the smallest round trip alone.
    fn fastest_ping(pings: &[Timestamps]) -> i64 {
        pings
            .iter()
            .min_by_key(|t| t.round_trip_ns())
            .unwrap()
            .offset_ns()
    }

    #[test]
    fn the_median_beats_the_fastest_ping_under_jitter_each_way() {
        // The relay's 10 ± 2 ms uniform each way, independently, over a 256-ping window (the
        // link's), for eight clock pairs. Seeded, so the figures below are the same every run.
        let mut worst = [0u64; 2];
        for seed in 1..=8u64 {
            let mut draw = Draw(0x2545_f491_4f6c_dd1d ^ seed);
            let theta = (seed as i64 - 4) * 1_234_567;
            let mut c = ClockEstimator::with_window(256);
            let pings: Vec<_> = (0..256u64)
                .map(|i| {
                    let d1 = 8_000_000 + draw.below(4_000_000);
                    let d2 = 8_000_000 + draw.below(4_000_000);
                    ping(1_000_000_000 + i * 50_000_000, theta, d1, 20_000, d2)
                })
                .collect();
            for &t in &pings {
                c.add(t).unwrap();
            }
            let e = c.estimate().unwrap();
            let error = (e.offset_ns - theta).unsigned_abs();
            assert!(error <= e.uncertainty_ns + 1, "seed {seed}: {e:?}");
            worst[0] = worst[0].max(error);
            worst[1] = worst[1].max((fastest_ping(&pings) - theta).unsigned_abs());
        }
        // Each ping errs by (d1 − d2) / 2, ±0.8 ms (one standard deviation) here: in the median
        // of 256 they cancel to 79 µs at worst; the fastest ping alone errs by up to 121 µs.
        assert!(
            worst[0] < 100_000,
            "the median's worst error {} ns",
            worst[0]
        );
        assert!(worst[0] < worst[1], "{worst:?}");
    }

    #[test]
    fn a_way_slower_for_good_biases_the_estimate_but_not_out_of_its_bound() {
        // A queue builds one way only: the forward way 3 ms slower, both with jitter.
        let mut draw = Draw(11);
        let theta = 42_000;
        let mut c = ClockEstimator::with_window(64);
        for i in 0..64u64 {
            let d1 = 4_000_000 + draw.below(1_000_000);
            let d2 = 1_000_000 + draw.below(1_000_000);
            c.add(ping(i * 50_000_000, theta, d1, 10_000, d2)).unwrap();
        }
        let e = c.estimate().unwrap();
        let error = e.offset_ns - theta;
        assert!(error.unsigned_abs() <= e.uncertainty_ns, "{e:?}");
        // Half the 3 ms difference, give or take the jitter.
        assert!((1_200_000..1_800_000).contains(&error), "{e:?}");
    }

    #[test]
    fn clocks_that_moved_apart_fall_back_to_the_fastest_ping() {
        let mut c = ClockEstimator::with_window(8);
        // θ = 0, then θ = 1 ms: no offset lies in both pings' intervals.
        c.add(ping(0, 0, 100, 0, 100)).unwrap();
        c.add(ping(10_000, 1_000_000, 50, 0, 60)).unwrap();
        let e = c.estimate().unwrap();
        assert_eq!(
            (e.offset_ns, e.uncertainty_ns, e.round_trip_ns),
            (999_995, 55, 110)
        );
    }

    #[test]
    fn on_one_host_the_offset_is_near_zero() {
        // One clock, symmetric loopback delays of 10..30 µs.
        let mut draw = Draw(7);
        let mut c = ClockEstimator::new();
        for i in 0..50 {
            let d = 10_000 + draw.below(20_000);
            c.add(ping(1_000_000 * i, 0, d, 3_000, d)).unwrap();
        }
        let e = c.estimate().unwrap();
        assert_eq!(e.offset_ns, 0);
        assert!(e.uncertainty_ns < 40_000);
    }

    #[test]
    fn the_window_forgets_a_good_ping_after_sixteen_newer_ones() {
        let mut c = ClockEstimator::new();
        c.add(ping(0, 500, 10, 0, 10)).unwrap();
        assert_eq!(c.estimate().unwrap().round_trip_ns, 20);
        for i in 1..WINDOW as u64 {
            c.add(ping(i * 1000, 800, 100, 0, 100)).unwrap();
            assert_eq!(c.estimate().unwrap().round_trip_ns, 20, "{i}");
        }
        c.add(ping(99_000, 800, 100, 0, 100)).unwrap();
        let e = c.estimate().unwrap();
        assert_eq!((e.offset_ns, e.round_trip_ns), (800, 200));
    }

    #[test]
    fn a_longer_window_keeps_a_good_ping_longer() {
        let mut c = ClockEstimator::with_window(64);
        c.add(ping(0, 500, 10, 0, 10)).unwrap();
        for i in 1..64 {
            c.add(ping(i * 1000, 800, 100, 0, 100)).unwrap();
        }
        assert_eq!(c.estimate().unwrap().round_trip_ns, 20);
        c.add(ping(99_000, 800, 100, 0, 100)).unwrap();
        assert_eq!(c.estimate().unwrap().round_trip_ns, 200);
        // A window of 0 is taken as 1: the newest ping alone.
        let mut one = ClockEstimator::with_window(0);
        one.add(ping(0, 500, 10, 0, 10)).unwrap();
        one.add(ping(1000, 800, 100, 0, 100)).unwrap();
        assert_eq!(one.estimate().unwrap().offset_ns, 800);
    }

    #[test]
    fn impossible_timestamps_are_refused_and_counted() {
        let mut c = ClockEstimator::new();
        let back_in_time = Timestamps {
            t1: 100,
            t2: 5,
            t3: 6,
            t4: 90,
        };
        assert_eq!(c.add(back_in_time), Err(BadPing(back_in_time)));
        let server_slower_than_round_trip = Timestamps {
            t1: 0,
            t2: 0,
            t3: 100,
            t4: 50,
        };
        assert!(c.add(server_slower_than_round_trip).is_err());
        let server_backwards = Timestamps {
            t1: 0,
            t2: 10,
            t3: 5,
            t4: 50,
        };
        assert!(c.add(server_backwards).is_err());
        assert_eq!((c.accepted(), c.rejected()), (0, 3));
        assert_eq!(c.estimate(), None);
        assert_eq!(c.round_trip_p50(), None);
    }

    #[test]
    fn round_trip_percentiles_come_from_every_ping() {
        let mut c = ClockEstimator::new();
        // Round trips 1..=100 µs.
        for i in 1..=100u64 {
            c.add(ping(i * 1_000_000, 0, i * 500, 0, i * 500)).unwrap();
        }
        let p50 = c.round_trip_p50().unwrap();
        let p99 = c.round_trip_p99().unwrap();
        // 3 significant digits: within 0.1 %.
        assert!((49_950..=50_100).contains(&p50), "{p50}");
        assert!((98_900..=99_100).contains(&p99), "{p99}");
    }

    #[test]
    fn remote_times_convert_to_local_ones() {
        let e = Estimate {
            offset_ns: 1_000,
            uncertainty_ns: 10,
            round_trip_ns: 20,
        };
        assert_eq!(e.to_local(5_000), 4_000);
        assert_eq!(e.one_way_ns(5_000, 4_300), 300);
        let behind = Estimate {
            offset_ns: -1_000,
            ..e
        };
        assert_eq!(behind.to_local(5_000), 6_000);
        assert_eq!(behind.to_local(u64::MAX), u64::MAX);
        assert_eq!(e.to_local(10), 0);
    }

    #[test]
    fn a_reply_and_its_receipt_make_the_timestamps() {
        let reply = Ping {
            id: 3,
            t1_ns: 1,
            t2_ns: 2,
            t3_ns: 3,
        };
        assert_eq!(
            Timestamps::of(&reply, 4),
            Timestamps {
                t1: 1,
                t2: 2,
                t3: 3,
                t4: 4
            }
        );
    }
}
