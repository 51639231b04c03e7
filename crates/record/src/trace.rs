//! The trace of a run: one row a tick (docs/runtime.md §6), written as CSV with floats that
//! round-trip exactly, so two drivers' traces can be compared byte for byte.

use std::cell::Cell;
use std::io::{self, Write};
use std::rc::Rc;

/// The most task coordinates a row holds: a task vector's six.
pub const TASK: usize = 6;
/// The most estimates a row holds: a 7-joint chain's mass per body (the planar arm has three θ).
pub const ESTIMATES: usize = 7;

/// The tick-`k` values: states before integrating, forces held during the tick, `θ̂(k)`. Vectors
/// hold task coordinates (translation, then rotation), of which a trace writes its shape's first
/// `task`; the rest are zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    /// `k`.
    pub tick: u64,
    /// `t_k = k T`, s.
    pub t: f64,
    /// Master tip position, m (rad).
    pub x_m: [f64; TASK],
    /// Slave tip position, m (rad).
    pub x_s: [f64; TASK],
    /// Master tip velocity, m/s (rad/s).
    pub v_m: [f64; TASK],
    /// Slave tip velocity, m/s (rad/s).
    pub v_s: [f64; TASK],
    /// Operator force, N (N·m).
    pub f_h: [f64; TASK],
    /// Environment force, N (N·m).
    pub f_e: [f64; TASK],
    /// Master command, N (N·m).
    pub f_m: [f64; TASK],
    /// Slave command, N (N·m).
    pub f_s: [f64; TASK],
    /// Master estimates: the planar arm's `θ̂` (three), or a chain's `m̂_i` per body, kg.
    pub theta_m: [f64; ESTIMATES],
    /// Slave estimates, as `theta_m`.
    pub theta_s: [f64; ESTIMATES],
}

/// Which columns a trace has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TraceShape {
    /// Task coordinates in each vector's columns: 2 for the planar arm, 3 or 6 for a URDF arm's
    /// task.
    pub task: usize,
    /// 0 for the planar arm's three `θ̂` columns (`theta_m_1..3`); a chain's joints otherwise,
    /// one mass estimate each (`mass_m_1..n`).
    pub joints: usize,
}

impl TraceShape {
    /// The planar arm's: docs/runtime.md §6's columns.
    pub const PLANAR: TraceShape = TraceShape { task: 2, joints: 0 };

    /// The columns of a run of `scenario`: the planar arm's, or its URDF arms' task and joints.
    pub fn of(scenario: &teleop_scenario::Scenario) -> TraceShape {
        match (&scenario.task, &scenario.master.chain) {
            (Some(task), Some(chain)) => TraceShape {
                task: teleop_model::task::TaskKind::from(task.kind).dim(),
                joints: chain.dof(),
            },
            _ => TraceShape::PLANAR,
        }
    }

    /// The estimate columns of a row.
    pub fn estimates(&self) -> usize {
        if self.joints == 0 { 3 } else { self.joints }
    }

    /// The CSV header.
    pub fn header(&self) -> String {
        let mut columns = vec!["tick".to_string(), "t".to_string()];
        for name in ["x_m", "x_s", "v_m", "v_s", "f_h", "f_e", "f_m", "f_s"] {
            columns.extend((1..=self.task).map(|i| format!("{name}_{i}")));
        }
        let estimate = if self.joints == 0 { "theta" } else { "mass" };
        for side in ["m", "s"] {
            columns.extend((1..=self.estimates()).map(|i| format!("{estimate}_{side}_{i}")));
        }
        columns.join(",")
    }

    /// The shape a header was written for, if it is a trace's.
    pub fn of_header(header: &csv::StringRecord) -> Option<TraceShape> {
        let task = header.iter().filter(|c| c.starts_with("x_m_")).count();
        let joints = header.iter().filter(|c| c.starts_with("mass_m_")).count();
        let shape = TraceShape { task, joints };
        let fits = (1..=TASK).contains(&task) && joints <= ESTIMATES;
        (fits && header.iter().eq(shape.header().split(','))).then_some(shape)
    }
}

