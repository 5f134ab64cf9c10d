//! Every stage's input admission fed adversarial frames (NaN, ±inf, 1e300, subnormals,
//! out-of-order and repeated seq, zero or huge dt_ns, coefficient updates for unknown
//! sensors or absurd values): no panic, every output sane, every refusal an event.

use crate::frames::*;
use crate::{FULL, SHORT, cases, config, report, took};
use calibrator::{Calibrator, CalibratorConfig};
use compensator::Compensator;
use fdi_weigher::{Weigher, WeigherConfig};
use icd::calibration::{GroundCalibration, MAX_C0_MPS2, MAX_C1, MAX_C2_PER_MPS2};
use icd::frames::{ALL_ACCELS, EventFrame, EventKind, FdiMode};
use icd::guard::{ACCEL_RANGE_MPS2, BadFrameCause, MAX_FLIGHT_FRAMES, MAX_GYRO_INCREMENT_RAD, plausible_accel_mps2};
use navigator::Navigator;
use proptest::prelude::*;
use proptest::test_runner::TestRunner;
use std::time::Instant;

/// Runs `property` on `cases` generated inputs; a failure panics with the smallest input
/// proptest shrank it to (and is kept for the next runs).
fn check<S: Strategy>(cases: u32, strategy: S, property: impl Fn(S::Value) -> Result<(), TestCaseError>) {
    let mut cfg = config(cases);
    cfg.source_file = Some(file!());
    if let Err(e) = TestRunner::new(cfg).run(&strategy, property) {
        panic!("{e}");
    }
}

fn raised(events: &[EventFrame], cause: BadFrameCause) -> bool {
    events.iter().any(|e| e.kind == EventKind::BadFrame as u32 && BadFrameCause::from_code(e.value2) == Some(cause))
}

fn scenario() -> icd::scenario::Scenario {
    icd::scenario::Scenario::load("gto-bias-10mg").unwrap().0
}

/// The flight of [`scenario`] (its steering solved once, not per case).
fn plan() -> supervisor::plan::FlightPlan {
    supervisor::plan::FlightPlan::new(scenario(), None, icd::run::Pace::Fast).unwrap()
}

/// Tracks the guard's promise from outside: which seq is expected, and whether the last
/// admitted frame's interval and gyros were bad (an episode raises one event).
#[derive(Default)]
struct Episodes {
    next: u64,
    dt_bad: bool,
    gyro_bad: bool,
}

impl Episodes {
    /// Whether a frame of `seq` is to be used, by the contract (DESIGN §9).
    fn admissible(&self, seq: u64) -> bool {
        seq < MAX_FLIGHT_FRAMES && seq >= self.next
    }

    /// Checks what the stage said of an admitted frame's interval and gyros.
    fn admitted(&mut self, seq: u64, dt_ok: bool, gyro_ok: bool, events: &[EventFrame]) -> Result<(), TestCaseError> {
        prop_assert!(dt_ok || self.dt_bad || raised(events, BadFrameCause::SampleInterval), "seq {seq}: a bad interval with no event");
        prop_assert!(gyro_ok || self.gyro_bad || raised(events, BadFrameCause::Gyro), "seq {seq}: bad gyros with no event");
        self.dt_bad = !dt_ok;
        self.gyro_bad = !gyro_ok;
        self.next = seq + 1;
        Ok(())
    }

    fn refused(&self, seq: u64, events: &[EventFrame]) -> Result<(), TestCaseError> {
        let cause = if seq >= MAX_FLIGHT_FRAMES { BadFrameCause::OutsideAnyFlight } else { BadFrameCause::Repeat };
        prop_assert!(raised(events, cause), "seq {seq} refused without a {cause:?} event");
        Ok(())
    }
}

fn gyro_ok(g: &[f64; 3]) -> bool {
    g.iter().all(|x| x.is_finite() && x.abs() <= MAX_GYRO_INCREMENT_RAD)
}

