//! Physics of whole flights, through the in-process pipeline (the same stage code as the
//! process graph; the graph's equality to it is proven in the `tests` crate).

use icd::run::Pace;
use icd::scenario::Scenario;
use supervisor::plan::FlightPlan;
use supervisor::report::Report;

const CLASSICAL: &str = "[scheme]\nin_flight_calibration = false\nweighted_lse = false\n";

fn fly(text: &str) -> Report {
    let s = Scenario::parse(text, "test").unwrap();
    supervisor::fly_inproc(&FlightPlan::new(s, None, Pace::Fast).unwrap())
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
/// not isolated by the classical scheme, costs hundreds to thousands of km of apogee.
#[test]
fn ten_mg_bias_on_any_sensor_costs_300_to_3000_km_of_apogee_in_the_classical_scheme() {
    for k in 1..=6 {
        let r = fly(&format!(
            "name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}[[fault]]\nsensor = {k}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n"
        ));
        let err = r.injection.as_ref().unwrap().error.apogee_km.abs();
        assert!((300.0..=3000.0).contains(&err), "sensor {k}: {}", r.summary());
        assert!(r.sensors.iter().all(|s| !s.isolated), "classical threshold must not isolate 10 mg");
        let detected: Vec<_> = r.events.iter().filter(|e| e.kind == "detected").collect();
        assert_eq!(detected[0].sensor, Some(k), "the parity test blames the faulty sensor");
        assert!(detected[0].t_s >= 100.0 && detected[0].t_s < 100.05, "detected within 50 ms of onset: {}", detected[0].t_s);
    }
}

/// A hard failure is isolated by the classical scheme, and the flight continues on five.
#[test]
fn a_dead_sensor_is_isolated_and_the_flight_goes_on() {
    let r = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}[[fault]]\nsensor = 5\nkind = \"dead\"\nstart_s = 50.0\n"));
    assert!(r.sensors[4].isolated && r.sensors[4].weight == 0.0);
    assert!(r.sensors.iter().filter(|s| s.isolated).count() == 1);
    let iso = r.events.iter().find(|e| e.kind == "isolated").unwrap();
    assert_eq!(iso.sensor, Some(5));
    assert!(iso.t_s < 50.1);
    // Isolated within a few frames: the navigation barely notices.
    assert!(r.injection.as_ref().unwrap().error.apogee_km.abs() < 30.0, "{}", r.summary());
}

#[test]
fn the_polar_ascent_navigates_to_its_orbit() {
    let r = fly(&format!("name = \"t\"\nprofile = \"polar\"\n{CLASSICAL}"));
    let inj = r.injection.as_ref().unwrap();
    assert!((780.0..=880.0).contains(&inj.truth.perigee_km));
    assert!(inj.error.apogee_km.abs() < 5.0 && inj.error.perigee_km.abs() < 5.0, "{}", r.summary());
}

#[test]
fn a_test_stand_profile_has_no_injection() {
    let r = fly(&format!("name = \"t\"\nprofile = \"sine\"\nduration_s = 20.0\n{CLASSICAL}"));
    assert!(r.injection.is_none());
    assert_eq!(r.frames.navigated, 8000);
    assert!(r.final_nav_error.position_m < 10.0, "{}", r.summary());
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
    assert!(err(&weighted) <= err(&nominal) + 5.0, "{}", weighted.summary());
    assert!(err(&weighted) * 100.0 <= err(&classical), "{} vs {}", err(&weighted), err(&classical));
    let iso = weighted.events.iter().find(|e| e.kind == "isolated").unwrap();
    assert_eq!(iso.sensor, Some(3));
    assert!(iso.t_s >= 100.0 && iso.t_s < 100.01, "out within a few frames: {}", iso.t_s);
}

/// Fault-free flights with navigation-grade sensors and the whole proposed scheme: no
/// weight below 100 %, no isolation, no coefficient update (20 seeds).
#[test]
fn fault_free_flights_keep_every_weight_and_coefficient() {
    for seed in 1..=20 {
        let r = fly(&format!("name = \"t\"\nprofile = \"gto\"\nseed = {seed}\n{PROPOSED}"));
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
    assert!(apogee_error(&with) <= apogee_error(&nominal) + 5.0, "{}", with.summary());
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
    for (j, k, separable) in [(1u32, 2u32, false), (1, 3, false), (1, 4, true)] {
        let faults = format!(
            "[[fault]]\nsensor = {j}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 0.25\n[[fault]]\nsensor = {k}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 0.4\n"
        );
        let without = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{CLASSICAL}{faults}"));
        let with = fly(&format!("name = \"t\"\nprofile = \"gto\"\n{PROPOSED}{faults}"));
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
    for (profile, faults, nominal) in cases {
        let without = apogee_error(&fly(&format!("name = \"t\"\nprofile = \"{profile}\"\n{CLASSICAL}{faults}")));
        let with = apogee_error(&fly(&format!("name = \"t\"\nprofile = \"{profile}\"\n{PROPOSED}{faults}")));
        assert!(with * 10.0 <= without, "{profile} {faults}: {with} vs {without}");
        assert!(with <= 2.0 * nominal + 2.0, "{profile} {faults}: {with} km vs fault-free {nominal} km");
    }
}
