//! The flight recorder: what the supervisor keeps of the truth, navigation and event
//! streams while a flight goes, and the report it makes of them at the end. Both the
//! process graph and the in-process pipeline feed the same recorder, so their reports
//! are comparable field for field.

use crate::report::*;
use icd::earth::orbit_elements;
use icd::frames::{ALL_ACCELS, CoeffUpdate, EventFrame, EventKind, NavFrame, TruthFrame, monotonic_ns};
use icd::run::{Pace, RunConfig};
use icd::stage::Stage;
use icd::{ACCELS, MG_MPS2};
use nalgebra::Vector3;

mod latest;
mod numbering;

use numbering::EventNumbering;

/// Serializable whole (DESIGN §12): a supervisor keeps it in its state folder, and the
/// one started again takes the flight up from it.
#[derive(serde::Serialize, serde::Deserialize)]
pub struct FlightRecorder {
    #[serde(with = "crate::snapshot::as_json")]
    run: RunConfig,
    injection: Option<(u64, f64)>,
    truth_at_injection: Option<TruthFrame>,
    nav_at_injection: Option<NavFrame>,
    last_truth: Option<TruthFrame>,
    last_nav: Option<NavFrame>,
    truth_count: u64,
    nav_count: u64,
    events: Vec<EventFrame>,
    /// The calibrator's corrections as they were decided (the last is in force at the end).
    coeff_updates: Vec<CoeffUpdate>,
    coeff_truth: Vec<CoefficientTruth>,
    /// What the supervisor itself observed (restarts, hangs), ready for the report.
    supervision: Vec<Event>,
    restarts: Vec<RestartReport>,
    #[serde(with = "crate::snapshot::histogram")]
    latency_ns: hdrhistogram::Histogram<u64>,
    /// Realtime pace: navigation outputs later than a sample period after their emission.
    frames_late: u64,
    /// The outage of a failed stage, from its failure until outputs are on time again.
    outage: Option<Outage>,
    slow_stages: Vec<SlowReport>,
    /// Realtime pace: when the emitter's sample schedule started (the earliest of its
    /// frames' emission time less their due offset).
    schedule_t0_ns: Option<u64>,
    /// When the first output came and how many had come by then; when the last came.
    #[serde(with = "crate::snapshot::instant_and_count")]
    first_nav_at: Option<(std::time::Instant, u64)>,
    /// Realtime pace: the latest the emitter sent a sample after it was due.
    emitter_late_max_ns: u64,
    #[serde(with = "crate::snapshot::instant_and_count")]
    last_nav_at: Option<(std::time::Instant, u64)>,
    /// The supervisor's (or the pipeline's caller's) own CPU use, % of one core.
    supervisor_cpu_percent: f64,
    digest: u64,
    /// Whether the navigation outputs are digested (a campaign's bulk flights are not).
    digesting: bool,
    /// The streams a frame with numbers that are not finite came on (said once each).
    #[serde(with = "crate::snapshot::static_names")]
    not_finite_said: std::collections::BTreeSet<&'static str>,
    #[serde(with = "crate::snapshot::instant")]
    started: std::time::Instant,
    /// The process graph's numbered events (a repeat of a replay is dropped, a gap said).
    #[serde(default)]
    numbering: EventNumbering,
}

/// What the navigation outputs of one outage were like (realtime pace).
#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
struct Outage {
    late: u64,
    latest_ns: u64,
    /// The stage is back (its restart report is the last one).
    restarted: bool,
}

/// Navigation outputs between two readings of the flow's clock.
const NAV_CLOCK_EVERY: u64 = 64;

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

fn fnv(mut h: u64, x: f64) -> u64 {
    for b in x.to_bits().to_le_bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(FNV_PRIME);
    }
    h
}

impl FinalNav {
    /// A navigation output as the report tells it (and the status telemetry): its
    /// altitude, speed and osculating elements.
    pub fn of(n: &NavFrame) -> FinalNav {
        FinalNav {
            seq: n.seq,
            t_s: n.t_ns as f64 * 1e-9,
            altitude_km: (Vector3::from(n.r_eci_m).norm() - icd::earth::RE_M) / 1e3,
            speed_mps: Vector3::from(n.v_eci_mps).norm(),
            elements: FlightRecorder::elements(&n.r_eci_m, &n.v_eci_mps),
        }
    }
}

