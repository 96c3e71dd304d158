//! PNG figures of runs: force–displacement curves, per-system solver statistics, residual
//! histories and crack pictures, drawn with `plotters` and no system font.
//!
//! - [`force_displacement`]: force against imposed displacement, several runs (paper
//!   Figs 3 and 5).
//! - [`per_system`]: one value per linear system, e.g. the iterations of several solvers over
//!   a breaking sequence (Figs 6, 7 and 9).
//! - [`xy_log`]: any curves, each axis linear or logarithmic (residual histories, sweeps of
//!   the recycling parameters).
//! - [`crack_picture`]: the broken bonds of a result file (Figs 4 and 10). In 2D the broken
//!   facets over the intact lattice; in 3D the broken facets' polygons ([`crate::facets`])
//!   filled in an isometric [`View`], drawn back to front (painter's algorithm) inside the
//!   box outline and coloured by the step at which they broke, with a colour bar.
//! - [`crack_pictures`]: what `crack plot` draws of its first file: `crack.png` and, in 3D,
//!   `crack-cut-z.png` and `crack-cut-x.png`, the traces of the broken facets in the
//!   planes z = const and x = const through the median of the broken facets' centroids
//!   along that axis, coloured the same way.
//! - [`delta_sweep`]: Ritz vectors kept, total iterations and time against the Ritz
//!   threshold δ, with PCG's as a reference (Figs 8 and 10).
//! - [`ensemble_figures`]: what `crack plot --ensemble` draws ([`ensemble`]): the band of
//!   the seeds' force–displacement curves and the Weibull plot of their peak forces.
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

use plotters::chart::{ChartContext, MeshStyle};
use plotters::coord::CoordTranslate;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::facets::{Facets, facets_of};
use crate::results::{ResultsError, read_results};

pub mod ensemble;
pub mod size_effect;

pub use ensemble::ensemble_figures;
pub use size_effect::size_effect_plot;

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
    /// The output directory cannot be created ([`crack_pictures`]).
    #[error("cannot create {}: {source}", path.display())]
    Io {
        /// The directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The result file cannot be read ([`crack_picture`]).
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// There is nothing to draw, e.g. an ensemble without a finished seed.
    #[error("{}: {reason}", path.display())]
    Empty {
        /// The file read.
        path: PathBuf,
        /// What is missing.
        reason: String,
    },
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

/// The text and grid styles of every figure's axes.
fn house_style<'m, 'a, 'b, X, Y, DB>(
    mesh: &'m mut MeshStyle<'a, 'b, X, Y, DB>,
) -> &'m mut MeshStyle<'a, 'b, X, Y, DB>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    DB: DrawingBackend,
{
    mesh.label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
}

/// Draws the legend of `chart`'s labelled series in a framed box at `position`.
fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    err: &dyn Fn(&dyn std::fmt::Display) -> PlotError,
) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .draw()
        .map_err(|e| err(&e))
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
    house_style(
        chart
            .configure_mesh()
            .x_desc(labels.x_label)
            .y_desc(labels.y_label)
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v)),
    )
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
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, &err)?;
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
        house_style(
            chart
                .configure_mesh()
                .x_desc("Ritz threshold δ")
                .y_desc(y_label)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v)),
        )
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
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight, &err)?;
    }
    root.present().map_err(|e| err(&e))
}

/// Size of the 3D crack pictures ([`crack_pictures`]), in pixels.
pub const CRACK_3D_SIZE: (u32, u32) = (1100, 900);

/// The files [`crack_pictures`] writes for a 3D result file, besides `crack.png`: the cuts
/// across z and across x, each through the median of the broken facets along its axis.
pub const CUT_FILES: [(&str, usize); 2] = [("crack-cut-z.png", 2), ("crack-cut-x.png", 0)];

