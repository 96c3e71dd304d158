//! Property tests of the TOML configuration: random valid configurations survive the
//! round trip through their TOML text unchanged, and random corruptions of that text
//! (wrong types, out-of-range or non-finite numbers, unknown keys, truncation, garbage)
//! give an error that names what is wrong, never a panic.

use std::path::PathBuf;

use beam_fem::StrengthLaw;
use crack_driver::config::{
    Algorithm, BoundaryCondition, ConfigError, LoadingConfig, MaterialConfig, NotchConfig,
    ProblemConfig, RectangleNotch, RunConfig, SegmentNotch, Selection, StrengthDisorder,
};
use crack_driver::model::Problem;
use lattice_mesh::{Primitive, Shape};
use proptest::prelude::*;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crack-prop-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Positive finite floats over many decades.
fn positive() -> impl Strategy<Value = f64> {
    1e-6f64..1e6
}

fn dof_names(dim: usize) -> &'static [&'static str] {
    if dim == 2 {
        &["ux", "uy", "rz"]
    } else {
        &["ux", "uy", "uz", "rx", "ry", "rz"]
    }
}

fn face_names(dim: usize) -> &'static [&'static str] {
    if dim == 2 {
        &["xmin", "xmax", "ymin", "ymax"]
    } else {
        &["xmin", "xmax", "ymin", "ymax", "zmin", "zmax"]
    }
}

fn selection(dim: usize) -> impl Strategy<Value = Selection> {
    let faces = face_names(dim);
    prop_oneof![
        proptest::sample::select(faces).prop_map(|f| Selection::Face(f.to_string())),
        (
            proptest::option::of(proptest::sample::select(faces)),
            proptest::collection::vec(-1e3f64..1e3, dim),
            1usize..20,
        )
            .prop_map(|(face, point, count)| Selection::Nearest {
                face: face.map(str::to_string),
                point,
                count,
            }),
    ]
}

/// A valid primitive of a `dim`-dimensional specimen.
fn primitive(dim: usize) -> impl Strategy<Value = Primitive> {
    let point = move || proptest::collection::vec(-1e3f64..1e3, dim);
    let round = if dim == 2 {
        (point(), positive())
            .prop_map(|(center, radius)| Primitive::Disc { center, radius })
            .boxed()
    } else {
        (point(), positive())
            .prop_map(|(center, radius)| Primitive::Sphere { center, radius })
            .boxed()
    };
    prop_oneof![
        (point(), proptest::collection::vec(positive(), dim)).prop_map(|(min, size)| {
            let max = min.iter().zip(&size).map(|(a, s)| a + s).collect();
            Primitive::Box { min, max }
        }),
        round,
        (point(), proptest::collection::vec(0.1f64..1e3, dim))
            .prop_map(|(point, normal)| Primitive::HalfSpace { point, normal }),
    ]
}

fn geometric_selection(dim: usize) -> impl Strategy<Value = Selection> {
    let point = move || proptest::collection::vec(-1e3f64..1e3, dim);
    prop_oneof![
        (point(), positive())
            .prop_map(|(point, distance)| Selection::NearPoint { point, distance }),
        (
            point(),
            proptest::collection::vec(0.1f64..1e3, dim),
            positive()
        )
            .prop_map(|(point, normal, distance)| Selection::NearPlane {
                point,
                normal,
                distance
            }),
        (point(), point(), positive()).prop_map(|(from, to, distance)| Selection::NearSegment {
            from,
            to,
            distance
        }),
        primitive(dim).prop_map(Selection::Inside),
    ]
}

fn geometry(dim: usize) -> impl Strategy<Value = Shape> {
    (
        proptest::collection::vec(primitive(dim), 0..3),
        proptest::collection::vec(primitive(dim), 0..2),
    )
        .prop_map(|(union, difference)| Shape { union, difference })
}

fn condition(dim: usize) -> impl Strategy<Value = BoundaryCondition> {
    (
        prop_oneof![selection(dim), geometric_selection(dim)],
        proptest::sample::subsequence(dof_names(dim), 1..=dof_names(dim).len()),
        prop_oneof![Just(0.0), -10.0f64..10.0],
    )
        .prop_map(|(select, dofs, value)| BoundaryCondition {
            select,
            dofs: dofs.iter().map(|d| d.to_string()).collect(),
            value,
        })
}

