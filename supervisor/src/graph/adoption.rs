//! The supervisor's death is not the flight's (DESIGN §12, `supervisor/DESIGN.md`, "A
//! supervisor started again"). With `--state DIR` the stages are not killed with their
//! supervisor: they fly on, and one started again with the same command line finds the
//! flight in `DIR`, takes its stages over and carries the flight on to its end, with one
//! report for the whole of it. A child module of `graph`, as it works on the flight's
//! private state.

use super::*;
use crate::snapshot::{FlightFile, SNAPSHOT_EVERY, SNAPSHOT_FRAMES, Snapshot, StageProcessRecord, StateDir};
use children::StageProcess;

impl Flight<'_> {
    /// Writes `flight.json`: the run and its processes now.
    pub(super) fn write_flight_file(&self) {
        let Some(state) = &self.opts.state else { return };
        let supervisors = bus::admission::Membership::of_run(&self.plan.run.run_dir).map(|m| m.supervisor_pids).unwrap_or_default();
        let stages = self
            .children
            .procs
            .iter()
            .filter(|p| p.exit.is_none())
            .map(|p| StageProcessRecord { stage: p.stage, pid: p.pid, log: p.log.clone(), restarts: p.restarts })
            .collect();
        let file = FlightFile { run_id: self.plan.run.run_id.clone(), run_dir: self.plan.run.run_dir.clone(), supervisors, stages };
        if let Err(e) = state.write_flight(&file) {
            tracing::warn!("{}: {e}", state.flight_path().display());
        }
    }

    /// Writes the snapshot when [`SNAPSHOT_EVERY`] has passed (or at once: `now`).
    pub(super) fn save_state(&mut self, now: bool) {
        let Some(state) = &self.opts.state else { return };
        // By time, and in fast pace by frames: what came after the snapshot must be within
        // the producers' replay rings when the supervisor is started again.
        let frames_since = self.recorder.navigated().saturating_sub(self.last_snapshot_frames);
        if !now && self.last_snapshot.elapsed() < SNAPSHOT_EVERY && frames_since < SNAPSHOT_FRAMES {
            return;
        }
        self.last_snapshot = Instant::now();
        self.last_snapshot_frames = self.recorder.navigated();
        let snapshot = SnapshotRef {
            recorder: &self.recorder,
            tracker: &self.tracker,
            live: &self.live,
            watermark: self.watermark,
            attach_generation: self.attach_generation,
            process_faults: &self.process_faults,
            started: self.started,
        };
        if let Err(e) = state.write_snapshot(&snapshot) {
            tracing::warn!("{}: {e}", state.snapshot_path().display());
        }
    }
}

/// [`Snapshot`] by reference, field for field in its order (postcard is positional):
/// written five times a second without copying the recorder.
#[derive(serde::Serialize)]
struct SnapshotRef<'a> {
    recorder: &'a FlightRecorder,
    tracker: &'a RestartTracker,
    live: &'a Vec<Stage>,
    watermark: u64,
    attach_generation: u32,
    #[serde(with = "crate::snapshot::as_json")]
    process_faults: &'a Vec<icd::scenario::ProcessFault>,
    #[serde(with = "crate::snapshot::instant")]
    started: Instant,
}

/// What a state folder holds for this command: a flight to take over, or nothing.
pub(super) enum Found {
    Nothing,
    Flight(FlightFile, Box<Snapshot>, Vec<StageProcess>),
}

/// Looks in the state folder. A flight whose stages are gone (they stopped after the grace
/// period, or the flight ended) is cleared, and a new one flies; one of another scenario
/// is an error (the command line is not the one that started it).
pub(super) fn look(state: &StateDir, plan: &FlightPlan) -> Result<Found, FlightError> {
    let file = match state.flight() {
        Ok(Some(f)) => f,
        Ok(None) => return Ok(Found::Nothing),
        Err(e) => {
            tracing::warn!("the state folder's flight cannot be read ({e}): a new flight");
            state.clear();
            return Ok(Found::Nothing);
        }
    };
    let alive: Vec<StageProcess> = file
        .stages
        .iter()
        .filter(|s| crate::snapshot::is_stage_of(s.pid, &file.run_id))
        .filter_map(|s| StageProcess::adopt(s.stage, s.pid, s.log.clone(), s.restarts))
        .collect();
    if alive.len() < file.stages.len() || file.stages.is_empty() {
        tracing::warn!(run = %file.run_id, alive = alive.len(), of = file.stages.len(), "the flight in the state folder has lost its stages: a new flight");
        remove_run_files(&file.run_id, &file.run_dir);
        state.clear();
        return Ok(Found::Nothing);
    }
    let snapshot = state.snapshot().map_err(|e| FlightError::Launch(format!("the flight to take over: {e}")))?;
    let theirs = serde_json::to_value(&snapshot.recorder.run_config().scenario).unwrap_or_default();
    let ours = serde_json::to_value(&plan.run.scenario).unwrap_or_default();
    if theirs != ours || snapshot.recorder.run_config().pace != plan.run.pace {
        return Err(FlightError::Launch(format!(
            "{} holds a flight of scenario {} ({} pace) still flying, not this command's {} ({} pace): give the command that started it, or another --state",
            state.dir.display(),
            snapshot.recorder.run_config().scenario.name,
            snapshot.recorder.run_config().pace.name(),
            plan.run.scenario.name,
            plan.run.pace.name()
        )));
    }
    Ok(Found::Flight(file, Box::new(snapshot), alive))
}

