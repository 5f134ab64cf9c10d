//! Generators of adversarial frame streams, one per stage input.

use crate::strategy::*;
use icd::frames::{CoeffUpdate, CompFrame, EstFrame, EventFrame, NavFrame, OperatorCommand, RawFrame, TruthFrame};
use proptest::collection::vec;
use proptest::prelude::*;

/// The sample interval of the generated flights (400 Hz).
pub const DT_NS: u64 = 2_500_000;

/// Numbers a navigation-grade accelerometer gives in an ascent (m/s²).
pub const ACCEL: f64 = 60.0;
/// Gyro angle increments per sample (rad).
pub const GYRO: f64 = 0.01;

/// Gives each generated frame its seq, following the steps from "before the first".
fn sequenced<T>(items: Vec<(SeqStep, T)>, mut set: impl FnMut(&mut T, u64)) -> Vec<T> {
    let mut last = u64::MAX;
    items
        .into_iter()
        .map(|(step, mut item)| {
            last = step.apply(last);
            set(&mut item, last);
            item
        })
        .collect()
}

pub fn raw_frame() -> impl Strategy<Value = RawFrame> {
    (dt_ns(DT_NS), six(ACCEL), three(GYRO), any::<u64>()).prop_map(|(dt_ns, accel_mps2, gyro_rad, t_emit_ns)| RawFrame {
        seq: 0,
        t_ns: 0,
        t_emit_ns,
        dt_ns,
        accel_mps2,
        gyro_rad,
    })
}

/// A calibrator's message: a watermark, or an update with any content.
pub fn coeff_update() -> impl Strategy<Value = CoeffUpdate> {
    let seq = prop_oneof![8 => 0u64..20_000, 1 => Just(u64::MAX), 1 => any::<u64>()];
    let small = || proptest::array::uniform6(number(1e-3));
    (seq.clone(), seq, 0u32..64, mask(), prop_oneof![6 => Just(0u8), 1 => mask()], small(), small(), small()).prop_map(
        |(watermark_seq, effective_seq, version, sensors, condemn, dc0_mps2, dc1, dc2_per_mps2)| CoeffUpdate {
            watermark_seq,
            effective_seq,
            version,
            sensors,
            condemn,
            dc0_mps2,
            dc1,
            dc2_per_mps2,
            ..Default::default()
        },
    )
}

/// What reaches the compensator: raw frames, with the calibrator's messages among them.
#[derive(Debug, Clone)]
pub enum CompensatorInput {
    Raw(RawFrame),
    Coeff(CoeffUpdate),
}

pub fn compensator_inputs(max: usize) -> impl Strategy<Value = Vec<CompensatorInput>> {
    let item = prop_oneof![
        6 => raw_frame().prop_map(CompensatorInput::Raw),
        1 => coeff_update().prop_map(CompensatorInput::Coeff),
    ];
    vec((seq_step(), item), 1..max).prop_map(|v| {
        sequenced(v, |i, seq| {
            if let CompensatorInput::Raw(r) = i {
                r.seq = seq;
                r.t_ns = seq.wrapping_add(1).wrapping_mul(DT_NS);
            }
        })
    })
}

pub fn comp_frame() -> impl Strategy<Value = CompFrame> {
    (dt_ns(DT_NS), six(ACCEL), three(GYRO), mask(), prop_oneof![8 => Just(0u8), 1 => mask()], 0u32..8).prop_map(
        |(dt_ns, accel_mps2, gyro_rad, valid, condemned, coeff_version)| CompFrame {
            dt_ns,
            accel_mps2,
            gyro_rad,
            valid,
            condemned,
            coeff_version,
            ..Default::default()
        },
    )
}

/// What reaches the weigher: comp frames, with operator commands among them.
#[derive(Debug, Clone)]
pub enum WeigherInput {
    Comp(CompFrame),
    Command(u64, i64),
}

pub fn weigher_inputs(max: usize) -> impl Strategy<Value = Vec<WeigherInput>> {
    let command = (0u64..2_000, prop_oneof![(10i64..16), (20i64..26), Just(30i64), Just(31i64), any::<i64>()]);
    let item = prop_oneof![
        20 => comp_frame().prop_map(WeigherInput::Comp),
        1 => command.prop_map(|(seq, code)| WeigherInput::Command(seq, code)),
    ];
    vec((seq_step(), item), 1..max).prop_map(|v| {
        sequenced(v, |i, seq| {
            if let WeigherInput::Comp(c) = i {
                c.seq = seq;
            }
        })
    })
}

