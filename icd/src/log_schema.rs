//! The flight log's view of the frames (DESIGN §11): each stream's topic, its `ros2msg`
//! schema text and the rule that gives every frame its MCAP `sequence` and `log_time`.
//!
//! A viewer (Foxglove, Lichtblick, PlotJuggler) decodes a message from the schema text
//! alone, so that text must describe the frame's bytes exactly. A `#[repr(C)]` frame whose
//! every padding byte is a named field is little-endian CDR (XCDR1, the ROS 2 encoding:
//! each primitive aligned to its own size from the start of the data, fixed arrays
//! without a length) byte for byte. The field tables below are checked against the
//! structs three ways: at compile time each field's Rust type must be the one the table
//! names (a table that says `u32` for a `u64` does not build) and the fields' sizes must
//! add up to the struct's size (no hidden padding); the tests compute every field's CDR
//! offset from the generated text and compare it with `offset_of!`.

use crate::frames::*;

/// A primitive of a frame's field, as ROS 2 names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Primitive {
    U8,
    U32,
    U64,
    I64,
    F64,
}

impl Primitive {
    pub fn ros2_name(self) -> &'static str {
        match self {
            Primitive::U8 => "uint8",
            Primitive::U32 => "uint32",
            Primitive::U64 => "uint64",
            Primitive::I64 => "int64",
            Primitive::F64 => "float64",
        }
    }

    pub const fn size(self) -> usize {
        match self {
            Primitive::U8 => 1,
            Primitive::U32 => 4,
            Primitive::U64 | Primitive::I64 | Primitive::F64 => 8,
        }
    }

    pub fn from_ros2_name(name: &str) -> Option<Primitive> {
        [Primitive::U8, Primitive::U32, Primitive::U64, Primitive::I64, Primitive::F64].into_iter().find(|p| p.ros2_name() == name)
    }
}

/// One field of a frame: its name in the schema (a Rust `_pad` is `pad`: ROS 2 names
/// start with a letter), primitive, array length (None: a scalar) and byte offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub primitive: Primitive,
    pub len: Option<usize>,
    pub offset: usize,
}

impl Field {
    pub const fn size(&self) -> usize {
        self.primitive.size()
            * match self.len {
                Some(n) => n,
                None => 1,
            }
    }
}

/// A frame as the flight log writes it.
///
/// # Safety
/// The implementor is `#[repr(C)]`, `Copy`, holds only integers and floats (every bit
/// pattern is a value) and has no padding outside its named fields, so its bytes can be
/// read from and written to a message as they are. The `log_frame!` macro checks the
/// last two at compile time.
pub unsafe trait LogFrame: Copy + Default + 'static {
    /// The stream's name under `/hexad/` (the MCAP topic is `/hexad/<stream>`).
    const STREAM: &'static str;
    /// The schema's name, `hexad_msgs/msg/<Type>` as ROS 2 tools expect.
    const SCHEMA_NAME: &'static str;
    /// Every field in memory order.
    const FIELDS: &'static [Field];

    /// The MCAP `sequence`: the frame's `seq` where it has one (see each implementation).
    fn log_sequence(&self) -> u64;
    /// The MCAP `log_time` and `publish_time`: flight time (ns), never the wall clock;
    /// `dt_ns` is the scenario's sample period, for frames that count samples instead.
    fn log_time_ns(&self, dt_ns: u64) -> u64;

    /// The frame's bytes.
    fn bytes(&self) -> &[u8] {
        // SAFETY: the trait's contract: a plain repr(C) value without hidden padding.
        unsafe { std::slice::from_raw_parts((self as *const Self).cast::<u8>(), std::mem::size_of::<Self>()) }
    }

    /// A frame from exactly `size_of::<Self>()` bytes (None: any other length).
    fn from_bytes(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != std::mem::size_of::<Self>() {
            return None;
        }
        // SAFETY: the length is the frame's and every bit pattern is a value of it
        // (the trait's contract); the read does not assume alignment.
        Some(unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) })
    }

    /// The `ros2msg` schema text, one `type name` line per field.
    fn msg_text() -> String {
        let mut text = format!("# {} (hexad flight log, DESIGN §11): the frame's own bytes, little-endian CDR\n", Self::SCHEMA_NAME);
        for f in Self::FIELDS {
            match f.len {
                Some(n) => text += &format!("{}[{n}] {}\n", f.primitive.ros2_name(), f.name),
                None => text += &format!("{} {}\n", f.primitive.ros2_name(), f.name),
            }
        }
        text
    }
}

/// The primitive and array length of a field's Rust type.
trait FieldType {
    const PRIMITIVE: Primitive;
    const LEN: Option<usize>;
}

macro_rules! primitive {
    ($($t:ty => $p:ident),*) => { $(
        impl FieldType for $t { const PRIMITIVE: Primitive = Primitive::$p; const LEN: Option<usize> = None; }
        impl<const N: usize> FieldType for [$t; N] { const PRIMITIVE: Primitive = Primitive::$p; const LEN: Option<usize> = Some(N); }
    )* };
}
primitive!(u8 => U8, u32 => U32, u64 => U64, i64 => I64, f64 => F64);

