//! The flight's status telemetry (DESIGN §11, `supervisor top`): what the supervisor
//! knows of a flight in progress, published a few times a second on the run's `status`
//! service for observers outside the graph.
//!
//! Why a stream of its own, and not the monitor subscribing to the graph's streams: a frame
//! stream waits for its consumers (nothing is dropped in fast pace), and a port of a process
//! outside the graph is named in a `foreign_port` event (BU-8). The status service is
//! safe-overflow (an observer that stops reading loses old frames, the supervisor never
//! waits), wakes no one (an observer polls at its own rate), is scanned for no foreign
//! port, and carries only what the supervisor has already gathered: a monitor costs the
//! flight one small copy per period, whoever reads it. Like every frame it is fixed-layout;
//! texts are NUL-padded UTF-8 cut at a character boundary.

use crate::{ACCELS, frames::SensorMask};
use iceoryx2::prelude::ZeroCopySend;

/// How often the supervisor publishes it.
pub const STATUS_PERIOD_MS: u64 = 200;
/// The processes of a status frame: the five stages, in [`crate::stage::Stage::GRAPH`] order.
pub const STATUS_STAGES: usize = 5;
/// The latest events a status frame carries.
pub const STATUS_EVENTS: usize = 8;

/// Where the flight is.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightPhase {
    /// The stages are starting.
    Starting = 0,
    Flying = 1,
    /// The flight is over (or ended early): the supervisor stops the graph and removes the
    /// run's files; an observer detaches now.
    Over = 2,
}

impl FlightPhase {
    pub fn from_code(code: u32) -> FlightPhase {
        match code {
            1 => FlightPhase::Flying,
            2 => FlightPhase::Over,
            _ => FlightPhase::Starting,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FlightPhase::Starting => "starting",
            FlightPhase::Flying => "flying",
            FlightPhase::Over => "over",
        }
    }
}

/// One stage as its heartbeats and the supervisor's books tell it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.StageStatus.v1")]
pub struct StageStatus {
    /// [`crate::stage::Stage`] code.
    pub stage: u32,
    /// [`crate::frames::StageState`] code; [`NO_HEARTBEAT`] before the first heartbeat.
    pub state: u32,
    pub pid: u32,
    pub restarts: u32,
    pub frames_done: u64,
    pub deadline_misses: u64,
    /// Frames finished per second of wall time over the last period.
    pub frames_per_s: f64,
    /// How long ago its last heartbeat reached the supervisor.
    pub heartbeat_age_ms: f64,
    /// CPU over the last period, % of one core (from the kernel).
    pub cpu_percent: f64,
}

/// [`StageStatus::state`] of a stage not heard yet.
pub const NO_HEARTBEAT: u32 = u32::MAX;

/// One accelerometer: its weight in the latest solution, the calibrator's latest
/// corrections, whether it is out.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.SensorStatus.v1")]
pub struct SensorStatus {
    pub weight: f64,
    pub c0_mps2: f64,
    pub c1: f64,
}

/// The latest navigation output.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.NavStatus.v1")]
pub struct NavStatus {
    pub seq: u64,
    pub t_ns: u64,
    pub altitude_km: f64,
    pub speed_mps: f64,
    pub apogee_km: f64,
    pub perigee_km: f64,
    pub inclination_deg: f64,
    /// Sensors out of the solution (isolated by the weigher or condemned by the calibrator).
    pub isolated: SensorMask,
    /// [`crate::frames::FdiMode`] code.
    pub fdi_mode: u8,
    /// 1 when the navigator coasted on gravity.
    pub coasting: u8,
    /// 1 once there is a navigation output (the fields above are zero before).
    pub valid: u8,
    pub _pad: [u8; 4],
}

/// Bytes of an event's texts.
pub const EVENT_KIND_BYTES: usize = 16;
pub const EVENT_PROCESS_BYTES: usize = 24;
pub const EVENT_DETAIL_BYTES: usize = 120;

/// One of the latest events, as report.json lists it (texts cut to fit).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hexad.EventLine.v1")]
pub struct EventLine {
    pub t_s: f64,
    pub seq: u64,
    /// Sensor 1..6, 0 for none.
    pub sensor: u32,
    pub _pad: u32,
    pub kind: [u8; EVENT_KIND_BYTES],
    pub process: [u8; EVENT_PROCESS_BYTES],
    pub detail: [u8; EVENT_DETAIL_BYTES],
}

impl Default for EventLine {
    fn default() -> Self {
        EventLine {
            t_s: 0.0,
            seq: 0,
            sensor: 0,
            _pad: 0,
            kind: [0; EVENT_KIND_BYTES],
            process: [0; EVENT_PROCESS_BYTES],
            detail: [0; EVENT_DETAIL_BYTES],
        }
    }
}

/// Run ids and scenario names are cut to this.
pub const NAME_BYTES: usize = 48;

