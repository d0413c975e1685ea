//! PDO layer: communication (0x14xx/0x18xx) and mapping (0x16xx/0x1Axx)
//! parameters configured by SDO, and moving PDO data in and out of an
//! [`ObjectDictionary`] on the drive side.
//!
//! Remapping follows CiA 301 §7.5.2.35-36: disable the PDO (COB-ID bit 31 =
//! 1), write 0 to mapping sub 0, write entries 1..=n, write n to sub 0
//! (entries are validated here), enable the PDO again. The master side does
//! not need an object dictionary: it packs RPDOs and unpacks TPDOs with
//! [`PdoMapping::pack`]/[`PdoMapping::unpack`].
//!
//! Transmission types follow CiA 301 §7.2.2.2: an RPDO of type 0..=240
//! (synchronous) is *latched* when it arrives and its data are written to
//! the dictionary at the next SYNC ([`PdoObjects::apply_latched`]); a later
//! RPDO before that SYNC replaces the latched one. An RPDO of type 254/255
//! (event-driven) is written when it arrives. TPDOs with transmission type
//! 1..=240 are sent every n-th SYNC by [`PdoObjects::on_sync`].

use crate::bus::{BusError, CanBus};
use crate::frame::CanFrame;
use crate::sdo::ObjectDictionary;
use crate::stats::IgnoredFrames;
use crate::wire::cob_id::{CobId, NodeId, PdoNumber};
use crate::wire::sdo::{AbortCode, Value};

pub use crate::wire::pdo::{MAX_ENTRIES, MappingEntry, PdoMapping};

/// COB-ID bit 31: PDO not valid (disabled).
pub const COB_ID_INVALID: u32 = 1 << 31;
/// COB-ID bit 30: no RTR allowed.
pub const COB_ID_NO_RTR: u32 = 1 << 30;
/// COB-ID bit 29: 29-bit identifier (not supported).
pub const COB_ID_EXTENDED: u32 = 1 << 29;

/// PDO communication parameter (sub 1 COB-ID, sub 2 transmission type).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoComm {
    /// COB-ID entry: bit 31 disables, bits 10..0 are the CAN id.
    pub cob_id: u32,
    /// 0 acyclic synchronous, 1..=240 every n-th SYNC, 254/255 event-driven.
    pub transmission_type: u8,
}

impl PdoComm {
    /// True unless bit 31 is set.
    pub const fn enabled(&self) -> bool {
        self.cob_id & COB_ID_INVALID == 0
    }

    /// The 11-bit CAN id.
    pub const fn can_id(&self) -> u16 {
        (self.cob_id & 0x7FF) as u16
    }

    /// True for the synchronous transmission types 0..=240: an RPDO of such
    /// a type takes effect at the next SYNC, a TPDO is sent on SYNCs.
    pub const fn is_synchronous(&self) -> bool {
        self.transmission_type <= 240
    }
}

/// Communication and mapping parameters of one PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoParams {
    comm: PdoComm,
    raw: [u32; MAX_ENTRIES],
    mapping: PdoMapping,
    sync_count: u8,
    latched: Option<[u32; MAX_ENTRIES]>,
}

/// Highest sub-index of a communication parameter record this subset has.
const COMM_SUBS: u8 = 2;

impl PdoParams {
    /// A PDO on `cob_id` (bit 31 set = disabled) with `mapping`.
    pub fn new(cob_id: u32, transmission_type: u8, mapping: PdoMapping) -> PdoParams {
        let mut raw = [0; MAX_ENTRIES];
        for (r, e) in raw.iter_mut().zip(mapping.entries()) {
            *r = e.0;
        }
        PdoParams {
            comm: PdoComm {
                cob_id,
                transmission_type,
            },
            raw,
            mapping,
            sync_count: 0,
            latched: None,
        }
    }

    /// Communication parameters.
    pub const fn comm(&self) -> &PdoComm {
        &self.comm
    }

    /// The active (validated) mapping.
    pub const fn mapping(&self) -> &PdoMapping {
        &self.mapping
    }

    /// True when the PDO is valid (COB-ID bit 31 clear) and maps at least
    /// one object: CiA 301 treats 0 mapped objects as a deactivated
    /// mapping, so such a PDO is neither sent nor received.
    pub fn is_active(&self) -> bool {
        self.comm.enabled() && !self.mapping.is_empty()
    }

    /// True while a synchronous RPDO waits for the next SYNC.
    pub const fn has_latched(&self) -> bool {
        self.latched.is_some()
    }

