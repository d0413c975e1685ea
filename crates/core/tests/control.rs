//! Control laws, ILC, trajectories and metrics of rtarm-core, each checked
//! against an independent computation.

use rtarm_core::control::{
    AntiWindup, ComputedTorque, ControlLaw, Evaluation, Feedforward, FeedforwardDynamics, IndependentJoint,
    PassivityBased, PdFeedforward, PdGains, Pid, ReducedComputedTorque, ReducedFeedforward, Reference,
    Scheme, State, TorqueLimits, model_term,
};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::ilc::{Convergence, IlcControl, IlcError, IlcMemory, Learning, LearningLaw, QFilter};
use rtarm_core::linalg::{JointMatrix, JointVector, Vec3};
use rtarm_core::metrics::TrackingMetrics;
use rtarm_core::model::ArmModel;
use rtarm_core::trajectory::{
    CartesianPath, CartesianTrajectory, InverseKinematics, Quintic, SCurve, SemiEllipse, SemiEllipseCycle,
    Trajectory, Trapezoidal, ViaPoints, khosla_t1, khosla_t2,
};

type V3 = JointVector<3>;

fn arm() -> ArmModel<3> {
    rtarm_tests::three_link_arm()
}

fn situation() -> (Reference<3>, State<3>) {
    let reference = Reference {
        q: V3::new(0.3, -0.4, 1.1),
        qd: V3::new(0.8, -0.5, 1.2),
        qdd: V3::new(-2.0, 3.0, 1.5),
    };
    let measured = State {
        q: V3::new(0.28, -0.37, 1.13),
        qd: V3::new(0.7, -0.45, 1.25),
    };
    (reference, measured)
}

fn close(a: &V3, b: &V3, tol: f64) -> bool {
    (a - b).norm() <= tol * (1.0 + b.norm())
}

/// C(q, q̇) from Christoffel symbols of numerically differentiated M(q):
/// C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k.
fn christoffel_c(model: &ArmModel<3>, q: &V3, qd: &V3) -> JointMatrix<3> {
    let h = 1e-6;
    let dm = |k: usize| {
        let mut p = *q;
        let mut m = *q;
        p[k] += h;
        m[k] -= h;
        (model.mass_matrix(&p) - model.mass_matrix(&m)) / (2.0 * h)
    };
    let d = [dm(0), dm(1), dm(2)];
    JointMatrix::<3>::from_fn(|i, j| {
        (0..3)
            .map(|k| 0.5 * (d[k][(i, j)] + d[j][(i, k)] - d[i][(j, k)]) * qd[k])
            .sum()
    })
}

#[test]
fn computed_torque_is_mass_matrix_times_servo_plus_bias_plus_gravity() {
    let model = arm();
    let (r, y) = situation();
    let gains = PdGains::new(V3::new(100.0, 120.0, 140.0), V3::new(20.0, 22.0, 24.0));
    let u = r.qdd + gains.kv.component_mul(&(r.qd - y.qd)) + gains.kp.component_mul(&(r.q - y.q));
    let expected = model.mass_matrix(&y.q) * u + model.bias(&y.q, &y.qd) + model.gravity(&y.q);
    let mut ct = ComputedTorque::new(gains, TorqueLimits::unlimited());
    let c = ct.torque(&model, &r, &y, 0.002);
    assert!(close(&c.torque, &expected, 1e-12), "{} vs {expected}", c.torque);
    assert!(!c.any_saturated());

    // RCT drops h only (seed 003 eq. 8).
    let expected_rct = model.mass_matrix(&y.q) * u + model.gravity(&y.q);
    let mut rct = ReducedComputedTorque::new(gains, TorqueLimits::unlimited());
    assert!(close(
        &rct.torque(&model, &r, &y, 0.002).torque,
        &expected_rct,
        1e-12
    ));
    assert!(
        (expected - expected_rct).norm() > 1e-3,
        "the situation must exercise h"
    );
}

