//! A stage applies its real-time placement to itself ([`icd::rt`]), first thing, before any
//! port exists: memory locked (`mlockall(MCL_CURRENT | MCL_FUTURE)`, one call: the shared
//! memory mapped later is locked and faulted in as it is mapped), the stack prefaulted, its
//! cores, then its SCHED_FIFO priority. Under `strict` anything it cannot have is an error
//! (the stage exits 2 naming it); under `best-effort` a warning.

use icd::rt::{Placement, RtProfile, placement};
use icd::stage::Stage;

/// Stack touched ahead of the flight (well beyond any stage's deepest call).
const PREFAULT_STACK_BYTES: usize = 256 * 1024;

#[inline(never)]
fn prefault_stack() {
    let mut block = [0u8; PREFAULT_STACK_BYTES];
    for i in (0..PREFAULT_STACK_BYTES).step_by(4096) {
        block[i] = 1;
    }
    std::hint::black_box(&mut block);
}

fn last_os_error(what: &str) -> String {
    format!("{what}: {}", std::io::Error::last_os_error())
}

/// linux/capability.h
const CAP_IPC_LOCK: u32 = 14;

/// Whether all of this process's memory may be locked, present and future: CAP_IPC_LOCK, or
/// an unlimited RLIMIT_MEMLOCK. Under a limit, MCL_FUTURE would make every mapping past it
/// fail (iceoryx2's shared memory among them), so memory is then not locked at all.
pub fn memory_lockable() -> Result<(), String> {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: limit lives across the call.
    let unlimited = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) } == 0 && limit.rlim_cur == libc::RLIM_INFINITY;
    let capable = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find_map(|l| l.strip_prefix("CapEff:").map(|v| u64::from_str_radix(v.trim(), 16).unwrap_or(0))))
        .is_some_and(|eff| eff & (1 << CAP_IPC_LOCK) != 0);
    if unlimited || capable {
        Ok(())
    } else {
        Err(format!("mlockall(MCL_CURRENT|MCL_FUTURE): no CAP_IPC_LOCK and RLIMIT_MEMLOCK is {} KiB, not unlimited", limit.rlim_cur / 1024))
    }
}

/// Locks the process's memory, present and future.
pub fn lock_memory() -> Result<(), String> {
    memory_lockable()?;
    // SAFETY: mlockall has no memory-safety preconditions.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(last_os_error("mlockall(MCL_CURRENT|MCL_FUTURE) (needs CAP_IPC_LOCK or RLIMIT_MEMLOCK unlimited)"));
    }
    prefault_stack();
    Ok(())
}

/// Pins the calling thread (a stage's only thread, or the supervisor's main one) to `cpus`.
pub fn set_cpus(cpus: &[usize]) -> Result<(), String> {
    if cpus.is_empty() {
        return Ok(());
    }
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes within it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    for &c in cpus {
        unsafe { libc::CPU_SET(c, &mut set) };
    }
    // SAFETY: the set lives across the call.
    if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
        return Err(last_os_error(&format!("sched_setaffinity({cpus:?})")));
    }
    Ok(())
}

/// Whether the calling thread runs under a real-time policy (SCHED_FIFO or SCHED_RR).
pub fn on_realtime_policy() -> bool {
    // SAFETY: no argument but the calling thread (0); the policy or -1 comes back.
    let policy = unsafe { libc::sched_getscheduler(0) };
    policy == libc::SCHED_FIFO || policy == libc::SCHED_RR
}

/// SCHED_FIFO at `priority` for the calling thread.
pub fn set_fifo(priority: i32) -> Result<(), String> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: param lives across the call.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return Err(last_os_error(&format!("SCHED_FIFO priority {priority} (needs CAP_SYS_NICE or RLIMIT_RTPRIO)")));
    }
    Ok(())
}

/// Applies `stage`'s placement under `profile`; the errors, each naming what could not be
/// had (empty: all of it). `strict` stops at the first.
pub fn apply(stage: Stage, profile: RtProfile, cores: &[usize]) -> Result<Vec<String>, String> {
    if profile == RtProfile::Off {
        return Ok(Vec::new());
    }
    let Placement { fifo_priority, cpus } = placement(stage, cores);
    let mut missing = Vec::new();
    let steps: [&dyn Fn() -> Result<(), String>; 3] = [&lock_memory, &|| set_cpus(&cpus), &|| fifo_priority.map_or(Ok(()), set_fifo)];
    for step in steps {
        if let Err(e) = step() {
            if profile == RtProfile::Strict {
                return Err(e);
            }
            tracing::warn!(%stage, "real-time profile best-effort: {e}");
            missing.push(e);
        }
    }
    Ok(missing)
}

/// The cores this process may run on.
pub fn usable_cores() -> Vec<usize> {
    cores_of(0)
}

/// The cores process `pid` may run on (0: this one), as the kernel has them.
pub fn cores_of(pid: i32) -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set, filled by the kernel.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    if unsafe { libc::sched_getaffinity(pid, std::mem::size_of::<libc::cpu_set_t>(), &mut set) } != 0 {
        return Vec::new();
    }
    (0..libc::CPU_SETSIZE as usize).filter(|&c| unsafe { libc::CPU_ISSET(c, &set) }).collect()
}
