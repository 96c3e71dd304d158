//! Notches (`[[notch]]` in a run configuration): which bonds they cut, checked against an
//! independent parametric intersection and against a count on a regular grid; the
//! stiffness of a notched problem against the un-notched one minus the cut bonds; the
//! crack of the shipped notched specimen starting at the notch tip; the notch in the
//! result file and in the VTK output; bad notch values rejected with the field named. In 3D
//! the same for rectangles: their cuts against a parametric brute force, edge, corner and
//! on-plane cases, a regular grid, and the shipped 3D specimen at 6³.

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use crack_driver::config::{NotchConfig, RectangleNotch, RunConfig, SegmentNotch};
use crack_driver::model::Problem;
use crack_driver::results::read_results;
use crack_driver::run::{RunOptions, SolverChoice, run};
use krylov_recycle::CsrMatrix;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("notch-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// P0's boundary conditions on an `nx × ny` box of the given disorder.
fn box_config(nx: u32, ny: u32, disorder: f64) -> RunConfig {
    let mut c = RunConfig::builtin("p0").unwrap();
    c.scale_cells(&[nx, ny]).unwrap();
    c.problem.disorder = disorder;
    c.problem.seed = 7;
    c
}

fn notch(from: [f64; 2], to: [f64; 2]) -> NotchConfig {
    NotchConfig::Segment(SegmentNotch {
        from: from.to_vec(),
        to: to.to_vec(),
    })
}

/// The segment of a 2D notch.
fn segment(n: &mut NotchConfig) -> &mut SegmentNotch {
    match n {
        NotchConfig::Segment(s) => s,
        other => panic!("not a segment: {other:?}"),
    }
}

fn pairs(bonds: &[lattice_mesh::Bond]) -> BTreeSet<(u32, u32)> {
    bonds.iter().map(|b| (b.i, b.j)).collect()
}

/// Brute force, written independently of `SegmentNotch::cuts`: solve
/// `a + s (b − a) = p + t (q − p)` by Cramer's rule; the notch cuts the bond when the
/// crossing is inside the bond (0 < s < 1) and on the notch (0 ≤ t ≤ 1).
fn crosses(n: &NotchConfig, a: [f64; 3], b: [f64; 3]) -> bool {
    let NotchConfig::Segment(n) = n else {
        panic!("not a segment: {n:?}")
    };
    let (p, q) = ([n.from[0], n.from[1]], [n.to[0], n.to[1]]);
    let d = [b[0] - a[0], b[1] - a[1]];
    let e = [q[0] - p[0], q[1] - p[1]];
    let w = [p[0] - a[0], p[1] - a[1]];
    let cross = |u: [f64; 2], v: [f64; 2]| u[0] * v[1] - u[1] * v[0];
    let den = cross(d, e);
    if den == 0.0 {
        return false;
    }
    let s = cross(w, e) / den;
    let t = cross(w, d) / den;
    s > 0.0 && s < 1.0 && (0.0..=1.0).contains(&t)
}

#[test]
fn notches_cut_exactly_the_bonds_whose_nucleus_segment_they_cross() {
    let plain = Problem::build(&box_config(16, 12, 1.0)).unwrap();
    let all = pairs(&plain.lattice.bonds);
    let cases = [
        vec![notch([0.0, 6.0], [5.0, 6.0])],
        vec![notch([3.2, 2.1], [11.7, 9.4])],
        vec![
            notch([16.0, 3.3], [9.6, 3.3]),
            notch([7.5, 11.0], [7.5, 8.2]),
        ],
        vec![notch([2.0, 10.5], [4.5, 1.5])],
    ];
    for notches in cases {
        let mut config = box_config(16, 12, 1.0);
        config.notch = notches.clone();
        let cut = Problem::build(&config).unwrap();
        // Same generator, same seed: the notched lattice is the plain one minus its cuts.
        assert_eq!(cut.lattice.nuclei, plain.lattice.nuclei);
        let expected: BTreeSet<(u32, u32)> = plain
            .lattice
            .bonds
            .iter()
            .filter(|b| {
                let (a, c) = (
                    plain.lattice.nuclei[b.i as usize],
                    plain.lattice.nuclei[b.j as usize],
                );
                notches.iter().any(|n| crosses(n, a, c))
            })
            .map(|b| (b.i, b.j))
            .collect();
        let removed = pairs(&cut.notch_bonds);
        assert!(!expected.is_empty(), "{notches:?} crosses no bond");
        assert_eq!(removed, expected, "{notches:?}");
        let kept = pairs(&cut.lattice.bonds);
        assert!(kept.is_disjoint(&removed));
        assert_eq!(&kept | &removed, all, "{notches:?}: bonds lost or invented");
        assert_eq!(cut.model.n_bonds(), cut.lattice.bonds.len());
    }
}

/// Nucleus of the cell in column `i`, row `j` of a disorder-0 grid with h = 1.
fn centre(i: u32, j: u32) -> [f64; 3] {
    [i as f64 + 0.5, j as f64 + 0.5, 0.0]
}

#[test]
fn a_vertical_notch_on_a_regular_grid_cuts_one_horizontal_bond_per_row_it_spans() {
    // Columns 0..10, rows 0..8; the notch rises from the bottom face along x = 5, between
    // the nuclei of columns 4 and 5. A tip exactly on a bond (length 2.5) cuts it.
    let plain = Problem::build(&box_config(10, 8, 0.0)).unwrap();
    // The regular grid has its 4-neighbour bonds only (corner contacts give none).
    assert_eq!(plain.lattice.bonds.len(), 9 * 8 + 10 * 7);
    for (length, rows) in [(1.0, 1u32), (3.0, 3), (2.5, 3), (5.4, 5), (7.0, 7)] {
        let mut config = box_config(10, 8, 0.0);
        config.notch = vec![notch([5.0, 0.0], [5.0, length])];
        let p = Problem::build(&config).unwrap();
        let mut ends: Vec<([f64; 3], [f64; 3])> = p
            .notch_bonds
            .iter()
            .map(|b| {
                (
                    p.lattice.nuclei[b.i as usize],
                    p.lattice.nuclei[b.j as usize],
                )
            })
            .collect();
        ends.sort_by(|a, b| a.0[1].total_cmp(&b.0[1]));
        let expected: Vec<([f64; 3], [f64; 3])> =
            (0..rows).map(|j| (centre(4, j), centre(5, j))).collect();
        assert_eq!(ends, expected, "notch of length {length}");
        assert_eq!(
            p.lattice.bonds.len() + rows as usize,
            plain.lattice.bonds.len()
        );
    }
    // Along a row of nuclei the notch separates no bond's two ends: nothing is cut.
    let mut config = box_config(10, 8, 0.0);
    config.notch = vec![notch([0.0, 3.5], [4.0, 3.5])];
    assert!(Problem::build(&config).unwrap().notch_bonds.is_empty());
}

/// Entries of a CSR matrix, explicit zeros dropped.
fn entries(k: &CsrMatrix) -> HashMap<(usize, u32), f64> {
    let mut m = HashMap::new();
    for r in 0..k.nrows {
        for p in k.row_ptr[r]..k.row_ptr[r + 1] {
            if k.values[p] != 0.0 {
                m.insert((r, k.col_idx[p]), k.values[p]);
            }
        }
    }
    m
}

#[test]
fn the_notched_stiffness_is_the_plain_one_minus_the_cut_bonds() {
    let plain = Problem::build(&box_config(14, 10, 1.0)).unwrap();
    let mut config = box_config(14, 10, 1.0);
    // From the left face into the middle, and an interior slanted cut.
    config.notch = vec![
        notch([0.0, 5.0], [6.0, 5.0]),
        notch([9.0, 2.0], [11.0, 7.5]),
    ];
    let notched = Problem::build(&config).unwrap();
    assert_eq!(notched.dofmap.n_free, plain.dofmap.n_free);
    let cut = pairs(&notched.notch_bonds);
    assert!(cut.len() >= 8, "{} bonds cut", cut.len());

    // K⁰ of the plain lattice with the cut bonds' explicit removals (−Lᵀ K_ij L) applied.
    let mut k = plain.stiffness(&vec![true; plain.lattice.bonds.len()]);
    let mut intact = vec![true; plain.lattice.bonds.len()];
    for (b, bond) in plain.lattice.bonds.iter().enumerate() {
        if cut.contains(&(bond.i, bond.j)) {
            k.add_sym_block(&plain.removal(b)).unwrap();
            intact[b] = false;
        }
    }
    let k_notched = notched.stiffness(&vec![true; notched.lattice.bonds.len()]);
    let (a, b) = (entries(&k), entries(&k_notched));
    let scale = b.values().fold(0.0f64, |m, v| m.max(v.abs()));
    let tol = 1e-12 * scale;
    for (key, &v) in &b {
        let w = a.get(key).copied().unwrap_or(0.0);
        assert!(
            (v - w).abs() <= tol,
            "K{key:?}: notched {v}, plain − cut {w}"
        );
    }
    for (key, &w) in &a {
        assert!(
            b.contains_key(key) || w.abs() <= tol,
            "K{key:?} = {w} left by the removals but not in the notched K"
        );
    }
    // The cut bonds really changed K: entries of the plain K⁰ differ.
    let plain_k = entries(&plain.stiffness(&vec![true; plain.lattice.bonds.len()]));
    assert!(plain_k.len() > b.len());

    // The unit load is the plain lattice's with the cut bonds masked.
    let f_plain = plain.load(&intact);
    let f_notched = notched.load(&vec![true; notched.lattice.bonds.len()]);
    let fmax = f_plain.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (x, y) in f_plain.iter().zip(&f_notched) {
        assert!((x - y).abs() <= 1e-12 * fmax, "load {x} vs {y}");
    }
}

fn notched_specimen() -> RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/configs/notched.toml");
    RunConfig::from_file(&path).unwrap()
}

