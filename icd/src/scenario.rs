//! The scenario file (DESIGN §7), parsed strictly: an unknown key, a wrong kind of value
//! or a value out of range is an [`InputError`] naming the file and the field, never
//! silently ignored. Built-in scenarios are the files of `scenarios/`, compiled in.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub use crate::input::InputError;
use crate::input::TableKinds;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Guided ascent from a low-latitude site into a geostationary transfer orbit.
    Gto,
    /// Ascent into a near-circular sun-synchronous polar orbit.
    Polar,
    /// 3 Hz sinusoidal acceleration on a stationary test stand (the paper's figure 4).
    Sine,
    /// At rest on the test stand.
    Static,
}

impl Profile {
    pub fn name(self) -> &'static str {
        match self {
            Profile::Gto => "gto",
            Profile::Polar => "polar",
            Profile::Sine => "sine",
            Profile::Static => "static",
        }
    }

    /// The profile's own flight duration (for an ascent: burn-out, i.e. injection).
    pub fn default_duration_s(self) -> f64 {
        match self {
            Profile::Gto => 1200.0,
            Profile::Polar => 1000.0,
            Profile::Sine => 200.0,
            Profile::Static => 300.0,
        }
    }

    /// Whether the profile ends in an orbit (an injection to report).
    pub fn reaches_orbit(self) -> bool {
        matches!(self, Profile::Gto | Profile::Polar)
    }
}

/// `[scheme]`: the classical scheme has both switches off, the proposed one both on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scheme {
    pub in_flight_calibration: bool,
    pub weighted_lse: bool,
}

impl Default for Scheme {
    fn default() -> Self {
        Scheme { in_flight_calibration: true, weighted_lse: true }
    }
}

impl Scheme {
    pub const CLASSICAL: Scheme = Scheme { in_flight_calibration: false, weighted_lse: false };
    pub const PROPOSED: Scheme = Scheme { in_flight_calibration: true, weighted_lse: true };
}

/// `[sensors]`: the error budget of the IMU. Every zero turns a source off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorSpec {
    /// Accelerometer white noise density (µg/√Hz).
    pub accel_noise_ug_rthz: f64,
    /// Accelerometer bias instability: σ of a first-order Gauss–Markov bias (µg).
    pub accel_bias_instability_ug: f64,
    /// Correlation time of that bias (s).
    pub accel_bias_correlation_s: f64,
    /// Quantization step of the accelerometer output (µg); the remainder is carried.
    pub accel_quantization_ug: f64,
    /// Gyro angle random walk (°/√h).
    pub gyro_noise_deg_rth: f64,
    /// σ of each gyro's constant bias (°/h), drawn once per flight from the seed.
    pub gyro_bias_deg_h: f64,
}

impl SensorSpec {
    /// σ of the accelerometer white noise in one sample at `rate_hz` (the mean over the
    /// sample interval of noise of density N has σ = N·√f_s).
    pub fn accel_white_sigma_mps2(&self, rate_hz: u32) -> f64 {
        self.accel_noise_ug_rthz * crate::UG_MPS2 * (rate_hz as f64).sqrt()
    }
}

impl Default for SensorSpec {
    fn default() -> Self {
        SensorSpec {
            accel_noise_ug_rthz: 20.0,
            accel_bias_instability_ug: 10.0,
            accel_bias_correlation_s: 300.0,
            accel_quantization_ug: 1.0,
            gyro_noise_deg_rth: 0.0002,
            gyro_bias_deg_h: 0.001,
        }
    }
}

/// `[fdi]`: detection and isolation settings (hexad addition to DESIGN §7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FdiSpec {
    /// False-alarm probability of the per-sample χ² parity test.
    pub false_alarm_probability: f64,
    /// The classical scheme isolates a sensor only when its estimated error passes this (mg).
    pub classical_isolation_mg: f64,
    /// … in this many consecutive samples in which the parity test blames it.
    pub isolation_persistence_samples: u32,
}

impl Default for FdiSpec {
    fn default() -> Self {
        FdiSpec { false_alarm_probability: 1e-7, classical_isolation_mg: 30.0, isolation_persistence_samples: 10 }
    }
}

