//! The preconditioner of the interface problem: block Jacobi on `K⁰_ΓΓ`, one block per
//! group of interface dofs with identical rows (the 3 or 6 dofs of a particle), which
//! scales translations against rotations within each particle.

use super::exchange::Exchange;
use crate::error::SolveError;
use crate::op::Precond;
use crate::srks::{dense_cholesky, dense_cholesky_solve};
use cholesky_updown::CsrMatrix;

/// Block-diagonal `M = blockdiag(K_ΓΓ)`, factored; held whole by every rank.
#[derive(Debug, Clone)]
pub(super) struct BlockJacobi {
    /// Interface index where each block starts, and the end.
    start: Vec<usize>,
    /// Offset of each block's factor in `chol`.
    offset: Vec<usize>,
    /// Cholesky factors of the blocks, row-major.
    chol: Vec<f64>,
}

impl BlockJacobi {
    /// From the held rows `kgg` (row `r` is interface entry `owned[r]`), with `group`
    /// the group of every interface entry; the blocks are runs of equal groups.
    ///
    /// # Errors
    /// [`SolveError::NotPositiveDefinite`] (first interface entry of the block) when a
    /// block is not positive definite.
    pub fn new(
        kgg: &CsrMatrix,
        owned: &[u32],
        group: &[u32],
        exchange: &dyn Exchange,
    ) -> Result<Self, SolveError> {
        let n = group.len();
        let mut start = vec![0];
        for g in 1..n {
            if group[g] != group[g - 1] {
                start.push(g);
            }
        }
        start.push(n);
        let blocks = start.len() - 1;
        let mut block_of = vec![0usize; n];
        let mut offset = Vec::with_capacity(blocks + 1);
        let mut total = 0;
        for b in 0..blocks {
            block_of[start[b]..start[b + 1]].fill(b);
            offset.push(total);
            let m = start[b + 1] - start[b];
            total += m * m;
        }
        offset.push(total);
        let mut chol = vec![0.0; total];
        for (r, &g) in owned.iter().enumerate() {
            let g = g as usize;
            let b = block_of[g];
            let (s, m) = (start[b], start[b + 1] - start[b]);
            let (cols, vals) = kgg.row(r);
            for (&j, &v) in cols.iter().zip(vals) {
                let j = j as usize;
                if j >= s && j < s + m {
                    chol[offset[b] + (g - s) * m + (j - s)] = v;
                }
            }
        }
        exchange.sum(&mut chol);
        for b in 0..blocks {
            let m = start[b + 1] - start[b];
            if !dense_cholesky(&mut chol[offset[b]..offset[b + 1]], m) {
                return Err(SolveError::NotPositiveDefinite { pivot: start[b] });
            }
        }
        Ok(Self {
            start,
            offset,
            chol,
        })
    }
}

impl Precond for BlockJacobi {
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r);
        for b in 0..self.start.len() - 1 {
            let (s, e) = (self.start[b], self.start[b + 1]);
            dense_cholesky_solve(
                &self.chol[self.offset[b]..self.offset[b + 1]],
                e - s,
                &mut z[s..e],
            );
        }
    }
}
