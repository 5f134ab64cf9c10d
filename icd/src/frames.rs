//! Frames: the unit of every contract between stages (DESIGN §2).
//!
//! Every frame is `#[repr(C)]`, holds no pointer and no heap memory, and is written in
//! place into loaned shared memory. Each carries `seq` (the sensor sample index), `t_ns`
//! (simulation time at the end of the sample interval) and `t_emit_ns` (the monotonic
//! clock when the sensor-emulator emitted the sample, copied downstream unchanged) so
//! end-to-end latency is measured where a frame is consumed. Sizes and alignments are
//! asserted at compile time: a change of layout is a change of contract and must be
//! deliberate (bump the `type_name` version with it).

use crate::{ACCELS, GYROS};
use iceoryx2::prelude::ZeroCopySend;

/// One bit per accelerometer: bit `i` is sensor `i + 1` in the paper's numbering.
pub type SensorMask = u8;
/// Every accelerometer of the hexad.
pub const ALL_ACCELS: SensorMask = 0b11_1111;

/// A sample of the inertial measurement unit as the sensors deliver it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.RawFrame.v1")]
pub struct RawFrame {
    pub seq: u64,
    pub t_ns: u64,
    pub t_emit_ns: u64,
    /// Length of the sample interval.
    pub dt_ns: u64,
    /// Accelerometer outputs: the measured mean specific force along each sensing axis
    /// over the sample interval, through the sensor's error model (c0, c1, c2, noise,
    /// quantization).
    pub accel_mps2: [f64; ACCELS],
    /// Gyro outputs: the measured angle increment about each gyro axis over the interval.
    pub gyro_rad: [f64; GYROS],
}

/// What really happened, for the report only (no stage but the supervisor reads it).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("hexad.TruthFrame.v1")]
pub struct TruthFrame {
    pub seq: u64,
    pub t_ns: u64,
    pub t_emit_ns: u64,
    pub r_eci_m: [f64; 3],
    pub v_eci_mps: [f64; 3],
    /// Body-to-ECI attitude quaternion, scalar first.
    pub q_body_to_eci: [f64; 4],
    /// True mean specific force in body axes over the interval.
    pub f_body_mps2: [f64; 3],
    pub mass_kg: f64,
    /// True accelerometer coefficients minus the ground calibration, per sensor.
    pub c0_err_mps2: [f64; ACCELS],
    pub c1_err: [f64; ACCELS],
    pub c2_err_per_mps2: [f64; ACCELS],
    /// 1 while an engine burns.
    pub powered: u32,
    pub _pad: u32,
}

/// A sample after compensation of the accelerometer error model.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.CompFrame.v1")]
pub struct CompFrame {
    pub seq: u64,
    pub t_ns: u64,
    pub t_emit_ns: u64,
    pub dt_ns: u64,
    /// Compensated specific force along each sensing axis.
    pub accel_mps2: [f64; ACCELS],
    /// Gyro increments, passed through (the navigator's raw gyro input).
    pub gyro_rad: [f64; GYROS],
    /// Version of the coefficient set applied (0 = ground calibration only).
    pub coeff_version: u32,
    /// Sensors whose sample is usable (finite, in range).
    pub valid: SensorMask,
    /// Sensors the calibrator found beyond correction: out of the solution for good.
    pub condemned: SensorMask,
    pub _pad: [u8; 2],
}

/// Operating mode of the detection/isolation logic, by number of sensors in use.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FdiMode {
    /// Five or six sensors: detection and isolation.
    DetectIsolate = 0,
    /// Four sensors: a fault can be detected but not attributed.
    DetectOnly = 1,
    /// Three sensors: a solution but no consistency check at all.
    NoDetection = 2,
    /// Fewer than three sensors: no specific-force solution.
    NoSolution = 3,
}

impl FdiMode {
    pub fn for_sensor_count(n: u32) -> FdiMode {
        match n {
            5.. => FdiMode::DetectIsolate,
            4 => FdiMode::DetectOnly,
            3 => FdiMode::NoDetection,
            _ => FdiMode::NoSolution,
        }
    }

