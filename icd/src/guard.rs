//! What a stage admits of its input frames (DESIGN §9: NaN/inf or out-of-range samples,
//! sequence gaps and repeats). The graph promises every frame once, in order, with finite
//! values; a frame that breaks the promise is never used silently: it raises `frame_gap` or
//! `bad_frame` (with a [`BadFrameCause`]) and what cannot be used is not.
//!
//! The bounds come from the contracts, not from taste: a flight has at most
//! [`MAX_FLIGHT_FRAMES`] frames (the scenario's longest duration at its highest rate), a
//! sample interval lies in [`DT_RANGE_NS`] (its rates), and a gyro angle increment is at most
//! [`MAX_GYRO_INCREMENT_RAD`].

use crate::frames::{EventFrame, EventKind};
use crate::stage::Stage;

/// More frames than any valid scenario flies: its longest duration at its highest rate.
pub const MAX_FLIGHT_FRAMES: u64 = crate::scenario::MAX_DURATION_S as u64 * *crate::scenario::RATE_RANGE_HZ.end() as u64;

/// Sample intervals of the accepted rates (10 Hz … 20 kHz).
pub const DT_RANGE_NS: std::ops::RangeInclusive<u64> =
    (1_000_000_000 / *crate::scenario::RATE_RANGE_HZ.end() as u64)..=(1_000_000_000 / *crate::scenario::RATE_RANGE_HZ.start() as u64);

/// Largest angle increment a gyro sample can carry: half a turn (at the lowest rate, 10 Hz,
/// 1800 °/s — past any navigation gyro's range). Beyond it, or not finite, it is garbage.
pub const MAX_GYRO_INCREMENT_RAD: f64 = std::f64::consts::PI;

/// Why a frame (or a sample in it) was not used as it came, in `bad_frame` events
/// (`value2`; `value` holds the offending number).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum BadFrameCause {
    /// A frame already consumed came again (value: its seq). Dropped.
    Repeat = 0,
    /// A seq no flight can have (value: the seq). Dropped.
    OutsideAnyFlight = 1,
    /// A sample interval outside the accepted rates or off the flight's own (value: dt_ns);
    /// the flight's interval (or the last good one) is used instead.
    SampleInterval = 2,
    /// Gyro increments not finite or past [`MAX_GYRO_INCREMENT_RAD`] (value: the first bad
    /// one); zero rotation is used for the frame.
    Gyro = 3,
    /// An accelerometer sample not finite or out of range (with its sensor; value: the
    /// sample): the sensor is out of that frame's solution.
    AccelSample = 4,
    /// A specific-force solution not finite or out of range (value: its first bad
    /// component): the navigator coasts on gravity for that frame.
    SpecificForce = 5,
    /// Weights outside [0, 1] or not finite (value: the first bad one): taken as 0.
    Weights = 6,
    /// An event of a kind or sensor the contract does not know (value: its code).
    UnknownEvent = 7,
    /// A live source's packet for a sample already flown held (value: the sender's seq).
    /// Dropped: the navigation has integrated that slot.
    LatePacket = 8,
    /// A datagram that is not a sample packet of the flight's rate (value:
    /// [`crate::packet::PacketFault::code`], or 100 for another sample interval). Dropped.
    MalformedPacket = 9,
}

impl BadFrameCause {
    pub const ALL: [BadFrameCause; 10] = [
        BadFrameCause::Repeat,
        BadFrameCause::OutsideAnyFlight,
        BadFrameCause::SampleInterval,
        BadFrameCause::Gyro,
        BadFrameCause::AccelSample,
        BadFrameCause::SpecificForce,
        BadFrameCause::Weights,
        BadFrameCause::UnknownEvent,
        BadFrameCause::LatePacket,
        BadFrameCause::MalformedPacket,
    ];

    pub fn from_code(code: f64) -> Option<BadFrameCause> {
        BadFrameCause::ALL.into_iter().find(|c| *c as u32 as f64 == code)
    }

    /// What the report says of it, with the offending number.
    pub fn describe(self, value: f64) -> String {
        match self {
            BadFrameCause::Repeat => format!("repeated frame {} dropped", value as u64),
            BadFrameCause::OutsideAnyFlight => format!("frame seq {value} is outside any flight: dropped"),
            BadFrameCause::SampleInterval => format!("sample interval {value} ns refused: the flight's own used"),
            BadFrameCause::Gyro => format!("gyro increment {value} rad refused: no rotation used for the frame"),
            BadFrameCause::AccelSample => format!("unusable sample {value}"),
            BadFrameCause::SpecificForce => format!("specific force {value} m/s² refused: coasting on gravity for the frame"),
            BadFrameCause::Weights => format!("sensor weight {value} refused: taken as 0"),
            BadFrameCause::UnknownEvent => format!("an event of unknown kind or sensor (code {value})"),
            BadFrameCause::LatePacket => format!("packet {} came after its sample was flown held: dropped", value as u64),
            BadFrameCause::MalformedPacket => format!("{}: dropped", crate::packet::PacketFault::describe_code(value)),
        }
    }

