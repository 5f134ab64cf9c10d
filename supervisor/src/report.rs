//! `report.json` exactly as DESIGN §7 fixes it (fields may be added, never renamed or
//! dropped), and its human forms: the paper-style table and `report.md`.

use serde::Serialize;

pub const SCHEMA: &str = "hexad.report.v1";

/// Event kinds the supervisor raises itself (the stages raise `icd::frames::EventKind`):
/// `restart` and `deadline_miss` as DESIGN §7 names them, and hexad's additions.
pub const SUPERVISOR_EVENT_KINDS: [&str; 5] = ["restart", "deadline_miss", "slow_stage", "foreign_port", "events_lost"];

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Frames {
    pub emitted: u64,
    pub navigated: u64,
    pub dropped: u64,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Elements {
    pub apogee_km: f64,
    pub perigee_km: f64,
    pub inclination_deg: f64,
    pub r_eci_m: [f64; 3],
    pub v_eci_mps: [f64; 3],
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct InjectionError {
    pub apogee_km: f64,
    pub perigee_km: f64,
    pub inclination_deg: f64,
    pub position_m: f64,
    pub velocity_mps: f64,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Injection {
    pub t_s: f64,
    pub truth: Elements,
    pub ins: Elements,
    pub error: InjectionError,
}

/// The navigation's own state at its last output (hexad addition): what a flight without
/// truth still tells, and what two flights of the same samples are compared by.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct FinalNav {
    pub seq: u64,
    pub t_s: f64,
    /// Above the equatorial radius (a sphere of `icd::earth::RE_M`).
    pub altitude_km: f64,
    pub speed_mps: f64,
    pub elements: Elements,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct NavError {
    pub position_m: f64,
    pub velocity_mps: f64,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct SensorReport {
    pub id: u32,
    pub weight: f64,
    pub isolated: bool,
    /// The true coefficient errors: null in a flight without truth.
    pub c0_true_mps2: Option<f64>,
    pub c0_est_mps2: f64,
    pub c1_true: Option<f64>,
    pub c1_est: f64,
    pub c2_true_per_mps2: Option<f64>,
    pub c2_est_per_mps2: f64,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Event {
    pub t_s: f64,
    pub kind: String,
    pub sensor: Option<u32>,
    pub process: Option<String>,
    pub detail: String,
    /// Frame at which it happened (hexad addition).
    pub seq: u64,
}

impl Event {
    /// The report's order: by frame, then kind, then the process that raised it, then
    /// what it says. Total on purpose: stages raise events on their own threads or
    /// processes, so two of one frame and kind (the weigher's and the calibrator's
    /// `ambiguous`) reach the recorder in either order, and a report must not depend on it.
    pub fn report_order(a: &Event, b: &Event) -> std::cmp::Ordering {
        (a.seq, &a.kind, &a.process, a.sensor, &a.detail).cmp(&(b.seq, &b.kind, &b.process, b.sensor, &b.detail))
    }
}

/// A correction the calibrator decided (hexad addition): totals against the ground
/// calibration, for all six sensors.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct CoefficientUpdate {
    /// When it was decided (end of the frame it was fitted up to) and when it took effect.
    pub decided_t_s: f64,
    pub effective_t_s: f64,
    pub effective_seq: u64,
    pub version: u32,
    pub sensors: Vec<u32>,
    pub condemned: Vec<u32>,
    pub c0_mps2: [f64; 6],
    pub c1: [f64; 6],
    pub c2_per_mps2: [f64; 6],
}

/// The true coefficient errors (truth minus ground calibration, all six sensors) from a
/// time on (hexad addition): a point wherever they changed, at most every quarter second
/// while they change continuously (a drift) — what the estimates are plotted against.
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize, PartialEq)]
pub struct CoefficientTruth {
    pub t_s: f64,
    pub c0_mps2: [f64; 6],
    pub c1: [f64; 6],
}

/// A stage restart, with its evidence (hexad addition).
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct RestartReport {
    pub process: String,
    /// "exited (…)" or "hung: …".
    pub cause: String,
    /// From the injected fault (when the supervisor injected it) to its detection.
    pub detection_ms: Option<f64>,
    /// From detection to the restarted stage running again.
    pub restart_ms: f64,
    /// The frame the stage took up the flight at.
    pub resumed_seq: u64,
    /// "degraded: …" when the policy chose a degraded mode instead.
    pub mode: String,
    /// Realtime pace: navigation outputs of the outage that came later than a sample period
    /// after their sample was due (none is lost: the producers replay them), and the latest.
    pub frames_late: u64,
    pub latest_late_ms: f64,
}

/// A stage seen slow (realtime pace).
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct SlowReport {
    pub process: String,
    /// What showed it.
    pub sign: String,
    /// From the injected slow-down (when the supervisor injected it) to its detection.
    pub detection_ms: Option<f64>,
    /// Frames navigated when it was noticed.
    pub seq: u64,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct ProcessReport {
    pub name: String,
    pub restarts: u32,
    pub frames_in: u64,
    pub frames_out: u64,
    /// hexad addition: CPU use over the flight, % of one core (0: not measured).
    pub cpu_percent: f64,
}

#[derive(Debug, Clone, Copy, Serialize, PartialEq, Default, serde::Deserialize)]
pub struct Percentiles {
    pub p50: f64,
    pub p99: f64,
    pub p999: f64,
    pub max: f64,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Report {
    pub schema: String,
    pub scenario: String,
    pub profile: String,
    pub pace: String,
    pub seed: u64,
    pub in_flight_calibration: bool,
    pub weighted_lse: bool,
    /// Whether the flight flew to its end; a flight that ended early (stalled, stopped by
    /// the restart policy, interrupted, not launched) still reports what flew.
    pub completed: bool,
    /// Why it ended early (null when it completed).
    pub end_reason: Option<String>,
    pub frames: Frames,
    pub injection: Option<Injection>,
    /// Null when there is no truth of the last navigated frame (a flight without truth,
    /// or one that ended before it navigated).
    pub final_nav_error: Option<NavError>,
    /// Null when nothing was navigated.
    pub final_nav: Option<FinalNav>,
    pub sensors: Vec<SensorReport>,
    pub events: Vec<Event>,
    pub processes: Vec<ProcessReport>,
    pub latency_us: Percentiles,
    /// hexad additions: the calibrator's corrections in order.
    pub coefficient_updates: Vec<CoefficientUpdate>,
    /// hexad additions: the true coefficient errors they estimate.
    pub coefficient_truth: Vec<CoefficientTruth>,
    /// hexad additions: every stage restart, with its evidence.
    pub restarts: Vec<RestartReport>,
    /// hexad additions: stages seen slow (realtime pace).
    pub slow_stages: Vec<SlowReport>,
    /// hexad additions: realtime pace, navigation outputs later than a sample period after
    /// their sample was due.
    pub frames_late: u64,
    /// hexad additions: how the flight was flown and what it cost.
    pub transport: String,
    pub wall_s: f64,
    /// Navigation outputs per second from the first to the last (start-up left out).
    pub sustained_fps: f64,
    /// Realtime pace: the latest the emitter sent a sample after it was due (its timer).
    pub emitter_late_max_us: f64,
    /// The supervisor's own CPU use over the flight (graph), % of one core.
    pub supervisor_cpu_percent: f64,
    pub duration_s: f64,
    pub rate_hz: u32,
    pub deadline_misses: u64,
    /// FNV-1a digest of every navigation output bit, in seq order: equal digests mean
    /// bit-identical navigation.
    pub nav_digest: String,
    /// Notes on what this run did not do that the scenario asked for.
    pub notes: Vec<String>,
    /// What each process of the graph got from the kernel (DESIGN §12), read back from it;
    /// `None` for a flight not flown as a process graph.
    pub target: Option<Target>,
    /// `supervisor replay` (DESIGN §11): the flight log re-flown; absent from a flight's
    /// own report.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub replay_of: Option<String>,
    /// `supervisor replay`: null when every replayed stream is the recorded one, or the
    /// first stream and seq that differ; absent from a flight's own report.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub first_difference: Option<Option<FirstDifference>>,
    /// Where the sensor samples came from when not the emulator (DESIGN §11): the log, how
    /// many samples, whether it had truth, its gaps, repeated and reordered rows.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub source: Option<icd::source::SourceSummary>,
}

/// Where a replay first gave out something else than the flight did.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct FirstDifference {
    /// `comp`, `est`, `coeff` or `nav`.
    pub stream: String,
    pub seq: u64,
    pub detail: String,
}

/// The report's `target` section.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Target {
    /// The profile asked for: `off`, `best-effort` or `strict`.
    pub rt: String,
    pub stages: Vec<TargetStage>,
}

/// One process as the kernel saw it at the end of the flight.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct TargetStage {
    pub name: String,
    /// `SCHED_FIFO`, `SCHED_OTHER`, …
    pub policy: String,
    pub priority: i32,
    pub cpus: Vec<usize>,
    /// Locked memory (VmLck).
    pub locked_kb: u64,
    /// Minor page faults over the steady state (from a third to two thirds of the frames),
    /// or `None` when the process was restarted in between.
    pub minor_faults_steady: Option<u64>,
    /// Heap allocations over the same steady state, as the process counted them itself
    /// (`bus::alloc`); `None` for the supervisor and a restarted stage.
    pub allocations_steady: Option<u64>,
    /// Over how many of the stage's own frames `allocations_steady` was counted (between
    /// its first and last heartbeat inside the steady state).
    pub allocations_steady_frames: Option<u64>,
    /// Allocations the process had made by its last heartbeat (its start-up's, mostly): a
    /// figure above 0 shows its counter is live, so that a steady 0 means something.
    pub allocations_total: Option<u64>,
}

impl Report {
    /// `report.json` as written (pretty JSON and a newline); the flight log attaches the
    /// same bytes.
    pub fn json_text(&self) -> String {
        serde_json::to_string_pretty(self).map_or_else(|e| format!("{{\"error\": \"{e}\"}}"), |j| j + "\n")
    }

    /// Whether the flight had a truth to judge it by (DESIGN §11: a log source may not).
    pub fn has_truth(&self) -> bool {
        self.source.as_ref().is_none_or(|s| s.truth)
    }

    /// The final navigation error in words: metres and m/s, or why there is none.
    pub fn final_error_text(&self) -> String {
        match &self.final_nav_error {
            Some(e) => format!("{:.3} m, {:.5} m/s", e.position_m, e.velocity_mps),
            None if !self.has_truth() => "none (no truth)".to_string(),
            None => "none (no truth of the last navigated frame)".to_string(),
        }
    }

    /// The navigation's last state in words, truth or not.
    pub fn final_nav_text(&self) -> Option<String> {
        self.final_nav.as_ref().map(|n| {
            format!(
                "T0 + {:.3} s (frame {}): altitude {:.3} km, speed {:.3} m/s, osculating {:.2} × {:.2} km at {:.3}°",
                n.t_s, n.seq, n.altitude_km, n.speed_mps, n.elements.perigee_km, n.elements.apogee_km, n.elements.inclination_deg
            )
        })
    }

    /// The paper's table: rows Trajectory / INS / INS−Traj, columns apogee, perigee, inclination.
    pub fn injection_table(&self) -> String {
        let Some(inj) = &self.injection else {
            let why = if self.has_truth() { format!("profile {} reaches no orbit", self.profile) } else { "no truth".to_string() };
            return format!(
                "{} ({}): no injection ({why}); final navigation error {}\n",
                self.scenario,
                self.transport,
                self.final_error_text()
            );
        };
        let mut s = format!(
            "{} — injection at T0 + {:.1} s ({}, {} pace, seed {})\n",
            self.scenario, inj.t_s, self.transport, self.pace, self.seed
        );
        s += "              Apogee (km)   Perigee (km)   Inclination (deg)\n";
        s += &format!(
            "  Trajectory  {:>11.2}   {:>12.2}   {:>17.3}\n",
            inj.truth.apogee_km, inj.truth.perigee_km, inj.truth.inclination_deg
        );
        s += &format!("  INS         {:>11.2}   {:>12.2}   {:>17.3}\n", inj.ins.apogee_km, inj.ins.perigee_km, inj.ins.inclination_deg);
        s += &format!(
            "  INS-Traj    {:>11.2}   {:>12.2}   {:>17.3}\n",
            inj.error.apogee_km, inj.error.perigee_km, inj.error.inclination_deg
        );
        s += &format!("  position error {:.1} m, velocity error {:.3} m/s at injection\n", inj.error.position_m, inj.error.velocity_mps);
        s
    }

    /// Marks a flight that ended early, and why.
    pub fn ended_early(mut self, reason: impl Into<String>) -> Report {
        self.completed = false;
        self.end_reason = Some(reason.into());
        self
    }

    pub fn summary(&self) -> String {
        let mut s = String::new();
        if let Some(why) = &self.end_reason {
            s += &format!(
                "INCOMPLETE flight ({} of {} frames navigated): {why}\n",
                self.frames.navigated,
                (self.duration_s * self.rate_hz as f64).round()
            );
        }
        s += &self.injection_table();
        if !self.has_truth() {
            if let Some(text) = self.final_nav_text() {
                s += &format!("  final navigation: {text}\n");
            }
        }
        s += &format!(
            "  frames: {} emitted, {} navigated, {} dropped; {:.2} s wall for {:.0} s of flight\n",
            self.frames.emitted, self.frames.navigated, self.frames.dropped, self.wall_s, self.duration_s
        );
        let isolated: Vec<_> = self.sensors.iter().filter(|x| x.isolated).map(|x| x.id.to_string()).collect();
        s += &format!(
            "  sensors isolated: {}; events: {}\n",
            if isolated.is_empty() { "none".to_string() } else { isolated.join(", ") },
            self.events.len()
        );
        s += &format!(
            "  latency emit→nav: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs ({} pace)\n",
            self.latency_us.p50, self.latency_us.p99, self.latency_us.max, self.pace
        );
        for n in &self.notes {
            s += &format!("  note: {n}\n");
        }
        s
    }

    pub fn markdown(&self) -> String {
        let mut s = format!("# hexad flight report: {}\n\n", self.scenario);
        if let Some(why) = &self.end_reason {
            s += &format!("**Incomplete flight**: {why}. What flew until then is below.\n\n");
        }
        s += &format!(
            "Profile `{}`, {} s at {} Hz, seed {}, pace `{}`, transport {}. In-flight calibration: {}; weighted LSE: {}.\n\n",
            self.profile,
            self.duration_s,
            self.rate_hz,
            self.seed,
            self.pace,
            self.transport,
            self.in_flight_calibration,
            self.weighted_lse
        );
        if let Some(inj) = &self.injection {
            s += &format!("## Injection (T0 + {:.1} s)\n\n", inj.t_s);
            s += "| | Apogee (km) | Perigee (km) | Inclination (deg) |\n|---|---:|---:|---:|\n";
            for (name, e) in [("Trajectory", &inj.truth), ("INS", &inj.ins)] {
                s += &format!("| {name} | {:.2} | {:.2} | {:.3} |\n", e.apogee_km, e.perigee_km, e.inclination_deg);
            }
            s += &format!("| INS−Traj | {:.2} | {:.2} | {:.3} |\n\n", inj.error.apogee_km, inj.error.perigee_km, inj.error.inclination_deg);
            s += &format!(
                "Position error {:.1} m, velocity error {:.4} m/s at injection.\n\n",
                inj.error.position_m, inj.error.velocity_mps
            );
        } else if self.has_truth() {
            s += "No injection: this profile reaches no orbit.\n\n";
        } else {
            s += "No injection table: the flight had no truth to judge it by.\n\n";
        }
        if let Some(text) = self.final_nav_text() {
            s += &format!("Final navigation: {text}.\n\n");
        }
        s += &format!(
            "Final navigation error: {}.\n\n## Frames\n\n{} emitted, {} navigated, {} dropped; {} deadline misses. Wall time {:.2} s.\n\n",
            self.final_error_text(),
            self.frames.emitted,
            self.frames.navigated,
            self.frames.dropped,
            self.deadline_misses,
            self.wall_s
        );
        s += "## Sensors\n\n| id | weight | isolated | c0 true (mg) | c0 est (mg) | c1 true (ppm) | c1 est (ppm) |\n|---|---:|---|---:|---:|---:|---:|\n";
        for x in &self.sensors {
            s += &format!(
                "| {} | {:.2} | {} | {} | {:.4} | {} | {:.1} |\n",
                x.id,
                x.weight,
                x.isolated,
                or_dash(x.c0_true_mps2.map(|v| format!("{:.4}", v / icd::MG_MPS2))),
                x.c0_est_mps2 / icd::MG_MPS2,
                or_dash(x.c1_true.map(|v| format!("{:.1}", v * 1e6))),
                x.c1_est * 1e6
            );
        }
        s += "\n## Events\n\n";
        if self.events.is_empty() {
            s += "None.\n";
        }
        for e in &self.events {
            let who = e.sensor.map(|x| format!(" sensor {x}")).unwrap_or_default();
            let by = e.process.as_deref().map(|p| format!(" ({p})")).unwrap_or_default();
            s += &format!("- T0 + {:.4} s: **{}**{who}{by}: {}\n", e.t_s, e.kind, e.detail);
        }
        s += "\n## Processes\n\n| process | restarts | frames in | frames out |\n|---|---:|---:|---:|\n";
        for p in &self.processes {
            s += &format!("| {} | {} | {} | {} |\n", p.name, p.restarts, p.frames_in, p.frames_out);
        }
        s += &format!(
            "\nLatency emit→nav (µs): p50 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1}.\n",
            self.latency_us.p50, self.latency_us.p99, self.latency_us.p999, self.latency_us.max
        );
        for n in &self.notes {
            s += &format!("\nNote: {n}\n");
        }
        s
    }
}

/// A figure, or a dash where there is none (no truth).
pub(crate) fn or_dash(x: Option<String>) -> String {
    x.unwrap_or_else(|| "–".to_string())
}

#[cfg(test)]
mod tests {
    use super::NavError;

    #[test]
    fn the_report_text_is_its_whole_json_and_a_newline() {
        // What report.json holds and what the flight log attaches: every field of the
        // report, parsed back equal to the report's own serialization.
        let s = icd::scenario::Scenario::parse("name = \"s\"\nprofile = \"static\"\nduration_s = 1.0\n", "test").unwrap();
        let plan = crate::plan::FlightPlan::new(s, None, icd::run::Pace::Fast).unwrap();
        let report = crate::record::FlightRecorder::new(&plan.run, None).report(&[], "t", vec!["a note".into()]);
        let text = report.json_text();
        assert!(text.ends_with("}\n") && text.starts_with("{\n"), "{text}");
        let parsed: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(parsed, serde_json::to_value(&report).unwrap());
        assert_eq!(parsed["scenario"], "s");
        assert_eq!(parsed["notes"][0], "a note");
    }
    /// Two stages' events of one frame and kind (the weigher's and the calibrator's
    /// `ambiguous`) reach the recorder in either order from their threads or processes: the
    /// report and the latest events are the same both ways (graph.rs's bit-identity test
    /// failed one run in three on this before the order was made total).
    #[test]
    fn events_of_one_frame_and_kind_are_reported_in_one_order_however_they_arrive() {
        use icd::frames::{EventFrame, EventKind};
        use icd::stage::Stage;
        let s = icd::scenario::Scenario::parse("name = \"s\"\nprofile = \"static\"\nduration_s = 1.0\n", "test").unwrap();
        let plan = crate::plan::FlightPlan::new(s, None, icd::run::Pace::Fast).unwrap();
        let weigher = EventFrame::new(EventKind::Ambiguous, Stage::FdiWeigher, 200, 500_000_000).with_values(5.0, 16.0);
        let calibrator = EventFrame::new(EventKind::Ambiguous, Stage::Calibrator, 200, 500_000_000).with_values(5.0, 34.0);
        let fly = |arrivals: [&EventFrame; 2]| {
            let mut rec = crate::record::FlightRecorder::new(&plan.run, None);
            arrivals.iter().for_each(|e| rec.on_event(e));
            (rec.latest_events(2), rec.report(&[], "t", Vec::new()).events)
        };
        let (latest, reported) = fly([&weigher, &calibrator]);
        assert_eq!(fly([&calibrator, &weigher]), (latest.clone(), reported.clone()));
        assert_eq!(latest, reported);
        let processes: Vec<_> = reported.iter().map(|e| e.process.as_deref()).collect();
        assert_eq!(processes, [Some("calibrator"), Some("fdi-weigher")], "{reported:?}");
    }
    /// A flight without truth (a CSV log): no truth figure is made up, the text says why,
    /// and the navigation's own last state is still given.
    #[test]
    fn a_flight_without_truth_gives_its_navigation_and_no_truth_figure() {
        let s = icd::scenario::Scenario::parse("name = \"s\"\nprofile = \"gto\"\nduration_s = 1.0\n", "test").unwrap();
        let mut plan = crate::plan::FlightPlan::new(s, None, icd::run::Pace::Fast).unwrap();
        plan.run.source = Some(icd::source::SourceSummary { kind: icd::source::SourceKind::Log, samples: 400, ..Default::default() });
        let mut rec = crate::record::FlightRecorder::new(&plan.run, None);
        let nav = icd::frames::NavFrame {
            seq: 399,
            t_ns: 1_000_000_000,
            r_eci_m: [icd::earth::RE_M + 2e3, 0.0, 0.0],
            v_eci_mps: [0.0, 3e3, 4e3],
            ..Default::default()
        };
        rec.on_nav(&nav);
        let report = rec.report(&[], "t", Vec::new());
        assert!(!report.has_truth());
        assert!(report.final_nav_error.is_none() && report.injection.is_none());
        assert!(report.sensors.iter().all(|x| x.c0_true_mps2.is_none() && x.c1_true.is_none() && x.c2_true_per_mps2.is_none()));
        let n = report.final_nav.as_ref().expect("the navigation's last state");
        assert_eq!((n.seq, n.t_s, n.speed_mps), (399, 1.0, 5e3));
        assert!((n.altitude_km - 2.0).abs() < 1e-9, "{}", n.altitude_km);
        assert_eq!(report.final_error_text(), "none (no truth)");
        assert!(report.markdown().contains("no truth to judge it by"));
        assert!(
            report.summary().contains("final navigation: T0 + 1.000 s (frame 399): altitude 2.000 km, speed 5000.000 m/s"),
            "{}",
            report.summary()
        );
        assert!(
            report.summary().contains("s (t): no injection (no truth); final navigation error none (no truth)"),
            "{}",
            report.summary()
        );
        assert!(report.markdown().contains("| 1 | 0.00 | false | – | 0.0000 | – | 0.0 |"), "{}", report.markdown());
        assert!(report.markdown().contains("Final navigation: T0 + 1.000 s (frame 399)"));
        // A log whose truth covers the flight is judged as the emulator's flight is.
        let mut covered = report.clone();
        covered.source.as_mut().unwrap().truth = true;
        assert!(covered.has_truth());
        assert_eq!(covered.final_error_text(), "none (no truth of the last navigated frame)");
        assert!(!covered.summary().contains("final navigation:"), "said only without truth");
        assert!(covered.injection_table().contains("no injection (profile gto reaches no orbit)"));
        covered.final_nav_error = Some(NavError { position_m: 1.5, velocity_mps: 0.25 });
        assert_eq!(covered.final_error_text(), "1.500 m, 0.25000 m/s");
        assert!(covered.markdown().contains("No injection: this profile reaches no orbit."));
        covered.final_nav = None;
        assert!(covered.final_nav_text().is_none() && !covered.markdown().contains("Final navigation:"));
    }
}
