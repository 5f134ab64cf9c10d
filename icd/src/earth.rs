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

    #[test]
    fn circular_orbit_has_zero_eccentricity() {
        let r = RE_M + 820e3;
        let v = (MU_M3PS2 / r).sqrt();
        let el = orbit_elements(&Vector3::new(r, 0.0, 0.0), &Vector3::new(0.0, 0.0, v));
        assert!(el.eccentricity < 1e-12);
        assert!((el.apogee_km - 820.0).abs() < 1e-6 && (el.perigee_km - 820.0).abs() < 1e-6);
        assert!((el.inclination_deg - 90.0).abs() < 1e-9);
    }
}
