//! The learning filter checked on the whole arm: the per-joint design
//! ([`design`]) sees each joint alone, but a torque at one joint
//! accelerates the others through M⁻¹. This module checks the same
//! monotonic-convergence condition with the coupling and, where it fails,
//! lowers every learning gain by one factor and widens every filter.
//!
//! # Method (docs/ilc.md)
//!
//! 1. *The arm's loop at points along the program* (every eighth of it,
//!    and the home): e answers u through
//!    the n × n P(s) = (M s² + C s + K)⁻¹, C = diag(K_d), K = diag(K_p)
//!    for laws in torque units; C = M diag(K_d), K = M diag(K_p) for laws
//!    in acceleration units (the computed torque multiplies by M, leaving
//!    P = G(s) M⁻¹); a voltage drive's back-emf adds to C. M includes the
//!    rotors' G² J.
//! 2. *Sampled* with a zero-order hold (the matrix exponential of the
//!    augmented [A B; 0 0] T), P(z) = C (zI − Φ)⁻¹ Γ per frequency.
//! 3. *The condition*: ρ = sup over θ and the points of σ̄(W Q (I − L P) W⁻¹)
//!    ≤ the target, σ̄ the largest singular value, Q and L the joints'
//!    filters and learning laws on the diagonal, W = diag(√(k̃ᵢ / gᵢ)) with
//!    gᵢ the joint's learning gain and k̃ᵢ its K_p in the law's units: the
//!    norm in which the DC map I − diag(g/k̃) M⁻¹ of a computed torque is
//!    symmetric (so its contraction is its spectral radius). The target is
//!    1 − [`design::MARGIN`], or half-way from the DC contraction to 1 for
//!    a law slower than that (as per joint).
//! 4. *The cure*: the gains scaled by κ in [`GAIN_SCALES`] (the first that
//!    works; only when the gains were not given), each joint's filter
//!    designed again for its scaled gain, then every pole widened together,
//!    αᵢ(s) = 1 − (1 − αᵢ)(1 − s), by bisection on s until ρ meets the
//!    target.

use nalgebra::{Complex, DMatrix};

use super::design::{self, JointDesign, JointLaw, JointLoop};

/// The common gain scales tried, largest first.
pub const GAIN_SCALES: [f64; 8] = [1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.125, 0.09];
/// Frequencies on [0, π] the coupled condition is checked at.
const GRID: usize = 96;
/// The coupled loop is sampled at every (samples / POINTS)-th sample of
/// the program (POINTS or POINTS + 1 of them) and at the home.
pub const POINTS: usize = 8;

type Cx = Complex<f64>;

/// The arm's loop at one point: P(s) = (M s² + C s + K)⁻¹, n × n.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmLoop {
    /// M (with the rotors).
    pub mass: DMatrix<f64>,
    /// C.
    pub damping: DMatrix<f64>,
    /// K.
    pub stiffness: DMatrix<f64>,
}

impl ArmLoop {
    /// The loop of mass matrix `mass` under gains `kp`, `kd` in the law's
    /// units (`acceleration_units`: the law multiplies them by M), with
    /// `damping` (back-emf) added to C.
    pub fn new(
        mass: DMatrix<f64>,
        kp: &[f64],
        kd: &[f64],
        damping: &[f64],
        acceleration_units: bool,
    ) -> Self {
        let diag = |v: &[f64]| DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(v));
        let (c, k) = if acceleration_units {
            (&mass * diag(kd), &mass * diag(kp))
        } else {
            (diag(kd), diag(kp))
        };
        ArmLoop {
            damping: c + diag(damping),
            stiffness: k,
            mass,
        }
    }

    fn joints(&self) -> usize {
        self.mass.nrows()
    }
}

/// θ_n on [0, π], denser at low frequency (θ_0 = 0: DC).
fn theta(n: usize) -> f64 {
    design::grid_theta(n, GRID)
}

/// r e^{iθ}.
fn polar(r: f64, theta: f64) -> Cx {
    Cx::new(r * theta.cos(), r * theta.sin())
}

