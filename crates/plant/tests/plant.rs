//! The plant and the closed-loop runner.
#![allow(clippy::field_reassign_with_default)] // Configs read best as "default, then the one change".

use rtarm_core::control::{
    ComputedTorque, IndependentJoint, PassivityBased, PdGains, Pid, State, TorqueLimits,
};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::{Convergence, IlcControl, IlcMemory, Learning, LearningLaw, QFilter};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::{Quintic, Trajectory, khosla_t1};
use rtarm_plant::{Friction, Plant, PlantConfig, RunOptions, Sensor, mismatch, run};

type V3 = JointVector<3>;

fn arm() -> ArmModel<3> {
    rtarm_tests::three_link_arm()
}

fn energy(arm: &ArmModel<3>, s: &State<3>) -> f64 {
    arm.kinetic_energy(&s.q, &s.qd) + arm.potential_energy(&s.q)
}

#[test]
fn unforced_frictionless_arm_conserves_energy() {
    let model = arm();
    let mut plant = Plant::new(model, PlantConfig::default());
    let start = State {
        q: V3::new(0.1, 0.5, -0.3),
        qd: V3::new(1.0, -0.5, 2.0),
    };
    plant.reset(start);
    let e0 = energy(&model, &start);
    // Zero joint torque: the arm swings freely under gravity for 1 s.
    for _ in 0..500 {
        plant.step(&V3::zeros(), 0.002).unwrap();
    }
    let e1 = energy(&model, plant.state());
    assert!((e1 - e0).abs() < 1e-8 * e0.abs().max(1.0), "{e0} → {e1}");
    assert!((plant.time() - 1.0).abs() < 1e-12);
    assert!((plant.state().q - start.q).norm() > 0.1, "it moved");
}

#[test]
fn friction_dissipates_and_has_a_stribeck_peak() {
    let f = Friction {
        coulomb: 1.0,
        stiction: 1.5,
        stribeck_velocity: 0.1,
        viscous: 0.2,
        load: 0.05,
        smoothing: 1e-3,
    };
    // Near rest (but past the smoothing) the static level; fast, Coulomb + viscous.
    assert!((f.torque(0.01, 0.0) - 1.5).abs() < 0.01);
    assert!((f.torque(2.0, 0.0) - (1.0 + 0.4)).abs() < 1e-9);
    assert!((f.torque(-2.0, 10.0) + (1.0 + 0.5 + 0.4)).abs() < 1e-9);
    assert_eq!(f.torque(0.0, 5.0), 0.0);

    let model = arm();
    let mut config = PlantConfig::default();
    config.friction = [Friction { smoothing: 0.05, ..f }; 3];
    let mut plant = Plant::new(model, config);
    let start = State {
        q: V3::new(0.1, 0.5, -0.3),
        qd: V3::new(1.0, -0.5, 2.0),
    };
    plant.reset(start);
    let mut last = energy(&model, &start);
    for _ in 0..50 {
        plant.step(&V3::zeros(), 0.002).unwrap();
        let e = energy(&model, plant.state());
        assert!(e <= last + 1e-9, "friction never adds energy");
        last = e;
    }
}

#[test]
fn sub_steps_converge() {
    let model = arm();
    let start = State {
        q: V3::new(0.1, 0.5, -0.3),
        qd: V3::new(1.0, -0.5, 2.0),
    };
    let mut coarse = Plant::new(model, PlantConfig::default());
    let mut fine = Plant::new(
        model,
        PlantConfig {
            max_substep: 1e-5,
            ..PlantConfig::default()
        },
    );
    coarse.reset(start);
    fine.reset(start);
    for k in 0..20 {
        let tau = V3::new(1.0, -2.0, 0.5) * (k as f64 * 0.25).sin();
        coarse.step(&tau, 0.005).unwrap();
        fine.step(&tau, 0.005).unwrap();
    }
    assert!((coarse.state().q - fine.state().q).norm() < 1e-9);
    assert!((coarse.state().q - start.q).norm() > 1e-3, "it moved");
}

