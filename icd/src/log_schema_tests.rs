use super::*;

/// Each field's CDR offset as a ROS 2 reader computes it from the schema text alone:
/// XCDR1 aligns a primitive to its own size, counted from the first byte after the
/// 4-byte encapsulation header; a fixed array is its elements back to back.
fn cdr_layout(text: &str) -> (Vec<(String, usize, usize)>, usize) {
    let mut at = 0usize;
    let mut out = Vec::new();
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')) {
        let (ty, name) = line.split_once(' ').expect("type and name");
        let (base, len) = match ty.split_once('[') {
            Some((b, n)) => (b, n.trim_end_matches(']').parse::<usize>().expect("array length")),
            None => (ty, 1),
        };
        let size = Primitive::from_ros2_name(base).unwrap_or_else(|| panic!("{base} is not a primitive this log writes")).size();
        at = at.div_ceil(size) * size;
        out.push((name.to_string(), at, size * len));
        at += size * len;
    }
    (out, at)
}

fn check_layout<T: LogFrame>() {
    let (cdr, end) = cdr_layout(&T::msg_text());
    assert_eq!(end, std::mem::size_of::<T>(), "{}: the CDR message is not the frame's size", T::SCHEMA_NAME);
    assert_eq!(cdr.len(), T::FIELDS.len());
    for ((name, offset, size), field) in cdr.iter().zip(T::FIELDS) {
        assert_eq!(name, field.name);
        assert_eq!(*offset, field.offset, "{}.{name}: CDR offset {offset}, in memory {}", T::SCHEMA_NAME, field.offset);
        assert_eq!(*size, field.size(), "{}.{name}", T::SCHEMA_NAME);
    }
}

#[test]
fn every_frames_memory_layout_is_the_cdr_layout_of_its_schema_text() {
    check_layout::<RawFrame>();
    check_layout::<TruthFrame>();
    check_layout::<CompFrame>();
    check_layout::<EstFrame>();
    check_layout::<NavFrame>();
    check_layout::<CoeffUpdate>();
    check_layout::<EventFrame>();
    check_layout::<Heartbeat>();
    check_layout::<ControlFrame>();
}

#[test]
fn the_schema_text_is_the_contract_other_tools_read() {
    // Written out by hand from DESIGN §11's raw sample (the UDP packet's fields after its
    // header are the raw frame's): a change of generated text is a change of contract.
    let text = <RawFrame as LogFrame>::msg_text();
    let body: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(body, ["uint64 seq", "uint64 t_ns", "uint64 t_emit_ns", "uint64 dt_ns", "float64[6] accel_mps2", "float64[3] gyro_rad"]);
    assert_eq!(<RawFrame as LogFrame>::SCHEMA_NAME, "hexad_msgs/msg/RawFrame");
    assert!(<NavFrame as LogFrame>::msg_text().ends_with("uint8 coasting\nuint8[5] pad\n"));
    assert_eq!(topic::<EstFrame>(), "/hexad/est");
}

#[test]
fn the_streams_are_the_designs_and_each_names_its_frame() {
    let named = [
        <RawFrame as LogFrame>::STREAM,
        <TruthFrame as LogFrame>::STREAM,
        <CompFrame as LogFrame>::STREAM,
        <EstFrame as LogFrame>::STREAM,
        <NavFrame as LogFrame>::STREAM,
        <CoeffUpdate as LogFrame>::STREAM,
        <EventFrame as LogFrame>::STREAM,
        <Heartbeat as LogFrame>::STREAM,
        <ControlFrame as LogFrame>::STREAM,
    ];
    assert_eq!(named, STREAMS);
    assert!(SAMPLE_STREAMS.iter().all(|s| STREAMS.contains(s)));
}

#[test]
fn a_frame_round_trips_through_its_bytes_and_only_its_own_length_is_read() {
    let nav = NavFrame { seq: 7, t_ns: 17_500_000, r_eci_m: [1.0, -2.0, 3.5], weights: [0.5; 6], isolated: 0b100, ..Default::default() };
    let bytes = nav.bytes();
    assert_eq!(bytes.len(), 168);
    assert_eq!(&bytes[..8], &7u64.to_le_bytes());
    assert_eq!(NavFrame::from_bytes(bytes), Some(nav));
    assert_eq!(NavFrame::from_bytes(&bytes[1..]), None);
}

#[test]
fn sequence_and_log_time_are_flight_time_never_the_wall_clock() {
    let dt_ns = 2_500_000;
    let raw = RawFrame { seq: 40, t_ns: 100_000_000, t_emit_ns: 987_654_321, ..Default::default() };
    assert_eq!((raw.log_sequence(), raw.log_time_ns(dt_ns)), (40, 100_000_000));
    let coeff = CoeffUpdate { watermark_seq: 400, effective_seq: 480, t_emit_ns: 5, ..Default::default() };
    assert_eq!((coeff.log_sequence(), coeff.log_time_ns(dt_ns)), (400, 1_000_000_000));
    let hb = Heartbeat { frames_done: 8, t_mono_ns: 123, ..Default::default() };
    assert_eq!((hb.log_sequence(), hb.log_time_ns(dt_ns)), (8, 20_000_000));
    let control = ControlFrame { seq: 4, ..Default::default() };
    assert_eq!(control.log_time_ns(dt_ns), 10_000_000);
}
