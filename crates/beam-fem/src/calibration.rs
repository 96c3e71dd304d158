//! Calibration of the beam parameters `(E_b, inertia_factor)` against macroscopic
//! `(E, ν)` (paper section 2.1: "Material elastic constants E and ν […] are related to
//! beams elastic modulus and quadratic inertia factor").
//!
//! [`uniaxial_tension`] simulates a tension test on a lattice: the particles of the bottom
//! face (`YMin` in 2D, `ZMin` in 3D) are held along the loading axis, those of the top
//! face are displaced by `δ = 10⁻³·H` along it (free laterally and in rotation), the side
//! faces are free. One bottom particle is held laterally (in 3D a second one is held in y
//! to stop the rigid rotation about z). Then
//!
//! * `ε = δ/H`, `H` = mean axial coordinate of the top nuclei − that of the bottom nuclei
//!   (the beams span nucleus to nucleus);
//! * `σ = F/S`, `F` = reaction on the top face, `S` = box width × thickness (2D) or box
//!   face area (3D): the Voronoi cells of the side particles reach the box faces, so the
//!   facets, hence the beam sections, cover the full width;
//! * `E = σ/ε`, `ν = −ε_lat/ε`, `ε_lat` = (mean lateral displacement of the `XMax` face −
//!   that of `XMin`)/(distance of their mean nuclei), averaged over x and y in 3D.
//!
//! Since the model is linear, `ν` depends only on the inertia factor and `E` is
//! proportional to `E_b` (all stiffnesses are). [`calibrate`] therefore finds the inertia
//! factor by bisection on `log f` (ν decreases with f), then scales `E_b`.
//!
//! # Uniform-strain estimate
//!
//! [`affine_estimate`] is the Voigt (affine) bound of an isotropic network of bonds with
//! normal stiffness `k_n = E_b A/l` and transverse stiffness `k_s = 12 E_b I/l³` (the
//! beam's shear response with both end rotations held at zero), Bathurst & Rothenburg
//! (1988) in 2D and the same average in 3D (e.g. Liao et al. 1997). With the normal
//! stiffness density `E_n = Σ_b k_n l² / V` and `α = Σ_b k_s l² / Σ_b k_n l²`:
//!
//! ```text
//! 2D plane stress: E = E_n (1+α)/(3+α),          ν = (1−α)/(3+α)
//! 3D:              E = E_n (2+3α)/(3(4+α)),       ν = (1−α)/(4+α)
//! ```
//!
//! We take `V` as the volume spanned by the bonds, `Σ_b A_b l_b / dim` (each Voronoi cell
//! is the union of the pyramids of base facet and apex nucleus, of volume `A (l/2)/dim`),
//! which gives `E_n = dim·E_b` for our facet sections, so the 2D estimate reads
//! `E = 2E_b(1+α)/(3+α)`. `α = 12ΣI/l / ΣAl`, i.e. `f·b²/l²` averaged in 2D.
//!
//! # References
//!
//! * R. J. Bathurst, L. Rothenburg (1988), "Micromechanical aspects of isotropic granular
//!   assemblies with linear contact interactions", J. Appl. Mech. 55, 17–23,
//!   DOI 10.1115/1.3173626.
//! * C.-L. Liao, T.-P. Chang, D.-H. Young, C. S. Chang (1997), "Stress-strain relationship
//!   for granular materials based on the hypothesis of best fit", Int. J. Solids Struct.
//!   34, 4087–4100.
//! * D. V. Griffiths, G. G. W. Mustoe (2001), "Modelling of elastic continua using a
//!   grillage of structural elements based on discrete element concepts", Int. J. Numer.
//!   Meth. Engng 50, 1759–1775 (the same calibration idea for regular beam lattices).

use crate::assembly::{assemble, element_forces, load_vector};
use crate::{BeamModel, DofMap, FemError, Material, Prescribed, full_displacement};
use lattice_mesh::{Face, Lattice};

