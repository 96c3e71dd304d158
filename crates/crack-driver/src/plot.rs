//! PNG figures of runs: force–displacement curves, per-system solver statistics, residual
//! histories and crack pictures, drawn with `plotters` and no system font.
//!
//! - [`force_displacement`]: force against imposed displacement, several runs (paper
//!   Figs 3 and 5).
//! - [`per_system`]: one value per linear system, e.g. the iterations of several solvers over
//!   a breaking sequence (Figs 6, 7 and 9).
//! - [`xy_log`]: any curves, each axis linear or logarithmic (residual histories, sweeps of
//!   the recycling parameters).
//! - [`crack_picture`]: the broken bonds of a result file (Figs 4 and 10).
//! - [`delta_sweep`]: Ritz vectors kept, total iterations and time against the Ritz
//!   threshold δ, with PCG's as a reference (Figs 8 and 10).
//!
//! Text is drawn with DejaVu Sans, embedded in the binary (`data/DejaVuSans.ttf`, Bitstream
//! Vera licence, `data/LICENSE-DejaVu.txt`) and registered with plotters once per process
//! before the first drawing: plotters' pure-Rust `ab_glyph` text backend has no font of its
//! own, and looking up system fonts panics on machines without any.
//!
//! Non-finite points are skipped, and so are points `≤ 0` on a logarithmic axis; a series
//! left with no point still gets its legend entry.
//!
//! # References
//!
//! Gavoille, Delaplace, Rey (2009), EJCM 18, 647–667, doi:10.3166/ejcm.18.647-667, Figs 2–10.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::results::{ResultsError, read_results};

/// Size of the curve plots, in pixels.
pub const PLOT_SIZE: (u32, u32) = (1000, 700);

/// Size of the [`delta_sweep`] figure (three panels), in pixels.
pub const SWEEP_SIZE: (u32, u32) = (1000, 1200);

/// DejaVu Sans, the font of every figure.
const FONT: &[u8] = include_bytes!("../data/DejaVuSans.ttf");

/// Errors of the plotting functions.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The embedded font could not be registered (it would be a corrupt build).
    #[error("cannot register the embedded font: {0}")]
    Font(String),
    /// The result file cannot be read ([`crack_picture`]).
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// Drawing or encoding the PNG failed, e.g. the file cannot be written.
    #[error("cannot draw {}: {reason}", path.display())]
    Draw {
        /// The PNG file.
        path: PathBuf,
        /// What plotters reported.
        reason: String,
    },
}

/// Registers the embedded font under the generic family names, once per process.
fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            for family in ["sans-serif", "serif", "monospace"] {
                for style in [FontStyle::Normal, FontStyle::Bold] {
                    register_font(family, style, FONT)
                        .map_err(|_| "DejaVuSans.ttf is not a valid font".to_owned())?;
                }
            }
            Ok(())
        })
        .clone()
        .map_err(PlotError::Font)
}

fn draw_err(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> PlotError + '_ {
    move |e| PlotError::Draw {
        path: path.to_owned(),
        reason: e.to_string(),
    }
}

/// Draws force against imposed displacement, one curve per `(name, points)` with a legend
/// (points are `(displacement, force)`, in step order).
///
/// # Errors
///
/// [`PlotError::Draw`] if the PNG cannot be written.
///
/// # Example
///
/// ```no_run
/// let a = [(0.0, 0.0), (1.0, 2.0), (1.1, 1.5)];
/// crack_driver::plot::force_displacement(&[("seed 1", &a)], "fd.png".as_ref(), "P0")?;
/// # Ok::<(), crack_driver::plot::PlotError>(())
/// ```
pub fn force_displacement(
    series: &[(&str, &[(f64, f64)])],
    path: &Path,
    title: &str,
) -> Result<(), PlotError> {
    xy_log(
        series,
        path,
        title,
        "imposed displacement",
        "force",
        false,
        false,
    )
}

/// Draws one value per linear system (system `i`, from 1, on the x axis) for each
/// `(name, values)`, e.g. the iterations per system of several solvers.
///
/// # Errors
///
/// [`PlotError::Draw`] if the PNG cannot be written.
///
/// # Example
///
/// ```no_run
/// let pcg = [40.0, 38.0, 41.0];
/// let recycled = [40.0, 12.0, 10.0];
/// crack_driver::plot::per_system(
///     &[("PCG", &pcg), ("recycled", &recycled)],
///     "it.png".as_ref(),
///     "P0",
///     "iterations",
/// )?;
/// # Ok::<(), crack_driver::plot::PlotError>(())
/// ```
pub fn per_system(
    series: &[(&str, &[f64])],
    path: &Path,
    title: &str,
    y_label: &str,
) -> Result<(), PlotError> {
    let points: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, v)| {
            v.iter()
                .enumerate()
                .map(|(i, &y)| ((i + 1) as f64, y))
                .collect()
        })
        .collect();
    let series: Vec<(&str, &[(f64, f64)])> = series
        .iter()
        .zip(&points)
        .map(|((name, _), p)| (*name, p.as_slice()))
        .collect();
    xy_log(&series, path, title, "system", y_label, false, false)
}

