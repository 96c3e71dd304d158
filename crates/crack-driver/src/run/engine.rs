//! What solves a run's systems: the sequence solver of one strategy, or the decomposed
//! solver (`--solver dd`: [`krylov_recycle::dd`], primal Schur complement on METIS
//! parts of the particle graph, Neumann–Neumann from the bonds of `K⁰`, SRKS on the
//! interface) in one process or on the ranks of an MPI run, each of which assembles only
//! the rows of its own parts.

use std::rc::Rc;

use krylov_recycle::cholesky_updown::ordering::Analysis;
use krylov_recycle::dd::{DdSolver, DdStats, Decomposition, Exchange, Place};
use krylov_recycle::{
    Certificate, CsrMatrix, Params, SequenceSolver, SolveInfo, Strategy, SymBlock,
};

use crate::error::DriverError;
use crate::model::Problem;

/// The solver of a run.
pub(super) enum Engine {
    Sequence(Box<SequenceSolver>),
    Decomposed(Box<DdSolver>),
}

/// The decomposed solver's set-up: its part count and the ranks it runs on.
pub(super) struct DecomposedSetup {
    pub parts: usize,
    pub exchange: Rc<dyn Exchange>,
}

impl Engine {
    /// The sequence solver with `params`, or with `decomposed` the decomposed one whose
    /// interface method is `params.strategy`, built here on `K⁰`.
    pub fn new(
        params: Params,
        decomposed: Option<DecomposedSetup>,
        problem: &Problem,
    ) -> Result<Self, DriverError> {
        match decomposed {
            None => Ok(Self::Sequence(Box::new(SequenceSolver::new(params)?))),
            Some(setup) => {
                params.validate()?;
                Ok(Self::Decomposed(Box::new(decomposed_solver(
                    params, setup, problem,
                )?)))
            }
        }
    }

    /// Solves `K u = f` after the changes `change` since the last solve. `k` is the
    /// current matrix, which only the sequence solver reads (the decomposed one holds its
    /// parts' rows and follows the changes); under several ranks `f` and `u` are whole
    /// on every rank.
    pub fn solve(
        &mut self,
        k: Option<&CsrMatrix>,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
        context: impl Into<String>,
    ) -> Result<SolveInfo, DriverError> {
        match self {
            Self::Sequence(s) => s
                .solve(sequence_matrix(k), f, change, u)
                .map_err(DriverError::solver(context)),
            Self::Decomposed(dd) => dd
                .apply_changes(change.unwrap_or_default())
                .and_then(|()| dd.solve_global(f, u))
                .map_err(DriverError::decomposed(context)),
        }
    }

    /// [`SequenceSolver::solve_certified`]; the decomposed solver has no certified stop
    /// (refused up front by the options).
    pub fn solve_certified(
        &mut self,
        k: Option<&CsrMatrix>,
        f: &[f64],
        change: Option<&[SymBlock]>,
        u: &mut [f64],
        accept: &mut dyn FnMut(&Certificate<'_>) -> bool,
        context: impl Into<String>,
    ) -> Result<SolveInfo, DriverError> {
        match self {
            Self::Sequence(s) => s
                .solve_certified(sequence_matrix(k), f, change, u, accept)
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
        k: Option<&CsrMatrix>,
        context: String,
    ) -> Result<(), DriverError> {
        match self {
            Self::Sequence(s) => s
                .rebuild_preconditioner(sequence_matrix(k))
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

    /// Sizes and counters of the decomposed solver on this rank.
    pub fn dd_stats(&self) -> Option<DdStats> {
        match self {
            Self::Sequence(_) => None,
            Self::Decomposed(dd) => Some(dd.stats()),
        }
    }

    /// Hands `auto`'s symbolic analysis to the factorisation.
    pub fn reuse_analysis(&mut self, a: Analysis) {
        if let Self::Sequence(s) = self {
            s.reuse_analysis(a);
        }
    }
}

/// The matrix of a sequence solver's run, which keeps `K` (only decomposed runs do not).
fn sequence_matrix(k: Option<&CsrMatrix>) -> &CsrMatrix {
    k.expect("a run of a sequence solver keeps its matrix")
}

/// The decomposed solver of `K⁰` on this rank: METIS parts of the particle graph, the
/// rows of the particles of this rank's parts assembled (no rank holds the whole `K`),
/// and the bonds of those particles that touch the interface as the elements of
/// Neumann–Neumann (the only ones its local matrices do not take from `K`'s rows).
fn decomposed_solver(
    params: Params,
    setup: DecomposedSetup,
    problem: &Problem,
) -> Result<DdSolver, DriverError> {
    let DecomposedSetup { parts, exchange } = setup;
    let (rank, ranks) = (exchange.rank(), exchange.ranks());
    if parts < ranks {
        return Err(DriverError::InvalidOptions(format!(
            "--parts {parts} for {ranks} ranks: every rank needs a part (--parts {ranks} or more)"
        )));
    }
    let graph = problem.particle_graph();
    let d = Decomposition::metis_groups(&graph, parts)
        .map_err(DriverError::decomposed("partitioning the particle graph"))?;
    let dpp = problem.dofmap.dofs_per_particle;
    let held: Vec<bool> = (0..problem.lattice.len())
        .map(|p| {
            problem.dofmap.free_index[p * dpp..(p + 1) * dpp]
                .iter()
                .flatten()
                .any(|&f| d.rank_of_part(d.part[f as usize] as usize, ranks) == rank)
        })
        .collect();
    let intact = vec![true; problem.lattice.bonds.len()];
    let k_rows = problem.stiffness_rows(&intact, &held);
    let elements = interface_elements(problem, &d, &held);
    let dd = DdSolver::new(&k_rows, d, Some(&elements), Box::new(exchange), params)
        .map_err(DriverError::decomposed("setting up the decomposed solver"))?;
    let st = dd.stats();
    tracing::info!(
        rank,
        parts,
        interface = st.interface,
        interior_dofs = ?st.interior_dofs,
        factor_entries = ?st.factor_entries,
        neumann_entries = ?st.neumann_entries,
        "decomposed"
    );
    Ok(dd)
}

/// The bonds at a particle of `held` that touch an interface dof of `d`, as the elements
/// of Neumann–Neumann (`+K_b`): the only ones its local matrices do not take from `K`'s
/// rows.
pub(super) fn interface_elements(
    problem: &Problem,
    d: &Decomposition,
    held: &[bool],
) -> Vec<SymBlock> {
    problem
        .lattice
        .bonds
        .iter()
        .enumerate()
        .filter(|(_, b)| held[b.i as usize] || held[b.j as usize])
        .map(|(b, _)| {
            let mut e = problem.removal(b);
            e.block.iter_mut().for_each(|x| *x = -*x);
            e
        })
        .filter(|e| {
            e.dofs
                .iter()
                .any(|&x| matches!(d.place[x as usize], Place::Interface { .. }))
        })
        .collect()
}
