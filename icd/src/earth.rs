//! The Earth model every stage shares (WGS-84 constants, J2 gravity) and the orbital
//! elements of the injection report. Truth and navigation use the same gravity, so a
//! navigation error is a sensor or algorithm error, never a model mismatch.

use nalgebra::Vector3;

/// Earth's gravitational parameter μ (m³/s²).
pub const MU_M3PS2: f64 = 398_600.441_8e9;
/// Equatorial radius (m); apogee and perigee altitudes are measured above it.
pub const RE_M: f64 = 6_378_137.0;
/// Second zonal harmonic.
pub const J2: f64 = 1.082_626_68e-3;
/// Earth's rotation rate (rad/s).
pub const OMEGA_E_RADPS: f64 = 7.292_115e-5;

/// Gravitational acceleration with the J2 term, in ECI (z along Earth's axis).
#[inline]
pub fn gravity_j2(r: &Vector3<f64>) -> Vector3<f64> {
    let r2 = r.norm_squared();
    let rn = r2.sqrt();
    let z2_r2 = r.z * r.z / r2;
    let k = 1.5 * J2 * RE_M * RE_M / r2;
    let f = -MU_M3PS2 / (r2 * rn);
    Vector3::new(
        f * r.x * (1.0 + k * (1.0 - 5.0 * z2_r2)),
        f * r.y * (1.0 + k * (1.0 - 5.0 * z2_r2)),
        f * r.z * (1.0 + k * (3.0 - 5.0 * z2_r2)),
    )
}

/// The J2 gravity potential, U = −μ/r · (1 − J2 (Re/r)² P₂(z/r)) with P₂(x) = (3x² − 1)/2:
/// the closed form `gravity_j2` must be the negative gradient of (tested numerically).
pub fn potential_j2(r: &Vector3<f64>) -> f64 {
    let rn = r.norm();
    let sin_lat = r.z / rn;
    -MU_M3PS2 / rn * (1.0 - J2 * (RE_M / rn).powi(2) * 0.5 * (3.0 * sin_lat * sin_lat - 1.0))
}

/// Free fall under J2 gravity by classical fourth-order Runge–Kutta, `steps` steps of
/// `dt_s`: the reference the navigator's own integrator is tested against (its step can
/// be taken far finer than the navigator's frame interval).
pub fn coast_rk4(r: Vector3<f64>, v: Vector3<f64>, dt_s: f64, steps: usize) -> (Vector3<f64>, Vector3<f64>) {
    thrust_rk4(r, v, Vector3::zeros(), dt_s, steps)
}

/// The same under J2 gravity and a constant inertial acceleration `thrust_mps2` besides.
pub fn thrust_rk4(r: Vector3<f64>, v: Vector3<f64>, thrust_mps2: Vector3<f64>, dt_s: f64, steps: usize) -> (Vector3<f64>, Vector3<f64>) {
    let acc = |r: &Vector3<f64>| gravity_j2(r) + thrust_mps2;
    let (mut r, mut v) = (r, v);
    for _ in 0..steps {
        let (k1r, k1v) = (v, acc(&r));
        let (k2r, k2v) = (v + k1v * (0.5 * dt_s), acc(&(r + k1r * (0.5 * dt_s))));
        let (k3r, k3v) = (v + k2v * (0.5 * dt_s), acc(&(r + k2r * (0.5 * dt_s))));
        let (k4r, k4v) = (v + k3v * dt_s, acc(&(r + k3r * dt_s)));
        r += (k1r + k2r * 2.0 + k3r * 2.0 + k4r) * (dt_s / 6.0);
        v += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt_s / 6.0);
    }
    (r, v)
}

/// Osculating two-body elements at a state, as the injection report states them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitElements {
    pub semi_major_axis_m: f64,
    pub eccentricity: f64,
    pub inclination_deg: f64,
    /// Apogee altitude above the equatorial radius.
    pub apogee_km: f64,
    /// Perigee altitude above the equatorial radius.
    pub perigee_km: f64,
    /// Flight-path angle (angle of v above the local horizontal).
    pub flight_path_angle_deg: f64,
}

