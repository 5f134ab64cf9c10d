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
//! A single sensor the evidence names, with all six sensors in, is followed instead by the
//! drift model (`drift`): a Kalman filter that tells its fault from the six sensors' bias
//! drift, which a fit of the residual of the moment takes in (CA-16).
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

pub mod drift;
mod evidence;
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
    pub rate_hz: f64,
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
            rate_hz: rate,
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

#[derive(Clone)]
struct SensorTrack {
    lms: Nlms,
    fit: WindowFit,
    /// The long memory that finds the scale terms (see `fit`).
    memory: MemoryFit,
    last_input: f64,
}

#[derive(Clone)]
pub struct Calibrator {
    cfg: CalibratorConfig,
    h: SMatrix<f64, ACCELS, 3>,
    comp: VecDeque<CompFrame>,
    est: VecDeque<EstFrame>,
    paired: u64,
    next_seq: u64,
    /// The watermark last sent on its own (without an update).
    watermark_sent: u64,
    /// Every frame before this one was judged by an earlier process of this stage (a
    /// restart's watermark): its decisions are in hand, and the compensator may already have
    /// compensated up to it plus the latency, so no decision is taken on those frames again.
    judged_before: u64,
    /// The version whose frames must be seen before the next decision: the newest issued,
    /// or after a refusal the one in force.
    awaited_version: u32,
    /// The frame from which the newest update applies: a frame from there on made with an
    /// older set says the compensator refused it.
    newest_effective_seq: u64,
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
    /// The seq just after the baseline's last frame: how stale it is.
    baseline_end_seq: u64,
    /// The calibrator's own attribution on that evidence, once there is enough of it.
    hypothesis: Option<Hypothesis>,
    detection: [f64; 3],
    selection: [f64; 3],
    /// What tells a single sensor's fault from the sensors' drift (see `drift`).
    drift: drift::DriftModel,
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
        // Made before the flight (no allocation in it, DESIGN §12): frames wait here at most
        // until their twin on the other input comes, which the compensator's hold on the
        // watermark bounds by the calibration latency, plus a fast-pace burst or two.
        let pending = 4 * (cfg.latency_frames as usize).max(256);
        Calibrator {
            cfg,
            h: hexad_h(),
            comp: VecDeque::with_capacity(pending),
            est: VecDeque::with_capacity(pending),
            paired: 0,
            next_seq: 0,
            watermark_sent: 0,
            judged_before: 0,
            awaited_version: 0,
            newest_effective_seq: 0,
            pair_bad: false,
            raised: Vec::with_capacity(64),
            tracks,
            totals: Corrections::default(),
            version: 0,
            history: {
                // A version per decision: tens in a flight, room for a thousand.
                let mut h = Vec::with_capacity(1024);
                h.push((0, Corrections::default()));
                h
            },
            condemned: 0,
            projector: None,
            evidence: ResidualWindow::new(cfg.attribution_frames),
            evidence_set: 0,
            baseline: ResidualWindow::new(cfg.attribution_frames),
            recent: ResidualWindow::new(cfg.window_frames),
            alarm: false,
            baseline_set: 0,
            baseline_end_seq: 0,
            hypothesis: None,
            detection: chi2_quantiles(cfg.false_alarm_probability),
            selection: chi2_quantiles(attribution::SELECTION_PROBABILITY),
            drift: drift::DriftModel::new(
                cfg.sigma_white_mps2,
                cfg.sigma_bias_mps2,
                cfg.bias_correlation_frames,
                cfg.rate_hz,
                cfg.isolation_c0_mps2,
                drift::PRIOR_C1,
            ),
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
    /// afresh from `from_seq`. The frames before `watermark_seq` (the last watermark the
    /// earlier process sent) it works on again but decides nothing on: the earlier process
    /// had, and a decision of a fresh fit there could take effect at a frame the compensator
    /// has already compensated.
    pub fn resumed(mut self, from_seq: u64, updates: &[CoeffUpdate], watermark_seq: u64) -> Calibrator {
        for u in updates.iter().filter(|u| u.is_decision()) {
            self.totals = Corrections { dc0_mps2: u.dc0_mps2, dc1: u.dc1, dc2_per_mps2: u.dc2_per_mps2 };
            self.version = u.version;
            self.awaited_version = u.version;
            self.condemned = u.condemn;
            self.newest_effective_seq = u.effective_seq;
            self.history.push((u.version, self.totals));
        }
        self.next_seq = from_seq;
        self.watermark_sent = from_seq;
        self.judged_before = watermark_seq.min(MAX_FLIGHT_FRAMES);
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

    /// The newest update was not put in effect where it applied (the compensator refused
    /// it): the set frame `c` was made with is in force, so it is the calibrator's again —
    /// else it would wait for the refused version for good and decide nothing more. The
    /// versions go on counting: the next decision is newer than any the compensator took.
    fn take_up_refusal(&mut self, c: &CompFrame) {
        tracing::warn!(
            refused = self.version,
            in_force = c.coeff_version,
            seq = c.seq,
            "a coefficient update was not put in effect: the set in force is taken up again"
        );
        self.totals = self.totals_of(c.coeff_version);
        self.condemned = c.condemned;
        self.awaited_version = c.coeff_version;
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
                if valid == icd::frames::ALL_ACCELS {
                    self.drift.push(c.seq, &r, &inputs);
                } else {
                    self.drift.reset();
                }
                // While the evidence names sensors at fault, it goes on even when the weigher
                // is quiet for a moment (a correction was just undone, say): restarting
                // would take post-onset data into the baseline.
                // An ambiguity in force is something to explain too: the evidence must grow
                // until it tells the two apart, not be forgotten into the baseline.
                let attributed = self.hypothesis.as_ref().map_or(0, |h| h.suspects | h.ambiguity.map_or(0, |(a, b)| a | b));
                let alarm = self.alarm;
                self.attribute(c.seq, c.t_ns, valid, &ip, &r, alarm || e.suspects | calibrated | attributed != 0);
                // The calibrator's own attribution once it has one; until then the
                // weigher's suspects and the sensors already corrected.
                match self.hypothesis.as_ref().map(|h| h.suspects) {
                    Some(s) if s.count_ones() == 1 && valid == icd::frames::ALL_ACCELS => {
                        self.drift.follow(s.trailing_zeros() as usize);
                    }
                    _ => self.drift.unfollow(),
                }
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
        if c.coeff_version < self.awaited_version && c.seq >= self.newest_effective_seq {
            self.take_up_refusal(c);
        }
        if c.seq % self.cfg.fit_every != 0 || c.coeff_version < self.awaited_version || c.seq < self.judged_before {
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
            // The drift model's correction where it follows this sensor, the windowed fit's
            // otherwise (`correction` is `Some` whenever a fault is followed).
            let followed = self.drift.correction().filter(|&(s, ..)| s == i);
            let theta = match followed {
                Some((_, c0, c1)) => nalgebra::Vector3::new(c0, c1, 0.0),
                None => {
                    let Some(theta) = track.fit.solve_about(self.cfg.sigma_error_mps2, scale) else { continue };
                    theta
                }
            };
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
            // A sensor the drift model follows is refined on a finer band once corrected (see
            // `drift::REFINE_BAND_MPS2`); a first correction keeps the paper's dead band.
            let band = if followed.is_some() && calibrated & (1 << i) != 0 { drift::REFINE_BAND_MPS2 } else { self.cfg.dead_band_mps2 };
            if at_input.abs() < band {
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
        self.awaited_version = self.version;
        self.newest_effective_seq = c.seq + self.cfg.latency_frames;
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
mod tests;
#[cfg(test)]
mod tests_drift;
#[cfg(test)]
mod tests_evidence;
#[cfg(test)]
mod tests_units;
