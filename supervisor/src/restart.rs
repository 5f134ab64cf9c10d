//! The restart policy: what the supervisor does when a stage fails. A small, pure state
//! machine — time comes in as an argument, nothing here touches a process — so every
//! path through it is unit-tested.
//!
//! * one_for_one: only the failed stage is restarted (the others hold their frames and
//!   replay them to it);
//! * intensity: at most `max_restarts` restarts of one stage within `window_s`, and at most
//!   `global_max_restarts` of all stages together within `window_s`;
//! * back-off: the n-th restart within the window waits `backoff_initial_s · 2^(n−1)`,
//!   capped at `backoff_max_s`;
//! * escalation, when an intensity is exceeded: a stage that has a degraded mode goes into
//!   it once (the calibrator is dropped and the loop opened; the weigher is restarted on
//!   the plain LSE); any other stage, or a degraded one failing again, stops the flight in
//!   order with the reason in the report.

use icd::stage::Stage;
use std::collections::{BTreeMap, VecDeque};

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RestartPolicy {
    pub max_restarts: u32,
    pub global_max_restarts: u32,
    pub window_s: f64,
    pub backoff_initial_s: f64,
    pub backoff_max_s: f64,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        RestartPolicy { max_restarts: 3, global_max_restarts: 6, window_s: 60.0, backoff_initial_s: 0.05, backoff_max_s: 2.0 }
    }
}

/// How a stage can go on with less when restarting it no longer helps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Degraded {
    /// No in-flight calibration: the compensator keeps the coefficients it has and stops
    /// waiting for the calibrator.
    CalibrationOff,
    /// The weigher restarted on the plain (classical) LSE.
    PlainLse,
}

