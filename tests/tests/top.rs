//! `supervisor top` (issue 15 point 5) under tmux, against a realtime flight: the page it
//! draws is the flight's (the stages' real pids, frames that advance), it detaches on q and
//! on Ctrl-C, a monitor stopped dead holds nothing up, and a flight that ends under it is
//! said and let go of — nothing left behind. tmux is installed from Debian's packages when
//! the machine has none (the test's own set-up, as the flight-log tests install their
//! independent reader).

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// A tmux server of this test's own (its socket in the test folder), killed when dropped.
struct Tmux {
    socket: PathBuf,
}

impl Tmux {
    fn start(tmp: &Path) -> Tmux {
        ensure_tmux();
        Tmux { socket: tmp.join("tmux.sock") }
    }

    fn cmd(&self) -> Command {
        let mut c = Command::new("tmux");
        c.arg("-S").arg(&self.socket);
        c
    }

    /// A window `name` of 150 × 45 running `shell` (sh -c).
    fn window(&self, name: &str, shell: &str) {
        let ok = self.cmd().args(["new-session", "-d", "-s", name, "-x", "150", "-y", "45", shell]).status().unwrap();
        assert!(ok.success(), "tmux new-session {name}");
    }

    fn screen(&self, name: &str) -> String {
        let out = self.cmd().args(["capture-pane", "-p", "-t", name]).output().unwrap();
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// The monitor's process: the child of the window's shell.
    fn monitor_pid(&self, name: &str) -> i32 {
        let out = self.cmd().args(["list-panes", "-t", name, "-F", "#{pane_pid}"]).output().unwrap();
        let shell: i32 = String::from_utf8_lossy(&out.stdout).trim().parse().expect("the window's shell");
        let kids = children_of(shell);
        kids.iter().find(|(_, cmd)| cmd.contains(" top")).unwrap_or_else(|| panic!("no monitor under the shell: {kids:?}")).0
    }

    fn keys(&self, name: &str, keys: &str) {
        assert!(self.cmd().args(["send-keys", "-t", name, keys]).status().unwrap().success());
    }

    /// Waits until the window shows what `f` looks for; the screen it last saw.
    fn wait_for(&self, name: &str, timeout: Duration, mut f: impl FnMut(&str) -> bool) -> Result<String, String> {
        let mut last = String::new();
        if wait_until(timeout, || {
            last = self.screen(name);
            f(&last)
        }) {
            Ok(last)
        } else {
            Err(last)
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.cmd().arg("kill-server").stderr(Stdio::null()).status();
    }
}

fn ensure_tmux() {
    if Command::new("tmux").arg("-V").output().is_ok_and(|o| o.status.success()) {
        return;
    }
    let apt = |args: &[&str]| Command::new("apt-get").args(args).stdout(Stdio::null()).status().is_ok_and(|s| s.success());
    assert!(apt(&["update"]) && apt(&["install", "-y", "tmux"]), "tmux could not be installed (apt-get install tmux)");
}

/// The first "frame N of M" on a page.
fn frame_shown(screen: &str) -> Option<u64> {
    let at = screen.find("· frame ")? + "· frame ".len();
    screen[at..].split_whitespace().next()?.parse().ok()
}

/// The pid column of a stage's row on the page.
fn pid_shown(screen: &str, stage: &str) -> Option<i32> {
    let row = screen.lines().find(|l| l.trim_start_matches('│').starts_with(stage))?;
    row.trim_start_matches('│').split_whitespace().nth(2)?.parse().ok()
}

#[test]
fn top_shows_a_live_flight_detaches_on_q_and_ctrl_c_and_holds_nothing_up() {
    let _alone = fly_alone();
    let tmp = TempDir::new("top");
    let scenario = tmp.path().join("stand.toml");
    // 11 s: what the monitors do below takes ~6 s of it (an attach, 200 frames, a 2-s stop,
    // a detach, a second attach), and the second must attach before the flight ends.
    std::fs::write(&scenario, "name = \"stand\"\nprofile = \"static\"\nduration_s = 11.0\n").unwrap();
    // The undisturbed flight (fast pace navigates a fault-free flight as realtime does).
    let reference = tmp.path().join("ref");
    let st = supervisor_cmd(tmp.path())
        .args(["run", scenario.to_str().unwrap(), "--quiet", "--out"])
        .arg(&reference)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());

    // No flight running: nothing to attach to, exit 2 saying so.
    let none = supervisor_cmd(tmp.path()).arg("top").output().unwrap();
    assert_eq!(none.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&none.stderr).contains("no flight is running under"), "{none:?}");

