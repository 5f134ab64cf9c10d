//! The calibrator's unit tests (CA-1..12 of DESIGN.md).

use super::*;
use icd::scenario::Scheme;

/// The GTO scenario's calibrator, in the proposed scheme or the classical one (shared by
/// every test module of the crate).
pub(crate) fn config(enabled: bool) -> CalibratorConfig {
    let (mut s, _) = Scenario::load("gto-nominal").unwrap();
    s.scheme = if enabled { Scheme::PROPOSED } else { Scheme::CLASSICAL };
    CalibratorConfig::from_scenario(&s)
}

#[test]
fn frames_pair_by_seq_in_any_arrival_order() {
    // A watermark for every frame (a quarter of the latency).
    let mut cal = Calibrator::new(CalibratorConfig { latency_frames: 4, ..config(false) });
    let mut up = Vec::new();
    for s in 0..5 {
        cal.push_comp(&CompFrame { seq: s, ..Default::default() });
    }
    cal.drain(&mut up, &mut Vec::new());
    assert_eq!(cal.frames_done(), 0);
    assert!(up.is_empty(), "no watermark before any work");
    for s in [0, 1, 3, 4] {
        cal.push_est(&EstFrame { seq: s, ..Default::default() });
    }
    cal.drain(&mut up, &mut Vec::new());
    assert_eq!(cal.frames_done(), 4);
    assert_eq!(up, [CoeffUpdate { watermark_seq: 5, ..Default::default() }]);
}

/// CA-1 on a real correction: the two streams each come in their own order, but how they
/// interleave is up to the scheduler — the compensator's frames far ahead, the weigher's
/// far ahead, alternating, or drained in random bursts. Whatever the interleaving, the
/// calibrator works on the same pairs (by seq: six the weigher dropped are left out) and
/// sends the same updates, bit for bit, as when every pair arrives together.
#[test]
fn the_updates_do_not_depend_on_how_the_two_streams_interleave() {
    let b = 10.0 * MG_MPS2;
    let run = |order: &dyn Fn(u64) -> Vec<(bool, u64)>| {
        let mut cal = Calibrator::new(config(true));
        let mut out = Vec::new();
        for (is_comp, seq) in order(600) {
            let (c, e) = frames(seq, 2, b, 0);
            if is_comp {
                cal.push_comp(&c);
            } else if !(200..206).contains(&seq) {
                // The weigher dropped six frames (repeats, say): nothing to pair them with.
                cal.push_est(&e);
            }
            cal.drain(&mut out, &mut Vec::new());
        }
        assert_eq!(cal.frames_done(), 594, "every seq on both inputs, and only those");
        // The watermarks between may differ (they say how far the work went at each moment);
        // the updates themselves and where the work ends may not.
        let updates: Vec<_> = out.iter().filter(|u| u.sensors != 0).copied().collect();
        (updates, cal.next_seq())
    };
    let together = run(&|n| (0..n).flat_map(|s| [(true, s), (false, s)]).collect());
    assert_eq!(together.0.len(), 1, "the 10 mg bias is corrected once");
    assert_eq!(together.1, 600, "the work reached the last frame");
    let comp_first = run(&|n| (0..n).map(|s| (true, s)).chain((0..n).map(|s| (false, s))).collect());
    let est_first = run(&|n| (0..n).map(|s| (false, s)).chain((0..n).map(|s| (true, s))).collect());
    let bursts = run(&|n| {
        // A fixed pseudo-random interleaving (an LCG): bursts of 0–63 frames of each stream.
        let (mut c, mut e, mut x, mut order) = (0, 0, 12345u64, Vec::new());
        while c < n || e < n {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let (comp, len) = ((x >> 33) & 1 == 0, (x >> 40) % 64);
            for _ in 0..len {
                if comp && c < n {
                    order.push((true, c));
                    c += 1;
                } else if !comp && e < n {
                    order.push((false, e));
                    e += 1;
                }
            }
        }
        order
    });
    for (name, other) in [("comp first", comp_first), ("est first", est_first), ("random bursts", bursts)] {
        assert_eq!(other, together, "{name}");
    }
}