/// Counters of one process at the end of the flight.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ProcessCounters {
    pub restarts: u32,
    pub frames_in: u64,
    pub frames_out: u64,
    pub deadline_misses: u64,
    /// Its CPU use over the flight, in % of one core (0: not measured).
    pub cpu_percent: f64,
}

impl FlightRecorder {
    /// `injection_s`: end of powered flight, if the profile has one.
    pub fn new(run: &RunConfig, injection_s: Option<f64>) -> FlightRecorder {
        let rate = run.scenario.rate_hz as f64;
        let duration = run.scenario.duration_s();
        // The injection frame is the one whose interval ends at burn-out.
        let injection = injection_s.filter(|t| *t <= duration + 1e-9).map(|t| (((t * rate).round() as u64).saturating_sub(1), t));
        FlightRecorder {
            run: run.clone(),
            injection,
            truth_at_injection: None,
            nav_at_injection: None,
            last_truth: None,
            last_nav: None,
            truth_count: 0,
            nav_count: 0,
            events: Vec::new(),
            coeff_updates: Vec::new(),
            coeff_truth: Vec::new(),
            supervision: Vec::new(),
            restarts: Vec::new(),
            latency_ns: hdrhistogram::Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("histogram bounds"),
            frames_late: 0,
            outage: None,
            slow_stages: Vec::new(),
            schedule_t0_ns: None,
            first_nav_at: None,
            emitter_late_max_ns: 0,
            last_nav_at: None,
            supervisor_cpu_percent: 0.0,
            digest: FNV_OFFSET,
            digesting: true,
            not_finite_said: Default::default(),
            started: std::time::Instant::now(),
            numbering: Default::default(),
        }
    }

    /// No digest of the navigation outputs (`nav_digest` stays the digest of nothing): for
    /// flights whose reports only feed figures and are never written, such as a campaign's
    /// bulk flights (the digest is a tenth of a lockstep flight's time).
    pub fn without_digest(mut self) -> FlightRecorder {
        self.digesting = false;
        self
    }

    /// The run it records.
    pub fn run_config(&self) -> &RunConfig {
        &self.run
    }

    pub fn navigated(&self) -> u64 {
        self.nav_count
    }

    pub fn truths(&self) -> u64 {
        self.truth_count
    }

    /// A frame whose numbers are not all finite: counted (the flight's end is counted in
    /// frames) but kept out of the report's figures, and said once per stream.
    fn refuse_not_finite(&mut self, from: Stage, what: &'static str, seq: u64, t_ns: u64) {
        if self.not_finite_said.insert(what) {
            self.supervision.push(Event {
                t_s: t_ns as f64 * 1e-9,
                kind: "bad_frame".into(),
                sensor: None,
                process: Some(from.name().into()),
                detail: format!(
                    "{what} {seq} with numbers that are not finite: not used for the report's figures (nor any later one like it)"
                ),
                seq,
            });
        }
    }

    pub fn on_truth(&mut self, t: &TruthFrame) {
        self.truth_count += 1;
        let numbers = t.r_eci_m.iter().chain(&t.v_eci_mps).chain(&t.q_body_to_eci).chain(&t.f_body_mps2);
        if !numbers.chain(&t.c0_err_mps2).chain(&t.c1_err).chain(&t.c2_err_per_mps2).chain([&t.mass_kg]).all(|x| x.is_finite()) {
            self.refuse_not_finite(Stage::SensorEmulator, "truth frame", t.seq, t.t_ns);
            return;
        }
        if self.run.pace == Pace::Realtime && t.t_emit_ns > 0 {
            let t0 = t.t_emit_ns.saturating_sub(t.seq.saturating_add(1).saturating_mul(self.run.scenario.dt_ns()));
            let first = *self.schedule_t0_ns.get_or_insert(t0);
            self.schedule_t0_ns = Some(first.min(t0));
            // How late the emitter's timer woke for this sample (against the earliest start).
            self.emitter_late_max_ns = self.emitter_late_max_ns.max(t0.saturating_sub(first.min(t0)));
        }
        if self.injection.is_some_and(|(seq, _)| seq == t.seq) {
            self.truth_at_injection = Some(*t);
        }
        self.last_truth = Some(*t);
        let t_s = t.t_ns as f64 * 1e-9;
        let changed = self.coeff_truth.last().is_none_or(|p| p.c0_mps2 != t.c0_err_mps2 || p.c1 != t.c1_err);
        let due = self.coeff_truth.last().is_none_or(|p| t_s - p.t_s >= 0.25);
        if changed && due {
            self.coeff_truth.push(CoefficientTruth { t_s, c0_mps2: t.c0_err_mps2, c1: t.c1_err });
        }
    }

