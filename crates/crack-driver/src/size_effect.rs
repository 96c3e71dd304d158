//! The size effect (`crack size-effect`): geometrically similar specimens of several
//! depths, an ensemble of seeds at each ([`crate::ensemble`]), and Bažant's size-effect
//! law fitted to their nominal strengths.
//!
//! The specimens are the configuration resized: a depth `D` (in cells, along the last
//! axis: y in 2D, z in 3D) scales every axis by `D / cells[last]`
//! ([`RunConfig::scale_cells`]), so points, selectors, notches and the shape scale with
//! the specimen while the lattice spacing `h`, the material's length scale, does not.
//! The nominal strength of a seed is `σ_N = P_max / (b D h)`, with `P_max` its peak
//! force and `b` the thickness (2D: `material.thickness`; 3D: the extent along y).
//!
//! Bažant's law (Bažant 1984; Bažant & Planas, *Fracture and Size Effect in Concrete*,
//! 1998, §1.4) is `σ_N = B f_t / √(1 + D/D₀)`: strength theory (σ_N constant) for
//! `D ≪ D₀`, linear elastic fracture mechanics (σ_N ∝ D^(−1/2)) for `D ≫ D₀`. It is
//! fitted by Bažant's linear regression: `Y = 1/σ_N² = A + C·D` by least squares over
//! every seed, then `B f_t = 1/√A` and `D₀ = A/C` ([`bazant_fit`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, RunConfig};
use crate::ensemble::{EnsembleOptions, SeedFailure, SeedRange, Stats};
use crate::error::DriverError;
use crate::run::RunOptions;

/// The summary file in the study's directory.
pub const SUMMARY_FILE: &str = "size-effect.json";

/// The Markdown report in the study's directory ([`SizeEffectSummary::markdown`]).
pub const REPORT_FILE: &str = "size-effect.md";

/// What to run: one ensemble per depth.
#[derive(Debug, Clone)]
pub struct SizeEffectOptions {
    /// Depths in cells, each a size of the configuration ([`specimen`]).
    pub depths: Vec<u32>,
    pub seeds: SeedRange,
    /// Seeds run at once.
    pub jobs: usize,
    /// The study's directory: one ensemble directory `depth-NNNN` per depth and the
    /// summary.
    pub dir: PathBuf,
    /// The options of every run.
    pub run: RunOptions,
}

/// The seeds of one depth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DepthRow {
    /// Depth `D·h` (length units).
    pub depth: f64,
    /// The cells of the specimen.
    pub cells: Vec<u32>,
    /// Its ensemble's directory, relative to the study's.
    pub dir: String,
    /// The seeds that finished and their nominal strengths, in seed order.
    pub seeds: Vec<u64>,
    pub nominal_strength: Vec<f64>,
    /// Statistics of `nominal_strength`.
    pub stats: Stats,
    /// The seeds that did not finish.
    pub failed: Vec<SeedFailure>,
    /// The wall times of its seeds' runs, summed (a skipped seed keeps the time of the
    /// run that finished it).
    pub wall_s: f64,
}

/// Bažant's law fitted to `(D, σ_N)` points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BazantFit {
    /// `B f_t`, the strength of small specimens.
    pub strength: f64,
    /// `D₀`, the transitional size.
    pub d0: f64,
    /// The coefficient of determination of the regression line `1/σ_N² = A + C·D`.
    pub r2: f64,
}

impl BazantFit {
    /// `σ_N` at depth `d` by the fitted law.
    pub fn nominal_strength(&self, d: f64) -> f64 {
        self.strength / (1.0 + d / self.d0).sqrt()
    }
}

/// What a study did: `DIR/size-effect.json`, and `crack size-effect --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SizeEffectSummary {
    pub problem: String,
    pub solver: String,
    /// The range, as `A..=B`.
    pub seeds: String,
    /// `b` of `σ_N = P_max / (b D)`.
    pub thickness: f64,
    /// One row per depth, in increasing depth.
    pub rows: Vec<DepthRow>,
    /// The fitted law; `None` when the strengths show no size effect that the law can
    /// describe (see [`bazant_fit`]).
    pub fit: Option<BazantFit>,
    /// Wall time of the study.
    pub wall_s: f64,
}