#[test]
fn independent_joint_uses_the_diagonal_inertia_at_the_typical_configuration() {
    let model = arm();
    let (r, y) = situation();
    let q_typical = V3::new(0.0, 0.5, -0.5);
    let m = model.mass_matrix(&q_typical);
    let j = V3::new(m[(0, 0)], m[(1, 1)], m[(2, 2)]);
    let gains = PdGains::uniform(400.0, 40.0);
    let mut ijc = IndependentJoint::new(&model, &q_typical, gains, TorqueLimits::unlimited());
    assert_eq!(ijc.inertia, j);
    let expected =
        V3::from_fn(|i, _| j[i] * (400.0 * (r.q[i] - y.q[i]) + 40.0 * (r.qd[i] - y.qd[i]) + r.qdd[i]));
    assert!(close(&ijc.torque(&model, &r, &y, 0.002).torque, &expected, 1e-14));
    // Overridable J.
    ijc.inertia = V3::new(1.0, 2.0, 3.0);
    let expected = V3::from_fn(|i, _| {
        (i as f64 + 1.0) * (400.0 * (r.q[i] - y.q[i]) + 40.0 * (r.qd[i] - y.qd[i]) + r.qdd[i])
    });
    assert!(close(&ijc.torque(&model, &r, &y, 0.002).torque, &expected, 1e-14));
}

#[test]
fn feedforward_dynamics_and_its_reduced_form() {
    let model = arm();
    let (r, y) = situation();
    let q_typical = V3::new(0.0, 0.5, -0.5);
    let gains = PdGains::uniform(300.0, 30.0);
    let m = model.mass_matrix(&q_typical);
    let j = V3::new(m[(0, 0)], m[(1, 1)], m[(2, 2)]);
    let fb = V3::from_fn(|i, _| j[i] * (300.0 * (r.q[i] - y.q[i]) + 30.0 * (r.qd[i] - y.qd[i])));

    // FED (seed 003 eq. 9): D(q_d) q̈_d + h(q_d, q̇_d) + g(q_d) + J[K_p e + K_v ė].
    let fed_expected = model.mass_matrix(&r.q) * r.qdd + model.bias(&r.q, &r.qd) + model.gravity(&r.q) + fb;
    let mut fed = FeedforwardDynamics::new(&model, &q_typical, gains, TorqueLimits::unlimited());
    assert!(close(
        &fed.torque(&model, &r, &y, 0.002).torque,
        &fed_expected,
        1e-12
    ));

    // RFED (eq. 10): J[K_p e + K_v ė + q̈_d] + h(q_d, q̇_d) + g(q_d).
    let rfed_expected = fb + j.component_mul(&r.qdd) + model.bias(&r.q, &r.qd) + model.gravity(&r.q);
    let mut rfed = ReducedFeedforward::new(&model, &q_typical, gains, TorqueLimits::unlimited());
    assert!(close(
        &rfed.torque(&model, &r, &y, 0.002).torque,
        &rfed_expected,
        1e-12
    ));
}

#[test]
fn feedforward_and_passivity_use_the_christoffel_coriolis_matrix() {
    let model = arm();
    let (r, y) = situation();
    let c = christoffel_c(&model, &y.q, &y.qd);
    // Sanity of the independent C: C(q, q̇) q̇ = h(q, q̇).
    assert!(close(&(c * y.qd), &model.bias(&y.q, &y.qd), 1e-7));

    let model_ff = model.mass_matrix(&y.q) * r.qdd + c * r.qd + model.gravity(&y.q);
    let mut ff = Feedforward::new(Evaluation::Measured, TorqueLimits::unlimited());
    assert!(close(&ff.torque(&model, &r, &y, 0.01).torque, &model_ff, 1e-7));

    let mut ff_d = Feedforward::new(Evaluation::Desired, TorqueLimits::unlimited());
    let desired = model.mass_matrix(&r.q) * r.qdd + model.bias(&r.q, &r.qd) + model.gravity(&r.q);
    assert!(close(&ff_d.torque(&model, &r, &y, 0.01).torque, &desired, 1e-12));

    // Passivity-based (seed 000 eq. 4.3), gains in torque units.
    let gains = PdGains::new(V3::new(222.7, 189.8, 210.0), V3::new(2.5, 2.2, 2.2));
    let expected = model_ff + gains.kv.component_mul(&(r.qd - y.qd)) + gains.kp.component_mul(&(r.q - y.q));
    let mut pb = PassivityBased::new(gains, TorqueLimits::unlimited());
    assert!(close(&pb.torque(&model, &r, &y, 0.01).torque, &expected, 1e-7));
}

