//! The benchmark's verdicts (issue 5's targets, each a ratio taken in the same run) and
//! its printed table.

use super::{BenchReport, Cpu, Latency, LongRun, Target, Throughput};

/// The machine the figures were taken on.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("model name")).map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string()))
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mem_gib = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| s.lines().next().and_then(|l| l.split_whitespace().nth(1)).and_then(|kb| kb.parse::<f64>().ok()))
        .map_or(0.0, |kb| kb / 1024.0 / 1024.0);
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    format!("{cpu}, {cores} cores, {mem_gib:.0} GiB, Linux {}", kernel.trim())
}

fn target(name: &str, goal: &str, measured: String, met: bool, bound: impl FnOnce() -> String) -> Target {
    Target { name: name.into(), goal: goal.into(), measured, met, bound: (!met).then(bound) }
}

/// Issue 5's targets, each judged on figures of this run.
pub fn targets(t: &Throughput, latency: &[Latency], cpu: &Cpu, long: Option<&LongRun>) -> Vec<Target> {
    let graph_cpu: f64 = t.graph_cpu_percent.iter().map(|(_, c)| c).sum();
    let busiest = t.graph_cpu_percent.iter().max_by(|a, b| a.1.total_cmp(&b.1)).cloned().unwrap_or_default();
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get()) as f64;
    let cpu_bound = || {
        format!(
            "CPU: the graph's processes used {graph_cpu:.0} % of {cores:.0} cores ({} alone {:.0} %); in one process the stages used {:.0} %",
            busiest.0,
            busiest.1,
            t.inproc_cpu_percent.iter().map(|(_, c)| c).sum::<f64>()
        )
    };
    let mut out = vec![
        target(
            "fast pace throughput",
            ">= 400000 frames/s, none dropped",
            format!("{:.0} frames/s, {} dropped", t.graph, t.dropped),
            t.graph >= 4e5 && t.dropped == 0,
            cpu_bound,
        ),
        target(
            "fast pace vs in-process",
            ">= 0.8 x the in-process pipeline",
            format!("{:.2} x ({:.0} vs {:.0} frames/s)", t.graph_over_inproc, t.graph, t.inproc),
            t.graph_over_inproc >= 0.8,
            cpu_bound,
        ),
    ];
    for l in latency.iter().filter(|l| l.rate_hz == 1000) {
        out.push(target(
            &format!("1 kHz p50, {}", l.placement),
            "<= 1.5 x the bare chain",
            format!("{:.2} x ({:.0} vs {:.0} µs)", l.graph_over_bare_p50, l.graph_us.p50, l.bare_us.p50),
            l.graph_over_bare_p50 <= 1.5,
            || {
                // Wake-ups per frame: every consumer a sample's frames wake on each send
                // (coefficient updates go out once per 32 frames, the calibrator is woken
                // lazily: both are left out).
                let per_frame: usize = icd::services::STREAMS
                    .iter()
                    .filter(|(_, s)| s.topic != "coeff")
                    .map(|(_, s)| s.woken().iter().filter(|c| !s.woken_lazily.contains(c)).count())
                    .sum();
                format!(
                    "wake-ups: on one core each process a frame wakes runs in turn before the next hop; the graph wakes {per_frame} per frame (and the calibrator every few ms), the bare chain {} (BENCHMARKS.md)",
                    super::HOPS
                )
            },
        ));
        out.push(target(
            &format!("1 kHz p99, {}", l.placement),
            "<= 2 x the bare chain",
            format!("{:.2} x ({:.0} vs {:.0} µs)", l.graph_over_bare_p99, l.graph_us.p99, l.bare_us.p99),
            l.graph_over_bare_p99 <= 2.0,
            || "the VM's wake-up tails (ms), which both chains see in turn: compare the p99 of repeated runs".into(),
        ));
    }
    out.push(target(
        "CPU at 1 kHz",
        "<= 1.5 x the bare chain",
        format!("{:.2} x ({:.0} % vs {:.0} % of one core)", cpu.graph_over_bare, cpu.graph_total_at_1khz, cpu.bare_total_at_1khz),
        cpu.graph_over_bare <= 1.5,
        || {
            let mut v = cpu.graph_at_1khz.clone();
            v.sort_by(|a, b| b.1.total_cmp(&a.1));
            format!(
                "wake-ups: each process on the path wakes for each frame, and one process more than the bare chain's is woken every few ms; per process ({})",
                v.iter().map(|(n, c)| format!("{n} {c:.0} %")).collect::<Vec<_>>().join(", ")
            )
        },
    ));
    if let Some(l) = long {
        out.push(target(
            &format!("10 kHz for {:.0} s", l.duration_s),
            "no frame lost; deadline misses reported beside the emitter's timer lateness",
            format!(
                "{} of {} navigated, {} deadline misses, emitter's timer late by {:.0} µs at most",
                l.navigated, l.emitted, l.deadline_misses, l.emitter_late_max_us
            ),
            l.lost == 0,
            || format!("{} frames lost", l.lost),
        ));
    }
    out
}

