//! Restarts without data loss (issue: health, restarts, drills): a real SIGKILL of every
//! stage in the middle of a full GTO ascent, and a SIGSTOP (a hang).

mod common;

use common::*;
use icd::run::Pace;
use icd::stage::Stage;
use supervisor::report::Report;

const FLIGHT: &str = "name = \"r\"\nprofile = \"gto\"\n[[fault]]\nsensor = 3\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n";

fn with_process_fault(stage: Stage, action: &str, at_s: f64) -> Report {
    let text = format!("{FLIGHT}[[process_fault]]\nprocess = \"{}\"\nat_s = {at_s}\naction = \"{action}\"\n", stage.name());
    fly_graph(&plan(&text, Pace::Fast))
}

fn restarts(r: &Report, stage: Stage) -> Vec<&supervisor::report::Event> {
    r.events.iter().filter(|e| e.kind == "restart" && e.process.as_deref() == Some(stage.name())).collect()
}

/// Every stage killed at T0 + 400 s is restarted and takes up the flight where it stopped:
/// every frame navigated, none dropped, and the injection orbit of the undisturbed flight
/// (to < 1 km of apogee). The stages whose whole state is restored — the sensor-emulator
/// (deterministic, flown again to where it stopped), the compensator (its coefficient
/// updates) and the navigator (its last published frame) — navigate bit-identically.
#[test]
fn every_stage_killed_mid_flight_is_restarted_without_losing_a_frame() {
    let undisturbed = fly_graph(&plan(FLIGHT, Pace::Fast));
    let apogee = undisturbed.injection.as_ref().unwrap().error.apogee_km;
    for stage in Stage::GRAPH {
        let r = with_process_fault(stage, "kill", 400.0);
        let restarted = restarts(&r, stage);
        assert_eq!(restarted.len(), 1, "{stage}: {:?}", r.events.iter().filter(|e| e.kind == "restart").collect::<Vec<_>>());
        assert!(restarted[0].detail.contains("SIGKILL") && restarted[0].detail.contains("resumed at frame"), "{}", restarted[0].detail);
        assert_eq!((r.frames.emitted, r.frames.navigated, r.frames.dropped), (480_000, 480_000, 0), "{stage}");
        let p = r.processes.iter().find(|p| p.name == stage.name()).unwrap();
        assert_eq!(p.restarts, 1, "{stage}");
        // SU-6, a crash: seen by the exit poll (every 2 ms, between waits of at most 5 ms),
        // not by the heartbeat's silence (500 ms): 2 + 5 ms plus this machine's worst wake-up
        // (7 ms, cyclictest), with room for a loaded test machine — far below the 500 ms a
        // crash left to the hang detector would take. The cause tells a death by signal from
        // an exit.
        let record = r.restarts.iter().find(|x| x.process == stage.name()).expect("restart record");
        let detection_ms = record.detection_ms.expect("the injected kill's detection time");
        assert!(detection_ms < 100.0, "{stage}: crash seen after {detection_ms} ms");
        assert!(record.cause.starts_with("exited (signal: 9"), "{stage}: {}", record.cause);
        let e = r.injection.as_ref().unwrap().error.apogee_km;
        assert!((e - apogee).abs() < 1.0, "{stage}: apogee error {e} km vs {apogee} km undisturbed");
        if matches!(stage, Stage::SensorEmulator | Stage::Compensator | Stage::Navigator) {
            assert_eq!(r.nav_digest, undisturbed.nav_digest, "{stage}: navigation not bit-identical across the restart");
        }
        assert!(r.events.iter().all(|e| e.kind != "frame_gap"), "{stage}: {:?}", r.events);
    }
}

/// A stage stopped by SIGSTOP stops beating: it is found hung within the hang timeout,
/// killed and restarted like a crashed one — and the stages held up by it, which beat
/// Blocked, are not taken for hung.
#[test]
fn a_hung_stage_is_detected_killed_and_restarted() {
    let r = with_process_fault(Stage::FdiWeigher, "hang", 300.0);
    let all: Vec<_> = r.events.iter().filter(|e| e.kind == "restart").collect();
    assert_eq!(all.len(), 1, "only the hung stage: {all:?}");
    assert_eq!(all[0].process.as_deref(), Some("fdi-weigher"));
    assert!(all[0].detail.contains("hung: no heartbeat"), "{}", all[0].detail);
    // SU-6, a hang: silent for the hang timeout (500 ms) since its last beat, which came at
    // most one heartbeat period (50 ms) before the SIGSTOP; then the next check (≤ 5 ms) and
    // this machine's worst wake-up (7 ms). Bounds: 450 ms to 1 s — twice the timeout would
    // not pass.
    let detection_ms = r.restarts[0].detection_ms.expect("the injected hang's detection time");
    assert!((450.0..1000.0).contains(&detection_ms), "hang seen after {detection_ms} ms");
    assert!(r.restarts[0].cause.starts_with("hung: no heartbeat for"), "{}", r.restarts[0].cause);
    assert_eq!((r.frames.navigated, r.frames.dropped), (480_000, 0));
}
