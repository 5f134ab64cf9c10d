//! The command line as a user meets it: exit statuses, messages, files written.

mod common;

use common::*;
use icd::stage::Stage;
use tests::Contract;

#[test]
fn a_malformed_scenario_exits_2_naming_the_file_and_the_field() {
    let tmp = TempDir::new("bad");
    let file = tmp.path().join("bad.toml");
    for (text, field) in [
        ("name = \"x\"\nprofile = \"gto\"\nrate_hz = 400\nsede = 3\n", "sede"),
        ("name = \"x\"\nprofile = \"gto\"\n[[fault]]\nsensor = 9\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = 1.0\n", "fault[1].sensor"),
        // The field is the key, not the bad value (IC-3, SU-5).
        ("name = \"x\"\nprofile = \"venus\"\n", "profile"),
        ("name = \"x\"\nprofile = \"gto\"\nrate_hz = -5\n", "rate_hz"),
        (
            "name = \"x\"\nprofile = \"gto\"\n[[fault]]\nsensor = 1\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = 1.0\n[[fault]]\nsensor = 2\nkind = \"bias\"\nstart_s = 1.0\nmagnitude = \"big\"\n",
            "fault[2].magnitude",
        ),
        ("name = \"x\"\nprofile = \"gto\"\n[sensors]\naccel_noise_ug_rthz = -1.0\n", "sensors.accel_noise_ug_rthz"),
    ] {
        std::fs::write(&file, text).unwrap();
        for cmd in ["run", "check"] {
            let out = supervisor_cmd(tmp.path())
                .args([cmd, file.to_str().unwrap(), "--quiet"].iter().take(if cmd == "run" { 3 } else { 2 }))
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{cmd} {text}: {err}");
            assert!(err.contains("bad.toml") && err.contains(field), "{cmd}: message must name the file and {field}: {err}");
        }
    }
}

/// An output folder that cannot be made is bad input (exit 2 naming it), found before
/// anything flies — not a flight that failed (exit 1).
#[test]
fn an_output_folder_that_cannot_be_made_is_bad_input() {
    let tmp = TempDir::new("out");
    for args in [
        &["run", "gto-nominal", "--quiet", "--out"][..],
        &["compare", "sine-bias-3mg", "--quiet", "--out"],
        &["drill", "second-publisher", "--out"],
        &["bench", "--quick", "--out"],
    ] {
        let out = supervisor_cmd(tmp.path()).args(args).arg("/proc/hexad-out").output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("/proc/hexad-out") && err.contains("--out"), "{args:?}: {err}");
    }
}

