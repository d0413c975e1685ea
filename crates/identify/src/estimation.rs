//! Estimation of the base and friction parameters from a log (seed 003 §3;
//! Gautier & Poignet 2001, "Extended Kalman filtering and weighted least
//! squares dynamic identification of robot", for the weighting).
//!
//! Per segment of the log: positions (and velocities when logged) are
//! low-pass filtered forwards and backwards (4th-order Butterworth, zero
//! phase), velocity and acceleration come from 5-point central differences
//! of the filtered signals, the base regressor is built at every sample,
//! and the torque and every regressor column go through the same
//! zero-phase filter (Gautier's parallel filtering: filt(τ) = filt(Y_b) φ_b
//! holds exactly because the filter is linear), then both are decimated.
//! Ordinary least squares gives residuals per joint; each joint's rows are
//! weighted by 1/σⱼ and solved again; the covariance σ² (WᵀW)⁻¹ of the
//! weighted problem gives the standard deviations. The last `validation`
//! fraction of each segment is kept out and predicted.

use nalgebra::{DMatrix, DVector};

use crate::IdentifyError;
use crate::arm::SerialArm;
use crate::classes::BaseParameters;

/// One stretch of a log without restarts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Segment {
    /// Sample times (s).
    pub time: Vec<f64>,
    /// q per joint (joint × sample).
    pub q: Vec<Vec<f64>>,
    /// q̇ per joint, when the log has it.
    pub qd: Option<Vec<Vec<f64>>>,
    /// Torque per joint.
    pub torque: Vec<Vec<f64>>,
}

/// A log: rtarmd's telemetry CSV or `rtarm simulate --csv`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Log {
    /// Which format it was.
    pub format: &'static str,
    /// Stretches without restarts.
    pub segments: Vec<Segment>,
}

/// Reads a log of an arm of `joints` joints: columns `t`, `q1..`, torque
/// as `tau1..` (`rtarm simulate --csv`, segments split by `iteration`) or
/// `torque1..` with `qd1..` (rtarmd telemetry; rows with mode 1, running,
/// segments split where cycles are missing).
pub fn read_log(text: &str, joints: usize) -> Result<Log, IdentifyError> {
    let bad = |m: String| IdentifyError::BadLog(m);
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let cols =
        |prefix: &str| -> Option<Vec<usize>> { (1..=joints).map(|j| col(&format!("{prefix}{j}"))).collect() };
    let t = col("t").ok_or_else(|| bad("no t column".into()))?;
    let q = cols("q").ok_or_else(|| bad(format!("needs q1..q{joints} columns")))?;
    let (format, tau, qd, split) = if let Some(tau) = cols("tau") {
        ("rtarm simulate --csv", tau, None, col("iteration"))
    } else if let Some(tau) = cols("torque") {
        ("rtarmd telemetry", tau, cols("qd"), col("cycle"))
    } else {
        return Err(bad(format!(
            "needs tau1..tau{joints} or torque1..torque{joints} columns"
        )));
    };
    let mode = col("mode");
    let mut log = Log {
        format,
        segments: Vec::new(),
    };
    let mut last_split: Option<f64> = None;
    for (n, line) in lines.enumerate() {
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        let get = |c: usize| v.get(c).copied().unwrap_or(f64::NAN);
        if mode.is_some_and(|m| get(m) != 1.0) {
            last_split = None;
            continue;
        }
        let marker = split.map(get);
        let fresh = match (format, marker, last_split) {
            (_, _, None) => true,
            ("rtarm simulate --csv", Some(m), Some(l)) => m != l,
            (_, Some(m), Some(l)) => m != l + 1.0,
            _ => false,
        };
        last_split = marker.or(Some(0.0));
        if fresh {
            log.segments.push(Segment {
                time: Vec::new(),
                q: vec![Vec::new(); joints],
                qd: qd.as_ref().map(|_| vec![Vec::new(); joints]),
                torque: vec![Vec::new(); joints],
            });
        }
        let Some(seg) = log.segments.last_mut() else {
            continue;
        };
        let values = std::iter::once(get(t))
            .chain(q.iter().map(|c| get(*c)))
            .chain(tau.iter().map(|c| get(*c)));
        if values.clone().any(|x| !x.is_finite()) {
            return Err(bad(format!("row {}: a value is missing or not a number", n + 2)));
        }
        seg.time.push(get(t));
        for j in 0..joints {
            seg.q[j].push(get(q[j]));
            seg.torque[j].push(get(tau[j]));
            if let (Some(cols), Some(qd)) = (&qd, seg.qd.as_mut()) {
                qd[j].push(get(cols[j]));
            }
        }
    }
    log.segments.retain(|s| s.time.len() > 10);
    if log.segments.is_empty() {
        return Err(bad("no stretch of more than 10 samples".into()));
    }
    Ok(log)
}

