//! The multiple-rank up/downdate of a supernodal factor along one elimination-tree path
//! (Davis & Hager 1999, Algorithm 5 "Method C1" for the column loop; Davis & Hager 2001
//! for processing all rank-1 terms in one sweep).

use crate::supernodes::Supernodes;

/// Where the columns of the factor live inside faer's supernodal value array.
#[derive(Debug, Clone, Default)]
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
    pub fn new(sym: &Supernodes) -> Result<Self, String> {
        let ns = sym.n_supernodes();
        let mut super_of = vec![0; sym.nrows()];
        for s in 0..ns {
            for j in sym.supernode_begin()[s]..sym.supernode_end()[s] {
                super_of[j] = s;
            }
        }
        for s in 0..ns {
            let pat = sym.pattern(s);
            let Some(&first) = pat.first() else { continue };
            let t = super_of[first];
            let (tb, te) = (sym.supernode_begin()[t], sym.supernode_end()[t]);
            let tpat = sym.pattern(t);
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
            .map(|s| sym.supernode_end()[s] - sym.supernode_begin()[s] + sym.pattern(s).len())
            .max()
            .unwrap_or(0);
        Ok(Self { super_of, max_ld })
    }

    /// Whether entry `(i, j)` (permuted, `i > j`) is stored in the factor.
    pub fn contains(&self, sym: &Supernodes, i: usize, j: usize) -> bool {
        let s = self.super_of[j];
        i < sym.supernode_end()[s] || sym.pattern(s).binary_search(&i).is_ok()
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
    /// Column blocks whose rows below were split between threads.
    pub split_blocks: usize,
}

/// Columns of a supernode processed together: their rotations are found on the block's
/// own rows, then applied to all rows below it in one pass (split between threads).
const COL_BLOCK: usize = 64;

/// Entries below a column block (columns × rows) from which that pass is split between
/// threads; smaller ones are not worth a fork–join.
pub(super) const PAR_MIN_ENTRIES: usize = 1 << 14;

/// What one column does to the rows below its diagonal.
#[derive(Clone, Copy)]
enum ColOp<const R: usize> {
    /// Nothing: no term touches it and the forward substitution passes a zero.
    Skip,
    /// The column is unchanged; the forward substitution eliminates `yj` with it.
    Pass { yj: f64 },
    /// Rotations `[1/c, c, s, σ s]` per term, then (FWD) the elimination of `yj`.
    Rotate { rot: [[f64; 4]; R], yj: f64 },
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
///
/// With `threads > 1` (called inside a Rayon pool of that many threads) the rows below
/// each block of [`COL_BLOCK`] columns are split between the threads. Every row sees the
/// same operations in the same order as with one thread, so the result is bitwise the
/// same.
#[allow(clippy::too_many_arguments)]
pub(super) fn rank_update(
    sym: &Supernodes,
    layout: &Layout,
    values: &mut [f64],
    start: usize,
    sigma: &[f64],
    min_pivot_ratio: f64,
    scratch: &mut Scratch,
    y: Option<&mut [f64]>,
    threads: usize,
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
                    threads,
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
                    threads,
                ),)*
                (r, _) => panic!("chunk of {r} terms exceeds MAX_CHUNK"),
            }
        };
    }
    dispatch!(1 2 3 4 5 6 7 8)
}

/// A pointer shared by the threads of one fork–join; each touches its own rows only.
#[derive(Clone, Copy)]
pub(super) struct Shared(pub *mut f64);
// SAFETY: used only to give threads disjoint rows of the same buffer while its owner is
// borrowed mutably by the fork–join: row ranges of a supernode in `apply_rows`, the rows
// of a thread's own subtrees in `solve::backward` (which reads ancestors' rows, written
// before the threads start).
unsafe impl Send for Shared {}
unsafe impl Sync for Shared {}

