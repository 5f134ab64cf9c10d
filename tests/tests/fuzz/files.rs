//! The input files fed adversarial texts: generated documents (every known key with values
//! of every kind, unknown keys, duplicate keys, tables of the wrong kind) and random edits
//! of the real files. A text is either taken — and then everything built from it is sane —
//! or refused with errors that name the file, a field path of the text, and a message.

use crate::{FULL, SHORT, cases, config, report, took};
use icd::input::InputError;
use icd::scenario::Scenario;
use proptest::prelude::*;
use proptest::test_runner::TestRunner;
use std::time::Instant;

fn check<S: Strategy>(cases: u32, strategy: S, property: impl Fn(S::Value) -> Result<(), TestCaseError>) {
    let mut cfg = config(cases);
    cfg.source_file = Some(file!());
    if let Err(e) = TestRunner::new(cfg).run(&strategy, property) {
        panic!("{e}");
    }
}

/// A TOML value of any kind, plausible or not.
fn toml_value() -> impl Strategy<Value = String> {
    let float = prop_oneof![
        (-1e4..1e4f64).prop_map(|x| format!("{x:?}")),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e300".to_string()),
        Just("5e-324".to_string()),
        Just("-0.0".to_string()),
        // Finite extremes and any finite bit pattern (TOML writes the others as words).
        prop_oneof![
            Just(f64::MAX),
            Just(-1e300),
            Just(f64::MIN_POSITIVE / 4.0),
            any::<f64>().prop_map(|x| if x.is_finite() { x } else { 0.5 })
        ]
        .prop_map(|x| format!("{x:?}")),
    ];
    let int = prop_oneof![(-10i64..30_000).prop_map(|x| x.to_string()), any::<i64>().prop_map(|x| x.to_string())];
    let word = prop_oneof![
        Just("gto"),
        Just("polar"),
        Just("sine"),
        Just("static"),
        Just("bias"),
        Just("scale"),
        Just("second_order"),
        Just("drift"),
        Just("noise"),
        Just("stuck"),
        Just("dead"),
        Just("spike"),
        Just("kill"),
        Just("hang"),
        Just("slow"),
        Just("spin"),
        Just("calibrator"),
        Just("navigator"),
        Just("isolate"),
        Just("reinstate"),
        Just("scheme"),
        Just("classical"),
        Just("proposed"),
        Just(""),
        Just("é∞"),
    ]
    .prop_map(|w| format!("{w:?}"));
    let leaf = prop_oneof![4 => float, 3 => int, 3 => word, 1 => any::<bool>().prop_map(|b| b.to_string()), 1 => "[a-z]{0,8}".prop_map(|s| format!("\"{s}\""))];
    leaf.prop_recursive(2, 8, 3, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..3).prop_map(|v| format!("[{}]", v.join(", "))),
            proptest::collection::vec(("[a-z_]{1,6}", inner), 0..3)
                .prop_map(|v| format!("{{ {} }}", v.into_iter().map(|(k, x)| format!("{k} = {x}")).collect::<Vec<_>>().join(", "))),
        ]
    })
}

/// `key = value` lines, the keys drawn from `known` or made up; now and then a key twice.
fn lines(known: &'static [&'static str]) -> impl Strategy<Value = String> {
    let key = prop_oneof![8 => proptest::sample::select(known).prop_map(str::to_string), 1 => "[a-z_]{1,10}"];
    proptest::collection::vec((key, toml_value()), 0..6).prop_map(|v| v.into_iter().map(|(k, x)| format!("{k} = {x}\n")).collect())
}

const TOP: &[&str] = &["name", "profile", "duration_s", "rate_hz", "seed", "ground_calibration"];
const SCHEME: &[&str] = &["in_flight_calibration", "weighted_lse"];
const SENSORS: &[&str] = &[
    "accel_noise_ug_rthz",
    "accel_bias_instability_ug",
    "accel_bias_correlation_s",
    "accel_quantization_ug",
    "gyro_noise_deg_rth",
    "gyro_bias_deg_h",
];
const FDI: &[&str] = &["false_alarm_probability", "classical_isolation_mg", "isolation_persistence_samples"];
const CALIBRATION: &[&str] = &[
    "dead_band_ug",
    "isolation_limit_mg",
    "isolation_limit_ppm",
    "window_s",
    "min_fit_s",
    "attribution_window_s",
    "scale_memory_s",
    "lms_taps",
    "lms_step",
    "update_latency_frames",
];
const FAULT: &[&str] = &["sensor", "kind", "start_s", "magnitude", "end_s"];
const PROCESS_FAULT: &[&str] = &["process", "at_s", "action"];
const COMMAND: &[&str] = &["at_s", "action", "sensor", "scheme"];

