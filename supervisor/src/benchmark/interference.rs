//! The benchmark under interference (issue 14 point 6): the 1 kHz realtime flight with an
//! ordinary CPU hog on every core (`hexad-cpu-hog`, started and stopped here), under
//! `--rt off` and under `--rt strict`, each beside the same flight without the hogs. What
//! it shows is what the real-time profile is for: off, the stages share each core with the
//! hog by the fair scheduler's turns (milliseconds); strict, the latency path preempts it.
//!
//! The latency is measured where every row of the benchmark measures it, at the
//! supervisor's receipt of the navigator's output; the supervisor is SCHED_OTHER by design
//! (DESIGN §12) and shares its core with a hog, so part of what is left under strict is its
//! own wake-up. The emitter's deadline misses and timer lateness are the latency path's own.

use super::{BenchOptions, plan};
use crate::graph::GraphOptions;
use crate::report::Percentiles;
use bench::placement::tie_and_place_child;
use icd::rt::RtProfile;
use icd::run::Pace;
use serde::Serialize;
use std::process::{Child, Command, Stdio};

/// The rate of the interference rows: the 1 kHz targets' rate.
pub const RATE_HZ: u32 = 1000;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Interference {
    pub rate_hz: u32,
    /// `off` or `strict`.
    pub rt: String,
    /// The cores a hog ran on (empty: the quiet reference).
    pub hog_cores: Vec<usize>,
    pub duration_s: f64,
    pub graph_us: Percentiles,
    pub deadline_misses: u64,
    pub emitter_late_max_us: f64,
    pub frames_lost: u64,
    /// What the hogs got over the flight (% of one core, all of them): the interference was
    /// there, read from the kernel.
    pub hog_cpu_percent: f64,
}

/// The hogs of one flight; killed (and reaped) when dropped.
struct Hogs(Vec<Child>);

impl Hogs {
    /// Their CPU time so far (s).
    fn cpu_s(&self) -> f64 {
        self.0.iter().map(|c| bench::cpu::process_cpu_s(c.id()).unwrap_or(0.0)).sum()
    }
}

impl Hogs {
    fn start(opts: &BenchOptions, cores: &[usize]) -> Result<Hogs, String> {
        let exe = opts.bin_dir.join("hexad-cpu-hog");
        let mut hogs = Hogs(Vec::new());
        for &core in cores {
            let mut cmd = Command::new(&exe);
            cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
            tie_and_place_child(&mut cmd, Some(core));
            hogs.0.push(cmd.spawn().map_err(|e| format!("{}: {e}", exe.display()))?);
        }
        if !cores.is_empty() {
            // Let them reach full speed (and their buffers be faulted in) before the flight.
            std::thread::sleep(std::time::Duration::from_millis(300));
        }
        Ok(hogs)
    }
}

impl Drop for Hogs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The rows: for `off` and `strict` (strict only where it can be had — else the reason is
/// returned beside the rows), the quiet flight and the one with a hog on every usable core.
pub fn measure(opts: &BenchOptions, progress: &mut impl FnMut(&str)) -> Result<(Vec<Interference>, Vec<String>), String> {
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    if opts.interference_s <= 0.0 {
        return Ok((rows, skipped));
    }
    let cores = bus::rt::usable_cores();
    let missing = crate::target::missing_for_strict();
    for rt in [RtProfile::Off, RtProfile::Strict] {
        if rt == RtProfile::Strict && !missing.is_empty() {
            skipped.push(format!("--rt strict: cannot have {}", missing.join(", ")));
            continue;
        }
        for hog_cores in [Vec::new(), cores.clone()] {
            progress(&format!(
                "interference, realtime {RATE_HZ} Hz, --rt {}, {}, {} s",
                rt.name(),
                if hog_cores.is_empty() { "quiet".to_string() } else { format!("a CPU hog on cores {hog_cores:?}") },
                opts.interference_s
            ));
            let text =
                format!("name = \"bench-interference\"\nprofile = \"gto\"\nduration_s = {}\nrate_hz = {RATE_HZ}\n", opts.interference_s);
            let p = plan(&text, Pace::Realtime)?;
            let hogs = Hogs::start(opts, &hog_cores)?;
            let (started, hog_cpu_at_start) = (std::time::Instant::now(), hogs.cpu_s());
            let flown = crate::target::fly_with_rt(p, &GraphOptions::new(opts.bin_dir.clone()), rt);
            let hog_cpu_percent = (hogs.cpu_s() - hog_cpu_at_start) / started.elapsed().as_secs_f64() * 100.0;
            drop(hogs);
            let g = flown?;
            rows.push(Interference {
                rate_hz: RATE_HZ,
                rt: rt.name().into(),
                hog_cores,
                duration_s: opts.interference_s,
                graph_us: g.latency_us,
                deadline_misses: g.deadline_misses,
                emitter_late_max_us: g.emitter_late_max_us,
                frames_lost: g.frames.emitted - g.frames.navigated,
                hog_cpu_percent,
            });
        }
    }
    Ok((rows, skipped))
}