/// No strength disorder, or either law with or without its own seed.
fn strength_disorder() -> impl Strategy<Value = Option<StrengthDisorder>> {
    let law = prop_oneof![
        (0.0f64..0.999).prop_map(|amplitude| StrengthLaw::Uniform { amplitude }),
        (0.1f64..100.0).prop_map(|modulus| StrengthLaw::Weibull { modulus }),
    ];
    proptest::option::of(
        (law, proptest::option::of(0..=i64::MAX as u64))
            .prop_map(|(law, seed)| StrengthDisorder { law, seed }),
    )
}

fn material() -> impl Strategy<Value = MaterialConfig> {
    (
        positive(),
        prop_oneof![
            positive().prop_map(|a| (Some(a), None, None)),
            (positive(), -0.99f64..0.49).prop_map(|(e, nu)| (None, Some(e), Some(nu))),
        ],
        (positive(), positive(), positive()),
        (any::<bool>(), any::<bool>()),
        strength_disorder(),
    )
        .prop_map(
            |(
                young,
                (inertia_factor, target_young, target_poisson),
                (eps, theta, t),
                (lin, tension),
                sd,
            )| {
                MaterialConfig {
                    young,
                    inertia_factor,
                    target_young,
                    target_poisson,
                    eps_cr: eps,
                    theta_cr: theta,
                    thickness: t,
                    linear_criterion: lin,
                    strength_disorder: sd,
                    breaking: match tension {
                        true => beam_fem::AxialRule::Tension,
                        false => beam_fem::AxialRule::Paper,
                    },
                }
            },
        )
}

fn loading() -> impl Strategy<Value = LoadingConfig> {
    (
        prop_oneof![
            Just(Algorithm::ElasticPrediction),
            Just(Algorithm::Monotonic)
        ],
        1usize..1_000_000,
        prop_oneof![Just(0.0), 0.0f64..0.999],
        positive(),
        any::<bool>(),
        prop_oneof![Just(0.0), 0.0f64..10.0],
    )
        .prop_map(
            |(algorithm, max_steps, force_drop, increment, equilibrate, protect_radius)| {
                LoadingConfig {
                    algorithm,
                    max_steps,
                    force_drop,
                    increment,
                    equilibrate,
                    protect_radius,
                }
            },
        )
}

/// A notch inside a `nx × ny` box of cell size `h`, of positive length.
fn notch(nx: u32, ny: u32, h: f64) -> impl Strategy<Value = NotchConfig> {
    let (lx, ly) = (f64::from(nx) * h, f64::from(ny) * h);
    ((0.0..=1.0f64, 0.0..=1.0f64), (0.0..=1.0f64, 0.0..=1.0f64))
        .prop_filter("a notch has a length", |(a, b)| {
            (a.0 - b.0).abs() + (a.1 - b.1).abs() > 1e-3
        })
        .prop_map(move |(a, b)| {
            NotchConfig::Segment(SegmentNotch {
                from: vec![a.0 * lx, a.1 * ly],
                to: vec![b.0 * lx, b.1 * ly],
            })
        })
}

/// A 3D notch inside the box `extent`: a parallelogram of random orientation about an
/// interior centre, shrunk until its four corners are in the box, with edges neither short
/// nor nearly parallel.
fn rectangle(extent: [f64; 3]) -> impl Strategy<Value = NotchConfig> {
    let unit3 = || [-1.0..=1.0f64, -1.0..=1.0f64, -1.0..=1.0f64];
    (
        [0.05..=0.95f64, 0.05..=0.95f64, 0.05..=0.95f64],
        unit3(),
        unit3(),
    )
        .prop_filter_map("edges of a parallelogram", move |(m, a, b)| {
            let m: [f64; 3] = [0, 1, 2].map(|d| m[d] * extent[d]);
            let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let cross = [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ];
            if norm(cross) < 1e-2 * norm(a) * norm(b) {
                return None;
            }
            // Largest k with |k(a_d ± b_d)/2| within the distance of m to the faces.
            let k = (0..3)
                .map(|d| m[d].min(extent[d] - m[d]) / (0.5 * (a[d].abs() + b[d].abs())))
                .fold(f64::INFINITY, f64::min);
            let (a, b) = (a.map(|x| k * x), b.map(|x| k * x));
            let min_edge = 1e-6 * extent.iter().fold(f64::INFINITY, |m, &e| m.min(e));
            if !(norm(a) > min_edge && norm(b) > min_edge) {
                return None;
            }
            Some(NotchConfig::Rectangle(RectangleNotch {
                corner: (0..3).map(|d| m[d] - 0.5 * (a[d] + b[d])).collect(),
                edges: vec![a.to_vec(), b.to_vec()],
            }))
        })
}

