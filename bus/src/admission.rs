//! Who belongs to the graph, and what a port of a process outside it may do.
//!
//! A member of a run's graph is its supervisor (the pid in the run folder's
//! `supervisor.pid`) or a process that supervisor started (its parent pid). These are facts
//! the kernel keeps, not names: another process of the same user can name its iceoryx2
//! node like a stage, but cannot make itself the supervisor's child.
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
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Membership {
    pub supervisor_pid: u32,
}

/// The parent of a process, from `/proc/<pid>/stat` (None: it is gone).
pub fn parent_of(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name is in parentheses and may hold spaces: the fields after the last ')'
    // are state, ppid, …
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(1)?.parse().ok()
}

/// The command name of a process (for the events that name a foreign one).
pub fn command_of(pid: u32) -> String {
    std::fs::read_to_string(format!("/proc/{pid}/comm")).map_or_else(|_| "?".to_string(), |c| c.trim().to_string())
}

impl Membership {
    /// The graph of the run whose private folder is `run_dir`: its supervisor wrote its pid
    /// there before any port of the run existed.
    pub fn of_run(run_dir: &std::path::Path) -> Result<Membership, String> {
        let path = run_dir.join("supervisor.pid");
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let supervisor_pid = text.trim().parse().map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(Membership { supervisor_pid })
    }

    /// Whether process `pid` belongs to the graph.
    pub fn is_member(&self, pid: u32) -> bool {
        pid == self.supervisor_pid || parent_of(pid) == Some(self.supervisor_pid)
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
    membership: Membership,
    known: Mutex<Vec<(u128, Verdict)>>,
}

impl Admission {
    pub fn new(membership: Membership) -> Admission {
        // Room for every port a flight sees (restarts included) before it grows (BU-9).
        Admission { membership, known: Mutex::new(Vec::with_capacity(256)) }
    }

    pub fn membership(&self) -> Membership {
        self.membership
    }

    /// The verdict on port `port_id`, whose holder `pid_of` finds (None: the port is gone,
    /// or its process cannot be told; it is then taken for a member, never silently
    /// starved, and asked about again next time).
    pub fn verdict(&self, port_id: u128, pid_of: impl FnOnce() -> Option<u32>) -> Verdict {
        let mut known = self.known.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, v)) = known.iter().find(|(id, _)| *id == port_id) {
            return *v;
        }
        let Some(pid) = pid_of() else { return Verdict::Member };
        let v = if self.membership.is_member(pid) { Verdict::Member } else { Verdict::Foreign { pid } };
        if let Verdict::Foreign { pid } = v {
            tracing::warn!(pid, command = %command_of(pid), "a port of a process outside the graph: it is never waited for, and what it sends is not used");
        }
        known.push((port_id, v));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_supervisor_and_its_children_are_members_and_no_one_else() {
        let me = std::process::id();
        let m = Membership { supervisor_pid: me };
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
        let a = Admission::new(Membership { supervisor_pid: std::process::id() });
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
}