impl Degraded {
    /// The degraded mode a stage has, if any.
    pub fn of(stage: Stage) -> Option<Degraded> {
        match stage {
            Stage::Calibrator => Some(Degraded::CalibrationOff),
            Stage::FdiWeigher => Some(Degraded::PlainLse),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Restart the stage after this back-off; `attempt` counts restarts within the window.
    Restart { after_s: f64, attempt: u32 },
    /// Intensity exceeded: go on in this degraded mode (restarting the stage in it, unless
    /// the mode drops the stage).
    Degrade(Degraded),
    /// Stop the flight in order.
    Stop { reason: String },
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RestartTracker {
    policy: RestartPolicy,
    per_stage: BTreeMap<Stage, VecDeque<f64>>,
    all: VecDeque<f64>,
    degraded: BTreeMap<Stage, Degraded>,
    total: BTreeMap<Stage, u32>,
}

impl RestartTracker {
    pub fn new(policy: RestartPolicy) -> RestartTracker {
        RestartTracker { policy, per_stage: BTreeMap::new(), all: VecDeque::new(), degraded: BTreeMap::new(), total: BTreeMap::new() }
    }

    /// Restarts of a stage over the whole flight.
    pub fn restarts(&self, stage: Stage) -> u32 {
        self.total.get(&stage).copied().unwrap_or(0)
    }

    /// The degraded mode a stage is in, if any.
    pub fn degraded(&self, stage: Stage) -> Option<Degraded> {
        self.degraded.get(&stage).copied()
    }

    /// A stage failed at flight-clock time `t_s` (monotonic, seconds): what to do.
    pub fn on_failure(&mut self, stage: Stage, t_s: f64) -> Decision {
        let window = self.policy.window_s;
        let recent = self.per_stage.entry(stage).or_default();
        while recent.front().is_some_and(|&t| t_s - t > window) {
            recent.pop_front();
        }
        while self.all.front().is_some_and(|&t| t_s - t > window) {
            self.all.pop_front();
        }
        if let Some(mode) = self.degraded.get(&stage) {
            return Decision::Stop { reason: format!("{stage} failed again in degraded mode {mode:?}") };
        }
        let over_stage = recent.len() as u32 >= self.policy.max_restarts;
        let over_all = self.all.len() as u32 >= self.policy.global_max_restarts;
        if over_stage || over_all {
            let why = if over_stage {
                format!("{stage} failed {} times within {window} s", recent.len() + 1)
            } else {
                format!("{} restarts of the graph within {window} s", self.all.len() + 1)
            };
            return match Degraded::of(stage) {
                Some(mode) => {
                    self.degraded.insert(stage, mode);
                    Decision::Degrade(mode)
                }
                None => Decision::Stop { reason: why },
            };
        }
        recent.push_back(t_s);
        self.all.push_back(t_s);
        *self.total.entry(stage).or_default() += 1;
        let attempt = recent.len() as u32;
        let after_s = (self.policy.backoff_initial_s * 2f64.powi(attempt as i32 - 1)).min(self.policy.backoff_max_s);
        Decision::Restart { after_s, attempt }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy() -> RestartPolicy {
        RestartPolicy { max_restarts: 3, global_max_restarts: 5, window_s: 10.0, backoff_initial_s: 0.1, backoff_max_s: 0.3 }
    }

    #[test]
    fn restarts_back_off_exponentially_up_to_the_cap() {
        let mut t = RestartTracker::new(policy());
        let backoffs: Vec<_> = (0..3)
            .map(|k| match t.on_failure(Stage::Navigator, k as f64) {
                Decision::Restart { after_s, attempt } => (after_s, attempt),
                d => panic!("{d:?}"),
            })
            .collect();
        assert_eq!(backoffs, [(0.1, 1), (0.2, 2), (0.3, 3)]);
        assert_eq!(t.restarts(Stage::Navigator), 3);
    }

    /// Every stage, every position in and out of the window: the fourth failure within the
    /// window escalates; one after the window has slid is a first restart again.
    #[test]
    fn per_stage_intensity_escalates_by_the_stage_kind() {
        for stage in Stage::GRAPH {
            let mut t = RestartTracker::new(policy());
            for k in 0..3 {
                assert!(matches!(t.on_failure(stage, k as f64), Decision::Restart { .. }), "{stage}");
            }
            let fourth = t.on_failure(stage, 5.0);
            match Degraded::of(stage) {
                Some(mode) => {
                    assert_eq!(fourth, Decision::Degrade(mode), "{stage}");
                    assert_eq!(t.degraded(stage), Some(mode));
                    assert!(matches!(t.on_failure(stage, 50.0), Decision::Stop { .. }), "degraded {stage} fails again");
                }
                None => assert!(matches!(fourth, Decision::Stop { ref reason } if reason.contains("4 times")), "{stage}: {fourth:?}"),
            }
            let mut slid = RestartTracker::new(policy());
            for k in 0..3 {
                slid.on_failure(stage, k as f64);
            }
            assert_eq!(slid.on_failure(stage, 12.5), Decision::Restart { after_s: 0.1, attempt: 1 }, "{stage}: 0, 1, 2 slid out");
        }
    }

    #[test]
    fn the_global_intensity_counts_all_stages() {
        let mut t = RestartTracker::new(policy());
        let order = [Stage::Compensator, Stage::Navigator, Stage::SensorEmulator, Stage::Compensator, Stage::Navigator];
        for (k, s) in order.iter().enumerate() {
            assert!(matches!(t.on_failure(*s, k as f64 * 0.1), Decision::Restart { .. }));
        }
        assert!(
            matches!(t.on_failure(Stage::SensorEmulator, 1.0), Decision::Stop { ref reason } if reason.contains("restarts of the graph"))
        );
        // A stage with a degraded mode degrades instead.
        assert_eq!(t.on_failure(Stage::Calibrator, 1.1), Decision::Degrade(Degraded::CalibrationOff));
    }

    #[test]
    fn only_the_calibrator_and_the_weigher_have_a_degraded_mode() {
        let with: Vec<_> = Stage::GRAPH.into_iter().filter(|s| Degraded::of(*s).is_some()).collect();
        assert_eq!(with, [Stage::FdiWeigher, Stage::Calibrator]);
    }

    /// SU-8's defaults (DESIGN §6): 3 restarts per stage and 6 in all within 60 s, backing
    /// off from 50 ms, doubling, capped at 2 s.
    #[test]
    fn the_default_policy_is_3_per_stage_and_6_in_all_within_60_s_backing_off_50_ms_to_2_s() {
        let p = RestartPolicy::default();
        assert_eq!((p.max_restarts, p.global_max_restarts, p.window_s, p.backoff_initial_s, p.backoff_max_s), (3, 6, 60.0, 0.05, 2.0));
        let mut t = RestartTracker::new(p);
        let backoffs: Vec<_> = (0..3)
            .map(|k| match t.on_failure(Stage::Compensator, 10.0 * k as f64) {
                Decision::Restart { after_s, .. } => after_s,
                d => panic!("{d:?}"),
            })
            .collect();
        assert_eq!(backoffs, [0.05, 0.1, 0.2]);
        assert!(matches!(t.on_failure(Stage::Compensator, 59.0), Decision::Stop { .. }), "the fourth within 60 s");
        // The cap: 50 ms · 2^(n−1) reaches 2 s at the seventh restart (3.2 s, capped).
        let mut long = RestartTracker::new(RestartPolicy { max_restarts: 10, global_max_restarts: 10, ..p });
        let last = (0..7).map(|k| long.on_failure(Stage::Navigator, k as f64)).last().unwrap();
        assert_eq!(last, Decision::Restart { after_s: 2.0, attempt: 7 });
        // Six in all: the seventh failure across stages within 60 s escalates.
        let mut all = RestartTracker::new(p);
        for (k, s) in [Stage::Compensator, Stage::Navigator, Stage::SensorEmulator].iter().cycle().take(6).enumerate() {
            assert!(matches!(all.on_failure(*s, k as f64), Decision::Restart { .. }), "failure {k}");
        }
        assert!(matches!(all.on_failure(Stage::Navigator, 6.0), Decision::Stop { ref reason } if reason.contains("7 restarts")));
    }

    /// The window's edges: a failure exactly `window_s` after an earlier one still counts it
    /// (the window is closed), one a microsecond later does not.
    #[test]
    fn the_window_holds_a_failure_exactly_window_s_old_and_not_one_older() {
        let p = RestartPolicy::default();
        let mut at_edge = RestartTracker::new(p);
        for t in [0.0, 1.0, 2.0] {
            at_edge.on_failure(Stage::Navigator, t);
        }
        assert!(matches!(at_edge.on_failure(Stage::Navigator, 60.0), Decision::Stop { .. }));
        let mut past = RestartTracker::new(p);
        for t in [0.0, 1.0, 2.0] {
            past.on_failure(Stage::Navigator, t);
        }
        assert_eq!(past.on_failure(Stage::Navigator, 60.000_001), Decision::Restart { after_s: 0.2, attempt: 3 });
    }

    /// The graph's window has the same edges as a stage's: a failure of another stage exactly
    /// window_s old still counts toward the global limit, one older does not (cargo-mutants
    /// found `>` → `>=`, `==` and `-` → `+` in the global pruning caught by nothing). The
    /// failures start at 5 s so that a sum in place of the difference would prune them all.
    #[test]
    fn the_global_window_holds_a_failure_exactly_window_s_old_and_not_one_older() {
        let five = [Stage::Compensator, Stage::Navigator, Stage::SensorEmulator, Stage::Compensator, Stage::Navigator];
        let fly = |last_s: f64| {
            let mut t = RestartTracker::new(policy());
            for (k, s) in five.iter().enumerate() {
                assert!(matches!(t.on_failure(*s, 5.0 + k as f64 * 0.1), Decision::Restart { .. }));
            }
            // The sensor emulator's own count (one failure, at 5.2 s) stays under its limit
            // of 3: only the graph's count decides.
            t.on_failure(Stage::SensorEmulator, last_s)
        };
        // At 15.0 s the first failure (5.0 s) is exactly 10 s old: still in, six in all.
        assert!(matches!(fly(15.0), Decision::Stop { ref reason } if reason.contains("restarts of the graph")), "{:?}", fly(15.0));
        // At 15.25 s those at 5.0, 5.1 and 5.2 s are out: two left, a restart.
        assert!(matches!(fly(15.25), Decision::Restart { .. }), "{:?}", fly(15.25));
    }
}
