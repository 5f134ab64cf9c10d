//! hexad-relay: one process of the bare iceoryx2 chain `supervisor bench` measures the
//! graph against (see `bench::chain`). `source` emits, `relay N` forwards; neither works on
//! the frames.

use bench::chain::{ChainSpec, run_relay, run_source};
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(about = "A process of the bare iceoryx2 relay chain (started by `supervisor bench`)")]
struct Cli {
    /// source, or relay
    role: String,
    /// The relay's place in the chain (1 ..= hops − 1).
    #[arg(default_value_t = 0)]
    index: usize,
    #[arg(long)]
    run_id: String,
    #[arg(long)]
    run_dir: PathBuf,
    #[arg(long)]
    hops: usize,
    #[arg(long)]
    frames: u64,
    #[arg(long)]
    rate_hz: u32,
    #[arg(long)]
    batch: usize,
}

fn main() -> ExitCode {
    bus::init_tracing();
    bus::signals::install();
    let cli = Cli::parse();
    let spec =
        ChainSpec { run_id: cli.run_id, run_dir: cli.run_dir, hops: cli.hops, frames: cli.frames, rate_hz: cli.rate_hz, batch: cli.batch };
    let outcome = match cli.role.as_str() {
        "source" => run_source(&spec).and_then(|stats| {
            let path = spec.source_stats_path();
            std::fs::write(&path, serde_json::to_string(&stats).map_err(|e| e.to_string())?)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            // Its ports stay until the sink has taken everything and stops the chain.
            while !bus::signals::terminated() {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            Ok(())
        }),
        "relay" if (1..spec.hops).contains(&cli.index) => run_relay(&spec, cli.index).map(|_| ()),
        other => Err(format!("role {other} {}: expected `source` or `relay N` with 1 <= N < hops ({})", cli.index, spec.hops)),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexad-relay: {e}");
            ExitCode::from(1)
        }
    }
}
