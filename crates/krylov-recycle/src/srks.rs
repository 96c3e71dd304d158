//! Selective reuse of Krylov subspaces: the augmented CG projector of Algorithm 2 built
//! on the Ritz vectors of the first system (§3.3.1), and its explicit update when the
//! changes of `K` are known (§3.3.2).
//!
//! With `C` the `n × r` matrix of kept Ritz vectors,
//!
//! ```text
//! P = I − C (CᵀKC)⁻¹ CᵀK,   u_0 = u_s + C (CᵀKC)⁻¹ Cᵀ (f − K u_s),   z = P M⁻¹ g,
//! ```
//!
//! (`u_s` the caller's start, zero by default, giving the paper's `u_0 = C (CᵀKC)⁻¹
//! Cᵀf`). `C` and `CᵀK` are stored row-major `r × n` (each vector contiguous), `CᵀKC`
//! and its Cholesky factor `r × r`; `P z` costs two dense products (`r` dots, then `r`
//! fused axpys) and an `r × r` triangular solve per iteration.
//!
//! Plain SRKS recomputes `CᵀK` (`r` SpMVs, `K` is symmetric so row `j` of `CᵀK` is
//! `(K c_j)ᵀ`) and `CᵀKC` (`r²` dots) for every system — the paper's slow baseline.
//! Explicit SRKS keeps them and, for each change `K ← K + Lᵀ B L` on dofs `d`,
//!
//! ```text
//! CᵀK[:, d] += C[d, :]ᵀ B,    CᵀKC += C[d, :]ᵀ B C[d, :]      (O(r·|d|² + r²·|d|))
//! ```
//!
//! then factors `CᵀKC` once per system.
//!
//! # Commentary
//! - The Ritz vectors are scaled to `cᵀK⁰c = 1` (divided by `√θ`), so `CᵀK⁰C ≈ I` is
//!   well conditioned; this does not change `P` or `u_0`.
//! - The updates are exact (no approximation beyond rounding), so drift is a rounding
//!   effect only, growing like `ε·k·‖B‖` over `k` systems; `Params::srks_refresh_every`
//!   recomputes from `K` periodically to bound it. If `CᵀKC` is not numerically SPD
//!   after the updates, the solver recomputes from `K` and reports it
//!   (`SolveInfo::recomputed_projector`); if even that fails the system is solved
//!   without recycling.
//! - `g` stays orthogonal to `C` in exact arithmetic (`Cᵀ g_0 = 0`, `CᵀKP = 0`), so
//!   `(g, P M⁻¹ g) = (g, M⁻¹ g)` and the usual CG β applies. The solver uses the right
//!   side, which stays positive when rounding lets `Cᵀg` drift from zero (an ill-
//!   conditioned `C` with a weak preconditioner): the left side then turns negative and
//!   used to be reported as a breakdown of an SPD system.
//! - [`ProjectorStorage::Single`] rounds `C` to `f32` values once, before `CᵀK` is
//!   formed: the rounded rows are a basis of their own span, held exactly by an `f32`
//!   copy, so the correction reads `C` at half its bytes and `P` is still an exact
//!   K-orthogonal projector. `CᵀK` stays `f64`: rounding it, which no choice of basis
//!   makes exact, leaves the correction short of K-orthogonal to `C`, and the residual
//!   keeps components along `KC` that the deflated directions never reduce (DEF2's
//!   sensitivity to an inexact coarse space, Tang et al. 2009). With `f32` copies of
//!   both `C` and `CᵀK`, CG diverged on a 30 × 30 lattice at tolerance 1e-10.
//!
//! # References
//! - Y. Saad, M. Yeung, J. Erhel, F. Guyomarc'h, "A deflated version of the conjugate
//!   gradient algorithm", SIAM J. Sci. Comput. 21 (2000) 1909–1926,
//!   doi:10.1137/S1064827598339608.
//! - C. Rey, F. Risler (1998), P. Gosselet, C. Rey (2002): see [`crate::ritz`].
//! - J. M. Tang, R. Nabben, C. Vuik, Y. A. Erlangga, "Comparison of two-level
//!   preconditioners derived from deflation, domain decomposition and multigrid
//!   methods", J. Sci. Comput. 39 (2009) 340–370, doi:10.1007/s10915-009-9272-6.
//! - Gavoille, Delaplace, Rey, EJCM 18 (2009), Algorithms 2–3, §3.3.1–3.3.2.

