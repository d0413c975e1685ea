//! Generic vs customized dynamics, side by side, on every shipped serial
//! arm: inverse dynamics, M, h, g and forward dynamics.
//!
//! `cargo bench -p rtarm-codegen` prints one JSON line per measurement,
//! `{"name":..,"implementation":..,"arm":..,"ns_per_call":..}` (median of
//! several runs over a fixed set of random states), and a table with the
//! speed-ups on stderr.

use std::hint::black_box;
use std::time::Instant;

use rtarm_config::AnyArm;
use rtarm_core::customized;
use rtarm_core::model::ArmModel;
use rtarm_core::{Dynamics, JointVector};

const STATES: usize = 256;
const RUNS: usize = 9;
const TARGET_NS_PER_RUN: f64 = 40e6;

struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Median ns per call of `f(state index)` over `RUNS` runs.
fn median_ns(mut f: impl FnMut(usize)) -> f64 {
    let start = Instant::now();
    let mut calls = 0;
    while start.elapsed().as_secs_f64() < 0.01 {
        f(calls % STATES);
        calls += 1;
    }
    let per_call = 0.01e9 / calls as f64;
    let n = ((TARGET_NS_PER_RUN / per_call) as usize).max(STATES);
    let mut runs: Vec<f64> = (0..RUNS)
        .map(|_| {
            let t = Instant::now();
            for i in 0..n {
                f(i % STATES);
            }
            t.elapsed().as_nanos() as f64 / n as f64
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    runs[RUNS / 2]
}

type States<const N: usize> = Vec<[JointVector<N>; 3]>;

fn bench_one<const N: usize>(
    arm: &str,
    which: &str,
    d: &impl Dynamics<N>,
    states: &States<N>,
) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let mut record = |name: &str, ns: f64| {
        println!(r#"{{"name":"{name}","implementation":"{which}","arm":"{arm}","ns_per_call":{ns:.1}}}"#);
        out.push((name.to_string(), ns));
    };
    let s = |i: usize| black_box(&states[i]);
    record(
        "inverse_dynamics",
        median_ns(|i| {
            let [q, qd, qdd] = s(i);
            black_box(d.inverse_dynamics(q, qd, qdd));
        }),
    );
    record(
        "mass_matrix",
        median_ns(|i| {
            black_box(d.mass_matrix(&s(i)[0]));
        }),
    );
    record(
        "bias",
        median_ns(|i| {
            let [q, qd, _] = s(i);
            black_box(d.bias(q, qd));
        }),
    );
    record(
        "gravity",
        median_ns(|i| {
            black_box(d.gravity(&s(i)[0]));
        }),
    );
    record(
        "forward_dynamics",
        median_ns(|i| {
            // The third vector is used as the torque here.
            let [q, qd, tau] = s(i);
            let _ = black_box(d.forward_dynamics(q, qd, tau));
        }),
    );
    out
}

fn bench<const N: usize, C: Dynamics<N>>(arm: &str, model: &ArmModel<N>, custom: Option<C>) {
    let Some(custom) = custom else {
        eprintln!("{arm}: no customized code; skipped");
        return;
    };
    let mut rng = Rng(1);
    let states: States<N> = (0..STATES)
        .map(|_| {
            let q = JointVector::<N>::from_fn(|_, _| rng.uniform(-1.5, 1.5));
            let qd = JointVector::<N>::from_fn(|_, _| rng.uniform(-2.0, 2.0));
            let qdd = JointVector::<N>::from_fn(|_, _| rng.uniform(-5.0, 5.0));
            let tau = model.inverse_dynamics(&q, &qd, &qdd);
            [q, qd, tau]
        })
        .collect();
    let generic = bench_one(arm, "generic", model, &states);
    let customized = bench_one(arm, "customized", &custom, &states);
    for ((name, g), (_, c)) in generic.iter().zip(&customized) {
        eprintln!(
            "{arm:>12} {name:<18} generic {g:>8.1} ns  customized {c:>8.1} ns  speed-up {:>5.2}x",
            g / c
        );
    }
}

fn main() {
    let root = rtarm_codegen::workspace_root();
    let arms = rtarm_codegen::shipped_arms(&root).unwrap_or_else(|e| panic!("{e}"));
    for a in &arms {
        let name = a.stem.as_str();
        match &a.file.model {
            AnyArm::Serial1(m) => bench(name, m, customized::select1(m)),
            AnyArm::Serial2(m) => bench(name, m, customized::select2(m)),
            AnyArm::Serial3(m) => bench(name, m, customized::select3(m)),
            AnyArm::Serial4(m) => bench(name, m, customized::select4(m)),
            AnyArm::Serial5(m) => bench(name, m, customized::select5(m)),
            AnyArm::Serial6(m) => bench(name, m, customized::select6(m)),
            AnyArm::Serial7(m) => bench(name, m, customized::select7(m)),
            AnyArm::Delta(_) => {}
        }
    }
}
