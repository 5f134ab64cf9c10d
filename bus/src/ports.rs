//! Ports of the graph over iceoryx2.

use crate::admission::{Admission, Membership, Verdict};
use crate::signals;
use crate::supervisor_watch;
use icd::services::{self, LazyWake, ServiceSpec};
use icd::stage::Stage;
use iceoryx2::node::NodeView;
use iceoryx2::port::BackpressureAction;
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use std::cell::Cell;
use std::fmt::Debug;
use std::sync::Arc;
use std::time::Duration;

type Svc = ipc::Service;
type PubSubFactory<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [T], ()>;

/// The process holding subscriber `port_id` of a service (None: no such port now).
fn subscriber_pid<T: ZeroCopySend + Debug + Copy + 'static>(factory: &PubSubFactory<T>, port_id: u128) -> Option<u32> {
    let mut pid = None;
    factory.dynamic_config().list_subscribers(|d| {
        if d.subscriber_id.value() != port_id {
            return CallbackProgression::Continue;
        }
        pid = d.node_id.pid::<Svc>().ok().map(|p| p.value() as u32);
        CallbackProgression::Stop
    });
    pid
}

/// Judges every subscriber of a service now (BU-8, BU-9): when a stage attaches its ports,
/// not in flight, where the first wait on a full consumer would otherwise list the
/// service's subscribers (iceoryx2 allocates to list them).
fn judge_subscribers<T: ZeroCopySend + Debug + Copy + 'static>(factory: &PubSubFactory<T>, admission: &Admission) {
    factory.dynamic_config().list_subscribers(|d| {
        let pid = d.node_id.pid::<Svc>().ok().map(|p| p.value() as u32);
        admission.verdict(d.subscriber_id.value(), || pid);
        CallbackProgression::Continue
    });
}

/// Judges every publisher of a service now, as [`judge_subscribers`] does subscribers.
fn judge_publishers<T: ZeroCopySend + Debug + Copy + 'static>(factory: &PubSubFactory<T>, admission: &Admission) {
    factory.dynamic_config().list_publishers(|d| {
        let pid = d.node_id.pid::<Svc>().ok().map(|p| p.value() as u32);
        admission.verdict(d.publisher_id.value(), || pid);
        CallbackProgression::Continue
    });
}

/// The process holding publisher `port_id` of a service (None: no such port now).
fn publisher_pid<T: ZeroCopySend + Debug + Copy + 'static>(factory: &PubSubFactory<T>, port_id: u128) -> Option<u32> {
    let mut pid = None;
    factory.dynamic_config().list_publishers(|d| {
        if d.publisher_id.value() != port_id {
            return CallbackProgression::Continue;
        }
        pid = d.node_id.pid::<Svc>().ok().map(|p| p.value() as u32);
        CallbackProgression::Stop
    });
    pid
}

/// A transport failure, with what was being done.
#[derive(Debug, Clone, PartialEq)]
pub struct BusError(pub String);

impl std::fmt::Display for BusError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BusError {}

fn ctx<E: Debug>(what: impl Into<String>) -> impl FnOnce(E) -> BusError {
    let what = what.into();
    move |e| BusError(format!("{what}: {e:?}"))
}

/// [`ctx`] for the per-frame paths: the message is built only on failure (building it
/// eagerly was a measurable share of a stage's CPU per frame).
fn on_topic<E: Debug>(what: &'static str, topic: &'static str) -> impl FnOnce(E) -> BusError {
    move |e| BusError(format!("{what} {topic}: {e:?}"))
}

/// The iceoryx2 configuration of a run: every file carries the run's prefix and lives
/// under the run's private root folder, so runs never meet and cleanup is one folder
/// plus the prefixed shared-memory files.
pub fn run_config(run_id: &str, run_dir: &std::path::Path) -> Result<Config, BusError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(iox_prefix(run_id).as_bytes()).map_err(ctx("iceoryx2 prefix"))?;
    let mut root = run_dir.display().to_string();
    root.push('/');
    config.global.set_root_path(&Path::new(root.as_bytes()).map_err(ctx("iceoryx2 root path"))?);
    // A subscriber scans every slot of its connection table (the publishers it admits plus
    // this many expired connections) on every receive: the default 128 made a receive
    // cost about a thousand instructions. A connection expires when its publisher is
    // restarted, one at a time, seconds apart.
    config.defaults.publish_subscribe.subscriber_expired_connection_buffer = EXPIRED_CONNECTIONS;
    Ok(config)
}

