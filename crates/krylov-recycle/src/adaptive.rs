//! [`Strategy::SrksAdaptive`]: explicit SRKS that keeps
//! recycling along the sequence, which the paper did not try (end of §3.2: the recycled
//! space is that of the first system only).
//!
//! Three rules, each driven by the iteration counts (parameters in
//! [`AdaptiveParams`]):
//!
//! 1. **Ritz refresh.** When a deflated system needs more than `grow × b` iterations, `b`
//!    the fewest of a deflated system since the last refresh (or every `every` systems),
//!    a refresh is *planned*: the next solve records its Lanczos vectors (in a buffer
//!    reserved before the loop, so nothing is allocated while iterating), Algorithm 3
//!    selects up to `per_refresh` Ritz vectors of that run (threshold `refresh_delta`),
//!    and they are appended to `C`. The deflated run lives in the K-orthogonal complement
//!    of `C` (`CᵀK z = 0` for every `z = P M⁻¹ g`), so its Ritz vectors are the slow
//!    modes the old space misses — in fracture, the near-mechanisms opened by the broken
//!    bonds — and `CᵀKC` stays block diagonal up to rounding. Only the new rows of `CᵀK`
//!    (one SpMV each) and of `CᵀKC` are computed; the explicit updates then carry the whole
//!    space. Appending stops at `max_total` vectors.
//! 2. **Fischer initial guess.** A K-orthonormal basis `X` of the last `m` solutions is
//!    kept with `XᵀK` and `XᵀKX`, updated from the explicit changes like `CᵀK`; each solve
//!    starts from the Galerkin projection `u₀ = X (XᵀKX)⁻¹ Xᵀ f` (from the caller's start
//!    when `use_initial_guess`), then the SRKS coarse correction on `C`. After each solve
//!    the solution is K-orthogonalised against `X` and appended (one SpMV); when `X` is
//!    full it restarts from the latest solution (Fischer's restart). Consecutive systems
//!    of a fracture sequence differ by one bond, so the projection already removes most of
//!    the error.
//! 3. **IC refresh.** IC(ξ) is rebuilt on the next system when a system needs more than
//!    `ic_grow` times the iterations of the first system solved with the current factor.
//!
//! # Why these rules
//! The Ritz refresh and the IC rebuild each address one way the recycled state ages along
//! a crack run: new slow modes appear where the crack opens (the Ritz rule), and the
//! IC(ξ) factor of `K⁰` drifts away from `K^k` (the IC rule). The tests
//! (`tests/adaptive.rs`) check each rule's contract on a growing crack against a direct
//! solve.
//!
//! Why the Fischer space does not help on fracture sequences: projecting the previous
//! solutions leaves a relative energy error of 5–18 % (the crack redistributes the load),
//! and the projection,
//! energy-optimal, *raises* the residual (median `|g₀| = 3.7·|f|`); the stop test is on
//! `|g|`, so the decade gained in energy is mostly lost. It stays available
//! (`AdaptiveParams::fischer`) for sequences with slowly varying solutions.
//!
//! # Commentary
//! - Each recycled vector costs `4n` flops per iteration (`CᵀK z`, then `C s`), about
//!   the price of one SpMV of the lattice per 10 vectors: hence the cap `max_total`.
//! - The refresh is planned one system ahead rather than recording every run: the vectors
//!   cost `p·n` floats and a scaled copy per iteration, paid only when they will be used.
//!   The slow modes that triggered the plan are still present in the next system, which
//!   differs by one change.
//! - The stopping reference is unchanged ([`StopRule`](crate::StopRule)): it is taken
//!   before the Fischer and coarse corrections, so they shorten the run rather than
//!   tighten the test.
//!
//! # References
//! - P. F. Fischer, "Projection techniques for iterative solution of Ax = b with
//!   successive right-hand sides", Comput. Methods Appl. Mech. Engrg. 163 (1998) 193–204,
//!   doi:10.1016/S0045-7825(98)00012-7 (the K-orthonormal solution space and its
//!   restart).
//! - Y. Saad, M. Yeung, J. Erhel, F. Guyomarc'h, SIAM J. Sci. Comput. 21 (2000) (the
//!   deflated CG whose Lanczos data are used).
//! - Gavoille, Delaplace, Rey, EJCM 18 (2009), Algorithm 3 and §3.2–3.3.

use std::time::Instant;

#[cfg(doc)]
use crate::Strategy;
use crate::error::SolveError;
use crate::kernels::Exec;
use crate::params::{AdaptiveParams, SolveInfo};
use crate::pcg::{Lanczos, residual};
use crate::ritz::select_ritz;
use crate::srks::{Projector, SrksStrategy, deflated_cg, ritz_rows};
use crate::strategy::{Context, Recycled, SequenceStrategy, System};
use cholesky_updown::{CsrMatrix, SymBlock};

