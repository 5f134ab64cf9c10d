//! The sensor-emulator stage: the flight profile and its truth, the IMU error model and the
//! sensor fault schedule. [`Emulator::step`] produces one sample (a raw frame for the graph,
//! a truth frame for the report); the binary around it only moves frames.
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

pub mod ascent;
pub mod imu;
pub mod motion;
pub mod pace;
pub mod source;
pub mod stand;
pub mod udp;
pub mod vehicle;

use icd::calibration::GroundCalibration;
use icd::frames::{EventFrame, RawFrame, TruthFrame};
use icd::run::Alignment;
use icd::scenario::{Profile, Scenario};
use imu::Imu;
use motion::{Motion, Trajectory};

/// The truth of a profile at a sample rate.
pub fn trajectory(profile: Profile, rate_hz: u32) -> Box<dyn Trajectory> {
    // RK4 at half the sample interval: the ascent's truth error stays far below anything
    // the navigation could see.
    let max_step_s = 0.5 / rate_hz as f64;
    match profile {
        Profile::Gto => Box::new(ascent::Ascent::gto(max_step_s)),
        Profile::Polar => Box::new(ascent::Ascent::polar(max_step_s)),
        Profile::Sine => Box::new(stand::Stand::sine()),
        Profile::Static => Box::new(stand::Stand::at_rest()),
    }
}

pub struct Emulator {
    samples: Samples,
    seq: u64,
    frames: u64,
    dt_ns: u64,
}

/// Where the samples come from: the physics through the sensor model, or a log.
enum Samples {
    Model { truth: Box<dyn Trajectory>, imu: Imu },
    Log { log: std::sync::Arc<source::LogSamples>, alignment: Alignment, injection_s: Option<f64>, truth: bool },
}

/// The flight interval of sample `seq`: [t0, t1] in seconds, exactly as every flight
/// computes it (so a recorded trajectory replays bit for bit).
fn interval_s(seq: u64, dt_ns: u64) -> (f64, f64) {
    ((seq * dt_ns) as f64 * 1e-9, ((seq + 1) * dt_ns) as f64 * 1e-9)
}

/// A profile's truth over a whole flight, computed once: it depends on the profile and the
/// sample rate alone (no seed, no sensor fault moves the vehicle), so the many flights of a
/// campaign replay it instead of integrating it again ([`Emulator::with_trajectory`]).
#[derive(Debug, Clone)]
pub struct Recorded {
    initial: (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>, nalgebra::UnitQuaternion<f64>),
    injection_s: Option<f64>,
    motions: std::sync::Arc<[Motion]>,
    next: usize,
}

impl Recorded {
    /// Integrates the truth of `scenario`'s profile over all its samples.
    pub fn of(scenario: &Scenario) -> Recorded {
        let mut truth = trajectory(scenario.profile, scenario.rate_hz);
        let dt_ns = scenario.dt_ns();
        let motions: Vec<Motion> = (0..scenario.frame_count())
            .map(|seq| {
                let (t0, t1) = interval_s(seq, dt_ns);
                truth.advance(t0, t1)
            })
            .collect();
        Recorded { initial: truth.initial(), injection_s: truth.injection_s(), motions: motions.into(), next: 0 }
    }

    /// A replay from the first sample (the samples are shared, not copied).
    pub fn replay(&self) -> Recorded {
        Recorded { next: 0, ..self.clone() }
    }

    pub fn samples(&self) -> usize {
        self.motions.len()
    }
}

impl Trajectory for Recorded {
    fn initial(&self) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>, nalgebra::UnitQuaternion<f64>) {
        self.initial
    }

    fn advance(&mut self, _t0: f64, _t1: f64) -> Motion {
        let m = self.motions[self.next];
        self.next += 1;
        m
    }

    fn injection_s(&self) -> Option<f64> {
        self.injection_s
    }
}

impl Emulator {
    pub fn new(scenario: &Scenario, ground: &GroundCalibration) -> Emulator {
        Emulator::with_trajectory(scenario, ground, trajectory(scenario.profile, scenario.rate_hz))
    }

