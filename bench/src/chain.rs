//! The bare transport: frames through a chain of iceoryx2 hops whose relays do no work.
//!
//! `hops` streams: the source publishes stream 0, relay i takes stream i − 1 and publishes
//! stream i, the sink (the measuring process) takes the last. The same as the graph on the
//! wire — [`RawFrame`] slices of up to `batch` frames, back-pressure that waits (never
//! drops), a wake event per consumer notified after each send, waits with a 5 ms timeout
//! (a wake-up can be lost) — but no stage logic, heartbeats or replay rings.
//!
//! Start-up is the graph's two-phase barrier in small: every process creates its ports and
//! says so on the `ready` event; the sink sends Attach on `ctl`; every process attaches its
//! ports and says so again; the sink sends Go; the source emits. SIGTERM stops a relay.

use bus::ports::run_config;
use icd::frames::{RawFrame, monotonic_ns};
use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

type Svc = ipc::Service;

/// Longest block on a wake event (a lost notification costs at most this).
pub const WAKE_TIMEOUT: Duration = Duration::from_millis(5);
const ATTACH: usize = 1;
const GO: usize = 2;

/// What every process of one chain run agrees on (passed on the relay's command line).
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSpec {
    pub run_id: String,
    pub run_dir: PathBuf,
    /// Streams between the source and the sink.
    pub hops: usize,
    pub frames: u64,
    /// 0: fast pace (as fast as the chain takes them, slices of `batch`); else the source
    /// emits one frame per period on the wall clock.
    pub rate_hz: u32,
    pub batch: usize,
}

impl ChainSpec {
    pub fn args(&self) -> Vec<String> {
        vec![
            format!("--run-id={}", self.run_id),
            format!("--run-dir={}", self.run_dir.display()),
            format!("--hops={}", self.hops),
            format!("--frames={}", self.frames),
            format!("--rate-hz={}", self.rate_hz),
            format!("--batch={}", self.batch),
        ]
    }

    /// Where the source writes what it saw of its own timer.
    pub fn source_stats_path(&self) -> PathBuf {
        self.run_dir.join("source.json")
    }
}

/// The source's own account: its timer's lateness (realtime pace).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceStats {
    pub emitted: u64,
    /// Frames emitted more than a period after they were due.
    pub deadline_misses: u64,
    /// The latest wake-up past a frame's due time (µs).
    pub max_timer_late_us: f64,
}

fn err<E: std::fmt::Debug>(what: impl std::fmt::Display) -> impl FnOnce(E) -> String {
    move |e| format!("{what}: {e:?}")
}

/// One process's iceoryx2 node of the chain, with the services it needs.
pub struct ChainNode {
    node: Node<Svc>,
    spec: ChainSpec,
}

impl ChainNode {
    pub fn open(spec: &ChainSpec, name: &str) -> Result<ChainNode, String> {
        let config = run_config(&spec.run_id, &spec.run_dir).map_err(|e| e.to_string())?;
        let node = NodeBuilder::new()
            .name(&NodeName::new(name).map_err(err("node name"))?)
            .config(&config)
            .create::<Svc>()
            .map_err(err(format!("node {name}")))?;
        Ok(ChainNode { node, spec: spec.clone() })
    }

    fn name(&self, what: &str) -> Result<ServiceName, String> {
        format!("hexad/{}/bare/{what}", self.spec.run_id).as_str().try_into().map_err(err("service name"))
    }

    fn stream(&self, i: usize) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Svc, [RawFrame], ()>, String> {
        self.node
            .service_builder(&self.name(&format!("stream{i}"))?)
            .publish_subscribe::<[RawFrame]>()
            .max_publishers(1)
            .max_subscribers(1)
            .subscriber_max_buffer_size(16)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            // Back-pressure, as the graph's frame streams: a full consumer makes the
            // sender wait, never loses a frame.
            .enable_safe_overflow(false)
            .max_nodes(4)
            .open_or_create()
            .map_err(err(format!("stream {i}")))
    }

    fn event(&self, what: &str) -> Result<iceoryx2::service::port_factory::event::PortFactory<Svc>, String> {
        self.node
            .service_builder(&self.name(what)?)
            .event()
            .max_notifiers(16)
            .max_listeners(16)
            .max_nodes(16)
            .open_or_create()
            .map_err(err(format!("event {what}")))
    }

    fn publisher(&self, i: usize) -> Result<Publisher<Svc, [RawFrame], ()>, String> {
        self.stream(i)?
            .publisher_builder()
            .initial_max_slice_len(self.spec.batch.max(1))
            .allocation_strategy(AllocationStrategy::Static)
            .max_loaned_samples(2)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .create()
            .map_err(err(format!("publisher on stream {i}")))
    }

