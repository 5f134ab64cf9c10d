use super::*;

fn errors_of(text: &str) -> Vec<InputError> {
    Scenario::parse(text, "t.toml").expect_err("must be rejected")
}

#[test]
fn every_builtin_parses() {
    for (name, _) in BUILTIN {
        let (s, _) = Scenario::load(name).unwrap_or_else(|e| panic!("{name}: {e:?}"));
        assert_eq!(&s.name, name);
    }
    assert!(BUILTIN.iter().any(|(n, _)| *n == DEFAULT_SCENARIO));
}

#[test]
fn defaults_are_the_design_defaults() {
    let s = Scenario::parse("name = \"x\"\nprofile = \"gto\"\n", "t.toml").unwrap();
    assert_eq!(s.rate_hz, 400);
    assert_eq!(s.seed, 1, "DESIGN §7: seed = 1");
    assert_eq!(s.duration_s(), 1200.0);
    assert_eq!(s.frame_count(), 480_000);
    assert_eq!(s.scheme, Scheme::PROPOSED);
    assert_eq!(s.sensors.accel_noise_ug_rthz, 20.0);
    assert_eq!(s.sensors.accel_bias_instability_ug, 10.0);
    assert_eq!(s.sensors.accel_quantization_ug, 1.0);
}

#[test]
fn unknown_key_is_named() {
    let e = errors_of("name = \"x\"\nprofile = \"gto\"\nrat_hz = 400\n");
    assert_eq!(e[0].field, "rat_hz");
    assert!(e[0].message.contains("unknown field"), "{}", e[0].message);
    assert_eq!(e[0].file, "t.toml");
}

#[test]
fn unknown_key_in_a_table_is_named() {
    let e = errors_of("name = \"x\"\nprofile = \"gto\"\n[sensors]\naccel_noise = 3.0\n");
    assert_eq!(e[0].field, "sensors.accel_noise");
}

#[test]
fn wrong_kind_is_an_error() {
    let e = errors_of("name = \"x\"\nprofile = \"gto\"\nrate_hz = \"fast\"\n");
    assert_eq!(e[0].field, "rate_hz");
    assert!(e[0].message.contains("\"fast\"") && e[0].message.contains("want a whole number"), "{}", e[0].message);
    // IC-3: the field is the key, not the bad value; the message lists what is allowed.
    let e = errors_of("name = \"x\"\nprofile = \"moon\"\n");
    assert_eq!(e[0].field, "profile");
    assert!(e[0].message.contains("moon") && e[0].message.contains("gto") && e[0].message.contains("static"), "{}", e[0].message);
}

/// One case per kind of error (issue 11): the error names the file and the field path,
/// and says what is allowed.
#[test]
fn every_kind_of_error_names_the_field_path_and_what_is_allowed() {
    let base = "name = \"x\"\nprofile = \"gto\"\n";
    let fault = |extra: &str| format!("[[fault]]\nsensor = 1\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = 1.0\n{extra}");
    for (what, text, field, says) in [
        ("unknown key", format!("{base}rat_hz = 400\n"), "rat_hz", "rate_hz"),
        ("unknown key in a table", format!("{base}[sensors]\naccel_noise = 3.0\n"), "sensors.accel_noise", "accel_noise_ug_rthz"),
        ("unknown key in an entry", format!("{base}{}{}", fault(""), fault("colour = 1\n")), "fault[2].colour", "unknown field"),
        ("wrong type", format!("{base}rate_hz = \"fast\"\n"), "rate_hz", "whole number"),
        (
            "wrong type in an entry",
            format!("{base}{}[[fault]]\nsensor = 2\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = \"ten\"\n", fault("")),
            "fault[2].magnitude",
            "want a number",
        ),
        ("negative count", format!("name = \"x\"\nprofile = \"gto\"\nrate_hz = -5\n"), "rate_hz", "-5"),
        ("out of range", format!("{base}rate_hz = 3\n"), "rate_hz", "10..=20000"),
        (
            "out of range in an entry",
            format!("{base}{}[[fault]]\nsensor = 9\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = 1.0\n", fault("")),
            "fault[2].sensor",
            "1..6",
        ),
        ("missing key", "profile = \"gto\"\n".to_string(), "name", "missing"),
        ("missing key in an entry", format!("{base}[[fault]]\nsensor = 1\nstart_s = 1.0\n"), "fault[1].kind", "missing"),
        ("duplicate key", format!("{base}seed = 1\nseed = 2\n"), "seed", "twice"),
        (
            "duplicate key in a table",
            format!("{base}[sensors]\ngyro_bias_deg_h = 0.1\ngyro_bias_deg_h = 0.2\n"),
            "sensors.gyro_bias_deg_h",
            "twice",
        ),
        ("NaN", format!("{base}duration_s = nan\n"), "duration_s", "NaN"),
        ("infinity in a table", format!("{base}[fdi]\nclassical_isolation_mg = inf\n"), "fdi.classical_isolation_mg", "inf"),
        (
            "NaN in an entry",
            format!("{base}[[fault]]\nsensor = 1\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = nan\n"),
            "fault[1].magnitude",
            "NaN",
        ),
        ("wrong table kind", format!("{base}[[sensors]]\naccel_noise_ug_rthz = 3.0\n"), "sensors", "want one table [sensors]"),
        ("wrong table kind for entries", format!("{base}[fault]\nsensor = 1\n"), "fault", "[[fault]]"),
    ] {
        let e = errors_of(&text);
        assert_eq!(e[0].file, "t.toml", "{what}");
        assert_eq!(e[0].field, field, "{what}: {}", e[0]);
        assert!(e[0].message.contains(says), "{what}: {}", e[0]);
    }
}