    /// A `bad_frame` event of this cause.
    pub fn event(self, stage: Stage, seq: u64, t_ns: u64, value: f64) -> EventFrame {
        EventFrame::new(EventKind::BadFrame, stage, seq, t_ns).with_values(value, self as u32 as f64)
    }
}

/// What a stage should do with an incoming frame, by its `seq`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeqVerdict {
    /// The expected next frame.
    Next,
    /// Frames were skipped: `missing` of them, before this one (which is still used).
    Gap { missing: u64 },
    /// A frame already consumed (a repeat or a stale one): ignore it.
    Repeat,
    /// A seq no flight can have (at or past [`MAX_FLIGHT_FRAMES`]): ignore it.
    OutsideAnyFlight,
}

/// Sequence continuity of one input stream: the graph promises every frame once, in order;
/// this is how a stage notices when that promise is broken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SeqGuard {
    next: u64,
}

impl SeqGuard {
    pub fn starting_at(next: u64) -> Self {
        SeqGuard { next }
    }

    /// The seq expected next.
    pub fn next(&self) -> u64 {
        self.next
    }

    /// Checks a frame and raises what the graph's promise broken means: `frame_gap` (the
    /// frame is still used) or `bad_frame` for a repeat or a seq outside any flight.
    /// Returns whether to use the frame.
    #[inline]
    pub fn admit(&mut self, seq: u64, t_ns: u64, stage: Stage, events: &mut Vec<EventFrame>) -> bool {
        match self.check(seq) {
            SeqVerdict::Repeat => {
                events.push(BadFrameCause::Repeat.event(stage, seq, t_ns, seq as f64));
                false
            }
            SeqVerdict::OutsideAnyFlight => {
                events.push(BadFrameCause::OutsideAnyFlight.event(stage, seq, t_ns, seq as f64));
                false
            }
            SeqVerdict::Gap { missing } => {
                events.push(EventFrame::new(EventKind::FrameGap, stage, seq, t_ns).with_values(missing as f64, 0.0));
                true
            }
            SeqVerdict::Next => true,
        }
    }

    #[inline]
    pub fn check(&mut self, seq: u64) -> SeqVerdict {
        if seq >= MAX_FLIGHT_FRAMES {
            return SeqVerdict::OutsideAnyFlight;
        }
        if seq < self.next {
            return SeqVerdict::Repeat;
        }
        let missing = seq - self.next;
        self.next = seq + 1;
        if missing == 0 { SeqVerdict::Next } else { SeqVerdict::Gap { missing } }
    }
}

/// The admission a stage makes of a sample frame's sequence, interval and gyro increments
/// (shared by the compensator, the weigher and the navigator; each checks its own
/// measurements beside it). Events are raised once per episode of a bad interval or bad
/// gyros, not per frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameGuard {
    pub seq: SeqGuard,
    /// The flight's own sample interval, where the stage knows it.
    nominal_dt_ns: Option<u64>,
    last_good_dt_ns: Option<u64>,
    dt_bad: bool,
    gyro_bad: bool,
}

/// What to use of an admitted frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Admitted {
    pub dt_ns: u64,
    pub gyro_rad: [f64; 3],
}

impl FrameGuard {
    pub fn starting_at(next: u64) -> Self {
        FrameGuard { seq: SeqGuard::starting_at(next), ..FrameGuard::default() }
    }

    /// Also holds each frame's interval to the flight's own (within half of it).
    pub fn with_nominal_dt_ns(mut self, dt_ns: u64) -> Self {
        self.nominal_dt_ns = Some(dt_ns);
        self
    }

    #[inline]
    fn interval_ok(&self, dt_ns: u64) -> bool {
        match self.nominal_dt_ns {
            Some(n) => dt_ns.abs_diff(n) <= n / 2,
            None => DT_RANGE_NS.contains(&dt_ns),
        }
    }

