//! The output contracts ship with the project (`schemas/*.schema.json`, JSON Schema draft
//! 2020-12): what the CLI writes keeps them, and each schema rejects a broken file. The
//! files the CLI commands write are checked where those commands are tested (`cli.rs`);
//! here a real report (an in-process flight of the default scenario, which reaches
//! injection) is checked, then broken in each of the ways a contract must catch.

mod common;

use common::*;
use icd::run::Pace;
use serde_json::{Value, json};
use tests::Contract;

fn default_flight_report() -> Value {
    let (s, dir) = icd::scenario::Scenario::load(icd::scenario::DEFAULT_SCENARIO).unwrap();
    let plan = supervisor::plan::FlightPlan::new(s, dir.as_deref(), Pace::Fast).unwrap();
    serde_json::to_value(supervisor::fly_inproc(&plan)).unwrap()
}

/// Breaks `doc` at a JSON pointer: removes the key (`None`) or replaces its value.
fn broken(doc: &Value, pointer: &str, with: Option<Value>) -> Value {
    let mut d = doc.clone();
    let (parent, key) = pointer.rsplit_once('/').unwrap();
    let target = d.pointer_mut(parent).unwrap_or_else(|| panic!("{parent} not in the document"));
    match (target, with) {
        (Value::Object(m), None) => {
            assert!(m.remove(key).is_some(), "{pointer} not in the document");
        }
        (Value::Object(m), Some(v)) => {
            assert!(m.insert(key.to_string(), v).is_some(), "{pointer} not in the document");
        }
        (Value::Array(a), Some(v)) => a[key.parse::<usize>().unwrap()] = v,
        _ => panic!("cannot break {pointer}"),
    }
    d
}

#[test]
fn every_schema_is_a_valid_draft_2020_12_schema_with_its_id() {
    for c in Contract::ALL {
        let s = c.schema();
        assert_eq!(s["$schema"], "https://json-schema.org/draft/2020-12/schema", "{}", c.name());
        assert_eq!(s["$id"], format!("{}{}.schema.json", tests::SCHEMA_BASE, c.name()));
        // Building a validator checks the schema against the meta-schema.
        let _ = c.violations(&Value::Null);
    }
}

#[test]
fn a_real_report_keeps_the_contract_and_each_break_of_it_is_rejected() {
    let report = default_flight_report();
    assert!(report["injection"].is_object(), "the default scenario reaches injection: its block is checked too");
    Contract::Report.assert_kept(&report, "the default flight's report");
    for (what, pointer, with) in [
        ("a report missing frames", "/frames", None),
        ("a string where a number belongs", "/frames/emitted", Some(json!("480000"))),
        ("a missing injection element", "/injection/truth/apogee_km", None),
        ("NaN written as null", "/injection/error/apogee_km", Some(Value::Null)),
        ("an unknown event kind", "/events/0/kind", Some(json!("exploded"))),
        ("a missing completed flag", "/completed", None),
        ("an end reason that is not text", "/end_reason", Some(json!(1))),
        ("a sensor weight above one", "/sensors/0/weight", Some(json!(1.5))),
        ("an unknown pace", "/pace", Some(json!("slow"))),
    ] {
        assert!(!Contract::Report.violations(&broken(&report, pointer, with)).is_empty(), "schemas/report.schema.json accepts {what}");
    }
    let mut five = report.clone();
    five["sensors"].as_array_mut().unwrap().pop();
    assert!(!Contract::Report.violations(&five).is_empty(), "schemas/report.schema.json accepts five accelerometers");
}

#[test]
fn a_comparison_keeps_its_sides_apart() {
    let report = default_flight_report();
    let mut without = report.clone();
    without["in_flight_calibration"] = json!(false);
    without["weighted_lse"] = json!(false);
    let cmp = json!({ "without": without, "with": report });
    Contract::Compare.assert_kept(&cmp, "a comparison");
    // The proposed scheme on the "without" side, a missing side, a broken report inside.
    assert!(!Contract::Compare.violations(&json!({ "without": report, "with": report })).is_empty());
    assert!(!Contract::Compare.violations(&json!({ "with": report })).is_empty());
    assert!(!Contract::Compare.violations(&json!({ "without": without, "with": broken(&report, "/frames", None) })).is_empty());
}

#[test]
fn the_report_schema_lists_every_event_kind_a_flight_can_raise() {
    let schema = Contract::Report.schema();
    let listed: Vec<&str> = schema["properties"]["events"]["items"]["properties"]["kind"]["enum"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k.as_str().unwrap())
        .collect();
    let raised = icd::frames::EventKind::ALL.iter().map(|k| k.name()).chain(supervisor::report::SUPERVISOR_EVENT_KINDS.iter().copied());
    for kind in raised {
        assert!(listed.contains(&kind), "event kind {kind} is raised but not in schemas/report.schema.json");
    }
}

#[test]
fn drills_and_bench_schemas_reject_broken_files() {
    let verdict = json!([{ "name": "kill-navigator-mid", "passed": true, "evidence": { "frames_lost": 0 } }]);
    Contract::Drills.assert_kept(&verdict, "a drill verdict");
    assert!(!Contract::Drills.violations(&json!([{ "name": "x", "passed": "yes", "evidence": {} }])).is_empty());
    assert!(!Contract::Drills.violations(&json!([{ "name": "x", "evidence": {} }])).is_empty());
    assert!(!Contract::Drills.violations(&json!({ "name": "x" })).is_empty());
    // bench.json as the benchmark writes it is checked in cli.rs (bench --quick); a bench
    // file without its throughput or with a text latency is not one.
    assert!(!Contract::Bench.violations(&json!({ "schema": "hexad.bench.v1" })).is_empty());
}

#[test]
fn an_incomplete_flight_keeps_the_contract() {
    // What a flight that ended before injection reports: the same contract.
    let text = "name = \"short\"\nprofile = \"gto\"\nduration_s = 2.0\n";
    let r = supervisor::fly_inproc(&plan(text, Pace::Fast)).ended_early("stopped by a test");
    let v = serde_json::to_value(&r).unwrap();
    Contract::Report.assert_kept(&v, "an incomplete flight's report");
    assert_eq!((v["completed"].as_bool(), v["end_reason"].as_str()), (Some(false), Some("stopped by a test")));
}