/// A biquad section (direct form II transposed).
#[derive(Clone, Copy, Debug)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// Low-pass at `w0` rad/sample with quality `q` (bilinear transform
    /// with pre-warping; Bristow-Johnson's audio EQ cookbook).
    fn low_pass(w0: f64, q: f64) -> Self {
        let (s, c) = w0.sin_cos();
        let alpha = s / (2.0 * q);
        let a0 = 1.0 + alpha;
        Biquad {
            b: [(1.0 - c) / 2.0 / a0, (1.0 - c) / a0, (1.0 - c) / 2.0 / a0],
            a: [-2.0 * c / a0, (1.0 - alpha) / a0],
        }
    }

    /// Filters `x` in place, started at rest on x[0].
    fn run(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        let (mut z1, mut z2) = ((1.0 - b0) * x0, (b2 - a2) * x0);
        for v in x.iter_mut() {
            let y = b0 * *v + z1;
            z1 = b1 * *v - a1 * y + z2;
            z2 = b2 * *v - a2 * y;
            *v = y;
        }
    }
}

/// Zero-phase 4th-order Butterworth low-pass at `cutoff` Hz for samples
/// `dt` s apart: two biquads (Q = 0.5412, 1.3066), forwards then
/// backwards over an odd reflection of 6 cut-off periods at each end
/// (Gustafsson 1996 for the idea; the reflection keeps the ends smooth).
pub fn zero_phase_low_pass(x: &[f64], dt: f64, cutoff: f64) -> Vec<f64> {
    let n = x.len();
    if n < 3 {
        return x.to_vec();
    }
    let w0 = 2.0 * std::f64::consts::PI * cutoff * dt;
    if w0 >= std::f64::consts::PI * 0.95 {
        return x.to_vec();
    }
    let sections = [
        Biquad::low_pass(w0, 1.0 / (2.0 * (std::f64::consts::PI / 8.0).cos())),
        Biquad::low_pass(w0, 1.0 / (2.0 * (3.0 * std::f64::consts::PI / 8.0).cos())),
    ];
    let pad = ((6.0 / (cutoff * dt)) as usize).clamp(1, n - 1);
    let mut y = Vec::with_capacity(n + 2 * pad);
    y.extend((1..=pad).rev().map(|k| 2.0 * x[0] - x[k]));
    y.extend_from_slice(x);
    y.extend((1..=pad).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
    for _ in 0..2 {
        for s in &sections {
            s.run(&mut y);
        }
        y.reverse();
    }
    y[pad..pad + n].to_vec()
}

/// d/dt by the 5-point central difference (error T⁴ x⁽⁵⁾/30); the two
/// samples at each end by 3-point one-sided and central differences.
pub fn derivative(x: &[f64], dt: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|k| {
            if k >= 2 && k + 2 < n {
                (-x[k + 2] + 8.0 * x[k + 1] - 8.0 * x[k - 1] + x[k - 2]) / (12.0 * dt)
            } else if k >= 1 && k + 1 < n {
                (x[k + 1] - x[k - 1]) / (2.0 * dt)
            } else if k == 0 && n > 2 {
                (-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * dt)
            } else if n > 2 {
                (3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]) / (2.0 * dt)
            } else {
                0.0
            }
        })
        .collect()
}

