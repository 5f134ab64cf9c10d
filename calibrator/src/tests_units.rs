//! The calibrator's units, its correction polynomial, its restart and its admission of
//! samples: each pinned exactly (the flights of `supervisor/tests/physics.rs` would show a
//! wrong unit only as a worse flight, not as this).

use super::*;
use crate::tests_evidence::explaining_over;
use icd::geometry::hexad_h;

/// Every figure of the scenario reaches the calibrator in SI units and frames, each with a
/// value of its own so that no two can be confused: 37 µg, 61 mg, 3 100 ppm, 7 s of window
/// at 200 Hz = 1 400 frames, 1.5 s = 300, 90 s = 18 000, 20 s = 4 000, a quarter second =
/// 50 frames, 25 µg/√Hz → σ = 25 µg·√200 in a sample (its √2 against the other five), the
/// bias instability 12 µg over 240 s = 48 000 frames.
#[test]
fn the_scenario_reaches_the_calibrator_in_si_units_and_frames() {
    let text = "name = \"u\"\nprofile = \"static\"\nrate_hz = 200\n\
                [sensors]\naccel_noise_ug_rthz = 25.0\naccel_bias_instability_ug = 12.0\naccel_bias_correlation_s = 240.0\n\
                [calibration]\ndead_band_ug = 37.0\nisolation_limit_mg = 61.0\nisolation_limit_ppm = 3100.0\nwindow_s = 7.0\n\
                min_fit_s = 1.5\nscale_memory_s = 90.0\nattribution_window_s = 20.0\nlms_taps = 9\nlms_step = 0.07\n\
                update_latency_frames = 77\n\
                [fdi]\nfalse_alarm_probability = 1e-5\n";
    let s = Scenario::parse(text, "units").unwrap();
    let c = CalibratorConfig::from_scenario(&s);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    assert!(close(c.dead_band_mps2, 37.0 * UG_MPS2), "{}", c.dead_band_mps2);
    assert!(close(c.isolation_c0_mps2, 61.0 * MG_MPS2), "{}", c.isolation_c0_mps2);
    assert!(close(c.isolation_c1, 3100e-6), "{}", c.isolation_c1);
    assert_eq!((c.window_frames, c.min_fit_frames, c.attribution_frames), (1400, 300, 4000));
    assert!(close(c.scale_memory_frames, 18_000.0), "{}", c.scale_memory_frames);
    assert_eq!((c.fit_every, c.lms_taps, c.latency_frames), (50, 9, 77));
    assert!(close(c.lms_step, 0.07));
    let white = 25.0 * UG_MPS2 * 200f64.sqrt();
    assert!(close(c.sigma_white_mps2, white), "{}", c.sigma_white_mps2);
    assert!(close(c.sigma_error_mps2, white * 2f64.sqrt()), "{}", c.sigma_error_mps2);
    assert!(close(c.sigma_bias_mps2, 12.0 * UG_MPS2), "{}", c.sigma_bias_mps2);
    assert!(close(c.bias_correlation_frames, 48_000.0), "{}", c.bias_correlation_frames);
    assert!(close(c.false_alarm_probability, 1e-5));
    assert!(c.enabled, "the proposed scheme is the default");
}

/// The correction a set adds back at input m is c0 + c1·m + c2·m², each term its own.
#[test]
fn a_correction_is_its_polynomial_at_the_input() {
    let mut k = Corrections::default();
    k.dc0_mps2[4] = 0.003;
    k.dc1[4] = 2e-4;
    k.dc2_per_mps2[4] = 5e-6;
    for m in [-30.0, -1.0, 0.0, 2.0, 40.0] {
        let want = 0.003 + 2e-4 * m + 5e-6 * m * m;
        assert!((k.at(4, m) - want).abs() < 1e-15, "at {m}: {} vs {want}", k.at(4, m));
        assert_eq!(k.at(3, m), 0.0, "another sensor's set is its own");
    }
}

