//! The CAN bus budget of one cycle, window by window: what the daemon's
//! frames take on one interface against what the bit rate carries.
//!
//! A classic CAN base frame (11-bit id) with `n` data bytes is 47 + 8n bits
//! with the 3-bit interframe space (SOF 1, id 11, RTR 1, IDE 1, r0 1, DLC 4,
//! data 8n, CRC 15, CRC delimiter 1, ACK 2, EOF 7, IFS 3). Bit stuffing adds
//! up to ⌊(34 + 8n − 1) / 4⌋ bits over the 34 + 8n stuffed bits. The check
//! uses the worst case, so a layout that passes cannot overrun whatever the
//! data.
//!
//! A cycle has two windows ([`crate::layout`] for the frames):
//!
//! * the **collect window** (`collect_fraction` of the period): the SYNC,
//!   then per axis TPDO1 (statusword + position, 6 bytes) and TPDO2
//!   (velocity, 4 bytes);
//! * **the rest**: per axis one RPDO (CST: controlword + target torque, 4
//!   bytes; CSP and CSV: controlword + target position or velocity + torque
//!   offset, 8 bytes: [`CyclicMode::axis_frame_bytes`]) and rtarmd's
//!   heartbeat (1 byte), sent after the RPDOs.
//!
//! Each window also carries one frame of lower priority that was already
//! on the wire when it began (CAN does not pre-empt): a drive's heartbeat
//! (1 byte; rtarmd sends no SDO while the cycle runs). A layout whose SYNC
//! and TPDOs do not fit the collect window, or whose RPDOs do not fit the
//! rest, is refused with the numbers.

use crate::layout::CyclicMode;

/// Nominal length in bits of a base frame with `len` data bytes.
pub const fn frame_bits_nominal(len: u32) -> u32 {
    47 + 8 * len
}

/// Worst-case length in bits (all stuff bits) of a base frame with `len`
/// data bytes.
pub const fn frame_bits_worst(len: u32) -> u32 {
    frame_bits_nominal(len) + (34 + 8 * len - 1) / 4
}

/// A lower-priority frame already on the wire when a window begins: a
/// heartbeat (1 byte), worst case.
const BLOCKING_BITS: u32 = frame_bits_worst(1);

/// Bits of one window: (nominal, worst case).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Without stuff bits.
    pub nominal_bits: u32,
    /// With every possible stuff bit and the blocking frame.
    pub worst_bits: u32,
    /// What the bit rate carries in the window.
    pub available_bits: u64,
}

impl Window {
    /// Frames of `bytes` data bytes, `per_axis` of them for every axis and
    /// `once` of them once, in `us` µs at `bitrate`.
    fn new(once: &[u32], per_axis: &[u32], axes: u32, bitrate: u32, us: u64) -> Window {
        let sum = |f: fn(u32) -> u32, list: &[u32]| list.iter().map(|b| f(*b)).sum::<u32>();
        Window {
            nominal_bits: sum(frame_bits_nominal, once) + axes * sum(frame_bits_nominal, per_axis),
            worst_bits: BLOCKING_BITS + sum(frame_bits_worst, once) + axes * sum(frame_bits_worst, per_axis),
            available_bits: u64::from(bitrate) * us / 1_000_000,
        }
    }

    /// True when the worst case fits.
    pub fn fits(&self) -> bool {
        u64::from(self.worst_bits) <= self.available_bits
    }
}

/// One interface's budget for one period.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusBudget {
    /// Axes on the interface.
    pub axes: u32,
    /// SYNC and TPDOs, in the collect window.
    pub collect: Window,
    /// RPDOs and rtarmd's heartbeat, in the rest of the period.
    pub rest: Window,
    /// Bits per cycle without stuff bits.
    pub nominal_bits: u32,
    /// Bits per cycle in the worst case.
    pub worst_bits: u32,
    /// Bits the bit rate carries in one period.
    pub available_bits: u64,
    /// What it was computed for: bit/s, period and collect window (µs),
    /// and the drives' mode.
    bitrate: u32,
    period_us: u64,
    collect_us: u64,
    mode: CyclicMode,
}

const SYNC: [u32; 1] = [0];
const HEARTBEAT: [u32; 1] = [1];

impl BusBudget {
    /// The budget of `axes` axes in `mode` at `bitrate` bit/s for a period
    /// of `period_us` µs whose first `collect_us` µs collect the TPDOs.
    pub fn new(axes: u32, mode: CyclicMode, bitrate: u32, period_us: u64, collect_us: u64) -> BusBudget {
        let [rpdo, tpdo1, tpdo2] = mode.axis_frame_bytes();
        let collect = Window::new(&SYNC, &[tpdo1, tpdo2], axes, bitrate, collect_us);
        let rest = Window::new(
            &HEARTBEAT,
            &[rpdo],
            axes,
            bitrate,
            period_us.saturating_sub(collect_us),
        );
        BusBudget {
            axes,
            collect,
            rest,
            nominal_bits: collect.nominal_bits + rest.nominal_bits,
            worst_bits: collect.worst_bits + rest.worst_bits,
            available_bits: u64::from(bitrate) * period_us / 1_000_000,
            bitrate,
            period_us,
            collect_us,
            mode,
        }
    }

