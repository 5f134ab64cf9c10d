//! The two paces of the emitter (SE-8), in the running graph. When each sample may go out is
//! proven on its own in `sensor_emulator::pace`; here, that the graph keeps to it.

mod common;

use common::*;
use icd::run::Pace;

#[test]
fn realtime_pace_emits_on_the_wall_clock() {
    // Not beside the fast flight below, which takes both cores for a second: the median
    // judged here is the graph's own, not its wait for a core (3.7 ms, once, beside it).
    let _alone = fly_alone();
    let p = plan("name = \"rt\"\nprofile = \"static\"\nduration_s = 2.0\nrate_hz = 400\n", Pace::Realtime);
    let start = std::time::Instant::now();
    let r = fly_graph(&p);
    let wall = start.elapsed().as_secs_f64();
    // The last sample is due when its interval ends, 2 s after the first release: a flight
    // that is not held to the clock is done in a fraction of that (see below). The upper
    // bound only keeps a hung graph from passing: start-up and shutdown take ~1 s here.
    assert!(wall >= 2.0, "a 2 s flight in realtime took {wall} s");
    assert!(wall < 8.0, "{wall}");
    assert_eq!(r.frames.navigated, 800);
    assert_eq!(r.frames.dropped, 0);
    assert_eq!(r.pace, "realtime");
    // Emission to navigation crosses four hops of at least 0.7 µs each (the fastest
    // iceoryx2 hop measured here), and a graph that keeps up with its input has each frame
    // through before the next is due (one period, 2.5 ms): a graph that queues behind its
    // emitter shows it in the median.
    assert!(r.latency_us.p50 >= 2.8, "median latency {} µs", r.latency_us.p50);
    assert!(r.latency_us.p50 < 2500.0, "median latency {} µs", r.latency_us.p50);
    // Every miss the emitter counted is in the report, one event per episode at most.
    let miss_events = r.events.iter().filter(|e| e.kind == "deadline_miss").count() as u64;
    assert!(miss_events <= r.deadline_misses);
    assert_eq!(miss_events == 0, r.deadline_misses == 0);
}

#[test]
fn fast_pace_is_not_held_to_the_clock() {
    let _alone = fly_alone();
    // 20 s of flight, 8000 samples: held to the clock it would take 20 s. As fast as the
    // consumers take it, it is done in well under a quarter of that (measured here: about
    // 1 s with start-up, the graph moving ~10⁵ frames/s).
    let p = plan("name = \"fast\"\nprofile = \"static\"\nduration_s = 20.0\nrate_hz = 400\n", Pace::Fast);
    let start = std::time::Instant::now();
    let r = fly_graph(&p);
    let wall = start.elapsed().as_secs_f64();
    assert!(wall < 5.0, "a 20 s flight in fast pace took {wall} s");
    assert_eq!(r.frames.navigated, 8000);
    assert_eq!(r.frames.dropped, 0);
    assert_eq!(r.pace, "fast");
    assert_eq!(r.deadline_misses, 0, "fast pace has no deadlines");
}
