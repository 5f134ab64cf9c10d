//! Windowed least squares of a sensor's error on its input, e = c0 + c1·m + c2·m², with a
//! ridge prior on c1 and c2: over a short window the input of a thrusting vehicle barely
//! changes, so c0 and c1·m are nearly the same regressor; the prior lets the data choose
//! c1 and c2 only where the input really varied (staging, throttle), and otherwise keeps
//! the correction a bias — which removes the error just as well at that input.
//!
//! A scale-factor error does show over a longer memory: the thrust acceleration of a burn
//! rises slowly but steadily, and every staging steps it. [`MemoryFit`] keeps exponentially
//! forgotten sums over that memory; once its c1 (and c2) stand clear of their own noise
//! they become the centre of the short window's prior, so c0 stays quick while the scale
//! correction follows the input instead of lagging it as a bias.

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

    /// [c0, c1, c2] given the σ of one error sample, with c1 and c2 drawn toward zero.
    pub fn solve(&self, sigma_e: f64) -> Option<Vector3<f64>> {
        self.solve_about(sigma_e, [0.0, 0.0])
    }

    /// [c0, c1, c2] with the ridge centred on `prior` = [c1, c2] instead of zero.
    pub fn solve_about(&self, sigma_e: f64, prior: [f64; 2]) -> Option<Vector3<f64>> {
        let ridge = ridge(sigma_e);
        let centre = Vector3::new(0.0, prior[0], prior[1]);
        (self.sxx + ridge).try_inverse().map(|inv| inv * (self.sxy + ridge * centre))
    }
}

fn ridge(sigma_e: f64) -> Matrix3<f64> {
    Matrix3::from_diagonal(&Vector3::new(0.0, (sigma_e / PRIOR_C1).powi(2), (sigma_e / PRIOR_C2_PER_MPS2).powi(2)))
}

/// How many of its own standard deviations a long-memory coefficient must stand from zero
/// before it is believed (a sensor's error estimate is not white — the LMS output and the
/// bias instability are correlated — so well above the 3σ a white series would need).
pub const SIGNIFICANCE_SIGMAS: f64 = 8.0;

/// Least squares of e = c0 + c1·m + c2·m² with exponential forgetting (recursive least
/// squares in its sum form): no samples are kept, old ones fade with the memory.
#[derive(Debug, Clone)]
pub struct MemoryFit {
    forget: f64,
    sxx: Matrix3<f64>,
    sxy: Vector3<f64>,
}

impl MemoryFit {
    /// Memory of `memory_samples` samples (the time constant of the forgetting).
    pub fn new(memory_samples: f64) -> MemoryFit {
        MemoryFit { forget: 1.0 - 1.0 / memory_samples.max(1.0), sxx: Matrix3::zeros(), sxy: Vector3::zeros() }
    }

    pub fn clear(&mut self) {
        self.sxx = Matrix3::zeros();
        self.sxy = Vector3::zeros();
    }

    pub fn push(&mut self, m: f64, e: f64) {
        let x = regressor(m);
        self.sxx = self.sxx * self.forget + x * x.transpose();
        self.sxy = self.sxy * self.forget + x * e;
    }

