//! Strength disorder (`material.strength_disorder`): the factors of a large lattice against
//! their law (moments, range, Kolmogorov–Smirnov), determinism in the seed and the thread
//! count, runs without disorder unchanged bit for bit, every bond breaking at its own
//! thresholds, the factors in the result file and through a resume, bad values named.

use std::path::{Path, PathBuf};

use beam_fem::StrengthLaw;
use crack_driver::config::{ConfigError, RunConfig, SegmentNotch, StrengthDisorder};
use crack_driver::model::Problem;
use crack_driver::results::{StepRecord, read_results};
use crack_driver::run::{RunOptions, SolverChoice, run};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("disorder-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// P0's conditions on an `n × n` box, with `disorder` on the strength.
fn p0(n: u32, disorder: Option<StrengthDisorder>) -> RunConfig {
    let mut c = RunConfig::builtin("p0").unwrap();
    c.scale_cells(&[n, n]).unwrap();
    c.material.strength_disorder = disorder;
    c
}

fn uniform(amplitude: f64, seed: Option<u64>) -> Option<StrengthDisorder> {
    Some(StrengthDisorder {
        law: StrengthLaw::Uniform { amplitude },
        seed,
    })
}

fn weibull(modulus: f64, seed: Option<u64>) -> Option<StrengthDisorder> {
    Some(StrengthDisorder {
        law: StrengthLaw::Weibull { modulus },
        seed,
    })
}

fn run_steps(config: &RunConfig, solver: &str, name: &str) -> Vec<StepRecord> {
    let out = scratch(name);
    let options = RunOptions::new(solver.parse::<SolverChoice>().unwrap(), out.clone());
    run(config, &options).unwrap();
    read_results(&out).unwrap().2
}

/// (broken bond, load-factor bits, force bits) of every step.
fn path(steps: &[StepRecord]) -> Vec<(u32, u64, u64)> {
    steps
        .iter()
        .map(|s| (s.broken_bond, s.load_factor.to_bits(), s.force.to_bits()))
        .collect()
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// Γ(1/3), Γ(2/3) and Γ(1/6) (Abramowitz & Stegun, Table 6.1 and 6.1.10–6.1.17).
const GAMMA_1_3: f64 = 2.678_938_534_707_747_6;
const GAMMA_2_3: f64 = 1.354_117_939_426_400_4;
const GAMMA_1_6: f64 = 5.566_316_001_780_235;

/// The law's distribution function, mean 1, variance and fourth central moment, from the
/// closed forms (Γ of the moduli used here from the constants above, not from the code).
struct Law {
    cdf: Box<dyn Fn(f64) -> f64>,
    variance: f64,
    mu4: f64,
    range: (f64, f64),
}

fn uniform_law(a: f64) -> Law {
    Law {
        cdf: Box::new(move |x| ((x - (1.0 - a)) / (2.0 * a)).clamp(0.0, 1.0)),
        variance: a * a / 3.0,
        mu4: a.powi(4) / 5.0,
        range: (1.0 - a, 1.0 + a),
    }
}

/// Weibull of modulus `m` with unit mean, from Γ(1 + k/m) for k = 1..4.
fn weibull_law(m: f64, g: [f64; 4]) -> Law {
    let s = 1.0 / g[0];
    // Raw moments E[X^k] = s^k Γ(1 + k/m); central ones about the mean 1.
    let raw: Vec<f64> = (0..4).map(|k| s.powi(k as i32 + 1) * g[k]).collect();
    let variance = raw[1] - 1.0;
    let mu4 = raw[3] - 4.0 * raw[2] + 6.0 * raw[1] - 3.0;
    Law {
        cdf: Box::new(move |x| 1.0 - (-(x / s).powf(m)).exp()),
        variance,
        mu4,
        range: (0.0, f64::INFINITY),
    }
}

/// Moments, range and the Kolmogorov–Smirnov distance of `x` against `law`.
fn check_sample(x: &[f64], law: &Law, what: &str) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    // Four standard errors: a correct law fails with probability 6e-5 per check.
    let se_mean = (law.variance / n).sqrt();
    assert!(
        (mean - 1.0).abs() <= 4.0 * se_mean,
        "{what}: mean {mean}, standard error {se_mean:e}"
    );
    let se_var = ((law.mu4 - law.variance.powi(2)) / n).sqrt();
    assert!(
        (var - law.variance).abs() <= 4.0 * se_var,
        "{what}: variance {var} against {}, standard error {se_var:e}",
        law.variance
    );
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    assert!(
        lo >= law.range.0 && hi <= law.range.1 && lo > 0.0,
        "{what}: factors in [{lo}, {hi}]"
    );
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    let d = sorted
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let f = (law.cdf)(v);
            (f - i as f64 / n).abs().max(((i + 1) as f64 / n - f).abs())
        })
        .fold(0.0f64, f64::max);
    // Asymptotic 1 % critical value of the one-sample KS statistic: 1.628/√n.
    let critical = 1.628 / n.sqrt();
    assert!(d < critical, "{what}: KS distance {d:e} >= {critical:e}");
}

