//! How much of the backward solve a deferred solve could skip at best.
//!
//! Elastic prediction (paper §2.2.2) needs from each solution only the bond with the
//! smallest critical load factor λ*. The values of `u` in a subtree of the elimination
//! tree that holds no dof of a bond whose factor is near λ* could be left stale, if a
//! bound proved that their change cannot move one of those bonds below λ* (the design
//! discussed in `docs/performance.md`, "Below the floor"). This program measures the
//! ceiling of that idea, as if the bound were perfect: it runs the elastic-prediction
//! sequence with an updated nested-dissection factor and, at each step, counts the
//! entries of L outside the columns that hold a dof of a bond with λ_b ≤ m·λ* or of the
//! last broken bond (whose columns of L changed), and their ancestors: the columns a
//! backward solve must still compute.
//!
//! The reaction is left out of the hot set (it can be had exactly from the forward
//! solution, `fᵀu = ‖L⁻¹f‖²`); set `WITH_LOADED=1` to count the bonds at loaded
//! particles as hot too. A break that would cut a fragment loose (the driver pins it) is
//! refused here and the bond kept, so the path can differ from `crack run`'s after one.
//! L is copied out column by column, so large 3D problems need twice the factor's memory.
//!
//! ```sh
//! cargo run --release -p crack-driver --example deferral_ceiling -- pa 400
//! cargo run --release -p crack-driver --example deferral_ceiling -- pb 1500 20,20,20
//! ```

use std::collections::HashSet;

mod common;

use common::Tree;

/// Margins m of the hot set λ_b ≤ m·λ*.
const MARGINS: [f64; 5] = [1.0, 1.001, 1.01, 1.05, 1.2];

/// Marks `column` and its ancestors with `tag`; returns the entries newly marked.
fn mark_path(tree: &Tree, mut column: usize, tag: u32, marks: &mut [u32]) -> usize {
    let mut added = 0;
    while column != usize::MAX && marks[column] != tag {
        marks[column] = tag;
        added += tree.entries(column);
        column = tree.parent[column];
    }
    added
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: deferral_ceiling PROBLEM STEPS [CELLS, e.g. 20,20,20]";
    let name = args.get(1).ok_or(usage)?;
    let steps: usize = args.get(2).ok_or(usage)?.parse()?;
    let with_loaded = std::env::var_os("WITH_LOADED").is_some();
    let p = common::problem(name, args.get(3))?;
    let bonds = p.lattice.bonds.len();
    let mut intact = vec![true; bonds];
    let k = p.stiffness(&intact);
    let f = p.load(&intact);
    let mut chol = common::nested_factor(&k)?;
    let tree = Tree::of(&chol);
    let mut position = vec![0usize; k.nrows];
    for (i, &d) in chol.permutation().iter().enumerate() {
        position[d] = i;
    }
    let loaded: HashSet<usize> = p.loaded_bonds.iter().copied().collect();
    let mut marks = vec![u32::MAX; k.nrows];
    let mut share_sum = [0.0; MARGINS.len()];
    let mut kept = Vec::new();
    let mut u = vec![0.0; k.nrows];
    let mut u_full = vec![0.0; p.dofmap.n_dofs()];
    let mut done = 0;
    let mut previous: Option<usize> = None;
    for step in 0..steps {
        u.copy_from_slice(&f);
        chol.solve_in_place(&mut u)?;
        p.full_displacement_into(&u, 1.0, &mut u_full);
        let mut factors = p.critical_factors(&u_full, &intact, None);
        for &b in &kept {
            factors[b] = f64::INFINITY;
        }
        let Some((weakest, lambda)) = factors
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, l)| l.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))
        else {
            break;
        };
        let mut line = format!("{step}");
        for (mi, &m) in MARGINS.iter().enumerate() {
            let tag = u32::try_from(step * MARGINS.len() + mi)?;
            let (mut hot_entries, mut hot_bonds) = (0, 0);
            // The path of the last change: its columns of L and of the forward solution
            // changed, so the bound on a stale subtree does not cover them.
            if let Some(b) = previous {
                for &d in &p.removal(b).dofs {
                    hot_entries += mark_path(&tree, position[d as usize], tag, &mut marks);
                }
            }
            for b in 0..bonds {
                if factors[b] <= m * lambda || (with_loaded && intact[b] && loaded.contains(&b)) {
                    hot_bonds += 1;
                    for &d in &p.removal(b).dofs {
                        hot_entries += mark_path(&tree, position[d as usize], tag, &mut marks);
                    }
                }
            }
            let share = 1.0 - hot_entries as f64 / tree.total as f64;
            share_sum[mi] += share;
            line += &format!("  m = {m}: {hot_bonds} hot bonds, {share:.3} of L outside");
        }
        if step % 20 == 0 {
            eprintln!("{line}");
        }
        done += 1;
        previous = common::break_or_keep(&mut chol, &p, &mut intact, &mut kept, weakest)
            .then_some(weakest);
    }
    println!(
        "{name}: {done} steps ({} breaks refused for a fragment), nnz(L) {}, loaded bonds hot: {with_loaded}",
        kept.len(),
        tree.total
    );
    for (m, sum) in MARGINS.iter().zip(share_sum) {
        println!(
            "margin {m}: mean share of L outside the hot columns {:.3}",
            sum / done.max(1) as f64
        );
    }
    Ok(())
}
