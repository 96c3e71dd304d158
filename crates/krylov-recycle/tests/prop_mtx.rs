//! Property tests of the Matrix Market reader and writers ([`krylov_recycle::mtx`]).
//!
//! Valid files, however their comments, blank lines and spacing are laid out, read back
//! to exactly the numbers written (write → read is bit-exact). Corrupted files (truncated,
//! bad banner, wrong entry count, index out of range, NaN or infinity, a token that is not
//! a number, bytes that are not UTF-8, arbitrary bytes) give an error, never a panic; where
//! the corruption is on one line, the error names that line. A file cut short inside its
//! last number can still be a valid file holding a different number: no reader can tell,
//! so byte-level truncation is only required not to panic, and truncation on a line
//! boundary must be an error.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use krylov_recycle::CsrMatrix;
use krylov_recycle::mtx::{self, MtxError, MtxErrorKind};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;

/// A fresh file holding `bytes` (one per call, so cases never share a file).
fn file(bytes: &[u8]) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("prop-mtx");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("{}.mtx", NEXT.fetch_add(1, Ordering::Relaxed)));
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Every finite double: normal, subnormal, zero, both signs.
fn finite() -> impl Strategy<Value = f64> {
    use proptest::num::f64::*;
    NEGATIVE | POSITIVE | NORMAL | SUBNORMAL | ZERO
}

/// A symmetric matrix as its lower-triangle entries (row ≥ col, 0-based, distinct, in
/// row-major order) with `n` rows.
#[derive(Debug, Clone)]
struct Lower {
    n: usize,
    entries: Vec<(usize, usize, f64)>,
}

fn lower() -> impl Strategy<Value = Lower> {
    (1usize..12).prop_flat_map(|n| {
        prop::collection::vec(((0..n), (0..n), finite()), 0..3 * n).prop_map(move |raw| {
            let map: BTreeMap<(usize, usize), f64> = raw
                .into_iter()
                .map(|(i, j, v)| ((i.max(j), i.min(j)), v))
                .collect();
            Lower {
                n,
                entries: map.into_iter().map(|((i, j), v)| (i, j, v)).collect(),
            }
        })
    })
}

impl Lower {
    /// Full storage, both triangles, sorted columns.
    fn full(&self) -> CsrMatrix {
        let mut map = BTreeMap::new();
        for &(i, j, v) in &self.entries {
            map.insert((i, j), v);
            map.insert((j, i), v);
        }
        let mut row_ptr = vec![0];
        let (mut col_idx, mut values) = (Vec::new(), Vec::new());
        for i in 0..self.n {
            for (&(_, j), &v) in map.range((i, 0)..(i + 1, 0)) {
                col_idx.push(j as u32);
                values.push(v);
            }
            row_ptr.push(col_idx.len());
        }
        CsrMatrix {
            nrows: self.n,
            ncols: self.n,
            row_ptr,
            col_idx,
            values,
        }
    }

    /// The file as lines: banner (line 1), size (line 2), entry `k` on line `3 + k`.
    fn lines(&self) -> Vec<String> {
        let mut l = vec![
            "%%MatrixMarket matrix coordinate real symmetric".to_string(),
            format!("{} {} {}", self.n, self.n, self.entries.len()),
        ];
        for &(i, j, v) in &self.entries {
            l.push(format!("{} {} {v:e}", i + 1, j + 1));
        }
        l
    }
}

fn text(lines: &[String]) -> Vec<u8> {
    (lines.join("\n") + "\n").into_bytes()
}

fn bits(m: &CsrMatrix) -> Vec<u64> {
    m.values.iter().map(|v| v.to_bits()).collect()
}

/// `Err` of `kind` on `line` (1-based).
fn fails_on(r: Result<CsrMatrix, MtxError>, line: usize, kind: fn(&MtxErrorKind) -> bool) {
    match r {
        Ok(m) => panic!("a corrupted file was accepted: {m:?}"),
        Err(e) => {
            assert!(kind(&e.kind), "unexpected error kind: {e}");
            assert_eq!(e.line, Some(line), "{e}");
        }
    }
}

