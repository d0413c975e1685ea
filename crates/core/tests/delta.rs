//! The Delta robot of seed 001: kinematics and the virtual-work model
//! (seed 001 eq. 1–3) against finite differences, a direct Lagrangian
//! written here from the bodies' positions, and an energy-conserving
//! simulation.

use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rtarm_core::delta::{DeltaModel, DeltaParameterError, DeltaParameters};
use rtarm_core::{Dynamics, DynamicsError, Implementation, JointVector};

type V3 = Vector3<f64>;
type M3 = Matrix3<f64>;

fn isir88() -> DeltaModel {
    DeltaModel::new(DeltaParameters::isir88()).unwrap()
}

fn with_gravity(gravity: f64) -> DeltaModel {
    DeltaModel::new(DeltaParameters {
        gravity,
        ..DeltaParameters::isir88()
    })
    .unwrap()
}

fn rel(a: f64, scale: f64) -> f64 {
    a / scale.max(1e-300)
}

fn unit(k: usize) -> V3 {
    let mut e = V3::zeros();
    e[k] = 1.0;
    e
}

/// Elbow position of chain i from the documented convention:
/// Eᵢ = R uᵢ + L_A (cos qᵢ uᵢ − sin qᵢ e_z).
fn elbow(params: &DeltaParameters, i: usize, qi: f64) -> V3 {
    let phi = params.arm_angles[i];
    let u = V3::new(phi.cos(), phi.sin(), 0.0);
    u * params.base_radius + (u * qi.cos() - V3::z() * qi.sin()) * params.upper_arm_length
}

fn radial(params: &DeltaParameters, i: usize) -> V3 {
    let phi = params.arm_angles[i];
    V3::new(phi.cos(), phi.sin(), 0.0)
}

/// Bᵢᵢ/(L_A L_B): sine of the angle between upper arm and forearm, positive
/// in the elbow-out working mode. Computed here from the geometry.
fn elbow_out_margin(params: &DeltaParameters, q: &V3, p: &V3) -> f64 {
    (0..3)
        .map(|i| {
            let e = elbow(params, i, q[i]);
            let forearm = p + radial(params, i) * params.platform_radius - e;
            let phi = params.arm_angles[i];
            let u = V3::new(phi.cos(), phi.sin(), 0.0);
            // Direction in which the elbow moves as qᵢ grows.
            let elbow_velocity = -(u * q[i].sin()) - V3::z() * q[i].cos();
            forearm.dot(&elbow_velocity) / params.forearm_length
        })
        .fold(f64::INFINITY, f64::min)
}

/// A well-conditioned reachable state: platform point, joint angles from
/// inverse kinematics.
fn reachable_pose() -> impl Strategy<Value = (V3, V3)> {
    (-0.15..0.15f64, -0.15..0.15f64, -0.48..-0.32f64).prop_filter_map("outside the workspace", |(x, y, z)| {
        let model = isir88();
        let p = V3::new(x, y, z);
        let q = model.inverse_kinematics(&p).ok()?;
        model.jacobian(&q).ok()?;
        (elbow_out_margin(model.parameters(), &q, &p) > 0.3).then_some((p, q))
    })
}

fn velocity() -> impl Strategy<Value = V3> {
    (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(a, b, c)| V3::new(a, b, c))
}

fn acceleration() -> impl Strategy<Value = V3> {
    (-40.0..40.0f64, -40.0..40.0f64, -40.0..40.0f64).prop_map(|(a, b, c)| V3::new(a, b, c))
}

fn fk(model: &DeltaModel, q: &V3) -> V3 {
    model.forward_kinematics(q).unwrap()
}

/// Lagrangian L = T − V of the Delta written directly from the positions
/// of its lumped bodies (Codourey's split: half of each forearm at its
/// elbow, half at the platform), with all velocities from central finite
/// differences of the positions along q̇.
struct DirectLagrangian<'a> {
    model: &'a DeltaModel,
}

