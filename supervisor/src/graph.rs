//! The process graph: one OS process per stage, frames over iceoryx2 shared memory.
//!
//! Launch protocol: the supervisor creates every service of the run and holds it; spawns
//! the stages (each in its own process group, killed by the kernel if the supervisor dies);
//! waits until every stage says Ready (all its ports exist); lets connections settle; sends
//! Go. It then records truth, navigation, events and heartbeats until every frame is
//! navigated and every stage is Done, sends Shutdown, and reaps the children — SIGTERM,
//! then SIGKILL after a grace period, for any that linger. The run's folder and its
//! prefixed shared-memory files are removed on every way out, Ctrl-C included.

use crate::health::Health;
use crate::plan::{FlightPlan, runs_root};
use crate::record::FlightRecorder;
use crate::report::{Event, Report, RestartReport};
use crate::restart::{Decision, Degraded, RestartPolicy, RestartTracker};
use bus::ports::iox_prefix;
use bus::{Bus, BusError, Connect, Inbox, Outbox, SeqInbox, signals};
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
    /// No heartbeat for this long: the stage is hung (heartbeats come every 50 ms).
    pub hang_timeout: Duration,
    pub restart: RestartPolicy,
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
            hang_timeout: Duration::from_millis(500),
            restart: RestartPolicy::default(),
        }
    }
}

/// Why a flight could not be completed (exit status 1).
#[derive(Debug, Clone, PartialEq)]
pub enum FlightError {
    Launch(String),
    Transport(String),
    StageDied {
        stage: Stage,
        status: String,
        log_tail: String,
    },
    Stalled(String),
    Interrupted(i32),
    /// A stage failed more often than the restart policy allows and has no degraded mode
    /// left: the flight was stopped in order.
    Escalated {
        stage: Stage,
        cause: String,
        reason: String,
        log_tail: String,
    },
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
            FlightError::Escalated { stage, cause, reason, log_tail } => {
                write!(f, "stage {stage} {cause}, and {reason}: restart policy exceeded, flight stopped")?;
                if !log_tail.is_empty() {
                    write!(f, "; its last words:\n{log_tail}")?;
                }
                Ok(())
            }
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

/// Spawns one stage process: its own process group, killed by the kernel if the
/// supervisor dies, stderr to its log (`<stage>.log`, then `<stage>.<n>.log` after the
/// n-th restart).
fn spawn_one(stage: Stage, args: &[&Path], opts: &GraphOptions, restart: u32) -> Result<StageProcess, FlightError> {
    let parent = std::process::id() as i32;
    let exe = opts.bin_dir.join(stage.executable());
    let mut cmd = Command::new(&exe);
    cmd.args(args).stdin(Stdio::null()).stdout(Stdio::null()).process_group(0);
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
    tracing::debug!(%stage, pid = child.id(), restart, "spawned");
    Ok(StageProcess { stage, child, log, exit: None })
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
    /// Exits seen but not yet handled.
    pending: Vec<(Stage, ExitStatus, Option<PathBuf>)>,
}

impl Children {
    fn spawn(run_json: &Path, opts: &GraphOptions) -> Result<Children, FlightError> {
        let mut children = Children { procs: Vec::new(), grace: opts.stop_grace, pending: Vec::new() };
        for stage in Stage::GRAPH {
            let p = spawn_one(stage, &[run_json], opts, 0)?;
            children.procs.push(p);
        }
        Ok(children)
    }

    /// Starts a stage again in place of its dead process.
    fn respawn(&mut self, stage: Stage, args: &[&Path], opts: &GraphOptions, restart: u32) -> Result<u32, FlightError> {
        let p = spawn_one(stage, args, opts, restart)?;
        let pid = p.child.id();
        match self.procs.iter_mut().find(|p| p.stage == stage) {
            Some(slot) => *slot = p,
            None => self.procs.push(p),
        }
        Ok(pid)
    }

    fn pid(&self, stage: Stage) -> Option<i32> {
        self.procs.iter().find(|p| p.stage == stage && p.exit.is_none()).map(|p| p.child.id() as i32)
    }

