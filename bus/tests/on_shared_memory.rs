//! The bus on real iceoryx2 shared memory, in one process (this test is the run's
//! "supervisor"): what the stage loop relies on when a wake-up does not come (BU-4) and when a
//! publisher is restarted (BU-7).

mod common;

use bus::stage_loop::WAKE_TIMEOUT;
use bus::{Bus, Connect};
use common::{Run, est};
use icd::frames::EstFrame;
use icd::services::EST;
use icd::stage::Stage;
use std::time::{Duration, Instant};

/// BU-4: a consumer whose wake-up never comes (here the calibrator, woken lazily, is not
/// woken for a single frame: as if the notification were lost) still gets the frame — its
/// wait ends at the timeout (5 ms; bounded above only against a hang), and the drain after it
/// finds what arrived.
#[test]
fn a_frame_whose_wake_up_never_comes_is_found_after_the_timeout() {
    let run = Run::new("w");
    {
        let bus = Bus::open(&run.id, &run.dir, "supervisor").unwrap();
        let _services = bus.create_graph_services().unwrap();
        let out = bus.outbox::<EstFrame>(&EST, 64).unwrap().lazy_wake_frames(1 << 20);
        let inbox = bus.inbox::<EstFrame>(&EST).unwrap();
        let waker = bus.waker(Stage::Calibrator).unwrap();
        out.connect().unwrap();
        inbox.connect().unwrap();
        // A first frame wakes it (a lazily woken consumer is woken for its first frame); the
        // next, sent right after it, is not due a wake-up for 3 ms. Back to back, so that
        // the gap between the two sends (the outbox's guess of the next one) is far inside
        // the 3 ms on any machine: on an emulated aarch64 target a wait and a drain between
        // them took longer than that, and the second send was rightly woken for.
        out.send(&[est(6)]).unwrap();
        out.send(&[est(7)]).unwrap();
        // The first frame's wake-up, and every other one there may be, swallowed.
        waker.wait(WAKE_TIMEOUT).unwrap();
        waker.wait(Duration::ZERO).unwrap();
        // None comes for the second: the wait ends at its timeout.
        let began = Instant::now();
        waker.wait(WAKE_TIMEOUT).unwrap();
        let waited = began.elapsed();
        assert!(waited >= WAKE_TIMEOUT - Duration::from_micros(500), "woken after {waited:?}: the wake-up was not lost");
        assert!(waited < Duration::from_secs(1), "waited {waited:?}");
        let mut got = Vec::new();
        inbox.drain(|f| got.push(f.seq)).unwrap();
        assert_eq!(got, [6, 7]);
    }
}

/// BU-7: a subscriber keeps the connections of publishers that went away (restarted stages)
/// for what it has not read from them yet: four of them, the run's configuration
/// (`bus::ports::EXPIRED_CONNECTIONS`), where iceoryx2's default is 128. Four publishers
/// in turn, each sending one frame and going away, with nothing read meanwhile: all four
/// frames are read; a fifth publisher's frame comes from the live connection.
#[test]
fn frames_of_publishers_that_went_away_are_still_read() {
    let run = Run::new("x");
    {
        let bus = Bus::open(&run.id, &run.dir, "supervisor").unwrap();
        let _services = bus.create_graph_services().unwrap();
        let inbox = bus.inbox::<EstFrame>(&EST).unwrap();
        for seq in 0..4 {
            let out = bus.outbox::<EstFrame>(&EST, 64).unwrap();
            out.connect().unwrap();
            inbox.connect().unwrap();
            out.send(&[est(seq)]).unwrap();
        }
        let live = bus.outbox::<EstFrame>(&EST, 64).unwrap();
        live.connect().unwrap();
        inbox.connect().unwrap();
        live.send(&[est(100)]).unwrap();
        let mut got = Vec::new();
        inbox.drain(|f| got.push(f.seq)).unwrap();
        got.sort_unstable();
        assert_eq!(got, [0, 1, 2, 3, 100]);
    }
}

/// A producer replays to a restarted consumer the frames it kept from the seq asked, in
/// order, once each — also when they straddle the end of its ring's storage (filled past
/// its 64 Ki frames, the ring wraps) — and says the oldest it still keeps when asked for an
/// older one. 66 000 frames sent in slices of 64, drained as they go; then a replay of the
/// last 914, across seq 65 536 (where the ring's storage begins again when it was allocated at its
/// capacity), which the consumer's 16 slices of 64 hold.
#[test]
fn a_replay_sends_the_kept_frames_from_the_seq_asked_in_order() {
    let run = Run::new("r");
    {
        let bus = Bus::open(&run.id, &run.dir, "supervisor").unwrap();
        let _services = bus.create_graph_services().unwrap();
        let inbox = bus.inbox::<EstFrame>(&EST).unwrap();
        let mut got = Vec::new();
        {
            let out = bus::ReplayOutbox::new(bus.outbox::<EstFrame>(&EST, 64).unwrap());
            out.connect().unwrap();
            inbox.connect().unwrap();
            let sent = 66_000u64;
            let mut batch = Vec::with_capacity(64);
            for first in (0..sent).step_by(64) {
                batch.clear();
                batch.extend((first..(first + 64).min(sent)).map(est));
                out.send(&batch).unwrap();
                inbox.drain(|_| {}).unwrap();
            }
            let from = 65_536 - 450;
            assert_eq!(out.replay_from(from).unwrap(), Ok((sent - from) as usize));
            inbox.drain(|f| got.push(f.seq)).unwrap();
            assert_eq!(got, (from..sent).collect::<Vec<_>>(), "the kept frames from {from} on, in order, once each");
            got.clear();
            assert_eq!(out.replay_from(sent - 10).unwrap(), Ok(10));
            assert_eq!(out.replay_from(sent).unwrap(), Ok(0), "nothing after the last frame");
            inbox.drain(|f| got.push(f.seq)).unwrap();
            assert_eq!(got, (sent - 10..sent).collect::<Vec<_>>());
        }
        // Asked for frames older than any it keeps (a producer that kept three), it sends
        // what it keeps and names the oldest.
        got.clear();
        let out = bus::ReplayOutbox::new(bus.outbox::<EstFrame>(&EST, 64).unwrap());
        out.connect().unwrap();
        inbox.connect().unwrap();
        out.send(&[est(500), est(501), est(502)]).unwrap();
        inbox.drain(|_| {}).unwrap();
        assert_eq!(out.replay_from(400).unwrap(), Err(500), "the oldest kept when asked for an older one");
        inbox.drain(|f| got.push(f.seq)).unwrap();
        assert_eq!(got, [500, 501, 502], "… and what is kept, sent all the same");
    }
}