/// How to estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateOptions {
    /// Low-pass cut-off (Hz); well above the trajectory's content.
    pub cutoff: f64,
    /// Fraction of each segment kept out for validation (at its end).
    pub validation: f64,
    /// Constrain every link to be physically consistent ([`crate::physical`]).
    pub physical: bool,
    /// Leave out a joint's rows where its filtered speed is below this
    /// (rad/s or m/s): about a velocity reversal a real friction is no
    /// step, and the Coulomb model is not what the drive sees (0: keep all).
    pub min_speed: f64,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        EstimateOptions {
            cutoff: 10.0,
            validation: 0.25,
            physical: false,
            min_speed: 0.0,
        }
    }
}

/// The physically consistent estimate beside the unconstrained one.
#[derive(Clone, Debug)]
pub struct Physical {
    /// Standard parameters, every link's pseudo-inertia positive definite.
    pub standard: Vec<f64>,
    /// The unconstrained weighted least-squares φ̂_b.
    pub unconstrained: Vec<f64>,
    /// Weighted residual norm on the estimation part: unconstrained, physical.
    pub residual: [f64; 2],
    /// Smallest over largest eigenvalue of each link's pseudo-inertia.
    pub margin: Vec<f64>,
    /// Newton steps of the barrier method.
    pub steps: usize,
}

/// The estimate.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// φ̂_b, in the order of [`BaseParameters::base`].
    pub values: Vec<f64>,
    /// Standard deviation of each.
    pub std: Vec<f64>,
    /// Residual standard deviation per joint on the estimation part (the
    /// torque noise the weights use).
    pub noise: Vec<f64>,
    /// RMS prediction error per joint on the validation part.
    pub validation_rms: Vec<f64>,
    /// The same of the arm file's own parameters (K φ of the file): what
    /// the estimate improves on; on a simulated arm whose model the file
    /// is, the torque noise no parameter values explain.
    pub file_rms: Vec<f64>,
    /// ‖τ − Ŷ φ̂‖ / ‖τ‖ on the validation part.
    pub validation_relative: f64,
    /// The same on the estimation part.
    pub estimation_relative: f64,
    /// Samples (after decimation) used to estimate and to validate.
    pub samples: [usize; 2],
    /// Condition number of the weighted base regressor (unit columns).
    pub condition: f64,
    /// Decimation factor.
    pub decimation: usize,
    /// With [`EstimateOptions::physical`]: `values` are K φ of its
    /// standard parameters, `std` those of the unconstrained estimate.
    pub physical: Option<Physical>,
}

/// Stacked rows of one part: base regressor and torque, with the joint of each row.
#[derive(Default)]
struct Rows {
    w: Vec<f64>,
    tau: Vec<f64>,
    joint: Vec<usize>,
}

