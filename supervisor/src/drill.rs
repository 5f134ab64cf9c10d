//! `supervisor drill`: fault-injection drills, each a flight (or an action around one)
//! with a verdict and its evidence. Process drills are scenario files with a
//! `[[process_fault]]` (DESIGN §7), so users write their own the same way.
//!
//! The catalogue: SIGKILL, SIGSTOP and slow-down of each of the five stages early, mid and
//! late in a GTO ascent with a 10 mg fault; two sensor faults at once; a fault beyond the
//! isolation limit; a sensor that goes dead, then one that sticks; the supervisor itself
//! killed, hung and gone for good (`supervisor_death`); a second process publishing on a
//! stage's service; and in realtime pace, each stage killed (its outage counted and bridged)
//! and slowed (named), and under `--rt strict` each made to spin at its priority (`spin`).

use crate::graph::{self, GraphOptions};
use crate::plan::{FlightPlan, runs_root};
use crate::report::Report;
use icd::run::Pace;
use icd::scenario::Scenario;
use icd::stage::Stage;
use serde_json::{Value, json};
use std::path::Path;
use std::time::{Duration, Instant};

mod spin;
mod supervisor_death;

/// The flight every process drill disturbs (the default scenario's, the paper's table 1).
const BASE: &str = "profile = \"gto\"\n[[fault]]\nsensor = 3\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n";

/// Flight times of the early, mid and late process faults (s).
const WHEN: [(&str, f64); 3] = [("early", 50.0), ("mid", 400.0), ("late", 1100.0)];

/// The realtime drills' flight: short, on the pad (its wall time is its flight time).
const REALTIME_BASE: &str = "profile = \"static\"\nduration_s = 4.0\nrate_hz = 400\n";
/// When the realtime drills' process fault comes (s).
const REALTIME_AT_S: f64 = 1.5;

/// Most a process drill may move the injection apogee from the undisturbed flight's (km).
pub const MAX_APOGEE_SHIFT_KM: f64 = 1.0;

