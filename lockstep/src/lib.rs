//! The stages of hexad called in sequence on one thread, frame by frame: the sensor
//! emulator, the compensator, the fdi-weigher, the calibrator and the navigator, as state
//! machines, with no channel, no thread and no process between them. What comes out goes to
//! a [`FlightSink`] (the supervisor's flight recorder, a campaign's statistics).
//!
//! Why it exists: a Monte Carlo campaign flies thousands of flights, one per core; six
//! threads per flight would contend for two cores. And it is a third way to fly a scenario
//! that must give bit-identical navigation to the process graph and the threaded in-process
//! pipeline: the calibration loop is deterministic by construction (an update names the frame
//! it takes effect at, DESIGN §3), so the order stages run in cannot change a bit.
//!
//! Order per raw frame: the compensator takes it (it holds frames the calibrator's
//! watermark does not yet allow, as in the graph), then every frame it compensates goes to
//! the weigher, both to the calibrator, the estimate to the navigator; the calibrator's
//! updates and watermark go back to the compensator before the next frame.
//!
//! The requirements this crate meets and the tests that prove them: `DESIGN.md`.

use calibrator::{Calibrator, CalibratorConfig};
use compensator::Compensator;
use fdi_weigher::{Weigher, WeigherConfig};
use icd::frames::{CoeffUpdate, CompFrame, EstFrame, EventFrame, NavFrame, RawFrame, TruthFrame};
use icd::run::RunConfig;
use navigator::Navigator;
use sensor_emulator::Emulator;
use std::collections::VecDeque;

pub mod replay;

/// Where a flight's outputs go.
pub trait FlightSink {
    fn on_truth(&mut self, t: &TruthFrame);
    fn on_nav(&mut self, n: &NavFrame);
    fn on_event(&mut self, e: &EventFrame);
    /// Every message of the calibrator (watermarks too).
    fn on_coeff(&mut self, u: &CoeffUpdate);
    /// The weigher's estimate of every frame (a campaign counts its tests and alarms).
    fn on_est(&mut self, _e: &EstFrame) {}
    /// Every compensated frame (a replay compares them with the recorded ones).
    fn on_comp(&mut self, _c: &CompFrame) {}
}

/// Frames each stage took in and gave out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageCounts {
    pub frames_in: u64,
    pub frames_out: u64,
}

/// What the stages did over a flight: emulator, compensator, weigher, calibrator, navigator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    pub emulator: StageCounts,
    pub compensator: StageCounts,
    pub weigher: StageCounts,
    pub calibrator: StageCounts,
    pub navigator: StageCounts,
}

/// The four stages after the emulator, fed one raw frame at a time. A clone goes on from
/// where its original is, as a second flight fed the same frames so far would.
#[derive(Clone)]
pub struct Pipeline {
    compensator: Compensator,
    weigher: Weigher,
    calibrator: Calibrator,
    navigator: Navigator,
    /// Raw frames the compensator holds for the calibrator's watermark.
    waiting: VecDeque<RawFrame>,
    // Buffers kept across frames: no allocation per frame.
    comp: Vec<CompFrame>,
    events: Vec<EventFrame>,
    updates: Vec<CoeffUpdate>,
    pub counts: Counts,
}

impl Pipeline {
    /// The stages of `run`, configured as the stage binaries configure themselves.
    pub fn new(run: &RunConfig) -> Pipeline {
        let s = &run.scenario;
        let compensator = if s.scheme.in_flight_calibration {
            Compensator::in_loop(&run.ground, s.calibration.update_latency_frames as u64)
        } else {
            Compensator::new(&run.ground)
        }
        .with_sample_interval_ns(s.dt_ns());
        let mut weigher = Weigher::new(WeigherConfig::from_scenario(s));
        for (seq, cmd) in icd::frames::OperatorCommand::from_scenario(s) {
            weigher.command(seq, cmd);
        }
        Pipeline {
            compensator,
            weigher,
            calibrator: Calibrator::new(CalibratorConfig::from_scenario(s)),
            navigator: Navigator::new(&run.alignment),
            waiting: VecDeque::new(),
            comp: Vec::new(),
            events: Vec::new(),
            updates: Vec::new(),
            counts: Counts::default(),
        }
    }

    /// Takes one raw frame and moves everything it allows through the stages.
    pub fn step(&mut self, raw: &RawFrame, sink: &mut impl FlightSink) {
        self.counts.compensator.frames_in += 1;
        self.waiting.push_back(*raw);
        self.run(sink);
    }

    /// Moves through the stages every frame the compensator may compensate.
    fn run(&mut self, sink: &mut impl FlightSink) {
        loop {
            self.comp.clear();
            self.compensator.step_ready(&mut self.waiting, &mut self.comp, &mut self.events);
            if self.comp.is_empty() {
                break;
            }
            self.counts.compensator.frames_out += self.comp.len() as u64;
            for c in &self.comp {
                sink.on_comp(c);
                self.counts.weigher.frames_in += 1;
                self.counts.calibrator.frames_in += 1;
                self.calibrator.push_comp(c);
                if let Some(e) = self.weigher.step(c, &mut self.events) {
                    self.counts.weigher.frames_out += 1;
                    sink.on_est(&e);
                    self.counts.calibrator.frames_in += 1;
                    self.counts.navigator.frames_in += 1;
                    self.calibrator.push_est(&e);
                    if let Some(n) = self.navigator.step(&e, &mut self.events) {
                        self.counts.navigator.frames_out += 1;
                        sink.on_nav(&n);
                    }
                }
            }
            self.calibrator.drain(&mut self.updates, &mut self.events);
            for u in &self.updates {
                if u.is_decision() {
                    self.counts.calibrator.frames_out += 1;
                }
                self.compensator.offer_logged(u, &mut self.events);
                sink.on_coeff(u);
            }
            self.updates.clear();
            for e in &self.events {
                sink.on_event(e);
            }
            self.events.clear();
        }
        // What the compensator raised while it held frames back.
        for e in &self.events {
            sink.on_event(e);
        }
        self.events.clear();
    }

    /// The end of the flight: the compensator gives up waiting for a calibrator that has
    /// nothing more to say, and what it held goes through.
    pub fn finish(&mut self, sink: &mut impl FlightSink) {
        self.compensator.release_loop();
        self.run(sink);
    }
}

/// Flies the scenario of `run` from its emulator; returns what each stage counted.
pub fn fly(run: &RunConfig, sink: &mut impl FlightSink) -> Counts {
    fly_from(Emulator::new(&run.scenario, &run.ground), run, sink)
}

/// Flies `run` with the samples of `emulator` (a campaign hands in one that replays a
/// recorded trajectory).
pub fn fly_from(mut emulator: Emulator, run: &RunConfig, sink: &mut impl FlightSink) -> Counts {
    let mut pipeline = Pipeline::new(run);
    let truth_too = emulator.has_truth();
    while let Some((raw, truth)) = emulator.step() {
        pipeline.counts.emulator.frames_out += 1;
        if truth_too {
            sink.on_truth(&truth);
        }
        if let Some(gap) = emulator.gap_event(raw.seq) {
            sink.on_event(&gap);
        }
        pipeline.step(&raw, sink);
    }
    pipeline.finish(sink);
    pipeline.counts
}