/// A table `[name]` — or, now and then, the wrong kind `[[name]]`.
fn table(name: &'static str, keys: &'static [&'static str]) -> impl Strategy<Value = String> {
    (prop_oneof![6 => Just(false), 1 => Just(true)], lines(keys))
        .prop_map(move |(wrong, body)| if wrong { format!("[[{name}]]\n{body}") } else { format!("[{name}]\n{body}") })
}

/// Entries `[[name]]` — or, now and then, the wrong kind `[name]`.
fn entries(name: &'static str, keys: &'static [&'static str]) -> impl Strategy<Value = String> {
    proptest::collection::vec((prop_oneof![8 => Just(false), 1 => Just(true)], lines(keys)), 0..3).prop_map(move |v| {
        v.into_iter().map(|(wrong, body)| if wrong { format!("[{name}]\n{body}") } else { format!("[[{name}]]\n{body}") }).collect()
    })
}

/// A generated scenario document.
fn scenario_document() -> impl Strategy<Value = String> {
    let optional = |s: BoxedStrategy<String>| prop_oneof![Just(String::new()), s];
    (
        "[a-z0-9-]{1,12}",
        proptest::sample::select(&["gto", "polar", "sine", "static", "moon"][..]),
        lines(TOP),
        optional(table("scheme", SCHEME).boxed()),
        optional(table("sensors", SENSORS).boxed()),
        optional(table("fdi", FDI).boxed()),
        optional(table("calibration", CALIBRATION).boxed()),
        entries("fault", FAULT),
        entries("process_fault", PROCESS_FAULT),
        entries("command", COMMAND),
    )
        .prop_map(|(name, profile, top, scheme, sensors, fdi, cal, fault, pf, cmd)| {
            format!("name = \"{name}\"\nprofile = \"{profile}\"\n{top}{scheme}{sensors}{fdi}{cal}{fault}{pf}{cmd}")
        })
}

/// Random edits of a real text: characters removed, inserted (from what TOML and JSON are
/// made of), lines repeated or swapped.
fn edited(texts: Vec<String>) -> impl Strategy<Value = String> {
    let edit = (0usize..4, any::<prop::sample::Index>(), any::<prop::sample::Index>(), "[=\\[\\]{}\",.:#\n 0-9eE+\\-nafitru]{0,6}");
    (proptest::sample::select(texts), proptest::collection::vec(edit, 1..5)).prop_map(|(text, edits)| {
        let mut chars: Vec<char> = text.chars().collect();
        for (kind, at, to, insert) in edits {
            if chars.is_empty() {
                break;
            }
            let i = at.index(chars.len());
            match kind {
                0 => {
                    let j = (i + to.index(8) + 1).min(chars.len());
                    chars.drain(i..j);
                }
                1 => {
                    chars.splice(i..i, insert.chars());
                }
                _ => {
                    let text: String = chars.iter().collect();
                    let mut lines: Vec<&str> = text.lines().collect();
                    let (a, b) = (at.index(lines.len()), to.index(lines.len()));
                    if kind == 2 {
                        lines.insert(b, lines[a]);
                    } else {
                        lines.swap(a, b);
                    }
                    chars = lines.join("\n").chars().collect();
                }
            }
        }
        chars.into_iter().collect()
    })
}

/// What an error must say (DESIGN §6, issue 11): its file, a field of the text (or the
/// whole file, or a key the file lacks), and a message.
fn errors_name_their_field(text: &str, origin: &str, errors: &[InputError]) -> Result<(), TestCaseError> {
    prop_assert!(!errors.is_empty(), "refused with no error");
    for e in errors {
        prop_assert_eq!(&e.file, origin);
        prop_assert!(!e.message.trim().is_empty(), "{e:?}");
        // The field path's first key is the file's (a key may itself hold a dot: then the
        // path is the key, verbatim).
        let head = e.field.split(['.', '[']).next().unwrap_or("");
        let named = e.field == "(file)"
            || text.contains(e.field.as_str())
            || (!head.is_empty() && text.contains(head))
            || e.message.contains("missing");
        prop_assert!(!e.field.is_empty() && named, "field {:?} is not in the text: {e}", e.field);
    }
    Ok(())
}

fn scenario_property(text: String, plan_ascents: bool) -> Result<(), TestCaseError> {
    took(1);
    match Scenario::parse(&text, "fuzz.toml") {
        Err(errors) => errors_name_their_field(&text, "fuzz.toml", &errors),
        Ok(s) => {
            prop_assert!(s.validate("fuzz.toml").is_empty());
            prop_assert!(s.frame_count() <= icd::guard::MAX_FLIGHT_FRAMES && icd::guard::DT_RANGE_NS.contains(&s.dt_ns()));
            let _ = s.describe();
            let w = fdi_weigher::WeigherConfig::from_scenario(&s);
            prop_assert!(w.sigma_mps2.is_finite() && w.sigma_mps2 > 0.0);
            let c = calibrator::CalibratorConfig::from_scenario(&s);
            prop_assert!(c.sigma_error_mps2.is_finite() && c.window_frames > 0);
            // Building the flight (the ascent's steering is solved: milliseconds) for the
            // stand profiles always, for an ascent when asked.
            if plan_ascents || !s.profile.reaches_orbit() {
                if let Err(errors) = supervisor::plan::FlightPlan::new(s, None, icd::run::Pace::Fast) {
                    // Only its ground calibration file can be wrong now.
                    prop_assert!(errors.iter().all(|e| e.field == "(file)"), "{:?}", errors);
                }
            }
            Ok(())
        }
    }
}

fn builtin_scenarios() -> Vec<String> {
    icd::scenario::BUILTIN.iter().map(|(_, t)| t.to_string()).collect()
}

fn fuzz_scenarios(cases: u32) {
    let started = Instant::now();
    let texts = prop_oneof![scenario_document(), edited(builtin_scenarios())];
    check(cases, (texts, proptest::bool::weighted(1.0 / 256.0)), |(text, plan)| scenario_property(text, plan));
    report("scenario parser", cases, started);
}

fn ground_document() -> impl Strategy<Value = String> {
    const ACCEL: &[&str] = &["sensor", "c0_mps2", "c1", "c2_per_mps2"];
    let entry = (1u32..=7, lines(ACCEL)).prop_map(|(s, body)| format!("[[accel]]\nsensor = {s}\n{body}"));
    proptest::collection::vec(entry, 0..8).prop_map(|v| v.concat())
}

fn fuzz_ground_calibrations(cases: u32) {
    let started = Instant::now();
    let builtin = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ground-calibration.toml")).unwrap();
    let texts = prop_oneof![ground_document(), edited(vec![builtin])];
    check(cases, texts, |text| match (took(1), icd::calibration::GroundCalibration::parse(&text, "ground.toml")).1 {
        Err(errors) => errors_name_their_field(&text, "ground.toml", &errors),
        Ok(g) => {
            prop_assert_eq!(g.accel.iter().map(|a| a.sensor).collect::<Vec<_>>(), vec![1, 2, 3, 4, 5, 6]);
            prop_assert!(g.accel.iter().all(|a| a.c0_mps2.is_finite() && a.c1.is_finite() && a.c2_per_mps2.is_finite()));
            Ok(())
        }
    });
    report("ground-calibration parser", cases, started);
}

/// A JSON value of any kind (JSON has no NaN: the extremes and the wrong kinds instead).
fn json_value() -> impl Strategy<Value = serde_json::Value> {
    use serde_json::{Value, json};
    let leaf = prop_oneof![
        4 => (0u64..50_000).prop_map(|x| json!(x)),
        1 => any::<u64>().prop_map(|x| json!(x)),
        1 => any::<i64>().prop_map(|x| json!(x)),
        2 => (-1e4..1e4f64).prop_map(|x| json!(x)),
        1 => prop_oneof![Just(1e308), Just(-1e308), Just(5e-324)].prop_map(|x| json!(x)),
        1 => Just(Value::Null),
        1 => any::<bool>().prop_map(|b| json!(b)),
        1 => "[a-z]{0,4}".prop_map(|s| json!(s)),
    ];
    leaf.prop_recursive(2, 12, 4, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..7).prop_map(Value::Array),
            proptest::collection::vec(("[a-z_]{1,6}", inner), 0..3).prop_map(|v| Value::Object(v.into_iter().collect())),
        ]
    })
}

