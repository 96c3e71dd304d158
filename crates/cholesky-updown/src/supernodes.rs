//! The supernodal structure of the factor: which columns of `L` are stored together as one
//! dense block, which rows those blocks have, and where their values live.
//!
//! A supernode is a run of consecutive columns `b..e` whose patterns below the diagonal
//! block are the same (faer's symbolic analysis finds them and merges small ones,
//! "relaxed" supernodes). Its values are one column-major block of `(e − b + |pattern|) ×
//! (e − b)` entries: the `(e − b) × (e − b)` diagonal block, of which only the lower
//! triangle is part of `L`, above the rows of its pattern.
//!
//! The supernodes of a 3D nested-dissection factor can be thousands of columns wide (a
//! separator plane of PB has ≈ 9 600 dofs), and the upper triangles of their diagonal blocks
//! then hold a sixth of all the stored entries (1.4 of 7.9 GiB on PB) that no solve or
//! update reads. [`Supernodes::split`] therefore cuts every supernode into *panels* of at
//! most [`PANEL_COLS`] columns. A panel `b'..e'` of a supernode `b..e` with pattern `P` is a
//! supernode in its own right with pattern `(e'..e) ∪ P`: the entries of `L` are the same,
//! only the unused upper triangles shrink to at most `PANEL_COLS²/2` entries per panel. The
//! parent of a panel in the supernodal tree is the next panel of the same supernode, the
//! last panel's parent is the original parent, so the tree stays a tree and the pattern
//! stays closed along it (what the up/downdate needs, checked by `sweep::Layout::new`).
//!
//! faer's numeric factorisation only runs on faer's own (unsplit) structure, so the factor
//! is computed on this one by the crate's own left-looking supernodal factorisation.

use faer::sparse::linalg::cholesky::SymbolicCholeskyRaw;
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;

use crate::ordering::{Analysis, AnalysisError};

/// Widest panel, in columns. A multiple of the update sweep's column block (64); wide
/// enough that the numeric factorisation's products between panels stay efficient dense
/// kernels (depth ≥ 128), narrow enough that the unused upper triangles are small
/// (`≤ 8 192` entries per panel).
pub const PANEL_COLS: usize = 128;

/// A supernodal structure: column ranges, patterns and value offsets.
#[derive(Debug, Clone, Default)]
pub struct Supernodes {
    n: usize,
    /// `begin[s]..begin[s + 1]`: the columns of supernode `s`.
    begin: Vec<usize>,
    /// `pattern[pattern_ptr[s]..pattern_ptr[s + 1]]`: the rows below its diagonal block,
    /// increasing.
    pattern_ptr: Vec<usize>,
    pattern: Vec<usize>,
    /// `val_ptr[s]`: offset of its value block; `val_ptr[ns]`: total length.
    val_ptr: Vec<usize>,
    /// `family[s]`: the supernode of faer's analysis that panel `s` was cut from.
    family: Vec<usize>,
}

impl Supernodes {
    /// faer's supernodes, each cut into panels of at most `max_cols` columns (`0`: not
    /// cut).
    pub fn split(sym: &SymbolicSupernodalCholesky<usize>, max_cols: usize) -> Self {
        let max_cols = if max_cols == 0 { usize::MAX } else { max_cols };
        let mut out = Self {
            n: sym.nrows(),
            begin: vec![0],
            pattern_ptr: vec![0],
            pattern: Vec::new(),
            val_ptr: vec![0],
            family: Vec::new(),
        };
        for s in 0..sym.n_supernodes() {
            let (b, e) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
            let pat = sym.supernode(s).pattern();
            let mut pb = b;
            while pb < e {
                let pe = e.min(pb.saturating_add(max_cols));
                out.pattern.extend(pe..e);
                out.pattern.extend_from_slice(pat);
                let w = pe - pb;
                let ld = w + (e - pe) + pat.len();
                out.begin.push(pe);
                out.pattern_ptr.push(out.pattern.len());
                out.val_ptr.push(out.val_ptr.last().unwrap() + ld * w);
                out.family.push(s);
                pb = pe;
            }
        }
        out
    }

    /// Matrix dimension.
    #[inline]
    pub fn nrows(&self) -> usize {
        self.n
    }

    /// Number of supernodes.
    #[inline]
    pub fn n_supernodes(&self) -> usize {
        self.begin.len() - 1
    }

    /// First column of each supernode.
    #[inline]
    pub fn supernode_begin(&self) -> &[usize] {
        &self.begin[..self.begin.len() - 1]
    }

    /// One past the last column of each supernode.
    #[inline]
    pub fn supernode_end(&self) -> &[usize] {
        &self.begin[1..]
    }

