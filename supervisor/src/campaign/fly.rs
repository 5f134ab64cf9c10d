//! One run of a campaign: three flights from the same seed — the classical scheme
//! ("without"), the proposed scheme ("with") and the proposed scheme's fault-free twin —
//! in lockstep on one thread. The classical and proposed flights take the very same
//! samples (the scheme is not the emulator's business), the twin the same noise without the
//! faults (a fault's own noise has its own random stream; one emulator gives both); all three replay the truth the
//! campaign integrated once. Each flight is the one `supervisor compare` flies from the
//! run's scenario, bit for bit (tested).

use super::draw::Draw;
use super::stats;
use crate::record::FlightRecorder;
use crate::report::Report;
use icd::calibration::GroundCalibration;
use icd::frames::{CoeffUpdate, EstFrame, EventFrame, FdiMode, NavFrame, TruthFrame};
use icd::log_schema::LogFrame;
use icd::run::{Alignment, Pace, RunConfig};
use icd::scenario::{FaultKind, Scenario, Scheme};
use lockstep::{FlightSink, Pipeline};
use sensor_emulator::{Emulator, Recorded};
use serde::{Deserialize, Serialize};

/// What every run starts from.
pub struct Base {
    /// The campaign's scenario, its own faults cleared (each run draws its own).
    pub scenario: Scenario,
    pub ground: GroundCalibration,
    pub alignment: Alignment,
    pub injection_s: Option<f64>,
    /// The profile's truth, integrated once.
    pub truth: Recorded,
    /// The σ of one accelerometer sample the weigher tests against (m/s²).
    pub sigma_mps2: f64,
    /// The σ of a sensor's error in the calibrator's evidence window: white noise averaged
    /// over the window, and the bias instability, which does not average out (m/s²).
    pub sigma_window_mps2: f64,
    pub cosines: [[f64; 6]; 6],
}

impl Base {
    /// The scenario of a run under `scheme` (`None`: without its faults, the twin).
    pub fn scenario_of(&self, d: &Draw, scheme: Scheme, with_faults: bool) -> Scenario {
        let mut s = self.scenario.clone();
        s.seed = d.seed;
        s.scheme = scheme;
        s.faults = if with_faults { d.faults.clone() } else { Vec::new() };
        s
    }

    fn run_config(&self, scenario: Scenario) -> RunConfig {
        RunConfig {
            run_id: "campaign".into(),
            run_dir: std::path::PathBuf::new(),
            pace: Pace::Fast,
            batch_frames: crate::plan::FAST_BATCH_FRAMES,
            scenario,
            ground: self.ground.clone(),
            alignment: self.alignment,
            rt: Default::default(),
            cores: Vec::new(),
            supervisor_grace_s: None,
            source: None,
        }
    }
}

/// One line of `runs.jsonl` (DESIGN §10; the keys after `rerun` are hexad additions, from
/// which the summary is made — so a merged campaign's summary is made from its lines alone).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    pub run: u32,
    pub family: String,
    pub seed: u64,
    pub faults: Vec<icd::scenario::SensorFault>,
    /// Signed INS − truth apogee errors at injection (km).
    pub without_apogee_km: f64,
    pub with_apogee_km: f64,
    pub fault_free_apogee_km: f64,
    /// |with| > |without| + 1 km.
    pub harm: bool,
    /// |with| ≤ |fault-free| + 2 km.
    pub at_floor: bool,
    /// Parity tests that fired, and tests made, in the fault-free twin.
    pub false_alarms: u64,
    pub tests: u64,
    /// A command line that flies this run alone.
    pub rerun: String,
    /// The proposed flight noticed the fault after its onset (the per-sample test fired, a
    /// sensor was suspended or weighed down, or a correction decided); when, from the onset (s).
    pub detected: bool,
    pub detection_latency_s: Option<f64>,
    /// Sensors the proposed flight's final coefficient set corrects, or that it condemned;
    /// and when a correction of a faulty sensor first took effect (from the onset, s).
    pub attributed: Vec<u32>,
    pub isolation_latency_s: Option<f64>,
    /// Parity tests of the classical flight after the onset, and those that fired (its
    /// sensors stay in: what the per-sample test does against the fault).
    pub onset_tests: u64,
    pub onset_detections: u64,
    /// Single faults: the strength the fault shows with in the calibrator's evidence window
    /// (its parity projection over that window's σ), and the union bound on a wrong
    /// isolation at that strength.
    pub strength: Option<f64>,
    pub glt_bound: Option<f64>,
}

