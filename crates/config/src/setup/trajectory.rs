//! Trajectories by name (`t1`, `scurve:1.2,0.4,-0.3@2s`, `semi-ellipse`),
//! parsed once for every front end, and sampled at the control period.

use rtarm_core::control::Reference;
use rtarm_core::linalg::JointVector;
use rtarm_core::trajectory::{
    CartesianTrajectory, Quintic, SCurve, SemiEllipseCycle, Trajectory, khosla_t1, khosla_t2,
};

use super::SetupError;

/// The valid trajectory names, for messages.
pub const TRAJECTORIES: &str = "t1, t2, scurve, quintic, semi-ellipse, file:PATH.csv";

/// A parsed trajectory (joint moves relative to the home).
#[derive(Clone, Debug, PartialEq)]
pub enum TrajectorySpec {
    /// Khosla's T1 (seed 003): joint 2 out by `amplitude` and back in `duration`.
    T1 {
        /// rad.
        amplitude: f64,
        /// s.
        duration: f64,
    },
    /// Khosla's T2 (seed 003): joints 1 and 2 in opposite directions and back.
    T2 {
        /// rad.
        amplitude: f64,
        /// s.
        duration: f64,
    },
    /// Jerk-limited S-curve by `delta` ([`SCurve::in_duration`]).
    SCurve {
        /// Per joint.
        delta: Vec<f64>,
        /// s.
        duration: f64,
    },
    /// Rest-to-rest quintic by `delta`.
    Quintic {
        /// Per joint.
        delta: Vec<f64>,
        /// s.
        duration: f64,
    },
    /// Seed 001's Delta path (task space).
    SemiEllipse,
    /// Samples read from a CSV file (`file:PATH`, e.g. from `rtarm
    /// excite`): header `t,q1..qn,qd1..qdn,qdd1..qddn`, absolute joint
    /// positions (not relative to the home), interpolated linearly to the
    /// control period.
    File {
        /// The path as given.
        path: String,
        /// Sample times (s), increasing from 0.
        time: Vec<f64>,
        /// Per sample: q, q̇, q̈ (3n values).
        rows: Vec<Vec<f64>>,
    },
}

/// Reads a `file:` trajectory of `joints` joints.
fn read_trajectory_file(path: &str, joints: usize) -> Result<TrajectorySpec, SetupError> {
    let bad = |problem: String| SetupError::TrajectoryFile {
        path: path.to_string(),
        problem,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
    let mut expected = vec!["t".to_string()];
    for prefix in ["q", "qd", "qdd"] {
        expected.extend((1..=joints).map(|j| format!("{prefix}{j}")));
    }
    if header != expected {
        return Err(bad(format!(
            "header must be {} for this {joints}-joint arm",
            expected.join(",")
        )));
    }
    let (mut time, mut rows) = (Vec::new(), Vec::new());
    for (n, line) in lines.enumerate() {
        let values =
            parse_numbers("trajectory file", line).map_err(|e| bad(format!("row {}: {e}", n + 1)))?;
        if values.len() != 1 + 3 * joints {
            return Err(bad(format!(
                "row {}: {} values, expected {}",
                n + 1,
                values.len(),
                1 + 3 * joints
            )));
        }
        let t = values[0];
        if time.last().is_some_and(|last| t <= *last) || (time.is_empty() && t != 0.0) {
            return Err(bad(format!("row {}: times must start at 0 and increase", n + 1)));
        }
        time.push(t);
        rows.push(values[1..].to_vec());
    }
    if time.len() < 2 {
        return Err(bad("needs at least two samples".to_string()));
    }
    Ok(TrajectorySpec::File {
        path: path.to_string(),
        time,
        rows,
    })
}

/// Seconds from "1ms", "2 ms", "0.5s", "0.002", "10us"; `what` names the
/// value in the error.
pub fn parse_seconds(what: &'static str, text: &str) -> Result<f64, SetupError> {
    let t = text.trim();
    let (number, scale) = if let Some(n) = t.strip_suffix("ms") {
        (n, 1e-3)
    } else if let Some(n) = t.strip_suffix("us") {
        (n, 1e-6)
    } else if let Some(n) = t.strip_suffix('s') {
        (n, 1.0)
    } else {
        (t, 1.0)
    };
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v * scale),
        _ => Err(SetupError::BadDuration {
            what,
            text: text.to_string(),
        }),
    }
}

