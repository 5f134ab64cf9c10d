//! Drills of the supervisor's own death (DESIGN §12, issue 14 point 5). The drill stands in
//! for the service manager: it starts the supervisor as a process of its own with `--state`,
//! kills or stops it mid-flight, reads its notify socket as systemd's watchdog would, and
//! starts it again with the same command line — what `Restart=on-failure` does. The flight
//! must go on to its end with nothing lost and the navigation of the undisturbed flight.
//!
//! - `supervisor-killed` / `supervisor-killed-realtime`: SIGKILL, then started again.
//! - `supervisor-hung`: SIGSTOP; its watchdog pings stop; once `WATCHDOG_USEC` passes without
//!   one the drill kills it (systemd: `WatchdogSignal`, then SIGKILL after `TimeoutAbortSec`)
//!   and starts it again.
//! - `supervisor-gone`: SIGKILL and no supervisor back: the stages stop after the grace
//!   period, and the next start flies anew and removes what was left.
//! - `supervisor-killed-stateless`: without `--state` no stage outlives its supervisor.

use super::{MAX_APOGEE_SHIFT_KM, Outcome, REALTIME_BASE, processes_mentioning};
use crate::graph::{self, GraphOptions};
use crate::plan::runs_root;
use crate::report::Report;
use crate::snapshot::StateDir;
use icd::run::Pace;
use serde_json::json;
use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The watchdog timeout the hung drill's service manager sets (pings due every half of it).
const WATCHDOG: Duration = Duration::from_secs(1);
/// Longest a drill's supervisor may take to be flying: start-up, Go, its first snapshot.
const IN_THE_AIR_TIMEOUT: Duration = Duration::from_secs(20);
/// Longest a drill's flight may take from the restart to its report.
const FLIGHT_TIMEOUT: Duration = Duration::from_secs(180);
/// The grace period of the gone drill (s), and the most the stages may take past it to be
/// gone: a heartbeat period to decide, then their orderly exit (measured 1.5 s here).
const GONE_GRACE_S: f64 = 1.0;
const GONE_EXIT_ALLOWANCE: Duration = Duration::from_secs(4);

