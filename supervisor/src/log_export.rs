//! `supervisor log csv`: a flight log's raw sensor outputs as the CSV a log source reads
//! (DESIGN §11), for tools that take CSV, and to hand-edit a recorded flight (cut rows, add
//! noise) before feeding it back.

use icd::frames::RawFrame;
use std::io::Write;
use std::path::Path;

/// Writes `/hexad/raw` of `log_path` as CSV to `out` (stdout when `None`).
pub fn raw_csv(log_path: &Path, out: Option<&Path>) -> Result<(), String> {
    let log = flight_log::FlightLog::open(log_path).map_err(|e| e.0)?;
    let raws = log.frames::<RawFrame>().map_err(|e| e.0)?;
    if raws.is_empty() {
        return Err(format!("{}: /hexad/raw: no sample in the log", log_path.display()));
    }
    let mut sink: Box<dyn Write> = match out {
        Some(p) => Box::new(std::fs::File::create(p).map_err(|e| format!("{}: {e}", p.display()))?),
        None => Box::new(std::io::stdout().lock()),
    };
    let mut w = std::io::BufWriter::new(&mut sink);
    let failed = |e: std::io::Error| format!("{}: {e}", out.map_or_else(|| "stdout".to_string(), |p| p.display().to_string()));
    writeln!(w, "{}", icd::source::CSV_HEADER).map_err(failed)?;
    for r in &raws {
        writeln!(w, "{}", sensor_emulator::source::csv_row(r)).map_err(failed)?;
    }
    w.flush().map_err(failed)
}
