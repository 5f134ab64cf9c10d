use super::*;
use icd::frames::*;

fn meta() -> FlightMeta {
    FlightMeta {
        scenario: "t5-gto-two-biases".into(),
        seed: 42,
        version: "0.1.0".into(),
        run_id: "r-test".into(),
        rate_hz: 400,
        dt_ns: 2_500_000,
        pace: "fast".into(),
    }
}

fn nav(seq: u64) -> NavFrame {
    NavFrame { seq, t_ns: (seq + 1) * 2_500_000, r_eci_m: [seq as f64, 1.5, -2.0], weights: [1.0 / 6.0; 6], ..Default::default() }
}

/// A private folder, removed when dropped (also when the test fails).
struct Scratch(std::path::PathBuf);

impl Scratch {
    fn join(&self, name: &str) -> std::path::PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("hexad-flight-log-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

#[test]
fn what_is_written_is_read_back_in_order_with_counts_metadata_and_attachments() {
    let dir = scratch("roundtrip");
    let path = dir.join("flight.mcap");
    let mut w = LogWriter::create(&path, &meta()).unwrap();
    for seq in 0..1000 {
        w.write(&nav(seq)).unwrap();
        w.write(&RawFrame { seq, t_ns: (seq + 1) * 2_500_000, accel_mps2: [seq as f64; 6], ..Default::default() }).unwrap();
    }
    w.write(&EventFrame::new(EventKind::Detected, icd::stage::Stage::FdiWeigher, 500, 1_252_500_000).with_sensor(2)).unwrap();
    w.write(&CoeffUpdate { watermark_seq: 600, version: 1, sensors: 0b10, ..Default::default() }).unwrap();
    w.attach("report.json", "application/json", b"{\"completed\": true}").unwrap();
    assert_eq!(w.finish().unwrap(), 2002);

    let log = FlightLog::open(&path).unwrap();
    let info = log.info();
    assert!(info.complete && info.stopped.is_none());
    assert_eq!(info.flight(), Some(meta()));
    assert_eq!(info.attachments, [("report.json".to_string(), 19)]);
    assert_eq!(log.attachment("report.json").unwrap(), b"{\"completed\": true}");
    let n = info.channel("nav").unwrap();
    assert_eq!((n.messages, n.first_ns, n.last_ns), (1000, Some(2_500_000), Some(2_500_000_000)));
    assert!(n.gaps.is_empty() && n.repeated_or_late == 0);
    assert_eq!(n.schema, "hexad_msgs/msg/NavFrame");
    assert_eq!(info.channel("events").unwrap().messages, 1);
    // The coefficient update is stamped with the flight time of its watermark.
    assert_eq!(info.channel("coeff").unwrap().first_ns, Some(600 * 2_500_000));
    // Every channel exists, also those no frame came on.
    assert_eq!(info.channels.len(), icd::log_schema::STREAMS.len());
    assert_eq!(info.channel("control").unwrap().messages, 0);
    let navs = log.frames::<NavFrame>().unwrap();
    assert_eq!(navs, (0..1000).map(nav).collect::<Vec<_>>());
}

#[test]
fn gaps_and_repeats_of_a_sample_stream_are_found() {
    let dir = scratch("gaps");
    let path = dir.join("flight.mcap");
    let mut w = LogWriter::create(&path, &meta()).unwrap();
    for seq in [0, 1, 2, 5, 6, 6, 3, 7, 20] {
        w.write(&nav(seq)).unwrap();
    }
    w.finish().unwrap();
    let info = FlightLog::open(&path).unwrap().info();
    let n = info.channel("nav").unwrap();
    assert_eq!(n.gaps, [(3, 4), (8, 19)]);
    assert_eq!(n.repeated_or_late, 2);
    assert!(info.text(&path).contains("2 (14 samples missing) 3..=4 8..=19, 2 repeated or late"), "{}", info.text(&path));
}

#[test]
fn a_log_whose_writer_was_killed_is_read_up_to_its_last_flush() {
    // What a killed recorder leaves is the file as it stood after its last flush (a kill
    // runs no destructor): copied here at that moment, while the writer goes on.
    let dir = scratch("killed");
    let (path, killed) = (dir.join("flight.mcap"), dir.join("killed.mcap"));
    let mut w = LogWriter::create(&path, &meta()).unwrap();
    for seq in 0..300 {
        w.write(&nav(seq)).unwrap();
    }
    w.flush().unwrap();
    for seq in 300..310 {
        w.write(&nav(seq)).unwrap();
    }
    // Part of the next chunk reaches the file, as a kill mid-write would leave it.
    std::fs::copy(&path, &killed).unwrap();
    let mut bytes = std::fs::read(&killed).unwrap();
    bytes.extend_from_slice(&[0x06, 0xff, 0x00]);
    std::fs::write(&killed, bytes).unwrap();
    w.finish().unwrap();

    let log = FlightLog::open(&killed).unwrap();
    let info = log.info();
    assert!(!info.complete);
    assert_eq!(info.channel("nav").unwrap().messages, 300);
    assert!(info.stopped.is_some(), "a torn last record is said");
    assert_eq!(info.flight(), Some(meta()), "the metadata precedes the frames");
    assert_eq!(log.frames::<NavFrame>().unwrap().len(), 300);
    assert!(info.text(&killed).contains("NOT finished"));
}

#[test]
fn a_file_that_is_not_a_flight_log_is_refused_with_its_name() {
    let dir = scratch("bad");
    let path = dir.join("not.mcap");
    std::fs::write(&path, b"hello").unwrap();
    let e = FlightLog::open(&path).err().unwrap();
    assert!(e.0.contains("not.mcap") && e.0.contains("not an MCAP file"), "{e}");
}

#[test]
fn a_negative_zstd_level_reaches_zstd() {
    // The same frames at level 1 and at the log's fast level: if mcap-rs stopped passing
    // the level on as zstd's own (clamping it, or taking the u32 as a large positive
    // level), the two files would be equal in size or the fast one smaller.
    let dir = scratch("level");
    let mut sizes = Vec::new();
    for level in [1, writer::ZSTD_LEVEL] {
        let path = dir.join(&format!("level{level}.mcap"));
        let mut w = writer::LogWriter::create_at_level(&path, &meta(), level, &["/hexad"]).unwrap();
        for seq in 0..20_000 {
            let mut n = nav(seq);
            n.v_eci_mps = [(seq as f64 * 0.37).sin(), (seq as f64 * 1.1).cos(), seq as f64 / 7.0];
            w.write(&n).unwrap();
        }
        w.finish().unwrap();
        assert_eq!(FlightLog::open(&path).unwrap().frames::<NavFrame>().unwrap().len(), 20_000);
        sizes.push(std::fs::metadata(&path).unwrap().len());
    }
    assert!(sizes[1] > sizes[0], "level {} gave {} bytes, level 1 {}", writer::ZSTD_LEVEL, sizes[1], sizes[0]);
}
