//! Physics of whole flights, through the lockstep driver: the same stage code as the process
//! graph, called in sequence on one thread (the graph's, the in-process pipeline's and the
//! lockstep's bit-identity is proven in the `tests` crate, `graph.rs`). One thread per flight
//! keeps both cores busy with the test harness's two threads; the in-process pipeline's six
//! threads per flight contended for them (measured beside two mutation runs, 2026-12-24:
//! 99 s wall and 83 CPU-s through the in-process pipeline, 42 s and 53 CPU-s in lockstep;
//! in the README's test command on a quiet machine, 38 s before and 25 s after; 21.5 s with
//! the shared references flown once and each test's flights spread over the cores).

use icd::run::Pace;
use icd::scenario::Scenario;
use sensor_emulator::{Emulator, Recorded};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, OnceLock};
use supervisor::plan::FlightPlan;
use supervisor::report::Report;

const CLASSICAL: &str = "[scheme]\nin_flight_calibration = false\nweighted_lse = false\n";

/// Integrated once per profile, rate and length in this test process: the truth depends on
/// nothing else (no seed, no fault moves the vehicle), and its replay hands the emulator
/// the very motions it would integrate itself — the campaign's flights do the same, and
/// `tests/tests/campaign.rs` proves them bit for bit against the process graph. A third of
/// a lockstep GTO flight's CPU is that integration (perf, 2026-12-24).
fn truth_of(s: &Scenario) -> Recorded {
    type Integrated = Arc<OnceLock<Recorded>>;
    static TRUTHS: Mutex<BTreeMap<(&'static str, u32, u64), Integrated>> = Mutex::new(BTreeMap::new());
    let key = (s.profile.name(), s.rate_hz, s.frame_count());
    let once = TRUTHS.lock().unwrap().entry(key).or_default().clone();
    once.get_or_init(|| Recorded::of(s)).replay()
}

/// A flight is deterministic (the same text, the same report), and several tests fly the
/// same references (the fault-free flights of each scheme, the classical 10-mg case): each
/// text is flown once in this test process, by the first test to ask.
fn fly(text: &str) -> Report {
    type Flown = Arc<OnceLock<Report>>;
    static FLOWN: Mutex<BTreeMap<String, Flown>> = Mutex::new(BTreeMap::new());
    let once = FLOWN.lock().unwrap().entry(text.to_string()).or_default().clone();
    once.get_or_init(|| {
        let s = Scenario::parse(text, "test").unwrap();
        let plan = FlightPlan::new(s, None, Pace::Fast).unwrap();
        let emulator = Emulator::with_trajectory(&plan.run.scenario, &plan.run.ground, Box::new(truth_of(&plan.run.scenario)));
        supervisor::fly_lockstep_with(&plan, emulator)
    })
    .clone()
}

/// Flies every text, a flight per core at a time, the reports in the texts' order: a test
/// of many flights keeps both cores busy to its end instead of leaving one idle while the
/// harness has no other test to give it.
fn fly_each(texts: &[String]) -> Vec<Report> {
    supervisor::parallel::map_on_every_core(texts, |text| fly(text))
}

/// Fault-free GTO ascent with accelerometer white noise only: the strapdown navigation
/// and its numerics hold the apogee to better than 2 km after 1200 s of powered flight.
#[test]
fn fault_free_gto_with_white_noise_only_keeps_apogee_within_2_km() {
    let r = fly(&format!(
        "name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}[sensors]\naccel_bias_instability_ug = 0.0\ngyro_noise_deg_rth = 0.0\ngyro_bias_deg_h = 0.0\n"
    ));
    let inj = r.injection.as_ref().expect("gto reaches orbit");
    assert!(inj.error.apogee_km.abs() < 2.0, "{}", r.summary());
    assert!(inj.error.perigee_km.abs() < 1.0, "{}", r.summary());
    assert_eq!(r.frames.dropped, 0);
    assert!(r.events.is_empty(), "no false alarm: {:?}", r.events);
}

/// The paper's table 1 without in-flight calibration: 10 mg on any one sensor from 100 s,
/// not isolated by the classical scheme (its limit is 30 mg), goes into the solution as
/// H⁺·b = ½·h_k·b: a force error the navigation integrates, linearly up to a second-order
/// term q of relative size about that of the error against the orbit, |d|/r_a (r_a =
/// 42 378 km; measured on sensor 1: q/d = 5 % at d = 2450 km, d/r_a = 5.8 %). With
/// d(b) = L·b + q·b² against the fault-free flight of the same seed: d(10) − 2·d(5) = q/2
/// and d(10) + d(−10) = 2q, each held to twice that estimate of q (2·d²/r_a and 4·d²/r_a);
/// a sign lost or a magnitude misread breaks them by the whole of d. Its size
/// is bounded by putting all of ½·b along the velocity for the whole burn from the onset:
/// 61.5 km of apogee per m/s (∂r_a/∂v_p = v_p(r_a + r_p)²/μ) × ½·98 mm/s²·1100 s ≈ 3300 km.
#[test]
fn a_10mg_bias_goes_into_the_classical_solution_and_its_apogee_error_is_linear_in_it() {
    let text = |k: u32, mg: f64| {
        let fault = if mg == 0.0 {
            String::new()
        } else {
            // `{mg:?}` writes 10.0: the very text of the classical 10-mg flights of the two
            // calibration tests below, so sensor 3's is flown once for all three.
            format!("[[fault]]\nsensor = {k}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = {mg:?}\n")
        };
        format!("name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}{fault}")
    };
    let mut texts = vec![text(1, 0.0)];
    for k in 1..=6 {
        texts.extend([text(k, 10.0), text(k, 5.0), text(k, -10.0)]);
    }
    let flown = fly_each(&texts);
    let apogee = |i: usize| flown[i].injection.as_ref().unwrap().error.apogee_km;
    let nominal = apogee(0);
    for k in 1..=6 {
        let i = 1 + 3 * (k as usize - 1);
        let (e10, r, e5, em10) = (apogee(i), &flown[i], apogee(i + 1), apogee(i + 2));
        let (d10, d5, dm10) = (e10 - nominal, e5 - nominal, em10 - nominal);
        assert!(d10.abs() <= 3300.0, "sensor {k}: {d10} km");
        let q = d10 * d10 / 42_378.0;
        assert!((d10 - 2.0 * d5).abs() <= 2.0 * q, "sensor {k}: 10 mg {d10} km, 5 mg {d5} km");
        assert!((d10 + dm10).abs() <= 4.0 * q, "sensor {k}: +10 mg {d10} km, −10 mg {dm10} km");
        assert!(r.sensors.iter().all(|s| !s.isolated), "classical threshold must not isolate 10 mg");
        let detected: Vec<_> = r.events.iter().filter(|e| e.kind == "detected").collect();
        assert_eq!(detected[0].sensor, Some(k), "the parity test blames the faulty sensor");
        assert!(detected[0].t_s >= 100.0 && detected[0].t_s < 100.05, "detected within 50 ms of onset: {}", detected[0].t_s);
    }
}

/// A hard failure is isolated by the classical scheme, and the flight continues on five.
/// Until it is out, the dead sensor reads 0 where it should read its input m = h·f, at most
/// cos 54.7° × 4 g ≈ 22.6 m/s² (the first stage's peak thrust), and the LSE passes half of
/// that on (H⁺ = Hᵀ/2): a velocity error of at most ½·22.6 m/s²·(t_iso − t_fault). At
/// injection a velocity error costs at most ∂r_a/∂v_p = v_p(r_a + r_p)²/μ ≈ 61.5 km of
/// apogee per m/s. On five sensors afterwards the noise floor moves by less than 2 km (the
/// campaign's fault-free spread is 1.9 km at the median). So the apogee error stays within
/// the fault-free flight's + 61.5·½·22.6·(t_iso − t_fault) + 2 km.
#[test]
fn a_dead_sensor_is_isolated_and_the_flight_goes_on() {
    let nominal = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}"));
    let r = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}[[fault]]\nsensor = 5\nkind = \"dead\"\nstart_s = 50.0\n"));
    assert!(r.sensors[4].isolated && r.sensors[4].weight == 0.0);
    assert!(r.sensors.iter().filter(|s| s.isolated).count() == 1);
    let iso = r.events.iter().find(|e| e.kind == "isolated").unwrap();
    assert_eq!(iso.sensor, Some(5));
    // Persistence of 10 samples at 400 Hz: 25 ms, and a frame or two of pipeline.
    assert!(iso.t_s - 50.0 < 0.03, "isolated at {}", iso.t_s);
    let err = |r: &Report| r.injection.as_ref().unwrap().error.apogee_km.abs();
    let bound = err(&nominal) + 61.5 * 0.5 * 22.6 * (iso.t_s - 50.0) + 2.0;
    assert!(err(&r) <= bound, "{} km, bound {bound} km: {}", err(&r), r.summary());
}