fn resume_document() -> impl Strategy<Value = String> {
    use serde_json::{Map, Value, json};
    let valid = icd::run::Resume {
        from_seq: 1000,
        nav: Some(icd::frames::NavFrame {
            seq: 999,
            q_body_to_eci: [1.0, 0.0, 0.0, 0.0],
            r_eci_m: [6.4e6, 0.0, 0.0],
            ..Default::default()
        }),
        coeff_updates: vec![icd::frames::CoeffUpdate { version: 1, sensors: 1, effective_seq: 900, ..Default::default() }],
        watermark_seq: 990,
        ..Default::default()
    };
    let base = serde_json::to_value(&valid).unwrap();
    let keys: Vec<String> = base.as_object().unwrap().keys().cloned().chain(["extra".to_string()]).collect();
    // Each key kept, dropped or given any value; an entry of the nav frame or an update
    // given any value.
    (proptest::collection::vec((0u8..4, json_value()), keys.len()), any::<prop::sample::Index>(), json_value()).prop_map(
        move |(choices, inner, any_value)| {
            let mut doc = Map::new();
            for (key, (choice, value)) in keys.iter().zip(choices) {
                match (choice, base.get(key)) {
                    (0 | 1, Some(v)) => {
                        doc.insert(key.clone(), v.clone());
                    }
                    (2, _) => {
                        doc.insert(key.clone(), value);
                    }
                    _ => {}
                }
            }
            if let Some(Value::Object(nav)) = doc.get_mut("nav") {
                let k = nav.keys().nth(inner.index(nav.len().max(1))).cloned();
                if let Some(k) = k {
                    nav.insert(k, any_value.clone());
                }
            }
            if let Some(Value::Array(list)) = doc.get_mut("coeff_updates") {
                if let Some(Value::Object(u)) = list.first_mut() {
                    let k = u.keys().nth(inner.index(u.len().max(1))).cloned();
                    if let Some(k) = k {
                        u.insert(k, any_value);
                    }
                }
                list.push(json!({"watermark_seq": 1}));
            }
            serde_json::to_string(&Value::Object(doc)).unwrap()
        },
    )
}

