//! The report a flight recorder makes at the end of a flight: the elements at injection,
//! the events in words, the source's summary and the report itself. Apart from the
//! recording (`record.rs`), which runs on every frame of the flight.

use super::*;

impl FlightRecorder {
    pub(super) fn elements(r: &[f64; 3], v: &[f64; 3]) -> Elements {
        let el = orbit_elements(&Vector3::from(*r), &Vector3::from(*v));
        Elements { apogee_km: el.apogee_km, perigee_km: el.perigee_km, inclination_deg: el.inclination_deg, r_eci_m: *r, v_eci_mps: *v }
    }

    fn pct(&self, q: f64) -> f64 {
        if self.latency_ns.is_empty() { 0.0 } else { self.latency_ns.value_at_quantile(q) as f64 / 1e3 }
    }

    pub(super) fn event(e: &EventFrame) -> Event {
        let kind = EventKind::from_code(e.kind);
        let detail = match kind {
            Some(EventKind::Detected) => {
                let who = if e.sensor > 0 {
                    format!(", sensor {} blamed, its estimated error {:.3} mg", e.sensor, e.value / MG_MPS2)
                } else {
                    String::new()
                };
                format!("parity χ² {:.1}{who}", e.value2)
            }
            Some(EventKind::Isolated) => match e.value2 as u32 {
                0 => format!("estimated error {:.3} mg past the classical threshold", e.value / MG_MPS2),
                1 => "suspended: blamed by the parity test in consecutive frames".to_string(),
                2 => format!("2-s estimated error {:.0} µg past the last weight band", e.value / icd::UG_MPS2),
                3 => "condemned by the calibrator: beyond correction".to_string(),
                _ => "by operator command".to_string(),
            },
            Some(EventKind::Ambiguous) => format!(
                "sensors {} or sensors {} explain the residual within noise: neither is acted on",
                mask_text(e.value as u8),
                mask_text(e.value2 as u8)
            ),
            Some(EventKind::Reinstated) if e.value2 == -1.0 => "by operator command".to_string(),
            Some(EventKind::Reinstated) => format!("back in the solution at weight {:.2}", e.value2),
            Some(EventKind::Reconfigured) => {
                format!(
                    "scheme switched by operator command: {}",
                    if e.value == 1.0 { "proposed (weighted LSE)" } else { "classical (plain LSE)" }
                )
            }
            Some(EventKind::WeightChange) => {
                format!("weight {:.2} for a 2-s estimated error of {:.0} µg", e.value2, e.value / icd::UG_MPS2)
            }
            Some(EventKind::CoeffUpdate) => {
                format!("coefficient set version {} in effect", e.value as u64)
            }
            Some(EventKind::CoeffRejected) => format!("update version {} (effective frame {}) rejected", e.value as u64, e.value2 as u64),
            // The sensor stage's own gaps (its source lacked samples, or fell silent) are
            // told apart from a stream's lost frames by value2.
            Some(EventKind::FrameGap) if e.value2 == icd::source::GAP_SILENCE => {
                format!("no sample packet for {:.1} s: the sensor source fell silent before frame {}, the flight ends", e.value, e.seq)
            }
            Some(EventKind::FrameGap) if e.value2 == icd::source::GAP_HELD => format!(
                "{} sample(s) missing from the sensor source before frame {}: the last sample held across them",
                e.value as u64, e.seq
            ),
            Some(EventKind::FrameGap) => {
                format!("{} frame(s) missing before frame {}", e.value as u64, e.seq)
            }
            Some(EventKind::BadFrame) => icd::guard::BadFrameCause::from_code(e.value2)
                .map_or_else(|| format!("bad frame (cause code {}, value {})", e.value2, e.value), |c| c.describe(e.value)),
            Some(EventKind::DeadlineMiss) => {
                format!("emitted {:.0} µs after its deadline", e.value)
            }
            Some(k) => k.name().to_string(),
            None => format!("unknown event code {}", e.kind),
        };
        if kind.is_none() || e.sensor > icd::ACCELS as u32 {
            // Not an event the contract knows: a bad frame on the events stream, said as such.
            let code = if kind.is_none() { e.kind } else { e.sensor };
            return Event {
                t_s: e.t_ns as f64 * 1e-9,
                kind: EventKind::BadFrame.name().to_string(),
                sensor: None,
                process: Stage::from_code(e.stage).map(|s| s.name().to_string()),
                detail: icd::guard::BadFrameCause::UnknownEvent.describe(code as f64),
                seq: e.seq,
            };
        }
        Event {
            t_s: e.t_ns as f64 * 1e-9,
            kind: kind.map_or("unknown", |k| k.name()).to_string(),
            sensor: (e.sensor > 0).then_some(e.sensor),
            process: Stage::from_code(e.stage).map(|s| s.name().to_string()),
            detail,
            seq: e.seq,
        }
    }

