//! Parameter classes and base parameters, computed numerically for an
//! arm's structure (seed 003 §3: uniquely identifiable, identifiable in
//! linear combinations only, unidentifiable; Gautier 1991, "Numerical
//! calculation of the base inertial parameters of robots").
//!
//! The regressor is stacked at random states, W = [Y(x₁); ..; Y(x_K)], with
//! every column scaled to unit norm. A column that is zero at every state
//! is **unidentifiable**. The others are taken in a fixed priority order
//! (base to tip; within a link XX, XY, XZ, YZ, ZZ, MX, MY before YY, MZ,
//! M; then IA, FV, FC+, FC−) and kept when they are independent of those
//! kept before (Gram–Schmidt residual above a tolerance): the kept ones are
//! the **base parameters**, the same choice as Khalil's regrouping rules
//! (YYⱼ, MZⱼ, Mⱼ of a revolute joint fold into link j−1; Khalil & Dombre
//! 2002 §14.5). Every column is then W_k = W_b K_k, so W φ = W_b (K φ) and
//! φ_b = K φ (the **regrouping matrix**). A base parameter into which no
//! other parameter folds is **identifiable** alone; every other parameter
//! with a non-zero column is identifiable **only in combination**.

use nalgebra::DMatrix;
use rtarm_core::dynamics::regressor::Parameter;

use crate::arm::SerialArm;
use crate::rng::SplitMix64;

/// Largest |q̈| of the random states (rad/s² or m/s²).
pub const STATE_ACCELERATION: f64 = 5.0;
/// Relative Gram–Schmidt residual below which a column depends on the kept ones.
pub const RANK_TOLERANCE: f64 = 1e-8;
/// Entries of K smaller than this are structural zeros (rounding).
const REGROUPING_ZERO: f64 = 1e-10;

/// What the data can say about one standard parameter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParameterClass {
    /// Identifiable alone (its own base parameter; nothing folds into it).
    Identifiable,
    /// Identifiable only in a linear combination with others.
    Combined,
    /// No effect on any joint torque.
    Unidentifiable,
}

impl ParameterClass {
    /// The word for it.
    pub fn name(self) -> &'static str {
        match self {
            ParameterClass::Identifiable => "identifiable",
            ParameterClass::Combined => "combined",
            ParameterClass::Unidentifiable => "unidentifiable",
        }
    }
}

/// The base parameters of an arm's structure.
#[derive(Clone, Debug)]
pub struct BaseParameters {
    /// Class of each standard parameter.
    pub classes: Vec<ParameterClass>,
    /// The standard parameter that represents each base parameter.
    pub base: Vec<usize>,
    /// K (base × standard): φ_b = K φ.
    pub regrouping: DMatrix<f64>,
    /// Random states stacked.
    pub states: usize,
    /// Smallest relative residual of a kept column (the rank gap's upper side).
    pub smallest_kept: f64,
    /// Largest relative residual of a dropped non-zero column (its lower side).
    pub largest_dropped: f64,
}

/// How to stack.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StackOptions {
    /// Random states.
    pub states: usize,
    /// Seed of the states.
    pub seed: u64,
}

impl Default for StackOptions {
    fn default() -> Self {
        StackOptions { states: 120, seed: 3 }
    }
}

/// Random states (q, q̇, q̈) within the arm's position and velocity limits.
pub fn random_states(arm: &SerialArm, options: &StackOptions) -> Vec<[Vec<f64>; 3]> {
    let mut rng = SplitMix64::new(options.seed);
    (0..options.states)
        .map(|_| {
            let q = arm
                .limits
                .iter()
                .map(|l| rng.uniform(l.position[0], l.position[1]))
                .collect();
            let qd = arm
                .limits
                .iter()
                .map(|l| rng.uniform(-l.velocity, l.velocity))
                .collect();
            let qdd = arm
                .limits
                .iter()
                .map(|_| rng.uniform(-STATE_ACCELERATION, STATE_ACCELERATION))
                .collect();
            [q, qd, qdd]
        })
        .collect()
}

