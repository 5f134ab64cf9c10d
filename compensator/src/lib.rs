//! The compensator stage: turns raw accelerometer outputs into specific force by inverting
//! the sensor model `M = c0 + (1 + c1)·a + c2·a²` with the current coefficient set — the
//! ground calibration plus the newest accepted in-flight correction. A correction
//! ([`CoeffUpdate`]) names the frame from which it applies; the set is swapped exactly
//! there, so the feedback loop is deterministic however the processes are scheduled.
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

use icd::ACCELS;
use icd::calibration::{GroundCalibration, MAX_C0_MPS2, MAX_C1, MAX_C2_PER_MPS2};
use icd::frames::{ALL_ACCELS, CoeffUpdate, CompFrame, EventFrame, EventKind, RawFrame, SensorMask};
use icd::guard::{BadFrameCause, FrameGuard, MAX_FLIGHT_FRAMES};
use icd::stage::Stage;
use std::collections::VecDeque;

/// Outputs beyond this are outside any accelerometer's range: the sample is unusable.
pub use icd::guard::ACCEL_RANGE_MPS2;

/// Why an update was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rejection {
    NotFinite,
    /// Total coefficients would leave the plausible range of the ground calibration file.
    BeyondLimits {
        sensor: usize,
    },
    /// Not newer than the newest update already accepted.
    Stale {
        have: u32,
    },
    /// Takes effect at a frame already compensated.
    TooLate {
        next_seq: u64,
    },
    /// Names sensors the hexad does not have (bits past the sixth).
    UnknownSensors {
        mask: SensorMask,
    },
    /// Names a frame (its watermark or its effective frame) no flight can have.
    OutsideAnyFlight {
        seq: u64,
    },
}

/// Total coefficients of the six sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoeffSet {
    pub version: u32,
    /// Sensors beyond correction, out of the solution for good.
    pub condemned: SensorMask,
    pub c0_mps2: [f64; ACCELS],
    pub c1: [f64; ACCELS],
    pub c2_per_mps2: [f64; ACCELS],
}

impl CoeffSet {
    fn from_ground(g: &GroundCalibration) -> CoeffSet {
        CoeffSet {
            version: 0,
            condemned: 0,
            c0_mps2: std::array::from_fn(|i| g.sensor(i).c0_mps2),
            c1: std::array::from_fn(|i| g.sensor(i).c1),
            c2_per_mps2: std::array::from_fn(|i| g.sensor(i).c2_per_mps2),
        }
    }

    fn with_correction(g: &GroundCalibration, u: &CoeffUpdate) -> CoeffSet {
        let base = CoeffSet::from_ground(g);
        CoeffSet {
            version: u.version,
            condemned: u.condemn,
            c0_mps2: std::array::from_fn(|i| base.c0_mps2[i] + u.dc0_mps2[i]),
            c1: std::array::from_fn(|i| base.c1[i] + u.dc1[i]),
            c2_per_mps2: std::array::from_fn(|i| base.c2_per_mps2[i] + u.dc2_per_mps2[i]),
        }
    }

    /// Inverts the sensor model for sensor `i`: the root of c2·a² + (1 + c1)·a + c0 − M = 0
    /// that tends to (M − c0)/(1 + c1) as c2 → 0, in the cancellation-free form.
    pub fn invert(&self, i: usize, m: f64) -> Option<f64> {
        let d = m - self.c0_mps2[i];
        let b = 1.0 + self.c1[i];
        let c2 = self.c2_per_mps2[i];
        if c2 == 0.0 {
            return Some(d / b);
        }
        let disc = b * b + 4.0 * c2 * d;
        (disc >= 0.0).then(|| 2.0 * d / (b + disc.sqrt()))
    }
}

