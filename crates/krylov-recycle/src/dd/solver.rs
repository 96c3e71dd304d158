//! The sequence solver on a decomposition: the interface CG with its recycling
//! ([`DdSolver`]), on the ranks' [`Subdomain`]s and rows of `K_ΓΓ`.

use std::cell::{Cell, RefCell};
use std::time::Instant;

use cholesky_updown::{CsrMatrix, SymBlock, UpdownParams};
use faer::{Mat, Side};

use super::DdError;
use super::decomposition::{Decomposition, Place};
use super::exchange::{Exchange, SingleProcess, Traffic};
use super::neumann::{Neumann, NeumannOp};
use super::precond::BlockJacobi;
use super::subdomain::Subdomain;
use crate::error::SolveError;
use crate::kernels::Exec;
use crate::op::{LinOp, Precond};
use crate::params::{Params, SolveInfo, Strategy};
use crate::pcg::{CgWorkspace, Hooks, Lanczos, ZCorrection, cg_core};
use crate::ritz::{RitzSelection, select_ritz};
use crate::srks::{Projector, ritz_rows};

/// A vector of the decomposed problem as one rank holds it: the interiors of its parts
/// (in the order of [`DdSolver::local_parts`]) and the whole interface.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DdVectors {
    /// One vector per local part, over its interior dofs ([`Decomposition::interiors`]).
    pub interiors: Vec<Vec<f64>>,
    /// Over the interface ([`Decomposition::interface`]). For a right-hand side, only
    /// the entries of the interface dofs of this rank's parts are read.
    pub interface: Vec<f64>,
}

/// Sizes and counters of a [`DdSolver`] on this rank.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DdStats {
    /// Parts held here.
    pub parts: Vec<u32>,
    /// Interior dofs of each part held here.
    pub interior_dofs: Vec<usize>,
    /// Entries of each part's interior factor.
    pub factor_entries: Vec<usize>,
    /// Entries of each local part's Neumann factor (none with block Jacobi).
    pub neumann_entries: Vec<usize>,
    /// Interface size.
    pub interface: usize,
    /// Rows of `K_ΓΓ` held here.
    pub interface_rows: usize,
    /// Products with `S` so far (each one forward and backward solve per local part).
    pub applications: u64,
    /// What this rank has sent.
    pub traffic: Traffic,
}

/// The rows of `K_ΓΓ` of the interface dofs of this rank's parts.
#[derive(Debug)]
struct InterfaceRows {
    /// Interface index of each held row.
    owned: Vec<u32>,
    /// Held row of each interface index, `u32::MAX` when not held.
    row_of: Vec<u32>,
    /// Held rows × interface columns.
    kgg: CsrMatrix,
}

impl InterfaceRows {
    /// The rows of `k_rows` of the interface dofs of `rank`'s parts, restricted to the
    /// interface columns.
    fn new(k_rows: &CsrMatrix, d: &Decomposition, rank: usize, ranks: usize) -> Self {
        let n_gamma = d.n_interface();
        let mut owned = Vec::new();
        let mut row_of = vec![u32::MAX; n_gamma];
        let mut trip = Vec::new();
        for (g, &dof) in d.interface.iter().enumerate() {
            let p = d.part[dof as usize] as usize;
            if d.rank_of_part(p, ranks) != rank {
                continue;
            }
            let r = owned.len();
            row_of[g] = r as u32;
            owned.push(g as u32);
            let (cols, vals) = k_rows.row(dof as usize);
            for (&j, &v) in cols.iter().zip(vals) {
                if let Place::Interface { index } = d.place[j as usize] {
                    trip.push((r, index as usize, v));
                }
            }
        }
        let kgg = CsrMatrix::from_triplets(owned.len(), n_gamma, &trip);
        Self { owned, row_of, kgg }
    }

    /// The diagonal of `K_ΓΓ`, whole on every rank.
    fn diagonal(&self, exchange: &dyn Exchange) -> Vec<f64> {
        let mut diag = vec![0.0; self.row_of.len()];
        for (r, &g) in self.owned.iter().enumerate() {
            diag[g as usize] = self.kgg.get(r, g as usize).unwrap_or(0.0);
        }
        exchange.sum(&mut diag);
        diag
    }

    /// `y[g] += (K_ΓΓ x)[g]` for the held rows.
    fn add_product(&self, x: &[f64], y: &mut [f64]) {
        for (r, &g) in self.owned.iter().enumerate() {
            let (cols, vals) = self.kgg.row(r);
            y[g as usize] += cols
                .iter()
                .zip(vals)
                .map(|(&j, &v)| v * x[j as usize])
                .sum::<f64>();
        }
    }
}

/// `S` as an operator on whole interface vectors (one sum over the ranks per product).
struct SchurOp<'a> {
    rows: &'a InterfaceRows,
    subs: RefCell<&'a mut [Subdomain]>,
    exchange: &'a dyn Exchange,
    applications: &'a Cell<u64>,
}

