//! Service names and quality of service. Every name sits under `hexad/<run id>/`, and
//! every iceoryx2 file of a run carries the run id as its prefix, so parallel runs and
//! parallel tests never meet.
//!
//! Each pub/sub service has consumers; a producer wakes each consumer through that
//! consumer's own wake event (`wake/<stage>`) after it sends, so a stage blocks on one
//! listener whatever number of inputs it has.

use crate::stage::Stage;

/// A publish/subscribe service of the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSpec {
    pub topic: &'static str,
    /// Publishers admitted: one for every stream of the graph.
    pub max_publishers: usize,
    pub max_subscribers: usize,
    /// Samples (slices) a subscriber can hold before the publisher waits.
    pub buffer_samples: usize,
    /// true: the oldest sample is overwritten when a buffer is full (status streams);
    /// false: the publisher waits (frame streams: nothing is ever dropped).
    pub safe_overflow: bool,
    /// The stages that take this stream (the supervisor counts as one).
    pub consumers: &'static [Stage],
    /// Consumers this stream does not wake: another stream of the same frames, sent
    /// after it, does (a wake-up costs more than the work of a frame here).
    pub woken_by_another: &'static [Stage],
    /// Consumers off the latency path this stream wakes lazily: once enough waits for them
    /// ([`LazyWake`]), not on every send.
    pub woken_lazily: &'static [Stage],
}

/// When a stream wakes a consumer it wakes lazily: before the oldest frame it has not woken
/// it for is [`LazyWake::MAX_WAIT_NS`] old (the producer expects its next send as far
/// after this one as this one came after the last), when [`LazyWake::MAX_SLICES`] slices wait,
/// or the producer's own frame limit is reached (the weigher's: a quarter of the
/// calibration latency, so the compensator never waits on the calibrator's watermark).
/// A wake-up costs 25–50 µs of CPU on the 2-core VM; the calibrator's work per frame is
/// well under a microsecond, and its output is due `update_latency_frames` later.
pub struct LazyWake;

impl LazyWake {
    pub const MAX_WAIT_NS: u64 = 3_000_000;
    /// Half a consumer's buffer: the producer never waits on a consumer it did not wake.
    pub const MAX_SLICES: u32 = 8;
}

/// Frames between two of the calibrator's watermarks, for a compensator allowed to run
/// `update_latency_frames` ahead of the last one: a quarter of that keeps it going. The
/// weigher wakes the calibrator within as many frames (see [`LazyWake`]), so a watermark
/// is never held back by a wake-up.
pub fn watermark_every_frames(update_latency_frames: u64) -> u64 {
    (update_latency_frames / 4).max(1)
}

/// Whether a stream wakes `stage` lazily.
pub fn woken_lazily(stage: Stage) -> bool {
    STREAMS.iter().any(|(_, s)| s.woken_lazily.contains(&stage))
}

/// Age at receipt past which `consumer`'s input frames count as old (see
/// [`crate::frames::Heartbeat`]): [`crate::frames::OLD_INPUT_NS`], plus, for a stage woken
/// lazily, the wait that allows by design. That bound holds while its producer sends at
/// the pace: a late emitter's bursts leave it to its own wait timeout.
pub fn old_input_ns(consumer: Stage) -> u64 {
    crate::frames::OLD_INPUT_NS + if woken_lazily(consumer) { LazyWake::MAX_WAIT_NS } else { 0 }
}

impl ServiceSpec {
    /// The consumers a send wakes.
    pub fn woken(&self) -> Vec<Stage> {
        self.consumers.iter().copied().filter(|s| !self.woken_by_another.contains(s)).collect()
    }
}

const fn stream(topic: &'static str, consumers: &'static [Stage]) -> ServiceSpec {
    ServiceSpec {
        topic,
        max_publishers: 1,
        max_subscribers: 4,
        buffer_samples: 16,
        safe_overflow: false,
        consumers,
        woken_by_another: &[],
        woken_lazily: &[],
    }
}

pub const RAW: ServiceSpec = stream("raw", &[Stage::Compensator]);
/// The supervisor is woken by the navigation output of the same frames.
pub const TRUTH: ServiceSpec = ServiceSpec { woken_by_another: &[Stage::Supervisor], ..stream("truth", &[Stage::Supervisor]) };
/// The calibrator pairs each comp frame with the weigher's estimate of it: the est stream
/// wakes it.
pub const COMP: ServiceSpec =
    ServiceSpec { woken_by_another: &[Stage::Calibrator], ..stream("comp", &[Stage::FdiWeigher, Stage::Calibrator]) };
