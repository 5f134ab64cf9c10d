//! What each process of the graph got on the target, read back from the kernel for the
//! report's `target` section (DESIGN §12): scheduling policy and priority, cores, locked
//! memory, and the minor page faults and heap allocations of the steady state (a process that allocates
//! in flight, or touches pages it never touched, shows them here).

use crate::report::TargetStage;
use icd::frames::Heartbeat;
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
    bench::cpu::stat_fields(pid, [10]).map(|[minflt]| minflt)
}

fn locked_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| s.lines().find_map(|l| l.strip_prefix("VmLck:").and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())))
        .unwrap_or(0)
}

/// One process as the kernel sees it now, with its steady-state figures and the allocations
/// its last heartbeat told (none for the supervisor).
pub fn read(name: &str, pid: u32, steady: Option<Steady>, allocations_total: Option<u64>) -> TargetStage {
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
        minor_faults_steady: steady.map(|s| s.minor_faults),
        allocations_steady: steady.and_then(|s| s.allocations).map(|a| a.0),
        allocations_steady_frames: steady.and_then(|s| s.allocations).map(|a| a.1),
        allocations_total,
    }
}

/// What a process did over the steady state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Steady {
    /// Minor page faults (`/proc/PID/stat`).
    pub minor_faults: u64,
    /// Heap allocations, from the process's own count on its heartbeats (`bus::alloc`),
    /// and over how many of its own frames: `None` for a process that sends none (the
    /// supervisor itself) or sent none inside the window.
    pub allocations: Option<(u64, u64)>,
}

/// A stage's own position and allocation count, as one heartbeat told them.
type Beat = (u64, u64);

/// The steady state, from a third of the frames to two thirds: from a third on, every
/// stage has long left its start (ports, buffers and the estimators' windows filled); the
/// last third is left out for the flight's end (a stage that finishes may free and log).
/// Page faults are read from the kernel when the navigation passes each mark; allocations
/// from the first and the last heartbeat whose own `frames_done` lies inside the window (in
/// fast pace a whole window can pass between two samples of the supervisor's loop). By pid:
/// a restarted stage has a new pid, and no figure.
#[derive(Debug, Default)]
pub struct SteadyState {
    faults_at_third: BTreeMap<u32, u64>,
    faults_at_two_thirds: BTreeMap<u32, u64>,
    beats: BTreeMap<u32, (Beat, Beat)>,
}

fn window(total: u64) -> (u64, u64) {
    (total / 3, 2 * total / 3)
}

impl SteadyState {
    /// Called as the flight goes, with the frames navigated and the stages' pids.
    pub fn sample(&mut self, navigated: u64, total: u64, pids: impl Iterator<Item = u32>) {
        let (third, two_thirds) = window(total);
        let at = if navigated >= two_thirds && self.faults_at_two_thirds.is_empty() && !self.faults_at_third.is_empty() {
            &mut self.faults_at_two_thirds
        } else if navigated >= third && self.faults_at_third.is_empty() {
            &mut self.faults_at_third
        } else {
            return;
        };
        *at = pids.filter_map(|pid| Some((pid, minor_faults(pid)?))).collect();
    }

    /// Every heartbeat of the flight, as it arrives.
    pub fn on_heartbeat(&mut self, h: &Heartbeat, total: u64) {
        let (third, two_thirds) = window(total);
        if (third..=two_thirds).contains(&h.frames_done) {
            let beat = (h.frames_done, h.allocations);
            self.beats.entry(h.pid).and_modify(|(_, last)| *last = beat).or_insert((beat, beat));
        }
    }

    pub fn steady(&self, pid: u32) -> Option<Steady> {
        let minor_faults = self.faults_at_two_thirds.get(&pid)?.saturating_sub(*self.faults_at_third.get(&pid)?);
        let allocations = self.beats.get(&pid).map(|(first, last)| (last.1.saturating_sub(first.1), last.0 - first.0));
        Some(Steady { minor_faults, allocations })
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

/// Flies `plan` under the real-time profile `rt` placed as `run --rt` places it: the stages
/// from run.json (their priorities and cores, which they apply to themselves), the
/// supervisor's thread — the flight's loop — on its own core; the thread freed after. For
/// the ground tools that fly many flights in one process (drills, the benchmark); whether
/// `rt` can be had is the caller's to check ([`missing_for_strict`]).
pub fn fly_with_rt(
    mut plan: crate::plan::FlightPlan,
    opts: &crate::graph::GraphOptions,
    rt: icd::rt::RtProfile,
) -> Result<crate::report::Report, String> {
    let cores = bus::rt::usable_cores();
    plan.run.rt = rt;
    plan.run.cores = cores.clone();
    if rt != icd::rt::RtProfile::Off {
        let own = icd::rt::placement(icd::stage::Stage::Supervisor, &cores).cpus;
        bus::rt::set_cpus(&own).map_err(|e| format!("--rt {}: {e}", rt.name()))?;
    }
    let flown = crate::graph::fly(&plan, opts).map_err(|e| e.to_string());
    bench::placement::pin_current_thread(None).map_err(|e| format!("unpinning: {e}"))?;
    flown
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_reads_back_as_the_kernel_has_it() {
        let me = std::process::id();
        let t = read("test", me, None, None);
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
        let beat = |frames_done, allocations| Heartbeat { pid: me, frames_done, allocations, ..Default::default() };
        let mut f = SteadyState::default();
        f.sample(10, 300, [me].into_iter());
        f.on_heartbeat(&beat(10, 5), 300);
        assert_eq!(f.steady(me), None);
        f.sample(100, 300, [me].into_iter());
        for (frames, allocs) in [(99, 6), (100, 7), (150, 9)] {
            f.on_heartbeat(&beat(frames, allocs), 300);
        }
        let v = vec![1u8; 8 << 20];
        std::hint::black_box(&v);
        f.sample(150, 300, [me].into_iter());
        assert_eq!(f.steady(me), None, "not yet two thirds");
        f.on_heartbeat(&beat(200, 19), 300);
        f.on_heartbeat(&beat(201, 30), 300);
        f.sample(200, 300, [me].into_iter());
        let steady = f.steady(me).unwrap();
        assert!(steady.minor_faults > 1000, "8 MiB of fresh pages between the samples");
        assert_eq!(steady.allocations, Some((12, 100)), "from the beat at frame 100 (7) to the one at 200 (19)");
        f.sample(299, 300, [me].into_iter());
        assert_eq!(f.steady(me).unwrap().allocations, Some((12, 100)), "the last third is not the steady state");
        assert_eq!(f.steady(me + 1_000_000), None, "an unknown pid");
    }
}
