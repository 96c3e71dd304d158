//! A seeded synthetic test problem: a 2D network of three-dof springs, for the tests,
//! benches and examples of [`UpdatableCholesky`](crate::UpdatableCholesky) and of
//! solvers built on it.
//!
//! Nodes sit on a jittered `nx × (ny + 1)` grid; each carries three dofs. Every cell
//! contributes its two edges and one diagonal, so an interior node has six neighbours,
//! the connectivity of a 2D Delaunay lattice. Each edge `(a, b)` is a spring with stiffness
//! `Kₑ = [A −A; −A A]`, `A = k_t t tᵀ + k_n n nᵀ` on the first two dofs (`t` the unit
//! vector from `a` to `b`, `n` its normal) and `k_r` on the third, all three positive
//! and seeded: `Kₑ` is positive semi-definite of rank 3, so removing an edge is a rank-3
//! downdate, as a broken beam of a 2D lattice is. The bottom row (`iy = 0`) is clamped:
//! its dofs are eliminated, which makes the assembled matrix SPD as long as every node
//! stays connected to the clamp.
//!
//! The assembled matrix has about 21 entries per row (3 dofs × 7 nodes):
//! `nx = ny = 283` gives 240 267 dofs and 5.0 M entries.

use crate::sparse::{CsrMatrix, SymBlock};

/// A synthetic spring network and its elements.
#[derive(Debug, Clone)]
pub struct Network2d {
    /// Assembled stiffness, full symmetric CSR with sorted columns.
    pub matrix: CsrMatrix,
    /// Element stiffness blocks restricted to free dofs (3 × 3 for a beam touching the
    /// clamp, 6 × 6 otherwise). Removing element `e` is the change `−elements[e]`.
    pub elements: Vec<SymBlock>,
    /// End nodes of each element (grid numbering `iy * nx + ix`).
    pub ends: Vec<[usize; 2]>,
    /// Number of grid nodes, clamped ones included.
    pub n_nodes: usize,
    /// `clamped[node]`: the node is on the clamped bottom row.
    pub clamped: Vec<bool>,
}

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny seeded generator, so the library needs no
/// `rand` dependency and the lattice is the same on every platform.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Spring stiffness `[A −A; −A A]` (row-major 6 × 6) between nodes at `a` and `b`, with
/// `A = k_t t tᵀ + k_n n nᵀ ⊕ k_r` (see the [module documentation](self)).
fn spring_block(a: [f64; 2], b: [f64; 2], k: [f64; 3]) -> [f64; 36] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = (dx * dx + dy * dy).sqrt();
    let (t, n) = ([dx / len, dy / len], [-dy / len, dx / len]);
    let mut coupling = [[0.0; 3]; 3];
    for i in 0..2 {
        for j in 0..2 {
            coupling[i][j] = k[0] * t[i] * t[j] + k[1] * n[i] * n[j];
        }
    }
    coupling[2][2] = k[2];
    let mut block = [0.0; 36];
    for i in 0..6 {
        for j in 0..6 {
            let sign = if (i < 3) == (j < 3) { 1.0 } else { -1.0 };
            block[i * 6 + j] = sign * coupling[i % 3][j % 3];
        }
    }
    block
}

