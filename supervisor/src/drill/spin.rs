//! The `spin-<stage>-rt` drills (issue 14 point 6): under `--rt strict` a stage's thread
//! spins without end at its SCHED_FIFO priority — a runaway loop, the worst a real-time
//! stage can do. On two cores it holds the stages' core: every stage beside it at its
//! priority or below is starved and falls silent with it. The supervisor, SCHED_OTHER on
//! its own core, must stay responsive, tell the spinner from the starved by the CPU each
//! used while silent, kill and restart it alone, and lose no frame.

use super::{Outcome, realtime_scenario};
use crate::graph::GraphOptions;
use crate::plan::FlightPlan;
use icd::rt::RtProfile;
use icd::run::Pace;
use icd::scenario::Scenario;
use icd::stage::Stage;
use serde_json::json;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How often the responsiveness probe on the supervisor's core wakes.
const PROBE_PERIOD: Duration = Duration::from_millis(10);
/// Most the probe may wake late for the supervisor to count as responsive: this machine's
/// worst wake-up is 5–7 ms (cyclictest); a supervisor sharing a core with the spinner would
/// get only the kernel's non-real-time share, 50 ms of each second, and wake up to 950 ms
/// late.
pub const MAX_SUPERVISOR_LATE_MS: f64 = 100.0;

/// A thread beside the supervisor's loop, on its core, that wakes every [`PROBE_PERIOD`]
/// and keeps its worst lateness: what a spinning stage did to the supervisor's process.
struct Probe {
    stop: Arc<AtomicBool>,
    worst_late_us: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Probe {
    /// On `cpus` (where the supervisor's loop runs).
    fn start(cpus: Vec<usize>) -> Probe {
        let stop = Arc::new(AtomicBool::new(false));
        let worst_late_us = Arc::new(AtomicU64::new(0));
        let (s, w) = (stop.clone(), worst_late_us.clone());
        let thread = std::thread::spawn(move || {
            if let Err(e) = bus::rt::set_cpus(&cpus) {
                tracing::warn!("the responsiveness probe could not be placed on {cpus:?}: {e}");
            }
            while !s.load(Ordering::Relaxed) {
                let due = Instant::now() + PROBE_PERIOD;
                std::thread::sleep(PROBE_PERIOD);
                let late = Instant::now().saturating_duration_since(due).as_micros() as u64;
                w.fetch_max(late, Ordering::Relaxed);
            }
        });
        Probe { stop, worst_late_us, thread: Some(thread) }
    }

    fn finish(mut self) -> f64 {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.worst_late_us.load(Ordering::Relaxed) as f64 / 1e3
    }
}

pub(super) fn spin_drill(name: &str, stage: Stage, opts: &GraphOptions) -> Outcome {
    let missing = crate::target::missing_for_strict();
    if !missing.is_empty() {
        return Err(format!("needs --rt strict: cannot have {}", missing.join(", ")));
    }
    let text = realtime_scenario(name, stage, "spin");
    let s = Scenario::parse(&text, "drill").map_err(|e| super::one_line(&e))?;
    let plan = FlightPlan::new(s, None, Pace::Realtime).map_err(|e| super::one_line(&e))?;
    // The probe on the core `--rt strict` gives the supervisor.
    let probe = Probe::start(icd::rt::placement(Stage::Supervisor, &bus::rt::usable_cores()).cpus);
    let flown = crate::target::fly_with_rt(plan, opts, RtProfile::Strict);
    let supervisor_late_ms = probe.finish();
    let r = flown?;
    let lost = r.frames.emitted.saturating_sub(r.frames.navigated);
    let restarted: Vec<&str> = r.restarts.iter().map(|x| x.process.as_str()).collect();
    let first = r.restarts.first();
    let found_spinning = first.is_some_and(|x| x.cause.contains("spinning"));
    let passed = restarted == [stage.name()]
        && found_spinning
        && lost == 0
        && r.frames.dropped == 0
        && r.completed
        && supervisor_late_ms < MAX_SUPERVISOR_LATE_MS;
    let evidence = json!({
        "scenario": text,
        "pace": "realtime",
        "rt": "strict",
        "restarts": restarted,
        "cause": first.map(|x| x.cause.clone()),
        "detection_ms": first.and_then(|x| x.detection_ms),
        "restart_ms": first.map(|x| x.restart_ms),
        "frames_late_in_outage": first.map(|x| x.frames_late),
        "frames_lost": lost,
        "frames_dropped": r.frames.dropped,
        "supervisor_worst_wake_up_late_ms": supervisor_late_ms,
        "target": r.target,
    });
    let summary = format!(
        "restarted {restarted:?} ({}), detected in {} ms; supervisor's worst wake-up {supervisor_late_ms:.1} ms late; {lost} lost",
        first.map_or("no restart".to_string(), |x| x.cause.clone()),
        first.and_then(|x| x.detection_ms).map_or("?".into(), |d| format!("{d:.0}")),
    );
    Ok((passed, evidence, summary))
}
