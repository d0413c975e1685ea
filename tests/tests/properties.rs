//! Properties of the dynamics on every shipped arm at random states
//! (issue 2, "How it is checked"). States are within the joint limits
//! (±π where a limit is infinite; the Delta within 5°–80°), speeds within
//! ±3 rad/s, accelerations within ±5 rad/s²; the runner is seeded, so every
//! run draws the same cases. Each arm runs on its own thread.
//!
//! * M symmetric positive definite;
//! * τ(q, q̇, q̈) = M q̈ + h + g to 1e-10 relative;
//! * g = τ(q, 0, 0), h(q, 0) = 0, and g = ∂V/∂q (central differences);
//! * forward dynamics inverts inverse dynamics;
//! * q̇ᵀ (Ṁ − 2C) q̇ = 0, Ṁ by central differences, with q̇ᵀ C q̇ = q̇ᵀ h;
//! * without friction and at zero torque, RK4 conserves T + V, with a drift
//!   that falls like dt⁴;
//! * each check fails on a deliberately wrong model (last test).
//!
//! Tolerances are relative to the size of the quantities compared, and far
//! above f64 rounding (~1e-16 per operation, a few hundred operations) but
//! far below any modelling error (a missing term, a wrong sign, a factor 2
//! changes results at 1e-3 relative or more).

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rtarm_core::dynamics::{Dynamics, Implementation, Terms};
use rtarm_core::linalg::{JointMatrix, JointVector};
use rtarm_tests::{ModelCheck, State, TestArm, on_model, rk4_step, runner, shipped_arms, states};

const CASES: u32 = 256;

fn max_abs<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> f64 {
    m.iter().fold(0.0, |a, v| a.max(v.abs()))
}

fn run<const N: usize, A: TestArm<N>>(
    name: &str,
    arm: &A,
    cases: u32,
    check: impl Fn(&A, &State<N>) -> Result<(), TestCaseError>,
) {
    let result = runner(cases).run(&states(arm.limits()), |s| check(arm, &s));
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
}

fn symmetric_positive_definite<const N: usize, A: TestArm<N>>(
    arm: &A,
    s: &State<N>,
) -> Result<(), TestCaseError> {
    let m = arm.mass_matrix(&s.q);
    let scale = max_abs(&m);
    prop_assert!(scale > 0.0 && m.iter().all(|v| v.is_finite()), "M = {m}");
    let asym = max_abs(&(m - m.transpose()));
    prop_assert!(
        asym <= 1e-14 * scale,
        "M not symmetric: max |M − Mᵀ| = {asym:e}, max |M| = {scale:e}"
    );
    // Cholesky succeeds exactly when a symmetric matrix is positive definite;
    // a pivot above 1e-12 · max|M| keeps the verdict clear of rounding.
    let chol = nalgebra::Cholesky::new(m);
    prop_assert!(chol.is_some(), "M not positive definite: {m}");
    let l = chol.map(|c| c.l()).unwrap_or_else(JointMatrix::<N>::zeros);
    let smallest = (0..N)
        .map(|i| l[(i, i)] * l[(i, i)])
        .fold(f64::INFINITY, f64::min);
    prop_assert!(
        smallest > 1e-12 * scale,
        "M nearly singular: smallest pivot {smallest:e}"
    );
    Ok(())
}

fn decomposes<const N: usize, A: TestArm<N>>(arm: &A, s: &State<N>) -> Result<(), TestCaseError> {
    let tau = arm.inverse_dynamics(&s.q, &s.qd, &s.qdd);
    let inertial = arm.mass_matrix(&s.q) * s.qdd;
    let (h, g) = (arm.bias(&s.q, &s.qd), arm.gravity(&s.q));
    let parts = inertial + h + g;
    let scale = max_abs(&inertial) + max_abs(&h) + max_abs(&g);
    let err = max_abs(&(tau - parts));
    prop_assert!(
        err <= 1e-10 * scale,
        "τ = {tau} but M q̈ + h + g = {parts}: error {err:e}, scale {scale:e}"
    );
    Ok(())
}

