//! ParaView output of a result file: VTK XML unstructured grids of the particles, the intact
//! bonds and the crack, and a time series of the crack growth.
//!
//! [`write_vtk`] reads an HDF5 result file (see [`crate::results`]) and writes, into a
//! directory:
//!
//! | file               | points                   | cells                    | data |
//! |--------------------|--------------------------|--------------------------|------|
//! | `particles.vtu`    | nuclei                   | one vertex per particle  | point: `displacement` (3), `rotation` (3), `cell_measure`, `fragment` |
//! | `bonds.vtu`        | nuclei                   | a line per intact bond   | cell: `bond`, `facet_measure`, `strength_factor` (with strength disorder) |
//! | `cracks.vtu`       | facet vertices           | a facet per broken bond  | cell: `bond`, `break_step`, `facet_measure` |
//! | `crack.pvd`        | —                        | —                        | time series of `cracks_KKKK.vtu` |
//! | `cracks_KKKK.vtu`  | as `cracks.vtu`          | bonds broken after `K` steps | as `cracks.vtu` |
//! | `notch.vtu`        | notch ends or corners    | a line per 2D notch, a quadrilateral (`VTK_POLYGON`) per 3D one | cell: `notch` |
//!
//! `notch.vtu` is written by [`write_vtk`] only when the run's configuration (the file's
//! `config` attribute) has `[[notch]]` cuts; the bonds they cut are in no other file, as
//! they are not in the result file's lattice.
//!
//! Files are ASCII VTK XML (format version 1.0, 64-bit offsets), which ParaView and
//! `meshio` read and which stay diffable; they are about three times the size of a binary
//! encoding. Open `crack.pvd` for the animation, and `particles.vtu` or `bonds.vtu` beside it
//! for context.
//!
//! # What the data mean
//!
//! - Vectors always have 3 components: in 2D the displacement is `(ux, uy, 0)` and the
//!   rotation the vector `(0, 0, θz)`.
//! - The displacement is the one stored in `/final/displacement`: the state at the end of
//!   the run (or at its last checkpoint). The file keeps no per-step displacement.
//! - `fragment` numbers the connected components of the graph of intact bonds by decreasing
//!   size: 0 is the largest (the specimen), 1, 2, … the pieces cut off from it.
//! - `break_step` is the 1-based step at which the bond broke, or −1 when the file does not
//!   say (see below).
//!
//! # Crack facets
//!
//! Each broken bond is one cell of `cracks.vtu` and of the `cracks_KKKK.vtu` frames: its
//! Voronoi facet, the surface the crack opened between the two particles (see
//! [`crate::facets`]).
//!
//! - 2D: a `VTK_LINE`, the facet segment.
//! - 3D: a `VTK_POLYGON`, the planar convex facet polygon, vertices counterclockwise about
//!   the normal from the bond's first particle to its second. The result file does not store
//!   the polygons: they are recomputed from its nuclei and the box of its configuration, only
//!   for the broken bonds, and checked against the stored facet areas and centroids. The
//!   cracks of a run thus tile the crack surface without gaps or overlaps. Recomputing keeps
//!   result files small: stored, the polygons would add some 130 bytes per bond (58 MB for
//!   PB's 440 000 bonds, more than the rest of the file, rewritten at every checkpoint),
//!   while building the broken bonds' cells takes a fraction of a second.
//!
//! A 3D file whose polygons cannot be recomputed (no configuration, e.g. written by another
//! program) gets stand-ins: a regular hexagon of the facet's area centred at its centroid in
//! the facet plane, in an arbitrary in-plane orientation. [`VtkSummary::facets`] says which,
//! and `crack vtk` prints it.
//!
//! # Time series
//!
//! Frame `K` holds the first `K` bonds of `/steps/broken_bond`: the crack after `K` steps.
//! This is exact for elastic prediction, which breaks one bond per step. With monotonic
//! loading a step may break several bonds (`/steps/n_broken` > 1) but only the first is
//! recorded, so intermediate frames miss the others; the last frame therefore uses
//! `/final/broken`, which has them all (their `break_step` is −1 when it cannot be told).
//! Frames are written every `stride` steps, `stride = ⌈S / 200⌉` for `S` steps, so that a
//! series has at most about 200 frames, and the last step is always a frame. The `timestep`
//! of a frame in `crack.pvd` is its step `K`.
//!
//! # References
//!
//! - Kitware, *VTK File Formats*, "XML File Formats" (UnstructuredGrid, the `.pvd`
//!   Collection), VTK User's Guide 11th ed., 2010.
//! - Gavoille, Delaplace, Rey (2009), EJCM 18, 647–667, doi:10.3166/ejcm.18.647-667,
//!   Figs 4 and 10: the crack patterns these files let one reproduce.

