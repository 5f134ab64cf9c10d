//! The one constructor of a [`Flight`], for a supervisor that launches the stages and for
//! one that takes over the stages of a supervisor before it (`adoption`). A child module of
//! `graph`, as it builds the flight's private state.

use super::*;

/// How a supervisor comes to a flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Joining {
    /// It launches the stages.
    Launch,
    /// It takes over the stages of a supervisor before it (`--state`).
    TakeOver,
}

impl<'a> Flight<'a> {
    /// The one constructor of a flight: the supervisor's ports (opened first), then the
    /// stages from `stages`, and the state it carries — fresh at a launch, the snapshot of
    /// the supervisor before when taking a flight over. On failure the state is handed back.
    pub(super) fn assemble(
        plan: &'a FlightPlan,
        opts: &'a GraphOptions,
        bus: &'a Bus,
        services: &'a GraphServices,
        run_json: &'a Path,
        carried: crate::snapshot::Snapshot,
        joining: Joining,
        stages: impl FnOnce() -> Result<(Children, Health), FlightError>,
    ) -> Result<Flight<'a>, (FlightError, Box<crate::snapshot::Snapshot>)> {
        let (truths, navigated) = (carried.recorder.truths(), carried.recorder.navigated());
        let ports = (|| -> Result<_, FlightError> {
            let (mut truth_in, mut nav_in) =
                (SeqInbox::new(bus.inbox::<TruthFrame>(&TRUTH)?, truths), SeqInbox::new(bus.inbox::<NavFrame>(&NAV)?, navigated));
            if joining == Joining::TakeOver {
                // The producers replay from our counts; their new frames may come first.
                (truth_in, nav_in) = (truth_in.awaiting_replay(), nav_in.awaiting_replay());
            }
            let ports = (
                truth_in,
                nav_in,
                bus.inbox::<Heartbeat>(&HEARTBEAT)?,
                bus.inbox::<EventFrame>(&EVENTS)?,
                bus.inbox::<CoeffUpdate>(&COEFF)?,
                bus.outbox::<ControlFrame>(&CONTROL, 4)?,
                bus.waker(Stage::Supervisor)?,
                telemetry::Telemetry::open(bus)?,
            );
            Ok((ports, stages()?))
        })();
        let ((truth_in, nav_in, hb_in, ev_in, coeff_in, control, waker, telemetry), (children, health)) = match ports {
            Ok(p) => p,
            Err(e) => return Err((e, Box::new(carried))),
        };
        let crate::snapshot::Snapshot { recorder, tracker, live, watermark, attach_generation, process_faults, started } = carried;
        Ok(Flight {
            plan,
            opts,
            bus,
            services,
            foreign_seen: BTreeSet::new(),
            last_foreign_scan: Instant::now(),
            run_json,
            truth_in,
            nav_in,
            hb_in,
            ev_in,
            coeff_in,
            control,
            waker,
            recorder,
            health,
            children,
            tracker,
            live,
            watermark,
            hung: BTreeMap::new(),
            silence_cpu: BTreeMap::new(),
            spinner_killed_at: None,
            attach_generation,
            injected: BTreeMap::new(),
            process_faults,
            slow: BTreeSet::new(),
            // A take-over's catch-up is quieted once the stages are adopted (`adoption`).
            catch_up_until: None,
            cpu_at_go: (Instant::now(), BTreeMap::new(), 0.0),
            started,
            service: crate::service::ServiceManager::from_env(),
            steady: crate::target::SteadyState::default(),
            last_snapshot: Instant::now(),
            last_snapshot_frames: 0,
            telemetry,
        })
    }
}
