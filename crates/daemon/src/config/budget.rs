//! The CAN bus budget of one cycle: the bits the
//! daemon's frames take on one interface per period, against what the bit
//! rate carries in that period.
//!
//! A classic CAN base frame (11-bit id) with `n` data bytes is 47 + 8n bits
//! with the 3-bit interframe space (SOF 1, id 11, RTR 1, IDE 1, r0 1, DLC 4,
//! data 8n, CRC 15, CRC delimiter 1, ACK 2, EOF 7, IFS 3). Bit stuffing adds
//! up to ⌊(34 + 8n − 1) / 4⌋ bits over the 34 + 8n stuffed bits. The usual
//! "~190 bits" for one axis (4-byte RPDO + 8-byte TPDO) is the nominal count
//! (79 + 111); the check here uses the worst case, so a layout that passes
//! cannot overrun whatever the data.
//!
//! Per cycle and interface the daemon sends one SYNC (0 bytes) and per axis
//! one RPDO (controlword + target torque, 4 bytes); each axis answers with
//! TPDO1 (statusword + position, 6 bytes) and TPDO2 (velocity, 4 bytes):
//! see [`crate::layout`].

use crate::layout;

/// Nominal length in bits of a base frame with `len` data bytes.
pub const fn frame_bits_nominal(len: u32) -> u32 {
    47 + 8 * len
}

/// Worst-case length in bits (all stuff bits) of a base frame with `len`
/// data bytes.
pub const fn frame_bits_worst(len: u32) -> u32 {
    frame_bits_nominal(len) + (34 + 8 * len - 1) / 4
}

/// The frames one axis costs per cycle: (nominal, worst case) bits.
pub const fn axis_bits() -> (u32, u32) {
    let mut nominal = 0;
    let mut worst = 0;
    let mut i = 0;
    while i < layout::AXIS_FRAME_BYTES.len() {
        nominal += frame_bits_nominal(layout::AXIS_FRAME_BYTES[i]);
        worst += frame_bits_worst(layout::AXIS_FRAME_BYTES[i]);
        i += 1;
    }
    (nominal, worst)
}

/// One interface's budget for one period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusBudget {
    /// Axes on the interface.
    pub axes: u32,
    /// Bits per cycle without stuff bits.
    pub nominal_bits: u32,
    /// Bits per cycle with every possible stuff bit.
    pub worst_bits: u32,
    /// Bits the bit rate carries in one period.
    pub available_bits: u64,
}

impl BusBudget {
    /// The budget of `axes` axes at `bitrate` bit/s for a period of
    /// `period_us` µs.
    pub fn new(axes: u32, bitrate: u32, period_us: u64) -> BusBudget {
        let (n, w) = axis_bits();
        BusBudget {
            axes,
            nominal_bits: frame_bits_nominal(0) + axes * n,
            worst_bits: frame_bits_worst(0) + axes * w,
            available_bits: u64::from(bitrate) * period_us / 1_000_000,
        }
    }

    /// True when the worst case fits in the period.
    pub fn fits(&self) -> bool {
        u64::from(self.worst_bits) <= self.available_bits
    }

    /// Worst-case bus load (1.0 = the whole period).
    pub fn worst_load(&self) -> f64 {
        f64::from(self.worst_bits) / self.available_bits.max(1) as f64
    }

    /// Most axes that fit at this bit rate and period.
    pub fn max_axes(&self) -> u32 {
        let (_, w) = axis_bits();
        let room = self.available_bits.saturating_sub(u64::from(frame_bits_worst(0)));
        u32::try_from(room / u64::from(w)).unwrap_or(u32::MAX)
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn frame_lengths() {
        // The rule of thumb: one axis of a 4-byte RPDO and an 8-byte TPDO is ~190 bits.
        assert_eq!(frame_bits_nominal(4) + frame_bits_nominal(8), 190);
        // Worst-case stuffing of a full frame (ISO 11898: 135 bits with IFS).
        assert_eq!(frame_bits_worst(8), 135);
        assert_eq!(frame_bits_worst(0), 55);
    }

    #[test]
    fn three_axes_fit_one_bus_at_1ms_six_do_not() {
        let three = BusBudget::new(3, 1_000_000, 1000);
        assert!(three.fits(), "{three:?}");
        assert!(three.worst_load() > 0.9 && three.worst_load() <= 1.0);
        let six = BusBudget::new(6, 1_000_000, 1000);
        assert!(!six.fits(), "{six:?}");
        assert_eq!(six.max_axes(), 3);
        // PUMA 560 on two buses of three axes fits; at 5 ms one bus does.
        assert!(BusBudget::new(6, 1_000_000, 5000).fits());
        // 500 kbit/s halves the room.
        assert!(!BusBudget::new(3, 500_000, 1000).fits());
        assert_eq!(BusBudget::new(3, 500_000, 1000).max_axes(), 1);
    }
}