    /// An emulator whose truth is `truth` (a [`Recorded`] replay of the same profile and
    /// rate gives the very samples [`Emulator::new`] would).
    pub fn with_trajectory(scenario: &Scenario, ground: &GroundCalibration, truth: Box<dyn Trajectory>) -> Emulator {
        Emulator::of_samples(scenario, Samples::Model { truth, imu: Imu::new(scenario, ground) })
    }

    /// An emulator that also gives, with every sample, the fault-free twin's: the samples
    /// an emulator of `scenario` without its faults would give, bit for bit, from the same
    /// noise drawn once ([`Emulator::step_with_twin`]).
    pub fn with_twin(scenario: &Scenario, ground: &GroundCalibration, truth: Box<dyn Trajectory>) -> Emulator {
        Emulator::of_samples(scenario, Samples::Model { truth, imu: Imu::with_twin(scenario, ground) })
    }

    /// The samples of `scenario`'s source: the emulator's, or the log the flight plan
    /// found (`run.source`), read again here.
    pub fn for_run(run: &icd::run::RunConfig) -> Result<Emulator, icd::input::InputError> {
        let Some(found) = &run.source else {
            return Ok(Emulator::new(&run.scenario, &run.ground));
        };
        let log = source::LogSamples::load(std::path::Path::new(&found.path))?;
        check_log(&run.scenario, &log, &found.path)?;
        Ok(Emulator::from_log(&run.scenario, std::sync::Arc::new(log), found.truth))
    }

    /// An emulator that hands out a log's samples (checked with [`check_log`]); `truth`:
    /// whether to hand out its truth too.
    pub fn from_log(scenario: &Scenario, log: std::sync::Arc<source::LogSamples>, truth: bool) -> Emulator {
        let pad = trajectory(scenario.profile, scenario.rate_hz);
        let alignment = given_or_pad(scenario, pad.as_ref());
        // Without truth there is no injection orbit to judge against.
        let injection_s = pad.injection_s().filter(|_| truth);
        Emulator::of_samples(scenario, Samples::Log { log, alignment, injection_s, truth })
    }

    /// An emulator of `scenario`'s flight, from its first sample, taking them from `samples`.
    fn of_samples(scenario: &Scenario, samples: Samples) -> Emulator {
        Emulator { samples, seq: 0, frames: scenario.frame_count(), dt_ns: scenario.dt_ns() }
    }

    /// The pre-launch alignment handed to the navigator: the exact initial truth (a log:
    /// `[source.alignment]`, else the profile's pad state).
    pub fn alignment(&self) -> Alignment {
        match &self.samples {
            Samples::Model { truth, .. } => pad_alignment(truth.as_ref()),
            Samples::Log { alignment, .. } => *alignment,
        }
    }

    /// End of powered flight (ascents), where the injection orbit is judged.
    pub fn injection_s(&self) -> Option<f64> {
        match &self.samples {
            Samples::Model { truth, .. } => truth.injection_s(),
            Samples::Log { injection_s, .. } => *injection_s,
        }
    }

    /// Whether [`Emulator::step`]'s truth frames are truth (else they are not to be sent).
    pub fn has_truth(&self) -> bool {
        match &self.samples {
            Samples::Model { .. } => true,
            Samples::Log { truth, .. } => *truth,
        }
    }

    /// The frame_gap event of a log's gap that starts at sample `seq` (value: samples
    /// missing; value2 = 1: held from the sample before, not lost on the way).
    pub fn gap_event(&self, seq: u64) -> Option<EventFrame> {
        let samples = self.gap_at(seq)?;
        Some(icd::source::gap_event(seq, self.dt_ns, samples as f64, icd::source::GAP_HELD))
    }

    /// Samples the log has no row for, starting at sample `seq` (held from the one before).
    pub fn gap_at(&self, seq: u64) -> Option<u64> {
        match &self.samples {
            Samples::Model { .. } => None,
            Samples::Log { log, .. } => log.gaps.binary_search_by_key(&seq, |g| g.first_seq).ok().map(|i| log.gaps[i].samples),
        }
    }

    pub fn frames_total(&self) -> u64 {
        self.frames
    }

