//! `--record`: every stream of the graph into the flight log (DESIGN §11), off the
//! latency path.
//!
//! Two threads of the supervisor's. The *tap* subscribes to every stream (one more
//! subscriber of the graph: in fast pace a producer waits for it as for any consumer, so
//! nothing is lost, and the bench shows what that costs) and only copies: it drains every
//! subscriber, keeps the first of each sample (a restarted stage's producers send again
//! from a seq, DESIGN §9) and hands batches on. The *writer* compresses and writes them
//! (zstd, [`flight_log::LogWriter`]) at a lower priority; a chunk reaches the file at
//! least every [`flight_log::FLUSH_EVERY`], so a killed flight leaves a log readable up to
//! about a second before the kill. Under a real-time profile the tap runs at
//! [`TAP_FIFO_PRIORITY`], below every stage: a copy costs microseconds and must not wait
//! behind SCHED_OTHER load (a full subscriber holds its producer up), while the
//! writer's work may lag by as much as its queue holds.

use bus::{Bus, Connect, Inbox};
use crossbeam_channel::{Receiver, Sender};
use flight_log::{FlightMeta, LogWriter};
use icd::frames::*;
use icd::run::RunConfig;
use icd::services;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// SCHED_FIFO priority of the tap under `--rt`: the lowest there is, below every stage
/// (`icd::rt`), above whatever else runs on the supervisor's core.
pub const TAP_FIFO_PRIORITY: i32 = 1;
/// The writer's nice value: it compresses, and yields to everything of the flight.
const WRITER_NICE: i32 = 10;
/// How long the tap sleeps when it found nothing: a subscriber holds 16 slices, 16 ms of
/// a 1-kHz flight, 1.6 ms at 10 kHz.
const IDLE_SLEEP: Duration = Duration::from_micros(500);
/// How often the tap attaches to new publishers (a restarted stage's).
const CONNECT_EVERY: Duration = Duration::from_millis(20);
/// Batches queued for the writer before the tap waits for it: at a batch per pass, some
/// seconds of a realtime flight.
const QUEUE_BATCHES: usize = 8192;
/// Emptied batches waiting for the tap to fill them again.
const SPARE_BATCHES: usize = 64;

/// A frame of one of the streams.
#[derive(Clone, Copy)]
enum Logged {
    Raw(RawFrame),
    Truth(TruthFrame),
    Comp(CompFrame),
    Est(EstFrame),
    Nav(NavFrame),
    Coeff(CoeffUpdate),
    Event(EventFrame),
    Heartbeat(Heartbeat),
    Control(ControlFrame),
}

enum ToWriter {
    Frames(Vec<Logged>),
    Attach { name: String, media_type: &'static str, data: Vec<u8> },
}

/// What the tap saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TapCounts {
    /// Messages written to the log.
    pub written: u64,
    /// Samples received again (a replay after a restart): not written twice.
    pub repeats: u64,
}

/// The recorder of a flight in progress.
pub struct LogTap {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    tap: Option<JoinHandle<Result<u64, String>>>,
    writer: Option<JoinHandle<Result<u64, String>>>,
    to_writer: Option<Sender<ToWriter>>,
}

/// The flight's metadata record.
pub fn meta_of(run: &RunConfig) -> FlightMeta {
    FlightMeta {
        scenario: run.scenario.name.clone(),
        seed: run.scenario.seed,
        version: env!("CARGO_PKG_VERSION").to_string(),
        run_id: run.run_id.clone(),
        rate_hz: run.scenario.rate_hz,
        dt_ns: run.scenario.dt_ns(),
        pace: run.pace.name().to_string(),
    }
}

/// What a log gets at the end: the report, byte for byte the `report.json` beside it (the
/// scenario as flown and the ground calibration, JSON as the stages were given them in
/// run.json, are attached at the start).
pub fn attachments(report: &crate::report::Report) -> Vec<(String, &'static str, Vec<u8>)> {
    vec![("report.json".to_string(), "application/json", report.json_text().into_bytes())]
}

