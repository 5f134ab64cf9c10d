//! What the supervisor does when a stage fails or is made to fail: process faults injected
//! from the scenario, hang watching, slowness noticed, and the restart of a failed stage
//! without losing a frame (the steps are in `supervisor/DESIGN.md`). A child module of
//! `graph`, as it works on the flight's private state.

use super::*;

/// How long a `slow` process fault lasts (wall time).
pub const SLOW_FOR: Duration = Duration::from_secs(1);

/// Slows a process to a fifth of its speed for `how_long`: stopped 8 ms of every 10 (the
/// stop is far shorter than the hang timeout, so it is slow, not hung). A thread of its own, so
/// the supervisor's loop goes on; it always leaves the process running.
fn slow_down(pid: i32, how_long: Duration) {
    std::thread::spawn(move || {
        let end = Instant::now() + how_long;
        while Instant::now() < end {
            // SAFETY: signalling our own child by pid.
            unsafe { libc::kill(pid, libc::SIGSTOP) };
            std::thread::sleep(Duration::from_millis(8));
            // SAFETY: as above.
            unsafe { libc::kill(pid, libc::SIGCONT) };
            std::thread::sleep(Duration::from_millis(2));
        }
    });
}

impl Flight<'_> {
    /// The scenario's process faults whose time has come (flight time of the frames
    /// navigated so far): kill → SIGKILL, hang → SIGSTOP, slow → stopped 8 ms of every 10 for
    /// [`SLOW_FOR`], spin → the Spin command (its thread spins at its priority).
    pub(super) fn inject_process_faults(&mut self) {
        let now_s = self.recorder.navigated() as f64 / self.plan.run.scenario.rate_hz as f64;
        while self.process_faults.first().is_some_and(|p| p.at_s <= now_s) {
            let pf = self.process_faults.remove(0);
            let Some(stage) = Stage::GRAPH.into_iter().find(|s| s.name() == pf.process) else { continue };
            let sig = match pf.action {
                icd::scenario::ProcessAction::Kill => libc::SIGKILL,
                icd::scenario::ProcessAction::Hang => libc::SIGSTOP,
                icd::scenario::ProcessAction::Slow => {
                    if let Some(pid) = self.children.pid(stage) {
                        tracing::info!(%stage, at_s = pf.at_s, "injecting a process fault: slowed to a fifth for {SLOW_FOR:?}");
                        slow_down(pid, SLOW_FOR);
                        self.injected.insert(stage, Instant::now());
                    }
                    continue;
                }
                icd::scenario::ProcessAction::Spin => {
                    tracing::info!(%stage, at_s = pf.at_s, "injecting a process fault: its thread made to spin without end");
                    self.injected.insert(stage, Instant::now());
                    if let Err(e) = self.control.send(&[ControlFrame::command(ControlKind::Spin, Some(stage), 0)]) {
                        tracing::error!(%stage, "the spin command was not sent: {e}");
                    }
                    continue;
                }
            };
            tracing::info!(%stage, action = ?pf.action, at_s = pf.at_s, "injecting a process fault");
            self.injected.insert(stage, Instant::now());
            self.children.signal(stage, sig);
        }
    }

    /// Slowness. New deadline misses in a heartbeat: the graph runs late (the emulator
    /// raises its own deadline_miss events; after an injected process fault the supervisor
    /// adds one per burst with how long after the fault it was noticed). And in realtime
    /// pace, a stage its inputs wait for (or an emitter that emits late) is the slow one
    /// (see [`Health::slow`]): a slow_stage event naming it, once per episode. (In fast pace every stage is as busy as the slowest
    /// lets it be: there is no deadline to miss, and a slow stage makes the flight longer.)
    pub(super) fn note_slowness(&mut self) {
        for (stage, misses, seq) in self.health.new_deadline_misses() {
            tracing::warn!(%stage, misses, "deadline misses: the graph runs late");
            let Some((s, d)) = self.injected.iter().map(|(s, t)| (*s, t.elapsed())).min_by_key(|(_, d)| *d) else { continue };
            let noticed = format!("; {:.0} ms after the fault injected into {s}", d.as_secs_f64() * 1e3);
            self.recorder.on_supervision(Event {
                t_s: self.t_ns(seq) as f64 * 1e-9,
                kind: "deadline_miss".into(),
                sensor: None,
                process: Some(stage.name().into()),
                detail: format!("{misses} frame(s) late by more than a sample period, seen in its heartbeat{noticed}"),
                seq,
            });
        }
        if self.plan.run.pace != Pace::Realtime {
            return;
        }
        if let Some(until) = self.catch_up_until {
            // Catching up after a restart or a take-over (replayed, old, late frames) is not
            // slowness: the windows run, but judge nothing until the emitter is on time.
            if self.health.close_windows() && (self.health.emitter_on_time() || Instant::now() >= until) {
                self.catch_up_until = None;
                // The first verdict from a whole window after the catch-up.
                self.health.restart_windows();
            }
            return;
        }
        // The verdicts change only when the windows do (every 200 ms, not every frame).
        if !self.health.close_windows() {
            return;
        }
        let verdicts = self.health.slow(&self.live);
        for (stage, sign) in verdicts {
            let running = matches!(self.health.state(stage), Some(StageState::Running | StageState::Blocked));
            let Some(sign) = sign.filter(|_| running) else {
                self.slow.remove(&stage);
                continue;
            };
            if !self.slow.insert(stage) {
                continue;
            }
            let detection_ms = self.injected.remove(&stage).map(|t| t.elapsed().as_secs_f64() * 1e3);
            let seq = self.recorder.navigated();
            let late = self.recorder.frames_late();
            tracing::warn!(%stage, %sign, "slow stage");
            self.recorder.on_supervision(Event {
                t_s: self.t_ns(seq) as f64 * 1e-9,
                kind: "slow_stage".into(),
                sensor: None,
                process: Some(stage.name().into()),
                detail: format!(
                    "slow over the last {} ms: {sign}{}; {late} navigation output(s) late so far",
                    crate::health::SLOW_WINDOW.as_millis(),
                    detection_ms.map_or(String::new(), |d| format!("; noticed {d:.0} ms after the slow-down was injected"))
                ),
                seq,
            });
            self.recorder.on_slow_stage(SlowReport { process: stage.name().into(), sign: sign.to_string(), detection_ms, seq });
        }
    }

    /// The stages were held up (a restart, a take-over): what they send next is late until
    /// the backlog is out, and no stage is slow for it (see [`Self::note_slowness`]).
    pub(super) fn start_catch_up(&mut self) {
        self.catch_up_until = Some(Instant::now() + crate::health::CATCH_UP_MAX);
        self.health.restart_windows();
    }

    /// A stage silent past the hang timeout is killed (SIGKILL works on a stopped process
    /// too); its exit is then handled as a failure, with the silence as the cause. Which of
    /// several silent stages is hung is told by the CPU each used while silent
    /// ([`crate::health::hung_among`]): one spinning at its priority starves the others on
    /// its core, and their silence counts only from its death.
    pub(super) fn watch_for_hangs(&mut self) {
        let now = Instant::now();
        let timeout = self.opts.hang_timeout;
        let quiet = self.health.silent(&self.live, now, timeout / 2);
        self.silence_cpu.retain(|stage, _| quiet.iter().any(|(s, _)| s == stage));
        for (stage, _) in &quiet {
            if !self.silence_cpu.contains_key(stage)
                && let Some(cpu_s) = self.children.pid(*stage).and_then(|pid| bench::cpu::process_cpu_s(pid as u32))
            {
                self.silence_cpu.insert(*stage, (now, cpu_s));
            }
        }
        let since_spinner = self.spinner_killed_at.map(|t| now.saturating_duration_since(t));
        let silent: Vec<crate::health::Silence> = quiet
            .into_iter()
            .filter(|(stage, _)| !self.hung.contains_key(stage))
            .map(|(stage, silent)| {
                // Over the time since its sample (none yet for one sampled on this pass).
                let cpu_share = self.silence_cpu.get(&stage).and_then(|(at, cpu_s)| {
                    let wall_s = now.saturating_duration_since(*at).as_secs_f64();
                    if wall_s <= 0.0 {
                        return None;
                    }
                    let now_cpu_s = bench::cpu::process_cpu_s(self.children.pid(stage)? as u32)?;
                    Some((now_cpu_s - cpu_s) / wall_s)
                });
                crate::health::Silence { stage, silent, cpu_share }
            })
            .collect();
        for s in crate::health::hung_among(&silent, timeout, since_spinner) {
            let silence = silent.iter().find(|x| x.stage == s).copied().expect("among the silent");
            if silence.spinning() {
                tracing::warn!(stage = %s, silent = ?silence.silent, cpu_share = silence.cpu_share, "no heartbeat and spinning: a runaway; killing it");
                self.spinner_killed_at = Some(now);
            } else {
                tracing::warn!(stage = %s, silent = ?silence.silent, "no heartbeat: hung; killing it");
            }
            self.hung.insert(s, silence);
            self.children.signal(s, libc::SIGKILL);
        }
    }

    /// A stage failed: restart it (or degrade, or stop) by the restart policy.
    pub(super) fn recover(&mut self, stage: Stage, failure: Failure, status: ExitStatus, log: &Option<PathBuf>) -> Result<(), FlightError> {
        let noticed = Instant::now();
        self.end_if_source_silent(stage)?;
        let t_s = self.started.elapsed().as_secs_f64();
        let last_heard = self.health.heartbeat(stage).map(|h| h.t_mono_ns);
        let silent_ms = last_heard.map_or(0.0, |t| icd::frames::monotonic_ns().saturating_sub(t) as f64 / 1e6);
        let adopted = self.children.procs.iter().any(|p| p.stage == stage && p.adopted());
        let cause = match failure {
            // Its status went to the process that reaped it, not to us.
            Failure::Exited if adopted => "exited (an adopted stage: its exit status is not ours to see)".to_string(),
            Failure::Exited => format!("exited ({status})"),
            Failure::Hung(s) if s.spinning() => format!(
                "hung: no heartbeat for {} ms, spinning ({:.0} % of a core), killed",
                s.silent.as_millis(),
                s.cpu_share.unwrap_or(0.0) * 100.0
            ),
            Failure::Hung(s) => format!("hung: no heartbeat for {} ms, killed", s.silent.as_millis()),
        };
        tracing::warn!(%stage, %cause, "stage failed");
        self.recorder.on_failure();
        self.health.restart_windows();
        let detection_ms = self.injected.remove(&stage).map(|t| noticed.saturating_duration_since(t).as_secs_f64() * 1e3);
        let decision = self.tracker.on_failure(stage, t_s);
        let (mode, backoff_s) = match &decision {
            Decision::Stop { reason } => {
                return Err(FlightError::Escalated { stage, cause, reason: reason.clone(), log_tail: log_tail(log) });
            }
            Decision::Restart { after_s, .. } => (None, *after_s),
            Decision::Degrade(m) => (Some(*m), 0.0),
        };
        self.drain()?;
        let removed = self.bus.remove_dead_nodes()?;
        tracing::debug!(?removed, "dead nodes removed");
        let producers: Vec<Stage> = icd::services::producers_for(stage).into_iter().filter(|p| self.live.contains(p)).collect();
        // The frame producers hold until the replay (nothing must be sent into a connection
        // the new stage has not attached to). Not the calibrator: its coefficient stream is
        // deep (256 slices) and small, and held it would stop draining the weigher, which
        // then could not attach either.
        let held: Vec<Stage> = producers.iter().copied().filter(|p| *p != Stage::Calibrator).collect();
        for &p in &producers {
            if held.contains(&p) {
                self.control.send(&[ControlFrame::command(ControlKind::Hold, Some(p), 0)])?;
            }
            // One waiting on the dead stage's full buffer gives up on it.
            self.children.signal(p, libc::SIGUSR1);
        }
        let last_done = self.health.heartbeat(stage).map_or(0, |h| h.frames_done);
        if mode == Some(Degraded::CalibrationOff) {
            self.start_catch_up();
            self.live.retain(|s| *s != Stage::Calibrator);
            self.control.send(&[ControlFrame::command(ControlKind::CalibrationOff, Some(Stage::Compensator), 0)])?;
            for &p in &held {
                // Released with nothing to replay: there is no successor to feed.
                self.control.send(&[ControlFrame::command(ControlKind::Replay, Some(p), u64::MAX)])?;
            }
            let detail =
                format!("{cause}; restart intensity exceeded: degraded mode, calibration off (the compensator keeps its coefficients)");
            self.record_restart(
                RestartReport {
                    process: stage.name().into(),
                    cause,
                    detection_ms,
                    restart_ms: 0.0,
                    resumed_seq: self.recorder.navigated(),
                    mode: "degraded: calibration off".into(),
                    frames_late: 0,
                    latest_late_ms: 0.0,
                },
                detail,
            );
            return Ok(());
        }
        let from_seq = match stage {
            // The navigator restores the state of its last output the supervisor has.
            Stage::Navigator => self.recorder.last_nav().map_or(0, |n| n.seq + 1),
            // Else its last heartbeat's count: it lags the stage by at most a heartbeat
            // period; the frames in between are done again and their repeats dropped.
            _ => last_done,
        };
        let resume = icd::run::Resume {
            from_seq,
            nav: if stage == Stage::Navigator { self.recorder.last_nav() } else { None },
            coeff_updates: self.recorder.decided_updates().to_vec(),
            watermark_seq: self.watermark,
            calibration_off: !self.live.contains(&Stage::Calibrator),
            plain_lse: self.tracker.degraded(Stage::FdiWeigher) == Some(Degraded::PlainLse),
            schedule_t0_ns: if stage == Stage::SensorEmulator { self.recorder.schedule_t0_ns().unwrap_or(0) } else { 0 },
        };
        let restart_no = self.tracker.restarts(stage).max(1);
        let resume_path = self.plan.run.run_dir.join(icd::run::Resume::file_name(stage, restart_no));
        resume.write(&resume_path).map_err(|e| FlightError::Launch(format!("{}: {e}", resume_path.display())))?;
        let backoff_until = noticed + Duration::from_secs_f64(backoff_s);
        while Instant::now() < backoff_until {
            self.waker.wait(Duration::from_millis(2))?;
            self.drain()?;
        }
        // Everything the dead process sent is in (drained above): the new one numbers its
        // events from 0, and what it raises again for the frames it redoes is not new.
        self.recorder.stage_restarted(stage);
        let pid = self.children.respawn(stage, &[self.run_json, &resume_path], self.opts, restart_no)?;
        self.health.expect(stage, pid);
        self.write_flight_file();
        self.reattach(stage)?;
        let mut replayed = Vec::new();
        for &p in &producers {
            // The replay also ends the hold. The calibrator keeps no ring (its updates came
            // in the resume file): it answers with its latest watermark, which may have gone
            // out before the new compensator was there to take it.
            let seq = self.replay_point(p, from_seq);
            self.control.send(&[ControlFrame::command(ControlKind::Replay, Some(p), seq)])?;
            replayed.push(if p == Stage::Calibrator { "calibrator its watermark".to_string() } else { format!("{p} from frame {seq}") });
        }
        self.control.send(&[ControlFrame::command(ControlKind::Go, Some(stage), 0)])?;
        if stage == Stage::FdiWeigher {
            // All of them again: those already due take effect at its first frame.
            self.send_operator_commands()?;
        }
        let took = noticed.elapsed();
        self.start_catch_up();
        let detail = format!(
            "{cause}; last heartbeat {silent_ms:.0} ms before it was noticed; restarted in {:.0} ms (back-off {:.0} ms){}, resumed at frame {from_seq}; replayed: {}",
            took.as_secs_f64() * 1e3,
            backoff_s * 1e3,
            if mode == Some(Degraded::PlainLse) { " in degraded mode (plain LSE)" } else { "" },
            if replayed.is_empty() { "nothing".to_string() } else { replayed.join(", ") }
        );
        tracing::info!(%stage, "{detail}");
        self.record_restart(
            RestartReport {
                process: stage.name().into(),
                cause,
                detection_ms,
                restart_ms: took.as_secs_f64() * 1e3,
                resumed_seq: from_seq,
                mode: if mode == Some(Degraded::PlainLse) { "degraded: plain LSE".into() } else { "normal".into() },
                frames_late: 0,
                latest_late_ms: 0.0,
            },
            detail,
        );
        Ok(())
    }

    /// A restart (of a stage, or of the supervisor itself) goes into the report twice:
    /// its row in `restarts` and a `restart` event at the frame it resumed at.
    pub(super) fn record_restart(&mut self, restart: RestartReport, detail: String) {
        let seq = restart.resumed_seq;
        let process = restart.process.clone();
        self.recorder.on_restart(restart);
        self.recorder.on_supervision(Event {
            t_s: self.t_ns(seq) as f64 * 1e-9,
            kind: "restart".into(),
            sensor: None,
            process: Some(process),
            detail,
            seq,
        });
    }

    /// Connects a restarted stage with its peers before any frame flows between them:
    /// once it is Ready (its ports exist), its producers and consumers attach to the new
    /// connections (Attach, confirmed by the generation in their heartbeats), then the stage
    /// makes an attach pass of its own begun after that. (A frame sent into a connection its
    /// receiver has not attached to is lost once the buffer is full.)
    fn reattach(&mut self, stage: Stage) -> Result<(), FlightError> {
        let began = Instant::now();
        let peers: Vec<Stage> = icd::services::producers_for(stage)
            .into_iter()
            .chain(icd::services::consumers_of(stage))
            .filter(|s| *s != stage && *s != Stage::Supervisor && self.live.contains(s))
            .collect();
        self.attach_generation += 1;
        let generation = self.attach_generation;
        let mut phase = 0;
        let mut since = 0u64;
        // Peers seen dead while this restart waits: each attaches to the new connections on
        // its own restart, which follows this one (a stage killed with others as hung).
        let mut dead: Vec<Stage> = Vec::new();
        loop {
            match phase {
                0 if self.health.all_at_least(&[stage], StageState::Ready) => {
                    self.control.send(&[ControlFrame::command(ControlKind::Attach, None, generation as u64)])?;
                    for p in [&self.truth_in as &dyn Connect, &self.nav_in, &self.coeff_in, &self.ev_in, &self.hb_in] {
                        p.connect()?;
                    }
                    phase = 1;
                }
                1 if self
                    .peers_to_await(&peers, &dead)
                    .iter()
                    .all(|p| self.health.heartbeat(*p).is_some_and(|h| h.attached >= generation)) =>
                {
                    since = icd::frames::monotonic_ns();
                    phase = 2;
                }
                2 if self.health.heartbeat(stage).is_some_and(|h| h.t_mono_ns > since) => return Ok(()),
                _ => {}
            }
            if signals::terminated() {
                return Err(FlightError::Interrupted(signals::signal()));
            }
            if let Some((s, status, log)) = self.children.poll_exit() {
                if s == stage {
                    return Err(died(s, status, &log));
                }
                if !dead.contains(&s) {
                    dead.push(s);
                }
                self.children.unpoll((s, status, log));
            }
            if began.elapsed() > self.opts.start_timeout {
                let states: Vec<String> = peers
                    .iter()
                    .chain([&stage])
                    .map(|p| match self.health.heartbeat(*p) {
                        Some(h) => format!("{p}: {:?}, attached {}", StageState::from_code(h.state), h.attached),
                        None => format!("{p}: not heard"),
                    })
                    .collect();
                return Err(FlightError::Launch(format!(
                    "restarted {stage} not attached to its peers after {:?} (phase {phase}, generation {generation}; {})",
                    self.opts.start_timeout,
                    states.join("; ")
                )));
            }
            self.waker.wait(Duration::from_millis(2))?;
            self.drain()?;
        }
    }

    /// The peers a restart waits for: none killed as hung or seen dead, and none silent
    /// past the hang timeout (the hang watch kills it once this restart is done). Waiting for
    /// one of them would wait for a heartbeat that cannot come: several stages judged hung on
    /// one pass (a stalled core) left a restarted weigher waiting for its killed consumers
    /// until the start timeout ended the flight.
    fn peers_to_await(&self, peers: &[Stage], dead: &[Stage]) -> Vec<Stage> {
        let silent = self.health.silent(peers, Instant::now(), self.opts.hang_timeout);
        peers.iter().copied().filter(|p| !self.hung.contains_key(p) && !dead.contains(p) && !silent.iter().any(|(s, _)| s == p)).collect()
    }

    /// Where producer `p` must replay from: the restarted stage's resume point, or earlier
    /// if another consumer of `p` may have had frames given up on while `p` waited.
    fn replay_point(&self, p: Stage, from_seq: u64) -> u64 {
        let mut seq = from_seq;
        for c in icd::services::consumers_of(p) {
            let done = match c {
                Stage::Supervisor if p == Stage::SensorEmulator => self.truth_in.next(),
                Stage::Supervisor => self.nav_in.next(),
                c => self.health.heartbeat(c).map_or(from_seq, |h| h.frames_done),
            };
            seq = seq.min(done);
        }
        seq
    }
}
