//! What run r of a campaign flies, drawn from (campaign seed, r) alone — a ChaCha stream of
//! its own per run — so a run is the same whichever shard, machine or order flies it.

use icd::campaign::{CampaignFile, Family, Geometry};
use icd::scenario::{FaultKind, SensorFault};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One run's draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub run: u32,
    /// Index into the campaign's families.
    pub family: usize,
    /// The seed of its sensors' noise (below 2⁶³: a TOML integer holds it).
    pub seed: u64,
    pub faults: Vec<SensorFault>,
}

/// Log-uniform in [lo, hi].
fn log_uniform(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    if lo == hi { lo } else { (lo.ln() + rng.random::<f64>() * (hi.ln() - lo.ln())).exp() }
}

fn uniform(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    if lo == hi { lo } else { lo + rng.random::<f64>() * (hi - lo) }
}

/// A family by weight.
fn family_of(rng: &mut ChaCha8Rng, families: &[Family]) -> usize {
    let total: f64 = families.iter().map(|f| f.weight).sum();
    let mut x = rng.random::<f64>() * total;
    for (i, f) in families.iter().enumerate() {
        if x < f.weight {
            return i;
        }
        x -= f.weight;
    }
    families.len() - 1
}

/// The magnitude of a fault of `kind` in its scenario unit (mg for a bias, ppm for a scale).
fn magnitude(rng: &mut ChaCha8Rng, f: &Family, kind: FaultKind) -> f64 {
    let range = match kind {
        FaultKind::Bias => f.bias_mg,
        _ => f.scale_ppm,
    };
    // Rounded to a few significant digits: the run's scenario file then says exactly what
    // was flown (a decimal in TOML is read back to the same bits).
    let x = log_uniform(rng, range.expect("validated: the kind's range is given"));
    let digits = 6 - x.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    (x * scale).round() / scale
}

/// Run `run` of the campaign.
pub fn draw(c: &CampaignFile, run: u32) -> Draw {
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
    rng.set_stream(run as u64);
    let seed = rng.random::<u64>() >> 1;
    let family = family_of(&mut rng, &c.families);
    let f = &c.families[family];
    let mut faults = Vec::new();
    if f.faults > 0 {
        let start_s = (uniform(&mut rng, f.start_s.expect("validated")) * 1000.0).round() / 1000.0;
        let first = rng.random_range(1..=6u32);
        let mut sensors = vec![first];
        if f.faults == 2 {
            let geometry = f.geometry.unwrap_or(Geometry::Any);
            let partners: Vec<u32> = (1..=6).filter(|&b| geometry.holds(first, b)).collect();
            sensors.push(partners[rng.random_range(0..partners.len())]);
        }
        for sensor in sensors {
            let kind = f.kinds[rng.random_range(0..f.kinds.len())];
            faults.push(SensorFault { sensor, kind, start_s, magnitude: Some(magnitude(&mut rng, f, kind)), end_s: None });
        }
    }
    Draw { run, family, seed, faults }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn campaign() -> CampaignFile {
        CampaignFile::parse(
            "name = \"t\"\nruns = 4000\nseed = 7\nscenario = \"gto-nominal\"\n\
             [[family]]\nname = \"single\"\nweight = 2.0\nfaults = 1\nkinds = [\"bias\", \"scale\"]\nbias_mg = [0.3, 10.0]\nscale_ppm = [300.0, 10000.0]\nstart_s = [60.0, 600.0]\n\
             [[family]]\nname = \"pair\"\nfaults = 2\ngeometry = \"adjacent\"\nkinds = [\"bias\"]\nbias_mg = [0.2, 0.5]\nstart_s = [100.0, 100.0]\n\
             [[family]]\nname = \"none\"\nfaults = 0\n",
            "t.toml",
        )
        .unwrap()
    }

    #[test]
    fn a_run_is_drawn_from_the_seed_and_its_number_alone() {
        let c = campaign();
        assert_eq!(draw(&c, 17), draw(&c, 17));
        assert_ne!(draw(&c, 17), draw(&c, 18));
        // Not from what was drawn before: drawing 18 first changes nothing of 17.
        let _ = draw(&c, 18);
        assert_eq!(draw(&c, 17), draw(&c, 17));
        let mut other = c.clone();
        other.seed = 8;
        assert_ne!(draw(&c, 17).seed, draw(&other, 17).seed);
    }

    #[test]
    fn draws_keep_the_families_ranges_weights_and_geometry() {
        let c = campaign();
        let draws: Vec<_> = (0..c.runs).map(|r| draw(&c, r)).collect();
        let share = |i: usize| draws.iter().filter(|d| d.family == i).count() as f64 / draws.len() as f64;
        // Weights 2 : 1 : 1; 4000 draws give each share within ±4σ (σ ≤ 0.008).
        assert!((share(0) - 0.5).abs() < 0.032 && (share(1) - 0.25).abs() < 0.028 && (share(2) - 0.25).abs() < 0.028);
        for d in &draws {
            assert!(d.seed < 1 << 63);
            let f = &c.families[d.family];
            assert_eq!(d.faults.len(), f.faults as usize);
            for fault in &d.faults {
                let m = fault.magnitude.unwrap();
                let [lo, hi] = if fault.kind == FaultKind::Bias { f.bias_mg.unwrap() } else { f.scale_ppm.unwrap() };
                assert!(m >= lo * (1.0 - 1e-6) && m <= hi * (1.0 + 1e-6), "{m} outside [{lo}, {hi}]");
                let [s0, s1] = f.start_s.unwrap();
                assert!(fault.start_s >= s0 - 1e-3 && fault.start_s <= s1 + 1e-3);
            }
            if f.faults == 2 {
                assert!(Geometry::Adjacent.holds(d.faults[0].sensor, d.faults[1].sensor), "{d:?}");
                assert_eq!(d.faults[0].start_s, d.faults[1].start_s, "a pair shares its onset");
            }
        }
        // Log-uniform: as many single biases below √(0.3·10) ≈ 1.73 mg as above.
        let biases: Vec<f64> = draws
            .iter()
            .filter(|d| d.family == 0)
            .flat_map(|d| &d.faults)
            .filter(|f| f.kind == FaultKind::Bias)
            .map(|f| f.magnitude.unwrap())
            .collect();
        let below = biases.iter().filter(|m| **m < (0.3f64 * 10.0).sqrt()).count() as f64 / biases.len() as f64;
        assert!((below - 0.5).abs() < 0.06, "{below} of {} below the geometric mean", biases.len());
        // Every sensor is drawn.
        assert!((1..=6).all(|s| draws.iter().any(|d| d.faults.first().is_some_and(|f| f.sensor == s))));
    }
}
