//! The real-time profile (DESIGN §12): what each process of the graph is given on a
//! flight-like target, under `--rt off|best-effort|strict`.
//!
//! The rule. The latency path — emulator, compensator, weigher, navigator — runs SCHED_FIFO
//! at [`LATENCY_PATH_PRIORITY`], all four at one priority: each blocks once its frame is
//! passed on, and among equals SCHED_FIFO runs them in the order they were woken, which is
//! the order of the pipeline. The calibrator, off the latency path (woken lazily, its
//! corrections applied 128 frames later), is SCHED_FIFO just below
//! ([`CALIBRATOR_PRIORITY`]): above everything ordinary, so it never starves, and never
//! ahead of a frame on its way to the navigator. The supervisor stays SCHED_OTHER, on its
//! own core (core 0), the stages on the others; with one core, everything on it. The
//! kernel's real-time throttling (`sched_rt_runtime_us`, 950 000 here) keeps a spinning
//! SCHED_FIFO stage from taking the whole machine. In the closed loop the latency path can
//! wait on the calibrator (the compensator holds frames for its watermark, and a full inbox
//! of the calibrator's holds up its senders): such a wait sleeps between retries, never
//! yields only, or the calibrator below it would not get the core (the bus's BU-11).

use crate::stage::Stage;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RtProfile {
    /// Ordinary scheduling, memory that may page (a desktop).
    #[default]
    Off,
    /// What can be had; a warning for what cannot.
    BestEffort,
    /// All of it, or exit 2 naming what is missing.
    Strict,
}

impl RtProfile {
    pub fn name(self) -> &'static str {
        match self {
            RtProfile::Off => "off",
            RtProfile::BestEffort => "best-effort",
            RtProfile::Strict => "strict",
        }
    }
}

pub const LATENCY_PATH_PRIORITY: i32 = 50;
pub const CALIBRATOR_PRIORITY: i32 = 40;

/// What one process is given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    /// SCHED_FIFO priority, or `None` for SCHED_OTHER.
    pub fifo_priority: Option<i32>,
    pub cpus: Vec<usize>,
}

/// The placement of `stage` (or the supervisor) on a machine whose usable cores are `cores`.
pub fn placement(stage: Stage, cores: &[usize]) -> Placement {
    let (own, rest) = match cores {
        [] => (vec![], vec![]),
        [only] => (vec![*only], vec![*only]),
        [first, rest @ ..] => (vec![*first], rest.to_vec()),
    };
    match stage {
        Stage::Supervisor => Placement { fifo_priority: None, cpus: own },
        Stage::Calibrator => Placement { fifo_priority: Some(CALIBRATOR_PRIORITY), cpus: rest },
        _ => Placement { fifo_priority: Some(LATENCY_PATH_PRIORITY), cpus: rest },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latency_path_is_above_the_calibrator_and_the_supervisor_on_its_own_core() {
        let cores = [0, 1];
        for s in [Stage::SensorEmulator, Stage::Compensator, Stage::FdiWeigher, Stage::Navigator] {
            assert_eq!(placement(s, &cores), Placement { fifo_priority: Some(50), cpus: vec![1] }, "{s}");
        }
        assert_eq!(placement(Stage::Calibrator, &cores), Placement { fifo_priority: Some(40), cpus: vec![1] });
        assert_eq!(placement(Stage::Supervisor, &cores), Placement { fifo_priority: None, cpus: vec![0] });
        assert!(CALIBRATOR_PRIORITY < LATENCY_PATH_PRIORITY);
        // One core: everything on it; four: the supervisor on the first, the stages on three.
        assert_eq!(placement(Stage::Navigator, &[3]).cpus, [3]);
        assert_eq!(placement(Stage::Supervisor, &[3]).cpus, [3]);
        assert_eq!(placement(Stage::Navigator, &[0, 1, 2, 3]).cpus, [1, 2, 3]);
    }

    #[test]
    fn the_profile_is_named_as_on_the_command_line() {
        for (p, name) in [(RtProfile::Off, "off"), (RtProfile::BestEffort, "best-effort"), (RtProfile::Strict, "strict")] {
            assert_eq!(p.name(), name);
            assert_eq!(serde_json::to_string(&p).unwrap(), format!("\"{name}\""));
        }
        assert_eq!(RtProfile::default(), RtProfile::Off);
    }
}
