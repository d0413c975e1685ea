//! Telemetry: one record per control cycle, handed by the RT thread to a
//! writer thread through a wait-free ring (the RT side never waits: a full
//! ring drops the record and counts it), written as CSV (PlotJuggler and
//! any spreadsheet open it) or MCAP (Foxglove opens it), by the file's
//! name ([`Format::of`]).

use std::io::{self, Write};
use std::path::Path;

use rtarm_core::linalg::JointVector;

/// One cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record<const N: usize> {
    /// Cycle number.
    pub cycle: u64,
    /// Control time since the first cycle (s).
    pub t: f64,
    /// 0 enabling, 1 running, 2 stopping, 3 stopped.
    pub mode: u8,
    /// 0 idle, 1 approach, 2 dwell, 3 repetition, 4 return.
    pub phase: u8,
    /// Measured q, q̇.
    pub q: JointVector<N>,
    /// Measured q̇.
    pub qd: JointVector<N>,
    /// Reference q_d.
    pub q_desired: JointVector<N>,
    /// Torque sent (N·m or N).
    pub torque: JointVector<N>,
    /// How late this cycle's wake-up came (µs, wall clock).
    pub latency_us: u32,
    /// From the cycle's start to its RPDOs sent (µs, wall clock).
    pub cycle_us: u32,
    /// The law clipped the torque.
    pub saturated: bool,
    /// Every TPDO arrived before the deadline.
    pub complete: bool,
}

/// The CSV header for N joints.
pub fn csv_header(n: usize) -> String {
    let mut h = String::from("cycle,t,mode,phase");
    for what in ["q", "qd", "q_desired", "error", "torque"] {
        for j in 1..=n {
            h += &format!(",{what}{j}");
        }
    }
    h += ",latency_us,cycle_us,saturated,complete\n";
    h
}

/// Writes `r` as one CSV row.
pub fn write_csv<const N: usize, W: Write>(out: &mut W, r: &Record<N>) -> io::Result<()> {
    write!(out, "{},{:.6},{},{}", r.cycle, r.t, r.mode, r.phase)?;
    let error = r.q_desired - r.q;
    for v in [&r.q, &r.qd, &r.q_desired, &error, &r.torque] {
        for x in v.iter() {
            write!(out, ",{x:.9e}")?;
        }
    }
    writeln!(
        out,
        ",{},{},{},{}",
        r.latency_us,
        r.cycle_us,
        u8::from(r.saturated),
        u8::from(r.complete)
    )
}

/// How a telemetry file is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// One row per cycle under [`csv_header`].
    Csv,
    /// MCAP: one JSON message per cycle on the topic `/rtarmd/cycle`, its
    /// JSON schema ([`JSON_SCHEMA`]) in the file.
    Mcap,
}

impl Format {
    /// `.mcap` is MCAP, any other name CSV.
    pub fn of(path: &Path) -> Format {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("mcap") => Format::Mcap,
            _ => Format::Csv,
        }
    }
}

/// The MCAP topic of the cycle records.
pub const TOPIC: &str = "/rtarmd/cycle";

/// The JSON schema of an MCAP cycle message (arrays: one value per joint).
pub const JSON_SCHEMA: &str = r#"{"title":"rtarmd.Cycle","type":"object","properties":{"cycle":{"type":"integer"},"t":{"type":"number","description":"control time, s"},"mode":{"type":"integer","description":"0 enabling, 1 running, 2 stopping, 3 stopped"},"phase":{"type":"integer","description":"0 idle, 1 approach, 2 dwell, 3 repetition, 4 return"},"q":{"type":"array","items":{"type":"number"}},"qd":{"type":"array","items":{"type":"number"}},"q_desired":{"type":"array","items":{"type":"number"}},"error":{"type":"array","items":{"type":"number"}},"torque":{"type":"array","items":{"type":"number"}},"latency_us":{"type":"integer"},"cycle_us":{"type":"integer"},"saturated":{"type":"boolean"},"complete":{"type":"boolean"}}}"#;

/// MCAP's magic, at both ends of the file.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// MCAP record opcodes (MCAP specification, "Records").
mod opcode {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const DATA_END: u8 = 0x0F;
}

/// A telemetry file being written, in its [`Format`].
#[derive(Debug)]
pub struct Writer<W: Write> {
    out: W,
    format: Format,
    sequence: u32,
    /// A message's bytes, reused.
    message: Vec<u8>,
}