use std::time::Instant;

use crate::error::SolveError;
use crate::kernels::Exec;
use crate::op::LinOp;
use crate::params::{ProjectorStorage, RitzChoice, SolveInfo};
use crate::pcg::{Hooks, Lanczos, ZCorrection, residual};
use crate::ritz::{RitzSelection, keep_paying, select_ritz, vector_cost};
use crate::strategy::{Context, Recycled, SequenceStrategy, System};
use cholesky_updown::SymBlock;

/// The augmented-CG projector state.
#[derive(Debug, Clone, Default)]
pub(crate) struct Projector {
    pub n: usize,
    pub r: usize,
    /// `C`, `r × n`.
    pub c: Vec<f64>,
    /// `CᵀK`, `r × n`.
    pub ck: Vec<f64>,
    /// `CᵀKC`, `r × r`.
    pub ckc: Vec<f64>,
    chol: Vec<f64>,
    s: Vec<f64>,
    /// Ritz values of the kept vectors.
    pub values: Vec<f64>,
    /// True when `ck`, `ckc` describe the last matrix seen.
    pub valid: bool,
    /// False when the factorisation failed even after recomputation (projector unused).
    pub usable: bool,
    pub systems_since_refresh: usize,
    /// [`ProjectorStorage::Single`]: `C` holds `f32` values ([`Projector::set_storage`])
    /// and `low_c` is their `f32` copy, which the correction reads.
    pub storage: ProjectorStorage,
    low_c: Vec<f32>,
}

/// Relative K-norm below which a recycled vector counts as dependent on the others.
const DEPENDENCE_TOLERANCE: f64 = 1e-4;

impl Projector {
    /// Builds `C = V Q / √θ` from the Lanczos vectors and the selection.
    pub fn from_ritz(lz: &Lanczos, sel: &RitzSelection) -> Self {
        let c = ritz_rows(lz, sel);
        Self::from_rows(lz.n, c, sel.values.clone())
    }

    /// A projector on the rows of `c` (`r × n`, row-major), `CᵀK` not yet computed.
    pub fn from_rows(n: usize, c: Vec<f64>, values: Vec<f64>) -> Self {
        let r = c.len().checked_div(n).unwrap_or(0);
        Self {
            n,
            r,
            c,
            ck: vec![0.0; r * n],
            ckc: vec![0.0; r * r],
            chol: vec![0.0; r * r],
            s: vec![0.0; r],
            values,
            valid: false,
            usable: false,
            systems_since_refresh: 0,
            storage: ProjectorStorage::Double,
            low_c: Vec::new(),
        }
    }

    /// Sets how `C` is stored. [`ProjectorStorage::Single`] rounds `C` to `f32` values,
    /// a basis of (almost) the same span that `f32` holds exactly, so `CᵀK` and `CᵀKC`
    /// must be computed afterwards (`valid` is cleared) and the projector stays exact.
    pub fn set_storage(&mut self, storage: ProjectorStorage) {
        self.storage = storage;
        self.low_c.clear();
        if storage == ProjectorStorage::Single {
            let mut c = std::mem::take(&mut self.c);
            self.admit(&mut c);
            self.c = c;
            self.valid = false;
        }
    }

    /// Rounds candidate rows of `C` to what this projector stores ([`ProjectorStorage::Single`]:
    /// `f32` values), so that their products with `K`, computed afterwards, describe
    /// the rows [`append`](Self::append) keeps.
    pub fn admit(&self, rows: &mut [f64]) {
        if self.storage == ProjectorStorage::Single {
            for v in rows {
                *v = f64::from(*v as f32);
            }
        }
    }