#[test]
fn the_notched_specimen_cracks_at_the_notch_tip_and_records_its_notch() {
    let mut config = notched_specimen();
    assert_eq!(config.notch.len(), 1);
    config.scale_cells(&[40, 20]).unwrap();
    let end = &segment(&mut config.notch[0]).to;
    let tip = [end[0], end[1]];
    assert_eq!(tip, [10.0, 10.0], "the notch scales with the box");
    config.loading.max_steps = 4;
    let out = scratch("specimen.h5");
    let options = RunOptions::new("direct".parse::<SolverChoice>().unwrap(), out.clone());
    let summary = run(&config, &options).unwrap();
    assert_eq!(summary.steps, 4, "{summary:?}");

    let (meta, mesh, steps, _) = read_results(&out).unwrap();
    // Every broken bond lies at the tip: its facet within 2 h of it.
    for s in &steps {
        let c = mesh.facet_centroid[s.broken_bond as usize];
        let d = ((c[0] - tip[0]).powi(2) + (c[1] - tip[1]).powi(2)).sqrt();
        assert!(
            d <= 2.0,
            "bond {} broke at {c:?}, {d:.2} from the tip",
            s.broken_bond
        );
    }
    // The stored configuration has the (scaled) notch, and no stored bond crosses it.
    let stored: RunConfig = toml::from_str(&meta.config_toml).unwrap();
    assert_eq!(stored.notch, config.notch);
    let n = &stored.notch[0];
    for &[i, j] in &mesh.bonds {
        assert!(!n.cuts(mesh.nuclei[i as usize], mesh.nuclei[j as usize]));
    }
    let problem = Problem::build(&config).unwrap();
    assert_eq!(mesh.bonds.len(), problem.lattice.bonds.len());
    assert!(!problem.notch_bonds.is_empty());

    // `crack vtk` draws the notch as one line between its ends.
    let dir = scratch("specimen-vtk");
    let s = crack_driver::vtk::write_vtk(&out, &dir, Some(1)).unwrap();
    let file = dir.join("notch.vtu");
    assert!(s.files.contains(&file), "{:?}", s.files);
    let text = std::fs::read_to_string(&file).unwrap();
    let xml = roxmltree::Document::parse(&text).unwrap();
    let piece = xml.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    assert_eq!(piece.attribute("NumberOfPoints"), Some("2"));
    assert_eq!(piece.attribute("NumberOfCells"), Some("1"));
    assert!(text.contains("0 10 0 10 10 0"), "{text}");
}

