//! The process graph: one OS process per stage, frames over iceoryx2 shared memory.
//!
//! Launch protocol: the supervisor creates every service of the run and holds it; spawns
//! the stages (each in its own process group, killed by the kernel if the supervisor dies);
//! waits until every stage says Ready (all its ports exist); lets connections settle; sends
//! Go. It then records truth, navigation, events and heartbeats until every frame is
//! navigated and every stage is Done, sends Shutdown, and reaps the children — SIGTERM,
//! then SIGKILL after a grace period, for any that linger. The run's folder and its
//! prefixed shared-memory files are removed on every way out, Ctrl-C included.
//!
//! Keeping the graph alive while it flies — injected process faults, hangs, slowness,
//! restarts without losing a frame — is the child module `recovery`.

use crate::health::Health;
use crate::plan::{FlightPlan, runs_root};
use crate::record::FlightRecorder;
use crate::report::{Event, Report, RestartReport, SlowReport};
use crate::restart::{Decision, Degraded, RestartPolicy, RestartTracker};
use bus::ports::GraphServices;
use bus::{Bus, BusError, Connect, Inbox, Outbox, SeqInbox, signals};
use icd::frames::{CoeffUpdate, ControlFrame, ControlKind, EventFrame, Heartbeat, NavFrame, StageState, TruthFrame};
use icd::run::Pace;
use icd::services::{COEFF, CONTROL, EVENTS, HEARTBEAT, NAV, TRUTH};
use icd::stage::Stage;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

mod adoption;
mod assembly;
mod children;
mod flight_log;
mod foreign_ports;
mod progress;
mod recovery;
mod run_files;
mod telemetry;

pub use children::OFF_PATH_NICE;
use children::{Children, log_tail};
use flight_log::{finish_tap, start_tap};
use progress::Progress;
pub(crate) use run_files::RunFiles;
pub use run_files::{clean_stale_runs, default_bin_dir, leftover_shm_files, remove_run_files};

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
    /// The core each stage process is pinned to (none: the scheduler decides); the
    /// benchmark's placements.
    pub cpu_of: Vec<(Stage, usize)>,
    /// `--state`: where the flight in progress is kept for a supervisor started again
    /// (DESIGN §12); the plan's `supervisor_grace_s` must be set with it.
    pub state: Option<crate::snapshot::StateDir>,
    /// `--record`: where the flight log goes (DESIGN §11; `crate::log_tap`).
    pub record: Option<PathBuf>,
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
            cpu_of: Vec::new(),
            state: None,
            record: None,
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
    /// The flight flew, but its log (`--record`) could not be written whole.
    Recording(String),
    /// A live sensor source sent nothing for its `timeout_s`: the flight ends there.
    SourceSilent(String),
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
            FlightError::Recording(m) => write!(f, "the flight log could not be written: {m}"),
            FlightError::SourceSilent(m) => write!(f, "{m}: the flight ends there"),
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

/// How often the flight loop looks for exited children.
const EXIT_POLL: Duration = Duration::from_millis(2);

/// Flies a plan through the process graph.
pub fn fly(plan: &FlightPlan, opts: &GraphOptions) -> Result<Report, FlightError> {
    match fly_to_end(plan, opts) {
        (report, None) => Ok(report),
        (_, Some(e)) => Err(e),
    }
}

/// The transport named in the reports of the graph.
pub const TRANSPORT: &str = "process graph (iceoryx2)";

