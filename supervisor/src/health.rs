//! What the supervisor knows of each stage's health: its latest heartbeat (the frame it
//! finished last, its counters, its state) and when it was heard. Pure bookkeeping — the
//! clock comes in as an argument — so hang detection is unit-tested without processes.
//!
//! A stage that waits in a send on a full consumer beats `Blocked` (the bus does it from
//! the back-pressure wait), so silence means the stage itself stopped: crashed, hung, or
//! SIGSTOPped.

use crate::record::ProcessCounters;
use icd::frames::{Heartbeat, StageState};
use icd::stage::Stage;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Where a state sits in the life of a stage (Blocked is a kind of Running).
fn rank(state: StageState) -> u32 {
    match state {
        StageState::Starting => 0,
        StageState::Ready => 1,
        StageState::Running | StageState::Blocked => 2,
        StageState::Done => 3,
        StageState::Failed => 0,
    }
}

#[derive(Default)]
pub struct Health {
    last: BTreeMap<Stage, (Heartbeat, Instant)>,
    /// The process each stage runs in now: beats of a dead predecessor still in flight
    /// must not speak for its replacement.
    pids: BTreeMap<Stage, u32>,
    /// Deadline misses already reported per stage.
    misses_seen: BTreeMap<Stage, u64>,
    /// Counters of the stage's earlier, dead processes (frames in, out, deadline misses).
    carried: BTreeMap<Stage, (u64, u64, u64)>,
    /// The beat each stage's current window began with.
    window_from: BTreeMap<Stage, Heartbeat>,
    /// Each stage's figures over its last whole window.
    windows: BTreeMap<Stage, Window>,
}

/// The span the slow-stage figures are taken over: four heartbeats.
pub const SLOW_WINDOW: Duration = Duration::from_millis(200);
/// Share of old input frames (see [`icd::frames::OLD_INPUT_NS`]) a stage may add to its
/// producers' before it is slow (realtime pace). A share, not a mean age: one stall of the
/// VM (tens of ms, a few frames) must not look like a stage slowed for a whole window.
pub const SLOW_OLD_SHARE: f64 = 0.3;
/// Share of its samples the emitter may emit late before it is slow (realtime pace).
pub const SLOW_MISS_SHARE: f64 = 0.25;
/// The longest a catch-up after a restart or a take-over is waited out before slow-stage
/// verdicts resume (see [`Health::emitter_on_time`]): a stage slow from the restart on is
/// named at most this and a window late. Seen here: the emulator held up 0.55 s by a dead
/// supervisor at 400 Hz was late for some 0.3 s after the take-over (a 200-ms quiet was
/// too short for it once in a lone clone's suite).
pub const CATCH_UP_MAX: Duration = Duration::from_secs(2);

/// A stage's figures over one window of [`SLOW_WINDOW`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Share of the input frames it took in that were old (none if it took in none).
    pub old_input_share: Option<f64>,
    /// Share of the frames it finished that missed their deadline.
    pub miss_share: f64,
    /// Frames it finished.
    pub frames_done: u64,
}

/// Why a stage is taken for slow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SlowSign {
    /// This share of its inputs more than its producers' were old when it took them in.
    OldInputs { share: f64 },
    /// The emitter: this share of its samples went out late.
    LateEmission { share: f64 },
}

impl std::fmt::Display for SlowSign {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SlowSign::OldInputs { share } => {
                write!(f, "{:.0} % more of its inputs than its producers' were old when taken in", share * 100.0)
            }
            SlowSign::LateEmission { share } => write!(f, "{:.0} % of its samples went out late", share * 100.0),
        }
    }
}

impl Health {
    pub fn on(&mut self, hb: &Heartbeat, now: Instant) {
        if let Some(stage) = Stage::from_code(hb.stage) {
            if self.pids.get(&stage).is_some_and(|pid| *pid != hb.pid) {
                return;
            }
            self.last.insert(stage, (*hb, now));
        }
    }

