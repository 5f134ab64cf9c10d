//! The supervisor's state folder (`--state DIR`, DESIGN §12): what a supervisor started
//! again with the same command line needs to take a flight in progress over — the run, the
//! stages' processes, and the flight recorder with the supervision state — written while
//! the flight goes and removed when it is over.
//!
//! `flight.json` names the run and its processes (small, rewritten when a stage is
//! restarted); `snapshot.postcard` holds the recorder and the supervision state, rewritten
//! every [`SNAPSHOT_EVERY`] by a write to a temporary file and a rename, so a supervisor
//! killed at any instant leaves the last whole one. What came after it is replayed by the
//! stages (their rings keep 65 536 frames and 1024 events).

use crate::record::FlightRecorder;
use crate::restart::RestartTracker;
use icd::stage::Stage;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How often the snapshot is written while flying.
pub const SNAPSHOT_EVERY: Duration = Duration::from_millis(200);
/// And after how many navigation outputs at the latest (fast pace: 0.03 s of flow here): a
/// quarter of the replay rings, so that what came after it is still in them.
pub const SNAPSHOT_FRAMES: u64 = bus::ports::REPLAY_FRAMES as u64 / 4;

/// A stage process of the flight.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StageProcessRecord {
    pub stage: Stage,
    pub pid: u32,
    pub log: Option<PathBuf>,
    /// Restarts so far (the next log is `<stage>.<n+1>.log`).
    pub restarts: u32,
}

/// `flight.json`: the flight a supervisor started again takes over.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FlightFile {
    pub run_id: String,
    pub run_dir: PathBuf,
    /// The pids of the supervisors so far, the one in charge last.
    pub supervisors: Vec<u32>,
    pub stages: Vec<StageProcessRecord>,
}

/// `snapshot.postcard`: the recorder and what the supervision loop keeps.
#[derive(Serialize, Deserialize)]
pub struct Snapshot {
    pub recorder: FlightRecorder,
    pub tracker: RestartTracker,
    pub live: Vec<Stage>,
    pub watermark: u64,
    pub attach_generation: u32,
    #[serde(with = "as_json")]
    pub process_faults: Vec<icd::scenario::ProcessFault>,
    #[serde(with = "instant")]
    pub started: Instant,
}

/// The state folder of a supervisor.
#[derive(Debug, Clone)]
pub struct StateDir {
    pub dir: PathBuf,
}

impl StateDir {
    pub fn flight_path(&self) -> PathBuf {
        self.dir.join("flight.json")
    }

    pub fn snapshot_path(&self) -> PathBuf {
        self.dir.join("snapshot.postcard")
    }

    /// The flight in progress it names, if any.
    pub fn flight(&self) -> Result<Option<FlightFile>, String> {
        let path = self.flight_path();
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| format!("{}: {e}", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(format!("{}: {e}", path.display())),
        }
    }

    pub fn snapshot(&self) -> Result<Snapshot, String> {
        let path = self.snapshot_path();
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        postcard::from_bytes(&bytes).map_err(|e| format!("{}: {e}", path.display()))
    }

    pub fn write_flight(&self, f: &FlightFile) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(f).map_err(std::io::Error::other)?;
        write_whole(&self.flight_path(), text.as_bytes())
    }

    /// `s`: a [`Snapshot`], or the same fields by reference (the flight writes it five
    /// times a second without copying its recorder).
    pub fn write_snapshot(&self, s: &impl Serialize) -> std::io::Result<()> {
        let bytes = postcard::to_stdvec(s).map_err(std::io::Error::other)?;
        write_whole(&self.snapshot_path(), &bytes)
    }

    /// The flight is over: nothing to take over.
    pub fn clear(&self) {
        let _ = std::fs::remove_file(self.flight_path());
        let _ = std::fs::remove_file(self.snapshot_path());
    }
}

/// A file replaced whole or not at all (a write to a temporary file, then a rename).
fn write_whole(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// Whether process `pid` is alive and a stage of run `run_id` (its command line names the
/// run's folder): a pid reused since is not taken for the stage.
pub fn is_stage_of(pid: u32, run_id: &str) -> bool {
    std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| String::from_utf8_lossy(&c).contains(run_id))
        && std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
            // Exited but not reaped (a zombie) is not alive.
            s.rfind(')').and_then(|i| s[i + 1..].split_whitespace().next()).is_some_and(|state| state != "Z")
        })
}

/// CLOCK_MONOTONIC is the machine's, not the process's: an Instant is kept as its reading.
fn mono_of(t: Instant) -> u64 {
    let now = Instant::now();
    let now_ns = icd::frames::monotonic_ns();
    if t <= now { now_ns.saturating_sub((now - t).as_nanos() as u64) } else { now_ns + (t - now).as_nanos() as u64 }
}

fn instant_of(mono_ns: u64) -> Instant {
    let now = Instant::now();
    let now_ns = icd::frames::monotonic_ns();
    if mono_ns <= now_ns {
        now.checked_sub(Duration::from_nanos(now_ns - mono_ns)).unwrap_or(now)
    } else {
        now + Duration::from_nanos(mono_ns - now_ns)
    }
}

