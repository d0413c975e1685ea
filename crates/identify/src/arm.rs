//! A serial arm of any joint count behind one runtime-sized face: its
//! regressor, standard parameters, limits and inverse dynamics.

use rtarm_config::{AnyArm, ArmFile, ArmTask, Served};
use rtarm_core::dynamics::Dynamics;
use rtarm_core::dynamics::regressor::{Parameter, Regressor, parameter_count, standard_parameters};
use rtarm_core::linalg::JointVector;
use rtarm_core::model::ArmModel;

use crate::IdentifyError;

type RegressorFn = Box<dyn Fn(&[f64], &[f64], &[f64], &mut [f64]) + Send + Sync>;

/// Limits of one joint as the identification uses them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Position range [min, max] (rad or m); ±π where the file has none.
    pub position: [f64; 2],
    /// Largest |q̇|; the file's, else [`DEFAULT_VELOCITY`].
    pub velocity: f64,
    /// Whether `velocity` came from the file.
    pub velocity_from_file: bool,
    /// Largest |τ| (N·m or N); infinite when the file gives none.
    pub torque: f64,
}

/// Velocity limit used where an arm file gives none (rad/s or m/s).
pub const DEFAULT_VELOCITY: f64 = 2.0;

/// A serial arm loaded from its file.
pub struct SerialArm {
    /// `[arm] name`.
    pub name: String,
    /// One per joint.
    pub joint_names: Vec<String>,
    /// Standard parameters φ of the file (see [`rtarm_core::dynamics::regressor`]).
    pub standard: Vec<f64>,
    /// Per joint.
    pub limits: Vec<JointLimits>,
    /// `[arm] home`, else the middle of the position limits.
    pub home: Vec<f64>,
    regressor: RegressorFn,
    model: AnyArm,
}

struct Build;

impl ArmTask for Build {
    type Output = Option<(Vec<f64>, RegressorFn)>;
    fn run<const N: usize, D>(self, arm: Served<'_, N, D>) -> Self::Output
    where
        D: Dynamics<N>,
    {
        let model: ArmModel<N> = *arm.serial?;
        let mut phi = vec![0.0; parameter_count(N)];
        standard_parameters(&model, &mut phi).ok()?;
        let f: RegressorFn = Box::new(move |q, qd, qdd, out| {
            let v = |s: &[f64]| JointVector::<N>::from_fn(|i, _| s.get(i).copied().unwrap_or(0.0));
            // `out` is sized by the caller (SerialArm::regressor checks it).
            if let Ok(mut y) = Regressor::<N>::new(out) {
                y.compute(&model, &v(q), &v(qd), &v(qdd));
            }
        });
        Some((phi, f))
    }
}

impl SerialArm {
    /// The serial arm of `file`; the Delta is refused.
    pub fn from_file(file: &ArmFile) -> Result<Self, IdentifyError> {
        let (standard, regressor) = file
            .model
            .dispatch(1.0, Build)
            .ok_or_else(|| IdentifyError::NotSerial(file.name.clone()))?;
        let limits: Vec<JointLimits> = file
            .actuators
            .iter()
            .map(|a| {
                let finite = a.position[0].is_finite() && a.position[1].is_finite();
                JointLimits {
                    position: if finite {
                        a.position
                    } else {
                        [-std::f64::consts::PI, std::f64::consts::PI]
                    },
                    velocity: if a.velocity.is_finite() {
                        a.velocity
                    } else {
                        DEFAULT_VELOCITY
                    },
                    velocity_from_file: a.velocity.is_finite(),
                    torque: a.torque,
                }
            })
            .collect();
        let home = file.home.clone().unwrap_or_else(|| {
            limits
                .iter()
                .map(|l| 0.5 * (l.position[0] + l.position[1]))
                .collect()
        });
        Ok(SerialArm {
            name: file.name.clone(),
            joint_names: file.joint_names.clone(),
            standard,
            limits,
            home,
            regressor,
            model: file.model.clone(),
        })
    }

    /// Joints.
    pub fn joints(&self) -> usize {
        self.joint_names.len()
    }

    /// Standard parameters (14 per joint).
    pub fn parameter_count(&self) -> usize {
        self.standard.len()
    }

    /// The standard parameter at `index`.
    pub fn parameter(&self, index: usize) -> Parameter {
        Parameter::at(index)
    }

    /// The file's model.
    pub fn model(&self) -> &AnyArm {
        &self.model
    }

    /// Y(q, q̇, q̈) row-major into `out` (joints × parameters).
    pub fn regressor(&self, q: &[f64], qd: &[f64], qdd: &[f64], out: &mut [f64]) {
        let needed = self.joints() * self.parameter_count();
        if out.len() >= needed && q.len() >= self.joints() {
            (self.regressor)(q, qd, qdd, &mut out[..needed]);
        }
    }

    /// Y φ for standard parameters `phi`: τ including rotor and friction.
    pub fn torque(&self, phi: &[f64], q: &[f64], qd: &[f64], qdd: &[f64]) -> Vec<f64> {
        let (n, p) = (self.joints(), self.parameter_count());
        let mut y = vec![0.0; n * p];
        self.regressor(q, qd, qdd, &mut y);
        (0..n)
            .map(|i| y[i * p..(i + 1) * p].iter().zip(phi).map(|(a, b)| a * b).sum())
            .collect()
    }
}
