//! Test-stand profiles (sine, static): the IMU sits on a stand fixed to the rotating Earth
//! at the launch site, body x up, y east, z north. The `sine` stand shakes it at 3 Hz along
//! a body direction that every accelerometer sees differently (the paper's figure 4 input).
//!
//! Truth is closed-form: x(t) = x₀ + d·A·sin(Ωt) in Earth-fixed axes, r = R_z(ω_E t)·x, so
//! r̈ = R(ẍ + 2ω×ẋ + ω×(ω×x)) and the specific force is r̈ − g(r). Its mean over a sample
//! interval is taken by 3-point Gauss–Legendre quadrature (exact to degree 5).

use crate::ascent::LAUNCH_SITE_DEG;
use crate::motion::{Motion, Trajectory};
use icd::earth::{OMEGA_E_RADPS, RE_M, gravity_j2};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};

/// Shaker frequency of the sine profile.
pub const SINE_HZ: f64 = 3.0;
/// Acceleration amplitude of the shaker (m/s²), half a g.
pub const SINE_AMPLITUDE_MPS2: f64 = 0.5 * icd::G0_MPS2;

#[derive(Debug, Clone)]
pub struct Stand {
    x0: Vector3<f64>,
    /// Shake direction in Earth-fixed axes, times the displacement amplitude.
    shake_m: Vector3<f64>,
    omega_shake: f64,
    body_to_earth: Rotation3<f64>,
}

impl Stand {
    pub fn new(shake_amplitude_mps2: f64, shake_hz: f64) -> Stand {
        let (lat, lon) = (LAUNCH_SITE_DEG.0.to_radians(), LAUNCH_SITE_DEG.1.to_radians());
        let up = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
        let east = Vector3::z().cross(&up).normalize();
        let north = up.cross(&east);
        let body_to_earth = Rotation3::from_basis_unchecked(&[up, east, north]);
        let omega_shake = 2.0 * std::f64::consts::PI * shake_hz;
        let dir_body = Vector3::new(0.6, 0.48, 0.64).normalize();
        let shake_m = body_to_earth * dir_body * (shake_amplitude_mps2 / (omega_shake * omega_shake));
        Stand { x0: up * RE_M, shake_m, omega_shake, body_to_earth }
    }

    pub fn sine() -> Stand {
        Stand::new(SINE_AMPLITUDE_MPS2, SINE_HZ)
    }

    pub fn at_rest() -> Stand {
        Stand::new(0.0, SINE_HZ)
    }

    fn earth_rotation(t: f64) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), OMEGA_E_RADPS * t)
    }

    /// Earth-fixed position, velocity and acceleration of the stand at t.
    fn local(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (s, c) = (self.omega_shake * t).sin_cos();
        let w = self.omega_shake;
        (self.x0 + self.shake_m * s, self.shake_m * (w * c), self.shake_m * (-w * w * s))
    }

    fn state(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (x, xd, xdd) = self.local(t);
        let w = Vector3::new(0.0, 0.0, OMEGA_E_RADPS);
        let rot = Stand::earth_rotation(t);
        let r = rot * x;
        let v = rot * (xd + w.cross(&x));
        let a = rot * (xdd + w.cross(&xd) * 2.0 + w.cross(&w.cross(&x)));
        (r, v, a)
    }

    fn body_to_eci(&self, t: f64) -> Rotation3<f64> {
        Stand::earth_rotation(t) * self.body_to_earth
    }

    fn specific_force_body(&self, t: f64) -> Vector3<f64> {
        let (r, _, a) = self.state(t);
        self.body_to_eci(t).inverse() * (a - gravity_j2(&r))
    }
}

impl Trajectory for Stand {
    fn initial(&self) -> (Vector3<f64>, Vector3<f64>, UnitQuaternion<f64>) {
        let (r, v, _) = self.state(0.0);
        (r, v, UnitQuaternion::from_rotation_matrix(&self.body_to_eci(0.0)))
    }

    fn advance(&mut self, t0: f64, t1: f64) -> Motion {
        let (mid, half) = (0.5 * (t0 + t1), 0.5 * (t1 - t0));
        let node = (0.6f64).sqrt() * half;
        let f_mean =
            (self.specific_force_body(mid - node) * 5.0 + self.specific_force_body(mid) * 8.0 + self.specific_force_body(mid + node) * 5.0)
                / 18.0;
        let (r, v, _) = self.state(t1);
        let earth_rate_body = self.body_to_earth.inverse() * Vector3::new(0.0, 0.0, OMEGA_E_RADPS);
        Motion {
            r_eci_m: r,
            v_eci_mps: v,
            q_body_to_eci: UnitQuaternion::from_rotation_matrix(&self.body_to_eci(t1)),
            f_body_mean_mps2: f_mean,
            dtheta_body_rad: earth_rate_body * (t1 - t0),
            mass_kg: 0.0,
            powered: false,
        }
    }

