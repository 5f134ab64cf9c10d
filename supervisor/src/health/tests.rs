use super::*;

fn silence(stage: Stage, cpu_share: Option<f64>) -> Silence {
    Silence { stage, silent: Duration::from_millis(600), cpu_share }
}

#[test]
fn a_stage_is_heard_when_its_heartbeat_came_and_only_from_the_process_expected() {
    let mut h = Health::default();
    let t0 = Instant::now();
    assert_eq!(h.heard_at(Stage::Navigator), None);
    let beat = Heartbeat { stage: Stage::Navigator as u32, pid: 7, ..Heartbeat::default() };
    h.on(&beat, t0);
    assert_eq!(h.heard_at(Stage::Navigator), Some(t0));
    assert_eq!(h.heard_at(Stage::Compensator), None);
    // Restarted as pid 8: a late beat of the old process is not news.
    h.expect(Stage::Navigator, 8);
    h.on(&beat, t0 + Duration::from_millis(50));
    assert_eq!(h.heard_at(Stage::Navigator), None);
    let later = t0 + Duration::from_millis(60);
    h.on(&Heartbeat { pid: 8, ..beat }, later);
    assert_eq!(h.heard_at(Stage::Navigator), Some(later));
}

#[test]
fn a_spinning_stage_is_the_hung_one_and_the_starved_beside_it_are_spared() {
    use Stage::*;
    let timeout = Duration::from_millis(500);
    // The navigator spins on the core it shares with three others: only it is killed.
    let starved = [silence(SensorEmulator, Some(0.0)), silence(Compensator, Some(0.01)), silence(FdiWeigher, None)];
    let mut all = starved.to_vec();
    all.push(silence(Navigator, Some(0.95)));
    assert_eq!(hung_among(&all, timeout, None), [Navigator]);
    // The starved passed the timeout first (their last beat came before the spinner's):
    // spared still; the spinner is killed once past it itself.
    let mut early = all.clone();
    early[3].silent = Duration::from_millis(450);
    assert!(hung_among(&early, timeout, None).is_empty());
    early[3].silent = Duration::from_millis(501);
    assert_eq!(hung_among(&early, timeout, None), [Navigator]);
    // Two spinners sharing a core, half of it each: both.
    let two = [silence(Compensator, Some(0.47)), silence(Navigator, Some(0.48)), silence(FdiWeigher, Some(0.0))];
    assert_eq!(hung_among(&two, timeout, None), [Compensator, Navigator]);
    // None spinning (stopped, or CPU unknown): every stage silent past the timeout is
    // hung, and only those.
    assert_eq!(hung_among(&starved, timeout, None), [SensorEmulator, Compensator, FdiWeigher]);
    let mut one_short = starved;
    one_short[1].silent = timeout;
    assert_eq!(hung_among(&one_short, timeout, None), [SensorEmulator, FdiWeigher]);
    assert!(hung_among(&[], timeout, None).is_empty());
    // A spinner was killed: the stages it starved are spared for a timeout from its
    // death (their silence is not their own), then judged as any other.
    let starved_of = |ms| hung_among(&starved, timeout, Some(Duration::from_millis(ms)));
    assert!(starved_of(0).is_empty());
    assert!(starved_of(500).is_empty());
    assert_eq!(starved_of(501), [SensorEmulator, Compensator, FdiWeigher]);
    // A spinner found meanwhile is killed still.
    assert_eq!(hung_among(&all, timeout, Some(Duration::ZERO)), [Navigator]);
    // The threshold itself counts as spinning; just under it does not.
    assert!(silence(Navigator, Some(RUNAWAY_CPU_SHARE)).spinning());
    assert!(!silence(Navigator, Some(RUNAWAY_CPU_SHARE - 0.01)).spinning());
    assert!(!silence(Navigator, None).spinning());
}