#[derive(Clone)]
pub struct Compensator {
    ground: GroundCalibration,
    current: CoeffSet,
    /// Accepted updates not yet in effect, in effective-seq order.
    pending: VecDeque<CoeffUpdate>,
    newest_version: u32,
    /// Every update accepted, so that a repeat is known for one.
    accepted: Vec<CoeffUpdate>,
    guard: FrameGuard,
    /// The calibrator has worked on every frame before this one.
    watermark: u64,
    /// With the feedback loop closed: frames of slack between the calibrator and us.
    loop_latency: Option<u64>,
    /// Sensors that were unusable in the previous frame (one event per episode).
    was_invalid: SensorMask,
}

impl Compensator {
    pub fn new(ground: &GroundCalibration) -> Compensator {
        Compensator {
            ground: ground.clone(),
            current: CoeffSet::from_ground(ground),
            // Made before the flight (no allocation in it): updates wait at most a
            // calibration latency, and a flight accepts tens of them.
            pending: VecDeque::with_capacity(64),
            newest_version: 0,
            accepted: Vec::with_capacity(1024),
            guard: FrameGuard::default(),
            watermark: 0,
            loop_latency: None,
            was_invalid: 0,
        }
    }

    /// A compensator in a closed calibration loop: it compensates frame s only once the
    /// calibrator's watermark w satisfies s < w + `latency`, so every update that can apply
    /// to s is already in hand — the same result however the processes are scheduled.
    pub fn in_loop(ground: &GroundCalibration, latency: u64) -> Compensator {
        Compensator { loop_latency: Some(latency), ..Compensator::new(ground) }
    }

    /// A restarted compensator: takes up the flight at `from_seq` with every update the
    /// calibrator decided so far (each applies from its own effective frame, as before the
    /// restart) and the calibrator's latest watermark.
    pub fn resumed(mut self, from_seq: u64, updates: &[CoeffUpdate], watermark_seq: u64) -> Compensator {
        // Offered before the frame guard moves: an update whose frame has passed is in
        // effect from the first frame compensated, not too late.
        for u in updates {
            if let Err(e) = self.offer(u) {
                tracing::warn!(version = u.version, "an update recorded before the restart is refused again: {e:?}");
            }
        }
        // What was in effect before `from_seq` is put in effect now, without an event: the
        // process before the restart raised it (a coeff_update raised again at the first
        // frame would be a second one in the flight's events).
        while self.take_effect_before(from_seq).is_some() {}
        self.guard.seq = icd::guard::SeqGuard::starting_at(from_seq);
        self.watermark = self.watermark.max(watermark_seq.min(MAX_FLIGHT_FRAMES));
        self
    }

    /// Holds every raw frame's sample interval to the flight's own (`dt_ns`): the
    /// compensator is the graph's front door for sensor data.
    pub fn with_sample_interval_ns(mut self, dt_ns: u64) -> Compensator {
        self.guard = self.guard.with_nominal_dt_ns(dt_ns);
        self
    }

    /// Whether frame `seq` may be compensated now.
    pub fn ready_for(&self, seq: u64) -> bool {
        self.loop_latency.is_none_or(|l| seq < self.watermark.saturating_add(l))
    }

    /// Opens the loop (the calibrator is gone for good): compensate with what is in hand.
    pub fn release_loop(&mut self) {
        self.loop_latency = None;
    }

    /// Compensates, in order, every waiting frame the loop allows; the rest keeps waiting.
    pub fn step_ready(&mut self, waiting: &mut VecDeque<RawFrame>, out: &mut Vec<CompFrame>, events: &mut Vec<EventFrame>) {
        while let Some(raw) = waiting.front() {
            if !self.ready_for(raw.seq) {
                break;
            }
            let raw = waiting.pop_front().expect("front");
            out.extend(self.step(&raw, events));
        }
    }

    pub fn coefficients(&self) -> &CoeffSet {
        &self.current
    }

