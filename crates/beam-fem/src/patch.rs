//! How far a bond's strain and relative rotation can move per unit energy of a
//! displacement change, bounded over the bond's patch of neighbouring beams.
//!
//! [`kinematic_sensitivity`] bounds `|g·d|` for the row `g`
//! of a measure (strain, relative rotation) by `√(gᵀ K_e⁺ g) ‖d‖_K`, with the beam's own
//! matrix `K_e ⪯ K`. The sliver facets of a random Voronoi tessellation give beams of tiny
//! section, and for those the bound is useless (a relative rotation of 10² per unit
//! energy norm where the beam's rotation is 10⁻⁴). But two particles cannot turn against
//! each other without bending the other beams that hold them: any sum of intact beams'
//! matrices `K_P ⪯ K` gives `|g·d| ≤ √(gᵀ K_P⁺ g) ‖d‖_K` as well (Cauchy–Schwarz in the
//! `K_P` inner product, `g` vanishing on the null space of `K_P`), and the more beams `P`
//! holds the smaller the bound.
//!
//! [`patch_sensitivity`] takes `P` = the intact beams among the bond's two particles and
//! their neighbours ([`Patch::Neighbours`]), or among the two and their common neighbours
//! only ([`Patch::Common`], fewer dofs for 3D). The patch is connected through the bond, so
//! its null space is its rigid motions, on which `g` vanishes: `gᵀ K_P⁺ g` is `gᵀ K̃⁻¹ g`
//! with one particle's dofs held fixed (`K̃` SPD), solved by a dense Cholesky
//! factorisation. In 3D the three rotation rows
//! are bounded together by the square root of the trace of `G K_P⁺ Gᵀ` (at most `√3` above
//! its largest eigenvalue). The result is never above the single-beam bound.

use crate::{BeamModel, KinematicSensitivity, kinematic_sensitivity};

/// Which beams around a bond its patch holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Patch {
    /// The intact beams among the bond's particles and the neighours they share.
    Common,
    /// The intact beams among the bond's particles and all their neighbours.
    Neighbours,
}

