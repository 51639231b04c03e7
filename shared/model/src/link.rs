//! What a consumer receives on a channel at tick `k` under injected delay, jitter, loss and
//! corruption (docs/delay.md §1, docs/model.md §3.5): the newest sample that has arrived, in
//! order, or nothing new (the consumer holds the last one and knows its age).
//!
//! Both drivers (the reference simulation and the processes) run the same `Link`, so a run with
//! channel faults stays bit for bit equal to the reference.

use crate::signals::Validate;

/// What an injected channel fault does to the samples of its window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Effect {
    /// Each sample arrives `ticks + j` ticks after it was published, `j` drawn from
    /// `0..=jitter` (delays of overlapping windows add up).
    Delay {
        /// The constant part `D`, ticks.
        ticks: u64,
        /// The jitter bound `J`, ticks.
        jitter: u64,
    },
    /// Each sample is lost with `probability` (seeded draw); a loss lasts `burst` samples.
    Drop {
        /// The long-run fraction of samples lost.
        probability: f64,
        /// Consecutive samples one loss takes (at least 1).
        burst: u64,
    },
    /// Every float of the sample is replaced by this value (alternating signs).
    Corrupt(f64),
}

/// One injected fault on one channel: `effect` for the samples published in `start..end`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impairment {
    /// First tick affected.
    pub start: u64,
    /// First tick no longer affected (`u64::MAX`: to the end).
    pub end: u64,
    /// What it does.
    pub effect: Effect,
}

/// What the consumer has at tick `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arrival<T> {
    /// A sample newer than any delivered before, valid; `None`: hold the last one.
    pub sample: Option<T>,
    /// Ticks since the held sample was published (`k − k_s`).
    pub age: u64,
    /// How far the age exceeds the delay the scenario configures for tick `k` (`D + J`): the
    /// watchdog's measure of silence. Without a delay, the ticks since the last sample.
    pub overdue: u64,
}

impl<T> Arrival<T> {
    /// The sample of this very tick.
    pub fn fresh(sample: T) -> Self {
        Arrival {
            sample: Some(sample),
            age: 0,
            overdue: 0,
        }
    }

    /// Nothing new for `ticks` ticks, on a channel without delay.
    pub fn silent_for(ticks: u64) -> Self {
        Arrival {
            sample: None,
            age: ticks,
            overdue: ticks,
        }
    }
}

/// The consumer end of one channel.
#[derive(Debug, Clone)]
pub struct Link<T> {
    windows: Vec<Impairment>,
    /// The last `history.len()` recorded samples by publication tick; a slot whose tick is not
    /// the one looked for holds nothing usable.
    history: Vec<Option<(u64, T)>>,
    /// By arrival tick: the newest sample due then (`(arrival, published)`). Older samples due
    /// at the same tick would be discarded on arrival anyway (in-order delivery).
    due: Vec<Option<(u64, u64)>>,
    /// Per window, its loss process (drop windows only use theirs).
    bursts: Vec<Burst>,
    seed: u64,
    stream: u64,
    /// The newest sample delivered (valid or not): older ones are discarded.
    newest: Option<u64>,
    /// The publication tick of the valid sample the consumer holds.
    held: Option<u64>,
    /// The first tick the consumer asked for (a restarted one starts late).
    first_take: Option<u64>,
    last_recorded: Option<u64>,
    /// Samples rejected by validation.
    pub invalid: u64,
    /// Samples lost by an injected drop fault.
    pub dropped: u64,
    /// Samples never recorded (they came too late for their tick).
    pub missing: u64,
}

impl<T: Copy + Default + Validate> Link<T> {
    /// The link of a channel under its `impairments`; `stream` is the channel's stable id, so
    /// that each channel draws from `seed` on its own (allocates once, here).
    pub fn new(impairments: Vec<Impairment>, stream: u64, seed: u64) -> Self {
        let max_delay: u64 = impairments
            .iter()
            .map(|w| match w.effect {
                Effect::Delay { ticks, jitter } => ticks + jitter,
                _ => 0,
            })
            .sum();
        let len = max_delay as usize + 1;
        Link {
            bursts: impairments.iter().map(Burst::of).collect(),
            windows: impairments,
            history: vec![None; len],
            due: vec![None; len],
            seed,
            stream,
            newest: None,
            held: None,
            first_take: None,
            last_recorded: None,
            invalid: 0,
            dropped: 0,
            missing: 0,
        }
    }

    /// Takes the sample published at tick `k` and returns what the consumer has at tick `k`.
    pub fn deliver(&mut self, k: u64, produced: T) -> Arrival<T> {
        self.record(k, produced);
        self.take(k)
    }

    /// Stores the sample published at tick `k` for the tick at which it arrives, unless it is
    /// lost; corrupts it if a corruption window says so.
    pub fn record(&mut self, k: u64, produced: T) {
        self.record_arrived(k, produced, 0);
    }

    /// Takes at tick `now` the sample published at tick `k < now` that a real network delivered
    /// late (two sites, docs/sites.md §5: the newest sample that arrived is the one used) and
    /// returns what the consumer has at `now`. The configured impairments apply on top: it is
    /// due at the later of `now` and its configured arrival.
    pub fn deliver_late(&mut self, now: u64, k: u64, produced: T) -> Arrival<T> {
        self.record_arrived(k, produced, now);
        self.take(now)
    }