/// Expired connections a subscriber keeps reading from (at least its borrowed samples).
pub const EXPIRED_CONNECTIONS: usize = 4;

/// How long a send held up by a full consumer sleeps between retries when its thread runs
/// under a real-time policy: a twentieth of a 1-kHz period, so the consumer — below it on
/// its core — has the core in turns of that length and the send notices the room it makes
/// well within the period (a frame of a stage's work is tens of µs here).
pub const BLOCKED_RETRY_SLEEP: Duration = Duration::from_micros(50);

/// The prefix of every iceoryx2 file (in /dev/shm too) of a run.
pub fn iox_prefix(run_id: &str) -> String {
    format!("hexad_{run_id}_")
}

/// One node of a run.
pub struct Bus {
    node: Node<Svc>,
    run_id: String,
    /// Verdicts on the ports this process's ports meet (see [`crate::admission`]).
    admission: Arc<Admission>,
}

impl Bus {
    pub fn open(run_id: &str, run_dir: &std::path::Path, node_name: &str) -> Result<Bus, BusError> {
        let config = run_config(run_id, run_dir)?;
        let membership = Membership::of_run(run_dir).map_err(|e| BusError(format!("the run's supervisor: {e}")))?;
        let name = NodeName::new(node_name).map_err(ctx("node name"))?;
        let node = NodeBuilder::new().name(&name).config(&config).create::<Svc>().map_err(ctx(format!("creating node {node_name}")))?;
        Ok(Bus { node, run_id: run_id.to_string(), admission: Arc::new(Admission::new(membership)) })
    }

    /// The graph this process belongs to.
    pub fn membership(&self) -> Membership {
        self.admission.membership()
    }

    pub fn node(&self) -> &Node<Svc> {
        &self.node
    }

