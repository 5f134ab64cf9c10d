//! criterion micro-benchmarks of the kernels every frame goes through (issue 5, point 3):
//! LSE, parity and the generalized-likelihood isolation test, the weight rule, an NLMS
//! step, a coefficient update, a strapdown step, compensation — and each stage's whole
//! step, so the per-frame budget can be read against the fast-pace throughput.
//!
//! The inputs are real: frames of the default GTO ascent, 100 s after lift-off (thrust
//! on), through the ground calibration. Run: `cargo bench -p bench --bench kernels`.

use calibrator::fit::WindowFit;
use calibrator::lms::Nlms;
use calibrator::{Calibrator, CalibratorConfig};
use compensator::Compensator;
use criterion::{Criterion, criterion_group, criterion_main};
use fdi_weigher::{Weigher, WeigherConfig, lse, weight_rule};
use icd::ACCELS;
use icd::calibration::GroundCalibration;
use icd::frames::{CompFrame, EstFrame, RawFrame};
use icd::geometry::{hexad_h, parity_matrix, residual_projector};
use icd::scenario::Scenario;
use nalgebra::SVector;
use navigator::Navigator;
use sensor_emulator::Emulator;
use std::hint::black_box;

const FRAMES: usize = 4096;

struct Inputs {
    scenario: Scenario,
    ground: GroundCalibration,
    emulator: Emulator,
    raw: Vec<RawFrame>,
    comp: Vec<CompFrame>,
    est: Vec<EstFrame>,
}

/// 4096 consecutive frames of each kind from 100 s into the default ascent.
fn inputs() -> Inputs {
    let scenario = Scenario::parse("name = \"bench\"\nprofile = \"gto\"\n", "bench").expect("scenario");
    let ground = GroundCalibration::builtin();
    let mut emulator = Emulator::new(&scenario, &ground);
    const FROM: u64 = 40_000;
    for _ in 0..FROM {
        emulator.step();
    }
    // Taken up at that frame, as after a restart.
    let mut comp = Compensator::new(&ground).resumed(FROM, &[], 0);
    let mut weigher = Weigher::new(WeigherConfig::from_scenario(&scenario)).resumed(FROM);
    let mut events = Vec::new();
    let raw: Vec<RawFrame> = (0..FRAMES).map(|_| emulator.step().expect("frame").0).collect();
    let comp_frames: Vec<CompFrame> = raw.iter().filter_map(|r| comp.step(r, &mut events)).collect();
    let est: Vec<EstFrame> = comp_frames.iter().filter_map(|c| weigher.step(c, &mut events)).collect();
    assert_eq!((comp_frames.len(), est.len()), (FRAMES, FRAMES), "every frame through");
    Inputs { scenario, ground, emulator, raw, comp: comp_frames, est }
}

