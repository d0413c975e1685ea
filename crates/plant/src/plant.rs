//! The simulated arm: true dynamics, friction, drives, sensors.

use crate::rng::XorShift;
use rtarm_core::actuator::DcMotor;
use rtarm_core::control::State;
use rtarm_core::dynamics::{Dynamics, DynamicsError, Terms};
use rtarm_core::linalg::{JointMatrix, JointVector};
use rtarm_core::model::Actuator;

/// Friction of one joint that the controller's model does not have
/// (joint side):
///
/// τ_f = [F_c + (F_s − F_c) exp(−(q̇/v_s)²) + μ |τ|] · tanh(q̇/v_ε) + b q̇
///
/// Coulomb F_c, static (breakaway) F_s with Stribeck velocity v_s, viscous
/// b, and load-dependent gear friction μ |τ| (a gear that loses a fraction
/// μ of the transmitted torque, as in the Delta's reducer of seed 001).
/// The sign function is smoothed over v_ε so RK4 stays stable; v_ε must be
/// large enough that (F_c + F_s)/v_ε is a modest stiffness for the joint's
/// inertia and the sub-step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    /// Coulomb level F_c (N·m).
    pub coulomb: f64,
    /// Static level F_s ≥ F_c (N·m); equal to F_c for no Stribeck effect.
    pub stiction: f64,
    /// Stribeck velocity v_s (rad/s).
    pub stribeck_velocity: f64,
    /// Viscous b (N·m·s/rad).
    pub viscous: f64,
    /// Load-dependent gear friction μ (fraction of |τ|).
    pub load: f64,
    /// Smoothing velocity v_ε (rad/s).
    pub smoothing: f64,
}

impl Default for Friction {
    fn default() -> Self {
        Friction::NONE
    }
}

impl Friction {
    /// No friction.
    pub const NONE: Friction = Friction {
        coulomb: 0.0,
        stiction: 0.0,
        stribeck_velocity: 0.01,
        viscous: 0.0,
        load: 0.0,
        smoothing: 0.01,
    };

    /// Coulomb + viscous.
    pub fn coulomb_viscous(coulomb: f64, viscous: f64) -> Self {
        Friction {
            coulomb,
            stiction: coulomb,
            viscous,
            ..Friction::NONE
        }
    }

    /// The actuator's viscous and (mean) Coulomb friction.
    pub fn from_actuator(actuator: &Actuator) -> Self {
        let c = 0.5 * (actuator.coulomb[0] - actuator.coulomb[1]);
        Self::coulomb_viscous(c, actuator.viscous)
    }

    /// Friction torque at velocity `qd` while transmitting `applied`.
    pub fn torque(&self, qd: f64, applied: f64) -> f64 {
        let stribeck = if self.stribeck_velocity > 0.0 {
            let r = qd / self.stribeck_velocity;
            (self.stiction - self.coulomb) * (-r * r).exp()
        } else {
            0.0
        };
        let level = self.coulomb + stribeck + self.load * applied.abs();
        level * (qd / self.smoothing.max(1e-9)).tanh() + self.viscous * qd
    }
}

/// A motor drive in current (torque) mode: the commanded joint torque
/// becomes a current command i = τ / (G k_t) clipped to the current limit
/// (seed 000 eq. 3.1 through the gear); the motor delivers G k_t' i with a
/// possibly different true k_t' and adds its rotor inertia G² J, viscous
/// G² b and gearbox friction G τ_fric (eq. 3.4) to the joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drive {
    /// The motor and gear.
    pub motor: DcMotor,
    /// Current limit (A).
    pub current_limit: f64,
    /// True k_t / nominal k_t.
    pub torque_constant_scale: f64,
}

impl Drive {
    /// An ideal current loop on `motor` with limit `current_limit`.
    pub fn new(motor: DcMotor, current_limit: f64) -> Self {
        Drive {
            motor,
            current_limit,
            torque_constant_scale: 1.0,
        }
    }

    /// Joint torque delivered for a commanded joint torque.
    pub fn delivered(&self, command: f64) -> f64 {
        let g = self.motor.gear_ratio;
        let kt = self.motor.torque_constant;
        let current = (command / (g * kt)).clamp(-self.current_limit, self.current_limit);
        g * kt * self.torque_constant_scale * current
    }

    fn reflected_inertia(&self) -> f64 {
        let g = self.motor.gear_ratio;
        g * g * self.motor.inertia
    }

    fn friction(&self, qd: f64, smoothing: f64) -> f64 {
        let g = self.motor.gear_ratio;
        g * g * self.motor.viscous * qd + g.abs() * self.motor.gear_friction * (qd / smoothing).tanh()
    }
}

/// Encoder and measurement model of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    /// Position resolution (rad per count); 0 for none.
    pub resolution: f64,
    /// Position noise standard deviation (rad), added before quantisation.
    pub position_noise: f64,
    /// Velocity noise standard deviation (rad/s).
    pub velocity_noise: f64,
}

impl Sensor {
    /// Perfect measurement.
    pub const IDEAL: Sensor = Sensor {
        resolution: 0.0,
        position_noise: 0.0,
        velocity_noise: 0.0,
    };

    /// An encoder of `counts` per joint revolution, no noise.
    pub fn encoder(counts: f64) -> Self {
        Sensor {
            resolution: 2.0 * core::f64::consts::PI / counts,
            ..Sensor::IDEAL
        }
    }
}

/// Largest measurement delay, in samples.
pub const MAX_DELAY: usize = 4;

