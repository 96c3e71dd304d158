//! Ensembles: one run per lattice seed of a range, and the statistics of their peak
//! forces.
//!
//! A random lattice is one sample of the specimen; its strength is a random variable.
//! [`run`] runs the same problem for every seed `S` of a [`SeedRange`], each exactly as
//! `crack run --seed S` would (the seed is `problem.seed`, and so also that of a
//! `material.strength_disorder` without its own seed), into `DIR/seed-NNNN.h5`
//! ([`seed_file_name`]). Then it writes the table `DIR/ensemble.h5` (one row per seed,
//! [`SeedRow`], layout in `docs/hdf5-layout.md`) and `DIR/ensemble.json` (the
//! [`EnsembleSummary`]: the rows, the failed seeds and the mean, sample standard deviation,
//! minimum and maximum of the peak forces).
//!
//! **Restarts.** A seed whose file exists is not run again from the start: a finished file
//! (a status other than `running`, see [`crate::results`]) is skipped, an interrupted one
//! (`running`, or `stopped: max-steps` below a larger step limit) is resumed as `crack run
//! --resume` does. A file of another configuration or solver is an error of that seed
//! rather than a silent mix. Monotonic runs cannot be resumed, so an interrupted monotonic
//! seed is run again from the start.
//!
//! **Jobs.** Up to [`EnsembleOptions::jobs`] seeds run at once, each on its own thread
//! with [`RunOptions::threads`] worker threads. Every seed's run is independent of the
//! others, and its results of the job count; rows are in seed order.
//!
//! **Failures.** The configuration and the options are checked before any seed runs. A
//! seed that fails later (a solver error, a foreign file) is reported by its number with
//! its error in [`EnsembleSummary::failed`]; the other seeds go on, and the table holds
//! every seed that finished.
//!
//! **Weibull plot.** [`weibull_fit`] gives the points `(ln F_peak, ln(−ln(1 − F_i)))` of
//! the sorted peak forces with the median ranks `F_i = (i − 0.5)/n`, and the least-squares
//! line through them, whose slope is the Weibull modulus.
//!
//! # References
//! W. Weibull, "A statistical distribution function of wide applicability", Journal of
//! Applied Mechanics 18 (1951) 293–297. The median-rank estimate `(i − 0.5)/n` is Hazen's
//! plotting position (A. Hazen, Transactions ASCE 77 (1914) 1539–1669).

mod table;

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

pub use table::{ENSEMBLE_FILE, EnsembleTable, read_table};

use crate::config::{Algorithm, RunConfig};
use crate::error::DriverError;
use crate::results::{FinalState, StepRecord, read_results};
use crate::run::{RunOptions, RunStatus};

/// The JSON summary written beside the table.
pub const SUMMARY_FILE: &str = "ensemble.json";

/// The largest seed: `problem.seed` is a TOML integer.
const MAX_SEED: u64 = i64::MAX as u64;

/// The seeds of an ensemble, `first..=last` (never empty).
///
/// Read from `A..=B` (both included), `A..B` (`B` excluded, as Rust ranges) or a single
/// seed `A`; written as `A..=B`.
///
/// ```
/// use crack_driver::ensemble::SeedRange;
/// let r: SeedRange = "3..=5".parse().unwrap();
/// assert_eq!(r.seeds().collect::<Vec<_>>(), [3, 4, 5]);
/// assert_eq!("3..6".parse::<SeedRange>().unwrap(), r);
/// assert!("5..2".parse::<SeedRange>().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedRange {
    pub first: u64,
    pub last: u64,
}

impl SeedRange {
    /// Every seed, in increasing order.
    pub fn seeds(&self) -> impl Iterator<Item = u64> {
        self.first..=self.last
    }

    /// The number of seeds.
    pub fn len(&self) -> u64 {
        self.last - self.first + 1
    }

    /// Always false: a range holds at least one seed.
    pub fn is_empty(&self) -> bool {
        false
    }
}

impl fmt::Display for SeedRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}..={}", self.first, self.last)
    }
}

