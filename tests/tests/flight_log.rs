//! The flight log (`run --record`, DESIGN §11) read by a reader that is not ours: the
//! PyPI `mcap` package with `mcap-ros2-support`, which decodes each message from its
//! ros2msg schema text alone (as Foxglove and PlotJuggler do). The test installs them
//! into a virtual environment under `target/` once (pinned versions).

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The pinned independent reader.
const PY_PACKAGES: [&str; 3] = ["mcap==1.6.0", "mcap-ros2-support==0.6.0", "zstandard==0.26.0"];

/// A Python with the reader installed: `target/py-flight-log`, made on first use.
fn python_with_mcap() -> PathBuf {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/py-flight-log");
    let python = venv.join("bin/python");
    let ready = || Command::new(&python).args(["-c", "import mcap, mcap_ros2, zstandard"]).status().is_ok_and(|s| s.success());
    if !ready() {
        let made = Command::new("python3").arg("-m").arg("venv").arg(&venv).status().expect("python3 -m venv");
        assert!(made.success(), "python3 -m venv {}", venv.display());
        let pip = Command::new(venv.join("bin/pip")).args(["install", "--quiet"]).args(PY_PACKAGES).status().expect("pip");
        assert!(pip.success(), "pip install {PY_PACKAGES:?}: the independent MCAP reader could not be installed");
    }
    assert!(ready(), "the reader does not import");
    python
}

/// 24 s of the GTO ascent at 400 Hz with a 3-mg bias on sensor 2 from 8 s: a detection,
/// an isolation, nine coefficient updates and a reinstatement on their streams, [`FRAMES`]
/// on each sample stream. (Short: the independent reader decodes every message in Python,
/// about 40 µs each here.)
const FAULTED: &str = "name = \"logged\"\nprofile = \"gto\"\nduration_s = 24.0\n\
    [[fault]]\nsensor = 2\nkind = \"bias\"\nstart_s = 8.0\nmagnitude = 3.0\n";
/// Frames on each sample stream of [`FAULTED`]: 24 s at 400 Hz.
const FRAMES: u64 = 9_600;

