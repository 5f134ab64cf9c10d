//! The flight recorder: what the supervisor keeps of the truth, navigation and event
//! streams while a flight goes, and the report it makes of them at the end. Both the
//! process graph and the in-process pipeline feed the same recorder, so their reports
//! are comparable field for field.

use crate::report::*;
use icd::earth::orbit_elements;
use icd::frames::{ALL_ACCELS, CoeffUpdate, EventFrame, EventKind, NavFrame, TruthFrame, monotonic_ns};
use icd::guard::all_finite;
use icd::run::{Pace, RunConfig};
use icd::stage::Stage;
use icd::{ACCELS, MG_MPS2};
use nalgebra::Vector3;

mod assemble;
mod latest;
mod numbering;

use numbering::EventNumbering;

/// Serializable whole (DESIGN §12): a supervisor keeps it in its state folder, and the
/// one started again takes the flight up from it.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
struct Outage {
    late: u64,
    latest_ns: u64,
    /// The stage is back (its restart report is the last one).
    restarted: bool,
}

/// Navigation outputs between two readings of the flow's clock.
const NAV_CLOCK_EVERY: u64 = 64;

pub(crate) const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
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

    /// The recorder of a flight under `run` that has taken the very frames this one has so
    /// far (a campaign's fault-free twin before the faults first show): this one's record,
    /// reported as `run`'s.
    pub fn continued_as(&self, run: &RunConfig) -> FlightRecorder {
        FlightRecorder { run: run.clone(), ..self.clone() }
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
        let motion = all_finite(&t.r_eci_m) & all_finite(&t.v_eci_mps) & all_finite(&t.q_body_to_eci) & all_finite(&t.f_body_mps2);
        let sensors = all_finite(&t.c0_err_mps2) & all_finite(&t.c1_err) & all_finite(&t.c2_err_per_mps2);
        if !(motion & sensors & t.mass_kg.is_finite()) {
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
        let finite = all_finite(&n.r_eci_m) & all_finite(&n.v_eci_mps) & all_finite(&n.q_body_to_eci) & all_finite(&n.weights);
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
