//! Fuzzing on the stable toolchain (issue 11): property-based generation with proptest of
//! every input the project admits — the scenario, ground-calibration and resume files, and
//! each stage's input frames — and the properties that must hold for each: no panic, no
//! hang, and a bad input refused with a message naming its field (files) or an event
//! (frames), never used silently.
//!
//! The suite runs a short pass of every target; the full pass (10⁶ generated inputs per
//! target, FUZZING.md) is
//!
//! ```sh
//! cargo test --release -p tests --test fuzz -- --ignored --test-threads 1
//! ```
//!
//! `HEXAD_FUZZ_CASES=N` sets the number of cases of either pass. Failing inputs proptest
//! finds are kept in `tests/proptest-regressions/fuzz/` and tried first on every run; those
//! that once failed are also kept as named tests (`regressions.rs`).

mod files;
mod frames;
mod regressions;
mod stages;
mod strategy;

use proptest::test_runner::{Config, FileFailurePersistence};
use std::sync::atomic::{AtomicU64, Ordering};

/// Cases of a pass: `HEXAD_FUZZ_CASES`, or `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("HEXAD_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Cases of the short pass the suite runs.
pub const SHORT: u32 = 2_000;
/// Cases of the full pass.
pub const FULL: u32 = 1_000_000;

/// The runner's configuration: `cases`, failures kept beside the sources, a shrink bounded
/// so that a failing million-case run still ends.
pub fn config(cases: u32) -> Config {
    Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        max_shrink_iters: 2_000,
        ..Config::default()
    }
}

/// Inputs (documents, frames, messages) the properties have taken in since the last report:
/// counted, not estimated.
pub static INPUTS: AtomicU64 = AtomicU64::new(0);

/// Counts `n` inputs a property took in.
pub fn took(n: usize) {
    INPUTS.fetch_add(n as u64, Ordering::Relaxed);
}

/// Prints what a pass did, for FUZZING.md (a pass that gets here had no failure).
pub fn report(target: &str, cases: u32, started: std::time::Instant) {
    let s = started.elapsed().as_secs_f64();
    let inputs = INPUTS.swap(0, Ordering::Relaxed);
    println!("fuzz {target}: {cases} cases, {inputs} inputs, {s:.1} s, 0 failures");
}