/// Draws the crack pictures of the result file `result` into `out_dir` (created if missing)
/// and returns the files written:
///
/// - `crack.png`, see [`crack_picture`];
/// - 3D only, `crack-cut-z.png` and `crack-cut-x.png`: the plane z = the median of the
///   broken facets' centroids along z (resp. x; the middle of the box without broken
///   facets), with the trace of every broken facet that crosses it (a segment, or the
///   whole facet when it lies in the plane), coloured by break step as in `crack.png`, and
///   the box's section.
///
/// # Errors
///
/// [`PlotError::Io`] if `out_dir` cannot be created, [`PlotError::Results`] if the file
/// cannot be read, [`PlotError::Draw`] if a PNG cannot be written.
///
/// # Example
///
/// ```no_run
/// let files = crack_driver::plot::crack_pictures("run.h5".as_ref(), "run-plots".as_ref())?;
/// for f in files {
///     println!("{}", f.display());
/// }
/// # Ok::<(), crack_driver::plot::PlotError>(())
/// ```
pub fn crack_pictures(result: &Path, out_dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(out_dir).map_err(|source| PlotError::Io {
        path: out_dir.to_owned(),
        source,
    })?;
    let crack = Crack::read(result)?;
    let mut files = vec![out_dir.join("crack.png")];
    crack.draw(&files[0])?;
    if crack.meta.dim == 3 {
        for (name, axis) in CUT_FILES {
            let png = out_dir.join(name);
            crack.draw_cut(&png, axis)?;
            files.push(png);
        }
    }
    Ok(files)
}

/// Draws the crack of the result file `result` to `png`.
///
/// - 2D: the intact bonds as thin light grey lines between the nuclei and the broken bonds'
///   facets as thick black segments, in the lattice's own aspect ratio: the picture of paper
///   Fig. 4. The image is 1000 pixels wide (wider for elongated lattices, up to 1600).
/// - 3D: the broken facets as filled polygons (see [`crate::facets`]) in the isometric
///   [`View`], drawn back to front (painter's algorithm), coloured by the step at which they
///   broke (colour bar on the right; grey when the file does not tell), inside the box
///   outline (hidden edges light grey): the picture of Fig. 10. The image is
///   [`CRACK_3D_SIZE`].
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
    Crack::read(result)?.draw(png)
}

/// An orthographic view direction: the unit vectors of the screen's right and up
/// directions and the one pointing toward the viewer, a right-handed orthonormal basis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Screen x.
    pub right: [f64; 3],
    /// Screen y.
    pub up: [f64; 3],
    /// Toward the viewer: the depth axis.
    pub toward: [f64; 3],
}

impl View {
    /// The isometric view from the (+x, −y, +z) side: unit steps along the three axes project
    /// to segments of equal length √(2/3), and +x, −y and +z to directions 120° apart: z up,
    /// x to the lower right, y to the upper right.
    pub fn isometric() -> Self {
        let (a, b, c) = (1.0 / 3f64.sqrt(), 1.0 / 2f64.sqrt(), 1.0 / 6f64.sqrt());
        Self {
            right: [b, b, 0.0],
            up: [-c, c, 2.0 * c],
            toward: [a, -a, a],
        }
    }

    /// `[screen x, screen y, depth]` of `p`; a larger depth is nearer the viewer.
    ///
    /// # Example
    ///
    /// ```
    /// use crack_driver::plot::View;
    /// let v = View::isometric();
    /// let [x, y, depth] = v.project([0.0, 0.0, 1.0]);
    /// assert!(x.abs() < 1e-15 && (y - (2.0f64 / 3.0).sqrt()).abs() < 1e-15);
    /// assert!(depth > 0.0);
    /// ```
    pub fn project(&self, p: [f64; 3]) -> [f64; 3] {
        let dot = |a: [f64; 3]| a[0] * p[0] + a[1] * p[1] + a[2] * p[2];
        [dot(self.right), dot(self.up), dot(self.toward)]
    }
}

/// A drawing area of a PNG file, in pixels.
type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// A polygon projected to the screen.
type Screen = Vec<(f64, f64)>;

/// What the crack pictures of one result file need.
struct Crack {
    meta: crate::results::RunMeta,
    mesh: crate::results::MeshData,
    steps: usize,
    /// Broken bonds, ascending.
    broken: Vec<usize>,
    /// Break step of every bond (−1: unknown or intact).
    break_step: Vec<i64>,
    facets: Facets,
    /// The box: `lo`, `lo + size`.
    lo: [f64; 3],
    size: [f64; 3],
}

