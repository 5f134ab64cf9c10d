//! The proposed scheme's weighing: fault attribution on a two-second window, the weight
//! rule, fast suspension on per-sample detection, and reinstatement.

use crate::weight_rule::weight_with_hysteresis;
use attribution::{Hypothesis, ResidualWindow, select};
use icd::ACCELS;
use icd::frames::{EventFrame, EventKind, SensorMask};
use icd::stage::Stage;
use nalgebra::SMatrix;

/// Timing of the weighing, in frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeighingConfig {
    /// The paper's two seconds.
    pub window_frames: usize,
    /// How often the attribution and the weights are re-evaluated.
    pub evaluate_every: u64,
    /// Least data in the window before it is trusted (after a reset).
    pub min_frames: usize,
    /// A suspended sensor stays out this long after its last blame.
    pub suspension_frames: u64,
    /// Consecutive blames that suspend a sensor.
    pub blames_to_suspend: u32,
    /// Per-sample white-noise σ and the σ of the slowly varying bias (m/s²).
    pub sigma_white_mps2: f64,
    pub sigma_bias_mps2: f64,
}

impl WeighingConfig {
    pub fn for_rate(rate_hz: u32, sigma_white_mps2: f64, sigma_bias_mps2: f64) -> Self {
        let r = rate_hz as u64;
        WeighingConfig {
            window_frames: 2 * r as usize,
            evaluate_every: (r / 10).max(1),
            min_frames: (r / 2) as usize,
            suspension_frames: 2 * r,
            blames_to_suspend: 3,
            sigma_white_mps2,
            sigma_bias_mps2,
        }
    }
}

/// Why a sensor left the solution: the `value2` of an `isolated` event (its `value` is
/// the sensor's estimated error). `weight_change` and `reinstated` events carry the new
/// weight in `value2`.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IsolationCause {
    /// The classical scheme: error past the classical threshold, persistently.
    ClassicalThreshold = 0,
    /// Blamed by the per-sample parity test in consecutive frames.
    Suspended = 1,
    /// Two-second error past the last band of the weight rule (1400 µg).
    WeightRule = 2,
    /// The calibrator found it beyond correction.
    Condemned = 3,
    /// An operator command.
    Commanded = 4,
}

/// What the weighing decided for a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weighing {
    pub weights: [f64; ACCELS],
    pub fault_estimate_mps2: [f64; ACCELS],
    pub suspects: SensorMask,
    /// Sensors at weight 0 (suspended or past the isolation band).
    pub out: SensorMask,
}

#[derive(Clone)]
pub struct Weigh {
    cfg: WeighingConfig,
    selection: [f64; 3],
    window: ResidualWindow,
    hypothesis: Hypothesis,
    /// Errors of the sensors over the window, as last evaluated.
    window_error: [f64; ACCELS],
    table_weight: [f64; ACCELS],
    blames: [u32; ACCELS],
    suspended_until: [u64; ACCELS],
    /// Weight published for each sensor in the previous frame (for events).
    last_weight: [f64; ACCELS],
    usable: SensorMask,
    coeff_version: u32,
    /// The attribution of the previous evaluation, and for how many in a row it has stood.
    last_suspects: SensorMask,
    stable: u32,
}

/// Evaluations (a tenth of a second each) an attribution must stand before weights follow it.
pub const STABLE_EVALUATIONS: u32 = 5;

impl Weigh {
    pub fn new(cfg: WeighingConfig) -> Self {
        let selection = attribution::chi2_quantiles(attribution::SELECTION_PROBABILITY);
        Weigh {
            cfg,
            selection,
            window: ResidualWindow::new(cfg.window_frames),
            hypothesis: Hypothesis::none(),
            window_error: [0.0; ACCELS],
            table_weight: [1.0; ACCELS],
            blames: [0; ACCELS],
            suspended_until: [0; ACCELS],
            last_weight: [1.0; ACCELS],
            usable: icd::frames::ALL_ACCELS,
            coeff_version: 0,
            last_suspects: 0,
            stable: 0,
        }
    }

