//! The preconditioned conjugate gradient (Algorithm 1 of the paper) and the single CG
//! engine every iterative strategy runs on.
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

use crate::error::SolveError;
use crate::kernels::{Exec, positive};
use crate::op::{LinOp, Precond};
use crate::params::{Params, SolveInfo, StopRule};
pub(crate) use crate::reortho::DirStore;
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
    let mut rn = exec.norm(r);
    info.residuals.push(rn);
    if let Some(obs) = hooks.observer.as_mut() {
        obs(0, rn);
    }
    info.iterations = 0;
    if !rn.is_finite() {
        return Err(SolveError::NonFinite {
            what: "residual",
            index: 0,
        });
    }
    if rn <= tol_abs {
        return Ok(());
    }
    let reortho = hooks.reortho.is_some();
    m.apply(r, z);
    // (g, M⁻¹g) before the correction: it equals (g, P M⁻¹g) in exact arithmetic
    // (Cᵀg = 0) but stays positive when rounding lets g drift out of C's K-complement
    // (Saad et al. 2000, Algorithm 3.6).
    let mut rz = exec.dot(r, z);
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
    for it in 0..max_iter {
        op.apply_exec(w, kw, exec);
        let wkw = exec.dot(w, kw);
        if !positive(wkw) {
            return Err(SolveError::Breakdown {
                iteration: it,
                curvature: wkw,
            });
        }
        let alpha = if reortho { exec.dot(r, w) } else { rz } / wkw;
        exec.axpy(alpha, w, u);
        exec.axpy(-alpha, kw, r);
        if let Some(d) = hooks.reortho.as_mut() {
            d.push(w, kw, wkw);
        }
        if let Some(l) = hooks.lanczos.as_mut() {
            l.alpha.push(alpha);
        }
        rn = exec.norm(r);
        info.residuals.push(rn);
        info.iterations = it + 1;
        if let Some(obs) = hooks.observer.as_mut() {
            obs(it + 1, rn);
        }
        if !rn.is_finite() {
            return Err(SolveError::NonFinite {
                what: "residual",
                index: it + 1,
            });
        }
        if rn <= tol_abs {
            return Ok(());
        }
        m.apply(r, z);
        let rz_new = exec.dot(r, z);
        if let Some(stop) = hooks.early_stop.as_mut()
            && stop(it + 1, u, rz_new)
        {
            info.stopped_early = true;
            return Ok(());
        }
        if let Some(c) = hooks.correction.as_mut() {
            c.correct(exec, r, z);
        }
        if reortho {
            w.copy_from_slice(z);
            if let Some(d) = hooks.reortho.as_ref() {
                d.orthogonalise(exec, w);
            }
        } else {
            if !positive(rz_new) {
                return Err(SolveError::Breakdown {
                    iteration: it + 1,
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
        rz = rz_new;
    }
    Err(SolveError::NoConvergence {
        iterations: max_iter,
        rel_residual: f64::NAN,
        solution: Vec::new(),
    })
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
    for (ti, fi) in t.iter_mut().zip(f) {
        *ti = fi - *ti;
    }
    let nr = exec.norm(t);
    let nf = exec.norm(f);
    if nf > 0.0 { nr / nf } else { nr }
}

/// Preconditioned CG (Algorithm 1) on any operator and preconditioner.
///
/// Uses `params.tol`, `max_iter`, `stop`, `use_initial_guess` (otherwise `u` is zeroed)
/// and `threads` (for the vector kernels and [`LinOp::apply_exec`]); the other fields
/// are ignored.
///
/// # Errors
/// [`SolveError::DimensionMismatch`], [`SolveError::NonFinite`] (in `f` or `u`),
/// [`SolveError::Breakdown`] when `(ω, Kω) ≤ 0`, [`SolveError::NoConvergence`] with the
/// last iterate.
///
/// ```
/// use krylov_recycle::{pcg::{pcg, CgWorkspace}, CsrMatrix, IdentityPrecond, Params};
/// let a = CsrMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 1.0), (1, 0, 1.0), (1, 1, 3.0)]);
/// let (f, mut u) = (vec![1.0, 2.0], vec![0.0; 2]);
/// let info = pcg(&a, &IdentityPrecond, &f, &mut u, &Params::default(), &mut CgWorkspace::new(2)).unwrap();
/// assert!(info.rel_residual < 1e-12 && info.iterations <= 2);
/// ```
pub fn pcg(
    op: &dyn LinOp,
    m: &dyn Precond,
    f: &[f64],
    u: &mut [f64],
    params: &Params,
    ws: &mut CgWorkspace,
) -> Result<SolveInfo, SolveError> {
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

/// Checks that `k` is a well-formed, finite `n × n` matrix.
pub(crate) fn validate_matrix(k: &CsrMatrix, n: usize) -> Result<(), SolveError> {
    for (what, got) in [("K rows", k.nrows), ("K columns", k.ncols)] {
        if got != n {
            return Err(SolveError::DimensionMismatch {
                what,
                expected: n,
                got,
            });
        }
    }
    k.validate().map_err(SolveError::InvalidMatrix)?;
    if let Some(index) = k.first_non_finite() {
        return Err(SolveError::NonFinite { what: "K", index });
    }
    Ok(())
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
