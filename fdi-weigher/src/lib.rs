//! The fdi-weigher stage: from six compensated accelerometer outputs to one specific-force
//! estimate, with failure detection, isolation and reconfiguration.
//!
//! Per frame: solve the LSE on the sensors in use; test the parity statistic
//! pᵀp/σ² against the χ²(n − 3) quantile of the configured false-alarm probability; if it
//! fires with five or six sensors, blame the sensor with the largest normalized residual
//! r_i²/(1 − P_ii) (the generalized likelihood test) and estimate its error as
//! r_i/(1 − P_ii). The classical scheme isolates the blamed sensor only once that estimate
//! has passed the classical threshold for a number of consecutive frames; it then drops the
//! sensor and re-solves with five, then four. With four the test can still detect but no
//! longer attribute; with three nothing is checked; below three there is no solution and
//! the frame says so (the navigator coasts).
//!
//! The proposed scheme ([`Scheme::weighted_lse`]) weighs instead of isolating: every tenth
//! of a second the fault attribution (the `attribution` crate) finds the sensors at fault on the
//! mean residual of the last two seconds and their errors, and the weight rule of the
//! paper's table 4 ([`weight_rule`]) turns each sensor's error into its weight in the
//! weighted LSE. Because a large fault would do damage for the seconds the window takes to
//! see it, a sensor blamed by the per-sample parity test in three consecutive frames is
//! suspended at once (weight 0) for two seconds past its last blame: detect fast, then
//! weigh and calibrate. A sensor whose error calibration has removed gets its weight back
//! (reinstated).
//!
//! The requirements this stage meets and the tests that prove them: `DESIGN.md` of this crate.

pub mod lse;
pub mod proposed;
pub mod weight_rule;

use icd::frames::{ALL_ACCELS, CompFrame, EstFrame, EventFrame, EventKind, FdiMode, OperatorCommand, SensorMask};
use icd::geometry::hexad_h;
use icd::guard::{BadFrameCause, FrameGuard, plausible_accel_mps2};
use icd::scenario::{Scenario, Scheme};
use icd::stage::Stage;
use icd::{ACCELS, MG_MPS2, UG_MPS2};
use nalgebra::SMatrix;
use proposed::{IsolationCause, Weigh, WeighingConfig};

/// Settings of the weigher, derived from the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeigherConfig {
    /// Per-sample noise σ of one compensated accelerometer (m/s²).
    pub sigma_mps2: f64,
    pub false_alarm_probability: f64,
    pub classical_isolation_mps2: f64,
    pub isolation_persistence: u32,
    pub scheme: Scheme,
    /// Frames without detection after which a new detection is a new episode (one event).
    pub episode_gap_frames: u64,
    pub weighing: WeighingConfig,
}

impl WeigherConfig {
    pub fn from_scenario(s: &Scenario) -> WeigherConfig {
        let sn = &s.sensors;
        let white = sn.accel_white_sigma_mps2(s.rate_hz) / UG_MPS2;
        let quant = sn.accel_quantization_ug / 12f64.sqrt();
        // A floor of 1 µg keeps the test meaningful on ideal (noise-free) sensors.
        let sigma_ug = (white * white + sn.accel_bias_instability_ug.powi(2) + quant * quant).sqrt().max(1.0);
        let white_ug = (white * white + quant * quant).sqrt().max(1.0);
        WeigherConfig {
            sigma_mps2: sigma_ug * UG_MPS2,
            false_alarm_probability: s.fdi.false_alarm_probability,
            classical_isolation_mps2: s.fdi.classical_isolation_mg * MG_MPS2,
            isolation_persistence: s.fdi.isolation_persistence_samples,
            scheme: s.scheme,
            episode_gap_frames: s.rate_hz as u64,
            weighing: WeighingConfig::for_rate(s.rate_hz, white_ug * UG_MPS2, sn.accel_bias_instability_ug * UG_MPS2),
        }
    }
}