/// Between-system state of the adaptive rules.
#[derive(Debug, Clone, Default)]
pub(crate) struct AdaptiveState {
    /// The Fischer space `X` (as a projector: `coarse` is the Galerkin projection).
    fischer: Option<Projector>,
    /// Record the Lanczos vectors of the next deflated solve and refresh from them.
    pub plan_refresh: bool,
    /// Fewest iterations of a deflated system since the last refresh.
    best: Option<usize>,
    /// Deflated systems since the last refresh.
    since_refresh: usize,
    /// Iterations of the first system solved with the current IC factor.
    ic_baseline: Option<usize>,
    /// Size of the first system's selection.
    pub r1: usize,
    /// Refreshes done.
    pub refreshes: usize,
}

impl AdaptiveState {
    /// The cap on the recycled space.
    fn max_total(&self, p: &AdaptiveParams) -> usize {
        p.max_total
            .unwrap_or_else(|| (2 * self.r1).max(self.r1 + 32))
    }

    /// Vectors to reserve for the planned recording: generous, from the last count.
    pub fn record_limit(&self, last_iterations: usize, max_iter: usize) -> usize {
        (2 * last_iterations + 16).min(max_iter + 1)
    }

    /// Brings `X` to the current `K` (explicit update, else recomputation) and adds its
    /// Galerkin correction to `u`; `t` is scratch of length `n`.
    pub fn initial_guess(
        &mut self,
        exec: &Exec,
        k: &CsrMatrix,
        change: Option<&[SymBlock]>,
        f: &[f64],
        u: &mut [f64],
        t: &mut [f64],
        info: &mut SolveInfo,
    ) {
        let Some(x) = self.fischer.as_mut() else {
            return;
        };
        let updated = match change {
            Some(ch) if x.valid => x.update(ch),
            _ => false,
        };
        if !updated {
            x.recompute(exec, k);
        }
        if !x.factor() {
            x.recompute(exec, k);
            if !x.factor() {
                self.fischer = None;
                return;
            }
        }
        residual(exec, k, f, u, t);
        x.coarse(exec, t, u);
        info.initial_space = x.r;
    }

    /// Appends the solution `u` of `K u = f` to `X` (K-orthonormalised), restarting from
    /// `u` alone when `X` holds `m` vectors. `t` is scratch of length `n`.
    pub fn push_solution(&mut self, exec: &Exec, k: &CsrMatrix, u: &[f64], m: usize) {
        let n = u.len();
        if m == 0 || n == 0 {
            self.fischer = None;
            return;
        }
        let restart = self
            .fischer
            .as_ref()
            .is_none_or(|x| x.r >= m || !x.usable || !x.valid);
        let mut xrow = u.to_vec();
        let mut kx = vec![0.0; n];
        exec.spmv(k, &xrow, &mut kx);
        let ukx = exec.dot(&xrow, &kx);
        if !(ukx.is_finite() && ukx > 0.0) {
            self.fischer = None;
            return;
        }
        if !restart {
            let x = self.fischer.as_mut().expect("checked");
            // x ← u − X (XᵀKX)⁻¹ XᵀK u, twice (classical Gram–Schmidt with one
            // re-orthogonalisation: consecutive solutions are nearly parallel).
            for _ in 0..2 {
                let mut s = vec![0.0; x.r];
                exec.rows_dot(&x.ck, &xrow, &mut s);
                x.solve_gram(&mut s);
                exec.rows_sub(&x.c, &s, &mut xrow);
                exec.rows_sub(&x.ck, &s, &mut kx);
            }
        }
        let xkx = exec.dot(&xrow, &kx);
        // A solution already in span X adds nothing (relative energy below 1e-20).
        if !(xkx.is_finite() && xkx > 1e-20 * ukx) {
            return;
        }
        let sc = 1.0 / xkx.sqrt();
        for v in xrow.iter_mut().chain(kx.iter_mut()) {
            *v *= sc;
        }
        if restart {
            let mut x = Projector::from_rows(n, xrow, vec![1.0]);
            x.ck.copy_from_slice(&kx);
            x.ckc[0] = exec.dot(&x.c, &x.ck);
            x.valid = true;
            x.factor();
            self.fischer = Some(x);
        } else {
            let x = self.fischer.as_mut().expect("checked");
            x.append(exec, &xrow, &kx, &[1.0]);
            x.factor();
        }
    }

