//! The life of every stage process: create ports → Ready → wait for Go → run → Done →
//! wait for Shutdown → release ports and exit. Heartbeats tell the supervisor where the
//! stage is; SIGTERM/SIGINT end the loop cleanly at any point.

use crate::event_log::EventLog;
use crate::ports::{Bus, BusError, Connect, Inbox, Outbox, ReplayOutbox, SeqInbox, Waker};
use crate::signals;
use crate::supervisor_watch::{self, Watch};
use icd::frames::{ControlFrame, ControlKind, EventFrame, Heartbeat, Sequenced, StageState, monotonic_ns};
use icd::run::{Resume, RunConfig};
use icd::services;
use icd::stage::Stage;
use std::cell::{Cell, RefCell};
use std::process::ExitCode;
use std::rc::Rc;
use std::time::{Duration, Instant};

/// Counters every stage reports in its heartbeat and the report's `processes`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Frames finished: the next frame the stage works on has this seq.
    pub frames_done: u64,
    pub frames_in: u64,
    pub frames_out: u64,
    pub deadline_misses: u64,
}

/// What one call of a stage's work did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Work {
    /// Something was done; call again at once.
    Busy,
    /// Nothing to do until woken.
    Idle,
    /// Nothing to do until this CLOCK_MONOTONIC time (a paced emitter): slept precisely
    /// (absolute clock_nanosleep) when near, in wake-event waits while far.
    SleepUntil(u64),
    /// The stage has done the last frame of the flight.
    Finished,
}

/// Sleeps until a CLOCK_MONOTONIC time; returns early on a signal.
pub fn sleep_until(t_mono_ns: u64) {
    let ts = libc::timespec { tv_sec: (t_mono_ns / 1_000_000_000) as libc::time_t, tv_nsec: (t_mono_ns % 1_000_000_000) as libc::c_long };
    // SAFETY: plain absolute sleep on a timespec we own.
    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
}

/// What a stage's work sees on each call.
pub struct Tick<'a> {
    pub stage: Stage,
    pub counters: &'a mut Counters,
    /// Control frames received since the last call.
    pub controls: &'a [ControlFrame],
    /// Where the stage raises events.
    pub events: &'a EventLog,
}

impl Work {
    /// What a stage does next that has finished `done` of `total` frames and produced
    /// `produced` frames in this call.
    pub fn after(done: u64, total: u64, produced: usize) -> Work {
        if done >= total {
            Work::Finished
        } else if produced == 0 {
            Work::Idle
        } else {
            Work::Busy
        }
    }
}

/// Commands a stage expects at most between two passes (more grow its buffer once).
const CONTROLS_PER_PASS: usize = 64;

/// Longest block on the wake event: a lost notification costs at most this.
pub const WAKE_TIMEOUT: Duration = Duration::from_millis(5);
/// How often a stage beats, busy or not.
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(50);

thread_local! {
    /// What a send held up by a full consumer beats with (see [`beat_while_blocked`]).
    static BLOCKED_BEAT: RefCell<Option<(Rc<Outbox<Heartbeat>>, Stage)>> = const { RefCell::new(None) };
    static LAST_COUNTERS: Cell<Counters> = Cell::new(Counters::default());
    static LAST_BEAT_NS: Cell<u64> = const { Cell::new(0) };
    static ATTACHED: Cell<u32> = const { Cell::new(0) };
    /// Input frames taken in so far, and how many of them were old (see [`Heartbeat`]).
    static INPUT_FRAMES: Cell<(u64, u64)> = const { Cell::new((0, 0)) };
}

/// Input frames were taken in, `old` of them old.
pub(crate) fn note_input_frames(frames: u64, old: u64) {
    let (n, o) = INPUT_FRAMES.get();
    INPUT_FRAMES.set((n + frames, o + old));
}

