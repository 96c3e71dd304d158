//! The multiple-rank up/downdate of a supernodal factor along one elimination-tree path
//! (Davis & Hager 1999, Algorithm 5 "Method C1" for the column loop; Davis & Hager 2001
//! for processing all rank-1 terms in one sweep).

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;

/// Where the columns of the factor live inside faer's supernodal value array.
#[derive(Debug, Clone)]
pub(super) struct Layout {
    /// `super_of[j]`: supernode holding column `j`.
    pub super_of: Vec<usize>,
    /// Largest `ncols + pattern length` of a supernode (rows of its columns).
    pub max_ld: usize,
}

impl Layout {
    /// Builds the column → supernode map and checks that the pattern is closed along the
    /// supernodal tree: the rows below a supernode, minus the columns of its parent (the
    /// supernode holding its first off-diagonal row), are rows of that parent. The path
    /// walk in [`rank_update`] relies on it: every row a column touches is visited later.
    pub fn new(sym: &SymbolicSupernodalCholesky<usize>) -> Result<Self, String> {
        let ns = sym.n_supernodes();
        let mut super_of = vec![0; sym.nrows()];
        for s in 0..ns {
            for j in sym.supernode_begin()[s]..sym.supernode_end()[s] {
                super_of[j] = s;
            }
        }
        for s in 0..ns {
            let pat = sym.supernode(s).pattern();
            let Some(&first) = pat.first() else { continue };
            let t = super_of[first];
            let (tb, te) = (sym.supernode_begin()[t], sym.supernode_end()[t]);
            let tpat = sym.supernode(t).pattern();
            let mut cursor = 0;
            for &i in pat {
                if (tb..te).contains(&i) {
                    continue;
                }
                while cursor < tpat.len() && tpat[cursor] < i {
                    cursor += 1;
                }
                if cursor == tpat.len() || tpat[cursor] != i {
                    return Err(format!(
                        "supernode {s}: row {i} is neither a column nor a row of parent {t}"
                    ));
                }
            }
        }
        let max_ld = (0..ns)
            .map(|s| {
                sym.supernode_end()[s] - sym.supernode_begin()[s] + sym.supernode(s).pattern().len()
            })
            .max()
            .unwrap_or(0);
        Ok(Self { super_of, max_ld })
    }

    /// Whether entry `(i, j)` (permuted, `i > j`) is stored in the factor.
    pub fn contains(&self, sym: &SymbolicSupernodalCholesky<usize>, i: usize, j: usize) -> bool {
        let s = self.super_of[j];
        i < sym.supernode_end()[s] || sym.supernode(s).pattern().binary_search(&i).is_ok()
    }
}

/// Scratch reused across updates.
#[derive(Debug, Default, Clone)]
pub(super) struct Scratch {
    /// `w[i * R + q]`: row `i` of the q-th update vector of the current chunk of `R`
    /// terms. All zero between sweeps.
    pub w: Vec<f64>,
    /// Copies of the value ranges overwritten so far, to roll back a failed downdate.
    backup: Vec<f64>,
    /// `(start, len)` of each backed-up range of the value array, in sweep order.
    ranges: Vec<(usize, usize)>,
    /// Whether this transaction backs up what it overwrites.
    record: bool,
    /// The update vectors of one supernode, term-major (see [`rank_update`]).
    panel: Vec<f64>,
}

impl Scratch {
    /// Starts a transaction: forgets the backups of the previous update; `record`: back
    /// up what this one overwrites.
    pub fn begin(&mut self, record: bool) {
        self.backup.clear();
        self.ranges.clear();
        self.record = record;
    }

    /// Restores every range overwritten since [`begin`](Self::begin). Ranges are restored
    /// last first, so a range backed up by several sweeps ends with its oldest copy.
    pub fn rollback(&mut self, values: &mut [f64]) {
        let mut end = self.backup.len();
        for &(start, len) in self.ranges.iter().rev() {
            values[start..start + len].copy_from_slice(&self.backup[end - len..end]);
            end -= len;
        }
        self.w.iter_mut().for_each(|x| *x = 0.0);
    }
}

/// Largest number of rank-1 terms swept together; larger changes are split in chunks
/// (in order) by the caller.
pub(super) const MAX_CHUNK: usize = 8;

/// Outcome of a successful sweep.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Sweep {
    /// Columns of L visited.
    pub columns: usize,
    /// Entries of L rewritten.
    pub entries: usize,
}