/// The calibrator is off the latency path: woken lazily.
pub const EST: ServiceSpec = ServiceSpec { woken_lazily: &[Stage::Calibrator], ..stream("est", &[Stage::Navigator, Stage::Calibrator]) };
pub const NAV: ServiceSpec = stream("nav", &[Stage::Supervisor]);
/// Deeper than the frame streams: the calibrator must never wait on the compensator,
/// which may be waiting for the calibrator to drain its comp frames.
pub const COEFF: ServiceSpec = ServiceSpec { buffer_samples: 256, ..stream("coeff", &[Stage::Compensator, Stage::Supervisor]) };
pub const CONTROL: ServiceSpec = ServiceSpec { max_subscribers: 8, ..stream("control", &Stage::GRAPH) };
pub const HEARTBEAT: ServiceSpec = ServiceSpec { max_publishers: 8, buffer_samples: 64, safe_overflow: true, ..stream("heartbeat", &[]) };
pub const EVENTS: ServiceSpec = ServiceSpec { max_publishers: 8, buffer_samples: 256, ..stream("events", &[Stage::Supervisor]) };

/// The supervisor's status telemetry for observers outside the graph (`supervisor top`,
/// [`crate::status`]): safe-overflow and waking no one, so no reader can hold the
/// supervisor up; room for a few observers at once.
pub const STATUS: ServiceSpec = ServiceSpec { max_subscribers: 8, buffer_samples: 2, safe_overflow: true, ..stream("status", &[]) };

/// Every frame stream with the stage that publishes it: the graph's topology.
pub const STREAMS: [(Stage, &ServiceSpec); 6] = [
    (Stage::SensorEmulator, &RAW),
    (Stage::SensorEmulator, &TRUTH),
    (Stage::Compensator, &COMP),
    (Stage::FdiWeigher, &EST),
    (Stage::Navigator, &NAV),
    (Stage::Calibrator, &COEFF),
];

/// The stages whose frame streams `stage` consumes (its inputs' publishers).
pub fn producers_for(stage: Stage) -> Vec<Stage> {
    let mut out: Vec<Stage> = STREAMS.iter().filter(|(_, s)| s.consumers.contains(&stage)).map(|(p, _)| *p).collect();
    out.dedup();
    out
}

/// The stages (the supervisor included) that consume `producer`'s frame streams.
pub fn consumers_of(producer: Stage) -> Vec<Stage> {
    let mut out: Vec<Stage> = STREAMS.iter().filter(|(p, _)| *p == producer).flat_map(|(_, s)| s.consumers.iter().copied()).collect();
    out.sort();
    out.dedup();
    out
}

/// Full service name of a topic in a run.
pub fn service_name(run_id: &str, topic: &str) -> String {
    format!("hexad/{run_id}/{topic}")
}

