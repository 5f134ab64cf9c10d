//! What a flight profile gives the sensor model over one sample interval.

use nalgebra::{UnitQuaternion, Vector3};

/// The vehicle's motion over one sample interval [t0, t1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// State at t1.
    pub r_eci_m: Vector3<f64>,
    pub v_eci_mps: Vector3<f64>,
    pub q_body_to_eci: UnitQuaternion<f64>,
    /// Mean specific force in body axes over the interval (what an ideal accelerometer
    /// integrating over the interval reports).
    pub f_body_mean_mps2: Vector3<f64>,
    /// Rotation of the body over the interval (an ideal gyro's angle increment); every
    /// profile rotates about an axis fixed in the body, so this is exact.
    pub dtheta_body_rad: Vector3<f64>,
    pub mass_kg: f64,
    pub powered: bool,
}

/// A flight profile: the truth, advanced one sample interval at a time.
pub trait Trajectory: Send {
    /// Position, velocity and attitude at t = 0.
    fn initial(&self) -> (Vector3<f64>, Vector3<f64>, UnitQuaternion<f64>);
    /// Advances the truth from `t0` (the end of the previous call) to `t1`.
    fn advance(&mut self, t0: f64, t1: f64) -> Motion;
    /// End of powered flight, where the injection orbit is judged (ascents only).
    fn injection_s(&self) -> Option<f64>;
}
