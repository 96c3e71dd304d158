//! Run configuration: the box problem, material, boundary conditions, loading
//! algorithm and solver, as read from a TOML file or built from the paper's defaults.
//!
//! The three built-in problems reproduce the paper's benchmarks (section 2.3):
//! P0 (64×64 2D tension), PA (800×100 2D three-point bend) and PB (40³ 3D tension).
//! Any other box problem is a TOML file of the same shape (`crack run --config F.toml`);
//! `crack config --problem p0` prints a complete example.
//!
//! A `[geometry]` section ([`lattice_mesh::Shape`]) cuts the specimen from the box: the
//! union of its `union` primitives minus the union of its `difference` primitives; a
//! condition may select particles geometrically ([`Selection`]: `near_point`,
//! `near_plane`, `near_segment`, `inside`). `data/configs/l-panel.toml`,
//! `brazilian-disc.toml` and `notched-beam-3d.toml` are examples.
//!
//! A configuration may add pre-cuts, `[[notch]]` tables ([`NotchConfig`]): in 2D a segment,
//! `from = [x, y]` and `to = [x, y]` ([`SegmentNotch`]); in 3D a rectangle,
//! `corner = [x, y, z]` and `edges = [[ax, ay, az], [bx, by, bz]]` ([`RectangleNotch`]).
//! Every bond whose two nuclei a notch separates is left out of the lattice before the run,
//! so the cut is a slit of one bond's width whatever the mesh. `data/configs/notched.toml`
//! (2D) and `data/configs/notched-3d.toml` (3D) are examples.
//!
//! The material may scatter in strength: `strength_disorder` in `[material]`
//! ([`StrengthDisorder`], off by default) multiplies both breaking thresholds of each bond
//! by a random factor of mean 1, uniform or Weibull:
//!
//! ```toml
//! [material]
//! # ...
//! strength_disorder = { law = "uniform", amplitude = 0.2, seed = 7 }
//! # or: strength_disorder = { law = "weibull", modulus = 6.0 }  (seed: problem.seed)
//! ```
//!
//! # Commentary
//! The paper gives neither the beam material nor the breaking thresholds. Our defaults
//! use a normalised beam modulus (E_b = 1) and thresholds for which strain dominates the
//! criterion in tension (ε_cr = 1e-3, θ_cr = 1e-2); the crack path depends on their ratio,
//! the critical load factors scale with them.

use std::path::Path;

use lattice_mesh::{Primitive, Shape};
use serde::{Deserialize, Serialize};

/// Everything a run needs besides the output path.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    pub problem: ProblemConfig,
    pub material: MaterialConfig,
    /// Dirichlet conditions; those with a non-zero value form the loaded set.
    pub boundary: Vec<BoundaryCondition>,
    #[serde(default)]
    pub loading: LoadingConfig,
    /// Pre-cuts whose bonds are removed before the run (none by default).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notch: Vec<NotchConfig>,
    /// The specimen's shape in the box (the whole box by default; see
    /// [`lattice_mesh::Shape`]).
    #[serde(default, skip_serializing_if = "Shape::is_box")]
    pub geometry: Shape,
}

/// The box lattice (see `lattice_mesh::BoxSpec`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemConfig {
    pub name: String,
    pub dim: usize,
    /// Cells per axis (2 or 3 entries).
    pub cells: Vec<u32>,
    #[serde(default = "one")]
    pub h: f64,
    #[serde(default = "one")]
    pub disorder: f64,
    #[serde(default = "default_seed")]
    pub seed: u64,
}

/// Beam material. Either `inertia_factor` is given, or `target_young` and
/// `target_poisson` (then E_b and the inertia factor come from the calibration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    #[serde(default = "one")]
    pub young: f64,
    #[serde(default)]
    pub inertia_factor: Option<f64>,
    #[serde(default)]
    pub target_young: Option<f64>,
    #[serde(default)]
    pub target_poisson: Option<f64>,
    pub eps_cr: f64,
    pub theta_cr: f64,
    #[serde(default = "one")]
    pub thickness: f64,
    /// Use the paper's α = 1/P instead of the exact critical factor of eq. \[1\].
    #[serde(default)]
    pub linear_criterion: bool,
    /// A random factor per bond on `eps_cr` and `theta_cr` (none by default: every bond has
    /// the thresholds above).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strength_disorder: Option<StrengthDisorder>,
    /// Which axial strains count in eq. \[1\]: `"paper"` (the default, compression like
    /// tension) or `"tension"` (only tensile strain; see [`beam_fem::AxialRule`]).
    #[serde(default, skip_serializing_if = "is_paper_rule")]
    pub breaking: beam_fem::AxialRule,
}

fn is_paper_rule(rule: &beam_fem::AxialRule) -> bool {
    *rule == beam_fem::AxialRule::Paper
}

impl MaterialConfig {
    /// The material of the built-in problems of dimension `dim` (see the module's
    /// commentary).
    pub fn builtin(dim: usize) -> Self {
        Self {
            young: 1.0,
            inertia_factor: Some(default_inertia_factor(dim)),
            target_young: None,
            target_poisson: None,
            eps_cr: 1e-3,
            theta_cr: 1e-2,
            thickness: 1.0,
            linear_criterion: false,
            strength_disorder: None,
            breaking: beam_fem::AxialRule::Paper,
        }
    }
}

/// Strength disorder: bond `b`'s thresholds are `x_b·eps_cr` and `x_b·theta_cr`, with `x_b`
/// drawn from `law` (mean 1) by [`beam_fem::strength_factors`] in the order of the
/// generated lattice's bonds, before the notches are cut (so a notch changes no other
/// bond's factor).
///
/// In TOML a table with the key `law` and the law's parameter, and an optional `seed`:
/// `{ law = "uniform", amplitude = a }` (`0 ≤ a < 1`, factors in `[1 − a, 1 + a]`) or
/// `{ law = "weibull", modulus = m }` (`m ≥ 0.1`, scaled to mean 1).
///
/// # Example
///
/// ```
/// use beam_fem::StrengthLaw;
/// use crack_driver::config::{RunConfig, StrengthDisorder};
///
/// let mut text = RunConfig::builtin("p0").unwrap().to_toml();
/// text = text.replace(
///     "linear_criterion = false",
///     "linear_criterion = false\nstrength_disorder = { law = \"weibull\", modulus = 6 }",
/// );
/// let c: RunConfig = toml::from_str(&text).unwrap();
/// let d = c.material.strength_disorder.unwrap();
/// assert_eq!(d, StrengthDisorder { law: StrengthLaw::Weibull { modulus: 6.0 }, seed: None });
/// assert_eq!(d.seed_or(c.problem.seed), 1);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "DisorderTable", into = "DisorderTable")]
pub struct StrengthDisorder {
    /// The distribution of the factors.
    pub law: beam_fem::StrengthLaw,
    /// Seed of the factors' stream; `None`: `problem.seed` (after any `--seed`).
    pub seed: Option<u64>,
}

