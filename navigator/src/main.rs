//! hexad-navigator: est in, nav out. All logic is in the library.

use bus::{PumpBuffers, ReplayOutbox, SeqInbox, StageContext, pump};
use icd::frames::{EstFrame, NavFrame};
use icd::services::{EST, NAV};
use icd::stage::Stage;
use navigator::Navigator;
use std::process::ExitCode;

/// Counted, so that the report shows this stage allocates nothing in flight.
#[global_allocator]
static ALLOCATOR: bus::alloc::CountingAllocator = bus::alloc::CountingAllocator;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::Navigator) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let first = ctx.first_seq();
    let (est_in, nav_out) = match ctx
        .ports(|bus| Ok((SeqInbox::new(bus.inbox::<EstFrame>(&EST)?, first), ReplayOutbox::new(bus.outbox::<NavFrame>(&NAV, batch)?))))
    {
        Ok(p) => p,
        Err(code) => return code,
    };
    // A restart takes up the state of its last published output.
    let mut nav = match ctx.resume.as_ref().and_then(|r| r.nav) {
        Some(last) => Navigator::restore(&last),
        None => Navigator::new(&ctx.run.alignment),
    };
    let mut buffers = PumpBuffers::new(batch);
    ctx.run(&[&est_in, &nav_out], |tick| pump(tick, &est_in, &nav_out, &mut buffers, total, |e, ev| nav.step(e, ev)))
}