/// The polar ascent, fault-free with navigation-grade sensors: the LSE leaves each axis
/// σ_b/√2 ≈ 7 µg of bias instability (H⁺ = Hᵀ/2, six sensors of 10 µg); along the track
/// for the ~1000 s of powered flight that is 0.07 m/s, and on an 820-km circular orbit an
/// along-track δv raises the far side by 2·(2a/v)·δv ≈ 3.9 km per m/s: 0.27 km at one σ.
/// Three σ, 0.8 km, for apogee and perigee alike (on a circular orbit they share the one
/// along-track error); the old bound, 5 km, admitted 1.3 m/s.
#[test]
fn the_polar_ascent_navigates_to_its_orbit() {
    let r = fly(&format!("name = \"t\"\nprofile = \"polar\"\n{CLASSICAL}"));
    let inj = r.injection.as_ref().unwrap();
    assert!((inj.truth.perigee_km - 820.0).abs() < 0.1 && (inj.truth.apogee_km - 820.0).abs() < 0.1, "{:?}", inj.truth);
    assert!(inj.error.apogee_km.abs() < 0.8 && inj.error.perigee_km.abs() < 0.8, "{}", r.summary());
}

/// A 20-s test stand flight: white noise 20 µg/√Hz leaves each axis (halved by the LSE's
/// variance, σ/√2) a position random walk of σ·t^{3/2}/√3 ≈ 7 mm; 10 µg of bias instability,
/// 7 µg per axis, ½·b·t² ≈ 14 mm; the gyros' angle random walk tilts gravity by < 1 mm. So
/// about 2 cm at one σ in 3-D; 10 cm is five σ. The old bound, 10 m, admitted a 5 mg bias
/// left in the solution for all 20 s (½·b·t²).
#[test]
fn a_test_stand_profile_has_no_injection() {
    let r = fly(&format!("name = \"t\"\nprofile = \"sine\"\nduration_s = 20.0\n{CLASSICAL}"));
    assert!(r.injection.is_none());
    assert_eq!(r.frames.navigated, 8000);
    assert!(r.final_nav_error.as_ref().expect("a flight with truth").position_m < 0.1, "{}", r.summary());
}

