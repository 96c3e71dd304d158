//! The sizes of a decomposed solve before it is set up: per part, its interior and
//! interface dofs and the entries of its interior and Neumann factors, from symbolic
//! analyses alone (no numeric factorisation). One process can so size a run on many
//! ranks: a rank's factors take 8 bytes per entry (see [`PartPlan::factor_bytes`]), and
//! the entries, the interface and the iterations are the inputs of the cost model of
//! `docs/scaling.md`.

use cholesky_updown::ordering::FillOrdering;
use cholesky_updown::{CsrMatrix, SymBlock, UpdownError};

use super::DdError;
use super::decomposition::Decomposition;
use super::neumann::{interface_blocks, neumann_matrix};
use super::solver::select_rows;
use super::subdomain::split_rows;
use crate::auto::estimate_factor;

/// What one part of a [`Decomposition`] will hold.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct PartPlan {
    pub part: u32,
    pub interior_dofs: usize,
    /// Interface dofs its Neumann matrix spans (`Γ_s`, the whole groups its elements
    /// touch).
    pub interface_dofs: usize,
    /// Entries of the factor of `K_II`.
    pub interior_entries: usize,
    /// Entries of the factor of its Neumann matrix.
    pub neumann_entries: usize,
    /// Bytes of both factors as the solver stores them.
    pub factor_bytes: u64,
}

/// The [`PartPlan`] of every part of `d` for `k` (all its rows) preconditioned by
/// Neumann–Neumann from `elements` (as [`DdSolver::new`](super::DdSolver::new) takes
/// them), with the factors ordered by `ordering`: the sizes
/// [`DdStats`](super::DdStats) reports once the solver is set up.
///
/// # Errors
/// [`DdError::NotSeparated`] when `d` does not fit `k`, [`DdError::Factor`] when a
/// symbolic analysis fails, [`DdError::Partition`] when `elements` do not sum to `k`.
pub fn plan(
    k: &CsrMatrix,
    d: &Decomposition,
    elements: &[SymBlock],
    ordering: FillOrdering,
) -> Result<Vec<PartPlan>, DdError> {
    let diag: Vec<f64> = d
        .interface
        .iter()
        .map(|&x| k.get(x as usize, x as usize).unwrap_or(0.0))
        .collect();
    let blocks = interface_blocks(d);
    let estimate = |m: &CsrMatrix, part: u32| {
        estimate_factor(m, ordering).map_err(|e| DdError::Factor {
            part,
            source: UpdownError::Analysis(e),
        })
    };
    (0..d.parts)
        .map(|p| {
            let part = p as u32;
            let interior = &d.interiors[p];
            let rows = select_rows(k, interior);
            let (kii, kig) = split_rows(part, interior, &rows, &d.place, d.n_interface())?;
            drop(rows);
            let (kn, gamma, _, _) =
                neumann_matrix(part, (&kii, &kig), d, elements, &diag, &blocks)?;
            let (mut interior_entries, mut factor_bytes) = (0, 0);
            if kii.nrows > 0 {
                let e = estimate(&kii, part)?;
                (interior_entries, factor_bytes) = (e.nnz_l, e.bytes);
            }
            let e = estimate(&kn, part)?;
            Ok(PartPlan {
                part,
                interior_dofs: kii.nrows,
                interface_dofs: gamma.len(),
                interior_entries,
                neumann_entries: e.nnz_l,
                factor_bytes: factor_bytes + e.bytes,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Params;
    use crate::dd::DdSolver;
    use cholesky_updown::synthetic;

    #[test]
    fn the_plan_has_the_sizes_of_the_solver_it_plans() {
        let net = synthetic::spring_network_2d(16, 12, 2);
        for parts in [2, 3, 5] {
            let d = Decomposition::metis(&net.matrix, parts).unwrap();
            let params = Params::default();
            let plans = plan(&net.matrix, &d, &net.elements, params.ordering).unwrap();
            let dd = DdSolver::from_elements(&net.matrix, &net.elements, d, params).unwrap();
            let st = dd.stats();
            assert_eq!(plans.len(), parts);
            for (p, pl) in plans.iter().enumerate() {
                assert_eq!(pl.part, st.parts[p]);
                assert_eq!(
                    pl.interior_dofs, st.interior_dofs[p],
                    "{parts} parts: {pl:?}"
                );
                assert_eq!(
                    pl.interior_entries, st.factor_entries[p],
                    "{parts} parts: {pl:?}"
                );
                assert_eq!(
                    pl.neumann_entries, st.neumann_entries[p],
                    "{parts} parts: {pl:?}"
                );
                assert!(pl.interface_dofs > 0 && pl.interface_dofs <= st.interface);
                assert!(pl.factor_bytes >= 8 * (pl.interior_entries + pl.neumann_entries) as u64);
            }
        }
    }
}
