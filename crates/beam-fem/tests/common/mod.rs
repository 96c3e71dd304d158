//! Shared helpers for the integration tests: hand-built lattices and an independent
//! textbook (local frame, `Tᵀ k T`) element matrix.
#![allow(dead_code)]

use beam_fem::{BeamElement, Material};
use lattice_mesh::{Bond, Lattice};

pub fn material(inertia_factor: f64) -> Material {
    Material {
        young: 7.0,
        inertia_factor,
        eps_cr: 1e-3,
        theta_cr: 2e-3,
        thickness: 0.5,
    }
}

/// A straight chain of `n + 1` particles along `dir` (unit), spacing `l`, facet `measure`.
pub fn chain(dim: usize, n: usize, l: f64, dir: [f64; 3], measure: f64) -> Lattice {
    let nuclei: Vec<[f64; 3]> = (0..=n)
        .map(|k| {
            let s = k as f64 * l;
            [s * dir[0], s * dir[1], s * dir[2]]
        })
        .collect();
    let bonds = (0..n)
        .map(|k| bond(&nuclei, k as u32, k as u32 + 1, measure))
        .collect();
    Lattice {
        dim,
        extent: [1.0, 1.0, if dim == 3 { 1.0 } else { 0.0 }],
        cell_measure: vec![1.0; n + 1],
        boundary: vec![0; n + 1],
        nuclei,
        bonds,
    }
}

pub fn bond(nuclei: &[[f64; 3]], i: u32, j: u32, measure: f64) -> Bond {
    let (a, b) = (nuclei[i as usize], nuclei[j as usize]);
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    Bond {
        i,
        j,
        length: l,
        facet_measure: measure,
        facet_centroid: [
            (a[0] + b[0]) / 2.0,
            (a[1] + b[1]) / 2.0,
            (a[2] + b[2]) / 2.0,
        ],
        normal: [d[0] / l, d[1] / l, d[2] / l],
    }
}

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A perturbed grid with bonds to all grid neighbours within one cell (diagonals too),
/// random facet measures: not a Voronoi lattice, but a valid `Lattice` for assembly tests.
pub fn perturbed_grid(dim: usize, n: usize, seed: u64) -> Lattice {
    let mut rng = Rng(seed);
    let nz = if dim == 3 { n } else { 1 };
    let idx = |x: usize, y: usize, z: usize| (z * n + y) * n + x;
    let mut nuclei = vec![[0.0; 3]; n * n * nz];
    for z in 0..nz {
        for y in 0..n {
            for x in 0..n {
                let mut p = [
                    x as f64 + 0.3 * rng.next(),
                    y as f64 + 0.3 * rng.next(),
                    0.0,
                ];
                if dim == 3 {
                    p[2] = z as f64 + 0.3 * rng.next();
                }
                nuclei[idx(x, y, z)] = p;
            }
        }
    }
    let mut bonds = Vec::new();
    for a in 0..nuclei.len() {
        let (ax, ay, az) = (a % n, (a / n) % n, a / (n * n));
        for b in a + 1..nuclei.len() {
            let (bx, by, bz) = (b % n, (b / n) % n, b / (n * n));
            let close = ax.abs_diff(bx) <= 1 && ay.abs_diff(by) <= 1 && az.abs_diff(bz) <= 1;
            if close {
                bonds.push(bond(&nuclei, a as u32, b as u32, 0.2 + rng.next()));
            }
        }
    }
    let np = nuclei.len();
    Lattice {
        dim,
        extent: [n as f64, n as f64, if dim == 3 { n as f64 } else { 0.0 }],
        cell_measure: vec![1.0; np],
        boundary: vec![0; np],
        nuclei,
        bonds,
    }
}