    pub fn on_nav(&mut self, n: &NavFrame) {
        self.nav_count += 1;
        // The flow's clock, read on the first output and every 64th: a clock reading per
        // output was a tenth of a lockstep flight's time, for a figure that needs none.
        if self.first_nav_at.is_none() || self.nav_count % NAV_CLOCK_EVERY == 0 {
            let now = std::time::Instant::now();
            self.first_nav_at.get_or_insert((now, self.nav_count));
            self.last_nav_at = Some((now, self.nav_count));
        }
        if n.t_emit_ns > 0 {
            let now_ns = monotonic_ns();
            let lat = now_ns.saturating_sub(n.t_emit_ns).max(1);
            let _ = self.latency_ns.record(lat.min(60_000_000_000));
            if self.run.pace == Pace::Realtime {
                // Against the sample's due time: a late emitter stamps its frames late.
                let due_ns = self
                    .schedule_t0_ns
                    .map_or(n.t_emit_ns, |t0| t0.saturating_add(n.seq.saturating_add(1).saturating_mul(self.run.scenario.dt_ns())));
                self.note_lateness(now_ns.saturating_sub(due_ns));
            }
        }
        if self.digesting {
            for x in n.r_eci_m.iter().chain(&n.v_eci_mps).chain(&n.q_body_to_eci) {
                self.digest = fnv(self.digest, *x);
            }
        }
        let finite = n.r_eci_m.iter().chain(&n.v_eci_mps).chain(&n.q_body_to_eci).chain(&n.weights).all(|x| x.is_finite());
        if !finite {
            // The navigator never sends one (it refuses what would make its state so).
            self.refuse_not_finite(Stage::Navigator, "navigation output", n.seq, n.t_ns);
            return;
        }
        if self.injection.is_some_and(|(seq, _)| seq == n.seq) {
            self.nav_at_injection = Some(*n);
        }
        self.last_nav = Some(*n);
    }

    /// A calibrator message; only those that carry a correction are kept.
    pub fn on_coeff(&mut self, u: &CoeffUpdate) {
        if !u.is_decision() {
            return;
        }
        if !u.dc0_mps2.iter().chain(&u.dc1).chain(&u.dc2_per_mps2).all(|x| x.is_finite()) {
            // The compensator refuses it too (coeff_rejected): it is never in force.
            self.refuse_not_finite(Stage::Calibrator, "coefficient update", u.effective_seq, 0);
            return;
        }
        let kept = CoeffUpdate { sensors: u.sensors & ALL_ACCELS, condemn: u.condemn & ALL_ACCELS, ..*u };
        // The calibrator sends every update again when asked to replay (a restarted
        // compensator, a supervisor started again): a repeat is not a new decision.
        if self.coeff_updates.iter().rev().any(|k| *k == kept) {
            return;
        }
        self.coeff_updates.push(kept);
    }

    pub fn on_event(&mut self, e: &EventFrame) {
        self.events.push(*e);
    }

    /// An event of the process graph, numbered by the stage that raised it: a repeat (a
    /// replay to a supervisor that adopted the flight, a restarted stage's redone frames)
    /// is dropped; a gap in the numbers is said, naming how many were lost.
    pub fn on_numbered_event(&mut self, e: &EventFrame) {
        let admitted = self.numbering.admit(e);
        self.keep_numbered(admitted);
    }

    fn keep_numbered(&mut self, admitted: impl IntoIterator<Item = numbering::Admitted>) {
        for a in admitted {
            let e = a.event;
            if a.lost_before > 0 {
                let stage = Stage::from_code(e.stage);
                self.supervision.push(Event {
                    t_s: e.t_ns as f64 * 1e-9,
                    kind: "events_lost".into(),
                    sensor: None,
                    process: stage.map(|s| s.name().to_string()),
                    detail: format!("{} event(s) of this stage before number {} never reached the supervisor", a.lost_before, e.number),
                    seq: e.seq,
                });
            }
            if !a.raised_before {
                self.events.push(e);
            }
        }
    }