/// [`rank_update`] with the number of terms known at compile time, so the per-row
/// rotations stay in registers.
///
/// Each supernode on the path is done on a dense panel: the `R` update vectors,
/// restricted to the supernode's rows (its own columns, then its pattern), are gathered
/// term by term into `scratch.panel`. The columns are then taken in blocks of
/// [`COL_BLOCK`]: each column's rotations are found from its diagonal and applied to the
/// rows of the block below it, one column after the other; then the rows below the block
/// are rotated by the block's columns in order, in one pass (the part split between
/// threads). Finally the pattern rows are scattered back. The arithmetic of each row, and
/// so the result, is the same as rotating column by column in the global vectors.
#[allow(clippy::too_many_arguments)]
fn sweep<const R: usize, const FWD: bool>(
    sym: &Supernodes,
    layout: &Layout,
    values: &mut [f64],
    start: usize,
    sigma: &[f64; R],
    min_pivot_ratio: f64,
    scratch: &mut Scratch,
    y: &mut [f64],
    threads: usize,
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
        let pattern = sym.pattern(s);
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
        let rows = PanelRows {
            begin,
            ncols,
            j0,
            ld,
            pattern,
        };
        gather::<R, FWD>(&rows, panel, w, y);
        let block = &mut values[base..last];
        let panel = &mut panel[..slots * ld];
        let mut result = Ok(());
        let mut c0 = j0;
        while c0 < ncols && result.is_ok() {
            let c1 = (c0 + COL_BLOCK).min(ncols);
            let mut ops = [ColOp::<R>::Skip; COL_BLOCK];
            for jj in c0..c1 {
                let op = match column_op::<R, FWD>(block, panel, ld, jj, sigma, min_pivot_ratio) {
                    Ok(op) => op,
                    Err(()) => {
                        result = Err(begin + jj);
                        break;
                    }
                };
                if let ColOp::Rotate { .. } = op {
                    out.columns += 1;
                    out.entries += ld - jj;
                }
                ops[jj - c0] = op;
                // SAFETY: `block` and `panel` are borrowed mutably here, and this is
                // the only access to them until it returns.
                unsafe {
                    apply_rows::<R, FWD>(
                        Shared(block.as_mut_ptr()),
                        Shared(panel.as_mut_ptr()),
                        ld,
                        jj,
                        &ops[jj - c0..=jj - c0],
                        jj + 1,
                        c1,
                    );
                }
            }
            if result.is_ok()
                && below_block::<R, FWD>(block, panel, ld, c0, &ops[..c1 - c0], c1, threads)
            {
                out.split_blocks += 1;
            }
            c0 = c1;
        }
        // Scatter the pattern rows back (also on failure: the caller then clears `w`).
        scatter::<R, FWD>(&rows, panel, w, y);
        result?;
        match pattern.first() {
            Some(&next) => j = next,
            None => break,
        }
    }
    Ok(out)
}

/// The rows of one supernode's panel in [`sweep`]: local row `t < ncols` is row
/// `begin + t`, local row `t ≥ ncols` is `pattern[t − ncols]`; rows above `j0` are unused.
struct PanelRows<'a> {
    begin: usize,
    ncols: usize,
    j0: usize,
    ld: usize,
    pattern: &'a [usize],
}

/// Gathers the `R` update vectors (and, with `FWD`, the right-hand side) onto the panel,
/// `panel[q·ld + t]` = term `q` at local row `t`, and clears the supernode's own rows of
/// `w`, which the sweep consumes.
fn gather<const R: usize, const FWD: bool>(
    rows: &PanelRows,
    panel: &mut [f64],
    w: &mut [f64],
    y: &[f64],
) {
    let PanelRows {
        begin,
        ncols,
        j0,
        ld,
        pattern,
    } = *rows;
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
        py[j0..ncols].copy_from_slice(&y[begin + j0..begin + ncols]);
        for (p, &i) in py[ncols..].iter_mut().zip(pattern) {
            *p = y[i];
        }
    }
}

