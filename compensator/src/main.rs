//! hexad-compensator: raw (+ coeff) in, comp out. All logic is in the library; this loop
//! holds the raw frames that wait for the calibrator's watermark (closed loop only).

use bus::{BusError, StageContext, Work};
use compensator::Compensator;
use icd::frames::{CoeffUpdate, CompFrame, RawFrame};
use icd::services::{COEFF, COMP, RAW};
use icd::stage::Stage;
use std::collections::VecDeque;
use std::process::ExitCode;

fn main() -> ExitCode {
    let ctx = match StageContext::from_args(Stage::Compensator) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("hexad-compensator: {e}");
            return ExitCode::from(2);
        }
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let ports = || -> Result<_, BusError> {
        Ok((ctx.bus.inbox::<RawFrame>(&RAW)?, ctx.bus.inbox::<CoeffUpdate>(&COEFF)?, ctx.bus.outbox::<CompFrame>(&COMP, batch)?))
    };
    let (raw_in, coeff_in, comp_out) = match ports() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("hexad-compensator: {e}");
            return ExitCode::FAILURE;
        }
    };
    let scheme = ctx.run.scenario.scheme;
    let mut comp = if scheme.in_flight_calibration {
        Compensator::in_loop(&ctx.run.ground, ctx.run.scenario.calibration.update_latency_frames as u64)
    } else {
        Compensator::new(&ctx.run.ground)
    };
    let mut waiting: VecDeque<RawFrame> = VecDeque::new();
    ctx.run(&[&raw_in, &coeff_in, &comp_out], |tick| {
        let c = &mut *tick.counters;
        let mut events = Vec::new();
        coeff_in.drain(|u| comp.offer_logged(u, &mut events))?;
        // Take raw frames only while few wait: back-pressure must reach the emulator.
        if waiting.len() < 2 * batch {
            raw_in.drain_while(|r| {
                waiting.push_back(*r);
                c.frames_in += 1;
                waiting.len() < 2 * batch
            })?;
        }
        let mut out = Vec::with_capacity(waiting.len());
        comp.step_ready(&mut waiting, &mut out, &mut events);
        comp_out.send(&out)?;
        tick.events.send(&events)?;
        c.frames_out += out.len() as u64;
        if let Some(last) = out.last() {
            c.frames_done = last.seq + 1;
        }
        Ok(if c.frames_done >= total {
            Work::Finished
        } else if out.is_empty() {
            Work::Idle
        } else {
            Work::Busy
        })
    })
}
