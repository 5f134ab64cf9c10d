//! `supervisor campaign` (DESIGN §10): Monte Carlo campaigns — many runs drawn from a file,
//! each flown three times from one seed (classical, proposed, fault-free twin), their
//! figures of merit with confidence intervals beside the theory, on every core, sharded
//! across machines by an existing engine (Slurm job arrays, Kubernetes indexed jobs) and
//! merged after.
//!
//! * [`draw`] — what run r flies, from (seed, r) alone.
//! * [`fly`] — one run's three flights in lockstep on one thread.
//! * [`stats`] — intervals, percentiles, the parity test's theory.
//! * [`summary`] — summary.json and summary.md from runs.jsonl alone.
//! * [`plots`] — the PNGs of the summary.
//!
//! Outputs in DIR: `runs.jsonl` (sorted by run), `summary.json`, `summary.md`, the plots,
//! `campaign.json` (what a merge needs), and `timing.json` (wall-clock figures only there,
//! so a merged campaign's runs and summary are byte-identical to the unsharded one's).

pub mod command;
pub mod draw;
pub mod fly;
pub mod plots;
pub mod stats;
pub mod summary;

use icd::campaign::CampaignFile;
use icd::input::InputError;
use icd::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// What a campaign is, beyond its file: kept in `campaign.json` beside its runs, so that a
/// merge makes the same summary from the shards' runs alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Info {
    pub file: CampaignFile,
    /// The campaign file as the runs' `rerun` commands name it.
    pub path: String,
    pub scenario: String,
    pub false_alarm_probability: f64,
    /// σ of one accelerometer sample the parity test is judged against (m/s²).
    pub sigma_mps2: f64,
    pub frames_per_flight: u64,
}

/// A loaded campaign: its file, its base and everything flights share.
pub struct Campaign {
    pub info: Info,
    pub base: fly::Base,
}

/// Which runs this process flies: run r belongs to shard r mod N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl Shard {
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// `I/N` as given on the command line.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let (i, n) = text.split_once('/').ok_or_else(|| format!("--shard {text}: want I/N, e.g. 0/4"))?;
        let (index, count) = (i.trim().parse::<u32>(), n.trim().parse::<u32>());
        match (index, count) {
            (Ok(index), Ok(count)) if count > 0 && index < count => Ok(Shard { index, count }),
            _ => Err(format!("--shard {text}: want I/N with 0 ≤ I < N")),
        }
    }

    /// Without `--shard`: a Slurm job array's task (SLURM_ARRAY_TASK_ID of
    /// SLURM_ARRAY_TASK_COUNT), or a Kubernetes indexed job's (JOB_COMPLETION_INDEX of
    /// HEXAD_SHARDS), when set; else every run.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Shard, String> {
        let pair = |i: &str, n: &str| match (get(i), get(n)) {
            (Some(a), Some(b)) => Some((i.to_string(), n.to_string(), a, b)),
            _ => None,
        };
        let Some((iv, nv, i, n)) =
            pair("SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT").or_else(|| pair("JOB_COMPLETION_INDEX", "HEXAD_SHARDS"))
        else {
            return Ok(Shard::ALL);
        };
        Shard::parse(&format!("{i}/{n}")).map_err(|e| format!("{iv}={i}, {nv}={n}: {e}"))
    }

    pub fn holds(self, run: u32) -> bool {
        run % self.count == self.index
    }
}

