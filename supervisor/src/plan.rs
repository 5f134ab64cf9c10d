//! From a scenario and the command line to the [`RunConfig`] every stage starts from.

use icd::calibration::GroundCalibration;
use icd::run::{Pace, RunConfig};
use icd::scenario::{InputError, Scenario};
use sensor_emulator::Emulator;
use std::path::{Path, PathBuf};

/// A flight ready to launch.
#[derive(Debug, Clone)]
pub struct FlightPlan {
    pub run: RunConfig,
    pub injection_s: Option<f64>,
    /// What this build flies differently from what the scenario asked, said in the report.
    pub notes: Vec<String>,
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
        let notes = Vec::new();
        let emu = Emulator::new(&scenario, &ground);
        let run_id = new_run_id();
        let run = RunConfig {
            run_dir: runs_root().join(&run_id),
            run_id,
            pace,
            batch_frames: if pace == Pace::Fast { FAST_BATCH_FRAMES } else { 1 },
            alignment: emu.alignment(),
            scenario,
            ground,
            rt: Default::default(),
            cores: Vec::new(),
            supervisor_grace_s: None,
        };
        Ok(FlightPlan { injection_s: emu.injection_s(), run, notes })
    }
}
