//! The supervisor's death is not the flight's (issue 14 point 5, DESIGN §12): with
//! `--state DIR` a supervisor killed with SIGKILL mid-flight and started again with the same
//! command line (what `Restart=on-failure` does) takes the flight over from its stages, which
//! flew on without it; with no supervisor back within the grace period the stages stop.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

// One flight at a time (`fly_alone`): the realtime flight's verdicts are about time (a
// late emitter is named slow), and beside the fast-pace flight of 480 000 frames, which
// takes both cores, the emitter did run late (CI, 2026-12-20: ten deadline misses and a
// slow_stage; here 4 of 6 runs failed so). The same reason keeps `restarts_realtime.rs`
// in a binary of its own.

fn run_cmd(tmp: &Path, scenario: &Path, pace: &str, state: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = supervisor_cmd(tmp);
    c.args(["run", scenario.to_str().unwrap(), "--pace", pace, "--quiet", "--state"])
        .arg(state)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    c
}

fn report(out: &Path) -> serde_json::Value {
    read_json(&out.join("report.json"))
}

/// Flies `scenario` undisturbed (fast pace) and returns its report.
fn reference(tmp: &Path, scenario: &Path) -> serde_json::Value {
    let out = tmp.join("ref");
    let status = supervisor_cmd(tmp)
        .args(["run", scenario.to_str().unwrap(), "--quiet", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    report(&out)
}

/// Starts the flight, kills its supervisor `after` its first snapshot that holds an output,
/// starts it again with the same command line; returns the report of the whole flight.
fn kill_and_start_again(tmp: &Path, scenario: &Path, pace: &str, after: Duration, extra: &[&str]) -> (serde_json::Value, String) {
    let (state, out) = (tmp.join("state"), tmp.join("out"));
    let mut first = StopOnDrop(run_cmd(tmp, scenario, pace, &state, &out, extra).spawn().unwrap());
    // A snapshot with some of the flight in it (the first one is written before any output:
    // on a slow machine 100 ms after it were still before the first, and the kill would not
    // be mid-flight).
    let state_dir = supervisor::snapshot::StateDir { dir: state.clone() };
    let flown = || state_dir.snapshot().is_ok_and(|s| s.recorder.navigated() > 0);
    assert!(wait_until(Duration::from_secs(20), flown), "no snapshot with an output in it");
    let (run_id, _) = wait_for_run_dir(tmp, Duration::from_secs(5));
    std::thread::sleep(after);
    first.0.kill().unwrap();
    first.0.wait().unwrap();
    // The stages fly on without it.
    let stages = processes_mentioning(&run_id);
    assert_eq!(stages.len(), 5, "the stages outlive the killed supervisor");
    let status = run_cmd(tmp, scenario, pace, &state, &out, extra).status().unwrap();
    assert_eq!(status.code(), Some(0), "the supervisor started again completes the flight");
    assert!(wait_until(Duration::from_secs(5), || processes_mentioning(&run_id).is_empty()), "stages left behind");
    assert!(supervisor::graph::leftover_shm_files(&run_id).is_empty(), "shared memory left behind");
    assert!(!state.join("flight.json").exists(), "the state folder still names a flight that is over");
    (report(&out), run_id)
}

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

/// What the whole flight's report must show: every frame navigated, none dropped, one
/// supervisor restart listed with the frame it resumed at, and the same navigation as the
/// undisturbed flight — bit for bit (the nav digest), which is stronger than issue 14's
/// "injection within 1 km": with no frame lost and every stage's state kept, nothing can
/// differ.
fn assert_whole_flight(r: &serde_json::Value, reference: &serde_json::Value, realtime: bool) {
    let total = reference["frames"]["navigated"].as_u64().unwrap();
    assert_eq!(r["completed"], true);
    assert_eq!(r["frames"]["navigated"].as_u64(), Some(total));
    assert_eq!(r["frames"]["dropped"].as_u64(), Some(0));
    let restarts: Vec<_> = r["restarts"].as_array().unwrap().iter().filter(|x| x["process"] == "supervisor").collect();
    assert_eq!(restarts.len(), 1, "the supervisor's restart is listed: {:?}", r["restarts"]);
    let resumed = restarts[0]["resumed_seq"].as_u64().unwrap();
    assert!(resumed > 0 && resumed < total, "killed mid-flight: resumed at {resumed} of {total}");
    assert!(r["events"].as_array().unwrap().iter().any(|e| e["kind"] == "restart" && e["process"] == "supervisor"));
    let lost: Vec<_> = r["events"].as_array().unwrap().iter().filter(|e| e["kind"] == "events_lost" || e["kind"] == "frame_gap").collect();
    assert!(lost.is_empty(), "nothing lost: {lost:#?}");
    assert_eq!(r["nav_digest"], reference["nav_digest"], "the navigation of the undisturbed flight");
    // Every event of the undisturbed flight, and besides only the restart (and, in
    // realtime pace, the late samples of the outage: the emulator was held up by it).
    let kinds = |v: &serde_json::Value| {
        let mut k: Vec<String> = v["events"].as_array().unwrap().iter().map(|e| format!("{} {}", e["kind"], e["process"])).collect();
        k.sort();
        k
    };
    let (missing, extra) = unmatched(&kinds(reference), kinds(r));
    assert!(missing.is_empty(), "events of the undisturbed flight missing: {missing:?}");
    let allowed = |k: &String| k.starts_with("\"restart\" \"supervisor\"") || (realtime && k.starts_with("\"deadline_miss\""));
    let supervision: Vec<String> =
        r["events"].as_array().unwrap().iter().map(|e| format!("{} {} {} {}", e["t_s"], e["kind"], e["process"], e["detail"])).collect();
    let unexpected: Vec<&String> = extra.iter().filter(|k| !allowed(k)).collect();
    assert!(
        unexpected.is_empty() && extra.iter().filter(|k| k.starts_with("\"restart\"")).count() == 1,
        "extra events: {unexpected:?} (and {} allowed); the flight's events but deadline misses: {:#?}",
        extra.len() - unexpected.len(),
        supervision.iter().filter(|e| !e.contains("\"deadline_miss\"")).collect::<Vec<_>>()
    );
    // CPU read from the kernel over the time this supervisor saw: a stage is one thread, so
    // no more than a core (5 % for the clock ticks' rounding). (Too loose to catch the
    // adopted stages' CPU from before the take-over counted over the time since it, which
    // these short flights leave under a core: planted, it passed.)
    for p in r["processes"].as_array().unwrap() {
        let cpu = p["cpu_percent"].as_f64().unwrap();
        assert!((0.0..=105.0).contains(&cpu), "{p}");
    }
    if !reference["injection"].is_null() {
        let d = r["injection"]["error"]["apogee_km"].as_f64().unwrap() - reference["injection"]["error"]["apogee_km"].as_f64().unwrap();
        assert!(d.abs() < 1.0, "injection {d} km from the undisturbed flight's");
    }
}

/// Fast pace, the paper's table-5 case (480 000 frames, the calibrator correcting two
/// biases): killed 100 ms after the first snapshot with outputs, far inside the flight.
#[test]
fn a_supervisor_killed_in_fast_pace_is_started_again_and_the_flight_is_the_undisturbed_one() {
    let _alone = fly_alone();
    let tmp = TempDir::new("sup-fast");
    let scenario = scenarios_dir().join("t5-gto-two-biases.toml");
    let reference = reference(tmp.path(), &scenario);
    let (r, _) = kill_and_start_again(tmp.path(), &scenario, "fast", Duration::from_millis(100), &[]);
    assert_whole_flight(&r, &reference, false);
}

/// Realtime pace at 400 Hz: the stages fly on while no supervisor is there; the outputs of
/// the outage reach the new one late (counted with the restart), none lost. A fault-free
/// flight navigates the same in both paces, so the fast one is the reference.
#[test]
fn a_supervisor_killed_in_realtime_pace_is_started_again_and_nothing_is_lost() {
    let _alone = fly_alone();
    let tmp = TempDir::new("sup-rt");
    let scenario = tmp.path().join("stand.toml");
    std::fs::write(&scenario, "name = \"stand\"\nprofile = \"static\"\nduration_s = 6.0\n").unwrap();
    let reference = reference(tmp.path(), &scenario);
    // Its events are judged in time too (no slow_stage): flown again if the machine itself
    // was out of its envelope (`common::wakeups`).
    let r = wakeups::realtime_verdict(
        "a supervisor killed in realtime pace",
        || {
            for old in ["state", "out"] {
                let _ = std::fs::remove_dir_all(tmp.path().join(old));
            }
            kill_and_start_again(tmp.path(), &scenario, "realtime", Duration::from_millis(1500), &["--record"]).0
        },
        |r| assert_whole_flight(r, &reference, true),
    );
    // `--record`: the killed supervisor's log ends at its last chunk; the one that took over
    // records the rest of the flight in flight.1.mcap, to its last frame, finished.
    let first = flight_log::FlightLog::open(&tmp.path().join("out/flight.mcap")).unwrap().info();
    let rest = flight_log::FlightLog::open(&tmp.path().join("out/flight.1.mcap")).unwrap().info();
    assert!(!first.complete && rest.complete);
    let (a, b) = (first.channel("nav").unwrap(), rest.channel("nav").unwrap());
    assert!(a.messages > 0 && a.gaps.is_empty(), "{a:?}");
    assert!(b.gaps.is_empty() && b.last_ns == Some(6_000_000_000) && b.first_ns > a.last_ns, "{a:?} {b:?}");
    let restart = r["restarts"].as_array().unwrap().iter().find(|x| x["process"] == "supervisor").unwrap().clone();
    assert!(restart["frames_late"].as_u64().unwrap() > 0, "the outage's outputs came late: {restart}");
}

/// No supervisor back: the stages stop once the grace period is over (1 s here: the
/// detection within a heartbeat period, 50 ms, then the stage's orderly exit, measured
/// 1.5 s here, inside the 4 s allowed), and the next supervisor with the same state folder
/// flies a new flight and removes what the abandoned one left.
#[test]
fn with_no_supervisor_back_the_stages_stop_after_the_grace_period() {
    let _alone = fly_alone();
    let tmp = TempDir::new("sup-grace");
    let scenario = tmp.path().join("long.toml");
    std::fs::write(&scenario, "name = \"long\"\nprofile = \"static\"\nduration_s = 60.0\n").unwrap();
    let (state, out) = (tmp.path().join("state"), tmp.path().join("out"));
    let mut first = StopOnDrop(run_cmd(tmp.path(), &scenario, "realtime", &state, &out, &["--supervisor-grace-s", "1"]).spawn().unwrap());
    assert!(wait_until(Duration::from_secs(20), || state.join("snapshot.postcard").exists()));
    let (run_id, run_dir) = wait_for_run_dir(tmp.path(), Duration::from_secs(5));
    first.0.kill().unwrap();
    first.0.wait().unwrap();
    let killed = std::time::Instant::now();
    std::thread::sleep(Duration::from_millis(700));
    assert_eq!(processes_mentioning(&run_id).len(), 5, "within the grace period the stages fly on");
    assert!(wait_until(Duration::from_secs(5), || processes_mentioning(&run_id).is_empty()), "orphans left flying");
    let gone_after = killed.elapsed();
    assert!(gone_after < Duration::from_secs(5), "stages gone {gone_after:?} after the kill");
    // The next one: a new flight (the old stages are gone), and the old run cleaned.
    std::fs::write(&scenario, "name = \"long\"\nprofile = \"static\"\nduration_s = 2.0\n").unwrap();
    let status = run_cmd(tmp.path(), &scenario, "fast", &state, &out, &[]).status().unwrap();
    assert_eq!(status.code(), Some(0));
    assert!(!run_dir.exists() && supervisor::graph::leftover_shm_files(&run_id).is_empty(), "the abandoned run's files removed");
    assert!(report(&out)["restarts"].as_array().unwrap().is_empty(), "a new flight, not a take-over");
}
