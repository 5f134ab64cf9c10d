//! A flight killed in mid-air leaves its flight log readable up to its last chunk (issue 15
//! point 2). A test binary of its own: it compares the log with the wall time a realtime
//! flight flew, which other flights beside it would hold up.

mod common;

use common::*;
use std::time::{Duration, Instant};

#[test]
fn a_killed_flight_leaves_a_log_readable_up_to_about_a_second_before_the_kill() {
    // A realtime flight, killed without warning (SIGKILL runs no destructor): the chunks
    // written out once a second are what is left.
    let tmp = TempDir::new("logkill");
    let file = tmp.path().join("long.toml");
    std::fs::write(&file, "name = \"long\"\nprofile = \"static\"\nduration_s = 60.0\nrate_hz = 400\n").unwrap();
    let out_dir = tmp.path().join("out");
    let log = out_dir.join("flight.mcap");
    let mut child = supervisor_cmd(tmp.path())
        .args(["run", file.to_str().unwrap(), "--record", "--pace", "realtime", "--quiet", "--out", out_dir.to_str().unwrap()])
        .spawn()
        .unwrap();
    let (run_id, _) = wait_for_run_dir(tmp.path(), Duration::from_secs(10));
    let nav_in_log = || flight_log::FlightLog::open(&log).ok().and_then(|l| l.info().channel("nav").map(|c| c.messages)).unwrap_or(0);
    assert!(wait_until(Duration::from_secs(15), || nav_in_log() > 0), "no chunk reached the file");
    let flying_since = Instant::now();
    let first = nav_in_log();
    // The log grows while the flight goes: chunk after chunk, about one a second.
    let mut seen = vec![first];
    for _ in 0..5 {
        std::thread::sleep(Duration::from_millis(500));
        seen.push(nav_in_log());
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let flown_after_first_s = flying_since.elapsed().as_secs_f64();

    let grew = seen.windows(2).filter(|w| w[1] > w[0]).count();
    assert!(grew >= 2, "the log grew {grew} times in 2.5 s of flight: {seen:?}");
    let read = flight_log::FlightLog::open(&log).unwrap();
    let info = read.info();
    assert!(!info.complete, "a killed writer cannot have written the summary");
    let nav = info.channel("nav").unwrap();
    assert!(nav.gaps.is_empty() && nav.repeated_or_late == 0, "{nav:?}");
    assert!(nav.messages >= *seen.last().unwrap(), "what was on disk stays readable");
    // Between the first chunk seen and the kill the flight flew `flown_after_first_s` of
    // wall time, as much flight time at realtime pace (400 frames a second). At most
    // FLUSH_EVERY (1 s) of it may be missing, and the writer's 100-ms wake-up besides.
    let logged_after_first_s = (nav.messages - first) as f64 / 400.0;
    let allowed_loss_s = flight_log::FLUSH_EVERY.as_secs_f64() + 0.1 + 0.2;
    assert!(
        logged_after_first_s >= flown_after_first_s - allowed_loss_s,
        "{logged_after_first_s:.2} s logged of {flown_after_first_s:.2} s flown after the first chunk"
    );
    assert_eq!(read.frames::<icd::frames::NavFrame>().unwrap().len() as u64, nav.messages);
    let cli = supervisor_cmd(tmp.path()).args(["log", "info", log.to_str().unwrap()]).output().unwrap();
    assert_eq!(cli.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&cli.stdout).contains("NOT finished"));

    // The killed run's files go with the next run, as after any crash.
    assert!(wait_until(Duration::from_secs(5), || processes_mentioning(&run_id).is_empty()), "orphaned stages");
    fly_the_run_after_a_crash(tmp.path(), 1.0, "o2");
    assert!(supervisor::graph::leftover_shm_files(&run_id).is_empty());
}
