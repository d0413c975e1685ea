//! Zero allocations per control cycle, for every law, ILC, the
//! trajectories, the metrics and the plant, counted by a global allocator.
#![allow(clippy::field_reassign_with_default)]

use core::f64::consts::FRAC_PI_2;

use rtarm_core::control::{
    ComputedTorque, ControlLaw, Evaluation, Feedforward, FeedforwardDynamics, IndependentJoint,
    PassivityBased, PdFeedforward, PdGains, Pid, ReducedComputedTorque, ReducedFeedforward, Scheme,
    TorqueLimits,
};
use rtarm_core::ilc::{IlcControl, IlcMemory, Learning, LearningLaw, QFilter};
use rtarm_core::linalg::{JointVector, Mat3, Vec3};
use rtarm_core::metrics::TrackingMetrics;
use rtarm_core::model::{ArmModel, DhParameters, Link, SerialChain};
use rtarm_core::trajectory::{
    CartesianTrajectory, InverseKinematics, Quintic, SCurve, SemiEllipseCycle, Trajectory, Trapezoidal,
    khosla_t1,
};
use rtarm_plant::{Friction, Plant, PlantConfig, Sensor};

use rtarm_tests::counting::{Counting, allocations};

#[global_allocator]
static GLOBAL: Counting = Counting;

type V3 = JointVector<3>;

fn arm() -> ArmModel<3> {
    let dh = [
        DhParameters::revolute(0.0, FRAC_PI_2, 0.3, 0.0),
        DhParameters::revolute(0.4, 0.0, 0.0, 0.0),
        DhParameters::revolute(0.3, 0.0, 0.0, 0.0),
    ];
    let inertia = Mat3::new(0.05, 0.001, 0.0, 0.001, 0.04, 0.002, 0.0, 0.002, 0.03);
    let link = Link::new(3.0, Vec3::new(-0.1, 0.01, 0.0), inertia).unwrap();
    ArmModel::rigid(SerialChain::from_standard_dh(
        &dh,
        &[link; 3],
        Vec3::new(0.0, 0.0, -9.81),
    ))
}

struct Identity;
impl InverseKinematics<3> for Identity {
    fn inverse_kinematics(&self, p: &Vec3) -> Option<V3> {
        Some(V3::new(p.x, p.y, p.z))
    }
}

/// Runs `cycles` closed-loop cycles of `law` against a noisy, quantised,
/// delayed plant with friction and returns the allocations they made.
fn count_cycles<L: ControlLaw<3>, T: Trajectory<3>>(law: &mut L, trajectory: &T, cycles: usize) -> u64 {
    let model = arm();
    let mut config = PlantConfig::<3>::default();
    config.friction = [Friction::coulomb_viscous(0.5, 0.1); 3];
    config.sensors = [Sensor {
        resolution: 1e-5,
        position_noise: 1e-5,
        velocity_noise: 1e-4,
    }; 3];
    config.delay = 1;
    let mut plant = Plant::new(model, config);
    let mut metrics = TrackingMetrics::<3>::new();
    let period = 0.001;
    let mut cycle = |k: usize, plant: &mut Plant<3, ArmModel<3>>, metrics: &mut TrackingMetrics<3>| {
        let r = trajectory.sample(k as f64 * period);
        let y = plant.measure();
        let c = law.torque(&model, &r, &y, period);
        metrics.update_with(&r.q, &y.q);
        plant.step(&c.torque, period).unwrap();
    };
    cycle(0, &mut plant, &mut metrics);
    let before = allocations();
    for k in 1..=cycles {
        cycle(k, &mut plant, &mut metrics);
    }
    let n = allocations() - before;
    assert!(metrics.system_rmse().is_finite());
    n
}

#[test]
fn no_law_allocates_in_the_cycle() {
    // The counter counts.
    let before = allocations();
    let probe = vec![1u8; 16];
    assert_eq!(allocations() - before, 1);
    drop(probe);

    let model = arm();
    let home = V3::new(0.0, 0.3, -0.6);
    let gains = PdGains::critically_damped(20.0);
    let torque_gains = PdGains::uniform(400.0, 10.0);
    let limits = TorqueLimits::new(V3::repeat(200.0));
    let t1 = khosla_t1(home, 0.5, 1.0).unwrap();
    let laws = [
        Scheme::IndependentJoint(IndependentJoint::new(&model, &home, gains, limits)),
        Scheme::ComputedTorque(ComputedTorque::new(gains, limits)),
        Scheme::ReducedComputedTorque(ReducedComputedTorque::new(gains, limits)),
        Scheme::FeedforwardDynamics(FeedforwardDynamics::new(&model, &home, gains, limits)),
        Scheme::ReducedFeedforward(ReducedFeedforward::new(&model, &home, gains, limits)),
        Scheme::Feedforward(Feedforward::new(Evaluation::Measured, limits)),
        Scheme::Pid(Pid::palletizer(limits)),
        Scheme::PassivityBased(PassivityBased::new(torque_gains, limits)),
        Scheme::PdFeedforward(PdFeedforward::new(torque_gains, limits)),
    ];
    for mut law in laws {
        let n = count_cycles(&mut law, &t1, 500);
        assert_eq!(n, 0, "{} allocated {n} times in 500 cycles", law.name());
    }

    // ILC on top, through an iteration boundary, with a Q-filter.
    let samples = 600;
    let mut storage = vec![0.0; IlcMemory::required_len(3, samples)];
    let memory = IlcMemory::new(&mut storage, 3, samples).unwrap();
    let learning =
        Learning::new(LearningLaw::phase_lead(4.5, 10)).with_filter(QFilter::MovingAverage { half_width: 3 });
    let mut ilc = IlcControl::new(PassivityBased::new(torque_gains, limits), learning, memory).unwrap();
    let n = count_cycles(&mut ilc, &t1, 500);
    let before = allocations();
    ilc.end_iteration();
    let boundary = allocations() - before;
    let n2 = count_cycles(&mut ilc, &t1, 500);
    assert_eq!((n, boundary, n2), (0, 0, 0));

    // The other trajectories, sampled on their own.
    let s = SCurve::new(
        home,
        home + V3::repeat(0.5),
        V3::repeat(1.0),
        V3::repeat(4.0),
        V3::repeat(40.0),
    )
    .unwrap();
    let tr = Trapezoidal::new(home, home + V3::repeat(0.5), V3::repeat(1.0), V3::repeat(4.0)).unwrap();
    let q = Quintic::new(home, home + V3::repeat(0.5), 1.0).unwrap();
    let cart = CartesianTrajectory::new(Identity, SemiEllipseCycle::seed_001(), 1e-2).unwrap();
    let before = allocations();
    let mut sum = 0.0;
    for k in 0..1000 {
        let t = k as f64 * 1e-3;
        sum += s.sample(t).q[0] + tr.sample(t).q[0] + q.sample(t).q[0] + cart.sample(t).q[0];
    }
    assert_eq!(allocations() - before, 0);
    assert!(sum.is_finite());
}