/// Name of a stage's wake event service.
pub fn wake_name(run_id: &str, stage: Stage) -> String {
    format!("hexad/{run_id}/wake/{}", stage.name())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_consumer_is_woken_by_one_of_the_streams_of_a_frame_and_the_path_by_each() {
        // The emitter → compensator → weigher → navigator → supervisor path wakes each next
        // stage; the supervisor's truth rides on the nav frames, the calibrator's comp
        // frames on the est frames of the same seq.
        for (spec, next) in [(RAW, Stage::Compensator), (COMP, Stage::FdiWeigher), (EST, Stage::Navigator), (NAV, Stage::Supervisor)] {
            assert!(spec.woken().contains(&next), "{}", spec.topic);
        }
        assert!(TRUTH.woken().is_empty());
        assert_eq!(COMP.woken(), [Stage::FdiWeigher]);
        // Lazily is still woken: the calibrator never depends on its timeout alone.
        assert!(EST.woken().contains(&Stage::Calibrator) && EST.woken_lazily == [Stage::Calibrator]);
        for stage in [Stage::Compensator, Stage::FdiWeigher, Stage::Calibrator, Stage::Navigator, Stage::Supervisor] {
            assert!(STREAMS.iter().any(|(_, s)| s.woken().contains(&stage)), "{stage} is never woken");
        }
    }

    #[test]
    fn only_a_lazily_woken_stage_has_a_longer_old_input_limit() {
        for stage in [Stage::Compensator, Stage::FdiWeigher, Stage::Navigator, Stage::Supervisor] {
            assert_eq!(old_input_ns(stage), crate::frames::OLD_INPUT_NS);
        }
        assert_eq!(old_input_ns(Stage::Calibrator), crate::frames::OLD_INPUT_NS + LazyWake::MAX_WAIT_NS);
        assert!(LazyWake::MAX_SLICES as usize * 2 <= EST.buffer_samples);
    }

    #[test]
    fn names_are_under_the_run_prefix() {
        assert_eq!(service_name("r1", RAW.topic), "hexad/r1/raw");
        assert_eq!(wake_name("r1", Stage::FdiWeigher), "hexad/r1/wake/fdi-weigher");
    }

    #[test]
    fn frame_streams_never_overflow_and_have_one_publisher() {
        for s in [RAW, TRUTH, COMP, EST, NAV, COEFF, CONTROL, EVENTS] {
            assert!(!s.safe_overflow, "{}", s.topic);
            assert_eq!(s.max_publishers, if s.topic == "events" { 8 } else { 1 });
            assert!(s.consumers.len() <= s.max_subscribers);
        }
    }

    /// The coefficient stream must never make the calibrator wait on the compensator, which
    /// may itself be waiting for the calibrator to drain its comp frames (a deadlock). While
    /// the compensator waits, the calibrator works off at most the comp frames its buffer
    /// holds, and sends at most two coefficient frames for each (a watermark every frame
    /// at the smallest update latency, `watermark_every_frames`, and an update): twice the
    /// comp buffer must fit.
    #[test]
    fn the_coefficient_stream_holds_what_the_calibrator_sends_while_the_compensator_waits() {
        assert_eq!(watermark_every_frames(1), 1, "a watermark every frame at the least");
        // A quarter of the latency the compensator may run ahead (the default 128: 32).
        assert_eq!([watermark_every_frames(3), watermark_every_frames(128), watermark_every_frames(1000)], [1, 32, 250]);
        assert!(COEFF.buffer_samples >= 2 * COMP.buffer_samples, "{} against {}", COEFF.buffer_samples, COMP.buffer_samples);
    }

    /// Every stage of the graph beats on the one heartbeat stream (a publisher each), and
    /// no stage ever waits for the supervisor to read its beats: a supervisor gone or slow
    /// must not stop the flight (BU-10) — so the stream overflows, keeping the newest.
    #[test]
    fn every_stage_beats_on_the_heartbeat_stream_and_none_waits_for_it() {
        assert!(HEARTBEAT.safe_overflow);
        assert!(
            HEARTBEAT.max_publishers >= Stage::GRAPH.len(),
            "{} publishers for {} stages",
            HEARTBEAT.max_publishers,
            Stage::GRAPH.len()
        );
        assert!(HEARTBEAT.woken().is_empty(), "the supervisor reads beats on its own pace");
    }

    #[test]
    fn the_status_service_never_waits_for_an_observer_and_wakes_none() {
        // The supervisor alone publishes; observers (8 at most) lose old statuses rather than
        // hold it up; a status is a whole picture, so two queued are plenty.
        assert!(STATUS.safe_overflow);
        assert!(STATUS.woken().is_empty() && STATUS.consumers.is_empty());
        assert_eq!((STATUS.max_publishers, STATUS.max_subscribers, STATUS.buffer_samples), (1, 8, 2));
        assert_eq!(service_name("r1", STATUS.topic), "hexad/r1/status");
        assert!(!STREAMS.iter().any(|(_, s)| s.topic == STATUS.topic), "not a frame stream of the graph");
    }
}

#[cfg(test)]
mod topology_tests {
    use super::*;

    #[test]
    fn the_topology_is_the_graph_of_the_design() {
        assert_eq!(producers_for(Stage::SensorEmulator), []);
        assert_eq!(producers_for(Stage::Compensator), [Stage::SensorEmulator, Stage::Calibrator]);
        assert_eq!(producers_for(Stage::FdiWeigher), [Stage::Compensator]);
        assert_eq!(producers_for(Stage::Calibrator), [Stage::Compensator, Stage::FdiWeigher]);
        assert_eq!(producers_for(Stage::Navigator), [Stage::FdiWeigher]);
        assert_eq!(consumers_of(Stage::Compensator), [Stage::FdiWeigher, Stage::Calibrator]);
        assert_eq!(consumers_of(Stage::SensorEmulator), [Stage::Compensator, Stage::Supervisor]);
    }
}