impl FromStr for SeedRange {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let s = text.trim();
        let syntax = || {
            format!(
                "--seeds `{text}`: expected A..=B (B included), A..B (B excluded) or one \
                 seed A, with whole numbers from 0 to {MAX_SEED}, e.g. 1..=8"
            )
        };
        let number = |t: &str| -> Result<u64, String> {
            match t.trim().parse::<u64>() {
                Ok(n) if n <= MAX_SEED => Ok(n),
                Ok(n) => Err(format!(
                    "--seeds `{text}`: seed {n} is larger than {MAX_SEED} (problem.seed is a \
                     TOML integer)"
                )),
                Err(_) => Err(syntax()),
            }
        };
        let (first, last) = if let Some((a, b)) = s.split_once("..=") {
            (number(a)?, number(b)?)
        } else if let Some((a, b)) = s.split_once("..") {
            let (a, b) = (number(a)?, number(b)?);
            if a == b {
                return Err(format!(
                    "--seeds `{text}` is empty: {b} is excluded (write {a}..={a} or {a} for \
                     the single seed {a})"
                ));
            }
            if a > b {
                return Err(format!(
                    "--seeds `{text}`: the first seed {a} is greater than the last {b}"
                ));
            }
            (a, b - 1)
        } else {
            let a = number(s)?;
            (a, a)
        };
        if first > last {
            return Err(format!(
                "--seeds `{text}`: the first seed {first} is greater than the last \
                 {last}"
            ));
        }
        Ok(Self { first, last })
    }
}

/// The result file of `seed` in the ensemble's directory: `seed-NNNN.h5`, the seed
/// zero-padded to 4 digits (more when it has more), so a seed's file has one name in
/// every range.
///
/// ```
/// assert_eq!(crack_driver::ensemble::seed_file_name(7), "seed-0007.h5");
/// assert_eq!(crack_driver::ensemble::seed_file_name(123456), "seed-123456.h5");
/// ```
pub fn seed_file_name(seed: u64) -> String {
    format!("seed-{seed:04}.h5")
}

/// How to run an ensemble.
#[derive(Debug, Clone)]
pub struct EnsembleOptions {
    pub seeds: SeedRange,
    /// Seeds run at once (at least 1).
    pub jobs: usize,
    /// The directory of the seed files, the table and the summary (created).
    pub dir: PathBuf,
    /// The options of every seed's run; `out`, `resume` and `max_steps_override` are set
    /// per seed, and `progress` is off.
    pub run: RunOptions,
}

/// What the ensemble did with a seed's file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SeedAction {
    /// No file: run from the start.
    Run,
    /// An interrupted file: continued.
    Resumed,
    /// A finished file: nothing computed.
    Skipped,
}

impl SeedAction {
    pub fn name(self) -> &'static str {
        match self {
            Self::Run => "run",
            Self::Resumed => "resumed",
            Self::Skipped => "skipped",
        }
    }

    /// The action of [`name`](Self::name).
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Run, Self::Resumed, Self::Skipped]
            .into_iter()
            .find(|a| a.name() == name)
    }
}

/// One seed of the table, its values read from the seed's result file (but `action` and
/// `wall_s`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedRow {
    pub seed: u64,
    /// The seed's result file, in the ensemble's directory.
    pub file: String,
    pub action: SeedAction,
    /// How the seed's run ended (its file's `status`).
    pub status: String,
    /// The largest `/steps/force`; 0 without steps.
    pub peak_force: f64,
    /// `/steps/displacement` at the (first) step of the peak force.
    pub peak_displacement: f64,
    /// Recorded steps (rows of `/steps`; with elastic prediction, the systems solved).
    pub steps: u64,
    /// Broken bonds at the end (ones of `/final/broken`).
    pub broken_bonds: u64,
    /// The wall time `crack run` reports for the seed ([`crate::run::RunSummary::wall_s`]);
    /// a resumed seed's includes the stored solve time of its earlier steps. A skipped
    /// seed keeps the wall time of the table it was finished in, or without that table
    /// row gets its stored solve time.
    pub wall_s: f64,
}