fn gravity_at_rest<const N: usize, A: TestArm<N>>(arm: &A, s: &State<N>) -> Result<(), TestCaseError> {
    let zero = JointVector::<N>::zeros();
    let g = arm.gravity(&s.q);
    let at_rest = arm.inverse_dynamics(&s.q, &zero, &zero);
    let scale = max_abs(&g).max(1e-300);
    prop_assert!(
        max_abs(&(g - at_rest)) <= 1e-12 * scale,
        "g = {g} but τ(q, 0, 0) = {at_rest}"
    );
    // h vanishes at rest, and h + g is what the arm needs without acceleration.
    prop_assert!(max_abs(&arm.bias(&s.q, &zero)) <= 1e-12 * scale);
    let coasting = arm.inverse_dynamics(&s.q, &s.qd, &zero);
    let h = arm.bias(&s.q, &s.qd);
    prop_assert!(max_abs(&(coasting - h - g)) <= 1e-10 * (max_abs(&h) + scale));
    // g = ∂V/∂q: central differences, step 1e-6 (truncation ~1e-12·|V'''|,
    // rounding ~1e-16·|V|/1e-6 ~ 1e-10·|V|), so 1e-7 relative.
    let step = 1e-6;
    let numeric = JointVector::<N>::from_fn(|i, _| {
        let mut plus = s.q;
        let mut minus = s.q;
        plus[i] += step;
        minus[i] -= step;
        (arm.potential_energy(&plus) - arm.potential_energy(&minus)) / (2.0 * step)
    });
    let v_scale = arm.potential_energy(&s.q).abs();
    prop_assert!(
        max_abs(&(numeric - g)) <= 1e-7 * (scale + v_scale),
        "g = {g} but ∂V/∂q ≈ {numeric}"
    );
    Ok(())
}

fn forward_inverts_inverse<const N: usize, A: TestArm<N>>(
    arm: &A,
    s: &State<N>,
) -> Result<(), TestCaseError> {
    let tau = arm.inverse_dynamics(&s.q, &s.qd, &s.qdd);
    let back = arm.forward_dynamics(&s.q, &s.qd, &tau);
    prop_assert!(back.is_ok(), "forward dynamics failed: {back:?}");
    let back = back.unwrap_or_else(|_| JointVector::zeros());
    // Backward error (in torques) at rounding level; forward error bounded
    // by cond(M) times that (cond(M) < 1e3 on the shipped arms).
    let m = arm.mass_matrix(&s.q);
    let scale = max_abs(&(m * s.qdd)) + max_abs(&(tau - m * s.qdd));
    let residual = max_abs(&(m * (back - s.qdd)));
    prop_assert!(
        residual <= 1e-11 * scale,
        "M (q̈' − q̈) = {residual:e}, scale {scale:e}"
    );
    let err = max_abs(&(back - s.qdd));
    prop_assert!(
        err <= 1e-8 * max_abs(&s.qdd).max(1.0),
        "q̈ = {} but FD(ID(q̈)) = {back}",
        s.qdd
    );
    Ok(())
}

fn mdot_minus_2c_skew<const N: usize, A: TestArm<N>>(arm: &A, s: &State<N>) -> Result<(), TestCaseError> {
    // Ṁ = dM/dq · q̇ by central differences along q̇, step ε = 1e-5 s:
    // truncation ε²/6 |d³M/dt³| ~ 2e-11 |M| q̇³, rounding 1e-16 |M|/ε ~ 1e-11 |M|.
    let eps = 1e-5;
    let mdot = (arm.mass_matrix(&(s.q + s.qd * eps)) - arm.mass_matrix(&(s.q - s.qd * eps))) / (2.0 * eps);
    // h = C q̇, so q̇ᵀ C q̇ = q̇ᵀ h.
    let h = arm.bias(&s.q, &s.qd);
    let lhs = s.qd.dot(&(mdot * s.qd));
    let rhs = 2.0 * s.qd.dot(&h);
    let speed = max_abs(&s.qd);
    let scale = lhs.abs() + rhs.abs() + max_abs(&arm.mass_matrix(&s.q)) * speed * speed * speed;
    prop_assert!(
        (lhs - rhs).abs() <= 1e-7 * scale,
        "q̇ᵀ Ṁ q̇ = {lhs:e} but 2 q̇ᵀ C q̇ = {rhs:e} (scale {scale:e})"
    );
    Ok(())
}

/// The two fixed steps (s): the drift must be small at the finer one and
/// fall like dt⁴ between them.
const ENERGY_STEPS: [f64; 2] = [1e-3, 5e-4];
/// Bound on max |E(t) − E(0)| / max T(t) at the finer step. RK4's energy
/// error grows like t·λ⁵·dt⁴ for the fastest rate λ of the motion; with
/// λ ≤ 15 1/s (speeds ≤ 3 rad/s, pendulum rates √(g/l) ≈ 4–10 1/s),
/// t = 0.5 s and dt = 5e-4 s that is ≤ 0.5·15⁵·(5e-4)⁴ ≈ 2.4e-8 (the Delta:
/// λ up to ~25 1/s but t = 0.1 s: ≤ 6e-8; observed 2e-12). Rounding over
/// 1 000 steps adds ~1e-13. An inconsistency between M, h, g and V (a wrong
/// Coriolis term, gravity not ∂V/∂q) drifts by 1e-4 or more and does not
/// shrink with the step.
const ENERGY_DRIFT: f64 = 1e-7;
/// Below this relative drift the coarse run is at the rounding floor and
/// the convergence order is not measurable.
const ROUNDING_FLOOR: f64 = 1e-11;

