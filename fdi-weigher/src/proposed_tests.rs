//! The proposed scheme's tests (FW-8 to FW-10 of DESIGN.md): weighing, suspension,
//! reinstatement, on the weigher as a whole.

use super::*;
use crate::proposed::STABLE_EVALUATIONS;
use nalgebra::Vector3;

fn ideal_config() -> WeigherConfig {
    let text = "name = \"t\"\nprofile = \"gto\"\n[scheme]\nin_flight_calibration = false\nweighted_lse = true\n\
                [sensors]\naccel_noise_ug_rthz = 0.0\naccel_bias_instability_ug = 0.0\naccel_quantization_ug = 0.0\n";
    WeigherConfig::from_scenario(&Scenario::parse(text, "t").unwrap())
}

fn frame(seq: u64, faults: &[(usize, f64)]) -> CompFrame {
    let h = hexad_h();
    let f = Vector3::new(22.0, 0.4, -0.3);
    let mut m: [f64; 6] = std::array::from_fn(|i| h.row(i).transpose().dot(&f));
    for (k, b) in faults {
        m[*k] += b;
    }
    CompFrame { seq, t_ns: (seq + 1) * 2_500_000, dt_ns: 2_500_000, accel_mps2: m, valid: ALL_ACCELS, ..Default::default() }
}

/// The paper's table 5 case, in every geometry: 250 µg and 400 µg on two sensors get the
/// weights of table 4 (75 % and 50 %) on exactly those two sensors — not on the healthy
/// sensor whose plain residual is the largest.
#[test]
fn two_small_faults_are_weighed_on_the_right_sensors() {
    let ug = UG_MPS2;
    for offset in [1usize, 2, 3] {
        for j in 0..ACCELS {
            let k = (j + offset) % ACCELS;
            let mut w = Weigher::new(ideal_config());
            let mut ev = Vec::new();
            let mut last = None;
            for seq in 0..1200 {
                last = w.step(&frame(seq, &[(j, 250.0 * ug), (k, 400.0 * ug)]), &mut ev);
            }
            let est = last.unwrap();
            let mut want = [1.0; ACCELS];
            want[j] = 0.75;
            want[k] = 0.5;
            assert_eq!(est.weights, want, "pair {j},{k}");
            assert_eq!(est.suspects, (1 << j) | (1 << k));
            assert!((est.fault_estimate_mps2[j] - 250.0 * ug).abs() < 1e-9);
            assert!(!ev.iter().any(|e| e.kind == EventKind::Isolated as u32), "no isolation: {ev:?}");
            let changes = ev.iter().filter(|e| e.kind == EventKind::WeightChange as u32).count();
            assert_eq!(changes, 2, "one weight change per faulty sensor, no flapping: {ev:?}");
        }
    }
}

/// Detect fast: a large fault leaves the solution within three frames, long before the
/// two-second window could see it; the solution is exact again at once.
#[test]
fn a_large_fault_is_suspended_within_three_frames() {
    let mut w = Weigher::new(ideal_config());
    let mut ev = Vec::new();
    for seq in 0..400 {
        w.step(&frame(seq, &[]), &mut ev);
    }
    assert!(ev.is_empty());
    let mut outs = Vec::new();
    for seq in 400..404 {
        outs.push(w.step(&frame(seq, &[(4, 10.0 * MG_MPS2)]), &mut ev).unwrap());
    }
    assert_eq!(outs[2].weights[4], 0.0);
    assert_eq!(outs[2].isolated, 1 << 4);
    assert!((Vector3::from(outs[3].f_body_mps2) - Vector3::new(22.0, 0.4, -0.3)).norm() < 1e-9);
    let iso = ev.iter().find(|e| e.kind == EventKind::Isolated as u32).unwrap();
    assert_eq!((iso.sensor, iso.seq, iso.value2), (5, 402, IsolationCause::Suspended as u32 as f64));
}

/// The paper's windows in frames at any rate: two seconds of residual, evaluated ten times
/// a second once half a second is in, a suspension of two seconds after three blames.
#[test]
fn the_windows_are_the_papers_seconds_at_any_rate() {
    for rate in [100u32, 400, 1000] {
        let c = WeighingConfig::for_rate(rate, 1.0, 2.0);
        let r = rate as u64;
        assert_eq!((c.window_frames as u64, c.evaluate_every, c.min_frames as u64, c.suspension_frames), (2 * r, r / 10, r / 2, 2 * r));
        assert_eq!((c.blames_to_suspend, c.sigma_white_mps2, c.sigma_bias_mps2), (3, 1.0, 2.0));
    }
}

