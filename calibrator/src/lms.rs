//! Normalized LMS adaptive line enhancer: predicts a sensor's error from its own recent
//! past, which keeps what persists (the deterministic error) and drops what does not
//! (white noise) — the paper's M_filt = LMS(M, n_model), eq. (7).
//!
//! The output is normalized by the sum of the weights: the plain Wiener predictor of a
//! level in noise shrinks it (for a level b, noise σ and L taps its weights sum to
//! L·b²/(σ² + L·b²) < 1 — 11 % low for 400 µg in the 566 µg noise of a sensor against the
//! others), and a coefficient fitted on it would be as low.

#[derive(Debug, Clone)]
pub struct Nlms {
    weights: Vec<f64>,
    history: Vec<f64>,
    next: usize,
    filled: usize,
    step: f64,
}

impl Nlms {
    /// `taps` past samples, step size `step` in (0, 2). Starts as a moving average, so its
    /// first outputs are already unbiased.
    pub fn new(taps: usize, step: f64) -> Nlms {
        let taps = taps.max(1);
        Nlms { weights: vec![1.0 / taps as f64; taps], history: vec![0.0; taps], next: 0, filled: 0, step }
    }

    pub fn reset(&mut self) {
        let taps = self.weights.len();
        *self = Nlms::new(taps, self.step);
    }

    /// Filters one sample: returns the prediction of `x` from the samples before it (or
    /// `x` itself until the history is full), then adapts.
    pub fn step(&mut self, x: f64) -> f64 {
        let taps = self.weights.len();
        let out = if self.filled < taps {
            x
        } else {
            let raw: f64 = (0..taps).map(|k| self.weights[k] * self.history[(self.next + taps - 1 - k) % taps]).sum();
            let gain: f64 = self.weights.iter().sum();
            let y = if gain > 0.5 { raw / gain } else { self.history.iter().sum::<f64>() / taps as f64 };
            let power: f64 = self.history.iter().map(|h| h * h).sum();
            let err = x - raw;
            let g = self.step * err / (power + 1e-30);
            for k in 0..taps {
                self.weights[k] += g * self.history[(self.next + taps - 1 - k) % taps];
            }
            y
        };
        self.history[self.next] = x;
        self.next = (self.next + 1) % taps;
        self.filled = (self.filled + 1).min(taps);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_level_in_noise_comes_out_unbiased() {
        let mut f = Nlms::new(16, 0.05);
        let mut s: u64 = 99;
        let mut sum = 0.0;
        let n = 200_000;
        for _ in 0..n {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let noise = ((s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * 1.7;
            sum += f.step(0.7 + noise);
        }
        assert!((sum / n as f64 - 0.7).abs() < 0.01, "mean {}", sum / n as f64);
    }

    #[test]
    fn a_constant_in_noise_comes_out_with_far_less_noise() {
        let mut f = Nlms::new(16, 0.05);
        // Deterministic pseudo-noise, σ ≈ 0.58.
        let mut s: u64 = 12345;
        let mut noise = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut sum2_in, mut sum2_out) = (0.0, 0.0);
        for k in 0..20_000 {
            let x = 3.0 + noise();
            let y = f.step(x);
            if k > 1000 {
                sum2_in += (x - 3.0).powi(2);
                sum2_out += (y - 3.0).powi(2);
            }
        }
        assert!(sum2_out < sum2_in / 5.0, "in {sum2_in} out {sum2_out}");
    }

    /// Two taps, step 0.5, by hand: the first two samples come out as they are; the third
    /// is predicted from [2, 1] with the starting weights ½, ½ — 1.5 — its error 1.5 against
    /// the history's power 5 moves the weights by 0.15·[2, 1] to [0.8, 0.65]; the fourth is
    /// (0.8·3 + 0.65·2) / (0.8 + 0.65) = 3.7 / 1.45.
    #[test]
    fn the_prediction_and_the_adaptation_are_the_normalized_lms_step() {
        let mut f = Nlms::new(2, 0.5);
        let out: Vec<f64> = [1.0, 2.0, 3.0].iter().map(|x| f.step(*x)).collect();
        assert_eq!(out, [1.0, 2.0, 1.5]);
        assert!((f.weights[0] - 0.8).abs() < 1e-12 && (f.weights[1] - 0.65).abs() < 1e-12, "{:?}", f.weights);
        assert!((f.step(4.0) - 3.7 / 1.45).abs() < 1e-12);
    }

    /// Weights that sum to ½ or less cannot be normalized by: the output is then the mean of
    /// the history.
    #[test]
    fn weights_summing_to_half_or_less_give_the_mean_of_the_history() {
        let mut f = Nlms::new(2, 0.5);
        f.filled = 2;
        // [0.4, 0.1] sums to ½ exactly: normalized by, it would give (0.4·4 + 0.1·2)/½ = 3.6.
        for w in [[0.1, 0.1], [0.4, 0.1]] {
            f.weights = w.to_vec();
            (f.history, f.next) = (vec![2.0, 4.0], 0);
            assert_eq!(f.step(100.0), 3.0, "weights {w:?}");
        }
    }

    /// A reset filter is a new one (weights, history and fill).
    #[test]
    fn a_reset_filter_is_a_new_one() {
        let mut used = Nlms::new(4, 0.3);
        for k in 0..50 {
            used.step((k * 37 % 11) as f64);
        }
        used.reset();
        let mut fresh = Nlms::new(4, 0.3);
        for k in 0..10 {
            let x = (k * 13 % 7) as f64;
            assert_eq!(used.step(x), fresh.step(x));
        }
    }
}