impl StrengthDisorder {
    /// The seed of the factors when the problem's seed is `problem_seed`.
    pub fn seed_or(&self, problem_seed: u64) -> u64 {
        self.seed.unwrap_or(problem_seed)
    }
}

/// The TOML form of a [`StrengthDisorder`], read as a struct so that an unknown key, a
/// missing parameter or one of the other law is an error that names it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DisorderTable {
    law: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    amplitude: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    modulus: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    seed: Option<u64>,
}

impl TryFrom<DisorderTable> for StrengthDisorder {
    type Error = String;

    fn try_from(t: DisorderTable) -> Result<Self, String> {
        use beam_fem::StrengthLaw::{Uniform, Weibull};
        let field = "material.strength_disorder";
        let law = match (t.law.as_str(), t.amplitude, t.modulus) {
            ("uniform", Some(amplitude), None) => Uniform { amplitude },
            ("weibull", None, Some(modulus)) => Weibull { modulus },
            ("uniform", None, _) => {
                return Err(format!("{field}: law `uniform` needs `amplitude`"));
            }
            ("weibull", _, None) => return Err(format!("{field}: law `weibull` needs `modulus`")),
            ("uniform", _, Some(_)) => {
                return Err(format!(
                    "{field}: `modulus` is a parameter of `weibull`, not `uniform`"
                ));
            }
            ("weibull", Some(_), _) => {
                return Err(format!(
                    "{field}: `amplitude` is a parameter of `uniform`, not `weibull`"
                ));
            }
            (other, _, _) => {
                return Err(format!(
                    "{field}.law = `{other}`: unknown law (expected `uniform` or `weibull`)"
                ));
            }
        };
        Ok(Self { law, seed: t.seed })
    }
}

impl From<StrengthDisorder> for DisorderTable {
    fn from(d: StrengthDisorder) -> Self {
        let (law, amplitude, modulus) = match d.law {
            beam_fem::StrengthLaw::Uniform { amplitude } => ("uniform", Some(amplitude), None),
            beam_fem::StrengthLaw::Weibull { modulus } => ("weibull", None, Some(modulus)),
        };
        Self {
            law: law.into(),
            amplitude,
            modulus,
            seed: d.seed,
        }
    }
}

/// Which particles a condition applies to: a table with exactly one of the keys `face`,
/// `nearest`, `near_point`, `near_plane`, `near_segment` and `inside`. The geometric
/// selectors test the particles' nuclei, the boundary included.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", try_from = "SelectionTable")]
pub enum Selection {
    /// Every particle whose cell touches the named face of the box (`xmin`, `ymax`, ...).
    Face(String),
    /// The `count` particles of `face` nearest to `point` (ties: lower index).
    Nearest {
        face: Option<String>,
        point: Vec<f64>,
        count: usize,
    },
    /// The particles within `distance` of `point`.
    NearPoint { point: Vec<f64>, distance: f64 },
    /// The particles within `distance` of the plane (2D: line) through `point` normal to
    /// `normal`.
    NearPlane {
        point: Vec<f64>,
        normal: Vec<f64>,
        distance: f64,
    },
    /// The particles within `distance` of the segment `from`–`to`.
    NearSegment {
        from: Vec<f64>,
        to: Vec<f64>,
        distance: f64,
    },
    /// The particles inside a primitive (`{ type = "box", min = […], max = […] }`, …).
    Inside(Primitive),
}

impl Selection {
    /// Moves the selection with a box whose axis `d` is scaled by `ratio[d]`: the points
    /// of `nearest` per axis, the geometric selectors (only used with one ratio for every
    /// axis) by `ratio[0]`.
    pub fn scale(&mut self, ratio: &[f64]) {
        let r = ratio[0];
        let mul = |p: &mut Vec<f64>| p.iter_mut().for_each(|v| *v *= r);
        match self {
            Self::Face(_) => {}
            Self::Nearest { point, .. } => {
                for (v, q) in point.iter_mut().zip(ratio) {
                    *v *= q;
                }
            }
            Self::NearPoint { point, distance }
            | Self::NearPlane {
                point, distance, ..
            } => {
                mul(point);
                *distance *= r;
            }
            Self::NearSegment { from, to, distance } => {
                mul(from);
                mul(to);
                *distance *= r;
            }
            Self::Inside(p) => p.scale(r),
        }
    }

    /// Whether the nucleus `x` of a `dim`-dimensional lattice is selected by a geometric
    /// selector (`None` for `face` and `nearest`, which depend on the other particles).
    pub fn selects(&self, x: [f64; 3], dim: usize) -> Option<bool> {
        let p3 = |p: &[f64]| {
            let mut q = [0.0; 3];
            q[..dim].copy_from_slice(&p[..dim]);
            q
        };
        let dist =
            |a: [f64; 3], b: [f64; 3]| (0..3).map(|d| (a[d] - b[d]).powi(2)).sum::<f64>().sqrt();
        Some(match self {
            Self::Face(_) | Self::Nearest { .. } => return None,
            Self::NearPoint { point, distance } => dist(x, p3(point)) <= *distance,
            Self::NearPlane {
                point,
                normal,
                distance,
            } => {
                let (p, n) = (p3(point), p3(normal));
                let len = dist(n, [0.0; 3]);
                let off: f64 = (0..3).map(|d| (x[d] - p[d]) * n[d]).sum();
                off.abs() <= distance * len
            }
            Self::NearSegment { from, to, distance } => {
                lattice_mesh::segment_distance(x, p3(from), p3(to)) <= *distance
            }
            Self::Inside(p) => p.contains(x),
        })
    }
}