/// Any valid configuration, with up to `max_cells` cells per axis.
fn valid_config(max_cells: u32) -> impl Strategy<Value = RunConfig> {
    (2usize..=3)
        .prop_flat_map(move |dim| {
            (
                Just(dim),
                "[a-z][a-z0-9_-]{0,11}",
                proptest::collection::vec(1u32..=max_cells, dim),
                1e-3f64..1e3,
                0.0f64..=1.0,
                // TOML integers are signed: the seed of a configuration is at most i64::MAX.
                0..=i64::MAX as u64,
            )
        })
        .prop_flat_map(|(dim, name, cells, h, disorder, seed)| {
            let notches = if dim == 2 {
                proptest::collection::vec(notch(cells[0], cells[1], h), 0..3).boxed()
            } else {
                let extent = [0, 1, 2].map(|d| f64::from(cells[d]) * h);
                proptest::collection::vec(rectangle(extent), 0..3).boxed()
            };
            (
                Just(ProblemConfig {
                    name,
                    dim,
                    cells,
                    h,
                    disorder,
                    seed,
                }),
                material(),
                proptest::collection::vec(condition(dim), 1..4),
                (-10.0f64..10.0).prop_filter("non-zero load", |v| *v != 0.0),
                loading(),
                notches,
                geometry(dim),
            )
        })
        .prop_map(
            |(problem, material, mut boundary, load, loading, notch, geometry)| {
                // At least one condition loads.
                if boundary.iter().all(|b| b.value == 0.0) {
                    boundary[0].value = load;
                }
                RunConfig {
                    problem,
                    material,
                    boundary,
                    loading,
                    notch,
                    geometry,
                }
            },
        )
}

/// A value of the wrong TOML type for any key.
fn wrong_type() -> impl Strategy<Value = &'static str> {
    proptest::sample::select(
        &[
            "\"text\"",
            "true",
            "[1, 2]",
            "{ a = 1 }",
            "1979-05-27",
            "-1",
            "1e400",
        ][..],
    )
}

/// A number out of range or not finite.
fn bad_number() -> impl Strategy<Value = &'static str> {
    proptest::sample::select(&["nan", "-nan", "inf", "-inf", "-1.0", "0.0", "-0.0", "1e308"][..])
}

/// The value lines `key = value` of a TOML text: (line index, key).
fn keys(text: &str) -> Vec<(usize, String)> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let (k, _) = l.split_once(" = ")?;
            (!k.starts_with('[')).then(|| (i, k.trim().to_string()))
        })
        .collect()
}

fn replace_line(text: &str, index: usize, line: &str) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    lines[index] = line;
    lines.join("\n") + "\n"
}

/// Parses and validates as [`RunConfig::from_file`] does, through a file.
fn load(text: &str, name: &str) -> Result<RunConfig, ConfigError> {
    let path = scratch(name);
    std::fs::write(&path, text).unwrap();
    let result = RunConfig::from_file(&path);
    let _ = std::fs::remove_file(&path);
    result
}