/// A restarted calibrator takes its totals, version and condemned sensors from the last
/// update decided that carried a decision (a correction, or a condemnation alone), not
/// from a bare watermark, and keeps every version's corrections.
#[test]
fn a_restarted_calibrator_takes_up_the_last_decision_not_a_watermark() {
    let mut corrected = CoeffUpdate { version: 1, sensors: 1 << 2, effective_seq: 500, watermark_seq: 400, ..Default::default() };
    corrected.dc0_mps2[2] = 0.004;
    let watermark = CoeffUpdate { watermark_seq: 900, ..Default::default() };
    let mut condemned = CoeffUpdate { version: 2, condemn: 1 << 5, effective_seq: 1300, watermark_seq: 1200, ..Default::default() };
    condemned.dc0_mps2[2] = 0.004;
    let cal = Calibrator::new(proposed()).resumed(2000, &[corrected, watermark, condemned], 2100);
    assert_eq!(cal.corrections().dc0_mps2[2], 0.004);
    assert_eq!((cal.version, cal.condemned), (2, 1 << 5));
    assert_eq!(cal.history.iter().map(|(v, _)| *v).collect::<Vec<_>>(), [0, 1, 2], "version 0 (none), then each decision");
    assert_eq!((cal.next_seq(), cal.watermark_sent), (2000, 2000));
    // A bare watermark alone is no decision: nothing taken up.
    let cal = Calibrator::new(proposed()).resumed(10, &[watermark], 900);
    assert_eq!((cal.version, cal.condemned, cal.history.len()), (0, 0, 1));
}

/// A compensated sample out of range is taken out of the pair's sensors (with one
/// `bad_frame` naming it), while a sample already left out by the compensator is not
/// judged again.
#[test]
fn an_implausible_sample_leaves_its_sensor_out_with_one_event() {
    let mut cal = Calibrator::new(proposed());
    let mut c = CompFrame { seq: 0, valid: icd::frames::ALL_ACCELS, ..Default::default() };
    c.accel_mps2[3] = 1e9;
    let e = EstFrame { seq: 0, ..Default::default() };
    let mut events = Vec::new();
    let (admitted, usable) = cal.admit(&c, &e, &mut events).unwrap();
    assert_eq!(admitted.valid, icd::frames::ALL_ACCELS & !(1 << 3));
    assert!(usable, "the estimate itself is fine");
    assert_eq!(events.len(), 1);
    assert_eq!((events[0].value, events[0].value2), (1e9, BadFrameCause::AccelSample as u32 as f64));
    // Left out by the compensator already (its bit clear): not judged, no event.
    let mut cal = Calibrator::new(proposed());
    let c = CompFrame { valid: icd::frames::ALL_ACCELS & !(1 << 3), ..c };
    let mut events = Vec::new();
    let (admitted, _) = cal.admit(&c, &e, &mut events).unwrap();
    assert_eq!(admitted.valid, c.valid);
    assert!(events.is_empty(), "{events:?}");
}

fn proposed() -> CalibratorConfig {
    crate::tests::config(true)
}

/// A restarted calibrator whose last decision (version 1) corrected sensor 3 by 4 mg.
fn sensor_3_corrected_by_4_mg() -> Calibrator {
    let mut u = CoeffUpdate { version: 1, sensors: 1 << 2, effective_seq: 0, ..Default::default() };
    u.dc0_mps2[2] = 4.0 * MG_MPS2;
    Calibrator::new(proposed()).resumed(0, &[u], 0)
}

