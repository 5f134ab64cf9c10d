//! The ground commands of the `supervisor` binary (compare, drills, bench, campaigns,
//! replay): built only with the `ground` feature, apart from what flies (DESIGN §1).

use super::*;
use supervisor::compare::{self, Comparison};

/// Flies a scenario under both schemes. A flight that ends early is reported in
/// `<out>/report-<scenario>-<side>.json` before the command gives up (exit 1).
pub(crate) fn compare(s: &Scenario, dir: Option<&std::path::Path>, c: &Common, out: &std::path::Path) -> Result<Comparison, ExitCode> {
    let mut pairs = compare_each(&[(s.clone(), dir.map(|d| d.to_path_buf()))], c, out)?;
    Ok(pairs.pop().expect("one pair"))
}

/// Flies each scenario under both schemes, the comparisons in the scenarios' order. In
/// lockstep a flight is one thread that shares nothing, so the flights go a core each at a
/// time (`supervisor paper`'s twelve in half the wall time); through the graph or the
/// in-process pipeline a flight spreads over every core itself, so they go one after the
/// other, and the first that ends early ends the command.
pub(crate) fn compare_each(
    scenarios: &[(Scenario, Option<PathBuf>)],
    c: &Common,
    out: &std::path::Path,
) -> Result<Vec<Comparison>, ExitCode> {
    let mut flights: Vec<(String, &'static str, FlightPlan)> = Vec::new();
    for (s, dir) in scenarios {
        if s.source.kind == icd::source::SourceKind::Udp {
            eprintln!("error: {}: source.kind = \"udp\": compare flies the scenario twice, and live packets come once", s.name);
            return Err(ExitCode::from(2));
        }
        let (without, with) = compare::pair(s);
        for (side, scn) in [("without", without), ("with", with)] {
            flights.push((s.name.clone(), side, FlightPlan::new(scn, dir.as_deref(), c.pace()).map_err(|e| bad_input(&e))?));
        }
    }
    let fly_one = |(name, side, plan): &(String, &'static str, FlightPlan)| {
        let (report, error) = fly(plan, c.transport, out.join("logs").join(format!("{name}-{side}")), c.quiet, None, None);
        match error {
            None => Ok(report),
            Some(e) => {
                eprintln!("error: {e}");
                let path = out.join(format!("report-{name}-{side}.json"));
                if write_json(&path, &serde_json::to_value(&report).unwrap_or_default()).is_ok() {
                    eprintln!("  what flew: {}", path.display());
                }
                Err(ExitCode::from(1))
            }
        }
    };
    let reports: Vec<Report> = if matches!(c.transport, TransportArg::Lockstep) {
        supervisor::parallel::map_on_every_core(&flights, fly_one).into_iter().collect::<Result<_, _>>()?
    } else {
        flights.iter().map(fly_one).collect::<Result<_, _>>()?
    };
    let mut reports = reports.into_iter();
    let mut pairs = Vec::new();
    while let (Some(without), Some(with)) = (reports.next(), reports.next()) {
        pairs.push(Comparison { without, with });
    }
    Ok(pairs)
}

/// Coefficient plots of a calibrated flight: a line per file written, or why none was.
pub(crate) fn plots(with: &Report, out: &std::path::Path, stem: &str) -> Vec<String> {
    match supervisor::plot::coefficient_plots(with, out, stem) {
        Ok(files) => files.iter().map(|f| format!("plot: {}", f.display())).collect(),
        Err(e) => {
            tracing::warn!("{e}");
            vec![format!("no plot: {e}")]
        }
    }
}

pub(crate) fn drill_command(names: &[String], list: bool, out: Option<PathBuf>, pace: Pace) -> ExitCode {
    use supervisor::drill::{self, Drill, DrillKind};
    let catalogue = drill::catalogue();
    if list {
        for d in &catalogue {
            println!("{}", d.name);
        }
        return ExitCode::SUCCESS;
    }
    // Named drills, then scenario files as drills of their own.
    let mut chosen: Vec<Drill> = Vec::new();
    let mut custom: Vec<(String, Scenario)> = Vec::new();
    for n in names {
        if let Some(d) = catalogue.iter().find(|d| &d.name == n) {
            chosen.push(d.clone());
        } else if n.ends_with(".toml") || std::path::Path::new(n).exists() {
            match Scenario::load(n) {
                Ok((s, _)) => custom.push((n.clone(), s)),
                Err(e) => return bad_input(&e),
            }
        } else {
            eprintln!("error: {n}: not a drill (supervisor drill --list names them) nor a scenario file");
            return ExitCode::from(2);
        }
    }
    if names.is_empty() {
        chosen = catalogue;
    }
    let out = match prepare_out(out.unwrap_or_else(|| default_out("drills"))) {
        Ok(o) => o,
        Err(code) => return code,
    };
    bus::signals::install();
    let opts = {
        let mut o = GraphOptions::new(graph::default_bin_dir());
        o.log_dir = Some(out.join("logs"));
        o
    };
    let needs_base = chosen.iter().any(|d| matches!(d.kind, DrillKind::Process { .. } | DrillKind::KeepsDying { .. }));
    let undisturbed = if needs_base {
        let plan = match Scenario::parse(&drill::undisturbed_scenario(), "drill").and_then(|s| FlightPlan::new(s, None, Pace::Fast)) {
            Ok(p) => p,
            Err(e) => return bad_input(&e),
        };
        match graph::fly(&plan, &opts) {
            Ok(r) => r.injection.as_ref().map_or(f64::NAN, |i| i.error.apogee_km),
            Err(e) => {
                eprintln!("error: the undisturbed flight failed: {e}");
                return ExitCode::from(1);
            }
        }
    } else {
        f64::NAN
    };
    let mut verdicts = Vec::new();
    for d in &chosen {
        if bus::signals::terminated() {
            break;
        }
        let v = drill::run(d, &opts, undisturbed);
        println!("{} {:<34} {}", if v.passed { "PASS" } else { "FAIL" }, v.name, v.summary);
        verdicts.push(v);
    }
    for (file, s) in custom {
        let v = drill::run_scenario(&file, s, pace, &opts);
        println!("{} {:<34} {}", if v.passed { "PASS" } else { "FAIL" }, v.name, v.summary);
        verdicts.push(v);
    }
    let passed = verdicts.iter().filter(|v| v.passed).count();
    println!("\n{passed} of {} drills passed", verdicts.len());
    for v in verdicts.iter().filter(|v| !v.passed) {
        println!("  failed: {}", v.name);
    }
    let json = serde_json::Value::Array(verdicts.iter().map(|v| v.json()).collect());
    if let Err(code) = write_json(&out.join("drills.json"), &json) {
        return code;
    }
    println!("  drills: {}", out.join("drills.json").display());
    if passed == verdicts.len() && !bus::signals::terminated() { ExitCode::SUCCESS } else { ExitCode::from(1) }
}

pub(crate) fn bench_command(out: Option<PathBuf>, quick: bool) -> ExitCode {
    use supervisor::benchmark::{self, BenchOptions};
    let out = match prepare_out(out.unwrap_or_else(|| default_out("bench"))) {
        Ok(o) => o,
        Err(code) => return code,
    };
    bus::signals::install();
    let bin_dir = graph::default_bin_dir();
    let opts = if quick { BenchOptions::quick(bin_dir) } else { BenchOptions::full(bin_dir) };
    let report = match benchmark::run(&opts, |what| eprintln!("bench: {what}")) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: the benchmark could not be completed: {e}");
            return ExitCode::from(1);
        }
    };
    print!("{}", benchmark::render(&report));
    let json = match serde_json::to_value(&report) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("error: bench.json: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(code) = write_json(&out.join("bench.json"), &json) {
        return code;
    }
    println!("  bench: {}", out.join("bench.json").display());
    ExitCode::SUCCESS
}

