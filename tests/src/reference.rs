//! An independent reference for the dynamics of a serial arm: torques from
//! the Euler–Lagrange equations τ = d/dt(∂L/∂θ̇) − ∂L/∂θ of L = T − V,
//! differentiated with nested dual numbers ([`crate::dual`]).
//!
//! Nothing here uses rtarm-core's model, kinematics or dynamics, nor
//! rtarm-config's loader: the arm file is read with `toml` directly, each
//! link's pose is the product of the textbook 4×4 DH matrices (standard or
//! modified) or of the file's xyz/rpy transforms, link velocities are the
//! exact time derivatives of those poses (one more dual level), and
//!
//! * T = Σᵢ ½ mᵢ |v_cᵢ|² + ½ ω_bᵢᵀ Iᵢ ω_bᵢ + Σⱼ ½ Gⱼ² J_mⱼ θ̇ⱼ², with ω_b the body
//!   angular velocity, [ω_b]× = Rᵀ Ṙ, and Iᵢ the inertia about the centre of
//!   mass in the link frame (so ω_bᵀ I ω_b = ωᵀ R I Rᵀ ω);
//! * V = −Σᵢ mᵢ gᵀ c̄ᵢ;
//! * q = T θ for a linear coupling (the motor coordinates θ are the
//!   generalised coordinates, as in the core's [`Dynamics`] trait).
//!
//! [`Dynamics`]: rtarm_core::dynamics::Dynamics

use crate::dual::{Dual, Scalar};

/// Joint kind, as written in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `type = "revolute"`: q adds to θ (DH) or rotates about z.
    Revolute,
    /// `type = "prismatic"`: q adds to d (DH) or translates along z.
    Prismatic,
}

/// How the rows describe the kinematics (`[arm] convention`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Convention {
    /// ⁱ⁻¹Aᵢ = Rz(θ) Tz(d) Tx(a) Rx(α); link data in the distal frame i.
    StandardDh,
    /// ⁱ⁻¹Tᵢ = Rx(α) Tx(a) Rz(θ) Tz(d) (Craig); link data in frame i.
    ModifiedDh,
    /// Translation xyz, rotation Rz(yaw) Ry(pitch) Rx(roll), then the motion.
    Transforms,
}

/// One joint and the link it moves, with plain numbers (SI, radians).
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Revolute or prismatic.
    pub kind: Kind,
    /// DH a (m).
    pub a: f64,
    /// DH α (rad).
    pub alpha: f64,
    /// DH d (m); the offset for a prismatic joint.
    pub d: f64,
    /// DH θ (rad); the offset for a revolute joint.
    pub theta: f64,
    /// Transforms convention: origin (m).
    pub xyz: [f64; 3],
    /// Transforms convention: roll, pitch, yaw (rad).
    pub rpy: [f64; 3],
    /// Link mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub com: [f64; 3],
    /// Inertia about the centre of mass, link-frame axes (kg·m²).
    pub inertia: [[f64; 3]; 3],
    /// Gear ratio G (motor angle = G · joint angle).
    pub gear_ratio: f64,
    /// Rotor inertia J_m (kg·m², motor side).
    pub rotor_inertia: f64,
}

/// A serial arm as the reference sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceArm {
    /// `[arm] name`.
    pub name: String,
    /// Kinematic convention.
    pub convention: Convention,
    /// Gravity in the base frame (m/s²).
    pub gravity: [f64; 3],
    /// Base to tip.
    pub joints: Vec<Joint>,
    /// Rows of T in q = T θ (identity when the file has no coupling).
    pub coupling: Vec<Vec<f64>>,
}

type Hom<S> = [[S; 4]; 4];

fn num(table: &toml::Table, key: &str, default: f64) -> Result<f64, String> {
    match table.get(key) {
        None => Ok(default),
        Some(toml::Value::Float(v)) => Ok(*v),
        Some(toml::Value::Integer(v)) => Ok(*v as f64),
        Some(other) => Err(format!("{key}: expected a number, found {other}")),
    }
}

