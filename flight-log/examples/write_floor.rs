//! What writing a recorded flight's messages costs at best (BENCHMARKS.md, issue 15 point
//! 2): the messages of FLIGHT.mcap, read into memory first, written again (1) as the
//! recorder writes them (mcap-rs, zstd chunks at the recorder's level), (2) by mcap-rs with
//! no compression, and (3, 4) framed by hand into 1-MiB chunks each compressed by one
//! zstd call (at the recorder's level and at −20): the part of the writer's time that
//! mcap-rs's streaming compression adds, and the floor zstd itself sets on this data.
//! `cargo run --release -p flight-log --example write_floor -- FLIGHT.mcap [SCRATCH_DIR]`
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

struct Message {
    channel: u16,
    sequence: u32,
    log_time: u64,
    data: Vec<u8>,
}

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: write_floor FLIGHT.mcap [SCRATCH_DIR]");
        std::process::exit(2);
    };
    let scratch = args.next().unwrap_or_else(|| std::env::temp_dir().display().to_string());
    let out = Path::new(&scratch).join("hexad-write-floor.mcap");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut channels = std::collections::BTreeMap::new();
    let mut messages = Vec::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a readable message");
        channels.entry(m.channel.id).or_insert_with(|| m.channel.clone());
        messages.push(Message { channel: m.channel.id, sequence: m.sequence, log_time: m.log_time, data: m.data.to_vec() });
    }
    drop(bytes);
    let payload: usize = messages.iter().map(|m| m.data.len()).sum();
    println!("{} messages, {payload} bytes of payload", messages.len());
    for (label, compression) in
        [("mcap-rs, zstd at the recorder's level", Some(mcap::Compression::Zstd)), ("mcap-rs, no compression", None)]
    {
        let started = Instant::now();
        let file = BufWriter::with_capacity(1 << 20, std::fs::File::create(&out).unwrap());
        let mut w = mcap::WriteOptions::new()
            .compression(compression)
            .compression_level(flight_log::ZSTD_LEVEL as u32)
            .compression_threads(0)
            .chunk_size(Some(1 << 20))
            .profile("ros2")
            .create(file)
            .unwrap();
        let mut ids = std::collections::BTreeMap::new();
        for (id, c) in &channels {
            let s = c.schema.as_ref().expect("a schema");
            let schema = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
            ids.insert(*id, w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata).unwrap());
        }
        for m in &messages {
            let header = mcap::records::MessageHeader {
                channel_id: ids[&m.channel],
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.log_time,
            };
            w.write_to_known_channel(&header, &m.data).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        println!("{label}: {:.2} s, {} bytes", started.elapsed().as_secs_f64(), std::fs::metadata(&out).unwrap().len());
    }
    for level in [flight_log::ZSTD_LEVEL, -20] {
        // A message record as MCAP lays it out (opcode, length, channel, sequence, two
        // times, data), a chunk's worth at a time, compressed by one call.
        let started = Instant::now();
        let mut file = BufWriter::with_capacity(1 << 20, std::fs::File::create(&out).unwrap());
        let mut zstd = zstd::bulk::Compressor::new(level).unwrap();
        let mut chunk = Vec::with_capacity(2 << 20);
        let mut written = 0;
        let mut flush = |chunk: &mut Vec<u8>| {
            let c = zstd.compress(chunk).unwrap();
            written += c.len();
            file.write_all(&c).unwrap();
            chunk.clear();
        };
        for m in &messages {
            chunk.push(0x05);
            chunk.extend_from_slice(&((22 + m.data.len()) as u64).to_le_bytes());
            chunk.extend_from_slice(&m.channel.to_le_bytes());
            chunk.extend_from_slice(&m.sequence.to_le_bytes());
            chunk.extend_from_slice(&m.log_time.to_le_bytes());
            chunk.extend_from_slice(&m.log_time.to_le_bytes());
            chunk.extend_from_slice(&m.data);
            if chunk.len() >= 1 << 20 {
                flush(&mut chunk);
            }
        }
        flush(&mut chunk);
        println!("by hand, one zstd call per 1-MiB chunk at level {level}: {:.2} s, {written} bytes", started.elapsed().as_secs_f64());
    }
    let _ = std::fs::remove_file(&out);
}