/// Issue 15's targets for the flight log: fast pace with it at most 1.3 × the wall time
/// without; the 1 kHz p50 unchanged within the run-to-run noise, taken as 20 % — the spread
/// of the 1 kHz p50 between runs of one flight here (BENCHMARKS.md: 99–130 µs in three
/// runs without the log).
pub fn recording_targets(r: &super::Recording) -> Vec<Target> {
    vec![
        target(
            "fast pace with --record",
            "<= 1.3 x the wall time without",
            format!(
                "{:.2} x ({:.2} s vs {:.2} s; {} messages, {:.0} MB)",
                r.fast_over_plain,
                super::median(&r.fast_wall_s_runs),
                super::median(&r.fast_plain_wall_s_runs),
                r.log_messages,
                r.log_bytes as f64 / 1e6
            ),
            r.fast_over_plain <= 1.3,
            || {
                "CPU: both cores are the graph's in fast pace, and the log writer's zstd (mcap-rs feeds its streaming API several small writes per message) needs about a core more for as long".into()
            },
        ),
        target(
            &format!("{} Hz p50 with --record", r.rate_hz),
            "within 20 % of the p50 without (the run-to-run noise)",
            format!("{:.2} x ({:.0} µs vs {:.0} µs)", r.realtime_p50_over_plain, r.realtime_us.p50, r.realtime_plain_us.p50),
            (r.realtime_p50_over_plain - 1.0).abs() <= 0.2 && r.realtime_frames_lost == 0,
            || format!("{} frames lost, {} deadline misses", r.realtime_frames_lost, r.realtime_deadline_misses),
        ),
    ]
}