/// A drill's scratch folder, removed when the drill ends.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Result<Scratch, String> {
        let dir = std::env::temp_dir().join(format!("hexad-drill-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(Scratch(dir))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A supervisor the drill started; if the drill gives up while it flies, it is continued
/// and interrupted (it stops its stages and cleans up) rather than left behind.
struct SupervisorProcess(Child);

impl SupervisorProcess {
    fn signal(&self, signal: i32) -> Result<(), String> {
        // SAFETY: signalling the child we started (and have not reaped).
        if unsafe { libc::kill(self.0.id() as i32, signal) } == 0 {
            Ok(())
        } else {
            Err(format!("signal {signal} to the supervisor: {}", std::io::Error::last_os_error()))
        }
    }

    /// Its exit code once it has exited, or `None` while it runs.
    fn exited(&mut self) -> Result<Option<Option<i32>>, String> {
        self.0.try_wait().map(|s| s.map(|s| s.code())).map_err(|e| e.to_string())
    }

    fn wait_exit(&mut self, timeout: Duration, mut meanwhile: impl FnMut()) -> Result<Option<i32>, String> {
        let started = Instant::now();
        loop {
            if let Some(code) = self.exited()? {
                return Ok(code);
            }
            if started.elapsed() > timeout {
                return Err(format!("the supervisor did not exit within {timeout:?}"));
            }
            meanwhile();
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for SupervisorProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.signal(libc::SIGCONT);
            let _ = self.signal(libc::SIGINT);
            let _ = self.0.wait();
        }
    }
}

/// The one command line of a drill's flight, for the first start and every next one.
struct Launch {
    exe: PathBuf,
    scenario: PathBuf,
    pace: &'static str,
    state: PathBuf,
    /// `--state` given (all but the stateless drill).
    keeps_state: bool,
    out: PathBuf,
    extra: Vec<String>,
    env: Vec<(String, String)>,
    logs: PathBuf,
}

impl Launch {
    fn new(scratch: &Scratch, opts: &GraphOptions, scenario_text: &str, pace: Pace) -> Result<Launch, String> {
        let scenario = scratch.0.join("scenario.toml");
        std::fs::write(&scenario, scenario_text).map_err(|e| format!("{}: {e}", scenario.display()))?;
        Ok(Launch {
            exe: opts.bin_dir.join("supervisor"),
            scenario,
            pace: if pace == Pace::Fast { "fast" } else { "realtime" },
            state: scratch.0.join("state"),
            keeps_state: true,
            out: scratch.0.join("out"),
            extra: Vec::new(),
            env: Vec::new(),
            logs: scratch.0.clone(),
        })
    }

    /// Starts it (the `n`th start: its stderr kept apart for the evidence).
    fn start(&self, n: u32) -> Result<SupervisorProcess, String> {
        let log = std::fs::File::create(self.logs.join(format!("supervisor-{n}.log"))).map_err(|e| e.to_string())?;
        let mut cmd = Command::new(&self.exe);
        cmd.arg("run").arg(&self.scenario).args(["--pace", self.pace, "--quiet"]);
        if self.keeps_state {
            cmd.arg("--state").arg(&self.state);
        }
        cmd.arg("--out")
            .arg(&self.out)
            .args(&self.extra)
            .envs(self.env.iter().map(|(k, v)| (k, v)))
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .map(SupervisorProcess)
            .map_err(|e| format!("{}: {e}", self.exe.display()))
    }

    /// The last lines a start wrote to stderr (for a failed drill's evidence).
    fn log_tail(&self, n: u32) -> Vec<String> {
        let text = std::fs::read_to_string(self.logs.join(format!("supervisor-{n}.log"))).unwrap_or_default();
        let lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[lines.len().saturating_sub(8)..].to_vec()
    }

    /// Waits until the flight is in the air with its state kept (the first snapshot is
    /// written, the five stages run): its run id.
    fn in_the_air(&self, supervisor: &mut SupervisorProcess) -> Result<String, String> {
        let state = StateDir { dir: self.state.clone() };
        let started = Instant::now();
        loop {
            if state.snapshot_path().exists()
                && let Ok(Some(flight)) = state.flight()
                && processes_mentioning(&flight.run_id).len() == 5
            {
                return Ok(flight.run_id);
            }
            if let Some(code) = supervisor.exited()? {
                return Err(format!("the supervisor exited ({code:?}) before its flight was in the air: {:?}", self.log_tail(1)));
            }
            if started.elapsed() > IN_THE_AIR_TIMEOUT {
                return Err(format!("the flight was not in the air within {IN_THE_AIR_TIMEOUT:?}"));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn report(&self) -> Result<Report, String> {
        let path = self.out.join("report.json");
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// What is left of a run once its flight should be over: stage processes (waited for up to
/// `within`), shared-memory files, and the state folder still naming it.
fn left_behind(run_id: &str, state: &std::path::Path, within: Duration) -> serde_json::Value {
    let started = Instant::now();
    let mut stages = processes_mentioning(run_id);
    while !stages.is_empty() && started.elapsed() < within {
        std::thread::sleep(Duration::from_millis(10));
        stages = processes_mentioning(run_id);
    }
    json!({ "stages": stages, "shm_files": graph::leftover_shm_files(run_id).len(),
            "state_names_a_flight": state.join("flight.json").exists() })
}

fn nothing_left(left: &serde_json::Value) -> bool {
    left["stages"].as_array().is_some_and(|s| s.is_empty()) && left["shm_files"] == 0 && left["state_names_a_flight"] == false
}

/// The verdict on a whole flight flown by two supervisors: completed, every frame of the
/// undisturbed flight navigated and none dropped, one supervisor restart listed, the
/// navigation bit for bit the undisturbed one (so the injection within 1 km, trivially).
fn judge_whole_flight(r: &Report, reference: &Report) -> (bool, serde_json::Value) {
    let restarts: Vec<_> = r.restarts.iter().filter(|x| x.process == "supervisor").collect();
    let others = r.restarts.len() - restarts.len();
    let lost = reference.frames.navigated.saturating_sub(r.frames.navigated);
    let same_navigation = r.nav_digest == reference.nav_digest;
    let apogee_shift_km = match (&r.injection, &reference.injection) {
        (Some(a), Some(b)) => Some(a.error.apogee_km - b.error.apogee_km),
        _ => None,
    };
    let events_lost = r.events.iter().filter(|e| e.kind == "events_lost").count();
    let passed = r.completed
        && lost == 0
        && r.frames.dropped == 0
        && restarts.len() == 1
        && others == 0
        && events_lost == 0
        && same_navigation
        && apogee_shift_km.is_none_or(|d| d.abs() < MAX_APOGEE_SHIFT_KM);
    let restart = restarts.first();
    (
        passed,
        json!({ "completed": r.completed, "frames_navigated": r.frames.navigated, "frames_lost": lost,
                "frames_dropped": r.frames.dropped, "supervisor_restarts": restarts.len(), "other_restarts": others,
                "outage_ms": restart.map(|x| x.restart_ms), "resumed_seq": restart.map(|x| x.resumed_seq),
                "mode": restart.map(|x| x.mode.clone()), "frames_late_in_outage": restart.map(|x| x.frames_late),
                "events_lost": events_lost, "nav_digest": r.nav_digest, "undisturbed_nav_digest": reference.nav_digest,
                "apogee_shift_km": apogee_shift_km }),
    )
}

/// The flight a drill disturbs, and how long after the first snapshot its supervisor dies.
fn flight_of(name: &str, pace: Pace) -> (String, Duration) {
    match pace {
        Pace::Fast => (format!("name = \"{name}\"\n{}", super::BASE), Duration::from_millis(100)),
        Pace::Realtime => (format!("name = \"{name}\"\n{REALTIME_BASE}"), Duration::from_millis(1500)),
    }
}

/// SIGKILL mid-flight, started again with the same command line: the flight goes on.
pub(super) fn killed(name: &str, pace: Pace, opts: &GraphOptions) -> Outcome {
    let (text, after) = flight_of(name, pace);
    // A fault-free or faulted flight navigates the same in both paces: the fast one, in this
    // process, is the reference.
    let reference = super::fly(&text, opts)?;
    let scratch = Scratch::new(name)?;
    let launch = Launch::new(&scratch, opts, &text, pace)?;
    let mut first = launch.start(1)?;
    let run_id = launch.in_the_air(&mut first)?;
    std::thread::sleep(after);
    first.signal(libc::SIGKILL)?;
    first.wait_exit(Duration::from_secs(5), || {})?;
    let flying_on = processes_mentioning(&run_id).len();
    let mut second = launch.start(2)?;
    let code = second.wait_exit(FLIGHT_TIMEOUT, || {})?;
    let left = left_behind(&run_id, &launch.state, Duration::from_secs(5));
    let r = launch.report().map_err(|e| format!("{e} (second supervisor: {:?})", launch.log_tail(2)))?;
    let (whole, flight) = judge_whole_flight(&r, &reference);
    let passed = whole && flying_on == 5 && code == Some(0) && nothing_left(&left);
    let summary = format!(
        "stages flew on ({flying_on} of 5); taken over after {:.0} ms at frame {}, {} lost, navigation {} the undisturbed",
        flight["outage_ms"].as_f64().unwrap_or(f64::NAN),
        flight["resumed_seq"],
        flight["frames_lost"],
        if flight["nav_digest"] == flight["undisturbed_nav_digest"] { "bit for bit" } else { "NOT" }
    );
    Ok((
        passed,
        json!({ "scenario": text, "pace": launch.pace, "run_id": run_id, "killed_after_first_snapshot_ms": after.as_millis() as u64,
                "stages_flying_on": flying_on, "second_exit_code": code, "flight": flight, "left_behind": left,
                "second_log": if passed { Vec::new() } else { launch.log_tail(2) } }),
        summary,
    ))
}

/// What came on the notify socket, with when.
struct NotifySocket {
    socket: UnixDatagram,
    got: Vec<(Instant, String)>,
}

impl NotifySocket {
    fn bind(path: &std::path::Path) -> Result<NotifySocket, String> {
        let socket = UnixDatagram::bind(path).map_err(|e| format!("{}: {e}", path.display()))?;
        socket.set_nonblocking(true).map_err(|e| e.to_string())?;
        Ok(NotifySocket { socket, got: Vec::new() })
    }

    /// Takes what has arrived.
    fn drain(&mut self) {
        let mut buf = [0u8; 4096];
        while let Ok(n) = self.socket.recv(&mut buf) {
            self.got.push((Instant::now(), String::from_utf8_lossy(&buf[..n]).into_owned()));
        }
    }

    fn first(&self, what: &str, after: Instant) -> Option<Instant> {
        self.got.iter().find(|(t, m)| *t >= after && m.lines().any(|l| l == what)).map(|(t, _)| *t)
    }

    fn last(&self, what: &str) -> Option<Instant> {
        self.got.iter().rev().find(|(_, m)| m.lines().any(|l| l == what)).map(|(t, _)| *t)
    }

    fn count(&self, what: &str, from: Instant, to: Instant) -> usize {
        self.got.iter().filter(|(t, m)| *t >= from && *t < to && m.lines().any(|l| l == what)).count()
    }
}

/// SIGSTOP mid-flight under a watchdog: the pings stop, the drill's service manager finds
/// the watchdog expired, kills the supervisor and starts it again; the flight goes on.
pub(super) fn hung(name: &str, opts: &GraphOptions) -> Outcome {
    let (text, after) = flight_of(name, Pace::Realtime);
    let reference = super::fly(&text, opts)?;
    let scratch = Scratch::new(name)?;
    let mut launch = Launch::new(&scratch, opts, &text, Pace::Realtime)?;
    let socket_path = scratch.0.join("notify.sock");
    let mut notify = NotifySocket::bind(&socket_path)?;
    launch.env = vec![
        ("NOTIFY_SOCKET".into(), socket_path.to_string_lossy().into_owned()),
        ("WATCHDOG_USEC".into(), WATCHDOG.as_micros().to_string()),
    ];
    let t0 = Instant::now();
    let mut first = launch.start(1)?;
    let run_id = launch.in_the_air(&mut first)?;
    notify.drain();
    let ready = notify.first("READY=1", t0).ok_or("no READY=1 from a supervisor in the air")?;
    while ready.elapsed() < after {
        notify.drain();
        std::thread::sleep(Duration::from_millis(10));
    }
    let stopped_at = Instant::now();
    first.signal(libc::SIGSTOP)?;
    // The service manager's watchdog: WATCHDOG_USEC without a ping.
    let expired_at = loop {
        notify.drain();
        let last_ping = notify.last("WATCHDOG=1").unwrap_or(ready);
        if last_ping.elapsed() >= WATCHDOG {
            break Instant::now();
        }
        if stopped_at.elapsed() > 5 * WATCHDOG {
            return Err("the watchdog never expired: the stopped supervisor's pings went on".into());
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    // A datagram sent just before the stop may be read after it: 50 ms of slack.
    let pings_while_stopped = notify.count("WATCHDOG=1", stopped_at + Duration::from_millis(50), expired_at);
    let stages_held = processes_mentioning(&run_id).len();
    first.signal(libc::SIGKILL)?;
    first.wait_exit(Duration::from_secs(5), || {})?;
    let restarted_at = Instant::now();
    let mut second = launch.start(2)?;
    let code = second.wait_exit(FLIGHT_TIMEOUT, || notify.drain())?;
    notify.drain();
    let second_ready = notify.first("READY=1", restarted_at);
    let second_pings = notify.count("WATCHDOG=1", restarted_at, Instant::now());
    let stopping = notify.first("STOPPING=1", restarted_at).is_some();
    let left = left_behind(&run_id, &launch.state, Duration::from_secs(5));
    let r = launch.report().map_err(|e| format!("{e} (second supervisor: {:?})", launch.log_tail(2)))?;
    let (whole, flight) = judge_whole_flight(&r, &reference);
    let expired_after_ms = expired_at.duration_since(stopped_at).as_secs_f64() * 1e3;
    let passed = whole
        && pings_while_stopped == 0
        && expired_after_ms <= WATCHDOG.as_secs_f64() * 1e3 + 50.0
        && stages_held == 5
        && second_ready.is_some()
        && second_pings > 0
        && stopping
        && code == Some(0)
        && nothing_left(&left);
    let summary = format!(
        "pings stopped, watchdog expired {expired_after_ms:.0} ms after the stop; started again: READY {}, {} lost, navigation {} the undisturbed",
        if second_ready.is_some() { "again" } else { "MISSING" },
        flight["frames_lost"],
        if flight["nav_digest"] == flight["undisturbed_nav_digest"] { "bit for bit" } else { "NOT" }
    );
    Ok((
        passed,
        json!({ "scenario": text, "pace": "realtime", "run_id": run_id, "watchdog_usec": WATCHDOG.as_micros() as u64,
                "stopped_after_ready_ms": after.as_millis() as u64, "pings_while_stopped": pings_while_stopped,
                "watchdog_expired_after_stop_ms": expired_after_ms, "stages_while_stopped": stages_held,
                "second_ready": second_ready.is_some(), "second_pings": second_pings, "stopping": stopping,
                "second_exit_code": code, "flight": flight, "left_behind": left,
                "second_log": if passed { Vec::new() } else { launch.log_tail(2) } }),
        summary,
    ))
}

/// SIGKILL and no supervisor back: the stages fly on through the grace period, then stop;
/// the next start flies a new flight and removes the abandoned run's files.
pub(super) fn gone(name: &str, opts: &GraphOptions) -> Outcome {
    let scratch = Scratch::new(name)?;
    let mut launch = Launch::new(&scratch, opts, &format!("name = \"{name}\"\nprofile = \"static\"\nduration_s = 60.0\n"), Pace::Realtime)?;
    launch.extra = vec!["--supervisor-grace-s".into(), GONE_GRACE_S.to_string()];
    let mut first = launch.start(1)?;
    let run_id = launch.in_the_air(&mut first)?;
    let run_dir = runs_root().join(&run_id);
    first.signal(libc::SIGKILL)?;
    first.wait_exit(Duration::from_secs(5), || {})?;
    let killed_at = Instant::now();
    std::thread::sleep(Duration::from_secs_f64(GONE_GRACE_S * 0.7));
    let flying_in_grace = processes_mentioning(&run_id).len();
    let within = Duration::from_secs_f64(GONE_GRACE_S) + GONE_EXIT_ALLOWANCE;
    let mut stages = processes_mentioning(&run_id);
    while !stages.is_empty() && killed_at.elapsed() < within {
        std::thread::sleep(Duration::from_millis(10));
        stages = processes_mentioning(&run_id);
    }
    let gone_after_ms = killed_at.elapsed().as_secs_f64() * 1e3;
    // The next start, the same command line (the file now a short flight).
    std::fs::write(&launch.scenario, format!("name = \"{name}\"\nprofile = \"static\"\nduration_s = 1.0\n")).map_err(|e| e.to_string())?;
    let mut next = launch.start(2)?;
    let code = next.wait_exit(FLIGHT_TIMEOUT, || {})?;
    let fresh = launch.report().map(|r| r.restarts.is_empty() && r.completed).unwrap_or(false);
    let cleaned = !run_dir.exists() && graph::leftover_shm_files(&run_id).is_empty();
    let passed = flying_in_grace == 5 && stages.is_empty() && code == Some(0) && fresh && cleaned;
    Ok((
        passed,
        json!({ "run_id": run_id, "grace_s": GONE_GRACE_S, "stages_flying_in_grace": flying_in_grace, "orphans": stages,
                "stages_gone_after_ms": gone_after_ms, "next_exit_code": code, "next_is_a_new_flight": fresh,
                "abandoned_run_cleaned": cleaned }),
        format!(
            "stages flew on through the {GONE_GRACE_S} s grace, gone {} ms after the kill; next start a new flight, old run cleaned: {cleaned}",
            gone_after_ms.round()
        ),
    ))
}

/// Without `--state` (the desktop): no stage outlives its supervisor, the next run is clean.
pub(super) fn killed_stateless(opts: &GraphOptions) -> Outcome {
    let scratch = Scratch::new("stateless")?;
    let mut launch = Launch::new(&scratch, opts, "name = \"long\"\nprofile = \"static\"\nduration_s = 60.0\n", Pace::Realtime)?;
    launch.keeps_state = false;
    let before: std::collections::BTreeSet<_> =
        std::fs::read_dir(runs_root()).map(|rd| rd.flatten().map(|e| e.file_name()).collect()).unwrap_or_default();
    let mut child = launch.start(1)?;
    // Its run folder, and its five stages running.
    let started = Instant::now();
    let run_id = loop {
        let found = std::fs::read_dir(runs_root())
            .ok()
            .and_then(|rd| rd.flatten().find(|e| !before.contains(&e.file_name()) && e.path().join("run.json").exists()))
            .map(|e| e.file_name().to_string_lossy().to_string());
        if let Some(id) = found.filter(|id| processes_mentioning(id).len() == 5) {
            break id;
        }
        if started.elapsed() > IN_THE_AIR_TIMEOUT {
            return Err(format!("the flight to kill did not start: {:?}", launch.log_tail(1)));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    std::thread::sleep(Duration::from_millis(300));
    let killed_at = Instant::now();
    child.signal(libc::SIGKILL)?;
    child.wait_exit(Duration::from_secs(5), || {})?;
    let mut orphans = processes_mentioning(&run_id);
    while !orphans.is_empty() && killed_at.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
        orphans = processes_mentioning(&run_id);
    }
    let gone_ms = killed_at.elapsed().as_secs_f64() * 1e3;
    let stale_before = !graph::leftover_shm_files(&run_id).is_empty();
    // The next run removes what the killed one left (once its folder is 2 s old).
    std::thread::sleep(Duration::from_millis(2100));
    let cleaned = graph::clean_stale_runs();
    let clean = !runs_root().join(&run_id).exists() && graph::leftover_shm_files(&run_id).is_empty();
    Ok((
        orphans.is_empty() && clean,
        json!({ "run_id": run_id, "orphans": orphans, "stages_gone_after_ms": gone_ms, "stale_shm_left": stale_before,
                "cleaned_by_next_run": cleaned.contains(&run_id), "clean_afterwards": clean }),
        format!("no orphan {} ms after the kill; stale files removed by the next run: {clean}", gone_ms.round()),
    ))
}
