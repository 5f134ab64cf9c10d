//! The calibrator stage: in-flight estimation of the accelerometer coefficients (paper
//! §4.2), closing the loop through the compensator.
//!
//! It pairs the compensated outputs and the weigher's estimate of every frame by `seq`.
//! For each sensor the weigher's fault attribution holds at fault, it takes that sensor's
//! estimated error (against the other sensors, robust to two faults at once), removes the
//! random part with a normalized-LMS line enhancer, and fits e = c0 + c1·m + c2·m² over a
//! sliding window (m: the sensor's input predicted from the solution). Every quarter of a
//! second it judges each fit: inside the dead band nothing changes; in the correction band
//! the correction is added to the sensor's coefficient set and sent; past the isolation
//! limit the sensor is condemned. Each update names the frame from which it applies
//! (`latency` frames ahead), and every message carries the watermark that lets the
//! compensator wait for it deterministically.
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

pub mod fit;
pub mod lms;

use attribution::{Hypothesis, ResidualWindow, chi2_quantiles, select};
use fit::{MemoryFit, WindowFit};
use icd::frames::{CoeffUpdate, CompFrame, EstFrame, EventFrame, SensorMask};
use icd::geometry::hexad_h;
use icd::guard::{BadFrameCause, MAX_FLIGHT_FRAMES, plausible_accel_mps2};
use icd::scenario::Scenario;
use icd::stage::Stage;
use icd::{ACCELS, MG_MPS2, UG_MPS2};
use lms::Nlms;
use nalgebra::SMatrix;
use std::collections::VecDeque;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibratorConfig {
    /// Off in the classical scheme: the calibrator then only pairs and counts.
    pub enabled: bool,
    pub dead_band_mps2: f64,
    pub isolation_c0_mps2: f64,
    pub isolation_c1: f64,
    pub window_frames: usize,
    pub min_fit_frames: usize,
    pub scale_memory_frames: f64,
    pub attribution_frames: usize,
    pub fit_every: u64,
    pub lms_taps: usize,
    pub lms_step: f64,
    pub latency_frames: u64,
    /// σ of one error estimate (white noise of a sensor against the others).
    pub sigma_error_mps2: f64,
    /// σ of one sensor's white noise in one sample, and of its bias instability: the noise
    /// of the mean residual the calibrator attributes faults on.
    pub sigma_white_mps2: f64,
    pub sigma_bias_mps2: f64,
    /// Correlation time of the bias instability, in frames.
    pub bias_correlation_frames: f64,
    /// False-alarm probability of "is there a fault at all" (the weigher's, `[fdi]`).
    pub false_alarm_probability: f64,
}

impl CalibratorConfig {
    pub fn from_scenario(s: &Scenario) -> CalibratorConfig {
        let c = &s.calibration;
        let rate = s.rate_hz as f64;
        let white = s.sensors.accel_white_sigma_mps2(s.rate_hz);
        CalibratorConfig {
            enabled: s.scheme.in_flight_calibration,
            dead_band_mps2: c.dead_band_ug * UG_MPS2,
            isolation_c0_mps2: c.isolation_limit_mg * MG_MPS2,
            isolation_c1: c.isolation_limit_ppm * 1e-6,
            window_frames: (c.window_s * rate).round().max(1.0) as usize,
            min_fit_frames: (c.min_fit_s * rate).round().max(1.0) as usize,
            scale_memory_frames: c.scale_memory_s * rate,
            attribution_frames: (c.attribution_window_s * rate).round().max(1.0) as usize,
            fit_every: (s.rate_hz as u64 / 4).max(1),
            lms_taps: c.lms_taps as usize,
            lms_step: c.lms_step,
            latency_frames: c.update_latency_frames as u64,
            // Against the other five the error of a sensor is its noise over 1 − P_ii = 1/2.
            sigma_error_mps2: (white * 2f64.sqrt()).max(UG_MPS2),
            sigma_white_mps2: white,
            sigma_bias_mps2: s.sensors.accel_bias_instability_ug * UG_MPS2,
            bias_correlation_frames: s.sensors.accel_bias_correlation_s * rate,
            false_alarm_probability: s.fdi.false_alarm_probability,
        }
    }
}

