//! The supervisor as a service (issue 14, DESIGN §12): the sd_notify protocol on a real Unix
//! datagram socket, bound here in place of systemd's, with `NOTIFY_SOCKET` and
//! `WATCHDOG_USEC` in the supervisor's environment.

mod common;

use common::*;
use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

/// Everything the supervisor sent, with when it arrived.
fn listen(socket: UnixDatagram, until: Instant) -> Vec<(Instant, String)> {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    socket.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
    while Instant::now() < until {
        if let Ok(n) = socket.recv(&mut buf) {
            got.push((Instant::now(), String::from_utf8_lossy(&buf[..n]).into_owned()));
            if got.last().unwrap().1.contains("STOPPING=1") {
                break;
            }
        }
    }
    got
}

/// One realtime flight of 12 s on a test stand, WATCHDOG_USEC = 400 ms (a ping due every
/// 200 ms). The supervisor is SIGSTOPped 1.5 s after READY for 1 s; the navigator hangs at
/// 4, 5.5, 7 and 8.5 s of flight, the fourth time past the restart policy (3 restarts per
/// stage within 60 s), which stops the flight. What the service manager must see:
/// - READY=1 once, first, with a STATUS; STATUS lines naming frames and isolated sensors;
/// - pings every half timeout while all is well: the median interval within 200 ms and
///   260 ms (the loop's 5-ms wait and this machine's worst wake-up, 7 ms, on top; 60 ms of
///   room for a loaded test machine), none early (≥ 190 ms);
/// - no ping while the supervisor is stopped (a gap of at least the 1 s it was stopped);
/// - no ping while a stage has stopped beating, before the hang detector has even found it;
/// - no ping once the navigator is hung for the fourth time and cannot be brought back: the
///   last ping comes before that hang is found (its onset + the 500 ms hang timeout), then
///   STOPPING=1, and the supervisor exits 1;
/// - no stage inherits NOTIFY_SOCKET or WATCHDOG_USEC.
#[test]
fn the_supervisor_speaks_sd_notify_and_feeds_the_watchdog_only_while_healthy() {
    let tmp = TempDir::new("notify");
    let socket_path = tmp.path().join("notify.sock");
    let socket = UnixDatagram::bind(&socket_path).unwrap();
    let scenario = tmp.path().join("stand.toml");
    let hangs = [4.0, 5.5, 7.0, 8.5];
    let mut text = String::from("name = \"stand\"\nprofile = \"static\"\nduration_s = 12.0\nrate_hz = 400\n");
    for at in hangs {
        text += &format!("[[process_fault]]\nprocess = \"navigator\"\nat_s = {at}\naction = \"hang\"\n");
    }
    std::fs::write(&scenario, text).unwrap();
    let started = Instant::now();
    let mut child = StopOnDrop(
        supervisor_cmd(tmp.path())
            .args(["run", scenario.to_str().unwrap(), "--pace", "realtime", "--quiet", "--out"])
            .arg(tmp.path().join("out"))
            .env("NOTIFY_SOCKET", &socket_path)
            .env("WATCHDOG_USEC", "400000")
            .spawn()
            .unwrap(),
    );
    let pid = child.0.id() as i32;
    let listener = std::thread::spawn(move || listen(socket, started + Duration::from_secs(40)));

    // Once the stages run: their environment, then the supervisor stopped for a second.
    let ready_seen = wait_until(Duration::from_secs(15), || children_of(pid).iter().any(|(_, cmd)| cmd.contains("hexad-navigator")));
    assert!(ready_seen, "no navigator started");
    std::thread::sleep(Duration::from_millis(300));
    let stages = children_of(pid);
    assert_eq!(stages.len(), 5, "the supervisor's five stages: {stages:?}");
    for (stage_pid, _) in stages {
        let environ = std::fs::read(format!("/proc/{stage_pid}/environ")).unwrap_or_default();
        let environ = String::from_utf8_lossy(&environ);
        assert!(!environ.contains("NOTIFY_SOCKET=") && !environ.contains("WATCHDOG_USEC="), "stage {stage_pid} inherited the protocol");
    }
    std::thread::sleep(Duration::from_millis(1200));
    // SAFETY: signalling the child we started.
    unsafe { libc::kill(pid, libc::SIGSTOP) };
    let stopped_at = Instant::now();
    std::thread::sleep(Duration::from_secs(1));
    let resumed_at = Instant::now();
    unsafe { libc::kill(pid, libc::SIGCONT) };

    let status = child.0.wait().unwrap();
    let got = listener.join().unwrap();
    assert_eq!(status.code(), Some(1), "the fourth hang stops the flight: {got:?}");

    let has = |m: &str, line: &str| m.lines().any(|l| l == line);
    let ready: Vec<_> = got.iter().filter(|(_, m)| has(m, "READY=1")).collect();
    assert_eq!(ready.len(), 1, "{got:?}");
    assert!(has(&got[0].1, "READY=1") && got[0].1.contains("STATUS=flying: "), "READY first, with a status: {:?}", got[0]);
    let t_ready = ready[0].0;
    assert!(got.iter().any(|(_, m)| m.contains("frames navigated; isolated: none")), "{got:?}");
    let last = got.last().unwrap();
    assert!(has(&last.1, "STOPPING=1") && last.1.contains("STATUS=stopping: the flight ended early"), "{last:?}");

    let pings: Vec<Instant> = got.iter().filter(|(_, m)| has(m, "WATCHDOG=1")).map(|(t, _)| *t).collect();
    // All well: from READY to the SIGSTOP.
    let mut calm: Vec<f64> =
        pings.windows(2).filter(|w| w[1] < stopped_at).map(|w| w[1].duration_since(w[0]).as_secs_f64() * 1e3).collect();
    assert!(calm.len() >= 4, "{calm:?}");
    calm.sort_by(f64::total_cmp);
    let median = calm[calm.len() / 2];
    assert!((200.0..260.0).contains(&median), "median ping interval {median} ms: {calm:?}");
    assert!(calm[0] >= 190.0, "a ping came early: {calm:?}");
    // Stopped: nothing from it, so a gap spanning the whole stop.
    let gap = pings.windows(2).find(|w| w[0] <= stopped_at && w[1] >= resumed_at).map(|w| w[1].duration_since(w[0]));
    assert!(gap.is_some_and(|g| g >= Duration::from_secs(1)), "no gap over the SIGSTOP: {pings:?}");
    // A hung stage: no ping once its heartbeat is three periods (150 ms) old — its last beat
    // came at most 50 ms before the SIGSTOP, so from 100–150 ms after it — until it is found
    // (500 ms, less that 50 ms) and back. A supervisor pinging all the while (every 200 ms)
    // would put a ping in any 220 ms: none in [onset + 220 ms, onset + 440 ms] after each of
    // the first three hangs. Flight time runs from Go, READY's instant, within some 20 ms
    // once the SIGSTOP's backlog is flown.
    for at in &hangs[..3] {
        let onset = t_ready + Duration::from_secs_f64(*at);
        let (from, to) = (onset + Duration::from_millis(220), onset + Duration::from_millis(440));
        let inside: Vec<_> = pings.iter().filter(|t| **t >= from && **t <= to).map(|t| t.duration_since(onset)).collect();
        assert!(inside.is_empty(), "hang at {at} s: pings at {inside:?} after its onset");
    }
    // Hung past the policy: no ping once the fourth hang is found, then STOPPING.
    let last_hang_found = t_ready + Duration::from_secs_f64(hangs[3] + 0.5) + Duration::from_secs(1);
    let last_ping = *pings.last().unwrap();
    assert!(last_ping < last_hang_found, "a ping {:?} after the last hang was found", last_ping.duration_since(t_ready));
    assert!(last.0 > last_ping, "STOPPING after the last ping");
}
