//! The evidence's judgement rules (`evidence.rs`), each alone on a calibrator set up at the
//! state the rule decides in: where the baseline ends, when the evidence starts again, when
//! a finished attribution is judged again or ends an alarm, which reference and σ a
//! judgement takes, and how much more the best must beat its rivals by while the evidence
//! is young. The physics flights exercise all of them, but would show a broken rule only as
//! a worse flight, or not at all.

use super::*;
use attribution::{AMBIGUITY_CHI2, Hypothesis, MORE_FAULTS_CHI2, ResidualWindow};
use icd::frames::ALL_ACCELS;

fn ip(valid: SensorMask) -> SMatrix<f64, ACCELS, ACCELS> {
    icd::geometry::residual_projector(valid).unwrap()
}

/// The residual of `b` (an error per sensor) over `valid`.
fn residual(valid: SensorMask, b: [f64; ACCELS]) -> [f64; ACCELS] {
    let r = ip(valid) * nalgebra::SVector::<f64, ACCELS>::from_row_slice(&b);
    std::array::from_fn(|i| r[i])
}

/// 2 mg on sensor 1 over six sensors: χ² of thousands at any σ the scenario gives.
fn sensor_1_off() -> [f64; ACCELS] {
    residual(ALL_ACCELS, [2.0 * MG_MPS2, 0.0, 0.0, 0.0, 0.0, 0.0])
}

/// A calibrator whose baseline over `valid` is `frames` frames of `level` on every
/// sensor of it (zero elsewhere).
fn with_baseline(valid: SensorMask, frames: usize, level: f64) -> Calibrator {
    let mut cal = Calibrator::new(crate::tests::config(true));
    cal.baseline_set = valid;
    let r: [f64; ACCELS] = std::array::from_fn(|i| if valid & (1 << i) != 0 { level } else { 0.0 });
    for _ in 0..frames {
        cal.baseline.push(&r);
    }
    cal
}

fn window(r: [f64; ACCELS], frames: usize) -> ResidualWindow {
    let mut w = ResidualWindow::new(frames.max(1));
    for _ in 0..frames {
        w.push(&r);
    }
    w
}

/// What the test of a window against the baseline needs, each alone: five sensors or
/// more (four leave one parity dimension, judged by the weigher alone), a window, a
/// baseline of at least `min_fit_frames`, of the same sensor set. And the change is
/// over the set's own sensors, from the baseline's mean (not its sum with it).
#[test]
fn a_window_stands_off_the_baseline_only_where_the_test_means_something() {
    let cfg = crate::tests::config(true);
    let (six, five, four) = (icd::frames::ALL_ACCELS, icd::frames::ALL_ACCELS & !(1 << 5), 0b001111);
    let big = 5.0 * MG_MPS2;
    let full = cfg.attribution_frames;
    let off = |valid: SensorMask| window(std::array::from_fn(|i| if valid & (1 << i) != 0 { big } else { 0.0 }), 4000);
    assert!(with_baseline(six, full, 0.0).stands_off_the_baseline(six, &off(six), 20_000));
    assert!(with_baseline(five, full, 0.0).stands_off_the_baseline(five, &off(five), 20_000));
    assert!(!with_baseline(four, full, 0.0).stands_off_the_baseline(four, &off(four), 20_000), "four sensors");
    assert!(!with_baseline(six, full, 0.0).stands_off_the_baseline(six, &window([0.0; ACCELS], 0), 20_000), "no window");
    let min = cfg.min_fit_frames;
    assert!(with_baseline(six, min, 0.0).stands_off_the_baseline(six, &off(six), 20_000), "a baseline of min_fit_frames");
    assert!(!with_baseline(six, min - 1, 0.0).stands_off_the_baseline(six, &off(six), 20_000), "a baseline too short");
    assert!(!with_baseline(five, full, 0.0).stands_off_the_baseline(six, &off(six), 20_000), "a baseline of another set");
    // A sensor outside the set does not count, however far off; nor does a level the
    // baseline had already.
    let outside = window(std::array::from_fn(|i| if i == 5 { big } else { 0.0 }), 4000);
    assert!(!with_baseline(five, full, 0.0).stands_off_the_baseline(five, &outside, 20_000), "sensor 6 is out of the set");
    assert!(!with_baseline(six, full, big).stands_off_the_baseline(six, &off(six), 20_000), "no change from the baseline");
}