use std::fmt::Write as _;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::config::NotchConfig;
use crate::facets::{FacetShape, Facets, facets_of};
use crate::results::{FinalState, MeshData, ResultsError, RunMeta, StepRecord, read_results};

/// Most frames of a `crack.pvd` time series (about; the last step is always added).
pub const MAX_FRAMES: usize = 200;

/// VTK cell types used here.
const VTK_VERTEX: u8 = 1;
const VTK_LINE: u8 = 3;
const VTK_POLYGON: u8 = 7;

/// What [`write_vtk`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct VtkSummary {
    /// Every file written, in order of writing.
    pub files: Vec<PathBuf>,
    /// Space dimension of the lattice, 2 or 3.
    pub dim: u32,
    /// Number of particles (points and cells of `particles.vtu`).
    pub particles: usize,
    /// Intact bonds in `bonds.vtu` (cells).
    pub intact_bonds: usize,
    /// Broken bonds in `cracks.vtu` (cells).
    pub broken_bonds: usize,
    /// Number of steps the snapshot files describe: all saved steps, or the requested one.
    pub step: usize,
    /// Frames of the `crack.pvd` time series (0 when a single step was requested).
    pub frames: usize,
    /// Steps between two frames of the series (0 when a single step was requested).
    pub stride: usize,
    /// Whether the crack cells are the Voronoi facets or stand-ins (see
    /// [`crate::facets`]).
    pub facets: FacetShape,
}

/// Errors of [`write_vtk`].
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    /// The result file cannot be read.
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// A step past the end of the run was requested.
    #[error("step {step} requested but the result file has {steps} steps")]
    StepOutOfRange {
        /// The requested step.
        step: usize,
        /// The number of steps in the file.
        steps: usize,
    },
    /// Creating the output directory or writing a file failed.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The file or directory concerned.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
}

/// Writes the VTK files of the result file `result` into `out_dir` (created if missing); see
/// the [module documentation](self) for the files and their content.
///
/// With `step: None` the snapshot files (`particles.vtu`, `bonds.vtu`, `cracks.vtu`) describe
/// the end of the run and the `crack.pvd` time series is written too. With `Some(k)` they
/// describe the state after `k` steps (`0 ≤ k ≤ S`; `k = S` is the end of the run) and no
/// series is written. The displacement is always the final one.
///
/// # Errors
///
/// [`VtkError::Results`] if the result file cannot be read, [`VtkError::StepOutOfRange`] if
/// `k > S`, [`VtkError::Io`] if a file cannot be written.
///
/// # Example
///
/// ```no_run
/// use std::path::Path;
/// let s = crack_driver::vtk::write_vtk(Path::new("run.h5"), Path::new("run-vtk"), None)?;
/// println!("{} broken bonds, {} frames", s.broken_bonds, s.frames);
/// # Ok::<(), crack_driver::vtk::VtkError>(())
/// ```
pub fn write_vtk(
    result: &Path,
    out_dir: &Path,
    step: Option<usize>,
) -> Result<VtkSummary, VtkError> {
    let (meta, mesh, steps, final_state) = read_results(result)?;
    let mut summary = write_vtk_data(&meta, &mesh, &steps, &final_state, out_dir, step)?;
    let notches = notches_of(&meta.config_toml);
    if !notches.is_empty() {
        let path = out_dir.join("notch.vtu");
        write_file(&path, &notch_vtu(&notches))?;
        summary.files.push(path);
    }
    Ok(summary)
}

