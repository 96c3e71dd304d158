//! Fill-reducing orderings for the sparse Cholesky factor of [`crate::UpdatableCholesky`], and
//! the symbolic analysis whose factor size and flop count a caller can use to budget memory
//! and time before factoring.
//!
//! * [`FillOrdering::Amd`]: faer's approximate minimum degree. Best on 2D lattices.
//! * [`FillOrdering::NestedDissection`]: METIS `METIS_NodeND` (vendored METIS 5 through
//!   the `metis-sys` crate) on the *compressed* graph: consecutive rows with the same
//!   column pattern — the 3 or 6 dofs of one particle — are one vertex, weighted by their
//!   count, so METIS sees the particle graph (6× fewer vertices, 36× fewer edges in 3D)
//!   and the dofs of a vertex stay together in the ordering. Nested dissection is what
//!   makes a 3D factor fit: a `k³` grid-like graph gets `O(n^{4/3})` fill instead of
//!   AMD's larger one.
//! * [`FillOrdering::Auto`] (the default): both are analysed and the one whose factor
//!   takes fewer flops is kept. The analysis is symbolic only (METIS plus faer's
//!   elimination tree and column counts), a small fraction of a numeric factorisation.
//!
//! METIS is run with a fixed seed, one call at a time (its random state is global), so
//! the ordering — and every result computed with the factor — is the same on every run.
//!
//! # Example
//! ```
//! use cholesky_updown::{synthetic, FillOrdering, UpdatableCholesky, UpdownParams};
//!
//! let lattice = synthetic::spring_network_2d(8, 8, 1);
//! let params = UpdownParams {
//!     ordering: FillOrdering::NestedDissection,
//!     ..UpdownParams::default()
//! };
//! let chol = UpdatableCholesky::with_params(&lattice.matrix, params)?;
//! assert_eq!(chol.stats().ordering, FillOrdering::NestedDissection);
//! # Ok::<(), cholesky_updown::UpdownError>(())
//! ```
//!
//! # References
//! * G. Karypis, V. Kumar (1998), *A fast and high quality multilevel scheme for
//!   partitioning irregular graphs*, SIAM J. Sci. Comput. 20(1):359–392.
//! * A. George (1973), *Nested dissection of a regular finite element mesh*, SIAM J.
//!   Numer. Anal. 10(2):345–363 — the `O(n^{4/3})` fill in 3D.

use std::fmt;
use std::sync::Mutex;

use faer::sparse::SymbolicSparseColMatRef;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};

pub(crate) static METIS_LOCK: Mutex<()> = Mutex::new(());

/// Why a symbolic analysis failed.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum AnalysisError {
    /// faer's symbolic Cholesky failed (index overflow, out of memory).
    #[error("faer symbolic analysis: {0}")]
    Faer(String),
    /// faer chose a simplicial factor although a supernodal one was asked for.
    #[error("faer returned a simplicial analysis")]
    Simplicial,
    /// The compressed graph is too large for METIS's 32-bit indices.
    #[error("METIS: the {0} of the compressed graph exceeds its 32-bit indices")]
    MetisIndexOverflow(&'static str),
    /// METIS failed or returned an invalid permutation.
    #[error("METIS: {0}")]
    Metis(String),
}

/// Which fill-reducing ordering to use for a sparse Cholesky factor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FillOrdering {
    /// Approximate minimum degree (faer).
    Amd,
    /// METIS nested dissection on the graph of groups of identical rows.
    NestedDissection,
    /// Analyse both and keep the one with the cheaper factorisation.
    #[default]
    Auto,
}

impl FillOrdering {
    /// Short name, as accepted by [`FillOrdering::parse`].
    pub fn name(self) -> &'static str {
        match self {
            Self::Amd => "amd",
            Self::NestedDissection => "nd",
            Self::Auto => "auto",
        }
    }

    /// `"amd"`, `"nd"` (or `"metis"`), `"auto"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "amd" => Some(Self::Amd),
            "nd" | "metis" => Some(Self::NestedDissection),
            "auto" => Some(Self::Auto),
            _ => None,
        }
    }
}

