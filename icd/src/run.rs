//! What the supervisor hands every stage at launch: one JSON file (`run.json`) in the
//! run's private folder, whose path is the stage's only argument. JSON because its f64
//! text round-trips exactly, so every process starts from bit-identical numbers.

use crate::calibration::GroundCalibration;
use crate::input::InputError;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pace {
    /// As fast as the pipeline goes, back-pressured, nothing dropped, deterministic.
    Fast,
    /// The emulator emits on the wall clock at the sensor rate.
    Realtime,
}

impl Pace {
    pub fn name(self) -> &'static str {
        match self {
            Pace::Fast => "fast",
            Pace::Realtime => "realtime",
        }
    }
}

/// The state the INS is aligned to on the pad (given by the ground before launch).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Alignment {
    pub r_eci_m: [f64; 3],
    pub v_eci_mps: [f64; 3],
    /// Body-to-ECI attitude quaternion, scalar first.
    pub q_body_to_eci: [f64; 4],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// Short unique id; the iceoryx2 prefix of every file of the run.
    pub run_id: String,
    /// The run's private folder (iceoryx2 root path, run.json).
    pub run_dir: PathBuf,
    pub pace: Pace,
    /// Frames per iceoryx2 sample (a slice): large in fast pace, 1 in realtime.
    pub batch_frames: u32,
    pub scenario: Scenario,
    pub ground: GroundCalibration,
    pub alignment: Alignment,
    /// The real-time profile each stage applies to itself before any port exists.
    #[serde(default)]
    pub rt: crate::rt::RtProfile,
    /// The cores the graph may use (the supervisor's affinity at launch).
    #[serde(default)]
    pub cores: Vec<usize>,
    /// How long the stages fly on without a supervisor, waiting for one started again to
    /// adopt them (`--state`, DESIGN §12), before they stop and clean up. `None`: the
    /// supervisor cannot come back (no state folder), and its stages die with it.
    #[serde(default)]
    pub supervisor_grace_s: Option<f64>,
    /// A log source as the flight plan found it (`None`: the emulator's flight).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<crate::source::SourceSummary>,
}

impl RunConfig {
    pub const FILE_NAME: &'static str = "run.json";

    pub fn path(&self) -> PathBuf {
        self.run_dir.join(Self::FILE_NAME)
    }

    pub fn write(&self) -> std::io::Result<PathBuf> {
        let path = self.path();
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(&path, text)?;
        Ok(path)
    }

    pub fn read(path: &Path) -> Result<RunConfig, InputError> {
        let text = crate::input::read_file(path, "run configuration")?;
        crate::input::from_json(&text, &path.display().to_string())
    }

    pub fn frames_total(&self) -> u64 {
        self.scenario.frame_count()
    }

    /// Whether the flight has a truth to judge it by (the emulator's, or a log's that
    /// covers the flight).
    pub fn has_truth(&self) -> bool {
        self.source.as_ref().is_none_or(|s| s.truth)
    }
}

/// What a restarted stage is handed beside `run.json` (a second argument): where to take
/// up the flight and the state it cannot rebuild from its inputs alone.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resume {
    /// The first frame the stage had not finished (its upstream replays from there).
    pub from_seq: u64,
    /// Navigator: its last published output, the state it restores.
    pub nav: Option<crate::frames::NavFrame>,
    /// Compensator and calibrator: every coefficient update decided so far, in order.
    pub coeff_updates: Vec<crate::frames::CoeffUpdate>,
    /// Compensator: the calibrator's latest watermark.
    pub watermark_seq: u64,
    /// Compensator: the calibrator is gone (degraded mode), do not wait for it.
    pub calibration_off: bool,
    /// Weigher: restarted on the plain (classical) LSE (degraded mode).
    pub plain_lse: bool,
    /// Sensor emulator, realtime pace: the monotonic time its sample schedule started at
    /// (sample n is due at t0 + (n + 1)·dt), so the samples of the outage go out late, at
    /// once, and the rest on the flight's own clock (0: start a schedule of its own).
    #[serde(default)]
    pub schedule_t0_ns: u64,
}

