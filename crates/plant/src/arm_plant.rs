//! What a plant adds to an arm file's rigid model: the rules the offline
//! simulation (`rtarm simulate`) and the experiments share.

use crate::plant::{Drive, Friction, PlantConfig, Sensor};
use rtarm_core::actuator::DcMotor;
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;

/// The plant configuration for a serial arm: the actuators' Coulomb and
/// viscous friction (which no law models), 16-bit encoders and 10⁻³ rad/s
/// velocity noise; with `motors`, the DC motors (rotor inertia, viscous and
/// gearbox friction) with `back_emf` (k_t²/R at the joint) as viscous
/// damping behind a voltage amplifier (seed 000 eq. 3.1–3.5; zero for a
/// torque drive).
pub fn serial_arm_config<const N: usize>(
    arm: &ArmModel<N>,
    motors: Option<&[DcMotor; N]>,
    back_emf: &JointVector<N>,
    seed: u64,
) -> PlantConfig<N> {
    let mut config = PlantConfig::<N>::default();
    for i in 0..N {
        config.friction[i] = Friction {
            smoothing: 0.01,
            ..Friction::from_actuator(&arm.actuators[i])
        };
        config.friction[i].viscous += back_emf[i];
    }
    config.drives = motors.map(|m| m.map(|m| Drive::new(m, f64::INFINITY)));
    config.sensors = [Sensor {
        resolution: 2.0 * core::f64::consts::PI / 65536.0,
        position_noise: 0.0,
        velocity_noise: 1e-3,
    }; N];
    config.seed = seed;
    config
}

/// What the Delta's model lacks, as the reproduction's plant carries it:
/// the gear reducer's friction per joint (Coulomb with a Stribeck peak,
/// viscous, load-dependent) and a motor encoder of 2048 counts per turn
/// behind the belt of ratio `gear`, with filtered velocity noise.
pub fn delta_gear_friction_and_sensor(gear: f64) -> (Friction, Sensor) {
    let friction = Friction {
        coulomb: 0.25,
        stiction: 0.32,
        stribeck_velocity: 0.1,
        viscous: 0.06,
        load: 0.05,
        smoothing: 0.05,
    };
    let sensor = Sensor {
        resolution: 2.0 * core::f64::consts::PI / (2048.0 * gear.abs()),
        position_noise: 0.0,
        velocity_noise: 0.02,
    };
    (friction, sensor)
}
