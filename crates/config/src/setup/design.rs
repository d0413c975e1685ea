//! The learning filter, designed: per joint a zero-phase Q-filter (and for
//! the p-type law the gain Φ and lead l when not given) that meets the
//! monotonic-convergence condition of ILC with a stated margin.
//!
//! # Method (docs/ilc.md)
//!
//! 1. *The loop, linearised along the program.* With the feedback law
//!    closed, joint i's tracking error e = q_d − q answers the learned
//!    torque u through P(s) = 1 / (m s² + c s + k): m the joint's inertia
//!    from the lightest, 1/(M⁻¹)_ii (the torque at joint i with the others
//!    free: the coupling a computed torque leaves, P = M⁻¹ G(s)), to the
//!    heaviest, M_ii (plus the rotor's G² J), over the trajectory, c = K_d (+ the back-emf k_t²/R of a voltage drive),
//!    k = K_p, in torque units (for laws in acceleration units, k and c
//!    both at the home's inertia and scaled by m, as the computed torque
//!    does). Every combination is a plant the design must satisfy.
//! 2. *Sampled at the period.* P is discretised with a zero-order hold
//!    (u(k) acts over [kT, (k + 1)T], e(k) is read at kT), so the sampled
//!    P(z) = C (zI − Φ)⁻¹ Γ carries the loop's one-sample delay; the
//!    velocity error's P_v(z) uses C = [0 1].
//! 3. *The condition.* One repetition maps e_j to e_{j+1} = Q(1 − L P) e_j
//!    (u_{j+1} = Q(u_j + L e_j)), with L(z) = Φ z^l (seed 000 eq. 4.8) or
//!    Λ + Γ P_v/P (seed 001 eq. 6). Learning converges monotonically when
//!    ρ = sup_θ |Q(e^{iθ}) (1 − L P)(e^{iθ})| < 1 over θ = ωT ∈ [0, π]
//!    (the frequency-domain form of ‖Q(1 − LP)‖ < 1 for long
//!    repetitions; the lifted finite-time matrix differs at the ends). The
//!    design asks ρ ≤ 1 − [`MARGIN`]; when the law's gain is given and its
//!    own low-frequency contraction |1 − L P(1)| is above that (a slow
//!    law: seed 001's Λ), ρ ≤ (1 + |1 − L P(1)|)/2.
//! 4. *The filter.* Q is the forward-backward first-order filter of pole
//!    α, Q(θ) = (1 − α)² / (1 − 2α cos θ + α²): real (zero phase), 1 at
//!    DC, falling with α at every θ > 0, so the smallest α (the widest
//!    learning bandwidth) meeting the condition is found by bisection.
//! 5. *The p-type gain and lead*, when not given: every Φ = κ K_p (κ in
//!    [`GAIN_RATIOS`]) and l = 0 ..= [`MAX_LEAD`] is tried, the pair that
//!    needs the smallest α wins (ties: the larger gain, then the smaller
//!    lead).

use rtarm_core::linalg::JointVector;

/// The stated margin: ρ ≤ 1 − MARGIN.
pub const MARGIN: f64 = 0.05;
/// The p-type gains tried, as ratios of K_p.
pub const GAIN_RATIOS: [f64; 5] = [1.0, 0.7, 0.5, 0.35, 0.25];
/// The longest p-type lead tried (samples).
pub const MAX_LEAD: usize = 40;
/// Frequencies on [0, π] the condition is checked at.
const GRID: usize = 256;

/// One linear loop of one joint: P(s) = 1 / (m s² + c s + k).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLoop {
    /// m (kg·m² or kg).
    pub inertia: f64,
    /// c (N·m·s/rad).
    pub damping: f64,
    /// k (N·m/rad).
    pub stiffness: f64,
}

/// The law to design around; `None`s are chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointLaw {
    /// Φ z^l.
    PType {
        /// Φ, or chosen.
        gain: Option<f64>,
        /// l, or chosen.
        lead: Option<usize>,
        /// K_p in torque units (the scale of the gains tried).
        kp: f64,
    },
    /// Λ + Γ d/dt.
    PdType {
        /// Λ.
        lambda: f64,
        /// Γ.
        gamma: f64,
    },
}