const WEIGHTED: &str = "[scheme]\nin_flight_calibration = false\nweighted_lse = true\n";

/// The paper's table 1 case with the proposed weigher (no calibration yet): the fault is
/// detected in its first frame and out of the solution within three, so the apogee error
/// is that of a fault-free flight — far below the classical scheme's.
#[test]
fn ten_mg_bias_is_suspended_at_once_by_the_proposed_weigher() {
    let fault = "[[fault]]\nsensor = 3\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n";
    let nominal = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{WEIGHTED}"));
    let classical = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}{fault}"));
    let weighted = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{WEIGHTED}{fault}"));
    let err = |r: &Report| r.injection.as_ref().unwrap().error.apogee_km.abs();
    // The bound for a fault handled: no worse than twice the fault-free error + 2 km.
    assert!(err(&weighted) <= 2.0 * err(&nominal) + 2.0, "{} vs fault-free {}", weighted.summary(), err(&nominal));
    assert!(err(&weighted) * 100.0 <= err(&classical), "{} vs {}", err(&weighted), err(&classical));
    let iso = weighted.events.iter().find(|e| e.kind == "isolated").unwrap();
    assert_eq!(iso.sensor, Some(3));
    assert!(iso.t_s >= 100.0 && iso.t_s < 100.01, "out within a few frames: {}", iso.t_s);
}