    /// SDO read of the communication record (0x14xx / 0x18xx).
    pub fn read_comm(&self, sub: u8) -> Result<Value, AbortCode> {
        match sub {
            0 => Ok(Value::u8(COMM_SUBS)),
            1 => Ok(Value::u32(self.comm.cob_id)),
            2 => Ok(Value::u8(self.comm.transmission_type)),
            _ => Err(AbortCode::NO_SUB),
        }
    }

    /// SDO write of the communication record. The CAN id can change only
    /// while the PDO is disabled (`INVALID_VALUE` otherwise); 29-bit ids and
    /// transmission types 241..=253 are `INVALID_VALUE`.
    pub fn write_comm(&mut self, sub: u8, value: Value) -> Result<(), AbortCode> {
        match sub {
            0 => Err(AbortCode::READ_ONLY),
            1 => {
                let v = value.as_u32()?;
                let new = PdoComm {
                    cob_id: v,
                    ..self.comm
                };
                if v & COB_ID_EXTENDED != 0 || v & 0x1FFF_F800 != 0 {
                    return Err(AbortCode::INVALID_VALUE);
                }
                if self.comm.enabled() && new.enabled() && new.can_id() != self.comm.can_id() {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.comm = new;
                self.latched = None;
                Ok(())
            }
            2 => {
                let t = value.as_u8()?;
                if (241..=253).contains(&t) {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.comm.transmission_type = t;
                self.sync_count = 0;
                self.latched = None;
                Ok(())
            }
            _ => Err(AbortCode::NO_SUB),
        }
    }

    /// SDO read of the mapping record (0x16xx / 0x1Axx).
    pub fn read_mapping(&self, sub: u8) -> Result<Value, AbortCode> {
        match sub {
            0 => Ok(Value::u8(self.mapping.len() as u8)),
            s => self
                .raw
                .get(usize::from(s) - 1)
                .map(|r| Value::u32(*r))
                .ok_or(AbortCode::NO_SUB),
        }
    }

    /// SDO write of the mapping record. Allowed only while the PDO is
    /// disabled; entries 1..=8 only while sub 0 is 0 (both
    /// `UNSUPPORTED_ACCESS` otherwise). Writing n > 0 to sub 0 validates
    /// entries 1..=n: sizes and total length (`NOT_MAPPABLE`,
    /// `PDO_TOO_LONG`), then `check` per entry (object exists, may be mapped,
    /// size matches; see [`check_mappable`]).
    pub fn write_mapping(
        &mut self,
        sub: u8,
        value: Value,
        mut check: impl FnMut(MappingEntry) -> Result<(), AbortCode>,
    ) -> Result<(), AbortCode> {
        if self.comm.enabled() {
            return Err(AbortCode::UNSUPPORTED_ACCESS);
        }
        if sub == 0 {
            let n = usize::from(value.as_u8()?);
            let mut entries = [MappingEntry(0); MAX_ENTRIES];
            let raw = self.raw.get(..n).ok_or(AbortCode::PDO_TOO_LONG)?;
            for (e, r) in entries.iter_mut().zip(raw) {
                *e = MappingEntry(*r);
            }
            let entries = entries.get(..n).unwrap_or(&[]);
            let mapping = PdoMapping::new(entries)?;
            for e in entries {
                check(*e)?;
            }
            self.mapping = mapping;
            return Ok(());
        }
        if !self.mapping.is_empty() {
            return Err(AbortCode::UNSUPPORTED_ACCESS);
        }
        let slot = self.raw.get_mut(usize::from(sub) - 1).ok_or(AbortCode::NO_SUB)?;
        *slot = value.as_u32()?;
        Ok(())
    }
}

/// Check that `entry` names an object of `od` whose size is the entry's
/// length: reads the object; a missing object or sub-index gives its abort
/// code, any other read failure or a size mismatch gives `NOT_MAPPABLE`.
pub fn check_mappable(od: &mut impl ObjectDictionary, entry: MappingEntry) -> Result<(), AbortCode> {
    match od.read(entry.index(), entry.sub()) {
        Ok(v) if Some(v.len()) == entry.byte_len() => Ok(()),
        Ok(_) => Err(AbortCode::NOT_MAPPABLE),
        Err(code) if code == AbortCode::NO_OBJECT || code == AbortCode::NO_SUB => Err(code),
        Err(_) => Err(AbortCode::NOT_MAPPABLE),
    }
}

/// The four RPDOs and four TPDOs of a drive, with their SDO access.
#[derive(Debug, Clone)]
pub struct PdoObjects {
    /// RPDO1..4 (master → drive).
    pub rpdo: [PdoParams; 4],
    /// TPDO1..4 (drive → master).
    pub tpdo: [PdoParams; 4],
    ignored: IgnoredFrames,
    od_errors: u32,
}

/// Outcome of [`PdoObjects::receive`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// Not an enabled RPDO of this node.
    NotMine,
    /// Event-driven RPDO `n` was written to the dictionary.
    Applied(PdoNumber),
    /// Synchronous RPDO `n` was latched; its data are written at the next
    /// SYNC ([`PdoObjects::apply_latched`]).
    Latched(PdoNumber),
    /// RPDO `n` had the wrong length (counted, ignored).
    Ignored(PdoNumber),
}

impl PdoObjects {
    /// Predefined connection set for `node`: RPDOn on node plus
    /// 0x200/0x300/0x400/0x500, TPDOn on node plus 0x180/0x280/0x380/0x480,
    /// all valid, all of transmission type 1 (synchronous: RPDO data take
    /// effect at the next SYNC, TPDOs go out on every SYNC), with empty
    /// mappings, so inactive until the master maps something.
    pub fn new(node: NodeId) -> PdoObjects {
        let make = |i: usize, tx: bool| {
            let n = PdoNumber::from_index(i).unwrap_or(PdoNumber::P1);
            let id = if tx {
                CobId::Tpdo(n, node)
            } else {
                CobId::Rpdo(n, node)
            };
            PdoParams::new(u32::from(id.raw()), 1, PdoMapping::EMPTY)
        };
        PdoObjects {
            rpdo: core::array::from_fn(|i| make(i, false)),
            tpdo: core::array::from_fn(|i| make(i, true)),
            ignored: IgnoredFrames::default(),
            od_errors: 0,
        }
    }

