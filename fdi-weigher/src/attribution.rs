//! Which sensors are at fault, and by how much — robust to two faults at once.
//!
//! A sensor's own LSE residual is not its error: the residual vector is r = (I − P)·b, so
//! one faulty sensor leaks into its neighbours (P_jk = 1/3 for adjacent sensors of the
//! hexad, 0 at 120°, −1/6 opposite), and with 250 µg on sensor 1 and 400 µg on sensor 2 the
//! largest residual is healthy sensor 3's. Instead, on the mean residual of the last two
//! seconds, the smallest set S of at most two sensors is sought whose errors b_S explain
//! it, r̄ ≈ (I − P)_{:,S}·b_S, up to noise (a χ² test on what is left, with 3 − |S| degrees
//! of freedom). The errors of the sensors of S are then estimated frame by frame by the
//! same least squares; every other sensor's error is 0.

use icd::ACCELS;
use icd::frames::SensorMask;
use nalgebra::{DMatrix, DVector, SMatrix};
use std::collections::VecDeque;

/// Mean residual over a sliding window of frames.
#[derive(Debug, Clone)]
pub struct ResidualWindow {
    frames: VecDeque<[f64; ACCELS]>,
    sum: [f64; ACCELS],
    capacity: usize,
}

impl ResidualWindow {
    pub fn new(capacity: usize) -> Self {
        ResidualWindow { frames: VecDeque::with_capacity(capacity), sum: [0.0; ACCELS], capacity }
    }

    pub fn push(&mut self, r: &[f64; ACCELS]) {
        if self.frames.len() == self.capacity {
            let old = self.frames.pop_front().expect("full window");
            for i in 0..ACCELS {
                self.sum[i] -= old[i];
            }
        }
        for i in 0..ACCELS {
            self.sum[i] += r[i];
        }
        self.frames.push_back(*r);
    }

    pub fn clear(&mut self) {
        self.frames.clear();
        self.sum = [0.0; ACCELS];
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    pub fn mean(&self) -> [f64; ACCELS] {
        let n = self.frames.len().max(1) as f64;
        self.sum.map(|s| s / n)
    }
}

/// χ² quantiles for 1, 2 and 3 degrees of freedom at false-alarm probability `p`.
pub fn chi2_quantiles(p: f64) -> [f64; 3] {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    std::array::from_fn(|k| ChiSquared::new((k + 1) as f64).expect("dof > 0").inverse_cdf(1.0 - p))
}

/// A fault hypothesis: the sensors at fault and the map from a residual to their errors.
#[derive(Debug, Clone, PartialEq)]
pub struct Hypothesis {
    pub suspects: SensorMask,
    /// Rows: one per suspect (in sensor order); b_S = estimator · r.
    estimator: DMatrix<f64>,
}

impl Hypothesis {
    pub fn none() -> Self {
        Hypothesis { suspects: 0, estimator: DMatrix::zeros(0, ACCELS) }
    }

    /// Least-squares errors of the suspects for a residual, 0 for everyone else.
    pub fn errors(&self, r: &[f64; ACCELS]) -> [f64; ACCELS] {
        let mut out = [0.0; ACCELS];
        if self.suspects == 0 {
            return out;
        }
        let b = &self.estimator * DVector::from_row_slice(r);
        for (k, i) in (0..ACCELS).filter(|i| self.suspects & (1 << i) != 0).enumerate() {
            out[i] = b[k];
        }
        out
    }
}

/// Builds the hypothesis of a suspect set for a residual projector.
fn hypothesis(residual_projector: &SMatrix<f64, ACCELS, ACCELS>, suspects: SensorMask) -> Option<(Hypothesis, DMatrix<f64>)> {
    let cols: Vec<usize> = (0..ACCELS).filter(|i| suspects & (1 << i) != 0).collect();
    let a = DMatrix::from_fn(ACCELS, cols.len(), |r, c| residual_projector[(r, cols[c])]);
    let ata_inv = (a.transpose() * &a).try_inverse()?;
    let estimator = ata_inv * a.transpose();
    Some((Hypothesis { suspects, estimator }, a))
}

/// Every suspect set of `size` sensors within `usable`, with the χ² it leaves unexplained
/// in the mean residual, best first: what a near-tie looks like, for diagnostics and for
/// a caller that must know how clear its choice is.
pub fn ranking(
    residual_projector: &SMatrix<f64, ACCELS, ACCELS>,
    usable: SensorMask,
    r_mean: &[f64; ACCELS],
    sigma_mean: f64,
    size: usize,
) -> Vec<(f64, SensorMask)> {
    let r = DVector::from_row_slice(r_mean);
    let mut out: Vec<(f64, SensorMask)> = (1..(1u8 << ACCELS))
        .filter(|set| set.count_ones() as usize == size && set & !usable == 0)
        .filter_map(|set| {
            let (h, a) = hypothesis(residual_projector, set)?;
            let b = &h.estimator * &r;
            Some(((&r - &a * b).norm_squared() / (sigma_mean * sigma_mean), set))
        })
        .collect();
    out.sort_by(|x, y| x.0.total_cmp(&y.0));
    out
}

/// A hypothesis in force is kept while it explains the residual within this much χ² of
/// the best one of its size: near-ties (a pair of faults can be almost as well explained
/// by another pair) must not make the weights flap.
pub const STICKINESS_CHI2: f64 = 9.0;

/// Chooses the smallest suspect set (at most two) that explains the mean residual.
/// `sigma_mean` is the noise σ of one component of the mean residual; `thresholds[k]` the
/// χ² quantile for k + 1 degrees of freedom at the detection false-alarm probability (is
/// there a fault at all?) and `selection[k]` at a looser one (does one sensor explain it,
/// or does it take two?); `current` the hypothesis in force.
pub fn select(
    residual_projector: &SMatrix<f64, ACCELS, ACCELS>,
    usable: SensorMask,
    r_mean: &[f64; ACCELS],
    sigma_mean: f64,
    thresholds: &[f64; 3],
    selection: &[f64; 3],
    current: &Hypothesis,
) -> Hypothesis {
    let r = DVector::from_row_slice(r_mean);
    let s2 = sigma_mean * sigma_mean;
    let n = usable.count_ones() as usize;
    if n < 5 || r.norm_squared() / s2 <= thresholds[n - 4] {
        return Hypothesis::none();
    }
    for size in 1..=2usize {
        let dof = n - 3 - size;
        let mut best: Option<(f64, Hypothesis)> = None;
        let mut in_force: Option<(f64, Hypothesis)> = None;
        for set in 1..(1u8 << ACCELS) {
            if set.count_ones() as usize != size || set & !usable != 0 {
                continue;
            }
            let Some((h, a)) = hypothesis(residual_projector, set) else { continue };
            let b = &h.estimator * &r;
            let left = (&r - &a * b).norm_squared() / s2;
            if set == current.suspects {
                in_force = Some((left, h.clone()));
            }
            if best.as_ref().is_none_or(|(l, _)| left < *l) {
                best = Some((left, h));
            }
        }
        if let (Some((l_best, _)), Some((l_cur, _))) = (&best, &in_force) {
            if *l_cur <= l_best + STICKINESS_CHI2 {
                best = in_force;
            }
        }
        if let Some((left, h)) = best {
            if dof == 0 || left <= selection[dof - 1] || size == 2 {
                return h;
            }
        }
    }
    Hypothesis::none()
}

#[cfg(test)]
mod tests {
    use super::*;
    use icd::frames::ALL_ACCELS;
    use icd::geometry::projector;