/// The TOML form of a [`Selection`], read as a struct so that an unknown or a second key
/// is an error that names it (serde's enum form only says "wanted exactly 1 element").
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SelectionTable {
    face: Option<String>,
    nearest: Option<NearestTable>,
    near_point: Option<NearPointTable>,
    near_plane: Option<NearPlaneTable>,
    near_segment: Option<NearSegmentTable>,
    inside: Option<Primitive>,
}

/// The `near_point` table of a [`Selection::NearPoint`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NearPointTable {
    point: Vec<f64>,
    distance: f64,
}

/// The `near_plane` table of a [`Selection::NearPlane`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NearPlaneTable {
    point: Vec<f64>,
    normal: Vec<f64>,
    distance: f64,
}

/// The `near_segment` table of a [`Selection::NearSegment`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NearSegmentTable {
    from: Vec<f64>,
    to: Vec<f64>,
    distance: f64,
}

/// The `nearest` table of a [`Selection::Nearest`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NearestTable {
    face: Option<String>,
    point: Vec<f64>,
    count: usize,
}

impl TryFrom<SelectionTable> for Selection {
    type Error = String;

    fn try_from(t: SelectionTable) -> Result<Self, String> {
        let mut found = Vec::new();
        if let Some(face) = t.face {
            found.push(Self::Face(face));
        }
        if let Some(NearestTable { face, point, count }) = t.nearest {
            found.push(Self::Nearest { face, point, count });
        }
        if let Some(NearPointTable { point, distance }) = t.near_point {
            found.push(Self::NearPoint { point, distance });
        }
        if let Some(NearPlaneTable {
            point,
            normal,
            distance,
        }) = t.near_plane
        {
            found.push(Self::NearPlane {
                point,
                normal,
                distance,
            });
        }
        if let Some(NearSegmentTable { from, to, distance }) = t.near_segment {
            found.push(Self::NearSegment { from, to, distance });
        }
        if let Some(primitive) = t.inside {
            found.push(Self::Inside(primitive));
        }
        let keys = "`face`, `nearest`, `near_point`, `near_plane`, `near_segment` or `inside`";
        match found.len() {
            1 => Ok(found.remove(0)),
            0 => Err(format!("select: give one of {keys}")),
            _ => Err(format!("select: give one of {keys}, not several")),
        }
    }
}

/// Prescribe `dofs` of the selected particles to `value` (the unit load when non-zero).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryCondition {
    pub select: Selection,
    /// Dof names: `ux, uy, uz, rx, ry, rz` (2D: `ux, uy, rz`).
    pub dofs: Vec<String>,
    #[serde(default)]
    pub value: f64,
}

/// A `[[notch]]` pre-cut: a segment in 2D, a rectangle in 3D. A bond is cut when the notch
/// separates its two nuclei ([`NotchConfig::cuts`]); the tie rules are those of each kind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "NotchTable", into = "NotchTable")]
pub enum NotchConfig {
    /// `from`, `to` (2D).
    Segment(SegmentNotch),
    /// `corner`, `edges` (3D).
    Rectangle(RectangleNotch),
}

impl NotchConfig {
    /// The space dimension of the notch: 2 for a segment, 3 for a rectangle.
    pub fn dim(&self) -> usize {
        match self {
            Self::Segment(_) => 2,
            Self::Rectangle(_) => 3,
        }
    }

    /// Whether the notch cuts the bond between nuclei `a` and `b`.
    ///
    /// # Panics
    /// As [`SegmentNotch::cuts`] and [`RectangleNotch::cuts`], on too few coordinates (a
    /// validated configuration has enough).
    #[track_caller]
    pub fn cuts(&self, a: [f64; 3], b: [f64; 3]) -> bool {
        match self {
            Self::Segment(n) => n.cuts(a, b),
            Self::Rectangle(n) => n.cuts(a, b),
        }
    }

    /// Its points and vectors scaled by `ratio` per axis (an affine map of the box, which
    /// maps a segment to a segment and a rectangle to a parallelogram).
    fn scale(&mut self, ratio: &[f64]) {
        let scale = |v: &mut Vec<f64>| {
            for (x, r) in v.iter_mut().zip(ratio) {
                *x *= r;
            }
        };
        match self {
            Self::Segment(n) => {
                scale(&mut n.from);
                scale(&mut n.to);
            }
            Self::Rectangle(n) => {
                scale(&mut n.corner);
                n.edges.iter_mut().for_each(scale);
            }
        }
    }
}

/// The TOML form of a [`NotchConfig`]: one table whose keys say the kind, read as a struct
/// so that an unknown key, a missing one or a mix of the two kinds is an error naming it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NotchTable {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    from: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    to: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    corner: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    edges: Option<Vec<Vec<f64>>>,
}

impl TryFrom<NotchTable> for NotchConfig {
    type Error = String;

    fn try_from(t: NotchTable) -> Result<Self, String> {
        let segment = t.from.is_some() || t.to.is_some();
        let rectangle = t.corner.is_some() || t.edges.is_some();
        match (segment, rectangle) {
            (false, false) => Err("notch: give `from` and `to` (a 2D segment) or `corner` \
                                   and `edges` (a 3D rectangle)"
                .into()),
            (true, true) => Err("notch: `from`/`to` (a 2D segment) and `corner`/`edges` \
                                 (a 3D rectangle) cannot be mixed in one notch"
                .into()),
            (true, false) => match (t.from, t.to) {
                (Some(from), Some(to)) => Ok(Self::Segment(SegmentNotch { from, to })),
                (None, _) => Err("notch: a segment needs `from` as well as `to`".into()),
                (_, None) => Err("notch: a segment needs `to` as well as `from`".into()),
            },
            (false, true) => match (t.corner, t.edges) {
                (Some(corner), Some(edges)) => {
                    Ok(Self::Rectangle(RectangleNotch { corner, edges }))
                }
                (None, _) => Err("notch: a rectangle needs `corner` as well as `edges`".into()),
                (_, None) => Err("notch: a rectangle needs `edges` as well as `corner`".into()),
            },
        }
    }
}

