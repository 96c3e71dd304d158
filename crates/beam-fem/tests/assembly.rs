//! Assembly, Dirichlet elimination, load vector and bond-removal updates against a dense
//! textbook assembly; rigid motions; positive definiteness on generated lattices.

mod common;

use beam_fem::*;
use cholesky_updown::{UpdatableCholesky, UpdownError};
use common::*;
use lattice_mesh::{BoxSpec, Face, Lattice, generate};

fn dense_of(k: &CsrMatrix) -> Vec<Vec<f64>> {
    let mut d = vec![vec![0.0; k.ncols]; k.nrows];
    for (r, row) in d.iter_mut().enumerate() {
        let (idx, vals) = k.row(r);
        assert!(idx.windows(2).all(|w| w[0] < w[1]), "row {r} not sorted");
        for (&c, &v) in idx.iter().zip(vals) {
            row[c as usize] = v;
        }
    }
    d
}

/// Some prescribed dofs with non-zero values, on particles spread over the lattice.
fn some_bc(np: usize, dpp: usize) -> Vec<Prescribed> {
    let mut rng = Rng(11);
    let mut bc = Vec::new();
    for p in (0..np).step_by(3) {
        let a = (p / 3) % dpp;
        bc.push(Prescribed {
            particle: p as u32,
            local_dof: a as u8,
            value: rng.next() - 0.5,
        });
    }
    bc
}

fn broken(nb: usize, every: usize) -> Vec<bool> {
    (0..nb).map(|b| b % every != 3).collect()
}

fn generated(dim: usize, n: u32, seed: u64) -> Lattice {
    generate(&BoxSpec {
        dim,
        cells: [n, n, n],
        h: 1.0,
        disorder: 1.0,
        seed,
    })
    .unwrap()
}

#[test]
fn assembly_and_load_match_dense_textbook() {
    for (dim, lattice) in [(2, perturbed_grid(2, 5, 1)), (3, perturbed_grid(3, 3, 2))] {
        let model = BeamModel::new(&lattice, &material(0.4)).unwrap();
        let dpp = model.dofs_per_particle();
        let dofs = DofMap::new(lattice.len(), dim, &some_bc(lattice.len(), dpp)).unwrap();
        let intact = broken(model.n_bonds(), 5);
        let k = assemble(&model, &dofs, &intact);
        assert_eq!(
            k.nnz(),
            assemble(&model, &dofs, &vec![true; model.n_bonds()]).nnz()
        );
        let kd = dense_of(&k);
        let full = dense_full(&model, &intact);
        let scale = full.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
        let free: Vec<usize> = (0..model.n_dofs())
            .filter(|&g| dofs.free_index[g].is_some())
            .collect();
        for (r, &gr) in free.iter().enumerate() {
            for (c, &gc) in free.iter().enumerate() {
                assert!(
                    (kd[r][c] - full[gr][gc]).abs() <= 1e-12 * scale,
                    "dim {dim} ({r},{c})"
                );
            }
        }
        // f = −K_fp u_p.
        let f = load_vector(&model, &dofs, &intact);
        for (r, &gr) in free.iter().enumerate() {
            let expect: f64 = (0..model.n_dofs())
                .filter(|&g| dofs.free_index[g].is_none())
                .map(|g| -full[gr][g] * dofs.prescribed_value[g])
                .sum();
            assert!(
                (f[r] - expect).abs() <= 1e-12 * scale,
                "load dim {dim} row {r}"
            );
        }
    }
}

#[test]
fn full_nnz_is_the_all_dof_pattern() {
    let lattice = generated(2, 8, 3);
    let model = BeamModel::new(&lattice, &material(1.0)).unwrap();
    let dofs = DofMap::new(lattice.len(), 2, &[]).unwrap();
    let k = assemble(&model, &dofs, &vec![true; model.n_bonds()]);
    assert_eq!(k.nnz(), full_nnz(&model));
}

