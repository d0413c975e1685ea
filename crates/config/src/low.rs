//! The arm file as written: serde structs, no meaning yet (stage one of two).
//!
//! Every table denies unknown keys, so a typo is an error with its position.
//! Values that are checked for meaning later carry their span.

use serde::Deserialize;
use toml::Spanned;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowArmFile {
    pub arm: LowArm,
    #[serde(default)]
    pub joint: Vec<Spanned<LowJoint>>,
    pub coupling: Option<LowCoupling>,
    pub delta: Option<Spanned<LowDelta>>,
    #[serde(default)]
    pub gains: std::collections::BTreeMap<String, Spanned<LowGains>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowArm {
    pub name: String,
    /// Where the numbers come from.
    pub source: Option<String>,
    pub kind: Spanned<String>,
    /// "standard-dh", "modified-dh" or "transforms" (serial arms).
    pub convention: Option<Spanned<String>>,
    /// Gravity acceleration in the base frame (m/s²).
    pub gravity: Option<Spanned<Vec<f64>>>,
    /// The typical configuration (joint coordinates): J = diag M(home) of
    /// IJC/FED/RFED and the inertia derived gains are tuned about.
    pub home: Option<Spanned<Vec<f64>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowJoint {
    pub name: Option<String>,
    #[serde(rename = "type")]
    pub kind: Spanned<String>,
    // DH rows (lengths in m, angles in degrees).
    pub a: Option<f64>,
    pub alpha_deg: Option<f64>,
    pub d: Option<f64>,
    pub theta_deg: Option<f64>,
    // General transform from the previous joint frame.
    pub xyz: Option<[f64; 3]>,
    pub rpy_deg: Option<[f64; 3]>,
    pub link: Option<Spanned<LowLink>>,
    pub actuator: Option<Spanned<LowActuator>>,
    pub motor: Option<Spanned<LowMotor>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowLink {
    pub mass: Spanned<f64>,
    #[serde(default)]
    pub com: [f64; 3],
    pub inertia: Spanned<LowInertia>,
    /// Keep a literature tensor that violates the triangle inequality; the
    /// text says why. Loading warns.
    pub accept_triangle_violation: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowInertia {
    pub xx: f64,
    pub yy: f64,
    pub zz: f64,
    #[serde(default)]
    pub xy: f64,
    #[serde(default)]
    pub xz: f64,
    #[serde(default)]
    pub yz: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowActuator {
    pub gear_ratio: Option<f64>,
    pub rotor_inertia: Option<f64>,
    pub viscous: Option<f64>,
    /// [for q̇ > 0, for q̇ < 0]; the second is ≤ 0.
    pub coulomb: Option<[f64; 2]>,
    pub position: Option<[f64; 2]>,
    pub velocity: Option<f64>,
    pub torque: Option<f64>,
}

/// A DC motor (seed 000 eq. 3.1–3.5, Table 5.1).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowMotor {
    pub resistance: f64,
    #[serde(default)]
    pub inductance: f64,
    pub torque_constant: f64,
    pub inertia: f64,
    pub viscous: f64,
    #[serde(default)]
    pub friction: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowCoupling {
    /// Rows of T in q = T θ.
    pub matrix: Spanned<Vec<Vec<f64>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowDelta {
    pub base_radius: f64,
    pub platform_radius: f64,
    pub upper_arm_length: f64,
    pub forearm_length: f64,
    pub platform_mass: f64,
    pub upper_arm_mass: f64,
    pub forearm_mass: f64,
    pub elbow_mass: f64,
    pub upper_arm_com: f64,
    pub upper_arm_inertia: f64,
    pub motor_inertia: f64,
    pub gear_ratio: f64,
    /// Angle of each chain about z, from x (default 0, 120, 240).
    pub arm_angles_deg: Option<[f64; 3]>,
    /// Limits and friction of the three actuated joints (the gear ratio and
    /// the rotor inertia are `gear_ratio` and `motor_inertia` above).
    pub actuator: Option<Spanned<LowActuator>>,
}

/// Per-joint gains of one scheme; each array has one entry per joint.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowGains {
    pub kp: Option<Vec<f64>>,
    pub ki: Option<Vec<f64>>,
    pub kd: Option<Vec<f64>>,
    /// Sample time the gains were tuned for (s).
    pub sample_time: Option<f64>,
    /// What the numbers are: "joint" (the scheme's own units, default),
    /// "volt" (motor volts per rad at the joint), "motor" (motor torque per
    /// motor rad).
    pub units: Option<Spanned<String>>,
}
