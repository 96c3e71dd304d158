//! Bond kinematics and the brittle breaking criterion of paper eq. \[1\].
//!
//! For bond ij with unit axis `n` (i → j) and length `l`:
//!
//! * longitudinal strain (small strain) `ε_ij = ((u_j − u_i)·n)/l`;
//! * relative rotation `|θ_i − θ_j|`: in 2D the absolute difference of the in-plane
//!   rotations; in 3D the Euclidean norm of the relative rotation vector `θ_i − θ_j`,
//!   which includes its component along `n` (torsion) and both components across `n`
//!   (bending in the two planes).
//!
//! The criterion (paper eq. \[1\], after Herrmann et al. 1990 and D'Addetta 2004) is
//! `P = (ε/ε_cr)² + |Δθ|/θ_cr ≥ 1`. Under the elastic-prediction algorithm (paper section
//! 2.2.2) the displacement is `λ·u^el`, so `P(λ) = aλ² + bλ` with `a = (ε/ε_cr)²`,
//! `b = |Δθ|/θ_cr`. [`CriterionMode::Exact`] returns the positive root of `P(λ) = 1`,
//! computed without cancellation as `λ = 2/(b + √(b² + 4a))`; [`CriterionMode::Linear`]
//! returns the paper's `α = 1/P(1)`, which is exact only when one of the two terms
//! vanishes or P is linear in the load. Both give `+∞` when `a = b = 0`.
//!
//! With strength disorder ([`crate::strength`]) bond `b` has the thresholds `x_b·ε_cr` and
//! `x_b·θ_cr`: [`PaperCriterion::scaled`] is its criterion, and it breaks at
//! `(ε/(x_b ε_cr))² + |Δθ|/(x_b θ_cr) ≥ 1`, e.g. in pure tension when its strain reaches
//! `x_b·ε_cr`.
//!
//! # References
//!
//! * H. J. Herrmann, A. Hansen, S. Roux (1989), "Fracture of disordered, elastic lattices
//!   in two dimensions", Phys. Rev. B 39, 637, DOI 10.1103/PhysRevB.39.637 (the beam
//!   criterion; the paper cites a 1990 paper of the same group).
//! * Gavoille, Delaplace, Rey (2009), EJCM 18, 647–667, eq. \[1\] and section 2.2.2.

use crate::{BeamModel, BreakingCriterion, DofMap};

/// Strain and relative-rotation magnitude of one bond.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondKinematics {
    /// Longitudinal strain ε_ij (positive in tension).
    pub strain: f64,
    /// |θ_i − θ_j| (2D) or ‖θ_i − θ_j‖₂ (3D).
    pub rotation: f64,
}

#[inline]
fn kinematics_with(model: &BeamModel, bond: usize, value: impl Fn(usize) -> f64) -> BondKinematics {
    let e = model.element(bond);
    let dpp = model.dofs_per_particle();
    let (gi, gj) = (e.i as usize * dpp, e.j as usize * dpp);
    let dim = model.dim();
    let mut du_n = 0.0;
    for d in 0..dim {
        du_n += (value(gj + d) - value(gi + d)) * e.n[d];
    }
    let rotation = if dim == 2 {
        (value(gi + 2) - value(gj + 2)).abs()
    } else {
        let mut s = 0.0;
        for d in 3..6 {
            let t = value(gi + d) - value(gj + d);
            s += t * t;
        }
        s.sqrt()
    };
    BondKinematics {
        strain: du_n / e.length,
        rotation,
    }
}

/// Kinematics of bond `bond` from the full displacement `u_full` (all dofs).
///
/// # Panics
///
/// If `bond` is out of range or `u_full.len() != n_dofs`.
#[track_caller]
pub fn bond_kinematics(model: &BeamModel, u_full: &[f64], bond: usize) -> BondKinematics {
    assert_eq!(u_full.len(), model.n_dofs(), "u_full has the wrong length");
    kinematics_with(model, bond, |g| u_full[g])
}

/// Kinematics of bond `bond` from the free solution `u_free` and the prescribed values
/// of `dofmap` (scale 1), without building the full displacement.
///
/// # Panics
///
/// If `bond` is out of range, `dofmap` does not match the model or
/// `u_free.len() != n_free`.
#[track_caller]
pub fn bond_kinematics_free(
    model: &BeamModel,
    dofmap: &DofMap,
    u_free: &[f64],
    bond: usize,
) -> BondKinematics {
    assert_eq!(
        dofmap.n_dofs(),
        model.n_dofs(),
        "dof map does not match the model"
    );
    assert_eq!(u_free.len(), dofmap.n_free, "u_free has the wrong length");
    kinematics_with(model, bond, |g| dofmap.value(g, u_free))
}

