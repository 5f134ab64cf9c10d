//! The weigher's unit tests (FW rows of DESIGN.md): the classical scheme, reconfiguration,
//! configuration, operator commands, admission.

use super::*;
use nalgebra::Vector3;

fn config() -> WeigherConfig {
    let (s, _) = Scenario::load("gto-nominal").unwrap();
    WeigherConfig { scheme: Scheme::CLASSICAL, ..WeigherConfig::from_scenario(&s) }
}

fn frame(seq: u64, f: Vector3<f64>, fault: Option<(usize, f64)>) -> CompFrame {
    let h = hexad_h();
    let mut m: [f64; 6] = std::array::from_fn(|i| h.row(i).transpose().dot(&f));
    if let Some((k, b)) = fault {
        m[k] += b;
    }
    CompFrame { seq, t_ns: (seq + 1) * 2_500_000, dt_ns: 2_500_000, accel_mps2: m, valid: ALL_ACCELS, ..Default::default() }
}

#[test]
fn the_threshold_is_the_chi2_quantile() {
    let w = Weigher::new(config());
    // Closed-form χ²(3) tail: Q(x) = erfc(√(x/2)) + √(2x/π)·e^(−x/2); Q(35.4058) = 1e-7.
    assert!((w.threshold(3) - 35.4058).abs() < 1e-3, "{}", w.threshold(3));
    assert!(w.threshold(1) < w.threshold(2) && w.threshold(2) < w.threshold(3));
}

#[test]
fn a_noise_free_fault_is_isolated_on_the_right_sensor_with_its_size() {
    let f = Vector3::new(25.0, -0.5, 0.3);
    for k in 0..ACCELS {
        let b = 0.5; // 51 mg, past the classical threshold
        let mut w = Weigher::new(config());
        let mut ev = Vec::new();
        let mut last = None;
        for seq in 0..20 {
            last = w.step(&frame(seq, f, Some((k, b))), &mut ev);
        }
        let iso: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::Isolated as u32).collect();
        assert_eq!(iso.len(), 1, "sensor {k}");
        assert_eq!(iso[0].sensor as usize, k + 1);
        assert!((iso[0].value - b).abs() < 1e-9, "estimate {} want {b}", iso[0].value);
        let det = ev.iter().find(|e| e.kind == EventKind::Detected as u32).unwrap();
        assert_eq!(det.seq, 0, "detected in the first faulty frame");
        let last = last.unwrap();
        assert_eq!(last.isolated, 1 << k);
        assert_eq!(last.used.count_ones(), 5);
        // With the sensor gone the solution is exact again.
        assert!((Vector3::from(last.f_body_mps2) - f).norm() < 1e-9);
        assert_eq!(last.detected, 0);
    }
}

#[test]
fn a_10mg_bias_is_detected_but_not_isolated_by_the_classical_scheme() {
    let mut w = Weigher::new(config());
    let mut ev = Vec::new();
    for seq in 0..100 {
        let e = w.step(&frame(seq, Vector3::new(20.0, 0.0, 0.0), Some((2, 10.0 * MG_MPS2))), &mut ev).unwrap();
        assert_eq!(e.blamed, 3);
    }
    assert_eq!(w.isolated(), 0);
    assert_eq!(ev.iter().filter(|e| e.kind == EventKind::Detected as u32).count(), 1);
}

#[test]
fn reconfiguration_down_to_no_solution() {
    let mut w = Weigher::new(config());
    let mut ev = Vec::new();
    let f = Vector3::new(10.0, 1.0, 2.0);
    let mut c = frame(0, f, None);
    c.valid = 0b001_111;
    let e = w.step(&c, &mut ev).unwrap();
    assert_eq!(FdiMode::from_code(e.mode), FdiMode::DetectOnly);
    c.seq = 1;
    c.valid = 0b000_111;
    let e = w.step(&c, &mut ev).unwrap();
    assert_eq!(FdiMode::from_code(e.mode), FdiMode::NoDetection);
    assert!((Vector3::from(e.f_body_mps2) - f).norm() < 1e-9);
    c.seq = 2;
    c.valid = 0b000_011;
    let e = w.step(&c, &mut ev).unwrap();
    assert_eq!(FdiMode::from_code(e.mode), FdiMode::NoSolution);
}