impl LinOp for SchurOp<'_> {
    fn nrows(&self) -> usize {
        self.rows.row_of.len()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        self.rows.add_product(x, y);
        for s in self.subs.borrow_mut().iter_mut() {
            s.schur_apply(x, y);
        }
        self.exchange.sum(y);
        self.applications.set(self.applications.get() + 1);
    }
}

/// The preconditioner of the interface problem.
#[derive(Debug)]
enum Interface {
    /// Block Jacobi on `K⁰_ΓΓ` (from the matrix alone).
    Blocks(BlockJacobi),
    /// Neumann–Neumann (from the elements of `K⁰`).
    Neumann(Neumann),
}

/// An [`Interface`] preconditioner lent to one solve.
enum InterfaceOp<'a> {
    Blocks(&'a BlockJacobi),
    Neumann(NeumannOp<'a>),
}

impl Precond for InterfaceOp<'_> {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        match self {
            Self::Blocks(m) => m.apply(r, z),
            Self::Neumann(m) => m.apply(r, z),
        }
    }
}

impl Interface {
    fn op<'a>(&'a mut self, exchange: &'a dyn Exchange) -> InterfaceOp<'a> {
        match self {
            Self::Blocks(m) => InterfaceOp::Blocks(m),
            Self::Neumann(n) => InterfaceOp::Neumann(NeumannOp {
                parts: RefCell::new(&mut n.parts),
                exchange,
            }),
        }
    }
}

/// How the interface solves of a sequence recycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Recycle {
    /// Plain CG every time.
    None,
    /// Ritz vectors of the first system; `CᵀS`, `CᵀSC` recomputed every system.
    Recompute,
    /// Idem, updated from the changes (§3.3.2).
    Explicit,
}

/// The solver of a sequence `K^k u^k = f^k` on a [`Decomposition`], on one rank of
/// `exchange` (see the [module documentation](super)).
///
/// `params.strategy` chooses the interface method: [`Strategy::Pcg`] (no recycling),
/// [`Strategy::Srks`] or [`Strategy::SrksExplicit`]; `tol`, `max_iter`, `delta`,
/// `max_recycled`, `lanczos_memory_mib`, `srks_refresh_every` and `threads` (vector
/// kernels and the interior factors) are read as for the sequence solver. The stop is
/// always `‖b − S x‖ ≤ tol·‖f‖`, which bounds `‖f − K u‖/‖f‖` by `tol`; each solve
/// starts from the interface solution of the previous one.
///
/// Across ranks, an error on one rank may leave the others waiting in a collective: the
/// caller ends them all on any error (MPI: `MPI_Abort`). A change refused by the rank
/// holding its part is reported on every rank ([`DdError::Refused`] on the others).
pub struct DdSolver {
    decomposition: Decomposition,
    /// Index in `subs` of each part held here.
    local_of_part: Vec<Option<usize>>,
    subs: Vec<Subdomain>,
    rows: InterfaceRows,
    exchange: Box<dyn Exchange>,
    params: Params,
    recycle: Recycle,
    exec: Exec,
    precond: Interface,
    projector: Option<Projector>,
    /// The coarse space of balancing Neumann–Neumann, until the first solve takes it.
    coarse: Option<Projector>,
    ritz: Option<RitzSelection>,
    lanczos: Lanczos,
    /// Interface solution of the last solve.
    x: Vec<f64>,
    /// The start of the current solve (restored for a second attempt).
    x_start: Vec<f64>,
    /// Iterations of the first system.
    first_iterations: usize,
    b: Vec<f64>,
    ws: CgWorkspace,
    applications: Cell<u64>,
}

impl std::fmt::Debug for DdSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DdSolver")
            .field("parts", &self.decomposition.parts)
            .field("interface", &self.x.len())
            .field("recycle", &self.recycle)
            .finish_non_exhaustive()
    }
}

impl DdSolver {
    /// One process holding every part of `k`.
    ///
    /// # Errors
    /// As [`DdSolver::new`].
    pub fn from_matrix(
        k: &CsrMatrix,
        decomposition: Decomposition,
        params: Params,
    ) -> Result<Self, DdError> {
        Self::new(k, decomposition, None, Box::new(SingleProcess), params)
    }

    /// One process holding every part of `k = Σ elements`, preconditioned by
    /// Neumann–Neumann.
    ///
    /// # Errors
    /// As [`DdSolver::new`].
    pub fn from_elements(
        k: &CsrMatrix,
        elements: &[SymBlock],
        decomposition: Decomposition,
        params: Params,
    ) -> Result<Self, DdError> {
        Self::new(
            k,
            decomposition,
            Some(elements),
            Box::new(SingleProcess),
            params,
        )
    }

