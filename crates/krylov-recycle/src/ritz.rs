//! Ritz pairs of the first system from its CG coefficients, and their selection
//! (Algorithm 3 of the paper).
//!
//! CG on `M⁻¹K` is a Lanczos process in disguise: with `α_j`, `β_j = (g_{j+1},
//! z_{j+1})/(g_j, z_j)` the CG coefficients, the tridiagonal
//!
//! ```text
//! H_p = tridiag(η_{j−1}, ζ_j, η_j),  ζ_0 = 1/α_0,  ζ_j = 1/α_j + β_{j−1}/α_{j−1},
//! η_j = √β_j / α_j   (the coupling between rows j and j+1),
//! ```
//!
//! is `Vᵀ K V` for the M-orthonormal Lanczos vectors `v_j = (−1)^j z_j / (g_j,
//! z_j)^{1/2}`, so its eigenvalues θ are Ritz values of `M⁻¹K` and `y = V q` its Ritz
//! vectors (Saad 2003, §6.7.3). The extreme Ritz values converge first.
//!
//! # Selection (Algorithm 3, line 7) and pairing
//! The eigenvalues of `H_p` (`θ_p^1 ≥ … ≥ θ_p^p`) and of its leading `(p−1)×(p−1)` block
//! `H_{p−1}` are computed (faer dense self-adjoint eigensolver). Each `θ_p^j` is paired
//! with the *nearest* eigenvalue of `H_{p−1}` (by interlacing it is `θ_{p−1}^{j−1}` or
//! `θ_{p−1}^j`; the paper writes `θ_{p−1}^{j−1}`), and its Ritz vector is kept when
//! `|θ_p^j − θ_{p−1}^{nearest}| / θ_p^j ≤ δ`. With `p = 1` nothing is kept unless
//! `δ = ∞`. `max_kept` keeps the best converged (smallest relative change).
//!
//! # References
//! - Y. Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., SIAM 2003, §6.7.3.
//! - C. Rey, F. Risler, "A Rayleigh–Ritz preconditioner for the iterative solution to
//!   large scale nonlinear problems", Numer. Algorithms 17 (1998) 279–311,
//!   doi:10.1023/A:1016632715937.
//! - P. Gosselet, C. Rey, "On a selective reuse of Krylov subspaces for
//!   Newton–Krylov approaches in nonlinear elasticity", Domain Decomposition Methods in
//!   Science and Engineering (2002) 419–426.

use faer::{Mat, Side};

use crate::params::ProjectorStorage;

/// The `p × p` Lanczos tridiagonal of a CG run: `(diagonal ζ, off-diagonal η)`.
///
/// # Panics
/// If `beta.len() + 1 < alpha.len()`.
pub fn lanczos_tridiagonal(alpha: &[f64], beta: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let p = alpha.len();
    assert!(beta.len() + 1 >= p);
    let mut zeta = Vec::with_capacity(p);
    let mut eta = Vec::with_capacity(p.saturating_sub(1));
    for j in 0..p {
        let mut d = 1.0 / alpha[j];
        if j > 0 {
            d += beta[j - 1] / alpha[j - 1];
        }
        zeta.push(d);
        if j + 1 < p {
            eta.push(beta[j].sqrt() / alpha[j]);
        }
    }
    (zeta, eta)
}

fn dense(zeta: &[f64], eta: &[f64], m: usize) -> Mat<f64> {
    Mat::from_fn(m, m, |i, j| {
        if i == j {
            zeta[i]
        } else if i == j + 1 {
            eta[j]
        } else if j == i + 1 {
            eta[i]
        } else {
            0.0
        }
    })
}

/// Eigenvalues of the Lanczos tridiagonal of the first `m` steps, in decreasing order.
pub fn ritz_values(alpha: &[f64], beta: &[f64], m: usize) -> Vec<f64> {
    if m == 0 {
        return Vec::new();
    }
    let (z, e) = lanczos_tridiagonal(&alpha[..m], beta);
    let mut v = dense(&z, &e, m)
        .self_adjoint_eigenvalues(Side::Lower)
        .unwrap_or_default();
    v.reverse();
    v
}

/// The selected Ritz pairs.
#[derive(Debug, Clone, Default)]
pub struct RitzSelection {
    /// All Ritz values θ_p, decreasing.
    pub all_values: Vec<f64>,
    /// Kept Ritz values.
    pub values: Vec<f64>,
    /// Relative changes `|θ_p − θ_{p−1}| / θ_p` of the kept values.
    pub changes: Vec<f64>,
    /// Eigenvectors q of H_p for the kept values, column-major `p × kept`.
    pub q: Vec<f64>,
    /// Positions of the kept values in `all_values`, increasing.
    pub index: Vec<usize>,
    /// `p`.
    pub p: usize,
}

