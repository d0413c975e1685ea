//! Unit conversion between CiA 402 drive units and SI joint units:
//! encoder counts ↔ rad (position 0x6064/0x607A, velocity 0x606C/0x60FF in
//! counts/s) and per-mille of rated torque ↔ N·m (0x6071/0x6077/0x60B2
//! against 0x6076).
//!
//! The encoder sits on the motor; a gear of ratio `G` (motor turns per
//! joint turn) sits between motor and joint, so
//! `q = counts · 2π / (counts_per_rev · G)` and
//! `τ_joint = G · τ_motor = G · (‰ / 1000) · τ_rated` (losses neglected).
//! Conversions to drive integers round to nearest and saturate; NaN maps
//! to 0.

use core::f64::consts::TAU;
use core::fmt;

/// Why an [`AxisUnits`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum UnitsError {
    /// A scale factor is zero, negative, infinite or NaN.
    InvalidScale,
}

impl fmt::Display for UnitsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("scale factors must be finite and positive")
    }
}

impl core::error::Error for UnitsError {}

/// Scales of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisUnits {
    rad_per_count: f64,
    nm_per_permille: f64,
}

/// Round half away from zero and saturate to i64 (`as` saturates, NaN → 0).
fn round_i64(x: f64) -> i64 {
    if x >= 0.0 {
        (x + 0.5) as i64
    } else {
        (x - 0.5) as i64
    }
}

fn round_i32(x: f64) -> i32 {
    round_i64(x).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

impl AxisUnits {
    /// `counts_per_rev` encoder counts per motor turn, `gear_ratio` motor
    /// turns per joint turn, `rated_torque_nm` motor rated torque (0x6076).
    pub fn new(counts_per_rev: f64, gear_ratio: f64, rated_torque_nm: f64) -> Result<AxisUnits, UnitsError> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(counts_per_rev) && ok(gear_ratio) && ok(rated_torque_nm)) {
            return Err(UnitsError::InvalidScale);
        }
        Ok(AxisUnits {
            rad_per_count: TAU / (counts_per_rev * gear_ratio),
            nm_per_permille: rated_torque_nm * gear_ratio / 1000.0,
        })
    }

    /// As [`new`](Self::new) with the rated torque as read from 0x6076 (mN·m).
    pub fn from_rated_torque_mnm(
        counts_per_rev: f64,
        gear_ratio: f64,
        rated_mnm: u32,
    ) -> Result<AxisUnits, UnitsError> {
        AxisUnits::new(counts_per_rev, gear_ratio, f64::from(rated_mnm) / 1000.0)
    }

    /// Joint angle in rad of a position in counts.
    pub fn counts_to_rad(&self, counts: i32) -> f64 {
        f64::from(counts) * self.rad_per_count
    }

    /// Position in counts of a joint angle (rounded, saturated).
    pub fn rad_to_counts(&self, rad: f64) -> i32 {
        round_i32(rad / self.rad_per_count)
    }

    /// Joint velocity in rad/s of a velocity in counts/s.
    pub fn counts_per_s_to_rad_per_s(&self, v: i32) -> f64 {
        f64::from(v) * self.rad_per_count
    }

    /// Velocity in counts/s of a joint velocity (rounded, saturated).
    pub fn rad_per_s_to_counts_per_s(&self, w: f64) -> i32 {
        round_i32(w / self.rad_per_count)
    }

    /// Joint torque in N·m of a torque in ‰ of rated motor torque.
    pub fn permille_to_nm(&self, permille: i16) -> f64 {
        f64::from(permille) * self.nm_per_permille
    }

    /// Torque in ‰ of rated motor torque of a joint torque (rounded,
    /// saturated to the i16 range).
    pub fn nm_to_permille(&self, nm: f64) -> i16 {
        round_i64(nm / self.nm_per_permille).clamp(i64::from(i16::MIN), i64::from(i16::MAX)) as i16
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn position_and_velocity() {
        // 4096-count encoder, 100:1 gear: one joint turn is 409 600 counts.
        let u = AxisUnits::new(4096.0, 100.0, 0.5).unwrap();
        assert!((u.counts_to_rad(409_600) - TAU).abs() < 1e-12);
        assert_eq!(u.rad_to_counts(TAU), 409_600);
        assert_eq!(u.rad_to_counts(-TAU / 4.0), -102_400);
        assert_eq!(u.rad_to_counts(1e12), i32::MAX);
        assert_eq!(u.rad_to_counts(f64::NAN), 0);
        assert!((u.counts_per_s_to_rad_per_s(-204_800) + core::f64::consts::PI).abs() < 1e-12);
        assert_eq!(u.rad_per_s_to_counts_per_s(core::f64::consts::PI), 204_800);
        // Half a count rounds away from zero.
        let direct = AxisUnits::new(TAU, 1.0, 1.0).unwrap();
        assert_eq!(direct.rad_to_counts(2.5), 3);
        assert_eq!(direct.rad_to_counts(-2.5), -3);
    }

    #[test]
    fn torque() {
        // Rated 0.5 N·m motor through 100:1: 1000 ‰ is 50 N·m at the joint.
        let u = AxisUnits::from_rated_torque_mnm(4096.0, 100.0, 500).unwrap();
        assert!((u.permille_to_nm(1000) - 50.0).abs() < 1e-12);
        assert!((u.permille_to_nm(-250) + 12.5).abs() < 1e-12);
        assert_eq!(u.nm_to_permille(12.5), 250);
        assert_eq!(u.nm_to_permille(-1e9), i16::MIN);
        assert_eq!(u.nm_to_permille(f64::INFINITY), i16::MAX);
        assert_eq!(AxisUnits::new(0.0, 1.0, 1.0), Err(UnitsError::InvalidScale));
        assert_eq!(AxisUnits::new(1.0, f64::NAN, 1.0), Err(UnitsError::InvalidScale));
        assert_eq!(AxisUnits::new(1.0, 1.0, -1.0), Err(UnitsError::InvalidScale));
    }
}
