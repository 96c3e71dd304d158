//! The preconditioned conjugate gradient (Algorithm 1 of the paper) and the single CG
//! engine every iterative strategy runs on: [`pcg`] (with its [`PcgParams`]) for one
//! system on any operator, and the state of [`Strategy::Pcg`](crate::Strategy::Pcg) in a
//! sequence.
//!
//! The engine runs CG on `K u = f` from the `u` it is given, with three optional hooks:
//! a correction of the preconditioned residual (`z ← P z`: the SRKS projector of
//! Algorithm 2, or the GIRKS correction), full re-orthogonalisation of the search
//! directions against the stored ones, and recording of the Lanczos data (α, β and the
//! normalised preconditioned residuals) needed by Algorithm 3.
//!
//! # Commentary
//! - Residuals are `g = f − K u` (Algorithm 2's sign; Algorithm 1 uses the opposite).
//! - Without re-orthogonalisation, `β_i = (g_{i+1}, z_{i+1}) / (g_i, z_i)` (Saad 2003,
//!   Alg. 9.1), equal in exact arithmetic to the paper's `−(z_{i+1}, Kω_i)/(Kω_i, ω_i)`
//!   and one dot product cheaper. This is the β that defines the Lanczos tridiagonal of
//!   Algorithm 3.
//! - With full re-orthogonalisation (end of §3.1, and GIRKS), `ω_i = z_i − Σ_j
//!   (z, Kω_j)/(Kω_j, ω_j) ω_j` is applied in modified Gram–Schmidt order (each
//!   coefficient uses the partially orthogonalised vector), more stable than the
//!   classical form written in the paper and equal to it in exact arithmetic; the step
//!   is `α_i = (g_i, ω_i)/(Kω_i, ω_i)`, which stays the exact line minimiser when the
//!   preconditioning is not symmetric (GIRKS).
//! - The workspace ([`CgWorkspace`]) is allocated once per dimension and reused; inside
//!   the loop only the histories (residuals, stored directions, Lanczos vectors) grow,
//!   by amortised pushes.
//!
//! # References
//! - Y. Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., SIAM 2003, Alg. 9.1
//!   (PCG) and §6.7.3 (the Lanczos–CG connection).
//! - Gavoille, Delaplace, Rey, EJCM 18 (2009), Algorithm 1 and §3.1.

use std::time::Instant;

use crate::error::ParamError;
use crate::error::SolveError;
use crate::kernels::{Exec, positive};
use crate::op::{LinOp, Precond};
use crate::params::{Params, SolveInfo, StopRule, count, real};
pub(crate) use crate::reortho::DirStore;
use crate::ritz::ritz_values;
use crate::strategy::{Context, SequenceStrategy, System};
use cholesky_updown::CsrMatrix;

/// Vectors reused by every solve of dimension `n`.
#[derive(Debug, Clone, Default)]
pub struct CgWorkspace {
    pub(crate) r: Vec<f64>,
    pub(crate) z: Vec<f64>,
    pub(crate) w: Vec<f64>,
    pub(crate) kw: Vec<f64>,
    pub(crate) t: Vec<f64>,
}

impl CgWorkspace {
    /// A workspace for systems of dimension `n`.
    pub fn new(n: usize) -> Self {
        let mut ws = Self::default();
        ws.resize(n);
        ws
    }

    /// Makes room for dimension `n` (no-op when already that size).
    pub fn resize(&mut self, n: usize) {
        for v in [
            &mut self.r,
            &mut self.z,
            &mut self.w,
            &mut self.kw,
            &mut self.t,
        ] {
            v.resize(n, 0.0);
        }
    }

    /// Dimension the workspace is sized for.
    pub fn len(&self) -> usize {
        self.r.len()
    }

    /// True when sized for dimension 0.
    pub fn is_empty(&self) -> bool {
        self.r.is_empty()
    }
}

/// Lanczos data of one CG run (Algorithm 3, lines 1–2).
#[derive(Debug, Clone, Default)]
pub(crate) struct Lanczos {
    pub n: usize,
    pub alpha: Vec<f64>,
    pub beta: Vec<f64>,
    /// `(−1)^j z_j / (g_j, z_j)^{1/2}`, row-major.
    pub v: Vec<f64>,
    /// Record at most this many vectors (α, β are always recorded); `None`: all. With
    /// `v` reserved to the limit beforehand, recording allocates nothing in the loop.
    pub v_limit: Option<usize>,
}

