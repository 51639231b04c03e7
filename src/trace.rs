//! The trace of a run: one row a tick (RUNTIME.md §6), written as CSV with floats that
//! round-trip exactly, so two drivers' traces can be compared byte for byte.

use std::io::{self, Write};

/// The tick-`k` values: states before integrating, forces held during the tick, `θ̂(k)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    /// `k`.
    pub tick: u64,
    /// `t_k = k T`, s.
    pub t: f64,
    /// Master tip position, m.
    pub x_m: [f64; 2],
    /// Slave tip position, m.
    pub x_s: [f64; 2],
    /// Master tip velocity, m/s.
    pub v_m: [f64; 2],
    /// Slave tip velocity, m/s.
    pub v_s: [f64; 2],
    /// Operator force, N.
    pub f_h: [f64; 2],
    /// Environment force, N.
    pub f_e: [f64; 2],
    /// Master command, N.
    pub f_m: [f64; 2],
    /// Slave command, N.
    pub f_s: [f64; 2],
    /// Master estimates.
    pub theta_m: [f64; 3],
    /// Slave estimates.
    pub theta_s: [f64; 3],
}

/// The CSV header, exactly as RUNTIME.md §6 lists the columns.
pub const HEADER: &str = "tick,t,x_m_1,x_m_2,x_s_1,x_s_2,v_m_1,v_m_2,v_s_1,v_s_2,f_h_1,f_h_2,\
f_e_1,f_e_2,f_m_1,f_m_2,f_s_1,f_s_2,theta_m_1,theta_m_2,theta_m_3,theta_s_1,theta_s_2,theta_s_3";

impl TraceRow {
    /// Every float column after `tick`, in header order.
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        std::iter::once(self.t)
            .chain(self.x_m)
            .chain(self.x_s)
            .chain(self.v_m)
            .chain(self.v_s)
            .chain(self.f_h)
            .chain(self.f_e)
            .chain(self.f_m)
            .chain(self.f_s)
            .chain(self.theta_m)
            .chain(self.theta_s)
    }

    /// Writes the row; Rust's `Display` for `f64` is the shortest text that parses back to the
    /// same bits.
    pub fn write_csv(&self, w: &mut impl Write) -> io::Result<()> {
        write!(w, "{}", self.tick)?;
        for v in self.values() {
            write!(w, ",{v}")?;
        }
        writeln!(w)
    }
}

/// Writes a whole trace to `w`.
pub fn write_csv(rows: &[TraceRow], w: &mut impl Write) -> io::Result<()> {
    writeln!(w, "{HEADER}")?;
    rows.iter().try_for_each(|r| r.write_csv(w))
}

/// Parses a trace written by `write_csv` (for tests and tools).
pub fn read_csv(text: &str) -> Result<Vec<TraceRow>, String> {
    let mut lines = text.lines();
    if lines.next() != Some(HEADER) {
        return Err("not a teleop trace: header differs".into());
    }
    lines
        .enumerate()
        .map(|(i, line)| {
            let mut fields = line.split(',');
            let tick = fields
                .next()
                .and_then(|f| f.parse().ok())
                .ok_or_else(|| format!("row {}: bad tick", i + 1))?;
            let v: Vec<f64> = fields
                .map(|f| f.parse::<f64>().map_err(|e| format!("row {}: {e}", i + 1)))
                .collect::<Result<_, _>>()?;
            if v.len() != 23 {
                return Err(format!("row {}: expected 24 columns", i + 1));
            }
            Ok(TraceRow {
                tick,
                t: v[0],
                x_m: [v[1], v[2]],
                x_s: [v[3], v[4]],
                v_m: [v[5], v[6]],
                v_s: [v[7], v[8]],
                f_h: [v[9], v[10]],
                f_e: [v[11], v[12]],
                f_m: [v[13], v[14]],
                f_s: [v[15], v[16]],
                theta_m: [v[17], v[18], v[19]],
                theta_s: [v[20], v[21], v[22]],
            })
        })
        .collect()
}