#[test]
fn a_notch_that_cuts_the_specimen_in_two_is_an_error() {
    let mut config = box_config(10, 8, 1.0);
    config.notch = vec![notch([0.0, 4.0], [10.0, 4.0])];
    let msg = Problem::build(&config).unwrap_err().to_string();
    assert!(msg.contains("notch") && msg.contains("2 pieces"), "{msg}");
    // The run reports it before solving anything.
    let options = RunOptions::new("direct".parse().unwrap(), scratch("split.h5"));
    let msg = run(&config, &options).unwrap_err().to_string();
    assert!(msg.contains("pieces"), "{msg}");
}

#[test]
fn bad_notch_values_are_named() {
    let check = |edit: &dyn Fn(&mut RunConfig), needle: &str| {
        let mut c = box_config(10, 8, 1.0);
        c.notch = vec![notch([0.0, 4.0], [5.0, 4.0])];
        edit(&mut c);
        let msg = c.validate().unwrap_err().to_string();
        assert!(msg.contains(needle), "expected `{needle}` in: {msg}");
    };
    check(
        &|c| segment(&mut c.notch[0]).from[1] = f64::NAN,
        "notch[0].from",
    );
    check(
        &|c| segment(&mut c.notch[0]).to = vec![5.0, 4.0, 0.0],
        "notch[0].to",
    );
    check(
        &|c| segment(&mut c.notch[0]).to[0] = 10.5,
        "notch[0].to = [10.5, 4.0] lies outside",
    );
    check(
        &|c| segment(&mut c.notch[0]).from[1] = -0.1,
        "notch[0].from",
    );
    check(
        &|c| segment(&mut c.notch[0]).to = vec![0.0, 4.0],
        "notch[0]: from = to",
    );
    check(
        &|c| {
            c.notch.push(notch([1.0, 1.0], [2.0, 2.0]));
            segment(&mut c.notch[1]).to = vec![f64::INFINITY, 2.0];
        },
        "notch[1].to",
    );
    // 3D: a clear refusal, not a silent 2D cut.
    let mut c = RunConfig::builtin("pb").unwrap();
    c.notch = vec![NotchConfig::Segment(SegmentNotch {
        from: vec![0.0, 20.0, 20.0],
        to: vec![10.0, 20.0, 20.0],
    })];
    let msg = c.validate().unwrap_err().to_string();
    assert!(msg.contains("notch[0]") && msg.contains("2D only"), "{msg}");

    // A valid notch on the box's faces passes, also after resizing.
    let mut c = box_config(10, 8, 1.0);
    c.notch = vec![notch([0.0, 8.0], [10.0, 0.0])];
    c.validate().unwrap();
    c.scale_cells(&[7, 3]).unwrap();
    c.validate().unwrap();
    assert_eq!(segment(&mut c.notch[0]).from, vec![0.0, 3.0]);
}

