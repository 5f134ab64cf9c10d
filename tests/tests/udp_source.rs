//! Live UDP sample packets as the sensor source (`[source] kind = "udp"`, DESIGN §11): a
//! loopback sender in the test plays the IMU gateway, pacing the emulator's own samples of
//! a GTO ascent at the sensor rate, and impairs the stream on purpose. The flight must take
//! every packet it can, count each loss, repeat, late packet and bad datagram the sender
//! planted (no more, no fewer), raise an event per impairment and never crash.

mod common;

use common::*;
use icd::packet::SamplePacket;
use std::net::UdpSocket;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};
use tests::Contract;

/// A free loopback port (bound and let go: the flight binds it again at Go).
fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Whether something listens on 127.0.0.1:`port` (UDP), from the kernel's table.
fn bound(port: u16) -> bool {
    let want = format!("0100007F:{port:04X}");
    std::fs::read_to_string("/proc/net/udp").is_ok_and(|t| t.lines().any(|l| l.split_whitespace().nth(1) == Some(want.as_str())))
}

/// The emulator's raw samples of `seconds` of the GTO ascent at `rate_hz` (default seed).
fn emulated(rate_hz: u32, seconds: f64) -> Vec<icd::frames::RawFrame> {
    let s = scenario(&format!("name = \"x\"\nprofile = \"gto\"\nrate_hz = {rate_hz}\nduration_s = {seconds}\n"));
    let mut emu = sensor_emulator::Emulator::new(&s, &icd::calibration::GroundCalibration::builtin());
    std::iter::from_fn(|| emu.step().map(|(raw, _)| raw)).collect()
}

fn packet(raw: &icd::frames::RawFrame, seq: u64) -> Vec<u8> {
    SamplePacket { seq, t_ns: raw.t_ns, dt_ns: raw.dt_ns, accel_mps2: raw.accel_mps2, gyro_rad: raw.gyro_rad }.encode().to_vec()
}

/// What the sender does at one step: send sample k when its time comes, or a datagram
/// at once.
#[derive(Clone, Debug)]
enum Send {
    Sample(usize),
    Now(Vec<u8>),
}

/// Starts the flight of a UDP source on `port` and waits until the sensor stage listens.
fn start(tmp: &Path, rate_hz: u32, seconds: f64, port: u16) -> Child {
    start_with(tmp, rate_hz, seconds, port, 5.0, "realtime")
}

fn udp_scenario(rate_hz: u32, seconds: f64, port: u16, timeout_s: f64) -> String {
    format!(
        "name = \"udp\"\nprofile = \"gto\"\nrate_hz = {rate_hz}\nduration_s = {seconds}\n[source]\nkind = \"udp\"\nbind = \"127.0.0.1:{port}\"\ntimeout_s = {timeout_s:?}\n"
    )
}

fn start_with(tmp: &Path, rate_hz: u32, seconds: f64, port: u16, timeout_s: f64, pace: &str) -> Child {
    let file = tmp.join("udp.toml");
    std::fs::write(&file, udp_scenario(rate_hz, seconds, port, timeout_s)).unwrap();
    let child = supervisor_cmd(tmp)
        .args(["run", file.to_str().unwrap(), "--quiet", "--pace", pace, "--out", tmp.join("out").to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(wait_until(Duration::from_secs(20), || bound(port)), "the sensor stage never bound 127.0.0.1:{port}");
    child
}

/// Sends the plan paced at the sample rate (each sample when its time comes; an
/// impairment at once), and returns the flight's report.
fn fly(tmp: &Path, rate_hz: u32, samples: &[icd::frames::RawFrame], plan: &[Send], first_seq: u64) -> serde_json::Value {
    let port = free_port();
    let child = start(tmp, rate_hz, samples.len() as f64 / rate_hz as f64, port);
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.connect(("127.0.0.1", port)).unwrap();
    let dt = Duration::from_nanos(1_000_000_000 / rate_hz as u64);
    let t0 = Instant::now();
    let mut paced = 0u32;
    for step in plan {
        match step {
            Send::Sample(k) => {
                paced += 1;
                if let Some(wait) = (t0 + dt * paced).checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
                sock.send(&packet(&samples[*k], first_seq + *k as u64)).unwrap();
            }
            Send::Now(bytes) => {
                sock.send(bytes).unwrap();
            }
        }
    }
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = read_json(&tmp.join("out/report.json"));
    Contract::Report.assert_kept(&report, "report.json of a UDP-sourced flight");
    report
}

fn events_of<'a>(report: &'a serde_json::Value, kind: &str) -> Vec<&'a serde_json::Value> {
    report["events"].as_array().unwrap().iter().filter(|e| e["kind"] == kind).collect()
}

