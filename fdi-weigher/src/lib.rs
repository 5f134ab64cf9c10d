//! The fdi-weigher stage: from six compensated accelerometer outputs to one specific-force
//! estimate, with failure detection, isolation and reconfiguration.
//!
//! Per frame: solve the LSE on the sensors in use; test the parity statistic
//! pᵀp/σ² against the χ²(n − 3) quantile of the configured false-alarm probability; if it
//! fires with five or six sensors, blame the sensor with the largest normalized residual
//! r_i²/(1 − P_ii) (the generalized likelihood test) and estimate its error as
//! r_i/(1 − P_ii). The classical scheme isolates the blamed sensor only once that estimate
//! has passed the classical threshold for a number of consecutive frames; it then drops the
//! sensor and re-solves with five, then four. With four the test can still detect but no
//! longer attribute; with three nothing is checked; below three there is no solution and
//! the frame says so (the navigator coasts).
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

pub mod lse;

use icd::frames::{
    ALL_ACCELS, CompFrame, EstFrame, EventFrame, EventKind, FdiMode, SensorMask, SeqGuard,
    SeqVerdict,
};
use icd::geometry::hexad_h;
use icd::scenario::{Scenario, Scheme};
use icd::stage::Stage;
use icd::{ACCELS, MG_MPS2, UG_MPS2};
use nalgebra::SMatrix;
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Settings of the weigher, derived from the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeigherConfig {
    /// Per-sample noise σ of one compensated accelerometer (m/s²).
    pub sigma_mps2: f64,
    pub false_alarm_probability: f64,
    pub classical_isolation_mps2: f64,
    pub isolation_persistence: u32,
    pub scheme: Scheme,
    /// Frames without detection after which a new detection is a new episode (one event).
    pub episode_gap_frames: u64,
}

impl WeigherConfig {
    pub fn from_scenario(s: &Scenario) -> WeigherConfig {
        let sn = &s.sensors;
        let white = sn.accel_noise_ug_rthz * (s.rate_hz as f64).sqrt();
        let quant = sn.accel_quantization_ug / 12f64.sqrt();
        // A floor of 1 µg keeps the test meaningful on ideal (noise-free) sensors.
        let sigma_ug = (white * white + sn.accel_bias_instability_ug.powi(2) + quant * quant)
            .sqrt()
            .max(1.0);
        WeigherConfig {
            sigma_mps2: sigma_ug * UG_MPS2,
            false_alarm_probability: s.fdi.false_alarm_probability,
            classical_isolation_mps2: s.fdi.classical_isolation_mg * MG_MPS2,
            isolation_persistence: s.fdi.isolation_persistence_samples,
            scheme: s.scheme,
            episode_gap_frames: s.rate_hz as u64,
        }
    }
}

pub struct Weigher {
    cfg: WeigherConfig,
    h: SMatrix<f64, ACCELS, 3>,
    /// χ² thresholds for 1, 2 and 3 degrees of freedom (σ² units).
    threshold: [f64; 3],
    isolated: SensorMask,
    persistence: [u32; ACCELS],
    last_detection_seq: Option<u64>,
    seq: SeqGuard,
}

impl Weigher {
    pub fn new(cfg: WeigherConfig) -> Weigher {
        let threshold = std::array::from_fn(|k| {
            ChiSquared::new((k + 1) as f64)
                .expect("dof > 0")
                .inverse_cdf(1.0 - cfg.false_alarm_probability)
        });
        Weigher {
            cfg,
            h: hexad_h(),
            threshold,
            isolated: 0,
            persistence: [0; ACCELS],
            last_detection_seq: None,
            seq: SeqGuard::default(),
        }
    }

    pub fn isolated(&self) -> SensorMask {
        self.isolated
    }

    /// The χ² threshold in use for `dof` degrees of freedom.
    pub fn threshold(&self, dof: usize) -> f64 {
        self.threshold[dof - 1]
    }