impl Crack {
    fn read(result: &Path) -> Result<Self, PlotError> {
        ensure_font()?;
        let (meta, mesh, steps, final_state) = read_results(result)?;
        let nb = mesh.bonds.len();
        let broken: Vec<usize> = (0..nb)
            .filter(|&b| final_state.broken.get(b).is_some_and(|&x| x != 0))
            .collect();
        let facets = facets_of(&meta, &mesh, &broken);
        let break_step = crate::vtk::break_steps(&steps, nb);
        let (lo, size) = match facets.extent {
            Some(e) => ([0.0; 3], e),
            None => {
                // No configured box: the bounding box of the nuclei and the facets.
                let points = mesh
                    .nuclei
                    .iter()
                    .chain(facets.iter().flat_map(|(_, p)| p.iter()));
                let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
                for p in points {
                    for d in 0..3 {
                        lo[d] = lo[d].min(p[d]);
                        hi[d] = hi[d].max(p[d]);
                    }
                }
                let size = std::array::from_fn(|d| (hi[d] - lo[d]).max(0.0));
                (lo.map(|x| if x.is_finite() { x } else { 0.0 }), size)
            }
        };
        Ok(Self {
            meta,
            mesh,
            steps: steps.len(),
            broken,
            break_step,
            facets,
            lo,
            size,
        })
    }

    fn title(&self) -> String {
        format!(
            "{} ({}D): {} steps, {} broken bonds",
            self.meta.problem.to_uppercase(),
            self.meta.dim,
            self.steps,
            self.broken.len(),
        )
    }

    fn draw(&self, png: &Path) -> Result<(), PlotError> {
        if self.meta.dim == 3 {
            self.draw_3d(png)
        } else {
            self.draw_2d(png)
        }
    }

    /// The colour of bond `b`'s break step.
    fn colour(&self, b: usize) -> RGBColor {
        step_colour(self.break_step[b], self.steps)
    }