    /// Appends the rows `c_new` (`a × n`) with their products `ck_new = (K c_j)ᵀ` and
    /// values, and the new rows and columns of `CᵀKC` (`a·(r + a)` dots). The old block
    /// is kept, so `CᵀK`, `CᵀKC` must describe the `K` of `ck_new`. Not factored.
    pub fn append(&mut self, exec: &Exec, c_new: &[f64], ck_new: &[f64], values: &[f64]) {
        let n = self.n;
        let (r0, a) = (self.r, values.len());
        debug_assert_eq!(c_new.len(), a * n);
        debug_assert_eq!(ck_new.len(), a * n);
        if a == 0 {
            return;
        }
        debug_assert!(
            self.storage == ProjectorStorage::Double
                || c_new.iter().all(|&v| f64::from(v as f32) == v),
            "a single-precision projector takes rows of f32 values"
        );
        let r = r0 + a;
        self.c.extend_from_slice(c_new);
        self.ck.extend_from_slice(ck_new);
        self.values.extend_from_slice(values);
        let mut ckc = vec![0.0; r * r];
        for i in 0..r0 {
            ckc[i * r..i * r + r0].copy_from_slice(&self.ckc[i * r0..(i + 1) * r0]);
        }
        for i in r0..r {
            for j in 0..=i {
                let x = exec.dot(&self.c[i * n..(i + 1) * n], &self.ck[j * n..(j + 1) * n]);
                let y = exec.dot(&self.c[j * n..(j + 1) * n], &self.ck[i * n..(i + 1) * n]);
                let v = 0.5 * (x + y);
                ckc[i * r + j] = v;
                ckc[j * r + i] = v;
            }
        }
        self.ckc = ckc;
        self.chol = vec![0.0; r * r];
        self.s = vec![0.0; r];
        self.r = r;
        self.usable = false;
    }

    /// `CᵀK` and `CᵀKC` from the operator `K` (`r` products and `r²` dots).
    pub fn recompute(&mut self, exec: &Exec, k: &dyn LinOp) {
        let (n, r) = (self.n, self.r);
        for j in 0..r {
            k.apply_exec(
                &self.c[j * n..(j + 1) * n],
                &mut self.ck[j * n..(j + 1) * n],
                exec,
            );
        }
        for i in 0..r {
            for j in 0..=i {
                let a = exec.dot(&self.c[i * n..(i + 1) * n], &self.ck[j * n..(j + 1) * n]);
                let b = exec.dot(&self.c[j * n..(j + 1) * n], &self.ck[i * n..(i + 1) * n]);
                let v = 0.5 * (a + b);
                self.ckc[i * r + j] = v;
                self.ckc[j * r + i] = v;
            }
        }
        self.valid = true;
        self.systems_since_refresh = 0;
    }

    /// Applies explicit changes to `CᵀK` and `CᵀKC`. Returns false (state untouched
    /// from that block on, `valid` cleared) if a block is malformed.
    pub fn update(&mut self, blocks: &[SymBlock]) -> bool {
        let (n, r) = (self.n, self.r);
        let mut cb = Vec::new();
        for b in blocks {
            let m = b.dofs.len();
            if b.block.len() != m * m || b.dofs.iter().any(|&d| d as usize >= n) {
                self.valid = false;
                return false;
            }
            // cb[c][bb] = Σ_a C[c][d_a] B[a][bb]
            cb.clear();
            cb.resize(r * m, 0.0);
            for ci in 0..r {
                let crow = &self.c[ci * n..(ci + 1) * n];
                for (a, &da) in b.dofs.iter().enumerate() {
                    let cv = crow[da as usize];
                    if cv != 0.0 {
                        for bb in 0..m {
                            cb[ci * m + bb] += cv * b.block[a * m + bb];
                        }
                    }
                }
            }
            for ci in 0..r {
                for (bb, &db) in b.dofs.iter().enumerate() {
                    self.ck[ci * n + db as usize] += cb[ci * m + bb];
                }
            }
            for ci in 0..r {
                for cj in 0..=ci {
                    let crow = &self.c[cj * n..(cj + 1) * n];
                    let mut s = 0.0;
                    for (bb, &db) in b.dofs.iter().enumerate() {
                        s += cb[ci * m + bb] * crow[db as usize];
                    }
                    // B symmetric: the (ci, cj) and (cj, ci) increments are equal.
                    self.ckc[ci * r + cj] += s;
                    if cj != ci {
                        self.ckc[cj * r + ci] += s;
                    }
                }
            }
        }
        true
    }