    /// Weighs one frame. `residual` is the unweighted LSE residual over `usable`, whose
    /// residual projector is `projector`; `blamed` the sensor the per-sample parity test
    /// blames, if it fired.
    #[allow(clippy::too_many_arguments)]
    pub fn weigh(
        &mut self,
        seq: u64,
        t_ns: u64,
        coeff_version: u32,
        usable: SensorMask,
        projector: &SMatrix<f64, ACCELS, ACCELS>,
        residual: &[f64; ACCELS],
        blamed: Option<usize>,
        thresholds: &[f64; 3],
        events: &mut Vec<EventFrame>,
    ) -> Weighing {
        // New coefficients or a new sensor set make the window's past a different story.
        if coeff_version != self.coeff_version || usable != self.usable {
            self.window.clear();
            self.coeff_version = coeff_version;
            self.usable = usable;
        }
        self.window.push(residual);
        if seq % self.cfg.evaluate_every == 0 && self.window.len() >= self.cfg.min_frames {
            let n = self.window.len() as f64;
            let sigma_mean = (self.cfg.sigma_white_mps2.powi(2) / n + self.cfg.sigma_bias_mps2.powi(2)).sqrt();
            let was = self.hypothesis.ambiguity;
            self.hypothesis = select(
                projector,
                usable,
                &self.window.mean(),
                sigma_mean,
                thresholds,
                &self.selection,
                &self.hypothesis,
                attribution::AMBIGUITY_CHI2,
            );
            if let Some((a, b)) = self.hypothesis.new_ambiguity(was) {
                events.push(EventFrame::new(EventKind::Ambiguous, Stage::FdiWeigher, seq, t_ns).with_values(a as f64, b as f64));
            }
            // Weights follow an attribution only once it has stood for STABLE_EVALUATIONS:
            // near an ambiguity the best explanation of a sliding window flickers, and each
            // flicker weighed healthy sensors down (measured: two opposite pairs ended 2 km
            // worse than the classical scheme with nothing corrected). A large fault is out
            // within three frames anyway (suspension on the per-sample test).
            // (An ambiguous residual has no suspects: nothing it says is stood by.)
            let same = self.hypothesis.suspects == self.last_suspects;
            self.stable = if same { self.stable.saturating_add(1) } else { 0 };
            self.last_suspects = self.hypothesis.suspects;
            self.window_error = if self.stable + 1 >= STABLE_EVALUATIONS || self.hypothesis.suspects == 0 {
                self.hypothesis.errors(&self.window.mean())
            } else {
                [0.0; ACCELS]
            };
            for i in 0..ACCELS {
                self.table_weight[i] = weight_with_hysteresis(self.window_error[i], self.table_weight[i]);
            }
        }
        for i in 0..ACCELS {
            self.blames[i] = if blamed == Some(i) { self.blames[i] + 1 } else { 0 };
            if self.blames[i] >= self.cfg.blames_to_suspend {
                self.suspended_until[i] = seq + self.cfg.suspension_frames;
            }
        }
        let mut weights = [0.0; ACCELS];
        let mut out = 0;
        for i in 0..ACCELS {
            let suspended = seq < self.suspended_until[i];
            weights[i] = if usable & (1 << i) == 0 || suspended { 0.0 } else { self.table_weight[i] };
            if weights[i] == 0.0 {
                out |= 1 << i;
            }
            if usable & (1 << i) == 0 {
                // Out of the sensor set for another reason (invalid, condemned, commanded),
                // which has its own event: the weight rule did not decide this — nor does it
                // decide the return, unless its own weight changed meanwhile.
                self.last_weight[i] = self.table_weight[i];
                continue;
            }
            self.note_change(i, weights[i], suspended, seq, t_ns, events);
        }
        Weighing { weights, fault_estimate_mps2: self.hypothesis.errors(residual), suspects: self.hypothesis.suspects, out }
    }

    fn note_change(&mut self, i: usize, w: f64, suspended: bool, seq: u64, t_ns: u64, events: &mut Vec<EventFrame>) {
        let was = self.last_weight[i];
        if w == was {
            return;
        }
        self.last_weight[i] = w;
        let e = self.window_error[i];
        let kind = if w == 0.0 {
            EventKind::Isolated
        } else if was == 0.0 {
            EventKind::Reinstated
        } else {
            EventKind::WeightChange
        };
        let value2 = match kind {
            EventKind::Isolated if suspended => IsolationCause::Suspended as u32 as f64,
            EventKind::Isolated => IsolationCause::WeightRule as u32 as f64,
            _ => w,
        };
        events.push(EventFrame::new(kind, Stage::FdiWeigher, seq, t_ns).with_sensor(i).with_values(e, value2));
    }
}