#[test]
fn out_of_range_values_are_named() {
    let e = errors_of(
        "name = \"x\"\nprofile = \"gto\"\nrate_hz = 3\n[[fault]]\nsensor = 7\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n",
    );
    let fields: Vec<_> = e.iter().map(|e| e.field.as_str()).collect();
    assert_eq!(fields, ["rate_hz", "fault[1].sensor"]);
}

#[test]
fn magnitude_rules_follow_the_kind() {
    let e = errors_of("name = \"x\"\nprofile = \"gto\"\n[[fault]]\nsensor = 1\nkind = \"dead\"\nstart_s = 1.0\nmagnitude = 1.0\n");
    assert_eq!(e[0].field, "fault[1].magnitude");
    let e = errors_of("name = \"x\"\nprofile = \"gto\"\n[[fault]]\nsensor = 1\nkind = \"bias\"\nstart_s = 1.0\n");
    assert!(e[0].message.contains("mg"), "{}", e[0].message);
    let e = errors_of("name = \"x\"\nprofile = \"gto\"\n[[fault]]\nsensor = 1\nkind = \"bias\"\nstart_s = 5000.0\nmagnitude = 1.0\n");
    assert_eq!(e[0].field, "fault[1].start_s");
}

/// The edges of a fault's and a process fault's times and of a magnitude's sign, each
/// alone (a shard-1 sample of icd's mutants moved every one of them unseen): a duration
/// must be > 0, an end after the start (not at it), a bias may be negative, noise only
/// positive, a process fault at a time of the flight; a sensor counts from 1.
#[test]
fn the_edges_of_times_and_signs_are_where_the_design_puts_them() {
    let base = "name = \"x\"\nprofile = \"gto\"\n";
    let fault = |body: &str| format!("{base}[[fault]]\nsensor = 2\nstart_s = 10.0\n{body}");
    assert_eq!(errors_of(&format!("{base}duration_s = -5.0\n"))[0].field, "duration_s");
    assert_eq!(errors_of(&fault("kind = \"bias\"\nmagnitude = 1.0\nend_s = 10.0\n"))[0].field, "fault[1].end_s");
    assert_eq!(errors_of(&fault("kind = \"noise\"\nmagnitude = -0.5\n"))[0].field, "fault[1].magnitude");
    for ok in ["kind = \"bias\"\nmagnitude = -2.0\nend_s = 10.5\n", "kind = \"noise\"\nmagnitude = 0.5\n"] {
        let s = Scenario::parse(&fault(ok), "t.toml").unwrap_or_else(|e| panic!("{ok}: {e:?}"));
        assert_eq!(s.faults[0].index(), 1, "sensor 2 is index 1");
    }
    let process = |at: &str| format!("{base}[[process_fault]]\nprocess = \"navigator\"\nat_s = {at}\naction = \"kill\"\n");
    assert!(Scenario::parse(&process("3.0"), "t.toml").is_ok());
    assert_eq!(errors_of(&process("-1.0"))[0].field, "process_fault[1].at_s");
}

#[test]
fn process_fault_names_a_stage() {
    let e = errors_of("name = \"x\"\nprofile = \"gto\"\n[[process_fault]]\nprocess = \"gyro\"\nat_s = 3.0\naction = \"kill\"\n");
    assert_eq!(e[0].field, "process_fault[1].process");
}