/// Called while a send waits on a full consumer: a Blocked heartbeat at the usual period,
/// so the supervisor tells a stage held up by a slow or stopped consumer from a hung one.
pub fn beat_while_blocked() {
    let now = monotonic_ns();
    if now.saturating_sub(LAST_BEAT_NS.get()) < HEARTBEAT_PERIOD.as_nanos() as u64 {
        return;
    }
    LAST_BEAT_NS.set(now);
    // A send waiting on a supervisor that is gone gives up on it (see the handler); past
    // the grace period, on everything.
    if let Watch::Expired { .. } = supervisor_watch::check(now) {
        tracing::error!("no supervisor came back within the grace period: stopping");
        signals::request_termination();
    }
    BLOCKED_BEAT.with_borrow(|b| {
        if let Some((hb, stage)) = b {
            let _ = hb.send(&[heartbeat(*stage, StageState::Blocked, &LAST_COUNTERS.get(), now)]);
        }
    });
}

fn heartbeat(stage: Stage, state: StageState, c: &Counters, t_mono_ns: u64) -> Heartbeat {
    Heartbeat {
        stage: stage as u32,
        state: state as u32,
        pid: std::process::id(),
        attached: ATTACHED.get(),
        frames_done: c.frames_done,
        frames_in: c.frames_in,
        frames_out: c.frames_out,
        deadline_misses: c.deadline_misses,
        t_mono_ns,
        input_frames: INPUT_FRAMES.get().0,
        input_frames_old: INPUT_FRAMES.get().1,
        allocations: crate::alloc::allocations(),
    }
}

pub struct StageContext {
    pub stage: Stage,
    pub run: RunConfig,
    /// Set when the stage is a restart: where to take up the flight, and what to restore.
    pub resume: Option<Resume>,
    pub bus: Bus,
    heartbeat: Rc<Outbox<Heartbeat>>,
    control: Inbox<ControlFrame>,
    waker: Waker,
    events: EventLog,
}

impl StageContext {
    /// [`StageContext::from_args`] for a stage binary's `main`: on failure the reason is
    /// printed and the exit status returned (2: no usable run file, the stage was not
    /// started by the supervisor).
    pub fn start(stage: Stage) -> Result<StageContext, ExitCode> {
        StageContext::from_args(stage).map_err(|e| {
            eprintln!("{}: {e}", stage.executable());
            ExitCode::from(2)
        })
    }

    /// Creates the stage's own ports with `make`; on failure the reason is printed and
    /// the exit status returned.
    pub fn ports<P>(&self, make: impl FnOnce(&Bus) -> Result<P, BusError>) -> Result<P, ExitCode> {
        make(&self.bus).map_err(|e| {
            eprintln!("{}: {e}", self.stage.executable());
            ExitCode::FAILURE
        })
    }

    /// Reads `run.json` (the first argument) and, for a restart, the resume file (the
    /// second); sets up logging, signals and the stage's common ports.
    pub fn from_args(stage: Stage) -> Result<StageContext, String> {
        crate::init_tracing();
        signals::install();
        let usage = || format!("usage: {} RUN.json [RESUME.json] (started by the supervisor)", stage.executable());
        let path = std::env::args().nth(1).ok_or_else(usage)?;
        let run = RunConfig::read(std::path::Path::new(&path)).map_err(|e| e.to_string())?;
        let resume = std::env::args()
            .nth(2)
            .map(|p| Resume::read(std::path::Path::new(&p), run.frames_total()))
            .transpose()
            .map_err(|e| e.to_string())?;
        if let Some(r) = &resume {
            tracing::info!(%stage, from_seq = r.from_seq, "restarted: taking up the flight");
        }
        // Before any port exists: memory locked, cores, priority (DESIGN §12).
        crate::rt::apply(stage, run.rt, &run.cores).map_err(|e| format!("--rt {}: {e}", run.rt.name()))?;
        // Small blocks for the flight, made now (BU-9: no allocation in flight).
        crate::alloc::reserve_small_blocks(crate::alloc::RESERVED_PER_CLASS);
        let bus = Bus::open(&run.run_id, &run.run_dir, stage.name()).map_err(|e| e.to_string())?;
        let heartbeat = Rc::new(bus.outbox::<Heartbeat>(&services::HEARTBEAT, 1).map_err(|e| e.to_string())?);
        BLOCKED_BEAT.with_borrow_mut(|b| *b = Some((heartbeat.clone(), stage)));
        let control = bus.inbox::<ControlFrame>(&services::CONTROL).map_err(|e| e.to_string())?;
        let waker = bus.waker(stage).map_err(|e| e.to_string())?;
        let events = EventLog::new(bus.outbox::<EventFrame>(&services::EVENTS, 64).map_err(|e| e.to_string())?);
        if let Some(grace_s) = run.supervisor_grace_s {
            // Not killed with the supervisor (DESIGN §12): watched, and given this long to
            // come back. The one in charge is the last in the run folder's list.
            supervisor_watch::watch(bus.membership().supervisor_pid(), Duration::from_secs_f64(grace_s.max(0.0)));
        }
        Ok(StageContext { stage, run, resume, bus, heartbeat, control, waker, events })
    }