    /// One frame; `None` for a repeated frame.
    pub fn step(&mut self, c: &CompFrame, events: &mut Vec<EventFrame>) -> Option<EstFrame> {
        match self.seq.check(c.seq) {
            SeqVerdict::Repeat => {
                events.push(
                    EventFrame::new(EventKind::BadFrame, Stage::FdiWeigher, c.seq, c.t_ns)
                        .with_values(c.seq as f64, 0.0),
                );
                return None;
            }
            SeqVerdict::Gap { missing } => {
                events.push(
                    EventFrame::new(EventKind::FrameGap, Stage::FdiWeigher, c.seq, c.t_ns)
                        .with_values(missing as f64, 0.0),
                );
            }
            SeqVerdict::Next => {}
        }
        let weights_in = [1.0; ACCELS];
        loop {
            let used = c.valid & !self.isolated & ALL_ACCELS;
            let n = used.count_ones();
            let mode = FdiMode::for_sensor_count(n);
            let mut est = EstFrame {
                seq: c.seq,
                t_ns: c.t_ns,
                t_emit_ns: c.t_emit_ns,
                dt_ns: c.dt_ns,
                gyro_rad: c.gyro_rad,
                used,
                isolated: self.isolated,
                mode: mode as u8,
                ..Default::default()
            };
            let Some(sol) = lse::solve(&self.h, &c.accel_mps2, used, &weights_in) else {
                est.mode = FdiMode::NoSolution as u8;
                est.used = 0;
                return Some(est);
            };
            est.f_body_mps2 = sol.x.into();
            est.weights = std::array::from_fn(|i| {
                if used & (1 << i) != 0 {
                    weights_in[i]
                } else {
                    0.0
                }
            });
            est.fault_estimate_mps2 = sol.error_estimate(used);
            if n >= 4 {
                let chi2 = sol.parity_norm2() / (self.cfg.sigma_mps2 * self.cfg.sigma_mps2);
                est.parity_chi2 = chi2;
                est.detected = (chi2 > self.threshold((n - 3) as usize)) as u8;
            }
            if est.detected == 1 && mode == FdiMode::DetectIsolate {
                let blamed = (0..ACCELS)
                    .filter(|i| used & (1 << i) != 0)
                    .max_by(|&a, &b| {
                        let na = sol.residual[a].powi(2) / (1.0 - sol.p_diag[a]);
                        let nb = sol.residual[b].powi(2) / (1.0 - sol.p_diag[b]);
                        na.total_cmp(&nb)
                    })
                    .expect("at least five sensors in use");
                est.blamed = blamed as u8 + 1;
            }
            self.note_detection(&est, events);
            if let Some(k) = self.classical_isolation(&est) {
                self.isolated |= 1 << k;
                self.persistence = [0; ACCELS];
                tracing::warn!(
                    sensor = k + 1,
                    seq = c.seq,
                    estimate_mps2 = est.fault_estimate_mps2[k],
                    "sensor isolated"
                );
                events.push(
                    EventFrame::new(EventKind::Isolated, Stage::FdiWeigher, c.seq, c.t_ns)
                        .with_sensor(k)
                        .with_values(est.fault_estimate_mps2[k], est.parity_chi2),
                );
                // Re-solve this very frame without the isolated sensor.
                continue;
            }
            return Some(est);
        }
    }

    /// One `detected` event at the start of each detection episode.
    fn note_detection(&mut self, est: &EstFrame, events: &mut Vec<EventFrame>) {
        if est.detected == 0 {
            return;
        }
        let new_episode = self
            .last_detection_seq
            .is_none_or(|s| est.seq > s + self.cfg.episode_gap_frames);
        self.last_detection_seq = Some(est.seq);
        if new_episode {
            let mut e = EventFrame::new(EventKind::Detected, Stage::FdiWeigher, est.seq, est.t_ns);
            let value = if est.blamed > 0 {
                est.fault_estimate_mps2[est.blamed as usize - 1]
            } else {
                0.0
            };
            e.sensor = est.blamed as u32;
            events.push(e.with_values(value, est.parity_chi2));
        }
    }

