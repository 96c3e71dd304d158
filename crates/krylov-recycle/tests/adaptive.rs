//! `SrksAdaptive` and `Auto` on a growing crack in the synthetic beam lattice, against a
//! fresh sparse Cholesky solve of every system.
//!
//! The sequence: a `79 × 30`-cell lattice (80 × 30 free nodes, 7 200 dofs) clamped at the bottom, pulled up
//! along its top row; each of the 60 systems after the first breaks the two beams (the
//! vertical and the diagonal) crossing one more cell of a horizontal crack running from
//! the left edge at mid-height, plus one random beam elsewhere — 179 removals in all,
//! three per system. The crack leaves 20 cells intact, so every system stays SPD.
//!
//! Tolerances: the iterative solutions must reach `rel_residual ≤ tol = 1e-8` (the true
//! residual, recomputed) and agree with the direct solve to a relative 2-norm error of
//! `1e-5`. The cracked lattice has a condition number near 1e5–1e6 (measured: the error
//! stays below 1e-6), so `κ·tol` bounds the error by ~1e-2 in the worst case; 1e-5 is
//! the measured worst error times ten.

use cholesky_updown::synthetic::{self, Network2d};
use krylov_recycle::{
    AdaptiveParams, AutoParams, CsrMatrix, Params, ProjectorStorage, SequenceSolver, SolveInfo,
    Strategy, SymBlock,
};

const NX: usize = 80;
const NY: usize = 30;
const SYSTEMS: usize = 60;

/// xorshift64*, seeded.
struct Rng(u64);
impl Rng {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) % n as u64) as usize
    }
}

/// The lattice, the load and, per system after the first, the removed element indices.
fn crack_sequence() -> (Network2d, Vec<f64>, Vec<Vec<usize>>) {
    let lat = synthetic::spring_network_2d(NX, NY, 7);
    let nx = NX;
    let mid = NY / 2;
    let find = |a: usize, b: usize| lat.ends.iter().position(|&e| e == [a, b]);
    let mut removed = vec![false; lat.elements.len()];
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut steps = Vec::new();
    for ix in 0..SYSTEMS - 1 {
        let a = mid * nx + ix;
        let mut step = Vec::new();
        for b in [a + nx, a + nx + 1] {
            let e = find(a, b).expect("crossing beam exists");
            removed[e] = true;
            step.push(e);
        }
        // One random beam away from the crack and the clamp (a horizontal one, whose ends
        // both keep their vertical links).
        loop {
            let e = rng.below(lat.elements.len());
            let [p, q] = lat.ends[e];
            let (py, qy) = (p / nx, q / nx);
            if !removed[e] && py == qy && py > 1 && py != mid && py != mid + 1 && py < NY {
                removed[e] = true;
                step.push(e);
                break;
            }
        }
        steps.push(step);
    }
    // Unit upward pull on the top row (dof v of each top node).
    let n = lat.matrix.nrows;
    let mut f = vec![0.0; n];
    let free_top: Vec<usize> = (0..lat.n_nodes)
        .filter(|&node| !lat.clamped[node])
        .enumerate()
        .filter(|&(_, node)| node / nx == NY)
        .map(|(id, _)| id)
        .collect();
    for id in free_top {
        f[3 * id + 1] = 1.0;
    }
    (lat, f, steps)
}

struct Run {
    infos: Vec<SolveInfo>,
    solutions: Vec<Vec<f64>>,
    chosen: Option<(Strategy, String)>,
}

