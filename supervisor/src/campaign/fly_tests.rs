//! The twin a run forks off its proposed flight is the fault-free flight flown alone.

use super::*;
use crate::campaign::{Campaign, draw};

/// A flight of `scenario` alone, in lockstep, from the campaign's truth: its report and
/// the parity tests and alarms its watch counted over the whole flight (no onset: what is
/// counted from one is the faulty flights' figure, not the twin's).
fn fly_alone(base: &Base, scenario: Scenario) -> (Report, u64, u64) {
    let run = base.run_config(scenario);
    let mut watch = Watch::new(&run, base.injection_s, u64::MAX, true);
    let mut pipeline = Pipeline::new(&run);
    let mut emulator = Emulator::with_trajectory(&run.scenario, &base.ground, Box::new(base.truth.replay()));
    while let Some((raw, truth)) = emulator.step() {
        watch.on_truth(&truth);
        pipeline.step(&raw, &mut watch);
    }
    pipeline.finish(&mut watch);
    let report = watch.recorder.report(&crate::record::lockstep_counters(&pipeline.counts), crate::LOCKSTEP, Vec::new());
    (report, watch.tests, watch.alarms)
}

/// What of a report the flight's frames decide (not the wall clock it flew by).
fn flown_part(r: &Report) -> serde_json::Value {
    let mut v = serde_json::to_value(r).expect("JSON");
    for clock in ["wall_s", "sustained_fps", "latency_us", "supervisor_cpu_percent", "processes", "emitter_late_max_us"] {
        v.as_object_mut().expect("an object").remove(clock);
    }
    v
}

/// A fault-free run (the twin never forks: it is the proposed flight throughout), a pair
/// from 100 s and a single fault: each twin's report is, bit for bit, that of the run's
/// scenario without its faults flown alone — and so are its tests and false alarms. Fails
/// when the twin forks one frame late. Two plants it cannot see, and why they change no
/// figure: forking off the classical flight (on samples without a fault the two schemes fly
/// bit for bit alike — every fault-free run of mc-1000 has without = with, false alarms
/// and all), and keeping the faulty run's scenario in the twin's recorder (a report shows
/// nothing of the scenario's faults; the truth frames carry them).
#[test]
fn a_forked_twin_is_the_fault_free_flight_flown_alone() {
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/mc-smoke.toml");
    let campaign = Campaign::load(&file).expect("mc-smoke loads");
    // The first run of each family, flown (four flights each) a core each at a time.
    let mut firsts: Vec<(u32, draw::Draw)> = Vec::new();
    for r in 0..campaign.info.file.runs {
        let d = draw::draw(&campaign.info.file, r);
        if !firsts.iter().any(|(_, first)| first.family == d.family) {
            firsts.push((r, d));
        }
    }
    crate::parallel::map_on_every_core(&firsts, |(r, d)| {
        let flown = campaign.fly(*r, true);
        let fault_free = campaign.base.scenario_of(d, Scheme::PROPOSED, false);
        let (alone, tests, alarms) = fly_alone(&campaign.base, fault_free);
        assert_eq!(flown_part(&flown.fault_free), flown_part(&alone), "run {r}'s twin");
        assert_ne!(alone.nav_digest, format!("{:016x}", crate::record::FNV_OFFSET), "the digests were compared, not two of nothing");
        assert_eq!((flown.record.tests, flown.record.false_alarms), (tests, alarms), "run {r}'s tests and alarms");
        assert_eq!(flown.record.fault_free_apogee_km.to_bits(), apogee_km(&alone).to_bits());
    });
    let families: Vec<usize> = firsts.iter().map(|(_, d)| d.family).collect();
    assert_eq!(families.len(), campaign.info.file.families.len(), "every family flown: {families:?}");
}
