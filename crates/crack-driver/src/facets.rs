//! The facets of a result file's bonds as polygons: the crack surface that [`crate::vtk`]
//! writes and [`crate::plot`] draws.
//!
//! The facet of bond (i, j) is the Voronoi facet shared by the cells of particles i and j.
//!
//! - 2D: a segment, perpendicular to the bond. The file's facet length `ℓ`, centroid `c` (the
//!   segment's midpoint) and normal `n` give it exactly: `c ± (ℓ/2)·t`, with `t` the normal
//!   turned by 90°.
//! - 3D: a planar convex polygon, which the file does not store. [`facets_of`] computes it
//!   with [`lattice_mesh::facet_polygons`] from the file's nuclei (`/mesh/nuclei`, stored to
//!   full precision) and the box of the run's configuration (the `config` attribute, box side
//!   `cells[d] · h`; for a specimen cut from the box by a `[geometry]` shape, with the
//!   box's other nuclei regenerated from the seed, since they clip the kept cells). Only
//!   the cells of the requested bonds are built; the tessellation
//!   depends on nothing but the nuclei and the box, not on the random generator that drew
//!   the nuclei. Every polygon is then checked against the file: its area must equal the
//!   stored `facet_measure` within 1e-9 of the larger of it and `h²`, and its area
//!   centroid the stored `facet_centroid` within `1e-9·h` (times `h/√area` for a sliver
//!   smaller than `h²`, whose vertices come from nearly parallel planes). The vertices run counterclockwise about the stored
//!   normal (from i to j).
//!
//! A 3D file without a usable configuration (written by another program, or with a box its
//! nuclei do not fit), or whose facets fail the check, gets stand-ins for all its facets, and
//! [`Facets::shape`] says why: a regular hexagon of the facet's area centred at its centroid
//! in the plane normal to it. Its in-plane orientation is arbitrary, so neighbouring hexagons
//! overlap or leave gaps; a macro-crack still reads as one surface.
//!
//! # Why the polygons are recomputed rather than stored
//!
//! A 3D facet of these lattices has 5.2 vertices on average: stored as
//! `/mesh/facet_vertex_offsets` (u64) and `/mesh/facet_vertices` (3 × f64 per vertex), the
//! polygons would take some 130 bytes per bond, about 58 MB for PB's 440 000 bonds, more
//! than the rest of the file, and every checkpoint rewrites the whole file
//! ([`crate::results`]). Recomputing costs the cells of the broken bonds only: all 28 659
//! facets of a 16³ lattice take 0.09 s on two cores, so PB's whole tessellation would take
//! about 1.5 s and its broken facets, a few per cent of the bonds, a small fraction of that.
//!
//! # References
//!
//! - N. Ray, D. Sokolov, S. Lefebvre, B. Lévy, "Meshless Voronoi on the GPU", ACM
//!   Transactions on Graphics 37(6) (2018), doi:10.1145/3272127.3275092: the tessellation.

use crate::config::RunConfig;
use crate::results::{MeshData, RunMeta};

/// Relative tolerance of the checks of a recomputed 3D facet against the file's measure,
/// and (times `h`) against its centroid.
pub const FACET_CHECK_TOLERANCE: f64 = 1e-9;

/// What the polygons of a [`Facets`] are.
#[derive(Debug, Clone, PartialEq)]
pub enum FacetShape {
    /// The Voronoi facets themselves: segments in 2D, the recomputed polygons in 3D.
    Voronoi,
    /// 3D stand-ins (regular hexagons of the facet's area), because the polygons could not
    /// be recomputed or did not match the file.
    StandIn {
        /// Why the polygons are stand-ins.
        reason: String,
    },
}

/// The polygons of a set of bonds, looked up by bond index.
#[derive(Debug, Clone, PartialEq)]
pub struct Facets {
    /// Voronoi facets or stand-ins.
    pub shape: FacetShape,
    /// The box `[0, extent[d]]` of the lattice when the file's configuration gives it.
    pub extent: Option<[f64; 3]>,
    /// Bond indices, ascending.
    bonds: Vec<usize>,
    /// Polygon `k` is `vertices[offsets[k]..offsets[k + 1]]`.
    offsets: Vec<usize>,
    vertices: Vec<[f64; 3]>,
}

