//! A configured problem: the lattice, its beam model, the Dirichlet conditions and the
//! free-dof stiffness `K^0` with the unit elastic load (paper 2.2.2, step 1).
//!
//! Everything a run derives from the configuration alone lives here, so that a resumed
//! run rebuilds exactly the same state. That includes the notches: their bonds are taken
//! out of the lattice before the beam model is built, so they are in no stiffness, never
//! break and are absent from the result file's `/mesh/bonds` (the notches stay in its
//! `config` attribute). And it includes the strength factors of `material.strength_disorder`
//! ([`Problem::strength`]): drawn per bond of the generated lattice from their seed, then
//! thinned with the notched bonds, so a resumed run gets the same bits and a notch changes
//! no other bond's strength. Every evaluation of the criterion goes through
//! [`Problem::bond_criterion`], which applies them.

use std::ops::Range;
use std::time::Instant;

use beam_fem::{
    BeamModel, BreakingCriterion, CriterionMode, DofMap, Material, PaperCriterion, Prescribed,
};
use krylov_recycle::cholesky_updown::partition::GroupGraph;
use krylov_recycle::{CsrMatrix, SymBlock};
use lattice_mesh::{Bond, BoxSpec, Lattice};
use rayon::prelude::*;

use crate::config::{RunConfig, Selection, dof_index, face_from_name};
use crate::error::DriverError;

/// Bonds per task of the parallel criterion evaluation.
const CRITERION_CHUNK: usize = 8192;

/// The weaker of two candidates (smaller load factor, then lower bond index): the merge
/// of [`Problem::weakest`]'s chunks, which gives the bond a sequential scan gives.
fn weaker(a: Option<(usize, f64)>, b: Option<(usize, f64)>) -> Option<(usize, f64)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.1 < x.1 || (y.1 == x.1 && y.0 < x.0) {
            y
        } else {
            x
        }),
        (x, y) => x.or(y),
    }
}

/// The problem ready to be solved.
pub struct Problem {
    pub config: RunConfig,
    /// The generated lattice without the bonds the notches cut.
    pub lattice: Lattice,
    /// The bonds the notches cut, as generated (particle indices of `lattice`).
    pub notch_bonds: Vec<Bond>,
    pub model: BeamModel,
    pub material: Material,
    pub dofmap: DofMap,
    /// The criterion of a bond of factor 1 (see [`Problem::bond_criterion`]).
    pub criterion: PaperCriterion,
    /// Per bond of `lattice`: the factor on both thresholds of the criterion, or `None`
    /// without strength disorder (every factor 1).
    pub strength: Option<Vec<f64>>,
    /// Prescribed dofs with a non-zero unit-load value: (global dof, value).
    pub loaded: Vec<(usize, f64)>,
    /// Per particle: has at least one prescribed dof.
    pub constrained: Vec<bool>,
    /// Per particle: carries a non-zero prescribed value.
    pub loaded_particle: Vec<bool>,
    /// The bonds with a loaded particle at one end at least: the only ones whose forces
    /// enter the reaction.
    pub loaded_bonds: Vec<usize>,
    /// Per bond: may break.
    pub breakable: Vec<bool>,
    /// Largest |prescribed value|: the displacement the unit load imposes.
    pub unit_displacement: f64,
    pub mesh_s: f64,
    pub assembly_s: f64,
}

impl std::fmt::Debug for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Problem")
            .field("problem", &self.config.problem.name)
            .field("particles", &self.lattice.len())
            .field("bonds", &self.lattice.bonds.len())
            .field("free_dofs", &self.dofmap.n_free)
            .finish()
    }
}