/// Draws curves `(name, points)` with a legend, each axis linear or base-10 logarithmic.
///
/// # Errors
///
/// [`PlotError::Draw`] if the PNG cannot be written.
///
/// # Example
///
/// ```no_run
/// let residual = [(0.0, 1.0), (1.0, 1e-3), (2.0, 1e-7)];
/// crack_driver::plot::xy_log(
///     &[("PCG", &residual)],
///     "res.png".as_ref(),
///     "residual history",
///     "iteration",
///     "relative residual",
///     false,
///     true,
/// )?;
/// # Ok::<(), crack_driver::plot::PlotError>(())
/// ```
pub fn xy_log(
    series: &[(&str, &[(f64, f64)])],
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    log_x: bool,
    log_y: bool,
) -> Result<(), PlotError> {
    ensure_font()?;
    let kept: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|(_, p)| {
            p.iter()
                .copied()
                .filter(|&(x, y)| {
                    x.is_finite() && y.is_finite() && (!log_x || x > 0.0) && (!log_y || y > 0.0)
                })
                .collect()
        })
        .collect();
    let all = || kept.iter().flatten();
    let xr = axis_range(all().map(|p| p.0), log_x);
    let yr = axis_range(all().map(|p| p.1), log_y);
    let names: Vec<&str> = series.iter().map(|s| s.0).collect();
    let labels = Labels {
        path,
        title,
        x_label,
        y_label,
    };
    match (log_x, log_y) {
        (false, false) => draw_xy(&labels, &names, &kept, lin(xr), lin(yr)),
        (true, false) => draw_xy(&labels, &names, &kept, log(xr), lin(yr)),
        (false, true) => draw_xy(&labels, &names, &kept, lin(xr), log(yr)),
        (true, true) => draw_xy(&labels, &names, &kept, log(xr), log(yr)),
    }
}

fn lin(r: Range<f64>) -> RangedCoordf64 {
    r.into()
}

fn log(r: Range<f64>) -> LogCoord<f64> {
    r.log_scale().into()
}

/// The range covering `values` with a 5 % margin (on the decades for a log axis); a
/// default when there is nothing to cover.
fn axis_range(values: impl Iterator<Item = f64>, log: bool) -> Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if lo > hi {
        return if log { 0.1..10.0 } else { 0.0..1.0 };
    }
    if log {
        let (a, b) = (lo.log10(), hi.log10());
        let pad = if b > a { 0.05 * (b - a) } else { 0.5 };
        return 10f64.powf(a - pad)..10f64.powf(b + pad);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad)..(hi + pad)
}

struct Labels<'a> {
    path: &'a Path,
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
}

/// The colours of successive series, well apart for the eye and in greyscale.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 0),
];

fn tick(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_owned()
        } else {
            s.to_owned()
        }
    }
}