impl<W: Write> Writer<W> {
    /// Starts the file: the CSV header for `joints` joints, or MCAP's magic,
    /// header, schema and channel.
    pub fn start(mut out: W, format: Format, joints: usize) -> io::Result<Writer<W>> {
        match format {
            Format::Csv => out.write_all(csv_header(joints).as_bytes())?,
            Format::Mcap => {
                out.write_all(MCAP_MAGIC)?;
                let mut r = Vec::new();
                put_str(&mut r, ""); // profile
                put_str(&mut r, concat!("rtarmd ", env!("CARGO_PKG_VERSION")));
                record(&mut out, opcode::HEADER, &r)?;
                r.clear();
                r.extend_from_slice(&1u16.to_le_bytes()); // schema id
                put_str(&mut r, "rtarmd.Cycle");
                put_str(&mut r, "jsonschema");
                put_bytes(&mut r, JSON_SCHEMA.as_bytes());
                record(&mut out, opcode::SCHEMA, &r)?;
                r.clear();
                r.extend_from_slice(&1u16.to_le_bytes()); // channel id
                r.extend_from_slice(&1u16.to_le_bytes()); // its schema
                put_str(&mut r, TOPIC);
                put_str(&mut r, "json");
                r.extend_from_slice(&0u32.to_le_bytes()); // no metadata
                record(&mut out, opcode::CHANNEL, &r)?;
            }
        }
        Ok(Writer {
            out,
            format,
            sequence: 0,
            message: Vec::new(),
        })
    }

    /// One cycle.
    pub fn record<const N: usize>(&mut self, r: &Record<N>) -> io::Result<()> {
        match self.format {
            Format::Csv => write_csv(&mut self.out, r),
            Format::Mcap => {
                let m = &mut self.message;
                m.clear();
                let ns = (r.t * 1e9) as u64;
                m.extend_from_slice(&1u16.to_le_bytes());
                m.extend_from_slice(&self.sequence.to_le_bytes());
                m.extend_from_slice(&ns.to_le_bytes()); // log time
                m.extend_from_slice(&ns.to_le_bytes()); // publish time
                write_json(m, r)?;
                self.sequence = self.sequence.wrapping_add(1);
                record(&mut self.out, opcode::MESSAGE, &self.message)
            }
        }
    }

    /// Flushes what is written so far.
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    /// Ends the file (MCAP: data end, a footer without a summary, the
    /// magic) and hands the output back.
    pub fn finish(mut self) -> io::Result<W> {
        if self.format == Format::Mcap {
            record(&mut self.out, opcode::DATA_END, &0u32.to_le_bytes())?; // no CRC
            record(&mut self.out, opcode::FOOTER, &[0; 20])?; // no summary, no CRC
            self.out.write_all(MCAP_MAGIC)?;
        }
        self.out.flush()?;
        Ok(self.out)
    }
}

/// An MCAP record: opcode, content length (u64), content.
fn record<W: Write>(out: &mut W, op: u8, content: &[u8]) -> io::Result<()> {
    out.write_all(&[op])?;
    out.write_all(&(content.len() as u64).to_le_bytes())?;
    out.write_all(content)
}

/// An MCAP string: u32 length, UTF-8.
fn put_str(r: &mut Vec<u8>, s: &str) {
    put_bytes(r, s.as_bytes());
}

/// MCAP bytes: u32 length, the bytes.
fn put_bytes(r: &mut Vec<u8>, b: &[u8]) {
    r.extend_from_slice(&(b.len() as u32).to_le_bytes());
    r.extend_from_slice(b);
}

