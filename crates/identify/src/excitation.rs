//! Exciting trajectories: finite Fourier series per joint (Swevers, Ganseman,
//! Tükel, De Schutter & Van Brussel 1997, eq. 8–9), within the joint
//! position, velocity and acceleration limits, chosen for a low condition
//! number of the stacked base regressor (seed 003 §3: a persistently
//! exciting trajectory; Gautier & Khalil 1992).
//!
//! qᵢ(t) = qᵢ₀ + Σₗ aᵢₗ/(ω l) sin(ω l t) − bᵢₗ/(ω l) cos(ω l t), ω = 2π/T_f.
//!
//! The search is deterministic for a seed: random candidates, then a local
//! refinement (random perturbations of all coefficients with a shrinking
//! step, kept when they lower the condition number). Each candidate is
//! scaled joint by joint onto the limits, so every candidate is feasible.

use nalgebra::DMatrix;

use crate::arm::SerialArm;
use crate::classes::BaseParameters;
use crate::rng::SplitMix64;

/// A finite Fourier series per joint.
#[derive(Clone, Debug, PartialEq)]
pub struct FourierTrajectory {
    /// Fundamental period T_f (s).
    pub period: f64,
    /// qᵢ₀ per joint.
    pub offset: Vec<f64>,
    /// aᵢₗ (joint × harmonic), rad/s.
    pub sine: Vec<Vec<f64>>,
    /// bᵢₗ (joint × harmonic), rad/s.
    pub cosine: Vec<Vec<f64>>,
}

impl FourierTrajectory {
    /// (q, q̇, q̈) at time `t` (Swevers et al. 1997 eq. 8 and its derivatives).
    pub fn sample(&self, t: f64) -> [Vec<f64>; 3] {
        let w = 2.0 * std::f64::consts::PI / self.period;
        let n = self.offset.len();
        let (mut q, mut qd, mut qdd) = (self.offset.clone(), vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            for (l, (a, b)) in self.sine[i].iter().zip(&self.cosine[i]).enumerate() {
                let wl = w * (l + 1) as f64;
                let (s, c) = (wl * t).sin_cos();
                q[i] += a / wl * s - b / wl * c;
                qd[i] += a * c + b * s;
                qdd[i] += -a * wl * s + b * wl * c;
            }
        }
        [q, qd, qdd]
    }
}

/// What to search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExciteOptions {
    /// Fundamental period T_f (s).
    pub period: f64,
    /// Harmonics per joint.
    pub harmonics: usize,
    /// Samples per period for the condition number.
    pub samples: usize,
    /// Random candidates.
    pub candidates: usize,
    /// Refinement steps.
    pub refinements: usize,
    /// Seed.
    pub seed: u64,
    /// Acceleration limit (rad/s² or m/s²; the arm files have none).
    pub acceleration: f64,
    /// Fraction of each limit used (< 1 leaves room for tracking errors).
    pub margin: f64,
}

impl Default for ExciteOptions {
    fn default() -> Self {
        ExciteOptions {
            period: 10.0,
            harmonics: 5,
            samples: 200,
            candidates: 30,
            refinements: 150,
            seed: 1,
            acceleration: 5.0,
            margin: 0.9,
        }
    }
}

/// The result of a search.
#[derive(Clone, Debug)]
pub struct Excitation {
    /// The trajectory.
    pub trajectory: FourierTrajectory,
    /// Condition number of the stacked base regressor, columns scaled to unit norm.
    pub condition: f64,
    /// The same without scaling (depends on units).
    pub condition_unscaled: f64,
    /// The best random candidate's condition number (before refinement).
    pub condition_random: f64,
    /// Largest |τᵢ| / torque limitᵢ along the trajectory with the file's parameters (0 without limits).
    pub torque_ratio: f64,
}

/// Condition number of `w`'s columns (scaled to unit norm when `scaled`).
pub fn condition_number(w: &DMatrix<f64>, scaled: bool) -> f64 {
    let mut m = w.clone();
    if scaled {
        for mut c in m.column_iter_mut() {
            let n = c.norm();
            if n > 0.0 {
                c /= n;
            }
        }
    }
    let s = m.singular_values();
    let (lo, hi) = (s.min(), s.max());
    if lo > 0.0 { hi / lo } else { f64::INFINITY }
}

/// The stacked base regressor along `trajectory` at `samples` instants of one period.
pub fn base_regressor(
    arm: &SerialArm,
    base: &BaseParameters,
    trajectory: &FourierTrajectory,
    samples: usize,
) -> DMatrix<f64> {
    let (n, p) = (arm.joints(), arm.parameter_count());
    let mut w = DMatrix::<f64>::zeros(n * samples, base.len());
    let mut y = vec![0.0; n * p];
    for k in 0..samples {
        let t = trajectory.period * k as f64 / samples as f64;
        let [q, qd, qdd] = trajectory.sample(t);
        arm.regressor(&q, &qd, &qdd, &mut y);
        for i in 0..n {
            for (b, &c) in base.base.iter().enumerate() {
                w[(k * n + i, b)] = y[i * p + c];
            }
        }
    }
    w
}