    /// Classical rule: the blamed sensor's estimated error beyond the classical threshold for
    /// `isolation_persistence` consecutive frames.
    fn classical_isolation(&mut self, est: &EstFrame) -> Option<usize> {
        let blamed = (est.blamed > 0).then(|| est.blamed as usize - 1);
        for i in 0..ACCELS {
            let over = blamed == Some(i)
                && est.fault_estimate_mps2[i].abs() > self.cfg.classical_isolation_mps2;
            self.persistence[i] = if over { self.persistence[i] + 1 } else { 0 };
        }
        let k = blamed?;
        (self.persistence[k] >= self.cfg.isolation_persistence).then_some(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn config() -> WeigherConfig {
        let (s, _) = Scenario::load("gto-nominal").unwrap();
        WeigherConfig {
            scheme: Scheme::CLASSICAL,
            ..WeigherConfig::from_scenario(&s)
        }
    }

    fn frame(seq: u64, f: Vector3<f64>, fault: Option<(usize, f64)>) -> CompFrame {
        let h = hexad_h();
        let mut m: [f64; 6] = std::array::from_fn(|i| h.row(i).transpose().dot(&f));
        if let Some((k, b)) = fault {
            m[k] += b;
        }
        CompFrame {
            seq,
            t_ns: (seq + 1) * 2_500_000,
            dt_ns: 2_500_000,
            accel_mps2: m,
            valid: ALL_ACCELS,
            ..Default::default()
        }
    }

    #[test]
    fn the_threshold_is_the_chi2_quantile() {
        let w = Weigher::new(config());
        // Closed-form χ²(3) tail: Q(x) = erfc(√(x/2)) + √(2x/π)·e^(−x/2); Q(35.4058) = 1e-7.
        assert!(
            (w.threshold(3) - 35.4058).abs() < 1e-3,
            "{}",
            w.threshold(3)
        );
        assert!(w.threshold(1) < w.threshold(2) && w.threshold(2) < w.threshold(3));
    }

    #[test]
    fn a_noise_free_fault_is_isolated_on_the_right_sensor_with_its_size() {
        let f = Vector3::new(25.0, -0.5, 0.3);
        for k in 0..ACCELS {
            let b = 0.5; // 51 mg, past the classical threshold
            let mut w = Weigher::new(config());
            let mut ev = Vec::new();
            let mut last = None;
            for seq in 0..20 {
                last = w.step(&frame(seq, f, Some((k, b))), &mut ev);
            }
            let iso: Vec<_> = ev
                .iter()
                .filter(|e| e.kind == EventKind::Isolated as u32)
                .collect();
            assert_eq!(iso.len(), 1, "sensor {k}");
            assert_eq!(iso[0].sensor as usize, k + 1);
            assert!(
                (iso[0].value - b).abs() < 1e-9,
                "estimate {} want {b}",
                iso[0].value
            );
            let det = ev
                .iter()
                .find(|e| e.kind == EventKind::Detected as u32)
                .unwrap();
            assert_eq!(det.seq, 0, "detected in the first faulty frame");
            let last = last.unwrap();
            assert_eq!(last.isolated, 1 << k);
            assert_eq!(last.used.count_ones(), 5);
            // With the sensor gone the solution is exact again.
            assert!((Vector3::from(last.f_body_mps2) - f).norm() < 1e-9);
            assert_eq!(last.detected, 0);
        }
    }

    #[test]
    fn a_10mg_bias_is_detected_but_not_isolated_by_the_classical_scheme() {
        let mut w = Weigher::new(config());
        let mut ev = Vec::new();
        for seq in 0..100 {
            let e = w
                .step(
                    &frame(seq, Vector3::new(20.0, 0.0, 0.0), Some((2, 10.0 * MG_MPS2))),
                    &mut ev,
                )
                .unwrap();
            assert_eq!(e.blamed, 3);
        }
        assert_eq!(w.isolated(), 0);
        assert_eq!(
            ev.iter()
                .filter(|e| e.kind == EventKind::Detected as u32)
                .count(),
            1
        );
    }

    #[test]
    fn reconfiguration_down_to_no_solution() {
        let mut w = Weigher::new(config());
        let mut ev = Vec::new();
        let f = Vector3::new(10.0, 1.0, 2.0);
        let mut c = frame(0, f, None);
        c.valid = 0b001_111;
        let e = w.step(&c, &mut ev).unwrap();
        assert_eq!(FdiMode::from_code(e.mode), FdiMode::DetectOnly);
        c.seq = 1;
        c.valid = 0b000_111;
        let e = w.step(&c, &mut ev).unwrap();
        assert_eq!(FdiMode::from_code(e.mode), FdiMode::NoDetection);
        assert!((Vector3::from(e.f_body_mps2) - f).norm() < 1e-9);
        c.seq = 2;
        c.valid = 0b000_011;
        let e = w.step(&c, &mut ev).unwrap();
        assert_eq!(FdiMode::from_code(e.mode), FdiMode::NoSolution);
    }

    #[test]
    fn four_sensors_detect_but_do_not_blame() {
        let mut w = Weigher::new(config());
        let mut ev = Vec::new();
        let mut c = frame(0, Vector3::new(10.0, 0.0, 0.0), Some((0, 0.5)));
        c.valid = 0b001_111;
        let e = w.step(&c, &mut ev).unwrap();
        assert_eq!(e.detected, 1);
        assert_eq!(e.blamed, 0);
        assert_eq!(w.isolated(), 0);
    }
}