#[test]
fn notches_parse_from_toml_and_round_trip() {
    let mut text = RunConfig::builtin("p0").unwrap().to_toml();
    assert!(!text.contains("notch"), "no notch table without notches");
    text.push_str("\n[[notch]]\nfrom = [0.0, 32.0]\nto = [16.0, 32.0]\n");
    let c: RunConfig = toml::from_str(&text).unwrap();
    assert_eq!(c.notch, vec![notch([0.0, 32.0], [16.0, 32.0])]);
    c.validate().unwrap();
    let back: RunConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(back, c);
    // A misspelt key is refused by name.
    let bad = text.replace("to = [16.0", "too = [16.0");
    let msg = toml::from_str::<RunConfig>(&bad).unwrap_err().to_string();
    assert!(msg.contains("too"), "{msg}");
}

// ---------------------------------------------------------------------------------------
// 3D: rectangles
// ---------------------------------------------------------------------------------------

fn rect(corner: [f64; 3], a: [f64; 3], b: [f64; 3]) -> RectangleNotch {
    RectangleNotch {
        corner: corner.to_vec(),
        edges: vec![a.to_vec(), b.to_vec()],
    }
}

/// Brute force, written independently of `RectangleNotch::cuts`: solve
/// `x_i + s (x_j − x_i) = c + u a + v b` by Cramer's rule; the notch cuts the bond when the
/// crossing is inside the bond (0 < s < 1) and on the closed rectangle (0 ≤ u, v ≤ 1).
fn crosses_rect(n: &RectangleNotch, xi: [f64; 3], xj: [f64; 3]) -> bool {
    let c = [n.corner[0], n.corner[1], n.corner[2]];
    let (a, b) = (&n.edges[0], &n.edges[1]);
    // Columns of [x_j − x_i, −a, −b]; right-hand side c − x_i.
    let m = [
        [xj[0] - xi[0], -a[0], -b[0]],
        [xj[1] - xi[1], -a[1], -b[1]],
        [xj[2] - xi[2], -a[2], -b[2]],
    ];
    let r = [c[0] - xi[0], c[1] - xi[1], c[2] - xi[2]];
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d == 0.0 {
        return false;
    }
    let solve = |col: usize| {
        let mut mc = m;
        for row in 0..3 {
            mc[row][col] = r[row];
        }
        det(&mc) / d
    };
    let (s, u, v) = (solve(0), solve(1), solve(2));
    s > 0.0 && s < 1.0 && (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)
}