fn run(params: Params) -> Run {
    let (lat, f, steps) = crack_sequence();
    let mut k = lat.matrix.clone();
    let n = k.nrows;
    let mut solver = SequenceSolver::new(params).unwrap();
    let mut u = vec![0.0; n];
    let mut infos = Vec::new();
    let mut solutions = Vec::new();
    for s in 0..SYSTEMS {
        let change: Option<Vec<SymBlock>> = (s > 0).then(|| {
            steps[s - 1]
                .iter()
                .map(|&e| synthetic::removal(&lat.elements[e]))
                .collect()
        });
        if let Some(ch) = &change {
            for b in ch {
                synthetic::add_block(&mut k, b, 1.0);
            }
        }
        let info = solver
            .solve(&k, &f, change.as_deref(), &mut u)
            .unwrap_or_else(|e| panic!("system {s}: {e}"));
        infos.push(info);
        solutions.push(u.clone());
    }
    Run {
        infos,
        solutions,
        chosen: solver.chosen(),
    }
}

/// Fresh factorisation of every system by faer's own sparse Cholesky: no up/downdate and
/// none of `cholesky_updown`'s factor or solve kernels.
fn direct_solutions() -> Vec<Vec<f64>> {
    let (lat, f, steps) = crack_sequence();
    let mut k: CsrMatrix = lat.matrix.clone();
    let mut out = Vec::new();
    for s in 0..SYSTEMS {
        if s > 0 {
            for &e in &steps[s - 1] {
                synthetic::add_block(&mut k, &synthetic::removal(&lat.elements[e]), 1.0);
            }
        }
        let mut x = f.clone();
        cholesky_updown::reference::solve(&k, &mut x).unwrap();
        out.push(x);
    }
    out
}

fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let nb: f64 = b.iter().map(|y| y * y).sum();
    (d / nb).sqrt()
}

fn total(r: &Run) -> usize {
    r.infos.iter().map(|i| i.iterations).sum()
}

fn params(strategy: Strategy) -> Params {
    Params {
        strategy,
        ..Params::default()
    }
}

/// For both storages of the projector: the Ritz vectors a refresh appends to an `f32`
/// projector must be rounded before their products with `K` are formed.
#[test]
fn adaptive_beats_explicit_and_matches_direct() {
    let direct = direct_solutions();
    for storage in ProjectorStorage::ALL {
        let with = |strategy| Params {
            projector_storage: storage,
            ..params(strategy)
        };
        let explicit = run(with(Strategy::SrksExplicit));
        let adaptive = run(with(Strategy::SrksAdaptive));
        let (te, ta) = (total(&explicit), total(&adaptive));
        eprintln!("{storage:?}: total iterations srks-explicit {te}, srks-adaptive {ta}");
        assert!(
            ta <= te,
            "{storage:?}: srks-adaptive {ta} > srks-explicit {te}"
        );
        let p = with(Strategy::SrksAdaptive);
        check_contract(&format!("{storage:?}"), &p, &adaptive, &direct);
        assert!(
            adaptive
                .infos
                .iter()
                .all(|i| i.strategy == Some(Strategy::SrksAdaptive))
        );
    }
}

#[test]
fn auto_picks_direct_update_on_a_small_2d_lattice() {
    let r = run(params(Strategy::Auto));
    let (strategy, reason) = r.chosen.expect("auto reports its choice");
    eprintln!("auto: {reason}");
    assert_eq!(strategy, Strategy::DirectUpdate, "{reason}");
    assert!(
        reason.contains("nnz(L)") && reason.contains("budget"),
        "{reason}"
    );
    assert!(
        r.infos
            .iter()
            .all(|i| i.strategy == Some(Strategy::DirectUpdate))
    );
    let direct = direct_solutions();
    for (s, u) in r.solutions.iter().enumerate() {
        let e = rel_err(u, &direct[s]);
        assert!(e <= 1e-10, "system {s}: error {e}");
    }
}

#[test]
fn auto_decision_names_the_ordering_it_analysed() {
    let lat = synthetic::spring_network_2d(12, 10, 3);
    let d = krylov_recycle::auto::decide(&lat.matrix, &Params::default());
    assert_eq!(d.strategy, Strategy::DirectUpdate, "{}", d.reason);
    assert_ne!(d.ordering, krylov_recycle::FillOrdering::Auto);
    assert!(
        d.reason.contains(&format!("({} ordering)", d.ordering)),
        "{}",
        d.reason
    );
}