impl Problem {
    /// Generates the lattice and the beam model of `config`.
    ///
    /// # Errors
    /// Invalid mesh or material, notches that cut the lattice in pieces, a selection that
    /// matches no particle, conflicting prescriptions.
    pub fn build(config: &RunConfig) -> Result<Self, DriverError> {
        config.validate()?;
        let p = &config.problem;
        let mut cells = [1u32; 3];
        cells[..p.dim].copy_from_slice(&p.cells);
        let spec = BoxSpec {
            dim: p.dim,
            cells,
            h: p.h,
            disorder: p.disorder,
            seed: p.seed,
        };
        let t = Instant::now();
        let lattice = lattice_mesh::generate(&spec)?;
        let mut strength = config
            .material
            .strength_disorder
            .map(|d| beam_fem::strength_factors(&d.law, d.seed_or(p.seed), lattice.bonds.len()));
        let mut lattice = shaped(lattice, strength.as_mut(), config)?;
        let notch_bonds = cut_notches(&mut lattice, strength.as_mut(), config)?;
        let mesh_s = t.elapsed().as_secs_f64();

        let material = material_of(config)?;
        let t = Instant::now();
        let model = BeamModel::new(&lattice, &material)?;
        let assembly_s = t.elapsed().as_secs_f64();

        let prescribed = prescriptions(config, &lattice)?;
        crate::rigid::check_fixed(&lattice, &prescribed)?;
        let dofmap = DofMap::new(lattice.len(), p.dim, &prescribed)?;
        let dpp = dofmap.dofs_per_particle;
        let mut constrained = vec![false; lattice.len()];
        let mut loaded_particle = vec![false; lattice.len()];
        let mut loaded = Vec::new();
        for q in &prescribed {
            constrained[q.particle as usize] = true;
            if q.value != 0.0 {
                loaded_particle[q.particle as usize] = true;
                loaded.push((q.particle as usize * dpp + q.local_dof as usize, q.value));
            }
        }
        loaded.sort_by_key(|&(g, _)| g);
        loaded.dedup_by_key(|&mut (g, _)| g);
        let unit_displacement = loaded.iter().fold(0.0f64, |m, &(_, v)| m.max(v.abs()));

        let loaded_bonds = (0..lattice.bonds.len())
            .filter(|&b| {
                let bond = &lattice.bonds[b];
                loaded_particle[bond.i as usize] || loaded_particle[bond.j as usize]
            })
            .collect();

        let radius = config.loading.protect_radius * p.h;
        let breakable = protect(&lattice, &constrained, radius);
        let mode = if config.material.linear_criterion {
            CriterionMode::Linear
        } else {
            CriterionMode::Exact
        };
        let criterion = PaperCriterion {
            axial: config.material.breaking,
            ..PaperCriterion::from_material(&material, mode)
        };
        Ok(Self {
            config: config.clone(),
            lattice,
            notch_bonds,
            model,
            material,
            dofmap,
            criterion,
            strength,
            loaded,
            constrained,
            loaded_particle,
            loaded_bonds,
            breakable,
            unit_displacement,
            mesh_s,
            assembly_s,
        })
    }

    /// Free-dof stiffness of the bonds marked intact.
    pub fn stiffness(&self, intact: &[bool]) -> CsrMatrix {
        beam_fem::assemble(&self.model, &self.dofmap, intact)
    }

    /// [`Problem::stiffness`] with only the rows of the particles with `rows[p]` filled.
    pub fn stiffness_rows(&self, intact: &[bool], rows: &[bool]) -> CsrMatrix {
        beam_fem::assemble_rows(&self.model, &self.dofmap, intact, rows)
    }

    /// The diagonal of [`Problem::stiffness`], without the matrix.
    pub fn stiffness_diagonal(&self, intact: &[bool]) -> Vec<f64> {
        beam_fem::stiffness_diagonal(&self.model, &self.dofmap, intact)
    }

    /// Entries of [`Problem::stiffness`] (both triangles), without the matrix.
    pub fn stiffness_nnz(&self) -> usize {
        let dpp = self.dofmap.dofs_per_particle;
        let free = |p: usize| {
            self.dofmap.free_index[p * dpp..(p + 1) * dpp]
                .iter()
                .flatten()
                .count()
        };
        (0..self.lattice.len())
            .map(|p| {
                let row: usize = self
                    .model
                    .neighbours(p)
                    .iter()
                    .map(|n| free(n.particle as usize))
                    .sum();
                free(p) * (free(p) + row)
            })
            .sum()
    }

    /// The particle graph on the free dofs: one group per particle with free dofs (its
    /// free dofs, consecutive), the bonds (intact or not: the pattern of `K`) as edges.
    /// It is the graph a decomposition is made on without the matrix.
    pub fn particle_graph(&self) -> GroupGraph {
        let dpp = self.dofmap.dofs_per_particle;
        let mut start = Vec::new();
        let mut group_of = vec![u32::MAX; self.lattice.len()];
        for p in 0..self.lattice.len() {
            let first = self.dofmap.free_index[p * dpp..(p + 1) * dpp]
                .iter()
                .flatten()
                .next();
            if let Some(&f) = first {
                group_of[p] = start.len() as u32;
                start.push(f as usize);
            }
        }
        start.push(self.dofmap.n_free);
        let edges: Vec<(u32, u32)> = self
            .lattice
            .bonds
            .iter()
            .map(|b| (group_of[b.i as usize], group_of[b.j as usize]))
            .filter(|&(a, b)| a != u32::MAX && b != u32::MAX)
            .collect();
        GroupGraph::new(start, &edges).expect("free dofs are numbered particle by particle")
    }

