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

    #[test]
    fn a_busy_thread_uses_cpu_and_the_process_counts_it() {
        let before = (thread_cpu_s(), process_cpu_s(std::process::id()).unwrap());
        let t = std::time::Instant::now();
        let mut x = 0u64;
        while t.elapsed().as_millis() < 300 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let used = thread_cpu_s() - before.0;
        assert!(used > 0.1 && used < 0.5, "{used} s of CPU in 0.3 s of spinning");
        // Clock ticks are 10 ms: the process saw at least most of it.
        assert!(process_cpu_s(std::process::id()).unwrap() - before.1 >= 0.15);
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
