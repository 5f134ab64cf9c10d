//! How fast the flight log is written alone: a 1200-s, 400-Hz flight's five sample
//! streams (2.4 M messages) into one file. `cargo run --release -p flight-log --example
//! write_speed -- /tmp/x.mcap`
use flight_log::{FlightMeta, LogWriter};
use icd::frames::*;
fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "/tmp/hexad-write-speed.mcap".into());
    let meta = FlightMeta {
        scenario: "speed".into(),
        seed: 1,
        version: "0".into(),
        run_id: "x".into(),
        rate_hz: 400,
        dt_ns: 2_500_000,
        pace: "fast".into(),
    };
    let started = std::time::Instant::now();
    let mut w = LogWriter::create(std::path::Path::new(&path), &meta).unwrap();
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    let mut noise = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    for seq in 0..480_000u64 {
        let t_ns = (seq + 1) * 2_500_000;
        w.write(&RawFrame { seq, t_ns, accel_mps2: [noise(); 6], gyro_rad: [noise(); 3], ..Default::default() }).unwrap();
        w.write(&TruthFrame { seq, t_ns, r_eci_m: [noise(); 3], ..Default::default() }).unwrap();
        w.write(&CompFrame { seq, t_ns, accel_mps2: [noise(); 6], ..Default::default() }).unwrap();
        w.write(&EstFrame { seq, t_ns, weights: [noise(); 6], ..Default::default() }).unwrap();
        w.write(&NavFrame { seq, t_ns, r_eci_m: [noise(); 3], ..Default::default() }).unwrap();
        w.flush_if_due().unwrap();
    }
    let n = w.finish().unwrap();
    let s = started.elapsed().as_secs_f64();
    println!("{n} messages in {s:.2} s: {:.2} M messages/s, {} bytes", n as f64 / s / 1e6, std::fs::metadata(&path).unwrap().len());
}