/// The compensator may run `latency_frames` ahead of the watermark: one goes out for
/// every quarter of that, not for every frame — and never fewer, so it never waits long.
#[test]
fn a_watermark_goes_out_for_every_quarter_of_the_loop_latency() {
    let mut cal = Calibrator::new(CalibratorConfig { latency_frames: 128, ..config(false) });
    let mut sent = Vec::new();
    for s in 0..200u64 {
        cal.push_comp(&CompFrame { seq: s, ..Default::default() });
        cal.push_est(&EstFrame { seq: s, ..Default::default() });
        let mut up = Vec::new();
        cal.drain(&mut up, &mut Vec::new());
        sent.extend(up.iter().map(|u| u.watermark_seq));
    }
    assert_eq!(sent, [32, 64, 96, 128, 160, 192]);
}

/// A frame whose sensor `bias_on` carries `bias` (in its compensated output, as the
/// weigher's suspect).
pub(crate) fn frames(seq: u64, bias_on: usize, bias: f64, version: u32) -> (CompFrame, EstFrame) {
    let h = hexad_h();
    let mut accel: [f64; 6] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
    accel[bias_on] += bias;
    let c = CompFrame { seq, coeff_version: version, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() };
    let mut e = EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], ..Default::default() };
    if bias != 0.0 {
        e.suspects = 1 << bias_on;
        e.fault_estimate_mps2[bias_on] = bias;
    }
    (c, e)
}

/// Feeds `frames(seq, bias_on, bias, 0)` for every seq of `seqs` — a compensator that puts
/// no update in effect — and returns what the calibrator sent.
fn fly(cal: &mut Calibrator, seqs: std::ops::Range<u64>, bias_on: usize, bias: f64) -> Vec<CoeffUpdate> {
    for seq in seqs {
        let (c, e) = frames(seq, bias_on, bias, 0);
        cal.push_comp(&c);
        cal.push_est(&e);
    }
    let mut out = Vec::new();
    cal.drain(&mut out, &mut Vec::new());
    out
}

/// A steady 10 mg error on a suspect becomes one update, 1 % close or better, applying
/// `latency` frames after the frame it was decided on; then, once the compensator has
/// applied it and the error is gone, nothing more.
#[test]
fn a_bias_on_a_suspect_becomes_one_update() {
    let cfg = config(true);
    let mut cal = Calibrator::new(cfg);
    let b = 10.0 * MG_MPS2;
    let mut out = fly(&mut cal, 0..450, 2, b);
    let updates: Vec<_> = out.iter().filter(|u| u.sensors != 0).collect();
    assert_eq!(updates.len(), 1, "{out:?}");
    let u = *updates[0];
    assert_eq!(u.sensors, 1 << 2);
    assert!((u.dc0_mps2[2] - b).abs() < 0.01 * b, "{}", u.dc0_mps2[2]);
    // Decided on frame 400 (a full second of data, on the quarter-second grid).
    assert_eq!(u.watermark_seq, 401);
    assert_eq!(u.effective_seq, 400 + cfg.latency_frames);
    assert_eq!(out.last().unwrap().watermark_seq, 450);
    out.clear();
    for seq in 450..3000 {
        let version = if seq >= u.effective_seq { 1 } else { 0 };
        let (c, e) = frames(seq, 2, if version == 1 { 1e-6 } else { b }, version);
        cal.push_comp(&c);
        cal.push_est(&e);
    }
    cal.drain(&mut out, &mut Vec::new());
    assert!(out.iter().all(|u| !u.is_decision()), "{out:?}");
}

/// A restarted calibrator works on the frames its predecessor had judged (up to that
/// process's last watermark) but decides nothing on them: the compensator may have
/// compensated up to that watermark plus the latency already, so a decision there would come
/// too late. Here the restart's frames 0..500 carry the 10 mg that made the first process
/// decide on frame 400 (see above): the new one decides on the first frame it may, 500,
/// and that update applies beyond the compensator's reach.
#[test]
fn a_restarted_calibrator_decides_nothing_on_frames_its_predecessor_judged() {
    let cfg = config(true);
    // On the grid: the watermark's own frame is the first the new process judges.
    let watermark = 500;
    let mut cal = Calibrator::new(cfg).resumed(0, &[], watermark);
    let b = 10.0 * MG_MPS2;
    let out = fly(&mut cal, 0..700, 2, b);
    let updates: Vec<_> = out.iter().filter(|u| u.sensors != 0).collect();
    assert_eq!(updates.len(), 1, "{out:?}");
    assert_eq!(updates[0].watermark_seq, 501, "decided on frame 500, the first grid frame not judged before");
    assert!(updates[0].effective_seq >= watermark + cfg.latency_frames);
}

