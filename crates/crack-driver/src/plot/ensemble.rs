//! The figures of an ensemble (`crack plot --ensemble DIR`): the band of the
//! force–displacement curves of every seed, and the Weibull plot of their peak forces.
//!
//! The band draws every seed's curve thin, from the origin (the lattice is linear up to
//! the first break) through its steps, with the mean and the min–max envelope of the
//! seeds' upper curves over a common displacement grid. A curve snaps back after its
//! peak (the displacement falls with the force), so at a displacement it may have
//! several forces; its upper curve is the largest of them, and a seed counts at the
//! displacements its curve reaches. The Weibull plot is [`crate::ensemble::weibull_fit`]:
//! the points, the fitted line, its modulus in the legend and the title.

use std::path::{Path, PathBuf};

use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{
    PLOT_SIZE, PlotError, axis_range, draw_err, draw_legend, ensure_font, house_style, tick,
};
use crate::ensemble::{read_table, weibull_fit};
use crate::results::read_results;

/// The file of the force–displacement band.
pub const BAND_FILE: &str = "ensemble_force_displacement.png";

/// The file of the Weibull plot.
pub const WEIBULL_FILE: &str = "ensemble_weibull.png";

/// Points of the displacement grid of the mean and the envelope.
const GRID: usize = 400;

/// Draws [`BAND_FILE`] and [`WEIBULL_FILE`] into `out_dir` (created) from the ensemble
/// table `table` and the seed files beside it; returns their paths.
///
/// # Errors
/// [`PlotError::Results`] for an unreadable table or seed file, [`PlotError::Empty`]
/// for a table without a finished seed, [`PlotError::Io`] or [`PlotError::Draw`] when
/// the directory or a PNG cannot be written.
pub fn ensemble_figures(table: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let t = read_table(table)?;
    if t.rows.is_empty() {
        return Err(PlotError::Empty {
            path: table.to_owned(),
            reason: "the ensemble has no finished seed".into(),
        });
    }
    let dir = match table.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut curves = Vec::with_capacity(t.rows.len());
    for row in &t.rows {
        let (_, _, steps, _) = read_results(&dir.join(&row.file))?;
        let mut c = vec![(0.0, 0.0)];
        c.extend(steps.iter().map(|s| (s.displacement, s.force)));
        curves.push(c);
    }
    std::fs::create_dir_all(out_dir).map_err(|source| PlotError::Io {
        path: out_dir.to_owned(),
        source,
    })?;
    let problem = t.problem.to_uppercase();
    let band = out_dir.join(BAND_FILE);
    let title = format!("{problem}: {} seeds ({})", t.rows.len(), t.seeds);
    force_displacement_band(&curves, &band, &title)?;
    let weibull = out_dir.join(WEIBULL_FILE);
    let peaks: Vec<f64> = t.rows.iter().map(|r| r.peak_force).collect();
    weibull_plot(&peaks, &weibull, &problem)?;
    Ok(vec![band, weibull])
}

/// The largest force of `curve` at displacement `x` (interpolated on its segments), or
/// `None` where the curve does not reach.
fn upper(curve: &[(f64, f64)], x: f64) -> Option<f64> {
    let mut best: Option<f64> = None;
    for w in curve.windows(2) {
        let ((x0, y0), (x1, y1)) = (w[0], w[1]);
        if x < x0.min(x1) || x > x0.max(x1) {
            continue;
        }
        let y = if x1 == x0 {
            y0.max(y1)
        } else {
            y0 + (y1 - y0) * (x - x0) / (x1 - x0)
        };
        best = Some(best.map_or(y, |b: f64| b.max(y)));
    }
    best
}

/// The mean, minimum and maximum of the upper curves at each grid displacement.
type Envelope = Vec<(f64, f64, f64, f64)>;

fn envelope(curves: &[Vec<(f64, f64)>], x_max: f64) -> Envelope {
    (0..=GRID)
        .filter_map(|k| {
            let x = x_max * k as f64 / GRID as f64;
            let ys: Vec<f64> = curves.iter().filter_map(|c| upper(c, x)).collect();
            if ys.is_empty() {
                return None;
            }
            let mean = ys.iter().sum::<f64>() / ys.len() as f64;
            let lo = ys.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            Some((x, mean, lo, hi))
        })
        .collect()
}