#[test]
fn mass_matrix_derivative_minus_twice_coriolis_is_skew_symmetric() {
    // The property the passivity proof (seed 000 eq. 4.4–4.6) rests on, with
    // C taken column by column from model_term.
    let model = arm();
    let q = V3::new(0.2, 0.9, -0.7);
    let qd = V3::new(1.1, -0.6, 0.9);
    let zero = V3::zeros();
    let g = model.gravity(&q);
    let c = JointMatrix::<3>::from_fn(|i, j| {
        let e = V3::from_fn(|k, _| if k == j { 1.0 } else { 0.0 });
        (model_term(&model, &q, &qd, &zero, &e) - g)[i]
    });
    let h = 1e-6;
    let mdot = (model.mass_matrix(&(q + qd * h)) - model.mass_matrix(&(q - qd * h))) / (2.0 * h);
    let n = mdot - c * 2.0;
    assert!((n + n.transpose()).norm() < 1e-7, "{}", n + n.transpose());
}

#[test]
fn pd_feedforward_is_pd_plus_inverse_dynamics_along_the_reference() {
    let model = arm();
    let (r, y) = situation();
    let gains = PdGains::uniform(2.2, 0.0145);
    let expected = (r.q - y.q) * 2.2 + (r.qd - y.qd) * 0.0145 + model.inverse_dynamics(&r.q, &r.qd, &r.qdd);
    let mut law = PdFeedforward::new(gains, TorqueLimits::unlimited());
    assert!(close(&law.torque(&model, &r, &y, 0.001).torque, &expected, 1e-12));
}

#[test]
fn pid_integrates_and_its_integral_does_not_wind_up() {
    let model = arm();
    let r = Reference::hold(V3::new(0.1, 0.0, 0.0));
    let y = State::at_rest(V3::zeros());
    let dt = 0.01;
    let mut pid = Pid::palletizer(TorqueLimits::unlimited());
    let mut t0 = 0.0;
    for step in 1..=3 {
        let c = pid.torque(&model, &r, &y, dt);
        // seed 000 eq. 4.2 by hand on joint 1: K_P e + K_I (step · e dt)
        let by_hand = 222.7 * 0.1 + 868.6 * (step as f64 * 0.1 * dt);
        assert!((c.torque[0] - by_hand).abs() < 1e-12);
        assert_eq!(c.torque[1], 0.0);
        t0 = c.torque[0];
    }
    assert!(t0 > 22.27);

    // Saturated and pushing: clamping freezes the integral.
    let limits = TorqueLimits::new(V3::repeat(10.0));
    let mut clamped = Pid::palletizer(limits);
    for _ in 0..100 {
        let c = clamped.torque(&model, &r, &y, dt);
        assert_eq!(c.torque[0], 10.0);
        assert!(c.saturated[0] && !c.saturated[1]);
    }
    assert_eq!(clamped.integral[0], 0.0);

    let mut free = Pid::palletizer(limits);
    free.anti_windup = AntiWindup::None;
    let mut back = Pid::palletizer(limits);
    back.anti_windup = AntiWindup::BackCalculation { gain: 50.0 };
    for _ in 0..100 {
        free.torque(&model, &r, &y, dt);
        back.torque(&model, &r, &y, dt);
    }
    assert!((free.integral[0] - 100.0 * 0.1 * dt).abs() < 1e-12);
    assert!(
        back.integral[0] < 0.5 * free.integral[0],
        "{} vs {}",
        back.integral[0],
        free.integral[0]
    );
    free.reset();
    assert_eq!(free.integral, V3::zeros());
}

#[test]
fn saturation_is_applied_per_joint_and_reported() {
    let model = arm();
    let (r, y) = situation();
    let gains = PdGains::uniform(100.0, 20.0);
    let mut unlimited = ComputedTorque::new(gains, TorqueLimits::unlimited());
    let free = unlimited.torque(&model, &r, &y, 0.002).torque;
    let limits = TorqueLimits::new(V3::new(free[0].abs() * 2.0, free[1].abs() / 2.0, f64::INFINITY));
    let mut limited = ComputedTorque::new(gains, limits);
    let c = limited.torque(&model, &r, &y, 0.002);
    assert_eq!(c.saturated, [false, true, false]);
    assert_eq!(c.requested, free);
    assert_eq!(c.torque[0], free[0]);
    assert_eq!(c.torque[1], free[1].signum() * free[1].abs() / 2.0);
    let nan = TorqueLimits::<3>::unlimited().apply(V3::new(f64::NAN, 1.0, 2.0));
    assert_eq!(nan.torque[0], 0.0);
    assert!(nan.saturated[0]);
}

