//! What the deferral examples share: the problem named on the command line, its updated
//! nested-dissection factor, the factor's column elimination tree, and the break of the
//! weakest bond (refused when it would cut a fragment loose, which `crack run` pins).
#![allow(dead_code)] // each example reads part of it

use crack_driver::config::RunConfig;
use crack_driver::model::Problem;
use krylov_recycle::cholesky_updown::{
    CsrMatrix, UpdatableCholesky, UpdownError, UpdownParams, ordering::FillOrdering,
};

/// The built-in problem `name`, scaled to `cells` (`"20,20,20"`) when given.
pub fn problem(name: &str, cells: Option<&String>) -> Result<Problem, Box<dyn std::error::Error>> {
    let mut config = RunConfig::builtin(name)?;
    if let Some(cells) = cells {
        let cells = cells
            .split(',')
            .map(str::parse)
            .collect::<Result<Vec<u32>, _>>()?;
        config.scale_cells(&cells)?;
    }
    Ok(Problem::build(&config)?)
}

/// The nested-dissection factor of `k` on two threads, rolling back a refused downdate.
pub fn nested_factor(k: &CsrMatrix) -> Result<UpdatableCholesky, UpdownError> {
    let params = UpdownParams {
        ordering: FillOrdering::NestedDissection,
        rollback: true,
        threads: 2,
        ..UpdownParams::default()
    };
    UpdatableCholesky::with_params(k, params)
}

/// Breaks bond `b` in `intact` and the factor; a downdate refused for a fragment keeps
/// the bond (pushed on `kept`). Returns whether it broke.
pub fn break_or_keep(
    chol: &mut UpdatableCholesky,
    p: &Problem,
    intact: &mut [bool],
    kept: &mut Vec<usize>,
    b: usize,
) -> bool {
    intact[b] = false;
    if chol.update(&p.removal(b)).is_err() {
        intact[b] = true;
        kept.push(b);
        return false;
    }
    true
}

/// The column elimination tree of a factor: parent, children, pattern and entries per
/// column.
pub struct Tree {
    pub parent: Vec<usize>,
    pub children: Vec<Vec<usize>>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// nnz(L).
    pub total: usize,
}

impl Tree {
    /// L is copied out column by column: large 3D problems need twice the factor's memory.
    pub fn of(chol: &UpdatableCholesky) -> Self {
        let (col_ptr, row_idx, _) = chol.factor_csc();
        let n = col_ptr.len() - 1;
        // Rows are sorted with the diagonal first: the next row is the parent.
        let parent: Vec<usize> = (0..n)
            .map(|j| {
                if col_ptr[j + 1] - col_ptr[j] > 1 {
                    row_idx[col_ptr[j] + 1]
                } else {
                    usize::MAX
                }
            })
            .collect();
        let mut children = vec![Vec::new(); n];
        for (j, &p) in parent.iter().enumerate() {
            if p != usize::MAX {
                children[p].push(j);
            }
        }
        Self {
            parent,
            children,
            total: row_idx.len(),
            col_ptr,
            row_idx,
        }
    }

    pub fn entries(&self, j: usize) -> usize {
        self.col_ptr[j + 1] - self.col_ptr[j]
    }

    /// Rows of column `j` below the diagonal (the boundary of the subtree rooted at `j`).
    pub fn pattern(&self, j: usize) -> &[usize] {
        &self.row_idx[self.col_ptr[j] + 1..self.col_ptr[j + 1]]
    }
}