    /// Sends a signal to a live stage.
    fn signal(&self, stage: Stage, sig: i32) {
        if let Some(pid) = self.pid(stage) {
            // SAFETY: signalling our own child by pid.
            unsafe { libc::kill(pid, sig) };
        }
    }

    /// Hands an exit back, to be handled later.
    fn unpoll(&mut self, exit: (Stage, ExitStatus, Option<PathBuf>)) {
        self.pending.push(exit);
    }

    /// A child that has exited since the last call.
    fn poll_exit(&mut self) -> Option<(Stage, ExitStatus, Option<PathBuf>)> {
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

/// What went wrong with a stage, as the supervisor saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Failure {
    /// Its process exited (or was killed) on its own.
    Exited,
    /// It was silent past the hang timeout and was killed for it.
    Hung { silent: Duration },
}

/// How long a `slow` process fault lasts (wall time).
pub const SLOW_FOR: Duration = Duration::from_secs(1);

/// Slows a process to a fifth of its speed for `how_long`: stopped 4 ms of every 5 (the
/// stop is shorter than the hang timeout, so it is slow, not hung). A thread of its own, so
/// the supervisor's loop goes on; it always leaves the process running.
fn slow_down(pid: i32, how_long: Duration) {
    std::thread::spawn(move || {
        let end = Instant::now() + how_long;
        while Instant::now() < end {
            // SAFETY: signalling our own child by pid.
            unsafe { libc::kill(pid, libc::SIGSTOP) };
            std::thread::sleep(Duration::from_millis(4));
            // SAFETY: as above.
            unsafe { libc::kill(pid, libc::SIGCONT) };
            std::thread::sleep(Duration::from_millis(1));
        }
    });
}

/// A flight through the graph, from spawn to report.
struct Flight<'a> {
    plan: &'a FlightPlan,
    opts: &'a GraphOptions,
    bus: &'a Bus,
    run_json: &'a Path,
    truth_in: SeqInbox<TruthFrame>,
    nav_in: SeqInbox<NavFrame>,
    hb_in: Inbox<Heartbeat>,
    ev_in: Inbox<EventFrame>,
    coeff_in: Inbox<CoeffUpdate>,
    control: Outbox<ControlFrame>,
    waker: bus::Waker,
    recorder: FlightRecorder,
    health: Health,
    children: Children,
    tracker: RestartTracker,
    /// The stages in the graph (the calibrator leaves it in degraded mode).
    live: Vec<Stage>,
    /// The calibrator's latest watermark (a restarted compensator needs it).
    watermark: u64,
    /// Stages killed for silence, with how long they had been silent.
    hung: BTreeMap<Stage, Duration>,
    /// Generation of the last Attach command.
    attach_generation: u32,
    /// When the supervisor injected a process fault into each stage (for the evidence).
    injected: BTreeMap<Stage, Instant>,
    /// Process faults of the scenario not yet injected, earliest first.
    process_faults: Vec<icd::scenario::ProcessFault>,
    started: Instant,
}

fn supervise(plan: &FlightPlan, opts: &GraphOptions, bus: &Bus, run_json: &Path) -> Result<Report, FlightError> {
    let run = &plan.run;
    let mut process_faults = run.scenario.process_faults.clone();
    process_faults.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
    let mut f = Flight {
        plan,
        opts,
        bus,
        run_json,
        truth_in: SeqInbox::new(bus.inbox::<TruthFrame>(&TRUTH)?, 0),
        nav_in: SeqInbox::new(bus.inbox::<NavFrame>(&NAV)?, 0),
        hb_in: bus.inbox::<Heartbeat>(&HEARTBEAT)?,
        ev_in: bus.inbox::<EventFrame>(&EVENTS)?,
        coeff_in: bus.inbox::<CoeffUpdate>(&COEFF)?,
        control: bus.outbox::<ControlFrame>(&CONTROL, 4)?,
        waker: bus.waker(Stage::Supervisor)?,
        recorder: FlightRecorder::new(run, plan.injection_s),
        health: Health::default(),
        children: Children::spawn(run_json, opts)?,
        tracker: RestartTracker::new(opts.restart),
        live: Stage::GRAPH.to_vec(),
        watermark: 0,
        hung: BTreeMap::new(),
        attach_generation: 0,
        injected: BTreeMap::new(),
        process_faults,
        started: Instant::now(),
    };
    f.wait_attached(&Stage::GRAPH, true)?;
    f.control.send(&[ControlFrame::command(ControlKind::Go, None, 0)])?;
    f.send_operator_commands()?;
    tracing::debug!(run = %run.run_id, scenario = %run.scenario.name, "go");
    f.fly()?;
    f.finish()
}

impl Flight<'_> {
    /// The scenario's operator commands, to the weigher over the control service, each
    /// naming the frame it takes effect at (sent at once: in fast pace the weigher may be
    /// far ahead of the wall clock; it holds them until their frame).
    fn send_operator_commands(&self) -> Result<(), FlightError> {
        let frames: Vec<ControlFrame> = icd::frames::OperatorCommand::from_scenario(&self.plan.run.scenario)
            .into_iter()
            .map(|(seq, cmd)| ControlFrame {
                arg: cmd.code(),
                ..ControlFrame::command(ControlKind::Operator, Some(Stage::FdiWeigher), seq)
            })
            .collect();
        for chunk in frames.chunks(8) {
            self.control.send(chunk)?;
        }
        Ok(())
    }

