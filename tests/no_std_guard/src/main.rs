//! A bare-metal binary that links rtarm-core's dynamics (a 6-joint serial
//! arm and the Delta) with no allocator.
//!
//! There is deliberately no `#[global_allocator]` and no `extern crate
//! alloc`: linking fails as soon as anything in rtarm-core's dependency
//! graph needs `alloc`, and compiling fails if it needs `std`.
#![no_std]
#![no_main]

use core::hint::black_box;
use core::panic::PanicInfo;

use rtarm_core::delta::{DeltaModel, DeltaParameters};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::{JointVector, Mat3, Vec3};
use rtarm_core::model::{ArmModel, DhParameters, Link, SerialChain};

/// A 6-joint arm shaped like the PUMA 560 (standard DH).
fn arm() -> Option<ArmModel<6>> {
    let half_pi = core::f64::consts::FRAC_PI_2;
    let dh = [
        DhParameters::revolute(0.0, half_pi, 0.0, 0.0),
        DhParameters::revolute(0.4318, 0.0, 0.0, 0.0),
        DhParameters::revolute(0.0203, -half_pi, 0.15005, 0.0),
        DhParameters::revolute(0.0, half_pi, 0.4318, 0.0),
        DhParameters::revolute(0.0, -half_pi, 0.0, 0.0),
        DhParameters::revolute(0.0, 0.0, 0.0, 0.0),
    ];
    let link = Link::new(
        2.0,
        Vec3::new(0.0, 0.01, 0.05),
        Mat3::from_diagonal(&Vec3::new(0.02, 0.03, 0.025)),
    )
    .ok()?;
    let chain = SerialChain::from_standard_dh(&dh, &[link; 6], Vec3::new(0.0, 0.0, -9.81));
    let mut model = ArmModel::rigid(chain);
    for a in model.actuators.iter_mut() {
        a.gear_ratio = 60.0;
        a.rotor_inertia = 2e-4;
    }
    Some(model)
}

/// Entry point: evaluates every dynamics term once.
#[unsafe(no_mangle)]
pub extern "C" fn _start() -> ! {
    if let Some(model) = arm() {
        let arm = black_box(model);
        let q = black_box(JointVector::<6>::from_element(0.3));
        let qd = black_box(JointVector::<6>::from_element(-0.5));
        let qdd = black_box(JointVector::<6>::from_element(1.0));
        let tau = arm.inverse_dynamics(&q, &qd, &qdd);
        black_box(tau);
        black_box(arm.mass_matrix(&q));
        black_box(arm.bias(&q, &qd));
        black_box(arm.gravity(&q));
        black_box(arm.forward_dynamics(&q, &qd, &tau).ok());
        black_box(arm.kinetic_energy(&q, &qd) + arm.potential_energy(&q));
        black_box(arm.friction(&qd));
    }
    if let Ok(delta) = DeltaModel::new(black_box(DeltaParameters::isir88())) {
        let q = black_box(JointVector::<3>::from_element(0.6));
        let qd = black_box(JointVector::<3>::from_element(0.2));
        let tau = delta.inverse_dynamics(&q, &qd, &qd);
        black_box(delta.forward_dynamics(&q, &qd, &tau).ok());
        black_box(delta.mass_matrix(&q));
    }
    loop {
        core::hint::spin_loop();
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