/// One `bad_frame` per episode: a second bad pair in a row raises none, a good pair ends
/// the episode, and the next bad one — an estimate out of range this time — raises one
/// again, naming the specific force, and that pair may not feed the fits.
#[test]
fn a_bad_pair_is_said_once_per_episode_and_a_bad_estimate_feeds_no_fit() {
    let mut cal = Calibrator::new(proposed());
    let good = CompFrame { valid: icd::frames::ALL_ACCELS, ..Default::default() };
    let mut bad_sample = good;
    bad_sample.accel_mps2[0] = f64::NAN;
    let e = EstFrame::default();
    let bad_estimate = EstFrame { f_body_mps2: [1e9, 0.0, 0.0], ..e };
    let mut events = Vec::new();
    let mut usable = Vec::new();
    for (c, e) in [(bad_sample, e), (bad_sample, e), (good, e), (good, bad_estimate), (good, e)] {
        usable.push(cal.admit(&c, &e, &mut events).unwrap().1);
    }
    let causes: Vec<f64> = events.iter().map(|e| e.value2).collect();
    assert_eq!(causes, [BadFrameCause::AccelSample as u32 as f64, BadFrameCause::SpecificForce as u32 as f64], "{events:?}");
    assert_eq!(events[1].value, 1e9);
    assert_eq!(usable, [true, true, true, false, true]);
}

/// An estimate whose compensated frame never came is left out, not paired with the next
/// frame (here it is out of range: paired with frame 3 it would raise a `bad_frame`).
#[test]
fn an_estimate_without_its_frame_is_dropped_not_paired_with_the_next() {
    let mut cal = Calibrator::new(proposed());
    for seq in [0, 1, 3] {
        cal.push_comp(&CompFrame { seq, valid: icd::frames::ALL_ACCELS, ..Default::default() });
    }
    for seq in 0..4 {
        let f = if seq == 2 { 1e9 } else { 0.0 };
        cal.push_est(&EstFrame { seq, f_body_mps2: [f, 0.0, 0.0], ..Default::default() });
    }
    let mut events = Vec::new();
    cal.drain(&mut Vec::new(), &mut events);
    assert_eq!((cal.frames_done(), cal.next_seq()), (3, 4));
    assert!(events.is_empty(), "{events:?}");
}

/// Estimates out of range feed no fit, so a steady 10 mg on a suspect over 2.5 s (one
/// second suffices with good estimates) decides nothing.
#[test]
fn pairs_with_unusable_estimates_decide_nothing() {
    let mut cal = Calibrator::new(proposed());
    let h = hexad_h();
    let mut out = Vec::new();
    for seq in 0..1000 {
        let mut accel: [f64; ACCELS] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
        accel[2] += 10.0 * MG_MPS2;
        cal.push_comp(&CompFrame { seq, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() });
        let mut e = EstFrame { seq, f_body_mps2: [20.0, 0.0, f64::INFINITY], suspects: 1 << 2, ..Default::default() };
        e.fault_estimate_mps2[2] = 10.0 * MG_MPS2;
        cal.push_est(&e);
    }
    cal.drain(&mut out, &mut Vec::new());
    assert!(out.iter().all(|u| !u.is_decision()), "{out:?}");
    assert!(cal.tracks.iter().all(|t| t.fit.is_empty()));
}

/// Three usable sensors leave no parity to attribute on: the fits take the weigher's
/// estimate of its suspect, taken back to the ground calibration — the estimate (1 mg)
/// plus the correction in force for the frame's set (4 mg): 5 mg, at the input.
#[test]
fn with_no_parity_the_fits_take_the_weighers_estimate_back_to_the_ground_calibration() {
    let mut cal = sensor_3_corrected_by_4_mg();
    let f = [20.0, 3.0, -1.0];
    for seq in 0..200 {
        cal.push_comp(&CompFrame { seq, coeff_version: 1, valid: 0b000111, ..Default::default() });
        let mut e = EstFrame { seq, f_body_mps2: f, suspects: 1 << 2, ..Default::default() };
        e.fault_estimate_mps2[2] = 1.0 * MG_MPS2;
        cal.push_est(&e);
    }
    cal.drain(&mut Vec::new(), &mut Vec::new());
    let m = hexad_h().row(2).transpose().dot(&nalgebra::Vector3::from(f));
    let t = cal.tracks[2].fit.solve(cal.cfg.sigma_error_mps2).unwrap();
    let at_input = t[0] + t[1] * m + t[2] * m * m;
    assert!((at_input - 5.0 * MG_MPS2).abs() < 1e-9, "{at_input} vs {}", 5.0 * MG_MPS2);
    assert!((0..ACCELS).filter(|&i| i != 2).all(|i| cal.tracks[i].fit.is_empty()), "only the suspect is fitted");
}

