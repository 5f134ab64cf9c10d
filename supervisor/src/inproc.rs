//! The in-process reference pipeline: the same stage state machines as the process graph,
//! one thread each, joined by bounded crossbeam channels carrying the same slices of
//! frames. Same scenario and seed in fast pace ⇒ bit-identical navigation to the graph.

use crate::record::{FlightRecorder, ProcessCounters};
use calibrator::{Calibrator, CalibratorConfig};
use compensator::Compensator;
use crossbeam_channel::{Receiver, Sender, bounded, select};
use fdi_weigher::{Weigher, WeigherConfig};
use icd::frames::{CoeffUpdate, CompFrame, EstFrame, EventFrame, NavFrame, RawFrame, TruthFrame};
use icd::run::RunConfig;
use icd::stage::Stage;
use navigator::Navigator;
use sensor_emulator::Emulator;
use std::collections::VecDeque;
use std::thread;

/// Slices in flight per channel, as the graph's subscriber buffers.
const CHANNEL_SLICES: usize = icd::services::RAW.buffer_samples;

type Counts = (Stage, ProcessCounters);

fn send_all<T>(txs: &[&Sender<Vec<T>>], batch: &[T]) -> bool
where
    T: Clone,
{
    txs.iter().all(|tx| tx.send(batch.to_vec()).is_ok())
}

/// A stage's thread; its counters come back with the CPU it used (% of one core).
fn stage_thread(work: impl FnOnce() -> Counts + Send + 'static) -> thread::JoinHandle<Counts> {
    thread::spawn(move || {
        let (t0, cpu0) = (std::time::Instant::now(), bench::cpu::thread_cpu_s());
        let (stage, mut c) = work();
        c.cpu_percent = (bench::cpu::thread_cpu_s() - cpu0) / t0.elapsed().as_secs_f64().max(1e-9) * 100.0;
        (stage, c)
    })
}

/// Flies the scenario of `run` with the samples of `emu` in this process; returns the
/// recorder and each stage's counters.
pub fn fly(run: &RunConfig, emu: Emulator) -> (FlightRecorder, Vec<Counts>) {
    let batch = run.batch_frames.max(1) as usize;
    let mut recorder = FlightRecorder::new(run, emu.injection_s());
    let (raw_tx, raw_rx) = bounded::<Vec<RawFrame>>(CHANNEL_SLICES);
    let (truth_tx, truth_rx) = bounded::<Vec<TruthFrame>>(CHANNEL_SLICES);
    let (comp_fdi_tx, comp_fdi_rx) = bounded::<Vec<CompFrame>>(CHANNEL_SLICES);
    let (comp_cal_tx, comp_cal_rx) = bounded::<Vec<CompFrame>>(CHANNEL_SLICES);
    let (est_nav_tx, est_nav_rx) = bounded::<Vec<EstFrame>>(CHANNEL_SLICES);
    let (est_cal_tx, est_cal_rx) = bounded::<Vec<EstFrame>>(CHANNEL_SLICES);
    let (nav_tx, nav_rx) = bounded::<Vec<NavFrame>>(CHANNEL_SLICES);
    // Unbounded on purpose: the calibrator must never wait on the compensator, which may be
    // waiting on it (one message per batch worked on, so the backlog stays small).
    let (coeff_tx, coeff_rx) = crossbeam_channel::unbounded::<Vec<CoeffUpdate>>();
    let (ev_tx, ev_rx) = bounded::<Vec<EventFrame>>(1024);

    let ev = ev_tx.clone();
    let emulator = stage_thread(move || {
        let mut emu = emu;
        let truth_too = emu.has_truth();
        let mut c = ProcessCounters::default();
        loop {
            let mut raws = Vec::with_capacity(batch);
            let mut truths = Vec::with_capacity(batch);
            let mut events = Vec::new();
            while raws.len() < batch {
                let Some((r, t)) = emu.step() else { break };
                events.extend(emu.gap_event(r.seq));
                raws.push(r);
                if truth_too {
                    truths.push(t);
                }
            }
            if raws.is_empty() {
                break;
            }
            c.frames_out += raws.len() as u64;
            if !events.is_empty() && ev.send(events).is_err() {
                break;
            }
            if raw_tx.send(raws).is_err() || truth_tx.send(truths).is_err() {
                break;
            }
        }
        (Stage::SensorEmulator, c)
    });

    let ground = run.ground.clone();
    let dt_ns = run.scenario.dt_ns();
    let latency = run.scenario.scheme.in_flight_calibration.then_some(run.scenario.calibration.update_latency_frames as u64);
    let ev = ev_tx.clone();
    let compensator = stage_thread(move || {
        let mut comp = match latency {
            Some(l) => Compensator::in_loop(&ground, l),
            None => Compensator::new(&ground),
        }
        .with_sample_interval_ns(dt_ns);
        let mut c = ProcessCounters::default();
        let mut waiting = VecDeque::new();
        let mut raw_open = true;
        loop {
            let mut events = Vec::new();
            while let Ok(updates) = coeff_rx.try_recv() {
                updates.iter().for_each(|u| comp.offer_logged(u, &mut events));
            }
            let mut out = Vec::new();
            comp.step_ready(&mut waiting, &mut out, &mut events);
            c.frames_out += out.len() as u64;
            if !events.is_empty() {
                let _ = ev.send(events);
            }
            if !out.is_empty() && !send_all(&[&comp_fdi_tx, &comp_cal_tx], &out) {
                break;
            }
            if waiting.is_empty() && !raw_open {
                break;
            }
            if waiting.front().is_some_and(|r| !comp.ready_for(r.seq)) {
                // Blocked on the calibrator's watermark: it comes once what we sent is worked on.
                match coeff_rx.recv() {
                    Ok(updates) => {
                        let mut events = Vec::new();
                        updates.iter().for_each(|u| comp.offer_logged(u, &mut events));
                        if !events.is_empty() {
                            let _ = ev.send(events);
                        }
                    }
                    Err(_) => comp.release_loop(),
                }
            } else if raw_open {
                match raw_rx.recv() {
                    Ok(raws) => {
                        c.frames_in += raws.len() as u64;
                        waiting.extend(raws);
                    }
                    Err(_) => raw_open = false,
                }
            }
        }
        (Stage::Compensator, c)
    });

    let mut w = Weigher::new(WeigherConfig::from_scenario(&run.scenario));
    for (seq, cmd) in icd::frames::OperatorCommand::from_scenario(&run.scenario) {
        w.command(seq, cmd);
    }
    let ev = ev_tx.clone();
    let weigher = stage_thread(move || relay(Stage::FdiWeigher, comp_fdi_rx, &[est_nav_tx, est_cal_tx], ev, |f, events| w.step(f, events)));

    let cal_cfg = CalibratorConfig::from_scenario(&run.scenario);
    let (coeff_rec_tx, coeff_rec_rx) = crossbeam_channel::unbounded::<Vec<CoeffUpdate>>();
    let ev = ev_tx.clone();
    let calibrator = stage_thread(move || calibrate(cal_cfg, comp_cal_rx, est_cal_rx, coeff_tx, coeff_rec_tx, ev));

    let mut nav = Navigator::new(&run.alignment);
    let navigator = stage_thread(move || relay(Stage::Navigator, est_nav_rx, &[nav_tx], ev_tx, |e, events| nav.step(e, events)));

    let (mut truth_open, mut nav_open, mut ev_open, mut coeff_open) = (true, true, true, true);
    while truth_open || nav_open || ev_open || coeff_open {
        select! {
            recv(coeff_rec_rx) -> m => match m { Ok(b) => b.iter().for_each(|u| recorder.on_coeff(u)), Err(_) => coeff_open = false },
            recv(truth_rx) -> m => match m { Ok(b) => b.iter().for_each(|t| recorder.on_truth(t)), Err(_) => truth_open = false },
            recv(nav_rx) -> m => match m { Ok(b) => b.iter().for_each(|n| recorder.on_nav(n)), Err(_) => nav_open = false },
            recv(ev_rx) -> m => match m { Ok(b) => b.iter().for_each(|e| recorder.on_event(e)), Err(_) => ev_open = false },
        }
    }
    let counts = [emulator, compensator, weigher, calibrator, navigator].map(|h| h.join().expect("stage thread panicked"));
    (recorder, counts.to_vec())
}

