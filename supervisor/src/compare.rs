//! `supervisor compare` and `supervisor paper`: the same flight without in-flight
//! calibration (the classical scheme: both `[scheme]` switches off) and with it (the
//! proposed scheme: both on), in the paper's table form, beside the paper's own numbers.

use crate::report::Report;
use icd::scenario::{Scenario, Scheme};

/// One row of a paper table: apogee (km), perigee (km), inclination (deg).
pub type Row = [f64; 3];

/// A table of the paper: Trajectory / INS / INS−Traj, without and with calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperTable {
    pub without: [Row; 3],
    pub with: [Row; 3],
}

impl PaperTable {
    /// The paper's reduction of the apogee error.
    pub fn reduction(&self) -> f64 {
        self.without[2][0].abs() / self.with[2][0].abs()
    }
}

/// A case of DESIGN §5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperCase {
    pub id: &'static str,
    pub what: &'static str,
    pub scenario: &'static str,
    pub paper: Option<PaperTable>,
}

/// The paper's tables 1, 2, 3 and 5 (as printed) and its figure 4.
pub const CASES: [PaperCase; 6] = [
    PaperCase {
        id: "T1",
        what: "GTO, 10 mg bias on one sensor from T0 + 100 s",
        scenario: "gto-bias-10mg",
        paper: Some(PaperTable {
            without: [[34153.75, 165.12, 19.54], [36025.92, 170.66, 19.37], [1872.17, 5.54, -0.17]],
            with: [[35884.11, 172.85, 19.39], [36013.19, 170.61, 19.37], [129.08, -2.24, -0.02]],
        }),
    },
    PaperCase {
        id: "T2",
        what: "GTO, scale-factor error on one sensor (the paper does not give its size; 10 000 ppm here)",
        scenario: "t2-gto-scale-10000ppm",
        paper: Some(PaperTable {
            without: [[35261.80, 167.29, 19.38], [36010.83, 170.43, 19.37], [749.03, 3.14, -0.01]],
            with: [[35935.21, 170.35, 19.37], [35997.22, 170.53, 19.37], [62.01, 0.18, 0.0]],
        }),
    },
    PaperCase {
        id: "T2b",
        what: "GTO, 1000 ppm scale-factor error on one sensor (compared with the paper's table 2)",
        scenario: "t2-gto-scale-1000ppm",
        paper: Some(PaperTable {
            without: [[35261.80, 167.29, 19.38], [36010.83, 170.43, 19.37], [749.03, 3.14, -0.01]],
            with: [[35935.21, 170.35, 19.37], [35997.22, 170.53, 19.37], [62.01, 0.18, 0.0]],
        }),
    },
    PaperCase {
        id: "T3",
        what: "polar, 2 mg bias + 1000 ppm scale factor on one sensor from 100 s",
        scenario: "t3-polar-bias-scale",
        paper: Some(PaperTable {
            without: [[817.52, 815.24, 98.66], [828.24, 823.98, 98.71], [-10.72, 8.74, 0.05]],
            with: [[824.79, 820.05, 98.69], [822.50, 821.28, 98.72], [-2.29, 1.23, 0.03]],
        }),
    },
    PaperCase {
        id: "T5",
        what: "GTO, 250 µg bias on sensor 1 and 400 µg on the adjacent sensor 2 (weighted LSE)",
        scenario: "t5-gto-two-biases",
        paper: Some(PaperTable {
            without: [[35797.90, 170.67, 19.37], [35948.25, 171.18, 19.37], [150.35, 0.51, 0.0]],
            with: [[35983.69, 170.76, 19.37], [35994.54, 170.60, 19.37], [10.85, -0.16, 0.0]],
        }),
    },
    PaperCase {
        id: "F4",
        what: "3 Hz sine on a test stand, 3 mg bias from 100 s (the paper's figure 4)",
        scenario: "sine-bias-3mg",
        paper: None,
    },
];

/// The same scenario under both schemes.
pub fn pair(s: &Scenario) -> (Scenario, Scenario) {
    let mut without = s.clone();
    without.scheme = Scheme::CLASSICAL;
    let mut with = s.clone();
    with.scheme = Scheme::PROPOSED;
    (without, with)
}

