//! `--record` in the graph: the flight log's tap started before any stage and finished with
//! the report (the tap itself is `log_tap.rs`).

use super::FlightError;
use crate::report::Report;
use std::path::Path;

/// `--record`: the flight log's tap on the run's streams (none without `--record`).
pub(super) fn start_tap(run: &icd::run::RunConfig, path: Option<&Path>) -> Result<Option<crate::log_tap::LogTap>, FlightError> {
    path.map(|p| crate::log_tap::LogTap::start(run, p)).transpose().map_err(FlightError::Recording)
}

/// Finishes the flight log with the report; a log that could not be written whole fails
/// the flight (unless something else did first).
pub(super) fn finish_tap(tap: Option<crate::log_tap::LogTap>, report: &Report, error: &mut Option<FlightError>) {
    let Some(tap) = tap else { return };
    let path = tap.path().to_path_buf();
    match tap.finish(crate::log_tap::attachments(report)) {
        Ok(counts) => tracing::info!(path = %path.display(), written = counts.written, repeats = counts.repeats, "flight log written"),
        Err(e) => {
            error.get_or_insert(FlightError::Recording(e));
        }
    }
}
