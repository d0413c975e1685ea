//! Shared helpers for rtarm's cross-crate tests.
//!
//! * [`shipped_arms`]: every arm file in `config/arms`, loaded.
//! * [`State`]: random states within joint limits, from unit samples (the
//!   test files draw the samples with proptest).
//! * [`rk4_step`]: a fixed-step integrator for energy checks.
//! * [`three_link_arm`]: a small serial arm for the core, plant and law tests.
//! * [`counting`]: the counting global allocator of the zero-allocation tests.
//! * [`process`]: child processes and the vcan lock of the end-to-end tests.
//! * [`dual`] and [`reference`]: forward-mode automatic differentiation and
//!   an Euler–Lagrange reference for the dynamics, independent of rtarm-core.

pub mod counting;
pub mod dual;
pub mod process;
pub mod reference;

use std::path::{Path, PathBuf};

use rtarm_config::ArmFile;
use rtarm_core::dynamics::{Dynamics, DynamicsError};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;

use proptest::strategy::Strategy;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// The repository's `config/arms` directory.
pub fn arms_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config/arms")
}

/// The repository root (the workspace directory).
pub fn workspace_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Paths of every `*.toml` in `config/arms`, sorted.
pub fn shipped_arm_paths() -> Vec<PathBuf> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(arms_dir())
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", arms_dir().display()))
        .map(|entry| entry.map(|e| e.path()).unwrap_or_else(|e| panic!("{e}")))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no arm files in {}", arms_dir().display());
    paths
}

/// Loads one arm file, panicking with the loader's message on error.
pub fn load(path: &Path) -> ArmFile {
    rtarm_config::load_arm(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every shipped arm, loaded.
pub fn shipped_arms() -> Vec<ArmFile> {
    shipped_arm_paths().iter().map(|p| load(p)).collect()
}

/// Largest joint speed of random states (rad/s or m/s).
pub const MAX_SPEED: f64 = 3.0;
/// Largest joint acceleration of random states (rad/s² or m/s²).
pub const MAX_ACCELERATION: f64 = 5.0;

/// Position limits per actuated coordinate: the actuator's where finite,
/// else ±π.
pub fn position_limits<const N: usize>(arm: &ArmModel<N>) -> [[f64; 2]; N] {
    arm.actuators.map(|a| {
        let lo = if a.position[0].is_finite() {
            a.position[0]
        } else {
            -std::f64::consts::PI
        };
        let hi = if a.position[1].is_finite() {
            a.position[1]
        } else {
            std::f64::consts::PI
        };
        [lo, hi]
    })
}

/// A state (θ, θ̇, θ̈) of an arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const N: usize> {
    /// Positions.
    pub q: JointVector<N>,
    /// Velocities.
    pub qd: JointVector<N>,
    /// Accelerations.
    pub qdd: JointVector<N>,
}

impl<const N: usize> State<N> {
    /// Maps `3N` samples in [0, 1] to positions within `limits`, velocities
    /// in ±[`MAX_SPEED`] and accelerations in ±[`MAX_ACCELERATION`].
    pub fn from_unit(limits: &[[f64; 2]; N], units: &[f64]) -> Self {
        assert_eq!(units.len(), 3 * N, "need 3N samples");
        let span = |u: f64, lo: f64, hi: f64| lo + u * (hi - lo);
        State {
            q: JointVector::<N>::from_fn(|i, _| span(units[i], limits[i][0], limits[i][1])),
            qd: JointVector::<N>::from_fn(|i, _| span(units[N + i], -MAX_SPEED, MAX_SPEED)),
            qdd: JointVector::<N>::from_fn(|i, _| {
                span(units[2 * N + i], -MAX_ACCELERATION, MAX_ACCELERATION)
            }),
        }
    }
}

/// A proptest runner with a fixed seed (the same cases on every run) and
/// no failure files; the failing case is printed, shrunk.
pub fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
}

/// Random states within `limits` (see [`State::from_unit`]).
pub fn states<const N: usize>(limits: [[f64; 2]; N]) -> impl Strategy<Value = State<N>> {
    proptest::collection::vec(0.0..=1.0_f64, 3 * N).prop_map(move |u| State::from_unit(&limits, &u))
}

/// What the property tests need from an arm beyond [`Dynamics`].
pub trait TestArm<const N: usize>: Dynamics<N> + Sized {
    /// Position limits for random states (finite).
    fn limits(&self) -> [[f64; 2]; N];
    /// The same arm with friction removed, for energy checks.
    fn frictionless(&self) -> Self;
    /// How long a zero-torque simulation from a random state stays in the
    /// model's domain (s).
    fn free_fall_duration(&self) -> f64 {
        0.5
    }
}

impl<const N: usize> TestArm<N> for ArmModel<N> {
    fn limits(&self) -> [[f64; 2]; N] {
        position_limits(self)
    }
    fn frictionless(&self) -> Self {
        self.without_friction()
    }
}