/// A flight's recorder, and the parity tests it counts from the weigher's estimates.
struct Watch {
    recorder: FlightRecorder,
    onset_seq: u64,
    tests: u64,
    alarms: u64,
    tests_after: u64,
    alarms_after: u64,
    /// The true specific force (body) over the onset frame.
    f_at_onset: Option<[f64; 3]>,
}

impl Watch {
    fn new(run: &RunConfig, injection_s: Option<f64>, onset_seq: u64, digest: bool) -> Watch {
        let recorder = FlightRecorder::new(run, injection_s);
        let recorder = if digest { recorder } else { recorder.without_digest() };
        Watch { recorder, onset_seq, tests: 0, alarms: 0, tests_after: 0, alarms_after: 0, f_at_onset: None }
    }
}

impl FlightSink for Watch {
    fn on_truth(&mut self, t: &TruthFrame) {
        if t.seq == self.onset_seq {
            self.f_at_onset = Some(t.f_body_mps2);
        }
        self.recorder.on_truth(t)
    }
    fn on_nav(&mut self, n: &NavFrame) {
        self.recorder.on_nav(n)
    }
    fn on_event(&mut self, e: &EventFrame) {
        self.recorder.on_event(e)
    }
    fn on_coeff(&mut self, u: &CoeffUpdate) {
        self.recorder.on_coeff(u)
    }
    fn on_est(&mut self, e: &EstFrame) {
        // The test runs with four sensors or more (DESIGN §4).
        if matches!(FdiMode::from_code(e.mode), FdiMode::DetectIsolate | FdiMode::DetectOnly) {
            let fired = e.detected as u64;
            self.tests += 1;
            self.alarms += fired;
            if e.seq >= self.onset_seq {
                self.tests_after += 1;
                self.alarms_after += fired;
            }
        }
    }
}

/// The twin, as the proposed flight (the second) has flown so far, goes on under its own
/// `run`: a third pipeline and watch.
fn fork_the_twin(pipelines: &mut Vec<Pipeline>, watches: &mut Vec<Watch>, run: &RunConfig) {
    pipelines.push(pipelines[1].clone());
    let w = &watches[1];
    let recorder = w.recorder.continued_as(run);
    watches.push(Watch { recorder, ..*w });
}

/// The three flights of a run.
pub struct Flown {
    pub without: Report,
    pub with: Report,
    pub fault_free: Report,
    pub record: RunRecord,
}

fn apogee_km(r: &Report) -> f64 {
    r.injection.as_ref().map_or(f64::NAN, |i| i.error.apogee_km)
}

