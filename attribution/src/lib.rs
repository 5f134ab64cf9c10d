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

/// False-alarm probability of the model selection between one and two suspects.
pub const SELECTION_PROBABILITY: f64 = 1e-3;
use icd::frames::SensorMask;
use nalgebra::{SMatrix, SVector};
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

    #[inline]
    pub fn push(&mut self, r: &[f64; ACCELS]) {
        let _ = self.push_evicting(r);
    }

    /// Pushes a frame; returns the one it pushed out of a full window.
    #[inline]
    pub fn push_evicting(&mut self, r: &[f64; ACCELS]) -> Option<[f64; ACCELS]> {
        let old = (self.frames.len() == self.capacity).then(|| self.frames.pop_front().expect("full window"));
        if let Some(old) = &old {
            for i in 0..ACCELS {
                self.sum[i] -= old[i];
            }
        }
        for i in 0..ACCELS {
            self.sum[i] += r[i];
        }
        self.frames.push_back(*r);
        old
    }

    #[inline]
    pub fn is_full(&self) -> bool {
        self.frames.len() == self.capacity
    }

    /// The frames, oldest first.
    pub fn frames(&self) -> impl Iterator<Item = &[f64; ACCELS]> {
        self.frames.iter()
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

    #[inline]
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

/// At most two sensors are held at fault at once: three unknowns would fit the
/// three-dimensional parity space exactly, noise included.
pub const MAX_SUSPECTS: usize = 2;

/// A fault hypothesis: the sensors at fault and the map from a residual to their errors.
/// Fixed-size (no heap): the weigher judges one on every frame of a fault, in flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hypothesis {
    pub suspects: SensorMask,
    /// Rows: one per suspect (in sensor order), the rest zero; b_S = estimator · r.
    estimator: SMatrix<f64, MAX_SUSPECTS, ACCELS>,
    /// When two explanations of the residual are within noise of each other: both (the
    /// better first). Nothing is then held at fault (`suspects` is empty): acting on either
    /// is a coin flip, and acting on the wrong one can leave a larger error than acting on
    /// none (a wrong pair corrected leaves its difference from the right one, which lies in
    /// the range of H and shows in navigation, never in the parity space).
    pub ambiguity: Option<(SensorMask, SensorMask)>,
}

impl Hypothesis {
    pub fn none() -> Self {
        Hypothesis { suspects: 0, estimator: SMatrix::zeros(), ambiguity: None }
    }

    /// The residual is explained as well, within noise, by `a` and by `b`.
    pub fn ambiguous(a: SensorMask, b: SensorMask) -> Self {
        Hypothesis { ambiguity: Some((a, b)), ..Hypothesis::none() }
    }

    /// The ambiguity to be said now, `was` the one held before: an ambiguity is said once
    /// per episode, until the sensors in question (the two explanations together) change.
    /// The weigher and the calibrator say theirs by this one rule.
    pub fn new_ambiguity(&self, was: Option<(SensorMask, SensorMask)>) -> Option<(SensorMask, SensorMask)> {
        self.ambiguity.filter(|now| was.is_none_or(|w| (w.0 | w.1) != (now.0 | now.1)))
    }

    /// Least-squares errors of the suspects for a residual, 0 for everyone else.
    pub fn errors(&self, r: &[f64; ACCELS]) -> [f64; ACCELS] {
        let mut out = [0.0; ACCELS];
        if self.suspects == 0 {
            return out;
        }
        let b = self.estimator * SVector::<f64, ACCELS>::from_row_slice(r);
        for (k, i) in (0..ACCELS).filter(|i| self.suspects & (1 << i) != 0).enumerate() {
            out[i] = b[k];
        }
        out
    }

    /// The least-squares explanation of a residual by the errors of `suspects` (one or
    /// two sensors) alone, for a residual projector; `None` for no suspect, more than
    /// [`MAX_SUSPECTS`], or a set the projector cannot tell apart.
    pub fn of(residual_projector: &SMatrix<f64, ACCELS, ACCELS>, suspects: SensorMask) -> Option<Hypothesis> {
        hypothesis(residual_projector, suspects).map(|(h, _)| h)
    }
}

