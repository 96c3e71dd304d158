//! Checks of `facet_polygons` against the stored facet integrals and against the definition
//! of a Voronoi face, tested by brute force over all nuclei (independent of the library).

use lattice_mesh::{BoxSpec, Lattice, MeshError, facet_polygons, generate};

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| a[k] - b[k])
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| a[k] * b[k]).sum()
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    dot(d, d).sqrt()
}

/// Vector area and area centroid of a polygon, by the triangle fan from its first vertex.
fn area_and_centroid(p: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut s = [0.0; 3];
    let mut c = [0.0; 3];
    let mut total = 0.0;
    for k in 1..p.len() - 1 {
        let t = cross(sub(p[k], p[0]), sub(p[k + 1], p[0]));
        let a = 0.5 * dot(t, t).sqrt();
        for d in 0..3 {
            s[d] += 0.5 * t[d];
            c[d] += a * (p[0][d] + p[k][d] + p[k + 1][d]) / 3.0;
        }
        total += a;
    }
    (s, c.map(|x| x / total))
}

fn pairs(l: &Lattice) -> Vec<[u32; 2]> {
    l.bonds.iter().map(|b| [b.i, b.j]).collect()
}

#[test]
fn polygons_are_the_voronoi_faces_of_the_bonds() {
    let h = 0.7;
    let spec = BoxSpec {
        dim: 3,
        cells: [5, 4, 4],
        h,
        disorder: 1.0,
        seed: 3,
    };
    let l = generate(&spec).unwrap();
    let polygons = facet_polygons(l.extent, &l.nuclei, &pairs(&l)).unwrap();
    assert_eq!(polygons.len(), l.bonds.len());
    let tol = 1e-9 * h;
    for (poly, b) in polygons.iter().zip(&l.bonds) {
        assert!(poly.len() >= 3, "bond {b:?}: {} vertices", poly.len());
        let (xi, xj) = (l.nuclei[b.i as usize], l.nuclei[b.j as usize]);
        let (s, c) = area_and_centroid(poly);
        let area = dot(s, s).sqrt();
        assert!(
            (area - b.facet_measure).abs() <= 1e-9 * b.facet_measure,
            "bond ({}, {}): polygon area {area}, stored {} (relative 1e-9)",
            b.i,
            b.j,
            b.facet_measure
        );
        assert!(
            dist(c, b.facet_centroid) <= tol,
            "bond ({}, {}): centroid {c:?}, stored {:?}",
            b.i,
            b.j,
            b.facet_centroid
        );
        // Counterclockwise about the normal from i to j, and convex.
        assert!(dot(s, b.normal) > 0.0, "orientation");
        for k in 0..poly.len() {
            let (p, q, r) = (
                poly[k],
                poly[(k + 1) % poly.len()],
                poly[(k + 2) % poly.len()],
            );
            let turn = dot(cross(sub(q, p), sub(r, q)), b.normal);
            assert!(turn >= -tol * h, "bond ({}, {}): reflex vertex", b.i, b.j);
        }
        for &v in poly {
            // On the bisector plane, inside the box, and no nucleus nearer than i and j.
            let (di, dj) = (dist(v, xi), dist(v, xj));
            assert!((di - dj).abs() <= tol, "vertex {v:?} off the bisector");
            for d in 0..3 {
                assert!(
                    (-tol..=l.extent[d] + tol).contains(&v[d]),
                    "vertex {v:?} outside the box"
                );
            }
            let nearest = l
                .nuclei
                .iter()
                .map(|&x| dist(v, x))
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest >= di - tol,
                "vertex {v:?} of bond ({}, {}) is nearer to another nucleus",
                b.i,
                b.j
            );
        }
    }
}

#[test]
fn regular_grid_facets_are_squares() {
    let h = 0.5;
    let spec = BoxSpec {
        dim: 3,
        cells: [3, 3, 3],
        h,
        disorder: 0.0,
        seed: 0,
    };
    let l = generate(&spec).unwrap();
    let polygons = facet_polygons(l.extent, &l.nuclei, &pairs(&l)).unwrap();
    for (poly, b) in polygons.iter().zip(&l.bonds) {
        // The square of side h centred at the bond midpoint, perpendicular to the bond axis.
        let axis = (0..3).find(|&d| b.normal[d] > 0.5).unwrap();
        let (xi, xj) = (l.nuclei[b.i as usize], l.nuclei[b.j as usize]);
        let mid: [f64; 3] = std::array::from_fn(|d| 0.5 * (xi[d] + xj[d]));
        assert_eq!(poly.len(), 4, "bond {b:?}: {poly:?}");
        for v in poly {
            for d in 0..3 {
                let off = (v[d] - mid[d]).abs();
                let expected = if d == axis { 0.0 } else { 0.5 * h };
                assert!((off - expected).abs() < 1e-12, "bond {b:?}: corner {v:?}");
            }
        }
    }
}

#[test]
fn a_subset_and_a_reversed_pair_give_the_same_faces() {
    let spec = BoxSpec {
        dim: 3,
        cells: [4, 4, 3],
        h: 1.0,
        disorder: 0.9,
        seed: 11,
    };
    let l = generate(&spec).unwrap();
    let all = facet_polygons(l.extent, &l.nuclei, &pairs(&l)).unwrap();
    let picked = [7usize, 0, l.bonds.len() - 1, 40];
    let subset: Vec<[u32; 2]> = picked
        .iter()
        .map(|&k| [l.bonds[k].j, l.bonds[k].i])
        .collect();
    let some = facet_polygons(l.extent, &l.nuclei, &subset).unwrap();
    for (k, poly) in picked.iter().zip(&some) {
        let mut reversed = all[*k].clone();
        reversed.reverse();
        // Same cyclic sequence, the other way round.
        let shift = reversed.iter().position(|v| v == &poly[0]).unwrap();
        reversed.rotate_left(shift);
        assert_eq!(&reversed, poly, "bond {k}");
    }
}

#[test]
fn bad_input_is_an_error() {
    let spec = BoxSpec {
        dim: 3,
        cells: [3, 3, 3],
        h: 1.0,
        disorder: 1.0,
        seed: 1,
    };
    let l = generate(&spec).unwrap();
    let invalid = |r: Result<Vec<Vec<[f64; 3]>>, MeshError>| {
        assert!(matches!(r, Err(MeshError::InvalidSpec(_))), "{r:?}");
    };
    invalid(facet_polygons([3.0, 3.0, 0.0], &l.nuclei, &[[0, 1]]));
    invalid(facet_polygons([3.0, f64::NAN, 3.0], &l.nuclei, &[[0, 1]]));
    invalid(facet_polygons([2.0, 3.0, 3.0], &l.nuclei, &[[0, 1]]));
    invalid(facet_polygons(l.extent, &l.nuclei, &[[0, 27]]));
    invalid(facet_polygons(l.extent, &l.nuclei, &[[4, 4]]));
    // Opposite corners of the box are no neighbours.
    match facet_polygons(l.extent, &l.nuclei, &[[0, 26]]) {
        Err(MeshError::Tessellation(msg)) => assert!(msg.contains("share no"), "{msg}"),
        other => panic!("expected a Tessellation error, got {other:?}"),
    }
    assert_eq!(facet_polygons(l.extent, &l.nuclei, &[]).unwrap().len(), 0);
}