/// Flies a plan through the process graph and reports, whatever happens: a flight that
/// ends early (not launched, stalled, stopped by the restart policy, interrupted) still
/// gives its report, with what flew until then, `completed: false` and the reason; the
/// error says why as well.
pub fn fly_to_end(plan: &FlightPlan, opts: &GraphOptions) -> (Report, Option<FlightError>) {
    let run = &plan.run;
    let not_launched = |e: FlightError| {
        let report = FlightRecorder::new(run, plan.injection_s).report(&[], TRANSPORT, plan.notes.clone()).ended_early(e.to_string());
        (report, Some(e))
    };
    let root = runs_root();
    if root.as_os_str().len() > crate::plan::MAX_RUNS_ROOT_LEN {
        return not_launched(FlightError::Launch(format!(
            "runs folder {} is longer than {} bytes (iceoryx2's socket paths live under it): set HEXAD_RUNS_DIR to a shorter path",
            root.display(),
            crate::plan::MAX_RUNS_ROOT_LEN
        )));
    }
    if let Some(state) = &opts.state {
        match adoption::look(state, plan) {
            Ok(adoption::Found::Flight(file, snapshot, procs)) => return adoption::take_over(plan, opts, file, *snapshot, procs),
            Ok(adoption::Found::Nothing) => {}
            Err(e) => return not_launched(e),
        }
    }
    for stale in clean_stale_runs() {
        tracing::info!(run = %stale, "removed the files of a crashed earlier run");
    }
    let files = match RunFiles::create(&run.run_id, &run.run_dir) {
        Ok(f) => f,
        Err(e) => return not_launched(FlightError::Launch(format!("{}: {e}", run.run_dir.display()))),
    };
    let run_json = match run.write() {
        Ok(p) => p,
        Err(e) => return not_launched(FlightError::Launch(format!("writing run.json: {e}"))),
    };
    if let Some(d) = &opts.log_dir {
        if let Err(e) = std::fs::create_dir_all(d) {
            return not_launched(FlightError::Launch(format!("{}: {e}", d.display())));
        }
    }
    let result = match Bus::open(&run.run_id, &run.run_dir, Stage::Supervisor.name()).and_then(|bus| {
        let services = bus.create_graph_services()?;
        Ok((bus, services))
    }) {
        Ok((bus, services)) => {
            // The log's subscribers exist before any stage: no first frame is missed.
            let tap = match start_tap(run, opts.record.as_deref()) {
                Ok(t) => t,
                Err(e) => {
                    drop(services);
                    drop(files);
                    return not_launched(e);
                }
            };
            let (report, mut error) = supervise(plan, opts, &bus, &services, &run_json);
            finish_tap(tap, &report, &mut error);
            drop(services);
            (report, error)
        }
        Err(e) => not_launched(e.into()),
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
    Hung(crate::health::Silence),
}

/// A flight through the graph, from spawn to report.
struct Flight<'a> {
    plan: &'a FlightPlan,
    opts: &'a GraphOptions,
    bus: &'a Bus,
    /// Every service of the run, whose ports are looked over for foreign ones.
    services: &'a GraphServices,
    /// Foreign ports already named in an event.
    foreign_seen: BTreeSet<u128>,
    last_foreign_scan: Instant,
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
    /// Stages killed for silence, with how long they had been silent and what CPU they used.
    hung: BTreeMap<Stage, crate::health::Silence>,
    /// Each stage silent past half the hang timeout: when, and its CPU time then (s) — what
    /// tells a spinning stage from the stopped or starved ones.
    silence_cpu: BTreeMap<Stage, (Instant, f64)>,
    /// When a spinning stage was last killed: the silence of the stages it starved counts
    /// from then.
    spinner_killed_at: Option<Instant>,
    /// Generation of the last Attach command.
    attach_generation: u32,
    /// When the supervisor injected a process fault into each stage (for the evidence).
    injected: BTreeMap<Stage, Instant>,
    /// Process faults of the scenario not yet injected, earliest first.
    process_faults: Vec<icd::scenario::ProcessFault>,
    /// Stages in a slow episode (realtime pace), reported once each.
    slow: BTreeSet<Stage>,
    /// After a restart or a take-over: no slow-stage verdict until the emitter is on time
    /// again over a whole window (`Health::emitter_on_time`), nor past this instant.
    catch_up_until: Option<Instant>,
    /// At Go: the time, each child's CPU seconds (by pid) and the supervisor thread's.
    cpu_at_go: (Instant, BTreeMap<u32, f64>, f64),
    started: Instant,
    /// The service manager, when there is one (sd_notify).
    service: crate::service::ServiceManager,
    /// The stages' page faults and allocations over the steady state (the report's `target`).
    steady: crate::target::SteadyState,
    /// When the state folder's snapshot was last written (`--state`), and at how many
    /// navigation outputs.
    last_snapshot: Instant,
    last_snapshot_frames: u64,
    /// The status telemetry for observers (`supervisor top`).
    telemetry: telemetry::Telemetry,
}

fn supervise(
    plan: &FlightPlan,
    opts: &GraphOptions,
    bus: &Bus,
    services: &GraphServices,
    run_json: &Path,
) -> (Report, Option<FlightError>) {
    let mut f = match Flight::launch(plan, opts, bus, services, run_json) {
        Ok(f) => f,
        Err(e) => {
            let report = FlightRecorder::new(&plan.run, plan.injection_s).report(&[], TRANSPORT, plan.notes.clone());
            return (report.ended_early(e.to_string()), Some(e));
        }
    };
    let flown = f.start().and_then(|()| f.fly());
    f.finish(flown.err())
}

