//! The bare chain flown from the benchmark: spawns `hexad-relay` processes, is the sink
//! itself, measures, stops them and leaves nothing behind.

use crate::graph::RunFiles;
use crate::plan::runs_root;
use crate::report::Percentiles;
use bench::chain::{ChainSpec, Sink, SourceStats, read_source_stats};
use bench::placement::{Placement, pin_current_thread, tie_and_place_child};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

static RUNS: AtomicU32 = AtomicU32::new(0);

/// What one bare-chain run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct BareRun {
    pub received: u64,
    /// From Go to the last frame taken in.
    pub wall_s: f64,
    /// Realtime pace: emission → sink (µs).
    pub latency_us: Percentiles,
    pub source: SourceStats,
    /// Each process (source, relays, the sink thread), % of one core from Go on.
    pub cpu_percent: Vec<(String, f64)>,
}

impl BareRun {
    pub fn fps(&self) -> f64 {
        self.received as f64 / self.wall_s.max(1e-9)
    }
}

/// The relay processes; killed and reaped if dropped early.
struct Relays(Vec<(String, Child)>);

impl Relays {
    fn stop(&mut self) {
        for (_, c) in &mut self.0 {
            // SAFETY: signalling our own child.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
        }
        let until = Instant::now() + Duration::from_secs(2);
        for (_, c) in &mut self.0 {
            while c.try_wait().ok().flatten().is_none() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(2));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        self.0.clear();
    }
}

impl Drop for Relays {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Flies `frames` through a chain of `hops` (fast pace when `rate_hz` is 0).
pub fn fly_bare(bin_dir: &Path, hops: usize, frames: u64, rate_hz: u32, batch: usize, placement: Placement) -> Result<BareRun, String> {
    let run_id = format!("bare{}x{}", std::process::id(), RUNS.fetch_add(1, Ordering::Relaxed));
    let run_dir = runs_root().join(&run_id);
    let _files = RunFiles::create(&run_id, &run_dir).map_err(|e| format!("{}: {e}", run_dir.display()))?;
    let spec = ChainSpec { run_id, run_dir, hops, frames, rate_hz, batch };
    let sink = Sink::create(&spec)?;
    let exe = bin_dir.join("hexad-relay");
    let mut relays = Relays(Vec::new());
    for position in 0..hops {
        let mut cmd = Command::new(&exe);
        if position == 0 {
            cmd.arg("source");
        } else {
            cmd.args(["relay", &position.to_string()]);
        }
        cmd.args(spec.args()).stdin(Stdio::null()).stdout(Stdio::null()).process_group(0);
        tie_and_place_child(&mut cmd, placement.cpu(position, hops + 1));
        let child = cmd.spawn().map_err(|e| format!("{}: {e} (build the workspace first: cargo build --release)", exe.display()))?;
        relays.0.push((if position == 0 { "source".to_string() } else { format!("relay{position}") }, child));
    }
    pin_current_thread(placement.cpu(hops, hops + 1)).map_err(|e| format!("pinning: {e}"))?;
    let outcome = measure(&sink, &spec, &mut relays);
    pin_current_thread(None).map_err(|e| format!("unpinning: {e}"))?;
    outcome
}

fn measure(sink: &Sink, spec: &ChainSpec, relays: &mut Relays) -> Result<BareRun, String> {
    sink.start(Duration::from_secs(20))?;
    let go = Instant::now();
    let cpu_at_go: Vec<f64> = relays.0.iter().map(|(_, c)| bench::cpu::process_cpu_s(c.id()).unwrap_or(0.0)).collect();
    let sink_at_go = bench::cpu::thread_cpu_s();
    let mut hist = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).map_err(|e| e.to_string())?;
    let mut last = go;
    let received = sink.take(spec.frames, Duration::from_secs(5), |f, now_ns| {
        if spec.rate_hz > 0 {
            let _ = hist.record(now_ns.saturating_sub(f.t_emit_ns).clamp(1, 60_000_000_000));
        }
        last = Instant::now();
    })?;
    let wall_s = (last - go).as_secs_f64();
    let flown = go.elapsed().as_secs_f64().max(1e-9);
    let mut cpu_percent: Vec<(String, f64)> = relays
        .0
        .iter()
        .zip(&cpu_at_go)
        .map(|((name, c), at_go)| (name.clone(), (bench::cpu::process_cpu_s(c.id()).unwrap_or(*at_go) - at_go) / flown * 100.0))
        .collect();
    cpu_percent.push(("sink".into(), (bench::cpu::thread_cpu_s() - sink_at_go) / flown * 100.0));
    relays.stop();
    let source = read_source_stats(&spec.source_stats_path())?;
    let pct = |q: f64| if hist.is_empty() { 0.0 } else { hist.value_at_quantile(q) as f64 / 1e3 };
    Ok(BareRun {
        received,
        wall_s,
        latency_us: Percentiles { p50: pct(0.5), p99: pct(0.99), p999: pct(0.999), max: pct(1.0) },
        source,
        cpu_percent,
    })
}
