//! Streaming tracking-error metrics: RMSE per joint (seed 000 eq. 5.1),
//! system RMSE (eq. 5.2, the sum of the joints' RMSEs) and maximum absolute
//! error. Nothing is stored per sample; each update is O(N).

use crate::linalg::JointVector;

/// Running sums of the tracking error e = q_d − q.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingMetrics<const N: usize> {
    sum_squares: JointVector<N>,
    max_abs: JointVector<N>,
    samples: usize,
}

impl<const N: usize> Default for TrackingMetrics<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> TrackingMetrics<N> {
    /// No samples yet.
    pub fn new() -> Self {
        TrackingMetrics {
            sum_squares: JointVector::zeros(),
            max_abs: JointVector::zeros(),
            samples: 0,
        }
    }

    /// Adds one sample of the error vector.
    ///
    /// # Real-time
    /// O(N), no allocation, no panics. A NaN error makes the RMSE NaN (it is
    /// not hidden) and the maximum infinite.
    pub fn update(&mut self, error: &JointVector<N>) {
        for i in 0..N {
            let e = error[i];
            self.sum_squares[i] += e * e;
            let a = if e.is_nan() { f64::INFINITY } else { libm::fabs(e) };
            if a > self.max_abs[i] {
                self.max_abs[i] = a;
            }
        }
        self.samples += 1;
    }

    /// Adds the error q_d − q.
    pub fn update_with(&mut self, desired: &JointVector<N>, actual: &JointVector<N>) {
        self.update(&(desired - actual));
    }

    /// Number of samples so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// RMSE of each joint (seed 000 eq. 5.1); zero before any sample.
    pub fn rmse(&self) -> JointVector<N> {
        if self.samples == 0 {
            return JointVector::zeros();
        }
        let n = self.samples as f64;
        // seed 000 eq. 5.1: RMSE = sqrt(1/N Σ (q_D(k) − q(k))²)
        self.sum_squares.map(|s| libm::sqrt(s / n))
    }

    /// System RMSE (seed 000 eq. 5.2): the sum over joints of eq. 5.1.
    pub fn system_rmse(&self) -> f64 {
        // seed 000 eq. 5.2: Σᵢ sqrt(1/N Σₖ (q_Di(k) − qᵢ(k))²)
        self.rmse().sum()
    }

    /// Largest |e| of each joint.
    pub fn max_error(&self) -> JointVector<N> {
        self.max_abs
    }

    /// Starts over.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

#[cfg(test)]
mod test {
    use super::*;

    #[test]
    fn rmse_and_max_match_a_direct_computation() {
        let errors = [[0.1, -0.2], [0.3, 0.0], [-0.5, 0.4], [0.0, 0.1]];
        let mut m = TrackingMetrics::<2>::new();
        for e in errors.iter() {
            m.update(&JointVector::<2>::new(e[0], e[1]));
        }
        let direct = |j: usize| libm::sqrt(errors.iter().map(|e| e[j] * e[j]).sum::<f64>() / 4.0);
        assert!((m.rmse()[0] - direct(0)).abs() < 1e-15);
        assert!((m.rmse()[1] - direct(1)).abs() < 1e-15);
        assert!((m.system_rmse() - direct(0) - direct(1)).abs() < 1e-15);
        assert_eq!(m.max_error(), JointVector::<2>::new(0.5, 0.4));
        assert_eq!(m.samples(), 4);
    }

    #[test]
    fn nan_is_reported() {
        let mut m = TrackingMetrics::<1>::new();
        m.update(&JointVector::<1>::new(f64::NAN));
        assert!(m.rmse()[0].is_nan());
        assert!(m.max_error()[0].is_infinite());
    }
}
