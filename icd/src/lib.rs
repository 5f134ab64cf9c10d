//! The interface control document of hexad: everything two processes must agree on.
//!
//! * [`frames`] — the fixed-layout frames that cross iceoryx2 shared memory.
//! * [`services`] — service names under a per-run prefix, and their quality of service.
//! * [`scenario`] — the scenario file (DESIGN §7), parsed strictly.
//! * [`calibration`] — the ground calibration (initialization) file.
//! * [`campaign`] — the Monte Carlo campaign file (DESIGN §10).
//! * [`guard`] — what a stage admits of its input frames (seq, interval, finite values).
//! * [`input`] — strict parsing of every input file: errors name file, field path, what is allowed.
//! * [`log_schema`] — the flight log's topics, ros2msg schemas and message times (DESIGN §11).
//! * [`run`] — what the supervisor hands every stage at launch.
//! * [`rt`] — the real-time profile: each process's scheduling and cores.
//! * [`geometry`] — the skewed hexad of accelerometers and the gyro triad.
//! * [`earth`] — the Earth model (constants, J2 gravity) and orbital elements.
//! * [`source`] — where a flight's sensor samples come from (emulator, log, UDP).
//! * [`stage`] — the names of the processes of the graph.
//! * [`status`] — the supervisor's status telemetry for observers (`supervisor top`).

pub mod calibration;
pub mod campaign;
pub mod earth;
pub mod frames;
pub mod geometry;
pub mod guard;
pub mod input;
pub mod log_schema;
pub mod packet;
pub mod rt;
pub mod run;
pub mod scenario;
pub mod services;
pub mod source;
pub mod stage;
pub mod status;

/// Number of accelerometers in the hexad.
pub const ACCELS: usize = 6;
/// Number of gyros in the triad.
pub const GYROS: usize = 3;
/// Standard gravity, the unit behind every g, mg and µg in the contracts.
pub const G0_MPS2: f64 = 9.80665;
/// One micro-g in m/s².
pub const UG_MPS2: f64 = 1e-6 * G0_MPS2;
/// One milli-g in m/s².
pub const MG_MPS2: f64 = 1e-3 * G0_MPS2;
