//! What a flight in progress looks like now, for the status telemetry (`supervisor top`):
//! the latest events and corrections, read from the recorder without copying its lists.

use super::FlightRecorder;
use crate::report::Event;
use icd::frames::CoeffUpdate;

impl FlightRecorder {
    /// The `n` latest events of the stages and of the supervisor, oldest first, in the
    /// report's order ([`Event::report_order`]). Each list only grows, in the order things
    /// were seen, so the latest of the union are among the last `n` of each.
    pub fn latest_events(&self, n: usize) -> Vec<Event> {
        let stages = &self.events[self.events.len().saturating_sub(n)..];
        let own = &self.supervision[self.supervision.len().saturating_sub(n)..];
        let mut events: Vec<Event> = stages.iter().map(Self::event).chain(own.iter().cloned()).collect();
        events.sort_by(Event::report_order);
        events.split_off(events.len().saturating_sub(n))
    }

    /// Events so far, the stages' and the supervisor's.
    pub fn events_total(&self) -> usize {
        self.events.len() + self.supervision.len()
    }

    /// The calibrator's latest correction in force (totals against the ground calibration).
    pub fn latest_correction(&self) -> CoeffUpdate {
        self.coeff_updates.last().copied().unwrap_or_default()
    }

    /// How often a supervisor took this flight over from the one before it.
    pub fn supervisor_restarts(&self) -> u32 {
        self.restarts.iter().filter(|r| r.process == icd::stage::Stage::Supervisor.name()).count() as u32
    }
}
