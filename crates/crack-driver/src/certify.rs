//! Certified inexact solves for the elastic-prediction algorithm.
//!
//! Each elastic-prediction step (paper §2.2.2) needs only *which* bond has the smallest
//! critical load factor λ_b under the unit-load solution `u`; solving `K u = f` to the
//! full tolerance is more than that. [`Certifier::accepts`] lets the iterative solver
//! stop as soon as the choice provably cannot change:
//!
//! 1. The solver supplies an iterate `u_i` and a bound `E ≥ ‖u − u_i‖_K`
//!    ([`krylov_recycle::SequenceSolver::solve_certified`]).
//! 2. For each intact beam the strain and the relative-rotation magnitude can then move
//!    by at most `E·s_ε` and `E·s_θ`. The beam alone gives a rigorous `s`
//!    ([`beam_fem::kinematic_sensitivity`], Cauchy–Schwarz with `K ⪰ K_e`), but the
//!    sliver facets of a random Voronoi tessellation make some beams so compliant that
//!    this bound certifies nothing. The particles are held by all their beams, so `s`
//!    is the smaller of that bound and the *point* estimate `(1/√K_ii + 1/√K_jj)/L`
//!    (strain; `1/√K_ii + 1/√K_jj` for rotation) from the diagonal of the current `K`
//!    at the two particles' dofs: the compliance each particle would have if its
//!    neighbours did not move. That is an estimate (it underrates the compliance of a
//!    particle whose neighbours move with it), like the `λ_min` inside `E`.
//! 3. The paper's λ(ε, θ) decreases in `|ε|` and in `θ` (for the thresholds of each bond,
//!    [`Problem::bond_criterion`]), so every λ_b lies in
//!    `[λ(|ε|+E s_ε, θ+E s_θ), λ(|ε|−E s_ε, θ−E s_θ)]` (differences clamped at 0).
//! 4. The step is certified when the upper end for the weakest bond of `u_i` is below
//!    the lower end of every other bond, and its own interval is narrower than
//!    `load_tolerance` of its λ (the recorded load factor and force need an accuracy
//!    too, not just the bond). When the two smallest factors are too close to
//!    separate, the test never passes and the solve runs to the full tolerance.
//!
//! Neither estimate is a proof; the tests check that the crack path equals a direct
//! solve's, step by step, on P0 and PA lattices, and `cargo xtask bench-*` runs compare
//! whole crack paths. The load
//! factor recorded for a certified step is then within `load_tolerance` of the exact
//! one; the force also carries the error of `u_i` in the reaction.
//!
//! Measured on P0 (60 systems): with `load_tolerance` = 1e-2, PCG saves 5 % and
//! srks-explicit 17 % of the iterations; with 1e-3 almost nothing, because the bound on
//! the load factor's interval only gets that narrow near the full tolerance.

use beam_fem::{BreakingCriterion, KinematicSensitivity, bond_kinematics_free};
use krylov_recycle::{Certificate, CsrMatrix};

use crate::model::Problem;

/// Iterations between two certification tests (each costs one pass over the bonds).
const CHECK_EVERY: usize = 4;

/// Default largest relative width of the weakest bond's load-factor interval.
pub const DEFAULT_LOAD_TOLERANCE: f64 = 1e-2;

/// The certification test of one run (per-bond sensitivities computed once).
#[derive(Debug)]
pub struct Certifier {
    /// Per beam: the rigorous single-beam bound.
    beam: Vec<KinematicSensitivity>,
    /// Per beam: min(beam bound, point estimate) for the current matrix.
    sensitivity: Vec<KinematicSensitivity>,
    load_tolerance: f64,
    /// Tests done and tests passed over the run.
    pub checks: usize,
    pub certified: usize,
}

impl Certifier {
    /// Sensitivities of every beam of `problem`; a step certifies when the weakest
    /// bond's load factor is known to `load_tolerance` (relative).
    pub fn new(problem: &Problem, load_tolerance: f64) -> Self {
        let beam: Vec<_> = (0..problem.lattice.bonds.len())
            .map(|b| beam_fem::kinematic_sensitivity(&problem.model, b))
            .collect();
        Self {
            sensitivity: beam.clone(),
            beam,
            load_tolerance,
            checks: 0,
            certified: 0,
        }
    }