    /// Applies a change of rank `q`, `K ← K + Wᵀ G W` with `W` given row-major `q × n`
    /// and `G` symmetric `q × q`, to `CᵀK` and `CᵀKC`:
    /// `CᵀK += (CᵀWᵀ) G W`, `CᵀKC += (CᵀWᵀ) G (CᵀWᵀ)ᵀ` (`O(r·q·n)`). For a change
    /// spread over many dofs that is known in factored form, such as the change of a
    /// Schur complement ([`crate::dd`]).
    pub fn update_low_rank(&mut self, exec: &Exec, w: &[f64], g: &[f64]) {
        let (n, r) = (self.n, self.r);
        let q = w.len().checked_div(n).unwrap_or(0);
        debug_assert_eq!(w.len(), q * n);
        debug_assert_eq!(g.len(), q * q);
        if q == 0 || r == 0 {
            return;
        }
        // cw[i][a] = c_iᵀ w_a, then cwg = cw G.
        let mut cw = vec![0.0; r * q];
        for a in 0..q {
            let wa = &w[a * n..(a + 1) * n];
            for i in 0..r {
                cw[i * q + a] = exec.dot(&self.c[i * n..(i + 1) * n], wa);
            }
        }
        // −(cw G): `rows_sub` subtracts.
        let mut neg_cwg = vec![0.0; r * q];
        for i in 0..r {
            for b in 0..q {
                neg_cwg[i * q + b] = -(0..q).map(|a| cw[i * q + a] * g[a * q + b]).sum::<f64>();
            }
        }
        for i in 0..r {
            let coef = &neg_cwg[i * q..(i + 1) * q];
            exec.rows_sub(w, coef, &mut self.ck[i * n..(i + 1) * n]);
        }
        for i in 0..r {
            for j in 0..=i {
                let s: f64 = -(0..q)
                    .map(|b| neg_cwg[i * q + b] * cw[j * q + b])
                    .sum::<f64>();
                self.ckc[i * r + j] += s;
                if j != i {
                    self.ckc[j * r + i] += s;
                }
            }
        }
    }

    /// Cholesky of `CᵀKC` after dropping K-dependent vectors; false when not numerically
    /// SPD. A nearly dependent pair factors without error but with a pivot of relative
    /// size ~1e-14, and `(CᵀKC)⁻¹` then amplifies rounding until CG diverges, so the
    /// check runs every time, not only when the factorisation fails.
    pub fn factor(&mut self) -> bool {
        if self.r > 0 {
            self.drop_dependent(DEPENDENCE_TOLERANCE);
        }
        self.chol.copy_from_slice(&self.ckc);
        self.usable = dense_cholesky(&mut self.chol, self.r);
        if self.storage == ProjectorStorage::Single && self.low_c.len() != self.c.len() {
            self.low_c.clear();
            self.low_c.extend(self.c.iter().map(|&v| v as f32));
        }
        self.usable
    }