/// The filtered, decimated rows of `log`: the first `1 − validation` of
/// each segment in part 0, the rest in part 1; and the decimation factor.
fn stack_log(
    arm: &SerialArm,
    base: &BaseParameters,
    log: &Log,
    options: &EstimateOptions,
    validation: f64,
) -> Result<([Rows; 2], usize), IdentifyError> {
    let (n, p, b) = (arm.joints(), arm.parameter_count(), base.len());
    let mut parts = [Rows::default(), Rows::default()];
    let mut decimation = 1;
    for seg in &log.segments {
        let len = seg.time.len();
        let dt = (seg.time[len - 1] - seg.time[0]) / (len - 1) as f64;
        if dt.is_nan() || dt <= 0.0 {
            return Err(IdentifyError::BadLog("times do not increase".into()));
        }
        let filt = |x: &[f64]| zero_phase_low_pass(x, dt, options.cutoff);
        let q: Vec<Vec<f64>> = seg.q.iter().map(|x| filt(x)).collect();
        let qd: Vec<Vec<f64>> = match &seg.qd {
            Some(v) => v.iter().map(|x| filt(x)).collect(),
            None => q.iter().map(|x| derivative(x, dt)).collect(),
        };
        let qdd: Vec<Vec<f64>> = qd.iter().map(|x| derivative(x, dt)).collect();
        // Base regressor at every sample, column series per (joint, base).
        let mut series = vec![vec![0.0; len]; n * b];
        let mut y = vec![0.0; n * p];
        for k in 0..len {
            let at = |v: &Vec<Vec<f64>>| v.iter().map(|x| x[k]).collect::<Vec<f64>>();
            arm.regressor(&at(&q), &at(&qd), &at(&qdd), &mut y);
            for i in 0..n {
                for (c, &col) in base.base.iter().enumerate() {
                    series[i * b + c][k] = y[i * p + col];
                }
            }
        }
        // Parallel filtering of the torque and of every column.
        let tau: Vec<Vec<f64>> = seg.torque.iter().map(|x| filt(x)).collect();
        for s in series.iter_mut() {
            *s = filt(s);
        }
        decimation = ((1.0 / (5.0 * options.cutoff * dt)) as usize).max(1);
        // The filter's slowest pole decays as e^(−0.38·2π f_c t): 16/f_c
        // covers it twice (signals, then the parallel filter) to < 1e-10.
        let trim = ((16.0 / (options.cutoff * dt)) as usize + 2).min(len / 4);
        let usable: Vec<usize> = (trim..len - trim).step_by(decimation).collect();
        let split = ((1.0 - validation) * usable.len() as f64).round() as usize;
        for (m, &k) in usable.iter().enumerate() {
            let part = &mut parts[usize::from(m >= split)];
            for i in (0..n).filter(|&i| qd[i][k].abs() >= options.min_speed) {
                part.w.extend((0..b).map(|c| series[i * b + c][k]));
                part.tau.push(tau[i][k]);
                part.joint.push(i);
            }
        }
    }
    Ok((parts, decimation))
}

/// ‖τ − Ŷ φ̂‖ / ‖τ‖ and the RMS error per joint of `values` on `part`.
fn prediction(part: &Rows, values: &DVector<f64>, n: usize) -> (f64, Vec<f64>) {
    let b = values.len();
    if part.tau.is_empty() {
        return (f64::NAN, vec![f64::NAN; n]);
    }
    let w = DMatrix::from_row_slice(part.tau.len(), b, &part.w);
    let t = DVector::from_column_slice(&part.tau);
    let r = &t - &w * values;
    let rms = (0..n)
        .map(|j| {
            let (s, c) = part
                .joint
                .iter()
                .zip(r.iter())
                .filter(|(i, _)| **i == j)
                .fold((0.0, 0usize), |(s, c), (_, e)| (s + e * e, c + 1));
            (s / c.max(1) as f64).sqrt()
        })
        .collect();
    (r.norm() / t.norm().max(f64::MIN_POSITIVE), rms)
}

/// Prediction error of the base parameters `values` on a separate log
/// (all of it, filtered and decimated as [`estimate`] does): the relative
/// error ‖τ − Ŷ φ̂‖ / ‖τ‖ and the RMS error per joint.
pub fn validate(
    arm: &SerialArm,
    base: &BaseParameters,
    log: &Log,
    values: &[f64],
    options: &EstimateOptions,
) -> Result<(f64, Vec<f64>), IdentifyError> {
    let (parts, _) = stack_log(arm, base, log, options, 0.0)?;
    if parts[0].tau.is_empty() || values.len() != base.len() {
        return Err(IdentifyError::BadLog("no usable samples to validate on".into()));
    }
    Ok(prediction(
        &parts[0],
        &DVector::from_column_slice(values),
        arm.joints(),
    ))
}

