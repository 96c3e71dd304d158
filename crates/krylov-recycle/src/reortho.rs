//! Storage of the search directions for full re-orthogonalisation (end of §3.1 of the
//! paper) and for GIRKS.
//!
//! Each stored direction keeps `ω_j`, `Kω_j` and `(Kω_j, ω_j)`; a new direction is made
//! `K`-conjugate to all of them. Memory is `2·i·n` floats after `i` iterations and the
//! cost of iteration `i` grows by `2i` dot/axpy pairs, which is why the paper prefers
//! plain PCG when the recurrence keeps its conjugacy.
//!
//! # References
//! - Y. Saad, *Iterative Methods for Sparse Linear Systems*, 2nd ed., SIAM 2003, §6.3
//!   (Gram–Schmidt variants).
//! - C. Rey, F. Risler (1998); F. Risler, C. Rey (2000), see [`crate::girks`].

use crate::error::SolveError;
use crate::kernels::Exec;
use crate::params::SolveInfo;
use crate::pcg::Hooks;
use crate::strategy::{Context, SequenceStrategy, System};

/// Stored search directions ω_j, Kω_j and `(Kω_j, ω_j)`, row-major (each vector
/// contiguous), for full re-orthogonalisation and GIRKS.
#[derive(Debug, Clone, Default)]
pub(crate) struct DirStore {
    pub n: usize,
    pub w: Vec<f64>,
    pub kw: Vec<f64>,
    pub wkw: Vec<f64>,
}

impl DirStore {
    pub fn clear(&mut self, n: usize) {
        self.n = n;
        self.w.clear();
        self.kw.clear();
        self.wkw.clear();
    }
    pub fn len(&self) -> usize {
        self.wkw.len()
    }
    pub fn push(&mut self, w: &[f64], kw: &[f64], wkw: f64) {
        self.w.extend_from_slice(w);
        self.kw.extend_from_slice(kw);
        self.wkw.push(wkw);
    }
    pub fn truncate(&mut self, m: usize) {
        if m < self.len() {
            self.w.truncate(m * self.n);
            self.kw.truncate(m * self.n);
            self.wkw.truncate(m);
        }
    }
    /// `w ← w − Σ_j (w, Kω_j)/(Kω_j, ω_j) ω_j`, modified Gram–Schmidt order.
    pub(crate) fn orthogonalise(&self, exec: &Exec, w: &mut [f64]) {
        let n = self.n;
        for j in 0..self.len() {
            let kwj = &self.kw[j * n..(j + 1) * n];
            let g = exec.dot(w, kwj) / self.wkw[j];
            exec.axpy(-g, &self.w[j * n..(j + 1) * n], w);
        }
    }
}

/// [`Strategy::PcgReortho`](crate::Strategy::PcgReortho) in a sequence: Algorithm 1 with
/// every direction made `K`-conjugate to all the earlier ones of the same system.
/// Nothing but the preconditioner is recycled; the store is reused for its memory.
#[derive(Debug, Default)]
pub(crate) struct ReorthoStrategy {
    dirs: DirStore,
}

impl SequenceStrategy for ReorthoStrategy {
    fn solve(
        &mut self,
        cx: &mut Context<'_>,
        sys: &System<'_>,
        u: &mut [f64],
        info: &mut SolveInfo,
    ) -> Result<(), SolveError> {
        self.dirs.clear(sys.k.nrows);
        let hooks = Hooks {
            reortho: Some(&mut self.dirs),
            ..Default::default()
        };
        cx.cg(sys, u, hooks, false, info)
    }
}