/// Fault-free flights with navigation-grade sensors and the whole proposed scheme: no
/// weight below 100 %, no isolation, no coefficient update (20 seeds).
#[test]
fn fault_free_flights_keep_every_weight_and_coefficient() {
    let texts: Vec<String> = (1..=20).map(|seed| format!("name = \"t\"\nprofile = \"gto\"\nseed = {seed}\n{PROPOSED}")).collect();
    for (r, seed) in fly_each(&texts).iter().zip(1..) {
        let changes: Vec<_> = r.events.iter().filter(|e| e.kind != "detected").collect();
        assert!(changes.is_empty(), "seed {seed}: {changes:?}");
        assert!(r.coefficient_updates.is_empty(), "seed {seed}: {:?}", r.coefficient_updates);
        assert!(r.sensors.iter().all(|s| s.weight == 1.0 && !s.isolated));
    }
}

const PROPOSED: &str = "[scheme]\nin_flight_calibration = true\nweighted_lse = true\n";

fn apogee_error(r: &Report) -> f64 {
    r.injection.as_ref().unwrap().error.apogee_km.abs()
}

/// The paper's table 1 with the loop closed: detected within 50 ms, out of the solution at
/// once, c0 estimated within 1 % within 10 s, the sensor back in the solution, and the
/// apogee error that of a fault-free flight — at least 100× below the classical scheme's.
#[test]
fn the_calibration_loop_removes_a_10mg_bias() {
    let fault = "[[fault]]\nsensor = 3\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n";
    let nominal = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{PROPOSED}"));
    let without = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}{fault}"));
    let with = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{PROPOSED}{fault}"));
    // The bound for a fault handled: no worse than twice the fault-free error + 2 km.
    assert!(apogee_error(&with) <= 2.0 * apogee_error(&nominal) + 2.0, "{} vs fault-free {}", with.summary(), apogee_error(&nominal));
    assert!(apogee_error(&with) * 100.0 <= apogee_error(&without), "{} vs {}", apogee_error(&with), apogee_error(&without));
    let detected = with.events.iter().find(|e| e.kind == "detected").unwrap();
    assert!(detected.t_s - 100.0 < 0.05 && detected.sensor == Some(3));
    let b = 10.0 * icd::MG_MPS2;
    let first = with.coefficient_updates.iter().find(|u| u.sensors.contains(&3)).expect("a correction of sensor 3");
    assert!(first.decided_t_s < 110.0, "decided at {}", first.decided_t_s);
    assert!((first.c0_mps2[2] - b).abs() < 0.01 * b, "c0 {} mg", first.c0_mps2[2] / icd::MG_MPS2);
    assert!(with.events.iter().any(|e| e.kind == "reinstated" && e.sensor == Some(3)));
    assert!(!with.sensors[2].isolated && with.sensors[2].weight == 1.0);
    assert_eq!(with.frames.dropped, 0);
}