impl SeedRow {
    /// The row of `seed` from the steps and final state of its file.
    pub fn from_file(
        seed: u64,
        action: SeedAction,
        steps: &[StepRecord],
        last: &FinalState,
        wall_s: f64,
    ) -> Self {
        let mut peak: Option<&StepRecord> = None;
        for s in steps {
            if peak.is_none_or(|p| s.force > p.force) {
                peak = Some(s);
            }
        }
        Self {
            seed,
            file: seed_file_name(seed),
            action,
            status: last.status.clone(),
            peak_force: peak.map_or(0.0, |p| p.force),
            peak_displacement: peak.map_or(0.0, |p| p.displacement),
            steps: steps.len() as u64,
            broken_bonds: last.broken.iter().filter(|&&b| b != 0).count() as u64,
            wall_s,
        }
    }
}

/// A seed that did not finish, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedFailure {
    pub seed: u64,
    pub error: String,
}

/// Mean, sample standard deviation (n − 1), minimum and maximum of `n` values; `None`
/// where undefined (no value; the deviation of one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub n: usize,
    pub mean: Option<f64>,
    pub std: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
}

impl Stats {
    /// The statistics of `values`, summed in their order.
    ///
    /// ```
    /// let s = crack_driver::ensemble::Stats::of(&[1.0, 2.0, 3.0]);
    /// assert_eq!((s.mean, s.std, s.min, s.max), (Some(2.0), Some(1.0), Some(1.0), Some(3.0)));
    /// ```
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        let mean = (n > 0).then(|| values.iter().sum::<f64>() / n as f64);
        let std = mean.filter(|_| n > 1).map(|m| {
            let ss: f64 = values.iter().map(|v| (v - m) * (v - m)).sum();
            (ss / (n - 1) as f64).sqrt()
        });
        Self {
            n,
            mean,
            std,
            min: values.iter().copied().reduce(f64::min),
            max: values.iter().copied().reduce(f64::max),
        }
    }
}

/// What an ensemble did: `DIR/ensemble.json`, and `crack ensemble --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnsembleSummary {
    pub problem: String,
    pub solver: String,
    pub algorithm: String,
    /// The range, as `A..=B`.
    pub seeds: String,
    pub jobs: usize,
    /// The directory of the files.
    pub dir: String,
    /// The seeds that finished, in seed order.
    pub rows: Vec<SeedRow>,
    /// The seeds that did not, in seed order.
    pub failed: Vec<SeedFailure>,
    /// Statistics of the rows' peak forces.
    pub peak_force: Stats,
    /// Wall time of the ensemble.
    pub wall_s: f64,
}

/// Runs every seed of `options.seeds` on `config` (see the [module documentation](self))
/// and writes the table and the summary. A seed that fails does not stop the others: it
/// is in [`EnsembleSummary::failed`], and the caller decides what that means.
///
/// # Errors
/// Before any seed runs: `jobs` = 0, an invalid configuration for one of the seeds, bad
/// solver options, a directory that cannot be created or written. After: the table or
/// the summary cannot be written.
pub fn run(config: &RunConfig, options: &EnsembleOptions) -> Result<EnsembleSummary, DriverError> {
    let wall = Instant::now();
    check(config, options)?;
    // The wall times of the seeds a previous ensemble in this directory computed.
    let table = options.dir.join(ENSEMBLE_FILE);
    let earlier = read_table(&table).map(|t| t.rows).unwrap_or_default();
    let outcomes = run_seeds(config, options);
    let mut rows = Vec::new();
    let mut failed = Vec::new();
    for (seed, outcome) in options.seeds.seeds().zip(outcomes) {
        match outcome {
            Ok(mut row) => {
                let before = earlier.iter().find(|r| r.seed == seed);
                if let Some(b) = before.filter(|_| row.action == SeedAction::Skipped) {
                    row.wall_s = b.wall_s;
                }
                rows.push(row);
            }
            Err(error) => failed.push(SeedFailure { seed, error }),
        }
    }
    let peaks: Vec<f64> = rows.iter().map(|r| r.peak_force).collect();
    let summary = EnsembleSummary {
        problem: config.problem.name.clone(),
        solver: options.run.solver.name().to_string(),
        algorithm: crate::run::algorithm_name(config.loading.algorithm).to_string(),
        seeds: options.seeds.to_string(),
        jobs: options.jobs,
        dir: options.dir.display().to_string(),
        peak_force: Stats::of(&peaks),
        rows,
        failed,
        wall_s: wall.elapsed().as_secs_f64(),
    };
    table::write_table(&table, &summary)?;
    write_json(&options.dir.join(SUMMARY_FILE), &summary)?;
    Ok(summary)
}

