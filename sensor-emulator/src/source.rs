//! A log of recorded sensor outputs as the flight's samples (`[source] kind = "log"`, DESIGN
//! §11): a flight log's `/hexad/raw` (and its `/hexad/truth` when it covers the flight) or a
//! CSV of raw outputs ([`icd::source::CSV_HEADER`]).
//!
//! The samples are numbered from the log's first `seq`: sample k of the flight is the log's
//! `seq0 + k`, at flight time (k + 1)·dt. A repeated `seq` keeps its first row; rows out of
//! order are put back in order; a `seq` missing from the log is a gap, flown across by
//! holding the sample before it (the specific force and rate an INS would assume for a
//! dropped sample) and reported. All of that is counted, none of it is silent.

use icd::frames::{RawFrame, TruthFrame};
use icd::input::InputError;
use std::path::Path;

/// A run of flight samples the log has no row for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    /// The flight's first sample of the gap (held from the one before).
    pub first_seq: u64,
    pub samples: u64,
}

/// A log's samples, one per flight sample.
#[derive(Debug, Clone)]
pub struct LogSamples {
    pub raws: Vec<RawFrame>,
    /// Truth per flight sample, for the leading samples it covers (none for a held one).
    pub truths: Vec<TruthFrame>,
    pub gaps: Vec<Gap>,
    /// Rows whose `seq` an earlier row already had (the first kept).
    pub repeated: u64,
    /// Rows that came after a later `seq` (put back in order).
    pub reordered: u64,
    /// The log's `seq` of flight sample 0.
    pub first_log_seq: u64,
    pub dt_ns: u64,
}

impl LogSamples {
    /// Reads an MCAP flight log (by its magic) or else a CSV.
    pub fn load(path: &Path) -> Result<LogSamples, InputError> {
        let origin = path.display().to_string();
        let unreadable = |e: std::io::Error| InputError::new(&origin, "(file)", format!("cannot read the sensor log: {e}"));
        let mut magic = [0u8; 5];
        let n = std::io::Read::read(&mut std::fs::File::open(path).map_err(unreadable)?, &mut magic).map_err(unreadable)?;
        if magic[..n] == *b"\x89MCAP" {
            let log = flight_log::FlightLog::open(path).map_err(|e| InputError::new(&origin, "(file)", e.0))?;
            let raws = log.frames::<RawFrame>().map_err(|e| InputError::new(&origin, "/hexad/raw", e.0))?;
            let truths = log.frames::<TruthFrame>().map_err(|e| InputError::new(&origin, "/hexad/truth", e.0))?;
            let rows = raws.into_iter().enumerate().map(|(i, r)| (format!("/hexad/raw message {}", i + 1), r)).collect();
            LogSamples::from_rows(&origin, rows, truths)
        } else {
            let text = String::from_utf8(std::fs::read(path).map_err(unreadable)?)
                .map_err(|_| InputError::new(&origin, "(file)", "neither an MCAP flight log nor a UTF-8 CSV of raw outputs"))?;
            LogSamples::from_rows(&origin, parse_csv(&text, &origin)?, Vec::new())
        }
    }