/// What an observer sees of a flight.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hexad.StatusFrame.v1")]
pub struct StatusFrame {
    /// The supervisor's monotonic clock when it published this.
    pub t_mono_ns: u64,
    /// Publications so far (an observer sees whether it missed some).
    pub number: u64,
    pub frames_navigated: u64,
    pub frames_total: u64,
    /// Realtime pace: navigation outputs later than a sample period.
    pub frames_late: u64,
    pub supervisor_pid: u32,
    /// [`FlightPhase`] code.
    pub phase: u32,
    /// 0 fast, 1 realtime.
    pub pace: u32,
    /// Events so far (stage and supervisor ones); the latest are in `events`.
    pub events_total: u32,
    pub sensor_rate_hz: u32,
    /// Restarts of the supervisor itself (take-overs).
    pub supervisor_restarts: u32,
    pub stages: [StageStatus; STATUS_STAGES],
    pub sensors: [SensorStatus; ACCELS],
    pub nav: NavStatus,
    /// The latest events, oldest first; `events_shown` of them are filled.
    pub events: [EventLine; STATUS_EVENTS],
    pub events_shown: u32,
    pub _pad: u32,
    pub run_id: [u8; NAME_BYTES],
    pub scenario: [u8; NAME_BYTES],
}

impl Default for StatusFrame {
    fn default() -> Self {
        StatusFrame {
            t_mono_ns: 0,
            number: 0,
            frames_navigated: 0,
            frames_total: 0,
            frames_late: 0,
            supervisor_pid: 0,
            phase: 0,
            pace: 0,
            events_total: 0,
            sensor_rate_hz: 0,
            supervisor_restarts: 0,
            stages: [StageStatus::default(); STATUS_STAGES],
            sensors: [SensorStatus::default(); ACCELS],
            nav: NavStatus::default(),
            events: [EventLine::default(); STATUS_EVENTS],
            events_shown: 0,
            _pad: 0,
            run_id: [0; NAME_BYTES],
            scenario: [0; NAME_BYTES],
        }
    }
}

impl StatusFrame {
    pub fn phase(&self) -> FlightPhase {
        FlightPhase::from_code(self.phase)
    }

    /// The events carried, oldest first.
    pub fn events(&self) -> &[EventLine] {
        &self.events[..(self.events_shown as usize).min(STATUS_EVENTS)]
    }
}

/// `text` into `out`, NUL-padded, cut at the last character boundary that fits (a cut
/// text ends in `…` when the field holds twice its three bytes).
pub fn put_text(out: &mut [u8], text: &str) {
    out.fill(0);
    if text.len() <= out.len() {
        out[..text.len()].copy_from_slice(text.as_bytes());
        return;
    }
    const ELLIPSIS: &str = "…";
    let marked = out.len() >= 2 * ELLIPSIS.len();
    let end = text.floor_char_boundary(if marked { out.len() - ELLIPSIS.len() } else { out.len() });
    out[..end].copy_from_slice(&text.as_bytes()[..end]);
    if marked {
        out[end..end + ELLIPSIS.len()].copy_from_slice(ELLIPSIS.as_bytes());
    }
}

/// The text of a NUL-padded field (what is not UTF-8 is shown replaced, never trusted).
pub fn text_of(field: &[u8]) -> String {
    let end = field.iter().position(|b| *b == 0).unwrap_or(field.len());
    String::from_utf8_lossy(&field[..end]).into_owned()
}

use crate::frames::assert_layout;
assert_layout!(StageStatus, 56, 8);
assert_layout!(SensorStatus, 24, 8);
assert_layout!(NavStatus, 64, 8);
assert_layout!(EventLine, 184, 8);
assert_layout!(StatusFrame, 2128, 8);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_text_that_fits_is_kept_whole_and_padded() {
        let mut f = [0xffu8; 8];
        put_text(&mut f, "restart");
        assert_eq!(&f, b"restart\0");
        assert_eq!(text_of(&f), "restart");
        put_text(&mut f, "12345678");
        assert_eq!(text_of(&f), "12345678", "exactly full: no NUL needed");
        put_text(&mut f, "");
        assert_eq!(f, [0; 8]);
    }

    #[test]
    fn a_text_too_long_is_cut_at_a_character_boundary_with_an_ellipsis() {
        let mut f = [0u8; 10];
        // "é" is two bytes: 7 bytes of room before the 3-byte ellipsis cut inside the 4th é.
        put_text(&mut f, "éééééé");
        assert_eq!(text_of(&f), "ééé…");
        put_text(&mut f, "abcdefghijklmnop");
        assert_eq!(text_of(&f), "abcdefg…");
        assert_eq!(text_of(&f).len(), 10);
        // Just room for the ellipsis and as much text: marked.
        let mut six = [0u8; 6];
        put_text(&mut six, "abcdefg");
        assert_eq!(text_of(&six), "abc…");
        // Too small for an ellipsis to leave room: cut only.
        let mut tiny = [0u8; 5];
        put_text(&mut tiny, "abcdefg");
        assert_eq!(text_of(&tiny), "abcde");
    }

    #[test]
    fn bytes_that_are_not_utf8_are_shown_replaced() {
        assert_eq!(text_of(&[b'a', 0xff, b'b', 0, b'c']), "a\u{fffd}b");
    }

    #[test]
    fn phases_round_trip_and_unknown_codes_are_starting() {
        for p in [FlightPhase::Starting, FlightPhase::Flying, FlightPhase::Over] {
            assert_eq!(FlightPhase::from_code(p as u32), p);
        }
        assert_eq!(FlightPhase::from_code(77), FlightPhase::Starting);
        assert_eq!(FlightPhase::Over.name(), "over");
    }

    #[test]
    fn the_events_shown_never_reach_past_the_array() {
        let mut s = StatusFrame { events_shown: 3, ..Default::default() };
        assert_eq!(s.events().len(), 3);
        s.events_shown = 1000;
        assert_eq!(s.events().len(), STATUS_EVENTS);
    }
}