#[test]
fn scheme_dispatches_to_the_law() {
    let model = arm();
    let (r, y) = situation();
    let gains = PdGains::uniform(100.0, 20.0);
    let mut direct = ComputedTorque::new(gains, TorqueLimits::unlimited());
    let mut scheme = Scheme::ComputedTorque(direct);
    assert_eq!(scheme.name(), "ct");
    assert_eq!(
        scheme.torque(&model, &r, &y, 0.002),
        direct.torque(&model, &r, &y, 0.002)
    );
}

// ---------------------------------------------------------------- trajectories

/// Checks q̇ and q̈ against central differences of q and q̇.
fn assert_continuous<T: Trajectory<N>, const N: usize>(traj: &T, dt: f64, tol: f64) {
    let steps = (traj.duration() / dt) as usize;
    for k in 1..steps {
        let t = k as f64 * dt;
        let (a, b, m) = (traj.sample(t - dt), traj.sample(t + dt), traj.sample(t));
        let qd_num = (b.q - a.q) / (2.0 * dt);
        let qdd_num = (b.qd - a.qd) / (2.0 * dt);
        assert!(
            (qd_num - m.qd).norm() < tol,
            "q̇ at t = {t}: {} vs {}",
            qd_num,
            m.qd
        );
        // Acceleration may jump (trapezoid, bang-bang): check it elsewhere.
        let jumps = (b.qdd - a.qdd).norm() > 0.1 * (m.qdd.norm() + 1.0);
        assert!(
            jumps || (qdd_num - m.qdd).norm() < tol * 100.0,
            "q̈ at t = {t}: {} vs {}",
            qdd_num,
            m.qdd
        );
        // No jumps in position or velocity between neighbouring samples.
        assert!((b.q - a.q).norm() < 2.0 * dt * (m.qd.norm() + 1.0) + 1e-9);
    }
}

#[test]
fn s_curve_respects_every_limit_and_all_joints_arrive_together() {
    let start = V3::new(0.0, 1.0, -0.5);
    let end = V3::new(1.5, 0.2, -0.4);
    let v = V3::new(1.0, 2.0, 0.05);
    let a = V3::new(3.0, 2.0, 5.0);
    let j = V3::new(20.0, 30.0, 10.0);
    let s = SCurve::new(start, end, v, a, j).unwrap();
    let total = s.duration();
    assert!(total > 0.0);
    assert_eq!(s.sample(0.0).q, start);
    assert!((s.sample(total).q - end).norm() < 1e-12);
    assert_eq!(s.sample(total + 1.0).qd, V3::zeros());
    let dt = 1e-4;
    let mut peak = V3::zeros();
    let mut prev = s.sample(0.0);
    let mut k = 1;
    while (k as f64) * dt <= total + dt {
        let t = k as f64 * dt;
        let r = s.sample(t);
        for i in 0..3 {
            assert!(
                r.qd[i].abs() <= v[i] * (1.0 + 1e-9),
                "velocity of joint {i} at {t}"
            );
            assert!(
                r.qdd[i].abs() <= a[i] * (1.0 + 1e-9),
                "acceleration of joint {i} at {t}"
            );
            let jerk = (r.qdd[i] - prev.qdd[i]) / dt;
            assert!(
                jerk.abs() <= j[i] * (1.0 + 1e-6),
                "jerk of joint {i} at {t}: {jerk}"
            );
            peak[i] = peak[i].max(r.qd[i].abs() / v[i]).max(r.qdd[i].abs() / a[i]);
        }
        // Synchronised: every joint on the same straight line.
        let progress = (r.q - start).component_div(&(end - start));
        assert!((progress[0] - progress[1]).abs() < 1e-12 && (progress[1] - progress[2]).abs() < 1e-12);
        prev = r;
        k += 1;
    }
    // Some joint reaches one of its limits (the profile is time-optimal).
    assert!(peak.max() > 0.999, "{peak}");
    assert_continuous(&s, 1e-4, 1e-3);
}

#[test]
fn s_curve_short_moves_never_reach_the_limits() {
    let s = SCurve::new(
        V3::zeros(),
        V3::new(0.001, 0.0, 0.0),
        V3::repeat(1.0),
        V3::repeat(1.0),
        V3::repeat(1.0),
    )
    .unwrap();
    let t = s.duration();
    // Jerk-limited only: 2 j (T/4)³ = 0.001 ⇒ T = 4 (0.0005)^(1/3).
    assert!((t - 4.0 * 0.0005f64.cbrt()).abs() < 1e-12, "{t}");
    assert!((s.sample(t).q[0] - 0.001).abs() < 1e-15);
    assert!(
        SCurve::new(
            V3::zeros(),
            V3::zeros(),
            V3::repeat(1.0),
            V3::repeat(1.0),
            V3::repeat(1.0)
        )
        .unwrap()
        .duration()
            == 0.0
    );
    assert!(
        SCurve::new(
            V3::zeros(),
            V3::repeat(1.0),
            V3::repeat(-1.0),
            V3::repeat(1.0),
            V3::repeat(1.0)
        )
        .is_err()
    );
}

