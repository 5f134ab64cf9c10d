//! The IMU error model and the sensor fault schedule.
//!
//! Accelerometer i measures the mean specific force along its axis, a = h_iᵀ f̄, as
//! `M = c0 + (1 + c1)·a + c2·a² + b(t) + n`, where c0, c1, c2 are the ground calibration
//! plus whatever the fault schedule adds, b(t) a first-order Gauss–Markov bias (bias
//! instability) and n white noise of density N (per-sample σ = N·√f_s). The output is
//! quantized with the remainder carried to the next sample, as a pulse-counting
//! accelerometer does, so quantization never biases the integrated velocity.
//!
//! Each sensor draws from its own random streams, and fault noise from yet another, so a
//! flight with a fault sees exactly the same sensor noise as the same flight without it.

use icd::calibration::GroundCalibration;
use icd::geometry::{gyro_triad, hexad_h};
use icd::scenario::{FaultKind, Scenario, SensorFault};
use icd::{ACCELS, GYROS, UG_MPS2};
use nalgebra::{Matrix3, SMatrix, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Random streams (ChaCha stream ids) of the emulator.
const STREAM_WHITE: u64 = 10;
const STREAM_BIAS: u64 = 20;
const STREAM_FAULT: u64 = 30;
const STREAM_GYRO: u64 = 40;
const STREAM_GYRO_BIAS: u64 = 50;

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}

/// Coefficient errors of one sensor against its ground calibration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CoeffError {
    pub dc0_mps2: f64,
    pub dc1: f64,
    pub dc2_per_mps2: f64,
}

/// What the IMU outputs for one sample, and the truth about its coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    pub accel_mps2: [f64; ACCELS],
    pub gyro_rad: [f64; GYROS],
    pub coeff_error: [CoeffError; ACCELS],
}

pub struct Imu {
    h: SMatrix<f64, ACCELS, 3>,
    g: Matrix3<f64>,
    ground: GroundCalibration,
    white_sigma: f64,
    bias_phi: f64,
    bias_drive: f64,
    bias: [f64; ACCELS],
    quant_step: f64,
    gyro_sigma: f64,
    gyro_bias_radps: [f64; GYROS],
    rng_white: Vec<ChaCha8Rng>,
    rng_bias: Vec<ChaCha8Rng>,
    rng_gyro: Vec<ChaCha8Rng>,
    rate_hz: f64,
    /// The outputs of the scenario's sensors, faults and all.
    flown: Outputs,
    /// The same sensors without their faults, from the same noise ([`Imu::with_twin`]).
    twin: Option<Outputs>,
}

/// What is an output's own, apart from the noise every output of an IMU shares: its fault
/// schedule and the fault's noise, its quantizer's carry, and what a stuck sensor holds.
struct Outputs {
    faults: Vec<SensorFault>,
    spiked: Vec<bool>,
    rng_fault: Vec<ChaCha8Rng>,
    quant_carry: [f64; ACCELS],
    last_out: [f64; ACCELS],
    stuck_at: [Option<f64>; ACCELS],
}

/// What one sensor's outputs share over a sample: its ground calibration, its axis input,
/// its bias instability and white noise, and the quantum.
struct Shared {
    ground: icd::calibration::AccelCoefficients,
    a_mps2: f64,
    bias_mps2: f64,
    white_mps2: f64,
    quant_step_mps2: f64,
}

/// The faults in effect over one sample, per sensor.
#[derive(Default)]
struct InEffect {
    err: [CoeffError; ACCELS],
    extra_noise_sigma: [f64; ACCELS],
    spike: [f64; ACCELS],
    stuck: [bool; ACCELS],
    dead: [bool; ACCELS],
}

impl Outputs {
    fn new(faults: &[SensorFault], seed: u64) -> Outputs {
        Outputs {
            faults: faults.to_vec(),
            spiked: vec![false; faults.len()],
            rng_fault: (0..ACCELS as u64).map(|i| stream(seed, STREAM_FAULT + i)).collect(),
            quant_carry: [0.0; ACCELS],
            last_out: [0.0; ACCELS],
            stuck_at: [None; ACCELS],
        }
    }