impl Facets {
    /// The vertices of bond `bond`'s facet, if it was requested.
    pub fn polygon(&self, bond: usize) -> Option<&[[f64; 3]]> {
        let k = self.bonds.binary_search(&bond).ok()?;
        Some(&self.vertices[self.offsets[k]..self.offsets[k + 1]])
    }

    /// Number of polygons.
    pub fn len(&self) -> usize {
        self.bonds.len()
    }

    /// Whether there is no polygon.
    pub fn is_empty(&self) -> bool {
        self.bonds.is_empty()
    }

    /// The bonds with a polygon and their vertices, by ascending bond.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &[[f64; 3]])> + '_ {
        self.bonds
            .iter()
            .enumerate()
            .map(|(k, &b)| (b, &self.vertices[self.offsets[k]..self.offsets[k + 1]]))
    }
}

/// The facet polygons of the bonds `bonds` (indices into `mesh.bonds`, any order, repeats
/// allowed) of a result file with metadata `meta`; see the [module documentation](self).
///
/// Never fails: a 3D file whose polygons cannot be recomputed gets stand-ins, with the
/// reason in [`Facets::shape`].
///
/// # Panics
///
/// If `meta.dim` is not 2 or 3, a bond index is out of range or the mesh arrays have
/// different lengths (as [`read_results`](crate::results::read_results) never returns).
///
/// # Example
///
/// ```no_run
/// use crack_driver::facets::{FacetShape, facets_of};
/// let (meta, mesh, _, last) = crack_driver::results::read_results("run.h5".as_ref())?;
/// let broken: Vec<usize> = (0..mesh.bonds.len()).filter(|&b| last.broken[b] != 0).collect();
/// let facets = facets_of(&meta, &mesh, &broken);
/// if let FacetShape::StandIn { reason } = &facets.shape {
///     eprintln!("stand-in facets: {reason}");
/// }
/// # Ok::<(), crack_driver::results::ResultsError>(())
/// ```
#[track_caller]
pub fn facets_of(meta: &RunMeta, mesh: &MeshData, bonds: &[usize]) -> Facets {
    let dim = meta.dim;
    assert!(dim == 2 || dim == 3, "dim = {dim}, expected 2 or 3");
    let nb = mesh.bonds.len();
    assert!(
        mesh.facet_measure.len() == nb
            && mesh.facet_centroid.len() == nb
            && mesh.facet_normal.len() == nb,
        "bond arrays of different lengths"
    );
    let mut bonds = bonds.to_vec();
    bonds.sort_unstable();
    bonds.dedup();
    if let Some(&b) = bonds.last() {
        assert!(b < nb, "bond {b} of {nb}");
    }
    let stored_box = stored_box(meta, mesh);
    let polygons = match (dim, &stored_box) {
        (2, _) => Ok(bonds.iter().map(|&b| segment(mesh, b).to_vec()).collect()),
        (_, Ok(stored)) => voronoi_polygons(mesh, &bonds, stored),
        (_, Err(reason)) => Err(reason.clone()),
    };
    let (shape, polygons) = match polygons {
        Ok(p) => (FacetShape::Voronoi, p),
        Err(reason) => (
            FacetShape::StandIn { reason },
            bonds.iter().map(|&b| hexagon(mesh, b).to_vec()).collect(),
        ),
    };
    let mut offsets = Vec::with_capacity(bonds.len() + 1);
    offsets.push(0);
    let mut vertices = Vec::with_capacity(6 * bonds.len());
    for p in polygons {
        vertices.extend(p);
        offsets.push(vertices.len());
    }
    Facets {
        shape,
        extent: stored_box.ok().map(|s| s.extent),
        bonds,
        offsets,
        vertices,
    }
}

/// The box of a file's stored configuration and the nuclei its facets are recomputed with.
struct StoredBox {
    extent: [f64; 3],
    h: f64,
    /// For a `[geometry]` specimen: every nucleus of the box (the dropped ones still clip
    /// the kept cells), and the box index of each of the file's particles.
    whole: Option<(Vec<[f64; 3]>, Vec<u32>)>,
}

