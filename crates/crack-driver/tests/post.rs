//! Tests of the post-processing (`crack_driver::vtk`, `crack_driver::plot`) on synthetic
//! result files: square and cubic grids with a known breaking sequence.
//!
//! The VTK files are parsed as XML (roxmltree) and checked for internal consistency (the
//! counts of the `Piece` element against every data array) and against the HDF5 content
//! (particles, intact bonds, broken bonds, displacement). The PNG files are checked for the
//! PNG signature and the size in their `IHDR` chunk.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

use crack_driver::config::RunConfig;
use crack_driver::facets::FacetShape;
use crack_driver::plot;
use crack_driver::results::{
    FinalState, MeshData, ResultWriter, RunMeta, StepRecord, read_results,
};
use crack_driver::run::{RunOptions, run as run_problem};
use crack_driver::vtk::{self, VtkError};

/// A fresh, empty directory for one test under Cargo's per-target scratch directory.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("post-tests")
        .join(name);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// A grid lattice of `n` particles per axis with unit spacing, bonds between axis
/// neighbours, and the facet of each bond at its midpoint (normal along the bond, measure
/// 1: the Voronoi tessellation of the grid).
fn grid(dim: usize, n: usize) -> MeshData {
    let count = n.pow(dim as u32);
    let coord = |i: usize| -> [usize; 3] {
        let mut c = [0; 3];
        let mut r = i;
        for c in c.iter_mut().take(dim) {
            *c = r % n;
            r /= n;
        }
        c
    };
    let mut mesh = MeshData::default();
    for i in 0..count {
        let c = coord(i);
        mesh.nuclei.push(c.map(|x| x as f64));
        mesh.cell_measure.push(1.0);
        let mut stride = 1;
        for axis in 0..dim {
            if c[axis] + 1 < n {
                let j = i + stride;
                mesh.bonds.push([i as u32, j as u32]);
                let mut centroid = c.map(|x| x as f64);
                centroid[axis] += 0.5;
                let mut normal = [0.0; 3];
                normal[axis] = 1.0;
                mesh.facet_measure.push(1.0);
                mesh.facet_centroid.push(centroid);
                mesh.facet_normal.push(normal);
            }
            stride *= n;
        }
    }
    mesh
}

struct Run {
    path: PathBuf,
    mesh: MeshData,
    final_state: FinalState,
}

/// Writes a result file of `grid(dim, n)` whose steps break `order` in turn; with
/// `extra = Some(b)`, the last step also breaks bond `b` (monotonic loading, n_broken = 2),
/// which only `/final/broken` records.
fn run(dir: &Path, dim: usize, n: usize, order: &[usize], extra: Option<usize>) -> Run {
    let mesh = grid(dim, n);
    let meta = RunMeta {
        problem: "grid".into(),
        dim: dim as u32,
        algorithm: if extra.is_some() {
            "monotonic"
        } else {
            "elastic-prediction"
        }
        .into(),
        ..RunMeta::default()
    };
    let q = if dim == 2 { 3 } else { 6 };
    let p = mesh.nuclei.len();
    let path = dir.join("run.h5");
    let mut writer = ResultWriter::create(&path, &meta, &mesh, 0).unwrap();
    let mut broken = vec![0u8; mesh.bonds.len()];
    for (k, &b) in order.iter().enumerate() {
        broken[b] = 1;
        let last = k + 1 == order.len();
        let n_broken = if last && extra.is_some() { 2 } else { 1 };
        let step = StepRecord {
            broken_bond: b as u32,
            load_factor: 1.0 + k as f64,
            force: 10.0 - k as f64 * 0.01,
            displacement: 0.1 * (k + 1) as f64,
            iterations: 20 + (k % 7) as u32,
            solve_time: 1e-3,
            rel_residual: 1e-9,
            n_broken,
            update_time: 0.0,
            criterion_time: 2e-4,
            step_time: 1.5e-3,
        };
        writer
            .push(step, || FinalState {
                displacement: vec![0.0; p * q],
                broken: broken.clone(),
                status: "running".into(),
                fragments: vec![],
            })
            .unwrap();
    }
    if let Some(b) = extra {
        broken[b] = 1;
    }
    let final_state = FinalState {
        // Particle i, dof j: a value that tells both apart.
        displacement: (0..p * q)
            .map(|k| (k / q) as f64 + 0.1 * (k % q) as f64)
            .collect(),
        broken,
        status: "max-steps".into(),
        fragments: vec![],
    };
    writer.finish(&final_state).unwrap();
    Run {
        path,
        mesh,
        final_state,
    }
}

