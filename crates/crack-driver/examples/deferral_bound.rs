//! How much of the backward solve a deferred solve skips with a rigorous bound.
//!
//! `deferral_ceiling` counts what a perfect bound would let a backward solve skip. This
//! program runs the deferral itself, beside an exact solve of every system that checks
//! it, and counts the entries of L the deferred solve would read.
//!
//! # The deferred solve
//! Let `T` be a subtree of the column elimination tree and `S` the rows of its columns
//! outside it (the pattern of its root). While no change touches `T` (no broken bond has
//! a dof in it), `u_T = K_TT⁻¹ (f_T − K_TS u_S)` with the same `K_TT`, `K_TS`, `f_T`, so
//! its values can stay those of the system at which it was last exact, `u_T⁰`, with the
//! boundary values of that system `u_S⁰` (the *level* `T`): the true values are
//! `u_T⁰ + x*`, `x*` the discrete harmonic extension into `T` of `δ = u_S − u_S⁰`.
//! Levels nest: a level whose boundary lies inside a newer level keeps the `δ` it had when
//! that level was made (frozen), and its true values are the sum of its own extension
//! and the enclosing levels'. At each system:
//! 1. `C`, the columns computed, is the path of the last broken bond (its columns of L
//!    changed) and the ancestors of every bond whose factor at the last system was known
//!    and within `m·λ*` (the margin `m` is the program's argument). The columns of `C`
//!    inside a level are first brought to the last system's values, top down (each
//!    reads its column of L; the level's root moves down, a branch makes new levels).
//! 2. Every subtree hanging off `C` that is not a level already becomes one.
//! 3. Energy bound of a level: for any rigid motion `r`, the energy of `x* − r` over the
//!    bonds touching `T` is at most `B = Σ e_b(δ − r)` over the bonds between `T` and the
//!    rest (their `T` end held at zero; prescribed dofs do not move), since `x*` minimises
//!    the energy of those bonds among all extensions and their energy at `x*` is ≥ 0; `r`
//!    is the least-squares fit. A bond's strain and relative rotation then lie within
//!    `s·Σ √B` (the sum over the levels holding it, plus 10⁻¹⁰ of the solution's energy
//!    norm for the rounding of the solves) of their values at `u⁰ + Σ r`, with the
//!    sensitivity `s` of [`beam_fem::patch_sensitivity`] (`PATCH=common`, or `beam` for
//!    [`beam_fem::kinematic_sensitivity`]), which bounds its factor from below.
//! 4. λ* is the smallest factor of the bonds whose dofs are all computed. While a level
//!    holds a bond whose bound is not above λ*, the outermost level around it is split:
//!    its top chain of columns is computed, its children become levels of its own `u⁰`.
//!
//! The exact solution of every system checks the result: the bond chosen must be the
//! exact weakest, and every bound must hold. The reaction is taken as known (from the
//! forward solution, `fᵀu = ‖L⁻¹f‖²`); a break that would cut a fragment loose is refused
//! and the bond kept, as in `deferral_ceiling`.
//!
//! ```sh
//! cargo run --release -p crack-driver --example deferral_bound -- pa 361 1.2
//! cargo run --release -p crack-driver --example deferral_bound -- pb 400 1.2 20,20,20
//! ```

use std::cmp::Reverse;
use std::collections::BinaryHeap;

mod common;

use beam_fem::{BreakingCriterion, KinematicSensitivity, Patch};
use common::Tree;
use crack_driver::model::Problem;

const NONE: u32 = u32::MAX;

/// What the bounds read: the problem, the factor's tree and orderings.
struct Ctx<'a> {
    p: &'a Problem,
    tree: Tree,
    /// `perm[column]`: the free dof of a column.
    perm: Vec<usize>,
    /// Per global dof its column (`NONE` if prescribed).
    col_of_dof: Vec<u32>,
    /// Per free dof its global dof.
    global: Vec<usize>,
    stiffness: Vec<Vec<f64>>,
    dim: usize,
    dpp: usize,
    nr: usize,
}

