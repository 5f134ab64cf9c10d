//! Windowed least squares of a sensor's error on its input, e = c0 + c1·m + c2·m², with a
//! ridge prior on c1 and c2: over a short window the input of a thrusting vehicle barely
//! changes, so c0 and c1·m are nearly the same regressor; the prior lets the data choose
//! c1 and c2 only where the input really varied (staging, throttle), and otherwise keeps
//! the correction a bias — which removes the error just as well at that input.

use nalgebra::{Matrix3, Vector3};
use std::collections::VecDeque;

/// Prior σ of the scale-factor and second-order corrections (the ridge).
pub const PRIOR_C1: f64 = 1e-4;
pub const PRIOR_C2_PER_MPS2: f64 = 2e-6;

#[derive(Debug, Clone)]
pub struct WindowFit {
    samples: VecDeque<(f64, f64)>,
    capacity: usize,
    sxx: Matrix3<f64>,
    sxy: Vector3<f64>,
}

fn regressor(m: f64) -> Vector3<f64> {
    Vector3::new(1.0, m, m * m)
}

impl WindowFit {
    pub fn new(capacity: usize) -> WindowFit {
        WindowFit { samples: VecDeque::with_capacity(capacity), capacity, sxx: Matrix3::zeros(), sxy: Vector3::zeros() }
    }

    pub fn clear(&mut self) {
        self.samples.clear();
        self.sxx = Matrix3::zeros();
        self.sxy = Vector3::zeros();
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Adds an error sample `e` at input `m`, dropping the oldest past the window.
    pub fn push(&mut self, m: f64, e: f64) {
        if self.samples.len() == self.capacity {
            let (m0, e0) = self.samples.pop_front().expect("full");
            let x = regressor(m0);
            self.sxx -= x * x.transpose();
            self.sxy -= x * e0;
        }
        let x = regressor(m);
        self.sxx += x * x.transpose();
        self.sxy += x * e;
        self.samples.push_back((m, e));
    }

    /// [c0, c1, c2] given the σ of one error sample.
    pub fn solve(&self, sigma_e: f64) -> Option<Vector3<f64>> {
        let ridge = Matrix3::from_diagonal(&Vector3::new(0.0, (sigma_e / PRIOR_C1).powi(2), (sigma_e / PRIOR_C2_PER_MPS2).powi(2)));
        (self.sxx + ridge).try_inverse().map(|inv| inv * self.sxy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bias_is_fitted_as_a_bias() {
        let mut f = WindowFit::new(4000);
        for k in 0..4000 {
            let m = 14.0 + k as f64 * 2.5e-4;
            f.push(m, 0.098);
        }
        let c = f.solve(5.6e-3).unwrap();
        assert!((c[0] - 0.098).abs() < 1e-4 && c[1].abs() < 1e-5, "{c}");
    }

    #[test]
    fn a_scale_error_shows_where_the_input_varies() {
        let mut f = WindowFit::new(4000);
        // Three input levels (as three burn phases give): the data determine all three terms.
        for k in 0..4000 {
            let m = [8.0, 14.0, 20.0][k * 3 / 4000];
            f.push(m, 1e-3 * m);
        }
        // Precise data (σ 10 µg): the ridge gives way to what the data say.
        let c = f.solve(1e-4).unwrap();
        assert!((c[1] - 1e-3).abs() < 2e-5 && c[0].abs() < 3e-4, "{c}");
    }

    #[test]
    fn the_window_forgets_what_slid_out() {
        let mut f = WindowFit::new(100);
        for _ in 0..100 {
            f.push(10.0, 1.0);
        }
        for _ in 0..100 {
            f.push(10.0, 2.0);
        }
        assert!((f.solve(1e-3).unwrap()[0] + f.solve(1e-3).unwrap()[1] * 10.0 - 2.0).abs() < 1e-9);
    }
}