/// A parsed `.vtu` file.
#[derive(Debug)]
struct Vtu {
    points: usize,
    cells: usize,
    coords: Vec<f64>,
    connectivity: Vec<usize>,
    offsets: Vec<usize>,
    types: Vec<u8>,
    point_data: Vec<(String, usize, Vec<f64>)>,
    cell_data: Vec<(String, usize, Vec<f64>)>,
}

impl Vtu {
    fn cell(&self, name: &str) -> &[f64] {
        &self.cell_data.iter().find(|a| a.0 == name).unwrap().2
    }

    fn point(&self, name: &str) -> &[f64] {
        &self.point_data.iter().find(|a| a.0 == name).unwrap().2
    }

    /// The points of cell `k`.
    fn cell_points(&self, k: usize) -> Vec<[f64; 3]> {
        let start = if k == 0 { 0 } else { self.offsets[k - 1] };
        self.connectivity[start..self.offsets[k]]
            .iter()
            .map(|&p| std::array::from_fn(|a| self.coords[3 * p + a]))
            .collect()
    }
}

fn numbers(node: roxmltree::Node<'_, '_>) -> Vec<f64> {
    node.text()
        .unwrap_or("")
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .unwrap_or_else(|_| panic!("not a number: {t:?}"))
        })
        .collect()
}

fn child<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str) -> roxmltree::Node<'a, 'i> {
    node.children()
        .find(|c| c.has_tag_name(tag))
        .unwrap_or_else(|| panic!("no <{tag}> in <{}>", node.tag_name().name()))
}

fn arrays(node: roxmltree::Node<'_, '_>, per: usize, what: &str) -> Vec<(String, usize, Vec<f64>)> {
    node.children()
        .filter(|c| c.has_tag_name("DataArray"))
        .map(|a| {
            let name = a.attribute("Name").expect("named DataArray").to_owned();
            let comps: usize = a.attribute("NumberOfComponents").unwrap().parse().unwrap();
            let v = numbers(a);
            assert_eq!(
                v.len(),
                per * comps,
                "{what} array {name}: {} values",
                v.len()
            );
            (name, comps, v)
        })
        .collect()
}

/// Parses a `.vtu` file and checks that its counts agree with every array in it.
fn read_vtu(path: &Path) -> Vtu {
    let text = fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text)
        .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
    let root = doc.root_element();
    assert!(root.has_tag_name("VTKFile"));
    assert_eq!(root.attribute("type"), Some("UnstructuredGrid"));
    let piece = child(child(root, "UnstructuredGrid"), "Piece");
    let points: usize = piece.attribute("NumberOfPoints").unwrap().parse().unwrap();
    let cells: usize = piece.attribute("NumberOfCells").unwrap().parse().unwrap();

    let pts = child(child(piece, "Points"), "DataArray");
    assert_eq!(pts.attribute("NumberOfComponents"), Some("3"));
    let coords = numbers(pts);
    assert_eq!(coords.len(), 3 * points, "{}: Points", path.display());

    let c = child(piece, "Cells");
    let get = |name: &str| {
        c.children()
            .find(|a| a.attribute("Name") == Some(name))
            .map(numbers)
            .unwrap_or_else(|| panic!("no {name} array"))
    };
    let connectivity: Vec<usize> = get("connectivity").iter().map(|&x| x as usize).collect();
    let offsets: Vec<usize> = get("offsets").iter().map(|&x| x as usize).collect();
    let types: Vec<u8> = get("types").iter().map(|&x| x as u8).collect();
    assert_eq!(offsets.len(), cells, "{}: offsets", path.display());
    assert_eq!(types.len(), cells, "{}: types", path.display());
    assert_eq!(offsets.last().copied().unwrap_or(0), connectivity.len());
    assert!(offsets.windows(2).all(|w| w[0] < w[1]), "offsets increase");
    assert!(
        connectivity.iter().all(|&i| i < points),
        "connectivity in range"
    );

    let point_data = arrays(child(piece, "PointData"), points, "point");
    let cell_data = arrays(child(piece, "CellData"), cells, "cell");
    Vtu {
        points,
        cells,
        coords,
        connectivity,
        offsets,
        types,
        point_data,
        cell_data,
    }
}

