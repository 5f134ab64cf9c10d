//! The supervisor: launches the graph of stage processes, flies a scenario through it (or
//! through the in-process reference pipeline), and reports.
//!
//! * [`plan`] — scenario + options → the run configuration every stage starts from.
//! * [`graph`] — one OS process per stage over iceoryx2: spawn, start, watch, stop, clean.
//! * [`inproc`] — the same stages as threads over crossbeam channels.
//! * [`replay`] — `supervisor replay`: a flight log re-flown in lockstep, compared frame by frame.
//! * [`log_tap`] — `--record`: every stream of the graph into the flight log (MCAP).
//! * [`health`] — heartbeats: states, silence, deadline misses.
//! * [`record`] — the flight recorder both feed; [`report`] — report.json and its tables.
//! * [`drill`] — fault-injection drills and their verdicts.
//! * [`campaign`] — Monte Carlo campaigns: runs drawn from a file, three flights each, figures
//!   of merit with confidence intervals, shards and merge.
//! * [`compare`] — without and with in-flight calibration, beside the paper's tables.
//! * [`plot`] — estimated against true coefficients over time (PNG).
//! * [`restart`] — the restart policy (pure state machine).
//! * [`top`] — `supervisor top`: a live terminal monitor of a running graph (its status telemetry).
//! * [`benchmark`] — `supervisor bench`: the graph against the in-process pipeline and the
//!   bare iceoryx2 chain.
//!
//! Flight and ground apart (DESIGN §1, §12): `benchmark`, `campaign`, `compare`, `drill`,
//! `plot` and `top` are ground tools, behind the default feature `ground`; the target's build
//! (`--no-default-features`) is the launcher, health, restarts, recovery, recorder, report,
//! sd_notify and the real-time profile alone, and links no plotting or campaign code.

#[cfg(feature = "ground")]
pub mod benchmark;
#[cfg(feature = "ground")]
pub mod campaign;
#[cfg(feature = "ground")]
pub mod compare;
#[cfg(feature = "ground")]
pub mod drill;
pub mod graph;
pub mod health;
pub mod inproc;
#[cfg(feature = "ground")]
pub mod log_export;
pub mod log_tap;
pub mod parallel;
pub mod plan;
#[cfg(feature = "ground")]
pub mod plot;
pub mod record;
#[cfg(feature = "ground")]
pub mod replay;
pub mod report;
pub mod restart;
pub mod service;
pub mod snapshot;
pub mod target;
#[cfg(feature = "ground")]
pub mod top;

use plan::FlightPlan;
use report::Report;

/// How to fly a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// One OS process per stage, frames over iceoryx2 shared memory.
    Graph,
    /// One thread per stage in this process, frames over crossbeam channels.
    InProcess,
    /// The stages called in sequence on one thread.
    Lockstep,
}

/// Flies a plan with the stages called in sequence on one thread (`lockstep`) and reports.
pub fn fly_lockstep(plan: &FlightPlan) -> Report {
    fly_lockstep_with(plan, plan.emulator())
}

/// [`fly_lockstep`] on the samples of `emulator`: the plan's own, or the same samples from
/// a truth integrated once and replayed ([`sensor_emulator::Recorded`]) by a caller that
/// flies many flights of one profile and rate.
pub fn fly_lockstep_with(plan: &FlightPlan, emulator: sensor_emulator::Emulator) -> Report {
    let mut recorder = record::FlightRecorder::new(&plan.run, plan.injection_s);
    let counts = lockstep::fly_from(emulator, &plan.run, &mut recorder);
    recorder.report(&record::lockstep_counters(&counts), LOCKSTEP, in_process_notes(plan))
}

/// What a flight in this process does not do that the scenario may ask.
fn in_process_notes(plan: &FlightPlan) -> Vec<String> {
    let mut notes = plan.notes.clone();
    if !plan.run.scenario.process_faults.is_empty() {
        notes.push("process faults are injected only into the process graph, not the in-process pipeline".to_string());
    }
    notes
}

/// The transport named in the reports of [`fly_lockstep`].
pub const LOCKSTEP: &str = "in-process, one thread (lockstep)";

/// Flies a plan in process and reports.
pub fn fly_inproc(plan: &FlightPlan) -> Report {
    let (recorder, counts) = inproc::fly(&plan.run, plan.emulator());
    recorder.report(&counts, "in-process (crossbeam)", in_process_notes(plan))
}
