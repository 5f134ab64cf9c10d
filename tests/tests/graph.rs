//! The process graph against the in-process reference pipeline, and what a run leaves.

mod common;

use common::*;
use icd::run::Pace;
use icd::stage::Stage;

/// The strongest test of the project: six OS processes over iceoryx2 and one process over
/// crossbeam, same scenario and seed in fast pace, give bit-identical navigation.
#[test]
fn graph_in_process_pipeline_and_lockstep_navigate_bit_identically() {
    for (calibration, weighted) in [(false, false), (false, true), (true, true)] {
        fly_both_ways(calibration, weighted);
    }
}

/// With the calibration loop closed the feedback is deterministic too: updates apply at
/// the frame they name in both transports.
fn fly_both_ways(calibration: bool, weighted: bool) {
    let text = format!(
        "name = \"eq\"\nprofile = \"gto\"\nduration_s = 300.0\n[scheme]\nin_flight_calibration = {calibration}\nweighted_lse = {weighted}\n\
                [[fault]]\nsensor = 2\nkind = \"bias\"\nstart_s = 100.0\nmagnitude = 10.0\n\
                [[fault]]\nsensor = 5\nkind = \"dead\"\nstart_s = 200.0\n"
    );
    let p = plan(&text, Pace::Fast);
    let graph = fly_graph(&p);
    assert_eq!(graph.frames.navigated, 120_000);
    assert_eq!(graph.frames.dropped, 0);
    // The threaded in-process pipeline, and the stages called in sequence on one thread
    // (what a campaign flies): the same flight, bit for bit.
    for other in [supervisor::fly_inproc(&p), supervisor::fly_lockstep(&p)] {
        let how = &other.transport;
        assert_eq!(graph.nav_digest, other.nav_digest, "navigation differs: graph vs {how}");
        assert_eq!(graph.final_nav_error, other.final_nav_error, "{how}");
        assert_eq!(graph.events, other.events, "{how}");
        assert_eq!(graph.sensors, other.sensors, "{how}");
        assert_eq!(graph.coefficient_updates, other.coefficient_updates, "{how}");
        assert_eq!(graph.frames, other.frames, "{how}");
    }
    assert_eq!(calibration, !graph.coefficient_updates.is_empty(), "the loop corrects the 10 mg bias");
    // The run did something worth comparing: a detection and an isolation.
    let kinds: Vec<_> = graph.events.iter().map(|e| e.kind.as_str()).collect();
    assert!(kinds.contains(&"detected") && kinds.contains(&"isolated"), "{kinds:?}");
    for p in &graph.processes {
        assert!(p.frames_out > 0 || p.name == Stage::Calibrator.name(), "{p:?}");
    }
}

/// A whole 1200 s GTO ascent at 400 Hz through the graph: every frame navigated, none
/// dropped, and the injection exactly that of the same flight in lockstep — whose accuracy
/// the physics tests prove (`supervisor/tests/physics.rs`); a bound on the error here would
/// only restate them with the graph's noise added.
#[test]
fn a_full_gto_ascent_flies_through_the_graph() {
    let p = plan("name = \"full\"\nprofile = \"gto\"\n[scheme]\nin_flight_calibration = false\nweighted_lse = false\n", Pace::Fast);
    let r = fly_graph(&p);
    assert_eq!((r.frames.emitted, r.frames.navigated, r.frames.dropped), (480_000, 480_000, 0));
    let lockstep = supervisor::fly_lockstep(&p);
    assert_eq!(r.nav_digest, lockstep.nav_digest);
    assert_eq!(r.injection, lockstep.injection);
    let inj = r.injection.expect("injection");
    // The steering's target, 180 × 36 000 km, within its solver's tolerance (SE-1).
    assert!((inj.truth.perigee_km - 180.0).abs() < 0.1 && (inj.truth.apogee_km - 36_000.0).abs() < 5.0, "{:?}", inj.truth);
    let names: Vec<_> = r.processes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["sensor-emulator", "compensator", "fdi-weigher", "calibrator", "navigator"]);
    assert!(r.processes.iter().all(|p| p.frames_in == 480_000 || p.name == "sensor-emulator" || p.name == "calibrator"));
}

/// A run removes its processes, its folder and its shared memory.
#[test]
fn a_run_leaves_no_process_and_no_shared_memory() {
    let p = plan("name = \"clean\"\nprofile = \"static\"\nduration_s = 5.0\n", Pace::Fast);
    let r = fly_graph(&p);
    assert_eq!(r.frames.navigated, 2000);
    assert!(supervisor::graph::leftover_shm_files(&p.run.run_id).is_empty(), "{:?}", supervisor::graph::leftover_shm_files(&p.run.run_id));
    assert!(!p.run.run_dir.exists(), "{} left behind", p.run.run_dir.display());
    assert!(processes_mentioning(&p.run.run_id).is_empty(), "stage processes left behind");
}

/// Parallel runs do not meet: each has its own prefix and services.
#[test]
fn parallel_runs_do_not_collide() {
    let text = "name = \"par\"\nprofile = \"static\"\nduration_s = 20.0\n";
    let (a, b) = (plan(text, Pace::Fast), plan(text, Pace::Fast));
    assert_ne!(a.run.run_id, b.run.run_id);
    let ta = std::thread::spawn(move || fly_graph(&a));
    let rb = fly_graph(&b);
    let ra = ta.join().unwrap();
    assert_eq!(ra.nav_digest, rb.nav_digest);
    assert_eq!((ra.frames.navigated, rb.frames.navigated), (8000, 8000));
}

/// Operator commands over the control service take effect at the frame they name: the
/// same events at the same frames, and bit-identical navigation, in both transports.
#[test]
fn operator_commands_take_effect_at_their_frame_in_both_transports() {
    let text = "name = \"cmd\"\nprofile = \"gto\"\nduration_s = 300.0\n\
        [[command]]\nat_s = 150.0\naction = \"isolate\"\nsensor = 2\n\
        [[command]]\nat_s = 200.0\naction = \"reinstate\"\nsensor = 2\n\
        [[command]]\nat_s = 250.0\naction = \"scheme\"\nscheme = \"classical\"\n";
    let p = plan(text, Pace::Fast);
    let graph = fly_graph(&p);
    let inproc = supervisor::fly_inproc(&p);
    assert_eq!(graph.nav_digest, inproc.nav_digest);
    assert_eq!(graph.events, inproc.events);
    let seen: Vec<_> = graph.events.iter().map(|e| (e.kind.as_str(), e.sensor, e.seq)).collect();
    assert_eq!(seen, [("isolated", Some(2), 60_000), ("reinstated", Some(2), 80_000), ("reconfigured", None, 100_000)]);
    assert!(graph.events.iter().all(|e| e.detail.contains("operator command")), "{:?}", graph.events);
}