    fn draw_2d(&self, png: &Path) -> Result<(), PlotError> {
        let err = draw_err(png);
        let mesh = &self.mesh;
        let bbox = |i: usize| axis_range(mesh.nuclei.iter().map(|p| p[i]), false);
        let (xr, yr) = (bbox(0), bbox(1));
        let aspect = (yr.end - yr.start) / (xr.end - xr.start);
        let plot_w: f64 = if aspect < 0.5 { 1500.0 } else { 900.0 };
        let plot_h = (plot_w * aspect).clamp(150.0, 900.0);
        let size = ((plot_w + 100.0) as u32, (plot_h + 120.0) as u32);

        let root = BitMapBackend::new(png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(self.title(), ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(xr, yr)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x")
            .y_desc("y")
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| err(&e))?;
        let grey = RGBColor(200, 200, 200).stroke_width(1);
        let broken = |b: usize| self.broken.binary_search(&b).is_ok();
        let intact = mesh
            .bonds
            .iter()
            .enumerate()
            .filter(|(b, _)| !broken(*b))
            .map(|(_, &[i, j])| {
                let (p, q) = (mesh.nuclei[i as usize], mesh.nuclei[j as usize]);
                PathElement::new(vec![(p[0], p[1]), (q[0], q[1])], grey)
            });
        chart.draw_series(intact).map_err(|e| err(&e))?;
        let dark = BLACK.stroke_width(3);
        let facets = self.facets.iter().map(|(_, s)| {
            PathElement::new(s.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(), dark)
        });
        chart.draw_series(facets).map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))
    }

    fn draw_3d(&self, png: &Path) -> Result<(), PlotError> {
        let err = draw_err(png);
        let view = View::isometric();
        let proj = |p: [f64; 3]| view.project(p);
        let corner = |k: usize| -> [f64; 3] {
            std::array::from_fn(|d| self.lo[d] + if k >> d & 1 == 1 { self.size[d] } else { 0.0 })
        };
        let corners: Vec<[f64; 3]> = (0..8).map(|k| proj(corner(k))).collect();
        let (root, bar) = self.canvas(
            png,
            CRACK_3D_SIZE,
            &format!("{}; isometric view", self.title()),
        )?;
        let (xr, yr) = equal_aspect(&corners, root.dim_in_pixel(), 50.0);
        let mut chart = ChartBuilder::on(&root)
            .margin(25)
            .build_cartesian_2d(xr, yr)
            .map_err(|e| err(&e))?;

        // Box edges: those at the corner farthest from the viewer are hidden by the box.
        let far = (0..8)
            .min_by(|&a, &b| corners[a][2].total_cmp(&corners[b][2]))
            .unwrap_or(0);
        let edges: Vec<(usize, usize)> = (0..8)
            .flat_map(|a| (0..3).map(move |d| (a, a | 1 << d)))
            .filter(|&(a, b)| a != b)
            .collect();
        let edge = |(a, b): (usize, usize), style: ShapeStyle| {
            PathElement::new(
                vec![
                    (corners[a][0], corners[a][1]),
                    (corners[b][0], corners[b][1]),
                ],
                style,
            )
        };
        let hidden = |&(a, b): &(usize, usize)| a == far || b == far;
        let back = RGBColor(190, 190, 190).stroke_width(1);
        chart
            .draw_series(edges.iter().filter(|e| hidden(e)).map(|&e| edge(e, back)))
            .map_err(|e| err(&e))?;

        // (depth of the centroid, bond, projected vertices)
        let mut order: Vec<(f64, usize, Screen)> = self
            .facets
            .iter()
            .map(|(b, polygon)| {
                let (_, c) = crate::facets::area_centroid(polygon);
                let points = polygon.iter().map(|&p| {
                    let q = proj(p);
                    (q[0], q[1])
                });
                (proj(c)[2], b, points.collect())
            })
            .collect();
        // Painter's algorithm: far facets first, near ones drawn over them.
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, b, points) in &order {
            let fill = self.colour(*b);
            let mut outline = points.clone();
            outline.extend(points.first().copied());
            chart
                .draw_series([Polygon::new(points.clone(), fill.filled())])
                .map_err(|e| err(&e))?;
            chart
                .draw_series([PathElement::new(outline, darker(fill).stroke_width(1))])
                .map_err(|e| err(&e))?;
        }
        let front = BLACK.stroke_width(2);
        chart
            .draw_series(edges.iter().filter(|e| !hidden(e)).map(|&e| edge(e, front)))
            .map_err(|e| err(&e))?;
        // Each axis is named beside the lowest (then leftmost) of its silhouette edges.
        let centre = proj(std::array::from_fn(|d| self.lo[d] + 0.5 * self.size[d]));
        let names = (0..3).map(|d| {
            let label = (0..8)
                .filter(|&a| a >> d & 1 == 0)
                .map(|a| {
                    let (p, q) = (corners[a], corners[a | 1 << d]);
                    let mid = [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1])];
                    let off = [mid[0] - centre[0], mid[1] - centre[1]];
                    let score = off[0].hypot(off[1]) * (1.0 + 1e-9) - 1e-6 * mid[1] - 1e-9 * mid[0];
                    (
                        score,
                        [centre[0] + 1.15 * off[0], centre[1] + 1.15 * off[1]],
                    )
                })
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .map_or((0.0, 0.0), |(_, m)| (m[0], m[1]));
            Text::new(["x", "y", "z"][d], label, ("sans-serif", 22).into_font())
        });
        chart.draw_series(names).map_err(|e| err(&e))?;
        self.colour_bar(&bar, png)?;
        root.present().map_err(|e| err(&e))
    }

    /// The cut picture in the plane `x[axis] = ` [`cut_position`] of the broken facets.
    fn draw_cut(&self, png: &Path, axis: usize) -> Result<(), PlotError> {
        let err = draw_err(png);
        let centroids = self
            .facets
            .iter()
            .map(|(_, polygon)| crate::facets::area_centroid(polygon).1[axis]);
        let at = cut_position(centroids, self.lo[axis] + 0.5 * self.size[axis]);
        let (u, v) = match axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let tol = 1e-12 * self.size.iter().fold(0.0f64, |m, &s| m.max(s));
        let traces: Vec<(usize, Trace)> = self
            .facets
            .iter()
            .filter_map(|(b, polygon)| cut_trace(polygon, axis, at, tol).map(|t| (b, t)))
            .collect();
        let names = ["x", "y", "z"];
        let title = format!(
            "{}; cut {} = {}: {} facets",
            self.title(),
            names[axis],
            tick(at),
            traces.len()
        );
        let (root, bar) = self.canvas(png, CRACK_3D_SIZE, &title)?;
        let (w, h) = root.dim_in_pixel();
        let (su, sv) = (
            self.size[u].max(f64::MIN_POSITIVE),
            self.size[v].max(f64::MIN_POSITIVE),
        );
        // Equal scales on both axes: pad the shorter side of the plot.
        let (pw, ph) = ((w as f64 - 110.0).max(1.0), (h as f64 - 90.0).max(1.0));
        let scale = (pw / (1.06 * su)).min(ph / (1.06 * sv));
        let (hu, hv) = (0.5 * pw / scale, 0.5 * ph / scale);
        let (cu, cv) = (self.lo[u] + 0.5 * su, self.lo[v] + 0.5 * sv);
        let mut chart = ChartBuilder::on(&root)
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((cu - hu)..(cu + hu), (cv - hv)..(cv + hv))
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(names[u])
            .y_desc(names[v])
            .x_label_formatter(&|x| tick(*x))
            .y_label_formatter(&|x| tick(*x))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(|e| err(&e))?;
        let (u0, v0) = (self.lo[u], self.lo[v]);
        chart
            .draw_series([Rectangle::new(
                [(u0, v0), (u0 + su, v0 + sv)],
                BLACK.stroke_width(2),
            )])
            .map_err(|e| err(&e))?;
        let flat = |p: &[f64; 3]| (p[u], p[v]);
        for (b, trace) in &traces {
            let colour = self.colour(*b);
            match trace {
                Trace::Segment(p, q) => chart.draw_series([PathElement::new(
                    vec![flat(p), flat(q)],
                    colour.stroke_width(3),
                )]),
                Trace::InPlane(polygon) => chart.draw_series([Polygon::new(
                    polygon.iter().map(flat).collect::<Vec<_>>(),
                    colour.filled(),
                )]),
            }
            .map_err(|e| err(&e))?;
        }
        self.colour_bar(&bar, png)?;
        root.present().map_err(|e| err(&e))
    }

    /// A white image of `size` with `title`, split into the picture and a colour-bar strip.
    fn canvas<'a>(
        &self,
        png: &'a Path,
        size: (u32, u32),
        title: &str,
    ) -> Result<(Area<'a>, Area<'a>), PlotError> {
        let err = draw_err(png);
        let root = BitMapBackend::new(png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| err(&e))?;
        Ok(root.split_horizontally(size.0 - 140))
    }

    /// The break-step colour bar: steps 1 (bottom) to S (top).
    fn colour_bar(&self, area: &Area<'_>, png: &Path) -> Result<(), PlotError> {
        let err = draw_err(png);
        let top = self.steps.max(1) as f64;
        let mut chart = ChartBuilder::on(area)
            .margin_top(60)
            .margin_bottom(60)
            .margin_right(10)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..1.0, 0.5..top + 0.5)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc("break step")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .y_labels(10)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(|e| err(&e))?;
        const BANDS: usize = 200;
        let band = top / BANDS as f64;
        let bands = (0..BANDS).map(|k| {
            let y0 = 0.5 + k as f64 * band;
            let step = (y0 + 0.5 * band).round() as i64;
            Rectangle::new(
                [(0.0, y0), (1.0, y0 + band)],
                step_colour(step, self.steps).filled(),
            )
        });
        chart.draw_series(bands).map_err(|e| err(&e))?;
        Ok(())
    }
}