/// One classical Runge–Kutta step of θ̈ = FD(θ, θ̇, τ) with constant τ.
pub fn rk4_step<const N: usize, D: Dynamics<N>>(
    arm: &D,
    q: &JointVector<N>,
    qd: &JointVector<N>,
    tau: &JointVector<N>,
    dt: f64,
) -> Result<(JointVector<N>, JointVector<N>), DynamicsError> {
    let k1v = *qd;
    let k1a = arm.forward_dynamics(q, qd, tau)?;
    let k2v = qd + k1a * (dt / 2.0);
    let k2a = arm.forward_dynamics(&(q + k1v * (dt / 2.0)), &k2v, tau)?;
    let k3v = qd + k2a * (dt / 2.0);
    let k3a = arm.forward_dynamics(&(q + k2v * (dt / 2.0)), &k3v, tau)?;
    let k4v = qd + k3a * dt;
    let k4a = arm.forward_dynamics(&(q + k3v * dt), &k4v, tau)?;
    let q_next = q + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
    let qd_next = qd + (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * (dt / 6.0);
    Ok((q_next, qd_next))
}

/// The Delta: random states within 5°–80° of joint travel (the working
/// range the ISIR 88 file documents; the whole cube is inside the workspace
/// with cond M < 3). The light arm falls ~50 rad/s² at zero torque, so its
/// free-fall runs last 0.1 s, before it leaves that range.
#[derive(Clone, Copy, Debug)]
pub struct ClosedForm<D>(pub D);

impl<const N: usize, D: Dynamics<N>> Dynamics<N> for ClosedForm<D> {
    fn inverse_dynamics_terms(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        qdd: &JointVector<N>,
        terms: rtarm_core::dynamics::Terms,
    ) -> JointVector<N> {
        self.0.inverse_dynamics_terms(q, qd, qdd, terms)
    }
    fn mass_matrix(&self, q: &JointVector<N>) -> rtarm_core::linalg::JointMatrix<N> {
        self.0.mass_matrix(q)
    }
    fn potential_energy(&self, q: &JointVector<N>) -> f64 {
        self.0.potential_energy(q)
    }
    fn implementation(&self) -> rtarm_core::dynamics::Implementation {
        self.0.implementation()
    }
    fn forward_dynamics(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        tau: &JointVector<N>,
    ) -> Result<JointVector<N>, DynamicsError> {
        self.0.forward_dynamics(q, qd, tau)
    }
}

impl<const N: usize, D: Dynamics<N> + Copy> TestArm<N> for ClosedForm<D> {
    fn limits(&self) -> [[f64; 2]; N] {
        [[5.0_f64.to_radians(), 80.0_f64.to_radians()]; N]
    }
    fn frictionless(&self) -> Self {
        // The virtual-work model has no friction terms.
        *self
    }
    fn free_fall_duration(&self) -> f64 {
        0.1
    }
}

/// A check run on a shipped arm's own model: a serial arm's [`ArmModel`]
/// (the generic RNEA), the Delta's closed form ([`ClosedForm`]).
pub trait ModelCheck {
    /// What it returns.
    type Output;
    /// Runs on `arm`.
    fn check<const N: usize, A: TestArm<N> + Copy>(self, arm: &A) -> Self::Output;
}

/// Runs `check` on `file`'s model (through `AnyArm::dispatch`).
pub fn on_model<C: ModelCheck>(file: &ArmFile, check: C) -> C::Output {
    struct OnModel<C>(C);
    impl<C: ModelCheck> rtarm_config::ArmTask for OnModel<C> {
        type Output = C::Output;
        fn run<const N: usize, D>(self, arm: rtarm_config::Served<'_, N, D>) -> C::Output
        where
            D: Dynamics<N> + Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static,
        {
            match arm.serial {
                Some(m) => self.0.check(m),
                None => self.0.check(&ClosedForm(arm.dynamics)),
            }
        }
    }
    file.model.dispatch(1.0, OnModel(check))
}

/// A 3-link arm (shoulder yaw, shoulder pitch, elbow) with gravity along −z
/// and asymmetric link inertias: the fixture of the core, plant and law
/// tests.
pub fn three_link_arm() -> ArmModel<3> {
    use core::f64::consts::FRAC_PI_2;
    use rtarm_core::linalg::{Mat3, Vec3};
    use rtarm_core::model::{DhParameters, Link, SerialChain};
    let dh = [
        DhParameters::revolute(0.0, FRAC_PI_2, 0.3, 0.0),
        DhParameters::revolute(0.4, 0.0, 0.0, 0.0),
        DhParameters::revolute(0.3, 0.0, 0.0, 0.0),
    ];
    let i1 = Mat3::new(0.05, 0.001, 0.0, 0.001, 0.04, 0.002, 0.0, 0.002, 0.03);
    let i2 = Mat3::new(0.02, 0.0, 0.001, 0.0, 0.08, 0.0, 0.001, 0.0, 0.08);
    let i3 = Mat3::new(0.01, 0.0, 0.0, 0.0, 0.04, 0.001, 0.0, 0.001, 0.04);
    let link = |m, com: [f64; 3], i| Link::new(m, Vec3::from(com), i).unwrap_or_else(|e| panic!("{e}"));
    let links = [
        link(5.0, [0.0, -0.05, 0.0], i1),
        link(4.0, [-0.2, 0.0, 0.01], i2),
        link(2.0, [-0.15, 0.01, 0.0], i3),
    ];
    ArmModel::rigid(SerialChain::from_standard_dh(
        &dh,
        &links,
        Vec3::new(0.0, 0.0, -9.81),
    ))
}
