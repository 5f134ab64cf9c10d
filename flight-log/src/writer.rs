//! Writing a flight log: one channel per stream, zstd chunks, every index and the
//! statistics in the summary.

use crate::{CDR_HEADER, FlightMeta};
use icd::log_schema::{self, LogFrame};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// At most this much of a flight (in wall time) is lost when the recorder is killed: a
/// chunk is closed and written out at least this often (MCAP readers read a file without
/// its summary up to its last whole chunk).
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// Uncompressed size at which a chunk is closed (MCAP's default; a viewer reads a chunk
/// whole to show one message of it).
const CHUNK_BYTES: u64 = 1 << 20;

/// zstd's level for the chunks: one of its fast (negative) levels. A 400-Hz flight writes
/// 2.4 M messages of mostly noisy doubles; measured on the 1200-s GTO flight, level 1 made
/// the recording 3.2 × the flight's wall time in fast pace, level −5 2.5 ×, for a file
/// 19 % larger (BENCHMARKS.md).
pub const ZSTD_LEVEL: i32 = -5;

/// mcap-rs takes the level as a `u32` and hands zstd `level as i32`: a negative level goes
/// through as its two's complement (`a_negative_zstd_level_reaches_zstd` checks that it
/// still does).
pub(crate) fn zstd_level_arg(level: i32) -> u32 {
    level as u32
}

/// A flight log being written.
pub struct LogWriter {
    mcap: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    /// Channel id of each stream, in [`log_schema::STREAMS`] order, under each prefix.
    channels: Vec<[u16; log_schema::STREAMS.len()]>,
    dt_ns: u64,
    last_flush: Instant,
    /// Scratch for a message: the CDR header and the frame.
    message: Vec<u8>,
    written: u64,
}

/// A write that failed, with the file.
#[derive(Debug)]
pub struct LogError(pub String);

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for LogError {}

fn in_file(path: &Path) -> impl Fn(mcap::McapError) -> LogError + '_ {
    move |e| LogError(format!("{}: {e}", path.display()))
}

fn channel_of<T: LogFrame>() -> usize {
    log_schema::STREAMS.iter().position(|s| *s == T::STREAM).expect("every LogFrame is a stream of the log")
}

impl LogWriter {
    /// Creates `path` with every channel and the flight's metadata.
    pub fn create(path: &Path, meta: &FlightMeta) -> Result<LogWriter, LogError> {
        LogWriter::create_at_level(path, meta, ZSTD_LEVEL, &["/hexad"])
    }

    /// A log with every channel under each of `prefixes` (`/hexad`, and `/replay` for a
    /// replay's log beside the recorded streams): [`LogWriter::write_under`] names one.
    pub fn create_with_prefixes(path: &Path, meta: &FlightMeta, prefixes: &[&str]) -> Result<LogWriter, LogError> {
        LogWriter::create_at_level(path, meta, ZSTD_LEVEL, prefixes)
    }

    pub(crate) fn create_at_level(path: &Path, meta: &FlightMeta, zstd_level: i32, prefixes: &[&str]) -> Result<LogWriter, LogError> {
        let file = File::create(path).map_err(|e| LogError(format!("{}: {e}", path.display())))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(zstd_level_arg(zstd_level))
            // On the recorder's own thread: zstd's worker threads would run beside the graph.
            .compression_threads(0)
            .chunk_size(Some(CHUNK_BYTES))
            .profile("ros2")
            .library(format!("hexad {} (mcap-rs)", env!("CARGO_PKG_VERSION")));
        let mut mcap = options.create(BufWriter::with_capacity(1 << 20, file)).map_err(in_file(path))?;
        let mut channels = vec![[0u16; log_schema::STREAMS.len()]; prefixes.len()];
        for (under, prefix) in channels.iter_mut().zip(prefixes) {
            macro_rules! add {
                ($($t:ty),*) => { $({
                    let schema = mcap.add_schema(<$t>::SCHEMA_NAME, "ros2msg", <$t>::msg_text().as_bytes()).map_err(in_file(path))?;
                    let topic = format!("{prefix}/{}", <$t>::STREAM);
                    under[channel_of::<$t>()] = mcap.add_channel(schema, &topic, "cdr", &BTreeMap::new()).map_err(in_file(path))?;
                })* };
            }
            use icd::frames::*;
            add!(RawFrame, TruthFrame, CompFrame, EstFrame, NavFrame, CoeffUpdate, EventFrame, Heartbeat, ControlFrame);
        }
        mcap.write_metadata(&mcap::records::Metadata { name: "flight".into(), metadata: meta.to_map() }).map_err(in_file(path))?;
        Ok(LogWriter {
            mcap,
            path: path.to_path_buf(),
            channels,
            dt_ns: meta.dt_ns,
            last_flush: Instant::now(),
            message: Vec::with_capacity(512),
            written: 0,
        })
    }

    /// Writes one frame on its stream's channel.
    pub fn write<T: LogFrame>(&mut self, frame: &T) -> Result<(), LogError> {
        self.write_under(0, frame)
    }

    /// Writes one frame on its stream's channel under the `prefix`-th prefix of the log.
    pub fn write_under<T: LogFrame>(&mut self, prefix: usize, frame: &T) -> Result<(), LogError> {
        self.message.clear();
        self.message.extend_from_slice(&CDR_HEADER);
        self.message.extend_from_slice(frame.bytes());
        let t_ns = frame.log_time_ns(self.dt_ns);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[prefix][channel_of::<T>()],
            // MCAP's sequence is 32 bits: 4.3e9 samples, 124 days at 400 Hz.
            sequence: frame.log_sequence() as u32,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.mcap.write_to_known_channel(&header, &self.message).map_err(in_file(&self.path))?;
        self.written += 1;
        Ok(())
    }

    /// Closes the chunk and writes it out if the last was [`FLUSH_EVERY`] ago.
    pub fn flush_if_due(&mut self) -> Result<(), LogError> {
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the chunk and writes everything out to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.last_flush = Instant::now();
        self.mcap.flush().map_err(in_file(&self.path))
    }

    /// Messages written so far.
    pub fn written(&self) -> u64 {
        self.written
    }

    /// Adds a file of the flight (the scenario, the ground calibration, the report).
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<(), LogError> {
        let attachment = mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: std::borrow::Cow::Borrowed(data),
        };
        self.mcap.attach(&attachment).map_err(in_file(&self.path))
    }

    /// Writes the summary (schemas, channels, statistics, chunk, attachment and metadata
    /// indexes) and the footer.
    pub fn finish(mut self) -> Result<u64, LogError> {
        self.mcap.finish().map_err(in_file(&self.path))?;
        Ok(self.written)
    }
}