    /// Closes the windows of every stage at once, once [`SLOW_WINDOW`] has passed since
    /// they opened (by the stages' own clocks): windows taken at the same time compare, so
    /// a delay is blamed where it is added, not where it arrives first.
    /// Returns whether it did (only then can [`Health::slow`] say something new).
    pub fn close_windows(&mut self) -> bool {
        let newest = self.last.values().map(|(h, _)| h.t_mono_ns).max().unwrap_or(0);
        let opened = self.window_from.values().map(|h| h.t_mono_ns).min();
        if opened.is_some_and(|t| newest.saturating_sub(t) < SLOW_WINDOW.as_nanos() as u64) {
            return false;
        }
        for (stage, (hb, _)) in &self.last {
            if let Some(from) = self.window_from.get(stage).filter(|f| f.t_mono_ns < hb.t_mono_ns) {
                let aged = hb.input_frames.saturating_sub(from.input_frames);
                let done = hb.frames_done.saturating_sub(from.frames_done);
                let window = Window {
                    old_input_share: (aged > 0).then(|| hb.input_frames_old.saturating_sub(from.input_frames_old) as f64 / aged as f64),
                    miss_share: if done == 0 { 0.0 } else { hb.deadline_misses.saturating_sub(from.deadline_misses) as f64 / done as f64 },
                    frames_done: done,
                };
                self.windows.insert(*stage, window);
            }
            self.window_from.insert(*stage, *hb);
        }
        true
    }

    pub fn window(&self, stage: Stage) -> Option<Window> {
        self.windows.get(&stage).copied()
    }

    /// Starts every window over (after a restart: the catch-up is not slowness).
    pub fn restart_windows(&mut self) {
        self.window_from.clear();
        self.windows.clear();
    }

    /// Whether the emitter sent samples over its last whole window, no more of them late
    /// than a stage that is not slow may: after a restart or a take-over, the samples held
    /// up meanwhile are out (until then every stage is late because it was held, not
    /// because it is slow). False with no whole window yet, and for an emitter that sent
    /// nothing (still held).
    pub fn emitter_on_time(&self) -> bool {
        self.window(Stage::SensorEmulator).is_some_and(|w| w.frames_done > 0 && w.miss_share <= SLOW_MISS_SHARE)
    }

    /// Realtime pace: the stages of `among` that were slow over their last window, and
    /// why — the emitter when it emits late; any other stage when [`SLOW_OLD_SHARE`] more of
    /// its inputs than of its producers' are old when it takes them in (the emitter's
    /// frames are new when they leave it). `None`: not known yet (no whole window).
    /// A stage whose own producer is slow too is not blamed (windows close a heartbeat
    /// apart at worst, and the delay it inherits may show first there).
    pub fn slow(&self, among: &[Stage]) -> Vec<(Stage, Option<SlowSign>)> {
        let signs: Vec<(Stage, Option<SlowSign>)> = among
            .iter()
            .map(|s| {
                let Some(w) = self.window(*s) else { return (*s, None) };
                if *s == Stage::SensorEmulator {
                    return (*s, (w.miss_share > SLOW_MISS_SHARE).then_some(SlowSign::LateEmission { share: w.miss_share }));
                }
                // Not the calibrator's coefficients: they carry no sample (the feedback loop).
                let upstream = icd::services::producers_for(*s)
                    .into_iter()
                    .filter(|p| among.contains(p) && *p != Stage::Calibrator)
                    .map(|p| if p == Stage::SensorEmulator { Some(0.0) } else { self.window(p).and_then(|w| w.old_input_share) })
                    .try_fold(0.0f64, |m, a| a.map(|a| m.max(a)));
                let added = match (w.old_input_share, upstream) {
                    (Some(mine), Some(theirs)) => mine - theirs,
                    _ => return (*s, None),
                };
                (*s, (added > SLOW_OLD_SHARE).then_some(SlowSign::OldInputs { share: added }))
            })
            .collect();
        // A late emitter stamps its frames late: it delays the inputs of no stage woken on
        // every send — but one woken lazily waits out its own timeout after each burst.
        let flagged = |p: Stage| signs.iter().any(|(s, sign)| *s == p && matches!(sign, Some(SlowSign::OldInputs { .. })));
        let emitter_late = signs.iter().any(|(s, sign)| *s == Stage::SensorEmulator && sign.is_some());
        signs
            .iter()
            .map(|(s, sign)| {
                let inherited = icd::services::producers_for(*s).into_iter().any(|p| p != Stage::Calibrator && flagged(p))
                    || (emitter_late && icd::services::woken_lazily(*s));
                (*s, sign.filter(|_| !inherited))
            })
            .collect()
    }

    /// From now on only beats from process `pid` count for `stage`; what the process it
    /// replaces had counted is carried over.
    pub fn expect(&mut self, stage: Stage, pid: u32) {
        self.pids.insert(stage, pid);
        if let Some((h, _)) = self.last.remove(&stage) {
            let c = self.carried.entry(stage).or_default();
            *c = (c.0 + h.frames_in, c.1 + h.frames_out, c.2 + h.deadline_misses);
        }
        self.misses_seen.remove(&stage);
        self.window_from.remove(&stage);
        self.windows.remove(&stage);
    }