/// A calibrator with something to explain on six sensors: its evidence `frames` frames of
/// `r` over a fresh evidence set, `hypothesis` the judgement in force, no baseline.
fn explaining(r: [f64; ACCELS], frames: usize, hypothesis: Option<Hypothesis>) -> Calibrator {
    explaining_beside(Calibrator::new(crate::tests::config(true)), r, frames, hypothesis)
}

/// [`explaining`] on a calibrator set up beforehand (its baseline).
fn explaining_beside(cal: Calibrator, r: [f64; ACCELS], frames: usize, hypothesis: Option<Hypothesis>) -> Calibrator {
    explaining_over(cal, ALL_ACCELS, r, frames, hypothesis)
}

/// [`explaining_beside`] over the sensor set `set` (shared with the crate's other tests).
pub(crate) fn explaining_over(
    mut cal: Calibrator,
    set: SensorMask,
    r: [f64; ACCELS],
    frames: usize,
    hypothesis: Option<Hypothesis>,
) -> Calibrator {
    cal.evidence_set = set;
    for _ in 0..frames {
        cal.evidence.push(&r);
    }
    cal.hypothesis = hypothesis;
    cal
}

/// While nothing is to be explained the frames go through the recent window into the
/// baseline, which ends where the recent window begins: after frames 0..N the baseline holds
/// the first N − window and ends at seq N − window (its Δt to the evidence depends on it).
#[test]
fn the_baseline_ends_where_the_recent_window_begins() {
    let mut cal = Calibrator::new(crate::tests::config(true));
    let window = cal.cfg.window_frames;
    let n = window + 500;
    for seq in 0..n as u64 {
        cal.attribute(seq, seq * 2_500_000, ALL_ACCELS, &ip(ALL_ACCELS), &[0.0; ACCELS], false);
    }
    assert_eq!((cal.baseline.len(), cal.recent.len()), (500, window));
    assert_eq!(cal.baseline_end_seq, 500);
    assert!(!cal.alarm, "nothing stood off a zero baseline");
}

/// The evidence grows frame by frame over one sensor set and starts again, with no
/// judgement, when the set changes (the residuals of two sets are not one mean).
#[test]
fn the_evidence_starts_again_on_a_new_sensor_set() {
    let mut cal = explaining(sensor_1_off(), 0, None);
    for seq in 1..=10 {
        cal.attribute(seq, 0, ALL_ACCELS, &ip(ALL_ACCELS), &sensor_1_off(), true);
    }
    assert_eq!(cal.evidence.len(), 10, "the evidence grows over one set");
    cal.hypothesis = Some(Hypothesis::of(&ip(ALL_ACCELS), 0b1).unwrap());
    let five = ALL_ACCELS & !(1 << 5);
    cal.attribute(11, 0, five, &ip(five), &residual(five, [2.0 * MG_MPS2, 0.0, 0.0, 0.0, 0.0, 0.0]), true);
    assert_eq!((cal.evidence.len(), cal.evidence_set), (1, five));
    assert_eq!(cal.hypothesis, None, "the judgement on the old set is dropped");
}

