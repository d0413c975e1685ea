//! The dynamics against an independent reference on every shipped arm:
//! torques from the Euler–Lagrange equations of the arm's kinetic and
//! potential energy, τ = d/dt(∂L/∂θ̇) − ∂L/∂θ, differentiated exactly with
//! nested dual numbers (`rtarm_tests::reference`). The reference reads the
//! TOML file itself. For serial arms it builds the link poses from its own
//! 4×4 DH matrices and shares no code with rtarm-core's model, RNEA, CRBA or
//! joint frames. For the Delta it computes the elbows and the platform
//! (trilateration) itself and checks the core's closed-form virtual-work
//! model (J, J̇, M = I_b + m_nt JᵀJ, C, G) against the same lumped masses.
//!
//! Tolerances. Both sides are exact formulas evaluated in f64, so they
//! differ only by rounding: a few thousand operations on each side, errors
//! ~1e-16 relative each, with some cancellation between terms of opposite
//! sign (centrifugal against gravity, Steiner terms). Observed differences
//! are below 1e-15 of the torque scale (gravity plus max |M| times
//! |θ̈| + |θ̇|²) on every arm (run with `--nocapture` to see them). The
//! bounds, 1e-12 of the torque scale for τ, g, h and of max |M| for M,
//! leave 1000× for rounding, while the modelling errors of the second test
//! (a 1 mm COM shift, 1 % of a link mass, dropped rotor inertias) change τ
//! by 4e-5 to 2e-1 of the scale, which the test requires to exceed 1e-6.

use proptest::prop_assert;
use proptest::test_runner::TestCaseError;
use rtarm_core::dynamics::Dynamics;
use rtarm_core::linalg::JointVector;
use rtarm_tests::reference::{Lagrangian, Reference};
use rtarm_tests::{ModelCheck, State, TestArm, on_model, runner, shipped_arm_paths, states};

const CASES: u32 = 64;
/// τ, g and h: relative to the torque scale of the state.
const TORQUE_TOLERANCE: f64 = 1e-12;
/// M: relative to max |M|.
const MASS_TOLERANCE: f64 = 1e-12;

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

/// Largest differences between the model and the reference at one state,
/// relative: (τ, M, g, h).
fn relative_errors<const N: usize, A: Dynamics<N>, L: Lagrangian>(
    arm: &A,
    reference: &L,
    s: &State<N>,
) -> [f64; 4] {
    let (q, qd, qdd) = (s.q.as_slice(), s.qd.as_slice(), s.qdd.as_slice());
    let tau_ref = reference.inverse_dynamics(q, qd, qdd);
    let m_ref = reference.mass_matrix(q);
    let g_ref = reference.gravity(q);
    let at_rest = vec![0.0; N];
    let coasting = reference.inverse_dynamics(q, qd, &at_rest);
    let h_ref: Vec<f64> = coasting.iter().zip(&g_ref).map(|(t, g)| t - g).collect();
    let m_max = m_ref.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs()));
    // Torque scale: gravity plus what M q̈ and the velocity terms can reach.
    let scale = inf_norm(&g_ref) + m_max * (inf_norm(qdd) + inf_norm(qd) * inf_norm(qd));

    let diff =
        |a: &JointVector<N>, b: &[f64]| inf_norm(&a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<_>>());
    let tau = arm.inverse_dynamics(&s.q, &s.qd, &s.qdd);
    let m = arm.mass_matrix(&s.q);
    let m_err = (0..N)
        .flat_map(|i| (0..N).map(move |j| (i, j)))
        .fold(0.0_f64, |a, (i, j)| a.max((m[(i, j)] - m_ref[i][j]).abs()));
    [
        diff(&tau, &tau_ref) / scale,
        m_err / m_max,
        diff(&arm.gravity(&s.q), &g_ref) / scale,
        diff(&arm.bias(&s.q, &s.qd), &h_ref) / scale,
    ]
}

fn agrees<const N: usize, A: Dynamics<N>, L: Lagrangian>(
    arm: &A,
    reference: &L,
    s: &State<N>,
) -> Result<(), TestCaseError> {
    let [tau, m, g, h] = relative_errors(arm, reference, s);
    prop_assert!(
        tau <= TORQUE_TOLERANCE,
        "τ: RNEA vs Euler–Lagrange differ by {tau:e} of the torque scale"
    );
    prop_assert!(
        m <= MASS_TOLERANCE,
        "M: CRBA vs ∂²T/∂θ̇² differ by {m:e} of max |M|"
    );
    prop_assert!(
        g <= TORQUE_TOLERANCE,
        "g: vs ∂V/∂θ differ by {g:e} of the torque scale"
    );
    prop_assert!(
        h <= TORQUE_TOLERANCE,
        "h: vs Euler–Lagrange at θ̈ = 0 differ by {h:e} of the torque scale"
    );
    Ok(())
}