fn compensator_property(inputs: Vec<CompensatorInput>, in_loop: bool) -> Result<(), TestCaseError> {
    took(inputs.len());
    let ground = GroundCalibration::builtin();
    let latency = 8;
    let mut comp = if in_loop { Compensator::in_loop(&ground, latency) } else { Compensator::new(&ground) }.with_sample_interval_ns(DT_NS);
    let mut seen = Episodes::default();
    let mut bad_sensor = [false; 6];
    let mut watermark = 0u64;
    for input in inputs {
        let mut events = Vec::new();
        match input {
            CompensatorInput::Coeff(u) => {
                let result = comp.offer(&u);
                let unknown = (u.sensors | u.condemn) & !ALL_ACCELS != 0 && (u.sensors | u.condemn) != 0;
                prop_assert!(!(unknown && result.is_ok()), "an update for sensors the hexad lacks was taken: {u:?}");
                if u.watermark_seq <= MAX_FLIGHT_FRAMES {
                    watermark = watermark.max(u.watermark_seq);
                }
                // The loop waits exactly for the watermark: never wrapped, never bypassed.
                let s = seen.next;
                prop_assert_eq!(!in_loop || comp.ready_for(s), !in_loop || s < watermark + latency, "seq {} watermark {}", s, watermark);
            }
            CompensatorInput::Raw(r) => {
                let out = comp.step(&r, &mut events);
                if !seen.admissible(r.seq) {
                    prop_assert!(out.is_none(), "seq {} used though not admissible", r.seq);
                    seen.refused(r.seq, &events)?;
                    continue;
                }
                let c = out.ok_or_else(|| TestCaseError::fail(format!("seq {} admissible but not compensated", r.seq)))?;
                prop_assert_eq!(c.seq, r.seq);
                let dt_ok = r.dt_ns.abs_diff(DT_NS) <= DT_NS / 2;
                prop_assert_eq!(c.dt_ns, if dt_ok { r.dt_ns } else { DT_NS });
                prop_assert!(gyro_ok(&c.gyro_rad));
                seen.admitted(r.seq, dt_ok, gyro_ok(&r.gyro_rad), &events)?;
                prop_assert_eq!(c.valid & !ALL_ACCELS, 0);
                for i in 0..6 {
                    let valid = c.valid & (1 << i) != 0;
                    prop_assert!(
                        if valid { plausible_accel_mps2(c.accel_mps2[i]) } else { c.accel_mps2[i] == 0.0 },
                        "sensor {}: {:?}",
                        i + 1,
                        c
                    );
                    if !r.accel_mps2[i].is_finite() {
                        prop_assert!(!valid, "sensor {}: a sample that is not finite was used", i + 1);
                    }
                    let raised_for = events.iter().any(|e| {
                        e.kind == EventKind::BadFrame as u32
                            && e.sensor == i as u32 + 1
                            && BadFrameCause::from_code(e.value2) == Some(BadFrameCause::AccelSample)
                    });
                    prop_assert!(valid || bad_sensor[i] || raised_for, "sensor {} left out silently", i + 1);
                    bad_sensor[i] = !valid;
                }
            }
        }
        // The coefficient set in force is always one a sensor can have.
        let k = comp.coefficients();
        for i in 0..6 {
            prop_assert!(
                k.c0_mps2[i].abs() <= MAX_C0_MPS2 && k.c1[i].abs() <= MAX_C1 && k.c2_per_mps2[i].abs() <= MAX_C2_PER_MPS2,
                "{:?}",
                k
            );
        }
    }
    Ok(())
}

fn fuzz_compensator(cases: u32) {
    let started = Instant::now();
    check(cases, (compensator_inputs(24), any::<bool>()), |(inputs, in_loop)| compensator_property(inputs, in_loop));
    report("compensator", cases, started);
}

/// The largest gain from accelerometer outputs to the LSE's specific force over any three
/// sensors of the hexad (‖H_S⁻¹‖₂, S a triad of full rank): a weighted LSE solution is a
/// weighted mean of the solutions of its square subsystems (Jacobi's formula), so no
/// solution the weigher makes from samples within the range can exceed this gain × √3 ×
/// the range.
fn largest_triad_gain() -> f64 {
    let h = icd::geometry::hexad_h();
    let mut worst: f64 = 0.0;
    for a in 0..6 {
        for b in a + 1..6 {
            for c in b + 1..6 {
                let hs = nalgebra::Matrix3::from_rows(&[h.row(a).into_owned(), h.row(b).into_owned(), h.row(c).into_owned()]);
                if let Some(inv) = hs.try_inverse() {
                    worst = worst.max(inv.norm());
                }
            }
        }
    }
    worst
}