/// Builds the hypothesis of a suspect set for a residual projector, with the projector's
/// columns of the suspects (A, zero-padded to [`MAX_SUSPECTS`] columns).
fn hypothesis(
    residual_projector: &SMatrix<f64, ACCELS, ACCELS>,
    suspects: SensorMask,
) -> Option<(Hypothesis, SMatrix<f64, ACCELS, MAX_SUSPECTS>)> {
    let mut cols = [0usize; MAX_SUSPECTS];
    let mut n = 0;
    for i in (0..ACCELS).filter(|i| suspects & (1 << i) != 0) {
        *cols.get_mut(n)? = i;
        n += 1;
    }
    let mut a = SMatrix::<f64, ACCELS, MAX_SUSPECTS>::zeros();
    for (c, &i) in cols[..n].iter().enumerate() {
        a.set_column(c, &residual_projector.column(i));
    }
    let estimator = match n {
        1 => {
            let col = a.column(0);
            let norm2 = col.norm_squared();
            if norm2 == 0.0 {
                return None;
            }
            let mut e = SMatrix::<f64, MAX_SUSPECTS, ACCELS>::zeros();
            // (1/|a|²)·aᵀ, as the 1×1 inverse times Aᵀ made it.
            e.set_row(0, &(col.transpose() * (1.0 / norm2)));
            e
        }
        2 => (a.transpose() * a).try_inverse()? * a.transpose(),
        _ => return None,
    };
    Some((Hypothesis { suspects, estimator, ambiguity: None }, a))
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
    let r = SVector::<f64, ACCELS>::from_row_slice(r_mean);
    let mut out: Vec<(f64, SensorMask)> = (1..(1u8 << ACCELS))
        .filter(|set| set.count_ones() as usize == size && set & !usable == 0)
        .filter_map(|set| Some((unexplained(residual_projector, set, &r)?.0 / (sigma_mean * sigma_mean), set)))
        .collect();
    out.sort_by(|x, y| x.0.total_cmp(&y.0));
    out
}

/// What the hypothesis of `set` leaves unexplained of the residual `r`: |r − A·b|², b its
/// least-squares errors.
fn unexplained(residual_projector: &SMatrix<f64, ACCELS, ACCELS>, set: SensorMask, r: &SVector<f64, ACCELS>) -> Option<(f64, Hypothesis)> {
    let (h, a) = hypothesis(residual_projector, set)?;
    let b = h.estimator * r;
    Some(((r - a * b).norm_squared(), h))
}

/// Every explanation of one or two sensors: C(6,1) + C(6,2).
const EXPLANATIONS: usize = 21;
const _: () = assert!(EXPLANATIONS == ACCELS + ACCELS * (ACCELS - 1) / 2);

/// A hypothesis in force is kept while it explains the residual within this much χ² of
/// the best one of its size: near-ties (a pair of faults can be almost as well explained
/// by another pair) must not make the weights flap.
pub const STICKINESS_CHI2: f64 = 9.0;

/// Two explanations of one size within this much χ² of each other are told apart by no
/// better than three σ of the noise in the direction that separates them (the difference
/// of two χ² of a Gaussian residual, each explaining it up to that noise): the residual is
/// ambiguous between them.
pub const AMBIGUITY_CHI2: f64 = 9.0;

/// What a rival explanation that needs one more faulty sensor than the best pays in χ²
/// before it makes the residual ambiguous: twice the log of the odds of one fault against
/// two at once. With faults independent and each sensor's chance p of one in the period a
/// residual covers, the odds are 6p : 15p² = 0.4/p; p = 0.02 — a pessimistic figure for
/// navigation-grade accelerometers over a mission phase — gives 20 and 2·ln 20 ≈ 6. Without
/// it each sensor's two neighbours, which explain all but 11 % of its parity signature, held
/// every small single fault ambiguous until it had grown past 9/0.11 ≈ 81 χ².
pub const MORE_FAULTS_CHI2: f64 = 6.0;