/// Scales each joint's coefficients so that the trajectory stays within
/// `margin` of the position, velocity and acceleration limits (checked on
/// a grid of 8 samples per period of the highest harmonic, at least 400).
fn fit_to_limits(arm: &SerialArm, options: &ExciteOptions, tr: &mut FourierTrajectory) {
    let grid = (8 * options.harmonics).max(400);
    let mut dev = vec![[0.0_f64; 3]; arm.joints()];
    for k in 0..grid {
        let [q, qd, qdd] = tr.sample(tr.period * k as f64 / grid as f64);
        for i in 0..arm.joints() {
            dev[i][0] = dev[i][0].max((q[i] - tr.offset[i]).abs());
            dev[i][1] = dev[i][1].max(qd[i].abs());
            dev[i][2] = dev[i][2].max(qdd[i].abs());
        }
    }
    for (i, l) in arm.limits.iter().enumerate() {
        let half = 0.5 * (l.position[1] - l.position[0]) * options.margin;
        let allowed = [
            half,
            l.velocity * options.margin,
            options.acceleration * options.margin,
        ];
        let scale = (0..3)
            .map(|k| {
                if dev[i][k] > 0.0 {
                    allowed[k] / dev[i][k]
                } else {
                    1.0
                }
            })
            .fold(f64::INFINITY, f64::min);
        for v in tr.sine[i].iter_mut().chain(tr.cosine[i].iter_mut()) {
            *v *= scale;
        }
    }
}

/// Largest |τᵢ| / limitᵢ along `tr` with the file's standard parameters.
pub fn torque_ratio(arm: &SerialArm, tr: &FourierTrajectory, samples: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for k in 0..samples {
        let [q, qd, qdd] = tr.sample(tr.period * k as f64 / samples as f64);
        let tau = arm.torque(&arm.standard, &q, &qd, &qdd);
        for (t, l) in tau.iter().zip(&arm.limits) {
            if l.torque.is_finite() {
                worst = worst.max(t.abs() / l.torque);
            }
        }
    }
    worst
}

/// Searches a trajectory for `arm` (see the module docs); `progress` gets
/// one line per stage.
pub fn excite(
    arm: &SerialArm,
    base: &BaseParameters,
    options: &ExciteOptions,
    progress: &mut dyn FnMut(String),
) -> Excitation {
    let n = arm.joints();
    let h = options.harmonics.max(1);
    let mut rng = SplitMix64::new(options.seed);
    let offset: Vec<f64> = arm
        .limits
        .iter()
        .map(|l| 0.5 * (l.position[0] + l.position[1]))
        .collect();
    let cost = |tr: &FourierTrajectory| -> f64 {
        if torque_ratio(arm, tr, options.samples / 2) > options.margin {
            return f64::INFINITY;
        }
        condition_number(&base_regressor(arm, base, tr, options.samples), true)
    };
    let candidate = |rng: &mut SplitMix64| {
        let mut draw = || {
            (0..n)
                .map(|_| (0..h).map(|_| rng.uniform(-1.0, 1.0)).collect())
                .collect()
        };
        let mut tr = FourierTrajectory {
            period: options.period,
            offset: offset.clone(),
            sine: draw(),
            cosine: draw(),
        };
        fit_to_limits(arm, options, &mut tr);
        tr
    };
    let mut best = candidate(&mut rng);
    let mut best_cost = cost(&best);
    for c in 1..options.candidates.max(1) {
        let tr = candidate(&mut rng);
        let k = cost(&tr);
        if k < best_cost {
            best = tr;
            best_cost = k;
        }
        if (c + 1) % 10 == 0 || c + 1 == options.candidates {
            progress(format!(
                "random search {}/{}: best condition number {best_cost:.1}",
                c + 1,
                options.candidates
            ));
        }
    }
    let condition_random = best_cost;
    let mut step = 0.3;
    let mut failures = 0;
    for r in 0..options.refinements {
        let mut tr = best.clone();
        for v in tr.sine.iter_mut().chain(tr.cosine.iter_mut()).flatten() {
            *v *= 1.0 + step * rng.uniform(-1.0, 1.0);
            *v += 0.1 * step * rng.uniform(-1.0, 1.0);
        }
        fit_to_limits(arm, options, &mut tr);
        let k = cost(&tr);
        if k < best_cost {
            best = tr;
            best_cost = k;
            failures = 0;
        } else {
            failures += 1;
            if failures >= 10 {
                step *= 0.7;
                failures = 0;
            }
        }
        if (r + 1) % 50 == 0 || r + 1 == options.refinements {
            progress(format!(
                "refinement {}/{}: condition number {best_cost:.1} (step {step:.3})",
                r + 1,
                options.refinements
            ));
        }
    }
    let w = base_regressor(arm, base, &best, options.samples);
    Excitation {
        condition: best_cost,
        condition_unscaled: condition_number(&w, false),
        condition_random,
        torque_ratio: torque_ratio(arm, &best, options.samples),
        trajectory: best,
    }
}

/// The trajectory as CSV (`t,q1..,qd1..,qdd1..`, the `file:` trajectory of
/// the setup stage), every `step` s for `duration` s.
pub fn to_csv(tr: &FourierTrajectory, step: f64, duration: f64) -> String {
    use std::fmt::Write as _;
    let n = tr.offset.len();
    let mut s = String::from("t");
    for prefix in ["q", "qd", "qdd"] {
        for j in 1..=n {
            let _ = write!(s, ",{prefix}{j}");
        }
    }
    s.push('\n');
    let samples = (duration / step).round() as usize + 1;
    for k in 0..samples {
        let t = k as f64 * step;
        let _ = write!(s, "{t:.6}");
        for v in tr.sample(t).iter().flatten() {
            let _ = write!(s, ",{v:.12e}");
        }
        s.push('\n');
    }
    s
}
