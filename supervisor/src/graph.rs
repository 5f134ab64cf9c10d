//! The process graph: one OS process per stage, frames over iceoryx2 shared memory.
//!
//! Launch protocol: the supervisor creates every service of the run and holds it; spawns
//! the stages (each in its own process group, killed by the kernel if the supervisor dies);
//! waits until every stage says Ready (all its ports exist); lets connections settle; sends
//! Go. It then records truth, navigation, events and heartbeats until every frame is
//! navigated and every stage is Done, sends Shutdown, and reaps the children — SIGTERM,
//! then SIGKILL after a grace period, for any that linger. The run's folder and its
//! prefixed shared-memory files are removed on every way out, Ctrl-C included.

use crate::plan::{FlightPlan, runs_root};
use crate::record::{FlightRecorder, ProcessCounters};
use crate::report::Report;
use bus::ports::iox_prefix;
use bus::{Bus, BusError, Connect, signals};
use icd::frames::{CoeffUpdate, ControlFrame, ControlKind, EventFrame, Heartbeat, NavFrame, StageState, TruthFrame};
use icd::services::{COEFF, CONTROL, EVENTS, HEARTBEAT, NAV, TRUTH};
use icd::stage::Stage;
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct GraphOptions {
    /// Where the `hexad-*` stage executables are.
    pub bin_dir: PathBuf,
    /// Each stage's stderr goes to `<log_dir>/<stage>.log`; inherited when `None`.
    pub log_dir: Option<PathBuf>,
    /// Show a progress bar (when stderr is a terminal).
    pub progress: bool,
    pub start_timeout: Duration,
    /// No new frame navigated for this long: the flight has stalled.
    pub stall_timeout: Duration,
    /// Grace between SIGTERM and SIGKILL.
    pub stop_grace: Duration,
}

impl GraphOptions {
    pub fn new(bin_dir: PathBuf) -> GraphOptions {
        GraphOptions {
            bin_dir,
            log_dir: None,
            progress: false,
            start_timeout: Duration::from_secs(20),
            stall_timeout: Duration::from_secs(10),
            stop_grace: Duration::from_secs(2),
        }
    }
}

/// Why a flight could not be completed (exit status 1).
#[derive(Debug, Clone, PartialEq)]
pub enum FlightError {
    Launch(String),
    Transport(String),
    StageDied { stage: Stage, status: String, log_tail: String },
    Stalled(String),
    Interrupted(i32),
}

impl std::fmt::Display for FlightError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FlightError::Launch(m) => write!(f, "could not launch the graph: {m}"),
            FlightError::Transport(m) => write!(f, "transport failure: {m}"),
            FlightError::StageDied { stage, status, log_tail } => {
                write!(f, "stage {stage} died ({status})")?;
                if !log_tail.is_empty() {
                    write!(f, "; its last words:\n{log_tail}")?;
                }
                Ok(())
            }
            FlightError::Stalled(m) => write!(f, "the flight stalled: {m}"),
            FlightError::Interrupted(sig) => write!(f, "interrupted by signal {sig}"),
        }
    }
}

impl From<BusError> for FlightError {
    fn from(e: BusError) -> Self {
        FlightError::Transport(e.0)
    }
}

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
struct RunFiles {
    run_id: String,
    run_dir: PathBuf,
}

impl RunFiles {
    fn create(run_id: &str, run_dir: &Path) -> std::io::Result<RunFiles> {
        std::fs::create_dir_all(run_dir)?;
        std::fs::write(run_dir.join("supervisor.pid"), std::process::id().to_string())?;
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

/// Removes what earlier runs left when their supervisor was killed: a run folder whose
/// supervisor pid is no longer alive, with its shared memory.
pub fn clean_stale_runs() -> Vec<String> {
    let mut cleaned = Vec::new();
    let Ok(entries) = std::fs::read_dir(runs_root()) else {
        return cleaned;
    };
    for e in entries.flatten() {
        let dir = e.path();
        let run_id = e.file_name().to_string_lossy().to_string();
        let alive = std::fs::read_to_string(dir.join("supervisor.pid"))
            .ok()
            .and_then(|p| p.trim().parse::<i32>().ok())
            // SAFETY: kill with signal 0 only checks that the process exists.
            .is_some_and(|pid| unsafe { libc::kill(pid, 0) } == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM));
        let young = e.metadata().and_then(|m| m.modified()).is_ok_and(|t| t.elapsed().unwrap_or_default() < Duration::from_secs(2));
        if !alive && !young {
            remove_run_files(&run_id, &dir);
            cleaned.push(run_id);
        }
    }
    cleaned
}

struct StageProcess {
    stage: Stage,
    child: Child,
    log: Option<PathBuf>,
    exit: Option<ExitStatus>,
}

/// The children of the supervisor; stopped (SIGTERM → SIGKILL) when dropped.
struct Children {
    procs: Vec<StageProcess>,
    grace: Duration,
}

impl Children {
    fn spawn(run_json: &Path, opts: &GraphOptions) -> Result<Children, FlightError> {
        let mut children = Children { procs: Vec::new(), grace: opts.stop_grace };
        let parent = std::process::id() as i32;
        for stage in Stage::GRAPH {
            let exe = opts.bin_dir.join(stage.executable());
            let mut cmd = Command::new(&exe);
            cmd.arg(run_json).stdin(Stdio::null()).stdout(Stdio::null()).process_group(0);
            let log = match &opts.log_dir {
                Some(dir) => {
                    let path = dir.join(format!("{}.log", stage.name()));
                    let file = std::fs::File::create(&path).map_err(|e| FlightError::Launch(format!("{}: {e}", path.display())))?;
                    cmd.stderr(file);
                    Some(path)
                }
                None => None,
            };
            // SAFETY: only async-signal-safe calls between fork and exec.
            unsafe {
                cmd.pre_exec(move || {
                    // Children never outlive the supervisor, even if it is SIGKILLed.
                    libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                    if libc::getppid() != parent {
                        libc::_exit(1);
                    }
                    Ok(())
                });
            }
            let child = cmd
                .spawn()
                .map_err(|e| FlightError::Launch(format!("{}: {e} (build the workspace first: cargo build --release)", exe.display())))?;
            tracing::debug!(%stage, pid = child.id(), "spawned");
            children.procs.push(StageProcess { stage, child, log, exit: None });
        }
        Ok(children)
    }