#[test]
fn auto_picks_krylov_under_a_tiny_memory_budget() {
    let lat = synthetic::spring_network_2d(12, 10, 3);
    let k = &lat.matrix;
    let f = vec![1.0; k.nrows];
    let mut solver = SequenceSolver::new(Params {
        strategy: Strategy::Auto,
        auto: AutoParams {
            memory_budget: Some(1024),
            ..AutoParams::default()
        },
        ..Params::default()
    })
    .unwrap();
    assert!(solver.chosen().is_none());
    let mut u = vec![0.0; k.nrows];
    let info = solver.solve(k, &f, None, &mut u).unwrap();
    let (strategy, reason) = solver.chosen().unwrap();
    eprintln!("auto: {reason}");
    assert_eq!(strategy, Strategy::SrksAdaptive, "{reason}");
    assert!(
        reason.contains("nnz(L)") && reason.contains("budget"),
        "{reason}"
    );
    assert!(
        reason.contains("1.0 KiB"),
        "the budget of 1 KiB is stated: {reason}"
    );
    assert_eq!(info.strategy, Some(Strategy::SrksAdaptive));
    assert!(info.rel_residual <= 1e-8);
    // A new sequence (other dimension) chooses again.
    let lat2 = synthetic::spring_network_2d(5, 4, 3);
    let mut u2 = vec![0.0; lat2.matrix.nrows];
    let f2 = vec![1.0; lat2.matrix.nrows];
    solver.solve(&lat2.matrix, &f2, None, &mut u2).unwrap();
    assert!(solver.chosen().is_some());
}

#[test]
fn strategy_names_round_trip() {
    for s in Strategy::ALL {
        assert_eq!(Strategy::from_name(s.name()), Some(s));
    }
    assert_eq!(
        Strategy::from_name("srks-adaptive"),
        Some(Strategy::SrksAdaptive)
    );
    assert_eq!(Strategy::from_name("auto"), Some(Strategy::Auto));
    assert_eq!(Strategy::from_name("nope"), None);
}