#[test]
fn the_factors_of_a_large_lattice_follow_their_law() {
    let g = |x: f64| beam_fem::strength::gamma(x);
    // Weibull m = 2 and 3 from closed forms; m = 6 from Γ(1/6), Γ(1/3), Γ(1/2), Γ(2/3).
    let sqrt_pi = std::f64::consts::PI.sqrt();
    let cases: Vec<(Option<StrengthDisorder>, Law)> = vec![
        (uniform(0.2, Some(7)), uniform_law(0.2)),
        (uniform(0.6, Some(3)), uniform_law(0.6)),
        (
            weibull(1.0, Some(5)),
            weibull_law(1.0, [1.0, 2.0, 6.0, 24.0]),
        ),
        (
            weibull(2.0, Some(7)),
            weibull_law(2.0, [sqrt_pi / 2.0, 1.0, 0.75 * sqrt_pi, 2.0]),
        ),
        (
            weibull(3.0, None),
            weibull_law(
                3.0,
                [
                    GAMMA_1_3 / 3.0,
                    2.0 * GAMMA_2_3 / 3.0,
                    1.0,
                    4.0 * GAMMA_1_3 / 9.0,
                ],
            ),
        ),
        (
            weibull(6.0, Some(11)),
            weibull_law(
                6.0,
                [
                    GAMMA_1_6 / 6.0,
                    GAMMA_1_3 / 3.0,
                    sqrt_pi / 2.0,
                    2.0 * GAMMA_2_3 / 3.0,
                ],
            ),
        ),
    ];
    // The closed forms agree with the code's Γ where both apply (the scale it uses).
    assert!((g(1.0 + 1.0 / 6.0) - GAMMA_1_6 / 6.0).abs() < 1e-14);
    for (disorder, law) in cases {
        let p = Problem::build(&p0(128, disorder)).unwrap();
        let x = p.strength.as_ref().unwrap();
        assert_eq!(x.len(), p.lattice.bonds.len());
        assert!(x.len() > 40_000, "{} bonds", x.len());
        check_sample(x, &law, &format!("{disorder:?}"));
    }
}

/// The same (law, seed) gives the same factors bit for bit and the same crack path, on any
/// thread count; another seed other factors and another path; no seed is the problem's.
#[test]
fn the_seed_fixes_the_factors_and_the_crack_path() {
    let config = |seed| {
        let mut c = p0(16, uniform(0.5, seed));
        c.loading.max_steps = 25;
        c
    };
    let a = Problem::build(&config(Some(7))).unwrap();
    let b = Problem::build(&config(Some(7))).unwrap();
    let x = a.strength.as_deref().unwrap();
    assert_eq!(bits(x), bits(b.strength.as_deref().unwrap()));
    let mut own = config(None);
    own.problem.seed = 7;
    let own = Problem::build(&own).unwrap();
    assert_eq!(bits(x), bits(own.strength.as_deref().unwrap()));
    let other = Problem::build(&config(Some(8))).unwrap();
    let y = other.strength.as_deref().unwrap();
    assert!(x.iter().zip(y).all(|(a, b)| a != b));

    let first = run_steps(&config(Some(7)), "direct", "seed7-a.h5");
    assert_eq!(first.len(), 25);
    let again = run_steps(&config(Some(7)), "direct", "seed7-b.h5");
    assert_eq!(path(&first), path(&again));
    let threads = config(Some(7));
    let out = scratch("seed7-threads.h5");
    let mut options = RunOptions::new("pcg".parse().unwrap(), out.clone());
    options.threads = 2;
    run(&threads, &options).unwrap();
    let pcg = read_results(&out).unwrap().2;
    let broken = |s: &[StepRecord]| s.iter().map(|r| r.broken_bond).collect::<Vec<_>>();
    assert_eq!(broken(&pcg), broken(&first), "pcg on 2 threads");
    let eight = run_steps(&config(Some(8)), "direct", "seed8.h5");
    assert_ne!(broken(&eight), broken(&first));
}