fn weigher_property(inputs: Vec<WeigherInput>, weighted: bool, gain: f64) -> Result<(), TestCaseError> {
    took(inputs.len());
    let mut s = scenario();
    s.scheme.weighted_lse = weighted;
    s.scheme.in_flight_calibration = weighted;
    let mut w = Weigher::new(WeigherConfig::from_scenario(&s));
    let mut seen = Episodes::default();
    let bound = gain * 3f64.sqrt() * ACCEL_RANGE_MPS2;
    for input in inputs {
        let c = match input {
            WeigherInput::Command(seq, code) => {
                if let Some(cmd) = operator_command(code) {
                    w.command(seq, cmd);
                }
                continue;
            }
            WeigherInput::Comp(c) => c,
        };
        let mut events = Vec::new();
        let out = w.step(&c, &mut events);
        if !seen.admissible(c.seq) {
            prop_assert!(out.is_none());
            seen.refused(c.seq, &events)?;
            continue;
        }
        let e = out.ok_or_else(|| TestCaseError::fail("admissible frame not weighed"))?;
        seen.admitted(c.seq, icd::guard::DT_RANGE_NS.contains(&c.dt_ns), gyro_ok(&c.gyro_rad), &events)?;
        let plausible: u8 = (0..6).filter(|&i| plausible_accel_mps2(c.accel_mps2[i])).map(|i| 1u8 << i).sum();
        prop_assert_eq!(e.used & !(c.valid & plausible & ALL_ACCELS), 0, "a sensor used that was not valid and plausible");
        prop_assert!(e.weights.iter().all(|x| (0.0..=1.0).contains(x)), "{:?}", e.weights);
        if FdiMode::from_code(e.mode) != FdiMode::NoSolution {
            prop_assert!(e.f_body_mps2.iter().all(|f| f.is_finite() && f.abs() <= bound), "{:?} beyond {bound}", e.f_body_mps2);
        }
        prop_assert!(e.parity_chi2.is_finite() && e.fault_estimate_mps2.iter().all(|x| x.is_finite()));
        prop_assert!(gyro_ok(&e.gyro_rad));
    }
    Ok(())
}

fn fuzz_weigher(cases: u32) {
    let started = Instant::now();
    let gain = largest_triad_gain();
    check(cases, (weigher_inputs(24), any::<bool>()), |(inputs, weighted)| weigher_property(inputs, weighted, gain));
    report("fdi-weigher", cases, started);
}

fn calibrator_property(inputs: Vec<(icd::frames::CompFrame, icd::frames::EstFrame, Arrival)>) -> Result<(), TestCaseError> {
    // Each pair is two frames (one when the other is lost).
    took(inputs.iter().map(|(_, _, a)| if matches!(a, Arrival::CompOnly | Arrival::EstOnly) { 1 } else { 2 }).sum());
    let mut cfg = CalibratorConfig::from_scenario(&scenario());
    // Judge and fit often, so that short streams reach the decisions.
    cfg.fit_every = 4;
    let mut cal = Calibrator::new(cfg);
    let (mut version, mut watermark) = (0u32, 0u64);
    for (c, e, arrival) in inputs {
        match arrival {
            Arrival::CompFirst => {
                cal.push_comp(&c);
                cal.push_est(&e);
            }
            Arrival::EstFirst => {
                cal.push_est(&e);
                cal.push_comp(&c);
            }
            Arrival::CompOnly => cal.push_comp(&c),
            Arrival::EstOnly => cal.push_est(&e),
        }
        let (mut out, mut events) = (Vec::new(), Vec::new());
        cal.drain(&mut out, &mut events);
        prop_assert!(cal.next_seq() <= MAX_FLIGHT_FRAMES);
        for u in out {
            prop_assert!(u.watermark_seq >= watermark && u.watermark_seq <= cal.next_seq(), "{:?}", u);
            watermark = u.watermark_seq;
            if u.is_decision() {
                prop_assert!(u.version > version, "versions must increase: {} after {version}", u.version);
                version = u.version;
                prop_assert_eq!((u.sensors | u.condemn) & !ALL_ACCELS, 0);
                prop_assert!(u.dc0_mps2.iter().chain(&u.dc1).chain(&u.dc2_per_mps2).all(|x| x.is_finite()), "{:?}", u);
            }
        }
    }
    Ok(())
}

fn fuzz_calibrator(cases: u32) {
    let started = Instant::now();
    check(cases, calibrator_inputs(24), calibrator_property);
    report("calibrator", cases, started);
}