#[derive(Clone)]
pub struct Weigher {
    cfg: WeigherConfig,
    h: SMatrix<f64, ACCELS, 3>,
    /// χ² thresholds for 1, 2 and 3 degrees of freedom (σ² units).
    threshold: [f64; 3],
    isolated: SensorMask,
    persistence: [u32; ACCELS],
    last_detection_seq: Option<u64>,
    guard: FrameGuard,
    /// Sensors flagged valid whose sample was not usable in the previous frame (one event
    /// per episode).
    was_implausible: SensorMask,
    weigh: Weigh,
    condemned: SensorMask,
    projector: Option<(SensorMask, SMatrix<f64, ACCELS, ACCELS>)>,
    /// The subsets solved on lately (their normal matrices inverted once).
    subsets: lse::Subsets,
    /// Operator commands not yet in effect, by the frame they take effect at.
    commands: Vec<(u64, OperatorCommand)>,
    /// Sensors an operator took out.
    commanded_out: SensorMask,
}

impl Weigher {
    pub fn new(cfg: WeigherConfig) -> Weigher {
        let threshold = ::attribution::chi2_quantiles(cfg.false_alarm_probability);
        Weigher {
            cfg,
            h: hexad_h(),
            threshold,
            isolated: 0,
            persistence: [0; ACCELS],
            last_detection_seq: None,
            guard: FrameGuard::default(),
            was_implausible: 0,
            weigh: Weigh::new(cfg.weighing),
            condemned: 0,
            projector: None,
            subsets: lse::Subsets::default(),
            commands: Vec::new(),
            commanded_out: 0,
        }
    }

    /// Queues an operator command to take effect at frame `seq` (and stay in effect): the
    /// same frame whatever the transport, so the flight stays deterministic.
    pub fn command(&mut self, seq: u64, cmd: OperatorCommand) {
        let at = self.commands.partition_point(|(s, _)| *s <= seq);
        self.commands.insert(at, (seq, cmd));
    }

    /// Applies the commands due at frame `c`, raising an event for each.
    fn apply_commands(&mut self, c: &CompFrame, events: &mut Vec<EventFrame>) {
        while self.commands.first().is_some_and(|(s, _)| *s <= c.seq) {
            let (_, cmd) = self.commands.remove(0);
            tracing::info!(seq = c.seq, ?cmd, "operator command");
            let event = |kind| EventFrame::new(kind, Stage::FdiWeigher, c.seq, c.t_ns);
            match cmd {
                OperatorCommand::Isolate(k) => {
                    self.commanded_out |= 1 << k;
                    events.push(event(EventKind::Isolated).with_sensor(k).with_values(0.0, IsolationCause::Commanded as u32 as f64));
                }
                OperatorCommand::Reinstate(k) => {
                    self.commanded_out &= !(1 << k);
                    self.isolated &= !(1 << k);
                    self.persistence[k] = 0;
                    // value2 −1 marks a commanded reinstatement (a weighed one carries its weight).
                    events.push(event(EventKind::Reinstated).with_sensor(k).with_values(0.0, -1.0));
                }
                OperatorCommand::Weighted(w) => {
                    self.cfg.scheme.weighted_lse = w;
                    self.isolated = 0;
                    events.push(event(EventKind::Reconfigured).with_values(w as u32 as f64, 0.0));
                }
            }
        }
    }

    /// A restarted weigher takes up the flight at `from_seq` (its windows fill again).
    pub fn resumed(mut self, from_seq: u64) -> Weigher {
        self.guard = FrameGuard::starting_at(from_seq);
        self
    }

    pub fn isolated(&self) -> SensorMask {
        self.isolated
    }

    /// The χ² threshold in use for `dof` degrees of freedom.
    pub fn threshold(&self, dof: usize) -> f64 {
        self.threshold[dof - 1]
    }

    fn residual_projector(&mut self, usable: SensorMask) -> Option<SMatrix<f64, ACCELS, ACCELS>> {
        if let Some((m, p)) = self.projector {
            if m == usable {
                return Some(p);
            }
        }
        let p = icd::geometry::residual_projector(usable)?;
        self.projector = Some((usable, p));
        Some(p)
    }