/// What the design chose for one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointDesign {
    /// Φ or Λ.
    pub gain: f64,
    /// l (p-type; 0 for pd-type).
    pub lead: usize,
    /// The Q-filter's pole α (0: no filter needed).
    pub alpha: f64,
    /// ρ = sup_θ |Q(1 − LP)| over the loops, with this α.
    pub rho: f64,
    /// The bound ρ had to meet.
    pub target: f64,
    /// Whether it is met (false: no α < 1 meets it; α is then the largest tried).
    pub met: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct C(f64, f64);

impl C {
    fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    fn sub(self, o: C) -> C {
        C(self.0 - o.0, self.1 - o.1)
    }
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn scale(self, s: f64) -> C {
        C(self.0 * s, self.1 * s)
    }
    fn div(self, o: C) -> C {
        let d = o.0 * o.0 + o.1 * o.1;
        C(
            (self.0 * o.0 + self.1 * o.1) / d,
            (self.1 * o.0 - self.0 * o.1) / d,
        )
    }
    fn abs(self) -> f64 {
        self.0.hypot(self.1)
    }
    fn expi(theta: f64) -> C {
        C(theta.cos(), theta.sin())
    }
}

/// The ZOH discretisation of x' = A x + B u, x = (e, ė), A = [0 1; −k/m −c/m],
/// B = [0; 1/m]: (Φ, Γ) by RK4 over one period.
pub(super) fn zoh(l: &JointLoop, period: f64) -> ([[f64; 2]; 2], [f64; 2]) {
    let f = |x: [f64; 2], u: f64| [x[1], (-l.stiffness * x[0] - l.damping * x[1] + u) / l.inertia];
    let steps = 200;
    let h = period / steps as f64;
    let integrate = |mut x: [f64; 2], u: f64| {
        for _ in 0..steps {
            let k1 = f(x, u);
            let k2 = f([x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]], u);
            let k3 = f([x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]], u);
            let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]], u);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        x
    };
    let c0 = integrate([1.0, 0.0], 0.0);
    let c1 = integrate([0.0, 1.0], 0.0);
    let g = integrate([0.0, 0.0], 1.0);
    ([[c0[0], c1[0]], [c0[1], c1[1]]], g)
}

/// θ_n on [0, π], denser at low frequency.
fn theta(n: usize) -> f64 {
    grid_theta(n, GRID)
}

/// θ_n of a grid of `grid` frequencies on [0, π], denser at low frequency.
pub(super) fn grid_theta(n: usize, grid: usize) -> f64 {
    let s = n as f64 / (grid - 1) as f64;
    core::f64::consts::PI * s * s
}

/// e^{i l θ_n}, from a table of l = 0 ..= [`MAX_LEAD`] made once: a design
/// evaluates it some 10⁶ times, and cos costs 20× more in the emulated
/// guest (software FMA) than here.
fn expi_lead(l: usize, n: usize) -> C {
    static TABLE: std::sync::OnceLock<Vec<[C; GRID]>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..=MAX_LEAD)
            .map(|l| core::array::from_fn(|n| C::expi(l as f64 * theta(n))))
            .collect()
    });
    match table.get(l) {
        Some(row) => row[n],
        None => C::expi(l as f64 * theta(n)),
    }
}

/// (P, P_v)(e^{iθ}) of `l` sampled at `period`, at every grid frequency.
fn response(l: &JointLoop, period: f64) -> Vec<(C, C)> {
    let (phi, gam) = zoh(l, period);
    (0..GRID)
        .map(|n| {
            let z = expi_lead(1, n);
            // (zI − Φ)⁻¹ Γ by Cramer's rule.
            let a = z.sub(C(phi[0][0], 0.0));
            let b = C(-phi[0][1], 0.0);
            let c = C(-phi[1][0], 0.0);
            let d = z.sub(C(phi[1][1], 0.0));
            let det = a.mul(d).sub(b.mul(c));
            let g0 = C(gam[0], 0.0);
            let g1 = C(gam[1], 0.0);
            let x0 = d.mul(g0).sub(b.mul(g1)).div(det);
            let x1 = a.mul(g1).sub(c.mul(g0)).div(det);
            (x0, x1)
        })
        .collect()
}

/// The zero-phase filter's gain Q(θ_n) for pole α.
fn q_gain(alpha: f64, n: usize) -> f64 {
    q_filter(alpha, expi_lead(1, n).0)
}