fn draw_xy<X, Y>(
    labels: &Labels<'_>,
    names: &[&str],
    series: &[Vec<(f64, f64)>],
    x: X,
    y: Y,
) -> Result<(), PlotError>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let err = draw_err(labels.path);
    let root = BitMapBackend::new(labels.path, PLOT_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(labels.title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(80)
        .build_cartesian_2d(x, y)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(labels.x_label)
        .y_desc(labels.y_label)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(|e| err(&e))?;
    for (k, (name, points)) in names.iter().zip(series).enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        // A 2-pixel line's miter joins overshoot at the sharp corners of a series denser
        // than the pixels (e.g. below zero for a series of positive times), a 1-pixel one
        // does not.
        let style = color.stroke_width(if points.len() > PLOT_SIZE.0 as usize / 4 {
            1
        } else {
            2
        });
        chart
            .draw_series(LineSeries::new(points.iter().copied(), style))
            .map_err(|e| err(&e))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        // Markers only where they stay readable.
        if points.len() <= 60 {
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(|e| err(&e))?;
        }
    }
    if !names.is_empty() {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// One run of a δ sweep: its Ritz threshold and what the whole run cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    /// Ritz selection threshold δ.
    pub delta: f64,
    /// Ritz vectors kept.
    pub ritz_vectors: f64,
    /// Iterations summed over the systems.
    pub total_iterations: f64,
    /// Time of the run, in seconds.
    pub time_s: f64,
}

/// Draws a δ sweep as three panels over a shared logarithmic δ axis, as paper Figs 8 and
/// 10: the Ritz vectors kept, the total iterations and the time of each run, the last two
/// with the reference solver's `(total iterations, time)` as a dashed horizontal line
/// (PCG in the paper). The image is [`SWEEP_SIZE`]; the y axes start at 0, so the height
/// of a point against the line is the ratio to the reference.
///
/// # Errors
///
/// [`PlotError::Draw`] if the PNG cannot be written.
///
/// # Example
///
/// ```no_run
/// use crack_driver::plot::{SweepPoint, delta_sweep};
/// let runs = [
///     SweepPoint { delta: 1e-4, ritz_vectors: 49.0, total_iterations: 2925.0, time_s: 10.0 },
///     SweepPoint { delta: 1e-8, ritz_vectors: 26.0, total_iterations: 3369.0, time_s: 8.0 },
/// ];
/// delta_sweep(&runs, Some((13308.0, 29.4)), "PCG", "sweep.png".as_ref(), "PA: δ sweep")?;
/// # Ok::<(), crack_driver::plot::PlotError>(())
/// ```
pub fn delta_sweep(
    runs: &[SweepPoint],
    reference: Option<(f64, f64)>,
    reference_name: &str,
    path: &Path,
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    let err = draw_err(path);
    let mut runs: Vec<SweepPoint> = runs
        .iter()
        .copied()
        .filter(|r| r.delta.is_finite() && r.delta > 0.0)
        .collect();
    runs.sort_by(|a, b| a.delta.total_cmp(&b.delta));
    let xr = axis_range(runs.iter().map(|r| r.delta), true);
    let root = BitMapBackend::new(path, SWEEP_SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(title, ("sans-serif", 26))
        .map_err(|e| err(&e))?;
    let panels = root.split_evenly((3, 1));
    let values = |f: fn(&SweepPoint) -> f64| -> Vec<(f64, f64)> {
        runs.iter()
            .map(|r| (r.delta, f(r)))
            .filter(|p| p.1.is_finite())
            .collect()
    };
    let columns = [
        ("Ritz vectors kept", values(|r| r.ritz_vectors), None),
        (
            "total iterations",
            values(|r| r.total_iterations),
            reference.map(|r| r.0),
        ),
        ("time (s)", values(|r| r.time_s), reference.map(|r| r.1)),
    ];
    for (area, (y_label, points, line)) in panels.iter().zip(columns) {
        let line = line.filter(|y| y.is_finite());
        let top = points.iter().map(|p| p.1).chain(line).fold(0.0, f64::max);
        // Headroom above the highest point or line keeps the legend clear of the data.
        let yr = 0.0..if top > 0.0 { 1.4 * top } else { 1.0 };
        let mut chart = ChartBuilder::on(area)
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(log(xr.clone()), lin(yr))
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("Ritz threshold δ")
            .y_desc(y_label)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(|e| err(&e))?;
        let color = PALETTE[0];
        let style = color.stroke_width(2);
        chart
            .draw_series(LineSeries::new(points.iter().copied(), style))
            .map_err(|e| err(&e))?
            .label("SRKS-explicit")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 4, color.filled())))
            .map_err(|e| err(&e))?;
        if let Some(y) = line {
            let dashed = PALETTE[1].stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(
                    [(xr.start, y), (xr.end, y)],
                    10,
                    6,
                    dashed,
                ))
                .map_err(|e| err(&e))?
                .label(reference_name)
                .legend(move |(x, y)| {
                    DashedPathElement::new(vec![(x, y), (x + 24, y)], 7, 4, dashed)
                });
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// Draws the crack of the result file `result` to `png`.
///
/// - 2D: the intact bonds as thin light grey lines between the nuclei and the broken bonds'
///   facets as thick black segments (the facet stand-ins of [`crate::vtk`]), in the
///   lattice's own aspect ratio: the picture of paper Fig. 4.
/// - 3D: a side view, the x–z plane, of the broken facets' centroids, coloured by their
///   depth y from dark blue (small y) to yellow (large y). The problems load along z, so a
///   macro-crack shows as a horizontal band (Fig. 10); the colour tells whether it runs
///   through the whole depth.
///
/// The image is 1000 pixels wide (wider for elongated 2D lattices, up to 1600).
///
/// # Errors
///
/// [`PlotError::Results`] if the file cannot be read, [`PlotError::Draw`] if the PNG cannot
/// be written.
///
/// # Example
///
/// ```no_run
/// crack_driver::plot::crack_picture("run.h5".as_ref(), "crack.png".as_ref())?;
/// # Ok::<(), crack_driver::plot::PlotError>(())
/// ```
pub fn crack_picture(result: &Path, png: &Path) -> Result<(), PlotError> {
    ensure_font()?;
    let (meta, mesh, steps, final_state) = read_results(result)?;
    let broken: Vec<usize> = (0..mesh.bonds.len())
        .filter(|&b| final_state.broken.get(b).is_some_and(|&x| x != 0))
        .collect();
    let view = if meta.dim == 3 {
        "; x-z side view, colour: y (dark: small y)"
    } else {
        ""
    };
    let title = format!(
        "{} ({}D): {} steps, {} broken bonds{view}",
        meta.problem,
        meta.dim,
        steps.len(),
        broken.len(),
    );
    let err = draw_err(png);
    let (ix, iy) = if meta.dim == 2 { (0, 1) } else { (0, 2) };
    let bbox = |i: usize| axis_range(mesh.nuclei.iter().map(|p| p[i]), false);
    let (xr, yr) = (bbox(ix), bbox(iy));
    let aspect = (yr.end - yr.start) / (xr.end - xr.start);
    let plot_w: f64 = if aspect < 0.5 { 1500.0 } else { 900.0 };
    let plot_h = (plot_w * aspect).clamp(150.0, 900.0);
    let size = ((plot_w + 100.0) as u32, (plot_h + 120.0) as u32);

    let root = BitMapBackend::new(png, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(&title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xr, yr)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x")
        .y_desc(if meta.dim == 2 { "y" } else { "z" })
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;

    if meta.dim == 2 {
        let grey = RGBColor(200, 200, 200).stroke_width(1);
        let intact = mesh
            .bonds
            .iter()
            .enumerate()
            .filter(|(b, _)| final_state.broken.get(*b).is_none_or(|&x| x == 0))
            .map(|(_, &[i, j])| {
                let (p, q) = (mesh.nuclei[i as usize], mesh.nuclei[j as usize]);
                PathElement::new(vec![(p[0], p[1]), (q[0], q[1])], grey)
            });
        chart.draw_series(intact).map_err(|e| err(&e))?;
        let dark = BLACK.stroke_width(3);
        let facets = broken.iter().map(|&b| {
            let s = crate::vtk::facet_polygon(
                2,
                mesh.facet_centroid[b],
                mesh.facet_normal[b],
                mesh.facet_measure[b],
            );
            PathElement::new(vec![(s[0][0], s[0][1]), (s[1][0], s[1][1])], dark)
        });
        chart.draw_series(facets).map_err(|e| err(&e))?;
    } else {
        let (y0, y1) = mesh
            .nuclei
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p[1]), b.max(p[1]))
            });
        let span = if y1 > y0 { y1 - y0 } else { 1.0 };
        let mut order = broken.clone();
        // Far points first, so that near ones (small y, the viewer's side) stay visible.
        order.sort_by(|&a, &b| mesh.facet_centroid[b][1].total_cmp(&mesh.facet_centroid[a][1]));
        let dots = order.iter().map(|&b| {
            let c = mesh.facet_centroid[b];
            let t = ((c[1] - y0) / span).clamp(0.0, 1.0);
            Circle::new((c[0], c[2]), 3, depth_colour(t).filled())
        });
        chart.draw_series(dots).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// A perceptually ordered blue–green–yellow map (close to viridis), `t` in `[0, 1]`.
