//! Zero heap allocations per call (issue 2): a counting global allocator
//! around the system one, and the dynamics of every shipped arm called many
//! times after a warm-up.
//!
//! This file is its own test binary, so the allocator below is the only one.
//! The count is per thread (a const-initialised thread-local, which itself
//! never allocates), so the test harness's other threads do not disturb it.

use std::hint::black_box;

use rtarm_tests::{ModelCheck, State, TestArm, on_model, shipped_arms};

use rtarm_tests::counting::{Counting, allocations};

#[global_allocator]
static GLOBAL: Counting = Counting;

const CALLS: usize = 1000;

/// Allocations made by `CALLS` rounds of every dynamics call, after one
/// warm-up round.
fn allocations_per_round<const N: usize, A: TestArm<N>>(arm: &A) -> u64 {
    // Prepare states (this allocates; it is before the measurement).
    let states: Vec<State<N>> = (0..16)
        .map(|k| {
            let units: Vec<f64> = (0..3 * N)
                .map(|i| 0.5 + 0.45 * f64::sin(1.3 * i as f64 + 0.7 * k as f64))
                .collect();
            State::from_unit(&arm.limits(), &units)
        })
        .collect();
    let round = |s: &State<N>| {
        let tau = arm.inverse_dynamics(black_box(&s.q), black_box(&s.qd), black_box(&s.qdd));
        black_box(tau);
        black_box(arm.mass_matrix(black_box(&s.q)));
        black_box(arm.bias(black_box(&s.q), black_box(&s.qd)));
        black_box(arm.gravity(black_box(&s.q)));
        black_box(arm.forward_dynamics(black_box(&s.q), black_box(&s.qd), &tau).ok());
    };
    round(&states[0]);
    let before = allocations();
    for k in 0..CALLS {
        round(&states[k % states.len()]);
    }
    allocations() - before
}

#[test]
fn dynamics_calls_do_not_allocate() {
    let arms = shipped_arms();
    // The counter sees allocations on this thread (so the check can fail).
    let before = allocations();
    black_box(Box::new(black_box(1_u64)));
    assert_eq!(allocations(), before + 1, "the counting allocator does not count");

    let mut report = Vec::new();
    for file in &arms {
        struct Count;
        impl ModelCheck for Count {
            type Output = u64;
            fn check<const N: usize, A: TestArm<N> + Copy>(self, arm: &A) -> u64 {
                allocations_per_round(arm)
            }
        }
        let n = on_model(file, Count);
        report.push((file.name.clone(), n));
    }
    // Formatting allocates, so only now.
    for (name, n) in &report {
        assert_eq!(
            *n, 0,
            "{name}: {n} heap allocations in {CALLS} rounds of τ, M, h, g, forward dynamics"
        );
    }
    assert!(
        report.len() >= 4,
        "expected the four shipped arms, got {report:?}"
    );
}