pub(crate) fn campaign_command(
    merge: Option<CampaignCommand>,
    file: Option<PathBuf>,
    out: Option<PathBuf>,
    shard: Option<String>,
    jobs: Option<usize>,
    run: Option<u32>,
    quiet: bool,
) -> ExitCode {
    use supervisor::campaign::command::{self, Failure};
    bus::signals::install();
    let result = match (merge, file) {
        (Some(CampaignCommand::Merge { dirs, out }), _) => match prepare_out(out.unwrap_or_else(|| default_out("campaign-merged"))) {
            Ok(out) => command::merge(&dirs, &out),
            Err(code) => return code,
        },
        (None, Some(file)) => {
            let stem = file.file_stem().map_or("campaign".into(), |s| s.to_string_lossy().to_string());
            match prepare_out(out.unwrap_or_else(|| default_out(&format!("campaign-{stem}")))) {
                Ok(out) => command::run(&command::Options { file, out, shard, jobs, run, quiet }),
                Err(code) => return code,
            }
        }
        (None, None) => Err(Failure::BadInput(vec!["supervisor campaign: want a campaign FILE.toml, or `merge DIR… --out DIR`".into()])),
    };
    match result {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(Failure::BadInput(errors)) => {
            for e in errors {
                eprintln!("error: {e}");
            }
            ExitCode::from(2)
        }
        Err(Failure::NotFlown(why)) => {
            eprintln!("error: {why}");
            ExitCode::from(1)
        }
    }
}

pub(crate) fn write_json(path: &std::path::Path, value: &serde_json::Value) -> Result<(), ExitCode> {
    let write = || -> std::io::Result<()> {
        std::fs::create_dir_all(path.parent().unwrap_or(std::path::Path::new(".")))?;
        std::fs::write(path, serde_json::to_string_pretty(value).map_err(std::io::Error::other)? + "\n")
    };
    write().map_err(|e| {
        eprintln!("error: {}: cannot write: {e}", path.display());
        ExitCode::from(1)
    })
}

pub(crate) fn replay_command(file: &std::path::Path, from: FromArg, calibrator: CalibratorArg, out: Option<PathBuf>) -> ExitCode {
    use lockstep::replay::{Calibration, From};
    let out = match prepare_out(out.unwrap_or_else(|| supervisor::replay::default_out(file))) {
        Ok(o) => o,
        Err(code) => return code,
    };
    let from = match from {
        FromArg::Raw => From::Raw,
        FromArg::Comp => From::Comp,
        FromArg::Est => From::Est,
    };
    let calibration = if calibrator == CalibratorArg::Rerun { Calibration::Rerun } else { Calibration::Recorded };
    let report = match supervisor::replay::replay(file, from, calibration, Some(&out)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if let Err(e) = write_report(&out, &report) {
        eprintln!("error: {}: cannot write the report: {e}", out.display());
        return ExitCode::from(1);
    }
    println!("replay of {}: {} frames navigated, nav_digest {}", file.display(), report.frames.navigated, report.nav_digest);
    println!("  report: {}", out.join("report.json").display());
    println!("  log: {} (/hexad/… recorded, /replay/… replayed)", out.join("replay.mcap").display());
    match report.first_difference.flatten() {
        None => {
            println!("  every replayed stream is the recorded one, bit for bit");
            ExitCode::SUCCESS
        }
        Some(d) => {
            eprintln!("error: the replay differs from the flight: /hexad/{} at seq {} ({})", d.stream, d.seq, d.detail);
            ExitCode::from(1)
        }
    }
}
