//! The sensor-emulator stage: the flight profile and its truth, the IMU error model and the
//! sensor fault schedule. [`Emulator::step`] produces one sample (a raw frame for the graph,
//! a truth frame for the report); the binary around it only moves frames.
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

pub mod ascent;
pub mod imu;
pub mod motion;
pub mod pace;
pub mod stand;
pub mod vehicle;

use icd::calibration::GroundCalibration;
use icd::frames::{RawFrame, TruthFrame};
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
    truth: Box<dyn Trajectory>,
    imu: Imu,
    seq: u64,
    frames: u64,
    dt_ns: u64,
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
        Emulator { truth, imu: Imu::new(scenario, ground), seq: 0, frames: scenario.frame_count(), dt_ns: scenario.dt_ns() }
    }

    /// The pre-launch alignment handed to the navigator: the exact initial truth.
    pub fn alignment(&self) -> Alignment {
        let (r, v, q) = self.truth.initial();
        Alignment { r_eci_m: r.into(), v_eci_mps: v.into(), q_body_to_eci: [q.w, q.i, q.j, q.k] }
    }

    /// End of powered flight (ascents), where the injection orbit is judged.
    pub fn injection_s(&self) -> Option<f64> {
        self.truth.injection_s()
    }

    pub fn frames_total(&self) -> u64 {
        self.frames
    }

    /// The next sample, or `None` once the flight is over. `t_emit_ns` is left 0: the
    /// binary stamps it when it really emits.
    pub fn step(&mut self) -> Option<(RawFrame, TruthFrame)> {
        if self.seq >= self.frames {
            return None;
        }
        let seq = self.seq;
        let t_ns = (seq + 1) * self.dt_ns;
        let (t0, t1) = interval_s(seq, self.dt_ns);
        let m = self.truth.advance(t0, t1);
        let s = self.imu.measure(t1, t1 - t0, &m.f_body_mean_mps2, &m.dtheta_body_rad);
        self.seq += 1;
        let raw = RawFrame { seq, t_ns, t_emit_ns: 0, dt_ns: self.dt_ns, accel_mps2: s.accel_mps2, gyro_rad: s.gyro_rad };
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
        Some((raw, truth))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