#[test]
fn a_stage_its_inputs_wait_for_is_slow_and_the_emitter_when_it_emits_late() {
    let mut h = Health::default();
    let t0 = Instant::now();
    let among = [Stage::SensorEmulator, Stage::Compensator, Stage::FdiWeigher];
    // 400 Hz, windows of 200 ms (80 frames each); `old`: old input frames so far.
    let at = |stage, t_ms: u64, old: u64, misses: u64| {
        let frames = t_ms * 2 / 5;
        Heartbeat {
            t_mono_ns: t_ms * 1_000_000,
            input_frames: frames,
            input_frames_old: old,
            deadline_misses: misses,
            ..beat(stage, StageState::Running, frames)
        }
    };
    let close = |h: &mut Health, t, emulator_misses, compensator_old, weigher_old| {
        h.on(&at(Stage::SensorEmulator, t, 0, emulator_misses), t0);
        h.on(&at(Stage::Compensator, t, compensator_old, 0), t0);
        h.on(&at(Stage::FdiWeigher, t, weigher_old, 0), t0);
        h.close_windows();
    };
    close(&mut h, 0, 0, 0, 0);
    assert!(h.slow(&among).iter().all(|(_, sign)| sign.is_none()), "no whole window yet");
    // A stall: 8 of 80 old at the compensator, the weigher inherits them; 2 samples late.
    close(&mut h, 200, 2, 8, 9);
    assert!(h.slow(&among).iter().all(|(_, sign)| sign.is_none()), "{:?}", h.slow(&among));
    // Slowed compensator: 60 of 80 old (the weigher inherits them); 29 of 80 late.
    close(&mut h, 400, 31, 68, 70);
    let slow = h.slow(&among);
    assert!(matches!(slow[0], (Stage::SensorEmulator, Some(SlowSign::LateEmission { share })) if (share - 29.0 / 80.0).abs() < 1e-12));
    assert!(matches!(slow[1], (Stage::Compensator, Some(SlowSign::OldInputs { share })) if (share - 0.75).abs() < 1e-12), "{slow:?}");
    assert_eq!(slow[2], (Stage::FdiWeigher, None), "it only inherits the old frames");
    // A window that closed late for the weigher: its producer is slow, not it.
    close(&mut h, 600, 31, 128, 150);
    assert!(matches!(h.slow(&among)[1], (Stage::Compensator, Some(_))));
    assert_eq!(h.slow(&among)[2], (Stage::FdiWeigher, None), "its producer is slow");
    h.restart_windows();
    assert_eq!(h.slow(&[Stage::Compensator]), [(Stage::Compensator, None)], "a restart starts over");
}

#[test]
fn a_lazily_woken_stage_is_not_blamed_for_the_bursts_of_a_late_emitter_but_is_when_it_alone_is_late() {
    assert!(icd::services::woken_lazily(Stage::Calibrator));
    let t0 = Instant::now();
    let among = [Stage::SensorEmulator, Stage::Compensator, Stage::FdiWeigher, Stage::Calibrator];
    // 400 Hz, windows of 200 ms: (stage, old inputs so far, deadline misses so far).
    let close = |h: &mut Health, t_ms: u64, beats: &[(Stage, u64, u64)]| {
        let frames = t_ms * 2 / 5;
        for &(stage, old, misses) in beats {
            let hb = Heartbeat {
                t_mono_ns: t_ms * 1_000_000,
                input_frames: frames,
                input_frames_old: old,
                deadline_misses: misses,
                ..beat(stage, StageState::Running, frames)
            };
            h.on(&hb, t0);
        }
        h.close_windows();
    };
    let quiet = |misses, calibrator_old| {
        [(Stage::SensorEmulator, 0, misses), (Stage::Compensator, 0, 0), (Stage::FdiWeigher, 0, 0), (Stage::Calibrator, calibrator_old, 0)]
    };
    let mut h = Health::default();
    close(&mut h, 0, &quiet(0, 0));
    // The emitter late in 40 of 80 samples: its bursts leave the calibrator's inputs
    // waiting for its own timeout (50 of 80 old), which is not the calibrator's doing.
    close(&mut h, 200, &quiet(40, 50));
    let slow = h.slow(&among);
    assert!(matches!(slow[0], (Stage::SensorEmulator, Some(SlowSign::LateEmission { .. }))), "{slow:?}");
    assert_eq!(slow[3], (Stage::Calibrator, None));
    // The emitter on time again and the calibrator alone late: it is named.
    close(&mut h, 400, &quiet(40, 100));
    assert!(matches!(h.slow(&among)[3], (Stage::Calibrator, Some(SlowSign::OldInputs { .. }))), "{:?}", h.slow(&among));
}

