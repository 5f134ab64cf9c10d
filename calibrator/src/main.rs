//! hexad-calibrator: comp and est in, coeff out. All logic is in the library.

use bus::{BusError, StageContext, Work};
use calibrator::{Calibrator, CalibratorConfig};
use icd::frames::{CoeffUpdate, CompFrame, EstFrame};
use icd::services::{COEFF, COMP, EST};
use icd::stage::Stage;
use std::process::ExitCode;

fn main() -> ExitCode {
    let ctx = match StageContext::from_args(Stage::Calibrator) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("hexad-calibrator: {e}");
            return ExitCode::from(2);
        }
    };
    let total = ctx.run.frames_total();
    let ports = || -> Result<_, BusError> {
        Ok((ctx.bus.inbox::<CompFrame>(&COMP)?, ctx.bus.inbox::<EstFrame>(&EST)?, ctx.bus.outbox::<CoeffUpdate>(&COEFF, 16)?))
    };
    let (comp_in, est_in, coeff_out) = match ports() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("hexad-calibrator: {e}");
            return ExitCode::FAILURE;
        }
    };
    let mut cal = Calibrator::new(CalibratorConfig::from_scenario(&ctx.run.scenario));
    let mut updates = Vec::new();
    ctx.run(&[&comp_in, &est_in, &coeff_out], |tick| {
        let c = &mut *tick.counters;
        let n = comp_in.drain(|f| cal.push_comp(f))? + est_in.drain(|f| cal.push_est(f))?;
        c.frames_in += n as u64;
        cal.drain(&mut updates);
        coeff_out.send(&updates)?;
        c.frames_out += updates.iter().filter(|u| u.sensors != 0 || u.condemn != 0).count() as u64;
        updates.clear();
        c.frames_done = cal.frames_done();
        Ok(if c.frames_done >= total {
            Work::Finished
        } else if n == 0 {
            Work::Idle
        } else {
            Work::Busy
        })
    })
}