impl Lanczos {
    pub fn clear(&mut self, n: usize) {
        self.n = n;
        self.alpha.clear();
        self.beta.clear();
        self.v.clear();
        self.v_limit = None;
    }
    /// Vectors recorded.
    pub fn recorded(&self) -> usize {
        self.v.len().checked_div(self.n).unwrap_or(0)
    }
    fn push_v(&mut self, z: &[f64], gz: f64) {
        if self.v_limit.is_some_and(|l| self.recorded() >= l) {
            return;
        }
        let sign = if self.alpha.len().is_multiple_of(2) {
            1.0
        } else {
            -1.0
        };
        let s = sign / gz.sqrt();
        self.v.extend(z.iter().map(|x| s * x));
    }
}

/// A correction of the preconditioned residual `z = M⁻¹ g` (`g` the current residual).
pub(crate) trait ZCorrection {
    fn correct(&mut self, exec: &Exec, g: &[f64], z: &mut [f64]);
}

/// Called after each iteration with `(iteration, u_i, (g_i, M⁻¹g_i))`; returning true
/// ends the run successfully at `u_i`.
pub(crate) type EarlyStop<'a> = &'a mut dyn FnMut(usize, &[f64], f64) -> bool;

/// Optional parts of one CG run.
#[derive(Default)]
pub(crate) struct Hooks<'a> {
    pub correction: Option<&'a mut dyn ZCorrection>,
    pub reortho: Option<&'a mut DirStore>,
    pub lanczos: Option<&'a mut Lanczos>,
    pub observer: Option<&'a mut (dyn FnMut(usize, f64) + Send + 'static)>,
    pub early_stop: Option<EarlyStop<'a>>,
}

/// Runs CG from `u` (already holding the starting point) until `‖g‖ ≤ tol_abs`.
/// Fills `info.iterations`, `info.residuals` and `info.iter_s`.
pub(crate) fn cg_core(
    exec: &Exec,
    op: &dyn LinOp,
    m: &dyn Precond,
    f: &[f64],
    u: &mut [f64],
    ws: &mut CgWorkspace,
    tol_abs: f64,
    max_iter: usize,
    mut hooks: Hooks<'_>,
    info: &mut SolveInfo,
) -> Result<(), SolveError> {
    let t0 = Instant::now();
    let res = cg_loop(exec, op, m, f, u, ws, tol_abs, max_iter, &mut hooks, info);
    info.iter_s += t0.elapsed().as_secs_f64();
    res
}

/// What the preconditioning step gives the next iteration.
enum Next {
    /// Continue with this `(g, M⁻¹g)`.
    Continue(f64),
    /// The early-stop test accepted the iterate.
    Accepted,
}

fn cg_loop(
    exec: &Exec,
    op: &dyn LinOp,
    m: &dyn Precond,
    f: &[f64],
    u: &mut [f64],
    ws: &mut CgWorkspace,
    tol_abs: f64,
    max_iter: usize,
    hooks: &mut Hooks<'_>,
    info: &mut SolveInfo,
) -> Result<(), SolveError> {
    let n = f.len();
    ws.resize(n);
    let CgWorkspace { r, z, w, kw, .. } = ws;
    info.residuals.reserve(max_iter.min(4096) + 1);
    // g_0 = f − K u_0.
    op.apply_exec(u, r, exec);
    for (ri, fi) in r.iter_mut().zip(f) {
        *ri = fi - *ri;
    }
    info.iterations = 0;
    if record_residual(exec, r, 0, tol_abs, hooks, info)? {
        return Ok(());
    }
    let mut rz = first_direction(exec, m, r, z, w, hooks)?;
    for it in 0..max_iter {
        step(exec, op, u, r, w, kw, rz, it, hooks)?;
        if record_residual(exec, r, it + 1, tol_abs, hooks, info)? {
            return Ok(());
        }
        match next_direction(exec, m, u, r, z, w, rz, it + 1, hooks)? {
            Next::Continue(rz_new) => rz = rz_new,
            Next::Accepted => {
                info.stopped_early = true;
                return Ok(());
            }
        }
    }
    Err(SolveError::NoConvergence {
        iterations: max_iter,
        rel_residual: f64::NAN,
        solution: Vec::new(),
    })
}

/// Records `|g_it|` (history, iteration count, observer); true when it meets `tol_abs`.
///
/// # Errors
/// [`SolveError::NonFinite`] for a NaN or infinite residual.
fn record_residual(
    exec: &Exec,
    r: &[f64],
    it: usize,
    tol_abs: f64,
    hooks: &mut Hooks<'_>,
    info: &mut SolveInfo,
) -> Result<bool, SolveError> {
    let rn = exec.norm(r);
    info.residuals.push(rn);
    info.iterations = it;
    if let Some(obs) = hooks.observer.as_mut() {
        obs(it, rn);
    }
    if !rn.is_finite() {
        return Err(SolveError::NonFinite {
            what: "residual",
            index: it,
        });
    }
    Ok(rn <= tol_abs)
}