impl fmt::Display for FillOrdering {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A symbolic supernodal analysis together with the ordering that produced it.
#[derive(Debug)]
pub struct Analysis {
    /// faer's symbolic factor (supernodal forced).
    pub symbolic: SymbolicCholesky<usize>,
    /// `fwd[i]`: original index of row `i` of the permuted matrix.
    pub fwd: Vec<usize>,
    /// `inv[j]`: permuted position of original index `j`.
    pub inv: Vec<usize>,
    /// [`FillOrdering::Amd`] or [`FillOrdering::NestedDissection`]: the one used.
    pub used: FillOrdering,
    /// Flops of the numeric factorisation, `Σ_j c_j²` over the column counts `c_j`.
    pub factor_flops: f64,
    /// Fingerprint of the pattern analysed ([`pattern_fingerprint`]), so that an analysis
    /// handed on to a factorisation can be checked against its matrix.
    pub pattern: u64,
}

/// A 64-bit fingerprint (FNV-1a over the dimension and both index arrays) of a pattern.
pub fn pattern_fingerprint(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |x: usize| {
        h ^= x as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    };
    eat(n);
    col_ptr.iter().for_each(|&x| eat(x));
    row_idx.iter().for_each(|&x| eat(x));
    h
}

/// Symbolic supernodal analysis of the symmetric pattern `(col_ptr, row_idx)` of an
/// `n × n` matrix in CSC form with `ordering`. Give both triangles: nested dissection
/// groups identical columns only in a full pattern (with the lower triangle alone it
/// still works, one vertex per column, more slowly).
///
/// # Errors
/// [`AnalysisError`] when METIS or faer's analysis fails (index overflow, out of memory).
pub fn analyse(
    n: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
    ordering: FillOrdering,
) -> Result<Analysis, AnalysisError> {
    let mut a = match ordering {
        FillOrdering::Amd => symbolic_amd(n, col_ptr, row_idx),
        FillOrdering::NestedDissection => symbolic_nd(n, col_ptr, row_idx),
        FillOrdering::Auto => {
            // The two analyses are independent: run them at once when there is a second
            // core (the choice, and so the result, is the same either way).
            let (amd, nd) = if std::thread::available_parallelism().is_ok_and(|p| p.get() > 1) {
                std::thread::scope(|sc| {
                    let nd = sc.spawn(|| symbolic_nd(n, col_ptr, row_idx));
                    let amd = symbolic_amd(n, col_ptr, row_idx);
                    let nd = nd.join().unwrap_or_else(|_| {
                        Err(AnalysisError::Metis("nested dissection panicked".into()))
                    });
                    (amd, nd)
                })
            } else {
                (
                    symbolic_amd(n, col_ptr, row_idx),
                    symbolic_nd(n, col_ptr, row_idx),
                )
            };
            let amd = amd?;
            match nd {
                Ok(nd) if nd.factor_flops < amd.factor_flops => Ok(nd),
                _ => Ok(amd),
            }
        }
    }?;
    a.pattern = pattern_fingerprint(n, col_ptr, row_idx);
    Ok(a)
}

fn params() -> CholeskySymbolicParams<'static> {
    CholeskySymbolicParams {
        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
        ..Default::default()
    }
}