#[test]
fn trapezoidal_and_parabolic_profiles() {
    let start = V3::new(0.0, 0.0, 0.0);
    let end = V3::new(2.0, -1.0, 0.0);
    let tr = Trapezoidal::new(start, end, V3::repeat(1.0), V3::repeat(2.0)).unwrap();
    // Joint 1 limits: 2 rad at 1 rad/s, 2 rad/s²: T = 2/1 + 1/2.
    assert!((tr.duration() - 2.5).abs() < 1e-12);
    assert!((tr.sample(1.25).qd[0] - 1.0).abs() < 1e-12);
    assert!((tr.sample(2.5).q - end).norm() < 1e-12);
    assert_continuous(&tr, 1e-4, 1e-3);
    // Infinite velocity limit: bang-bang, T = 2 sqrt(D / A).
    let pb = Trapezoidal::new(start, end, V3::repeat(f64::INFINITY), V3::repeat(2.0)).unwrap();
    assert!((pb.duration() - 2.0).abs() < 1e-12);
    assert!((pb.sample(0.5).qdd[0] - 2.0).abs() < 1e-12 && (pb.sample(1.5).qdd[0] + 2.0).abs() < 1e-12);
}

#[test]
fn quintic_and_via_points() {
    let q = Quintic::new(V3::zeros(), V3::new(1.0, -2.0, 0.5), 2.0).unwrap();
    assert!((q.sample(1.0).q - V3::new(0.5, -1.0, 0.25)).norm() < 1e-15);
    // Peak speed of the rest-to-rest quintic is 15/8 · D / T.
    assert!((q.sample(1.0).qd[0] - 15.0 / 16.0).abs() < 1e-14);
    assert_continuous(&q, 1e-4, 1e-3);
    let points = [
        V3::zeros(),
        V3::new(1.0, 0.5, 0.0),
        V3::new(2.0, -0.5, 0.0),
        V3::new(2.0, 0.0, 1.0),
    ];
    let via = ViaPoints::new(points, [0.0, 1.0, 2.5, 3.0]).unwrap();
    for (p, t) in points.iter().zip([0.0, 1.0, 2.5, 3.0]) {
        assert!((via.sample(t).q - p).norm() < 1e-12);
    }
    // Joint 1 keeps its direction through point 1: non-zero speed there.
    assert!(via.sample(1.0).qd[0] > 0.5);
    assert_continuous(&via, 1e-4, 1e-3);
    assert!(ViaPoints::new(points, [0.0, 1.0, 1.0, 3.0]).is_err());
}

#[test]
fn khosla_trajectories_move_the_right_joints() {
    let home = V3::new(0.1, 0.2, 0.3);
    let t1 = khosla_t1(home, 1.0, 3.75).unwrap();
    let t2 = khosla_t2(home, 0.5, 3.0).unwrap();
    for k in 0..=375 {
        let t = k as f64 * 0.01;
        let r = t1.sample(t);
        assert_eq!(r.q[0], home[0]);
        assert_eq!(r.q[2], home[2]);
        let r2 = t2.sample(t.min(3.0));
        assert!(
            (r2.q[0] - home[0] + r2.q[1] - home[1]).abs() < 1e-12,
            "opposite directions"
        );
        assert_eq!(r2.q[2], home[2]);
    }
    assert!((t1.sample(1.875).q[1] - 1.2).abs() < 1e-12);
    // The paper's "1 rad/s".
    let peak = (0..3750)
        .map(|k| t1.sample(k as f64 * 1e-3).qd[1].abs())
        .fold(0.0, f64::max);
    assert!((peak - 1.0).abs() < 1e-3, "{peak}");
    assert!((t2.sample(3.0).q - home).norm() < 1e-12);
    assert!(khosla_t1(JointVector::<1>::zeros(), 1.0, 1.0).is_err());
}

struct Identity;
impl InverseKinematics<3> for Identity {
    fn inverse_kinematics(&self, p: &Vec3) -> Option<V3> {
        Some(V3::new(p.x, p.y, p.z))
    }
}