/// `z = M⁻¹ g_0` (corrected), `ω_0 = z` (re-orthogonalised); returns `(g_0, M⁻¹g_0)`.
fn first_direction(
    exec: &Exec,
    m: &dyn Precond,
    r: &[f64],
    z: &mut [f64],
    w: &mut [f64],
    hooks: &mut Hooks<'_>,
) -> Result<f64, SolveError> {
    let reortho = hooks.reortho.is_some();
    m.apply(r, z);
    // (g, M⁻¹g) before the correction: it equals (g, P M⁻¹g) in exact arithmetic
    // (Cᵀg = 0) but stays positive when rounding lets g drift out of C's K-complement
    // (Saad et al. 2000, Algorithm 3.6).
    let rz = exec.dot(r, z);
    if let Some(c) = hooks.correction.as_mut() {
        c.correct(exec, r, z);
    }
    if !reortho && !positive(rz) {
        return Err(SolveError::Breakdown {
            iteration: 0,
            curvature: rz,
        });
    }
    if let Some(l) = hooks.lanczos.as_mut() {
        l.push_v(z, rz);
    }
    w.copy_from_slice(z);
    if let Some(d) = hooks.reortho.as_ref() {
        d.orthogonalise(exec, w);
    }
    Ok(rz)
}

/// Iteration `it` along `ω`: `u += α ω`, `g −= α Kω` (`kw` receives `Kω`).
///
/// # Errors
/// [`SolveError::Breakdown`] when `(ω, Kω) ≤ 0`.
fn step(
    exec: &Exec,
    op: &dyn LinOp,
    u: &mut [f64],
    r: &mut [f64],
    w: &[f64],
    kw: &mut [f64],
    rz: f64,
    it: usize,
    hooks: &mut Hooks<'_>,
) -> Result<(), SolveError> {
    op.apply_exec(w, kw, exec);
    let wkw = exec.dot(w, kw);
    if !positive(wkw) {
        return Err(SolveError::Breakdown {
            iteration: it,
            curvature: wkw,
        });
    }
    let reortho = hooks.reortho.is_some();
    let alpha = if reortho { exec.dot(r, w) } else { rz } / wkw;
    exec.axpy(alpha, w, u);
    exec.axpy(-alpha, kw, r);
    if let Some(d) = hooks.reortho.as_mut() {
        d.push(w, kw, wkw);
    }
    if let Some(l) = hooks.lanczos.as_mut() {
        l.alpha.push(alpha);
    }
    Ok(())
}

/// After iteration `it`: `z = M⁻¹ g` (corrected) and the next direction `ω`, by the β
/// recurrence or by re-orthogonalisation; `rz` is the previous `(g, M⁻¹g)`.
///
/// # Errors
/// [`SolveError::Breakdown`] when `(g, M⁻¹g) ≤ 0` without re-orthogonalisation.
fn next_direction(
    exec: &Exec,
    m: &dyn Precond,
    u: &[f64],
    r: &[f64],
    z: &mut [f64],
    w: &mut [f64],
    rz: f64,
    it: usize,
    hooks: &mut Hooks<'_>,
) -> Result<Next, SolveError> {
    m.apply(r, z);
    let rz_new = exec.dot(r, z);
    if let Some(stop) = hooks.early_stop.as_mut()
        && stop(it, u, rz_new)
    {
        return Ok(Next::Accepted);
    }
    if let Some(c) = hooks.correction.as_mut() {
        c.correct(exec, r, z);
    }
    if let Some(d) = hooks.reortho.as_ref() {
        w.copy_from_slice(z);
        d.orthogonalise(exec, w);
    } else {
        if !positive(rz_new) {
            return Err(SolveError::Breakdown {
                iteration: it,
                curvature: rz_new,
            });
        }
        let beta = rz_new / rz;
        if let Some(l) = hooks.lanczos.as_mut() {
            l.beta.push(beta);
            l.push_v(z, rz_new);
        }
        exec.xpby(z, beta, w);
    }
    Ok(Next::Continue(rz_new))
}