/// Fits Bažant's law to `points` `(D, σ_N)` (see the [module documentation](self)).
///
/// `None` with fewer than two distinct depths, a point that is not positive and finite,
/// or a regression line `1/σ_N² = A + C·D` with `A ≤ 0` or `C ≤ 0` (strengths that do
/// not fall with size, or fall faster than LEFM allows).
///
/// ```
/// use crack_driver::size_effect::bazant_fit;
/// let law = |d: f64| 2.0 / (1.0 + d / 10.0).sqrt();
/// let points: Vec<(f64, f64)> = [5.0, 10.0, 20.0, 40.0].iter().map(|&d| (d, law(d))).collect();
/// let fit = bazant_fit(&points).unwrap();
/// assert!((fit.strength - 2.0).abs() < 1e-12 && (fit.d0 - 10.0).abs() < 1e-10);
/// ```
pub fn bazant_fit(points: &[(f64, f64)]) -> Option<BazantFit> {
    let ok = |&(d, s): &(f64, f64)| d.is_finite() && s.is_finite() && d > 0.0 && s > 0.0;
    if points.is_empty() || !points.iter().all(ok) {
        return None;
    }
    let xy: Vec<(f64, f64)> = points.iter().map(|&(d, s)| (d, 1.0 / (s * s))).collect();
    let n = xy.len() as f64;
    let mx = xy.iter().map(|p| p.0).sum::<f64>() / n;
    let my = xy.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let syy: f64 = xy.iter().map(|p| (p.1 - my).powi(2)).sum();
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let c = sxy / sxx;
    let a = my - c * mx;
    (a > 0.0 && c > 0.0).then(|| BazantFit {
        strength: 1.0 / a.sqrt(),
        d0: a / c,
        r2: if syy > 0.0 {
            sxy * sxy / (sxx * syy)
        } else {
            1.0
        },
    })
}

/// The depth of `config` in cells: its extent along the last axis.
pub fn depth_cells(config: &RunConfig) -> u32 {
    config.problem.cells[config.problem.dim - 1]
}

/// `config` resized to depth `depth` (cells), every axis by the same ratio.
///
/// # Errors
/// A depth of 0, a depth at which an axis would not hold a whole number of cells, or a
/// configuration that cannot be resized ([`RunConfig::scale_cells`]).
pub fn specimen(config: &RunConfig, depth: u32) -> Result<RunConfig, ConfigError> {
    let reference = depth_cells(config);
    let cells: Vec<u32> = config.problem.cells.clone();
    let mut scaled = Vec::with_capacity(cells.len());
    for (axis, &c) in cells.iter().enumerate() {
        let n = u64::from(c) * u64::from(depth);
        if depth == 0 || !n.is_multiple_of(u64::from(reference)) {
            return Err(ConfigError::Invalid(format!(
                "depth {depth}: axis {axis} would hold {c} × {depth}/{reference} cells, not a \
                 positive whole number (depths must be multiples of {})",
                reference / gcd(reference, c)
            )));
        }
        scaled.push(
            u32::try_from(n / u64::from(reference)).map_err(|_| {
                ConfigError::Invalid(format!("depth {depth}: axis {axis} too large"))
            })?,
        );
    }
    let mut out = config.clone();
    out.scale_cells(&scaled)?;
    Ok(out)
}

fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// `b` of the nominal strength: the thickness in 2D, the extent along y in 3D.
fn thickness(config: &RunConfig) -> f64 {
    if config.problem.dim == 2 {
        config.material.thickness
    } else {
        f64::from(config.problem.cells[1]) * config.problem.h
    }
}

/// The ensemble directory of a depth, in the study's directory.
pub fn depth_dir(depth: u32) -> String {
    format!("depth-{depth:04}")
}