fn triple(table: &toml::Table, key: &str) -> Result<[f64; 3], String> {
    let Some(value) = table.get(key) else {
        return Ok([0.0; 3]);
    };
    let list = value
        .as_array()
        .ok_or_else(|| format!("{key}: expected an array"))?;
    let numbers: Vec<f64> = list
        .iter()
        .map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("{key}: expected numbers"))?;
    numbers
        .try_into()
        .map_err(|_| format!("{key}: expected 3 numbers"))
}

fn sub_table<'a>(table: &'a toml::Table, key: &str) -> Result<Option<&'a toml::Table>, String> {
    match table.get(key) {
        None => Ok(None),
        Some(toml::Value::Table(t)) => Ok(Some(t)),
        Some(_) => Err(format!("{key}: expected a table")),
    }
}

impl ReferenceArm {
    /// Reads an arm file. `Ok(None)` for arms that are not serial chains.
    pub fn from_toml(text: &str) -> Result<Option<ReferenceArm>, String> {
        let doc: toml::Table = text.parse().map_err(|e| format!("{e}"))?;
        let arm = sub_table(&doc, "arm")?.ok_or("missing [arm]")?;
        if arm.get("kind").and_then(|v| v.as_str()) != Some("serial") {
            return Ok(None);
        }
        let name = arm.get("name").and_then(|v| v.as_str()).unwrap_or("").to_string();
        let convention = match arm.get("convention").and_then(|v| v.as_str()) {
            Some("standard-dh") => Convention::StandardDh,
            Some("modified-dh") => Convention::ModifiedDh,
            Some("transforms") => Convention::Transforms,
            other => return Err(format!("unknown convention {other:?}")),
        };
        let gravity = if arm.contains_key("gravity") {
            triple(arm, "gravity")?
        } else {
            [0.0, 0.0, -9.81]
        };
        let rows = doc
            .get("joint")
            .and_then(|v| v.as_array())
            .ok_or("missing [[joint]]")?;
        let mut joints = Vec::new();
        for row in rows {
            let j = row.as_table().ok_or("[[joint]] must be tables")?;
            let kind = match j.get("type").and_then(|v| v.as_str()) {
                Some("revolute") => Kind::Revolute,
                Some("prismatic") => Kind::Prismatic,
                other => return Err(format!("unknown joint type {other:?}")),
            };
            let link = sub_table(j, "link")?.ok_or("missing link")?;
            let empty = toml::Table::new();
            let inertia = sub_table(link, "inertia")?.unwrap_or(&empty);
            let (xx, yy, zz) = (
                num(inertia, "xx", 0.0)?,
                num(inertia, "yy", 0.0)?,
                num(inertia, "zz", 0.0)?,
            );
            let (xy, xz, yz) = (
                num(inertia, "xy", 0.0)?,
                num(inertia, "xz", 0.0)?,
                num(inertia, "yz", 0.0)?,
            );
            let actuator = sub_table(j, "actuator")?.unwrap_or(&empty);
            let rpy = triple(j, "rpy_deg")?;
            joints.push(Joint {
                kind,
                a: num(j, "a", 0.0)?,
                alpha: num(j, "alpha_deg", 0.0)?.to_radians(),
                d: num(j, "d", 0.0)?,
                theta: num(j, "theta_deg", 0.0)?.to_radians(),
                xyz: triple(j, "xyz")?,
                rpy: rpy.map(f64::to_radians),
                mass: num(link, "mass", 0.0)?,
                com: triple(link, "com")?,
                inertia: [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]],
                gear_ratio: num(actuator, "gear_ratio", 1.0)?,
                rotor_inertia: num(actuator, "rotor_inertia", 0.0)?,
            });
        }
        let n = joints.len();
        let coupling = match sub_table(&doc, "coupling")? {
            None => (0..n)
                .map(|i| (0..n).map(|k| if i == k { 1.0 } else { 0.0 }).collect())
                .collect(),
            Some(c) => {
                let m = c
                    .get("matrix")
                    .and_then(|v| v.as_array())
                    .ok_or("coupling.matrix")?;
                m.iter()
                    .map(|row| {
                        row.as_array()
                            .and_then(|r| {
                                r.iter()
                                    .map(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
                                    .collect()
                            })
                            .ok_or_else(|| "coupling.matrix rows".to_string())
                    })
                    .collect::<Result<Vec<Vec<f64>>, String>>()?
            }
        };
        Ok(Some(ReferenceArm {
            name,
            convention,
            gravity,
            joints,
            coupling,
        }))
    }