    /// The solver of this rank of `exchange`: it holds the parts
    /// [`Decomposition::rank_of_part`] gives it, and reads from `k_rows` only their
    /// rows (interior rows and interface rows of its parts; other rows may be empty).
    /// With `elements` (blocks summing to `K`; those of other ranks' parts are skipped)
    /// the interface problem is preconditioned by Neumann–Neumann
    /// (module `neumann`), without by block Jacobi on the particle blocks of `K_ΓΓ`.
    /// Every rank calls this with the same decomposition and parameters.
    ///
    /// # Errors
    /// [`DdError::Solve`] for bad parameters or a non-positive interface diagonal,
    /// [`DdError::NotSeparated`] when the decomposition does not fit `k_rows`,
    /// [`DdError::Factor`] when an interior matrix does not factor.
    pub fn new(
        k_rows: &CsrMatrix,
        decomposition: Decomposition,
        elements: Option<&[SymBlock]>,
        exchange: Box<dyn Exchange>,
        params: Params,
    ) -> Result<Self, DdError> {
        params.validate().map_err(SolveError::from)?;
        let recycle = match params.strategy {
            Strategy::Pcg => Recycle::None,
            Strategy::Srks => Recycle::Recompute,
            Strategy::SrksExplicit => Recycle::Explicit,
            other => {
                return Err(DdError::Partition(format!(
                    "the interface solver is pcg, srks or srks-explicit, not {}",
                    other.name()
                )));
            }
        };
        let n = decomposition.n();
        if k_rows.nrows != n || k_rows.ncols != n {
            return Err(SolveError::DimensionMismatch {
                what: "K",
                expected: n,
                got: k_rows.nrows,
            }
            .into());
        }
        let (rank, ranks) = (exchange.rank(), exchange.ranks());
        let n_gamma = decomposition.n_interface();
        let factor_params = UpdownParams {
            threads: params.threads,
            ordering: params.ordering,
            ..UpdownParams::default()
        };
        let mut local_of_part = vec![None; decomposition.parts];
        let mut subs = Vec::new();
        for p in 0..decomposition.parts {
            if decomposition.rank_of_part(p, ranks) != rank {
                continue;
            }
            let interior = decomposition.interiors[p].clone();
            let rows = select_rows(k_rows, &interior);
            local_of_part[p] = Some(subs.len());
            subs.push(Subdomain::new(
                p as u32,
                interior,
                &rows,
                &decomposition.place,
                n_gamma,
                factor_params,
            )?);
        }
        let rows = InterfaceRows::new(k_rows, &decomposition, rank, ranks);
        let mut coarse = None;
        let precond = match elements {
            Some(elements) => {
                let parts: Vec<u32> = subs.iter().map(|s| s.part).collect();
                let diag = rows.diagonal(exchange.as_ref());
                let mut nn = Neumann::new(
                    &subs,
                    &decomposition,
                    elements,
                    &diag,
                    factor_params,
                    exchange.as_ref(),
                )?;
                let modes = decomposition.dofs_per_group();
                let z = nn.coarse_space(&parts, decomposition.parts, modes, exchange.as_ref());
                let rows = z.len() / n_gamma.max(1);
                coarse = Some(Projector::from_rows(n_gamma, z, vec![0.0; rows]));
                Interface::Neumann(nn)
            }
            None => {
                let groups: Vec<u32> = decomposition
                    .interface
                    .iter()
                    .map(|&d| decomposition.group[d as usize])
                    .collect();
                Interface::Blocks(BlockJacobi::new(
                    &rows.kgg,
                    &rows.owned,
                    &groups,
                    exchange.as_ref(),
                )?)
            }
        };
        Ok(Self {
            decomposition,
            local_of_part,
            subs,
            rows,
            exchange,
            exec: Exec::new(params.threads),
            params,
            recycle,
            precond,
            projector: None,
            coarse,
            ritz: None,
            lanczos: Lanczos::default(),
            x: vec![0.0; n_gamma],
            x_start: vec![0.0; n_gamma],
            first_iterations: 0,
            b: vec![0.0; n_gamma],
            ws: CgWorkspace::new(n_gamma),
            applications: Cell::new(0),
        })
    }

    /// The decomposition solved on.
    pub fn decomposition(&self) -> &Decomposition {
        &self.decomposition
    }

    /// The parts held by this rank, in the order of [`DdVectors::interiors`].
    pub fn local_parts(&self) -> Vec<u32> {
        self.subs.iter().map(|s| s.part).collect()
    }

    /// Number of recycled vectors.
    pub fn recycled(&self) -> usize {
        self.projector.as_ref().map_or(0, |p| p.r)
    }

    /// Sizes and counters on this rank.
    pub fn stats(&self) -> DdStats {
        DdStats {
            parts: self.local_parts(),
            interior_dofs: self.subs.iter().map(Subdomain::n_interior).collect(),
            factor_entries: self.subs.iter().map(Subdomain::factor_entries).collect(),
            neumann_entries: match &self.precond {
                Interface::Neumann(n) => n.parts.iter().map(|l| l.factor_entries()).collect(),
                Interface::Blocks(_) => Vec::new(),
            },
            interface: self.x.len(),
            interface_rows: self.rows.owned.len(),
            applications: self.applications.get(),
            traffic: self.exchange.traffic(),
        }
    }