/// A finished attribution (the evidence full) is judged again on a fresh window only if it
/// named no one, or held a single sensor ambiguous against a pair, and the residual still
/// stands off the baseline. A pair held against a pair, or a named sensor, is final. An
/// alarm the calibrator raised itself ends when the attribution found nothing and nothing
/// stands off; a named or an ambiguous attribution keeps it.
#[test]
fn a_finished_attribution_is_judged_again_only_when_it_named_no_one_or_a_single_against_a_pair() {
    let cfg = crate::tests::config(true);
    let full = cfg.attribution_frames;
    let ambiguous_single = Hypothesis::ambiguous(0b1, 0b110);
    let ambiguous_pairs = Hypothesis::ambiguous(0b11, 0b1100);
    let named = Hypothesis::of(&ip(ALL_ACCELS), 0b1).unwrap();
    // A calibrator whose full evidence is `r` against a zero baseline just before it, alarmed.
    let judged_on = |h: Hypothesis, r: [f64; ACCELS]| {
        let mut cal = explaining_beside(with_baseline(ALL_ACCELS, full, 0.0), r, full, Some(h));
        cal.baseline_end_seq = full as u64;
        cal.alarm = true;
        // Not on the judging grid: the fresh window is not judged on its first frame.
        let seq = 2 * full as u64 + 1;
        assert!(seq % cal.cfg.fit_every != 0);
        cal.attribute(seq, 0, ALL_ACCELS, &ip(ALL_ACCELS), &r, true);
        (cal.evidence.len(), cal.hypothesis, cal.alarm)
    };
    let off = sensor_1_off();
    let quiet = [0.0; ACCELS];
    assert_eq!(judged_on(ambiguous_single, off).0, 1, "a single held against a pair, still off: judged again");
    assert_eq!(judged_on(Hypothesis::none(), off).0, 1, "no one named, still off: judged again");
    assert_eq!(judged_on(ambiguous_pairs, off), (full, Some(ambiguous_pairs), true), "a pair against a pair is final");
    assert_eq!(judged_on(named, off), (full, Some(named), true), "a named sensor is final");
    assert_eq!(judged_on(Hypothesis::none(), quiet), (full, Some(Hypothesis::none()), false), "nothing found, nothing off: quiet again");
    assert_eq!(judged_on(ambiguous_single, quiet), (full, Some(ambiguous_single), true), "held, not off: the alarm stays");
    assert_eq!(judged_on(named, quiet), (full, Some(named), true), "named: the alarm stays");
}

/// The last frame that fills the evidence is not judged: the attribution is made on the
/// frames before it (`len < attribution_frames`), and the full evidence is judged again or
/// final by the rule above.
#[test]
fn the_frame_that_fills_the_evidence_is_not_judged() {
    let full = crate::tests::config(true).attribution_frames;
    let mut cal = explaining(sensor_1_off(), full - 1, Some(Hypothesis::none()));
    let seq = 100 * cal.cfg.fit_every;
    cal.attribute(seq, 0, ALL_ACCELS, &ip(ALL_ACCELS), &sensor_1_off(), true);
    assert_eq!(cal.evidence.len(), full);
    assert_eq!(cal.hypothesis, Some(Hypothesis::none()), "not judged on its last frame");
    // One frame earlier it is judged, and names sensor 1.
    let mut cal = explaining(sensor_1_off(), full - 2, Some(Hypothesis::none()));
    cal.attribute(seq, 0, ALL_ACCELS, &ip(ALL_ACCELS), &sensor_1_off(), true);
    assert_eq!(cal.hypothesis.map(|h| h.suspects), Some(0b1));
}

/// The evidence is judged against the baseline only when the baseline is of the same sensor
/// set and at least `min_fit_frames` long; otherwise against zero. Here the baseline holds
/// the evidence's own residual: judged against it nothing changed, against zero sensor 1 is
/// off. A baseline of five sensors, or one a frame too short, must leave sensor 1 named.
#[test]
fn the_evidence_takes_the_baseline_only_of_its_own_set_and_long_enough() {
    let cfg = crate::tests::config(true);
    let five = ALL_ACCELS & !(1 << 5);
    let judged = |baseline_set: SensorMask, baseline_frames: usize| {
        let mut cal = explaining(sensor_1_off(), cfg.min_fit_frames - 1, None);
        cal.baseline_set = baseline_set;
        for _ in 0..baseline_frames {
            cal.baseline.push(&sensor_1_off());
        }
        cal.baseline_end_seq = 0;
        let seq = 10 * cal.cfg.fit_every;
        cal.attribute(seq, 0, ALL_ACCELS, &ip(ALL_ACCELS), &sensor_1_off(), true);
        assert_eq!(cal.evidence.len(), cfg.min_fit_frames, "judged on min_fit_frames");
        cal.hypothesis.map(|h| h.suspects)
    };
    assert_eq!(judged(ALL_ACCELS, cfg.min_fit_frames), Some(0), "against its own baseline: no change");
    assert_eq!(judged(five, cfg.attribution_frames), Some(0b1), "a baseline of another set is not taken");
    assert_eq!(judged(ALL_ACCELS, cfg.min_fit_frames - 1), Some(0b1), "a baseline too short is not taken");
}

