//! Property tests of the mesh parameters: any [`BoxSpec`], however wrong (zero, huge or
//! mismatched cell counts, NaN, infinite or negative `h` and disorder, a dimension other
//! than 2 or 3), gives a lattice or a clear [`MeshError`], never a panic; and every valid
//! small box gives a lattice whose cells tile the box (their measures sum to the box's).

use lattice_mesh::{Backend, BoxSpec, Lattice, MeshError, generate, generate_with};
use proptest::prelude::*;

/// Boxes with at most this many cells are generated; larger ones are only validated (a
/// valid large box is a legitimate, but slow, mesh).
const MAX_GENERATED: u64 = 400;

/// Relative tolerance of the sum of the cell measures against the box measure: the
/// summation error of a few hundred terms, far above round-off and far below one cell.
const MEASURE_TOLERANCE: f64 = 1e-9;

/// Cell counts: zero, small, large and the extremes of `u32`.
fn cell_count() -> impl Strategy<Value = u32> {
    prop_oneof![
        3 => 1u32..=12,
        1 => Just(0u32),
        1 => 1_000u32..=100_000,
        1 => prop_oneof![Just(u32::MAX), Just(u32::MAX / 2), Just(65_536u32)],
    ]
}

/// Cell sizes: ordinary ones, and the floats that break naive code.
fn cell_size() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 1e-3f64..1e3,
        1 => prop_oneof![
            Just(0.0),
            Just(-0.0),
            Just(-1.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(f64::MIN_POSITIVE),
            Just(f64::MAX),
            Just(1e-300),
            Just(1e300),
            // The ends of the accepted range.
            Just(lattice_mesh::H_RANGE.0),
            Just(lattice_mesh::H_RANGE.1),
        ],
        1 => any::<f64>(),
    ]
}

/// Disorders: inside `[0, 1]` mostly, then outside it and non-finite.
fn disorder() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 0.0f64..=1.0,
        1 => prop_oneof![
            Just(-0.1),
            Just(1.0 + 1e-12),
            Just(2.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
        ],
        1 => any::<f64>(),
    ]
}

fn any_spec() -> impl Strategy<Value = BoxSpec> {
    (
        prop_oneof![4 => 2usize..=3, 1 => 0usize..=6],
        [cell_count(), cell_count(), cell_count()],
        cell_size(),
        disorder(),
        any::<u64>(),
    )
        .prop_map(|(dim, cells, h, disorder, seed)| BoxSpec {
            dim,
            cells,
            h,
            disorder,
            seed,
        })
}

/// Valid boxes small enough to generate quickly, 2D and 3D.
fn small_valid_spec() -> impl Strategy<Value = BoxSpec> {
    prop_oneof![
        (
            [1u32..=14, 1u32..=14],
            1e-2f64..1e2,
            0.0f64..=1.0,
            any::<u64>()
        )
            .prop_map(|([nx, ny], h, disorder, seed)| BoxSpec {
                dim: 2,
                cells: [nx, ny, 0],
                h,
                disorder,
                seed,
            }),
        (
            [1u32..=5, 1u32..=5, 1u32..=5],
            1e-2f64..1e2,
            0.0f64..=1.0,
            any::<u64>()
        )
            .prop_map(|(cells, h, disorder, seed)| BoxSpec {
                dim: 3,
                cells,
                h,
                disorder,
                seed,
            }),
    ]
}

/// Number of cells of the used axes, without overflow (`None` for a bad `dim`).
fn cell_total(spec: &BoxSpec) -> Option<u64> {
    (spec.dim == 2 || spec.dim == 3).then(|| {
        spec.cells[..spec.dim]
            .iter()
            .fold(1u64, |n, &c| n.saturating_mul(u64::from(c)))
    })
}