/// The box extent and cell size of the file's stored configuration, checked against its
/// nuclei; for a specimen cut from the box by a shape, the box's nuclei regenerated from
/// the seed and checked bit for bit against the file's.
fn stored_box(meta: &RunMeta, mesh: &MeshData) -> Result<StoredBox, String> {
    let config: RunConfig = toml::from_str(&meta.config_toml)
        .map_err(|e| format!("the file has no readable run configuration ({e})"))?;
    let p = &config.problem;
    let dim = meta.dim as usize;
    if p.dim != dim || p.cells.len() != dim || !(p.h.is_finite() && p.h > 0.0) {
        return Err(format!(
            "the configuration's box (dim {}, cells {:?}, h {}) does not fit a {dim}D file",
            p.dim, p.cells, p.h
        ));
    }
    let mut extent = [0.0; 3];
    for d in 0..dim {
        extent[d] = f64::from(p.cells[d]) * p.h;
    }
    let count: u64 = p.cells.iter().map(|&c| u64::from(c)).product();
    if config.geometry.is_box() {
        if count != mesh.nuclei.len() as u64 {
            return Err(format!(
                "the configuration's {count} cells are not the file's {} particles",
                mesh.nuclei.len()
            ));
        }
        return Ok(StoredBox {
            extent,
            h: p.h,
            whole: None,
        });
    }
    let mut cells = [1u32; 3];
    cells[..dim].copy_from_slice(&p.cells);
    let spec = lattice_mesh::BoxSpec {
        dim,
        cells,
        h: p.h,
        disorder: p.disorder,
        seed: p.seed,
    };
    let all = lattice_mesh::box_nuclei(&spec).map_err(|e| e.to_string())?;
    let index: Vec<u32> = (0..all.len() as u32)
        .filter(|&q| config.geometry.contains(all[q as usize]))
        .collect();
    let same = index.len() == mesh.nuclei.len()
        && index
            .iter()
            .zip(&mesh.nuclei)
            .all(|(&q, x)| all[q as usize] == *x);
    if !same {
        return Err(
            "the file's nuclei are not those of its configuration's box inside its geometry".into(),
        );
    }
    Ok(StoredBox {
        extent,
        h: p.h,
        whole: Some((all, index)),
    })
}

/// The recomputed 3D polygons of `bonds`, checked against the file's measures and centroids.
fn voronoi_polygons(
    mesh: &MeshData,
    bonds: &[usize],
    stored: &StoredBox,
) -> Result<Vec<Vec<[f64; 3]>>, String> {
    let (extent, h) = (stored.extent, stored.h);
    let (nuclei, pairs): (&[[f64; 3]], Vec<[u32; 2]>) = match &stored.whole {
        None => (&mesh.nuclei, bonds.iter().map(|&b| mesh.bonds[b]).collect()),
        Some((all, index)) => (
            all,
            bonds
                .iter()
                .map(|&b| mesh.bonds[b].map(|p| index[p as usize]))
                .collect(),
        ),
    };
    let polygons = lattice_mesh::facet_polygons(extent, nuclei, &pairs)
        .map_err(|e| format!("the facets cannot be recomputed: {e}"))?;
    for (&b, polygon) in bonds.iter().zip(&polygons) {
        let (area, centroid) = area_centroid(polygon);
        let measure = mesh.facet_measure[b];
        let off: f64 = (0..3)
            .map(|d| (centroid[d] - mesh.facet_centroid[b][d]).powi(2))
            .sum::<f64>()
            .sqrt();
        // A sliver of nearly cospherical nuclei has its vertices only to the rounding of
        // nearly parallel planes: its area is checked against h², its centroid within
        // 1e-9·h scaled by h / √area.
        let sliver = (h * h / measure.max(f64::MIN_POSITIVE)).sqrt().max(1.0);
        if (area - measure).abs() > FACET_CHECK_TOLERANCE * measure.max(h * h)
            || off > FACET_CHECK_TOLERANCE * h * sliver
        {
            return Err(format!(
                "the recomputed facet of bond {b} has area {area} and centroid {centroid:?}, \
                 the file {measure} and {:?}: the file's mesh is not the Voronoi tessellation \
                 of its nuclei in the configured box",
                mesh.facet_centroid[b]
            ));
        }
    }
    Ok(polygons)
}