/// e^A by scaling and squaring a Taylor series (A small and dense).
fn expm(a: &DMatrix<f64>) -> DMatrix<f64> {
    let norm = a
        .row_iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let squarings = if norm > 0.25 {
        (norm / 0.25).log2().ceil() as i32
    } else {
        0
    };
    let a = a / 2f64.powi(squarings);
    let n = a.nrows();
    let mut sum = DMatrix::<f64>::identity(n, n);
    let mut term = DMatrix::<f64>::identity(n, n);
    // ‖A‖ ≤ 1/4: 14 terms leave less than 1e-17 of e^‖A‖.
    for k in 1..=14 {
        term = &term * &a / k as f64;
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

/// (P, P_v)(e^{iθ_n}) of `l` sampled at `period`, every grid frequency;
/// `None` when M is singular or a pole is on the unit circle (such a
/// point is left out of the check).
fn response(l: &ArmLoop, period: f64) -> Option<Vec<(DMatrix<Cx>, DMatrix<Cx>)>> {
    let n = l.joints();
    let minv = l.mass.clone().try_inverse()?;
    // x = (e, ė): A = [0 I; −M⁻¹K −M⁻¹C], B = [0; M⁻¹], augmented [A B; 0 0] T.
    let mut aug = DMatrix::<f64>::zeros(3 * n, 3 * n);
    for i in 0..n {
        aug[(i, n + i)] = 1.0;
    }
    aug.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &l.stiffness));
    aug.view_mut((n, n), (n, n)).copy_from(&(-&minv * &l.damping));
    aug.view_mut((n, 2 * n), (n, n)).copy_from(&minv);
    sampled(&expm(&(aug * period)), n)
}

/// (P, P_v) per grid frequency from e^{[A B; 0 0] T} of an `n`-joint loop.
fn sampled(e: &DMatrix<f64>, n: usize) -> Option<Vec<(DMatrix<Cx>, DMatrix<Cx>)>> {
    let phi = e.view((0, 0), (2 * n, 2 * n)).map(|v| Cx::new(v, 0.0));
    let gam = e.view((0, 2 * n), (2 * n, n)).map(|v| Cx::new(v, 0.0));
    let mut out = Vec::with_capacity(GRID);
    for k in 0..GRID {
        let z = polar(1.0, theta(k));
        let zi = DMatrix::<Cx>::identity(2 * n, 2 * n) * z - &phi;
        // zI − Φ is regular on the unit circle for a stable loop.
        let x = zi.lu().solve(&gam)?;
        out.push((x.rows(0, n).into_owned(), x.rows(n, n).into_owned()));
    }
    Some(out)
}

/// The sampled responses of `loops` (the singular ones left out).
pub fn responses(loops: &[ArmLoop], period: f64) -> Responses {
    Responses(loops.iter().filter_map(|l| response(l, period)).collect())
}

/// [`responses`]: per loop, per frequency, (P, P_v).
pub struct Responses(Vec<Vec<(DMatrix<Cx>, DMatrix<Cx>)>>);

/// σ̄ of `m` (largest singular value).
fn largest_singular_value(m: &DMatrix<Cx>) -> f64 {
    m.singular_values().iter().copied().fold(0.0, f64::max)
}

/// The joints' laws, one [`JointDesign`] each, on the coupled loop.
struct Laws<'a> {
    kind: &'a [JointLaw],
    designs: &'a [JointDesign],
    /// √(k̃ᵢ / gᵢ).
    weights: &'a [f64],
}

/// (ρ, the DC contraction) of `laws` with poles `alpha`.
fn rho(r: &Responses, laws: &Laws, alpha: &[f64]) -> (f64, f64) {
    let n = laws.designs.len();
    let mut sup: f64 = 0.0;
    let mut dc: f64 = 0.0;
    for loop_ in &r.0 {
        for (k, (p, pv)) in loop_.iter().enumerate() {
            let t = theta(k);
            let cos = t.cos();
            let mut m = DMatrix::<Cx>::identity(n, n);
            for i in 0..n {
                let d = &laws.designs[i];
                let q = design::q_filter(alpha[i], cos);
                for j in 0..n {
                    // Row i of L P: seed 000 eq. 4.8 Φ z^l P, seed 001 eq. 6 Λ P + Γ P_v.
                    let lp = match laws.kind[i] {
                        JointLaw::PType { .. } => polar(d.gain, d.lead as f64 * t) * p[(i, j)],
                        JointLaw::PdType { lambda, gamma } => p[(i, j)] * lambda + pv[(i, j)] * gamma,
                    };
                    m[(i, j)] = (m[(i, j)] - lp) * (q * laws.weights[i] / laws.weights[j]);
                }
            }
            let s = largest_singular_value(&m);
            sup = sup.max(s);
            if k == 0 {
                dc = dc.max(s);
            }
        }
    }
    (sup, dc)
}

