//! Reading a flight log back: what is in it (`supervisor log info`) and the frames of a
//! stream, in order (replay, a log source). A file whose writer was killed has no
//! summary: it is read up to its last whole chunk, and says so.

use crate::{CDR_HEADER, FlightMeta};
use icd::log_schema::{self, LogFrame};
use std::collections::BTreeMap;
use std::path::Path;

/// One channel of a log as read message by message.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelInfo {
    pub topic: String,
    pub schema: String,
    pub messages: u64,
    /// Flight time of the first and the last message (ns).
    pub first_ns: Option<u64>,
    pub last_ns: Option<u64>,
    /// Sample streams only: the samples missing between the first and the last seen
    /// (`from..=to` each), and the messages whose sequence was not after the last.
    pub gaps: Vec<(u64, u64)>,
    pub repeated_or_late: u64,
}

/// What a log holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogInfo {
    pub bytes: u64,
    pub channels: Vec<ChannelInfo>,
    /// The writer finished it (summary and footer present); false: read up to where it
    /// stops, see `stopped`.
    pub complete: bool,
    /// Why reading stopped before the end of the data (a killed writer's last chunk).
    pub stopped: Option<String>,
    pub metadata: BTreeMap<String, String>,
    pub attachments: Vec<(String, u64)>,
}

impl LogInfo {
    pub fn channel(&self, stream: &str) -> Option<&ChannelInfo> {
        let topic = format!("/hexad/{stream}");
        self.channels.iter().find(|c| c.topic == topic)
    }

    /// The flight's metadata as the recorder wrote it.
    pub fn flight(&self) -> Option<FlightMeta> {
        FlightMeta::from_map(&self.metadata)
    }

    /// The text `supervisor log info` prints.
    pub fn text(&self, path: &Path) -> String {
        let mut s = format!("{}: {} bytes, {}\n", path.display(), self.bytes, if self.complete { "complete" } else { "NOT finished" });
        if let Some(why) = &self.stopped {
            s += &format!("  read up to where it stops: {why}\n");
        }
        for (k, v) in &self.metadata {
            s += &format!("  {k}: {v}\n");
        }
        s += &format!("  {:<18} {:<32} {:>9} {:>12} {:>12}  gaps\n", "channel", "schema", "messages", "first (s)", "last (s)");
        for c in &self.channels {
            let t = |ns: Option<u64>| ns.map_or("-".to_string(), |n| format!("{:.4}", n as f64 * 1e-9));
            let gaps = if log_schema::SAMPLE_STREAMS.iter().any(|s| c.topic == format!("/hexad/{s}")) {
                let missing: u64 = c.gaps.iter().map(|(a, b)| b - a + 1).sum();
                let mut g = format!("{} ({missing} samples missing)", c.gaps.len());
                for (a, b) in c.gaps.iter().take(3) {
                    g += &format!(" {a}..={b}");
                }
                if c.repeated_or_late > 0 {
                    g += &format!(", {} repeated or late", c.repeated_or_late);
                }
                g
            } else {
                "-".to_string()
            };
            s += &format!("  {:<18} {:<32} {:>9} {:>12} {:>12}  {gaps}\n", c.topic, c.schema, c.messages, t(c.first_ns), t(c.last_ns));
        }
        for (name, len) in &self.attachments {
            s += &format!("  attachment {name}: {len} bytes\n");
        }
        s
    }
}

/// The frame streams of a log (heartbeats and commands left out).
#[derive(Debug, Clone, Default)]
pub struct Streams {
    pub raw: Vec<icd::frames::RawFrame>,
    pub truth: Vec<icd::frames::TruthFrame>,
    pub comp: Vec<icd::frames::CompFrame>,
    pub est: Vec<icd::frames::EstFrame>,
    pub nav: Vec<icd::frames::NavFrame>,
    pub coeff: Vec<icd::frames::CoeffUpdate>,
    pub events: Vec<icd::frames::EventFrame>,
}

/// A log that cannot be read at all (not MCAP, not ours).
#[derive(Debug, Clone, PartialEq)]
pub struct ReadError(pub String);

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ReadError {}

/// A whole log in memory.
pub struct FlightLog {
    bytes: Vec<u8>,
    path: std::path::PathBuf,
}

