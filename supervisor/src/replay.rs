//! `supervisor replay FLIGHT.mcap` (DESIGN §11): a recorded flight re-flown through the
//! stages downstream of one of its streams, in lockstep (`lockstep::replay`), as fast as
//! they go; what they give out compared with what the flight recorded, frame by frame.
//! The report is a flight's report of the replay (the recorded truth, the replayed
//! navigation, events and corrections) with `replay_of` and `first_difference`; the
//! replayed streams go to `replay.mcap` under `/replay/…` beside the recorded ones under
//! `/hexad/…`, to be overlaid in a viewer.

use crate::log_tap::{GROUND_ATTACHMENT, SCENARIO_ATTACHMENT, meta_of};
use crate::plan::FlightPlan;
use crate::record::FlightRecorder;
use crate::report::{FirstDifference, Report};
use flight_log::{FlightLog, LogWriter};
use icd::calibration::GroundCalibration;
use icd::frames::*;
use icd::log_schema::LogFrame;
use icd::scenario::Scenario;
use lockstep::replay::{Calibration, From, Recorded};
use std::path::{Path, PathBuf};

/// A log that cannot be replayed: bad input (exit 2), naming the file and what is missing.
#[derive(Debug, Clone, PartialEq)]
pub struct NotReplayable(pub String);

impl std::fmt::Display for NotReplayable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// What a replay gave out.
#[derive(Default)]
struct Outputs {
    comp: Vec<CompFrame>,
    est: Vec<EstFrame>,
    nav: Vec<NavFrame>,
    coeff: Vec<CoeffUpdate>,
    events: Vec<EventFrame>,
}

/// The recorder of the replay's report and the outputs kept for the comparison.
struct Sink {
    recorder: FlightRecorder,
    out: Outputs,
}

impl lockstep::FlightSink for Sink {
    fn on_truth(&mut self, t: &TruthFrame) {
        self.recorder.on_truth(t);
    }
    fn on_nav(&mut self, n: &NavFrame) {
        self.recorder.on_nav(n);
        self.out.nav.push(*n);
    }
    fn on_event(&mut self, e: &EventFrame) {
        self.recorder.on_event(e);
        self.out.events.push(*e);
    }
    fn on_coeff(&mut self, u: &CoeffUpdate) {
        self.recorder.on_coeff(u);
        self.out.coeff.push(*u);
    }
    fn on_est(&mut self, e: &EstFrame) {
        self.out.est.push(*e);
    }
    fn on_comp(&mut self, c: &CompFrame) {
        self.out.comp.push(*c);
    }
}

fn attached<T: serde::de::DeserializeOwned>(log: &FlightLog, name: &str) -> Result<T, NotReplayable> {
    let bytes = log
        .attachment(name)
        .ok_or_else(|| NotReplayable(format!("{}: no {name} attachment (not a log of `supervisor run --record`)", log.path().display())))?;
    serde_json::from_slice(&bytes).map_err(|e| NotReplayable(format!("{}: attachment {name}: {e}", log.path().display())))
}

/// The comparison of one stream: the first place where the replay gave out something else.
fn first_difference<T: LogFrame + PartialEq>(
    stream: &str,
    replayed: &[T],
    recorded: &[T],
    same: impl Fn(&T, &T) -> bool,
) -> Option<FirstDifference> {
    let seq = |f: &T| f.log_sequence();
    if let Some(i) = replayed.iter().zip(recorded).position(|(a, b)| !same(a, b)) {
        return Some(FirstDifference {
            stream: stream.into(),
            seq: seq(&recorded[i]),
            detail: format!("message {i} of /hexad/{stream} (seq {}) differs from the replay's", seq(&recorded[i])),
        });
    }
    let n = replayed.len().min(recorded.len());
    (replayed.len() != recorded.len()).then(|| FirstDifference {
        stream: stream.into(),
        seq: replayed.get(n).or(recorded.get(n)).map_or(0, seq),
        detail: format!("{} messages replayed, {} recorded", replayed.len(), recorded.len()),
    })
}

/// A correction as it acts: where it takes effect and what it sets (its watermark and
/// emission time say when the calibrator sent it, which a replay need not repeat).
fn same_update(a: &CoeffUpdate, b: &CoeffUpdate) -> bool {
    (a.effective_seq, a.version, a.sensors, a.condemn, a.dc0_mps2, a.dc1, a.dc2_per_mps2)
        == (b.effective_seq, b.version, b.sensors, b.condemn, b.dc0_mps2, b.dc1, b.dc2_per_mps2)
}

fn corrections(all: &[CoeffUpdate]) -> Vec<CoeffUpdate> {
    all.iter().filter(|u| u.is_decision()).copied().collect()
}