/// The coefficient corrections the calibrator holds (totals against the ground calibration).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Corrections {
    pub dc0_mps2: [f64; ACCELS],
    pub dc1: [f64; ACCELS],
    pub dc2_per_mps2: [f64; ACCELS],
}

impl Corrections {
    /// The correction of sensor `i` at input `m`: what it adds back to an output.
    fn at(&self, i: usize, m: f64) -> f64 {
        self.dc0_mps2[i] + self.dc1[i] * m + self.dc2_per_mps2[i] * m * m
    }
}

struct SensorTrack {
    lms: Nlms,
    fit: WindowFit,
    /// The long memory that finds the scale terms (see `fit`).
    memory: MemoryFit,
    last_input: f64,
}

pub struct Calibrator {
    cfg: CalibratorConfig,
    h: SMatrix<f64, ACCELS, 3>,
    comp: VecDeque<CompFrame>,
    est: VecDeque<EstFrame>,
    paired: u64,
    next_seq: u64,
    /// The watermark last sent on its own (without an update).
    watermark_sent: u64,
    /// The last pair was refused (one `bad_frame` event per episode).
    pair_bad: bool,
    /// Events raised while working on a frame, handed out by the next drain.
    raised: Vec<EventFrame>,
    tracks: Vec<SensorTrack>,
    totals: Corrections,
    version: u32,
    /// The corrections of every version issued (version 0: none).
    history: Vec<(u32, Corrections)>,
    condemned: SensorMask,
    /// Residual projector of the last sensor set seen (it rarely changes).
    projector: Option<(SensorMask, SMatrix<f64, ACCELS, ACCELS>)>,
    /// Residuals of the outputs as the ground calibration alone would have made them,
    /// since there was first something to explain: unlike the weigher's window they do not
    /// change with each update, so their mean says which sensors are at fault with the
    /// whole window's precision (see `attribute`).
    evidence: ResidualWindow,
    evidence_set: SensorMask,
    /// The same residuals over the last quiet window before there was something to explain,
    /// ending where `recent` begins (frames enter it as they leave `recent`).
    baseline: ResidualWindow,
    /// The last `window_frames` residuals while nothing is to be explained: the calibrator's
    /// own detector tests their change from the baseline (see `attribute`).
    recent: ResidualWindow,
    /// The calibrator's own detector fired: something is to be explained, whatever the
    /// weigher says, until the evidence has been judged.
    alarm: bool,
    baseline_set: SensorMask,
    /// The calibrator's own attribution on that evidence, once there is enough of it.
    hypothesis: Option<Hypothesis>,
    detection: [f64; 3],
    selection: [f64; 3],
}

impl Calibrator {
    pub fn new(cfg: CalibratorConfig) -> Calibrator {
        let tracks = (0..ACCELS)
            .map(|_| SensorTrack {
                lms: Nlms::new(cfg.lms_taps, cfg.lms_step),
                fit: WindowFit::new(cfg.window_frames),
                memory: MemoryFit::new(cfg.scale_memory_frames),
                last_input: 0.0,
            })
            .collect();
        Calibrator {
            cfg,
            h: hexad_h(),
            comp: VecDeque::new(),
            est: VecDeque::new(),
            paired: 0,
            next_seq: 0,
            watermark_sent: 0,
            pair_bad: false,
            raised: Vec::new(),
            tracks,
            totals: Corrections::default(),
            version: 0,
            history: vec![(0, Corrections::default())],
            condemned: 0,
            projector: None,
            evidence: ResidualWindow::new(cfg.attribution_frames),
            evidence_set: 0,
            baseline: ResidualWindow::new(cfg.attribution_frames),
            recent: ResidualWindow::new(cfg.window_frames),
            alarm: false,
            baseline_set: 0,
            hypothesis: None,
            detection: chi2_quantiles(cfg.false_alarm_probability),
            selection: chi2_quantiles(attribution::SELECTION_PROBABILITY),
        }
    }

