//! Nanoseconds per call of the dynamics on every shipped arm: inverse
//! dynamics τ(q, q̇, q̈), the mass matrix M(q), the bias h(q, q̇), gravity
//! g(q) and forward dynamics q̈(q, q̇, τ); the generic RNEA/CRBA and, side by
//! side in the same run, the customized (generated) code where it serves the
//! arm.
//!
//! ```text
//! cargo bench -p rtarm-tests --bench dynamics            # table
//! cargo bench -p rtarm-tests --bench dynamics -- --json  # JSON lines
//! ```
//!
//! JSON lines: `{"name":"inverse_dynamics/customized","arm":"PUMA 560","ns_per_call":85.1}`
//! (`name` is function/implementation).
//!
//! Method: 64 random states within the joint limits are cycled through so
//! no input is constant; inputs and results pass through
//! `std::hint::black_box`. The iteration count is calibrated so one run
//! takes ≥ 20 ms; the figure is the median of 11 runs. Target (issue 2):
//! inverse dynamics of a 6-DOF arm well under 1 µs.

use std::hint::black_box;
use std::time::{Duration, Instant};

use rtarm_core::linalg::JointVector;
use rtarm_core::{Dynamics, Implementation};
use rtarm_tests::{ModelCheck, State, TestArm, on_model, shipped_arms};

const STATES: usize = 64;
const RUNS: usize = 11;
const RUN_TIME: Duration = Duration::from_millis(20);

/// Median ns per call of `f(i)` over [`RUNS`] runs.
fn ns_per_call(mut f: impl FnMut(usize)) -> f64 {
    // Calibrate: double the iteration count until one run takes RUN_TIME.
    let mut iterations = 64_usize;
    loop {
        let start = Instant::now();
        for i in 0..iterations {
            f(i);
        }
        if start.elapsed() >= RUN_TIME {
            break;
        }
        iterations *= 2;
    }
    let mut samples: Vec<f64> = (0..RUNS)
        .map(|_| {
            let start = Instant::now();
            for i in 0..iterations {
                f(i);
            }
            start.elapsed().as_nanos() as f64 / iterations as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[RUNS / 2]
}

struct Row {
    arm: String,
    dof: usize,
    implementation: &'static str,
    /// (name, ns per call)
    results: Vec<(&'static str, f64)>,
}

fn limits_of<const N: usize, A: TestArm<N>>(arm: &A) -> Vec<[f64; 2]> {
    arm.limits().to_vec()
}

fn bench_arm<const N: usize, D: Dynamics<N>>(name: &str, limits: &[[f64; 2]], arm: &D) -> Row {
    let limits: [[f64; 2]; N] = limits.try_into().expect("one limit per joint");
    let states: Vec<State<N>> = (0..STATES)
        .map(|k| {
            let units: Vec<f64> = (0..3 * N)
                .map(|i| 0.5 + 0.45 * f64::sin(0.9 * i as f64 + 1.618 * k as f64 + 0.1 * (k * k) as f64))
                .collect();
            State::from_unit(&limits, &units)
        })
        .collect();
    let torques: Vec<JointVector<N>> = states
        .iter()
        .map(|s| arm.inverse_dynamics(&s.q, &s.qd, &s.qdd))
        .collect();
    let s = |i: usize| &states[i % STATES];
    let results = vec![
        (
            "inverse_dynamics",
            ns_per_call(|i| {
                let s = s(i);
                black_box(arm.inverse_dynamics(black_box(&s.q), black_box(&s.qd), black_box(&s.qdd)));
            }),
        ),
        (
            "mass_matrix",
            ns_per_call(|i| {
                black_box(arm.mass_matrix(black_box(&s(i).q)));
            }),
        ),
        (
            "bias",
            ns_per_call(|i| {
                black_box(arm.bias(black_box(&s(i).q), black_box(&s(i).qd)));
            }),
        ),
        (
            "gravity",
            ns_per_call(|i| {
                black_box(arm.gravity(black_box(&s(i).q)));
            }),
        ),
        (
            "forward_dynamics",
            ns_per_call(|i| {
                let s = s(i);
                let tau = &torques[i % STATES];
                black_box(
                    arm.forward_dynamics(black_box(&s.q), black_box(&s.qd), black_box(tau))
                        .ok(),
                );
            }),
        ),
    ];
    Row {
        arm: name.to_string(),
        dof: N,
        implementation: arm.implementation().name(),
        results,
    }
}

fn main() {
    // `cargo bench` passes `--bench`; everything but `--json` is ignored.
    let json = std::env::args().any(|a| a == "--json");
    let mut rows: Vec<Row> = Vec::new();
    for file in shipped_arms() {
        struct Generic<'a>(&'a str);
        impl ModelCheck for Generic<'_> {
            type Output = (Vec<[f64; 2]>, Row);
            fn check<const N: usize, A: TestArm<N> + Copy>(self, arm: &A) -> Self::Output {
                let limits = limits_of(arm);
                let row = bench_arm(self.0, &limits, arm);
                (limits, row)
            }
        }
        struct Served<'a>(&'a str, &'a [[f64; 2]]);
        impl rtarm_config::ArmTask for Served<'_> {
            type Output = Row;
            fn run<const N: usize, D>(self, arm: rtarm_config::Served<'_, N, D>) -> Row
            where
                D: Dynamics<N> + Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static,
            {
                bench_arm(self.0, self.1, &arm.dynamics)
            }
        }
        let (limits, row) = on_model(&file, Generic(&file.name));
        rows.push(row);
        if file.model.implementation() == Implementation::Customized {
            rows.push(file.model.dispatch(1.0, Served(&file.name, &limits)));
        }
    }
    if json {
        for row in &rows {
            for (name, ns) in &row.results {
                let line = serde_json::json!({
                    "name": format!("{name}/{}", row.implementation),
                    "arm": row.arm,
                    "ns_per_call": (ns * 10.0).round() / 10.0,
                });
                println!("{line}");
            }
        }
        return;
    }
    println!(
        "ns per call (median of {RUNS} runs of ≥ {} ms, {STATES} states cycled)",
        RUN_TIME.as_millis()
    );
    println!(
        "{:<38} {:>3} {:<12} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "arm", "dof", "impl", "τ (ID)", "M", "h", "g", "FD"
    );
    for row in &rows {
        print!("{:<38} {:>3} {:<12}", row.arm, row.dof, row.implementation);
        for (_, ns) in &row.results {
            print!(" {ns:>9.1}");
        }
        println!();
    }
}
