//! CPU time as the kernel counts it (user + system).

/// Numeric fields of `/proc/<pid>/stat`, numbered as proc(5) numbers them (4 ppid, 10
/// minflt, 14 utime, 15 stime, …; 3 and above), read in one go; none if the process is gone.
pub fn stat_fields<const N: usize>(pid: u32, numbers: [usize; N]) -> Option<[u64; N]> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces and parentheses:
    // count the fields after the last ')', where field 3 begins.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let mut out = [0u64; N];
    for (o, n) in out.iter_mut().zip(numbers) {
        *o = fields.get(n.checked_sub(3)?)?.parse().ok()?;
    }
    Some(out)
}

/// CPU seconds a process has used so far (`/proc/<pid>/stat`), none if it is gone.
pub fn process_cpu_s(pid: u32) -> Option<f64> {
    let [utime, stime] = stat_fields(pid, [14, 15])?;
    Some((utime + stime) as f64 / clock_ticks_per_s())
}

/// CPU seconds the calling thread has used so far.
pub fn thread_cpu_s() -> f64 {
    // SAFETY: getrusage fills the struct we own.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

fn clock_ticks_per_s() -> f64 {
    // SAFETY: sysconf has no preconditions.
    let t = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if t > 0 { t as f64 } else { 100.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spinning until the thread's own clock says 0.2 s of CPU: that clock cannot run ahead
    /// of the wall (one thread, one core at most), and the process's count in /proc sees
    /// the same work less at most two clock ticks (utime and stime each truncated to 10 ms).
    /// Timed by CPU, not wall time, so a loaded machine (the suite beside other builds)
    /// slows it down without making it fail.
    #[test]
    fn a_busy_thread_uses_cpu_and_the_process_counts_it() {
        let before = (thread_cpu_s(), process_cpu_s(std::process::id()).unwrap());
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while thread_cpu_s() - before.0 < 0.2 {
            assert!(t.elapsed().as_secs() < 30, "the thread's CPU clock does not advance");
            for _ in 0..10_000 {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
            }
        }
        std::hint::black_box(x);
        let used = thread_cpu_s() - before.0;
        assert!(used <= t.elapsed().as_secs_f64() + 1e-3, "{used} s of CPU in {:?} of wall", t.elapsed());
        let tick = 1.0 / clock_ticks_per_s();
        let counted = process_cpu_s(std::process::id()).unwrap() - before.1;
        assert!(counted >= used - 2.0 * tick, "the process counted {counted} s of the thread's {used} s");
        assert_eq!(process_cpu_s(u32::MAX), None);
    }

    #[test]
    fn stat_fields_are_numbered_as_proc_5_numbers_them() {
        let me = std::process::id();
        // SAFETY: a plain query.
        let parent = unsafe { libc::getppid() } as u64;
        assert_eq!(stat_fields(me, [4]), Some([parent]), "field 4 is the parent's pid");
        assert_eq!(stat_fields(me, [2]), None, "the command (field 2) is not a number");
        assert_eq!(stat_fields(u32::MAX, [4]), None, "no such process");
    }
}
