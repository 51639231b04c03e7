//! What a consumer receives on a channel at tick `k`, under injected delay and drops
//! (MODEL.md §3): the sample produced at `k - d` (the tick-0 sample while `k < d`), or nothing
//! when the tick's sample is dropped, in which case the consumer keeps its last one.
//!
//! A corrupted sample (NaN, ±Inf, huge values) and any other sample that fails validation is
//! rejected, counted and treated as missing. Both drivers (the reference simulation and the
//! processes) run the same `Link`, so a run with channel faults stays bit for bit equal to the
//! reference.

use crate::scenario::{Channel, CorruptValue, Fault, FaultKind};
use crate::signals::Validate;

/// A delay or drop window on one channel, in ticks.
#[derive(Debug, Clone, Copy)]
struct Window {
    start: u64,
    end: u64,
    effect: Effect,
}

#[derive(Debug, Clone, Copy)]
enum Effect {
    Delay(u64),
    Drop(f64),
    Corrupt(CorruptValue),
}

/// The consumer end of one channel.
#[derive(Debug, Clone)]
pub struct Link<T> {
    windows: Vec<Window>,
    /// Ring buffer of the last `history.len()` produced samples, indexed by tick.
    history: Vec<T>,
    first: Option<T>,
    seed: u64,
    channel: u64,
    /// Samples rejected by validation.
    pub invalid: u64,
    /// Samples dropped by an injected drop fault.
    pub dropped: u64,
}

impl<T: Copy + Default + Validate> Link<T> {
    /// The link of `channel` under the scenario's `faults` (allocates once, here).
    pub fn new(channel: Channel, faults: &[Fault], period_s: f64, seed: u64) -> Self {
        let windows: Vec<Window> = faults
            .iter()
            .filter(|f| f.channel == Some(channel))
            .filter_map(|f| {
                let effect = match f.kind {
                    FaultKind::Delay => Effect::Delay(u64::from(f.ticks.unwrap_or(0))),
                    FaultKind::Drop => Effect::Drop(f.probability.unwrap_or(0.0)),
                    FaultKind::Corrupt => Effect::Corrupt(f.value.unwrap_or(CorruptValue::Nan)),
                    _ => return None,
                };
                let (start, end) = f.tick_window(period_s);
                Some(Window { start, end, effect })
            })
            .collect();
        let max_delay: u64 = windows
            .iter()
            .map(|w| match w.effect {
                Effect::Delay(d) => d,
                _ => 0,
            })
            .sum();
        let channel_index = Channel::ALL.iter().position(|&c| c == channel).unwrap_or(0) as u64;
        Link {
            windows,
            history: vec![T::default(); max_delay as usize + 1],
            first: None,
            seed,
            channel: channel_index,
            invalid: 0,
            dropped: 0,
        }
    }

    /// Takes the sample produced at tick `k` and returns what the consumer uses at tick `k`:
    /// `None` when it is dropped or fails validation.
    pub fn deliver(&mut self, k: u64, produced: T) -> Option<T> {
        let len = self.history.len() as u64;
        self.history[(k % len) as usize] = produced;
        let first = *self.first.get_or_insert(produced);
        let mut delay = 0;
        let mut corrupt = None;
        for w in &self.windows {
            if (w.start..w.end).contains(&k) {
                match w.effect {
                    Effect::Delay(d) => delay += d,
                    Effect::Drop(p) => {
                        if unit_random(self.seed, self.channel, k) < p {
                            self.dropped += 1;
                            return None;
                        }
                    }
                    Effect::Corrupt(value) => corrupt = Some(value),
                }
            }
        }
        let mut sample = if delay > k {
            first
        } else {
            self.history[((k - delay) % len) as usize]
        };
        if let Some(value) = corrupt {
            sample.corrupt(match value {
                CorruptValue::Nan => f64::NAN,
                CorruptValue::Inf => f64::INFINITY,
                CorruptValue::Huge => 1e300,
            });
        }
        if sample.is_valid() {
            Some(sample)
        } else {
            self.invalid += 1;
            None
        }
    }
}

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
mod tests {
    use super::*;

    impl Validate for u64 {
        fn is_valid(&self) -> bool {
            *self != u64::MAX
        }
        fn corrupt(&mut self, _: f64) {
            *self = u64::MAX;
        }
    }

    fn fault(kind: FaultKind, at_s: f64, duration_s: Option<f64>) -> Fault {
        Fault {
            kind,
            process: None,
            channel: Some(Channel::SlaveToMaster),
            at_s,
            duration_s,
            ticks: (kind == FaultKind::Delay).then_some(3),
            probability: (kind == FaultKind::Drop).then_some(0.2),
            value: None,
        }
    }

    #[test]
    fn delay_uses_the_sample_of_k_minus_d_and_tick_zero_before() {
        let mut link: Link<u64> = Link::new(
            Channel::SlaveToMaster,
            &[fault(FaultKind::Delay, 0.0, None)],
            0.001,
            1,
        );
        let got: Vec<_> = (0..8).map(|k| link.deliver(k, 100 + k).unwrap()).collect();
        assert_eq!(got, [100, 100, 100, 100, 101, 102, 103, 104]);
    }

    #[test]
    fn a_delay_window_starts_and_ends_at_its_ticks() {
        let f = fault(FaultKind::Delay, 0.005, Some(0.003));
        let mut link: Link<u64> = Link::new(Channel::SlaveToMaster, &[f], 0.001, 1);
        let got: Vec<_> = (0..10).map(|k| link.deliver(k, k).unwrap()).collect();
        assert_eq!(got, [0, 1, 2, 3, 4, 2, 3, 4, 8, 9]);
    }

    #[test]
    fn other_channels_are_untouched() {
        let mut link: Link<u64> = Link::new(
            Channel::MasterToSlave,
            &[fault(FaultKind::Delay, 0.0, None)],
            0.001,
            1,
        );
        assert!((0..50).all(|k| link.deliver(k, k) == Some(k)));
    }

    #[test]
    fn corrupted_samples_are_rejected_and_counted() {
        let mut f = fault(FaultKind::Corrupt, 0.002, Some(0.003));
        f.value = Some(CorruptValue::Huge);
        let mut link: Link<u64> = Link::new(Channel::SlaveToMaster, &[f], 0.001, 1);
        let got: Vec<_> = (0..7).map(|k| link.deliver(k, k)).collect();
        assert_eq!(got, [Some(0), Some(1), None, None, None, Some(5), Some(6)]);
        assert_eq!(link.invalid, 3);
    }

    #[test]
    fn drops_are_seeded_and_near_their_probability() {
        let drops = |seed| {
            let mut link: Link<u64> = Link::new(
                Channel::SlaveToMaster,
                &[fault(FaultKind::Drop, 0.0, None)],
                0.001,
                seed,
            );
            (0..20_000)
                .filter(|&k| link.deliver(k, k).is_none())
                .count()
        };
        let (a, b, c) = (drops(1), drops(1), drops(2));
        assert_eq!(a, b, "same seed, same drops");
        assert_ne!(a, c, "another seed, other drops");
        // 20 % of 20 000 with a binomial σ of 57: ±6σ.
        assert!((3_650..4_350).contains(&a), "{a} drops");
    }
}