    /// The unit elastic load f^el = −K_fp u_p of the intact bonds.
    pub fn load(&self, intact: &[bool]) -> Vec<f64> {
        beam_fem::load_vector(&self.model, &self.dofmap, intact)
    }

    /// All dofs (particles × dofs per particle) from the free solution, prescribed
    /// values scaled by `scale` with the free part.
    pub fn full_displacement(&self, u_free: &[f64], scale: f64) -> Vec<f64> {
        let mut full = vec![0.0; self.dofmap.n_dofs()];
        self.full_displacement_into(u_free, scale, &mut full);
        full
    }

    /// [`Problem::full_displacement`] into `full` (of all dofs' length).
    ///
    /// # Panics
    /// If `u_free` or `full` has the wrong length.
    pub fn full_displacement_into(&self, u_free: &[f64], scale: f64, full: &mut [f64]) {
        assert_eq!(
            u_free.len(),
            self.dofmap.n_free,
            "u_free has the wrong length"
        );
        assert_eq!(
            full.len(),
            self.dofmap.n_dofs(),
            "full has the wrong length"
        );
        let d = &self.dofmap;
        for ((x, k), &v) in full.iter_mut().zip(&d.free_index).zip(&d.prescribed_value) {
            *x = match k {
                Some(k) => scale * u_free[*k as usize],
                None => scale * v,
            };
        }
    }

    /// The explicit stiffness change when bond `b` breaks, on free dofs.
    pub fn removal(&self, b: usize) -> SymBlock {
        beam_fem::bond_removal(&self.model, &self.dofmap, b)
    }

    /// The breakable intact bond with the smallest critical load factor under the
    /// displacement `u_full` (ties: lowest index), or `None` if none can break. With a
    /// `pool` the bonds are split in fixed chunks between its threads; the merge keeps
    /// the same bond, so the result does not depend on the thread count.
    pub fn weakest(
        &self,
        u_full: &[f64],
        intact: &[bool],
        pool: Option<&rayon::ThreadPool>,
    ) -> Option<(usize, f64)> {
        let scan = |bonds: Range<usize>| {
            let mut best: Option<(usize, f64)> = None;
            for b in bonds {
                let lambda = self.bond_factor(u_full, intact, b);
                if lambda.is_finite() && best.is_none_or(|(_, l)| lambda < l) {
                    best = Some((b, lambda));
                }
            }
            best
        };
        let nb = self.lattice.bonds.len();
        match pool {
            Some(pool) if nb > CRITERION_CHUNK => pool.install(|| {
                (0..nb.div_ceil(CRITERION_CHUNK))
                    .into_par_iter()
                    .map(|c| scan(c * CRITERION_CHUNK..((c + 1) * CRITERION_CHUNK).min(nb)))
                    .reduce(|| None, weaker)
            }),
            _ => scan(0..nb),
        }
    }

    /// Critical load factor of every breakable intact bond (`INFINITY` otherwise), on
    /// `pool`'s threads when given (each factor is computed alone, so the values do not
    /// depend on the thread count).
    pub fn critical_factors(
        &self,
        u_full: &[f64],
        intact: &[bool],
        pool: Option<&rayon::ThreadPool>,
    ) -> Vec<f64> {
        let factor = |b: usize| self.bond_factor(u_full, intact, b);
        let mut factors = vec![f64::INFINITY; self.lattice.bonds.len()];
        let fill = |(c, out): (usize, &mut [f64])| {
            for (k, x) in out.iter_mut().enumerate() {
                *x = factor(c * CRITERION_CHUNK + k);
            }
        };
        match pool {
            Some(pool) => pool.install(|| {
                factors
                    .par_chunks_mut(CRITERION_CHUNK)
                    .enumerate()
                    .for_each(fill)
            }),
            None => factors
                .chunks_mut(CRITERION_CHUNK)
                .enumerate()
                .for_each(fill),
        }
        factors
    }