    /// Frames seen on both inputs and worked on.
    pub fn frames_done(&self) -> u64 {
        self.paired
    }

    /// The seq after the last frame worked on (where a restart would take up the flight).
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// A restarted calibrator: the corrections, versions and condemned sensors of every
    /// update decided before the restart are its own again; its fits and evidence start
    /// afresh from `from_seq`.
    pub fn resumed(mut self, from_seq: u64, updates: &[CoeffUpdate]) -> Calibrator {
        for u in updates.iter().filter(|u| u.sensors != 0 || u.condemn != 0) {
            self.totals = Corrections { dc0_mps2: u.dc0_mps2, dc1: u.dc1, dc2_per_mps2: u.dc2_per_mps2 };
            self.version = u.version;
            self.condemned = u.condemn;
            self.history.push((u.version, self.totals));
        }
        self.next_seq = from_seq;
        self.watermark_sent = from_seq;
        self
    }

    pub fn corrections(&self) -> &Corrections {
        &self.totals
    }

    pub fn push_comp(&mut self, c: &CompFrame) {
        self.comp.push_back(*c);
    }

    pub fn push_est(&mut self, e: &EstFrame) {
        self.est.push_back(*e);
    }

    /// What of a pair of frames may be used: `None` for a pair not to be worked on at all
    /// (a repeat, a seq outside any flight), else the comp frame with every sample that is
    /// not finite or out of range taken out of `valid`, and whether the pair may feed the
    /// fits (an estimate that is not finite or out of range may not: it would stay in the
    /// windows for good). Each refusal raises a `bad_frame` event, once per episode.
    fn admit(&mut self, c: &CompFrame, e: &EstFrame, events: &mut Vec<EventFrame>) -> Option<(CompFrame, bool)> {
        let cause = if c.seq >= MAX_FLIGHT_FRAMES {
            Some((BadFrameCause::OutsideAnyFlight, c.seq as f64))
        } else if c.seq < self.next_seq {
            Some((BadFrameCause::Repeat, c.seq as f64))
        } else {
            None
        };
        if let Some((cause, value)) = cause {
            events.push(cause.event(Stage::Calibrator, c.seq, c.t_ns, value));
            return None;
        }
        let mut admitted = *c;
        for i in 0..ACCELS {
            if c.valid & (1 << i) != 0 && !plausible_accel_mps2(c.accel_mps2[i]) {
                admitted.valid &= !(1 << i);
            }
        }
        let bad = e.f_body_mps2.iter().chain(&e.fault_estimate_mps2).copied().find(|x| !plausible_accel_mps2(*x));
        let bad = bad.or_else(|| (admitted.valid != c.valid).then(|| c.accel_mps2[(c.valid & !admitted.valid).trailing_zeros() as usize]));
        match bad {
            Some(x) if !std::mem::replace(&mut self.pair_bad, true) => {
                let cause = if admitted.valid != c.valid { BadFrameCause::AccelSample } else { BadFrameCause::SpecificForce };
                events.push(cause.event(Stage::Calibrator, c.seq, c.t_ns, x));
            }
            Some(_) => {}
            None => self.pair_bad = false,
        }
        let usable_estimate = e.f_body_mps2.iter().chain(&e.fault_estimate_mps2).all(|x| plausible_accel_mps2(*x));
        Some((admitted, usable_estimate))
    }