/// One corruption of one line or of the counts of a valid file.
#[derive(Debug, Clone)]
enum Corruption {
    /// Drop the last `k ≥ 1` entries (cut on a line boundary).
    DropEntries(usize),
    /// Announce `k ≥ 1` more entries than there are.
    MoreAnnounced(usize),
    /// Announce `k ≥ 1` fewer entries than there are.
    FewerAnnounced(usize),
    /// Set the row (or column) of entry `e` to `index` (0 or beyond `n`).
    Index { e: usize, col: bool, index: usize },
    /// Replace the value of entry `e` by a non-finite token.
    NonFinite { e: usize, token: &'static str },
    /// Replace the value of entry `e` by a token that no number parser accepts.
    NotANumber { e: usize, token: String },
    /// Swap row and column of an off-diagonal entry `e` (above the diagonal).
    Upper { e: usize },
}

fn corruption(nnz: usize) -> impl Strategy<Value = Corruption> {
    let any_e = 0..nnz.max(1);
    prop_oneof![
        (1..=nnz.max(1)).prop_map(Corruption::DropEntries),
        (1usize..5).prop_map(Corruption::MoreAnnounced),
        (1..=nnz.max(1)).prop_map(Corruption::FewerAnnounced),
        (
            any_e.clone(),
            any::<bool>(),
            prop_oneof![Just(0usize), 13usize..1_000_000]
        )
            .prop_map(|(e, col, index)| Corruption::Index { e, col, index }),
        (
            any_e.clone(),
            prop::sample::select(vec![
                "NaN",
                "nan",
                "inf",
                "-inf",
                "+inf",
                "infinity",
                "-Infinity"
            ])
        )
            .prop_map(|(e, token)| Corruption::NonFinite { e, token }),
        (any_e.clone(), "[ghjklmopqrstuvwxyz#@!_]{1,6}")
            .prop_map(|(e, token)| Corruption::NotANumber { e, token }),
        any_e.prop_map(|e| Corruption::Upper { e }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        // Failing cases are kept in `tests/<file>.proptest-regressions`, next to the test.
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn symmetric_write_read_is_bit_exact(m in lower()) {
        let k = m.full();
        let p = file(b"");
        mtx::write_symmetric_lower(&p, &k).unwrap();
        let back = mtx::read_symmetric(&p).unwrap();
        prop_assert_eq!(&back, &k);
        prop_assert_eq!(bits(&back), bits(&k));
    }

    #[test]
    fn vector_write_read_is_bit_exact(v in prop::collection::vec(finite(), 0..50)) {
        let p = file(b"");
        mtx::write_vector(&p, &v).unwrap();
        let back = mtx::read_vector_of_len(&p, v.len()).unwrap();
        let b: Vec<u64> = back.iter().map(|x| x.to_bits()).collect();
        let w: Vec<u64> = v.iter().map(|x| x.to_bits()).collect();
        prop_assert_eq!(b, w);
    }

    /// Comments, blank lines, tabs, extra spaces, upper-case banner words and the
    /// `double` field keep the numbers.
    #[test]
    fn layout_does_not_change_the_numbers(
        m in lower(),
        noise in prop::collection::vec((any::<bool>(), "[ \t]{0,3}", "[ -~]{0,20}"), 0..64),
        upper_case in any::<bool>(),
        double in any::<bool>(),
    ) {
        let mut lines = m.lines();
        if double {
            lines[0] = lines[0].replace("real", "double");
        }
        if upper_case {
            lines[0] = lines[0].to_uppercase();
        }
        let mut out = vec![lines[0].clone()];
        for (k, line) in lines[1..].iter().enumerate() {
            let (comment, pad, words) = noise.get(k).cloned().unwrap_or_default();
            // Before each line: a comment, or a line of blanks.
            if comment {
                out.push(format!("%{words}"));
            } else {
                out.push(pad.clone());
            }
            let spaced: Vec<&str> = line.split(' ').collect();
            out.push(format!("{pad}{}{pad}", spaced.join(&format!(" {pad}"))));
        }
        let back = mtx::read_symmetric(file(&text(&out))).unwrap();
        prop_assert_eq!(bits(&back), bits(&m.full()));
        prop_assert_eq!(back, m.full());
    }

    /// A `general` file with repeated entries is summed in file order, as the dense
    /// reference here.
    #[test]
    fn general_file_with_duplicates_matches_the_dense_sum(
        nrows in 1usize..10,
        ncols in 1usize..10,
        raw in prop::collection::vec((0usize..10, 0usize..10, -1e6f64..1e6), 0..60),
    ) {
        let entries: Vec<(usize, usize, f64)> =
            raw.into_iter().map(|(i, j, v)| (i % nrows, j % ncols, v)).collect();
        let mut lines = vec![
            "%%MatrixMarket matrix coordinate real general".to_string(),
            format!("{nrows} {ncols} {}", entries.len()),
        ];
        let mut dense = vec![None::<f64>; nrows * ncols];
        for &(i, j, v) in &entries {
            lines.push(format!("{} {} {v:e}", i + 1, j + 1));
            let d = &mut dense[i * ncols + j];
            *d = Some(d.map_or(v, |s| s + v));
        }
        let a = mtx::read_matrix(file(&text(&lines))).unwrap();
        prop_assert!(a.validate().is_ok());
        prop_assert_eq!((a.nrows, a.ncols), (nrows, ncols));
        for i in 0..nrows {
            let stored: Vec<(usize, f64)> = (a.row_ptr[i]..a.row_ptr[i + 1])
                .map(|p| (a.col_idx[p] as usize, a.values[p]))
                .collect();
            let expected: Vec<(usize, f64)> = (0..ncols)
                .filter_map(|j| dense[i * ncols + j].map(|v| (j, v)))
                .collect();
            prop_assert_eq!(stored, expected);
        }
    }

    #[test]
    fn corrupted_matrix_is_an_error_on_its_line(
        (m, c) in lower().prop_flat_map(|m| {
            let nnz = m.entries.len();
            (Just(m), corruption(nnz))
        })
    ) {
        let nnz = m.entries.len();
        let mut lines = m.lines();
        let line_of = |e: usize| 3 + e;
        match c {
            Corruption::DropEntries(k) => {
                prop_assume!(nnz > 0);
                lines.truncate(2 + nnz - k);
                let r = mtx::read_symmetric(file(&text(&lines)));
                fails_on(r, lines.len(), |k| matches!(k, MtxErrorKind::UnexpectedEof { .. }));
            }
            Corruption::MoreAnnounced(k) => {
                lines[1] = format!("{} {} {}", m.n, m.n, nnz + k);
                let r = mtx::read_symmetric(file(&text(&lines)));
                fails_on(r, lines.len(), |k| matches!(k, MtxErrorKind::UnexpectedEof { .. }));
            }
            Corruption::FewerAnnounced(k) => {
                prop_assume!(nnz > 0);
                lines[1] = format!("{} {} {}", m.n, m.n, nnz - k);
                let r = mtx::read_symmetric(file(&text(&lines)));
                fails_on(r, line_of(nnz - k), |k| matches!(k, MtxErrorKind::TrailingData));
            }
            Corruption::Index { e, col, index } => {
                prop_assume!(nnz > 0);
                let (i, j, v) = m.entries[e];
                let (i, j) = if col { (i + 1, index) } else { (index, j + 1) };
                lines[line_of(e) - 1] = format!("{i} {j} {v:e}");
                let r = mtx::read_symmetric(file(&text(&lines)));
                fails_on(r, line_of(e), |k| matches!(k, MtxErrorKind::IndexOutOfRange { .. }));
            }
            Corruption::NonFinite { e, token } => {
                prop_assume!(nnz > 0);
                let (i, j, _) = m.entries[e];
                lines[line_of(e) - 1] = format!("{} {} {token}", i + 1, j + 1);
                let r = mtx::read_symmetric(file(&text(&lines)));
                fails_on(r, line_of(e), |k| matches!(k, MtxErrorKind::NonFinite { .. }));
            }
            Corruption::NotANumber { e, token } => {
                prop_assume!(nnz > 0);
                let (i, j, _) = m.entries[e];
                lines[line_of(e) - 1] = format!("{} {} {token}", i + 1, j + 1);
                let r = mtx::read_symmetric(file(&text(&lines)));
                fails_on(r, line_of(e), |k| matches!(k, MtxErrorKind::BadNumber { .. }));
            }
            Corruption::Upper { e } => {
                prop_assume!(nnz > 0 && m.entries[e].0 != m.entries[e].1);
                let (i, j, v) = m.entries[e];
                lines[line_of(e) - 1] = format!("{} {} {v:e}", j + 1, i + 1);
                let r = mtx::read_symmetric(file(&text(&lines)));
                fails_on(r, line_of(e), |k| matches!(k, MtxErrorKind::UpperTriangleEntry { .. }));
            }
        }
    }

    #[test]
    fn corrupted_banner_is_a_header_error(
        m in lower(),
        banner in prop_oneof![
            "[ -~]{0,60}".prop_map(|s| s),
            prop::sample::select(vec![
                "%%MatrixMarket matrix coordinate complex symmetric",
                "%%MatrixMarket matrix coordinate pattern symmetric",
                "%%MatrixMarket matrix coordinate real hermitian",
                "%%MatrixMarket matrix coordinate real skew-symmetric",
                "%%MatrixMarket tensor coordinate real symmetric",
                "%%MatrixMarket matrix coordinate real",
                "%MatrixMarket matrix coordinate real symmetric",
            ]).prop_map(str::to_string),
        ],
    ) {
        let valid = ["real", "double", "integer"].iter().any(|f| {
            ["general", "symmetric"].iter().any(|s| {
                let words: Vec<String> =
                    banner.split_whitespace().map(str::to_ascii_lowercase).collect();
                words == ["%%matrixmarket", "matrix", "coordinate", f, s]
            })
        });
        prop_assume!(!valid);
        let mut lines = m.lines();
        lines[0] = banner;
        // The size line of a coordinate file may be taken for an `array` one: a size
        // error then. Any other banner is a header error on line 1.
        match mtx::read_symmetric(file(&text(&lines))) {
            Ok(a) => prop_assert!(false, "accepted: {a:?}"),
            Err(e) => prop_assert!(
                matches!(e.kind, MtxErrorKind::BadHeader(_) | MtxErrorKind::SizeMismatch(_)),
                "{e}"
            ),
        }
    }

    #[test]
    fn corrupted_vector_is_an_error_on_its_line(
        v in prop::collection::vec(finite(), 1..30),
        which in 0usize..4,
        at in any::<prop::sample::Index>(),
    ) {
        let p = file(b"");
        mtx::write_vector(&p, &v).unwrap();
        let body = std::fs::read_to_string(&p).unwrap();
        let mut lines: Vec<String> = body.lines().map(str::to_string).collect();
        let e = at.index(v.len());
        let line = 3 + e;
        let (expected_line, kind): (usize, fn(&MtxErrorKind) -> bool) = match which {
            0 => {
                lines[line - 1] = "NaN".into();
                (line, |k| matches!(k, MtxErrorKind::NonFinite { .. }))
            }
            1 => {
                lines.truncate(line - 1);
                (lines.len(), |k| matches!(k, MtxErrorKind::UnexpectedEof { .. }))
            }
            2 => {
                lines.push("1.5".into());
                (lines.len(), |k| matches!(k, MtxErrorKind::TrailingData))
            }
            _ => {
                lines[line - 1] = "0x1p3".into();
                (line, |k| matches!(k, MtxErrorKind::BadNumber { .. }))
            }
        };
        let r = mtx::read_vector(file(&text(&lines)));
        match r {
            Ok(x) => prop_assert!(false, "accepted: {x:?}"),
            Err(err) => {
                prop_assert!(kind(&err.kind), "{err}");
                prop_assert_eq!(err.line, Some(expected_line), "{}", err);
            }
        }
    }

    /// Cut anywhere, with a byte that is not UTF-8 inserted, or replaced by arbitrary
    /// bytes: an error or a matrix of the announced size, never a panic.
    #[test]
    fn damaged_bytes_never_panic(
        m in lower(),
        cut in any::<prop::sample::Index>(),
        insert in any::<prop::sample::Index>(),
        garbage in prop::collection::vec(any::<u8>(), 0..200),
    ) {
        let good = text(&m.lines());
        let cut_file = file(&good[..cut.index(good.len())]);
        if let Ok(a) = mtx::read_symmetric(&cut_file) {
            prop_assert!(a.validate().is_ok());
            prop_assert_eq!(a.nrows, m.n);
        }
        let mut bad = good.clone();
        // After the banner's first byte, so the banner check cannot see it first.
        let pos = 1 + insert.index(bad.len() - 1);
        bad.insert(pos, 0xff);
        prop_assert!(mtx::read_symmetric(file(&bad)).is_err());
        let g = file(&garbage);
        let _ = mtx::read_header(&g);
        let _ = mtx::read_coordinate(&g);
        let _ = mtx::read_vector(&g);
        let _ = mtx::read_change(&g);
    }
}