    /// Removes the vectors of `C` that are K-dependent on earlier ones, keeping vector i
    /// when its K-norm left after projection on the kept ones exceeds `rel` of its own
    /// (a greedy Cholesky of `CᵀKC` in index order). Long first solves lose the
    /// orthogonality of their Lanczos vectors, so one eigenvalue shows up as several
    /// "ghost" Ritz values whose vectors coincide (Paige 1976; Parlett 1980, ch. 13);
    /// kept together they make `CᵀKC` singular. Returns whether anything was dropped.
    fn drop_dependent(&mut self, rel: f64) -> bool {
        let (n, r) = (self.n, self.r);
        let a = &self.ckc;
        // Cholesky rows of the kept set, packed by kept index.
        let mut kept: Vec<usize> = Vec::with_capacity(r);
        let mut l: Vec<f64> = Vec::with_capacity(r * r);
        for i in 0..r {
            let diag = a[i * r + i];
            if !(diag.is_finite() && diag > 0.0) {
                continue;
            }
            let m = kept.len();
            let mut row = vec![0.0; m + 1];
            for (q, &j) in kept.iter().enumerate() {
                let mut x = a[i * r + j];
                for t in 0..q {
                    x -= row[t] * l[q * r + t];
                }
                row[q] = x / l[q * r + q];
            }
            let d = diag - row[..m].iter().map(|x| x * x).sum::<f64>();
            if d > rel * diag {
                row[m] = d.sqrt();
                l.resize((m + 1) * r, 0.0);
                l[m * r..m * r + m + 1].copy_from_slice(&row);
                kept.push(i);
            }
        }
        if kept.len() == r {
            return false;
        }
        let k = kept.len();
        let mut c = Vec::with_capacity(k * n);
        let mut ck = Vec::with_capacity(k * n);
        let mut ckc = vec![0.0; k * k];
        for (q, &i) in kept.iter().enumerate() {
            c.extend_from_slice(&self.c[i * n..(i + 1) * n]);
            ck.extend_from_slice(&self.ck[i * n..(i + 1) * n]);
            for (t, &j) in kept.iter().enumerate() {
                ckc[q * k + t] = a[i * r + j];
            }
        }
        self.values = kept.iter().map(|&i| self.values[i]).collect();
        self.c = c;
        self.ck = ck;
        self.ckc = ckc;
        self.chol = vec![0.0; k * k];
        self.s = vec![0.0; k];
        self.r = k;
        true
    }

    /// `s ← (CᵀKC)⁻¹ s` with the last successful [`Projector::factor`].
    pub fn solve_gram(&self, s: &mut [f64]) {
        dense_cholesky_solve(&self.chol, self.r, s);
    }

    /// `u += C (CᵀKC)⁻¹ Cᵀ g`.
    pub fn coarse(&mut self, exec: &Exec, g: &[f64], u: &mut [f64]) {
        if !self.usable || self.r == 0 {
            return;
        }
        exec.rows_dot(&self.c, g, &mut self.s);
        dense_cholesky_solve(&self.chol, self.r, &mut self.s);
        for x in self.s.iter_mut() {
            *x = -*x;
        }
        exec.rows_sub(&self.c, &self.s, u);
    }
}

impl ZCorrection for Projector {
    /// `z ← z − C (CᵀKC)⁻¹ (CᵀK z)`.
    fn correct(&mut self, exec: &Exec, _g: &[f64], z: &mut [f64]) {
        if !self.usable || self.r == 0 {
            return;
        }
        exec.rows_dot(&self.ck, z, &mut self.s);
        dense_cholesky_solve(&self.chol, self.r, &mut self.s);
        match self.storage {
            ProjectorStorage::Double => exec.rows_sub(&self.c, &self.s, z),
            ProjectorStorage::Single => exec.rows_sub(&self.low_c, &self.s, z),
        }
    }
}

impl Projector {
    /// Brings `CᵀK` and `CᵀKC` to the matrix of `sys` and factors `CᵀKC`: by the
    /// explicit update of §3.3.2 when `explicit`, a change is given, the state describes
    /// the previous matrix and no periodic refresh (`refresh_every`) is due; otherwise,
    /// or when the updated `CᵀKC` does not factor, recomputed from `K` (§3.3.1). Sets
    /// `info.recomputed_projector` when an explicit projector had to be recomputed.
    pub fn prepare(
        &mut self,
        exec: &Exec,
        sys: &System<'_>,
        explicit: bool,
        refresh_every: Option<usize>,
        info: &mut SolveInfo,
    ) {
        let k = sys.k;
        let mut recomputed = false;
        if explicit {
            let refresh = refresh_every.is_some_and(|e| self.systems_since_refresh + 1 >= e.max(1));
            let updated = match sys.change {
                Some(ch) if self.valid && !refresh => self.update(ch),
                _ => false,
            };
            if !updated {
                self.recompute(exec, k);
                recomputed = true;
            } else {
                self.systems_since_refresh += 1;
            }
        } else {
            self.recompute(exec, k);
        }
        if !self.factor() && explicit && !recomputed {
            self.recompute(exec, k);
            recomputed = true;
            self.factor();
        }
        info.recomputed_projector = explicit && recomputed;
    }
}

