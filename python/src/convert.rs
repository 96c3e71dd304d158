//! From the arrays of a `scipy.sparse` CSR matrix to the library's types: the matrix
//! ([`CsrMatrix`], which owns its arrays, so they are copied once, with `u32` column
//! indices) and a symmetric change ([`SymBlock`]s).
//!
//! A change `dK` is cut into the connected components of its graph. A component of at
//! most [`DENSE_MAX`] dofs whose every pair is in the pattern of `K` becomes one dense
//! block (an element's matrix, the typical change, is one); any other component is cut
//! into one block per stored entry of its upper triangle, which fits any pattern that
//! holds the entries of `dK` and the diagonal.

use krylov_recycle::{CsrMatrix, MatrixError, SolveError, SymBlock};
use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Largest component of a change kept as one dense block.
pub const DENSE_MAX: usize = 32;

/// Relative tolerance of the symmetry checks of `K` and `dK`
/// ([`CsrMatrix::is_symmetric`]).
pub const SYMMETRY_TOL: f64 = 1e-12;

/// The index arrays of a scipy matrix: `int32` or `int64`.
#[derive(FromPyObject)]
pub enum Indices<'py> {
    I32(PyReadonlyArray1<'py, i32>),
    I64(PyReadonlyArray1<'py, i64>),
}

impl Indices<'_> {
    /// The values as `T`, or a `ValueError` naming `what` for a negative or too large one.
    fn to_vec<T: TryFrom<i64>>(&self, what: &str) -> PyResult<Vec<T>> {
        let bad = |v: i64| PyValueError::new_err(format!("{what} holds {v}, out of range"));
        let convert = |v: i64| T::try_from(v).map_err(|_| bad(v));
        match self {
            Indices::I32(a) => a.as_array().iter().map(|&v| convert(v.into())).collect(),
            Indices::I64(a) => a.as_array().iter().map(|&v| convert(v)).collect(),
        }
    }
}

/// `name` (`K` or `dK`) from its shape and CSR arrays, checked: square, valid CSR
/// structure, finite values, symmetric.
///
/// # Errors
/// `ValueError` with the library's message ([`MatrixError`], [`SolveError::NonFinite`]),
/// or naming the shape or the asymmetry.
pub fn csr_from_arrays(
    name: &str,
    shape: (usize, usize),
    indptr: &Indices<'_>,
    indices: &Indices<'_>,
    data: &PyReadonlyArray1<'_, f64>,
) -> PyResult<CsrMatrix> {
    let (nrows, ncols) = shape;
    if nrows != ncols {
        return Err(PyValueError::new_err(format!(
            "{name} must be square, got shape ({nrows}, {ncols})"
        )));
    }
    let row_ptr: Vec<usize> = indptr.to_vec(&format!("{name}.indptr"))?;
    let col_idx: Vec<u32> = indices.to_vec(&format!("{name}.indices"))?;
    let values = data.as_array().to_vec();
    let k = CsrMatrix::try_new(nrows, ncols, row_ptr, col_idx, values)
        .map_err(|e| PyValueError::new_err(format!("invalid matrix {name}: {e}")))?;
    if let Some(index) = k.first_non_finite() {
        let e = SolveError::NonFinite { what: "K", index };
        return Err(PyValueError::new_err(e.to_string().replacen(
            " K ",
            &format!(" {name} "),
            1,
        )));
    }
    if !k.is_symmetric(SYMMETRY_TOL) {
        return Err(PyValueError::new_err(format!(
            "{name} is not symmetric (relative tolerance {SYMMETRY_TOL:e})"
        )));
    }
    Ok(k)
}

/// The change `dk` as blocks that [`CsrMatrix::add_sym_block`] accepts on `k`.
///
/// # Errors
/// `ValueError` when `dk` does not have the shape of `k` or holds an entry outside the
/// pattern of `k` (the library's [`MatrixError::NotInPattern`] message).
pub fn change_blocks(k: &CsrMatrix, dk: &CsrMatrix) -> PyResult<Vec<SymBlock>> {
    if dk.nrows != k.nrows {
        return Err(PyValueError::new_err(format!(
            "dK has shape ({}, {}), K has ({}, {})",
            dk.nrows, dk.ncols, k.nrows, k.ncols
        )));
    }
    let mut blocks = Vec::new();
    for dofs in components(dk) {
        let dense = dofs.len() <= DENSE_MAX
            && dofs
                .iter()
                .all(|&a| dofs.iter().all(|&b| k.find(a, b).is_some()));
        if dense {
            blocks.push(dense_block(dk, &dofs));
        } else {
            entry_blocks(dk, &dofs, &mut blocks);
        }
    }
    for b in &blocks {
        for &i in &b.dofs {
            for &j in &b.dofs {
                if k.find(i as usize, j as usize).is_none() {
                    let e = MatrixError::NotInPattern {
                        row: i as usize,
                        col: j as usize,
                    };
                    return Err(PyValueError::new_err(format!("dK: {e} of K")));
                }
            }
        }
    }
    Ok(blocks)
}

/// The dofs of each connected component of the graph of the nonzero entries of `dk`
/// (dofs without one are left out), each sorted.
fn components(dk: &CsrMatrix) -> Vec<Vec<usize>> {
    let n = dk.nrows;
    let mut component = vec![usize::MAX; n];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    let touched = |i: usize| dk.row(i).1.iter().any(|&v| v != 0.0);
    for start in 0..n {
        if component[start] != usize::MAX || !touched(start) {
            continue;
        }
        let mut dofs = vec![start];
        component[start] = out.len();
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (cols, vals) = dk.row(i);
            for (&j, &v) in cols.iter().zip(vals) {
                let j = j as usize;
                if v != 0.0 && component[j] == usize::MAX {
                    component[j] = out.len();
                    dofs.push(j);
                    stack.push(j);
                }
            }
        }
        dofs.sort_unstable();
        out.push(dofs);
    }
    out
}

/// The dense block of `dk` on `dofs` (sorted), symmetric by construction: the upper
/// triangle of `dk` mirrored.
fn dense_block(dk: &CsrMatrix, dofs: &[usize]) -> SymBlock {
    let m = dofs.len();
    let mut block = vec![0.0; m * m];
    for (a, &i) in dofs.iter().enumerate() {
        for (b, &j) in dofs.iter().enumerate().skip(a) {
            let v = dk.get(i, j).unwrap_or(0.0);
            block[a * m + b] = v;
            block[b * m + a] = v;
        }
    }
    SymBlock::new(dofs.iter().map(|&i| i as u32).collect(), block)
}

/// One block per nonzero entry of the upper triangle of `dk` on the rows `dofs`: `[v]`
/// on the diagonal, `[[0, v], [v, 0]]` on `(i, j)` off it.
fn entry_blocks(dk: &CsrMatrix, dofs: &[usize], out: &mut Vec<SymBlock>) {
    for &i in dofs {
        let (cols, vals) = dk.row(i);
        for (&j, &v) in cols.iter().zip(vals) {
            let j = j as usize;
            if v == 0.0 || j < i {
                continue;
            }
            if j == i {
                out.push(SymBlock::new(vec![i as u32], vec![v]));
            } else {
                out.push(SymBlock::new(
                    vec![i as u32, j as u32],
                    vec![0.0, v, v, 0.0],
                ));
            }
        }
    }
}
