//! Generators of adversarial inputs: numbers, sequence numbers, intervals, masks.

use proptest::prelude::*;

/// A number a sensor could give (m/s² or rad), most of the time; else one of the values
/// that break arithmetic: NaN, ±inf, ±1e300, subnormals, ±0, the extremes, any bit pattern.
pub fn number(plausible: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        12 => -plausible..plausible,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => Just(f64::MIN_POSITIVE / 4.0),
        1 => Just(-5e-324),
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => Just(f64::MAX),
        1 => any::<f64>(),
    ]
}

/// How the next frame's seq follows the last one's.
#[derive(Debug, Clone, Copy)]
pub enum SeqStep {
    Next,
    Repeat,
    Back(u64),
    Skip(u64),
    Absurd(u64),
}

pub fn seq_step() -> impl Strategy<Value = SeqStep> {
    prop_oneof![
        24 => Just(SeqStep::Next),
        1 => Just(SeqStep::Repeat),
        1 => (1u64..1000).prop_map(SeqStep::Back),
        1 => (1u64..100_000).prop_map(SeqStep::Skip),
        1 => prop_oneof![Just(u64::MAX), Just(icd::guard::MAX_FLIGHT_FRAMES), Just(icd::guard::MAX_FLIGHT_FRAMES - 1), any::<u64>()]
            .prop_map(SeqStep::Absurd),
    ]
}

impl SeqStep {
    /// The seq this step gives after `last`.
    pub fn apply(self, last: u64) -> u64 {
        match self {
            SeqStep::Next => last.wrapping_add(1),
            SeqStep::Repeat => last,
            SeqStep::Back(k) => last.saturating_sub(k),
            SeqStep::Skip(k) => last.saturating_add(k),
            SeqStep::Absurd(s) => s,
        }
    }
}

/// A frame's sample interval: the flight's own mostly, else zero, jittered, huge, any.
pub fn dt_ns(nominal: u64) -> impl Strategy<Value = u64> {
    prop_oneof![
        16 => Just(nominal),
        1 => Just(0u64),
        1 => Just(u64::MAX),
        1 => nominal / 2..nominal * 2,
        1 => any::<u64>(),
    ]
}

/// A sensor mask: every sensor mostly, a subset, or bits the hexad does not have.
pub fn mask() -> impl Strategy<Value = u8> {
    prop_oneof![8 => Just(icd::frames::ALL_ACCELS), 2 => 0u8..64, 1 => any::<u8>()]
}

pub fn six(plausible: f64) -> impl Strategy<Value = [f64; 6]> {
    proptest::array::uniform6(number(plausible))
}

pub fn three(plausible: f64) -> impl Strategy<Value = [f64; 3]> {
    proptest::array::uniform3(number(plausible))
}