#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub without: Report,
    pub with: Report,
}

fn rows(r: &Report) -> Option<[Row; 3]> {
    let i = r.injection.as_ref()?;
    Some([
        [i.truth.apogee_km, i.truth.perigee_km, i.truth.inclination_deg],
        [i.ins.apogee_km, i.ins.perigee_km, i.ins.inclination_deg],
        [i.error.apogee_km, i.error.perigee_km, i.error.inclination_deg],
    ])
}

fn fmt_row(name: &str, r: &Row) -> String {
    format!("  {name:<11}{:>11.2} {:>10.2} {:>9.3}", r[0], r[1], r[2])
}

impl Comparison {
    /// How many times smaller the apogee error is with in-flight calibration.
    pub fn reduction(&self) -> Option<f64> {
        let (a, b) = (rows(&self.without)?, rows(&self.with)?);
        Some(a[2][0].abs() / b[2][0].abs().max(1e-9))
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({ "without": self.without, "with": self.with })
    }

    /// The paper's table form, ours beside the paper's when given.
    pub fn table(&self, paper: Option<&PaperTable>) -> String {
        let mut s = String::new();
        let (Some(ours_without), Some(ours_with)) = (rows(&self.without), rows(&self.with)) else {
            return self.stand_table();
        };
        s += "                         ours                      |            paper\n";
        s += "             Apogee(km) Perigee(km) Incl(deg)      |  Apogee(km) Perigee(km) Incl(deg)\n";
        let names = ["Trajectory", "INS", "INS-Traj"];
        for (title, ours, theirs) in [
            ("Without in-flight calibration", ours_without, paper.map(|p| p.without)),
            ("With in-flight calibration", ours_with, paper.map(|p| p.with)),
        ] {
            s += &format!("{title}\n");
            for k in 0..3 {
                let right = theirs.map(|t| format!("{:>12.2} {:>10.2} {:>9.3}", t[k][0], t[k][1], t[k][2])).unwrap_or_default();
                s += &format!("{}      |{}\n", fmt_row(names[k], &ours[k]), right);
            }
        }
        if let Some(r) = self.reduction() {
            s += &format!("  apogee error reduction: ours {r:.1}×");
            if let Some(p) = paper {
                s += &format!(", paper {:.1}×", p.reduction());
            }
            s += "\n";
        }
        s
    }

    /// For a test stand (no orbit): the calibration of the faulty sensors.
    fn stand_table(&self) -> String {
        let mut s = String::from("  no orbit on a test stand: coefficient estimates instead\n");
        for x in self.with.sensors.iter().filter(|x| x.c0_true_mps2.is_some_and(|c| c != 0.0) || x.c0_est_mps2 != 0.0) {
            let truth = crate::report::or_dash(x.c0_true_mps2.map(|c| format!("{:.4}", c / icd::MG_MPS2)));
            s += &format!("  sensor {}: c0 true {truth} mg, estimated {:.4} mg at the end", x.id, x.c0_est_mps2 / icd::MG_MPS2);
            if let Some(first) = self.with.coefficient_updates.iter().find(|u| u.sensors.contains(&x.id)) {
                let i = x.id as usize - 1;
                s += &format!("; first estimate {:.4} mg, decided at T0 + {:.2} s", first.c0_mps2[i] / icd::MG_MPS2, first.decided_t_s);
            }
            s += "\n";
        }
        s += &format!("  final navigation error: without {}, with {}\n", self.without.final_error_text(), self.with.final_error_text());
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_case_names_a_builtin_scenario() {
        for c in CASES {
            assert!(icd::scenario::BUILTIN.iter().any(|(n, _)| *n == c.scenario), "{}", c.id);
        }
    }

    #[test]
    fn the_paper_claims_a_14_5_fold_reduction_in_table_1() {
        assert!((CASES[0].paper.unwrap().reduction() - 14.5).abs() < 0.05);
    }

    #[test]
    fn pair_switches_both_scheme_settings() {
        let (s, _) = Scenario::load("gto-nominal").unwrap();
        let (a, b) = pair(&s);
        assert_eq!((a.scheme, b.scheme), (Scheme::CLASSICAL, Scheme::PROPOSED));
    }
}