/// Area and area centroid of a planar convex polygon, by the triangle fan from its first
/// vertex (area 0 and the mean of the vertices when the fan has no area).
pub fn area_centroid(polygon: &[[f64; 3]]) -> (f64, [f64; 3]) {
    let Some(&o) = polygon.first() else {
        return (0.0, [0.0; 3]);
    };
    let (mut area, mut weighted) = (0.0, [0.0; 3]);
    for k in 1..polygon.len().saturating_sub(1) {
        let a = 0.5 * norm(cross(sub(polygon[k], o), sub(polygon[k + 1], o)));
        for d in 0..3 {
            weighted[d] += a * (o[d] + polygon[k][d] + polygon[k + 1][d]) / 3.0;
        }
        area += a;
    }
    if area > 0.0 {
        (area, weighted.map(|x| x / area))
    } else {
        let n = polygon.len() as f64;
        let mean = std::array::from_fn(|d| polygon.iter().map(|p| p[d]).sum::<f64>() / n);
        (0.0, mean)
    }
}

/// The 2D facet of bond `b`: `c ± (ℓ/2)·t`.
fn segment(mesh: &MeshData, b: usize) -> [[f64; 3]; 2] {
    let (c, n) = (mesh.facet_centroid[b], mesh.facet_normal[b]);
    let half = 0.5 * mesh.facet_measure[b];
    let (tx, ty) = (-n[1], n[0]);
    [
        [c[0] - half * tx, c[1] - half * ty, 0.0],
        [c[0] + half * tx, c[1] + half * ty, 0.0],
    ]
}

/// The 3D stand-in of bond `b`: a regular hexagon of the facet's area about its centroid,
/// counterclockwise about its normal.
fn hexagon(mesh: &MeshData, b: usize) -> [[f64; 3]; 6] {
    let (c, n) = (mesh.facet_centroid[b], mesh.facet_normal[b]);
    let (t1, t2) = tangents(n);
    // Area of a regular hexagon of circumradius r: (3√3/2) r².
    let r = (2.0 * mesh.facet_measure[b].max(0.0) / (3.0 * 3f64.sqrt())).sqrt();
    std::array::from_fn(|k| {
        let (s, co) = (std::f64::consts::FRAC_PI_3 * k as f64).sin_cos();
        std::array::from_fn(|i| c[i] + r * (co * t1[i] + s * t2[i]))
    })
}