/// The forward-backward filter of pole α at a frequency of cosine `cos_theta`.
pub(super) fn q_filter(alpha: f64, cos_theta: f64) -> f64 {
    // Q(e^{iθ}) = (1 − α)² / (1 − 2α cos θ + α²)
    (1.0 - alpha).powi(2) / (1.0 - 2.0 * alpha * cos_theta + alpha * alpha)
}

/// |1 − L P| at every grid frequency, the worst over the loops.
fn contraction(responses: &[Vec<(C, C)>], learn: &dyn Fn(usize, C, C) -> C) -> Vec<f64> {
    (0..GRID)
        .map(|n| {
            responses
                .iter()
                .map(|r| C(1.0, 0.0).sub(learn(n, r[n].0, r[n].1)).abs())
                .fold(0.0, f64::max)
        })
        .collect()
}

/// ρ(α) = sup_θ Q(θ) |1 − LP(θ)|.
fn rho(g: &[f64], alpha: f64) -> f64 {
    g.iter()
        .enumerate()
        .map(|(n, v)| q_gain(alpha, n) * v)
        .fold(0.0, f64::max)
}

/// The target for the low-frequency contraction `dc` (step 3 of the method).
pub(super) fn target(dc: f64) -> f64 {
    (1.0 - MARGIN).max(0.5 * (1.0 + dc))
}

/// What ρ must not exceed for |1 − LP| = `g`: 1 − margin, or with `relax`
/// (the law's gain is given) [`target`] of its low-frequency contraction.
fn goal(g: &[f64], relax: bool) -> f64 {
    if relax { target(g[0]) } else { 1.0 - MARGIN }
}

/// The smallest α meeting ρ ≤ target for |1 − LP| = `g`, or the given
/// one; `relax`: the law's gain is given, the target may move with its
/// low-frequency contraction (step 3).
fn choose_alpha(g: &[f64], given: Option<f64>, relax: bool) -> (f64, f64, f64, bool) {
    let t = goal(g, relax);
    if let Some(a) = given {
        let r = rho(g, a);
        return (a, r, t, r <= t);
    }
    if rho(g, 0.0) <= t {
        return (0.0, rho(g, 0.0), t, true);
    }
    let hi_alpha = 0.995;
    if rho(g, hi_alpha) > t {
        return (hi_alpha, rho(g, hi_alpha), t, false);
    }
    let (mut lo, mut hi) = (0.0, hi_alpha);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if rho(g, mid) <= t { hi = mid } else { lo = mid }
    }
    (hi, rho(g, hi), t, true)
}

/// Designs joint `law` for `loops` (the joint's loops along the program)
/// sampled at `period`, with the Q-filter pole `given` when the user set
/// it: see the module docs.
pub fn design_joint(loops: &[JointLoop], period: f64, law: JointLaw, given: Option<f64>) -> JointDesign {
    let responses: Vec<_> = loops.iter().map(|l| response(l, period)).collect();
    match law {
        JointLaw::PdType { lambda, gamma } => {
            // seed 001 eq. 6: L P = Λ P + Γ P_v
            let g = contraction(&responses, &|_, p, pv| p.scale(lambda).add(pv.scale(gamma)));
            let (alpha, rho, target, met) = choose_alpha(&g, given, true);
            JointDesign {
                gain: lambda,
                lead: 0,
                alpha,
                rho,
                target,
                met,
            }
        }
        JointLaw::PType { gain, lead, kp } => {
            let gains: Vec<f64> = match gain {
                Some(g) => vec![g],
                None => GAIN_RATIOS.iter().map(|r| r * kp).collect(),
            };
            let leads: Vec<usize> = match lead {
                Some(l) => vec![l],
                None => (0..=MAX_LEAD).collect(),
            };
            let mut best: Option<JointDesign> = None;
            for &phi in &gains {
                for &l in &leads {
                    // seed 000 eq. 4.8: L(z) = Φ z^l
                    let g = contraction(&responses, &|n, p, _| expi_lead(l, n).mul(p).scale(phi));
                    // ρ falls as α grows: a pair above the target just
                    // below the best α so far cannot beat it.
                    if let Some(b) = best.as_ref().filter(|b| b.met && given.is_none())
                        && (b.alpha <= 1e-9 || rho(&g, b.alpha - 1e-9) > goal(&g, gain.is_some()))
                    {
                        continue;
                    }
                    let (alpha, rho, target, met) = choose_alpha(&g, given, gain.is_some());
                    let d = JointDesign {
                        gain: phi,
                        lead: l,
                        alpha,
                        rho,
                        target,
                        met,
                    };
                    let better = match &best {
                        None => true,
                        Some(b) => (d.met && !b.met) || (d.met == b.met && d.alpha < b.alpha - 1e-9),
                    };
                    if better {
                        best = Some(d);
                    }
                }
            }
            best.unwrap_or(JointDesign {
                gain: 0.0,
                lead: 0,
                alpha: 0.0,
                rho: 1.0,
                target: 1.0 - MARGIN,
                met: false,
            })
        }
    }
}

