//! The trace of a run: one row a tick (docs/runtime.md §6), written as CSV with floats that
//! round-trip exactly, so two drivers' traces can be compared byte for byte.

use std::cell::Cell;
use std::fmt::Write as _;
use std::io::{self, Write};
use std::rc::Rc;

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

/// The CSV header, exactly as docs/runtime.md §6 lists the columns.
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
}

/// Writes trace rows as they come, the header first. `w` is only ever handed whole rows, so a
/// reader, or a process killed in the middle of a run, never sees half of one.
pub struct TraceWriter<W: Write> {
    /// Flushed after every row, so that what it hands `WholeRows` always ends a row.
    csv: csv::Writer<WholeRows<W>>,
    /// Set by `flush`: hand everything over now, not only once enough is kept.
    now: Rc<Cell<bool>>,
    /// One field's text, reused.
    field: String,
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
    /// A writer into `w` (which it buffers), having written the header.
    pub fn new(w: W) -> io::Result<Self> {
        let now = Rc::new(Cell::new(false));
        let mut csv = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(WholeRows {
                out: w,
                pending: Vec::with_capacity(2 * PENDING_BYTES),
                now: now.clone(),
            });
        csv.write_record(HEADER.split(','))?;
        csv.flush()?;
        Ok(TraceWriter {
            csv,
            now,
            field: String::new(),
        })
    }

    /// Writes one row. The fields are Rust's `Display` text, the shortest that parses back to the
    /// same bits (`0`, `-0`, `0.0000001`); csv's serde path prints through `ryu` (`0.0`, `1e-7`),
    /// which round-trips too but would change every trace's bytes.
    pub fn write(&mut self, row: &TraceRow) -> io::Result<()> {
        self.put(row.tick)?;
        for v in row.values() {
            self.put(v)?;
        }
        // An empty record ends the one the fields began.
        self.csv.write_record(None::<&[u8]>)?;
        self.csv.flush()
    }

    fn put(&mut self, v: impl std::fmt::Display) -> io::Result<()> {
        self.field.clear();
        write!(self.field, "{v}").expect("writing to a String");
        Ok(self.csv.write_field(&self.field)?)
    }

    /// Hands every row written so far to the underlying writer and flushes it.
    pub fn flush(&mut self) -> io::Result<()> {
        self.now.set(true);
        self.csv.flush()
    }
}

/// Writes a whole trace to `w`.
pub fn write_csv(rows: &[TraceRow], w: &mut impl Write) -> io::Result<()> {
    let mut trace = TraceWriter::new(w)?;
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
}

impl<R: io::Read> TraceReader<R> {
    /// A reader of `r`, having checked its header.
    pub fn new(r: R) -> Result<Self, String> {
        let mut csv = csv::Reader::from_reader(r);
        let header = csv.headers().map_err(|e| e.to_string())?;
        if !header.iter().eq(HEADER.split(',')) {
            return Err("not a teleop trace: header differs".into());
        }
        Ok(TraceReader {
            csv,
            record: csv::StringRecord::new(),
            rows: 0,
        })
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
        let mut v = [0.0; 23];
        for (slot, field) in v.iter_mut().zip(fields) {
            match field.parse::<f64>() {
                Ok(x) => *slot = x,
                Err(e) => return Some(Err(format!("row {row}: {e}"))),
            }
        }
        Some(Ok(TraceRow {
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
            x_m: [-0.0, 1e-7],
            x_s: [0.1 + 0.2, f64::MIN_POSITIVE],
            theta_s: [1e300, -2.5, 3.0],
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
        let bits = |r: &TraceRow| r.values().map(f64::to_bits).collect::<Vec<_>>();
        assert_eq!((back.len(), back[0].tick), (1, 7));
        assert_eq!(bits(&back[0]), bits(&row));
        let short = format!("{HEADER}\n1,2,3\n");
        assert!(read_csv(&short).unwrap_err().starts_with("row 1:"));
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
            x_m: [0.1 + 0.2, -1e-300],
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
