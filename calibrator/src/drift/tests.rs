//! The drift model alone, on synthetic errors of the emulator's kind: six first-order
//! Gauss–Markov drifts and white noise, a fault on one sensor (`sensor-emulator/src/imu.rs`).

use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

const UG: f64 = icd::UG_MPS2;
/// The GTO scenario's sensors: 20 µg/√Hz, 10 µg over 300 s.
const RATE_HZ: f64 = 100.0;
const SIGMA_BIAS: f64 = 10.0 * UG;
const TAU_S: f64 = 300.0;

fn sigma_white() -> f64 {
    20.0 * UG * RATE_HZ.sqrt()
}

fn model() -> DriftModel {
    DriftModel::new(sigma_white(), SIGMA_BIAS, TAU_S * RATE_HZ, RATE_HZ, 50.0 * icd::MG_MPS2, PRIOR_C1)
}

/// Errors of the six sensors, frame by frame: drifts from their stationary law and white
/// noise (a fault is added by the test). Shared with the calibrator's own drift tests.
pub(crate) struct Errors {
    rng: ChaCha8Rng,
    drift: [f64; ACCELS],
    phi: f64,
    sigma_white_mps2: f64,
    sigma_bias_mps2: f64,
    /// The six sensors' residual projector (built once: in the dev profile it costs more
    /// than the model's whole frame).
    projector: SMatrix<f64, ACCELS, ACCELS>,
}

impl Errors {
    /// This module's sensors (the GTO scenario's, at 100 Hz).
    fn new(seed: u64) -> Errors {
        Errors::of(seed, sigma_white(), SIGMA_BIAS, TAU_S * RATE_HZ)
    }

    /// Sensors of white noise `sigma_white_mps2` per sample and bias instability
    /// `sigma_bias_mps2` over `correlation_frames`.
    pub(crate) fn of(seed: u64, sigma_white_mps2: f64, sigma_bias_mps2: f64, correlation_frames: f64) -> Errors {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let drift = std::array::from_fn(|_| sigma_bias_mps2 * normal(&mut rng));
        let projector = icd::geometry::residual_projector(icd::frames::ALL_ACCELS).unwrap();
        Errors { rng, drift, phi: (-1.0 / correlation_frames).exp(), sigma_white_mps2, sigma_bias_mps2, projector }
    }

    /// The ground-referenced residual of errors `e`, as the calibrator hands it over.
    pub(crate) fn residual(&self, e: &[f64; ACCELS]) -> [f64; ACCELS] {
        let r = self.projector * SVector::<f64, ACCELS>::from_row_slice(e);
        std::array::from_fn(|i| r[i])
    }

