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
    pub c0_true_mps2: f64,
    pub c0_est_mps2: f64,
    pub c1_true: f64,
    pub c1_est: f64,
    pub c2_true_per_mps2: f64,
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
    pub final_nav_error: NavError,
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
    /// The paper's table: rows Trajectory / INS / INS−Traj, columns apogee, perigee, inclination.
    pub fn injection_table(&self) -> String {
        let Some(inj) = &self.injection else {
            return format!(
                "{} ({}): no injection (profile {} reaches no orbit); final navigation error {:.3} m, {:.4} m/s\n",
                self.scenario, self.transport, self.profile, self.final_nav_error.position_m, self.final_nav_error.velocity_mps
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
        } else {
            s += "No injection: this profile reaches no orbit.\n\n";
        }
        s += &format!(
            "Final navigation error: {:.3} m, {:.5} m/s.\n\n## Frames\n\n{} emitted, {} navigated, {} dropped; {} deadline misses. Wall time {:.2} s.\n\n",
            self.final_nav_error.position_m,
            self.final_nav_error.velocity_mps,
            self.frames.emitted,
            self.frames.navigated,
            self.frames.dropped,
            self.deadline_misses,
            self.wall_s
        );
        s += "## Sensors\n\n| id | weight | isolated | c0 true (mg) | c0 est (mg) | c1 true (ppm) | c1 est (ppm) |\n|---|---:|---|---:|---:|---:|---:|\n";
        for x in &self.sensors {
            s += &format!(
                "| {} | {:.2} | {} | {:.4} | {:.4} | {:.1} | {:.1} |\n",
                x.id,
                x.weight,
                x.isolated,
                x.c0_true_mps2 / icd::MG_MPS2,
                x.c0_est_mps2 / icd::MG_MPS2,
                x.c1_true * 1e6,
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
