//! hexad-compensator: raw (+ coeff) in, comp out. All logic is in the library.

use bus::{BusError, StageContext, pump};
use compensator::Compensator;
use icd::frames::{CoeffUpdate, CompFrame, RawFrame};
use icd::services::{COEFF, COMP, RAW};
use icd::stage::Stage;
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
    let mut comp = Compensator::new(&ctx.run.ground);
    ctx.run(&[&raw_in, &coeff_in, &comp_out], |tick| {
        let mut rejected = Vec::new();
        coeff_in.drain(|u| comp.offer_logged(u, &mut rejected))?;
        tick.events.send(&rejected)?;
        pump(tick, &raw_in, &comp_out, batch, total, |raw, ev| comp.step(raw, ev))
    })
}