fn assert_tiles_the_box(spec: &BoxSpec, lattice: &Lattice) -> Result<(), TestCaseError> {
    let n = cell_total(spec).expect("a generated spec has dim 2 or 3") as usize;
    prop_assert_eq!(lattice.len(), n);
    prop_assert_eq!(lattice.cell_measure.len(), n);
    let box_measure: f64 = spec.cells[..spec.dim]
        .iter()
        .map(|&c| f64::from(c) * spec.h)
        .product();
    let total: f64 = lattice.cell_measure.iter().sum();
    prop_assert!(
        ((total - box_measure) / box_measure).abs() <= MEASURE_TOLERANCE,
        "cell measures sum to {total}, the box measure is {box_measure} (relative \
         tolerance {MEASURE_TOLERANCE})"
    );
    prop_assert!(
        lattice
            .cell_measure
            .iter()
            .all(|&m| m > 0.0 && m.is_finite())
    );
    for b in &lattice.bonds {
        prop_assert!(
            b.i < b.j && (b.j as usize) < n,
            "bond {}-{} of {n}",
            b.i,
            b.j
        );
    }
    Ok(())
}

/// A clear error names what is wrong: a non-empty message of the right kind.
fn assert_clear(err: &MeshError, spec: &BoxSpec) -> Result<(), TestCaseError> {
    let msg = err.to_string();
    prop_assert!(msg.len() > 30, "unclear error for {spec:?}: {msg}");
    if let MeshError::InvalidSpec(m) = err {
        let named = ["dim", "h (cell size)", "disorder", "cells"]
            .iter()
            .any(|field| m.contains(field));
        prop_assert!(named, "the error names no field for {spec:?}: {msg}");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn any_spec_gives_a_lattice_or_a_clear_error(spec in any_spec()) {
        let validated = spec.validate();
        let small = cell_total(&spec).is_some_and(|n| n <= MAX_GENERATED);
        match validated {
            Err(e) => {
                assert_clear(&e, &spec)?;
                // generate refuses the same spec with the same error, before any work.
                prop_assert_eq!(generate(&spec).unwrap_err(), e);
            }
            Ok(n) => {
                prop_assert_eq!(Some(n as u64), cell_total(&spec));
                if small {
                    match generate(&spec) {
                        Ok(lattice) => assert_tiles_the_box(&spec, &lattice)?,
                        Err(e) => assert_clear(&e, &spec)?,
                    }
                }
            }
        }
    }

    #[test]
    fn valid_small_boxes_are_tiled_by_their_cells(spec in small_valid_spec()) {
        prop_assert!(spec.validate().is_ok(), "{spec:?}");
        let lattice = generate(&spec).map_err(|e| TestCaseError::fail(format!("{spec:?}: {e}")))?;
        assert_tiles_the_box(&spec, &lattice)?;
        if spec.dim == 2 {
            // The second backend tiles the same box with the same nuclei.
            let other = generate_with(&spec, Backend::Meshless)
                .map_err(|e| TestCaseError::fail(format!("{spec:?}: {e}")))?;
            assert_tiles_the_box(&spec, &other)?;
            prop_assert_eq!(&other.nuclei, &lattice.nuclei);
        }
    }
}

/// The ends of [`lattice_mesh::H_RANGE`] tessellate like any other size, in 2D and 3D,
/// with both backends in 2D.
#[test]
fn the_ends_of_the_cell_size_range_tile_the_box() {
    for h in [lattice_mesh::H_RANGE.0, lattice_mesh::H_RANGE.1] {
        for seed in 0..20 {
            for (dim, cells) in [(2, [7, 5, 0]), (3, [3, 4, 2])] {
                let spec = BoxSpec {
                    dim,
                    cells,
                    h,
                    disorder: (seed % 5) as f64 / 4.0,
                    seed,
                };
                let lattice = generate(&spec).unwrap_or_else(|e| panic!("{spec:?}: {e}"));
                assert_tiles_the_box(&spec, &lattice).unwrap();
                if dim == 2 {
                    let other = generate_with(&spec, Backend::Meshless)
                        .unwrap_or_else(|e| panic!("{spec:?}: {e}"));
                    assert_tiles_the_box(&spec, &other).unwrap();
                }
            }
        }
    }
    let below = BoxSpec {
        dim: 2,
        cells: [2, 2, 0],
        h: lattice_mesh::H_RANGE.0 / 2.0,
        disorder: 0.0,
        seed: 0,
    };
    let msg = generate(&below).unwrap_err().to_string();
    assert!(msg.contains("h (cell size)"), "{msg}");
}
