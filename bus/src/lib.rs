//! The transport of hexad: iceoryx2 made into the few things a stage needs.
//!
//! * [`Bus`] — a node of the run (config with the run's prefix and private root folder).
//! * [`Outbox`] — a frame stream: a slice publisher that waits (never drops) when a
//!   consumer is full, and wakes every consumer after each send.
//! * [`Inbox`] — the subscriber side; drained after each wake-up.
//! * [`Waker`] — the stage's own wake event: it blocks on one listener, with a timeout,
//!   since a notification can be lost (iceoryx2 #925, #1811).
//! * [`stage_loop`] — ready → go → run → done → shutdown, with heartbeats, common to
//!   every stage binary.
//!
//! Start-up is a two-phase barrier: a stage is Ready once its ports exist, and keeps
//! attaching its ports to their peers (with a heartbeat stamped before each pass) until
//! Go; the supervisor sends Go only after every stage has made a pass that began after
//! the last stage became Ready — so every connection exists before the first frame.
//!
//! No algorithm lives here; stage libraries never see this crate.

pub mod admission;
pub mod alloc;
pub mod event_log;
pub mod ports;
pub mod rt;
pub mod signals;
pub mod stage_loop;
pub mod supervisor_watch;

pub use ports::{Bus, BusError, Connect, Inbox, Outbox, ReplayOutbox, SeqInbox, Waker};
pub use stage_loop::{Counters, EVENTS_PER_PASS, PumpBuffers, StageContext, Tick, Work, answer_replays, pump};

/// Sets up `tracing` for a binary: RUST_LOG decides, `info` by default, to stderr.
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}