/// An update the compensator refused (its frames from the effective one on still carry the
/// older set) does not stop the calibration: the calibrator takes the set in force up again
/// and decides anew on it, with a newer version than any the compensator took. (Waiting for
/// the refused version's frames, it decided nothing for the rest of the flight.)
#[test]
fn a_refused_update_leaves_the_calibrator_deciding_on_the_set_in_force() {
    let cfg = config(true);
    let mut cal = Calibrator::new(cfg);
    let b = 10.0 * MG_MPS2;
    // The compensator never puts version 1 in effect; up to the frame the second update
    // applies from (past it the frames would carry it).
    let out = fly(&mut cal, 0..728, 2, b);
    let updates: Vec<_> = out.iter().filter(|u| u.sensors != 0).collect();
    assert_eq!(updates.len(), 2, "{out:?}");
    let (refused, again) = (updates[0], updates[1]);
    assert_eq!((refused.version, refused.watermark_seq), (1, 401));
    // Frame 528 (the refused update's) shows version 0: judged again on the next grid frame.
    assert_eq!((again.version, again.sensors, again.watermark_seq), (2, 1 << 2, 601));
    assert!((again.dc0_mps2[2] - b).abs() < 0.01 * b, "the whole error again, not on top of the refused set: {}", again.dc0_mps2[2]);
}

/// A refusal is seen on the update's own effective frame, not a frame later: with the
/// latency one grid step (100 frames), the refused update of frame 400 applies from grid
/// frame 500, which is judged again at once.
#[test]
fn a_refusal_is_seen_on_the_effective_frame_itself() {
    let cfg = CalibratorConfig { latency_frames: 100, ..config(true) };
    assert_eq!(cfg.fit_every, 100, "the grid this test is built on");
    let mut cal = Calibrator::new(cfg);
    let out = fly(&mut cal, 0..501, 2, 10.0 * MG_MPS2);
    let decided: Vec<_> = out.iter().filter(|u| u.sensors != 0).map(|u| (u.version, u.watermark_seq)).collect();
    assert_eq!(decided, [(1, 401), (2, 501)]);
}

/// A refused condemnation is the compensator's no more than a refused correction: the
/// sensor is in the calibrator's solution again (the frames say it is in the
/// compensator's), so the same evidence condemns it once more, in a newer version — on grid
/// frame 1000: left out of the solution from 401 to 527, its fit starts afresh at 528 and
/// is judged once it holds `min_fit_frames` (400). (Keeping it condemned, the calibrator
/// left it out of its own residual and never asked again.)
#[test]
fn a_refused_condemnation_is_decided_again() {
    let mut cal = Calibrator::new(config(true));
    // 2 m/s² is past the isolation limit (see below); decided on 400, refused from 528.
    let out = fly(&mut cal, 0..1128, 4, 2.0);
    let condemned: Vec<_> = out.iter().filter(|u| u.condemn != 0).map(|u| (u.version, u.condemn, u.watermark_seq)).collect();
    assert_eq!(cal.cfg.min_fit_frames, 400);
    assert_eq!(condemned, [(1, 1 << 4, 401), (2, 1 << 4, 1001)]);
}

/// A restarted calibrator whose predecessor's last update has not taken effect yet (decided
/// on frame 400, applying from 528, the restart at 300 with the predecessor's watermark 401)
/// waits for it: the frames before 528 carry the older set and are no refusal, and once
/// they carry the update there is nothing left to correct. (Taking the older frames for a
/// refusal, it decided the same correction a second time.)
#[test]
fn a_restarted_calibrator_waits_for_its_predecessors_last_update() {
    let cfg = config(true);
    let b = 10.0 * MG_MPS2;
    let mut u =
        CoeffUpdate { version: 1, sensors: 1 << 2, watermark_seq: 401, effective_seq: 400 + cfg.latency_frames, ..Default::default() };
    u.dc0_mps2[2] = b;
    let mut cal = Calibrator::new(cfg).resumed(300, &[u], 401);
    let mut out = Vec::new();
    for seq in 300..1200 {
        let version = u32::from(seq >= u.effective_seq);
        let (c, e) = frames(seq, 2, if version == 1 { 0.0 } else { b }, version);
        cal.push_comp(&c);
        cal.push_est(&e);
        if seq + 1 == u.effective_seq {
            cal.drain(&mut out, &mut Vec::new());
            assert_eq!(cal.corrections().dc0_mps2[2], b, "the update awaited is still the calibrator's");
        }
    }
    cal.drain(&mut out, &mut Vec::new());
    assert!(out.iter().all(|u| !u.is_decision()), "{out:?}");
}