/// Elements of the osculating orbit through `r`, `v` (ECI).
pub fn orbit_elements(r: &Vector3<f64>, v: &Vector3<f64>) -> OrbitElements {
    let rn = r.norm();
    let h = r.cross(v);
    let energy_inv = 2.0 / rn - v.norm_squared() / MU_M3PS2;
    let a = 1.0 / energy_inv;
    let e_vec = v.cross(&h) / MU_M3PS2 - r / rn;
    let e = e_vec.norm();
    let inclination = (h.z / h.norm()).clamp(-1.0, 1.0).acos();
    let fpa = (r.dot(v) / (rn * v.norm())).clamp(-1.0, 1.0).asin();
    OrbitElements {
        semi_major_axis_m: a,
        eccentricity: e,
        inclination_deg: inclination.to_degrees(),
        apogee_km: (a * (1.0 + e) - RE_M) / 1e3,
        perigee_km: (a * (1.0 - e) - RE_M) / 1e3,
        flight_path_angle_deg: fpa.to_degrees(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The golden case of the injection report (issue: navigator).
    #[test]
    fn golden_gto_elements() {
        let r = Vector3::new(6_559_074.0, 0.0, 0.0);
        let v = Vector3::new(0.0, 9_654.460_386, 3_506.305_173);
        let el = orbit_elements(&r, &v);
        assert!((el.semi_major_axis_m - 24_852_105.5).abs() < 1.0, "a = {}", el.semi_major_axis_m);
        assert!((el.eccentricity - 0.736_076).abs() < 1e-6, "e = {}", el.eccentricity);
        assert!((el.inclination_deg - 19.96).abs() < 0.005, "i = {}", el.inclination_deg);
        assert!((el.perigee_km - 180.937).abs() < 1e-3, "perigee = {}", el.perigee_km);
        assert!((el.apogee_km - 36_767.000).abs() < 1e-3, "apogee = {}", el.apogee_km);
        assert!(el.flight_path_angle_deg.abs() < 1e-12);
        // Climbing: the same speed turned 10° up out of the local horizontal.
        let gamma = 10f64.to_radians();
        let climbing = v * gamma.cos() + r.normalize() * (v.norm() * gamma.sin());
        assert!((orbit_elements(&r, &climbing).flight_path_angle_deg - 10.0).abs() < 1e-9);
    }

    #[test]
    fn j2_gravity_at_the_pole_and_equator() {
        let eq = gravity_j2(&Vector3::new(RE_M, 0.0, 0.0));
        let pole = gravity_j2(&Vector3::new(0.0, 0.0, RE_M));
        let point_mass = MU_M3PS2 / (RE_M * RE_M);
        // J2 pulls harder at the equator (oblate Earth, 1 + 3/2 J2) and less at the pole (1 − 3 J2).
        assert!((eq.x / -point_mass - (1.0 + 1.5 * J2)).abs() < 1e-12);
        assert!((pole.z / -point_mass - (1.0 - 3.0 * J2)).abs() < 1e-12);
        assert!(eq.y == 0.0 && eq.z == 0.0 && pole.x == 0.0 && pole.y == 0.0);
    }

    /// `thrust_rk4` adds its constant acceleration to gravity: far from the Earth (10¹² m,
    /// where μ/r² = 4·10⁻¹⁰ m/s² moves the state by 2·10⁻⁶ m in 100 s) a thrust of 1 m/s²
    /// gives r₀ + v₀t + ½at² and v₀ + at, to 1 mm and 1e-6 m/s; RK4 is exact for it.
    #[test]
    fn a_constant_thrust_far_from_the_earth_is_a_uniform_acceleration() {
        let (r0, v0, a) = (Vector3::new(1e12, 0.0, 0.0), Vector3::new(0.0, 3.0, 0.0), Vector3::new(0.0, 0.6, -0.8));
        let (t, steps) = (100.0, 100);
        let (r, v) = thrust_rk4(r0, v0, a, t / steps as f64, steps);
        assert!((r - (r0 + v0 * t + a * (0.5 * t * t))).norm() < 1e-3, "{r}");
        assert!((v - (v0 + a * t)).norm() < 1e-6, "{v}");
    }

    /// The RK4 reference conserves what J2 gravity conserves: the energy v²/2 + U (U the J2
    /// potential, itself tested as gravity's potential above) over one inclined 500-km orbit
    /// in 10-s steps, to 1e-9 of it. RK4's energy error over an orbit is of order (n·Δt)⁴ ≈
    /// 1.5e-8 of a step's share (n·Δt = 0.011), far below; a stage of the scheme taken at the
    /// wrong point makes it a first- or second-order method and the energy drifts by more.
    #[test]
    fn the_reference_integrator_conserves_the_j2_energy() {
        let a = RE_M + 500e3;
        let v0 = (MU_M3PS2 / a).sqrt();
        let inc = 51.6f64.to_radians();
        let (r0, v0) = (Vector3::new(a, 0.0, 0.0), Vector3::new(0.0, v0 * inc.cos(), v0 * inc.sin()));
        let energy = |r: &Vector3<f64>, v: &Vector3<f64>| 0.5 * v.norm_squared() + potential_j2(r);
        let period = 2.0 * std::f64::consts::PI * (a * a * a / MU_M3PS2).sqrt();
        let steps = (period / 10.0).round() as usize;
        let (r, v) = coast_rk4(r0, v0, 10.0, steps);
        let (e0, e1) = (energy(&r0, &v0), energy(&r, &v));
        assert!(((e1 - e0) / e0).abs() < 1e-9, "energy {e0} then {e1}");
    }

    #[test]
    fn circular_orbit_has_zero_eccentricity() {
        let r = RE_M + 820e3;
        let v = (MU_M3PS2 / r).sqrt();
        let el = orbit_elements(&Vector3::new(r, 0.0, 0.0), &Vector3::new(0.0, 0.0, v));
        assert!(el.eccentricity < 1e-12);
        assert!((el.apogee_km - 820.0).abs() < 1e-6 && (el.perigee_km - 820.0).abs() < 1e-6);
        assert!((el.inclination_deg - 90.0).abs() < 1e-9);
    }

    /// The closed form is the potential's negative gradient at points of every latitude
    /// (central differences with a 1-m step: truncation ~h²·|∇³U| ≈ 1e-13 m/s², rounding
    /// ~ε·|U|/h ≈ 1e-8 m/s²; J2's own term is ~1e-2 m/s², so 1e-7 catches any error in it).
    #[test]
    fn j2_gravity_is_the_gradient_of_the_j2_potential() {
        let h = 1.0;
        for (alt_m, lat_deg, lon_deg) in [(0.0, 0.0, 0.0), (500e3, 51.6, 30.0), (2000e3, -80.0, 200.0), (35_786e3, 10.0, 95.0)] {
            let (lat, lon) = (f64::to_radians(lat_deg), f64::to_radians(lon_deg));
            let r = Vector3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin()) * (RE_M + alt_m);
            let g = gravity_j2(&r);
            for axis in 0..3 {
                let mut step = Vector3::zeros();
                step[axis] = h;
                let numeric = -(potential_j2(&(r + step)) - potential_j2(&(r - step))) / (2.0 * h);
                assert!((g[axis] - numeric).abs() < 1e-7, "alt {alt_m} lat {lat_deg}: axis {axis}: {} vs {numeric}", g[axis]);
            }
        }
    }

    /// Against the physics, not against ourselves: the secular regression of the node of an
    /// inclined circular orbit under J2, dΩ/dt = −(3/2)·n·J2·(Re/a)²·cos i (the first-order
    /// secular rate of any astrodynamics text, with e = 0), is −5.0°/day at 500 km and 51.6°. Flown for one day with the RK4 reference
    /// and compared at ascending-node crossings (which removes the short-period terms of the
    /// node), the measured rate agrees to 1 %: the first-order theory neglects terms of order
    /// J2 ≈ 1e-3 and the osculating a differs from the mean by ~J2·Re²/a, both ≪ 1 %. Gravity
    /// without J2 gives no regression at all; a J2 term off by a factor misses by that factor.
    #[test]
    fn an_inclined_orbit_regresses_its_node_at_the_rate_j2_theory_gives() {
        let (a, inc) = (RE_M + 500e3, 51.6f64.to_radians());
        let n = (MU_M3PS2 / (a * a * a)).sqrt();
        let theory = -1.5 * n * J2 * (RE_M / a).powi(2) * inc.cos();
        let v0 = (MU_M3PS2 / a).sqrt();
        let (mut r, mut v) = (Vector3::new(a, 0.0, 0.0), Vector3::new(0.0, v0 * inc.cos(), v0 * inc.sin()));
        let node = |r: &Vector3<f64>, v: &Vector3<f64>| {
            let h = r.cross(v);
            (h.x).atan2(-h.y)
        };
        let dt = 2.0;
        let (mut t, mut crossings) = (0.0, Vec::new());
        while t < 86_400.0 {
            let (r1, v1) = coast_rk4(r, v, dt, 1);
            if r.z < 0.0 && r1.z >= 0.0 {
                crossings.push((t, node(&r1, &v1)));
            }
            (r, v, t) = (r1, v1, t + dt);
        }
        let (t0, n0) = crossings[0];
        let (t1, n1) = *crossings.last().unwrap();
        let measured = (n1 - n0) / (t1 - t0);
        assert!(crossings.len() >= 14, "{} crossings", crossings.len());
        assert!(
            (measured / theory - 1.0).abs() < 0.01,
            "measured {:.4} deg/day vs theory {:.4}",
            measured.to_degrees() * 86_400.0,
            theory.to_degrees() * 86_400.0
        );
    }
}
