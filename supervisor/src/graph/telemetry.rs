//! The flight's status telemetry (`icd::status`, `supervisor top`): built from what the
//! supervisor already holds — heartbeats, its restart books, the recorder — and published
//! every [`STATUS_PERIOD_MS`] on the run's status service, once more with the phase
//! `over` when the flight ends. Publishing never fails the flight: a status that cannot
//! be sent is said in the log and the next one tried.

use super::*;
use crate::report::Event;
use icd::frames::NavFrame;
use icd::status::*;

/// The status publisher and what its rates are taken against.
pub(super) struct Telemetry {
    out: Outbox<StatusFrame>,
    published: u64,
    last_at: Option<Instant>,
    rates: Rates,
}

/// Per stage: its counters at the start of the rate window, and the rates (frames/s, CPU
/// %) of the last window closed.
#[derive(Default)]
pub(super) struct Rates(BTreeMap<Stage, (Sample, (f64, f64))>);

/// How long the observers are given to let go at the end of a flight: a few of their
/// polling periods.
const OBSERVERS_GRACE: Duration = Duration::from_millis(500);

/// Rates are taken over this much time: the kernel counts CPU in 10-ms ticks, which over
/// one publication period (200 ms) would show a stage using 2 % as 0 or 5 %.
const RATE_WINDOW: Duration = Duration::from_secs(1);

/// A stage's counters at one publication.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Sample {
    at: Instant,
    pid: u32,
    frames_done: u64,
    cpu_s: f64,
}

impl Sample {
    /// Frames per second and CPU % of one core since `before`, if it is the same process
    /// (a restarted stage starts its rates again).
    fn rates_since(&self, before: Option<&Sample>) -> (f64, f64) {
        match before {
            Some(b) if b.pid == self.pid && self.at > b.at => {
                let dt_s = (self.at - b.at).as_secs_f64();
                (self.frames_done.saturating_sub(b.frames_done) as f64 / dt_s, (self.cpu_s - b.cpu_s).max(0.0) / dt_s * 100.0)
            }
            _ => (0.0, 0.0),
        }
    }
}

impl Rates {
    /// A stage's rates over the last closed window; a new process starts a new window.
    fn of(&mut self, stage: Stage, now: Sample) -> (f64, f64) {
        let entry = self.0.entry(stage).or_insert((now, (0.0, 0.0)));
        if entry.0.pid != now.pid {
            *entry = (now, (0.0, 0.0));
        } else if now.at.saturating_duration_since(entry.0.at) >= RATE_WINDOW {
            *entry = (now, now.rates_since(Some(&entry.0)));
        }
        entry.1
    }
}

impl Telemetry {
    pub(super) fn open(bus: &Bus) -> Result<Telemetry, BusError> {
        Ok(Telemetry { out: bus.outbox::<StatusFrame>(&icd::services::STATUS, 1)?, published: 0, last_at: None, rates: Rates::default() })
    }

    fn due(&self, now: Instant) -> bool {
        self.last_at.is_none_or(|t| now.saturating_duration_since(t) >= Duration::from_millis(STATUS_PERIOD_MS))
    }
}

/// The navigation part of a status from the latest output; `condemned`: sensors the
/// calibrator put out for good.
pub(super) fn nav_status(n: &NavFrame, condemned: icd::frames::SensorMask) -> NavStatus {
    let f = crate::report::FinalNav::of(n);
    NavStatus {
        seq: n.seq,
        t_ns: n.t_ns,
        altitude_km: f.altitude_km,
        speed_mps: f.speed_mps,
        apogee_km: f.elements.apogee_km,
        perigee_km: f.elements.perigee_km,
        inclination_deg: f.elements.inclination_deg,
        isolated: n.isolated | condemned,
        fdi_mode: n.fdi_mode,
        coasting: n.coasting,
        valid: 1,
        _pad: [0; 4],
    }
}