/// A fit is judged once it holds `min_fit_frames` (400) frames, not one frame fewer nor only
/// then: sensor 3, whose 10 mg the weigher suspects from frame 0, is left out of frame 300
/// (its fit and the evidence start afresh at 301), so both hold exactly 400 frames on grid
/// frame 700, which decides.
#[test]
fn a_fit_is_judged_from_its_minimum_length_on() {
    let cfg = config(true);
    assert_eq!((cfg.min_fit_frames, cfg.fit_every), (400, 100), "the grid this test is built on");
    let mut cal = Calibrator::new(cfg);
    let mut out = Vec::new();
    for seq in 0..800 {
        let (mut c, e) = frames(seq, 2, 10.0 * MG_MPS2, 0);
        if seq == 300 {
            c.valid &= !(1 << 2);
        }
        cal.push_comp(&c);
        cal.push_est(&e);
    }
    cal.drain(&mut out, &mut Vec::new());
    let decided: Vec<_> = out.iter().filter(|u| u.sensors != 0).map(|u| u.watermark_seq).collect();
    assert_eq!(decided, [701]);
}

/// The isolation limit on the scale factor (20 000 ppm) condemns a sensor alone, with no bias
/// past its own limit: 40 000 ppm on sensor 5 while the thrust sweeps its input over
/// 10–30 m/s² (the c1 term is learnt from that variation), the bias part nil.
#[test]
fn a_scale_error_past_its_isolation_limit_condemns_the_sensor() {
    let cfg = config(true);
    let k = 2.0 * cfg.isolation_c1;
    let h = hexad_h();
    let mut cal = Calibrator::new(cfg);
    let mut out = Vec::new();
    for seq in 0..2000 {
        let f = [20.0 + 10.0 * (seq as f64 / 80.0).sin(), 0.0, 0.0];
        let mut accel: [f64; 6] = std::array::from_fn(|i| h[(i, 0)] * f[0]);
        let m = accel[4];
        accel[4] += k * m;
        cal.push_comp(&CompFrame { seq, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() });
        let mut e = EstFrame { seq, f_body_mps2: f, suspects: 1 << 4, ..Default::default() };
        e.fault_estimate_mps2[4] = k * m;
        cal.push_est(&e);
    }
    cal.drain(&mut out, &mut Vec::new());
    let first = out.iter().find(|u| u.is_decision()).expect("a decision");
    assert_eq!((first.condemn, first.sensors), (1 << 4, 0), "{first:?}");
}

/// The evidence is judged against the baseline of the quiet window before it, which takes
/// out what the sensors carried already: sensor 3 has been 5 mg off (a drift the weigher
/// never suspected) since long before sensor 5 takes 10 mg at frame 5 000. Against the
/// baseline the change is sensor 5's alone, and sensor 5 alone is corrected; against
/// nothing the 5 mg of sensor 3 would be part of what is to explain.
#[test]
fn the_evidence_is_judged_against_the_quiet_baseline_before_it() {
    let cfg = config(true);
    // The quiet frames pass through the 10-s window of the own detector before they become
    // the baseline, which must hold a fit's worth of them.
    let onset = (cfg.window_frames + cfg.min_fit_frames + 600) as u64;
    assert_eq!(onset, 5000);
    let h = hexad_h();
    let mut cal = Calibrator::new(cfg);
    let mut out = Vec::new();
    for seq in 0..onset + 600 {
        let mut accel: [f64; 6] = std::array::from_fn(|i| h[(i, 0)] * 20.0);
        accel[2] += 5.0 * MG_MPS2;
        let mut e = EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], ..Default::default() };
        if seq >= onset {
            accel[4] += 10.0 * MG_MPS2;
            e.suspects = 1 << 4;
            e.fault_estimate_mps2[4] = 10.0 * MG_MPS2;
        }
        cal.push_comp(&CompFrame { seq, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() });
        cal.push_est(&e);
    }
    cal.drain(&mut out, &mut Vec::new());
    let first = out.iter().find(|u| u.is_decision()).expect("a decision");
    assert_eq!((first.sensors, first.condemn), (1 << 4, 0), "{first:?}");
}