/// The attachments a log starts with: what `supervisor replay` flies again.
fn flight_files(run: &RunConfig) -> Vec<(String, &'static str, Vec<u8>)> {
    fn pretty<T: serde::Serialize>(v: &T) -> Vec<u8> {
        (serde_json::to_string_pretty(v).unwrap_or_default() + "\n").into_bytes()
    }
    vec![
        (SCENARIO_ATTACHMENT.to_string(), "application/json", pretty(&run.scenario)),
        (GROUND_ATTACHMENT.to_string(), "application/json", pretty(&run.ground)),
    ]
}

/// The attachment names of the flight's scenario and ground calibration.
pub const SCENARIO_ATTACHMENT: &str = "scenario.json";
pub const GROUND_ATTACHMENT: &str = "ground-calibration.json";

/// The tap's subscribers, one per stream, and the next sample expected on each of the
/// five sample streams.
struct Subscribers {
    raw: Inbox<RawFrame>,
    truth: Inbox<TruthFrame>,
    comp: Inbox<CompFrame>,
    est: Inbox<EstFrame>,
    nav: Inbox<NavFrame>,
    coeff: Inbox<CoeffUpdate>,
    events: Inbox<EventFrame>,
    heartbeat: Inbox<Heartbeat>,
    control: Inbox<ControlFrame>,
    next: [u64; 5],
    repeats: u64,
}

/// Keeps a sample the first time its seq comes (a replay sends some again).
fn first_time(next: &mut u64, seq: u64, repeats: &mut u64) -> bool {
    if seq < *next {
        *repeats += 1;
        return false;
    }
    *next = seq + 1;
    true
}

impl Subscribers {
    fn open(bus: &Bus) -> Result<Subscribers, bus::BusError> {
        use services::*;
        Ok(Subscribers {
            raw: bus.inbox(&RAW)?,
            truth: bus.inbox(&TRUTH)?,
            comp: bus.inbox(&COMP)?,
            est: bus.inbox(&EST)?,
            nav: bus.inbox(&NAV)?,
            coeff: bus.inbox(&COEFF)?,
            events: bus.inbox(&EVENTS)?,
            heartbeat: bus.inbox(&HEARTBEAT)?,
            control: bus.inbox(&CONTROL)?,
            next: [0; 5],
            repeats: 0,
        })
    }

    fn connect(&self) -> Result<(), bus::BusError> {
        let all: [&dyn Connect; 9] =
            [&self.raw, &self.truth, &self.comp, &self.est, &self.nav, &self.coeff, &self.events, &self.heartbeat, &self.control];
        all.iter().try_for_each(|p| p.connect())
    }

    /// Everything waiting, into `out`.
    fn drain(&mut self, out: &mut Vec<Logged>) -> Result<(), bus::BusError> {
        let (next, repeats) = (&mut self.next, &mut self.repeats);
        self.raw.drain(|f| {
            if first_time(&mut next[0], f.seq, repeats) {
                out.push(Logged::Raw(*f));
            }
        })?;
        self.truth.drain(|f| {
            if first_time(&mut next[1], f.seq, repeats) {
                out.push(Logged::Truth(*f));
            }
        })?;
        self.comp.drain(|f| {
            if first_time(&mut next[2], f.seq, repeats) {
                out.push(Logged::Comp(*f));
            }
        })?;
        self.est.drain(|f| {
            if first_time(&mut next[3], f.seq, repeats) {
                out.push(Logged::Est(*f));
            }
        })?;
        self.nav.drain(|f| {
            if first_time(&mut next[4], f.seq, repeats) {
                out.push(Logged::Nav(*f));
            }
        })?;
        self.coeff.drain(|f| out.push(Logged::Coeff(*f)))?;
        self.events.drain(|f| out.push(Logged::Event(*f)))?;
        self.heartbeat.drain(|f| out.push(Logged::Heartbeat(*f)))?;
        self.control.drain(|f| out.push(Logged::Control(*f)))?;
        Ok(())
    }
}

