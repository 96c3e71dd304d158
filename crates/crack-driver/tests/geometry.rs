//! Specimens that are not boxes (`[geometry]`) and geometric selectors: the particles'
//! measures against the shape's, the bonds against the box lattice's, the selectors
//! against a brute-force selection, bad shapes, selectors and supports rejected before
//! any solve with the problem named, and the L-panel's crack starting at its re-entrant
//! corner.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crack_driver::config::{RunConfig, Selection};
use crack_driver::error::DriverError;
use crack_driver::model::Problem;
use crack_driver::results::read_results;
use crack_driver::run::{RunOptions, SolverChoice, run};
use lattice_mesh::{BoxSpec, Primitive, Shape};

fn shipped(name: &str) -> RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/configs")
        .join(name);
    RunConfig::from_file(&path).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("geometry-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The box lattice of `config`, without its shape.
fn box_lattice(config: &RunConfig) -> lattice_mesh::Lattice {
    let p = &config.problem;
    let mut cells = [1u32; 3];
    cells[..p.dim].copy_from_slice(&p.cells);
    lattice_mesh::generate(&BoxSpec {
        dim: p.dim,
        cells,
        h: p.h,
        disorder: p.disorder,
        seed: p.seed,
    })
    .unwrap()
}

#[test]
fn the_shipped_shapes_have_the_measure_of_their_shape() {
    let pi = std::f64::consts::PI;
    // (file, exact measure, boundary length)
    let cases = [
        ("l-panel.toml", 40.0 * 40.0 - 20.0 * 20.0, 160.0),
        ("brazilian-disc.toml", pi * 19.5 * 19.5, 2.0 * pi * 19.5),
    ];
    for (file, exact, boundary) in cases {
        let config = shipped(file);
        let problem = Problem::build(&config).unwrap();
        let measure: f64 = problem.lattice.cell_measure.iter().sum();
        let h = config.problem.h;
        // Within a tenth of one layer of cells along the boundary.
        assert!(
            (measure - exact).abs() < 0.1 * h * boundary,
            "{file}: {measure} against {exact}"
        );
        for &x in &problem.lattice.nuclei {
            assert!(config.geometry.contains(x), "{file}: nucleus {x:?} outside");
        }
    }
}

#[test]
fn the_bonds_are_the_box_lattice_bonds_between_kept_particles() {
    let config = shipped("l-panel.toml");
    let problem = Problem::build(&config).unwrap();
    let full = box_lattice(&config);
    let key = |x: [f64; 3]| x.map(f64::to_bits);
    let kept: Vec<[u64; 3]> = problem.lattice.nuclei.iter().map(|&x| key(x)).collect();
    let index: std::collections::HashMap<[u64; 3], usize> =
        kept.iter().enumerate().map(|(k, &x)| (x, k)).collect();
    let expected: BTreeSet<(usize, usize)> = full
        .bonds
        .iter()
        .filter_map(|b| {
            let i = index.get(&key(full.nuclei[b.i as usize]))?;
            let j = index.get(&key(full.nuclei[b.j as usize]))?;
            Some((*i, *j))
        })
        .collect();
    let got: BTreeSet<(usize, usize)> = problem
        .lattice
        .bonds
        .iter()
        .map(|b| (b.i as usize, b.j as usize))
        .collect();
    assert_eq!(got, expected);
    // Nothing is left in the removed quadrant.
    let inside_cut = full
        .nuclei
        .iter()
        .filter(|x| x[0] > 20.0 && x[1] < 20.0)
        .count();
    assert_eq!(problem.lattice.len(), full.len() - inside_cut);
}

/// The loaded particles of a condition with `select` (the others hold the P0 box).
fn loaded_by(select: Selection) -> (Problem, Vec<bool>) {
    let mut config = RunConfig::builtin("p0").unwrap();
    config.scale_cells(&[16, 16]).unwrap();
    config.boundary.retain(|b| b.value == 0.0);
    config
        .boundary
        .push(crack_driver::config::BoundaryCondition {
            select: select.clone(),
            dofs: vec!["uy".into()],
            value: 1.0,
        });
    let problem = Problem::build(&config).unwrap();
    let loaded = problem.loaded_particle.clone();
    (problem, loaded)
}

#[test]
fn geometric_selectors_select_what_a_brute_force_test_selects() {
    let dist = |a: [f64; 3], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    type Brute = Box<dyn Fn([f64; 3]) -> bool>;
    let cases: Vec<(Selection, Brute)> = vec![
        (
            Selection::NearPoint {
                point: vec![8.0, 16.0],
                distance: 2.5,
            },
            Box::new(move |x| dist(x, [8.0, 16.0]) <= 2.5),
        ),
        (
            // The line y = x + 4 (normal (1, −1)/√2 through (0, 4)).
            Selection::NearPlane {
                point: vec![0.0, 4.0],
                normal: vec![3.0, -3.0],
                distance: 0.6,
            },
            Box::new(|x| ((x[0] - x[1] + 4.0) / 2f64.sqrt()).abs() <= 0.6),
        ),
        (
            Selection::NearSegment {
                from: vec![4.0, 12.0],
                to: vec![12.0, 12.0],
                distance: 1.0,
            },
            Box::new(move |x| {
                let t = ((x[0] - 4.0) / 8.0).clamp(0.0, 1.0);
                dist(x, [4.0 + 8.0 * t, 12.0]) <= 1.0
            }),
        ),
        (
            Selection::Inside(Primitive::Polygon {
                vertices: vec![vec![6.0, 10.0], vec![12.0, 10.0], vec![12.0, 15.0]],
            }),
            // Below the hypotenuse from (6, 10) to (12, 15), right of nothing, above y = 10.
            Box::new(|x| x[1] >= 10.0 && x[0] <= 12.0 && x[1] - 10.0 <= (x[0] - 6.0) * 5.0 / 6.0),
        ),
    ];
    for (select, brute) in cases {
        let (problem, loaded) = loaded_by(select.clone());
        let want: Vec<bool> = problem.lattice.nuclei.iter().map(|&x| brute(x)).collect();
        assert!(want.contains(&true), "{select:?} selects nothing here");
        // Conditions with value 0 elsewhere never overlap the loaded set in this box.
        assert_eq!(loaded, want, "{select:?}");
    }
}

fn build_error(config: &RunConfig) -> String {
    match Problem::build(config) {
        Ok(_) => panic!("the configuration was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_shapes_selectors_and_supports_are_named_before_any_solve() {
    let disc = |c: [f64; 2], r: f64| Primitive::Disc {
        center: c.to_vec(),
        radius: r,
    };
    // A shape outside the box.
    let mut c = shipped("brazilian-disc.toml");
    c.geometry = Shape {
        union: vec![disc([100.0, 100.0], 5.0)],
        difference: vec![],
    };
    let msg = build_error(&c);
    assert!(msg.contains("holds none of the 1600 nuclei"), "{msg}");
    // Two discs that do not touch: two pieces.
    c.geometry.union = vec![disc([8.0, 8.0], 5.0), disc([30.0, 30.0], 5.0)];
    assert!(matches!(
        Problem::build(&c),
        Err(DriverError::ShapeSplitsLattice { .. })
    ));
    // A negative radius, named with its place.
    c.geometry.union = vec![disc([20.0, 20.0], -1.0)];
    let msg = build_error(&c);
    assert!(
        msg.contains("geometry.union[0]: disc: radius = -1"),
        "{msg}"
    );
    // A selector that selects nothing.
    let mut c = shipped("l-panel.toml");
    c.boundary[1].select = Selection::NearPoint {
        point: vec![30.0, 10.0],
        distance: 1.0,
    };
    let msg = build_error(&c);
    assert!(
        msg.contains("boundary[1]") && msg.contains("matches no particle"),
        "{msg}"
    );
    // Supports that leave the panel free to slide along x.
    let mut c = shipped("l-panel.toml");
    c.boundary[0].dofs = vec!["uy".into()];
    let msg = build_error(&c);
    assert!(
        msg.contains("1 of the 3 rigid-body motions") && msg.contains("translation along x"),
        "{msg}"
    );
    // A selector with two keys, and one resized with two ratios.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/configs/l-panel.toml"),
    )
    .unwrap()
    .replace(
        "[boundary.select.near_point]",
        "[boundary.select]\nface = \"xmax\"\n[boundary.select.near_point]",
    );
    let msg = toml::from_str::<RunConfig>(&text).unwrap_err().to_string();
    assert!(msg.contains("not several"), "{msg}");
    let mut c = shipped("l-panel.toml");
    let msg = c.scale_cells(&[20, 40]).unwrap_err().to_string();
    assert!(msg.contains("same ratio on every axis"), "{msg}");
}

#[test]
fn the_l_panel_cracks_from_its_re_entrant_corner() {
    let mut config = shipped("l-panel.toml");
    config.scale_cells(&[20, 20]).unwrap();
    config.loading.max_steps = 3;
    let out = scratch("l-panel.h5");
    let options = RunOptions::new("direct".parse::<SolverChoice>().unwrap(), out.clone());
    run(&config, &options).unwrap();
    let (meta, mesh, steps, _) = read_results(&out).unwrap();
    assert_eq!(steps.len(), 3);
    // The corner of the scaled shape is at (10, 10); every early break lies within 2 h.
    for s in &steps {
        let c = mesh.facet_centroid[s.broken_bond as usize];
        let d = ((c[0] - 10.0).powi(2) + (c[1] - 10.0).powi(2)).sqrt();
        assert!(d <= 2.0, "bond {} broke at {c:?}", s.broken_bond);
    }
    // The stored configuration has the scaled shape.
    let stored: RunConfig = toml::from_str(&meta.config_toml).unwrap();
    assert_eq!(stored.geometry, config.geometry);
    assert_eq!(
        mesh.nuclei.len(),
        Problem::build(&config).unwrap().lattice.len()
    );
}

#[test]
fn the_brazilian_disc_splits_along_its_loaded_diameter() {
    let mut config = shipped("brazilian-disc.toml");
    assert_eq!(config.material.breaking, beam_fem::AxialRule::Tension);
    config.scale_cells(&[24, 24]).unwrap();
    config.loading.max_steps = 40;
    let out = scratch("disc.h5");
    let options = RunOptions::new("direct".parse::<SolverChoice>().unwrap(), out.clone());
    run(&config, &options).unwrap();
    let (_, mesh, steps, _) = read_results(&out).unwrap();
    assert_eq!(steps.len(), 40);
    // The disc's centre and radius after scaling: (12, 12), 11.7. The breaks lie in the
    // band of the loaded (vertical) diameter, and they are tensile: their facets face x.
    let mut off: Vec<f64> = steps
        .iter()
        .map(|s| (mesh.facet_centroid[s.broken_bond as usize][0] - 12.0).abs())
        .collect();
    off.sort_by(f64::total_cmp);
    assert!(
        off[off.len() / 2] < 0.2 * 11.7,
        "median |x − 12| = {}",
        off[off.len() / 2]
    );
    let facing_x = steps
        .iter()
        .filter(|s| mesh.facet_normal[s.broken_bond as usize][0].abs() > 0.5)
        .count();
    assert!(2 * facing_x > steps.len(), "{facing_x} of {}", steps.len());
}

#[test]
fn the_notched_beam_in_3d_cracks_at_its_notch_front() {
    let mut config = shipped("notched-beam-3d.toml");
    config.loading.max_steps = 10;
    let out = scratch("beam3d.h5");
    let options = RunOptions::new("direct".parse::<SolverChoice>().unwrap(), out.clone());
    run(&config, &options).unwrap();
    let (_, mesh, steps, _) = read_results(&out).unwrap();
    assert_eq!(steps.len(), 10);
    // The notch front is the line x = 20, z = 3 across the thickness.
    for s in &steps {
        let c = mesh.facet_centroid[s.broken_bond as usize];
        let d = ((c[0] - 20.0).powi(2) + (c[2] - 3.0).powi(2)).sqrt();
        assert!(d <= 2.0, "bond {} broke at {c:?}", s.broken_bond);
    }
}