    /// A supervisor that took the flight over asked `stage` to replay its events: they are
    /// judged once it has answered ([`FlightRecorder::events_replayed`]).
    pub fn await_event_replay(&mut self, stage: Stage) {
        self.numbering.await_replay(stage as u32);
    }

    /// `stage` has answered the event replay, and what it sent before is in.
    pub fn events_replayed(&mut self, stage: Stage) {
        let admitted = self.numbering.replay_answered(stage as u32);
        self.keep_numbered(admitted);
    }

    /// `stage` is started again (a new process, numbering its events from 0).
    pub fn stage_restarted(&mut self, stage: Stage) {
        self.numbering.restarted(stage as u32, self.events.iter());
    }

    /// Per stage code, the number of the next event expected from it.
    pub fn next_event_numbers(&self) -> &std::collections::BTreeMap<u32, u32> {
        self.numbering.next()
    }

    /// An event the supervisor raised itself.
    pub fn on_supervision(&mut self, e: Event) {
        self.supervision.push(e);
    }

    /// Realtime pace: an output is late when it comes more than a sample period after its
    /// sample was due. Late outputs after a failure count for its outage, which ends at
    /// the first output on time once the stage is back.
    fn note_lateness(&mut self, latency_ns: u64) {
        let late = latency_ns > self.run.scenario.dt_ns();
        self.frames_late += late as u64;
        let Some(o) = &mut self.outage else { return };
        if late {
            o.late += 1;
            o.latest_ns = o.latest_ns.max(latency_ns);
        } else if o.restarted {
            self.close_outage();
        }
    }

    fn close_outage(&mut self) {
        if let (Some(o), Some(r)) = (self.outage.take(), self.restarts.last_mut()) {
            r.frames_late = o.late;
            r.latest_late_ms = o.latest_ns as f64 * 1e-6;
        }
    }

    /// A stage failed: its outage begins.
    pub fn on_failure(&mut self) {
        self.close_outage();
        self.outage = Some(Outage::default());
    }

    pub fn on_restart(&mut self, r: RestartReport) {
        self.restarts.push(r);
        if let Some(o) = &mut self.outage {
            o.restarted = true;
        }
    }

    pub fn on_slow_stage(&mut self, s: SlowReport) {
        self.slow_stages.push(s);
    }

    pub fn set_supervisor_cpu_percent(&mut self, percent: f64) {
        self.supervisor_cpu_percent = percent;
    }

    /// Outputs per second from the first output to the last (the flow, without start-up).
    fn sustained_fps(&self) -> f64 {
        match (self.first_nav_at, self.last_nav_at) {
            (Some((t0, n0)), Some((t1, n1))) if t1 > t0 => (n1 - n0) as f64 / (t1 - t0).as_secs_f64(),
            _ => 0.0,
        }
    }

    /// Realtime pace: when the emitter's schedule started, as its frames show.
    pub fn schedule_t0_ns(&self) -> Option<u64> {
        self.schedule_t0_ns
    }

    /// Realtime pace: navigation outputs late so far.
    pub fn frames_late(&self) -> u64 {
        self.frames_late
    }

    /// The last navigation output received.
    pub fn last_nav(&self) -> Option<NavFrame> {
        self.last_nav
    }

    /// Every coefficient update decided so far (those carrying a correction), in order.
    pub fn decided_updates(&self) -> &[CoeffUpdate] {
        &self.coeff_updates
    }

    pub fn nav_digest(&self) -> String {
        format!("{:016x}", self.digest)
    }

    fn elements(r: &[f64; 3], v: &[f64; 3]) -> Elements {
        let el = orbit_elements(&Vector3::from(*r), &Vector3::from(*v));
        Elements { apogee_km: el.apogee_km, perigee_km: el.perigee_km, inclination_deg: el.inclination_deg, r_eci_m: *r, v_eci_mps: *v }
    }

    fn pct(&self, q: f64) -> f64 {
        if self.latency_ns.is_empty() { 0.0 } else { self.latency_ns.value_at_quantile(q) as f64 / 1e3 }
    }

