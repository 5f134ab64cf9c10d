use super::*;

#[test]
fn event_kinds_round_trip_and_match_the_report_names() {
    for k in EventKind::ALL {
        assert_eq!(EventKind::from_code(k as u32), Some(k));
    }
    let names: Vec<_> = EventKind::ALL.iter().map(|k| k.name()).collect();
    assert_eq!(
        names,
        [
            "detected",
            "isolated",
            "reinstated",
            "weight_change",
            "coeff_update",
            "coeff_rejected",
            "restart",
            "deadline_miss",
            "frame_gap",
            "bad_frame",
            // hexad additions: an operator's scheme switch, an ambiguous residual.
            "reconfigured",
            "ambiguous"
        ]
    );
}

/// An event names its sensor 1-based (as the report and DESIGN §5 do), whichever stage
/// raises it, and carries its stage, kind, seq, time and figures as given.
#[test]
fn an_event_names_its_sensor_from_one() {
    let e = EventFrame::new(EventKind::Isolated, crate::stage::Stage::FdiWeigher, 7, 9).with_sensor(0).with_values(1.5, -2.0);
    assert_eq!((e.sensor, e.seq, e.t_ns, e.value, e.value2), (1, 7, 9, 1.5, -2.0));
    assert_eq!((e.stage, e.kind), (crate::stage::Stage::FdiWeigher as u32, EventKind::Isolated as u32));
    assert_eq!(e.with_sensor(5).sensor, 6);
}

/// The integrity mode goes by the sensors in use (five or more: detect and isolate; four:
/// detect; three: solve only; fewer: no solution) and reaches the navigator as itself
/// through its code in the estimate frame.
#[test]
fn the_fdi_mode_follows_the_sensor_count_and_crosses_as_its_code() {
    let modes: Vec<FdiMode> = (0..=6).rev().map(FdiMode::for_sensor_count).collect();
    use FdiMode::*;
    assert_eq!(modes, [DetectIsolate, DetectIsolate, DetectOnly, NoDetection, NoSolution, NoSolution, NoSolution]);
    for m in [DetectIsolate, DetectOnly, NoDetection, NoSolution] {
        assert_eq!(FdiMode::from_code(m as u8), m);
    }
    assert_eq!(FdiMode::from_code(200), NoSolution, "an unknown code solves nothing");
}

/// A scenario's operator commands reach the weigher at the frame of their time (at_s ×
/// rate), in time order whatever the file's, naming the sensor 0-based as the stages count.
#[test]
fn the_scenarios_commands_come_at_their_frames_in_time_order() {
    let s = crate::scenario::Scenario::parse(
        "name = \"c\"\nprofile = \"static\"\nduration_s = 10.0\n\
         [[command]]\nat_s = 2.5\naction = \"reinstate\"\nsensor = 6\n\
         [[command]]\nat_s = 1.0\naction = \"isolate\"\nsensor = 6\n\
         [[command]]\nat_s = 3.0\naction = \"scheme\"\nscheme = \"classical\"\n",
        "c",
    )
    .unwrap();
    let at = |t: f64| (t * s.rate_hz as f64) as u64;
    assert_eq!(
        OperatorCommand::from_scenario(&s),
        [(at(1.0), OperatorCommand::Isolate(5)), (at(2.5), OperatorCommand::Reinstate(5)), (at(3.0), OperatorCommand::Weighted(false))]
    );
}

/// Every stage state crosses the heartbeat as itself (the supervisor tells a blocked stage
/// from a hung one, a failed from a done one, by it); an unknown code is a stage starting.
#[test]
fn every_stage_state_crosses_as_its_code() {
    use StageState::*;
    for s in [Starting, Ready, Running, Done, Failed, Blocked] {
        assert_eq!(StageState::from_code(s as u32), s);
    }
    assert_eq!(StageState::from_code(99), Starting);
}

/// An update is a decision when it changes coefficients or condemns a sensor; one that
/// only moves the watermark is not (the compensator and the report count decisions).
#[test]
fn an_update_is_a_decision_only_when_it_changes_something() {
    let watermark = CoeffUpdate { watermark_seq: 9, ..Default::default() };
    assert!(!watermark.is_decision());
    assert!(CoeffUpdate { sensors: 0b100, ..watermark }.is_decision());
    assert!(CoeffUpdate { condemn: 0b1, ..watermark }.is_decision());
}