/// Where a cut plane is placed along its axis: the median of the broken facets'
/// centroids there (the plane through the densest part of a crack across that axis, which
/// the middle of the box misses when the crack forms off-centre), or `middle` without
/// broken facets.
fn cut_position(centroids: impl Iterator<Item = f64>, middle: f64) -> f64 {
    let mut at: Vec<f64> = centroids.filter(|c| c.is_finite()).collect();
    if at.is_empty() {
        return middle;
    }
    at.sort_by(f64::total_cmp);
    let k = at.len() / 2;
    if at.len() % 2 == 1 {
        at[k]
    } else {
        0.5 * (at[k - 1] + at[k])
    }
}

/// Where a facet meets a cut plane.
#[derive(Debug, Clone, PartialEq)]
enum Trace {
    /// A facet crossing the plane: the segment it leaves in it.
    Segment([f64; 3], [f64; 3]),
    /// A facet lying in the plane: all of it.
    InPlane(Vec<[f64; 3]>),
}

/// The trace of the convex polygon `polygon` in the plane `x[axis] = at`, with `tol` the
/// distance under which a vertex is on the plane; `None` when it misses the plane or only
/// touches it at a point.
fn cut_trace(polygon: &[[f64; 3]], axis: usize, at: f64, tol: f64) -> Option<Trace> {
    let side: Vec<f64> = polygon.iter().map(|p| p[axis] - at).collect();
    if side.iter().all(|s| s.abs() <= tol) {
        return (polygon.len() >= 3).then(|| Trace::InPlane(polygon.to_vec()));
    }
    let mut points: Vec<[f64; 3]> = Vec::new();
    for k in 0..polygon.len() {
        let l = (k + 1) % polygon.len();
        let (p, q, sp, sq) = (polygon[k], polygon[l], side[k], side[l]);
        if sp.abs() <= tol {
            points.push(p);
        } else if sq.abs() > tol && (sp < 0.0) != (sq < 0.0) {
            let t = sp / (sp - sq);
            let mut x: [f64; 3] = std::array::from_fn(|d| p[d] + t * (q[d] - p[d]));
            x[axis] = at;
            points.push(x);
        }
    }
    // The two points farthest apart: a convex polygon crosses a plane in one segment.
    let d2 = |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>();
    let mut best: Option<(f64, usize, usize)> = None;
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            let d = d2(&points[i], &points[j]);
            if best.is_none_or(|(m, _, _)| d > m) {
                best = Some((d, i, j));
            }
        }
    }
    match best {
        Some((d, i, j)) if d.sqrt() > tol => Some(Trace::Segment(points[i], points[j])),
        _ => None,
    }
}