/// Four usable sensors leave one parity dimension: the evidence can still name a sensor,
/// but no joint estimate of it can be made (fewer than five), so the fits fall back on the
/// weigher's suspect and its estimate. What is corrected is still only what the evidence
/// names (CA-9): here the evidence holds sensor 1 and the weigher suspects sensor 3 of
/// 1 mg (fifty dead bands) for three times min_fit_s — sensor 3 is followed but never corrected, and
/// sensor 1, with no fit of its own, is not corrected either. A calibrator that judged
/// every followed sensor would correct sensor 3 at the first judgement past min_fit_s.
#[test]
fn without_a_joint_estimate_only_a_sensor_the_evidence_names_is_corrected() {
    let four: SensorMask = 0b001111;
    let ip = icd::geometry::residual_projector(four).unwrap();
    // The evidence over these four sensors is full and named sensor 1: it is not judged
    // again (see `attribute`), so the judgement holds through the flight.
    let named = Some(attribution::Hypothesis::of(&ip, 1 << 0).unwrap());
    let mut cal = explaining_over(Calibrator::new(proposed()), four, [0.0; ACCELS], proposed().attribution_frames, named);
    let frames = 3 * cal.cfg.min_fit_frames as u64;
    let mut out = Vec::new();
    for seq in 0..frames {
        cal.push_comp(&CompFrame { seq, valid: four, ..Default::default() });
        let mut e = EstFrame { seq, f_body_mps2: [20.0, 3.0, -1.0], suspects: 1 << 2, ..Default::default() };
        e.fault_estimate_mps2[2] = 1.0 * MG_MPS2;
        cal.push_est(&e);
        cal.drain(&mut out, &mut Vec::new());
    }
    assert_eq!(cal.hypothesis.as_ref().map(|h| h.suspects), Some(1 << 0), "the evidence held sensor 1 throughout");
    assert_eq!(cal.tracks[2].fit.len(), frames as usize, "sensor 3, the weigher's suspect, followed throughout");
    assert!(cal.tracks[0].fit.is_empty(), "sensor 1 is not followed without a joint estimate");
    assert!(out.iter().all(|u| !u.is_decision()), "{out:?}");
}

/// Sensor 3 corrected by 4 mg (version 1) while its ground error is 5 mg: the compensated
/// output still carries 1 mg, on six sensors, for 600 frames (1.5 s at 400 Hz). `hypothesis` is the judgement
/// in force when the frames start, `weigher_suspects` whether the weigher suspects sensor 3
/// of the remaining 1 mg. Returns the first decision, and the calibrator.
fn a_corrected_sensor_still_off(hypothesis: Option<attribution::Hypothesis>, weigher_suspects: bool) -> (Option<CoeffUpdate>, Calibrator) {
    // The evidence that named it is full: it is not judged again (see `attribute`).
    let held = if hypothesis.is_some() { proposed().attribution_frames } else { 0 };
    let mut cal = explaining_over(sensor_3_corrected_by_4_mg(), icd::frames::ALL_ACCELS, [0.0; ACCELS], held, hypothesis);
    let mut out = Vec::new();
    for seq in 0..600 {
        let (c, mut e) = crate::tests::frames(seq, 2, 1.0 * MG_MPS2, 1);
        if !weigher_suspects {
            e.suspects = 0;
            e.fault_estimate_mps2 = [0.0; ACCELS];
        }
        cal.push_comp(&c);
        cal.push_est(&e);
        cal.drain(&mut out, &mut Vec::new());
    }
    (out.into_iter().find(|u| u.is_decision()), cal)
}