    /// Admits a comp frame (see [`FrameGuard`]): a sample flagged valid that is not finite
    /// or out of range is not used (the compensator never sends one; a `bad_frame` event if
    /// it does).
    fn admit(&mut self, c: &CompFrame, events: &mut Vec<EventFrame>) -> Option<CompFrame> {
        let a = self.guard.admit(c.seq, c.t_ns, c.dt_ns, &c.gyro_rad, Stage::FdiWeigher, events)?;
        let implausible: SensorMask =
            (0..ACCELS).filter(|&i| c.valid & (1 << i) != 0 && !plausible_accel_mps2(c.accel_mps2[i])).map(|i| 1 << i).sum();
        for i in (0..ACCELS).filter(|i| implausible & !self.was_implausible & (1 << i) != 0) {
            events.push(BadFrameCause::AccelSample.event(Stage::FdiWeigher, c.seq, c.t_ns, c.accel_mps2[i]).with_sensor(i));
        }
        self.was_implausible = implausible;
        // Clearing its valid bit is enough: no solution, residual or weight reads a sample
        // outside the sensors in use.
        Some(CompFrame { dt_ns: a.dt_ns, gyro_rad: a.gyro_rad, valid: c.valid & !implausible, ..*c })
    }

    /// One frame; `None` for a frame not to be used (a repeat, a seq outside any flight).
    pub fn step(&mut self, c: &CompFrame, events: &mut Vec<EventFrame>) -> Option<EstFrame> {
        let c = &self.admit(c, events)?;
        let newly_condemned = c.condemned & !self.condemned & ALL_ACCELS;
        for i in (0..ACCELS).filter(|i| newly_condemned & (1 << i) != 0) {
            events.push(
                EventFrame::new(EventKind::Isolated, Stage::FdiWeigher, c.seq, c.t_ns)
                    .with_sensor(i)
                    .with_values(0.0, IsolationCause::Condemned as u32 as f64),
            );
        }
        self.condemned |= c.condemned & ALL_ACCELS;
        self.apply_commands(c, events);
        if self.cfg.scheme.weighted_lse { Some(self.step_proposed(c, events)) } else { Some(self.step_classical(c, events)) }
    }

    fn frame(&self, c: &CompFrame, used: SensorMask, isolated: SensorMask) -> EstFrame {
        EstFrame {
            seq: c.seq,
            t_ns: c.t_ns,
            t_emit_ns: c.t_emit_ns,
            dt_ns: c.dt_ns,
            gyro_rad: c.gyro_rad,
            used,
            isolated,
            mode: FdiMode::for_sensor_count(used.count_ones()) as u8,
            ..Default::default()
        }
    }

    /// The per-sample parity test on an unweighted solution over `used`: (χ², fired, blamed).
    fn parity_test(&self, sol: &lse::Solution, used: SensorMask) -> (f64, bool, Option<usize>) {
        let n = used.count_ones();
        if n < 4 {
            return (0.0, false, None);
        }
        let chi2 = sol.parity_norm2() / (self.cfg.sigma_mps2 * self.cfg.sigma_mps2);
        let fired = chi2 > self.threshold((n - 3) as usize);
        let blamed = (fired && n >= 5)
            .then(|| {
                (0..ACCELS).filter(|i| used & (1 << i) != 0).max_by(|&a, &b| {
                    let na = sol.residual[a].powi(2) / (1.0 - sol.p_diag[a]);
                    let nb = sol.residual[b].powi(2) / (1.0 - sol.p_diag[b]);
                    na.total_cmp(&nb)
                })
            })
            .flatten();
        (chi2, fired, blamed)
    }

    fn step_classical(&mut self, c: &CompFrame, events: &mut Vec<EventFrame>) -> EstFrame {
        loop {
            let used = c.valid & !self.isolated & !self.condemned & !self.commanded_out & ALL_ACCELS;
            let mut est = self.frame(c, used, self.isolated | self.condemned | self.commanded_out);
            let Some(sol) = self.subsets.get(&self.h, used).and_then(|s| lse::solve_on(&self.h, &c.accel_mps2, &s, &[1.0; ACCELS])) else {
                est.mode = FdiMode::NoSolution as u8;
                est.used = 0;
                return est;
            };
            est.f_body_mps2 = sol.x.into();
            est.weights = std::array::from_fn(|i| if used & (1 << i) != 0 { 1.0 } else { 0.0 });
            est.fault_estimate_mps2 = sol.error_estimate(used);
            let (chi2, fired, blamed) = self.parity_test(&sol, used);
            est.parity_chi2 = chi2;
            est.detected = fired as u8;
            est.blamed = blamed.map_or(0, |b| b as u8 + 1);
            self.note_detection(&est, events);
            if let Some(k) = self.classical_isolation(&est) {
                self.isolated |= 1 << k;
                self.persistence = [0; ACCELS];
                tracing::warn!(sensor = k + 1, seq = c.seq, estimate_mps2 = est.fault_estimate_mps2[k], "sensor isolated");
                events.push(
                    EventFrame::new(EventKind::Isolated, Stage::FdiWeigher, c.seq, c.t_ns)
                        .with_sensor(k)
                        .with_values(est.fault_estimate_mps2[k], IsolationCause::ClassicalThreshold as u32 as f64),
                );
                // Re-solve this very frame without the isolated sensor.
                continue;
            }
            return est;
        }
    }

