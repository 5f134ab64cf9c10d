//! The ground calibration: the accelerometer coefficients measured before launch and
//! loaded on board as an initialization file (TOML). The compensator inverts the sensor
//! model with them; in-flight updates are corrections on top of them.
//!
//! ```toml
//! [[accel]]
//! sensor = 1
//! c0_mps2 = 4.9e-3        # bias
//! c1 = 1.2e-4             # scale-factor error
//! c2_per_mps2 = 2.0e-6    # second-order coefficient
//! ```

use crate::ACCELS;
use crate::scenario::InputError;
use serde::{Deserialize, Serialize};

/// Coefficients of one accelerometer: M = c0 + (1 + c1)·a + c2·a².
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccelCoefficients {
    pub sensor: u32,
    pub c0_mps2: f64,
    pub c1: f64,
    pub c2_per_mps2: f64,
}

/// The initialization file: one entry per accelerometer, in sensor order once loaded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundCalibration {
    pub accel: Vec<AccelCoefficients>,
}

/// Largest coefficients a navigation-grade accelerometer may plausibly carry.
pub const MAX_C0_MPS2: f64 = 0.5;
pub const MAX_C1: f64 = 0.05;
pub const MAX_C2_PER_MPS2: f64 = 1e-3;

const BUILTIN: &str = include_str!("../../scenarios/ground-calibration.toml");

impl GroundCalibration {
    /// The calibration of the hexad flown by default (`scenarios/ground-calibration.toml`).
    pub fn builtin() -> GroundCalibration {
        GroundCalibration::parse(BUILTIN, "built-in ground calibration").expect("built-in ground calibration is valid")
    }

    pub fn load(path: &std::path::Path) -> Result<GroundCalibration, Vec<InputError>> {
        let origin = path.display().to_string();
        let text = crate::input::read_file(path, "ground calibration").map_err(|e| vec![e])?;
        GroundCalibration::parse(&text, &origin)
    }

    pub fn parse(text: &str, origin: &str) -> Result<GroundCalibration, Vec<InputError>> {
        let kinds = crate::input::TableKinds { tables: &[], arrays: &["accel"] };
        let mut cal: GroundCalibration = crate::input::from_toml(text, origin, kinds).map_err(|e| vec![e])?;
        let mut errs = Vec::new();
        let mut seen = [false; ACCELS];
        for (i, a) in cal.accel.iter().enumerate() {
            let at = |k: &str| format!("accel[{}].{k}", i + 1);
            if !(1..=ACCELS as u32).contains(&a.sensor) {
                errs.push(InputError::new(origin, at("sensor"), format!("{}: want 1..6", a.sensor)));
            } else if std::mem::replace(&mut seen[a.sensor as usize - 1], true) {
                errs.push(InputError::new(origin, at("sensor"), format!("{}: given twice", a.sensor)));
            }
            for (k, v, max) in [("c0_mps2", a.c0_mps2, MAX_C0_MPS2), ("c1", a.c1, MAX_C1), ("c2_per_mps2", a.c2_per_mps2, MAX_C2_PER_MPS2)]
            {
                if !(v.is_finite() && v.abs() <= max) {
                    errs.push(InputError::new(origin, at(k), format!("{v}: want a finite value, |value| ≤ {max}")));
                }
            }
        }
        if errs.is_empty() && seen.iter().any(|s| !s) {
            let missing: Vec<_> = (1..=ACCELS).filter(|i| !seen[i - 1]).map(|i| i.to_string()).collect();
            errs.push(InputError::new(origin, "accel", format!("sensors {} missing: want all six", missing.join(", "))));
        }
        if !errs.is_empty() {
            return Err(errs);
        }
        cal.accel.sort_by_key(|a| a.sensor);
        Ok(cal)
    }