pub mod instant {
    use super::*;
    pub fn serialize<S: serde::Serializer>(t: &Instant, s: S) -> Result<S::Ok, S::Error> {
        mono_of(*t).serialize(s)
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Instant, D::Error> {
        Ok(instant_of(u64::deserialize(d)?))
    }
}

pub mod instant_and_count {
    use super::*;
    pub fn serialize<S: serde::Serializer>(t: &Option<(Instant, u64)>, s: S) -> Result<S::Ok, S::Error> {
        t.map(|(i, n)| (mono_of(i), n)).serialize(s)
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<(Instant, u64)>, D::Error> {
        Ok(Option::<(u64, u64)>::deserialize(d)?.map(|(m, n)| (instant_of(m), n)))
    }
}

/// An HDR histogram as its recorded values and counts (its bounds are the recorder's).
pub mod histogram {
    use super::*;
    use hdrhistogram::Histogram;
    pub fn serialize<S: serde::Serializer>(h: &Histogram<u64>, s: S) -> Result<S::Ok, S::Error> {
        let counts: Vec<(u64, u64)> = h.iter_recorded().map(|v| (v.value_iterated_to(), v.count_at_value())).collect();
        (h.low(), h.high(), h.sigfig(), counts).serialize(s)
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Histogram<u64>, D::Error> {
        let (low, high, sigfig, counts) = <(u64, u64, u8, Vec<(u64, u64)>)>::deserialize(d)?;
        let mut h = Histogram::new_with_bounds(low, high, sigfig).map_err(serde::de::Error::custom)?;
        for (v, n) in counts {
            h.record_n(v, n).map_err(serde::de::Error::custom)?;
        }
        Ok(h)
    }
}

/// A value of the scenario's types, which leave out absent options (a self-describing
/// format is needed for them), as JSON text inside the binary snapshot.
pub mod as_json {
    pub fn serialize<T: serde::Serialize, S: serde::Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&serde_json::to_string(v).map_err(serde::ser::Error::custom)?)
    }
    pub fn deserialize<'de, T: serde::de::DeserializeOwned, D: serde::Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        let text = <String as serde::Deserialize>::deserialize(d)?;
        serde_json::from_str(&text).map_err(serde::de::Error::custom)
    }
}

/// A set of names that are string literals of the recorder.
pub mod static_names {
    use super::*;
    use std::collections::BTreeSet;
    pub fn serialize<S: serde::Serializer>(names: &BTreeSet<&'static str>, s: S) -> Result<S::Ok, S::Error> {
        names.iter().collect::<Vec<_>>().serialize(s)
    }
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<BTreeSet<&'static str>, D::Error> {
        // A few short names, once per flight taken over: leaked rather than made owned.
        Ok(Vec::<String>::deserialize(d)?.into_iter().map(|n| &*Box::leak(n.into_boxed_str())).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_instant_is_kept_as_the_machines_clock() {
        let t = Instant::now() - Duration::from_millis(1500);
        let back = instant_of(mono_of(t));
        let off = if back > t { back - t } else { t - back };
        assert!(off < Duration::from_millis(1), "{off:?}");
    }

    #[test]
    fn a_recorder_comes_back_from_its_snapshot_with_the_same_report() {
        let s = icd::scenario::Scenario::parse("name = \"s\"\nprofile = \"static\"\nduration_s = 1.0\n", "test").unwrap();
        let plan = crate::plan::FlightPlan::new(s, None, icd::run::Pace::Fast).unwrap();
        let mut rec = FlightRecorder::new(&plan.run, None);
        for seq in 0..100 {
            let n =
                icd::frames::NavFrame { seq, t_ns: seq * 10_000_000, t_emit_ns: icd::frames::monotonic_ns() - 1000, ..Default::default() };
            rec.on_nav(&n);
        }
        rec.on_numbered_event(&icd::frames::EventFrame { stage: 3, number: 0, kind: 1, ..Default::default() });
        let snap = Snapshot {
            recorder: rec,
            tracker: RestartTracker::new(Default::default()),
            live: Stage::GRAPH.to_vec(),
            watermark: 7,
            attach_generation: 2,
            process_faults: Vec::new(),
            started: Instant::now(),
        };
        let dir = StateDir { dir: std::env::temp_dir().join(format!("hexad-snapshot-test-{}", std::process::id())) };
        std::fs::create_dir_all(&dir.dir).unwrap();
        let before = serde_json::to_value(snap.recorder.report(&[], "t", Vec::new())).unwrap();
        dir.write_snapshot(&snap).unwrap();
        let mut back = dir.snapshot().unwrap();
        std::fs::remove_dir_all(&dir.dir).unwrap();
        assert_eq!((back.watermark, back.attach_generation), (7, 2));
        assert_eq!(back.recorder.navigated(), 100);
        let after = serde_json::to_value(back.recorder.report(&[], "t", Vec::new())).unwrap();
        // The whole report but the wall-clock figures of the flow.
        let strip = |mut v: serde_json::Value| {
            v["sustained_fps"] = serde_json::Value::Null;
            v["wall_s"] = serde_json::Value::Null;
            v
        };
        assert_eq!(strip(before), strip(after));
        // A repeat of a numbered event is dropped; a gap is said.
        back.recorder.on_numbered_event(&icd::frames::EventFrame { stage: 3, number: 0, kind: 1, ..Default::default() });
        back.recorder.on_numbered_event(&icd::frames::EventFrame { stage: 3, number: 3, kind: 1, ..Default::default() });
        assert_eq!(back.recorder.next_event_numbers().get(&3), Some(&4));
        let report = back.recorder.report(&[], "t", Vec::new());
        assert_eq!(report.events.iter().filter(|e| e.kind == "events_lost").count(), 1);
    }
}