/// The next decision waits for the frames made with the last update: a bias that grows
/// (10 mg + 1 µg per frame) moves the fit past the dead band within a grid step, but the
/// update of frame 400 applies from 528, so the next is decided on 600, not on 500 — on
/// frames still made without the update.
#[test]
fn the_next_decision_waits_for_the_frames_made_with_the_last_update() {
    let cfg = config(true);
    let mut cal = Calibrator::new(cfg);
    let mut out = Vec::new();
    let mut in_effect: Vec<CoeffUpdate> = Vec::new();
    for seq in 0..700 {
        // The compensator's part: the newest update due by this frame is in effect.
        let set = in_effect.iter().rev().find(|u| u.effective_seq <= seq).copied();
        let error = 10.0 * MG_MPS2 + seq as f64 * UG_MPS2 - set.map_or(0.0, |u| u.dc0_mps2[2]);
        let (c, e) = frames(seq, 2, error, set.map_or(0, |u| u.version));
        cal.push_comp(&c);
        cal.push_est(&e);
        let before = out.len();
        cal.drain(&mut out, &mut Vec::new());
        in_effect.extend(out[before..].iter().filter(|u| u.sensors != 0));
    }
    let decided: Vec<_> = in_effect.iter().map(|u| (u.version, u.watermark_seq)).collect();
    assert_eq!(decided, [(1, 401), (2, 601)]);
}

/// While its own evidence names no one (a hypothesis with no suspect), the fits follow the
/// weigher's suspects: the weigher suspects sensor 3 of an error the outputs do not show, so
/// the calibrator's attribution on frame 400 finds nothing, and sensor 3's fit goes on
/// filling (it is not taken for a set of no sensors and cleared).
#[test]
fn with_no_suspect_of_its_own_the_fits_follow_the_weighers() {
    let mut cal = Calibrator::new(config(true));
    for seq in 0..600 {
        let (c, _) = frames(seq, 2, 0.0, 0);
        let mut e = EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], suspects: 1 << 2, ..Default::default() };
        e.fault_estimate_mps2[2] = 30.0 * UG_MPS2;
        cal.push_comp(&c);
        cal.push_est(&e);
    }
    cal.drain(&mut Vec::new(), &mut Vec::new());
    assert_eq!(cal.hypothesis.as_ref().map(|h| h.suspects), Some(0), "its own evidence names no one");
    assert_eq!(cal.tracks[2].fit.len(), 600, "sensor 3 followed throughout");
}

/// Two biases fed with the weigher wrongly suspecting a healthy sensor (the largest plain
/// residual) for its first two seconds; the compensator's part played at once. Returns
/// the corrections in force at the end and the events raised.
fn pair_with_a_wrong_suspect(j: usize, k: usize, wrong: usize) -> (Corrections, Vec<EventFrame>) {
    let mut cal = Calibrator::new(config(true));
    let h = hexad_h();
    let ug = UG_MPS2;
    let (mut out, mut events) = (Vec::new(), Vec::new());
    let mut version = 0;
    let mut in_force = Corrections::default();
    // Beyond the 30-s evidence window: a judgement on part of it must beat its rivals
    // by more (see `attribute`), the full window by AMBIGUITY_CHI2.
    let frames = cal.cfg.attribution_frames as u64 + 2000;
    for seq in 0..frames {
        let mut accel: [f64; 6] = std::array::from_fn(|i| h[(i, 0)] * 20.0 - in_force.dc0_mps2[i]);
        accel[j] += 250.0 * ug;
        accel[k] += 400.0 * ug;
        let c = CompFrame { seq, coeff_version: version, valid: icd::frames::ALL_ACCELS, accel_mps2: accel, ..Default::default() };
        let mut e = EstFrame { seq, f_body_mps2: [20.0, 0.0, 0.0], ..Default::default() };
        if seq < 800 {
            e.suspects = 1 << wrong;
            e.fault_estimate_mps2[wrong] = -266.0 * ug;
        }
        cal.push_comp(&c);
        cal.push_est(&e);
        cal.drain(&mut out, &mut events);
        for u in out.drain(..) {
            if u.version <= version {
                continue;
            }
            version = u.version;
            in_force = Corrections { dc0_mps2: u.dc0_mps2, dc1: u.dc1, dc2_per_mps2: u.dc2_per_mps2 };
        }
    }
    (*cal.corrections(), events)
}