    /// The first frame this stage works on: 0, or where a restart takes up the flight.
    pub fn first_seq(&self) -> u64 {
        self.resume.as_ref().map_or(0, |r| r.from_seq)
    }

    fn beat(&self, state: StageState, c: &Counters) -> Result<(), BusError> {
        self.beat_stamped(state, c, monotonic_ns())
    }

    fn beat_stamped(&self, state: StageState, c: &Counters, t_mono_ns: u64) -> Result<(), BusError> {
        LAST_COUNTERS.set(*c);
        LAST_BEAT_NS.set(t_mono_ns);
        self.heartbeat.send(&[heartbeat(self.stage, state, c, t_mono_ns)])
    }

    /// Whether the supervisor has been gone for longer than its grace period (then the
    /// stage stops and releases its ports: no orphan is left flying).
    fn supervisor_expired(&self) -> bool {
        match supervisor_watch::check(monotonic_ns()) {
            Watch::Present => false,
            Watch::Away { for_ns } => {
                if for_ns == 0 {
                    tracing::warn!(stage = %self.stage, "the supervisor is gone: flying on, waiting for one to adopt the flight");
                }
                false
            }
            Watch::Expired { for_ns } => {
                tracing::error!(stage = %self.stage, gone_ms = for_ns / 1_000_000, "no supervisor came back within the grace period: stopping");
                true
            }
        }
    }

    /// Commands for this stage since the last call, added to `into`.
    fn controls(&self, into: &mut Vec<ControlFrame>) -> Result<(), BusError> {
        self.control.drain(|c| {
            if c.is_for(self.stage) {
                into.push(*c)
            }
        })?;
        Ok(())
    }