    /// A zero vector of this rank's shape.
    pub fn zeros(&self) -> DdVectors {
        DdVectors {
            interiors: self
                .subs
                .iter()
                .map(|s| vec![0.0; s.n_interior()])
                .collect(),
            interface: vec![0.0; self.x.len()],
        }
    }

    /// This rank's part of the global vector `v`.
    pub fn split(&self, v: &[f64]) -> DdVectors {
        DdVectors {
            interiors: self
                .subs
                .iter()
                .map(|s| s.interior.iter().map(|&d| v[d as usize]).collect())
                .collect(),
            interface: self
                .decomposition
                .interface
                .iter()
                .map(|&d| v[d as usize])
                .collect(),
        }
    }

    /// Writes this rank's entries of `v` (its interiors and the whole interface) into the
    /// global vector `out`.
    pub fn join(&self, v: &DdVectors, out: &mut [f64]) {
        for (s, vi) in self.subs.iter().zip(&v.interiors) {
            for (&d, &x) in s.interior.iter().zip(vi) {
                out[d as usize] = x;
            }
        }
        for (&d, &x) in self.decomposition.interface.iter().zip(&v.interface) {
            out[d as usize] = x;
        }
    }

    /// [`DdSolver::solve`] with global vectors: every rank passes the whole `f` and
    /// receives the whole `u` (the interiors of the other ranks' parts come with one sum
    /// over the ranks, of `u`'s length; each entry is held by one rank, so the sum only
    /// adds zeros to it and every rank gets the same bits).
    ///
    /// # Errors
    /// As [`DdSolver::solve`].
    pub fn solve_global(&mut self, f: &[f64], u: &mut [f64]) -> Result<SolveInfo, DdError> {
        let n = self.decomposition.n();
        for (what, len) in [("f", f.len()), ("u", u.len())] {
            if len != n {
                return Err(SolveError::DimensionMismatch {
                    what,
                    expected: n,
                    got: len,
                }
                .into());
            }
        }
        let fv = self.split(f);
        let mut uv = self.zeros();
        let info = self.solve(&fv, &mut uv)?;
        if self.exchange.ranks() == 1 {
            self.join(&uv, u);
        } else {
            u.fill(0.0);
            for (s, vi) in self.subs.iter().zip(&uv.interiors) {
                for (&d, &x) in s.interior.iter().zip(vi) {
                    u[d as usize] = x;
                }
            }
            if self.exchange.rank() == 0 {
                for (&d, &x) in self.decomposition.interface.iter().zip(&uv.interface) {
                    u[d as usize] = x;
                }
            }
            self.exchange.sum(u);
        }
        Ok(info)
    }

    /// Solves the current system for `f`, writing this rank's part of `u`. Every rank
    /// calls it together.
    ///
    /// # Errors
    /// [`DdError::Solve`] with [`SolveError::DimensionMismatch`] or
    /// [`SolveError::NonFinite`] for a bad `f`, [`SolveError::NoConvergence`] when the
    /// interface CG does not reach the tolerance in `max_iter` iterations (`u` then holds
    /// the last iterate), [`SolveError::Breakdown`] for a non-positive curvature.
    pub fn solve(&mut self, f: &DdVectors, u: &mut DdVectors) -> Result<SolveInfo, DdError> {
        self.check_shape(f, "f")?;
        self.check_shape(u, "u")?;
        let mut info = SolveInfo {
            strategy: Some(self.params.strategy),
            ..SolveInfo::default()
        };
        let mut f2 = [self.local_norm2(f)];
        self.exchange.sum(&mut f2);
        if !f2[0].is_finite() {
            return Err(SolveError::NonFinite {
                what: "f",
                index: 0,
            }
            .into());
        }
        let fnorm = f2[0].sqrt();
        self.condense(f);
        let res = if fnorm == 0.0 {
            self.x.fill(0.0);
            Ok(())
        } else {
            self.solve_interface(self.params.tol * fnorm, &mut info)
        };
        let x = &self.x;
        for ((s, fi), ui) in self.subs.iter_mut().zip(&f.interiors).zip(&mut u.interiors) {
            s.interior_solution(fi, x, ui);
        }
        u.interface.copy_from_slice(x);
        info.rel_residual = if fnorm == 0.0 {
            0.0
        } else {
            self.residual_norm(f, u) / fnorm
        };
        info.recycled = self.recycled();
        match res {
            Ok(()) => Ok(info),
            Err(SolveError::NoConvergence { iterations, .. }) => Err(SolveError::NoConvergence {
                iterations,
                rel_residual: info.rel_residual,
                solution: u.interface.clone(),
            }
            .into()),
            Err(e) => Err(e.into()),
        }
    }

