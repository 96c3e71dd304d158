//! The evolving system of a run: intact bonds, the current stiffness `K^k`, the changes
//! not yet given to the solver, and the fragments a break cuts off.
//!
//! Breaking a bond subtracts its explicit stiffness change `ΔK = −Lᵀ K_ij L` (paper 2.2.2,
//! step 3) from `K`. When the break cuts a cluster off ([`crate::connectivity`]), each side
//! is checked for rigid-body modes left free by its constraints. A free side carrying a
//! loaded dof means the specimen has failed; any other free side is removed from the
//! system by pinning its free dofs (adding their initial diagonal stiffness, an explicit
//! change the recycling solvers absorb), which is elimination with the dimension kept.

use krylov_recycle::{CsrMatrix, SymBlock};

use super::RunStatus;
use crate::connectivity::{Connectivity, Cut};
use crate::model::Problem;

/// The evolving state of a run.
pub(super) struct State {
    pub(super) intact: Vec<bool>,
    /// `K^k`, kept for the sequence solvers; `None` for the decomposed solver, which
    /// holds its own parts' rows.
    pub(super) k: Option<CsrMatrix>,
    /// Diagonal of K^0 per free dof: the stiffness used to pin fragments.
    pub(super) k0_diag: Vec<f64>,
    pub(super) conn: Connectivity,
    pub(super) pinned: Vec<bool>,
    pub(super) fragments: Vec<(u32, u32)>,
    /// Changes since the last solve.
    pub(super) pending: Vec<SymBlock>,
    /// The unit load of the intact bonds; `None` after a break at a prescribed particle
    /// (no other break changes f^el = −K_fp u_p).
    pub(super) load: Option<Vec<f64>>,
}

impl State {
    /// The intact state, with `K⁰` assembled if `keep_matrix`.
    pub(super) fn new(problem: &Problem, keep_matrix: bool) -> Self {
        let intact = vec![true; problem.lattice.bonds.len()];
        let k = keep_matrix.then(|| problem.stiffness(&intact));
        let k0_diag = problem.stiffness_diagonal(&intact);
        let bonds: Vec<[u32; 2]> = problem.lattice.bonds.iter().map(|b| [b.i, b.j]).collect();
        let conn = Connectivity::new(problem.lattice.len(), &bonds, &intact);
        Self {
            intact,
            k,
            k0_diag,
            conn,
            pinned: vec![false; problem.lattice.len()],
            fragments: Vec::new(),
            pending: Vec::new(),
            load: None,
        }
    }

    /// Fills `load` with the unit load f^el of the current intact bonds if a break
    /// invalidated it.
    pub(super) fn ensure_load(&mut self, problem: &Problem) {
        if self.load.is_none() {
            self.load = Some(problem.load(&self.intact));
        }
    }

    /// Breaks bond `b` at solved step `step`; `Err` with the failed status when the break
    /// cuts the loaded set from the supports.
    pub(super) fn break_bond(
        &mut self,
        problem: &Problem,
        b: usize,
        step: usize,
    ) -> Result<(), RunStatus> {
        self.intact[b] = false;
        let bond = &problem.lattice.bonds[b];
        if problem.constrained[bond.i as usize] || problem.constrained[bond.j as usize] {
            self.load = None;
        }
        let change = problem.removal(b);
        if let Some(k) = self.k.as_mut() {
            k.add_sym_block(&change)
                .expect("a bond's dofs are in the stiffness pattern");
        }
        self.pending.push(change);
        let bond = problem.lattice.bonds[b];
        let Cut::Split {
            split,
            old_label,
            new_label: _,
        } = self.conn.cut(bond.i, bond.j, &self.intact)
        else {
            return Ok(());
        };
        let rest: Vec<u32> = (0..problem.lattice.len() as u32)
            .filter(|&p| problem.constrained[p as usize] && self.conn.label(p) == old_label)
            .collect();
        let split_constrained: Vec<u32> = split
            .iter()
            .copied()
            .filter(|&p| problem.constrained[p as usize])
            .collect();
        for (side, constrained) in [(None, rest), (Some(&split), split_constrained)] {
            if is_supported(problem, &constrained) {
                continue;
            }
            let members: Vec<u32> = match side {
                Some(s) => s.clone(),
                None => (0..problem.lattice.len() as u32)
                    .filter(|&p| self.conn.label(p) == old_label)
                    .collect(),
            };
            if members.iter().any(|&p| problem.loaded_particle[p as usize]) {
                return Err(RunStatus::LoadedSetCut { step });
            }
            self.pin(problem, &members);
            self.fragments.push((step as u32, members.len() as u32));
            tracing::info!(
                step,
                particles = members.len(),
                "fragment removed from the system"
            );
        }
        Ok(())
    }