    /// Removes what the run's dead nodes (processes killed without releasing their ports)
    /// left in the services, so that publishers stop waiting on their connections and a
    /// restarted stage can take their place (each stream admits one publisher). Returns the
    /// names of the nodes removed.
    pub fn remove_dead_nodes(&self) -> Result<Vec<String>, BusError> {
        let mut removed = Vec::new();
        Node::<Svc>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = state {
                let name = view.details().as_ref().map_or_else(|| "?".to_string(), |d| d.name().as_str().to_string());
                match view.try_remove_stale_resources() {
                    Ok(()) => removed.push(name),
                    Err(e) => tracing::warn!(node = %name, "cannot remove the stale resources of a dead node: {e:?}"),
                }
            }
            CallbackProgression::Continue
        })
        .map_err(ctx("listing the nodes of the run"))?;
        Ok(removed)
    }

    fn pubsub<T: ZeroCopySend + Debug + Copy + 'static>(
        &self,
        spec: &ServiceSpec,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [T], ()>, BusError> {
        let name = services::service_name(&self.run_id, spec.topic);
        self.node
            .service_builder(&name.as_str().try_into().map_err(ctx("service name"))?)
            .publish_subscribe::<[T]>()
            .max_publishers(spec.max_publishers)
            .max_subscribers(spec.max_subscribers)
            .subscriber_max_buffer_size(spec.buffer_samples)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(spec.safe_overflow)
            .max_nodes(16)
            .open_or_create()
            .map_err(ctx(format!("service {name}")))
    }

    fn wake_event(&self, stage: Stage) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, BusError> {
        let name = services::wake_name(&self.run_id, stage);
        self.node
            .service_builder(&name.as_str().try_into().map_err(ctx("service name"))?)
            .event()
            .max_notifiers(16)
            .max_listeners(2)
            .max_nodes(16)
            .open_or_create()
            .map_err(ctx(format!("event {name}")))
    }

    /// Publisher of a stream; `max_frames` is the largest slice sent at once.
    pub fn outbox<T: ZeroCopySend + Debug + Copy + 'static>(&self, spec: &ServiceSpec, max_frames: usize) -> Result<Outbox<T>, BusError> {
        let strategy = if spec.safe_overflow { BackpressureStrategy::DiscardData } else { BackpressureStrategy::RetryUntilDelivered };
        // One handle on the service: the publisher's, the handler's (it tells the graph's
        // consumers from a foreign one by the process that holds the full receiver) and the
        // outbox's (it judges the subscribers when the ports attach).
        let service = Arc::new(self.pubsub::<T>(spec)?);
        let (factory, admission) = (service.clone(), self.admission.clone());
        let topic = spec.topic;
        // Read once, here, not on every retry of a blocked send (in fast pace the emitter is
        // held up all the time): a stage takes its policy before any port exists (bus::rt),
        // and a port is sent on by the thread that made it.
        let leave_core_while_blocked = crate::rt::on_realtime_policy();
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(max_frames.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(2)
            .backpressure_strategy(strategy)
            // A full consumer makes us wait (adaptive: yield, then sleep) — unless we are
            // asked to terminate, which must never hang on a consumer that is gone.
            .set_backpressure_handler(move |info| {
                if signals::terminated() {
                    BackpressureAction::DiscardDataAndFail
                } else if strategy == BackpressureStrategy::DiscardData || signals::consumer_lost() {
                    BackpressureAction::DiscardData
                } else if let Verdict::Foreign { pid } =
                    admission.verdict(info.receiver_port_id, || subscriber_pid(&factory, info.receiver_port_id))
                {
                    // Never wait for a process outside the graph (BU-8): to it the stream
                    // is safe-overflow.
                    tracing::trace!(topic, pid, "a full foreign subscriber: the frame is not delivered to it");
                    BackpressureAction::DiscardData
                } else if admission.holder(info.receiver_port_id).is_some_and(supervisor_watch::is_gone_supervisor) {
                    // The supervisor is gone (BU-10): the one that adopts the flight is
                    // given what it missed from the replay rings.
                    BackpressureAction::DiscardData
                } else {
                    // Still alive while waiting: the supervisor must not take a stage held
                    // up by a slow consumer for a hung one.
                    crate::stage_loop::beat_while_blocked();
                    if leave_core_while_blocked {
                        // Leave the core to the consumer (BU-11). Between retries iceoryx2
                        // yields, 10 000 times before it sleeps; under SCHED_FIFO a yield
                        // gives the core only to threads of the same priority, and the
                        // consumer waited for may be below it on this core — the
                        // calibrator, whose frames the compensator holds back for, runs
                        // just below the latency path. It would get the core only in the
                        // wait's later sleeps: seen, a 15-s flight at 1 kHz under
                        // `--rt strict` taking 30 s more, three stages spinning on core 1
                        // and the calibrator runnable.
                        std::thread::sleep(BLOCKED_RETRY_SLEEP);
                    }
                    BackpressureAction::Retry
                }
            })
            .create()
            .map_err(ctx(format!("publisher on {}", spec.topic)))?;
        let wake = spec
            .woken()
            .iter()
            .map(|s| {
                let notifier = self.wake_event(*s)?.notifier_builder().create().map_err(ctx(format!("notifier for {s}")))?;
                let lazy = spec.woken_lazily.contains(s).then(|| Lazy::new(max_frames.max(1) as u64));
                Ok(Wake { notifier, lazy })
            })
            .collect::<Result<Vec<_>, BusError>>()?;
        Ok(Outbox {
            publisher,
            wake,
            max_frames: max_frames.max(1),
            topic: spec.topic,
            waits: !spec.safe_overflow,
            factory: service,
            admission: self.admission.clone(),
        })
    }

    pub fn inbox<T: ZeroCopySend + Debug + Copy + 'static>(&self, spec: &ServiceSpec) -> Result<Inbox<T>, BusError> {
        let factory = self.pubsub::<T>(spec)?;
        let subscriber =
            factory.subscriber_builder().buffer_size(spec.buffer_samples).create().map_err(ctx(format!("subscriber on {}", spec.topic)))?;
        Ok(Inbox {
            subscriber,
            factory,
            admission: self.admission.clone(),
            last_admitted: Cell::new(None),
            refused: Cell::new(0),
            topic: spec.topic,
        })
    }

    /// The stage's own wake event.
    pub fn waker(&self, stage: Stage) -> Result<Waker, BusError> {
        let listener = self.wake_event(stage)?.listener_builder().create().map_err(ctx(format!("listener of {stage}")))?;
        Ok(Waker { listener })
    }

    /// Creates every service of the graph and holds it open, so that no stage ever races
    /// another to create one. The supervisor keeps this for the whole flight.
    pub fn create_graph_services(&self) -> Result<GraphServices, BusError> {
        use icd::frames::*;
        use icd::services::*;
        let mut held: Vec<Box<dyn ListPorts>> = Vec::new();
        held.push(Box::new((RAW.topic, self.pubsub::<RawFrame>(&RAW)?)));
        held.push(Box::new((TRUTH.topic, self.pubsub::<TruthFrame>(&TRUTH)?)));
        held.push(Box::new((COMP.topic, self.pubsub::<CompFrame>(&COMP)?)));
        held.push(Box::new((EST.topic, self.pubsub::<EstFrame>(&EST)?)));
        held.push(Box::new((NAV.topic, self.pubsub::<NavFrame>(&NAV)?)));
        held.push(Box::new((COEFF.topic, self.pubsub::<CoeffUpdate>(&COEFF)?)));
        held.push(Box::new((CONTROL.topic, self.pubsub::<ControlFrame>(&CONTROL)?)));
        held.push(Box::new((HEARTBEAT.topic, self.pubsub::<Heartbeat>(&HEARTBEAT)?)));
        held.push(Box::new((EVENTS.topic, self.pubsub::<EventFrame>(&EVENTS)?)));
        for s in Stage::GRAPH.into_iter().chain([Stage::Supervisor]) {
            held.push(Box::new((s.name(), self.wake_event(s)?)));
        }
        Ok(GraphServices { held, admission: self.admission.clone() })
    }
}

