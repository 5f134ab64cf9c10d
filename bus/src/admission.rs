//! Who belongs to the graph, and what a port of a process outside it may do.
//!
//! A member of a run's graph is one of its supervisors (the pids in the run folder's
//! `supervisor.pid`: the first that launched it, then each one started again that adopted
//! the flight, DESIGN §12), a process a supervisor started (its parent pid), or a stage a
//! supervisor listed in the folder's `stages.pid` (an adopted stage's parent is no longer a
//! supervisor). These are facts the kernel keeps and files only the run's supervisors
//! write, not names: another process of the same user can name its iceoryx2 node like a
//! stage, but cannot make itself a supervisor's child.
//!
//! What a foreign port gets (BU-8, `bus/DESIGN.md`):
//! * a foreign **subscriber** on a frame stream is given frames while it keeps up, and
//!   nothing once its buffer is full: a publisher never waits for it (to it the stream is
//!   safe-overflow), so a paused observer — a debugger, a slow monitor — cannot stall the
//!   flight;
//! * what a foreign **publisher** sends (a frame, an event, a heartbeat, a command) is
//!   dropped on receipt and counted, never used;
//! * the supervisor names every foreign port it finds in a `foreign_port` event.
//!
//! Verdicts are kept per port id (iceoryx2 port ids are never reused), so a process is
//! looked up once per port, not per frame.

use std::sync::Mutex;

/// The graph of one run, by process id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Membership {
    /// Every supervisor of the run, the current one last.
    pub supervisor_pids: Vec<u32>,
    /// The stages the supervisors listed (needed once a stage outlived the one that
    /// started it).
    pub stage_pids: Vec<u32>,
    /// Where the lists are read again when a process is not on them (None: fixed).
    run_dir: Option<std::path::PathBuf>,
}

/// The pids in a file, one per line (none: no file).
fn pids_in(path: &std::path::Path) -> Result<Vec<u32>, String> {
    match std::fs::read_to_string(path) {
        Ok(text) => text
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| l.trim().parse().map_err(|e| format!("{}: {e}", path.display())))
            .collect(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}

/// The parent of a process, from `/proc/<pid>/stat` (None: it is gone).
pub fn parent_of(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name is in parentheses and may hold spaces: the fields after the last ')'
    // are state, ppid, …
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(1)?.parse().ok()
}

/// Whether process `pid` exists (signal 0 asks without sending; a process of another user
/// exists too). A zombie, exited but not reaped, still does.
pub fn process_exists(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks that the process exists.
    pid > 0 && (unsafe { libc::kill(pid as i32, 0) } == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM))
}

/// The command name of a process (for the events that name a foreign one).
pub fn command_of(pid: u32) -> String {
    std::fs::read_to_string(format!("/proc/{pid}/comm")).map_or_else(|_| "?".to_string(), |c| c.trim().to_string())
}

impl Membership {
    /// A graph of one supervisor and its children.
    pub fn of_supervisor(pid: u32) -> Membership {
        Membership { supervisor_pids: vec![pid], stage_pids: Vec::new(), run_dir: None }
    }

    /// The graph of the run whose private folder is `run_dir`: its supervisor wrote its pid
    /// there before any port of the run existed.
    pub fn of_run(run_dir: &std::path::Path) -> Result<Membership, String> {
        let mut m = Membership { supervisor_pids: Vec::new(), stage_pids: Vec::new(), run_dir: Some(run_dir.to_path_buf()) };
        m.reload()?;
        if m.supervisor_pids.is_empty() {
            return Err(format!("{}: no supervisor pid", run_dir.join("supervisor.pid").display()));
        }
        Ok(m)
    }

    /// Reads the run folder's lists again (a supervisor was started again, or a stage).
    fn reload(&mut self) -> Result<(), String> {
        let Some(dir) = &self.run_dir else { return Ok(()) };
        self.supervisor_pids = pids_in(&dir.join("supervisor.pid"))?;
        self.stage_pids = pids_in(&dir.join("stages.pid"))?;
        Ok(())
    }

    /// The supervisor now in charge (the last to adopt the flight).
    pub fn supervisor_pid(&self) -> u32 {
        self.supervisor_pids.last().copied().unwrap_or(0)
    }

    /// Whether process `pid` belongs to the graph, by the lists as they are.
    pub fn is_member(&self, pid: u32) -> bool {
        self.supervisor_pids.contains(&pid)
            || self.stage_pids.contains(&pid)
            || parent_of(pid).is_some_and(|p| self.supervisor_pids.contains(&p))
    }

    /// Whether process `pid` belongs to the graph, reading the lists again if it is not on
    /// them (once per port: verdicts are kept).
    fn is_member_now(&mut self, pid: u32) -> bool {
        if self.is_member(pid) {
            return true;
        }
        if let Err(e) = self.reload() {
            tracing::warn!("the run's members cannot be read again: {e}");
        }
        self.is_member(pid)
    }
}

