//! Interruptions of the supervisor itself: Ctrl-C, SIGKILL, and the run after a crash.

mod common;

use common::*;
use std::time::{Duration, Instant};

const LONG_REALTIME: &str = "name = \"long\"\nprofile = \"static\"\nduration_s = 120.0\nrate_hz = 100\n";

fn wait_exit(child: &mut std::process::Child, timeout: Duration) -> Option<std::process::ExitStatus> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

fn wait_for<T>(timeout: Duration, mut f: impl FnMut() -> Option<T>) -> Option<T> {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if let Some(x) = f() {
            return Some(x);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}

/// Starts a long realtime flight and waits until its five stage processes run.
fn start_long_flight(tmp: &TempDir) -> (std::process::Child, String, std::path::PathBuf) {
    let file = tmp.path().join("long.toml");
    std::fs::write(&file, LONG_REALTIME).unwrap();
    let child = supervisor_cmd(tmp.path())
        .args(["run", file.to_str().unwrap(), "--pace", "realtime", "--quiet", "--out", tmp.path().join("out").to_str().unwrap()])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let (run_id, run_dir) = wait_for_run_dir(tmp.path(), Duration::from_secs(10));
    assert!(wait_until(Duration::from_secs(10), || processes_mentioning(&run_id).len() == 5), "five stage processes");
    (child, run_id, run_dir)
}

/// The report a flight that ended early leaves in `<tmp>/out`: the contract kept,
/// `completed: false`, and `end_reason` saying `why`.
fn assert_incomplete_report(tmp: &TempDir, why: &str) -> serde_json::Value {
    let report = tests::Contract::Report.assert_file_kept(&tmp.path().join("out/report.json"));
    assert_eq!(report["completed"], false);
    assert!(report["end_reason"].as_str().is_some_and(|r| r.contains(why)), "{}", report["end_reason"]);
    report
}

#[test]
fn ctrl_c_stops_the_flight_and_leaves_nothing_behind() {
    let tmp = TempDir::new("sigint");
    let (mut child, run_id, run_dir) = start_long_flight(&tmp);
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = wait_exit(&mut child, Duration::from_secs(10)).expect("supervisor exits after Ctrl-C");
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    // The flight that ended early still leaves its report, with what flew and why it ended.
    let report = assert_incomplete_report(&tmp, "interrupted");
    assert!(report["frames"]["navigated"].as_u64().unwrap() > 0, "half a second of a 100 Hz flight flew");
    assert!(processes_mentioning(&run_id).is_empty(), "stages outlived the supervisor");
    assert!(!run_dir.exists());
    assert!(supervisor::graph::leftover_shm_files(&run_id).is_empty());
}

#[test]
fn a_killed_supervisor_takes_its_stages_along_and_the_next_run_cleans_up() {
    let tmp = TempDir::new("sigkill");
    let (mut child, run_id, run_dir) = start_long_flight(&tmp);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        wait_until(Duration::from_secs(5), || processes_mentioning(&run_id).is_empty()),
        "orphaned stages: {:?}",
        processes_mentioning(&run_id)
    );
    assert!(run_dir.exists(), "a SIGKILLed supervisor cannot clean up");
    assert!(!supervisor::graph::leftover_shm_files(&run_id).is_empty(), "stale shared memory expected");
    // The next run notices the dead run and removes what it left.
    fly_the_run_after_a_crash(tmp.path(), 2.0, "out2");
    assert!(!run_dir.exists(), "stale run folder not cleaned");
    assert!(supervisor::graph::leftover_shm_files(&run_id).is_empty(), "stale shared memory not cleaned");
}

/// A stage that dies again and again is restarted until the restart policy's intensity
/// (3 within 60 s) is exceeded; the navigator has no degraded mode, so the fourth death
/// stops the flight in order: exit 1 naming the stage and the policy, nothing left behind.
#[test]
fn a_stage_that_keeps_dying_stops_the_flight_by_the_restart_policy() {
    let tmp = TempDir::new("stagedeath");
    let (mut child, run_id, run_dir) = start_long_flight(&tmp);
    let navigator = || {
        processes_mentioning(&run_id)
            .into_iter()
            .find(|pid| std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|c| c.trim() == "hexad-navigator"))
    };
    let mut killed = Vec::new();
    for _ in 0..4 {
        let victim = wait_for(Duration::from_secs(10), || navigator().filter(|p| !killed.contains(p))).expect("a (restarted) navigator");
        // Let the restart settle (attached and running) before the next blow.
        std::thread::sleep(Duration::from_millis(300));
        // SAFETY: killing a process this test's supervisor started.
        unsafe { libc::kill(victim, libc::SIGKILL) };
        killed.push(victim);
    }
    let status = wait_exit(&mut child, Duration::from_secs(15)).expect("the supervisor stops the flight");
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("navigator") && err.contains("restart policy exceeded"), "{err}");
    let report = assert_incomplete_report(&tmp, "restart policy exceeded");
    // The three restarts before the stop are in it.
    assert_eq!(report["restarts"].as_array().unwrap().len(), 3, "{}", report["restarts"]);
    assert!(wait_until(Duration::from_secs(5), || processes_mentioning(&run_id).is_empty()));
    assert!(!run_dir.exists());
    assert!(supervisor::graph::leftover_shm_files(&run_id).is_empty());
}
