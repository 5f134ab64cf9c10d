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
fn spawn_one(stage: Stage, args: &[&Path], opts: &GraphOptions, pace: Pace, restart: u32, tie: Tie) -> Result<StageProcess, FlightError> {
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
    // Pinned to its core, or free of the supervisor's own pinning. Killed with the
    // supervisor, unless one started again may adopt it (DESIGN §12): then it watches the
    // supervisor itself, and is listed in the run folder as a member of the graph.
    let cpu = opts.cpu_of.iter().find(|(s, _)| *s == stage).map(|(_, c)| *c);
    match tie {
        Tie::DiesWithSupervisor => bench::placement::tie_and_place_child(&mut cmd, cpu),
        Tie::Adoptable { .. } => bench::placement::place_child(&mut cmd, cpu),
    }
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
    if let Tie::Adoptable { run_dir } = tie {
        use std::io::Write;
        let listed = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(run_dir.join("stages.pid"))
            .and_then(|mut f| writeln!(f, "{}", child.id()));
        if let Err(e) = listed {
            tracing::warn!(%stage, "cannot list the stage in the run folder: {e}");
        }
    }
    Ok(StageProcess { stage, pid: child.id(), child: Some(child), pidfd: None, log, exit: None, restarts: restart })
}

/// Whether the stages die with the supervisor.
#[derive(Debug, Clone, Copy)]
pub(super) enum Tie<'a> {
    DiesWithSupervisor,
    /// A supervisor started again may adopt them (`--state`).
    Adoptable {
        run_dir: &'a Path,
    },
}

pub(super) struct StageProcess {
    pub(super) stage: Stage,
    pub(super) pid: u32,
    /// Our child; None for a stage adopted from an earlier supervisor.
    child: Option<Child>,
    /// How an adopted stage's exit is seen (it is not our child: no wait).
    pidfd: Option<std::os::fd::OwnedFd>,
    pub(super) log: Option<PathBuf>,
    pub(super) exit: Option<ExitStatus>,
    /// Restarts before this process.
    pub(super) restarts: u32,
}

/// What an adopted stage's exit is recorded as: its status went to the process that
/// reaped it, not to us (a wait status of exit code 255).
const ADOPTED_EXIT_UNKNOWN: i32 = 255 << 8;

impl StageProcess {
    /// A stage an earlier supervisor started (`None`: it is gone already).
    pub(super) fn adopt(stage: Stage, pid: u32, log: Option<PathBuf>, restarts: u32) -> Option<StageProcess> {
        use std::os::fd::FromRawFd;
        let fd = bus::supervisor_watch::pidfd_open(pid).ok()?;
        // SAFETY: fd was just opened and is owned by nothing else.
        let pidfd = unsafe { std::os::fd::OwnedFd::from_raw_fd(fd) };
        Some(StageProcess { stage, pid, child: None, pidfd: Some(pidfd), log, exit: None, restarts })
    }

    /// Whether it was adopted (not our child).
    pub(super) fn adopted(&self) -> bool {
        self.child.is_none()
    }

    fn try_wait(&mut self) -> Option<ExitStatus> {
        use std::os::fd::AsRawFd;
        use std::os::unix::process::ExitStatusExt;
        if let Some(c) = &mut self.child {
            return c.try_wait().ok().flatten();
        }
        let fd = self.pidfd.as_ref()?.as_raw_fd();
        bus::supervisor_watch::pidfd_exited(fd).then(|| ExitStatus::from_raw(ADOPTED_EXIT_UNKNOWN))
    }
}

/// The children of the supervisor; stopped (SIGTERM → SIGKILL) when dropped.
pub(super) struct Children {
    pub(super) procs: Vec<StageProcess>,
    grace: Duration,
    /// Exits seen but not yet handled.
    pending: Vec<(Stage, ExitStatus, Option<PathBuf>)>,
    pace: Pace,
    /// Spawned so that a supervisor started again may adopt them.
    adoptable: bool,
}

impl Children {
    pub(super) fn spawn(run_json: &Path, opts: &GraphOptions, pace: Pace, adoptable: bool) -> Result<Children, FlightError> {
        let mut children = Children { procs: Vec::new(), grace: opts.stop_grace, pending: Vec::new(), pace, adoptable };
        for stage in Stage::GRAPH {
            let p = spawn_one(stage, &[run_json], opts, pace, 0, children.tie(run_json))?;
            children.procs.push(p);
        }
        Ok(children)
    }

    /// The stages of a flight an earlier supervisor started: None if one is gone.
    pub(super) fn adopt(procs: Vec<StageProcess>, opts: &GraphOptions, pace: Pace) -> Children {
        Children { procs, grace: opts.stop_grace, pending: Vec::new(), pace, adoptable: true }
    }

    fn tie<'p>(&self, run_json: &'p Path) -> Tie<'p> {
        match (self.adoptable, run_json.parent()) {
            (true, Some(run_dir)) => Tie::Adoptable { run_dir },
            _ => Tie::DiesWithSupervisor,
        }
    }

    /// Starts a stage again in place of its dead process.
    pub(super) fn respawn(&mut self, stage: Stage, args: &[&Path], opts: &GraphOptions, restart: u32) -> Result<u32, FlightError> {
        let tie = self.tie(args[0]);
        let p = spawn_one(stage, args, opts, self.pace, restart, tie)?;
        let pid = p.pid;
        match self.procs.iter_mut().find(|p| p.stage == stage) {
            Some(slot) => *slot = p,
            None => self.procs.push(p),
        }
        Ok(pid)
    }

    /// CPU seconds each live child has used so far, by pid.
    pub(super) fn cpu_s(&self) -> BTreeMap<u32, f64> {
        self.procs.iter().filter_map(|p| Some((p.pid, bench::cpu::process_cpu_s(p.pid)?))).collect()
    }

    pub(super) fn pid(&self, stage: Stage) -> Option<i32> {
        self.procs.iter().find(|p| p.stage == stage && p.exit.is_none()).map(|p| p.pid as i32)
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
                if let Some(status) = p.try_wait() {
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
                unsafe { libc::kill(p.pid as i32, sig) };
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
            let deadline = Instant::now() + Duration::from_secs(1);
            for p in &mut self.procs {
                while p.exit.is_none() {
                    match &mut p.child {
                        Some(c) => p.exit = c.wait().ok().or(Some(std::os::unix::process::ExitStatusExt::from_raw(libc::SIGKILL))),
                        // Not ours to wait for: seen gone through its pidfd.
                        None if Instant::now() < deadline => {
                            p.exit = p.try_wait();
                            std::thread::sleep(Duration::from_millis(2));
                        }
                        None => break,
                    }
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