/// An operator command as the weigher's stage loop decodes it (unknown codes are refused there).
pub fn operator_command(code: i64) -> Option<OperatorCommand> {
    OperatorCommand::from_code(code)
}

pub fn est_frame() -> impl Strategy<Value = EstFrame> {
    let weights = proptest::array::uniform6(prop_oneof![8 => 0.0..=1.0f64, 1 => number(2.0)]);
    (dt_ns(DT_NS), three(ACCEL), three(GYRO), weights, six(1e-2), mask(), 0u8..5, mask()).prop_map(
        |(dt_ns, f_body_mps2, gyro_rad, weights, fault_estimate_mps2, used, mode, suspects)| EstFrame {
            dt_ns,
            f_body_mps2,
            gyro_rad,
            weights,
            fault_estimate_mps2,
            used,
            mode,
            suspects,
            ..Default::default()
        },
    )
}

pub fn est_frames(max: usize) -> impl Strategy<Value = Vec<EstFrame>> {
    vec((seq_step(), est_frame()), 1..max).prop_map(|v| sequenced(v, |e, seq| e.seq = seq))
}

/// How a comp frame and its estimate reach the calibrator.
#[derive(Debug, Clone, Copy)]
pub enum Arrival {
    CompFirst,
    EstFirst,
    /// The estimate is lost (the weigher dropped a repeat, say).
    CompOnly,
    EstOnly,
}

pub fn calibrator_inputs(max: usize) -> impl Strategy<Value = Vec<(CompFrame, EstFrame, Arrival)>> {
    let arrival =
        prop_oneof![8 => Just(Arrival::CompFirst), 8 => Just(Arrival::EstFirst), 1 => Just(Arrival::CompOnly), 1 => Just(Arrival::EstOnly)];
    vec((seq_step(), (comp_frame(), est_frame(), arrival)), 1..max).prop_map(|v| {
        sequenced(v, |(c, e, _), seq| {
            c.seq = seq;
            e.seq = seq;
        })
    })
}

/// What the supervisor's recorder takes in.
#[derive(Debug, Clone)]
pub enum RecorderInput {
    Truth(TruthFrame),
    Nav(NavFrame),
    Event(EventFrame),
    Coeff(CoeffUpdate),
}

pub fn recorder_inputs(max: usize) -> impl Strategy<Value = Vec<RecorderInput>> {
    let position = || proptest::array::uniform3(-7e6..7e6f64);
    let velocity = || proptest::array::uniform3(-8e3..8e3f64);
    let truth = (position(), velocity(), six(1e-3)).prop_map(|(r_eci_m, v_eci_mps, c0_err_mps2)| TruthFrame {
        r_eci_m,
        v_eci_mps,
        q_body_to_eci: [1.0, 0.0, 0.0, 0.0],
        c0_err_mps2,
        ..Default::default()
    });
    let nav = (position(), velocity(), proptest::array::uniform6(0.0..=1.0f64), any::<u8>(), 0u8..5).prop_map(
        |(r_eci_m, v_eci_mps, weights, isolated, fdi_mode)| NavFrame {
            r_eci_m,
            v_eci_mps,
            q_body_to_eci: [1.0, 0.0, 0.0, 0.0],
            weights,
            isolated,
            fdi_mode,
            ..Default::default()
        },
    );
    let event = (any::<u32>(), 0u32..16, any::<u32>(), number(1.0), number(10.0)).prop_map(|(stage, kind, sensor, value, value2)| {
        EventFrame { stage: stage % 8, kind, sensor: sensor % 9, value, value2, ..Default::default() }
    });
    let item = prop_oneof![
        4 => truth.prop_map(RecorderInput::Truth),
        4 => nav.prop_map(RecorderInput::Nav),
        2 => event.prop_map(RecorderInput::Event),
        1 => coeff_update().prop_map(RecorderInput::Coeff),
    ];
    vec((seq_step(), item), 1..max).prop_map(|v| {
        sequenced(v, |i, seq| match i {
            RecorderInput::Truth(t) => t.seq = seq,
            RecorderInput::Nav(n) => n.seq = seq,
            RecorderInput::Event(e) => e.seq = seq,
            RecorderInput::Coeff(_) => {}
        })
    })
}