    /// The samples of `rows` (each named for errors) in flight order.
    pub fn from_rows(origin: &str, mut rows: Vec<(String, RawFrame)>, truths: Vec<TruthFrame>) -> Result<LogSamples, InputError> {
        let Some((_, first)) = rows.first() else {
            return Err(InputError::new(origin, "/hexad/raw", "no sample in the log: want at least one raw output"));
        };
        let dt_ns = first.dt_ns;
        for (name, r) in &rows {
            if r.dt_ns != dt_ns {
                return Err(InputError::new(
                    origin,
                    format!("{name}.dt_ns"),
                    format!("{}: want one sample interval throughout, the first row's {dt_ns} ns", r.dt_ns),
                ));
            }
            if !icd::guard::DT_RANGE_NS.contains(&r.dt_ns) {
                return Err(InputError::new(
                    origin,
                    format!("{name}.dt_ns"),
                    format!("{}: want an interval in {:?} ns", r.dt_ns, icd::guard::DT_RANGE_NS),
                ));
            }
            if let Some(k) = r.accel_mps2.iter().chain(&r.gyro_rad).position(|x| !x.is_finite()) {
                let field = if k < icd::ACCELS { format!("a{}_mps2", k + 1) } else { format!("g{}_rad", k - icd::ACCELS + 1) };
                return Err(InputError::new(origin, format!("{name}.{field}"), "want a finite sensor output"));
            }
        }
        let reordered = rows.windows(2).filter(|w| w[1].1.seq < w[0].1.seq).count() as u64;
        rows.sort_by_key(|(_, r)| r.seq); // stable: of repeated seqs, the first row stays first
        let first_log_seq = rows[0].1.seq;
        let mut raws: Vec<RawFrame> = Vec::with_capacity(rows.len());
        let (mut gaps, mut repeated) = (Vec::new(), 0);
        let mut last_log_seq = None;
        for (_, r) in &rows {
            if last_log_seq == Some(r.seq) {
                repeated += 1;
                continue;
            }
            let slot = r.seq - first_log_seq;
            if let Some(held) = raws.last().copied().filter(|_| slot > raws.len() as u64) {
                gaps.push(Gap { first_seq: raws.len() as u64, samples: slot - raws.len() as u64 });
                while (raws.len() as u64) < slot {
                    let k = raws.len() as u64;
                    raws.push(RawFrame { seq: k, t_ns: (k + 1) * dt_ns, ..held });
                }
            }
            raws.push(RawFrame { seq: slot, t_ns: (slot + 1) * dt_ns, t_emit_ns: 0, ..*r });
            last_log_seq = Some(r.seq);
        }
        // Truth counts only while it has every sample in order, none of them held.
        let held = |k: u64| gaps.iter().any(|g| (g.first_seq..g.first_seq + g.samples).contains(&k));
        let mut truth_rows = truths;
        truth_rows.sort_by_key(|t| t.seq);
        truth_rows.dedup_by_key(|t| t.seq);
        let truths = truth_rows
            .into_iter()
            .enumerate()
            .take_while(|(k, t)| t.seq.checked_sub(first_log_seq) == Some(*k as u64) && !held(*k as u64) && *k < raws.len())
            .map(|(k, t)| TruthFrame { seq: k as u64, t_ns: (k as u64 + 1) * dt_ns, t_emit_ns: 0, ..t })
            .collect();
        Ok(LogSamples { raws, truths, gaps, repeated, reordered, first_log_seq, dt_ns })
    }

    /// Whether the log's truth covers the first `frames` samples.
    pub fn truth_covers(&self, frames: u64) -> bool {
        self.truths.len() as u64 >= frames && frames > 0
    }
}

/// The rows of a CSV of raw outputs: the header line, then one sample per line.
fn parse_csv(text: &str, origin: &str) -> Result<Vec<(String, RawFrame)>, InputError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    match lines.next() {
        Some((_, h)) if h.trim() == icd::source::CSV_HEADER => {}
        Some((n, h)) => {
            return Err(InputError::new(
                origin,
                format!("line {}", n + 1),
                format!("header {:?}: want {:?}", h.trim(), icd::source::CSV_HEADER),
            ));
        }
        None => return Err(InputError::new(origin, "line 1", format!("empty: want the header {:?}", icd::source::CSV_HEADER))),
    }
    let names: Vec<&str> = icd::source::CSV_HEADER.split(',').collect();
    let mut rows = Vec::new();
    for (n, line) in lines {
        let row = format!("line {}", n + 1);
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(InputError::new(
                origin,
                &row,
                format!("{} fields: want {} ({})", cells.len(), names.len(), icd::source::CSV_HEADER),
            ));
        }
        let int = |i: usize| {
            cells[i]
                .parse::<u64>()
                .map_err(|_| InputError::new(origin, format!("{row}.{}", names[i]), format!("{:?}: want a whole number ≥ 0", cells[i])))
        };
        let num = |i: usize| {
            cells[i]
                .parse::<f64>()
                .map_err(|_| InputError::new(origin, format!("{row}.{}", names[i]), format!("{:?}: want a decimal number", cells[i])))
        };
        let mut r = RawFrame { seq: int(0)?, t_ns: int(1)?, dt_ns: int(2)?, ..RawFrame::default() };
        for k in 0..icd::ACCELS {
            r.accel_mps2[k] = num(3 + k)?;
        }
        for k in 0..icd::GYROS {
            r.gyro_rad[k] = num(3 + icd::ACCELS + k)?;
        }
        rows.push((row, r));
    }
    Ok(rows)
}