/// A one-input stage as a thread: steps every frame of every slice received, sends what
/// came out to every consumer and the events raised to the recorder.
fn relay<I, O: Clone>(
    stage: Stage,
    input: Receiver<Vec<I>>,
    outputs: &[Sender<Vec<O>>],
    events_tx: Sender<Vec<EventFrame>>,
    mut step: impl FnMut(&I, &mut Vec<EventFrame>) -> Option<O>,
) -> Counts {
    let mut c = ProcessCounters::default();
    for batch in input {
        let mut events = Vec::new();
        c.frames_in += batch.len() as u64;
        let out: Vec<_> = batch.iter().filter_map(|f| step(f, &mut events)).collect();
        c.frames_out += out.len() as u64;
        if !events.is_empty() {
            let _ = events_tx.send(events);
        }
        if !send_all(&outputs.iter().collect::<Vec<_>>(), &out) {
            break;
        }
    }
    (stage, c)
}

fn calibrate(
    cfg: CalibratorConfig,
    comp_rx: Receiver<Vec<CompFrame>>,
    est_rx: Receiver<Vec<EstFrame>>,
    coeff_tx: Sender<Vec<CoeffUpdate>>,
    recorder_tx: Sender<Vec<CoeffUpdate>>,
    events_tx: Sender<Vec<EventFrame>>,
) -> Counts {
    let mut cal = Calibrator::new(cfg);
    let mut c = ProcessCounters::default();
    let (mut comp_open, mut est_open) = (true, true);
    let mut updates = Vec::new();
    while comp_open || est_open {
        select! {
            recv(comp_rx) -> m => match m {
                Ok(b) => { c.frames_in += b.len() as u64; b.iter().for_each(|f| cal.push_comp(f)) }
                Err(_) => comp_open = false,
            },
            recv(est_rx) -> m => match m {
                Ok(b) => { c.frames_in += b.len() as u64; b.iter().for_each(|f| cal.push_est(f)) }
                Err(_) => est_open = false,
            },
        }
        let mut events = Vec::new();
        cal.drain(&mut updates, &mut events);
        if !events.is_empty() {
            let _ = events_tx.send(events);
        }
        if !updates.is_empty() {
            let real: Vec<_> = updates.iter().filter(|u| u.is_decision()).copied().collect();
            c.frames_out += real.len() as u64;
            if !real.is_empty() {
                let _ = recorder_tx.send(real);
            }
            if coeff_tx.send(std::mem::take(&mut updates)).is_err() {
                // The compensator has finished: later updates would apply past the flight.
                updates.clear();
            }
        }
    }
    (Stage::Calibrator, c)
}