/// The checks made before any seed runs.
fn check(config: &RunConfig, options: &EnsembleOptions) -> Result<(), DriverError> {
    if options.jobs == 0 {
        return Err(DriverError::InvalidOptions(
            "--jobs must be at least 1".into(),
        ));
    }
    if options.run.dump_systems.is_some() {
        return Err(DriverError::InvalidOptions(
            "an ensemble does not dump systems (run one seed with `crack run`)".into(),
        ));
    }
    options.run.params().validate()?;
    for seed in options.seeds.seeds() {
        let mut c = config.clone();
        c.problem.seed = seed;
        c.validate()
            .map_err(|e| DriverError::InvalidOptions(format!("seed {seed}: {e}")))?;
    }
    let dir = &options.dir;
    let output = |reason: String| DriverError::Output {
        path: dir.clone(),
        reason,
    };
    if dir.exists() && !dir.is_dir() {
        return Err(output("exists and is not a directory".into()));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| output(format!("cannot create the ensemble directory ({e})")))?;
    crate::results::check_writable(&dir.join(ENSEMBLE_FILE))?;
    Ok(())
}

/// Every seed's outcome, in seed order, from `options.jobs` threads taking the next seed.
fn run_seeds(config: &RunConfig, options: &EnsembleOptions) -> Vec<Result<SeedRow, String>> {
    let seeds: Vec<u64> = options.seeds.seeds().collect();
    let next = AtomicUsize::new(0);
    let (send, receive) = mpsc::channel();
    std::thread::scope(|scope| {
        for _ in 0..options.jobs.min(seeds.len()) {
            let send = send.clone();
            let (seeds, next) = (&seeds, &next);
            scope.spawn(move || {
                while let Some(&seed) = seeds.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        run_seed(config, options, seed)
                    }));
                    let outcome = match outcome {
                        Ok(Ok(row)) => Ok(row),
                        Ok(Err(e)) => Err(error_text(&e)),
                        Err(panic) => Err(format!("panicked: {}", panic_text(&*panic))),
                    };
                    log_seed(seed, &outcome);
                    // The receiver lives until every sender is gone.
                    let _ = send.send((seed, outcome));
                }
            });
        }
    });
    drop(send);
    let mut outcomes: Vec<(u64, Result<SeedRow, String>)> = receive.into_iter().collect();
    outcomes.sort_by_key(|(seed, _)| *seed);
    outcomes.into_iter().map(|(_, o)| o).collect()
}

fn log_seed(seed: u64, outcome: &Result<SeedRow, String>) {
    match outcome {
        Ok(r) => tracing::info!(
            seed,
            action = r.action.name(),
            steps = r.steps,
            peak_force = r.peak_force,
            wall_s = r.wall_s,
            status = %r.status,
            "seed done"
        ),
        Err(error) => tracing::warn!(seed, %error, "seed failed"),
    }
}

