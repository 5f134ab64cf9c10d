//! hexad-fdi-weigher: comp in, est out. All logic is in the library.

use bus::{PumpBuffers, ReplayOutbox, SeqInbox, StageContext, pump};
use fdi_weigher::{Weigher, WeigherConfig};
use icd::frames::{CompFrame, ControlKind, EstFrame, OperatorCommand};
use icd::services::{COMP, EST};
use icd::stage::Stage;
use std::process::ExitCode;

/// Counted, so that the report shows this stage allocates nothing in flight.
#[global_allocator]
static ALLOCATOR: bus::alloc::CountingAllocator = bus::alloc::CountingAllocator;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::FdiWeigher) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let batch = ctx.run.batch_frames as usize;
    let total = ctx.run.frames_total();
    let first = ctx.first_seq();
    // The calibrator is woken lazily, but within its watermark cadence: the compensator
    // runs at most the calibration latency ahead of its last watermark.
    let calibrator_within = icd::services::watermark_every_frames(ctx.run.scenario.calibration.update_latency_frames as u64);
    let (comp_in, est_out) = match ctx.ports(|bus| {
        Ok((
            SeqInbox::new(bus.inbox::<CompFrame>(&COMP)?, first),
            ReplayOutbox::new(bus.outbox::<EstFrame>(&EST, batch)?.lazy_wake_frames(calibrator_within)),
        ))
    }) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let mut scenario = ctx.run.scenario.clone();
    if ctx.resume.as_ref().is_some_and(|r| r.plain_lse) {
        // Degraded mode: the plain LSE of the classical scheme.
        tracing::warn!("degraded mode: weighing off, plain LSE");
        scenario.scheme.weighted_lse = false;
    }
    let mut weigher = Weigher::new(WeigherConfig::from_scenario(&scenario)).resumed(first);
    let mut buffers = PumpBuffers::new(batch);
    ctx.run(&[&comp_in, &est_out], |tick| {
        for c in tick.controls.iter().filter(|c| c.kind() == ControlKind::Operator) {
            match OperatorCommand::from_code(c.arg) {
                Some(cmd) => weigher.command(c.seq, cmd),
                None => tracing::error!(code = c.arg, "unknown operator command ignored"),
            }
        }
        pump(tick, &comp_in, &est_out, &mut buffers, total, |c, ev| weigher.step(c, ev))
    })
}
