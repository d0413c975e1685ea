//! COB-IDs of the CANopen predefined connection set: the 11-bit identifier is
//! a 4-bit function code (bits 10..7) and a 7-bit node id (bits 6..0).
//!
//! | object          | COB-ID            |
//! |-----------------|-------------------|
//! | NMT             | 0x000             |
//! | SYNC            | 0x080             |
//! | EMCY            | 0x080 + node      |
//! | TPDO1..4        | 0x180/0x280/0x380/0x480 + node |
//! | RPDO1..4        | 0x200/0x300/0x400/0x500 + node |
//! | SDO drive→client| 0x580 + node      |
//! | SDO client→drive| 0x600 + node      |
//! | heartbeat       | 0x700 + node      |

use super::{Error, Result};

/// A CANopen node id, 1..=127.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NodeId(u8);

impl NodeId {
    /// `Ok` for 1..=127, [`Error::Malformed`] otherwise.
    pub const fn new(id: u8) -> Result<NodeId> {
        if id >= 1 && id <= 127 {
            Ok(NodeId(id))
        } else {
            Err(Error::Malformed)
        }
    }

    /// The raw id.
    pub const fn raw(self) -> u8 {
        self.0
    }
}

/// The 4-bit function code of an identifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FunctionCode {
    /// 0b0000: NMT (with node 0).
    Nmt,
    /// 0b0001: SYNC (node 0) or EMCY (node 1..=127).
    SyncEmcy,
    /// 0b0010: TIME stamp.
    Time,
    /// 0b0011: TPDO1.
    Tpdo1,
    /// 0b0100: RPDO1.
    Rpdo1,
    /// 0b0101: TPDO2.
    Tpdo2,
    /// 0b0110: RPDO2.
    Rpdo2,
    /// 0b0111: TPDO3.
    Tpdo3,
    /// 0b1000: RPDO3.
    Rpdo3,
    /// 0b1001: TPDO4.
    Tpdo4,
    /// 0b1010: RPDO4.
    Rpdo4,
    /// 0b1011: SDO server (drive) to client.
    SdoTx,
    /// 0b1100: SDO client to server (drive).
    SdoRx,
    /// 0b1110: NMT error control (heartbeat, boot-up).
    Heartbeat,
    /// 0b1101 and 0b1111: not used by the predefined connection set.
    Unknown(u8),
}

impl From<u8> for FunctionCode {
    fn from(code: u8) -> FunctionCode {
        match code {
            0x0 => FunctionCode::Nmt,
            0x1 => FunctionCode::SyncEmcy,
            0x2 => FunctionCode::Time,
            0x3 => FunctionCode::Tpdo1,
            0x4 => FunctionCode::Rpdo1,
            0x5 => FunctionCode::Tpdo2,
            0x6 => FunctionCode::Rpdo2,
            0x7 => FunctionCode::Tpdo3,
            0x8 => FunctionCode::Rpdo3,
            0x9 => FunctionCode::Tpdo4,
            0xA => FunctionCode::Rpdo4,
            0xB => FunctionCode::SdoTx,
            0xC => FunctionCode::SdoRx,
            0xE => FunctionCode::Heartbeat,
            other => FunctionCode::Unknown(other),
        }
    }
}

impl From<FunctionCode> for u8 {
    fn from(code: FunctionCode) -> u8 {
        match code {
            FunctionCode::Nmt => 0x0,
            FunctionCode::SyncEmcy => 0x1,
            FunctionCode::Time => 0x2,
            FunctionCode::Tpdo1 => 0x3,
            FunctionCode::Rpdo1 => 0x4,
            FunctionCode::Tpdo2 => 0x5,
            FunctionCode::Rpdo2 => 0x6,
            FunctionCode::Tpdo3 => 0x7,
            FunctionCode::Rpdo3 => 0x8,
            FunctionCode::Tpdo4 => 0x9,
            FunctionCode::Rpdo4 => 0xA,
            FunctionCode::SdoTx => 0xB,
            FunctionCode::SdoRx => 0xC,
            FunctionCode::Heartbeat => 0xE,
            FunctionCode::Unknown(other) => other & 0xF,
        }
    }
}

/// Split an 11-bit identifier into function code and node id (0..=127).
pub fn split(id: u16) -> (FunctionCode, u8) {
    (FunctionCode::from(((id >> 7) & 0xF) as u8), (id & 0x7F) as u8)
}

/// Join a function code and a node id (masked to 7 bits) into an identifier.
pub fn join(code: FunctionCode, node: u8) -> u16 {
    (u16::from(u8::from(code)) << 7) | u16::from(node & 0x7F)
}

/// PDO number 1..=4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PdoNumber {
    /// PDO 1.
    P1,
    /// PDO 2.
    P2,
    /// PDO 3.
    P3,
    /// PDO 4.
    P4,
}

impl PdoNumber {
    /// Zero-based index (P1 → 0).
    pub const fn index(self) -> usize {
        match self {
            PdoNumber::P1 => 0,
            PdoNumber::P2 => 1,
            PdoNumber::P3 => 2,
            PdoNumber::P4 => 3,
        }
    }

    /// From a zero-based index 0..=3.
    pub const fn from_index(i: usize) -> Option<PdoNumber> {
        match i {
            0 => Some(PdoNumber::P1),
            1 => Some(PdoNumber::P2),
            2 => Some(PdoNumber::P3),
            3 => Some(PdoNumber::P4),
            _ => None,
        }
    }
}