/// Draws every curve thin, with the mean and the min–max envelope of the upper curves.
///
/// # Errors
/// [`PlotError::Draw`] if the PNG cannot be written.
pub fn force_displacement_band(
    curves: &[Vec<(f64, f64)>],
    path: &Path,
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let all = || curves.iter().flatten().filter(finite);
    let xr = axis_range(all().map(|p| p.0), false);
    let yr = axis_range(all().map(|p| p.1), false);
    let x_max = all().map(|p| p.0).fold(0.0, f64::max);
    let env = envelope(curves, x_max);
    let root = BitMapBackend::new(path, PLOT_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(80)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| err(&e))?;
    house_style(
        chart
            .configure_mesh()
            .x_desc("imposed displacement")
            .y_desc("force")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v)),
    )
    .draw()
    .map_err(|e| err(&e))?;
    let thin = RGBColor(120, 160, 210).stroke_width(1);
    for (k, c) in curves.iter().enumerate() {
        let drawn = chart
            .draw_series(LineSeries::new(c.iter().filter(finite).copied(), thin))
            .map_err(|e| err(&e))?;
        if k == 0 {
            drawn
                .label(format!("seeds ({})", curves.len()))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], thin));
        }
    }
    let red = RGBColor(214, 39, 40).stroke_width(2);
    for (name, pick) in [
        (
            "min–max envelope",
            (|e: &(f64, f64, f64, f64)| e.2) as fn(&_) -> f64,
        ),
        ("", |e| e.3),
    ] {
        let drawn = chart
            .draw_series(DashedLineSeries::new(
                env.iter().map(|e| (e.0, pick(e))),
                8,
                5,
                red,
            ))
            .map_err(|e| err(&e))?;
        if !name.is_empty() {
            drawn
                .label(name)
                .legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, red));
        }
    }
    let black = BLACK.stroke_width(3);
    chart
        .draw_series(LineSeries::new(env.iter().map(|e| (e.0, e.1)), black))
        .map_err(|e| err(&e))?
        .label("mean")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], black));
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, &err)?;
    root.present().map_err(|e| err(&e))
}

/// Draws the Weibull plot of `peaks` with its fitted line; the modulus is in the title
/// and the legend.
///
/// # Errors
/// [`PlotError::Draw`] if the PNG cannot be written.
pub fn weibull_plot(peaks: &[f64], path: &Path, problem: &str) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let fit = weibull_fit(peaks);
    let n = fit.points.len();
    let title = match fit.modulus() {
        Some(m) => format!("{problem}: Weibull plot of the peak forces, m = {m:.3} (n = {n})"),
        None => format!("{problem}: Weibull plot of the peak forces (n = {n}, no fit)"),
    };
    let xr = axis_range(fit.points.iter().map(|p| p.0), false);
    let yr = axis_range(fit.points.iter().map(|p| p.1), false);
    let root = BitMapBackend::new(path, PLOT_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(80)
        .build_cartesian_2d(xr.clone(), yr)
        .map_err(|e| err(&e))?;
    house_style(
        chart
            .configure_mesh()
            .x_desc("ln(peak force)")
            .y_desc("ln(−ln(1 − F)),  F = (i − 0.5)/n")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v)),
    )
    .draw()
    .map_err(|e| err(&e))?;
    let blue = RGBColor(31, 119, 180);
    chart
        .draw_series(fit.points.iter().map(|&p| Circle::new(p, 5, blue.filled())))
        .map_err(|e| err(&e))?
        .label("seeds (median ranks)")
        .legend(move |(x, y)| Circle::new((x + 12, y), 5, blue.filled()));
    if let (Some((m, c)), Some(scale)) = (fit.line, fit.scale()) {
        let red = RGBColor(214, 39, 40).stroke_width(2);
        let ends = [xr.start, xr.end].map(|x| (x, m * x + c));
        chart
            .draw_series(LineSeries::new(ends, red))
            .map_err(|e| err(&e))?
            .label(format!("fit: modulus m = {m:.3}, scale F0 = {scale:.4e}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], red));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, &err)?;
    root.present().map_err(|e| err(&e))
}
