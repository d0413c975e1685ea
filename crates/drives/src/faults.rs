//! Fault injection: the faults a run schedules ([`Fault`], parsed from the
//! command line) and [`FaultyBus`], a [`CanBus`] wrapper that drops or
//! delays the frames the simulator sends and silences heartbeats.
//!
//! Frame faults are decided per frame by a hash of (seed, COB-ID, how many
//! frames of that COB-ID came before), not by one random stream, so the
//! frames a run drops do not depend on how heartbeats (wall-clock timed)
//! interleave with PDOs (SYNC timed). Delays count SYNCs, not time: a frame
//! delayed by n goes out just before the TPDOs of the n-th SYNC after it,
//! so orderings in a test do not depend on the guest's speed.

use rtarm_canopen::CanFrame;
use rtarm_canopen::bus::{BusError, CanBus};
use rtarm_canopen::time::Instant;
use rtarm_canopen::wire::cob_id::CobId;
use std::collections::VecDeque;
use std::fmt;

/// EMCY code of an injected drive fault when none is given: 0x2310,
/// continuous over-current (CiA 402).
pub const DEFAULT_FAULT_CODE: u16 = 0x2310;
/// EMCY code the drive reports when it detects an encoder glitch: 0x7305,
/// incremental sensor 1 fault (CiA 402).
pub const ENCODER_FAULT_CODE: u16 = 0x7305;
/// EMCY code of the torque-limit warning: 0x8311, excess torque (CiA 402).
pub const TORQUE_LIMIT_CODE: u16 = 0x8311;

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Simulated time (s) at which it happens: at SYNC k, time k · period.
    pub at: f64,
    /// The node it hits; `None`: every node.
    pub node: Option<u8>,
    /// What happens.
    pub kind: FaultKind,
}

/// What an injected fault does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// The drive faults: EMCY `code`, CiA 402 fault reaction, then fault.
    Drive {
        /// EMCY / 0x603F error code.
        code: u16,
    },
    /// The node stops sending heartbeats (everything else goes on).
    HeartbeatStop,
    /// One position sample is off by `counts`; the drive notices: EMCY
    /// 0x7305 and fault.
    EncoderGlitch {
        /// Error added to 0x6064 in that SYNC's TPDO.
        counts: i32,
    },
    /// The axis torque limit drops to `nm` (joint side): commands above it
    /// are clipped, with statusword bit 11 and EMCY 0x8311 while clipping.
    TorqueLimit {
        /// New limit, N·m.
        nm: f64,
    },
    /// The bus reports bus-off: an error frame (CAN_ERR_BUSOFF) on the
    /// interface, as a CAN controller sends it; the bus, not a node.
    BusOff,
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FaultKind::Drive { code } => write!(f, "drive fault {code:#06x}"),
            FaultKind::HeartbeatStop => f.write_str("heartbeat stops"),
            FaultKind::EncoderGlitch { counts } => write!(f, "encoder glitch of {counts} counts"),
            FaultKind::TorqueLimit { nm } => write!(f, "torque limit down to {nm} N·m"),
            FaultKind::BusOff => f.write_str("bus-off error frame"),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} at {:.3} s", self.kind, self.at)?;
        if self.kind == FaultKind::BusOff {
            return Ok(());
        }
        f.write_str(" on ")?;
        match self.node {
            Some(n) => write!(f, "node {n}"),
            None => f.write_str("every node"),
        }
    }
}

fn parse_number(s: &str) -> Result<i64, String> {
    let s = s.trim();
    let (neg, digits) = match s.strip_prefix('-') {
        Some(d) => (true, d),
        None => (false, s),
    };
    let v = match digits.strip_prefix("0x").or_else(|| digits.strip_prefix("0X")) {
        Some(hex) => i64::from_str_radix(hex, 16),
        None => digits.parse(),
    }
    .map_err(|_| format!("{s:?} is not an integer"))?;
    Ok(if neg { -v } else { v })
}

fn parse_time(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(t) if t.is_finite() && t >= 0.0 => Ok(t),
        _ => Err(format!("{s:?} is not a time in seconds (≥ 0)")),
    }
}

/// Split `BODY[@NODE]`.
fn split_node(s: &str) -> Result<(&str, Option<u8>), String> {
    match s.rsplit_once('@') {
        Some((body, node)) => {
            let n = parse_number(node)?;
            match u8::try_from(n) {
                Ok(n) if (1..=127).contains(&n) => Ok((body, Some(n))),
                _ => Err(format!("node {n} is not in 1..=127")),
            }
        }
        None => Ok((s, None)),
    }
}

