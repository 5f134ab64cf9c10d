//! Realtime pace: the emulator follows the wall clock.

mod common;

use common::*;
use icd::run::Pace;

#[test]
fn realtime_pace_emits_on_the_wall_clock() {
    let p = plan("name = \"rt\"\nprofile = \"static\"\nduration_s = 2.0\nrate_hz = 400\n", Pace::Realtime);
    let start = std::time::Instant::now();
    let r = fly_graph(&p);
    let wall = start.elapsed().as_secs_f64();
    assert!(wall >= 2.0, "a 2 s flight in realtime took {wall} s");
    assert!(wall < 8.0, "{wall}");
    assert_eq!(r.frames.navigated, 800);
    assert_eq!(r.frames.dropped, 0);
    assert_eq!(r.pace, "realtime");
    // Latency is measured end to end (emission to navigation output) and is positive.
    assert!(r.latency_us.p50 > 0.0 && r.latency_us.p50 <= r.latency_us.p99 && r.latency_us.p99 <= r.latency_us.max);
    // Misses are counted by the emitter; on a loaded 2-core machine some may occur, but
    // every one of them is in the report.
    let miss_events = r.events.iter().filter(|e| e.kind == "deadline_miss").count() as u64;
    assert!(miss_events <= r.deadline_misses);
}
