//! No heap allocation and no page fault in flight (issue 14, DESIGN §12), measured on the
//! real process graph with its real ports: every stage counts the calls that reach the
//! system allocator (`bus::alloc`), its heartbeats carry the count, and the report gives
//! each stage's figure over the steady state (a third to two thirds of the frames).

mod common;

use common::*;

// One flight at a time (`fly_alone`): a `--rt strict` flight's stages lock their memory and
// run at SCHED_FIFO on the stages' core, and while they start they can starve another
// flight's stages there past the hang timeout (seen: all five of a best-effort flight
// killed as hung at once).
use serde_json::Value;

/// Flies `scenario` and returns the report's `target.stages`, the supervisor left out.
fn stages_of(tag: &str, scenario: &str, extra: &[&str]) -> Vec<Value> {
    let tmp = TempDir::new(tag);
    let path = tmp.path().join("scenario.toml");
    std::fs::write(&path, scenario).unwrap();
    let out_dir = tmp.path().join("out");
    let out = supervisor_cmd(tmp.path())
        .args(["run", path.to_str().unwrap(), "--quiet", "--out", out_dir.to_str().unwrap()])
        .args(extra)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let report = tests::Contract::Report.assert_file_kept(&out_dir.join("report.json"));
    let stages: Vec<Value> = report["target"]["stages"].as_array().unwrap().iter().filter(|s| s["name"] != "supervisor").cloned().collect();
    assert_eq!(stages.len(), 5, "five stages: {stages:?}");
    stages
}

/// Each stage's counter is live (it counted its start-up), and over the steady state — at
/// least `min_frames` of its own frames — it did not move.
fn assert_no_allocation(stages: &[Value], min_frames: u64) {
    for s in stages {
        let name = &s["name"];
        assert!(s["allocations_total"].as_u64().unwrap() > 0, "{name}: a live counter (its start-up allocates): {s}");
        let frames = s["allocations_steady_frames"].as_u64().unwrap();
        assert!(frames >= min_frames, "{name}: the steady state spans {frames} of its frames, want ≥ {min_frames}: {s}");
        assert_eq!(s["allocations_steady"].as_u64(), Some(0), "{name} allocated in flight: {s}");
    }
}

/// Fast pace, the paper's table-5 pair on the GTO ascent (480 000 frames at 400 Hz): the
/// steady state is frames 160 000 to 320 000, long after the onset at 100 s (frame 40 000),
/// so it holds detection, attribution, calibration updates and their compensation — every
/// stage's busiest path. The issue asks for 10 000 frames of each stage's loop after
/// warm-up; heartbeats (every 50 ms, some 30 000 frames apart in fast pace) bound the span
/// seen from below, hence ≥ 10 000 of the 160 000.
#[test]
fn no_stage_allocates_in_the_steady_state_of_a_fast_flight_with_two_faults() {
    let _alone = fly_alone();
    let scenario = "name = \"table-5\"\nprofile = \"gto\"\n\
        [[fault]]\nsensor = 1\nkind = \"bias\"\nmagnitude = 250e-6\nstart_s = 100.0\n\
        [[fault]]\nsensor = 2\nkind = \"bias\"\nmagnitude = 400e-6\nstart_s = 100.0\n";
    assert_no_allocation(&stages_of("noalloc-fast", scenario, &[]), 10_000);
}

/// Realtime pace at 1 kHz for 15 s: a steady state of 5 s (5 000 frames), as the issue
/// asks. With `--rt strict` (root here: CAP_SYS_NICE and CAP_IPC_LOCK) every stage's memory
/// is locked and its stack prefaulted before the first port, so nothing may fault a page in
/// either: minor faults 0. Without the capabilities the page-fault half is not asserted
/// (unlocked memory may be reclaimed and faulted back by the kernel's choice).
#[test]
fn at_1_khz_no_stage_allocates_and_under_strict_none_faults_a_page() {
    let _alone = fly_alone();
    let strict = unsafe { libc::geteuid() } == 0;
    let rt = if strict { "strict" } else { "off" };
    let scenario = "name = \"stand\"\nprofile = \"static\"\nduration_s = 15.0\nrate_hz = 1000\n";
    let stages = stages_of("noalloc-rt", scenario, &["--pace", "realtime", "--rt", rt]);
    // Heartbeats every 50 ms: the span seen is the 5 000 frames less up to 50 at each end.
    assert_no_allocation(&stages, 4_900);
    if strict {
        for s in &stages {
            assert_eq!(s["minor_faults_steady"].as_u64(), Some(0), "{}: pages faulted in flight: {s}", s["name"]);
        }
    } else {
        eprintln!("not root: the page-fault half needs --rt strict");
    }
}