impl<'a> Flight<'a> {
    /// Creates the supervisor's ports and spawns the stages.
    fn launch(
        plan: &'a FlightPlan,
        opts: &'a GraphOptions,
        bus: &'a Bus,
        services: &'a GraphServices,
        run_json: &'a Path,
    ) -> Result<Flight<'a>, FlightError> {
        let run = &plan.run;
        let mut process_faults = run.scenario.process_faults.clone();
        process_faults.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let fresh = crate::snapshot::Snapshot {
            recorder: FlightRecorder::new(run, plan.injection_s),
            tracker: RestartTracker::new(opts.restart),
            live: Stage::GRAPH.to_vec(),
            watermark: 0,
            attach_generation: 0,
            process_faults,
            started: Instant::now(),
        };
        let spawn = || Ok((Children::spawn(run_json, opts, run.pace, opts.state.is_some())?, Health::default()));
        Flight::assemble(plan, opts, bus, services, run_json, fresh, assembly::Joining::Launch, spawn).map_err(|(e, _)| e)
    }

    /// Waits until every stage has attached, then starts the flight.
    fn start(&mut self) -> Result<(), FlightError> {
        self.wait_attached(&Stage::GRAPH, true)?;
        self.control.send(&[ControlFrame::command(ControlKind::Go, None, 0)])?;
        self.cpu_at_go = (Instant::now(), self.children.cpu_s(), bench::cpu::thread_cpu_s());
        self.send_operator_commands()?;
        tracing::debug!(run = %self.plan.run.run_id, scenario = %self.plan.run.scenario.name, "go");
        let status = self.status_line("flying");
        self.service.ready(Instant::now(), &status);
        self.write_flight_file();
        self.save_state(true);
        Ok(())
    }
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

    /// A live source that fell silent ends the flight (DESIGN §11): not a failure a restart
    /// mends. Its stage says so in its last event before it fails, and the failure may be
    /// seen first — by its heartbeat or by its exit, whichever this loop reads first — so
    /// the events are drained once more before asking.
    fn end_if_source_silent(&mut self, stage: Stage) -> Result<(), FlightError> {
        if stage != Stage::SensorEmulator {
            return Ok(());
        }
        self.drain()?;
        match self.recorder.source_silence() {
            Some(silence) => Err(FlightError::SourceSilent(silence)),
            None => Ok(()),
        }
    }

    /// Takes in everything that arrived.
    fn drain(&mut self) -> Result<(), FlightError> {
        let now = Instant::now();
        let (rec, health, watermark, steady) = (&mut self.recorder, &mut self.health, &mut self.watermark, &mut self.steady);
        let total = self.plan.run.frames_total();
        self.truth_in.drain(|t| rec.on_truth(t))?;
        self.nav_in.drain(|n| rec.on_nav(n))?;
        self.ev_in.drain(|e| rec.on_numbered_event(e))?;
        self.coeff_in.drain(|u| {
            *watermark = (*watermark).max(u.watermark_seq);
            rec.on_coeff(u)
        })?;
        self.hb_in.drain(|h| {
            health.on(h, now);
            steady.on_heartbeat(h, total);
        })?;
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

    /// The service manager's `STATUS=` text.
    fn status_line(&self, phase: &str) -> String {
        let isolated = self.recorder.last_nav().map_or(0, |n| n.isolated);
        crate::service::status_line(phase, self.recorder.navigated(), self.plan.run.frames_total(), isolated)
    }

    /// Flight time of a frame (end of its interval), for events.
    fn t_ns(&self, seq: u64) -> u64 {
        seq * self.plan.run.scenario.dt_ns()
    }

    fn fly(&mut self) -> Result<(), FlightError> {
        let total = self.plan.run.frames_total();
        let progress = Progress::new(self.opts.progress, self.plan);
        let mut last_progress = (0u64, Instant::now());
        let mut last_exit_poll = Instant::now();
        loop {
            if signals::terminated() {
                return Err(FlightError::Interrupted(signals::signal()));
            }
            self.waker.wait(Duration::from_millis(5))?;
            self.drain()?;
            self.inject_process_faults();
            self.watch_for_hangs();
            self.note_foreign_ports();
            // A wait4 per child costs more than a frame's work: at most every EXIT_POLL
            // (the loop itself wakes for every navigation output in realtime pace).
            let exited = if last_exit_poll.elapsed() >= EXIT_POLL {
                last_exit_poll = Instant::now();
                self.children.poll_exit()
            } else {
                None
            };
            if let Some((stage, status, log)) = exited {
                let failure = self.hung.remove(&stage).map_or(Failure::Exited, Failure::Hung);
                self.recover(stage, failure, status, &log)?;
                last_progress.1 = Instant::now();
            }
            if let Some(stage) = self.health.failed(&self.live) {
                self.end_if_source_silent(stage)?;
                return Err(FlightError::Transport(format!("stage {stage} reported a failure")));
            }
            self.note_slowness();
            self.save_state(false);
            self.publish_status(icd::status::FlightPhase::Flying);
            let now = Instant::now();
            let healthy = self.hung.is_empty() && self.health.silent(&self.live, now, crate::service::HEALTHY_SILENCE).is_empty();
            let (navigated, isolated) = (self.recorder.navigated(), self.recorder.last_nav().map_or(0, |n| n.isolated));
            self.steady.sample(navigated, total, self.children.procs.iter().filter(|p| p.exit.is_none()).map(|p| p.pid));
            self.service.tick(now, healthy, || crate::service::status_line("flying", navigated, total, isolated));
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
            let truths_in = !self.plan.run.has_truth() || self.recorder.truths() >= total;
            if n >= total && truths_in && self.health.all_at_least(&self.live, StageState::Done) {
                return Ok(());
            }
        }
    }

    /// Stops the graph and reports: the whole flight, or (with the error that ended it
    /// early) what flew until then.
    fn finish(mut self, ended_by: Option<FlightError>) -> (Report, Option<FlightError>) {
        let phase =
            if ended_by.is_none() { "stopping: the flight is over".to_string() } else { "stopping: the flight ended early".to_string() };
        self.service.stopping(&self.status_line(&phase));
        // Observers detach now, before the run's files go.
        self.publish_status(icd::status::FlightPhase::Over);
        // CPU over the flight, before the stages exit: each stage's current process from
        // Go (or from its restart), and the supervisor's own thread.
        let (go_at, at_go, supervisor_at_go) = &self.cpu_at_go;
        let flown_s = go_at.elapsed().as_secs_f64().max(1e-9);
        let cpu_of_stage: Vec<(Stage, f64)> = self
            .children
            .procs
            .iter()
            .filter_map(|p| {
                let now = bench::cpu::process_cpu_s(p.pid)?;
                Some((p.stage, (now - at_go.get(&p.pid).copied().unwrap_or(0.0)) / flown_s * 100.0))
            })
            .collect();
        self.recorder.set_supervisor_cpu_percent((bench::cpu::thread_cpu_s() - supervisor_at_go) / flown_s * 100.0);
        // What each process got, from the kernel, while all are still there.
        let mut target_stages = vec![crate::target::read(Stage::Supervisor.name(), std::process::id(), None, None)];
        for p in self.children.procs.iter().filter(|p| p.exit.is_none()) {
            let pid = p.pid;
            let allocations_total = self.health.heartbeat(p.stage).filter(|h| h.pid == pid).map(|h| h.allocations);
            target_stages.push(crate::target::read(p.stage.name(), pid, self.steady.steady(pid), allocations_total));
        }
        let target = crate::report::Target { rt: self.plan.run.rt.name().into(), stages: target_stages };
        let mut error = ended_by;
        if let Err(e) = self.control.send(&[ControlFrame::command(ControlKind::Shutdown, None, 0)]) {
            tracing::warn!("the shutdown command could not be sent ({e}): the stages are stopped by signal");
        }
        // A flight that ended early does not wait for its stages to finish their frames.
        self.children.stop(if error.is_none() { Duration::from_secs(5) } else { Duration::from_millis(200) });
        self.let_observers_go();
        let late = (|| -> Result<(), BusError> {
            self.ev_in.drain(|e| self.recorder.on_numbered_event(e))?;
            // A take-over that failed before a stage answered its event replay: what came
            // from it is judged now, not left out.
            for s in Stage::GRAPH {
                self.recorder.events_replayed(s);
            }
            self.coeff_in.drain(|u| self.recorder.on_coeff(u))?;
            Ok(())
        })();
        if let Err(e) = late {
            error.get_or_insert(e.into());
        }
        for p in self.children.procs.iter().filter(|p| !p.adopted()) {
            if let Some(status) = p.exit.filter(|s| !s.success()) {
                tracing::warn!(stage = %p.stage, %status, "stage exited with an error after the flight");
            }
        }
        let tracker = &self.tracker;
        let mut counters = self.health.counters(|s| tracker.restarts(s));
        for (stage, c) in &mut counters {
            c.cpu_percent = cpu_of_stage.iter().find(|(s, _)| s == stage).map_or(0.0, |(_, p)| *p);
        }
        let mut report = self.recorder.report(&counters, TRANSPORT, self.plan.notes.clone());
        report.target = Some(target);
        // The flight is over, whatever ended it: nothing is left to take over.
        if let Some(state) = &self.opts.state {
            state.clear();
        }
        match error {
            None => (report, None),
            Some(e) => (report.ended_early(e.to_string()), Some(e)),
        }
    }
}

fn died(stage: Stage, status: ExitStatus, log: &Option<PathBuf>) -> FlightError {
    FlightError::StageDied { stage, status: status.to_string(), log_tail: log_tail(log) }
}