    /// Admits a frame: `None` when it is not to be used at all (a repeat, a seq outside
    /// any flight), else the interval and gyro increments to use.
    #[inline]
    pub fn admit(
        &mut self,
        seq: u64,
        t_ns: u64,
        dt_ns: u64,
        gyro_rad: &[f64; 3],
        stage: Stage,
        events: &mut Vec<EventFrame>,
    ) -> Option<Admitted> {
        if !self.seq.admit(seq, t_ns, stage, events) {
            return None;
        }
        let dt_ns = if self.interval_ok(dt_ns) {
            self.dt_bad = false;
            self.last_good_dt_ns = Some(dt_ns);
            dt_ns
        } else {
            if !std::mem::replace(&mut self.dt_bad, true) {
                events.push(BadFrameCause::SampleInterval.event(stage, seq, t_ns, dt_ns as f64));
            }
            // The flight's own interval, else the last good one, else the shortest a
            // flight can have (the least a wrong guess can move the state).
            self.nominal_dt_ns.or(self.last_good_dt_ns).unwrap_or(*DT_RANGE_NS.start())
        };
        let bad_gyro = gyro_rad.iter().find(|g| !(g.is_finite() && g.abs() <= MAX_GYRO_INCREMENT_RAD));
        let gyro_rad = match bad_gyro {
            None => {
                self.gyro_bad = false;
                *gyro_rad
            }
            Some(g) => {
                if !std::mem::replace(&mut self.gyro_bad, true) {
                    events.push(BadFrameCause::Gyro.event(stage, seq, t_ns, *g));
                }
                [0.0; 3]
            }
        };
        Some(Admitted { dt_ns, gyro_rad })
    }
}

/// Whether an accelerometer output or a specific-force component is one a sensor can give.
#[inline]
pub fn plausible_accel_mps2(x: f64) -> bool {
    x.is_finite() && x.abs() <= ACCEL_RANGE_MPS2
}

/// Outputs beyond this are outside any accelerometer's range (50 g): not a measurement.
pub const ACCEL_RANGE_MPS2: f64 = 50.0 * crate::G0_MPS2;

