//! How much of the backward solve a deferred solve skips with a rigorous bound.
//!
//! `deferral_ceiling` counts what a perfect bound would let a backward solve skip. This
//! program runs the deferral itself, with the energy bound below, beside exact solves that
//! check it, and counts the entries of L the deferred solve would read.
//!
//! # The deferred solve
//! Let `T` be a subtree of the elimination tree (column level) and `S` the rows of its
//! columns outside it (the pattern of its root). Then `u_T = K_TT⁻¹ (f_T − K_TS u_S)`, so
//! while no change touches `T` (every change's path avoids it) its values can be left as
//! they were when last exact, `u_T⁰`, with the boundary values `u_S⁰` of that time: the
//! true values are `u_T⁰ + x*`, `x*` the discrete harmonic extension into `T` of
//! `Δ = u_S − u_S⁰`. At each step:
//! 1. `C`, the columns computed, is the path of the last broken bond (its columns of L
//!    changed) and the ancestors of the dofs of every bond whose last known factor is
//!    within `m·λ*` (the margin `m` is the program's argument).
//! 2. A stale subtree that meets `C`, or that hangs below a stale subtree to be (its
//!    parent left `C`), is first brought up to date (a backward solve of it with the
//!    boundary change `Δ`: its entries of L are read once). Every other subtree hanging
//!    off `C` is left stale.
//! 3. The bound: for any rigid motion `r`, the energy of `x* − r` over the bonds
//!    touching `T` is at most `B = Σ e_b(Δ − r)` over the bonds between `T` and the rest
//!    (their `T` end held at zero; prescribed dofs do not move), since `x*` minimises the
//!    energy of those bonds among all extensions and their energy at `x*` is ≥ 0. `r` is
//!    the least-squares fit (3 or 6 parameters). Each bond touching `T` then has
//!    `|δε| ≤ s_ε √B`, `|δθ| ≤ s_θ √B` about its kinematics at `u_T⁰ + r`
//!    ([`beam_fem::kinematic_sensitivity`]), so its factor is at least
//!    `λ(|ε| + s_ε √B, θ + s_θ √B)`.
//! 4. λ* is the smallest factor of the bonds with every dof computed. A stale subtree
//!    whose lowest bound is not above λ* is brought up to date (its entries read), in
//!    the order of those bounds, lowering λ* when one of its bonds is weaker.
//!
//! The exact solution of every step checks the result: the bond chosen must be the
//! exact weakest, and every bound must hold. The reaction is taken as known (from the
//! forward solution, `fᵀu = ‖L⁻¹f‖²`); a break that would cut a fragment loose is refused
//! and the bond kept, as in `deferral_ceiling`.
//!
//! ```sh
//! cargo run --release -p crack-driver --example deferral_bound -- pa 361 1.2
//! cargo run --release -p crack-driver --example deferral_bound -- pb 600 1.2 20,20,20
//! ```

use beam_fem::{BreakingCriterion, KinematicSensitivity, Patch};
use crack_driver::config::RunConfig;
use crack_driver::model::Problem;
use krylov_recycle::cholesky_updown::{UpdatableCholesky, UpdownParams, ordering::FillOrdering};

const NONE: u32 = u32::MAX;

/// The column elimination tree: parent, children, pattern and entries per column.
struct Tree {
    parent: Vec<usize>,
    children: Vec<Vec<usize>>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    total: usize,
}

impl Tree {
    fn of(chol: &UpdatableCholesky) -> Self {
        let (col_ptr, row_idx, _) = chol.factor_csc();
        let n = col_ptr.len() - 1;
        let parent: Vec<usize> = (0..n)
            .map(|j| {
                if col_ptr[j + 1] - col_ptr[j] > 1 {
                    row_idx[col_ptr[j] + 1]
                } else {
                    usize::MAX
                }
            })
            .collect();
        let mut children = vec![Vec::new(); n];
        for (j, &p) in parent.iter().enumerate() {
            if p != usize::MAX {
                children[p].push(j);
            }
        }
        Self {
            parent,
            children,
            total: row_idx.len(),
            col_ptr,
            row_idx,
        }
    }