/// A corrected sensor still off is something to explain whoever says so, and its correction
/// is refined to the whole 5 mg (1 % close, as a first correction is). Twice: with the
/// weigher quiet while the evidence still names sensor 3 (after a correction, the usual
/// case), and on a restarted calibrator, whose evidence is empty, while the weigher
/// suspects exactly the sensor already corrected. Not one of its frames goes towards the
/// baseline (the recent window stays empty) and the evidence is never restarted: it holds
/// sensor 3 at the end, full in the first case, grown over every frame in the second. A
/// calibrator that took a single frame for nothing to explain would feed the error into
/// its baseline and drop the judgement, the evidence starting again from nothing.
#[test]
fn a_corrected_sensor_still_off_is_corrected_again() {
    let ip = icd::geometry::residual_projector(icd::frames::ALL_ACCELS).unwrap();
    let full = proposed().attribution_frames;
    for (case, hypothesis, weigher_suspects, evidence) in [
        ("the weigher quiet", Some(attribution::Hypothesis::of(&ip, 1 << 2).unwrap()), false, full),
        ("a restart, the weigher suspecting it", None, true, 600),
    ] {
        let (u, cal) = a_corrected_sensor_still_off(hypothesis, weigher_suspects);
        let u = u.unwrap_or_else(|| panic!("{case}: no decision"));
        assert_eq!((u.sensors, u.condemn), (1 << 2, 0), "{case}");
        assert!((u.dc0_mps2[2] - 5.0 * MG_MPS2).abs() < 0.01 * 5.0 * MG_MPS2, "{case}: {}", u.dc0_mps2[2]);
        assert_eq!((cal.recent.len(), cal.baseline.len()), (0, 0), "{case}: a frame went towards the baseline");
        assert_eq!(cal.hypothesis.as_ref().map(|h| h.suspects), Some(1 << 2), "{case}");
        assert_eq!(cal.evidence.len(), evidence, "{case}: the evidence restarted");
    }
}

/// Until the evidence names its own suspects the fits follow the weigher's and the sensors
/// already corrected — all of them, one that is both included: sensor 3, corrected, and
/// sensor 5, both suspected by the weigher, are followed jointly for the 300 frames before
/// the evidence reaches min_fit_s. Had the two sets been told apart by an exclusive or,
/// sensor 3 would drop out of the joint estimate and its fit be cleared, to start again only
/// once the evidence named it.
#[test]
fn before_the_evidence_names_anyone_a_corrected_suspect_is_followed_with_the_others() {
    let h = hexad_h();
    let mut cal = sensor_3_corrected_by_4_mg();
    let frames = 300;
    assert!(frames < cal.cfg.min_fit_frames, "before the evidence may name anyone");
    for seq in 0..frames as u64 {
        let mut accel: [f64; ACCELS] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
        accel[2] += 1.0 * MG_MPS2;
        accel[4] += 2.0 * MG_MPS2;
        cal.push_comp(&CompFrame { seq, coeff_version: 1, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() });
        let e = EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], suspects: 1 << 2 | 1 << 4, ..Default::default() };
        cal.push_est(&e);
    }
    cal.drain(&mut Vec::new(), &mut Vec::new());
    assert_eq!(cal.hypothesis, None, "the evidence has named no one yet");
    let followed: Vec<usize> = (0..ACCELS).filter(|&i| !cal.tracks[i].fit.is_empty()).collect();
    assert_eq!(followed, [2, 4]);
    assert!(followed.iter().all(|&i| cal.tracks[i].fit.len() == frames), "followed from the first frame");
}

/// A sensor corrected before — by any one of its three terms — stays among those the
/// calibrator follows when the weigher suspects nothing: its fit goes on.
#[test]
fn a_sensor_corrected_in_any_term_is_still_followed() {
    let h = hexad_h();
    for term in 0..3 {
        let mut u = CoeffUpdate { version: 1, sensors: 1 << 4, effective_seq: 0, ..Default::default() };
        match term {
            0 => u.dc0_mps2[4] = 1e-4,
            1 => u.dc1[4] = 1e-4,
            _ => u.dc2_per_mps2[4] = 1e-6,
        }
        let mut cal = Calibrator::new(proposed()).resumed(0, &[u], 0);
        for seq in 0..50 {
            let accel: [f64; ACCELS] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
            cal.push_comp(&CompFrame { seq, coeff_version: 1, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() });
            cal.push_est(&EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], ..Default::default() });
        }
        cal.drain(&mut Vec::new(), &mut Vec::new());
        assert_eq!(cal.tracks[4].fit.len(), 50, "term {term}");
        assert!((0..ACCELS).filter(|&i| i != 4).all(|i| cal.tracks[i].fit.is_empty()), "term {term}");
    }
}