fn bond_set(v: &Vtu) -> BTreeSet<usize> {
    v.cell("bond").iter().map(|&b| b as usize).collect()
}

fn broken_set(r: &Run) -> BTreeSet<usize> {
    (0..r.final_state.broken.len())
        .filter(|&b| r.final_state.broken[b] != 0)
        .collect()
}

/// The checks shared by 2D and 3D on the snapshot files.
fn check_snapshot(dir: &Path, r: &Run, dim: usize) {
    let p = r.mesh.nuclei.len();
    let q = r.final_state.displacement.len() / p;
    let broken = broken_set(r);

    let parts = read_vtu(&dir.join("particles.vtu"));
    assert_eq!((parts.points, parts.cells), (p, p));
    assert!(parts.types.iter().all(|&t| t == 1), "vertex cells");
    let u = parts.point("displacement");
    let rot = parts.point("rotation");
    for i in 0..p {
        let h5 = &r.final_state.displacement[i * q..(i + 1) * q];
        for a in 0..dim {
            assert_eq!(u[3 * i + a], h5[a], "particle {i} translation {a}");
        }
        if dim == 2 {
            assert_eq!(&u[3 * i + 2..3 * i + 3], &[0.0]);
            assert_eq!(&rot[3 * i..3 * i + 3], &[0.0, 0.0, h5[2]]);
        } else {
            assert_eq!(&rot[3 * i..3 * i + 3], &h5[3..6]);
        }
        for a in 0..3 {
            assert_eq!(parts.coords[3 * i + a], r.mesh.nuclei[i][a]);
        }
    }
    assert_eq!(parts.point("cell_measure"), r.mesh.cell_measure.as_slice());

    let bonds = read_vtu(&dir.join("bonds.vtu"));
    assert_eq!(bonds.points, p);
    assert_eq!(bonds.cells, r.mesh.bonds.len() - broken.len());
    assert!(bonds.types.iter().all(|&t| t == 3), "line cells");
    let intact = bond_set(&bonds);
    assert!(intact.is_disjoint(&broken));
    for (k, &b) in bonds.cell("bond").iter().enumerate() {
        let [i, j] = r.mesh.bonds[b as usize];
        assert_eq!(
            &bonds.connectivity[2 * k..2 * k + 2],
            &[i as usize, j as usize]
        );
    }

    let cracks = read_vtu(&dir.join("cracks.vtu"));
    assert_eq!(cracks.cells, broken.len());
    assert_eq!(bond_set(&cracks), broken);
    let corners = if dim == 2 { 2 } else { 6 };
    assert_eq!(cracks.points, corners * broken.len());
    let ty = if dim == 2 { 3 } else { 7 };
    assert!(cracks.types.iter().all(|&t| t == ty));
    // Each stand-in is centred on its facet's centroid.
    for (k, &b) in cracks.cell("bond").iter().enumerate() {
        let c = r.mesh.facet_centroid[b as usize];
        for a in 0..3 {
            let mean: f64 = (0..corners)
                .map(|m| cracks.coords[3 * (corners * k + m) + a])
                .sum::<f64>()
                / corners as f64;
            assert!((mean - c[a]).abs() < 1e-12, "facet {b} centre");
        }
    }
}