    pub fn from_code(code: u8) -> FdiMode {
        match code {
            0 => FdiMode::DetectIsolate,
            1 => FdiMode::DetectOnly,
            2 => FdiMode::NoDetection,
            _ => FdiMode::NoSolution,
        }
    }
}

/// The specific-force estimate of the fdi-weigher with its integrity state.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.EstFrame.v1")]
pub struct EstFrame {
    pub seq: u64,
    pub t_ns: u64,
    pub t_emit_ns: u64,
    pub dt_ns: u64,
    /// (Weighted) least-squares specific force in body axes.
    pub f_body_mps2: [f64; 3],
    /// Gyro increments, passed through.
    pub gyro_rad: [f64; GYROS],
    /// Weight of each sensor in the solution (0 for an isolated or invalid sensor).
    pub weights: [f64; ACCELS],
    /// Each sensor's error estimated against the others: its LSE residual / (1 − P_ii).
    pub fault_estimate_mps2: [f64; ACCELS],
    /// Parity test statistic pᵀp/σ² (χ² with n − 3 degrees of freedom when fault-free).
    pub parity_chi2: f64,
    /// Sensors in the solution of this frame.
    pub used: SensorMask,
    /// Sensors isolated (by detection logic or by command).
    pub isolated: SensorMask,
    /// Sensor the parity test blames in this frame (1..6), 0 if none.
    pub blamed: u8,
    /// [`FdiMode`] code.
    pub mode: u8,
    /// 1 if the parity test fired in this frame.
    pub detected: u8,
    /// Sensors the fault attribution holds at fault; `fault_estimate_mps2` is their error
    /// (and 0 for every other sensor) in the proposed scheme.
    pub suspects: SensorMask,
    pub _pad: [u8; 2],
}

/// The navigator's output.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("hexad.NavFrame.v1")]
pub struct NavFrame {
    pub seq: u64,
    pub t_ns: u64,
    pub t_emit_ns: u64,
    pub dt_ns: u64,
    pub r_eci_m: [f64; 3],
    pub v_eci_mps: [f64; 3],
    /// Body-to-ECI attitude quaternion, scalar first.
    pub q_body_to_eci: [f64; 4],
    /// Weights the solution of this frame was made with (from the est frame).
    pub weights: [f64; ACCELS],
    pub isolated: SensorMask,
    /// [`FdiMode`] code of the est frame.
    pub fdi_mode: u8,
    /// 1 when no specific force was available and the navigator coasted on gravity.
    pub coasting: u8,
    pub _pad: [u8; 5],
}

/// The calibrator's word to the compensator: how far it has worked (always), and a new
/// in-flight coefficient set effective from a named frame (when `sensors` or `condemn` is
/// not empty).
///
/// The loop is deterministic because of `watermark_seq`: the calibrator has worked on
/// every frame before it, and any update it issues later takes effect at or after
/// `watermark_seq + latency`; the compensator compensates frame s only once it holds a
/// watermark w with s < w + latency.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("hexad.CoeffUpdate.v2")]
pub struct CoeffUpdate {
    /// Every frame before this one has been worked on by the calibrator.
    pub watermark_seq: u64,
    /// The update applies from this frame on (inclusive), exactly.
    pub effective_seq: u64,
    pub t_emit_ns: u64,
    /// Strictly increasing; the compensator rejects anything not newer than what it has.
    pub version: u32,
    /// Sensors whose coefficients this update changes (0: a watermark only).
    pub sensors: SensorMask,
    /// Sensors found beyond correction (past the isolation limit): isolate them for good.
    pub condemn: SensorMask,
    pub _pad: [u8; 2],
    /// Corrections to add to the ground calibration (total, not incremental).
    pub dc0_mps2: [f64; ACCELS],
    pub dc1: [f64; ACCELS],
    pub dc2_per_mps2: [f64; ACCELS],
}

impl CoeffUpdate {
    /// A decision (coefficients changed or sensors condemned), not a watermark only.
    pub fn is_decision(&self) -> bool {
        self.sensors != 0 || self.condemn != 0
    }
}

