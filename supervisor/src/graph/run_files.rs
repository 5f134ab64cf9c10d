//! A run's files: its private folder (with the supervisor's pid, how stale runs are told
//! from live ones) and its prefixed shared-memory files, removed on every way out.

use crate::plan::runs_root;
use bus::ports::iox_prefix;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the stage executables are: `HEXAD_BIN_DIR`, else beside this executable (a test
/// binary in `target/*/deps` looks one folder up).
pub fn default_bin_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("HEXAD_BIN_DIR") {
        return PathBuf::from(d);
    }
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    if dir.file_name().is_some_and(|n| n == "deps") { dir.parent().map(Path::to_path_buf).unwrap_or(dir) } else { dir }
}

/// The run's private folder and shared-memory files; removed when dropped.
pub(crate) struct RunFiles {
    run_id: String,
    run_dir: PathBuf,
}

impl RunFiles {
    pub(crate) fn create(run_id: &str, run_dir: &Path) -> std::io::Result<RunFiles> {
        std::fs::create_dir_all(run_dir)?;
        std::fs::write(run_dir.join("supervisor.pid"), std::process::id().to_string())?;
        Ok(RunFiles { run_id: run_id.to_string(), run_dir: run_dir.to_path_buf() })
    }

    /// The files of a run an earlier supervisor launched, taken over: this process is added
    /// to the run's supervisors (the stages take its ports for the graph's).
    pub(crate) fn adopt(run_id: &str, run_dir: &Path) -> std::io::Result<RunFiles> {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new().append(true).open(run_dir.join("supervisor.pid"))?;
        writeln!(f)?;
        write!(f, "{}", std::process::id())?;
        Ok(RunFiles { run_id: run_id.to_string(), run_dir: run_dir.to_path_buf() })
    }
}

impl Drop for RunFiles {
    fn drop(&mut self) {
        remove_run_files(&self.run_id, &self.run_dir);
    }
}

/// Removes a run's folder and every shared-memory file with its prefix.
pub fn remove_run_files(run_id: &str, run_dir: &Path) {
    let _ = std::fs::remove_dir_all(run_dir);
    for f in leftover_shm_files(run_id) {
        let _ = std::fs::remove_file(f);
    }
}

/// Shared-memory files of a run still on the machine (for tests and drills).
pub fn leftover_shm_files(run_id: &str) -> Vec<PathBuf> {
    let prefix = iox_prefix(run_id);
    std::fs::read_dir("/dev/shm")
        .map(|rd| rd.flatten().filter(|e| e.file_name().to_string_lossy().starts_with(&prefix)).map(|e| e.path()).collect())
        .unwrap_or_default()
}

/// Removes what earlier runs left when their supervisor was killed: a run folder none of
/// whose supervisors and stages (`supervisor.pid`, `stages.pid`) is alive, with its shared
/// memory. A run whose stages fly on, waiting for a supervisor to adopt them, is not stale.
pub fn clean_stale_runs() -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(entries) = std::fs::read_dir(runs_root()) else {
        return cleaned;
    };
    for e in entries.flatten() {
        let dir = e.path();
        let run_id = e.file_name().to_string_lossy().to_string();
        // The run's own lists (a folder whose lists cannot be read is stale).
        let alive = bus::admission::Membership::of_run(&dir)
            .is_ok_and(|m| m.supervisor_pids.iter().chain(&m.stage_pids).any(|&pid| bus::admission::process_exists(pid)));
        let young = e.metadata().and_then(|m| m.modified()).is_ok_and(|t| t.elapsed().unwrap_or_default() < Duration::from_secs(2));
        if !alive && !young {
            remove_run_files(&run_id, &dir);
            cleaned.push(run_id);
        }
    }
    cleaned
}
