//! PID with anti-windup (seed 000 eq. 4.2).

use super::{Command, ControlLaw, Reference, State, TorqueLimits, errors};
use crate::dynamics::Dynamics;
use crate::linalg::JointVector;

/// How the integrator is kept from winding up while the torque saturates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AntiWindup {
    /// None: the integral runs freely (for comparison only).
    None,
    /// Conditional integration: a joint's integral is frozen while that
    /// joint saturates and its error would drive it further into the limit.
    Clamping,
    /// Back-calculation: the integral is pulled back by
    /// `gain` · (τ_saturated − τ_requested) / K_i per second.
    BackCalculation {
        /// Tracking gain (1/s), typically about K_i/K_p.
        gain: f64,
    },
}

/// PID per joint (seed 000 eq. 4.2):
///
/// τ = K_P (q_D − q) + K_I ∫ (q_D − q) dt + K_D (q̇_D − q̇).
///
/// The integral is a forward-Euler sum over the control periods. With
/// K_I = 0 it is the PD of seed 001 eq. 5.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pid<const N: usize> {
    /// K_P (N·m/rad).
    pub kp: JointVector<N>,
    /// K_I (N·m/(rad·s)).
    pub ki: JointVector<N>,
    /// K_D (N·m·s/rad).
    pub kd: JointVector<N>,
    /// Anti-windup scheme.
    pub anti_windup: AntiWindup,
    /// Torque limits.
    pub limits: TorqueLimits<N>,
    /// ∫ e dt (rad·s).
    pub integral: JointVector<N>,
}

impl<const N: usize> Pid<N> {
    /// A PID with clamping anti-windup and a zero integral.
    pub fn new(kp: JointVector<N>, ki: JointVector<N>, kd: JointVector<N>, limits: TorqueLimits<N>) -> Self {
        Pid {
            kp,
            ki,
            kd,
            anti_windup: AntiWindup::Clamping,
            limits,
            integral: JointVector::zeros(),
        }
    }

    /// A PD (K_I = 0), seed 001 eq. 5 without the learned input.
    pub fn pd(kp: JointVector<N>, kd: JointVector<N>, limits: TorqueLimits<N>) -> Self {
        Self::new(kp, JointVector::zeros(), kd, limits)
    }

    /// The palletizer's gains (seed 000 Table 5.2), one per motor.
    pub fn palletizer(limits: TorqueLimits<N>) -> Self
    where
        Self: Sized,
    {
        let pick = |v: [f64; 3]| JointVector::<N>::from_fn(|i, _| v[i.min(2)]);
        Self::new(
            pick([222.7, 189.8, 210.0]),
            pick([868.6, 741.3, 836.4]),
            pick([2.5, 2.2, 2.2]),
            limits,
        )
    }
}

impl<const N: usize> ControlLaw<N> for Pid<N> {
    /// # Real-time
    /// O(N), no model evaluation, no allocation, no panics.
    fn torque<D: Dynamics<N>>(
        &mut self,
        _model: &D,
        reference: &Reference<N>,
        measured: &State<N>,
        dt: f64,
    ) -> Command<N> {
        let (e, ed) = errors(reference, measured);
        let candidate = self.integral + e * dt;
        // seed 000 eq. 4.2: τ = K_P e + K_I ∫e dt + K_D ė
        let pid = |integral: &JointVector<N>| {
            self.kp.component_mul(&e) + self.ki.component_mul(integral) + self.kd.component_mul(&ed)
        };
        let command = self.limits.apply(pid(&candidate));
        match self.anti_windup {
            AntiWindup::None => self.integral = candidate,
            AntiWindup::Clamping => {
                for i in 0..N {
                    let pushing = command.saturated[i] && e[i] * command.requested[i] > 0.0;
                    if !pushing {
                        self.integral[i] = candidate[i];
                    }
                }
            }
            AntiWindup::BackCalculation { gain } => {
                for i in 0..N {
                    let excess = command.torque[i] - command.requested[i];
                    let back = if self.ki[i] != 0.0 && excess.is_finite() {
                        gain * excess / self.ki[i] * dt
                    } else {
                        0.0
                    };
                    self.integral[i] = candidate[i] + back;
                }
            }
        }
        command
    }

    fn limits(&self) -> &TorqueLimits<N> {
        &self.limits
    }

    fn reset(&mut self) {
        self.integral = JointVector::zeros();
    }
}