    fn pin(&mut self, problem: &Problem, members: &[u32]) {
        let dpp = problem.dofmap.dofs_per_particle;
        for &p in members {
            if self.pinned[p as usize] {
                continue;
            }
            self.pinned[p as usize] = true;
            for d in 0..dpp {
                if let Some(f) = problem.dofmap.free_index[p as usize * dpp + d] {
                    let change = SymBlock {
                        dofs: vec![f],
                        block: vec![self.k0_diag[f as usize]],
                    };
                    if let Some(k) = self.k.as_mut() {
                        k.add_sym_block(&change)
                            .expect("diagonal is in the pattern");
                    }
                    self.pending.push(change);
                }
            }
        }
    }
}

/// Whether the prescribed dofs of `particles` remove every rigid-body mode.
fn is_supported(problem: &Problem, particles: &[u32]) -> bool {
    let dpp = problem.dofmap.dofs_per_particle;
    let mut dofs = Vec::new();
    for &p in particles {
        let x = problem.lattice.nuclei[p as usize];
        for d in 0..dpp {
            if problem.dofmap.free_index[p as usize * dpp + d].is_none() {
                dofs.push((x, d as u8));
            }
        }
    }
    crate::rigid::free_motions(problem.lattice.dim, &dofs).0 == 0
}

#[cfg(test)]
mod tests {
    use krylov_recycle::{Params, SequenceSolver, Strategy};

    use super::*;
    use crate::config::RunConfig;

    fn small_problem() -> Problem {
        let mut c = RunConfig::builtin("p0").unwrap();
        c.scale_cells(&[8, 8]).unwrap();
        Problem::build(&c).unwrap()
    }

    #[test]
    fn an_isolated_particle_is_pinned_and_the_system_stays_solvable() {
        let problem = small_problem();
        let mut state = State::new(&problem, true);
        // An interior particle: not constrained, all its bonds broken one by one.
        let p = (0..problem.lattice.len() as u32)
            .find(|&p| {
                !problem.constrained[p as usize] && problem.lattice.boundary[p as usize] == 0
            })
            .unwrap();
        let own: Vec<usize> = (0..problem.lattice.bonds.len())
            .filter(|&b| problem.lattice.bonds[b].i == p || problem.lattice.bonds[b].j == p)
            .collect();
        for (k, &b) in own.iter().enumerate() {
            state.break_bond(&problem, b, k).unwrap();
        }
        assert_eq!(state.fragments.len(), 1);
        assert_eq!(state.fragments[0].1, 1);
        assert!(state.pinned[p as usize]);
        // K must still be SPD: a direct solve succeeds, and the pinned dofs stay at zero
        // because nothing loads them.
        let f = problem.load(&state.intact);
        let mut solver = SequenceSolver::new(Params {
            strategy: Strategy::Direct,
            ..Params::default()
        })
        .unwrap();
        let mut u = vec![0.0; f.len()];
        let k = state.k.as_ref().unwrap();
        let info = solver.solve(k, &f, None, &mut u).unwrap();
        assert!(info.rel_residual < 1e-10, "{info:?}");
        let dpp = problem.dofmap.dofs_per_particle;
        let umax = u.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for d in 0..dpp {
            if let Some(i) = problem.dofmap.free_index[p as usize * dpp + d] {
                assert!(
                    u[i as usize].abs() <= 1e-12 * umax,
                    "pinned dof moved: {}",
                    u[i as usize]
                );
            }
        }
        // The rest of the lattice still carries load.
        let u_full = problem.full_displacement(&u, 1.0);
        assert!(problem.reaction(&u_full, &state.intact) > 0.0);
    }

    #[test]
    fn support_rank_sees_missing_rigid_modes() {
        let problem = small_problem();
        let all: Vec<u32> = (0..problem.lattice.len() as u32)
            .filter(|&p| problem.constrained[p as usize])
            .collect();
        assert!(is_supported(&problem, &all));
        // The bottom face alone (y held) leaves the x translation free.
        let bottom: Vec<u32> = problem
            .lattice
            .face_particles(lattice_mesh::Face::YMin)
            .into_iter()
            .filter(|&p| {
                let dpp = problem.dofmap.dofs_per_particle;
                problem.dofmap.free_index[p as usize * dpp].is_some()
            })
            .collect();
        assert!(!is_supported(&problem, &bottom));
    }
}