/// The table printed at the end of a benchmark.
pub fn render(r: &BenchReport) -> String {
    let t = &r.throughput_fps;
    let mut s =
        format!("hexad bench on {}\n\nfast pace, {} frames (median of {} runs; frames/s)\n", r.machine, t.frames, t.graph_runs.len());
    s += &format!("  graph  {:>10.0}   in-process {:>10.0}   bare chain {:>10.0}   dropped {}\n", t.graph, t.inproc, t.bare, t.dropped);
    s += &format!("  graph / in-process {:.2}   graph / bare {:.3}\n", t.graph_over_inproc, t.graph_over_bare);
    s += &format!(
        "  CPU of the graph (% of one core): {}\n",
        t.graph_cpu_percent.iter().map(|(n, c)| format!("{n} {c:.0}")).collect::<Vec<_>>().join(", ")
    );
    s += "\nrealtime pace, emission → navigator output (µs)\n";
    s += "  rate    placement  |  graph p50    p99  p99.9     max | bare p50    p99  p99.9     max | p50 x  p99 x | misses graph/bare | CPU % graph/bare\n";
    for l in &r.latency {
        let (g, b) = (&l.graph_us, &l.bare_us);
        s += &format!(
            "  {:>5}  {:>9}  | {:>9.0} {:>6.0} {:>6.0} {:>7.0} | {:>8.0} {:>6.0} {:>6.0} {:>7.0} | {:>5.2} {:>6.2} | {:>8} / {:<6} | {:>5.0} / {:<5.0}\n",
            l.rate_hz,
            l.placement,
            g.p50,
            g.p99,
            g.p999,
            g.max,
            b.p50,
            b.p99,
            b.p999,
            b.max,
            l.graph_over_bare_p50,
            l.graph_over_bare_p99,
            l.deadline_misses,
            l.bare_deadline_misses,
            l.graph_cpu_total_percent,
            l.bare_cpu_total_percent
        );
    }
    let c = &r.cpu_percent;
    s += &format!(
        "\nCPU at 1 kHz unpinned (% of one core): graph {:.0} ({}), bare {:.0} ({}); ratio {:.2}\n",
        c.graph_total_at_1khz,
        c.graph_at_1khz.iter().map(|(n, p)| format!("{n} {p:.0}")).collect::<Vec<_>>().join(", "),
        c.bare_total_at_1khz,
        c.bare_at_1khz.iter().map(|(n, p)| format!("{n} {p:.0}")).collect::<Vec<_>>().join(", "),
        c.graph_over_bare
    );
    if let Some(l) = &r.long_run {
        s += &format!(
            "\nlong run: {} Hz for {:.0} s ({}): {} of {} navigated ({} lost), {} deadline misses, emitter's timer late by {:.0} µs at most; latency p50 {:.0} p99 {:.0} max {:.0} µs\n",
            l.rate_hz,
            l.duration_s,
            l.placement,
            l.navigated,
            l.emitted,
            l.lost,
            l.deadline_misses,
            l.emitter_late_max_us,
            l.latency_us.p50,
            l.latency_us.p99,
            l.latency_us.max
        );
    }
    if !r.interference.is_empty() || !r.interference_skipped.is_empty() {
        s += "\nunder interference: 1 kHz, a CPU hog on every core (µs; emission → navigator output at the supervisor)\n";
        s += "  rt       hogs      |   p50     p99   p99.9     max | deadline misses | emitter late max | lost\n";
        for i in &r.interference {
            let hogs = if i.hog_cores.is_empty() { "none".to_string() } else { format!("{:?}", i.hog_cores) };
            s += &format!(
                "  {:<8} {:<9} | {:>5.0} {:>7.0} {:>7.0} {:>7.0} | {:>15} | {:>13.0} µs | {}\n",
                i.rt,
                hogs,
                i.graph_us.p50,
                i.graph_us.p99,
                i.graph_us.p999,
                i.graph_us.max,
                i.deadline_misses,
                i.emitter_late_max_us,
                i.frames_lost
            );
        }
        for why in &r.interference_skipped {
            s += &format!("  left out: {why}\n");
        }
    }
    if let Some(g) = &r.recording {
        s += &format!(
            "\nflight log (--record): fast pace {:.2} s with vs {:.2} s without (median; {:.2} x), {} messages in {:.0} MB; {} Hz p50 {:.0} µs with vs {:.0} µs without, {} lost\n",
            super::median(&g.fast_wall_s_runs),
            super::median(&g.fast_plain_wall_s_runs),
            g.fast_over_plain,
            g.log_messages,
            g.log_bytes as f64 / 1e6,
            g.rate_hz,
            g.realtime_us.p50,
            g.realtime_plain_us.p50,
            g.realtime_frames_lost
        );
    }
    s += "\ntargets\n";
    for t in &r.targets {
        s += &format!("  {} {:<28} {:<44} {}\n", if t.met { "met    " } else { "NOT MET" }, t.name, t.goal, t.measured);
        if let Some(b) = &t.bound {
            s += &format!("          bound: {b}\n");
        }
    }
    s += &format!("\n{:.0} s in all\n", r.wall_s);
    s
}
