//! The polygons of the facets of a 3D lattice, from `meshless_voronoi`'s cell vertices.
//!
//! A [`Lattice`](crate::Lattice) keeps each facet's measure, centroid and normal, which is
//! what the mechanics needs; drawing a crack surface needs the facet polygon itself.
//! [`facet_polygons`] computes it on demand from the nuclei and the box: the facet of the
//! pair (i, j) is the face of Voronoi cell `min(i, j)` that lies on the bisector plane of the
//! two nuclei, a planar convex polygon. Only the cells of the requested facets are built
//! (`meshless_voronoi`'s partial construction; the other nuclei still clip them), so the cost
//! grows with the number of facets asked for, not with the size of the lattice.
//!
//! The cells are built as [`generate`](crate::generate) builds them: the same library call on
//! the same nuclei and box, each cell clipped by its nearest nuclei with exact predicates,
//! independently of the other cells and of the thread that builds it. The polygon of a bond
//! is therefore the face whose area and centroid the lattice stores (the lattice's face
//! integrals are taken from the cell of the smaller index, as here).
//!
//! `meshless_voronoi` lists the vertices of a face in cyclic order. They are returned
//! counterclockwise about the normal from the pair's first particle to its second, and a
//! vertex closer than `1e-12 · max extent` to the previous kept one is dropped: cospherical
//! nuclei (a regular grid) give several copies of one corner, one per triple of planes
//! through it.
//!
//! # References
//!
//! - N. Ray, D. Sokolov, S. Lefebvre, B. Lévy, "Meshless Voronoi on the GPU", ACM
//!   Transactions on Graphics 37(6) (2018), doi:10.1145/3272127.3275092, section 3 (a cell
//!   as the intersection of the half-spaces of its nearest nuclei, with its vertices as the
//!   dual triples of planes).

use std::panic::{AssertUnwindSafe, catch_unwind};

use glam::DVec3;
use meshless_voronoi::{Dimensionality, VoronoiIntegrator};

use crate::MeshError;
use crate::meshless::panicked;

/// Relative distance (to the largest box side) below which consecutive face vertices are one.
const DUPLICATE_VERTEX: f64 = 1e-12;