    /// q = T θ.
    fn joints_of<S: Scalar>(&self, theta: &[S]) -> Vec<S> {
        self.coupling
            .iter()
            .map(|row| {
                let mut q = S::constant(0.0);
                for (t, th) in row.iter().zip(theta) {
                    q += th.scale(*t);
                }
                q
            })
            .collect()
    }

    /// Base ← link-frame poses (the frames the link data are given in).
    pub fn link_frames<S: Scalar>(&self, q: &[S]) -> Vec<Hom<S>> {
        let mut pose = identity::<S>();
        let mut frames = Vec::with_capacity(q.len());
        for (j, qi) in self.joints.iter().zip(q) {
            let (theta, d) = match j.kind {
                Kind::Revolute => (*qi + S::constant(j.theta), S::constant(j.d)),
                Kind::Prismatic => (S::constant(j.theta), *qi + S::constant(j.d)),
            };
            let step = match self.convention {
                Convention::StandardDh => standard_dh(theta, d, j.a, j.alpha),
                Convention::ModifiedDh => modified_dh(j.a, j.alpha, theta, d),
                Convention::Transforms => {
                    let motion = match j.kind {
                        Kind::Revolute => rot_z(*qi),
                        Kind::Prismatic => translation(S::constant(0.0), S::constant(0.0), *qi),
                    };
                    let [x, y, z] = j.xyz.map(S::constant);
                    let [roll, pitch, yaw] = j.rpy.map(S::constant);
                    let origin = mul(
                        &translation(x, y, z),
                        &mul(&rot_z(yaw), &mul(&rot_y(pitch), &rot_x(roll))),
                    );
                    mul(&origin, &motion)
                }
            };
            pose = mul(&pose, &step);
            frames.push(pose);
        }
        frames
    }
}

/// An arm described by its energies; the equations of motion follow by
/// differentiation (the provided methods).
pub trait Lagrangian {
    /// Number of generalised (actuated) coordinates.
    fn dof(&self) -> usize;
    /// Kinetic energy T(θ, θ̇).
    fn kinetic_energy<S: Scalar>(&self, theta: &[S], thetad: &[S]) -> S;
    /// Potential energy V(θ).
    fn potential_energy<S: Scalar>(&self, theta: &[S]) -> S;

    /// L = T − V.
    fn lagrangian<S: Scalar>(&self, theta: &[S], thetad: &[S]) -> S {
        self.kinetic_energy(theta, thetad) - self.potential_energy(theta)
    }

    /// τᵢ = d/dt(∂L/∂θ̇ᵢ) − ∂L/∂θᵢ.
    ///
    /// d/dt(∂L/∂θ̇ᵢ) = Σⱼ ∂²L/∂θ̇ᵢ∂θⱼ θ̇ⱼ + ∂²L/∂θ̇ᵢ∂θ̇ⱼ θ̈ⱼ is the mixed
    /// ε₁ε₂ coefficient of L(θ + ε₂ θ̇, θ̇ + ε₁ eᵢ + ε₂ θ̈).
    fn inverse_dynamics(&self, theta: &[f64], thetad: &[f64], thetadd: &[f64]) -> Vec<f64> {
        let n = self.dof();
        (0..n)
            .map(|i| {
                let th: Vec<Dual<Dual<f64>>> = theta
                    .iter()
                    .zip(thetad)
                    .map(|(x, xd)| Dual::new(Dual::lift(*x), Dual::lift(*xd)))
                    .collect();
                let thd: Vec<Dual<Dual<f64>>> = (0..n)
                    .map(|j| {
                        Dual::new(
                            Dual::new(thetad[j], if i == j { 1.0 } else { 0.0 }),
                            Dual::lift(thetadd[j]),
                        )
                    })
                    .collect();
                let ddt_dl_dqd = self.lagrangian(&th, &thd).eps.eps;
                let th: Vec<Dual<f64>> = (0..n)
                    .map(|j| Dual::new(theta[j], if i == j { 1.0 } else { 0.0 }))
                    .collect();
                let thd: Vec<Dual<f64>> = thetad.iter().map(|x| Dual::lift(*x)).collect();
                let dl_dq = self.lagrangian(&th, &thd).eps;
                ddt_dl_dqd - dl_dq
            })
            .collect()
    }