/// How far one bond's kinematics can move per unit energy norm of a displacement change:
/// `|δε| ≤ strain·‖δu‖_K` and `|δ|Δθ|| ≤ rotation·‖δu‖_K` for every `δu` and every
/// stiffness `K ⪰ K_e` (the assembled stiffness of a lattice in which the beam is intact
/// dominates the beam's own matrix; Dirichlet elimination and pinning keep that).
///
/// Both measures vanish on the rigid-body modes of the element, so the bound is
/// `√(gᵀ K_e⁺ g)` for the row `g` of the measure (Cauchy–Schwarz in the `K_e` inner
/// product). The element's modes decouple in its local axes, giving closed forms:
/// axial `ε = δ/L` against `EA/L`: `strain = 1/(L·√(EA/L))`; a relative rotation
/// bends the beam uniformly (`M = EI·Δθ/L`) or twists it (`T = GJ·Δθ/L`):
/// `rotation = √(L/EI)` in 2D and `√max(L/EI, L/GJ)` in 3D (one energy budget shared by
/// the three components bounds their norm by the most compliant one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicSensitivity {
    /// Bound on `|δε|` per unit `‖δu‖_K`.
    pub strain: f64,
    /// Bound on the change of the relative-rotation magnitude per unit `‖δu‖_K`.
    pub rotation: f64,
}

/// [`KinematicSensitivity`] of beam `bond`.
///
/// # Panics
///
/// If `bond` is out of range.
pub fn kinematic_sensitivity(model: &BeamModel, bond: usize) -> KinematicSensitivity {
    let e = model.element(bond);
    // bend_near = 4EI/L, torsion = GJ/L.
    let bending = 4.0 / e.bend_near;
    let compliance = if model.dim() == 2 {
        bending
    } else {
        bending.max(1.0 / e.torsion)
    };
    KinematicSensitivity {
        strain: 1.0 / (e.length * e.axial.sqrt()),
        rotation: compliance.sqrt(),
    }
}

/// How [`PaperCriterion`] turns P into a critical load factor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum CriterionMode {
    /// The positive root of `aλ² + bλ = 1`.
    Exact,
    /// The paper's `α = 1/P`.
    Linear,
}

/// Which axial strains count in [`PaperCriterion`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AxialRule {
    /// The paper's eq. \[1\]: `(ε/ε_cr)²`, compression like tension.
    #[default]
    Paper,
    /// Only tension: `(max(ε, 0)/ε_cr)²`. A beam in compression breaks only by its
    /// rotation term, as the tension-only lattice rules do (Schlangen & van Mier 1992,
    /// Schlangen & Garboczi 1997, who let only tensile stress break a beam), for
    /// specimens where compression dominates (a Brazilian disc under its strips).
    Tension,
}

/// Paper eq. \[1\]: `P = (ε/ε_cr)² + |Δθ|/θ_cr` ([`AxialRule::Paper`]), or with only the
/// tensile strain counted ([`AxialRule::Tension`]). Under a load `λ > 0` both terms scale
/// with `λ` (the tensile part of `λε` is `λ max(ε, 0)`), so the critical factor is exact for
/// either rule.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PaperCriterion {
    pub eps_cr: f64,
    pub theta_cr: f64,
    pub mode: CriterionMode,
    #[serde(default)]
    pub axial: AxialRule,
}

impl PaperCriterion {
    /// The criterion with the critical values of `material`.
    pub fn from_material(material: &crate::Material, mode: CriterionMode) -> Self {
        Self {
            eps_cr: material.eps_cr,
            theta_cr: material.theta_cr,
            mode,
            axial: AxialRule::Paper,
        }
    }