/// [`KinematicSensitivity`] of bond `bond` over its `patch` of the `intact` beams (module
/// doc): a rigorous bound for every stiffness `K` that holds those beams.
///
/// # Panics
/// If `bond` is out of range or `intact.len()` is not the model's bond count.
pub fn patch_sensitivity(
    model: &BeamModel,
    intact: &[bool],
    bond: usize,
    patch: Patch,
) -> KinematicSensitivity {
    assert_eq!(intact.len(), model.n_bonds(), "intact has the wrong length");
    let beam = kinematic_sensitivity(model, bond);
    let e = model.element(bond);
    let (dim, dpp) = (model.dim(), model.dofs_per_particle());
    // Particles of the patch with their positions relative to particle i.
    let mut parts: Vec<(u32, [f64; 3])> = vec![(e.i, [0.0; 3]), (e.j, scaled(e.n, e.length))];
    let around = |q: u32| -> Vec<(u32, [f64; 3])> {
        let mut v: Vec<(u32, [f64; 3])> = model
            .neighbours(q as usize)
            .iter()
            .filter(|nb| intact[nb.bond as usize])
            .map(|nb| {
                let el = model.element(nb.bond as usize);
                let sign = if el.i == q { 1.0 } else { -1.0 };
                (nb.particle, scaled(el.n, sign * el.length))
            })
            .collect();
        v.sort_by_key(|x| x.0);
        v
    };
    let (ni, nj) = (around(e.i), around(e.j));
    for (q, offset) in &ni {
        let shared = nj.binary_search_by_key(q, |x| x.0).is_ok();
        if *q != e.j && (shared || patch == Patch::Neighbours) {
            parts.push((*q, *offset));
        }
    }
    if patch == Patch::Neighbours {
        let xj = parts[1].1;
        for (q, offset) in &nj {
            if *q != e.i && ni.binary_search_by_key(q, |x| x.0).is_err() {
                parts.push((
                    *q,
                    [xj[0] + offset[0], xj[1] + offset[1], xj[2] + offset[2]],
                ));
            }
        }
    }
    parts.sort_by_key(|x| x.0);
    let index = |q: u32| parts.binary_search_by_key(&q, |x| x.0).ok();
    let nd = parts.len() * dpp;
    let m = 2 * dpp;
    let mut k = vec![0.0; nd * nd];
    let mut ke = vec![0.0; m * m];
    for (a, &(q, _)) in parts.iter().enumerate() {
        for nb in model.neighbours(q as usize) {
            let b = nb.bond as usize;
            if !intact[b] || index(nb.particle).is_none_or(|c| c < a) {
                continue;
            }
            let el = model.element(b);
            el.stiffness_into(dim, &mut ke);
            let base = [index(el.i), index(el.j)].map(|x| x.expect("in the patch") * dpp);
            for r in 0..m {
                for c in 0..m {
                    let (gr, gc) = (base[r / dpp] + r % dpp, base[c / dpp] + c % dpp);
                    k[gr * nd + gc] += ke[r * m + c];
                }
            }
        }
    }
    // Particle i's dofs held fixed: every displacement is a rigid motion (on which `g`
    // and the energy vanish) plus one that is zero at i, so the bound is unchanged and
    // the matrix left is SPD (the patch is connected).
    let pi = index(e.i).expect("in the patch") * dpp;
    let keep: Vec<usize> = (0..nd).filter(|&r| !(pi..pi + dpp).contains(&r)).collect();
    let nk = keep.len();
    let mut k: Vec<f64> = keep
        .iter()
        .flat_map(|&r| keep.iter().map(move |&c| (r, c)))
        .map(|(r, c)| k[r * nd + c])
        .collect();
    if !cholesky_in_place(&mut k, nk) {
        return beam;
    }
    let pj = index(e.j).expect("in the patch") * dpp;
    let mut g = vec![0.0; nd];
    let mut z = vec![0.0; nk];
    let mut quad = |set: &dyn Fn(&mut [f64])| -> f64 {
        g.fill(0.0);
        set(&mut g);
        for (zi, &r) in z.iter_mut().zip(&keep) {
            *zi = g[r];
        }
        let rhs = z.clone();
        cholesky_solve(&k, nk, &mut z);
        rhs.iter().zip(&z).map(|(a, b)| a * b).sum::<f64>().max(0.0)
    };
    let strain = quad(&|g: &mut [f64]| {
        for d in 0..dim {
            g[pi + d] = -e.n[d] / e.length;
            g[pj + d] = e.n[d] / e.length;
        }
    });
    let rotations = if dim == 2 { 2..3 } else { 3..6 };
    let rotation: f64 = rotations
        .map(|t| {
            quad(&|g: &mut [f64]| {
                g[pi + t] = 1.0;
                g[pj + t] = -1.0;
            })
        })
        .sum();
    // Round-off of the factorisation: a relative 1e-9 more.
    let grow = 1.0 + 1e-9;
    KinematicSensitivity {
        strain: (strain * grow).sqrt().min(beam.strain),
        rotation: (rotation * grow).sqrt().min(beam.rotation),
    }
}

fn scaled(n: [f64; 3], s: f64) -> [f64; 3] {
    [n[0] * s, n[1] * s, n[2] * s]
}

/// Lower Cholesky factor of the row-major `n × n` matrix `a`, in place (lower triangle);
/// `false` if a pivot is not positive.
fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let d = a[j * n + j] - (0..j).map(|k| a[j * n + k] * a[j * n + k]).sum::<f64>();
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let s = a[i * n + j] - (0..j).map(|k| a[i * n + k] * a[j * n + k]).sum::<f64>();
            a[i * n + j] = s / d;
        }
    }
    true
}

/// `b ← (L Lᵀ)⁻¹ b` with the factor of [`cholesky_in_place`].
fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let s: f64 = (0..i).map(|k| l[i * n + k] * b[k]).sum();
        b[i] = (b[i] - s) / l[i * n + i];
    }
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|k| l[k * n + i] * b[k]).sum();
        b[i] = (b[i] - s) / l[i * n + i];
    }
}
