//! Partitions of a symmetric pattern into parts of balanced size with few edges cut, for
//! domain decomposition: METIS k-way on the same compressed graph as the
//! [nested-dissection ordering](crate::ordering) (the 3 or 6 dofs of a particle are one
//! vertex, so a particle is never split between parts).
//!
//! METIS runs with a fixed seed, one call at a time, and is asked for contiguous parts:
//! the same pattern gives the same partition on every run.
//!
//! # Example
//! ```
//! use cholesky_updown::{partition::partition_kway, synthetic};
//!
//! let k = synthetic::spring_network_2d(10, 10, 1).matrix;
//! let part = partition_kway(&k, 3)?;
//! assert_eq!(part.len(), k.nrows);
//! assert!((0..3).all(|p| part.contains(&p)));
//! # Ok::<(), cholesky_updown::AnalysisError>(())
//! ```
//!
//! # References
//! G. Karypis, V. Kumar (1998), *A fast and high quality multilevel scheme for
//! partitioning irregular graphs*, SIAM J. Sci. Comput. 20(1):359–392.

use crate::ordering::{AnalysisError, METIS_LOCK, quotient_graph};
use crate::sparse::CsrMatrix;

/// A graph on groups of consecutive indices, `start[g]..start[g + 1]` for group `g`: the
/// graph METIS partitions, given directly (for instance one vertex per particle of a
/// lattice, with its bonds as edges) instead of compressed from a matrix pattern.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroupGraph {
    /// First index of every group, then the number of indices (`groups + 1` entries).
    pub start: Vec<usize>,
    /// Neighbours of group `g`: `adjncy[xadj[g]..xadj[g + 1]]`, increasing.
    pub xadj: Vec<usize>,
    pub adjncy: Vec<u32>,
}

