//! Ascent profiles (gto, polar): a staged point-mass vehicle under thrust and J2 gravity,
//! integrated with RK4 in ECI, steps split exactly at every staging event.
//!
//! Steering: the thrust turns in a plane fixed in inertial space (spanned by the pad's
//! vertical and the launch azimuth), by the pitch-over angle θ(t) from the vertical:
//! vertical rise, then θ(t) = θ_A(1 − e^{−(t−t_v)/τ}) + θ_B (t − t_v)/(T − t_v). The body
//! x axis follows the thrust and the body rotates about the plane's normal (body z), so
//! the specific force is [T/m, 0, 0] in body axes and the attitude is known in closed form.
//!
//! The steering is *solved*: θ_A, θ_B, the upper-stage throttle and the azimuth are found by
//! a damped Newton shooting method on a coarse-step copy of the same dynamics, so that the
//! vehicle arrives at burn-out at the target altitude, speed, zero flight-path angle
//! (injection at perigee) and inclination.

use crate::motion::{Motion, Trajectory};
use crate::vehicle::{Vehicle, gto_vehicle, polar_vehicle};
use icd::earth::{MU_M3PS2, OMEGA_E_RADPS, RE_M, gravity_j2, orbit_elements};
use nalgebra::{Matrix4, UnitQuaternion, Vector3, Vector4};

/// Sriharikota (geocentric latitude and longitude, degrees): a low-latitude site.
pub const LAUNCH_SITE_DEG: (f64, f64) = (13.72, 80.23);
const VERTICAL_RISE_S: f64 = 12.0;
const PITCH_TAU_S: f64 = 100.0;

/// The orbit an ascent is steered to, at burn-out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InjectionTarget {
    pub altitude_m: f64,
    pub speed_mps: f64,
    pub flight_path_deg: f64,
    pub inclination_deg: f64,
}

impl InjectionTarget {
    /// Injection at perigee of an orbit with the given apogee and perigee altitudes.
    pub fn at_perigee(perigee_km: f64, apogee_km: f64, inclination_deg: f64) -> Self {
        let rp = RE_M + perigee_km * 1e3;
        let ra = RE_M + apogee_km * 1e3;
        let a = 0.5 * (rp + ra);
        InjectionTarget {
            altitude_m: perigee_km * 1e3,
            speed_mps: (MU_M3PS2 * (2.0 / rp - 1.0 / a)).sqrt(),
            flight_path_deg: 0.0,
            inclination_deg,
        }
    }

    /// The gto profile's: 180 × 36 000 km at 19.4°.
    pub fn gto() -> Self {
        InjectionTarget::at_perigee(180.0, 36_000.0, 19.4)
    }

    /// The polar profile's: 820 km circular at 98.7°.
    pub fn polar() -> Self {
        InjectionTarget::at_perigee(820.0, 820.0, 98.7)
    }
}

/// Solved steering parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steering {
    pub theta_a_rad: f64,
    pub theta_b_rad: f64,
    pub end_s: f64,
}

impl Steering {
    /// Pitch-over angle from the pad vertical, in the steering plane.
    pub fn pitch_rad(&self, t: f64) -> f64 {
        if t <= VERTICAL_RISE_S {
            return 0.0;
        }
        let s = t - VERTICAL_RISE_S;
        self.theta_a_rad * (1.0 - (-s / PITCH_TAU_S).exp()) + self.theta_b_rad * s / (self.end_s - VERTICAL_RISE_S)
    }
}

/// The pad and the steering plane.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Plane {
    r0: Vector3<f64>,
    v0: Vector3<f64>,
    up: Vector3<f64>,
    downrange: Vector3<f64>,
    q0: UnitQuaternion<f64>,
}

