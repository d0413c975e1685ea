//! Physically consistent estimation: the standard parameters φ closest to
//! the data whose every link has a positive-definite pseudo-inertia matrix
//! (Wensing, Kim & Slotine 2017, "Linear matrix inequalities for
//! physically consistent inertial parameter identification", eq. 8):
//!
//! J(φ) = [[Σ, h], [hᵀ, m]] ≻ 0,  Σ = ½ tr(I) E − I  (I about the frame
//! origin, h = m·c),
//!
//! which holds exactly when some positive mass density has these ten
//! moments (mass > 0, the triangle inequality at the centre of mass).
//!
//! Solved by a log-barrier interior-point method (Boyd & Vandenberghe 2004
//! §11.3): minimise ‖A φ − t‖² + ε ‖φ − φ₀‖² − μ Σⱼ log det Jⱼ(φ) by
//! damped Newton steps that keep every Jⱼ ≻ 0, for μ decreasing tenfold to
//! a negligible weight. A = W_b K is the weighted base regressor times the
//! regrouping (the data see only φ_b = K φ); the small ε keeps what the
//! data cannot see at the prior φ₀ (the arm file). The problem is convex,
//! so the result is its minimum whatever the start (the prior, moved inside
//! the cone where it is on or outside its boundary).

use nalgebra::{DMatrix, DVector, Matrix4};
use rtarm_core::dynamics::regressor::{LINK_PARAMETERS, PARAMETERS_PER_JOINT};

/// Weight of ‖φ − φ₀‖² relative to the mean diagonal of AᵀA.
const REGULARIZATION: f64 = 1e-9;
/// Last barrier weight relative to the first.
const BARRIER_END: f64 = 1e-10;
/// Newton steps per barrier weight, at most.
const NEWTON_STEPS: usize = 40;

/// The result.
#[derive(Clone, Debug)]
pub struct PhysicalEstimate {
    /// Standard parameters, every link physically consistent.
    pub standard: Vec<f64>,
    /// Smallest eigenvalue of each link's pseudo-inertia, relative to its
    /// largest.
    pub margin: Vec<f64>,
    /// Newton steps taken.
    pub steps: usize,
}

/// The pseudo-inertia J of one link's standard parameters `block`
/// (M, MX, MY, MZ, XX, XY, XZ, YY, YZ, ZZ; Wensing et al. 2017 eq. 8).
pub fn pseudo_inertia(block: &[f64]) -> Matrix4<f64> {
    let b = |i: usize| block.get(i).copied().unwrap_or(0.0);
    let (m, hx, hy, hz) = (b(0), b(1), b(2), b(3));
    let (xx, xy, xz, yy, yz, zz) = (b(4), b(5), b(6), b(7), b(8), b(9));
    let half = 0.5 * (xx + yy + zz);
    Matrix4::new(
        half - xx,
        -xy,
        -xz,
        hx,
        -xy,
        half - yy,
        -yz,
        hy,
        -xz,
        -yz,
        half - zz,
        hz,
        hx,
        hy,
        hz,
        m,
    )
}

/// The link parameters (M, MX, .., ZZ) of a pseudo-inertia: I = tr(Σ) E − Σ.
fn from_pseudo_inertia(j: &Matrix4<f64>) -> [f64; LINK_PARAMETERS] {
    let tr = j[(0, 0)] + j[(1, 1)] + j[(2, 2)];
    [
        j[(3, 3)],
        j[(0, 3)],
        j[(1, 3)],
        j[(2, 3)],
        tr - j[(0, 0)],
        -j[(0, 1)],
        -j[(0, 2)],
        tr - j[(1, 1)],
        -j[(1, 2)],
        tr - j[(2, 2)],
    ]
}

/// Whether one link's parameters `block` are physically consistent (J ≻ 0).
pub fn is_physical(block: &[f64]) -> bool {
    pseudo_inertia(block).cholesky().is_some()
}