#[test]
fn fault_magnitudes_convert_to_si() {
    let f = |kind, m| SensorFault { sensor: 1, kind, start_s: 0.0, magnitude: Some(m), end_s: None };
    assert!((f(FaultKind::Bias, 10.0).magnitude_si() - 0.0980665).abs() < 1e-15);
    assert!((f(FaultKind::Scale, 1000.0).magnitude_si() - 1e-3).abs() < 1e-18);
    // 1 µg/g² at 1 g is 1 µg.
    let c2 = f(FaultKind::SecondOrder, 1.0).magnitude_si();
    assert!((c2 * crate::G0_MPS2 * crate::G0_MPS2 - crate::UG_MPS2).abs() < 1e-18);
    // Drift in µg/s and noise density in µg/√Hz: 1 µg = 9.80665e-6 m/s².
    assert!((f(FaultKind::Drift, 2.0).magnitude_si() - 2.0 * 9.80665e-6).abs() < 1e-20);
    assert!((f(FaultKind::Noise, 3.0).magnitude_si() - 3.0 * 9.80665e-6).abs() < 1e-20);
    assert_eq!(SensorFault { kind: FaultKind::Dead, magnitude: None, ..f(FaultKind::Bias, 0.0) }.magnitude_si(), 0.0);
    // Sensors are numbered 1..6 as the paper does; the index counts from 0.
    assert_eq!([1, 6].map(|k| SensorFault { sensor: k, ..f(FaultKind::Bias, 1.0) }.index()), [0, 5]);
}

/// The names the file uses are the names reports and events say (DESIGN §7), and only the
/// ascents have an injection to report.
#[test]
fn profiles_and_fault_kinds_are_said_by_their_file_names() {
    for (p, name, orbit) in
        [(Profile::Gto, "gto", true), (Profile::Polar, "polar", true), (Profile::Sine, "sine", false), (Profile::Static, "static", false)]
    {
        assert_eq!((p.name(), p.reaches_orbit()), (name, orbit));
        let s = Scenario::parse(&format!("name = \"x\"\nprofile = \"{name}\"\n"), "t.toml").unwrap();
        assert_eq!(s.profile, p);
    }
    for (k, name) in [
        (FaultKind::Bias, "bias"),
        (FaultKind::Scale, "scale"),
        (FaultKind::SecondOrder, "second_order"),
        (FaultKind::Drift, "drift"),
        (FaultKind::Noise, "noise"),
        (FaultKind::Stuck, "stuck"),
        (FaultKind::Dead, "dead"),
        (FaultKind::Spike, "spike"),
    ] {
        assert_eq!(k.name(), name);
        let magnitude = if k.unit().is_some() { "magnitude = 1.0\n" } else { "" };
        let text = format!("name = \"x\"\nprofile = \"gto\"\n[[fault]]\nsensor = 1\nkind = \"{name}\"\nstart_s = 1.0\n{magnitude}");
        assert_eq!(Scenario::parse(&text, "t.toml").unwrap().faults[0].kind, k);
    }
}

/// A sample's white-noise σ is the density times √f_s (the mean over 1/f_s of noise of
/// density N): 20 µg/√Hz at 400 Hz is 400 µg; and the sample interval is whole ns.
#[test]
fn the_sample_noise_and_interval_follow_the_rate() {
    let s = SensorSpec::default();
    assert!((s.accel_white_sigma_mps2(400) - 400.0 * 9.80665e-6).abs() < 1e-15, "{}", s.accel_white_sigma_mps2(400));
    assert!((s.accel_white_sigma_mps2(100) - 200.0 * 9.80665e-6).abs() < 1e-15);
    let at = |rate: u32| Scenario::parse(&format!("name = \"x\"\nprofile = \"gto\"\nrate_hz = {rate}\n"), "t.toml").unwrap();
    assert_eq!([at(400).dt_ns(), at(1000).dt_ns(), at(20_000).dt_ns()], [2_500_000, 1_000_000, 50_000]);
}

/// `supervisor check` says every fault with its magnitude in its kind's unit (none for a
/// kind that takes none) and when it ends.
#[test]
fn a_description_says_each_fault_with_its_unit() {
    let s = Scenario::parse(
        "name = \"x\"\nprofile = \"gto\"\n[[fault]]\nsensor = 2\nkind = \"scale\"\nstart_s = 10.0\nmagnitude = 300.0\nend_s = 20.0\n\
         [[fault]]\nsensor = 5\nkind = \"dead\"\nstart_s = 30.0\n",
        "t.toml",
    )
    .unwrap();
    let d = s.describe();
    assert!(d.contains("  sensor fault: accelerometer 2 scale 300 ppm from 10 s until 20 s\n"), "{d}");
    assert!(d.contains("  sensor fault: accelerometer 5 dead from 30 s\n"), "{d}");
}