    fn injection_s(&self) -> Option<f64> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mean specific force of a step is the mean over the step (three-point
    /// Gauss–Legendre, exact to degree 5): against a 20 000-point midpoint mean of the shaking
    /// stand's specific force (its error f''·h²/24, ~1e-15 m/s² here) within 1e-9 m/s², where
    /// a node off its place errs by ~1e-3 m/s² on the 3-Hz, half-g shake.
    #[test]
    fn the_mean_specific_force_of_a_step_is_its_mean_over_the_step() {
        let mut s = Stand::sine();
        let (t0, t1) = (0.4, 0.4 + 1.0 / 400.0);
        let n = 20_000;
        let h = (t1 - t0) / n as f64;
        let mean = (0..n).map(|k| s.specific_force_body(t0 + (k as f64 + 0.5) * h)).sum::<Vector3<f64>>() / n as f64;
        let m = s.advance(t0, t1);
        assert!((m.f_body_mean_mps2 - mean).norm() < 1e-9, "{} against {mean}", m.f_body_mean_mps2);
    }

    /// The shaker swings the specific force along its direction by half a g either way:
    /// over one period sampled 1000 times, (max − min)/2 is 0.5·g0 within 1e-4 (the
    /// sampling misses the peak by ~5e-6, the Coriolis term of the 0.26-m/s shake is 8e-6).
    #[test]
    fn the_shaker_swings_half_a_g() {
        let s = Stand::sine();
        let dir = Vector3::new(0.6, 0.48, 0.64).normalize();
        let along: Vec<f64> = (0..1000).map(|k| s.specific_force_body(k as f64 / 1000.0 / SINE_HZ).dot(&dir)).collect();
        let (lo, hi) = along.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &f| (lo.min(f), hi.max(f)));
        assert!(((hi - lo) / 2.0 / (0.5 * icd::G0_MPS2) - 1.0).abs() < 1e-4, "swing {} m/s²", (hi - lo) / 2.0);
    }

    /// The stand turns with the Earth: an hour later its position has turned ω_E·3600 s about
    /// the pole, at the same latitude and radius.
    #[test]
    fn the_stand_turns_with_the_earth() {
        let s = Stand::at_rest();
        let ((r0, _, _), (r1, _, _)) = (s.state(0.0), s.state(3600.0));
        let turned = r1.y.atan2(r1.x) - r0.y.atan2(r0.x);
        assert!((turned - OMEGA_E_RADPS * 3600.0).abs() < 1e-12, "{turned} rad");
        assert!((r1.z - r0.z).abs() < 1e-6 && (r1.norm() - r0.norm()).abs() < 1e-6);
    }

    /// The shaking stand's inertial acceleration is the derivative of its inertial velocity
    /// (Coriolis' 2ω×v and the shake's own sign included): against a central difference with
    /// h = 0.1 ms, whose error (the acceleration's second derivative times h²/6, ≈ 3e-6 m/s²)
    /// is a sixth of what halving the Coriolis term would change.
    #[test]
    fn the_acceleration_is_the_derivative_of_the_velocity() {
        let s = Stand::sine();
        let h = 1e-4;
        for t in [0.01, 0.1, 0.27] {
            let ((_, v_lo, _), (_, _, a), (_, v_hi, _)) = (s.state(t - h), s.state(t), s.state(t + h));
            let dv = (v_hi - v_lo) / (2.0 * h);
            assert!((a - dv).norm() < 1e-5, "t {t}: {a} against {dv}");
        }
    }

    /// What the gyros sense on a stand is the Earth's rotation: a sample's angle increment
    /// is ω_E·Δt about the pole, and it carries the attitude from the sample's start to its
    /// end (q(t1) = q(t0)·exp(Δθ), to 1e-15 rad: the navigation integrates exactly this).
    /// A stand reaches no orbit: no injection.
    #[test]
    fn the_stand_s_gyros_turn_it_with_the_earth() {
        for mut s in [Stand::at_rest(), Stand::sine()] {
            let (t0, t1) = (0.1, 0.1025);
            let m = s.advance(t0, t1);
            let dtheta = m.dtheta_body_rad;
            assert!((dtheta.norm() - OMEGA_E_RADPS * (t1 - t0)).abs() < 1e-18, "{dtheta}");
            let axis_eci = s.body_to_eci(t0) * dtheta.normalize();
            assert!((axis_eci - Vector3::z()).norm() < 1e-9, "{axis_eci}");
            let q0 = UnitQuaternion::from_rotation_matrix(&s.body_to_eci(t0));
            let turned = (q0.inverse() * m.q_body_to_eci).scaled_axis();
            assert!((turned - dtheta).norm() < 1e-15, "{turned} against {dtheta}");
            assert_eq!(s.injection_s(), None);
        }
    }

    #[test]
    fn a_stand_at_rest_feels_one_g_up() {
        let mut s = Stand::at_rest();
        let m = s.advance(0.0, 0.0025);
        // Gravity minus the centripetal acceleration of Earth's rotation, along body x (up).
        assert!((m.f_body_mean_mps2.x - 9.78).abs() < 0.03, "{m:?}");
        assert!(m.f_body_mean_mps2.yz().norm() < 0.02, "{m:?}");
    }

    #[test]
    fn the_sine_stand_shakes_at_half_a_g() {
        let mut s = Stand::sine();
        let mut rest = Stand::at_rest();
        let mut peak: f64 = 0.0;
        let dt = 1.0 / 4000.0;
        for k in 0..4000 {
            let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
            let d = s.advance(t0, t1).f_body_mean_mps2 - rest.advance(t0, t1).f_body_mean_mps2;
            peak = peak.max(d.norm());
        }
        assert!((peak - SINE_AMPLITUDE_MPS2).abs() < 0.01, "peak {peak}");
    }
}