/// One seed: its configuration, what to do with its file, the run and its row.
fn run_seed(
    config: &RunConfig,
    options: &EnsembleOptions,
    seed: u64,
) -> Result<SeedRow, DriverError> {
    let mut config = config.clone();
    config.problem.seed = seed;
    let path = options.dir.join(seed_file_name(seed));
    let action = plan(&config, &options.run, &path)?;
    let mut run = options.run.clone();
    run.out = path.clone();
    run.progress = false;
    run.resume = action != SeedAction::Run;
    run.max_steps_override = run.resume.then_some(config.loading.max_steps);
    let summary = crate::run::run(&config, &run)?;
    let (_, _, steps, last) = read_results(&path)?;
    Ok(SeedRow::from_file(
        seed,
        action,
        &steps,
        &last,
        summary.wall_s,
    ))
}

/// What to do with the file at `path` of the seed whose configuration is `config`.
fn plan(config: &RunConfig, run: &RunOptions, path: &Path) -> Result<SeedAction, DriverError> {
    if !path.exists() {
        return Ok(SeedAction::Run);
    }
    let stored_run = |reason: String| DriverError::StoredRun {
        path: path.to_owned(),
        reason,
    };
    let (meta, _, steps, last) = read_results(path).map_err(|source| DriverError::Resume {
        path: path.to_owned(),
        source,
    })?;
    let mut stored: RunConfig = toml::from_str(&meta.config_toml)
        .map_err(|e| stored_run(format!("stored configuration unreadable: {e}")))?;
    // A resumed run keeps its file's step limit; the ensemble's replaces it.
    stored.loading.max_steps = config.loading.max_steps;
    if stored.to_toml() != config.to_toml() || meta.solver != run.solver.name() {
        return Err(stored_run(format!(
            "holds a run of another configuration or solver ({}) than this ensemble's \
             ({}): remove it, or choose another directory",
            meta.solver,
            run.solver.name()
        )));
    }
    let status: RunStatus = last.status.parse().map_err(stored_run)?;
    let extendable = status == RunStatus::MaxSteps && config.loading.max_steps > steps.len();
    if status != RunStatus::Running && !extendable {
        return Ok(SeedAction::Skipped);
    }
    if config.loading.algorithm == Algorithm::Monotonic {
        tracing::info!(path = %path.display(), "interrupted monotonic run: run again");
        return Ok(SeedAction::Run);
    }
    Ok(SeedAction::Resumed)
}

/// The error and its causes joined by `: `, leaving out a cause whose text the message
/// already holds.
fn error_text(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let part = c.to_string();
        if !text.contains(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
        cause = c.source();
    }
    text
}

fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "no message".to_owned()
    }
}

/// `summary` as pretty JSON at `path`, through a temporary file renamed over it.
pub(crate) fn write_json<T: Serialize>(path: &Path, summary: &T) -> Result<(), DriverError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| DriverError::Io {
            what: "cannot write",
            path,
            source,
        }
    };
    let text = serde_json::to_string_pretty(summary)
        .map_err(|e| DriverError::InvalidOptions(format!("summary not serialisable: {e}")))?;
    let tmp = crate::results::tmp_path(path);
    std::fs::write(&tmp, text + "\n").map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// The points of a Weibull plot and the line fitted through them.
#[derive(Debug, Clone, PartialEq)]
pub struct WeibullFit {
    /// `(ln F_peak, ln(−ln(1 − F_i)))` of the positive peaks in increasing order, with
    /// `F_i = (i − 0.5)/n`.
    pub points: Vec<(f64, f64)>,
    /// The least-squares line `y = modulus·x + intercept`; `None` with fewer than two
    /// distinct peaks.
    pub line: Option<(f64, f64)>,
}

impl WeibullFit {
    /// The Weibull modulus (the slope of the line).
    pub fn modulus(&self) -> Option<f64> {
        self.line.map(|(m, _)| m)
    }

    /// The scale `F_0 = exp(−intercept/modulus)`: the force of failure probability
    /// 1 − 1/e.
    pub fn scale(&self) -> Option<f64> {
        self.line.map(|(m, c)| (-c / m).exp())
    }
}

