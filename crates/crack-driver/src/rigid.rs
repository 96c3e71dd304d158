//! Whether the Dirichlet conditions fix every rigid-body motion of the specimen.
//!
//! The stiffness of a connected beam lattice vanishes exactly on its rigid-body motions
//! (2D: two translations and the rotation about z; 3D: three translations and three
//! rotations). A rigid motion of translation `t` and rotation `ω` about the centroid `c`
//! moves particle `p` by `t + ω × (x_p − c)` and turns it by `ω`. The stiffness on the free
//! dofs is singular if and only if a non-zero rigid motion vanishes on every prescribed dof,
//! that is when the matrix `R` (one row per prescribed dof, one column per motion, the
//! motion's value at that dof) has a column rank below the number of motions. This is
//! checked before any factorisation, so that a support set that leaves the specimen free
//! to slide or turn is an error naming what is free rather than a failed solve.

use beam_fem::Prescribed;
use lattice_mesh::Lattice;

use crate::error::DriverError;

/// Relative size (to the column's norm) below which a motion is in the span of the others.
const RANK_TOLERANCE: f64 = 1e-9;

/// The rigid motions of a `dim`-dimensional lattice, with their names.
fn motions(dim: usize) -> &'static [&'static str] {
    match dim {
        2 => &[
            "translation along x",
            "translation along y",
            "rotation about z",
        ],
        _ => &[
            "translation along x",
            "translation along y",
            "translation along z",
            "rotation about x",
            "rotation about y",
            "rotation about z",
        ],
    }
}

/// Value of motion `m` (translations along x, y(, z), then rotations about z (2D) or x, y, z)
/// at local dof `dof` of a particle at `r = x − c`, rotations scaled by `1/scale` (`1`:
/// a turn of `ω` moves the particle by `ω × r` and turns it by `ω`).
pub fn value(dim: usize, m: usize, dof: u8, r: [f64; 3], scale: f64) -> f64 {
    let dof = dof as usize;
    if dim == 2 {
        return match (m, dof) {
            (0, 0) | (1, 1) => 1.0,
            (2, 0) => -r[1] / scale,
            (2, 1) => r[0] / scale,
            (2, 2) => 1.0 / scale,
            _ => 0.0,
        };
    }
    if m < 3 {
        return if dof == m { 1.0 } else { 0.0 };
    }
    let axis = m - 3;
    if dof >= 3 {
        return if dof - 3 == axis { 1.0 / scale } else { 0.0 };
    }
    // (e_axis × r)[dof]
    let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
    if dof == a {
        -r[b] / scale
    } else if dof == b {
        r[a] / scale
    } else {
        0.0
    }
}

/// The rigid motions that the dofs `(position, local dof)` of a `dim`-dimensional
/// lattice leave free: how many (the rank deficiency of `R`), and the names of those that
/// no dof touches at all.
pub fn free_motions(dim: usize, dofs: &[([f64; 3], u8)]) -> (usize, Vec<&'static str>) {
    let names = motions(dim);
    let n = dofs.len().max(1) as f64;
    let mut c = [0.0; 3];
    for (x, _) in dofs {
        for d in 0..3 {
            c[d] += x[d] / n;
        }
    }
    let r = |x: &[f64; 3]| [x[0] - c[0], x[1] - c[1], x[2] - c[2]];
    let scale = dofs
        .iter()
        .map(|(x, _)| r(x).iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0f64, f64::max);
    let scale = if scale > 0.0 { scale } else { 1.0 };
    let columns: Vec<Vec<f64>> = (0..names.len())
        .map(|m| {
            dofs.iter()
                .map(|(x, dof)| value(dim, m, *dof, r(x), scale))
                .collect()
        })
        .collect();
    let untouched = columns
        .iter()
        .zip(names)
        .filter(|(col, _)| col.iter().all(|&v| v == 0.0))
        .map(|(_, name)| *name)
        .collect();
    (names.len() - rank(columns), untouched)
}

/// Checks that the prescribed dofs fix every rigid motion of `lattice`.
///
/// # Errors
/// [`DriverError::FreeRigidModes`] with the number of free motions, naming them when
/// they are translations or rotations that no condition touches.
pub fn check_fixed(lattice: &Lattice, prescribed: &[Prescribed]) -> Result<(), DriverError> {
    let dofs: Vec<([f64; 3], u8)> = prescribed
        .iter()
        .map(|q| (lattice.nuclei[q.particle as usize], q.local_dof))
        .collect();
    let (free, untouched) = free_motions(lattice.dim, &dofs);
    if free == 0 {
        return Ok(());
    }
    let what = if untouched.is_empty() {
        "a rotation combined with translations: the supports lie on one line or point".into()
    } else {
        untouched.join(", ")
    };
    Err(DriverError::FreeRigidModes {
        free,
        modes: motions(lattice.dim).len(),
        what,
    })
}

