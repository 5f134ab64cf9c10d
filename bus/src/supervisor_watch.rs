//! Whether this stage's supervisor is still there (DESIGN §12: the supervisor's death is not
//! the flight's).
//!
//! A stage of a flight that a supervisor started again may adopt (`--state`:
//! `RunConfig::supervisor_grace_s` is set) is not killed with its supervisor. It watches
//! the supervisor through a pidfd, which becomes readable when that process has exited —
//! a zombie included, which `kill(pid, 0)` would take for alive — and flies on:
//! * a send waiting on the gone supervisor's full buffer gives up on it (what the
//!   supervisor missed is replayed to the one that adopts the flight, from the producers'
//!   replay rings);
//! * in fast pace the source holds (nothing paces it but its consumers, and the rings keep
//!   65 536 frames), so the graph drains what is in flight and waits;
//! * a supervisor started again says Adopt with its pid, and is watched from then on;
//! * with no supervisor back within the grace period the stage stops and releases its
//!   ports, so a desktop is never left with orphans.
//!
//! Process-wide state, as the signals' flags are: the publishers' back-pressure handlers,
//! which cannot reach the stage's context, read it.

use std::sync::atomic::{AtomicI32, AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

static PIDFD: AtomicI32 = AtomicI32::new(-1);
static PID: AtomicU32 = AtomicU32::new(0);
static GRACE_NS: AtomicU64 = AtomicU64::new(0);
/// When the supervisor was first seen gone (CLOCK_MONOTONIC), 0 while it is there.
static GONE_SINCE_NS: AtomicU64 = AtomicU64::new(0);

/// What the watch says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Watch {
    /// Not watching (the stage dies with its supervisor), or the supervisor is there.
    Present,
    /// Gone for this long, within the grace period.
    Away { for_ns: u64 },
    /// Gone for longer than the grace period: stop.
    Expired { for_ns: u64 },
}

/// A descriptor that becomes readable once process `pid` has exited (a zombie included);
/// the caller owns it. Any process's, not only a child's (the supervisor watches the stages
/// it adopted with it).
pub fn pidfd_open(pid: u32) -> std::io::Result<i32> {
    // SAFETY: a plain system call on an integer; the descriptor returned is ours.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid as libc::c_int, 0 as libc::c_uint) };
    if fd < 0 { Err(std::io::Error::last_os_error()) } else { Ok(fd as i32) }
}

/// Whether the process of pidfd `fd` has exited (a poll, no wait, no allocation).
pub fn pidfd_exited(fd: i32) -> bool {
    let mut p = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
    // SAFETY: one pollfd on the stack, no wait.
    let ready = unsafe { libc::poll(&mut p, 1, 0) };
    ready > 0 && p.revents != 0
}

/// Watches supervisor `pid`, allowing it `grace` to come back once gone. A supervisor that
/// is already gone starts the grace period now.
pub fn watch(pid: u32, grace: Duration) {
    GRACE_NS.store(grace.as_nanos().max(1) as u64, Ordering::SeqCst);
    adopted_by(pid);
}

/// A supervisor started again (process `pid`) took the flight over: watched from now on.
pub fn adopted_by(pid: u32) {
    let old = PIDFD.swap(-1, Ordering::SeqCst);
    if old >= 0 {
        // SAFETY: closing the descriptor we opened and no one else holds.
        unsafe { libc::close(old) };
    }
    PID.store(pid, Ordering::SeqCst);
    match pidfd_open(pid) {
        Ok(fd) => {
            PIDFD.store(fd, Ordering::SeqCst);
            GONE_SINCE_NS.store(0, Ordering::SeqCst);
        }
        Err(e) => {
            tracing::warn!(pid, "the supervisor cannot be watched ({e}): taken for gone");
            GONE_SINCE_NS.store(icd::frames::monotonic_ns().max(1), Ordering::SeqCst);
        }
    }
}

/// Whether a stage watches its supervisor at all.
pub fn watching() -> bool {
    GRACE_NS.load(Ordering::SeqCst) > 0
}

/// Looks at the supervisor (a poll of its pidfd: no allocation, one system call).
pub fn check(now_ns: u64) -> Watch {
    let grace = GRACE_NS.load(Ordering::SeqCst);
    if grace == 0 {
        return Watch::Present;
    }
    if GONE_SINCE_NS.load(Ordering::SeqCst) == 0 {
        let fd = PIDFD.load(Ordering::SeqCst);
        if fd < 0 || pidfd_exited(fd) {
            let _ = GONE_SINCE_NS.compare_exchange(0, now_ns.max(1), Ordering::SeqCst, Ordering::SeqCst);
        }
    }
    match GONE_SINCE_NS.load(Ordering::SeqCst) {
        0 => Watch::Present,
        since => {
            let for_ns = now_ns.saturating_sub(since);
            if for_ns > grace { Watch::Expired { for_ns } } else { Watch::Away { for_ns } }
        }
    }
}

/// Whether the supervisor was seen gone at the last [`check`] (no system call).
pub fn away() -> bool {
    GONE_SINCE_NS.load(Ordering::SeqCst) != 0
}

/// Whether `pid` is the watched supervisor, seen gone: a send never waits for it.
pub fn is_gone_supervisor(pid: u32) -> bool {
    away() && PID.load(Ordering::SeqCst) == pid
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One test, as the watch is process-wide.
    #[test]
    fn a_supervisor_is_seen_gone_once_it_exits_and_the_grace_runs_from_then() {
        assert_eq!(check(1), Watch::Present, "not watching: present");
        let mut sup = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        watch(sup.id(), Duration::from_millis(200));
        assert!(watching());
        let t0 = icd::frames::monotonic_ns();
        assert_eq!(check(t0), Watch::Present);
        assert!(!is_gone_supervisor(sup.id()));
        sup.kill().unwrap();
        // Not reaped yet: a zombie has exited all the same (kill(pid, 0) would still find it).
        std::thread::sleep(Duration::from_millis(50));
        let t1 = icd::frames::monotonic_ns();
        assert_eq!(check(t1), Watch::Away { for_ns: 0 });
        assert!(is_gone_supervisor(sup.id()) && !is_gone_supervisor(sup.id() + 1));
        assert_eq!(check(t1 + 200_000_000), Watch::Away { for_ns: 200_000_000 }, "the grace's last instant");
        assert_eq!(check(t1 + 200_000_001), Watch::Expired { for_ns: 200_000_001 });
        sup.wait().unwrap();
        // Another supervisor adopts: present again, and watched in its turn.
        let mut next = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        adopted_by(next.id());
        assert_eq!(check(t1 + 300_000_000), Watch::Present);
        assert!(!away());
        next.kill().unwrap();
        next.wait().unwrap();
        assert!(matches!(check(icd::frames::monotonic_ns()), Watch::Away { .. }));
    }
}