#[derive(Debug, Clone, PartialEq)]
pub enum DrillKind {
    /// A scenario with one process fault.
    Process { stage: Stage, action: &'static str, at_s: f64 },
    /// A short flight in realtime pace with one process fault: a kill's outage is counted
    /// (outputs late) and bridged (none lost); a slow-down is noticed and its stage named.
    Realtime { stage: Stage, action: &'static str },
    /// Under `--rt strict`, a stage's thread spinning at its SCHED_FIFO priority: found by
    /// the CPU it uses while silent, killed and restarted alone; the supervisor responsive.
    Spin { stage: Stage },
    /// A stage killed four times within the restart window: past the intensity, it goes on
    /// in its degraded mode (the calibrator dropped, or the weigher on plain LSE).
    KeepsDying { stage: Stage },
    /// 250 µg and 400 µg on two adjacent sensors: the right two corrected.
    TwoSensorFaults,
    /// A 100 mg bias: beyond the calibrator's isolation limit (50 mg), so isolated.
    BeyondIsolationLimit,
    /// Sensor 5 dead from 200 s, sensor 2 stuck from 600 s: both out, the flight on four.
    DeadThenStuck,
    /// The supervisor SIGKILLed mid-flight with `--state` and started again: the flight goes
    /// on to its end, nothing lost, the undisturbed navigation.
    SupervisorKilled { pace: Pace },
    /// The supervisor SIGSTOPped under a watchdog: the pings stop, it is killed once the
    /// watchdog expires and started again; the flight goes on.
    SupervisorHung,
    /// The supervisor SIGKILLed with no supervisor back: the stages stop after the grace
    /// period; the next start is a new flight and cleans up.
    SupervisorGone,
    /// The supervisor SIGKILLed without `--state`: no stage outlives it, the next run is clean.
    SupervisorKilledStateless,
    /// A second process tries to publish raw frames: refused.
    SecondPublisher,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Drill {
    pub name: String,
    pub kind: DrillKind,
}

/// Every built-in drill, in the order they run.
pub fn catalogue() -> Vec<Drill> {
    let mut out = Vec::new();
    for stage in [Stage::Compensator, Stage::FdiWeigher, Stage::Calibrator, Stage::Navigator, Stage::SensorEmulator] {
        for action in ["kill", "hang", "slow"] {
            for (when, at_s) in WHEN {
                out.push(Drill { name: format!("{action}-{}-{when}", stage.name()), kind: DrillKind::Process { stage, action, at_s } });
            }
        }
    }
    for stage in [Stage::Compensator, Stage::FdiWeigher, Stage::Calibrator, Stage::Navigator, Stage::SensorEmulator] {
        for action in ["kill", "slow"] {
            out.push(Drill { name: format!("{action}-{}-realtime", stage.name()), kind: DrillKind::Realtime { stage, action } });
        }
    }
    for stage in [Stage::Compensator, Stage::FdiWeigher, Stage::Calibrator, Stage::Navigator, Stage::SensorEmulator] {
        out.push(Drill { name: format!("spin-{}-rt", stage.name()), kind: DrillKind::Spin { stage } });
    }
    for (name, kind) in [
        ("calibrator-keeps-dying", DrillKind::KeepsDying { stage: Stage::Calibrator }),
        ("fdi-weigher-keeps-dying", DrillKind::KeepsDying { stage: Stage::FdiWeigher }),
        ("two-sensor-faults", DrillKind::TwoSensorFaults),
        ("beyond-isolation-limit", DrillKind::BeyondIsolationLimit),
        ("dead-then-stuck", DrillKind::DeadThenStuck),
        ("supervisor-killed", DrillKind::SupervisorKilled { pace: Pace::Fast }),
        ("supervisor-killed-realtime", DrillKind::SupervisorKilled { pace: Pace::Realtime }),
        ("supervisor-hung", DrillKind::SupervisorHung),
        ("supervisor-gone", DrillKind::SupervisorGone),
        ("supervisor-killed-stateless", DrillKind::SupervisorKilledStateless),
        ("second-publisher", DrillKind::SecondPublisher),
    ] {
        out.push(Drill { name: name.into(), kind });
    }
    out
}

/// The base flight without a process fault: what process drills are measured against.
pub fn undisturbed_scenario() -> String {
    format!("name = \"undisturbed\"\n{BASE}")
}

/// A user's drill: a scenario file with process faults. It passes when every kill and hang
/// was followed by a restart of that stage, nothing else restarted, and no frame was lost.
pub fn run_scenario(file: &str, s: Scenario, pace: Pace, opts: &GraphOptions) -> Verdict {
    let expected: Vec<&str> =
        s.process_faults.iter().filter(|p| p.action != icd::scenario::ProcessAction::Slow).map(|p| p.process.as_str()).collect();
    let outcome = FlightPlan::new(s.clone(), None, pace)
        .map_err(|e| one_line(&e))
        .and_then(|plan| graph::fly(&plan, opts).map_err(|e| e.to_string()));
    match outcome {
        Ok(r) => {
            let mut got: Vec<&str> = r.restarts.iter().map(|x| x.process.as_str()).collect();
            let mut want = expected.clone();
            got.sort();
            want.sort();
            let lost = r.frames.emitted.saturating_sub(r.frames.navigated);
            let passed = got == want && lost == 0 && r.frames.dropped == 0;
            let evidence = json!({ "scenario": file, "pace": r.pace, "restarts": r.restarts.iter().map(|x| json!({"process": x.process,
                "cause": x.cause, "detection_ms": x.detection_ms, "restart_ms": x.restart_ms, "resumed_seq": x.resumed_seq,
                "frames_late": x.frames_late, "latest_late_ms": x.latest_late_ms})).collect::<Vec<_>>(),
                "slow_stages": r.slow_stages, "frames_lost": lost, "apogee_error_km": apogee_km(&r) });
            Verdict {
                name: file.into(),
                passed,
                evidence,
                summary: format!("restarted {got:?} (expected {want:?}), {lost} frames lost, apogee {:+.2} km", apogee_km(&r)),
            }
        }
        Err(e) => Verdict { name: file.into(), passed: false, evidence: json!({ "error": e }), summary: format!("error: {e}") },
    }
}

/// The scenario text of a process drill (what a user would write).
pub fn process_scenario(name: &str, stage: Stage, action: &str, at_s: f64) -> String {
    format!("name = \"{name}\"\n{BASE}[[process_fault]]\nprocess = \"{}\"\nat_s = {at_s}\naction = \"{action}\"\n", stage.name())
}

/// A drill's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub name: String,
    pub passed: bool,
    pub evidence: Value,
    /// One line for the summary table.
    pub summary: String,
}

impl Verdict {
    pub fn json(&self) -> Value {
        json!({ "name": self.name, "passed": self.passed, "evidence": self.evidence })
    }
}

/// Input errors as one line (a drill's evidence).
fn one_line(errors: &[icd::scenario::InputError]) -> String {
    errors.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ")
}

fn fly(text: &str, opts: &GraphOptions) -> Result<Report, String> {
    fly_at(text, Pace::Fast, opts)
}

fn fly_at(text: &str, pace: Pace, opts: &GraphOptions) -> Result<Report, String> {
    let s = Scenario::parse(text, "drill").map_err(|e| one_line(&e))?;
    let plan = FlightPlan::new(s, None, pace).map_err(|e| one_line(&e))?;
    graph::fly(&plan, opts).map_err(|e| e.to_string())
}

fn apogee_km(r: &Report) -> f64 {
    r.injection.as_ref().map_or(f64::NAN, |i| i.error.apogee_km)
}

/// Runs the drills; `undisturbed_apogee_km` is the error of the base flight without faults
/// of processes (flown once by the caller).
pub fn run(drill: &Drill, opts: &GraphOptions, undisturbed_apogee_km: f64) -> Verdict {
    let outcome = match &drill.kind {
        DrillKind::Process { stage, action, at_s } => process_drill(drill, *stage, action, *at_s, opts, undisturbed_apogee_km),
        DrillKind::Realtime { stage, action } => realtime_drill(&drill.name, *stage, action, opts),
        DrillKind::Spin { stage } => spin::spin_drill(&drill.name, *stage, opts),
        DrillKind::KeepsDying { stage } => keeps_dying(&drill.name, *stage, opts, undisturbed_apogee_km),
        DrillKind::TwoSensorFaults => two_sensor_faults(opts),
        DrillKind::BeyondIsolationLimit => beyond_isolation_limit(opts),
        DrillKind::DeadThenStuck => dead_then_stuck(opts),
        DrillKind::SupervisorKilled { pace } => supervisor_death::killed(&drill.name, *pace, opts),
        DrillKind::SupervisorHung => supervisor_death::hung(&drill.name, opts),
        DrillKind::SupervisorGone => supervisor_death::gone(&drill.name, opts),
        DrillKind::SupervisorKilledStateless => supervisor_death::killed_stateless(opts),
        DrillKind::SecondPublisher => second_publisher(opts),
    };
    match outcome {
        Ok((passed, evidence, summary)) => Verdict { name: drill.name.clone(), passed, evidence, summary },
        Err(e) => Verdict { name: drill.name.clone(), passed: false, evidence: json!({ "error": e }), summary: format!("error: {e}") },
    }
}

type Outcome = Result<(bool, Value, String), String>;

fn process_drill(drill: &Drill, stage: Stage, action: &str, at_s: f64, opts: &GraphOptions, undisturbed: f64) -> Outcome {
    let r = fly(&process_scenario(&drill.name, stage, action, at_s), opts)?;
    let restarts: Vec<_> = r.restarts.iter().filter(|x| x.process == stage.name()).collect();
    let others = r.restarts.len() - restarts.len();
    let apogee = apogee_km(&r);
    let shift = (apogee - undisturbed).abs();
    let lost = r.frames.emitted.saturating_sub(r.frames.navigated);
    let expected_restarts = if action == "slow" { 0 } else { 1 };
    let passed = restarts.len() == expected_restarts && others == 0 && r.frames.dropped == 0 && lost == 0 && shift < MAX_APOGEE_SHIFT_KM;
    let first = restarts.first();
    let evidence = json!({
        "scenario": process_scenario(&drill.name, stage, action, at_s),
        "restarts": restarts.len(),
        "other_restarts": others,
        "cause": first.map(|x| x.cause.clone()),
        "detection_ms": first.and_then(|x| x.detection_ms),
        "restart_ms": first.map(|x| x.restart_ms),
        "resumed_seq": first.map(|x| x.resumed_seq),
        "frames_lost": lost,
        "frames_dropped": r.frames.dropped,
        "apogee_error_km": apogee,
        "undisturbed_apogee_error_km": undisturbed,
        "wall_s": r.wall_s,
    });
    let summary = match first {
        Some(x) => format!(
            "detected in {} ms, restarted in {:.0} ms at frame {}, {lost} frames lost, apogee {apogee:+.2} km ({:+.3} vs undisturbed)",
            x.detection_ms.map_or("?".into(), |d| format!("{d:.0}")),
            x.restart_ms,
            x.resumed_seq,
            apogee - undisturbed
        ),
        None => format!(
            "no restart, {lost} frames lost, apogee {apogee:+.2} km ({:+.3} vs undisturbed), {:.2} s wall",
            apogee - undisturbed,
            r.wall_s
        ),
    };
    Ok((passed, evidence, summary))
}

/// The scenario text of a realtime drill.
pub fn realtime_scenario(name: &str, stage: Stage, action: &str) -> String {
    format!(
        "name = \"{name}\"\n{REALTIME_BASE}[[process_fault]]\nprocess = \"{}\"\nat_s = {REALTIME_AT_S}\naction = \"{action}\"\n",
        stage.name()
    )
}

/// Realtime pace: a killed stage is restarted and its outage's outputs are counted late,
/// none lost; a slowed one is named (and no other), nothing restarted, none lost.
fn realtime_drill(name: &str, stage: Stage, action: &str, opts: &GraphOptions) -> Outcome {
    let text = realtime_scenario(name, stage, action);
    let r = fly_at(&text, Pace::Realtime, opts)?;
    let lost = r.frames.emitted.saturating_sub(r.frames.navigated);
    let restarted: Vec<&str> = r.restarts.iter().map(|x| x.process.as_str()).collect();
    let slow: Vec<&str> = r.slow_stages.iter().map(|x| x.process.as_str()).collect();
    let first = r.restarts.first();
    let passed = lost == 0
        && r.frames.dropped == 0
        && if action == "kill" { restarted == [stage.name()] } else { restarted.is_empty() && slow == [stage.name()] };
    let evidence = json!({
        "scenario": text,
        "pace": "realtime",
        "restarts": restarted,
        "detection_ms": first.and_then(|x| x.detection_ms).or(r.slow_stages.first().and_then(|x| x.detection_ms)),
        "restart_ms": first.map(|x| x.restart_ms),
        "frames_late_in_outage": first.map(|x| x.frames_late),
        "latest_late_ms": first.map(|x| x.latest_late_ms),
        "slow_stages": r.slow_stages,
        "frames_late": r.frames_late,
        "frames_lost": lost,
        "frames_dropped": r.frames.dropped,
        "deadline_misses": r.deadline_misses,
        "latency_us": r.latency_us,
    });
    let summary = match (action, first, r.slow_stages.first()) {
        ("kill", Some(x), _) => format!(
            "detected in {} ms, restarted in {:.0} ms; outage: {} outputs late (latest {:.0} ms), {lost} lost",
            x.detection_ms.map_or("?".into(), |d| format!("{d:.0}")),
            x.restart_ms,
            x.frames_late,
            x.latest_late_ms
        ),
        (_, _, Some(s)) => format!(
            "named slow: {slow:?}, {} ms after the slow-down ({}); {} outputs late, {lost} lost, restarts {restarted:?}",
            s.detection_ms.map_or("?".into(), |d| format!("{d:.0}")),
            s.sign,
            r.frames_late
        ),
        _ => format!("restarts {restarted:?}, slow stages {slow:?}, {lost} frames lost"),
    };
    Ok((passed, evidence, summary))
}

/// Most a degraded flight may move the apogee from the undisturbed one's (km): the
/// corrections made before stay, nothing new is learnt.
pub const MAX_DEGRADED_SHIFT_KM: f64 = 5.0;

fn keeps_dying(name: &str, stage: Stage, opts: &GraphOptions, undisturbed: f64) -> Outcome {
    let mut text = format!("name = \"{name}\"\n{BASE}");
    for at_s in [200.0, 300.0, 400.0, 500.0] {
        text += &format!("[[process_fault]]\nprocess = \"{}\"\nat_s = {at_s}\naction = \"kill\"\n", stage.name());
    }
    let r = fly(&text, opts)?;
    let modes: Vec<&str> = r.restarts.iter().map(|x| x.mode.as_str()).collect();
    let degraded = modes.last().is_some_and(|m| m.starts_with("degraded"));
    let lost = r.frames.emitted.saturating_sub(r.frames.navigated);
    let apogee = apogee_km(&r);
    let shift = (apogee - undisturbed).abs();
    let passed = modes.len() == 4 && modes[..3].iter().all(|m| *m == "normal") && degraded && lost == 0 && shift < MAX_DEGRADED_SHIFT_KM;
    Ok((
        passed,
        json!({ "scenario": text, "restarts": modes, "frames_lost": lost, "apogee_error_km": apogee, "undisturbed_apogee_error_km": undisturbed }),
        format!(
            "restarts {:?}, then {}; {lost} frames lost, apogee {apogee:+.2} km ({:+.2} vs undisturbed)",
            &modes[..modes.len().min(3)],
            modes.last().unwrap_or(&"none"),
            apogee - undisturbed
        ),
    ))
}

fn corrected(r: &Report) -> Vec<u32> {
    r.sensors.iter().filter(|s| s.c0_est_mps2.abs() > 0.1 * icd::MG_MPS2).map(|s| s.id).collect()
}

fn isolated(r: &Report) -> Vec<u32> {
    r.sensors.iter().filter(|s| s.isolated).map(|s| s.id).collect()
}

/// Two small faults (table 5's 250 µg + 400 µg): on an opposite pair, separable from every
/// rival explanation, both are corrected; on the paper's adjacent pair, which has a twin
/// within the noise (issue 12), the graph says it is ambiguous, naming the true pair, and
/// corrects no healthy sensor.
fn two_sensor_faults(opts: &GraphOptions) -> Outcome {
    let pair = |j: u32, k: u32| {
        format!(
            "name = \"two-sensor-faults\"\nprofile = \"gto\"\n[[fault]]\nsensor = {j}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 0.25\n\
             [[fault]]\nsensor = {k}\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 0.4\n"
        )
    };
    let opposite = fly(&pair(1, 4), opts)?;
    let c = corrected(&opposite);
    let apogee = apogee_km(&opposite);
    let adjacent = fly(&pair(1, 2), opts)?;
    let held = corrected(&adjacent);
    let said = adjacent.events.iter().any(|e| e.kind == "ambiguous" && e.detail.contains("1+2"));
    let passed = c == [1, 4] && apogee.abs() < 10.0 && said && held.iter().all(|s| *s == 1 || *s == 2);
    Ok((
        passed,
        json!({ "corrected": c, "apogee_error_km": apogee, "adjacent_said_ambiguous": said, "adjacent_corrected": held }),
        format!("opposite pair: corrected sensors {c:?}, apogee {apogee:+.2} km; adjacent pair said ambiguous: {said}, corrected {held:?}"),
    ))
}

fn beyond_isolation_limit(opts: &GraphOptions) -> Outcome {
    let text = "name = \"beyond-isolation-limit\"\nprofile = \"gto\"\n[[fault]]\nsensor = 4\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 100.0\n";
    let r = fly(text, opts)?;
    let iso = isolated(&r);
    let condemned = r.coefficient_updates.iter().any(|u| u.condemned.contains(&4));
    let apogee = apogee_km(&r);
    let passed = iso == [4] && condemned && c0_untouched(&r, 4) && apogee.abs() < 10.0;
    Ok((
        passed,
        json!({ "isolated": iso, "condemned_by_calibrator": condemned, "apogee_error_km": apogee }),
        format!("isolated {iso:?} (condemned: {condemned}), apogee {apogee:+.2} km"),
    ))
}

/// A condemned sensor gets no correction.
fn c0_untouched(r: &Report, id: u32) -> bool {
    r.sensors.iter().find(|s| s.id == id).is_some_and(|s| s.c0_est_mps2 == 0.0)
}

fn dead_then_stuck(opts: &GraphOptions) -> Outcome {
    let text = "name = \"dead-then-stuck\"\nprofile = \"gto\"\n[[fault]]\nsensor = 5\nkind = \"dead\"\nstart_s = 200.0\n\
        [[fault]]\nsensor = 2\nkind = \"stuck\"\nstart_s = 600.0\n";
    let r = fly(text, opts)?;
    let iso = isolated(&r);
    let apogee = apogee_km(&r);
    let passed = iso == [2, 5] && r.frames.dropped == 0 && apogee.abs() < 20.0;
    Ok((passed, json!({ "isolated": iso, "apogee_error_km": apogee }), format!("isolated {iso:?}, flew on four, apogee {apogee:+.2} km")))
}

/// Processes whose command line mentions `needle` (a run id: its stages).
pub fn processes_mentioning(needle: &str) -> Vec<i32> {
    let Ok(rd) = std::fs::read_dir("/proc") else { return Vec::new() };
    rd.flatten()
        .filter_map(|e| {
            let pid = e.file_name().to_string_lossy().parse::<i32>().ok()?;
            let cmdline = std::fs::read(e.path().join("cmdline")).ok()?;
            String::from_utf8_lossy(&cmdline).contains(needle).then_some(pid)
        })
        .collect()
}

fn second_publisher(opts: &GraphOptions) -> Outcome {
    let text = "name = \"second-publisher\"\nprofile = \"static\"\nduration_s = 20.0\n";
    let s = Scenario::parse(text, "drill").map_err(|e| one_line(&e))?;
    let plan = FlightPlan::new(s, None, Pace::Realtime).map_err(|e| one_line(&e))?;
    let (run_id, run_dir) = (plan.run.run_id.clone(), plan.run.run_dir.clone());
    let opts = opts.clone();
    let flight = std::thread::spawn(move || graph::fly(&plan, &opts));
    // Once the graph flies, an intruder opens the run and tries to publish raw frames.
    let started = Instant::now();
    while processes_mentioning(&run_id).len() < 5 || started.elapsed() < Duration::from_millis(500) {
        if started.elapsed() > Duration::from_secs(15) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let up = processes_mentioning(&run_id).len() >= 5;
    let attempt =
        bus::Bus::open(&run_id, &run_dir, "intruder").and_then(|b| b.outbox::<icd::frames::RawFrame>(&icd::services::RAW, 1).map(|_| ()));
    // Refused for the reason that matters — the stream's one publisher slot is taken — not
    // for any error (a graph that never came up, a service not found, a timeout).
    let reason = attempt.err().map(|e| e.0).unwrap_or_else(|| "accepted".into());
    let refused = up && reason.contains("ExceedsMaxSupportedPublishers");
    bus::signals::request_termination();
    let result = flight.join().map_err(|_| "the flight thread panicked".to_string())?;
    bus::signals::clear_termination();
    let flew = matches!(result, Err(graph::FlightError::Interrupted(_)) | Ok(_));
    let clean = graph::leftover_shm_files(&run_id).is_empty() && !Path::new(&runs_root().join(&run_id)).exists();
    Ok((
        refused && flew && clean,
        json!({ "graph_up": up, "refused": refused, "reason": reason, "left_clean": clean }),
        format!("second publisher on raw refused: {refused} ({})", reason.lines().next().unwrap_or_default()),
    ))
}
