//! Inputs that once broke a property, kept as named tests (proptest also keeps the raw
//! failing cases it finds beside the sources, `*.regressions`, tried first on every run).

use icd::frames::TruthFrame;

/// A resume file whose top level is an array was read as the struct's fields in order
/// (serde's sequence form), and its error named `[1]`, which is not in the file.
#[test]
fn a_resume_file_that_is_an_array_is_refused_as_a_whole() {
    let text =
        r#"["from_seq":10,"nav":null,"coeff_updates":[],"watermark_seq":0,"calibration_off":false,"plain_lse":false,"schedule_t0_ns":0}"#;
    let e = icd::run::Resume::parse(text, "resume.json", 1000).unwrap_err();
    assert_eq!((e.file.as_str(), e.field.as_str()), ("resume.json", "(file)"));
    assert!(e.message.contains("JSON object"), "{e}");
    let e = icd::run::Resume::parse("[10, null, [], 0, false, false, 0]", "resume.json", 1000).unwrap_err();
    assert_eq!(e.field, "(file)");
}

/// A truth frame with a coefficient error that is not finite went into the report as
/// `null` where the contract wants a number.
#[test]
fn a_truth_frame_that_is_not_finite_is_kept_out_of_the_report() {
    let plan = supervisor::plan::FlightPlan::new(
        icd::scenario::Scenario::parse("name = \"r\"\nprofile = \"static\"\nduration_s = 1.0\n", "r").unwrap(),
        None,
        icd::run::Pace::Fast,
    )
    .unwrap();
    let mut rec = supervisor::record::FlightRecorder::new(&plan.run, plan.injection_s);
    let mut t = TruthFrame { q_body_to_eci: [1.0, 0.0, 0.0, 0.0], ..Default::default() };
    t.c0_err_mps2[5] = f64::NAN;
    rec.on_truth(&t);
    assert_eq!(rec.truths(), 1, "counted: the flight's end is counted in frames");
    let report = serde_json::to_value(rec.report(&[], "test", Vec::new())).unwrap();
    tests::Contract::Report.assert_kept(&report, "the report");
    let said: Vec<_> = report["events"].as_array().unwrap().iter().filter(|e| e["kind"] == "bad_frame").collect();
    assert_eq!(said.len(), 1, "said once: {said:?}");
}