/// A comma-separated list of `expected` finite numbers given as `what`.
pub fn parse_list(
    what: &'static str,
    text: &str,
    expected: usize,
    arm: &str,
) -> Result<Vec<f64>, SetupError> {
    let values = parse_numbers(what, text)?;
    if values.len() != expected {
        return Err(SetupError::JointCount {
            what,
            given: values.len(),
            expected,
            arm: arm.to_string(),
        });
    }
    Ok(values)
}

/// A comma-separated list of finite numbers, any length.
pub fn parse_numbers(what: &'static str, text: &str) -> Result<Vec<f64>, SetupError> {
    text.split(',')
        .enumerate()
        .map(|(i, s)| {
            let s = s.trim();
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| SetupError::BadNumber {
                    what,
                    entry: i + 1,
                    text: s.to_string(),
                })
        })
        .collect()
}

impl TrajectorySpec {
    /// Parses `t1[:AMP[@DUR]]`, `t2[:AMP[@DUR]]`, `scurve:D1,..,Dn[@DUR]`,
    /// `quintic:D1,..,Dn[@DUR]`, `semi-ellipse` or `file:PATH` (read
    /// now) for an arm of `joints`
    /// joints named `arm`.
    pub fn parse(text: &str, joints: usize, arm: &str) -> Result<Self, SetupError> {
        if let Some(path) = text.trim().strip_prefix("file:") {
            return read_trajectory_file(path, joints);
        }
        let (name, rest) = text.split_once(':').unwrap_or((text, ""));
        let (body, duration) = match rest.split_once('@') {
            Some((b, d)) => (b, Some(parse_seconds("trajectory duration", d)?)),
            None => (rest, None),
        };
        let amplitude = || -> Result<f64, SetupError> {
            if body.is_empty() {
                return Ok(1.0);
            }
            body.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| SetupError::BadAmplitude {
                    name: name.to_string(),
                    text: body.to_string(),
                })
        };
        let delta = || -> Result<Vec<f64>, SetupError> {
            if body.is_empty() {
                return Err(SetupError::MissingMove {
                    name: name.to_string(),
                    joints,
                });
            }
            parse_list("trajectory", body, joints, arm)
        };
        Ok(match name.trim() {
            "t1" => TrajectorySpec::T1 {
                amplitude: amplitude()?,
                duration: duration.unwrap_or(3.75),
            },
            "t2" => TrajectorySpec::T2 {
                amplitude: amplitude()?,
                duration: duration.unwrap_or(3.75),
            },
            "scurve" => TrajectorySpec::SCurve {
                delta: delta()?,
                duration: duration.unwrap_or(2.0),
            },
            "quintic" => TrajectorySpec::Quintic {
                delta: delta()?,
                duration: duration.unwrap_or(2.0),
            },
            "semi-ellipse" => TrajectorySpec::SemiEllipse,
            other => return Err(SetupError::UnknownTrajectory(other.to_string())),
        })
    }
}

/// A trajectory sampled every control period: the reference of cycle k is
/// sample k (the same every repetition); past the end it holds the last
/// position at rest.
#[derive(Clone, Debug, PartialEq)]
pub struct SampledTrajectory<const N: usize> {
    period: f64,
    samples: Vec<Reference<N>>,
}

impl<const N: usize> SampledTrajectory<N> {
    /// Samples `trajectory` every `period` s from 0 to its duration.
    pub fn new<T: Trajectory<N>>(trajectory: &T, period: f64) -> Self {
        let n = (trajectory.duration() / period).round() as usize + 1;
        SampledTrajectory {
            period,
            samples: (0..n).map(|k| trajectory.sample(k as f64 * period)).collect(),
        }
    }

    /// The samples.
    pub fn samples(&self) -> &[Reference<N>] {
        &self.samples
    }
}