/// FW-6's five-sensor case: with one sensor already out (every choice of it), a fault on
/// any other is detected in its first frame, blamed on the right sensor and isolated after
/// the persistence, and the four left give the exact solution, in detect-only mode.
#[test]
fn five_sensors_detect_and_isolate_a_second_fault() {
    let f = Vector3::new(25.0, -0.5, 0.3);
    let persistence = config().isolation_persistence as u64;
    for out in 0..ACCELS {
        for k in (0..ACCELS).filter(|&k| k != out) {
            let mut w = Weigher::new(config());
            let mut ev = Vec::new();
            let mut last = None;
            for seq in 0..persistence + 5 {
                let mut c = frame(seq, f, Some((k, 0.5)));
                c.valid = ALL_ACCELS & !(1 << out);
                let e = w.step(&c, &mut ev).unwrap();
                if seq == 0 {
                    assert_eq!(FdiMode::from_code(e.mode), FdiMode::DetectIsolate, "five sensors isolate (out {out})");
                    assert_eq!((e.detected, e.blamed as usize), (1, k + 1), "out {out}, fault {k}");
                }
                last = Some(e);
            }
            let iso: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::Isolated as u32).collect();
            assert_eq!(iso.len(), 1, "out {out}, fault {k}");
            assert_eq!(iso[0].sensor as usize, k + 1);
            let last = last.unwrap();
            assert_eq!(last.used, ALL_ACCELS & !(1 << out) & !(1 << k));
            assert_eq!(FdiMode::from_code(last.mode), FdiMode::DetectOnly);
            assert!((Vector3::from(last.f_body_mps2) - f).norm() < 1e-9);
        }
    }
}

#[test]
fn four_sensors_detect_but_do_not_blame() {
    let mut w = Weigher::new(config());
    let mut ev = Vec::new();
    let mut c = frame(0, Vector3::new(10.0, 0.0, 0.0), Some((0, 0.5)));
    c.valid = 0b001_111;
    let e = w.step(&c, &mut ev).unwrap();
    assert_eq!(e.detected, 1);
    assert_eq!(e.blamed, 0);
    assert_eq!(w.isolated(), 0);
}

/// The parity test's σ is the sample's whole noise budget: white noise N·√f_s, the bias
/// instability and the quantization's q/√12, added in quadrature; the weighing gets the
/// white part and the bias apart. Distinct values make each term visible: N = 20 µg/√Hz at
/// 400 Hz (400 µg), 150 µg of bias instability, a 120 µg quantum (34.6 µg).
#[test]
fn the_noise_budget_comes_from_the_scenario() {
    let text = "name = \"t\"\nprofile = \"gto\"\nrate_hz = 400\n[sensors]\naccel_noise_ug_rthz = 20.0\naccel_bias_instability_ug = 150.0\naccel_quantization_ug = 120.0\n[fdi]\nclassical_isolation_mg = 30.0\n";
    let cfg = WeigherConfig::from_scenario(&Scenario::parse(text, "t").unwrap());
    let (white, bias, quant) = (400.0, 150.0, 120.0 / 12f64.sqrt());
    let close = |got: f64, want_ug: f64| (got / UG_MPS2 - want_ug).abs() < 1e-9 * want_ug;
    assert!(close(cfg.sigma_mps2, (white * white + bias * bias + quant * quant).sqrt()), "{}", cfg.sigma_mps2 / UG_MPS2);
    assert!(close(cfg.weighing.sigma_white_mps2, (white * white + quant * quant).sqrt()));
    assert!(close(cfg.weighing.sigma_bias_mps2, bias));
    assert!((cfg.classical_isolation_mps2 - 30.0 * MG_MPS2).abs() < 1e-15);
    assert_eq!(cfg.episode_gap_frames, 400);
    // Ideal sensors: a 1 µg floor keeps the test meaningful.
    let ideal = "name = \"t\"\nprofile = \"gto\"\n[sensors]\naccel_noise_ug_rthz = 0.0\naccel_bias_instability_ug = 0.0\naccel_quantization_ug = 0.0\n";
    let cfg = WeigherConfig::from_scenario(&Scenario::parse(ideal, "t").unwrap());
    assert!(close(cfg.sigma_mps2, 1.0) && close(cfg.weighing.sigma_white_mps2, 1.0));
}

