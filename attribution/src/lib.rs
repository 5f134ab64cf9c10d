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

    pub fn push(&mut self, r: &[f64; ACCELS]) {
        let _ = self.push_evicting(r);
    }

    /// Pushes a frame; returns the one it pushed out of a full window.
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

    /// With sharp evidence (σ 1 µg) every pair of every geometry is attributed right. At
    /// σ 10 µg — a 10-s mean with 10 µg of bias instability — the table-5 adjacent pair has
    /// a twin 11.8 µg away (Yang & Shim's near-equivalent ratio 3/2 beside 400/250 = 1.6):
    /// a χ² gap of about 1.4, within noise, so the residual is ambiguous between them and
    /// neither is acted on; any answer given is the right pair.
    #[test]
    fn two_faults_are_attributed_to_the_right_pair_or_said_ambiguous_within_noise() {
        let ug = icd::UG_MPS2;
        let mut ambiguous = Vec::new();
        for sigma_ug in [1.0, 10.0] {
            // Adjacent, 120° apart and opposite pairs, in every rotation of the hexad.
            for offset in [1usize, 2, 3] {
                for j in 0..ACCELS {
                    let k = (j + offset) % ACCELS;
                    let mut b = [0.0; ACCELS];
                    b[j] = 250.0 * ug;
                    b[k] = 400.0 * ug;
                    let truth = (1 << j) | (1 << k);
                    let h = select(&ip(), ALL_ACCELS, &residual(&b), sigma_ug * ug, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2);
                    match h.ambiguity {
                        None => {
                            assert_eq!(h.suspects, truth, "pair {j},{k} at σ {sigma_ug} µg");
                            let e = h.errors(&residual(&b));
                            assert!((e[j] - b[j]).abs() < 1e-9 && (e[k] - b[k]).abs() < 1e-9, "{e:?}");
                        }
                        Some((first, second)) => {
                            assert_eq!(h.suspects, 0, "nothing is held at fault when ambiguous");
                            assert_eq!(first, truth, "the better explanation is the truth (no noise here)");
                            assert_ne!(second, truth);
                            assert_eq!(sigma_ug, 10.0, "sharp evidence separates every pair: {j},{k}");
                            ambiguous.push(offset);
                        }
                    }
                }
            }
        }
        // The adjacent pairs are the ones six sensors cannot tell apart at that noise.
        assert!(ambiguous.contains(&1), "{ambiguous:?}");
    }

    /// An ambiguity is said when it starts and when the sensors in question change — also
    /// from one pair of pairs to a disjoint one — never while they stay: not for the same
    /// two explanations in the other order, nor for other explanations of the same sensors
    /// ({1,2} or {2,3} then {1,3} or {2,3}: sensors 1, 2, 3 in question both times).
    #[test]
    fn an_ambiguity_is_said_when_it_starts_and_when_its_sensors_change() {
        let now = |a: SensorMask, b: SensorMask| Hypothesis::ambiguous(a, b);
        assert_eq!(now(0b11, 0b1100).new_ambiguity(None), Some((0b11, 0b1100)));
        assert_eq!(now(0b11, 0b1100).new_ambiguity(Some((0b11, 0b1100))), None);
        assert_eq!(now(0b1100, 0b11).new_ambiguity(Some((0b11, 0b1100))), None);
        assert_eq!(now(0b11_0000, 0b1100).new_ambiguity(Some((0b11, 0b1100))), Some((0b11_0000, 0b1100)));
        assert_eq!(now(0b11_0000, 0b1100).new_ambiguity(Some((0b11, 0b11_0000))), Some((0b11_0000, 0b1100)));
        assert_eq!(now(0b101, 0b110).new_ambiguity(Some((0b011, 0b110))), None);
        assert_eq!(Hypothesis::none().new_ambiguity(Some((0b11, 0b1100))), None);
    }

    #[test]
    fn one_fault_is_one_suspect_and_none_is_none() {
        let ug = icd::UG_MPS2;
        let mut b = [0.0; ACCELS];
        b[4] = 3000.0 * ug;
        let h = select(&ip(), ALL_ACCELS, &residual(&b), 10.0 * ug, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2);
        assert_eq!(h.suspects, 1 << 4);
        assert!((h.errors(&residual(&b))[4] - b[4]).abs() < 1e-12);
        let quiet = [5.0 * ug, -3.0 * ug, 2.0 * ug, 0.0, 1.0 * ug, -4.0 * ug];
        assert_eq!(select(&ip(), ALL_ACCELS, &quiet, 10.0 * ug, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2).suspects, 0);
    }

    /// A small single fault (χ² 50 at σ 10 µg: 100 µg on one sensor, P_ii = 1/2) is one
    /// suspect, not ambiguous: its two neighbours leave 11 % of its χ² (5.6), within 9 of the
    /// single's ~0, but a pair pays MORE_FAULTS_CHI2 for needing two faults. Without that
    /// price every such fault was held for the whole flight. Two equally likely explanations
    /// — a pair and its pair twin — pay nothing against each other (the test above).
    #[test]
    fn a_small_single_fault_is_not_held_ambiguous_against_its_neighbours() {
        let ug = icd::UG_MPS2;
        for k in 0..ACCELS {
            let mut b = [0.0; ACCELS];
            b[k] = 100.0 * ug;
            let r = residual(&b);
            let h = select(&ip(), ALL_ACCELS, &r, 10.0 * ug, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2);
            assert_eq!((h.suspects, h.ambiguity), (1 << k, None), "sensor {}", k + 1);
            let neighbours = (1 << ((k + 1) % ACCELS)) | (1 << ((k + 5) % ACCELS));
            let pairs = ranking(&ip(), ALL_ACCELS, &r, 10.0 * ug, 2);
            assert_eq!(pairs.len(), 15, "every pair of six, and only pairs");
            assert!(pairs.iter().all(|(_, s)| s.count_ones() == 2));
            assert!(pairs.windows(2).all(|w| w[0].0 <= w[1].0), "best first");
            let left = pairs.iter().find(|(_, s)| *s == neighbours).unwrap().0;
            assert!((left - 0.111 * 50.0).abs() < 0.1, "the neighbours leave {left}");
        }
    }

    #[test]
    fn the_window_mean_slides() {
        let mut w = ResidualWindow::new(3);
        assert!(w.is_empty() && !w.is_full());
        let mut out = Vec::new();
        for k in 0..5 {
            out.push(w.push_evicting(&[k as f64; ACCELS]).map(|f| f[0]));
            assert_eq!(w.is_full(), k >= 2);
        }
        assert_eq!(out, [None, None, None, Some(0.0), Some(1.0)], "the oldest frame goes first");
        assert_eq!(w.len(), 3);
        assert!(!w.is_empty());
        assert_eq!(w.frames().map(|f| f[0]).collect::<Vec<_>>(), [2.0, 3.0, 4.0]);
        assert!((w.mean()[0] - 3.0).abs() < 1e-12);
        w.clear();
        assert!(w.is_empty() && w.frames().next().is_none());
        assert_eq!(w.mean(), [0.0; ACCELS]);
        w.push(&[6.0; ACCELS]);
        assert_eq!((w.len(), w.mean()[5]), (1, 6.0));
    }

    /// The quantiles against the closed-form χ² tails of 1, 2 and 3 degrees of freedom
    /// (Q1 = erfc(√(x/2)), Q2 = e^(−x/2), Q3 = Q1 + √(2x/π)·e^(−x/2)): each quantile's tail is
    /// the probability asked for, to 1e-6 of it; for 2 dof the quantile is −2·ln p exactly.
    #[test]
    fn the_quantiles_have_the_tail_probability_asked_for() {
        use statrs::function::erf::erfc;
        for p in [1e-3, 1e-7, 1e-9] {
            let [x1, x2, x3] = chi2_quantiles(p);
            let q1 = |x: f64| erfc((x / 2.0).sqrt());
            let q3 = |x: f64| q1(x) + (2.0 * x / std::f64::consts::PI).sqrt() * (-x / 2.0).exp();
            assert!((q1(x1) / p - 1.0).abs() < 1e-6, "1 dof at {p}: {x1}");
            assert!((x2 - (-2.0 * p.ln())).abs() < 1e-6 * x2, "2 dof at {p}: {x2}");
            assert!((q3(x3) / p - 1.0).abs() < 1e-6, "3 dof at {p}: {x3}");
        }
    }

    /// The detection threshold is the one of the sensors' own degrees of freedom (n − 3 for
    /// n usable): a residual of χ² 34 on six sensors (3 dof, threshold 35.4) is no fault, the
    /// same residual with a sensor out (2 dof, 32.2) is one; four sensors attribute nothing.
    #[test]
    fn detection_takes_the_threshold_of_the_usable_sensors() {
        let ug = icd::UG_MPS2;
        let sigma = 10.0 * ug;
        // A fault on sensor 1 whose residual carries χ² 34: b²·P_ii/σ² with P_ii = 1/2.
        let at_chi2 = |chi2: f64, usable: SensorMask| {
            let ip = icd::geometry::residual_projector(usable).unwrap();
            let p11 = ip[(0, 0)];
            let mut b = [0.0; ACCELS];
            b[0] = (chi2 / p11).sqrt() * sigma;
            let r = ip * SMatrix::<f64, ACCELS, 1>::from_row_slice(&b);
            let r: [f64; ACCELS] = std::array::from_fn(|i| r[i]);
            select(&ip, usable, &r, sigma, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2)
        };
        assert_eq!(at_chi2(34.0, ALL_ACCELS).suspects, 0);
        assert_eq!(at_chi2(37.0, ALL_ACCELS).suspects, 1);
        let five = ALL_ACCELS & !(1 << 3);
        // Five sensors: 2 dof, threshold 32.2 — a fault (named, or held between its
        // explanations: in a two-dimensional parity space a single has close rivals).
        assert_ne!(at_chi2(34.0, five), Hypothesis::none(), "five sensors: 2 dof, threshold 32.2");
        assert_eq!(at_chi2(31.0, five), Hypothesis::none());
        let four = five & !(1 << 4);
        assert_eq!(at_chi2(1e4, four), Hypothesis::none(), "four sensors cannot attribute");
    }

    /// The ranking considers only sets within the usable sensors.
    #[test]
    fn a_sensor_out_is_in_no_explanation() {
        let ug = icd::UG_MPS2;
        let usable = ALL_ACCELS & !(1 << 2);
        let ip = icd::geometry::residual_projector(usable).unwrap();
        let r = [300.0 * ug, 0.0, 0.0, 0.0, 0.0, 0.0];
        for size in [1, 2] {
            let sets = ranking(&ip, usable, &r, 10.0 * ug, size);
            assert_eq!(sets.len(), if size == 1 { 5 } else { 10 });
            assert!(sets.iter().all(|(_, s)| s & (1 << 2) == 0 && s.count_ones() as usize == size));
        }
    }

    /// Where the caller acts on near-ties (an ambiguity margin of 0), a hypothesis in force is
    /// kept while it explains the residual within STICKINESS_CHI2 of the best one of its size,
    /// and given up once it falls further behind (for what fits better: here a single). (With the margin of AMBIGUITY_CHI2 = 9 that
    /// every caller passes, such a near-tie is held ambiguous first.)
    #[test]
    fn a_hypothesis_in_force_is_kept_within_the_stickiness() {
        let ug = icd::UG_MPS2;
        let sigma = 10.0 * ug;
        // 400 µg on sensor 1 and 250 µg split between sensors 2 (1 − a) and 3 (a): three
        // faults, which the hexad explains exactly by some other pair (a = 0.5: 1+4, 0.4:
        // 1+5), while the pair in force, 1+3, falls 8.7 and 12.5 χ² behind.
        let keep = |a: f64| {
            let b = [400.0 * ug, 250.0 * (1.0 - a) * ug, 250.0 * a * ug, 0.0, 0.0, 0.0];
            let r = residual(&b);
            let pairs = ranking(&ip(), ALL_ACCELS, &r, sigma, 2);
            assert!(pairs[0].1 != 0b101 && pairs[0].0 < 1e-9, "another pair explains it at a = {a}: {pairs:?}");
            let behind = pairs.iter().find(|(_, s)| *s == 0b101).unwrap().0 - pairs[0].0;
            let current = select(
                &ip(),
                ALL_ACCELS,
                &residual(&[400.0 * ug, 0.0, 250.0 * ug, 0.0, 0.0, 0.0]),
                sigma,
                &TH,
                &SEL,
                &Hypothesis::none(),
                0.0,
            );
            assert_eq!(current.suspects, 0b101);
            let h = select(&ip(), ALL_ACCELS, &r, sigma, &TH, &SEL, &current, 0.0);
            (behind, h.suspects, pairs[0].1)
        };
        let (behind, kept, _) = keep(0.5);
        assert!(behind > 0.0 && behind <= STICKINESS_CHI2, "{behind}");
        assert_eq!(kept, 0b101, "within {behind} χ² of the best: kept");
        let (behind, moved, _) = keep(0.4);
        assert!(behind > STICKINESS_CHI2, "{behind}");
        assert_ne!(moved, 0b101, "{behind} χ² behind: given up");
    }

    /// `Hypothesis::of`: the least squares of a suspect set alone gives a planted error back
    /// exactly, for one sensor and for two; no set, or three, has none.
    #[test]
    fn the_hypothesis_of_a_set_gives_its_planted_errors_back() {
        let ug = icd::UG_MPS2;
        for b in [[0.0, 0.0, 0.0, 0.0, 800.0 * ug, 0.0], [250.0 * ug, 0.0, 400.0 * ug, 0.0, 0.0, 0.0]] {
            let suspects = (0..ACCELS).filter(|&i| b[i] != 0.0).fold(0, |m, i| m | (1 << i));
            let e = Hypothesis::of(&ip(), suspects).unwrap().errors(&residual(&b));
            assert!((0..ACCELS).all(|i| (e[i] - b[i]).abs() < 1e-12), "{e:?}");
        }
        assert_eq!(Hypothesis::of(&ip(), 0), None);
        assert_eq!(Hypothesis::of(&ip(), 0b111), None, "three unknowns fit the parity space exactly");
    }

    /// One sensor explains the residual while what it leaves is within the selection
    /// quantile of χ² with n − 3 − 1 degrees of freedom: with six sensors that is 2 dof
    /// (SEL[1] = 13.8), not 1 (SEL[0] = 10.8). A single fault with 12 χ² left beside it in a
    /// parity direction orthogonal to its own is one suspect; 15 χ² left is more than one
    /// sensor explains, and a pair is sought.
    #[test]
    fn one_sensor_explains_what_leaves_up_to_the_quantile_of_its_degrees_of_freedom() {
        let ug = icd::UG_MPS2;
        let sigma = 10.0 * ug;
        let ip = ip();
        let mut b = [0.0; ACCELS];
        b[0] = 2000.0 * ug;
        let r0 = SVector::<f64, ACCELS>::from_row_slice(&residual(&b));
        // A parity direction orthogonal to sensor 1's column: sensor 4's (opposite), less
        // its part along sensor 1's.
        let (c0, c3) = (ip.column(0).into_owned(), ip.column(3).into_owned());
        let orthogonal = (c3 - c0 * (c0.dot(&c3) / c0.norm_squared())).normalize();
        let with_left = |chi2: f64| -> [f64; ACCELS] {
            let r = r0 + orthogonal * (chi2.sqrt() * sigma);
            std::array::from_fn(|i| r[i])
        };
        let h = select(&ip, ALL_ACCELS, &with_left(12.0), sigma, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2);
        assert_eq!((h.suspects, h.ambiguity), (1, None), "12 χ² left ≤ SEL[1]: one suspect");
        let h = select(&ip, ALL_ACCELS, &with_left(15.0), sigma, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2);
        assert_ne!((h.suspects, h.ambiguity), (1, None), "15 χ² left > SEL[1]: not sensor 1 alone");
    }
}
