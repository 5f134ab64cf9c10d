//! hexad-navigator: est in, nav out. All logic is in the library.

use bus::{StageContext, pump};
use icd::frames::{EstFrame, NavFrame};
use icd::services::{EST, NAV};
use icd::stage::Stage;
use navigator::Navigator;
use std::process::ExitCode;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::Navigator) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let (est_in, nav_out) = match ctx.ports(|bus| Ok((bus.inbox::<EstFrame>(&EST)?, bus.outbox::<NavFrame>(&NAV, batch)?))) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let mut nav = Navigator::new(&ctx.run.alignment);
    ctx.run(&[&est_in, &nav_out], |tick| pump(tick, &est_in, &nav_out, batch, total, |e, ev| nav.step(e, ev)))
}