    /// Takes in everything that arrived.
    fn drain(&mut self) -> Result<(), FlightError> {
        let now = Instant::now();
        let (rec, health, watermark) = (&mut self.recorder, &mut self.health, &mut self.watermark);
        self.truth_in.drain(|t| rec.on_truth(t))?;
        self.nav_in.drain(|n| rec.on_nav(n))?;
        self.ev_in.drain(|e| rec.on_event(e))?;
        self.coeff_in.drain(|u| {
            *watermark = (*watermark).max(u.watermark_seq);
            rec.on_coeff(u)
        })?;
        self.hb_in.drain(|h| health.on(h, now))?;
        Ok(())
    }

    /// The two-phase barrier for `stages` (all of the graph at the start, one restarted
    /// stage later): every one Ready — its ports exist — then every one has attached its
    /// ports in a pass begun after that. At the start we attach our own ports too.
    fn wait_attached(&mut self, stages: &[Stage], at_start: bool) -> Result<(), FlightError> {
        let began = Instant::now();
        let mut all_ready_at: Option<u64> = None;
        loop {
            if let Some(t) = all_ready_at {
                if stages.iter().all(|s| self.health.heartbeat(*s).is_some_and(|h| h.t_mono_ns > t)) {
                    return Ok(());
                }
            } else if self.health.all_at_least(stages, StageState::Ready) {
                all_ready_at = Some(icd::frames::monotonic_ns());
                if at_start {
                    for p in [&self.truth_in as &dyn Connect, &self.nav_in, &self.hb_in, &self.ev_in, &self.coeff_in, &self.control] {
                        p.connect()?;
                    }
                }
            }
            if signals::terminated() {
                return Err(FlightError::Interrupted(signals::signal()));
            }
            if let Some((stage, status, log)) = self.children.poll_exit() {
                if at_start || stages.contains(&stage) {
                    return Err(died(stage, status, &log));
                }
                // Another stage died meanwhile: handled once this one is up.
                self.children.unpoll((stage, status, log));
            }
            if began.elapsed() > self.opts.start_timeout {
                let missing: Vec<_> = stages.iter().filter(|s| self.health.heartbeat(**s).is_none()).map(|s| s.name()).collect();
                return Err(FlightError::Launch(format!("stages not ready after {:?}: {}", self.opts.start_timeout, missing.join(", "))));
            }
            self.waker.wait(Duration::from_millis(5))?;
            self.drain()?;
        }
    }