    /// The rows of supernode `s` below its diagonal block, increasing.
    #[inline]
    pub fn pattern(&self, s: usize) -> &[usize] {
        &self.pattern[self.pattern_ptr[s]..self.pattern_ptr[s + 1]]
    }

    /// Offsets of the value blocks (length `n_supernodes() + 1`).
    #[inline]
    pub fn col_ptr_for_val(&self) -> &[usize] {
        &self.val_ptr
    }

    /// Length of the value array.
    #[inline]
    pub fn len_val(&self) -> usize {
        *self.val_ptr.last().unwrap()
    }

    /// The uncut supernode panel `s` belongs to. The panels of one uncut supernode are
    /// consecutive and share the rows below it: a supernode outside it that has rows of
    /// one panel's pattern among its columns has the same rows of every panel's.
    #[inline]
    pub fn family(&self, s: usize) -> usize {
        self.family[s]
    }

    /// Row indices stored (the patterns' total length).
    pub fn len_pattern(&self) -> usize {
        self.pattern.len()
    }

    /// Bytes of this structure.
    pub fn bytes(&self) -> usize {
        8 * (self.begin.len()
            + self.pattern_ptr.len()
            + self.pattern.len()
            + self.val_ptr.len()
            + self.family.len())
    }
}

/// Bytes of the values, row indices and per-row maps of an [`crate::UpdatableCholesky`]
/// factored from analysis `a` with supernodes cut into panels of `panel_cols` columns
/// (the value array dominates: `8·len_val`).
///
/// # Errors
/// [`AnalysisError::Simplicial`] for an analysis that is not supernodal.
pub fn factor_bytes(a: &Analysis, panel_cols: usize) -> Result<u64, AnalysisError> {
    let SymbolicCholeskyRaw::Supernodal(sym) = a.symbolic.raw() else {
        return Err(AnalysisError::Simplicial);
    };
    let sn = Supernodes::split(sym, panel_cols);
    let per_row = 8 * 6 * sn.nrows();
    Ok((8 * sn.len_val() + sn.bytes() + per_row) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ordering::{self, FillOrdering};
    use crate::synthetic;

    fn faer_supernodes(a: &ordering::Analysis) -> &SymbolicSupernodalCholesky<usize> {
        match a.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s,
            SymbolicCholeskyRaw::Simplicial(_) => unreachable!(),
        }
    }

    /// The column patterns of `L` (rows ≥ j of column j) of a structure.
    fn column_patterns(sn: &Supernodes) -> Vec<Vec<usize>> {
        let mut cols = vec![Vec::new(); sn.nrows()];
        for s in 0..sn.n_supernodes() {
            let (b, e) = (sn.supernode_begin()[s], sn.supernode_end()[s]);
            for (j, col) in cols.iter_mut().enumerate().take(e).skip(b) {
                col.extend(j..e);
                col.extend_from_slice(sn.pattern(s));
            }
        }
        cols
    }

    #[test]
    fn panels_hold_the_same_columns_of_l_in_less_space() {
        let k = synthetic::spring_network_2d(30, 30, 1).matrix;
        let col_ptr: Vec<usize> = k.row_ptr.clone();
        let row_idx: Vec<usize> = k.col_idx.iter().map(|&c| c as usize).collect();
        let a =
            ordering::analyse(k.nrows, &col_ptr, &row_idx, FillOrdering::NestedDissection).unwrap();
        let sym = faer_supernodes(&a);
        let whole = Supernodes::split(sym, 0);
        assert_eq!(whole.n_supernodes(), sym.n_supernodes());
        assert_eq!(whole.len_val(), sym.len_val());
        let widest = (0..whole.n_supernodes())
            .map(|s| whole.supernode_end()[s] - whole.supernode_begin()[s])
            .max()
            .unwrap();
        let cut = 8;
        assert!(widest > cut, "the test needs a supernode wider than {cut}");
        let panels = Supernodes::split(sym, cut);
        assert!(panels.n_supernodes() > whole.n_supernodes());
        assert!(panels.len_val() < whole.len_val());
        for s in 0..panels.n_supernodes() {
            let w = panels.supernode_end()[s] - panels.supernode_begin()[s];
            assert!((1..=cut).contains(&w));
            let p = panels.pattern(s);
            assert!(p.windows(2).all(|x| x[0] < x[1]));
            assert!(p.first().is_none_or(|&i| i >= panels.supernode_end()[s]));
            let len = panels.col_ptr_for_val()[s + 1] - panels.col_ptr_for_val()[s];
            assert_eq!(len, (w + p.len()) * w);
        }
        assert_eq!(column_patterns(&panels), column_patterns(&whole));
        crate::sweep::Layout::new(&panels).expect("the pattern stays closed along the tree");
    }
}
