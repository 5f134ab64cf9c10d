//! The sensor-emulator stage: the flight profile and its truth, the IMU error model and the
//! sensor fault schedule. [`Emulator::step`] produces one sample (a raw frame for the graph,
//! a truth frame for the report); the binary around it only moves frames.
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

pub mod ascent;
pub mod imu;
pub mod motion;
pub mod stand;
pub mod vehicle;

use icd::calibration::GroundCalibration;
use icd::frames::{RawFrame, TruthFrame};
use icd::run::Alignment;
use icd::scenario::{Profile, Scenario};
use imu::Imu;
use motion::Trajectory;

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

impl Emulator {
    pub fn new(scenario: &Scenario, ground: &GroundCalibration) -> Emulator {
        Emulator {
            truth: trajectory(scenario.profile, scenario.rate_hz),
            imu: Imu::new(scenario, ground),
            seq: 0,
            frames: scenario.frame_count(),
            dt_ns: scenario.dt_ns(),
        }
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
        let (t0, t1) = ((seq * self.dt_ns) as f64 * 1e-9, t_ns as f64 * 1e-9);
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
