//! hexad-fdi-weigher: comp in, est out. All logic is in the library.

use bus::{BusError, StageContext, pump};
use fdi_weigher::{Weigher, WeigherConfig};
use icd::frames::{CompFrame, EstFrame};
use icd::services::{COMP, EST};
use icd::stage::Stage;
use std::process::ExitCode;

fn main() -> ExitCode {
    let ctx = match StageContext::from_args(Stage::FdiWeigher) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("hexad-fdi-weigher: {e}");
            return ExitCode::from(2);
        }
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let ports = || -> Result<_, BusError> { Ok((ctx.bus.inbox::<CompFrame>(&COMP)?, ctx.bus.outbox::<EstFrame>(&EST, batch)?)) };
    let (comp_in, est_out) = match ports() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("hexad-fdi-weigher: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut weigher = Weigher::new(WeigherConfig::from_scenario(&ctx.run.scenario));
    ctx.run(&[&comp_in, &est_out], |tick| pump(tick, &comp_in, &est_out, batch, total, |c, ev| weigher.step(c, ev)))
}
