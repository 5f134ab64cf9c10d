//! Every limit `Scenario::validate` sets, at its edge and just past it, each alone: a value
//! at the edge flies (no error at all), one past it is refused naming that field and no
//! other. The edges are DESIGN §7's and the doc comments' (`(lo, hi]`, `[0, duration)`,
//! `1..6`, …); a full pass of cargo-mutants over icd moved the comparisons and the
//! `&&`/`||` of most of them unseen, because each test took only values far inside or far
//! outside.

use super::*;
use crate::input::edge_checks::{assert_edges, fields_refused};

const BASE: &str = "name = \"x\"\nprofile = \"gto\"\n";

/// The fields `text` (after the base) is refused for, `[]` when it flies.
fn refused(text: &str) -> Vec<String> {
    fields_refused(Scenario::parse(&format!("{BASE}{text}"), "t.toml"))
}

/// `make(v)` is the text that sets the field to `v`: every `ok` flies, every `bad` is
/// refused for `field` alone.
fn edges(field: &str, make: impl Fn(&str) -> String, ok: &[&str], bad: &[&str]) {
    assert_edges(field, |v| refused(&make(v)), ok, bad);
}

fn top(key: &'static str) -> impl Fn(&str) -> String {
    move |v| format!("{key} = {v}\n")
}

fn in_table(table: &'static str, key: &'static str) -> impl Fn(&str) -> String {
    move |v| format!("[{table}]\n{key} = {v}\n")
}

#[test]
fn the_name_rate_and_duration_hold_at_their_edges() {
    let n64 = format!("\"{}\"", "n".repeat(64));
    let n65 = format!("\"{}\"", "n".repeat(65));
    let named = |v: &str| Scenario::parse(&format!("name = {v}\nprofile = \"gto\"\n"), "t.toml").err().map(|e| e[0].field.clone());
    for ok in ["\"a\"", "\"A-z_0.9\"", n64.as_str()] {
        assert_eq!(named(ok), None, "name {ok}");
    }
    for bad in ["\"\"", "\"a b\"", n65.as_str(), "\"é\"", "\"a/b\""] {
        assert_eq!(named(bad).as_deref(), Some("name"), "name {bad}");
    }
    edges("duration_s", top("duration_s"), &["0.0025", "86400.0"], &["0.0", "-1.0", "86400.001", "inf", "nan"]);
    // 10..=20000 Hz with a whole number of ns per sample: 300 Hz is in range but not whole.
    edges("rate_hz", top("rate_hz"), &["10", "400", "20000"], &["9", "20001", "300"]);
}

#[test]
fn the_sensor_budget_holds_at_its_edges() {
    for (key, max, past) in [
        ("accel_noise_ug_rthz", "1e5", "1.00001e5"),
        ("accel_bias_instability_ug", "1e5", "1.00001e5"),
        ("accel_quantization_ug", "1e4", "1.00001e4"),
        ("gyro_noise_deg_rth", "10.0", "10.0001"),
        ("gyro_bias_deg_h", "100.0", "100.001"),
    ] {
        edges(&format!("sensors.{key}"), in_table("sensors", key), &["0.0", max], &["-1e-9", past, "inf", "nan"]);
    }
    edges("sensors.accel_bias_correlation_s", in_table("sensors", "accel_bias_correlation_s"), &["1e-9"], &["0.0", "-1.0", "inf"]);
}

#[test]
fn the_detection_settings_hold_at_their_edges() {
    edges("fdi.false_alarm_probability", in_table("fdi", "false_alarm_probability"), &["1e-12", "0.01"], &["0.0", "0.0100001", "nan"]);
    edges("fdi.classical_isolation_mg", in_table("fdi", "classical_isolation_mg"), &["1e-6"], &["0.0", "-1.0", "inf"]);
    edges("fdi.isolation_persistence_samples", in_table("fdi", "isolation_persistence_samples"), &["1", "100000"], &["0", "100001"]);
}

#[test]
fn the_calibration_settings_hold_at_their_edges() {
    // Each in (0, hi]; window_s and min_fit_s are set together where the other's default
    // would break min_fit_s ≤ window_s.
    for (key, hi, past) in [
        ("dead_band_ug", "10000.0", "10000.01"),
        ("isolation_limit_mg", "5000.0", "5000.01"),
        ("isolation_limit_ppm", "50000.0", "50000.1"),
        ("scale_memory_s", "36000.0", "36000.1"),
        ("attribution_window_s", "3600.0", "3600.01"),
        ("lms_step", "2.0", "2.001"),
    ] {
        edges(&format!("calibration.{key}"), in_table("calibration", key), &["1e-9", hi], &["0.0", past, "inf"]);
    }
    let window = |v: &str| format!("[calibration]\nwindow_s = {v}\nmin_fit_s = 1e-9\n");
    edges("calibration.window_s", window, &["1e-9", "3600.0"], &["3600.01"]);
    // A window of 0 is refused, and so is any min_fit_s (> 0) beside it.
    assert_eq!(refused(&window("0.0")), ["calibration.window_s", "calibration.min_fit_s"]);
    let min_fit = |v: &str| format!("[calibration]\nwindow_s = 3600.0\nmin_fit_s = {v}\n");
    edges("calibration.min_fit_s", min_fit, &["1e-9", "3600.0"], &["0.0"]);
    // Past its largest and past the window at once: refused for both.
    assert_eq!(refused(&min_fit("3600.01")), ["calibration.min_fit_s", "calibration.min_fit_s"]);
    // At most the window: equal to the default 10 s flies, past it does not.
    edges("calibration.min_fit_s", in_table("calibration", "min_fit_s"), &["10.0"], &["10.001"]);
    edges("calibration.lms_taps", in_table("calibration", "lms_taps"), &["1", "256"], &["0", "257"]);
    edges("calibration.update_latency_frames", in_table("calibration", "update_latency_frames"), &["1", "100000"], &["0", "100001"]);
}