impl Ctx<'_> {
    fn dofs(&self, b: usize) -> impl Iterator<Item = usize> {
        let e = self.p.model.element(b);
        let (i, j, dpp) = (e.i as usize, e.j as usize, self.dpp);
        (0..2 * dpp).map(move |a| {
            if a < dpp {
                i * dpp + a
            } else {
                j * dpp + a - dpp
            }
        })
    }

    /// The bond's first column: the stale subtree holding it is the one the bond touches.
    fn first(&self, b: usize) -> Option<usize> {
        self.dofs(b)
            .filter_map(|g| (self.col_of_dof[g] != NONE).then_some(self.col_of_dof[g] as usize))
            .min()
    }

    /// Rigid motion `q` (translations, then rotations about `x0`) at global dof `g`.
    fn rigid(&self, g: usize, x0: [f64; 3], q: usize) -> f64 {
        let x = self.p.lattice.nuclei[g / self.dpp];
        let r = [x[0] - x0[0], x[1] - x0[1], x[2] - x0[2]];
        crack_driver::rigid::value(self.dim, q, (g % self.dpp) as u8, r, 1.0)
    }

    fn energy(&self, b: usize, w: &[f64]) -> f64 {
        let kb = &self.stiffness[b];
        let m = w.len();
        (0..m)
            .map(|r| w[r] * (0..m).map(|c| kb[r * m + c] * w[c]).sum::<f64>())
            .sum()
    }
}

/// A level: a subtree left at the values of the system at which it was last exact.
#[derive(Default)]
struct Level {
    root: usize,
    alive: bool,
    /// Boundary values (on the pattern of `root`) of that system.
    boundary: Vec<f64>,
    /// `δ` frozen when the level's boundary went inside a newer level.
    frozen: Option<Vec<f64>>,
    /// The enclosing level (`NONE`: the boundary is computed).
    parent: u32,
    /// Rigid fit, its origin and `√B`, kept while frozen.
    fit: Vec<f64>,
    x0: [f64; 3],
    root_b: f64,
    cached: bool,
    /// `Σ √B` over this level and the enclosing ones.
    acc: f64,
    /// Intact bonds whose first column's innermost level is this one; their bounds.
    touching: Vec<usize>,
    lows: Vec<f64>,
    /// Bonds crossing the level's boundary (first column within it, a dof outside).
    crossing: Vec<usize>,
    version: u32,
}

/// Per system: entries of L read, by cause.
#[derive(Default, Clone, Copy)]
struct Reads {
    computed: usize,
    opened: usize,
    split: usize,
}

impl Reads {
    /// The reads as shares of `total` entries: all, then by cause.
    fn shares(&self, total: f64) -> String {
        let share = |x: usize| x as f64 / total;
        format!(
            "{:.3} (computed {:.3}, opened {:.3}, split {:.3})",
            share(self.computed + self.opened + self.split),
            share(self.computed),
            share(self.opened),
            share(self.split)
        )
    }
}

/// The deferral's state.
struct Deferral<'a> {
    cx: &'a Ctx<'a>,
    levels: Vec<Level>,
    /// Innermost level of each column (`NONE`: computed).
    owner: Vec<u32>,
    /// Free dofs: exact on computed columns, the level's `u⁰` elsewhere.
    stored: Vec<f64>,
    /// All dofs: the evaluation point `u⁰ + Σ r` (prescribed values included).
    eval: Vec<f64>,
    /// Scratch per column: a boundary's values, and `δ` per free dof.
    then: Vec<f64>,
    delta: Vec<f64>,
}

impl<'a> Deferral<'a> {
    fn within(&self, col: usize, level: u32) -> bool {
        let mut id = self.owner[col];
        while id != NONE {
            if id == level {
                return true;
            }
            id = self.levels[id as usize].parent;
        }
        false
    }