/// The monotonic clock in nanoseconds is the kernel's seconds times 10⁹ plus its
/// nanoseconds: its whole seconds are the kernel's (read just before and after), and an
/// event's seq is its own (the guards order events by it).
#[test]
fn the_monotonic_clock_counts_nanoseconds_of_the_kernels_seconds() {
    let kernel_s = || {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime writes one timespec into memory we own.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        ts.tv_sec as u64
    };
    let (before, ns, after) = (kernel_s(), monotonic_ns(), kernel_s());
    assert!((before..=after).contains(&(ns / 1_000_000_000)), "{before} s ≤ {ns} ns ≤ {after} s");
    assert_eq!(Sequenced::seq(&EventFrame::new(EventKind::Detected, crate::stage::Stage::FdiWeigher, 42, 0)), 42);
}

/// A command without a target is for every stage; one with a target for that stage alone.
#[test]
fn a_command_is_for_its_target_or_for_all() {
    use crate::stage::Stage;
    let all = ControlFrame::command(ControlKind::Go, None, 1);
    let one = ControlFrame::command(ControlKind::Shutdown, Some(Stage::Calibrator), 2);
    for s in [Stage::SensorEmulator, Stage::Compensator, Stage::FdiWeigher, Stage::Calibrator, Stage::Navigator] {
        assert!(all.is_for(s), "{s:?}");
        assert_eq!(one.is_for(s), s == Stage::Calibrator, "{s:?}");
    }
    assert_eq!((all.kind(), one.kind(), one.seq), (ControlKind::Go, ControlKind::Shutdown, 2));
}

#[test]
fn control_kinds_round_trip_through_a_control_frame() {
    // Every command the supervisor sends must reach the stage as itself: a kind that
    // decodes as None is silently ignored by the stage loop (an Adopt lost so would leave
    // the stages watching a dead supervisor until their grace ran out).
    let all = [
        ControlKind::Go,
        ControlKind::Shutdown,
        ControlKind::Replay,
        ControlKind::CalibrationOff,
        ControlKind::Attach,
        ControlKind::Hold,
        ControlKind::Operator,
        ControlKind::Adopt,
        ControlKind::ReplayEvents,
        ControlKind::Spin,
    ];
    for (code, kind) in (1u32..).zip(all) {
        assert_eq!(kind as u32, code);
        assert_eq!(ControlFrame::command(kind, None, 7).kind(), kind);
    }
    assert_eq!(ControlKind::from_code(0), ControlKind::None);
    assert_eq!(ControlKind::from_code(all.len() as u32 + 1), ControlKind::None);
}

#[test]
fn operator_commands_round_trip_through_a_control_frame() {
    for cmd in (0..6)
        .flat_map(|k| [OperatorCommand::Isolate(k), OperatorCommand::Reinstate(k)])
        .chain([false, true].map(OperatorCommand::Weighted))
    {
        assert_eq!(OperatorCommand::from_code(cmd.code()), Some(cmd));
    }
    assert_eq!(OperatorCommand::from_code(16), None);
}

#[test]
fn fdi_mode_follows_sensor_count() {
    assert_eq!(FdiMode::for_sensor_count(6), FdiMode::DetectIsolate);
    assert_eq!(FdiMode::for_sensor_count(5), FdiMode::DetectIsolate);
    assert_eq!(FdiMode::for_sensor_count(4), FdiMode::DetectOnly);
    assert_eq!(FdiMode::for_sensor_count(3), FdiMode::NoDetection);
    assert_eq!(FdiMode::for_sensor_count(2), FdiMode::NoSolution);
}

/// The latency figures read each frame's own emission stamp; an event is no sample's.
#[test]
fn a_frame_of_a_sample_carries_its_emission_time() {
    let t = 123_456_789;
    assert_eq!(RawFrame { seq: 4, t_emit_ns: t, ..Default::default() }.t_emit_ns(), t);
    assert_eq!(TruthFrame { t_emit_ns: t, ..Default::default() }.t_emit_ns(), t);
    assert_eq!(CompFrame { t_emit_ns: t, ..Default::default() }.t_emit_ns(), t);
    assert_eq!(EstFrame { t_emit_ns: t, ..Default::default() }.t_emit_ns(), t);
    assert_eq!(NavFrame { t_emit_ns: t, ..Default::default() }.t_emit_ns(), t);
    assert_eq!(EventFrame { seq: 9, ..Default::default() }.t_emit_ns(), 0);
    assert_eq!(RawFrame { seq: 4, ..Default::default() }.seq(), 4);
}

#[test]
fn monotonic_clock_advances() {
    let a = monotonic_ns();
    let b = monotonic_ns();
    assert!(b >= a && a > 0);
}
