//! Where the processes of a measured chain run. On this VM a blocking hop costs about 4 µs
//! when both ends share a core and about 50 µs across cores (the wake-up of an idle vCPU),
//! so placement moves latency more than anything hexad does.

/// How the processes of a chain are put on the machine's first two cores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placement {
    /// The scheduler decides.
    Unpinned,
    /// Every process on core 0.
    OneCore,
    /// The first half of the chain on core 0, the rest on core 1 (one hop crosses).
    Split,
}

impl Placement {
    pub const ALL: [Placement; 3] = [Placement::Unpinned, Placement::OneCore, Placement::Split];

    pub fn name(self) -> &'static str {
        match self {
            Placement::Unpinned => "unpinned",
            Placement::OneCore => "one_core",
            Placement::Split => "split",
        }
    }

    /// The core of the process at `position` (0 = the emitter) of a chain of `len`.
    pub fn cpu(self, position: usize, len: usize) -> Option<usize> {
        match self {
            Placement::Unpinned => None,
            Placement::OneCore => Some(0),
            Placement::Split => Some(if position < len / 2 { 0 } else { 1 }),
        }
    }
}

/// The affinity mask of one core, or of every core (`None`).
pub fn cpu_set(cpu: Option<usize>) -> libc::cpu_set_t {
    // SAFETY: cpu_set_t is plain bits; CPU_SET writes within it.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()).max(1);
    match cpu {
        Some(c) => unsafe { libc::CPU_SET(c % cores, &mut set) },
        None => (0..libc::CPU_SETSIZE as usize).for_each(|c| unsafe { libc::CPU_SET(c, &mut set) }),
    }
    set
}

/// Pins the calling thread (and what it spawns from now on) to a core, or frees it.
pub fn pin_current_thread(cpu: Option<usize>) -> std::io::Result<()> {
    let set = cpu_set(cpu);
    // SAFETY: the mask outlives the call; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
}

/// Makes `cmd`'s process a child that dies with this one (PR_SET_PDEATHSIG, even if this
/// one is SIGKILLed) and runs on `cpu` (or on any core, free of this thread's pinning).
pub fn tie_and_place_child(cmd: &mut std::process::Command, cpu: Option<usize>) {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id() as i32;
    let cpus = cpu_set(cpu);
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            // The parent died before the line above: die now, not never.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &cpus);
            Ok(())
        });
    }
}

/// Places a child as [`tie_and_place_child`] does, without tying its life to ours (a stage
/// that a supervisor started again may adopt watches for the supervisor's death itself).
pub fn place_child(cmd: &mut std::process::Command, cpu: Option<usize>) {
    use std::os::unix::process::CommandExt;
    let cpus = cpu_set(cpu);
    // SAFETY: only an async-signal-safe call between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &cpus);
            Ok(())
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_puts_the_first_half_on_core_0_and_one_hop_across() {
        let cores: Vec<_> = (0..6).map(|p| Placement::Split.cpu(p, 6)).collect();
        assert_eq!(cores, [Some(0), Some(0), Some(0), Some(1), Some(1), Some(1)]);
        assert_eq!((0..5).filter(|p| Placement::Split.cpu(*p, 5) != Placement::Split.cpu(p + 1, 5)).count(), 1);
        assert!((0..6).all(|p| Placement::OneCore.cpu(p, 6) == Some(0) && Placement::Unpinned.cpu(p, 6).is_none()));
    }
}