fn check_arm<const N: usize, A: TestArm<N>, L: Lagrangian>(name: &str, arm: &A, reference: &L) {
    assert_eq!(
        reference.dof(),
        N,
        "{name}: the reference read a different number of joints"
    );
    let worst = std::sync::Mutex::new([0.0_f64; 4]);
    let result = runner(CASES).run(&states(arm.limits()), |s| {
        let errors = relative_errors(arm, reference, &s);
        if let Ok(mut w) = worst.lock() {
            *w = std::array::from_fn(|i| w[i].max(errors[i]));
        }
        agrees(arm, reference, &s)
    });
    if let Err(e) = result {
        panic!("{name}: {e}");
    }
    let [tau, m, g, h] = worst.into_inner().unwrap_or_default();
    eprintln!("{name}: largest relative differences τ {tau:.1e}, M {m:.1e}, g {g:.1e}, h {h:.1e}");
}

/// Every shipped arm with its reference.
fn arms_with_references() -> Vec<(rtarm_config::ArmFile, Reference)> {
    let out: Vec<_> = shipped_arm_paths()
        .iter()
        .map(|path| {
            let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let reference = Reference::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (rtarm_tests::load(path), reference)
        })
        .collect();
    let deltas = out
        .iter()
        .filter(|(_, r)| matches!(r, Reference::Delta(_)))
        .count();
    assert!(
        out.len() - deltas >= 3,
        "expected the PUMA 560, CMU DD Arm II and palletizer at least"
    );
    out
}

#[test]
fn dynamics_agree_with_euler_lagrange_on_every_arm() {
    let arms = arms_with_references();
    std::thread::scope(|scope| {
        for (file, reference) in &arms {
            scope.spawn(move || {
                struct Check<'a>(&'a str, &'a Reference);
                impl ModelCheck for Check<'_> {
                    type Output = ();
                    fn check<const N: usize, A: TestArm<N> + Copy>(self, arm: &A) {
                        match self.1 {
                            Reference::Serial(r) => check_arm(self.0, arm, r),
                            Reference::Delta(r) => check_arm(self.0, arm, r),
                        }
                    }
                }
                on_model(file, Check(&file.name, reference))
            });
        }
    });
}

/// Largest relative τ difference over a few fixed states.
fn worst_torque_error<const N: usize, A: TestArm<N>>(arm: &A, reference: &Reference) -> f64 {
    (0..4)
        .map(|k| {
            let units: Vec<f64> = (0..3 * N)
                .map(|i| 0.5 + 0.45 * f64::sin(2.3 * i as f64 + k as f64))
                .collect();
            let s = State::from_unit(&arm.limits(), &units);
            match reference {
                Reference::Serial(r) => relative_errors(arm, r, &s)[0],
                Reference::Delta(r) => relative_errors(arm, r, &s)[0],
            }
        })
        .fold(0.0, f64::max)
}

/// Small, physically plausible model errors the reference must see.
fn perturbations(reference: &Reference) -> Vec<(&'static str, Reference)> {
    let mut out = Vec::new();
    match reference {
        Reference::Serial(arm) => {
            let heaviest = (0..arm.joints.len())
                .max_by(|a, b| arm.joints[*a].mass.total_cmp(&arm.joints[*b].mass))
                .unwrap_or(0);
            let mut shifted = arm.clone();
            shifted.joints[heaviest].com[0] += 1e-3;
            out.push(("COM of the heaviest link moved 1 mm", Reference::Serial(shifted)));
            let mut heavier = arm.clone();
            heavier.joints[heaviest].mass *= 1.01;
            out.push(("heaviest link 1 % heavier", Reference::Serial(heavier)));
            if arm.joints.iter().any(|j| j.rotor_inertia > 0.0) {
                let mut no_rotors = arm.clone();
                no_rotors.joints.iter_mut().for_each(|j| j.rotor_inertia = 0.0);
                out.push(("rotor inertias dropped", Reference::Serial(no_rotors)));
            }
        }
        Reference::Delta(delta) => {
            let mut shifted = delta.clone();
            shifted.upper_arm_com += 1e-3;
            out.push(("upper-arm COM moved 1 mm", Reference::Delta(shifted)));
            let mut heavier = delta.clone();
            heavier.platform_mass *= 1.01;
            out.push(("platform 1 % heavier", Reference::Delta(heavier)));
            let mut no_rotors = delta.clone();
            no_rotors.motor_inertia = 0.0;
            out.push(("rotor inertias dropped", Reference::Delta(no_rotors)));
        }
    }
    out
}

#[test]
fn the_reference_tells_small_model_errors_apart() {
    for (file, reference) in arms_with_references() {
        let name = &file.name;
        struct Worst<'a>(&'a Reference);
        impl ModelCheck for Worst<'_> {
            type Output = f64;
            fn check<const N: usize, A: TestArm<N> + Copy>(self, arm: &A) -> f64 {
                worst_torque_error(arm, self.0)
            }
        }
        let exact = on_model(&file, Worst(&reference));
        assert!(exact <= TORQUE_TOLERANCE, "{name}: {exact:e}");
        for (what, wrong) in perturbations(&reference) {
            let err = on_model(&file, Worst(&wrong));
            eprintln!("{name}: {what}: relative τ difference {err:.1e}");
            assert!(err > 1e6 * TORQUE_TOLERANCE, "{name}: {what} gives only {err:e}");
        }
    }
}