#[test]
fn sensors_quantise_add_seeded_noise_and_delay() {
    let model = arm();
    let mut config = PlantConfig::<3>::default();
    config.sensors = [Sensor::encoder(4096.0); 3];
    config.delay = 1;
    let mut plant = Plant::new(model, config);
    plant.reset(State::at_rest(V3::new(0.3, 0.2, 0.1)));
    let before = plant.measure();
    let quantum = 2.0 * core::f64::consts::PI / 4096.0;
    for i in 0..3 {
        let counts = before.q[i] / quantum;
        assert!((counts - counts.round()).abs() < 1e-9);
        assert!((before.q[i] - [0.3, 0.2, 0.1][i]).abs() <= quantum / 2.0 + 1e-15);
    }
    plant.step(&V3::zeros(), 0.002).unwrap();
    // One sample of delay: the controller still sees the reading before the step.
    assert_eq!(plant.measure(), before);
    plant.step(&V3::zeros(), 0.002).unwrap();
    assert_ne!(plant.measure(), before);

    let mut noisy = PlantConfig::<3>::default();
    noisy.sensors = [Sensor {
        resolution: 0.0,
        position_noise: 1e-3,
        velocity_noise: 1e-2,
    }; 3];
    let mut a = Plant::new(model, noisy);
    let mut b = Plant::new(model, noisy);
    a.reset(State::at_rest(V3::zeros()));
    b.reset(State::at_rest(V3::zeros()));
    a.step(&V3::zeros(), 0.002).unwrap();
    b.step(&V3::zeros(), 0.002).unwrap();
    assert_eq!(a.measure(), b.measure(), "same seed, same noise");
    assert_ne!(a.measure().q, a.state().q);
}

#[test]
fn mismatch_scales_the_mass_matrix() {
    let model = arm();
    let heavy = mismatch::scale_link_mass(&model, 1.2);
    let q = V3::new(0.3, 0.2, -0.5);
    assert!((heavy.mass_matrix(&q) - model.mass_matrix(&q) * 1.2).norm() < 1e-12);
    assert!((heavy.gravity(&q) - model.gravity(&q) * 1.2).norm() < 1e-12);
    let stiffer = mismatch::scale_link_inertia(&model, 1.2);
    assert_eq!(stiffer.gravity(&q), model.gravity(&q));
    assert!(stiffer.mass_matrix(&q)[(0, 0)] > model.mass_matrix(&q)[(0, 0)]);
    let loaded = mismatch::add_payload(&model, 1.0);
    assert!(loaded.gravity(&q).norm() > model.gravity(&q).norm());
}

#[test]
fn computed_torque_beats_independent_joint_on_t1() {
    // Seed 003 §5.1: on T1 (only joint 2 moves) CT tracks better than IJC.
    let model = arm();
    let home = V3::new(0.0, 0.3, -0.6);
    let t1 = khosla_t1(home, 1.0, 2.0).unwrap();
    let gains = PdGains::critically_damped(15.0);
    let mut config = PlantConfig::<3>::default();
    config.sensors = [Sensor::encoder(65536.0); 3];
    let mut plant = Plant::new(model, config);
    let mut ct = ComputedTorque::new(gains, TorqueLimits::unlimited());
    let mut ijc = IndependentJoint::new(&model, &home, gains, TorqueLimits::unlimited());
    let r_ct = run_once(&mut ct, &model, &mut plant, &t1, 0.002);
    let r_ijc = run_once(&mut ijc, &model, &mut plant, &t1, 0.002);
    assert_eq!(r_ct.samples, 1001);
    assert!(r_ct.failure.is_none() && r_ijc.failure.is_none());
    println!("T1 max error CT {:?} IJC {:?}", r_ct.max_error, r_ijc.max_error);
    for j in 0..3 {
        assert!(r_ct.max_error[j] < r_ijc.max_error[j], "joint {j}");
    }
    assert!(r_ct.max_error[1] < 0.2 * r_ijc.max_error[1]);
}

/// One run from the reference's start, without an error bound.
fn run_once<L, D, T>(
    law: &mut L,
    model: &ArmModel<3>,
    plant: &mut Plant<3, D>,
    trajectory: &T,
    period: f64,
) -> rtarm_plant::RunResult<3>
where
    L: rtarm_core::control::ControlLaw<3>,
    D: rtarm_core::dynamics::Dynamics<3>,
    T: rtarm_core::trajectory::Trajectory<3>,
{
    let options = RunOptions {
        error_bound: f64::INFINITY,
        ..RunOptions::new(period)
    };
    run(law, model, plant, trajectory, &options, 1)
}

