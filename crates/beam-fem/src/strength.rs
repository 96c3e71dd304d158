//! Strength disorder: a random factor per bond on the breaking thresholds of eq. \[1\].
//!
//! With the same thresholds for every beam, the geometric disorder of the Voronoi lattice
//! is the only source of heterogeneity, and the crack follows the stress concentrations
//! alone. Quasi-brittle materials also scatter in local strength. Bond `b` then gets a
//! factor `x_b > 0` on both thresholds, `ε_cr·x_b` and `θ_cr·x_b`
//! ([`crate::PaperCriterion::scaled`]): one factor for both keeps their ratio, which decides
//! whether strain or rotation dominates the criterion, and makes the critical load factor of
//! the exact criterion `x_b` times that of the undisordered bond (`P` is homogeneous in
//! `(λ, x)`: `aλ²/x² + bλ/x = 1` has the root `x·λ₁` when `λ₁` solves `aλ² + bλ = 1`).
//!
//! Two laws of unit mean ([`StrengthLaw`]):
//!
//! * **uniform** on `[1 − a, 1 + a]`, `0 ≤ a < 1`: variance `a²/3`;
//! * **Weibull** of modulus `m`, scaled to unit mean: `P(x_b ≤ x) = 1 − exp(−(x/s)^m)` with
//!   `s = 1/Γ(1 + 1/m)`; variance `Γ(1 + 2/m)/Γ(1 + 1/m)² − 1`. A small `m` is a wide
//!   scatter with many weak bonds; `m` of 5 to 12 is typical of concrete and ceramics.
//!
//! Factors are drawn by [`strength_factors`], one per bond in bond order, so the factor of a
//! bond depends only on the seed and its index, never on a thread count.
//!
//! # Commentary
//!
//! The stream is `ChaCha8Rng::seed_from_u64(seed)` on stream [`STRENGTH_STREAM`] (1): the
//! lattice's nuclei use stream 0 of the same generator, so a strength seed equal to the
//! mesh's seed still gives draws independent of the nuclei. Each bond takes one `u64` `k`
//! and `u = (⌊k/2¹²⌋ + ½)·2⁻⁵²`, exact in f64 and in the open interval `(0, 1)`: the
//! inverse distribution functions `1 − a + 2au` and `s·(−ln(1 − u))^{1/m}` are then finite
//! and positive, never the end points. Weibull moduli below [`MIN_WEIBULL_MODULUS`] are
//! refused: at `m = 0.1` the factors already span 10⁻¹⁶⁶ to 10⁹, and at `m = 0.05` the
//! smallest ones underflow to zero, a bond with no strength.
//!
//! Γ is Lanczos' approximation with `g = 7` and nine coefficients (relative error about
//! 10⁻¹⁵ for the arguments used here, between 1 and 21).
//!
//! # References
//!
//! * W. Weibull (1951), "A statistical distribution function of wide applicability",
//!   J. Appl. Mech. 18, 293–297, DOI 10.1115/1.4010337.
//! * H. J. Herrmann, A. Hansen, S. Roux (1989), "Fracture of disordered, elastic lattices
//!   in two dimensions", Phys. Rev. B 39, 637, DOI 10.1103/PhysRevB.39.637 (random
//!   thresholds of the beam criterion).
//! * C. Lanczos (1964), "A precision approximation of the gamma function", SIAM J. Numer.
//!   Anal. Ser. B 1, 86–96, DOI 10.1137/0701008.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::FemError;

/// The ChaCha stream of the strength factors (the nuclei of `lattice_mesh` use stream 0).
pub const STRENGTH_STREAM: u64 = 1;

/// Smallest accepted Weibull modulus (see the module's commentary).
pub const MIN_WEIBULL_MODULUS: f64 = 0.1;

/// The distribution of the per-bond strength factors; both have mean 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StrengthLaw {
    /// Uniform on `[1 − amplitude, 1 + amplitude]`, `0 ≤ amplitude < 1`.
    Uniform { amplitude: f64 },
    /// Weibull of modulus `modulus ≥` [`MIN_WEIBULL_MODULUS`], scale `1/Γ(1 + 1/modulus)`.
    Weibull { modulus: f64 },
}