/// Builds the network described in the [module documentation](self).
///
/// # Panics
/// Panics if `nx < 2` or `ny < 1`.
pub fn spring_network_2d(nx: usize, ny: usize, seed: u64) -> Network2d {
    assert!(nx >= 2 && ny >= 1, "the network needs nx >= 2 and ny >= 1");
    let mut rng = SplitMix64(seed);
    let rows = ny + 1;
    let n_nodes = nx * rows;
    let pos: Vec<[f64; 2]> = (0..n_nodes)
        .map(|node| {
            let (ix, iy) = (node % nx, node / nx);
            let jx = 0.4 * (rng.next_f64() - 0.5);
            let jy = 0.4 * (rng.next_f64() - 0.5);
            [ix as f64 + jx, iy as f64 + jy]
        })
        .collect();
    let clamped: Vec<bool> = (0..n_nodes).map(|node| node < nx).collect();
    // Free nodes are numbered in grid order, so dof blocks follow the grid.
    let mut free_id = vec![usize::MAX; n_nodes];
    let mut n_free = 0;
    for node in 0..n_nodes {
        if !clamped[node] {
            free_id[node] = n_free;
            n_free += 1;
        }
    }
    let mut ends = Vec::new();
    for iy in 0..rows {
        for ix in 0..nx {
            let a = iy * nx + ix;
            if ix + 1 < nx && iy > 0 {
                ends.push([a, a + 1]);
            }
            if iy + 1 < rows {
                ends.push([a, a + nx]);
                if ix + 1 < nx {
                    ends.push([a, a + nx + 1]);
                }
            }
        }
    }
    // Node adjacency among free nodes (self included), sorted, gives the CSR pattern.
    let mut adj: Vec<Vec<usize>> = (0..n_free).map(|f| vec![f]).collect();
    for &[a, b] in &ends {
        if !clamped[a] && !clamped[b] {
            adj[free_id[a]].push(free_id[b]);
            adj[free_id[b]].push(free_id[a]);
        }
    }
    for list in &mut adj {
        list.sort_unstable();
        list.dedup();
    }
    let n = 3 * n_free;
    let mut row_ptr = Vec::with_capacity(n + 1);
    row_ptr.push(0);
    let mut col_idx = Vec::new();
    for list in &adj {
        for _ in 0..3 {
            for &b in list {
                col_idx.extend([3 * b as u32, 3 * b as u32 + 1, 3 * b as u32 + 2]);
            }
            row_ptr.push(col_idx.len());
        }
    }
    let mut values = vec![0.0; col_idx.len()];
    let mut elements = Vec::with_capacity(ends.len());
    for &[a, b] in &ends {
        let stiffness = [0.2, 0.02, 0.002].map(|k| k * (0.5 + rng.next_f64()));
        let k = spring_block(pos[a], pos[b], stiffness);
        // Local dof i of the element maps to a free global dof, or is clamped.
        let local: Vec<(usize, u32)> = [a, b]
            .iter()
            .enumerate()
            .filter(|&(_, &node)| !clamped[node])
            .flat_map(|(end, &node)| {
                let first = 3 * free_id[node];
                (0..3).map(move |c| (3 * end + c, (first + c) as u32))
            })
            .collect();
        let m = local.len();
        let mut block = vec![0.0; m * m];
        for (i, &(li, _)) in local.iter().enumerate() {
            for (j, &(lj, _)) in local.iter().enumerate() {
                block[i * m + j] = k[li * 6 + lj];
            }
        }
        let change = SymBlock {
            dofs: local.iter().map(|&(_, d)| d).collect(),
            block,
        };
        add_block_to(&row_ptr, &col_idx, &mut values, &change, 1.0);
        elements.push(change);
    }
    Network2d {
        matrix: CsrMatrix {
            nrows: n,
            ncols: n,
            row_ptr,
            col_idx,
            values,
        },
        elements,
        ends,
        n_nodes,
        clamped,
    }
}

fn add_block_to(
    row_ptr: &[usize],
    col_idx: &[u32],
    values: &mut [f64],
    change: &SymBlock,
    scale: f64,
) {
    let m = change.dofs.len();
    for (i, &r) in change.dofs.iter().enumerate() {
        let r = r as usize;
        let cols = &col_idx[row_ptr[r]..row_ptr[r + 1]];
        for (j, &c) in change.dofs.iter().enumerate() {
            let pos = cols
                .binary_search(&c)
                .unwrap_or_else(|_| panic!("entry ({r}, {c}) is not in the pattern"));
            values[row_ptr[r] + pos] += scale * change.block[i * m + j];
        }
    }
}

/// `K ← K + scale · Lᵀ B L` on the existing pattern of `k` (columns must be sorted per
/// row); entries that cancel stay stored as explicit zeros, so the pattern never changes.
///
/// # Panics
/// Panics if an entry of the change lies outside the pattern of `k`.
pub fn add_block(k: &mut CsrMatrix, change: &SymBlock, scale: f64) {
    add_block_to(&k.row_ptr, &k.col_idx, &mut k.values, change, scale);
}

/// The removal of `element`: the change `−element`.
pub fn removal(element: &SymBlock) -> SymBlock {
    SymBlock {
        dofs: element.dofs.clone(),
        block: element.block.iter().map(|v| -v).collect(),
    }
}
