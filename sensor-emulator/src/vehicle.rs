//! The staged point-mass vehicle: each stage burns at constant thrust and mass flow
//! between its ignition and burn-out, and its dry mass (with any propellant left) is
//! dropped at burn-out, except the last stage, which stays with the payload.

use icd::G0_MPS2;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageDef {
    pub ignition_s: f64,
    pub burnout_s: f64,
    /// Vacuum thrust at full throttle.
    pub thrust_n: f64,
    pub isp_s: f64,
    pub dry_mass_kg: f64,
    /// Propellant loaded; a throttled stage ends with some left.
    pub propellant_kg: f64,
}

impl StageDef {
    pub fn mass_flow_kgps(&self, throttle: f64) -> f64 {
        self.thrust_n * throttle / (self.isp_s * G0_MPS2)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub payload_kg: f64,
    pub stages: Vec<StageDef>,
    /// Throttle of the last stage (the energy trim of the steering solution).
    pub upper_throttle: f64,
}

/// What the engines do over a time interval in which no stage event happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Burn {
    /// Mass at the start of the interval.
    pub mass_kg: f64,
    pub thrust_n: f64,
    pub mass_flow_kgps: f64,
}

impl Burn {
    pub fn mass_at(&self, dt: f64) -> f64 {
        self.mass_kg - self.mass_flow_kgps * dt
    }

    pub fn accel_at(&self, dt: f64) -> f64 {
        self.thrust_n / self.mass_at(dt)
    }

    /// ∫ T/m dt over [0, dt]: the thrust velocity increment, exactly (the rocket equation).
    pub fn delta_v(&self, dt: f64) -> f64 {
        if self.thrust_n == 0.0 { 0.0 } else { self.thrust_n / self.mass_flow_kgps * (self.mass_kg / self.mass_at(dt)).ln() }
    }
}

impl Vehicle {
    fn throttle(&self, i: usize) -> f64 {
        if i + 1 == self.stages.len() { self.upper_throttle } else { 1.0 }
    }

    /// Times at which thrust or mass jumps; integration steps are split exactly there.
    pub fn events_s(&self) -> Vec<f64> {
        let mut ev: Vec<f64> = self.stages.iter().flat_map(|s| [s.ignition_s, s.burnout_s]).collect();
        ev.sort_by(f64::total_cmp);
        ev.dedup();
        ev
    }

    pub fn burnout_s(&self) -> f64 {
        self.stages.last().map(|s| s.burnout_s).unwrap_or(0.0)
    }

    /// Engine state valid on the open interval starting at `t` up to the next event.
    /// At an event time the state after the event is returned.
    pub fn burn_at(&self, t: f64) -> Burn {
        let mut mass = self.payload_kg;
        let mut thrust = 0.0;
        let mut flow = 0.0;
        let last = self.stages.len() - 1;
        for (i, s) in self.stages.iter().enumerate() {
            let dropped = i < last && t >= s.burnout_s;
            if dropped {
                continue;
            }
            let mdot = s.mass_flow_kgps(self.throttle(i));
            let burning_s = (t.min(s.burnout_s) - s.ignition_s).max(0.0);
            mass += s.dry_mass_kg + s.propellant_kg - mdot * burning_s;
            if t >= s.ignition_s && t < s.burnout_s {
                thrust += s.thrust_n * self.throttle(i);
                flow += mdot;
            }
        }
        Burn { mass_kg: mass, thrust_n: thrust, mass_flow_kgps: flow }
    }

    /// Whether every stage has the propellant its burn needs.
    pub fn propellant_suffices(&self) -> bool {
        self.stages
            .iter()
            .enumerate()
            .all(|(i, s)| s.mass_flow_kgps(self.throttle(i)) * (s.burnout_s - s.ignition_s) <= s.propellant_kg * (1.0 + 1e-12))
    }
}

/// The lower stages both ascents share: a solid-like first stage (~1.3 g at lift-off,
/// ~4 g at its burn-out) and a storable second stage.
const FIRST_STAGE: StageDef =
    StageDef { ignition_s: 0.0, burnout_s: 140.0, thrust_n: 3.5e6, isp_s: 280.0, dry_mass_kg: 20_000.0, propellant_kg: 180_000.0 };
