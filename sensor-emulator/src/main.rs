//! hexad-sensor-emulator: emits raw and truth frames, as fast as the graph takes them
//! (fast pace) or on the wall clock at the sensor rate (realtime pace). All physics is in
//! the library; this loop only paces, stamps and sends.

use bus::{EVENTS_PER_PASS, ReplayOutbox, StageContext, Work, answer_replays};
use icd::frames::{EventFrame, EventKind, RawFrame, TruthFrame, monotonic_ns};
use icd::services::{RAW, TRUTH};
use icd::stage::Stage;
use sensor_emulator::Emulator;
use sensor_emulator::pace::{Pacer, Release};
use std::process::ExitCode;

/// Counted, so that the report shows this stage allocates nothing in flight.
#[global_allocator]
static ALLOCATOR: bus::alloc::CountingAllocator = bus::alloc::CountingAllocator;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::SensorEmulator) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let batch = ctx.run.batch_frames as usize;
    let pace = ctx.run.pace;
    let (raw_out, truth_out) = match ctx.ports(|bus| {
        Ok((ReplayOutbox::new(bus.outbox::<RawFrame>(&RAW, batch)?), ReplayOutbox::new(bus.outbox::<TruthFrame>(&TRUTH, batch)?)))
    }) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let mut emu = Emulator::new(&ctx.run.scenario, &ctx.run.ground);
    // A restart flies the same deterministic flight again, unsent, up to where it stopped.
    for _ in 0..ctx.first_seq() {
        if emu.step().is_none() {
            break;
        }
    }
    let dt_ns = ctx.run.scenario.dt_ns();
    let mut raws = Vec::with_capacity(batch);
    let mut truths = Vec::with_capacity(batch);
    let mut events = Vec::with_capacity(EVENTS_PER_PASS);
    // A restart keeps the flight's schedule (the outage's samples are then late).
    let mut pacer = Pacer::new(pace, dt_ns, ctx.resume.as_ref().map(|r| r.schedule_t0_ns));
    ctx.run(&[&raw_out, &truth_out], |tick| {
        answer_replays(tick, &raw_out)?;
        answer_replays(tick, &truth_out)?;
        let c = &mut *tick.counters;
        let now = monotonic_ns();
        events.clear();
        while raws.len() < batch.max(1) {
            match pacer.release(c.frames_done, now) {
                Release::NotYet => break,
                Release::Go => {}
                Release::Late { late_ns, first_of_episode } => {
                    c.deadline_misses += 1;
                    if first_of_episode {
                        let e = EventFrame::new(EventKind::DeadlineMiss, Stage::SensorEmulator, c.frames_done, (c.frames_done + 1) * dt_ns);
                        events.push(e.with_values(late_ns as f64 * 1e-3, 0.0));
                    }
                }
            }
            let Some((raw, truth)) = emu.step() else {
                break;
            };
            raws.push(raw);
            truths.push(truth);
            c.frames_done += 1;
        }
        let stamp = monotonic_ns();
        for (r, t) in raws.iter_mut().zip(truths.iter_mut()) {
            r.t_emit_ns = stamp;
            t.t_emit_ns = stamp;
        }
        raw_out.send(&raws)?;
        truth_out.send(&truths)?;
        tick.events.send(&events)?;
        c.frames_out += raws.len() as u64;
        raws.clear();
        truths.clear();
        if c.frames_done >= emu.frames_total() {
            return Ok(Work::Finished);
        }
        Ok(match pacer.wake_ns(c.frames_done) {
            None => Work::Busy,
            Some(t) => Work::SleepUntil(t),
        })
    })
}