/// The screen ranges covering the projected `points` (`[x, y, _]`) with a 4 % border,
/// widened so that both axes have the same scale on an `area` of pixels less `margin`.
fn equal_aspect(points: &[[f64; 3]], area: (u32, u32), margin: f64) -> (Range<f64>, Range<f64>) {
    let bound = |k: usize| {
        points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p[k]), b.max(p[k]))
            })
    };
    let ((x0, x1), (y0, y1)) = (bound(0), bound(1));
    let (w, h) = (
        (area.0 as f64 - margin).max(1.0),
        (area.1 as f64 - margin).max(1.0),
    );
    let (dx, dy) = ((x1 - x0).max(1e-300), (y1 - y0).max(1e-300));
    let scale = (w / (1.08 * dx)).min(h / (1.08 * dy));
    let (hx, hy) = (0.5 * w / scale, 0.5 * h / scale);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    ((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))
}

/// The colour of break step `step` of a run of `steps` steps: the colour map from step 1
/// (dark blue) to `steps` (yellow), grey for an unknown step (`< 1`).
fn step_colour(step: i64, steps: usize) -> RGBColor {
    if step < 1 {
        return RGBColor(150, 150, 150);
    }
    let t = if steps > 1 {
        (step - 1) as f64 / (steps - 1) as f64
    } else {
        0.5
    };
    colour_map(t)
}

/// `c` darkened, for facet outlines.
fn darker(c: RGBColor) -> RGBColor {
    let f = |x: u8| (f64::from(x) * 0.6).round() as u8;
    RGBColor(f(c.0), f(c.1), f(c.2))
}