/// A fault too small for the per-sample test but past table 4's last band (1400 µg) is
/// taken out by the weight rule on the two-second window: 2 mg on sensor 3 with the
/// nominal noise budget (per sample its χ² is (2 mg / 400 µg)²·½ = 12.5, under the 35.4
/// threshold; over 800 frames it is thousands), and 10 % below it still past the band
/// (1.5 mg would be held at 5 % by the hysteresis, having passed through that band while
/// the window filled). Out with cause `weight_rule` once the
/// window holds half a second and the attribution has stood for its five evaluations
/// (200 + 5·40 frames), at most a full window after the onset; the others keep weight 1.
#[test]
fn a_fault_past_the_last_band_is_taken_out_by_the_weight_rule() {
    let (s, _) = Scenario::load("gto-nominal").unwrap();
    let cfg = WeigherConfig { scheme: Scheme { in_flight_calibration: false, weighted_lse: true }, ..WeigherConfig::from_scenario(&s) };
    let mut w = Weigher::new(cfg);
    let mut ev = Vec::new();
    let mut last = None;
    for seq in 0..2000 {
        last = w.step(&frame(seq, if seq >= 1000 { &[(2, 2.0 * MG_MPS2)] } else { &[] }), &mut ev);
    }
    let est = last.unwrap();
    assert_eq!(est.weights, [1.0, 1.0, 0.0, 1.0, 1.0, 1.0]);
    assert!(!ev.iter().any(|e| e.kind == EventKind::Detected as u32 && e.seq < 1000));
    let iso: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::Isolated as u32).collect();
    assert_eq!(iso.len(), 1, "{ev:?}");
    assert_eq!((iso[0].sensor, iso[0].value2), (3, IsolationCause::WeightRule as u32 as f64));
    assert!(iso[0].value > 1.4 * MG_MPS2 / 0.9, "the window's estimate {}", iso[0].value);
    assert!(iso[0].seq >= 1000 + 200 && iso[0].seq <= 1000 + 800, "out at frame {}", iso[0].seq);
}

/// A sensor whose error disappears (as calibration makes it) comes back.
#[test]
fn a_suspended_sensor_is_reinstated_once_its_error_is_gone() {
    let mut w = Weigher::new(ideal_config());
    let mut ev = Vec::new();
    for seq in 0..10 {
        w.step(&frame(seq, &[(1, 10.0 * MG_MPS2)]), &mut ev);
    }
    let mut last = None;
    for seq in 10..3000 {
        // The calibrator's correction arrives: new coefficient version, error gone.
        let mut c = frame(seq, &[]);
        c.coeff_version = 1;
        last = w.step(&c, &mut ev);
    }
    assert_eq!(last.unwrap().weights, [1.0; 6]);
    let kinds: Vec<_> = ev.iter().filter(|e| e.sensor == 2).map(|e| e.kind).collect();
    assert_eq!(kinds, [EventKind::Detected as u32, EventKind::Isolated as u32, EventKind::Reinstated as u32]);
}

/// The proposed scheme with the nominal noise budget (400 µg per sample at 400 Hz, 10 µg
/// of bias instability): faults of a few hundred µg stay under the per-sample test, so
/// what the tests below see is the window's doing.
fn nominal_config() -> WeigherConfig {
    let (s, _) = Scenario::load("gto-nominal").unwrap();
    WeigherConfig { scheme: Scheme { in_flight_calibration: false, weighted_lse: true }, ..WeigherConfig::from_scenario(&s) }
}

/// Weights follow an attribution only once it has stood for STABLE_EVALUATIONS
/// evaluations, which come every tenth of a second: 1000 µg on sensor 3 from frame 1000
/// is first suspected at an evaluation frame F, and its weight changes at F + 4·40 — the
/// fifth evaluation naming it — not before, not after.
#[test]
fn weights_follow_an_attribution_once_it_has_stood_five_evaluations() {
    let cfg = nominal_config();
    let every = cfg.weighing.evaluate_every;
    let mut w = Weigher::new(cfg);
    let mut ev = Vec::new();
    let (mut first_suspected, mut first_weighed) = (None, None);
    let mut suspects_before = 0;
    for seq in 0..2000 {
        let est = w.step(&frame(seq, if seq >= 1000 { &[(2, 1000.0 * UG_MPS2)] } else { &[] }), &mut ev).unwrap();
        if est.suspects != suspects_before {
            assert_eq!(seq % every, 0, "the attribution changes only at an evaluation (frame {seq})");
            suspects_before = est.suspects;
        }
        if est.suspects == 1 << 2 && first_suspected.is_none() {
            first_suspected = Some(seq);
        }
        if est.weights[2] != 1.0 && first_weighed.is_none() {
            first_weighed = Some(seq);
        }
    }
    let (f, weighed) = (first_suspected.unwrap(), first_weighed.unwrap());
    assert_eq!(weighed, f + (STABLE_EVALUATIONS as u64 - 1) * every, "suspected at {f}");
    assert_eq!(w.step(&frame(2000, &[(2, 1000.0 * UG_MPS2)]), &mut ev).unwrap().weights[2], 0.05, "table 4: 700-1400 µg");
}