/// Operator commands take effect at the frame they name, in the order of their frames
/// whatever the order they were given in: sensor 3 out from frame 5 (an `isolated` event,
/// cause commanded), back from frame 9 (a `reinstated` event marked −1), and the classical
/// scheme from frame 12 (a `reconfigured` event).
#[test]
fn operator_commands_take_effect_at_their_frame_in_frame_order() {
    let mut w = Weigher::new(WeigherConfig { scheme: Scheme::PROPOSED, ..config() });
    w.command(12, OperatorCommand::Weighted(false));
    w.command(9, OperatorCommand::Reinstate(2));
    w.command(5, OperatorCommand::Isolate(2));
    let f = Vector3::new(10.0, 2.0, -1.0);
    let mut ev = Vec::new();
    let used: Vec<SensorMask> = (0..14).map(|seq| w.step(&frame(seq, f, None), &mut ev).unwrap().used).collect();
    let without_3 = ALL_ACCELS & !(1 << 2);
    assert_eq!(
        used,
        [ALL_ACCELS, ALL_ACCELS, ALL_ACCELS, ALL_ACCELS, ALL_ACCELS, without_3, without_3, without_3, without_3]
            .into_iter()
            .chain([ALL_ACCELS; 5])
            .collect::<Vec<_>>()
    );
    let said: Vec<_> = ev.iter().map(|e| (e.kind, e.seq, e.sensor, e.value2)).collect();
    assert_eq!(
        said,
        [
            (EventKind::Isolated as u32, 5, 3, IsolationCause::Commanded as u32 as f64),
            (EventKind::Reinstated as u32, 9, 3, -1.0),
            (EventKind::Reconfigured as u32, 12, 0, 0.0),
        ]
    );
    assert!(!w.cfg.scheme.weighted_lse, "the classical scheme from frame 12");
}

/// The classical scheme after 20 frames of a 51-mg fault on sensor 5: isolated (persistence
/// passed), with the events raised and the specific force flown.
fn sensor_5_isolated_classically() -> (Weigher, Vec<EventFrame>, Vector3<f64>) {
    let mut w = Weigher::new(config());
    let mut ev = Vec::new();
    let f = Vector3::new(25.0, -0.5, 0.3);
    for seq in 0..20 {
        w.step(&frame(seq, f, Some((4, 0.5))), &mut ev);
    }
    assert_eq!(w.isolated(), 1 << 4);
    (w, ev, f)
}

/// The sensors isolated are what the weigher says it has isolated, and a reinstatement
/// undoes a classical isolation with its persistence count.
#[test]
fn a_classical_isolation_is_reported_and_undone_by_a_reinstatement() {
    let (mut w, mut ev, f) = sensor_5_isolated_classically();
    w.command(20, OperatorCommand::Reinstate(4));
    let e = w.step(&frame(20, f, None), &mut ev).unwrap();
    assert_eq!((w.isolated(), e.used), (0, ALL_ACCELS));
    // One faulty frame after the reinstatement does not isolate it again: the count starts over.
    w.step(&frame(21, f, Some((4, 0.5))), &mut ev);
    assert_eq!(w.isolated(), 0);
}

/// The sensor set decides the projector: a sensor flagged not valid does not enter the
/// parity test even when its sample is garbage, and the next frame with all six is tested
/// with all six (a projector kept from another set would miss the fault or invent one).
#[test]
fn the_parity_test_uses_the_frames_own_sensor_set() {
    let mut w = Weigher::new(config());
    let mut ev = Vec::new();
    let f = Vector3::new(12.0, 0.0, 3.0);
    assert_eq!(w.step(&frame(0, f, None), &mut ev).unwrap().detected, 0);
    let mut out = frame(1, f, Some((1, 100.0)));
    out.valid = ALL_ACCELS & !(1 << 1);
    let e = w.step(&out, &mut ev).unwrap();
    assert_eq!((e.detected, e.used), (0, ALL_ACCELS & !(1 << 1)), "a sensor not valid is not tested");
    let e = w.step(&frame(2, f, Some((1, 0.5))), &mut ev).unwrap();
    assert_eq!((e.detected, e.blamed), (1, 2), "all six again: the fault on sensor 2 is seen");
}