    /// A child that has exited since the last call.
    fn poll_exit(&mut self) -> Option<(Stage, ExitStatus, Option<PathBuf>)> {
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

    fn all_exited(&mut self) -> bool {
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
    fn stop(&mut self, wait: Duration) {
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

fn log_tail(path: &Option<PathBuf>) -> String {
    let Some(p) = path else { return String::new() };
    let text = std::fs::read_to_string(p).unwrap_or_default();
    let lines: Vec<_> = text.lines().rev().take(8).collect();
    lines.into_iter().rev().collect::<Vec<_>>().join("\n")
}

/// The latest heartbeat of each stage.
#[derive(Default)]
struct Health {
    last: BTreeMap<Stage, Heartbeat>,
}

impl Health {
    fn on(&mut self, hb: &Heartbeat) {
        if let Some(stage) = Stage::from_code(hb.stage) {
            self.last.insert(stage, *hb);
        }
    }

    fn all_at_least(&self, state: StageState) -> bool {
        Stage::GRAPH.iter().all(|s| {
            self.last.get(s).is_some_and(|h| StageState::from_code(h.state) as u32 >= state as u32 && h.state != StageState::Failed as u32)
        })
    }

    fn counters(&self) -> Vec<(Stage, ProcessCounters)> {
        Stage::GRAPH
            .iter()
            .map(|s| {
                let h = self.last.get(s).copied().unwrap_or_default();
                (*s, ProcessCounters { restarts: 0, frames_in: h.frames_in, frames_out: h.frames_out, deadline_misses: h.deadline_misses })
            })
            .collect()
    }
}

struct Progress(Option<indicatif::ProgressBar>);

impl Progress {
    fn new(show: bool, plan: &FlightPlan) -> Progress {
        use std::io::IsTerminal;
        if !show || !std::io::stderr().is_terminal() {
            return Progress(None);
        }
        let s = &plan.run.scenario;
        let bar = indicatif::ProgressBar::new(s.frame_count());
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames, {elapsed} elapsed, eta {eta}")
                .expect("progress template")
                .progress_chars("=> "),
        );
        bar.set_message(format!("flying {} ({} pace)", s.name, plan.run.pace.name()));
        Progress(Some(bar))
    }

    fn set(&self, n: u64) {
        if let Some(b) = &self.0 {
            b.set_position(n);
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}

/// Flies a plan through the process graph.
pub fn fly(plan: &FlightPlan, opts: &GraphOptions) -> Result<Report, FlightError> {
    let run = &plan.run;
    let root = runs_root();
    if root.as_os_str().len() > crate::plan::MAX_RUNS_ROOT_LEN {
        return Err(FlightError::Launch(format!(
            "runs folder {} is longer than {} bytes (iceoryx2's socket paths live under it): set HEXAD_RUNS_DIR to a shorter path",
            root.display(),
            crate::plan::MAX_RUNS_ROOT_LEN
        )));
    }
    for stale in clean_stale_runs() {
        tracing::info!(run = %stale, "removed the files of a crashed earlier run");
    }
    let files = RunFiles::create(&run.run_id, &run.run_dir).map_err(|e| FlightError::Launch(format!("{}: {e}", run.run_dir.display())))?;
    let run_json = run.write().map_err(|e| FlightError::Launch(format!("writing run.json: {e}")))?;
    if let Some(d) = &opts.log_dir {
        std::fs::create_dir_all(d).map_err(|e| FlightError::Launch(format!("{}: {e}", d.display())))?;
    }
    let result = {
        let bus = Bus::open(&run.run_id, &run.run_dir, Stage::Supervisor.name())?;
        let services = bus.create_graph_services()?;
        let outcome = supervise(plan, opts, &bus, &run_json);
        drop(services);
        outcome
    };
    drop(files);
    result
}

fn supervise(plan: &FlightPlan, opts: &GraphOptions, bus: &Bus, run_json: &Path) -> Result<Report, FlightError> {
    let run = &plan.run;
    let total = run.frames_total();
    let truth_in = bus.inbox::<TruthFrame>(&TRUTH)?;
    let nav_in = bus.inbox::<NavFrame>(&NAV)?;
    let hb_in = bus.inbox::<Heartbeat>(&HEARTBEAT)?;
    let ev_in = bus.inbox::<EventFrame>(&EVENTS)?;
    let coeff_in = bus.inbox::<CoeffUpdate>(&COEFF)?;
    let control = bus.outbox::<ControlFrame>(&CONTROL, 4)?;
    let waker = bus.waker(Stage::Supervisor)?;
    let mut recorder = FlightRecorder::new(run, plan.injection_s);
    let mut health = Health::default();
    let mut children = Children::spawn(run_json, opts)?;

    let died = |stage: Stage, status: ExitStatus, log: &Option<PathBuf>| FlightError::StageDied {
        stage,
        status: status.to_string(),
        log_tail: log_tail(log),
    };

    // Phase 1: every stage Ready — all ports of the graph exist. Phase 2: every stage has
    // attached its ports in a pass begun after that (and so have we) — then Go.
    let started = Instant::now();
    let mut all_ready_at: Option<u64> = None;
    loop {
        if let Some(t) = all_ready_at {
            if Stage::GRAPH.iter().all(|s| health.last.get(s).is_some_and(|h| h.t_mono_ns > t)) {
                break;
            }
        } else if health.all_at_least(StageState::Ready) {
            all_ready_at = Some(icd::frames::monotonic_ns());
            for p in [&truth_in as &dyn Connect, &nav_in, &hb_in, &ev_in, &coeff_in, &control] {
                p.connect()?;
            }
        }
        if signals::terminated() {
            return Err(FlightError::Interrupted(signals::signal()));
        }
        if let Some((stage, status, log)) = children.poll_exit() {
            return Err(died(stage, status, &log));
        }
        if started.elapsed() > opts.start_timeout {
            let missing: Vec<_> = Stage::GRAPH.iter().filter(|s| !health.last.contains_key(s)).map(|s| s.name()).collect();
            return Err(FlightError::Launch(format!("stages not ready after {:?}: {}", opts.start_timeout, missing.join(", "))));
        }
        waker.wait(Duration::from_millis(5))?;
        hb_in.drain(|h| health.on(h))?;
    }
    control.send(&[ControlFrame { kind: ControlKind::Go as u32, ..Default::default() }])?;
    tracing::debug!(run = %run.run_id, scenario = %run.scenario.name, "go");

    let progress = Progress::new(opts.progress, plan);
    let mut last_progress = (0u64, Instant::now());
    loop {
        if signals::terminated() {
            return Err(FlightError::Interrupted(signals::signal()));
        }
        waker.wait(Duration::from_millis(5))?;
        truth_in.drain(|t| recorder.on_truth(t))?;
        nav_in.drain(|n| recorder.on_nav(n))?;
        ev_in.drain(|e| recorder.on_event(e))?;
        coeff_in.drain(|u| recorder.on_coeff(u))?;
        hb_in.drain(|h| health.on(h))?;
        if let Some((stage, status, log)) = children.poll_exit() {
            return Err(died(stage, status, &log));
        }
        if let Some(h) = health.last.values().find(|h| h.state == StageState::Failed as u32) {
            let stage = Stage::from_code(h.stage).unwrap_or(Stage::Supervisor);
            return Err(FlightError::Transport(format!("stage {stage} reported a failure")));
        }
        let n = recorder.navigated();
        progress.set(n);
        if n != last_progress.0 {
            last_progress = (n, Instant::now());
        } else if last_progress.1.elapsed() > opts.stall_timeout {
            let where_: Vec<_> =
                health.last.iter().map(|(s, h)| format!("{s}: {} done, {} in, {} out", h.frames_done, h.frames_in, h.frames_out)).collect();
            return Err(FlightError::Stalled(format!(
                "{n} of {total} frames navigated, none for {:?} ({})",
                opts.stall_timeout,
                where_.join("; ")
            )));
        }
        if n >= total && recorder.truths() >= total && health.all_at_least(StageState::Done) {
            break;
        }
    }
    drop(progress);
    control.send(&[ControlFrame { kind: ControlKind::Shutdown as u32, ..Default::default() }])?;
    children.stop(Duration::from_secs(5));
    ev_in.drain(|e| recorder.on_event(e))?;
    coeff_in.drain(|u| recorder.on_coeff(u))?;
    for p in &children.procs {
        if let Some(status) = p.exit.filter(|s| !s.success()) {
            tracing::warn!(stage = %p.stage, %status, "stage exited with an error after the flight");
        }
    }
    Ok(recorder.report(&health.counters(), "process graph (iceoryx2)", plan.notes.clone()))
}
