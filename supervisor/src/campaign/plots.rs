//! The campaign's PNGs: the apogee-error CDFs of each family (without, with, fault-free
//! twin), missed detection against the bias with the theory's curve, and wrong attribution
//! of pairs against their magnitude ratio (with the ratios six sensors cannot tell apart).

use super::Info;
use super::fly::RunRecord;
use super::stats;
use super::summary::Summary;
use plotters::prelude::*;
use std::path::Path;

type Plot = Result<String, String>;

fn save_note(result: Plot) -> String {
    match result {
        Ok(file) => format!("plot: {file}"),
        Err(e) => format!("no plot: {e}"),
    }
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Draws every plot into `out`; a line per plot: `plot: FILE` or why there is none.
pub fn draw(out: &Path, info: &Info, s: &Summary, runs: &[RunRecord]) -> Vec<String> {
    if let Err(e) = crate::plot::font() {
        return vec![format!("no plots: {e}")];
    }
    let mut notes: Vec<String> = s.families.keys().map(|name| save_note(cdf(out, name, runs))).collect();
    if !s.missed_detection.is_empty() {
        notes.push(save_note(missed_detection(out, info, s)));
    }
    if runs.iter().any(|r| r.faults.len() == 2) {
        notes.push(save_note(pair_confusion(out, runs)));
    }
    notes
}

/// The empirical CDF of |values| as a step polyline (km, fraction).
fn ecdf(mut v: Vec<f64>, floor: f64) -> Vec<(f64, f64)> {
    v.iter_mut().for_each(|x| *x = x.abs().max(floor));
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    v.iter().enumerate().flat_map(|(i, x)| [(*x, i as f64 / n), (*x, (i + 1) as f64 / n)]).collect()
}

fn cdf(out: &Path, family: &str, runs: &[RunRecord]) -> Plot {
    let of: Vec<&RunRecord> = runs.iter().filter(|r| r.family == family).collect();
    if of.is_empty() {
        return Err(format!("family {family} flew no run"));
    }
    let file = format!("cdf-{family}.png");
    let path = out.join(&file);
    let root = BitMapBackend::new(&path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let floor = 0.01;
    let curves = [
        ("without (classical)", of.iter().map(|r| r.without_apogee_km).collect::<Vec<_>>(), RED),
        ("with (proposed)", of.iter().map(|r| r.with_apogee_km).collect(), BLUE),
        ("fault-free twin", of.iter().map(|r| r.fault_free_apogee_km).collect(), BLACK),
    ];
    let top = curves.iter().flat_map(|(_, v, _)| v.iter().map(|x| x.abs())).fold(floor * 10.0, f64::max) * 1.5;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("{family}: |apogee error| at injection, {} runs", of.len()), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((floor..top).log_scale(), 0.0..1.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("|INS − truth apogee| (km)")
        .y_desc("fraction of runs")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    for (name, values, color) in curves {
        chart
            .draw_series(LineSeries::new(ecdf(values, floor), color.stroke_width(2)))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .border_style(BLACK)
        .background_style(WHITE)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(file)
}

fn missed_detection(out: &Path, info: &Info, s: &Summary) -> Plot {
    let file = "missed-detection.png".to_string();
    let path = out.join(&file);
    let root = BitMapBackend::new(&path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let lo = s.missed_detection.first().map_or(0.1, |r| r.bias_mg[0]);
    let hi = s.missed_detection.last().map_or(10.0, |r| r.bias_mg[1]);
    let mut chart = ChartBuilder::on(&root)
        .caption("Missed detection per parity test, single biases (classical flights)", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((lo..hi).log_scale(), -0.02..1.02)
        .map_err(err)?;
    chart.configure_mesh().x_desc("bias (mg)").y_desc("P(test does not fire)").label_style(("sans-serif", 14)).draw().map_err(err)?;
    let curve: Vec<(f64, f64)> = (0..=200)
        .map(|k| lo * (hi / lo).powf(k as f64 / 200.0))
        .map(|b| (b, stats::missed_detection_probability(b * icd::MG_MPS2, info.sigma_mps2, info.false_alarm_probability)))
        .collect();
    chart
        .draw_series(LineSeries::new(curve, BLUE.stroke_width(2)))
        .map_err(err)?
        .label("theory: noncentral χ²(3), λ = b²(1 − P_ii)/σ²")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    for r in &s.missed_detection {
        let x = (r.bias_mg[0] * r.bias_mg[1]).sqrt();
        chart.draw_series([PathElement::new([(x, r.ci95[0]), (x, r.ci95[1])], BLACK.stroke_width(2))]).map_err(err)?;
    }
    chart
        .draw_series(s.missed_detection.iter().map(|r| Circle::new(((r.bias_mg[0] * r.bias_mg[1]).sqrt(), r.measured), 5, BLACK.filled())))
        .map_err(err)?
        .label("measured, with its 95 % interval")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .border_style(BLACK)
        .background_style(WHITE)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(file)
}

/// The larger of a pair's magnitudes over the smaller (same kinds only; None otherwise).
pub fn magnitude_ratio(r: &RunRecord) -> Option<f64> {
    match r.faults.as_slice() {
        [a, b] if a.kind == b.kind => {
            let (x, y) = (a.magnitude?.abs(), b.magnitude?.abs());
            Some(x.max(y) / x.min(y).max(1e-12))
        }
        _ => None,
    }
}

fn pair_confusion(out: &Path, runs: &[RunRecord]) -> Plot {
    let pairs: Vec<(f64, bool, f64)> = runs
        .iter()
        .filter_map(|r| {
            let mut truth: Vec<u32> = r.faults.iter().map(|f| f.sensor).collect();
            truth.sort();
            Some((magnitude_ratio(r)?, r.attributed != truth, (r.with_apogee_km - r.fault_free_apogee_km).abs()))
        })
        .collect();
    if pairs.is_empty() {
        return Err("no pair of faults of one kind".into());
    }
    let file = "pairs-by-magnitude-ratio.png".to_string();
    let path = out.join(&file);
    let root = BitMapBackend::new(&path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let top_ratio = pairs.iter().map(|p| p.0).fold(2.2, f64::max);
    let top_err = pairs.iter().map(|p| p.2).fold(1.0, f64::max) * 1.2;
    let mut chart = ChartBuilder::on(&root)
        .caption("Pairs: error left by the proposed scheme against the magnitude ratio", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(1.0..top_ratio, (0.01..top_err).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("larger / smaller magnitude")
        .y_desc("|with − fault-free| apogee (km)")
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    // Ratios at which an adjacent pair looks exactly like another pair (Yang & Shim 2009).
    for r in [1.0, 1.5, 2.0] {
        chart.draw_series([PathElement::new([(r, 0.01), (r, top_err)], RGBColor(180, 180, 180).stroke_width(2))]).map_err(err)?;
    }
    chart
        .draw_series(pairs.iter().filter(|p| !p.1).map(|p| Circle::new((p.0, p.2.max(0.011)), 3, BLUE.filled())))
        .map_err(err)?
        .label("corrected the right pair")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
    chart
        .draw_series(pairs.iter().filter(|p| p.1).map(|p| Cross::new((p.0, p.2.max(0.011)), 5, RED.stroke_width(2))))
        .map_err(err)?
        .label("corrected other sensors (confused)")
        .legend(|(x, y)| Cross::new((x + 10, y), 5, RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .border_style(BLACK)
        .background_style(WHITE)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(file)
}