/// A perceptually ordered blue–green–yellow map (close to viridis), `t` in `[0, 1]`.
fn colour_map(t: f64) -> RGBColor {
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
    fn isometric_projection_of_known_points() {
        let v = View::isometric();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-14;
        // An orthonormal, right-handed basis.
        let dot = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| a[k] * b[k]).sum::<f64>();
        for (a, b) in [(v.right, v.up), (v.up, v.toward), (v.toward, v.right)] {
            assert!(close(dot(a, a), 1.0) && close(dot(a, b), 0.0));
        }
        let r = v.right;
        let cross_ru = [
            r[1] * v.up[2] - r[2] * v.up[1],
            r[2] * v.up[0] - r[0] * v.up[2],
            r[0] * v.up[1] - r[1] * v.up[0],
        ];
        assert!((0..3).all(|k| close(cross_ru[k], v.toward[k])));
        // +x, −y, +z (toward the viewer): length √(2/3) on screen, 120° apart, z straight up.
        let axes = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]].map(|e| v.project(e));
        for a in &axes {
            assert!(close(a[0].hypot(a[1]), (2.0f64 / 3.0).sqrt()), "{a:?}");
        }
        for (i, j) in [(0, 1), (1, 2), (2, 0)] {
            let c = (axes[i][0] * axes[j][0] + axes[i][1] * axes[j][1]) / (2.0 / 3.0);
            assert!(close(c, -0.5), "axes {i}, {j}: cos {c}");
        }
        assert!(close(axes[2][0], 0.0) && axes[2][1] > 0.0);
        assert!(axes[0][0] > 0.0 && axes[0][1] < 0.0, "x to the lower right");
        assert!(axes[1][0] < 0.0 && axes[1][1] < 0.0, "y to the upper right");
        // The viewing direction collapses to a point, at depth 1 per unit toward the viewer.
        let p = v.project([1.0, -1.0, 1.0]);
        assert!(close(p[0], 0.0) && close(p[1], 0.0) && close(p[2], 3f64.sqrt()));
        // The corner (1, 0, 1) is in front of the corner (0, 1, 0).
        assert!(v.project([1.0, 0.0, 1.0])[2] > v.project([0.0, 1.0, 0.0])[2]);
        // Linear: the projection of a sum is the sum of the projections.
        let (a, b) = ([0.3, -2.0, 5.0], [1.5, 0.25, -1.0]);
        let (pa, pb, pab) = (v.project(a), v.project(b), v.project([1.8, -1.75, 4.0]));
        assert!((0..3).all(|k| (pa[k] + pb[k] - pab[k]).abs() < 1e-12));
    }

    #[test]
    fn a_cut_goes_through_the_median_of_the_broken_facets() {
        assert_eq!(
            cut_position([3.0, 1.0, 2.0, 9.0, 8.5].into_iter(), 5.0),
            3.0
        );
        assert_eq!(
            cut_position([4.0, 1.0, f64::NAN, 2.0, 3.0].into_iter(), 5.0),
            2.5
        );
        assert_eq!(cut_position(std::iter::empty(), 5.0), 5.0);
    }

    #[test]
    fn cut_traces_of_known_polygons() {
        // The unit square in the plane x = 0.5, spanning y and z in [0, 1].
        let square = [
            [0.5, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, 1.0, 1.0],
            [0.5, 0.0, 1.0],
        ];
        let tol = 1e-12;
        let seg = |t: Option<Trace>| match t {
            Some(Trace::Segment(p, q)) => {
                let (mut p, mut q) = (p, q);
                if p > q {
                    std::mem::swap(&mut p, &mut q);
                }
                (p, q)
            }
            other => panic!("expected a segment, got {other:?}"),
        };
        assert_eq!(
            seg(cut_trace(&square, 2, 0.25, tol)),
            ([0.5, 0.0, 0.25], [0.5, 1.0, 0.25])
        );
        assert_eq!(
            seg(cut_trace(&square, 1, 0.75, tol)),
            ([0.5, 0.75, 0.0], [0.5, 0.75, 1.0])
        );
        // Along an edge: the trace runs through its two vertices.
        assert_eq!(
            seg(cut_trace(&square, 2, 1.0, tol)),
            ([0.5, 0.0, 1.0], [0.5, 1.0, 1.0])
        );
        assert_eq!(cut_trace(&square, 2, 1.5, tol), None);
        assert_eq!(
            cut_trace(&square, 0, 0.5, tol),
            Some(Trace::InPlane(square.to_vec()))
        );
        assert_eq!(cut_trace(&square, 0, 0.6, tol), None);
        // A triangle touching the plane at one vertex only leaves no trace.
        let tri = [[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]];
        assert_eq!(cut_trace(&tri, 2, 0.0, tol), None);
        let (p, q) = seg(cut_trace(&tri, 2, 0.5, tol));
        assert!(
            (p[0] - 0.0).abs() < 1e-15 && (p[1] - 0.5).abs() < 1e-15,
            "{p:?}"
        );
        assert!(
            (q[0] - 0.5).abs() < 1e-15 && (q[1] - 0.0).abs() < 1e-15,
            "{q:?}"
        );
    }

    #[test]
    fn step_colours_run_from_the_map_start_to_its_end() {
        assert_eq!(step_colour(1, 10), colour_map(0.0));
        assert_eq!(step_colour(10, 10), colour_map(1.0));
        assert_eq!(step_colour(-1, 10), RGBColor(150, 150, 150));
        assert_eq!(colour_map(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour_map(1.0), RGBColor(253, 231, 37));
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