    /// Flight time of a frame (end of its interval), for events.
    fn t_ns(&self, seq: u64) -> u64 {
        seq * self.plan.run.scenario.dt_ns()
    }

    fn fly(&mut self) -> Result<(), FlightError> {
        let total = self.plan.run.frames_total();
        let progress = Progress::new(self.opts.progress, self.plan);
        let mut last_progress = (0u64, Instant::now());
        loop {
            if signals::terminated() {
                return Err(FlightError::Interrupted(signals::signal()));
            }
            self.waker.wait(Duration::from_millis(5))?;
            self.drain()?;
            self.inject_process_faults();
            self.watch_for_hangs();
            if let Some((stage, status, log)) = self.children.poll_exit() {
                let failure = self.hung.remove(&stage).map_or(Failure::Exited, |silent| Failure::Hung { silent });
                self.recover(stage, failure, status, &log)?;
                last_progress.1 = Instant::now();
            }
            if let Some(stage) = self.health.failed(&self.live) {
                return Err(FlightError::Transport(format!("stage {stage} reported a failure")));
            }
            self.note_slowness();
            let n = self.recorder.navigated();
            progress.set(n);
            if n != last_progress.0 {
                last_progress = (n, Instant::now());
            } else if last_progress.1.elapsed() > self.opts.stall_timeout {
                let where_: Vec<_> = Stage::GRAPH
                    .iter()
                    .filter_map(|s| {
                        self.health.heartbeat(*s).map(|h| format!("{s}: {} done, {} in, {} out", h.frames_done, h.frames_in, h.frames_out))
                    })
                    .collect();
                return Err(FlightError::Stalled(format!(
                    "{n} of {total} frames navigated, none for {:?} ({})",
                    self.opts.stall_timeout,
                    where_.join("; ")
                )));
            }
            if n >= total && self.recorder.truths() >= total && self.health.all_at_least(&self.live, StageState::Done) {
                return Ok(());
            }
        }
    }

    /// The scenario's process faults whose time has come (flight time of the frames
    /// navigated so far): kill → SIGKILL, hang → SIGSTOP, slow → not yet injected (noted).
    fn inject_process_faults(&mut self) {
        let now_s = self.recorder.navigated() as f64 / self.plan.run.scenario.rate_hz as f64;
        while self.process_faults.first().is_some_and(|p| p.at_s <= now_s) {
            let pf = self.process_faults.remove(0);
            let Some(stage) = Stage::GRAPH.into_iter().find(|s| s.name() == pf.process) else { continue };
            let sig = match pf.action {
                icd::scenario::ProcessAction::Kill => libc::SIGKILL,
                icd::scenario::ProcessAction::Hang => libc::SIGSTOP,
                icd::scenario::ProcessAction::Slow => {
                    if let Some(pid) = self.children.pid(stage) {
                        tracing::info!(%stage, at_s = pf.at_s, "injecting a process fault: slowed to a fifth for {SLOW_FOR:?}");
                        slow_down(pid, SLOW_FOR);
                    }
                    continue;
                }
            };
            tracing::info!(%stage, action = ?pf.action, at_s = pf.at_s, "injecting a process fault");
            self.injected.insert(stage, Instant::now());
            self.children.signal(stage, sig);
        }
    }

    /// New deadline misses in a stage's heartbeat: the graph runs late (in realtime pace a
    /// slow stage anywhere shows as the emulator's lateness, through back-pressure). The
    /// emulator raises its own deadline_miss events; after an injected process fault the
    /// supervisor adds one per burst with how long after the fault it was noticed.
    fn note_slowness(&mut self) {
        for (stage, misses, seq) in self.health.new_deadline_misses() {
            tracing::warn!(%stage, misses, "deadline misses: the graph runs late");
            let Some((s, d)) = self.injected.iter().map(|(s, t)| (*s, t.elapsed())).min_by_key(|(_, d)| *d) else { continue };
            let noticed = format!("; {:.0} ms after the fault injected into {s}", d.as_secs_f64() * 1e3);
            self.recorder.on_supervision(Event {
                t_s: self.t_ns(seq) as f64 * 1e-9,
                kind: "deadline_miss".into(),
                sensor: None,
                process: Some(stage.name().into()),
                detail: format!("{misses} frame(s) late by more than a sample period, seen in its heartbeat{noticed}"),
                seq,
            });
        }
    }