/// Algorithm 2 on `sys` with a prepared projector: `u_0 = u_s + C (CᵀKC)⁻¹ Cᵀ (f − K
/// u_s)`, then CG with `z = P M⁻¹ g`, recording the Lanczos data into `lanczos` when
/// given. `setup` is when the set-up of this system began (reported in `setup_s`).
pub(crate) fn deflated_cg(
    cx: &mut Context<'_>,
    proj: &mut Projector,
    sys: &System<'_>,
    u: &mut [f64],
    lanczos: Option<&mut Lanczos>,
    setup: Instant,
    info: &mut SolveInfo,
) -> Result<(), SolveError> {
    residual(cx.exec, sys.k, sys.f, u, &mut cx.ws.t);
    proj.coarse(cx.exec, &cx.ws.t, u);
    info.setup_s += setup.elapsed().as_secs_f64();
    info.recycled = if proj.usable { proj.r } else { 0 };
    let hooks = Hooks {
        correction: Some(proj),
        lanczos,
        ..Default::default()
    };
    cx.cg(sys, u, hooks, true, info)
}

/// [`Strategy::Srks`](crate::Strategy::Srks) and
/// [`Strategy::SrksExplicit`](crate::Strategy::SrksExplicit) in a sequence: the first
/// system (and the first after a new preconditioner) is a plain PCG whose Lanczos data
/// give the Ritz vectors of Algorithm 3; every later one runs Algorithm 2 on them.
#[derive(Debug, Default)]
pub(crate) struct SrksStrategy {
    /// Update `CᵀK`, `CᵀKC` from the explicit changes (§3.3.2).
    pub explicit: bool,
    pub projector: Option<Projector>,
    /// The Ritz analysis the projector was built from.
    pub ritz: Option<RitzSelection>,
    /// The Lanczos data of the run being recorded.
    pub lanczos: Lanczos,
}

impl SrksStrategy {
    pub fn new(explicit: bool) -> Self {
        Self {
            explicit,
            ..Self::default()
        }
    }

    /// Algorithm 3: a PCG run recording its Lanczos vectors (up to
    /// `Params::lanczos_memory_mib`), whose converged Ritz vectors (threshold
    /// `Params::delta`, chosen by `Params::ritz_choice`, at most `Params::max_recycled`)
    /// become the projector; the smallest Ritz value estimates `λ_min(M⁻¹K)`.
    pub fn first_system(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let n = sys.k.nrows;
        let p = cx.params;
        self.lanczos.clear(n);
        let limit = (p.lanczos_memory_mib << 20) / (8 * n.max(1));
        self.lanczos.v_limit = Some(limit.max(1));
        let hooks = Hooks {
            lanczos: Some(&mut self.lanczos),
            ..Default::default()
        };
        let r = cx.cg(sys, u, hooks, false, info);
        if r.is_ok() {
            let t = Instant::now();
            let lz = &self.lanczos;
            // Ritz pairs of the recorded steps only (all of them unless the memory cap
            // stopped the recording).
            let steps = lz.recorded().min(lz.alpha.len());
            let sel = match p.ritz_choice {
                RitzChoice::Converged => {
                    select_ritz(&lz.alpha[..steps], &lz.beta, p.delta, p.max_recycled)
                }
                RitzChoice::Paying => {
                    let nnz_l = cx.precond.map_or(0, |m| m.nnz());
                    let cost = vector_cost(n, sys.k.nnz(), nnz_l, p.projector_storage);
                    let all = select_ritz(&lz.alpha[..steps], &lz.beta, p.delta, None);
                    keep_paying(&all, cost, p.max_recycled)
                }
            };
            let mut proj = Projector::from_ritz(lz, &sel);
            proj.set_storage(p.projector_storage);
            if self.explicit {
                proj.recompute(cx.exec, sys.k);
            }
            cx.lambda_min = sel.all_values.last().copied();
            self.projector = Some(proj);
            self.ritz = Some(sel);
            // The Lanczos vectors (p × n) are no longer needed.
            self.lanczos = Lanczos::default();
            info.setup_s += t.elapsed().as_secs_f64();
        }
        r
    }

