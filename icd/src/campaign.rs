//! The campaign file (DESIGN §10): how many runs, from which scenario, and the families of
//! faults they are drawn from. Parsed strictly (`input`): every error names the file, the
//! field path and what is allowed.
//!
//! ```toml
//! name = "mc-example"
//! runs = 1000
//! seed = 7
//! scenario = "gto-nominal"
//! [[family]]
//! name = "single"
//! weight = 2.0
//! faults = 1
//! kinds = ["bias", "scale"]
//! bias_mg = [0.3, 10.0]
//! scale_ppm = [300.0, 10000.0]
//! start_s = [60.0, 600.0]
//! ```

use crate::input::{InputError, TableKinds};
use crate::scenario::FaultKind;
use serde::{Deserialize, Serialize};

/// Where the second fault of a pair sits, by the azimuths of the hexad (0°, 60°, … 300°).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Geometry {
    /// 60° apart: their parity directions are the most alike (cos −2/3 here).
    #[serde(rename = "adjacent")]
    Adjacent,
    #[serde(rename = "120")]
    Apart120,
    #[serde(rename = "opposite")]
    Opposite,
    #[serde(rename = "any")]
    Any,
}

impl Geometry {
    pub fn name(self) -> &'static str {
        match self {
            Geometry::Adjacent => "adjacent",
            Geometry::Apart120 => "120",
            Geometry::Opposite => "opposite",
            Geometry::Any => "any",
        }
    }

    /// Whether sensors `a` and `b` (1..6, distinct) sit as this geometry says.
    pub fn holds(self, a: u32, b: u32) -> bool {
        let steps = (a as i32 - b as i32).rem_euclid(6);
        let apart = steps.min(6 - steps);
        match self {
            Geometry::Adjacent => apart == 1,
            Geometry::Apart120 => apart == 2,
            Geometry::Opposite => apart == 3,
            Geometry::Any => apart != 0,
        }
    }
}

/// `[[family]]`: one kind of run, drawn by weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Family {
    pub name: String,
    #[serde(default = "one")]
    pub weight: f64,
    /// 0 (fault-free), 1, or 2 simultaneous faults.
    pub faults: u32,
    /// Drawn uniformly for each fault.
    #[serde(default)]
    pub kinds: Vec<FaultKind>,
    /// Bias magnitudes (mg), drawn log-uniformly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias_mg: Option<[f64; 2]>,
    /// Scale-factor errors (ppm), drawn log-uniformly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale_ppm: Option<[f64; 2]>,
    /// Onset (s), drawn uniformly; both faults of a pair share it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_s: Option<[f64; 2]>,
    /// For two faults: where the second sits from the first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometry: Option<Geometry>,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    pub name: String,
    pub runs: u32,
    /// Run r's seed and draws derive from (seed, r) alone: shard-independent.
    pub seed: u64,
    /// What every run starts from: a built-in scenario name or a path (relative to the
    /// campaign file).
    pub scenario: String,
    #[serde(rename = "family")]
    pub families: Vec<Family>,
}

/// The most runs one campaign may ask for (a shard flies a part of them).
pub const MAX_RUNS: u32 = 10_000_000;

impl CampaignFile {
    pub const TABLES: TableKinds = TableKinds { tables: &[], arrays: &["family"] };