/// Sets the calling thread's nice value (Linux: per thread).
fn set_thread_nice(nice: i32) {
    // SAFETY: gettid and setpriority take and return plain integers.
    let done = unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, nice) };
    if done != 0 {
        tracing::debug!("the log writer keeps its nice value: {}", std::io::Error::last_os_error());
    }
}

impl LogTap {
    /// Creates the log and subscribes to every stream of the run; returns once the
    /// subscribers exist (before any stage, so no first frame is missed).
    pub fn start(run: &RunConfig, path: &Path) -> Result<LogTap, String> {
        let mut writer = LogWriter::create(path, &meta_of(run)).map_err(|e| e.to_string())?;
        // What the flight is, first: a killed flight's log can still be re-flown.
        for (name, media_type, data) in flight_files(run) {
            writer.attach(&name, media_type, &data).map_err(|e| e.to_string())?;
        }
        let (to_writer, queue) = crossbeam_channel::bounded::<ToWriter>(QUEUE_BATCHES);
        // Written batches go back to the tap to be filled again: fresh ones for every pass
        // cost the tap a page fault and a cleared page per 4 KiB (measured: a third of its
        // time in a fast-pace flight).
        let (spare_tx, spare) = crossbeam_channel::bounded::<Vec<Logged>>(SPARE_BATCHES);
        let writer = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || write_log(writer, queue, spare_tx))
            .map_err(|e| format!("the log writer thread: {e}"))?;
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready) = crossbeam_channel::bounded::<Result<(), String>>(1);
        let (run_id, run_dir, rt) = (run.run_id.clone(), run.run_dir.clone(), run.rt);
        let (stop_tap, batches) = (stop.clone(), to_writer.clone());
        let tap = std::thread::Builder::new()
            .name("log-tap".into())
            .spawn(move || {
                let opened = Bus::open(&run_id, &run_dir, "recorder").and_then(|bus| Ok((Subscribers::open(&bus)?, bus)));
                let (subs, _bus) = match opened {
                    Ok(x) => x,
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.0.clone()));
                        return Err(e.0);
                    }
                };
                if let Err(e) = (rt != icd::rt::RtProfile::Off).then(|| bus::rt::set_fifo(TAP_FIFO_PRIORITY)).transpose() {
                    tracing::warn!("the log tap runs without SCHED_FIFO: {e}");
                }
                let _ = ready_tx.send(Ok(()));
                tap_streams(subs, &stop_tap, &batches, &spare)
            })
            .map_err(|e| format!("the log tap thread: {e}"))?;
        let started = ready.recv().map_err(|_| "the log tap thread ended before it was ready".to_string())?;
        let mut this = LogTap { path: path.to_path_buf(), stop, tap: Some(tap), writer: Some(writer), to_writer: Some(to_writer) };
        if let Err(e) = started {
            this.stop.store(true, Ordering::SeqCst);
            let _ = this.end();
            return Err(format!("subscribing to the run's streams: {e}"));
        }
        Ok(this)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The flight is over and every stage has stopped: takes in what is left, adds the
    /// attachments and finishes the file (summary, indexes, footer).
    pub fn finish(mut self, attachments: Vec<(String, &'static str, Vec<u8>)>) -> Result<TapCounts, String> {
        self.stop.store(true, Ordering::SeqCst);
        let repeats = self.tap.take().map_or(Ok(0), |t| t.join().unwrap_or_else(|_| Err("the log tap panicked".into())));
        if let Some(tx) = &self.to_writer {
            for (name, media_type, data) in attachments {
                let _ = tx.send(ToWriter::Attach { name, media_type, data });
            }
        }
        let written = self.end();
        Ok(TapCounts { repeats: repeats?, written: written? })
    }

    /// Closes the queue and waits for the writer to finish the file.
    fn end(&mut self) -> Result<u64, String> {
        if let Some(t) = self.tap.take() {
            let _ = t.join();
        }
        drop(self.to_writer.take());
        self.writer.take().map_or(Ok(0), |w| w.join().unwrap_or_else(|_| Err("the log writer panicked".into())))
    }
}