    fn check_shape(&self, v: &DdVectors, what: &'static str) -> Result<(), DdError> {
        let bad = |expected, got| SolveError::DimensionMismatch {
            what,
            expected,
            got,
        };
        if v.interiors.len() != self.subs.len() {
            return Err(bad(self.subs.len(), v.interiors.len()).into());
        }
        for (s, vi) in self.subs.iter().zip(&v.interiors) {
            if vi.len() != s.n_interior() {
                return Err(bad(s.n_interior(), vi.len()).into());
            }
        }
        if v.interface.len() != self.x.len() {
            return Err(bad(self.x.len(), v.interface.len()).into());
        }
        Ok(())
    }

    /// `Σ ‖f_I‖²` over the local parts plus the held interface entries.
    fn local_norm2(&self, f: &DdVectors) -> f64 {
        let interiors: f64 = f.interiors.iter().flatten().map(|x| x * x).sum();
        let held: f64 = self
            .rows
            .owned
            .iter()
            .map(|&g| f.interface[g as usize].powi(2))
            .sum();
        interiors + held
    }

    /// `b = f_Γ − Σ_s K_ΓI K_II⁻¹ f_I`.
    fn condense(&mut self, f: &DdVectors) {
        self.b.fill(0.0);
        for &g in &self.rows.owned {
            self.b[g as usize] = f.interface[g as usize];
        }
        for (s, fi) in self.subs.iter_mut().zip(&f.interiors) {
            s.condense(fi, &mut self.b);
        }
        self.exchange.sum(&mut self.b);
    }

    /// `‖f − K u‖` over every rank.
    fn residual_norm(&mut self, f: &DdVectors, u: &DdVectors) -> f64 {
        let t = &mut self.ws.t;
        t.fill(0.0);
        for &g in &self.rows.owned {
            t[g as usize] = f.interface[g as usize];
        }
        let mut minus = vec![0.0; t.len()];
        self.rows.add_product(&u.interface, &mut minus);
        for (ti, m) in t.iter_mut().zip(&minus) {
            *ti -= m;
        }
        let mut interior = [0.0];
        for ((s, fi), ui) in self.subs.iter_mut().zip(&f.interiors).zip(&u.interiors) {
            interior[0] += s.residual(fi, ui, &u.interface, t);
        }
        self.exchange.sum(t);
        self.exchange.sum(&mut interior);
        (interior[0] + t.iter().map(|x| x * x).sum::<f64>()).sqrt()
    }

    /// CG on `S x = b` from the last `x`, with the recycled space when there is one.
    fn solve_interface(&mut self, tol_abs: f64, info: &mut SolveInfo) -> Result<(), SolveError> {
        if self.x.is_empty() {
            return Ok(());
        }
        let op = SchurOp {
            rows: &self.rows,
            subs: RefCell::new(&mut self.subs),
            exchange: self.exchange.as_ref(),
            applications: &self.applications,
        };
        let precond = self.precond.op(self.exchange.as_ref());
        let cg = InterfaceCg {
            exec: &self.exec,
            params: &self.params,
            recycle: self.recycle,
            op: &op,
            precond: &precond,
            b: &self.b,
            tol_abs,
        };
        match self.projector.as_mut() {
            None => {
                let coarse = self.coarse.take();
                let (proj, ritz) =
                    cg.first_system(&mut self.x, &mut self.ws, &mut self.lanczos, coarse, info)?;
                self.first_iterations = info.iterations;
                self.projector = proj;
                self.ritz = ritz;
                Ok(())
            }
            Some(proj) => cg.later_system(
                &mut self.x,
                &mut self.x_start,
                &mut self.ws,
                proj,
                self.first_iterations,
                info,
            ),
        }
    }

    /// Applies the changes of one system, those that stiffen (`tr B > 0`, such as the
    /// springs that pin a loose fragment) before those that soften (removals), so that
    /// every intermediate matrix stays positive definite when the final one is: a removal
    /// that cuts a fragment loose is applied after its pins.
    ///
    /// # Errors
    /// As [`DdSolver::apply_change`]; the changes before the failed one stay applied.
    pub fn apply_changes(&mut self, changes: &[SymBlock]) -> Result<(), DdError> {
        let trace = |b: &SymBlock| {
            let m = b.dofs.len();
            (0..m)
                .map(|i| b.block.get(i * m + i).copied().unwrap_or(0.0))
                .sum::<f64>()
        };
        let (up, down): (Vec<&SymBlock>, Vec<&SymBlock>) =
            changes.iter().partition(|b| trace(b) > 0.0);
        for b in up.into_iter().chain(down) {
            self.apply_change(b)?;
        }
        Ok(())
    }

