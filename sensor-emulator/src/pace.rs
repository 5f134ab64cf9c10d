//! When a sample may go out. Fast pace: at once, as many as the consumers take (the
//! back-pressure of the ports is the only brake). Realtime pace: sample k (0-based) is due
//! when the monotonic clock reaches t0 + (k + 1)·Δt — the instant its interval ends, as a
//! real IMU would deliver it — never earlier; one that goes out more than a whole period
//! after that is a deadline miss, and a run of misses is one episode (one event).

use icd::run::Pace;

/// What the pacer says of the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Release {
    /// Not due yet: wait until [`Pacer::wake_ns`].
    NotYet,
    /// Due, in time.
    Go,
    /// Due, and late by more than one period: a deadline miss. `first_of_episode` when the
    /// sample before it was in time (raise one event per episode).
    Late { late_ns: u64, first_of_episode: bool },
}

#[derive(Debug, Clone)]
pub struct Pacer {
    pace: Pace,
    dt_ns: u64,
    t0_ns: Option<u64>,
    late_episode: bool,
}

impl Pacer {
    /// `t0_ns`: the schedule's origin when a restarted emitter carries on a flight (the
    /// outage's samples are then late); otherwise the clock at the first release.
    pub fn new(pace: Pace, dt_ns: u64, t0_ns: Option<u64>) -> Pacer {
        Pacer { pace, dt_ns, t0_ns: t0_ns.filter(|t| *t != 0), late_episode: false }
    }

    /// The release of sample `k` (the samples before it are out) at clock `now_ns`.
    pub fn release(&mut self, k: u64, now_ns: u64) -> Release {
        if self.pace == Pace::Fast {
            return Release::Go;
        }
        let t0 = *self.t0_ns.get_or_insert(now_ns);
        let due = t0 + (k + 1) * self.dt_ns;
        if due > now_ns {
            return Release::NotYet;
        }
        let late_ns = now_ns - due;
        let late = late_ns > self.dt_ns;
        let first_of_episode = late && !self.late_episode;
        self.late_episode = late;
        if late { Release::Late { late_ns, first_of_episode } } else { Release::Go }
    }

    /// When sample `k` is due (realtime), or `None` (fast: never wait).
    pub fn wake_ns(&self, k: u64) -> Option<u64> {
        match (self.pace, self.t0_ns) {
            (Pace::Realtime, Some(t0)) => Some(t0 + (k + 1) * self.dt_ns),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: u64 = 2_500_000; // 400 Hz

    #[test]
    fn fast_pace_releases_every_sample_whatever_the_clock() {
        let mut p = Pacer::new(Pace::Fast, DT, None);
        for k in 0..1000 {
            assert_eq!(p.release(k, 0), Release::Go);
        }
        assert_eq!(p.wake_ns(1000), None);
    }

    #[test]
    fn realtime_releases_a_sample_when_its_interval_ends_and_not_a_nanosecond_before() {
        let t0 = 1_000_000_000;
        let mut p = Pacer::new(Pace::Realtime, DT, None);
        // The first call sets the origin: sample 0 ends one period later.
        assert_eq!(p.release(0, t0), Release::NotYet);
        assert_eq!(p.wake_ns(0), Some(t0 + DT));
        assert_eq!(p.release(0, t0 + DT - 1), Release::NotYet);
        assert_eq!(p.release(0, t0 + DT), Release::Go);
        // At t0 + 10·Δt exactly samples 0..=9 are due.
        let released = (1..20).take_while(|&k| p.release(k, t0 + 10 * DT) != Release::NotYet).count();
        assert_eq!(released, 9);
        assert_eq!(p.wake_ns(10), Some(t0 + 11 * DT));
    }

    #[test]
    fn a_sample_later_than_one_period_is_a_miss_and_a_run_of_them_one_episode() {
        let t0 = 5_000;
        let mut p = Pacer::new(Pace::Realtime, DT, Some(t0));
        // Exactly one period late is still in time; a nanosecond more is a miss.
        assert_eq!(p.release(0, t0 + 2 * DT), Release::Go);
        assert_eq!(p.release(1, t0 + 3 * DT + 1), Release::Late { late_ns: DT + 1, first_of_episode: true });
        assert_eq!(p.release(2, t0 + 5 * DT), Release::Late { late_ns: 2 * DT, first_of_episode: false });
        // Caught up: in time again, and the next miss opens a new episode.
        assert_eq!(p.release(3, t0 + 4 * DT), Release::Go);
        assert!(matches!(p.release(4, t0 + 9 * DT), Release::Late { first_of_episode: true, .. }));
    }

    #[test]
    fn a_restart_keeps_the_schedule_of_the_flight() {
        // Restarted 1 s into an outage at sample 400: the origin is the flight's, so the
        // samples of the outage are due at once, and late.
        let t0 = 7_000_000_000;
        let mut p = Pacer::new(Pace::Realtime, DT, Some(t0));
        let now = t0 + 401 * DT + 1_000_000_000;
        assert!(matches!(p.release(400, now), Release::Late { first_of_episode: true, .. }));
        // A zero origin (none recorded) is no origin: the clock at the first release.
        let mut fresh = Pacer::new(Pace::Realtime, DT, Some(0));
        assert_eq!(fresh.release(0, now), Release::NotYet);
    }
}