#[test]
fn vtk_2d_snapshot_and_series() {
    let dir = scratch("vtk2d");
    // A 20×20 grid has 760 bonds; 450 steps give a stride of 3 and 150 frames.
    let order: Vec<usize> = (0..450).map(|k| (k * 7) % 760).collect();
    assert_eq!(order.iter().collect::<BTreeSet<_>>().len(), 450);
    let r = run(&dir, 2, 20, &order, None);
    let out = dir.join("vtk");
    let s = vtk::write_vtk(&r.path, &out, None).unwrap();
    assert_eq!(s.dim, 2);
    assert_eq!(s.particles, 400);
    assert_eq!(s.broken_bonds, 450);
    assert_eq!(s.intact_bonds, 760 - 450);
    assert_eq!((s.stride, s.frames, s.step), (3, 150, 450));
    check_snapshot(&out, &r, 2);

    // Segment ends: centroid ± t/2 with t the normal turned by 90°.
    let cracks = read_vtu(&out.join("cracks.vtu"));
    let b0 = cracks.cell("bond")[0] as usize;
    let (c, n) = (r.mesh.facet_centroid[b0], r.mesh.facet_normal[b0]);
    assert_eq!(
        &cracks.coords[..6],
        &[
            c[0] + 0.5 * n[1],
            c[1] - 0.5 * n[0],
            0.0,
            c[0] - 0.5 * n[1],
            c[1] + 0.5 * n[0],
            0.0
        ]
    );
    // break_step is the 1-based position in the breaking order.
    for (k, &b) in cracks.cell("bond").iter().enumerate() {
        let pos = order.iter().position(|&x| x == b as usize).unwrap();
        assert_eq!(cracks.cell("break_step")[k], (pos + 1) as f64);
    }

    // The series: every frame listed exists and holds the first K bonds of the order.
    let pvd = fs::read_to_string(out.join("crack.pvd")).unwrap();
    let doc = roxmltree::Document::parse(&pvd).unwrap();
    let sets: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("DataSet"))
        .collect();
    assert_eq!(sets.len(), 150);
    for ds in &sets {
        let k: usize = ds.attribute("timestep").unwrap().parse().unwrap();
        assert_eq!(k % 3, 0);
        let file = ds.attribute("file").unwrap();
        assert_eq!(file, format!("cracks_{k:04}.vtu"));
        let frame = read_vtu(&out.join(file));
        let expected: BTreeSet<usize> = order[..k].iter().copied().collect();
        assert_eq!(bond_set(&frame), expected, "frame {k}");
    }
    assert_eq!(sets.last().unwrap().attribute("timestep"), Some("450"));
    let n_files = fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("cracks_")
        })
        .count();
    assert_eq!(n_files, 150);
}

#[test]
fn vtk_3d_snapshot() {
    let dir = scratch("vtk3d");
    // A 4×4×4 grid has 144 bonds. Cut the top layer z = 3 off: its 16 vertical bonds.
    let mesh = grid(3, 4);
    let order: Vec<usize> = (0..mesh.bonds.len())
        .filter(|&b| mesh.facet_normal[b][2] == 1.0 && mesh.facet_centroid[b][2] == 2.5)
        .collect();
    assert_eq!(order.len(), 16);
    let r = run(&dir, 3, 4, &order, None);
    let out = dir.join("vtk");
    let s = vtk::write_vtk(&r.path, &out, None).unwrap();
    assert_eq!((s.particles, s.broken_bonds, s.intact_bonds), (64, 16, 128));
    assert_eq!((s.stride, s.frames), (1, 16));
    check_snapshot(&out, &r, 3);
    // The top layer is now a fragment of its own.
    let parts = read_vtu(&out.join("particles.vtu"));
    for (i, &f) in parts.point("fragment").iter().enumerate() {
        let top = r.mesh.nuclei[i][2] == 3.0;
        assert_eq!(f, if top { 1.0 } else { 0.0 }, "particle {i}");
    }
    // Hexagons lie in the facet plane z = 2.5.
    let cracks = read_vtu(&out.join("cracks.vtu"));
    assert!(cracks.coords.chunks(3).all(|p| (p[2] - 2.5).abs() < 1e-12));
}

#[test]
fn vtk_monotonic_last_frame_uses_final_broken() {
    let dir = scratch("vtk-monotonic");
    let order = [5usize, 9, 13];
    let r = run(&dir, 2, 6, &order, Some(30));
    let out = dir.join("vtk");
    let s = vtk::write_vtk(&r.path, &out, None).unwrap();
    assert_eq!((s.broken_bonds, s.frames), (4, 3));
    check_snapshot(&out, &r, 2);
    let last = read_vtu(&out.join("cracks_0003.vtu"));
    assert_eq!(bond_set(&last), BTreeSet::from([5, 9, 13, 30]));
    let steps: Vec<f64> = last.cell("break_step").to_vec();
    assert_eq!(
        steps,
        vec![1.0, 2.0, 3.0, -1.0],
        "bond 30's step is unknown"
    );
    let before = read_vtu(&out.join("cracks_0002.vtu"));
    assert_eq!(bond_set(&before), BTreeSet::from([5, 9]));
}