    /// Runs the stage: `ports` are the stage's own ports (attached before Go), `work` is
    /// called whenever something may have arrived.
    pub fn run(self, ports: &[&dyn Connect], mut work: impl FnMut(&mut Tick) -> Result<Work, BusError>) -> ExitCode {
        let stage = self.stage;
        match self.run_inner(ports, &mut work) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                tracing::error!(%stage, "stage failed: {e}");
                let _ = self.beat(StageState::Failed, &Counters::default());
                ExitCode::FAILURE
            }
        }
    }

    fn run_inner(&self, ports: &[&dyn Connect], work: &mut impl FnMut(&mut Tick) -> Result<Work, BusError>) -> Result<(), BusError> {
        let first = self.first_seq();
        let mut counters = Counters { frames_done: first, ..Counters::default() };
        // Ready until Go: every port of this stage exists.
        // Made before the flight, reused on every pass (no allocation in flight).
        let mut pending = Vec::with_capacity(CONTROLS_PER_PASS);
        let mut controls = Vec::with_capacity(CONTROLS_PER_PASS);
        loop {
            if signals::terminated() {
                tracing::info!(stage = %self.stage, "terminated before the flight started");
                return Ok(());
            }
            // The stamp precedes the pass: a beat stamped after the supervisor saw the whole
            // graph Ready proves this stage attached to every peer.
            let stamp = monotonic_ns();
            for p in ports.iter().copied().chain([&*self.heartbeat as &dyn Connect, &self.control, &self.events]) {
                p.connect()?;
            }
            self.beat_stamped(StageState::Ready, &counters, stamp)?;
            if self.supervisor_expired() {
                return Ok(());
            }
            controls.clear();
            self.controls(&mut controls)?;
            if controls.iter().any(|c| c.kind() == ControlKind::Shutdown) {
                return Ok(());
            }
            if let Some(go) = controls.iter().position(|c| c.kind() == ControlKind::Go) {
                pending.extend_from_slice(&controls[go + 1..]);
                break;
            }
            self.waker.wait(Duration::from_millis(10))?;
        }
        tracing::debug!(stage = %self.stage, "go");
        let mut state = StageState::Running;
        let mut held = false;
        let mut last_beat = Instant::now();
        self.beat(state, &counters)?;
        loop {
            if signals::terminated() {
                tracing::info!(stage = %self.stage, frames = counters.frames_done, "terminated by signal {}", signals::signal());
                break;
            }
            controls.clear();
            controls.append(&mut pending);
            self.controls(&mut controls)?;
            if controls.iter().any(|c| c.kind() == ControlKind::Shutdown) {
                break;
            }
            // A supervisor started again: watched from now on, its ports members of the
            // graph (the Attach that follows judges them).
            if let Some(adopt) = controls.iter().rfind(|c| c.kind() == ControlKind::Adopt) {
                tracing::info!(stage = %self.stage, supervisor = adopt.arg, "adopted by a supervisor started again");
                supervisor_watch::adopted_by(adopt.arg as u32);
            }
            let attach = controls.iter().filter(|c| c.kind() == ControlKind::Attach).map(|c| c.seq as u32).max();
            if let Some(generation) = attach {
                for p in ports.iter().copied().chain([&*self.heartbeat as &dyn Connect, &self.control, &self.events]) {
                    p.connect()?;
                }
                ATTACHED.set(generation);
            }
            if controls.iter().any(|c| c.kind() == ControlKind::Hold) {
                tracing::info!(stage = %self.stage, "holding: a consumer is being restarted");
                held = true;
            }
            if controls.iter().any(|c| c.kind() == ControlKind::Spin) {
                // A drill's runaway: this thread spins at its priority and beats no more,
                // as a stage caught in an endless loop would, until it is killed.
                tracing::warn!(stage = %self.stage, "spinning without end (a process fault injected by a drill)");
                loop {
                    std::hint::spin_loop();
                }
            }
            for c in controls.iter().filter(|c| c.kind() == ControlKind::ReplayEvents) {
                match self.events.replay_from(c.seq as u32)? {
                    Ok(n) => tracing::info!(stage = %self.stage, from = c.seq, events = n, "events replayed to the supervisor"),
                    Err(oldest) => tracing::error!(stage = %self.stage, from = c.seq, oldest, "events before {oldest} are no longer kept"),
                }
            }
            // The attach is acknowledged after the events' replay of the same batch: a
            // supervisor that took over judges the replayed events once it reads this beat.
            if attach.is_some() {
                self.beat(state, &counters)?;
                last_beat = Instant::now();
            }
            let replay = controls.iter().any(|c| c.kind() == ControlKind::Replay);
            if replay {
                held = false;
            }
            // In fast pace nothing but its consumers paces the source: while no supervisor
            // is there it holds, so the graph drains what is in flight and the replay rings
            // reach back to where the supervisor lost the flight.
            // Looked at every pass (one poll, ~1 µs against a 64-frame pass): the frames it
            // emits after the supervisor's death must stay within the rings.
            let source_waits = self.stage == Stage::SensorEmulator
                && self.run.pace == icd::run::Pace::Fast
                && supervisor_watch::check(monotonic_ns()) != Watch::Present;
            let before = state;
            // A stage that is done still answers a replay.
            let next = if held || source_waits {
                // Commands for the work wait with it (the hold itself and attaches are done).
                pending.extend(controls.iter().copied().filter(|c| !matches!(c.kind(), ControlKind::Hold | ControlKind::Attach)));
                Work::Idle
            } else if state == StageState::Done && !replay {
                Work::Idle
            } else {
                work(&mut Tick { stage: self.stage, counters: &mut counters, controls: &controls, events: &self.events })?
            };
            match next {
                Work::Busy => {}
                Work::Idle => self.waker.wait(WAKE_TIMEOUT)?,
                Work::SleepUntil(t) => {
                    let left = Duration::from_nanos(t.saturating_sub(monotonic_ns()));
                    if left > WAKE_TIMEOUT {
                        // Never silent for longer than a heartbeat period.
                        self.waker.wait((left - WAKE_TIMEOUT).min(HEARTBEAT_PERIOD))?;
                    } else {
                        sleep_until(t);
                    }
                }
                Work::Finished => {
                    state = StageState::Done;
                    self.waker.wait(WAKE_TIMEOUT)?;
                }
            }
            if state != before || last_beat.elapsed() >= HEARTBEAT_PERIOD {
                self.beat(state, &counters)?;
                last_beat = Instant::now();
                if self.supervisor_expired() {
                    break;
                }
            }
        }
        self.beat(state, &counters)?;
        Ok(())
    }
}