/// The `[[notch]]` cuts of a stored configuration; none when it has none or is not a
/// configuration (result files written by other programs).
fn notches_of(config_toml: &str) -> Vec<NotchConfig> {
    #[derive(serde::Deserialize)]
    struct Notches {
        #[serde(default)]
        notch: Vec<NotchConfig>,
    }
    toml::from_str::<Notches>(config_toml).map_or_else(|_| Vec::new(), |n| n.notch)
}

/// A line per 2D notch, a quadrilateral per 3D one.
fn notch_vtu(notches: &[NotchConfig]) -> String {
    let mut piece = Piece::default();
    let point = |p: &[f64]| {
        let x = |d: usize| p.get(d).copied().unwrap_or(0.0);
        [x(0), x(1), x(2)]
    };
    for n in notches {
        let first = piece.points.len();
        match n {
            NotchConfig::Segment(s) => {
                piece.points.extend([point(&s.from), point(&s.to)]);
                piece.add_cell(VTK_LINE, [first, first + 1]);
            }
            NotchConfig::Rectangle(r) => {
                // Padded like the segments' ends: the stored configuration of a file written
                // by another program may not be a valid one.
                let edge = |k: usize| point(r.edges.get(k).map_or(&[], |e| e.as_slice()));
                let (c, a, b) = (point(&r.corner), edge(0), edge(1));
                let at = |s: f64, t: f64| [0, 1, 2].map(|d| c[d] + s * a[d] + t * b[d]);
                piece
                    .points
                    .extend([at(0.0, 0.0), at(1.0, 0.0), at(1.0, 1.0), at(0.0, 1.0)]);
                piece.add_cell(VTK_POLYGON, first..first + 4);
            }
        }
    }
    piece.cell_data = vec![Array::i64("notch", (0..notches.len() as i64).collect())];
    piece.to_xml()
}

/// [`write_vtk`] on data already in memory, e.g. the parts returned by
/// [`read_results`] (`meta` gives the dimension and, in 3D, the box of the facet polygons),
/// without `notch.vtu`.
///
/// # Errors
///
/// As [`write_vtk`], without [`VtkError::Results`].
///
/// # Panics
///
/// If `meta.dim` is not 2 or 3, or the mesh arrays have inconsistent lengths (as
/// [`read_results`] never returns).
#[track_caller]
pub fn write_vtk_data(
    meta: &RunMeta,
    mesh: &MeshData,
    steps: &[StepRecord],
    final_state: &FinalState,
    out_dir: &Path,
    step: Option<usize>,
) -> Result<VtkSummary, VtkError> {
    let dim = meta.dim;
    assert!(dim == 2 || dim == 3, "dim = {dim}, expected 2 or 3");
    let nb = mesh.bonds.len();
    assert!(
        mesh.facet_measure.len() == nb
            && mesh.facet_centroid.len() == nb
            && mesh.facet_normal.len() == nb
            && final_state.broken.len() == nb,
        "bond arrays of different lengths"
    );
    assert_eq!(
        mesh.cell_measure.len(),
        mesh.nuclei.len(),
        "particle arrays"
    );

    fs::create_dir_all(out_dir).map_err(|source| VtkError::Io {
        path: out_dir.to_owned(),
        source,
    })?;
    let history = History::new(steps, final_state);
    let snapshot_step = match step {
        Some(k) if k > steps.len() => {
            return Err(VtkError::StepOutOfRange {
                step: k,
                steps: steps.len(),
            });
        }
        Some(k) => k,
        None => steps.len(),
    };
    let broken = history.broken_after(snapshot_step);
    // Every bond of any frame: those of the final state and of the step records.
    let mut ever: Vec<usize> = (0..nb).filter(|&b| final_state.broken[b] != 0).collect();
    ever.extend(
        steps
            .iter()
            .map(|s| s.broken_bond as usize)
            .filter(|&b| b < nb),
    );
    let facets = facets_of(meta, mesh, &ever);

    let mut files = Vec::new();
    let mut write = |name: &str, text: &str| -> Result<(), VtkError> {
        let path = out_dir.join(name);
        write_file(&path, text)?;
        files.push(path);
        Ok(())
    };
    write(
        "particles.vtu",
        &particles_vtu(dim, mesh, final_state, &broken),
    )?;
    write("bonds.vtu", &bonds_vtu(mesh, &broken))?;
    write(
        "cracks.vtu",
        &cracks_vtu(dim, mesh, &broken, &history, &facets),
    )?;

    let (mut frames, mut stride) = (0, 0);
    if step.is_none() {
        let s = steps.len();
        stride = s.div_ceil(MAX_FRAMES).max(1);
        let mut ks: Vec<usize> = (1..=s / stride).map(|i| i * stride).collect();
        if ks.last() != Some(&s) {
            // Always end on the last step; with no step at all this is frame 0.
            ks.push(s);
        }
        let width = s.to_string().len().max(4);
        let mut pvd = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
             byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for &k in &ks {
            let name = format!("cracks_{k:0width$}.vtu");
            write(
                &name,
                &cracks_vtu(dim, mesh, &history.broken_after(k), &history, &facets),
            )?;
            let _ = writeln!(
                pvd,
                "    <DataSet timestep=\"{k}\" group=\"\" part=\"0\" file=\"{name}\"/>"
            );
        }
        pvd.push_str("  </Collection>\n</VTKFile>\n");
        write("crack.pvd", &pvd)?;
        frames = ks.len();
    }

    Ok(VtkSummary {
        files,
        dim,
        particles: mesh.nuclei.len(),
        intact_bonds: broken.iter().filter(|&&b| !b).count(),
        broken_bonds: broken.iter().filter(|&&b| b).count(),
        step: snapshot_step,
        frames,
        stride,
        facets: facets.shape,
    })
}