impl Plane {
    fn new(azimuth_rad: f64) -> Plane {
        let (lat, lon) = (LAUNCH_SITE_DEG.0.to_radians(), LAUNCH_SITE_DEG.1.to_radians());
        let up = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin());
        let east = Vector3::z().cross(&up).normalize();
        let north = up.cross(&east);
        let downrange = north * azimuth_rad.cos() + east * azimuth_rad.sin();
        let normal = up.cross(&downrange);
        let r0 = up * RE_M;
        let v0 = Vector3::new(0.0, 0.0, OMEGA_E_RADPS).cross(&r0);
        // Body axes at θ = 0: x up (along the thrust), y downrange, z the plane normal.
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[up, downrange, normal]);
        Plane { r0, v0, up, downrange, q0: UnitQuaternion::from_rotation_matrix(&rot) }
    }

    fn thrust_dir(&self, theta: f64) -> Vector3<f64> {
        self.up * theta.cos() + self.downrange * theta.sin()
    }

    fn attitude(&self, theta: f64) -> UnitQuaternion<f64> {
        self.q0 * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
    }
}

/// An ascent's truth state and the integrator around it.
#[derive(Debug, Clone)]
pub struct Ascent {
    vehicle: Vehicle,
    steering: Steering,
    plane: Plane,
    events: Vec<f64>,
    max_step_s: f64,
    r: Vector3<f64>,
    v: Vector3<f64>,
}

impl Ascent {
    fn build(vehicle: Vehicle, steering: Steering, azimuth_rad: f64, max_step_s: f64) -> Ascent {
        let plane = Plane::new(azimuth_rad);
        let mut events = vehicle.events_s();
        events.push(VERTICAL_RISE_S);
        events.sort_by(f64::total_cmp);
        Ascent { vehicle, steering, plane, events, max_step_s, r: plane.r0, v: plane.v0 }
    }

    /// The gto profile: ~180 × ~36 000 km at ~19.4°, steering solved.
    pub fn gto(max_step_s: f64) -> Ascent {
        Ascent::solved(gto_vehicle(), InjectionTarget::gto(), max_step_s)
    }

    /// The polar profile: ~820 km circular at ~98.7°, steering solved.
    pub fn polar(max_step_s: f64) -> Ascent {
        Ascent::solved(polar_vehicle(), InjectionTarget::polar(), max_step_s)
    }

    pub fn steering(&self) -> Steering {
        self.steering
    }

    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    fn thrust_accel(&self, t: f64, burn: &crate::vehicle::Burn, t_burn: f64) -> Vector3<f64> {
        if burn.thrust_n > 0.0 { self.plane.thrust_dir(self.steering.pitch_rad(t)) * burn.accel_at(t - t_burn) } else { Vector3::zeros() }
    }

    /// RK4 over [t0, t1], an interval with no event inside.
    fn rk4(&mut self, t0: f64, t1: f64) {
        let burn = self.vehicle.burn_at(t0);
        let n = ((t1 - t0) / self.max_step_s).ceil().max(1.0) as usize;
        let h = (t1 - t0) / n as f64;
        for k in 0..n {
            let t = t0 + k as f64 * h;
            let (r, v) = (self.r, self.v);
            // The thrust depends on time only: the two midpoint stages share it (its pitch
            // and direction cost an exp and a sincos, a sixth of the emitter's step).
            let thrust_mid = self.thrust_accel(t + 0.5 * h, &burn, t0);
            let a1 = gravity_j2(&r) + self.thrust_accel(t, &burn, t0);
            let r2 = r + v * (0.5 * h);
            let v2 = v + a1 * (0.5 * h);
            let a2 = gravity_j2(&r2) + thrust_mid;
            let r3 = r + v2 * (0.5 * h);
            let v3 = v + a2 * (0.5 * h);
            let a3 = gravity_j2(&r3) + thrust_mid;
            let r4 = r + v3 * h;
            let v4 = v + a3 * h;
            let a4 = gravity_j2(&r4) + self.thrust_accel(t + h, &burn, t0);
            self.r = r + (v + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0);
            self.v = v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
        }
    }

    /// Splits [t0, t1] at events; returns the thrust velocity increment ∫T/m dt.
    fn propagate(&mut self, t0: f64, t1: f64) -> f64 {
        let mut dv = 0.0;
        let mut a = t0;
        while a < t1 {
            let b = self.events.iter().copied().find(|&e| e > a && e < t1).unwrap_or(t1);
            dv += self.vehicle.burn_at(a).delta_v(b - a);
            self.rk4(a, b);
            a = b;
        }
        dv
    }