/// `L Lᵀ ← L Lᵀ + Σ_q σ_q w_q w_qᵀ` for the `sigma.len() ≤ MAX_CHUNK` vectors stored in
/// `scratch.w` with stride `sigma.len()`, starting at column `start` (the smallest row
/// holding a nonzero of any `w_q`).
///
/// On success `scratch.w` is zero again. On failure (a pivot `d'² = d² + σ w_j²` with
/// `d'² ≤ min_pivot_ratio · d²`, or not finite) the failing permuted column is returned;
/// the caller rolls back with [`Scratch::rollback`].
///
/// With `y` (a vector of the factor's dimension, in permuted order, nonzero only on rows
/// of the path), the same sweep also does the forward substitution `y ← L_new⁻¹ y` on the
/// path — the rows it reads are the ones it has just rewritten — so that a following
/// backward solve gives `K_new⁻¹ y`. Only valid when this sweep is the last one of the
/// update.
pub(super) fn rank_update(
    sym: &SymbolicSupernodalCholesky<usize>,
    layout: &Layout,
    values: &mut [f64],
    start: usize,
    sigma: &[f64],
    min_pivot_ratio: f64,
    scratch: &mut Scratch,
    y: Option<&mut [f64]>,
) -> Result<Sweep, usize> {
    macro_rules! dispatch {
        ($($r:literal)*) => {
            match (sigma.len(), y) {
                $(($r, None) => sweep::<$r, false>(
                    sym,
                    layout,
                    values,
                    start,
                    sigma.try_into().expect("length checked"),
                    min_pivot_ratio,
                    scratch,
                    &mut [],
                ),
                ($r, Some(y)) => sweep::<$r, true>(
                    sym,
                    layout,
                    values,
                    start,
                    sigma.try_into().expect("length checked"),
                    min_pivot_ratio,
                    scratch,
                    y,
                ),)*
                (r, _) => panic!("chunk of {r} terms exceeds MAX_CHUNK"),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8)
}

/// [`rank_update`] with the number of terms known at compile time, so the per-row
/// rotations stay in registers.
///
/// Each supernode on the path is done on a dense panel: the `R` update vectors,
/// restricted to the supernode's rows (its own columns, then its pattern), are gathered
/// term by term into `scratch.panel`, every column of the supernode from the entry column
/// on is rotated against the panel — contiguous rows for every term, which the compiler
/// vectorises — and the pattern rows are scattered back. The arithmetic, and so the
/// result, is the same as rotating row by row in the global vectors.
fn sweep<const R: usize, const FWD: bool>(
    sym: &SymbolicSupernodalCholesky<usize>,
    layout: &Layout,
    values: &mut [f64],
    start: usize,
    sigma: &[f64; R],
    min_pivot_ratio: f64,
    scratch: &mut Scratch,
    y: &mut [f64],
) -> Result<Sweep, usize> {
    let Scratch {
        w,
        backup,
        ranges,
        record,
        panel,
    } = scratch;
    // Terms 0..R, then (FWD) the right-hand side as one more row of the panel.
    let slots = R + usize::from(FWD);
    if panel.len() < slots * layout.max_ld {
        panel.resize(slots * layout.max_ld, 0.0);
    }
    let col_ptr_val = sym.col_ptr_for_val();
    let mut out = Sweep::default();
    let mut j = start;
    loop {
        let s = layout.super_of[j];
        let (begin, end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
        let ncols = end - begin;
        let pattern = sym.supernode(s).pattern();
        let ld = ncols + pattern.len();
        let base = col_ptr_val[s];
        let j0 = j - begin;
        // Columns j..end of a supernode are contiguous in faer's column-major layout.
        let first = base + j0 * ld;
        let last = base + ncols * ld;
        if *record {
            ranges.push((first, last - first));
            backup.extend_from_slice(&values[first..last]);
        }
        // panel[q·ld + t]: term q at local row t (t < ncols: row begin + t; else
        // pattern[t − ncols]). Rows above j0 are not used.
        for q in 0..R {
            let pq = &mut panel[q * ld..(q + 1) * ld];
            for t in j0..ncols {
                pq[t] = w[(begin + t) * R + q];
            }
            for (p, &i) in pq[ncols..].iter_mut().zip(pattern) {
                *p = w[i * R + q];
            }
        }
        for t in j0..ncols {
            w[(begin + t) * R..(begin + t + 1) * R].fill(0.0);
        }
        if FWD {
            let py = &mut panel[R * ld..(R + 1) * ld];
            py[j0..ncols].copy_from_slice(&y[begin + j0..end]);
            for (p, &i) in py[ncols..].iter_mut().zip(pattern) {
                *p = y[i];
            }
        }
        let mut result = Ok(());
        for jj in j0..ncols {
            let jg = begin + jj;
            let col = &mut values[base + jj * ld..base + (jj + 1) * ld];
            let wj: [f64; R] = std::array::from_fn(|q| panel[q * ld + jj]);
            if wj.iter().all(|&x| x == 0.0) {
                if FWD {
                    // Column unchanged; the forward substitution still passes through it.
                    let py = &mut panel[R * ld..(R + 1) * ld];
                    let yj = py[jj] / col[jj];
                    py[jj] = yj;
                    if yj != 0.0 {
                        for (yt, &l) in py[jj + 1..ld].iter_mut().zip(&col[jj + 1..]) {
                            *yt -= l * yj;
                        }
                    }
                }
                continue;
            }
            // The diagonal sees the rank-1 terms one after the other (Method C1).
            let mut rot = [[1.0, 1.0, 0.0, 0.0]; R];
            let mut d = col[jj];
            for q in 0..R {
                let x = wj[q];
                if x == 0.0 {
                    continue;
                }
                let d2 = d * d + sigma[q] * x * x;
                // `d2 <= tol` alone would let NaN through, hence the finiteness test.
                if !d2.is_finite() || d2 <= min_pivot_ratio * d * d {
                    result = Err(jg);
                    break;
                }
                let r = d2.sqrt();
                let (c, sn) = (r / d, x / d);
                rot[q] = [1.0 / c, c, sn, sigma[q] * sn];
                d = r;
            }
            if result.is_err() {
                break;
            }
            col[jj] = d;
            for q in 0..R {
                panel[q * ld + jj] = 0.0;
            }
            out.columns += 1;
            out.entries += ld - jj;
            rotate_rows::<R, FWD>(
                &mut col[jj + 1..],
                &mut panel[..slots * ld],
                ld,
                jj + 1,
                &rot,
                d,
            );
        }
        // Scatter the pattern rows back (also on failure: the caller then clears `w`).
        for q in 0..R {
            let pq = &panel[q * ld..(q + 1) * ld];
            for (&p, &i) in pq[ncols..].iter().zip(pattern) {
                w[i * R + q] = p;
            }
        }
        if FWD {
            let py = &panel[R * ld..(R + 1) * ld];
            y[begin + j0..end].copy_from_slice(&py[j0..ncols]);
            for (&p, &i) in py[ncols..].iter().zip(pattern) {
                y[i] = p;
            }
        }
        result?;
        match pattern.first() {
            Some(&next) => j = next,
            None => break,
        }
    }
    Ok(out)
}

/// Rotates the rows `lo..ld` of one column (`col`, starting at row `lo`) against the
/// panel (`R` terms of `ld` rows each), all terms in order per row:
/// `l ← (l + σ s w) / c`, `w ← c w − s l`. With `FWD`, the panel's row `R` is the
/// right-hand side of a forward substitution: its entry at row `lo − 1` is divided by the
/// new diagonal `d` and eliminated from the rows below with the new column.
#[inline(always)]
fn rotate_rows<const R: usize, const FWD: bool>(
    col: &mut [f64],
    panel: &mut [f64],
    ld: usize,
    lo: usize,
    rot: &[[f64; 4]; R],
    d: f64,
) {
    let len = ld - lo;
    let col = &mut col[..len];
    let mut terms = panel.chunks_exact_mut(ld);
    let ws: [&mut [f64]; R] = std::array::from_fn(|_| {
        let t = terms.next().expect("R terms in the panel");
        &mut t[lo..]
    });
    // Without FWD the right-hand side is an empty slice that is never touched.
    let (py, yj): (&mut [f64], f64) = if FWD {
        let py = terms.next().expect("the right-hand side in the panel");
        let yj = py[lo - 1] / d;
        py[lo - 1] = yj;
        (&mut py[lo..], yj)
    } else {
        (&mut [], 0.0)
    };
    for t in 0..len {
        let mut v = col[t];
        for q in 0..R {
            let [inv_c, c, s, sigma_s] = rot[q];
            let x = ws[q][t];
            v = (v + sigma_s * x) * inv_c;
            ws[q][t] = c * x - s * v;
        }
        col[t] = v;
        if FWD {
            py[t] -= v * yj;
        }
    }
}
