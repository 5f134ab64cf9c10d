//! Helpers shared by the end-to-end tests.
#![allow(dead_code)]

pub mod wakeups;

use icd::run::Pace;
use icd::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use supervisor::graph::{self, GraphOptions};
use supervisor::plan::FlightPlan;
use supervisor::report::Report;

pub fn bin_dir() -> PathBuf {
    graph::default_bin_dir()
}

/// A stage or supervisor executable, which must have been built.
pub fn exe(name: &str) -> PathBuf {
    let p = bin_dir().join(name);
    assert!(p.exists(), "{} missing: run `cargo build --release` before the tests (the README's test command does)", p.display());
    p
}

pub fn scenario(text: &str) -> Scenario {
    Scenario::parse(text, "test").expect("test scenario is valid")
}

pub fn plan(text: &str, pace: Pace) -> FlightPlan {
    FlightPlan::new(scenario(text), None, pace).expect("plan")
}

pub fn fly_graph(plan: &FlightPlan) -> Report {
    graph::fly(plan, &GraphOptions::new(bin_dir())).unwrap_or_else(|e| panic!("graph flight failed: {e}"))
}

/// A private temporary folder (removed when dropped).
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(tag: &str) -> TempDir {
        // Short on purpose: iceoryx2's socket paths live below the runs folder.
        let _ = tag;
        let p = PathBuf::from(format!("/tmp/hxt-{}", supervisor::plan::new_run_id()));
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }

    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        // HEXAD_TEST_KEEP=1 keeps a failed test's folder (reports, logs) to look at.
        if std::thread::panicking() && std::env::var_os("HEXAD_TEST_KEEP").is_some() {
            eprintln!("kept: {}", self.0.display());
            return;
        }
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A supervisor under test, stopped (SIGINT: it stops its stages and cleans up) if an
/// assertion fails while it flies — else it would fly on and write into the test's folder
/// after the folder was removed.
pub struct StopOnDrop(pub Child);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            // SAFETY: signalling the child we started.
            unsafe { libc::kill(self.0.id() as i32, libc::SIGINT) };
            let _ = self.0.wait();
        }
    }
}

/// The supervisor binary, with its runs' private folders under `tmp`.
pub fn supervisor_cmd(tmp: &Path) -> Command {
    let mut c = Command::new(exe("supervisor"));
    c.env("HEXAD_RUNS_DIR", tmp.join("r")).env("RUST_LOG", "warn");
    c
}

/// Processes whose command line mentions `needle` (the drills' own finder).
#[allow(unused_imports)]
pub use supervisor::drill::processes_mentioning;

/// The processes whose parent is `parent` (a supervisor's stages), with their command lines.
/// By parentage, not by name: a checkout's own path may hold any word (CI's did: `hexad-`).
pub fn children_of(parent: i32) -> Vec<(i32, String)> {
    let Ok(rd) = std::fs::read_dir("/proc") else { return Vec::new() };
    rd.flatten()
        .filter_map(|e| {
            let pid = e.file_name().to_string_lossy().parse::<i32>().ok()?;
            let [ppid] = bench::cpu::stat_fields(pid as u32, [4])?;
            let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
            (ppid == parent as u64).then(|| (pid, String::from_utf8_lossy(&cmdline).replace('\0', " ")))
        })
        .collect()
}

/// Waits for a run folder to appear under `<tmp>/r/` and returns (run id, folder).
pub fn wait_for_run_dir(tmp: &Path, timeout: std::time::Duration) -> (String, PathBuf) {
    let root = tmp.join("r");
    let start = std::time::Instant::now();
    loop {
        if let Ok(rd) = std::fs::read_dir(&root) {
            if let Some(e) = rd.flatten().find(|e| e.path().join("run.json").exists()) {
                return (e.file_name().to_string_lossy().to_string(), e.path());
            }
        }
        assert!(start.elapsed() < timeout, "no run folder appeared under {}", root.display());
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Polls `f` every 20 ms until it holds or `timeout` passes; whether it held.
pub fn wait_until(timeout: std::time::Duration, mut f: impl FnMut() -> bool) -> bool {
    let start = std::time::Instant::now();
    while start.elapsed() < timeout {
        if f() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    false
}

/// A JSON file the flight wrote (a report, a campaign's run), or a panic naming it.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// One flight of a test binary at a time, for tests whose verdicts are about time or
/// scheduling: the guard is held for the flight (a failed test poisons the lock; the
/// others still fly, one at a time). Each test binary has its own.
pub fn fly_alone() -> std::sync::MutexGuard<'static, ()> {
    static ONE_FLIGHT: std::sync::Mutex<()> = std::sync::Mutex::new(());
    ONE_FLIGHT.lock().unwrap_or_else(|p| p.into_inner())
}

/// Matches `got` against `expected` as multisets (each expected item takes one equal item
/// of `got`): the expected items left unmatched, and the items of `got` left over.
pub fn unmatched<T: PartialEq + Clone>(expected: &[T], mut got: Vec<T>) -> (Vec<T>, Vec<T>) {
    let mut missing = Vec::new();
    for k in expected {
        match got.iter().position(|x| x == k) {
            Some(i) => drop(got.remove(i)),
            None => missing.push(k.clone()),
        }
    }
    (missing, got)
}

/// The run after a crashed one: a short static flight in `tmp`, which must fly (exit 0).
/// It removes what a dead run left once that run's folder is 2 s old, hence the wait.
pub fn fly_the_run_after_a_crash(tmp: &Path, duration_s: f64, out: &str) {
    std::thread::sleep(std::time::Duration::from_millis(2100));
    let next = tmp.join("next.toml");
    std::fs::write(&next, format!("name = \"next\"\nprofile = \"static\"\nduration_s = {duration_s:?}\n")).unwrap();
    let run =
        supervisor_cmd(tmp).args(["run", next.to_str().unwrap(), "--quiet", "--out", tmp.join(out).to_str().unwrap()]).output().unwrap();
    assert_eq!(run.status.code(), Some(0), "{}", String::from_utf8_lossy(&run.stderr));
}

/// The sensor-1 c0 of the last update that came in force by 110 s, 10 s after the onset of
/// the 3-mg bias of the paper's figure 4 (mg); panics if none did.
pub fn c0_in_force_10_s_after_the_onset_mg(compare: &serde_json::Value) -> f64 {
    let updates = compare["with"]["coefficient_updates"].as_array().expect("coefficient_updates");
    let in_force = updates.iter().filter(|u| u["effective_t_s"].as_f64().unwrap() <= 110.0).last();
    let u = in_force.unwrap_or_else(|| panic!("F4: no update in force by 110 s: {updates:?}"));
    u["c0_mps2"][0].as_f64().unwrap() / icd::MG_MPS2
}