/// A nonlinear stand-in for an IK, reachable only below z = −0.2.
struct Bent;
impl InverseKinematics<3> for Bent {
    fn inverse_kinematics(&self, p: &Vec3) -> Option<V3> {
        (p.z < -0.2).then(|| {
            V3::new(
                libm::atan2(p.x, -p.z),
                p.x * p.x + p.z,
                libm::sin(3.0 * p.x) * p.z,
            )
        })
    }
}

#[test]
fn seed_001_semi_ellipse_cycle() {
    let cycle = SemiEllipseCycle::seed_001();
    assert!((cycle.duration() - 0.88).abs() < 0.002, "{}", cycle.duration());
    assert!((cycle.path.length() - 0.4844).abs() < 1e-3);
    let start = Vec3::new(0.20, 0.0, -0.43);
    let end = Vec3::new(-0.20, 0.0, -0.43);
    let half = cycle.duration() / 2.0;
    assert!((cycle.sample(0.0).position - start).norm() < 1e-12);
    assert!((cycle.sample(half).position - end).norm() < 1e-9);
    assert!((cycle.sample(cycle.duration()).position - start).norm() < 1e-9);
    assert!(cycle.sample(half / 2.0).position.z > -0.43 + 0.09);
    // Tangential acceleration (along the path) never exceeds 10 m/s²; the
    // speed is continuous and the position stays on the ellipse.
    let mut max_tangential: f64 = 0.0;
    for k in 0..=880 {
        let c = cycle.sample(k as f64 * 1e-3);
        let speed = c.velocity.norm();
        if speed > 1e-6 {
            max_tangential = max_tangential.max(c.acceleration.dot(&c.velocity).abs() / speed);
        }
        let p = c.position - Vec3::new(0.0, 0.0, -0.43);
        assert!(((p.x / 0.2).powi(2) + (p.z / 0.1).powi(2) - 1.0).abs() < 1e-9);
    }
    assert!(
        max_tangential <= 10.0 + 1e-6 && max_tangential > 9.9,
        "{max_tangential}"
    );

    // Through the identity IK the joint reference is the path itself.
    let traj = CartesianTrajectory::new(Identity, cycle, 1e-3).unwrap();
    for k in [1, 100, 220, 439, 500, 870] {
        let t = k as f64 * 1e-3;
        let (r, c) = (traj.sample(t), cycle.sample(t));
        assert!((r.q - V3::new(c.position.x, c.position.y, c.position.z)).norm() < 1e-12);
        assert!((r.qd - V3::new(c.velocity.x, c.velocity.y, c.velocity.z)).norm() < 1e-6);
        assert!((r.qdd - V3::new(c.acceleration.x, c.acceleration.y, c.acceleration.z)).norm() < 1e-3);
    }
    // Through a nonlinear IK the derivatives agree with differences in time.
    let bent = CartesianTrajectory::new(Bent, cycle, 1e-3).unwrap();
    assert_continuous(&bent, 1e-4, 2e-3);
    let unreachable = SemiEllipseCycle::new(
        SemiEllipse::new(
            Vec3::new(0.1, 0.0, -0.25),
            Vec3::new(-0.1, 0.0, -0.25),
            Vec3::z(),
            0.1,
        )
        .unwrap(),
        f64::INFINITY,
        10.0,
    )
    .unwrap();
    assert!(CartesianTrajectory::new(Bent, unreachable, 1e-3).is_err());
}

// ------------------------------------------------------------------------- ILC

#[test]
fn ilc_buffer_errors() {
    let mut small = [0.0; 10];
    assert_eq!(
        IlcMemory::new(&mut small, 3, 4).unwrap_err(),
        IlcError::BufferTooSmall { needed: 36 }
    );
    assert_eq!(
        IlcMemory::new(&mut small, 0, 4).unwrap_err(),
        IlcError::InvalidShape
    );
    let mut big = [0.0; 1000];
    assert_eq!(
        IlcMemory::new(&mut big, 8, 4).unwrap_err(),
        IlcError::TooManyJoints
    );
    let mut m = IlcMemory::new(&mut big, 3, 4).unwrap();
    assert_eq!(m.record(4, &[0.0; 3], &[0.0; 3]), Err(IlcError::SampleOutOfRange));
    assert!(matches!(
        m.record(0, &[0.0; 2], &[0.0; 3]),
        Err(IlcError::LengthMismatch { .. })
    ));
    assert!(m.input(4).is_none());
    assert!(matches!(
        m.load_from(&[0.0; 5]),
        Err(IlcError::LengthMismatch {
            expected: 12,
            found: 5
        })
    ));
}