/// Two unit vectors `t1, t2` with `(t1, t2, n)` a right-handed orthonormal basis.
fn tangents(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let len = norm(n);
    let n = if len > 0.0 {
        n.map(|x| x / len)
    } else {
        [0.0, 0.0, 1.0]
    };
    // Cross with the axis least aligned with n, for a well-conditioned first tangent.
    let k = (0..3)
        .min_by(|&i, &j| n[i].abs().total_cmp(&n[j].abs()))
        .unwrap_or(0);
    let mut e = [0.0; 3];
    e[k] = 1.0;
    let t1 = cross(n, e);
    let t1 = t1.map(|x| x / norm(t1));
    (t1, cross(n, t1))
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| a[k] - b[k])
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_bond(n: [f64; 3], c: [f64; 3], measure: f64) -> MeshData {
        MeshData {
            nuclei: vec![[0.0; 3], n],
            cell_measure: vec![1.0; 2],
            bonds: vec![[0, 1]],
            facet_measure: vec![measure],
            facet_centroid: vec![c],
            facet_normal: vec![n],
            strength_factor: Vec::new(),
        }
    }

    /// A result file's metadata and mesh for the built-in problem `name` at `cells`, as a run
    /// writes them (without notches).
    fn stored(name: &str, cells: &[u32]) -> (RunMeta, MeshData, lattice_mesh::Lattice) {
        let mut config = RunConfig::builtin(name).unwrap();
        config.scale_cells(cells).unwrap();
        let p = &config.problem;
        let mut c = [1u32; 3];
        c[..p.dim].copy_from_slice(&p.cells);
        let spec = lattice_mesh::BoxSpec {
            dim: p.dim,
            cells: c,
            h: p.h,
            disorder: p.disorder,
            seed: p.seed,
        };
        let l = lattice_mesh::generate(&spec).unwrap();
        let meta = RunMeta {
            dim: p.dim as u32,
            config_toml: config.to_toml(),
            ..RunMeta::default()
        };
        let mesh = MeshData {
            nuclei: l.nuclei.clone(),
            cell_measure: l.cell_measure.clone(),
            bonds: l.bonds.iter().map(|b| [b.i, b.j]).collect(),
            facet_measure: l.bonds.iter().map(|b| b.facet_measure).collect(),
            facet_centroid: l.bonds.iter().map(|b| b.facet_centroid).collect(),
            facet_normal: l.bonds.iter().map(|b| b.normal).collect(),
            strength_factor: Vec::new(),
        };
        (meta, mesh, l)
    }

    fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
        norm(sub(a, b))
    }

    /// The distance from `x` to the nearest nucleus, and how many nuclei are within `tol` of it.
    fn nearest(nuclei: &[[f64; 3]], x: [f64; 3], tol: f64) -> (f64, usize) {
        let d: Vec<f64> = nuclei.iter().map(|&q| dist(x, q)).collect();
        let m = d.iter().copied().fold(f64::INFINITY, f64::min);
        (m, d.iter().filter(|&&v| v <= m + tol).count())
    }

    /// 2D: each end of a segment is a Voronoi vertex: nearest to the bond's two nuclei (and
    /// no other one nearer) and either on the box boundary or as near to a third nucleus.
    #[test]
    fn segments_2d_are_voronoi_edges() {
        let (meta, mesh, l) = stored("p0", &[9, 7]);
        let all: Vec<usize> = (0..mesh.bonds.len()).collect();
        let f = facets_of(&meta, &mesh, &all);
        assert_eq!(f.shape, FacetShape::Voronoi);
        assert_eq!(f.len(), mesh.bonds.len());
        let tol = 1e-9;
        for (b, s) in f.iter() {
            assert_eq!(s.len(), 2);
            let length = dist(s[0], s[1]);
            assert!((length - mesh.facet_measure[b]).abs() <= 1e-12 * length);
            let [i, j] = mesh.bonds[b].map(|x| x as usize);
            for &e in s {
                let (di, dj) = (dist(e, l.nuclei[i]), dist(e, l.nuclei[j]));
                let (m, count) = nearest(&l.nuclei, e, tol);
                assert!(
                    (di - dj).abs() < tol && (di - m).abs() < tol,
                    "bond {b}: end {e:?}"
                );
                let on_side = (0..2).any(|d| e[d].abs() < tol || (e[d] - l.extent[d]).abs() < tol);
                assert!(
                    on_side || count >= 3,
                    "bond {b}: end {e:?} is not a Voronoi vertex"
                );
            }
        }
    }

    /// 3D: the polygons of a configured file are the Voronoi faces: area and centroid as
    /// stored, vertices on the bisector, in the box, nearest to the two nuclei.
    #[test]
    fn polygons_3d_match_the_stored_facets() {
        let (meta, mesh, l) = stored("pb", &[4, 4, 3]);
        let some: Vec<usize> = (0..mesh.bonds.len()).step_by(3).chain([5, 5, 0]).collect();
        let f = facets_of(&meta, &mesh, &some);
        assert_eq!(f.shape, FacetShape::Voronoi);
        assert_eq!(f.extent, Some(l.extent));
        assert_eq!(
            f.len(),
            mesh.bonds.len().div_ceil(3) + 1,
            "sorted, repeats merged"
        );
        assert!(f.polygon(1).is_none());
        let tol = 1e-9;
        for (b, polygon) in f.iter() {
            let (area, c) = area_centroid(polygon);
            let measure = mesh.facet_measure[b];
            assert!(
                (area - measure).abs() <= 1e-9 * measure,
                "bond {b}: {area} vs {measure}"
            );
            assert!(dist(c, mesh.facet_centroid[b]) <= tol, "bond {b}: centroid");
            let [i, j] = mesh.bonds[b].map(|x| x as usize);
            for &v in polygon {
                let (di, dj) = (dist(v, l.nuclei[i]), dist(v, l.nuclei[j]));
                assert!(
                    (di - dj).abs() < tol,
                    "bond {b}: vertex {v:?} off the bisector"
                );
                assert!((di - nearest(&l.nuclei, v, tol).0).abs() < tol);
                assert!((0..3).all(|d| (-tol..=l.extent[d] + tol).contains(&v[d])));
            }
        }
    }

    /// Without a configuration, or with one whose box does not fit, the 3D facets are
    /// stand-ins and say why.
    #[test]
    fn unusable_configurations_give_stand_ins() {
        let (meta, mesh, _) = stored("pb", &[3, 3, 3]);
        // All bonds: with a wrong box, at least the facets on its upper sides change.
        let bonds: Vec<usize> = (0..mesh.bonds.len()).collect();
        let stand_in = |meta: &RunMeta, why: &str| {
            let f = facets_of(meta, &mesh, &bonds);
            match &f.shape {
                FacetShape::StandIn { reason } => assert!(reason.contains(why), "{reason}"),
                other => panic!("expected stand-ins, got {other:?}"),
            }
            for &b in &bonds {
                assert_eq!(f.polygon(b).unwrap(), hexagon(&mesh, b).as_slice());
            }
            f
        };
        let none = RunMeta {
            config_toml: String::new(),
            ..meta.clone()
        };
        assert_eq!(
            stand_in(&none, "no readable run configuration").extent,
            None
        );
        // Cells of size 2 instead of 1: the nuclei sit in the lower corner of the box.
        let wrong_h = RunMeta {
            config_toml: meta.config_toml.replace("h = 1.0", "h = 2.0"),
            ..meta.clone()
        };
        assert_ne!(wrong_h.config_toml, meta.config_toml);
        stand_in(&wrong_h, "is not the Voronoi tessellation");
        let wrong_cells = RunMeta {
            config_toml: meta
                .config_toml
                .replace("cells = [3, 3, 3]", "cells = [3, 3, 4]"),
            ..meta.clone()
        };
        assert_ne!(wrong_cells.config_toml, meta.config_toml);
        stand_in(&wrong_cells, "are not the file's 27 particles");
    }

    #[test]
    fn hexagon_has_the_facet_area_and_lies_in_its_plane() {
        let n = [0.3, -0.5, 0.8].map(|x: f64| x / (0.98f64).sqrt());
        let c = [1.0, 2.0, 3.0];
        let hex = hexagon(&one_bond(n, c, 2.5), 0);
        let (area, centroid) = area_centroid(&hex);
        assert!((area - 2.5).abs() < 1e-12, "area {area}");
        assert!(norm(sub(centroid, c)) < 1e-12);
        for p in &hex {
            let dot: f64 = (0..3).map(|i| (p[i] - c[i]) * n[i]).sum();
            assert!(dot.abs() < 1e-12, "corner off the plane by {dot}");
        }
    }

    #[test]
    fn area_centroid_of_known_polygons() {
        // A 2 × 1 rectangle in the plane x = 1, and a right triangle.
        let rect = [
            [1.0, 0.0, 0.0],
            [1.0, 2.0, 0.0],
            [1.0, 2.0, 1.0],
            [1.0, 0.0, 1.0],
        ];
        let (a, c) = area_centroid(&rect);
        assert!((a - 2.0).abs() < 1e-15 && norm(sub(c, [1.0, 1.0, 0.5])) < 1e-15);
        let tri = [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 3.0, 0.0]];
        let (a, c) = area_centroid(&tri);
        assert!((a - 4.5).abs() < 1e-15 && norm(sub(c, [1.0, 1.0, 0.0])) < 1e-15);
        assert_eq!(area_centroid(&[]).0, 0.0);
    }
}