#[test]
fn computed_torque_stays_stable_with_twenty_percent_inertia_error() {
    let model = arm();
    let home = V3::new(0.0, 0.3, -0.6);
    let t1 = khosla_t1(home, 1.0, 2.0).unwrap();
    let gains = PdGains::critically_damped(15.0);
    for factor in [0.8, 1.2] {
        let truth = mismatch::scale_link_mass(&model, factor);
        let mut plant = Plant::new(truth, PlantConfig::default());
        let mut ct = ComputedTorque::new(gains, TorqueLimits::unlimited());
        let r = run_once(&mut ct, &model, &mut plant, &t1, 0.002);
        assert!(r.failure.is_none());
        assert!(r.max_error.max() < 0.05, "{factor}: {:?}", r.max_error);
    }
}

#[test]
fn ilc_on_passivity_learns_the_unmodelled_friction_and_a_huge_gain_diverges() {
    let model = arm();
    let start = V3::new(0.0, 0.3, -0.6);
    let traj = Quintic::new(start, start + V3::new(0.5, -0.4, 0.6), 0.6).unwrap();
    let mut config = PlantConfig::<3>::default();
    config.friction = [Friction {
        stribeck_velocity: 0.05,
        stiction: 2.5,
        smoothing: 0.02,
        ..Friction::coulomb_viscous(2.0, 0.5)
    }; 3];
    let period = 0.002;
    let samples = (traj.duration() / period).round() as usize + 1;
    // K_D = 40 would already be unstable at 2 ms on the light third joint.
    let gains = PdGains::new(V3::repeat(1000.0), V3::repeat(10.0));

    let mut storage = vec![0.0; IlcMemory::required_len(3, samples)];
    let memory = IlcMemory::new(&mut storage, 3, samples).unwrap();
    let law = PassivityBased::new(gains, TorqueLimits::unlimited());
    // Without the zero-phase Q-filter these gains learn for a few
    // iterations and then diverge slowly.
    let learning = Learning::new(LearningLaw::phase_lead(300.0, 10))
        .with_filter(QFilter::ForwardBackward { alpha: 0.95 });
    let mut ilc = IlcControl::new(law, learning, memory).unwrap();
    let mut plant = Plant::new(model, config);
    let mut history = Vec::new();
    for _ in 0..8 {
        let r = run_once(&mut ilc, &model, &mut plant, &traj, period);
        let report = ilc.end_iteration();
        assert_eq!(report.samples, samples);
        history.push(r.system_rmse);
    }
    println!("passivity + ILC system RMSE: {history:?}");
    assert!(history[7] < 0.25 * history[0], "{history:?}");
    assert_ne!(ilc.memory().convergence(), Convergence::Diverging);

    let mut storage = vec![0.0; IlcMemory::required_len(3, samples)];
    let memory = IlcMemory::new(&mut storage, 3, samples).unwrap();
    let pd = Pid::pd(
        V3::repeat(1000.0),
        V3::repeat(10.0),
        TorqueLimits::new(V3::repeat(500.0)),
    );
    let mut wild = IlcControl::new(pd, Learning::new(LearningLaw::phase_lead(20_000.0, 0)), memory).unwrap();
    let mut verdicts = Vec::new();
    for _ in 0..5 {
        let r = run_once(&mut wild, &model, &mut plant, &traj, period);
        verdicts.push((wild.end_iteration().convergence, r.system_rmse));
    }
    println!("huge gain: {verdicts:?}");
    assert!(
        verdicts.iter().any(|(c, _)| *c == Convergence::Diverging),
        "{verdicts:?}"
    );
}

#[test]
fn runner_counts_saturation() {
    let model = arm();
    let start = V3::new(0.0, 0.3, -0.6);
    let traj = Quintic::new(start, start + V3::new(0.8, -0.6, 0.9), 1.0).unwrap();
    let mut plant = Plant::new(model, PlantConfig::default());
    let mut ct = ComputedTorque::new(
        PdGains::critically_damped(15.0),
        TorqueLimits::new(V3::repeat(5.0)),
    );
    let r = run_once(&mut ct, &model, &mut plant, &traj, 0.001);
    assert!(r.saturated_cycles > 0);
    assert!(traj.duration() > 0.0);
}
