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

/// Two stages hung at once — a stalled core stops all it runs — are both killed and
/// restarted, and neither restart waits for the other's attachment: a stage that is dead,
/// killed or silent past the hang timeout attaches on its own restart (SU-6). The weigher
/// and the navigator are producer and consumer, so each is the other's peer. Planted: a
/// restart that waits for every live peer (the aarch64 VM's --rt strict flight, its core
/// stalled, waited for its killed consumers) ends this flight after the 20-s start timeout.
#[test]
fn two_stages_hung_at_once_are_both_restarted() {
    let text = format!(
        "{FLIGHT}[[process_fault]]\nprocess = \"fdi-weigher\"\nat_s = 300.0\naction = \"hang\"\n\
         [[process_fault]]\nprocess = \"navigator\"\nat_s = 300.0\naction = \"hang\"\n"
    );
    let r = fly_graph(&plan(&text, Pace::Fast));
    let mut restarted: Vec<&str> = r.restarts.iter().map(|x| x.process.as_str()).collect();
    restarted.sort();
    assert_eq!(restarted, ["fdi-weigher", "navigator"], "{:?}", r.restarts);
    assert!(r.restarts.iter().all(|x| x.cause.starts_with("hung: no heartbeat for")), "{:?}", r.restarts);
    assert_eq!((r.frames.navigated, r.frames.dropped), (480_000, 0));
}

/// A restart loses no event and raises none twice (SU-31): two faults, sensor 3 at 100 s and
/// sensor 5 at 200 s, and each stage killed at 150 s, between them. The stages' events —
/// kind, stage, sensor, frame — are the undisturbed flight's, and besides them only the
/// restart. (A restarted stage is a new process that numbers its events from 0: taken as
/// repeats of the first process's, the weigher's detection of sensor 5 was dropped; and the
/// compensator raised the updates in effect before its restart a second time.)
///
/// The calibrator is the one stage whose restart changes what comes after it: its fits
/// start afresh (DESIGN.md of the calibrator), so from the frame it resumed at its decisions
/// — and what the weigher makes of the outputs they correct — are a fresh fit's, not the
/// undisturbed flight's (in 1 of 6 flights they differed). Before that frame the events are
/// the undisturbed flight's; after it none of them is lost but a decision (`coeff_update`),
/// none is refused, and the calibration goes on (planted: a restarted calibrator deciding
/// on frames its predecessor had judged had its update refused as too late in 2 of 3
/// flights, then waited for it for good and decided nothing more).
#[test]
fn a_restarted_stage_loses_no_event_and_raises_none_twice() {
    let flight = "name = \"r\"\nprofile = \"gto\"\nduration_s = 300.0\n\
                  [[fault]]\nsensor = 3\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n\
                  [[fault]]\nsensor = 5\nkind = \"bias\"\nstart_s = 200.0\nmagnitude = 10.0\n";
    let kinds = |r: &Report| {
        let mut k: Vec<(String, u64)> =
            r.events.iter().map(|e| (format!("{} {:?} {:?} {}", e.kind, e.process, e.sensor, e.seq), e.seq)).collect();
        k.sort();
        k
    };
    let undisturbed = kinds(&fly_graph(&plan(flight, Pace::Fast)));
    assert!(undisturbed.iter().any(|(k, _)| k.starts_with("detected Some(\"fdi-weigher\") Some(5)")), "{undisturbed:?}");
    for stage in Stage::GRAPH {
        let text = format!("{flight}[[process_fault]]\nprocess = \"{}\"\nat_s = 150.0\naction = \"kill\"\n", stage.name());
        let r = fly_graph(&plan(&text, Pace::Fast));
        let restart = restarts(&r, stage);
        assert_eq!(restart.len(), 1, "{stage}");
        let resumed_seq = restart[0].seq;
        // From where a fresh fit's decisions may differ (no stage but the calibrator's).
        let fresh_from = if stage == Stage::Calibrator { resumed_seq } else { u64::MAX };
        let (mut missing, mut extra) = unmatched(&undisturbed, kinds(&r));
        let restart_event = format!("restart Some(\"{}\")", stage.name());
        extra.retain(|(k, _)| !k.starts_with(&restart_event));
        missing.retain(|(k, seq)| !(*seq >= fresh_from && k.starts_with("coeff_update ")));
        extra.retain(|(k, seq)| !(*seq >= fresh_from && !k.starts_with("coeff_rejected ")));
        assert!(missing.is_empty() && extra.is_empty(), "{stage}: missing {missing:?}, extra {extra:?}");
        if stage == Stage::Calibrator {
            let after = r.events.iter().filter(|e| e.kind == "coeff_update" && e.seq >= resumed_seq).count();
            assert!(after > 0, "the calibration went on after the restart at {resumed_seq}");
        }
    }
}