impl Resume {
    pub fn file_name(stage: crate::stage::Stage, restart: u32) -> String {
        format!("resume-{}-{restart}.json", stage.name())
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, serde_json::to_string(self).map_err(std::io::Error::other)?)
    }

    /// Reads and checks a resume file: it must name a frame of the flight (`frames_total`)
    /// and updates the compensator can take in order.
    pub fn read(path: &Path, frames_total: u64) -> Result<Resume, InputError> {
        let text = crate::input::read_file(path, "resume file")?;
        Resume::parse(&text, &path.display().to_string(), frames_total)
    }

    /// Parses and checks the text of a resume file; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str, frames_total: u64) -> Result<Resume, InputError> {
        let resume: Resume = crate::input::from_json(text, origin)?;
        resume.check(origin, frames_total)?;
        Ok(resume)
    }

    /// What a resume file must hold beyond its types: a frame of the flight to take up at,
    /// and coefficient updates in the order they were decided.
    pub fn check(&self, origin: &str, frames_total: u64) -> Result<(), InputError> {
        if self.from_seq > frames_total {
            return Err(InputError::new(origin, "from_seq", format!("{}: want a frame of the flight, 0..={frames_total}", self.from_seq)));
        }
        if let Some(nav) = &self.nav {
            let finite = nav.r_eci_m.iter().chain(&nav.v_eci_mps).chain(&nav.q_body_to_eci).all(|x| x.is_finite());
            if !finite {
                return Err(InputError::new(origin, "nav", "want finite position, velocity and attitude"));
            }
            if nav.seq.checked_add(1) != Some(self.from_seq) {
                return Err(InputError::new(origin, "nav.seq", format!("{}: want the frame before from_seq ({})", nav.seq, self.from_seq)));
            }
        }
        for (i, pair) in self.coeff_updates.windows(2).enumerate() {
            if pair[1].version <= pair[0].version {
                return Err(InputError::new(
                    origin,
                    format!("coeff_updates[{}].version", i + 2),
                    format!("{}: want versions increasing in the order decided (the one before is {})", pair[1].version, pair[0].version),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::{SourceKind, SourceSummary};

    /// A pace is said by its CLI name (`--pace fast|realtime`, the report's `pace`).
    #[test]
    fn a_pace_is_named_as_the_command_line_names_it() {
        assert_eq!((Pace::Fast.name(), Pace::Realtime.name()), ("fast", "realtime"));
    }

    /// A resume file is checked beyond its types (IC-7): a frame of the flight, a
    /// navigation state finite and just before it, updates in the order decided — each
    /// refusal naming its field; a file that holds all three is taken.
    #[test]
    fn a_resume_file_names_a_frame_a_state_before_it_and_updates_in_order() {
        let update = |version| crate::frames::CoeffUpdate { version, ..Default::default() };
        let nav = crate::frames::NavFrame { seq: 99, ..Default::default() };
        let good = Resume {
            from_seq: 100,
            nav: Some(nav),
            coeff_updates: vec![update(1), update(2)],
            watermark_seq: 0,
            calibration_off: false,
            plain_lse: false,
            schedule_t0_ns: 0,
        };
        assert_eq!(good.check("r.json", 100), Ok(()));
        let field = |r: &Resume| r.check("r.json", 100).unwrap_err().field;
        assert_eq!(field(&Resume { from_seq: 101, nav: None, ..good.clone() }), "from_seq");
        assert_eq!(field(&Resume { nav: Some(crate::frames::NavFrame { seq: 98, ..nav }), ..good.clone() }), "nav.seq");
        let mut broken = nav;
        broken.v_eci_mps[1] = f64::NAN;
        assert_eq!(field(&Resume { nav: Some(broken), ..good.clone() }), "nav");
        assert_eq!(field(&Resume { coeff_updates: vec![update(2), update(2)], ..good.clone() }), "coeff_updates[2].version");
        // Its text is read back as written, and checked.
        let text = serde_json::to_string(&good).unwrap();
        assert_eq!(Resume::parse(&text, "r.json", 100), Ok(good.clone()));
        assert_eq!(Resume::parse(&text, "r.json", 99).unwrap_err().field, "from_seq");
    }

    /// The emulator's flight has truth; a source's only when its log covered the flight.
    #[test]
    fn a_flight_has_truth_unless_its_source_lacks_it() {
        let (scenario, _) = crate::scenario::Scenario::load("gto-nominal").unwrap();
        let mut run = RunConfig {
            run_id: "t".into(),
            run_dir: "/tmp/t".into(),
            pace: Pace::Fast,
            batch_frames: 1,
            scenario,
            ground: crate::calibration::GroundCalibration::builtin(),
            alignment: Alignment { r_eci_m: [0.0; 3], v_eci_mps: [0.0; 3], q_body_to_eci: [1.0, 0.0, 0.0, 0.0] },
            rt: Default::default(),
            cores: Vec::new(),
            supervisor_grace_s: None,
            source: None,
        };
        assert!(run.has_truth());
        run.source = Some(SourceSummary { kind: SourceKind::Log, truth: true, ..SourceSummary::default() });
        assert!(run.has_truth());
        run.source = Some(SourceSummary { kind: SourceKind::Udp, truth: false, ..SourceSummary::default() });
        assert!(!run.has_truth());
        // The run file goes where the stages look for it, and reads back as written.
        // Removed when dropped, so a failing (or mutated) run leaves nothing in /tmp.
        struct Scratch(std::path::PathBuf);
        impl Drop for Scratch {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let dir = Scratch(std::env::temp_dir().join(format!("hexad-icd-run-{}", std::process::id())));
        std::fs::create_dir_all(&dir.0).unwrap();
        run.run_dir = dir.0.clone();
        let path = run.write().unwrap();
        assert_eq!(path, dir.0.join(RunConfig::FILE_NAME));
        assert_eq!(RunConfig::read(&path).unwrap(), run);
        // The flight's length in frames: 1200 s at 400 Hz.
        assert_eq!(run.frames_total(), 480_000);
        // A restarted stage's resume file, named by stage and restart, written and read back
        // (and checked against the flight's length) from the run folder.
        let file = dir.0.join(Resume::file_name(crate::stage::Stage::Navigator, 2));
        assert_eq!(file.file_name().unwrap(), "resume-navigator-2.json");
        let resume = Resume { from_seq: 7, watermark_seq: 5, plain_lse: true, ..Resume::default() };
        resume.write(&file).unwrap();
        assert_eq!(Resume::read(&file, run.frames_total()), Ok(resume));
        assert_eq!(Resume::read(&file, 6).unwrap_err().field, "from_seq");
    }
}
