//! Shared by the integration tests: a seeded generator and error measures.

#![allow(dead_code)]

use rtarm_core::model::ArmModel;

/// SplitMix64: small, seeded, reproducible.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

/// max |a − b| / max |b|: the error relative to the size of the result.
pub fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if scale == 0.0 { diff } else { diff / scale }
}

/// A random state inside the arm's position and velocity limits (±π, ±3
/// where a limit is infinite) and accelerations in ±10.
pub fn random_state<const N: usize>(model: &ArmModel<N>, rng: &mut Rng) -> [[f64; N]; 3] {
    let mut s = [[0.0; N]; 3];
    for (i, a) in model.actuators.iter().enumerate() {
        let (lo, hi) = if a.position[0].is_finite() && a.position[1].is_finite() {
            (a.position[0], a.position[1])
        } else {
            (-std::f64::consts::PI, std::f64::consts::PI)
        };
        let v = if a.velocity.is_finite() { a.velocity } else { 3.0 };
        s[0][i] = rng.uniform(lo, hi);
        s[1][i] = rng.uniform(-v, v);
        s[2][i] = rng.uniform(-10.0, 10.0);
    }
    s
}