    fn solved(mut vehicle: Vehicle, target: InjectionTarget, max_step_s: f64) -> Ascent {
        let shot = solve_steering(&vehicle, &target);
        for (k, s) in shot.steps.iter().enumerate() {
            tracing::trace!(
                step = k + 1,
                newton_len = s.newton_len,
                lambda = s.lambda,
                taken_len = s.taken_len,
                miss_norm = s.miss_norm,
                worse_trials = s.worse_trials,
                unflown_trials = s.unflown_trials,
                "steering: a Newton step"
            );
        }
        tracing::debug!(newton_steps = shot.steps.len(), ascents_flown = shot.ascents_flown, miss = ?shot.miss.as_slice(), "steering solved");
        let x = shot.x;
        vehicle.upper_throttle = x[2];
        let steering = Steering { theta_a_rad: x[0], theta_b_rad: x[1], end_s: vehicle.burnout_s() };
        Ascent::build(vehicle, steering, x[3], max_step_s)
    }
}

impl Trajectory for Ascent {
    fn initial(&self) -> (Vector3<f64>, Vector3<f64>, UnitQuaternion<f64>) {
        (self.plane.r0, self.plane.v0, self.plane.attitude(0.0))
    }

    fn advance(&mut self, t0: f64, t1: f64) -> Motion {
        let dv = self.propagate(t0, t1);
        let (th0, th1) = (self.steering.pitch_rad(t0), self.steering.pitch_rad(t1));
        let burn = self.vehicle.burn_at(t1);
        Motion {
            r_eci_m: self.r,
            v_eci_mps: self.v,
            q_body_to_eci: self.plane.attitude(th1),
            f_body_mean_mps2: Vector3::new(dv / (t1 - t0), 0.0, 0.0),
            dtheta_body_rad: Vector3::new(0.0, 0.0, th1 - th0),
            mass_kg: burn.mass_kg,
            powered: dv > 0.0,
        }
    }

    fn injection_s(&self) -> Option<f64> {
        Some(self.vehicle.burnout_s())
    }
}

/// Flies the coarse copy of an ascent with unknowns x = [θ_A, θ_B, throttle, azimuth]
/// and returns the scaled miss [altitude/1 km, speed/1 m/s, γ/0.01°, i/0.01°].
fn miss(vehicle: &Vehicle, target: &InjectionTarget, x: &Vector4<f64>) -> Option<Vector4<f64>> {
    let mut v = vehicle.clone();
    v.upper_throttle = x[2];
    if !v.propellant_suffices() {
        return None;
    }
    let steering = Steering { theta_a_rad: x[0], theta_b_rad: x[1], end_s: v.burnout_s() };
    let end = v.burnout_s();
    let mut ascent = Ascent::build(v, steering, x[3], 0.5);
    let mut t = 0.0;
    while t < end {
        let t1 = (t + 10.0).min(end);
        ascent.propagate(t, t1);
        if ascent.r.norm() < RE_M - 1.0 {
            return None;
        }
        t = t1;
    }
    let el = orbit_elements(&ascent.r, &ascent.v);
    Some(Vector4::new(
        (ascent.r.norm() - RE_M - target.altitude_m) / 1e3,
        ascent.v.norm() - target.speed_mps,
        (el.flight_path_angle_deg - target.flight_path_deg) / 0.01,
        (el.inclination_deg - target.inclination_deg) / 0.01,
    ))
}

/// Damped Newton shooting on the coarse ascent. Deterministic: same vehicle and target,
/// same answer, in every process.
fn solve_steering(vehicle: &Vehicle, target: &InjectionTarget) -> Shooting {
    let x0 = Vector4::new(1.0, 1.2, 0.95, launch_azimuth_rad(LAUNCH_SITE_DEG.0, target.inclination_deg));
    shoot_from(vehicle, target, x0)
}