fn symbolic_amd(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Result<Analysis, AnalysisError> {
    let a = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
    let symbolic =
        factorize_symbolic_cholesky(a, faer::Side::Lower, SymmetricOrdering::Amd, params())
            .map_err(|e| AnalysisError::Faer(format!("{e:?}")))?;
    finish(symbolic, None, FillOrdering::Amd)
}

fn symbolic_nd(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Result<Analysis, AnalysisError> {
    let (fwd, inv) = nested_dissection(n, col_ptr, row_idx)?;
    let perm = faer::perm::PermRef::new_checked(&fwd, &inv, n);
    let a = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
    let symbolic = factorize_symbolic_cholesky(
        a,
        faer::Side::Lower,
        SymmetricOrdering::Custom(perm),
        params(),
    )
    .map_err(|e| AnalysisError::Faer(format!("{e:?}")))?;
    finish(symbolic, Some((fwd, inv)), FillOrdering::NestedDissection)
}

/// The [`Analysis`] of `symbolic`, with the permutation it holds (faer may compose a given
/// ordering with its own postorder, so it is read back), else `given`, else the identity.
fn finish(
    symbolic: SymbolicCholesky<usize>,
    given: Option<(Vec<usize>, Vec<usize>)>,
    used: FillOrdering,
) -> Result<Analysis, AnalysisError> {
    let (fwd, inv) = match (symbolic.perm(), given) {
        (Some(p), _) => {
            let (f, i) = p.arrays();
            (f.to_vec(), i.to_vec())
        }
        (None, Some(g)) => g,
        (None, None) => {
            let n = symbolic.nrows();
            ((0..n).collect(), (0..n).collect())
        }
    };
    let factor_flops = factor_flops(&symbolic)?;
    Ok(Analysis {
        symbolic,
        fwd,
        inv,
        used,
        factor_flops,
        pattern: 0,
    })
}

/// `Σ_j c_j²` over the column counts of a supernodal analysis.
pub(crate) fn factor_flops(symbolic: &SymbolicCholesky<usize>) -> Result<f64, AnalysisError> {
    let faer::sparse::linalg::cholesky::SymbolicCholeskyRaw::Supernodal(s) = symbolic.raw() else {
        return Err(AnalysisError::Simplicial);
    };
    let mut flops = 0.0f64;
    for j in 0..s.n_supernodes() {
        let w = s.supernode_end()[j] - s.supernode_begin()[j];
        let h = s.supernode(j).pattern().len();
        for i in 0..w {
            let c = (w - i + h) as f64;
            flops += c * c;
        }
    }
    Ok(flops)
}

/// Groups of consecutive indices whose columns have the same pattern: `start[g]..start[g+1]`.
fn identical_column_groups(n: usize, col_ptr: &[usize], row_idx: &[usize]) -> Vec<usize> {
    let mut start = vec![0];
    for j in 1..n {
        let a = &row_idx[col_ptr[j - 1]..col_ptr[j]];
        let b = &row_idx[col_ptr[j]..col_ptr[j + 1]];
        if a != b {
            start.push(j);
        }
    }
    start.push(n);
    start
}

/// The graph METIS sees: one vertex per group of consecutive indices with identical
/// columns (`start[g]..start[g + 1]`, weighted by its size), edges symmetrised, no self
/// loops.
pub(crate) struct QuotientGraph {
    pub start: Vec<usize>,
    pub xadj: Vec<metis_sys::idx_t>,
    pub adjncy: Vec<metis_sys::idx_t>,
    pub vwgt: Vec<metis_sys::idx_t>,
}

/// The [`QuotientGraph`] of a symmetric pattern (CSC, or CSR: the same arrays).
pub(crate) fn quotient_graph(
    n: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
) -> Result<QuotientGraph, AnalysisError> {
    let start = identical_column_groups(n, col_ptr, row_idx);
    let groups = start.len() - 1;
    let mut group_of = vec![0u32; n];
    for g in 0..groups {
        group_of[start[g]..start[g + 1]].fill(g as u32);
    }
    // Quotient graph from the first column of each group (the others are identical),
    // symmetrised: METIS needs both directions and no self loops.
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for g in 0..groups {
        let j = start[g];
        for &i in &row_idx[col_ptr[j]..col_ptr[j + 1]] {
            let h = group_of[i];
            if h != g as u32 {
                pairs.push((g as u32, h));
                pairs.push((h, g as u32));
            }
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    let too_big = AnalysisError::MetisIndexOverflow;
    let mut xadj: Vec<metis_sys::idx_t> = Vec::with_capacity(groups + 1);
    let mut adjncy: Vec<metis_sys::idx_t> = Vec::with_capacity(pairs.len());
    xadj.push(0);
    let mut p = 0;
    for g in 0..groups as u32 {
        while p < pairs.len() && pairs[p].0 == g {
            adjncy.push(pairs[p].1 as metis_sys::idx_t);
            p += 1;
        }
        xadj.push(metis_sys::idx_t::try_from(adjncy.len()).map_err(|_| too_big("edge count"))?);
    }
    drop(pairs);
    let vwgt: Vec<metis_sys::idx_t> = (0..groups)
        .map(|g| (start[g + 1] - start[g]) as metis_sys::idx_t)
        .collect();
    Ok(QuotientGraph {
        start,
        xadj,
        adjncy,
        vwgt,
    })
}

/// METIS nested dissection of the pattern, on its compressed graph; returns `(fwd, inv)`.
pub(crate) fn nested_dissection(
    n: usize,
    col_ptr: &[usize],
    row_idx: &[usize],
) -> Result<(Vec<usize>, Vec<usize>), AnalysisError> {
    if n == 0 {
        return Ok((Vec::new(), Vec::new()));
    }
    let QuotientGraph {
        start,
        mut xadj,
        mut adjncy,
        mut vwgt,
    } = quotient_graph(n, col_ptr, row_idx)?;
    let groups = start.len() - 1;
    let mut nvtxs = metis_sys::idx_t::try_from(groups)
        .map_err(|_| AnalysisError::MetisIndexOverflow("vertex count"))?;
    let mut gperm: Vec<metis_sys::idx_t> = vec![0; groups];
    let mut giperm: Vec<metis_sys::idx_t> = vec![0; groups];
    if groups > 1 {
        // METIS keeps its random state in globals: concurrent calls would race on it
        // and lose determinism, so they are serialised.
        let _guard = METIS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let mut options = [0 as metis_sys::idx_t; metis_sys::METIS_NOPTIONS as usize];
        // SAFETY: every pointer refers to a live, correctly sized buffer (`options` has
        // METIS_NOPTIONS entries, `xadj` groups + 1, `adjncy` xadj[groups], `vwgt`,
        // `gperm` and `giperm` groups each); METIS only reads the graph and writes the
        // two permutations.
        let status = unsafe {
            metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr());
            options[metis_sys::moptions_et_METIS_OPTION_NUMBERING as usize] = 0;
            options[metis_sys::moptions_et_METIS_OPTION_SEED as usize] = 4321;
            metis_sys::METIS_NodeND(
                &mut nvtxs,
                xadj.as_mut_ptr(),
                adjncy.as_mut_ptr(),
                vwgt.as_mut_ptr(),
                options.as_mut_ptr(),
                gperm.as_mut_ptr(),
                giperm.as_mut_ptr(),
            )
        };
        if status != metis_sys::rstatus_et_METIS_OK {
            return Err(AnalysisError::Metis(format!(
                "METIS_NodeND failed with status {status}"
            )));
        }
    }
    // gperm[new] = old group. Expand groups into their indices, in order.
    let mut fwd = Vec::with_capacity(n);
    for &g in &gperm {
        let g = g as usize;
        fwd.extend(start[g]..start[g + 1]);
    }
    if fwd.len() != n {
        return Err(AnalysisError::Metis(
            "METIS returned an invalid permutation".into(),
        ));
    }
    let mut inv = vec![usize::MAX; n];
    for (new, &old) in fwd.iter().enumerate() {
        inv[old] = new;
    }
    if inv.contains(&usize::MAX) {
        return Err(AnalysisError::Metis(
            "METIS returned an invalid permutation".into(),
        ));
    }
    Ok((fwd, inv))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Full CSC pattern of a `k × k × k` grid graph with `b` dofs per node.
    fn grid_3d(k: usize, b: usize) -> (usize, Vec<usize>, Vec<usize>) {
        let node = |x: usize, y: usize, z: usize| (x * k + y) * k + z;
        let n = k * k * k * b;
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for x in 0..k {
            for y in 0..k {
                for z in 0..k {
                    let p = node(x, y, z);
                    let mut nb = vec![p];
                    if x + 1 < k {
                        nb.push(node(x + 1, y, z));
                    }
                    if y + 1 < k {
                        nb.push(node(x, y + 1, z));
                    }
                    if z + 1 < k {
                        nb.push(node(x, y, z + 1));
                    }
                    for q in nb {
                        for a in 0..b {
                            for c in 0..b {
                                let (i, j) = (q * b + a, p * b + c);
                                cols[j].push(i);
                                if i != j {
                                    cols[i].push(j);
                                }
                            }
                        }
                    }
                }
            }
        }
        let mut col_ptr = vec![0];
        let mut row_idx = Vec::new();
        for mut c in cols {
            c.sort_unstable();
            c.dedup();
            row_idx.extend(c);
            col_ptr.push(row_idx.len());
        }
        (n, col_ptr, row_idx)
    }

    #[test]
    fn nested_dissection_is_a_permutation_that_keeps_groups_together() {
        let (n, cp, ri) = grid_3d(5, 3);
        let (fwd, inv) = nested_dissection(n, &cp, &ri).unwrap();
        for (i, &f) in fwd.iter().enumerate() {
            assert_eq!(inv[f], i);
        }
        // The three dofs of a node are consecutive, in their original order.
        for chunk in fwd.chunks(3) {
            assert_eq!(chunk[0] % 3, 0);
            assert_eq!(chunk[1], chunk[0] + 1);
            assert_eq!(chunk[2], chunk[0] + 2);
        }
    }

    #[test]
    fn nested_dissection_beats_amd_on_a_3d_grid_and_auto_keeps_the_cheaper() {
        let (n, cp, ri) = grid_3d(14, 3);
        let amd = analyse(n, &cp, &ri, FillOrdering::Amd).unwrap();
        let nd = analyse(n, &cp, &ri, FillOrdering::NestedDissection).unwrap();
        assert_eq!(nd.used, FillOrdering::NestedDissection);
        assert!(
            nd.factor_flops < amd.factor_flops,
            "nd {:e} vs amd {:e}",
            nd.factor_flops,
            amd.factor_flops
        );
        let auto = analyse(n, &cp, &ri, FillOrdering::Auto).unwrap();
        assert_eq!(auto.used, FillOrdering::NestedDissection);
        assert_eq!(auto.fwd, nd.fwd);
    }

    #[test]
    fn nested_dissection_is_deterministic() {
        let (n, cp, ri) = grid_3d(8, 2);
        let a = nested_dissection(n, &cp, &ri).unwrap();
        let b = nested_dissection(n, &cp, &ri).unwrap();
        assert_eq!(a, b);
        // Also when called from several threads at once.
        std::thread::scope(|s| {
            let runs: Vec<_> = (0..4)
                .map(|_| s.spawn(|| nested_dissection(n, &cp, &ri).unwrap()))
                .collect();
            for r in runs {
                assert_eq!(r.join().unwrap(), a);
            }
        });
    }
}