impl DirectLagrangian<'_> {
    const H: f64 = 1e-5;

    fn lagrangian(&self, q: &V3, qd: &V3) -> f64 {
        let prm = self.model.parameters();
        let h = Self::H;
        let platform_mass = prm.platform_mass + 3.0 * 0.5 * prm.forearm_mass;
        let elbow_mass = prm.elbow_mass + 0.5 * prm.forearm_mass;
        let p = fk(self.model, q);
        let pd = (fk(self.model, &(q + qd * h)) - fk(self.model, &(q - qd * h))) / (2.0 * h);
        let mut kinetic = 0.5 * platform_mass * pd.norm_squared();
        let mut potential = platform_mass * prm.gravity * p.z;
        for i in 0..3 {
            let e = elbow(prm, i, q[i]);
            let ed = (elbow(prm, i, q[i] + qd[i] * h) - elbow(prm, i, q[i] - qd[i] * h)) / (2.0 * h);
            let rotor = prm.gear_ratio * qd[i];
            // Centre of mass of the upper arm, r_Gb along the arm.
            let com_height = -prm.upper_arm_com * q[i].sin();
            kinetic += 0.5 * prm.motor_inertia * rotor * rotor
                + 0.5 * prm.upper_arm_inertia * qd[i] * qd[i]
                + 0.5 * elbow_mass * ed.norm_squared();
            potential += prm.gravity * (prm.upper_arm_mass * com_height + elbow_mass * e.z);
        }
        kinetic - potential
    }

    /// ∂L/∂q̇ (L is quadratic in q̇, so a wide central step is exact).
    fn momentum(&self, q: &V3, qd: &V3) -> V3 {
        let s = 0.5;
        V3::from_fn(|k, _| {
            (self.lagrangian(q, &(qd + unit(k) * s)) - self.lagrangian(q, &(qd - unit(k) * s))) / (2.0 * s)
        })
    }

    /// τ = d/dt ∂L/∂q̇ − ∂L/∂q, five-point differences in t and q.
    fn torque(&self, q: &V3, qd: &V3, qdd: &V3) -> V3 {
        let ht = 1e-3;
        let along = |t: f64| self.momentum(&(q + qd * t + qdd * (0.5 * t * t)), &(qd + qdd * t));
        let dmomentum =
            (-along(2.0 * ht) + along(ht) * 8.0 - along(-ht) * 8.0 + along(-2.0 * ht)) / (12.0 * ht);
        let hq = 1e-4;
        let dl_dq = V3::from_fn(|k, _| {
            let l = |s: f64| self.lagrangian(&(q + unit(k) * s), qd);
            (-l(2.0 * hq) + 8.0 * l(hq) - 8.0 * l(-hq) + l(-2.0 * hq)) / (12.0 * hq)
        });
        dmomentum - dl_dq
    }
}