    fn entries(&self, j: usize) -> usize {
        self.col_ptr[j + 1] - self.col_ptr[j]
    }

    /// Rows of column `j` below the diagonal (the boundary of the subtree rooted at `j`).
    fn pattern(&self, j: usize) -> &[usize] {
        &self.row_idx[self.col_ptr[j] + 1..self.col_ptr[j + 1]]
    }

    fn subtree(&self, root: usize) -> Vec<usize> {
        let mut out = vec![root];
        let mut i = 0;
        while i < out.len() {
            out.extend_from_slice(&self.children[out[i]]);
            i += 1;
        }
        out
    }

    /// The columns from `root` down to the first one with other than one child.
    fn chain(&self, root: usize) -> Vec<usize> {
        let mut out = vec![root];
        while let [only] = self.children[*out.last().expect("non-empty")][..] {
            out.push(only);
        }
        out
    }
}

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
        let one = |c: bool| f64::from(u8::from(c));
        let d = g % self.dpp;
        if self.dim == 2 {
            return match (q, d) {
                (0, 0) | (1, 1) | (2, 2) => 1.0,
                (2, 0) => -r[1],
                (2, 1) => r[0],
                _ => 0.0,
            };
        }
        match (q < 3, d < 3) {
            (true, true) | (false, false) => one(q == d),
            (true, false) => 0.0,
            // (e_{q−3} × r)[d]
            (false, true) => {
                let (a, b) = ((q - 2) % 3, (q - 1) % 3);
                if d == a {
                    -r[b]
                } else if d == b {
                    r[a]
                } else {
                    0.0
                }
            }
        }
    }

    fn energy(&self, b: usize, w: &[f64]) -> f64 {
        let kb = &self.stiffness[b];
        let m = w.len();
        (0..m)
            .map(|r| w[r] * (0..m).map(|c| kb[r * m + c] * w[c]).sum::<f64>())
            .sum()
    }
}

/// A subtree whose values are those of the step when it was last exact.
struct Stale {
    root: usize,
    columns: Vec<usize>,
    entries: usize,
    /// The boundary values (at the pattern of `root`) of that step.
    boundary: Vec<f64>,
    /// Intact bonds whose first column is in the subtree.
    touching: Vec<usize>,
    /// Per touching bond, the lower bound of its factor; and their minimum.
    lows: Vec<f64>,
    low: f64,
}

/// The mutable vectors of the deferral.
struct Values {
    owner: Vec<u32>,
    /// Free dofs: exact on computed columns, of the last exact step on stale ones.
    stored: Vec<f64>,
    /// All dofs: `stored` with the prescribed values (the evaluation point of the bounds
    /// outside the subtree being bounded).
    eval: Vec<f64>,
    /// Scratch: the boundary change of one subtree, per free dof.
    delta: Vec<f64>,
}

impl Values {
    fn set(&mut self, cx: &Ctx<'_>, d: usize, v: f64) {
        self.stored[d] = v;
        self.eval[cx.global[d]] = v;
    }
}

