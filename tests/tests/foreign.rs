//! A process outside the graph can neither stall a flight nor feed it (issue 11, BU-8):
//! a subscriber that never reads is attached to the frame streams mid-flight, and a
//! publisher forges events and heartbeats; the flight flies to its end, loses nothing, uses
//! nothing forged, and names every foreign port in a `foreign_port` event.
//!
//! Without the admission of `bus::admission` the first test stalls: the navigator waits on
//! the foreign subscriber's full buffer, the graph backs up, and after the stall timeout
//! the supervisor gives up (the report then says `completed: false`).

mod common;

use common::*;
use std::io::BufRead;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The seq of every frame the foreign publisher forges (`hexad-foreign-port`).
const FORGED_SEQ: u64 = 777_777;

/// Starts a foreign port on the flight of `run_dir` and waits until it exists.
fn foreign(run_dir: &std::path::Path, role: &str, topic: &str) -> Child {
    let mut child = Command::new(exe("hexad-foreign-port"))
        .args([run_dir.to_str().unwrap(), role, topic])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.as_mut().unwrap()).read_line(&mut line).unwrap();
    assert_eq!(line.trim(), "attached", "the foreign {role} on {topic} did not attach");
    child
}

/// Flies `scenario` through `supervisor run` with foreign ports attached once the graph
/// runs; returns the report and the supervisor's exit status.
fn fly_with_foreign_ports(scenario: &str, pace: &str, ports: &[(&str, &str)]) -> (serde_json::Value, Option<i32>, String) {
    let tmp = TempDir::new("foreign");
    let file = tmp.path().join("f.toml");
    std::fs::write(&file, scenario).unwrap();
    let out_dir = tmp.path().join("out");
    let mut sup = supervisor_cmd(tmp.path())
        .args(["run", file.to_str().unwrap(), "--pace", pace, "--quiet", "--out", out_dir.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (run_id, run_dir) = wait_for_run_dir(tmp.path(), Duration::from_secs(10));
    // Once the stages run: the ports of the graph exist and frames flow.
    let start = Instant::now();
    while processes_mentioning(&run_id).len() < 5 && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(200));
    let mut intruders: Vec<Child> = ports.iter().map(|(role, topic)| foreign(&run_dir, role, topic)).collect();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = sup.try_wait().unwrap() {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(90), "the supervisor did not end");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(sup.stderr.as_mut().unwrap(), &mut err).unwrap();
    for c in &mut intruders {
        c.kill().unwrap();
        c.wait().unwrap();
    }
    // The foreign processes' own iceoryx2 files are theirs to leave; nothing of the run's
    // may remain once they are gone too.
    supervisor::graph::remove_run_files(&run_id, &run_dir);
    assert!(processes_mentioning(&run_id).is_empty(), "stages left behind");
    let report = tests::Contract::Report.assert_file_kept(&out_dir.join("report.json"));
    (report, status.code(), err)
}

fn foreign_events(report: &serde_json::Value) -> Vec<String> {
    report["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["kind"] == "foreign_port")
        .map(|e| e["detail"].as_str().unwrap().to_string())
        .collect()
}

/// Fast pace: every stream's consumers are back-pressured all flight long, so a foreign
/// subscriber's full buffer would stop its publisher within one buffer (16 slices).
#[test]
fn a_subscriber_that_never_reads_cannot_stall_a_fast_flight() {
    // 2 M frames: seconds of flight, so the foreign ports attach while it flies.
    let scenario = "name = \"watched\"\nprofile = \"static\"\nduration_s = 2000.0\nrate_hz = 1000\n";
    let (report, code, err) =
        fly_with_foreign_ports(scenario, "fast", &[("subscriber", "nav"), ("subscriber", "comp"), ("subscriber", "raw")]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(report["completed"], true, "{}", report["end_reason"]);
    assert_eq!(report["frames"]["navigated"], 2_000_000);
    assert_eq!(report["frames"]["dropped"], 0);
    let named = foreign_events(&report);
    for topic in ["nav", "comp", "raw"] {
        assert!(named.iter().any(|d| d.contains(&format!("a subscriber on {topic} "))), "{topic} not named: {named:?}");
    }
}

/// Realtime pace, as the issue found it: a 400 Hz flight and a subscriber on nav that never
/// reads (16 frames fill its buffer in 40 ms).
#[test]
fn a_subscriber_that_never_reads_cannot_stall_a_realtime_flight() {
    let scenario = "name = \"watched\"\nprofile = \"static\"\nduration_s = 3.0\nrate_hz = 400\n";
    let (report, code, err) = fly_with_foreign_ports(scenario, "realtime", &[("subscriber", "nav")]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(report["completed"], true, "{}", report["end_reason"]);
    assert_eq!((report["frames"]["navigated"].as_u64(), report["frames"]["dropped"].as_u64()), (Some(1200), Some(0)));
    assert!(foreign_events(&report).iter().any(|d| d.contains("subscriber on nav")));
}

/// A foreign publisher's forged events and heartbeats (every stage Failed) are never used:
/// the flight goes on, and nothing forged is in the report.
#[test]
fn what_a_foreign_publisher_sends_is_not_used() {
    let scenario = "name = \"forged\"\nprofile = \"static\"\nduration_s = 1500.0\nrate_hz = 1000\n";
    let (report, code, err) = fly_with_foreign_ports(scenario, "fast", &[("publisher", "events"), ("publisher", "heartbeat")]);
    assert_eq!(code, Some(0), "forged Failed heartbeats must not stop the flight: {err}");
    assert_eq!(report["completed"], true);
    assert!(report["events"].as_array().unwrap().iter().all(|e| e["seq"] != FORGED_SEQ), "a forged event was used");
    let named = foreign_events(&report);
    for topic in ["events", "heartbeat"] {
        assert!(named.iter().any(|d| d.contains(&format!("a publisher on {topic} "))), "{topic} not named: {named:?}");
    }
}