/// `[calibration]`: the in-flight calibration loop (hexad addition to DESIGN §7). The paper
/// gives the structure (dead band, correction band, isolation limit) but not the values;
/// these defaults sit well above the navigation-grade noise floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationSpec {
    /// A fitted error smaller than this at the sensor's current input changes nothing (µg).
    pub dead_band_ug: f64,
    /// A sensor whose corrected bias would pass this is beyond correction: isolated (mg).
    pub isolation_limit_mg: f64,
    /// … likewise for the scale-factor correction (ppm).
    pub isolation_limit_ppm: f64,
    /// Sliding window of the coefficient fit (s).
    pub window_s: f64,
    /// Least data in the window before a fit is trusted (s).
    pub min_fit_s: f64,
    /// Evidence (after the onset) and baseline (before it) on which the calibrator decides
    /// which sensors are at fault; near-equivalent pairs need tens of seconds (s).
    pub attribution_window_s: f64,
    /// Memory (time constant) of the long fit that learns the scale factor from the slow
    /// rise of the thrust acceleration, which one short window cannot see (s).
    pub scale_memory_s: f64,
    /// Taps of the normalized-LMS noise filter.
    pub lms_taps: u32,
    /// Step size of the normalized-LMS filter, in (0, 2).
    pub lms_step: f64,
    /// Frames between the frame a fit is made on and the frame its update takes effect:
    /// the slack that lets the loop be deterministic without stalling the pipeline.
    pub update_latency_frames: u32,
}

impl Default for CalibrationSpec {
    fn default() -> Self {
        CalibrationSpec {
            dead_band_ug: 20.0,
            isolation_limit_mg: 50.0,
            isolation_limit_ppm: 20_000.0,
            window_s: 10.0,
            min_fit_s: 1.0,
            scale_memory_s: 120.0,
            attribution_window_s: 30.0,
            lms_taps: 16,
            lms_step: 0.05,
            update_latency_frames: 128,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// Bias jump (mg).
    Bias,
    /// Scale-factor error (ppm).
    Scale,
    /// Second-order coefficient error (µg/g²).
    SecondOrder,
    /// Bias ramp (µg/s).
    Drift,
    /// Extra white noise (µg/√Hz).
    Noise,
    /// Output frozen at its last value.
    Stuck,
    /// Output zero.
    Dead,
    /// One sample off by the magnitude (mg).
    Spike,
}

impl FaultKind {
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Bias => "bias",
            FaultKind::Scale => "scale",
            FaultKind::SecondOrder => "second_order",
            FaultKind::Drift => "drift",
            FaultKind::Noise => "noise",
            FaultKind::Stuck => "stuck",
            FaultKind::Dead => "dead",
            FaultKind::Spike => "spike",
        }
    }

    /// The unit of `magnitude` for this kind, `None` where the kind takes none.
    pub fn unit(self) -> Option<&'static str> {
        match self {
            FaultKind::Bias | FaultKind::Spike => Some("mg"),
            FaultKind::Scale => Some("ppm"),
            FaultKind::SecondOrder => Some("µg/g²"),
            FaultKind::Drift => Some("µg/s"),
            FaultKind::Noise => Some("µg/√Hz"),
            FaultKind::Stuck | FaultKind::Dead => None,
        }
    }

    /// Largest |magnitude| accepted, in the kind's unit.
    fn max_magnitude(self) -> f64 {
        match self {
            FaultKind::Bias | FaultKind::Spike => 10_000.0,
            FaultKind::Scale => 1e6,
            FaultKind::SecondOrder => 1e6,
            FaultKind::Drift => 1e5,
            FaultKind::Noise => 1e6,
            FaultKind::Stuck | FaultKind::Dead => 0.0,
        }
    }
}

/// `[[fault]]`: a sensor fault on its schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFault {
    /// Accelerometer 1..6, as the paper numbers them.
    pub sensor: u32,
    pub kind: FaultKind,
    pub start_s: f64,
    /// In the unit of the kind; absent for stuck and dead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub magnitude: Option<f64>,
    /// The fault clears at this time (hexad addition); by default it lasts to the end.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end_s: Option<f64>,
}

impl SensorFault {
    /// Sensor index 0..5.
    pub fn index(&self) -> usize {
        self.sensor as usize - 1
    }