fn navigator_property(frames: Vec<icd::frames::EstFrame>, alignment: &icd::run::Alignment) -> Result<(), TestCaseError> {
    took(frames.len());
    let mut nav = Navigator::new(alignment);
    let mut seen = Episodes::default();
    let mut force_bad = false;
    for e in frames {
        let mut events = Vec::new();
        let out = nav.step(&e, &mut events);
        if !seen.admissible(e.seq) {
            prop_assert!(out.is_none());
            seen.refused(e.seq, &events)?;
            continue;
        }
        let n = out.ok_or_else(|| TestCaseError::fail("admissible frame not navigated"))?;
        seen.admitted(e.seq, icd::guard::DT_RANGE_NS.contains(&e.dt_ns), gyro_ok(&e.gyro_rad), &events)?;
        prop_assert!(n.r_eci_m.iter().chain(&n.v_eci_mps).all(|x| x.is_finite()), "{:?}", n);
        let q_norm = n.q_body_to_eci.iter().map(|x| x * x).sum::<f64>().sqrt();
        prop_assert!((q_norm - 1.0).abs() < 1e-9, "attitude not a unit quaternion: {q_norm}");
        prop_assert!(n.weights.iter().all(|w| (0.0..=1.0).contains(w)));
        let solved = FdiMode::from_code(e.mode) != FdiMode::NoSolution;
        let force_ok = e.f_body_mps2.iter().all(|f| plausible_accel_mps2(*f));
        if solved && !force_ok {
            prop_assert_eq!(n.coasting, 1, "an unusable specific force was integrated");
            prop_assert!(force_bad || raised(&events, BadFrameCause::SpecificForce), "an unusable specific force with no event");
        }
        force_bad = solved && !force_ok;
    }
    Ok(())
}

fn fuzz_navigator(cases: u32) {
    let started = Instant::now();
    let alignment = plan().run.alignment;
    check(cases, est_frames(24), |frames| navigator_property(frames, &alignment));
    report("navigator", cases, started);
}

/// The supervisor's recorder takes in what the stages send (only the graph's members:
/// `bus::admission`), and whatever that is, its report keeps the contract.
fn recorder_property(inputs: Vec<RecorderInput>, plan: &supervisor::plan::FlightPlan) -> Result<(), TestCaseError> {
    took(inputs.len());
    let mut rec = supervisor::record::FlightRecorder::new(&plan.run, plan.injection_s);
    for i in inputs {
        match i {
            RecorderInput::Truth(t) => rec.on_truth(&t),
            RecorderInput::Nav(n) => rec.on_nav(&n),
            RecorderInput::Event(e) => rec.on_event(&e),
            RecorderInput::Coeff(u) => rec.on_coeff(&u),
        }
    }
    let report = serde_json::to_value(rec.report(&[], "fuzz", Vec::new())).unwrap();
    let broken = tests::Contract::Report.violations(&report);
    prop_assert!(broken.is_empty(), "{:?}", broken);
    Ok(())
}

fn fuzz_recorder(cases: u32) {
    let started = Instant::now();
    let plan = plan();
    check(cases, recorder_inputs(24), |inputs| recorder_property(inputs, &plan));
    report("supervisor recorder", cases, started);
}

#[test]
fn compensator_admission() {
    fuzz_compensator(cases(SHORT));
}

#[test]
fn weigher_admission() {
    fuzz_weigher(cases(SHORT));
}

#[test]
fn calibrator_admission() {
    fuzz_calibrator(cases(SHORT));
}

#[test]
fn navigator_admission() {
    fuzz_navigator(cases(SHORT));
}

#[test]
fn recorder_admission() {
    fuzz_recorder(cases(SHORT / 4));
}

/// At least 10⁶ frames per stage: streams of 1–23 frames, 12 on average (counted in the
/// pass's own report line).
const FULL_STREAMS: u32 = FULL / 11;

#[test]
#[ignore = "the full pass: about a minute per target (FUZZING.md)"]
fn full_compensator_admission() {
    fuzz_compensator(cases(FULL_STREAMS));
}

#[test]
#[ignore = "the full pass"]
fn full_weigher_admission() {
    fuzz_weigher(cases(FULL_STREAMS));
}

#[test]
#[ignore = "the full pass"]
fn full_calibrator_admission() {
    fuzz_calibrator(cases(FULL_STREAMS));
}

#[test]
#[ignore = "the full pass"]
fn full_navigator_admission() {
    fuzz_navigator(cases(FULL_STREAMS));
}

#[test]
#[ignore = "the full pass"]
fn full_recorder_admission() {
    fuzz_recorder(cases(FULL_STREAMS));
}