/// Algorithm 3: eigen-decomposes `H_p` and `H_{p−1}` and keeps the Ritz pairs whose
/// value moved by at most `δ` relatively (see the module doc for the pairing).
pub fn select_ritz(
    alpha: &[f64],
    beta: &[f64],
    delta: f64,
    max_kept: Option<usize>,
) -> RitzSelection {
    let p = alpha.len();
    if p == 0 {
        return RitzSelection::default();
    }
    let (z, e) = lanczos_tridiagonal(alpha, beta);
    let h = dense(&z, &e, p);
    let Ok(evd) = h.self_adjoint_eigen(Side::Lower) else {
        return RitzSelection::default();
    };
    let s = evd.S().column_vector();
    let u = evd.U();
    // Decreasing order: faer returns nondecreasing.
    let theta: Vec<f64> = (0..p).rev().map(|i| s[i]).collect();
    let prev = ritz_values(alpha, beta, p - 1); // decreasing
    let mut cands: Vec<(usize, f64)> = Vec::new();
    for (jj, &t) in theta.iter().enumerate() {
        let change = if prev.is_empty() {
            f64::INFINITY
        } else {
            // Nearest eigenvalue of H_{p−1} (prev is sorted decreasing).
            let k = prev.partition_point(|&x| x > t);
            let mut best = f64::INFINITY;
            for c in [k.wrapping_sub(1), k] {
                if let Some(&x) = prev.get(c) {
                    best = best.min((t - x).abs());
                }
            }
            best / t.abs()
        };
        if change <= delta || delta == f64::INFINITY {
            cands.push((jj, change));
        }
    }
    if let Some(m) = max_kept
        && cands.len() > m
    {
        cands.sort_by(|a, b| a.1.total_cmp(&b.1));
        cands.truncate(m);
        cands.sort_by_key(|c| c.0);
    }
    let mut q = Vec::with_capacity(p * cands.len());
    for &(jj, _) in &cands {
        let col = p - 1 - jj;
        q.extend((0..p).map(|i| u[(i, col)]));
    }
    RitzSelection {
        values: cands.iter().map(|c| theta[c.0]).collect(),
        changes: cands.iter().map(|c| c.1).collect(),
        index: cands.iter().map(|c| c.0).collect(),
        all_values: theta,
        q,
        p,
    }
}

/// Bytes one CG iteration preconditioned by a triangular factor `L` reads: the SpMV with
/// `K` and the forward and backward solves with `L` (12 bytes per stored entry: value and
/// column index) and some fourteen passes over `n`-vectors.
pub fn iteration_bytes(n: usize, nnz_k: usize, nnz_l: usize) -> f64 {
    12.0 * nnz_k as f64 + 24.0 * nnz_l as f64 + 112.0 * n as f64
}

/// The cost of one kept vector relative to a CG iteration: the projector reads its rows of
/// `C` and `CᵀK` every iteration ([`crate::srks`]), `16 n` bytes, or `12 n` with `C` in
/// `f32` ([`ProjectorStorage::Single`]).
pub fn vector_cost(n: usize, nnz_k: usize, nnz_l: usize, storage: ProjectorStorage) -> f64 {
    let bytes = match storage {
        ProjectorStorage::Double => 16.0,
        ProjectorStorage::Single => 12.0,
    };
    bytes * n as f64 / iteration_bytes(n, nnz_k, nnz_l)
}