/// The per-joint designs after the coupled check.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmDesign {
    /// Each joint's law and filter (gains scaled, poles widened).
    pub joints: Vec<JointDesign>,
    /// κ: the common scale of the learning gains.
    pub gain_scale: f64,
    /// ρ of the coupled loop with these.
    pub rho: f64,
    /// The target ρ had to meet.
    pub target: f64,
    /// Whether it is met.
    pub met: bool,
}

/// The per-joint side of the design, joint by joint.
#[derive(Clone, Copy, Debug)]
pub struct PerJoint<'a> {
    /// Each joint's loops along the program ([`design::joint_loops`]).
    pub loops: &'a [Vec<JointLoop>],
    /// Each joint's law as asked for.
    pub laws: &'a [JointLaw],
    /// What [`design::design_joint`] chose for it.
    pub designs: &'a [JointDesign],
    /// k̃ᵢ: K_p in the law's units (the weights of the norm).
    pub stiffness: &'a [f64],
}

/// Checks the per-joint designs on the coupled `responses` and cures them
/// (module docs); `scalable`: the gains were not given; `filter`: the
/// pole the user gave.
pub fn design_arm(
    responses: &Responses,
    period: f64,
    joints: PerJoint,
    scalable: bool,
    filter: Option<f64>,
) -> ArmDesign {
    let PerJoint {
        loops: joint_loops,
        laws,
        designs,
        stiffness,
    } = joints;
    let weights: Vec<f64> = designs
        .iter()
        .zip(stiffness)
        .map(|(d, k)| {
            if d.gain > 0.0 && *k > 0.0 {
                (k / d.gain).sqrt()
            } else {
                1.0
            }
        })
        .collect();
    let scales: &[f64] = if scalable { &GAIN_SCALES } else { &GAIN_SCALES[..1] };
    let mut first: Option<ArmDesign> = None;
    for &kappa in scales {
        // Each joint's law at κ, its filter designed again around the scaled gain.
        let mut scaled_laws = Vec::with_capacity(laws.len());
        let mut scaled = Vec::with_capacity(laws.len());
        for ((law, d), loops) in laws.iter().zip(designs).zip(joint_loops) {
            let law = match *law {
                JointLaw::PType { kp, .. } => JointLaw::PType {
                    gain: Some(d.gain * kappa),
                    lead: Some(d.lead),
                    kp,
                },
                JointLaw::PdType { lambda, gamma } => JointLaw::PdType {
                    lambda: lambda * kappa,
                    gamma: gamma * kappa,
                },
            };
            let redo = kappa < 1.0;
            scaled.push(if redo {
                design::design_joint(loops, period, law, filter)
            } else {
                *d
            });
            scaled_laws.push(law);
        }
        let laws_k = Laws {
            kind: &scaled_laws,
            designs: &scaled,
            weights: &weights,
        };
        let base: Vec<f64> = scaled.iter().map(|d| d.alpha).collect();
        let widen = |s: f64| -> Vec<f64> { base.iter().map(|a| 1.0 - (1.0 - a) * (1.0 - s)).collect() };
        let (r0, dc) = rho(responses, &laws_k, &base);
        let relax = !scalable || kappa < 1.0 || matches!(laws[0], JointLaw::PdType { .. });
        let target = if relax {
            design::target(dc)
        } else {
            1.0 - design::MARGIN
        };
        let done = |alpha: &[f64], rho: f64, met: bool| {
            let mut joints = scaled.clone();
            for (((j, a), law), loops) in joints.iter_mut().zip(alpha).zip(&scaled_laws).zip(joint_loops) {
                if *a != j.alpha {
                    // The joint's own ρ with the widened pole.
                    *j = design::design_joint(loops, period, *law, Some(*a));
                }
            }
            ArmDesign {
                joints,
                gain_scale: kappa,
                rho,
                target,
                met,
            }
        };
        if r0 <= target {
            return done(&base, r0, true);
        }
        if filter.is_none() {
            let hi = 0.995;
            let (r_hi, _) = rho(responses, &laws_k, &widen(hi));
            if r_hi <= target {
                let (mut lo, mut up) = (0.0, hi);
                for _ in 0..16 {
                    let mid = 0.5 * (lo + up);
                    if rho(responses, &laws_k, &widen(mid)).0 <= target {
                        up = mid
                    } else {
                        lo = mid
                    }
                }
                let alpha = widen(up);
                let (r, _) = rho(responses, &laws_k, &alpha);
                return done(&alpha, r, true);
            }
        }
        if first.is_none() {
            first = Some(done(&base, r0, false));
        }
    }
    first.unwrap_or(ArmDesign {
        joints: designs.to_vec(),
        gain_scale: 1.0,
        rho: f64::INFINITY,
        target: 1.0 - design::MARGIN,
        met: false,
    })
}