    /// A stage silent past the hang timeout is killed (SIGKILL works on a stopped process
    /// too); its exit is then handled as a failure, with the silence as the cause.
    fn watch_for_hangs(&mut self) {
        for (stage, silent) in self.health.silent(&self.live, Instant::now(), self.opts.hang_timeout) {
            if self.hung.contains_key(&stage) {
                continue;
            }
            tracing::warn!(%stage, ?silent, "no heartbeat: hung; killing it");
            self.hung.insert(stage, silent);
            self.children.signal(stage, libc::SIGKILL);
        }
    }

    /// A stage failed: restart it (or degrade, or stop) by the restart policy.
    fn recover(&mut self, stage: Stage, failure: Failure, status: ExitStatus, log: &Option<PathBuf>) -> Result<(), FlightError> {
        let noticed = Instant::now();
        let t_s = self.started.elapsed().as_secs_f64();
        let last_heard = self.health.heartbeat(stage).map(|h| h.t_mono_ns);
        let silent_ms = last_heard.map_or(0.0, |t| icd::frames::monotonic_ns().saturating_sub(t) as f64 / 1e6);
        let cause = match failure {
            Failure::Exited => format!("exited ({status})"),
            Failure::Hung { silent } => format!("hung: no heartbeat for {} ms, killed", silent.as_millis()),
        };
        tracing::warn!(%stage, %cause, "stage failed");
        let detection_ms = self.injected.remove(&stage).map(|t| noticed.saturating_duration_since(t).as_secs_f64() * 1e3);
        let decision = self.tracker.on_failure(stage, t_s);
        let (mode, backoff_s) = match &decision {
            Decision::Stop { reason } => {
                return Err(FlightError::Escalated { stage, cause, reason: reason.clone(), log_tail: log_tail(log) });
            }
            Decision::Restart { after_s, .. } => (None, *after_s),
            Decision::Degrade(m) => (Some(*m), 0.0),
        };
        self.drain()?;
        let removed = self.bus.remove_dead_nodes()?;
        tracing::debug!(?removed, "dead nodes removed");
        let producers: Vec<Stage> = icd::services::producers_for(stage).into_iter().filter(|p| self.live.contains(p)).collect();
        // The frame producers hold until the replay (nothing must be sent into a connection
        // the new stage has not attached to). Not the calibrator: its coefficient stream is
        // deep (256 slices) and small, and held it would stop draining the weigher, which
        // then could not attach either.
        let held: Vec<Stage> = producers.iter().copied().filter(|p| *p != Stage::Calibrator).collect();
        for &p in &producers {
            if held.contains(&p) {
                self.control.send(&[ControlFrame::command(ControlKind::Hold, Some(p), 0)])?;
            }
            // One waiting on the dead stage's full buffer gives up on it.
            self.children.signal(p, libc::SIGUSR1);
        }
        let last_done = self.health.heartbeat(stage).map_or(0, |h| h.frames_done);
        if mode == Some(Degraded::CalibrationOff) {
            self.live.retain(|s| *s != Stage::Calibrator);
            self.control.send(&[ControlFrame::command(ControlKind::CalibrationOff, Some(Stage::Compensator), 0)])?;
            for &p in &held {
                // Released with nothing to replay: there is no successor to feed.
                self.control.send(&[ControlFrame::command(ControlKind::Replay, Some(p), u64::MAX)])?;
            }
            self.recorder.on_supervision(Event {
                t_s: self.t_ns(self.recorder.navigated()) as f64 * 1e-9,
                kind: "restart".into(),
                sensor: None,
                process: Some(stage.name().into()),
                detail: format!(
                    "{cause}; restart intensity exceeded: degraded mode, calibration off (the compensator keeps its coefficients)"
                ),
                seq: self.recorder.navigated(),
            });
            self.recorder.on_restart(RestartReport {
                process: stage.name().into(),
                cause,
                detection_ms,
                restart_ms: 0.0,
                resumed_seq: self.recorder.navigated(),
                mode: "degraded: calibration off".into(),
            });
            return Ok(());
        }
        let from_seq = match stage {
            // The navigator restores the state of its last output the supervisor has.
            Stage::Navigator => self.recorder.last_nav().map_or(0, |n| n.seq + 1),
            // Else its last heartbeat's count: it lags the stage by at most a heartbeat
            // period; the frames in between are done again and their repeats dropped.
            _ => last_done,
        };
        let resume = icd::run::Resume {
            from_seq,
            nav: if stage == Stage::Navigator { self.recorder.last_nav() } else { None },
            coeff_updates: self.recorder.decided_updates().to_vec(),
            watermark_seq: self.watermark,
            calibration_off: !self.live.contains(&Stage::Calibrator),
            plain_lse: self.tracker.degraded(Stage::FdiWeigher) == Some(Degraded::PlainLse),
        };
        let restart_no = self.tracker.restarts(stage).max(1);
        let resume_path = self.plan.run.run_dir.join(icd::run::Resume::file_name(stage, restart_no));
        resume.write(&resume_path).map_err(|e| FlightError::Launch(format!("{}: {e}", resume_path.display())))?;
        let backoff_until = noticed + Duration::from_secs_f64(backoff_s);
        while Instant::now() < backoff_until {
            self.waker.wait(Duration::from_millis(2))?;
            self.drain()?;
        }
        let pid = self.children.respawn(stage, &[self.run_json, &resume_path], self.opts, restart_no)?;
        self.health.expect(stage, pid);
        self.reattach(stage)?;
        let mut replayed = Vec::new();
        for &p in &producers {
            // The replay also ends the hold. The calibrator keeps no ring (its updates came
            // in the resume file): it answers with its latest watermark, which may have gone
            // out before the new compensator was there to take it.
            let seq = self.replay_point(p, from_seq);
            self.control.send(&[ControlFrame::command(ControlKind::Replay, Some(p), seq)])?;
            replayed.push(if p == Stage::Calibrator { "calibrator its watermark".to_string() } else { format!("{p} from frame {seq}") });
        }
        self.control.send(&[ControlFrame::command(ControlKind::Go, Some(stage), 0)])?;
        if stage == Stage::FdiWeigher {
            // All of them again: those already due take effect at its first frame.
            self.send_operator_commands()?;
        }
        let took = noticed.elapsed();
        let detail = format!(
            "{cause}; last heartbeat {silent_ms:.0} ms before it was noticed; restarted in {:.0} ms (back-off {:.0} ms){}, resumed at frame {from_seq}; replayed: {}",
            took.as_secs_f64() * 1e3,
            backoff_s * 1e3,
            if mode == Some(Degraded::PlainLse) { " in degraded mode (plain LSE)" } else { "" },
            if replayed.is_empty() { "nothing".to_string() } else { replayed.join(", ") }
        );
        tracing::info!(%stage, "{detail}");
        self.recorder.on_restart(RestartReport {
            process: stage.name().into(),
            cause: cause.clone(),
            detection_ms,
            restart_ms: took.as_secs_f64() * 1e3,
            resumed_seq: from_seq,
            mode: if mode == Some(Degraded::PlainLse) { "degraded: plain LSE".into() } else { "normal".into() },
        });
        self.recorder.on_supervision(Event {
            t_s: self.t_ns(from_seq) as f64 * 1e-9,
            kind: "restart".into(),
            sensor: None,
            process: Some(stage.name().into()),
            detail,
            seq: from_seq,
        });
        Ok(())
    }

