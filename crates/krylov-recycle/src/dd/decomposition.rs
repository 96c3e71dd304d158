//! The split of the dofs into subdomain interiors and the interface between them.
//!
//! A partition of the rows (from METIS k-way, [`cholesky_updown::partition`]) becomes a
//! vertex separator: of every coupled pair of dofs in different parts, the one in the
//! higher-numbered part joins the interface `Γ`. No entry of `K` then couples the
//! interiors of two parts, so `K_II` is block diagonal over the parts and the interface
//! problem is the Schur complement `S = K_ΓΓ − Σ_s K_ΓI_s K_II_s⁻¹ K_I_sΓ`. An interface
//! dof keeps its part, whose owner holds its row of `K_ΓΓ`.

use cholesky_updown::CsrMatrix;
use cholesky_updown::partition::{GroupGraph, partition_groups, partition_kway};

use super::DdError;

/// Where a dof lives in a [`Decomposition`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Place {
    /// Row `index` of the interior of part `part`.
    Interior { part: u32, index: u32 },
    /// Entry `index` of the interface.
    Interface { index: u32 },
}

/// Parts, interiors and interface of the dofs `0..n` of a symmetric matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Decomposition {
    /// Number of parts.
    pub parts: usize,
    /// Part of every dof.
    pub part: Vec<u32>,
    /// Place of every dof.
    pub place: Vec<Place>,
    /// Global dof of every interface entry, increasing.
    pub interface: Vec<u32>,
    /// Global dofs of every part's interior, increasing.
    pub interiors: Vec<Vec<u32>>,
    /// Group of every dof: runs of consecutive dofs with identical rows (the dofs of one
    /// particle) share one.
    pub group: Vec<u32>,
}

impl Decomposition {
    /// The decomposition of the pattern of `k` into `parts` parts by METIS k-way.
    ///
    /// # Errors
    /// [`DdError::Partition`] when METIS cannot make that many parts.
    pub fn metis(k: &CsrMatrix, parts: usize) -> Result<Self, DdError> {
        let part = partition_kway(k, parts).map_err(|e| DdError::Partition(e.to_string()))?;
        Self::from_parts(k, parts, part)
    }

    /// The decomposition of the dofs of `graph`'s groups (a group's dofs share every
    /// coupling, as the dofs of one particle do) into `parts` parts by METIS k-way, made
    /// without the matrix: from the particles and bonds of a lattice, say, on a rank that
    /// holds only some rows of `K`.
    ///
    /// # Errors
    /// [`DdError::Partition`] when METIS cannot make that many parts.
    pub fn metis_groups(graph: &GroupGraph, parts: usize) -> Result<Self, DdError> {
        let part = partition_groups(graph, parts).map_err(|e| DdError::Partition(e.to_string()))?;
        Self::from_group_parts(graph, parts, part)
    }

    /// [`Decomposition::from_parts`] on `graph`: the higher part of every pair of
    /// neighbouring groups in different parts gives up its group to the interface.
    ///
    /// # Errors
    /// [`DdError::Partition`] when `part` has the wrong length, a part `≥ parts`, or
    /// splits a group.
    pub fn from_group_parts(
        graph: &GroupGraph,
        parts: usize,
        part: Vec<u32>,
    ) -> Result<Self, DdError> {
        let n = graph.n();
        check_parts(&part, n, parts)?;
        let mut group = vec![0u32; n];
        let mut on_interface = vec![false; n];
        for g in 0..graph.groups() {
            let dofs = graph.start[g]..graph.start[g + 1];
            let pg = part[dofs.start];
            if let Some(d) = dofs.clone().find(|&d| part[d] != pg) {
                return Err(DdError::Partition(format!(
                    "dof {d} is not in the part of its group {g}"
                )));
            }
            group[dofs].fill(g as u32);
            for &h in graph.neighbours(g) {
                let hd = graph.start[h as usize]..graph.start[h as usize + 1];
                if part[hd.start] > pg {
                    on_interface[hd].fill(true);
                }
            }
        }
        Ok(Self::from_interface(parts, part, &on_interface, group))
    }

    /// The decomposition given the part of every dof: the interface is the vertex
    /// separator of the [`dd` module documentation](super): the higher part of every coupled
    /// pair of parts gives up its dof.
    ///
    /// # Errors
    /// [`DdError::Partition`] when `part` has the wrong length or a part `≥ parts`.
    pub fn from_parts(k: &CsrMatrix, parts: usize, part: Vec<u32>) -> Result<Self, DdError> {
        let n = k.nrows;
        if k.ncols != n {
            return Err(DdError::Partition(format!(
                "a {}×{} matrix is not square",
                k.nrows, k.ncols
            )));
        }
        check_parts(&part, n, parts)?;
        let mut group = Vec::with_capacity(n);
        for i in 0..n {
            let same = i > 0 && k.row(i).0 == k.row(i - 1).0;
            group.push(match group.last() {
                Some(&g) if same => g,
                Some(&g) => g + 1,
                None => 0,
            });
        }
        let mut on_interface = vec![false; n];
        for i in 0..n {
            let (cols, _) = k.row(i);
            for &j in cols {
                if part[j as usize] > part[i] {
                    on_interface[j as usize] = true;
                }
            }
        }
        Ok(Self::from_interface(parts, part, &on_interface, group))
    }