/// A pair the evidence tells apart once it has grown (sensors 1 and 4, opposite: its
/// nearest rival is 47 µg away, ~3.8σ of a full window without baseline): ambiguous for
/// its first seconds, held — the evidence is kept, not forgotten when the weigher stops
/// suspecting — then the calibrator's own
/// attribution corrects the right two, and the healthy suspect ends uncorrected.
#[test]
fn the_evidence_overrules_a_wrong_suspect() {
    let ug = UG_MPS2;
    let (t, _) = pair_with_a_wrong_suspect(0, 3, 1);
    assert!((t.dc0_mps2[0] - 250.0 * ug).abs() < 5.0 * ug && (t.dc0_mps2[3] - 400.0 * ug).abs() < 5.0 * ug, "{t:?}");
    assert_eq!(t.dc0_mps2[1], 0.0, "{t:?}");
}

/// The table-5 pair (sensors 1 and 2, adjacent, 400/250 = 1.6): it has a twin 11.8 µg
/// away, within the evidence's noise — the calibrator says so (an `ambiguous` event
/// naming the pair and its twin) and corrects neither, nor the wrong suspect.
#[test]
fn a_pair_within_noise_of_its_twin_is_ambiguous_and_left_alone() {
    let (t, events) = pair_with_a_wrong_suspect(0, 1, 2);
    assert_eq!(t, Corrections::default(), "{t:?}");
    let said: Vec<_> = events.iter().filter(|e| e.kind == icd::frames::EventKind::Ambiguous as u32).collect();
    assert_eq!(said.len(), 1, "said once while the sensors in question stay: {said:?}");
    assert!(said.iter().any(|e| e.value as u8 == 0b11 || e.value2 as u8 == 0b11), "the true pair is one of the two: {said:?}");
}

#[test]
fn an_error_past_the_isolation_limit_condemns_the_sensor() {
    let mut cal = Calibrator::new(config(true));
    let out = fly(&mut cal, 0..450, 4, 2.0);
    let u = out.iter().find(|u| u.condemn != 0).expect("condemned");
    assert_eq!((u.condemn, u.sensors), (1 << 4, 0));
    assert_eq!(cal.corrections().dc0_mps2[4], 0.0, "no correction for a condemned sensor");
}

/// CA-4's bands at their edges. The isolation limit (50 mg): 47 mg is corrected, 53 mg
/// condemns the sensor — 3 mg either side, far beyond the 1 % (0.5 mg) the first fit may be
/// off by (`a_bias_on_a_suspect_becomes_one_update`).
#[test]
fn the_isolation_limit_divides_correction_from_condemnation() {
    for (bias_mg, condemned) in [(47.0, false), (53.0, true)] {
        let mut cal = Calibrator::new(config(true));
        let out = fly(&mut cal, 0..450, 4, bias_mg * MG_MPS2);
        let u = out.iter().find(|u| u.is_decision()).expect("a decision");
        assert_eq!(u.condemn == 1 << 4, condemned, "{bias_mg} mg: {u:?}");
        assert_eq!(u.sensors == 1 << 4, !condemned, "{bias_mg} mg: {u:?}");
    }
}