#[test]
fn an_independent_reader_decodes_every_channel_of_a_recorded_flight_as_it_flew() {
    let python = python_with_mcap();
    let tmp = TempDir::new("log");
    let log = record_faulted(&tmp);
    let report_path = log.with_file_name("report.json");
    let report: serde_json::Value = read_json(&report_path);

    let read = Command::new(python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/read_flight_log.py"))
        .args([&log, &report_path])
        .output()
        .unwrap();
    assert!(read.status.success(), "{}", String::from_utf8_lossy(&read.stderr));
    let seen: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    let topics = &seen["topics"];
    // Every stream has its channel, schema and encoding; every message re-encodes from its
    // decoded fields to the very bytes written (the ros2msg text describes the frame).
    for stream in icd::log_schema::STREAMS {
        let t = &topics[format!("/hexad/{stream}")];
        assert!(t["count"].as_u64().unwrap() > 0, "/hexad/{stream}: no message");
        assert_eq!(t["mismatches"], 0, "/hexad/{stream}: decoded fields that are not the bytes written");
        assert_eq!(t["encoding"], "cdr");
        assert!(t["schema"].as_str().unwrap().starts_with("hexad_msgs/msg/"));
    }
    // The sample streams: one message per frame, sequence = seq in the order flown, log
    // time = the frame's flight time (the last sample ends at the flight's duration).
    for stream in icd::log_schema::SAMPLE_STREAMS {
        let t = &topics[format!("/hexad/{stream}")];
        assert_eq!(t["count"], FRAMES, "/hexad/{stream}");
        assert_eq!(t["in_order"], true, "/hexad/{stream}");
        assert_eq!((t["first_seq"].as_u64(), t["last_seq"].as_u64()), (Some(0), Some(FRAMES - 1)), "/hexad/{stream}");
        assert_eq!((t["first_ns"].as_u64(), t["last_ns"].as_u64()), (Some(2_500_000), Some(24_000_000_000)), "/hexad/{stream}");
    }
    // The values: the navigation outputs the supervisor digested live, digested again
    // from the decoded messages.
    assert_eq!(seen["nav_digest"], report["nav_digest"]);
    // The events the stages raised, each once (the report also lists the supervisor's own).
    let mut logged: Vec<(u64, String)> = seen["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e[0].as_u64().unwrap(), icd::frames::EventKind::from_code(e[1].as_u64().unwrap() as u32).unwrap().name().to_string()))
        .collect();
    let stage_kinds: Vec<&str> = icd::frames::EventKind::ALL.iter().map(|k| k.name()).collect();
    let mut reported: Vec<(u64, String)> = report["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["process"].as_str() != Some("supervisor") && stage_kinds.contains(&e["kind"].as_str().unwrap()))
        .map(|e| (e["seq"].as_u64().unwrap(), e["kind"].as_str().unwrap().to_string()))
        .collect();
    logged.sort();
    reported.sort();
    assert!(logged.iter().any(|(_, k)| k == "detected"), "the 3-mg bias is detected: {logged:?}");
    assert_eq!(logged, reported);
    // What viewers need: zstd chunks, message indexes, statistics, metadata, attachments.
    assert_eq!(seen["chunk_compression"], serde_json::json!(["zstd"]));
    assert_eq!(seen["chunks_unindexed"], 0);
    let total: u64 = topics.as_object().unwrap().values().map(|t| t["count"].as_u64().unwrap()).sum();
    assert_eq!(seen["statistics"]["messages"], total);
    assert_eq!(seen["statistics"]["channels"], icd::log_schema::STREAMS.len());
    assert_eq!(seen["report_attachment_equal"], true);
    let meta = &seen["metadata"]["flight"];
    assert_eq!((meta["scenario"].as_str(), meta["seed"].as_str(), meta["rate_hz"].as_str()), (Some("logged"), Some("1"), Some("400")));
    assert_eq!(meta["seed"].as_str().map(|s| s.parse::<u64>().unwrap()), report["seed"].as_u64());
    assert!(meta["run_id"].as_str().is_some_and(|id| id.len() == 10 && id.chars().all(|c| c.is_ascii_hexdigit())), "{meta}");

    // `supervisor log info` says the same of it.
    let info = supervisor_cmd(tmp.path()).args(["log", "info", log.to_str().unwrap()]).output().unwrap();
    assert_eq!(info.status.code(), Some(0));
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("complete") && !text.contains("NOT finished"), "{text}");
    assert!(
        text.lines().any(|l| l.contains("/hexad/nav") && l.contains(&format!(" {FRAMES} ")) && l.contains("0 (0 samples missing)")),
        "{text}"
    );
}

#[test]
fn recording_is_refused_where_there_is_no_graph_to_tap_and_a_bad_log_names_itself() {
    let tmp = TempDir::new("logbad");
    let out = supervisor_cmd(tmp.path()).args(["run", "gto-nominal", "--record", "--transport", "inproc", "--quiet"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--record"), "{}", String::from_utf8_lossy(&out.stderr));
    let bad = tmp.path().join("bad.mcap");
    std::fs::write(&bad, b"not a log").unwrap();
    let out = supervisor_cmd(tmp.path()).args(["log", "info", bad.to_str().unwrap()]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.mcap") && err.contains("not an MCAP file"), "{err}");
}

/// Records the faulted flight into `tmp/out` (the run says where its log went); the log's path.
fn record_faulted(tmp: &TempDir) -> PathBuf {
    let file = tmp.path().join("logged.toml");
    std::fs::write(&file, FAULTED).unwrap();
    let out_dir = tmp.path().join("out");
    let run = supervisor_cmd(tmp.path())
        .args(["run", file.to_str().unwrap(), "--record", "--quiet", "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(String::from_utf8_lossy(&run.stdout).contains("flight log: "));
    out_dir.join("flight.mcap")
}

fn replay(tmp: &TempDir, log: &Path, args: &[&str], out: &str) -> (Option<i32>, serde_json::Value, String) {
    let out_dir = tmp.path().join(out);
    let o =
        supervisor_cmd(tmp.path()).args(["replay", log.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]).args(args).output().unwrap();
    let report = tests::Contract::Report.assert_file_kept(&out_dir.join("report.json"));
    (o.status.code(), report, String::from_utf8_lossy(&o.stderr).to_string())
}

#[test]
fn a_replay_from_each_stream_gives_the_recorded_flight_bit_for_bit() {
    let tmp = TempDir::new("replay");
    let log = record_faulted(&tmp);
    let flown: serde_json::Value = read_json(&log.with_file_name("report.json"));
    for (i, args) in [
        ["--from", "raw", "--calibrator", "rerun"],
        ["--from", "raw", "--calibrator", "recorded"],
        ["--from", "comp", "--calibrator", "rerun"],
        ["--from", "comp", "--calibrator", "recorded"],
        ["--from", "est", "--calibrator", "rerun"],
    ]
    .iter()
    .enumerate()
    {
        let (code, report, err) = replay(&tmp, &log, args, &format!("replay{i}"));
        assert_eq!(code, Some(0), "{args:?}: {err}");
        assert_eq!(report["first_difference"], serde_json::Value::Null, "{args:?}");
        assert_eq!(report["nav_digest"], flown["nav_digest"], "{args:?}");
        assert_eq!(report["frames"]["navigated"], FRAMES, "{args:?}");
        assert_eq!(report["replay_of"], log.to_str().unwrap());
        // The same flight in the report's terms: the detections, the corrections decided.
        assert_eq!(report["coefficient_updates"], flown["coefficient_updates"], "{args:?}");
    }
    // The replay's own log: the recorded streams and the replayed ones, to overlay.
    let info = flight_log::FlightLog::open(&tmp.path().join("replay0/replay.mcap")).unwrap().info();
    for topic in ["/hexad/nav", "/replay/nav", "/replay/comp", "/replay/est"] {
        assert_eq!(info.channels.iter().find(|c| c.topic == topic).map(|c| c.messages), Some(FRAMES), "{topic}");
    }
}

#[test]
fn a_replay_names_the_first_stream_and_seq_that_differ() {
    // The log rewritten with one raw sample changed (sensor 1 at seq 6 000, 15 s into the
    // flight, by 1 mg): the compensated frame of that seq is the first output the replay
    // cannot repeat.
    let tmp = TempDir::new("replaydiff");
    let log = record_faulted(&tmp);
    let read = flight_log::FlightLog::open(&log).unwrap();
    let meta = read.info().flight().unwrap();
    let s = read.streams().unwrap();
    let planted = tmp.path().join("planted.mcap");
    let mut w = flight_log::LogWriter::create(&planted, &meta).unwrap();
    for name in ["scenario.json", "ground-calibration.json"] {
        w.attach(name, "application/json", &read.attachment(name).unwrap()).unwrap();
    }
    for mut raw in s.raw.iter().copied() {
        if raw.seq == 6_000 {
            raw.accel_mps2[0] += icd::MG_MPS2;
        }
        w.write(&raw).unwrap();
    }
    s.truth.iter().try_for_each(|f| w.write(f)).unwrap();
    s.comp.iter().try_for_each(|f| w.write(f)).unwrap();
    s.est.iter().try_for_each(|f| w.write(f)).unwrap();
    s.nav.iter().try_for_each(|f| w.write(f)).unwrap();
    s.coeff.iter().try_for_each(|f| w.write(f)).unwrap();
    w.finish().unwrap();
    let (code, report, err) = replay(&tmp, &planted, &["--from", "raw"], "replay");
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(
        (report["first_difference"]["stream"].as_str(), report["first_difference"]["seq"].as_u64()),
        (Some("comp"), Some(6_000)),
        "{report}"
    );
    assert!(err.contains("/hexad/comp at seq 6000"), "{err}");
    // From the weigher on, the recorded comp frames are the flight's: identical again.
    let (code, report, err) = replay(&tmp, &planted, &["--from", "comp"], "replay2");
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(report["first_difference"], serde_json::Value::Null);
    // A log with nothing to replay from is bad input, named.
    let empty = tmp.path().join("empty.mcap");
    let mut w = flight_log::LogWriter::create(&empty, &meta).unwrap();
    for name in ["scenario.json", "ground-calibration.json"] {
        w.attach(name, "application/json", &read.attachment(name).unwrap()).unwrap();
    }
    w.finish().unwrap();
    let o = supervisor_cmd(tmp.path())
        .args(["replay", empty.to_str().unwrap(), "--out", tmp.path().join("r3").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("empty.mcap"), "{}", String::from_utf8_lossy(&o.stderr));
}