    /// Coefficients of sensor index `i` (0..5).
    pub fn sensor(&self, i: usize) -> &AccelCoefficients {
        &self.accel[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_is_complete_and_ordered() {
        let cal = GroundCalibration::builtin();
        assert_eq!(cal.accel.len(), 6);
        for (i, a) in cal.accel.iter().enumerate() {
            assert_eq!(a.sensor as usize, i + 1);
        }
    }

    /// A file may list its sensors in any order; each index reads its own sensor's
    /// coefficients (index 3 is accelerometer 4).
    #[test]
    fn each_index_reads_its_own_sensors_coefficients() {
        let text: String = [4u32, 1, 6, 2, 5, 3]
            .iter()
            .map(|&s| format!("[[accel]]\nsensor = {s}\nc0_mps2 = {}\nc1 = 0.0\nc2_per_mps2 = 0.0\n", s as f64 * 1e-4))
            .collect();
        let cal = GroundCalibration::parse(&text, "g.toml").unwrap();
        for i in 0..6 {
            assert_eq!((cal.sensor(i).sensor, cal.sensor(i).c0_mps2), (i as u32 + 1, (i + 1) as f64 * 1e-4));
        }
    }

    #[test]
    fn missing_and_duplicate_sensors_are_errors() {
        let one = "[[accel]]\nsensor = 1\nc0_mps2 = 0.0\nc1 = 0.0\nc2_per_mps2 = 0.0\n";
        let e = GroundCalibration::parse(one, "g.toml").unwrap_err();
        assert!(e[0].message.contains("2, 3, 4, 5, 6 missing"), "{}", e[0]);
        let dup = format!("{one}{one}");
        let e = GroundCalibration::parse(&dup, "g.toml").unwrap_err();
        assert_eq!(e[0].field, "accel[2].sensor");
    }

    /// Every kind of error in the ground calibration file names its field path (issue 11).
    #[test]
    fn every_kind_of_error_names_the_field_path() {
        let entry = |s: u32, extra: &str| format!("[[accel]]\nsensor = {s}\nc0_mps2 = 0.0\nc1 = 0.0\nc2_per_mps2 = 0.0\n{extra}");
        let five: String = (1..=5).map(|s| entry(s, "")).collect();
        for (what, text, field) in [
            ("unknown key", format!("{five}{}", entry(6, "c3 = 1.0\n")), "accel[6].c3"),
            ("wrong type", format!("{five}[[accel]]\nsensor = 6\nc0_mps2 = \"x\"\nc1 = 0.0\nc2_per_mps2 = 0.0\n"), "accel[6].c0_mps2"),
            ("missing key", format!("{five}[[accel]]\nsensor = 6\nc0_mps2 = 0.0\nc1 = 0.0\n"), "accel[6].c2_per_mps2"),
            ("duplicate key", format!("{five}{}", entry(6, "c1 = 0.1\n")), "accel[6].c1"),
            ("NaN", format!("{five}[[accel]]\nsensor = 6\nc0_mps2 = nan\nc1 = 0.0\nc2_per_mps2 = 0.0\n"), "accel[6].c0_mps2"),
            ("wrong table kind", "[accel]\nsensor = 1\n".to_string(), "accel"),
            ("out of range", format!("{five}{}", entry(7, "")), "accel[6].sensor"),
        ] {
            let e = GroundCalibration::parse(&text, "g.toml").expect_err(what);
            assert_eq!((e[0].file.as_str(), e[0].field.as_str()), ("g.toml", field), "{what}: {}", e[0]);
        }
    }

    #[test]
    fn implausible_coefficient_is_named() {
        let mut text = String::new();
        for s in 1..=6 {
            let c1 = if s == 4 { 0.5 } else { 0.0 };
            text += &format!("[[accel]]\nsensor = {s}\nc0_mps2 = 0.0\nc1 = {c1}\nc2_per_mps2 = 0.0\n");
        }
        let e = GroundCalibration::parse(&text, "g.toml").unwrap_err();
        assert_eq!(e[0].field, "accel[4].c1");
    }
}