    fn event(e: &EventFrame) -> Event {
        let kind = EventKind::from_code(e.kind);
        let detail = match kind {
            Some(EventKind::Detected) => {
                let who = if e.sensor > 0 {
                    format!(", sensor {} blamed, its estimated error {:.3} mg", e.sensor, e.value / MG_MPS2)
                } else {
                    String::new()
                };
                format!("parity χ² {:.1}{who}", e.value2)
            }
            Some(EventKind::Isolated) => match e.value2 as u32 {
                0 => format!("estimated error {:.3} mg past the classical threshold", e.value / MG_MPS2),
                1 => "suspended: blamed by the parity test in consecutive frames".to_string(),
                2 => format!("2-s estimated error {:.0} µg past the last weight band", e.value / icd::UG_MPS2),
                3 => "condemned by the calibrator: beyond correction".to_string(),
                _ => "by operator command".to_string(),
            },
            Some(EventKind::Ambiguous) => format!(
                "sensors {} or sensors {} explain the residual within noise: neither is acted on",
                mask_text(e.value as u8),
                mask_text(e.value2 as u8)
            ),
            Some(EventKind::Reinstated) if e.value2 == -1.0 => "by operator command".to_string(),
            Some(EventKind::Reinstated) => format!("back in the solution at weight {:.2}", e.value2),
            Some(EventKind::Reconfigured) => {
                format!(
                    "scheme switched by operator command: {}",
                    if e.value == 1.0 { "proposed (weighted LSE)" } else { "classical (plain LSE)" }
                )
            }
            Some(EventKind::WeightChange) => {
                format!("weight {:.2} for a 2-s estimated error of {:.0} µg", e.value2, e.value / icd::UG_MPS2)
            }
            Some(EventKind::CoeffUpdate) => {
                format!("coefficient set version {} in effect", e.value as u64)
            }
            Some(EventKind::CoeffRejected) => format!("update version {} (effective frame {}) rejected", e.value as u64, e.value2 as u64),
            // The sensor stage's own gaps (its source lacked samples, or fell silent) are
            // told apart from a stream's lost frames by value2.
            Some(EventKind::FrameGap) if e.value2 == icd::source::GAP_SILENCE => {
                format!("no sample packet for {:.1} s: the sensor source fell silent before frame {}, the flight ends", e.value, e.seq)
            }
            Some(EventKind::FrameGap) if e.value2 == icd::source::GAP_HELD => format!(
                "{} sample(s) missing from the sensor source before frame {}: the last sample held across them",
                e.value as u64, e.seq
            ),
            Some(EventKind::FrameGap) => {
                format!("{} frame(s) missing before frame {}", e.value as u64, e.seq)
            }
            Some(EventKind::BadFrame) => icd::guard::BadFrameCause::from_code(e.value2)
                .map_or_else(|| format!("bad frame (cause code {}, value {})", e.value2, e.value), |c| c.describe(e.value)),
            Some(EventKind::DeadlineMiss) => {
                format!("emitted {:.0} µs after its deadline", e.value)
            }
            Some(k) => k.name().to_string(),
            None => format!("unknown event code {}", e.kind),
        };
        if kind.is_none() || e.sensor > icd::ACCELS as u32 {
            // Not an event the contract knows: a bad frame on the events stream, said as such.
            let code = if kind.is_none() { e.kind } else { e.sensor };
            return Event {
                t_s: e.t_ns as f64 * 1e-9,
                kind: EventKind::BadFrame.name().to_string(),
                sensor: None,
                process: Stage::from_code(e.stage).map(|s| s.name().to_string()),
                detail: icd::guard::BadFrameCause::UnknownEvent.describe(code as f64),
                seq: e.seq,
            };
        }
        Event {
            t_s: e.t_ns as f64 * 1e-9,
            kind: kind.map_or("unknown", |k| k.name()).to_string(),
            sensor: (e.sensor > 0).then_some(e.sensor),
            process: Stage::from_code(e.stage).map(|s| s.name().to_string()),
            detail,
            seq: e.seq,
        }
    }

    /// What the report says of the sensor source: a log's as the plan read it; a live
    /// source's counted from the sensor stage's events (each loss, repeat, late and
    /// malformed packet raised one).
    fn source_summary(&self) -> Option<icd::source::SourceSummary> {
        let mut summary = self.run.source.clone()?;
        if summary.kind != icd::source::SourceKind::Udp {
            return Some(summary);
        }
        let ours = |e: &&EventFrame| e.stage == Stage::SensorEmulator as u32;
        for e in self.events.iter().filter(ours) {
            match (EventKind::from_code(e.kind), icd::guard::BadFrameCause::from_code(e.value2)) {
                (Some(EventKind::FrameGap), _) if e.value2 == icd::source::GAP_HELD => {
                    summary.gaps.push(icd::source::SourceGap { seq: e.seq, samples: e.value as u64 })
                }
                (Some(EventKind::BadFrame), Some(icd::guard::BadFrameCause::Repeat)) => summary.repeated += 1,
                (Some(EventKind::BadFrame), Some(icd::guard::BadFrameCause::LatePacket)) => summary.late += 1,
                (Some(EventKind::BadFrame), Some(icd::guard::BadFrameCause::MalformedPacket)) => summary.malformed += 1,
                _ => {}
            }
        }
        Some(summary)
    }

