//! A recorded flight re-flown (DESIGN §11, `supervisor replay`): the stages downstream of
//! a recorded stream, fed its frames one at a time, each released only once the stages
//! have done everything the previous one allowed — lockstep by construction, as fast as
//! they go. What the stages give out goes to a [`FlightSink`].
//!
//! From `raw`, the compensator, the weigher, the calibrator and the navigator; from
//! `comp`, all but the compensator; from `est`, the navigator (and the calibrator, which
//! takes comp and est). The calibrator is re-run ([`Calibration::Rerun`], its updates fed
//! back to the compensator as in flight) or its recorded messages are used
//! ([`Calibration::Recorded`]: each offered to the compensator once the frames before its
//! watermark are in, as the calibrator sent it then). Either way an update takes effect at
//! the frame it names, so the navigation comes out bit for bit if the stages are the ones
//! that flew.

use crate::{FlightSink, Pipeline};
use calibrator::{Calibrator, CalibratorConfig};
use compensator::Compensator;
use fdi_weigher::{Weigher, WeigherConfig};
use icd::frames::{CoeffUpdate, CompFrame, EstFrame, EventFrame, RawFrame};
use icd::run::RunConfig;
use navigator::Navigator;
use std::collections::VecDeque;

/// The recorded stream the replay starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum From {
    Raw,
    Comp,
    Est,
}

/// Where the calibrator's word comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Calibration {
    Rerun,
    Recorded,
}

/// The recorded streams a replay reads (each in its recorded order).
#[derive(Debug, Clone, Default)]
pub struct Recorded {
    pub raw: Vec<RawFrame>,
    pub comp: Vec<CompFrame>,
    pub est: Vec<EstFrame>,
    pub coeff: Vec<CoeffUpdate>,
}

/// Re-flies `recorded` from `from` with the stages of `run`.
pub fn replay(run: &RunConfig, from: From, calibration: Calibration, recorded: &Recorded, sink: &mut impl FlightSink) {
    match (from, calibration) {
        (From::Raw, Calibration::Rerun) => {
            let mut pipeline = Pipeline::new(run);
            for raw in &recorded.raw {
                pipeline.step(raw, sink);
            }
            pipeline.finish(sink);
        }
        (From::Raw, Calibration::Recorded) => from_raw_with_recorded_updates(run, recorded, sink),
        (From::Comp, _) => {
            let mut rest = Downstream::new(run, calibration == Calibration::Rerun);
            for c in &recorded.comp {
                rest.comp(c, sink);
            }
            rest.finish(sink);
            if calibration == Calibration::Recorded {
                recorded.coeff.iter().for_each(|u| sink.on_coeff(u));
            }
        }
        (From::Est, _) => {
            let mut navigator = Navigator::new(&run.alignment);
            let mut calibrator =
                (calibration == Calibration::Rerun).then(|| Calibrator::new(CalibratorConfig::from_scenario(&run.scenario)));
            let (mut events, mut updates) = (Vec::new(), Vec::new());
            let mut comps = recorded.comp.iter().peekable();
            for e in &recorded.est {
                if let Some(cal) = &mut calibrator {
                    while let Some(c) = comps.next_if(|c| c.seq <= e.seq) {
                        cal.push_comp(c);
                    }
                    cal.push_est(e);
                    cal.drain(&mut updates, &mut events);
                    updates.drain(..).for_each(|u| sink.on_coeff(&u));
                }
                if let Some(n) = navigator.step(e, &mut events) {
                    sink.on_nav(&n);
                }
                events.drain(..).for_each(|ev| sink.on_event(&ev));
            }
            if calibration == Calibration::Recorded {
                recorded.coeff.iter().for_each(|u| sink.on_coeff(u));
            }
        }
    }
}

/// The weigher, the navigator and (re-run) the calibrator, fed compensated frames.
struct Downstream {
    weigher: Weigher,
    calibrator: Option<Calibrator>,
    navigator: Navigator,
    events: Vec<EventFrame>,
    updates: Vec<CoeffUpdate>,
}

