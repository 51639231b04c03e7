//! The rows a run's figures are drawn from: every row of a run up to `MAX_ROWS` ticks, every
//! `s`-th row of a longer one, so that drawing a run of hours keeps no more than a short run's
//! rows in memory (and a picture could not show more points anyway).

use crate::trace::TraceRow;

/// Rows kept at most: a 20 s run at 1 kHz keeps every row.
pub const MAX_ROWS: u64 = 20_000;

/// Every `stride`-th row of a run, by tick.
#[derive(Debug, Clone)]
pub struct ThinnedRows {
    stride: u64,
    rows: Vec<TraceRow>,
}

impl ThinnedRows {
    /// For a run of `ticks` ticks.
    pub fn for_ticks(ticks: u64) -> Self {
        let stride = ticks.div_ceil(MAX_ROWS).max(1);
        ThinnedRows {
            stride,
            rows: Vec::with_capacity(ticks.div_ceil(stride).min(MAX_ROWS) as usize),
        }
    }

    /// Keeps `row` if its tick is on the stride.
    pub fn push(&mut self, row: &TraceRow) {
        if row.tick.is_multiple_of(self.stride) {
            self.rows.push(*row);
        }
    }

    /// The rows kept, in tick order.
    pub fn rows(&self) -> &[TraceRow] {
        &self.rows
    }

    /// One row kept per this many ticks.
    pub fn stride(&self) -> u64 {
        self.stride
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_runs_keep_every_row_and_long_ones_at_most_the_budget() {
        let row = |tick| TraceRow {
            tick,
            ..TraceRow::default()
        };
        let mut short = ThinnedRows::for_ticks(20_000);
        (0..20_000).for_each(|k| short.push(&row(k)));
        assert_eq!((short.stride(), short.rows().len()), (1, 20_000));

        let ticks = 3_600_000;
        let mut hour = ThinnedRows::for_ticks(ticks);
        (0..ticks).for_each(|k| hour.push(&row(k)));
        assert_eq!(hour.stride(), 180);
        assert_eq!(hour.rows().len() as u64, MAX_ROWS);
        assert_eq!(hour.rows()[1].tick, 180);
        // A run that stops early keeps fewer.
        let mut cut = ThinnedRows::for_ticks(ticks);
        (0..1000).for_each(|k| cut.push(&row(k)));
        assert_eq!(cut.rows().len(), 6);
    }
}