/// State of a stage as its heartbeat tells it.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StageState {
    Starting = 0,
    /// Every port is created; waiting for the supervisor's go.
    Ready = 1,
    Running = 2,
    /// The last frame of the flight is done.
    Done = 3,
    Failed = 4,
    /// Running, but held in a send by a full consumer (alive: it still beats).
    Blocked = 5,
}

impl StageState {
    pub fn from_code(code: u32) -> StageState {
        match code {
            1 => StageState::Ready,
            2 => StageState::Running,
            3 => StageState::Done,
            5 => StageState::Blocked,
            4 => StageState::Failed,
            _ => StageState::Starting,
        }
    }
}

/// Every stage's periodic sign of life.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.Heartbeat.v2")]
pub struct Heartbeat {
    /// [`crate::stage::Stage`] code.
    pub stage: u32,
    /// [`StageState`] code.
    pub state: u32,
    pub pid: u32,
    /// The generation of the last Attach command the stage carried out.
    pub attached: u32,
    /// Frames finished (the next frame the stage will work on is this number).
    pub frames_done: u64,
    pub frames_in: u64,
    pub frames_out: u64,
    /// Frames emitted later than their deadline (realtime pace, sensor-emulator).
    pub deadline_misses: u64,
    pub t_mono_ns: u64,
    /// Input frames taken in, and how many of them were older than the stage's limit
    /// ([`OLD_INPUT_NS`]; more for a stage woken lazily, see
    /// [`crate::services::old_input_ns`]) at receipt (monotonic clock − `t_emit_ns`): where that share jumps between a producer
    /// and its consumer, the consumer is late to take its frames (slow, or stopped).
    pub input_frames: u64,
    pub input_frames_old: u64,
    /// Heap allocations the process has made so far (`bus::alloc`): over the steady state
    /// of a flight it must not move (DESIGN §12).
    pub allocations: u64,
}

/// Age at receipt past which an input frame counts as old (see [`Heartbeat`]): ten
/// times a hop's cost across cores here, a third of a sample period at 400 Hz.
pub const OLD_INPUT_NS: u64 = 1_000_000;

/// Commands from the supervisor.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControlKind {
    None = 0,
    /// Start the flight: every port of the graph exists.
    Go = 1,
    /// The flight is over and every consumer has finished: release the ports and exit.
    Shutdown = 2,
    /// A consumer was restarted: send every stream frame from `seq` on again (repeats are
    /// dropped by the consumers that had them).
    Replay = 3,
    /// Degraded mode: the calibrator is gone; compensate without waiting for it.
    CalibrationOff = 4,
    /// A peer was restarted: attach every port to its new connections now, then beat with
    /// the command's `seq` as the attach generation.
    Attach = 5,
    /// A consumer died: stop producing until the Replay that follows its restart (which
    /// releases the hold), so nothing is sent into a connection it has not attached to.
    Hold = 6,
    /// Operator command for the weigher: `seq` the frame it takes effect at, `arg` the
    /// [`OperatorCommand`] code.
    Operator = 7,
    /// A supervisor started again has taken the flight over (DESIGN §12): `arg` its pid,
    /// the process the stages now watch. An Attach follows.
    Adopt = 8,
    /// Send every event kept from number `seq` on again (the supervisor that adopted the
    /// flight missed them while it was away).
    ReplayEvents = 9,
    /// Fault injection (a scenario's `spin` process fault, the `spin-<stage>-rt` drills):
    /// the stage's thread spins without end at its priority, as a stage caught in an
    /// endless loop would. Only a scenario's process fault sends it.
    Spin = 10,
}