    fn dof_within(&self, g: usize, level: u32) -> bool {
        let c = self.cx.col_of_dof[g];
        c != NONE && self.within(c as usize, level)
    }

    fn refresh_parents(&mut self) {
        let tree = &self.cx.tree;
        for id in 0..self.levels.len() {
            if self.levels[id].alive {
                let p = tree.parent[self.levels[id].root];
                let level = &mut self.levels[id];
                level.parent = if p == usize::MAX { NONE } else { self.owner[p] };
                if level.parent == NONE && level.frozen.is_some() {
                    // Its boundary is computed again: δ is live.
                    level.frozen = None;
                    level.cached = false;
                }
            }
        }
    }

    fn outermost(&self, mut id: u32) -> u32 {
        while self.levels[id as usize].parent != NONE {
            id = self.levels[id as usize].parent;
        }
        id
    }

    /// A new level rooted at `root` over the columns below it that are computed or
    /// `of` (stopping at other levels, which it then encloses).
    fn make_level(&mut self, root: usize, of: u32, boundary: Vec<f64>) -> u32 {
        let id = self.levels.len() as u32;
        let mut stack = vec![root];
        while let Some(j) = stack.pop() {
            self.owner[j] = id;
            stack.extend(
                self.cx.tree.children[j]
                    .iter()
                    .filter(|&&c| self.owner[c] == of),
            );
        }
        self.levels.push(Level {
            root,
            alive: true,
            boundary,
            parent: NONE,
            ..Level::default()
        });
        id
    }

    /// Column `c`, the root of an outermost level, takes `value`: the level's root moves
    /// to its first own child, its other own children become levels of the same `u⁰`.
    /// Returns how many own children it had.
    fn open(&mut self, c: usize, value: f64) -> usize {
        let tree = &self.cx.tree;
        let l = self.owner[c];
        debug_assert_eq!(self.levels[l as usize].root, c);
        for (&j, &b) in tree
            .pattern(c)
            .iter()
            .zip(&self.levels[l as usize].boundary)
        {
            self.then[j] = b;
        }
        let d = self.cx.perm[c];
        self.then[c] = self.stored[d];
        self.set(d, value);
        self.owner[c] = NONE;
        let own: Vec<usize> = tree.children[c]
            .iter()
            .copied()
            .filter(|&ch| self.owner[ch] == l)
            .collect();
        let boundary_of = |this: &Self, ch: usize| -> Vec<f64> {
            tree.pattern(ch).iter().map(|&j| this.then[j]).collect()
        };
        match own.split_first() {
            None => self.levels[l as usize].alive = false,
            Some((&first, rest)) => {
                let b = boundary_of(self, first);
                let level = &mut self.levels[l as usize];
                level.root = first;
                level.boundary = b;
                level.frozen = None;
                level.cached = false;
                level.version += 1;
                for &ch in rest {
                    let b = boundary_of(self, ch);
                    self.make_level(ch, l, b);
                }
            }
        }
        own.len()
    }

    fn set(&mut self, d: usize, v: f64) {
        self.stored[d] = v;
        self.eval[self.cx.global[d]] = v;
    }