/// A valid-flagged sample that is not finite is left out of the frame with one `bad_frame`
/// event per episode: two bad frames in a row say it once, a good one ends the episode.
#[test]
fn an_unusable_sample_is_said_once_per_episode() {
    let mut w = Weigher::new(config());
    let mut ev = Vec::new();
    let f = Vector3::new(12.0, 0.0, 3.0);
    let bad = |seq| {
        let mut c = frame(seq, f, None);
        c.accel_mps2[3] = f64::NAN;
        c
    };
    for c in [bad(0), bad(1), frame(2, f, None), bad(3)] {
        let e = w.step(&c, &mut ev).unwrap();
        assert!(e.f_body_mps2.iter().all(|x| x.is_finite()));
    }
    let said: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::BadFrame as u32).map(|e| (e.seq, e.sensor)).collect();
    assert_eq!(said, [(0, 4), (3, 4)]);
}

/// The estimate is the frame's own: its seq, times and gyro increments are the comp
/// frame's in both schemes, and an interval or gyro the guard replaced is the replacement
/// (the last good interval; zero rotation for a gyro that is not finite).
#[test]
fn the_estimate_carries_its_frames_identity() {
    let f = Vector3::new(12.0, 0.0, 3.0);
    for scheme in [Scheme::CLASSICAL, Scheme::PROPOSED] {
        let mut w = Weigher::new(WeigherConfig { scheme, ..config() });
        let mut ev = Vec::new();
        let mut c = frame(7, f, None);
        (c.t_emit_ns, c.gyro_rad) = (123_456_789, [1e-4, -2e-4, 3e-4]);
        let e = w.step(&c, &mut ev).unwrap();
        assert_eq!((e.seq, e.t_ns, e.t_emit_ns, e.dt_ns, e.gyro_rad), (7, c.t_ns, 123_456_789, 2_500_000, c.gyro_rad), "{scheme:?}");
        let mut bad = frame(8, f, None);
        (bad.dt_ns, bad.gyro_rad) = (0, [f64::NAN, 0.0, 0.0]);
        let e = w.step(&bad, &mut ev).unwrap();
        assert_eq!((e.seq, e.dt_ns, e.gyro_rad), (8, 2_500_000, [0.0; 3]), "{scheme:?}");
    }
}

/// A sample whose sensor the compensator flagged not valid is never judged: garbage there
/// raises no `bad_frame` (the episode test below is about valid-flagged samples), and the
/// solution is the exact one of the five others.
#[test]
fn a_sample_flagged_not_valid_is_never_judged() {
    let mut w = Weigher::new(config());
    let mut ev = Vec::new();
    let f = Vector3::new(12.0, 0.0, 3.0);
    let mut c = frame(0, f, None);
    c.accel_mps2[1] = f64::NAN;
    c.valid = ALL_ACCELS & !(1 << 1);
    let e = w.step(&c, &mut ev).unwrap();
    assert!(ev.is_empty(), "{ev:?}");
    assert_eq!(e.used, ALL_ACCELS & !(1 << 1));
    assert!((Vector3::from(e.f_body_mps2) - f).norm() < 1e-9);
}

/// A sensor the calibrator condemned (the comp frame's `condemned`) is out of the solution
/// from that frame on, in both schemes, with one `isolated` event (cause condemned) — not
/// one per frame.
#[test]
fn a_condemned_sensor_is_out_from_its_frame_on_with_one_event() {
    let f = Vector3::new(12.0, 0.0, 3.0);
    for scheme in [Scheme::CLASSICAL, Scheme::PROPOSED] {
        let mut w = Weigher::new(WeigherConfig { scheme, ..config() });
        let mut ev = Vec::new();
        for seq in 0..10 {
            let mut c = frame(seq, f, None);
            c.condemned = if seq >= 3 { 1 << 4 } else { 0 };
            let e = w.step(&c, &mut ev).unwrap();
            let out = if seq >= 3 { 1 << 4 } else { 0 };
            assert_eq!((e.used, e.isolated), (ALL_ACCELS & !out, out), "{scheme:?} frame {seq}");
        }
        let said: Vec<_> = ev.iter().map(|e| (e.kind, e.seq, e.sensor, e.value2)).collect();
        assert_eq!(said, [(EventKind::Isolated as u32, 3, 5, IsolationCause::Condemned as u32 as f64)], "{scheme:?}");
    }
}