#[test]
fn a_sensor_faults_fields_hold_at_their_edges() {
    let fault = |sensor: &str, start: &str, kind: &str, rest: &str| {
        format!("[[fault]]\nsensor = {sensor}\nkind = \"{kind}\"\nstart_s = {start}\n{rest}")
    };
    edges("fault[1].sensor", |v| fault(v, "1.0", "bias", "magnitude = 1.0\n"), &["1", "6"], &["0", "7"]);
    // In [0, duration): the GTO profile's 1200 s.
    edges("fault[1].start_s", |v| fault("1", v, "bias", "magnitude = 1.0\n"), &["0.0", "1199.99"], &["-1e-9", "1200.0", "inf", "nan"]);
    edges(
        "fault[1].end_s",
        |v| fault("1", "10.0", "bias", &format!("magnitude = 1.0\nend_s = {v}\n")),
        &["10.001"],
        &["10.0", "9.0", "nan"],
    );
    let magnitude = |kind: &'static str| move |v: &str| fault("1", "1.0", kind, &format!("magnitude = {v}\n"));
    // Non-zero and |m| ≤ the kind's largest; noise only > 0.
    for (kind, max, past) in [
        ("bias", "10000.0", "10000.01"),
        ("spike", "10000.0", "10000.01"),
        ("scale", "1e6", "1.00001e6"),
        ("second_order", "1e6", "1.00001e6"),
        ("drift", "1e5", "1.00001e5"),
    ] {
        let neg = format!("-{max}");
        edges("fault[1].magnitude", magnitude(kind), &["1e-9", max, &neg], &["0.0", past, "inf"]);
    }
    edges("fault[1].magnitude", magnitude("noise"), &["1e-9", "1e6"], &["0.0", "-1.0", "1.00001e6"]);
    // … and each refusal says which rule its kind has.
    let says = |kind, v| Scenario::parse(&format!("{BASE}{}", magnitude(kind)(v)), "t.toml").unwrap_err()[0].message.clone();
    assert_eq!(says("noise", "-1.0"), "-1: want a > 0 value in µg/√Hz, |value| ≤ 1000000");
    assert_eq!(says("bias", "0.0"), "0: want a non-zero value in mg, |value| ≤ 10000");
    // Stuck and dead take no magnitude; every other kind needs one.
    for kind in ["stuck", "dead"] {
        assert_eq!(refused(&fault("1", "1.0", kind, "")), Vec::<String>::new(), "{kind}");
        assert_eq!(refused(&fault("1", "1.0", kind, "magnitude = 1.0\n")), ["fault[1].magnitude"], "{kind}");
    }
    assert_eq!(refused(&fault("1", "1.0", "drift", "")), ["fault[1].magnitude"]);
}

#[test]
fn process_faults_and_commands_hold_at_their_edges() {
    let process = |name: &str, at: &str| format!("[[process_fault]]\nprocess = \"{name}\"\nat_s = {at}\naction = \"kill\"\n");
    edges("process_fault[1].at_s", |v| process("navigator", v), &["0.0", "1199.99"], &["-1e-9", "1200.0", "nan"]);
    for stage in crate::stage::Stage::GRAPH {
        assert_eq!(refused(&process(stage.name(), "1.0")), Vec::<String>::new(), "{}", stage.name());
    }
    assert_eq!(refused(&process("supervisor", "1.0")), ["process_fault[1].process"], "the supervisor is not a stage to kill");
    let command = |at: &str, rest: &str| format!("[[command]]\nat_s = {at}\n{rest}");
    edges("command[1].at_s", |v| command(v, "action = \"isolate\"\nsensor = 2\n"), &["0.0", "1199.99"], &["-1e-9", "1200.0", "inf"]);
    for action in ["isolate", "reinstate"] {
        let on = |v: &str| command("1.0", &format!("action = \"{action}\"\nsensor = {v}\n"));
        edges("command[1].sensor", on, &["1", "6"], &["0", "7"]);
        assert_eq!(refused(&command("1.0", &format!("action = \"{action}\"\n"))), ["command[1].sensor"], "{action} without a sensor");
        let both = command("1.0", &format!("action = \"{action}\"\nsensor = 1\nscheme = \"classical\"\n"));
        assert_eq!(refused(&both), ["command[1].scheme"], "{action} with a scheme");
    }
    assert_eq!(refused(&command("1.0", "action = \"scheme\"\nscheme = \"classical\"\n")), Vec::<String>::new());
    assert_eq!(refused(&command("1.0", "action = \"scheme\"\n")), ["command[1].scheme"]);
    assert_eq!(refused(&command("1.0", "action = \"scheme\"\nscheme = \"proposed\"\nsensor = 1\n")), ["command[1].sensor"]);
}