/// The 1-based step at which each of `bonds` bonds broke, from the step records; −1 for a
/// bond no record names (intact, or broken by a multi-break step after its first bond).
pub(crate) fn break_steps(steps: &[StepRecord], bonds: usize) -> Vec<i64> {
    let mut break_step = vec![-1i64; bonds];
    for (i, s) in steps.iter().enumerate() {
        if let Some(b) = break_step.get_mut(s.broken_bond as usize)
            && *b < 0
        {
            *b = i as i64 + 1;
        }
    }
    break_step
}

/// The breaking order of a run.
struct History<'a> {
    steps: &'a [StepRecord],
    final_state: &'a FinalState,
    /// 1-based step at which each bond broke, -1 if not broken or not recorded.
    break_step: Vec<i64>,
}

impl<'a> History<'a> {
    fn new(steps: &'a [StepRecord], final_state: &'a FinalState) -> Self {
        Self {
            steps,
            final_state,
            break_step: break_steps(steps, final_state.broken.len()),
        }
    }

    /// Broken flag of every bond after `k` steps.
    fn broken_after(&self, k: usize) -> Vec<bool> {
        if k == self.steps.len() {
            // The final state has every bond, also those a multi-break step did not record.
            return self.final_state.broken.iter().map(|&b| b != 0).collect();
        }
        let mut broken = vec![false; self.final_state.broken.len()];
        for s in &self.steps[..k] {
            if let Some(b) = broken.get_mut(s.broken_bond as usize) {
                *b = true;
            }
        }
        broken
    }
}

fn write_file(path: &Path, text: &str) -> Result<(), VtkError> {
    let io_err = |source| VtkError::Io {
        path: path.to_owned(),
        source,
    };
    let mut w = BufWriter::new(fs::File::create(path).map_err(io_err)?);
    w.write_all(text.as_bytes()).map_err(io_err)?;
    w.flush().map_err(io_err)
}

/// A data array of a piece.
enum Values {
    F64(Vec<f64>),
    I64(Vec<i64>),
}

struct Array {
    name: &'static str,
    components: usize,
    values: Values,
}

impl Array {
    fn f64(name: &'static str, components: usize, values: Vec<f64>) -> Self {
        Self {
            name,
            components,
            values: Values::F64(values),
        }
    }

    fn i64(name: &'static str, values: Vec<i64>) -> Self {
        Self {
            name,
            components: 1,
            values: Values::I64(values),
        }
    }
}

