//! `patch_sensitivity` bounds a bond's strain and relative rotation per unit energy norm
//! for the whole lattice: checked against the exact worst case `√(gᵀ K⁺ g)` from a dense
//! pseudo-inverse of the lattice's stiffness, with and without broken beams.

mod common;

use beam_fem::{BeamModel, Patch, kinematic_sensitivity, patch_sensitivity};
use common::*;
use faer::{Mat, Side};

/// `gᵀ K⁺ g` for the free-floating stiffness of the intact beams (eigen-decomposition,
/// the rigid modes dropped).
fn worst_cases(model: &BeamModel, intact: &[bool], rows: &[Vec<f64>]) -> Vec<f64> {
    let k = dense_full(model, intact);
    let n = k.len();
    let evd = Mat::from_fn(n, n, |i, j| k[i][j])
        .self_adjoint_eigen(Side::Lower)
        .unwrap();
    let (s, u) = (evd.S().column_vector(), evd.U());
    let top = (0..n).map(|q| s[q].abs()).fold(0.0, f64::max);
    rows.iter()
        .map(|g| {
            (0..n)
                .filter(|&q| s[q] > 1e-11 * top)
                .map(|q| {
                    let c: f64 = (0..n).map(|i| u[(i, q)] * g[i]).sum();
                    c * c / s[q]
                })
                .sum()
        })
        .collect()
}

/// The strain row and the relative-rotation rows of bond `b` on all dofs.
fn rows(model: &BeamModel, b: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let (dim, dpp, n) = (model.dim(), model.dofs_per_particle(), model.n_dofs());
    let e = model.element(b);
    let (pi, pj) = (e.i as usize * dpp, e.j as usize * dpp);
    let mut strain = vec![0.0; n];
    for d in 0..dim {
        strain[pi + d] = -e.n[d] / e.length;
        strain[pj + d] = e.n[d] / e.length;
    }
    let rotations = if dim == 2 { 2..3 } else { 3..6 };
    let rotation = rotations
        .map(|t| {
            let mut g = vec![0.0; n];
            g[pi + t] = 1.0;
            g[pj + t] = -1.0;
            g
        })
        .collect();
    (strain, rotation)
}

fn check(dim: usize, n: usize, sliver: usize, broken: &[usize]) {
    let mut lattice = perturbed_grid(dim, n, 7 + dim as u64);
    // One sliver facet: a section 10⁻⁶ of the others'.
    lattice.bonds[sliver].facet_measure *= 1e-6;
    let model = BeamModel::new(&lattice, &material(1.0)).unwrap();
    let mut intact = vec![true; model.n_bonds()];
    for &b in broken {
        intact[b] = false;
    }
    let mut tighter = 0;
    let mut tested = 0;
    for b in (0..model.n_bonds()).filter(|&b| intact[b]) {
        let (strain, rotation) = rows(&model, b);
        let mut all = vec![strain];
        all.extend(rotation);
        let worst = worst_cases(&model, &intact, &all);
        let beam = kinematic_sensitivity(&model, b);
        for patch in [Patch::Common, Patch::Neighbours] {
            let s = patch_sensitivity(&model, &intact, b, patch);
            assert!(
                s.strain * s.strain >= worst[0] * (1.0 - 1e-9),
                "{dim}D bond {b} {patch:?}: strain {} below the worst case {}",
                s.strain,
                worst[0].sqrt()
            );
            // Each rotation component is a direction of the relative rotation.
            for (c, w) in worst[1..].iter().enumerate() {
                assert!(
                    s.rotation * s.rotation >= w * (1.0 - 1e-9),
                    "{dim}D bond {b} {patch:?}: rotation {} below component {c}'s {}",
                    s.rotation,
                    w.sqrt()
                );
            }
            assert!(s.strain <= beam.strain && s.rotation <= beam.rotation);
            tested += 1;
            tighter += usize::from(s.rotation < 0.5 * beam.rotation);
        }
        if b == sliver {
            let s = patch_sensitivity(&model, &intact, b, Patch::Common);
            assert!(
                s.rotation < 1e-2 * beam.rotation,
                "{dim}D sliver: patch {} against the beam's {}",
                s.rotation,
                beam.rotation
            );
        }
    }
    assert!(tighter * 2 > tested, "{tighter} of {tested} bounds tighter");
}

#[test]
fn the_patch_bound_holds_for_the_whole_lattice_and_tames_a_sliver_2d() {
    check(2, 6, 17, &[]);
    check(2, 6, 17, &[16, 30, 31]);
}

#[test]
fn the_patch_bound_holds_for_the_whole_lattice_and_tames_a_sliver_3d() {
    check(3, 3, 40, &[]);
    check(3, 3, 40, &[12, 41, 70]);
}
