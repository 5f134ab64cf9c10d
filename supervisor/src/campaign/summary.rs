//! summary.json (DESIGN §10, `schemas/campaign-summary.schema.json`) and summary.md, made
//! from the runs' records and the campaign's `Info` alone: a merged campaign's summary is
//! the unsharded one's, byte for byte.

use super::Info;
use super::fly::RunRecord;
use super::stats::{self, Rate, Spread};
use icd::scenario::FaultKind;
use serde::Serialize;
use std::collections::BTreeMap;

#[derive(Debug, Clone, Serialize)]
pub struct ApogeeErrors {
    /// |INS − truth| apogee at injection (km), classical scheme.
    pub without: Spread,
    /// … proposed scheme.
    pub with: Spread,
    /// |with − fault-free twin| (km): what the proposed scheme left of the fault.
    pub with_minus_fault_free: Spread,
    /// |fault-free twin| (km): the floor the run's own sensors set.
    pub fault_free: Spread,
}

/// Runs whose attribution named other sensors than the faulty ones.
#[derive(Debug, Clone, Serialize, PartialEq, Eq, PartialOrd, Ord)]
pub struct Confusion {
    pub truth: Vec<u32>,
    pub attributed: Vec<u32>,
    pub runs: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct FamilySummary {
    pub runs: u64,
    pub apogee_error_km: ApogeeErrors,
    /// |with| > |without| + 1 km.
    pub harm_fraction: Rate,
    /// |with| ≤ |fault-free| + 2 km.
    pub at_floor_fraction: Rate,
    /// The most the proposed scheme made a run worse than the classical one (km; ≤ 0: never).
    pub worst_harm_km: f64,
    /// Runs whose corrections went to exactly the faulty sensors (fault-free: to none).
    pub attributed_right: Rate,
    pub confused: Vec<Confusion>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Theoretical {
    pub measured: f64,
    pub theory: f64,
    pub ci95: [f64; 2],
    pub successes: u64,
    pub trials: u64,
}

impl Theoretical {
    fn of(rate: Rate, theory: f64) -> Theoretical {
        Theoretical { measured: rate.measured, theory, ci95: rate.ci95, successes: rate.successes, trials: rate.trials }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct FalseAlarms {
    /// Of every parity test of the fault-free twins, against the threshold's P_FA.
    pub per_test: Theoretical,
    /// Fault-free twins with at least one alarm, against 1 − (1 − P_FA)^tests.
    pub per_flight: Theoretical,
}

/// Missed detections of single biases of one size band, per parity test of the classical
/// flights after the onset, against the noncentral χ²(3).
#[derive(Debug, Clone, Serialize)]
pub struct MissRow {
    pub bias_mg: [f64; 2],
    pub runs: u64,
    pub measured: f64,
    pub theory: f64,
    pub ci95: [f64; 2],
    pub tests: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct WrongIsolation {
    /// Single faults whose correction went to a healthy sensor.
    pub measured: f64,
    /// The mean over those runs of the pairwise GLT bound at each run's fault strength.
    pub bound: f64,
    pub ci95: [f64; 2],
    pub runs: u64,
    pub wrong: u64,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct Latency {
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
    pub runs: u64,
}

impl Latency {
    fn of(values: Vec<f64>) -> Latency {
        let s = Spread::of(values.iter().copied());
        Latency { p50: s.p50, p95: s.p95, max: s.max, runs: values.len() as u64 }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Worst {
    pub run: u32,
    pub family: String,
    pub without_apogee_km: f64,
    pub with_apogee_km: f64,
    pub fault_free_apogee_km: f64,
    pub faults: Vec<icd::scenario::SensorFault>,
    pub attributed: Vec<u32>,
    pub rerun: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub schema: String,
    pub name: String,
    pub runs: u64,
    pub families: BTreeMap<String, FamilySummary>,
    pub false_alarm: FalseAlarms,
    pub missed_detection: Vec<MissRow>,
    pub wrong_isolation: WrongIsolation,
    /// From the onset to the proposed flight's first detection (faulty runs that had one).
    pub detection_latency_s: Latency,
    /// From the onset to the first correction of a faulty sensor in effect.
    pub isolation_latency_s: Latency,
    /// The runs the proposed scheme left furthest from their fault-free twins.
    pub worst: Vec<Worst>,
}

pub const SCHEMA: &str = "hexad.campaign.v1";
/// Worst runs listed.
pub const WORST: usize = 10;
/// Size bands of the missed-detection rows (log-spaced over the biases flown).
pub const MISS_BANDS: usize = 8;

fn family_summary(runs: &[&RunRecord]) -> FamilySummary {
    let n = runs.len() as u64;
    let count = |f: &dyn Fn(&RunRecord) -> bool| runs.iter().filter(|r| f(r)).count() as u64;
    let mut confused: BTreeMap<(Vec<u32>, Vec<u32>), u64> = BTreeMap::new();
    for r in runs {
        let mut truth: Vec<u32> = r.faults.iter().map(|f| f.sensor).collect();
        truth.sort();
        if r.attributed != truth {
            *confused.entry((truth, r.attributed.clone())).or_default() += 1;
        }
    }
    FamilySummary {
        runs: n,
        apogee_error_km: ApogeeErrors {
            without: Spread::of(runs.iter().map(|r| r.without_apogee_km.abs())),
            with: Spread::of(runs.iter().map(|r| r.with_apogee_km.abs())),
            with_minus_fault_free: Spread::of(runs.iter().map(|r| (r.with_apogee_km - r.fault_free_apogee_km).abs())),
            fault_free: Spread::of(runs.iter().map(|r| r.fault_free_apogee_km.abs())),
        },
        harm_fraction: Rate::of(count(&|r| r.harm), n),
        at_floor_fraction: Rate::of(count(&|r| r.at_floor), n),
        worst_harm_km: runs.iter().map(|r| r.with_apogee_km.abs() - r.without_apogee_km.abs()).reduce(f64::max).unwrap_or(0.0),
        attributed_right: Rate::of(n - confused.values().sum::<u64>(), n),
        confused: confused.into_iter().map(|((truth, attributed), runs)| Confusion { truth, attributed, runs }).collect(),
    }
}

/// The single bias of a run, if that is what it flew (mg).
fn single_bias_mg(r: &RunRecord) -> Option<f64> {
    match r.faults.as_slice() {
        [f] if f.kind == FaultKind::Bias => f.magnitude,
        _ => None,
    }
}

fn missed_detection(info: &Info, runs: &[RunRecord]) -> Vec<MissRow> {
    let biased: Vec<(&RunRecord, f64)> =
        runs.iter().filter_map(|r| single_bias_mg(r).map(|b| (r, b))).filter(|(r, _)| r.onset_tests > 0).collect();
    let Some(lo) = biased.iter().map(|(_, b)| *b).reduce(f64::min) else { return Vec::new() };
    let hi = biased.iter().map(|(_, b)| *b).fold(lo, f64::max);
    let edge = |k: usize| if lo == hi { lo } else { lo * (hi / lo).powf(k as f64 / MISS_BANDS as f64) };
    (0..MISS_BANDS)
        .filter_map(|k| {
            let (a, b) = (edge(k), edge(k + 1));
            let band: Vec<&(&RunRecord, f64)> =
                biased.iter().filter(|(_, m)| *m >= a && (*m < b || (k == MISS_BANDS - 1 && *m <= b))).collect();
            if band.is_empty() {
                return None;
            }
            let tests: u64 = band.iter().map(|(r, _)| r.onset_tests).sum();
            let missed: u64 = band.iter().map(|(r, _)| r.onset_tests - r.onset_detections).sum();
            let theory = band
                .iter()
                .map(|(r, m)| {
                    r.onset_tests as f64
                        * stats::missed_detection_probability(m * icd::MG_MPS2, info.sigma_mps2, info.false_alarm_probability)
                })
                .sum::<f64>()
                / tests as f64;
            let rate = Rate::of(missed, tests);
            Some(MissRow { bias_mg: [a, b], runs: band.len() as u64, measured: rate.measured, theory, ci95: rate.ci95, tests })
        })
        .collect()
}

/// The summary of a campaign's runs (sorted by run).
pub fn summarize(info: &Info, runs: &[RunRecord]) -> Summary {
    let mut families = BTreeMap::new();
    for f in &info.file.families {
        let of: Vec<&RunRecord> = runs.iter().filter(|r| r.family == f.name).collect();
        families.insert(f.name.clone(), family_summary(&of));
    }
    let p_fa = info.false_alarm_probability;
    let tests: u64 = runs.iter().map(|r| r.tests).sum();
    let alarms: u64 = runs.iter().map(|r| r.false_alarms).sum();
    let mean_tests = if runs.is_empty() { 0.0 } else { tests as f64 / runs.len() as f64 };
    let flights_alarmed = runs.iter().filter(|r| r.false_alarms > 0).count() as u64;
    let singles: Vec<&RunRecord> = runs.iter().filter(|r| r.faults.len() == 1).collect();
    let wrong = singles.iter().filter(|r| r.attributed.iter().any(|s| *s != r.faults[0].sensor)).count() as u64;
    let bound = if singles.is_empty() { 0.0 } else { singles.iter().filter_map(|r| r.glt_bound).sum::<f64>() / singles.len() as f64 };
    let wrong_rate = Rate::of(wrong, singles.len() as u64);
    let mut by_harm: Vec<&RunRecord> = runs.iter().filter(|r| !r.faults.is_empty()).collect();
    by_harm.sort_by(|a, b| {
        let d = |r: &RunRecord| (r.with_apogee_km - r.fault_free_apogee_km).abs();
        d(b).total_cmp(&d(a)).then(a.run.cmp(&b.run))
    });
    Summary {
        schema: SCHEMA.into(),
        name: info.file.name.clone(),
        runs: runs.len() as u64,
        families,
        false_alarm: FalseAlarms {
            per_test: Theoretical::of(Rate::of(alarms, tests), p_fa),
            per_flight: Theoretical::of(Rate::of(flights_alarmed, runs.len() as u64), 1.0 - (1.0 - p_fa).powf(mean_tests)),
        },
        missed_detection: missed_detection(info, runs),
        wrong_isolation: WrongIsolation { measured: wrong_rate.measured, bound, ci95: wrong_rate.ci95, runs: singles.len() as u64, wrong },
        detection_latency_s: Latency::of(runs.iter().filter_map(|r| r.detection_latency_s).collect()),
        isolation_latency_s: Latency::of(runs.iter().filter_map(|r| r.isolation_latency_s).collect()),
        worst: by_harm
            .into_iter()
            .take(WORST)
            .map(|r| Worst {
                run: r.run,
                family: r.family.clone(),
                without_apogee_km: r.without_apogee_km,
                with_apogee_km: r.with_apogee_km,
                fault_free_apogee_km: r.fault_free_apogee_km,
                faults: r.faults.clone(),
                attributed: r.attributed.clone(),
                rerun: r.rerun.clone(),
            })
            .collect(),
    }
}

fn pct(r: &Rate) -> String {
    format!("{:.1} % [{:.1}, {:.1}]", r.measured * 100.0, r.ci95[0] * 100.0, r.ci95[1] * 100.0)
}

fn faults_text(faults: &[icd::scenario::SensorFault]) -> String {
    if faults.is_empty() {
        return "none".into();
    }
    faults
        .iter()
        .map(|f| {
            format!(
                "{} {} {} from {} s",
                f.sensor,
                f.kind.name(),
                f.magnitude.map_or(String::new(), |m| format!("{m} {}", f.kind.unit().unwrap_or(""))),
                f.start_s
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// summary.md: the summary's tables and the plots, each figure beside its theory.
pub fn markdown(info: &Info, s: &Summary, plot_notes: &[String]) -> String {
    let mut md = format!(
        "# Campaign {}\n\n{} runs from `{}` (seed {}), each flown three times from one seed: classical (without), proposed (with), and the proposed scheme's fault-free twin. Fractions with their 95 % Clopper–Pearson interval.\n\n",
        s.name, s.runs, info.scenario, info.file.seed
    );
    md += "## Apogee error at injection (km)\n\n| family | runs | without p50 / p95 / p99 / max | with p50 / p95 / p99 / max | with − fault-free p50 / p95 / max | fault-free p50 / max | harm (> without + 1 km) | worst harm (km) | at floor (≤ fault-free + 2 km) | corrected the right sensors |\n|---|---:|---|---|---|---|---|---:|---|---|\n";
    for (name, f) in &s.families {
        let a = &f.apogee_error_km;
        let sp = |x: &Spread| format!("{:.2} / {:.2} / {:.2} / {:.2}", x.p50, x.p95, x.p99, x.max);
        md += &format!(
            "| {name} | {} | {} | {} | {:.2} / {:.2} / {:.2} | {:.2} / {:.2} | {} | {:.2} | {} | {} |\n",
            f.runs,
            sp(&a.without),
            sp(&a.with),
            a.with_minus_fault_free.p50,
            a.with_minus_fault_free.p95,
            a.with_minus_fault_free.max,
            a.fault_free.p50,
            a.fault_free.max,
            pct(&f.harm_fraction),
            f.worst_harm_km,
            pct(&f.at_floor_fraction),
            pct(&f.attributed_right)
        );
    }
    for (name, f) in s.families.iter().filter(|(_, f)| !f.confused.is_empty()) {
        md += &format!("\nConfused in {name} (true sensors → corrected): ");
        md += &f.confused.iter().map(|c| format!("{:?} → {:?} ×{}", c.truth, c.attributed, c.runs)).collect::<Vec<_>>().join(", ");
        md += "\n";
    }
    let fa = &s.false_alarm;
    md += &format!(
        "\n## False alarms (fault-free twins)\n\n| | measured | 95 % interval | theory |\n|---|---:|---|---:|\n| per test | {:.3e} ({} of {}) | [{:.3e}, {:.3e}] | {:.3e} (the threshold's P_FA) |\n| per flight | {:.3} ({} of {}) | [{:.3}, {:.3}] | {:.3} (1 − (1 − P_FA)^tests) |\n",
        fa.per_test.measured,
        fa.per_test.successes,
        fa.per_test.trials,
        fa.per_test.ci95[0],
        fa.per_test.ci95[1],
        fa.per_test.theory,
        fa.per_flight.measured,
        fa.per_flight.successes,
        fa.per_flight.trials,
        fa.per_flight.ci95[0],
        fa.per_flight.ci95[1],
        fa.per_flight.theory
    );
    md += "\n## Missed detection per test, single biases (classical flights after the onset)\n\n| bias (mg) | runs | tests | measured | 95 % interval | theory (noncentral χ²(3), λ = b²(1 − P_ii)/σ²) |\n|---|---:|---:|---:|---|---:|\n";
    for r in &s.missed_detection {
        md += &format!(
            "| {:.2}–{:.2} | {} | {} | {:.4} | [{:.4}, {:.4}] | {:.4} |\n",
            r.bias_mg[0], r.bias_mg[1], r.runs, r.tests, r.measured, r.ci95[0], r.ci95[1], r.theory
        );
    }
    let w = &s.wrong_isolation;
    md += &format!(
        "\n## Wrong isolation of single faults\n\n{} of {} single-fault runs corrected a healthy sensor: {:.2} % [{:.2}, {:.2}]; the pairwise GLT bound at each run's strength in the calibrator's evidence window, averaged: {:.2e}.\n",
        w.wrong,
        w.runs,
        w.measured * 100.0,
        w.ci95[0] * 100.0,
        w.ci95[1] * 100.0,
        w.bound
    );
    let (d, i) = (&s.detection_latency_s, &s.isolation_latency_s);
    md += &format!(
        "\n## Latency from the onset (s)\n\n| | runs | p50 | p95 | max |\n|---|---:|---:|---:|---:|\n| detection | {} | {:.3} | {:.3} | {:.3} |\n| correction in effect | {} | {:.3} | {:.3} | {:.3} |\n",
        d.runs, d.p50, d.p95, d.max, i.runs, i.p50, i.p95, i.max
    );
    md += "\n## The runs left furthest from their fault-free twin\n\n| run | family | faults | without (km) | with (km) | fault-free (km) | corrected | fly it alone |\n|---:|---|---|---:|---:|---:|---|---|\n";
    for r in &s.worst {
        md += &format!(
            "| {} | {} | {} | {:.2} | {:.2} | {:.2} | {:?} | `{}` |\n",
            r.run,
            r.family,
            faults_text(&r.faults),
            r.without_apogee_km,
            r.with_apogee_km,
            r.fault_free_apogee_km,
            r.attributed,
            r.rerun
        );
    }
    md += "\n## Plots\n\n";
    for n in plot_notes {
        md += &match n.strip_prefix("plot: ") {
            Some(file) => format!("![{file}]({file})\n\n"),
            None => format!("{n}\n\n"),
        };
    }
    md
}