/// A notch removes its bonds' factors and leaves every other bond's factor as it was.
#[test]
fn a_notch_keeps_the_other_bonds_factors() {
    let plain = Problem::build(&p0(16, weibull(4.0, Some(2)))).unwrap();
    let mut c = p0(16, weibull(4.0, Some(2)));
    c.notch = vec![crack_driver::config::NotchConfig::Segment(SegmentNotch {
        from: vec![0.0, 8.0],
        to: vec![5.0, 8.0],
    })];
    let notched = Problem::build(&c).unwrap();
    assert!(!notched.notch_bonds.is_empty());
    let (xp, xn) = (
        plain.strength.as_deref().unwrap(),
        notched.strength.as_deref().unwrap(),
    );
    assert_eq!(xn.len(), notched.lattice.bonds.len());
    let factor: std::collections::HashMap<(u32, u32), u64> = plain
        .lattice
        .bonds
        .iter()
        .zip(xp)
        .map(|(b, x)| ((b.i, b.j), x.to_bits()))
        .collect();
    for (b, x) in notched.lattice.bonds.iter().zip(xn) {
        assert_eq!(factor[&(b.i, b.j)], x.to_bits(), "bond {}-{}", b.i, b.j);
    }
}

/// Without the option nothing changes: no factors, and the crack path, load factors and
/// forces are those of a run whose factors are all exactly 1 (uniform, amplitude 0), bit for
/// bit.
#[test]
fn without_disorder_the_run_is_unchanged() {
    let mut off = p0(16, None);
    off.loading.max_steps = 40;
    let p = Problem::build(&off).unwrap();
    assert!(p.strength.is_none());
    assert_eq!(p.bond_criterion(0), p.criterion);
    let mut ones = off.clone();
    ones.material.strength_disorder = uniform(0.0, None);
    let q = Problem::build(&ones).unwrap();
    assert!(q.strength.as_deref().unwrap().iter().all(|&x| x == 1.0));
    let a = run_steps(&off, "direct", "off.h5");
    let b = run_steps(&ones, "direct", "ones.h5");
    assert_eq!(a.len(), 40);
    assert_eq!(path(&a), path(&b));
    // And the stored configuration of the run without disorder has no such key.
    let (meta, mesh, _, _) = read_results(&scratch("off.h5")).unwrap();
    assert!(!meta.config_toml.contains("strength_disorder"));
    assert!(mesh.strength_factor.is_empty());
}

/// Under one displacement, each bond's critical factor with disorder is its factor x_b
/// times the one without (the exact criterion is homogeneous in the thresholds), the
/// weakest bond is the minimum of those products, and a run's first step breaks it at
/// that load factor; the certified stop and monotonic loading use the same thresholds.
#[test]
fn every_bond_breaks_at_its_own_thresholds() {
    let plain = Problem::build(&p0(14, None)).unwrap();
    let disordered_config = p0(14, weibull(3.0, Some(4)));
    let dis = Problem::build(&disordered_config).unwrap();
    assert_eq!(plain.lattice.nuclei, dis.lattice.nuclei);
    let nb = plain.lattice.bonds.len();
    let intact = vec![true; nb];
    let k = plain.stiffness(&intact);
    let mut u = plain.load(&intact);
    let mut solver = krylov_recycle::cholesky_updown::UpdatableCholesky::new(&k).unwrap();
    solver.solve_in_place(&mut u).unwrap();
    let full = plain.full_displacement(&u, 1.0);
    let base = plain.critical_factors(&full, &intact, None);
    let with = dis.critical_factors(&full, &intact, None);
    let x = dis.strength.as_deref().unwrap();
    let mut best = (usize::MAX, f64::INFINITY);
    for b in 0..nb {
        let want = x[b] * base[b];
        assert!(
            (with[b] - want).abs() <= 4.0 * f64::EPSILON * want,
            "bond {b}: {} against x·λ = {want}",
            with[b]
        );
        if with[b] < best.1 {
            best = (b, with[b]);
        }
    }
    assert_eq!(dis.weakest(&full, &intact, None), Some(best));
    // The disorder changes which bond is the weakest here.
    let plain_weakest = plain.weakest(&full, &intact, None).unwrap().0;
    assert_ne!(plain_weakest, best.0);

    let mut short = disordered_config.clone();
    short.loading.max_steps = 12;
    let direct = run_steps(&short, "direct", "own-direct.h5");
    assert_eq!(direct[0].broken_bond as usize, best.0);
    let rel = (direct[0].load_factor - best.1).abs() / best.1;
    assert!(rel <= 1e-12, "first load factor off by {rel:e}");
    let out = scratch("own-certified.h5");
    let mut options = RunOptions::new("pcg".parse().unwrap(), out.clone());
    options.certify = true;
    run(&short, &options).unwrap();
    let certified = read_results(&out).unwrap().2;
    let broken = |s: &[StepRecord]| s.iter().map(|r| r.broken_bond).collect::<Vec<_>>();
    assert_eq!(broken(&certified), broken(&direct), "certified pcg");

    // Monotonic loading: the first bond to break is the same weakest one.
    let mut mono = short.clone();
    mono.loading.algorithm = crack_driver::config::Algorithm::Monotonic;
    mono.loading.increment = 1e-3;
    let steps = run_steps(&mono, "direct", "own-monotonic.h5");
    assert_eq!(steps[0].broken_bond as usize, best.0);
}