/// The Weibull plot of `peaks` (non-positive and non-finite values are left out).
///
/// ```
/// // Peaks placed exactly at the median ranks of a Weibull law of modulus 8, scale 2.
/// let n = 5;
/// let peaks: Vec<f64> = (1..=n)
///     .map(|i| {
///         let f = (i as f64 - 0.5) / n as f64;
///         2.0 * (-(1.0 - f).ln()).powf(1.0 / 8.0)
///     })
///     .collect();
/// let fit = crack_driver::ensemble::weibull_fit(&peaks);
/// assert!((fit.modulus().unwrap() - 8.0).abs() < 1e-12);
/// assert!((fit.scale().unwrap() - 2.0).abs() < 1e-12);
/// ```
pub fn weibull_fit(peaks: &[f64]) -> WeibullFit {
    let mut kept: Vec<f64> = peaks
        .iter()
        .copied()
        .filter(|p| p.is_finite() && *p > 0.0)
        .collect();
    kept.sort_by(f64::total_cmp);
    let n = kept.len() as f64;
    let points: Vec<(f64, f64)> = kept
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let f = (i as f64 + 0.5) / n;
            (p.ln(), (-(1.0 - f).ln()).ln())
        })
        .collect();
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let line = (points.len() >= 2 && sxx > 0.0).then(|| {
        let m = sxy / sxx;
        (m, my - m * mx)
    });
    WeibullFit { points, line }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges_read_both_ends_or_one_seed() {
        let r = |s: &str| s.parse::<SeedRange>().map(|r| (r.first, r.last));
        assert_eq!(r("1..4"), Ok((1, 3)));
        assert_eq!(r("1..=4"), Ok((1, 4)));
        assert_eq!(r(" 7 "), Ok((7, 7)));
        assert_eq!(r("0..1"), Ok((0, 0)));
        assert_eq!(r("2..=2"), Ok((2, 2)));
        let max = i64::MAX as u64;
        assert_eq!(r(&format!("{max}")), Ok((max, max)));
        for (bad, needle) in [
            ("5..2", "greater than the last 2"),
            ("5..=4", "greater than the last 4"),
            ("3..3", "is empty"),
            ("", "expected A..=B"),
            ("1..", "expected A..=B"),
            ("-1..3", "expected A..=B"),
            ("1...3", "expected A..=B"),
            ("9223372036854775808", "is larger than"),
        ] {
            let e = r(bad).unwrap_err();
            assert!(e.contains(needle), "{bad}: {e}");
        }
        assert_eq!("4..=9".parse::<SeedRange>().unwrap().to_string(), "4..=9");
        assert_eq!("4..10".parse::<SeedRange>().unwrap().len(), 6);
    }

    #[test]
    fn statistics_of_none_one_and_several_values() {
        let none = Stats::of(&[]);
        assert_eq!(
            (none.n, none.mean, none.std, none.min),
            (0, None, None, None)
        );
        let one = Stats::of(&[2.5]);
        assert_eq!((one.mean, one.std, one.max), (Some(2.5), None, Some(2.5)));
        // 2, 4, 4, 4, 5, 5, 7, 9: mean 5, sample variance 32/7.
        let s = Stats::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!(s.mean, Some(5.0));
        let std = s.std.unwrap();
        assert!((std - (32.0f64 / 7.0).sqrt()).abs() < 1e-15, "{std}");
    }

    #[test]
    fn a_weibull_fit_needs_two_distinct_positive_peaks() {
        assert_eq!(weibull_fit(&[1.0]).line, None);
        assert_eq!(weibull_fit(&[2.0, 2.0]).line, None);
        let fit = weibull_fit(&[f64::NAN, -1.0, 0.0, 1.0, 2.0]);
        assert_eq!(fit.points.len(), 2);
        // Two points, F = 1/4 and 3/4: the line through them.
        let y = |f: f64| (-(1.0 - f).ln()).ln();
        let m = (y(0.75) - y(0.25)) / 2f64.ln();
        assert!((fit.modulus().unwrap() - m).abs() < 1e-14);
    }
}