    let out = tmp.path().join("out");
    let child = supervisor_cmd(tmp.path())
        .args(["run", scenario.to_str().unwrap(), "--pace", "realtime", "--quiet", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let supervisor_pid = child.id() as i32;
    let mut flight = StopOnDrop(child);
    let (run_id, run_dir) = wait_for_run_dir(tmp.path(), Duration::from_secs(10));
    let tmux = Tmux::start(tmp.path());
    let top = format!("env HEXAD_RUNS_DIR={} RUST_LOG=warn {}", tmp.path().join("r").display(), exe("supervisor").display());
    // No run named: it picks the one running.
    tmux.window("a", &format!("{top} top 2>{}; echo \"top exited $?\"; sleep 60", tmp.path().join("a.err").display()));
    let page = tmux
        .wait_for("a", Duration::from_secs(10), |s| s.contains("flying") && frame_shown(s).is_some_and(|n| n > 0))
        .unwrap_or_else(|s| panic!("no live page:\n{s}"));
    assert!(page.contains(&format!("run {run_id}")) && page.contains("realtime 400 Hz"), "{page}");
    // The stages it shows are the flight's processes.
    let children = children_of(supervisor_pid);
    for stage in icd::stage::Stage::GRAPH {
        let pid = pid_shown(&page, stage.name()).unwrap_or_else(|| panic!("no pid for {stage}:\n{page}"));
        assert!(
            children.iter().any(|(p, cmd)| *p == pid && cmd.contains(&stage.executable())),
            "{stage} pid {pid} is not its process: {children:?}"
        );
    }
    for word in ["sensors (latest correction)", "altitude", "inclination", "latest events"] {
        assert!(page.contains(word), "{word}:\n{page}");
    }
    // Live: the frame count moves on (≈ 400 a second).
    let first = frame_shown(&page).unwrap();
    let later = tmux
        .wait_for("a", Duration::from_secs(5), |s| frame_shown(s).is_some_and(|n| n >= first + 200))
        .unwrap_or_else(|s| panic!("frozen at {first}:\n{s}"));
    assert!(later.contains("running"), "{later}");

    // A monitor stopped dead for 2 s (a suspended terminal, a debugger) holds up nothing:
    // its status buffer overflows, the supervisor never waits for it. Were the supervisor
    // held up for those 2 s, the 800 navigation outputs due meanwhile would all reach it late.
    // (Planted — a status stream that waits for its readers, the monitor's port judged the
    // graph's own — 614 came late and this failed; here a flight has tens at most.)
    let top_pid = tmux.monitor_pid("a");
    // SAFETY: signalling the monitor this test started.
    unsafe { libc::kill(top_pid, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: as above.
    unsafe { libc::kill(top_pid, libc::SIGCONT) };
    let shown_before = frame_shown(&tmux.screen("a")).unwrap_or(0);
    tmux.wait_for("a", Duration::from_secs(3), |s| frame_shown(s).is_some_and(|n| n > shown_before))
        .unwrap_or_else(|s| panic!("not live again:\n{s}"));

    // q detaches, and the terminal is given back.
    tmux.keys("a", "q");
    let gone =
        tmux.wait_for("a", Duration::from_secs(5), |s| s.contains("top exited")).unwrap_or_else(|s| panic!("q did not detach:\n{s}"));
    assert!(gone.contains("top exited 0") && !gone.contains("stages"), "{gone}");

    // A second one, by run id, stays to the end: it says the flight is over and lets go.
    tmux.window("b", &format!("{top} top {run_id} 2>{}; echo \"top exited $?\"; sleep 60", tmp.path().join("b.err").display()));
    tmux.wait_for("b", Duration::from_secs(10), |s| s.contains("flying")).unwrap_or_else(|s| panic!("no page by run id:\n{s}"));
    let status = flight.0.wait().unwrap();
    assert!(status.success(), "the flight under the monitor: {status}");
    let over = tmux.wait_for("b", Duration::from_secs(5), |s| s.contains("the flight is over: detached")).unwrap_or_else(|s| panic!("{s}"));
    assert!(over.contains("over") && frame_shown(&over) == Some(4400), "the last page is the whole flight's:\n{over}");
    tmux.keys("b", "C-c");
    tmux.wait_for("b", Duration::from_secs(5), |s| s.contains("top exited 0")).unwrap_or_else(|s| panic!("Ctrl-C did not leave:\n{s}"));

    // The flight was the undisturbed one, no port of the monitors was a foreign one, and
    // the run's files are gone.
    let read = |dir: &Path| read_json(&dir.join("report.json"));
    let (r, reference) = (read(&out), read(&reference));
    assert_eq!(r["nav_digest"], reference["nav_digest"]);
    assert_eq!((r["frames"]["navigated"].as_u64(), r["frames"]["dropped"].as_u64()), (Some(4400), Some(0)));
    let kinds: Vec<&str> = r["events"].as_array().unwrap().iter().filter_map(|e| e["kind"].as_str()).collect();
    assert!(!kinds.iter().any(|k| *k == "foreign_port" || *k == "frame_gap" || *k == "events_lost"), "{kinds:?}");
    let late = r["frames_late"].as_u64().expect("frames_late in the report");
    assert!(late < 400, "{late} outputs late: the supervisor was held up");
    assert!(!run_dir.exists() && supervisor::graph::leftover_shm_files(&run_id).is_empty(), "the run's files are left");
    for err in ["a.err", "b.err"] {
        let text = std::fs::read_to_string(tmp.path().join(err)).unwrap_or_default();
        // "already removed": the run's files went before the monitor let go of them (seen
        // before the supervisor gave its observers time to leave).
        assert!(!text.contains("ERROR") && !text.contains("panicked") && !text.contains("already removed"), "{err}: {text}");
    }
}

#[test]
fn a_run_that_is_not_there_or_not_running_is_refused_naming_it() {
    let tmp = TempDir::new("top-bad");
    let out = supervisor_cmd(tmp.path()).args(["top", "nope"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope: no run folder"), "{out:?}");
    // A folder a killed supervisor left: not running.
    let stale = tmp.path().join("r/stale");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("run.json"), "{}").unwrap();
    let mut gone = Command::new("true").spawn().unwrap();
    gone.wait().unwrap();
    std::fs::write(stale.join("supervisor.pid"), gone.id().to_string()).unwrap();
    let out = supervisor_cmd(tmp.path()).args(["top", "stale"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("is not running"), "{out:?}");
}