/// The launch azimuth (from north, towards east) whose great circle from a site at latitude
/// φ has inclination i on a non-rotating Earth: at the site, cos i = cos φ · sin Az (the
/// spherical triangle of the pole, the site and the node). From a northern-hemisphere
/// site a prograde orbit heads east of north (the pass going north), a retrograde one
/// west of south; an inclination no azimuth reaches (below the latitude, or above 180°
/// less it) gets due east or due west, the nearest. The shooting's first guess for the azimuth.
fn launch_azimuth_rad(latitude_deg: f64, inclination_deg: f64) -> f64 {
    let sin_az = (inclination_deg.to_radians().cos() / latitude_deg.to_radians().cos()).clamp(-1.0, 1.0);
    if sin_az >= 0.0 { sin_az.asin() } else { std::f64::consts::PI - sin_az.asin() }
}

/// What the shooting found and what it cost.
#[derive(Debug, Clone)]
struct Shooting {
    /// [θ_A, θ_B, throttle, azimuth].
    x: Vector4<f64>,
    /// The scaled miss of `x` (see [`miss`]).
    miss: Vector4<f64>,
    /// Each Newton step taken, in order.
    steps: Vec<NewtonStep>,
    /// Coarse ascents flown, every Jacobian column and damped trial counted.
    ascents_flown: usize,
}

/// One step of the shooting: the Newton step's length ‖dx‖, the damping λ it was taken
/// with, the length of the step taken (λ·dx, less where the throttle met its limit), the
/// norm of the miss it left, and the trials halved away before it: those that flew and
/// missed worse, and those that did not fly.
#[derive(Debug, Clone, Copy)]
struct NewtonStep {
    newton_len: f64,
    lambda: f64,
    taken_len: f64,
    miss_norm: f64,
    worse_trials: usize,
    unflown_trials: usize,
}

