//! DC motor and gear model (seed 000 eq. 3.1–3.5): torque ↔ current ↔
//! voltage.
//!
//! Motor side: θ is the shaft angle, ω = θ̇. Joint side: q, with θ = G q
//! through an ideal gear of ratio G, so a joint torque τ_q needs the output
//! torque τ_D = τ_q / G at the motor shaft.
//!
//! ```text
//! τ = k_t i                               (3.1)
//! e = k_e ω,  k_e = k_t                   (3.2)
//! L di/dt + R i = v − k_t ω               (3.3)
//! J θ̈ + b θ̇ + τ_fric + τ_D = k_t i         (3.4)
//! v = R/k_t (J θ̈ + b θ̇ + τ_fric + τ_D) + k_t θ̇   (3.5, L di/dt neglected)
//! ```

/// A permanent-magnet DC motor with a gear.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DcMotor {
    /// Winding resistance R (Ω).
    pub resistance: f64,
    /// Winding inductance L (H); eq. 3.5 neglects it.
    pub inductance: f64,
    /// Rotor inertia J (kg·m², motor side).
    pub inertia: f64,
    /// Viscous friction b (N·m·s/rad, motor side).
    pub viscous: f64,
    /// Torque constant k_t (N·m/A), equal to the back-emf constant k_e (V·s/rad).
    pub torque_constant: f64,
    /// Gearbox friction τ_fric (N·m, motor side), opposing the motion.
    pub gear_friction: f64,
    /// Gear ratio G = θ / q.
    pub gear_ratio: f64,
}

impl DcMotor {
    /// The palletizer's motors (seed 000 Table 5.1), direct drive (G = 1),
    /// L = 0. The table's last row (τ_D) is taken as the constant gearbox
    /// friction τ_fric, the only constant torque eq. 3.4 has.
    pub const PALLETIZER: [DcMotor; 3] = [
        DcMotor::table_5_1(2.2472, 0.1645, 0.1883, 3.3785, 0.3883),
        DcMotor::table_5_1(1.2765, 0.0376, 0.1997, 3.3510, 0.3962),
        DcMotor::table_5_1(1.8652, 0.0979, 0.3112, 3.4005, 0.2157),
    ];

    const fn table_5_1(
        resistance: f64,
        inertia: f64,
        viscous: f64,
        torque_constant: f64,
        gear_friction: f64,
    ) -> DcMotor {
        DcMotor {
            resistance,
            inductance: 0.0,
            inertia,
            viscous,
            torque_constant,
            gear_friction,
            gear_ratio: 1.0,
        }
    }

    /// Motor torque from current, τ = k_t i (eq. 3.1).
    pub fn torque_from_current(&self, current: f64) -> f64 {
        // seed 000 eq. 3.1: τ = k_t I
        self.torque_constant * current
    }

    /// Current for a motor torque, i = τ / k_t (eq. 3.1).
    pub fn current_for_torque(&self, torque: f64) -> f64 {
        torque / self.torque_constant
    }

    /// Back-emf e = k_e ω with k_e = k_t (eq. 3.2).
    pub fn back_emf(&self, omega: f64) -> f64 {
        // seed 000 eq. 3.2: e = k_e ω
        self.torque_constant * omega
    }

    /// di/dt = (v − R i − k_t ω) / L (eq. 3.3); with L = 0 the current is
    /// algebraic (see [`DcMotor::steady_current`]) and this returns 0.
    pub fn current_derivative(&self, current: f64, voltage: f64, omega: f64) -> f64 {
        if self.inductance <= 0.0 {
            return 0.0;
        }
        // seed 000 eq. 3.3: L di/dt + R i = v − k_t ω
        (voltage - self.resistance * current - self.torque_constant * omega) / self.inductance
    }

    /// Current with L di/dt neglected: i = (v − k_t ω) / R (eq. 3.3).
    pub fn steady_current(&self, voltage: f64, omega: f64) -> f64 {
        (voltage - self.torque_constant * omega) / self.resistance
    }