/// The wake event of one consumer of a stream.
struct Wake {
    notifier: Notifier<Svc>,
    /// Set for a consumer woken lazily.
    lazy: Option<Lazy>,
}

/// What waits for a lazily woken consumer since its last wake-up (see
/// [`icd::services::LazyWake`]).
#[derive(Default)]
struct Lazy {
    /// The producer's frame limit (a full slice unless it sets one).
    max_frames: Cell<u64>,
    frames: Cell<u64>,
    slices: Cell<u32>,
    /// When the oldest frame not woken for was sent (0: none).
    since_ns: Cell<u64>,
    /// When the last send was, and how long before it the one before it.
    last_send_ns: Cell<u64>,
    interval_ns: Cell<u64>,
}

impl Lazy {
    fn new(max_frames: u64) -> Lazy {
        Lazy { max_frames: Cell::new(max_frames), ..Lazy::default() }
    }

    /// Counts a send of `frames` in `slices`; true when the consumer is to be woken now.
    /// The wait limit is kept ahead of time: the consumer is woken now when the next
    /// send, as far apart as the last two were, would come too late.
    fn due(&self, frames: u64, slices: u32, now_ns: u64) -> bool {
        self.interval_ns.set(now_ns.saturating_sub(self.last_send_ns.get()));
        self.last_send_ns.set(now_ns);
        if self.since_ns.get() == 0 {
            self.since_ns.set(now_ns);
        }
        self.frames.set(self.frames.get() + frames);
        self.slices.set(self.slices.get() + slices);
        let due = self.frames.get() >= self.max_frames.get()
            || self.slices.get() >= LazyWake::MAX_SLICES
            || now_ns - self.since_ns.get() + self.interval_ns.get() >= LazyWake::MAX_WAIT_NS;
        if due {
            self.frames.set(0);
            self.slices.set(0);
            self.since_ns.set(0);
        }
        due
    }
}