    /// The criterion of a bond whose thresholds are `factor` times these: `factor·ε_cr`,
    /// `factor·θ_cr`, the same mode (strength disorder, [`crate::strength`]). A factor of 1
    /// gives `self` bit for bit.
    ///
    /// # Example
    ///
    /// ```
    /// use beam_fem::{AxialRule, BreakingCriterion, CriterionMode, PaperCriterion};
    /// let c = PaperCriterion { eps_cr: 1e-3, theta_cr: 1e-2, mode: CriterionMode::Exact, axial: AxialRule::Paper };
    /// // A bond 20 % stronger breaks in pure tension at a strain of 1.2e-3.
    /// let strong = c.scaled(1.2);
    /// assert_eq!(strong.value(1.2 * 1e-3, 0.0), 1.0);
    /// assert!(strong.value(1.1e-3, 0.0) < 1.0);
    /// ```
    #[inline]
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            eps_cr: self.eps_cr * factor,
            theta_cr: self.theta_cr * factor,
            mode: self.mode,
            axial: self.axial,
        }
    }

    #[inline]
    fn terms(&self, strain: f64, rotation: f64) -> (f64, f64) {
        let counted = match self.axial {
            AxialRule::Paper => strain,
            AxialRule::Tension => strain.max(0.0),
        };
        let r = counted / self.eps_cr;
        (r * r, rotation.abs() / self.theta_cr)
    }
}

impl BreakingCriterion for PaperCriterion {
    #[inline]
    fn value(&self, strain: f64, rotation: f64) -> f64 {
        let (a, b) = self.terms(strain, rotation);
        a + b
    }

    #[inline]
    fn critical_factor(&self, strain: f64, rotation: f64) -> f64 {
        let (a, b) = self.terms(strain, rotation);
        match self.mode {
            // a = b = 0 gives 2/0 = +inf.
            CriterionMode::Exact => 2.0 / (b + (b * b + 4.0 * a).sqrt()),
            CriterionMode::Linear => 1.0 / (a + b),
        }
    }
}