    /// Works on every frame seen on both inputs; appends the messages to send: updates as
    /// they are decided, then one watermark if any frame was worked on. A pair it cannot
    /// use raises a `bad_frame` event in `events` (see [`Calibrator::admit`]).
    pub fn drain(&mut self, out: &mut Vec<CoeffUpdate>, events: &mut Vec<EventFrame>) {
        let mut last_seq = None;
        while let (Some(c), Some(e)) = (self.comp.front(), self.est.front()) {
            if c.seq < e.seq {
                // The weigher dropped it (a repeat): nothing to pair with.
                self.comp.pop_front();
                continue;
            }
            if e.seq < c.seq {
                self.est.pop_front();
                continue;
            }
            let (c, e) = (self.comp.pop_front().expect("front"), self.est.pop_front().expect("front"));
            let Some((c, usable)) = self.admit(&c, &e, events) else { continue };
            self.paired += 1;
            self.next_seq = c.seq + 1;
            last_seq = Some(c.seq);
            if self.cfg.enabled && usable {
                if let Some(u) = self.step(&c, &e) {
                    out.push(u);
                }
            }
        }
        events.append(&mut self.raised);
        // The watermark lets the compensator run up to `latency_frames` ahead of it: a
        // quarter of that between two keeps it going with a wake-up per 32 frames, not
        // per frame (the compensator and the supervisor each wake for one).
        let every = icd::services::watermark_every_frames(self.cfg.latency_frames);
        if let Some(s) = last_seq.filter(|s| s + 1 - self.watermark_sent.min(s + 1) >= every) {
            out.push(CoeffUpdate { watermark_seq: s + 1, ..Default::default() });
            self.watermark_sent = s + 1;
        }
    }

    /// The weigher's estimates (of the error left after the correction in force), taken
    /// back to the ground calibration: the fallback when too many sensors are in question.
    fn weigher_errors_against_ground(e: &EstFrame, inputs: &[f64; ACCELS], in_force: &Corrections) -> [f64; ACCELS] {
        std::array::from_fn(|i| {
            let m = inputs[i];
            e.fault_estimate_mps2[i] + in_force.at(i, m)
        })
    }

    /// The corrections in force for a coefficient-set version.
    fn totals_of(&self, version: u32) -> Corrections {
        self.history.iter().rev().find(|(v, _)| *v == version).map_or(self.totals, |(_, t)| *t)
    }

    fn residual_projector(&mut self, valid: SensorMask) -> Option<SMatrix<f64, ACCELS, ACCELS>> {
        match self.projector {
            Some((mask, p)) if mask == valid => Some(p),
            _ => {
                let p = icd::geometry::residual_projector(valid)?;
                self.projector = Some((valid, p));
                Some(p)
            }
        }
    }

    /// The frame's LSE residual as the ground calibration alone would have made it (the
    /// correction in force for the frame's own coefficient set added back), over `valid`.
    fn ground_residual(
        c: &CompFrame,
        ip: &SMatrix<f64, ACCELS, ACCELS>,
        valid: SensorMask,
        inputs: &[f64; ACCELS],
        in_force: &Corrections,
    ) -> [f64; ACCELS] {
        let m = nalgebra::SVector::<f64, ACCELS>::from_fn(|i, _| {
            let x = inputs[i];
            let ground = c.accel_mps2[i] + in_force.at(i, x);
            if valid & (1 << i) != 0 { ground } else { 0.0 }
        });
        let r = ip * m;
        std::array::from_fn(|i| r[i])
    }