impl ControlKind {
    pub fn from_code(code: u32) -> ControlKind {
        match code {
            1 => ControlKind::Go,
            2 => ControlKind::Shutdown,
            3 => ControlKind::Replay,
            4 => ControlKind::CalibrationOff,
            5 => ControlKind::Attach,
            6 => ControlKind::Hold,
            7 => ControlKind::Operator,
            8 => ControlKind::Adopt,
            9 => ControlKind::ReplayEvents,
            10 => ControlKind::Spin,
            _ => ControlKind::None,
        }
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hexad.Control.v1")]
pub struct ControlFrame {
    /// [`ControlKind`] code.
    pub kind: u32,
    /// The stage it is for ([`crate::stage::Stage`] code), 0 for every stage.
    pub target: u32,
    /// Frame from which the command takes effect, where it matters.
    pub seq: u64,
    pub arg: i64,
}

impl ControlFrame {
    /// A command for one stage (`None`: for every stage).
    pub fn command(kind: ControlKind, target: Option<crate::stage::Stage>, seq: u64) -> ControlFrame {
        ControlFrame { kind: kind as u32, target: target.map_or(0, |s| s as u32), seq, arg: 0 }
    }

    pub fn kind(&self) -> ControlKind {
        ControlKind::from_code(self.kind)
    }

    /// Whether `stage` is to act on it.
    pub fn is_for(&self, stage: crate::stage::Stage) -> bool {
        self.target == 0 || self.target == stage as u32
    }
}

/// What an operator can tell the weigher during a flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorCommand {
    /// Take accelerometer `k` (0-based) out of the solution.
    Isolate(usize),
    /// Put it back (also undoing a classical isolation).
    Reinstate(usize),
    /// The proposed scheme (weighted LSE) if true, the classical one if false.
    Weighted(bool),
}

impl OperatorCommand {
    /// `arg` of an Operator control frame: 1x isolate, 2x reinstate, 30/31 scheme.
    pub fn code(self) -> i64 {
        match self {
            OperatorCommand::Isolate(k) => 10 + k as i64,
            OperatorCommand::Reinstate(k) => 20 + k as i64,
            OperatorCommand::Weighted(w) => 30 + w as i64,
        }
    }

    pub fn from_code(code: i64) -> Option<OperatorCommand> {
        match code {
            10..=15 => Some(OperatorCommand::Isolate((code - 10) as usize)),
            20..=25 => Some(OperatorCommand::Reinstate((code - 20) as usize)),
            30 | 31 => Some(OperatorCommand::Weighted(code == 31)),
            _ => None,
        }
    }

    /// The scenario's commands, each with the frame it takes effect at, in order.
    pub fn from_scenario(s: &crate::scenario::Scenario) -> Vec<(u64, OperatorCommand)> {
        use crate::scenario::{CommandAction, SchemeName};
        let mut out: Vec<(u64, OperatorCommand)> = s
            .commands
            .iter()
            .filter_map(|c| {
                let seq = (c.at_s * s.rate_hz as f64).round() as u64;
                let k = c.sensor.map(|k| k as usize - 1);
                let cmd = match c.action {
                    CommandAction::Isolate => OperatorCommand::Isolate(k?),
                    CommandAction::Reinstate => OperatorCommand::Reinstate(k?),
                    CommandAction::Scheme => OperatorCommand::Weighted(c.scheme? == SchemeName::Proposed),
                };
                Some((seq, cmd))
            })
            .collect();
        out.sort_by_key(|(seq, _)| *seq);
        out
    }
}

/// Event kinds of the report (DESIGN §7), as the stages raise them.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    Detected = 1,
    Isolated = 2,
    Reinstated = 3,
    WeightChange = 4,
    CoeffUpdate = 5,
    CoeffRejected = 6,
    Restart = 7,
    DeadlineMiss = 8,
    FrameGap = 9,
    BadFrame = 10,
    /// The weigher switched scheme on an operator command (hexad addition).
    Reconfigured = 11,
    /// Two explanations of the parity residual within noise of each other; neither is
    /// acted on (hexad addition). `value` and `value2`: the two suspect masks.
    Ambiguous = 12,
}

impl EventKind {
    pub const ALL: [EventKind; 12] = [
        EventKind::Detected,
        EventKind::Isolated,
        EventKind::Reinstated,
        EventKind::WeightChange,
        EventKind::CoeffUpdate,
        EventKind::CoeffRejected,
        EventKind::Restart,
        EventKind::DeadlineMiss,
        EventKind::FrameGap,
        EventKind::BadFrame,
        EventKind::Reconfigured,
        EventKind::Ambiguous,
    ];

