//! Shared by the integration tests: random states (seeded) and error measures.

#![allow(dead_code)]

use rtarm_core::model::ArmModel;

pub use rtarm_identify::rng::SplitMix64;

/// max |a − b| / max |b|: the error relative to the size of the result.
pub fn relative_error(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if scale == 0.0 { diff } else { diff / scale }
}

/// A random state inside the arm's position and velocity limits (±π, ±3
/// where a limit is infinite) and accelerations in ±10.
pub fn random_state<const N: usize>(model: &ArmModel<N>, rng: &mut SplitMix64) -> [[f64; N]; 3] {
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
