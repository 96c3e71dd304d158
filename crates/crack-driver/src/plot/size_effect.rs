//! The figure of a size-effect study (`crack size-effect`): the nominal strength σ_N of
//! every seed against the depth D on log–log axes, the mean and standard deviation at each
//! depth, Bažant's fitted law and its two asymptotes (strength theory, σ_N = B f_t, and
//! linear elastic fracture mechanics, σ_N = B f_t √(D₀/D)); see
//! [`crate::size_effect`].

use std::ops::Range;
use std::path::Path;

use plotters::chart::ChartContext;
use plotters::coord::CoordTranslate;

use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{PLOT_SIZE, PlotError, axis_range, draw_err, draw_legend, ensure_font, house_style};
use crate::size_effect::{BazantFit, SizeEffectSummary};

/// The file of the figure, in the study's directory.
pub const SIZE_EFFECT_FILE: &str = "size_effect.png";

/// Points of the fitted curve.
const CURVE: usize = 200;

/// The values m·10^k (m = 1, 1.5, 2, 3, 4, 5, 6, 8) inside `range`, the ticks of a log
/// axis spanning less than a decade or two.
fn round_ticks(range: &std::ops::Range<f64>) -> Vec<f64> {
    let (lo, hi) = (
        range.start.log10().floor() as i32,
        range.end.log10().ceil() as i32,
    );
    (lo..=hi)
        .flat_map(|k| [1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0].map(|m| m * 10f64.powi(k)))
        .filter(|v| range.contains(v))
        .collect()
}

/// Draws the figure of `summary` into `path`.
///
/// # Errors
/// [`PlotError::Empty`] when no depth has a finished seed, [`PlotError::Draw`] when the
/// PNG cannot be written.
pub fn size_effect_plot(summary: &SizeEffectSummary, path: &Path) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let seeds: Vec<(f64, f64)> = summary
        .rows
        .iter()
        .flat_map(|r| r.nominal_strength.iter().map(|&s| (r.depth, s)))
        .filter(|&(d, s)| d > 0.0 && s > 0.0 && s.is_finite())
        .collect();
    if seeds.is_empty() {
        return Err(PlotError::Empty {
            path: path.to_owned(),
            reason: "the study has no finished seed".into(),
        });
    }
    let xr = axis_range(seeds.iter().map(|p| p.0), true);
    let (d_lo, d_hi) = (xr.start, xr.end);
    let fit_values = summary
        .fit
        .iter()
        .flat_map(|f| [f.nominal_strength(d_lo), f.nominal_strength(d_hi)]);
    let yr = axis_range(seeds.iter().map(|p| p.1).chain(fit_values), true);
    let title = match &summary.fit {
        Some(f) => format!(
            "{}: size effect, B·f_t = {:.4e}, D₀ = {:.3} (r² = {:.3})",
            summary.problem, f.strength, f.d0, f.r2
        ),
        None => format!("{}: size effect (no fit of Bažant's law)", summary.problem),
    };
    let root = BitMapBackend::new(path, PLOT_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(90)
        .build_cartesian_2d(
            xr.clone()
                .log_scale()
                .with_key_points(summary.rows.iter().map(|r| r.depth).collect()),
            yr.clone().log_scale().with_key_points(round_ticks(&yr)),
        )
        .map_err(|e| err(&e))?;
    house_style(
        chart
            .configure_mesh()
            .x_desc("depth D (lattice spacings)")
            .y_desc("nominal strength σ_N = P_max / (b D)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.2e}")),
    )
    .draw()
    .map_err(|e| err(&e))?;
    let blue = RGBColor(31, 119, 180);
    chart
        .draw_series(
            seeds
                .iter()
                .map(|&p| Circle::new(p, 3, blue.mix(0.6).filled())),
        )
        .map_err(|e| err(&e))?
        .label("seeds")
        .legend(move |(x, y)| Circle::new((x + 12, y), 3, blue.filled()));
    let black = BLACK.stroke_width(2);
    for row in &summary.rows {
        if let (Some(m), Some(s)) = (row.stats.mean, row.stats.std) {
            let (lo, hi) = ((m - s).max(yr.start), m + s);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(row.depth, lo), (row.depth, hi)],
                    black,
                )))
                .map_err(|e| err(&e))?;
        }
    }
    let means = summary
        .rows
        .iter()
        .filter_map(|r| r.stats.mean.map(|m| (r.depth, m)));
    chart
        .draw_series(
            means.map(|p| EmptyElement::at(p) + Rectangle::new([(-5, -5), (5, 5)], BLACK.filled())),
        )
        .map_err(|e| err(&e))?
        .label("mean ± standard deviation")
        .legend(move |(x, y)| Rectangle::new([(x + 7, y - 5), (x + 17, y + 5)], BLACK.filled()));
    if let Some(fit) = summary.fit {
        draw_fit(&mut chart, fit, xr, yr, &err)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight, &err)?;
    root.present().map_err(|e| err(&e))
}

/// Draws Bažant's fitted law over `depths` and its two asymptotes, clipped to `strengths`.
fn draw_fit<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    fit: BazantFit,
    depths: Range<f64>,
    strengths: Range<f64>,
    err: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let grid = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=CURVE)
            .map(|k| {
                let d = depths.start * (depths.end / depths.start).powf(k as f64 / CURVE as f64);
                (d, f(d))
            })
            .filter(|&(_, s)| (strengths.start..=strengths.end).contains(&s))
            .collect()
    };
    let red = RGBColor(214, 39, 40).stroke_width(3);
    chart
        .draw_series(LineSeries::new(grid(&|d| fit.nominal_strength(d)), red))
        .map_err(|e| err(&e))?
        .label("Bažant: σ_N = B f_t / √(1 + D/D₀)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], red));
    let grey = RGBColor(110, 110, 110).stroke_width(2);
    for (name, f) in [
        (
            "strength theory, LEFM (slope −1/2)",
            Box::new(move |_: f64| fit.strength) as Box<dyn Fn(f64) -> f64>,
        ),
        (
            "",
            Box::new(move |d: f64| fit.strength * (fit.d0 / d).sqrt()),
        ),
    ] {
        let drawn = chart
            .draw_series(DashedLineSeries::new(grid(&*f), 8, 5, grey))
            .map_err(|e| err(&e))?;
        if !name.is_empty() {
            drawn.label(name).legend(move |(x, y)| {
                DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, grey)
            });
        }
    }
    Ok(())
}