/// Column rank by modified Gram–Schmidt.
fn rank(mut columns: Vec<Vec<f64>>) -> usize {
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for col in &mut columns {
        let original = norm(col);
        for q in &basis {
            let dot: f64 = q.iter().zip(col.iter()).map(|(a, b)| a * b).sum();
            col.iter_mut().zip(q).for_each(|(v, qi)| *v -= dot * qi);
        }
        let left = norm(col);
        if original > 0.0 && left > RANK_TOLERANCE * original {
            basis.push(col.iter().map(|v| v / left).collect());
        }
    }
    basis.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use lattice_mesh::{BoxSpec, generate};

    fn fix(particles: &[u32], dofs: &[u8]) -> Vec<Prescribed> {
        particles
            .iter()
            .flat_map(|&p| {
                dofs.iter().map(move |&d| Prescribed {
                    particle: p,
                    local_dof: d,
                    value: 0.0,
                })
            })
            .collect()
    }

    fn lattice(dim: usize) -> Lattice {
        let cells = if dim == 2 { [6, 4, 0] } else { [4, 3, 3] };
        let spec = BoxSpec {
            dim,
            cells,
            h: 1.0,
            disorder: 0.6,
            seed: 2,
        };
        generate(&spec).unwrap()
    }

    /// Whether the free-dof stiffness is singular, from a dense Cholesky factorisation:
    /// the independent truth that `check_fixed` must agree with.
    fn stiffness_singular(l: &Lattice, prescribed: &[Prescribed]) -> bool {
        let material = beam_fem::Material {
            young: 1.0,
            inertia_factor: 0.5,
            eps_cr: 1e-3,
            theta_cr: 1e-2,
            thickness: 1.0,
        };
        let model = beam_fem::BeamModel::new(l, &material).unwrap();
        let dofmap = beam_fem::DofMap::new(l.len(), l.dim, prescribed).unwrap();
        let k = beam_fem::assemble(&model, &dofmap, &vec![true; l.bonds.len()]);
        let n = k.nrows;
        let mut a: Vec<f64> = (0..n * n)
            .map(|e| k.get(e / n, e % n).unwrap_or(0.0))
            .collect();
        let top = (0..n).fold(0.0f64, |m, i| m.max(a[i * n + i]));
        for j in 0..n {
            let pivot = a[j * n + j] - (0..j).map(|c| a[j * n + c].powi(2)).sum::<f64>();
            if pivot <= 1e-9 * top {
                return true;
            }
            let d = pivot.sqrt();
            a[j * n + j] = d;
            for i in j + 1..n {
                let s: f64 = (0..j).map(|c| a[i * n + c] * a[j * n + c]).sum();
                a[i * n + j] = (a[i * n + j] - s) / d;
            }
        }
        false
    }

    /// Every case agrees with the singularity of the free-dof stiffness.
    fn agrees(l: &Lattice, prescribed: &[Prescribed]) -> Result<(), DriverError> {
        let verdict = check_fixed(l, prescribed);
        assert_eq!(
            verdict.is_err(),
            stiffness_singular(l, prescribed),
            "{verdict:?}"
        );
        verdict
    }

    #[test]
    fn two_d_free_motions_are_those_of_a_singular_stiffness() {
        let l = lattice(2);
        // Two particles with ux, uy: fixed. One particle with ux, uy: rotation free.
        assert!(agrees(&l, &fix(&[0, 5], &[0, 1])).is_ok());
        let err = agrees(&l, &fix(&[0], &[0, 1])).unwrap_err();
        assert!(
            matches!(err, DriverError::FreeRigidModes { free: 1, .. }),
            "{err}"
        );
        // One particle with all of its dofs: fixed.
        assert!(agrees(&l, &fix(&[7], &[0, 1, 2])).is_ok());
        // uy only on a whole face: the x translation is free, and named.
        let msg = agrees(&l, &fix(&[0, 1, 2, 3, 4, 5], &[1]))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("1 of the 3") && msg.contains("translation along x"),
            "{msg}"
        );
        // Nothing fixed: all three.
        let msg = check_fixed(&l, &[]).unwrap_err().to_string();
        assert!(msg.contains("3 of the 3"), "{msg}");
    }

    #[test]
    fn three_d_needs_three_non_collinear_points() {
        let l = lattice(3);
        let (a, b, c) = (0u32, 3, 35);
        let xyz = [0u8, 1, 2];
        assert!(agrees(&l, &fix(&[a, b, c], &xyz)).is_ok());
        // Two points: the rotation about their line is free.
        let err = agrees(&l, &fix(&[a, b], &xyz)).unwrap_err();
        assert!(matches!(
            err,
            DriverError::FreeRigidModes {
                free: 1,
                modes: 6,
                ..
            }
        ));
        // One particle with all six dofs fixes everything.
        assert!(agrees(&l, &fix(&[c], &[0, 1, 2, 3, 4, 5])).is_ok());
        // Rotations only: three translations free, named.
        let msg = agrees(&l, &fix(&[a, b, c], &[3, 4, 5]))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("3 of the 6") && msg.contains("translation along z"),
            "{msg}"
        );
    }
}