    /// Mᵢⱼ = ∂²T/∂θ̇ᵢ∂θ̇ⱼ (row-major).
    fn mass_matrix(&self, theta: &[f64]) -> Vec<Vec<f64>> {
        let n = self.dof();
        let th: Vec<Dual<Dual<f64>>> = theta.iter().map(|x| Dual::lift(Dual::lift(*x))).collect();
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let thd: Vec<Dual<Dual<f64>>> = (0..n)
                            .map(|k| {
                                let e = |b: bool| if b { 1.0 } else { 0.0 };
                                Dual::new(Dual::new(0.0, e(k == i)), Dual::lift(e(k == j)))
                            })
                            .collect();
                        self.kinetic_energy(&th, &thd).eps.eps
                    })
                    .collect()
            })
            .collect()
    }

    /// gᵢ = ∂V/∂θᵢ.
    fn gravity(&self, theta: &[f64]) -> Vec<f64> {
        let n = self.dof();
        (0..n)
            .map(|i| {
                let th: Vec<Dual<f64>> = (0..n)
                    .map(|j| Dual::new(theta[j], if i == j { 1.0 } else { 0.0 }))
                    .collect();
                self.potential_energy(&th).eps
            })
            .collect()
    }
}

impl Lagrangian for ReferenceArm {
    /// Number of actuated coordinates.
    fn dof(&self) -> usize {
        self.joints.len()
    }

    /// T(θ, θ̇): links from the exact time derivative of their poses, plus rotors.
    fn kinetic_energy<S: Scalar>(&self, theta: &[S], thetad: &[S]) -> S {
        // q(t) = T θ(t); one more dual level carries q̇ = T θ̇ through the poses.
        let q = self.joints_of(theta);
        let qd = self.joints_of(thetad);
        let moving: Vec<Dual<S>> = q.iter().zip(&qd).map(|(a, b)| Dual::new(*a, *b)).collect();
        let frames = self.link_frames(&moving);
        let mut t = S::constant(0.0);
        for (j, frame) in self.joints.iter().zip(&frames) {
            // c̄ = R c + p, v_c = dc̄/dt
            let v = point(frame, &j.com).map(|c| c.eps);
            // [ω_b]× = Rᵀ Ṙ
            let w = |a: usize, b: usize| {
                let mut s = S::constant(0.0);
                for row in &frame[..3] {
                    s += row[a].re * row[b].eps;
                }
                s
            };
            let omega = [w(2, 1), w(0, 2), w(1, 0)];
            let mut rot = S::constant(0.0);
            for a in 0..3 {
                for b in 0..3 {
                    rot += (omega[a] * omega[b]).scale(j.inertia[a][b]);
                }
            }
            let trans = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            t += (trans.scale(j.mass) + rot).scale(0.5);
        }
        for (j, w) in self.joints.iter().zip(thetad) {
            // rotor: ½ G² J_m θ̇²
            t += (*w * *w).scale(0.5 * j.gear_ratio * j.gear_ratio * j.rotor_inertia);
        }
        t
    }

    /// V(θ) = −Σ mᵢ gᵀ c̄ᵢ.
    fn potential_energy<S: Scalar>(&self, theta: &[S]) -> S {
        let frames = self.link_frames(&self.joints_of(theta));
        let mut v = S::constant(0.0);
        for (j, frame) in self.joints.iter().zip(&frames) {
            for (c, g) in point(frame, &j.com).iter().zip(&self.gravity) {
                v += c.scale(-j.mass * g);
            }
        }
        v
    }
}