impl Downstream {
    fn new(run: &RunConfig, rerun_calibrator: bool) -> Downstream {
        let s = &run.scenario;
        let mut weigher = Weigher::new(WeigherConfig::from_scenario(s));
        for (seq, cmd) in icd::frames::OperatorCommand::from_scenario(s) {
            weigher.command(seq, cmd);
        }
        Downstream {
            weigher,
            calibrator: rerun_calibrator.then(|| Calibrator::new(CalibratorConfig::from_scenario(s))),
            navigator: Navigator::new(&run.alignment),
            events: Vec::new(),
            updates: Vec::new(),
        }
    }

    /// One compensated frame through, and what the calibrator says after it.
    fn comp(&mut self, c: &CompFrame, sink: &mut impl FlightSink) {
        if let Some(cal) = &mut self.calibrator {
            cal.push_comp(c);
        }
        if let Some(e) = self.weigher.step(c, &mut self.events) {
            sink.on_est(&e);
            if let Some(cal) = &mut self.calibrator {
                cal.push_est(&e);
            }
            if let Some(n) = self.navigator.step(&e, &mut self.events) {
                sink.on_nav(&n);
            }
        }
        if let Some(cal) = &mut self.calibrator {
            cal.drain(&mut self.updates, &mut self.events);
        }
        self.updates.drain(..).for_each(|u| sink.on_coeff(&u));
        self.events.drain(..).for_each(|e| sink.on_event(&e));
    }

    fn finish(&mut self, sink: &mut impl FlightSink) {
        self.updates.clear();
        self.events.drain(..).for_each(|e| sink.on_event(&e));
    }
}

/// From raw frames with the calibrator's recorded messages: each message is offered to the
/// compensator before the first raw frame at or after its watermark (the calibrator had
/// worked through the frames before it when it sent it), and every message is its own
/// word, so the coefficient stream given out is the recorded one.
fn from_raw_with_recorded_updates(run: &RunConfig, recorded: &Recorded, sink: &mut impl FlightSink) {
    let s = &run.scenario;
    let mut compensator = if s.scheme.in_flight_calibration {
        Compensator::in_loop(&run.ground, s.calibration.update_latency_frames as u64)
    } else {
        Compensator::new(&run.ground)
    }
    .with_sample_interval_ns(s.dt_ns());
    let mut rest = Downstream::new(run, false);
    let mut updates = recorded.coeff.iter().peekable();
    let (mut waiting, mut comp, mut events) = (VecDeque::new(), Vec::new(), Vec::new());
    let mut through = |compensator: &mut Compensator, waiting: &mut VecDeque<RawFrame>, sink: &mut dyn FnMut(&CompFrame)| loop {
        comp.clear();
        compensator.step_ready(waiting, &mut comp, &mut events);
        if comp.is_empty() {
            break;
        }
        comp.iter().for_each(&mut *sink);
    };
    for raw in &recorded.raw {
        while let Some(u) = updates.next_if(|u| u.watermark_seq <= raw.seq) {
            compensator.offer_logged(u, &mut rest.events);
            sink.on_coeff(u);
        }
        waiting.push_back(*raw);
        let mut pending = Vec::new();
        through(&mut compensator, &mut waiting, &mut |c| pending.push(*c));
        for c in &pending {
            sink.on_comp(c);
            rest.comp(c, sink);
        }
    }
    for u in updates {
        compensator.offer_logged(u, &mut rest.events);
        sink.on_coeff(u);
    }
    compensator.release_loop();
    let mut pending = Vec::new();
    through(&mut compensator, &mut waiting, &mut |c| pending.push(*c));
    for c in &pending {
        sink.on_comp(c);
        rest.comp(c, sink);
    }
    events.iter().for_each(|e| sink.on_event(e));
    rest.finish(sink);
}