/// Macroscopic response of a simulated uniaxial tension test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensionResult {
    /// Apparent Young's modulus σ/ε.
    pub young: f64,
    /// Apparent Poisson's ratio −ε_lat/ε.
    pub poisson: f64,
    /// Imposed axial strain ε.
    pub strain: f64,
    /// Mean lateral strain ε_lat.
    pub lateral_strain: f64,
    /// Mean axial stress σ.
    pub stress: f64,
}

fn mean_of(ps: &[u32], f: impl Fn(usize) -> f64) -> f64 {
    ps.iter().map(|&p| f(p as usize)).sum::<f64>() / ps.len() as f64
}

/// Simulates the uniaxial tension test described in the module docs.
///
/// # Errors
///
/// * the errors of [`BeamModel::new`];
/// * [`FemError::Calibration`] if a face has no particle or the top and bottom faces
///   share particles (lattice too thin);
/// * [`FemError::Solver`] if the constrained stiffness is not positive definite (a
///   particle without bonds, a disconnected piece).
pub fn uniaxial_tension(lattice: &Lattice, material: &Material) -> Result<TensionResult, FemError> {
    let model = BeamModel::new(lattice, material)?;
    let dim = lattice.dim;
    let dpp = model.dofs_per_particle();
    let axis = dim - 1;
    let (bottom_face, top_face) = if dim == 2 {
        (Face::YMin, Face::YMax)
    } else {
        (Face::ZMin, Face::ZMax)
    };
    let lateral: &[(usize, Face, Face)] = if dim == 2 {
        &[(0, Face::XMin, Face::XMax)]
    } else {
        &[(0, Face::XMin, Face::XMax), (1, Face::YMin, Face::YMax)]
    };
    let bottom = lattice.face_particles(bottom_face);
    let top = lattice.face_particles(top_face);
    if bottom.is_empty() || top.is_empty() {
        return Err(FemError::Calibration("empty top or bottom face".into()));
    }
    if top.iter().any(|p| bottom.binary_search(p).is_ok()) {
        return Err(FemError::Calibration(
            "top and bottom faces share particles: the lattice is too thin".into(),
        ));
    }
    let x = |p: usize, d: usize| lattice.nuclei[p][d];
    let height = mean_of(&top, |p| x(p, axis)) - mean_of(&bottom, |p| x(p, axis));
    let delta = 1e-3 * height;

    let mut bc: Vec<Prescribed> = Vec::new();
    let fix = |bc: &mut Vec<Prescribed>, p: u32, d: usize, value: f64| {
        bc.push(Prescribed {
            particle: p,
            local_dof: d as u8,
            value,
        })
    };
    for &p in &bottom {
        fix(&mut bc, p, axis, 0.0);
    }
    for &p in &top {
        fix(&mut bc, p, axis, delta);
    }
    let by_x = |a: &&u32, b: &&u32| x(**a as usize, 0).total_cmp(&x(**b as usize, 0));
    let p0 = *bottom
        .iter()
        .min_by(by_x)
        .expect("bottom face is not empty");
    fix(&mut bc, p0, 0, 0.0);
    if dim == 3 {
        let p1 = *bottom
            .iter()
            .max_by(by_x)
            .expect("bottom face is not empty");
        fix(&mut bc, p0, 1, 0.0);
        fix(&mut bc, p1, 1, 0.0);
    }
    let dofs = DofMap::new(lattice.len(), dim, &bc)?;
    let intact = vec![true; model.n_bonds()];
    let k = assemble(&model, &dofs, &intact);
    let f = load_vector(&model, &dofs, &intact);
    let mut u_free = f;
    cholesky_updown::UpdatableCholesky::new(&k)
        .and_then(|mut chol| chol.solve_in_place(&mut u_free))
        .map_err(|e| FemError::Solver(e.to_string()))?;
    let u = full_displacement(&dofs, &u_free, 1.0);

    // Reaction on the top face: Σ over the top particles of (K u) along the axis.
    let mut is_top = vec![false; lattice.len()];
    for &p in &top {
        is_top[p as usize] = true;
    }
    let mut forces = vec![0.0; 2 * dpp];
    let mut reaction = 0.0;
    for (b, e) in model.elements().iter().enumerate() {
        let (ti, tj) = (is_top[e.i as usize], is_top[e.j as usize]);
        if ti || tj {
            element_forces(&model, &u, b, &mut forces);
            if ti {
                reaction += forces[axis];
            }
            if tj {
                reaction += forces[dpp + axis];
            }
        }
    }
    let section = if dim == 2 {
        lattice.extent[0] * material.thickness
    } else {
        lattice.extent[0] * lattice.extent[1]
    };
    let stress = reaction / section;
    let strain = delta / height;

    let mut lateral_strain = 0.0;
    for &(d, lo, hi) in lateral {
        let (lo, hi) = (lattice.face_particles(lo), lattice.face_particles(hi));
        if lo.is_empty() || hi.is_empty() {
            return Err(FemError::Calibration("empty side face".into()));
        }
        let width = mean_of(&hi, |p| x(p, d)) - mean_of(&lo, |p| x(p, d));
        let du = mean_of(&hi, |p| u[p * dpp + d]) - mean_of(&lo, |p| u[p * dpp + d]);
        lateral_strain += du / width / lateral.len() as f64;
    }
    Ok(TensionResult {
        young: stress / strain,
        poisson: -lateral_strain / strain,
        strain,
        lateral_strain,
        stress,
    })
}

