//! hexad-compensator: raw (+ coeff) in, comp out. All logic is in the library; this loop
//! holds the raw frames that wait for the calibrator's watermark (closed loop only).

use bus::{EVENTS_PER_PASS, ReplayOutbox, SeqInbox, StageContext, Work, answer_replays};
use compensator::Compensator;
use icd::frames::ControlKind;
use icd::frames::{CoeffUpdate, CompFrame, RawFrame};
use icd::services::{COEFF, COMP, RAW};
use icd::stage::Stage;
use std::collections::VecDeque;
use std::process::ExitCode;

/// Counted, so that the report shows this stage allocates nothing in flight.
#[global_allocator]
static ALLOCATOR: bus::alloc::CountingAllocator = bus::alloc::CountingAllocator;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::Compensator) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let first = ctx.first_seq();
    let (raw_in, coeff_in, comp_out) = match ctx.ports(|bus| {
        Ok((
            SeqInbox::new(bus.inbox::<RawFrame>(&RAW)?, first),
            bus.inbox::<CoeffUpdate>(&COEFF)?,
            ReplayOutbox::new(bus.outbox::<CompFrame>(&COMP, batch)?),
        ))
    }) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let scheme = ctx.run.scenario.scheme;
    let calibration_off = ctx.resume.as_ref().is_some_and(|r| r.calibration_off);
    let mut comp = if scheme.in_flight_calibration && !calibration_off {
        Compensator::in_loop(&ctx.run.ground, ctx.run.scenario.calibration.update_latency_frames as u64)
    } else {
        Compensator::new(&ctx.run.ground)
    };
    comp = comp.with_sample_interval_ns(ctx.run.scenario.dt_ns());
    if let Some(r) = &ctx.resume {
        comp = comp.resumed(first, &r.coeff_updates, r.watermark_seq);
    }
    // Made once, reused on every pass: no allocation in flight. At most twice a batch waits
    // (below), so at most that many go out in a pass.
    let mut waiting: VecDeque<RawFrame> = VecDeque::with_capacity(2 * batch.max(1));
    let mut out: Vec<CompFrame> = Vec::with_capacity(2 * batch.max(1));
    let mut events = Vec::with_capacity(EVENTS_PER_PASS);
    ctx.run(&[&raw_in, &coeff_in, &comp_out], |tick| {
        answer_replays(tick, &comp_out)?;
        if tick.controls.iter().any(|c| c.kind() == ControlKind::CalibrationOff) {
            tracing::warn!("degraded mode: the calibrator is gone; compensating with the coefficients in hand");
            comp.release_loop();
        }
        let c = &mut *tick.counters;
        events.clear();
        coeff_in.drain(|u| comp.offer_logged(u, &mut events))?;
        // Take raw frames only while few wait: back-pressure must reach the emulator.
        if waiting.len() < 2 * batch {
            raw_in.drain_while(|r| {
                waiting.push_back(*r);
                c.frames_in += 1;
                waiting.len() < 2 * batch
            })?;
        }
        out.clear();
        comp.step_ready(&mut waiting, &mut out, &mut events);
        comp_out.send(&out)?;
        tick.events.send(&events)?;
        c.frames_out += out.len() as u64;
        if let Some(last) = out.last() {
            c.frames_done = last.seq + 1;
        }
        Ok(Work::after(c.frames_done, total, out.len()))
    })
}
