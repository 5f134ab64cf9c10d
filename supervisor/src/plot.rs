//! Plots of estimated against true coefficients over time, like the paper's figures 4–6:
//! one PNG per faulty sensor, c0 (mg) above c1 (ppm), the onset on the left and the whole
//! flight on the right. Truth is the report's `coefficient_truth`, the estimate the totals
//! of `coefficient_updates` from the frame each took effect.
//!
//! Text needs a TrueType font; none is bundled. The first of `HEXAD_PLOT_FONT` and the
//! usual system paths that exists is used, and without one no plot is written — the
//! caller reports why (the tables do not depend on it).

use crate::report::Report;
use icd::{ACCELS, MG_MPS2};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Where a sans-serif TrueType font is looked for, after `HEXAD_PLOT_FONT`.
const FONT_PATHS: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers the plot font once; the error says what was looked for.
pub(crate) fn font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let candidates: Vec<PathBuf> =
            std::env::var_os("HEXAD_PLOT_FONT").map(PathBuf::from).into_iter().chain(FONT_PATHS.iter().map(PathBuf::from)).collect();
        let (path, bytes) = candidates.iter().find_map(|p| std::fs::read(p).ok().map(|b| (p.clone(), b))).ok_or_else(|| {
            format!("no TrueType font found (set HEXAD_PLOT_FONT, or install fonts-dejavu-core; looked in {})", FONT_PATHS.join(", "))
        })?;
        // plotters keeps fonts for the life of the process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{}: not a usable TrueType font", path.display()))
    })
    .clone()
}

/// A value over time as a step function: (t, value) points, each held until the next.
type Steps = Vec<(f64, f64)>;

/// The sensors (0-based) whose true coefficients ever left zero.
pub fn faulty_sensors(r: &Report) -> Vec<usize> {
    (0..ACCELS).filter(|&i| r.coefficient_truth.iter().any(|p| p.c0_mps2[i] != 0.0 || p.c1[i] != 0.0)).collect()
}

fn truth_steps(r: &Report, i: usize, c1: bool) -> Steps {
    r.coefficient_truth.iter().map(|p| (p.t_s, if c1 { p.c1[i] * 1e6 } else { p.c0_mps2[i] / MG_MPS2 })).collect()
}

fn estimate_steps(r: &Report, i: usize, c1: bool) -> Steps {
    std::iter::once((0.0, 0.0))
        .chain(r.coefficient_updates.iter().map(|u| (u.effective_t_s, if c1 { u.c1[i] * 1e6 } else { u.c0_mps2[i] / MG_MPS2 })))
        .collect()
}

/// Turns steps into a polyline over [t0, t1] (vertical edges at each step).
fn polyline(steps: &Steps, t0: f64, t1: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let value_at = |t: f64| steps.iter().take_while(|(ts, _)| *ts <= t).last().map_or(0.0, |(_, v)| *v);
    out.push((t0, value_at(t0)));
    for &(t, v) in steps.iter().filter(|(t, _)| *t > t0 && *t < t1) {
        out.push((t, out.last().expect("start").1));
        out.push((t, v));
    }
    out.push((t1, value_at(t1)));
    out
}

fn range_of(lines: &[&[(f64, f64)]]) -> (f64, f64) {
    let (lo, hi) =
        lines.iter().flat_map(|l| l.iter()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, v)| (lo.min(*v), hi.max(*v)));
    let pad = ((hi - lo) * 0.1).max(hi.abs().max(lo.abs()) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// Writes `<dir>/<stem>-sensor<k>.png` for every faulty sensor of the report; returns the
/// files written.
pub fn coefficient_plots(r: &Report, dir: &Path, stem: &str) -> Result<Vec<PathBuf>, String> {
    font()?;
    let mut written = Vec::new();
    for i in faulty_sensors(r) {
        let onset = r.coefficient_truth.iter().find(|p| p.c0_mps2[i] != 0.0 || p.c1[i] != 0.0).map_or(0.0, |p| p.t_s);
        let path = dir.join(format!("{stem}-sensor{}.png", i + 1));
        draw(r, i, onset, &path).map_err(|e| format!("{}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

fn draw(r: &Report, i: usize, onset_s: f64, path: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(path, (1200, 800)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, body) = root.split_vertically(40);
    title.draw(&Text::new(
        format!("{}: sensor {} — estimated (red) vs true (black) coefficient errors, seed {}", r.scenario, i + 1, r.seed),
        (20, 10),
        ("sans-serif", 20),
    ))?;
    let panels = body.split_evenly((2, 2));
    let end = r.duration_s;
    let windows = [(onset_s - 2.0).max(0.0), onset_s + 20.0].map(|t| t.min(end));
    for (row, c1) in [(0usize, false), (1usize, true)] {
        let truth = truth_steps(r, i, c1);
        let estimate = estimate_steps(r, i, c1);
        for (col, (t0, t1)) in [(windows[0], windows[1]), (0.0, end)].into_iter().enumerate() {
            let (truth_line, est_line) = (polyline(&truth, t0, t1), polyline(&estimate, t0, t1));
            let (lo, hi) = range_of(&[&truth_line, &est_line]);
            let unit = if c1 { "c1 error (ppm)" } else { "c0 error (mg)" };
            let caption = if col == 0 { format!("{unit}, onset") } else { format!("{unit}, whole flight") };
            let mut chart = ChartBuilder::on(&panels[row * 2 + col])
                .caption(caption, ("sans-serif", 16))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1.max(t0 + 1e-3), lo..hi)?;
            chart.configure_mesh().x_desc("time from lift-off (s)").label_style(("sans-serif", 13)).draw()?;
            chart.draw_series(LineSeries::new(truth_line, BLACK.stroke_width(2)))?;
            chart.draw_series(LineSeries::new(est_line, RED.stroke_width(2)))?;
        }
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_becomes_a_polyline_with_a_vertical_edge() {
        let steps = vec![(0.0, 0.0), (100.0, 3.0)];
        assert_eq!(polyline(&steps, 90.0, 110.0), [(90.0, 0.0), (100.0, 0.0), (100.0, 3.0), (110.0, 3.0)]);
        assert_eq!(polyline(&steps, 101.0, 110.0), [(101.0, 3.0), (110.0, 3.0)]);
    }
}