/// The log a supervisor that took the flight over writes: `flight.mcap` was its
/// predecessor's, so `flight.1.mcap`, `flight.2.mcap`, … the first not there.
fn continued_log(path: &Path) -> PathBuf {
    let stem = path.file_stem().map_or_else(|| "flight".into(), |s| s.to_string_lossy().to_string());
    (1..).map(|n| path.with_file_name(format!("{stem}.{n}.mcap"))).find(|p| !p.exists()).unwrap_or_else(|| path.to_path_buf())
}

/// Takes the flight over and flies it to its end.
pub(super) fn take_over(
    plan: &FlightPlan,
    opts: &GraphOptions,
    file: FlightFile,
    snapshot: Snapshot,
    procs: Vec<StageProcess>,
) -> (Report, Option<FlightError>) {
    let began = Instant::now();
    let plan = FlightPlan {
        run: snapshot.recorder.run_config().clone(),
        injection_s: plan.injection_s,
        notes: plan.notes.clone(),
        log: plan.log.clone(),
    };
    let failed = |e: FlightError, rec: FlightRecorder| (rec.report(&[], TRANSPORT, plan.notes.clone()).ended_early(e.to_string()), Some(e));
    let files = match RunFiles::adopt(&file.run_id, &file.run_dir) {
        Ok(f) => f,
        Err(e) => return failed(FlightError::Launch(format!("{}: {e}", file.run_dir.display())), snapshot.recorder),
    };
    let run_json = plan.run.path();
    let opened = Bus::open(&plan.run.run_id, &plan.run.run_dir, Stage::Supervisor.name()).and_then(|bus| {
        // The dead supervisor's ports go first: each stream admits one publisher, and the
        // stages' sends stop waiting on its full buffers.
        let removed = bus.remove_dead_nodes()?;
        tracing::info!(?removed, "the dead supervisor's resources removed");
        let services = bus.create_graph_services()?;
        Ok((bus, services))
    });
    let result = match opened {
        Ok((bus, services)) => {
            // `--record`: the log of the supervisor that died ends where it died (its last
            // chunk); the rest of the flight goes to a file of its own beside it.
            let record = opts.record.as_deref().map(continued_log);
            if let Some(path) = &record {
                tracing::warn!(log = %path.display(), "the flight taken over is recorded on in a new log (what flew without a supervisor is in neither)");
            }
            let tap = match super::start_tap(&plan.run, record.as_deref()) {
                Ok(t) => t,
                Err(e) => return failed(e, snapshot.recorder),
            };
            let (report, mut error) = match Flight::resume(&plan, opts, &bus, &services, &run_json, snapshot, procs) {
                Ok(mut f) => {
                    let resumed = f.adopt_stages(began);
                    let flown = resumed.and_then(|()| f.fly());
                    f.finish(flown.err())
                }
                Err((e, rec)) => failed(e, *rec),
            };
            super::finish_tap(tap, &report, &mut error);
            drop(services);
            (report, error)
        }
        Err(e) => failed(e.into(), snapshot.recorder),
    };
    drop(files);
    result
}