/// The uniform-strain (Voigt) estimate of the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AffineEstimate {
    /// Normal stiffness density E_n = Σ k_n l² / V.
    pub normal_density: f64,
    /// α = Σ k_s l² / Σ k_n l².
    pub alpha: f64,
    pub young: f64,
    pub poisson: f64,
}

/// Computes the uniform-strain estimate of the module docs.
///
/// # Errors
///
/// The errors of [`BeamModel::new`]; [`FemError::Calibration`] if the lattice has no
/// bond of positive section.
pub fn affine_estimate(lattice: &Lattice, material: &Material) -> Result<AffineEstimate, FemError> {
    let model = BeamModel::new(lattice, material)?;
    let dim = lattice.dim as f64;
    let (mut kn, mut ks, mut vol) = (0.0, 0.0, 0.0);
    for e in model.elements() {
        let l2 = e.length * e.length;
        kn += e.axial * l2;
        ks += e.shear * l2;
        // E_b·A·l = k_n·l², so the spanned volume A·l/dim is k_n·l²/(E_b·dim).
        vol += e.axial * l2 / (material.young * dim);
    }
    if kn.is_nan() || kn <= 0.0 {
        return Err(FemError::Calibration("no bond of positive section".into()));
    }
    let e_n = kn / vol;
    let a = ks / kn;
    let (young, poisson) = if lattice.dim == 2 {
        (e_n * (1.0 + a) / (3.0 + a), (1.0 - a) / (3.0 + a))
    } else {
        (
            e_n * (2.0 + 3.0 * a) / (3.0 * (4.0 + a)),
            (1.0 - a) / (4.0 + a),
        )
    };
    Ok(AffineEstimate {
        normal_density: e_n,
        alpha: a,
        young,
        poisson,
    })
}

/// One row of [`inertia_table`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableRow {
    pub inertia_factor: f64,
    pub measured: TensionResult,
    pub estimate: AffineEstimate,
}

/// Measured and estimated `(E, ν)` for each inertia factor (other fields of `base` kept).
///
/// # Errors
///
/// Those of [`uniaxial_tension`] and [`affine_estimate`].
pub fn inertia_table(
    lattice: &Lattice,
    base: &Material,
    factors: &[f64],
) -> Result<Vec<TableRow>, FemError> {
    factors
        .iter()
        .map(|&f| {
            let m = Material {
                inertia_factor: f,
                ..*base
            };
            Ok(TableRow {
                inertia_factor: f,
                measured: uniaxial_tension(lattice, &m)?,
                estimate: affine_estimate(lattice, &m)?,
            })
        })
        .collect()
}