fn beat(stage: Stage, state: StageState, frames_done: u64) -> Heartbeat {
    Heartbeat { stage: stage as u32, state: state as u32, frames_done, ..Default::default() }
}

#[test]
fn a_stage_not_heard_past_the_timeout_is_silent_and_a_blocked_one_is_running() {
    let t0 = Instant::now();
    let mut h = Health::default();
    h.on(&beat(Stage::Navigator, StageState::Running, 10), t0);
    h.on(&beat(Stage::Compensator, StageState::Blocked, 10), t0 + Duration::from_millis(900));
    let silent = h.silent(&Stage::GRAPH, t0 + Duration::from_millis(1000), Duration::from_millis(500));
    assert_eq!(silent, [(Stage::Navigator, Duration::from_millis(1000))]);
    // Silent for exactly the timeout is not past it.
    assert!(h.silent(&[Stage::Navigator], t0 + Duration::from_millis(500), Duration::from_millis(500)).is_empty());
    assert!(h.all_at_least(&[Stage::Compensator], StageState::Running));
    assert!(!h.all_at_least(&[Stage::Compensator], StageState::Done), "Blocked is not Done, whatever its code");
    h.expect(Stage::Navigator, 7);
    assert!(h.silent(&Stage::GRAPH, t0 + Duration::from_secs(5), Duration::from_millis(500)).iter().all(|(s, _)| *s != Stage::Navigator));
}

#[test]
fn beats_of_a_dead_predecessor_do_not_count() {
    let t0 = Instant::now();
    let mut h = Health::default();
    h.expect(Stage::Navigator, 200);
    h.on(&Heartbeat { pid: 100, ..beat(Stage::Navigator, StageState::Running, 50) }, t0);
    assert!(h.heartbeat(Stage::Navigator).is_none());
    h.on(&Heartbeat { pid: 200, ..beat(Stage::Navigator, StageState::Ready, 40) }, t0);
    assert_eq!(h.state(Stage::Navigator), Some(StageState::Ready));
}

/// A restarted stage's counters start again from 0: the report adds what each of its
/// predecessors had counted (two restarts here: the carry accumulates).
#[test]
fn a_restarted_stage_counts_on_from_what_its_predecessors_counted() {
    let t0 = Instant::now();
    let mut h = Health::default();
    let counted = |pid, frames_in, frames_out, deadline_misses| Heartbeat {
        pid,
        frames_in,
        frames_out,
        deadline_misses,
        ..beat(Stage::Compensator, StageState::Running, frames_out)
    };
    for (pid, frames_in, frames_out, misses) in [(100, 10, 9, 2), (200, 5, 4, 1), (300, 3, 2, 4)] {
        h.expect(Stage::Compensator, pid);
        h.on(&counted(pid, frames_in, frames_out, misses), t0);
    }
    let counters = h.counters(|s| if s == Stage::Compensator { 2 } else { 0 });
    assert_eq!(counters.len(), Stage::GRAPH.len());
    let (_, c) = counters.iter().find(|(s, _)| *s == Stage::Compensator).unwrap();
    assert_eq!((c.restarts, c.frames_in, c.frames_out, c.deadline_misses), (2, 18, 15, 7));
    let (_, other) = counters.iter().find(|(s, _)| *s == Stage::Navigator).unwrap();
    assert_eq!((other.restarts, other.frames_in), (0, 0));
}

#[test]
fn deadline_misses_are_reported_once() {
    let t0 = Instant::now();
    let mut h = Health::default();
    h.on(&Heartbeat { deadline_misses: 3, ..beat(Stage::SensorEmulator, StageState::Running, 100) }, t0);
    assert_eq!(h.new_deadline_misses(), [(Stage::SensorEmulator, 3, 100)]);
    assert!(h.new_deadline_misses().is_empty());
    h.on(&Heartbeat { deadline_misses: 5, ..beat(Stage::SensorEmulator, StageState::Running, 200) }, t0);
    assert_eq!(h.new_deadline_misses(), [(Stage::SensorEmulator, 2, 200)]);
}

#[test]
fn a_failed_stage_is_named() {
    let mut h = Health::default();
    h.on(&beat(Stage::Calibrator, StageState::Failed, 0), Instant::now());
    assert_eq!(h.failed(&Stage::GRAPH), Some(Stage::Calibrator));
    assert!(!h.all_at_least(&[Stage::Calibrator], StageState::Starting));
}