/// A report event as a status line.
pub(super) fn event_line(e: &Event) -> EventLine {
    let mut line = EventLine { t_s: e.t_s, seq: e.seq, sensor: e.sensor.unwrap_or(0), ..EventLine::default() };
    put_text(&mut line.kind, &e.kind);
    put_text(&mut line.process, e.process.as_deref().unwrap_or(""));
    put_text(&mut line.detail, &e.detail);
    line
}

impl Flight<'_> {
    /// Publishes the status when one is due (always for a phase other than flying).
    pub(super) fn publish_status(&mut self, phase: FlightPhase) {
        let now = Instant::now();
        if phase == FlightPhase::Flying && !self.telemetry.due(now) {
            return;
        }
        let status = self.status(phase, now);
        let t = &mut self.telemetry;
        t.last_at = Some(now);
        t.published += 1;
        if let Err(e) = t.out.send(&[status]) {
            tracing::warn!("the status could not be published ({e}); the next one is tried");
        }
    }

    /// After the last status (phase over): gives the observers up to [`OBSERVERS_GRACE`]
    /// to let go of the run's status service before its files are removed (one polls every
    /// 100 ms; a stopped one is not waited for longer).
    pub(super) fn let_observers_go(&self) {
        let began = Instant::now();
        while self.telemetry.out.subscribers() > 0 && began.elapsed() < OBSERVERS_GRACE {
            std::thread::sleep(Duration::from_millis(10));
        }
        let left = self.telemetry.out.subscribers();
        if left > 0 {
            tracing::warn!(observers = left, "observers still attached to the run's status as its files are removed");
        }
    }

    fn status(&mut self, phase: FlightPhase, now: Instant) -> StatusFrame {
        let run = &self.plan.run;
        let mut s = StatusFrame {
            t_mono_ns: icd::frames::monotonic_ns(),
            number: self.telemetry.published,
            frames_navigated: self.recorder.navigated(),
            frames_total: run.frames_total(),
            frames_late: self.recorder.frames_late(),
            supervisor_pid: std::process::id(),
            phase: phase as u32,
            pace: (run.pace == Pace::Realtime) as u32,
            events_total: self.recorder.events_total() as u32,
            sensor_rate_hz: run.scenario.rate_hz,
            supervisor_restarts: self.recorder.supervisor_restarts(),
            ..StatusFrame::default()
        };
        put_text(&mut s.run_id, &run.run_id);
        put_text(&mut s.scenario, &run.scenario.name);
        for (slot, stage) in s.stages.iter_mut().zip(Stage::GRAPH) {
            *slot =
                StageStatus { stage: stage as u32, state: NO_HEARTBEAT, restarts: self.tracker.restarts(stage), ..StageStatus::default() };
            let (Some(h), Some(heard)) = (self.health.heartbeat(stage).copied(), self.health.heard_at(stage)) else { continue };
            let cpu_s = bench::cpu::process_cpu_s(h.pid).unwrap_or(0.0);
            let sample = Sample { at: now, pid: h.pid, frames_done: h.frames_done, cpu_s };
            let (frames_per_s, cpu_percent) = self.telemetry.rates.of(stage, sample);
            slot.state = h.state;
            slot.pid = h.pid;
            slot.frames_done = h.frames_done;
            slot.deadline_misses = h.deadline_misses;
            slot.frames_per_s = frames_per_s;
            slot.cpu_percent = cpu_percent;
            slot.heartbeat_age_ms = now.saturating_duration_since(heard).as_secs_f64() * 1e3;
        }
        let correction = self.recorder.latest_correction();
        let last_nav = self.recorder.last_nav();
        for (i, sensor) in s.sensors.iter_mut().enumerate() {
            *sensor =
                SensorStatus { weight: last_nav.map_or(0.0, |n| n.weights[i]), c0_mps2: correction.dc0_mps2[i], c1: correction.dc1[i] };
        }
        if let Some(n) = last_nav {
            s.nav = nav_status(&n, correction.condemn);
        }
        let events = self.recorder.latest_events(STATUS_EVENTS);
        for (slot, e) in s.events.iter_mut().zip(&events) {
            *slot = event_line(e);
        }
        s.events_shown = events.len() as u32;
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_taken_over_the_period_and_start_again_with_a_new_process() {
        let t0 = Instant::now();
        let before = Sample { at: t0, pid: 7, frames_done: 1000, cpu_s: 2.0 };
        let now = Sample { at: t0 + Duration::from_millis(200), pid: 7, frames_done: 1200, cpu_s: 2.05 };
        let (fps, cpu) = now.rates_since(Some(&before));
        assert!((fps - 1000.0).abs() < 1e-6, "{fps}");
        assert!((cpu - 25.0).abs() < 1e-6, "{cpu}");
        assert_eq!(now.rates_since(None), (0.0, 0.0));
        assert_eq!(Sample { pid: 8, ..now }.rates_since(Some(&before)), (0.0, 0.0), "a restarted stage");
        assert_eq!(Sample { at: t0, ..now }.rates_since(Some(&before)), (0.0, 0.0), "no time between");
    }

    #[test]
    fn rates_are_those_of_the_last_whole_window() {
        let t0 = Instant::now();
        let mut t = Rates::default();
        let at =
            |ms: u64, pid: u32, frames: u64, cpu_s: f64| Sample { at: t0 + Duration::from_millis(ms), pid, frames_done: frames, cpu_s };
        let s = Stage::Navigator;
        assert_eq!(t.of(s, at(0, 7, 0, 0.0)), (0.0, 0.0), "no window closed yet");
        assert_eq!(t.of(s, at(600, 7, 240, 0.01)), (0.0, 0.0));
        let (fps, cpu) = t.of(s, at(1000, 7, 400, 0.02));
        assert!((fps - 400.0).abs() < 1e-9 && (cpu - 2.0).abs() < 1e-9, "{fps} {cpu}");
        assert_eq!(t.of(s, at(1400, 7, 560, 0.03)), (fps, cpu), "kept until the next window closes");
        assert_eq!(t.of(s, at(1500, 8, 0, 0.0)), (0.0, 0.0), "a restarted stage: a new window");
    }

    #[test]
    fn the_navigation_status_is_the_outputs_altitude_speed_and_elements() {
        // A circular equatorial orbit 400 km up: v = sqrt(mu / r).
        let r = icd::earth::RE_M + 400e3;
        let v = (icd::earth::MU_M3PS2 / r).sqrt();
        let n = NavFrame { seq: 9, t_ns: 5, r_eci_m: [r, 0.0, 0.0], v_eci_mps: [0.0, v, 0.0], isolated: 0b10, ..NavFrame::default() };
        let s = nav_status(&n, 0b100);
        assert!((s.altitude_km - 400.0).abs() < 1e-9 && (s.speed_mps - v).abs() < 1e-9);
        assert!((s.apogee_km - 400.0).abs() < 1e-3 && (s.perigee_km - 400.0).abs() < 1e-3, "{s:?}");
        assert!(s.inclination_deg.abs() < 1e-9);
        assert_eq!((s.seq, s.t_ns, s.isolated, s.valid), (9, 5, 0b110, 1), "out: isolated or condemned");
    }

    #[test]
    fn an_event_line_carries_the_events_fields() {
        let e = Event {
            t_s: 1.5,
            kind: "restart".into(),
            sensor: Some(3),
            process: Some("navigator".into()),
            detail: "x".repeat(500),
            seq: 600,
        };
        let l = event_line(&e);
        assert_eq!((l.t_s, l.seq, l.sensor), (1.5, 600, 3));
        assert_eq!((text_of(&l.kind), text_of(&l.process)), ("restart".to_string(), "navigator".to_string()));
        assert!(text_of(&l.detail).ends_with('…') && text_of(&l.detail).len() <= EVENT_DETAIL_BYTES);
        assert_eq!(event_line(&Event { sensor: None, process: None, ..e }).sensor, 0);
    }
}