/// An error message that says where: a config file error names the file, a value error
/// names the field.
fn assert_clear(err: &ConfigError, needle: &str) -> Result<(), TestCaseError> {
    let msg = err.to_string();
    prop_assert!(
        msg.contains(needle),
        "expected `{needle}` in the error: {msg}"
    );
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn valid_configs_round_trip_through_toml(config in valid_config(1000)) {
        prop_assert!(config.validate().is_ok(), "{:?}", config.validate());
        let text = config.to_toml();
        prop_assert!(!text.is_empty());
        let back: RunConfig = toml::from_str(&text)
            .map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        prop_assert_eq!(&back, &config);
        prop_assert_eq!(load(&text, "valid.toml").unwrap(), config);
    }

    #[test]
    fn a_value_of_the_wrong_type_is_an_error_naming_the_file(
        config in valid_config(50),
        pick in any::<proptest::sample::Index>(),
        value in wrong_type(),
    ) {
        let text = config.to_toml();
        let keys = keys(&text);
        let (line, key) = &keys[pick.index(keys.len())];
        let bad = replace_line(&text, *line, &format!("{key} = {value}"));
        match load(&bad, "wrong-type.toml") {
            Err(e @ ConfigError::Parse { .. }) => assert_clear(&e, "wrong-type.toml")?,
            // A string key given another string-like value, or a number that stays in
            // range, may still be valid: then it must validate as a whole.
            Err(e) => prop_assert!(matches!(e, ConfigError::Invalid(_)), "{e}"),
            Ok(c) => prop_assert!(c.validate().is_ok()),
        }
    }

    #[test]
    fn a_bad_number_is_an_error_naming_the_field(
        config in valid_config(50),
        pick in any::<proptest::sample::Index>(),
        value in bad_number(),
    ) {
        let text = config.to_toml();
        // The float keys whose valid range excludes every `bad_number` but 1e308.
        let floats: Vec<(usize, String)> = keys(&text)
            .into_iter()
            .filter(|(_, k)| {
                ["h", "young", "eps_cr", "theta_cr", "thickness", "inertia_factor",
                 "target_young", "increment", "modulus"].contains(&k.as_str())
            })
            .collect();
        let (line, key) = &floats[pick.index(floats.len())];
        let bad = replace_line(&text, *line, &format!("{key} = {value}"));
        let in_range = value == "1e308";
        match load(&bad, "bad-number.toml") {
            Ok(c) => prop_assert!(in_range, "{key} = {value} accepted: {c:?}"),
            Err(e @ ConfigError::Invalid(_)) => assert_clear(&e, key)?,
            Err(e) => prop_assert!(false, "{key} = {value}: {e}"),
        }
    }

    #[test]
    fn an_unknown_key_is_an_error_naming_it(
        config in valid_config(50),
        pick in any::<proptest::sample::Index>(),
        key in "[a-z]{3,10}_x",
    ) {
        let text = config.to_toml();
        // Insert the key after a random line that is a table header or a value line.
        let lines: Vec<&str> = text.lines().collect();
        let headers: Vec<usize> = (0..lines.len())
            .filter(|&i| lines[i].starts_with('['))
            .collect();
        let after = headers[pick.index(headers.len())];
        let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        out.insert(after + 1, format!("{key} = 1"));
        let bad = out.join("\n") + "\n";
        let err = load(&bad, "unknown-key.toml").unwrap_err();
        assert_clear(&err, &key)?;
        assert_clear(&err, "unknown-key.toml")?;
    }

    #[test]
    fn truncated_or_garbled_text_never_panics(
        config in valid_config(50),
        cut in any::<proptest::sample::Index>(),
        garbage in proptest::collection::vec(any::<u8>(), 0..64),
    ) {
        let text = config.to_toml();
        // Cut anywhere, a multi-byte character included: invalid UTF-8 is a case too.
        let end = cut.index(text.len() + 1);
        let mut bytes = text.as_bytes()[..end].to_vec();
        bytes.extend_from_slice(&garbage);
        let path = scratch("garbled.toml");
        std::fs::write(&path, &bytes).unwrap();
        match RunConfig::from_file(&path) {
            Ok(c) => prop_assert!(c.validate().is_ok()),
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.contains("garbled.toml") || matches!(e, ConfigError::Invalid(_)), "{msg}");
            }
        }
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn pure_garbage_is_an_error(text in "\\PC{0,200}") {
        // Text that happens to be a whole valid configuration is astronomically unlikely.
        let err = load(&text, "garbage.toml").unwrap_err();
        assert_clear(&err, "garbage.toml")?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// A configuration that validates builds a problem or gives a clear error (e.g. a
    /// selection that matches nothing, a notch that cuts the box in two), never a panic.
    #[test]
    fn valid_small_configs_build_or_fail_clearly(mut config in valid_config(6)) {
        // The calibration of target moduli is slow and tested elsewhere.
        config.material.inertia_factor = Some(0.74);
        config.material.target_young = None;
        config.material.target_poisson = None;
        match Problem::build(&config) {
            Ok(p) => {
                // The particles are the box's whose nucleus is in the shape.
                let inside = p.lattice.nuclei.iter().all(|&x| config.geometry.contains(x));
                prop_assert!(inside);
                let cells = config.problem.cells.iter().product::<u32>();
                prop_assert!(p.lattice.len() as u32 <= cells);
                if config.geometry.is_box() {
                    prop_assert_eq!(p.lattice.len() as u32, cells);
                }
            }
            Err(e) => prop_assert!(e.to_string().len() > 20, "{e}"),
        }
    }
}

#[test]
fn a_seed_beyond_the_toml_integer_range_is_refused() {
    let mut c = RunConfig::builtin("p0").unwrap();
    c.problem.seed = i64::MAX as u64 + 1;
    let msg = c.validate().unwrap_err().to_string();
    assert!(msg.contains("problem.seed"), "{msg}");
    c.problem.seed = i64::MAX as u64;
    c.validate().unwrap();
    let back: RunConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(back, c);
}