    fn subscriber(&self, i: usize) -> Result<Subscriber<Svc, [RawFrame], ()>, String> {
        self.stream(i)?.subscriber_builder().buffer_size(16).create().map_err(err(format!("subscriber on stream {i}")))
    }

    /// The wake event of the consumer of stream `i`.
    fn waker(&self, i: usize) -> Result<Listener<Svc>, String> {
        self.event(&format!("wake{i}"))?.listener_builder().create().map_err(err("wake listener"))
    }

    fn wake_notifier(&self, i: usize) -> Result<Notifier<Svc>, String> {
        self.event(&format!("wake{i}"))?.notifier_builder().create().map_err(err("wake notifier"))
    }
}

/// Waits for `id` on `listener` (the sink's commands).
fn wait_for(listener: &Listener<Svc>, id: usize, timeout: Duration) -> Result<(), String> {
    let until = Instant::now() + timeout;
    loop {
        let mut seen = false;
        listener.timed_wait(|a| seen |= a.id.as_value() == id, WAKE_TIMEOUT).map_err(err("waiting on ctl"))?;
        if seen {
            return Ok(());
        }
        if bus::signals::terminated() || Instant::now() > until {
            return Err(format!("no command {id} within {timeout:?}"));
        }
    }
}

/// The barrier, seen from a source or relay: ready, attach, ready again, (go).
fn barrier(n: &ChainNode, index: usize, ports: &[&dyn Fn() -> Result<(), String>], wait_go: bool) -> Result<(), String> {
    let ctl = n.event("ctl")?.listener_builder().create().map_err(err("ctl listener"))?;
    let ready = n.event("ready")?.notifier_builder().create().map_err(err("ready notifier"))?;
    let say_ready = |phase: usize| ready.notify_with_custom_event_id(EventId::new(phase * 32 + index)).map(|_| ()).map_err(err("ready"));
    // Repeated until the sink moves on: a notification can be lost.
    loop {
        say_ready(0)?;
        let mut got = false;
        ctl.timed_wait(|a| got |= a.id.as_value() == ATTACH, Duration::from_millis(10)).map_err(err("ctl"))?;
        if got {
            break;
        }
        if bus::signals::terminated() {
            return Err("terminated before the start".into());
        }
    }
    for p in ports {
        p()?;
    }
    say_ready(1)?;
    if wait_go { wait_for(&ctl, GO, Duration::from_secs(20)) } else { Ok(()) }
}

/// The source process: emits `frames` raw frames into stream 0.
pub fn run_source(spec: &ChainSpec) -> Result<SourceStats, String> {
    let n = ChainNode::open(spec, "bare-source")?;
    let publisher = n.publisher(0)?;
    let wake = n.wake_notifier(0)?;
    barrier(&n, 0, &[&|| publisher.update_connections().map_err(err("connections"))], true)?;
    let mut stats = SourceStats::default();
    let frame = |seq: u64, t_emit_ns: u64| RawFrame { seq, t_emit_ns, ..RawFrame::default() };
    let send = |frames: &[RawFrame]| -> Result<(), String> {
        let sample = publisher.loan_slice_uninit(frames.len()).map_err(err("loan"))?;
        sample.write_from_slice(frames).send().map_err(err("send"))?;
        wake.notify().map(|_| ()).map_err(err("notify"))
    };
    if spec.rate_hz == 0 {
        let mut buf = Vec::with_capacity(spec.batch);
        let mut seq = 0;
        while seq < spec.frames && !bus::signals::terminated() {
            let now = monotonic_ns();
            buf.clear();
            buf.extend((seq..(seq + spec.batch as u64).min(spec.frames)).map(|s| frame(s, now)));
            send(&buf)?;
            seq += buf.len() as u64;
        }
        stats.emitted = seq;
    } else {
        let dt_ns = 1_000_000_000 / spec.rate_hz as u64;
        let t0 = monotonic_ns();
        for seq in 0..spec.frames {
            if bus::signals::terminated() {
                break;
            }
            let due = t0 + (seq + 1) * dt_ns;
            bus::stage_loop::sleep_until(due);
            let now = monotonic_ns();
            let late = now.saturating_sub(due);
            stats.deadline_misses += (late > dt_ns) as u64;
            stats.max_timer_late_us = stats.max_timer_late_us.max(late as f64 * 1e-3);
            send(&[frame(seq, now)])?;
            stats.emitted += 1;
        }
    }
    Ok(stats)
}