#[test]
fn an_unknown_scenario_name_lists_the_built_ins() {
    let tmp = TempDir::new("unknown");
    let out = supervisor_cmd(tmp.path()).args(["check", "gto-nonexistent"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("gto-bias-10mg"));
}

#[test]
fn check_says_what_a_scenario_would_fly() {
    let tmp = TempDir::new("check");
    let out = supervisor_cmd(tmp.path()).args(["check", "gto-bias-10mg"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("valid") && text.contains("480000 frames") && text.contains("accelerometer 3 bias 10 mg from 100 s"), "{text}");
}

#[test]
fn a_bad_ground_calibration_file_exits_2() {
    let tmp = TempDir::new("ground");
    std::fs::write(tmp.path().join("ground.toml"), "[[accel]]\nsensor = 1\nc0_mps2 = 0.0\nc1 = 0.0\nc2_per_mps2 = 0.0\n").unwrap();
    let file = tmp.path().join("s.toml");
    std::fs::write(&file, "name = \"x\"\nprofile = \"gto\"\nground_calibration = \"ground.toml\"\n").unwrap();
    let out = supervisor_cmd(tmp.path()).args(["check", file.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("ground.toml") && err.contains("missing"), "{err}");
}

/// `supervisor run` writes report.json and report.md, the report keeps the shared
/// contract, and the summary is the paper's table.
#[test]
fn run_writes_a_report_that_keeps_the_contract() {
    let tmp = TempDir::new("run");
    let out_dir = tmp.path().join("out");
    let file = tmp.path().join("short.toml");
    std::fs::write(&file, "name = \"short\"\nprofile = \"gto\"\nduration_s = 150.0\n[[fault]]\nsensor = 4\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n").unwrap();
    let out =
        supervisor_cmd(tmp.path()).args(["run", file.to_str().unwrap(), "--quiet", "--out", out_dir.to_str().unwrap()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("frames: 60000 emitted, 60000 navigated, 0 dropped"), "{stdout}");
    let json = Contract::Report.assert_file_kept(&out_dir.join("report.json"));
    assert_eq!(json["schema"], "hexad.report.v1");
    assert_eq!(json["injection"], serde_json::Value::Null, "150 s is before injection");
    assert!(out_dir.join("report.md").exists());
    assert!(out_dir.join("logs/navigator.log").exists(), "stage logs are kept with the report");
}

#[test]
fn every_stage_binary_refuses_to_start_without_a_run_file() {
    for stage in Stage::GRAPH {
        let out = std::process::Command::new(exe(&stage.executable())).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{stage}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("usage"), "{stage}");
        let out = std::process::Command::new(exe(&stage.executable())).arg("/nonexistent/run.json").output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{stage}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/run.json"), "{stage}");
    }
}

/// `supervisor compare` flies the classical and the proposed scheme and writes a
/// compare.json that keeps the shared contract.
#[test]
fn compare_flies_both_schemes_and_keeps_the_contract() {
    let tmp = TempDir::new("compare");
    let out_dir = tmp.path().join("out");
    let file = tmp.path().join("short.toml");
    std::fs::write(&file, "name = \"short\"\nprofile = \"sine\"\nduration_s = 110.0\n[[fault]]\nsensor = 1\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 3.0\n").unwrap();
    let out = supervisor_cmd(tmp.path())
        .args(["compare", file.to_str().unwrap(), "--quiet", "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let json = Contract::Compare.assert_file_kept(&out_dir.join("compare.json"));
    assert_eq!(
        (json["without"]["in_flight_calibration"].as_bool(), json["with"]["in_flight_calibration"].as_bool()),
        (Some(false), Some(true))
    );
    assert_eq!((json["without"]["weighted_lse"].as_bool(), json["with"]["weighted_lse"].as_bool()), (Some(false), Some(true)));
    // The paper's figure 4: the 3 mg bias estimated within 2 % within 10 s (the correction
    // in force at 110 s: the first, after 1.25 s of data, is 1.3 of its σ from that bar).
    let c0 = c0_in_force_10_s_after_the_onset_mg(&json);
    assert!((c0 - 3.0).abs() < 0.06, "{c0} mg");
    // … and plotted against the truth: one PNG for the one faulty sensor.
    let png = std::fs::read(out_dir.join("coeff-short-sensor1.png")).unwrap_or_else(|e| panic!("no plot ({e}): {stdout}"));
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(!out_dir.join("coeff-short-sensor2.png").exists());
    let truth = json["with"]["coefficient_truth"].as_array().unwrap();
    assert_eq!(truth.len(), 2, "fault-free start, then the step at 100 s: {truth:?}");
}

/// `supervisor drill`: named drills run with a verdict each, drills.json keeps the shared
/// shape, and a user's drill scenario runs as a drill of its own.
#[test]
fn drill_runs_named_drills_and_user_scenarios() {
    let tmp = TempDir::new("drill");
    let out_dir = tmp.path().join("out");
    let mine = tmp.path().join("mine.toml");
    std::fs::write(&mine, "name = \"mine\"\nprofile = \"gto\"\nduration_s = 200.0\n[[process_fault]]\nprocess = \"calibrator\"\nat_s = 120.0\naction = \"kill\"\n").unwrap();
    let out = supervisor_cmd(tmp.path())
        .args(["drill", "kill-compensator-mid", "second-publisher", mine.to_str().unwrap(), "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("3 of 3 drills passed"), "{stdout}");
    let json = Contract::Drills.assert_file_kept(&out_dir.join("drills.json"));
    let names: Vec<_> = json.as_array().unwrap().iter().map(|d| d["name"].as_str().unwrap().to_string()).collect();
    assert_eq!(names[..2], ["kill-compensator-mid", "second-publisher"]);
    assert_eq!(json[0]["evidence"]["frames_lost"], 0);
    assert!(json[0]["evidence"]["detection_ms"].as_f64().unwrap() < 100.0);
    let bad = supervisor_cmd(tmp.path()).args(["drill", "no-such-drill"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--list"));
    // A drill that fails makes the whole run fail (SU-11): the navigator killed four times
    // within the restart window is stopped by the policy (3 per stage), so its fourth kill
    // is not followed by a restart — beside a drill that passes.
    let failing = tmp.path().join("failing.toml");
    let kills: String =
        (1..=4).map(|k| format!("[[process_fault]]\nprocess = \"navigator\"\nat_s = {}.0\naction = \"kill\"\n", 5 * k)).collect();
    std::fs::write(&failing, format!("name = \"failing\"\nprofile = \"gto\"\nduration_s = 60.0\n{kills}")).unwrap();
    let out = supervisor_cmd(tmp.path())
        .args(["drill", "kill-compensator-mid", failing.to_str().unwrap(), "--out", out_dir.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("1 of 2 drills passed") && stdout.contains("FAIL") && stdout.contains("restart policy exceeded"), "{stdout}");
    let json = Contract::Drills.assert_file_kept(&out_dir.join("drills.json"));
    assert_eq!((json[0]["passed"].as_bool(), json[1]["passed"].as_bool()), (Some(true), Some(false)), "{json}");
}

/// `supervisor bench --quick`: every figure of DESIGN §8 in bench.json (the shared shape),
/// measured, not made up — every frame of every run arrived (back-pressure, in both the
/// graph and the bare chain), each latency run flew its rate × duration, the CPU of the
/// processes was read from the kernel, and the targets name what they were judged on.
#[test]
fn bench_measures_every_figure_and_keeps_the_contract() {
    let tmp = TempDir::new("bench");
    let out_dir = tmp.path().join("out");
    let out = supervisor_cmd(tmp.path()).args(["bench", "--quick", "--out", out_dir.to_str().unwrap()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("graph / in-process") && stdout.contains("targets"), "{stdout}");
    let j = Contract::Bench.assert_file_kept(&out_dir.join("bench.json"));
    // … and a broken copy of it is not one: a string where a number belongs, a row missing.
    let mut broken = j.clone();
    broken["throughput_fps"]["graph"] = serde_json::json!("fast");
    assert!(!Contract::Bench.violations(&broken).is_empty());
    let mut broken = j.clone();
    broken["latency"][0].as_object_mut().unwrap().remove("graph_us");
    assert!(!Contract::Bench.violations(&broken).is_empty());
    let t = &j["throughput_fps"];
    assert_eq!(t["dropped"], 0);
    for k in ["graph", "inproc", "bare"] {
        assert!(t[k].as_f64().unwrap() > 10_000.0, "{k}: {t}");
    }
    let latency = j["latency"].as_array().unwrap();
    assert_eq!(latency.len(), 9, "three rates × three placements");
    for l in latency {
        let frames = l["frames"].as_u64().unwrap();
        let duration_s = l["duration_s"].as_f64().unwrap();
        let cpu_run = l["rate_hz"] == 1000 && l["placement"] == "unpinned";
        assert_eq!(duration_s, if cpu_run { 1.0 } else { 0.25 }, "{l}");
        assert_eq!(frames, (l["rate_hz"].as_f64().unwrap() * duration_s) as u64);
        assert_eq!((l["graph_frames_lost"].as_u64(), l["bare_frames_lost"].as_u64()), (Some(0), Some(0)), "{l}");
        // A latency no process graph can have is a clock or bookkeeping error: the path from
        // the emitter to the navigator's output is four iceoryx2 hops, and the fastest hop
        // measured on this machine (busy-polling) takes 0.7 µs — so no median below 2.8 µs,
        // in the graph or in the bare chain of as many hops. And a median above a second
        // at these rates would be a backlog of thousands of frames, which the zero frames
        // lost above exclude.
        for (name, h) in [("graph", &l["graph_us"]), ("bare", &l["bare_us"])] {
            let p50 = h["p50"].as_f64().unwrap();
            assert!((2.8..1e6).contains(&p50), "{name} p50 {p50} µs: {l}");
        }
    }
    // CPU read from the kernel: each stage's share between 0 and one whole core (a stage
    // is one thread), the supervisor's within the machine's cores, the total the sum of its parts, and the
    // whole no more than the machine's cores.
    let cpu = &j["cpu_percent"];
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    let parts = cpu["graph_at_1khz"].as_array().unwrap();
    assert_eq!(parts.len(), 6, "five stages and the supervisor");
    let shares: Vec<f64> = parts.iter().map(|p| p[1].as_f64().unwrap()).collect();
    for (p, c) in parts.iter().zip(&shares) {
        let limit = if p[0] == "supervisor" { 100.0 * cores } else { 100.0 };
        assert!((0.0..=limit * 1.05).contains(c), "{p}: {cpu}");
    }
    let total = cpu["graph_total_at_1khz"].as_f64().unwrap();
    assert!((total - shares.iter().sum::<f64>()).abs() < 1.0 && total > 0.0 && total <= 100.0 * cores * 1.05, "{cpu}");
    assert_eq!(j["long_run"]["lost"], 0);
    // Under interference: quiet and hogged flights at 1 kHz for each profile had (strict
    // only where it can be had, else said why), every frame navigated; a hog on each usable
    // core that really ran through the flight — at least a quarter of a core each: it can
    // lose no more than what the graph (≤ 20 % of a core at 1 kHz) and the tests running
    // beside this one (the other core's worth at most) take from it, and a hog never
    // started reads 0.
    let rows = j["interference"].as_array().unwrap();
    let skipped = j["interference_skipped"].as_array().unwrap();
    let profiles: Vec<&str> = rows.iter().map(|r| r["rt"].as_str().unwrap()).collect();
    assert!(profiles == ["off", "off", "strict", "strict"] || (profiles == ["off", "off"] && skipped.len() == 1), "{rows:?} {skipped:?}");
    let cores = bus::rt::usable_cores();
    for r in rows {
        assert_eq!(r["frames_lost"], 0, "{r}");
        let hogs = r["hog_cores"].as_array().unwrap().len();
        assert!(hogs == 0 || hogs == cores.len(), "{r}");
        let hog_cpu = r["hog_cpu_percent"].as_f64().unwrap();
        assert!(if hogs == 0 { hog_cpu == 0.0 } else { hog_cpu >= 25.0 * hogs as f64 }, "{r}");
    }
    assert_eq!(rows.iter().filter(|r| r["hog_cores"].as_array().unwrap().is_empty()).count(), rows.len() / 2);
    assert!(processes_mentioning("hexad-cpu-hog").is_empty(), "a hog left running");
    // The flight log's cost: the fast-pace flights flown again with --record (as many as
    // without, each a whole flight: a log of every message of it, five sample streams of
    // 48 000 frames and more), and the 1 kHz flight with it, losing nothing; its logs gone.
    let g = &j["recording"];
    assert_eq!(g["fast_wall_s_runs"].as_array().unwrap().len(), t["graph_runs"].as_array().unwrap().len(), "{g}");
    assert!(g["log_messages"].as_u64().unwrap() > 5 * t["frames"].as_u64().unwrap(), "{g}");
    assert_eq!(g["realtime_frames_lost"], 0, "{g}");
    assert!(g["fast_over_plain"].as_f64().unwrap() > 0.0 && g["realtime_p50_over_plain"].as_f64().unwrap() > 0.0, "{g}");
    let targets = j["targets"].as_array().unwrap();
    assert!(targets.iter().any(|t| t["name"] == "fast pace with --record"), "{targets:?}");
    assert!(targets.iter().all(|t| t["met"].as_bool().unwrap() || t["bound"].is_string()), "an unmet target says what bounds it");
    // Only this test runs bare chains.
    let left: Vec<_> =
        std::fs::read_dir("/dev/shm").unwrap().flatten().filter(|e| e.file_name().to_string_lossy().starts_with("hexad_bare")).collect();
    assert!(left.is_empty(), "bare chain files left: {left:?}");
}