#[test]
fn vtk_single_step() {
    let dir = scratch("vtk-step");
    let order = [3usize, 4, 8, 20];
    let r = run(&dir, 2, 5, &order, None);
    let out = dir.join("vtk");
    let s = vtk::write_vtk(&r.path, &out, Some(2)).unwrap();
    assert_eq!((s.step, s.broken_bonds, s.frames), (2, 2, 0));
    assert!(!out.join("crack.pvd").exists());
    assert_eq!(s.files.len(), 3);
    let cracks = read_vtu(&out.join("cracks.vtu"));
    assert_eq!(bond_set(&cracks), BTreeSet::from([3, 4]));
    let bonds = read_vtu(&out.join("bonds.vtu"));
    assert_eq!(bonds.cells, r.mesh.bonds.len() - 2);

    let s0 = vtk::write_vtk(&r.path, &out, Some(0)).unwrap();
    assert_eq!(s0.broken_bonds, 0);
    let cracks = read_vtu(&out.join("cracks.vtu"));
    assert_eq!((cracks.points, cracks.cells), (0, 0));

    match vtk::write_vtk(&r.path, &out, Some(5)) {
        Err(VtkError::StepOutOfRange { step: 5, steps: 4 }) => {}
        other => panic!("expected StepOutOfRange, got {other:?}"),
    }
    assert!(matches!(
        vtk::write_vtk(&dir.join("missing.h5"), &out, None),
        Err(VtkError::Results(_))
    ));
}

/// Checks the PNG signature and returns the width and height of the `IHDR` chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = fs::read(path).unwrap();
    assert!(
        bytes.len() > 1000,
        "{}: {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn curve_plots() {
    let dir = scratch("plots");
    let a: Vec<(f64, f64)> = (0..300)
        .map(|k| (0.01 * k as f64, (0.01 * k as f64).sin()))
        .collect();
    let b = [(0.0, 0.0), (1.0, 0.5), (2.0, f64::NAN), (2.5, 0.2)];
    let path = dir.join("fd.png");
    plot::force_displacement(&[("run a", &a), ("run b", &b)], &path, "P0 force").unwrap();
    assert_eq!(png_size(&path), plot::PLOT_SIZE);

    let it1 = [40.0, 38.0, 41.0, 39.0];
    let it2 = [40.0, 12.0, 10.0, 9.0];
    let path = dir.join("iterations.png");
    plot::per_system(
        &[("PCG", &it1), ("recycled", &it2)],
        &path,
        "P0",
        "iterations",
    )
    .unwrap();
    assert_eq!(png_size(&path), plot::PLOT_SIZE);

    // Zeros and negatives are dropped on log axes; an empty series is fine.
    let res: Vec<(f64, f64)> = (0..50).map(|k| (k as f64, 10f64.powi(-k / 5))).collect();
    let bad = [(0.0, 0.0), (1.0, -1.0)];
    for (lx, ly) in [(false, true), (true, true), (true, false), (false, false)] {
        let path = dir.join(format!("log-{lx}-{ly}.png"));
        plot::xy_log(
            &[("res", &res), ("bad", &bad), ("empty", &[])],
            &path,
            "residual",
            "iteration",
            "relative residual",
            lx,
            ly,
        )
        .unwrap();
        assert_eq!(png_size(&path), plot::PLOT_SIZE);
    }

    // Nothing to draw at all still gives a figure.
    let path = dir.join("empty.png");
    plot::per_system(&[], &path, "nothing", "y").unwrap();
    assert_eq!(png_size(&path), plot::PLOT_SIZE);
}

#[test]
fn crack_pictures() {
    let dir = scratch("crack-pictures");
    let mesh = grid(2, 12);
    // A horizontal crack through the middle: the vertical bonds crossing y = 5.5.
    let order: Vec<usize> = (0..mesh.bonds.len())
        .filter(|&b| mesh.facet_normal[b][1] == 1.0 && mesh.facet_centroid[b][1] == 5.5)
        .collect();
    let r = run(&dir, 2, 12, &order, None);
    let png = dir.join("crack2d.png");
    plot::crack_picture(&r.path, &png).unwrap();
    let (w, h) = png_size(&png);
    assert!(w >= 900 && h >= 900, "{w}×{h}");

    let dir3 = scratch("crack-pictures-3d");
    let r = run(&dir3, 3, 5, &[0, 7, 30, 44], None);
    let png = dir3.join("crack3d.png");
    plot::crack_picture(&r.path, &png).unwrap();
    assert_eq!(png_size(&png), plot::CRACK_3D_SIZE);
    // Without a configuration the facets are stand-ins, drawn all the same.
    let files = plot::crack_pictures(&r.path, &dir3.join("all")).unwrap();
    assert_eq!(files.len(), 3);

    assert!(matches!(
        plot::crack_picture(&dir.join("missing.h5"), &png),
        Err(plot::PlotError::Results(_))
    ));
    // An unwritable PNG path is an error, not a panic.
    assert!(matches!(
        plot::crack_picture(&r.path, &dir.join("no-dir").join("x.png")),
        Err(plot::PlotError::Draw { .. })
    ));
}