/// One `UnstructuredGrid` piece.
#[derive(Default)]
struct Piece {
    points: Vec<[f64; 3]>,
    connectivity: Vec<usize>,
    offsets: Vec<usize>,
    types: Vec<u8>,
    point_data: Vec<Array>,
    cell_data: Vec<Array>,
}

impl Piece {
    fn add_cell(&mut self, kind: u8, points: impl IntoIterator<Item = usize>) {
        self.connectivity.extend(points);
        self.offsets.push(self.connectivity.len());
        self.types.push(kind);
    }

    fn to_xml(&self) -> String {
        let mut s = String::with_capacity(64 * (self.points.len() + self.types.len()) + 1024);
        s.push_str(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" \
             byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <UnstructuredGrid>\n",
        );
        let _ = writeln!(
            s,
            "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
            self.points.len(),
            self.types.len()
        );
        data_section(&mut s, "PointData", &self.point_data);
        data_section(&mut s, "CellData", &self.cell_data);
        s.push_str("      <Points>\n");
        data_array(
            &mut s,
            "Float64",
            None,
            3,
            self.points.iter().flatten().map(|x| fmt_f64(*x)),
        );
        s.push_str("      </Points>\n      <Cells>\n");
        let ints = |v: &[usize]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
        data_array(
            &mut s,
            "Int64",
            Some("connectivity"),
            1,
            ints(&self.connectivity).into_iter(),
        );
        data_array(
            &mut s,
            "Int64",
            Some("offsets"),
            1,
            ints(&self.offsets).into_iter(),
        );
        data_array(
            &mut s,
            "UInt8",
            Some("types"),
            1,
            self.types.iter().map(|t| t.to_string()),
        );
        s.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
        s
    }
}

fn data_section(s: &mut String, tag: &str, arrays: &[Array]) {
    let _ = writeln!(s, "      <{tag}>");
    for a in arrays {
        match &a.values {
            Values::F64(v) => data_array(
                s,
                "Float64",
                Some(a.name),
                a.components,
                v.iter().map(|x| fmt_f64(*x)),
            ),
            Values::I64(v) => data_array(
                s,
                "Int64",
                Some(a.name),
                a.components,
                v.iter().map(|x| x.to_string()),
            ),
        }
    }
    let _ = writeln!(s, "      </{tag}>");
}

/// Writes a `DataArray`, six values per line.
fn data_array(
    s: &mut String,
    ty: &str,
    name: Option<&str>,
    components: usize,
    values: impl Iterator<Item = String>,
) {
    let name = name.map(|n| format!(" Name=\"{n}\"")).unwrap_or_default();
    let _ = writeln!(
        s,
        "        <DataArray type=\"{ty}\"{name} NumberOfComponents=\"{components}\" format=\"ascii\">"
    );
    for (i, v) in values.enumerate() {
        s.push_str(if i % 6 == 0 { "          " } else { " " });
        s.push_str(&v);
        if i % 6 == 5 {
            s.push('\n');
        }
    }
    if !s.ends_with('\n') {
        s.push('\n');
    }
    s.push_str("        </DataArray>\n");
}

/// Shortest round-trip decimal; VTK's ASCII reader takes `nan` and `inf` but not Rust's `NaN`.
fn fmt_f64(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else if x.is_nan() {
        "nan".to_owned()
    } else if x > 0.0 {
        "inf".to_owned()
    } else {
        "-inf".to_owned()
    }
}

fn particles_vtu(dim: u32, mesh: &MeshData, final_state: &FinalState, broken: &[bool]) -> String {
    let p = mesh.nuclei.len();
    let q = final_state.displacement.len().checked_div(p).unwrap_or(0);
    let d = dim as usize;
    let mut displacement = vec![0.0; 3 * p];
    let mut rotation = vec![0.0; 3 * p];
    for i in 0..p {
        let u = &final_state.displacement[i * q..(i + 1) * q];
        let nt = d.min(q);
        displacement[3 * i..3 * i + nt].copy_from_slice(&u[..nt]);
        let r = &u[nt..];
        if d == 2 {
            if let Some(&t) = r.first() {
                rotation[3 * i + 2] = t;
            }
        } else {
            let nr = r.len().min(3);
            rotation[3 * i..3 * i + nr].copy_from_slice(&r[..nr]);
        }
    }
    let mut piece = Piece {
        points: mesh.nuclei.clone(),
        ..Piece::default()
    };
    for i in 0..p {
        piece.add_cell(VTK_VERTEX, [i]);
    }
    piece.point_data = vec![
        Array::f64("displacement", 3, displacement),
        Array::f64("rotation", 3, rotation),
        Array::f64("cell_measure", 1, mesh.cell_measure.clone()),
        Array::i64("fragment", fragments(p, &mesh.bonds, broken)),
    ];
    piece.to_xml()
}