/// Search settings of [`calibrate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationOptions {
    /// Bracket of the inertia factor. Default `[1e-3, 1e2]`.
    pub inertia_range: (f64, f64),
    /// Stop when |ν − target| is below this. Default 1e-6.
    pub poisson_tolerance: f64,
    /// Maximum bisection steps. Default 60.
    pub max_iterations: usize,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        Self {
            inertia_range: (1e-3, 1e2),
            poisson_tolerance: 1e-6,
            max_iterations: 60,
        }
    }
}

/// Result of [`calibrate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// `base` with the calibrated `young` (E_b) and `inertia_factor`.
    pub material: Material,
    /// The tension test with the calibrated material.
    pub achieved: TensionResult,
    /// Tension tests run.
    pub evaluations: usize,
}

/// Finds `(E_b, inertia_factor)` such that [`uniaxial_tension`] on `lattice` gives
/// `(target_young, target_poisson)`; the other fields of `base` are kept.
///
/// # Errors
///
/// * [`FemError::Calibration`] if a target is not finite / `target_young <= 0`, if the
///   bracket is invalid, or if `target_poisson` lies outside the range
///   `[ν(f_max), ν(f_min)]` reachable on this lattice (the message gives the range);
/// * those of [`uniaxial_tension`].
pub fn calibrate(
    lattice: &Lattice,
    target_young: f64,
    target_poisson: f64,
    base: &Material,
    options: &CalibrationOptions,
) -> Result<Calibration, FemError> {
    if !(target_young.is_finite() && target_young > 0.0 && target_poisson.is_finite()) {
        return Err(FemError::Calibration(format!(
            "invalid target E = {target_young}, nu = {target_poisson}"
        )));
    }
    let (f_lo, f_hi) = options.inertia_range;
    if !(f_lo > 0.0 && f_hi > f_lo && f_hi.is_finite()) {
        return Err(FemError::Calibration(format!(
            "invalid inertia range {f_lo}..{f_hi}"
        )));
    }
    let mut evaluations = 0;
    let mut run = |f: f64| {
        evaluations += 1;
        uniaxial_tension(
            lattice,
            &Material {
                inertia_factor: f,
                ..*base
            },
        )
    };
    let (r_lo, r_hi) = (run(f_lo)?, run(f_hi)?);
    let (nu_max, nu_min) = (r_lo.poisson, r_hi.poisson);
    if !(target_poisson <= nu_max && target_poisson >= nu_min) {
        return Err(FemError::Calibration(format!(
            "target nu = {target_poisson} is outside the reachable range [{nu_min:.6}, {nu_max:.6}] \
             for inertia factors in [{f_lo}, {f_hi}]"
        )));
    }
    // ν decreases with f: keep ν(lo) ≥ target ≥ ν(hi).
    let (mut lo, mut hi) = (f_lo.ln(), f_hi.ln());
    let (mut best_f, mut best) =
        if (r_lo.poisson - target_poisson).abs() <= (r_hi.poisson - target_poisson).abs() {
            (f_lo, r_lo)
        } else {
            (f_hi, r_hi)
        };
    for _ in 0..options.max_iterations {
        if (best.poisson - target_poisson).abs() <= options.poisson_tolerance {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let f = mid.exp();
        let r = run(f)?;
        if (r.poisson - target_poisson).abs() < (best.poisson - target_poisson).abs() {
            (best_f, best) = (f, r);
        }
        if r.poisson > target_poisson {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let scale = target_young / best.young;
    let material = Material {
        young: base.young * scale,
        inertia_factor: best_f,
        ..*base
    };
    let achieved = TensionResult {
        young: best.young * scale,
        stress: best.stress * scale,
        ..best
    };
    Ok(Calibration {
        material,
        achieved,
        evaluations,
    })
}