impl StrengthLaw {
    /// Checks the law's parameter.
    ///
    /// # Errors
    ///
    /// [`FemError::InvalidMaterial`], naming `amplitude` or `modulus`, when the amplitude
    /// is not in `[0, 1)` or the modulus not a finite number of at least
    /// [`MIN_WEIBULL_MODULUS`] (NaN included).
    pub fn validate(&self) -> Result<(), FemError> {
        match *self {
            Self::Uniform { amplitude } if !(0.0..1.0).contains(&amplitude) => Err(
                FemError::InvalidMaterial(format!("amplitude = {amplitude} must be in [0, 1)")),
            ),
            Self::Weibull { modulus }
                if !(modulus.is_finite() && modulus >= MIN_WEIBULL_MODULUS) =>
            {
                Err(FemError::InvalidMaterial(format!(
                    "modulus = {modulus} must be finite and at least {MIN_WEIBULL_MODULUS}"
                )))
            }
            _ => Ok(()),
        }
    }

    /// The factor of quantile `u ∈ (0, 1)`: the inverse of the law's distribution function.
    ///
    /// # Example
    ///
    /// ```
    /// use beam_fem::StrengthLaw;
    /// let uniform = StrengthLaw::Uniform { amplitude: 0.2 };
    /// assert_eq!(uniform.quantile(0.5), 1.0);
    /// // Weibull of modulus 1 is the exponential law of mean 1: its median is ln 2.
    /// let exponential = StrengthLaw::Weibull { modulus: 1.0 };
    /// assert!((exponential.quantile(0.5) - 2f64.ln()).abs() < 1e-15);
    /// ```
    pub fn quantile(&self, u: f64) -> f64 {
        match *self {
            Self::Uniform { amplitude } => 1.0 + amplitude * (2.0 * u - 1.0),
            // P(x ≤ s·(−ln(1 − u))^{1/m}) = u; 1 − u has the law of u, and u < 1 keeps the
            // logarithm's argument away from 1 at the low end.
            Self::Weibull { modulus } => {
                (-(1.0 - u).ln()).powf(1.0 / modulus) / gamma(1.0 + 1.0 / modulus)
            }
        }
    }
}

/// One strength factor per bond, in bond order, from the stream of `seed` (see the module
/// docs): the same `(law, seed, n_bonds)` gives the same bits on every platform, and the
/// first `n` factors do not depend on `n_bonds ≥ n`.
///
/// # Panics
///
/// If `law` does not pass [`StrengthLaw::validate`].
///
/// # Example
///
/// ```
/// use beam_fem::{strength_factors, StrengthLaw};
/// let law = StrengthLaw::Uniform { amplitude: 0.3 };
/// let x = strength_factors(&law, 7, 1000);
/// assert!(x.iter().all(|&x| 0.7 < x && x < 1.3));
/// assert_eq!(x[..10], strength_factors(&law, 7, 10)[..]);
/// ```
#[track_caller]
pub fn strength_factors(law: &StrengthLaw, seed: u64, n_bonds: usize) -> Vec<f64> {
    if let Err(e) = law.validate() {
        panic!("strength law: {e}");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STRENGTH_STREAM);
    let scale = 2f64.powi(-52);
    (0..n_bonds)
        .map(|_| {
            let u = ((rng.next_u64() >> 12) as f64 + 0.5) * scale;
            law.quantile(u)
        })
        .collect()
}