    /// Connects a restarted stage with its peers before any frame flows between them:
    /// once it is Ready (its ports exist), its producers and consumers attach to the new
    /// connections (Attach, confirmed by the generation in their heartbeats), then the stage
    /// makes an attach pass of its own begun after that. (A frame sent into a connection its
    /// receiver has not attached to is lost once the buffer is full.)
    fn reattach(&mut self, stage: Stage) -> Result<(), FlightError> {
        let began = Instant::now();
        let peers: Vec<Stage> = icd::services::producers_for(stage)
            .into_iter()
            .chain(icd::services::consumers_of(stage))
            .filter(|s| *s != stage && *s != Stage::Supervisor && self.live.contains(s))
            .collect();
        self.attach_generation += 1;
        let generation = self.attach_generation;
        let mut phase = 0;
        let mut since = 0u64;
        loop {
            match phase {
                0 if self.health.all_at_least(&[stage], StageState::Ready) => {
                    self.control.send(&[ControlFrame::command(ControlKind::Attach, None, generation as u64)])?;
                    for p in [&self.truth_in as &dyn Connect, &self.nav_in, &self.coeff_in, &self.ev_in, &self.hb_in] {
                        p.connect()?;
                    }
                    phase = 1;
                }
                1 if peers.iter().all(|p| self.health.heartbeat(*p).is_some_and(|h| h.attached >= generation)) => {
                    since = icd::frames::monotonic_ns();
                    phase = 2;
                }
                2 if self.health.heartbeat(stage).is_some_and(|h| h.t_mono_ns > since) => return Ok(()),
                _ => {}
            }
            if signals::terminated() {
                return Err(FlightError::Interrupted(signals::signal()));
            }
            if let Some((s, status, log)) = self.children.poll_exit() {
                if s == stage {
                    return Err(died(s, status, &log));
                }
                self.children.unpoll((s, status, log));
            }
            if began.elapsed() > self.opts.start_timeout {
                let states: Vec<String> = peers
                    .iter()
                    .chain([&stage])
                    .map(|p| match self.health.heartbeat(*p) {
                        Some(h) => format!("{p}: {:?}, attached {}", StageState::from_code(h.state), h.attached),
                        None => format!("{p}: not heard"),
                    })
                    .collect();
                return Err(FlightError::Launch(format!(
                    "restarted {stage} not attached to its peers after {:?} (phase {phase}, generation {generation}; {})",
                    self.opts.start_timeout,
                    states.join("; ")
                )));
            }
            self.waker.wait(Duration::from_millis(2))?;
            self.drain()?;
        }
    }

