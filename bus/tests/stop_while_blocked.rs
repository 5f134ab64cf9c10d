//! BU-2's last clause on real shared memory: a stage asked to stop (a signal, or no
//! supervisor back within its grace) while a send waits on a full consumer stops in order —
//! the wait gives up, the send says what the full consumer was not given and returns, and the
//! stage loop ends on its next pass as it would between two sends. Before, the send failed
//! and the stage exited with a failure ("send on truth: UnableToDeliver") instead of its
//! ordered stop. A binary of its own: the termination request is the whole process's.

mod common;

use bus::{Bus, Connect};
use common::{Run, est};
use icd::frames::EstFrame;
use icd::services::EST;
use std::time::{Duration, Instant};

#[test]
fn a_send_waiting_on_a_full_consumer_gives_up_in_order_when_asked_to_stop() {
    let run = Run::new("s");
    {
        let bus = Bus::open(&run.id, &run.dir, "supervisor").unwrap();
        let _services = bus.create_graph_services().unwrap();
        let out = bus.outbox::<EstFrame>(&EST, 64).unwrap();
        // A consumer that never reads: its buffer fills, and the next send waits on it.
        let inbox = bus.inbox::<EstFrame>(&EST).unwrap();
        out.connect().unwrap();
        inbox.connect().unwrap();
        let asked = Duration::from_millis(300);
        let stopper = std::thread::spawn(move || {
            std::thread::sleep(asked);
            bus::signals::request_termination();
        });
        let began = Instant::now();
        let mut sent = 0u64;
        let last = loop {
            let r = out.send(&[est(sent)]);
            if r.is_err() || bus::signals::terminated() {
                break r;
            }
            sent += 1;
            assert!(began.elapsed() < Duration::from_secs(10), "{sent} frames sent and never held up");
        };
        let waited = began.elapsed();
        stopper.join().unwrap();
        bus::signals::clear_termination();
        assert!(last.is_ok(), "the send gave up with a failure: {last:?}");
        assert!(waited >= asked, "it returned after {waited:?}, before it was asked to stop: not held up by the full consumer");
        assert!(waited < asked + Duration::from_secs(2), "it gave up {waited:?} after it was asked");
        assert!(sent > 0, "the consumer took nothing");
        drop(inbox);
    }
}