fn resume_property(text: String) -> Result<(), TestCaseError> {
    took(1);
    const FRAMES: u64 = 480_000;
    match icd::run::Resume::parse(&text, "resume.json", FRAMES) {
        Err(e) => errors_name_their_field(&text, "resume.json", &[e]),
        Ok(r) => {
            prop_assert!(r.from_seq <= FRAMES);
            // What the restarted stages make of it.
            let ground = icd::calibration::GroundCalibration::builtin();
            let mut comp = compensator::Compensator::in_loop(&ground, 128).resumed(r.from_seq, &r.coeff_updates, r.watermark_seq);
            let _ = comp.ready_for(r.from_seq);
            let raw = icd::frames::RawFrame { seq: r.from_seq, dt_ns: 2_500_000, accel_mps2: [5.0; 6], ..Default::default() };
            if let Some(c) = comp.step(&raw, &mut Vec::new()) {
                prop_assert!(c.accel_mps2.iter().all(|a| a.is_finite()));
            }
            if let Some(last) = &r.nav {
                let mut nav = navigator::Navigator::restore(last);
                let e = icd::frames::EstFrame { seq: r.from_seq, dt_ns: 2_500_000, f_body_mps2: [9.8, 0.0, 0.0], ..Default::default() };
                if let Some(n) = nav.step(&e, &mut Vec::new()) {
                    prop_assert!(n.r_eci_m.iter().chain(&n.v_eci_mps).all(|x| x.is_finite()), "{:?}", n);
                }
            }
            Ok(())
        }
    }
}

fn fuzz_resume_files(cases: u32) {
    let started = Instant::now();
    let valid = serde_json::to_string(&icd::run::Resume { from_seq: 10, ..Default::default() }).unwrap();
    check(cases, prop_oneof![3 => resume_document(), 1 => edited(vec![valid])], resume_property);
    report("resume file", cases, started);
}