    /// Critical load factor of bond `b` under `u_full`, `INFINITY` unless it is intact
    /// and breakable.
    fn bond_factor(&self, u_full: &[f64], intact: &[bool], b: usize) -> f64 {
        if intact[b] && self.breakable[b] {
            let kin = beam_fem::bond_kinematics(&self.model, u_full, b);
            self.bond_criterion(b)
                .critical_factor(kin.strain, kin.rotation)
        } else {
            f64::INFINITY
        }
    }

    /// The breaking criterion of bond `b`: [`Problem::criterion`] with its thresholds
    /// times the bond's strength factor, or the criterion itself without disorder.
    #[inline]
    pub fn bond_criterion(&self, b: usize) -> PaperCriterion {
        match &self.strength {
            Some(x) => self.criterion.scaled(x[b]),
            None => self.criterion,
        }
    }

    /// Reaction force on the loaded set under `u_full`, projected on the unit-load
    /// direction: Σ R_d v_d / max|v| over the loaded dofs d with values v_d.
    pub fn reaction(&self, u_full: &[f64], intact: &[bool]) -> f64 {
        let dpp = self.dofmap.dofs_per_particle;
        let mut force = 0.0;
        let mut fe = vec![0.0; 2 * dpp];
        for &b in &self.loaded_bonds {
            if !intact[b] {
                continue;
            }
            let bond = &self.lattice.bonds[b];
            beam_fem::element_forces(&self.model, u_full, b, &mut fe);
            for (end, p) in [bond.i as usize, bond.j as usize].into_iter().enumerate() {
                if !self.loaded_particle[p] {
                    continue;
                }
                // `loaded` is sorted by dof: the particle's entries are one run.
                let first = self.loaded.partition_point(|&(g, _)| g < p * dpp);
                for &(g, v) in self.loaded[first..]
                    .iter()
                    .take_while(|&&(g, _)| g / dpp == p)
                {
                    force += fe[end * dpp + g % dpp] * v;
                }
            }
        }
        force / self.unit_displacement
    }
}

fn material_of(config: &RunConfig) -> Result<Material, DriverError> {
    let m = &config.material;
    let base = Material {
        young: m.young,
        inertia_factor: m.inertia_factor.unwrap_or(1.0),
        eps_cr: m.eps_cr,
        theta_cr: m.theta_cr,
        thickness: m.thickness,
    };
    match (m.target_young, m.target_poisson) {
        (Some(e), Some(nu)) => {
            // Calibrate on a small lattice of the same kind (size-independent in the
            // mean; see beam_fem::calibration).
            let p = &config.problem;
            let n = if p.dim == 2 { 24 } else { 8 };
            let spec = BoxSpec {
                dim: p.dim,
                cells: [n, n, if p.dim == 3 { n } else { 1 }],
                h: p.h,
                disorder: p.disorder,
                seed: p.seed,
            };
            let lattice = lattice_mesh::generate(&spec)?;
            let options = beam_fem::calibration::CalibrationOptions::default();
            let c = beam_fem::calibration::calibrate(&lattice, e, nu, &base, &options)?;
            tracing::info!(
                young = c.material.young,
                inertia_factor = c.material.inertia_factor,
                "material calibrated for E = {e}, nu = {nu}"
            );
            Ok(c.material)
        }
        _ => Ok(base),
    }
}