/// `‖f − K u‖ / ‖f‖` (0 when `f = 0` and `K u = 0`), using `t` as scratch.
pub(crate) fn true_rel_residual(
    exec: &Exec,
    op: &dyn LinOp,
    f: &[f64],
    u: &[f64],
    t: &mut [f64],
) -> f64 {
    op.apply_exec(u, t, exec);
    rel_residual_of_product(exec, f, t)
}

/// `‖f − t‖ / ‖f‖` for `t = K u`, leaving `f − t` in `t`.
pub(crate) fn rel_residual_of_product(exec: &Exec, f: &[f64], t: &mut [f64]) -> f64 {
    for (ti, fi) in t.iter_mut().zip(f) {
        *ti = fi - *ti;
    }
    let nr = exec.norm(t);
    let nf = exec.norm(f);
    if nf > 0.0 { nr / nf } else { nr }
}

/// Parameters of [`pcg`]. Every field is public; start from [`PcgParams::default`].
#[derive(Debug, Clone, PartialEq)]
pub struct PcgParams {
    /// Stopping tolerance on the Euclidean residual norm, relative to the reference of
    /// `stop`. Default `1e-8` (the paper's).
    pub tol: f64,
    /// Iteration limit. Default `10_000`.
    pub max_iter: usize,
    /// Reference of the stopping test. Default [`StopRule::RelativeToInitialResidual`].
    pub stop: StopRule,
    /// Start from the `u` given to [`pcg`] instead of zero. Default `false`.
    pub use_initial_guess: bool,
    /// Worker threads of the vector kernels and of [`LinOp::apply_exec`]; results are
    /// bitwise the same for every count. Default `1`.
    pub threads: usize,
}

impl Default for PcgParams {
    fn default() -> Self {
        Self {
            tol: 1e-8,
            max_iter: 10_000,
            stop: StopRule::RelativeToInitialResidual,
            use_initial_guess: false,
            threads: 1,
        }
    }
}

impl PcgParams {
    /// Checks the ranges: `0 < tol < 1`, `max_iter ≥ 1`, `threads ≥ 1` (NaN never passes).
    ///
    /// ```
    /// use krylov_recycle::PcgParams;
    /// assert!(PcgParams::default().validate().is_ok());
    /// let e = PcgParams { tol: f64::NAN, ..PcgParams::default() }.validate().unwrap_err();
    /// assert_eq!(e.name(), "tol");
    /// ```
    ///
    /// # Errors
    /// [`ParamError`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        real(
            "tol",
            self.tol,
            "0 < tol < 1",
            self.tol > 0.0 && self.tol < 1.0,
        )?;
        count(
            "max_iter",
            self.max_iter,
            "max_iter >= 1",
            self.max_iter >= 1,
        )?;
        count("threads", self.threads, "threads >= 1", self.threads >= 1)
    }
}

impl From<&Params> for PcgParams {
    /// The fields of the sequence solver's parameters that PCG uses.
    fn from(p: &Params) -> Self {
        Self {
            tol: p.tol,
            max_iter: p.max_iter,
            stop: p.stop,
            use_initial_guess: p.use_initial_guess,
            threads: p.threads,
        }
    }
}

/// Preconditioned CG (Algorithm 1) on any operator and preconditioner.
///
/// # Errors
/// [`SolveError::InvalidParameter`] ([`PcgParams::validate`]),
/// [`SolveError::DimensionMismatch`], [`SolveError::NonFinite`] (in `f` or `u`),
/// [`SolveError::Breakdown`] when `(ω, Kω) ≤ 0`, [`SolveError::NoConvergence`] with the
/// last iterate.
///
/// ```
/// use krylov_recycle::{pcg::{pcg, CgWorkspace, PcgParams}, CsrMatrix, IdentityPrecond};
/// let a = CsrMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 1.0), (1, 0, 1.0), (1, 1, 3.0)]);
/// let (f, mut u) = (vec![1.0, 2.0], vec![0.0; 2]);
/// let info = pcg(&a, &IdentityPrecond, &f, &mut u, &PcgParams::default(), &mut CgWorkspace::new(2)).unwrap();
/// assert!(info.rel_residual < 1e-12 && info.iterations <= 2);
/// ```
pub fn pcg(
    op: &dyn LinOp,
    m: &dyn Precond,
    f: &[f64],
    u: &mut [f64],
    params: &PcgParams,
    ws: &mut CgWorkspace,
) -> Result<SolveInfo, SolveError> {
    params.validate()?;
    let n = op.nrows();
    check_vec("f", f, n)?;
    if u.len() != n {
        return Err(SolveError::DimensionMismatch {
            what: "u",
            expected: n,
            got: u.len(),
        });
    }
    if params.use_initial_guess {
        check_vec("u", u, n)?;
    } else {
        u.fill(0.0);
    }
    let exec = Exec::new(params.threads);
    ws.resize(n);
    let g0 = if params.use_initial_guess && params.stop == StopRule::RelativeToInitialResidual {
        let r = true_rel_residual(&exec, op, f, u, &mut ws.t);
        r * exec.norm(f)
    } else {
        exec.norm(f)
    };
    let mut info = SolveInfo::default();
    let res = cg_core(
        &exec,
        op,
        m,
        f,
        u,
        ws,
        params.tol * g0,
        params.max_iter,
        Hooks::default(),
        &mut info,
    );
    info.rel_residual = true_rel_residual(&exec, op, f, u, &mut ws.t);
    finish(res, info, u)
}

