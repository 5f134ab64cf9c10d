//! A log as the sensor source (`[source] kind = "log"`, DESIGN §11): a recorded flight's
//! `/hexad/raw` fed back in place of the emulator, from its MCAP or as the CSV
//! `supervisor log csv` writes, through the process graph and both in-process drivers.
//!
//! One recorded flight serves every test of this binary (recorded once, under a lock):
//! 100 s of the GTO ascent at 400 Hz with a 3-mg bias on sensor 2 from 60 s, so the
//! detection, the weighing and the in-flight calibration all act on what is fed back.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::OnceLock;
use tests::Contract;

const RECORDED: &str = "name = \"recorded\"\nprofile = \"gto\"\nduration_s = 100.0\n\
    [[fault]]\nsensor = 2\nkind = \"bias\"\nstart_s = 60.0\nmagnitude = 3.0\n";
const FRAMES: u64 = 40_000;

/// The recorded flight: its folder (flight.mcap, report.json, raw.csv) and its report.
struct Recorded {
    dir: PathBuf,
    report: serde_json::Value,
}

/// Recorded once per test binary into cargo's scratch folder for integration tests
/// (`target/tmp`, overwritten by the next run: a static is never dropped, so a folder of
/// its own under /tmp would be left behind); the runs' private folders in a short /tmp one
/// (iceoryx2's paths), gone once the recording is done.
fn recorded() -> &'static Recorded {
    static ONCE: OnceLock<Recorded> = OnceLock::new();
    ONCE.get_or_init(|| {
        let tmp = TempDir::new("logsrc");
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("log_source");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("recorded.toml");
        std::fs::write(&file, RECORDED).unwrap();
        let dir = dir.join("rec");
        let run = supervisor_cmd(tmp.path())
            .args(["run", file.to_str().unwrap(), "--record", "--quiet", "--out", dir.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
        let csv = supervisor_cmd(tmp.path())
            .args(["log", "csv", dir.join("flight.mcap").to_str().unwrap(), "--out", dir.join("raw.csv").to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(csv.status.code(), Some(0), "{}", String::from_utf8_lossy(&csv.stderr));
        let report = read_json(&dir.join("report.json"));
        Recorded { dir, report }
    })
}

/// Flies `scenario` (written to `tmp/name.toml`) and returns the command's output and, on
/// success, its report.
fn fly(tmp: &Path, name: &str, scenario: &str, transport: &str) -> (Output, Option<serde_json::Value>) {
    let file = tmp.join(format!("{name}.toml"));
    std::fs::write(&file, scenario).unwrap();
    let out = tmp.join(name);
    let run = supervisor_cmd(tmp)
        .args(["run", file.to_str().unwrap(), "--quiet", "--transport", transport, "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let report = (run.status.code() == Some(0)).then(|| read_json(&out.join("report.json")));
    (run, report)
}

fn log_scenario(path: &Path, extra: &str) -> String {
    format!("name = \"fed\"\nprofile = \"gto\"\n{extra}[source]\nkind = \"log\"\npath = {:?}\n", path.to_str().unwrap())
}

fn succeeded(run: &Output, report: Option<serde_json::Value>) -> serde_json::Value {
    assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
    let report = report.unwrap();
    Contract::Report.assert_kept(&report, "report.json of a log-sourced flight");
    report
}

#[test]
fn a_recorded_flight_fed_back_from_its_mcap_navigates_bit_for_bit_by_every_transport() {
    let rec = recorded();
    let tmp = TempDir::new("logsrc-mcap");
    // No duration: the log's own (40 000 samples = 100 s).
    let scenario = log_scenario(&rec.dir.join("flight.mcap"), "");
    for transport in ["graph", "lockstep", "inproc"] {
        let (run, report) = fly(tmp.path(), &format!("mcap-{transport}"), &scenario, transport);
        let report = succeeded(&run, report);
        assert_eq!(report["nav_digest"], rec.report["nav_digest"], "{transport}: the navigation is not the recorded one");
        assert_eq!(report["frames"]["emitted"], FRAMES, "{transport}");
        let source = &report["source"];
        assert_eq!(source["kind"], "log");
        assert_eq!(source["samples"], FRAMES);
        // The MCAP carries the truth: the report's truth figures are the recorded flight's.
        assert_eq!(source["truth"], true);
        assert_eq!(report["final_nav_error"], rec.report["final_nav_error"], "{transport}");
        assert_eq!(source["gaps"].as_array().map(Vec::len), Some(0));
        // The fault was in the recorded samples, not scheduled: the same detection and
        // isolation of sensor 2 come out of the samples alone.
        let isolated = |r: &serde_json::Value| {
            r["events"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|e| e["kind"] == "isolated")
                .map(|e| (e["sensor"].clone(), e["t_s"].clone()))
                .collect::<Vec<_>>()
        };
        assert_eq!(isolated(&report), isolated(&rec.report), "{transport}");
    }
}

#[test]
fn a_csv_of_the_raw_outputs_navigates_bit_for_bit_and_the_report_says_it_has_no_truth() {
    let rec = recorded();
    let tmp = TempDir::new("logsrc-csv");
    let (run, report) = fly(tmp.path(), "csv", &log_scenario(&rec.dir.join("raw.csv"), ""), "graph");
    let report = succeeded(&run, report);
    assert_eq!(report["nav_digest"], rec.report["nav_digest"], "CSV floats must read back to the very bits recorded");
    assert_eq!(report["source"]["truth"], false);
    // Without truth every truth-based figure is null, never a number made up.
    assert!(report["final_nav_error"].is_null(), "{}", report["final_nav_error"]);
    for s in report["sensors"].as_array().unwrap() {
        for k in ["c0_true_mps2", "c1_true", "c2_true_per_mps2"] {
            assert!(s[k].is_null(), "sensor {}: {k} = {} without truth", s["sensor"], s[k]);
        }
    }
    // What needs no truth is still there: the coefficient estimates are the recorded ones.
    for (fed, flown) in report["sensors"].as_array().unwrap().iter().zip(rec.report["sensors"].as_array().unwrap()) {
        assert_eq!(fed["c0_est_mps2"], flown["c0_est_mps2"]);
    }
    let md = std::fs::read_to_string(tmp.path().join("csv/report.md")).unwrap();
    assert!(md.contains("no truth"), "report.md does not say the flight had no truth:\n{md}");
}

/// The CSV with `cut` rows removed (by position after the header), `repeat` duplicated and
/// each pair of `swap` exchanged.
fn edited_csv(src: &Path, cut: &[std::ops::Range<usize>], repeat: &[usize], swap: &[usize]) -> String {
    let text = std::fs::read_to_string(src).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let header = lines.remove(0);
    for &i in swap {
        lines.swap(i, i + 1);
    }
    let mut out = vec![header];
    for (i, l) in lines.iter().enumerate() {
        if cut.iter().any(|r| r.contains(&i)) {
            continue;
        }
        out.push(l);
        if repeat.contains(&i) {
            out.push(l);
        }
    }
    out.join("\n") + "\n"
}

#[test]
fn a_log_with_gaps_repeats_and_reordered_rows_navigates_across_them_each_counted_and_reported() {
    let rec = recorded();
    let tmp = TempDir::new("logsrc-gaps");
    // 400 samples (1 s) missing from 30 s, one from 80 s; a repeated row at 40 s; two
    // neighbours exchanged at 50 s.
    let csv = tmp.path().join("gappy.csv");
    std::fs::write(&csv, edited_csv(&rec.dir.join("raw.csv"), &[12_000..12_400, 32_000..32_001], &[16_000], &[20_000])).unwrap();
    let (run, report) = fly(tmp.path(), "gappy", &log_scenario(&csv, ""), "graph");
    let report = succeeded(&run, report);
    let source = &report["source"];
    // seq of the first missing sample = its row (seq starts at 0 in the recorded flight).
    assert_eq!(source["gaps"], serde_json::json!([{"seq": 12_000, "samples": 400}, {"seq": 32_000, "samples": 1}]));
    assert_eq!((source["repeated"].as_u64(), source["reordered"].as_u64()), (Some(1), Some(1)));
    // The held samples fill the slots: the flight still reaches the log's end.
    assert_eq!(report["frames"]["emitted"], FRAMES);
    let gaps: Vec<_> = report["events"].as_array().unwrap().iter().filter(|e| e["kind"] == "frame_gap").collect();
    assert_eq!(gaps.len(), 2, "{gaps:?}");
    assert!(gaps[0]["detail"].as_str().unwrap().contains("400 sample(s) missing from the sensor source"), "{}", gaps[0]["detail"]);
    // Holding the last sample across the second missing misstates the specific force by
    // its change over that second: the thrust acceleration grows as the propellant burns
    // (about 20 m/s² over a burn of a few hundred seconds: ~0.1 m/s³), so ~0.05 m/s² on
    // average, 0.05 m/s after it and ~4 m by the end 70 s later. 100 m is 25 times that;
    // a gap skipped (or zero-filled) instead of held loses a second of ~20 m/s² of
    // thrust, ~20 m/s and more than a kilometre by the end.
    let at_end = |r: &serde_json::Value| {
        let n = &r["final_nav"];
        assert_eq!(n["seq"], FRAMES - 1);
        let v: Vec<f64> = n["elements"]["r_eci_m"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        v
    };
    let (fed, flown) = (at_end(&report), at_end(&rec.report));
    let moved_m = fed.iter().zip(&flown).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    eprintln!("the gaps moved the navigation {moved_m:.2} m");
    assert!(moved_m > 0.0 && moved_m < 100.0, "the gaps moved the navigation {moved_m:.1} m");
    assert_eq!(source["truth"], false, "a CSV has no truth");
}

#[test]
fn every_bad_log_is_refused_with_exit_2_naming_its_file_and_field() {
    let rec = recorded();
    let tmp = TempDir::new("logsrc-bad");
    let csv = rec.dir.join("raw.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let bad = |name: &str, scenario: String, want: &[&str]| {
        let (run, _) = fly(tmp.path(), name, &scenario, "lockstep");
        let err = String::from_utf8_lossy(&run.stderr).to_string();
        assert_eq!(run.status.code(), Some(2), "{name}: {err}");
        for w in want {
            assert!(err.contains(w), "{name}: {w:?} not in: {err}");
        }
    };
    // A field that is not a number: its file, line and column named.
    let broken = tmp.path().join("broken.csv");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[101] = lines[101].replacen(',', ",x", 4);
    std::fs::write(&broken, lines.join("\n")).unwrap();
    bad("broken", log_scenario(&broken, ""), &["broken.csv", "line 102"]);
    // A header that is not the contract's.
    let headless = tmp.path().join("headless.csv");
    std::fs::write(&headless, text.lines().skip(1).collect::<Vec<_>>().join("\n")).unwrap();
    bad("headless", log_scenario(&headless, ""), &["headless.csv", "line 1", "seq,t_ns,dt_ns"]);
    // A rate the log was not recorded at.
    bad("rate", log_scenario(&csv, "rate_hz = 1000\n"), &["raw.csv", "dt_ns", "rate_hz"]);
    // Longer than the log.
    bad("long", log_scenario(&csv, "duration_s = 200.0\n"), &["raw.csv", "40000 samples", "at most 100 s"]);
    // A file that is not there, and neither MCAP nor text.
    bad("missing", log_scenario(&tmp.path().join("nowhere.mcap"), ""), &["nowhere.mcap", "cannot read"]);
    let binary = tmp.path().join("binary.log");
    std::fs::write(&binary, [0xffu8, 0xfe, 0x00, 0x80]).unwrap();
    bad("binary", log_scenario(&binary, ""), &["binary.log", "neither an MCAP"]);
    // Faults cannot be scheduled on recorded samples; a log needs its path; udp is not built.
    let faulted = log_scenario(&csv, "") + "\n";
    let faulted = faulted.replace("[source]", "[[fault]]\nsensor = 1\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = 1.0\n\n[source]");
    bad("faulted", faulted, &["fault"]);
    bad("pathless", "name = \"x\"\nprofile = \"gto\"\n[source]\nkind = \"log\"\n".into(), &["source.path"]);
    bad("udp", "name = \"x\"\nprofile = \"gto\"\n[source]\nkind = \"udp\"\nbind = \"127.0.0.1:9000\"\n".into(), &["source.kind", "udp"]);
}
