//! BU-11 on real shared memory: a send held up by a full consumer below it on its core leaves
//! the core to that consumer. The latency path runs SCHED_FIFO just above the calibrator on
//! the same core (icd::rt), and the compensator and the weigher send to it; iceoryx2's wait
//! between retries yields first, and under SCHED_FIFO a yield gives the core only to threads
//! of the same priority. Seen in the suite before this was mended: a 15-s flight at 1 kHz
//! under `--rt strict` took 30 s more, the emulator, compensator and weigher spinning on
//! core 1 and the calibrator runnable. A binary of its own: it sets its threads' policies.

mod common;

use bus::{Bus, Connect};
use common::{Run, est};
use icd::frames::EstFrame;
use icd::services::EST;
use std::time::{Duration, Instant};

/// Frames the consumer takes, one at a time, each after `WORK` of its own.
const FRAMES: u64 = 300;
/// A frame of the calibrator's work is tens of µs here; 100 µs makes the consumer the
/// bottleneck by far, so the sender is held up on nearly every frame.
const WORK: Duration = Duration::from_micros(100);

fn spin_for(d: Duration) {
    let t = Instant::now();
    while t.elapsed() < d {
        std::hint::spin_loop();
    }
}

#[test]
fn a_send_held_up_under_sched_fifo_leaves_the_core_to_a_consumer_below_it() {
    let core = *bus::rt::usable_cores().last().expect("a core to run on");
    bus::rt::set_cpus(&[core]).unwrap();
    if let Err(e) = bus::rt::set_fifo(icd::rt::LATENCY_PATH_PRIORITY) {
        // Only as root or with CAP_SYS_NICE: CI runs it as root.
        eprintln!("skipped: {e}");
        return;
    }
    let run = Run::new("pi");
    let bus = Bus::open(&run.id, &run.dir, "supervisor").unwrap();
    let _services = bus.create_graph_services().unwrap();
    let out = bus.outbox::<EstFrame>(&EST, 1).unwrap();
    let (ready_tx, ready) = std::sync::mpsc::channel::<()>();
    let (go_tx, go) = std::sync::mpsc::channel::<()>();
    let (id, dir) = (run.id.clone(), run.dir.clone());
    let consumer = std::thread::spawn(move || {
        // The calibrator's place: the same core, just below the sender.
        bus::rt::set_cpus(&[core]).unwrap();
        bus::rt::set_fifo(icd::rt::CALIBRATOR_PRIORITY).unwrap();
        let bus = Bus::open(&id, &dir, "calibrator").unwrap();
        let inbox = bus.inbox::<EstFrame>(&EST).unwrap();
        inbox.connect().unwrap();
        ready_tx.send(()).unwrap();
        go.recv().unwrap();
        let mut taken = 0u64;
        let began = Instant::now();
        while taken < FRAMES {
            let n = inbox
                .drain_while(|f| {
                    assert_eq!(f.seq, taken, "frames in order, none lost");
                    spin_for(WORK);
                    false
                })
                .unwrap();
            taken += n as u64;
            if n == 0 {
                std::thread::sleep(Duration::from_micros(20));
            }
            assert!(began.elapsed() < Duration::from_secs(60), "{taken} of {FRAMES} frames in a minute");
        }
        began.elapsed()
    });
    ready.recv().unwrap();
    out.connect().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    go_tx.send(()).unwrap();
    for seq in 0..FRAMES {
        out.send(&[est(seq)]).unwrap();
    }
    let took = consumer.join().unwrap();
    // The consumer's own work is FRAMES × WORK = 30 ms; the sender sleeps while it waits, so
    // little is added to it. Ten times that leaves room for this VM's wake-ups (worst 5–7 ms
    // measured) several times over. Held off the core, the consumer got it only in the
    // wait's sleeps, after 10 000 yields per frame: 2.6 and 2.8 s here with the sleep taken out.
    let bound = WORK * FRAMES as u32 * 10;
    assert!(took < bound, "{FRAMES} frames took {took:?} (bound {bound:?}): the sender kept the consumer off its core");
    eprintln!("{FRAMES} frames of {WORK:?} each taken in {took:?}");
}