    pub fn heartbeat(&self, stage: Stage) -> Option<&Heartbeat> {
        self.last.get(&stage).map(|(h, _)| h)
    }

    /// When the supervisor last heard `stage`.
    pub fn heard_at(&self, stage: Stage) -> Option<Instant> {
        self.last.get(&stage).map(|(_, t)| *t)
    }

    pub fn state(&self, stage: Stage) -> Option<StageState> {
        self.heartbeat(stage).map(|h| StageState::from_code(h.state))
    }

    /// Every stage of `among` is at least in `state` (and none failed).
    pub fn all_at_least(&self, among: &[Stage], state: StageState) -> bool {
        among.iter().all(|s| self.state(*s).is_some_and(|st| st != StageState::Failed && rank(st) >= rank(state)))
    }

    /// The first stage of `among` that reported a failure.
    pub fn failed(&self, among: &[Stage]) -> Option<Stage> {
        among.iter().copied().find(|s| self.state(*s) == Some(StageState::Failed))
    }

    /// The stages of `among` not heard for longer than `timeout` (with how long).
    pub fn silent(&self, among: &[Stage], now: Instant, timeout: Duration) -> Vec<(Stage, Duration)> {
        among
            .iter()
            .filter_map(|s| self.last.get(s).map(|(_, t)| (*s, now.saturating_duration_since(*t))))
            .filter(|(_, quiet)| *quiet > timeout)
            .collect()
    }

    /// New deadline misses of each stage since the last call (the slow-stage signal).
    pub fn new_deadline_misses(&mut self) -> Vec<(Stage, u64, u64)> {
        let mut out = Vec::new();
        for (stage, (hb, _)) in &self.last {
            let seen = self.misses_seen.entry(*stage).or_insert(0);
            if hb.deadline_misses > *seen {
                out.push((*stage, hb.deadline_misses - *seen, hb.frames_done));
                *seen = hb.deadline_misses;
            }
        }
        out
    }

    pub fn counters(&self, restarts: impl Fn(Stage) -> u32) -> Vec<(Stage, ProcessCounters)> {
        Stage::GRAPH
            .iter()
            .map(|s| {
                let h = self.heartbeat(*s).copied().unwrap_or_default();
                let (i, o, m) = self.carried.get(s).copied().unwrap_or_default();
                let counters = ProcessCounters {
                    restarts: restarts(*s),
                    frames_in: i + h.frames_in,
                    frames_out: o + h.frames_out,
                    deadline_misses: m + h.deadline_misses,
                    cpu_percent: 0.0,
                };
                (*s, counters)
            })
            .collect()
    }
}

/// A silent stage that used at least this share of a core over its silence is spinning (a
/// runaway loop), not stopped: a spinner alone on its core at SCHED_FIFO takes the kernel's
/// real-time share (`sched_rt_runtime_us`, 95 % here), two sharing one core half each; a
/// stopped, blocked or starved stage takes none. A quarter is clear of both.
pub const RUNAWAY_CPU_SHARE: f64 = 0.25;

/// One stage silent for a while (past half the hang timeout), as the hang watch sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Silence {
    pub stage: Stage,
    pub silent: Duration,
    /// The share of a core it used while silent, once read over some time.
    pub cpu_share: Option<f64>,
}

impl Silence {
    pub fn spinning(&self) -> bool {
        self.cpu_share.is_some_and(|c| c >= RUNAWAY_CPU_SHARE)
    }
}

/// Which of the silent stages are hung, to be killed now. A stage that spins at its
/// SCHED_FIFO priority starves every stage beside it on its core at that priority or below,
/// which fall silent with it but use no CPU — and may pass the hang `timeout` first, their
/// last beat having come before the spinner's: while any silent stage spins, only spinners
/// past the timeout are killed, and the silence of the others counts only from the last
/// spinner's death (`since_spinner_killed`; they beat again once it is gone); with none
/// spinning, every stage silent past the timeout is hung (stopped, or blocked for good).
pub fn hung_among(silent: &[Silence], timeout: Duration, since_spinner_killed: Option<Duration>) -> Vec<Stage> {
    let any_spinning = silent.iter().any(Silence::spinning);
    let starved_of_late = since_spinner_killed.is_some_and(|d| d <= timeout);
    silent.iter().filter(|s| s.silent > timeout && (s.spinning() || !(any_spinning || starved_of_late))).map(|s| s.stage).collect()
}

#[cfg(test)]
mod tests;
