//! hexad-cpu-hog: interference for `supervisor bench` (issue 14 point 6) — one ordinary
//! (SCHED_OTHER) process that never sleeps, on the core its spawner placed it on, until it
//! is killed (it dies with its spawner too: `bench::placement::tie_and_place_child`).
//! Besides the CPU it takes, it streams through a buffer larger than a last-level cache,
//! so the graph's stages also find their caches cold, as beside a real payload process.

use std::hint::black_box;

/// Bytes the hog streams through: past the last-level cache of the machines this runs on
/// (tens of MiB on a server part), so what it evicts is everyone's.
const BUFFER_BYTES: usize = 64 << 20;
/// A cache line: one write per line is enough to own it.
const LINE: usize = 64;

fn main() {
    let mut buffer = vec![0u8; BUFFER_BYTES];
    let mut pass: u8 = 0;
    loop {
        pass = pass.wrapping_add(1);
        for i in (0..buffer.len()).step_by(LINE) {
            buffer[i] = buffer[i].wrapping_add(pass);
        }
        black_box(&mut buffer);
    }
}
