//! The calibrator's evidence: the LSE residual taken back to the ground calibration, its
//! attribution to at most two sensors on the judging grid (against a pre-onset baseline in
//! the first window), the calibrator's own slow detector on those longer windows, and the
//! joint estimates of the attributed sensors' errors.

use super::*;

impl Calibrator {
    pub(super) fn residual_projector(&mut self, valid: SensorMask) -> Option<SMatrix<f64, ACCELS, ACCELS>> {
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
    pub(super) fn ground_residual(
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
    pub(super) fn attribute(
        &mut self,
        seq: u64,
        t_ns: u64,
        valid: SensorMask,
        ip: &SMatrix<f64, ACCELS, ACCELS>,
        r: &[f64; ACCELS],
        something_to_explain: bool,
    ) {
        if !something_to_explain {
            if valid != self.baseline_set {
                self.baseline.clear();
                self.recent.clear();
                self.baseline_set = valid;
            }
            if let Some(older) = self.recent.push_evicting(r) {
                self.baseline.push(&older);
                self.baseline_end_seq = (seq + 1).saturating_sub(self.recent.len() as u64);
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
            // The attribution is made; the evidence has done its work — unless it named no
            // one, or held a single sensor ambiguous against a pair (each sensor's two
            // neighbours explain all but 11 % of its parity signature), while the residual
            // still stands off the baseline: then it is judged again on a fresh window
            // against the same baseline. A fault that grows (a scale error as the thrust
            // rises) separates in a later window; ending the alarm instead fed the fault
            // into the baseline (measured: 300–750 ppm from 380–550 s were never corrected).
            // A pair held ambiguous against a pair is not judged again: its twin stays
            // within noise however long it is watched, and judging it again and again
            // would hand it to chance.
            let held_single = self.hypothesis.as_ref().and_then(|h| h.ambiguity).is_some_and(|(best, _)| best.count_ones() == 1);
            let nothing = self.hypothesis.as_ref().is_none_or(|h| h.suspects == 0 && h.ambiguity.is_none());
            if (held_single || nothing) && self.stands_off_the_baseline(valid, &self.evidence, seq) {
                self.evidence.clear();
            } else {
                // Had the calibrator's own detector raised it and nothing is found, it was
                // a false alarm: quiet again.
                if self.alarm && nothing {
                    self.alarm = false;
                }
                return;
            }
        }
        self.evidence.push(r);
        let with_baseline = self.baseline_set == valid && self.baseline.len() >= self.cfg.min_fit_frames;
        let reference = if with_baseline { self.baseline.mean() } else { [0.0; ACCELS] };
        if seq % self.cfg.fit_every == 0
            && self.evidence.len() >= self.cfg.min_fit_frames
            && self.evidence.len() < self.cfg.attribution_frames
        {
            let n = self.evidence.len() as f64;
            let sigma_mean = self.evidence_sigma(seq, n, with_baseline);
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
            if let Some((a, b)) = h.new_ambiguity(current.ambiguity) {
                self.raised
                    .push(EventFrame::new(icd::frames::EventKind::Ambiguous, Stage::Calibrator, seq, t_ns).with_values(a as f64, b as f64));
            }
            self.hypothesis = Some(h);
        }
    }

    /// The σ of one component of the mean change the evidence is judged on, its `n` frames
    /// ending with `seq`: against the baseline, the white noise of both and the bias
    /// instability's drift over the Δt from the baseline's centre to now (the evidence may
    /// have been judged again since it began); without one, the white noise averaged and the
    /// whole bias instability (the residue the baseline would have taken out).
    pub(super) fn evidence_sigma(&self, seq: u64, n: f64, with_baseline: bool) -> f64 {
        if with_baseline {
            let since_frames = (seq + 1).saturating_sub(self.baseline_end_seq) as f64 + self.baseline.len() as f64 / 2.0;
            self.change_variance(n, since_frames).sqrt()
        } else {
            (self.cfg.sigma_white_mps2.powi(2) / n + self.cfg.sigma_bias_mps2.powi(2)).sqrt()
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
    pub(super) fn slow_detection(&self, valid: SensorMask) -> bool {
        self.recent.is_full() && self.stands_off_the_baseline(valid, &self.recent, self.baseline_end_seq + self.recent.len() as u64)
    }

    /// Whether the mean residual of `window` (its last frame just before `end_seq`) differs
    /// from the baseline's by more than the detection threshold allows, with the σ of that
    /// difference.
    pub(super) fn stands_off_the_baseline(&self, valid: SensorMask, window: &ResidualWindow, end_seq: u64) -> bool {
        let n = valid.count_ones() as usize;
        if n < 5 || window.is_empty() || self.baseline.len() < self.cfg.min_fit_frames || self.baseline_set != valid {
            return false;
        }
        let (w, b) = (window.len() as f64, self.baseline.len() as f64);
        // Δt between the windows' centres.
        let gap = end_seq.saturating_sub(self.baseline_end_seq) as f64 - w / 2.0 + b / 2.0;
        let (mean, base) = (window.mean(), self.baseline.mean());
        let change: f64 = (0..ACCELS).filter(|i| valid & (1 << i) != 0).map(|i| (mean[i] - base[i]).powi(2)).sum();
        change / self.change_variance(w, gap) > self.detection[n - 4]
    }

    /// The variance of one component of the change of a `window_frames`-frame mean from the
    /// baseline's, `gap_frames` apart: white noise averaged over both, and the bias
    /// instability's drift between them — a Gauss–Markov bias moves by σ·√(2·Δt/τ) over
    /// Δt ≪ τ, and by σ at most.
    fn change_variance(&self, window_frames: f64, gap_frames: f64) -> f64 {
        let white2 = self.cfg.sigma_white_mps2.powi(2);
        let drift2 = self.cfg.sigma_bias_mps2.powi(2) * (2.0 * gap_frames / self.cfg.bias_correlation_frames).min(1.0);
        white2 / window_frames + white2 / self.baseline.len() as f64 + drift2
    }

    /// Errors of the sensors of `tracked` (at most two: three unknowns would fit the
    /// three-dimensional parity space exactly, noise included), estimated jointly by least
    /// squares on the residual `r` — jointly, so that two faulty sensors do not leak into
    /// each other's estimate.
    pub(super) fn joint_estimates(
        ip: &SMatrix<f64, ACCELS, ACCELS>,
        valid: SensorMask,
        r: &[f64; ACCELS],
        tracked: SensorMask,
    ) -> Option<[f64; ACCELS]> {
        // The attribution's own least squares (the weigher's, on the same projector), on
        // the stack: this runs on every fit, in flight.
        if valid.count_ones() < 5 {
            return None;
        }
        Some(attribution::Hypothesis::of(ip, tracked & valid)?.errors(r))
    }
}