    fn active(f: &SensorFault, t1: f64) -> bool {
        t1 > f.start_s && f.end_s.is_none_or(|e| t1 <= e)
    }

    fn in_effect(&mut self, t1: f64, rate_hz: f64) -> InEffect {
        let mut e = InEffect::default();
        for (k, f) in self.faults.iter().enumerate() {
            if !Outputs::active(f, t1) {
                continue;
            }
            let i = f.index();
            let m = f.magnitude_si();
            match f.kind {
                FaultKind::Bias => e.err[i].dc0_mps2 += m,
                FaultKind::Drift => {
                    let until = f.end_s.map_or(t1, |e| t1.min(e));
                    e.err[i].dc0_mps2 += m * (until - f.start_s);
                }
                FaultKind::Scale => e.err[i].dc1 += m,
                FaultKind::SecondOrder => e.err[i].dc2_per_mps2 += m,
                FaultKind::Noise => e.extra_noise_sigma[i] = e.extra_noise_sigma[i].hypot(m * rate_hz.sqrt()),
                FaultKind::Stuck => e.stuck[i] = true,
                FaultKind::Dead => e.dead[i] = true,
                FaultKind::Spike => {
                    if !std::mem::replace(&mut self.spiked[k], true) {
                        e.spike[i] += m;
                    }
                }
            }
        }
        e
    }

    /// Sensor i's output: its ground coefficients plus the faults `e`, on what every
    /// output of the sensor shares.
    fn output(&mut self, i: usize, e: &InEffect, x: &Shared) -> f64 {
        let (c0, c1, c2) = (x.ground.c0_mps2 + e.err[i].dc0_mps2, x.ground.c1 + e.err[i].dc1, x.ground.c2_per_mps2 + e.err[i].dc2_per_mps2);
        let fault_noise =
            if e.extra_noise_sigma[i] > 0.0 { e.extra_noise_sigma[i] * self.rng_fault[i].sample::<f64, _>(StandardNormal) } else { 0.0 };
        let a = x.a_mps2;
        // The order of the sums is the model's: a twin adds its zeros where the faults go,
        // so its output is bit for bit that of a flight without them.
        let m = c0 + (1.0 + c1) * a + c2 * a * a + x.bias_mps2 + x.white_mps2 + fault_noise + e.spike[i];
        let quant_step = x.quant_step_mps2;
        let out = if quant_step > 0.0 {
            let y = m + self.quant_carry[i];
            let q = (y / quant_step).round() * quant_step;
            self.quant_carry[i] = y - q;
            q
        } else {
            m
        };
        let out = if e.dead[i] {
            0.0
        } else if e.stuck[i] {
            *self.stuck_at[i].get_or_insert(self.last_out[i])
        } else {
            self.stuck_at[i] = None;
            out
        };
        self.last_out[i] = out;
        out
    }
}

impl Imu {
    pub fn new(scenario: &Scenario, ground: &GroundCalibration) -> Imu {
        let s = &scenario.sensors;
        let seed = scenario.seed;
        let rate = scenario.rate_hz as f64;
        let dt = 1.0 / rate;
        let bias_sigma = s.accel_bias_instability_ug * UG_MPS2;
        let bias_phi = (-dt / s.accel_bias_correlation_s).exp();
        let mut rng_bias: Vec<_> = (0..ACCELS as u64).map(|i| stream(seed, STREAM_BIAS + i)).collect();
        let mut bias = [0.0; ACCELS];
        for (b, rng) in bias.iter_mut().zip(rng_bias.iter_mut()) {
            *b = bias_sigma * rng.sample::<f64, _>(StandardNormal);
        }
        let mut rng_gb = stream(seed, STREAM_GYRO_BIAS);
        let gyro_bias_sigma = s.gyro_bias_deg_h.to_radians() / 3600.0;
        let gyro_bias_radps = std::array::from_fn(|_| gyro_bias_sigma * rng_gb.sample::<f64, _>(StandardNormal));
        Imu {
            h: hexad_h(),
            g: gyro_triad(),
            ground: ground.clone(),
            white_sigma: s.accel_white_sigma_mps2(scenario.rate_hz),
            bias_phi,
            bias_drive: bias_sigma * (1.0 - bias_phi * bias_phi).sqrt(),
            bias,
            quant_step: s.accel_quantization_ug * UG_MPS2,
            gyro_sigma: s.gyro_noise_deg_rth.to_radians() / 60.0 * dt.sqrt(),
            gyro_bias_radps,
            rng_white: (0..ACCELS as u64).map(|i| stream(seed, STREAM_WHITE + i)).collect(),
            rng_bias,
            rng_gyro: (0..GYROS as u64).map(|i| stream(seed, STREAM_GYRO + i)).collect(),
            rate_hz: rate,
            flown: Outputs::new(&scenario.faults, seed),
            twin: None,
        }
    }