    /// What the accessors of the sequence solver report.
    pub fn recycled_space(&self, refreshes: usize) -> Recycled<'_> {
        Recycled {
            size: self.projector.as_ref().map_or(0, |p| p.r),
            ritz: self.ritz.as_ref(),
            kept_values: self.projector.as_ref().map_or(&[], |p| &p.values),
            refreshes,
        }
    }
}

impl SequenceStrategy for SrksStrategy {
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let Some(proj) = self.projector.as_mut() else {
            return self.first_system(cx, sys, u, info);
        };
        let t = Instant::now();
        proj.prepare(
            cx.exec,
            sys,
            self.explicit,
            cx.params.srks_refresh_every,
            info,
        );
        deflated_cg(cx, proj, sys, u, None, t, info)
    }

    /// The Ritz vectors approximate eigenvectors of the old `M⁻¹K`, so the next solve
    /// harvests new ones, as a first system does.
    fn preconditioner_rebuilt(&mut self) {
        self.projector = None;
        self.ritz = None;
    }

    fn missed_change(&mut self) {
        if let Some(p) = self.projector.as_mut() {
            p.valid = false;
        }
    }

    fn recycled(&self) -> Recycled<'_> {
        self.recycled_space(0)
    }
}

/// `C = V Q / √θ` (row-major `kept × n`) from the Lanczos vectors and a selection made
/// on the first `sel.p` recorded steps.
pub(crate) fn ritz_rows(lz: &Lanczos, sel: &RitzSelection) -> Vec<f64> {
    let n = lz.n;
    let p = sel.p;
    let r = sel.values.len();
    let mut c = vec![0.0; r * n];
    if r > 0 && n > 0 {
        let v = faer::MatRef::from_column_major_slice(&lz.v[..p * n], n, p);
        let q = faer::MatRef::from_column_major_slice(&sel.q, p, r);
        let mut out = faer::MatMut::from_column_major_slice_mut(&mut c, n, r);
        faer::linalg::matmul::matmul(
            out.as_mut(),
            faer::Accum::Replace,
            v,
            q,
            1.0,
            faer::Par::Seq,
        );
    }
    for (j, &t) in sel.values.iter().enumerate() {
        let s = if t > 0.0 { 1.0 / t.sqrt() } else { 1.0 };
        for x in &mut c[j * n..(j + 1) * n] {
            *x *= s;
        }
    }
    c
}

