//! `supervisor bench`: the graph measured against what bounds it, in one run on one
//! machine — (a) the full graph over iceoryx2, (b) the same stages in one process over
//! crossbeam (the algorithms alone), (c) the bare iceoryx2 chain of relays doing no work,
//! as many hops as the graph's path from the emitter to the navigator's output (the
//! transport alone). Figures are medians of repeats taken in the same run, and every
//! target is a ratio between two of them (the VM is shared and noisy).

mod bare;
mod interference;
mod recording;
mod table;

use crate::graph::{self, GraphOptions};
use crate::plan::FlightPlan;
use crate::report::{Percentiles, Report};
use bench::placement::{Placement, pin_current_thread};
use icd::run::Pace;
use icd::scenario::Scenario;
use icd::stage::Stage;
use serde::Serialize;
use std::path::PathBuf;

pub use bare::{BareRun, fly_bare};
pub use interference::Interference;
pub use recording::Recording;
pub use table::{machine, render};

/// Hops from the emitter to the navigator's output at the supervisor: raw, comp, est, nav.
pub const HOPS: usize = 4;

/// What to measure, and how long.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub bin_dir: PathBuf,
    /// Fast-pace flights per transport (the median is taken).
    pub repeats: usize,
    /// Flight time of the fast-pace flights (s); the default GTO ascent's by default.
    pub throughput_duration_s: Option<f64>,
    pub rates_hz: Vec<u32>,
    pub placements: Vec<Placement>,
    /// Wall (= flight) time of each realtime latency run (s).
    pub latency_s: f64,
    /// The 1 kHz unpinned run, whose CPU figures are compared, is this long (s): CPU time
    /// comes in clock ticks of 10 ms, so a short run reads too few of them.
    pub cpu_run_s: f64,
    /// The long realtime run at 10 kHz (s; 0: none).
    pub long_s: f64,
    /// Each 1 kHz flight of the interference rows (s; 0: none).
    pub interference_s: f64,
}

impl BenchOptions {
    /// The full benchmark (about two and a half minutes here).
    pub fn full(bin_dir: PathBuf) -> BenchOptions {
        BenchOptions {
            bin_dir,
            repeats: 3,
            throughput_duration_s: None,
            rates_hz: vec![400, 1000, 10_000],
            placements: Placement::ALL.to_vec(),
            latency_s: 3.0,
            cpu_run_s: 10.0,
            long_s: 60.0,
            interference_s: 3.0,
        }
    }