#[test]
fn a_rectangle_cuts_the_segments_that_cross_it_edges_and_corners_included() {
    // The square z = 1, 0 ≤ x, y ≤ 2, given from two corners and in both edge orders.
    let squares = [
        rect([0.0, 0.0, 1.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]),
        rect([0.0, 0.0, 1.0], [0.0, 2.0, 0.0], [2.0, 0.0, 0.0]),
        rect([2.0, 2.0, 1.0], [-2.0, 0.0, 0.0], [0.0, -2.0, 0.0]),
    ];
    let up = |x: f64, y: f64| ([x, y, 0.5], [x, y, 1.5]);
    for n in &squares {
        let cases = [
            (up(0.5, 0.5), true, "through the inside"),
            (up(2.0, 1.0), true, "through an edge"),
            (up(0.0, 0.0), true, "through a corner"),
            (up(2.0, 2.0), true, "through the opposite corner"),
            (up(2.5, 1.0), false, "beside it"),
            (up(1.0, -0.25), false, "beside another edge"),
            (([0.5, 0.5, 1.5], [0.5, 0.5, 0.5]), true, "downwards"),
            (
                ([0.5, 0.5, 1.0], [0.5, 0.5, 2.0]),
                false,
                "a nucleus on the plane",
            ),
            (
                ([0.5, 0.5, 0.0], [0.5, 0.5, 1.0]),
                false,
                "the other nucleus on it",
            ),
            (
                ([0.5, 0.5, 1.0], [1.5, 0.5, 1.0]),
                false,
                "both in the plane",
            ),
            (([0.5, 0.5, 0.2], [1.5, 1.5, 0.8]), false, "below it"),
            (
                ([0.5, 0.5, 0.5], [1.5, 1.5, 0.9]),
                false,
                "towards it, ending short",
            ),
            (
                ([-1.0, 1.0, 0.0], [3.0, 1.0, 2.0]),
                true,
                "oblique, through its centre",
            ),
            (
                ([-1.0, 1.0, 0.5], [3.0, 1.0, 1.5]),
                true,
                "oblique, through x = 1",
            ),
            (
                ([1.0, -3.0, 0.0], [1.0, 5.0, 2.0]),
                true,
                "oblique, crossing at y = 1",
            ),
            (
                ([1.0, 1.5, 0.0], [1.0, 9.5, 2.0]),
                false,
                "oblique, crossing at y = 5.5",
            ),
        ];
        for ((a, b), want, what) in cases {
            assert_eq!(n.cuts(a, b), want, "{what} ({a:?} → {b:?}), {n:?}");
            assert_eq!(n.cuts(b, a), want, "{what}, reversed");
            assert_eq!(crosses_rect(n, a, b), want, "brute force: {what}");
        }
    }
    // An oblique parallelogram against the brute force on pseudo-random segments.
    let n = rect([1.0, 0.5, 0.25], [2.0, 1.0, 1.5], [-0.5, 2.0, 0.75]);
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 4.0
    };
    let (mut hits, mut tried) = (0, 0);
    while tried < 20_000 {
        let (a, b) = ([next(), next(), next()], [next(), next(), next()]);
        tried += 1;
        let want = crosses_rect(&n, a, b);
        assert_eq!(n.cuts(a, b), want, "{a:?} → {b:?}");
        hits += usize::from(want);
    }
    assert!(hits > 500, "{hits} crossings of {tried}");
}