/// The RGB pixels of a PNG file.
fn png_pixels(path: &Path) -> Vec<[u8; 3]> {
    let decoder = png::Decoder::new(fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{}: {:?}", path.display(), info.color_type);
    buf[..info.buffer_size()]
        .chunks(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| a[k] - b[k])
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Area and area centroid of a convex polygon, by the triangle fan from its first vertex.
fn polygon_area(p: &[[f64; 3]]) -> (f64, [f64; 3]) {
    let (mut area, mut c) = (0.0, [0.0; 3]);
    for k in 1..p.len() - 1 {
        let (u, v) = (sub(p[k], p[0]), sub(p[k + 1], p[0]));
        let t = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        let a = 0.5 * norm(t);
        for d in 0..3 {
            c[d] += a * (p[0][d] + p[k][d] + p[k + 1][d]) / 3.0;
        }
        area += a;
    }
    (area, c.map(|x| x / area))
}

/// A real 3D run, PB at 6³ cells to failure: the crack cells of the VTK files are the
/// Voronoi facets of the broken bonds, and the crack pictures are drawn.
#[test]
fn pb_run_gives_voronoi_crack_facets_and_pictures() {
    let dir = scratch("pb-facets");
    let mut config = RunConfig::builtin("pb").unwrap();
    config.scale_cells(&[6, 6, 6]).unwrap();
    let h5 = dir.join("pb.h5");
    let options = RunOptions::new("direct-update".parse().unwrap(), h5.clone());
    run_problem(&config, &options).unwrap();
    let (meta, mesh, steps, final_state) = read_results(&h5).unwrap();
    assert_eq!(meta.dim, 3);
    // The stored mesh is the one its configuration generates: the lattice is deterministic.
    let p = &config.problem;
    let spec = lattice_mesh::BoxSpec {
        dim: 3,
        cells: [p.cells[0], p.cells[1], p.cells[2]],
        h: p.h,
        disorder: p.disorder,
        seed: p.seed,
    };
    let lattice = lattice_mesh::generate(&spec).unwrap();
    assert_eq!(lattice.nuclei, mesh.nuclei);
    let pairs: Vec<[u32; 2]> = lattice.bonds.iter().map(|b| [b.i, b.j]).collect();
    assert_eq!(pairs, mesh.bonds);

    let out = dir.join("vtk");
    let s = vtk::write_vtk(&h5, &out, None).unwrap();
    assert_eq!(s.facets, FacetShape::Voronoi);
    let broken: Vec<usize> = (0..mesh.bonds.len())
        .filter(|&b| final_state.broken[b] != 0)
        .collect();
    assert!(broken.len() > 20, "{} broken bonds", broken.len());
    let cracks = read_vtu(&out.join("cracks.vtu"));
    assert_eq!(cracks.cells, broken.len());
    assert!(cracks.types.iter().all(|&t| t == 7), "VTK_POLYGON cells");
    let extent = [6.0 * p.h; 3];
    let tol = 1e-9 * p.h;
    for (k, &b) in cracks.cell("bond").iter().enumerate() {
        let b = b as usize;
        let polygon = cracks.cell_points(k);
        assert!(polygon.len() >= 3);
        let (area, centroid) = polygon_area(&polygon);
        let measure = mesh.facet_measure[b];
        assert!(
            (area - measure).abs() <= 1e-9 * measure,
            "bond {b}: polygon area {area}, facet_measure {measure} (relative 1e-9)"
        );
        assert!(
            norm(sub(centroid, mesh.facet_centroid[b])) <= tol,
            "bond {b}: centroid {centroid:?}, stored {:?}",
            mesh.facet_centroid[b]
        );
        let [i, j] = mesh.bonds[b].map(|x| x as usize);
        for v in &polygon {
            let (di, dj) = (norm(sub(*v, mesh.nuclei[i])), norm(sub(*v, mesh.nuclei[j])));
            assert!(
                (di - dj).abs() <= tol,
                "bond {b}: vertex {v:?} off the bisector"
            );
            assert!(
                (0..3).all(|d| (-tol..=extent[d] + tol).contains(&v[d])),
                "{v:?}"
            );
            // A Voronoi vertex of cells i and j: no nucleus is nearer (a stand-in hexagon
            // of the same area, centroid and plane fails here).
            let nearest = mesh
                .nuclei
                .iter()
                .map(|&x| norm(sub(*v, x)))
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest >= di - tol,
                "bond {b}: vertex {v:?} is nearer to another nucleus"
            );
        }
    }
    // After one step: the facet of the first step's bond alone.
    let one = dir.join("vtk-1");
    vtk::write_vtk(&h5, &one, Some(1)).unwrap();
    let first = read_vtu(&one.join("cracks.vtu"));
    assert_eq!(first.cell("bond"), &[f64::from(steps[0].broken_bond)]);
    assert_eq!(first.cell_points(0).len(), first.points);
    assert!(first.points >= 3);

    // The pictures: crack.png and the two cuts, each of the 3D size and coloured.
    let plots = dir.join("plots");
    let files = plot::crack_pictures(&h5, &plots).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["crack.png", "crack-cut-z.png", "crack-cut-x.png"]);
    for f in &files {
        assert_eq!(png_size(f), plot::CRACK_3D_SIZE, "{}", f.display());
        let (w, _) = plot::CRACK_3D_SIZE;
        // Coloured (not grey) pixels of the picture, left of the colour-bar strip: the
        // facets or their traces.
        let coloured = png_pixels(f)
            .iter()
            .enumerate()
            .filter(|(k, c)| {
                (*k as u32 % w) < w - 140 && c.iter().max().unwrap() - c.iter().min().unwrap() > 40
            })
            .count();
        let least = if names[0] == f.file_name().unwrap().to_string_lossy() {
            50_000
        } else {
            1_000
        };
        assert!(
            coloured > least,
            "{}: {coloured} coloured pixels, expected more than {least}",
            f.display()
        );
    }
    // An output directory that cannot be created is an error naming it.
    let blocker = dir.join("a-file");
    fs::write(&blocker, "not a directory").unwrap();
    match plot::crack_pictures(&h5, &blocker.join("plots")) {
        Err(e @ plot::PlotError::Io { .. }) => {
            assert!(e.to_string().contains("a-file/plots"), "{e}");
        }
        other => panic!("expected PlotError::Io, got {other:?}"),
    }
}