/// A heartbeat of `stage` at `t_ms` on the stages' clock, 400 Hz: `inputs` frames taken
/// in so far, `old` of them old, `misses` deadlines missed of the frames done.
fn beat_at(stage: Stage, t_ms: u64, inputs: u64, old: u64, misses: u64) -> Heartbeat {
    Heartbeat {
        t_mono_ns: t_ms * 1_000_000,
        input_frames: inputs,
        input_frames_old: old,
        deadline_misses: misses,
        ..beat(stage, StageState::Running, t_ms * 2 / 5)
    }
}

/// The windows close once SLOW_WINDOW (200 ms) has passed since they opened, by the
/// stages' own clocks — not at 199 ms; a stage whose beat did not come again keeps the
/// window it had; one that took in no input has no old-input share (not 0/0).
#[test]
fn windows_close_after_the_slow_window_and_only_on_a_new_beat() {
    let t0 = Instant::now();
    let mut h = Health::default();
    let (c, w) = (Stage::Compensator, Stage::FdiWeigher);
    h.on(&beat_at(c, 0, 0, 0, 0), t0);
    h.on(&beat_at(w, 0, 0, 0, 0), t0);
    assert!(h.close_windows(), "the first close opens the windows");
    h.on(&beat_at(c, 199, 79, 10, 0), t0);
    h.on(&beat_at(w, 199, 0, 0, 0), t0);
    assert!(!h.close_windows(), "199 ms is not a window");
    assert_eq!(h.window(c), None);
    h.on(&beat_at(c, 200, 80, 12, 0), t0);
    h.on(&beat_at(w, 200, 0, 0, 0), t0);
    assert!(h.close_windows());
    assert_eq!(h.window(c), Some(Window { old_input_share: Some(12.0 / 80.0), miss_share: 0.0, frames_done: 80 }));
    assert_eq!(h.window(w), Some(Window { old_input_share: None, miss_share: 0.0, frames_done: 80 }), "no input: no share");
    // Only the compensator beats again: the weigher's window stays the one it had.
    h.on(&beat_at(w, 200, 40, 40, 0), t0);
    h.on(&beat_at(c, 400, 160, 12, 0), t0);
    assert!(h.close_windows());
    assert_eq!(h.window(c), Some(Window { old_input_share: Some(0.0), miss_share: 0.0, frames_done: 80 }));
    assert_eq!(h.window(w), Some(Window { old_input_share: None, miss_share: 0.0, frames_done: 80 }), "no new beat: the window it had");
}

/// SLOW_MISS_SHARE and SLOW_OLD_SHARE are what a stage may do, not yet slowness: the
/// emitter with exactly 25 % late (20 of 80) is not slow, 21 of 80 is; the compensator
/// adding exactly 30 % old (24 of 80) over the emitter's fresh frames is not, 25 is.
#[test]
fn the_slow_shares_are_allowed_and_a_frame_more_is_slow() {
    let among = [Stage::SensorEmulator, Stage::Compensator];
    for (late, old, slow) in [(20, 24, false), (21, 25, true)] {
        let t0 = Instant::now();
        let mut h = Health::default();
        for (t, late, old) in [(0, 0, 0), (200, late, old)] {
            h.on(&beat_at(Stage::SensorEmulator, t, 0, 0, late), t0);
            h.on(&beat_at(Stage::Compensator, t, t * 2 / 5, old, 0), t0);
            h.close_windows();
        }
        let signs = h.slow(&among);
        assert_eq!(signs[0].1.is_some(), slow, "{late} of 80 late: {signs:?}");
        assert_eq!(signs[1].1.is_some(), slow, "{old} of 80 old: {signs:?}");
    }
}