/// Every strategy and every variant of the adaptive rules solves the whole sequence to
/// the tolerance, agrees with the direct solve, and keeps the contract of its
/// [`AdaptiveParams`] (no Fischer space when `fischer = 0` and at most `fischer` vectors
/// otherwise, no Ritz refresh when no rule can plan one, at most `per_refresh` vectors per
/// refresh and `max_total` in all, no IC rebuild without `ic_grow`). With `--nocapture` it
/// also prints the iteration totals quoted in `krylov_recycle::adaptive`.
#[test]
fn every_rule_variant_converges_and_keeps_its_contract() {
    let mut rows: Vec<(String, Params)> = vec![
        ("pcg".into(), params(Strategy::Pcg)),
        ("srks".into(), params(Strategy::Srks)),
        ("srks-explicit".into(), params(Strategy::SrksExplicit)),
        (
            "srks-adaptive (defaults)".into(),
            params(Strategy::SrksAdaptive),
        ),
    ];
    let variants: Vec<(&str, AdaptiveParams)> = vec![
        (
            "adaptive: ritz only",
            AdaptiveParams {
                fischer: 0,
                ic_grow: None,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: fischer only",
            AdaptiveParams {
                grow: f64::INFINITY,
                fischer: 4,
                ic_grow: None,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: ic only",
            AdaptiveParams {
                grow: f64::INFINITY,
                fischer: 0,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: ritz every 10",
            AdaptiveParams {
                grow: f64::INFINITY,
                every: Some(10),
                fischer: 0,
                ic_grow: None,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: ritz + ic + fischer 4",
            AdaptiveParams {
                fischer: 4,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: max_total 64",
            AdaptiveParams {
                max_total: Some(64),
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: per_refresh 8",
            AdaptiveParams {
                per_refresh: 8,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: ic_grow 2",
            AdaptiveParams {
                ic_grow: Some(2.0),
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: fischer 8",
            AdaptiveParams {
                fischer: 8,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: grow 1.2",
            AdaptiveParams {
                grow: 1.2,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: delta 1e-5",
            AdaptiveParams {
                refresh_delta: 1e-5,
                ..AdaptiveParams::default()
            },
        ),
        (
            "adaptive: delta 1e-1",
            AdaptiveParams {
                refresh_delta: 1e-1,
                ..AdaptiveParams::default()
            },
        ),
    ];
    for (name, a) in variants {
        rows.push((
            name.into(),
            Params {
                strategy: Strategy::SrksAdaptive,
                adaptive: a,
                ..Params::default()
            },
        ));
    }
    let direct = direct_solutions();
    for (name, p) in rows {
        let t = std::time::Instant::now();
        let r = run(p.clone());
        check_contract(&name, &p, &r, &direct);
        let secs = t.elapsed().as_secs_f64();
        let it: Vec<usize> = r.infos.iter().map(|i| i.iterations).collect();
        let added: usize = r.infos.iter().map(|i| i.ritz_added).sum();
        let last = r.infos.last().unwrap();
        // Median over the later systems of |g_0| / |f| after the recycled corrections.
        let nf = (NX as f64).sqrt();
        let mut g0: Vec<f64> = r.infos[1..].iter().map(|i| i.residuals[0] / nf).collect();
        g0.sort_by(f64::total_cmp);
        eprintln!(
            "{name:28} total {:6}  first {:4}  last {:4}  recycled {:3} (+{added})  g0 {:.1e}  {secs:.2} s  {:?}",
            it.iter().sum::<usize>(),
            it[0],
            it[SYSTEMS - 1],
            last.recycled,
            g0[g0.len() / 2],
            &it[1..]
                .chunks(6)
                .map(|c| c.iter().sum::<usize>() / c.len())
                .collect::<Vec<_>>()
        );
    }
}

/// The assertions of [`every_rule_variant_converges_and_keeps_its_contract`] for one run.
fn check_contract(name: &str, p: &Params, r: &Run, direct: &[Vec<f64>]) {
    for (s, (info, u)) in r.infos.iter().zip(&r.solutions).enumerate() {
        assert!(
            info.rel_residual <= p.tol,
            "{name}, system {s}: residual {}",
            info.rel_residual
        );
        let e = rel_err(u, &direct[s]);
        assert!(
            e <= 1e-5,
            "{name}, system {s}: error {e} against the direct solve"
        );
    }
    if p.strategy != Strategy::SrksAdaptive {
        return;
    }
    let a = &p.adaptive;
    let later = &r.infos[1..];
    for (s, info) in later.iter().enumerate() {
        let s = s + 1;
        assert!(
            info.initial_space <= a.fischer,
            "{name}, system {s}: {info:?}"
        );
        assert!(
            info.ritz_added <= a.per_refresh,
            "{name}, system {s}: {info:?}"
        );
        if a.grow == f64::INFINITY && a.every.is_none() {
            assert_eq!(
                info.ritz_added, 0,
                "{name}, system {s}: no rule plans a refresh"
            );
        }
        if a.ic_grow.is_none() {
            assert_eq!(info.precond_attempts, 0, "{name}, system {s}: IC rebuilt");
        }
    }
    if let Some(max) = a.max_total {
        let first = r.infos[0].recycled.max(r.infos[1].recycled);
        let most = r.infos.iter().map(|i| i.recycled).max().unwrap();
        assert!(
            most <= max.max(first),
            "{name}: {most} recycled vectors > {max}"
        );
    }
    if a.fischer > 0 {
        assert!(
            later.iter().any(|i| i.initial_space > 0),
            "{name}: the Fischer space is never used"
        );
    }
}