fn kernels(c: &mut Criterion) {
    let inp = inputs();
    let h = hexad_h();
    let v = parity_matrix();
    let m: [f64; ACCELS] = inp.comp[0].accel_mps2;
    let weights = [1.0, 0.75, 1.0, 1.0, 0.5, 1.0];

    c.bench_function("lse: weighted, six sensors", |b| b.iter(|| lse::solve(black_box(&h), black_box(&m), 0x3F, black_box(&weights))));
    c.bench_function("parity: V·m", |b| b.iter(|| black_box(&v) * SVector::<f64, ACCELS>::from(*black_box(&m))));
    let rp = residual_projector(0x3F).expect("six sensors");
    let r_mean = [3e-5, -1e-5, 2e-4, 0.0, -2e-5, 1e-5];
    c.bench_function("glt: rank the six single-fault hypotheses", |b| {
        b.iter(|| attribution::ranking(black_box(&rp), 0x3F, black_box(&r_mean), 2e-6, 1))
    });
    c.bench_function("glt: rank the fifteen fault pairs", |b| {
        b.iter(|| attribution::ranking(black_box(&rp), 0x3F, black_box(&r_mean), 2e-6, 2))
    });
    let errors: Vec<f64> = (0..64).map(|i| i as f64 * 30.0 * icd::UG_MPS2).collect();
    c.bench_function("weight rule: 64 errors", |b| b.iter(|| errors.iter().map(|e| weight_rule::weight_for(black_box(*e))).count()));

    let cal_cfg = CalibratorConfig::from_scenario(&inp.scenario);
    let mut nlms = Nlms::new(cal_cfg.lms_taps, cal_cfg.lms_step);
    let mut i = 0;
    c.bench_function("lms: one NLMS step", |b| {
        b.iter(|| {
            i = (i + 1) % FRAMES;
            nlms.step(black_box(inp.est[i].fault_estimate_mps2[2]))
        })
    });
    let mut fit = WindowFit::new(cal_cfg.window_frames);
    for k in 0..cal_cfg.window_frames {
        fit.push(30.0 + k as f64 * 1e-3, 1e-4 + k as f64 * 1e-9);
    }
    c.bench_function("coefficient update: push one sample into the window", |b| b.iter(|| fit.push(black_box(31.0), black_box(1.1e-4))));
    c.bench_function("coefficient update: solve the window (c0, c1, c2)", |b| b.iter(|| fit.solve(black_box(2e-5))));

    // Every stage below sees consecutive frames from here on (their seq guards drop
    // repeats); the inputs cycle through the 4096 frames.
    let mut seq = 1_000_000u64;
    let mut events = Vec::new();
    let mut comp = Compensator::new(&inp.ground).resumed(seq + 1, &[], 0);
    c.bench_function("compensation: one raw frame (six accelerometers, three gyros)", |b| {
        b.iter(|| {
            seq += 1;
            let r = RawFrame { seq, ..inp.raw[seq as usize % FRAMES] };
            events.clear();
            comp.step(black_box(&r), &mut events)
        })
    });
    let mut nav = Navigator::new(&inp.emulator.alignment());
    c.bench_function("strapdown: one navigator step", |b| {
        b.iter(|| {
            seq += 1;
            let e = EstFrame { seq, ..inp.est[seq as usize % FRAMES] };
            events.clear();
            nav.step(black_box(&e), &mut events)
        })
    });
    let mut weigher = Weigher::new(WeigherConfig::from_scenario(&inp.scenario)).resumed(seq + 1);
    c.bench_function("stage: one fdi-weigher step (LSE, parity, isolation, weights)", |b| {
        b.iter(|| {
            seq += 1;
            let f = CompFrame { seq, ..inp.comp[seq as usize % FRAMES] };
            events.clear();
            weigher.step(black_box(&f), &mut events)
        })
    });
    let mut cal = Calibrator::new(cal_cfg).resumed(seq + 1, &[]);
    let mut updates = Vec::new();
    c.bench_function("stage: one calibrator frame (NLMS, fits, bands)", |b| {
        b.iter(|| {
            seq += 1;
            let k = seq as usize % FRAMES;
            cal.push_comp(&CompFrame { seq, ..inp.comp[k] });
            cal.push_est(&EstFrame { seq, ..inp.est[k] });
            updates.clear();
            events.clear();
            cal.drain(&mut updates, &mut events);
        })
    });
    // A flight ends (step gives None): a fresh one is started, its set-up not timed.
    c.bench_function("stage: one sensor-emulator step (RK4 truth, sensor models)", |b| {
        b.iter_custom(|iters| {
            let mut emulator = Emulator::new(&inp.scenario, &inp.ground);
            let (mut timed, mut since) = (std::time::Duration::ZERO, std::time::Instant::now());
            for _ in 0..iters {
                if black_box(emulator.step()).is_none() {
                    timed += since.elapsed();
                    emulator = Emulator::new(&inp.scenario, &inp.ground);
                    since = std::time::Instant::now();
                }
            }
            timed + since.elapsed()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(300)).measurement_time(std::time::Duration::from_secs(1));
    targets = kernels
}
criterion_main!(benches);