/// Chooses the smallest suspect set (at most two) that explains the mean residual.
/// `sigma_mean` is the noise σ of one component of the mean residual; `thresholds[k]` the
/// χ² quantile for k + 1 degrees of freedom at the detection false-alarm probability (is
/// there a fault at all?) and `selection[k]` at a looser one (does one sensor explain it,
/// or does it take two?); `current` the hypothesis in force; `ambiguity_chi2` the χ² by
/// which the best explanation must beat every rival to be acted on ([`AMBIGUITY_CHI2`], or
/// more where the evidence is young).
#[allow(clippy::too_many_arguments)]
pub fn select(
    residual_projector: &SMatrix<f64, ACCELS, ACCELS>,
    usable: SensorMask,
    r_mean: &[f64; ACCELS],
    sigma_mean: f64,
    thresholds: &[f64; 3],
    selection: &[f64; 3],
    current: &Hypothesis,
    ambiguity_chi2: f64,
) -> Hypothesis {
    let r = SVector::<f64, ACCELS>::from_row_slice(r_mean);
    let s2 = sigma_mean * sigma_mean;
    let n = usable.count_ones() as usize;
    if n < 5 || r.norm_squared() / s2 <= thresholds[n - 4] {
        return Hypothesis::none();
    }
    // Every explanation of one or two sensors, with the χ² it leaves unexplained, on the
    // stack: this runs on every frame of a fault, in flight.
    let mut explanations = [(f64::INFINITY, Hypothesis::none()); EXPLANATIONS];
    let mut len = 0;
    for set in 1..(1u8 << ACCELS) {
        // Sets of more than two sensors have no hypothesis (`hypothesis` declines them).
        if set & !usable != 0 {
            continue;
        }
        let Some((l, h)) = unexplained(residual_projector, set, &r) else { continue };
        explanations[len] = (l / s2, h);
        len += 1;
    }
    let all = &mut explanations[..len];
    // Best first; equal χ² in the order of the sets (what a stable sort gave), without the
    // stable sort's buffer.
    all.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.suspects.cmp(&y.1.suspects)));
    let all = &*all;
    for size in 1..=MAX_SUSPECTS {
        let dof = n - 3 - size;
        let of_size = |h: &Hypothesis| h.suspects.count_ones() as usize == size;
        let Some(&(l_best, ref best)) = all.iter().find(|(_, h)| of_size(h)) else { continue };
        let mut chosen = (l_best, best);
        if let Some((l_cur, cur)) = all.iter().find(|(_, h)| of_size(h) && h.suspects == current.suspects) {
            if *l_cur <= l_best + STICKINESS_CHI2 {
                chosen = (*l_cur, cur);
            }
        }
        if dof == 0 || chosen.0 <= selection[dof - 1] || size == 2 {
            // A rival within noise of the best: an explanation of one or two sensors that
            // neither lies within the best nor holds it (those differ from it only by a
            // sensor the data says little of). Say so, and act on neither.
            // A rival that needs more faulty sensors than the best pays for the less likely
            // coincidence ([`MORE_FAULTS_CHI2`]).
            let gap = |l: f64, h: &Hypothesis| {
                l - l_best + if h.suspects.count_ones() > best.suspects.count_ones() { MORE_FAULTS_CHI2 } else { 0.0 }
            };
            let rival = all
                .iter()
                .filter(|(_, h)| h.suspects & best.suspects != h.suspects && h.suspects & best.suspects != best.suspects)
                .min_by(|x, y| gap(x.0, &x.1).total_cmp(&gap(y.0, &y.1)));
            if let Some((l_rival, rival)) = rival {
                if gap(*l_rival, rival) < ambiguity_chi2 {
                    return Hypothesis::ambiguous(best.suspects, rival.suspects);
                }
            }
            return *chosen.1;
        }
    }
    Hypothesis::none()
}

#[cfg(test)]
mod tests;