#[cfg(test)]
mod test {
    use super::*;
    use rtarm_core::linalg::JointVector;

    /// Each joint of a 2-joint arm designed alone (p-type, 1 ms).
    struct Joints {
        loops: Vec<Vec<JointLoop>>,
        laws: Vec<JointLaw>,
        designs: Vec<JointDesign>,
    }

    impl Joints {
        fn design(
            light: JointVector<2>,
            home: JointVector<2>,
            kp: JointVector<2>,
            kd: JointVector<2>,
            acc: bool,
        ) -> Self {
            let mut j = Joints {
                loops: Vec::new(),
                laws: Vec::new(),
                designs: Vec::new(),
            };
            for i in 0..2 {
                let l = design::joint_loops(i, [light, home], &home, &kp, &kd, &JointVector::zeros(), acc);
                let law = JointLaw::PType {
                    gain: None,
                    lead: None,
                    kp: kp[i],
                };
                j.designs.push(design::design_joint(&l, 0.001, law, None));
                j.loops.push(l);
                j.laws.push(law);
            }
            j
        }

        fn per_joint<'a>(&'a self, stiffness: &'a [f64]) -> PerJoint<'a> {
            PerJoint {
                loops: &self.loops,
                laws: &self.laws,
                designs: &self.designs,
                stiffness,
            }
        }
    }

    #[test]
    fn the_matrix_exponential_is_the_per_joint_zero_order_hold() {
        let joint = JointLoop {
            inertia: 0.5,
            damping: 40.0,
            stiffness: 900.0,
        };
        let (phi, gam) = design::zoh(&joint, 0.002);
        let l = ArmLoop::new(
            DMatrix::from_element(1, 1, joint.inertia),
            &[joint.stiffness],
            &[joint.damping],
            &[0.0],
            false,
        );
        let mut aug = DMatrix::<f64>::zeros(3, 3);
        aug[(0, 1)] = 1.0;
        aug[(1, 0)] = -l.stiffness[(0, 0)] / joint.inertia;
        aug[(1, 1)] = -l.damping[(0, 0)] / joint.inertia;
        aug[(1, 2)] = 1.0 / joint.inertia;
        let e = expm(&(aug * 0.002));
        for (i, j, want) in [
            (0, 0, phi[0][0]),
            (0, 1, phi[0][1]),
            (1, 0, phi[1][0]),
            (1, 1, phi[1][1]),
            (0, 2, gam[0]),
            (1, 2, gam[1]),
        ] {
            assert!(
                (e[(i, j)] - want).abs() < 1e-9 * want.abs().max(1e-6),
                "{i},{j}: {} vs {want}",
                e[(i, j)]
            );
        }
    }

