//! Where a flight's sensor samples come from (DESIGN §11): the emulator (the default), a log
//! of recorded raw outputs (a flight log's `/hexad/raw`, or a CSV), or live UDP packets.
//!
//! The scenario names the source; the sensor stage reads it. A source other than the
//! emulator carries its sensors' own errors, so a scenario that also schedules sensor
//! faults is refused: the emulator alone can inject them.

use crate::input::InputError;
use crate::run::Alignment;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    #[default]
    Emulator,
    Log,
    Udp,
}

impl SourceKind {
    pub fn name(self) -> &'static str {
        match self {
            SourceKind::Emulator => "emulator",
            SourceKind::Log => "log",
            SourceKind::Udp => "udp",
        }
    }
}

/// The `[source]` table of a scenario.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceSpec {
    #[serde(default)]
    pub kind: SourceKind,
    /// log: an MCAP flight log with `/hexad/raw` (its `/hexad/truth` used if present) or a
    /// CSV of raw outputs ([`CSV_HEADER`]); relative to the scenario file. The flight plan
    /// makes it absolute before any stage reads it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
    /// udp: the address packets arrive on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bind: Option<String>,
    /// udp: the flight ends after this long without a packet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeout_s: Option<f64>,
    /// The state the navigation starts from; the profile's pad state when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alignment: Option<Alignment>,
}

/// `value2` of the sensor stage's `frame_gap` events, which the report tells apart by it:
/// samples the source lacked, flown by holding the last one before them (value: how many).
pub const GAP_HELD: f64 = 1.0;
/// `value2` of the `frame_gap` that says a live source fell silent and the flight ends
/// there (value: seconds without a datagram).
pub const GAP_SILENCE: f64 = 2.0;

/// The sensor stage's `frame_gap` at flight sample `seq` (timed at the end of its
/// interval): `kind` is [`GAP_HELD`] or [`GAP_SILENCE`], `value` what it says for it.
pub fn gap_event(seq: u64, dt_ns: u64, value: f64, kind: f64) -> crate::frames::EventFrame {
    use crate::frames::{EventFrame, EventKind};
    EventFrame::new(EventKind::FrameGap, crate::stage::Stage::SensorEmulator, seq, (seq + 1) * dt_ns).with_values(value, kind)
}

/// A UDP source's silence that ends the flight, when `timeout_s` is not given.
pub const DEFAULT_UDP_TIMEOUT_S: f64 = 2.0;
/// The longest silence a flight waits through (past it, the navigation would be coasting
/// on held samples for longer than any gateway outage worth flying across).
pub const MAX_UDP_TIMEOUT_S: f64 = 60.0;

/// The header line a CSV log of raw outputs starts with: one row per sample, the fields of
/// [`crate::frames::RawFrame`] but `t_emit_ns` (seq and times as integers, outputs in SI
/// units as decimal numbers; Rust's and Python's shortest float text round-trips exactly).
pub const CSV_HEADER: &str = "seq,t_ns,dt_ns,a1_mps2,a2_mps2,a3_mps2,a4_mps2,a5_mps2,a6_mps2,g1_rad,g2_rad,g3_rad";

impl SourceSpec {
    /// A UDP source's silence that ends the flight.
    pub fn timeout_s(&self) -> f64 {
        self.timeout_s.unwrap_or(DEFAULT_UDP_TIMEOUT_S)
    }

    pub fn is_emulator(&self) -> bool {
        *self == SourceSpec::default()
    }