/// The planar arm's CSV header, exactly as docs/runtime.md §6 lists the columns.
pub const HEADER: &str = "tick,t,x_m_1,x_m_2,x_s_1,x_s_2,v_m_1,v_m_2,v_s_1,v_s_2,f_h_1,f_h_2,\
f_e_1,f_e_2,f_m_1,f_m_2,f_s_1,f_s_2,theta_m_1,theta_m_2,theta_m_3,theta_s_1,theta_s_2,theta_s_3";

impl TraceRow {
    /// Every float column after `tick`, in the header order of `shape`.
    pub fn values(&self, shape: TraceShape) -> impl Iterator<Item = f64> + '_ {
        let task = shape.task;
        let vectors = [
            &self.x_m, &self.x_s, &self.v_m, &self.v_s, &self.f_h, &self.f_e, &self.f_m, &self.f_s,
        ];
        let e = shape.estimates();
        std::iter::once(self.t)
            .chain(
                vectors
                    .into_iter()
                    .flat_map(move |v| v[..task].iter().copied()),
            )
            .chain(self.theta_m[..e].iter().copied())
            .chain(self.theta_s[..e].iter().copied())
    }
}

/// `values` padded with zeros into a row's vector.
pub fn padded<const N: usize>(values: &[f64]) -> [f64; N] {
    let mut out = [0.0; N];
    out[..values.len()].copy_from_slice(values);
    out
}

/// A robot's estimates as a trace row holds them: the planar arm's `θ̂`, or a chain's mass
/// estimate per body. Both drivers (the reference and the recorder) take them from here.
pub fn estimates(t: &teleop_model::signals::Telemetry) -> [f64; ESTIMATES] {
    match t.arm.joints as usize {
        0 => padded(t.theta.as_slice()),
        n => padded(&t.arm.masses.as_slice()[..n]),
    }
}

/// Writes trace rows as they come, the header first. `w` is only ever handed whole rows, so a
/// reader, or a process killed in the middle of a run, never sees half of one.
pub struct TraceWriter<W: Write> {
    /// Flushed after every row, so that what it hands `WholeRows` always ends a row.
    csv: csv::Writer<WholeRows<W>>,
    /// Set by `flush`: hand everything over now, not only once enough is kept.
    now: Rc<Cell<bool>>,
    /// One field's text, reused.
    field: Vec<u8>,
    /// Which columns it writes.
    shape: TraceShape,
}

/// Bytes of whole rows kept before they are handed to the writer (a few hundred rows).
const PENDING_BYTES: usize = 64 * 1024;

/// The sink under the csv writer: it receives whole rows (the csv writer is flushed after each,
/// and a row is far shorter than its buffer) and hands them on a batch at a time.
struct WholeRows<W: Write> {
    out: W,
    pending: Vec<u8>,
    now: Rc<Cell<bool>>,
}

impl<W: Write> Write for WholeRows<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.pending.extend_from_slice(buf);
        Ok(buf.len())
    }

    /// Called after every row: hands the kept rows on in one write once there are enough (or
    /// when `TraceWriter::flush` asks), and only then flushes `out`.
    fn flush(&mut self) -> io::Result<()> {
        let now = self.now.replace(false);
        if now || self.pending.len() >= PENDING_BYTES {
            self.out.write_all(&self.pending)?;
            self.pending.clear();
        }
        if now {
            self.out.flush()?;
        }
        Ok(())
    }
}

impl<W: Write> TraceWriter<W> {
    /// A writer of the planar arm's columns into `w` (which it buffers), having written the
    /// header.
    pub fn new(w: W) -> io::Result<Self> {
        TraceWriter::with_shape(w, TraceShape::PLANAR)
    }

    /// A writer of `shape`'s columns into `w`, having written the header.
    pub fn with_shape(w: W, shape: TraceShape) -> io::Result<Self> {
        let now = Rc::new(Cell::new(false));
        let mut csv = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(WholeRows {
                out: w,
                pending: Vec::with_capacity(2 * PENDING_BYTES),
                now: now.clone(),
            });
        csv.write_record(shape.header().split(','))?;
        csv.flush()?;
        Ok(TraceWriter {
            csv,
            now,
            field: Vec::new(),
            shape,
        })
    }