/// Lanczos coefficients for `g = 7`, nine terms.
const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// The gamma function Γ(x) for `x > 0` (Lanczos, `g = 7`; reflection below ½). Used for the
/// scale of the Weibull law; accurate to about 10⁻¹⁵ relative below 20, a little less
/// towards the overflow at 171.6.
///
/// # Example
///
/// ```
/// use beam_fem::strength::gamma;
/// assert!((gamma(5.0) - 24.0).abs() < 1e-13);
/// assert!((gamma(0.5) - std::f64::consts::PI.sqrt()).abs() < 1e-14);
/// ```
pub fn gamma(x: f64) -> f64 {
    use std::f64::consts::PI;
    if x < 0.5 {
        return PI / ((PI * x).sin() * gamma(1.0 - x));
    }
    let z = x - 1.0;
    let series = LANCZOS[1..]
        .iter()
        .enumerate()
        .fold(LANCZOS[0], |s, (i, &c)| s + c / (z + (i + 1) as f64));
    let t = z + 7.5;
    // t^(z+½)·e^(−t) in two halves, so that the power does not overflow before Γ does.
    let half = t.powf(0.5 * (z + 0.5));
    (2.0 * PI).sqrt() * half * (half * (-t).exp()) * series
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_matches_factorials_and_half_integers() {
        let mut factorial = 1.0;
        for n in 1..=20 {
            let g = gamma(n as f64);
            assert!((g - factorial).abs() <= 1e-14 * factorial, "Γ({n}) = {g}");
            factorial *= n as f64;
        }
        // Γ(n + ½) = (2n)! √π / (4ⁿ n!).
        let sqrt_pi = std::f64::consts::PI.sqrt();
        let mut half = sqrt_pi;
        for n in 0..15 {
            let x = n as f64 + 0.5;
            assert!((gamma(x) - half).abs() <= 1e-14 * half, "Γ({x})");
            half *= x;
        }
        // Γ(1/3), Γ(1/6) (Abramowitz & Stegun 6.1.10 values) and Γ(170) without overflow.
        assert!((gamma(1.0 / 3.0) - 2.678_938_534_707_747_6).abs() < 1e-14);
        assert!((gamma(1.0 / 6.0) - 5.566_316_001_780_235).abs() < 1e-13);
        let ln170: f64 = (1..170).map(|k| (k as f64).ln()).sum();
        assert!((gamma(170.0).ln() - ln170).abs() < 1e-11);
    }

    #[test]
    fn bad_parameters_are_named() {
        for (law, needle) in [
            (StrengthLaw::Uniform { amplitude: 1.0 }, "amplitude"),
            (StrengthLaw::Uniform { amplitude: -0.1 }, "amplitude"),
            (
                StrengthLaw::Uniform {
                    amplitude: f64::NAN,
                },
                "amplitude",
            ),
            (StrengthLaw::Weibull { modulus: 0.0 }, "modulus"),
            (StrengthLaw::Weibull { modulus: 0.05 }, "modulus"),
            (StrengthLaw::Weibull { modulus: f64::NAN }, "modulus"),
            (
                StrengthLaw::Weibull {
                    modulus: f64::INFINITY,
                },
                "modulus",
            ),
        ] {
            let msg = law.validate().unwrap_err().to_string();
            assert!(msg.contains(needle), "{law:?}: {msg}");
        }
        StrengthLaw::Uniform { amplitude: 0.0 }.validate().unwrap();
        StrengthLaw::Weibull {
            modulus: MIN_WEIBULL_MODULUS,
        }
        .validate()
        .unwrap();
    }

    /// The extreme quantiles the stream can give stay finite and positive at the smallest
    /// modulus, and a zero amplitude gives exactly 1.
    #[test]
    fn extreme_quantiles_are_positive_and_finite() {
        let (low, high) = (0.5 * 2f64.powi(-52), 1.0 - 0.5 * 2f64.powi(-52));
        for modulus in [MIN_WEIBULL_MODULUS, 1.0, 6.0, 1e6] {
            let law = StrengthLaw::Weibull { modulus };
            for u in [low, high] {
                let x = law.quantile(u);
                assert!(x.is_normal() && x > 0.0, "m = {modulus}, u = {u}: {x}");
            }
        }
        let flat = StrengthLaw::Uniform { amplitude: 0.0 };
        assert!(strength_factors(&flat, 3, 100).iter().all(|&x| x == 1.0));
    }

    #[test]
    fn another_seed_gives_other_factors() {
        let law = StrengthLaw::Weibull { modulus: 6.0 };
        let (a, b) = (strength_factors(&law, 1, 50), strength_factors(&law, 2, 50));
        assert_eq!(a, strength_factors(&law, 1, 50));
        assert!(a.iter().zip(&b).all(|(x, y)| x != y));
    }
}
