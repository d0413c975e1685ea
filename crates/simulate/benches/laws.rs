//! ns per control cycle of every law on each shipped arm and its share of a
//! 1 ms period, as JSON lines
//! {"name":..,"arm":..,"ns_per_cycle":..,"share_of_1ms":..} (share in %). The law only (the plant is not
//! timed): the references and measured states are precomputed along a
//! trajectory, and the law runs over them in a loop.
//!
//! Then, for passivity + ILC, whole repetitions (the cycles and the update
//! between repetitions), per cycle, without and with the guard (its work
//! is between repetitions), side by side in one run.
//!
//! Run: cargo bench -p rtarm-simulate --bench laws

use std::hint::black_box;
use std::time::Instant;

use rtarm_config::load_arm;
use rtarm_config::setup::{self, ControlSpec, GainChoice, Setup, SetupTask};
use rtarm_core::control::{ControlLaw, Reference, SchemeKind, State};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::{GuardConfig, IlcControl, IlcGuard, IlcMemory, Learning, LearningLaw};
use rtarm_core::linalg::JointVector;
use rtarm_core::trajectory::{Quintic, Trajectory};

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

/// Best of 20 of: the repetitions of `law` over `data` (one sample each),
/// each ended by `end`, in ns per cycle.
fn time_repetitions<const N: usize, L: ControlLaw<N>, D: Dynamics<N>>(
    law: &mut L,
    model: &D,
    data: &[(Reference<N>, State<N>)],
    mut end: impl FnMut(&mut L),
) -> f64 {
    let (rounds, repetitions) = (20, 5);
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let start = Instant::now();
        for _ in 0..repetitions {
            for (r, s) in data {
                black_box(law.torque(model, black_box(r), black_box(s), 1e-3));
            }
            end(law);
        }
        best = best.min(start.elapsed().as_nanos() as f64 / (repetitions * data.len()) as f64);
    }
    best
}

/// `ns` as a share of a 1 ms period, in %.
fn share(ns: f64) -> f64 {
    ns / 1e6 * 100.0
}

/// Every law on the arm, built by the setup stage at ω = 80 rad/s about
/// the arm's home; then passivity plus P-type ILC.
struct Bench<'a>(&'a str);

impl SetupTask for Bench<'_> {
    type Output = ();

    fn run<const N: usize, D>(self, setup: Setup<N, D>)
    where
        D: Dynamics<N> + Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static,
    {
        let (arm, model) = (self.0, &setup.model);
        let data = inputs(setup.home);
        let mut law = setup.law.law;
        let ns = time_law(&mut law, model, &data);
        println!(
            "{{\"name\":\"{}\",\"arm\":\"{arm}\",\"ns_per_cycle\":{ns:.1},\"share_of_1ms\":{:.4}}}",
            setup.scheme,
            share(ns)
        );
        if setup.scheme != SchemeKind::PassivityBased {
            return;
        }
        // ILC on top (P-type with lead, seed 000), the base law being passivity.
        let mut storage = vec![0.0; IlcMemory::required_len(N, SAMPLES)];
        let Ok(memory) = IlcMemory::new(&mut storage, N, SAMPLES) else {
            return;
        };
        let Ok(mut ilc) = IlcControl::new(law, Learning::new(LearningLaw::phase_lead(4.5, 10)), memory)
        else {
            return;
        };
        let ns = time_law(&mut ilc, model, &data);
        println!(
            "{{\"name\":\"passivity+ilc\",\"arm\":\"{arm}\",\"ns_per_cycle\":{ns:.1},\"share_of_1ms\":{:.4}}}",
            share(ns)
        );
        let Ok(mut guard) = IlcGuard::new(
            vec![0.0; IlcGuard::required_len(N, SAMPLES)],
            N,
            SAMPLES,
            GuardConfig::default(),
        ) else {
            return;
        };
        let plain = time_repetitions(&mut ilc, model, &data, |c| {
            black_box(c.end_iteration());
        });
        let guarded = time_repetitions(&mut ilc, model, &data, |c| {
            black_box(c.end_iteration_guarded(&mut guard));
        });
        for (name, ns) in [
            ("passivity+ilc repetitions", plain),
            ("passivity+ilc+guard repetitions", guarded),
        ] {
            println!(
                "{{\"name\":\"{name}\",\"arm\":\"{arm}\",\"ns_per_cycle\":{ns:.1},\"share_of_1ms\":{:.4}}}",
                share(ns)
            );
        }
        println!(
            "{{\"name\":\"guard/plain\",\"arm\":\"{arm}\",\"ratio\":{:.3}}}",
            guarded / plain
        );
    }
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
        for scheme in SchemeKind::ALL {
            let spec = ControlSpec {
                gains: GainChoice::Bandwidth {
                    omega: 80.0,
                    from: "the benchmark".into(),
                },
                torque_limit: Some(vec![f64::INFINITY]),
                ..ControlSpec::new(scheme, 1e-3)
            };
            if let Err(e) = setup::build(&file, &spec, Bench(name)) {
                eprintln!("{name} {scheme}: {e}");
            }
        }
    }
}
