//! ns per control cycle of every law on each shipped arm, as JSON lines
//! {"name":..,"arm":..,"ns_per_cycle":..}. The law only (the plant is not
//! timed): the references and measured states are precomputed along a
//! trajectory, and the law runs over them in a loop.
//!
//! Run: cargo bench -p rtarm-sim --bench laws

use std::hint::black_box;
use std::time::Instant;

use rtarm_config::{AnyArm, load_arm};
use rtarm_core::control::{ControlLaw, Reference, State, TorqueLimits};
use rtarm_core::customized::{self, Selected};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::{IlcControl, IlcMemory, Learning, LearningLaw};
use rtarm_core::linalg::JointVector;
use rtarm_core::trajectory::{Quintic, Trajectory};
use rtarm_sim::experiments::simulate::{SCHEMES, build_scheme, default_gains};

const SAMPLES: usize = 1000;

fn inputs<const N: usize>(home: JointVector<N>) -> Vec<(Reference<N>, State<N>)> {
    let end = home + JointVector::<N>::repeat(0.3);
    let traj = Quintic::new(home, end, 1.0).expect("valid quintic");
    (0..SAMPLES)
        .map(|k| {
            let r = traj.sample(k as f64 * 1e-3);
            let s = State {
                q: r.q + JointVector::<N>::repeat(1e-3),
                qd: r.qd * 0.98,
            };
            (r, s)
        })
        .collect()
}

fn time_law<const N: usize, L: ControlLaw<N>, D: Dynamics<N>>(
    law: &mut L,
    model: &D,
    data: &[(Reference<N>, State<N>)],
) -> f64 {
    let rounds = 20;
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        law.reset();
        let start = Instant::now();
        for (r, s) in data {
            black_box(law.torque(model, black_box(r), black_box(s), 1e-3));
        }
        best = best.min(start.elapsed().as_nanos() as f64 / data.len() as f64);
    }
    best
}

fn bench_arm<const N: usize, D: Dynamics<N>>(arm: &str, model: &D, home: JointVector<N>) {
    let data = inputs(home);
    for scheme in SCHEMES {
        let gains = default_gains(scheme, model, &home, &JointVector::zeros(), 80.0);
        let Some(mut law) = build_scheme(scheme, &gains, model, &home, TorqueLimits::unlimited()) else {
            continue;
        };
        let ns = time_law(&mut law, model, &data);
        println!("{{\"name\":\"{scheme}\",\"arm\":\"{arm}\",\"ns_per_cycle\":{ns:.1}}}");
    }
    // ILC on top (P-type with lead, seed 000), the base law being passivity.
    let gains = default_gains("passivity", model, &home, &JointVector::zeros(), 80.0);
    let Some(base) = build_scheme("passivity", &gains, model, &home, TorqueLimits::unlimited()) else {
        return;
    };
    let mut storage = vec![0.0; IlcMemory::required_len(N, SAMPLES)];
    let Ok(memory) = IlcMemory::new(&mut storage, N, SAMPLES) else {
        return;
    };
    let Ok(mut ilc) = IlcControl::new(base, Learning::new(LearningLaw::phase_lead(4.5, 10)), memory) else {
        return;
    };
    let ns = time_law(&mut ilc, model, &data);
    println!("{{\"name\":\"passivity+ilc\",\"arm\":\"{arm}\",\"ns_per_cycle\":{ns:.1}}}");
}

fn main() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/arms");
    for name in ["puma560", "cmu-ddarm2", "palletizer", "delta-isir88"] {
        let path = format!("{dir}/{name}.toml");
        let file = match load_arm(path.as_ref()) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("{path}: {e}");
                continue;
            }
        };
        match &file.model {
            AnyArm::Serial3(m) => bench_arm(
                name,
                &Selected::new(m, customized::select3(m)),
                JointVector::zeros(),
            ),
            AnyArm::Serial6(m) => bench_arm(
                name,
                &Selected::new(m, customized::select6(m)),
                JointVector::<6>::from_column_slice(&[0.0, 0.6, 0.5, 0.0, 0.6, 0.0]),
            ),
            AnyArm::Delta(m) => {
                let home = m
                    .inverse_kinematics(&rtarm_core::linalg::Vec3::new(0.0, 0.0, -0.43))
                    .unwrap_or_else(|_| JointVector::repeat(0.5));
                bench_arm(name, m, home)
            }
            _ => eprintln!("{name}: no benchmark for {} joints", file.model.dof()),
        }
    }
}
