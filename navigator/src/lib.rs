//! The navigator stage: strapdown inertial navigation in the Earth-centred inertial frame.
//!
//! Per frame, with the gyro angle increment α (body axes, Gᵀ times the gyro outputs) and
//! the velocity increment Δv = f̂·dt of the fdi-weigher's specific force:
//! * velocity: ΔV = C(q_k)·(Δv + ½ α×Δv) — the rotation correction removes the first-order
//!   error of resolving Δv with the attitude at the start of the interval;
//! * gravity (J2) by the trapezoid rule: r_{k+1} = r_k + (v_k + ½ΔV + ½g_k dt)·dt,
//!   v_{k+1} = v_k + ΔV + ½(g_k + g_{k+1})·dt;
//! * attitude: q_{k+1} = q_k ⊗ exp(α).
//!
//! Without a specific-force solution (fewer than three sensors) the navigator coasts on
//! gravity alone and flags it. Its whole state is in the nav frame it publishes, so a
//! restarted navigator resumes from its last frame bit for bit.
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

use icd::earth::{OrbitElements, gravity_j2, orbit_elements};
use icd::frames::{EstFrame, EventFrame, FdiMode, NavFrame};
use icd::geometry::gyro_triad;
use icd::guard::{BadFrameCause, FrameGuard, plausible_accel_mps2};
use icd::run::Alignment;
use icd::stage::Stage;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

#[derive(Clone)]
pub struct Navigator {
    r: Vector3<f64>,
    v: Vector3<f64>,
    q: UnitQuaternion<f64>,
    g: Vector3<f64>,
    gyro_to_body: Matrix3<f64>,
    guard: FrameGuard,
    /// The last frame's specific force was refused (one event per episode).
    force_bad: bool,
}

fn quat(q: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3]))
}

impl Navigator {
    pub fn new(a: &Alignment) -> Navigator {
        Navigator::at(Vector3::from(a.r_eci_m), Vector3::from(a.v_eci_mps), quat(&a.q_body_to_eci), FrameGuard::default())
    }

