//! `supervisor top [RUN]`: a live terminal monitor of a running graph (issue 15 point 5).
//!
//! It attaches read-only to the run's status service (`icd::status`): one subscriber,
//! safe-overflow, woken by no one — it polls at [`REFRESH`] — so it can neither slow nor
//! block any stream, and what it shows is only ever what the run's supervisor published
//! (a sample from a publisher outside the graph is dropped by the inbox, `bus::admission`).
//! A supervisor that takes the flight over publishes on the same service: the monitor
//! carries on. When the flight is over it detaches at once (the supervisor is about to
//! remove the run's files) and keeps the last page until q.

pub mod view;

use bus::admission::process_exists;
use bus::{Bus, Connect, Inbox, signals};
use icd::status::{FlightPhase, StatusFrame};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How often the page is drawn again (and the status read).
pub const REFRESH: Duration = Duration::from_millis(100);
/// No status for this long (some periods) is said on the page.
const SILENCE_SAID: Duration = Duration::from_millis(1000);
/// How often the subscriber attaches to a new publisher (a supervisor that took over).
const CONNECT_EVERY: Duration = Duration::from_millis(500);

/// A run the monitor can attach to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunFolder {
    pub run_id: String,
    pub dir: PathBuf,
}

/// The supervisor in charge of a run folder (the last of its `supervisor.pid`).
fn supervisor_of(dir: &Path) -> Option<u32> {
    bus::admission::Membership::of_run(dir).ok().map(|m| m.supervisor_pid())
}

/// The runs under `root` whose supervisor is alive (a folder a killed supervisor left is
/// not one), by run id.
pub fn running(root: &Path) -> Vec<RunFolder> {
    let Ok(entries) = std::fs::read_dir(root) else { return Vec::new() };
    let mut runs: Vec<RunFolder> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|dir| dir.join("run.json").exists() && supervisor_of(dir).is_some_and(process_exists))
        .map(|dir| RunFolder { run_id: dir.file_name().unwrap_or_default().to_string_lossy().into_owned(), dir })
        .collect();
    runs.sort_by(|a, b| a.run_id.cmp(&b.run_id));
    runs
}

/// The run to attach to: `named` (a run id under `root`, or a run folder's path), or the
/// one running. An error names what was looked for and what is there.
pub fn pick(root: &Path, named: Option<&str>) -> Result<RunFolder, String> {
    let Some(name) = named else {
        let runs = running(root);
        return match runs.as_slice() {
            [one] => Ok(one.clone()),
            [] => Err(format!("no flight is running under {} (HEXAD_RUNS_DIR): nothing to attach to", root.display())),
            many => Err(format!(
                "{} flights are running under {}: {}; name one (supervisor top RUN)",
                many.len(),
                root.display(),
                many.iter().map(|r| r.run_id.as_str()).collect::<Vec<_>>().join(", ")
            )),
        };
    };
    let as_path = Path::new(name);
    let dir = if as_path.join("run.json").exists() { as_path.to_path_buf() } else { root.join(name) };
    if !dir.join("run.json").exists() {
        return Err(format!(
            "{name}: no run folder (looked for {} and {})",
            as_path.join("run.json").display(),
            root.join(name).join("run.json").display()
        ));
    }
    match supervisor_of(&dir) {
        Some(pid) if process_exists(pid) => {}
        Some(pid) => return Err(format!("{}: the flight is not running (its supervisor, pid {pid}, is gone)", dir.display())),
        None => return Err(format!("{}: no supervisor pid", dir.join("supervisor.pid").display())),
    }
    let run_id = dir.file_name().unwrap_or_default().to_string_lossy().into_owned();
    Ok(RunFolder { run_id, dir })
}

/// The attachment: this process's node of the run and its status subscriber.
struct Attached {
    inbox: Inbox<StatusFrame>,
    _bus: Bus,
    connected_at: Instant,
}

impl Attached {
    fn open(run: &RunFolder) -> Result<Attached, String> {
        let bus = Bus::open(&run.run_id, &run.dir, &format!("top-{}", std::process::id())).map_err(|e| e.to_string())?;
        let inbox = bus.inbox::<StatusFrame>(&icd::services::STATUS).map_err(|e| e.to_string())?;
        inbox.connect().map_err(|e| e.to_string())?;
        Ok(Attached { inbox, _bus: bus, connected_at: Instant::now() })
    }

    /// The newest status waiting, if any.
    fn latest(&mut self) -> Result<Option<StatusFrame>, String> {
        if self.connected_at.elapsed() >= CONNECT_EVERY {
            self.inbox.connect().map_err(|e| e.to_string())?;
            self.connected_at = Instant::now();
        }
        let mut latest = None;
        self.inbox.drain(|s| latest = Some(*s)).map_err(|e| e.to_string())?;
        Ok(latest)
    }
}

/// What the loop knows between pages.
struct Monitor {
    run: RunFolder,
    attached: Option<Attached>,
    status: Option<StatusFrame>,
    last_heard: Instant,
    note: String,
}