/// W: the regressors at `states`, stacked (joints·states × parameters).
pub fn stack(arm: &SerialArm, states: &[[Vec<f64>; 3]]) -> DMatrix<f64> {
    let (n, p) = (arm.joints(), arm.parameter_count());
    let mut w = DMatrix::<f64>::zeros(n * states.len(), p);
    let mut y = vec![0.0; n * p];
    for (k, [q, qd, qdd]) in states.iter().enumerate() {
        arm.regressor(q, qd, qdd, &mut y);
        for i in 0..n {
            for c in 0..p {
                w[(k * n + i, c)] = y[i * p + c];
            }
        }
    }
    w
}

/// The order in which columns are offered as base parameters (see the
/// module docs): the lower link's parameter represents a combination.
pub fn priority(parameters: usize) -> Vec<usize> {
    use rtarm_core::dynamics::regressor::ParameterKind as K;
    const ORDER: [K; 14] = [
        K::InertiaXX,
        K::InertiaXY,
        K::InertiaXZ,
        K::InertiaYZ,
        K::InertiaZZ,
        K::FirstMomentX,
        K::FirstMomentY,
        K::InertiaYY,
        K::FirstMomentZ,
        K::Mass,
        K::RotorInertia,
        K::Viscous,
        K::CoulombPositive,
        K::CoulombNegative,
    ];
    let joints = parameters / ORDER.len();
    (0..joints)
        .flat_map(|j| {
            ORDER
                .iter()
                .map(move |k| Parameter { joint: j, kind: *k }.index())
        })
        .collect()
}

/// Column norms of `w`.
fn column_norms(w: &DMatrix<f64>) -> Vec<f64> {
    (0..w.ncols()).map(|c| w.column(c).norm()).collect()
}

/// The base parameters of `arm`'s structure from `options.states` random states.
pub fn base_parameters(arm: &SerialArm, options: &StackOptions) -> BaseParameters {
    let w = stack(arm, &random_states(arm, options));
    let mut b = base_parameters_of(&w);
    b.states = options.states;
    b
}

/// The base parameters of the stacked regressor `w` (see the module docs).
pub fn base_parameters_of(w: &DMatrix<f64>) -> BaseParameters {
    let p = w.ncols();
    let norms = column_norms(w);
    let largest = norms.iter().copied().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let zero: Vec<bool> = norms.iter().map(|n| *n <= 1e-12 * largest).collect();
    // Greedy selection by modified Gram–Schmidt on unit columns, twice
    // orthogonalised (Björck 1996 §2.4).
    let mut basis: Vec<nalgebra::DVector<f64>> = Vec::new();
    let mut base = Vec::new();
    let (mut smallest_kept, mut largest_dropped) = (f64::INFINITY, 0.0_f64);
    for c in priority(p) {
        if zero[c] {
            continue;
        }
        let mut v = w.column(c) / norms[c];
        for _ in 0..2 {
            for q in &basis {
                let d = q.dot(&v);
                v -= q * d;
            }
        }
        let r = v.norm();
        if r > RANK_TOLERANCE {
            smallest_kept = smallest_kept.min(r);
            basis.push(v / r);
            base.push(c);
        } else {
            largest_dropped = largest_dropped.max(r);
        }
    }
    base.sort_unstable();
    // K: least squares W_b K = W on unit-scaled columns, then unscaled.
    let wb = DMatrix::<f64>::from_fn(w.nrows(), base.len(), |r, k| w[(r, base[k])] / norms[base[k]]);
    let scaled = DMatrix::<f64>::from_fn(
        w.nrows(),
        p,
        |r, c| {
            if zero[c] { 0.0 } else { w[(r, c)] / norms[c] }
        },
    );
    let beta = wb
        .svd(true, true)
        .solve(&scaled, 1e-12)
        .unwrap_or_else(|_| DMatrix::zeros(base.len(), p));
    let mut k = DMatrix::<f64>::from_fn(base.len(), p, |i, c| {
        if zero[c] {
            0.0
        } else {
            beta[(i, c)] * norms[c] / norms[base[i]]
        }
    });
    for (i, &c) in base.iter().enumerate() {
        for col in 0..p {
            if col == c {
                k[(i, col)] = 1.0;
            } else if base.contains(&col) || k[(i, col)].abs() < REGROUPING_ZERO {
                k[(i, col)] = 0.0;
            }
        }
    }
    let classes = (0..p)
        .map(|c| {
            if zero[c] {
                ParameterClass::Unidentifiable
            } else if let Some(i) = base.iter().position(|&b| b == c) {
                let alone = (0..p).all(|col| col == c || k[(i, col)] == 0.0);
                if alone {
                    ParameterClass::Identifiable
                } else {
                    ParameterClass::Combined
                }
            } else {
                ParameterClass::Combined
            }
        })
        .collect();
    BaseParameters {
        classes,
        base,
        regrouping: k,
        states: 0,
        smallest_kept,
        largest_dropped,
    }
}