/// Runs the ensemble of every depth of `options` on `config` resized, fits the law and
/// writes the summary ([`SUMMARY_FILE`], [`REPORT_FILE`]). Each ensemble skips its finished seeds and
/// resumes killed ones, so a study run again continues where it stopped. A seed that
/// fails does not stop the others: it is in its row's `failed`.
///
/// # Errors
/// Before any run: no depth, a depth given twice or that does not resize the
/// configuration, and the errors of [`crate::ensemble::run`]'s checks. After: the
/// summary cannot be written.
pub fn run(
    config: &RunConfig,
    options: &SizeEffectOptions,
) -> Result<SizeEffectSummary, DriverError> {
    let wall = Instant::now();
    let mut depths = options.depths.clone();
    depths.sort_unstable();
    depths.dedup();
    if depths.is_empty() || depths.len() != options.depths.len() {
        return Err(DriverError::InvalidOptions(format!(
            "depths {:?}: expected distinct depths, at least one",
            options.depths
        )));
    }
    let specimens = depths
        .iter()
        .map(|&d| specimen(config, d))
        .collect::<Result<Vec<_>, _>>()?;
    let mut rows = Vec::with_capacity(depths.len());
    for (&depth, spec) in depths.iter().zip(&specimens) {
        let dir = depth_dir(depth);
        let ensemble = EnsembleOptions {
            seeds: options.seeds,
            jobs: options.jobs,
            dir: options.dir.join(&dir),
            run: options.run.clone(),
        };
        tracing::info!(depth, cells = ?spec.problem.cells, "size effect: ensemble");
        let summary = crate::ensemble::run(spec, &ensemble)?;
        let d = f64::from(depth) * spec.problem.h;
        let area = thickness(spec) * d;
        let nominal: Vec<f64> = summary.rows.iter().map(|r| r.peak_force / area).collect();
        rows.push(DepthRow {
            depth: d,
            cells: spec.problem.cells.clone(),
            dir,
            seeds: summary.rows.iter().map(|r| r.seed).collect(),
            stats: Stats::of(&nominal),
            nominal_strength: nominal,
            wall_s: summary.rows.iter().map(|r| r.wall_s).sum(),
            failed: summary.failed,
        });
    }
    let points: Vec<(f64, f64)> = rows
        .iter()
        .flat_map(|r| r.nominal_strength.iter().map(|&s| (r.depth, s)))
        .collect();
    let summary = SizeEffectSummary {
        problem: config.problem.name.clone(),
        solver: options.run.solver.name().to_string(),
        seeds: options.seeds.to_string(),
        thickness: thickness(config),
        fit: bazant_fit(&points),
        rows,
        wall_s: wall.elapsed().as_secs_f64(),
    };
    crate::ensemble::write_json(&options.dir.join(SUMMARY_FILE), &summary)?;
    let md = options.dir.join(REPORT_FILE);
    std::fs::write(&md, summary.markdown()).map_err(|source| DriverError::Io {
        what: "cannot write",
        path: md,
        source,
    })?;
    Ok(summary)
}

impl SizeEffectSummary {
    /// The study as Markdown: a table of the nominal strengths per depth beside the
    /// fitted law, and the fit's parameters (`DIR/size-effect.md`).
    pub fn markdown(&self) -> String {
        let mut md = String::from(
            "| D | cells | seeds | mean σ_N | std | CoV | min | max | Bažant's law | runs (s) |\n\
             |---:|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        );
        let num = |v: Option<f64>| v.map_or("–".to_owned(), |v| format!("{v:.4e}"));
        for r in &self.rows {
            let cells: Vec<String> = r.cells.iter().map(u32::to_string).collect();
            let cov = r.stats.mean.zip(r.stats.std).map(|(m, s)| s / m);
            let law = self.fit.map(|f| f.nominal_strength(r.depth));
            md += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |\n",
                r.depth,
                cells.join("×"),
                r.stats.n,
                num(r.stats.mean),
                num(r.stats.std),
                cov.map_or("–".to_owned(), |c| format!("{:.1} %", 100.0 * c)),
                num(r.stats.min),
                num(r.stats.max),
                num(law),
                r.wall_s
            );
        }
        let n: usize = self.rows.iter().map(|r| r.stats.n).sum();
        let failed: usize = self.rows.iter().map(|r| r.failed.len()).sum();
        md += "\n";
        match self.fit {
            Some(f) => {
                let (lo, hi) = (self.rows[0].depth, self.rows[self.rows.len() - 1].depth);
                md += &format!(
                    "Bažant's law σ_N = B f_t / √(1 + D/D₀) fitted over the {n} seeds: \
                     B f_t = {:.4e}, D₀ = {:.3} (r² = {:.3} for 1/σ_N² against D); the \
                     depths span D/D₀ = {:.3} to {:.3}.\n",
                    f.strength,
                    f.d0,
                    f.r2,
                    lo / f.d0,
                    hi / f.d0
                );
            }
            None => {
                md += &format!(
                    "Bažant's law does not fit the {n} seeds' strengths (they do not fall \
                     with the depth, or fall faster than D^(−1/2)).\n"
                );
            }
        }
        let ends = (self.rows.first(), self.rows.last());
        if let (Some(a), Some(b)) = ends
            && let (Some(ma), Some(mb)) = (a.stats.mean, b.stats.mean)
            && b.depth > a.depth
        {
            md += &format!(
                "\nThe log–log slope of the mean σ_N from D = {} to D = {} is {:.3} (strength \
                 theory: 0; LEFM: −0.5).\n",
                a.depth,
                b.depth,
                (mb / ma).ln() / (b.depth / a.depth).ln()
            );
        }
        if failed > 0 {
            md += &format!("\n{failed} seeds did not finish (see size-effect.json).\n");
        }
        md
    }
}