impl Drop for LogTap {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        let _ = self.end();
    }
}

/// The tap's loop: drain, hand on, sleep when idle; at the stop, drain until two passes
/// find nothing (the last frames of stages that have exited stay readable).
fn tap_streams(
    mut subs: Subscribers,
    stop: &AtomicBool,
    to_writer: &Sender<ToWriter>,
    spare: &Receiver<Vec<Logged>>,
) -> Result<u64, String> {
    let mut last_connect = Instant::now() - CONNECT_EVERY;
    let mut empty_after_stop = 0;
    // An empty batch stays for the next pass; a sent one is replaced by a spare.
    let mut kept: Option<Vec<Logged>> = None;
    loop {
        if last_connect.elapsed() >= CONNECT_EVERY {
            subs.connect().map_err(|e| e.0)?;
            last_connect = Instant::now();
        }
        let mut batch = kept.take().unwrap_or_else(|| spare.try_recv().unwrap_or_default());
        subs.drain(&mut batch).map_err(|e| e.0)?;
        let stopping = stop.load(Ordering::SeqCst);
        if batch.is_empty() {
            kept = Some(batch);
            if stopping {
                empty_after_stop += 1;
                if empty_after_stop >= 2 {
                    return Ok(subs.repeats);
                }
            }
            std::thread::sleep(IDLE_SLEEP);
            continue;
        }
        empty_after_stop = 0;
        if to_writer.send(ToWriter::Frames(batch)).is_err() {
            return Err("the log writer stopped early".into());
        }
    }
}

/// The writer's loop: every batch into the file, a chunk out at least every second.
fn write_log(mut log: LogWriter, queue: Receiver<ToWriter>, spare: Sender<Vec<Logged>>) -> Result<u64, String> {
    set_thread_nice(WRITER_NICE);
    let mut failed: Option<String> = None;
    loop {
        let item = match queue.recv_timeout(Duration::from_millis(100)) {
            Ok(item) => item,
            Err(crossbeam_channel::RecvTimeoutError::Timeout) => {
                if let Err(e) = log.flush_if_due() {
                    failed.get_or_insert(e.0);
                }
                continue;
            }
            Err(crossbeam_channel::RecvTimeoutError::Disconnected) => break,
        };
        if failed.is_some() {
            // Keep taking batches so the tap never waits on a writer that failed.
            continue;
        }
        let written = match item {
            ToWriter::Frames(mut batch) => {
                let written = batch.iter().try_for_each(|f| match f {
                    Logged::Raw(f) => log.write(f),
                    Logged::Truth(f) => log.write(f),
                    Logged::Comp(f) => log.write(f),
                    Logged::Est(f) => log.write(f),
                    Logged::Nav(f) => log.write(f),
                    Logged::Coeff(f) => log.write(f),
                    Logged::Event(f) => log.write(f),
                    Logged::Heartbeat(f) => log.write(f),
                    Logged::Control(f) => log.write(f),
                });
                batch.clear();
                // A full return queue (the tap makes batches faster than they come back):
                // this one is freed instead.
                let _ = spare.try_send(batch);
                written
            }
            ToWriter::Attach { name, media_type, data } => log.attach(&name, media_type, &data),
        };
        if let Err(e) = written.and_then(|()| log.flush_if_due()) {
            tracing::error!("the flight log cannot be written: {e}");
            failed = Some(e.0);
        }
    }
    if let Some(e) = failed {
        return Err(e);
    }
    log.finish().map_err(|e| e.0)
}