    /// Applies the change `K ← K + Lᵀ B L` (global dofs) to the parts and rows held here
    /// and, for explicit recycling, to `CᵀS` and `CᵀSC`. Every rank calls it together
    /// with the same change.
    ///
    /// # Errors
    /// [`DdError::Solve`] for a malformed change, [`DdError::ChangeAcrossParts`] when it
    /// couples two interiors, [`DdError::Factor`] or [`DdError::SingularChange`] when it
    /// leaves an interior matrix not positive definite (nothing is changed then),
    /// [`DdError::Pattern`] for an entry outside the pattern.
    pub fn apply_change(&mut self, change: &SymBlock) -> Result<(), DdError> {
        let n = self.decomposition.n();
        let m = change.dofs.len();
        if change.block.len() != m * m {
            return Err(SolveError::DimensionMismatch {
                what: "change block",
                expected: m * m,
                got: change.block.len(),
            }
            .into());
        }
        if let Some(i) = change.block.iter().position(|x| !x.is_finite()) {
            return Err(SolveError::NonFinite {
                what: "change block",
                index: i,
            }
            .into());
        }
        if let Some(&d) = change.dofs.iter().find(|&&d| d as usize >= n) {
            return Err(SolveError::DimensionMismatch {
                what: "change dof",
                expected: n,
                got: d as usize,
            }
            .into());
        }
        if m == 0 {
            return Ok(());
        }
        let places: Vec<Place> = change
            .dofs
            .iter()
            .map(|&d| self.decomposition.place[d as usize])
            .collect();
        let mut part = None;
        for p in &places {
            if let Place::Interior { part: q, .. } = *p {
                match part {
                    Some(a) if a != q => return Err(DdError::ChangeAcrossParts(a, q)),
                    _ => part = Some(q),
                }
            }
        }
        let n_gamma = self.x.len();
        let track =
            self.recycle != Recycle::Recompute && self.projector.as_ref().is_some_and(|p| p.valid);
        let (vecs, lambda) = if track {
            eigen_terms(&change.block, m)
        } else {
            (Vec::new(), Vec::new())
        };
        let q = lambda.len();
        let ranks = self.exchange.ranks();
        // The part's holder computes ΔS and changes its factor; the others learn the
        // outcome (and ΔS) from it.
        let mut low_rank: Option<(Vec<f64>, Vec<f64>)> = None;
        if let Some(p) = part {
            let root = self.decomposition.rank_of_part(p as usize, ranks);
            let mut status = [0.0];
            let mut err = None;
            if let Some(i) = self.local_of_part[p as usize] {
                let sub = &mut self.subs[i];
                let lr = if track {
                    sub.schur_change(&places, &vecs, &lambda, n_gamma).map(Some)
                } else {
                    Ok(None)
                };
                match lr.and_then(|lr| sub.apply_change(&places, &change.block).map(|()| lr)) {
                    Ok(lr) => low_rank = lr,
                    Err(e) => {
                        status[0] = 1.0;
                        err = Some(e);
                    }
                }
            }
            self.exchange.broadcast(root, &mut status);
            if status[0] != 0.0 {
                return Err(err.unwrap_or(DdError::Refused { part: p }));
            }
            if track {
                let (mut w, mut g) = low_rank
                    .take()
                    .unwrap_or_else(|| (vec![0.0; q * n_gamma], vec![0.0; q * q]));
                self.exchange.broadcast(root, &mut w);
                self.exchange.broadcast(root, &mut g);
                low_rank = Some((w, g));
            }
        } else if track {
            let mut w = vec![0.0; q * n_gamma];
            for a in 0..q {
                for (c, place) in places.iter().enumerate() {
                    if let Place::Interface { index } = *place {
                        w[a * n_gamma + index as usize] += vecs[a * m + c];
                    }
                }
            }
            let mut g = vec![0.0; q * q];
            for a in 0..q {
                g[a * q + a] = lambda[a];
            }
            low_rank = Some((w, g));
        }
        self.add_interface_rows(&places, &change.block)?;
        if let Some(proj) = self.projector.as_mut() {
            match low_rank {
                Some((w, g)) => proj.update_low_rank(&self.exec, &w, &g),
                None => proj.valid = false,
            }
        }
        Ok(())
    }

    /// Adds the interface–interface entries of a change to the held rows of `K_ΓΓ`.
    fn add_interface_rows(&mut self, places: &[Place], block: &[f64]) -> Result<(), DdError> {
        let m = places.len();
        let mut slots = Vec::new();
        for (a, pa) in places.iter().enumerate() {
            let Place::Interface { index: ga } = *pa else {
                continue;
            };
            let r = self.rows.row_of[ga as usize];
            if r == u32::MAX {
                continue;
            }
            for (c, pc) in places.iter().enumerate() {
                if let Place::Interface { index: gc } = *pc {
                    let part =
                        self.decomposition.part[self.decomposition.interface[ga as usize] as usize];
                    let slot = self
                        .rows
                        .kgg
                        .find(r as usize, gc as usize)
                        .ok_or(DdError::Pattern { part })?;
                    slots.push((slot, block[a * m + c]));
                }
            }
        }
        for (slot, v) in slots {
            self.rows.kgg.values[slot] += v;
        }
        Ok(())
    }
}

/// One interface solve: what the first and the later systems share.
struct InterfaceCg<'a> {
    exec: &'a Exec,
    params: &'a Params,
    recycle: Recycle,
    op: &'a SchurOp<'a>,
    precond: &'a dyn Precond,
    b: &'a [f64],
    tol_abs: f64,
}