    /// Every problem of the table, each naming its field; `faults` is how many sensor faults
    /// the scenario schedules.
    pub fn validate(&self, origin: &str, faults: usize) -> Vec<InputError> {
        let mut errs = Vec::new();
        let mut bad = |field: &str, msg: String| errs.push(InputError::new(origin, field, msg));
        let kind = self.kind.name();
        match self.kind {
            SourceKind::Emulator => {
                for (field, given) in
                    [("path", self.path.is_some()), ("bind", self.bind.is_some()), ("timeout_s", self.timeout_s.is_some())]
                {
                    if given {
                        bad(&format!("source.{field}"), format!("only for kind = \"log\" or \"udp\", not {kind:?}"));
                    }
                }
                if self.alignment.is_some() {
                    bad("source.alignment", "the emulator aligns the navigation to its own pad state: only for log or udp".into());
                }
            }
            SourceKind::Log => {
                if self.path.as_deref().is_none_or(str::is_empty) {
                    bad("source.path", "missing: kind = \"log\" needs the path of an MCAP flight log or a CSV of raw outputs".into());
                }
                for (field, given) in [("bind", self.bind.is_some()), ("timeout_s", self.timeout_s.is_some())] {
                    if given {
                        bad(&format!("source.{field}"), "only for kind = \"udp\"".into());
                    }
                }
            }
            SourceKind::Udp => {
                match self.bind.as_deref().map(str::parse::<std::net::SocketAddr>) {
                    None => {
                        bad("source.bind", "missing: kind = \"udp\" needs the address packets arrive on, e.g. \"127.0.0.1:9870\"".into())
                    }
                    Some(Err(_)) => bad(
                        "source.bind",
                        format!(
                            "{:?}: want an IP address and port, e.g. \"127.0.0.1:9870\" or \"[::]:9870\"",
                            self.bind.as_deref().unwrap_or("")
                        ),
                    ),
                    Some(Ok(_)) => {}
                }
                if let Some(t) = self.timeout_s {
                    if !(t.is_finite() && t > 0.0 && t <= MAX_UDP_TIMEOUT_S) {
                        bad("source.timeout_s", format!("{t}: want seconds in (0, {MAX_UDP_TIMEOUT_S}]"));
                    }
                }
                if self.path.is_some() {
                    bad("source.path", "only for kind = \"log\"".into());
                }
            }
        }
        if let Some(a) = &self.alignment {
            if !a.r_eci_m.iter().chain(&a.v_eci_mps).chain(&a.q_body_to_eci).all(|x| x.is_finite()) {
                bad("source.alignment", "want finite r_eci_m, v_eci_mps and q_body_to_eci".into());
            }
            let norm = a.q_body_to_eci.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-9 {
                bad("source.alignment.q_body_to_eci", format!("norm {norm}: want a unit quaternion (scalar first), |q| = 1 within 1e-9"));
            }
        }
        if self.kind != SourceKind::Emulator && faults > 0 {
            bad(
                "fault",
                format!("{faults} sensor faults: a {kind} source carries its sensors' own errors; only the emulator injects faults"),
            );
        }
        errs
    }
}