impl From<NotchConfig> for NotchTable {
    fn from(n: NotchConfig) -> Self {
        match n {
            NotchConfig::Segment(SegmentNotch { from, to }) => Self {
                from: Some(from),
                to: Some(to),
                corner: None,
                edges: None,
            },
            NotchConfig::Rectangle(RectangleNotch { corner, edges }) => Self {
                from: None,
                to: None,
                corner: Some(corner),
                edges: Some(edges),
            },
        }
    }
}

/// A straight notch (pre-cut) from `from` to `to`, in the box's coordinates (2D).
///
/// A bond is cut when its two nuclei lie strictly on opposite sides of the notch's line
/// and the notch segment, end points included, meets the segment between them: the notch
/// separates the two nuclei. A nucleus exactly on the notch's line keeps all its bonds, so
/// a notch along a row of a regular grid cuts nothing rather than everything.
///
/// # Example
///
/// ```
/// use crack_driver::config::SegmentNotch;
///
/// // A vertical cut at x = 2 from the bottom face up to y = 1.5.
/// let notch = SegmentNotch { from: vec![2.0, 0.0], to: vec![2.0, 1.5] };
/// assert!(notch.cuts([1.5, 0.5, 0.0], [2.5, 0.5, 0.0]));
/// assert!(!notch.cuts([1.5, 2.5, 0.0], [2.5, 2.5, 0.0])); // above the tip
/// assert!(!notch.cuts([1.5, 0.5, 0.0], [1.5, 1.5, 0.0])); // parallel, same side
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentNotch {
    /// One end, `[x, y]`.
    pub from: Vec<f64>,
    /// The other end, `[x, y]`.
    pub to: Vec<f64>,
}

impl SegmentNotch {
    /// Whether the notch cuts the bond between nuclei `a` and `b` (x and y are used).
    ///
    /// # Panics
    /// If `from` or `to` has fewer than two coordinates (a validated configuration has
    /// exactly two).
    #[track_caller]
    pub fn cuts(&self, a: [f64; 3], b: [f64; 3]) -> bool {
        assert!(
            self.from.len() >= 2 && self.to.len() >= 2,
            "notch end points need two coordinates"
        );
        let (p, q) = ([self.from[0], self.from[1]], [self.to[0], self.to[1]]);
        let (a, b) = ([a[0], a[1]], [b[0], b[1]]);
        // orient(u, v, w) > 0 when w lies left of the directed line u → v.
        let orient = |u: [f64; 2], v: [f64; 2], w: [f64; 2]| {
            (v[0] - u[0]) * (w[1] - u[1]) - (v[1] - u[1]) * (w[0] - u[0])
        };
        let (sa, sb) = (orient(p, q, a), orient(p, q, b));
        let separated = (sa > 0.0 && sb < 0.0) || (sa < 0.0 && sb > 0.0);
        // With a and b strictly on either side, p and q cannot both lie on line ab.
        separated && orient(a, b, p) * orient(a, b, q) <= 0.0
    }
}

/// A planar notch (pre-cut) in 3D: the parallelogram of the points `corner + s·a + t·b`,
/// `0 ≤ s, t ≤ 1`, for the two edge vectors `edges = [a, b]`, in the box's coordinates. It
/// is a rectangle when `a ⊥ b`; resizing the box with `--cells` scales each axis, which
/// shears a rectangle with oblique edges into a parallelogram, so any two edges that are
/// neither zero nor parallel are accepted.
///
/// A bond is cut when its two nuclei lie strictly on opposite sides of the notch's plane
/// and the segment between them meets the closed parallelogram (edges and corners
/// included): the notch separates the two nuclei. A nucleus exactly on the plane keeps all
/// its bonds, so a notch through a layer of nuclei of a regular grid cuts nothing rather
/// than everything (as [`SegmentNotch`] along a row).
///
/// # Example
///
/// ```
/// use crack_driver::config::RectangleNotch;
///
/// // The square z = 1, 0 ≤ x, y ≤ 2.
/// let notch = RectangleNotch {
///     corner: vec![0.0, 0.0, 1.0],
///     edges: vec![vec![2.0, 0.0, 0.0], vec![0.0, 2.0, 0.0]],
/// };
/// assert!(notch.cuts([0.5, 0.5, 0.5], [0.5, 0.5, 1.5]));
/// assert!(notch.cuts([2.0, 2.0, 0.5], [2.0, 2.0, 1.5])); // through its corner
/// assert!(!notch.cuts([2.5, 0.5, 0.5], [2.5, 0.5, 1.5])); // beside it
/// assert!(!notch.cuts([0.5, 0.5, 1.0], [0.5, 0.5, 2.0])); // a nucleus on the plane
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RectangleNotch {
    /// One corner, `[x, y, z]`.
    pub corner: Vec<f64>,
    /// The two edge vectors from the corner, `[[ax, ay, az], [bx, by, bz]]`.
    pub edges: Vec<Vec<f64>>,
}

impl RectangleNotch {
    /// The four corners in order around the parallelogram: `c`, `c + a`, `c + a + b`,
    /// `c + b`.
    ///
    /// # Panics
    /// If `corner` or an edge has fewer than three coordinates, or there are fewer than two
    /// edges (a validated configuration has exactly these).
    #[track_caller]
    pub fn vertices(&self) -> [[f64; 3]; 4] {
        assert!(
            self.corner.len() >= 3
                && self.edges.len() >= 2
                && self.edges.iter().all(|e| e.len() >= 3),
            "a rectangle notch needs a corner and two edges of three coordinates"
        );
        let c = [self.corner[0], self.corner[1], self.corner[2]];
        let (a, b) = (&self.edges[0], &self.edges[1]);
        let shift = |p: [f64; 3], v: &[f64]| [p[0] + v[0], p[1] + v[1], p[2] + v[2]];
        [c, shift(c, a), shift(shift(c, a), b), shift(c, b)]
    }