/// [`Strategy::Pcg`](crate::Strategy::Pcg) in a sequence: Algorithm 1 for every system,
/// recycling only the preconditioner. The Lanczos coefficients of the first system (no
/// vectors) give `λ_min(M⁻¹K⁰)` for the certified early stop, and those of the first
/// system after a new preconditioner give it for the new `M`.
#[derive(Debug, Default)]
pub(crate) struct PcgStrategy {
    lanczos: Lanczos,
}

impl SequenceStrategy for PcgStrategy {
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let estimate = cx.solved == 0 || cx.lambda_min.is_none();
        if estimate {
            let max_iter = cx.params.max_iter;
            self.lanczos.clear(sys.k.nrows);
            self.lanczos.v_limit = Some(0);
            self.lanczos.alpha.reserve(max_iter.min(1 << 16));
            self.lanczos.beta.reserve(max_iter.min(1 << 16));
        }
        let hooks = Hooks {
            lanczos: estimate.then_some(&mut self.lanczos),
            ..Default::default()
        };
        let r = cx.cg(sys, u, hooks, true, info);
        if r.is_ok() && estimate {
            let lz = &self.lanczos;
            cx.lambda_min = ritz_values(&lz.alpha, &lz.beta, lz.alpha.len())
                .last()
                .copied();
        }
        r
    }
}

/// `t = f − K u`.
pub(crate) fn residual(exec: &Exec, k: &CsrMatrix, f: &[f64], u: &[f64], t: &mut [f64]) {
    exec.spmv(k, u, t);
    for (ti, fi) in t.iter_mut().zip(f) {
        *ti = fi - *ti;
    }
}

/// Fills the partial solution and true residual into `NoConvergence`.
pub(crate) fn finish(
    res: Result<(), SolveError>,
    info: SolveInfo,
    u: &[f64],
) -> Result<SolveInfo, SolveError> {
    match res {
        Ok(()) => Ok(info),
        Err(SolveError::NoConvergence { iterations, .. }) => Err(SolveError::NoConvergence {
            iterations,
            rel_residual: info.rel_residual,
            solution: u.to_vec(),
        }),
        Err(e) => Err(e),
    }
}

/// Checks that `k` is a well-formed, finite `n × n` matrix, in one pass over its rows
/// on `exec`'s threads.
pub(crate) fn validate_matrix(exec: &Exec, k: &CsrMatrix, n: usize) -> Result<(), SolveError> {
    validate_shape(k, n)?;
    crate::strategy::fault_error(k, exec.scan_rows(k))
}

/// The checks of [`validate_matrix`] that do not read the rows: `n × n` and the CSR
/// header ([`CsrMatrix::validate_header`]).
pub(crate) fn validate_shape(k: &CsrMatrix, n: usize) -> Result<(), SolveError> {
    for (what, got) in [("K rows", k.nrows), ("K columns", k.ncols)] {
        if got != n {
            return Err(SolveError::DimensionMismatch {
                what,
                expected: n,
                got,
            });
        }
    }
    k.validate_header().map_err(SolveError::InvalidMatrix)
}

/// Checks length and finiteness of a vector.
pub(crate) fn check_vec(what: &'static str, v: &[f64], n: usize) -> Result<(), SolveError> {
    if v.len() != n {
        return Err(SolveError::DimensionMismatch {
            what,
            expected: n,
            got: v.len(),
        });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(SolveError::NonFinite { what, index });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults of `pcg` are those of the sequence solver, so that a system solved
    /// alone stops where it would inside a sequence.
    #[test]
    fn pcg_defaults_are_the_sequence_defaults() {
        assert_eq!(PcgParams::default(), PcgParams::from(&Params::default()));
    }
}