    /// Places, interface and interiors from the part of every dof and the interface set.
    fn from_interface(
        parts: usize,
        part: Vec<u32>,
        on_interface: &[bool],
        group: Vec<u32>,
    ) -> Self {
        let n = part.len();
        let mut place = Vec::with_capacity(n);
        let mut interface = Vec::new();
        let mut interiors = vec![Vec::new(); parts];
        for d in 0..n {
            if on_interface[d] {
                place.push(Place::Interface {
                    index: interface.len() as u32,
                });
                interface.push(d as u32);
            } else {
                let p = part[d];
                let list = &mut interiors[p as usize];
                place.push(Place::Interior {
                    part: p,
                    index: list.len() as u32,
                });
                list.push(d as u32);
            }
        }
        Self {
            parts,
            part,
            place,
            interface,
            interiors,
            group,
        }
    }

    /// The part a change or element on `dofs` belongs to: that of its interior dofs or,
    /// when all are on the interface, the lowest part among them.
    ///
    /// # Errors
    /// [`DdError::ChangeAcrossParts`] when it touches the interiors of two parts,
    /// [`DdError::Partition`] for an empty one or a dof out of range.
    pub fn part_of(&self, dofs: &[u32]) -> Result<u32, DdError> {
        let mut interior = None;
        let mut lowest = u32::MAX;
        for &x in dofs {
            let place = self.place.get(x as usize).ok_or_else(|| {
                DdError::Partition(format!("dof {x} is out of range (n = {})", self.n()))
            })?;
            match *place {
                Place::Interior { part, .. } => match interior {
                    Some(a) if a != part => return Err(DdError::ChangeAcrossParts(a, part)),
                    _ => interior = Some(part),
                },
                Place::Interface { .. } => lowest = lowest.min(self.part[x as usize]),
            }
        }
        match interior {
            Some(p) => Ok(p),
            None if lowest != u32::MAX => Ok(lowest),
            None => Err(DdError::Partition(
                "an element or change with no dofs".into(),
            )),
        }
    }

    /// The largest number of dofs in one group (3 for a 2D beam lattice, 6 in 3D: also
    /// the number of rigid-body modes).
    pub fn dofs_per_group(&self) -> usize {
        let mut best = 0;
        let mut run = 0;
        for (i, &g) in self.group.iter().enumerate() {
            run = if i > 0 && self.group[i - 1] == g {
                run + 1
            } else {
                1
            };
            best = best.max(run);
        }
        best
    }

    /// Number of dofs.
    pub fn n(&self) -> usize {
        self.place.len()
    }

    /// Interface size.
    pub fn n_interface(&self) -> usize {
        self.interface.len()
    }

    /// The rank that holds part `p` when the parts are dealt out to `ranks` ranks in
    /// contiguous blocks.
    pub fn rank_of_part(&self, p: usize, ranks: usize) -> usize {
        p * ranks / self.parts
    }
}

/// `part` names one part below `parts` for each of `n` dofs.
fn check_parts(part: &[u32], n: usize, parts: usize) -> Result<(), DdError> {
    if part.len() != n {
        return Err(DdError::Partition(format!(
            "{} parts given for {n} dofs",
            part.len()
        )));
    }
    if let Some(d) = part.iter().position(|&p| p as usize >= parts) {
        return Err(DdError::Partition(format!(
            "dof {d} is in part {} of {parts}",
            part[d]
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use cholesky_updown::synthetic;

    #[test]
    fn the_interface_separates_the_interiors() {
        let k = synthetic::spring_network_2d(20, 15, 2).matrix;
        let d = Decomposition::metis(&k, 4).unwrap();
        assert!(d.n_interface() > 0 && d.n_interface() < k.nrows / 4);
        let sizes: usize = d.interiors.iter().map(Vec::len).sum();
        assert_eq!(sizes + d.n_interface(), k.nrows);
        for i in 0..k.nrows {
            for &j in k.row(i).0 {
                if let (Place::Interior { part: a, .. }, Place::Interior { part: b, .. }) =
                    (d.place[i], d.place[j as usize])
                {
                    assert_eq!(a, b, "K couples the interiors of parts {a} and {b}");
                }
            }
        }
        for (p, list) in d.interiors.iter().enumerate() {
            for (idx, &g) in list.iter().enumerate() {
                assert_eq!(
                    d.place[g as usize],
                    Place::Interior {
                        part: p as u32,
                        index: idx as u32
                    }
                );
            }
        }
    }

    #[test]
    fn the_group_graph_gives_the_decomposition_of_the_matrix() {
        let k = synthetic::spring_network_2d(20, 15, 2).matrix;
        let graph = GroupGraph::from_matrix(&k).unwrap();
        let by_matrix = Decomposition::metis(&k, 3).unwrap();
        let by_graph = Decomposition::metis_groups(&graph, 3).unwrap();
        assert_eq!(by_graph, by_matrix);
        let mut split = by_matrix.part.clone();
        split[graph.start[1]] = (split[graph.start[1]] + 1) % 3;
        let err = Decomposition::from_group_parts(&graph, 3, split).unwrap_err();
        assert!(
            err.to_string().contains("not in the part of its group"),
            "{err}"
        );
    }

    #[test]
    fn a_part_out_of_range_is_an_error() {
        let k = synthetic::spring_network_2d(4, 3, 1).matrix;
        let err = Decomposition::from_parts(&k, 2, vec![2; k.nrows]).unwrap_err();
        assert!(err.to_string().contains("part 2 of 2"), "{err}");
    }
}