    /// Takes the point estimates from the diagonal of `k`, the free-dof stiffness of the
    /// system about to be solved.
    pub fn refresh(&mut self, problem: &Problem, k: &CsrMatrix) {
        let diag = k.diagonal();
        let dpp = problem.dofmap.dofs_per_particle;
        let dim = problem.lattice.dim;
        // 1/√K_dd of the particle's most compliant translation / rotation (0 if fixed).
        let point = |p: u32, dofs: std::ops::Range<usize>| {
            dofs.filter_map(|d| problem.dofmap.free_index[p as usize * dpp + d])
                .map(|f| 1.0 / diag[f as usize].sqrt())
                .fold(0.0, f64::max)
        };
        let rotations = if dim == 2 { 2..3 } else { 3..6 };
        for (b, (s, beam)) in self.sensitivity.iter_mut().zip(&self.beam).enumerate() {
            let e = problem.model.element(b);
            let strain = (point(e.i, 0..dim) + point(e.j, 0..dim)) / e.length;
            let rotation = point(e.i, rotations.clone()) + point(e.j, rotations.clone());
            *s = KinematicSensitivity {
                strain: strain.min(beam.strain),
                rotation: rotation.min(beam.rotation),
            };
        }
    }

    /// Whether the weakest bond under `cert.u` is the weakest under every displacement
    /// within `cert.energy_error` of it, among the intact breakable bonds.
    pub fn accepts(&mut self, problem: &Problem, intact: &[bool], cert: &Certificate<'_>) -> bool {
        if !cert.iteration.is_multiple_of(CHECK_EVERY) || !cert.energy_error.is_finite() {
            return false;
        }
        self.checks += 1;
        let e = cert.energy_error;
        // Weakest bond (λ, its interval) and the two smallest lower ends.
        let mut weakest: Option<(usize, f64, f64, f64)> = None;
        let mut lows = [(usize::MAX, f64::INFINITY); 2];
        for (b, s) in self.sensitivity.iter().enumerate() {
            if !(intact[b] && problem.breakable[b]) {
                continue;
            }
            let k = bond_kinematics_free(&problem.model, &problem.dofmap, cert.u, b);
            let (strain, rotation) = (k.strain.abs(), k.rotation);
            let (ds, dr) = (e * s.strain, e * s.rotation);
            // The bond's own thresholds (strength disorder): λ stays decreasing in |ε| and θ.
            let crit = problem.bond_criterion(b);
            let lambda = crit.critical_factor(strain, rotation);
            let low = crit.critical_factor(strain + ds, rotation + dr);
            if weakest.is_none_or(|(_, l, _, _)| lambda < l) {
                let high = crit.critical_factor((strain - ds).max(0.0), (rotation - dr).max(0.0));
                weakest = Some((b, lambda, low, high));
            }
            if low < lows[1].1 {
                lows[1] = (b, low);
                if lows[1].1 < lows[0].1 {
                    lows.swap(0, 1);
                }
            }
        }
        let Some((b, lambda, low, high)) = weakest else {
            return false;
        };
        let rival = if lows[0].0 == b { lows[1].1 } else { lows[0].1 };
        let ok = high < rival && high - low <= self.load_tolerance * lambda;
        self.certified += usize::from(ok);
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RunConfig;

    fn problem() -> Problem {
        let mut c = RunConfig::builtin("p0").unwrap();
        c.scale_cells(&[10, 10]).unwrap();
        Problem::build(&c).unwrap()
    }

    fn exact(p: &Problem) -> Vec<f64> {
        let k = p.stiffness(&vec![true; p.lattice.bonds.len()]);
        let f = p.load(&vec![true; p.lattice.bonds.len()]);
        let mut s = krylov_recycle::cholesky_updown::UpdatableCholesky::new(&k).unwrap();
        let mut u = f.clone();
        s.solve_in_place(&mut u).unwrap();
        u
    }

    #[test]
    fn the_exact_solution_is_certified_and_a_loose_bound_is_not() {
        let p = problem();
        let intact = vec![true; p.lattice.bonds.len()];
        let u = exact(&p);
        let mut c = Certifier::new(&p, DEFAULT_LOAD_TOLERANCE);
        let cert = |energy_error| Certificate {
            iteration: CHECK_EVERY,
            u: &u,
            energy_error,
        };
        assert!(c.accepts(&p, &intact, &cert(0.0)));
        // An error as large as the solution itself cannot separate anything.
        let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!(!c.accepts(&p, &intact, &cert(norm * 1e3)));
        assert_eq!((c.checks, c.certified), (2, 1));
    }

    /// Whatever displacement lies within the certified distance, the weakest bond is the
    /// same. The perturbations are the worst cases for the bound: `±K⁻¹g/‖K⁻¹g‖_K` for
    /// the strain and rotation rows `g` of the five weakest bonds, the directions that
    /// move one measure the most per unit energy.
    #[test]
    fn worst_case_perturbations_within_the_bound_keep_the_weakest_bond() {
        let p = problem();
        let n_b = p.lattice.bonds.len();
        let intact = vec![true; n_b];
        let u = exact(&p);
        let k = p.stiffness(&intact);
        let mut direct = krylov_recycle::cholesky_updown::UpdatableCholesky::new(&k).unwrap();
        let factors = p.critical_factors(&p.full_displacement(&u, 1.0), &intact, None);
        let mut order: Vec<usize> = (0..n_b).collect();
        order.sort_by(|&a, &b| factors[a].total_cmp(&factors[b]));
        let weakest = |v: &[f64]| {
            let f = p.critical_factors(&p.full_displacement(v, 1.0), &intact, None);
            (0..n_b).min_by(|&a, &b| f[a].total_cmp(&f[b])).unwrap()
        };
        let b0 = order[0];
        assert_eq!(weakest(&u), b0);
        let mut c = Certifier::new(&p, DEFAULT_LOAD_TOLERANCE);
        // Largest certified error, by bisection on a log scale.
        let (mut lo, mut hi) = (1e-12f64, 1.0f64);
        for _ in 0..50 {
            let mid = (lo * hi).sqrt();
            let cert = Certificate {
                iteration: CHECK_EVERY,
                u: &u,
                energy_error: mid,
            };
            if c.accepts(&p, &intact, &cert) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        assert!(
            hi / lo < 1.01 && lo > 1e-12,
            "no certified margin: {lo} {hi}"
        );
        let dpp = p.dofmap.dofs_per_particle;
        let free = |g: usize| p.dofmap.free_index[g].map(|f| f as usize);
        let mut tried = 0;
        for &b in &order[..5] {
            let e = p.model.element(b);
            let (gi, gj) = (e.i as usize * dpp, e.j as usize * dpp);
            let mut rows = vec![vec![0.0; u.len()], vec![0.0; u.len()]];
            for d in 0..2 {
                if let Some(fi) = free(gi + d) {
                    rows[0][fi] -= e.n[d] / e.length;
                }
                if let Some(fj) = free(gj + d) {
                    rows[0][fj] += e.n[d] / e.length;
                }
            }
            for (g, sign) in [(gi + 2, 1.0), (gj + 2, -1.0)] {
                if let Some(f) = free(g) {
                    rows[1][f] += sign;
                }
            }
            for row in rows {
                let mut w = row.clone();
                direct.solve_in_place(&mut w).unwrap();
                let energy = row.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>().sqrt();
                if energy == 0.0 {
                    continue;
                }
                for sign in [1.0, -1.0] {
                    let v: Vec<f64> = u
                        .iter()
                        .zip(&w)
                        .map(|(x, y)| x + sign * 0.999 * lo * y / energy)
                        .collect();
                    assert_eq!(weakest(&v), b0, "bond {b}, sign {sign}");
                    tried += 1;
                }
            }
        }
        assert!(tried >= 16);
        // Just beyond the bound, one of these directions may swap the weakest bond; the
        // bound is then tight. Not asserted: the bound is only required to be safe.
    }
}
