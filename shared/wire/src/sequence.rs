//! The receiver's view of one stream's sequence numbers (docs/sites.md §2): a sample newer than the
//! newest delivered is delivered (the numbers skipped are counted lost); one that is not is a
//! reordered or duplicate sample, discarded and counted, so the consumer never steps back in time.

/// What to do with an arriving sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// Newer than everything delivered: hand it to the consumer. `lost` numbers were skipped
    /// since the previous delivery.
    Delivered {
        /// Sequence numbers between the previous delivery and this one.
        lost: u64,
    },
    /// Not newer than the newest delivered (reordered or duplicated): discard it.
    Stale,
}

/// Counts and decides for one stream.
///
/// Accounting: every number up to the newest delivered is either delivered or lost
/// (`delivered + lost == newest + 1`, once something arrived), and every arrival is either
/// delivered or stale. A sample counted lost that turns up later stays lost (the consumer never
/// used it) and its arrival counts as stale.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Sequence {
    /// One past the newest delivered number: the lowest number still deliverable.
    next: u64,
    /// Samples delivered.
    pub delivered: u64,
    /// Numbers skipped (gaps), never delivered.
    pub lost: u64,
    /// Arrivals discarded as reordered or duplicate.
    pub stale: u64,
}

impl Sequence {
    /// A stream whose first number is 0: numbers before the first arrival count as lost.
    pub const fn new() -> Self {
        Sequence {
            next: 0,
            delivered: 0,
            lost: 0,
            stale: 0,
        }
    }

    /// Decides on the sample numbered `seq` and counts it.
    pub fn observe(&mut self, seq: u64) -> Arrival {
        if seq < self.next {
            self.stale += 1;
            return Arrival::Stale;
        }
        let lost = seq - self.next;
        self.lost += lost;
        self.delivered += 1;
        self.next = seq + 1;
        Arrival::Delivered { lost }
    }

    /// The sender started again (a restarted link): its numbers start again from 0. The counts
    /// so far stay.
    pub fn restart(&mut self) {
        self.next = 0;
    }

    /// The newest number delivered, if any.
    pub fn newest(&self) -> Option<u64> {
        self.next.checked_sub(1).filter(|_| self.delivered > 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn a_restarted_sender_is_delivered_from_zero_again() {
        let mut s = Sequence::new();
        for seq in 0..10 {
            s.observe(seq);
        }
        assert_eq!(s.observe(3), Arrival::Stale);
        s.restart();
        assert_eq!(s.observe(0), Arrival::Delivered { lost: 0 });
        assert_eq!((s.delivered, s.lost, s.stale), (11, 0, 1));
    }

    #[test]
    fn in_order_samples_are_all_delivered() {
        let mut s = Sequence::new();
        for i in 0..5 {
            assert_eq!(s.observe(i), Arrival::Delivered { lost: 0 });
        }
        assert_eq!((s.delivered, s.lost, s.stale), (5, 0, 0));
        assert_eq!(s.newest(), Some(4));
    }

    #[test]
    fn a_gap_counts_its_numbers_lost() {
        let mut s = Sequence::new();
        s.observe(0);
        assert_eq!(s.observe(4), Arrival::Delivered { lost: 3 });
        assert_eq!((s.delivered, s.lost, s.stale), (2, 3, 0));
    }

    #[test]
    fn a_first_sample_after_zero_counts_the_ones_before_lost() {
        let mut s = Sequence::new();
        assert_eq!(s.observe(2), Arrival::Delivered { lost: 2 });
        assert_eq!(s.newest(), Some(2));
    }

    #[test]
    fn a_late_sample_is_discarded_and_stays_lost() {
        let mut s = Sequence::new();
        s.observe(0);
        s.observe(2); // 1 lost
        assert_eq!(s.observe(1), Arrival::Stale);
        assert_eq!((s.delivered, s.lost, s.stale), (2, 1, 1));
    }

    #[test]
    fn a_duplicate_is_discarded() {
        let mut s = Sequence::new();
        s.observe(0);
        s.observe(1);
        assert_eq!(s.observe(1), Arrival::Stale);
        assert_eq!(s.observe(0), Arrival::Stale);
        assert_eq!((s.delivered, s.lost, s.stale), (2, 0, 2));
    }

    #[test]
    fn nothing_arrived_means_no_newest() {
        assert_eq!(Sequence::new().newest(), None);
    }

    proptest! {
        #[test]
        fn every_number_and_every_arrival_is_accounted_for(
            arrivals in proptest::collection::vec(0u64..64, 1..200)
        ) {
            let mut s = Sequence::new();
            let mut newest: Option<u64> = None;
            for &seq in &arrivals {
                let a = s.observe(seq);
                // Delivered exactly when newer than everything delivered before.
                prop_assert_eq!(matches!(a, Arrival::Delivered { .. }), newest.is_none_or(|n| seq > n));
                if matches!(a, Arrival::Delivered { .. }) {
                    newest = Some(seq);
                }
            }
            prop_assert_eq!(s.newest(), newest);
            prop_assert_eq!(s.delivered + s.lost, newest.unwrap() + 1);
            prop_assert_eq!(s.delivered + s.stale, arrivals.len() as u64);
        }
    }
}