fn depth_colour(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let s = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let k = (s.floor() as usize).min(STOPS.len() - 2);
    let f = s - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |x: f64, y: f64| (x + f * (y - x)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Width and height from the IHDR chunk of a PNG file.
    fn png_size(bytes: &[u8]) -> (u32, u32) {
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG signature");
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
        (be(16), be(20))
    }

    #[test]
    fn a_delta_sweep_is_a_png_of_the_sweep_size() {
        let dir = std::env::temp_dir().join(format!("crack-plot-sweep-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let png = dir.join("sweep.png");
        let run = |delta, ritz, its, t| SweepPoint {
            delta,
            ritz_vectors: ritz,
            total_iterations: its,
            time_s: t,
        };
        // Unsorted, with a missing time and a δ the log axis cannot show.
        let runs = [
            run(1e-4, 49.0, 2925.0, 10.0),
            run(1e-12, 14.0, 8585.0, 20.35),
            run(1e-7, 26.0, 3369.0, f64::NAN),
            run(0.0, 1.0, 1.0, 1.0),
        ];
        delta_sweep(&runs, Some((13308.0, 29.4)), "PCG", &png, "PA: δ sweep").unwrap();
        assert_eq!(png_size(&std::fs::read(&png).unwrap()), SWEEP_SIZE);
        // No run and no reference still draws the empty axes.
        delta_sweep(&[], None, "PCG", &png, "empty").unwrap();
        assert_eq!(png_size(&std::fs::read(&png).unwrap()), SWEEP_SIZE);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