/// Simulates θ̈ = FD(θ, θ̇, 0) with step `dt`; returns (max |E − E₀|, max T, V(end) − V(0)).
fn simulate<const N: usize, A: TestArm<N>>(
    arm: &A,
    s: &State<N>,
    dt: f64,
) -> Result<(f64, f64, f64), TestCaseError> {
    let zero = JointVector::<N>::zeros();
    let (mut q, mut qd) = (s.q, s.qd);
    let v0 = arm.potential_energy(&q);
    let e0 = arm.kinetic_energy(&q, &qd) + v0;
    let mut max_kinetic = arm.kinetic_energy(&q, &qd);
    let mut drift: f64 = 0.0;
    let steps = (arm.free_fall_duration() / dt).round() as usize;
    for _ in 0..steps {
        let next = rk4_step(arm, &q, &qd, &zero, dt);
        prop_assert!(next.is_ok(), "forward dynamics failed at q = {q}");
        (q, qd) = next.unwrap_or((q, qd));
        let kinetic = arm.kinetic_energy(&q, &qd);
        drift = drift.max((kinetic + arm.potential_energy(&q) - e0).abs());
        max_kinetic = max_kinetic.max(kinetic);
    }
    Ok((drift, max_kinetic, arm.potential_energy(&q) - v0))
}

fn conserves_energy<const N: usize, A: TestArm<N>>(arm: &A, s: &State<N>) -> Result<(), TestCaseError> {
    let arm = arm.frictionless();
    prop_assume!(max_abs(&s.qd) > 0.5);
    let (coarse, _, _) = simulate(&arm, s, ENERGY_STEPS[0])?;
    let (fine, max_kinetic, exchanged) = simulate(&arm, s, ENERGY_STEPS[1])?;
    // A run that exchanges kinetic and potential energy (not, say, a spin
    // about a vertical axis only).
    prop_assume!(exchanged.abs() > 1e-2 * max_kinetic);
    let (coarse, fine) = (coarse / max_kinetic, fine / max_kinetic);
    eprintln!(
        "energy drift / max T: {coarse:.1e} at dt = {}, {fine:.1e} at dt = {} (max T {max_kinetic:.2} J)",
        ENERGY_STEPS[0], ENERGY_STEPS[1]
    );
    prop_assert!(
        fine <= ENERGY_DRIFT,
        "relative energy drift {fine:e} over {} s at dt = {} s (max T = {max_kinetic:e} J)",
        arm.free_fall_duration(),
        ENERGY_STEPS[1]
    );
    // Fourth order: halving the step divides the drift by ~16 (≥ 8 accepted).
    prop_assert!(
        coarse < ROUNDING_FLOOR || coarse >= 8.0 * fine,
        "drift does not fall like dt⁴: {coarse:e} at dt = {}, {fine:e} at dt = {}",
        ENERGY_STEPS[0],
        ENERGY_STEPS[1]
    );
    Ok(())
}

/// Runs `$check` on every shipped arm, one thread per arm.
macro_rules! on_every_arm {
    ($cases:expr, $check:ident) => {
        let arms = shipped_arms();
        std::thread::scope(|scope| {
            for file in &arms {
                scope.spawn(move || {
                    struct Check<'a>(&'a str);
                    impl ModelCheck for Check<'_> {
                        type Output = ();
                        fn check<const N: usize, A: TestArm<N> + Copy>(self, arm: &A) {
                            run(self.0, arm, $cases, |a, s| $check(a, s))
                        }
                    }
                    on_model(file, Check(&file.name))
                });
            }
        });
    };
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    on_every_arm!(CASES, symmetric_positive_definite);
}

#[test]
fn inverse_dynamics_is_m_qdd_plus_h_plus_g() {
    on_every_arm!(CASES, decomposes);
}

#[test]
fn gravity_is_inverse_dynamics_at_rest_and_gradient_of_potential() {
    on_every_arm!(CASES, gravity_at_rest);
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    on_every_arm!(CASES, forward_inverts_inverse);
}

#[test]
fn mdot_minus_two_c_is_skew_along_the_velocity() {
    on_every_arm!(CASES, mdot_minus_2c_skew);
}