    /// The name used in `report.json`.
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Detected => "detected",
            EventKind::Isolated => "isolated",
            EventKind::Reinstated => "reinstated",
            EventKind::WeightChange => "weight_change",
            EventKind::CoeffUpdate => "coeff_update",
            EventKind::CoeffRejected => "coeff_rejected",
            EventKind::Restart => "restart",
            EventKind::DeadlineMiss => "deadline_miss",
            EventKind::FrameGap => "frame_gap",
            EventKind::BadFrame => "bad_frame",
            EventKind::Reconfigured => "reconfigured",
            EventKind::Ambiguous => "ambiguous",
        }
    }

    pub fn from_code(code: u32) -> Option<EventKind> {
        EventKind::ALL.into_iter().find(|k| *k as u32 == code)
    }
}

/// Something a stage noticed, for the flight's event log.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[type_name("hexad.Event.v2")]
pub struct EventFrame {
    pub seq: u64,
    pub t_ns: u64,
    /// [`crate::stage::Stage`] code of the stage that raised it.
    pub stage: u32,
    /// [`EventKind`] code.
    pub kind: u32,
    /// Sensor concerned (1..6), 0 if none.
    pub sensor: u32,
    /// How many events the raising process sent before this one (0, 1, 2, …): a consumer
    /// that missed some sees the gap, and a replay's repeats are told apart (DESIGN §12: a
    /// supervisor started again asks each stage for the events it missed).
    pub number: u32,
    /// Kind-specific figures (see the raising stage's design note).
    pub value: f64,
    pub value2: f64,
}

impl EventFrame {
    pub fn new(kind: EventKind, stage: crate::stage::Stage, seq: u64, t_ns: u64) -> Self {
        EventFrame { seq, t_ns, stage: stage as u32, kind: kind as u32, ..Default::default() }
    }

    pub fn with_sensor(mut self, sensor_index: usize) -> Self {
        self.sensor = sensor_index as u32 + 1;
        self
    }

    pub fn with_values(mut self, value: f64, value2: f64) -> Self {
        self.value = value;
        self.value2 = value2;
        self
    }
}

/// Monotonic clock in nanoseconds (CLOCK_MONOTONIC is shared by every process of the machine,
/// so stamps taken in one process can be compared in another).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec into memory we own.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Asserts a frame's size and alignment at compile time (the status frames' too).
macro_rules! assert_layout {
    ($t:ty, $size:expr, $align:expr) => {
        const _: () = assert!(core::mem::size_of::<$t>() == $size);
        const _: () = assert!(core::mem::align_of::<$t>() == $align);
    };
}
pub(crate) use assert_layout;
assert_layout!(RawFrame, 104, 8);
assert_layout!(TruthFrame, 288, 8);
assert_layout!(CompFrame, 112, 8);
assert_layout!(EstFrame, 192, 8);
assert_layout!(NavFrame, 168, 8);
assert_layout!(CoeffUpdate, 176, 8);
assert_layout!(Heartbeat, 80, 8);
assert_layout!(ControlFrame, 24, 8);
assert_layout!(EventFrame, 48, 8);

#[cfg(test)]
mod tests;

/// A frame of a stream: it knows its place in the flight.
pub trait Sequenced {
    fn seq(&self) -> u64;
    /// When the sample was emitted (monotonic ns; 0: not a sample's frame).
    fn t_emit_ns(&self) -> u64 {
        0
    }
}

macro_rules! sequenced {
    ($($t:ty),*) => { $(impl Sequenced for $t {
        fn seq(&self) -> u64 { self.seq }
        fn t_emit_ns(&self) -> u64 { self.t_emit_ns }
    })* };
}
sequenced!(RawFrame, TruthFrame, CompFrame, EstFrame, NavFrame);

impl Sequenced for EventFrame {
    fn seq(&self) -> u64 {
        self.seq
    }
}

pub use crate::guard::{SeqGuard, SeqVerdict};