    /// What the report says of the sensor source: a log's as the plan read it; a live
    /// source's counted from the sensor stage's events (each loss, repeat, late and
    /// malformed packet raised one).
    fn source_summary(&self) -> Option<icd::source::SourceSummary> {
        let mut summary = self.run.source.clone()?;
        if summary.kind != icd::source::SourceKind::Udp {
            return Some(summary);
        }
        let ours = |e: &&EventFrame| e.stage == Stage::SensorEmulator as u32;
        for e in self.events.iter().filter(ours) {
            match (EventKind::from_code(e.kind), icd::guard::BadFrameCause::from_code(e.value2)) {
                (Some(EventKind::FrameGap), _) if e.value2 == icd::source::GAP_HELD => {
                    summary.gaps.push(icd::source::SourceGap { seq: e.seq, samples: e.value as u64 })
                }
                (Some(EventKind::BadFrame), Some(icd::guard::BadFrameCause::Repeat)) => summary.repeated += 1,
                (Some(EventKind::BadFrame), Some(icd::guard::BadFrameCause::LatePacket)) => summary.late += 1,
                (Some(EventKind::BadFrame), Some(icd::guard::BadFrameCause::MalformedPacket)) => summary.malformed += 1,
                _ => {}
            }
        }
        Some(summary)
    }

    /// The silence that ended a flight from a live source, in words, if it did.
    pub fn source_silence(&self) -> Option<String> {
        self.events.iter().find(|e| e.kind == EventKind::FrameGap as u32 && e.value2 == icd::source::GAP_SILENCE).map(|e| {
            format!("the sensor source fell silent for {:.1} s at frame {} of {}", e.value, e.seq, self.run.scenario.frame_count())
        })
    }