/// Whether every number of `x` is finite. Folded without stopping at the first bad one, on
/// an array of known length, it compiles to a few vector instructions: a chain of iterators
/// stopping early cost a twentieth of a campaign's time on the truth frames alone. Combine
/// with `&`, not `&&`, to keep the whole without branches.
#[inline]
pub fn all_finite<const N: usize>(x: &[f64; N]) -> bool {
    x.iter().fold(true, |ok, x| ok & x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One NaN or infinity anywhere makes the whole not finite.
    #[test]
    fn a_single_non_finite_number_anywhere_is_found() {
        let b = [4.0, -1e308, 0.0, -0.0, f64::MIN_POSITIVE, 5.0, f64::MAX];
        assert!(all_finite(&b) && all_finite(&[]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for k in 0..b.len() {
                let mut b = b;
                b[k] = bad;
                assert!(!all_finite(&b), "{bad} at {k}");
            }
        }
    }

    /// An output is plausible up to the 50-g range, either sign, and finite (IC-6).
    #[test]
    fn an_output_is_plausible_within_the_range_and_finite() {
        assert!(plausible_accel_mps2(ACCEL_RANGE_MPS2) && plausible_accel_mps2(-ACCEL_RANGE_MPS2) && plausible_accel_mps2(9.8));
        assert!(!plausible_accel_mps2(ACCEL_RANGE_MPS2 * 1.001) && !plausible_accel_mps2(f64::NAN) && !plausible_accel_mps2(f64::INFINITY));
        // 50 g in m/s² (g0 = 9.80665 exactly): a 40-g reading is a measurement, 51 g is not.
        assert!((ACCEL_RANGE_MPS2 - 490.3325).abs() < 1e-9, "{ACCEL_RANGE_MPS2}");
        assert!(plausible_accel_mps2(40.0 * 9.80665) && !plausible_accel_mps2(-51.0 * 9.80665));
    }

    #[test]
    fn gaps_and_repeats_are_told_apart() {
        let mut g = SeqGuard::default();
        assert_eq!(g.check(0), SeqVerdict::Next);
        assert_eq!(g.check(1), SeqVerdict::Next);
        assert_eq!(g.check(1), SeqVerdict::Repeat);
        assert_eq!(g.check(4), SeqVerdict::Gap { missing: 2 });
        assert_eq!(g.check(3), SeqVerdict::Repeat);
        assert_eq!(g.next(), 5);
    }

    #[test]
    fn a_seq_no_flight_can_have_is_refused_and_does_not_move_the_guard() {
        let mut g = SeqGuard::starting_at(10);
        assert_eq!(g.check(u64::MAX), SeqVerdict::OutsideAnyFlight);
        assert_eq!(g.check(MAX_FLIGHT_FRAMES), SeqVerdict::OutsideAnyFlight);
        assert_eq!(g.next(), 10);
        assert_eq!(g.check(MAX_FLIGHT_FRAMES - 1), SeqVerdict::Gap { missing: MAX_FLIGHT_FRAMES - 11 });
        // The largest valid flight: 86 400 s at 20 kHz.
        assert_eq!(MAX_FLIGHT_FRAMES, 1_728_000_000);
        assert_eq!(DT_RANGE_NS, 50_000..=100_000_000);
    }

    #[test]
    fn a_bad_interval_or_gyro_is_replaced_with_one_event_per_episode() {
        let mut g = FrameGuard::default().with_nominal_dt_ns(2_500_000);
        let mut ev = Vec::new();
        let good = [1e-4, 0.0, -1e-4];
        let a = g.admit(0, 2_500_000, 2_500_000, &good, Stage::Navigator, &mut ev).unwrap();
        assert_eq!((a.dt_ns, a.gyro_rad, ev.len()), (2_500_000, good, 0));
        for (seq, dt) in [(1, 0), (2, u64::MAX)] {
            let a = g.admit(seq, 0, dt, &[f64::NAN, 0.0, 0.0], Stage::Navigator, &mut ev).unwrap();
            assert_eq!((a.dt_ns, a.gyro_rad), (2_500_000, [0.0; 3]));
        }
        let causes: Vec<_> = ev.iter().map(|e| BadFrameCause::from_code(e.value2)).collect();
        assert_eq!(causes, [Some(BadFrameCause::SampleInterval), Some(BadFrameCause::Gyro)], "one event each per episode");
        // Back to good, then bad again: a new episode.
        g.admit(3, 0, 2_500_000, &good, Stage::Navigator, &mut ev).unwrap();
        g.admit(4, 0, 3_900_000, &[4.0, 0.0, 0.0], Stage::Navigator, &mut ev).unwrap();
        assert_eq!(ev.len(), 4);
        // Within half of the flight's interval is a jittery sample, not a bad one.
        g.admit(5, 0, 3_700_000, &good, Stage::Navigator, &mut ev).unwrap();
        assert_eq!(ev.len(), 4);
        // Repeats are not used at all.
        assert!(g.admit(5, 0, 2_500_000, &good, Stage::Navigator, &mut ev).is_none());
        // A restarted stage's guard takes up the flight at its resume point: what came
        // before is a repeat, the resume frame is the next one.
        let mut resumed = FrameGuard::starting_at(40);
        assert!(resumed.admit(39, 0, 2_500_000, &good, Stage::Navigator, &mut ev).is_none());
        assert!(resumed.admit(40, 0, 2_500_000, &good, Stage::Navigator, &mut ev).is_some());
    }

    /// "Within half of it" at its edges, each from a fresh guard (so no earlier episode hides
    /// a refusal): 2.5 ms ± 1.25 ms is used as it came, 1 ns further is replaced.
    #[test]
    fn the_flights_interval_is_held_within_half_of_it() {
        let n = 2_500_000;
        for (dt, kept) in [(n, true), (n - n / 2, true), (n + n / 2, true), (n - n / 2 - 1, false), (n + n / 2 + 1, false)] {
            let mut g = FrameGuard::default().with_nominal_dt_ns(n);
            let mut ev = Vec::new();
            let a = g.admit(0, 0, dt, &[0.0; 3], Stage::Navigator, &mut ev).unwrap();
            assert_eq!((a.dt_ns == dt, ev.is_empty()), (kept, kept), "dt {dt} ns against {n} ns");
        }
    }

    #[test]
    fn without_the_flights_interval_the_accepted_rates_bound_it() {
        let mut g = FrameGuard::default();
        let mut ev = Vec::new();
        assert_eq!(g.admit(0, 0, 49_999, &[0.0; 3], Stage::FdiWeigher, &mut ev).unwrap().dt_ns, 50_000);
        assert_eq!(g.admit(1, 0, 1_000_000, &[0.0; 3], Stage::FdiWeigher, &mut ev).unwrap().dt_ns, 1_000_000);
        assert_eq!(g.admit(2, 0, 0, &[0.0; 3], Stage::FdiWeigher, &mut ev).unwrap().dt_ns, 1_000_000, "the last good one");
    }

    /// The packet causes of a live source say what was dropped, with the number.
    #[test]
    fn the_packet_causes_describe_what_was_dropped() {
        assert_eq!(BadFrameCause::LatePacket.describe(7012.0), "packet 7012 came after its sample was flown held: dropped");
        assert_eq!(BadFrameCause::MalformedPacket.describe(2.0), "a datagram without the \"HXAD\" magic: dropped");
        for c in BadFrameCause::ALL {
            assert_eq!(BadFrameCause::from_code(c as u32 as f64), Some(c));
        }
        assert_eq!(BadFrameCause::from_code(10.0), None);
    }
}