    /// Rigid fit and `√B` of level `id` from its `δ` (module doc, step 3).
    fn fit(&mut self, id: usize) {
        let (cx, nr) = (self.cx, self.cx.nr);
        let level = &self.levels[id];
        if level.cached {
            return;
        }
        let pattern = cx.tree.pattern(level.root);
        for (q, &j) in pattern.iter().enumerate() {
            let d = cx.perm[j];
            self.delta[d] = match &level.frozen {
                Some(f) => f[q],
                None => self.stored[d] - level.boundary[q],
            };
        }
        let me = id as u32;
        let inside = |g: usize| self.dof_within(g, me);
        let crossing = &level.crossing;
        let mut x0 = [0.0; 3];
        for &b in crossing {
            let e = cx.p.model.element(b);
            for (q, x) in x0.iter_mut().enumerate() {
                *x += cx.p.lattice.nuclei[e.i as usize][q] / crossing.len() as f64;
            }
        }
        let delta = &self.delta;
        let local = |b: usize, c: &[f64]| -> Vec<f64> {
            cx.dofs(b)
                .map(|g| {
                    if inside(g) {
                        0.0
                    } else {
                        let dv = cx.p.dofmap.free_index[g].map_or(0.0, |fi| delta[fi as usize]);
                        dv - (0..nr).map(|q| c[q] * cx.rigid(g, x0, q)).sum::<f64>()
                    }
                })
                .collect()
        };
        let m = 2 * cx.dpp;
        let mut a = vec![0.0; nr * nr];
        let mut rhs = vec![0.0; nr];
        let zero = vec![0.0; nr];
        for &b in crossing {
            let w = local(b, &zero);
            let g: Vec<usize> = cx.dofs(b).collect();
            let basis: Vec<Vec<f64>> = (0..nr)
                .map(|q| {
                    g.iter()
                        .map(|&gi| if inside(gi) { 0.0 } else { cx.rigid(gi, x0, q) })
                        .collect()
                })
                .collect();
            let kb = &cx.stiffness[b];
            let kx = |x: &[f64]| -> Vec<f64> {
                (0..m)
                    .map(|r| (0..m).map(|c| kb[r * m + c] * x[c]).sum())
                    .collect()
            };
            let kw = kx(&w);
            for q in 0..nr {
                let kq = kx(&basis[q]);
                rhs[q] += basis[q].iter().zip(&kw).map(|(x, y)| x * y).sum::<f64>();
                for t in 0..nr {
                    a[q * nr + t] += basis[t].iter().zip(&kq).map(|(x, y)| x * y).sum::<f64>();
                }
            }
        }
        let fit = solve_ridge(&a, &rhs, nr);
        let energy: f64 = crossing
            .iter()
            .map(|&b| cx.energy(b, &local(b, &fit)))
            .sum();
        for &j in pattern {
            self.delta[cx.perm[j]] = 0.0;
        }
        let level = &mut self.levels[id];
        level.root_b = (energy.max(0.0) * (1.0 + 1e-9)).sqrt();
        level.fit = fit;
        level.x0 = x0;
        level.cached = level.frozen.is_some();
    }
}

/// What a system's certification needs besides the deferral.
struct Check<'a> {
    exact: &'a [f64],
    sensitivity: &'a [KinematicSensitivity],
    kept: &'a [usize],
    intact: &'a [bool],
    rounding: f64,
}

