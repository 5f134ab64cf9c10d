//! `supervisor`: the entry point of hexad (DESIGN §6). Exit status: 0 done; 2 bad input
//! (the message names the file, the field and what is allowed); 1 the flight could not be
//! completed (the message says why).

use clap::{Parser, Subcommand, ValueEnum};
use icd::run::Pace;
use icd::scenario::{DEFAULT_SCENARIO, InputError, Scenario};
use std::path::PathBuf;
use std::process::ExitCode;
#[cfg(feature = "ground")]
mod ground_cli;
#[cfg(feature = "ground")]
use ground_cli::*;
#[cfg(feature = "ground")]
use supervisor::compare::CASES;
use supervisor::graph::{self, GraphOptions};
use supervisor::plan::FlightPlan;
use supervisor::report::Report;

#[derive(Parser)]
#[command(name = "supervisor", version, about = "hexad: fault-tolerant inertial navigation as a graph of processes over iceoryx2")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum PaceArg {
    Fast,
    Realtime,
}

/// The real-time profile (DESIGN §12).
#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum RtArg {
    Off,
    BestEffort,
    Strict,
}

impl From<RtArg> for icd::rt::RtProfile {
    fn from(r: RtArg) -> Self {
        match r {
            RtArg::Off => icd::rt::RtProfile::Off,
            RtArg::BestEffort => icd::rt::RtProfile::BestEffort,
            RtArg::Strict => icd::rt::RtProfile::Strict,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum TransportArg {
    /// One process per stage over iceoryx2 (the flight configuration).
    Graph,
    /// The in-process reference pipeline (threads over crossbeam).
    Inproc,
    /// The stages called in sequence on one thread (what a campaign flies).
    Lockstep,
}

#[cfg(feature = "ground")]
#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum FromArg {
    Raw,
    Comp,
    Est,
}

#[cfg(feature = "ground")]
#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum CalibratorArg {
    Rerun,
    Recorded,
}

#[cfg(feature = "ground")]
#[derive(Subcommand)]
enum LogCommand {
    /// Channels, message counts, time span and gaps of a flight log; a log whose flight
    /// was killed is read up to its last whole chunk, and said to be unfinished.
    Info { file: PathBuf },
    /// The raw sensor outputs of a flight log as CSV (the header of DESIGN §11's log
    /// source), to stdout or --out: what `[source] kind = "log"` reads back bit for bit.
    Csv {
        file: PathBuf,
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum Command {
    /// Launch the graph, fly a scenario, print a summary, write report.json and report.md.
    Run {
        /// A scenario TOML file or the name of a built-in one.
        #[arg(default_value = DEFAULT_SCENARIO)]
        scenario: String,
        #[command(flatten)]
        common: Common,
        /// Real-time profile of the graph (realtime pace): SCHED_FIFO priority and cores per
        /// stage, memory locked before any port exists. `strict` exits 2 naming what it cannot
        /// have; `best-effort` warns and flies on.
        #[arg(long, value_enum, default_value = "off")]
        rt: RtArg,
        /// Keep the flight in progress here: started again with the same command line (as a
        /// service manager's Restart= does), the supervisor takes the flight over from its
        /// stages, which fly on without it (DESIGN §12).
        #[arg(long, value_name = "DIR")]
        state: Option<PathBuf>,
        /// With --state: how long the stages fly on without a supervisor before they stop
        /// and clean up.
        #[arg(long, value_name = "SECONDS", default_value_t = 5.0)]
        supervisor_grace_s: f64,
        /// Record every stream of the flight to OUT/flight.mcap (MCAP: opens in Foxglove,
        /// Lichtblick, PlotJuggler; `supervisor log info` tells what it holds).
        #[arg(long)]
        record: bool,
    },
    #[cfg(feature = "ground")]
    /// Re-fly a flight log (`run --record`) through the stages downstream of one of its
    /// streams, in lockstep, and compare every frame with the recorded one: report.json
    /// (`replay_of`, `first_difference`) and replay.mcap (/hexad/… recorded, /replay/…
    /// replayed) in --out. Exit 1 when the replay differs.
    Replay {
        /// The flight log.
        file: PathBuf,
        /// The recorded stream fed in: the stages after it are re-flown.
        #[arg(long, value_enum, default_value = "raw")]
        from: FromArg,
        /// The calibrator re-run (its updates fed back as in flight) or its recorded
        /// messages used.
        #[arg(long, value_enum, default_value = "rerun")]
        calibrator: CalibratorArg,
        /// Where report.json and replay.mcap go (default: `replay/` beside the log).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    #[cfg(feature = "ground")]
    /// Flight logs (the flight.mcap of `run --record`).
    Log {
        #[command(subcommand)]
        command: LogCommand,
    },
    #[cfg(feature = "ground")]
    /// Live terminal monitor of a running graph: stages, sensors, navigation, latest events,
    /// from the supervisor's status telemetry (read-only: it never slows or blocks a stream).
    /// q or Ctrl-C detaches.
    Top {
        /// A run id (a folder under HEXAD_RUNS_DIR, /tmp/hexad by default) or a run folder;
        /// none: the one flight running.
        run: Option<String>,
    },
    #[cfg(feature = "ground")]
    /// Fly a scenario twice — classical scheme, then proposed — and print the paper-style
    /// table; writes compare.json = {"without": report, "with": report}.
    Compare {
        #[arg(default_value = DEFAULT_SCENARIO)]
        scenario: String,
        #[command(flatten)]
        common: Common,
    },
    #[cfg(feature = "ground")]
    /// Every case of the paper (tables 1, 2, 3, 5 and figure 4), ours beside the paper's
    /// numbers; writes paper.md and compare-<case>.json for each.
    Paper {
        #[command(flatten)]
        common: Common,
    },
    #[cfg(feature = "ground")]
    /// Fault-injection drills: the built-in catalogue (all, or the ones named), or your own
    /// drill scenarios (TOML files with [[process_fault]]); a verdict with evidence per
    /// drill, a summary table, drills.json. Exit 0 only if every drill passed.
    Drill {
        /// Drill names (see --list) or scenario files; none: the whole catalogue.
        drills: Vec<String>,
        /// List the built-in drills and exit.
        #[arg(long)]
        list: bool,
        /// Where drills.json goes (default: a new folder under runs/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Pace of the drills given as scenario files (the catalogue's own are fixed).
        #[arg(long, value_enum, default_value_t = PaceArg::Fast)]
        pace: PaceArg,
    },
    #[cfg(feature = "ground")]
    /// Latency and throughput of the graph against the in-process pipeline and the bare
    /// iceoryx2 chain; a table and bench.json.
    Bench {
        /// Where bench.json goes (default: a new folder under runs/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// A short pass over every figure (seconds, not minutes).
        #[arg(long)]
        quick: bool,
    },
    /// Validate a scenario file and say what it would fly.
    Check { scenario: String },
    #[cfg(feature = "ground")]
    /// Monte Carlo campaign (DESIGN §10): runs drawn from FILE, each flown without, with and
    /// as a fault-free twin; runs.jsonl, summary.json/.md, plots, timing.json. Or `merge` the
    /// folders of its shards.
    #[command(args_conflicts_with_subcommands = true)]
    Campaign {
        #[command(subcommand)]
        merge: Option<CampaignCommand>,
        /// The campaign file (TOML).
        file: Option<PathBuf>,
        /// Where the outputs go (default: a new folder under runs/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Fly only the runs r with r mod N = I (default: from SLURM_ARRAY_TASK_ID /
        /// SLURM_ARRAY_TASK_COUNT or JOB_COMPLETION_INDEX / HEXAD_SHARDS when set).
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Flights in parallel (default: one per core).
        #[arg(long)]
        jobs: Option<usize>,
        /// Fly run R alone: its comparison, and its scenario as a file.
        #[arg(long, value_name = "R")]
        run: Option<u32>,
        /// No progress.
        #[arg(long)]
        quiet: bool,
    },
}

#[cfg(feature = "ground")]
#[derive(Subcommand)]
enum CampaignCommand {
    /// Join the shards of one campaign: every run once; runs.jsonl and summary.json as the
    /// unsharded campaign's, byte for byte.
    Merge {
        dirs: Vec<PathBuf>,
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(clap::Args)]
struct Common {
    #[arg(long, value_enum, default_value = "fast")]
    pace: PaceArg,
    /// Where the output files go (default: a new folder under runs/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Overrides the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    #[arg(long, value_enum, default_value = "graph")]
    transport: TransportArg,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

impl From<PaceArg> for Pace {
    fn from(p: PaceArg) -> Pace {
        match p {
            PaceArg::Fast => Pace::Fast,
            PaceArg::Realtime => Pace::Realtime,
        }
    }
}

impl Common {
    fn pace(&self) -> Pace {
        self.pace.into()
    }
}

/// Flies a plan by the chosen transport; stage logs go to `log_dir`; with `state` (the
/// process graph only) a supervisor started again can take the flight over. A flight that
/// ended early still gives its report (what flew, `completed: false`), with the reason.
fn fly(
    plan: &FlightPlan,
    transport: TransportArg,
    log_dir: PathBuf,
    quiet: bool,
    state: Option<supervisor::snapshot::StateDir>,
    record: Option<PathBuf>,
) -> (Report, Option<String>) {
    match transport {
        TransportArg::Inproc => (supervisor::fly_inproc(plan), None),
        TransportArg::Lockstep => (supervisor::fly_lockstep(plan), None),
        TransportArg::Graph => {
            let mut opts = GraphOptions::new(graph::default_bin_dir());
            opts.log_dir = Some(log_dir);
            opts.progress = !quiet;
            opts.state = state;
            opts.record = record;
            let (report, error) = graph::fly_to_end(plan, &opts);
            (report, error.map(|e| format!("flight {} not completed: {e}", plan.run.scenario.name)))
        }
    }
}

/// `--state DIR`: made if need be; bad input (exit 2) if it cannot be, if the grace is not
/// a positive number of seconds, or if the flight does not go through the process graph.
fn state_dir(dir: PathBuf, grace_s: f64, common: &Common) -> Result<supervisor::snapshot::StateDir, ExitCode> {
    let bad = |m: String| {
        eprintln!("error: {m}");
        ExitCode::from(2)
    };
    if !(grace_s.is_finite() && grace_s > 0.0) {
        return Err(bad(format!("--supervisor-grace-s {grace_s}: must be a positive number of seconds")));
    }
    if !matches!(common.transport, TransportArg::Graph) {
        return Err(bad("--state: only a flight of the process graph outlives its supervisor (--transport graph)".into()));
    }
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return Err(bad(format!("--state {}: cannot be made: {e}", dir.display())));
    }
    Ok(supervisor::snapshot::StateDir { dir })
}

/// The real-time profile of a graph flight: checked (exit 2 for what `strict` cannot have,
/// a warning under `best-effort`), the supervisor on its own core, the stages told in
/// run.json what to apply to themselves.
fn apply_rt(plan: &mut FlightPlan, rt: icd::rt::RtProfile, common: &Common) -> Result<(), ExitCode> {
    use icd::rt::RtProfile;
    if rt == RtProfile::Off {
        return Ok(());
    }
    if common.pace() != Pace::Realtime || common.transport != TransportArg::Graph {
        eprintln!(
            "error: --rt {}: needs --pace realtime and the process graph (a SCHED_FIFO stage spinning in fast pace would hold its core)",
            rt.name()
        );
        return Err(ExitCode::from(2));
    }
    let missing = supervisor::target::missing_for_strict();
    if !missing.is_empty() {
        if rt == RtProfile::Strict {
            for m in &missing {
                eprintln!("error: --rt strict: cannot have {m}");
            }
            return Err(ExitCode::from(2));
        }
        for m in &missing {
            eprintln!("warning: --rt best-effort: without {m}");
        }
    }
    let cores = bus::rt::usable_cores();
    let own = icd::rt::placement(icd::stage::Stage::Supervisor, &cores).cpus;
    if let Err(e) = bus::rt::set_cpus(&own) {
        if rt == RtProfile::Strict {
            eprintln!("error: --rt strict: cannot have {e}");
            return Err(ExitCode::from(2));
        }
        eprintln!("warning: --rt best-effort: without {e}");
    }
    plan.run.rt = rt;
    plan.run.cores = cores;
    Ok(())
}

fn bad_input(errors: &[InputError]) -> ExitCode {
    for e in errors {
        eprintln!("error: {e}");
    }
    ExitCode::from(2)
}

fn load(scenario: &str, seed: Option<u64>) -> Result<(Scenario, Option<PathBuf>), Vec<InputError>> {
    let (mut s, dir) = Scenario::load(scenario)?;
    if let Some(seed) = seed {
        s.seed = seed;
    }
    Ok((s, dir))
}

/// The output folder, created before anything flies: one that cannot be made or written
/// to is bad input (exit 2), not a flight that failed.
fn prepare_out(out: PathBuf) -> Result<PathBuf, ExitCode> {
    let probe = out.join(".hexad-write-probe");
    let made = std::fs::create_dir_all(&out).and_then(|()| std::fs::write(&probe, b"")).and_then(|()| std::fs::remove_file(&probe));
    match made {
        Ok(()) => Ok(out),
        Err(e) => {
            eprintln!("error: --out {}: cannot create or write to it ({e}): want a folder you may write in", out.display());
            Err(ExitCode::from(2))
        }
    }
}

fn default_out(name: &str) -> PathBuf {
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{t}-{name}"))
}

fn write_report(out: &std::path::Path, report: &Report) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    std::fs::write(out.join("report.json"), report.json_text())?;
    std::fs::write(out.join("report.md"), report.markdown())
}

fn main() -> ExitCode {
    bus::init_tracing();
    let cli = Cli::parse();
    match cli.command {
        #[cfg(feature = "ground")]
        Command::Compare { scenario, common } => {
            let (s, dir) = match load(&scenario, common.seed) {
                Ok(x) => x,
                Err(e) => return bad_input(&e),
            };
            let out = match prepare_out(common.out.clone().unwrap_or_else(|| default_out(&format!("compare-{}", s.name)))) {
                Ok(o) => o,
                Err(code) => return code,
            };
            bus::signals::install();
            let cmp = match compare(&s, dir.as_deref(), &common, &out) {
                Ok(c) => c,
                Err(code) => return code,
            };
            let paper = CASES.iter().find(|c| c.scenario == s.name).and_then(|c| c.paper);
            println!("{} ({} pace, seed {})", s.name, common.pace().name(), s.seed);
            print!("{}", cmp.table(paper.as_ref()));
            if let Err(code) = write_json(&out.join("compare.json"), &cmp.json()) {
                return code;
            }
            println!("  compare: {}", out.join("compare.json").display());
            for line in plots(&cmp.with, &out, &format!("coeff-{}", s.name)) {
                println!("  {line}");
            }
            ExitCode::SUCCESS
        }
        #[cfg(feature = "ground")]
        Command::Paper { common } => {
            let out = match prepare_out(common.out.clone().unwrap_or_else(|| default_out("paper"))) {
                Ok(o) => o,
                Err(code) => return code,
            };
            bus::signals::install();
            let mut md = String::from(
                "# hexad against the paper\n\nEach case flown twice, without in-flight calibration (classical scheme) and with it (proposed scheme), same seed. Our trajectories are not the paper's: compare the shape — how much in-flight calibration reduces the error.\n\n",
            );
            let mut scenarios = Vec::new();
            for case in CASES {
                match load(case.scenario, common.seed) {
                    Ok(x) => scenarios.push(x),
                    Err(e) => return bad_input(&e),
                }
            }
            let comparisons = match compare_each(&scenarios, &common, &out) {
                Ok(c) => c,
                Err(code) => return code,
            };
            for (case, cmp) in CASES.iter().zip(comparisons) {
                let table = cmp.table(case.paper.as_ref());
                println!("{} — {} ({})", case.id, case.what, case.scenario);
                print!("{table}");
                md += &format!("## {} — {}\n\nScenario `{}`.\n\n```\n{table}```\n\n", case.id, case.what, case.scenario);
                for line in plots(&cmp.with, &out, &format!("coeff-{}", case.id)) {
                    println!("  {line}");
                    md += &match line.strip_prefix("plot: ") {
                        Some(p) => {
                            let file = std::path::Path::new(p).file_name().map_or(p.into(), |f| f.to_string_lossy());
                            format!("![estimated vs true coefficients]({file})\n\n")
                        }
                        None => format!("{line}\n\n"),
                    };
                }
                if let Err(code) = write_json(&out.join(format!("compare-{}.json", case.id)), &cmp.json()) {
                    return code;
                }
            }
            if let Err(e) = std::fs::write(out.join("paper.md"), md) {
                eprintln!("error: {}: {e}", out.display());
                return ExitCode::from(1);
            }
            println!("  paper: {}", out.join("paper.md").display());
            ExitCode::SUCCESS
        }
        #[cfg(feature = "ground")]
        Command::Drill { drills, list, out, pace } => drill_command(&drills, list, out, pace.into()),
        #[cfg(feature = "ground")]
        Command::Campaign { merge, file, out, shard, jobs, run, quiet } => campaign_command(merge, file, out, shard, jobs, run, quiet),
        #[cfg(feature = "ground")]
        Command::Bench { out, quick } => bench_command(out, quick),
        Command::Check { scenario } => match load(&scenario, None) {
            Ok((s, dir)) => match FlightPlan::new(s, dir.as_deref(), Pace::Fast) {
                Ok(plan) => {
                    print!("{scenario}: valid\n{}", plan.run.scenario.describe());
                    for n in &plan.notes {
                        println!("  note: {n}");
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => bad_input(&e),
            },
            Err(e) => bad_input(&e),
        },
        #[cfg(feature = "ground")]
        Command::Replay { file, from, calibrator, out } => replay_command(&file, from, calibrator, out),
        #[cfg(feature = "ground")]
        Command::Log { command: LogCommand::Info { file } } => match flight_log::FlightLog::open(&file) {
            Ok(log) => {
                print!("{}", log.info().text(&file));
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        #[cfg(feature = "ground")]
        Command::Top { run } => match supervisor::top::pick(&supervisor::plan::runs_root(), run.as_deref()) {
            Ok(run) => match supervisor::top::run(run) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::FAILURE
                }
            },
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        #[cfg(feature = "ground")]
        Command::Log { command: LogCommand::Csv { file, out } } => match supervisor::log_export::raw_csv(&file, out.as_deref()) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        Command::Run { scenario, common, rt, state, supervisor_grace_s, record } => {
            let (s, dir) = match load(&scenario, common.seed) {
                Ok(x) => x,
                Err(e) => return bad_input(&e),
            };
            let mut plan = match FlightPlan::new(s, dir.as_deref(), common.pace()) {
                Ok(p) => p,
                Err(e) => return bad_input(&e),
            };
            if let Err(code) = apply_rt(&mut plan, rt.into(), &common) {
                return code;
            }
            let state = match state.map(|dir| state_dir(dir, supervisor_grace_s, &common)).transpose() {
                Ok(s) => s,
                Err(code) => return code,
            };
            if state.is_some() {
                plan.run.supervisor_grace_s = Some(supervisor_grace_s);
            }
            let out = match prepare_out(common.out.clone().unwrap_or_else(|| default_out(&plan.run.scenario.name))) {
                Ok(o) => o,
                Err(code) => return code,
            };
            bus::signals::install();
            if plan.is_live() && common.transport != TransportArg::Graph {
                eprintln!("error: {scenario}: source.kind = \"udp\": live packets feed the process graph only (--transport graph)");
                return ExitCode::from(2);
            }
            if record && common.transport != TransportArg::Graph {
                eprintln!("error: --record: records the streams of the process graph (--transport graph)");
                return ExitCode::from(2);
            }
            let record = record.then(|| out.join("flight.mcap"));
            let (report, error) = fly(&plan, common.transport, out.join("logs"), common.quiet, state, record.clone());
            // Every flight writes its report, also one that ended early.
            if let Err(e) = write_report(&out, &report) {
                eprintln!("error: {}: cannot write the report: {e}", out.display());
                return ExitCode::from(1);
            }
            if let Some(e) = error {
                eprintln!("error: {e}");
                eprintln!("  report of what flew: {}", out.join("report.json").display());
                return ExitCode::from(1);
            }
            print!("{}", report.summary());
            println!("  report: {}", out.join("report.json").display());
            if let Some(path) = record {
                println!("  flight log: {}", path.display());
            }
            ExitCode::SUCCESS
        }
    }
}