    /// An IMU that also gives, from the very same noise, what its sensors would output
    /// without the scenario's faults: the fault-free twin of a campaign's run, bit for bit
    /// what an IMU of the scenario without faults gives, for the cost of its outputs alone
    /// (the noise draws are the most of a sample's cost).
    pub fn with_twin(scenario: &Scenario, ground: &GroundCalibration) -> Imu {
        let imu = Imu::new(scenario, ground);
        Imu { twin: Some(Outputs::new(&[], scenario.seed)), ..imu }
    }

    /// Measures one sample interval ending at `t1` with mean body specific force `f_body`
    /// and body rotation `dtheta_body`.
    pub fn measure(&mut self, t1: f64, dt: f64, f_body: &Vector3<f64>, dtheta_body: &Vector3<f64>) -> ImuSample {
        self.measure_with_twin(t1, dt, f_body, dtheta_body).0
    }

    /// [`Imu::measure`], and the twin's sample where the IMU has one ([`Imu::with_twin`]).
    pub fn measure_with_twin(
        &mut self,
        t1: f64,
        dt: f64,
        f_body: &Vector3<f64>,
        dtheta_body: &Vector3<f64>,
    ) -> (ImuSample, Option<ImuSample>) {
        let flown_faults = self.flown.in_effect(t1, self.rate_hz);
        let twin_faults = self.twin.as_mut().map(|t| t.in_effect(t1, self.rate_hz));
        let a = self.h * f_body;
        let mut accel = [0.0; ACCELS];
        let mut twin_accel = [0.0; ACCELS];
        for i in 0..ACCELS {
            let white: f64 = self.rng_white[i].sample(StandardNormal);
            let drive: f64 = self.rng_bias[i].sample(StandardNormal);
            self.bias[i] = self.bias_phi * self.bias[i] + self.bias_drive * drive;
            let shared = Shared {
                ground: *self.ground.sensor(i),
                a_mps2: a[i],
                bias_mps2: self.bias[i],
                white_mps2: self.white_sigma * white,
                quant_step_mps2: self.quant_step,
            };
            accel[i] = self.flown.output(i, &flown_faults, &shared);
            if let (Some(twin), Some(e)) = (self.twin.as_mut(), twin_faults.as_ref()) {
                twin_accel[i] = twin.output(i, e, &shared);
            }
        }

        let w = self.g * dtheta_body;
        let gyro = std::array::from_fn(|j| {
            let n: f64 = self.rng_gyro[j].sample(StandardNormal);
            w[j] + self.gyro_bias_radps[j] * dt + self.gyro_sigma * n
        });
        let flown = ImuSample { accel_mps2: accel, gyro_rad: gyro, coeff_error: flown_faults.err };
        let twin = twin_faults.map(|e| ImuSample { accel_mps2: twin_accel, gyro_rad: gyro, coeff_error: e.err });
        (flown, twin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use icd::{G0_MPS2, MG_MPS2};

    fn ideal(faults: &str) -> Scenario {
        let text = format!(
            "name = \"t\"\nprofile = \"static\"\n[sensors]\naccel_noise_ug_rthz = 0.0\naccel_bias_instability_ug = 0.0\naccel_quantization_ug = 0.0\ngyro_noise_deg_rth = 0.0\ngyro_bias_deg_h = 0.0\n{faults}"
        );
        Scenario::parse(&text, "t").unwrap()
    }

    fn zero_ground() -> GroundCalibration {
        let mut g = GroundCalibration::builtin();
        for a in &mut g.accel {
            a.c0_mps2 = 0.0;
            a.c1 = 0.0;
            a.c2_per_mps2 = 0.0;
        }
        g
    }

    #[test]
    fn an_ideal_sensor_measures_its_axis_component() {
        let mut imu = Imu::new(&ideal(""), &zero_ground());
        let f = Vector3::new(9.0, -2.0, 1.0);
        let s = imu.measure(0.0025, 0.0025, &f, &Vector3::new(1e-4, 0.0, -2e-4));
        let want = hexad_h() * f;
        for i in 0..ACCELS {
            assert!((s.accel_mps2[i] - want[i]).abs() < 1e-15);
        }
        let body = gyro_triad().transpose() * Vector3::from(s.gyro_rad);
        assert!((body - Vector3::new(1e-4, 0.0, -2e-4)).norm() < 1e-18);
    }

    #[test]
    fn the_coefficient_model_is_applied() {
        let mut g = zero_ground();
        g.accel[1].c0_mps2 = 0.01;
        g.accel[1].c1 = 1e-3;
        g.accel[1].c2_per_mps2 = 1e-4;
        let mut imu = Imu::new(&ideal(""), &g);
        let f = Vector3::new(20.0, 0.0, 0.0);
        let a = (hexad_h() * f)[1];
        let s = imu.measure(0.0025, 0.0025, &f, &Vector3::zeros());
        assert!((s.accel_mps2[1] - (0.01 + 1.001 * a + 1e-4 * a * a)).abs() < 1e-12);
    }

    #[test]
    fn a_bias_fault_starts_on_schedule() {
        let mut imu = Imu::new(&ideal("[[fault]]\nsensor = 3\nkind = \"bias\"\nstart_s = 0.005\nmagnitude = 10.0\n"), &zero_ground());
        let f = Vector3::new(10.0, 0.0, 0.0);
        let a = (hexad_h() * f)[2];
        let before = imu.measure(0.005, 0.0025, &f, &Vector3::zeros());
        let after = imu.measure(0.0075, 0.0025, &f, &Vector3::zeros());
        assert_eq!(before.accel_mps2[2], a);
        assert!((after.accel_mps2[2] - a - 0.0980665).abs() < 1e-12);
        assert!((after.coeff_error[2].dc0_mps2 - 0.0980665).abs() < 1e-15);
        assert_eq!(after.accel_mps2[0], before.accel_mps2[0]);
    }

    #[test]
    fn stuck_dead_and_spike_outputs() {
        let faults = "[[fault]]\nsensor = 1\nkind = \"stuck\"\nstart_s = 0.004\n\
                      [[fault]]\nsensor = 2\nkind = \"dead\"\nstart_s = 0.004\n\
                      [[fault]]\nsensor = 4\nkind = \"spike\"\nstart_s = 0.004\nmagnitude = 100.0\n";
        let mut imu = Imu::new(&ideal(faults), &zero_ground());
        let s1 = imu.measure(0.0025, 0.0025, &Vector3::new(5.0, 0.0, 0.0), &Vector3::zeros());
        let s2 = imu.measure(0.005, 0.0025, &Vector3::new(7.0, 0.0, 0.0), &Vector3::zeros());
        let s3 = imu.measure(0.0075, 0.0025, &Vector3::new(9.0, 0.0, 0.0), &Vector3::zeros());
        assert_eq!(s2.accel_mps2[0], s1.accel_mps2[0]);
        assert_eq!(s3.accel_mps2[0], s1.accel_mps2[0]);
        assert_eq!(s2.accel_mps2[1], 0.0);
        let a4 = |f: f64| (hexad_h() * Vector3::new(f, 0.0, 0.0))[3];
        assert!((s2.accel_mps2[3] - a4(7.0) - 0.980665).abs() < 1e-12);
        assert!((s3.accel_mps2[3] - a4(9.0)).abs() < 1e-12);
    }

    #[test]
    fn white_noise_has_the_specified_density() {
        let scn = Scenario::parse(
            "name = \"t\"\nprofile = \"static\"\n[sensors]\naccel_bias_instability_ug = 0.0\naccel_quantization_ug = 0.0\n",
            "t",
        )
        .unwrap();
        let mut imu = Imu::new(&scn, &zero_ground());
        let n = 40_000;
        let mut sum2 = 0.0;
        for k in 0..n {
            let s = imu.measure((k + 1) as f64 * 0.0025, 0.0025, &Vector3::zeros(), &Vector3::zeros());
            sum2 += s.accel_mps2[0] * s.accel_mps2[0];
        }
        let sigma = (sum2 / n as f64).sqrt();
        let want = 20.0 * UG_MPS2 * 400f64.sqrt();
        assert!((sigma / want - 1.0).abs() < 0.02, "σ {sigma} want {want}");
    }

    /// The gyros: each increment is the rotation about its axis, plus the flight's constant
    /// bias times Δt, plus angle random walk of N(0, (ARW·√Δt)²) per sample (ARW in °/√h,
    /// bias in °/h). The bias alone is exact; the walk's σ over 40 000 samples within 2 %
    /// (the sample σ's relative sd is 1/√(2n) = 0.35 %: 6 sd); the bias is drawn once per
    /// flight with σ `gyro_bias_deg_h`: over 200 seeds (600 draws) within 12 % (4 sd of
    /// 1/√(2·600) = 2.9 %).
    #[test]
    fn the_gyros_have_their_bias_and_angle_random_walk() {
        let gyro = |sensors: &str, seed: u64| {
            let mut s = static_with(&format!("accel_noise_ug_rthz = 0.0\naccel_bias_instability_ug = 0.0\n{sensors}"), "");
            s.seed = seed;
            s
        };
        let dt = 0.0025;
        let turn = Vector3::new(2e-4, -1e-4, 3e-4);
        let rotation = gyro_triad() * turn;
        let mut imu = Imu::new(&gyro("gyro_noise_deg_rth = 0.0\ngyro_bias_deg_h = 50.0", 1), &zero_ground());
        let bias = imu.gyro_bias_radps;
        assert!(bias.iter().all(|b| b.abs() > 0.0));
        let s = imu.measure(dt, dt, &Vector3::zeros(), &turn);
        for j in 0..GYROS {
            assert!(
                (s.gyro_rad[j] - (rotation[j] + bias[j] * dt)).abs() < 1e-18,
                "gyro {j}: {} against {}",
                s.gyro_rad[j],
                rotation[j] + bias[j] * dt
            );
        }
        let mut imu = Imu::new(&gyro("gyro_noise_deg_rth = 0.1\ngyro_bias_deg_h = 0.0", 1), &zero_ground());
        let n = 40_000;
        let mut sum2 = [0.0; GYROS];
        for k in 0..n {
            let s = imu.measure((k + 1) as f64 * dt, dt, &Vector3::zeros(), &Vector3::zeros());
            for j in 0..GYROS {
                sum2[j] += s.gyro_rad[j] * s.gyro_rad[j];
            }
        }
        let want = 0.1f64.to_radians() / 60.0 * dt.sqrt();
        for (j, s2) in sum2.iter().enumerate() {
            let sigma = (s2 / n as f64).sqrt();
            assert!((sigma / want - 1.0).abs() < 0.02, "gyro {j}: σ {sigma} rad against {want}");
        }
        let draws: Vec<f64> =
            (1..=200).flat_map(|seed| Imu::new(&gyro("gyro_bias_deg_h = 3.0", seed), &zero_ground()).gyro_bias_radps).collect();
        let sigma = (draws.iter().map(|b| b * b).sum::<f64>() / draws.len() as f64).sqrt();
        let want = 3.0f64.to_radians() / 3600.0;
        assert!((sigma / want - 1.0).abs() < 0.12, "bias σ {sigma} rad/s against {want}");
    }

    #[test]
    fn quantization_carries_its_remainder() {
        let scn = Scenario::parse("name = \"t\"\nprofile = \"static\"\n[sensors]\naccel_noise_ug_rthz = 0.0\naccel_bias_instability_ug = 0.0\naccel_quantization_ug = 1.0\n", "t").unwrap();
        let mut imu = Imu::new(&scn, &zero_ground());
        let f = Vector3::new(1.234_567_89, 0.0, 0.0);
        let a = (hexad_h() * f)[0];
        let mut total = 0.0;
        let n = 1000;
        for k in 0..n {
            let s = imu.measure((k + 1) as f64 * 0.0025, 0.0025, &f, &Vector3::zeros());
            assert!((s.accel_mps2[0] / UG_MPS2 - (s.accel_mps2[0] / UG_MPS2).round()).abs() < 1e-6);
            total += s.accel_mps2[0];
        }
        // Sum of outputs is off by less than one quantum, however many samples.
        assert!((total - a * n as f64).abs() <= UG_MPS2);
    }

    fn static_with(sensors: &str, faults: &str) -> Scenario {
        Scenario::parse(&format!("name = \"t\"\nprofile = \"static\"\n[sensors]\n{sensors}\n{faults}"), "t").unwrap()
    }

    /// The bias instability is a first-order Gauss–Markov process with the σ and the
    /// correlation time the scenario names, started in its stationary distribution.
    /// τ = 1 s here so that 1000 s hold many correlation times: over six sensors that is
    /// N_eff = 6·T/(2τ) = 3000 independent looks, so the pooled variance has a relative
    /// sd of √(2/N_eff) = 2.6 % (σ: 1.3 %) and the autocorrelation at lag τ an sd of about
    /// 1/√N_eff = 0.018. Bounds at 4 sd: σ within 5 %, ρ(τ) within 0.075 of e⁻¹ (a τ off by
    /// 2× gives 0.61 or 0.14; a drive without √(1−φ²) a σ 29× too large).
    #[test]
    fn bias_instability_has_its_sigma_and_correlation_time() {
        let scn = static_with(
            "accel_noise_ug_rthz = 0.0\naccel_quantization_ug = 0.0\naccel_bias_instability_ug = 10.0\naccel_bias_correlation_s = 1.0\ngyro_noise_deg_rth = 0.0\ngyro_bias_deg_h = 0.0",
            "",
        );
        let mut imu = Imu::new(&scn, &zero_ground());
        let (n, lag) = (400_000, 400);
        let series: Vec<[f64; ACCELS]> =
            (0..n).map(|k| imu.measure((k + 1) as f64 * 0.0025, 0.0025, &Vector3::zeros(), &Vector3::zeros()).accel_mps2).collect();
        let (mut s0, mut s_lag) = (0.0, 0.0);
        for k in 0..n - lag {
            for i in 0..ACCELS {
                s0 += series[k][i] * series[k][i];
                s_lag += series[k][i] * series[k + lag][i];
            }
        }
        let sigma = (s0 / ((n - lag) * ACCELS) as f64).sqrt();
        let rho = s_lag / s0;
        assert!((sigma / (10.0 * UG_MPS2) - 1.0).abs() < 0.05, "σ {} µg", sigma / UG_MPS2);
        assert!((rho - (-1.0f64).exp()).abs() < 0.075, "ρ(τ) {rho}");
    }

    /// Each coefficient fault in its own unit: scale in ppm (1 + c1), second order in µg/g²,
    /// a drift in µg/s from its start, every one of them gone after `end_s` (the fault is
    /// active on (start_s, end_s]).
    #[test]
    fn scale_second_order_and_drift_faults_follow_their_units_and_their_schedule() {
        let faults = "[[fault]]\nsensor = 1\nkind = \"scale\"\nstart_s = 1.0\nend_s = 3.0\nmagnitude = 500.0\n\
                      [[fault]]\nsensor = 2\nkind = \"second_order\"\nstart_s = 1.0\nend_s = 3.0\nmagnitude = 100.0\n\
                      [[fault]]\nsensor = 3\nkind = \"drift\"\nstart_s = 1.0\nend_s = 3.0\nmagnitude = 40.0\n";
        let mut imu = Imu::new(&ideal(faults), &zero_ground());
        let f = Vector3::new(2.0 * G0_MPS2, 0.0, 0.0);
        let a = hexad_h() * f;
        let at = |imu: &mut Imu, t: f64| imu.measure(t, 0.0025, &f, &Vector3::zeros()).accel_mps2;
        let before = at(&mut imu, 1.0);
        for i in 0..ACCELS {
            assert!((before[i] - a[i]).abs() < 1e-12, "sensor {} before the start", i + 1);
        }
        let during = at(&mut imu, 2.0);
        assert!((during[0] - (1.0 + 500e-6) * a[0]).abs() < 1e-12);
        let g_units = a[1] / G0_MPS2;
        assert!((during[1] - a[1] - 100.0 * UG_MPS2 * g_units * g_units).abs() < 1e-12);
        assert!((during[2] - a[2] - 40.0 * UG_MPS2 * 1.0).abs() < 1e-12, "drift after 1 s: 40 µg");
        let at_end = at(&mut imu, 3.0);
        assert!((at_end[2] - a[2] - 80.0 * UG_MPS2).abs() < 1e-12, "the last active sample");
        let after = at(&mut imu, 3.0025);
        for i in 0..ACCELS {
            assert!((after[i] - a[i]).abs() < 1e-12, "sensor {} after end_s", i + 1);
        }
    }

    /// A noise fault adds white noise of its density (µg/√Hz: per-sample σ = N·√f_s) from
    /// its own stream, and any fault leaves the sensor noise of the fault-free flight
    /// untouched: the difference of the two flights is the fault alone, bit for bit on the
    /// other sensors. The σ of the difference over n = 40 000 samples has a relative sd of
    /// 1/√(2n) = 0.35 %; bound 2 % (a density taken per sample instead of per √Hz is 20×).
    #[test]
    fn a_noise_fault_has_its_density_and_no_fault_changes_the_sensor_noise() {
        let sensors = "accel_noise_ug_rthz = 20.0\naccel_quantization_ug = 0.0\naccel_bias_instability_ug = 10.0";
        let faulty = static_with(
            sensors,
            "[[fault]]\nsensor = 5\nkind = \"noise\"\nstart_s = 0.0\nmagnitude = 50.0\n\
             [[fault]]\nsensor = 2\nkind = \"bias\"\nstart_s = 0.0\nmagnitude = 1.0\n",
        );
        let (mut with, mut without) = (Imu::new(&faulty, &zero_ground()), Imu::new(&static_with(sensors, ""), &zero_ground()));
        let n = 40_000;
        let mut sum2 = 0.0;
        let f = Vector3::new(3.0, -1.0, 9.0);
        for k in 0..n {
            let t = (k + 1) as f64 * 0.0025;
            let (a, b) = (with.measure(t, 0.0025, &f, &Vector3::zeros()), without.measure(t, 0.0025, &f, &Vector3::zeros()));
            for i in [0, 2, 3, 5] {
                assert_eq!(a.accel_mps2[i], b.accel_mps2[i], "sensor {} at sample {k}", i + 1);
            }
            assert!((a.accel_mps2[1] - b.accel_mps2[1] - MG_MPS2).abs() < 1e-12);
            let d = a.accel_mps2[4] - b.accel_mps2[4];
            sum2 += d * d;
        }
        let sigma = (sum2 / n as f64).sqrt();
        let want = 50.0 * UG_MPS2 * 400f64.sqrt();
        assert!((sigma / want - 1.0).abs() < 0.02, "σ {sigma} want {want}");
    }
}