/// 400 Hz, 3 s: samples dropped (one, then three), one sent twice and an older one again,
/// one overtaken by the next (lost, then late), and four datagrams that are no sample
/// packet of this flight (short, bad magic, a NaN output, another rate).
#[test]
fn a_400_hz_stream_with_losses_repeats_late_and_garbage_is_counted_exactly_and_flown_to_its_end() {
    let tmp = TempDir::new("udp400");
    let samples = emulated(400, 3.0);
    let n = samples.len();
    let first_seq = 7_000;
    let mut bad_magic = packet(&samples[400], first_seq + 400);
    bad_magic[0] = b'X';
    let mut nan = samples[400];
    nan.accel_mps2[2] = f64::NAN;
    let other_rate =
        SamplePacket { seq: first_seq + 400, t_ns: 0, dt_ns: 1_000_000, accel_mps2: [9.8; 6], gyro_rad: [0.0; 3] }.encode().to_vec();
    let mut plan = Vec::new();
    for k in 0..n {
        match k {
            100 | 200 | 201 | 202 | 501 => continue,
            500 => plan.extend([Send::Sample(501), Send::Sample(500)]),
            _ => plan.push(Send::Sample(k)),
        }
        match k {
            300 => plan.push(Send::Sample(300)),
            301 => plan.push(Send::Sample(299)),
            400 => plan.extend([
                Send::Now(b"garbage".to_vec()),
                Send::Now(bad_magic.clone()),
                Send::Now(packet(&nan, first_seq + 401)),
                Send::Now(other_rate.clone()),
            ]),
            _ => {}
        }
    }
    let report = fly(tmp.path(), 400, &samples, &plan, first_seq);
    let source = &report["source"];
    assert_eq!(source["kind"], "udp");
    assert_eq!(source["truth"], false);
    // Lost: 100, 200–202, and 500 (overtaken by 501): held, one gap each.
    assert_eq!(source["gaps"], serde_json::json!([{"seq": 100, "samples": 1}, {"seq": 200, "samples": 3}, {"seq": 500, "samples": 1}]));
    assert_eq!(source["repeated"], 2, "300 sent twice, 299 again");
    assert_eq!(source["late"], 1, "500 after 501");
    assert_eq!(source["malformed"], 4, "short, magic, NaN, another rate");
    assert_eq!(report["frames"]["emitted"], n as u64);
    assert_eq!(report["frames"]["navigated"], n as u64);
    assert_eq!(events_of(&report, "frame_gap").len(), 3);
    assert_eq!(events_of(&report, "bad_frame").len(), 7);
    assert!(report["final_nav_error"].is_null());
    assert_eq!(report["final_nav"]["seq"], n as u64 - 1);
}

/// 1 kHz, 3 s: repeats and garbage only, so every sample comes: the navigation is the
/// emulator's own flight bit for bit (same nav_digest) — the packets carry each output
/// exactly and the repeats and garbage change nothing.
#[test]
fn a_1_khz_stream_with_repeats_and_garbage_navigates_bit_for_bit_as_the_emulators_flight() {
    let tmp = TempDir::new("udp1k");
    let samples = emulated(1000, 3.0);
    let mut plan = Vec::new();
    for k in 0..samples.len() {
        plan.push(Send::Sample(k));
        if k % 500 == 250 {
            plan.push(Send::Sample(k));
            plan.push(Send::Now(vec![0u8; 104]));
        }
    }
    let report = fly(tmp.path(), 1000, &samples, &plan, 0);
    let source = &report["source"];
    assert_eq!(source["gaps"], serde_json::json!([]));
    assert_eq!((source["repeated"].as_u64(), source["late"].as_u64(), source["malformed"].as_u64()), (Some(6), Some(0), Some(6)));
    // The emulator's flight of the same samples, in process.
    let emulator_flight = supervisor::fly_lockstep(&plan_of("name = \"x\"\nprofile = \"gto\"\nrate_hz = 1000\nduration_s = 3.0\n"));
    assert_eq!(report["nav_digest"], emulator_flight.nav_digest.as_str());
}