    /// The silence that ended a flight from a live source, in words, if it did.
    pub fn source_silence(&self) -> Option<String> {
        self.events.iter().find(|e| e.kind == EventKind::FrameGap as u32 && e.value2 == icd::source::GAP_SILENCE).map(|e| {
            format!("the sensor source fell silent for {:.1} s at frame {} of {}", e.value, e.seq, self.run.scenario.frame_count())
        })
    }

    /// The report of the flight; `processes` in graph order, `transport` says how it flew.
    pub fn report(&self, processes: &[(Stage, ProcessCounters)], transport: &str, notes: Vec<String>) -> Report {
        let s = &self.run.scenario;
        let emitted = processes.iter().find(|(st, _)| *st == Stage::SensorEmulator).map_or(self.truth_count, |(_, c)| c.frames_out);
        let injection = match (self.injection, self.truth_at_injection, self.nav_at_injection) {
            (Some((_, t_s)), Some(t), Some(n)) => {
                let truth = Self::elements(&t.r_eci_m, &t.v_eci_mps);
                let ins = Self::elements(&n.r_eci_m, &n.v_eci_mps);
                let dr = Vector3::from(n.r_eci_m) - Vector3::from(t.r_eci_m);
                let dv = Vector3::from(n.v_eci_mps) - Vector3::from(t.v_eci_mps);
                Some(Injection {
                    t_s,
                    error: InjectionError {
                        apogee_km: ins.apogee_km - truth.apogee_km,
                        perigee_km: ins.perigee_km - truth.perigee_km,
                        inclination_deg: ins.inclination_deg - truth.inclination_deg,
                        position_m: dr.norm(),
                        velocity_mps: dv.norm(),
                    },
                    truth,
                    ins,
                })
            }
            _ => None,
        };
        let final_nav_error = match (self.last_truth, self.last_nav) {
            (Some(t), Some(n)) if t.seq == n.seq => Some(NavError {
                position_m: (Vector3::from(n.r_eci_m) - Vector3::from(t.r_eci_m)).norm(),
                velocity_mps: (Vector3::from(n.v_eci_mps) - Vector3::from(t.v_eci_mps)).norm(),
            }),
            _ => None,
        };
        let final_nav = self.last_nav.as_ref().map(FinalNav::of);
        let last_truth = self.last_truth;
        let est = self.coeff_updates.last().copied().unwrap_or_default();
        let last_nav = self.last_nav.unwrap_or_default();
        let sensors = (0..ACCELS)
            .map(|i| SensorReport {
                id: i as u32 + 1,
                weight: last_nav.weights[i],
                isolated: (last_nav.isolated | est.condemn) & (1 << i) != 0,
                c0_true_mps2: last_truth.map(|t| t.c0_err_mps2[i]),
                c0_est_mps2: est.dc0_mps2[i],
                c1_true: last_truth.map(|t| t.c1_err[i]),
                c1_est: est.dc1[i],
                c2_true_per_mps2: last_truth.map(|t| t.c2_err_per_mps2[i]),
                c2_est_per_mps2: est.dc2_per_mps2[i],
            })
            .collect();
        let mut events: Vec<Event> = self.events.iter().map(Self::event).chain(self.supervision.iter().cloned()).collect();
        events.sort_by(|a, b| a.seq.cmp(&b.seq).then(a.kind.cmp(&b.kind)));
        Report {
            schema: SCHEMA.to_string(),
            scenario: s.name.clone(),
            profile: s.profile.name().to_string(),
            pace: self.run.pace.name().to_string(),
            seed: s.seed,
            in_flight_calibration: s.scheme.in_flight_calibration,
            weighted_lse: s.scheme.weighted_lse,
            completed: true,
            end_reason: None,
            frames: Frames { emitted, navigated: self.nav_count, dropped: emitted.saturating_sub(self.nav_count) },
            injection,
            final_nav_error,
            final_nav,
            sensors,
            events,
            processes: processes
                .iter()
                .map(|(st, c)| ProcessReport {
                    name: st.name().to_string(),
                    restarts: c.restarts,
                    frames_in: c.frames_in,
                    frames_out: c.frames_out,
                    cpu_percent: c.cpu_percent,
                })
                .collect(),
            restarts: {
                let mut r = self.restarts.clone();
                if let (Some(o), Some(last)) = (&self.outage, r.last_mut()) {
                    (last.frames_late, last.latest_late_ms) = (o.late, o.latest_ns as f64 * 1e-6);
                }
                r
            },
            slow_stages: self.slow_stages.clone(),
            frames_late: self.frames_late,
            coefficient_truth: {
                let mut points = self.coeff_truth.clone();
                if let Some(t) = self.last_truth.filter(|t| points.last().is_some_and(|p| p.c0_mps2 != t.c0_err_mps2 || p.c1 != t.c1_err)) {
                    points.push(CoefficientTruth { t_s: t.t_ns as f64 * 1e-9, c0_mps2: t.c0_err_mps2, c1: t.c1_err });
                }
                points
            },
            coefficient_updates: self
                .coeff_updates
                .iter()
                .map(|u| {
                    let dt = s.dt_ns() as f64 * 1e-9;
                    let ids = |m: u8| (0..ACCELS).filter(|i| m & (1 << i) != 0).map(|i| i as u32 + 1).collect();
                    CoefficientUpdate {
                        decided_t_s: u.watermark_seq as f64 * dt,
                        effective_t_s: (u.effective_seq as f64 + 1.0) * dt,
                        effective_seq: u.effective_seq,
                        version: u.version,
                        sensors: ids(u.sensors),
                        condemned: ids(u.condemn),
                        c0_mps2: u.dc0_mps2,
                        c1: u.dc1,
                        c2_per_mps2: u.dc2_per_mps2,
                    }
                })
                .collect(),
            latency_us: Percentiles { p50: self.pct(0.5), p99: self.pct(0.99), p999: self.pct(0.999), max: self.pct(1.0) },
            transport: transport.to_string(),
            wall_s: self.started.elapsed().as_secs_f64(),
            sustained_fps: self.sustained_fps(),
            emitter_late_max_us: self.emitter_late_max_ns as f64 * 1e-3,
            supervisor_cpu_percent: self.supervisor_cpu_percent,
            duration_s: s.duration_s(),
            rate_hz: s.rate_hz,
            deadline_misses: processes.iter().map(|(_, c)| c.deadline_misses).sum(),
            nav_digest: self.nav_digest(),
            notes,
            target: None,
            replay_of: None,
            first_difference: None,
            source: self.source_summary(),
        }
    }
}