/// Scatters the panel's pattern rows back into `w` (and, with `FWD`, the supernode's and
/// the pattern's rows into `y`): the inverse of [`gather`] for the rows the sweep still
/// has to visit.
fn scatter<const R: usize, const FWD: bool>(
    rows: &PanelRows,
    panel: &[f64],
    w: &mut [f64],
    y: &mut [f64],
) {
    let PanelRows {
        begin,
        ncols,
        j0,
        ld,
        pattern,
    } = *rows;
    for q in 0..R {
        let pq = &panel[q * ld..(q + 1) * ld];
        for (&p, &i) in pq[ncols..].iter().zip(pattern) {
            w[i * R + q] = p;
        }
    }
    if FWD {
        let py = &panel[R * ld..(R + 1) * ld];
        y[begin + j0..begin + ncols].copy_from_slice(&py[j0..ncols]);
        for (&p, &i) in py[ncols..].iter().zip(pattern) {
            y[i] = p;
        }
    }
}

/// The new diagonal of local column `jj` (written into `block`) and what the column
/// does to the rows below it; the column's own entries of the panel are consumed
/// (zeroed, or for the right-hand side divided by the new diagonal). `Err` when a
/// downdate's pivot fails.
#[inline(always)]
fn column_op<const R: usize, const FWD: bool>(
    block: &mut [f64],
    panel: &mut [f64],
    ld: usize,
    jj: usize,
    sigma: &[f64; R],
    min_pivot_ratio: f64,
) -> Result<ColOp<R>, ()> {
    let diag = &mut block[jj * ld + jj];
    let wj: [f64; R] = std::array::from_fn(|q| panel[q * ld + jj]);
    if wj.iter().all(|&x| x == 0.0) {
        if FWD {
            // Column unchanged; the forward substitution still passes through it.
            let yj = panel[R * ld + jj] / *diag;
            panel[R * ld + jj] = yj;
            if yj != 0.0 {
                return Ok(ColOp::Pass { yj });
            }
        }
        return Ok(ColOp::Skip);
    }
    // The diagonal sees the rank-1 terms one after the other (Method C1).
    let mut rot = [[1.0, 1.0, 0.0, 0.0]; R];
    let mut d = *diag;
    for q in 0..R {
        let x = wj[q];
        if x == 0.0 {
            continue;
        }
        let d2 = d * d + sigma[q] * x * x;
        // `d2 <= tol` alone would let NaN through, hence the finiteness test.
        if !d2.is_finite() || d2 <= min_pivot_ratio * d * d {
            return Err(());
        }
        let r = d2.sqrt();
        let (c, sn) = (r / d, x / d);
        rot[q] = [1.0 / c, c, sn, sigma[q] * sn];
        d = r;
    }
    *diag = d;
    for q in 0..R {
        panel[q * ld + jj] = 0.0;
    }
    let yj = if FWD {
        let yj = panel[R * ld + jj] / d;
        panel[R * ld + jj] = yj;
        yj
    } else {
        0.0
    };
    Ok(ColOp::Rotate { rot, yj })
}

/// Applies the columns `c0..c0 + ops.len()` of a supernode (`ops` in column order) to its
/// local rows `c1..ld`, split between `threads` when the part is large enough (then
/// returns `true`).
fn below_block<const R: usize, const FWD: bool>(
    block: &mut [f64],
    panel: &mut [f64],
    ld: usize,
    c0: usize,
    ops: &[ColOp<R>],
    c1: usize,
    threads: usize,
) -> bool {
    let rows = ld - c1;
    let (bp, pp) = (Shared(block.as_mut_ptr()), Shared(panel.as_mut_ptr()));
    if threads <= 1 || rows * ops.len() < PAR_MIN_ENTRIES {
        // SAFETY: `block` and `panel` are borrowed mutably for this call alone.
        unsafe { apply_rows::<R, FWD>(bp, pp, ld, c0, ops, c1, ld) };
        return false;
    }
    // Boundaries on multiples of 8 rows, so each thread's part starts on a cache line of
    // every column.
    let bound = |k: usize| {
        if k == threads {
            ld
        } else {
            c1 + (rows * k / threads) / 8 * 8
        }
    };
    rayon::scope(|sc| {
        for k in 1..threads {
            let (lo, hi) = (bound(k), bound(k + 1));
            sc.spawn(move |_| {
                // SAFETY: the row ranges `bound(k)..bound(k + 1)` are disjoint, and
                // `block` and `panel` stay borrowed mutably until the scope ends.
                unsafe { apply_rows::<R, FWD>(bp, pp, ld, c0, ops, lo, hi) };
            });
        }
        // SAFETY: as above, the first range.
        unsafe { apply_rows::<R, FWD>(bp, pp, ld, c0, ops, bound(0), bound(1)) };
    });
    true
}

