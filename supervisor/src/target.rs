//! What each process of the graph got on the target, read back from the kernel for the
//! report's `target` section (DESIGN §12): scheduling policy and priority, cores, locked
//! memory, and the minor page faults of the steady state (a process that allocates fresh
//! memory in flight, or touches pages it never touched, shows them here).

use crate::report::TargetStage;
use std::collections::BTreeMap;

fn policy_name(policy: i32) -> String {
    match policy {
        libc::SCHED_OTHER => "SCHED_OTHER".into(),
        libc::SCHED_FIFO => "SCHED_FIFO".into(),
        libc::SCHED_RR => "SCHED_RR".into(),
        libc::SCHED_BATCH => "SCHED_BATCH".into(),
        libc::SCHED_IDLE => "SCHED_IDLE".into(),
        other => format!("policy {other}"),
    }
}

/// Minor faults of a process so far (`/proc/PID/stat`, field 10).
pub fn minor_faults(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command may hold spaces and parentheses: fields count from the last ')'.
    let after = &stat[stat.rfind(')')? + 2..];
    after.split_whitespace().nth(7)?.parse().ok()
}

fn locked_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| s.lines().find_map(|l| l.strip_prefix("VmLck:").and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())))
        .unwrap_or(0)
}

/// One process as the kernel sees it now.
pub fn read(name: &str, pid: u32, minor_faults_steady: Option<u64>) -> TargetStage {
    // SAFETY: plain queries of another process's scheduling.
    let policy = unsafe { libc::sched_getscheduler(pid as i32) };
    let mut param = libc::sched_param { sched_priority: 0 };
    let priority = if unsafe { libc::sched_getparam(pid as i32, &mut param) } == 0 { param.sched_priority } else { 0 };
    TargetStage {
        name: name.into(),
        policy: policy_name(policy),
        priority,
        cpus: bus::rt::cores_of(pid as i32),
        locked_kb: locked_kb(pid),
        minor_faults_steady,
    }
}

/// The steady state's page faults: each stage's count at a third of the frames and at two
/// thirds, by pid (a restarted stage has a new pid: no figure for it).
#[derive(Debug, Default)]
pub struct SteadyFaults {
    at_third: BTreeMap<u32, u64>,
    at_two_thirds: BTreeMap<u32, u64>,
}

impl SteadyFaults {
    /// Called as the flight goes, with the frames navigated and the stages' pids.
    pub fn sample(&mut self, navigated: u64, total: u64, pids: impl Iterator<Item = u32>) {
        let (third, two_thirds) = (total / 3, 2 * total / 3);
        if navigated >= two_thirds && self.at_two_thirds.is_empty() && !self.at_third.is_empty() {
            self.at_two_thirds = pids.filter_map(|p| Some((p, minor_faults(p)?))).collect();
        } else if navigated >= third && self.at_third.is_empty() {
            self.at_third = pids.filter_map(|p| Some((p, minor_faults(p)?))).collect();
        }
    }

    pub fn steady(&self, pid: u32) -> Option<u64> {
        Some(self.at_two_thirds.get(&pid)?.saturating_sub(*self.at_third.get(&pid)?))
    }
}

/// What `strict` needs and this process cannot have, each named (empty: all of it). Probed,
/// not guessed: a thread of its own tries SCHED_FIFO at the latency path's priority, and
/// memory locking needs CAP_IPC_LOCK or an unlimited RLIMIT_MEMLOCK (`bus::rt`).
pub fn missing_for_strict() -> Vec<String> {
    let mut missing = Vec::new();
    let fifo = std::thread::spawn(|| bus::rt::set_fifo(icd::rt::LATENCY_PATH_PRIORITY)).join().unwrap_or(Err("probe thread".into()));
    if let Err(e) = fifo {
        missing.push(e);
    }
    if let Err(e) = bus::rt::memory_lockable() {
        missing.push(e);
    }
    missing
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_reads_back_as_the_kernel_has_it() {
        let me = std::process::id();
        let t = read("test", me, None);
        assert_eq!(t.policy, "SCHED_OTHER");
        assert_eq!(t.priority, 0);
        assert_eq!(t.cpus, bus::rt::usable_cores());
        // Touching fresh pages faults them in: the counter moves.
        let before = minor_faults(me).unwrap();
        let v = vec![1u8; 16 << 20];
        std::hint::black_box(&v);
        assert!(minor_faults(me).unwrap() > before + 1000, "16 MiB of fresh pages");
    }

    #[test]
    fn the_steady_state_is_from_a_third_to_two_thirds() {
        let me = std::process::id();
        let mut f = SteadyFaults::default();
        f.sample(10, 300, [me].into_iter());
        assert_eq!(f.steady(me), None);
        f.sample(100, 300, [me].into_iter());
        let v = vec![1u8; 8 << 20];
        std::hint::black_box(&v);
        f.sample(150, 300, [me].into_iter());
        assert_eq!(f.steady(me), None, "not yet two thirds");
        f.sample(200, 300, [me].into_iter());
        assert!(f.steady(me).unwrap() > 1000);
        assert_eq!(f.steady(me + 1_000_000), None, "an unknown pid");
    }
}