/// The Dirichlet conditions of `config` as prescribed dofs.
fn prescriptions(config: &RunConfig, lattice: &Lattice) -> Result<Vec<Prescribed>, DriverError> {
    let dim = config.problem.dim;
    let mut out = Vec::new();
    for (k, bc) in config.boundary.iter().enumerate() {
        let particles: Vec<u32> = match &bc.select {
            Selection::Face(f) => {
                lattice.face_particles(face_from_name(f, dim).expect("validated face"))
            }
            geometric @ (Selection::NearPoint { .. }
            | Selection::NearPlane { .. }
            | Selection::NearSegment { .. }
            | Selection::Inside(_)) => (0..lattice.len() as u32)
                .filter(|&p| {
                    geometric
                        .selects(lattice.nuclei[p as usize], dim)
                        .expect("a geometric selector")
                })
                .collect(),
            Selection::Nearest { face, point, count } => {
                let pool: Vec<u32> = match face {
                    Some(f) => {
                        lattice.face_particles(face_from_name(f, dim).expect("validated face"))
                    }
                    None => (0..lattice.len() as u32).collect(),
                };
                let dist = |p: u32| -> f64 {
                    let x = lattice.nuclei[p as usize];
                    (0..dim).map(|d| (x[d] - point[d]).powi(2)).sum()
                };
                let mut pool = pool;
                pool.sort_by(|&a, &b| dist(a).total_cmp(&dist(b)).then(a.cmp(&b)));
                pool.truncate(*count);
                pool.sort_unstable();
                pool
            }
        };
        if particles.is_empty() {
            return Err(DriverError::EmptySelection {
                index: k,
                selection: format!("{:?}", bc.select),
            });
        }
        for &p in &particles {
            for d in &bc.dofs {
                out.push(Prescribed {
                    particle: p,
                    local_dof: dof_index(d, dim).expect("validated dof"),
                    value: bc.value,
                });
            }
        }
    }
    // A dof named by two conditions with the same value is fine; DofMap rejects a clash.
    out.sort_by_key(|q| (q.particle, q.local_dof));
    out.dedup_by(|a, b| {
        a.particle == b.particle && a.local_dof == b.local_dof && a.value == b.value
    });
    Ok(out)
}

/// Removes the bonds the notches of `config` cut from `lattice` (and their entries from
/// the per-bond `strength`) and returns them.
///
/// A notch that cuts no bond is allowed, as a segment along a row of nuclei of a regular
/// grid does (see [`crate::config::SegmentNotch`]), and logged as a warning. A notch that
/// cuts a part of the specimen off is an error rather than a fragment: the part would make
/// `K^0` singular before the first solve, where the run's fragment handling (which acts on
/// broken bonds) does not reach.
fn cut_notches(
    lattice: &mut Lattice,
    strength: Option<&mut Vec<f64>>,
    config: &RunConfig,
) -> Result<Vec<Bond>, DriverError> {
    if config.notch.is_empty() {
        return Ok(Vec::new());
    }
    let nuclei = &lattice.nuclei;
    let mut per_notch = vec![0usize; config.notch.len()];
    let cut: Vec<bool> = lattice
        .bonds
        .iter()
        .map(|b| {
            let (a, c) = (nuclei[b.i as usize], nuclei[b.j as usize]);
            let mut any = false;
            for (count, n) in per_notch.iter_mut().zip(&config.notch) {
                if n.cuts(a, c) {
                    *count += 1;
                    any = true;
                }
            }
            any
        })
        .collect();
    for (k, &count) in per_notch.iter().enumerate() {
        if count == 0 {
            tracing::warn!("notch[{k}] separates no bond's nuclei: it cuts nothing");
        }
    }
    if let Some(x) = strength {
        let mut flags = cut.iter();
        x.retain(|_| !flags.next().expect("one flag per bond"));
    }
    let mut flags = cut.iter();
    let (cut, kept): (Vec<Bond>, Vec<Bond>) = std::mem::take(&mut lattice.bonds)
        .into_iter()
        .partition(|_| *flags.next().expect("one flag per bond"));
    lattice.bonds = kept;
    if let Some(sizes) = pieces(lattice) {
        return Err(DriverError::NotchSplitsLattice { sizes });
    }
    tracing::info!(bonds = cut.len(), "notch bonds removed");
    Ok(cut)
}

/// The particles per piece, largest first, when the lattice is in several pieces.
fn pieces(lattice: &Lattice) -> Option<Vec<usize>> {
    let pairs: Vec<[u32; 2]> = lattice.bonds.iter().map(|b| [b.i, b.j]).collect();
    let conn =
        crate::connectivity::Connectivity::new(lattice.len(), &pairs, &vec![true; pairs.len()]);
    if conn.labels() <= 1 {
        return None;
    }
    let mut sizes = vec![0usize; conn.labels() as usize];
    for p in 0..lattice.len() as u32 {
        sizes[conn.label(p) as usize] += 1;
    }
    sizes.sort_unstable_by(|a, b| b.cmp(a));
    Some(sizes)
}

