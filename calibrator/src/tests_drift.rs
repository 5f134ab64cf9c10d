//! The calibrator on the drift model's path (CA-16): noisy, drifting frames of the
//! scenario's sensors, a compensator that puts every update in effect, a fault with a
//! clean stretch before it so that the onset is in the drift model's ring.

use super::*;
use crate::drift::tests::Errors;

/// A flight of `frames` at the GTO scenario's rate, constant thrust along x: `faults` (sensor,
/// bias) from frame `onset` on, the weigher naming them from `named` on while what is left of
/// them at the input is over a tenth of the largest (it would not see much less). Each decision goes in effect at
/// its frame; `watch` sees the calibrator after every frame, with the decisions it just sent.
/// The sensors' own errors: `errors`.
fn fly(
    mut errors: Errors,
    faults: &[(usize, f64)],
    onset: u64,
    named: u64,
    frames: u64,
    mut watch: impl FnMut(u64, &Calibrator, &[CoeffUpdate]),
) {
    let mut cal = Calibrator::new(crate::tests::config(true));
    let h = hexad_h();
    let f = [20.0, 0.0, 0.0];
    let inputs: [f64; ACCELS] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
    // The sets decided, in the order they go in effect.
    let mut sets: Vec<CoeffUpdate> = Vec::new();
    let mut out = Vec::new();
    let seen_mps2 = 0.1 * faults.iter().map(|f| f.1.abs()).fold(0.0, f64::max);
    for seq in 0..frames {
        let in_force = sets.iter().rev().find(|u| u.effective_seq <= seq).copied().unwrap_or_default();
        let (e, _) = errors.next();
        let mut accel: [f64; ACCELS] = std::array::from_fn(|i| inputs[i] + e[i]);
        let mut est = EstFrame { seq, f_body_mps2: f, ..Default::default() };
        for &(k, b) in faults {
            let left = if seq >= onset { b } else { 0.0 } - (in_force.dc0_mps2[k] + in_force.dc1[k] * inputs[k]);
            accel[k] += left;
            if seq >= named && left.abs() > seen_mps2 {
                est.suspects |= 1 << k;
                est.fault_estimate_mps2[k] = left;
            }
        }
        for (i, a) in accel.iter_mut().enumerate().filter(|&(k, _)| !faults.iter().any(|&(j, _)| j == k)) {
            *a -= in_force.dc0_mps2[i] + in_force.dc1[i] * inputs[i];
        }
        cal.push_comp(&CompFrame {
            seq,
            coeff_version: in_force.version,
            valid: icd::frames::ALL_ACCELS,
            accel_mps2: accel,
            ..Default::default()
        });
        cal.push_est(&est);
        out.clear();
        cal.drain(&mut out, &mut Vec::new());
        let decisions: Vec<CoeffUpdate> = out.iter().filter(|u| u.is_decision()).copied().collect();
        sets.extend(decisions.iter().copied());
        watch(seq, &cal, &decisions);
    }
}

/// The scenario's sensors' errors (white noise and bias instability).
fn scenario_errors(seed: u64) -> Errors {
    let cfg = crate::tests::config(true);
    Errors::of(seed, cfg.sigma_white_mps2, cfg.sigma_bias_mps2, cfg.bias_correlation_frames)
}

/// A 1-mg bias on sensor 3, 30 s into the flight, named 1 s after: the drift model follows
/// it from its onset (at 400 Hz along the sensor's parity direction a frame's noise is
/// σ_w·√2 = 566 µg; each frame the split moves off a 1-mg step costs b²/(2σ²) ≈ 1.6 of
/// log-likelihood, 10 frames e⁻¹⁶ unlikely), and each correction sent is the drift
/// model's at the input of that frame, not the windowed fit's. Once corrected, the
/// estimate goes on improving and is refined on the finer band: updates of between 4 µg and
/// the paper's 20-µg dead band come after the first, none of less than 4 µg. The last
/// correction stands within 4 posterior σ of the bias, plus the band it may lag by.
#[test]
fn a_single_fault_is_corrected_from_the_drift_model_and_refined_on_a_finer_band() {
    let (onset, named, end) = (12_000u64, 12_400u64, 40_000u64);
    let cfg = crate::tests::config(true);
    let b = MG_MPS2;
    let m = hexad_h()[(2, 0)] * 20.0;
    let mut decisions = Vec::new();
    let mut last_sigma = 0.0;
    fly(scenario_errors(5), &[(2, b)], onset, named, end, |seq, cal, sent| {
        for u in sent {
            let (sensor, c0, c1) = cal.drift.correction().expect("followed when it decides");
            assert_eq!((u.sensors, sensor), (1 << 2, 2), "seq {seq}: {u:?}");
            assert_eq!((u.dc0_mps2[2], u.dc1[2]), (c0, c1), "seq {seq}: the drift model's correction");
            decisions.push(u.dc0_mps2[2] + u.dc1[2] * m);
        }
        if seq == end - 1 {
            let (sensor, .., from) = cal.drift.fault().expect("followed to the end");
            assert_eq!(sensor, 2);
            assert!(from.abs_diff(onset) <= 10, "onset found at {from}");
            last_sigma = cal.drift.sigma_at(m).unwrap();
        }
    });
    assert!(decisions.len() >= 2, "{decisions:?}");
    let steps: Vec<f64> = decisions.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    assert!(steps.iter().all(|&s| s >= drift::REFINE_BAND_MPS2), "{steps:?}");
    assert!(steps.iter().any(|&s| s < cfg.dead_band_mps2), "no refinement under the dead band: {steps:?}");
    let last = *decisions.last().unwrap();
    assert!(
        (last - b).abs() <= 4.0 * last_sigma + drift::REFINE_BAND_MPS2,
        "{:.1} µg off, σ {:.1} µg",
        (last - b) / UG_MPS2,
        last_sigma / UG_MPS2
    );
}

/// The drift model is for a single sensor: while the calibrator's own hypothesis names two
/// (a 1-mg and a 3-mg bias on sensors 1 and 4: a ratio no other pair explains as well; at −2
/// on sensors 1 and 5 it stays ambiguous with 3 and 4), it follows none, and the pair is
/// left to the windowed fits.
#[test]
fn a_pair_is_left_to_the_windowed_fits() {
    let mut pair_seen = false;
    fly(scenario_errors(6), &[(0, MG_MPS2), (3, 3.0 * MG_MPS2)], 12_000, 12_400, 16_000, |seq, cal, _| {
        if cal.hypothesis.as_ref().is_some_and(|h| h.suspects.count_ones() == 2) {
            pair_seen = true;
            assert!(cal.drift.fault().is_none(), "seq {seq}: followed {:?}", cal.drift.fault());
        }
    });
    assert!(pair_seen, "precondition: the calibrator's hypothesis named the pair");
}