    /// Where producer `p` must replay from: the restarted stage's resume point, or earlier
    /// if another consumer of `p` may have had frames given up on while `p` waited.
    fn replay_point(&self, p: Stage, from_seq: u64) -> u64 {
        let mut seq = from_seq;
        for c in icd::services::consumers_of(p) {
            let done = match c {
                Stage::Supervisor if p == Stage::SensorEmulator => self.truth_in.next(),
                Stage::Supervisor => self.nav_in.next(),
                c => self.health.heartbeat(c).map_or(from_seq, |h| h.frames_done),
            };
            seq = seq.min(done);
        }
        seq
    }

    fn finish(mut self) -> Result<Report, FlightError> {
        self.control.send(&[ControlFrame::command(ControlKind::Shutdown, None, 0)])?;
        self.children.stop(Duration::from_secs(5));
        self.ev_in.drain(|e| self.recorder.on_event(e))?;
        self.coeff_in.drain(|u| self.recorder.on_coeff(u))?;
        for p in &self.children.procs {
            if let Some(status) = p.exit.filter(|s| !s.success()) {
                tracing::warn!(stage = %p.stage, %status, "stage exited with an error after the flight");
            }
        }
        let tracker = &self.tracker;
        let counters = self.health.counters(|s| tracker.restarts(s));
        Ok(self.recorder.report(&counters, "process graph (iceoryx2)", self.plan.notes.clone()))
    }
}

fn died(stage: Stage, status: ExitStatus, log: &Option<PathBuf>) -> FlightError {
    FlightError::StageDied { stage, status: status.to_string(), log_tail: log_tail(log) }
}