#[test]
fn selected_rows_and_the_diagonal_are_those_of_the_whole_matrix() {
    for (dim, lattice) in [(2, generated(2, 7, 4)), (3, generated(3, 4, 5))] {
        let model = BeamModel::new(&lattice, &material(0.4)).unwrap();
        let dpp = model.dofs_per_particle();
        let dofs = DofMap::new(lattice.len(), dim, &some_bc(lattice.len(), dpp)).unwrap();
        let intact = broken(model.n_bonds(), 4);
        let k = assemble(&model, &dofs, &intact);
        let rows: Vec<bool> = (0..lattice.len()).map(|p| p % 3 == 1).collect();
        let part = assemble_rows(&model, &dofs, &intact, &rows);
        assert_eq!((part.nrows, part.ncols), (k.nrows, k.ncols));
        let mut kept = 0;
        for p in 0..lattice.len() {
            for a in 0..dpp {
                let Some(r) = dofs.free_index[p * dpp + a] else {
                    continue;
                };
                let (whole, mine) = (k.row(r as usize), part.row(r as usize));
                if rows[p] {
                    assert_eq!(whole, mine, "row {r} of particle {p}");
                    kept += 1;
                } else {
                    assert!(mine.0.is_empty(), "row {r} of unselected particle {p}");
                }
            }
        }
        assert!(kept > 0 && kept < k.nrows);
        let diag = stiffness_diagonal(&model, &dofs, &intact);
        let dense = dense_of(&k);
        for (r, &d) in diag.iter().enumerate() {
            assert_eq!(d.to_bits(), dense[r][r].to_bits(), "diagonal entry {r}");
        }
    }
}

#[test]
fn removal_in_place_equals_reassembly() {
    for (dim, lattice) in [(2, generated(2, 8, 4)), (3, generated(3, 4, 5))] {
        let model = BeamModel::new(&lattice, &material(0.3)).unwrap();
        let dpp = model.dofs_per_particle();
        let dofs = DofMap::new(lattice.len(), dim, &some_bc(lattice.len(), dpp)).unwrap();
        let mut intact = vec![true; model.n_bonds()];
        let mut k = assemble(&model, &dofs, &intact);
        let scale = k.values.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for b in [0, model.n_bonds() / 2, model.n_bonds() - 1] {
            let before = k.clone();
            let change = bond_removal(&model, &dofs, b);
            assert!(change.dofs.windows(2).all(|w| w[0] < w[1]));
            let positions: Vec<usize> = change
                .dofs
                .iter()
                .flat_map(|&r| change.dofs.iter().map(move |&c| (r, c)))
                .map(|(r, c)| k.find(r as usize, c as usize).expect("in the pattern"))
                .collect();
            k.add_sym_block(&change)
                .expect("a removal stays in the pattern");
            intact[b] = false;
            let fresh = assemble(&model, &dofs, &intact);
            assert_eq!(fresh.col_idx, k.col_idx, "pattern changed");
            for (x, y) in fresh.values.iter().zip(&k.values) {
                assert!(
                    (x - y).abs() <= 1e-13 * scale,
                    "dim {dim} bond {b}: {x} vs {y}"
                );
            }
            // Outside the change nothing moved; inside, K(after) − K(before) is the block.
            let mut touched = vec![false; k.nnz()];
            for (&pos, &v) in positions.iter().zip(&change.block) {
                touched[pos] = true;
                assert!((k.values[pos] - before.values[pos] - v).abs() <= 1e-15 * scale);
            }
            for (pos, t) in touched.iter().enumerate() {
                if !t {
                    assert_eq!(k.values[pos], before.values[pos]);
                }
            }
        }
        // Off-diagonal block entries of a removed bond are explicit exact zeros.
        let e = model.element(0);
        for a in 0..dpp {
            for c in 0..dpp {
                let (gi, gj) = (e.i as usize * dpp + a, e.j as usize * dpp + c);
                if let (Some(r), Some(cc)) = (dofs.free_index[gi], dofs.free_index[gj]) {
                    let fresh = assemble(&model, &dofs, &intact);
                    assert_eq!(fresh.get(r as usize, cc as usize).unwrap(), 0.0);
                }
            }
        }
    }
}

#[test]
fn rigid_motions_give_zero_kinematics_and_forces() {
    for (dim, lattice) in [(2, generated(2, 10, 6)), (3, generated(3, 5, 7))] {
        let model = BeamModel::new(&lattice, &material(0.8)).unwrap();
        let dpp = model.dofs_per_particle();
        let nd = model.n_dofs();
        let mut motions: Vec<Vec<f64>> = Vec::new();
        for d in 0..dim {
            let mut u = vec![0.0; nd];
            for p in 0..lattice.len() {
                u[p * dpp + d] = 1e-3 * (d as f64 + 1.0);
            }
            motions.push(u);
        }
        let axes: Vec<[f64; 3]> = if dim == 2 {
            vec![[0.0, 0.0, 1e-3]]
        } else {
            vec![[1e-3, 0.0, 0.0], [0.0, 2e-3, 0.0], [0.0, 0.0, -1e-3]]
        };
        for w in axes {
            let mut u = vec![0.0; nd];
            for (p, x) in lattice.nuclei.iter().enumerate() {
                let r = [
                    w[1] * x[2] - w[2] * x[1],
                    w[2] * x[0] - w[0] * x[2],
                    w[0] * x[1] - w[1] * x[0],
                ];
                for d in 0..dim {
                    u[p * dpp + d] = r[d];
                }
                if dim == 2 {
                    u[p * dpp + 2] = w[2];
                } else {
                    u[p * dpp + 3..p * dpp + 6].copy_from_slice(&w);
                }
            }
            motions.push(u);
        }
        let mut forces = vec![0.0; 2 * dpp];
        for u in &motions {
            let umax = u.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for b in 0..model.n_bonds() {
                let k = bond_kinematics(&model, u, b);
                assert!(k.strain.abs() <= 1e-13 * umax, "strain {}", k.strain);
                assert!(k.rotation <= 1e-15, "rotation {}", k.rotation);
                element_forces(&model, u, b, &mut forces);
                let e = model.element(b);
                let scale = (e.axial + e.shear) * umax * 10.0;
                assert!(
                    forces.iter().all(|f| f.abs() <= 1e-12 * scale),
                    "forces {forces:?}"
                );
            }
        }
    }
}