    /// A short pass over every figure (tests, a first look).
    pub fn quick(bin_dir: PathBuf) -> BenchOptions {
        BenchOptions {
            repeats: 1,
            throughput_duration_s: Some(120.0),
            // 100 samples at 400 Hz: a median and a p99 of one sample, a first look.
            latency_s: 0.25,
            cpu_run_s: 1.0,
            long_s: 1.0,
            interference_s: 0.5,
            ..BenchOptions::full(bin_dir)
        }
    }
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Throughput {
    pub graph: f64,
    pub inproc: f64,
    pub bare: f64,
    /// Frames emitted and not navigated (or not delivered, bare), over every fast run.
    pub dropped: u64,
    /// hexad additions: every repeat, and the ratios of the medians.
    pub graph_runs: Vec<f64>,
    pub inproc_runs: Vec<f64>,
    pub bare_runs: Vec<f64>,
    pub graph_over_inproc: f64,
    pub graph_over_bare: f64,
    pub frames: u64,
    /// CPU of each graph process over the median-fast flight, % of one core.
    pub graph_cpu_percent: Vec<(String, f64)>,
    pub inproc_cpu_percent: Vec<(String, f64)>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Latency {
    pub rate_hz: u32,
    pub placement: String,
    /// The graph's emitter: samples sent more than a period after they were due.
    pub deadline_misses: u64,
    pub graph_us: Percentiles,
    pub bare_us: Percentiles,
    /// hexad additions.
    pub bare_deadline_misses: u64,
    pub graph_over_bare_p50: f64,
    pub graph_over_bare_p99: f64,
    pub frames: u64,
    pub duration_s: f64,
    pub graph_frames_lost: u64,
    pub bare_frames_lost: u64,
    pub graph_emitter_late_max_us: f64,
    pub bare_emitter_late_max_us: f64,
    pub graph_cpu_total_percent: f64,
    pub bare_cpu_total_percent: f64,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Cpu {
    pub graph_total_at_1khz: f64,
    pub bare_total_at_1khz: f64,
    /// hexad additions: per process at 1 kHz unpinned, % of one core.
    pub graph_at_1khz: Vec<(String, f64)>,
    pub bare_at_1khz: Vec<(String, f64)>,
    pub graph_over_bare: f64,
}

/// The long realtime run: nothing may be lost.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LongRun {
    pub rate_hz: u32,
    pub duration_s: f64,
    pub placement: String,
    pub emitted: u64,
    pub navigated: u64,
    pub lost: u64,
    pub deadline_misses: u64,
    pub emitter_late_max_us: f64,
    pub latency_us: Percentiles,
}

/// One target of issue 5, as a ratio or a count measured in this run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Target {
    pub name: String,
    pub goal: String,
    pub measured: String,
    pub met: bool,
    /// What bounds it, with the figure that shows it (when not met).
    pub bound: Option<String>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BenchReport {
    pub schema: String,
    pub throughput_fps: Throughput,
    pub latency: Vec<Latency>,
    pub cpu_percent: Cpu,
    pub long_run: Option<LongRun>,
    /// hexad additions (issue 14): 1 kHz with a CPU hog on every core, `--rt off` against
    /// `--rt strict`, each beside the quiet flight; and why a profile was left out.
    pub interference: Vec<Interference>,
    pub interference_skipped: Vec<String>,
    /// hexad addition (issue 15): what `--record` costs in fast pace and at 1 kHz.
    pub recording: Option<Recording>,
    pub targets: Vec<Target>,
    pub machine: String,
    pub wall_s: f64,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() { 0.0 } else { s[s.len() / 2] }
}

fn plan(text: &str, pace: Pace) -> Result<FlightPlan, String> {
    let errors = |e: Vec<icd::scenario::InputError>| e.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; ");
    let s = Scenario::parse(text, "bench").map_err(errors)?;
    FlightPlan::new(s, None, pace).map_err(errors)
}

/// The graph's processes in chain order (emulator first, the supervisor last): where a
/// placement puts each. The calibrator sits beside the weigher it listens to.
fn graph_position(stage: Stage) -> usize {
    match stage {
        Stage::SensorEmulator => 0,
        Stage::Compensator => 1,
        Stage::FdiWeigher | Stage::Calibrator => 2,
        Stage::Navigator => 3,
        Stage::Supervisor => 4,
    }
}

/// Flies `plan` through the graph with `placement`; the supervisor's own thread is pinned
/// for the flight and freed after.
fn fly_graph(plan: &FlightPlan, opts: &BenchOptions, placement: Placement) -> Result<Report, String> {
    fly_graph_with(plan, opts, placement, None)
}

/// [`fly_graph`], with the flight log written to `record` when set.
fn fly_graph_with(plan: &FlightPlan, opts: &BenchOptions, placement: Placement, record: Option<PathBuf>) -> Result<Report, String> {
    let mut g = GraphOptions::new(opts.bin_dir.clone());
    g.record = record;
    g.cpu_of = Stage::GRAPH.iter().filter_map(|s| placement.cpu(graph_position(*s), HOPS + 1).map(|c| (*s, c))).collect();
    pin_current_thread(placement.cpu(graph_position(Stage::Supervisor), HOPS + 1)).map_err(|e| format!("pinning: {e}"))?;
    let r = graph::fly(plan, &g).map_err(|e| e.to_string());
    pin_current_thread(None).map_err(|e| format!("unpinning: {e}"))?;
    r
}

fn cpu_by_process(r: &Report) -> Vec<(String, f64)> {
    let mut v: Vec<(String, f64)> = r.processes.iter().map(|p| (p.name.clone(), p.cpu_percent)).collect();
    if r.transport.starts_with("process graph") {
        v.push(("supervisor".into(), r.supervisor_cpu_percent));
    }
    v
}

fn total(v: &[(String, f64)]) -> f64 {
    v.iter().map(|(_, c)| c).sum()
}

/// Runs the benchmark; `progress` hears what is being measured.
pub fn run(opts: &BenchOptions, mut progress: impl FnMut(&str)) -> Result<BenchReport, String> {
    let started = std::time::Instant::now();
    let duration = opts.throughput_duration_s.map_or(String::new(), |d| format!("duration_s = {d}\n"));
    let fast = plan(&format!("name = \"bench-throughput\"\nprofile = \"gto\"\n{duration}"), Pace::Fast)?;
    let frames = fast.run.frames_total();
    let batch = fast.run.batch_frames as usize;
    let (mut graph_runs, mut inproc_runs, mut bare_runs) = (Vec::new(), Vec::new(), Vec::new());
    let (mut graph_reports, mut inproc_reports) = (Vec::new(), Vec::new());
    let mut dropped = 0;
    for i in 0..opts.repeats {
        progress(&format!("throughput, fast pace, {frames} frames: run {} of {}", i + 1, opts.repeats));
        let g = fly_graph(&fast, opts, Placement::Unpinned)?;
        let g_dropped = g.frames.emitted - g.frames.navigated;
        dropped += g_dropped;
        graph_runs.push(g.sustained_fps);
        graph_reports.push(g);
        let p = crate::fly_inproc(&fast);
        let p_dropped = p.frames.emitted - p.frames.navigated;
        dropped += p_dropped;
        inproc_runs.push(p.sustained_fps);
        inproc_reports.push(p);
        let b = fly_bare(&opts.bin_dir, HOPS, frames, 0, batch, Placement::Unpinned)?;
        dropped += frames - b.received;
        tracing::debug!(graph = g_dropped, inproc = p_dropped, bare = frames - b.received, "frames dropped in fast pace");
        bare_runs.push(b.fps());
    }
    let pick = |reports: &[Report], runs: &[f64]| {
        let m = median(runs);
        reports.iter().find(|r| r.sustained_fps == m).map(cpu_by_process).unwrap_or_default()
    };
    let throughput = Throughput {
        graph: median(&graph_runs),
        inproc: median(&inproc_runs),
        bare: median(&bare_runs),
        dropped,
        graph_over_inproc: median(&graph_runs) / median(&inproc_runs),
        graph_over_bare: median(&graph_runs) / median(&bare_runs),
        graph_cpu_percent: pick(&graph_reports, &graph_runs),
        inproc_cpu_percent: pick(&inproc_reports, &inproc_runs),
        graph_runs,
        inproc_runs,
        bare_runs,
        frames,
    };

    let mut latency = Vec::new();
    let mut cpu = None;
    for &rate in &opts.rates_hz {
        for &placement in &opts.placements {
            let cpu_run = rate == 1000 && placement == Placement::Unpinned;
            let duration_s = if cpu_run { opts.cpu_run_s } else { opts.latency_s };
            progress(&format!(
                "latency, realtime {rate} Hz, {}, {duration_s} s each{}",
                placement.name(),
                if cpu_run { " (the CPU run)" } else { "" }
            ));
            let text = format!("name = \"bench-{rate}hz\"\nprofile = \"gto\"\nduration_s = {duration_s}\nrate_hz = {rate}\n");
            let rt = plan(&text, Pace::Realtime)?;
            let g = fly_graph(&rt, opts, placement)?;
            let b = fly_bare(&opts.bin_dir, HOPS, rt.run.frames_total(), rate, 1, placement)?;
            let (g_cpu, b_cpu) = (cpu_by_process(&g), b.cpu_percent.clone());
            if cpu_run {
                cpu = Some(Cpu {
                    graph_total_at_1khz: total(&g_cpu),
                    bare_total_at_1khz: total(&b_cpu),
                    graph_over_bare: total(&g_cpu) / total(&b_cpu).max(1e-9),
                    graph_at_1khz: g_cpu.clone(),
                    bare_at_1khz: b_cpu.clone(),
                });
            }
            latency.push(Latency {
                rate_hz: rate,
                placement: placement.name().into(),
                deadline_misses: g.deadline_misses,
                graph_over_bare_p50: g.latency_us.p50 / b.latency_us.p50.max(1e-9),
                graph_over_bare_p99: g.latency_us.p99 / b.latency_us.p99.max(1e-9),
                graph_us: g.latency_us,
                bare_us: b.latency_us,
                bare_deadline_misses: b.source.deadline_misses,
                frames: rt.run.frames_total(),
                duration_s,
                graph_frames_lost: g.frames.emitted - g.frames.navigated,
                bare_frames_lost: rt.run.frames_total() - b.received,
                graph_emitter_late_max_us: g.emitter_late_max_us,
                bare_emitter_late_max_us: b.source.max_timer_late_us,
                graph_cpu_total_percent: total(&g_cpu),
                bare_cpu_total_percent: total(&b_cpu),
            });
        }
    }
    let long_run = if opts.long_s > 0.0 {
        progress(&format!("long run, realtime 10 kHz, {} s, unpinned", opts.long_s));
        let text = format!("name = \"bench-long\"\nprofile = \"gto\"\nduration_s = {}\nrate_hz = 10000\n", opts.long_s);
        let g = fly_graph(&plan(&text, Pace::Realtime)?, opts, Placement::Unpinned)?;
        Some(LongRun {
            rate_hz: 10_000,
            duration_s: opts.long_s,
            placement: "unpinned".into(),
            emitted: g.frames.emitted,
            navigated: g.frames.navigated,
            lost: g.frames.emitted - g.frames.navigated,
            deadline_misses: g.deadline_misses,
            emitter_late_max_us: g.emitter_late_max_us,
            latency_us: g.latency_us,
        })
    } else {
        None
    };
    let plain_1khz = latency.iter().find(|l| l.rate_hz == 1000 && l.placement == Placement::Unpinned.name()).map(|l| l.graph_us);
    let recording = recording::measure(opts, &fast, &graph_reports, plain_1khz.as_ref(), &mut progress)?;
    let (interference, interference_skipped) = interference::measure(opts, &mut progress)?;
    let cpu_percent = cpu.unwrap_or(Cpu {
        graph_total_at_1khz: 0.0,
        bare_total_at_1khz: 0.0,
        graph_at_1khz: Vec::new(),
        bare_at_1khz: Vec::new(),
        graph_over_bare: 0.0,
    });
    let mut targets = table::targets(&throughput, &latency, &cpu_percent, long_run.as_ref());
    targets.extend(recording.as_ref().map(table::recording_targets).into_iter().flatten());
    Ok(BenchReport {
        schema: "hexad.bench.v1".into(),
        throughput_fps: throughput,
        latency,
        cpu_percent,
        long_run,
        interference,
        interference_skipped,
        recording,
        targets,
        machine: table::machine(),
        wall_s: started.elapsed().as_secs_f64(),
    })
}