/// A correction the evidence no longer supports is undone: a calibrator restarted with 3 mg
/// taken off sensor 5 sees outputs whose only error (against the ground calibration) is
/// 10 mg on sensor 3; its update corrects sensor 3 and sets sensor 5's correction back to
/// nothing, both in the update's sensors.
#[test]
fn a_correction_the_evidence_puts_elsewhere_is_undone() {
    let mut u = CoeffUpdate { version: 1, sensors: 1 << 4, effective_seq: 0, ..Default::default() };
    u.dc0_mps2[4] = 3.0 * MG_MPS2;
    let mut cal = Calibrator::new(proposed()).resumed(0, &[u], 0);
    let h = hexad_h();
    let mut out = Vec::new();
    // Up to the frame the update applies from: past it the frames would carry version 2.
    for seq in 0..528 {
        let mut accel: [f64; ACCELS] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
        accel[2] += 10.0 * MG_MPS2;
        // The compensator takes the 3 mg off a healthy sensor 5.
        accel[4] -= 3.0 * MG_MPS2;
        cal.push_comp(&CompFrame { seq, coeff_version: 1, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() });
        let mut e = EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], suspects: 1 << 2, ..Default::default() };
        e.fault_estimate_mps2[2] = 10.0 * MG_MPS2;
        cal.push_est(&e);
    }
    cal.drain(&mut out, &mut Vec::new());
    let updates: Vec<_> = out.iter().filter(|u| u.sensors != 0).collect();
    assert_eq!(updates.len(), 1, "{updates:?}");
    let u = updates[0];
    assert_eq!((u.version, u.sensors, u.condemn), (2, (1 << 2) | (1 << 4), 0));
    assert_eq!((u.dc0_mps2[4], u.dc1[4], u.dc2_per_mps2[4]), (0.0, 0.0, 0.0), "sensor 5's correction undone");
    assert!((u.dc0_mps2[2] - 10.0 * MG_MPS2).abs() < 0.01 * 10.0 * MG_MPS2, "{}", u.dc0_mps2[2]);
    assert_eq!(cal.corrections().dc0_mps2[4], 0.0);
}

/// The projector of the sensor set in use, also after the set changes (it is kept for the
/// last set seen); a sensor left out of the set does not reach the residual even as NaN.
#[test]
fn the_residual_is_of_the_sensor_set_in_use() {
    let mut cal = Calibrator::new(proposed());
    let (five, six) = (icd::frames::ALL_ACCELS & !(1 << 5), icd::frames::ALL_ACCELS);
    for set in [six, five, five, six] {
        assert_eq!(cal.residual_projector(set), icd::geometry::residual_projector(set), "set {set:06b}");
    }
    let ip = cal.residual_projector(five).unwrap();
    let mut c = CompFrame { valid: five, ..Default::default() };
    c.accel_mps2 = [0.1, -0.2, 0.3, 0.0, 0.05, f64::NAN];
    let r = Calibrator::ground_residual(&c, &ip, five, &[0.0; ACCELS], &Corrections::default());
    assert!(r.iter().all(|x| x.is_finite()), "{r:?}");
    assert_eq!(r[5], 0.0);
}

