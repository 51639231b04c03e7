//! What the operator feels (docs/delay.md §6): per task axis, how much of the hand's motion the
//! slave follows (the follow ratio) and how far the force the master renders to the hand is from
//! the remote contact force (the felt-force error), best over the shifts a delayed loop allows.
//! Running sums over rings of the last `D` ticks, as the other delay figures: no trace is kept.

use serde::{Deserialize, Serialize};

use super::PerAxis;
use super::ring::Ring;
use crate::trace::{TASK, TraceRow, TraceShape};

/// The remote contact is on along an axis while `|f_e|` on it exceeds this, N (N·m).
pub const CONTACT_ON: f64 = 1.0;

/// The figures of `summary.json` `metrics` (beside the delay figures), per task axis.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Feel {
    /// The slave's peak-to-peak motion over the master's; null where the master did not move.
    pub follow_ratio: PerAxis<Option<f64>>,
    /// `min over s of RMS(−f_m(k) − f_e(k + s)) / RMS(f_e(k + s))` over the ticks with the
    /// remote contact on (`|f_e(k + s)| > 1`), `s` in `[−D_back, +D_fwd]`; null where the
    /// contact was never on.
    pub felt_force_error: PerAxis<Option<f64>>,
    /// The shift `s` that gave `felt_force_error`, ticks: negative when the master renders the
    /// contact late, positive when it renders it ahead (a local model can).
    pub felt_force_shift_ticks: PerAxis<Option<i64>>,
}

/// Per axis `(Σ e², Σ f_e²)` of the felt-force error at one shift.
type Sums = [(f64, f64); TASK];

/// Builds `Feel` a row at a time, rows in tick order. Each shift's sums are taken in the order of
/// the tick `k` of `f_m(k)`, so the figures equal those of the whole trace summed at the end.
#[derive(Debug, Clone)]
pub struct FeelAccumulator {
    task: usize,
    /// `D_back`: how late direct force reflection can be, the force channel's delay.
    back: u64,
    /// `D_fwd`: how far a local model can lead, the position channel's delay.
    fwd: u64,
    f_m: Ring,
    f_e: Ring,
    /// Index `s + D_back` for `s` in `[−D_back, +D_fwd]`.
    sums: Vec<Sums>,
    /// Per axis `(min, max)` of `x_m` and of `x_s`.
    span_m: [(f64, f64); TASK],
    span_s: [(f64, f64); TASK],
}

impl FeelAccumulator {
    /// For rows of `shape`, with `back` and `fwd` the force and position delays, ticks.
    pub fn new(shape: TraceShape, back: u64, fwd: u64) -> FeelAccumulator {
        let empty = (f64::INFINITY, f64::NEG_INFINITY);
        FeelAccumulator {
            task: shape.task,
            back,
            fwd,
            f_m: Ring::new(fwd),
            f_e: Ring::new(back),
            sums: vec![[(0.0, 0.0); TASK]; (back + fwd + 1) as usize],
            span_m: [empty; TASK],
            span_s: [empty; TASK],
        }
    }

    /// Takes in the row of tick `row.tick`.
    pub fn push(&mut self, row: &TraceRow) {
        let k = row.tick;
        for i in 0..self.task {
            let (m, s) = (&mut self.span_m[i], &mut self.span_s[i]);
            *m = (m.0.min(row.x_m[i]), m.1.max(row.x_m[i]));
            *s = (s.0.min(row.x_s[i]), s.1.max(row.x_s[i]));
        }
        self.f_m.push(k, row.f_m);
        self.f_e.push(k, row.f_e);
        let task = self.task;
        let add = |sums: &mut Sums, f_m: &[f64; TASK], f_e: &[f64; TASK]| {
            for i in 0..task {
                if f_e[i].abs() > CONTACT_ON {
                    let e = -f_m[i] - f_e[i];
                    sums[i].0 += e * e;
                    sums[i].1 += f_e[i] * f_e[i];
                }
            }
        };
        // s < 0: this tick's f_m against f_e(k + s), which has come.
        for back in (1..=self.back).rev() {
            if let Some(f_e) = self.f_e.back(k, back) {
                add(&mut self.sums[(self.back - back) as usize], &row.f_m, f_e);
            }
        }
        // s ≥ 0: this tick's f_e against f_m(k − s), which came s ticks ago.
        for s in 0..=self.fwd {
            if let Some(f_m) = self.f_m.back(k, s) {
                add(&mut self.sums[(self.back + s) as usize], f_m, &row.f_e);
            }
        }
    }

