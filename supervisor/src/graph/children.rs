//! The stage processes: spawned each in its own process group, tied to the supervisor's
//! life, logging to their own files; polled for exits, signalled, stopped (SIGTERM, then
//! SIGKILL after a grace period) on every way out.

use super::{FlightError, GraphOptions};
use icd::run::Pace;
use icd::stage::Stage;
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The nice value of the stages off the latency path (the calibrator), in realtime pace.
pub const OFF_PATH_NICE: i32 = 5;

/// Spawns one stage process: its own process group, killed by the kernel if the
/// supervisor dies, stderr to its log (`<stage>.log`, then `<stage>.<n>.log` after the
/// n-th restart).
fn spawn_one(stage: Stage, args: &[&Path], opts: &GraphOptions, pace: Pace, restart: u32) -> Result<StageProcess, FlightError> {
    let exe = opts.bin_dir.join(stage.executable());
    let mut cmd = Command::new(&exe);
    cmd.args(args).stdin(Stdio::null()).stdout(Stdio::null()).process_group(0);
    // The service manager speaks to the supervisor alone (DESIGN §12).
    for var in crate::service::CHILD_ENV_REMOVED {
        cmd.env_remove(var);
    }
    let log = match &opts.log_dir {
        Some(dir) => {
            let name = if restart == 0 { format!("{}.log", stage.name()) } else { format!("{}.{restart}.log", stage.name()) };
            let path = dir.join(name);
            let file = std::fs::File::create(&path).map_err(|e| FlightError::Launch(format!("{}: {e}", path.display())))?;
            cmd.stderr(file);
            Some(path)
        }
        None => None,
    };
    // Children never outlive the supervisor; pinned to its core, or free of the
    // supervisor's own pinning.
    bench::placement::tie_and_place_child(&mut cmd, opts.cpu_of.iter().find(|(s, _)| *s == stage).map(|(_, c)| *c));
    if stage == Stage::Calibrator && pace == Pace::Realtime {
        // Off the latency path (its updates take effect frames later): where it shares a
        // core with the path, the path's stages go first. Not in fast pace, where the
        // throughput needs every stage's share of the cores (measured: it cost there).
        // SAFETY: setpriority is async-signal-safe.
        unsafe {
            cmd.pre_exec(|| {
                libc::setpriority(libc::PRIO_PROCESS, 0, OFF_PATH_NICE);
                Ok(())
            });
        }
    }
    let child = cmd
        .spawn()
        .map_err(|e| FlightError::Launch(format!("{}: {e} (build the workspace first: cargo build --release)", exe.display())))?;
    tracing::debug!(%stage, pid = child.id(), restart, "spawned");
    Ok(StageProcess { stage, child, log, exit: None })
}

pub(super) struct StageProcess {
    pub(super) stage: Stage,
    pub(super) child: Child,
    pub(super) log: Option<PathBuf>,
    pub(super) exit: Option<ExitStatus>,
}

/// The children of the supervisor; stopped (SIGTERM → SIGKILL) when dropped.
pub(super) struct Children {
    pub(super) procs: Vec<StageProcess>,
    grace: Duration,
    /// Exits seen but not yet handled.
    pending: Vec<(Stage, ExitStatus, Option<PathBuf>)>,
    pace: Pace,
}

impl Children {
    pub(super) fn spawn(run_json: &Path, opts: &GraphOptions, pace: Pace) -> Result<Children, FlightError> {
        let mut children = Children { procs: Vec::new(), grace: opts.stop_grace, pending: Vec::new(), pace };
        for stage in Stage::GRAPH {
            let p = spawn_one(stage, &[run_json], opts, pace, 0)?;
            children.procs.push(p);
        }
        Ok(children)
    }

    /// Starts a stage again in place of its dead process.
    pub(super) fn respawn(&mut self, stage: Stage, args: &[&Path], opts: &GraphOptions, restart: u32) -> Result<u32, FlightError> {
        let p = spawn_one(stage, args, opts, self.pace, restart)?;
        let pid = p.child.id();
        match self.procs.iter_mut().find(|p| p.stage == stage) {
            Some(slot) => *slot = p,
            None => self.procs.push(p),
        }
        Ok(pid)
    }

    /// CPU seconds each live child has used so far, by pid.
    pub(super) fn cpu_s(&self) -> BTreeMap<u32, f64> {
        self.procs.iter().filter_map(|p| Some((p.child.id(), bench::cpu::process_cpu_s(p.child.id())?))).collect()
    }

    pub(super) fn pid(&self, stage: Stage) -> Option<i32> {
        self.procs.iter().find(|p| p.stage == stage && p.exit.is_none()).map(|p| p.child.id() as i32)
    }

    /// Sends a signal to a live stage.
    pub(super) fn signal(&self, stage: Stage, sig: i32) {
        if let Some(pid) = self.pid(stage) {
            // SAFETY: signalling our own child by pid.
            unsafe { libc::kill(pid, sig) };
        }
    }

    /// Hands an exit back, to be handled later.
    pub(super) fn unpoll(&mut self, exit: (Stage, ExitStatus, Option<PathBuf>)) {
        self.pending.push(exit);
    }

    /// A child that has exited since the last call.
    pub(super) fn poll_exit(&mut self) -> Option<(Stage, ExitStatus, Option<PathBuf>)> {
        if !self.pending.is_empty() {
            return Some(self.pending.remove(0));
        }
        for p in &mut self.procs {
            if p.exit.is_none() {
                if let Ok(Some(status)) = p.child.try_wait() {
                    p.exit = Some(status);
                    return Some((p.stage, status, p.log.clone()));
                }
            }
        }
        None
    }

    pub(super) fn all_exited(&mut self) -> bool {
        while self.poll_exit().is_some() {}
        self.procs.iter().all(|p| p.exit.is_some())
    }

    fn signal_alive(&mut self, sig: i32) {
        for p in &mut self.procs {
            if p.exit.is_none() {
                // SAFETY: signalling our own child by pid.
                unsafe { libc::kill(p.child.id() as i32, sig) };
            }
        }
    }

    /// Waits up to `wait` for every child to exit by itself, then SIGTERM, then SIGKILL.
    pub(super) fn stop(&mut self, wait: Duration) {
        let deadline = Instant::now() + wait;
        while !self.all_exited() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
        }
        if self.all_exited() {
            return;
        }
        self.signal_alive(libc::SIGTERM);
        let deadline = Instant::now() + self.grace;
        while !self.all_exited() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        if !self.all_exited() {
            tracing::warn!("stages still alive after SIGTERM and {:?}: SIGKILL", self.grace);
            self.signal_alive(libc::SIGKILL);
            for p in &mut self.procs {
                if p.exit.is_none() {
                    p.exit = p.child.wait().ok();
                }
            }
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop(Duration::ZERO);
    }
}

pub(super) fn log_tail(path: &Option<PathBuf>) -> String {
    let Some(p) = path else { return String::new() };
    let text = std::fs::read_to_string(p).unwrap_or_default();
    let lines: Vec<_> = text.lines().rev().take(8).collect();
    lines.into_iter().rev().collect::<Vec<_>>().join("\n")
}