    /// Takes the calibrator's watermark, and validates an in-flight update (if it carries
    /// one) and queues it for its effective frame.
    pub fn offer(&mut self, u: &CoeffUpdate) -> Result<(), Rejection> {
        if u.watermark_seq > MAX_FLIGHT_FRAMES {
            return Err(Rejection::OutsideAnyFlight { seq: u.watermark_seq });
        }
        self.watermark = self.watermark.max(u.watermark_seq);
        if !u.is_decision() {
            return Ok(());
        }
        let unknown = (u.sensors | u.condemn) & !ALL_ACCELS;
        if unknown != 0 {
            return Err(Rejection::UnknownSensors { mask: unknown });
        }
        if u.effective_seq >= MAX_FLIGHT_FRAMES {
            return Err(Rejection::OutsideAnyFlight { seq: u.effective_seq });
        }
        let all = u.dc0_mps2.iter().chain(&u.dc1).chain(&u.dc2_per_mps2);
        if !all.clone().all(|x| x.is_finite()) {
            return Err(Rejection::NotFinite);
        }
        if self.accepted.contains(u) {
            // A repeat (the calibrator sends its updates again to a restarted compensator).
            return Ok(());
        }
        if u.version <= self.newest_version {
            return Err(Rejection::Stale { have: self.newest_version });
        }
        if u.effective_seq < self.guard.seq.next() {
            return Err(Rejection::TooLate { next_seq: self.guard.seq.next() });
        }
        let total = CoeffSet::with_correction(&self.ground, u);
        for i in 0..ACCELS {
            if total.c0_mps2[i].abs() > MAX_C0_MPS2 || total.c1[i].abs() > MAX_C1 || total.c2_per_mps2[i].abs() > MAX_C2_PER_MPS2 {
                return Err(Rejection::BeyondLimits { sensor: i });
            }
        }
        self.newest_version = u.version;
        self.accepted.push(*u);
        // Each update carries the whole correction: a newer one that takes effect no later
        // than an older one still pending supersedes it (an older set must never follow a
        // newer one into effect).
        self.pending.retain(|p| p.effective_seq < u.effective_seq);
        self.pending.push_back(*u);
        Ok(())
    }

    /// Puts in effect the next pending update due before frame `seq`, if any, and returns it.
    fn take_effect_before(&mut self, seq: u64) -> Option<CoeffUpdate> {
        let u = self.pending.pop_front_if(|u| u.effective_seq < seq)?;
        self.current = CoeffSet::with_correction(&self.ground, &u);
        Some(u)
    }

    /// Like [`Compensator::offer`], raising `coeff_rejected` for a refused update.
    pub fn offer_logged(&mut self, u: &CoeffUpdate, events: &mut Vec<EventFrame>) {
        if let Err(why) = self.offer(u) {
            let sensor = match why {
                Rejection::BeyondLimits { sensor } => sensor as u32 + 1,
                _ => 0,
            };
            tracing::warn!(version = u.version, effective_seq = u.effective_seq, ?why, "coefficient update rejected");
            let mut e = EventFrame::new(EventKind::CoeffRejected, Stage::Compensator, u.effective_seq, 0)
                .with_values(u.version as f64, u.effective_seq as f64);
            e.sensor = sensor;
            events.push(e);
        }
    }