    /// The figures of the rows taken in.
    pub fn finish(&self) -> Feel {
        let mut feel = Feel {
            follow_ratio: PerAxis::of_default(self.task),
            felt_force_error: PerAxis::of_default(self.task),
            felt_force_shift_ticks: PerAxis::of_default(self.task),
        };
        for i in 0..self.task {
            let master = self.span_m[i].1 - self.span_m[i].0;
            let slave = self.span_s[i].1 - self.span_s[i].0;
            feel.follow_ratio[i] = (master > 0.0).then(|| slave / master);
            // The smallest over the shifts; on a tie the earliest shift.
            let mut best: Option<(f64, i64)> = None;
            for (j, sums) in self.sums.iter().enumerate() {
                let (num, den) = sums[i];
                if den > 0.0 {
                    let error = (num / den).sqrt();
                    if best.is_none_or(|(b, _)| error < b) {
                        best = Some((error, j as i64 - self.back as i64));
                    }
                }
            }
            feel.felt_force_error[i] = best.map(|b| b.0);
            feel.felt_force_shift_ticks[i] = best.map(|b| b.1);
        }
        feel
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::padded;

    const PLANAR: TraceShape = TraceShape::PLANAR;

    /// A contact force that is on half the time, and a master that renders it `lag` ticks late
    /// (negative: ahead), scaled by `gain`.
    fn rows(n: u64, lag: i64, gain: f64) -> Vec<TraceRow> {
        let f_e = |k: i64| (20.0 * (k as f64 * 0.01).sin()).max(0.0);
        (0..n as i64)
            .map(|k| TraceRow {
                tick: k as u64,
                x_m: padded(&[0.1 * (k as f64 * 0.01).sin(), 0.0]),
                x_s: padded(&[0.05 * (k as f64 * 0.01).sin(), 0.0]),
                f_e: padded(&[f_e(k), 0.0]),
                f_m: padded(&[-gain * f_e(k - lag), 0.0]),
                ..TraceRow::default()
            })
            .collect()
    }

    fn feel(rows: &[TraceRow], back: u64, fwd: u64) -> Feel {
        let mut acc = FeelAccumulator::new(PLANAR, back, fwd);
        rows.iter().for_each(|r| acc.push(r));
        acc.finish()
    }

    /// The definition summed over the whole trace, shift by shift: what the running sums must equal.
    fn by_definition(rows: &[TraceRow], back: i64, fwd: i64) -> (f64, i64) {
        let n = rows.len() as i64;
        let mut best: Option<(f64, i64)> = None;
        for s in -back..=fwd {
            let (mut num, mut den) = (0.0, 0.0);
            for k in 0..n {
                let j = k + s;
                if !(0..n).contains(&j) || rows[j as usize].f_e[0].abs() <= CONTACT_ON {
                    continue;
                }
                let f_e = rows[j as usize].f_e[0];
                let e = -rows[k as usize].f_m[0] - f_e;
                num += e * e;
                den += f_e * f_e;
            }
            let error = (num / den).sqrt();
            if best.is_none_or(|(b, _)| error < b) {
                best = Some((error, s));
            }
        }
        best.unwrap()
    }

    #[test]
    fn a_perfect_rendering_is_zero_at_its_shift() {
        // Rendered 30 ticks late: found at s = −30 when the window reaches it.
        let late = rows(3000, 30, 1.0);
        let f = feel(&late, 40, 40);
        assert_eq!(f.felt_force_error[0], Some(0.0));
        assert_eq!(f.felt_force_shift_ticks[0], Some(-30));
        // Rendered 30 ticks ahead: s = +30.
        let ahead = feel(&rows(3000, -30, 1.0), 40, 40);
        assert_eq!(ahead.felt_force_shift_ticks[0], Some(30));
        assert_eq!(ahead.felt_force_error[0], Some(0.0));
        // A window that does not reach the lag shows it as error.
        let short = feel(&late, 10, 0);
        assert!(short.felt_force_error[0].unwrap() > 0.05, "{short:?}");
        assert_eq!(short.felt_force_shift_ticks[0], Some(-10));
    }

    #[test]
    fn the_running_sums_equal_the_definition() {
        for (lag, gain, back, fwd) in [(7, 0.6, 12, 3), (-5, 1.3, 0, 9), (0, 0.0, 4, 4)] {
            let r = rows(2500, lag, gain);
            let f = feel(&r, back, fwd);
            let (error, shift) = by_definition(&r, back as i64, fwd as i64);
            assert_eq!(f.felt_force_error[0], Some(error), "lag {lag}");
            assert_eq!(f.felt_force_shift_ticks[0], Some(shift), "lag {lag}");
        }
        // No rendering at all is an error of 1: the operator feels none of the contact.
        assert_eq!(
            feel(&rows(2500, 0, 0.0), 0, 0).felt_force_error[0],
            Some(1.0)
        );
    }

    #[test]
    fn follow_ratio_and_the_axes_without_contact_or_motion() {
        let f = feel(&rows(2000, 0, 1.0), 0, 0);
        let ratio = f.follow_ratio[0].unwrap();
        assert!((ratio - 0.5).abs() < 1e-12, "{ratio}");
        // x2: neither robot moved, no contact on it.
        assert_eq!(f.follow_ratio[1], None);
        assert_eq!(f.felt_force_error[1], None);
        assert_eq!(f.felt_force_shift_ticks[1], None);
        assert_eq!(feel(&[], 3, 3), FeelAccumulator::new(PLANAR, 3, 3).finish());
    }

    #[test]
    fn a_skipped_row_leaves_its_pairs_out() {
        let all = rows(2000, 5, 1.0);
        let kept: Vec<TraceRow> = all.iter().filter(|r| r.tick != 700).copied().collect();
        let f = feel(&kept, 10, 0);
        assert_eq!(f.felt_force_error[0], Some(0.0));
        assert_eq!(f.felt_force_shift_ticks[0], Some(-5));
    }
}
