//! Telemetry: one record per control cycle, handed by the RT thread to a
//! writer thread through a wait-free ring (the RT side never waits: a full
//! ring drops the record and counts it), written as CSV (PlotJuggler and
//! any spreadsheet open it).

use std::io::{self, Write};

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

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn a_row_has_a_column_for_every_header_field() {
        let r = Record::<2> {
            cycle: 7,
            t: 0.007,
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
        };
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
}
