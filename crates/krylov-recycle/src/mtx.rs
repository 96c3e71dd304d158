//! Matrix Market input and output for sequences of sparse SPD systems.
//!
//! The sequence solver reads its systems `K^k u^k = f^k` from plain Matrix Market files so
//! that other codes (MATLAB, SciPy, Julia) can produce and check them. Three kinds of
//! file are handled:
//!
//! * `coordinate real symmetric`: the lower triangle of a symmetric matrix, one entry
//!   `i j value` per line (1-based). [`read_symmetric`] expands it into a full-storage
//!   [`CsrMatrix`] (both triangles, columns sorted, duplicates summed);
//!   [`write_symmetric_lower`] writes one.
//! * `coordinate real general`: accepted wherever a symmetric matrix is required provided
//!   it is symmetric (to a relative `1e-12`; the two mirror entries are then averaged so
//!   the result is exactly symmetric), otherwise [`MtxErrorKind::NotSymmetric`] names the
//!   offending line. [`read_matrix`] reads any coordinate matrix without that check.
//! * `array real general` with one column: a vector ([`read_vector`], [`write_vector`]).
//!
//! A matrix change `K^k − K^(k−1)` is stored like a matrix (`coordinate real symmetric`,
//! lower triangle): [`write_sym_change`] sums a list of [`SymBlock`]s into such a file,
//! [`read_change`] reads it back as a sparse [`CsrMatrix`], and [`change_to_blocks`] turns
//! that back into exact [`SymBlock`]s for the explicit-update SRKS strategy.
//!
//! Writers print every value with Rust's `{:e}`, which is the shortest representation
//! that parses back to the same `f64`, so a write followed by a read is bit-exact.
//!
//! Every error carries the file and, where one applies, the 1-based line number
//! ([`MtxError`]); non-finite values (NaN, ±inf) are rejected on reading.
//!
//! sprs 0.11's Matrix Market IO is not used: its reader panics on an index out of range,
//! aborts on a huge announced entry count, hangs on a file that ends after its banner,
//! accepts NaN, ignores data after the announced entries and names no line in its one
//! error message; its symmetric writer stores the upper triangle, and it has no vectors.
//!
//! ```
//! use krylov_recycle::{mtx, CsrMatrix};
//! let dir = std::env::temp_dir().join(format!("mtx-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).unwrap();
//! // [[2, -1], [-1, 2]] in full storage.
//! let k = CsrMatrix {
//!     nrows: 2,
//!     ncols: 2,
//!     row_ptr: vec![0, 2, 4],
//!     col_idx: vec![0, 1, 0, 1],
//!     values: vec![2.0, -1.0, -1.0, 2.0],
//! };
//! mtx::write_symmetric_lower(dir.join("K.mtx"), &k).unwrap();
//! assert_eq!(mtx::read_symmetric(dir.join("K.mtx")).unwrap(), k);
//! mtx::write_vector(dir.join("f.mtx"), &[0.1, 1.0 / 3.0]).unwrap();
//! assert_eq!(mtx::read_vector(dir.join("f.mtx")).unwrap(), vec![0.1, 1.0 / 3.0]);
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```
//!
//! # References
//!
//! * R. F. Boisvert, R. Pozo, K. A. Remington, "The Matrix Market Exchange Formats:
//!   Initial Design", NIST Interagency Report 5935, 1996.
//! * S. Gavoille, A. Delaplace, C. Rey, "Application of a recycling Krylov subspace
//!   strategy for discrete element method applied to brittle crack problems", European
//!   Journal of Computational Mechanics 18 (2009) 647–667, section 3 (the sequences).
//!
//! # Commentary
//!
//! The format allows `integer` and `double` fields and `%` comments anywhere after the
//! header; both are accepted. `pattern`, `complex`, `hermitian` and `skew-symmetric` files
//! are rejected because nothing in a sequence of SPD systems can use them. Entries above
//! the diagonal of a `symmetric` file are rejected rather than mirrored: the standard
//! forbids them, and mirroring would silently double an entry given in both triangles.
//! Explicit zeros are kept, so a matrix can reserve the sparsity pattern of later changes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::{CsrMatrix, SymBlock};

/// Relative tolerance within which a `general` file counts as symmetric.
pub const SYMMETRY_RTOL: f64 = 1e-12;

/// Largest number of dofs [`change_to_blocks`] puts into one dense block when it can
/// choose (a single connected component larger than this stays one block).
pub const MAX_BLOCK_DOFS: usize = 64;

/// An error while reading or writing a Matrix Market file: which file, which line
/// (1-based, when the error belongs to one) and what went wrong.
#[derive(Debug, thiserror::Error)]
#[error("{}{}: {kind}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct MtxError {
    pub path: PathBuf,
    pub line: Option<usize>,
    /// Shown in the message; not a `source()`, so that a report of the chain does not
    /// repeat it.
    pub kind: MtxErrorKind,
}

/// What went wrong in an [`MtxError`].
#[derive(Debug, thiserror::Error)]
pub enum MtxErrorKind {
    /// The file could not be opened, read or written.
    #[error("{0}")]
    Io(#[source] io::Error),
    /// The `%%MatrixMarket` banner is missing, malformed or names an unsupported kind.
    #[error("bad Matrix Market header: {0}")]
    BadHeader(String),
    /// A token that should be a number is not one.
    #[error("expected {expected}, found {token:?}")]
    BadNumber {
        token: String,
        expected: &'static str,
    },
    /// A NaN or infinite value.
    #[error("non-finite value {token:?}")]
    NonFinite { token: String },
    /// A row or column index outside `1..=nrows` / `1..=ncols`.
    #[error("index ({row}, {col}) out of range for a {nrows} x {ncols} matrix")]
    IndexOutOfRange {
        row: usize,
        col: usize,
        nrows: usize,
        ncols: usize,
    },
    /// Sizes disagree: header against data, or file against what the caller expected.
    #[error("size mismatch: {0}")]
    SizeMismatch(String),
    /// A `symmetric` file has an entry above the diagonal.
    #[error(
        "entry ({row}, {col}) is above the diagonal; a symmetric file stores the lower triangle only"
    )]
    UpperTriangleEntry { row: usize, col: usize },
    /// A symmetric matrix was required and this one is not.
    #[error(
        "matrix is not symmetric: entry ({row}, {col}) = {value:e} but ({col}, {row}) = {mirror:e}"
    )]
    NotSymmetric {
        row: usize,
        col: usize,
        value: f64,
        mirror: f64,
    },
    /// The file ends before all announced entries were read.
    #[error("unexpected end of file: expected {expected} entries, found {found}")]
    UnexpectedEof { expected: usize, found: usize },
    /// Data after the last announced entry.
    #[error("data after the last announced entry")]
    TrailingData,
}

impl MtxError {
    fn new(path: &Path, line: Option<usize>, kind: MtxErrorKind) -> Self {
        Self {
            path: path.to_path_buf(),
            line,
            kind,
        }
    }
}

/// Storage format named in the banner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Coordinate,
    Array,
}

/// Symmetry named in the banner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Symmetry {
    General,
    Symmetric,
}

/// The banner and size line of a file, read without the data ([`read_header`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    pub format: Format,
    pub symmetry: Symmetry,
    pub nrows: usize,
    pub ncols: usize,
    /// Number of stored entries announced (`nrows * ncols` for an array).
    pub entries: usize,
    /// Line number of the size line, for error messages.
    pub size_line: usize,
}

/// One stored entry of a coordinate file, 0-based, with the line it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    pub row: u32,
    pub col: u32,
    pub value: f64,
    pub line: usize,
}

/// A coordinate file as stored: header plus entries in file order ([`read_coordinate`]).
/// For a `symmetric` file only the lower triangle is present.
#[derive(Debug, Clone, PartialEq)]
pub struct Coordinate {
    pub path: PathBuf,
    pub header: Header,
    pub entries: Vec<Entry>,
}

/// Line-oriented tokenizer that remembers line numbers and skips comments and blank lines.
struct Lines<R> {
    reader: R,
    path: PathBuf,
    buf: String,
    line: usize,
}

impl<R: BufRead> Lines<R> {
    fn new(reader: R, path: &Path) -> Self {
        Self {
            reader,
            path: path.to_path_buf(),
            buf: String::new(),
            line: 0,
        }
    }

    fn err(&self, kind: MtxErrorKind) -> MtxError {
        MtxError::new(&self.path, Some(self.line), kind)
    }

    /// Next raw line (comments included); `None` at end of file.
    fn next_raw(&mut self) -> Result<Option<&str>, MtxError> {
        self.buf.clear();
        let n = self
            .reader
            .read_line(&mut self.buf)
            .map_err(|e| self.err(MtxErrorKind::Io(e)))?;
        if n == 0 {
            return Ok(None);
        }
        self.line += 1;
        Ok(Some(self.buf.trim_end_matches(['\n', '\r'])))
    }

    /// Next line with data: not blank, not a `%` comment.
    fn next_data(&mut self) -> Result<Option<&str>, MtxError> {
        loop {
            self.buf.clear();
            let n = self
                .reader
                .read_line(&mut self.buf)
                .map_err(|e| self.err(MtxErrorKind::Io(e)))?;
            if n == 0 {
                return Ok(None);
            }
            self.line += 1;
            let t = self.buf.trim();
            if !t.is_empty() && !t.starts_with('%') {
                break;
            }
        }
        Ok(Some(self.buf.trim()))
    }
}

fn open(path: &Path) -> Result<BufReader<File>, MtxError> {
    File::open(path)
        .map(|f| BufReader::with_capacity(1 << 16, f))
        .map_err(|e| MtxError::new(path, None, MtxErrorKind::Io(e)))
}

fn parse_index(tok: &str, line: &Lines<impl BufRead>) -> Result<usize, MtxError> {
    tok.parse::<usize>().map_err(|_| {
        line.err(MtxErrorKind::BadNumber {
            token: tok.to_string(),
            expected: "a non-negative integer",
        })
    })
}

fn parse_value(tok: &str, line: &Lines<impl BufRead>) -> Result<f64, MtxError> {
    let v = tok.parse::<f64>().map_err(|_| {
        line.err(MtxErrorKind::BadNumber {
            token: tok.to_string(),
            expected: "a real number",
        })
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(line.err(MtxErrorKind::NonFinite {
            token: tok.to_string(),
        }))
    }
}

fn parse_header<R: BufRead>(lines: &mut Lines<R>) -> Result<Header, MtxError> {
    let banner = match lines.next_raw()? {
        Some(l) => l.to_string(),
        None => {
            return Err(MtxError::new(
                &lines.path,
                None,
                MtxErrorKind::BadHeader("empty file".into()),
            ));
        }
    };
    let bad = |lines: &Lines<R>, msg: String| lines.err(MtxErrorKind::BadHeader(msg));
    let words: Vec<String> = banner
        .split_whitespace()
        .map(str::to_ascii_lowercase)
        .collect();
    if words.first().map(String::as_str) != Some("%%matrixmarket") {
        return Err(bad(
            lines,
            format!("first line must start with %%MatrixMarket, found {banner:?}"),
        ));
    }
    if words.len() != 5 || words[1] != "matrix" {
        return Err(bad(
            lines,
            format!(
                "expected `%%MatrixMarket matrix <format> <field> <symmetry>`, found {banner:?}"
            ),
        ));
    }
    let format = match words[2].as_str() {
        "coordinate" => Format::Coordinate,
        "array" => Format::Array,
        other => return Err(bad(lines, format!("unknown format {other:?}"))),
    };
    match words[3].as_str() {
        "real" | "double" | "integer" => {}
        other => {
            return Err(bad(
                lines,
                format!("field {other:?} is not supported (need real)"),
            ));
        }
    }
    let symmetry = match words[4].as_str() {
        "general" => Symmetry::General,
        "symmetric" => Symmetry::Symmetric,
        other => {
            return Err(bad(
                lines,
                format!("symmetry {other:?} is not supported (need general or symmetric)"),
            ));
        }
    };
    let Some(size) = lines.next_data()? else {
        return Err(lines.err(MtxErrorKind::SizeMismatch("missing size line".into())));
    };
    let toks: Vec<String> = size.split_whitespace().map(str::to_string).collect();
    let want = if format == Format::Coordinate { 3 } else { 2 };
    if toks.len() != want {
        let what = if want == 3 {
            "`nrows ncols nnz`"
        } else {
            "`nrows ncols`"
        };
        return Err(lines.err(MtxErrorKind::SizeMismatch(format!(
            "size line must be {what}, found {:?}",
            toks.join(" ")
        ))));
    }
    let nrows = parse_index(&toks[0], lines)?;
    let ncols = parse_index(&toks[1], lines)?;
    let entries = if format == Format::Coordinate {
        parse_index(&toks[2], lines)?
    } else {
        nrows.checked_mul(ncols).ok_or_else(|| {
            lines.err(MtxErrorKind::SizeMismatch(format!(
                "{nrows} x {ncols} array is too large"
            )))
        })?
    };
    if symmetry == Symmetry::Symmetric && nrows != ncols {
        return Err(lines.err(MtxErrorKind::SizeMismatch(format!(
            "a symmetric matrix must be square, header says {nrows} x {ncols}"
        ))));
    }
    if nrows > u32::MAX as usize || ncols > u32::MAX as usize {
        return Err(lines.err(MtxErrorKind::SizeMismatch(format!(
            "{nrows} x {ncols} exceeds the u32 index range"
        ))));
    }
    Ok(Header {
        format,
        symmetry,
        nrows,
        ncols,
        entries,
        size_line: lines.line,
    })
}

/// Reads only the banner and the size line of `path`.
///
/// # Errors
///
/// [`MtxErrorKind::Io`] if the file cannot be read, [`MtxErrorKind::BadHeader`] or
/// [`MtxErrorKind::SizeMismatch`] for a malformed or unsupported header.
pub fn read_header(path: impl AsRef<Path>) -> Result<Header, MtxError> {
    let path = path.as_ref();
    let mut lines = Lines::new(open(path)?, path);
    parse_header(&mut lines)
}

/// Reads a coordinate file as stored (entries in file order, 0-based, with line numbers).
/// Use it when entries must be traced back to lines, e.g. to update a matrix in place.
///
/// # Errors
///
/// Any [`MtxErrorKind`] except `NotSymmetric`; an array file gives `BadHeader`.
pub fn read_coordinate(path: impl AsRef<Path>) -> Result<Coordinate, MtxError> {
    let path = path.as_ref();
    let mut lines = Lines::new(open(path)?, path);
    let header = parse_header(&mut lines)?;
    if header.format != Format::Coordinate {
        return Err(MtxError::new(
            path,
            Some(1),
            MtxErrorKind::BadHeader("expected a coordinate (sparse) matrix, found array".into()),
        ));
    }
    // Cap the reservation so that a lying header cannot allocate unbounded memory.
    let mut entries = Vec::with_capacity(header.entries.min(1 << 24));
    while entries.len() < header.entries {
        let Some(text) = lines.next_data()? else {
            return Err(lines.err(MtxErrorKind::UnexpectedEof {
                expected: header.entries,
                found: entries.len(),
            }));
        };
        let mut it = text.split_whitespace();
        let (Some(ti), Some(tj), Some(tv), None) = (it.next(), it.next(), it.next(), it.next())
        else {
            let found = text.to_string();
            return Err(lines.err(MtxErrorKind::BadNumber {
                token: found,
                expected: "an entry `row col value`",
            }));
        };
        let (ti, tj, tv) = (ti.to_string(), tj.to_string(), tv.to_string());
        let i = parse_index(&ti, &lines)?;
        let j = parse_index(&tj, &lines)?;
        if i == 0 || j == 0 || i > header.nrows || j > header.ncols {
            return Err(lines.err(MtxErrorKind::IndexOutOfRange {
                row: i,
                col: j,
                nrows: header.nrows,
                ncols: header.ncols,
            }));
        }
        if header.symmetry == Symmetry::Symmetric && j > i {
            return Err(lines.err(MtxErrorKind::UpperTriangleEntry { row: i, col: j }));
        }
        let value = parse_value(&tv, &lines)?;
        entries.push(Entry {
            row: (i - 1) as u32,
            col: (j - 1) as u32,
            value,
            line: lines.line,
        });
    }
    if lines.next_data()?.is_some() {
        return Err(lines.err(MtxErrorKind::TrailingData));
    }
    Ok(Coordinate {
        path: path.to_path_buf(),
        header,
        entries,
    })
}

/// Assembles full-storage CSR from triplets (sorted columns, duplicates summed), keeping
/// for every stored entry the first line that contributed to it.
fn triplets_to_csr(
    nrows: usize,
    ncols: usize,
    trip: &[(u32, u32, f64, usize)],
) -> (CsrMatrix, Vec<usize>) {
    let mut count = vec![0usize; nrows + 1];
    for &(i, ..) in trip {
        count[i as usize + 1] += 1;
    }
    for r in 0..nrows {
        count[r + 1] += count[r];
    }
    let mut next = count.clone();
    let mut bucket = vec![(0u32, 0.0f64, 0usize); trip.len()];
    for &(i, j, v, l) in trip {
        let p = &mut next[i as usize];
        bucket[*p] = (j, v, l);
        *p += 1;
    }
    let mut row_ptr = Vec::with_capacity(nrows + 1);
    let mut col_idx = Vec::with_capacity(trip.len());
    let mut values = Vec::with_capacity(trip.len());
    let mut lines: Vec<usize> = Vec::with_capacity(trip.len());
    row_ptr.push(0);
    for r in 0..nrows {
        let seg = &mut bucket[count[r]..count[r + 1]];
        // Stable by column keeps file order among duplicates, so the sum is reproducible.
        seg.sort_by_key(|e| e.0);
        for &(j, v, l) in seg.iter() {
            if col_idx.len() > row_ptr[r] && *col_idx.last().unwrap() == j {
                *values.last_mut().unwrap() += v;
                let last = lines.last_mut().unwrap();
                *last = (*last).min(l);
            } else {
                col_idx.push(j);
                values.push(v);
                lines.push(l);
            }
        }
        row_ptr.push(col_idx.len());
    }
    (
        CsrMatrix {
            nrows,
            ncols,
            row_ptr,
            col_idx,
            values,
        },
        lines,
    )
}

impl Coordinate {
    /// Full-storage CSR of the stored matrix (a symmetric file is mirrored) with the line
    /// of each entry.
    fn to_csr_with_lines(&self) -> (CsrMatrix, Vec<usize>) {
        let sym = self.header.symmetry == Symmetry::Symmetric;
        let mut trip = Vec::with_capacity(if sym {
            2 * self.entries.len()
        } else {
            self.entries.len()
        });
        for e in &self.entries {
            trip.push((e.row, e.col, e.value, e.line));
            if sym && e.row != e.col {
                trip.push((e.col, e.row, e.value, e.line));
            }
        }
        triplets_to_csr(self.header.nrows, self.header.ncols, &trip)
    }

    /// Full-storage CSR of the stored matrix: a `symmetric` file is mirrored into both
    /// triangles; columns are sorted and duplicates summed.
    pub fn to_csr(&self) -> CsrMatrix {
        self.to_csr_with_lines().0
    }

    /// Like [`Coordinate::to_csr`], but requires a symmetric matrix: a `general` file is
    /// checked within [`SYMMETRY_RTOL`] and its mirror entries averaged.
    ///
    /// # Errors
    ///
    /// [`MtxErrorKind::SizeMismatch`] for a non-square matrix,
    /// [`MtxErrorKind::NotSymmetric`] naming the line of the first offending entry.
    pub fn to_symmetric_csr(&self) -> Result<CsrMatrix, MtxError> {
        let h = &self.header;
        if h.nrows != h.ncols {
            return Err(MtxError::new(
                &self.path,
                Some(h.size_line),
                MtxErrorKind::SizeMismatch(format!(
                    "a symmetric matrix is required, this one is {} x {}",
                    h.nrows, h.ncols
                )),
            ));
        }
        let (mut a, lines) = self.to_csr_with_lines();
        if h.symmetry == Symmetry::Symmetric {
            return Ok(a);
        }
        let find = |a: &CsrMatrix, i: usize, j: u32| -> Option<usize> {
            let (s, e) = (a.row_ptr[i], a.row_ptr[i + 1]);
            a.col_idx[s..e].binary_search(&j).ok().map(|p| s + p)
        };
        // Report the offending entry that comes first in the file.
        let mut worst: Option<(usize, usize, usize, f64, f64)> = None;
        let mut pairs = Vec::new();
        for i in 0..a.nrows {
            for p in a.row_ptr[i]..a.row_ptr[i + 1] {
                let j = a.col_idx[p] as usize;
                if j == i {
                    continue;
                }
                let v = a.values[p];
                let q = find(&a, j, i as u32);
                let m = q.map_or(0.0, |q| a.values[q]);
                let scale = v.abs().max(m.abs());
                if (v - m).abs() > SYMMETRY_RTOL * scale {
                    let line = q.map_or(lines[p], |q| lines[p].max(lines[q]));
                    if worst.is_none_or(|w| line < w.0) {
                        worst = Some((line, i, j, v, m));
                    }
                } else if j < i
                    && let Some(q) = q
                {
                    pairs.push((p, q));
                }
            }
        }
        if let Some((line, i, j, value, mirror)) = worst {
            return Err(MtxError::new(
                &self.path,
                Some(line),
                MtxErrorKind::NotSymmetric {
                    row: i + 1,
                    col: j + 1,
                    value,
                    mirror,
                },
            ));
        }
        for (p, q) in pairs {
            let avg = 0.5 * (a.values[p] + a.values[q]);
            a.values[p] = avg;
            a.values[q] = avg;
        }
        Ok(a)
    }
}

/// Reads any coordinate matrix into full-storage CSR (a `symmetric` file is mirrored).
///
/// # Errors
///
/// As [`read_coordinate`].
pub fn read_matrix(path: impl AsRef<Path>) -> Result<CsrMatrix, MtxError> {
    Ok(read_coordinate(path)?.to_csr())
}

/// Reads a symmetric matrix (`coordinate real symmetric`, or `general` if symmetric) into
/// full-storage CSR with sorted columns and summed duplicates.
///
/// # Errors
///
/// As [`read_coordinate`], plus [`MtxErrorKind::NotSymmetric`] and
/// [`MtxErrorKind::SizeMismatch`] for a non-square matrix.
pub fn read_symmetric(path: impl AsRef<Path>) -> Result<CsrMatrix, MtxError> {
    read_coordinate(path)?.to_symmetric_csr()
}

/// Reads a matrix change `K^k − K^(k−1)` written by [`write_sym_change`] (or any symmetric
/// coordinate file): full-storage sparse CSR, both triangles.
///
/// # Errors
///
/// As [`read_symmetric`].
pub fn read_change(path: impl AsRef<Path>) -> Result<CsrMatrix, MtxError> {
    read_symmetric(path)
}

/// Reads an `array real general` vector with one column.
///
/// # Errors
///
/// As [`read_vector_of_len`] without the length check.
pub fn read_vector(path: impl AsRef<Path>) -> Result<Vec<f64>, MtxError> {
    read_vector_impl(path.as_ref(), None)
}

/// Reads an `array real general` vector and checks it has `len` rows.
///
/// # Errors
///
/// [`MtxErrorKind::BadHeader`] for anything but an array file,
/// [`MtxErrorKind::SizeMismatch`] (at the size line) for more than one column or a length
/// other than `len`, [`MtxErrorKind::BadNumber`] / [`MtxErrorKind::NonFinite`] at the
/// offending line, [`MtxErrorKind::UnexpectedEof`] / [`MtxErrorKind::TrailingData`].
pub fn read_vector_of_len(path: impl AsRef<Path>, len: usize) -> Result<Vec<f64>, MtxError> {
    read_vector_impl(path.as_ref(), Some(len))
}

fn read_vector_impl(path: &Path, len: Option<usize>) -> Result<Vec<f64>, MtxError> {
    let mut lines = Lines::new(open(path)?, path);
    let h = parse_header(&mut lines)?;
    if h.format != Format::Array || h.symmetry != Symmetry::General {
        return Err(MtxError::new(
            path,
            Some(1),
            MtxErrorKind::BadHeader("a vector must be `array real general`".into()),
        ));
    }
    if h.ncols != 1 {
        return Err(lines.err(MtxErrorKind::SizeMismatch(format!(
            "a vector must have one column, header says {} x {}",
            h.nrows, h.ncols
        ))));
    }
    if let Some(len) = len
        && h.nrows != len
    {
        return Err(lines.err(MtxErrorKind::SizeMismatch(format!(
            "vector has {} rows, expected {len}",
            h.nrows
        ))));
    }
    let mut v = Vec::with_capacity(h.nrows.min(1 << 24));
    while v.len() < h.nrows {
        let Some(text) = lines.next_data()? else {
            return Err(lines.err(MtxErrorKind::UnexpectedEof {
                expected: h.nrows,
                found: v.len(),
            }));
        };
        // The standard has one value per line; tolerate several.
        let toks: Vec<String> = text.split_whitespace().map(str::to_string).collect();
        for t in toks {
            if v.len() == h.nrows {
                return Err(lines.err(MtxErrorKind::TrailingData));
            }
            v.push(parse_value(&t, &lines)?);
        }
    }
    if lines.next_data()?.is_some() {
        return Err(lines.err(MtxErrorKind::TrailingData));
    }
    Ok(v)
}

fn create(path: &Path) -> Result<BufWriter<File>, MtxError> {
    File::create(path)
        .map(|f| BufWriter::with_capacity(1 << 16, f))
        .map_err(|e| MtxError::new(path, None, MtxErrorKind::Io(e)))
}

fn io_err(path: &Path) -> impl Fn(io::Error) -> MtxError + '_ {
    move |e| MtxError::new(path, None, MtxErrorKind::Io(e))
}

/// Writes the lower triangle (`col <= row`) of a full-storage symmetric `k` as
/// `coordinate real symmetric`, explicit zeros included. Symmetry is not checked: the
/// upper triangle is simply not written.
///
/// # Errors
///
/// [`MtxErrorKind::Io`] if the file cannot be written.
///
/// # Panics
///
/// If `k` is not square or its `row_ptr` is inconsistent.
#[track_caller]
pub fn write_symmetric_lower(path: impl AsRef<Path>, k: &CsrMatrix) -> Result<(), MtxError> {
    assert_eq!(
        k.nrows, k.ncols,
        "write_symmetric_lower: matrix must be square"
    );
    assert_eq!(
        k.row_ptr.len(),
        k.nrows + 1,
        "write_symmetric_lower: row_ptr length"
    );
    let path = path.as_ref();
    let nnz_lower = (0..k.nrows)
        .map(|i| {
            k.col_idx[k.row_ptr[i]..k.row_ptr[i + 1]]
                .iter()
                .filter(|&&j| j as usize <= i)
                .count()
        })
        .sum::<usize>();
    let mut w = create(path)?;
    let e = io_err(path);
    writeln!(w, "%%MatrixMarket matrix coordinate real symmetric").map_err(&e)?;
    writeln!(w, "% lower triangle; written by krylov-recycle").map_err(&e)?;
    writeln!(w, "{} {} {}", k.nrows, k.ncols, nnz_lower).map_err(&e)?;
    for i in 0..k.nrows {
        for p in k.row_ptr[i]..k.row_ptr[i + 1] {
            let j = k.col_idx[p] as usize;
            if j <= i {
                writeln!(w, "{} {} {:e}", i + 1, j + 1, k.values[p]).map_err(&e)?;
            }
        }
    }
    w.flush().map_err(&e)
}

/// The sum `Σ Lᵀ B L` of `blocks` as an `n × n` full-storage sparse CSR matrix.
///
/// # Panics
///
/// If a block's size is not `dofs.len()²` or a dof is `>= n`.
#[track_caller]
pub fn sym_blocks_to_csr(n: usize, blocks: &[SymBlock]) -> CsrMatrix {
    let mut trip = Vec::new();
    for b in blocks {
        let m = b.dofs.len();
        assert_eq!(b.block.len(), m * m, "SymBlock: block must be dofs.len()^2");
        for (a, &da) in b.dofs.iter().enumerate() {
            assert!(
                (da as usize) < n,
                "SymBlock: dof {da} out of range for n = {n}"
            );
            for (c, &dc) in b.dofs.iter().enumerate() {
                trip.push((da, dc, b.block[a * m + c], 0));
            }
        }
    }
    triplets_to_csr(n, n, &trip).0
}

/// Writes the change `Σ Lᵀ B L` of `blocks` on `n` dofs as `coordinate real symmetric`
/// (lower triangle); read it back with [`read_change`].
///
/// # Errors
///
/// [`MtxErrorKind::Io`] if the file cannot be written.
///
/// # Panics
///
/// As [`sym_blocks_to_csr`].
#[track_caller]
pub fn write_sym_change(
    path: impl AsRef<Path>,
    n: usize,
    blocks: &[SymBlock],
) -> Result<(), MtxError> {
    write_symmetric_lower(path, &sym_blocks_to_csr(n, blocks))
}

/// Splits a full-storage symmetric change matrix into exact [`SymBlock`]s, so that
/// `Σ Lᵀ B L == dk` entry for entry.
///
/// The dofs touched by a nonzero entry are grouped into connected components of the
/// change's graph; components are packed, in order of their smallest dof, into blocks of
/// at most [`MAX_BLOCK_DOFS`] dofs (a larger component is one block of its own). Each block
/// is the dense induced submatrix of `dk` on its dofs, which is exact because different
/// components share no entries. Stored zeros are ignored.
///
/// # Panics
///
/// If `dk` is not square.
#[track_caller]
pub fn change_to_blocks(dk: &CsrMatrix) -> Vec<SymBlock> {
    assert_eq!(
        dk.nrows, dk.ncols,
        "change_to_blocks: matrix must be square"
    );
    let n = dk.nrows;
    // Union-find over the touched dofs.
    let mut parent: BTreeMap<u32, u32> = BTreeMap::new();
    fn root(parent: &mut BTreeMap<u32, u32>, mut x: u32) -> u32 {
        while parent[&x] != x {
            let p = parent[&x];
            let gp = parent[&p];
            parent.insert(x, gp);
            x = gp;
        }
        x
    }
    for i in 0..n {
        for p in dk.row_ptr[i]..dk.row_ptr[i + 1] {
            if dk.values[p] == 0.0 {
                continue;
            }
            let (a, b) = (i as u32, dk.col_idx[p]);
            parent.entry(a).or_insert(a);
            parent.entry(b).or_insert(b);
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            if ra != rb {
                // Smaller dof as root keeps components ordered by their smallest dof.
                let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                parent.insert(hi, lo);
            }
        }
    }
    let dofs: Vec<u32> = parent.keys().copied().collect();
    let mut comps: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for d in dofs {
        let r = root(&mut parent, d);
        comps.entry(r).or_default().push(d);
    }
    let mut groups: Vec<Vec<u32>> = Vec::new();
    for (_, c) in comps {
        match groups.last_mut() {
            Some(g) if g.len() + c.len() <= MAX_BLOCK_DOFS => g.extend(c),
            _ => groups.push(c),
        }
    }
    groups
        .into_iter()
        .map(|mut dofs| {
            dofs.sort_unstable();
            let m = dofs.len();
            let mut block = vec![0.0; m * m];
            for (a, &d) in dofs.iter().enumerate() {
                let i = d as usize;
                for p in dk.row_ptr[i]..dk.row_ptr[i + 1] {
                    if let Ok(c) = dofs.binary_search(&dk.col_idx[p]) {
                        block[a * m + c] += dk.values[p];
                    }
                }
            }
            SymBlock { dofs, block }
        })
        .collect()
}

/// Writes `v` as an `array real general` `len × 1` vector, one value per line.
///
/// # Errors
///
/// [`MtxErrorKind::Io`] if the file cannot be written.
pub fn write_vector(path: impl AsRef<Path>, v: &[f64]) -> Result<(), MtxError> {
    let path = path.as_ref();
    let mut w = create(path)?;
    let e = io_err(path);
    writeln!(w, "%%MatrixMarket matrix array real general").map_err(&e)?;
    writeln!(w, "{} 1", v.len()).map_err(&e)?;
    for x in v {
        writeln!(w, "{x:e}").map_err(&e)?;
    }
    w.flush().map_err(&e)
}