    /// The next sample, or `None` once the flight is over. `t_emit_ns` is left 0: the
    /// binary stamps it when it really emits.
    pub fn step(&mut self) -> Option<(RawFrame, TruthFrame)> {
        self.step_with_twin().map(|(flown, _)| flown)
    }

    /// [`Emulator::step`], and the sample of the fault-free twin where the emulator has one
    /// ([`Emulator::with_twin`]).
    pub fn step_with_twin(&mut self) -> Option<((RawFrame, TruthFrame), Option<(RawFrame, TruthFrame)>)> {
        if self.seq >= self.frames {
            return None;
        }
        let seq = self.seq;
        self.seq += 1;
        let (truth, imu) = match &mut self.samples {
            Samples::Model { truth, imu } => (truth, imu),
            Samples::Log { log, truth, .. } => {
                let raw = log.raws[seq as usize];
                let t = if *truth { log.truths[seq as usize] } else { TruthFrame { seq, t_ns: raw.t_ns, ..TruthFrame::default() } };
                return Some(((raw, t), None));
            }
        };
        let (t0, t1) = interval_s(seq, self.dt_ns);
        let m = truth.advance(t0, t1);
        let (s, twin) = imu.measure_with_twin(t1, t1 - t0, &m.f_body_mean_mps2, &m.dtheta_body_rad);
        Some((frames_of(seq, self.dt_ns, &m, &s), twin.map(|s| frames_of(seq, self.dt_ns, &m, &s))))
    }
}

/// Sample `seq`'s frames: the raw one of the IMU's sample `s`, and the truth of the motion
/// `m` and of the sensors' coefficients.
fn frames_of(seq: u64, dt_ns: u64, m: &Motion, s: &imu::ImuSample) -> (RawFrame, TruthFrame) {
    let t_ns = (seq + 1) * dt_ns;
    let raw = RawFrame { seq, t_ns, t_emit_ns: 0, dt_ns, accel_mps2: s.accel_mps2, gyro_rad: s.gyro_rad };
    let q = m.q_body_to_eci;
    let truth = TruthFrame {
        seq,
        t_ns,
        t_emit_ns: 0,
        r_eci_m: m.r_eci_m.into(),
        v_eci_mps: m.v_eci_mps.into(),
        q_body_to_eci: [q.w, q.i, q.j, q.k],
        f_body_mps2: m.f_body_mean_mps2.into(),
        mass_kg: m.mass_kg,
        c0_err_mps2: s.coeff_error.map(|e| e.dc0_mps2),
        c1_err: s.coeff_error.map(|e| e.dc1),
        c2_err_per_mps2: s.coeff_error.map(|e| e.dc2_per_mps2),
        powered: m.powered as u32,
        _pad: 0,
    };
    (raw, truth)
}

/// Where the navigation of a flight from another source than the emulator starts:
/// `[source.alignment]`, else the profile's pad state.
pub fn source_alignment(scenario: &Scenario) -> Alignment {
    given_or_pad(scenario, trajectory(scenario.profile, scenario.rate_hz).as_ref())
}

fn given_or_pad(scenario: &Scenario, pad: &dyn Trajectory) -> Alignment {
    scenario.source.alignment.unwrap_or_else(|| pad_alignment(pad))
}

fn pad_alignment(truth: &dyn Trajectory) -> Alignment {
    let (r, v, q) = truth.initial();
    Alignment { r_eci_m: r.into(), v_eci_mps: v.into(), q_body_to_eci: [q.w, q.i, q.j, q.k] }
}