    fn ip() -> SMatrix<f64, ACCELS, ACCELS> {
        SMatrix::identity() - projector()
    }

    fn residual(b: &[f64; ACCELS]) -> [f64; ACCELS] {
        let r = ip() * SMatrix::<f64, ACCELS, 1>::from_row_slice(b);
        std::array::from_fn(|i| r[i])
    }

    const TH: [f64; 3] = [28.4, 32.2, 35.4];
    const SEL: [f64; 3] = [10.8, 13.8, 16.3];

    #[test]
    fn the_plain_residual_blames_healthy_sensor_3() {
        // The trap of the paper's table 5 case.
        let ug = icd::UG_MPS2;
        let r = residual(&[250.0 * ug, 400.0 * ug, 0.0, 0.0, 0.0, 0.0]);
        let largest = (0..ACCELS).max_by(|&a, &b| r[a].abs().total_cmp(&r[b].abs())).unwrap();
        assert_eq!(largest, 2);
    }

    #[test]
    fn two_faults_are_attributed_to_the_right_pair_for_every_geometry() {
        let ug = icd::UG_MPS2;
        // Adjacent, 120° apart and opposite pairs, in every rotation of the hexad.
        for offset in [1usize, 2, 3] {
            for j in 0..ACCELS {
                let k = (j + offset) % ACCELS;
                let mut b = [0.0; ACCELS];
                b[j] = 250.0 * ug;
                b[k] = 400.0 * ug;
                let h = select(&ip(), ALL_ACCELS, &residual(&b), 10.0 * ug, &TH, &SEL, &Hypothesis::none());
                assert_eq!(h.suspects, (1 << j) | (1 << k), "pair {j},{k}");
                let e = h.errors(&residual(&b));
                assert!((e[j] - b[j]).abs() < 1e-9 && (e[k] - b[k]).abs() < 1e-9, "{e:?}");
            }
        }
    }

    #[test]
    fn one_fault_is_one_suspect_and_none_is_none() {
        let ug = icd::UG_MPS2;
        let mut b = [0.0; ACCELS];
        b[4] = 3000.0 * ug;
        let h = select(&ip(), ALL_ACCELS, &residual(&b), 10.0 * ug, &TH, &SEL, &Hypothesis::none());
        assert_eq!(h.suspects, 1 << 4);
        assert!((h.errors(&residual(&b))[4] - b[4]).abs() < 1e-12);
        let quiet = [5.0 * ug, -3.0 * ug, 2.0 * ug, 0.0, 1.0 * ug, -4.0 * ug];
        assert_eq!(select(&ip(), ALL_ACCELS, &quiet, 10.0 * ug, &TH, &SEL, &Hypothesis::none()).suspects, 0);
    }

    #[test]
    fn the_window_mean_slides() {
        let mut w = ResidualWindow::new(3);
        for k in 0..5 {
            w.push(&[k as f64; ACCELS]);
        }
        assert_eq!(w.len(), 3);
        assert!((w.mean()[0] - 3.0).abs() < 1e-12);
    }
}
