//! What `supervisor bench` measures hexad against, and the helpers it measures with.
//!
//! * [`chain`] — the bare transport: a chain of iceoryx2 hops through relay processes
//!   that do no work (`hexad-relay`), as many hops as the graph's path from the emitter
//!   to the navigator's output, the same frames, slices, back-pressure and wake-ups.
//! * [`cpu`] — CPU time of a process or thread, from the kernel.
//! * [`placement`] — where processes run: unpinned, all on one core, split over two.
//!
//! The kernels' criterion benchmarks are in `benches/kernels.rs`.

pub mod chain;
pub mod cpu;
pub mod placement;