    /// The next frame's errors; the drifts alone in `.1`.
    pub(crate) fn next(&mut self) -> ([f64; ACCELS], [f64; ACCELS]) {
        let drift = self.drift;
        let out = std::array::from_fn(|i| drift[i] + self.sigma_white_mps2 * normal(&mut self.rng));
        let drive = self.sigma_bias_mps2 * (1.0 - self.phi * self.phi).sqrt();
        for d in &mut self.drift {
            *d = self.phi * *d + drive * normal(&mut self.rng);
        }
        (out, drift)
    }
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// The drift's gain is that of its steady state: the prior variance M solves
/// M = φ²·M·R/(M + R) + Q, i.e. M² + M·(R(1 − φ²) − Q) − Q·R = 0, whose positive root is
/// taken here in closed form — independently of the iteration the model runs.
#[test]
fn the_drift_filter_runs_at_the_steady_state_of_its_riccati_equation() {
    let m = model();
    let (q, r, phi) = (m.drive[(0, 0)], m.r, m.phi);
    let b = r * (1.0 - phi * phi) - q;
    let closed = (-b + (b * b + 4.0 * q * r).sqrt()) / 2.0;
    assert!((m.prior_var - closed).abs() <= 1e-9 * closed, "{} vs {closed}", m.prior_var);
    assert!((m.gain - closed / (closed + r)).abs() <= 1e-9 * m.gain);
    assert!((q - SIGMA_BIAS.powi(2) * (1.0 - phi * phi)).abs() <= 1e-12 * q, "the stationary variance is σ²");
    assert!((m.v.transpose() * m.v - SMatrix::<f64, 3, 3>::identity()).norm() < 1e-12, "an orthonormal parity basis");
    let p = icd::geometry::residual_projector(icd::frames::ALL_ACCELS).unwrap();
    assert!((m.v * m.v.transpose() - p).norm() < 1e-12, "spanning the parity space");
}

/// The onset is back-dated to the step: 1 mg on sensor 3 from frame 1500 of 2000 kept.
/// Along the sensor's parity direction the noise of one frame is σ_w/|h|, |h|² = P_ii = ½:
/// 200 µg·√2 = 283 µg at 100 Hz against a 1-mg step, so each frame the split moves off the
/// step costs about b²/(2σ²) ≈ 6 of log-likelihood; 5 frames off is e⁻³⁰ unlikely. A step
/// older than the ring has no onset in it.
#[test]
fn the_onset_is_back_dated_to_the_step_and_not_found_past_the_ring() {
    let mut m = model();
    let mut e = Errors::new(3);
    let onset = 2500;
    for seq in 0..3000u64 {
        let (mut x, _) = e.next();
        if seq >= onset {
            x[2] += icd::MG_MPS2;
        }
        m.push(seq, &e.residual(&x), &[20.0; ACCELS]);
    }
    assert_eq!(m.ring.len(), m.ring_frames, "20 s at 100 Hz kept");
    assert!(m.follow(2));
    let (sensor, _, _, found) = m.fault().unwrap();
    assert_eq!(sensor, 2);
    assert!(found.abs_diff(onset) <= 5, "found {found}, onset {onset}");
    // The same step, but begun before the ring's first frame.
    let mut m = model();
    for seq in 0..3000u64 {
        let (mut x, _) = e.next();
        x[2] += icd::MG_MPS2;
        m.push(seq, &e.residual(&x), &[20.0; ACCELS]);
    }
    assert!(!m.follow(2), "no onset in the ring");
    assert!(m.fault().is_none());
}

/// What the model is for: a fault told from the drift. Twelve flights of a 1-mg bias
/// (a sensor each in turn), followed from 2 s after the onset as the calibrator's evidence
/// would name it, 100 s on. The estimate at the input ends within 4 σ of its own
/// posterior in every flight, that σ under the residual of the moment's, and its error over the twelve is less than two thirds of
/// that of an estimate from the residual of the moment (the mean of 2·(P e)_k over the
/// last 10 s: the fault plus the drift's parity component, what a correction from the
/// residual alone takes in, σ ≈ 2·σ_b·√P_kk = 14 µg). A filter started where the sensor is
/// named instead of at the onset keeps the first 2 s of fault in its drift and fails both.
#[test]
fn a_followed_bias_is_told_from_the_drift() {
    let (onset, named, end) = (3000u64, 3200u64, 13_200u64);
    let input = 20.0;
    let (mut kalman, mut instantaneous) = (0.0, 0.0);
    for seed in 0..12u64 {
        let k = (seed % 6) as usize;
        let mut m = model();
        let mut e = Errors::new(100 + seed);
        let mut recent = std::collections::VecDeque::new();
        for seq in 0..end {
            let (mut x, _) = e.next();
            if seq >= onset {
                x[k] += icd::MG_MPS2;
            }
            let r = e.residual(&x);
            m.push(seq, &r, &[input; ACCELS]);
            if seq == named {
                assert!(m.follow(k), "seed {seed}");
            }
            recent.push_back(2.0 * r[k]);
            if recent.len() > 1000 {
                recent.pop_front();
            }
        }
        let f = m.fault.as_ref().unwrap();
        let at_input = f.x[3] + f.x[4] * input;
        let sigma = m.sigma_at(input).unwrap();
        // The posterior knows it is better than the residual of the moment (below).
        assert!(sigma < 2.0 * SIGMA_BIAS * 0.5f64.sqrt(), "seed {seed}: σ {:.1} µg", sigma / UG);
        let err = at_input - icd::MG_MPS2;
        assert!(err.abs() <= 4.0 * sigma, "seed {seed}: {:.1} µg off, σ {:.1} µg", err / UG, sigma / UG);
        kalman += err * err;
        let window = recent.iter().sum::<f64>() / recent.len() as f64 - icd::MG_MPS2;
        instantaneous += window * window;
    }
    let (kalman, instantaneous) = ((kalman / 12.0).sqrt(), (instantaneous / 12.0).sqrt());
    assert!(kalman < instantaneous * 2.0 / 3.0, "rms {:.1} µg against {:.1} µg", kalman / UG, instantaneous / UG);
}

/// The ring is of consecutive frames: a gap empties it, and so does a reset (with the
/// fault followed).
#[test]
fn a_gap_or_a_reset_starts_the_ring_again() {
    let mut m = model();
    for seq in 0..100 {
        m.push(seq, &[0.0; ACCELS], &[0.0; ACCELS]);
    }
    m.push(200, &[0.0; ACCELS], &[0.0; ACCELS]);
    assert_eq!(m.ring.len(), 1);
    m.reset();
    assert!(m.ring.is_empty() && m.fault().is_none());
}

/// Feeds the model `n` noiseless frames from `seq0`: `b` on `sensor` from the `step`-th on,
/// at input `input`.
fn clean(m: &mut DriftModel, seq0: u64, n: usize, sensor: usize, b: f64, step: usize) {
    let e = Errors::new(0);
    for k in 0..n {
        let mut x = [0.0; ACCELS];
        if k >= step {
            x[sensor] = b;
        }
        m.push(seq0 + k as u64, &e.residual(&x), &[20.0; ACCELS]);
    }
}

/// Along the sensor's parity direction a clean step of b is 0 then exactly b (h·Vᵀ·P·e =
/// |h|²·b for e = b on that sensor), and the maximum-likelihood split of a clean step is
/// the step itself: the onset is its very frame, wherever it lies in the ring from a tenth
/// of it (200 frames at 100 Hz) to the ring's last frame. A residual with no change in it
/// has no onset, and neither has a ring of under two tenths (4 s, the shortest that has a
/// tenth either side of a split in its middle).
#[test]
fn a_clean_step_is_dated_to_its_frame() {
    let min = model().ring_frames / 10;
    for step in [min, 777, 1999] {
        let mut m = model();
        clean(&mut m, 5000, 2000, 2, 100.0 * UG, step);
        assert!(m.follow(2), "step at {step}");
        assert_eq!(m.fault().unwrap().3, 5000 + step as u64, "step at {step}");
    }
    let mut m = model();
    clean(&mut m, 5000, 2000, 2, 100.0 * UG, min - 1);
    assert!(!m.follow(2), "a change in the ring's first tenth is taken for one older than it");
    let mut m = model();
    clean(&mut m, 5000, 2000, 2, 0.0, 0);
    assert!(!m.follow(2), "no change, no onset");
    for (n, found) in [(2 * min - 1, false), (2 * min, true)] {
        let mut m = model();
        clean(&mut m, 5000, n, 2, 100.0 * UG, min + 50);
        assert_eq!(m.follow(2), found, "a ring of {n} frames, 4 s = {}", 2 * min);
    }
}

/// The drift filter's update is d ← φ·d + g·(z − φ·d), each frame's prediction φ·d kept in
/// the ring: on a constant z it settles on d* = g·z / (1 − φ·(1 − g)). A correlation of
/// ten frames (φ = 0.905) tells φ from 1/φ and from 1.
#[test]
fn the_drift_filter_predicts_by_its_decay_and_settles_on_its_fixed_point() {
    let mut m = DriftModel::new(sigma_white(), SIGMA_BIAS, 10.0, RATE_HZ, 50.0 * icd::MG_MPS2, PRIOR_C1);
    let e = [300.0 * UG, -100.0 * UG, 0.0, 50.0 * UG, 0.0, 0.0];
    let r = Errors::new(0).residual(&e);
    for seq in 0..500 {
        m.push(seq, &r, &[0.0; ACCELS]);
    }
    let z = m.v.transpose() * SVector::<f64, ACCELS>::from_row_slice(&r);
    let (phi, g) = ((-0.1f64).exp(), m.gain);
    let fixed = z * (g / (1.0 - phi * (1.0 - g)));
    assert!((m.drift - fixed).norm() <= 1e-9 * fixed.norm(), "{:?} vs {:?}", m.drift, fixed);
    let last = m.ring.back().unwrap();
    assert!((last.drift_prior - fixed * phi).norm() <= 1e-9 * fixed.norm(), "the prediction before the last frame");
}

/// Following is kept on its sensor — named again 25 s on, its onset long out of the ring,
/// the filter goes on from where it began — and is left when the evidence names another
/// sensor or none.
#[test]
fn a_followed_sensor_is_kept_until_the_evidence_names_another_or_none() {
    let mut m = model();
    clean(&mut m, 0, 2000, 2, 100.0 * UG, 1000);
    assert!(m.follow(2));
    clean(&mut m, 2000, 2500, 2, 100.0 * UG, 0);
    assert!(m.follow(2), "still followed");
    assert_eq!(m.fault().unwrap().3, 1000, "from its onset");
    // Sensor 5's residual is level over the ring (whether an onset is found in its rounding
    // is not the point): sensor 3 is no longer followed.
    m.follow(4);
    assert!(m.fault().is_none_or(|f| f.0 == 4), "{:?}", m.fault());
    let mut m = model();
    clean(&mut m, 0, 2000, 2, 100.0 * UG, 1000);
    assert!(m.follow(2));
    m.unfollow();
    assert!(m.fault().is_none());
}

/// The correction the calibrator takes, of the fault's most probable kind. A 1-mg bias
/// under an input swinging ± 2 m/s² (a 0.5-s period) about 18 m/s², then about 20, is a
/// bias: c1 exactly 0 and c0 the posterior's given c1 = 0, within 4 σ of its truth. A scale
/// error of 1 000 ppm with the input swept from 5 to 30 m/s² over 60 s is a scale error:
/// c0 exactly 0 and c1 the posterior's given c0 = 0, within 4 σ of the truth (σ_c1 ≈
/// σ_y / (√N·σ_m) = 283 µg / (√6000·7.2 m/s²) ≈ 5 ppm, against 1 000).
#[test]
fn a_bias_is_corrected_as_a_bias_and_a_swept_scale_error_as_a_scale_error() {
    let mut m = model();
    let mut e = Errors::new(21);
    for seq in 0..4000u64 {
        let (mut x, _) = e.next();
        if seq >= 2500 {
            x[4] += icd::MG_MPS2;
        }
        let level = if seq < 3900 { 18.0 } else { 20.0 };
        let input = level + 2.0 * (2.0 * std::f64::consts::PI * (seq + 1) as f64 / 50.0).cos();
        m.push(seq, &e.residual(&x), &[input; ACCELS]);
        if seq == 2700 {
            assert!(m.follow(4));
        }
    }
    let f = m.fault.as_ref().unwrap();
    let kinds = fault_kinds(f, m.prior_c0_mps2, m.prior_c1);
    assert!((kinds.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{kinds:?}");
    assert!(kinds.weights[0] > 0.99, "a bias: {kinds:?}");
    let (p00, p11, p01) = (f.p[(3, 3)], f.p[(4, 4)], f.p[(3, 4)]);
    let (sensor, c0, c1) = m.correction().unwrap();
    assert_eq!((sensor, c1), (4, 0.0));
    assert!((c0 - (f.x[3] - p01 / p11 * f.x[4])).abs() <= 1e-12 * c0.abs(), "c0 given c1 = 0: {c0}");
    let sd = (p00 - p01 * p01 / p11).sqrt();
    assert!((c0 - icd::MG_MPS2).abs() <= 4.0 * sd, "c0 {} µg off, σ {} µg", (c0 - icd::MG_MPS2) / UG, sd / UG);

    let mut m = model();
    let mut e = Errors::new(22);
    let (onset, end) = (2500u64, 8500u64);
    let input = |seq: u64| 5.0 + 25.0 * seq.saturating_sub(onset) as f64 / (end - onset) as f64;
    for seq in 0..end {
        let (mut x, _) = e.next();
        if seq >= onset {
            x[1] += 1e-3 * input(seq);
        }
        m.push(seq, &e.residual(&x), &[input(seq); ACCELS]);
        if seq == onset + 200 {
            assert!(m.follow(1));
        }
    }
    let f = m.fault.as_ref().unwrap();
    let kinds = fault_kinds(f, m.prior_c0_mps2, m.prior_c1);
    assert!(kinds.weights[1] > 0.99, "a scale error: {kinds:?}");
    let (p00, p11, p01) = (f.p[(3, 3)], f.p[(4, 4)], f.p[(3, 4)]);
    let (sensor, c0, c1) = m.correction().unwrap();
    assert_eq!((sensor, c0), (1, 0.0));
    assert!((c1 - (f.x[4] - p01 / p00 * f.x[3])).abs() <= 1e-12 * c1.abs(), "c1 given c0 = 0: {c1}");
    let sd = (p11 - p01 * p01 / p00).sqrt();
    assert!((c1 - 1e-3).abs() <= 4.0 * sd, "c1 {c1}, σ {sd}");
}

/// Both at once, the correction extrapolates c0 + c1·m along the line the data leave; as
/// its kind it is the posterior given the other coefficient 0. On a GTO-like ramp (10 m/s²
/// rising 0.026 m/s² per s), 120 s after the onset, 40 flights of a 1-mg bias and 40 of a
/// 1 000-ppm scale error, at the input of the moment: the corrections' rms error is under
/// 0.85 of both-at-once's on the same flights (measured 0.67 for the bias, 0.77 for the
/// scale error; 1 if the correction were both at once), and within 1.3 of the kind's own
/// rms posterior σ (measured 1.04, 1.02; the rms of 40 normal draws is within 11 % of σ
/// at 1 sd: 1.3 is 2.7 sd).
#[test]
fn a_fault_is_corrected_as_its_kind_not_as_both_at_once() {
    let ramp = |seq: u64| 10.0 + 0.026 * seq as f64 / RATE_HZ;
    let onset = (60.0 * RATE_HZ) as u64;
    let end = onset + (120.0 * RATE_HZ) as u64;
    for scale in [false, true] {
        let (mut kind_err2, mut both_err2, mut kind_var) = (0.0, 0.0, 0.0);
        let flights = 40;
        for seed in 0..flights {
            let mut m = model();
            let mut e = Errors::new(1000 + seed);
            for seq in 0..=end {
                let (mut x, _) = e.next();
                if seq >= onset {
                    x[2] += if scale { 1e-3 * ramp(seq) } else { icd::MG_MPS2 };
                }
                m.push(seq, &e.residual(&x), &[ramp(seq); ACCELS]);
                if seq == onset + RATE_HZ as u64 {
                    assert!(m.follow(2), "seed {seed}");
                }
            }
            let input = ramp(end);
            let truth = if scale { 1e-3 * input } else { icd::MG_MPS2 };
            let (_, c0, c1) = m.correction().unwrap();
            kind_err2 += (c0 + c1 * input - truth).powi(2);
            let f = m.fault.as_ref().unwrap();
            both_err2 += (f.x[3] + f.x[4] * input - truth).powi(2);
            let (p00, p11, p01) = (f.p[(3, 3)], f.p[(4, 4)], f.p[(3, 4)]);
            kind_var += if scale { (p11 - p01 * p01 / p00) * input * input } else { p00 - p01 * p01 / p11 };
        }
        let rms = |x: f64| (x / flights as f64).sqrt() / UG;
        let (kind, both, sd) = (rms(kind_err2), rms(both_err2), rms(kind_var));
        let what = if scale { "scale" } else { "bias" };
        assert!(kind <= 0.85 * both, "{what}: rms {kind} µg as its kind, {both} µg both at once");
        assert!(kind <= 1.3 * sd, "{what}: rms {kind} µg against σ {sd} µg");
    }
}

/// A fault older than the ring is not followed: the frames before any split hold it (the
/// drift has drawn in only part of it), so the split is no onset. A 1-mg bias 25 s before
/// the sensor is named, with a 20-s ring: not followed, and not looked for again on it.
#[test]
fn a_fault_older_than_the_ring_is_not_followed() {
    let mut m = model();
    let mut e = Errors::new(31);
    let onset = 3000u64;
    let named = onset + (25.0 * RATE_HZ) as u64;
    for seq in 0..named {
        let (mut x, _) = e.next();
        if seq >= onset {
            x[3] += icd::MG_MPS2;
        }
        m.push(seq, &e.residual(&x), &[15.0; ACCELS]);
    }
    assert!(!m.follow(3));
    assert!(m.fault().is_none() && m.no_onset == Some(3));
}

/// The onset check's statistic — the mean innovation before the split along the sensor,
/// over its σ — is a unit normal on frames free of any fault: over 200 rings of drift and
/// white noise its second moment is within 0.7–1.3 of 1 (the sample variance of 200 normal
/// draws has sd √(2/200) = 0.1: 3 sd), and a clean ring is taken (|z| ≤ 4). After 150 s:
/// the drift filter starts from zero at its steady-state gain, ~25 s to close on the drift
/// (gain M/(M + R) ≈ 4e-4 a frame at 100 Hz); 30 s in, the transient made E[z²] 1.7.
#[test]
fn the_onset_check_is_a_unit_normal_on_frames_free_of_the_fault() {
    let h = model().v.row(0).transpose();
    let hh = h.norm_squared();
    let mut second_moment = 0.0;
    let rings = 200;
    for seed in 0..rings {
        let mut m = model();
        let mut e = Errors::new(5000 + seed);
        for seq in 0..(150.0 * RATE_HZ) as u64 {
            let (x, _) = e.next();
            m.push(seq, &e.residual(&x), &[15.0; ACCELS]);
        }
        let at = m.ring.len() / 2;
        let z = m.onset_z(&h, hh, at);
        assert!(m.clean_before(&h, hh, at) == (z.abs() <= CLEAN_SIGMAS));
        second_moment += z * z;
    }
    let second_moment = second_moment / rings as f64;
    assert!((0.7..=1.3).contains(&second_moment), "E[z²] = {second_moment}");
}

/// Each kind's weight is its prior times its Savage–Dickey ratio — the posterior density of
/// the coefficient it fixes, at 0, over the prior density there — normalized; the
/// estimates are the posterior conditioned on the kind. A posterior set by hand (c0 = 3 σ
/// of its own, c1 = 1 σ, correlated −0.5) against Gaussian densities written out here.
#[test]
fn the_kinds_are_weighed_by_their_savage_dickey_ratios() {
    let density = |x: f64, mean: f64, var: f64| (-(x - mean).powi(2) / (2.0 * var)).exp() / (2.0 * std::f64::consts::PI * var).sqrt();
    let (prior_c0, prior_c1) = (50.0 * icd::MG_MPS2, PRIOR_C1);
    let (s0, s1) = (30.0 * UG, 40e-6);
    let mut p = Cov::identity() * 1e-12;
    p[(3, 3)] = s0 * s0;
    p[(4, 4)] = s1 * s1;
    p[(3, 4)] = -0.5 * s0 * s1;
    p[(4, 3)] = p[(3, 4)];
    let f = FaultFilter { sensor: 0, onset_seq: 0, x: State::new(0.0, 0.0, 0.0, 3.0 * s0, s1), p };
    let kinds = fault_kinds(&f, prior_c0, prior_c1);
    let bias = KIND_PRIORS[0] * density(0.0, s1, s1 * s1) / density(0.0, 0.0, prior_c1 * prior_c1);
    let scale = KIND_PRIORS[1] * density(0.0, 3.0 * s0, s0 * s0) / density(0.0, 0.0, prior_c0 * prior_c0);
    let total = bias + scale + KIND_PRIORS[2];
    for (k, w) in [bias, scale, KIND_PRIORS[2]].iter().enumerate() {
        assert!((kinds.weights[k] - w / total).abs() <= 1e-9, "kind {k}: {:?} against {}", kinds.weights, w / total);
    }
    let (c0, c1) = (3.0 * s0, s1);
    assert_eq!(kinds.estimates[0], (c0 - p[(3, 4)] / p[(4, 4)] * c1, 0.0));
    assert_eq!(kinds.estimates[1], (0.0, c1 - p[(3, 4)] / p[(3, 3)] * c0));
    assert_eq!(kinds.estimates[2], (c0, c1));
    assert_eq!(kinds.correction(), kinds.estimates[(0..3).max_by(|&a, &b| kinds.weights[a].total_cmp(&kinds.weights[b])).unwrap()]);
}