impl Campaign {
    /// Loads a campaign file and its base scenario (a path in it is relative to the
    /// campaign file), checks them against each other, and integrates the base's truth once.
    pub fn load(path: &Path) -> Result<Campaign, Vec<InputError>> {
        let origin = path.display().to_string();
        let file = CampaignFile::load(path)?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let scenario_ref = if icd::scenario::BUILTIN.iter().any(|(n, _)| *n == file.scenario) {
            file.scenario.clone()
        } else {
            dir.join(&file.scenario).display().to_string()
        };
        let (mut scenario, scenario_dir) = Scenario::load(&scenario_ref)?;
        let mut errs = Vec::new();
        if !scenario.profile.reaches_orbit() {
            errs.push(InputError::new(
                &origin,
                "scenario",
                format!(
                    "{}: profile {} reaches no orbit: a campaign judges the injection apogee (want gto or polar)",
                    file.scenario,
                    scenario.profile.name()
                ),
            ));
        }
        if !scenario.source.is_emulator() {
            errs.push(InputError::new(
                &origin,
                "scenario",
                format!(
                    "{}: [source] kind = {:?}: a campaign draws its sensor faults into the emulator's samples",
                    file.scenario,
                    scenario.source.kind.name()
                ),
            ));
        }
        if !scenario.process_faults.is_empty() || !scenario.commands.is_empty() {
            errs.push(InputError::new(
                &origin,
                "scenario",
                format!("{}: has [[process_fault]] or [[command]]: a campaign flies in process, sensor faults only", file.scenario),
            ));
        }
        let duration = scenario.duration_s();
        for (i, f) in file.families.iter().enumerate() {
            if let Some([_, hi]) = f.start_s.filter(|[_, hi]| *hi >= duration) {
                errs.push(InputError::new(
                    &origin,
                    format!("family[{}].start_s", i + 1),
                    format!("onsets up to {hi} s: want them before the end of the flight ({duration} s)"),
                ));
            }
        }
        if !errs.is_empty() {
            return Err(errs);
        }
        scenario.faults.clear();
        let plan = crate::plan::FlightPlan::new(scenario.clone(), scenario_dir.as_deref(), icd::run::Pace::Fast)?;
        let s = &plan.run.scenario;
        let weigher = fdi_weigher::WeigherConfig::from_scenario(s);
        let window_frames = (s.calibration.attribution_window_s * s.rate_hz as f64).max(1.0);
        let white = s.sensors.accel_white_sigma_mps2(s.rate_hz);
        let bias = s.sensors.accel_bias_instability_ug * icd::UG_MPS2;
        let base = fly::Base {
            sigma_mps2: weigher.sigma_mps2,
            sigma_window_mps2: (white * white / window_frames + bias * bias).sqrt().max(icd::UG_MPS2),
            cosines: stats::parity_cosines(),
            truth: sensor_emulator::Recorded::of(s),
            scenario: s.clone(),
            ground: plan.run.ground.clone(),
            alignment: plan.run.alignment,
            injection_s: plan.injection_s,
        };
        let info = Info {
            path: std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf()).display().to_string(),
            scenario: file.scenario.clone(),
            false_alarm_probability: s.fdi.false_alarm_probability,
            sigma_mps2: weigher.sigma_mps2,
            frames_per_flight: s.frame_count(),
            file,
        };
        Ok(Campaign { info, base })
    }

    /// The command line that flies run `r` alone.
    pub fn rerun(&self, r: u32) -> String {
        format!("supervisor campaign {} --run {r}", self.info.path)
    }

    /// Flies run `r` (`digest`: its reports carry their nav_digest).
    pub fn fly(&self, r: u32, digest: bool) -> fly::Flown {
        let d = draw::draw(&self.info.file, r);
        fly::fly(&self.base, &d, &self.info.file.families[d.family].name, self.rerun(r), digest)
    }

    /// Flies every run of `shard` on `jobs` threads (one run — three flights — per thread
    /// at a time); `progress(done, total)` after each run. Returns the records sorted by run
    /// (the shard's runs are in order).
    pub fn fly_shard(&self, shard: Shard, jobs: usize, progress: impl Fn(u64, u64) + Sync) -> Vec<fly::RunRecord> {
        let runs: Vec<u32> = (0..self.info.file.runs).filter(|r| shard.holds(*r)).collect();
        let done = std::sync::atomic::AtomicU64::new(0);
        crate::parallel::map_on_threads(&runs, jobs, bus::signals::terminated, |&r| {
            let record = self.fly(r, false).record;
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, runs.len() as u64);
            record
        })
    }
}

/// Wall-clock figures of a campaign (timing.json: never in runs.jsonl nor summary.json).
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub runs: usize,
    pub flights: usize,
    pub jobs: usize,
    pub wall_s: f64,
    /// CPU time of the whole process (every worker), s.
    pub cpu_s: f64,
    pub flights_per_cpu_s: f64,
    pub runs_per_s: f64,
    pub frames_per_flight: u64,
    pub shard: String,
    pub machine: String,
}

impl Timing {
    pub fn measure(runs: usize, jobs: usize, started: Instant, cpu_at_start_s: f64, info: &Info, shard: Shard) -> Timing {
        let wall_s = started.elapsed().as_secs_f64();
        let cpu_s = process_cpu_s() - cpu_at_start_s;
        Timing {
            runs,
            flights: 3 * runs,
            jobs,
            wall_s,
            cpu_s,
            flights_per_cpu_s: 3.0 * runs as f64 / cpu_s.max(1e-9),
            runs_per_s: runs as f64 / wall_s.max(1e-9),
            frames_per_flight: info.frames_per_flight,
            shard: format!("{}/{}", shard.index, shard.count),
            machine: crate::benchmark::machine(),
        }
    }
}

/// CPU seconds this process has used, all threads.
pub fn process_cpu_s() -> f64 {
    bench::cpu::process_cpu_s(std::process::id()).unwrap_or(0.0)
}

