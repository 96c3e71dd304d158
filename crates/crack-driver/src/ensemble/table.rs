//! `ensemble.h5`: the table of an ensemble, one row per finished seed, and its failed
//! seeds (layout in `docs/hdf5-layout.md`, "Ensemble table").
//!
//! The file is written whole to a temporary file and renamed over the old one
//! ([`crate::results`]' crash guarantee), so a killed ensemble leaves the previous table
//! or the new one, never a part of either.

use std::path::Path;

use hdf5::File;
use hdf5::types::VarLenUnicode;

use super::{EnsembleSummary, SeedAction, SeedFailure, SeedRow, Stats, seed_file_name};
use crate::results::{
    ResultsError, attr_scalar, attr_str, dataset, get_attr, get_data, get_str, open_for_reading,
    vlen, write_atomically,
};

/// The table's file name in the ensemble's directory.
pub const ENSEMBLE_FILE: &str = "ensemble.h5";

/// The root attribute `kind` of a table, telling it from a result file.
const KIND: &str = "crack ensemble";

/// Version of the table's layout (root attribute `format_version`).
const TABLE_VERSION: u32 = 1;

/// What [`read_table`] reads back.
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleTable {
    pub problem: String,
    pub solver: String,
    pub algorithm: String,
    /// The range, as `A..=B`.
    pub seeds: String,
    pub rows: Vec<SeedRow>,
    pub failed: Vec<SeedFailure>,
}

fn strings(values: impl Iterator<Item = String>) -> hdf5::Result<Vec<VarLenUnicode>> {
    values.map(|s| vlen(&s)).collect()
}

/// Writes the table of `summary` at `path`.
pub(super) fn write_table(path: &Path, summary: &EnsembleSummary) -> Result<(), ResultsError> {
    write_atomically(path, |file| {
        attr_str(file, "kind", KIND)?;
        attr_scalar(file, "format_version", TABLE_VERSION)?;
        attr_str(file, "problem", &summary.problem)?;
        attr_str(file, "solver", &summary.solver)?;
        attr_str(file, "algorithm", &summary.algorithm)?;
        attr_str(file, "seeds", &summary.seeds)?;
        attr_str(file, "version", env!("CARGO_PKG_VERSION"))?;
        write_stats(file, &summary.peak_force)?;
        let rows = &summary.rows;
        let n = [rows.len()];
        let col = |f: fn(&SeedRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
        let count = |f: fn(&SeedRow) -> u64| rows.iter().map(f).collect::<Vec<u64>>();
        dataset(file, "seed", &n, &count(|r| r.seed))?;
        dataset(file, "peak_force", &n, &col(|r| r.peak_force))?;
        dataset(file, "peak_displacement", &n, &col(|r| r.peak_displacement))?;
        dataset(file, "steps", &n, &count(|r| r.steps))?;
        dataset(file, "broken_bonds", &n, &count(|r| r.broken_bonds))?;
        dataset(file, "wall_time", &n, &col(|r| r.wall_s))?;
        let status = strings(rows.iter().map(|r| r.status.clone()))?;
        dataset(file, "status", &n, &status)?;
        let action = strings(rows.iter().map(|r| r.action.name().to_owned()))?;
        dataset(file, "action", &n, &action)?;
        let failed = file
            .create_group_builder()
            .obj_track_times(false)
            .create("failed")?;
        let f = [summary.failed.len()];
        let seeds: Vec<u64> = summary.failed.iter().map(|x| x.seed).collect();
        dataset(&failed, "seed", &f, &seeds)?;
        let errors = strings(summary.failed.iter().map(|x| x.error.clone()))?;
        dataset(&failed, "error", &f, &errors)
    })
}

/// The peak-force statistics as root attributes, NaN where undefined.
fn write_stats(file: &File, s: &Stats) -> hdf5::Result<()> {
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    attr_scalar(file, "peak_force_mean", nan(s.mean))?;
    attr_scalar(file, "peak_force_std", nan(s.std))?;
    attr_scalar(file, "peak_force_min", nan(s.min))?;
    attr_scalar(file, "peak_force_max", nan(s.max))
}

/// Reads the table written by [`crate::ensemble::run`].
///
/// # Errors
/// [`ResultsError::NotFound`] or [`ResultsError::NotHdf5`] for a missing or unreadable
/// file; [`ResultsError::BadLayout`] for an HDF5 file that is not an ensemble table (a
/// result file of one run, say), naming the attribute or dataset at fault.
pub fn read_table(path: &Path) -> Result<EnsembleTable, ResultsError> {
    let file = open_for_reading(path)?;
    read_layout(&file).map_err(|reason| ResultsError::BadLayout {
        path: path.to_owned(),
        reason,
    })
}

fn read_strings(g: &hdf5::Group, name: &str, n: usize) -> Result<Vec<String>, String> {
    let (v, _) = get_data::<VarLenUnicode>(g, name, &[Some(n)])?;
    Ok(v.iter().map(|s| s.as_str().to_owned()).collect())
}

fn read_layout(file: &File) -> Result<EnsembleTable, String> {
    let kind = get_str(file, "kind")
        .map_err(|e| format!("{e} (an ensemble table has kind = {KIND:?})"))?;
    if kind != KIND {
        return Err(format!("kind = {kind:?}, expected {KIND:?}"));
    }
    let version: u32 = get_attr(file, "format_version")?;
    if version != TABLE_VERSION {
        return Err(format!(
            "format_version {version}, this program reads version {TABLE_VERSION}"
        ));
    }
    let (seed, shape) = get_data::<u64>(file, "seed", &[None])?;
    let n = Some(shape[0]);
    let (peak_force, _) = get_data::<f64>(file, "peak_force", &[n])?;
    let (peak_displacement, _) = get_data::<f64>(file, "peak_displacement", &[n])?;
    let (steps, _) = get_data::<u64>(file, "steps", &[n])?;
    let (broken_bonds, _) = get_data::<u64>(file, "broken_bonds", &[n])?;
    let (wall_time, _) = get_data::<f64>(file, "wall_time", &[n])?;
    let status = read_strings(file, "status", shape[0])?;
    let action = read_strings(file, "action", shape[0])?;
    let mut rows = Vec::with_capacity(shape[0]);
    for i in 0..shape[0] {
        let action = SeedAction::from_name(&action[i])
            .ok_or_else(|| format!("dataset /action: unknown action {:?}", action[i]))?;
        rows.push(SeedRow {
            seed: seed[i],
            file: seed_file_name(seed[i]),
            action,
            status: status[i].clone(),
            peak_force: peak_force[i],
            peak_displacement: peak_displacement[i],
            steps: steps[i],
            broken_bonds: broken_bonds[i],
            wall_s: wall_time[i],
        });
    }
    let failed = file
        .group("failed")
        .map_err(|e| format!("group /failed: {e}"))?;
    let (seeds, shape) = get_data::<u64>(&failed, "seed", &[None])?;
    let errors = read_strings(&failed, "error", shape[0])?;
    let failed = seeds
        .into_iter()
        .zip(errors)
        .map(|(seed, error)| SeedFailure { seed, error })
        .collect();
    Ok(EnsembleTable {
        problem: get_str(file, "problem")?,
        solver: get_str(file, "solver")?,
        algorithm: get_str(file, "algorithm")?,
        seeds: get_str(file, "seeds")?,
        rows,
        failed,
    })
}