impl<const N: usize> Trajectory<N> for SampledTrajectory<N> {
    fn sample(&self, t: f64) -> Reference<N> {
        let last = self.samples.len().saturating_sub(1);
        let k = if t <= 0.0 {
            0
        } else {
            ((t / self.period).round() as usize).min(last)
        };
        let Some(mut r) = self.samples.get(k).copied() else {
            return Reference::hold(JointVector::zeros());
        };
        if t > last as f64 * self.period + 0.5 * self.period {
            r.qd = JointVector::zeros();
            r.qdd = JointVector::zeros();
        }
        r
    }

    fn duration(&self) -> f64 {
        self.samples.len().saturating_sub(1) as f64 * self.period
    }
}

/// The joint-space trajectory of `spec` from `home`, sampled every `period`.
/// The semi-ellipse needs the Delta's inverse kinematics (`delta`).
pub(super) fn sample<const N: usize>(
    spec: &TrajectorySpec,
    home: &JointVector<N>,
    period: f64,
    delta: Option<&SampledTrajectory<3>>,
    arm: &str,
) -> Result<SampledTrajectory<N>, SetupError> {
    let bad = SetupError::Trajectory;
    let moved = |d: &[f64]| home + JointVector::<N>::from_fn(|i, _| d.get(i).copied().unwrap_or(0.0));
    Ok(match spec {
        TrajectorySpec::T1 { amplitude, duration } => {
            SampledTrajectory::new(&khosla_t1(*home, *amplitude, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::T2 { amplitude, duration } => {
            SampledTrajectory::new(&khosla_t2(*home, *amplitude, *duration).map_err(bad)?, period)
        }
        TrajectorySpec::SCurve { delta, duration } => {
            SampledTrajectory::new(&SCurve::in_duration(*home, moved(delta), *duration), period)
        }
        TrajectorySpec::Quintic { delta, duration } => SampledTrajectory::new(
            &Quintic::new(*home, moved(delta), *duration).map_err(bad)?,
            period,
        ),
        TrajectorySpec::File { time, rows, .. } => {
            let end = time.last().copied().unwrap_or(0.0);
            let n = (end / period).round() as usize + 1;
            let mut k = 0;
            let samples = (0..n)
                .map(|i| {
                    let t = (i as f64 * period).min(end);
                    while k + 2 < time.len() && time[k + 1] < t {
                        k += 1;
                    }
                    let (t0, t1) = (time[k], time[k + 1]);
                    let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
                    let at = |c: usize| (1.0 - w) * rows[k][c] + w * rows[k + 1][c];
                    Reference {
                        q: JointVector::from_fn(|j, _| at(j)),
                        qd: JointVector::from_fn(|j, _| at(N + j)),
                        qdd: JointVector::from_fn(|j, _| at(2 * N + j)),
                    }
                })
                .collect();
            SampledTrajectory { period, samples }
        }
        TrajectorySpec::SemiEllipse => {
            let Some(path) = delta else {
                return Err(SetupError::SemiEllipseOnSerial { arm: arm.to_string() });
            };
            let samples = path
                .samples()
                .iter()
                .map(|r| Reference {
                    q: JointVector::from_fn(|i, _| r.q.get(i).copied().unwrap_or(0.0)),
                    qd: JointVector::from_fn(|i, _| r.qd.get(i).copied().unwrap_or(0.0)),
                    qdd: JointVector::from_fn(|i, _| r.qdd.get(i).copied().unwrap_or(0.0)),
                })
                .collect();
            SampledTrajectory { period, samples }
        }
    })
}

/// Seed 001's semi-ellipse through the Delta's inverse kinematics.
pub(super) fn semi_ellipse(
    model: &rtarm_core::delta::DeltaModel,
    period: f64,
) -> Result<SampledTrajectory<3>, SetupError> {
    let path = CartesianTrajectory::new(*model, SemiEllipseCycle::seed_001(), 1e-2)
        .map_err(SetupError::Trajectory)?;
    Ok(SampledTrajectory::new(&path, period))
}