    /// `record`, with the sample arriving no earlier than tick `at`.
    fn record_arrived(&mut self, k: u64, mut produced: T, at: u64) {
        if let Some(last) = self.last_recorded {
            self.missing += k.saturating_sub(last + 1);
        }
        self.last_recorded = Some(k);
        let mut delay = 0;
        let mut jitter = 0;
        for i in 0..self.windows.len() {
            let w = self.windows[i];
            if !(w.start..w.end).contains(&k) {
                continue;
            }
            match w.effect {
                Effect::Delay { ticks, jitter: j } => {
                    delay += ticks;
                    jitter += j;
                }
                Effect::Drop { burst, .. } => {
                    if self.lost(i, k, burst) {
                        self.dropped += 1;
                        return;
                    }
                }
                Effect::Corrupt(value) => produced.corrupt(value),
            }
        }
        if jitter > 0 {
            // j(k) uniform in 0..=J, keyed by (channel, k): the same whatever the order of
            // evaluation. The stream is offset so that jitter and loss draw independently.
            let u = unit_random(self.seed, self.stream ^ JITTER_STREAM, k);
            delay += ((u * (jitter + 1) as f64) as u64).min(jitter);
        }
        // Both ends know the start state: the tick-0 sample is there from tick 0
        // (docs/model.md §3.5).
        let arrival = if k == 0 { 0 } else { k + delay }.max(at);
        let len = self.history.len() as u64;
        self.history[(k % len) as usize] = Some((k, produced));
        let slot = &mut self.due[(arrival % len) as usize];
        match *slot {
            Some((a, s)) if a == arrival && s > k => {}
            _ => *slot = Some((arrival, k)),
        }
    }

    /// What the consumer has at tick `k` from the samples recorded so far: the newest one due
    /// by now if it is newer than the last delivered and valid, else nothing new. Never a
    /// made-up sample in place of a missing one.
    pub fn take(&mut self, k: u64) -> Arrival<T> {
        let first = *self.first_take.get_or_insert(k);
        let len = self.history.len() as u64;
        let due = match self.due[(k % len) as usize] {
            Some((arrival, s)) if arrival == k && self.newest.is_none_or(|n| s > n) => {
                match self.history[(s % len) as usize] {
                    Some((tick, sample)) if tick == s => Some((s, sample)),
                    _ => None,
                }
            }
            _ => None,
        };
        let mut sample = None;
        if let Some((s, value)) = due {
            self.newest = Some(s);
            if value.is_valid() {
                self.held = Some(s);
                sample = Some(value);
            } else {
                self.invalid += 1;
            }
        }
        let (age, overdue) = match self.held {
            Some(s) => {
                let age = k - s;
                (age, age.saturating_sub(self.configured_delay(k)))
            }
            // Nothing valid yet (a restarted consumer): silent since it started.
            None => (k - first + 1, k - first + 1),
        };
        Arrival {
            sample,
            age,
            overdue,
        }
    }

    /// `D + J` of the delay windows that cover tick `k`.
    fn configured_delay(&self, k: u64) -> u64 {
        self.windows
            .iter()
            .filter(|w| (w.start..w.end).contains(&k))
            .map(|w| match w.effect {
                Effect::Delay { ticks, jitter } => ticks + jitter,
                _ => 0,
            })
            .sum()
    }

    /// Whether the sample of tick `k` falls in a loss of drop window `i`: a loss starts at a
    /// tick with the window's start probability and takes `burst` samples.
    fn lost(&mut self, i: usize, k: u64, burst: u64) -> bool {
        let burst = burst.max(1);
        let q = self.bursts[i].start_probability;
        let start_window = self.windows[i].start;
        let starts = |t: u64| unit_random(self.seed, self.stream, t) < q;
        let newest_start = match self.bursts[i].asked {
            Some((asked, started)) if asked + 1 == k => {
                if starts(k) {
                    Some(k)
                } else {
                    started
                }
            }
            Some((asked, started)) if asked == k => started,
            // Out of order (a consumer that skipped ticks): look back over one burst.
            _ => (k.saturating_sub(burst - 1).max(start_window)..=k)
                .rev()
                .find(|&t| starts(t)),
        };
        self.bursts[i].asked = Some((k, newest_start));
        newest_start.is_some_and(|t| k - t < burst)
    }
}

/// The loss process of one drop window.
#[derive(Debug, Clone, Copy)]
struct Burst {
    /// `q`, chosen so that the long-run fraction lost is the window's `p`: `1 − (1 − q)^B = p`
    /// (exactly `p` for single losses).
    start_probability: f64,
    /// `(asked, started)`: the last tick asked and the newest loss start up to it, so that in
    /// tick order a burst costs one draw a tick.
    asked: Option<(u64, Option<u64>)>,
}

impl Burst {
    /// Computed once: the 1 kHz path only draws against it.
    fn of(window: &Impairment) -> Self {
        let start_probability = match window.effect {
            Effect::Drop { probability, burst } if burst > 1 => {
                1.0 - (1.0 - probability).powf(1.0 / burst as f64)
            }
            Effect::Drop { probability, .. } => probability,
            _ => 0.0,
        };
        Burst {
            start_probability,
            asked: None,
        }
    }
}

/// Keeps the jitter draws independent of the loss draws of the same channel.
const JITTER_STREAM: u64 = 0x6A09_E667_F3BC_C909;

/// A uniform draw in `[0, 1)` that depends only on (seed, channel, tick): the same in every
/// driver and independent of the order in which channels are served.
fn unit_random(seed: u64, channel: u64, tick: u64) -> f64 {
    let mut z = seed
        ^ channel.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ tick.wrapping_mul(0xD1B5_4A32_D192_ED03);
    // splitmix64 finaliser
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests;