    /// Whether the notch cuts the bond between nuclei `a` and `b`.
    ///
    /// # Panics
    /// As [`RectangleNotch::vertices`].
    #[track_caller]
    pub fn cuts(&self, a: [f64; 3], b: [f64; 3]) -> bool {
        let p = self.vertices();
        let sub = |u: [f64; 3], v: [f64; 3]| [u[0] - v[0], u[1] - v[1], u[2] - v[2]];
        let cross = |u: [f64; 3], v: [f64; 3]| {
            [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ]
        };
        let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        let edge = |k: usize| [self.edges[k][0], self.edges[k][1], self.edges[k][2]];
        let normal = cross(edge(0), edge(1));
        let (sa, sb) = (dot(normal, sub(a, p[0])), dot(normal, sub(b, p[0])));
        let separated = (sa > 0.0 && sb < 0.0) || (sa < 0.0 && sb > 0.0);
        if !separated {
            return false;
        }
        // The line ab meets the closed convex polygon when it passes on the same side of
        // (or through) each of its edges: the signed volumes of (edge, ab) share a sign.
        let d = sub(b, a);
        let volume = |k: usize| dot(cross(sub(p[k], a), sub(p[(k + 1) % 4], a)), d);
        let v = [volume(0), volume(1), volume(2), volume(3)];
        v.iter().all(|&x| x >= 0.0) || v.iter().all(|&x| x <= 0.0)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Paper 2.2.2: one bond per step at the exact critical load factor.
    #[default]
    ElasticPrediction,
    /// Paper 2.2.1: fixed load increments, every overloaded bond breaks.
    Monotonic,
}

/// Loading algorithm and stopping rules.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadingConfig {
    pub algorithm: Algorithm,
    /// Stop after this many solved systems.
    pub max_steps: usize,
    /// Stop when the force falls below this fraction of its peak (0 disables).
    pub force_drop: f64,
    /// Monotonic only: load-factor increment, in units of the first critical factor.
    pub increment: f64,
    /// Monotonic only: after bonds break, solve again at the same load until none breaks
    /// (true), or go on to the next increment after one solve, as the paper's algorithm
    /// 2.2.1 does (false). Without it a coarse increment overshoots further, which is
    /// what gives the paper's Fig 3 its unphysical second crack.
    pub equilibrate: bool,
    /// Bonds whose facet centroid lies within this distance (in cell sizes h) of a
    /// loaded or supporting particle never break: it keeps the crack from starting
    /// under a point load or support.
    pub protect_radius: f64,
}

impl Default for LoadingConfig {
    fn default() -> Self {
        Self {
            algorithm: Algorithm::ElasticPrediction,
            max_steps: 100_000,
            force_drop: 0.0,
            increment: 0.1,
            equilibrate: true,
            protect_radius: 0.0,
        }
    }
}

fn one() -> f64 {
    1.0
}

fn default_seed() -> u64 {
    1
}

/// A configuration that cannot be used, with the offending field named.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("invalid config file {path}: {message}")]
    Parse { path: String, message: String },
    #[error("invalid config value: {0}")]
    Invalid(String),
    #[error("unknown problem `{0}` (expected p0, pa or pb)")]
    UnknownProblem(String),
}

impl RunConfig {
    /// Reads and validates a TOML configuration.
    ///
    /// # Errors
    /// The file cannot be read, is not valid TOML of this shape, or a value is invalid.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let config: RunConfig = toml::from_str(&text).map_err(|e| ConfigError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// The built-in problem `name` (`p0`, `pa`, `pb`) with the paper's sizes.
    ///
    /// # Errors
    /// Unknown problem name.
    pub fn builtin(name: &str) -> Result<Self, ConfigError> {
        let dim = match name.to_ascii_lowercase().as_str() {
            "pb" => 3,
            _ => 2,
        };
        let material = MaterialConfig::builtin(dim);
        let bc = |select: Selection, dofs: &[&str], value: f64| BoundaryCondition {
            select,
            dofs: dofs.iter().map(|s| s.to_string()).collect(),
            value,
        };
        let face = |f: &str| Selection::Face(f.to_string());
        let config = match name.to_ascii_lowercase().as_str() {
            "p0" => RunConfig {
                problem: ProblemConfig {
                    name: "p0".into(),
                    dim: 2,
                    cells: vec![64, 64],
                    h: 1.0,
                    disorder: 1.0,
                    seed: 1,
                },
                material,
                boundary: vec![
                    bc(face("ymin"), &["uy"], 0.0),
                    bc(
                        Selection::Nearest {
                            face: Some("ymin".into()),
                            point: vec![0.0, 0.0],
                            count: 1,
                        },
                        &["ux"],
                        0.0,
                    ),
                    bc(face("ymax"), &["uy"], 1.0),
                ],
                loading: LoadingConfig::default(),
                notch: Vec::new(),
                geometry: Shape::default(),
            },
            "pa" => {
                let (nx, ny) = (800u32, 100u32);
                let (lx, ly) = (nx as f64, ny as f64);
                let near = |x: f64, y: f64, face: &str| Selection::Nearest {
                    face: Some(face.into()),
                    point: vec![x, y],
                    count: 3,
                };
                RunConfig {
                    problem: ProblemConfig {
                        name: "pa".into(),
                        dim: 2,
                        cells: vec![nx, ny],
                        h: 1.0,
                        disorder: 1.0,
                        seed: 1,
                    },
                    material,
                    boundary: vec![
                        bc(near(0.05 * lx, 0.0, "ymin"), &["ux", "uy"], 0.0),
                        bc(near(0.95 * lx, 0.0, "ymin"), &["uy"], 0.0),
                        bc(near(0.5 * lx, ly, "ymax"), &["uy"], -1.0),
                    ],
                    loading: LoadingConfig {
                        protect_radius: 4.0,
                        ..LoadingConfig::default()
                    },
                    notch: Vec::new(),
                    geometry: Shape::default(),
                }
            }
            "pb" => RunConfig {
                problem: ProblemConfig {
                    name: "pb".into(),
                    dim: 3,
                    cells: vec![40, 40, 40],
                    h: 1.0,
                    disorder: 1.0,
                    seed: 1,
                },
                material,
                boundary: vec![
                    bc(face("zmin"), &["uz"], 0.0),
                    bc(
                        Selection::Nearest {
                            face: Some("zmin".into()),
                            point: vec![0.0, 0.0, 0.0],
                            count: 1,
                        },
                        &["ux", "uy"],
                        0.0,
                    ),
                    bc(
                        Selection::Nearest {
                            face: Some("zmin".into()),
                            point: vec![40.0, 0.0, 0.0],
                            count: 1,
                        },
                        &["uy"],
                        0.0,
                    ),
                    bc(face("zmax"), &["uz"], 1.0),
                ],
                loading: LoadingConfig::default(),
                notch: Vec::new(),
                geometry: Shape::default(),
            },
            other => return Err(ConfigError::UnknownProblem(other.to_string())),
        };
        Ok(config)
    }