/// The calibrator's own detector (CA-12) on a residual with no noise: 40 s of a quiet
/// flight raise nothing; then 1 mg on sensor 3 — its residual √P₃₃ = 0.71 mg — raises the
/// alarm on the judging grid (every quarter second) once the last 10 s stand off the
/// baseline by the threshold (χ²(3) at the flight's 1e-7, with σ ≈ 7 µg of that change:
/// ~250 frames of it: measured, the grid frame after 300), and its evidence starts with
/// the window that showed it.
#[test]
fn the_own_detector_raises_the_alarm_on_the_grid_once_the_change_stands_out() {
    let cfg = proposed();
    let mut cal = Calibrator::new(cfg);
    let ip = icd::geometry::residual_projector(icd::frames::ALL_ACCELS).unwrap();
    let quiet = [0.0; ACCELS];
    let quiet_frames = 40 * 400;
    for seq in 0..quiet_frames {
        cal.attribute(seq, 0, icd::frames::ALL_ACCELS, &ip, &quiet, false);
        assert!(!cal.alarm, "a quiet flight raised the alarm at frame {seq}");
    }
    let mut bias = nalgebra::SVector::<f64, ACCELS>::zeros();
    bias[2] = 1.0 * MG_MPS2;
    let faulty = ip * bias;
    let faulty: [f64; ACCELS] = std::array::from_fn(|i| faulty[i]);
    let raised = (quiet_frames..quiet_frames + 4000).find(|&seq| {
        cal.attribute(seq, 0, icd::frames::ALL_ACCELS, &ip, &faulty, false);
        cal.alarm
    });
    let raised = raised.expect("the alarm within the 10-s window");
    assert_eq!(raised % cfg.fit_every, 0, "on the judging grid");
    assert!(raised - quiet_frames < 600, "after {} frames of the fault", raised - quiet_frames);
    assert_eq!(cal.evidence.len(), cfg.window_frames, "the evidence starts with the window that showed it");
}

/// CA-12's threshold, frame for frame: after 40 s quiet, a bias on sensor 3. The recent
/// 10-s window's mean after k frames of it is k/W of its residual r; the baseline is the
/// 30 s before that window, all quiet; their centres are W/2 + B/2 = 8 000 frames apart; the
/// σ² of a component of the change is σw²/W + σw²/B + σb²·min(1, 2·8000/τ) (σw = 400 µg a
/// sample, τ = 120 000 frames). The alarm is the first grid frame whose (k/W)²·|r|² / σ²
/// passes χ²(3) at the flight's false-alarm probability — computed here from the design
/// note's formula, not from the code's. Twice: the flight's σb = 10 µg with 150 µg (σ² =
/// 66.7 µg², white noise first), and σb = 100 µg with 600 µg (σ² = 1 387 µg², the drift
/// between the windows first, so that its Δt is held to the frame too).
#[test]
fn the_own_detector_thresholds_the_change_on_the_sigma_of_the_design_note() {
    for (sigma_bias_ug, bias_ug) in [(10.0, 150.0), (100.0, 600.0)] {
        let cfg = CalibratorConfig { sigma_bias_mps2: sigma_bias_ug * UG_MPS2, ..proposed() };
        let mut cal = Calibrator::new(cfg);
        let ip = icd::geometry::residual_projector(icd::frames::ALL_ACCELS).unwrap();
        let quiet_frames = 40 * 400;
        for seq in 0..quiet_frames {
            cal.attribute(seq, 0, icd::frames::ALL_ACCELS, &ip, &[0.0; ACCELS], false);
        }
        let mut bias = nalgebra::SVector::<f64, ACCELS>::zeros();
        bias[2] = bias_ug * UG_MPS2;
        let r = ip * bias;
        let (w, b) = (cfg.window_frames as f64, cfg.attribution_frames as f64);
        let gap = w / 2.0 + b / 2.0;
        let var = cfg.sigma_white_mps2.powi(2) / w
            + cfg.sigma_white_mps2.powi(2) / b
            + cfg.sigma_bias_mps2.powi(2) * (2.0 * gap / cfg.bias_correlation_frames).min(1.0);
        let threshold = attribution::chi2_quantiles(cfg.false_alarm_probability)[2];
        let expected = (quiet_frames..quiet_frames + 4000)
            .find(|&seq| {
                let k = (seq - quiet_frames + 1) as f64;
                seq % cfg.fit_every == 0 && (k / w).powi(2) * r.norm_squared() / var > threshold
            })
            .unwrap();
        let r: [f64; ACCELS] = std::array::from_fn(|i| r[i]);
        let raised = (quiet_frames..quiet_frames + 4000).find(|&seq| {
            cal.attribute(seq, 0, icd::frames::ALL_ACCELS, &ip, &r, false);
            cal.alarm
        });
        assert_eq!(raised, Some(expected), "σb {sigma_bias_ug} µg: σ² {} µg²", var / UG_MPS2.powi(2));
    }
}