    /// Writes one row. The fields are Rust's `Display` text, the shortest that parses back to the
    /// same bits (`0`, `-0`, `0.0000001`); csv's serde path prints through `ryu` (`0.0`, `1e-7`),
    /// which round-trips too but would change every trace's bytes.
    pub fn write(&mut self, row: &TraceRow) -> io::Result<()> {
        self.field.clear();
        write!(self.field, "{}", row.tick)?;
        self.csv.write_field(&self.field)?;
        for v in row.values(self.shape) {
            self.field.clear();
            crate::decimal::push(&mut self.field, v);
            self.csv.write_field(&self.field)?;
        }
        // An empty record ends the one the fields began.
        self.csv.write_record(None::<&[u8]>)?;
        self.csv.flush()
    }

    /// Hands every row written so far to the underlying writer and flushes it.
    pub fn flush(&mut self) -> io::Result<()> {
        self.now.set(true);
        self.csv.flush()
    }
}

/// Writes a whole trace of the planar arm's columns to `w`.
pub fn write_csv(rows: &[TraceRow], w: &mut impl Write) -> io::Result<()> {
    write_csv_shaped(rows, TraceShape::PLANAR, w)
}

/// Writes a whole trace of `shape`'s columns to `w`.
pub fn write_csv_shaped(
    rows: &[TraceRow],
    shape: TraceShape,
    w: &mut impl Write,
) -> io::Result<()> {
    let mut trace = TraceWriter::with_shape(w, shape)?;
    rows.iter().try_for_each(|r| trace.write(r))?;
    trace.flush()
}

/// Reads a trace written by `TraceWriter` a row at a time: a trace of hours is never held.
pub struct TraceReader<R: io::Read> {
    csv: csv::Reader<R>,
    /// One record, reused.
    record: csv::StringRecord,
    /// Rows read so far (for the messages).
    rows: u64,
    /// Its columns, from its header.
    shape: TraceShape,
}

impl<R: io::Read> TraceReader<R> {
    /// A reader of `r`, having checked its header.
    pub fn new(r: R) -> Result<Self, String> {
        let mut csv = csv::Reader::from_reader(r);
        let header = csv.headers().map_err(|e| e.to_string())?;
        let shape = TraceShape::of_header(header)
            .ok_or_else(|| "not a teleop trace: header differs".to_string())?;
        Ok(TraceReader {
            csv,
            record: csv::StringRecord::new(),
            rows: 0,
            shape,
        })
    }

    /// Which columns the trace has.
    pub fn shape(&self) -> TraceShape {
        self.shape
    }

    /// The next row, `None` at the end.
    pub fn next_row(&mut self) -> Option<Result<TraceRow, String>> {
        self.rows += 1;
        let row = self.rows;
        // csv rejects a row whose length differs from the header's.
        match self.csv.read_record(&mut self.record) {
            Ok(false) => return None,
            Ok(true) => {}
            Err(e) => return Some(Err(format!("row {row}: {e}"))),
        }
        let mut fields = self.record.iter();
        let Some(Ok(tick)) = fields.next().map(str::parse) else {
            return Some(Err(format!("row {row}: bad tick")));
        };
        let mut v = [0.0; 1 + 8 * TASK + 2 * ESTIMATES];
        for (slot, field) in v.iter_mut().zip(fields) {
            match field.parse::<f64>() {
                Ok(x) => *slot = x,
                Err(e) => return Some(Err(format!("row {row}: {e}"))),
            }
        }
        let (m, e) = (self.shape.task, self.shape.estimates());
        let vector = |i: usize| padded::<TASK>(&v[1 + i * m..1 + (i + 1) * m]);
        let estimates =
            |i: usize| padded::<ESTIMATES>(&v[1 + 8 * m + i * e..1 + 8 * m + (i + 1) * e]);
        Some(Ok(TraceRow {
            tick,
            t: v[0],
            x_m: vector(0),
            x_s: vector(1),
            v_m: vector(2),
            v_s: vector(3),
            f_h: vector(4),
            f_e: vector(5),
            f_m: vector(6),
            f_s: vector(7),
            theta_m: estimates(0),
            theta_s: estimates(1),
        }))
    }
}