    /// Checks every value a run depends on.
    ///
    /// # Errors
    /// The first invalid value, named.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_problem()?;
        self.validate_material()?;
        self.validate_boundary()?;
        self.validate_notches()?;
        self.problem_geometry()?;
        self.validate_loading()
    }

    /// The box: dimension, cell counts, cell size and disorder.
    fn validate_problem(&self) -> Result<(), ConfigError> {
        let p = &self.problem;
        let bad = |m: String| Err(ConfigError::Invalid(m));
        if p.dim != 2 && p.dim != 3 {
            return bad(format!("problem.dim = {} (expected 2 or 3)", p.dim));
        }
        if p.cells.len() != p.dim {
            return bad(format!(
                "problem.cells has {} entries, expected {} for dim = {}",
                p.cells.len(),
                p.dim,
                p.dim
            ));
        }
        if p.cells.contains(&0) {
            return bad(format!(
                "problem.cells = {:?} must all be positive",
                p.cells
            ));
        }
        if !(p.h.is_finite() && p.h > 0.0) {
            return bad(format!("problem.h = {} must be positive and finite", p.h));
        }
        if !(0.0..=1.0).contains(&p.disorder) {
            return bad(format!(
                "problem.disorder = {} must be in [0, 1]",
                p.disorder
            ));
        }
        if i64::try_from(p.seed).is_err() {
            // The configuration is stored as TOML, whose integers are signed 64-bit.
            return bad(format!(
                "problem.seed = {} must be at most {} (a TOML integer)",
                p.seed,
                i64::MAX
            ));
        }
        Ok(())
    }

    /// The material: positive finite moduli and thresholds, and either an inertia factor
    /// or a calibration target.
    fn validate_material(&self) -> Result<(), ConfigError> {
        let m = &self.material;
        let bad = |m: String| Err(ConfigError::Invalid(m));
        for (name, v) in [
            ("material.young", m.young),
            ("material.eps_cr", m.eps_cr),
            ("material.theta_cr", m.theta_cr),
            ("material.thickness", m.thickness),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} = {v} must be positive and finite"));
            }
        }
        match (m.inertia_factor, m.target_young, m.target_poisson) {
            (Some(a), None, None) => {
                if !(a.is_finite() && a > 0.0) {
                    return bad(format!(
                        "material.inertia_factor = {a} must be positive and finite"
                    ));
                }
            }
            (None, Some(e), Some(nu)) => {
                if !(e.is_finite() && e > 0.0) {
                    return bad(format!("material.target_young = {e} must be positive"));
                }
                if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
                    return bad(format!(
                        "material.target_poisson = {nu} must be in (-1, 0.5)"
                    ));
                }
            }
            _ => {
                return bad(
                    "material: give either inertia_factor, or target_young and target_poisson"
                        .into(),
                );
            }
        }
        if let Some(d) = &m.strength_disorder {
            // The law's own check names `amplitude` or `modulus`.
            d.law.validate().map_err(|e| match e {
                beam_fem::FemError::InvalidMaterial(detail) => {
                    ConfigError::Invalid(format!("material.strength_disorder.{detail}"))
                }
                other => ConfigError::Invalid(format!("material.strength_disorder: {other}")),
            })?;
            if let Some(seed) = d.seed.filter(|&s| i64::try_from(s).is_err()) {
                return bad(format!(
                    "material.strength_disorder.seed = {seed} must be at most {} (a TOML integer)",
                    i64::MAX
                ));
            }
        }
        Ok(())
    }

    /// The Dirichlet conditions: at least one, one of them loading, each with known dofs
    /// and a valid selection.
    fn validate_boundary(&self) -> Result<(), ConfigError> {
        let dim = self.problem.dim;
        let bad = |m: String| Err(ConfigError::Invalid(m));
        if self.boundary.is_empty() {
            return bad("boundary: no Dirichlet condition, the stiffness is singular".into());
        }
        if !self.boundary.iter().any(|b| b.value != 0.0) {
            return bad("boundary: no condition with a non-zero value, nothing loads".into());
        }
        for (k, b) in self.boundary.iter().enumerate() {
            if !b.value.is_finite() {
                return bad(format!("boundary[{k}].value = {} is not finite", b.value));
            }
            if b.dofs.is_empty() {
                return bad(format!("boundary[{k}].dofs is empty"));
            }
            for d in &b.dofs {
                dof_index(d, dim).ok_or_else(|| {
                    ConfigError::Invalid(format!("boundary[{k}]: unknown dof `{d}` for dim {dim}"))
                })?;
            }
            validate_selection(k, &b.select, dim)?;
        }
        Ok(())
    }

    /// The loading: stopping rules and increments in range.
    fn validate_loading(&self) -> Result<(), ConfigError> {
        let l = &self.loading;
        let bad = |m: String| Err(ConfigError::Invalid(m));
        if !(0.0..1.0).contains(&l.force_drop) {
            return bad(format!(
                "loading.force_drop = {} must be in [0, 1)",
                l.force_drop
            ));
        }
        if !(l.increment.is_finite() && l.increment > 0.0) {
            return bad(format!(
                "loading.increment = {} must be positive",
                l.increment
            ));
        }
        if !(l.protect_radius.is_finite() && l.protect_radius >= 0.0) {
            return bad(format!(
                "loading.protect_radius = {} must be >= 0",
                l.protect_radius
            ));
        }
        if l.max_steps == 0 {
            return bad("loading.max_steps must be positive".into());
        }
        Ok(())
    }

    /// Notches: of the problem's dimension (segments in 2D, rectangles in 3D), with finite
    /// points inside the box (closed, with a rounding slack of 1e-9 of the box size so that
    /// points moved by [`Self::scale_cells`] onto a face stay valid), and not degenerate (a
    /// segment of positive length, a rectangle of two edges that are neither zero nor
    /// parallel).
    fn validate_notches(&self) -> Result<(), ConfigError> {
        let p = &self.problem;
        let extent: Vec<f64> = p.cells.iter().map(|&c| c as f64 * p.h).collect();
        for (k, n) in self.notch.iter().enumerate() {
            if n.dim() != p.dim {
                let (kind, other) = match n {
                    NotchConfig::Segment(_) => (
                        "`from`/`to` segments are 2D only",
                        "a 3D notch is a rectangle: `corner` and `edges`",
                    ),
                    NotchConfig::Rectangle(_) => (
                        "`corner`/`edges` rectangles are 3D only",
                        "a 2D notch is a segment: `from` and `to`",
                    ),
                };
                return Err(ConfigError::Invalid(format!(
                    "notch[{k}]: {kind} (problem.dim = {}); {other}",
                    p.dim
                )));
            }
            match n {
                NotchConfig::Segment(n) => validate_segment(k, n, &extent, p.h)?,
                NotchConfig::Rectangle(n) => validate_rectangle(k, n, &extent, p.h)?,
            }
        }
        Ok(())
    }

    /// The `[geometry]` primitives, for the problem's dimension.
    fn problem_geometry(&self) -> Result<(), ConfigError> {
        self.geometry
            .validate(self.problem.dim)
            .map_err(|e| ConfigError::Invalid(format!("geometry.{e}")))
    }

    /// Resizes the box to `cells`, moving the points of `Nearest` selections and the notch
    /// ends with it so a reduced problem keeps the same shape of boundary conditions and
    /// notches.
    ///
    /// # Errors
    /// Wrong number of entries or a zero entry.
    pub fn scale_cells(&mut self, cells: &[u32]) -> Result<(), ConfigError> {
        let dim = self.problem.dim;
        if cells.len() != dim || cells.contains(&0) {
            return Err(ConfigError::Invalid(format!(
                "cells = {cells:?}: expected {dim} positive entries"
            )));
        }
        let ratio: Vec<f64> = (0..dim)
            .map(|d| cells[d] as f64 / self.problem.cells[d] as f64)
            .collect();
        let shaped = !self.geometry.is_box()
            || self
                .boundary
                .iter()
                .any(|b| !matches!(b.select, Selection::Face(_) | Selection::Nearest { .. }));
        if shaped {
            let same = ratio.iter().all(|&r| r == ratio[0]);
            if !same {
                return Err(ConfigError::Invalid(format!(
                    "cells = {cells:?}: a specimen with a [geometry] or geometric selectors \
                     resizes only by the same ratio on every axis (here {ratio:?})"
                )));
            }
            self.geometry.scale(ratio[0]);
        }
        for b in &mut self.boundary {
            b.select.scale(&ratio);
        }
        for n in &mut self.notch {
            n.scale(&ratio);
        }
        self.problem.cells = cells.to_vec();
        Ok(())
    }

    /// The configuration as TOML text (stored in the result file).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

