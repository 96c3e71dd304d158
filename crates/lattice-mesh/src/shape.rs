//! Specimen shapes: unions and differences of primitives, and the lattice they cut from
//! the box.
//!
//! A specimen that is not a box (a disc, an L-shaped panel, a notched beam) is described
//! by a [`Shape`]: the union of its `union` primitives (the whole box when there is none)
//! minus the union of its `difference` primitives. The lattice of such a specimen is the
//! box lattice of [`generate`](crate::generate) restricted to the particles whose nucleus
//! lies in the shape ([`Lattice::retain`]): the tessellation is that of all the box's
//! nuclei, so the kept particles keep their cells and facets unchanged, and two particles
//! are bonded only when their cells touch inside the box's tessellation. A concave corner
//! (the L-panel's) therefore joins nothing across the removed region.
//!
//! A boundary cell is kept whole or dropped whole, by its nucleus: the specimen's outline
//! is the union of the kept cells, a jagged version of the shape's within one cell. Cells
//! that stick out and cells that are missing compensate on average, so the kept cells'
//! measures sum to the shape's measure within `O(h / L)` relative (the boundary's measure
//! times `h`), shrinking with the cell size (tested).
//!
//! Coordinates are those of the box, `[0, nx·h] × [0, ny·h] (× [0, nz·h])`; a primitive
//! takes `dim` coordinates per point. A point on a primitive's boundary is inside it.

use serde::{Deserialize, Serialize};

use crate::Lattice;

/// A region of space. A point on its boundary is inside.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Primitive {
    /// The axis-aligned box `min ≤ x ≤ max`.
    Box { min: Vec<f64>, max: Vec<f64> },
    /// 2D: the disc of `center` and `radius`.
    Disc { center: Vec<f64>, radius: f64 },
    /// 3D: the cylinder of `radius` around the segment `from`–`to` (flat ends).
    Cylinder {
        from: Vec<f64>,
        to: Vec<f64>,
        radius: f64,
    },
    /// 3D: the ball of `center` and `radius`.
    Sphere { center: Vec<f64>, radius: f64 },
    /// The points `x` with `(x − point)·normal ≤ 0`: the side `normal` points away from.
    HalfSpace { point: Vec<f64>, normal: Vec<f64> },
    /// 2D: a simple polygon, its vertices in order (either orientation).
    Polygon { vertices: Vec<Vec<f64>> },
}

/// `(∪ union) \ (∪ difference)`, the whole box when `union` is empty.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shape {
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub union: Vec<Primitive>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub difference: Vec<Primitive>,
}

