//! 3D (and 2D) Voronoi tessellation clipped to the box, with `meshless_voronoi`.
//!
//! `meshless_voronoi` (Ray, Sokolov, Lefebvre & Lévy 2018, "Meshless Voronoi on the GPU",
//! doi:10.1145/3272127.3275092) builds every cell independently by clipping it with the
//! half-spaces of its nearest nuclei and of the box, with arbitrary-precision predicates for
//! degenerate (cospherical) configurations. It reports cell volumes and, once per pair,
//! the faces with area and centroid; faces clipped by the box have no right neighbour; their
//! centroids give the box side, hence the boundary mask.
//!
//! It is the 3D backend; its 2D mode (z-width 1, so volumes are areas and face areas are
//! edge lengths) serves as an independent check of the `voronator` backend.
//!
//! # Commentary
//!
//! The library may panic on inputs it cannot handle; the panic is caught and returned as
//! [`MeshError::Tessellation`] (the default panic hook still prints it to stderr).

use std::panic::{AssertUnwindSafe, catch_unwind};

use glam::DVec3;
use meshless_voronoi::{Dimensionality, Voronoi};

use crate::lattice::{RawFacet, RawTessellation, facet_threshold};
use crate::{BoxSpec, Face, MeshError};

/// Tessellates `nuclei` in the box of `spec`, in `spec.dim` dimensions.
pub(crate) fn tessellate(
    spec: &BoxSpec,
    nuclei: &[[f64; 3]],
) -> Result<RawTessellation, MeshError> {
    let n = nuclei.len();
    let extent = spec.extent();
    let generators: Vec<DVec3> = nuclei.iter().map(|&p| DVec3::from_array(p)).collect();
    let dimensionality = if spec.dim == 2 {
        Dimensionality::TwoD
    } else {
        Dimensionality::ThreeD
    };
    let voronoi = catch_unwind(AssertUnwindSafe(|| {
        Voronoi::build(
            &generators,
            DVec3::ZERO,
            DVec3::from_array(extent),
            dimensionality,
            false,
        )
    }))
    .map_err(panicked)?;

    if voronoi.cells().len() != n {
        return Err(MeshError::Tessellation(format!(
            "meshless_voronoi returned {} cells for {n} nuclei",
            voronoi.cells().len()
        )));
    }
    let cell_measure: Vec<f64> = voronoi.cells().iter().map(|c| c.volume()).collect();
    let threshold = facet_threshold(spec);
    let mut boundary = vec![0u8; n];
    let mut facets = Vec::with_capacity(voronoi.faces().len());
    for face in voronoi.faces() {
        let left = face.left();
        if left >= n {
            return Err(MeshError::Tessellation(format!(
                "meshless_voronoi face refers to cell {left} of {n}"
            )));
        }
        let mut centroid = face.centroid().to_array();
        if spec.dim == 2 {
            centroid[2] = 0.0;
        }
        match face.right() {
            Some(right) => facets.push(RawFacet {
                i: left as u32,
                j: u32::try_from(right).map_err(|_| {
                    MeshError::Tessellation(format!("face neighbour {right} out of range"))
                })?,
                measure: face.area(),
                centroid,
            }),
            None if face.area() > threshold => {
                boundary[left] |= 1 << box_face(centroid, spec)? as u8;
            }
            None => {}
        }
    }
    Ok(RawTessellation {
        cell_measure,
        boundary,
        facets,
    })
}

/// The error for a panic of `meshless_voronoi` caught with `catch_unwind`.
pub(crate) fn panicked(payload: Box<dyn std::any::Any + Send>) -> MeshError {
    let msg = payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_owned());
    MeshError::Tessellation(format!("meshless_voronoi panicked: {msg}"))
}

/// The box side a boundary face lies on, found from its centroid.
///
/// The centroid rather than the normal is used because it does not depend on the
/// library's orientation convention (its clipping normals point into the cell).
fn box_face(centroid: [f64; 3], spec: &BoxSpec) -> Result<Face, MeshError> {
    const SIDES: [[Face; 2]; 3] = [
        [Face::XMin, Face::XMax],
        [Face::YMin, Face::YMax],
        [Face::ZMin, Face::ZMax],
    ];
    let extent = spec.extent();
    let mut best = (f64::INFINITY, Face::XMin);
    for d in 0..spec.dim {
        for (side, at) in [(0, 0.0), (1, extent[d])] {
            let gap = (centroid[d] - at).abs();
            if gap < best.0 {
                best = (gap, SIDES[d][side]);
            }
        }
    }
    if best.0 > 1e-9 * spec.h {
        return Err(MeshError::Tessellation(format!(
            "boundary face with centroid {centroid:?} is not on a side of the box"
        )));
    }
    Ok(best.1)
}

#[cfg(test)]
mod tests {
    use super::tessellate;
    use crate::BoxSpec;
    use crate::lattice::facet_threshold;

    /// On a regular cubic grid, edge and corner neighbours touch along a segment or at a
    /// point; any raw facet the library reports for them must be below the threshold.
    #[test]
    fn cubic_grid_non_face_neighbours_are_negligible() {
        let spec = BoxSpec {
            dim: 3,
            cells: [4, 3, 3],
            h: 0.1,
            disorder: 0.0,
            seed: 0,
        };
        let n = spec.validate().unwrap();
        let nuclei = crate::nuclei::grid_nuclei(&spec, n);
        let raw = tessellate(&spec, &nuclei).unwrap();
        let threshold = facet_threshold(&spec);
        let (nx, nxy) = (spec.cells[0], spec.cells[0] * spec.cells[1]);
        for f in &raw.facets {
            let d = f.i.abs_diff(f.j);
            if d == 1 || d == nx || d == nxy {
                assert!((f.measure - spec.h * spec.h).abs() < 1e-12, "face {f:?}");
            } else {
                assert!(f.measure <= threshold, "non-face neighbour facet {f:?}");
            }
        }
    }
}