impl GroupGraph {
    /// The graph of the groups `start` with the undirected edges `edges` (both
    /// directions are stored; self loops and repeats are dropped).
    ///
    /// # Errors
    /// [`AnalysisError::Metis`] when `start` is empty, not increasing, or an edge names
    /// a group that does not exist.
    pub fn new(start: Vec<usize>, edges: &[(u32, u32)]) -> Result<Self, AnalysisError> {
        if start.is_empty() || start.windows(2).any(|w| w[1] <= w[0]) {
            return Err(AnalysisError::Metis(
                "group starts must be increasing, one per group and a last one".into(),
            ));
        }
        let groups = start.len() - 1;
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(2 * edges.len());
        for &(a, b) in edges {
            if a as usize >= groups || b as usize >= groups {
                return Err(AnalysisError::Metis(format!(
                    "edge ({a}, {b}) of a graph of {groups} groups"
                )));
            }
            if a != b {
                pairs.push((a, b));
                pairs.push((b, a));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let mut xadj = Vec::with_capacity(groups + 1);
        xadj.push(0);
        let mut p = 0;
        for g in 0..groups as u32 {
            while p < pairs.len() && pairs[p].0 == g {
                p += 1;
            }
            xadj.push(p);
        }
        let adjncy = pairs.into_iter().map(|(_, b)| b).collect();
        Ok(Self {
            start,
            xadj,
            adjncy,
        })
    }

    /// The compressed graph of the symmetric pattern of `k`: consecutive rows with
    /// identical columns form one group (the dofs of one node).
    ///
    /// # Errors
    /// [`AnalysisError::MetisIndexOverflow`] for a pattern beyond 32-bit indices.
    pub fn from_matrix(k: &CsrMatrix) -> Result<Self, AnalysisError> {
        let row_idx: Vec<usize> = k.col_idx.iter().map(|&c| c as usize).collect();
        let q = quotient_graph(k.nrows, &k.row_ptr, &row_idx)?;
        Ok(Self {
            start: q.start,
            xadj: q.xadj.iter().map(|&x| x as usize).collect(),
            adjncy: q.adjncy.iter().map(|&x| x as u32).collect(),
        })
    }

    /// Number of groups.
    pub fn groups(&self) -> usize {
        self.start.len() - 1
    }

    /// Number of indices (the last group's end).
    pub fn n(&self) -> usize {
        self.start[self.start.len() - 1]
    }

    /// Neighbours of group `g`.
    pub fn neighbours(&self, g: usize) -> &[u32] {
        &self.adjncy[self.xadj[g]..self.xadj[g + 1]]
    }
}

/// The part (`0..parts`) of every row of the symmetric matrix `k`: [`partition_groups`]
/// of its [compressed graph](GroupGraph::from_matrix).
///
/// # Errors
/// As [`partition_groups`].
pub fn partition_kway(k: &CsrMatrix, parts: usize) -> Result<Vec<u32>, AnalysisError> {
    if parts == 1 {
        return Ok(vec![0; k.nrows]);
    }
    partition_groups(&GroupGraph::from_matrix(k)?, parts)
}

/// The part (`0..parts`) of every index of `graph`'s groups, by METIS k-way with
/// vertices weighted by their group's size; the indices of one group share a part.
///
/// # Errors
/// [`AnalysisError::Metis`] if `parts` is 0, exceeds the number of groups, or METIS
/// fails; [`AnalysisError::MetisIndexOverflow`] for a graph beyond 32-bit indices.
pub fn partition_groups(graph: &GroupGraph, parts: usize) -> Result<Vec<u32>, AnalysisError> {
    let n = graph.n();
    if parts == 0 {
        return Err(AnalysisError::Metis(
            "a partition needs at least one part".into(),
        ));
    }
    if parts == 1 {
        return Ok(vec![0; n]);
    }
    let groups = graph.groups();
    if parts > groups {
        return Err(AnalysisError::Metis(format!(
            "{parts} parts asked of a graph of {groups} vertices"
        )));
    }
    let too_big = AnalysisError::MetisIndexOverflow;
    let idx =
        |x: usize, what: &'static str| metis_sys::idx_t::try_from(x).map_err(|_| too_big(what));
    let mut xadj = graph
        .xadj
        .iter()
        .map(|&x| idx(x, "edge count"))
        .collect::<Result<Vec<_>, _>>()?;
    let mut adjncy = graph
        .adjncy
        .iter()
        .map(|&x| idx(x as usize, "vertex count"))
        .collect::<Result<Vec<_>, _>>()?;
    let mut vwgt = (0..groups)
        .map(|g| idx(graph.start[g + 1] - graph.start[g], "group size"))
        .collect::<Result<Vec<_>, _>>()?;
    let mut nvtxs = idx(groups, "vertex count")?;
    let mut nparts = idx(parts, "part count")?;
    let mut ncon: metis_sys::idx_t = 1;
    let mut objval: metis_sys::idx_t = 0;
    let mut gpart: Vec<metis_sys::idx_t> = vec![0; groups];
    let status = {
        let _guard = METIS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let mut options = [0 as metis_sys::idx_t; metis_sys::METIS_NOPTIONS as usize];
        // SAFETY: every pointer refers to a live, correctly sized buffer (`options` has
        // METIS_NOPTIONS entries, `xadj` groups + 1, `adjncy` xadj[groups], `vwgt` and
        // `gpart` groups each); the null pointers are METIS's documented "not given"
        // (vertex sizes, edge weights, target part weights, imbalance).
        unsafe {
            metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr());
            options[metis_sys::moptions_et_METIS_OPTION_NUMBERING as usize] = 0;
            options[metis_sys::moptions_et_METIS_OPTION_SEED as usize] = 4321;
            options[metis_sys::moptions_et_METIS_OPTION_CONTIG as usize] = 1;
            metis_sys::METIS_PartGraphKway(
                &mut nvtxs,
                &mut ncon,
                xadj.as_mut_ptr(),
                adjncy.as_mut_ptr(),
                vwgt.as_mut_ptr(),
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                &mut nparts,
                std::ptr::null_mut(),
                std::ptr::null_mut(),
                options.as_mut_ptr(),
                &mut objval,
                gpart.as_mut_ptr(),
            )
        }
    };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(AnalysisError::Metis(format!(
            "METIS_PartGraphKway failed with status {status}"
        )));
    }
    let mut part = vec![0u32; n];
    for (g, &p) in gpart.iter().enumerate() {
        if p < 0 || p as usize >= parts {
            return Err(AnalysisError::Metis(format!("METIS returned part {p}")));
        }
        part[graph.start[g]..graph.start[g + 1]].fill(p as u32);
    }
    Ok(part)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic;

    #[test]
    fn parts_are_balanced_and_keep_a_node_whole() {
        let net = synthetic::spring_network_2d(30, 30, 3);
        let k = &net.matrix;
        let part = partition_kway(k, 4).unwrap();
        let mut sizes = [0usize; 4];
        for &p in &part {
            sizes[p as usize] += 1;
        }
        let mean = k.nrows as f64 / 4.0;
        assert!(sizes.iter().all(|&s| (s as f64) < 1.1 * mean), "{sizes:?}");
        // The 3 dofs of a free node have identical rows: one vertex, one part.
        for e in &net.elements {
            for node in e.dofs.chunks(3) {
                assert!(
                    node.iter()
                        .all(|&d| part[d as usize] == part[node[0] as usize])
                );
            }
        }
        assert_eq!(part, partition_kway(k, 4).unwrap(), "not deterministic");
    }

    #[test]
    fn bad_part_counts_are_errors() {
        let k = synthetic::spring_network_2d(3, 2, 1).matrix;
        assert!(matches!(
            partition_kway(&k, 0),
            Err(AnalysisError::Metis(_))
        ));
        let err = partition_kway(&k, 10_000).unwrap_err().to_string();
        assert!(err.contains("10000 parts"), "{err}");
        assert_eq!(partition_kway(&k, 1).unwrap(), vec![0; k.nrows]);
    }
}