/// In-place lower Cholesky of the row-major `r × r` matrix `a` (upper part zeroed).
///
/// Written out rather than calling faer's dense `cholesky_in_place`, so that results stay
/// bitwise reproducible: faer's blocked kernel sums in another order (and with fused
/// multiply-adds), which changes the last bits of the factor and with them every later
/// iterate. On P0 with `srks-explicit` the same bonds then break after the same
/// iteration counts, but displacements differ by up to 1.3e-7 of their maximum and
/// load factors by 5e-8.
pub(crate) fn dense_cholesky(a: &mut [f64], r: usize) -> bool {
    for j in 0..r {
        let mut d = a[j * r + j];
        for k in 0..j {
            d -= a[j * r + k] * a[j * r + k];
        }
        if !crate::kernels::positive(d) || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        a[j * r + j] = d;
        for i in j + 1..r {
            let mut s = a[i * r + j];
            for k in 0..j {
                s -= a[i * r + k] * a[j * r + k];
            }
            a[i * r + j] = s / d;
        }
        for k in j + 1..r {
            a[j * r + k] = 0.0;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place with the factor of [`dense_cholesky`].
pub(crate) fn dense_cholesky_solve(l: &[f64], r: usize, b: &mut [f64]) {
    for i in 0..r {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * r + k] * b[k];
        }
        b[i] = s / l[i * r + i];
    }
    for i in (0..r).rev() {
        let mut s = b[i];
        for k in i + 1..r {
            s -= l[k * r + i] * b[k];
        }
        b[i] = s / l[i * r + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cholesky_updown::CsrMatrix;

    /// 1D Laplacian plus identity: SPD, tridiagonal.
    fn laplacian(n: usize) -> CsrMatrix {
        let mut t = Vec::new();
        for i in 0..n {
            t.push((i, i, 3.0));
            if i + 1 < n {
                t.push((i, i + 1, -1.0));
                t.push((i + 1, i, -1.0));
            }
        }
        CsrMatrix::from_triplets(n, n, &t)
    }

    fn rows(n: usize, scales: &[f64]) -> Vec<f64> {
        let mut c = Vec::new();
        for (j, s) in scales.iter().enumerate() {
            c.extend((0..n).map(|i| s * ((i * (j % 2 + 1)) as f64 * 0.3).sin()));
        }
        c
    }

    #[test]
    fn a_near_duplicate_vector_is_dropped_before_factoring() {
        let n = 50;
        let k = laplacian(n);
        let exec = Exec::seq();
        // Rows 0 and 2 coincide to 1e-7: CᵀKC still factors, with a pivot ~1e-14 of its
        // diagonal entry (what a ghost Ritz pair of a long Lanczos run looks like).
        let mut c = rows(n, &[1.0, 1.0, 1.0]);
        for i in 0..n {
            c[2 * n + i] = c[i] + 1e-7 * (i as f64).cos();
        }
        let mut plain = Projector::from_rows(n, c.clone(), vec![1.0; 3]);
        plain.recompute(&exec, &k);
        let mut l = plain.ckc.clone();
        assert!(
            dense_cholesky(&mut l, 3),
            "the set must be factorable as it is"
        );
        let mut p = Projector::from_rows(n, c, vec![1.0; 3]);
        p.recompute(&exec, &k);
        assert!(p.factor());
        assert_eq!(p.r, 2);
        // The kept projector is exact: P z is K-orthogonal to both kept vectors.
        let mut z: Vec<f64> = (0..n).map(|i| (i as f64).sqrt()).collect();
        p.correct(&exec, &[], &mut z);
        let mut kz = vec![0.0; n];
        k.spmv(&z, &mut kz);
        for j in 0..p.r {
            let cj = &p.c[j * n..(j + 1) * n];
            let d: f64 = cj.iter().zip(&kz).map(|(a, b)| a * b).sum();
            assert!(d.abs() < 1e-12, "row {j}: cᵀK P z = {d}");
        }
    }

    #[test]
    fn independent_vectors_are_all_kept() {
        let n = 50;
        let k = laplacian(n);
        let mut p = Projector::from_rows(n, rows(n, &[1.0, 2.0]), vec![1.0; 2]);
        p.recompute(&Exec::seq(), &k);
        assert!(p.factor());
        assert_eq!(p.r, 2);
    }

    #[test]
    fn a_single_precision_projector_is_exact_on_its_rounded_basis() {
        let n = 50;
        let k = laplacian(n);
        let exec = Exec::seq();
        let c = rows(n, &[1.0, 2.0]);
        let rounded: Vec<f64> = c.iter().map(|&v| f64::from(v as f32)).collect();
        assert_ne!(rounded, c, "the test rows must not be f32 values already");
        let mut single = Projector::from_rows(n, c, vec![1.0; 2]);
        single.set_storage(ProjectorStorage::Single);
        assert_eq!(single.c, rounded);
        let mut double = Projector::from_rows(n, rounded, vec![1.0; 2]);
        for p in [&mut single, &mut double] {
            p.recompute(&exec, &k);
            assert!(p.factor());
        }
        // The f32 copy holds the rounded basis exactly: the same correction, bit for bit.
        let z0: Vec<f64> = (0..n).map(|i| (i as f64).sqrt()).collect();
        let (mut zs, mut zd) = (z0.clone(), z0);
        single.correct(&exec, &[], &mut zs);
        double.correct(&exec, &[], &mut zd);
        assert_eq!(zs, zd);
        // And it is a K-orthogonal projection: cᵀK P z = 0 for every kept vector.
        let mut kz = vec![0.0; n];
        k.spmv(&zs, &mut kz);
        assert_eq!(single.r, 2);
        for j in 0..2 {
            let d: f64 = single.c[j * n..(j + 1) * n]
                .iter()
                .zip(&kz)
                .map(|(a, b)| a * b)
                .sum();
            assert!(d.abs() < 1e-12, "row {j}: cᵀK P z = {d}");
        }
    }
}