/// Flies run `d` of the campaign; `digest`: whether the reports carry their nav_digest (a
/// run flown alone does; the bulk of a campaign need not).
pub fn fly(base: &Base, d: &Draw, family: &str, rerun: String, digest: bool) -> Flown {
    let scenarios = [
        base.scenario_of(d, Scheme::CLASSICAL, true),
        base.scenario_of(d, Scheme::PROPOSED, true),
        base.scenario_of(d, Scheme::PROPOSED, false),
    ];
    let dt_s = base.scenario.dt_ns() as f64 * 1e-9;
    let onset_s = d.faults.iter().map(|f| f.start_s).fold(f64::INFINITY, f64::min);
    // The first frame whose interval ends after the onset.
    let onset_seq = if onset_s.is_finite() { (onset_s / dt_s).floor() as u64 } else { u64::MAX };
    let runs: Vec<RunConfig> = scenarios.into_iter().map(|s| base.run_config(s)).collect();
    let mut watches: Vec<Watch> = runs[..2].iter().map(|r| Watch::new(r, base.injection_s, onset_seq, digest)).collect();
    let mut pipelines: Vec<Pipeline> = runs[..2].iter().map(Pipeline::new).collect();
    // One emulator gives the faulty samples and the twin's: the noise, most of a sample's
    // cost, is drawn once for both.
    let mut emulator = Emulator::with_twin(&runs[1].scenario, &base.ground, Box::new(base.truth.replay()));
    while let Some(((raw, truth), twin)) = emulator.step_with_twin() {
        let (raw_ff, truth_ff) = twin.expect("an emulator with a twin gives the twin's every sample");
        // Until the faults first show, the twin is the proposed flight itself (the same
        // scheme fed the same bits); from the first sample that differs, it flies on from
        // the proposed flight's state as its own.
        if pipelines.len() == 2 && (raw.bytes() != raw_ff.bytes() || truth.bytes() != truth_ff.bytes()) {
            fork_the_twin(&mut pipelines, &mut watches, &runs[2]);
        }
        for (k, (raw, truth)) in [(&raw, &truth), (&raw, &truth), (&raw_ff, &truth_ff)].into_iter().enumerate().take(pipelines.len()) {
            watches[k].on_truth(truth);
            pipelines[k].step(raw, &mut watches[k]);
        }
    }
    if pipelines.len() == 2 {
        // No fault ever showed: the twin flew as the proposed flight throughout.
        fork_the_twin(&mut pipelines, &mut watches, &runs[2]);
    }
    for (p, w) in pipelines.iter_mut().zip(watches.iter_mut()) {
        p.finish(w);
    }
    let mut reports = pipelines
        .iter()
        .zip(&watches)
        .map(|(p, w)| w.recorder.report(&crate::record::lockstep_counters(&p.counts), crate::LOCKSTEP, Vec::new()));
    let (without, with, fault_free) = (reports.next().expect("3"), reports.next().expect("3"), reports.next().expect("3"));
    let (wo, wi, ff) = (apogee_km(&without), apogee_km(&with), apogee_km(&fault_free));
    let truly: Vec<u32> = d.faults.iter().map(|f| f.sensor).collect();
    // The proposed scheme has noticed the fault at the first sign it gives: the per-sample
    // test fires, a sensor is suspended or weighed down, or a correction is decided (a
    // small fault is seen only by the windows, never by the per-sample test).
    let noticed = with
        .events
        .iter()
        .filter(|e| e.seq >= onset_seq && matches!(e.kind.as_str(), "detected" | "isolated" | "weight_change"))
        .map(|e| e.t_s);
    let decided = with.coefficient_updates.iter().map(|u| u.decided_t_s).filter(|t| *t >= onset_s);
    let detection = noticed.chain(decided).reduce(f64::min);
    // What the flight ended with: the sensors its final coefficient set corrects, and any
    // condemned (a correction undone along the way is not an attribution).
    let corrected = with.coefficient_updates.last().map_or(Vec::new(), |u| {
        (0..6).filter(|&i| u.c0_mps2[i] != 0.0 || u.c1[i] != 0.0 || u.c2_per_mps2[i] != 0.0).map(|i| i as u32 + 1).collect()
    });
    let mut attributed: Vec<u32> =
        corrected.into_iter().chain(with.coefficient_updates.iter().flat_map(|u| u.condemned.iter().copied())).collect();
    attributed.sort();
    attributed.dedup();
    let isolation = with.coefficient_updates.iter().find(|u| u.sensors.iter().chain(&u.condemned).any(|s| truly.contains(s)));
    let (strength, glt_bound) = match d.faults.as_slice() {
        [f] => {
            let h = icd::geometry::hexad_h();
            let i = f.index();
            let b = match f.kind {
                FaultKind::Bias => f.magnitude_si(),
                // A scale error shows as c1 times the sensor's input at the onset.
                _ => f.magnitude_si() * watches[1].f_at_onset.map_or(0.0, |fb| h.row(i).dot(&nalgebra::RowVector3::from(fb)).abs()),
            };
            // Its parity projection is b·√(1 − P_ii), P_ii = 1/2 (DESIGN §4).
            let s = b.abs() * 0.5f64.sqrt() / base.sigma_window_mps2;
            (Some(s), Some(stats::glt_wrong_isolation_bound(i, s, &base.cosines)))
        }
        _ => (None, None),
    };
    let record = RunRecord {
        run: d.run,
        family: family.to_string(),
        seed: d.seed,
        faults: d.faults.clone(),
        without_apogee_km: wo,
        with_apogee_km: wi,
        fault_free_apogee_km: ff,
        harm: wi.abs() > wo.abs() + 1.0,
        at_floor: wi.abs() <= ff.abs() + 2.0,
        false_alarms: watches[2].alarms,
        tests: watches[2].tests,
        rerun,
        detected: detection.is_some(),
        detection_latency_s: detection.map(|t| t - onset_s),
        attributed,
        isolation_latency_s: isolation.map(|u| u.effective_t_s - onset_s),
        onset_tests: watches[0].tests_after,
        onset_detections: watches[0].alarms_after,
        strength,
        glt_bound,
    };
    Flown { without, with, fault_free, record }
}

#[cfg(test)]
#[path = "fly_tests.rs"]
mod tests;