impl Fault {
    /// `T[:CODE][@NODE]` (drive fault, default code 0x2310).
    pub fn parse_drive(s: &str) -> Result<Fault, String> {
        let (body, node) = split_node(s)?;
        let (t, code) = match body.split_once(':') {
            Some((t, c)) => {
                let c = parse_number(c)?;
                let code = u16::try_from(c).map_err(|_| format!("error code {c} is not a u16"))?;
                if code == 0 {
                    return Err("error code 0 means \"no error\"".into());
                }
                (t, code)
            }
            None => (body, DEFAULT_FAULT_CODE),
        };
        Ok(Fault {
            at: parse_time(t)?,
            node,
            kind: FaultKind::Drive { code },
        })
    }

    /// `T[@NODE]`.
    pub fn parse_heartbeat_stop(s: &str) -> Result<Fault, String> {
        let (body, node) = split_node(s)?;
        Ok(Fault {
            at: parse_time(body)?,
            node,
            kind: FaultKind::HeartbeatStop,
        })
    }

    /// `T` (the whole bus).
    pub fn parse_bus_off(s: &str) -> Result<Fault, String> {
        Ok(Fault {
            at: parse_time(s)?,
            node: None,
            kind: FaultKind::BusOff,
        })
    }

    /// `T:COUNTS[@NODE]`.
    pub fn parse_encoder_glitch(s: &str) -> Result<Fault, String> {
        let (body, node) = split_node(s)?;
        let (t, c) = body.split_once(':').ok_or("expected T:COUNTS")?;
        let c = parse_number(c)?;
        let counts = i32::try_from(c).map_err(|_| format!("{c} counts do not fit in i32"))?;
        Ok(Fault {
            at: parse_time(t)?,
            node,
            kind: FaultKind::EncoderGlitch { counts },
        })
    }

    /// `T:NM[@NODE]`.
    pub fn parse_torque_limit(s: &str) -> Result<Fault, String> {
        let (body, node) = split_node(s)?;
        let (t, nm) = body.split_once(':').ok_or("expected T:NM")?;
        let nm = match nm.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => v,
            _ => return Err(format!("{nm:?} is not a torque in N·m (≥ 0)")),
        };
        Ok(Fault {
            at: parse_time(t)?,
            node,
            kind: FaultKind::TorqueLimit { nm },
        })
    }
}

/// Which of the simulator's frames the drop/delay faults apply to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameClasses {
    /// TPDOs.
    pub tpdo: bool,
    /// SDO responses.
    pub sdo: bool,
    /// EMCY.
    pub emcy: bool,
    /// Heartbeats and boot-up messages.
    pub heartbeat: bool,
}

impl FrameClasses {
    /// Every frame.
    pub const ALL: FrameClasses = FrameClasses {
        tpdo: true,
        sdo: true,
        emcy: true,
        heartbeat: true,
    };

    /// `all` or a comma list of `tpdo`, `sdo`, `emcy`, `heartbeat`.
    pub fn parse(s: &str) -> Result<FrameClasses, String> {
        let mut c = FrameClasses {
            tpdo: false,
            sdo: false,
            emcy: false,
            heartbeat: false,
        };
        for word in s.split(',').map(str::trim) {
            match word {
                "all" => c = FrameClasses::ALL,
                "tpdo" => c.tpdo = true,
                "sdo" => c.sdo = true,
                "emcy" => c.emcy = true,
                "heartbeat" => c.heartbeat = true,
                other => {
                    return Err(format!(
                        "unknown frame class {other:?}; expected all, tpdo, sdo, emcy or heartbeat"
                    ));
                }
            }
        }
        Ok(c)
    }

    fn contains(&self, id: u16) -> bool {
        match CobId::classify(id) {
            CobId::Tpdo(..) => self.tpdo,
            CobId::SdoTx(_) => self.sdo,
            CobId::Emcy(_) => self.emcy,
            CobId::Heartbeat(_) => self.heartbeat,
            // Remapped TPDOs may use any id.
            _ => self.tpdo,
        }
    }
}

impl fmt::Display for FrameClasses {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if *self == FrameClasses::ALL {
            return f.write_str("all frames");
        }
        let names = [
            (self.tpdo, "tpdo"),
            (self.sdo, "sdo"),
            (self.emcy, "emcy"),
            (self.heartbeat, "heartbeat"),
        ];
        let list: Vec<&str> = names.iter().filter(|(on, _)| *on).map(|(_, n)| *n).collect();
        write!(f, "{} frames", list.join("+"))
    }
}

/// Drop and delay settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameFaults {
    /// Fraction of frames dropped, 0..=1.
    pub drop: f64,
    /// Fraction of frames delayed, 0..=1 (drop + delay ≤ 1).
    pub delay: f64,
    /// SYNCs a delayed frame is held.
    pub delay_syncs: u32,
    /// Frames these apply to.
    pub classes: FrameClasses,
    /// Seed of the per-frame decisions.
    pub seed: u64,
}

