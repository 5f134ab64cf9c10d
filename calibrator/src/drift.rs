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
//!   of the fault (the model: 0.5 s late leaves 20 % at floor); a split whose frames before
//!   it are not free of the fault is no onset (`CLEAN_SIGMAS`).
//!
//! The correction is the fault's most probable kind — a bias, a scale error, or both —
//! each the filter's posterior conditioned on its kind, weighed by its evidence (the
//! Savage–Dickey ratio, from the one filter): a bias unless the data make another kind
//! [`KIND_PRIORS`]' 98 times likelier.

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
/// singles before the kinds were weighed: 90.1 % at floor against 92.4 %; 0.1 % left
/// scale faults to the drift, 91.6 %).
pub const PRIOR_C1: f64 = 1e-2;

/// How far (in σ of their mean) the frames before an onset may lie from the drift filter
/// along the sensor's direction and still be taken as free of its fault: 4 σ, a false
/// refusal once in 16 000 clean onsets (two-sided normal tail), which only leaves that
/// fault to the windowed fits.
pub const CLEAN_SIGMAS: f64 = 4.0;

/// The band a followed sensor is refined on once corrected. The filter's estimate goes on
/// improving long after the first correction (from ~10 µg ten seconds after the onset to
/// ~5 µg, `docs/campaign/drift-bound.py`); the paper's 20-µg dead band would freeze the
/// first one. 4 µg: about the converged estimate's own error.
pub const REFINE_BAND_MPS2: f64 = 4.0 * icd::UG_MPS2;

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
        if !self.clean_before(&h, hh, at) {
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

    /// Whether the frames before a split `at` are free of the sensor's fault: their mean
    /// innovation against the drift filter along the sensor's parity direction within
    /// [`CLEAN_SIGMAS`] of zero. A fault older than the ring leaves its part not yet drawn
    /// into the drift there (the filter takes ~25 s to follow a step), and the split it
    /// finds is no onset: started from a drift that holds part of the fault, the filter
    /// put a 424-ppm scale error into c1 = 1 054 ppm and c0 = −215 µg (`physics.rs`'s late
    /// small scale fault, dated 25 s late).
    fn clean_before(&self, h: &Vector3<f64>, hh: f64, at: usize) -> bool {
        self.onset_z(h, hh, at).abs() <= CLEAN_SIGMAS
    }

    /// The mean innovation of the frames before `at` along the sensor's direction h, in σ
    /// of that mean: a unit normal where they hold no fault.
    fn onset_z(&self, h: &Vector3<f64>, hh: f64, at: usize) -> f64 {
        let sum: f64 = self.ring.iter().take(at).map(|s| h.dot(&(s.z - s.drift_prior)) / hh).sum();
        let mean = sum / at as f64;
        // Each innovation is the white noise (variance r per parity component) plus the
        // prior's error (variance M ≪ r); along h/|h|² its variance is (r + M)/|h|².
        let sigma = ((self.r + self.prior_var) / hh / at as f64).sqrt();
        mean / sigma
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

    /// The followed sensor's correction (c0, c1): of the three explanations of the fault —
    /// a bias (c1 = 0), a scale error (c0 = 0), both — the most probable ([`FaultKinds`]).
    /// Taken as both at once, the estimate is an extrapolation along c0 + c1·m, noisier than
    /// the right kind alone once the input moves: on a GTO-like ramp (0.026 m/s² per s, 400
    /// Hz) 13 µg rms 100 s after the onset, against 7.5 µg for a bias and 8.6 µg for a scale
    /// error taken as its kind (`a_fault_is_corrected_as_its_kind_not_as_both_at_once`).
    pub fn correction(&self) -> Option<(usize, f64, f64)> {
        let f = self.fault.as_ref()?;
        let (c0, c1) = fault_kinds(f, self.prior_c0_mps2, self.prior_c1).correction();
        Some((f.sensor, c0, c1))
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

/// Prior probabilities of a fault's kinds: a bias alone, a scale error alone, both. A bias
/// until the data say otherwise: at a nearly constant input the kinds fit alike, and the
/// paper's table 1 asks a 10-mg bias's c0 within 1 % from the first correction (equal
/// priors put 4.4 mg of it in c1 there; the scale kind's prior is narrower in units of the
/// measurement at that input, σ_c1·m ≈ 0.1 m/s² against σ_c0 = 0.49). On the campaign's
/// singles (`scenarios/mc-single.toml`) the most probable kind took 325 of 344 flights to
/// floor, against 317 taken as both at once; the kinds mixed by their weights (priors 0.45,
/// 0.45, 0.1: no 1 % for table 1) 327.
pub const KIND_PRIORS: [f64; 3] = [0.98, 0.01, 0.01];

/// A followed fault seen as each of its kinds: the estimate each gives and its weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultKinds {
    /// (c0, c1) of a bias alone, a scale error alone, both.
    pub estimates: [(f64, f64); 3],
    /// Posterior probabilities, in the same order (sum 1).
    pub weights: [f64; 3],
}

impl FaultKinds {
    /// The correction: the most probable kind's estimate.
    pub fn correction(&self) -> (f64, f64) {
        let best = (0..3).fold(0, |b, k| if self.weights[k] > self.weights[b] { k } else { b });
        self.estimates[best]
    }
}

/// The kinds of a followed fault from its one filter of both: a kind that fixes one
/// coefficient at 0 is the joint posterior conditioned on it (exact for a linear Gaussian
/// model whose priors on c0 and c1 are independent), and its evidence against both at once
/// is the Savage–Dickey ratio, the posterior density at 0 over the prior density there.
fn fault_kinds(f: &FaultFilter, prior_c0: f64, prior_c1: f64) -> FaultKinds {
    let (c0, c1) = (f.x[3], f.x[4]);
    let (p00, p11, p01) = (f.p[(3, 3)].max(f64::MIN_POSITIVE), f.p[(4, 4)].max(f64::MIN_POSITIVE), f.p[(3, 4)]);
    // ln N(0; mean, var) − ln N(0; 0, prior²)
    let log_ratio = |mean: f64, var: f64, prior: f64| -mean * mean / (2.0 * var) - 0.5 * var.ln() + prior.ln();
    let log_w =
        [KIND_PRIORS[0].ln() + log_ratio(c1, p11, prior_c1), KIND_PRIORS[1].ln() + log_ratio(c0, p00, prior_c0), KIND_PRIORS[2].ln()];

    let top = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let w = log_w.map(|l| (l - top).exp());
    let sum: f64 = w.iter().sum();
    FaultKinds { estimates: [(c0 - p01 / p11 * c1, 0.0), (0.0, c1 - p01 / p00 * c0), (c0, c1)], weights: w.map(|x| x / sum) }
}

#[cfg(test)]
pub(crate) mod tests;