/// Rank of `w` by the SVD of its unit-scaled columns: singular values above
/// `tolerance` times the largest (the direct numerical rank test).
pub fn svd_rank(w: &DMatrix<f64>, tolerance: f64) -> usize {
    let norms = column_norms(w);
    let largest = norms.iter().copied().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let scaled = DMatrix::<f64>::from_fn(w.nrows(), w.ncols(), |r, c| {
        if norms[c] <= 1e-12 * largest {
            0.0
        } else {
            w[(r, c)] / norms[c]
        }
    });
    let s = scaled.singular_values();
    let top = s.max();
    s.iter().filter(|v| **v > tolerance * top).count()
}

impl BaseParameters {
    /// Number of base parameters.
    pub fn len(&self) -> usize {
        self.base.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.base.is_empty()
    }

    /// φ_b = K φ.
    pub fn regroup(&self, phi: &[f64]) -> Vec<f64> {
        (0..self.len())
            .map(|i| (0..phi.len()).map(|c| self.regrouping[(i, c)] * phi[c]).sum())
            .collect()
    }

    /// The base regressor of stacked `w`: its base columns.
    pub fn select(&self, w: &DMatrix<f64>) -> DMatrix<f64> {
        DMatrix::from_fn(w.nrows(), self.len(), |r, i| w[(r, self.base[i])])
    }

    /// Name of base parameter `i`: Khalil's, with an R (regrouped) after
    /// the symbol when others fold into it: `ZZR1`, `XY2`.
    pub fn name(&self, i: usize) -> String {
        let p = Parameter::at(self.base[i]);
        match self.classes[self.base[i]] {
            ParameterClass::Identifiable => p.to_string(),
            _ => format!("{}R{}", p.kind.symbol(), p.joint + 1),
        }
    }

    /// Base parameter `i` as a sum over standard ones: (standard index, coefficient).
    pub fn expression(&self, i: usize) -> Vec<(usize, f64)> {
        (0..self.regrouping.ncols())
            .filter(|&c| self.regrouping[(i, c)] != 0.0)
            .map(|c| (c, self.regrouping[(i, c)]))
            .collect()
    }

    /// Base parameter `i` written out: `ZZR1 = ZZ1 + IA1 + YY2 + 0.3 MZ2`.
    pub fn formula(&self, i: usize) -> String {
        let mut s = format!("{} = ", self.name(i));
        for (n, (c, k)) in self.expression(i).into_iter().enumerate() {
            let name = Parameter::at(c).to_string();
            let (sign, mag) = if k < 0.0 { ("-", -k) } else { ("+", k) };
            if n == 0 {
                if sign == "-" {
                    s.push('-');
                }
            } else {
                s.push_str(&format!(" {sign} "));
            }
            if (mag - 1.0).abs() < 1e-9 {
                s.push_str(&name);
            } else {
                s.push_str(&format!("{} {name}", trim(mag)));
            }
        }
        s
    }

    /// Indices of standard parameters of `class`.
    pub fn of_class(&self, class: ParameterClass) -> Vec<usize> {
        (0..self.classes.len())
            .filter(|&c| self.classes[c] == class)
            .collect()
    }
}

/// A coefficient with up to 6 significant digits, no trailing zeros.
fn trim(v: f64) -> String {
    let s = format!("{v:.6e}");
    let parsed: f64 = s.parse().unwrap_or(v);
    let plain = format!("{parsed}");
    if plain.len() <= 12 {
        plain
    } else {
        format!("{parsed:.4e}")
    }
}