fn clamp_bottom(lattice: &Lattice, top_value: f64) -> Vec<Prescribed> {
    let dim = lattice.dim;
    let dpp = if dim == 2 { 3 } else { 6 };
    let (bot, top) = if dim == 2 {
        (Face::YMin, Face::YMax)
    } else {
        (Face::ZMin, Face::ZMax)
    };
    let mut bc = Vec::new();
    for p in lattice.face_particles(bot) {
        for a in 0..dpp {
            bc.push(Prescribed {
                particle: p,
                local_dof: a as u8,
                value: 0.0,
            });
        }
    }
    for p in lattice.face_particles(top) {
        bc.push(Prescribed {
            particle: p,
            local_dof: (dim - 1) as u8,
            value: top_value,
        });
    }
    bc
}

#[test]
fn dirichlet_stiffness_is_spd_and_solution_is_balanced() {
    for (dim, lattice) in [(2, generated(2, 12, 8)), (3, generated(3, 5, 9))] {
        let model = BeamModel::new(&lattice, &material(0.5)).unwrap();
        let dofs = DofMap::new(lattice.len(), dim, &clamp_bottom(&lattice, 1e-3)).unwrap();
        let intact = vec![true; model.n_bonds()];
        let k = assemble(&model, &dofs, &intact);
        let mut chol =
            UpdatableCholesky::new(&k).expect("K after Dirichlet conditions must be SPD");
        let f = load_vector(&model, &dofs, &intact);
        let mut u = f.clone();
        chol.solve_in_place(&mut u).unwrap();
        // Residual of the free equations.
        let mut ku = vec![0.0; f.len()];
        k.spmv(&u, &mut ku);
        let r: Vec<f64> = f.iter().zip(&ku).map(|(a, b)| a - b).collect();
        let fmax = f.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(r.iter().all(|x| x.abs() <= 1e-9 * fmax));
    }
}

#[test]
fn mechanism_is_reported_not_spd() {
    let lattice = generated(2, 6, 10);
    let model = BeamModel::new(&lattice, &material(0.5)).unwrap();
    let dofs = DofMap::new(lattice.len(), 2, &[]).unwrap();
    let k = assemble(&model, &dofs, &vec![true; model.n_bonds()]);
    assert!(matches!(
        UpdatableCholesky::new(&k),
        Err(UpdownError::NotPositiveDefinite { .. })
    ));
}

#[test]
fn critical_factor_search() {
    let lattice = generated(2, 12, 12);
    let mat = material(0.5);
    let model = BeamModel::new(&lattice, &mat).unwrap();
    let dofs = DofMap::new(lattice.len(), 2, &clamp_bottom(&lattice, 1e-3)).unwrap();
    let mut intact = vec![true; model.n_bonds()];
    intact[5] = false;
    let k = assemble(&model, &dofs, &intact);
    let u = solve_spd(&k, &load_vector(&model, &dofs, &intact));
    for mode in [CriterionMode::Exact, CriterionMode::Linear] {
        let crit = PaperCriterion::from_material(&mat, mode);
        let (b, lambda) = critical_factors(&model, &dofs, &u, &intact, &crit).unwrap();
        assert!(intact[b]);
        let mut best = f64::INFINITY;
        for c in 0..model.n_bonds() {
            if !intact[c] {
                continue;
            }
            let kin = bond_kinematics_free(&model, &dofs, &u, c);
            let l = crit.critical_factor(kin.strain, kin.rotation);
            best = best.min(l);
            if mode == CriterionMode::Exact && l.is_finite() {
                let p = crit.value(l * kin.strain, l * kin.rotation);
                assert!((p - 1.0).abs() <= 1e-12, "P(λu) = {p}");
            } else if l.is_finite() {
                assert!((l * crit.value(kin.strain, kin.rotation) - 1.0).abs() <= 1e-14);
            }
        }
        assert_eq!(lambda, best);
        // Full displacement route gives the same kinematics.
        let full = full_displacement(&dofs, &u, 1.0);
        let a = bond_kinematics(&model, &full, b);
        let c = bond_kinematics_free(&model, &dofs, &u, b);
        assert_eq!(a, c);
    }
}