impl Monitor {
    /// Reads the status and says what the page should say of it.
    fn poll(&mut self) -> Result<(), String> {
        let Some(a) = self.attached.as_mut() else { return Ok(()) };
        if let Some(s) = a.latest()? {
            self.status = Some(s);
            self.last_heard = Instant::now();
            self.note.clear();
            if s.phase() == FlightPhase::Over {
                // The supervisor removes the run's files next: let go of ours first.
                self.attached = None;
                self.note = "the flight is over: detached (q to leave)".to_string();
                // Not info: the page is on the terminal stderr shares.
                tracing::debug!(run = %self.run.run_id, "the flight is over: detached");
            }
            return Ok(());
        }
        if !self.run.dir.exists() {
            self.attached = None;
            self.note = "the run's folder is gone: detached (q to leave)".to_string();
            return Ok(());
        }
        let quiet = self.last_heard.elapsed().as_secs_f64();
        let who = || {
            supervisor_of(&self.run.dir)
                .filter(|p| process_exists(*p))
                .map_or("its supervisor is gone".to_string(), |p| format!("supervisor pid {p}"))
        };
        self.note = match &self.status {
            None => format!("waiting for the supervisor's first status ({quiet:.1} s; {})", who()),
            Some(_) if quiet >= SILENCE_SAID.as_secs_f64() => format!("no status for {quiet:.1} s ({})", who()),
            Some(_) => String::new(),
        };
        Ok(())
    }
}

/// Whether a key asks to leave: q, Esc, or Ctrl-C (raw mode turns it into a key).
fn leaves(code: KeyCode, modifiers: KeyModifiers) -> bool {
    matches!(code, KeyCode::Char('q') | KeyCode::Esc) || (code == KeyCode::Char('c') && modifiers.contains(KeyModifiers::CONTROL))
}

/// Runs the monitor until q, Ctrl-C or SIGTERM/SIGINT; the terminal is given back as it
/// was on every way out.
pub fn run(run: RunFolder) -> Result<(), String> {
    signals::install();
    let attached = Attached::open(&run)?;
    tracing::info!(run = %run.run_id, "attached to the run's status");
    let mut m = Monitor { run, attached: Some(attached), status: None, last_heard: Instant::now(), note: String::new() };
    let mut terminal = ratatui::try_init().map_err(|e| format!("the terminal: {e}"))?;
    let shown = (|| -> Result<(), String> {
        loop {
            m.poll()?;
            let view = view::View { run_id: &m.run.run_id, status: m.status.as_ref(), note: &m.note };
            terminal.draw(|f| view::draw(f, &view)).map_err(|e| format!("drawing: {e}"))?;
            if signals::terminated() {
                return Ok(());
            }
            if event::poll(REFRESH).map_err(|e| format!("the terminal: {e}"))?
                && let Event::Key(k) = event::read().map_err(|e| format!("the terminal: {e}"))?
                && k.kind == KeyEventKind::Press
                && leaves(k.code, k.modifiers)
            {
                return Ok(());
            }
        }
    })();
    ratatui::restore();
    // Detached: the node and its port go with `m`.
    drop(m);
    shown
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_runs_with_a_live_supervisor_are_running_and_one_is_picked_alone() {
        let root = std::env::temp_dir().join(format!("hexad-top-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let live = root.join("live-run");
        let stale = root.join("stale-run");
        for d in [&live, &stale] {
            std::fs::create_dir_all(d).unwrap();
            std::fs::write(d.join("run.json"), "{}").unwrap();
        }
        let mut gone = std::process::Command::new("true").spawn().unwrap();
        gone.wait().unwrap();
        // A take-over: the one in charge is the last pid.
        std::fs::write(live.join("supervisor.pid"), format!("{}\n{}", gone.id(), std::process::id())).unwrap();
        std::fs::write(stale.join("supervisor.pid"), format!("{}\n", gone.id())).unwrap();
        std::fs::create_dir_all(root.join("not-a-run")).unwrap();
        let runs = running(&root);
        assert_eq!(runs, vec![RunFolder { run_id: "live-run".into(), dir: live.clone() }]);
        assert_eq!(pick(&root, None).unwrap().run_id, "live-run");
        assert_eq!(pick(&root, Some("live-run")).unwrap().dir, live);
        assert_eq!(pick(&root, Some(live.to_str().unwrap())).unwrap().run_id, "live-run", "by its folder");
        let e = pick(&root, Some("stale-run")).unwrap_err();
        assert!(e.contains("not running") && e.contains(&gone.id().to_string()), "{e}");
        let e = pick(&root, Some("nope")).unwrap_err();
        assert!(e.contains("nope: no run folder"), "{e}");
        // Two running: name one.
        std::fs::write(stale.join("supervisor.pid"), format!("{}\n", std::process::id())).unwrap();
        let e = pick(&root, None).unwrap_err();
        assert!(e.contains("2 flights are running") && e.contains("live-run, stale-run"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
        let e = pick(&root, None).unwrap_err();
        assert!(e.contains("no flight is running under"), "{e}");
    }

    #[test]
    fn q_escape_and_ctrl_c_leave_and_nothing_else_does() {
        assert!(leaves(KeyCode::Char('q'), KeyModifiers::NONE));
        assert!(leaves(KeyCode::Esc, KeyModifiers::NONE));
        assert!(leaves(KeyCode::Char('c'), KeyModifiers::CONTROL));
        assert!(!leaves(KeyCode::Char('c'), KeyModifiers::NONE));
        assert!(!leaves(KeyCode::Char('x'), KeyModifiers::CONTROL));
    }
}
