//! What `--record` costs (issue 15 point 2): the fast-pace flight of the throughput rows
//! flown again with the flight log written, its wall time against theirs; and the 1 kHz
//! realtime flight with the log, its p50 against the quiet 1 kHz row's. Both beside each
//! other in one run of the benchmark, on the same machine state.

use super::{BenchOptions, Placement, fly_graph_with, median, plan};
use crate::report::{Percentiles, Report};
use icd::run::Pace;
use serde::Serialize;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Recording {
    /// Wall time of each fast-pace flight with `--record` (s), and of the same flights
    /// without (the throughput rows').
    pub fast_wall_s_runs: Vec<f64>,
    pub fast_plain_wall_s_runs: Vec<f64>,
    /// Median with over median without.
    pub fast_over_plain: f64,
    /// The log of the median flight: bytes and messages.
    pub log_bytes: u64,
    pub log_messages: u64,
    pub rate_hz: u32,
    pub realtime_s: f64,
    pub realtime_us: Percentiles,
    /// The 1 kHz unpinned row's, without the log.
    pub realtime_plain_us: Percentiles,
    pub realtime_p50_over_plain: f64,
    pub realtime_deadline_misses: u64,
    pub realtime_frames_lost: u64,
}

/// Where the logs go while measured: the runs folder (a tmpfs or local disk, as the
/// flights' own files), removed after each flight.
fn log_path() -> std::path::PathBuf {
    crate::plan::runs_root().join(format!("bench-{}.mcap", crate::plan::new_run_id()))
}

fn recorded(plan: &crate::plan::FlightPlan, opts: &BenchOptions) -> Result<(Report, u64, u64), String> {
    let path = log_path();
    let r = fly_graph_with(plan, opts, Placement::Unpinned, Some(path.clone()));
    let size = std::fs::metadata(&path).map_or(0, |m| m.len());
    let messages = flight_log::FlightLog::open(&path).map_or(0, |l| l.info().channels.iter().map(|c| c.messages).sum());
    let _ = std::fs::remove_file(&path);
    Ok((r?, size, messages))
}

pub fn measure(
    opts: &BenchOptions,
    fast: &crate::plan::FlightPlan,
    plain_fast: &[Report],
    plain_1khz: Option<&Percentiles>,
    progress: &mut impl FnMut(&str),
) -> Result<Option<Recording>, String> {
    let Some(plain_1khz) = plain_1khz else { return Ok(None) };
    let mut runs = Vec::new();
    for i in 0..opts.repeats {
        progress(&format!("recording: fast pace with --record, run {} of {}", i + 1, opts.repeats));
        runs.push(recorded(fast, opts)?);
    }
    let walls: Vec<f64> = runs.iter().map(|(r, _, _)| r.wall_s).collect();
    let m = median(&walls);
    let (_, log_bytes, log_messages) = runs.iter().find(|(r, _, _)| r.wall_s == m).cloned().unwrap_or_else(|| runs[0].clone());
    let plain: Vec<f64> = plain_fast.iter().map(|r| r.wall_s).collect();
    let rate_hz = 1000;
    progress(&format!("recording: realtime {rate_hz} Hz with --record, {} s", opts.cpu_run_s));
    let text = format!("name = \"bench-record\"\nprofile = \"gto\"\nduration_s = {}\nrate_hz = {rate_hz}\n", opts.cpu_run_s);
    let (rt, _, _) = recorded(&plan(&text, Pace::Realtime)?, opts)?;
    Ok(Some(Recording {
        fast_over_plain: m / median(&plain).max(1e-9),
        fast_wall_s_runs: walls,
        fast_plain_wall_s_runs: plain,
        log_bytes,
        log_messages,
        rate_hz,
        realtime_s: opts.cpu_run_s,
        realtime_p50_over_plain: rt.latency_us.p50 / plain_1khz.p50.max(1e-9),
        realtime_deadline_misses: rt.deadline_misses,
        realtime_frames_lost: rt.frames.emitted - rt.frames.navigated,
        realtime_us: rt.latency_us,
        realtime_plain_us: *plain_1khz,
    }))
}