/// What a received identifier means in the predefined connection set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CobId {
    /// 0x000.
    Nmt,
    /// 0x080.
    Sync,
    /// 0x080 + node.
    Emcy(NodeId),
    /// 0x100.
    Time,
    /// Transmit PDO (drive → master).
    Tpdo(PdoNumber, NodeId),
    /// Receive PDO (master → drive).
    Rpdo(PdoNumber, NodeId),
    /// SDO response, drive (server) → client: 0x580 + node.
    SdoTx(NodeId),
    /// SDO request, client → drive (server): 0x600 + node.
    SdoRx(NodeId),
    /// Heartbeat / boot-up: 0x700 + node.
    Heartbeat(NodeId),
    /// Anything else (the raw identifier).
    Unknown(u16),
}

impl CobId {
    /// Classify an identifier. Never fails; unused ids are `Unknown`.
    pub fn classify(id: u16) -> CobId {
        let (code, node) = split(id);
        let node_id = NodeId::new(node);
        let pdo = |n: PdoNumber, tx: bool| match node_id {
            Ok(nid) if tx => CobId::Tpdo(n, nid),
            Ok(nid) => CobId::Rpdo(n, nid),
            Err(_) => CobId::Unknown(id),
        };
        match (code, node_id) {
            _ if id > crate::frame::MAX_ID => CobId::Unknown(id),
            (FunctionCode::Nmt, _) if node == 0 => CobId::Nmt,
            (FunctionCode::SyncEmcy, _) if node == 0 => CobId::Sync,
            (FunctionCode::SyncEmcy, Ok(n)) => CobId::Emcy(n),
            (FunctionCode::Time, _) if node == 0 => CobId::Time,
            (FunctionCode::Tpdo1, _) => pdo(PdoNumber::P1, true),
            (FunctionCode::Tpdo2, _) => pdo(PdoNumber::P2, true),
            (FunctionCode::Tpdo3, _) => pdo(PdoNumber::P3, true),
            (FunctionCode::Tpdo4, _) => pdo(PdoNumber::P4, true),
            (FunctionCode::Rpdo1, _) => pdo(PdoNumber::P1, false),
            (FunctionCode::Rpdo2, _) => pdo(PdoNumber::P2, false),
            (FunctionCode::Rpdo3, _) => pdo(PdoNumber::P3, false),
            (FunctionCode::Rpdo4, _) => pdo(PdoNumber::P4, false),
            (FunctionCode::SdoTx, Ok(n)) => CobId::SdoTx(n),
            (FunctionCode::SdoRx, Ok(n)) => CobId::SdoRx(n),
            (FunctionCode::Heartbeat, Ok(n)) => CobId::Heartbeat(n),
            _ => CobId::Unknown(id),
        }
    }

    /// The 11-bit identifier.
    pub fn raw(self) -> u16 {
        let tpdo = |n: PdoNumber| 0x180 + 0x100 * n.index() as u16;
        match self {
            CobId::Nmt => 0x000,
            CobId::Sync => 0x080,
            CobId::Emcy(n) => 0x080 + u16::from(n.raw()),
            CobId::Time => 0x100,
            CobId::Tpdo(p, n) => tpdo(p) + u16::from(n.raw()),
            CobId::Rpdo(p, n) => tpdo(p) + 0x80 + u16::from(n.raw()),
            CobId::SdoTx(n) => 0x580 + u16::from(n.raw()),
            CobId::SdoRx(n) => 0x600 + u16::from(n.raw()),
            CobId::Heartbeat(n) => 0x700 + u16::from(n.raw()),
            CobId::Unknown(id) => id,
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn spec_table_both_ways() {
        // CiA 301 predefined connection set.
        let table = [
            (0x000, CobId::Nmt),
            (0x080, CobId::Sync),
            (0x083, CobId::Emcy(n(3))),
            (0x183, CobId::Tpdo(PdoNumber::P1, n(3))),
            (0x283, CobId::Tpdo(PdoNumber::P2, n(3))),
            (0x383, CobId::Tpdo(PdoNumber::P3, n(3))),
            (0x483, CobId::Tpdo(PdoNumber::P4, n(3))),
            (0x203, CobId::Rpdo(PdoNumber::P1, n(3))),
            (0x303, CobId::Rpdo(PdoNumber::P2, n(3))),
            (0x403, CobId::Rpdo(PdoNumber::P3, n(3))),
            (0x503, CobId::Rpdo(PdoNumber::P4, n(3))),
            (0x583, CobId::SdoTx(n(3))),
            (0x603, CobId::SdoRx(n(3))),
            (0x703, CobId::Heartbeat(n(3))),
            (0x77F, CobId::Heartbeat(n(127))),
        ];
        for (raw, cob) in table {
            assert_eq!(CobId::classify(raw), cob, "{raw:#x}");
            assert_eq!(cob.raw(), raw);
        }
    }

    #[test]
    fn unused_ids_are_unknown() {
        for raw in [0x001, 0x105, 0x180, 0x600, 0x680, 0x700, 0x7FF, 0x800] {
            assert!(
                matches!(CobId::classify(raw), CobId::Unknown(r) if r == raw),
                "{raw:#x}"
            );
        }
    }

    #[test]
    fn split_and_join() {
        assert_eq!(split(0x605), (FunctionCode::SdoRx, 5));
        assert_eq!(split(0x685), (FunctionCode::Unknown(0xD), 5));
        assert_eq!(join(FunctionCode::Heartbeat, 0x7F), 0x77F);
        for code in 0..16u8 {
            let fc = FunctionCode::from(code);
            assert_eq!(u8::from(fc), code);
            assert_eq!(split(join(fc, 9)), (fc, 9));
        }
        assert!(NodeId::new(0).is_err());
        assert!(NodeId::new(128).is_err());
    }
}