/// Damped Newton shooting from the guess `x`: a Newton step from a finite-difference
/// Jacobian, halved until it lowers the miss's norm (taken anyway below λ = 10⁻³, where
/// the search has stalled), until every scaled component is under 0.05.
fn shoot_from(vehicle: &Vehicle, target: &InjectionTarget, mut x: Vector4<f64>) -> Shooting {
    let mut ascents_flown = 1;
    let mut taken = Vec::new();
    let mut f = miss(vehicle, target, &x).expect("steering initial guess must fly");
    let steps = Vector4::new(1e-5, 1e-5, 1e-5, 1e-6);
    for _ in 0..60 {
        if f.abs().max() < 0.05 {
            break;
        }
        ascents_flown += 4;
        let mut jac = Matrix4::zeros();
        for j in 0..4 {
            let mut xp = x;
            xp[j] += steps[j];
            let fp = miss(vehicle, target, &xp).expect("steering perturbation must fly");
            jac.set_column(j, &((fp - f) / steps[j]));
        }
        let dx = jac.lu().solve(&(-f)).expect("steering Jacobian is regular");
        let mut lambda = 1.0;
        let (mut worse_trials, mut unflown_trials) = (0, 0);
        loop {
            let mut xn = x + dx * lambda;
            xn[2] = xn[2].clamp(0.3, 1.0);
            ascents_flown += 1;
            match miss(vehicle, target, &xn) {
                Some(fn_) if fn_.norm() < f.norm() || lambda < 1e-3 => {
                    let (newton_len, taken_len, miss_norm) = (dx.norm(), (xn - x).norm(), fn_.norm());
                    taken.push(NewtonStep { newton_len, lambda, taken_len, miss_norm, worse_trials, unflown_trials });
                    x = xn;
                    f = fn_;
                    break;
                }
                Some(_) => worse_trials += 1,
                None => unflown_trials += 1,
            }
            lambda *= 0.5;
            assert!(lambda > 1e-6, "steering solution stalled at {x:?}, miss {f:?}");
        }
    }
    assert!(f.abs().max() < 0.5, "steering did not converge: x = {x:?}, miss = {f:?}");
    Shooting { x, miss: f, steps: taken, ascents_flown }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fly(mut a: Ascent, rate_hz: f64) -> (Vector3<f64>, Vector3<f64>) {
        let end = a.injection_s().unwrap();
        let n = (end * rate_hz).round() as usize;
        for k in 0..n {
            a.advance(k as f64 / rate_hz, (k + 1) as f64 / rate_hz);
        }
        (a.r, a.v)
    }

    /// The truth arrives where the steering was solved to: the shooting stops when the
    /// coarse copy (RK4 at 0.5 s) misses by under 0.05 in its scaled units (50 m of
    /// altitude, 0.05 m/s, 0.0005° of flight-path angle and of inclination), and the truth's
    /// fine step (1.25 ms) differs from the coarse copy only by the coarse step's RK4 error,
    /// ~h⁴ — measured ~1e-7 of those units; 0.01 is allowed. So the truth misses by under
    /// 0.06 in each unit: 0.06 m/s is 4 km of GTO apogee (∂r_a/∂v_p = v_p(r_a + r_p)²/μ ≈
    /// 61 km per m/s), where the old bounds admitted 3000 km.
    fn reaches_its_target(ascent: Ascent, target: InjectionTarget) {
        let x = Vector4::new(ascent.steering.theta_a_rad, ascent.steering.theta_b_rad, ascent.vehicle.upper_throttle, azimuth_of(&ascent));
        let solver_miss = miss(&ascent.vehicle, &target, &x).unwrap();
        assert!(solver_miss.abs().max() < 0.05, "the solver's own tolerance: {solver_miss:?}");
        let (r, v) = fly(ascent, 400.0);
        let el = orbit_elements(&r, &v);
        let truth_miss = Vector4::new(
            (r.norm() - RE_M - target.altitude_m) / 1e3,
            v.norm() - target.speed_mps,
            (el.flight_path_angle_deg - target.flight_path_deg) / 0.01,
            (el.inclination_deg - target.inclination_deg) / 0.01,
        );
        assert!((truth_miss - solver_miss).abs().max() < 0.01, "coarse copy and truth part: {truth_miss:?} vs {solver_miss:?}");
        assert!(truth_miss.abs().max() < 0.06, "truth {truth_miss:?} (solver {solver_miss:?}): {el:?}");
    }

    /// The azimuth the steering plane was built with, back from its downrange direction.
    fn azimuth_of(a: &Ascent) -> f64 {
        let up = a.plane.up;
        let east = Vector3::z().cross(&up).normalize();
        let north = up.cross(&east);
        a.plane.downrange.dot(&east).atan2(a.plane.downrange.dot(&north))
    }

    /// The pitch program is the module's law: vertical for the rise, then θ_A(1 − e^{−s/τ})
    /// + θ_B·s/(T − t_v) with s = t − t_v — so θ_B is the pitch the linear term adds by
    /// burn-out T (another scaling of it would fly the same ascents with a θ_B of another
    /// meaning, and the shooting would not notice).
    #[test]
    fn the_pitch_follows_its_law() {
        let st = Steering { theta_a_rad: 0.9, theta_b_rad: 0.6, end_s: 1000.0 };
        assert_eq!((st.pitch_rad(0.0), st.pitch_rad(VERTICAL_RISE_S)), (0.0, 0.0));
        let at_tau = 0.9 * (1.0 - (-1.0f64).exp()) + 0.6 * PITCH_TAU_S / (1000.0 - VERTICAL_RISE_S);
        assert!((st.pitch_rad(VERTICAL_RISE_S + PITCH_TAU_S) - at_tau).abs() < 1e-12);
        let at_end = 0.9 * (1.0 - (-(1000.0 - VERTICAL_RISE_S) / PITCH_TAU_S).exp()) + 0.6;
        assert!((st.pitch_rad(1000.0) - at_end).abs() < 1e-12, "{} vs {at_end}", st.pitch_rad(1000.0));
    }

    /// The first guess of the azimuth: its great circle has the inclination asked for
    /// (cos i = cos φ · sin Az, to rounding), heading north for a prograde orbit and south
    /// for a retrograde one from this northern site; one out of reach gets due east or
    /// due west. (The shooting corrects a wrong guess, at the cost of its steps.)
    #[test]
    fn the_azimuth_guess_has_the_inclination_of_its_great_circle() {
        let lat = LAUNCH_SITE_DEG.0;
        for i in [19.4, 45.0, 89.0, 98.7, 120.0, 160.0] {
            let az = launch_azimuth_rad(lat, i);
            let cos_i = lat.to_radians().cos() * az.sin();
            assert!((cos_i - i.to_radians().cos()).abs() < 1e-12, "i {i}°: Az {}° gives cos i {cos_i}", az.to_degrees());
            assert_eq!(az.cos() > 0.0, i < 90.0, "i {i}°: Az {}° heads the wrong way", az.to_degrees());
        }
        assert_eq!(launch_azimuth_rad(lat, 5.0), std::f64::consts::FRAC_PI_2, "below the latitude: due east");
        assert_eq!(launch_azimuth_rad(lat, 175.0), 1.5 * std::f64::consts::PI, "beyond 180° less the latitude: due west");
    }

    /// The miss is in the units the tolerance is set in: 1 km of altitude, 1 m/s of speed,
    /// 0.01° of flight-path angle and of inclination. The target enters only the miss, not
    /// the flight, so moving it by one unit of a component moves that component by −1 and
    /// leaves the others (to rounding); a trial that falls back to the ground is no ascent.
    #[test]
    fn the_miss_is_in_the_tolerances_units() {
        let (vehicle, target) = (gto_vehicle(), InjectionTarget::gto());
        let x = solve_steering(&vehicle, &target).x;
        let at = miss(&vehicle, &target, &x).unwrap();
        let moved = [
            InjectionTarget { altitude_m: target.altitude_m + 1e3, ..target },
            InjectionTarget { speed_mps: target.speed_mps + 1.0, ..target },
            InjectionTarget { flight_path_deg: target.flight_path_deg + 0.01, ..target },
            InjectionTarget { inclination_deg: target.inclination_deg + 0.01, ..target },
        ];
        for (k, t) in moved.iter().enumerate() {
            let d = miss(&vehicle, t, &x).unwrap() - at;
            let want = -Vector4::ith(k, 1.0);
            assert!((d - want).abs().max() < 1e-6, "component {k}: moved by {d:?}");
        }
        let az = launch_azimuth_rad(LAUNCH_SITE_DEG.0, target.inclination_deg);
        assert_eq!(miss(&vehicle, &target, &Vector4::new(1.4, 2.0, 0.95, az)), None, "pitched over 80° after the rise: it falls");
    }

    /// A shooting's steps: none longer than its damping allows (λ·‖dx‖, λ a power of ½ up
    /// to 1), each lowering the miss, ending within the tolerance.
    fn assert_damped_newton(s: &Shooting, what: &str) {
        let mut before = f64::INFINITY;
        for (k, step) in s.steps.iter().enumerate() {
            assert!(step.lambda <= 1.0 && step.lambda.log2().fract() == 0.0, "{what}, step {k}: λ {}", step.lambda);
            assert!(step.taken_len <= step.lambda * step.newton_len * (1.0 + 1e-9), "{what}, step {k}: {step:?}");
            assert!(step.miss_norm < before, "{what}, step {k}: the miss grew, {step:?}");
            before = step.miss_norm;
        }
        assert!(s.miss.abs().max() < 0.05, "{what}: {s:?}");
        // The guess, four Jacobian columns a step, and each trial: one per halving.
        let trials: usize = s.steps.iter().map(|st| 1 + st.worse_trials + st.unflown_trials).sum();
        assert_eq!(s.ascents_flown, 1 + s.steps.len() * 4 + trials, "{what}: every ascent counted");
        for st in &s.steps {
            assert_eq!(st.lambda, 0.5f64.powi((st.worse_trials + st.unflown_trials) as i32), "{what}: halved once a trial, {st:?}");
        }
    }

    /// From its guess the shooting takes full Newton steps and converges quadratically: each
    /// miss at most 10⁻³ × the square of the one before (Newton's local rate; measured here
    /// 1.5–6.6 × 10⁻⁴ in the scaled units), so that from first misses of ~600 (gto) and
    /// ~1800 (polar) it is done in 3 steps, 16 coarse ascents, a few milliseconds of every
    /// emitter's start-up; 4 steps allowed. A search that went on past the tolerance, or
    /// missed the quadratic rate with a wrong Jacobian, takes more.
    #[test]
    fn the_shooting_converges_quadratically_from_its_guess() {
        for (what, vehicle, target) in
            [("gto", gto_vehicle(), InjectionTarget::gto()), ("polar", polar_vehicle(), InjectionTarget::polar())]
        {
            let s = solve_steering(&vehicle, &target);
            assert_damped_newton(&s, what);
            assert!(s.steps.len() <= 4 && s.steps.iter().all(|st| st.lambda == 1.0), "{what}: {s:?}");
            for w in s.steps.windows(2) {
                assert!(w[1].miss_norm <= 1e-3 * w[0].miss_norm.powi(2), "{what}: not quadratic, {w:?}");
            }
        }
    }

    /// From a guess whose first Newton step overshoots (θ_A = θ_B = 0.8 rad at half throttle
    /// for the polar orbit: the full step flies and misses worse than the guess), the step
    /// is halved until it helps, and the search still ends within the tolerance, at the
    /// nominal guess's steering: two answers within 0.05 of the target differ by about
    /// 2 × 0.05 over the miss's sensitivity, ~10³ scaled units per radian here (the first
    /// Newton step is 2.9 long for a miss of ~2 000): 10⁻⁴ allowed, 6 × 10⁻⁶ measured.
    #[test]
    fn a_step_that_overshoots_is_halved_until_it_helps() {
        let (vehicle, target) = (polar_vehicle(), InjectionTarget::polar());
        let az = launch_azimuth_rad(LAUNCH_SITE_DEG.0, target.inclination_deg);
        let s = shoot_from(&vehicle, &target, Vector4::new(0.8, 0.8, 0.5, az));
        let first = s.steps[0];
        assert!(first.worse_trials > 0 && first.unflown_trials == 0, "the test's premise, a full step that flies worse: {first:?}");
        assert!(first.lambda < 1.0, "{first:?}");
        assert_damped_newton(&s, "damped");
        let nominal = solve_steering(&vehicle, &target).x;
        assert!((s.x - nominal).abs().max() < 1e-4, "{:?} vs {nominal:?}", s.x);
        // A trial that does not fly at all (the gto from θ_A = 0.8, θ_B = 1.2 at 60 %:
        // the full step and the half step fall back to the ground) is halved the same way.
        let (vehicle, target) = (gto_vehicle(), InjectionTarget::gto());
        let az = launch_azimuth_rad(LAUNCH_SITE_DEG.0, target.inclination_deg);
        let s = shoot_from(&vehicle, &target, Vector4::new(0.8, 1.2, 0.6, az));
        assert!(s.steps[0].unflown_trials == 2 && s.steps[0].worse_trials == 0, "the premise, trials that do not fly: {:?}", s.steps[0]);
        assert_damped_newton(&s, "unflown");
    }

    /// The target of an orbit given by its perigee and apogee altitudes is its perigee:
    /// horizontal, at the perigee speed of vis-viva written the other way, √(2μ·r_a / (r_p·(r_a
    /// + r_p))); a state there has that orbit's apogee and perigee (to 1 m). The tests above
    /// take their target from it, so a wrong one would be reached just as well.
    #[test]
    fn the_injection_target_is_the_perigee_of_its_orbit() {
        let t = InjectionTarget::at_perigee(180.0, 36_000.0, 19.4);
        let (rp, ra) = (RE_M + 180e3, RE_M + 36_000e3);
        assert_eq!((t.altitude_m, t.flight_path_deg, t.inclination_deg), (180e3, 0.0, 19.4));
        let vp = (2.0 * MU_M3PS2 * ra / (rp * (ra + rp))).sqrt();
        assert!((t.speed_mps / vp - 1.0).abs() < 1e-12, "{} against {vp}", t.speed_mps);
        let el = orbit_elements(&Vector3::new(rp, 0.0, 0.0), &Vector3::new(0.0, t.speed_mps, 0.0));
        assert!((el.apogee_km - 36_000.0).abs() < 1e-3 && (el.perigee_km - 180.0).abs() < 1e-3, "{el:?}");
    }

    /// A step is powered while an engine burns, and not in the coast after burn-out (the
    /// truth frame's `powered`, which the flight log carries).
    #[test]
    fn a_step_is_powered_only_while_an_engine_burns() {
        let mut a = Ascent::gto(1.0 / 800.0);
        let end = a.injection_s().unwrap();
        let lift_off = a.advance(0.0, 0.0025);
        assert!(lift_off.powered);
        assert!(!a.advance(end + 10.0, end + 10.0025).powered);
        // The step's mean specific force is its thrust velocity increment over the step,
        // along the body's x axis: the rocket equation T/ṁ·ln(m₀/(m₀ − ṁ·Δt)) at lift-off.
        let b = gto_vehicle().burn_at(0.0);
        let dv = b.thrust_n / b.mass_flow_kgps * (b.mass_kg / (b.mass_kg - b.mass_flow_kgps * 0.0025)).ln();
        assert!((lift_off.f_body_mean_mps2.x / (dv / 0.0025) - 1.0).abs() < 1e-9, "{:?}", lift_off.f_body_mean_mps2);
        assert_eq!((lift_off.f_body_mean_mps2.y, lift_off.f_body_mean_mps2.z), (0.0, 0.0));
    }

    /// The body follows the thrust: its x axis is the thrust direction at every pitch, and a
    /// step's gyro increment is the pitch it turned through, about body z.
    #[test]
    fn the_body_follows_the_thrust() {
        let mut a = Ascent::gto(1.0 / 800.0);
        for theta in [0.0, 0.3, 1.2] {
            let x = a.plane.attitude(theta) * Vector3::x();
            assert!((x - a.plane.thrust_dir(theta)).norm() < 1e-12, "θ {theta}: {x}");
        }
        let (t0, t1) = (100.0, 100.0025);
        let m = a.advance(t0, t1);
        let turned = a.steering.pitch_rad(t1) - a.steering.pitch_rad(t0);
        assert!(turned > 0.0);
        assert_eq!(m.dtheta_body_rad, Vector3::new(0.0, 0.0, turned));
    }

    /// SE-2: a step across a staging is split there. Across the first stage's burn-out
    /// (140 s) the thrust increment is the first stage's 1 ms before it plus the second's 1.5 ms
    /// after, not the first stage's 2.5 ms.
    #[test]
    fn a_step_across_a_staging_is_split_there() {
        let mut a = Ascent::gto(1.0 / 800.0);
        let (t0, t1) = (139.999, 140.0015);
        let m = a.advance(t0, t1);
        let v = gto_vehicle();
        let split = v.burn_at(t0).delta_v(140.0 - t0) + v.burn_at(140.0).delta_v(t1 - 140.0);
        let whole = v.burn_at(t0).delta_v(t1 - t0);
        let got = m.f_body_mean_mps2.x * (t1 - t0);
        assert!((got - split).abs() < 1e-9 * split, "{got} against {split}");
        assert!((whole - split).abs() > 1e-3 * split, "the two differ: {whole} against {split}");
    }

    // These two give the profiles' orbits by their numbers, not by `InjectionTarget::gto()`
    // and `polar()`: they pin what each profile flies.
    #[test]
    fn gto_truth_reaches_the_transfer_orbit() {
        reaches_its_target(Ascent::gto(1.0 / 800.0), InjectionTarget::at_perigee(180.0, 36_000.0, 19.4));
    }

    #[test]
    fn polar_truth_reaches_the_polar_orbit() {
        reaches_its_target(Ascent::polar(1.0 / 800.0), InjectionTarget::at_perigee(820.0, 820.0, 98.7));
    }
}