/// Parses a trace written by `write_csv` (for tests and tools).
pub fn read_csv(text: &str) -> Result<Vec<TraceRow>, String> {
    let mut reader = TraceReader::new(text.as_bytes())?;
    std::iter::from_fn(|| reader.next_row()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_print_as_display_and_read_back_to_the_same_bits() {
        let row = TraceRow {
            tick: 7,
            t: 0.007,
            x_m: padded(&[-0.0, 1e-7]),
            x_s: padded(&[0.1 + 0.2, f64::MIN_POSITIVE]),
            theta_s: padded(&[1e300, -2.5, 3.0]),
            ..TraceRow::default()
        };
        let mut bytes = Vec::new();
        write_csv(&[row], &mut bytes).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        let line = text.lines().nth(1).unwrap();
        assert!(
            line.starts_with("7,0.007,-0,0.0000001,0.30000000000000004,"),
            "{line}"
        );
        assert!(
            text.starts_with(HEADER) && text.ends_with(",-2.5,3\n"),
            "{text}"
        );
        let back = read_csv(&text).unwrap();
        let bits = |r: &TraceRow| {
            r.values(TraceShape::PLANAR)
                .map(f64::to_bits)
                .collect::<Vec<_>>()
        };
        assert_eq!((back.len(), back[0].tick), (1, 7));
        assert_eq!(bits(&back[0]), bits(&row));
        let short = format!("{HEADER}\n1,2,3\n");
        assert!(read_csv(&short).unwrap_err().starts_with("row 1:"));
    }

    #[test]
    fn a_chain_trace_has_its_task_and_mass_columns_and_reads_back() {
        assert_eq!(TraceShape::PLANAR.header(), HEADER);
        let shape = TraceShape { task: 3, joints: 7 };
        let header = shape.header();
        assert!(
            header.starts_with("tick,t,x_m_1,x_m_2,x_m_3,x_s_1,"),
            "{header}"
        );
        assert!(header.ends_with(",mass_s_6,mass_s_7"), "{header}");
        let row = TraceRow {
            tick: 3,
            t: 0.003,
            x_m: padded(&[0.1, 0.2, 0.3]),
            f_e: padded(&[-4.0, 0.0, 1e-9]),
            theta_s: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0],
            ..TraceRow::default()
        };
        let mut bytes = Vec::new();
        write_csv_shaped(&[row], shape, &mut bytes).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        let mut reader = TraceReader::new(text.as_bytes()).unwrap();
        assert_eq!(reader.shape(), shape);
        assert_eq!(reader.next_row().unwrap().unwrap(), row);
        // A header of some other shape is no trace.
        assert!(read_csv("tick,t,x_m_1\n").is_err());
    }

    /// A sink that keeps each write apart, to see what the trace writer hands over.
    #[derive(Default)]
    struct Writes(Vec<Vec<u8>>);

    impl Write for Writes {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            self.0.push(buf.to_vec());
            Ok(buf.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_file_is_handed_whole_rows_only() {
        let mut trace = TraceWriter::new(Writes::default()).unwrap();
        let row = |tick| TraceRow {
            tick,
            t: tick as f64 * 1e-3,
            x_m: padded(&[0.1 + 0.2, -1e-300]),
            ..TraceRow::default()
        };
        // Enough rows for several hand-overs, then a flush mid-batch.
        let n = 3 * PENDING_BYTES / HEADER.len() + 7;
        for k in 0..n as u64 {
            trace.write(&row(k)).unwrap();
        }
        trace.flush().unwrap();
        let writes = &trace.csv.get_ref().out.0;
        assert!(writes.len() > 2, "{} writes", writes.len());
        assert!(writes.iter().all(|w| w.ends_with(b"\n")));
        let text = String::from_utf8(writes.concat()).unwrap();
        let back = read_csv(&text).unwrap();
        assert_eq!(back.len(), n);
        assert_eq!(back[n - 1], row(n as u64 - 1));
    }
}