    fn step_proposed(&mut self, c: &CompFrame, events: &mut Vec<EventFrame>) -> EstFrame {
        let usable = c.valid & !self.condemned & !self.commanded_out & ALL_ACCELS;
        let mut est = self.frame(c, usable, self.condemned | self.commanded_out);
        let (Some(unweighted), Some(projector)) = (
            self.subsets.get(&self.h, usable).and_then(|s| lse::solve_on(&self.h, &c.accel_mps2, &s, &[1.0; ACCELS])),
            self.residual_projector(usable),
        ) else {
            est.mode = FdiMode::NoSolution as u8;
            est.used = 0;
            return est;
        };
        let (chi2, fired, blamed) = self.parity_test(&unweighted, usable);
        est.parity_chi2 = chi2;
        est.detected = fired as u8;
        est.blamed = blamed.map_or(0, |b| b as u8 + 1);
        // The detection event tells the blamed sensor's single-fault estimate.
        est.fault_estimate_mps2 = unweighted.error_estimate(usable);
        self.note_detection(&est, events);
        // Suspend at once only what one faulty sensor explains: several small faults
        // together are the window's business (the per-sample blame would be fooled).
        let single = blamed.filter(|&k| {
            let n = usable.count_ones() as usize;
            let left = unweighted.parity_norm2() - unweighted.residual[k].powi(2) / (1.0 - unweighted.p_diag[k]);
            left / (self.cfg.sigma_mps2 * self.cfg.sigma_mps2) <= self.threshold(n - 4)
        });
        let w = self.weigh.weigh(c.seq, c.t_ns, c.coeff_version, usable, &projector, &unweighted.residual, single, &self.threshold, events);
        let used = usable & !w.out;
        self.isolated = w.out & usable;
        est.used = used;
        est.isolated = self.isolated | self.condemned | self.commanded_out;
        est.weights = w.weights;
        est.fault_estimate_mps2 = w.fault_estimate_mps2;
        est.suspects = w.suspects;
        est.mode = FdiMode::for_sensor_count(used.count_ones()) as u8;
        match self.subsets.get(&self.h, used).and_then(|s| lse::solve_on(&self.h, &c.accel_mps2, &s, &w.weights)) {
            Some(sol) => est.f_body_mps2 = sol.x.into(),
            None => {
                est.mode = FdiMode::NoSolution as u8;
                est.used = 0;
            }
        }
        est
    }

    /// One `detected` event at the start of each detection episode.
    fn note_detection(&mut self, est: &EstFrame, events: &mut Vec<EventFrame>) {
        if est.detected == 0 {
            return;
        }
        let new_episode = self.last_detection_seq.is_none_or(|s| est.seq > s + self.cfg.episode_gap_frames);
        self.last_detection_seq = Some(est.seq);
        if new_episode {
            let mut e = EventFrame::new(EventKind::Detected, Stage::FdiWeigher, est.seq, est.t_ns);
            let value = if est.blamed > 0 { est.fault_estimate_mps2[est.blamed as usize - 1] } else { 0.0 };
            e.sensor = est.blamed as u32;
            events.push(e.with_values(value, est.parity_chi2));
        }
    }

    /// Classical rule: the blamed sensor's estimated error beyond the classical threshold for
    /// `isolation_persistence` consecutive frames.
    fn classical_isolation(&mut self, est: &EstFrame) -> Option<usize> {
        let blamed = (est.blamed > 0).then(|| est.blamed as usize - 1);
        for i in 0..ACCELS {
            let over = blamed == Some(i) && est.fault_estimate_mps2[i].abs() > self.cfg.classical_isolation_mps2;
            self.persistence[i] = if over { self.persistence[i] + 1 } else { 0 };
        }
        let k = blamed?;
        (self.persistence[k] >= self.cfg.isolation_persistence).then_some(k)
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod proposed_tests;