/// What the plant adds to the true rigid-body model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantConfig<const N: usize> {
    /// Unmodelled friction per joint.
    pub friction: [Friction; N],
    /// Drives per joint; `None` applies the commanded torque exactly.
    pub drives: Option<[Drive; N]>,
    /// Sensors per joint.
    pub sensors: [Sensor; N],
    /// Measurement delay in control samples (0..=4); 1 is "one sample".
    pub delay: usize,
    /// Largest RK4 sub-step (s); 1e-4 (10 kHz) by default.
    pub max_substep: f64,
    /// Noise seed.
    pub seed: u64,
}

impl<const N: usize> Default for PlantConfig<N> {
    fn default() -> Self {
        PlantConfig {
            friction: [Friction::NONE; N],
            drives: None,
            sensors: [Sensor::IDEAL; N],
            delay: 0,
            max_substep: 1e-4,
            seed: 1,
        }
    }
}

/// The simulated arm: a true model `D` integrated by RK4.
#[derive(Clone, Debug)]
pub struct Plant<const N: usize, D> {
    /// The true rigid-body dynamics.
    pub model: D,
    /// Friction, drives, sensors, delay.
    pub config: PlantConfig<N>,
    state: State<N>,
    time: f64,
    rng: XorShift,
    readings: [State<N>; MAX_DELAY + 1],
    newest: usize,
}

impl<const N: usize, D: Dynamics<N>> Plant<N, D> {
    /// At rest at q = 0.
    pub fn new(model: D, config: PlantConfig<N>) -> Self {
        let mut plant = Plant {
            model,
            config,
            state: State::at_rest(JointVector::zeros()),
            time: 0.0,
            rng: XorShift::new(config.seed),
            readings: [State::at_rest(JointVector::zeros()); MAX_DELAY + 1],
            newest: 0,
        };
        plant.reset(State::at_rest(JointVector::zeros()));
        plant
    }

    /// Puts the arm at `state`, time 0, re-seeds the noise and fills the
    /// delay line with readings of this state.
    pub fn reset(&mut self, state: State<N>) {
        self.state = state;
        self.time = 0.0;
        self.rng = XorShift::new(self.config.seed);
        let reading = self.read_sensors();
        self.readings = [reading; MAX_DELAY + 1];
        self.newest = 0;
    }

    /// The true state.
    pub fn state(&self) -> &State<N> {
        &self.state
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// What the controller sees now: the reading taken `delay` samples ago.
    pub fn measure(&self) -> State<N> {
        let delay = self.config.delay.min(MAX_DELAY);
        self.readings[(self.newest + MAX_DELAY + 1 - delay) % (MAX_DELAY + 1)]
    }

    fn read_sensors(&mut self) -> State<N> {
        let mut reading = self.state;
        for i in 0..N {
            let s = self.config.sensors[i];
            if s.position_noise > 0.0 {
                reading.q[i] += s.position_noise * self.rng.gaussian();
            }
            if s.resolution > 0.0 {
                reading.q[i] = (reading.q[i] / s.resolution).round() * s.resolution;
            }
            if s.velocity_noise > 0.0 {
                reading.qd[i] += s.velocity_noise * self.rng.gaussian();
            }
        }
        reading
    }

    /// Joint torque actually delivered for `command`.
    pub fn delivered(&self, command: &JointVector<N>) -> JointVector<N> {
        match &self.config.drives {
            Some(d) => JointVector::from_fn(|i, _| d[i].delivered(command[i])),
            None => *command,
        }
    }

    /// q̈ of the true arm under delivered torque `tau`.
    fn acceleration(
        &self,
        q: &JointVector<N>,
        qd: &JointVector<N>,
        tau: &JointVector<N>,
    ) -> Result<JointVector<N>, DynamicsError> {
        let mut m: JointMatrix<N> = self.model.mass_matrix(q);
        let mut rhs = tau
            - self
                .model
                .inverse_dynamics_terms(q, qd, &JointVector::zeros(), Terms::ALL);
        for i in 0..N {
            let f = &self.config.friction[i];
            rhs[i] -= f.torque(qd[i], tau[i]);
            if let Some(d) = &self.config.drives {
                m[(i, i)] += d[i].reflected_inertia();
                rhs[i] -= d[i].friction(qd[i], f.smoothing.max(1e-9));
            }
        }
        let chol = nalgebra::Cholesky::new(m).ok_or(DynamicsError::MassMatrixNotPositiveDefinite)?;
        let qdd = chol.solve(&rhs);
        if qdd.iter().all(|v| v.is_finite()) {
            Ok(qdd)
        } else {
            Err(DynamicsError::MassMatrixNotPositiveDefinite)
        }
    }

    /// Applies `command` (held for `period` s) and advances by RK4
    /// sub-steps no longer than `max_substep`; then takes a sensor reading.
    pub fn step(&mut self, command: &JointVector<N>, period: f64) -> Result<(), DynamicsError> {
        let tau = self.delivered(command);
        let n = (period / self.config.max_substep).ceil().max(1.0) as usize;
        let h = period / n as f64;
        for _ in 0..n {
            let State { q, qd } = self.state;
            let k1v = self.acceleration(&q, &qd, &tau)?;
            let k1q = qd;
            let k2q = qd + k1v * (h / 2.0);
            let k2v = self.acceleration(&(q + k1q * (h / 2.0)), &k2q, &tau)?;
            let k3q = qd + k2v * (h / 2.0);
            let k3v = self.acceleration(&(q + k2q * (h / 2.0)), &k3q, &tau)?;
            let k4q = qd + k3v * h;
            let k4v = self.acceleration(&(q + k3q * h), &k4q, &tau)?;
            self.state.q = q + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
            self.state.qd = qd + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
        }
        self.time += period;
        let reading = self.read_sensors();
        self.newest = (self.newest + 1) % (MAX_DELAY + 1);
        self.readings[self.newest] = reading;
        Ok(())
    }
}