    /// True when both windows fit.
    pub fn fits(&self) -> bool {
        self.collect.fits() && self.rest.fits()
    }

    /// Worst-case bus load (1.0 = the whole period).
    pub fn worst_load(&self) -> f64 {
        f64::from(self.worst_bits) / self.available_bits.max(1) as f64
    }

    /// Most axes that fit these windows at this bit rate.
    pub fn max_axes(&self) -> u32 {
        (0..=self.axes.max(64))
            .take_while(|n| {
                BusBudget::new(*n, self.mode, self.bitrate, self.period_us, self.collect_us).fits()
            })
            .last()
            .unwrap_or(0)
    }
}

#[cfg(test)]
mod test {
    use super::*;

    const CST: CyclicMode = CyclicMode::Cst;

    #[test]
    fn frame_lengths() {
        // The rule of thumb: one axis of a 4-byte RPDO and an 8-byte TPDO is ~190 bits.
        assert_eq!(frame_bits_nominal(4) + frame_bits_nominal(8), 190);
        // Worst-case stuffing of a full frame (ISO 11898: 135 bits with IFS).
        assert_eq!(frame_bits_worst(8), 135);
        assert_eq!(frame_bits_worst(0), 55);
        assert_eq!(BLOCKING_BITS, 65);
    }

    #[test]
    fn windows_at_1ms_and_1mbit() {
        // Three axes: a heartbeat + SYNC + 3 × (115 + 95) = 750 bits of
        // TPDOs cannot be collected in 500 µs, nor fit a period with the
        // RPDOs (65 + 3 × 95 + 65 = 415).
        let three = BusBudget::new(3, CST, 1_000_000, 1000, 500);
        assert_eq!((three.collect.worst_bits, three.rest.worst_bits), (750, 415));
        assert!(!three.fits());
        assert!(
            !BusBudget::new(3, CST, 1_000_000, 1000, 750).fits(),
            "the rest is too short then"
        );
        // Two axes fit with 600 µs of collect window: 540 and 320 bits.
        let two = BusBudget::new(2, CST, 1_000_000, 1000, 600);
        assert_eq!((two.collect.worst_bits, two.rest.worst_bits), (540, 320));
        assert!(two.fits(), "{two:?}");
        assert!(
            !BusBudget::new(2, CST, 1_000_000, 1000, 500).fits(),
            "540 bits in 500 µs"
        );
        assert_eq!(BusBudget::new(3, CST, 1_000_000, 1000, 600).max_axes(), 2);
        // At 2 ms one bus carries three axes with half the period to collect.
        assert!(BusBudget::new(3, CST, 1_000_000, 2000, 1000).fits());
        // 500 kbit/s halves the room.
        assert_eq!(BusBudget::new(3, CST, 500_000, 2000, 1200).max_axes(), 2);
    }

    #[test]
    fn position_and_velocity_modes_send_8_byte_rpdos() {
        // CSP and CSV: controlword + a 32-bit target + the torque offset,
        // 135 bits each in the worst case; the TPDOs are the same.
        for mode in [CyclicMode::Csp, CyclicMode::Csv] {
            // Two axes at 1 ms with 600 µs to collect: the rest holds a
            // heartbeat + 2 × 135 + 65 = 400 bits in 400 µs, just.
            let two = BusBudget::new(2, mode, 1_000_000, 1000, 600);
            assert_eq!((two.collect.worst_bits, two.rest.worst_bits), (540, 400));
            assert!(two.fits(), "{mode}: {two:?}");
            assert_eq!(two.nominal_bits, 47 + 2 * (95 + 79) + 2 * 111 + 55);
            // At 2 ms with 1 ms to collect three axes need 535 bits of
            // RPDOs (CST: 415).
            let three = BusBudget::new(3, mode, 1_000_000, 2000, 1000);
            assert_eq!(three.rest.worst_bits, 535);
            assert!(three.fits());
            // A 650 µs collect window leaves 350 µs: room for the RPDOs of
            // two axes in CST (320 bits), of one in CSP or CSV (265).
            assert_eq!(BusBudget::new(2, CST, 1_000_000, 1000, 650).max_axes(), 2);
            assert_eq!(BusBudget::new(2, mode, 1_000_000, 1000, 650).max_axes(), 1);
        }
    }
}