/// The box lattice restricted to the `[geometry]` shape of `config`
/// ([`lattice_mesh::Shape`]; unchanged without one).
///
/// The strength factors of the box's bonds (drawn before the shape, so that the shape
/// changes no kept bond's factor) follow their bonds.
fn shaped(
    lattice: Lattice,
    strength: Option<&mut Vec<f64>>,
    config: &RunConfig,
) -> Result<Lattice, DriverError> {
    let shape = &config.geometry;
    if shape.is_box() {
        return Ok(lattice);
    }
    let keep = shape.inside(&lattice);
    if !keep.contains(&true) {
        return Err(DriverError::EmptyShape {
            particles: lattice.len(),
        });
    }
    let kept = lattice.retain(&keep);
    if let Some(factors) = strength {
        let mut bonds = lattice.bonds.iter();
        factors.retain(|_| {
            let b = bonds.next().expect("one factor per bond");
            keep[b.i as usize] && keep[b.j as usize]
        });
    }
    if let Some(sizes) = pieces(&kept) {
        return Err(DriverError::ShapeSplitsLattice { sizes });
    }
    tracing::info!(
        particles = kept.len(),
        of = lattice.len(),
        "particles inside the geometry"
    );
    Ok(kept)
}

/// Bonds whose facet centroid is within `radius` of a constrained particle cannot break.
fn protect(lattice: &Lattice, constrained: &[bool], radius: f64) -> Vec<bool> {
    let mut breakable = vec![true; lattice.bonds.len()];
    if radius <= 0.0 {
        return breakable;
    }
    let centres: Vec<[f64; 3]> = (0..lattice.len())
        .filter(|&p| constrained[p])
        .map(|p| lattice.nuclei[p])
        .collect();
    for (b, bond) in lattice.bonds.iter().enumerate() {
        let c = bond.facet_centroid;
        breakable[b] = !centres.iter().any(|x| {
            let d2: f64 = (0..3).map(|d| (x[d] - c[d]).powi(2)).sum();
            d2 <= radius * radius
        });
    }
    breakable
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Chunks merged in any grouping give the candidate of one sequential scan, ties
    /// (equal factors) included.
    #[test]
    fn the_merge_of_weakest_candidates_is_the_sequential_choice() {
        let lambdas = [3.0, 1.0, 2.0, 1.0, 5.0, 1.0, 0.5, 0.5, 7.0];
        let seq = lambdas
            .iter()
            .enumerate()
            .fold(None, |best: Option<(usize, f64)>, (b, &l)| {
                if best.is_none_or(|(_, x)| l < x) {
                    Some((b, l))
                } else {
                    best
                }
            });
        assert_eq!(seq, Some((6, 0.5)));
        for cut in 0..=lambdas.len() {
            let part = |r: Range<usize>| r.map(|b| Some((b, lambdas[b]))).fold(None, weaker);
            let (lo, hi) = (part(0..cut), part(cut..lambdas.len()));
            assert_eq!(weaker(lo, hi), seq, "cut {cut}");
            assert_eq!(weaker(hi, lo), seq, "cut {cut}, the other way");
        }
    }

    /// On a lattice of several chunks of bonds, the criterion on 1, 2 and 3 threads
    /// picks the same bond with the same factor, and every factor has the same bits.
    #[test]
    fn the_criterion_gives_the_same_bits_on_any_thread_count() {
        let mut c = RunConfig::builtin("p0").unwrap();
        c.scale_cells(&[90, 90]).unwrap();
        let p = Problem::build(&c).unwrap();
        let nb = p.lattice.bonds.len();
        assert!(nb > 2 * CRITERION_CHUNK, "{nb} bonds");
        let mut intact = vec![true; nb];
        intact[nb / 3] = false;
        let k = p.stiffness(&intact);
        let f = p.load(&intact);
        let mut s = krylov_recycle::cholesky_updown::UpdatableCholesky::new(&k).unwrap();
        let mut u = f.clone();
        s.solve_in_place(&mut u).unwrap();
        let full = p.full_displacement(&u, 1.0);
        let seq = p.weakest(&full, &intact, None).unwrap();
        let factors = p.critical_factors(&full, &intact, None);
        let min = (0..nb)
            .filter(|&b| factors[b].is_finite())
            .min_by(|&a, &b| factors[a].total_cmp(&factors[b]).then(a.cmp(&b)))
            .unwrap();
        assert_eq!(seq, (min, factors[min]));
        for threads in [2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            assert_eq!(p.weakest(&full, &intact, Some(&pool)), Some(seq));
            let par = p.critical_factors(&full, &intact, Some(&pool));
            assert!(
                factors
                    .iter()
                    .zip(&par)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
    }
}
