//! The regressor Y(θ, θ̇, θ̈) φ against the generic RNEA plus the actuators'
//! rotor inertia and friction, on every shipped serial arm at random states.

use rtarm_config::{ArmTask, Served};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::dynamics::regressor::{Regressor, parameter_count, standard_parameters};
use rtarm_core::linalg::JointVector;
use rtarm_tests::{State, position_limits, shipped_arms};

/// Uniform samples in [0, 1), SplitMix64 (deterministic).
fn units(seed: &mut u64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|_| {
            *seed = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = *seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            (z ^ (z >> 31)) as f64 / u64::MAX as f64
        })
        .collect()
}

struct Check;

impl ArmTask for Check {
    type Output = Option<f64>;
    fn run<const N: usize, D>(self, arm: Served<'_, N, D>) -> Option<f64>
    where
        D: Dynamics<N>,
    {
        let model = arm.serial?;
        let mut storage = vec![0.0; Regressor::<N>::storage_len()];
        let mut y = Regressor::<N>::new(&mut storage).unwrap();
        let mut phi = vec![0.0; parameter_count(N)];
        standard_parameters(model, &mut phi).unwrap();
        let limits = position_limits(model);
        let mut seed = 12;
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let s = State::<N>::from_unit(&limits, &units(&mut seed, 3 * N));
            y.compute(model, &s.q, &s.qd, &s.qdd);
            let tau = y.apply(&phi).unwrap();
            let expected: JointVector<N> =
                model.inverse_dynamics(&s.q, &s.qd, &s.qdd) + model.friction(&s.qd);
            let err = (tau - expected).norm() / (1.0 + expected.norm());
            worst = worst.max(err);
        }
        Some(worst)
    }
}

#[test]
fn regressor_equals_rnea_with_rotor_and_friction_on_every_shipped_serial_arm() {
    let mut serial = 0;
    for file in shipped_arms() {
        if let Some(worst) = file.model.dispatch(1.0, Check) {
            serial += 1;
            assert!(worst < 1e-9, "{}: |Yφ − τ| / (1 + |τ|) = {worst:e}", file.name);
        }
    }
    assert!(serial >= 3, "only {serial} serial arms shipped");
}
