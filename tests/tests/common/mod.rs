//! Helpers shared by the end-to-end tests.
#![allow(dead_code)]

use icd::run::Pace;
use icd::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::Command;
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
        let _ = std::fs::remove_dir_all(&self.0);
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