    /// Gearbox friction, opposing ω (zero at rest).
    pub fn friction(&self, omega: f64) -> f64 {
        if omega > 0.0 {
            self.gear_friction
        } else if omega < 0.0 {
            -self.gear_friction
        } else {
            0.0
        }
    }

    /// Motor torque k_t i needed for shaft motion (θ̇, θ̈) and output torque
    /// τ_D: J θ̈ + b θ̇ + τ_fric + τ_D (eq. 3.4).
    pub fn required_motor_torque(&self, thetad: f64, thetadd: f64, output_torque: f64) -> f64 {
        // seed 000 eq. 3.4: J θ̈ + b θ̇ + τ_fric + τ_D = k_t i
        self.inertia * thetadd + self.viscous * thetad + self.friction(thetad) + output_torque
    }

    /// Voltage for shaft motion (θ̇, θ̈) and output torque τ_D (eq. 3.5).
    ///
    /// # Real-time
    /// A few flops, no allocation, no panics.
    pub fn voltage(&self, thetad: f64, thetadd: f64, output_torque: f64) -> f64 {
        // seed 000 eq. 3.5: v = R/k_t (J θ̈ + b θ̇ + τ_fric + τ_D) + k_t θ̇
        self.resistance / self.torque_constant * self.required_motor_torque(thetad, thetadd, output_torque)
            + self.torque_constant * thetad
    }

    /// Voltage for a joint torque τ_q at joint motion (q̇, q̈), through the
    /// gear: θ̇ = G q̇, θ̈ = G q̈, τ_D = τ_q / G.
    pub fn voltage_for_joint(&self, qd: f64, qdd: f64, joint_torque: f64) -> f64 {
        let g = self.gear_ratio;
        self.voltage(g * qd, g * qdd, joint_torque / g)
    }

    /// Current for a joint torque τ_q at joint motion (q̇, q̈) (eq. 3.4, 3.1).
    pub fn current_for_joint(&self, qd: f64, qdd: f64, joint_torque: f64) -> f64 {
        let g = self.gear_ratio;
        self.current_for_torque(self.required_motor_torque(g * qd, g * qdd, joint_torque / g))
    }

    /// Joint torque delivered at current `i` and joint motion (q̇, q̈): the
    /// inverse of [`DcMotor::current_for_joint`].
    pub fn joint_torque_from_current(&self, qd: f64, qdd: f64, current: f64) -> f64 {
        let g = self.gear_ratio;
        let (thetad, thetadd) = (g * qd, g * qdd);
        g * (self.torque_from_current(current)
            - self.inertia * thetadd
            - self.viscous * thetad
            - self.friction(thetad))
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn voltage_current_torque_round_trip_through_the_gear() {
        let mut m = DcMotor::PALLETIZER[0];
        m.gear_ratio = 12.0;
        let (qd, qdd, tau) = (0.7, -2.0, 15.0);
        let i = m.current_for_joint(qd, qdd, tau);
        assert!((m.joint_torque_from_current(qd, qdd, i) - tau).abs() < 1e-12);
        let v = m.voltage_for_joint(qd, qdd, tau);
        // eq. 3.3 at steady state (L di/dt = 0): R i = v − k_t ω.
        assert!((m.steady_current(v, 12.0 * qd) - i).abs() < 1e-12);
    }

    #[test]
    fn voltage_matches_eq_3_5_by_hand() {
        let m = DcMotor::PALLETIZER[1];
        let (w, a, td) = (2.0, 3.0, 1.5);
        let by_hand = 1.2765 / 3.3510 * (0.0376 * 3.0 + 0.1997 * 2.0 + 0.3962 + 1.5) + 3.3510 * 2.0;
        assert!((m.voltage(w, a, td) - by_hand).abs() < 1e-12);
        assert!((m.back_emf(w) - 3.3510 * 2.0).abs() < 1e-15);
    }
}