    /// Magnitude in SI: m/s² (bias, spike), 1 (scale), 1/(m/s²) (second order),
    /// m/s³ (drift), m/s²·√s (noise density), 0 for stuck and dead.
    pub fn magnitude_si(&self) -> f64 {
        let m = self.magnitude.unwrap_or(0.0);
        match self.kind {
            FaultKind::Bias | FaultKind::Spike => m * crate::MG_MPS2,
            FaultKind::Scale => m * 1e-6,
            FaultKind::SecondOrder => m * crate::UG_MPS2 / (crate::G0_MPS2 * crate::G0_MPS2),
            FaultKind::Drift => m * crate::UG_MPS2,
            FaultKind::Noise => m * crate::UG_MPS2,
            FaultKind::Stuck | FaultKind::Dead => 0.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProcessAction {
    /// SIGKILL.
    Kill,
    /// SIGSTOP.
    Hang,
    /// The stage is slowed down.
    Slow,
    /// The stage's thread spins without end at its priority (a runaway loop).
    Spin,
}

/// `[[process_fault]]`: a process fault, for drills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessFault {
    pub process: String,
    pub at_s: f64,
    pub action: ProcessAction,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandAction {
    /// Take a sensor out of the solution.
    Isolate,
    /// Put it back.
    Reinstate,
    /// Switch the weigher's scheme.
    Scheme,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SchemeName {
    /// Equal-weight LSE, classical isolation.
    Classical,
    /// Table-4 weights, weighted LSE.
    Proposed,
}

/// `[[command]]` (hexad addition): an operator command the supervisor sends the weigher
/// over the control service, taking effect at the frame of `at_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Command {
    pub at_s: f64,
    pub action: CommandAction,
    /// Accelerometer 1..6, for isolate and reinstate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<u32>,
    /// For scheme.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheme: Option<SchemeName>,
}

/// A scenario: what to fly and what goes wrong on the way.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    pub profile: Profile,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    #[serde(default = "default_rate_hz")]
    pub rate_hz: u32,
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub scheme: Scheme,
    #[serde(default)]
    pub sensors: SensorSpec,
    #[serde(default)]
    pub fdi: FdiSpec,
    #[serde(default)]
    pub calibration: CalibrationSpec,
    /// Path of the ground calibration (initialization) file, relative to the scenario
    /// file; the built-in ground calibration when absent (hexad addition).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_calibration: Option<String>,
    #[serde(default, rename = "fault")]
    pub faults: Vec<SensorFault>,
    #[serde(default, rename = "process_fault")]
    pub process_faults: Vec<ProcessFault>,
    #[serde(default, rename = "command", skip_serializing_if = "Vec::is_empty")]
    pub commands: Vec<Command>,
    /// Where the sensor samples come from (DESIGN §11; the emulator when absent).
    #[serde(default, skip_serializing_if = "crate::source::SourceSpec::is_emulator")]
    pub source: crate::source::SourceSpec,
}

fn default_rate_hz() -> u32 {
    400
}
fn default_seed() -> u64 {
    1
}

/// Built-in scenarios: the files of `scenarios/`, compiled in.
pub const BUILTIN: &[(&str, &str)] = &[
    ("gto-nominal", include_str!("../../scenarios/gto-nominal.toml")),
    ("gto-bias-10mg", include_str!("../../scenarios/gto-bias-10mg.toml")),
    ("polar-nominal", include_str!("../../scenarios/polar-nominal.toml")),
    ("sine-bias-3mg", include_str!("../../scenarios/sine-bias-3mg.toml")),
    ("t2-gto-scale-1000ppm", include_str!("../../scenarios/t2-gto-scale-1000ppm.toml")),
    ("t2-gto-scale-10000ppm", include_str!("../../scenarios/t2-gto-scale-10000ppm.toml")),
    ("t3-polar-bias-scale", include_str!("../../scenarios/t3-polar-bias-scale.toml")),
    ("t5-gto-two-biases", include_str!("../../scenarios/t5-gto-two-biases.toml")),
];

/// The scenario `supervisor run` flies when given none.
pub const DEFAULT_SCENARIO: &str = "gto-bias-10mg";

/// Longest flight a scenario may ask for (s): a day.
pub const MAX_DURATION_S: f64 = 86_400.0;

/// Accepted sample rates (Hz).
pub const RATE_RANGE_HZ: std::ops::RangeInclusive<u32> = 10..=20_000;

impl Scenario {
    /// The tables of a scenario file and the arrays of tables.
    pub const TABLES: TableKinds =
        TableKinds { tables: &["scheme", "sensors", "fdi", "calibration", "source"], arrays: &["fault", "process_fault", "command"] };

    /// Parses and validates a scenario text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario, Vec<InputError>> {
        let scenario: Scenario = crate::input::from_toml(text, origin, Scenario::TABLES).map_err(|e| vec![e])?;
        let errors = scenario.validate(origin);
        if errors.is_empty() { Ok(scenario) } else { Err(errors) }
    }

    /// Loads a built-in scenario by name or a TOML file by path. Returns the scenario and
    /// the folder relative paths inside it resolve against.
    pub fn load(name_or_path: &str) -> Result<(Scenario, Option<PathBuf>), Vec<InputError>> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            let origin = format!("built-in scenario {name_or_path}");
            return Scenario::parse(text, &origin).map(|s| (s, None));
        }
        let path = Path::new(name_or_path);
        let text = std::fs::read_to_string(path).map_err(|e| {
            let names: Vec<_> = BUILTIN.iter().map(|(n, _)| *n).collect();
            vec![InputError::new(
                name_or_path,
                "(file)",
                format!("cannot read it ({e}); a scenario is a TOML file or one of the built-ins: {}", names.join(", ")),
            )]
        })?;
        let dir = path.parent().map(Path::to_path_buf);
        Scenario::parse(&text, name_or_path).map(|s| (s, dir))
    }

    pub fn duration_s(&self) -> f64 {
        self.duration_s.unwrap_or_else(|| self.profile.default_duration_s())
    }

    /// Number of sensor samples (frames) the flight has.
    pub fn frame_count(&self) -> u64 {
        (self.duration_s() * self.rate_hz as f64).round() as u64
    }

    /// Sample interval in nanoseconds (rates are chosen so it is whole).
    pub fn dt_ns(&self) -> u64 {
        1_000_000_000 / self.rate_hz as u64
    }

    /// Every problem of the scenario, each naming its field.
    pub fn validate(&self, origin: &str) -> Vec<InputError> {
        let mut errs = Vec::new();
        let mut bad = |field: &str, msg: String| errs.push(InputError::new(origin, field, msg));

        if !crate::input::is_valid_name(&self.name) {
            bad("name", format!("{:?}: {}", self.name, crate::input::VALID_NAME));
        }
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
                bad("duration_s", format!("{d}: want a duration in seconds, > 0 and ≤ {MAX_DURATION_S}"));
            }
        }
        if !RATE_RANGE_HZ.contains(&self.rate_hz) || 1_000_000_000 % self.rate_hz as u64 != 0 {
            bad(
                "rate_hz",
                format!(
                    "{}: want {}..={} Hz with a whole number of nanoseconds per sample (e.g. 100, 400, 1000, 10000)",
                    self.rate_hz,
                    RATE_RANGE_HZ.start(),
                    RATE_RANGE_HZ.end()
                ),
            );
        }
        let s = &self.sensors;
        for (field, value, max) in [
            ("sensors.accel_noise_ug_rthz", s.accel_noise_ug_rthz, 1e5),
            ("sensors.accel_bias_instability_ug", s.accel_bias_instability_ug, 1e5),
            ("sensors.accel_quantization_ug", s.accel_quantization_ug, 1e4),
            ("sensors.gyro_noise_deg_rth", s.gyro_noise_deg_rth, 10.0),
            ("sensors.gyro_bias_deg_h", s.gyro_bias_deg_h, 100.0),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                bad(field, format!("{value}: want a value ≥ 0 and ≤ {max} (0 turns the source off)"));
            }
        }
        if !(s.accel_bias_correlation_s.is_finite() && s.accel_bias_correlation_s > 0.0) {
            bad("sensors.accel_bias_correlation_s", format!("{}: want a correlation time > 0 s", s.accel_bias_correlation_s));
        }
        let f = &self.fdi;
        if !(f.false_alarm_probability > 0.0 && f.false_alarm_probability <= 0.01) {
            bad("fdi.false_alarm_probability", format!("{}: want a probability in (0, 0.01]", f.false_alarm_probability));
        }
        if !(f.classical_isolation_mg.is_finite() && f.classical_isolation_mg > 0.0) {
            bad("fdi.classical_isolation_mg", format!("{}: want a threshold > 0 mg", f.classical_isolation_mg));
        }
        if f.isolation_persistence_samples == 0 || f.isolation_persistence_samples > 100_000 {
            bad("fdi.isolation_persistence_samples", format!("{}: want 1..=100000 samples", f.isolation_persistence_samples));
        }
        let c = &self.calibration;
        for (field, value, lo, hi) in [
            ("calibration.dead_band_ug", c.dead_band_ug, 0.0, 10_000.0),
            ("calibration.isolation_limit_mg", c.isolation_limit_mg, 0.0, 5_000.0),
            ("calibration.isolation_limit_ppm", c.isolation_limit_ppm, 0.0, 50_000.0),
            ("calibration.window_s", c.window_s, 0.0, 3_600.0),
            ("calibration.min_fit_s", c.min_fit_s, 0.0, 3_600.0),
            ("calibration.scale_memory_s", c.scale_memory_s, 0.0, 36_000.0),
            ("calibration.attribution_window_s", c.attribution_window_s, 0.0, 3_600.0),
            ("calibration.lms_step", c.lms_step, 0.0, 2.0),
        ] {
            if !(value.is_finite() && value > lo && value <= hi) {
                bad(field, format!("{value}: want a value in ({lo}, {hi}]"));
            }
        }
        if c.min_fit_s > c.window_s {
            bad("calibration.min_fit_s", format!("{}: want at most window_s ({})", c.min_fit_s, c.window_s));
        }
        if !(1..=256).contains(&c.lms_taps) {
            bad("calibration.lms_taps", format!("{}: want 1..=256 taps", c.lms_taps));
        }
        if !(1..=100_000).contains(&c.update_latency_frames) {
            bad("calibration.update_latency_frames", format!("{}: want 1..=100000 frames", c.update_latency_frames));
        }
        let duration = self.duration_s();
        for (i, fault) in self.faults.iter().enumerate() {
            let at = |k: &str| format!("fault[{}].{k}", i + 1);
            if !(1..=6).contains(&fault.sensor) {
                bad(&at("sensor"), format!("{}: want an accelerometer 1..6", fault.sensor));
            }
            if !(fault.start_s.is_finite() && fault.start_s >= 0.0 && fault.start_s < duration) {
                bad(&at("start_s"), format!("{}: want a time in [0, {duration}) s", fault.start_s));
            }
            if let Some(end) = fault.end_s {
                if !(end.is_finite() && end > fault.start_s) {
                    bad(&at("end_s"), format!("{end}: want a time after start_s ({})", fault.start_s));
                }
            }
            match (fault.kind.unit(), fault.magnitude) {
                (None, Some(m)) => bad(&at("magnitude"), format!("{m}: kind {} takes no magnitude", fault.kind.name())),
                (Some(unit), None) => bad(&at("magnitude"), format!("missing: kind {} needs a magnitude in {unit}", fault.kind.name())),
                (Some(unit), Some(m)) => {
                    let max = fault.kind.max_magnitude();
                    let sign_ok = fault.kind != FaultKind::Noise || m > 0.0;
                    if !(m.is_finite() && m != 0.0 && m.abs() <= max && sign_ok) {
                        let want = if fault.kind == FaultKind::Noise { "> 0" } else { "non-zero" };
                        bad(&at("magnitude"), format!("{m}: want a {want} value in {unit}, |value| ≤ {max}"));
                    }
                }
                (None, None) => {}
            }
        }
        for (i, pf) in self.process_faults.iter().enumerate() {
            let at = |k: &str| format!("process_fault[{}].{k}", i + 1);
            let stages: Vec<_> = crate::stage::Stage::GRAPH.iter().map(|s| s.name()).collect();
            if !stages.contains(&pf.process.as_str()) {
                bad(&at("process"), format!("{:?}: want one of {}", pf.process, stages.join(", ")));
            }
            if !(pf.at_s.is_finite() && pf.at_s >= 0.0 && pf.at_s < duration) {
                bad(&at("at_s"), format!("{}: want a time in [0, {duration}) s", pf.at_s));
            }
        }
        for (i, c) in self.commands.iter().enumerate() {
            let at = |k: &str| format!("command[{}].{k}", i + 1);
            if !(c.at_s.is_finite() && c.at_s >= 0.0 && c.at_s < duration) {
                bad(&at("at_s"), format!("{}: want a time in [0, {duration}) s", c.at_s));
            }
            match c.action {
                CommandAction::Isolate | CommandAction::Reinstate => {
                    if !c.sensor.is_some_and(|k| (1..=6).contains(&k)) {
                        bad(&at("sensor"), format!("{:?}: want an accelerometer 1..6 for {:?}", c.sensor, c.action));
                    }
                    if c.scheme.is_some() {
                        bad(&at("scheme"), format!("only for action = \"scheme\", not {:?}", c.action));
                    }
                }
                CommandAction::Scheme => {
                    if c.scheme.is_none() {
                        bad(&at("scheme"), "missing: want \"classical\" or \"proposed\"".to_string());
                    }
                    if c.sensor.is_some() {
                        bad(&at("sensor"), "only for isolate and reinstate".to_string());
                    }
                }
            }
        }
        errs.extend(self.source.validate(origin, self.faults.len()));
        errs
    }
}

mod describe;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_edges;