/// Lower bounds of the factors of the bonds touching stale subtree `s` (its id `id`),
/// from the energy bound of its boundary change (module doc, step 3).
fn bound(
    cx: &Ctx<'_>,
    s: &mut Stale,
    id: u32,
    v: &mut Values,
    u: &[f64],
    sensitivity: &[KinematicSensitivity],
    kept: &[usize],
    solution_norm: f64,
) -> (f64, f64) {
    let (p, nr, m) = (cx.p, cx.nr, 2 * cx.dpp);
    let pattern = cx.tree.pattern(s.root);
    for (&j, &b) in pattern.iter().zip(&s.boundary) {
        let d = cx.perm[j];
        v.delta[d] = u[d] - b;
    }
    let owner = &v.owner;
    let inside = |g: usize| cx.col_of_dof[g] != NONE && owner[cx.col_of_dof[g] as usize] == id;
    let boundary_bonds: Vec<usize> = s
        .touching
        .iter()
        .copied()
        .filter(|&b| cx.dofs(b).any(|g| !inside(g)))
        .collect();
    let mut x0 = [0.0; 3];
    for &b in &boundary_bonds {
        let e = p.model.element(b);
        for q in 0..3 {
            x0[q] += p.lattice.nuclei[e.i as usize][q] / boundary_bonds.len() as f64;
        }
    }
    let delta = &v.delta;
    let local = |b: usize, c: &[f64]| -> Vec<f64> {
        cx.dofs(b)
            .map(|g| {
                if inside(g) {
                    0.0
                } else {
                    let dv = p.dofmap.free_index[g].map_or(0.0, |fi| delta[fi as usize]);
                    dv - (0..nr).map(|q| c[q] * cx.rigid(g, x0, q)).sum::<f64>()
                }
            })
            .collect()
    };
    let mut a = vec![0.0; nr * nr];
    let mut rhs = vec![0.0; nr];
    let zero = vec![0.0; nr];
    for &b in &boundary_bonds {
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
    let c = solve_ridge(&a, &rhs, nr);
    let energy: f64 = boundary_bonds
        .iter()
        .map(|&b| cx.energy(b, &local(b, &c)))
        .sum();
    // The rounding of the solves themselves: 1e-10 of the solution's energy norm.
    let root_e = (energy.max(0.0) * (1.0 + 1e-9)).sqrt() + 1e-10 * solution_norm;
    // Evaluation point: stored values plus r on the subtree's dofs.
    let shifted: Vec<usize> = s.columns.iter().map(|&j| cx.global[cx.perm[j]]).collect();
    for &g in &shifted {
        let r: f64 = (0..nr).map(|q| c[q] * cx.rigid(g, x0, q)).sum();
        v.eval[g] += r;
    }
    s.lows.clear();
    s.low = f64::INFINITY;
    for &b in &s.touching {
        let l = if p.breakable[b] && !kept.contains(&b) {
            let kin = beam_fem::bond_kinematics(&p.model, &v.eval, b);
            let sb = sensitivity[b];
            p.bond_criterion(b).critical_factor(
                kin.strain.abs() + sb.strain * root_e,
                kin.rotation + sb.rotation * root_e,
            )
        } else {
            f64::INFINITY
        };
        s.low = s.low.min(l);
        s.lows.push(l);
    }
    for &g in &shifted {
        let fi = p.dofmap.free_index[g].expect("a column's dof is free") as usize;
        v.eval[g] = v.stored[fi];
    }
    for &j in pattern {
        v.delta[cx.perm[j]] = 0.0;
    }
    (root_e, s.low)
}

/// Per step: entries of L read, split by cause.
#[derive(Default, Clone, Copy)]
struct Reads {
    computed: usize,
    refreshed: usize,
    split: usize,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: deferral_bound PROBLEM STEPS MARGIN [CELLS, e.g. 20,20,20]";
    let name = args.get(1).ok_or(usage)?;
    let steps: usize = args.get(2).ok_or(usage)?.parse()?;
    let margin: f64 = args.get(3).ok_or(usage)?.parse()?;
    let mut config = RunConfig::builtin(name)?;
    if let Some(cells) = args.get(4) {
        let cells = cells
            .split(',')
            .map(str::parse)
            .collect::<Result<Vec<u32>, _>>()?;
        config.scale_cells(&cells)?;
    }
    let p = Problem::build(&config)?;
    let dim = p.lattice.dim;
    let dpp = p.dofmap.dofs_per_particle;
    let bonds = p.lattice.bonds.len();
    let mut intact = vec![true; bonds];
    let k = p.stiffness(&intact);
    let f = p.load(&intact);
    let params = UpdownParams {
        ordering: FillOrdering::NestedDissection,
        rollback: true,
        threads: 2,
        ..UpdownParams::default()
    };
    let mut chol = UpdatableCholesky::with_params(&k, params)?;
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
    let split = std::env::var_os("NO_SPLIT").is_none();
    let sense = |intact: &[bool], b: usize| match patch {
        Some(kind) => beam_fem::patch_sensitivity(&p.model, intact, b, kind),
        None => beam_fem::kinematic_sensitivity(&p.model, b),
    };
    let mut sensitivity: Vec<_> = (0..bonds).map(|b| sense(&intact, b)).collect();

    let mut v = Values {
        owner: vec![NONE; n],
        stored: vec![0.0; n],
        eval: vec![0.0; p.dofmap.n_dofs()],
        delta: vec![0.0; n],
    };
    p.full_displacement_into(&v.stored, 1.0, &mut v.eval);
    let mut stale: Vec<Stale> = Vec::new();
    let mut in_c = vec![u32::MAX; n];
    let mut u_prev = vec![0.0; n];
    let mut u = vec![0.0; n];
    let mut u_full = vec![0.0; p.dofmap.n_dofs()];
    let mut near: Vec<usize> = Vec::new();
    let mut kept = Vec::new();
    let mut previous: Option<usize> = None;
    let mut totals = Reads::default();
    let (mut done, mut violations, mut wrong, mut stale_count) = (0usize, 0usize, 0usize, 0usize);
    for step in 0..steps {
        u.copy_from_slice(&f);
        chol.solve_in_place(&mut u)?;
        let tag = step as u32;
        let mut reads = Reads::default();
        if step == 0 {
            in_c.fill(tag);
            reads.computed = tree.total;
        } else {
            // 1. The computed columns.
            let mut seeds: Vec<usize> = near.clone();
            seeds.extend(previous);
            for &b in &seeds {
                for g in cx.dofs(b) {
                    let mut j = cx.col_of_dof[g] as usize;
                    if cx.col_of_dof[g] == NONE {
                        continue;
                    }
                    while j != usize::MAX && in_c[j] != tag {
                        in_c[j] = tag;
                        reads.computed += tree.entries(j);
                        j = tree.parent[j];
                    }
                }
            }
            // 2. Stale subtrees that meet C are brought to the previous step's values.
            // One whose parent left C keeps its values if the chain of columns from it
            // up to C costs less than it: the chain joins C; otherwise it is brought
            // up to date too (a stale subtree's boundary must be exact).
            let mut order: Vec<usize> = (0..stale.len()).collect();
            order.sort_by_key(|&i| (std::cmp::Reverse(stale[i].entries), stale[i].root));
            let mut keep = vec![true; stale.len()];
            for &i in &order {
                let s = &stale[i];
                if s.columns.iter().any(|&j| in_c[j] == tag) {
                    keep[i] = false;
                    continue;
                }
                let mut chain = Vec::new();
                let mut j = tree.parent[s.root];
                while j != usize::MAX && in_c[j] != tag {
                    chain.push(j);
                    j = tree.parent[j];
                }
                let cost: usize = chain.iter().map(|&j| tree.entries(j)).sum();
                if cost <= s.entries {
                    reads.computed += cost;
                    for j in chain {
                        in_c[j] = tag;
                    }
                } else {
                    keep[i] = false;
                }
            }
            let mut i = 0;
            stale.retain(|s| {
                i += 1;
                if !keep[i - 1] {
                    reads.refreshed += s.entries;
                    for &j in &s.columns {
                        v.owner[j] = NONE;
                        let d = cx.perm[j];
                        v.set(&cx, d, u_prev[d]);
                    }
                }
                keep[i - 1]
            });
            for (i, s) in stale.iter().enumerate() {
                for &j in &s.columns {
                    v.owner[j] = i as u32;
                }
            }
            // New stale subtrees: the others hanging off C.
            let mut roots: Vec<usize> = Vec::new();
            for j in 0..n {
                if in_c[j] == tag {
                    roots.extend(
                        tree.children[j]
                            .iter()
                            .filter(|&&c| in_c[c] != tag && v.owner[c] == NONE),
                    );
                } else if tree.parent[j] == usize::MAX && v.owner[j] == NONE {
                    roots.push(j);
                }
            }
            for root in roots {
                let columns = tree.subtree(root);
                let entries = columns.iter().map(|&j| tree.entries(j)).sum();
                let boundary = tree
                    .pattern(root)
                    .iter()
                    .map(|&j| u_prev[cx.perm[j]])
                    .collect();
                let id = stale.len() as u32;
                for &j in &columns {
                    v.owner[j] = id;
                }
                stale.push(Stale {
                    root,
                    columns,
                    entries,
                    boundary,
                    touching: Vec::new(),
                    lows: Vec::new(),
                    low: f64::INFINITY,
                });
            }
        }
        // The computed columns take this step's values.
        for j in 0..n {
            if v.owner[j] == NONE {
                let d = cx.perm[j];
                v.set(&cx, d, u[d]);
            }
        }
        p.full_displacement_into(&u, 1.0, &mut u_full);
        let mut exact = p.critical_factors(&u_full, &intact, None);
        for &b in &kept {
            exact[b] = f64::INFINITY;
        }
        let mut lambda = f64::INFINITY;
        for s in &mut stale {
            s.touching.clear();
        }
        for b in 0..bonds {
            if !intact[b] {
                continue;
            }
            match cx.first(b).map(|j| v.owner[j]) {
                Some(id) if id != NONE => stale[id as usize].touching.push(b),
                _ => lambda = lambda.min(exact[b]),
            }
        }
        let solution_norm = u
            .iter()
            .zip(&f)
            .map(|(a, b)| a * b)
            .sum::<f64>()
            .max(0.0)
            .sqrt();
        // 3. Bounds of each stale subtree.
        let mut heap = std::collections::BinaryHeap::new();
        for id in 0..stale.len() {
            let (_, low) = bound(
                &cx,
                &mut stale[id],
                id as u32,
                &mut v,
                &u,
                &sensitivity,
                &kept,
                solution_norm,
            );
            heap.push(std::cmp::Reverse((Low(low), id)));
        }
        // 4. Certification: a subtree whose bound does not clear λ* is refreshed, or
        // split below its top chain of columns (computed) into its child subtrees.
        let mut dead = vec![false; stale.len()];
        while let Some(std::cmp::Reverse((Low(low), id))) = heap.pop() {
            if low > lambda * (1.0 + 1e-9) {
                break;
            }
            dead[id] = true;
            let s = std::mem::replace(
                &mut stale[id],
                Stale {
                    root: 0,
                    columns: Vec::new(),
                    entries: 0,
                    boundary: Vec::new(),
                    touching: Vec::new(),
                    lows: Vec::new(),
                    low: f64::INFINITY,
                },
            );
            let chain = if split {
                tree.chain(s.root)
            } else {
                s.columns.clone()
            };
            // The values of the last exact step on the pattern of each child subtree.
            let mut then = std::collections::HashMap::new();
            for (&j, &b) in tree.pattern(s.root).iter().zip(&s.boundary) {
                then.insert(j, b);
            }
            for &j in &s.columns {
                then.insert(j, v.stored[cx.perm[j]]);
            }
            for &j in &chain {
                reads.split += tree.entries(j);
                v.owner[j] = NONE;
                let d = cx.perm[j];
                v.set(&cx, d, u[d]);
            }
            let last = *chain.last().expect("non-empty");
            let children: Vec<usize> = if split {
                tree.children[last].clone()
            } else {
                Vec::new()
            };
            let mut child_ids = Vec::new();
            for ch in children {
                let columns = tree.subtree(ch);
                let entries = columns.iter().map(|&j| tree.entries(j)).sum();
                let boundary = tree.pattern(ch).iter().map(|&j| then[&j]).collect();
                let cid = stale.len() as u32;
                for &j in &columns {
                    v.owner[j] = cid;
                }
                dead.push(false);
                child_ids.push(cid as usize);
                stale.push(Stale {
                    root: ch,
                    columns,
                    entries,
                    boundary,
                    touching: Vec::new(),
                    lows: Vec::new(),
                    low: f64::INFINITY,
                });
            }
            for &b in &s.touching {
                match cx.first(b).map(|j| v.owner[j]) {
                    Some(cid) if cid != NONE => stale[cid as usize].touching.push(b),
                    _ => lambda = lambda.min(exact[b]),
                }
            }
            for cid in child_ids {
                let (_, low) = bound(
                    &cx,
                    &mut stale[cid],
                    cid as u32,
                    &mut v,
                    &u,
                    &sensitivity,
                    &kept,
                    solution_norm,
                );
                heap.push(std::cmp::Reverse((Low(low), cid)));
            }
        }
        // Checks against the exact solution.
        for (s, _) in stale.iter().zip(&dead).filter(|(_, d)| !**d) {
            for (&b, &l) in s.touching.iter().zip(&s.lows) {
                if exact[b] < l * (1.0 - 1e-9) {
                    violations += 1;
                    if violations <= 12 {
                        eprintln!(
                            "violation at step {step}: bond {b} exact {:e} bound {:e} (λ* {lambda:e}), subtree of {} columns",
                            exact[b],
                            l,
                            s.columns.len()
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
        let mut id = 0;
        stale.retain(|_| {
            id += 1;
            !dead[id - 1]
        });
        for (i, s) in stale.iter().enumerate() {
            for &j in &s.columns {
                v.owner[j] = i as u32;
            }
        }
        stale_count += stale.len();
        // Near bonds for the next step: known exactly and within the margin.
        near.clear();
        near.extend((0..bonds).filter(|&b| {
            exact[b] <= margin * lambda && cx.first(b).is_none_or(|j| v.owner[j] == NONE)
        }));
        totals.computed += reads.computed;
        totals.refreshed += reads.refreshed;
        totals.split += reads.split;
        if step % 20 == 0 {
            let t = tree.total as f64;
            eprintln!(
                "{step}: read {:.3} (computed {:.3}, refreshed {:.3}, split {:.3}), {} stale, {} near",
                (reads.computed + reads.refreshed + reads.split) as f64 / t,
                reads.computed as f64 / t,
                reads.refreshed as f64 / t,
                reads.split as f64 / t,
                stale.len(),
                near.len()
            );
        }
        done += 1;
        u_prev.copy_from_slice(&u);
        intact[weakest] = false;
        previous = Some(weakest);
        if chol.update(&p.removal(weakest)).is_err() {
            intact[weakest] = true;
            kept.push(weakest);
            previous = None;
        } else {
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
    let t = (tree.total * done.max(1)) as f64;
    println!(
        "{name}: {done} steps, margin {margin}, nnz(L) {}, {} breaks refused, sensitivity {patch:?} (None: the beam alone), split {split}",
        tree.total,
        kept.len()
    );
    println!(
        "mean share of L read: {:.3} (computed {:.3}, refreshed {:.3}, split {:.3}); {:.1} stale subtrees per step",
        (totals.computed + totals.refreshed + totals.split) as f64 / t,
        totals.computed as f64 / t,
        totals.refreshed as f64 / t,
        totals.split as f64 / t,
        stale_count as f64 / done.max(1) as f64
    );
    println!("bound violations: {violations}; steps whose λ* differs from the exact one: {wrong}");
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
