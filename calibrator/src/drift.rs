//! The drift model: what tells a single sensor's fault from the six sensors' bias drift.
//!
//! A correction made from the residual of the moment is an exclusion: the fault's estimate
//! takes in the other sensors' drift along the faulty sensor's parity direction, which a
//! six-sensor solution would have averaged away (README, issue 12: exclusion leaves 92 %
//! of single faults at floor). The drift is a Gauss–Markov process of known σ and
//! correlation time (the scenario's bias instability), and a fault is a constant (or a
//! constant times the sensor's input): a Kalman filter of both, on the parity residual,
//! separates them — a model of the errors alone puts 97 % of biases at floor
//! (`docs/campaign/drift-bound.py`); on the campaign's 344 singles the flights went from
//! 305 to 318 at floor (README).
//!
//! Two filters, in the parity space of the six sensors (three components, z = Vᵀ r):
//! - the drift's own, always: three independent Gauss–Markov states seen in white noise,
//!   at their steady-state gain. A ring keeps each frame's measurement, input and the
//!   drift's prediction before it, over the last `RING_S` seconds;
//! - the fault's, once the evidence names a single sensor: the drift's three states, the
//!   fault's c0 and c1, started at the onset — back-dated to the maximum-likelihood change
//!   point of the residual along the sensor's parity direction over the ring — from the
//!   drift's prediction there (before it took in any of the fault), run over the ring's
//!   frames since, then on every frame. Started late, the drift would keep what it took in
//!   of the fault (the model: 0.5 s late leaves 20 % at floor).

use icd::ACCELS;
use nalgebra::{SMatrix, SVector, Vector3};
use std::collections::VecDeque;

/// How far back the onset is looked for (s): the evidence names a sensor within seconds
/// of the onset (the campaign's detection p50 2.2 s). A fault named later (a small scale
/// error, detected after tens of seconds) keeps the windowed fits.
pub const RING_S: f64 = 20.0;

/// Prior σ of the followed fault's c1: the top of the campaign's scale range (1 %). Broad
/// enough for a scale fault's c1 to be learnt as the thrust rises; as broad as the
/// isolation limit (2 %), one second of data at a nearly constant input split a bias
/// between c0 and c1 past it, and the sensor was condemned (measured on the campaign's
/// singles: 90.1 % at floor against 92.4 %; 0.1 % left scale faults to the drift, 91.6 %).
pub const PRIOR_C1: f64 = 1e-2;

/// The band a followed sensor is refined on once corrected. The filter's estimate goes on
/// improving long after the first correction (from ~10 µg ten seconds after the onset to
/// ~5 µg, `docs/campaign/drift-bound.py`); the paper's 20-µg dead band would freeze the
/// first one. 4 µg: about the converged estimate's own error.
pub const REFINE_BAND_MPS2: f64 = 4.0 * icd::UG_MPS2;

/// The input a correction whose c1 is not yet significant is made for: the followed
/// sensor's mean input over the last second. At the input of the moment the test stand's
/// 3-Hz sine swung the correction by c1's noise times the swing (15 µg, an update every
/// half second, `supervisor paper`'s F4); a second is long against that sine and short
/// against the ascent's thrust, which changes over tens of seconds.
pub const INPUT_MEAN_S: f64 = 1.0;

type State = SVector<f64, 5>;
type Cov = SMatrix<f64, 5, 5>;

/// One frame as the fault's filter needs it.
#[derive(Debug, Clone, Copy)]
struct Sample {
    seq: u64,
    z: Vector3<f64>,
    /// The drift's prediction for this frame, before its measurement.
    drift_prior: Vector3<f64>,
    inputs_mps2: [f64; ACCELS],
}

/// The fault's filter on one sensor.
#[derive(Debug, Clone)]
struct FaultFilter {
    sensor: usize,
    onset_seq: u64,
    x: State,
    p: Cov,
}

#[derive(Debug, Clone)]
pub struct DriftModel {
    /// Orthonormal basis of the six sensors' parity space (the residual projector = V Vᵀ).
    v: SMatrix<f64, ACCELS, 3>,
    phi: f64,
    /// The white noise's variance in one sample.
    r: f64,
    /// A followed fault's state transition and driving covariance per frame (its drift
    /// decays by φ and is driven by q = σ_b²(1 − φ²); c0 and c1 hold): constant, so built once.
    transition: Cov,
    drive: Cov,
    /// The drift filter's steady-state prior variance and gain (each component alike).
    prior_var: f64,
    gain: f64,
    drift: Vector3<f64>,
    ring: VecDeque<Sample>,
    ring_frames: usize,
    /// Frames of the input a correction is judged for (see [`INPUT_MEAN_S`]).
    input_frames: usize,
    /// Prior σ of the fault's c0 and c1 (broad: the isolation limits).
    prior_c0_mps2: f64,
    prior_c1: f64,
    fault: Option<FaultFilter>,
    /// The sensor last asked for with no onset to start from: not looked for again until
    /// the evidence names another (the search is over the whole ring).
    no_onset: Option<usize>,
}