/// PB's conditions on an `n³` box of the given disorder.
fn box_3d(n: u32, disorder: f64) -> RunConfig {
    let mut c = RunConfig::builtin("pb").unwrap();
    c.scale_cells(&[n, n, n]).unwrap();
    c.problem.disorder = disorder;
    c
}

#[test]
fn a_3d_notch_on_a_regular_grid_cuts_one_bond_per_cell_it_spans() {
    // Disorder 0: nuclei at the cell centres (i + ½, j + ½, k + ½). The plane x = 3 lies
    // between columns 2 and 3; a notch from the bottom face up to z = h separates the
    // x-bonds of the layers whose centres z it reaches (a tip on the bonds' line cuts them).
    let plain = Problem::build(&box_3d(6, 0.0)).unwrap();
    for (height, layers) in [(1.0, 1usize), (2.5, 3), (4.2, 4)] {
        let mut config = box_3d(6, 0.0);
        let n = rect([3.0, 0.0, 0.0], [0.0, 6.0, 0.0], [0.0, 0.0, height]);
        config.notch = vec![NotchConfig::Rectangle(n.clone())];
        let p = Problem::build(&config).unwrap();
        let mut cut: Vec<([f64; 3], [f64; 3])> = p
            .notch_bonds
            .iter()
            .map(|b| {
                let (a, c) = (
                    p.lattice.nuclei[b.i as usize],
                    p.lattice.nuclei[b.j as usize],
                );
                if a[0] < c[0] { (a, c) } else { (c, a) }
            })
            .collect();
        cut.sort_by(|a, b| (a.0[2], a.0[1]).partial_cmp(&(b.0[2], b.0[1])).unwrap());
        let mut expected = Vec::new();
        for k in 0..layers {
            for j in 0..6 {
                let (y, z) = (j as f64 + 0.5, k as f64 + 0.5);
                expected.push(([2.5, y, z], [3.5, y, z]));
            }
        }
        assert_eq!(cut, expected, "notch up to z = {height}");
        assert_eq!(
            p.lattice.bonds.len() + expected.len(),
            plain.lattice.bonds.len()
        );
    }
    // Through a layer of nuclei (the plane z = 2.5) the notch separates no bond's nuclei.
    let mut config = box_3d(6, 0.0);
    config.notch = vec![NotchConfig::Rectangle(rect(
        [0.0, 0.0, 2.5],
        [3.0, 0.0, 0.0],
        [0.0, 6.0, 0.0],
    ))];
    assert!(Problem::build(&config).unwrap().notch_bonds.is_empty());
}

fn notched_3d() -> RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/configs/notched-3d.toml");
    RunConfig::from_file(&path).unwrap()
}