fn point3(p: &[f64]) -> [f64; 3] {
    let mut x = [0.0; 3];
    for (d, v) in p.iter().take(3).enumerate() {
        x[d] = *v;
    }
    x
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Distance from `x` to the segment `a`–`b` (to `a` when the segment has no length).
pub fn segment_distance(x: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let (ab, ax) = (sub(b, a), sub(x, a));
    let len2 = dot(ab, ab);
    let t = if len2 > 0.0 {
        (dot(ax, ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = sub(ax, [ab[0] * t, ab[1] * t, ab[2] * t]);
    dot(q, q).sqrt()
}

impl Primitive {
    /// The primitive's name in a configuration (`box`, `disc`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Box { .. } => "box",
            Self::Disc { .. } => "disc",
            Self::Cylinder { .. } => "cylinder",
            Self::Sphere { .. } => "sphere",
            Self::HalfSpace { .. } => "half-space",
            Self::Polygon { .. } => "polygon",
        }
    }

    /// Scales the primitive about the origin by `r` (the box's corner), as the box is
    /// scaled when its cells are.
    pub fn scale(&mut self, r: f64) {
        let mul = |p: &mut Vec<f64>| p.iter_mut().for_each(|v| *v *= r);
        match self {
            Self::Box { min, max } => {
                mul(min);
                mul(max);
            }
            Self::Disc { center, radius } | Self::Sphere { center, radius } => {
                mul(center);
                *radius *= r;
            }
            Self::Cylinder { from, to, radius } => {
                mul(from);
                mul(to);
                *radius *= r;
            }
            Self::HalfSpace { point, .. } => mul(point),
            Self::Polygon { vertices } => vertices.iter_mut().for_each(mul),
        }
    }

    /// Whether `x` lies in the primitive (the boundary included).
    pub fn contains(&self, x: [f64; 3]) -> bool {
        match self {
            Self::Box { min, max } => min
                .iter()
                .zip(max)
                .enumerate()
                .all(|(d, (lo, hi))| *lo <= x[d] && x[d] <= *hi),
            Self::Disc { center, radius } | Self::Sphere { center, radius } => {
                let r = sub(x, point3(center));
                dot(r, r) <= radius * radius
            }
            Self::Cylinder { from, to, radius } => {
                let (a, b) = (point3(from), point3(to));
                let (ab, ax) = (sub(b, a), sub(x, a));
                let t = dot(ax, ab);
                (0.0..=dot(ab, ab)).contains(&t) && segment_distance(x, a, b) <= *radius
            }
            Self::HalfSpace { point, normal } => dot(sub(x, point3(point)), point3(normal)) <= 0.0,
            Self::Polygon { vertices } => polygon_contains(vertices, x),
        }
    }

    /// Checks the primitive's numbers for a `dim`-dimensional specimen.
    ///
    /// # Errors
    /// What is wrong, in words: a point without `dim` finite coordinates, a radius that is
    /// not positive, an empty box, a zero normal or axis, a polygon with fewer than three
    /// vertices or no area, a primitive of the other dimension.
    pub fn validate(&self, dim: usize) -> Result<(), String> {
        let kind = self.kind();
        let point = |name: &str, p: &[f64]| {
            if p.len() == dim && p.iter().all(|v| v.is_finite()) {
                Ok(())
            } else {
                Err(format!(
                    "{kind}: {name} = {p:?} must have {dim} finite coordinates"
                ))
            }
        };
        let radius = |r: f64| match r.is_finite() && r > 0.0 {
            true => Ok(()),
            false => Err(format!("{kind}: radius = {r} must be positive and finite")),
        };
        let only = |d: usize| match dim == d {
            true => Ok(()),
            false => Err(format!("{kind} is a {d}D primitive, the problem is {dim}D")),
        };
        match self {
            Self::Box { min, max } => {
                point("min", min)?;
                point("max", max)?;
                if min.iter().zip(max).any(|(lo, hi)| lo >= hi) {
                    return Err(format!("box: min = {min:?} is not below max = {max:?}"));
                }
            }
            Self::Disc { center, radius: r } => {
                only(2)?;
                point("center", center)?;
                radius(*r)?;
            }
            Self::Sphere { center, radius: r } => {
                only(3)?;
                point("center", center)?;
                radius(*r)?;
            }
            Self::Cylinder {
                from,
                to,
                radius: r,
            } => {
                only(3)?;
                point("from", from)?;
                point("to", to)?;
                radius(*r)?;
                if from == to {
                    return Err("cylinder: from = to, the axis has no length".into());
                }
            }
            Self::HalfSpace { point: p, normal } => {
                point("point", p)?;
                point("normal", normal)?;
                if normal.iter().all(|v| *v == 0.0) {
                    return Err("half-space: the normal is zero".into());
                }
            }
            Self::Polygon { vertices } => {
                only(2)?;
                if vertices.len() < 3 {
                    return Err(format!(
                        "polygon: {} vertices, at least 3 are needed",
                        vertices.len()
                    ));
                }
                for v in vertices {
                    point("vertex", v)?;
                }
                if polygon_area(vertices) == 0.0 {
                    return Err("polygon: the vertices enclose no area".into());
                }
            }
        }
        Ok(())
    }
}

/// Even–odd rule; a point on an edge is inside.
fn polygon_contains(vertices: &[Vec<f64>], x: [f64; 3]) -> bool {
    let n = vertices.len();
    let mut inside = false;
    for k in 0..n {
        let (a, b) = (point3(&vertices[k]), point3(&vertices[(k + 1) % n]));
        if segment_distance([x[0], x[1], 0.0], a, b) == 0.0 {
            return true;
        }
        if (a[1] > x[1]) != (b[1] > x[1]) {
            let cross = a[0] + (x[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if x[0] < cross {
                inside = !inside;
            }
        }
    }
    inside
}

/// The shoelace area (absolute).
fn polygon_area(vertices: &[Vec<f64>]) -> f64 {
    let n = vertices.len();
    let twice: f64 = (0..n)
        .map(|k| {
            let (a, b) = (&vertices[k], &vertices[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    twice.abs() / 2.0
}

impl Shape {
    /// Whether the shape is the whole box.
    pub fn is_box(&self) -> bool {
        self.union.is_empty() && self.difference.is_empty()
    }

    /// Scales every primitive about the origin by `r` ([`Primitive::scale`]).
    pub fn scale(&mut self, r: f64) {
        for p in self.union.iter_mut().chain(&mut self.difference) {
            p.scale(r);
        }
    }

    /// Whether `x` lies in the shape.
    pub fn contains(&self, x: [f64; 3]) -> bool {
        let added = self.union.is_empty() || self.union.iter().any(|p| p.contains(x));
        added && !self.difference.iter().any(|p| p.contains(x))
    }

    /// Checks every primitive for a `dim`-dimensional specimen.
    ///
    /// # Errors
    /// The first invalid primitive, named by its list and position
    /// (`union[1]: disc: radius = -1 must be positive and finite`).
    pub fn validate(&self, dim: usize) -> Result<(), String> {
        for (list, prims) in [("union", &self.union), ("difference", &self.difference)] {
            for (k, p) in prims.iter().enumerate() {
                p.validate(dim).map_err(|e| format!("{list}[{k}]: {e}"))?;
            }
        }
        Ok(())
    }

    /// Which particles of `lattice` have their nucleus in the shape.
    pub fn inside(&self, lattice: &Lattice) -> Vec<bool> {
        lattice.nuclei.iter().map(|&x| self.contains(x)).collect()
    }
}

impl Lattice {
    /// The lattice of the particles `p` with `keep[p]`, numbered in their order, with the
    /// bonds between two kept particles (cells, facets and box-face masks unchanged).
    ///
    /// # Panics
    /// If `keep.len()` is not the number of particles.
    pub fn retain(&self, keep: &[bool]) -> Lattice {
        assert_eq!(keep.len(), self.len(), "one flag per particle");
        let mut index = vec![u32::MAX; self.len()];
        let kept = keep.iter().enumerate().filter(|(_, k)| **k);
        for (next, (p, _)) in (0u32..).zip(kept) {
            index[p] = next;
        }
        let bonds = self
            .bonds
            .iter()
            .filter(|b| keep[b.i as usize] && keep[b.j as usize])
            .map(|b| crate::Bond {
                i: index[b.i as usize],
                j: index[b.j as usize],
                ..*b
            })
            .collect();
        Lattice {
            dim: self.dim,
            extent: self.extent,
            nuclei: pick(keep, &self.nuclei),
            cell_measure: pick(keep, &self.cell_measure),
            boundary: pick(keep, &self.boundary),
            bonds,
        }
    }
}

/// The entries of `v` whose flag is set.
fn pick<T: Copy>(keep: &[bool], v: &[T]) -> Vec<T> {
    keep.iter()
        .zip(v)
        .filter(|(k, _)| **k)
        .map(|(_, x)| *x)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BoxSpec, generate};

    fn disc(c: [f64; 2], r: f64) -> Primitive {
        Primitive::Disc {
            center: c.to_vec(),
            radius: r,
        }
    }

    #[test]
    fn primitives_contain_their_boundary_and_not_beyond() {
        let d = disc([1.0, 1.0], 1.0);
        assert!(d.contains([2.0, 1.0, 0.0]) && !d.contains([2.0 + 1e-12, 1.0, 0.0]));
        let b = Primitive::Box {
            min: vec![0.0, 0.0, 0.0],
            max: vec![1.0, 2.0, 3.0],
        };
        assert!(b.contains([1.0, 2.0, 3.0]) && !b.contains([1.0, 2.0, 3.1]));
        let c = Primitive::Cylinder {
            from: vec![0.0, 0.0, 0.0],
            to: vec![0.0, 0.0, 2.0],
            radius: 0.5,
        };
        assert!(c.contains([0.5, 0.0, 2.0]));
        assert!(!c.contains([0.0, 0.0, 2.1]) && !c.contains([0.3, 0.41, 1.0]));
        let h = Primitive::HalfSpace {
            point: vec![1.0, 1.0],
            normal: vec![1.0, 1.0],
        };
        assert!(h.contains([0.0, 2.0, 0.0]) && !h.contains([1.0, 1.1, 0.0]));
        let tri = Primitive::Polygon {
            vertices: vec![vec![0.0, 0.0], vec![2.0, 0.0], vec![0.0, 2.0]],
        };
        assert!(tri.contains([1.0, 1.0, 0.0]) && tri.contains([0.5, 0.5, 0.0]));
        assert!(!tri.contains([1.0, 1.01, 0.0]) && !tri.contains([-0.1, 0.5, 0.0]));
    }

    #[test]
    fn a_difference_removes_and_an_empty_union_is_the_box() {
        let l = Shape {
            union: vec![],
            difference: vec![Primitive::Box {
                min: vec![1.0, 1.0],
                max: vec![2.0, 2.0],
            }],
        };
        assert!(l.contains([0.5, 1.5, 0.0]) && !l.contains([1.5, 1.5, 0.0]));
        assert!(Shape::default().is_box() && Shape::default().contains([1e9, -1e9, 0.0]));
    }

    #[test]
    fn bad_primitives_are_named() {
        let s = Shape {
            union: vec![disc([1.0, 1.0], 1.0)],
            difference: vec![disc([1.0, 1.0], -1.0)],
        };
        let e = s.validate(2).unwrap_err();
        assert!(e.starts_with("difference[0]: disc: radius"), "{e}");
        assert!(s.validate(3).unwrap_err().contains("2D primitive"));
        let flat = Primitive::Polygon {
            vertices: vec![vec![0.0, 0.0], vec![1.0, 1.0], vec![2.0, 2.0]],
        };
        assert!(flat.validate(2).unwrap_err().contains("no area"));
        let b = Primitive::Box {
            min: vec![0.0, 1.0],
            max: vec![1.0, 1.0],
        };
        assert!(b.validate(2).unwrap_err().contains("not below"));
    }

    /// The kept cells' measures against the disc's area as the cells halve: the error is
    /// a boundary term, within a fraction of one layer of cells, shrinking with `h`.
    #[test]
    fn kept_measures_approach_the_shape_measure() {
        let mut errors = Vec::new();
        for n in [16u32, 32, 64, 128] {
            let h = 16.0 / n as f64;
            let spec = BoxSpec {
                dim: 2,
                cells: [n, n, 0],
                h,
                disorder: 1.0,
                seed: 3,
            };
            let lattice = generate(&spec).unwrap();
            let shape = Shape {
                union: vec![disc([8.0, 8.0], 7.0)],
                difference: vec![],
            };
            let kept = lattice.retain(&shape.inside(&lattice));
            let area: f64 = kept.cell_measure.iter().sum();
            let exact = std::f64::consts::PI * 49.0;
            let rel = (area - exact).abs() / exact;
            // A tenth of the measure of one layer of cells along the boundary.
            let layer = h * 2.0 * std::f64::consts::PI * 7.0 / exact;
            assert!(rel < 0.1 * layer, "{n} cells: relative error {rel}");
            errors.push(rel);
        }
        let (coarse, fine) = (errors[0] + errors[1], errors[2] + errors[3]);
        assert!(fine < coarse / 4.0, "{errors:?}");
    }

    #[test]
    fn retain_renumbers_bonds_between_kept_particles() {
        let spec = BoxSpec {
            dim: 3,
            cells: [4, 4, 4],
            h: 1.0,
            disorder: 0.7,
            seed: 5,
        };
        let lattice = generate(&spec).unwrap();
        let ball = Shape {
            union: vec![Primitive::Sphere {
                center: vec![2.0, 2.0, 2.0],
                radius: 1.6,
            }],
            difference: vec![],
        };
        let keep = ball.inside(&lattice);
        let kept = lattice.retain(&keep);
        let old: Vec<usize> = (0..lattice.len()).filter(|&p| keep[p]).collect();
        assert_eq!(kept.len(), old.len());
        let expected: Vec<(usize, usize)> = lattice
            .bonds
            .iter()
            .filter(|b| keep[b.i as usize] && keep[b.j as usize])
            .map(|b| (b.i as usize, b.j as usize))
            .collect();
        let got: Vec<(usize, usize)> = kept
            .bonds
            .iter()
            .map(|b| (old[b.i as usize], old[b.j as usize]))
            .collect();
        assert_eq!(got, expected);
        assert!(
            kept.bonds
                .windows(2)
                .all(|w| (w[0].i, w[0].j) < (w[1].i, w[1].j))
        );
        for (p, &q) in old.iter().enumerate() {
            assert_eq!(kept.nuclei[p], lattice.nuclei[q]);
            assert_eq!(kept.cell_measure[p], lattice.cell_measure[q]);
        }
    }
}
