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

use crate::ordering::{AnalysisError, METIS_LOCK, QuotientGraph, quotient_graph};
use crate::sparse::CsrMatrix;

/// The part (`0..parts`) of every row of the symmetric matrix `k`.
///
/// # Errors
/// [`AnalysisError::Metis`] if `parts` is 0, exceeds the number of vertices of the
/// compressed graph, or METIS fails; [`AnalysisError::MetisIndexOverflow`] for a graph
/// beyond 32-bit indices.
pub fn partition_kway(k: &CsrMatrix, parts: usize) -> Result<Vec<u32>, AnalysisError> {
    let n = k.nrows;
    if parts == 0 {
        return Err(AnalysisError::Metis(
            "a partition needs at least one part".into(),
        ));
    }
    if parts == 1 {
        return Ok(vec![0; n]);
    }
    let row_idx: Vec<usize> = k.col_idx.iter().map(|&c| c as usize).collect();
    let QuotientGraph {
        start,
        mut xadj,
        mut adjncy,
        mut vwgt,
    } = quotient_graph(n, &k.row_ptr, &row_idx)?;
    drop(row_idx);
    let groups = start.len() - 1;
    if parts > groups {
        return Err(AnalysisError::Metis(format!(
            "{parts} parts asked of a graph of {groups} vertices"
        )));
    }
    let too_big = AnalysisError::MetisIndexOverflow;
    let mut nvtxs = metis_sys::idx_t::try_from(groups).map_err(|_| too_big("vertex count"))?;
    let mut nparts = metis_sys::idx_t::try_from(parts).map_err(|_| too_big("part count"))?;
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
        part[start[g]..start[g + 1]].fill(p as u32);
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