/// `r` as a JSON object of [`JSON_SCHEMA`] (non-finite numbers as null).
fn write_json<const N: usize>(out: &mut Vec<u8>, r: &Record<N>) -> io::Result<()> {
    let error = r.q_desired - r.q;
    write!(
        out,
        "{{\"cycle\":{},\"t\":{},\"mode\":{},\"phase\":{}",
        r.cycle, r.t, r.mode, r.phase
    )?;
    for (name, v) in [
        ("q", &r.q),
        ("qd", &r.qd),
        ("q_desired", &r.q_desired),
        ("error", &error),
        ("torque", &r.torque),
    ] {
        write!(out, ",\"{name}\":[")?;
        for (j, x) in v.iter().enumerate() {
            let sep = if j == 0 { "" } else { "," };
            if x.is_finite() {
                write!(out, "{sep}{x:e}")?;
            } else {
                write!(out, "{sep}null")?;
            }
        }
        out.push(b']');
    }
    write!(
        out,
        ",\"latency_us\":{},\"cycle_us\":{},\"saturated\":{},\"complete\":{}}}",
        r.latency_us, r.cycle_us, r.saturated, r.complete
    )
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn a_row_has_a_column_for_every_header_field() {
        let r = record(7);
        let mut out = Vec::new();
        write_csv(&mut out, &r).unwrap();
        let row = String::from_utf8(out).unwrap();
        let header = csv_header(2);
        let fields: Vec<&str> = row.trim().split(',').collect();
        assert_eq!(fields.len(), header.trim().split(',').count());
        assert_eq!(fields[0], "7");
        // error1 = q_desired1 − q1.
        let at = header.trim().split(',').position(|h| h == "error1").unwrap();
        assert!((fields[at].parse::<f64>().unwrap() - 0.05).abs() < 1e-12);
        assert_eq!(&fields[fields.len() - 4..], ["12", "80", "0", "1"]);
    }

    fn record(cycle: u64) -> Record<2> {
        Record::<2> {
            cycle,
            t: cycle as f64 * 1e-3,
            mode: 1,
            phase: 3,
            q: JointVector::<2>::new(0.1, -0.2),
            qd: JointVector::<2>::new(1.0, 2.0),
            q_desired: JointVector::<2>::new(0.15, -0.2),
            torque: JointVector::<2>::new(3.0, -4.0),
            latency_us: 12,
            cycle_us: 80,
            saturated: false,
            complete: true,
        }
    }

    #[test]
    fn the_format_follows_the_name() {
        assert_eq!(Format::of(Path::new("/tmp/run.mcap")), Format::Mcap);
        assert_eq!(Format::of(Path::new("run.MCAP")), Format::Mcap);
        assert_eq!(Format::of(Path::new("run.csv")), Format::Csv);
        assert_eq!(Format::of(Path::new("run")), Format::Csv);
    }

    #[test]
    fn an_mcap_file_has_its_records_in_order_and_each_cycle_as_json() {
        let mut w = Writer::start(Vec::new(), Format::Mcap, 2).unwrap();
        for k in 0..3 {
            w.record(&record(k)).unwrap();
        }
        let bytes = w.finish().unwrap();
        assert_eq!(&bytes[..8], MCAP_MAGIC);
        assert_eq!(&bytes[bytes.len() - 8..], MCAP_MAGIC);
        // Walk the records: opcode, u64 length, content.
        let (mut at, mut ops, mut messages) = (8, Vec::new(), Vec::new());
        while at < bytes.len() - 8 {
            let op = bytes[at];
            let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
            let content = &bytes[at + 9..at + 9 + len];
            if op == opcode::MESSAGE {
                let channel = u16::from_le_bytes(content[..2].try_into().unwrap());
                let sequence = u32::from_le_bytes(content[2..6].try_into().unwrap());
                let log_time = u64::from_le_bytes(content[6..14].try_into().unwrap());
                let json: serde_json::Value = serde_json::from_slice(&content[22..]).unwrap();
                messages.push((channel, sequence, log_time, json));
            }
            if op == opcode::CHANNEL {
                let topic_len = u32::from_le_bytes(content[4..8].try_into().unwrap()) as usize;
                assert_eq!(&content[8..8 + topic_len], TOPIC.as_bytes());
            }
            ops.push(op);
            at += 9 + len;
        }
        assert_eq!(at, bytes.len() - 8, "the records end where the magic starts");
        use opcode::*;
        assert_eq!(
            ops,
            [
                HEADER, SCHEMA, CHANNEL, MESSAGE, MESSAGE, MESSAGE, DATA_END, FOOTER
            ]
        );
        for (k, (channel, sequence, log_time, json)) in messages.iter().enumerate() {
            assert_eq!((*channel, *sequence), (1, k as u32));
            assert_eq!(*log_time, k as u64 * 1_000_000, "control time in ns");
            assert_eq!(json["cycle"], k as u64);
            assert_eq!(json["q"].as_array().unwrap().len(), 2);
            assert!((json["error"][0].as_f64().unwrap() - 0.05).abs() < 1e-12);
            assert_eq!(json["complete"], true);
        }
        // The schema is JSON, and names every field a message has.
        let schema: serde_json::Value = serde_json::from_str(JSON_SCHEMA).unwrap();
        for key in messages[0].3.as_object().unwrap().keys() {
            assert!(schema["properties"].get(key).is_some(), "{key} not in the schema");
        }
    }
}