fn plan_of(text: &str) -> supervisor::plan::FlightPlan {
    plan(text, icd::run::Pace::Fast)
}

/// A gateway that stops: the flight ends after `timeout_s` of silence, as an incomplete
/// flight that says why (exit 1, the silence in end_reason and as an event), with what
/// flew until then; nothing is left running.
#[test]
fn a_source_that_falls_silent_ends_the_flight_saying_so() {
    let tmp = TempDir::new("udpquiet");
    let port = free_port();
    let samples = emulated(400, 2.0);
    // 2 s of silence ends it: longer than this thread may be kept from sending after the
    // stage bound its port on a loaded 2-core machine (at 0.5 s it was, once in a full
    // suite: the flight then rightly fell silent before frame 0).
    let child = start_with(tmp.path(), 400, 2.0, port, 2.0, "fast");
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    for (k, s) in samples.iter().take(100).enumerate() {
        sock.send_to(&packet(s, k as u64), ("127.0.0.1", port)).unwrap();
        std::thread::sleep(Duration::from_micros(500));
    }
    let (run_id, _) = wait_for_run_dir(tmp.path(), Duration::from_secs(5));
    let started = Instant::now();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    // 2 s of silence, then the stop in order (a second at most): 5 s is a stall.
    assert!(started.elapsed() < Duration::from_secs(5), "{:?}", started.elapsed());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("fell silent") && err.contains("at frame 100 of 800"), "{err}");
    let report: serde_json::Value = read_json(&tmp.path().join("out/report.json"));
    Contract::Report.assert_kept(&report, "report.json of a silenced UDP flight");
    assert_eq!(report["completed"], false);
    assert!(report["end_reason"].as_str().unwrap().contains("fell silent"), "{}", report["end_reason"]);
    assert_eq!(report["frames"]["navigated"], 100);
    let quiet: Vec<_> = events_of(&report, "frame_gap");
    assert_eq!(quiet.len(), 1, "{quiet:?}");
    assert_eq!(quiet[0]["seq"], 100);
    assert!(quiet[0]["detail"].as_str().unwrap().contains("fell silent"), "{}", quiet[0]["detail"]);
    assert!(processes_mentioning(&run_id).is_empty(), "stages left behind");
}

/// A gateway never heard from: the flight ends at frame 0 saying so, and the sensor stage
/// is not restarted — a silence is the source's, which a new stage cannot mend, whether the
/// supervisor sees the stage's exit first or its failed heartbeat (it restarted it when
/// the exit came first: about one flight in two here, so six flights miss it once in 64).
#[test]
fn a_source_never_heard_ends_the_flight_at_frame_0_without_a_restart() {
    for round in 0..6 {
        let tmp = TempDir::new("udpnever");
        let child = start_with(tmp.path(), 400, 2.0, free_port(), 0.25, "fast");
        let (run_id, _) = wait_for_run_dir(tmp.path(), Duration::from_secs(5));
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "round {round}: {err}");
        assert!(err.contains("fell silent") && err.contains("at frame 0 of 800"), "round {round}: {err}");
        let report: serde_json::Value = read_json(&tmp.path().join("out/report.json"));
        assert_eq!(report["restarts"].as_array().unwrap().len(), 0, "round {round}: {}", report["restarts"]);
        assert_eq!(events_of(&report, "frame_gap").len(), 1, "round {round}");
        assert_eq!(report["frames"]["navigated"], 0);
        assert!(processes_mentioning(&run_id).is_empty(), "stages left behind");
    }
}

/// A live source flies once, through the graph: the in-process drivers and compare refuse
/// it by name before anything flies.
#[test]
fn a_live_source_is_refused_where_it_cannot_fly() {
    let tmp = TempDir::new("udpno");
    let file = tmp.path().join("udp.toml");
    std::fs::write(&file, udp_scenario(400, 1.0, free_port(), 2.0)).unwrap();
    for args in [vec!["run", "--transport", "inproc"], vec!["run", "--transport", "lockstep"], vec!["compare"]] {
        let out = supervisor_cmd(tmp.path()).args(&args).arg(&file).args(["--quiet", "--out"]).arg(tmp.path().join("o")).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("udp"), "{args:?}: {err}");
    }
}