/// Post-processes a real result file: `CRACK_POST_RESULT=run.h5 cargo test -p crack-driver
/// --test post -- --ignored`, writing VTK files and pictures to `run-post/` beside it.
#[test]
#[ignore = "needs a result file in CRACK_POST_RESULT"]
fn real_result_file() {
    let Some(h5) = std::env::var_os("CRACK_POST_RESULT") else {
        panic!("set CRACK_POST_RESULT to a result file");
    };
    let h5 = PathBuf::from(h5);
    let out = h5.with_extension("post");
    let s = vtk::write_vtk(&h5, &out.join("vtk"), None).unwrap();
    println!("{s:?}");
    let (_, mesh, steps, final_state) = crack_driver::results::read_results(&h5).unwrap();
    let broken = final_state.broken.iter().filter(|&&b| b != 0).count();
    assert_eq!(s.broken_bonds, broken);
    assert_eq!(s.intact_bonds, mesh.bonds.len() - broken);
    let parts = read_vtu(&out.join("vtk").join("particles.vtu"));
    assert_eq!(parts.points, mesh.nuclei.len());
    let cracks = read_vtu(&out.join("vtk").join("cracks.vtu"));
    assert_eq!(cracks.cells, broken);
    plot::crack_picture(&h5, &out.join("crack.png")).unwrap();
    let fd: Vec<(f64, f64)> = steps.iter().map(|s| (s.displacement, s.force)).collect();
    plot::force_displacement(&[("run", &fd)], &out.join("fd.png"), "force-displacement").unwrap();
    let it: Vec<f64> = steps.iter().map(|s| s.iterations as f64).collect();
    plot::per_system(
        &[("run", &it)],
        &out.join("iterations.png"),
        "iterations",
        "iterations",
    )
    .unwrap();
    let res: Vec<(f64, f64)> = steps
        .iter()
        .enumerate()
        .map(|(i, s)| ((i + 1) as f64, s.rel_residual))
        .collect();
    plot::xy_log(
        &[("run", &res)],
        &out.join("residual.png"),
        "relative residual per step",
        "step",
        "relative residual",
        false,
        true,
    )
    .unwrap();
}
