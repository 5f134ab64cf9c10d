//! `supervisor`: the entry point of hexad (DESIGN §6). Exit status: 0 done; 2 bad input
//! (the message names the file, the field and what is allowed); 1 the flight could not be
//! completed (the message says why).

use clap::{Parser, Subcommand, ValueEnum};
use icd::run::Pace;
use icd::scenario::{DEFAULT_SCENARIO, InputError, Scenario};
use std::path::PathBuf;
use std::process::ExitCode;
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

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum TransportArg {
    /// One process per stage over iceoryx2 (the flight configuration).
    Graph,
    /// The in-process reference pipeline (threads over crossbeam).
    Inproc,
}

#[derive(Subcommand)]
enum Command {
    /// Launch the graph, fly a scenario, print a summary, write report.json and report.md.
    Run {
        /// A scenario TOML file or the name of a built-in one.
        #[arg(default_value = DEFAULT_SCENARIO)]
        scenario: String,
        #[arg(long, value_enum, default_value = "fast")]
        pace: PaceArg,
        /// Where report.json and report.md go (default: a new folder under runs/).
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
    },
    /// Validate a scenario file and say what it would fly.
    Check { scenario: String },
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

fn default_out(name: &str) -> PathBuf {
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{t}-{name}"))
}

fn write_report(out: &std::path::Path, report: &Report) -> std::io::Result<()> {
    std::fs::create_dir_all(out)?;
    let json = serde_json::to_string_pretty(report).map_err(std::io::Error::other)?;
    std::fs::write(out.join("report.json"), json + "\n")?;
    std::fs::write(out.join("report.md"), report.markdown())
}

fn main() -> ExitCode {
    bus::init_tracing();
    let cli = Cli::parse();
    match cli.command {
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
        Command::Run { scenario, pace, out, seed, transport, quiet } => {
            let (s, dir) = match load(&scenario, seed) {
                Ok(x) => x,
                Err(e) => return bad_input(&e),
            };
            let pace = match pace {
                PaceArg::Fast => Pace::Fast,
                PaceArg::Realtime => Pace::Realtime,
            };
            let plan = match FlightPlan::new(s, dir.as_deref(), pace) {
                Ok(p) => p,
                Err(e) => return bad_input(&e),
            };
            let out = out.unwrap_or_else(|| default_out(&plan.run.scenario.name));
            bus::signals::install();
            let report = match transport {
                TransportArg::Inproc => supervisor::fly_inproc(&plan),
                TransportArg::Graph => {
                    let mut opts = GraphOptions::new(graph::default_bin_dir());
                    opts.log_dir = Some(out.join("logs"));
                    opts.progress = !quiet;
                    match graph::fly(&plan, &opts) {
                        Ok(r) => r,
                        Err(e) => {
                            eprintln!("error: flight {} not completed: {e}", plan.run.scenario.name);
                            return ExitCode::from(1);
                        }
                    }
                }
            };
            if let Err(e) = write_report(&out, &report) {
                eprintln!("error: {}: cannot write the report: {e}", out.display());
                return ExitCode::from(1);
            }
            print!("{}", report.summary());
            println!("  report: {}", out.join("report.json").display());
            ExitCode::SUCCESS
        }
    }
}