fn bonds_vtu(mesh: &MeshData, broken: &[bool]) -> String {
    let mut piece = Piece {
        points: mesh.nuclei.clone(),
        ..Piece::default()
    };
    let mut id = Vec::new();
    let mut measure = Vec::new();
    let mut strength = Vec::new();
    for (b, bond) in mesh.bonds.iter().enumerate() {
        if !broken[b] {
            piece.add_cell(VTK_LINE, bond.map(|i| i as usize));
            id.push(b as i64);
            measure.push(mesh.facet_measure[b]);
            if let Some(&x) = mesh.strength_factor.get(b) {
                strength.push(x);
            }
        }
    }
    piece.cell_data = vec![
        Array::i64("bond", id),
        Array::f64("facet_measure", 1, measure),
    ];
    if !mesh.strength_factor.is_empty() {
        piece
            .cell_data
            .push(Array::f64("strength_factor", 1, strength));
    }
    piece.to_xml()
}

fn cracks_vtu(
    dim: u32,
    mesh: &MeshData,
    broken: &[bool],
    history: &History<'_>,
    facets: &Facets,
) -> String {
    let mut piece = Piece::default();
    let mut id = Vec::new();
    let mut step = Vec::new();
    let mut measure = Vec::new();
    for b in (0..broken.len()).filter(|&b| broken[b]) {
        let corners = facets
            .polygon(b)
            .expect("every broken bond of a frame has a polygon");
        let first = piece.points.len();
        let n = corners.len();
        piece.points.extend_from_slice(corners);
        piece.add_cell(
            if dim == 2 { VTK_LINE } else { VTK_POLYGON },
            first..first + n,
        );
        id.push(b as i64);
        step.push(history.break_step[b]);
        measure.push(mesh.facet_measure[b]);
    }
    piece.cell_data = vec![
        Array::i64("bond", id),
        Array::i64("break_step", step),
        Array::f64("facet_measure", 1, measure),
    ];
    piece.to_xml()
}

/// Connected components of the intact-bond graph, numbered by decreasing size (ties: by
/// smallest particle), so that 0 is the main body.
fn fragments(p: usize, bonds: &[[u32; 2]], broken: &[bool]) -> Vec<i64> {
    let mut parent: Vec<usize> = (0..p).collect();
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for (b, bond) in bonds.iter().enumerate() {
        if !broken[b] {
            let (x, y) = (
                find(&mut parent, bond[0] as usize),
                find(&mut parent, bond[1] as usize),
            );
            if x != y {
                parent[x.max(y)] = x.min(y);
            }
        }
    }
    let root: Vec<usize> = (0..p).map(|i| find(&mut parent, i)).collect();
    let mut size = vec![0usize; p];
    for &r in &root {
        size[r] += 1;
    }
    // Roots are the smallest particle of their component, so sorting roots by
    // (size desc, root asc) is deterministic.
    let mut roots: Vec<usize> = (0..p).filter(|&i| root[i] == i).collect();
    roots.sort_by(|&a, &b| size[b].cmp(&size[a]).then(a.cmp(&b)));
    let mut label = vec![0i64; p];
    for (k, &r) in roots.iter().enumerate() {
        label[r] = k as i64;
    }
    root.iter().map(|&r| label[r]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fragments_are_numbered_by_size() {
        // 0-1-2 connected, 3-4 connected, 5 alone (its bond broken).
        let bonds = [[0, 1], [1, 2], [3, 4], [4, 5]];
        let f = fragments(6, &bonds, &[false, false, false, true]);
        assert_eq!(f, vec![0, 0, 0, 1, 1, 2]);
    }
}