proptest! {
    // Integration tests have no lib.rs for the default persistence: keep
    // failing cases next to this file (tests/delta.proptest-regressions).
    #![proptest_config(ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("proptest-regressions"))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn jacobian_matches_finite_differences_of_forward_kinematics((p, q) in reachable_pose()) {
        let model = isir88();
        let (p_j, j) = model.jacobian(&q).unwrap();
        prop_assert!((p_j - p).norm() < 1e-10);
        let h = 1e-6;
        let fd = M3::from_columns(&[0, 1, 2].map(|k| {
            (fk(&model, &(q + unit(k) * h)) - fk(&model, &(q - unit(k) * h))) / (2.0 * h)
        }));
        prop_assert!(rel((fd - j).norm(), j.norm()) < 1e-6, "J {j} vs finite differences {fd}");
    }

    #[test]
    fn jacobian_derivative_matches_finite_differences_of_jacobian((_p, q) in reachable_pose(), qd in velocity()) {
        let model = isir88();
        let jd = model.jacobian_derivative(&q, &qd).unwrap();
        let h = 1e-6;
        let fd = (model.jacobian(&(q + qd * h)).unwrap().1 - model.jacobian(&(q - qd * h)).unwrap().1) / (2.0 * h);
        prop_assert!(rel((fd - jd).norm(), fd.norm()) < 1e-6, "J̇ {jd} vs finite differences {fd}");
    }

    #[test]
    fn forward_kinematics_undoes_inverse_kinematics((p, q) in reachable_pose()) {
        let model = isir88();
        let back = fk(&model, &q);
        prop_assert!((back - p).norm() < 1e-10, "{p} -> {q} -> {back}");
        // Each forearm has its length (documented geometry, independent of the solver).
        let prm = model.parameters();
        for i in 0..3 {
            let forearm = p + radial(prm, i) * prm.platform_radius - elbow(prm, i, q[i]);
            prop_assert!((forearm.norm() - prm.forearm_length).abs() < 1e-10);
        }
    }

    #[test]
    fn inverse_kinematics_undoes_forward_kinematics(q1 in -0.2..1.3f64, q2 in -0.2..1.3f64, q3 in -0.2..1.3f64) {
        let model = isir88();
        let q = V3::new(q1, q2, q3);
        let Ok(p) = model.forward_kinematics(&q) else { return Ok(()) };
        // The elbow-out working mode only.
        prop_assume!(elbow_out_margin(model.parameters(), &q, &p) > 0.05);
        prop_assert!(p.z < 0.0, "platform below the base: {p}");
        let back = model.inverse_kinematics(&p).unwrap();
        prop_assert!((back - q).norm() < 1e-10, "{q} -> {p} -> {back}");
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite((_p, q) in reachable_pose()) {
        let model = isir88();
        let m = model.mass_matrix(&q);
        prop_assert!((m - m.transpose()).norm() <= 1e-15 * m.norm());
        let eigen = m.symmetric_eigen().eigenvalues;
        // Never below the arm inertia I_b: m_nt JᵀJ is positive semi-definite.
        prop_assert!(eigen.min() >= model.arm_inertia() * (1.0 - 1e-12), "{eigen}");
    }

    #[test]
    fn inverse_dynamics_is_mass_matrix_times_acceleration_plus_bias_plus_gravity(
        (_p, q) in reachable_pose(), qd in velocity(), qdd in acceleration()
    ) {
        let model = isir88();
        let tau = model.inverse_dynamics(&q, &qd, &qdd);
        let parts = model.mass_matrix(&q) * qdd + model.bias(&q, &qd) + model.gravity(&q);
        prop_assert!(rel((tau - parts).norm(), tau.norm()) < 1e-10, "{tau} vs {parts}");
        // g = inverse_dynamics(q, 0, 0).
        let zero = V3::zeros();
        prop_assert_eq!(model.gravity(&q), model.inverse_dynamics(&q, &zero, &zero));
        // And the bias is C q̇ with C = m_nt Jᵀ J̇.
        let c = model.coriolis_matrix(&q, &qd).unwrap();
        let h = model.bias(&q, &qd);
        prop_assert!(rel((c * qd - h).norm(), h.norm()) < 1e-12);
    }

    #[test]
    fn forward_dynamics_inverts_inverse_dynamics((_p, q) in reachable_pose(), qd in velocity(), qdd in acceleration()) {
        let model = isir88();
        let tau = model.inverse_dynamics(&q, &qd, &qdd);
        let back = model.forward_dynamics(&q, &qd, &tau).unwrap();
        prop_assert!(rel((back - qdd).norm(), qdd.norm()) < 1e-9, "{qdd} -> {tau} -> {back}");
    }

    #[test]
    fn mass_matrix_derivative_minus_twice_coriolis_is_skew((_p, q) in reachable_pose(), qd in velocity()) {
        let model = isir88();
        let h = 1e-6;
        let m_dot = (model.mass_matrix(&(q + qd * h)) - model.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let c = model.coriolis_matrix(&q, &qd).unwrap();
        let n = m_dot - c * 2.0;
        prop_assert!(rel((n + n.transpose()).norm(), m_dot.norm()) < 1e-6, "Ṁ − 2C = {n}");
        // Through the trait's bias h = C q̇ as well.
        let power = qd.dot(&(m_dot * qd)) - 2.0 * qd.dot(&model.bias(&q, &qd));
        let scale = qd.dot(&(m_dot * qd)).abs() + 2.0 * qd.dot(&model.bias(&q, &qd)).abs();
        // Floor: the central difference's rounding, ε |M| / h per entry of
        // Ṁ, times |q̇|² (the terms can cancel to far below it).
        let floor = 1e-8 * model.mass_matrix(&q).norm() * qd.norm_squared();
        prop_assert!(power.abs() <= 1e-6 * scale + floor, "q̇ᵀ(Ṁ − 2C)q̇ = {power}");
    }

    #[test]
    fn gravity_is_the_gradient_of_potential_energy((_p, q) in reachable_pose()) {
        let model = isir88();
        let h = 1e-6;
        let grad = V3::from_fn(|k, _| {
            (model.potential_energy(&(q + unit(k) * h)) - model.potential_energy(&(q - unit(k) * h))) / (2.0 * h)
        });
        let g = model.gravity(&q);
        prop_assert!(rel((grad - g).norm(), g.norm()) < 1e-6, "∂V/∂q {grad} vs g {g}");
    }

    #[test]
    fn virtual_work_model_matches_direct_lagrangian(
        (_p, q) in reachable_pose(), qd in velocity(), qdd in acceleration()
    ) {
        for model in [isir88(), with_gravity(0.0)] {
            let lagrange = DirectLagrangian { model: &model }.torque(&q, &qd, &qdd);
            let tau = model.inverse_dynamics(&q, &qd, &qdd);
            prop_assert!(
                (lagrange - tau).norm() < 1e-5 * tau.norm() + LAGRANGE_FLOOR,
                "g = {}: virtual work {tau} vs Lagrange {lagrange}", model.parameters().gravity
            );
        }
        // The velocity terms alone (q̈ = 0, no gravity), where they are not
        // hidden behind M q̈ and g.
        let model = with_gravity(0.0);
        let zero = V3::zeros();
        let lagrange = DirectLagrangian { model: &model }.torque(&q, &qd, &zero);
        let h = model.bias(&q, &qd);
        prop_assert!((lagrange - h).norm() < 1e-5 * h.norm() + LAGRANGE_FLOOR, "h {h} vs Lagrange {lagrange}");
    }
}

/// Absolute error of [`DirectLagrangian`]'s nested differences (N·m),
/// seen at 3e-10 where the torques are 1e-5 (slow motions).
const LAGRANGE_FLOOR: f64 = 1e-8;

fn rk4_energy_drift(model: &DeltaModel, q0: V3, qd0: V3, dt: f64, steps: usize) -> (f64, f64) {
    let tau = V3::zeros();
    let f = |q: &V3, qd: &V3| (*qd, model.forward_dynamics(q, qd, &tau).unwrap());
    let energy = |q: &V3, qd: &V3| model.kinetic_energy(q, qd) + model.potential_energy(q);
    let (mut q, mut qd) = (q0, qd0);
    let e0 = energy(&q, &qd);
    let mut drift: f64 = 0.0;
    let mut kinetic_max: f64 = 0.0;
    for _ in 0..steps {
        let (k1q, k1v) = f(&q, &qd);
        let (k2q, k2v) = f(&(q + k1q * (0.5 * dt)), &(qd + k1v * (0.5 * dt)));
        let (k3q, k3v) = f(&(q + k2q * (0.5 * dt)), &(qd + k2v * (0.5 * dt)));
        let (k4q, k4v) = f(&(q + k3q * dt), &(qd + k3v * dt));
        q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (dt / 6.0);
        qd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
        drift = drift.max((energy(&q, &qd) - e0).abs());
        kinetic_max = kinetic_max.max(model.kinetic_energy(&q, &qd));
    }
    (drift, kinetic_max)
}

#[test]
fn zero_torque_frictionless_simulation_conserves_energy() {
    // Released at rest off-centre, the arms fall under gravity; 0.3 s (RK4,
    // 0.1 ms step) takes the platform 0.16 m down while it stays clear of
    // the parallel singularities a free Delta swings into later.
    let model = isir88();
    let q0 = model.inverse_kinematics(&V3::new(0.08, -0.05, -0.40)).unwrap();
    let (drift, kinetic_max) = rk4_energy_drift(&model, q0, V3::zeros(), 1e-4, 3_000);
    println!(
        "gravity, from rest, 0.3 s: max |E − E0| = {drift:.3e} J, max kinetic energy {kinetic_max:.3e} J"
    );
    assert!(kinetic_max > 1e-2, "the arms should fall: {kinetic_max}");
    assert!(
        drift < 1e-8 * kinetic_max,
        "energy drift {drift} J vs kinetic {kinetic_max} J"
    );
    // Without gravity, coasting with an initial velocity for 1 s.
    let model = with_gravity(0.0);
    let (drift, kinetic_max) = rk4_energy_drift(&model, q0, V3::new(0.3, -0.2, 0.1), 1e-4, 10_000);
    println!(
        "no gravity, coasting, 1 s: max |E − E0| = {drift:.3e} J, max kinetic energy {kinetic_max:.3e} J"
    );
    assert!(
        drift < 1e-8 * kinetic_max,
        "energy drift {drift} J vs kinetic {kinetic_max} J"
    );
}

#[test]
fn seed_semi_ellipse_is_inside_the_workspace() {
    // Seed 001 §4: from (0.20, 0, −0.43) m to (−0.20, 0, −0.43) m and back,
    // a semi-ellipse rising 0.05–0.08 m.
    let model = isir88();
    let prm = *model.parameters();
    for rise in [0.05, 0.065, 0.08] {
        for k in 0..=200 {
            let s = core::f64::consts::PI * k as f64 / 200.0;
            let p = V3::new(0.20 * s.cos(), 0.0, -0.43 + rise * s.sin());
            let q = model.inverse_kinematics(&p).unwrap();
            assert!((fk(&model, &q) - p).norm() < 1e-10);
            // Well away from both singularities: forearms at least ~45° from
            // the upper arms, and the Jacobian well conditioned.
            assert!(elbow_out_margin(&prm, &q, &p) > 0.7, "{p}: {q}");
            let (_, j) = model.jacobian(&q).unwrap();
            let sv = j.singular_values();
            assert!(sv.max() / sv.min() < 10.0, "{p}: singular values {sv}");
            // Joint angles in a plausible range for the upper arms.
            assert!(q.iter().all(|x| (-0.5..1.6).contains(x)), "{p}: {q}");
        }
    }
}

#[test]
fn joint_angle_convention_is_from_horizontal_positive_downward() {
    let model = isir88();
    let prm = *model.parameters();
    // q = 0: upper arms horizontal, so the platform hangs sqrt(L_B² − (R − r + L_A)²) below the base.
    let p = fk(&model, &V3::zeros());
    let reach = prm.base_radius - prm.platform_radius + prm.upper_arm_length;
    let depth = (prm.forearm_length.powi(2) - reach * reach).sqrt();
    assert!(
        p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && (p.z + depth).abs() < 1e-12,
        "{p}"
    );
    // Lowering all arms lowers the platform.
    let lower = fk(&model, &V3::repeat(0.3));
    assert!(lower.z < p.z);
    // Gravity pulls the arms down (q grows), so holding them costs negative torque.
    let g = model.gravity(&V3::repeat(0.3));
    assert!(g.iter().all(|x| *x < 0.0), "{g}");
}

#[test]
fn isir88_uses_table_1_of_seed_001() {
    let prm = DeltaParameters::isir88();
    assert_eq!(prm.upper_arm_length, 0.205);
    assert_eq!(prm.forearm_length, 0.380);
    assert_eq!(prm.platform_mass, 0.042);
    assert_eq!(prm.upper_arm_mass, 0.098);
    assert_eq!(prm.forearm_mass, 0.028);
    assert_eq!(prm.elbow_mass, 0.015);
    assert_eq!(prm.gear_ratio, 12.0);
    assert_eq!(isir88().implementation(), Implementation::ClosedForm);
    // Lumped masses: half of each forearm at the platform, half at the elbow.
    let model = isir88();
    assert!((model.moving_mass() - (0.042 + 1.5 * 0.028)).abs() < 1e-15);
    let elbow = 0.015 + 0.014;
    let ib = 144.0 * prm.motor_inertia + prm.upper_arm_inertia + elbow * 0.205 * 0.205;
    assert!((model.arm_inertia() - ib).abs() < 1e-15);
    assert!((model.arm_first_moment() - (0.098 * prm.upper_arm_com + elbow * 0.205)).abs() < 1e-15);
}

#[test]
fn invalid_parameters_are_rejected() {
    let good = DeltaParameters::isir88();
    assert_eq!(good.validate(), Ok(()));
    let cases = [
        (
            DeltaParameters {
                forearm_length: 0.0,
                ..good
            },
            DeltaParameterError::NonPositiveLength,
        ),
        (
            DeltaParameters {
                upper_arm_length: -0.1,
                ..good
            },
            DeltaParameterError::NonPositiveLength,
        ),
        (
            DeltaParameters {
                base_radius: f64::NAN,
                ..good
            },
            DeltaParameterError::NonPositiveLength,
        ),
        (
            DeltaParameters {
                platform_mass: 0.0,
                ..good
            },
            DeltaParameterError::InvalidMass,
        ),
        (
            DeltaParameters {
                elbow_mass: -0.01,
                ..good
            },
            DeltaParameterError::InvalidMass,
        ),
        (
            DeltaParameters {
                upper_arm_inertia: 0.098 * 0.1025 * 0.1025 * 0.5,
                ..good
            },
            DeltaParameterError::InvalidInertia,
        ),
        (
            DeltaParameters {
                motor_inertia: -1e-6,
                ..good
            },
            DeltaParameterError::InvalidInertia,
        ),
        (
            DeltaParameters {
                gear_ratio: 0.0,
                ..good
            },
            DeltaParameterError::InvalidGearRatio,
        ),
        (
            DeltaParameters {
                gravity: -9.81,
                ..good
            },
            DeltaParameterError::InvalidGravity,
        ),
        (
            DeltaParameters {
                arm_angles: [0.0, 0.0, 2.0],
                ..good
            },
            DeltaParameterError::DegenerateArmAngles,
        ),
        (
            DeltaParameters {
                base_radius: 0.7,
                ..good
            },
            DeltaParameterError::CannotClose,
        ),
    ];
    for (params, error) in cases {
        assert_eq!(params.validate(), Err(error), "{params:?}");
        assert_eq!(DeltaModel::new(params), Err(error));
    }
}

#[test]
fn out_of_workspace_states_are_reported_and_stay_finite() {
    let model = isir88();
    // Too far for any chain.
    assert_eq!(
        model.inverse_kinematics(&V3::new(0.0, 0.0, -1.0)),
        Err(DynamicsError::OutOfWorkspace)
    );
    assert_eq!(
        model.inverse_kinematics(&V3::new(f64::NAN, 0.0, -0.4)),
        Err(DynamicsError::OutOfWorkspace)
    );
    // Third arm folded back: the elbows are nearly collinear and too far apart to meet.
    let q: JointVector<3> = V3::new(0.0, 0.0, 3.1);
    assert_eq!(model.forward_kinematics(&q), Err(DynamicsError::OutOfWorkspace));
    assert!(model.jacobian(&q).is_err());
    assert!(model.jacobian_derivative(&q, &V3::repeat(1.0)).is_err());
    assert_eq!(
        model.forward_dynamics(&q, &V3::zeros(), &V3::zeros()),
        Err(DynamicsError::OutOfWorkspace)
    );
    let tau = model.inverse_dynamics(&q, &V3::repeat(1.0), &V3::repeat(1.0));
    assert!(tau.iter().all(|x| x.is_finite()));
    let m = model.mass_matrix(&q);
    assert!(m.iter().all(|x| x.is_finite()) && m.cholesky().is_some());
    assert!(model.potential_energy(&q).is_finite());
    let nan = V3::new(f64::NAN, 0.0, 0.0);
    assert!(
        model
            .inverse_dynamics(&nan, &nan, &nan)
            .iter()
            .all(|x| x.is_finite())
    );
    assert!(model.forward_dynamics(&nan, &V3::zeros(), &V3::zeros()).is_err());
}