impl<'a> Flight<'a> {
    /// The flight of a snapshot, with the stages it had.
    fn resume(
        plan: &'a FlightPlan,
        opts: &'a GraphOptions,
        bus: &'a Bus,
        services: &'a GraphServices,
        run_json: &'a Path,
        s: Snapshot,
        procs: Vec<StageProcess>,
    ) -> Result<Flight<'a>, (FlightError, Box<FlightRecorder>)> {
        let stages = || {
            let mut health = Health::default();
            for p in &procs {
                health.expect(p.stage, p.pid);
            }
            Ok((Children::adopt(procs, opts, plan.run.pace), health))
        };
        let mut f = Flight::assemble(plan, opts, bus, services, run_json, s, super::assembly::Joining::TakeOver, stages)
            .map_err(|(e, s)| (e, Box::new(s.recorder)))?;
        // CPU figures from the take-over on: the adopted stages' CPU before it was spent
        // under the supervisor that died, over a time this one did not see.
        f.cpu_at_go = (Instant::now(), f.children.cpu_s(), bench::cpu::thread_cpu_s());
        Ok(f)
    }

    /// Tells the stages who is in charge now, attaches them to our ports, and has them
    /// send what we missed: truth and navigation from where the snapshot left off, every
    /// coefficient update, each stage's events from the first we lack.
    fn adopt_stages(&mut self, began: Instant) -> Result<(), FlightError> {
        for p in [&self.truth_in as &dyn Connect, &self.nav_in, &self.hb_in, &self.ev_in, &self.coeff_in, &self.control] {
            p.connect()?;
        }
        self.attach_generation += 1;
        let generation = self.attach_generation;
        let me = std::process::id();
        let (truths, navigated) = (self.recorder.truths(), self.recorder.navigated());
        // Per stage, in one batch it carries out in one pass: who is in charge, attach to
        // our ports, then send again what we missed — before any new frame or event, which
        // would otherwise overtake the replay and make its frames look like repeats.
        let event_from = self.recorder.next_event_numbers().clone();
        for &s in &self.live {
            self.recorder.await_event_replay(s);
        }
        let commands = |s: Stage| {
            let mut c = vec![
                ControlFrame { arg: me as i64, ..ControlFrame::command(ControlKind::Adopt, Some(s), 0) },
                ControlFrame::command(ControlKind::Attach, Some(s), generation as u64),
            ];
            let from = event_from.get(&(s as u32)).copied().unwrap_or(0);
            c.push(ControlFrame::command(ControlKind::ReplayEvents, Some(s), from as u64));
            match s {
                Stage::SensorEmulator => c.push(ControlFrame::command(ControlKind::Replay, Some(s), truths)),
                Stage::Navigator => c.push(ControlFrame::command(ControlKind::Replay, Some(s), navigated)),
                // Every update it issued, with its watermark (repeats are dropped).
                Stage::Calibrator => c.push(ControlFrame::command(ControlKind::Replay, Some(s), 0)),
                _ => {}
            }
            c
        };
        let mut last_sent: BTreeMap<Stage, Instant> = BTreeMap::new();
        loop {
            let waiting: Vec<Stage> =
                self.live.iter().copied().filter(|s| !self.health.heartbeat(*s).is_some_and(|h| h.attached >= generation)).collect();
            if waiting.is_empty() {
                break;
            }
            // Said again to a stage that has not answered: a command sent before its control
            // inbox saw our publisher is not delivered to it (a repeated replay is dropped).
            for s in waiting {
                if last_sent.get(&s).is_none_or(|t| t.elapsed() > Duration::from_millis(100)) {
                    for p in [&self.truth_in as &dyn Connect, &self.nav_in, &self.hb_in, &self.ev_in, &self.coeff_in, &self.control] {
                        p.connect()?;
                    }
                    self.control.send(&commands(s))?;
                    last_sent.insert(s, Instant::now());
                }
            }
            if signals::terminated() {
                return Err(FlightError::Interrupted(signals::signal()));
            }
            if let Some((stage, status, log)) = self.children.poll_exit() {
                return Err(died(stage, status, &log));
            }
            if began.elapsed() > self.opts.start_timeout {
                let missing: Vec<_> = self
                    .live
                    .iter()
                    .filter(|s| !self.health.heartbeat(**s).is_some_and(|h| h.attached >= generation))
                    .map(|s| s.name())
                    .collect();
                return Err(FlightError::Launch(format!("stages not adopted after {:?}: {}", self.opts.start_timeout, missing.join(", "))));
            }
            self.waker.wait(Duration::from_millis(5))?;
            self.drain()?;
        }
        // A stage acknowledges the attach after it has replayed its events: once its
        // acknowledgement is read, one more drain of the events holds all of the replay
        // (the events are drained before the heartbeats).
        self.drain()?;
        for &s in &self.live {
            self.recorder.events_replayed(s);
        }
        let took_ms = began.elapsed().as_secs_f64() * 1e3;
        let gone_for_ms = self.opts.state.as_ref().and_then(|s| std::fs::metadata(s.snapshot_path()).ok()?.modified().ok()?.elapsed().ok());
        let gone_for_ms = gone_for_ms.map_or(0.0, |d| d.as_secs_f64() * 1e3);
        let detail = format!(
            "the supervisor was gone (its last snapshot {gone_for_ms:.0} ms old); a supervisor started again adopted {} stages in {took_ms:.0} ms and had them replay truth from frame {truths}, navigation from frame {navigated}, the coefficient updates and their events",
            self.live.len()
        );
        tracing::info!("{detail}");
        self.recorder.on_failure();
        self.record_restart(
            RestartReport {
                process: Stage::Supervisor.name().into(),
                cause: "gone: started again with the same command line and --state".into(),
                detection_ms: None,
                restart_ms: gone_for_ms,
                resumed_seq: navigated,
                mode: format!("adopted {} stages", self.live.len()),
                frames_late: 0,
                latest_late_ms: 0.0,
            },
            detail,
        );
        // The emulator was held up while no supervisor drained it: its overdue samples go
        // out now, late. As after a stage's restart, that catch-up is not slowness, so the
        // slow-stage verdicts wait from the adoption — not from the assembly, whose quiet
        // the adoption itself may use up (it did, at 180 ms of a 200-ms quiet) — until the
        // emulator is on time again (a fixed 200 ms was once too short: late for 0.3 s).
        self.start_catch_up();
        self.write_flight_file();
        self.save_state(true);
        let status = self.status_line("flying (adopted)");
        self.service.ready(Instant::now(), &status);
        Ok(())
    }
}