    /// The report of the flight; `processes` in graph order, `transport` says how it flew.
    pub fn report(&self, processes: &[(Stage, ProcessCounters)], transport: &str, notes: Vec<String>) -> Report {
        let s = &self.run.scenario;
        let emitted = processes.iter().find(|(st, _)| *st == Stage::SensorEmulator).map_or(self.truth_count, |(_, c)| c.frames_out);
        let injection = match (self.injection, self.truth_at_injection, self.nav_at_injection) {
            (Some((_, t_s)), Some(t), Some(n)) => {
                let truth = Self::elements(&t.r_eci_m, &t.v_eci_mps);
                let ins = Self::elements(&n.r_eci_m, &n.v_eci_mps);
                let dr = Vector3::from(n.r_eci_m) - Vector3::from(t.r_eci_m);
                let dv = Vector3::from(n.v_eci_mps) - Vector3::from(t.v_eci_mps);
                Some(Injection {
                    t_s,
                    error: InjectionError {
                        apogee_km: ins.apogee_km - truth.apogee_km,
                        perigee_km: ins.perigee_km - truth.perigee_km,
                        inclination_deg: ins.inclination_deg - truth.inclination_deg,
                        position_m: dr.norm(),
                        velocity_mps: dv.norm(),
                    },
                    truth,
                    ins,
                })
            }
            _ => None,
        };
        let final_nav_error = match (self.last_truth, self.last_nav) {
            (Some(t), Some(n)) if t.seq == n.seq => Some(NavError {
                position_m: (Vector3::from(n.r_eci_m) - Vector3::from(t.r_eci_m)).norm(),
                velocity_mps: (Vector3::from(n.v_eci_mps) - Vector3::from(t.v_eci_mps)).norm(),
            }),
            _ => None,
        };
        let final_nav = self.last_nav.as_ref().map(FinalNav::of);
        let last_truth = self.last_truth;
        let est = self.coeff_updates.last().copied().unwrap_or_default();
        let last_nav = self.last_nav.unwrap_or_default();
        let sensors = (0..ACCELS)
            .map(|i| SensorReport {
                id: i as u32 + 1,
                weight: last_nav.weights[i],
                isolated: (last_nav.isolated | est.condemn) & (1 << i) != 0,
                c0_true_mps2: last_truth.map(|t| t.c0_err_mps2[i]),
                c0_est_mps2: est.dc0_mps2[i],
                c1_true: last_truth.map(|t| t.c1_err[i]),
                c1_est: est.dc1[i],
                c2_true_per_mps2: last_truth.map(|t| t.c2_err_per_mps2[i]),
                c2_est_per_mps2: est.dc2_per_mps2[i],
            })
            .collect();
        let mut events: Vec<Event> = self.events.iter().map(Self::event).chain(self.supervision.iter().cloned()).collect();
        events.sort_by(Event::report_order);
        Report {
            schema: SCHEMA.to_string(),
            scenario: s.name.clone(),
            profile: s.profile.name().to_string(),
            pace: self.run.pace.name().to_string(),
            seed: s.seed,
            in_flight_calibration: s.scheme.in_flight_calibration,
            weighted_lse: s.scheme.weighted_lse,
            completed: true,
            end_reason: None,
            frames: Frames { emitted, navigated: self.nav_count, dropped: emitted.saturating_sub(self.nav_count) },
            injection,
            final_nav_error,
            final_nav,
            sensors,
            events,
            processes: processes
                .iter()
                .map(|(st, c)| ProcessReport {
                    name: st.name().to_string(),
                    restarts: c.restarts,
                    frames_in: c.frames_in,
                    frames_out: c.frames_out,
                    cpu_percent: c.cpu_percent,
                })
                .collect(),
            restarts: {
                let mut r = self.restarts.clone();
                if let (Some(o), Some(last)) = (&self.outage, r.last_mut()) {
                    (last.frames_late, last.latest_late_ms) = (o.late, o.latest_ns as f64 * 1e-6);
                }
                r
            },
            slow_stages: self.slow_stages.clone(),
            frames_late: self.frames_late,
            coefficient_truth: {
                let mut points = self.coeff_truth.clone();
                if let Some(t) = self.last_truth.filter(|t| points.last().is_some_and(|p| p.c0_mps2 != t.c0_err_mps2 || p.c1 != t.c1_err)) {
                    points.push(CoefficientTruth { t_s: t.t_ns as f64 * 1e-9, c0_mps2: t.c0_err_mps2, c1: t.c1_err });
                }
                points
            },
            coefficient_updates: self
                .coeff_updates
                .iter()
                .map(|u| {
                    let dt = s.dt_ns() as f64 * 1e-9;
                    let ids = |m: u8| (0..ACCELS).filter(|i| m & (1 << i) != 0).map(|i| i as u32 + 1).collect();
                    CoefficientUpdate {
                        decided_t_s: u.watermark_seq as f64 * dt,
                        effective_t_s: (u.effective_seq as f64 + 1.0) * dt,
                        effective_seq: u.effective_seq,
                        version: u.version,
                        sensors: ids(u.sensors),
                        condemned: ids(u.condemn),
                        c0_mps2: u.dc0_mps2,
                        c1: u.dc1,
                        c2_per_mps2: u.dc2_per_mps2,
                    }
                })
                .collect(),
            latency_us: Percentiles { p50: self.pct(0.5), p99: self.pct(0.99), p999: self.pct(0.999), max: self.pct(1.0) },
            transport: transport.to_string(),
            wall_s: self.started.elapsed().as_secs_f64(),
            sustained_fps: self.sustained_fps(),
            emitter_late_max_us: self.emitter_late_max_ns as f64 * 1e-3,
            supervisor_cpu_percent: self.supervisor_cpu_percent,
            duration_s: s.duration_s(),
            rate_hz: s.rate_hz,
            deadline_misses: processes.iter().map(|(_, c)| c.deadline_misses).sum(),
            nav_digest: self.nav_digest(),
            notes,
            target: None,
            replay_of: None,
            first_difference: None,
            source: self.source_summary(),
        }
    }
}

/// A sensor mask as the sensors' numbers, "1+3".
fn mask_text(mask: u8) -> String {
    let ids: Vec<String> = (0..icd::ACCELS).filter(|i| mask & (1 << i) != 0).map(|i| (i + 1).to_string()).collect();
    if ids.is_empty() { "none".into() } else { ids.join("+") }
}