/// The window's own detection test uses the noise of a mean: σ² = σ_white²/n + σ_bias²
/// (300 µg² for 800 frames of 400 µg white noise and 10 µg of bias instability). A fault b
/// on one sensor leaves b²·(1 − P_ii) = b²/2 in the mean residual, so the χ²(3) threshold
/// of P_FA 1e-7 (35.4) is crossed at b = √(2·35.4·300) = 146 µg: 120 µg is not
/// suspected, 170 µg is (a σ² without the bias term, or with it subtracted, would suspect
/// both).
#[test]
fn the_window_judges_its_mean_against_the_noise_of_a_mean() {
    let mut cfg = nominal_config();
    cfg.weighing.sigma_white_mps2 = 400.0 * UG_MPS2;
    cfg.weighing.sigma_bias_mps2 = 10.0 * UG_MPS2;
    let threshold_ug = (2.0 * 35.4058 * (400.0f64.powi(2) / 800.0 + 100.0)).sqrt();
    assert!((threshold_ug - 145.8).abs() < 0.1);
    for (b_ug, suspected) in [(120.0, false), (170.0, true)] {
        let mut w = Weigher::new(cfg);
        let mut ev = Vec::new();
        let mut last = None;
        for seq in 0..1200 {
            last = w.step(&frame(seq, &[(4, b_ug * UG_MPS2)]), &mut ev);
        }
        let est = last.unwrap();
        assert_eq!(est.suspects, if suspected { 1 << 4 } else { 0 }, "{b_ug} µg");
        assert_eq!(est.weights, [1.0; ACCELS], "under table 4's first edge");
    }
}

/// A new coefficient version starts the window afresh (its past was made with other
/// coefficients), as does a new sensor set: 600 µg on sensor 3 weighed at 25 %, then from
/// frame 1600 the calibrator's correction (or, in the second flight, sensor 6 leaving the
/// set) with the error gone. Nothing is evaluated until the new window holds half a second
/// (200 frames): the weight is kept through frame 1799 and is back to 1 at the evaluation
/// of frame 1800 — a window carried over would have taken ~560 frames to fall under the
/// band.
#[test]
fn new_coefficients_or_a_new_sensor_set_start_the_window_afresh() {
    for change in ["coefficients", "sensor set"] {
        let mut w = Weigher::new(nominal_config());
        let mut ev = Vec::new();
        for seq in 0..1600 {
            w.step(&frame(seq, &[(2, 600.0 * UG_MPS2)]), &mut ev);
        }
        for seq in 1600..1900 {
            let mut c = frame(seq, &[]);
            match change {
                "coefficients" => c.coeff_version = 1,
                _ => c.valid = ALL_ACCELS & !(1 << 5),
            }
            let weight = w.step(&c, &mut ev).unwrap().weights[2];
            assert_eq!(weight, if seq < 1800 { 0.25 } else { 1.0 }, "{change}: frame {seq}");
        }
    }
}

/// An ambiguous residual (the table-5 pair on adjacent sensors with 10 µg of evidence:
/// another pair explains it within noise) is said once, with both explanations, and
/// nothing is weighed; when the explanations in question change (the faults move to the
/// next pair, the window started afresh by a new coefficient version) it is said again.
#[test]
fn an_ambiguity_is_said_once_until_its_explanations_change() {
    let mut cfg = nominal_config();
    cfg.weighing.sigma_white_mps2 = 1.0 * UG_MPS2;
    cfg.weighing.sigma_bias_mps2 = 10.0 * UG_MPS2;
    let mut w = Weigher::new(cfg);
    let mut ev = Vec::new();
    let (a, b) = (250.0 * UG_MPS2, 400.0 * UG_MPS2);
    for seq in 0..3000 {
        let mut c = if seq < 1600 { frame(seq, &[(1, a), (2, b)]) } else { frame(seq, &[(2, a), (3, b)]) };
        c.coeff_version = (seq >= 1600) as u32;
        let est = w.step(&c, &mut ev).unwrap();
        if seq >= 200 {
            assert_eq!((est.suspects, est.weights), (0, [1.0; ACCELS]), "frame {seq}: nothing acted on");
        }
    }
    let said: Vec<_> =
        ev.iter().filter(|e| e.kind == EventKind::Ambiguous as u32).map(|e| (e.seq, e.value as u8, e.value2 as u8)).collect();
    // The best explanation is the truth; the rival a pair of sensors apart from it.
    assert_eq!(said, [(200, 0b000110, 0b101000), (1800, 0b001100, 0b010001)]);
}

