//! hexad-navigator: est in, nav out. All logic is in the library.

use bus::{BusError, StageContext, pump};
use icd::frames::{EstFrame, NavFrame};
use icd::services::{EST, NAV};
use icd::stage::Stage;
use navigator::Navigator;
use std::process::ExitCode;

fn main() -> ExitCode {
    let ctx = match StageContext::from_args(Stage::Navigator) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("hexad-navigator: {e}");
            return ExitCode::from(2);
        }
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let ports = || -> Result<_, BusError> { Ok((ctx.bus.inbox::<EstFrame>(&EST)?, ctx.bus.outbox::<NavFrame>(&NAV, batch)?)) };
    let (est_in, nav_out) = match ports() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("hexad-navigator: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut nav = Navigator::new(&ctx.run.alignment);
    ctx.run(&[&est_in, &nav_out], |tick| pump(tick, &est_in, &nav_out, batch, total, |e, ev| nav.step(e, ev)))
}
