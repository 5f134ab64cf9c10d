//! The flight log (DESIGN §11): every stream of a flight in one MCAP file, which
//! Foxglove, Lichtblick and PlotJuggler open with no plugin, and which the project reads
//! back to replay a flight or to fly a recorded one again.
//!
//! * One channel per stream, `/hexad/<stream>`, schema encoding `ros2msg` with the text
//!   generated from the frame structs ([`icd::log_schema`]), message encoding `cdr`: the
//!   4-byte CDR header, then the frame's own bytes.
//! * `sequence` is the frame's seq, `log_time` = `publish_time` its flight time.
//! * zstd chunks, message and chunk indexes, statistics, metadata (scenario, seed,
//!   version, run id) and attachments (scenario, ground calibration, report).
//!
//! This crate only writes and reads files; what taps the streams of a running graph is
//! the supervisor's (`supervisor/src/log_tap.rs`).

pub mod reader;
pub mod writer;

pub use reader::{ChannelInfo, FlightLog, LogInfo, ReadError, Streams};
pub use writer::{FLUSH_EVERY, LogError, LogWriter, ZSTD_LEVEL};

use std::collections::BTreeMap;

/// The encapsulation header of a little-endian plain CDR (XCDR1) message, as ROS 2
/// writes it: representation 0x0001 (CDR_LE), options 0.
pub const CDR_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The metadata record `flight` of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightMeta {
    pub scenario: String,
    pub seed: u64,
    pub version: String,
    pub run_id: String,
    pub rate_hz: u32,
    /// The sample period (ns): the flight time of frames that count samples.
    pub dt_ns: u64,
    pub pace: String,
}

impl FlightMeta {
    pub fn to_map(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            ("scenario".to_string(), self.scenario.clone()),
            ("seed".to_string(), self.seed.to_string()),
            ("version".to_string(), self.version.clone()),
            ("run_id".to_string(), self.run_id.clone()),
            ("rate_hz".to_string(), self.rate_hz.to_string()),
            ("dt_ns".to_string(), self.dt_ns.to_string()),
            ("pace".to_string(), self.pace.clone()),
        ])
    }

    pub fn from_map(m: &BTreeMap<String, String>) -> Option<FlightMeta> {
        Some(FlightMeta {
            scenario: m.get("scenario")?.clone(),
            seed: m.get("seed")?.parse().ok()?,
            version: m.get("version")?.clone(),
            run_id: m.get("run_id")?.clone(),
            rate_hz: m.get("rate_hz")?.parse().ok()?,
            dt_ns: m.get("dt_ns")?.parse().ok()?,
            pace: m.get("pace")?.clone(),
        })
    }
}

#[cfg(test)]
mod tests;