/// ∂J/∂φₖ for the link parameter k (J is linear in φ).
fn basis(k: usize) -> Matrix4<f64> {
    let mut e = [0.0; LINK_PARAMETERS];
    e[k] = 1.0;
    pseudo_inertia(&e)
}

/// The barrier −Σ log det Jⱼ, its gradient and Hessian over φ; `None`
/// outside the cone.
fn barrier(phi: &[f64], links: usize) -> Option<(f64, DVector<f64>, DMatrix<f64>)> {
    let p = phi.len();
    let (mut value, mut g, mut h) = (0.0, DVector::zeros(p), DMatrix::zeros(p, p));
    let e: Vec<Matrix4<f64>> = (0..LINK_PARAMETERS).map(basis).collect();
    for j in 0..links {
        let o = j * PARAMETERS_PER_JOINT;
        let chol = pseudo_inertia(&phi[o..o + LINK_PARAMETERS]).cholesky()?;
        let l = chol.l();
        value -= 2.0 * (0..4).map(|i| l[(i, i)].ln()).sum::<f64>();
        let inv = chol.inverse();
        // ∇ −log det J = −tr(J⁻¹ Eₖ), ∇² = tr(J⁻¹ Eₖ J⁻¹ Eₗ).
        let ie: Vec<Matrix4<f64>> = e.iter().map(|ek| inv * ek).collect();
        for a in 0..LINK_PARAMETERS {
            g[o + a] -= ie[a].trace();
            for b in 0..LINK_PARAMETERS {
                h[(o + a, o + b)] += (ie[a] * ie[b]).trace();
            }
        }
    }
    Some((value, g, h))
}

/// φ₀ moved inside the cone: each link's J shifted by what makes its
/// smallest eigenvalue 10⁻⁶ of its largest (at least).
fn feasible_start(prior: &[f64], links: usize) -> Vec<f64> {
    let mut phi = prior.to_vec();
    for j in 0..links {
        let o = j * PARAMETERS_PER_JOINT;
        let jm = pseudo_inertia(&phi[o..o + LINK_PARAMETERS]);
        let eig = jm.symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.max().abs().max(1e-12));
        if lo < 1e-6 * hi {
            let shifted = jm + Matrix4::identity() * (1e-6 * hi - lo);
            phi[o..o + LINK_PARAMETERS].copy_from_slice(&from_pseudo_inertia(&shifted));
        }
    }
    phi
}

