//! hexad-calibrator: comp and est in, coeff out. All logic is in the library.

use bus::{EVENTS_PER_PASS, SeqInbox, StageContext, Work};
use calibrator::{Calibrator, CalibratorConfig};
use icd::frames::ControlKind;
use icd::frames::{CoeffUpdate, CompFrame, EstFrame};
use icd::services::{COEFF, COMP, EST};
use icd::stage::Stage;
use std::process::ExitCode;

/// Counted, so that the report shows this stage allocates nothing in flight.
#[global_allocator]
static ALLOCATOR: bus::alloc::CountingAllocator = bus::alloc::CountingAllocator;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::Calibrator) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let total = ctx.run.frames_total();
    let first = ctx.first_seq();
    // Woken lazily: its inputs wait longer than the path's by design.
    let old_ns = icd::services::old_input_ns(Stage::Calibrator);
    let (comp_in, est_in, coeff_out) = match ctx.ports(|bus| {
        Ok((
            SeqInbox::new(bus.inbox::<CompFrame>(&COMP)?, first).old_after_ns(old_ns),
            SeqInbox::new(bus.inbox::<EstFrame>(&EST)?, first).old_after_ns(old_ns),
            bus.outbox::<CoeffUpdate>(&COEFF, 16)?,
        ))
    }) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let decided = ctx.resume.as_ref().map(|r| r.coeff_updates.clone()).unwrap_or_default();
    let mut cal = Calibrator::new(CalibratorConfig::from_scenario(&ctx.run.scenario)).resumed(
        first,
        &decided,
        ctx.resume.as_ref().map_or(0, |r| r.watermark_seq),
    );
    // Made once, reused on every pass: no allocation in flight.
    let mut updates = Vec::with_capacity(64);
    let mut events = Vec::with_capacity(EVENTS_PER_PASS);
    // Every update issued: asked to replay (the compensator was restarted), the calibrator
    // sends them all again with its latest watermark — one may have gone out while there
    // was no compensator to take it. Repeats are recognized as such.
    let mut issued = decided;
    // A flight's decisions number in the tens; room for a thousand before one grows it.
    issued.reserve(1024);
    ctx.run(&[&comp_in, &est_in, &coeff_out], |tick| {
        if tick.controls.iter().any(|c| c.kind() == ControlKind::Replay) {
            let watermark = CoeffUpdate { watermark_seq: cal.next_seq(), ..Default::default() };
            coeff_out.send(&issued.iter().copied().chain([watermark]).collect::<Vec<_>>())?;
        }
        let c = &mut *tick.counters;
        let n = comp_in.drain(|f| cal.push_comp(f))? + est_in.drain(|f| cal.push_est(f))?;
        c.frames_in += n as u64;
        events.clear();
        cal.drain(&mut updates, &mut events);
        coeff_out.send(&updates)?;
        tick.events.send(&events)?;
        let before = issued.len();
        issued.extend(updates.iter().filter(|u| u.is_decision()));
        c.frames_out += (issued.len() - before) as u64;
        updates.clear();
        c.frames_done = cal.next_seq();
        Ok(Work::after(c.frames_done, total, n))
    })
}