    /// A strongly coupled two-joint arm under a law in acceleration units
    /// (a computed torque: P = G(s) M⁻¹): M, K_p (1/s²), the joints' designs.
    fn coupled_arm() -> (DMatrix<f64>, [f64; 2], Joints) {
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.3, 1.3, 1.0]);
        let inv = m.clone().try_inverse().unwrap();
        let kp_acc = [400.0, 400.0];
        let home = JointVector::<2>::new(m[(0, 0)], m[(1, 1)]);
        let light = JointVector::<2>::new(1.0 / inv[(0, 0)], 1.0 / inv[(1, 1)]);
        let kp = JointVector::<2>::new(kp_acc[0] * home[0], kp_acc[1] * home[1]);
        let kd = kp * 0.1;
        (m, kp_acc, Joints::design(light, home, kp, kd, true))
    }

    /// The largest eigenvalue of diag(g / k̃) M⁻¹ (real: similar to a symmetric matrix).
    fn dc_eigen_max(m: &DMatrix<f64>, g: &[f64], kp_acc: &[f64]) -> f64 {
        let inv = m.clone().try_inverse().unwrap();
        let d = DMatrix::from_fn(2, 2, |i, j| if i == j { (g[i] / kp_acc[i]).sqrt() } else { 0.0 });
        (&d * inv * &d).symmetric_eigenvalues().max()
    }

    #[test]
    fn the_coupled_check_lowers_gains_the_joints_alone_accept() {
        let (m, kp_acc, joints) = coupled_arm();
        let designs = &joints.designs;
        assert!(designs.iter().all(|d| d.met), "{designs:?}");
        // Each joint alone contracts at DC, but the coupled DC map
        // I − diag(Φ/k̃) M⁻¹ has an eigenvalue below −1: learning diverges.
        let g: Vec<f64> = designs.iter().map(|d| d.gain).collect();
        let lambda = dc_eigen_max(&m, &g, &kp_acc);
        assert!(lambda > 2.0, "{lambda}");

        let arm = [ArmLoop::new(m.clone(), &kp_acc, &[40.0, 40.0], &[0.0, 0.0], true)];
        let r = responses(&arm, 0.001);
        let fixed = design_arm(&r, 0.001, joints.per_joint(&kp_acc), false, None);
        assert!(!fixed.met && fixed.rho > 1.0, "{fixed:?}");
        let cured = design_arm(&r, 0.001, joints.per_joint(&kp_acc), true, None);
        assert!(
            cured.met && cured.gain_scale < 1.0 && cured.rho <= cured.target,
            "{cured:?}"
        );
        // The scaled gains' DC map contracts: every eigenvalue of
        // diag(κΦ/k̃) M⁻¹ in (0, 2).
        let g: Vec<f64> = cured.joints.iter().map(|d| d.gain).collect();
        assert!((g[0] - cured.gain_scale * designs[0].gain).abs() < 1e-9);
        let lambda = dc_eigen_max(&m, &g, &kp_acc);
        assert!(lambda < 2.0 - 1e-3, "{lambda}");
    }

    #[test]
    fn uncoupled_joints_keep_their_own_design() {
        // M diagonal: the arm is its joints side by side.
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 1.0]);
        let home = JointVector::<2>::new(2.0, 1.0);
        let kp = JointVector::<2>::new(800.0, 400.0);
        let kd = JointVector::<2>::new(80.0, 40.0);
        let joints = Joints::design(home, home, kp, kd, false);
        let designs = &joints.designs;
        let arm = [ArmLoop::new(m, kp.as_slice(), kd.as_slice(), &[0.0, 0.0], false)];
        let out = design_arm(
            &responses(&arm, 0.001),
            0.001,
            joints.per_joint(kp.as_slice()),
            true,
            None,
        );
        assert!(out.met && out.gain_scale == 1.0, "{out:?}");
        // Its ρ is the worse joint's, up to the grids' difference.
        let worst = designs.iter().map(|d| d.rho).fold(0.0, f64::max);
        assert!(out.rho <= worst + 0.01, "{} vs {worst}", out.rho);
        for (a, b) in out.joints.iter().zip(designs) {
            assert!(
                a.alpha >= b.alpha - 1e-12 && a.alpha <= b.alpha + 0.05,
                "{a:?} vs {b:?}"
            );
        }
    }
}