#[test]
fn criterion_edge_cases_and_ties() {
    let c = PaperCriterion {
        eps_cr: 1e-3,
        theta_cr: 1e-2,
        mode: CriterionMode::Exact,
        axial: AxialRule::Paper,
    };
    assert_eq!(c.critical_factor(0.0, 0.0), f64::INFINITY);
    let l = PaperCriterion {
        mode: CriterionMode::Linear,
        ..c
    };
    assert_eq!(l.critical_factor(0.0, 0.0), f64::INFINITY);
    // Pure rotation: P linear, both modes agree; pure strain: exact is 1/sqrt(P).
    assert!((c.critical_factor(0.0, 2e-3) - 5.0).abs() < 1e-12);
    assert!((l.critical_factor(0.0, 2e-3) - 5.0).abs() < 1e-12);
    assert!((c.critical_factor(-2e-4, 0.0) - 5.0).abs() < 1e-12);
    assert!((l.critical_factor(-2e-4, 0.0) - 25.0).abs() < 1e-9);
    // Tiny a with large b: no cancellation.
    let lam = c.critical_factor(1e-12, 1.0);
    assert!((c.value(lam * 1e-12, lam) - 1.0).abs() < 1e-15);

    // Two identical bonds: the lower index wins.
    let lattice = chain(2, 2, 1.0, [1.0, 0.0, 0.0], 1.0);
    let model = BeamModel::new(&lattice, &material(1.0)).unwrap();
    let bc: Vec<Prescribed> = (0..3)
        .map(|p| Prescribed {
            particle: p,
            local_dof: 0,
            value: p as f64 * 1e-4,
        })
        .collect();
    let dofs = DofMap::new(3, 2, &bc).unwrap();
    let u = vec![0.0; dofs.n_free];
    let (b, _) = critical_factors(&model, &dofs, &u, &[true, true], &c).unwrap();
    assert_eq!(b, 0);
    let (b, _) = critical_factors(&model, &dofs, &u, &[false, true], &c).unwrap();
    assert_eq!(b, 1);
    assert_eq!(
        critical_factors(&model, &dofs, &u, &[false, false], &c),
        None
    );
}

#[test]
fn invalid_inputs_are_errors() {
    let ok = Prescribed {
        particle: 0,
        local_dof: 0,
        value: 1.0,
    };
    assert!(DofMap::new(2, 2, &[ok, ok]).is_ok());
    let conflict = Prescribed { value: 2.0, ..ok };
    assert!(matches!(
        DofMap::new(2, 2, &[ok, conflict]),
        Err(FemError::InvalidPrescription(_))
    ));
    let far = Prescribed { particle: 2, ..ok };
    assert!(DofMap::new(2, 2, &[far]).is_err());
    let bad_dof = Prescribed { local_dof: 3, ..ok };
    assert!(DofMap::new(2, 2, &[bad_dof]).is_err());
    assert!(DofMap::new(2, 3, &[bad_dof]).is_ok());
    assert!(DofMap::new(2, 4, &[]).is_err());
    assert!(
        DofMap::new(
            2,
            2,
            &[Prescribed {
                value: f64::NAN,
                ..ok
            }]
        )
        .is_err()
    );

    let lattice = chain(2, 2, 1.0, [1.0, 0.0, 0.0], 1.0);
    for bad in [
        Material {
            young: 0.0,
            ..material(1.0)
        },
        Material {
            young: f64::INFINITY,
            ..material(1.0)
        },
        Material {
            inertia_factor: -1.0,
            ..material(1.0)
        },
        Material {
            thickness: f64::NAN,
            ..material(1.0)
        },
        Material {
            eps_cr: 0.0,
            ..material(1.0)
        },
    ] {
        assert!(matches!(
            BeamModel::new(&lattice, &bad),
            Err(FemError::InvalidMaterial(_))
        ));
    }
    let mut l2 = lattice.clone();
    l2.bonds[0].length = 1.5;
    assert!(matches!(
        BeamModel::new(&l2, &material(1.0)),
        Err(FemError::InvalidLattice(_))
    ));
    let mut l3 = lattice.clone();
    l3.bonds.swap(0, 1);
    assert!(BeamModel::new(&l3, &material(1.0)).is_err());
    let mut l4 = lattice;
    l4.bonds[1].facet_measure = -1.0;
    assert!(BeamModel::new(&l4, &material(1.0)).is_err());
}