/// The classical estimate reports every sensor out whatever took it out, also where two
/// causes overlap: sensor 5 isolated by the weigher and then condemned, sensor 2 condemned
/// and commanded out; the weights are 1 on the four used and 0 on the others.
#[test]
fn the_classical_estimate_reports_every_sensor_out() {
    let (mut w, mut ev, f) = sensor_5_isolated_classically();
    w.command(20, OperatorCommand::Isolate(1));
    let mut c = frame(20, f, Some((4, 0.5)));
    c.condemned = (1 << 1) | (1 << 4);
    let e = w.step(&c, &mut ev).unwrap();
    assert_eq!((e.used, e.isolated), (0b101101, 0b010010));
    assert_eq!(e.weights, [1.0, 0.0, 1.0, 1.0, 0.0, 1.0]);
    assert!((Vector3::from(e.f_body_mps2) - f).norm() < 1e-9);
}

/// The parity test has n − 3 degrees of freedom (FW-3): a single fault b leaves
/// χ² = b²·(1 − P_ii)/σ² (b²/2σ² with all six), and a fault whose χ² lies between the
/// thresholds of n − 4 and n − 3 degrees of freedom fires for neither six nor five
/// sensors; 5 % past the right threshold it fires.
#[test]
fn the_parity_test_has_n_minus_3_degrees_of_freedom() {
    let f = Vector3::new(12.0, 0.0, 3.0);
    let sigma = config().sigma_mps2;
    let h = hexad_h();
    for valid in [ALL_ACCELS, ALL_ACCELS & !(1 << 0)] {
        let n = valid.count_ones() as usize;
        let k = 3;
        let p_kk = lse::Subset::of(&h, valid).map(|s| lse::solve_on(&h, &[0.0; 6], &s, &[1.0; 6]).unwrap().p_diag[k]).unwrap();
        let w0 = Weigher::new(config());
        let size = |chi2: f64| (chi2 * sigma * sigma / (1.0 - p_kk)).sqrt();
        for (chi2, fires) in [(0.5 * (w0.threshold(n - 4) + w0.threshold(n - 3)), false), (1.05 * w0.threshold(n - 3), true)] {
            let mut w = Weigher::new(config());
            let mut c = frame(0, f, Some((k, size(chi2))));
            c.valid = valid;
            let e = w.step(&c, &mut Vec::new()).unwrap();
            assert!((e.parity_chi2 - chi2).abs() < 1e-6 * chi2, "{} against {chi2}", e.parity_chi2);
            assert_eq!(e.detected == 1, fires, "{n} sensors, χ² {chi2}");
        }
    }
}

/// One `detected` event per episode (FW-3's events): a detection more than a second
/// (episode_gap_frames) after the last one starts a new episode, one exactly a second
/// after it does not. The event carries the blamed sensor's estimated error and the χ².
#[test]
fn a_detection_episode_ends_a_second_after_its_last_detection() {
    let f = Vector3::new(20.0, 0.0, 0.0);
    let gap = config().episode_gap_frames;
    let b = 10.0 * MG_MPS2; // detected, blamed, under the classical isolation threshold
    for (again, new_episode) in [(gap, false), (gap + 1, true)] {
        let mut w = Weigher::new(config());
        let mut ev = Vec::new();
        for seq in 0..=again {
            w.step(&frame(seq, f, (seq == 0 || seq == again).then_some((2, b))), &mut ev);
        }
        let det: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::Detected as u32).collect();
        assert_eq!(det.len(), if new_episode { 2 } else { 1 }, "again at {again}");
        assert_eq!(det[0].sensor, 3);
        assert!((det[0].value - b).abs() < 1e-9 && det[0].value2 > w.threshold(3), "{:?}", det[0]);
    }
}