/// Relay `index` (1 ..= hops − 1): stream index − 1 in, stream index out, until SIGTERM.
pub fn run_relay(spec: &ChainSpec, index: usize) -> Result<u64, String> {
    let n = ChainNode::open(spec, &format!("bare-relay{index}"))?;
    let subscriber = n.subscriber(index - 1)?;
    let publisher = n.publisher(index)?;
    let waker = n.waker(index - 1)?;
    let wake_next = n.wake_notifier(index)?;
    barrier(
        &n,
        index,
        &[&|| subscriber.update_connections().map_err(err("connections")), &|| publisher.update_connections().map_err(err("connections"))],
        false,
    )?;
    let mut relayed = 0u64;
    while !bus::signals::terminated() {
        while let Some(sample) = subscriber.receive().map_err(err("receive"))? {
            let frames = sample.payload();
            let out = publisher.loan_slice_uninit(frames.len()).map_err(err("loan"))?;
            match out.write_from_slice(frames).send() {
                Ok(_) => {}
                Err(_) if bus::signals::terminated() => break,
                Err(e) => return Err(format!("send: {e:?}")),
            }
            wake_next.notify().map_err(err("notify"))?;
            relayed += frames.len() as u64;
        }
        // An interrupted wait is how SIGTERM arrives.
        let _ = waker.timed_wait(|_| {}, WAKE_TIMEOUT);
    }
    Ok(relayed)
}

/// The sink: the measuring end of the chain, in the calling process.
pub struct Sink {
    node: ChainNode,
    subscriber: Subscriber<Svc, [RawFrame], ()>,
    waker: Listener<Svc>,
    ctl: Notifier<Svc>,
    ready: Listener<Svc>,
}

impl Sink {
    /// Creates every service of the chain (so no process races another to create one)
    /// and the sink's ports. Call before spawning the processes.
    pub fn create(spec: &ChainSpec) -> Result<Sink, String> {
        let node = ChainNode::open(spec, "bare-sink")?;
        for i in 0..spec.hops {
            node.stream(i)?;
            node.event(&format!("wake{i}"))?;
        }
        let ctl = node.event("ctl")?.notifier_builder().create().map_err(err("ctl notifier"))?;
        let ready = node.event("ready")?.listener_builder().create().map_err(err("ready listener"))?;
        let subscriber = node.subscriber(spec.hops - 1)?;
        let waker = node.waker(spec.hops - 1)?;
        Ok(Sink { node, subscriber, waker, ctl, ready })
    }

    /// The barrier: every source/relay ready, then attached; then Go.
    pub fn start(&self, timeout: Duration) -> Result<(), String> {
        let procs = self.node.spec.hops;
        let until = Instant::now() + timeout;
        let mut seen = vec![[false; 2]; procs];
        loop {
            self.ready
                .timed_wait(
                    |a| {
                        let id = a.id.as_value();
                        if let Some(s) = seen.get_mut(id % 32) {
                            s[(id / 32).min(1)] = true;
                        }
                    },
                    WAKE_TIMEOUT,
                )
                .map_err(err("ready"))?;
            if seen.iter().all(|s| s[1]) {
                break;
            }
            if seen.iter().all(|s| s[0]) {
                self.subscriber.update_connections().map_err(err("connections"))?;
                self.ctl.notify_with_custom_event_id(EventId::new(ATTACH)).map_err(err("attach"))?;
            }
            if Instant::now() > until || bus::signals::terminated() {
                let missing: Vec<usize> = (0..procs).filter(|i| !seen[*i][1]).collect();
                return Err(format!("bare chain: processes {missing:?} not attached within {timeout:?}"));
            }
        }
        self.subscriber.update_connections().map_err(err("connections"))?;
        std::thread::sleep(Duration::from_millis(20));
        self.ctl.notify_with_custom_event_id(EventId::new(GO)).map(|_| ()).map_err(err("go"))
    }

    /// Takes frames in until `frames` have come or nothing came for `stall`; `each` gets
    /// each frame with the time it was taken in. Returns how many came.
    pub fn take(&self, frames: u64, stall: Duration, mut each: impl FnMut(&RawFrame, u64)) -> Result<u64, String> {
        let mut got = 0u64;
        let mut last = Instant::now();
        while got < frames {
            let mut any = false;
            while let Some(sample) = self.subscriber.receive().map_err(err("receive"))? {
                let now = monotonic_ns();
                for f in sample.payload() {
                    each(f, now);
                }
                got += sample.payload().len() as u64;
                any = true;
            }
            if any {
                last = Instant::now();
            } else if last.elapsed() > stall || bus::signals::terminated() {
                break;
            } else {
                let _ = self.waker.timed_wait(|_| {}, WAKE_TIMEOUT);
            }
        }
        Ok(got)
    }
}

/// Reads the source's account after it exited.
pub fn read_source_stats(path: &Path) -> Result<SourceStats, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}
