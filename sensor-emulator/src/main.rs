//! hexad-sensor-emulator: emits raw and truth frames, as fast as the graph takes them
//! (fast pace) or on the wall clock at the sensor rate (realtime pace); or, with a UDP
//! source, each sample as its packet arrives. All physics and every packet rule is in the
//! library; these loops only pace, receive, stamp and send.

use bus::{EVENTS_PER_PASS, ReplayOutbox, StageContext, Work, answer_replays};
use icd::frames::{EventFrame, EventKind, RawFrame, TruthFrame, monotonic_ns};
use icd::services::{RAW, TRUTH};
use icd::stage::Stage;
use sensor_emulator::Emulator;
use sensor_emulator::pace::{Pacer, Release};
use sensor_emulator::udp::PacketStream;
use std::process::ExitCode;

/// Counted, so that the report shows this stage allocates nothing in flight.
#[global_allocator]
static ALLOCATOR: bus::alloc::CountingAllocator = bus::alloc::CountingAllocator;

fn main() -> ExitCode {
    let ctx = match StageContext::start(Stage::SensorEmulator) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let batch = ctx.run.batch_frames as usize;
    let pace = ctx.run.pace;
    let (raw_out, truth_out) = match ctx.ports(|bus| {
        Ok((ReplayOutbox::new(bus.outbox::<RawFrame>(&RAW, batch)?), ReplayOutbox::new(bus.outbox::<TruthFrame>(&TRUTH, batch)?)))
    }) {
        Ok(p) => p,
        Err(code) => return code,
    };
    if ctx.run.scenario.source.kind == icd::source::SourceKind::Udp {
        return fly_udp(ctx, raw_out, truth_out);
    }
    // The emulator's physics, or the log the flight plan checked (read again, before the flight).
    let mut emu = match Emulator::for_run(&ctx.run) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("{}: {e}", ctx.stage.executable());
            return ExitCode::from(2);
        }
    };
    let truth_too = emu.has_truth();
    // A restart flies the same deterministic flight again, unsent, up to where it stopped.
    for _ in 0..ctx.first_seq() {
        if emu.step().is_none() {
            break;
        }
    }
    let dt_ns = ctx.run.scenario.dt_ns();
    let mut raws = Vec::with_capacity(batch);
    let mut truths = Vec::with_capacity(batch);
    let mut events = Vec::with_capacity(EVENTS_PER_PASS);
    // A restart keeps the flight's schedule (the outage's samples are then late).
    let mut pacer = Pacer::new(pace, dt_ns, ctx.resume.as_ref().map(|r| r.schedule_t0_ns));
    ctx.run(&[&raw_out, &truth_out], |tick| {
        answer_replays(tick, &raw_out)?;
        answer_replays(tick, &truth_out)?;
        let c = &mut *tick.counters;
        let now = monotonic_ns();
        events.clear();
        while raws.len() < batch.max(1) {
            match pacer.release(c.frames_done, now) {
                Release::NotYet => break,
                Release::Go => {}
                Release::Late { late_ns, first_of_episode } => {
                    c.deadline_misses += 1;
                    if first_of_episode {
                        let e = EventFrame::new(EventKind::DeadlineMiss, Stage::SensorEmulator, c.frames_done, (c.frames_done + 1) * dt_ns);
                        events.push(e.with_values(late_ns as f64 * 1e-3, 0.0));
                    }
                }
            }
            let Some((raw, truth)) = emu.step() else {
                break;
            };
            events.extend(emu.gap_event(raw.seq));
            raws.push(raw);
            if truth_too {
                truths.push(truth);
            }
            c.frames_done += 1;
        }
        let stamp = monotonic_ns();
        raws.iter_mut().for_each(|r| r.t_emit_ns = stamp);
        truths.iter_mut().for_each(|t| t.t_emit_ns = stamp);
        raw_out.send(&raws)?;
        truth_out.send(&truths)?;
        tick.events.send(&events)?;
        c.frames_out += raws.len() as u64;
        raws.clear();
        truths.clear();
        if c.frames_done >= emu.frames_total() {
            return Ok(Work::Finished);
        }
        Ok(match pacer.wake_ns(c.frames_done) {
            None => Work::Busy,
            Some(t) => Work::SleepUntil(t),
        })
    })
}

/// The longest a pass waits for a datagram (poll(2), woken as one lands): short enough
/// that the stage loop answers its controls and beats its heartbeat in time.
const UDP_WAIT_MS: i32 = 1;