/// The shipped 3D specimen at 6³ (`--cells 6,6,6`): the cut bonds are those of a brute-force
/// count, the first system's stiffness is the plain one minus them, and a short run stores
/// none of them and draws the notch.
#[test]
fn a_3d_notch_removes_its_bonds_before_the_first_system() {
    let mut config = notched_3d();
    config.scale_cells(&[6, 6, 6]).unwrap();
    let NotchConfig::Rectangle(n) = config.notch[0].clone() else {
        panic!("the 3D specimen's notch is a rectangle")
    };
    assert_eq!(
        n.corner,
        vec![0.0, 0.0, 3.0],
        "the notch scales with the box"
    );
    assert_eq!(n.edges, vec![vec![1.5, 0.0, 0.0], vec![0.0, 6.0, 0.0]]);
    let mut plain_config = config.clone();
    plain_config.notch.clear();
    let plain = Problem::build(&plain_config).unwrap();
    let notched = Problem::build(&config).unwrap();
    assert_eq!(notched.lattice.nuclei, plain.lattice.nuclei);
    let expected: BTreeSet<(u32, u32)> = plain
        .lattice
        .bonds
        .iter()
        .filter(|b| {
            let nuclei = &plain.lattice.nuclei;
            crosses_rect(&n, nuclei[b.i as usize], nuclei[b.j as usize])
        })
        .map(|b| (b.i, b.j))
        .collect();
    assert!(expected.len() >= 6, "{} bonds cut", expected.len());
    let removed = pairs(&notched.notch_bonds);
    assert_eq!(removed, expected);
    assert_eq!(
        notched.lattice.bonds.len() + expected.len(),
        plain.lattice.bonds.len()
    );

    // K⁰ of the notched problem is the plain K⁰ with the cut bonds' removals applied.
    let mut k = plain.stiffness(&vec![true; plain.lattice.bonds.len()]);
    for (b, bond) in plain.lattice.bonds.iter().enumerate() {
        if expected.contains(&(bond.i, bond.j)) {
            k.add_sym_block(&plain.removal(b)).unwrap();
        }
    }
    let k_notched = notched.stiffness(&vec![true; notched.lattice.bonds.len()]);
    let (a, b) = (entries(&k), entries(&k_notched));
    let tol = 1e-12 * b.values().fold(0.0f64, |m, v| m.max(v.abs()));
    for (key, &v) in &b {
        let w = a.get(key).copied().unwrap_or(0.0);
        assert!(
            (v - w).abs() <= tol,
            "K{key:?}: notched {v}, plain − cut {w}"
        );
    }
    assert!(
        a.iter()
            .all(|(key, w)| b.contains_key(key) || w.abs() <= tol)
    );

    config.loading.max_steps = 3;
    let out = scratch("specimen-3d.h5");
    let options = RunOptions::new("direct".parse::<SolverChoice>().unwrap(), out.clone());
    assert_eq!(run(&config, &options).unwrap().steps, 3);
    let (meta, mesh, _, _) = read_results(&out).unwrap();
    assert_eq!(mesh.bonds.len(), notched.lattice.bonds.len());
    let stored: RunConfig = toml::from_str(&meta.config_toml).unwrap();
    assert_eq!(stored.notch, config.notch);
    for &[i, j] in &mesh.bonds {
        let (xi, xj) = (mesh.nuclei[i as usize], mesh.nuclei[j as usize]);
        assert!(
            !crosses_rect(&n, xi, xj),
            "stored bond {i}-{j} crosses the notch"
        );
    }

    // `crack vtk` draws it as one quadrilateral.
    let dir = scratch("specimen-3d-vtk");
    crack_driver::vtk::write_vtk(&out, &dir, Some(1)).unwrap();
    let text = std::fs::read_to_string(dir.join("notch.vtu")).unwrap();
    let xml = roxmltree::Document::parse(&text).unwrap();
    let piece = xml.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
    assert_eq!(piece.attribute("NumberOfPoints"), Some("4"));
    assert_eq!(piece.attribute("NumberOfCells"), Some("1"));
    assert!(text.contains("1.5 6 3"), "{text}");
}