#[test]
fn phase_lead_update_matches_seed_000_eq_4_8() {
    let (joints, samples) = (2, 50);
    let mut storage = vec![0.0; IlcMemory::required_len(joints, samples)];
    let mut m = IlcMemory::new(&mut storage, joints, samples).unwrap();
    let e = |k: usize, j: usize| ((k as f64) * 0.3 + j as f64).sin() * 0.01;
    // A shorter trajectory: 40 of the 50 samples.
    for k in 0..40 {
        m.record(k, &[e(k, 0), e(k, 1)], &[0.0, 0.0]).unwrap();
    }
    let law = LearningLaw::phase_lead_per_joint(&[4.5, 2.0], &[10, 3]).unwrap();
    let report = m.end_iteration(&Learning::new(law));
    assert_eq!(report.samples, 40);
    assert_eq!(report.convergence, Convergence::First);
    let direct_rmse: f64 = (0..2)
        .map(|j| ((0..40).map(|k| e(k, j).powi(2)).sum::<f64>() / 40.0).sqrt())
        .sum();
    assert!((report.system_rmse - direct_rmse).abs() < 1e-15);
    for k in 0..40 {
        let u = m.input(k).unwrap();
        assert!((u[0] - 4.5 * e((k + 10).min(39), 0)).abs() < 1e-15, "k = {k}");
        assert!((u[1] - 2.0 * e((k + 3).min(39), 1)).abs() < 1e-15);
    }
    for k in 40..50 {
        assert_eq!(m.input(k).unwrap(), &[0.0, 0.0]);
    }
    // The second iteration adds on top of the first.
    let before: Vec<f64> = m.as_slice().to_vec();
    for k in 0..40 {
        m.record(k, &[0.001, 0.0], &[0.0, 0.0]).unwrap();
    }
    let report = m.end_iteration(&Learning::new(law));
    assert_eq!(report.iteration, 1);
    assert_eq!(m.iteration(), 2);
    assert!((m.input(5).unwrap()[0] - before[10] - 4.5 * 0.001).abs() < 1e-15);
}

#[test]
fn pd_type_update_matches_seed_001_eq_6_and_survives_save_restore() {
    let mut storage = vec![0.0; IlcMemory::required_len(3, 20)];
    let mut m = IlcMemory::new(&mut storage, 3, 20).unwrap();
    for k in 0..20 {
        let e = [k as f64 * 1e-3, -1e-3, 0.0];
        let ed = [1e-2, 0.0, k as f64 * 1e-2];
        m.record(k, &e, &ed).unwrap();
    }
    m.end_iteration(&Learning::new(LearningLaw::SEED_001));
    for k in 0..20 {
        let u = m.input(k).unwrap();
        assert!((u[0] - (0.074 * k as f64 * 1e-3 + 0.0015 * 1e-2)).abs() < 1e-16);
        assert!((u[1] + 0.074e-3).abs() < 1e-16);
        assert!((u[2] - 0.0015 * k as f64 * 1e-2).abs() < 1e-16);
    }
    let saved: Vec<f64> = m.as_slice().to_vec();
    assert_eq!(saved.len(), 60);
    let mut other_storage = vec![1.0; IlcMemory::required_len(3, 20)];
    let mut restored = IlcMemory::new(&mut other_storage, 3, 20).unwrap();
    restored.load_from(&saved).unwrap();
    assert_eq!(restored.as_slice(), &saved[..]);
    assert_eq!(restored.input(7), m.input(7));
}

