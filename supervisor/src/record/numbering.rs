//! The stages' event numbers, as the supervisor judges them (DESIGN §12): every event a
//! stage process raises carries how many it raised before (`EventFrame::number`), so a
//! repeat is told from a new event and a gap is said, never silent. Two moments break the
//! plain "next number or a gap" rule, and each has its own state here:
//!
//! - A supervisor that takes a flight over asks each stage to replay its events from the
//!   first one it lacks; an event the stage raised before it read that request can reach
//!   the new supervisor first (a publisher connects to a new subscriber on its next send).
//!   Until the stage has answered, its events wait here, by number, and are judged in order
//!   once the replay is in (CI, 2026-12-20: judged on arrival, such an early event made
//!   the replayed ones before it look lost).
//! - A stage restarted is a new process that numbers its events from 0 again, and redoes
//!   the frames since its last heartbeat: its numbering starts over, and an event equal in
//!   every field but its number to one the earlier process raised is that event again.

use icd::frames::EventFrame;
use std::collections::{BTreeMap, BTreeSet};

/// What tells one event from another besides its number: the frame, its time, the kind,
/// the sensor and the figures (bit for bit: a redone frame gives the same).
type EventKey = (u64, u64, u32, u32, u64, u64);

fn key(e: &EventFrame) -> EventKey {
    (e.seq, e.t_ns, e.kind, e.sensor, e.value.to_bits(), e.value2.to_bits())
}

/// An event judged new by its number: `lost_before` events of its stage never came
/// before it; `raised_before` when an earlier process of the stage raised it already
/// (not to be kept twice).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Admitted {
    pub event: EventFrame,
    pub lost_before: u32,
    pub raised_before: bool,
}

#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct EventNumbering {
    /// Per stage code, the number expected next.
    next: BTreeMap<u32, u32>,
    /// Per stage code, what its earlier processes raised (a restarted stage's repeats).
    #[serde(default)]
    raised_before: BTreeMap<u32, BTreeSet<EventKey>>,
    /// Per stage code, while its replay to a supervisor that took over is not answered:
    /// the events that came, by number. (Not kept in a snapshot: one is written only once
    /// the adoption is done.)
    #[serde(skip)]
    awaiting: BTreeMap<u32, BTreeMap<u32, EventFrame>>,
}

impl EventNumbering {
    /// Per stage code, the number of the next event expected from it.
    pub fn next(&self) -> &BTreeMap<u32, u32> {
        &self.next
    }

    /// Takes an event in: none for a repeat, or while its stage's replay is awaited (then
    /// [`EventNumbering::replay_answered`] gives them).
    pub fn admit(&mut self, e: &EventFrame) -> Option<Admitted> {
        if let Some(waiting) = self.awaiting.get_mut(&e.stage) {
            waiting.entry(e.number).or_insert(*e);
            return None;
        }
        self.judge(e)
    }

    fn judge(&mut self, e: &EventFrame) -> Option<Admitted> {
        let next = self.next.entry(e.stage).or_insert(0);
        if e.number < *next {
            return None;
        }
        let lost_before = e.number - *next;
        *next = e.number.wrapping_add(1);
        let raised_before = self.raised_before.get_mut(&e.stage).is_some_and(|before| before.remove(&key(e)));
        Some(Admitted { event: *e, lost_before, raised_before })
    }

    /// A supervisor took the flight over and asked `stage` for its events from the first
    /// it lacks: they wait until [`EventNumbering::replay_answered`].
    pub fn await_replay(&mut self, stage: u32) {
        self.awaiting.entry(stage).or_default();
    }

    /// The stage has answered the replay (and everything it sent before its answer has
    /// been taken in): what waited, judged in order.
    pub fn replay_answered(&mut self, stage: u32) -> Vec<Admitted> {
        let waited = self.awaiting.remove(&stage).unwrap_or_default();
        waited.values().filter_map(|e| self.judge(e)).collect()
    }

    /// `stage` is started again as a new process, which numbers from 0; `raised` are the
    /// events its earlier processes raised.
    pub fn restarted<'a>(&mut self, stage: u32, raised: impl Iterator<Item = &'a EventFrame>) {
        self.next.insert(stage, 0);
        self.awaiting.remove(&stage);
        self.raised_before.insert(stage, raised.filter(|e| e.stage == stage).map(key).collect());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(number: u32, seq: u64) -> EventFrame {
        EventFrame { stage: 3, number, seq, kind: 1, ..Default::default() }
    }

    fn kept(a: &[Admitted]) -> Vec<(u64, u32)> {
        a.iter().filter(|a| !a.raised_before).map(|a| (a.event.seq, a.lost_before)).collect()
    }

    #[test]
    fn in_order_events_are_kept_a_repeat_is_dropped_and_a_gap_is_counted() {
        let mut n = EventNumbering::default();
        assert_eq!(kept(&Vec::from_iter(n.admit(&ev(0, 10)))), [(10, 0)]);
        assert!(n.admit(&ev(0, 10)).is_none());
        assert_eq!(kept(&Vec::from_iter(n.admit(&ev(3, 40)))), [(40, 2)]);
        assert_eq!(n.next().get(&3), Some(&4));
    }

    /// The take-over: events 5 and 6 came before the replay from 2, which repeats them.
    #[test]
    fn an_event_that_overtakes_the_replay_waits_for_it_and_nothing_is_called_lost() {
        let mut n = EventNumbering::default();
        for i in 0..2 {
            n.admit(&ev(i, i as u64));
        }
        n.await_replay(3);
        for i in [5, 6, 2, 3, 4, 5, 6] {
            assert!(n.admit(&ev(i, i as u64)).is_none());
        }
        assert_eq!(kept(&n.replay_answered(3)), [(2, 0), (3, 0), (4, 0), (5, 0), (6, 0)]);
        assert_eq!(kept(&Vec::from_iter(n.admit(&ev(7, 7)))), [(7, 0)]);
    }

    /// A replay that could not reach back far enough: the gap is said once it is answered.
    #[test]
    fn a_replay_that_starts_late_leaves_the_gap_said() {
        let mut n = EventNumbering::default();
        n.admit(&ev(0, 0));
        n.await_replay(3);
        n.admit(&ev(4, 4));
        assert_eq!(kept(&n.replay_answered(3)), [(4, 3)]);
    }

    /// A restarted stage numbers from 0: its new events are kept (they were dropped as
    /// repeats before: a weigher restarted after three events lost its next detections),
    /// the events of the frames it redoes are not kept twice.
    #[test]
    fn a_restarted_stage_numbers_from_zero_and_its_redone_events_are_not_kept_twice() {
        let mut n = EventNumbering::default();
        let before: Vec<EventFrame> = (0..3).map(|i| ev(i, 100 + i as u64)).collect();
        for e in &before {
            n.admit(e);
        }
        n.restarted(3, before.iter());
        // It redoes frame 102 (the same event again), then raises a new one at 200.
        assert_eq!(kept(&Vec::from_iter(n.admit(&ev(0, 102)))), []);
        assert_eq!(kept(&Vec::from_iter(n.admit(&ev(1, 200)))), [(200, 0)]);
        assert_eq!(n.next().get(&3), Some(&2));
    }
}