    /// Resumes from the last nav frame published (after a restart). The attitude is taken
    /// as it was published, not normalized again: renormalizing moves its last bits, and
    /// the restarted navigator would no longer fly bit-identically.
    pub fn restore(last: &NavFrame) -> Navigator {
        let q = &last.q_body_to_eci;
        Navigator::at(
            Vector3::from(last.r_eci_m),
            Vector3::from(last.v_eci_mps),
            UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3])),
            FrameGuard::starting_at(last.seq + 1),
        )
    }

    fn at(r: Vector3<f64>, v: Vector3<f64>, q: UnitQuaternion<f64>, guard: FrameGuard) -> Navigator {
        Navigator { r, v, q, g: gravity_j2(&r), gyro_to_body: gyro_triad().transpose(), guard, force_bad: false }
    }

    pub fn position(&self) -> Vector3<f64> {
        self.r
    }

    pub fn velocity(&self) -> Vector3<f64> {
        self.v
    }

    pub fn elements(&self) -> OrbitElements {
        orbit_elements(&self.r, &self.v)
    }

    /// One frame; `None` for a frame not to be used (a repeat, a seq outside any flight).
    /// A bad interval or bad gyros are replaced (see [`FrameGuard`]); a specific force that
    /// is not finite or past any accelerometer's range is not integrated: the navigator
    /// coasts on gravity for that frame and says so (`coasting`, a `bad_frame` event).
    pub fn step(&mut self, e: &EstFrame, events: &mut Vec<EventFrame>) -> Option<NavFrame> {
        let admitted = self.guard.admit(e.seq, e.t_ns, e.dt_ns, &e.gyro_rad, Stage::Navigator, events)?;
        let dt = admitted.dt_ns as f64 * 1e-9;
        let alpha = self.gyro_to_body * Vector3::from(admitted.gyro_rad);
        let solved = FdiMode::from_code(e.mode) != FdiMode::NoSolution;
        let bad_force = e.f_body_mps2.iter().find(|f| !plausible_accel_mps2(**f)).filter(|_| solved);
        match bad_force {
            Some(f) if !std::mem::replace(&mut self.force_bad, true) => {
                events.push(BadFrameCause::SpecificForce.event(Stage::Navigator, e.seq, e.t_ns, *f));
            }
            Some(_) => {}
            None => self.force_bad = false,
        }
        let bad_weight = e.weights.iter().find(|w| !(0.0..=1.0).contains(*w));
        if let Some(w) = bad_weight {
            events.push(BadFrameCause::Weights.event(Stage::Navigator, e.seq, e.t_ns, *w));
        }
        let coasting = !solved || bad_force.is_some();
        let dv_body = if coasting { Vector3::zeros() } else { Vector3::from(e.f_body_mps2) * dt };
        let dv_eci = self.q * (dv_body + alpha.cross(&dv_body) * 0.5);
        let r_next = self.r + (self.v + dv_eci * 0.5 + self.g * (0.5 * dt)) * dt;
        let g_next = gravity_j2(&r_next);
        self.v += dv_eci + (self.g + g_next) * (0.5 * dt);
        self.r = r_next;
        self.g = g_next;
        self.q = UnitQuaternion::new_normalize(self.q.into_inner() * UnitQuaternion::from_scaled_axis(alpha).into_inner());
        let q = self.q;
        Some(NavFrame {
            seq: e.seq,
            t_ns: e.t_ns,
            t_emit_ns: e.t_emit_ns,
            dt_ns: admitted.dt_ns,
            r_eci_m: self.r.into(),
            v_eci_mps: self.v.into(),
            q_body_to_eci: [q.w, q.i, q.j, q.k],
            weights: if bad_weight.is_some() { e.weights.map(|w| if (0.0..=1.0).contains(&w) { w } else { 0.0 }) } else { e.weights },
            isolated: e.isolated,
            fdi_mode: e.mode,
            coasting: coasting as u8,
            _pad: [0; 5],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use icd::earth::{MU_M3PS2, RE_M};

    fn circular(alt_m: f64) -> Alignment {
        let r = RE_M + alt_m;
        let v = (MU_M3PS2 / r).sqrt();
        Alignment { r_eci_m: [r, 0.0, 0.0], v_eci_mps: [0.0, v, 0.0], q_body_to_eci: [1.0, 0.0, 0.0, 0.0] }
    }

    fn est(seq: u64, f: [f64; 3], gyro: [f64; 3]) -> EstFrame {
        EstFrame { seq, t_ns: (seq + 1) * 2_500_000, dt_ns: 2_500_000, f_body_mps2: f, gyro_rad: gyro, ..Default::default() }
    }

    /// NA-2 against an independent integration: 600 s of free fall on an inclined (51.6°)
    /// orbit at 400 Hz, against `icd::earth::coast_rk4` at a tenth of the step. The
    /// navigator's trapezoid rule is velocity Verlet, whose global position error over t
    /// is about r·(nΔt)²·n·t/12 ≈ 3e-6 m here (n = 1.1e-3 rad/s, Δt = 2.5 ms), and the f64
    /// rounding of 240 000 additions to r ≈ 7e6 m is at most 2e-4 m: 1 cm holds both with
    /// margin. Without J2 the navigator lands ~2 km off (½·1e-2 m/s²·600²); a first-order
    /// (Euler) step, ~r·(nΔt)·n·t ≈ 10 m off.
    #[test]
    fn free_fall_follows_an_independent_fine_step_integration() {
        let (a, inc) = (RE_M + 500e3, 51.6f64.to_radians());
        let v0 = (MU_M3PS2 / a).sqrt();
        let start =
            Alignment { r_eci_m: [a, 0.0, 0.0], v_eci_mps: [0.0, v0 * inc.cos(), v0 * inc.sin()], q_body_to_eci: [1.0, 0.0, 0.0, 0.0] };
        let mut nav = Navigator::new(&start);
        let mut ev = Vec::new();
        for k in 0..400 * 600 {
            nav.step(&est(k, [0.0; 3], [0.0; 3]), &mut ev).unwrap();
        }
        let (r, v) = icd::earth::coast_rk4(Vector3::from(start.r_eci_m), Vector3::from(start.v_eci_mps), 0.00025, 4000 * 600);
        assert!((nav.position() - r).norm() < 0.01, "position {} m off the reference", (nav.position() - r).norm());
        assert!((nav.velocity() - v).norm() < 1e-5, "velocity {} m/s off the reference", (nav.velocity() - v).norm());
        assert!(ev.is_empty());
    }

    #[test]
    fn constant_thrust_along_a_rotating_body_axis() {
        // Body turning at a constant rate about z while thrusting along body x: the
        // rotation correction keeps the velocity error second order in the step.
        let mut nav = Navigator::new(&circular(200e3));
        let (w, f, dt) = (0.01, 20.0, 0.0025);
        let mut ev = Vec::new();
        let g_triad = gyro_triad();
        let gyro: [f64; 3] = (g_triad * Vector3::new(0.0, 0.0, w * dt)).into();
        let n = 4000;
        let v0 = nav.velocity();
        let mut gravity_dv = Vector3::zeros();
        for k in 0..n {
            let g = gravity_j2(&nav.position());
            nav.step(&est(k, [f, 0.0, 0.0], gyro), &mut ev).unwrap();
            gravity_dv += (g + gravity_j2(&nav.position())) * (0.5 * dt);
        }
        let t = n as f64 * dt;
        // Exact thrust Δv: ∫ f·[cos ωt, sin ωt, 0] dt.
        let exact = Vector3::new((w * t).sin(), 1.0 - (w * t).cos(), 0.0) * (f / w);
        let got = nav.velocity() - v0 - gravity_dv;
        assert!((got - exact).norm() < 1e-7, "error {}", (got - exact).norm());
    }

    #[test]
    fn restore_resumes_bit_for_bit() {
        let mut a = Navigator::new(&circular(300e3));
        let mut ev = Vec::new();
        let frames: Vec<_> = (0..100).map(|k| est(k, [1.0, 0.2, -0.1], [1e-5, 2e-5, -1e-5])).collect();
        let mut last = None;
        for f in &frames[..50] {
            last = a.step(f, &mut ev);
        }
        let mut b = Navigator::restore(&last.unwrap());
        // The frame it last published is one it has done: offered again (a replay after a
        // restart starts at the first frame not finished, but may overlap), it is refused.
        assert_eq!(b.step(&frames[49], &mut ev), None, "a restored navigator repeats its last frame");
        for f in &frames[50..] {
            assert_eq!(a.step(f, &mut ev), b.step(f, &mut ev));
        }
    }

    /// Under thrust the position takes half of the frame's velocity increment over the
    /// frame (a constant force moves it by ½·f·dt²): 10 s of 20 m/s² along a fixed inertial
    /// direction against RK4 with the same force at a tenth of the step. The trapezoid rule
    /// is exact for the constant part and second order in the gravity: ~1e-6 m here; 1 mm
    /// is allowed. Taking the whole increment, or none, is off by ½·f·dt·t ≈ 0.25 m.
    #[test]
    fn thrust_moves_the_position_by_half_its_velocity_increment() {
        let start = circular(300e3);
        let mut nav = Navigator::new(&start);
        let mut ev = Vec::new();
        let f = Vector3::new(20.0, 0.0, 0.0);
        for k in 0..4000 {
            nav.step(&est(k, f.into(), [0.0; 3]), &mut ev).unwrap();
        }
        let (r, v) = icd::earth::thrust_rk4(Vector3::from(start.r_eci_m), Vector3::from(start.v_eci_mps), f, 0.00025, 40_000);
        assert!((nav.position() - r).norm() < 1e-3, "{} m", (nav.position() - r).norm());
        assert!((nav.velocity() - v).norm() < 1e-6, "{} m/s", (nav.velocity() - v).norm());
    }

    /// A specific force that cannot be (NaN, past the range) is said once per episode: two
    /// bad frames in a row are one `bad_frame` event, a good one ends the episode, the
    /// next bad one is a new event.
    #[test]
    fn an_unusable_force_is_said_once_per_episode() {
        let mut nav = Navigator::new(&circular(300e3));
        let mut ev = Vec::new();
        let bad = [f64::NAN, 0.0, 0.0];
        for (k, force) in [bad, bad, [1.0, 0.0, 0.0], bad].into_iter().enumerate() {
            let out = nav.step(&est(k as u64, force, [0.0; 3]), &mut ev).unwrap();
            assert_eq!(out.coasting, u8::from(force[0].is_nan()), "frame {k}");
        }
        assert_eq!(ev.iter().map(|e| e.seq).collect::<Vec<_>>(), [0, 3], "{ev:?}");
    }

    #[test]
    fn no_solution_means_coasting() {
        let mut nav = Navigator::new(&circular(300e3));
        let mut ev = Vec::new();
        let mut e = est(0, [50.0, 0.0, 0.0], [0.0; 3]);
        e.mode = FdiMode::NoSolution as u8;
        let out = nav.step(&e, &mut ev).unwrap();
        assert_eq!(out.coasting, 1);
        let mut free = Navigator::new(&circular(300e3));
        let free_out = free.step(&est(0, [0.0; 3], [0.0; 3]), &mut ev).unwrap();
        assert_eq!(out.v_eci_mps, free_out.v_eci_mps);
    }
}