/// Answers the supervisor's Replay commands for `outbox`: a consumer was restarted and
/// takes up the flight at the command's seq. A replay that cannot reach back that far is
/// a `frame_gap` event (the frames are lost), never silent.
pub fn answer_replays<O>(tick: &Tick, outbox: &ReplayOutbox<O>) -> Result<(), BusError>
where
    O: iceoryx2::prelude::ZeroCopySend + std::fmt::Debug + Copy + Sequenced + 'static,
{
    for c in tick.controls.iter().filter(|c| c.kind() == ControlKind::Replay) {
        match outbox.replay_from(c.seq)? {
            Ok(n) => tracing::info!(stage = %tick.stage, from = c.seq, frames = n, "replayed to a restarted consumer"),
            Err(oldest) => {
                tracing::error!(stage = %tick.stage, from = c.seq, oldest, "replay incomplete: the frames before {oldest} are lost");
                let e = EventFrame::new(icd::frames::EventKind::FrameGap, tick.stage, c.seq, 0).with_values((oldest - c.seq) as f64, 0.0);
                tick.events.send(&[e])?;
            }
        }
    }
    Ok(())
}

/// Events one pass of a stage is expected to raise at most, reserved before the flight (a
/// pass that raises more grows its buffer once, and the report's `allocations_steady`
/// shows it).
pub const EVENTS_PER_PASS: usize = 64;

/// The buffers of [`pump`], made once before the flight and reused on every pass: a
/// stage's loop allocates nothing in flight (DESIGN §12).
pub struct PumpBuffers<O> {
    out: Vec<O>,
    raised: Vec<EventFrame>,
    max: usize,
}

impl<O> PumpBuffers<O> {
    /// For passes of at most `max` output frames.
    pub fn new(max: usize) -> Self {
        PumpBuffers { out: Vec::with_capacity(max.max(1)), raised: Vec::with_capacity(EVENTS_PER_PASS), max: max.max(1) }
    }
}

/// The body of a one-input, one-output stage: answers replays, drains `inbox` (about
/// `buffers.max` frames at a time), steps each frame, sends what came out and the events
/// raised. Returns what the stage loop should do next.
pub fn pump<I, O>(
    tick: &mut Tick,
    inbox: &SeqInbox<I>,
    outbox: &ReplayOutbox<O>,
    buffers: &mut PumpBuffers<O>,
    total: u64,
    mut step: impl FnMut(&I, &mut Vec<EventFrame>) -> Option<O>,
) -> Result<Work, BusError>
where
    I: iceoryx2::prelude::ZeroCopySend + std::fmt::Debug + Copy + Sequenced + 'static,
    O: iceoryx2::prelude::ZeroCopySend + std::fmt::Debug + Copy + Sequenced + 'static,
{
    answer_replays(tick, outbox)?;
    let c = &mut *tick.counters;
    let PumpBuffers { out, raised, max } = buffers;
    out.clear();
    raised.clear();
    inbox.drain_while(|frame| {
        c.frames_in += 1;
        if let Some(o) = step(frame, raised) {
            c.frames_done = o.seq() + 1;
            out.push(o);
        }
        out.len() < *max
    })?;
    outbox.send(out)?;
    tick.events.send(raised)?;
    c.frames_out += out.len() as u64;
    Ok(Work::after(c.frames_done, total, out.len()))
}