/// Table 5's case — 250 µg and 400 µg on two sensors — adjacent, 120° apart and opposite.
/// Never worse than the classical scheme (issue 12: do no harm; 1 km is the campaign's harm
/// margin). The opposite pair's nearest rival explanation is 47 µg away in the parity space,
/// about 6σ of the calibrator's 30-s evidence (σ ≈ 8 µg: white noise averaged, the bias
/// instability's drift since the baseline): it is corrected on the right two sensors, to
/// within twice the fault-free error + 2 km. The adjacent pair has a twin 11.8 µg away and
/// the 120° pair one 23.6 µg away — within 3σ: each is said ambiguous (an event naming the
/// true pair) and no healthy sensor is corrected.
#[test]
fn two_small_faults_are_calibrated_out_on_the_right_sensors_or_said_ambiguous() {
    let nominal = apogee_error(&fly(&format!("name = \"t\"\nprofile = \"gto\"\n{PROPOSED}")));
    let pairs = [(1u32, 2u32, false), (1, 3, false), (1, 4, true)];
    let mut texts = Vec::new();
    for (j, k, _) in pairs {
        let faults = format!(
            "[[fault]]\nsensor = {j}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 0.25\n[[fault]]\nsensor = {k}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 0.4\n"
        );
        texts.extend([CLASSICAL, PROPOSED].map(|scheme| format!("name = \"t\"\nprofile = \"gto\"\n{scheme}{faults}")));
    }
    let flown = fly_each(&texts);
    for (pair, (j, k, separable)) in flown.chunks(2).zip(pairs) {
        let (without, with) = (&pair[0], &pair[1]);
        assert!(
            apogee_error(&with) <= apogee_error(&without) + 1.0,
            "pair {j},{k}: {} vs {} without",
            apogee_error(&with),
            apogee_error(&without)
        );
        let corrected: Vec<u32> = with.sensors.iter().filter(|s| s.c0_est_mps2.abs() > 0.1 * icd::MG_MPS2).map(|s| s.id).collect();
        assert!(corrected.iter().all(|s| *s == j || *s == k), "pair {j},{k}: a healthy sensor corrected: {corrected:?}");
        let truth = (1u8 << (j - 1)) | (1 << (k - 1));
        let said = with.events.iter().any(|e| e.kind == "ambiguous" && e.detail.contains(&format!("{j}+{k}")));
        if separable {
            assert_eq!(corrected, [j, k], "pair {j},{k}: {:?}", with.sensors);
            assert!(apogee_error(&with) <= 2.0 * nominal + 2.0, "pair {j},{k}: {} km vs fault-free {nominal} km", apogee_error(&with));
        } else {
            assert!(said, "pair {j},{k} ({truth:06b}) within noise of its twin: want an ambiguous event naming it: {:?}", with.events);
        }
    }
}

/// The target for scale-factor and combined faults: with calibration the apogee
/// error is at most a tenth of the error without, and no worse than twice the fault-free
/// flight's error + 2 km: 1000 ppm and 10 000 ppm on GTO (table 2), and the polar case
/// (table 3).
#[test]
fn scale_and_combined_faults_are_calibrated_out() {
    let gto_nominal = apogee_error(&fly(&format!("name = \"t\"\nprofile = \"gto\"\n{PROPOSED}")));
    let polar_nominal = apogee_error(&fly(&format!("name = \"t\"\nprofile = \"polar\"\n{PROPOSED}")));
    let cases = [
        ("gto", "[[fault]]\nsensor = 2\nkind = \"scale\"\nstart_s = 100.0\nmagnitude = 1000.0\n", gto_nominal),
        (
            "polar",
            "[[fault]]\nsensor = 4\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 2.0\n[[fault]]\nsensor = 4\nkind = \"scale\"\nstart_s = 100.0\nmagnitude = 1000.0\n",
            polar_nominal,
        ),
        ("gto", "[[fault]]\nsensor = 2\nkind = \"scale\"\nstart_s = 100.0\nmagnitude = 10000.0\n", gto_nominal),
    ];
    let texts: Vec<String> = cases
        .iter()
        .flat_map(|(profile, faults, _)| {
            [CLASSICAL, PROPOSED].map(|scheme| format!("name = \"t\"\nprofile = \"{profile}\"\n{scheme}{faults}"))
        })
        .collect();
    let flown = fly_each(&texts);
    for (pair, (profile, faults, nominal)) in flown.chunks(2).zip(cases) {
        let (without, with) = (apogee_error(&pair[0]), apogee_error(&pair[1]));
        assert!(with * 10.0 <= without, "{profile} {faults}: {with} vs {without}");
        assert!(with <= 2.0 * nominal + 2.0, "{profile} {faults}: {with} km vs fault-free {nominal} km");
    }
}