/// The elastic-prediction search (paper section 2.2.2, step 3): the intact bond with the
/// smallest critical factor λ under the unit solution `u_free` (prescribed values at
/// scale 1), as `(bond index, λ)`. Ties go to the lowest bond index; NaN factors are never
/// selected. `None` when no intact bond has a finite factor.
///
/// # Panics
///
/// If `dofmap` does not match the model, `u_free.len() != n_free` or
/// `intact.len() != n_bonds`.
///
/// # Example
///
/// ```
/// use beam_fem::{critical_factors, AxialRule, BreakingCriterion, CriterionMode, PaperCriterion};
/// let c = PaperCriterion { eps_cr: 1e-3, theta_cr: 1e-2, mode: CriterionMode::Exact, axial: AxialRule::Paper };
/// let lambda = c.critical_factor(1e-4, 1e-3);
/// assert!((c.value(1e-4 * lambda, 1e-3 * lambda) - 1.0).abs() < 1e-12);
/// ```
#[track_caller]
pub fn critical_factors(
    model: &BeamModel,
    dofmap: &DofMap,
    u_free: &[f64],
    intact: &[bool],
    criterion: &dyn BreakingCriterion,
) -> Option<(usize, f64)> {
    assert_eq!(
        dofmap.n_dofs(),
        model.n_dofs(),
        "dof map does not match the model"
    );
    assert_eq!(u_free.len(), dofmap.n_free, "u_free has the wrong length");
    assert_eq!(
        intact.len(),
        model.n_bonds(),
        "intact must have one flag per bond"
    );
    let mut best: Option<(usize, f64)> = None;
    for (b, &ok) in intact.iter().enumerate() {
        if !ok {
            continue;
        }
        let k = kinematics_with(model, b, |g| dofmap.value(g, u_free));
        let lambda = criterion.critical_factor(k.strain, k.rotation);
        if lambda < best.map_or(f64::INFINITY, |(_, l)| l) {
            best = Some((b, lambda));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper(mode: CriterionMode) -> PaperCriterion {
        PaperCriterion {
            eps_cr: 1e-3,
            theta_cr: 1e-2,
            mode,
            axial: AxialRule::Paper,
        }
    }

    /// A bond of factor x in pure tension (or pure rotation) reaches P = 1 exactly when its
    /// strain is x·ε_cr (its rotation x·θ_cr), and not one ulp before; its critical load
    /// factor under a unit strain s is x·ε_cr/s.
    #[test]
    fn a_bond_of_factor_x_breaks_when_its_strain_reaches_x_eps_cr() {
        let base = paper(CriterionMode::Exact);
        for x in [0.37, 0.8, 1.0, 1.25, 3.5] {
            let c = base.scaled(x);
            let eps = x * base.eps_cr;
            assert_eq!(c.value(eps, 0.0), 1.0, "x = {x}");
            assert!(c.value(eps * (1.0 - f64::EPSILON), 0.0) < 1.0, "x = {x}");
            assert!(
                c.value(eps * (1.0 + 2.0 * f64::EPSILON), 0.0) > 1.0,
                "x = {x}"
            );
            assert!(
                c.value(-eps * (1.0 - f64::EPSILON), 0.0) < 1.0,
                "x = {x}, compression"
            );
            let theta = x * base.theta_cr;
            assert_eq!(c.value(0.0, theta), 1.0, "x = {x}");
            assert!(c.value(0.0, theta * (1.0 - f64::EPSILON)) < 1.0, "x = {x}");
            for s in [1e-6, 3e-5, 2e-4] {
                let lambda = c.critical_factor(s, 0.0);
                let want = eps / s;
                assert!(
                    (lambda - want).abs() <= 4.0 * f64::EPSILON * want,
                    "x = {x}, s = {s}"
                );
            }
        }
        // Factor 1 is the undisordered criterion, bit for bit.
        assert_eq!(base.scaled(1.0), base);
    }

    /// The tension rule drops the strain term of a shortened beam and keeps everything
    /// else: a compressed beam breaks by its rotation alone, a stretched one as in eq. [1].
    #[test]
    fn the_tension_rule_counts_only_tensile_strain() {
        for mode in [CriterionMode::Exact, CriterionMode::Linear] {
            let paper = paper(mode);
            let tension = PaperCriterion {
                axial: AxialRule::Tension,
                ..paper
            };
            // Pure compression: never breaks; the paper's rule breaks it as tension.
            assert_eq!(tension.critical_factor(-2e-4, 0.0), f64::INFINITY);
            assert_eq!(
                paper.critical_factor(-2e-4, 0.0),
                paper.critical_factor(2e-4, 0.0)
            );
            // Compression and rotation: the rotation term alone, θ_cr/|θ|.
            let lambda = tension.critical_factor(-2e-4, 4e-3);
            assert!((lambda - 1e-2 / 4e-3).abs() <= 4.0 * f64::EPSILON * lambda);
            assert!(paper.critical_factor(-2e-4, 4e-3) < lambda);
            // Tension: the same bits as eq. [1].
            for (strain, rotation) in [(2e-4, 0.0), (1e-4, 3e-3), (0.0, 1e-3)] {
                assert_eq!(
                    tension.critical_factor(strain, rotation),
                    paper.critical_factor(strain, rotation)
                );
                assert_eq!(
                    tension.value(strain, rotation),
                    paper.value(strain, rotation)
                );
            }
            assert_eq!(tension.value(-5e-4, 1e-3), 0.1);
        }
    }

    /// The exact critical factor is homogeneous: scaling both thresholds by x scales the
    /// root of aλ² + bλ = 1 by x, whatever the mix of strain and rotation.
    #[test]
    fn scaling_the_thresholds_scales_the_exact_critical_factor() {
        let base = paper(CriterionMode::Exact);
        for (strain, rotation) in [(1e-4, 0.0), (0.0, 3e-3), (2e-4, 1e-3), (-5e-5, 4e-4)] {
            let lambda = base.critical_factor(strain, rotation);
            for x in [0.5, 0.9, 1.7] {
                let scaled = base.scaled(x).critical_factor(strain, rotation);
                let want = x * lambda;
                assert!(
                    (scaled - want).abs() <= 4.0 * f64::EPSILON * want,
                    "({strain}, {rotation}), x = {x}: {scaled} vs {want}"
                );
                // At that load the bond is exactly at its (scaled) threshold.
                let p = base.scaled(x).value(scaled * strain, scaled * rotation);
                assert!((p - 1.0).abs() <= 8.0 * f64::EPSILON, "P = {p}");
            }
        }
        // The linear mode keeps its 1/P with the scaled thresholds.
        let linear = paper(CriterionMode::Linear).scaled(2.0);
        let p = (1e-4f64 / 2e-3).powi(2) + 1e-3 / 2e-2;
        let alpha = linear.critical_factor(1e-4, 1e-3);
        assert!((alpha - 1.0 / p).abs() <= 4.0 * f64::EPSILON / p);
    }
}