/// What the flight plan found in a log source (run.json hands it to every process, the
/// report carries it): `None` in a flight of the emulator.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceSummary {
    pub kind: SourceKind,
    /// The log, as an absolute path.
    pub path: String,
    /// Samples the flight takes from it (the log may hold more).
    pub samples: u64,
    /// Whether the log's truth covers the flight: without it the report leaves every
    /// truth-based figure null.
    pub truth: bool,
    /// Runs of flight samples the log has no row for, each flown across by holding the
    /// sample before it.
    pub gaps: Vec<SourceGap>,
    /// Rows dropped because an earlier row had their `seq`.
    pub repeated: u64,
    /// Rows put back in `seq` order.
    pub reordered: u64,
    /// The log's `seq` of the flight's sample 0.
    pub first_log_seq: u64,
    /// udp: packets of a sample already flown held (dropped).
    #[serde(default)]
    pub late: u64,
    /// udp: datagrams that were not sample packets of the flight's rate (dropped).
    #[serde(default)]
    pub malformed: u64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SourceGap {
    /// The flight's first sample without a row in the log.
    pub seq: u64,
    pub samples: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gap's event is timed at the end of its sample's interval, like the sample.
    #[test]
    fn a_gap_event_is_timed_at_the_end_of_its_sample() {
        let e = gap_event(9, 2_500_000, 3.0, GAP_HELD);
        assert_eq!((e.seq, e.t_ns, e.value, e.value2), (9, 25_000_000, 3.0, GAP_HELD));
    }

    fn fields(spec: &SourceSpec, faults: usize) -> Vec<String> {
        spec.validate("s.toml", faults).into_iter().map(|e| e.field).collect()
    }

    #[test]
    fn a_log_needs_a_path_and_takes_no_udp_fields_nor_faults() {
        let log = SourceSpec { kind: SourceKind::Log, ..SourceSpec::default() };
        assert_eq!(fields(&log, 0), ["source.path"]);
        let log = SourceSpec { path: Some("f.mcap".into()), bind: Some("127.0.0.1:1".into()), ..log };
        assert_eq!(fields(&log, 2), ["source.bind", "fault"]);
        let log = SourceSpec { bind: None, ..log };
        assert!(fields(&log, 0).is_empty());
    }

    #[test]
    fn the_emulator_takes_no_source_fields() {
        let emu = SourceSpec { path: Some("f.mcap".into()), ..SourceSpec::default() };
        assert_eq!(fields(&emu, 1), ["source.path"]);
        assert!(SourceSpec::default().is_emulator() && fields(&SourceSpec::default(), 3).is_empty());
    }

    #[test]
    fn udp_needs_an_address_and_a_timeout_in_range_and_takes_no_path_nor_faults() {
        let udp = SourceSpec { kind: SourceKind::Udp, bind: Some("127.0.0.1:9870".into()), ..SourceSpec::default() };
        assert!(fields(&udp, 0).is_empty());
        assert_eq!(udp.timeout_s(), DEFAULT_UDP_TIMEOUT_S);
        assert!(fields(&SourceSpec { bind: Some("[::1]:1".into()), timeout_s: Some(60.0), ..udp.clone() }, 0).is_empty());
        assert_eq!(fields(&SourceSpec { bind: None, ..udp.clone() }, 0), ["source.bind"]);
        assert_eq!(fields(&SourceSpec { bind: Some("localhost".into()), ..udp.clone() }, 0), ["source.bind"]);
        for t in [0.0, -1.0, 60.5, f64::NAN, f64::INFINITY] {
            assert_eq!(fields(&SourceSpec { timeout_s: Some(t), ..udp.clone() }, 0), ["source.timeout_s"], "{t}");
        }
        assert_eq!(fields(&SourceSpec { path: Some("f.csv".into()), ..udp.clone() }, 1), ["source.path", "fault"]);
    }

    #[test]
    fn an_alignment_must_be_finite_with_a_unit_quaternion() {
        let a = Alignment { r_eci_m: [6.4e6, 0.0, 0.0], v_eci_mps: [0.0; 3], q_body_to_eci: [1.0, 0.0, 0.0, 0.0] };
        let log = SourceSpec { kind: SourceKind::Log, path: Some("f.csv".into()), alignment: Some(a), ..SourceSpec::default() };
        assert!(fields(&log, 0).is_empty());
        let off = SourceSpec { alignment: Some(Alignment { q_body_to_eci: [1.0, 1e-4, 0.0, 0.0], ..a }), ..log.clone() };
        assert_eq!(fields(&off, 0), ["source.alignment.q_body_to_eci"]);
        let nan = SourceSpec { alignment: Some(Alignment { r_eci_m: [f64::NAN, 0.0, 0.0], ..a }), ..log };
        assert_eq!(fields(&nan, 0), ["source.alignment"]);
    }

    /// A scenario's description names a source other than the emulator, and the emulator's
    /// says nothing of one; each kind goes by its TOML name.
    #[test]
    fn a_source_is_named_in_the_scenarios_description() {
        let text = "name = \"s\"\nprofile = \"gto\"\n[source]\nkind = \"log\"\npath = \"f.csv\"\n";
        let s = crate::scenario::Scenario::parse(text, "s.toml").unwrap();
        assert!(s.describe().contains("  sensor source: log f.csv (not the emulator)\n"), "{}", s.describe());
        let udp = crate::scenario::Scenario::parse(&text.replace("\"log\"\npath = \"f.csv\"", "\"udp\"\nbind = \"127.0.0.1:9\""), "s.toml")
            .unwrap();
        assert!(udp.describe().contains("  sensor source: udp 127.0.0.1:9 (not the emulator)\n"), "{}", udp.describe());
        let (emu, _) = crate::scenario::Scenario::load("gto-nominal").unwrap();
        assert!(!emu.describe().contains("sensor source"));
        let names: Vec<_> = [SourceKind::Emulator, SourceKind::Log, SourceKind::Udp].map(|k| k.name()).into();
        assert_eq!(names, ["emulator", "log", "udp"]);
        assert_eq!(SourceSpec { timeout_s: Some(0.25), ..SourceSpec::default() }.timeout_s(), 0.25);
        assert!(!SourceSpec { kind: SourceKind::Log, ..SourceSpec::default() }.is_emulator());
    }
}