    /// RPDO frames ignored (wrong length).
    pub const fn ignored(&self) -> &IgnoredFrames {
        &self.ignored
    }

    /// Mapped values the dictionary refused to take from an RPDO or to give
    /// for a TPDO.
    pub const fn od_errors(&self) -> u32 {
        self.od_errors
    }

    fn params(&self, index: u16) -> Option<(&PdoParams, bool)> {
        let i = usize::from(index & 0x1FF);
        match index & 0xFE00 {
            0x1400 => self.rpdo.get(i).map(|p| (p, true)),
            0x1600 => self.rpdo.get(i).map(|p| (p, false)),
            0x1800 => self.tpdo.get(i).map(|p| (p, true)),
            0x1A00 => self.tpdo.get(i).map(|p| (p, false)),
            _ => None,
        }
    }

    /// True for the indices this object set answers (0x1400..=0x1403,
    /// 0x1600..=0x1603, 0x1800..=0x1803, 0x1A00..=0x1A03).
    pub fn handles(&self, index: u16) -> bool {
        self.params(index).is_some()
    }

    /// SDO read; `None` if `index` is not a PDO parameter.
    pub fn read(&self, index: u16, sub: u8) -> Option<Result<Value, AbortCode>> {
        let (p, comm) = self.params(index)?;
        Some(if comm {
            p.read_comm(sub)
        } else {
            p.read_mapping(sub)
        })
    }

    /// SDO write; `None` if `index` is not a PDO parameter. `check`
    /// validates mapping entries (see [`check_mappable`]).
    pub fn write(
        &mut self,
        index: u16,
        sub: u8,
        value: Value,
        check: impl FnMut(MappingEntry) -> Result<(), AbortCode>,
    ) -> Option<Result<(), AbortCode>> {
        let i = usize::from(index & 0x1FF);
        let (p, comm) = match index & 0xFE00 {
            0x1400 => (self.rpdo.get_mut(i)?, true),
            0x1600 => (self.rpdo.get_mut(i)?, false),
            0x1800 => (self.tpdo.get_mut(i)?, true),
            0x1A00 => (self.tpdo.get_mut(i)?, false),
            _ => return None,
        };
        Some(if comm {
            p.write_comm(sub, value)
        } else {
            p.write_mapping(sub, value, check)
        })
    }