/// The calibrator's coefficients carry no sample: the compensator is judged against the
/// emitter alone, though the calibrator feeds it (and is itself late), and it is not
/// spared as inheriting the calibrator's delay — the calibrator, whose own inputs come
/// from the compensator, is the one spared.
#[test]
fn the_calibrators_coefficients_are_no_input_delay() {
    let t0 = Instant::now();
    let mut h = Health::default();
    let among = [Stage::SensorEmulator, Stage::Compensator, Stage::Calibrator];
    for (t, comp_old, cal_old) in [(0, 0, 0), (200, 28, 56)] {
        h.on(&beat_at(Stage::SensorEmulator, t, 0, 0, 0), t0);
        h.on(&beat_at(Stage::Compensator, t, t * 2 / 5, comp_old, 0), t0);
        h.on(&beat_at(Stage::Calibrator, t, t * 2 / 5, cal_old, 0), t0);
        h.close_windows();
    }
    let signs = h.slow(&among);
    assert!(matches!(signs[1], (Stage::Compensator, Some(SlowSign::OldInputs { share })) if (share - 0.35).abs() < 1e-12), "{signs:?}");
    assert_eq!(signs[2], (Stage::Calibrator, None), "it inherits the compensator's delay: {signs:?}");
}

/// A stage is judged by the old share it adds to its producer's, not by its own: a
/// weigher taking in 40 % old frames from a compensator that took in 20 % old adds 20 %
/// (allowed); one at 56 % adds 36 % (slow, and that is the share it is named with).
#[test]
fn a_stage_is_judged_by_the_old_share_it_adds_to_its_producers() {
    let among = [Stage::SensorEmulator, Stage::Compensator, Stage::FdiWeigher];
    for (weigher_old, added) in [(32, None), (45, Some(0.3625))] {
        let t0 = Instant::now();
        let mut h = Health::default();
        for (t, comp_old, weigher_old) in [(0, 0, 0), (200, 16, weigher_old)] {
            h.on(&beat_at(Stage::SensorEmulator, t, 0, 0, 0), t0);
            h.on(&beat_at(Stage::Compensator, t, t * 2 / 5, comp_old, 0), t0);
            h.on(&beat_at(Stage::FdiWeigher, t, t * 2 / 5, weigher_old, 0), t0);
            h.close_windows();
        }
        let signs = h.slow(&among);
        assert_eq!(signs[1], (Stage::Compensator, None), "20 % old over fresh frames: {signs:?}");
        let share = match signs[2] {
            (Stage::FdiWeigher, Some(SlowSign::OldInputs { share })) => Some(share),
            (Stage::FdiWeigher, None) => None,
            _ => panic!("{signs:?}"),
        };
        assert_eq!(share.is_some(), added.is_some(), "{weigher_old} of 80 old: {signs:?}");
        if let (Some(share), Some(added)) = (share, added) {
            assert!((share - added).abs() < 1e-12, "{signs:?}");
        }
    }
}

/// What the operator reads: the share in whole per cent and what it means.
#[test]
fn a_slow_sign_says_its_share_and_what_it_means() {
    assert_eq!(SlowSign::OldInputs { share: 0.75 }.to_string(), "75 % more of its inputs than its producers' were old when taken in");
    assert_eq!(SlowSign::LateEmission { share: 29.0 / 80.0 }.to_string(), "36 % of its samples went out late");
}

/// After a restart or a take-over the verdicts wait for the emitter to be on time again:
/// not before a whole window, not while it sends nothing (still held up), not while more of
/// its samples go out late than a stage that is not slow may; then yes.
#[test]
fn the_emitter_is_on_time_again_once_a_whole_window_of_its_samples_left_on_time() {
    let mut h = Health::default();
    let t0 = Instant::now();
    let at = |t_ms: u64, frames: u64, misses: u64| Heartbeat {
        t_mono_ns: t_ms * 1_000_000,
        deadline_misses: misses,
        ..beat(Stage::SensorEmulator, StageState::Running, frames)
    };
    let mut close = |t_ms, frames, misses| {
        h.on(&at(t_ms, frames, misses), t0);
        h.close_windows();
        h.emitter_on_time()
    };
    assert!(!close(0, 1000, 10), "no whole window yet");
    assert!(!close(200, 1000, 10), "held up: nothing sent");
    assert!(!close(400, 1100, 60), "the backlog going out: 50 of 100 late");
    // The threshold itself is on time; one more late sample is not.
    assert!(close(600, 1180, 80), "20 of 80 late");
    assert!(!close(800, 1260, 101), "21 of 80 late");
    assert!(close(1000, 1340, 101), "all 80 on time");
    h.restart_windows();
    assert!(!h.emitter_on_time(), "windows started over: no whole window");
}
