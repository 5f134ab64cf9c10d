//! Restarts in realtime pace, in a test binary of its own: its verdicts are about time
//! (which stage is late), so no other flight may share the two cores with it — cargo runs
//! test binaries one at a time. (Beside the fast-pace restart flights of `restarts.rs` the
//! emitter itself ran late and was rightly named slow too.)

mod common;

use common::*;
use icd::run::Pace;
use icd::stage::Stage;

/// Realtime pace (issue 4, point 3): a killed stage's outage is counted — the outputs of the
/// samples due while it was down come late, and the restart report says how many and how
/// late — and bridged: the producers replay them, none is lost. A slowed stage is named,
/// and no other.
#[test]
fn realtime_outages_are_counted_and_bridged_and_a_slow_stage_is_named() {
    use supervisor::drill::realtime_scenario;
    let kill = fly_graph(&plan(&realtime_scenario("rt-kill", Stage::Navigator, "kill"), Pace::Realtime));
    assert_eq!((kill.frames.emitted, kill.frames.navigated, kill.frames.dropped), (1600, 1600, 0));
    assert_eq!(kill.restarts.len(), 1);
    let r = &kill.restarts[0];
    // Down for about a restart's time (≈ 100 ms, 40 samples at 400 Hz), at least a few.
    assert!(r.frames_late >= 5 && r.frames_late <= kill.frames_late, "{r:?}, {} late in all", kill.frames_late);
    assert!(r.latest_late_ms >= r.restart_ms * 0.5, "{r:?}");

    // Which stage is slow is a verdict about time: flown again if the machine itself was out
    // of its envelope (`common::wakeups`).
    wakeups::realtime_verdict(
        "a slowed weigher",
        || fly_graph(&plan(&realtime_scenario("rt-slow", Stage::FdiWeigher, "slow"), Pace::Realtime)),
        |slow| {
            assert_eq!((slow.frames.navigated, slow.frames.dropped), (1600, 0));
            assert!(slow.restarts.is_empty(), "{:?}", slow.restarts);
            let named: Vec<&str> = slow.slow_stages.iter().map(|s| s.process.as_str()).collect();
            assert_eq!(named, ["fdi-weigher"], "{:?}", slow.slow_stages);
            let d = slow.slow_stages[0].detection_ms.expect("time from the injection");
            assert!(d < 1000.0, "noticed within the slow-down: {d} ms");
            assert!(slow.events.iter().any(|e| e.kind == "slow_stage" && e.process.as_deref() == Some("fdi-weigher")));
        },
    );
}