/// The proposed scheme reports every sensor out of its solution whatever took it out: a
/// sensor both condemned and commanded out, another commanded out, one flagged not valid
/// (weight 0, not its table weight) — and when so few are left that there is no solution,
/// still all of them.
#[test]
fn every_sensor_out_is_reported_whatever_took_it_out() {
    let mut w = Weigher::new(nominal_config());
    w.command(0, OperatorCommand::Isolate(0));
    w.command(0, OperatorCommand::Isolate(2));
    let mut ev = Vec::new();
    let mut c = frame(0, &[]);
    c.condemned = 1 << 2;
    c.valid = ALL_ACCELS & !(1 << 5);
    let est = w.step(&c, &mut ev).unwrap();
    assert_eq!((est.used, est.isolated), (0b011010, 0b000101));
    assert_eq!(est.weights, [0.0, 1.0, 0.0, 1.0, 1.0, 0.0]);
    w.command(1, OperatorCommand::Isolate(3));
    let mut c = frame(1, &[]);
    c.condemned = (1 << 2) | (1 << 1);
    let est = w.step(&c, &mut ev).unwrap();
    assert_eq!(FdiMode::from_code(est.mode), FdiMode::NoSolution);
    assert_eq!((est.used, est.isolated), (0, 0b001111));
}

/// The window is judged with the projector of the frame's own sensor set: sensor 1, out of
/// the set for the first second, comes back with 2 mg on it, and the weight rule takes it
/// out as it would have with all six throughout (a projector kept from the five-sensor set
/// has no column for it, and the residual would be laid on the others).
#[test]
fn a_sensor_back_in_the_set_is_judged_with_the_sets_own_projector() {
    let mut w = Weigher::new(nominal_config());
    let mut ev = Vec::new();
    let mut last = None;
    for seq in 0..2400 {
        let mut c = frame(seq, if seq >= 400 { &[(0, 2.0 * MG_MPS2)] } else { &[] });
        if seq < 400 {
            c.valid = ALL_ACCELS & !1;
        }
        last = w.step(&c, &mut ev);
    }
    let est = last.unwrap();
    assert_eq!((est.suspects, est.weights), (1, [0.0, 1.0, 1.0, 1.0, 1.0, 1.0]), "{ev:?}");
}

/// Suspension takes only what one sensor explains, judged with n − 4 degrees of freedom:
/// 10 mg on sensor 5 plus a second, small fault on sensor 2 whose own part of the parity
/// residual — s²·(P₂₂ − P₅₂²/P₅₅) once sensor 5 explains its own — is chosen between the
/// χ²(1) and χ²(2) thresholds is still one sensor's doing (suspended in three frames);
/// 5 % past the χ²(2) threshold it is several faults, the window's business.
#[test]
fn suspension_takes_only_what_one_sensor_explains() {
    let cfg = ideal_config();
    let (k, j) = (4, 1);
    let s0 = Weigher::new(cfg);
    let p = icd::geometry::residual_projector(ALL_ACCELS).unwrap();
    let share = p[(j, j)] - p[(k, j)].powi(2) / p[(k, k)];
    let size = |chi2: f64| (chi2 / share).sqrt() * cfg.sigma_mps2;
    for (chi2, suspended) in [(0.5 * (s0.threshold(1) + s0.threshold(2)), true), (1.05 * s0.threshold(2), false)] {
        let mut w = Weigher::new(cfg);
        let mut ev = Vec::new();
        let mut last = None;
        for seq in 0..10 {
            last = w.step(&frame(seq, &[(k, 10.0 * MG_MPS2), (j, size(chi2))]), &mut ev);
        }
        assert_eq!(last.unwrap().blamed as usize, k + 1);
        let iso: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::Isolated as u32).map(|e| (e.sensor, e.seq)).collect();
        assert_eq!(iso, if suspended { vec![(k as u32 + 1, 2)] } else { vec![] }, "left χ² {chi2}");
    }
}
