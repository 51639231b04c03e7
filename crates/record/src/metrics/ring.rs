//! A per-axis signal's last values by tick: what the delay and feel figures read back across a
//! delay or a shift without keeping the trace. A tick that never came (a trace with skipped
//! rows) reads as missing, not as whatever its slot last held.

use crate::trace::TASK;

/// The last `most_back + 1` values, by tick.
#[derive(Debug, Clone)]
pub(crate) struct Ring {
    slots: Vec<Option<(u64, [f64; TASK])>>,
}

impl Ring {
    /// Room for `s(k − most_back)` to be read at tick `k`.
    pub(crate) fn new(most_back: u64) -> Ring {
        Ring {
            slots: vec![None; most_back as usize + 1],
        }
    }

    /// `s(k) = v`.
    pub(crate) fn push(&mut self, k: u64, v: [f64; TASK]) {
        let len = self.slots.len() as u64;
        self.slots[(k % len) as usize] = Some((k, v));
    }

    /// `s(k − back)`, if that tick came.
    pub(crate) fn back(&self, k: u64, back: u64) -> Option<&[f64; TASK]> {
        let tick = k.checked_sub(back)?;
        let len = self.slots.len() as u64;
        match &self.slots[(tick % len) as usize] {
            Some((t, v)) if *t == tick => Some(v),
            _ => None,
        }
    }
}
