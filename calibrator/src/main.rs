//! hexad-calibrator: comp and est in, coeff out. All logic is in the library.

use bus::{SeqInbox, StageContext, Work};
use calibrator::{Calibrator, CalibratorConfig};
use icd::frames::{CoeffUpdate, CompFrame, EstFrame};
use icd::services::{COEFF, COMP, EST};
use icd::stage::Stage;
use std::process::ExitCode;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::Calibrator) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let total = ctx.run.frames_total();
    let first = ctx.first_seq();
    let (comp_in, est_in, coeff_out) = match ctx.ports(|bus| {
        Ok((SeqInbox::new(bus.inbox::<CompFrame>(&COMP)?, first), SeqInbox::new(bus.inbox::<EstFrame>(&EST)?, first), bus.outbox::<CoeffUpdate>(&COEFF, 16)?))
    }) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let decided = ctx.resume.as_ref().map(|r| r.coeff_updates.clone()).unwrap_or_default();
    let mut cal = Calibrator::new(CalibratorConfig::from_scenario(&ctx.run.scenario)).resumed(first, &decided);
    let mut updates = Vec::new();
    // A restarted compensator gets the updates from the supervisor's record, not from here.
    ctx.run(&[&comp_in, &est_in, &coeff_out], |tick| {
        let c = &mut *tick.counters;
        let n = comp_in.drain(|f| cal.push_comp(f))? + est_in.drain(|f| cal.push_est(f))?;
        c.frames_in += n as u64;
        cal.drain(&mut updates);
        coeff_out.send(&updates)?;
        c.frames_out += updates.iter().filter(|u| u.sensors != 0 || u.condemn != 0).count() as u64;
        updates.clear();
        c.frames_done = cal.next_seq();
        Ok(Work::after(c.frames_done, total, n))
    })
}