/// CA-8 in flight: a scale error is learnt as a scale error, not as a bias that lags the
/// input (that would end with c1 near zero and c0 of tens of mg at 40 m/s² of thrust).
/// 10 000 ppm on sensor 2 of the GTO ascent from 100 s. The bound is what the dead band
/// leaves: a split of the error between c0 and c1 that changes the correction by less than
/// 20 µg over the input span of the last window (~2 m/s² in 10 s of burn) is never
/// revisited, so c1 may stay off by up to 20 µg / 2 m/s² = 1e-4 (1 % of it), and c0 by that
/// times the input (≤ 10 m/s² along this sensor late in the burn: 100 µg). Measured: c1
/// 0.9 % low, c0 49 µg. Every other sensor is left alone.
#[test]
fn a_scale_error_is_learnt_as_a_scale_error() {
    let r = fly(&format!(
        "name = \"t\"\nprofile = \"gto\"\n{PROPOSED}[[fault]]\nsensor = 2\nkind = \"scale\"\nstart_s = 100.0\nmagnitude = 10000.0\n"
    ));
    let s = r.sensors.iter().find(|s| s.id == 2).expect("sensor 2");
    assert!((s.c1_est / 1e-2 - 1.0).abs() < 0.01, "c1 {} against 1e-2", s.c1_est);
    assert!(s.c0_est_mps2.abs() < 100.0 * icd::UG_MPS2, "c0 {} µg", s.c0_est_mps2 / icd::UG_MPS2);
    for other in r.sensors.iter().filter(|s| s.id != 2) {
        assert_eq!((other.c0_est_mps2, other.c1_est), (0.0, 0.0), "sensor {} left alone", other.id);
    }
}

/// A small scale fault late in the upper-stage burn (424 ppm on sensor 5 from 394 s, run 668
/// of `scenarios/mc-1000.toml`): at ~4 m/s² of thrust it shows 100 µg, where the sensor's two
/// neighbours explain all but 11 % of its parity signature; as the thrust grows it stands out.
/// It must be corrected on sensor 5 and the flight end at the campaign's floor — within 2 km
/// of its fault-free twin's apogee error. Measured before AT-6 and CA-13: held ambiguous for
/// the whole flight, 20 km off where the twin is 0.4 km off.
#[test]
fn a_small_late_scale_fault_is_corrected_as_the_thrust_grows() {
    let base = format!("name = \"t\"\nprofile = \"gto\"\nseed = 8943912344931325709\n{PROPOSED}");
    let twin = apogee_error(&fly(&base));
    let with = fly(&format!("{base}[[fault]]\nsensor = 5\nkind = \"scale\"\nstart_s = 394.474\nmagnitude = 423.7879\n"));
    let corrected: Vec<u32> = with.sensors.iter().filter(|s| s.c1_est.abs() > 100e-6).map(|s| s.id).collect();
    assert_eq!(corrected, [5], "{:?}", with.sensors);
    assert!(apogee_error(&with) <= twin + 2.0, "{} km against the twin's {twin} km", apogee_error(&with));
}