/// One CSV row of a raw output (what [`LogSamples::load`] reads back bit for bit).
pub fn csv_row(r: &RawFrame) -> String {
    let mut s = format!("{},{},{}", r.seq, r.t_ns, r.dt_ns);
    for x in r.accel_mps2.iter().chain(&r.gyro_rad) {
        s += &format!(",{x:?}");
    }
    s
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn raw(seq: u64, a: f64) -> RawFrame {
        RawFrame { seq, t_ns: (seq + 1) * 2_500_000, dt_ns: 2_500_000, accel_mps2: [a; 6], gyro_rad: [a * 1e-3; 3], ..RawFrame::default() }
    }

    fn csv(rows: &[RawFrame]) -> String {
        let mut s = format!("{}\n", icd::source::CSV_HEADER);
        for r in rows {
            s += &csv_row(r);
            s.push('\n');
        }
        s
    }

    #[test]
    fn a_csv_reads_back_bit_for_bit() {
        let rows: Vec<RawFrame> = (0..5).map(|k| raw(k, 9.80665 + k as f64 * 1.234_567_890_123e-7)).collect();
        let got = LogSamples::from_rows("x.csv", parse_csv(&csv(&rows), "x.csv").unwrap(), Vec::new()).unwrap();
        assert_eq!(got.raws, rows);
        assert!(got.gaps.is_empty() && got.repeated == 0 && got.reordered == 0 && got.truths.is_empty());
    }

    /// A missing seq is held from the sample before (seq and time of its own slot), a
    /// repeated one dropped, one out of order put back; each counted.
    #[test]
    fn gaps_are_held_repeats_dropped_and_order_restored_each_counted() {
        let rows = [raw(10, 1.0), raw(12, 3.0), raw(11, 2.0), raw(11, 9.0), raw(15, 6.0)];
        let got = LogSamples::from_rows("x.csv", parse_csv(&csv(&rows), "x.csv").unwrap(), Vec::new()).unwrap();
        let a: Vec<f64> = got.raws.iter().map(|r| r.accel_mps2[0]).collect();
        assert_eq!(a, [1.0, 2.0, 3.0, 3.0, 3.0, 6.0]);
        assert_eq!(got.raws.iter().map(|r| r.seq).collect::<Vec<_>>(), [0, 1, 2, 3, 4, 5]);
        assert_eq!(got.raws[4].t_ns, 5 * 2_500_000);
        assert_eq!(got.gaps, [Gap { first_seq: 3, samples: 2 }]);
        assert_eq!((got.repeated, got.reordered, got.first_log_seq), (1, 1, 10));
        // Every sample at its own slot's time, and none marked as emitted.
        for (k, r) in got.raws.iter().enumerate() {
            assert_eq!((r.t_ns, r.t_emit_ns), ((k as u64 + 1) * 2_500_000, 0), "sample {k}");
        }
        // A repeat in order is a repeat only, not a reordering.
        let rows = [raw(0, 1.0), raw(1, 2.0), raw(1, 2.5), raw(2, 3.0)];
        let got = LogSamples::from_rows("x.csv", parse_csv(&csv(&rows), "x.csv").unwrap(), Vec::new()).unwrap();
        assert_eq!((got.repeated, got.reordered, got.raws.len()), (1, 0, 3));
    }

    #[test]
    fn truth_counts_only_while_it_covers_every_sample() {
        let t = |seq| TruthFrame { seq, ..TruthFrame::default() };
        let rows: Vec<_> = [0, 1, 2, 4].iter().map(|&k| (format!("m{k}"), raw(k, 1.0))).collect();
        let got = LogSamples::from_rows("f.mcap", rows, vec![t(0), t(1), t(2), t(3), t(4)]).unwrap();
        // Sample 3 is held (no raw): truth stops before it.
        assert_eq!(got.truths.len(), 3);
        assert!(got.truth_covers(3) && !got.truth_covers(4));
        assert!(!got.truth_covers(0), "no flight, nothing covered");
        // A log whose seq starts at 20: its truth renumbered and timed as the flight's
        // samples, never marked as emitted.
        let t = |seq| TruthFrame { seq, t_ns: 1, t_emit_ns: 9, mass_kg: seq as f64, ..TruthFrame::default() };
        let rows: Vec<_> = [20, 21].iter().map(|&k| (format!("m{k}"), RawFrame { t_emit_ns: 7, ..raw(k, 1.0) })).collect();
        let got = LogSamples::from_rows("f.mcap", rows, vec![t(20), t(21)]).unwrap();
        let seen: Vec<_> = got.truths.iter().map(|t| (t.seq, t.t_ns, t.t_emit_ns, t.mass_kg)).collect();
        assert_eq!(seen, [(0, 2_500_000, 0, 20.0), (1, 5_000_000, 0, 21.0)]);
        assert!(got.raws.iter().all(|r| r.t_emit_ns == 0));
    }

    #[test]
    fn every_bad_row_names_its_line_and_field() {
        let err = |text: &str| parse_csv(text, "x.csv").and_then(|r| LogSamples::from_rows("x.csv", r, Vec::new())).unwrap_err();
        let h = icd::source::CSV_HEADER;
        assert_eq!(err("seq,t\n1,2\n").field, "line 1");
        assert_eq!(err(&format!("{h}\n1,2,3\n")).field, "line 2");
        // The row's seq, time and interval must each be a whole number: the time too, though
        // the flight times each sample by its slot (seq and interval), not by it.
        assert_eq!(err(&format!("{h}\n-1,1,2500000,1,1,1,1,1,1,0,0,0\n")).field, "line 2.seq");
        assert_eq!(err(&format!("{h}\n0,1.5,2500000,1,1,1,1,1,1,0,0,0\n")).field, "line 2.t_ns");
        assert_eq!(err(&format!("{h}\n0,1,x,1,1,1,1,1,1,0,0,0\n")).field, "line 2.dt_ns");
        let e = err(&format!("{h}\n0,1,2500000,1,1,1,x,1,1,0,0,0\n"));
        assert_eq!(e.field, "line 2.a4_mps2");
        let e = err(&format!("{h}\n0,1,2500000,1,1,1,1,1,1,0,0,NaN\n"));
        assert_eq!(e.field, "line 2.g3_rad");
        assert_eq!(err(&format!("{h}\n0,1,2500000,1,1,1,1,1,1,inf,0,0\n")).field, "line 2.g1_rad");
        assert_eq!(err(&format!("{h}\n0,1,2500000,1,1,1,1,1,NaN,0,0,0\n")).field, "line 2.a6_mps2");
        let e = err(&format!("{h}\n0,1,2500000,1,1,1,1,1,1,0,0,0\n\n1,2,2000000,1,1,1,1,1,1,0,0,0\n"));
        assert_eq!(e.field, "line 4.dt_ns");
        assert!(err(&format!("{h}\n")).message.contains("no sample"));
    }

    /// A scratch folder of this test process, removed when dropped (even when a test fails,
    /// so a failing or mutated run leaves nothing in /tmp).
    pub(crate) struct Scratch(pub(crate) std::path::PathBuf);
    impl Scratch {
        pub(crate) fn new(tag: &str) -> Scratch {
            let d = std::env::temp_dir().join(format!("hexad-se-{tag}-{}", std::process::id()));
            std::fs::create_dir_all(&d).unwrap();
            Scratch(d)
        }
    }
    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// A file is read as MCAP by its magic (raw and truth frames from their channels), as
    /// CSV otherwise; what is neither, or not there, is refused naming the file.
    #[test]
    fn a_log_file_is_read_as_mcap_or_csv_by_its_content() {
        let dir = Scratch::new("load");
        let rows: Vec<RawFrame> = (0..4).map(|k| raw(k, 1.0 + k as f64)).collect();
        let csv_path = dir.0.join("raw.csv");
        std::fs::write(&csv_path, csv(&rows)).unwrap();
        let got = LogSamples::load(&csv_path).unwrap();
        assert_eq!((got.raws, got.truths.len(), got.dt_ns), (rows.clone(), 0, 2_500_000));

        let mcap_path = dir.0.join("flight.mcap");
        let meta = flight_log::FlightMeta {
            scenario: "s".into(),
            seed: 1,
            version: "t".into(),
            run_id: "r".into(),
            rate_hz: 400,
            dt_ns: 2_500_000,
            pace: "fast".into(),
        };
        let mut w = flight_log::LogWriter::create(&mcap_path, &meta).unwrap();
        for r in &rows {
            w.write(r).unwrap();
            w.write(&TruthFrame { seq: r.seq, t_ns: r.t_ns, mass_kg: 7.0, ..TruthFrame::default() }).unwrap();
        }
        w.finish().unwrap();
        let got = LogSamples::load(&mcap_path).unwrap();
        assert_eq!(got.raws, rows);
        assert_eq!(got.truths.iter().map(|t| (t.seq, t.mass_kg)).collect::<Vec<_>>(), [(0, 7.0), (1, 7.0), (2, 7.0), (3, 7.0)]);
        assert!(got.truth_covers(4) && !got.truth_covers(5));

        let binary = dir.0.join("binary.log");
        std::fs::write(&binary, [0xff, 0xfe, 0x00]).unwrap();
        let e = LogSamples::load(&binary).unwrap_err();
        assert_eq!((e.field.as_str(), e.file.ends_with("binary.log")), ("(file)", true), "{e}");
        let e = LogSamples::load(&dir.0.join("nowhere.csv")).unwrap_err();
        assert!(e.message.contains("cannot read") && e.file.ends_with("nowhere.csv"), "{e}");
    }
}