/// The σ a judgement takes. Against the baseline: σ_w²/n + σ_w²/b + σ_b²·min(2Δt/τ, 1) with Δt
/// from the baseline's centre (b/2 before its end) to the frame judged, the Gauss–Markov
/// bias's drift over Δt ≪ τ; without one: σ_w²/n + σ_b². The figures are chosen so that each
/// term differs (Δt = 3 000 frames against τ = 120 000: 5 % of σ_b²), and a Δt one frame off
/// changes σ² by 7·10⁻⁶ of itself, far above the 10⁻¹² asked.
#[test]
fn the_sigma_of_a_judgement_is_the_noise_of_the_change_it_judges() {
    let baseline = 4_000;
    let mut cal = with_baseline(ALL_ACCELS, baseline, 0.0);
    let (w, b, tau) = (cal.cfg.sigma_white_mps2, cal.cfg.sigma_bias_mps2, cal.cfg.bias_correlation_frames);
    assert_eq!(tau, 120_000.0, "τ 300 s at 400 Hz");
    cal.baseline_end_seq = 10_000;
    let (seq, n) = (10_999, 800.0);
    let dt = 1_000.0 + baseline as f64 / 2.0;
    let want = w * w / n + w * w / baseline as f64 + b * b * (2.0 * dt / tau);
    let got = cal.evidence_sigma(seq, n, true).powi(2);
    assert!((got / want - 1.0).abs() < 1e-12, "{got} against {want}");
    // Long after the baseline the drift is the whole bias instability.
    let got = cal.evidence_sigma(10_000 + 200_000, n, true).powi(2);
    let want = w * w / n + w * w / baseline as f64 + b * b;
    assert!((got / want - 1.0).abs() < 1e-12, "{got} against {want}");
    let got = cal.evidence_sigma(seq, n, false).powi(2);
    assert!((got / (w * w / n + b * b) - 1.0).abs() < 1e-12, "{got}");
}

/// While the evidence is young a judgement must beat its rivals by AMBIGUITY_CHI2 times the
/// share of the window still to come: a quarter of the window in, 36 χ². A single fault of
/// χ² 150 has its two neighbours as the nearest rival, 11 % of it plus MORE_FAULTS_CHI2
/// behind (about 23 χ²): a quarter in it is held ambiguous; with the whole window the same
/// mean names the sensor. (A margin of 9 + 4 or 9 / 4 would name it early.)
#[test]
fn young_evidence_must_beat_its_rivals_by_more() {
    let cfg = crate::tests::config(true);
    let quarter = cfg.attribution_frames / 4;
    assert!(quarter >= cfg.min_fit_frames);
    let sigma = |n: usize| (cfg.sigma_white_mps2.powi(2) / n as f64 + cfg.sigma_bias_mps2.powi(2)).sqrt();
    // χ² = b²·P_11/σ² = 150 with P_11 = 1/2 at the quarter's σ.
    let r = residual(ALL_ACCELS, [(300.0f64).sqrt() * sigma(quarter), 0.0, 0.0, 0.0, 0.0, 0.0]);
    let pairs = attribution::ranking(&ip(ALL_ACCELS), ALL_ACCELS, &r, sigma(quarter), 2);
    let nearest = pairs.iter().filter(|(_, s)| s & 1 == 0).map(|(l, _)| l + MORE_FAULTS_CHI2).fold(f64::INFINITY, f64::min);
    let young = (cfg.attribution_frames / quarter) as f64;
    assert!(nearest > AMBIGUITY_CHI2 + young && nearest < AMBIGUITY_CHI2 * young, "the nearest rival {nearest} χ² behind");
    let judged = |frames: usize| {
        let mut cal = explaining(r, frames - 1, None);
        cal.attribute(100 * cal.cfg.fit_every, 0, ALL_ACCELS, &ip(ALL_ACCELS), &r, true);
        cal.hypothesis.unwrap()
    };
    let early = judged(quarter);
    assert_eq!((early.suspects, early.ambiguity.map(|a| a.0)), (0, Some(0b1)), "a quarter in: held");
    assert_eq!(early.ambiguity.unwrap().1 & 1, 0, "against a pair without sensor 1");
    assert_eq!(judged(cfg.attribution_frames - 1).suspects, 0b1, "the whole window: named");
}