impl InterfaceCg<'_> {
    /// `g = b − S x`, then `x += C (CᵀSC)⁻¹ Cᵀ g` (Algorithm 2's start).
    fn coarse_start(&self, proj: &mut Projector, x: &mut [f64], g: &mut [f64]) {
        self.op.apply(x, g);
        for (gi, bi) in g.iter_mut().zip(self.b) {
            *gi = bi - *gi;
        }
        proj.coarse(self.exec, g, x);
    }

    /// The first system: CG deflated by the coarse space (when there is one), recording
    /// the Lanczos data whose converged Ritz vectors join it. Returns the projector of
    /// the later systems and the Ritz selection.
    fn first_system(
        &self,
        x: &mut [f64],
        ws: &mut CgWorkspace,
        lanczos: &mut Lanczos,
        mut proj: Option<Projector>,
        info: &mut SolveInfo,
    ) -> Result<(Option<Projector>, Option<RitzSelection>), SolveError> {
        let (exec, params, n) = (self.exec, self.params, x.len());
        let setup = Instant::now();
        if let Some(p) = proj.as_mut() {
            p.recompute(exec, self.op);
            p.factor();
            let mut g = vec![0.0; n];
            self.coarse_start(p, x, &mut g);
        }
        let record = self.recycle != Recycle::None;
        if record {
            lanczos.clear(n);
            let limit = (params.lanczos_memory_mib << 20) / (8 * n);
            lanczos.v_limit = Some(limit.max(1));
        }
        info.setup_s += setup.elapsed().as_secs_f64();
        let hooks = Hooks {
            lanczos: record.then_some(&mut *lanczos),
            correction: proj.as_mut().map(|p| p as &mut dyn ZCorrection),
            ..Default::default()
        };
        let (op, m) = (self.op, self.precond);
        cg_core(
            exec,
            op,
            m,
            self.b,
            x,
            ws,
            self.tol_abs,
            params.max_iter,
            hooks,
            info,
        )?;
        if !record {
            return Ok((proj, None));
        }
        let t = Instant::now();
        let steps = lanczos.recorded().min(lanczos.alpha.len());
        let alpha = &lanczos.alpha[..steps];
        let sel = select_ritz(alpha, &lanczos.beta, params.delta, params.max_recycled);
        let rows = ritz_rows(lanczos, &sel);
        let mut proj = match proj {
            Some(mut p) => {
                let mut ck = vec![0.0; rows.len()];
                for (c, kc) in rows.chunks(n).zip(ck.chunks_mut(n)) {
                    op.apply(c, kc);
                }
                p.append(exec, &rows, &ck, &sel.values);
                p
            }
            None => {
                let mut p = Projector::from_rows(n, rows, sel.values.clone());
                p.recompute(exec, op);
                p
            }
        };
        proj.factor();
        *lanczos = Lanczos::default();
        info.setup_s += t.elapsed().as_secs_f64();
        Ok((Some(proj), Some(sel)))
    }

    /// A later system: Algorithm 2 with the recycled projector, brought to the current
    /// `S` by the explicit updates (or recomputed: plain SRKS, a periodic refresh, an
    /// invalid state). An updated projector that has drifted (a removal that nearly cuts
    /// a part's interior loose makes its ΔS ill-conditioned) shows as CG that does not
    /// converge: the attempt is capped at 4× the first system's iterations + 50, then
    /// made again from the same start with the projector recomputed from `S`.
    fn later_system(
        &self,
        x: &mut [f64],
        x_start: &mut [f64],
        ws: &mut CgWorkspace,
        proj: &mut Projector,
        first_iterations: usize,
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let (exec, params, op) = (self.exec, self.params, self.op);
        let setup = Instant::now();
        let refresh = params
            .srks_refresh_every
            .is_some_and(|e| proj.systems_since_refresh + 1 >= e.max(1));
        let mut fresh = self.recycle == Recycle::Recompute || !proj.valid || refresh;
        if fresh {
            proj.recompute(exec, op);
            info.recomputed_projector = self.recycle == Recycle::Explicit;
        } else {
            proj.systems_since_refresh += 1;
        }
        x_start.copy_from_slice(x);
        let mut g = vec![0.0; x.len()];
        loop {
            if !proj.factor() && !fresh {
                proj.recompute(exec, op);
                proj.factor();
                fresh = true;
                info.recomputed_projector = true;
            }
            self.coarse_start(proj, x, &mut g);
            info.setup_s += setup.elapsed().as_secs_f64();
            let cap = match fresh {
                true => params.max_iter,
                false => params.max_iter.min(4 * first_iterations.max(1) + 50),
            };
            let hooks = Hooks {
                correction: Some(&mut *proj),
                ..Default::default()
            };
            match cg_core(
                exec,
                op,
                self.precond,
                self.b,
                x,
                ws,
                self.tol_abs,
                cap,
                hooks,
                info,
            ) {
                Err(SolveError::NoConvergence { .. } | SolveError::Breakdown { .. }) if !fresh => {
                    x.copy_from_slice(x_start);
                    proj.recompute(exec, op);
                    fresh = true;
                    info.recomputed_projector = true;
                }
                other => return other,
            }
        }
    }
}

