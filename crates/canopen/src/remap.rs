//! PDO remapping by SDO, the master side (CiA 301 §7.5.2.35–36): the SDO
//! writes, in order, that give a drive's PDO a new mapping, and the one
//! write that turns a PDO off.
//!
//! Order per PDO: disable (COB-ID bit 31), mapping count 0, each entry,
//! the count, the transmission type, enable. A caller walks
//! [`PdoRemap::write`] from 0 to [`PdoRemap::len`] with its SDO client;
//! the table takes no time and holds no state, so a state machine on `now`
//! (the daemon's bring-up) and a blocking test master use the same one.
//!
//! ```
//! use rtarm_canopen::pdo::MappingEntry;
//! use rtarm_canopen::remap::{Direction, PdoRemap};
//! use rtarm_canopen::sdo::{Mux, Value};
//! use rtarm_canopen::wire::cob_id::{NodeId, PdoNumber};
//!
//! let entries = [MappingEntry::new(0x6040, 0, 16), MappingEntry::new(0x6071, 0, 16)];
//! let node = NodeId::new(5).unwrap();
//! let remap = PdoRemap::new(Direction::Receive, PdoNumber::P1, node, &entries);
//! assert_eq!(remap.len(), 7);
//! assert_eq!(remap.write(0), Some((Mux::new(0x1400, 1), Value::u32(0x8000_0205))));
//! assert_eq!(remap.write(2), Some((Mux::new(0x1600, 1), Value::u32(0x6040_0010))));
//! assert_eq!(remap.write(6), Some((Mux::new(0x1400, 1), Value::u32(0x205))));
//! ```

use crate::pdo::{COB_ID_INVALID, MappingEntry};
use crate::sdo::{Mux, Value};
use crate::wire::cob_id::{CobId, NodeId, PdoNumber};

/// Which way a PDO goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// An RPDO: the master writes, the drive receives (0x1400/0x1600).
    Receive,
    /// A TPDO: the drive transmits (0x1800/0x1A00).
    Transmit,
}

/// Transmission type 1: an RPDO acts at the next SYNC, a TPDO goes out on
/// every SYNC (CiA 301 §7.2.2.2).
pub const EVERY_SYNC: u8 = 1;

/// The COB-ID of PDO `number` of `node` in the predefined connection set.
pub fn cob_id(direction: Direction, number: PdoNumber, node: NodeId) -> u32 {
    let id = match direction {
        Direction::Receive => CobId::Rpdo(number, node),
        Direction::Transmit => CobId::Tpdo(number, node),
    };
    u32::from(id.raw())
}

/// The communication parameter index of a PDO (0x1400 + n, 0x1800 + n).
pub const fn comm_index(direction: Direction, number: PdoNumber) -> u16 {
    let base = match direction {
        Direction::Receive => 0x1400,
        Direction::Transmit => 0x1800,
    };
    base + number.index() as u16
}

/// The write that turns PDO `number` of `node` off: its COB-ID with the
/// invalid bit (so a factory mapping cannot load the bus).
pub fn disable(direction: Direction, number: PdoNumber, node: NodeId) -> (Mux, Value) {
    (
        Mux::new(comm_index(direction, number), 1),
        Value::u32(COB_ID_INVALID | cob_id(direction, number, node)),
    )
}

/// The remapping of one PDO (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PdoRemap<'a> {
    /// RPDO or TPDO.
    pub direction: Direction,
    /// Which of the four.
    pub number: PdoNumber,
    /// The drive.
    pub node: NodeId,
    /// The new mapping.
    pub entries: &'a [MappingEntry],
    /// Transmission type (sub 2).
    pub transmission_type: u8,
    /// The COB-ID it is enabled on (default: the predefined connection
    /// set's, [`cob_id`]).
    pub cob_id: u32,
}

impl<'a> PdoRemap<'a> {
    /// PDO `number` of `node` mapped to `entries`, sent or acted on every
    /// SYNC.
    pub fn new(direction: Direction, number: PdoNumber, node: NodeId, entries: &'a [MappingEntry]) -> Self {
        PdoRemap {
            direction,
            number,
            node,
            entries,
            transmission_type: EVERY_SYNC,
            cob_id: cob_id(direction, number, node),
        }
    }

    /// The same on another COB-ID.
    pub fn with_cob_id(self, cob_id: u32) -> Self {
        PdoRemap { cob_id, ..self }
    }

    /// Number of writes: five plus one per entry.
    pub const fn len(&self) -> usize {
        self.entries.len() + 5
    }

    /// Never empty (a PDO with no entries still takes five writes).
    pub const fn is_empty(&self) -> bool {
        false
    }

    /// Write `k` (0-based) of the remapping, `None` past the end.
    ///
    /// # Real-time
    /// Constant time, no allocation.
    pub fn write(&self, k: usize) -> Option<(Mux, Value)> {
        let comm = comm_index(self.direction, self.number);
        let mapping = comm + 0x200;
        let cob = self.cob_id;
        let n = self.entries.len();
        Some(match k {
            0 => (Mux::new(comm, 1), Value::u32(COB_ID_INVALID | cob)),
            1 => (Mux::new(mapping, 0), Value::u8(0)),
            k if k < n + 2 => {
                let entry = self.entries.get(k - 2)?;
                (Mux::new(mapping, (k - 1) as u8), Value::u32(entry.0))
            }
            k if k == n + 2 => (Mux::new(mapping, 0), Value::u8(n as u8)),
            k if k == n + 3 => (Mux::new(comm, 2), Value::u8(self.transmission_type)),
            k if k == n + 4 => (Mux::new(comm, 1), Value::u32(cob)),
            _ => return None,
        })
    }

    /// Every write, in order.
    pub fn writes(&self) -> impl Iterator<Item = (Mux, Value)> + '_ {
        (0..self.len()).filter_map(|k| self.write(k))
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn tpdo_remap_writes_in_cia_301_order() {
        let entries = [MappingEntry::new(0x6041, 0, 16), MappingEntry::new(0x6064, 0, 32)];
        let node = NodeId::new(3).unwrap();
        let r = PdoRemap::new(Direction::Transmit, PdoNumber::P2, node, &entries);
        let w: [(Mux, Value); 7] = core::array::from_fn(|k| r.write(k).unwrap());
        assert_eq!(w[0], (Mux::new(0x1801, 1), Value::u32(0x8000_0283)));
        assert_eq!(w[1], (Mux::new(0x1A01, 0), Value::u8(0)));
        assert_eq!(w[2], (Mux::new(0x1A01, 1), Value::u32(0x6041_0010)));
        assert_eq!(w[3], (Mux::new(0x1A01, 2), Value::u32(0x6064_0020)));
        assert_eq!(w[4], (Mux::new(0x1A01, 0), Value::u8(2)));
        assert_eq!(w[5], (Mux::new(0x1801, 2), Value::u8(1)));
        assert_eq!(w[6], (Mux::new(0x1801, 1), Value::u32(0x283)));
        assert_eq!(r.write(7), None);
        assert_eq!(r.writes().count(), r.len());
    }
}