/// Textbook element in the local frame rotated to global axes, `Tᵀ k T`
/// (Przemieniecki 1968 ch. 5), dense row-major `(2·dpp)²`; independent of
/// `BeamElement::block3`.
pub fn textbook_stiffness(e: &BeamElement, dim: usize) -> Vec<f64> {
    let l = e.length;
    // Recover the physical constants from the stored coefficients.
    let ea = e.axial * l;
    let ei = e.bend_near * l / 4.0;
    let gj = e.torsion * l;
    if dim == 2 {
        let (c, s) = (e.n[0], e.n[1]);
        let k = [
            [ea / l, 0.0, 0.0, -ea / l, 0.0, 0.0],
            [
                0.0,
                12.0 * ei / l.powi(3),
                6.0 * ei / l.powi(2),
                0.0,
                -12.0 * ei / l.powi(3),
                6.0 * ei / l.powi(2),
            ],
            [
                0.0,
                6.0 * ei / l.powi(2),
                4.0 * ei / l,
                0.0,
                -6.0 * ei / l.powi(2),
                2.0 * ei / l,
            ],
            [-ea / l, 0.0, 0.0, ea / l, 0.0, 0.0],
            [
                0.0,
                -12.0 * ei / l.powi(3),
                -6.0 * ei / l.powi(2),
                0.0,
                12.0 * ei / l.powi(3),
                -6.0 * ei / l.powi(2),
            ],
            [
                0.0,
                6.0 * ei / l.powi(2),
                2.0 * ei / l,
                0.0,
                -6.0 * ei / l.powi(2),
                4.0 * ei / l,
            ],
        ];
        let r = [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]];
        let mut t = [[0.0; 6]; 6];
        for b in 0..2 {
            for i in 0..3 {
                for j in 0..3 {
                    t[3 * b + i][3 * b + j] = r[i][j];
                }
            }
        }
        return triple(
            &t.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
            &k.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
        );
    }
    let mut k = vec![vec![0.0; 12]; 12];
    let mut set = |i: usize, j: usize, v: f64| {
        k[i][j] = v;
        k[j][i] = v;
    };
    set(0, 0, ea / l);
    set(0, 6, -ea / l);
    set(6, 6, ea / l);
    set(3, 3, gj / l);
    set(3, 9, -gj / l);
    set(9, 9, gj / l);
    let (a, b, c, d) = (
        12.0 * ei / l.powi(3),
        6.0 * ei / l.powi(2),
        4.0 * ei / l,
        2.0 * ei / l,
    );
    // Bending in the local x-y plane (v, θz).
    set(1, 1, a);
    set(1, 5, b);
    set(1, 7, -a);
    set(1, 11, b);
    set(5, 5, c);
    set(5, 7, -b);
    set(5, 11, d);
    set(7, 7, a);
    set(7, 11, -b);
    set(11, 11, c);
    // Bending in the local x-z plane (w, θy).
    set(2, 2, a);
    set(2, 4, -b);
    set(2, 8, -a);
    set(2, 10, -b);
    set(4, 4, c);
    set(4, 8, b);
    set(4, 10, d);
    set(8, 8, a);
    set(8, 10, b);
    set(10, 10, c);
    // Local frame: e1 = n, e2 ⟂ n, e3 = e1 × e2.
    let n = e.n;
    let helper = if n[0].abs() < 0.9 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 1.0, 0.0]
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let mut e2 = cross(n, helper);
    let nn = (e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]).sqrt();
    e2 = [e2[0] / nn, e2[1] / nn, e2[2] / nn];
    let e3 = cross(n, e2);
    let r = [n, e2, e3];
    let mut t = vec![vec![0.0; 12]; 12];
    for blk in 0..4 {
        for i in 0..3 {
            for j in 0..3 {
                t[3 * blk + i][3 * blk + j] = r[i][j];
            }
        }
    }
    triple(&t, &k)
}

fn triple(t: &[Vec<f64>], k: &[Vec<f64>]) -> Vec<f64> {
    let m = t.len();
    let mut out = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            let mut s = 0.0;
            for a in 0..m {
                for b in 0..m {
                    s += t[a][i] * k[a][b] * t[b][j];
                }
            }
            out[i * m + j] = s;
        }
    }
    out
}

/// Dense full (all-dof) stiffness of the intact bonds from the textbook element.
pub fn dense_full(model: &beam_fem::BeamModel, intact: &[bool]) -> Vec<Vec<f64>> {
    let dim = model.dim();
    let dpp = model.dofs_per_particle();
    let nd = model.n_dofs();
    let mut k = vec![vec![0.0; nd]; nd];
    for (b, e) in model.elements().iter().enumerate() {
        if !intact[b] {
            continue;
        }
        let ke = textbook_stiffness(e, dim);
        let m = 2 * dpp;
        let g: Vec<usize> = (0..m)
            .map(|r| {
                if r < dpp {
                    e.i as usize * dpp + r
                } else {
                    e.j as usize * dpp + r - dpp
                }
            })
            .collect();
        for r in 0..m {
            for c in 0..m {
                k[g[r]][g[c]] += ke[r * m + c];
            }
        }
    }
    k
}

/// `K⁻¹ rhs` with a sparse Cholesky factor (the direct reference solve of the tests).
///
/// # Panics
/// If `k` is not SPD.
pub fn solve_spd(k: &beam_fem::CsrMatrix, rhs: &[f64]) -> Vec<f64> {
    let mut x = rhs.to_vec();
    cholesky_updown::UpdatableCholesky::new(k)
        .and_then(|mut chol| chol.solve_in_place(&mut x))
        .expect("the matrix must be SPD");
    x
}