    /// Parses and validates a campaign text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<CampaignFile, Vec<InputError>> {
        let c: CampaignFile = crate::input::from_toml(text, origin, Self::TABLES).map_err(|e| vec![e])?;
        let errors = c.validate(origin);
        if errors.is_empty() { Ok(c) } else { Err(errors) }
    }

    pub fn load(path: &std::path::Path) -> Result<CampaignFile, Vec<InputError>> {
        let text = crate::input::read_file(path, "campaign file").map_err(|e| vec![e])?;
        CampaignFile::parse(&text, &path.display().to_string())
    }

    /// Every problem of the campaign, each naming its field. (The base scenario itself is
    /// checked when it is loaded, with its own file named.)
    pub fn validate(&self, origin: &str) -> Vec<InputError> {
        let mut errs = Vec::new();
        let mut bad = |field: String, msg: String| errs.push(InputError::new(origin, field, msg));
        let name_ok = crate::input::is_valid_name;
        if !name_ok(&self.name) {
            bad("name".into(), format!("{:?}: {}", self.name, crate::input::VALID_NAME));
        }
        if !(1..=MAX_RUNS).contains(&self.runs) {
            bad("runs".into(), format!("{}: want 1..={MAX_RUNS}", self.runs));
        }
        if self.scenario.trim().is_empty() {
            bad("scenario".into(), "empty: want a built-in scenario name or a path".into());
        }
        if self.families.is_empty() {
            bad("family".into(), "none: want at least one [[family]]".into());
        }
        for (i, f) in self.families.iter().enumerate() {
            let at = |k: &str| format!("family[{}].{k}", i + 1);
            if !name_ok(&f.name) {
                bad(at("name"), format!("{:?}: {}", f.name, crate::input::VALID_NAME));
            } else if self.families[..i].iter().any(|g| g.name == f.name) {
                bad(at("name"), format!("{:?}: given twice: a family's name is its key in the summary", f.name));
            }
            if !(f.weight.is_finite() && f.weight > 0.0 && f.weight <= 1e6) {
                bad(at("weight"), format!("{}: want a weight in (0, 1e6]", f.weight));
            }
            if f.faults > 2 {
                bad(at("faults"), format!("{}: want 0 (fault-free), 1 or 2", f.faults));
            }
            let faulty = f.faults > 0;
            if faulty && f.kinds.is_empty() {
                bad(at("kinds"), "missing: want one or more of \"bias\", \"scale\"".into());
            }
            if !faulty && (!f.kinds.is_empty() || f.bias_mg.is_some() || f.scale_ppm.is_some() || f.start_s.is_some()) {
                bad(at("faults"), "0: a fault-free family takes no kinds, magnitudes or onset".into());
            }
            for (k, kind) in f.kinds.iter().enumerate() {
                if !matches!(kind, FaultKind::Bias | FaultKind::Scale) {
                    bad(
                        format!("family[{}].kinds[{}]", i + 1, k + 1),
                        format!("{:?}: want \"bias\" or \"scale\" (a campaign draws their magnitudes)", kind.name()),
                    );
                }
            }
            for (key, range, needed, max) in [
                ("bias_mg", f.bias_mg, f.kinds.contains(&FaultKind::Bias), 1_000.0),
                ("scale_ppm", f.scale_ppm, f.kinds.contains(&FaultKind::Scale), 100_000.0),
            ] {
                match range {
                    None if needed => bad(at(key), "missing: want [lo, hi] for the kind it draws".into()),
                    Some(_) if !needed => bad(at(key), "given, but no kind of the family uses it".into()),
                    Some([lo, hi]) if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= max) => {
                        bad(at(key), format!("[{lo}, {hi}]: want 0 < lo ≤ hi ≤ {max} (drawn log-uniformly)"))
                    }
                    _ => {}
                }
            }
            match f.start_s {
                None if faulty => bad(at("start_s"), "missing: want [lo, hi] (s), the onset drawn uniformly".into()),
                Some([lo, hi]) if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo <= hi) => {
                    bad(at("start_s"), format!("[{lo}, {hi}]: want 0 ≤ lo ≤ hi (s)"))
                }
                _ => {}
            }
            match (f.faults, f.geometry) {
                (2, None) => bad(at("geometry"), "missing: want \"adjacent\", \"120\", \"opposite\" or \"any\" for a pair".into()),
                (0 | 1, Some(_)) => bad(at("geometry"), "only for a family of two faults".into()),
                _ => {}
            }
        }
        errs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "name = \"mc\"\nruns = 10\nseed = 7\nscenario = \"gto-nominal\"\n\
        [[family]]\nname = \"single\"\nweight = 2.0\nfaults = 1\nkinds = [\"bias\", \"scale\"]\nbias_mg = [0.3, 10.0]\nscale_ppm = [300.0, 10000.0]\nstart_s = [60.0, 600.0]\n\
        [[family]]\nname = \"pair\"\nfaults = 2\ngeometry = \"120\"\nkinds = [\"bias\"]\nbias_mg = [0.2, 0.5]\nstart_s = [100.0, 100.0]\n\
        [[family]]\nname = \"none\"\nfaults = 0\n";

    #[test]
    fn the_design_example_parses() {
        let c = CampaignFile::parse(GOOD, "c.toml").unwrap();
        assert_eq!((c.runs, c.families.len(), c.families[1].weight), (10, 3, 1.0));
        assert_eq!(c.families[1].geometry, Some(Geometry::Apart120));
    }

    #[test]
    fn every_kind_of_error_names_the_field_path() {
        for (what, text, field) in [
            ("unknown key", GOOD.replace("seed = 7", "sede = 7"), "sede"),
            ("wrong type", GOOD.replace("runs = 10", "runs = \"many\""), "runs"),
            ("out of range", GOOD.replace("runs = 10", "runs = 0"), "runs"),
            ("missing key", GOOD.replace("seed = 7\n", ""), "seed"),
            ("duplicate key", GOOD.replace("weight = 2.0", "weight = 2.0\nweight = 3.0"), "family[1].weight"),
            ("NaN", GOOD.replace("weight = 2.0", "weight = nan"), "family[1].weight"),
            ("wrong table kind", GOOD.replace("[[family]]\nname = \"single\"", "[family]\nname = \"single\""), "family"),
            ("a range upside down", GOOD.replace("bias_mg = [0.3, 10.0]", "bias_mg = [10.0, 0.3]"), "family[1].bias_mg"),
            ("a kind it cannot draw", GOOD.replace("kinds = [\"bias\", \"scale\"]", "kinds = [\"bias\", \"stuck\"]"), "family[1].kinds[2]"),
            ("a pair without geometry", GOOD.replace("geometry = \"120\"\n", ""), "family[2].geometry"),
            ("an unknown geometry", GOOD.replace("\"120\"", "\"90\""), "family[2].geometry"),
            ("three faults", GOOD.replace("faults = 2", "faults = 3"), "family[2].faults"),
            ("a bias family without its sizes", GOOD.replace("bias_mg = [0.2, 0.5]\n", ""), "family[2].bias_mg"),
            (
                "sizes no kind uses",
                GOOD.replace("bias_mg = [0.2, 0.5]\n", "bias_mg = [0.2, 0.5]\nscale_ppm = [1.0, 2.0]\n"),
                "family[2].scale_ppm",
            ),
            ("a weight of zero", GOOD.replace("weight = 2.0", "weight = 0.0"), "family[1].weight"),
            ("a weight past 1e6", GOOD.replace("weight = 2.0", "weight = 2e6"), "family[1].weight"),
            ("kinds on a fault-free family", GOOD.replace("faults = 0\n", "faults = 0\nkinds = [\"bias\"]\n"), "family[3].faults"),
            (
                "scale sizes on a fault-free family",
                GOOD.replace("faults = 0\n", "faults = 0\nscale_ppm = [1.0, 2.0]\n"),
                "family[3].faults",
            ),
            ("sizes on a fault-free family", GOOD.replace("faults = 0\n", "faults = 0\nbias_mg = [1.0, 2.0]\n"), "family[3].faults"),
            ("an onset on a fault-free family", GOOD.replace("faults = 0\n", "faults = 0\nstart_s = [1.0, 2.0]\n"), "family[3].faults"),
            ("an onset before lift-off", GOOD.replace("start_s = [100.0, 100.0]", "start_s = [-5.0, 100.0]"), "family[2].start_s"),
            ("an onset range upside down", GOOD.replace("start_s = [100.0, 100.0]", "start_s = [100.0, 50.0]"), "family[2].start_s"),
            ("a faulty family without its onset", GOOD.replace("start_s = [100.0, 100.0]\n", ""), "family[2].start_s"),
        ] {
            let e = CampaignFile::parse(&text, "c.toml").expect_err(what);
            assert_eq!((e[0].file.as_str(), e[0].field.as_str()), ("c.toml", field), "{what}: {}", e[0]);
        }
    }

    /// Every limit at its edge and just past it, each alone (a full cargo-mutants pass over
    /// icd moved several unseen: the tests above take values far outside): at the edge the
    /// file is taken, past it refused naming that field and no other.
    #[test]
    fn every_limit_holds_at_its_edge_and_refuses_past_it() {
        use crate::input::edge_checks::{assert_edges, fields_refused};
        // `from`, the good file's text, replaced by each value's.
        let edges = |field: &str, from: &str, ok: &[&str], bad: &[&str]| {
            assert_edges(field, |v| fields_refused(CampaignFile::parse(&GOOD.replacen(from, v, 1), "c.toml")), ok, bad);
        };
        edges("runs", "runs = 10", &["runs = 1", "runs = 10000000"], &["runs = 0", "runs = 10000001"]);
        let w = "weight = 2.0";
        edges("family[1].weight", w, &["weight = 1e-9", "weight = 1e6"], &["weight = 0.0", "weight = 1.000001e6", "weight = inf"]);
        edges("family[2].faults", "faults = 2", &[], &["faults = 3"]);
        // Magnitudes: 0 < lo ≤ hi ≤ the kind's largest (1000 mg, 100 000 ppm).
        let b = "bias_mg = [0.3, 10.0]";
        edges(
            "family[1].bias_mg",
            b,
            &["bias_mg = [1e-9, 1.0]", "bias_mg = [1.0, 1.0]", "bias_mg = [1.0, 1000.0]"],
            &["bias_mg = [0.0, 1.0]", "bias_mg = [1.0, 0.9]", "bias_mg = [1.0, 1000.001]", "bias_mg = [1.0, inf]", "bias_mg = [nan, 1.0]"],
        );
        let p = "scale_ppm = [300.0, 10000.0]";
        edges("family[1].scale_ppm", p, &["scale_ppm = [1.0, 100000.0]"], &["scale_ppm = [1.0, 100000.1]", "scale_ppm = [-1.0, 1.0]"]);
        // The onset: 0 ≤ lo ≤ hi.
        let o = "start_s = [60.0, 600.0]";
        edges(
            "family[1].start_s",
            o,
            &["start_s = [0.0, 0.0]", "start_s = [5.0, 5.0]"],
            &["start_s = [-1e-9, 0.0]", "start_s = [5.0, 4.9]", "start_s = [0.0, inf]"],
        );
        // A geometry only for a pair, on a single or a fault-free family alike.
        let single = "faults = 1\n";
        edges("family[1].geometry", single, &[], &["faults = 1\ngeometry = \"adjacent\"\n"]);
        let none = "faults = 0\n";
        edges("family[3].geometry", none, &[], &["faults = 0\ngeometry = \"any\"\n"]);
    }

    #[test]
    fn geometries_follow_the_azimuths() {
        assert!(Geometry::Adjacent.holds(1, 2) && Geometry::Adjacent.holds(6, 1) && !Geometry::Adjacent.holds(1, 3));
        assert!(Geometry::Apart120.holds(1, 3) && Geometry::Apart120.holds(5, 1));
        assert!(Geometry::Opposite.holds(2, 5) && !Geometry::Opposite.holds(2, 4));
        assert!((1..=6).all(|a| (1..=6).filter(|&b| Geometry::Any.holds(a, b)).count() == 5));
        for g in [Geometry::Adjacent, Geometry::Apart120] {
            assert!((1..=6).all(|a| (1..=6).filter(|&b| g.holds(a, b)).count() == 2), "{g:?}");
        }
        assert!((1..=6).all(|a| (1..=6).filter(|&b| Geometry::Opposite.holds(a, b)).count() == 1));
        // The names are the file's own words (runs.jsonl and summary.json carry them).
        let names: Vec<_> = [Geometry::Adjacent, Geometry::Apart120, Geometry::Opposite, Geometry::Any].map(Geometry::name).into();
        assert_eq!(names, ["adjacent", "120", "opposite", "any"]);
    }
}