/// Estimates the base parameters of `arm` (classes `base`) from `log`.
pub fn estimate(
    arm: &SerialArm,
    base: &BaseParameters,
    log: &Log,
    options: &EstimateOptions,
) -> Result<Estimate, IdentifyError> {
    let (n, b) = (arm.joints(), base.len());
    let (parts, decimation) = stack_log(arm, base, log, options, options.validation)?;
    let rows = parts[0].tau.len();
    if rows < 2 * b {
        return Err(IdentifyError::BadLog(format!(
            "{} usable samples for {b} base parameters: log too short for the cut-off {} Hz",
            rows / n.max(1),
            options.cutoff
        )));
    }
    let w = DMatrix::from_row_slice(rows, b, &parts[0].w);
    let tau = DVector::from_column_slice(&parts[0].tau);
    let solve = |w: &DMatrix<f64>, t: &DVector<f64>| -> DVector<f64> {
        // Unit columns for the SVD's tolerance, then back.
        let norms: Vec<f64> = (0..b)
            .map(|c| w.column(c).norm().max(f64::MIN_POSITIVE))
            .collect();
        let scaled = DMatrix::from_fn(w.nrows(), b, |r, c| w[(r, c)] / norms[c]);
        let x = scaled
            .svd(true, true)
            .solve(t, 1e-10)
            .unwrap_or_else(|_| DVector::zeros(b));
        DVector::from_fn(b, |c, _| x[c] / norms[c])
    };
    // Ordinary, then weighted by each joint's residual noise.
    let ols = solve(&w, &tau);
    let residual = &tau - &w * &ols;
    let dof = |rows_j: usize| (rows_j as f64 - b as f64 / n as f64).max(1.0);
    let noise: Vec<f64> = (0..n)
        .map(|j| {
            let (sum, count) = parts[0]
                .joint
                .iter()
                .zip(residual.iter())
                .filter(|(i, _)| **i == j)
                .fold((0.0, 0), |(s, c), (_, r)| (s + r * r, c + 1));
            (sum / dof(count)).sqrt()
        })
        .collect();
    let floor = noise.iter().copied().fold(0.0, f64::max) * 1e-9 + f64::MIN_POSITIVE;
    let weight: Vec<f64> = parts[0]
        .joint
        .iter()
        .map(|j| 1.0 / noise[*j].max(floor))
        .collect();
    let ww = DMatrix::from_fn(rows, b, |r, c| w[(r, c)] * weight[r]);
    let tw = DVector::from_fn(rows, |r, _| tau[r] * weight[r]);
    let mut values = solve(&ww, &tw);
    let rw = &tw - &ww * &values;
    let s2 = rw.norm_squared() / (rows as f64 - b as f64).max(1.0);
    let std = match (ww.transpose() * &ww).try_inverse() {
        Some(inv) => (0..b).map(|i| (s2 * inv[(i, i)]).max(0.0).sqrt()).collect(),
        None => vec![f64::INFINITY; b],
    };
    let condition = crate::excitation::condition_number(&ww, true);
    let physical = options.physical.then(|| {
        // The data see φ_b = K φ: A = W_b K over the standard parameters.
        let a = &ww * &base.regrouping;
        let ph = crate::physical::physical_estimate(&a, &tw, &arm.standard, n);
        let unconstrained: Vec<f64> = values.iter().copied().collect();
        values = &base.regrouping * DVector::from_column_slice(&ph.standard);
        let residual = [rw.norm(), (&tw - &ww * &values).norm()];
        Physical {
            standard: ph.standard,
            unconstrained,
            residual,
            margin: ph.margin,
            steps: ph.steps,
        }
    });
    let relative = |part: &Rows| prediction(part, &values, n);
    let (estimation_relative, _) = relative(&parts[0]);
    let (validation_relative, validation_rms) = relative(&parts[1]);
    let file = DVector::from_column_slice(&base.regroup(&arm.standard));
    let (_, file_rms) = prediction(&parts[1], &file, n);
    Ok(Estimate {
        values: values.iter().copied().collect(),
        std,
        noise,
        validation_rms,
        file_rms,
        validation_relative,
        estimation_relative,
        samples: [rows / n, parts[1].tau.len() / n],
        condition,
        decimation,
        physical,
    })
}