/// The physically consistent φ minimising ‖a φ − t‖² (see the module
/// docs); `a` is rows × standard parameters, `prior` the file's φ, `links`
/// the number of links.
pub fn physical_estimate(
    a: &DMatrix<f64>,
    t: &DVector<f64>,
    prior: &[f64],
    links: usize,
) -> PhysicalEstimate {
    let p = prior.len();
    let ata = a.transpose() * a;
    let atb = a.transpose() * t;
    let mean_diag = (0..p).map(|i| ata[(i, i)]).sum::<f64>() / p as f64;
    let eps = REGULARIZATION * mean_diag.max(f64::MIN_POSITIVE);
    let phi0 = DVector::from_column_slice(prior);
    let quad = |x: &DVector<f64>| -> f64 {
        let r = a * x - t;
        r.norm_squared() + eps * (x - &phi0).norm_squared()
    };
    let mut x = DVector::from_vec(feasible_start(prior, links));
    // First weight: the data term's size spread over the 4 eigenvalues of
    // each link.
    let mut mu = (quad(&x) / (4 * links).max(1) as f64).max(f64::MIN_POSITIVE);
    let end = mu * BARRIER_END;
    let mut steps = 0;
    let objective = |x: &DVector<f64>, mu: f64| -> Option<f64> {
        let (b, _, _) = barrier(x.as_slice(), links)?;
        Some(quad(x) + mu * b)
    };
    while mu >= end {
        for _ in 0..NEWTON_STEPS {
            let Some((_, gb, hb)) = barrier(x.as_slice(), links) else {
                break;
            };
            let g = (&ata * &x - &atb) * 2.0 + (&x - &phi0) * (2.0 * eps) + gb * mu;
            let mut h = &ata * 2.0 + hb * mu;
            for i in 0..p {
                h[(i, i)] += 2.0 * eps;
            }
            let Some(step) = h.cholesky().map(|c| c.solve(&(-&g))) else {
                break;
            };
            // Newton decrement λ²/2 below rounding of the objective: done.
            let decrement = -g.dot(&step);
            let Some(f) = objective(&x, mu) else { break };
            if decrement <= 1e-12 * f.abs().max(f64::MIN_POSITIVE) {
                break;
            }
            // Backtracking (Armijo), staying inside the cone.
            let mut s = 1.0;
            let mut moved = false;
            while s > 1e-12 {
                let trial = &x + &step * s;
                if let Some(ft) = objective(&trial, mu)
                    && ft <= f - 0.25 * s * decrement
                {
                    x = trial;
                    moved = true;
                    break;
                }
                s *= 0.5;
            }
            steps += 1;
            if !moved {
                break;
            }
        }
        mu *= 0.1;
    }
    let standard: Vec<f64> = x.iter().copied().collect();
    let margin = (0..links)
        .map(|j| {
            let o = j * PARAMETERS_PER_JOINT;
            let eig = pseudo_inertia(&standard[o..o + LINK_PARAMETERS]).symmetric_eigenvalues();
            eig.min() / eig.max().abs().max(f64::MIN_POSITIVE)
        })
        .collect();
    PhysicalEstimate {
        standard,
        margin,
        steps,
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn pseudo_inertia_round_trips_and_tells_physical_links() {
        // A 2 kg box-like link off the origin: physical.
        let (m, c) = (2.0, [0.1, -0.05, 0.2]);
        let ic = [0.03, 0.0, 0.0, 0.04, 0.0, 0.05];
        let h = [m * c[0], m * c[1], m * c[2]];
        let steiner = |a: usize, b: usize| {
            let d = if a == b {
                c.iter().map(|v| v * v).sum::<f64>()
            } else {
                0.0
            };
            m * (d - c[a] * c[b])
        };
        let block = [
            m,
            h[0],
            h[1],
            h[2],
            ic[0] + steiner(0, 0),
            ic[1] - m * c[0] * c[1],
            ic[2] - m * c[0] * c[2],
            ic[3] + steiner(1, 1),
            ic[4] - m * c[1] * c[2],
            ic[5] + steiner(2, 2),
        ];
        assert!(is_physical(&block));
        let back = from_pseudo_inertia(&pseudo_inertia(&block));
        for (a, b) in back.iter().zip(&block) {
            assert!((a - b).abs() < 1e-15);
        }
        // Negative mass, or a moment breaking the triangle inequality: not.
        let mut bad = block;
        bad[0] = -1.0;
        assert!(!is_physical(&bad));
        let mut bad = block;
        bad[9] = bad[4] + bad[7] + 0.01;
        assert!(!is_physical(&bad));
    }

    #[test]
    fn an_infeasible_least_squares_solution_is_pulled_onto_the_cone() {
        // One link, data that see ZZ alone and ask for ZZ = −0.1: the
        // closest physical value is ZZ ≈ 0 (plus a barrier margin).
        let mut prior = vec![0.0; PARAMETERS_PER_JOINT];
        prior[0] = 1.0;
        prior[4] = 0.02;
        prior[7] = 0.02;
        prior[9] = 0.01;
        let a = DMatrix::from_fn(1, PARAMETERS_PER_JOINT, |_, c| if c == 9 { 1.0 } else { 0.0 });
        let t = DVector::from_element(1, -0.1);
        let e = physical_estimate(&a, &t, &prior, 1);
        assert!(is_physical(&e.standard[..LINK_PARAMETERS]));
        assert!(
            e.standard[9] > 0.0 && e.standard[9] < 1e-3,
            "ZZ {}",
            e.standard[9]
        );
    }
}