impl Deferral<'_> {
    /// Classifies the intact bonds of the levels in `ids` (all levels if `None`), fits
    /// them top down, sets the evaluation point of their columns and bounds their bonds.
    /// Returns the smallest exact factor among bonds found computed.
    fn bound(&mut self, ids: Option<&[u32]>, bonds: &[usize], ck: &Check<'_>) -> f64 {
        let cx = self.cx;
        let mut lambda = f64::INFINITY;
        let mut order: Vec<u32> = match ids {
            Some(ids) => ids.to_vec(),
            None => (0..self.levels.len() as u32).collect(),
        };
        order.retain(|&id| self.levels[id as usize].alive);
        order.sort_by_key(|&id| Reverse(self.levels[id as usize].root));
        for &id in &order {
            let level = &mut self.levels[id as usize];
            level.touching.clear();
            if !level.cached {
                level.crossing.clear();
            }
        }
        for &b in bonds {
            if !ck.intact[b] {
                continue;
            }
            let Some(first) = cx.first(b) else {
                lambda = lambda.min(ck.exact[b]);
                continue;
            };
            let mut id = self.owner[first];
            if id == NONE {
                lambda = lambda.min(ck.exact[b]);
                continue;
            }
            self.levels[id as usize].touching.push(b);
            while id != NONE {
                if cx.dofs(b).all(|g| self.dof_within(g, id)) {
                    break;
                }
                if !self.levels[id as usize].cached {
                    self.levels[id as usize].crossing.push(b);
                }
                id = self.levels[id as usize].parent;
            }
        }
        for &id in &order {
            self.fit(id as usize);
            let parent = self.levels[id as usize].parent;
            let outer = if parent == NONE {
                ck.rounding
            } else {
                self.levels[parent as usize].acc
            };
            let level = &mut self.levels[id as usize];
            level.acc = level.root_b + outer;
        }
        // Evaluation point of the levels' own columns.
        let mut chosen = vec![ids.is_none(); self.levels.len()];
        for &id in &order {
            chosen[id as usize] = true;
        }
        for j in 0..cx.perm.len() {
            let mut id = self.owner[j];
            if id == NONE || !chosen[id as usize] {
                continue;
            }
            let d = cx.perm[j];
            let g = cx.global[d];
            let mut shift = 0.0;
            while id != NONE {
                let level = &self.levels[id as usize];
                shift += (0..cx.nr)
                    .map(|q| level.fit[q] * cx.rigid(g, level.x0, q))
                    .sum::<f64>();
                id = level.parent;
            }
            self.eval[g] = self.stored[d] + shift;
        }
        for &id in &order {
            let level = &self.levels[id as usize];
            let lows: Vec<f64> = level
                .touching
                .iter()
                .map(|&b| {
                    if cx.p.breakable[b] && !ck.kept.contains(&b) {
                        let kin = beam_fem::bond_kinematics(&cx.p.model, &self.eval, b);
                        let s = ck.sensitivity[b];
                        cx.p.bond_criterion(b).critical_factor(
                            kin.strain.abs() + s.strain * level.acc,
                            kin.rotation + s.rotation * level.acc,
                        )
                    } else {
                        f64::INFINITY
                    }
                })
                .collect();
            self.levels[id as usize].lows = lows;
        }
        lambda
    }

    /// Levels whose outermost enclosing level is `top`.
    fn region(&self, top: u32) -> Vec<u32> {
        (0..self.levels.len() as u32)
            .filter(|&id| self.levels[id as usize].alive && self.outermost(id) == top)
            .collect()
    }

    fn low(&self, id: u32) -> f64 {
        self.levels[id as usize]
            .lows
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: deferral_bound PROBLEM STEPS MARGIN [CELLS, e.g. 20,20,20]";
    let name = args.get(1).ok_or(usage)?;
    let steps: usize = args.get(2).ok_or(usage)?.parse()?;
    let margin: f64 = args.get(3).ok_or(usage)?.parse()?;
    let p = common::problem(name, args.get(4))?;
    let dim = p.lattice.dim;
    let dpp = p.dofmap.dofs_per_particle;
    let bonds = p.lattice.bonds.len();
    let mut intact = vec![true; bonds];
    let k = p.stiffness(&intact);
    let f = p.load(&intact);
    let mut chol = common::nested_factor(&k)?;
    let n = k.nrows;
    drop(k);
    let perm = chol.permutation().to_vec();
    let mut column = vec![0usize; n];
    for (i, &d) in perm.iter().enumerate() {
        column[d] = i;
    }
    let mut global = vec![0usize; n];
    for (g, x) in p.dofmap.free_index.iter().enumerate() {
        if let Some(fi) = x {
            global[*fi as usize] = g;
        }
    }
    let cx = Ctx {
        p: &p,
        tree: Tree::of(&chol),
        col_of_dof: p
            .dofmap
            .free_index
            .iter()
            .map(|x| x.map_or(NONE, |f| column[f as usize] as u32))
            .collect(),
        perm,
        global,
        stiffness: (0..bonds)
            .map(|b| p.model.element(b).stiffness(dim))
            .collect(),
        dim,
        dpp,
        nr: if dim == 2 { 3 } else { 6 },
    };
    let tree = &cx.tree;
    // The rigid modes must be in every element's null space.
    for b in (0..bonds).step_by((bonds / 50).max(1)) {
        let g: Vec<usize> = cx.dofs(b).collect();
        for q in 0..cx.nr {
            let v: Vec<f64> = g.iter().map(|&gi| cx.rigid(gi, [0.0; 3], q)).collect();
            let kv = cx.energy(b, &v);
            let scale = cx.stiffness[b].iter().fold(0.0f64, |a, x| a.max(x.abs()));
            assert!(
                kv.abs() <= 1e-9 * scale,
                "rigid mode {q} not in bond {b}'s null space"
            );
        }
    }
    let patch = match std::env::var("PATCH").as_deref() {
        Ok("beam") => None,
        Ok("common") => Some(Patch::Common),
        _ => Some(Patch::Neighbours),
    };
    let sense = |intact: &[bool], b: usize| match patch {
        Some(kind) => beam_fem::patch_sensitivity(&p.model, intact, b, kind),
        None => beam_fem::kinematic_sensitivity(&p.model, b),
    };
    let mut sensitivity: Vec<_> = (0..bonds).map(|b| sense(&intact, b)).collect();

    let mut z = Deferral {
        cx: &cx,
        levels: Vec::new(),
        owner: vec![NONE; n],
        stored: vec![0.0; n],
        eval: vec![0.0; p.dofmap.n_dofs()],
        then: vec![0.0; n],
        delta: vec![0.0; n],
    };
    p.full_displacement_into(&z.stored, 1.0, &mut z.eval);
    let all_bonds: Vec<usize> = (0..bonds).collect();
    let mut in_c = vec![u32::MAX; n];
    let mut u_prev = vec![0.0; n];
    let mut u = vec![0.0; n];
    let mut u_full = vec![0.0; p.dofmap.n_dofs()];
    let mut near: Vec<usize> = Vec::new();
    let mut kept = Vec::new();
    let mut previous: Option<usize> = None;
    let mut totals = Reads::default();
    let (mut done, mut violations, mut wrong, mut level_count) = (0usize, 0usize, 0usize, 0usize);
    let clock = std::time::Instant::now();
    let mut bound_s = 0.0;
    for step in 0..steps {
        u.copy_from_slice(&f);
        chol.solve_in_place(&mut u)?;
        let tag = step as u32;
        let mut reads = Reads::default();
        // 1. The computed columns, and those of them inside levels brought to the last
        // system's values, top down.
        let mut seeds: Vec<usize> = near.clone();
        seeds.extend(previous);
        if step == 0 {
            in_c.fill(tag);
        }
        for &b in &seeds {
            for g in cx.dofs(b) {
                if cx.col_of_dof[g] == NONE {
                    continue;
                }
                let mut j = cx.col_of_dof[g] as usize;
                while j != usize::MAX && in_c[j] != tag {
                    in_c[j] = tag;
                    j = tree.parent[j];
                }
            }
        }
        let c_cols: Vec<usize> = (0..n).rev().filter(|&j| in_c[j] == tag).collect();
        for &j in &c_cols {
            reads.computed += tree.entries(j);
            if z.owner[j] != NONE {
                reads.opened += tree.entries(j);
                z.open(j, u_prev[cx.perm[j]]);
            }
        }
        // 2. New levels hanging off C.
        let mut roots = Vec::new();
        for &j in &c_cols {
            roots.extend(
                tree.children[j]
                    .iter()
                    .filter(|&&c| in_c[c] != tag && z.owner[c] == NONE),
            );
        }
        roots.extend(
            (0..n)
                .filter(|&j| tree.parent[j] == usize::MAX && in_c[j] != tag && z.owner[j] == NONE),
        );
        let was_outer: Vec<bool> = z
            .levels
            .iter()
            .map(|l| l.alive && l.parent == NONE)
            .collect();
        for root in roots {
            let b = tree
                .pattern(root)
                .iter()
                .map(|&j| z.stored[cx.perm[j]])
                .collect();
            z.make_level(root, NONE, b);
        }
        z.refresh_parents();
        for (id, outer) in was_outer.into_iter().enumerate() {
            let level = &z.levels[id];
            if outer && level.alive && level.parent != NONE {
                let frozen = tree
                    .pattern(level.root)
                    .iter()
                    .zip(&level.boundary)
                    .map(|(&j, &b)| z.stored[cx.perm[j]] - b)
                    .collect();
                let level = &mut z.levels[id];
                level.frozen = Some(frozen);
                level.cached = false;
            }
        }
        // The computed columns take this system's values.
        for j in 0..n {
            if z.owner[j] == NONE {
                let d = cx.perm[j];
                z.set(d, u[d]);
            }
        }
        p.full_displacement_into(&u, 1.0, &mut u_full);
        let mut exact = p.critical_factors(&u_full, &intact, None);
        for &b in &kept {
            exact[b] = f64::INFINITY;
        }
        let t = std::time::Instant::now();
        let rounding = 1e-10
            * u.iter()
                .zip(&f)
                .map(|(a, b)| a * b)
                .sum::<f64>()
                .max(0.0)
                .sqrt();
        let ck = Check {
            exact: &exact,
            sensitivity: &sensitivity,
            kept: &kept,
            intact: &intact,
            rounding,
        };
        // 3. Bounds.
        let mut lambda = z.bound(None, &all_bonds, &ck);
        // 4. Certification.
        let mut heap = BinaryHeap::new();
        for id in 0..z.levels.len() as u32 {
            if z.levels[id as usize].alive {
                heap.push(Reverse((Low(z.low(id)), id, z.levels[id as usize].version)));
            }
        }
        while let Some(Reverse((Low(low), id, version))) = heap.pop() {
            let level = &z.levels[id as usize];
            if !level.alive || level.version != version {
                continue;
            }
            if low > lambda * (1.0 + 1e-9) {
                break;
            }
            let top = z.outermost(id);
            let region = z.region(top);
            let region_bonds: Vec<usize> = region
                .iter()
                .flat_map(|&r| z.levels[r as usize].touching.clone())
                .collect();
            // Split the outermost level: its top chain of own columns is computed.
            let before = z.levels.len();
            loop {
                let c = z.levels[top as usize].root;
                reads.split += tree.entries(c);
                let d = cx.perm[c];
                let own = z.open(c, u[d]);
                if own != 1 || tree.children[c].len() != 1 || !z.levels[top as usize].alive {
                    break;
                }
            }
            z.refresh_parents();
            let mut affected: Vec<u32> = region
                .iter()
                .copied()
                .chain(before as u32..z.levels.len() as u32)
                .filter(|&i| z.levels[i as usize].alive)
                .collect();
            affected.sort_unstable();
            affected.dedup();
            for &i in &affected {
                z.levels[i as usize].version += 1;
                z.levels[i as usize].cached &= z.levels[i as usize].frozen.is_some();
            }
            lambda = lambda.min(z.bound(Some(&affected), &region_bonds, &ck));
            for &i in &affected {
                heap.push(Reverse((Low(z.low(i)), i, z.levels[i as usize].version)));
            }
        }
        bound_s += t.elapsed().as_secs_f64();
        // Checks against the exact solution.
        for level in z.levels.iter().filter(|l| l.alive) {
            for (&b, &l) in level.touching.iter().zip(&level.lows) {
                if exact[b] < l * (1.0 - 1e-9) {
                    violations += 1;
                    if violations <= 12 {
                        eprintln!(
                            "violation at system {step}: bond {b} exact {:e} bound {l:e} (λ* {lambda:e})",
                            exact[b]
                        );
                    }
                }
            }
        }
        let Some((weakest, true_lambda)) = exact
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, l)| l.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))
        else {
            break;
        };
        if true_lambda != lambda {
            wrong += 1;
        }
        // Compact the dead levels.
        let mut remap = vec![NONE; z.levels.len()];
        let mut kept_levels = Vec::new();
        for (id, level) in std::mem::take(&mut z.levels).into_iter().enumerate() {
            if level.alive {
                remap[id] = kept_levels.len() as u32;
                kept_levels.push(level);
            }
        }
        z.levels = kept_levels;
        for o in z.owner.iter_mut() {
            if *o != NONE {
                *o = remap[*o as usize];
            }
        }
        z.refresh_parents();
        level_count += z.levels.len();
        // Near bonds for the next system: known exactly and within the margin.
        near.clear();
        near.extend((0..bonds).filter(|&b| {
            exact[b] <= margin * lambda && cx.first(b).is_none_or(|j| z.owner[j] == NONE)
        }));
        totals.computed += reads.computed;
        totals.opened += reads.opened;
        totals.split += reads.split;
        if step % 20 == 0 {
            eprintln!(
                "{step}: read {}, {} levels, {} near, {:.0} s",
                reads.shares(tree.total as f64),
                z.levels.len(),
                near.len(),
                clock.elapsed().as_secs_f64()
            );
        }
        done += 1;
        u_prev.copy_from_slice(&u);
        previous = common::break_or_keep(&mut chol, &p, &mut intact, &mut kept, weakest)
            .then_some(weakest);
        if previous.is_some() {
            // Patches that held the broken bond lose it.
            let e = p.model.element(weakest);
            let mut around: Vec<usize> = Vec::new();
            for q in [e.i, e.j] {
                around.push(q as usize);
                around.extend(
                    p.model
                        .neighbours(q as usize)
                        .iter()
                        .map(|x| x.particle as usize),
                );
            }
            for q in around {
                for nb in p.model.neighbours(q) {
                    let b = nb.bond as usize;
                    if intact[b] {
                        sensitivity[b] = sense(&intact, b);
                    }
                }
            }
        }
    }
    println!(
        "{name}: {done} systems, margin {margin}, nnz(L) {}, {} breaks refused, sensitivity {patch:?} (None: the beam alone)",
        tree.total,
        kept.len()
    );
    println!(
        "mean share of L read: {}; {:.1} levels per system; bounds {:.1} ms per system",
        totals.shares((tree.total * done.max(1)) as f64),
        level_count as f64 / done.max(1) as f64,
        1e3 * bound_s / done.max(1) as f64
    );
    println!(
        "bound violations: {violations}; systems whose λ* differs from the exact one: {wrong}"
    );
    Ok(())
}