/// The recorder takes a flight flown in lockstep as it takes the graph's.
impl lockstep::FlightSink for FlightRecorder {
    fn on_truth(&mut self, t: &TruthFrame) {
        FlightRecorder::on_truth(self, t)
    }
    fn on_nav(&mut self, n: &NavFrame) {
        FlightRecorder::on_nav(self, n)
    }
    fn on_event(&mut self, e: &EventFrame) {
        FlightRecorder::on_event(self, e)
    }
    fn on_coeff(&mut self, u: &CoeffUpdate) {
        FlightRecorder::on_coeff(self, u)
    }
}

/// A lockstep flight's counts as the report's processes.
pub fn lockstep_counters(c: &lockstep::Counts) -> Vec<(Stage, ProcessCounters)> {
    let each =
        |s: &lockstep::StageCounts| ProcessCounters { frames_in: s.frames_in, frames_out: s.frames_out, ..ProcessCounters::default() };
    vec![
        (Stage::SensorEmulator, each(&c.emulator)),
        (Stage::Compensator, each(&c.compensator)),
        (Stage::FdiWeigher, each(&c.weigher)),
        (Stage::Calibrator, each(&c.calibrator)),
        (Stage::Navigator, each(&c.navigator)),
    ]
}

/// A sensor mask as the sensors' numbers, "1+3".
fn mask_text(mask: u8) -> String {
    let ids: Vec<String> = (0..icd::ACCELS).filter(|i| mask & (1 << i) != 0).map(|i| (i + 1).to_string()).collect();
    if ids.is_empty() { "none".into() } else { ids.join("+") }
}