/// `B = Σ_q λ_q v_q v_qᵀ` over the eigenvalues with `|λ| > 1e-13·max|λ|`: the vectors
/// row-major (`q × m`) and the values.
fn eigen_terms(block: &[f64], m: usize) -> (Vec<f64>, Vec<f64>) {
    let b = Mat::<f64>::from_fn(m, m, |i, j| 0.5 * (block[i * m + j] + block[j * m + i]));
    let Ok(evd) = b.self_adjoint_eigen(Side::Lower) else {
        return (Vec::new(), Vec::new());
    };
    let s = evd.S().column_vector();
    let u = evd.U();
    let max = (0..m).map(|i| s[i].abs()).fold(0.0, f64::max);
    let mut vecs = Vec::new();
    let mut lambda = Vec::new();
    for i in 0..m {
        if s[i].abs() > 1e-13 * max {
            lambda.push(s[i]);
            vecs.extend((0..m).map(|a| u[(a, i)]));
        }
    }
    (vecs, lambda)
}

/// The rows `dofs` of `k` (global columns), as a matrix of `dofs.len()` rows.
pub(super) fn select_rows(k: &CsrMatrix, dofs: &[u32]) -> CsrMatrix {
    let mut row_ptr = Vec::with_capacity(dofs.len() + 1);
    row_ptr.push(0);
    let mut col_idx = Vec::new();
    let mut values = Vec::new();
    for &d in dofs {
        let (c, v) = k.row(d as usize);
        col_idx.extend_from_slice(c);
        values.extend_from_slice(v);
        row_ptr.push(col_idx.len());
    }
    CsrMatrix {
        nrows: dofs.len(),
        ncols: k.ncols,
        row_ptr,
        col_idx,
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cholesky_updown::synthetic;

    /// `S` column by column through the operator.
    fn dense_schur(dd: &mut DdSolver) -> Vec<f64> {
        let n = dd.x.len();
        let op = SchurOp {
            rows: &dd.rows,
            subs: RefCell::new(&mut dd.subs),
            exchange: dd.exchange.as_ref(),
            applications: &dd.applications,
        };
        let mut s = vec![0.0; n * n];
        let mut e = vec![0.0; n];
        for j in 0..n {
            e.fill(0.0);
            e[j] = 1.0;
            op.apply(&e, &mut s[j * n..(j + 1) * n]);
        }
        s
    }

    #[test]
    fn the_low_rank_change_of_s_is_that_of_the_dense_schur_complement() {
        let net = synthetic::spring_network_2d(10, 8, 3);
        let k = net.matrix.clone();
        let d = Decomposition::metis(&k, 2).unwrap();
        let n_gamma = d.n_interface();
        // An element with both interior and interface dofs, and one inside an interior.
        let mixed = |e: &SymBlock| {
            let on = |x: &u32| matches!(d.place[*x as usize], Place::Interface { .. });
            e.dofs.iter().any(on) && !e.dofs.iter().all(on)
        };
        let inner = |e: &SymBlock| {
            e.dofs
                .iter()
                .all(|x| matches!(d.place[*x as usize], Place::Interior { .. }))
        };
        let picks = [
            net.elements.iter().position(mixed).unwrap(),
            net.elements.iter().position(inner).unwrap(),
        ];
        let mut dd = DdSolver::from_matrix(&k, d, Params::default()).unwrap();
        for e in picks {
            let change = synthetic::removal(&net.elements[e]);
            let before = dense_schur(&mut dd);
            let places: Vec<Place> = change
                .dofs
                .iter()
                .map(|&x| dd.decomposition.place[x as usize])
                .collect();
            let part = dd.decomposition.part_of(&change.dofs).unwrap();
            let (vecs, lambda) = eigen_terms(&change.block, change.dofs.len());
            let sub = &mut dd.subs[dd.local_of_part[part as usize].unwrap()];
            let (w, g) = sub.schur_change(&places, &vecs, &lambda, n_gamma).unwrap();
            dd.apply_change(&change).unwrap();
            let after = dense_schur(&mut dd);
            let q = lambda.len();
            let scale = before.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            for i in 0..n_gamma {
                for j in 0..n_gamma {
                    let mut low = 0.0;
                    for a in 0..q {
                        for b in 0..q {
                            low += w[a * n_gamma + i] * g[a * q + b] * w[b * n_gamma + j];
                        }
                    }
                    let exact = after[i * n_gamma + j] - before[i * n_gamma + j];
                    assert!(
                        (low - exact).abs() <= 1e-10 * scale,
                        "element {e}, ({i}, {j}): {low} against {exact}"
                    );
                }
            }
        }
    }
}