/// `/mesh/strength_factor` holds one f64 per stored bond, the problem's factors bit for
/// bit; a resumed run continues the same path and refuses factors that are not those of
/// its configuration.
#[test]
fn the_factors_are_in_the_result_file_and_survive_a_resume() {
    let mut config = p0(12, weibull(6.0, Some(9)));
    config.loading.max_steps = 14;
    let whole = run_steps(&config, "direct", "file-whole.h5");
    let p = Problem::build(&config).unwrap();
    // Through the HDF5 library, not this crate's reader: name, dtype, shape and bits.
    let stored = {
        let file = hdf5::File::open(scratch("file-whole.h5")).unwrap();
        let ds = file.dataset("mesh/strength_factor").unwrap();
        assert_eq!(ds.shape(), vec![p.lattice.bonds.len()]);
        assert_eq!(
            file.dataset("mesh/bonds").unwrap().shape()[0],
            ds.shape()[0]
        );
        assert_eq!(
            ds.dtype().unwrap().to_descriptor().unwrap(),
            hdf5::types::TypeDescriptor::Float(hdf5::types::FloatSize::U8)
        );
        ds.read_raw::<f64>().unwrap()
    };
    assert_eq!(bits(&stored), bits(p.strength.as_deref().unwrap()));
    let (_, mesh, _, _) = read_results(&scratch("file-whole.h5")).unwrap();
    assert_eq!(bits(&mesh.strength_factor), bits(&stored));

    // Half the run, then resume it to the end.
    let cut = scratch("file-cut.h5");
    let mut half = config.clone();
    half.loading.max_steps = 6;
    run(
        &half,
        &RunOptions::new("direct".parse().unwrap(), cut.clone()),
    )
    .unwrap();
    let mut options = RunOptions::new("direct".parse().unwrap(), cut.clone());
    options.resume = true;
    options.max_steps_override = Some(14);
    run(&config, &options).unwrap();
    let (_, mesh, resumed, _) = read_results(&cut).unwrap();
    assert_eq!(path(&resumed), path(&whole));
    assert_eq!(bits(&mesh.strength_factor), bits(&stored));

    // Factors edited in the file: the resume stops with a message naming the dataset.
    let tampered = scratch("file-tampered.h5");
    run(
        &half,
        &RunOptions::new("direct".parse().unwrap(), tampered.clone()),
    )
    .unwrap();
    {
        let f = hdf5::File::open_rw(&tampered).unwrap();
        let mut x = stored.clone();
        x[3] *= 1.5;
        f.dataset("mesh/strength_factor")
            .unwrap()
            .write_raw(&x)
            .unwrap();
    }
    let mut options = RunOptions::new("direct".parse().unwrap(), tampered.clone());
    options.resume = true;
    options.max_steps_override = Some(14);
    let msg = run(&config, &options).unwrap_err().to_string();
    assert!(msg.contains("strength_factor"), "{msg}");

    // `crack vtk` colours the intact bonds by their factor.
    let dir = scratch("file-vtk");
    crack_driver::vtk::write_vtk(&scratch("file-whole.h5"), &dir, None).unwrap();
    let text = std::fs::read_to_string(dir.join("bonds.vtu")).unwrap();
    assert!(
        text.contains("Name=\"strength_factor\""),
        "no factors in bonds.vtu"
    );
}

