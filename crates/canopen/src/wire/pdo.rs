//! Process data objects: the frame layout is given by a mapping (objects
//! 0x16xx for RPDOs, 0x1Axx for TPDOs), one UNSIGNED32 entry per mapped
//! object, `index << 16 | sub << 8 | bits`. Mapped values are packed
//! little-endian, back to back, in mapping order.
//!
//! This subset maps whole bytes only (8, 16 or 32 bits per entry) and at
//! most 8 entries (64 bits).

use super::{Error, Result};
use crate::frame::CanFrame;
use crate::wire::sdo::AbortCode;

/// Most entries one PDO can map.
pub const MAX_ENTRIES: usize = 8;

/// One mapping entry, `index << 16 | sub << 8 | bits`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MappingEntry(pub u32);

impl MappingEntry {
    /// Map `bits` of object `index:sub`.
    pub const fn new(index: u16, sub: u8, bits: u8) -> MappingEntry {
        MappingEntry(((index as u32) << 16) | ((sub as u32) << 8) | bits as u32)
    }

    /// Object index.
    pub const fn index(self) -> u16 {
        (self.0 >> 16) as u16
    }

    /// Sub-index.
    pub const fn sub(self) -> u8 {
        (self.0 >> 8) as u8
    }

    /// Length in bits.
    pub const fn bits(self) -> u8 {
        self.0 as u8
    }

    /// Length in bytes if this subset supports it (8, 16 or 32 bits).
    pub const fn byte_len(self) -> Option<usize> {
        match self.bits() {
            8 => Some(1),
            16 => Some(2),
            32 => Some(4),
            _ => None,
        }
    }
}

/// A validated PDO mapping: up to [`MAX_ENTRIES`] byte-sized entries, at
/// most 8 bytes in total.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PdoMapping {
    entries: [MappingEntry; MAX_ENTRIES],
    count: u8,
}

impl PdoMapping {
    /// The empty mapping (PDO carries no data).
    pub const EMPTY: PdoMapping = PdoMapping {
        entries: [MappingEntry(0); MAX_ENTRIES],
        count: 0,
    };

    /// Validate `entries`. Errors are the SDO abort codes CiA 301 gives for
    /// enabling such a mapping: more than 8 entries → `PDO_TOO_LONG`, an
    /// entry that is not 8/16/32 bits → `NOT_MAPPABLE`, more than 64 bits →
    /// `PDO_TOO_LONG`.
    pub fn new(entries: &[MappingEntry]) -> core::result::Result<PdoMapping, AbortCode> {
        if entries.len() > MAX_ENTRIES {
            return Err(AbortCode::PDO_TOO_LONG);
        }
        let mut mapping = PdoMapping::EMPTY;
        let mut total = 0;
        for (dst, e) in mapping.entries.iter_mut().zip(entries) {
            total += e.byte_len().ok_or(AbortCode::NOT_MAPPABLE)?;
            *dst = *e;
        }
        if total > 8 {
            return Err(AbortCode::PDO_TOO_LONG);
        }
        mapping.count = entries.len() as u8;
        Ok(mapping)
    }

    /// The mapped entries in frame order.
    pub fn entries(&self) -> &[MappingEntry] {
        self.entries.get(..usize::from(self.count)).unwrap_or(&[])
    }

    /// Number of mapped entries.
    pub fn len(&self) -> usize {
        usize::from(self.count)
    }

    /// True if nothing is mapped.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Frame data length in bytes.
    pub fn byte_len(&self) -> usize {
        self.entries().iter().filter_map(|e| e.byte_len()).sum()
    }

    /// Position of `index:sub` in the mapping.
    pub fn position(&self, index: u16, sub: u8) -> Option<usize> {
        self.entries()
            .iter()
            .position(|e| e.index() == index && e.sub() == sub)
    }

    /// Pack `values` (raw, zero- or sign-truncated to each entry's size) into
    /// `out`; returns the number of bytes written. `values` must have at least
    /// `len()` items and `out` at least `byte_len()` bytes ([`Error::Malformed`]
    /// / [`Error::WrongLength`] otherwise).
    pub fn pack(&self, values: &[u32], out: &mut [u8]) -> Result<usize> {
        if values.len() < self.len() {
            return Err(Error::Malformed);
        }
        let n = self.byte_len();
        let mut view = PdoFrame::new_checked(out.get_mut(..n).ok_or(Error::WrongLength)?, self)?;
        for (i, v) in values.iter().take(self.len()).enumerate() {
            view.set(i, *v);
        }
        Ok(n)
    }

    /// Unpack the data of a received PDO into `out` (raw values, zero-extended);
    /// returns the number of values. A frame whose length differs from
    /// `byte_len()` is [`Error::WrongLength`].
    pub fn unpack(&self, data: &[u8], out: &mut [u32]) -> Result<usize> {
        let view = PdoFrame::new_checked(data, self)?;
        if out.len() < self.len() {
            return Err(Error::Malformed);
        }
        for (i, dst) in out.iter_mut().take(self.len()).enumerate() {
            *dst = view.get(i);
        }
        Ok(self.len())
    }

    /// Build a PDO frame with identifier `id`.
    pub fn to_frame(&self, id: u16, values: &[u32]) -> Result<CanFrame> {
        let mut frame = CanFrame::zeroed(id, self.byte_len()).map_err(|_| Error::WrongId)?;
        self.pack(values, frame.data_mut())?;
        Ok(frame)
    }
}

/// Byte view of a PDO's data, laid out by a [`PdoMapping`].
#[derive(Debug, Clone, Copy)]
pub struct PdoFrame<'m, T: AsRef<[u8]>> {
    buffer: T,
    mapping: &'m PdoMapping,
}