    /// Compensates one raw frame; `None` for a frame not to be used (a repeat, a seq
    /// outside any flight). A bad interval or bad gyro increments are replaced (see
    /// [`FrameGuard`]), an unusable accelerometer sample leaves its sensor out of the frame;
    /// each with a `bad_frame` event.
    pub fn step(&mut self, raw: &RawFrame, events: &mut Vec<EventFrame>) -> Option<CompFrame> {
        let admitted = self.guard.admit(raw.seq, raw.t_ns, raw.dt_ns, &raw.gyro_rad, Stage::Compensator, events)?;
        while let Some(u) = self.take_effect_before(raw.seq + 1) {
            events.push(
                EventFrame::new(EventKind::CoeffUpdate, Stage::Compensator, raw.seq, raw.t_ns)
                    .with_values(u.version as f64, u.sensors as f64),
            );
        }
        let mut accel = [0.0; ACCELS];
        let mut valid: SensorMask = 0;
        for (i, a) in accel.iter_mut().enumerate() {
            let m = raw.accel_mps2[i];
            match self.current.invert(i, m).filter(|x| m.is_finite() && x.abs() <= ACCEL_RANGE_MPS2) {
                Some(x) => {
                    *a = x;
                    valid |= 1 << i;
                }
                None => *a = 0.0,
            }
        }
        let invalid = !valid & icd::frames::ALL_ACCELS;
        let newly = invalid & !self.was_invalid;
        for i in (0..ACCELS).filter(|i| newly & (1 << i) != 0) {
            events.push(BadFrameCause::AccelSample.event(Stage::Compensator, raw.seq, raw.t_ns, raw.accel_mps2[i]).with_sensor(i));
        }
        self.was_invalid = invalid;
        Some(CompFrame {
            seq: raw.seq,
            t_ns: raw.t_ns,
            t_emit_ns: raw.t_emit_ns,
            dt_ns: admitted.dt_ns,
            accel_mps2: accel,
            gyro_rad: admitted.gyro_rad,
            coeff_version: self.current.version,
            valid,
            condemned: self.current.condemned,
            _pad: [0; 2],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(seq: u64, accel: [f64; 6]) -> RawFrame {
        RawFrame {
            seq,
            t_ns: seq.saturating_add(1).saturating_mul(2_500_000),
            t_emit_ns: 0,
            dt_ns: 2_500_000,
            accel_mps2: accel,
            gyro_rad: [0.0; 3],
        }
    }

    fn forward(c: &CoeffSet, i: usize, a: f64) -> f64 {
        c.c0_mps2[i] + (1.0 + c.c1[i]) * a + c.c2_per_mps2[i] * a * a
    }

    #[test]
    fn inversion_undoes_the_sensor_model() {
        let comp = Compensator::new(&GroundCalibration::builtin());
        let c = comp.coefficients();
        for i in 0..ACCELS {
            for a in [-300.0, -9.8, 0.0, 1e-3, 23.0, 400.0] {
                let back = c.invert(i, forward(c, i, a)).unwrap();
                assert!((back - a).abs() <= 1e-12 * a.abs().max(1.0), "sensor {i} a {a} back {back}");
            }
        }
    }

    /// A restarted compensator (from frame 10) with the flight's four updates: the two in
    /// effect before frame 10 are its set from the first frame, with no event (the process
    /// before the restart raised theirs); the one due at frame 10 itself and the last raise
    /// their events at their own frames.
    #[test]
    fn a_restarted_compensator_takes_the_set_in_effect_without_raising_its_events_again() {
        let ground = GroundCalibration::builtin();
        let mut updates: Vec<CoeffUpdate> = (1..=4)
            .map(|v| CoeffUpdate { effective_seq: [3, 6, 10, 12][v - 1], version: v as u32, sensors: 0b100, ..Default::default() })
            .collect();
        for (k, u) in updates.iter_mut().enumerate() {
            u.dc0_mps2[2] = 0.01 * (k + 1) as f64;
        }
        let mut before = Compensator::new(&ground);
        let mut restarted = Compensator::new(&ground).resumed(10, &updates, 0);
        let (mut ev_before, mut ev_restarted) = (Vec::new(), Vec::new());
        for u in &updates {
            before.offer(u).unwrap();
        }
        let outs_before: Vec<_> = (0..14).map(|k| before.step(&raw(k, [1.0; 6]), &mut ev_before).unwrap()).collect();
        let outs_restarted: Vec<_> = (10..14).map(|k| restarted.step(&raw(k, [1.0; 6]), &mut ev_restarted).unwrap()).collect();
        assert_eq!(outs_restarted, outs_before[10..]);
        let kept =
            |ev: &[EventFrame]| ev.iter().filter(|e| e.kind == EventKind::CoeffUpdate as u32).map(|e| (e.seq, e.value)).collect::<Vec<_>>();
        assert_eq!(kept(&ev_before), [(3, 1.0), (6, 2.0), (10, 3.0), (12, 4.0)]);
        assert_eq!(kept(&ev_restarted), [(10, 3.0), (12, 4.0)]);
    }

    #[test]
    fn an_update_applies_exactly_at_its_frame() {
        let mut comp = Compensator::new(&GroundCalibration::builtin());
        let mut ev = Vec::new();
        let mut u = CoeffUpdate { effective_seq: 3, version: 1, sensors: 0b100, condemn: 0b1, ..Default::default() };
        u.dc0_mps2[2] = 0.01;
        comp.offer(&u).unwrap();
        let m = [1.0; 6];
        let outs: Vec<_> = (0..5).map(|k| comp.step(&raw(k, m), &mut ev).unwrap()).collect();
        let base = outs[0].accel_mps2[2];
        assert_eq!(outs[2].accel_mps2[2], base);
        assert_eq!(outs[2].coeff_version, 0);
        assert_eq!(outs[3].coeff_version, 1);
        assert_eq!((outs[2].condemned, outs[3].condemned), (0, 0b1));
        // 0.01 m/s² more bias removed, divided by the scale factor of sensor 3.
        let c1 = GroundCalibration::builtin().sensor(2).c1;
        assert!((base - outs[3].accel_mps2[2] - 0.01 / (1.0 + c1)).abs() < 1e-6);
        assert_eq!(outs[4].accel_mps2[0], outs[0].accel_mps2[0]);
        assert_eq!(ev.iter().filter(|e| e.kind == EventKind::CoeffUpdate as u32).count(), 1);
        assert_eq!(ev[0].seq, 3);
    }

    #[test]
    fn in_the_loop_a_frame_waits_for_the_calibrator_watermark() {
        let mut comp = Compensator::in_loop(&GroundCalibration::builtin(), 4);
        assert!(comp.ready_for(3) && !comp.ready_for(4));
        comp.offer(&CoeffUpdate { watermark_seq: 10, ..Default::default() }).unwrap();
        assert!(comp.ready_for(13) && !comp.ready_for(14));
        // A watermark never goes back.
        comp.offer(&CoeffUpdate { watermark_seq: 2, ..Default::default() }).unwrap();
        assert!(comp.ready_for(13));
        assert!(Compensator::new(&GroundCalibration::builtin()).ready_for(1_000_000));
    }

    #[test]
    fn waiting_frames_go_out_as_the_watermark_allows() {
        let mut comp = Compensator::in_loop(&GroundCalibration::builtin(), 2);
        let mut waiting: VecDeque<_> = (0..5).map(|k| raw(k, [1.0; 6])).collect();
        let (mut out, mut ev) = (Vec::new(), Vec::new());
        comp.step_ready(&mut waiting, &mut out, &mut ev);
        assert_eq!(out.iter().map(|c| c.seq).collect::<Vec<_>>(), [0, 1]);
        comp.offer(&CoeffUpdate { watermark_seq: 2, ..Default::default() }).unwrap();
        comp.step_ready(&mut waiting, &mut out, &mut ev);
        assert_eq!(out.len(), 4);
        comp.release_loop();
        comp.step_ready(&mut waiting, &mut out, &mut ev);
        assert_eq!(out.len(), 5);
    }

    #[test]
    fn bad_updates_are_rejected_with_an_event() {
        let mut comp = Compensator::new(&GroundCalibration::builtin());
        let mut ev = Vec::new();
        let mut huge = CoeffUpdate { effective_seq: 10, version: 1, sensors: 1, ..Default::default() };
        huge.dc0_mps2[0] = 5.0;
        assert_eq!(comp.offer(&huge), Err(Rejection::BeyondLimits { sensor: 0 }));
        let mut nan = CoeffUpdate { effective_seq: 10, version: 1, sensors: 1 << 3, ..Default::default() };
        nan.dc1[3] = f64::NAN;
        assert_eq!(comp.offer(&nan), Err(Rejection::NotFinite));
        let ok = CoeffUpdate { effective_seq: 10, version: 2, sensors: 1, ..Default::default() };
        comp.offer(&ok).unwrap();
        assert_eq!(
            comp.offer(&CoeffUpdate { version: 2, effective_seq: 11, sensors: 1, ..Default::default() }),
            Err(Rejection::Stale { have: 2 })
        );
        comp.step(&raw(0, [0.0; 6]), &mut ev);
        assert_eq!(
            comp.offer(&CoeffUpdate { version: 3, effective_seq: 0, sensors: 1, ..Default::default() }),
            Err(Rejection::TooLate { next_seq: 1 })
        );
        comp.offer_logged(&huge, &mut ev);
        assert_eq!(ev.last().unwrap().kind, EventKind::CoeffRejected as u32);
    }

    /// Every coefficient of an update is added to the ground calibration's (c0, 1 + c1, c2)
    /// and the model inverted with them: outputs made by that model come back as the input,
    /// on a sensor whose ground scale factor and second order are not zero.
    #[test]
    fn an_update_of_all_three_coefficients_is_inverted_exactly() {
        let mut ground = GroundCalibration::builtin();
        ground.accel[4].c1 = 2e-3;
        ground.accel[4].c2_per_mps2 = 1e-5;
        let mut comp = Compensator::new(&ground);
        let mut u = CoeffUpdate { effective_seq: 1, version: 1, sensors: 1 << 4, ..Default::default() };
        (u.dc0_mps2[4], u.dc1[4], u.dc2_per_mps2[4]) = (0.02, 3e-3, 4e-5);
        comp.offer(&u).unwrap();
        let total = CoeffSet::with_correction(&ground, &u);
        assert_eq!((total.c0_mps2[4], total.c1[4], total.c2_per_mps2[4]), (ground.accel[4].c0_mps2 + 0.02, 5e-3, 5e-5));
        let mut ev = Vec::new();
        for (seq, a) in [(0u64, 30.0), (1, 30.0), (2, -12.0)] {
            let c = comp.coefficients().clone();
            let m = forward(&total, 4, a);
            let out = comp.step(&raw(seq, [m; 6]), &mut ev).unwrap();
            if seq == 0 {
                assert!((out.accel_mps2[4] - c.invert(4, m).unwrap()).abs() < 1e-15);
            } else {
                assert!((out.accel_mps2[4] - a).abs() < 1e-12, "seq {seq}: {} for {a}", out.accel_mps2[4]);
            }
        }
        // Scale alone (c2 = 0: the linear branch of the inversion).
        let mut linear = CoeffSet::from_ground(&ground);
        linear.c2_per_mps2[4] = 0.0;
        assert!((linear.invert(4, forward(&linear, 4, 25.0)).unwrap() - 25.0).abs() < 1e-12);
    }

    /// The limits of a correction (icd::calibration: |c0| ≤ 0.5 m/s², |c1| ≤ 5 %,
    /// |c2| ≤ 1e-3 per m/s²), each alone and at its edge: a total at the limit is taken, one
    /// beyond it refused, and the event names the sensor (1-based).
    #[test]
    fn each_limit_is_enforced_alone_and_at_its_edge() {
        let ground = {
            let mut g = GroundCalibration::builtin();
            for a in &mut g.accel {
                (a.c0_mps2, a.c1, a.c2_per_mps2) = (0.0, 0.0, 0.0);
            }
            g
        };
        let limits: [(usize, fn(&mut CoeffUpdate, f64)); 3] = [
            (0, |u, x| u.dc0_mps2[3] = x * MAX_C0_MPS2),
            (1, |u, x| u.dc1[3] = x * MAX_C1),
            (2, |u, x| u.dc2_per_mps2[3] = x * MAX_C2_PER_MPS2),
        ];
        for (which, set) in limits {
            for (x, ok) in [(1.0, true), (-1.0, true), (1.01, false), (-1.01, false)] {
                let mut comp = Compensator::new(&ground);
                let mut u = CoeffUpdate { effective_seq: 5, version: 1, sensors: 1 << 3, ..Default::default() };
                set(&mut u, x);
                let got = comp.offer(&u);
                assert_eq!(got.is_ok(), ok, "coefficient {which} at {x} of its limit: {got:?}");
                if !ok {
                    assert_eq!(got, Err(Rejection::BeyondLimits { sensor: 3 }));
                    let mut ev = Vec::new();
                    comp.offer_logged(&u, &mut ev);
                    assert_eq!((ev[0].kind, ev[0].sensor), (EventKind::CoeffRejected as u32, 4));
                }
            }
        }
    }

    /// The edges of admission: a watermark may reach the last frame any flight has (it names
    /// the next seq) but not pass it; an update may take effect at the very next frame; an
    /// unknown sensor is refused even when named both to correct and to condemn.
    #[test]
    fn admission_holds_at_its_edges() {
        let mut comp = Compensator::in_loop(&GroundCalibration::builtin(), 4);
        assert!(comp.offer(&CoeffUpdate { watermark_seq: MAX_FLIGHT_FRAMES, ..Default::default() }).is_ok());
        assert_eq!(
            comp.offer(&CoeffUpdate { watermark_seq: MAX_FLIGHT_FRAMES + 1, ..Default::default() }),
            Err(Rejection::OutsideAnyFlight { seq: MAX_FLIGHT_FRAMES + 1 })
        );
        let both = CoeffUpdate { effective_seq: 10, version: 1, sensors: 1 << 6, condemn: 1 << 6, ..Default::default() };
        assert_eq!(comp.offer(&both), Err(Rejection::UnknownSensors { mask: 1 << 6 }));
        let mut comp = Compensator::new(&GroundCalibration::builtin());
        let mut ev = Vec::new();
        comp.step(&raw(0, [0.0; 6]), &mut ev);
        let next = CoeffUpdate { effective_seq: 1, version: 1, sensors: 1, ..Default::default() };
        assert_eq!(comp.offer(&next), Ok(()));
        assert_eq!(comp.step(&raw(1, [0.0; 6]), &mut ev).unwrap().coeff_version, 1);
    }

    /// A newer update that takes effect before an older one still pending supersedes it: the
    /// older set never comes into effect after the newer.
    #[test]
    fn a_newer_update_supersedes_an_older_one_still_pending() {
        let mut comp = Compensator::new(&GroundCalibration::builtin());
        comp.offer(&CoeffUpdate { effective_seq: 6, version: 1, sensors: 1, ..Default::default() }).unwrap();
        comp.offer(&CoeffUpdate { effective_seq: 3, version: 2, sensors: 1, ..Default::default() }).unwrap();
        comp.offer(&CoeffUpdate { effective_seq: 8, version: 3, sensors: 1, ..Default::default() }).unwrap();
        // One for the same frame: it replaces the one pending there, no set comes and goes.
        comp.offer(&CoeffUpdate { effective_seq: 8, version: 4, sensors: 1, ..Default::default() }).unwrap();
        let mut ev = Vec::new();
        let versions: Vec<u32> = (0..10).map(|k| comp.step(&raw(k, [0.0; 6]), &mut ev).unwrap().coeff_version).collect();
        assert_eq!(versions, [0, 0, 0, 2, 2, 2, 2, 2, 4, 4]);
        let in_effect: Vec<u64> = ev.iter().filter(|e| e.kind == EventKind::CoeffUpdate as u32).map(|e| e.seq).collect();
        assert_eq!(in_effect, [3, 8], "one set into effect at each of its frames");
    }

    #[test]
    fn updates_for_sensors_it_does_not_have_or_frames_no_flight_has_are_rejected() {
        let mut comp = Compensator::in_loop(&GroundCalibration::builtin(), 4);
        let unknown = CoeffUpdate { effective_seq: 10, version: 1, sensors: 0b100_0001, ..Default::default() };
        assert_eq!(comp.offer(&unknown), Err(Rejection::UnknownSensors { mask: 0b100_0000 }));
        let condemn_unknown = CoeffUpdate { effective_seq: 10, version: 1, condemn: 0x80, ..Default::default() };
        assert_eq!(comp.offer(&condemn_unknown), Err(Rejection::UnknownSensors { mask: 0x80 }));
        let far = CoeffUpdate { effective_seq: u64::MAX, version: 1, sensors: 1, ..Default::default() };
        assert_eq!(comp.offer(&far), Err(Rejection::OutsideAnyFlight { seq: u64::MAX }));
        // A watermark past any flight would wrap `watermark + latency` and stop the loop for
        // good: refused, and the loop keeps its watermark.
        let wm = CoeffUpdate { watermark_seq: u64::MAX, ..Default::default() };
        assert_eq!(comp.offer(&wm), Err(Rejection::OutsideAnyFlight { seq: u64::MAX }));
        assert!(comp.ready_for(3) && !comp.ready_for(4));
        assert_eq!(comp.coefficients().version, 0, "nothing refused took effect");
    }

    #[test]
    fn a_bad_interval_or_gyro_increment_is_replaced_with_an_event() {
        let mut comp = Compensator::new(&GroundCalibration::builtin()).with_sample_interval_ns(2_500_000);
        let mut ev = Vec::new();
        let mut r = raw(0, [1.0; 6]);
        r.dt_ns = 0;
        r.gyro_rad = [f64::INFINITY, 0.0, 0.0];
        let c = comp.step(&r, &mut ev).unwrap();
        assert_eq!((c.dt_ns, c.gyro_rad), (2_500_000, [0.0; 3]));
        let causes: Vec<_> = ev.iter().map(|e| (e.kind, icd::guard::BadFrameCause::from_code(e.value2))).collect();
        let bad = EventKind::BadFrame as u32;
        assert_eq!(causes, [(bad, Some(BadFrameCause::SampleInterval)), (bad, Some(BadFrameCause::Gyro))]);
        // A seq no flight has is not compensated and does not move the flight on.
        assert!(comp.step(&raw(u64::MAX, [1.0; 6]), &mut ev).is_none());
        assert!(comp.step(&raw(1, [1.0; 6]), &mut ev).is_some());
    }

    #[test]
    fn nan_and_out_of_range_samples_are_flagged_once() {
        let mut comp = Compensator::new(&GroundCalibration::builtin());
        let mut ev = Vec::new();
        let c = comp.step(&raw(0, [1.0, f64::NAN, 1.0, 1e6, 1.0, 1.0]), &mut ev).unwrap();
        assert_eq!(c.valid, 0b11_0101);
        assert_eq!(ev.len(), 2);
        comp.step(&raw(1, [1.0, f64::NAN, 1.0, 1e6, 1.0, 1.0]), &mut ev).unwrap();
        assert_eq!(ev.len(), 2, "a persisting bad sensor is one event");
    }

    #[test]
    fn gaps_are_reported_and_repeats_dropped() {
        let mut comp = Compensator::new(&GroundCalibration::builtin());
        let mut ev = Vec::new();
        comp.step(&raw(0, [1.0; 6]), &mut ev).unwrap();
        assert!(comp.step(&raw(0, [1.0; 6]), &mut ev).is_none());
        comp.step(&raw(5, [1.0; 6]), &mut ev).unwrap();
        let kinds: Vec<_> = ev.iter().map(|e| e.kind).collect();
        assert_eq!(kinds, [EventKind::BadFrame as u32, EventKind::FrameGap as u32]);
        assert_eq!(ev[1].value, 4.0);
    }
}