/// What is known of a port.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Member,
    /// Outside the graph: the process that holds it.
    Foreign {
        pid: u32,
    },
}

/// The verdicts of a process's ports on the ports they meet, kept once made.
#[derive(Debug)]
pub struct Admission {
    /// The members and, per port met, its verdict and its holder's pid.
    state: Mutex<(Membership, Vec<(u128, Verdict, Option<u32>)>)>,
}

impl Admission {
    pub fn new(membership: Membership) -> Admission {
        // Room for every port a flight sees (restarts included) before it grows (BU-9).
        Admission { state: Mutex::new((membership, Vec::with_capacity(256))) }
    }

    pub fn membership(&self) -> Membership {
        self.state.lock().unwrap_or_else(|p| p.into_inner()).0.clone()
    }

    /// The process holding port `port_id`, if a verdict on it was made (no lookup).
    pub fn holder(&self, port_id: u128) -> Option<u32> {
        let state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        state.1.iter().find(|(id, _, _)| *id == port_id).and_then(|(_, _, pid)| *pid)
    }

    /// The verdict on port `port_id`, whose holder `pid_of` finds (None: the port is gone,
    /// or its process cannot be told; it is then taken for a member, never silently
    /// starved, and asked about again next time).
    pub fn verdict(&self, port_id: u128, pid_of: impl FnOnce() -> Option<u32>) -> Verdict {
        let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let (membership, known) = &mut *state;
        if let Some((_, v, _)) = known.iter().find(|(id, _, _)| *id == port_id) {
            return *v;
        }
        let Some(pid) = pid_of() else { return Verdict::Member };
        let v = if membership.is_member_now(pid) { Verdict::Member } else { Verdict::Foreign { pid } };
        if let Verdict::Foreign { pid } = v {
            tracing::warn!(pid, command = %command_of(pid), "a port of a process outside the graph: it is never waited for, and what it sends is not used");
        }
        known.push((port_id, v, Some(pid)));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_supervisor_and_its_children_are_members_and_no_one_else() {
        let me = std::process::id();
        let m = Membership::of_supervisor(me);
        assert!(m.is_member(me));
        let mut child = std::process::Command::new("sleep").arg("5").spawn().unwrap();
        assert!(m.is_member(child.id()), "a child of the supervisor");
        // Our parent (the test harness's) is not our child, nor is init.
        assert!(!m.is_member(parent_of(me).unwrap()));
        assert!(!m.is_member(1));
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(!m.is_member(child.id()), "a process that is gone");
    }

    #[test]
    fn a_verdict_is_made_once_per_port() {
        let a = Admission::new(Membership::of_supervisor(std::process::id()));
        let mut asked = 0;
        assert_eq!(
            a.verdict(7, || {
                asked += 1;
                Some(1)
            }),
            Verdict::Foreign { pid: 1 }
        );
        assert_eq!(a.verdict(7, || unreachable!("kept")), Verdict::Foreign { pid: 1 });
        assert_eq!(a.verdict(8, || Some(std::process::id())), Verdict::Member);
        // A port whose holder cannot be found is not starved, and asked about again.
        assert_eq!(a.verdict(9, || None), Verdict::Member);
        assert_eq!(a.verdict(9, || Some(1)), Verdict::Foreign { pid: 1 });
        assert_eq!(asked, 1);
    }

    #[test]
    fn a_run_folder_lists_every_supervisor_and_the_stages_they_left_behind() {
        let dir = std::env::temp_dir().join(format!("hexad-members-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let me = std::process::id();
        // A first supervisor, gone, then us.
        let mut gone = std::process::Command::new("true").spawn().unwrap();
        gone.wait().unwrap();
        std::fs::write(dir.join("supervisor.pid"), format!("{}\n{me}", gone.id())).unwrap();
        let mut stage = std::process::Command::new("sleep").arg("5").spawn().unwrap();
        let mut orphan = std::process::Command::new("sleep").arg("5").spawn().unwrap();
        let mut m = Membership::of_run(&dir).unwrap();
        assert_eq!(m.supervisor_pid(), me, "the one in charge is the last");
        assert!(m.is_member(stage.id()), "a child of a supervisor");
        // A process on no list and no supervisor's child: our own parent.
        let stranger = parent_of(me).unwrap();
        assert!(!m.is_member_now(stranger));
        // Listed as a stage later (an adopted stage is no supervisor's child): read again.
        std::fs::write(dir.join("stages.pid"), format!("{stranger}\n")).unwrap();
        assert!(!m.is_member(stranger), "not before the lists are read again");
        assert!(m.is_member_now(stranger));
        for c in [&mut stage, &mut orphan] {
            c.kill().unwrap();
            c.wait().unwrap();
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