/// The Delta robot of seed 001 in its lumped-mass model (rtarm-core's
/// `delta` module documents it): per chain the upper arm (inertia I_br
/// about the motor axis, mass m_br at r_Gb), the rotor (G² J_m), a point
/// mass m_e = m_c + ½ m_fb at the elbow; the platform carries
/// m_nt = m_n + 3·½ m_fb. Positions come from this file's own geometry: the
/// elbows from the joint angles, the platform by trilateration of the three
/// forearm spheres (not the core's circumcentre construction), and their
/// velocities by differentiating those positions.
#[derive(Clone, Debug, PartialEq)]
pub struct DeltaReference {
    /// `[arm] name`.
    pub name: String,
    /// R (m).
    pub base_radius: f64,
    /// r (m).
    pub platform_radius: f64,
    /// L_A (m).
    pub upper_arm_length: f64,
    /// L_B (m).
    pub forearm_length: f64,
    /// m_n (kg).
    pub platform_mass: f64,
    /// m_br (kg).
    pub upper_arm_mass: f64,
    /// m_fb (kg), one chain's forearm.
    pub forearm_mass: f64,
    /// m_c (kg).
    pub elbow_mass: f64,
    /// r_Gb (m).
    pub upper_arm_com: f64,
    /// I_br (kg·m²) about the motor axis.
    pub upper_arm_inertia: f64,
    /// J_m (kg·m², motor side).
    pub motor_inertia: f64,
    /// G.
    pub gear_ratio: f64,
    /// Chain angles about z (rad).
    pub arm_angles: [f64; 3],
    /// g (m/s²) along −z.
    pub gravity: f64,
}

impl DeltaReference {
    /// Reads an arm file. `Ok(None)` for arms that are not Deltas.
    pub fn from_toml(text: &str) -> Result<Option<DeltaReference>, String> {
        let doc: toml::Table = text.parse().map_err(|e| format!("{e}"))?;
        let arm = sub_table(&doc, "arm")?.ok_or("missing [arm]")?;
        if arm.get("kind").and_then(|v| v.as_str()) != Some("delta") {
            return Ok(None);
        }
        let d = sub_table(&doc, "delta")?.ok_or("missing [delta]")?;
        let req = |key: &str| {
            num(d, key, f64::NAN).and_then(|v| {
                if v.is_nan() {
                    Err(format!("missing {key}"))
                } else {
                    Ok(v)
                }
            })
        };
        let angles = if d.contains_key("arm_angles_deg") {
            triple(d, "arm_angles_deg")?
        } else {
            [0.0, 120.0, 240.0]
        };
        let gravity = if arm.contains_key("gravity") {
            -triple(arm, "gravity")?[2]
        } else {
            9.81
        };
        Ok(Some(DeltaReference {
            name: arm.get("name").and_then(|v| v.as_str()).unwrap_or("").to_string(),
            base_radius: req("base_radius")?,
            platform_radius: req("platform_radius")?,
            upper_arm_length: req("upper_arm_length")?,
            forearm_length: req("forearm_length")?,
            platform_mass: req("platform_mass")?,
            upper_arm_mass: req("upper_arm_mass")?,
            forearm_mass: req("forearm_mass")?,
            elbow_mass: req("elbow_mass")?,
            upper_arm_com: req("upper_arm_com")?,
            upper_arm_inertia: req("upper_arm_inertia")?,
            motor_inertia: req("motor_inertia")?,
            gear_ratio: req("gear_ratio")?,
            arm_angles: angles.map(f64::to_radians),
            gravity,
        }))
    }

    /// Radial unit vector of chain `i`.
    fn radial(&self, i: usize) -> [f64; 3] {
        let phi = self.arm_angles[i];
        [phi.cos(), phi.sin(), 0.0]
    }

    /// A point of chain `i` at distance `l` along the upper arm from the
    /// motor axis: R u + l (cos θ u − sin θ e_z) (θ from the horizontal,
    /// positive downward).
    fn along_arm<S: Scalar>(&self, i: usize, theta: S, l: f64) -> [S; 3] {
        let u = self.radial(i);
        let (s, c) = (theta.sin(), theta.cos());
        let radial = S::constant(self.base_radius) + c.scale(l);
        [radial.scale(u[0]), radial.scale(u[1]), -s.scale(l)]
    }

