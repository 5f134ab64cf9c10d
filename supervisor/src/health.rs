//! What the supervisor knows of each stage's health: its latest heartbeat (the frame it
//! finished last, its counters, its state) and when it was heard. Pure bookkeeping — the
//! clock comes in as an argument — so hang detection is unit-tested without processes.
//!
//! A stage that waits in a send on a full consumer beats `Blocked` (the bus does it from
//! the back-pressure wait), so silence means the stage itself stopped: crashed, hung, or
//! SIGSTOPped.

use crate::record::ProcessCounters;
use icd::frames::{Heartbeat, StageState};
use icd::stage::Stage;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Where a state sits in the life of a stage (Blocked is a kind of Running).
fn rank(state: StageState) -> u32 {
    match state {
        StageState::Starting => 0,
        StageState::Ready => 1,
        StageState::Running | StageState::Blocked => 2,
        StageState::Done => 3,
        StageState::Failed => 0,
    }
}

#[derive(Default)]
pub struct Health {
    last: BTreeMap<Stage, (Heartbeat, Instant)>,
    /// The process each stage runs in now: beats of a dead predecessor still in flight
    /// must not speak for its replacement.
    pids: BTreeMap<Stage, u32>,
    /// Deadline misses already reported per stage.
    misses_seen: BTreeMap<Stage, u64>,
    /// Counters of the stage's earlier, dead processes (frames in, out, deadline misses).
    carried: BTreeMap<Stage, (u64, u64, u64)>,
}

impl Health {
    pub fn on(&mut self, hb: &Heartbeat, now: Instant) {
        if let Some(stage) = Stage::from_code(hb.stage) {
            if self.pids.get(&stage).is_some_and(|pid| *pid != hb.pid) {
                return;
            }
            self.last.insert(stage, (*hb, now));
        }
    }

    /// From now on only beats from process `pid` count for `stage`; what the process it
    /// replaces had counted is carried over.
    pub fn expect(&mut self, stage: Stage, pid: u32) {
        self.pids.insert(stage, pid);
        if let Some((h, _)) = self.last.remove(&stage) {
            let c = self.carried.entry(stage).or_default();
            *c = (c.0 + h.frames_in, c.1 + h.frames_out, c.2 + h.deadline_misses);
        }
        self.misses_seen.remove(&stage);
    }

    pub fn heartbeat(&self, stage: Stage) -> Option<&Heartbeat> {
        self.last.get(&stage).map(|(h, _)| h)
    }

    pub fn state(&self, stage: Stage) -> Option<StageState> {
        self.heartbeat(stage).map(|h| StageState::from_code(h.state))
    }

    /// Every stage of `among` is at least in `state` (and none failed).
    pub fn all_at_least(&self, among: &[Stage], state: StageState) -> bool {
        among.iter().all(|s| self.state(*s).is_some_and(|st| st != StageState::Failed && rank(st) >= rank(state)))
    }

    /// The first stage of `among` that reported a failure.
    pub fn failed(&self, among: &[Stage]) -> Option<Stage> {
        among.iter().copied().find(|s| self.state(*s) == Some(StageState::Failed))
    }

    /// The stages of `among` not heard for longer than `timeout` (with how long).
    pub fn silent(&self, among: &[Stage], now: Instant, timeout: Duration) -> Vec<(Stage, Duration)> {
        among
            .iter()
            .filter_map(|s| self.last.get(s).map(|(_, t)| (*s, now.saturating_duration_since(*t))))
            .filter(|(_, quiet)| *quiet > timeout)
            .collect()
    }

    /// New deadline misses of each stage since the last call (the slow-stage signal).
    pub fn new_deadline_misses(&mut self) -> Vec<(Stage, u64, u64)> {
        let mut out = Vec::new();
        for (stage, (hb, _)) in &self.last {
            let seen = self.misses_seen.entry(*stage).or_insert(0);
            if hb.deadline_misses > *seen {
                out.push((*stage, hb.deadline_misses - *seen, hb.frames_done));
                *seen = hb.deadline_misses;
            }
        }
        out
    }

    pub fn counters(&self, restarts: impl Fn(Stage) -> u32) -> Vec<(Stage, ProcessCounters)> {
        Stage::GRAPH
            .iter()
            .map(|s| {
                let h = self.heartbeat(*s).copied().unwrap_or_default();
                let (i, o, m) = self.carried.get(s).copied().unwrap_or_default();
                let counters = ProcessCounters {
                    restarts: restarts(*s),
                    frames_in: i + h.frames_in,
                    frames_out: o + h.frames_out,
                    deadline_misses: m + h.deadline_misses,
                };
                (*s, counters)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn beat(stage: Stage, state: StageState, frames_done: u64) -> Heartbeat {
        Heartbeat { stage: stage as u32, state: state as u32, frames_done, ..Default::default() }
    }

    #[test]
    fn a_stage_not_heard_past_the_timeout_is_silent_and_a_blocked_one_is_running() {
        let t0 = Instant::now();
        let mut h = Health::default();
        h.on(&beat(Stage::Navigator, StageState::Running, 10), t0);
        h.on(&beat(Stage::Compensator, StageState::Blocked, 10), t0 + Duration::from_millis(900));
        let silent = h.silent(&Stage::GRAPH, t0 + Duration::from_millis(1000), Duration::from_millis(500));
        assert_eq!(silent, [(Stage::Navigator, Duration::from_millis(1000))]);
        assert!(h.all_at_least(&[Stage::Compensator], StageState::Running));
        assert!(!h.all_at_least(&[Stage::Compensator], StageState::Done), "Blocked is not Done, whatever its code");
        h.expect(Stage::Navigator, 7);
        assert!(
            h.silent(&Stage::GRAPH, t0 + Duration::from_secs(5), Duration::from_millis(500)).iter().all(|(s, _)| *s != Stage::Navigator)
        );
    }

    #[test]
    fn beats_of_a_dead_predecessor_do_not_count() {
        let t0 = Instant::now();
        let mut h = Health::default();
        h.expect(Stage::Navigator, 200);
        h.on(&Heartbeat { pid: 100, ..beat(Stage::Navigator, StageState::Running, 50) }, t0);
        assert!(h.heartbeat(Stage::Navigator).is_none());
        h.on(&Heartbeat { pid: 200, ..beat(Stage::Navigator, StageState::Ready, 40) }, t0);
        assert_eq!(h.state(Stage::Navigator), Some(StageState::Ready));
    }

    #[test]
    fn deadline_misses_are_reported_once() {
        let t0 = Instant::now();
        let mut h = Health::default();
        h.on(&Heartbeat { deadline_misses: 3, ..beat(Stage::SensorEmulator, StageState::Running, 100) }, t0);
        assert_eq!(h.new_deadline_misses(), [(Stage::SensorEmulator, 3, 100)]);
        assert!(h.new_deadline_misses().is_empty());
        h.on(&Heartbeat { deadline_misses: 5, ..beat(Stage::SensorEmulator, StageState::Running, 200) }, t0);
        assert_eq!(h.new_deadline_misses(), [(Stage::SensorEmulator, 2, 200)]);
    }

    #[test]
    fn a_failed_stage_is_named() {
        let mut h = Health::default();
        h.on(&beat(Stage::Calibrator, StageState::Failed, 0), Instant::now());
        assert_eq!(h.failed(&Stage::GRAPH), Some(Stage::Calibrator));
        assert!(!h.all_at_least(&[Stage::Calibrator], StageState::Starting));
    }
}