/// The dead band (20 µg at the sensor's input): once a 10 mg bias is corrected, a further
/// 15 µg leaves the correction alone for good, a further 25 µg is corrected by one update,
/// decided as the window's estimate of the step crosses the band: between 20 and 25 µg (the
/// fits are noise-free here, so the edges can be this close: the first correction is checked
/// to be within 5 µg, less than either margin).
#[test]
fn a_change_within_the_dead_band_is_left_alone_and_one_past_it_corrected() {
    let b = 10.0 * MG_MPS2;
    for (extra_ug, corrected) in [(15.0, false), (25.0, true)] {
        let cfg = config(true);
        let mut cal = Calibrator::new(cfg);
        let mut out = Vec::new();
        let mut version = 0;
        let mut dc0 = 0.0;
        // Phase 1: the bias until it is corrected; phase 2, from 20 s on (twice the fit's
        // window after the correction): the bias steps by `extra_ug` beyond it.
        for seq in 0..16_000u64 {
            let extra = if seq >= 8000 { extra_ug * UG_MPS2 } else { 0.0 };
            // What the compensated output carries: the bias and its step, less the correction
            // in force.
            let (c, e) = frames(seq, 2, b + extra - if version > 0 { dc0 } else { 0.0 }, version);
            cal.push_comp(&c);
            cal.push_est(&e);
            let before = out.len();
            cal.drain(&mut out, &mut Vec::new());
            for u in &out[before..] {
                if u.sensors != 0 {
                    // Played at once: the test is the compensator, without its latency.
                    version = u.version;
                    dc0 = u.dc0_mps2[2];
                }
            }
            if seq == 7999 {
                assert_eq!(version, 1, "the 10 mg bias is corrected once");
                assert!((dc0 - b).abs() < 5.0 * UG_MPS2, "first correction {} µg off", (dc0 - b) / UG_MPS2);
            }
        }
        let updates: Vec<_> = out.iter().filter(|u| u.sensors != 0).collect();
        if corrected {
            assert_eq!(updates.len(), 2, "+{extra_ug} µg: {updates:?}");
            let step = updates[1].dc0_mps2[2] - updates[0].dc0_mps2[2];
            assert!((20.0..=extra_ug).contains(&(step / UG_MPS2)), "step {} µg", step / UG_MPS2);
        } else {
            assert_eq!(updates.len(), 1, "+{extra_ug} µg: {updates:?}");
        }
    }
}

#[test]
fn the_classical_scheme_only_counts() {
    let mut cal = Calibrator::new(config(false));
    // 2.5 s: the proposed scheme decides a correction after one (a_bias_on_a_suspect…).
    let out = fly(&mut cal, 0..1000, 2, 0.1);
    assert_eq!(out, [CoeffUpdate { watermark_seq: 1000, ..Default::default() }]);
}

/// CA-2's joint estimate on its own: with no noise the least squares on the residual gives
/// the planted errors back exactly (1e-12 m/s² is rounding), for one sensor and for two at
/// once, on six sensors and on five (the projector of the five: what flight uses after an
/// isolation); it declines what it cannot solve — four usable sensors (one parity
/// dimension: CA's five-sensor floor), no suspect, or three (three unknowns fit the parity
/// space exactly) — and never estimates a sensor outside the usable set.
#[test]
fn the_joint_estimate_gives_back_planted_errors_and_declines_what_it_cannot_solve() {
    let ug = icd::UG_MPS2;
    let residual = |ip: &SMatrix<f64, ACCELS, ACCELS>, b: &[f64; ACCELS]| -> [f64; ACCELS] {
        let r = ip * nalgebra::SVector::<f64, ACCELS>::from_row_slice(b);
        std::array::from_fn(|i| r[i])
    };
    let close = |got: [f64; ACCELS], want: [f64; ACCELS]| (0..ACCELS).all(|i| (got[i] - want[i]).abs() < 1e-12);
    let all = icd::frames::ALL_ACCELS;
    let ip6 = icd::geometry::residual_projector(all).unwrap();
    let pair = [250.0 * ug, 400.0 * ug, 0.0, 0.0, 0.0, 0.0];
    let got = Calibrator::joint_estimates(&ip6, all, &residual(&ip6, &pair), 0b000011).unwrap();
    assert!(close(got, pair), "{got:?}");
    let five = all & !(1 << 5);
    let ip5 = icd::geometry::residual_projector(five).unwrap();
    let single = [0.0, 0.0, 0.0, 700.0 * ug, 0.0, 0.0];
    let got = Calibrator::joint_estimates(&ip5, five, &residual(&ip5, &single), 0b001000).unwrap();
    assert!(close(got, single), "five sensors: {got:?}");
    // Sensor 6 is out: tracked or not, it is neither estimated nor counted.
    let got = Calibrator::joint_estimates(&ip5, five, &residual(&ip5, &single), 0b101000).unwrap();
    assert!(close(got, single), "the unusable sensor is left out: {got:?}");
    let four = five & !(1 << 4);
    let ip4 = icd::geometry::residual_projector(four).unwrap();
    assert_eq!(Calibrator::joint_estimates(&ip4, four, &residual(&ip4, &single), 0b001000), None, "four sensors");
    assert_eq!(Calibrator::joint_estimates(&ip6, all, &residual(&ip6, &pair), 0), None, "no suspect");
    assert_eq!(Calibrator::joint_estimates(&ip6, all, &residual(&ip6, &pair), 0b000111), None, "three suspects");
}
