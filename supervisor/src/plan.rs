//! From a scenario and the command line to the [`RunConfig`] every stage starts from.

use icd::calibration::GroundCalibration;
use icd::run::{Pace, RunConfig};
use icd::scenario::{InputError, Scenario};
use icd::source::{SourceGap, SourceKind, SourceSummary};
use sensor_emulator::Emulator;
use sensor_emulator::source::LogSamples;
use std::path::{Path, PathBuf};

/// A flight ready to launch.
#[derive(Debug, Clone)]
pub struct FlightPlan {
    pub run: RunConfig,
    pub injection_s: Option<f64>,
    /// What this build flies differently from what the scenario asked, said in the report.
    pub notes: Vec<String>,
    /// A log source's samples, read once (`None`: the emulator's flight).
    pub log: Option<std::sync::Arc<LogSamples>>,
}

/// Frames per slice in fast pace (DESIGN §3: batching is what makes fast pace fast).
pub const FAST_BATCH_FRAMES: u32 = 64;

/// A short id unique on this machine for this run: the iceoryx2 prefix of its files.
pub fn new_run_id() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    let mixed = (t ^ ((std::process::id() as u64) << 32) ^ ((n as u64) << 48)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    format!("{:010x}", mixed >> 24)
}

/// The root of every run's private folder: `HEXAD_RUNS_DIR`, else `/tmp/hexad`. Kept
/// short on purpose: iceoryx2 puts unix-socket paths under it, and those are limited to
/// 108 bytes.
pub fn runs_root() -> PathBuf {
    std::env::var_os("HEXAD_RUNS_DIR").map_or_else(|| PathBuf::from("/tmp/hexad"), PathBuf::from)
}

/// Longest runs root accepted (see [`runs_root`]).
pub const MAX_RUNS_ROOT_LEN: usize = 40;

impl FlightPlan {
    /// `scenario_dir` is where relative paths in the scenario resolve.
    pub fn new(scenario: Scenario, scenario_dir: Option<&Path>, pace: Pace) -> Result<FlightPlan, Vec<InputError>> {
        let ground = match &scenario.ground_calibration {
            None => GroundCalibration::builtin(),
            Some(p) => {
                let path = scenario_dir.map_or_else(|| PathBuf::from(p), |d| d.join(p));
                GroundCalibration::load(&path)?
            }
        };
        let mut notes = Vec::new();
        let (scenario, alignment, injection_s, source, log) = match scenario.source.kind {
            SourceKind::Emulator => {
                let emu = Emulator::new(&scenario, &ground);
                (scenario, emu.alignment(), emu.injection_s(), None, None)
            }
            SourceKind::Udp => {
                // Live packets carry no truth; the sensor stage binds the address at Go.
                let summary = SourceSummary {
                    kind: SourceKind::Udp,
                    path: scenario.source.bind.clone().unwrap_or_default(),
                    samples: scenario.frame_count(),
                    ..SourceSummary::default()
                };
                notes.push(format!("no truth from UDP packets on {}: every truth-based figure of this report is null", summary.path));
                let alignment = sensor_emulator::source_alignment(&scenario);
                (scenario, alignment, None, Some(summary), None)
            }
            SourceKind::Log => {
                let (scenario, log, summary) = log_source(scenario, scenario_dir)?;
                if !summary.truth {
                    notes.push(format!("no truth in {}: every truth-based figure of this report is null", summary.path));
                }
                let log = std::sync::Arc::new(log);
                let emu = Emulator::from_log(&scenario, log.clone(), summary.truth);
                (scenario, emu.alignment(), emu.injection_s(), Some(summary), Some(log))
            }
        };
        let run_id = new_run_id();
        let run = RunConfig {
            run_dir: runs_root().join(&run_id),
            run_id,
            pace,
            batch_frames: if pace == Pace::Fast { FAST_BATCH_FRAMES } else { 1 },
            alignment,
            scenario,
            ground,
            rt: Default::default(),
            cores: Vec::new(),
            supervisor_grace_s: None,
            source,
        };
        Ok(FlightPlan { injection_s, run, notes, log })
    }

    /// Whether the samples come live (UDP): such a flight goes through the process graph
    /// only, once (the in-process drivers and the ground tools that fly a scenario twice
    /// refuse it).
    pub fn is_live(&self) -> bool {
        self.run.scenario.source.kind == SourceKind::Udp
    }

    /// The samples of this flight, from its first: the emulator's, or the log's (a live
    /// source has none to hand out before the flight: see [`FlightPlan::is_live`]).
    pub fn emulator(&self) -> Emulator {
        assert!(!self.is_live(), "a live source's samples are the sensor stage's alone");
        match &self.log {
            None => Emulator::new(&self.run.scenario, &self.run.ground),
            Some(log) => Emulator::from_log(&self.run.scenario, log.clone(), self.run.has_truth()),
        }
    }
}

/// A log source read and checked: the scenario with the log's absolute path (and, when it
/// gave none, the log's duration), the samples, and what the report says of them.
fn log_source(mut scenario: Scenario, scenario_dir: Option<&Path>) -> Result<(Scenario, LogSamples, SourceSummary), Vec<InputError>> {
    let given = scenario.source.path.clone().unwrap_or_default();
    let path = scenario_dir.map_or_else(|| PathBuf::from(&given), |d| d.join(&given));
    let path = std::path::absolute(&path).unwrap_or(path);
    let origin = path.display().to_string();
    let log = LogSamples::load(&path).map_err(|e| vec![e])?;
    if scenario.duration_s.is_none() {
        scenario.duration_s = Some(log.raws.len() as f64 * log.dt_ns as f64 * 1e-9);
    }
    sensor_emulator::check_log(&scenario, &log, &origin).map_err(|e| vec![e])?;
    scenario.source.path = Some(origin.clone());
    let samples = scenario.frame_count();
    let summary = SourceSummary {
        kind: scenario.source.kind,
        path: origin,
        samples,
        truth: log.truth_covers(samples),
        gaps: log.gaps.iter().filter(|g| g.first_seq < samples).map(|g| SourceGap { seq: g.first_seq, samples: g.samples }).collect(),
        repeated: log.repeated,
        reordered: log.reordered,
        first_log_seq: log.first_log_seq,
        ..SourceSummary::default()
    };
    Ok((scenario, log, summary))
}