/// Of the converged pairs of `sel`, those at the two ends of the spectrum whose deflation
/// pays for the projector's cost, by the CG bound: deflating the `i` smallest and `j`
/// largest Ritz values changes the bound's `√κ` from `√(θ_1/θ_p)` to
/// `√(θ_{j+1}/θ_{p−i})` and makes an iteration `1 + (i + j)·cost` times as dear; the
/// `(i, j)` that minimise the product are kept (the fewer vectors on a tie), `i` and `j`
/// within the runs of converged values at each end and `i + j ≤ max_kept`.
///
/// A converged value inside the spectrum leaves `κ` as it is and is not kept. With an
/// incomplete Cholesky preconditioner on a lattice the top of the spectrum is a cluster
/// (PA: 86 converged values between 1.11 and 1.38, many of them copies of one another)
/// whose deflation cuts `√κ` by a tenth, while the 17 converged smallest values span
/// 2·10⁻⁵ to 4.4·10⁻³: those are kept.
pub fn keep_paying(sel: &RitzSelection, cost: f64, max_kept: Option<usize>) -> RitzSelection {
    let all = &sel.all_values;
    let p = all.len();
    let mut converged = vec![false; p];
    for &i in &sel.index {
        converged[i] = true;
    }
    let top = converged.iter().take_while(|&&c| c).count();
    let bottom = converged.iter().rev().take_while(|&&c| c).count();
    let cap = max_kept.unwrap_or(usize::MAX);
    let mut best = (f64::INFINITY, 0, 0);
    for i in 0..=bottom {
        for j in 0..=top {
            if i + j >= p || i + j > cap {
                break;
            }
            let (hi, lo) = (all[j], all[p - 1 - i]);
            if !(lo > 0.0 && hi >= lo) {
                continue;
            }
            let score = (hi / lo).sqrt() * (1.0 + (i + j) as f64 * cost);
            if score < best.0 {
                best = (score, i, j);
            }
        }
    }
    let (_, i, j) = best;
    let keep = |k: usize| k < j || k >= p - i;
    let mut out = RitzSelection {
        all_values: all.clone(),
        p: sel.p,
        ..RitzSelection::default()
    };
    for (pos, &k) in sel.index.iter().enumerate() {
        if keep(k) {
            out.values.push(sel.values[pos]);
            out.changes.push(sel.changes[pos]);
            out.index.push(k);
            out.q
                .extend_from_slice(&sel.q[pos * sel.p..(pos + 1) * sel.p]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A selection over `values` (decreasing) with the pairs at `converged` kept, each with
    /// a distinct eigenvector column (`q` column `c` holds `c + 1` everywhere).
    fn selection(values: &[f64], converged: &[usize]) -> RitzSelection {
        let p = values.len();
        RitzSelection {
            all_values: values.to_vec(),
            values: converged.iter().map(|&i| values[i]).collect(),
            changes: converged.iter().map(|&i| i as f64 * 1e-12).collect(),
            q: converged
                .iter()
                .flat_map(|&i| std::iter::repeat_n(i as f64 + 1.0, p))
                .collect(),
            index: converged.to_vec(),
            p,
        }
    }

    /// Ten values in a top cluster (1.4 down to 1.1), twenty in the middle (1.05 down to
    /// 0.015) and a tail of five small ones (1e-3 down to 1e-5): converged are the
    /// cluster, the tail and one middle value.
    fn cluster_and_tail() -> (Vec<f64>, Vec<usize>) {
        let mut v: Vec<f64> = (0..10).map(|i| 1.4 - 0.3 * i as f64 / 9.0).collect();
        v.extend((0..20).map(|i| 1.05 * 0.8f64.powi(i)));
        v.extend([1e-3, 3e-4, 1e-4, 3e-5, 1e-5]);
        let mut conv: Vec<usize> = (0..10).collect();
        conv.push(15);
        conv.extend(30..35);
        (v, conv)
    }

    #[test]
    fn the_tail_pays_and_the_cluster_does_not() {
        let (v, conv) = cluster_and_tail();
        let sel = selection(&v, &conv);
        let kept = keep_paying(&sel, 0.02, None);
        // Deflating the whole cluster divides √κ by √(1.4/1.05) = 1.15 for 10 vectors
        // (an iteration ×1.2), its first value by 1.01 for ×1.02; the tail divides it by
        // √(1.05·0.8¹⁹/1e-5) = 39 for 5 vectors.
        assert_eq!(kept.index, vec![30, 31, 32, 33, 34]);
        assert_eq!(kept.values, [1e-3, 3e-4, 1e-4, 3e-5, 1e-5]);
        for (c, &i) in kept.index.iter().enumerate() {
            assert!(
                kept.q[c * v.len()..(c + 1) * v.len()]
                    .iter()
                    .all(|&x| x == i as f64 + 1.0)
            );
            assert_eq!(kept.changes[c], i as f64 * 1e-12);
        }
        assert_eq!(kept.all_values, v);
    }

    #[test]
    fn free_vectors_keep_both_ends_and_never_the_middle() {
        let (v, conv) = cluster_and_tail();
        let kept = keep_paying(&selection(&v, &conv), 0.0, None);
        let expected: Vec<usize> = (0..10).chain(30..35).collect();
        assert_eq!(
            kept.index, expected,
            "the converged middle value 15 stays out"
        );
    }

    #[test]
    fn dear_vectors_keep_nothing_and_the_cap_holds() {
        let (v, conv) = cluster_and_tail();
        let sel = selection(&v, &conv);
        assert!(keep_paying(&sel, 1e6, None).index.is_empty());
        let capped = keep_paying(&sel, 0.02, Some(3));
        // Three vectors: the three smallest (the bound becomes √(1.4/3e-4)).
        assert_eq!(capped.index, vec![32, 33, 34]);
        assert!(keep_paying(&sel, 0.02, Some(0)).index.is_empty());
    }

    #[test]
    fn a_run_broken_by_an_unconverged_value_stops_there() {
        let (v, mut conv) = cluster_and_tail();
        conv.retain(|&i| i != 32);
        let kept = keep_paying(&selection(&v, &conv), 0.02, None);
        // Only 33 and 34 are reachable from the bottom without deflating 32.
        assert_eq!(kept.index, vec![33, 34]);
    }

    #[test]
    fn the_cost_of_a_vector_is_its_share_of_an_iterations_bytes() {
        // PA: n = 240 000, nnz(K) = 5.0 M, nnz(L) = 4.6 M: 3.84 MB of 197 MB.
        let c = vector_cost(240_000, 5_000_000, 4_600_000, ProjectorStorage::Double);
        assert!((c - 3.84e6 / 197.28e6).abs() < 1e-12, "{c}");
        let c = vector_cost(240_000, 5_000_000, 4_600_000, ProjectorStorage::Single);
        assert!((c - 2.88e6 / 197.28e6).abs() < 1e-12, "{c}");
        assert_eq!(iteration_bytes(1, 1, 1), 12.0 + 24.0 + 112.0);
    }
}
