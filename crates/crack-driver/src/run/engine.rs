//! What solves a run's systems: the sequence solver of one strategy, or the decomposed
//! solver (`--solver dd`: [`krylov_recycle::dd`], primal Schur complement on METIS
//! parts, Neumann–Neumann from the bonds of `K⁰`, SRKS on the interface) in one process.

use krylov_recycle::cholesky_updown::ordering::Analysis;
use krylov_recycle::dd::{DdSolver, Decomposition};
use krylov_recycle::{
    Certificate, CsrMatrix, Params, SequenceSolver, SolveInfo, Strategy, SymBlock,
};

use crate::error::DriverError;
use crate::model::Problem;

/// The solver of a run.
pub(super) enum Engine {
    Sequence(Box<SequenceSolver>),
    Decomposed(Box<Decomposed>),
}

/// The decomposed solver, built at the first solve.
pub(super) struct Decomposed {
    parts: usize,
    params: Params,
    /// The bonds' stiffness blocks on the free dofs (`K⁰ = Σ`), for Neumann–Neumann.
    elements: Vec<SymBlock>,
    solver: Option<DdSolver>,
}

impl Engine {
    /// The sequence solver with `params`, or with `parts` the decomposed one whose
    /// interface method is `params.strategy`.
    pub fn new(
        params: Params,
        parts: Option<usize>,
        problem: &Problem,
    ) -> Result<Self, DriverError> {
        match parts {
            None => Ok(Self::Sequence(Box::new(SequenceSolver::new(params)?))),
            Some(parts) => {
                params.validate()?;
                let elements = (0..problem.lattice.bonds.len())
                    .map(|b| {
                        let mut e = problem.removal(b);
                        e.block.iter_mut().for_each(|x| *x = -*x);
                        e
                    })
                    .filter(|e| !e.dofs.is_empty())
                    .collect();
                Ok(Self::Decomposed(Box::new(Decomposed {
                    parts,
                    params,
                    elements,
                    solver: None,
                })))
            }
        }
    }

    /// Solves `K u = f` after the changes `change` since the last solve.
    pub fn solve(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
        context: impl Into<String>,
    ) -> Result<SolveInfo, DriverError> {
        match self {
            Self::Sequence(s) => s
                .solve(k, f, change, u)
                .map_err(DriverError::solver(context)),
            Self::Decomposed(d) => d
                .solve(k, f, change, u)
                .map_err(DriverError::decomposed(context)),
        }
    }

    /// [`SequenceSolver::solve_certified`]; the decomposed solver has no certified stop
    /// (refused up front by the options).
    pub fn solve_certified(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
        accept: &mut dyn FnMut(&Certificate<'_>) -> bool,
        context: impl Into<String>,
    ) -> Result<SolveInfo, DriverError> {
        match self {
            Self::Sequence(s) => s
                .solve_certified(k, f, change, u, accept)
                .map_err(DriverError::solver(context)),
            Self::Decomposed(_) => Err(DriverError::InvalidOptions(
                "--certify needs one of the sequence solvers, not dd".into(),
            )),
        }
    }

    /// After a fragment is pinned: the sequence solver rebuilds its preconditioner; the
    /// decomposed one keeps its Neumann–Neumann of `K⁰` and its recycled space, which
    /// follow the pins as explicit changes.
    pub fn rebuild_preconditioner(
        &mut self,
        k: &CsrMatrix,
        context: String,
    ) -> Result<(), DriverError> {
        match self {
            Self::Sequence(s) => s
                .rebuild_preconditioner(k)
                .map_err(DriverError::solver(context)),
            Self::Decomposed(_) => Ok(()),
        }
    }

    /// Whether solves are iterative and recycle a space that a rebuild renews (the
    /// system after a rebuild is then solved again on resumption).
    pub fn renews_after_rebuild(&self) -> bool {
        match self {
            Self::Sequence(s) => !matches!(
                s.active_strategy(),
                Strategy::Direct | Strategy::DirectUpdate
            ),
            Self::Decomposed(_) => false,
        }
    }

    /// Hands `auto`'s symbolic analysis to the factorisation.
    pub fn reuse_analysis(&mut self, a: Analysis) {
        if let Self::Sequence(s) = self {
            s.reuse_analysis(a);
        }
    }
}

impl Decomposed {
    fn solve(
        &mut self,
        k: &CsrMatrix,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
    ) -> Result<SolveInfo, krylov_recycle::dd::DdError> {
        let dd = match self.solver.as_mut() {
            Some(dd) => {
                dd.apply_changes(change.unwrap_or_default())?;
                dd
            }
            None => {
                let d = Decomposition::metis(k, self.parts)?;
                let dd = DdSolver::from_elements(k, &self.elements, d, self.params.clone())?;
                self.elements = Vec::new();
                let st = dd.stats();
                tracing::info!(
                    parts = self.parts,
                    interface = st.interface,
                    interior_dofs = ?st.interior_dofs,
                    factor_entries = ?st.factor_entries,
                    neumann_entries = ?st.neumann_entries,
                    "decomposed"
                );
                self.solver.insert(dd)
            }
        };
        dd.solve_global(f, u)
    }
}