impl FrameFaults {
    /// No frame faults.
    pub const NONE: FrameFaults = FrameFaults {
        drop: 0.0,
        delay: 0.0,
        delay_syncs: 1,
        classes: FrameClasses::ALL,
        seed: 1,
    };
}

/// What a [`FaultyBus`] did with the frames offered to it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    /// Frames handed to the transport (including delayed ones, when released).
    pub sent: u64,
    /// Frames dropped by the drop fault.
    pub dropped: u64,
    /// Frames delayed (counted when held).
    pub delayed: u64,
    /// Heartbeats not sent because the node's heartbeat was stopped.
    pub silenced: u64,
    /// Transport errors (the frame was lost).
    pub errors: u64,
}

/// The sum over several buses.
impl core::ops::AddAssign for FrameStats {
    fn add_assign(&mut self, other: FrameStats) {
        self.sent += other.sent;
        self.dropped += other.dropped;
        self.delayed += other.delayed;
        self.silenced += other.silenced;
        self.errors += other.errors;
    }
}

/// splitmix64 finaliser.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in [0, 1) for the `n`-th frame with identifier `id`.
fn decision(seed: u64, id: u16, n: u64) -> f64 {
    let h = mix(seed ^ mix((u64::from(id) << 48) ^ n));
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// A [`CanBus`] that applies frame faults to what is sent through it.
#[derive(Debug)]
pub struct FaultyBus<B> {
    inner: B,
    faults: FrameFaults,
    per_id: Vec<u64>,
    held: VecDeque<(u64, CanFrame)>,
    syncs: u64,
    silenced: [bool; 128],
    stats: FrameStats,
}

impl<B: CanBus> FaultyBus<B> {
    /// Wrap `inner`.
    pub fn new(inner: B, faults: FrameFaults) -> FaultyBus<B> {
        FaultyBus {
            inner,
            faults,
            per_id: vec![0; 0x800],
            held: VecDeque::new(),
            syncs: 0,
            silenced: [false; 128],
            stats: FrameStats::default(),
        }
    }

    /// The wrapped transport (an in-memory bus in tests: inject what the
    /// master sent, take what the drives sent).
    pub fn inner(&mut self) -> &mut B {
        &mut self.inner
    }

    /// The transport, to wait on.
    pub fn inner_ref(&self) -> &B {
        &self.inner
    }

    /// Counters so far.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// Stop node `node`'s heartbeats (0x700 + node) from now on.
    pub fn silence_heartbeat(&mut self, node: u8) {
        if let Some(s) = self.silenced.get_mut(usize::from(node)) {
            *s = true;
        }
    }

    /// A SYNC arrived: send the delayed frames that are due now (oldest
    /// first). Call before the SYNC's own TPDOs are sent.
    pub fn on_sync(&mut self) {
        self.syncs += 1;
        while let Some(&(due, frame)) = self.held.front() {
            if due > self.syncs {
                break;
            }
            self.held.pop_front();
            self.forward(&frame);
        }
    }

    fn forward(&mut self, frame: &CanFrame) {
        match self.inner.try_send(frame) {
            Ok(()) => self.stats.sent += 1,
            Err(_) => self.stats.errors += 1,
        }
    }
}

impl<B: CanBus> CanBus for FaultyBus<B> {
    fn try_send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let id = frame.id();
        if let CobId::Heartbeat(n) = CobId::classify(id)
            && self.silenced.get(usize::from(n.raw())).copied().unwrap_or(false)
        {
            self.stats.silenced += 1;
            return Ok(());
        }
        let f = self.faults;
        if (f.drop > 0.0 || f.delay > 0.0) && f.classes.contains(id) {
            let n = self.per_id.get_mut(usize::from(id)).map_or(0, |c| {
                *c += 1;
                *c
            });
            let r = decision(f.seed, id, n);
            if r < f.drop {
                self.stats.dropped += 1;
                return Ok(());
            }
            if r < f.drop + f.delay {
                self.stats.delayed += 1;
                self.held
                    .push_back((self.syncs + u64::from(f.delay_syncs), *frame));
                return Ok(());
            }
        }
        match self.inner.try_send(frame) {
            Ok(()) => {
                self.stats.sent += 1;
                Ok(())
            }
            Err(e) => {
                self.stats.errors += 1;
                Err(e)
            }
        }
    }

    fn try_recv(&mut self) -> Result<Option<(CanFrame, Instant)>, BusError> {
        self.inner.try_recv()
    }

    fn stamp_now(&self) -> Option<Instant> {
        self.inner.stamp_now()
    }
}

#[cfg(test)]
mod test {
    use super::*;
    use rtarm_canopen::bus::{MemoryBus, Slot};