/// The polygon of the facet shared by the Voronoi cells of `pairs[k] = [a, b]`, for each
/// `k`, in the 3D tessellation of `nuclei` clipped to the box `[0, extent[0]] × [0,
/// extent[1]] × [0, extent[2]]`.
///
/// `nuclei` and `extent` are those of a 3D [`Lattice`](crate::Lattice) (`lattice.nuclei`,
/// `lattice.extent`), or of a stored copy of it. Only the cells `min(a, b)` are built (the
/// other nuclei still clip them), so the cost grows with the number of pairs, not with the
/// lattice. Each polygon is the face of cell `min(a, b)` on the bisector plane of the two
/// nuclei, the face whose area and centroid [`generate`](crate::generate) stores, with its
/// vertices counterclockwise about the direction from nucleus `a` to nucleus `b` and
/// repeated corners (cospherical nuclei) merged. A 2D facet needs no such call: it is
/// the segment of length `facet_measure` through `facet_centroid`, perpendicular to `normal`.
///
/// # Errors
///
/// - [`MeshError::InvalidSpec`] if an `extent` is not finite and > 0, a nucleus is not
///   finite and inside the box, or a pair names a particle out of range or twice;
/// - [`MeshError::Tessellation`] if the two cells of a pair share no facet, or
///   `meshless_voronoi` fails.
///
/// # Example
///
/// ```
/// use lattice_mesh::{facet_polygons, generate, BoxSpec};
///
/// let spec = BoxSpec { dim: 3, cells: [3, 3, 3], h: 1.0, disorder: 0.8, seed: 7 };
/// let lattice = generate(&spec)?;
/// let pairs: Vec<[u32; 2]> = lattice.bonds.iter().map(|b| [b.i, b.j]).collect();
/// let polygons = facet_polygons(lattice.extent, &lattice.nuclei, &pairs)?;
/// for (polygon, bond) in polygons.iter().zip(&lattice.bonds) {
///     // The vertices are equidistant from the two nuclei: on their bisector plane.
///     let dist = |p: &[f64; 3], q: [f64; 3]| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>();
///     for v in polygon {
///         let (di, dj) = (dist(v, lattice.nuclei[bond.i as usize]), dist(v, lattice.nuclei[bond.j as usize]));
///         assert!((di - dj).abs() < 1e-9);
///     }
/// }
/// # Ok::<(), lattice_mesh::MeshError>(())
/// ```
pub fn facet_polygons(
    extent: [f64; 3],
    nuclei: &[[f64; 3]],
    pairs: &[[u32; 2]],
) -> Result<Vec<Vec<[f64; 3]>>, MeshError> {
    check_input(extent, nuclei, pairs)?;
    let generators: Vec<DVec3> = nuclei.iter().map(|&p| DVec3::from_array(p)).collect();
    let mut mask = vec![false; nuclei.len()];
    for &[a, b] in pairs {
        mask[a.min(b) as usize] = true;
    }
    let integrator = catch_unwind(AssertUnwindSafe(|| {
        VoronoiIntegrator::build(
            &generators,
            Some(&mask),
            DVec3::ZERO,
            DVec3::from_array(extent),
            Dimensionality::ThreeD,
            false,
        )
        .with_faces()
    }))
    .map_err(panicked)?;

    let tolerance = DUPLICATE_VERTEX * extent.iter().fold(0.0f64, |m, &e| m.max(e));
    pairs
        .iter()
        .map(|&[a, b]| {
            let (lo, hi) = (a.min(b) as usize, a.max(b) as usize);
            let no_facet =
                || MeshError::Tessellation(format!("cells {a} and {b} share no Voronoi facet"));
            let cell = integrator.get_cell_at(lo).ok_or_else(no_facet)?;
            let face = (0..cell.face_count())
                .find(|&f| cell.neighbour(f) == Some(hi))
                .ok_or_else(no_facet)?;
            let mut polygon: Vec<[f64; 3]> = Vec::with_capacity(cell.face_vertex_count(face));
            for &v in cell.face_vertices(face) {
                let p = cell.vertices[v].loc.to_array();
                if polygon.last().is_none_or(|&q| distance(p, q) > tolerance) {
                    polygon.push(p);
                }
            }
            while polygon.len() > 1 && distance(polygon[0], polygon[polygon.len() - 1]) <= tolerance
            {
                polygon.pop();
            }
            let along: [f64; 3] =
                std::array::from_fn(|k| nuclei[b as usize][k] - nuclei[a as usize][k]);
            if dot(vector_area(&polygon), along) < 0.0 {
                polygon.reverse();
            }
            Ok(polygon)
        })
        .collect()
}

fn check_input(extent: [f64; 3], nuclei: &[[f64; 3]], pairs: &[[u32; 2]]) -> Result<(), MeshError> {
    let invalid = |msg: String| Err(MeshError::InvalidSpec(msg));
    if let Some(d) = (0..3).find(|&d| !(extent[d].is_finite() && extent[d] > 0.0)) {
        return invalid(format!(
            "facet polygons: extent[{d}] = {} must be finite and > 0 (3D boxes only)",
            extent[d]
        ));
    }
    if let Some(p) = nuclei
        .iter()
        .position(|x| (0..3).any(|d| !(0.0..=extent[d]).contains(&x[d])))
    {
        return invalid(format!(
            "facet polygons: nucleus {p} at {:?} is not inside the box {extent:?}",
            nuclei[p]
        ));
    }
    let n = nuclei.len();
    if let Some(&[a, b]) = pairs
        .iter()
        .find(|&&[a, b]| a == b || a as usize >= n || b as usize >= n)
    {
        return invalid(format!(
            "facet polygons: pair [{a}, {b}] is not two distinct particles of {n}"
        ));
    }
    Ok(())
}

/// The vector area `½ Σ (v_k − v_0) × (v_(k+1) − v_0)` of a closed polygon: its norm is the
/// area of a planar polygon and its direction the normal about which the vertices turn
/// counterclockwise.
fn vector_area(polygon: &[[f64; 3]]) -> [f64; 3] {
    let mut s = [0.0; 3];
    let Some(&o) = polygon.first() else {
        return s;
    };
    // About the first vertex rather than the origin, to keep the rounding at the facet's scale.
    for k in 1..polygon.len().saturating_sub(1) {
        let u: [f64; 3] = std::array::from_fn(|d| polygon[k][d] - o[d]);
        let v: [f64; 3] = std::array::from_fn(|d| polygon[k + 1][d] - o[d]);
        let c = cross(u, v);
        (0..3).for_each(|d| s[d] += 0.5 * c[d]);
    }
    s
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d: [f64; 3] = std::array::from_fn(|k| a[k] - b[k]);
    dot(d, d).sqrt()
}