/// Applies the columns `c0, c0 + 1, …` (`ops`, in order) to the local rows `lo..hi` of
/// the supernode's value block and of the panel.
///
/// # Safety
/// `block` points to the supernode's `ld`-row column-major block (at least
/// `(c0 + ops.len()) · ld` values), `panel` to `R + FWD` slots of `ld` values, with
/// `hi ≤ ld`; no other thread accesses rows `lo..hi` of either during the call.
#[inline(always)]
unsafe fn apply_rows<const R: usize, const FWD: bool>(
    block: Shared,
    panel: Shared,
    ld: usize,
    c0: usize,
    ops: &[ColOp<R>],
    lo: usize,
    hi: usize,
) {
    if lo >= hi {
        return;
    }
    let len = hi - lo;
    // SAFETY: rows lo..hi of the R + FWD slots, disjoint slices of the panel.
    let mut ws: [&mut [f64]; R] = std::array::from_fn(|q| unsafe {
        std::slice::from_raw_parts_mut(panel.0.add(q * ld + lo), len)
    });
    let py: &mut [f64] = if FWD {
        // SAFETY: the right-hand side's slot, disjoint from the terms'.
        unsafe { std::slice::from_raw_parts_mut(panel.0.add(R * ld + lo), len) }
    } else {
        &mut []
    };
    for (k, op) in ops.iter().enumerate() {
        // SAFETY: rows lo..hi of column c0 + k.
        let col = unsafe { std::slice::from_raw_parts_mut(block.0.add((c0 + k) * ld + lo), len) };
        match *op {
            ColOp::Skip => {}
            ColOp::Pass { yj } => {
                if FWD {
                    for (yt, &l) in py.iter_mut().zip(col.iter()) {
                        *yt -= l * yj;
                    }
                }
            }
            ColOp::Rotate { ref rot, yj } => rotate_rows::<R, FWD>(col, &mut ws, &mut *py, rot, yj),
        }
    }
}

crate::simd::multiversion!(fn rotate_rows[const R: usize, const FWD: bool](
    col: &mut [f64],
    ws: &mut [&mut [f64]; R],
    py: &mut [f64],
    rot: &[[f64; 4]; R],
    yj: f64,
) = rotate_rows_body[R, FWD]);

/// Rotates rows of one column (`col`) against the same rows of the `R` terms (`ws`), all
/// terms in order per row: `l ← (l + σ s w) / c`, `w ← c w − s l`. With `FWD`, `yj` (the
/// forward substitution's value at the column's diagonal) is then eliminated from the
/// right-hand side's rows `py` with the new column. Called through `rotate_rows`,
/// compiled for the CPU's vector width ([`crate::simd`]).
#[inline(always)]
fn rotate_rows_body<const R: usize, const FWD: bool>(
    col: &mut [f64],
    ws: &mut [&mut [f64]; R],
    py: &mut [f64],
    rot: &[[f64; 4]; R],
    yj: f64,
) {
    let len = col.len();
    let ws: [&mut [f64]; R] = ws.each_mut().map(|w| &mut w[..len]);
    let py = if FWD { &mut py[..len] } else { py };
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