/// Re-flies `log_path` from `from`; the report (with `replay_of` and `first_difference`)
/// and, when `out` is given, `out/replay.mcap`.
pub fn replay(log_path: &Path, from: From, calibration: Calibration, out: Option<&Path>) -> Result<Report, NotReplayable> {
    let log = FlightLog::open(log_path).map_err(|e| NotReplayable(e.0))?;
    let mut scenario: Scenario = attached(&log, SCENARIO_ATTACHMENT)?;
    let ground: GroundCalibration = attached(&log, GROUND_ATTACHMENT)?;
    // The ground calibration travels in the log: the scenario's path to it is not needed.
    scenario.ground_calibration = None;
    // So does the sensor data: a flight fed from a log is replayed without that log.
    let alignment = scenario.source.alignment;
    scenario.source = Default::default();
    let mut plan = FlightPlan::new(scenario, None, icd::run::Pace::Fast).map_err(|e| {
        NotReplayable(format!(
            "{}: the recorded scenario: {}",
            log_path.display(),
            e.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")
        ))
    })?;
    plan.run.ground = ground;
    // The plan aligned to the profile's pad (which no ground calibration moves); a log
    // source's own alignment is the recorded flight's.
    if let Some(given) = alignment {
        plan.run.alignment = given;
    }
    let run = &plan.run;
    let streams = log.streams().map_err(|e| NotReplayable(e.0))?;
    let recorded =
        Recorded { raw: streams.raw.clone(), comp: streams.comp.clone(), est: streams.est.clone(), coeff: streams.coeff.clone() };
    let (truth, nav) = (&streams.truth, &streams.nav);
    let needed = match from {
        From::Raw => recorded.raw.len(),
        From::Comp => recorded.comp.len(),
        From::Est => recorded.est.len(),
    };
    if needed == 0 {
        return Err(NotReplayable(format!("{}: no frame on the stream to replay from", log_path.display())));
    }
    let mut sink = Sink { recorder: FlightRecorder::new(run, plan.injection_s), out: Outputs::default() };
    truth.iter().for_each(|t| sink.recorder.on_truth(t));
    let started = std::time::Instant::now();
    lockstep::replay::replay(run, from, calibration, &recorded, &mut sink);
    tracing::info!(frames = sink.out.nav.len(), wall_s = started.elapsed().as_secs_f64(), "replayed");
    let o = &sink.out;
    let mut differences = Vec::new();
    if from == From::Raw {
        differences.extend(first_difference("comp", &o.comp, &recorded.comp, |a, b| a == b));
    }
    if from != From::Est {
        differences.extend(first_difference("est", &o.est, &recorded.est, |a, b| a == b));
    }
    if calibration == Calibration::Rerun {
        differences.extend(first_difference("coeff", &corrections(&o.coeff), &corrections(&recorded.coeff), same_update));
    }
    differences.extend(first_difference("nav", &o.nav, nav, |a, b| a == b));
    // The earliest in the flight; at one seq, the stream furthest upstream (pushed first).
    let first = differences.into_iter().min_by_key(|d| d.seq);
    if let Some(dir) = out {
        write_log(&dir.join("replay.mcap"), &plan, &streams, &sink.out)?;
    }
    let note = format!(
        "replay of {} from {}, calibrator {}",
        log_path.display(),
        match from {
            From::Raw => "raw",
            From::Comp => "comp",
            From::Est => "est",
        },
        match calibration {
            Calibration::Rerun => "re-run",
            Calibration::Recorded => "as recorded",
        }
    );
    let mut report = sink.recorder.report(&[], "replay (lockstep)", vec![note]);
    report.replay_of = Some(log_path.display().to_string());
    report.first_difference = Some(first);
    Ok(report)
}

/// The recorded streams under `/hexad/…` and the replayed under `/replay/…`, in one file.
fn write_log(path: &Path, plan: &FlightPlan, recorded: &flight_log::Streams, o: &Outputs) -> Result<(), NotReplayable> {
    let fail = |e: flight_log::LogError| NotReplayable(e.0);
    let mut w = LogWriter::create_with_prefixes(path, &meta_of(&plan.run), &["/hexad", "/replay"]).map_err(fail)?;
    let r = recorded;
    r.raw.iter().try_for_each(|f| w.write_under(0, f)).map_err(fail)?;
    r.truth.iter().try_for_each(|f| w.write_under(0, f)).map_err(fail)?;
    r.comp.iter().try_for_each(|f| w.write_under(0, f)).map_err(fail)?;
    r.est.iter().try_for_each(|f| w.write_under(0, f)).map_err(fail)?;
    r.nav.iter().try_for_each(|f| w.write_under(0, f)).map_err(fail)?;
    r.coeff.iter().try_for_each(|f| w.write_under(0, f)).map_err(fail)?;
    r.events.iter().try_for_each(|f| w.write_under(0, f)).map_err(fail)?;
    o.comp.iter().try_for_each(|f| w.write_under(1, f)).map_err(fail)?;
    o.est.iter().try_for_each(|f| w.write_under(1, f)).map_err(fail)?;
    o.nav.iter().try_for_each(|f| w.write_under(1, f)).map_err(fail)?;
    o.coeff.iter().try_for_each(|f| w.write_under(1, f)).map_err(fail)?;
    o.events.iter().try_for_each(|f| w.write_under(1, f)).map_err(fail)?;
    w.finish().map_err(fail)?;
    Ok(())
}

/// The default output folder of a replay.
pub fn default_out(log_path: &Path) -> PathBuf {
    log_path.parent().map_or_else(|| PathBuf::from("replay"), |p| p.join("replay"))
}