impl FlightLog {
    pub fn open(path: &Path) -> Result<FlightLog, ReadError> {
        let bytes = std::fs::read(path).map_err(|e| ReadError(format!("{}: {e}", path.display())))?;
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(ReadError(format!("{}: not an MCAP file (no MCAP magic at its start)", path.display())));
        }
        Ok(FlightLog { bytes, path: path.to_path_buf() })
    }

    fn summary(&self) -> Option<mcap::Summary> {
        mcap::Summary::read(&self.bytes).ok().flatten()
    }

    /// Every message in file order, until the data ends or stops being readable: the
    /// callback gets the topic, schema name, header and message bytes.
    fn each_message(&self, mut on: impl FnMut(&str, &str, u32, u64, &[u8])) -> Option<String> {
        let stream = match mcap::MessageStream::new_with_options(&self.bytes, mcap::read::Options::IgnoreEndMagic.into()) {
            Ok(s) => s,
            Err(e) => return Some(e.to_string()),
        };
        for message in stream {
            match message {
                Ok(m) => {
                    let schema = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
                    on(&m.channel.topic, schema, m.sequence, m.log_time, &m.data);
                }
                Err(e) => return Some(e.to_string()),
            }
        }
        None
    }

    /// What the log holds, read message by message.
    pub fn info(&self) -> LogInfo {
        let summary = self.summary();
        let mut channels: BTreeMap<String, ChannelInfo> = BTreeMap::new();
        let mut next_seq: BTreeMap<String, u64> = BTreeMap::new();
        let stopped = self.each_message(|topic, schema, seq, t_ns, _| {
            let c = channels.entry(topic.to_string()).or_insert_with(|| ChannelInfo {
                topic: topic.to_string(),
                schema: schema.to_string(),
                ..ChannelInfo::default()
            });
            c.messages += 1;
            c.first_ns.get_or_insert(t_ns);
            c.last_ns = Some(t_ns);
            if log_schema::SAMPLE_STREAMS.iter().any(|s| topic == format!("/hexad/{s}")) {
                let seq = u64::from(seq);
                match next_seq.get(topic).copied() {
                    Some(next) if seq < next => c.repeated_or_late += 1,
                    Some(next) => {
                        if seq > next {
                            c.gaps.push((next, seq - 1));
                        }
                        next_seq.insert(topic.to_string(), seq + 1);
                    }
                    None => {
                        next_seq.insert(topic.to_string(), seq + 1);
                    }
                }
            }
        });
        let (mut metadata, mut attachments) = (BTreeMap::new(), Vec::new());
        // Every channel, also one no message came on: from the summary, or (a file not
        // finished) from the records themselves, as are the metadata and attachments.
        let mut declared: Vec<(String, String)> = Vec::new();
        if let Some(s) = &summary {
            for index in &s.metadata_indexes {
                if let Ok(m) = mcap::read::metadata(&self.bytes, index) {
                    metadata.extend(m.metadata);
                }
            }
            attachments = s.attachment_indexes.iter().map(|a| (a.name.clone(), a.data_size)).collect();
            for c in s.channels.values() {
                declared.push((c.topic.clone(), c.schema.as_ref().map_or(String::new(), |s| s.name.clone())));
            }
        } else if let Ok(records) = mcap::read::ChunkFlattener::new_with_options(&self.bytes, mcap::read::Options::IgnoreEndMagic.into()) {
            let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
            for record in records {
                match record {
                    Ok(mcap::records::Record::Schema { header, .. }) => {
                        schemas.insert(header.id, header.name);
                    }
                    Ok(mcap::records::Record::Channel(c)) => {
                        declared.push((c.topic, schemas.get(&c.schema_id).cloned().unwrap_or_default()));
                    }
                    Ok(mcap::records::Record::Metadata(m)) => metadata.extend(m.metadata),
                    Ok(mcap::records::Record::Attachment { header, data, .. }) => attachments.push((header.name, data.len() as u64)),
                    Ok(_) => {}
                    Err(_) => break,
                }
            }
        }
        for (topic, schema) in declared {
            channels.entry(topic.clone()).or_insert(ChannelInfo { topic, schema, ..ChannelInfo::default() });
        }
        // Channels in the order of the design, then any other.
        let mut ordered: Vec<ChannelInfo> = Vec::new();
        for s in log_schema::STREAMS {
            if let Some(c) = channels.remove(&format!("/hexad/{s}")) {
                ordered.push(c);
            }
        }
        ordered.extend(channels.into_values());
        LogInfo {
            bytes: self.bytes.len() as u64,
            channels: ordered,
            complete: summary.is_some(),
            stopped: if summary.is_some() { None } else { stopped },
            metadata,
            attachments,
        }
    }

    /// Every frame of `T`'s stream in file order (the order it was recorded in). A message
    /// that is not a whole CDR frame of `T` is an error naming it.
    pub fn frames<T: LogFrame>(&self) -> Result<Vec<T>, ReadError> {
        let topic = log_schema::topic::<T>();
        let mut out = Vec::new();
        let mut bad: Option<String> = None;
        let stopped = self.each_message(|t, schema, seq, _, data| {
            if t != topic || bad.is_some() {
                return;
            }
            if schema != T::SCHEMA_NAME {
                bad = Some(format!("{topic} has schema {schema}, want {}", T::SCHEMA_NAME));
                return;
            }
            match data.strip_prefix(&CDR_HEADER[..]).and_then(T::from_bytes) {
                Some(f) => out.push(f),
                None => bad = Some(format!("{topic} message {seq}: {} bytes, not a CDR {}", data.len(), T::SCHEMA_NAME)),
            }
        });
        if let Some(b) = bad {
            return Err(ReadError(format!("{}: {b}", self.path.display())));
        }
        if let Some(why) = stopped.filter(|_| self.summary().is_some()) {
            return Err(ReadError(format!("{}: {why}", self.path.display())));
        }
        Ok(out)
    }

    /// The frames of every sample stream, the corrections and the events, in one pass over
    /// the file (each in its recorded order).
    pub fn streams(&self) -> Result<Streams, ReadError> {
        let mut out = Streams::default();
        let mut bad: Option<String> = None;
        let stopped = self.each_message(|topic, _, seq, _, data| {
            if bad.is_some() {
                return;
            }
            let Some(frame) = data.strip_prefix(&CDR_HEADER[..]) else {
                bad = Some(format!("{topic} message {seq}: no CDR little-endian header"));
                return;
            };
            fn push<T: LogFrame>(v: &mut Vec<T>, bytes: &[u8], topic: &str, seq: u32, bad: &mut Option<String>) {
                match T::from_bytes(bytes) {
                    Some(f) => v.push(f),
                    None => *bad = Some(format!("{topic} message {seq}: {} bytes, not a CDR {}", bytes.len(), T::SCHEMA_NAME)),
                }
            }
            match topic.strip_prefix("/hexad/") {
                Some("raw") => push(&mut out.raw, frame, topic, seq, &mut bad),
                Some("truth") => push(&mut out.truth, frame, topic, seq, &mut bad),
                Some("comp") => push(&mut out.comp, frame, topic, seq, &mut bad),
                Some("est") => push(&mut out.est, frame, topic, seq, &mut bad),
                Some("nav") => push(&mut out.nav, frame, topic, seq, &mut bad),
                Some("coeff") => push(&mut out.coeff, frame, topic, seq, &mut bad),
                Some("events") => push(&mut out.events, frame, topic, seq, &mut bad),
                _ => {}
            }
        });
        if let Some(b) = bad {
            return Err(ReadError(format!("{}: {b}", self.path.display())));
        }
        if let Some(why) = stopped.filter(|_| self.summary().is_some()) {
            return Err(ReadError(format!("{}: {why}", self.path.display())));
        }
        Ok(out)
    }

    /// An attachment's bytes by name (from the summary's index, or, in a log whose writer
    /// was killed, found among the records).
    pub fn attachment(&self, name: &str) -> Option<Vec<u8>> {
        if let Some(summary) = self.summary() {
            let index = summary.attachment_indexes.iter().find(|a| a.name == name)?;
            return mcap::read::attachment(&self.bytes, index).ok().map(|a| a.data.into_owned());
        }
        let records = mcap::read::LinearReader::new_with_options(&self.bytes, mcap::read::Options::IgnoreEndMagic.into()).ok()?;
        records.map_while(Result::ok).find_map(|r| match r {
            mcap::records::Record::Attachment { header, data, .. } if header.name == name => Some(data.into_owned()),
            _ => None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}