/// The sensor stage fed by live UDP sample packets (DESIGN §11): the socket is bound at Go,
/// so nothing sent before the flight is taken for it; every datagram goes through the
/// library's [`PacketStream`], whose samples are sent as they come. A silence of the
/// source's `timeout_s` ends the flight (a `frame_gap` event, then the stage fails).
fn fly_udp(ctx: StageContext, raw_out: ReplayOutbox<RawFrame>, truth_out: ReplayOutbox<TruthFrame>) -> ExitCode {
    let spec = &ctx.run.scenario.source;
    let Some(bind) = spec.bind.as_deref().and_then(|b| b.parse::<std::net::SocketAddr>().ok()) else {
        eprintln!("{}: source.bind {:?}: want an IP address and port", ctx.stage.executable(), spec.bind);
        return ExitCode::from(2);
    };
    let timeout_ns = (spec.timeout_s() * 1e9) as u64;
    let batch = (ctx.run.batch_frames as usize).max(1);
    let total = ctx.run.scenario.frame_count();
    let mut stream = PacketStream::resuming_at(ctx.run.scenario.dt_ns(), ctx.first_seq());
    let mut socket: Option<std::net::UdpSocket> = None;
    // Longer than any packet: a longer datagram shows as malformed by its (cut) length.
    let mut datagram = [0u8; 2048];
    let mut heard_ns = 0;
    let mut raws = Vec::with_capacity(batch);
    let mut events = Vec::with_capacity(EVENTS_PER_PASS);
    ctx.run(&[&raw_out, &truth_out], |tick| {
        answer_replays(tick, &raw_out)?;
        answer_replays(tick, &truth_out)?;
        let sock = match &socket {
            Some(s) => s,
            None => {
                let s = std::net::UdpSocket::bind(bind).map_err(|e| bus::BusError(format!("source.bind {bind}: {e}")))?;
                s.set_nonblocking(true).map_err(|e| bus::BusError(format!("source.bind {bind}: {e}")))?;
                tracing::info!(%bind, "listening for sample packets");
                heard_ns = monotonic_ns();
                socket.insert(s)
            }
        };
        if !stream.has_pending() {
            use std::os::fd::AsRawFd;
            let mut ready = libc::pollfd { fd: sock.as_raw_fd(), events: libc::POLLIN, revents: 0 };
            // SAFETY: one valid pollfd for the duration of the call; the result only says
            // whether to read (a signal's EINTR reads nothing, as a timeout does).
            unsafe { libc::poll(&mut ready, 1, UDP_WAIT_MS) };
        }
        let c = &mut *tick.counters;
        events.clear();
        while raws.len() < batch && c.frames_done < total {
            if let Some(raw) = stream.pop() {
                raws.push(raw);
                c.frames_done += 1;
                continue;
            }
            // Room for this datagram's event: the rest wait in the socket for the next pass.
            if events.len() == events.capacity() {
                break;
            }
            match sock.recv(&mut datagram) {
                Ok(n) => {
                    heard_ns = monotonic_ns();
                    c.frames_in += 1;
                    let arrival = stream.on_datagram(&datagram[..n]);
                    events.extend(stream.event_of(arrival));
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                // ICMP errors and signals: the socket itself is fine.
                Err(e) if matches!(e.kind(), std::io::ErrorKind::Interrupted | std::io::ErrorKind::ConnectionRefused) => break,
                Err(e) => return Err(bus::BusError(format!("source.bind {bind}: {e}"))),
            }
        }
        let now = monotonic_ns();
        raws.iter_mut().for_each(|r| r.t_emit_ns = now);
        let silent_ns = now.saturating_sub(heard_ns);
        let silent = raws.is_empty() && c.frames_done < total && silent_ns > timeout_ns;
        if silent {
            events.push(stream.silence_event(silent_ns as f64 * 1e-9));
        }
        raw_out.send(&raws)?;
        tick.events.send(&events)?;
        c.frames_out += raws.len() as u64;
        raws.clear();
        if silent {
            return Err(bus::BusError(format!(
                "no sample packet on {bind} for {:.1} s after sample {} of {total}: the flight ends",
                silent_ns as f64 * 1e-9,
                stream.next_sample()
            )));
        }
        if c.frames_done >= total {
            return Ok(Work::Finished);
        }
        // The next pass waits in poll(2) when nothing is there.
        Ok(Work::Busy)
    })
}