/// Joint i's loops along the program: for the lightest and heaviest
/// inertia `inertia[i]` on the trajectory, the loop with the gains as
/// given (`kp`, `kd` in torque units at the home's inertia `home`) and,
/// for a law in acceleration units, the same scaled by m / m_home;
/// `damping` is added to c (a voltage drive's back-emf).
pub fn joint_loops<const N: usize>(
    i: usize,
    inertia: [JointVector<N>; 2],
    home: &JointVector<N>,
    kp: &JointVector<N>,
    kd: &JointVector<N>,
    damping: &JointVector<N>,
    acceleration_units: bool,
) -> Vec<JointLoop> {
    let mut out = Vec::new();
    for m in [inertia[0][i], inertia[1][i]] {
        out.push(JointLoop {
            inertia: m,
            damping: kd[i] + damping[i],
            stiffness: kp[i],
        });
        if acceleration_units && home[i] > 0.0 {
            let s = m / home[i];
            out.push(JointLoop {
                inertia: m,
                damping: kd[i] * s + damping[i],
                stiffness: kp[i] * s,
            });
        }
    }
    out
}

#[cfg(test)]
mod test {
    use super::*;

    fn joint() -> JointLoop {
        // ω_n = 20 rad/s, ζ = 1 at m = 1.
        JointLoop {
            inertia: 1.0,
            damping: 40.0,
            stiffness: 400.0,
        }
    }

    #[test]
    fn the_sampled_loop_has_the_continuous_dc_gain_and_a_delay() {
        let r = response(&joint(), 0.001);
        assert!((r[0].0.abs() - 1.0 / 400.0).abs() < 1e-9, "{:?}", r[0]);
        // Past the bandwidth the phase lags beyond 90 degrees.
        let n = (1..GRID).find(|n| theta(*n) / 0.001 > 200.0).unwrap();
        assert!(r[n].0.0 < 0.0, "{:?}", r[n]);
    }

    #[test]
    fn a_design_meets_its_condition_and_an_unfiltered_p_type_does_not() {
        let loops = [joint()];
        let law = JointLaw::PType {
            gain: Some(400.0),
            lead: Some(0),
            kp: 400.0,
        };
        // Without a filter, P-type without lead violates |1 − LP| < 1 at high frequency.
        let g = contraction(&[response(&joint(), 0.001)], &|_, p, _| p.scale(400.0));
        assert!(rho(&g, 0.0) > 1.0, "{}", rho(&g, 0.0));
        let d = design_joint(&loops, 0.001, law, None);
        assert!(d.met && d.alpha > 0.0 && d.rho <= d.target + 1e-12, "{d:?}");
        assert!(d.target <= 1.0 - MARGIN + 1e-12);
        // The bisection found the edge: a slightly wider filter fails.
        assert!(rho(&g, d.alpha * 0.9) > d.target);
        // Choosing the lead needs no more filtering than lead 0.
        let free = design_joint(
            &loops,
            0.001,
            JointLaw::PType {
                gain: None,
                lead: None,
                kp: 400.0,
            },
            None,
        );
        assert!(free.met && free.alpha <= d.alpha, "{free:?} vs {d:?}");
    }

    #[test]
    fn a_given_filter_is_kept_and_judged() {
        let d = design_joint(
            &[joint()],
            0.001,
            JointLaw::PdType {
                lambda: 13.6,
                gamma: 0.0,
            },
            Some(0.0),
        );
        assert_eq!(d.alpha, 0.0);
        // The low-frequency contraction is 1 − 13.6/400: the target moves half-way to 1.
        assert!((d.target - 0.5 * (2.0 - 13.6 / 400.0)).abs() < 1e-6, "{d:?}");
    }
}