const CAMPAIGN_TOP: &[&str] = &["name", "runs", "seed", "scenario"];
const FAMILY: &[&str] = &["name", "weight", "faults", "kinds", "bias_mg", "scale_ppm", "start_s", "geometry"];

/// A generated campaign document: every known key with values of every kind, ranges of any
/// shape, families of the wrong table kind.
fn campaign_document() -> impl Strategy<Value = String> {
    let range = prop_oneof![
        (0.01..20.0f64, 0.01..20.0f64).prop_map(|(a, b)| format!("[{a:?}, {b:?}]")),
        Just("[0.3, 10.0]".to_string()),
        Just("[10.0, 0.3]".to_string()),
        Just("[nan, 1.0]".to_string()),
        Just("[1.0]".to_string()),
        toml_value(),
    ];
    let family = (
        "[a-z-]{1,8}",
        prop_oneof![Just(0u32), Just(1), Just(2), Just(3)],
        proptest::sample::subsequence(&["\"bias\"", "\"scale\"", "\"stuck\""][..], 0..3),
        range.clone(),
        range.clone(),
        range,
        proptest::sample::select(&["adjacent", "120", "opposite", "any", "90"][..]),
        lines(FAMILY),
        prop_oneof![8 => Just(false), 1 => Just(true)],
    )
        .prop_map(|(name, faults, kinds, bias, scale, start, geometry, extra, wrong)| {
            let head = if wrong { "[family]" } else { "[[family]]" };
            format!("{head}\nname = \"{name}\"\nfaults = {faults}\nkinds = [{}]\nbias_mg = {bias}\nscale_ppm = {scale}\nstart_s = {start}\ngeometry = \"{geometry}\"\n{extra}", kinds.join(", "))
        });
    (lines(CAMPAIGN_TOP), proptest::collection::vec(family, 0..4), 0u32..2_000).prop_map(|(top, families, runs)| {
        format!("name = \"c\"\nruns = {runs}\nseed = 3\nscenario = \"gto-nominal\"\n{top}{}", families.concat())
    })
}

fn campaign_property(text: String) -> Result<(), TestCaseError> {
    took(1);
    match icd::campaign::CampaignFile::parse(&text, "campaign.toml") {
        Err(errors) => errors_name_their_field(&text, "campaign.toml", &errors),
        Ok(c) => {
            // What a taken file draws keeps its families' ranges (the first runs of it).
            for r in 0..c.runs.min(4) {
                let d = supervisor::campaign::draw::draw(&c, r);
                let f = &c.families[d.family];
                prop_assert_eq!(d.faults.len(), f.faults as usize);
                for fault in &d.faults {
                    let m = fault.magnitude.unwrap_or(f64::NAN);
                    prop_assert!(m.is_finite() && m > 0.0 && (1..=6).contains(&fault.sensor) && fault.start_s.is_finite(), "{:?}", d);
                }
            }
            Ok(())
        }
    }
}

fn fuzz_campaign_files(cases: u32) {
    let started = Instant::now();
    let mc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/mc-1000.toml")).unwrap();
    check(cases, prop_oneof![campaign_document(), edited(vec![mc])], campaign_property);
    report("campaign file", cases, started);
}

#[test]
fn campaign_file() {
    fuzz_campaign_files(cases(SHORT));
}

#[test]
#[ignore = "the full pass"]
fn full_campaign_file() {
    fuzz_campaign_files(cases(FULL));
}

#[test]
fn scenario_parser() {
    fuzz_scenarios(cases(SHORT));
}

#[test]
fn ground_calibration_parser() {
    fuzz_ground_calibrations(cases(SHORT));
}

#[test]
fn resume_file() {
    fuzz_resume_files(cases(SHORT));
}

#[test]
#[ignore = "the full pass: about a minute per target (FUZZING.md)"]
fn full_scenario_parser() {
    fuzz_scenarios(cases(FULL));
}

#[test]
#[ignore = "the full pass"]
fn full_ground_calibration_parser() {
    fuzz_ground_calibrations(cases(FULL));
}

#[test]
#[ignore = "the full pass"]
fn full_resume_file() {
    fuzz_resume_files(cases(FULL));
}