impl DriftModel {
    /// `sigma_white_mps2`: one sensor's white noise in one sample; `sigma_bias_mps2` and
    /// `correlation_frames`: its bias instability; `rate_hz` the frame rate.
    pub fn new(
        sigma_white_mps2: f64,
        sigma_bias_mps2: f64,
        correlation_frames: f64,
        rate_hz: f64,
        prior_c0_mps2: f64,
        prior_c1: f64,
    ) -> DriftModel {
        // The parity basis of the full hexad (V·Vᵀ = I, V·H = 0), one column per direction.
        let v = icd::geometry::parity_matrix().transpose();
        let phi = (-1.0 / correlation_frames.max(1.0)).exp();
        let q = sigma_bias_mps2.powi(2) * (1.0 - phi * phi);
        let r = sigma_white_mps2.powi(2).max(f64::MIN_POSITIVE);
        // The steady state of M = φ²·M·R/(M + R) + Q (the prior's variance), by iteration
        // from the stationary variance: it converges within a few correlation times' worth.
        let mut m = sigma_bias_mps2.powi(2);
        for _ in 0..100_000 {
            let next = phi * phi * m * r / (m + r) + q;
            if (next - m).abs() <= 1e-15 * m {
                m = next;
                break;
            }
            m = next;
        }
        let ring_frames = (RING_S * rate_hz).round().max(1.0) as usize;
        DriftModel {
            v,
            phi,
            r,
            transition: Cov::from_diagonal(&SVector::<f64, 5>::new(phi, phi, phi, 1.0, 1.0)),
            drive: Cov::from_diagonal(&SVector::<f64, 5>::new(q, q, q, 0.0, 0.0)),
            prior_var: m,
            gain: m / (m + r),
            drift: Vector3::zeros(),
            ring: VecDeque::with_capacity(ring_frames),
            ring_frames,
            input_frames: (INPUT_MEAN_S * rate_hz).round().max(1.0) as usize,
            prior_c0_mps2,
            prior_c1,
            fault: None,
            no_onset: None,
        }
    }

    /// Forgets everything (a frame not of all six sensors: the parity space is another).
    pub fn reset(&mut self) {
        self.drift = Vector3::zeros();
        self.ring.clear();
        self.fault = None;
        self.no_onset = None;
    }

    /// One frame of all six sensors: `r` its ground-referenced residual, `inputs` each
    /// sensor's input.
    pub fn push(&mut self, seq: u64, r: &[f64; ACCELS], inputs_mps2: &[f64; ACCELS]) {
        let z = self.v.transpose() * SVector::<f64, ACCELS>::from_row_slice(r);
        if self.ring.back().is_some_and(|s| s.seq + 1 != seq) {
            // A gap: the ring is of consecutive frames only.
            self.ring.clear();
        }
        let prior = self.drift * self.phi;
        if self.ring.len() == self.ring_frames {
            self.ring.pop_front();
        }
        let sample = Sample { seq, z, drift_prior: prior, inputs_mps2: *inputs_mps2 };
        self.ring.push_back(sample);
        self.drift = prior + (z - prior) * self.gain;
        if let Some(mut f) = self.fault.take() {
            self.fault_step(&mut f, &sample);
            self.fault = Some(f);
        }
    }