#[test]
fn bad_3d_notch_values_are_named() {
    let good = rect([0.0, 0.0, 3.0], [2.0, 0.0, 0.0], [0.0, 6.0, 0.0]);
    let check = |edit: &dyn Fn(&mut RectangleNotch), needles: &[&str]| {
        let mut c = box_3d(6, 1.0);
        let mut n = good.clone();
        edit(&mut n);
        c.notch = vec![NotchConfig::Rectangle(n)];
        let msg = c.validate().unwrap_err().to_string();
        for needle in needles {
            assert!(msg.contains(needle), "expected `{needle}` in: {msg}");
        }
    };
    check(
        &|n| n.edges[1] = vec![0.0, 0.0, 0.0],
        &["notch[0].edges[1]", "no length"],
    );
    check(
        &|n| n.edges[1] = vec![-3.0, 0.0, 0.0],
        &["notch[0].edges", "parallel"],
    );
    check(&|n| n.edges[0] = vec![0.0, 1.0, 0.0], &["parallel"]);
    check(
        &|n| n.corner = vec![0.0, 3.0],
        &["notch[0].corner", "3 finite"],
    );
    check(&|n| n.corner[2] = f64::NAN, &["notch[0].corner"]);
    check(
        &|n| n.edges.truncate(1),
        &["notch[0].edges has 1 entries, expected 2"],
    );
    check(&|n| n.edges.push(vec![0.0, 0.0, 1.0]), &["expected 2"]);
    check(
        &|n| n.edges[0] = vec![2.0, 0.0],
        &["notch[0].edges[0]", "3 finite"],
    );
    check(&|n| n.edges[1][1] = f64::INFINITY, &["notch[0].edges[1]"]);
    check(
        &|n| n.corner[0] = -0.5,
        &["notch[0].corner", "outside the box"],
    );
    check(
        &|n| n.edges[1][1] = 6.5,
        &["notch[0].corner + edges[0] + edges[1]", "outside the box"],
    );
    check(
        &|n| n.edges[0][0] = 6.5,
        &["notch[0].corner + edges[0] =", "outside the box"],
    );

    // A notch of the other dimension: refused either way, naming the keys to use.
    let mut c = box_3d(6, 1.0);
    c.notch = vec![notch([0.0, 3.0], [2.0, 3.0])];
    let msg = c.validate().unwrap_err().to_string();
    assert!(
        msg.contains("notch[0]") && msg.contains("2D only") && msg.contains("corner"),
        "{msg}"
    );
    let mut c = box_config(10, 8, 1.0);
    c.notch = vec![NotchConfig::Rectangle(good.clone())];
    let msg = c.validate().unwrap_err().to_string();
    assert!(
        msg.contains("notch[0]") && msg.contains("3D only") && msg.contains("from"),
        "{msg}"
    );

    // The TOML forms: both kinds mixed, one key missing, a misspelt key.
    let base = box_3d(6, 1.0).to_toml();
    for (table, needle) in [
        (
            "corner = [0.0, 0.0, 3.0]\nedges = [[2.0, 0.0, 0.0], [0.0, 6.0, 0.0]]\nto = [1.0, 1.0]",
            "mixed",
        ),
        ("corner = [0.0, 0.0, 3.0]", "needs `edges`"),
        (
            "edges = [[2.0, 0.0, 0.0], [0.0, 6.0, 0.0]]",
            "needs `corner`",
        ),
        (
            "corner = [0.0, 0.0, 3.0]\nedge = [[2.0, 0.0, 0.0], [0.0, 6.0, 0.0]]",
            "unknown field `edge`",
        ),
    ] {
        let text = format!("{base}\n[[notch]]\n{table}\n");
        let msg = toml::from_str::<RunConfig>(&text).unwrap_err().to_string();
        assert!(msg.contains(needle), "expected `{needle}` in: {msg}");
    }
    let text = format!(
        "{base}\n[[notch]]\ncorner = [0.0, 0.0, 3.0]\nedges = [[2.0, 0.0, 0.0], [0.0, 6.0, 0.0]]\n"
    );
    let c: RunConfig = toml::from_str(&text).unwrap();
    assert_eq!(c.notch, vec![NotchConfig::Rectangle(good)]);
    c.validate().unwrap();
    let back: RunConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(back, c);
}

/// `--cells` maps the box affinely: the corner and the edges scale per axis, and the
/// notch still separates the same particles of a regular grid.
#[test]
fn resizing_the_box_scales_a_3d_notch() {
    let mut c = box_3d(6, 0.0);
    c.notch = vec![NotchConfig::Rectangle(rect(
        [3.0, 0.0, 0.0],
        [0.0, 6.0, 0.0],
        [0.0, 0.0, 2.0],
    ))];
    let before = Problem::build(&c).unwrap().notch_bonds.len();
    c.scale_cells(&[12, 6, 3]).unwrap();
    c.validate().unwrap();
    let NotchConfig::Rectangle(n) = &c.notch[0] else {
        panic!("still a rectangle")
    };
    assert_eq!(n.corner, vec![6.0, 0.0, 0.0]);
    assert_eq!(n.edges, vec![vec![0.0, 6.0, 0.0], vec![0.0, 0.0, 1.0]]);
    // Rows of 6 in y, the one layer below z = 1 of the 3 (z centres 0.5, 1.5, 2.5): 6 bonds,
    // where 12 = 6 × 2 layers were cut before.
    assert_eq!(before, 12);
    assert_eq!(Problem::build(&c).unwrap().notch_bonds.len(), 6);
}