    /// Platform centre: p with |p + r uᵢ − Eᵢ| = L_B for the three elbows
    /// Eᵢ, the lower of the two solutions.
    pub fn platform<S: Scalar>(&self, theta: &[S]) -> [S; 3] {
        // Sphere centres cᵢ = Eᵢ − r uᵢ, all of radius L_B.
        let c: Vec<[S; 3]> = (0..3)
            .map(|i| {
                let e = self.along_arm(i, theta[i], self.upper_arm_length);
                let u = self.radial(i);
                [0, 1, 2].map(|k| e[k] - S::constant(self.platform_radius * u[k]))
            })
            .collect();
        let sub = |a: &[S; 3], b: &[S; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let dot = |a: &[S; 3], b: &[S; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let times = |a: &[S; 3], k: S| [a[0] * k, a[1] * k, a[2] * k];
        // Trilateration in the frame ex along c₂ − c₁, ey in the plane of c₃.
        let c21 = sub(&c[1], &c[0]);
        let c31 = sub(&c[2], &c[0]);
        let d = dot(&c21, &c21).sqrt();
        let ex = times(&c21, d.recip());
        let i = dot(&ex, &c31);
        let ey_raw = sub(&c31, &times(&ex, i));
        let ey = times(&ey_raw, dot(&ey_raw, &ey_raw).sqrt().recip());
        let ez = [
            ex[1] * ey[2] - ex[2] * ey[1],
            ex[2] * ey[0] - ex[0] * ey[2],
            ex[0] * ey[1] - ex[1] * ey[0],
        ];
        let j = dot(&ey, &c31);
        let x = d.scale(0.5);
        let y = (i * i + j * j - (i * x).scale(2.0)) * j.scale(2.0).recip();
        let lb = self.forearm_length;
        let mut z = (S::constant(lb * lb) - x * x - y * y).sqrt();
        if ez[2].value() > 0.0 {
            z = -z;
        }
        [0, 1, 2].map(|k| c[0][k] + x * ex[k] + y * ey[k] + z * ez[k])
    }

    /// m_e: elbow plus half of the chain's forearm.
    fn elbow_point_mass(&self) -> f64 {
        self.elbow_mass + 0.5 * self.forearm_mass
    }

    /// m_nt: platform plus the other halves of the three forearms.
    fn platform_point_mass(&self) -> f64 {
        self.platform_mass + 3.0 * 0.5 * self.forearm_mass
    }
}

impl Lagrangian for DeltaReference {
    fn dof(&self) -> usize {
        3
    }

    /// ½ Σ (G² J_m + I_br) θ̇ᵢ² + ½ m_e |Ėᵢ|² + ½ m_nt |ṗ|².
    fn kinetic_energy<S: Scalar>(&self, theta: &[S], thetad: &[S]) -> S {
        let moving: Vec<Dual<S>> = theta.iter().zip(thetad).map(|(a, b)| Dual::new(*a, *b)).collect();
        let speed2 = |p: [Dual<S>; 3]| p[0].eps * p[0].eps + p[1].eps * p[1].eps + p[2].eps * p[2].eps;
        let mut t = S::constant(0.0);
        let rotating = self.gear_ratio * self.gear_ratio * self.motor_inertia + self.upper_arm_inertia;
        for (i, m) in moving.iter().enumerate() {
            let elbow = self.along_arm(i, *m, self.upper_arm_length);
            t += (m.eps * m.eps).scale(0.5 * rotating) + speed2(elbow).scale(0.5 * self.elbow_point_mass());
        }
        t + speed2(self.platform(&moving)).scale(0.5 * self.platform_point_mass())
    }

    /// g · (Σ m_br z_Gbᵢ + m_e z_Eᵢ + m_nt z_p).
    fn potential_energy<S: Scalar>(&self, theta: &[S]) -> S {
        let mut v = self.platform(theta)[2].scale(self.platform_point_mass());
        for (i, th) in theta.iter().enumerate() {
            let com = self.along_arm(i, *th, self.upper_arm_com);
            let elbow = self.along_arm(i, *th, self.upper_arm_length);
            v += com[2].scale(self.upper_arm_mass) + elbow[2].scale(self.elbow_point_mass());
        }
        v.scale(self.gravity)
    }
}

/// A reference of either shape.
#[derive(Clone, Debug, PartialEq)]
pub enum Reference {
    /// A serial chain.
    Serial(ReferenceArm),
    /// A Delta.
    Delta(DeltaReference),
}

impl Reference {
    /// Reads an arm file of any supported kind.
    pub fn from_toml(text: &str) -> Result<Reference, String> {
        if let Some(arm) = ReferenceArm::from_toml(text)? {
            return Ok(Reference::Serial(arm));
        }
        match DeltaReference::from_toml(text)? {
            Some(delta) => Ok(Reference::Delta(delta)),
            None => Err("unknown arm kind".to_string()),
        }
    }
}

/// `frame` applied to a point given in its own coordinates: R x + p.
fn point<S: Scalar>(frame: &Hom<S>, x: &[f64; 3]) -> [S; 3] {
    std::array::from_fn(|r| {
        let row = &frame[r];
        row[3] + row[0].scale(x[0]) + row[1].scale(x[1]) + row[2].scale(x[2])
    })
}

fn identity<S: Scalar>() -> Hom<S> {
    let mut m = [[S::constant(0.0); 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = S::constant(1.0);
    }
    m
}

fn mul<S: Scalar>(a: &Hom<S>, b: &Hom<S>) -> Hom<S> {
    let mut m = [[S::constant(0.0); 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, out) in row.iter_mut().enumerate() {
            for k in 0..4 {
                *out += a[i][k] * b[k][j];
            }
        }
    }
    m
}

/// Standard DH: Rz(θ) Tz(d) Tx(a) Rx(α), multiplied out.
fn standard_dh<S: Scalar>(theta: S, d: S, a: f64, alpha: f64) -> Hom<S> {
    let (st, ct) = (theta.sin(), theta.cos());
    let (sa, ca) = (alpha.sin(), alpha.cos());
    let (z, one) = (S::constant(0.0), S::constant(1.0));
    [
        [ct, -st.scale(ca), st.scale(sa), ct.scale(a)],
        [st, ct.scale(ca), -ct.scale(sa), st.scale(a)],
        [z, S::constant(sa), S::constant(ca), d],
        [z, z, z, one],
    ]
}

/// Modified DH: Rx(α) Tx(a) Rz(θ) Tz(d), multiplied out.
fn modified_dh<S: Scalar>(a: f64, alpha: f64, theta: S, d: S) -> Hom<S> {
    let (st, ct) = (theta.sin(), theta.cos());
    let (sa, ca) = (alpha.sin(), alpha.cos());
    let (z, one) = (S::constant(0.0), S::constant(1.0));
    [
        [ct, -st, z, S::constant(a)],
        [st.scale(ca), ct.scale(ca), S::constant(-sa), d.scale(-sa)],
        [st.scale(sa), ct.scale(sa), S::constant(ca), d.scale(ca)],
        [z, z, z, one],
    ]
}

fn translation<S: Scalar>(x: S, y: S, z: S) -> Hom<S> {
    let mut m = identity::<S>();
    m[0][3] = x;
    m[1][3] = y;
    m[2][3] = z;
    m
}

fn rot_x<S: Scalar>(angle: S) -> Hom<S> {
    let (s, c) = (angle.sin(), angle.cos());
    let mut m = identity::<S>();
    m[1][1] = c;
    m[1][2] = -s;
    m[2][1] = s;
    m[2][2] = c;
    m
}

fn rot_y<S: Scalar>(angle: S) -> Hom<S> {
    let (s, c) = (angle.sin(), angle.cos());
    let mut m = identity::<S>();
    m[0][0] = c;
    m[0][2] = s;
    m[2][0] = -s;
    m[2][2] = c;
    m
}

fn rot_z<S: Scalar>(angle: S) -> Hom<S> {
    let (s, c) = (angle.sin(), angle.cos());
    let mut m = identity::<S>();
    m[0][0] = c;
    m[0][1] = -s;
    m[1][0] = s;
    m[1][1] = c;
    m
}

#[cfg(test)]
mod test {
    use super::*;

    const PENDULUM: &str = r#"
        [arm]
        name = "pendulum"
        kind = "serial"
        convention = "standard-dh"
        gravity = [0.0, -9.81, 0.0]

        [[joint]]
        type = "revolute"
        a = 0.5
        link = { mass = 2.0, com = [-0.2, 0.0, 0.0], inertia = { xx = 0.01, yy = 0.02, zz = 0.03 } }
        actuator = { gear_ratio = 10.0, rotor_inertia = 1e-4 }
    "#;

    #[test]
    fn a_pendulum_has_the_textbook_equation_of_motion() {
        // COM at r = 0.5 − 0.2 = 0.3 m from the axis; about the axis
        // J = Izz + m r² + G² Jm; τ = J q̈ + m g r cos q (x horizontal, y up).
        let arm = ReferenceArm::from_toml(PENDULUM).unwrap().unwrap();
        let (m, r, g) = (2.0, 0.3, 9.81);
        let j = 0.03 + m * r * r + 100.0 * 1e-4;
        for (q, qd, qdd) in [(0.3, 1.5, -2.0), (-2.0, -0.4, 4.0)] {
            let tau = arm.inverse_dynamics(&[q], &[qd], &[qdd])[0];
            let expected = j * qdd + m * g * r * f64::cos(q);
            assert!((tau - expected).abs() < 1e-12, "{tau} vs {expected}");
            assert!((arm.mass_matrix(&[q])[0][0] - j).abs() < 1e-13);
            assert!((arm.gravity(&[q])[0] - m * g * r * f64::cos(q)).abs() < 1e-12);
            let t = arm.kinetic_energy(&[q], &[qd]);
            assert!((t - 0.5 * j * qd * qd).abs() < 1e-13);
        }
    }

    #[test]
    fn dh_matrices_place_the_frames_as_written() {
        // One standard row: A = Rz(θ) Tz(d) Tx(a) Rx(α): origin at (a cosθ, a sinθ, d).
        let text = PENDULUM.replace("a = 0.5", "a = 0.5\nd = 0.1\nalpha_deg = 90.0");
        let arm = ReferenceArm::from_toml(&text).unwrap().unwrap();
        let f = arm.link_frames(&[0.4_f64])[0];
        assert!((f[0][3] - 0.5 * f64::cos(0.4)).abs() < 1e-15);
        assert!((f[1][3] - 0.5 * f64::sin(0.4)).abs() < 1e-15);
        assert!((f[2][3] - 0.1).abs() < 1e-15);
        // z axis of the frame = Rz(θ) Rx(90°) e_z = (sinθ, −cosθ, 0).
        assert!((f[0][2] - f64::sin(0.4)).abs() < 1e-15 && (f[1][2] + f64::cos(0.4)).abs() < 1e-15);
        // Modified: Rx(α) Tx(a) Rz(θ) Tz(d): origin at (a, −d sinα, d cosα).
        let text = text.replace("standard-dh", "modified-dh");
        let arm = ReferenceArm::from_toml(&text).unwrap().unwrap();
        let f = arm.link_frames(&[0.4_f64])[0];
        assert!((f[0][3] - 0.5).abs() < 1e-15 && (f[1][3] + 0.1).abs() < 1e-15 && f[2][3].abs() < 1e-15);
    }
    #[test]
    fn the_delta_platform_closes_all_three_loops() {
        let text = std::fs::read_to_string(crate::arms_dir().join("delta-isir88.toml")).unwrap();
        let delta = DeltaReference::from_toml(&text).unwrap().unwrap();
        for theta in [[0.3, 0.5, 0.7], [1.2, 0.1, 0.6], [0.9, 0.9, 0.9]] {
            let p = delta.platform(&theta);
            assert!(p[2] < 0.0, "the platform hangs below the base: {p:?}");
            for (i, th) in theta.iter().enumerate() {
                let e = delta.along_arm(i, *th, delta.upper_arm_length);
                let u = delta.radial(i);
                let gap: f64 = (0..3)
                    .map(|k| (p[k] + delta.platform_radius * u[k] - e[k]).powi(2))
                    .sum();
                assert!(
                    (gap.sqrt() - delta.forearm_length).abs() < 1e-14,
                    "chain {i}: {}",
                    gap.sqrt()
                );
            }
        }
        // Symmetric pose: the platform is on the axis.
        let p = delta.platform(&[0.6, 0.6, 0.6]);
        assert!(p[0].abs() < 1e-14 && p[1].abs() < 1e-14, "{p:?}");
    }
}