/// A followed sensor left out of a frame (not usable) has its fit, memory and filter
/// started afresh: a window must not bridge a gap in the sensor's data.
#[test]
fn a_followed_sensor_left_out_of_a_frame_starts_its_fit_afresh() {
    let mut cal = Calibrator::new(proposed());
    let frame = |seq, valid| {
        let c = CompFrame { seq, valid, ..Default::default() };
        let mut e = EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], suspects: 1 << 2, ..Default::default() };
        e.fault_estimate_mps2[2] = 1.0 * MG_MPS2;
        (c, e)
    };
    for seq in 0..100 {
        let (c, e) = frame(seq, 0b000111);
        cal.push_comp(&c);
        cal.push_est(&e);
    }
    cal.drain(&mut Vec::new(), &mut Vec::new());
    assert_eq!(cal.tracks[2].fit.len(), 100);
    let (c, e) = frame(100, 0b000011);
    cal.push_comp(&c);
    cal.push_est(&e);
    cal.drain(&mut Vec::new(), &mut Vec::new());
    assert!(cal.tracks[2].fit.is_empty(), "the window bridged the gap");
}

/// The dead band is judged at the sensor's input, not term by term: a correction in force
/// that splits the same error differently among c0, c1 and c2 (2 mg at input m as
/// 2 mg − k·m − q·m², k·m and q·m², k = 1 000 ppm, q·m² = 0.5 mg) changes nothing there and
/// is left alone; one that removes only half of it is corrected to the whole.
#[test]
fn the_dead_band_is_judged_at_the_input_not_term_by_term() {
    let h = hexad_h();
    let f = [20.0, 0.0, 0.0];
    let m = 20.0 * h[(2, 0)];
    let b = 2.0 * MG_MPS2;
    let fly = |dc0: f64, dc1: f64, dc2: f64| {
        let mut u = CoeffUpdate { version: 1, sensors: 1 << 2, effective_seq: 0, ..Default::default() };
        u.dc0_mps2[2] = dc0;
        u.dc1[2] = dc1;
        u.dc2_per_mps2[2] = dc2;
        let mut cal = Calibrator::new(proposed()).resumed(0, &[u], 0);
        let mut out = Vec::new();
        for seq in 0..2000 {
            // Compensated with the set in force: the sensor's remaining error at its input.
            let mut accel: [f64; ACCELS] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
            accel[2] += b - (dc0 + dc1 * m + dc2 * m * m);
            cal.push_comp(&CompFrame { seq, coeff_version: 1, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() });
            cal.push_est(&EstFrame { seq, f_body_mps2: f, ..Default::default() });
            cal.drain(&mut out, &mut Vec::new());
            if out.iter().any(|u| u.sensors != 0 && seq + 1 >= u.effective_seq) {
                // Past here the frames would be made with the update: this test is about
                // the first decision.
                break;
            }
        }
        out.into_iter().filter(|u| u.sensors != 0).collect::<Vec<_>>()
    };
    let (k, q) = (1e-3, 0.5 * MG_MPS2 / (m * m));
    assert!(fly(b - k * m - q * m * m, k, q).is_empty(), "the same error at the input, split otherwise: nothing to change");
    let half = fly(b / 2.0, 0.0, 0.0);
    assert_eq!(half.len(), 1, "{half:?}");
    let at_input = half[0].dc0_mps2[2] + half[0].dc1[2] * m + half[0].dc2_per_mps2[2] * m * m;
    assert!((at_input - b).abs() < 0.01 * b, "{at_input}");
}
