//! hexad-fdi-weigher: comp in, est out. All logic is in the library.

use bus::{StageContext, pump};
use fdi_weigher::{Weigher, WeigherConfig};
use icd::frames::{CompFrame, EstFrame};
use icd::services::{COMP, EST};
use icd::stage::Stage;
use std::process::ExitCode;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::FdiWeigher) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let (comp_in, est_out) = match ctx.ports(|bus| Ok((bus.inbox::<CompFrame>(&COMP)?, bus.outbox::<EstFrame>(&EST, batch)?))) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let mut weigher = Weigher::new(WeigherConfig::from_scenario(&ctx.run.scenario));
    ctx.run(&[&comp_in, &est_out], |tick| pump(tick, &comp_in, &est_out, batch, total, |c, ev| weigher.step(c, ev)))
}