    /// The fault's filter on `sensor`, started at the onset found in the ring, if it is not
    /// already running on that sensor. `false` when there is no onset to start from (the
    /// ring too short, or the change at its very start: the onset is older than the ring).
    pub fn follow(&mut self, sensor: usize) -> bool {
        if self.fault.as_ref().is_some_and(|f| f.sensor == sensor) {
            return true;
        }
        if self.no_onset == Some(sensor) {
            return false;
        }
        self.fault = None;
        self.no_onset = Some(sensor);
        let n = self.ring.len();
        let min = self.ring_frames / 10;
        if n < 2 * min {
            return false;
        }
        let h = self.v.row(sensor).transpose();
        let hh = h.norm_squared();
        // The step's maximum-likelihood split: (n₁ n₂ / n)·(ȳ₂ − ȳ₁)², y the residual along
        // the sensor's parity direction.
        let total: f64 = self.ring.iter().map(|s| h.dot(&s.z) / hh).sum();
        let (mut before, mut best, mut at) = (0.0, f64::NEG_INFINITY, 0);
        for (k, s) in self.ring.iter().enumerate().take(n - 1) {
            before += h.dot(&s.z) / hh;
            let (n1, n2) = ((k + 1) as f64, (n - k - 1) as f64);
            let score = n1 * n2 / n as f64 * ((total - before) / n2 - before / n1).powi(2);
            if score > best {
                best = score;
                at = k + 1;
            }
        }
        if at < min {
            return false;
        }
        let onset = self.ring[at];
        let mut p = Cov::zeros();
        for i in 0..3 {
            p[(i, i)] = self.prior_var;
        }
        p[(3, 3)] = self.prior_c0_mps2.powi(2);
        p[(4, 4)] = self.prior_c1.powi(2);
        let x = State::new(onset.drift_prior.x, onset.drift_prior.y, onset.drift_prior.z, 0.0, 0.0);
        // The first step predicts from the frame before the onset: undo the decay it applies.
        let mut f = FaultFilter { sensor, onset_seq: onset.seq, x, p };
        f.x.fixed_rows_mut::<3>(0).unscale_mut(self.phi);
        for i in at..n {
            let s = self.ring[i];
            self.fault_step(&mut f, &s);
        }
        tracing::debug!(sensor = sensor + 1, onset_seq = onset.seq, frames = n - at, "the drift model follows a fault");
        self.fault = Some(f);
        self.no_onset = None;
        true
    }

    /// Stops following (the evidence names another set, or none).
    pub fn unfollow(&mut self) {
        self.fault = None;
        self.no_onset = None;
    }

    /// The followed sensor's fault: c0 (m/s²) and c1, the frame it began.
    pub fn fault(&self) -> Option<(usize, f64, f64, u64)> {
        self.fault.as_ref().map(|f| (f.sensor, f.x[3], f.x[4], f.onset_seq))
    }

    /// The posterior σ of the followed sensor's fault at input `m` (c0 + c1·m).
    pub fn sigma_at(&self, m: f64) -> Option<f64> {
        let f = self.fault.as_ref()?;
        let hm = State::new(0.0, 0.0, 0.0, 1.0, m);
        Some((hm.transpose() * f.p * hm)[(0, 0)].max(0.0).sqrt())
    }

    /// The followed sensor's correction: c0 and c1 as the filter has them once c1 stands
    /// [`crate::fit::SIGNIFICANCE_SIGMAS`] of its posterior σ clear of zero (as the windowed
    /// fits judge their scale terms); until then all of the fault at the recent input
    /// ([`INPUT_MEAN_S`]) in c0. Near a constant input the split between c0 and c1·m is the
    /// prior's, not the data's: one second of a 10-mg bias put 5.8 % of it in c1 (measured),
    /// and the paper's table 1 asks c0 within 1 %.
    pub fn correction(&self) -> Option<(usize, f64, f64)> {
        let f = self.fault.as_ref()?;
        let (c0, c1) = (f.x[3], f.x[4]);
        let sd = f.p[(4, 4)].max(0.0).sqrt();
        if c1.abs() > crate::fit::SIGNIFICANCE_SIGMAS * sd {
            return Some((f.sensor, c0, c1));
        }
        Some((f.sensor, c0 + c1 * self.recent_input(f.sensor)?, 0.0))
    }

    /// `sensor`'s mean input over the last [`INPUT_MEAN_S`] of the ring.
    pub fn recent_input(&self, sensor: usize) -> Option<f64> {
        let n = self.ring.len().min(self.input_frames);
        let sum: f64 = self.ring.iter().rev().take(n).map(|s| s.inputs_mps2[sensor]).sum();
        (n > 0).then(|| sum / n as f64)
    }

    fn fault_step(&self, f: &mut FaultFilter, s: &Sample) {
        let fm = &self.transition;
        let x = fm * f.x;
        let p = fm * f.p * fm.transpose() + self.drive;
        let h = self.v.row(f.sensor).transpose();
        let m = s.inputs_mps2[f.sensor];
        let mut hm = SMatrix::<f64, 3, 5>::zeros();
        for i in 0..3 {
            hm[(i, i)] = 1.0;
            hm[(i, 3)] = h[i];
            hm[(i, 4)] = h[i] * m;
        }
        let sm = hm * p * hm.transpose() + SMatrix::<f64, 3, 3>::identity() * self.r;
        let Some(si) = sm.try_inverse() else { return };
        let k = p * hm.transpose() * si;
        f.x = x + k * (s.z - hm * x);
        // Joseph form: the covariance stays symmetric and positive over a whole flight.
        let ikh = Cov::identity() - k * hm;
        f.p = ikh * p * ikh.transpose() + k * k.transpose() * self.r;
    }
}

#[cfg(test)]
pub(crate) mod tests;