/// A total order on the bounds (NaN never occurs: factors are finite or +∞).
#[derive(PartialEq, Clone, Copy)]
struct Low(f64);
impl Eq for Low {}
impl PartialOrd for Low {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Low {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// `(A + ρ I) c = rhs` for the small SPD (or semi-definite) `A` by Gaussian elimination
/// with a ridge `ρ = 1e-12 · trace`: any `c` gives a valid bound, only its size depends
/// on the fit.
fn solve_ridge(a: &[f64], rhs: &[f64], n: usize) -> Vec<f64> {
    let trace: f64 = (0..n).map(|i| a[i * n + i]).sum();
    if trace <= 0.0 || !trace.is_finite() {
        return vec![0.0; n];
    }
    let mut m: Vec<f64> = a.to_vec();
    let mut x = rhs.to_vec();
    for i in 0..n {
        m[i * n + i] += 1e-12 * trace;
    }
    for i in 0..n {
        let d = m[i * n + i];
        if d <= 0.0 {
            return vec![0.0; n];
        }
        for r in i + 1..n {
            let f = m[r * n + i] / d;
            for c in i..n {
                m[r * n + c] -= f * m[i * n + c];
            }
            x[r] -= f * x[i];
        }
    }
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|c| m[i * n + c] * x[c]).sum();
        x[i] = (x[i] - s) / m[i * n + i];
    }
    x
}