/// The field type of `field` in a value of type `T` (used only by the macro, to take a
/// field's type from the struct itself rather than from the table).
const fn field_of<T, F: FieldType>(_: fn(&T) -> &F) -> (Primitive, Option<usize>) {
    (F::PRIMITIVE, F::LEN)
}

macro_rules! log_frame {
    ($t:ident, $stream:literal, sequence: |$f:ident, $dt:ident| $seq:expr, log_time: $time:expr, [$($field:ident $(as $schema_name:ident)?),* $(,)?]) => {
        unsafe impl LogFrame for $t {
            const STREAM: &'static str = $stream;
            const SCHEMA_NAME: &'static str = concat!("hexad_msgs/msg/", stringify!($t));
            const FIELDS: &'static [Field] = &[$({
                let (primitive, len) = field_of::<$t, _>(|f: &$t| &f.$field);
                Field { name: log_frame!(@name $field $($schema_name)?), primitive, len, offset: core::mem::offset_of!($t, $field) }
            }),*];
            fn log_sequence(&self) -> u64 {
                let $f = self;
                $seq
            }
            #[allow(unused_variables)]
            fn log_time_ns(&self, $dt: u64) -> u64 {
                let $f = self;
                $time
            }
        }
        // Every byte of the frame is one of the fields listed: nothing hidden, nothing twice.
        const _: () = {
            let fields = <$t as LogFrame>::FIELDS;
            let (mut i, mut end) = (0, 0);
            while i < fields.len() {
                assert!(fields[i].offset == end, concat!(stringify!($t), ": a field is missing from its log table, or out of order"));
                end += fields[i].size();
                i += 1;
            }
            assert!(end == core::mem::size_of::<$t>(), concat!(stringify!($t), ": trailing padding or a missing field"));
        };
    };
    (@name $field:ident) => { stringify!($field) };
    (@name $field:ident $schema_name:ident) => { stringify!($schema_name) };
}

log_frame!(RawFrame, "raw", sequence: |f, dt| f.seq, log_time: f.t_ns, [seq, t_ns, t_emit_ns, dt_ns, accel_mps2, gyro_rad]);
log_frame!(TruthFrame, "truth", sequence: |f, dt| f.seq, log_time: f.t_ns, [
    seq, t_ns, t_emit_ns, r_eci_m, v_eci_mps, q_body_to_eci, f_body_mps2, mass_kg,
    c0_err_mps2, c1_err, c2_err_per_mps2, powered, _pad as pad,
]);
log_frame!(CompFrame, "comp", sequence: |f, dt| f.seq, log_time: f.t_ns, [
    seq, t_ns, t_emit_ns, dt_ns, accel_mps2, gyro_rad, coeff_version, valid, condemned, _pad as pad,
]);
log_frame!(EstFrame, "est", sequence: |f, dt| f.seq, log_time: f.t_ns, [
    seq, t_ns, t_emit_ns, dt_ns, f_body_mps2, gyro_rad, weights, fault_estimate_mps2, parity_chi2,
    used, isolated, blamed, mode, detected, suspects, _pad as pad,
]);
log_frame!(NavFrame, "nav", sequence: |f, dt| f.seq, log_time: f.t_ns, [
    seq, t_ns, t_emit_ns, dt_ns, r_eci_m, v_eci_mps, q_body_to_eci, weights, isolated, fdi_mode, coasting, _pad as pad,
]);
// An update has no flight time of its own: it is decided once the calibrator has worked
// through `watermark_seq` frames.
log_frame!(CoeffUpdate, "coeff", sequence: |f, dt| f.watermark_seq, log_time: f.watermark_seq * dt, [
    watermark_seq, effective_seq, t_emit_ns, version, sensors, condemn, _pad as pad, dc0_mps2, dc1, dc2_per_mps2,
]);
log_frame!(EventFrame, "events", sequence: |f, dt| f.seq, log_time: f.t_ns, [seq, t_ns, stage, kind, sensor, number, value, value2]);
// A heartbeat tells how far its stage is: its flight time is that of its next frame.
log_frame!(Heartbeat, "heartbeat", sequence: |f, dt| f.frames_done, log_time: f.frames_done * dt, [
    stage, state, pid, attached, frames_done, frames_in, frames_out, deadline_misses, t_mono_ns,
    input_frames, input_frames_old, allocations,
]);
// A command names the frame it takes effect at (0 for Go, Shutdown and the like).
log_frame!(ControlFrame, "control", sequence: |f, dt| f.seq, log_time: f.seq * dt, [kind, target, seq, arg]);

/// The MCAP topic of a stream.
pub fn topic<T: LogFrame>() -> String {
    format!("/hexad/{}", T::STREAM)
}

/// Every stream of a flight log with its schema name, in the order a recorder opens them.
pub const STREAMS: [&str; 9] = ["raw", "truth", "comp", "est", "nav", "coeff", "events", "heartbeat", "control"];

/// The streams whose `sequence` is the sample index: one message per sample, 0, 1, 2, …
/// (where a log's gaps are looked for).
pub const SAMPLE_STREAMS: [&str; 5] = ["raw", "truth", "comp", "est", "nav"];

#[cfg(test)]
#[path = "log_schema_tests.rs"]
mod tests;