    /// After a successful deflated solve: performs a planned refresh from the recorded
    /// Lanczos data and plans the next one. Returns the number of vectors appended.
    pub fn after_deflated(
        &mut self,
        exec: &Exec,
        k: &CsrMatrix,
        proj: &mut Projector,
        lz: &mut Lanczos,
        iterations: usize,
        p: &AdaptiveParams,
    ) -> usize {
        let mut added = 0;
        if self.plan_refresh {
            self.plan_refresh = false;
            let pv = lz.recorded().min(lz.alpha.len());
            let room = self.max_total(p).saturating_sub(proj.r).min(p.per_refresh);
            if pv >= 2 && room > 0 && proj.valid {
                let beta = &lz.beta[..pv - 1];
                let sel = select_ritz(&lz.alpha[..pv], beta, p.refresh_delta, Some(room));
                let mut rows = ritz_rows(lz, &sel);
                proj.admit(&mut rows);
                let a = sel.values.len();
                let n = proj.n;
                let mut krows = vec![0.0; a * n];
                for j in 0..a {
                    exec.spmv(k, &rows[j * n..(j + 1) * n], &mut krows[j * n..(j + 1) * n]);
                }
                proj.append(exec, &rows, &krows, &sel.values);
                added = a;
            }
            // The vectors (p × n) are not kept.
            *lz = Lanczos::default();
            self.refreshes += 1;
            self.best = None;
            self.since_refresh = 0;
            return added;
        }
        self.since_refresh += 1;
        let room = self.max_total(p) > proj.r;
        if let Some(b) = self.best
            && (iterations as f64) > p.grow * b as f64
            && room
        {
            self.plan_refresh = true;
        }
        if p.every.is_some_and(|e| self.since_refresh >= e.max(1)) && room {
            self.plan_refresh = true;
        }
        self.best = Some(self.best.map_or(iterations, |b| b.min(iterations)));
        added
    }

    /// After any successful solve: the IC rule. Returns true when IC(ξ) should be rebuilt
    /// for the next system.
    pub fn ic_rule(&mut self, iterations: usize, rebuilt_now: bool, p: &AdaptiveParams) -> bool {
        if rebuilt_now || self.ic_baseline.is_none() {
            self.ic_baseline = Some(iterations.max(1));
            return false;
        }
        let b = self.ic_baseline.expect("set above");
        if p.ic_grow.is_some_and(|g| iterations as f64 > g * b as f64) {
            self.ic_baseline = None;
            return true;
        }
        false
    }
}

/// [`Strategy::SrksAdaptive`] in a sequence: [`SrksStrategy`] with explicit updates, plus
/// the rules of this module between systems.
#[derive(Debug)]
pub(crate) struct AdaptiveStrategy {
    srks: SrksStrategy,
    adapt: AdaptiveState,
    /// Iterations of the last successful solve (sizes the next recording).
    last_iterations: usize,
}

impl Default for AdaptiveStrategy {
    fn default() -> Self {
        Self {
            srks: SrksStrategy::new(true),
            adapt: AdaptiveState::default(),
            last_iterations: 0,
        }
    }
}

impl AdaptiveStrategy {
    /// A system after the first: the Fischer initial guess, Algorithm 2 (recording the
    /// Lanczos data when a refresh is planned), then the refresh rules.
    fn deflated(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let proj = self.srks.projector.as_mut().expect("checked by the caller");
        let t = Instant::now();
        proj.prepare(cx.exec, sys, true, cx.params.srks_refresh_every, info);
        let (k, f) = (sys.k, sys.f);
        self.adapt
            .initial_guess(cx.exec, k, sys.change, f, u, &mut cx.ws.t, info);
        let record = self.adapt.plan_refresh;
        let lanczos = &mut self.srks.lanczos;
        if record {
            // Reserved here so that recording allocates nothing in the loop.
            let max_iter = cx.params.max_iter;
            let limit = self.adapt.record_limit(self.last_iterations, max_iter);
            let n = k.nrows;
            lanczos.clear(n);
            lanczos.v_limit = Some(limit);
            lanczos.v.reserve(limit * n);
            lanczos.alpha.reserve(max_iter.min(4 * limit));
            lanczos.beta.reserve(max_iter.min(4 * limit));
        }
        let r = deflated_cg(cx, proj, sys, u, record.then_some(&mut *lanczos), t, info);
        if r.is_ok() {
            let t = Instant::now();
            info.ritz_added = self.adapt.after_deflated(
                cx.exec,
                k,
                proj,
                lanczos,
                info.iterations,
                &cx.params.adaptive,
            );
            info.setup_s += t.elapsed().as_secs_f64();
        }
        r
    }
}

impl SequenceStrategy for AdaptiveStrategy {
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        let r = if self.srks.projector.is_some() {
            self.deflated(cx, sys, u, info)
        } else {
            let r = self.srks.first_system(cx, sys, u, info);
            if let Some(proj) = self.srks.projector.as_ref() {
                self.adapt.r1 = proj.r;
            }
            r
        };
        if r.is_ok() {
            self.last_iterations = info.iterations;
            let t = Instant::now();
            let ap = &cx.params.adaptive;
            self.adapt.push_solution(cx.exec, sys.k, u, ap.fischer);
            if self.adapt.ic_rule(info.iterations, cx.precond_built, ap) {
                cx.rebuild_precond = true;
            }
            info.setup_s += t.elapsed().as_secs_f64();
        }
        r
    }

    fn missed_change(&mut self) {
        self.srks.missed_change();
    }

    fn recycled(&self) -> Recycled<'_> {
        self.srks.recycled_space(self.adapt.refreshes)
    }
}