#[test]
fn q_filters_are_zero_phase_and_keep_constants() {
    let n = 101;
    for filter in [
        QFilter::ForwardBackward { alpha: 0.8 },
        QFilter::MovingAverage { half_width: 5 },
    ] {
        let mut storage = vec![0.0; IlcMemory::required_len(2, n)];
        let mut m = IlcMemory::new(&mut storage, 2, n).unwrap();
        for k in 0..n {
            // Joint 0: a pulse at the centre; joint 1: a constant.
            let pulse = if k == 50 { 1.0 } else { 0.0 };
            m.record(k, &[pulse, 0.2], &[0.0, 0.0]).unwrap();
        }
        m.end_iteration(&Learning::new(LearningLaw::phase_lead(1.0, 0)).with_filter(filter));
        let u: Vec<[f64; 2]> = (0..n)
            .map(|k| [m.input(k).unwrap()[0], m.input(k).unwrap()[1]])
            .collect();
        // The centroid stays at the centre, spread symmetrically: no phase shift.
        let mass: f64 = u.iter().map(|x| x[0]).sum();
        let centroid: f64 = u.iter().enumerate().map(|(k, x)| k as f64 * x[0]).sum::<f64>() / mass;
        // (A causal first-order pass at α = 0.8 would shift it by α/(1 − α) = 4.)
        assert!((centroid - 50.0).abs() < 1e-2, "{filter:?}: {centroid}");
        for d in 1..20 {
            assert!(
                (u[50 - d][0] - u[50 + d][0]).abs() < 0.05 * u[50][0],
                "{filter:?} at ±{d}"
            );
        }
        assert!(u[50][0] < 0.5, "{filter:?} must smooth the pulse");
        assert!(
            u.iter().all(|x| (x[1] - 0.2).abs() < 1e-12),
            "{filter:?} keeps constants"
        );
    }
}

#[test]
fn growing_errors_are_reported_as_diverging() {
    let mut storage = vec![0.0; IlcMemory::required_len(1, 10)];
    let mut m = IlcMemory::new(&mut storage, 1, 10).unwrap();
    let mut learning = Learning::new(LearningLaw::phase_lead(1.0, 0));
    learning.freeze_when_diverging = true;
    let mut verdicts = Vec::new();
    for scale in [1.0, 0.5, 0.6, 1.5, f64::NAN] {
        for k in 0..10 {
            m.record(k, &[scale * 0.01], &[0.0]).unwrap();
        }
        let r = m.end_iteration(&learning);
        verdicts.push((r.convergence, r.updated));
    }
    assert_eq!(
        verdicts,
        [
            (Convergence::First, true),
            (Convergence::Converging, true),
            (Convergence::Stalled, true),
            (Convergence::Diverging, false),
            (Convergence::Diverging, false),
        ]
    );
}

#[test]
fn ilc_control_adds_the_learned_input_and_records_the_errors() {
    let model = arm();
    let mut storage = vec![0.0; IlcMemory::required_len(3, 5)];
    let memory = IlcMemory::new(&mut storage, 3, 5).unwrap();
    let pd = Pid::pd(V3::repeat(2.2), V3::repeat(0.0145), TorqueLimits::unlimited());
    let mut ilc = IlcControl::new(pd, Learning::new(LearningLaw::pd_type(0.5, 0.0)), memory).unwrap();
    let r = Reference::hold(V3::new(0.1, 0.2, 0.3));
    let y = State::at_rest(V3::zeros());
    for _ in 0..5 {
        let c = ilc.torque(&model, &r, &y, 0.001);
        assert!(close(&c.torque, &(r.q * 2.2), 1e-15));
    }
    let report = ilc.end_iteration();
    assert_eq!(report.samples, 5);
    let c = ilc.torque(&model, &r, &y, 0.001);
    // τ = PD + u, u = Λ e from the previous iteration (seed 001 eq. 5, 6).
    assert!(close(&c.torque, &(r.q * 2.2 + r.q * 0.5), 1e-15));
    for _ in 0..10 {
        ilc.torque(&model, &r, &y, 0.001);
    }
    assert!(ilc.overflowed());
    let mut storage2 = vec![0.0; IlcMemory::required_len(2, 5)];
    let wrong = IlcMemory::new(&mut storage2, 2, 5).unwrap();
    assert!(IlcControl::new(pd, Learning::new(LearningLaw::SEED_000), wrong).is_err());
}

#[test]
fn streaming_metrics_match_a_direct_computation() {
    let errors: Vec<V3> = (0..200)
        .map(|k| V3::new((k as f64 * 0.1).sin(), (k as f64) * 1e-3, -0.5))
        .collect();
    let mut m = TrackingMetrics::<3>::new();
    for e in &errors {
        m.update(e);
    }
    let direct = V3::from_fn(|j, _| (errors.iter().map(|e| e[j] * e[j]).sum::<f64>() / 200.0).sqrt());
    assert!((m.rmse() - direct).norm() < 1e-14);
    assert!((m.system_rmse() - direct.sum()).abs() < 1e-14);
    assert!((m.max_error()[1] - 0.199).abs() < 1e-15);
    assert_eq!(m.max_error()[2], 0.5);
}