/// What a log must hold for `scenario` to fly it: its sample interval, and as many samples
/// as the flight has. `origin` names the log in errors.
pub fn check_log(scenario: &Scenario, log: &source::LogSamples, origin: &str) -> Result<(), icd::input::InputError> {
    if log.dt_ns != scenario.dt_ns() {
        return Err(icd::input::InputError::new(
            origin,
            "/hexad/raw.dt_ns",
            format!("{} ns: the scenario's rate_hz = {} wants {} ns between samples", log.dt_ns, scenario.rate_hz, scenario.dt_ns()),
        ));
    }
    let (have, want) = (log.raws.len() as u64, scenario.frame_count());
    if have < want {
        return Err(icd::input::InputError::new(
            origin,
            "/hexad/raw",
            format!(
                "{have} samples: the scenario's duration_s = {} wants {want}; want a duration of at most {} s",
                scenario.duration_s(),
                have as f64 * log.dt_ns as f64 * 1e-9
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use icd::frames::EventKind;

    /// Sample k covers [k·Δt, (k + 1)·Δt] of flight time (it goes out when its interval
    /// ends, DESIGN §3), from the integer nanoseconds, so that no rate accumulates rounding.
    #[test]
    fn a_sample_covers_its_own_interval_of_the_flight() {
        assert_eq!(interval_s(0, 2_500_000), (0.0, 0.0025));
        assert_eq!(interval_s(399, 2_500_000), (0.9975, 1.0));
        assert_eq!(interval_s(3_600_000, 1_000_000), (3600.0, 3600.001));
    }

    /// Each sample's gyro bias is its rate times that sample's own interval: a stand at rest
    /// with noiseless gyros reads the same increments in its first and its thousandth sample.
    #[test]
    fn a_resting_stands_gyros_read_the_same_every_sample() {
        let s = Scenario::parse("name = \"t\"\nprofile = \"static\"\n[sensors]\ngyro_noise_deg_rth = 0.0\ngyro_bias_deg_h = 10.0\n", "t")
            .unwrap();
        let mut e = Emulator::new(&s, &GroundCalibration::builtin());
        let first = e.step().unwrap().0.gyro_rad;
        let thousandth = (1..1000).map(|_| e.step().unwrap().0.gyro_rad).last().unwrap();
        for j in 0..3 {
            assert!((first[j] - thousandth[j]).abs() < 1e-15, "gyro {j}: {} then {}", first[j], thousandth[j]);
        }
    }

    #[test]
    fn frames_are_numbered_and_timed() {
        let (s, _) = Scenario::load("gto-nominal").unwrap();
        let mut e = Emulator::new(&s, &GroundCalibration::builtin());
        let (r0, t0) = e.step().unwrap();
        let (r1, _) = e.step().unwrap();
        assert_eq!((r0.seq, r1.seq), (0, 1));
        assert_eq!(r0.t_ns, 2_500_000);
        assert_eq!(t0.t_ns, r0.t_ns);
        assert_eq!(e.frames_total(), 480_000);
        assert_eq!(e.injection_s(), Some(1200.0));
    }

    /// A recorded truth replays the very samples the profile gives — whatever the seed and
    /// the faults of the flight that replays it (the truth depends on neither).
    #[test]
    fn a_recorded_trajectory_replays_bit_for_bit_for_any_seed_and_fault() {
        let (mut s, _) = Scenario::load("gto-bias-10mg").unwrap();
        s.duration_s = Some(50.0);
        let g = GroundCalibration::builtin();
        let recorded = Recorded::of(&s);
        assert_eq!(recorded.samples() as u64, s.frame_count());
        for seed in [1, 99] {
            let mut flown = s.clone();
            flown.seed = seed;
            let mut a = Emulator::new(&flown, &g);
            let mut b = Emulator::with_trajectory(&flown, &g, Box::new(recorded.replay()));
            assert_eq!(a.alignment(), b.alignment());
            assert_eq!(a.injection_s(), b.injection_s());
            while let Some(x) = a.step() {
                assert_eq!(Some(x), b.step());
            }
            assert_eq!(b.step(), None);
        }
        // A replay of a replay half flown starts from the first sample again.
        let mut half = recorded.replay();
        let first = half.advance(0.0, 0.0);
        for _ in 1..100 {
            half.advance(0.0, 0.0);
        }
        assert_eq!(half.replay().advance(0.0, 0.0), first);
    }

    /// An emulator with a twin flies the scenario's samples bit for bit, and its twin those
    /// of the same scenario without faults, every fault kind on, through the quantizer (each
    /// output keeps its own carry: one carry shared would move the twin's last bits).
    #[test]
    fn a_twin_is_bit_for_bit_the_flight_without_the_faults() {
        let (mut s, _) = Scenario::load("gto-nominal").unwrap();
        s.duration_s = Some(10.0);
        s.seed = 7;
        assert!(s.sensors.accel_quantization_ug > 0.0, "the quantizer's carry is part of what is proven");
        use icd::scenario::{FaultKind, SensorFault};
        let kinds = [(FaultKind::Bias, 1.0), (FaultKind::Scale, 3000.0), (FaultKind::Drift, 0.2), (FaultKind::Noise, 80.0)];
        let kinds = kinds.into_iter().chain([(FaultKind::Stuck, 0.0), (FaultKind::Spike, 5.0)]);
        s.faults = kinds
            .enumerate()
            .map(|(k, (kind, m))| SensorFault { sensor: k as u32 % 5 + 2, kind, start_s: 1.0 + k as f64, magnitude: Some(m), end_s: None })
            .collect();
        let mut fault_free = s.clone();
        fault_free.faults.clear();
        let g = GroundCalibration::builtin();
        let recorded = Recorded::of(&s);
        let mut flown = Emulator::with_trajectory(&s, &g, Box::new(recorded.replay()));
        let mut alone = Emulator::with_trajectory(&fault_free, &g, Box::new(recorded.replay()));
        let mut both = Emulator::with_twin(&s, &g, Box::new(recorded.replay()));
        let mut differ = [0; icd::ACCELS];
        while let Some((f, twin)) = both.step_with_twin() {
            let twin = twin.expect("an emulator with a twin gives its twin's every sample");
            assert_eq!(Some(f), flown.step(), "the flight, sample {}", f.0.seq);
            assert_eq!(Some(twin), alone.step(), "the twin, sample {}", f.0.seq);
            for i in 0..icd::ACCELS {
                differ[i] += (f.0.accel_mps2[i] != twin.0.accel_mps2[i]) as u32;
            }
        }
        assert_eq!(alone.step(), None);
        // Every faulty sensor's output and none other differs: the faults were flown.
        assert_eq!(differ[0], 0);
        assert!(differ[1..].iter().all(|&n| n > 0), "{differ:?}");
        assert!(Emulator::new(&s, &g).step_with_twin().is_some_and(|(_, twin)| twin.is_none()));
    }

    #[test]
    fn same_seed_same_flight() {
        let (s, _) = Scenario::load("gto-bias-10mg").unwrap();
        let g = GroundCalibration::builtin();
        let mut a = Emulator::new(&s, &g);
        let mut b = Emulator::new(&s, &g);
        for _ in 0..1000 {
            assert_eq!(a.step(), b.step());
        }
    }
    fn log_of(seqs: &[u64]) -> std::sync::Arc<source::LogSamples> {
        let raw =
            |seq: u64| RawFrame { seq, t_ns: (seq + 1) * 2_500_000, dt_ns: 2_500_000, accel_mps2: [seq as f64; 6], ..RawFrame::default() };
        let rows = seqs.iter().map(|&k| (format!("row {k}"), raw(k))).collect();
        std::sync::Arc::new(source::LogSamples::from_rows("x.csv", rows, Vec::new()).unwrap())
    }

    /// A log's samples in its order, one frame_gap event at the first held sample of each
    /// gap (value = samples missing, value2 = 1), no truth handed out, the flight's count.
    #[test]
    fn a_log_hands_out_its_samples_and_one_gap_event_per_gap() {
        let (mut s, _) = Scenario::load("gto-nominal").unwrap();
        s.duration_s = Some(6.0 * 0.0025);
        let mut e = Emulator::from_log(&s, log_of(&[0, 1, 4, 5, 6, 7]), false);
        assert!(!e.has_truth() && e.injection_s().is_none());
        let mut got = Vec::new();
        let mut events = Vec::new();
        while let Some((raw, truth)) = e.step() {
            assert_eq!((truth.seq, truth.t_ns, truth.r_eci_m), (raw.seq, raw.t_ns, [0.0; 3]));
            events.extend(e.gap_event(raw.seq));
            got.push(raw.accel_mps2[0]);
        }
        assert_eq!(got, [0.0, 1.0, 1.0, 1.0, 4.0, 5.0]);
        assert_eq!(events.len(), 1);
        assert_eq!((events[0].kind, events[0].seq, events[0].value, events[0].value2), (EventKind::FrameGap as u32, 2, 2.0, 1.0));
        assert_eq!(events[0].t_ns, 3 * 2_500_000, "the end of the first held sample's interval");
        // The pad alignment of the profile unless the scenario gives one: on the ground at
        // the launch site, turning with the Earth, a unit attitude.
        let pad = Emulator::new(&s, &GroundCalibration::builtin()).alignment();
        assert_eq!(e.alignment(), pad);
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm(&pad.r_eci_m) - icd::earth::RE_M).abs() < 25e3, "{:?}", pad.r_eci_m);
        assert!(norm(&pad.v_eci_mps) > 100.0 && norm(&pad.v_eci_mps) < 470.0, "{:?}", pad.v_eci_mps);
        assert!((norm(&pad.q_body_to_eci) - 1.0).abs() < 1e-12);
        let given = Alignment { r_eci_m: [7e6, 0.0, 0.0], v_eci_mps: [0.0, 7.5e3, 0.0], q_body_to_eci: [1.0, 0.0, 0.0, 0.0] };
        s.source.alignment = Some(given);
        assert_eq!(Emulator::from_log(&s, log_of(&[0]), false).alignment(), given);
    }

    /// The stage's own reading of a run: the emulator when the plan found no source, else
    /// the log again (from the path the plan made absolute), with its truth when covered.
    #[test]
    fn a_run_gives_the_emulator_or_its_log_read_again() {
        let (mut s, _) = Scenario::load("gto-nominal").unwrap();
        s.duration_s = Some(2.0 * 0.0025);
        let mut run = icd::run::RunConfig {
            run_id: "t".into(),
            run_dir: "/tmp/t".into(),
            pace: icd::run::Pace::Fast,
            batch_frames: 1,
            scenario: s.clone(),
            ground: GroundCalibration::builtin(),
            alignment: Emulator::new(&s, &GroundCalibration::builtin()).alignment(),
            rt: Default::default(),
            cores: Vec::new(),
            supervisor_grace_s: None,
            source: None,
        };
        let mut emu = Emulator::for_run(&run).unwrap();
        assert!(emu.has_truth() && emu.gap_at(0).is_none() && emu.gap_event(0).is_none());
        assert_eq!(emu.injection_s(), Some(1200.0));
        assert_eq!(emu.step(), Emulator::new(&s, &GroundCalibration::builtin()).step());
        let scratch = crate::source::tests::Scratch::new("run");
        let csv = scratch.0.join("raw.csv");
        std::fs::write(
            &csv,
            format!("{}\n0,2500000,2500000,1,2,3,4,5,6,0,0,0\n1,5000000,2500000,1,2,3,4,5,7,0,0,0\n", icd::source::CSV_HEADER),
        )
        .unwrap();
        run.source = Some(icd::source::SourceSummary {
            kind: icd::source::SourceKind::Log,
            path: csv.display().to_string(),
            samples: 2,
            ..Default::default()
        });
        let mut emu = Emulator::for_run(&run).unwrap();
        assert!(!emu.has_truth() && emu.injection_s().is_none());
        assert_eq!(emu.step().unwrap().0.accel_mps2, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(emu.step().unwrap().0.accel_mps2[5], 7.0);
        assert_eq!(emu.step(), None);
        // With truth asked for and covered, the pad's injection time stays.
        let log = log_of(&[0, 1]);
        assert_eq!(Emulator::from_log(&s, log, true).injection_s(), Some(1200.0));
    }

    #[test]
    fn a_log_of_another_rate_or_too_few_samples_is_refused_naming_the_log() {
        let (mut s, _) = Scenario::load("gto-nominal").unwrap();
        s.duration_s = Some(3.0 * 0.0025);
        let log = log_of(&[0, 1, 2]);
        assert!(check_log(&s, &log, "x.csv").is_ok());
        s.duration_s = Some(4.0 * 0.0025);
        let e = check_log(&s, &log, "x.csv").unwrap_err();
        assert_eq!((e.file.as_str(), e.field.as_str()), ("x.csv", "/hexad/raw"));
        s.duration_s = Some(3.0 * 0.001);
        s.rate_hz = 1000;
        assert_eq!(check_log(&s, &log, "x.csv").unwrap_err().field, "/hexad/raw.dt_ns");
    }
}