    /// Feeds the evidence (or, while nothing is to be explained, the baseline) and, on the
    /// judging grid, attributes the mean residual: at most two sensors, as the weigher does,
    /// but over up to a whole window. In the first window after the onset the attribution
    /// is on the change since the baseline, which takes out what the six sensors showed
    /// before (their drift and ground-calibration residue, some 10–50 µg): that is when
    /// near-equivalent pairs are told apart. Then the choice holds: later the baseline is
    /// stale (the residue varies with the input — measured: judged against the drift floor
    /// alone, the pair flipped to a near-equivalent one at the next staging).
    fn attribute(&mut self, seq: u64, valid: SensorMask, ip: &SMatrix<f64, ACCELS, ACCELS>, r: &[f64; ACCELS], something_to_explain: bool) {
        if !something_to_explain {
            if valid != self.baseline_set {
                self.baseline.clear();
                self.recent.clear();
                self.baseline_set = valid;
            }
            if let Some(older) = self.recent.push_evicting(r) {
                self.baseline.push(&older);
            }
            self.evidence.clear();
            self.hypothesis = None;
            if seq % self.cfg.fit_every == 0 && self.slow_detection(valid) {
                // The evidence starts with the window that showed it.
                tracing::debug!(seq, "the calibrator's own detector: something to explain");
                self.alarm = true;
                self.evidence_set = valid;
                for f in self.recent.frames() {
                    self.evidence.push(f);
                }
                self.recent.clear();
            }
            return;
        }
        if valid != self.evidence_set {
            tracing::debug!(seq, valid, was = self.evidence_set, "evidence restarts: new sensor set");
            self.evidence.clear();
            self.hypothesis = None;
            self.evidence_set = valid;
        }
        if self.evidence.len() >= self.cfg.attribution_frames {
            // The attribution is made; the evidence has done its work. Had the calibrator's
            // own detector raised it and nothing is found, it was a false alarm: quiet again.
            if self.alarm && self.hypothesis.as_ref().is_none_or(|h| h.suspects == 0 && h.ambiguity.is_none()) {
                self.alarm = false;
            }
            return;
        }
        self.evidence.push(r);
        let with_baseline = self.baseline_set == valid && self.baseline.len() >= self.cfg.min_fit_frames;
        let reference = if with_baseline { self.baseline.mean() } else { [0.0; ACCELS] };
        if seq % self.cfg.fit_every == 0
            && self.evidence.len() >= self.cfg.min_fit_frames
            && self.evidence.len() < self.cfg.attribution_frames
        {
            let n = self.evidence.len() as f64;
            let white2 = self.cfg.sigma_white_mps2.powi(2);
            let (baseline_noise2, drift2) = if with_baseline {
                // A Gauss–Markov bias moves by σ·√(2·Δt/τ) over Δt ≪ τ.
                let since_frames = n + self.baseline.len() as f64 / 2.0;
                (
                    white2 / self.baseline.len() as f64,
                    self.cfg.sigma_bias_mps2.powi(2) * (2.0 * since_frames / self.cfg.bias_correlation_frames).min(1.0),
                )
            } else {
                (0.0, self.cfg.sigma_bias_mps2.powi(2))
            };
            let sigma_mean = (white2 / n + baseline_noise2 + drift2).sqrt();
            let mean = self.evidence.mean();
            let change: [f64; ACCELS] = std::array::from_fn(|i| mean[i] - reference[i]);
            let current = self.hypothesis.take().unwrap_or_else(Hypothesis::none);
            // No stickiness while the evidence grows: near-equivalent pairs (measured: the
            // table-5 adjacent pair and sensors 3 + 5 stay within 3 χ² of each other after
            // 10 s) must be free to swap until the choice is final at the window's end.
            // A judgement made on part of the evidence must beat its rivals by more: its noise
            // model is least sure when there is least data (measured: a wrong pair led the
            // true one by more than the plain margin 7 s into its evidence, and was acted on).
            let young = (self.cfg.attribution_frames as f64 / n).max(1.0);
            let h = select(
                ip,
                valid,
                &change,
                sigma_mean,
                &self.detection,
                &self.selection,
                &Hypothesis::none(),
                attribution::AMBIGUITY_CHI2 * young,
            );
            if tracing::enabled!(tracing::Level::TRACE) {
                let top: Vec<_> = attribution::ranking(ip, valid, &change, sigma_mean, 2).into_iter().take(3).collect();
                tracing::trace!(seq, ?top, sigma_mean_ug = sigma_mean / UG_MPS2, "pairs");
            }
            if h.suspects != current.suspects {
                tracing::debug!(seq, suspects = h.suspects, was = current.suspects, with_baseline, "attribution on the evidence");
            }
            if let Some((a, b)) = h.ambiguity.filter(|now| current.ambiguity.is_none_or(|w| (w.0 | w.1) != (now.0 | now.1))) {
                // Said once per episode: until the explanations in question change.
                self.raised
                    .push(EventFrame::new(icd::frames::EventKind::Ambiguous, Stage::Calibrator, seq, 0).with_values(a as f64, b as f64));
            }
            self.hypothesis = Some(h);
        }
    }