/// Parses `[material]` with `line` added and validates, as `RunConfig::from_file` does.
fn with_line(line: &str) -> Result<RunConfig, ConfigError> {
    static FILES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let text = RunConfig::builtin("p0").unwrap().to_toml().replace(
        "linear_criterion = false",
        &format!("linear_criterion = false\n{line}"),
    );
    let k = FILES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = scratch(&format!("config-{k}.toml"));
    std::fs::write(&path, &text).unwrap();
    RunConfig::from_file(&path)
}

#[test]
fn the_option_parses_round_trips_and_bad_values_are_named() {
    let c =
        with_line(r#"strength_disorder = { law = "uniform", amplitude = 0.2, seed = 7 }"#).unwrap();
    assert_eq!(c.material.strength_disorder, uniform(0.2, Some(7)));
    let back: RunConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(back, c);
    // An integer modulus is a number; the seed defaults to the problem's.
    let c = with_line(r#"strength_disorder = { law = "weibull", modulus = 6 }"#).unwrap();
    assert_eq!(c.material.strength_disorder, weibull(6.0, None));
    let back: RunConfig = toml::from_str(&c.to_toml()).unwrap();
    assert_eq!(back, c);
    // As a table of its own too.
    let text = RunConfig::builtin("p0").unwrap().to_toml()
        + "\n[material.strength_disorder]\nlaw = \"weibull\"\nmodulus = 2.5\n";
    let c: RunConfig = toml::from_str(&text).unwrap();
    assert_eq!(c.material.strength_disorder, weibull(2.5, None));
    // The built-in problems have none, and print none.
    for name in ["p0", "pa", "pb"] {
        let b = RunConfig::builtin(name).unwrap();
        assert!(b.material.strength_disorder.is_none());
        assert!(!b.to_toml().contains("strength_disorder"));
    }

    for (line, needles) in [
        (
            r#"{ law = "uniform", amplitude = 1.0 }"#,
            &["material.strength_disorder.amplitude"][..],
        ),
        (r#"{ law = "uniform", amplitude = -0.1 }"#, &["amplitude"]),
        (r#"{ law = "uniform", amplitude = nan }"#, &["amplitude"]),
        (
            r#"{ law = "weibull", modulus = 0 }"#,
            &["material.strength_disorder.modulus"],
        ),
        (r#"{ law = "weibull", modulus = -2.0 }"#, &["modulus"]),
        (r#"{ law = "weibull", modulus = nan }"#, &["modulus"]),
        (r#"{ law = "weibull", modulus = inf }"#, &["modulus"]),
        (
            r#"{ law = "weibull", modulus = 0.05 }"#,
            &["modulus", "0.1"],
        ),
        (
            r#"{ law = "gauss", amplitude = 0.1 }"#,
            &["unknown law", "gauss", "uniform", "weibull"],
        ),
        (r#"{ law = "uniform" }"#, &["needs `amplitude`"]),
        (
            r#"{ law = "weibull", amplitude = 0.1 }"#,
            &["needs `modulus`"],
        ),
        (
            r#"{ law = "uniform", amplitude = 0.1, modulus = 3 }"#,
            &["`modulus`", "weibull"],
        ),
        (
            r#"{ law = "uniform", amplitude = 0.1, sigma = 3 }"#,
            &["sigma"],
        ),
        (r#"{ amplitude = 0.1 }"#, &["law"]),
        (
            r#"{ law = "uniform", amplitude = 0.1, seed = -1 }"#,
            &["seed"],
        ),
        (r#""uniform""#, &["strength_disorder"]),
    ] {
        let err = with_line(&format!("strength_disorder = {line}")).unwrap_err();
        let msg = err.to_string();
        for needle in needles {
            assert!(msg.contains(needle), "{line}: `{needle}` not in: {msg}");
        }
    }
    // Values set from code are checked by `validate` alike, the seed's TOML range too.
    let mut c = p0(8, weibull(f64::NAN, None));
    assert!(c.validate().unwrap_err().to_string().contains("modulus"));
    c.material.strength_disorder = uniform(0.1, Some(u64::MAX));
    let msg = c.validate().unwrap_err().to_string();
    assert!(msg.contains("material.strength_disorder.seed"), "{msg}");
}