/// Sending side of a frame stream.
pub struct Outbox<T: ZeroCopySend + Debug + Copy + 'static> {
    publisher: Publisher<Svc, [T], ()>,
    /// The wake events of the consumers this stream wakes.
    wake: Vec<Wake>,
    max_frames: usize,
    topic: &'static str,
    /// A frame stream (it waits on full consumers), not a status stream.
    waits: bool,
    /// The service, to judge its subscribers when the ports attach.
    factory: Arc<PubSubFactory<T>>,
    admission: Arc<Admission>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Outbox<T> {
    /// Sends the frames (as few slices as the slice limit allows), written into loaned
    /// shared memory, then wakes every consumer. Waits while a consumer is full.
    pub fn send(&self, frames: &[T]) -> Result<(), BusError> {
        if frames.is_empty() {
            return Ok(());
        }
        if self.waits {
            // Only a send already waiting when the supervisor signals gives up on a full
            // consumer: by the time a new one starts, the dead consumer's connection is gone.
            signals::clear_consumer_lost();
        }
        let mut slices = 0;
        let mut delivered = 0;
        for chunk in frames.chunks(self.max_frames) {
            slices += 1;
            let sample = self.publisher.loan_slice_uninit(chunk.len()).map_err(on_topic("loan on", self.topic))?;
            match sample.write_from_slice(chunk).send() {
                Ok(_) => delivered += chunk.len(),
                // Asked to stop (a signal, or no supervisor back within the grace) while a
                // consumer was full: the wait gave up on it. The stage stops in order on its
                // next pass, as it would have between two sends; what the full consumer was
                // not given is said, not hidden in a failure.
                Err(e) if signals::terminated() => {
                    tracing::warn!(
                        topic = self.topic,
                        frames = frames.len() - delivered,
                        "stopping: frames not given to a full consumer ({e:?})"
                    );
                    return Ok(());
                }
                // The supervisor's signal cut short the wait on a full consumer (the wait
                // fails on EINTR): the slice went to a subset of the consumers, and the ones
                // it missed are given it again by the replay that follows the restart.
                Err(iceoryx2::port::SendError::InternalError) if signals::consumer_lost() => {
                    tracing::warn!(topic = self.topic, "a wait on a lost consumer was cut short; the restart replays what it missed");
                }
                Err(e) => return Err(BusError(format!("send on {}: {e:?}", self.topic))),
            }
        }
        self.notify(frames.len() as u64, slices)
    }

    /// Wakes the consumers this stream wakes (a lazily woken one when it is due).
    fn notify(&self, frames: u64, slices: u32) -> Result<(), BusError> {
        for w in &self.wake {
            if w.lazy.as_ref().is_none_or(|l| l.due(frames, slices, icd::frames::monotonic_ns())) {
                w.notifier.notify().map_err(on_topic("notify for", self.topic))?;
            }
        }
        Ok(())
    }

    /// Subscribers attached to the stream now, the publisher's own process's included (for
    /// a status stream: its observers).
    pub fn subscribers(&self) -> usize {
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// Wakes a lazily woken consumer at the latest when this many frames wait for it.
    pub fn lazy_wake_frames(self, frames: u64) -> Self {
        for l in self.wake.iter().filter_map(|w| w.lazy.as_ref()) {
            l.max_frames.set(frames.max(1));
        }
        self
    }
}

/// A port whose connections to its peers can be established ahead of the first frame.
/// iceoryx2 drops what a back-pressured publisher sends into a connection its subscriber
/// has not attached to yet once the buffer is full, so every port of the graph attaches
/// before Go (see the stage loop's Ready phase).
pub trait Connect {
    fn connect(&self) -> Result<(), BusError>;
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Connect for Outbox<T> {
    fn connect(&self) -> Result<(), BusError> {
        self.publisher.update_connections().map_err(on_topic("connections of the publisher on", self.topic))?;
        judge_subscribers(&self.factory, &self.admission);
        Ok(())
    }
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Connect for Inbox<T> {
    fn connect(&self) -> Result<(), BusError> {
        self.subscriber.update_connections().map_err(on_topic("connections of the subscriber on", self.topic))?;
        judge_publishers(&self.factory, &self.admission);
        Ok(())
    }
}

/// Receiving side of a frame stream. What a publisher outside the graph sends is dropped
/// here and counted, never handed on (see [`crate::admission`]).
pub struct Inbox<T: ZeroCopySend + Debug + Copy + 'static> {
    subscriber: Subscriber<Svc, [T], ()>,
    /// The service, to find which process a sample's publisher belongs to.
    factory: PubSubFactory<T>,
    admission: Arc<Admission>,
    /// The publisher of the last sample admitted (the one almost every sample comes from).
    last_admitted: Cell<Option<u128>>,
    /// Samples from foreign publishers dropped so far.
    refused: Cell<u64>,
    topic: &'static str,
}

impl<T: ZeroCopySend + Debug + Copy + 'static> Inbox<T> {
    /// Whether a sample from publisher `from` is the graph's own.
    fn admits(&self, from: u128) -> bool {
        if self.last_admitted.get() == Some(from) {
            return true;
        }
        match self.admission.verdict(from, || publisher_pid(&self.factory, from)) {
            Verdict::Member => {
                self.last_admitted.set(Some(from));
                true
            }
            Verdict::Foreign { pid } => {
                // Logged once per port with the verdict; per sample only counted (a forger
                // can send thousands a second).
                self.refused.set(self.refused.get() + 1);
                tracing::trace!(topic = self.topic, pid, "a sample from a publisher outside the graph: dropped, not used");
                false
            }
        }
    }

    /// Samples from publishers outside the graph dropped so far.
    pub fn refused(&self) -> u64 {
        self.refused.get()
    }

    /// Hands every frame waiting, in order, to `f`; returns how many.
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, BusError> {
        let mut n = 0;
        while let Some(sample) = self.subscriber.receive().map_err(on_topic("receive on", self.topic))? {
            if !self.admits(sample.header().publisher_id().value()) {
                continue;
            }
            for frame in sample.payload() {
                f(frame);
                n += 1;
            }
        }
        Ok(n)
    }

    /// Like [`Inbox::drain`], but stops after the sample in which `f` returned false
    /// (the rest waits for the next call).
    pub fn drain_while(&self, mut f: impl FnMut(&T) -> bool) -> Result<usize, BusError> {
        let mut n = 0;
        while let Some(sample) = self.subscriber.receive().map_err(on_topic("receive on", self.topic))? {
            if !self.admits(sample.header().publisher_id().value()) {
                continue;
            }
            let mut go_on = true;
            for frame in sample.payload() {
                go_on &= f(frame);
                n += 1;
            }
            if !go_on {
                break;
            }
        }
        Ok(n)
    }
}

/// The listener a stage blocks on.
pub struct Waker {
    listener: Listener<Svc>,
}

impl Waker {
    /// Blocks until woken or `timeout` passes, then swallows every pending wake-up (the
    /// caller drains all its inboxes next, so one wake-up covers them all).
    pub fn wait(&self, timeout: Duration) -> Result<(), BusError> {
        // A zero timeout is not "don't wait" to every event implementation: poll instead.
        let result =
            if timeout < Duration::from_micros(1) { self.listener.try_wait(|_| {}) } else { self.listener.timed_wait(|_| {}, timeout) };
        match result {
            Ok(_) => Ok(()),
            // A signal interrupting the wait is how termination (and a lost consumer)
            // arrives; the loop checks the flags.
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(()),
            Err(_) if signals::terminated() => Ok(()),
            Err(e) => Err(BusError(format!("waiting for a wake-up: {e:?}"))),
        }
    }
}

mod listing;
mod replay;
use listing::ListPorts;
pub use listing::{GraphServices, PortHolder};
pub use replay::{REPLAY_FRAMES, ReplayOutbox, SeqInbox};

#[cfg(test)]
mod tests;