/// `notch[k].name = point` has `extent.len()` finite coordinates inside the box
/// `[0, extent]` (closed, with a slack of 1e-9 of the largest extent).
fn validate_notch_point(
    k: usize,
    name: &str,
    point: &[f64],
    extent: &[f64],
) -> Result<(), ConfigError> {
    let dim = extent.len();
    if point.len() != dim || point.iter().any(|x| !x.is_finite()) {
        return Err(ConfigError::Invalid(format!(
            "notch[{k}].{name} = {point:?} must have {dim} finite coordinates"
        )));
    }
    let slack = 1e-9 * extent.iter().fold(0.0f64, |m, &e| m.max(e));
    if point
        .iter()
        .zip(extent)
        .any(|(&x, &e)| x < -slack || x > e + slack)
    {
        let sides: Vec<String> = extent.iter().map(|e| format!("[0, {e}]")).collect();
        return Err(ConfigError::Invalid(format!(
            "notch[{k}].{name} = {point:?} lies outside the box {}",
            sides.join(" × ")
        )));
    }
    Ok(())
}

/// A 2D notch: both ends in the box, of positive length (above 1e-9·h).
fn validate_segment(k: usize, n: &SegmentNotch, extent: &[f64], h: f64) -> Result<(), ConfigError> {
    validate_notch_point(k, "from", &n.from, extent)?;
    validate_notch_point(k, "to", &n.to, extent)?;
    let length = n
        .from
        .iter()
        .zip(&n.to)
        .map(|(a, b)| (b - a).powi(2))
        .sum::<f64>()
        .sqrt();
    if length <= 1e-9 * h {
        return Err(ConfigError::Invalid(format!(
            "notch[{k}]: from = to = {:?}, the notch has no length",
            n.from
        )));
    }
    Ok(())
}

/// A 3D notch: a corner of three finite coordinates, two edges of three, each longer than
/// 1e-9·h, not parallel (the sine of their angle above 1e-9), all four corners in the box.
fn validate_rectangle(
    k: usize,
    n: &RectangleNotch,
    extent: &[f64],
    h: f64,
) -> Result<(), ConfigError> {
    let bad = |m: String| Err(ConfigError::Invalid(m));
    validate_notch_point(k, "corner", &n.corner, extent)?;
    if n.edges.len() != 2 {
        return bad(format!(
            "notch[{k}].edges has {} entries, expected 2 edge vectors [[ax, ay, az], [bx, by, bz]]",
            n.edges.len()
        ));
    }
    for (i, e) in n.edges.iter().enumerate() {
        if e.len() != 3 || e.iter().any(|x| !x.is_finite()) {
            return bad(format!(
                "notch[{k}].edges[{i}] = {e:?} must have 3 finite coordinates"
            ));
        }
    }
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let (a, b) = (&n.edges[0], &n.edges[1]);
    let (la, lb) = (norm([a[0], a[1], a[2]]), norm([b[0], b[1], b[2]]));
    for (i, l) in [la, lb].into_iter().enumerate() {
        if l <= 1e-9 * h {
            return bad(format!(
                "notch[{k}].edges[{i}] = {:?} has no length, the rectangle no area",
                n.edges[i]
            ));
        }
    }
    let area = norm([
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]);
    if area <= 1e-9 * la * lb {
        return bad(format!(
            "notch[{k}].edges = {:?} are parallel, the rectangle has no area",
            n.edges
        ));
    }
    let names = [
        "corner + edges[0]",
        "corner + edges[0] + edges[1]",
        "corner + edges[1]",
    ];
    for (name, v) in names.iter().zip(&n.vertices()[1..]) {
        validate_notch_point(k, name, v, extent)?;
    }
    Ok(())
}

