//! Element matrices against the textbook local-frame construction, their spectrum and
//! null space, and cantilever chains against Euler-Bernoulli closed forms.

mod common;

use beam_fem::{BeamModel, DofMap, Prescribed, assemble};
use common::*;
use faer::{Mat, Side};
use std::f64::consts::PI;

fn one_beam(dim: usize, dir: [f64; 3], l: f64, f: f64) -> BeamModel {
    BeamModel::new(&chain(dim, 1, l, dir, 0.37), &material(f)).unwrap()
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn directions(dim: usize) -> Vec<[f64; 3]> {
    if dim == 2 {
        vec![
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            unit([0.6, -0.8, 0.0]),
            unit([-0.3, 0.1, 0.0]),
        ]
    } else {
        vec![
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            unit([0.3, -0.5, 0.8]),
            unit([-0.9, 0.2, 0.1]),
        ]
    }
}

#[test]
fn closed_form_equals_textbook_rotation() {
    for dim in [2, 3] {
        for dir in directions(dim) {
            let model = one_beam(dim, dir, 0.8, 0.7);
            let e = model.element(0);
            let k = e.stiffness(dim);
            let t = textbook_stiffness(e, dim);
            let scale = k.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for (a, b) in k.iter().zip(&t) {
                assert!(
                    (a - b).abs() <= 1e-13 * scale,
                    "dim {dim} dir {dir:?}: {a} vs {b}"
                );
            }
        }
    }
}

#[test]
fn symmetric_psd_with_rigid_null_space() {
    for dim in [2, 3] {
        let dpp = if dim == 2 { 3 } else { 6 };
        let m = 2 * dpp;
        for dir in directions(dim) {
            let model = one_beam(dim, dir, 1.3, 0.2);
            let k = model.element(0).stiffness(dim);
            let scale = k.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for r in 0..m {
                for c in 0..m {
                    assert_eq!(k[r * m + c], k[c * m + r], "not exactly symmetric");
                }
            }
            let mat = Mat::from_fn(m, m, |r, c| k[r * m + c]);
            let ev = mat.self_adjoint_eigenvalues(Side::Lower).unwrap();
            let max = ev.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            assert!(ev.iter().all(|&v| v >= -1e-10 * max), "not PSD: {ev:?}");
            let rank = ev.iter().filter(|&&v| v > 1e-10 * max).count();
            assert_eq!(rank, m - dpp, "rank: {ev:?}");

            // Rigid modes: translations and rotations about the origin.
            let x = [[0.0; 3], [1.3 * dir[0], 1.3 * dir[1], 1.3 * dir[2]]];
            let mut modes: Vec<Vec<f64>> = Vec::new();
            for d in 0..dim {
                let mut v = vec![0.0; m];
                v[d] = 1.0;
                v[dpp + d] = 1.0;
                modes.push(v);
            }
            let axes: Vec<[f64; 3]> = if dim == 2 {
                vec![[0.0, 0.0, 1.0]]
            } else {
                vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            };
            for w in axes {
                let mut v = vec![0.0; m];
                for (node, p) in x.iter().enumerate() {
                    let u = [
                        w[1] * p[2] - w[2] * p[1],
                        w[2] * p[0] - w[0] * p[2],
                        w[0] * p[1] - w[1] * p[0],
                    ];
                    for d in 0..dim {
                        v[node * dpp + d] = u[d];
                    }
                    if dim == 2 {
                        v[node * dpp + 2] = w[2];
                    } else {
                        for d in 0..3 {
                            v[node * dpp + 3 + d] = w[d];
                        }
                    }
                }
                modes.push(v);
            }
            for v in modes {
                for r in 0..m {
                    let kv: f64 = (0..m).map(|c| k[r * m + c] * v[c]).sum();
                    assert!(kv.abs() <= 1e-12 * scale, "K·mode = {kv} (scale {scale})");
                }
            }
        }
    }
}

/// Clamps particle 0 of an `n`-beam chain, applies `load` (dpp entries) at the tip and
/// returns the tip displacement (dpp entries).
fn cantilever(
    dim: usize,
    n: usize,
    l: f64,
    dir: [f64; 3],
    measure: f64,
    f: f64,
    load: &[f64],
) -> Vec<f64> {
    let lattice = chain(dim, n, l, dir, measure);
    let model = BeamModel::new(&lattice, &material(f)).unwrap();
    let dpp = model.dofs_per_particle();
    let bc: Vec<Prescribed> = (0..dpp as u8)
        .map(|a| Prescribed {
            particle: 0,
            local_dof: a,
            value: 0.0,
        })
        .collect();
    let dofs = DofMap::new(lattice.len(), dim, &bc).unwrap();
    let intact = vec![true; model.n_bonds()];
    let k = assemble(&model, &dofs, &intact);
    let mut rhs = vec![0.0; dofs.n_free];
    for a in 0..dpp {
        rhs[dofs.free_index[n * dpp + a].unwrap() as usize] = load[a];
    }
    let u = solve_spd(&k, &rhs);
    (0..dpp)
        .map(|a| u[dofs.free_index[n * dpp + a].unwrap() as usize])
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn cantilever_2d_bending_and_axial() {
    let (n, l, b, f) = (12, 0.25, 0.4, 0.6);
    let mat = material(f);
    let (e, t) = (mat.young, mat.thickness);
    let i = f * t * b * b * b / 12.0;
    let a = b * t;
    let len = n as f64 * l;
    let theta: f64 = 0.7;
    let dir = [theta.cos(), theta.sin(), 0.0];
    let perp = [-theta.sin(), theta.cos()];
    let p = 1.7;
    let u = cantilever(2, n, l, dir, b, f, &[p * perp[0], p * perp[1], 0.0]);
    let defl = u[0] * perp[0] + u[1] * perp[1];
    assert!(
        rel(defl, p * len.powi(3) / (3.0 * e * i)) < 1e-9,
        "deflection {defl}"
    );
    assert!(
        rel(u[2], p * len * len / (2.0 * e * i)) < 1e-9,
        "tip rotation {}",
        u[2]
    );
    let u = cantilever(2, n, l, dir, b, f, &[p * dir[0], p * dir[1], 0.0]);
    let ext = u[0] * dir[0] + u[1] * dir[1];
    assert!(rel(ext, p * len / (e * a)) < 1e-9, "extension {ext}");
    // End moment M: θ = ML/(EI), deflection ML²/(2EI).
    let u = cantilever(2, n, l, dir, b, f, &[0.0, 0.0, p]);
    assert!(rel(u[2], p * len / (e * i)) < 1e-9);
}

#[test]
fn cantilever_3d_both_planes_axial_torsion() {
    let (n, l, area, f) = (10, 0.3, 0.05, 1.4);
    let mat = material(f);
    let e = mat.young;
    let g = e / (2.0 * 1.3); // BeamOptions::default().beam_poisson = 0.3
    let i = f * area * area / (4.0 * PI);
    let j = 2.0 * i;
    let len = n as f64 * l;
    let dir = unit([0.3, -0.5, 0.8]);
    let e2 = unit([0.5, 0.3, 0.0]); // ⟂ dir
    let e3 = [
        dir[1] * e2[2] - dir[2] * e2[1],
        dir[2] * e2[0] - dir[0] * e2[2],
        dir[0] * e2[1] - dir[1] * e2[0],
    ];
    let dot = |u: &[f64], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let p = 0.9;
    for q in [e2, e3] {
        let u = cantilever(
            3,
            n,
            l,
            dir,
            area,
            f,
            &[p * q[0], p * q[1], p * q[2], 0.0, 0.0, 0.0],
        );
        assert!(rel(dot(&u[..3], q), p * len.powi(3) / (3.0 * e * i)) < 1e-9);
        // Tip rotation about dir × q.
        let axis = [
            dir[1] * q[2] - dir[2] * q[1],
            dir[2] * q[0] - dir[0] * q[2],
            dir[0] * q[1] - dir[1] * q[0],
        ];
        assert!(rel(dot(&u[3..], axis), p * len * len / (2.0 * e * i)) < 1e-9);
    }
    let u = cantilever(
        3,
        n,
        l,
        dir,
        area,
        f,
        &[p * dir[0], p * dir[1], p * dir[2], 0.0, 0.0, 0.0],
    );
    assert!(rel(dot(&u[..3], dir), p * len / (e * area)) < 1e-9);
    let u = cantilever(
        3,
        n,
        l,
        dir,
        area,
        f,
        &[0.0, 0.0, 0.0, p * dir[0], p * dir[1], p * dir[2]],
    );
    assert!(
        rel(dot(&u[3..], dir), p * len / (g * j)) < 1e-9,
        "torsion {:?}",
        u
    );
}

/// `kinematic_sensitivity` is `√(gᵀK_e⁺g)` for the strain row and the largest such
/// value over the relative-rotation components, computed here from a dense
/// pseudo-inverse of the element matrix.
#[test]
fn kinematic_sensitivity_equals_the_pseudo_inverse_bound() {
    for dim in [2, 3] {
        for dir in directions(dim) {
            for (l, f) in [(1.0, 0.74), (0.6, 0.2), (1.7, 1.3)] {
                let model = one_beam(dim, dir, l, f);
                let e = model.element(0);
                let m = 2 * beam_fem::dofs_per_particle(dim);
                let k = e.stiffness(dim);
                let evd = Mat::from_fn(m, m, |i, j| k[i * m + j])
                    .self_adjoint_eigen(Side::Lower)
                    .unwrap();
                let (s, u) = (evd.S().column_vector(), evd.U());
                let top = (0..m).map(|q| s[q].abs()).fold(0.0, f64::max);
                let pinv = Mat::from_fn(m, m, |i, j| {
                    (0..m)
                        .filter(|&q| s[q] > 1e-10 * top)
                        .map(|q| u[(i, q)] * u[(j, q)] / s[q])
                        .sum::<f64>()
                });
                let quad = |g: &[f64], h: &[f64]| {
                    let mut x = 0.0;
                    for i in 0..m {
                        for j in 0..m {
                            x += g[i] * pinv[(i, j)] * h[j];
                        }
                    }
                    x
                };
                let dpp = m / 2;
                let mut g = vec![0.0; m];
                for d in 0..dim {
                    g[d] = -e.n[d] / e.length;
                    g[dpp + d] = e.n[d] / e.length;
                }
                let got = beam_fem::kinematic_sensitivity(&model, 0);
                let want = quad(&g, &g).sqrt();
                assert!(
                    (got.strain - want).abs() <= 1e-9 * want,
                    "{got:?} vs {want}"
                );
                // Relative rotation rows θ_i − θ_j, one per rotation component.
                let rot: Vec<usize> = if dim == 2 { vec![2] } else { vec![3, 4, 5] };
                let rows: Vec<Vec<f64>> = rot
                    .iter()
                    .map(|&c| {
                        let mut g = vec![0.0; m];
                        g[c] = 1.0;
                        g[dpp + c] = -1.0;
                        g
                    })
                    .collect();
                let r = rows.len();
                let gram = Mat::from_fn(r, r, |a, b| quad(&rows[a], &rows[b]));
                let want = gram
                    .self_adjoint_eigenvalues(Side::Lower)
                    .unwrap()
                    .into_iter()
                    .fold(0.0, f64::max)
                    .sqrt();
                assert!(
                    (got.rotation - want).abs() <= 1e-9 * want,
                    "dim {dim}: {got:?} vs {want}"
                );
            }
        }
    }
}
