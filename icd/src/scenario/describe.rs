//! `supervisor check`'s statement of what a scenario flies.

use super::*;

impl Scenario {
    /// A one-paragraph statement of what the scenario flies (for `supervisor check`).
    pub fn describe(&self) -> String {
        let mut out = format!(
            "{}: profile {}, {} s at {} Hz ({} frames), seed {}, scheme {}\n",
            self.name,
            self.profile.name(),
            self.duration_s(),
            self.rate_hz,
            self.frame_count(),
            self.seed,
            match (self.scheme.in_flight_calibration, self.scheme.weighted_lse) {
                (false, false) => "classical".to_string(),
                (true, true) => "proposed (in-flight calibration + weighted LSE)".to_string(),
                (c, w) => format!("mixed (in-flight calibration {c}, weighted LSE {w})"),
            }
        );
        let s = &self.sensors;
        out += &format!(
            "  accelerometers: noise {} µg/√Hz, bias instability {} µg ({} s), quantization {} µg; gyros: ARW {} °/√h, bias {} °/h\n",
            s.accel_noise_ug_rthz,
            s.accel_bias_instability_ug,
            s.accel_bias_correlation_s,
            s.accel_quantization_ug,
            s.gyro_noise_deg_rth,
            s.gyro_bias_deg_h
        );
        out += &format!(
            "  detection: P_FA {:e} per sample; classical isolation past {} mg for {} samples\n",
            self.fdi.false_alarm_probability, self.fdi.classical_isolation_mg, self.fdi.isolation_persistence_samples
        );
        if !self.source.is_emulator() {
            let from = self.source.path.as_deref().or(self.source.bind.as_deref()).unwrap_or("?");
            out += &format!("  sensor source: {} {from} (not the emulator)\n", self.source.kind.name());
        }
        match &self.ground_calibration {
            Some(p) => out += &format!("  ground calibration: {p}\n"),
            None => out += "  ground calibration: built-in\n",
        }
        if self.faults.is_empty() {
            out += "  sensor faults: none\n";
        }
        for f in &self.faults {
            let mag = match (f.magnitude, f.kind.unit()) {
                (Some(m), Some(u)) => format!(" {m} {u}"),
                _ => String::new(),
            };
            let end = f.end_s.map(|e| format!(" until {e} s")).unwrap_or_default();
            out += &format!("  sensor fault: accelerometer {} {}{mag} from {} s{end}\n", f.sensor, f.kind.name(), f.start_s);
        }
        for p in &self.process_faults {
            out += &format!("  process fault: {:?} {} at {} s\n", p.action, p.process, p.at_s);
        }
        for c in &self.commands {
            out += &format!(
                "  command: {:?} {} at {} s\n",
                c.action,
                c.sensor.map_or_else(|| format!("{:?}", c.scheme.unwrap_or(SchemeName::Proposed)), |k| format!("sensor {k}")),
                c.at_s
            );
        }
        out
    }
}