    /// [c1, c2] where the data determine them: each is kept only if it stands
    /// [`SIGNIFICANCE_SIGMAS`] clear of zero, otherwise it is zero. The ridge on c1 is a
    /// faint one (σ 10 %, far beyond any isolation limit): c1 is the data's own, yet an
    /// input that never varied leaves it undetermined rather than singular.
    pub fn scale_terms(&self, sigma_e: f64) -> [f64; 2] {
        let mut r = ridge(sigma_e);
        r[(1, 1)] = (sigma_e / 0.1).powi(2);
        let Some(inv) = (self.sxx + r).try_inverse() else { return [0.0, 0.0] };
        let theta = inv * self.sxy;
        let believed = |k: usize| {
            let sd = sigma_e * inv[(k, k)].max(0.0).sqrt();
            if theta[k].is_finite() && theta[k].abs() > SIGNIFICANCE_SIGMAS * sd { theta[k] } else { 0.0 }
        };
        let c1 = believed(1);
        // c2 only with a c1 beside it: alone it would be a scale error in disguise.
        let c2 = if c1 != 0.0 { believed(2) } else { 0.0 };
        [c1, c2]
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

    /// A steady rise of the input (one burn: 14 → 20 m/s² over 100 s) is too slow for one
    /// window, but the long memory learns a 10 000 ppm scale error from it, and a pure bias
    /// leaves no scale term at all.
    #[test]
    fn the_long_memory_learns_a_scale_error_from_a_slow_rise() {
        let noise = |k: usize| 5.6e-3 * (((k * 7919) % 1000) as f64 / 1000.0 - 0.5) * 3.46;
        let (mut scale, mut bias) = (MemoryFit::new(48_000.0), MemoryFit::new(48_000.0));
        let mut window = WindowFit::new(4000);
        for k in 0..40_000 {
            let m = 14.0 + 6.0 * k as f64 / 40_000.0;
            scale.push(m, 1e-2 * m + noise(k));
            window.push(m, 1e-2 * m + noise(k));
            bias.push(m, 0.098 + noise(k));
        }
        let [c1, _] = scale.scale_terms(5.6e-3);
        assert!((c1 - 1e-2).abs() < 5e-4, "{c1}");
        assert_eq!(bias.scale_terms(5.6e-3), [0.0, 0.0]);
        // The window alone would call most of it a bias; centred on the long c1 it does not.
        let short = window.solve(5.6e-3).unwrap();
        let centred = window.solve_about(5.6e-3, [c1, 0.0]).unwrap();
        assert!(short[1] < 0.5e-2, "{short}");
        assert!((centred[1] - 1e-2).abs() < 5e-4 && centred[0].abs() < 1e-2, "{centred}");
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

    /// The regressor of e = c0 + c1·m + c2·m² is [1, m, m²].
    #[test]
    fn the_regressor_is_one_the_input_and_its_square() {
        assert_eq!(regressor(3.0), Vector3::new(1.0, 3.0, 9.0));
        assert_eq!(regressor(-0.5), Vector3::new(1.0, -0.5, 0.25));
    }

    /// A cleared fit (window or memory) is a new one: what it held before is gone from its
    /// sums, not only from its samples.
    #[test]
    fn a_cleared_fit_is_a_new_one() {
        let (mut w, mut fresh_w) = (WindowFit::new(50), WindowFit::new(50));
        let (mut mem, mut fresh_mem) = (MemoryFit::new(1e4), MemoryFit::new(1e4));
        assert!(w.is_empty());
        for k in 0..40 {
            let m = 5.0 + k as f64;
            w.push(m, 0.5 + 0.01 * m);
            mem.push(m, 0.5 + 0.01 * m);
        }
        assert!(!w.is_empty());
        w.clear();
        mem.clear();
        assert!(w.is_empty());
        for k in 0..30 {
            let m = 8.0 + 0.5 * k as f64;
            for (fit, fresh) in [(&mut w, &mut fresh_w)] {
                fit.push(m, 0.002 * m);
                fresh.push(m, 0.002 * m);
            }
            mem.push(m, 0.002 * m);
            fresh_mem.push(m, 0.002 * m);
        }
        assert_eq!(w.solve(1e-4), fresh_w.solve(1e-4));
        assert_eq!(mem.scale_terms(1e-5), fresh_mem.scale_terms(1e-5));
    }

    /// With a scale error beside it, a second-order error is believed too (noise-free data
    /// over inputs 5–45 m/s²: 500 ppm and 2e-5 /(m/s²), both far past 8σ). (Without a c1 it
    /// is not: `the_long_memory_learns_a_scale_error_from_a_slow_rise`, the pure bias.)
    #[test]
    fn a_second_order_term_is_believed_only_beside_a_scale_term() {
        let mut both = MemoryFit::new(1e5);
        for k in 0..20_000 {
            let m = 5.0 + 40.0 * k as f64 / 20_000.0;
            both.push(m, 5e-4 * m + 2e-5 * m * m);
        }
        let [c1, c2] = both.scale_terms(1e-5);
        assert!((c1 - 5e-4).abs() < 1e-6 && (c2 - 2e-5).abs() < 1e-7, "{c1} {c2}");
    }
}