    /// The calibrator's own detector, slower and finer than the weigher's two-second test: the
    /// change of the mean residual over the last `window_frames` from the baseline before it,
    /// tested against the detection threshold (χ² with n − 3 degrees of freedom, at the
    /// flight's false-alarm probability) with the σ of that change: white noise averaged over
    /// both windows, and the bias instability's drift from one to the other. A small fault the
    /// weigher cannot see for minutes — a scale error in a coast, or early in a burn whose
    /// thrust grows — is seen here within seconds of showing above that σ, and a pair of
    /// faults the weigher rightly holds as ambiguous is still given to the evidence.
    fn slow_detection(&self, valid: SensorMask) -> bool {
        let n = valid.count_ones() as usize;
        if n < 5 || !self.recent.is_full() || self.baseline.len() < self.cfg.min_fit_frames || self.baseline_set != valid {
            return false;
        }
        let (w, b) = (self.recent.len() as f64, self.baseline.len() as f64);
        let white2 = self.cfg.sigma_white_mps2.powi(2);
        // A Gauss–Markov bias moves by σ·√(2·Δt/τ) over Δt ≪ τ; Δt between the windows'
        // centres.
        let gap = (w + b) / 2.0;
        let drift2 = self.cfg.sigma_bias_mps2.powi(2) * (2.0 * gap / self.cfg.bias_correlation_frames).min(1.0);
        let sigma2 = white2 / w + white2 / b + drift2;
        let (recent, base) = (self.recent.mean(), self.baseline.mean());
        let change: f64 = (0..ACCELS).filter(|i| valid & (1 << i) != 0).map(|i| (recent[i] - base[i]).powi(2)).sum();
        change / sigma2 > self.detection[n - 4]
    }

    /// Errors of the sensors of `tracked` (at most two: three unknowns would fit the
    /// three-dimensional parity space exactly, noise included), estimated jointly by least
    /// squares on the residual `r` — jointly, so that two faulty sensors do not leak into
    /// each other's estimate.
    fn joint_estimates(
        ip: &SMatrix<f64, ACCELS, ACCELS>,
        valid: SensorMask,
        r: &[f64; ACCELS],
        tracked: SensorMask,
    ) -> Option<[f64; ACCELS]> {
        let cols: Vec<usize> = (0..ACCELS).filter(|i| tracked & valid & (1 << i) != 0).collect();
        if cols.is_empty() || cols.len() > 2 || valid.count_ones() < 5 {
            return None;
        }
        let a = nalgebra::DMatrix::from_fn(ACCELS, cols.len(), |row, k| ip[(row, cols[k])]);
        let b = (a.transpose() * &a).try_inverse()? * a.transpose() * nalgebra::DVector::from_row_slice(r);
        let mut out = [0.0; ACCELS];
        for (k, &i) in cols.iter().enumerate() {
            out[i] = b[k];
        }
        Some(out)
    }

