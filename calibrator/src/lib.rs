//! The calibrator stage: watches the compensated outputs and the weigher's estimate of
//! every frame, pairs them by `seq`, and (with in-flight calibration) turns the per-sensor
//! error estimates into coefficient corrections for the compensator.
//!
//! This version joins the graph and listens: it pairs and counts frames and issues no
//! update. The estimation (LMS noise filter, recursive least squares on c0/c1/c2, dead,
//! correction and isolation bands) is the next increment, and the classical scheme needs
//! none of it.
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

use icd::frames::{CoeffUpdate, CompFrame, EstFrame};
use std::collections::VecDeque;

#[derive(Default)]
pub struct Calibrator {
    comp: VecDeque<CompFrame>,
    est: VecDeque<EstFrame>,
    paired: u64,
}

impl Calibrator {
    pub fn new() -> Calibrator {
        Calibrator::default()
    }

    /// Frames seen on both inputs and worked on.
    pub fn frames_done(&self) -> u64 {
        self.paired
    }

    pub fn push_comp(&mut self, c: &CompFrame) {
        self.comp.push_back(*c);
    }

    pub fn push_est(&mut self, e: &EstFrame) {
        self.est.push_back(*e);
    }

    /// Works on every frame seen on both inputs; returns the updates to send.
    pub fn drain(&mut self, updates: &mut Vec<CoeffUpdate>) {
        while let (Some(c), Some(e)) = (self.comp.front(), self.est.front()) {
            if c.seq < e.seq {
                // The weigher skipped it (a repeat it dropped): nothing to pair with.
                self.comp.pop_front();
                continue;
            }
            if e.seq < c.seq {
                self.est.pop_front();
                continue;
            }
            let (c, e) = (self.comp.pop_front().expect("front"), self.est.pop_front().expect("front"));
            self.step(&c, &e, updates);
        }
    }

    fn step(&mut self, _c: &CompFrame, _e: &EstFrame, _updates: &mut Vec<CoeffUpdate>) {
        self.paired += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_pair_by_seq_in_any_arrival_order() {
        let mut cal = Calibrator::new();
        let mut up = Vec::new();
        for s in 0..5 {
            cal.push_comp(&CompFrame { seq: s, ..Default::default() });
        }
        cal.drain(&mut up);
        assert_eq!(cal.frames_done(), 0);
        for s in [0, 1, 3, 4] {
            cal.push_est(&EstFrame { seq: s, ..Default::default() });
        }
        cal.drain(&mut up);
        assert_eq!(cal.frames_done(), 4);
        assert!(up.is_empty());
    }
}