    /// Offer a received frame: an enabled RPDO with this id and the mapped
    /// length is unpacked; a synchronous one (type 0..=240) is latched until
    /// [`apply_latched`](Self::apply_latched), an event-driven one is written
    /// to `od` at once, entry by entry.
    ///
    /// # Real-time
    /// No allocation, no panic; at most 8 `od.write` calls.
    pub fn receive(&mut self, frame: &CanFrame, od: &mut impl ObjectDictionary) -> Received {
        let Some(i) = self
            .rpdo
            .iter()
            .position(|p| p.is_active() && p.comm.can_id() == frame.id())
        else {
            return Received::NotMine;
        };
        let n = PdoNumber::from_index(i).unwrap_or(PdoNumber::P1);
        let Some(p) = self.rpdo.get_mut(i) else {
            return Received::NotMine;
        };
        let mut values = [0u32; MAX_ENTRIES];
        if let Err(e) = p.mapping.unpack(frame.data(), &mut values) {
            self.ignored.count(e);
            return Received::Ignored(n);
        }
        if p.comm.is_synchronous() {
            p.latched = Some(values);
            return Received::Latched(n);
        }
        let mapping = p.mapping;
        self.write_values(&mapping, &values, od);
        Received::Applied(n)
    }

    fn write_values(
        &mut self,
        mapping: &PdoMapping,
        values: &[u32; MAX_ENTRIES],
        od: &mut impl ObjectDictionary,
    ) {
        for (e, v) in mapping.entries().iter().zip(values) {
            let len = e.byte_len().unwrap_or(4);
            if od.write(e.index(), e.sub(), Value::from_raw(*v, len)).is_err() {
                self.od_errors = self.od_errors.wrapping_add(1);
            }
        }
    }

    /// A SYNC was received: write the data of every latched synchronous
    /// RPDO to `od` (RPDO1 first) and clear the latches. Returns how many
    /// RPDOs were applied.
    ///
    /// # Real-time
    /// No allocation, no panic; at most 32 `od.write` calls.
    pub fn apply_latched(&mut self, od: &mut impl ObjectDictionary) -> usize {
        let mut applied = 0;
        for i in 0..self.rpdo.len() {
            let Some(p) = self.rpdo.get_mut(i) else {
                continue;
            };
            let Some(values) = p.latched.take() else {
                continue;
            };
            let mapping = p.mapping;
            self.write_values(&mapping, &values, od);
            applied += 1;
        }
        applied
    }

    /// Build TPDO `n` from the current values in `od` (`None` if disabled
    /// or nothing is mapped).
    pub fn tpdo_frame(
        &self,
        n: PdoNumber,
        od: &mut impl ObjectDictionary,
    ) -> Option<Result<CanFrame, AbortCode>> {
        let p = self.tpdo.get(n.index())?;
        if !p.is_active() {
            return None;
        }
        let mut values = [0u32; MAX_ENTRIES];
        for (v, e) in values.iter_mut().zip(p.mapping.entries()) {
            match od.read(e.index(), e.sub()) {
                Ok(x) => *v = x.raw(),
                Err(code) => return Some(Err(code)),
            }
        }
        Some(
            p.mapping
                .to_frame(p.comm.can_id(), &values)
                .map_err(|_| AbortCode::GENERAL),
        )
    }

    /// A SYNC was received: send every enabled TPDO whose transmission type
    /// n (1..=240) divides the SYNCs counted since it was configured. Returns
    /// how many were sent; stops at the first bus error.
    ///
    /// # Real-time
    /// No allocation, no panic; at most 4 `try_send` and 32 `od.read`.
    pub fn on_sync<B: CanBus + ?Sized>(
        &mut self,
        od: &mut impl ObjectDictionary,
        bus: &mut B,
    ) -> Result<usize, BusError> {
        let mut sent = 0;
        for i in 0..self.tpdo.len() {
            let due = match self.tpdo.get_mut(i) {
                Some(p) if p.is_active() && (1..=240).contains(&p.comm.transmission_type) => {
                    p.sync_count = p.sync_count.saturating_add(1);
                    if p.sync_count >= p.comm.transmission_type {
                        p.sync_count = 0;
                        true
                    } else {
                        false
                    }
                }
                _ => false,
            };
            if !due {
                continue;
            }
            let Some(n) = PdoNumber::from_index(i) else {
                continue;
            };
            match self.tpdo_frame(n, od) {
                Some(Ok(frame)) => {
                    bus.try_send(&frame)?;
                    sent += 1;
                }
                Some(Err(_)) => self.od_errors = self.od_errors.wrapping_add(1),
                None => {}
            }
        }
        Ok(sent)
    }
}