/// The summary of the study in `dir`.
///
/// # Errors
/// The file cannot be read or is not a summary.
pub fn read_summary(dir: &Path) -> Result<SizeEffectSummary, DriverError> {
    let path = dir.join(SUMMARY_FILE);
    let text = std::fs::read_to_string(&path).map_err(|source| DriverError::Io {
        what: "cannot read",
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| DriverError::StoredRun {
        path,
        reason: format!("not a size-effect summary: {e}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_the_law_and_its_asymptotes() {
        let (bft, d0) = (0.031, 17.0);
        let law = |d: f64| bft / (1.0 + d / d0).sqrt();
        let points: Vec<(f64, f64)> = [4.0, 8.0, 16.0, 32.0, 64.0]
            .iter()
            .flat_map(|&d| [0.97, 1.0, 1.03].map(|f| (d, law(d) * f)))
            .collect();
        let fit = bazant_fit(&points).unwrap();
        // A ±3 % scatter, the same at every depth, moves the fit by a few per cent.
        assert!((fit.strength / bft - 1.0).abs() < 0.03, "{fit:?}");
        assert!((fit.d0 / d0 - 1.0).abs() < 0.06, "{fit:?}");
        assert!(fit.r2 > 0.9);
        // Small specimens: strength theory; large ones: LEFM's slope −1/2.
        assert!((fit.nominal_strength(1e-6) / fit.strength - 1.0).abs() < 1e-6);
        let slope = (fit.nominal_strength(2e6) / fit.nominal_strength(1e6)).log2();
        assert!((slope + 0.5).abs() < 1e-4, "{slope}");
    }

    #[test]
    fn strengths_without_a_size_effect_have_no_fit() {
        assert_eq!(bazant_fit(&[(4.0, 1.0), (8.0, 1.0), (16.0, 1.0)]), None);
        // Rising with size.
        assert_eq!(bazant_fit(&[(4.0, 1.0), (8.0, 1.2)]), None);
        // Falling faster than LEFM (σ ∝ 1/D): the intercept is negative.
        assert_eq!(
            bazant_fit(&[(4.0, 0.25), (8.0, 0.125), (16.0, 0.0625)]),
            None
        );
        assert_eq!(bazant_fit(&[(4.0, 1.0), (4.0, 0.9)]), None);
        assert_eq!(bazant_fit(&[(4.0, 1.0), (8.0, f64::NAN)]), None);
        assert_eq!(bazant_fit(&[]), None);
    }

    #[test]
    fn a_depth_resizes_every_axis_by_the_same_ratio() {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../data/configs/size-effect-beam.toml"
        ));
        let mut config = RunConfig::from_file(path).unwrap();
        assert_eq!(depth_cells(&config), 16);
        let big = specimen(&config, 64).unwrap();
        assert_eq!(big.problem.cells, vec![256, 64]);
        match &big.notch[0] {
            crate::config::NotchConfig::Segment(n) => assert_eq!(n.to, vec![128.0, 19.2]),
            other => panic!("{other:?}"),
        }
        assert_eq!(specimen(&config, 6).unwrap().problem.cells, vec![24, 6]);
        assert!(specimen(&config, 0).is_err());
        // 60 × D / 16 cells is whole only for D a multiple of 4.
        config.problem.cells = vec![60, 16];
        assert_eq!(specimen(&config, 8).unwrap().problem.cells, vec![30, 8]);
        let err = specimen(&config, 6).unwrap_err().to_string();
        assert!(
            err.contains("depth 6") && err.contains("multiples of 4"),
            "{err}"
        );
    }
}
