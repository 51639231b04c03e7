//! How long the relay held each unit, per direction, from its receipt to the end of its write:
//! the relay's own share of a hop (its draw, the wait for the unit ahead of it where order is
//! kept, its wake-up), which a benchmark subtracts from the hop it measured to see the rest's.

use std::sync::Mutex;
use std::time::Instant;

use hdrhistogram::Histogram;

use crate::Direction;

/// One histogram of stays per direction, ns.
pub struct Stays([Mutex<Histogram<u64>>; 2]);

impl Default for Stays {
    fn default() -> Self {
        // Three significant digits up to an hour: a stay is never longer than a test.
        let histogram = || Mutex::new(Histogram::new_with_max(3_600_000_000_000, 3).unwrap());
        Stays([histogram(), histogram()])
    }
}

impl Stays {
    /// A unit of `dir` received at `since` has just been written.
    pub fn record(&self, dir: Direction, since: Instant) {
        let ns = since.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64;
        let mut histogram = self.0[dir as usize].lock().unwrap();
        histogram.saturating_record(ns);
    }

    /// `to-target: N units, p50 … ms, p99 … ms, max … ms; to-client: …`.
    pub fn report(&self) -> String {
        let one = |dir: Direction| {
            let h = self.0[dir as usize].lock().unwrap();
            let ms = |q: f64| h.value_at_quantile(q) as f64 / 1e6;
            format!(
                "{}: {} units, p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
                dir.name(),
                h.len(),
                ms(0.5),
                ms(0.99),
                h.max() as f64 / 1e6
            )
        };
        format!("{}; {}", one(Direction::ToTarget), one(Direction::ToClient))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_stay_is_counted_in_its_own_direction_and_at_least_as_long_as_it_was() {
        let stays = Stays::default();
        let since = Instant::now() - Duration::from_millis(5);
        stays.record(Direction::ToClient, since);
        let report = stays.report();
        assert!(report.starts_with("to-target: 0 units"), "{report}");
        let client = report.split("; ").nth(1).unwrap();
        assert!(client.starts_with("to-client: 1 units"), "{report}");
        let p50: f64 = client
            .split("p50 ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(p50 >= 5.0, "{report}");
    }
}