/// Writes runs.jsonl (one line per run, sorted), campaign.json, summary.json, summary.md
/// and the plots into `out`; returns the plot notes (what was drawn, or why not).
pub fn write_outputs(out: &Path, info: &Info, records: &[fly::RunRecord]) -> std::io::Result<Vec<String>> {
    std::fs::create_dir_all(out)?;
    let mut lines = String::new();
    for r in records {
        lines += &serde_json::to_string(r).map_err(std::io::Error::other)?;
        lines.push('\n');
    }
    std::fs::write(out.join("runs.jsonl"), lines)?;
    std::fs::write(out.join("campaign.json"), serde_json::to_string_pretty(info).map_err(std::io::Error::other)? + "\n")?;
    let s = summary::summarize(info, records);
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&s).map_err(std::io::Error::other)? + "\n")?;
    let notes = plots::draw(out, info, &s, records);
    std::fs::write(out.join("summary.md"), summary::markdown(info, &s, &notes))?;
    Ok(notes)
}

/// Reads what a campaign folder holds: its campaign.json and runs.jsonl.
pub fn read_outputs(dir: &Path) -> Result<(Info, Vec<fly::RunRecord>), InputError> {
    let info_path = dir.join("campaign.json");
    let info: Info = icd::input::from_json(&icd::input::read_file(&info_path, "campaign record")?, &info_path.display().to_string())?;
    let runs_path = dir.join("runs.jsonl");
    let text = icd::input::read_file(&runs_path, "runs of a campaign shard")?;
    let mut records = Vec::new();
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let origin = format!("{} line {}", runs_path.display(), i + 1);
        records.push(icd::input::from_json::<fly::RunRecord>(line, &origin)?);
    }
    Ok((info, records))
}

/// Joins the shards in `dirs`: the same campaign in each, every run present exactly once.
pub fn merge(dirs: &[PathBuf]) -> Result<(Info, Vec<fly::RunRecord>), InputError> {
    let mut info: Option<Info> = None;
    let mut records = Vec::new();
    for d in dirs {
        let (i, r) = read_outputs(d)?;
        if let Some(first) = &info {
            if *first != i {
                return Err(InputError::new(
                    &d.join("campaign.json").display().to_string(),
                    "(file)",
                    "another campaign than the first shard's: shards of one campaign only",
                ));
            }
        }
        info = Some(i);
        records.extend(r);
    }
    let info = info.ok_or_else(|| InputError::new("(merge)", "(file)", "no shard folder given"))?;
    records.sort_by_key(|r| r.run);
    let mut missing = Vec::new();
    let mut twice = Vec::new();
    let mut k = 0;
    for run in 0..info.file.runs {
        let n = records[k..].iter().take_while(|r| r.run == run).count();
        match n {
            0 => missing.push(run),
            1 => {}
            _ => twice.push(run),
        }
        k += n;
    }
    let beyond: Vec<u32> = records[k..].iter().map(|r| r.run).collect();
    if !missing.is_empty() || !twice.is_empty() || !beyond.is_empty() {
        let show =
            |v: &[u32]| v.iter().take(10).map(|r| r.to_string()).collect::<Vec<_>>().join(", ") + if v.len() > 10 { ", …" } else { "" };
        return Err(InputError::new(
            "(merge)",
            "runs",
            format!(
                "want every run 0..{} exactly once: {} missing [{}], {} twice [{}], {} beyond the campaign [{}]",
                info.file.runs,
                missing.len(),
                show(&missing),
                twice.len(),
                show(&twice),
                beyond.len(),
                show(&beyond)
            ),
        ));
    }
    Ok((info, records))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_split_the_runs_and_come_from_the_engines_variables() {
        assert_eq!(Shard::parse("1/4"), Ok(Shard { index: 1, count: 4 }));
        assert!(Shard::parse("4/4").is_err() && Shard::parse("1").is_err() && Shard::parse("a/b").is_err() && Shard::parse("0/0").is_err());
        let shards: Vec<Shard> = (0..3).map(|i| Shard { index: i, count: 3 }).collect();
        for r in 0..30 {
            assert_eq!(shards.iter().filter(|s| s.holds(r)).count(), 1, "run {r} in exactly one shard");
        }
        let env =
            |vars: &'static [(&'static str, &'static str)]| move |k: &str| vars.iter().find(|(n, _)| *n == k).map(|(_, v)| v.to_string());
        assert_eq!(Shard::from_env(env(&[])), Ok(Shard::ALL));
        assert_eq!(
            Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "2"), ("SLURM_ARRAY_TASK_COUNT", "5")])),
            Ok(Shard { index: 2, count: 5 })
        );
        assert_eq!(Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "0"), ("HEXAD_SHARDS", "2")])), Ok(Shard { index: 0, count: 2 }));
        // A task id past the count is refused, naming the variables.
        let e = Shard::from_env(env(&[("SLURM_ARRAY_TASK_ID", "5"), ("SLURM_ARRAY_TASK_COUNT", "5")])).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_ID"), "{e}");
    }
}