    fn step(&mut self, c: &CompFrame, e: &EstFrame) -> Option<CoeffUpdate> {
        // Errors are kept against the ground calibration, so a window survives every
        // update and keeps learning c1 from the whole burn's input variation.
        let in_force = self.totals_of(c.coeff_version);
        let calibrated: SensorMask = (0..ACCELS)
            .filter(|&i| self.totals.dc0_mps2[i] != 0.0 || self.totals.dc1[i] != 0.0 || self.totals.dc2_per_mps2[i] != 0.0)
            .fold(0, |m, i| m | (1 << i));
        let f = nalgebra::Vector3::from(e.f_body_mps2);
        let inputs: [f64; ACCELS] = std::array::from_fn(|i| self.h.row(i).transpose().dot(&f));
        let valid = c.valid & !self.condemned;
        let ip = self.residual_projector(valid);
        let (tracked, errors) = match ip {
            Some(ip) => {
                let r = Self::ground_residual(c, &ip, valid, &inputs, &in_force);
                // While the evidence names sensors at fault, it goes on even when the weigher
                // is quiet for a moment (a correction was just undone, say): restarting
                // would take post-onset data into the baseline.
                // An ambiguity in force is something to explain too: the evidence must grow
                // until it tells the two apart, not be forgotten into the baseline.
                let attributed = self.hypothesis.as_ref().map_or(0, |h| h.suspects | h.ambiguity.map_or(0, |(a, b)| a | b));
                let alarm = self.alarm;
                self.attribute(c.seq, valid, &ip, &r, alarm || e.suspects | calibrated | attributed != 0);
                // The calibrator's own attribution once it has one; until then the
                // weigher's suspects and the sensors already corrected.
                let wanted = match &self.hypothesis {
                    Some(h) if h.suspects != 0 => h.suspects,
                    _ => e.suspects | calibrated,
                };
                match Self::joint_estimates(&ip, valid, &r, wanted) {
                    Some(errors) => (wanted, errors),
                    None => (e.suspects, Self::weigher_errors_against_ground(e, &inputs, &in_force)),
                }
            }
            None => (e.suspects, Self::weigher_errors_against_ground(e, &inputs, &in_force)),
        };
        for i in 0..ACCELS {
            let usable = valid & (1 << i) != 0;
            let track = &mut self.tracks[i];
            if !usable || tracked & (1 << i) == 0 {
                if !track.fit.is_empty() {
                    track.fit.clear();
                    track.memory.clear();
                    track.lms.reset();
                }
                continue;
            }
            let m = inputs[i];
            let filtered = track.lms.step(errors[i]);
            track.fit.push(m, filtered);
            track.memory.push(m, filtered);
            track.last_input = m;
        }
        if c.seq % self.cfg.fit_every != 0 || c.coeff_version < self.version {
            // Judge only on frames made with the newest set: the effect of the last
            // update must be seen before the next is decided.
            return None;
        }
        let Some(attributed) = self.hypothesis.as_ref().map(|h| h.suspects).filter(|&s| s != 0) else {
            // Nothing is decided before the evidence names the sensors at fault.
            return None;
        };
        let mut changed: SensorMask = 0;
        let mut condemn: SensorMask = 0;
        let mut next = self.totals;
        for i in 0..ACCELS {
            if calibrated & !attributed & (1 << i) != 0 {
                // Corrected once, but the evidence now puts the fault elsewhere: undo it.
                next.dc0_mps2[i] = 0.0;
                next.dc1[i] = 0.0;
                next.dc2_per_mps2[i] = 0.0;
                changed |= 1 << i;
                continue;
            }
            if attributed & (1 << i) == 0 {
                continue;
            }
            let track = &self.tracks[i];
            if track.fit.len() < self.cfg.min_fit_frames {
                continue;
            }
            let scale = track.memory.scale_terms(self.cfg.sigma_error_mps2);
            let Some(theta) = track.fit.solve_about(self.cfg.sigma_error_mps2, scale) else { continue };
            let m = track.last_input;
            let d = [theta[0] - self.totals.dc0_mps2[i], theta[1] - self.totals.dc1[i], theta[2] - self.totals.dc2_per_mps2[i]];
            let at_input = d[0] + d[1] * m + d[2] * m * m;
            tracing::debug!(
                sensor = i + 1,
                seq = c.seq,
                input_mps2 = m,
                c0 = theta[0],
                c1 = theta[1],
                c2 = theta[2],
                change_ug = at_input / UG_MPS2,
                "fit"
            );
            // Judged at the sensor's current input: a new split between c0 and c1·m that
            // changes nothing there is not worth an update.
            if at_input.abs() < self.cfg.dead_band_mps2 {
                continue;
            }
            if theta[0].abs() > self.cfg.isolation_c0_mps2 || theta[1].abs() > self.cfg.isolation_c1 {
                condemn |= 1 << i;
            } else {
                next.dc0_mps2[i] = theta[0];
                next.dc1[i] = theta[1];
                next.dc2_per_mps2[i] = theta[2];
                changed |= 1 << i;
            }
        }
        if changed == 0 && condemn == 0 {
            return None;
        }
        self.totals = next;
        self.condemned |= condemn;
        self.version += 1;
        self.history.push((self.version, self.totals));
        tracing::debug!(version = self.version, seq = c.seq, sensors = changed, condemn, "coefficient update");
        Some(CoeffUpdate {
            watermark_seq: c.seq + 1,
            effective_seq: c.seq + self.cfg.latency_frames,
            t_emit_ns: 0,
            version: self.version,
            sensors: changed,
            condemn: self.condemned,
            _pad: [0; 2],
            dc0_mps2: self.totals.dc0_mps2,
            dc1: self.totals.dc1,
            dc2_per_mps2: self.totals.dc2_per_mps2,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use icd::scenario::Scheme;

    fn config(enabled: bool) -> CalibratorConfig {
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
    fn frames(seq: u64, bias_on: usize, bias: f64, version: u32) -> (CompFrame, EstFrame) {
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

    /// A steady 10 mg error on a suspect becomes one update, 1 % close or better, applying
    /// `latency` frames after the frame it was decided on; then, once the compensator has
    /// applied it and the error is gone, nothing more.
    #[test]
    fn a_bias_on_a_suspect_becomes_one_update() {
        let cfg = config(true);
        let mut cal = Calibrator::new(cfg);
        let mut out = Vec::new();
        let b = 10.0 * MG_MPS2;
        for seq in 0..450 {
            let (c, e) = frames(seq, 2, b, 0);
            cal.push_comp(&c);
            cal.push_est(&e);
        }
        cal.drain(&mut out, &mut Vec::new());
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
        assert!(out.iter().all(|u| u.sensors == 0 && u.condemn == 0), "{out:?}");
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
        assert!(!said.is_empty());
        assert!(said.iter().any(|e| e.value as u8 == 0b11 || e.value2 as u8 == 0b11), "the true pair is one of the two: {said:?}");
    }

    #[test]
    fn an_error_past_the_isolation_limit_condemns_the_sensor() {
        let mut cal = Calibrator::new(config(true));
        let mut out = Vec::new();
        for seq in 0..450 {
            let (c, e) = frames(seq, 4, 2.0, 0);
            cal.push_comp(&c);
            cal.push_est(&e);
        }
        cal.drain(&mut out, &mut Vec::new());
        let u = out.iter().find(|u| u.condemn != 0).expect("condemned");
        assert_eq!((u.condemn, u.sensors), (1 << 4, 0));
        assert_eq!(cal.corrections().dc0_mps2[4], 0.0, "no correction for a condemned sensor");
    }

    #[test]
    fn the_classical_scheme_only_counts() {
        let mut cal = Calibrator::new(config(false));
        let mut out = Vec::new();
        for seq in 0..400 {
            let (c, e) = frames(seq, 2, 0.1, 0);
            cal.push_comp(&c);
            cal.push_est(&e);
        }
        cal.drain(&mut out, &mut Vec::new());
        assert_eq!(out, [CoeffUpdate { watermark_seq: 400, ..Default::default() }]);
    }
}