#[test]
fn frictionless_zero_torque_simulation_conserves_energy() {
    // Four random states per arm; each costs two simulations (1 500 RK4 steps).
    on_every_arm!(4, conserves_energy);
}

/// A deliberately wrong model, to show each check can fail.
#[derive(Clone, Copy)]
enum Mutation {
    /// h scaled by 1.01 everywhere (consistently in τ, h and forward dynamics).
    Coriolis,
    /// g scaled by 1.01 (V unchanged).
    Gravity,
    /// One product of inertia made asymmetric.
    Asymmetric,
}

struct Mutant<A> {
    arm: A,
    mutation: Mutation,
}

impl<const N: usize, A: TestArm<N>> Dynamics<N> for Mutant<A> {
    fn inverse_dynamics_terms(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        qdd: &JointVector<N>,
        terms: Terms,
    ) -> JointVector<N> {
        let tau = self.arm.inverse_dynamics_terms(q, qd, qdd, terms);
        match self.mutation {
            Mutation::Coriolis if terms.velocity => tau + self.arm.bias(q, qd) * 0.01,
            Mutation::Gravity if terms.gravity => tau + self.arm.gravity(q) * 0.01,
            _ => tau,
        }
    }
    fn mass_matrix(&self, q: &JointVector<N>) -> JointMatrix<N> {
        let mut m = self.arm.mass_matrix(q);
        if let Mutation::Asymmetric = self.mutation {
            m[(N - 1, 0)] += 1e-6 * m[(0, 0)];
        }
        m
    }
    fn potential_energy(&self, q: &JointVector<N>) -> f64 {
        self.arm.potential_energy(q)
    }
    fn implementation(&self) -> Implementation {
        self.arm.implementation()
    }
}

impl<const N: usize, A: TestArm<N>> TestArm<N> for Mutant<A> {
    fn limits(&self) -> [[f64; 2]; N] {
        self.arm.limits()
    }
    fn frictionless(&self) -> Self {
        Mutant {
            arm: self.arm.frictionless(),
            mutation: self.mutation,
        }
    }
}

fn mutants_are_caught<const N: usize, A: TestArm<N> + Copy>(name: &str, arm: &A) {
    let units: Vec<f64> = (0..3 * N)
        .map(|i| 0.5 + 0.4 * f64::sin(1.7 * i as f64 + 0.3))
        .collect();
    let s = State::from_unit(&arm.limits(), &units);
    let mutant = |mutation| Mutant { arm: *arm, mutation };
    // The unmutated arm passes at this state (energy: see the test above)...
    assert!(
        mdot_minus_2c_skew(arm, &s).is_ok() && gravity_at_rest(arm, &s).is_ok(),
        "{name}"
    );
    assert!(
        symmetric_positive_definite(arm, &s).is_ok() && forward_inverts_inverse(arm, &s).is_ok(),
        "{name}"
    );
    // ... and each mutation is caught by the checks that should catch it.
    assert!(
        mdot_minus_2c_skew(&mutant(Mutation::Coriolis), &s).is_err(),
        "{name}: skew check missed h·1.01"
    );
    assert!(
        conserves_energy(&mutant(Mutation::Coriolis), &s).is_err(),
        "{name}: energy check missed h·1.01"
    );
    assert!(
        decomposes(&mutant(Mutation::Coriolis), &s).is_ok(),
        "{name}: the Coriolis mutant is consistent"
    );
    assert!(
        gravity_at_rest(&mutant(Mutation::Gravity), &s).is_err(),
        "{name}: ∂V/∂q check missed g·1.01"
    );
    assert!(
        symmetric_positive_definite(&mutant(Mutation::Asymmetric), &s).is_err(),
        "{name}: symmetry check missed a 1e-6 asymmetry"
    );
    assert!(
        forward_inverts_inverse(&mutant(Mutation::Asymmetric), &s).is_err(),
        "{name}: FD used a different M"
    );
}

#[test]
fn the_checks_catch_deliberately_wrong_dynamics() {
    // The palletizer: the smallest arm, with a coupling (the cheapest energy runs).
    let file = shipped_arms()
        .into_iter()
        .find(|f| matches!(f.model, rtarm_config::AnyArm::Serial3(_)))
        .unwrap_or_else(|| panic!("no 3-DOF arm shipped"));
    struct Mutants<'a>(&'a str);
    impl ModelCheck for Mutants<'_> {
        type Output = ();
        fn check<const N: usize, A: TestArm<N> + Copy>(self, arm: &A) {
            mutants_are_caught(self.0, arm)
        }
    }
    on_model(&file, Mutants(&file.name));
}