impl<'m, T: AsRef<[u8]>> PdoFrame<'m, T> {
    /// Wrap without checking the length.
    pub const fn new_unchecked(buffer: T, mapping: &'m PdoMapping) -> PdoFrame<'m, T> {
        PdoFrame { buffer, mapping }
    }

    /// Wrap and [`check_len`](Self::check_len).
    pub fn new_checked(buffer: T, mapping: &'m PdoMapping) -> Result<PdoFrame<'m, T>> {
        let f = PdoFrame::new_unchecked(buffer, mapping);
        f.check_len()?;
        Ok(f)
    }

    /// The data must be exactly as long as the mapping.
    pub fn check_len(&self) -> Result<()> {
        if self.buffer.as_ref().len() == self.mapping.byte_len() {
            Ok(())
        } else {
            Err(Error::WrongLength)
        }
    }

    fn range(&self, i: usize) -> Option<core::ops::Range<usize>> {
        let entries = self.mapping.entries();
        let start: usize = entries.get(..i)?.iter().filter_map(|e| e.byte_len()).sum();
        Some(start..start + entries.get(i)?.byte_len()?)
    }

    /// Raw value of entry `i`, zero-extended (0 for `i >= len`).
    pub fn get(&self, i: usize) -> u32 {
        let mut b = [0u8; 4];
        if let Some(src) = self.range(i).and_then(|r| self.buffer.as_ref().get(r)) {
            for (d, s) in b.iter_mut().zip(src) {
                *d = *s;
            }
        }
        u32::from_le_bytes(b)
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> PdoFrame<'_, T> {
    /// Set entry `i` to the low bytes of `v` (no effect for `i >= len`).
    pub fn set(&mut self, i: usize, v: u32) {
        if let Some(r) = self.range(i) {
            let bytes = v.to_le_bytes();
            if let Some(dst) = self.buffer.as_mut().get_mut(r) {
                for (d, s) in dst.iter_mut().zip(bytes) {
                    *d = s;
                }
            }
        }
    }
}

#[cfg(test)]
mod test {
    use super::*;

    /// The CST layout: RPDO controlword 0x6040 + target torque 0x6071.
    fn cst_rpdo() -> PdoMapping {
        PdoMapping::new(&[MappingEntry::new(0x6040, 0, 16), MappingEntry::new(0x6071, 0, 16)]).unwrap()
    }

    #[test]
    fn entry_layout() {
        let e = MappingEntry::new(0x6064, 0x00, 32);
        assert_eq!(e.0, 0x6064_0020);
        assert_eq!((e.index(), e.sub(), e.bits()), (0x6064, 0, 32));
        assert_eq!(MappingEntry(0x6040_0010).byte_len(), Some(2));
        assert_eq!(MappingEntry(0x6040_0001).byte_len(), None);
    }

    #[test]
    fn golden_cst_rpdo() {
        let m = cst_rpdo();
        assert_eq!(m.byte_len(), 4);
        // controlword 0x000F, torque -250 ‰ = 0xFF06.
        let f = m.to_frame(0x201, &[0x000F, (-250i16) as u16 as u32]).unwrap();
        assert_eq!(f.id(), 0x201);
        assert_eq!(f.data(), &[0x0F, 0x00, 0x06, 0xFF]);
        let mut out = [0u32; 2];
        assert_eq!(m.unpack(f.data(), &mut out), Ok(2));
        assert_eq!(out, [0x000F, 0xFF06]);
    }

    #[test]
    fn golden_cst_tpdo() {
        // TPDO statusword + position actual (i32) + torque actual (i16).
        let m = PdoMapping::new(&[
            MappingEntry::new(0x6041, 0, 16),
            MappingEntry::new(0x6064, 0, 32),
            MappingEntry::new(0x6077, 0, 16),
        ])
        .unwrap();
        let data = [0x37, 0x02, 0x78, 0x56, 0x34, 0x12, 0x0C, 0xFE];
        let mut out = [0u32; 3];
        m.unpack(&data, &mut out).unwrap();
        assert_eq!(out, [0x0237, 0x1234_5678, 0xFE0C]);
        let mut back = [0u8; 8];
        assert_eq!(m.pack(&out, &mut back), Ok(8));
        assert_eq!(back, data);
    }

    #[test]
    fn validation_and_bad_lengths() {
        let e16 = MappingEntry::new(0x6040, 0, 16);
        assert_eq!(PdoMapping::new(&[e16; 5]), Err(AbortCode::PDO_TOO_LONG));
        assert_eq!(
            PdoMapping::new(&[MappingEntry::new(0x6040, 0, 8); 9]),
            Err(AbortCode::PDO_TOO_LONG)
        );
        assert_eq!(
            PdoMapping::new(&[MappingEntry::new(0x6040, 0, 12)]),
            Err(AbortCode::NOT_MAPPABLE)
        );
        let m = cst_rpdo();
        let mut out = [0u32; 2];
        assert_eq!(m.unpack(&[1, 2, 3], &mut out), Err(Error::WrongLength));
        assert_eq!(m.unpack(&[1, 2, 3, 4, 5], &mut out), Err(Error::WrongLength));
        assert_eq!(m.unpack(&[1, 2, 3, 4], &mut out[..1]), Err(Error::Malformed));
        assert_eq!(m.pack(&[1], &mut [0; 8]), Err(Error::Malformed));
        assert_eq!(m.pack(&[1, 2], &mut [0; 3]), Err(Error::WrongLength));
        assert_eq!(m.position(0x6071, 0), Some(1));
        assert_eq!(PdoMapping::EMPTY.to_frame(0x181, &[]).unwrap().len(), 0);
    }
}