    #[test]
    fn parses_fault_specs() {
        assert_eq!(
            Fault::parse_drive("2.5:0x3210@2"),
            Ok(Fault {
                at: 2.5,
                node: Some(2),
                kind: FaultKind::Drive { code: 0x3210 }
            })
        );
        assert_eq!(
            Fault::parse_drive("1").map(|f| f.kind),
            Ok(FaultKind::Drive { code: 0x2310 })
        );
        assert!(Fault::parse_drive("1:0").is_err());
        assert!(Fault::parse_drive("-1").is_err());
        assert!(Fault::parse_heartbeat_stop("3@200").is_err());
        assert_eq!(
            Fault::parse_encoder_glitch("0.1:-500@1").map(|f| f.kind),
            Ok(FaultKind::EncoderGlitch { counts: -500 })
        );
        assert!(Fault::parse_encoder_glitch("0.1").is_err());
        assert_eq!(
            Fault::parse_torque_limit("0.2:4.5").map(|f| (f.node, f.kind)),
            Ok((None, FaultKind::TorqueLimit { nm: 4.5 }))
        );
        assert_eq!(
            FrameClasses::parse("tpdo,emcy"),
            Ok(FrameClasses {
                tpdo: true,
                sdo: false,
                emcy: true,
                heartbeat: false
            })
        );
        assert!(FrameClasses::parse("pdo").is_err());
    }

    #[test]
    fn drops_a_fraction_delays_by_syncs_and_silences_heartbeats() {
        let (mut tx, mut rx) = (vec![Slot::default(); 4096], vec![Slot::default(); 1]);
        let mut bus = FaultyBus::new(
            MemoryBus::new(&mut tx, &mut rx),
            FrameFaults {
                drop: 0.2,
                delay: 0.1,
                delay_syncs: 2,
                classes: FrameClasses::parse("tpdo").unwrap(),
                seed: 7,
            },
        );
        let tpdo = |k: u32| CanFrame::new(0x181, &k.to_le_bytes()).unwrap();
        let sdo = CanFrame::new(0x581, &[0x60, 0, 0, 0, 0, 0, 0, 0]).unwrap();
        let mut order = Vec::new();
        for k in 0..1000u32 {
            bus.on_sync();
            bus.try_send(&tpdo(k)).unwrap();
            bus.try_send(&sdo).unwrap();
            while let Some((f, _)) = bus.inner().take_sent() {
                if f.id() == 0x181 {
                    order.push((k, u32::from_le_bytes(f.data().try_into().unwrap())));
                }
            }
        }
        let s = bus.stats();
        let still_held = bus.held.len() as u64;
        assert!(still_held <= 2, "only the last two SYNCs' delayed frames wait");
        assert_eq!(s.dropped + still_held + order.len() as u64, 1000);
        assert!(
            (150..250).contains(&s.dropped),
            "about 20 % dropped: {}",
            s.dropped
        );
        assert!(
            (60..140).contains(&s.delayed),
            "about 10 % delayed: {}",
            s.delayed
        );
        // SDO responses are not in the classes: all 1000 sent.
        assert_eq!(s.sent, order.len() as u64 + 1000);
        // A delayed TPDO of SYNC k goes out at SYNC k+2, before that SYNC's own.
        let late: Vec<_> = order.iter().filter(|(at, k)| at != k).collect();
        assert!(late.iter().all(|(at, k)| *at == k + 2), "{late:?}");
        assert_eq!(
            late.len() as u64,
            s.delayed - still_held,
            "the others were released"
        );
        for w in order.windows(2) {
            if w[0].0 == w[1].0 {
                assert!(w[0].1 < w[1].1, "released frame first: {w:?}");
            }
        }
        // Deterministic: a second run with the same seed drops the same frames.
        let (mut tx2, mut rx2) = (vec![Slot::default(); 4096], vec![Slot::default(); 1]);
        let mut again = FaultyBus::new(MemoryBus::new(&mut tx2, &mut rx2), bus.faults);
        for k in 0..1000u32 {
            again.on_sync();
            again.try_send(&tpdo(k)).unwrap();
            again.try_send(&sdo).unwrap();
            while again.inner().take_sent().is_some() {}
        }
        assert_eq!(again.stats(), s);

        bus.silence_heartbeat(1);
        bus.try_send(&CanFrame::new(0x701, &[0x05]).unwrap()).unwrap();
        bus.try_send(&CanFrame::new(0x702, &[0x05]).unwrap()).unwrap();
        assert_eq!(bus.stats().silenced, 1);
        let mut ids = Vec::new();
        while let Some((f, _)) = bus.inner().take_sent() {
            ids.push(f.id());
        }
        assert_eq!(ids, [0x702]);
    }
}
