//! The machine's own timing while a realtime flight flies, for the tests whose verdicts are
//! about time. A realtime verdict (which stage is slow, which outputs are late) holds on a
//! machine whose scheduling is in its known envelope (a worst wake-up of 5–7 ms, rare); this
//! shared VM leaves it at times — measured 2026-12-21, 14:50–15:50: a lone SCHED_FIFO thread
//! woke more than 1 ms late on 6 % of its 2.5-ms sleeps (0 % before and after), every
//! undisturbed 4-s flight had its emitter named slow, and CI failed on it. So the test
//! measures the machine during the flight itself, and a failed verdict is flown again only
//! when the machine was out of its envelope then; in it, a failure fails at once, and every
//! failure message carries the figures.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The probe's period: the realtime flights' sample period (400 Hz).
const PERIOD: Duration = Duration::from_micros(2500);

/// How late the probe woke over a flight.
#[derive(Debug, Clone, Copy)]
pub struct Wakeups {
    pub count: u64,
    /// Wake-ups later than the stages' "old input" age ([`icd::frames::OLD_INPUT_NS`]).
    pub late: u64,
    pub worst_us: u64,
    /// The probe ran at SCHED_FIFO (else SCHED_OTHER, among the flight's processes).
    pub fifo: bool,
}

impl Wakeups {
    /// In the envelope: at most 1 % of the wake-ups of a lone, idle thread later than the
    /// age at which a stage's input counts as old. A stage is named slow when 30 % more of
    /// its inputs than its producers' are old (`health::SLOW_OLD_SHARE`): a machine that
    /// ages 1 % by itself leaves that margin to the stage, one that ages 6 % (or stalls for
    /// a whole window) does not.
    pub fn in_envelope(&self) -> bool {
        self.count > 0 && self.late * 100 <= self.count
    }
}

impl std::fmt::Display for Wakeups {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the machine during the flight: {} of {} wake-ups of a {}-µs sleep ({}) more than {} µs late, the worst {} µs ({})",
            self.late,
            self.count,
            PERIOD.as_micros(),
            if self.fifo { "SCHED_FIFO 90" } else { "SCHED_OTHER" },
            icd::frames::OLD_INPUT_NS / 1000,
            self.worst_us,
            if self.in_envelope() { "in its envelope" } else { "out of its envelope" }
        )
    }
}

/// Runs `f` while a thread sleeps one period at a time and counts how late it wakes.
pub fn measured<T>(f: impl FnOnce() -> T) -> (T, Wakeups) {
    let stop = Arc::new(AtomicBool::new(false));
    let probe = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            // Above every stage (SCHED_FIFO 90, where the rights allow): it measures the
            // machine, not its turn among the flight's processes (as SCHED_OTHER it woke
            // 0.5–2 % late beside flights whose verdicts held). It wakes for microseconds.
            let param = libc::sched_param { sched_priority: 90 };
            // SAFETY: plain call on this thread's own handle; a refusal leaves it SCHED_OTHER.
            let fifo = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) } == 0;
            let mut w = Wakeups { count: 0, late: 0, worst_us: 0, fifo };
            let old = Duration::from_nanos(icd::frames::OLD_INPUT_NS);
            while !stop.load(Ordering::Relaxed) {
                let asked = Instant::now() + PERIOD;
                std::thread::sleep(PERIOD);
                let late = Instant::now().saturating_duration_since(asked);
                w.count += 1;
                w.late += u64::from(late > old);
                w.worst_us = w.worst_us.max(late.as_micros() as u64);
            }
            w
        })
    };
    let out = f();
    stop.store(true, Ordering::Relaxed);
    (out, probe.join().expect("the probe thread"))
}

/// Waits, measuring the idle machine 2 s at a time, until it is in its envelope again (the
/// degraded spells seen here lasted minutes), for at most two minutes.
fn wait_for_envelope(what: &str) {
    let began = Instant::now();
    while began.elapsed() < Duration::from_secs(120) {
        let ((), idle) = measured(|| std::thread::sleep(Duration::from_secs(2)));
        if idle.in_envelope() {
            eprintln!("{what}: back in its envelope after {:.0} s", began.elapsed().as_secs_f64());
            return;
        }
    }
    eprintln!("{what}: still out of its envelope after two minutes: flown anyway");
}

/// A realtime verdict: `fly` flown, `judge` asserting on what it gave. A failed verdict
/// while the machine was out of its envelope is flown again, up to three flights in all;
/// in the envelope (or on the last flight) it fails, with the machine's figures.
pub fn realtime_verdict<T>(what: &str, fly: impl Fn() -> T, judge: impl Fn(&T)) -> T {
    const FLIGHTS: usize = 3;
    for n in 1..=FLIGHTS {
        let (flown, machine) = measured(&fly);
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| judge(&flown))) {
            Ok(()) => {
                eprintln!("{what}: flight {n} passed its verdict; {machine}");
                return flown;
            }
            Err(_) if !machine.in_envelope() && n < FLIGHTS => {
                eprintln!("{what}: flight {n} failed its verdict; {machine}: flown again once the machine is back in it");
                wait_for_envelope(what);
            }
            Err(e) => {
                let why = e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
                panic!("{what}, flight {n} of at most {FLIGHTS}: {}; {machine}", why.unwrap_or_default());
            }
        }
    }
    unreachable!("the last flight returns or fails")
}
