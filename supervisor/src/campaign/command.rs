//! The `supervisor campaign` command: a campaign (or a shard of it), one run alone, or the
//! merge of shards. Errors are bad input (exit 2) or a campaign that could not be flown
//! (exit 1), each with its message.

use super::{Campaign, Shard, Timing};
use crate::compare::Comparison;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How a campaign command failed: its exit status and what to say.
#[derive(Debug)]
pub enum Failure {
    BadInput(Vec<String>),
    NotFlown(String),
}

impl Failure {
    fn input(errors: Vec<icd::input::InputError>) -> Failure {
        Failure::BadInput(errors.iter().map(|e| e.to_string()).collect())
    }
}

fn io(what: &Path) -> impl FnOnce(std::io::Error) -> Failure + '_ {
    move |e| Failure::NotFlown(format!("{}: cannot write: {e}", what.display()))
}

pub struct Options {
    pub file: PathBuf,
    pub out: PathBuf,
    pub shard: Option<String>,
    pub jobs: Option<usize>,
    pub run: Option<u32>,
    pub quiet: bool,
}

/// A progress line per tenth of the runs (a bar on a terminal).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    started: Instant,
}

impl Progress {
    fn new(total: u64, quiet: bool) -> Progress {
        use std::io::IsTerminal;
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template("campaign [{bar:40}] {pos}/{len} runs, {per_sec}, {elapsed} elapsed, eta {eta}")
                    .expect("progress template")
                    .progress_chars("=> "),
            );
            b
        });
        Progress { bar, started: Instant::now() }
    }

    fn tick(&self, done: u64, total: u64, quiet: bool) {
        match &self.bar {
            Some(b) => b.set_position(done),
            None if !quiet && (done * 10 / total.max(1) != (done - 1) * 10 / total.max(1) || done == total) => {
                let s = self.started.elapsed().as_secs_f64();
                let rate = done as f64 / s.max(1e-9);
                eprintln!("campaign: {done}/{total} runs, {rate:.2} runs/s, {:.0} s left", (total - done) as f64 / rate.max(1e-9));
            }
            None => {}
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// `supervisor campaign FILE …`; returns what to print.
pub fn run(o: &Options) -> Result<String, Failure> {
    let campaign = Campaign::load(&o.file).map_err(Failure::input)?;
    let runs = campaign.info.file.runs;
    if let Some(r) = o.run {
        if r >= runs {
            return Err(Failure::BadInput(vec![format!("--run {r}: the campaign has runs 0..{runs}")]));
        }
        return run_alone(&campaign, r, &o.out);
    }
    let shard = match &o.shard {
        Some(s) => Shard::parse(s),
        None => Shard::from_env(|k| std::env::var(k).ok()),
    }
    .map_err(|e| Failure::BadInput(vec![e]))?;
    let jobs = o.jobs.unwrap_or_else(crate::parallel::cores).max(1);
    let total = (0..runs).filter(|r| shard.holds(*r)).count() as u64;
    tracing::info!(runs = total, jobs, shard = %format!("{}/{}", shard.index, shard.count), "campaign");
    let (started, cpu0) = (Instant::now(), super::process_cpu_s());
    let progress = Progress::new(total, o.quiet);
    let records = campaign.fly_shard(shard, jobs, |done, total| progress.tick(done, total, o.quiet));
    drop(progress);
    if bus::signals::terminated() {
        return Err(Failure::NotFlown(format!("interrupted after {} of {total} runs: nothing written", records.len())));
    }
    let timing = Timing::measure(records.len(), jobs, started, cpu0, &campaign.info, shard);
    let notes = super::write_outputs(&o.out, &campaign.info, &records).map_err(io(&o.out))?;
    std::fs::write(o.out.join("timing.json"), serde_json::to_string_pretty(&timing).expect("timing is JSON") + "\n").map_err(io(&o.out))?;
    let s = super::summary::summarize(&campaign.info, &records);
    let mut text = table(&s);
    text += &format!(
        "  {} runs ({} flights) in {:.1} s on {jobs} thread(s): {:.2} runs/s, {:.2} flights per CPU-second\n",
        timing.runs, timing.flights, timing.wall_s, timing.runs_per_s, timing.flights_per_cpu_s
    );
    if shard.count > 1 {
        text += &format!("  shard {}/{}: merge the shards with `supervisor campaign merge DIR… --out DIR`\n", shard.index, shard.count);
    }
    for n in notes {
        text += &format!("  {n}\n");
    }
    text += &format!("  summary: {}\n", o.out.join("summary.md").display());
    Ok(text)
}

/// The campaign's families in a few lines.
fn table(s: &super::summary::Summary) -> String {
    let mut t = format!("campaign {} — {} runs\n", s.name, s.runs);
    t += "  family          runs   |with| p50/p95/max (km)   |without| p95   harm            at floor\n";
    for (name, f) in &s.families {
        let a = &f.apogee_error_km;
        t += &format!(
            "  {:<14} {:>5}   {:>6.2} / {:>6.2} / {:>7.2}   {:>9.2}   {:>5.1} % [{:.1}, {:.1}]   {:>5.1} % [{:.1}, {:.1}]\n",
            name,
            f.runs,
            a.with.p50,
            a.with.p95,
            a.with.max,
            a.without.p95,
            f.harm_fraction.measured * 100.0,
            f.harm_fraction.ci95[0] * 100.0,
            f.harm_fraction.ci95[1] * 100.0,
            f.at_floor_fraction.measured * 100.0,
            f.at_floor_fraction.ci95[0] * 100.0,
            f.at_floor_fraction.ci95[1] * 100.0
        );
    }
    let fa = &s.false_alarm.per_test;
    t += &format!("  false alarms per test {:.2e} [{:.2e}, {:.2e}], theory {:.1e}\n", fa.measured, fa.ci95[0], fa.ci95[1], fa.theory);
    t
}

/// One run alone: its three flights, the comparison, and its scenario as a file that
/// `supervisor compare` flies through the graph to the same figures.
fn run_alone(campaign: &Campaign, r: u32, out: &Path) -> Result<String, Failure> {
    let flown = campaign.fly(r, true);
    let dir = out.join(format!("run-{r}"));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let d = super::draw::draw(&campaign.info.file, r);
    let scenario = campaign.base.scenario_of(&d, icd::scenario::Scheme::PROPOSED, true);
    let toml = toml::to_string(&scenario).map_err(|e| Failure::NotFlown(format!("the run's scenario: {e}")))?;
    let scenario_path = dir.join("scenario.toml");
    std::fs::write(
        &scenario_path,
        format!("# Run {r} of campaign {}: `supervisor compare` of this file flies it again.\n{toml}", campaign.info.file.name),
    )
    .map_err(io(&scenario_path))?;
    let cmp = Comparison { without: flown.without, with: flown.with };
    std::fs::write(dir.join("compare.json"), serde_json::to_string_pretty(&cmp.json()).expect("JSON") + "\n").map_err(io(&dir))?;
    std::fs::write(dir.join("report-fault-free.json"), serde_json::to_string_pretty(&flown.fault_free).expect("JSON") + "\n")
        .map_err(io(&dir))?;
    std::fs::write(dir.join("run.json"), serde_json::to_string_pretty(&flown.record).expect("JSON") + "\n").map_err(io(&dir))?;
    let mut text = format!("run {r} of campaign {} (family {}, seed {})\n", campaign.info.file.name, flown.record.family, d.seed);
    text += &cmp.table(None);
    text += &format!("  fault-free twin: apogee error {:.2} km\n", flown.record.fault_free_apogee_km);
    text += &format!(
        "  scenario: {} (supervisor compare flies it again)\n  compare: {}\n",
        scenario_path.display(),
        dir.join("compare.json").display()
    );
    Ok(text)
}

/// `supervisor campaign merge DIR… --out DIR`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<String, Failure> {
    let (info, records) = super::merge(dirs).map_err(|e| Failure::input(vec![e]))?;
    let notes = super::write_outputs(out, &info, &records).map_err(io(out))?;
    let s = super::summary::summarize(&info, &records);
    let mut text = format!("merged {} shard(s): every run of 0..{} once\n", dirs.len(), info.file.runs);
    text += &table(&s);
    for n in notes {
        text += &format!("  {n}\n");
    }
    text += &format!("  summary: {}\n", out.join("summary.md").display());
    Ok(text)
}