/// Selection `select` of `boundary[k]` in a `dim`-dimensional box: a known face, and for
/// `nearest` a finite point of `dim` coordinates and a positive count.
fn validate_selection(k: usize, select: &Selection, dim: usize) -> Result<(), ConfigError> {
    let unknown_face = |f: &str| ConfigError::Invalid(format!("boundary[{k}]: unknown face `{f}`"));
    match select {
        Selection::Face(f) => {
            face_from_name(f, dim).ok_or_else(|| unknown_face(f))?;
        }
        Selection::Nearest { face, point, count } => {
            if let Some(f) = face {
                face_from_name(f, dim).ok_or_else(|| unknown_face(f))?;
            }
            if point.len() != dim || point.iter().any(|x| !x.is_finite()) {
                return Err(ConfigError::Invalid(format!(
                    "boundary[{k}].point = {point:?} must have {dim} finite coordinates"
                )));
            }
            if *count == 0 {
                return Err(ConfigError::Invalid(format!(
                    "boundary[{k}].count must be positive"
                )));
            }
        }
        Selection::NearPoint { point, distance } => {
            coordinates(k, "point", point, dim)?;
            positive_distance(k, *distance)?;
        }
        Selection::NearPlane {
            point,
            normal,
            distance,
        } => {
            coordinates(k, "point", point, dim)?;
            coordinates(k, "normal", normal, dim)?;
            if normal.iter().all(|&v| v == 0.0) {
                return Err(ConfigError::Invalid(format!(
                    "boundary[{k}].normal is zero"
                )));
            }
            positive_distance(k, *distance)?;
        }
        Selection::NearSegment { from, to, distance } => {
            coordinates(k, "from", from, dim)?;
            coordinates(k, "to", to, dim)?;
            positive_distance(k, *distance)?;
        }
        Selection::Inside(primitive) => {
            primitive
                .validate(dim)
                .map_err(|e| ConfigError::Invalid(format!("boundary[{k}].inside: {e}")))?;
        }
    }
    Ok(())
}

/// `boundary[k].name` has `dim` finite coordinates.
fn coordinates(k: usize, name: &str, p: &[f64], dim: usize) -> Result<(), ConfigError> {
    match p.len() == dim && p.iter().all(|v| v.is_finite()) {
        true => Ok(()),
        false => Err(ConfigError::Invalid(format!(
            "boundary[{k}].{name} = {p:?} must have {dim} finite coordinates"
        ))),
    }
}

/// `boundary[k].distance` is positive and finite.
fn positive_distance(k: usize, distance: f64) -> Result<(), ConfigError> {
    match distance.is_finite() && distance > 0.0 {
        true => Ok(()),
        false => Err(ConfigError::Invalid(format!(
            "boundary[{k}].distance = {distance} must be positive and finite"
        ))),
    }
}

/// Inertia factor of the built-in problems: the value for which the calibration of
/// `beam_fem::calibration` gives a macroscopic ν ≈ 0.2 (concrete-like) at disorder 1
/// (2D plane stress: 0.74; 3D: 0.34; see `docs/calibration.md`).
pub fn default_inertia_factor(dim: usize) -> f64 {
    if dim == 3 { 0.34 } else { 0.74 }
}

/// Local dof index of a dof name in a `dim`-dimensional lattice.
pub fn dof_index(name: &str, dim: usize) -> Option<u8> {
    match (dim, name) {
        (2, "ux") => Some(0),
        (2, "uy") => Some(1),
        (2, "rz") => Some(2),
        (3, "ux") => Some(0),
        (3, "uy") => Some(1),
        (3, "uz") => Some(2),
        (3, "rx") => Some(3),
        (3, "ry") => Some(4),
        (3, "rz") => Some(5),
        _ => None,
    }
}

/// The box face called `name` (`xmin`, `xmax`, `ymin`, `ymax`, `zmin`, `zmax`).
pub fn face_from_name(name: &str, dim: usize) -> Option<lattice_mesh::Face> {
    use lattice_mesh::Face::*;
    let face = match name {
        "xmin" => XMin,
        "xmax" => XMax,
        "ymin" => YMin,
        "ymax" => YMax,
        "zmin" if dim == 3 => ZMin,
        "zmax" if dim == 3 => ZMax,
        _ => return None,
    };
    Some(face)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_are_valid_and_round_trip_through_toml() {
        for name in ["p0", "pa", "pb"] {
            let c = RunConfig::builtin(name).unwrap();
            c.validate().unwrap();
            let back: RunConfig = toml::from_str(&c.to_toml()).unwrap();
            assert_eq!(back, c);
        }
        assert!(matches!(
            RunConfig::builtin("px"),
            Err(ConfigError::UnknownProblem(_))
        ));
    }

    #[test]
    fn bad_values_are_named() {
        let mut c = RunConfig::builtin("p0").unwrap();
        c.problem.h = -1.0;
        let msg = c.validate().unwrap_err().to_string();
        assert!(msg.contains("problem.h"), "{msg}");

        let mut c = RunConfig::builtin("p0").unwrap();
        c.material.eps_cr = f64::NAN;
        let msg = c.validate().unwrap_err().to_string();
        assert!(msg.contains("material.eps_cr"), "{msg}");

        let mut c = RunConfig::builtin("p0").unwrap();
        c.boundary[0].dofs = vec!["uz".into()];
        let msg = c.validate().unwrap_err().to_string();
        assert!(msg.contains("unknown dof `uz`"), "{msg}");

        let mut c = RunConfig::builtin("p0").unwrap();
        c.problem.cells = vec![0, 4];
        assert!(
            c.validate()
                .unwrap_err()
                .to_string()
                .contains("problem.cells")
        );
    }
}