const SECOND_STAGE: StageDef =
    StageDef { ignition_s: 140.0, burnout_s: 310.0, thrust_n: 8.0e5, isp_s: 300.0, dry_mass_kg: 5_000.0, propellant_kg: 46_500.0 };

/// A long cryogenic upper stage burning from second-stage burn-out to `burnout_s`.
fn upper_stage(burnout_s: f64, propellant_kg: f64) -> StageDef {
    StageDef { ignition_s: SECOND_STAGE.burnout_s, burnout_s, thrust_n: 8.2e4, isp_s: 450.0, dry_mass_kg: 2_400.0, propellant_kg }
}

/// Three stages into GTO, burn-out at 1200 s.
pub fn gto_vehicle() -> Vehicle {
    Vehicle { payload_kg: 2_300.0, stages: vec![FIRST_STAGE, SECOND_STAGE, upper_stage(1200.0, 16_600.0)], upper_throttle: 0.95 }
}

/// Three stages into a ~820 km polar orbit, burn-out at 1000 s.
pub fn polar_vehicle() -> Vehicle {
    Vehicle { payload_kg: 3_500.0, stages: vec![FIRST_STAGE, SECOND_STAGE, upper_stage(1000.0, 13_000.0)], upper_throttle: 0.95 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn staging_drops_the_spent_stage() {
        let v = gto_vehicle();
        let s1 = v.stages[0];
        let just_before = v.burn_at(s1.burnout_s - 1e-9);
        let after = v.burn_at(s1.burnout_s);
        let left_in_s1 = s1.propellant_kg - s1.mass_flow_kgps(1.0) * s1.burnout_s;
        let dropped = just_before.mass_kg - after.mass_kg;
        assert!((dropped - s1.dry_mass_kg - left_in_s1).abs() < 1e-3, "dropped {dropped}");
        assert_eq!(after.thrust_n, v.stages[1].thrust_n);
        assert_eq!(v.burn_at(v.burnout_s()).thrust_n, 0.0);
        // The upper stage is never dropped: after its burn-out the payload flies on with it,
        // its dry mass and the propellant it did not burn.
        let upper = v.stages[2];
        let left_in_upper = upper.propellant_kg - upper.mass_flow_kgps(v.upper_throttle) * (upper.burnout_s - upper.ignition_s);
        let coasting = v.burn_at(v.burnout_s() + 100.0);
        assert!((coasting.mass_kg - (v.payload_kg + upper.dry_mass_kg + left_in_upper)).abs() < 1e-6, "{coasting:?}");
        assert!(v.propellant_suffices());
        assert!(polar_vehicle().propellant_suffices());
    }

    /// SE-2: the truth's integration steps are split at every ignition and burn-out, where
    /// thrust and mass jump (a step across one would carry the wrong thrust for part of it).
    #[test]
    fn the_steps_split_at_every_ignition_and_burn_out() {
        assert_eq!(gto_vehicle().events_s(), [0.0, 140.0, 310.0, 1200.0]);
        assert_eq!(polar_vehicle().events_s(), [0.0, 140.0, 310.0, 1000.0]);
    }

    /// A stage whose burn needs more propellant than it carries is refused (the profile would
    /// fly on mass it does not have): exactly enough passes (the 1e-12 is rounding's slack),
    /// a kilogram short does not, in any stage.
    #[test]
    fn a_stage_short_of_propellant_for_its_burn_is_refused() {
        let with_upper = |short_kg: f64| {
            let mut v = gto_vehicle();
            let u = v.stages[2];
            v.stages[2].propellant_kg = u.mass_flow_kgps(v.upper_throttle) * (u.burnout_s - u.ignition_s) - short_kg;
            v
        };
        assert!(with_upper(0.0).propellant_suffices(), "exactly enough");
        assert!(!with_upper(1.0).propellant_suffices(), "a kilogram short");
        let mut v = gto_vehicle();
        v.stages[0].burnout_s += 10.0;
        assert!(!v.propellant_suffices(), "a first stage burning 10 s longer than its propellant lasts");
    }

    #[test]
    fn rocket_equation_matches_quadrature() {
        let b = gto_vehicle().burn_at(10.0);
        let dt = 2.0;
        let n = 20_000;
        let quad: f64 = (0..n).map(|k| b.accel_at((k as f64 + 0.5) * dt / n as f64) * dt / n as f64).sum();
        assert!((b.delta_v(dt) - quad).abs() < 1e-8);
    }
}
