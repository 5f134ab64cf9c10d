//! The attribution's rules, each on residuals built at the edge it decides.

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
        let current =
            select(&ip(), ALL_ACCELS, &residual(&[400.0 * ug, 0.0, 250.0 * ug, 0.0, 0.0, 0.0]), sigma, &TH, &SEL, &Hypothesis::none(), 0.0);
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

/// What the χ² each explanation leaves, in units of σ² (σ 10 µg), for faults planted in
/// units of σ: the best single and pair and the rivals' gaps as `select` weighs them.
fn left(b_sigma: &[f64; ACCELS]) -> ([f64; ACCELS], Vec<(f64, SensorMask)>, Vec<(f64, SensorMask)>) {
    let sigma = 10.0 * icd::UG_MPS2;
    let r = residual(&b_sigma.map(|b| b * sigma));
    (r, ranking(&ip(), ALL_ACCELS, &r, sigma, 1), ranking(&ip(), ALL_ACCELS, &r, sigma, 2))
}

/// A rival is judged by how much more it leaves than the best, not by the sum of the two:
/// 12σ on sensor 1 beside −4σ on sensors 4 and 5. Sensor 1 alone leaves 4.4 χ², within
/// SEL[1] (13.8), so one sensor is chosen; the pair 2+6 leaves 3.6, and needing two faults
/// pays MORE_FAULTS_CHI2 (6): a gap of 5.1, under the margin of 9, and the residual is
/// ambiguous. Counted as l_rival + l_best the gap is 14 and sensor 1 would be acted on
/// (planted: this test fails).
#[test]
fn a_rival_is_as_near_as_the_difference_of_what_each_leaves() {
    let sigma = 10.0 * icd::UG_MPS2;
    let (r, singles, pairs) = left(&[12.0, 0.0, 0.0, -4.0, -4.0, 0.0]);
    let (l_best, best) = singles[0];
    assert!(best == 0b1 && l_best <= SEL[1], "{singles:?}");
    let l_rival = pairs.iter().find(|(_, s)| *s == 0b10_0010).unwrap().0;
    let gap = l_rival - l_best + MORE_FAULTS_CHI2;
    assert!(gap < AMBIGUITY_CHI2 && l_rival + l_best + MORE_FAULTS_CHI2 >= AMBIGUITY_CHI2, "{l_best} {l_rival}");
    let h = select(&ip(), ALL_ACCELS, &r, sigma, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2);
    assert_eq!((h.suspects, h.ambiguity), (0, Some((0b1, 0b10_0010))), "{pairs:?}");
}

/// Only a rival that needs more faulty sensors than the best pays MORE_FAULTS_CHI2: two
/// pairs are equally likely. 14σ and −10σ on sensors 1 and 4 with −1σ on sensor 2: the
/// pair 1+4 leaves 0.25 χ², the pair 2+5 4.0 — 3.75 behind, within 9: ambiguous. Charged
/// the price as if it needed one fault more (`>=` for `>`), it would be 9.75 behind and
/// 1+4 acted on (planted: this test fails).
#[test]
fn a_pair_pays_nothing_against_a_pair() {
    let sigma = 10.0 * icd::UG_MPS2;
    let (r, singles, pairs) = left(&[14.0, -1.0, 0.0, -10.0, 0.0, 0.0]);
    assert!(singles[0].0 > SEL[1], "no single explains it: {singles:?}");
    let (l_best, best) = pairs[0];
    assert_eq!(best, 0b1001);
    let l_rival = pairs.iter().find(|(_, s)| *s == 0b1_0010).unwrap().0;
    let gap = l_rival - l_best;
    assert!(gap < AMBIGUITY_CHI2 && gap + MORE_FAULTS_CHI2 >= AMBIGUITY_CHI2, "{pairs:?}");
    let h = select(&ip(), ALL_ACCELS, &r, sigma, &TH, &SEL, &Hypothesis::none(), AMBIGUITY_CHI2);
    assert_eq!((h.suspects, h.ambiguity), (0, Some((0b1001, 0b1_0010))), "{pairs:?}");
}
