//! The search for an orthogonal section over a shape space of dimension d = 1..3: the transcription
//! over the tensor mesh ([`ShapeTranscription`]), iterative re-linearization of the exponential map
//! (Gauss–Newton on the spline coefficients), candidates (reference links and, for rotation groups,
//! initial maps winding 0, +1, −1 times around each circle factor), the gauge, and the verdict.
//!
//! Parametrization: φ(s) = φ0(s) · exp(ζ(s)) in the reference trivialization, φ0(s) = exp(Σ_i k_i s_i â)
//! (winding k_i around circle factor i about the axis â, [`Winding`]), ζ a C² Lie-algebra spline. The flat output is
//! y = g · φ(s)⁻¹ · h (pitfall 1), with h the gauge (a constant group element applied on the right).

use crate::bundle::{Bundle, ShapeDomain};
use crate::error::{Error, Result};
use crate::fem::{Basis, Mesh, QuadraturePoint, ShapeSpace, TensorMesh};
use crate::geometry::{ShapeGeometry, kernel_projector, ukernel_columns};
use crate::lie::{Group, Motion, Planar};
use crate::problem::{Cost, Gauge, SolverOptions};
use crate::real::Real;
use crate::transcription::nd::{ShapeQuadPoint, ShapeTranscription};
use crate::transcription::omega0;
use nalgebra::DMatrix;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::time::Instant;

/// A point of the shape space (d coordinates). Written as a number when d = 1, as maps of
/// one-dimensional shape spaces always were; read from either.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShapePoint(pub Vec<f64>);

impl Serialize for ShapePoint {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self.0.as_slice() {
            [x] => s.serialize_f64(*x),
            v => v.serialize(s),
        }
    }
}

#[derive(Deserialize)]
#[serde(untagged)]
enum OneOrMany<T> {
    One(T),
    Many(Vec<T>),
}

impl<T> OneOrMany<T> {
    fn into_vec(self) -> Vec<T> {
        match self {
            OneOrMany::One(x) => vec![x],
            OneOrMany::Many(v) => v,
        }
    }
}

impl<'de> Deserialize<'de> for ShapePoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(ShapePoint(OneOrMany::<f64>::deserialize(d)?.into_vec()))
    }
}

impl std::fmt::Display for ShapePoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let prec = f.precision().unwrap_or(4);
        match self.0.as_slice() {
            [x] => write!(f, "{x:.prec$}"),
            v => write!(f, "({})", v.iter().map(|x| format!("{x:.prec$}")).collect::<Vec<_>>().join(", ")),
        }
    }
}

/// The winding of an initial map φ0(s) = exp(θ(s) â), θ(s) = Σ_i k_i s_i: k_i turns about the
/// unit axis â per turn around shape factor i (0 on interval factors). â is in the reference
/// frame's body coordinates; +y in the plane. One axis for all factors: φ0 is then a homomorphism
/// of the torus (constant body velocity k_i â along factor i), and in SO(3) the classes of maps
/// T² → SO(3) are the parities of the k_i, each reached with a common axis.
///
/// Written as a number when d = 1 and as a list of turns otherwise while the axis is +y (as
/// maps always were); as `{turns, axis}` for any other axis. Read from any of these.
#[derive(Clone, Debug, PartialEq)]
pub struct Winding {
    /// Turns per shape factor.
    pub turns: Vec<i32>,
    /// Unit rotation axis in the reference frame.
    pub axis: [f64; 3],
}

/// The plane's winding axis (rotations about +y).
pub const PLANAR_AXIS: [f64; 3] = [0.0, 1.0, 0.0];

impl Winding {
    /// No winding on any of `d` factors.
    pub fn zero(d: usize) -> Winding {
        Winding { turns: vec![0; d], axis: PLANAR_AXIS }
    }

    /// `turns` about +y.
    pub fn planar(turns: Vec<i32>) -> Winding {
        Winding { turns, axis: PLANAR_AXIS }
    }

    /// Whether no factor winds.
    pub fn is_zero(&self) -> bool {
        self.turns.iter().all(|k| *k == 0)
    }

    /// The largest |k|.
    pub fn max_abs(&self) -> u32 {
        self.turns.iter().map(|k| k.unsigned_abs()).max().unwrap_or(0)
    }

    /// The initial map's body velocity along each shape direction (k_i â).
    pub fn omega0(&self, group: &Group) -> Vec<Vec<f64>> {
        self.turns.iter().map(|k| omega0(group, *k, &self.axis)).collect()
    }

    /// θ(s) = Σ_i k_i s_i, the initial map's angle about the axis.
    fn angle<T: Real>(&self, s: &[T]) -> T {
        let mut angle = T::zero();
        for (k, x) in self.turns.iter().zip(s) {
            angle += *x * T::c(*k as f64);
        }
        angle
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WindingAbout {
    turns: Vec<i32>,
    axis: [f64; 3],
}

#[derive(Deserialize)]
#[serde(untagged)]
enum WindingForm {
    Planar(OneOrMany<i32>),
    About(WindingAbout),
}

impl Serialize for Winding {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match (self.turns.as_slice(), self.axis == PLANAR_AXIS) {
            ([k], true) => s.serialize_i32(*k),
            (v, true) => v.serialize(s),
            (v, false) => WindingAbout { turns: v.to_vec(), axis: self.axis }.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Winding {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(match WindingForm::deserialize(d)? {
            WindingForm::Planar(k) => Winding::planar(k.into_vec()),
            WindingForm::About(w) => Winding { turns: w.turns, axis: w.axis },
        })
    }
}

/// `{:+}` signs every entry; one factor prints as a plain number; an axis other than +y follows
/// as "about (x, y, z)".
impl std::fmt::Display for Winding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let one = |k: i32| if f.sign_plus() { format!("{k:+}") } else { format!("{k}") };
        match self.turns.as_slice() {
            [k] => write!(f, "{}", one(*k))?,
            v => write!(f, "({})", v.iter().map(|k| one(*k)).collect::<Vec<_>>().join(", "))?,
        }
        if self.axis != PLANAR_AXIS && !self.is_zero() {
            let [x, y, z] = self.axis;
            write!(f, " about ({x:.3}, {y:.3}, {z:.3})")?;
        }
        Ok(())
    }
}

/// The mesh of a section: `elements` even elements on every factor of the shape space. Written
/// as `{domain, elements}` when d = 1 (as maps of one-dimensional shape spaces always were), as
/// `{domains: [...], elements}` otherwise; read from either.
#[derive(Clone, Debug, PartialEq)]
pub struct SectionMesh {
    /// The shape space.
    pub space: ShapeSpace,
    /// Elements per shape coordinate.
    pub elements: usize,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SectionMeshRepr {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    domain: Option<ShapeDomain>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    domains: Option<Vec<ShapeDomain>>,
    elements: usize,
}

impl Serialize for SectionMesh {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let f = self.space.factors();
        let repr = if f.len() == 1 {
            SectionMeshRepr { domain: Some(f[0]), domains: None, elements: self.elements }
        } else {
            SectionMeshRepr { domain: None, domains: Some(f.to_vec()), elements: self.elements }
        };
        repr.serialize(s)
    }
}

impl<'de> Deserialize<'de> for SectionMesh {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let r = SectionMeshRepr::deserialize(d)?;
        let factors = match (r.domain, r.domains) {
            (Some(one), None) => vec![one],
            (None, Some(many)) => many,
            _ => return Err(serde::de::Error::custom("a mesh has exactly one of `domain` (one shape coordinate) or `domains`")),
        };
        let space = ShapeSpace::new(factors).map_err(serde::de::Error::custom)?;
        Ok(SectionMesh { space, elements: r.elements })
    }
}

impl SectionMesh {
    /// `elements` elements on every factor of `space`.
    pub fn new(space: &ShapeSpace, elements: usize) -> SectionMesh {
        SectionMesh { space: space.clone(), elements }
    }

    /// d.
    pub fn dim(&self) -> usize {
        self.space.dim()
    }

    /// The tensor mesh (at least one element per factor).
    pub fn tensor(&self) -> TensorMesh {
        let factors = self.space.factors().iter().map(|f| Mesh::new(*f, self.elements.max(1))).collect();
        TensorMesh::from_factors(factors).unwrap_or_else(|_| unreachable!("a shape space of 1-3 factors with at least one element each"))
    }
}

/// The verdict word.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VerdictKind {
    /// Orthogonal and regular: a geometric flat output.
    Flat,
    /// Orthogonal, and regular on S minus a singular set (reported in
    /// [`Verdict::singular_set`]): a flat output away from it.
    #[serde(rename = "flat_except")]
    FlatExcept,
    /// Regular and nearly orthogonal: an approximate flat output.
    Approximate,
    /// No geometric flat output found.
    None,
}

/// Threshold on C/∫√G below which a section counts as orthogonal.
pub const FLAT_C: f64 = 1e-6;
/// Threshold on C/∫√G below which a regular section is an approximate flat output.
pub const APPROX_C: f64 = 1e-2;
/// Minimum regularity for a valid lift over a one-dimensional shape space.
pub const MIN_REGULARITY: f64 = 1e-3;
/// Regularity below which a grid point of S belongs to the singular set of a `flat_except`
/// section (the regularity is scale-free: ~1 where the lift is well conditioned).
pub const SINGULAR_REGULARITY: f64 = 1e-2;
/// The largest fraction of S a singular set may cover for `reference_link: auto` to accept its
/// section in cost order (on a torus every lift has one: see [`VerdictKind::FlatExcept`]).
pub const THIN_SINGULAR: f64 = 0.05;
/// Most singular points a verdict lists.
pub const MAX_SINGULAR_POINTS: usize = 256;

/// Where an orthogonal section's lift is singular (d > 1), on the regularity's sample grid.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SingularSet {
    /// Its estimated fraction of S: grid points below [`SINGULAR_REGULARITY`] as their cells, folds
    /// between grid points as the thin strips where the regularity is below it.
    pub fraction: f64,
    /// Grid points sampled.
    pub samples: usize,
    /// Its grid points and the folds found between grid points (shape joints' values, in the
    /// order of the shape coordinates; at most [`MAX_SINGULAR_POINTS`], evenly thinned).
    pub points: Vec<ShapePoint>,
    /// Smallest regularity on the rest of S.
    pub min_regularity_elsewhere: f64,
    /// Median regularity on the rest of S.
    pub median_regularity_elsewhere: f64,
}

/// The regularity as sampled by the solver and stored in the map: the values on the sample grid
/// and the folds between grid points, enough to decide at any shape whether it is in the singular
/// set (see `FlatOutputMap::singular_at`).
///
/// Grid: `per_coordinate` points on every shape coordinate, point i of a factor [a, a + L) at
/// a + L (i + `offset`) / `per_coordinate`; points numbered with the first coordinate fastest. A
/// grid point stands for its cell (the box of half a spacing around it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampledRegularity {
    /// Grid points per shape coordinate.
    pub per_coordinate: usize,
    /// Where a grid point sits in its cell, as a fraction of the spacing (0.5: at the centre).
    pub offset: f64,
    /// The threshold: a shape whose regularity is below it is in the singular set.
    pub singular_below: f64,
    /// The regularity (σ_min of the normalized static Jacobian) per grid point; None where it
    /// is undefined (counted as singular).
    pub values: Vec<Option<f64>>,
    /// The folds found between neighbouring grid points.
    pub folds: Vec<FoldStrip>,
}

/// A fold of the lift between two neighbouring grid points (one coordinate apart): along the
/// segment from grid point `between[0]` to `between[1]` (parameter t ∈ [0, 1], across the wrap of
/// a circle where `between[1]` is behind), the regularity is `regularity` at t = `at` and below
/// [`SampledRegularity::singular_below`] for t from `lower` to `upper` (linear from the threshold at
/// the strip's ends to its value at the fold). The strip spans the grid points' cells across the
/// segment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FoldStrip {
    /// The two grid points.
    pub between: [usize; 2],
    /// Where the fold is along the segment.
    pub at: f64,
    /// The regularity at the fold.
    pub regularity: f64,
    /// Start of the part of the segment below the threshold.
    pub lower: f64,
    /// End of the part of the segment below the threshold.
    pub upper: f64,
}

/// The regularity sampled over S: per grid point (σ_min, det) of the static Jacobian (None where
/// undefined), and the folds found between neighbours (the pair, the regularity at the fold, where,
/// the share of the segment between the pair where the regularity is below
/// [`SINGULAR_REGULARITY`], and that part of the segment as (start, fold, end) in t ∈ [0, 1]).
struct RegularityGrid {
    grid: Vec<Vec<f64>>,
    vals: Vec<Option<(f64, f64)>>,
    folds: Vec<Fold>,
    /// SE(3): the fixed projector columns of the grid (see [`Solver::static_jacobian`]).
    fixed: Option<Vec<usize>>,
    /// The sign changes (in neighbour order) with their fold search's outcome: None while not
    /// searched (see [`Solver::regularity_grid`]'s `deciding`), then the fold if there is one.
    changes: Vec<SignChange>,
}

/// A sign change of det between grid points (a, b) and its fold search's outcome, if searched.
type SignChange = ((usize, usize), Option<Option<Fold>>);

/// A fold of [`RegularityGrid`]: (a, b, regularity, where, share, (start, fold, end)).
type Fold = (usize, usize, f64, Vec<f64>, f64, [f64; 3]);

/// The singular set and the samples it was found from.
type SingularSamples = (SingularSet, SampledRegularity);

impl RegularityGrid {
    /// The minimum regularity and where (a fold's, when there is one).
    fn minimum(&self, d: usize) -> (f64, Vec<f64>) {
        if let Some((_, _, v, at, _, _)) = self.folds.iter().min_by(|a, b| a.2.total_cmp(&b.2)) {
            return (*v, at.clone());
        }
        let mut min = (f64::INFINITY, vec![0.0; d]);
        for (s, v) in self.grid.iter().zip(&self.vals) {
            if let Some((smin, _)) = v
                && *smin < min.0
            {
                min = (*smin, s.clone());
            }
        }
        if min.0.is_finite() { min } else { (0.0, vec![0.0; d]) }
    }

    /// The grid points where the lift is singular (regularity below [`SINGULAR_REGULARITY`] or
    /// undefined) and the folds between grid points. Its fraction of S counts each such point as
    /// its grid cell, each fold as the share of its segment below the threshold (a fold curve
    /// between grid points is a thin strip, not the two cells beside it).
    fn singular_set(&self) -> SingularSet {
        let (grid, vals) = (&self.grid, &self.vals);
        let singular: Vec<bool> = vals.iter().map(|v| v.is_none_or(|(smin, _)| smin < SINGULAR_REGULARITY)).collect();
        let mut rest: Vec<f64> = vals.iter().zip(&singular).filter(|(_, s)| !**s).filter_map(|(v, _)| v.map(|x| x.0)).collect();
        rest.sort_by(f64::total_cmp);
        let mut inside: Vec<Vec<f64>> = (0..grid.len()).filter(|&k| singular[k]).map(|k| grid[k].clone()).collect();
        let strips: f64 = self.folds.iter().filter(|f| !singular[f.0] && !singular[f.1]).map(|f| f.4).sum();
        let fraction = ((inside.len() as f64 + strips) / grid.len().max(1) as f64).min(1.0);
        inside.extend(self.folds.iter().map(|f| f.3.clone()));
        let stride = inside.len().div_ceil(MAX_SINGULAR_POINTS).max(1);
        SingularSet {
            fraction,
            samples: grid.len(),
            points: inside.into_iter().step_by(stride).map(ShapePoint).collect(),
            min_regularity_elsewhere: rest.first().copied().unwrap_or(0.0),
            median_regularity_elsewhere: rest.get(rest.len() / 2).copied().unwrap_or(0.0),
        }
    }

    /// The grid as the map stores it (the sample grid of [`Solver::sample_grid`]: offset 0.5).
    fn sampled(&self, d: usize) -> SampledRegularity {
        SampledRegularity {
            per_coordinate: (self.grid.len() as f64).powf(1.0 / d.max(1) as f64).round() as usize,
            offset: 0.5,
            singular_below: SINGULAR_REGULARITY,
            values: self.vals.iter().map(|v| v.map(|x| x.0)).collect(),
            folds: self.folds.iter().map(|f| FoldStrip { between: [f.0, f.1], at: f.5[1], regularity: f.2, lower: f.5[0], upper: f.5[2] }).collect(),
        }
    }
}

/// What the solve found, for one candidate or the chosen one.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Verdict {
    /// The verdict word.
    pub verdict: VerdictKind,
    /// Why, in words.
    pub reason: String,
    /// True C of the group-valued section divided by d ∫√det 𝔾 ds (0 = orthogonal, 1 = Δ = TQ).
    pub constraint_residual: f64,
    /// C itself.
    pub constraint: f64,
    /// ∫√det 𝔾 over S (the shape space's volume in the metric).
    pub shape_length: f64,
    /// The cost J.
    pub cost: f64,
    /// Rank of Δ at the quadrature points (min, max).
    pub rank_delta: usize,
    /// The largest rank of Δ at the quadrature points.
    pub rank_delta_max: usize,
    /// Shapes where rank Δ differs from its typical value (sampled).
    pub rank_changes: Vec<ShapePoint>,
    /// Minimum over S of the lift's regularity (see `regularity`).
    pub min_regularity: f64,
    /// Where the minimum is.
    pub min_regularity_at: ShapePoint,
    /// `flat_except`: where the lift is singular (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub singular_set: Option<SingularSet>,
    /// The regularity on its sample grid, where sampled over a grid (d > 1, or SE(3)); absent in
    /// maps written before it was stored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub regularity_grid: Option<SampledRegularity>,
    /// Re-linearizations run.
    pub iterations: usize,
    /// Whether the re-linearization stopped by its tests (not by the iteration limit).
    pub converged: bool,
}

/// Solver result: the section and how it was found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Section {
    /// The reference link of the trivialization.
    pub reference_link: String,
    /// The initial map's winding per circle factor.
    pub winding: Winding,
    /// The mesh.
    pub mesh: SectionMesh,
    /// Gauss points per element and coordinate.
    pub quadrature: usize,
    /// Lie-algebra spline coefficients, index dof * dim G + k.
    pub coefficients: Vec<f64>,
    /// Gauge h: y = g φ⁻¹ h.
    pub gauge: Motion<f64>,
    /// The chosen candidate's verdict.
    pub verdict: Verdict,
    /// Every candidate tried.
    pub candidates: Vec<CandidateSummary>,
    /// Where the time went (ms).
    pub timings_ms: Timings,
    /// How far the answer is from the mesh's limit (absent in maps of geoflat < 0.2).
    #[serde(default)]
    pub error_estimate: Option<ErrorEstimate>,
    /// Present when `solver.tolerance` was given.
    #[serde(default)]
    pub tolerance: Option<ToleranceOutcome>,
}

/// The error bar of a map: the flat output y(s) = φ(s)⁻¹ h (reference trivialization, g = e)
/// compared over a dense grid of S with the answer on a mesh half as fine (same reference link and
/// winding, own gauge), Richardson-scaled: estimate = max difference / (2^p − 1), with p the
/// observed convergence order (from a third mesh, a quarter as fine) clamped to [1, 6], or the
/// element's nominal order 6 where the quarter mesh has fewer than 2 elements.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ErrorEstimate {
    /// Estimated error of the flat output's position (m).
    pub position: f64,
    /// Estimated error of the flat output's orientation (rad).
    pub angle: f64,
    /// Largest position difference to the answer on the half-as-fine mesh (m).
    pub position_difference: f64,
    /// Largest orientation difference to it (rad).
    pub angle_difference: f64,
    /// Observed convergence order, where a quarter-fine mesh could be solved.
    pub observed_order: Option<f64>,
    /// The order used to scale the difference.
    pub order: f64,
    /// Elements per coordinate of the half-as-fine mesh.
    pub coarse_elements: usize,
    /// Grid points of S compared.
    pub samples: usize,
}

/// The outcome of refining to `solver.tolerance`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ToleranceOutcome {
    /// The tolerance asked for (m).
    pub tolerance: f64,
    /// Whether the estimate got below it.
    pub met: bool,
    /// Elements per coordinate of the final mesh.
    pub elements: usize,
}

/// Largest mesh the refinement goes to (the problem file's own limit).
pub const MAX_ELEMENTS: usize = 512;
/// The convergence order of the C² quintic Hermite element for the section's values.
pub const NOMINAL_ORDER: f64 = 6.0;

/// A solved section on one mesh, as the error estimate compares it.
struct Answer<'m> {
    mesh: &'m TensorMesh,
    winding: &'m Winding,
    w: &'m [f64],
    gauge: Motion<f64>,
}

/// Wall time per stage of a solve (ms).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Geometry at the quadrature points.
    pub geometry: f64,
    /// Assembly of the quadratic models.
    pub assembly: f64,
    /// The sparse steps.
    pub qp: f64,
    /// Rank, regularity and the true C.
    pub verification: f64,
    /// The error estimate's coarse solves.
    #[serde(default)]
    pub error_estimate: f64,
    /// The whole solve.
    pub total: f64,
}

impl Timings {
    /// Adds `other`'s stages (not its total).
    fn add(&mut self, other: &Timings) {
        self.geometry += other.geometry;
        self.assembly += other.assembly;
        self.qp += other.qp;
        self.verification += other.verification;
        self.error_estimate += other.error_estimate;
    }
}

/// One candidate (reference link and winding) and what it gave.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CandidateSummary {
    /// The reference link of the trivialization.
    pub reference_link: String,
    /// The initial map's winding per circle factor.
    pub winding: Winding,
    /// C / (d ∫√det 𝔾).
    pub constraint_residual: f64,
    /// The cost J.
    pub cost: f64,
    /// Checked only while no better candidate has a regular lift (null: not checked).
    pub min_regularity: Option<f64>,
    /// Null where it depends on a regularity that was not checked.
    pub verdict: Option<VerdictKind>,
    /// The singular set's fraction of S (d > 1, where the regularity was checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub singular_fraction: Option<f64>,
    /// Re-linearization steps done.
    #[serde(default)]
    pub iterations: usize,
    /// Whether its re-linearization ended on a vanishing step or stalled C and J (false: it ran
    /// out of steps, or the search left it).
    #[serde(default = "yes")]
    pub converged: bool,
    /// Left unfinished by the candidate search: the lower estimate of the cost it could still
    /// reach, above the chosen candidate's (its `cost` is where it was left).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cost_bound: Option<f64>,
    /// Elements per coordinate of the mesh it was solved on, where coarser than the map's (the
    /// coarse-to-fine search's candidates; null: the map's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elements: Option<usize>,
}

fn yes() -> bool {
    true
}

/// Progress events for long solves.
#[derive(Clone, Debug)]
pub enum Progress {
    /// The geometry of a reference trivialization is being computed.
    Geometry {
        /// The reference link.
        reference: String,
        /// Quadrature points.
        points: usize,
    },
    /// One re-linearization of a candidate.
    Iteration {
        /// The reference link.
        reference: String,
        /// The winding.
        winding: Winding,
        /// The iteration (from 1).
        iteration: usize,
        /// Size of the step.
        step: f64,
        /// C / (d ∫√det 𝔾).
        constraint_residual: f64,
        /// J after the step.
        cost: f64,
    },
    /// A candidate solved (its verdict needs the regularity, checked best first).
    Candidate {
        /// The reference link.
        reference: String,
        /// The winding.
        winding: Winding,
        /// Whether C is below the flat threshold.
        orthogonal: bool,
        /// C / (d ∫√det 𝔾).
        constraint_residual: f64,
        /// The cost J.
        cost: f64,
    },
    /// A candidate equivalent to one already tried (the same section).
    Skipped {
        /// The reference link.
        reference: String,
        /// The winding.
        winding: Winding,
        /// The reference link of the candidate it equals.
        same_as: String,
        /// Its winding.
        same_as_winding: Winding,
        /// In what sense.
        why: Equivalence,
    },
    /// A candidate left unfinished by the search: even the lower estimate of the cost it could
    /// still reach is above the chosen candidate's.
    Left {
        /// The reference link.
        reference: String,
        /// The winding.
        winding: Winding,
        /// Steps done.
        iterations: usize,
        /// J there.
        cost: f64,
        /// The lower estimate of its final J.
        cost_bound: f64,
        /// The chosen candidate's J.
        chosen_cost: f64,
    },
    /// The coarse-to-fine search chose a candidate on a coarser mesh; it is solved on the finer.
    Chosen {
        /// Elements per coordinate of the search's mesh.
        elements: usize,
        /// The reference link.
        reference: String,
        /// The winding.
        winding: Winding,
        /// Its J there.
        cost: f64,
        /// Elements per coordinate it is solved on next.
        refine_to: usize,
    },
    /// The candidate chosen on a coarser mesh does not pass on `elements`: every candidate is
    /// searched there.
    NotChosen {
        /// Elements per coordinate.
        elements: usize,
        /// The reference link.
        reference: String,
        /// The winding.
        winding: Winding,
    },
    /// A candidate's regularity was checked.
    Regularity {
        /// The reference link.
        reference: String,
        /// The winding.
        winding: Winding,
        /// The minimum over S.
        min_regularity: f64,
    },
    /// Refining to `solver.tolerance`: `done` false when the largest mesh is reached first.
    Refine {
        /// Elements per coordinate of this mesh.
        elements: usize,
        /// Its error estimate (m), where computed.
        estimate: Option<f64>,
        /// The tolerance (m).
        tolerance: f64,
        /// Whether the estimate is below the tolerance.
        done: bool,
    },
    /// The error estimate could not be computed (the map is still valid).
    EstimateFailed {
        /// Why.
        reason: String,
    },
}

/// Grid points of S (shape coordinates) with the lift's regularity there (None: undefined).
pub type RegularitySamples = Vec<(Vec<f64>, Option<f64>)>;

/// Why two candidates are the same search.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Equivalence {
    /// SE(2): the same homotopy class of the flat output relative to the first link (the class's
    /// orthogonal section is unique up to the gauge).
    HomotopyClass,
    /// SE(3): the same initial flat output up to a constant rotation.
    InitialMap,
}

/// Transition map φ(s) = φ0(s) exp(ζ(s)) at s (d coordinates), φ0 the [`Winding`]'s initial map.
pub fn transition<T: Real>(group: &Group, mesh: &impl Basis, w: &[f64], winding: &Winding, s: &[T]) -> Motion<T> {
    let z = mesh.value_at(w, group.dim(), s);
    wound(group, &z, winding, s)
}

/// [`transition`] on a one-dimensional mesh (the 1-D basis without the tensor product's
/// allocations: the evaluator's path for d = 1).
pub fn transition_on_line<T: Real>(group: &Group, mesh: &Mesh, w: &[f64], winding: &Winding, s: T) -> Motion<T> {
    let z = mesh.value(w, group.dim(), s);
    wound(group, &z, winding, &[s])
}

/// [`transition`] on a tensor mesh, through [`transition_on_line`] when it has one factor (the
/// same values without the tensor product's allocations).
fn transition_at<T: Real>(group: &Group, mesh: &TensorMesh, w: &[f64], winding: &Winding, s: &[T]) -> Motion<T> {
    match mesh.factors() {
        [line] => transition_on_line(group, line, w, winding, s[0]),
        _ => transition(group, mesh, w, winding, s),
    }
}

/// φ0(s) exp(ζ) with φ0(s) = exp(θ(s) â) ([`Winding`]).
fn wound<T: Real>(group: &Group, z: &[T], winding: &Winding, s: &[T]) -> Motion<T> {
    let e = group.exp(z);
    if winding.is_zero() {
        return e;
    }
    let angle = winding.angle(s);
    let phi0 = match group {
        Group::Se2 => Motion::of_planar(&Planar { angle, t: [T::zero(), T::zero()] }),
        Group::Se3 => {
            let a = winding.axis;
            group.exp(&[T::zero(), T::zero(), T::zero(), angle * T::c(a[0]), angle * T::c(a[1]), angle * T::c(a[2])])
        }
        _ => return e,
    };
    phi0.compose(&e)
}

/// How far [`Solver::solve_candidate`] re-linearizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Accuracy {
    /// To convergence: the answer.
    Converged,
    /// To well below the distance from the fine answer's restriction: a coarse answer of the
    /// error estimate, which only its difference to the fine answer enters.
    Estimate,
}

/// One solved candidate (reference link, winding of the initial map).
struct CandidateResult {
    reference: usize,
    winding: Winding,
    w: Vec<f64>,
    constraint: f64,
    cost: f64,
    /// ∫√det 𝔾 ds (the shape space's volume).
    shape_length: f64,
    /// d.
    shape_dim: usize,
    iterations: usize,
    converged: bool,
    /// Left unfinished by the candidate search: the lower estimate of its final cost, which was
    /// above the chosen candidate's cost.
    cost_bound: Option<f64>,
    /// (minimum, where), once checked.
    regularity: Option<(f64, Vec<f64>)>,
    /// Where the lift is singular (d > 1, once the regularity is checked).
    singular: Option<SingularSet>,
    /// The regularity's samples behind it.
    sampled: Option<SampledRegularity>,
    /// The regularity grid as far as it was searched (d > 1, once checked).
    grid: Option<RegularityGrid>,
}

impl CandidateResult {
    /// C / (d ∫√det 𝔾): where Δ = TQ the pulled-back forms' trace is d, so 1 then, as for d = 1.
    fn residual(&self) -> f64 {
        self.constraint / (self.shape_dim as f64 * self.shape_length)
    }
}

/// One candidate to solve alone: its reference link, winding and, if any, start coefficients.
struct Start {
    reference: usize,
    winding: Winding,
    w: Option<Vec<f64>>,
    /// The candidate's answer on the mesh half as fine, where the start is that answer prolonged
    /// (coarse to fine, tolerance refinement): the error estimate's half-mesh answer, not solved again.
    half: Option<HalfAnswer>,
}

/// A solved answer on a mesh half as fine: its mesh, coefficients and gauge h.
struct HalfAnswer {
    mesh: TensorMesh,
    w: Vec<f64>,
    gauge: Motion<f64>,
}

/// Whether a solve's chosen candidate passes the search's rule: regular, or orthogonal with a
/// thin singular set (`flat` or `flat_except`).
fn passes(v: &Verdict) -> bool {
    matches!(v.verdict, VerdictKind::Flat | VerdictKind::FlatExcept)
}

/// Unknowns from which a solve searches its candidates on a coarser mesh (see
/// [`Solver::search_mesh`]).
const SEARCH_UNKNOWNS: usize = 2000;

/// Unknowns the coarser search mesh keeps at least.
const SEARCH_COARSE_UNKNOWNS: usize = 800;

/// The re-linearization of one candidate, resumable one step at a time (the candidate search
/// advances several in turn, best first): Gauss–Newton steps on the spline coefficients until
/// the step vanishes or the true C and J stop improving, or, for [`Accuracy::Estimate`], until
/// what remains is far below the distance travelled; at most `solver.max_iterations` (2 for an
/// abelian group, whose models are exact). It ends on the lexicographically lowest (C, J) it met
/// where the last step clearly left it (a re-linearization from a far initial map can climb again
/// once the rotations grow: J 6.94 → 17.4 in the last 15 of 30 steps, measured on the T² robot).
struct Relinearization {
    reference: usize,
    /// The reference link's name (for progress).
    name: String,
    winding: Winding,
    /// The initial map's body velocity per shape direction.
    o0: Vec<Vec<f64>>,
    accuracy: Accuracy,
    group: Group,
    w: Vec<f64>,
    w0: Vec<f64>,
    /// True C and J at `w`.
    c: f64,
    j: f64,
    /// J after each step.
    costs: Vec<f64>,
    last_step: f64,
    /// The lowest (C, J) met and its coefficients.
    best: (f64, f64, Vec<f64>),
    max_iterations: usize,
    shape_length: f64,
    shape_dim: usize,
    /// Some(converged) once ended.
    end: Option<bool>,
    /// The last iterates and their Gauss–Newton steps (w_k, g_k − w_k), oldest first, for the
    /// Anderson extrapolation (see [`anderson`]); empty where it is not used.
    history: Vec<(Vec<f64>, Vec<f64>)>,
    /// The last plain Gauss–Newton step's size, and how many plain steps in a row were at most
    /// half the one before.
    last_plain: f64,
    contracting: usize,
}

impl Relinearization {
    fn new(solver: &Solver, tr: &ShapeTranscription, reference: usize, winding: &Winding, start: Option<Vec<f64>>, accuracy: Accuracy) -> Relinearization {
        let group = solver.bundle.group;
        let o0 = winding.omega0(&group);
        let w = start.filter(|w| w.len() == tr.coefficients()).unwrap_or_else(|| vec![0.0; tr.coefficients()]);
        let (c, j) = tr.functionals(&w, &o0);
        Relinearization {
            reference,
            name: solver.bundle.model.links[reference].name.clone(),
            winding: winding.clone(),
            accuracy,
            group,
            w0: w.clone(),
            best: (c, j, w.clone()),
            w,
            o0,
            c,
            j,
            costs: Vec::new(),
            last_step: f64::INFINITY,
            max_iterations: if group.is_abelian() { 2 } else { solver.options.max_iterations.max(1) },
            shape_length: tr.shape_volume(),
            shape_dim: solver.bundle.shape_dim(),
            end: None,
            history: Vec::new(),
            last_plain: f64::INFINITY,
            contracting: 0,
        }
    }

    /// C / (d ∫√det 𝔾) at the current coefficients.
    fn residual(&self) -> f64 {
        self.scaled(self.c)
    }

    /// C / (d ∫√det 𝔾) for a C of this candidate's transcription.
    fn scaled(&self, c: f64) -> f64 {
        c / (self.shape_dim as f64 * self.shape_length)
    }

    /// A lower estimate of the cost this re-linearization ends on: its J once ended; while C is
    /// not yet below the flat threshold, or before two steps, −∞ (J of a section that is not yet
    /// orthogonal bounds nothing); else J less [`COST_TAIL`] times the larger of the last two
    /// decreases of J (the tail of a contraction by ρ ≤ 0.9 per step; the slowest seen, pan_link
    /// (+1, +1) on the T² robot, contracts by 0.88).
    fn cost_bound(&self) -> f64 {
        if self.end.is_some() {
            return self.j;
        }
        let n = self.costs.len();
        if n < 2 || self.residual() > FLAT_C {
            return f64::NEG_INFINITY;
        }
        let d1 = self.costs[n - 2] - self.costs[n - 1];
        let d0 = if n >= 3 { self.costs[n - 3] - self.costs[n - 2] } else { 0.0 };
        self.j - COST_TAIL * d0.max(d1).max(0.0)
    }

    /// One Gauss–Newton step; sets `end` when the re-linearization is over.
    /// `threads`: cores for this step's assembly.
    fn step(&mut self, tr: &ShapeTranscription, threads: usize, timings: &mut Timings, progress: &mut dyn FnMut(Progress)) -> Result<()> {
        let ta = Instant::now();
        let models = tr.models_on(&self.w, &self.o0, threads);
        timings.assembly += ta.elapsed().as_secs_f64() * 1e3;
        let tq = Instant::now();
        let step = tr.step_on(&models, threads)?;
        timings.qp += tq.elapsed().as_secs_f64() * 1e3;
        let (c_prev, j_prev) = (self.c, self.j);
        let mut trial = self.w.clone();
        let mut smax = tr.apply(&mut trial, &step.delta);
        let it = self.costs.len();
        if !trial.iter().all(|x| x.is_finite()) {
            return Err(Error::Numerical("re-linearization diverged".into()));
        }
        let (mut c, mut j) = tr.functionals(&trial, &self.o0);
        // Step length: the true C and J along the Gauss–Newton direction decide how far to go
        // (see `step_length`). Abelian groups' models are exact; the planar ones converge in
        // 5–10 full steps (and the planar maps stay those of the 1-D solver to round-off).
        if !self.group.is_abelian() && !self.group.is_planar() {
            let (alpha, fc, fj) = step_length(tr, &self.w, &step.delta, &self.o0, (c_prev, j_prev), (c, j), self.shape_length);
            if alpha != 1.0 {
                let scaled: Vec<f64> = step.delta.iter().map(|x| alpha * x).collect();
                trial.clone_from(&self.w);
                smax = tr.apply(&mut trial, &scaled);
                (c, j) = (fc, fj);
            }
        }
        // Anderson extrapolation over the last steps (SE(3): the Gauss–Newton iteration contracts
        // only linearly, by 0.2–0.3 per step on the T² robot), once the iteration contracts (two
        // plain steps in a row at most half the one before, C at the flat threshold), and kept only
        // where the true (C, J) there are lexicographically below the plain step's. Not before:
        // from a far initial map the plain steps wander (J climbing again), and extrapolating
        // them leads elsewhere (measured: base_link (+1, +1) on the T² robot to J 0.48 with a
        // singular set of 37 % of S, where the plain iteration stays above 6.9).
        let plain = smax;
        self.contracting = if plain <= 0.5 * self.last_plain { self.contracting + 1 } else { 0 };
        self.last_plain = plain;
        let converging = self.contracting >= 2 && self.scaled(c) <= FLAT_C;
        if !converging {
            self.history.clear();
        }
        if converging && !self.group.is_abelian() && !self.group.is_planar() {
            let f: Vec<f64> = trial.iter().zip(&self.w).map(|(g, w)| g - w).collect();
            self.history.push((self.w.clone(), f));
            if self.history.len() > ANDERSON_DEPTH + 1 {
                self.history.remove(0);
            }
            if let Some(x) = anderson(&self.history)
                && x.iter().all(|v| v.is_finite())
            {
                let at = tr.functionals(&x, &self.o0);
                if lower(at, (c, j), 1e-14 * self.shape_length) {
                    smax = x.iter().zip(&self.w).fold(0.0f64, |a, (x, w)| a.max((x - w).abs()));
                    trial = x;
                    (c, j) = at;
                }
            }
        }
        self.w = trial;
        (self.c, self.j) = (c, j);
        self.costs.push(j);
        if lower((c, j), (self.best.0, self.best.1), 1e-14 * self.shape_length) {
            self.best = (c, j, self.w.clone());
        }
        progress(Progress::Iteration {
            reference: self.name.clone(),
            winding: self.winding.clone(),
            iteration: it + 1,
            step: smax,
            constraint_residual: self.residual(),
            cost: j,
        });
        let wmax = self.w.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1.0);
        // A small step that shrank tenfold: the iteration contracts, what remains is far below it.
        let small = smax <= 1e-6 * wmax && smax <= 0.1 * self.last_step;
        // C and J at round-off level of their quadrature sums: nothing left to improve.
        let stalled = it > 0 && (c - c_prev).abs() <= 1e-14 * self.shape_length && (j - j_prev).abs() <= 1e-13 * j_prev.abs();
        // Settled: C unchanged beyond its round-off, J by less than SETTLED_COST relative, and a
        // contracting step below SETTLED_STEP of the coefficients. J is stationary at the answer,
        // so its change is quadratic in the distance left: what remains is ~ρ/(1 − ρ) of a step
        // of ≤ 1e-4 of the coefficients, far below any mesh's discretization error (the T² robot
        // at 8×8: 5.6e-2 rad), with J already at its last digits (it ends two to three steps sooner).
        let settled = it > 0
            && (c - c_prev).abs() <= 1e-14 * self.shape_length
            && (j_prev - j).abs() <= SETTLED_COST * j.abs()
            && smax <= SETTLED_STEP * wmax
            && smax <= 0.5 * self.last_step;
        // For an estimate: a step that shrank by ρ < 0.9 leaves about ρ/(1 − ρ) of itself (a
        // geometric tail), wanted ≤ 0.1 % of the distance from the start (of the difference the
        // estimate measures).
        let enough = self.accuracy == Accuracy::Estimate && self.last_step.is_finite() && smax <= 0.9 * self.last_step && {
            let travelled = self.w.iter().zip(&self.w0).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            let rho = smax / self.last_step;
            smax * rho / (1.0 - rho) <= 1e-3 * travelled
        };
        self.last_step = smax;
        if small || stalled || settled || enough {
            self.end = Some(true);
        } else if self.costs.len() >= self.max_iterations {
            self.end = Some(false);
        }
        if self.end.is_some() {
            self.settle();
        }
        Ok(())
    }

    /// Back to the lowest (C, J) met where the last steps clearly left it (C beyond its round-off,
    /// or J by more than 1e-9 relative).
    fn settle(&mut self) {
        let band = 1e-14 * self.shape_length + 1e-9 * self.best.0.abs();
        let worse = self.c > self.best.0 + band || (self.c >= self.best.0 - band && self.j > self.best.1 + 1e-9 * self.best.1.abs());
        if worse {
            self.c = self.best.0;
            self.j = self.best.1;
            self.w.clone_from(&self.best.2);
        }
    }

    /// The candidate's result as it stands (converged or not).
    fn snapshot(&self) -> CandidateResult {
        CandidateResult {
            reference: self.reference,
            winding: self.winding.clone(),
            w: self.w.clone(),
            constraint: self.c,
            cost: self.j,
            shape_length: self.shape_length,
            shape_dim: self.shape_dim,
            iterations: self.costs.len(),
            converged: self.end == Some(true),
            cost_bound: None,
            regularity: None,
            singular: None,
            sampled: None,
            grid: None,
        }
    }
}

/// Relative change of J below which a re-linearization has settled (see `Relinearization::step`).
const SETTLED_COST: f64 = 1e-11;

/// Step (relative to the coefficients' size) below which a re-linearization whose J has settled ends.
const SETTLED_STEP: f64 = 1e-4;

/// Steps the Anderson extrapolation of a re-linearization combines, at most.
const ANDERSON_DEPTH: usize = 3;

/// Anderson extrapolation (type II) of a fixed-point iteration w ↦ g(w) = w + f(w) from its last
/// iterates `history` = [(w_i, f_i)], oldest first: g_k − Σ γ_i (g_{i+1} − g_i) with γ the least
/// squares fit of f_k by the differences f_{i+1} − f_i (normal equations, Tikhonov-damped by
/// 1e-10 of their trace). None before two iterates, or when the fit is degenerate.
fn anderson(history: &[(Vec<f64>, Vec<f64>)]) -> Option<Vec<f64>> {
    let k = history.len().checked_sub(1).filter(|&k| k >= 1)?;
    let (wk, fk) = &history[k];
    let df: Vec<Vec<f64>> = (0..k).map(|i| history[i + 1].1.iter().zip(&history[i].1).map(|(a, b)| a - b).collect()).collect();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut a = DMatrix::<f64>::zeros(k, k);
    let mut rhs = nalgebra::DVector::<f64>::zeros(k);
    for i in 0..k {
        rhs[i] = dot(&df[i], fk);
        for l in 0..=i {
            a[(i, l)] = dot(&df[i], &df[l]);
            a[(l, i)] = a[(i, l)];
        }
    }
    let trace = a.trace();
    if !(trace > 0.0 && trace.is_finite()) {
        return None;
    }
    for i in 0..k {
        a[(i, i)] += 1e-10 * trace;
    }
    let gamma = a.cholesky()?.solve(&rhs);
    // g_k − Σ γ_i ((w_{i+1} + f_{i+1}) − (w_i + f_i)).
    let mut x: Vec<f64> = wk.iter().zip(fk).map(|(w, f)| w + f).collect();
    for i in 0..k {
        let (w1, f1) = &history[i + 1];
        let (w0, f0) = &history[i];
        for (n, xv) in x.iter_mut().enumerate() {
            *xv -= gamma[i] * ((w1[n] + f1[n]) - (w0[n] + f0[n]));
        }
    }
    Some(x)
}

/// How many of its last decreases of J a re-linearization may still lose, at most, in the
/// candidate search's bound (see [`Relinearization::cost_bound`]).
const COST_TAIL: f64 = 10.0;

/// The regularity a lift needs everywhere on S to be regular: [`MIN_REGULARITY`] where the planar
/// 1-D scan finds the minimum itself, [`SINGULAR_REGULARITY`] where a grid `sampled` S (d > 1, or
/// a spatial group) and a point below it belongs to the singular set — a section with a singular
/// set is never called regular everywhere.
pub fn regular_threshold(sampled: bool) -> f64 {
    if sampled { SINGULAR_REGULARITY } else { MIN_REGULARITY }
}

/// Longest multiple of the Gauss–Newton step tried.
const MAX_STEP_LENGTH: f64 = 8.0;

/// The fold search's final bracket as a share of the segment between two grid points ((2/3)¹²,
/// the former ternary search's).
const FOLD_BRACKET: f64 = 7.7e-3;

/// Whether the true (C, J) `a` is lexicographically below `b`: C lower beyond its round-off
/// (`tol` plus 1e-9 relative), else C within it and J lower.
fn lower(a: (f64, f64), b: (f64, f64), tol: f64) -> bool {
    let band = tol + 1e-9 * b.0.abs();
    a.0 < b.0 - band || (a.0 <= b.0 + band && a.1 < b.1)
}

/// Step-length control of the Gauss–Newton re-linearization: the length α ≥ 1 along the step
/// `delta` from `w` (where C, J are `at0`; `at1` at α = 1) with the lexicographically lowest true
/// (C, J) among α = 1, 2 and the minimizer of the parabola through α = 0, 1, 2 of the functional
/// that decides (C where it changes beyond round-off, else J), at most [`MAX_STEP_LENGTH`].
/// Returns α and (C, J) there.
///
/// Why: the models' Hessians are Gauss–Newton ones (Σ ∂Ωᵀ M ∂Ω, the second derivatives of Ω
/// left out). That is exact where the residual vanishes (C of an orthogonal section), but J
/// keeps a residual (Ω + 𝔸 ≠ 0 at its minimum), and where Ω is far from linear in ζ (large
/// rotations, as for the body frame of the T² robot) the left-out term is of the same size: the
/// model curves about twice as much as J along the slowest direction, the full step goes half
/// way, and the iteration contracts only by ~0.5 per step (measured on the T² robot from
/// base_link at m = 8: the best α along the step 3.3, 3.0, 2.5, 2.2, 2.1 in the first five
/// iterations; 24 iterations without the search).
fn step_length(tr: &ShapeTranscription, w: &[f64], delta: &[f64], o0: &[Vec<f64>], at0: (f64, f64), at1: (f64, f64), shape_length: f64) -> (f64, f64, f64) {
    let tol = 1e-14 * shape_length;
    let eval = |alpha: f64| {
        let mut x = w.to_vec();
        let scaled: Vec<f64> = delta.iter().map(|d| alpha * d).collect();
        tr.apply(&mut x, &scaled);
        if x.iter().all(|v| v.is_finite()) { tr.functionals(&x, o0) } else { (f64::INFINITY, f64::INFINITY) }
    };
    let at2 = eval(2.0);
    if !lower(at2, at1, tol) {
        return (1.0, at1.0, at1.1);
    }
    let mut best = (2.0, at2);
    let band = tol + 1e-9 * at1.0.abs();
    let pick = |x: (f64, f64)| if (at2.0 - at1.0).abs() > band { x.0 } else { x.1 };
    let (f0, f1, f2) = (pick(at0), pick(at1), pick(at2));
    let curvature = f2 - 2.0 * f1 + f0;
    let alpha = if curvature > 0.0 { (0.5 - (f1 - f0) / curvature).clamp(2.0, MAX_STEP_LENGTH) } else { 4.0 };
    if alpha > 2.0 {
        let at = eval(alpha);
        if lower(at, best.1, tol) {
            best = (alpha, at);
        }
    }
    (best.0, best.1.0, best.1.1)
}

/// The verdict word from the scale-free residual and, where it matters, the regularity.
/// `singular`: the singular set's fraction of S, where measured (d > 1).
fn verdict_kind(cr: f64, regularity: Option<f64>, singular: Option<f64>) -> Option<VerdictKind> {
    // C is a sum of squares: a negative residual is round-off (−7e-19 seen on T²) unless beyond FLAT_C.
    if cr > APPROX_C || !cr.is_finite() || cr < -FLAT_C {
        return Some(VerdictKind::None);
    }
    let regular = regularity? >= regular_threshold(singular.is_some());
    if !regular && cr <= FLAT_C && singular.is_some_and(|f| f < 1.0) {
        return Some(VerdictKind::FlatExcept);
    }
    Some(match (cr <= FLAT_C, regular) {
        (true, true) => VerdictKind::Flat,
        (false, true) => VerdictKind::Approximate,
        _ => VerdictKind::None,
    })
}

/// The solver: a bundle and options.
pub struct Solver<'a> {
    /// The robot.
    pub bundle: &'a Bundle,
    /// The solver settings.
    pub options: SolverOptions,
    /// The cost that picks among orthogonal sections.
    pub cost: Cost,
    /// The scan of rank Δ over S (a property of Δ, the same for every mesh and trivialization:
    /// done once, though the coarse-to-fine search solves on several meshes).
    rank_scan: std::sync::OnceLock<Vec<ShapePoint>>,
}

/// The quadrature points of one reference trivialization: the transcription's, and the geometry
/// at each (same order).
struct Points {
    quads: Vec<ShapeQuadPoint>,
    geo: Vec<ShapeGeometry>,
    /// Per point, every link's world rotation at q0(s) (computed once, for the gauges).
    link_rotations: std::sync::OnceLock<Vec<Vec<nalgebra::Matrix3<f64>>>>,
}

impl Points {
    fn new(quads: Vec<ShapeQuadPoint>, geo: Vec<ShapeGeometry>) -> Points {
        Points { quads, geo, link_rotations: std::sync::OnceLock::new() }
    }

    /// Per point, the world rotation of each link of `bundle` at q0(s) (the geometry's
    /// configuration).
    fn link_rotations(&self, bundle: &Bundle) -> &[Vec<nalgebra::Matrix3<f64>>] {
        self.link_rotations.get_or_init(|| self.geo.iter().map(|g| bundle.model.kinematics(&g.q).rot).collect())
    }
}

/// Points of a regular grid over S, `n` per factor (coordinate 0 fastest), at
/// lower + length · (i + offset) / n.
fn shape_grid(space: &ShapeSpace, n: usize, offset: f64) -> Vec<Vec<f64>> {
    let meshes: Vec<Mesh> = space.factors().iter().map(|f| Mesh::new(*f, 1)).collect();
    let d = meshes.len();
    (0..n.pow(d as u32))
        .map(|mut k| {
            meshes
                .iter()
                .map(|m| {
                    let i = k % n;
                    k /= n;
                    m.lower() + m.length() * (i as f64 + offset) / n as f64
                })
                .collect()
        })
        .collect()
}

impl<'a> Solver<'a> {
    /// A solver of `bundle` (checked: the cost's frame, the reference link, the gauge).
    pub fn new(bundle: &'a Bundle, options: &SolverOptions) -> Result<Solver<'a>> {
        if let Cost::Frame { frame } = &options.cost {
            bundle.model.link_index(frame).ok_or_else(|| Error::UnknownName {
                kind: "link",
                name: frame.clone(),
                hint: format!(" in solver.cost.frame{}", crate::error::known_names(bundle.model.links.iter().map(|l| l.name.as_str()))),
            })?;
        }
        if options.reference_link != "auto" && bundle.model.link_index(&options.reference_link).is_none() {
            return Err(Error::UnknownName {
                kind: "link",
                name: options.reference_link.clone(),
                hint: format!(" in solver.reference_link (or auto){}", crate::error::known_names(bundle.model.links.iter().map(|l| l.name.as_str()))),
            });
        }
        if let Some(l) = bundle.model.link_index(&options.reference_link)
            && !bundle.is_rigidly_moved(l)
        {
            return Err(Error::Problem(format!(
                "solver.reference_link '{}' is not carried rigidly by the symmetry (it is not below the last symmetry joint), so it induces no trivialization",
                options.reference_link
            )));
        }
        if let Gauge::Pinned { shape, .. } = &options.gauge {
            match bundle.space.factors() {
                [ShapeDomain::Interval { lower, upper }] if *shape < *lower || *shape > *upper => {
                    return Err(Error::Problem(format!("solver.gauge.shape = {shape} is outside the shape space [{lower}, {upper}]")));
                }
                [_] => {}
                _ => {
                    return Err(Error::Unsupported(format!(
                        "solver.gauge pinned at one shape coordinate, but the shape space has dimension {} ({}): use gauge: auto",
                        bundle.shape_dim(),
                        bundle.shape_name()
                    )));
                }
            }
        }
        Ok(Solver { bundle, options: options.clone(), cost: options.cost.clone(), rank_scan: std::sync::OnceLock::new() })
    }

    /// `auto`: one link per rigid body carried by G (links welded by fixed joints induce the same
    /// section up to the gauge, so only the body's first link is tried).
    fn reference_candidates(&self) -> Vec<usize> {
        if self.options.reference_link == "auto" {
            let m = &self.bundle.model;
            let welded = |l: usize| {
                m.links[l].parent_joint.is_some_and(|j| m.joints[j].kind == crate::model::JointKind::Fixed && self.bundle.is_rigidly_moved(m.joints[j].parent))
            };
            (0..m.links.len()).filter(|&l| self.bundle.is_rigidly_moved(l) && !welded(l)).collect()
        } else {
            self.bundle.model.link_index(&self.options.reference_link).into_iter().collect()
        }
    }

    /// Whether factor r's initial maps can wind: a rotation in G over a circle.
    fn winds(&self, r: usize) -> bool {
        !self.bundle.group.is_abelian() && self.bundle.space.factors()[r] == ShapeDomain::Circle
    }

    /// The initial maps' windings for the reference `link`.
    ///
    /// SE(2): 0, +1, −1 turns about +y around each factor that can wind (factor 0 fastest): the
    /// homotopy classes are the integers. SE(3): the classes of maps into SO(3) are the parities of
    /// the turns, so one turn around each set of winding factors (none, each, both, …), about the
    /// joint axis of the set's first factor in `link`'s frame at the home shape
    /// ([`Self::winding_axis`]): φ0 turns the flat output back by that joint's angle.
    fn windings(&self, link: usize) -> Vec<Winding> {
        let d = self.bundle.shape_dim();
        let winding: Vec<usize> = (0..d).filter(|&r| self.winds(r)).collect();
        if self.bundle.group == Group::Se3 {
            return (0..1usize << winding.len())
                .map(|set| {
                    let factors: Vec<usize> = winding.iter().enumerate().filter(|(i, _)| set >> i & 1 == 1).map(|(_, r)| *r).collect();
                    let mut w = Winding::zero(d);
                    if let Some(&first) = factors.first() {
                        factors.iter().for_each(|&r| w.turns[r] = 1);
                        w.axis = self.winding_axis(link, first);
                    }
                    w
                })
                .collect();
        }
        let mut out = vec![Winding::zero(d)];
        for r in winding {
            out = [0, 1, -1]
                .iter()
                .flat_map(|k| {
                    out.iter().map(move |w| {
                        let mut w = w.clone();
                        w.turns[r] = *k;
                        w
                    })
                })
                .collect();
        }
        out
    }

    /// The home shape: every coordinate at 0, clamped into its factor.
    fn home_shape(&self) -> Vec<f64> {
        self.bundle
            .space
            .factors()
            .iter()
            .map(|f| match f {
                ShapeDomain::Circle => 0.0,
                ShapeDomain::Interval { lower, upper } => 0.0f64.clamp(*lower, *upper),
            })
            .collect()
    }

    /// The axis of shape factor r's joint in `link`'s frame at the home shape (+y if the factor's
    /// coordinate belongs to no one-axis joint, which the bundle does not build).
    fn winding_axis(&self, link: usize, r: usize) -> [f64; 3] {
        let b = self.bundle;
        let Some(joint) = b.model.joints.iter().find(|j| j.nq == 1 && j.idx_q == b.shape_coords[r]) else {
            return PLANAR_AXIS;
        };
        let q = b.configuration_at(&self.home_shape(), &Motion::identity(), link);
        let kin = b.model.kinematics(&q);
        let a = kin.rot[link].transpose() * kin.rot[joint.child] * joint.axis;
        let a = a / a.norm();
        [a.x, a.y, a.z]
    }

    /// The rotation of candidate (`link`, `k`)'s initial flat output, R_link(s) exp(θ(s) â)ᵀ, on a
    /// grid of S (7 points per factor, off the factors' ends), with the shape's base pose fixed.
    fn initial_rotations(&self, link: usize, k: &Winding) -> Vec<nalgebra::Matrix3<f64>> {
        let b = self.bundle;
        let n = 7;
        let axes: Vec<Vec<f64>> = b
            .space
            .factors()
            .iter()
            .map(|f| {
                let (lo, hi) = match f {
                    ShapeDomain::Circle => (0.0, std::f64::consts::TAU),
                    ShapeDomain::Interval { lower, upper } => (*lower, *upper),
                };
                (0..n).map(|i| lo + (hi - lo) * (i as f64 + 0.37) / n as f64).collect()
            })
            .collect();
        let mut out = Vec::new();
        let count = axes.iter().map(|a| a.len()).product::<usize>();
        for flat in 0..count {
            let mut rest = flat;
            let s: Vec<f64> = axes
                .iter()
                .map(|a| {
                    let x = a[rest % a.len()];
                    rest /= a.len();
                    x
                })
                .collect();
            let q = b.configuration_at(&s, &Motion::identity(), 0);
            let kin = b.model.kinematics(&q);
            let phi0 = wound(&b.group, &vec![0.0; b.group.dim()], k, &s);
            out.push(kin.rot[link] * phi0.r.transpose());
        }
        out
    }

    /// How many times `link` turns relative to `base` as the shape goes once around each circle
    /// factor (the others at their lower end; 0 on factors that cannot wind). A candidate
    /// (link, k) searches the sections whose flat output turns `relative_winding(link, base) − k`
    /// times relative to `base`: its homotopy class.
    fn relative_winding(&self, link: usize, base: usize) -> Vec<i32> {
        let b = self.bundle;
        let d = b.shape_dim();
        let lower: Vec<f64> = b.space.factors().iter().map(|f| Mesh::new(*f, 1).lower()).collect();
        (0..d)
            .map(|r| {
                if !self.winds(r) || link == base {
                    return 0;
                }
                let n = 64;
                let mut total = 0.0;
                let mut prev: Option<f64> = None;
                let mut first = 0.0;
                for i in 0..n {
                    let mut s = lower.clone();
                    s[r] = std::f64::consts::TAU * i as f64 / n as f64;
                    let q = b.configuration_at(&s, &Motion::identity(), base);
                    let kin = b.model.kinematics(&q);
                    let a = Motion { r: kin.rot[link], t: kin.pos[link] }.planar().angle;
                    match prev {
                        Some(p) => total += crate::real::wrap_angle(a - p),
                        None => first = a,
                    }
                    prev = Some(a);
                }
                if let Some(p) = prev {
                    total += crate::real::wrap_angle(first - p);
                }
                (total / std::f64::consts::TAU).round() as i32
            })
            .collect()
    }

    fn points(&self, mesh: &TensorMesh, reference: usize) -> Result<Points> {
        let nodes = mesh.quadrature(self.options.quadrature);
        let geo: Vec<ShapeGeometry> = nodes.iter().map(|q| self.bundle.geometry(&q.s, reference)).collect();
        self.with_quads(mesh, &nodes, geo, reference)
    }

    /// The transcription's points from the geometry at each quadrature point.
    fn with_quads(&self, mesh: &TensorMesh, nodes: &[QuadraturePoint], geo: Vec<ShapeGeometry>, reference: usize) -> Result<Points> {
        let quads = nodes.iter().zip(&geo).map(|(q, g)| self.quad_point(mesh, q, reference, g)).collect::<Result<Vec<_>>>()?;
        Ok(Points::new(quads, geo))
    }

    /// A quadrature point with its geometry in `reference`'s trivialization.
    fn quad_point(&self, mesh: &TensorMesh, q: &QuadraturePoint, reference: usize, geo: &ShapeGeometry) -> Result<ShapeQuadPoint> {
        let degenerate = || {
            let name = &self.bundle.model.links[reference].name;
            Error::Numerical(format!("degenerate geometry in the trivialization of '{name}' (horizontal shape metric not positive)"))
        };
        if geo.k.iter().any(|x| !x.is_finite()) || geo.shape_metric.iter().any(|x| !x.is_finite()) {
            return Err(degenerate());
        }
        let cost_connection = match &self.cost {
            Cost::Frame { frame } => match self.bundle.model.link_index(frame) {
                Some(l) => self.bundle.frame_connection(&q.s, reference, l, true).1,
                None => geo.connection.clone(),
            },
            Cost::Momentum => geo.connection.clone(),
        };
        ShapeQuadPoint::new(mesh, q, &geo.shape_metric, geo.k.clone(), geo.locked_inertia.clone(), cost_connection).map_err(|_| degenerate())
    }

    /// The points of `link`'s trivialization from those of `base`'s, by the change of
    /// trivialization instead of the geometry anew. With g_link = g χ(s) (χ and a_i = ∂_iχ χ⁻¹ from
    /// [`Bundle::frame_connection`]), body velocities are ξ = Ad_χ ξ′ − Σ_i a_i ṡ_i, so every
    /// quadratic form on (ṡ, ξ) — the metric, K — is pulled back by J = [[I, 0], [−a, Ad_χ]]; the
    /// locked inertia, connection and m follow from the metric, 𝔾 and rank Δ are invariant. Checked
    /// at the first point against the geometry computed in `link`'s trivialization (any
    /// disagreement beyond round-off, e.g. a model whose projection onto G is not equivariant:
    /// computed anew).
    fn retrivialized(&self, mesh: &TensorMesh, base_points: &Points, base: usize, link: usize) -> Result<Points> {
        let nodes = mesh.quadrature(self.options.quadrature);
        let moved: Option<Vec<ShapeGeometry>> =
            (nodes.len() == base_points.geo.len()).then(|| base_points.geo.iter().map(|g| self.change_trivialization(g, base, link)).collect()).flatten();
        let agrees = match (&moved, base_points.geo.first()) {
            (Some(m), Some(g)) => {
                let direct = self.bundle.geometry(&g.s, link);
                let close = |a: &DMatrix<f64>, b: &DMatrix<f64>| (a - b).amax() <= 1e-9 * b.amax().max(1e-300);
                close(&m[0].k, &direct.k)
                    && close(&m[0].locked_inertia, &direct.locked_inertia)
                    && (&m[0].connection - &direct.connection).amax() <= 1e-9 * direct.connection.amax().max(1.0)
                    && close(&m[0].shape_metric, &direct.shape_metric)
            }
            _ => false,
        };
        match moved {
            Some(m) if agrees => self.with_quads(mesh, &nodes, m, link),
            _ => self.points(mesh, link),
        }
    }

    /// See [`Self::retrivialized`]; None where the coordinates are not (ṡ, Lie algebra).
    fn change_trivialization(&self, geo: &ShapeGeometry, base: usize, link: usize) -> Option<ShapeGeometry> {
        let b = self.bundle;
        let group = b.group;
        let dim = group.dim();
        let d = geo.s.len();
        let n = dim + d;
        if geo.metric.nrows() != n || geo.k.nrows() != n || geo.t.ncols() != n {
            return None;
        }
        let (chi, a) = b.frame_connection(&geo.s, base, link, false);
        let mut jc = DMatrix::zeros(n, n);
        for i in 0..d {
            jc[(i, i)] = 1.0;
            for k in 0..dim {
                jc[(d + k, i)] = -a[(k, i)];
            }
        }
        for k in 0..dim {
            let mut e = vec![0.0; dim];
            e[k] = 1.0;
            let col = group.adjoint(&chi, &e);
            for r in 0..dim {
                jc[(d + r, d + k)] = col[r];
            }
        }
        let metric = jc.transpose() * &geo.metric * &jc;
        let k = jc.transpose() * &geo.k * &jc;
        metric.view((d, d), (dim, dim)).into_owned().cholesky()?;
        let com = chi.inverse().apply(&nalgebra::Vector3::from(geo.com));
        // T′ = [∂q0′/∂s_i | generators at q0′] at the link's own q0′(s) (kinematics only).
        let q = b.configuration_at(&geo.s, &Motion::identity(), link);
        let mut t = DMatrix::zeros(n, n);
        for i in 0..d {
            let qd = b.configuration_at(&crate::real::variables(&geo.s, i), &Motion::identity(), link);
            t.set_column(i, &nalgebra::DVector::from_vec(b.model.tangent(&qd)));
        }
        t.view_mut((0, d), (n, dim)).copy_from(&b.generators(&q));
        Some(ShapeGeometry::from_blocks(geo.s.clone(), q, t, metric, geo.rank_delta, k, [com.x, com.y, com.z], d))
    }

    /// Solve: try the candidates (one per homotopy class), verify the best, keep it.
    ///
    /// Every answer carries its error estimate (see [`ErrorEstimate`]); with `solver.tolerance`
    /// the mesh is refined (elements doubled, the chosen candidate re-solved) until the estimate
    /// is below it, or the mesh reaches the largest allowed size.
    pub fn solve(&self, progress: &mut dyn FnMut(Progress)) -> Result<Section> {
        let t0 = Instant::now();
        let mut section = self.solve_on(self.options.elements, None, true, progress)?;
        if let Some(tolerance) = self.options.tolerance {
            loop {
                let estimate = section.error_estimate.as_ref().map(|e| e.position.max(e.angle));
                if estimate.is_some_and(|e| e <= tolerance) {
                    break;
                }
                let elements = section.mesh.elements * 2;
                if elements > MAX_ELEMENTS {
                    progress(Progress::Refine { elements: section.mesh.elements, estimate, tolerance, done: false });
                    break;
                }
                progress(Progress::Refine { elements, estimate, tolerance, done: true });
                let start = self.start_from(&section, elements)?;
                let mut refined = self.solve_on(elements, Some(start), true, progress)?;
                refined.candidates = section.candidates.clone();
                section = refined;
            }
            let met = section.error_estimate.as_ref().is_some_and(|e| e.position.max(e.angle) <= tolerance);
            section.tolerance = Some(ToleranceOutcome { tolerance, met, elements: section.mesh.elements });
        }
        section.timings_ms.total = t0.elapsed().as_secs_f64() * 1e3;
        Ok(section)
    }

    /// One solve on `elements` elements per shape coordinate: every candidate (or only `only`,
    /// from its start), verified, with its error estimate if `estimate`.
    ///
    /// With `search: coarse_to_fine` (the default) on a large problem (see [`Self::search_mesh`])
    /// the candidates are searched on the mesh half as fine (recursively), and only the chosen one
    /// is solved here, from that answer prolonged (the same spline: few steps remain). Should it
    /// not pass here (regular, or orthogonal with a thin singular set), every candidate is
    /// searched here after all.
    fn solve_on(&self, elements: usize, only: Option<Start>, estimate: bool, progress: &mut dyn FnMut(Progress)) -> Result<Section> {
        if only.is_none()
            && let Some(coarse_elements) = self.search_mesh(elements)
        {
            // A coarse search that fails (numerically) or finds nothing leaves the search to this mesh.
            let coarse = self.solve_on(coarse_elements, None, false, progress).ok().filter(|c| passes(&c.verdict));
            if let Some(coarse) = coarse {
                progress(Progress::Chosen {
                    elements: coarse_elements,
                    reference: coarse.reference_link.clone(),
                    winding: coarse.winding.clone(),
                    cost: coarse.verdict.cost,
                    refine_to: elements,
                });
                let fine = self.start_from(&coarse, elements).and_then(|start| self.solve_on(elements, Some(start), estimate, progress));
                match fine {
                    Ok(mut fine) if passes(&fine.verdict) => {
                        let refined = fine.candidates.pop();
                        fine.candidates = coarse.candidates;
                        for c in fine.candidates.iter_mut().filter(|c| c.elements.is_none()) {
                            c.elements = Some(coarse_elements);
                        }
                        if let Some(refined) = refined
                            && let Some(c) = fine.candidates.iter_mut().find(|c| c.reference_link == refined.reference_link && c.winding == refined.winding)
                        {
                            *c = refined;
                        }
                        fine.timings_ms.add(&coarse.timings_ms);
                        return Ok(fine);
                    }
                    _ => progress(Progress::NotChosen { elements, reference: coarse.reference_link.clone(), winding: coarse.winding.clone() }),
                }
            }
        }
        std::thread::scope(|scope| self.solve_in(scope, elements, only, estimate, progress))
    }

    /// The mesh the candidates of a solve on `elements` are searched on, if coarser: half as
    /// fine where `search` is `coarse_to_fine`, `elements` is even, the coarse mesh keeps ≥ 4
    /// elements per coordinate, and the problem is large: ≥ [`SEARCH_UNKNOWNS`] unknowns here and
    /// ≥ [`SEARCH_COARSE_UNKNOWNS`] on the coarse mesh (the T² robot: 8×8 = 3456 unknowns is
    /// searched on 4×4 = 864, 16×16 on 4×4 through 8×8; no planar 1-D mesh up to 128 elements is).
    fn search_mesh(&self, elements: usize) -> Option<usize> {
        let unknowns = |m: usize| SectionMesh::new(&self.bundle.space, m).tensor().scalar_dofs() * self.bundle.group.dim();
        let coarse = elements / 2;
        (self.options.search == crate::problem::Search::CoarseToFine
            && elements.is_multiple_of(2)
            && coarse >= 4
            && unknowns(elements) >= SEARCH_UNKNOWNS
            && unknowns(coarse) >= SEARCH_COARSE_UNKNOWNS)
            .then_some(coarse)
    }

    /// `section`'s candidate as the start of a solve on `elements`: its answer prolonged.
    fn start_from(&self, section: &Section, elements: usize) -> Result<Start> {
        let Some(reference) = self.bundle.model.link_index(&section.reference_link) else {
            return Err(Error::Numerical(format!("the chosen reference link '{}' is not in the model", section.reference_link)));
        };
        let fine = SectionMesh::new(&self.bundle.space, elements).tensor();
        let coarse = section.mesh.tensor();
        let w = coarse.prolong(&section.coefficients, self.bundle.group.dim(), &fine)?;
        let half = (section.mesh.elements * 2 == elements).then(|| HalfAnswer { mesh: coarse, w: section.coefficients.clone(), gauge: section.gauge });
        Ok(Start { reference, winding: section.winding.clone(), w: Some(w), half })
    }

    /// [`Self::solve_on`] with `scope` for work beside the main line.
    fn solve_in<'s, 'e>(
        &'e self,
        scope: &'s std::thread::Scope<'s, 'e>,
        elements: usize,
        only: Option<Start>,
        estimate: bool,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Section> {
        let t0 = Instant::now();
        let section_mesh = SectionMesh::new(&self.bundle.space, elements);
        let mesh = section_mesh.tensor();
        let mut timings = Timings::default();
        let links = match &only {
            Some(start) => vec![start.reference],
            None => self.reference_candidates(),
        };
        let Some(&base) = links.first() else {
            return Err(Error::Model("no reference link to try".into()));
        };
        let name = |l: usize| self.bundle.model.links[l].name.clone();
        // SE(2): one candidate per homotopy class, in link order (the class's section is unique).
        // SE(3): the section's exponential chart is local (rotations below π), so one class holds
        // several local answers; a candidate is skipped only when its initial flat output is one
        // already tried, up to a constant rotation (then the transcriptions agree).
        let planar = self.bundle.group.is_planar();
        let mut plan: Vec<(usize, Vec<Winding>)> = Vec::new();
        let mut classes: Vec<(Vec<i32>, usize, Winding)> = Vec::new();
        let mut initial: Vec<(Vec<nalgebra::Matrix3<f64>>, usize, Winding)> = Vec::new();
        for link in links {
            let rel = if planar { self.relative_winding(link, base) } else { Vec::new() };
            let mut todo = Vec::new();
            let windings = match &only {
                Some(start) => vec![start.winding.clone()],
                None => self.windings(link),
            };
            for k in windings {
                let same = if only.is_some() {
                    None
                } else if planar {
                    let class: Vec<i32> = rel.iter().zip(&k.turns).map(|(r, k)| r - k).collect();
                    let same = classes.iter().find(|c| c.0 == class).map(|c| (c.1, c.2.clone(), Equivalence::HomotopyClass));
                    if same.is_none() {
                        classes.push((class, link, k.clone()));
                    }
                    same
                } else {
                    let rot = self.initial_rotations(link, &k);
                    let constant = |a: &[nalgebra::Matrix3<f64>]| {
                        let first = a[0].transpose() * rot[0];
                        a.iter().zip(&rot).all(|(x, y)| (x.transpose() * y - first).abs().max() <= 1e-9)
                    };
                    let same = initial.iter().find(|c| constant(&c.0)).map(|c| (c.1, c.2.clone(), Equivalence::InitialMap));
                    if same.is_none() {
                        initial.push((rot, link, k.clone()));
                    }
                    same
                };
                match same {
                    Some((l0, k0, why)) => progress(Progress::Skipped { reference: name(link), winding: k, same_as: name(l0), same_as_winding: k0, why }),
                    None => todo.push(k),
                }
            }
            if !todo.is_empty() {
                plan.push((link, todo));
            }
        }
        // Geometry, then the candidates, each spread over the cores. On a small problem a thread
        // costs more than it saves (measured: the planar m = 8, 216 unknowns, is 10 % slower on
        // 2); from 16 elements, or 500 unknowns (a step of the T² robot takes ~0.04 s at 4×4, 864
        // unknowns, ~0.15 s at 8×8), it pays.
        let available = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let unknowns = mesh.scalar_dofs() * self.bundle.group.dim();
        let threads = self.options.threads.unwrap_or(if elements < 16 && unknowns < 500 { 1 } else { available });
        // On one thread by that choice (not by solver.threads) and with a second core, the scan of
        // rank Δ runs beside everything up to the verdict (it is needed only there).
        let beside = (threads == 1 && self.options.threads.is_none() && available > 1).then(|| scope.spawn(move || self.rank_changes(base)));
        // Geometry in the first link's trivialization, its points in chunks beside the scan of
        // rank Δ over S (a property of Δ ⊂ TQ, the same in every trivialization, so done once);
        // the other links' by the change of trivialization (a kinematic evaluation per point).
        let tg = Instant::now();
        let first = plan[0].0;
        let nodes = mesh.quadrature(self.options.quadrature);
        report_geometry(progress, name(first), nodes.len());
        let chunk = nodes.len().div_ceil(if threads > 1 { 2 * threads } else { 1 }).max(1);
        let mut geo_jobs: Vec<Option<&[QuadraturePoint]>> = nodes.chunks(chunk).map(Some).collect();
        if beside.is_none() {
            geo_jobs.push(None);
        }
        let geometry = parallel_map(&geo_jobs, threads, progress, |job, _| match job {
            Some(pts) => (pts.iter().map(|q| self.bundle.geometry(&q.s, first)).collect(), Vec::new()),
            None => (Vec::new(), self.rank_changes(base)),
        });
        let mut first_geo = Vec::with_capacity(nodes.len());
        let mut rank_changes = Vec::new();
        for (job, (g, ranks)) in geo_jobs.iter().zip(geometry) {
            match job {
                Some(_) => first_geo.extend(g),
                None => rank_changes = ranks,
            }
        }
        let mut points: Vec<(usize, Points)> = vec![(first, self.with_quads(&mesh, &nodes, first_geo, first)?)];
        for (link, _) in &plan[1..] {
            report_geometry(progress, name(*link), nodes.len());
            let moved = self.retrivialized(&mesh, &points[0].1, first, *link)?;
            points.push((*link, moved));
        }
        timings.geometry += tg.elapsed().as_secs_f64() * 1e3;
        let transcriptions =
            points.iter().map(|(_, p)| ShapeTranscription::new(self.bundle.group, &mesh, &p.quads, self.options.null_tolerance)).collect::<Result<Vec<_>>>()?;
        let jobs: Vec<(usize, usize, Winding)> = plan.iter().enumerate().flat_map(|(i, (link, ks))| ks.iter().map(move |k| (i, *link, k.clone()))).collect();
        let (start, half) = only.map_or((None, None), |o| (o.w, o.half));
        let (mut results, chosen) = self.search(&mesh, &transcriptions, &jobs, start, threads, &mut timings, progress)?;
        drop(transcriptions);
        let tv = Instant::now();
        // Else the orthogonal candidate with the smallest singular set, else the smallest residual.
        let least_singular = (0..results.len())
            .filter(|&i| results[i].residual() <= FLAT_C)
            .filter_map(|i| results[i].singular.as_ref().filter(|s| s.fraction < 1.0).map(|s| (i, s.fraction)))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(results[a.0].cost.total_cmp(&results[b.0].cost)))
            .map(|(i, _)| i);
        let chosen = match chosen.or(least_singular) {
            Some(i) => i,
            None => (0..results.len()).min_by(|&a, &b| results[a].residual().total_cmp(&results[b].residual())).unwrap_or(0),
        };
        // The chosen candidate's regularity in full (the others' as far as it decided).
        let d = self.bundle.shape_dim();
        let r = &mut results[chosen];
        if let Some(mut g) = r.grid.take() {
            self.complete_folds(&mesh, r.reference, &r.winding, &r.w, &mut g);
            r.regularity = Some(g.minimum(d));
            r.singular = Some(g.singular_set());
            r.sampled = Some(g.sampled(d));
        } else if r.regularity.is_none() {
            let (reg, singular, _) = self.regularity_and_singular_set(&mesh, r.reference, &r.winding, &r.w, false);
            r.regularity = Some(reg);
            (r.singular, r.sampled) = singular.unzip();
        }
        let candidates = results
            .iter()
            .map(|r| CandidateSummary {
                reference_link: name(r.reference),
                winding: r.winding.clone(),
                constraint_residual: r.residual(),
                cost: r.cost,
                min_regularity: r.regularity.as_ref().map(|x| x.0),
                verdict: verdict_kind(r.residual(), r.regularity.as_ref().map(|x| x.0), r.singular.as_ref().map(|x| x.fraction)),
                singular_fraction: r.singular.as_ref().map(|x| x.fraction),
                iterations: r.iterations,
                converged: r.converged,
                cost_bound: r.cost_bound,
                elements: None,
            })
            .collect();
        let best = results.swap_remove(chosen);
        let Some(ref_points) = points.iter().find(|(l, _)| *l == best.reference).map(|(_, p)| p) else {
            return Err(Error::Numerical("the chosen candidate's points are missing".into()));
        };
        if let Some(scan) = beside {
            rank_changes = scan.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
        }
        let verdict = self.verdict(&best, &ref_points.geo, rank_changes);
        let gauge = self.gauge(&mesh, ref_points, best.reference, &best.winding, &best.w)?;
        timings.verification += tv.elapsed().as_secs_f64() * 1e3;
        let te = Instant::now();
        let answer = Answer { mesh: &mesh, winding: &best.winding, w: &best.w, gauge };
        let error_estimate = match estimate.then(|| self.error_estimate(&answer, best.reference, ref_points, half.as_ref())) {
            None => None,
            Some(Ok(e)) => e,
            Some(Err(e)) => {
                progress(Progress::EstimateFailed { reason: e.to_string() });
                None
            }
        };
        timings.error_estimate = te.elapsed().as_secs_f64() * 1e3;
        timings.total = t0.elapsed().as_secs_f64() * 1e3;
        Ok(Section {
            error_estimate,
            tolerance: None,
            reference_link: name(best.reference),
            winding: best.winding,
            mesh: section_mesh,
            quadrature: self.options.quadrature,
            coefficients: best.w,
            gauge,
            verdict,
            candidates,
            timings_ms: timings,
        })
    }

    /// The candidate search: the candidates' re-linearizations advanced best first, verified in
    /// order of cost. Returns every candidate as far as it went and the chosen one, if any passed.
    ///
    /// The rule it implements: among the orthogonal candidates in order of their final cost J, the
    /// first with a regular lift, or (d > 1 or SE(3)) a thin singular set (≤ [`THIN_SINGULAR`]),
    /// wins; without one, the nearly orthogonal ones by residual. Rather than running every
    /// candidate to its end first, the candidate with the lowest [`Relinearization::cost_bound`]
    /// is advanced (with the next ones, up to `threads`, beside it), and one whose
    /// re-linearization has ended is verified once its J is the lowest bound left: no candidate
    /// still running can then end below it. The first that passes wins, and the others are left
    /// where they are, their bound above its cost (`cost_bound` in their summary). Measured on
    /// the T² robot at 8×8: 46 steps instead of 180, the same choice.
    #[allow(clippy::too_many_arguments)]
    fn search(
        &self,
        mesh: &TensorMesh,
        transcriptions: &[ShapeTranscription],
        jobs: &[(usize, usize, Winding)],
        start: Option<Vec<f64>>,
        threads: usize,
        timings: &mut Timings,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<(Vec<CandidateResult>, Option<usize>)> {
        let name = |l: usize| self.bundle.model.links[l].name.clone();
        // A start is given for a single candidate (refined from a coarser mesh).
        let start = start.filter(|_| jobs.len() == 1);
        let mut runs: Vec<Relinearization> =
            jobs.iter().map(|(i, link, k)| Relinearization::new(self, &transcriptions[*i], *link, k, start.clone(), Accuracy::Converged)).collect();
        // Per candidate: verified (passed or not), or set aside (ended, not orthogonal).
        let mut decided = vec![false; runs.len()];
        let mut verified: Vec<Option<CandidateResult>> = (0..runs.len()).map(|_| None).collect();
        let mut chosen = None;
        // Where steps are cheap (below 500 unknowns, e.g. every planar 1-D mesh) and several cores
        // are used, the candidates run to their ends side by side, as with `exhaustive`: threads
        // spawned per step would cost more than the steps (measured: planar m = 32, +1 ms).
        let cheap = threads > 1 && transcriptions.iter().all(|t| t.coefficients() < 500);
        if self.options.search == crate::problem::Search::Exhaustive || cheap {
            let all: Vec<usize> = (0..runs.len()).collect();
            self.advance_all(transcriptions, jobs, &mut runs, &all, threads, true, timings, progress)?;
        }
        while chosen.is_none() {
            let mut open: Vec<usize> = (0..runs.len()).filter(|&i| !decided[i]).collect();
            if open.is_empty() {
                break;
            }
            open.sort_by(|&a, &b| runs[a].cost_bound().total_cmp(&runs[b].cost_bound()));
            let head = open[0];
            if runs[head].end.is_some() {
                decided[head] = true;
                if runs[head].residual() > FLAT_C {
                    continue;
                }
                let (r, passed) = self.verify(mesh, &runs[head], timings, progress);
                verified[head] = Some(r);
                if passed {
                    chosen = Some(head);
                }
                continue;
            }
            // The head and the next running ones, one step each, side by side.
            let batch: Vec<usize> = open.iter().copied().take_while(|&i| runs[i].end.is_none()).take(threads.max(1)).collect();
            self.advance_all(transcriptions, jobs, &mut runs, &batch, threads, false, timings, progress)?;
        }
        if chosen.is_none() {
            // Every candidate has ended and no orthogonal one passed: the nearly orthogonal ones
            // by residual.
            let mut near: Vec<usize> =
                (0..runs.len()).filter(|&i| verified[i].is_none() && runs[i].residual() > FLAT_C && runs[i].residual() <= APPROX_C).collect();
            near.sort_by(|&a, &b| runs[a].residual().total_cmp(&runs[b].residual()));
            for i in near {
                let (r, passed) = self.verify(mesh, &runs[i], timings, progress);
                verified[i] = Some(r);
                if passed {
                    chosen = Some(i);
                    break;
                }
            }
        }
        let bar = chosen.and_then(|c| verified[c].as_ref()).map(|r| r.cost);
        let mut results = Vec::with_capacity(runs.len());
        for (run, checked) in runs.into_iter().zip(verified) {
            let result = match checked {
                Some(r) => r,
                None => {
                    let left = run.end.is_none();
                    let bound = run.cost_bound();
                    let mut r = run.snapshot();
                    if let (true, Some(chosen_cost)) = (left, bar) {
                        r.cost_bound = Some(bound);
                        progress(Progress::Left {
                            reference: name(r.reference),
                            winding: r.winding.clone(),
                            iterations: r.iterations,
                            cost: r.cost,
                            cost_bound: bound,
                            chosen_cost,
                        });
                    }
                    r
                }
            };
            results.push(result);
        }
        Ok((results, chosen))
    }

    /// Advances the runs at `batch` (indices into `runs`, of `jobs`) side by side on up to
    /// `threads` threads: one step each, or with `to_end` each to its end. A step alone on the
    /// cores uses those the batch leaves for its assembly and factorization.
    #[allow(clippy::too_many_arguments)]
    fn advance_all(
        &self,
        transcriptions: &[ShapeTranscription],
        jobs: &[(usize, usize, Winding)],
        runs: &mut [Relinearization],
        batch: &[usize],
        threads: usize,
        to_end: bool,
        timings: &mut Timings,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<()> {
        let items: Vec<std::sync::Mutex<(usize, &mut Relinearization)>> =
            runs.iter_mut().enumerate().filter(|(i, _)| batch.contains(i)).map(std::sync::Mutex::new).collect();
        let inner = if to_end { 1 } else { (threads / items.len().max(1)).max(1) };
        let stepped = parallel_map(&items, threads, progress, |item, report| {
            let mut t = Timings::default();
            let Ok(mut guard) = item.lock() else {
                return (Err(Error::Numerical("a candidate's re-linearization was lost".into())), t);
            };
            let (i, run) = &mut *guard;
            let mut r = Ok(());
            while r.is_ok() && run.end.is_none() {
                r = self.advance(&transcriptions[jobs[*i].0], run, inner, &mut t, report);
                if !to_end {
                    break;
                }
            }
            (r, t)
        });
        for (r, t) in stepped {
            timings.assembly += t.assembly;
            timings.qp += t.qp;
            r?;
        }
        Ok(())
    }

    /// The ended `run`'s result with its regularity checked, and whether it passes the search's
    /// rule (a regular lift, or an orthogonal section with a thin singular set).
    fn verify(&self, mesh: &TensorMesh, run: &Relinearization, timings: &mut Timings, progress: &mut dyn FnMut(Progress)) -> (CandidateResult, bool) {
        let tv = Instant::now();
        let mut r = run.snapshot();
        let (reg, singular, grid) = self.regularity_and_singular_set(mesh, r.reference, &r.winding, &r.w, true);
        let min = reg.0;
        r.regularity = Some(reg);
        (r.singular, r.sampled) = singular.unzip();
        r.grid = grid;
        progress(Progress::Regularity { reference: self.bundle.model.links[r.reference].name.clone(), winding: r.winding.clone(), min_regularity: min });
        let thin = r.residual() <= FLAT_C && r.singular.as_ref().is_some_and(|s| s.fraction <= THIN_SINGULAR);
        let passed = min >= regular_threshold(r.singular.is_some()) || thin;
        timings.verification += tv.elapsed().as_secs_f64() * 1e3;
        (r, passed)
    }

    /// The answer on `elements` elements per coordinate for one candidate (no search, no
    /// verification), from the answer `fine` on a mesh that nests it (`fine_points` its points).
    ///
    /// Where the fine mesh subdivides this one, the re-linearization starts from the fine answer's
    /// nodal values at the shared nodes (its restriction), which is within the discretization
    /// error of the coarse answer, so few steps remain; and where that makes at most 4 fine
    /// elements per coarse one, the fine quadrature points serve as a composite rule (the fine elements'
    /// Gauss points inside each coarse element: at least as exact as the coarse element's own
    /// rule, with no new geometry; the gauge's sums run over the same points). Otherwise the
    /// coarse mesh gets its own quadrature points (and, not nested, starts from the initial map).
    fn coarse_answer(&self, elements: usize, reference: usize, fine: &Answer, fine_points: &Points) -> Result<(TensorMesh, Vec<f64>, Motion<f64>)> {
        let mesh = SectionMesh::new(&self.bundle.space, elements).tensor();
        let fine_m = fine.mesh.factors()[0].elements;
        let d = mesh.shape_dim();
        let ratio = fine_m / elements;
        let nested = ratio >= 1 && fine_m.is_multiple_of(elements);
        // The fine points as the coarse rule where they are at most 4 per coarse Gauss point (the
        // half mesh; the quarter of a 1-D one); for a coarser mesh (the quarter of a 16×16 mesh:
        // 16 fine elements per coarse one, 9216 points) its own Gauss points cost less (576
        // points' geometry against 16× the assembly).
        let reuse = nested && ratio.pow(d as u32) <= 4 && fine_points.quads.len() == fine.mesh.elements() * self.options.quadrature.pow(d as u32);
        let own: Points;
        let rebased: Vec<ShapeQuadPoint>;
        // Coarse node j (multi-index) is fine node j·ratio; both carry the same 3^d derivative
        // dofs per Lie-algebra component.
        let restriction = || {
            let dim = self.bundle.group.dim();
            let per_node = mesh.per_node();
            let fine_nodes: Vec<usize> = fine.mesh.factors().iter().map(|f| f.nodes()).collect();
            let mut w = vec![0.0; mesh.scalar_dofs() * dim];
            for n in 0..mesh.nodes() {
                let idx = mesh.node_index(n);
                let (mut nf, mut stride) = (0, 1);
                for r in 0..d {
                    nf += idx[r] * ratio * stride;
                    stride *= fine_nodes[r];
                }
                for a in 0..per_node * dim {
                    w[n * per_node * dim + a] = fine.w[nf * per_node * dim + a];
                }
            }
            w
        };
        let (quads, gauge_points, start): (&[ShapeQuadPoint], &Points, _) = if reuse {
            // The fine points re-based on the coarse elements, in coarse element order.
            let mut order: Vec<(usize, usize, _)> = fine_points
                .quads
                .iter()
                .enumerate()
                .map(|(i, q)| {
                    let basis = mesh.basis_at(&q.s);
                    (basis.element, i, basis)
                })
                .collect();
            order.sort_by_key(|&(e, i, _)| (e, i));
            rebased = order.into_iter().map(|(element, i, basis)| ShapeQuadPoint { element, basis, ..fine_points.quads[i].clone() }).collect();
            (&rebased, fine_points, Some(restriction()))
        } else {
            own = self.points(&mesh, reference)?;
            (&own.quads, &own, nested.then(restriction))
        };
        let tr = ShapeTranscription::new(self.bundle.group, &mesh, quads, self.options.null_tolerance)?;
        let r = self.solve_candidate(&tr, reference, fine.winding, start, Accuracy::Estimate, &mut Timings::default(), &mut |_| {})?;
        let gauge = self.gauge(&mesh, gauge_points, reference, fine.winding, &r.w)?;
        Ok((mesh, r.w, gauge))
    }

    /// The grid of S the error estimate and the regularity sample on `mesh`: eight points per
    /// element on one coordinate (64 to 4096); on more, four per element and coordinate (16 to 64
    /// per coordinate).
    fn sample_grid(&self, elements: usize) -> Vec<Vec<f64>> {
        let n = match self.bundle.shape_dim() {
            1 => (8 * elements).clamp(64, 4096),
            _ => (4 * elements).clamp(16, 64),
        };
        shape_grid(&self.bundle.space, n, 0.5)
    }

    /// See [`ErrorEstimate`]. None when the mesh has a single element. `half`: the candidate's
    /// answer on the mesh half as fine where it is already solved (coarse to fine), used as it is.
    fn error_estimate(&self, fine: &Answer, reference: usize, points: &Points, half: Option<&HalfAnswer>) -> Result<Option<ErrorEstimate>> {
        let m = fine.mesh.factors()[0].elements;
        if m < 2 {
            return Ok(None);
        }
        let group = self.bundle.group;
        let grid = self.sample_grid(m);
        let samples = grid.len();
        let y = |a: &Answer, s: &[f64]| transition_at(&group, a.mesh, a.w, a.winding, s).inverse().compose(&a.gauge);
        let sampled = |a: &Answer| grid.iter().map(|s| y(a, s)).collect::<Vec<Motion<f64>>>();
        // The largest position and angle differences of a coarser answer's samples from a finer one's.
        let gap = |coarse: &[Motion<f64>], finer: &[Motion<f64>]| {
            let (mut dp, mut da) = (0.0f64, 0.0f64);
            for (c, f) in coarse.iter().zip(finer) {
                dp = dp.max((c.t - f.t).norm());
                da = da.max(c.angle_to(f));
            }
            (dp, da)
        };
        let yf = sampled(fine);
        // The half and quarter meshes solved side by side.
        let quarter = || (m / 4 >= 2).then(|| self.coarse_answer(m / 4, reference, fine, points));
        // Side by side where threads pay (see `solve_in`): from 16 elements or 500 unknowns.
        let unknowns = fine.mesh.scalar_dofs() * group.dim();
        let (half, quarter) = if let Some(h) = half {
            (Ok((h.mesh.clone(), h.w.clone(), h.gauge)), quarter())
        } else if self.options.threads == Some(1) || (m < 16 && unknowns < 500) {
            (self.coarse_answer(m / 2, reference, fine, points), quarter())
        } else {
            std::thread::scope(|scope| {
                let quarter = scope.spawn(quarter);
                let half = self.coarse_answer(m / 2, reference, fine, points);
                (half, quarter.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            })
        };
        let (hm, hw, hg) = half?;
        let yh = sampled(&Answer { mesh: &hm, winding: fine.winding, w: &hw, gauge: hg });
        let (dp, da) = gap(&yh, &yf);
        // The observed order from the quarter mesh: per component above round-off, the smaller
        // order (the larger estimate) counts.
        let mut observed = None;
        if let Some(quarter) = quarter {
            let (qm, qw, qg) = quarter?;
            let (qp, qa) = gap(&sampled(&Answer { mesh: &qm, winding: fine.winding, w: &qw, gauge: qg }), &yh);
            let order_of = |coarse: f64, fine_d: f64| (coarse > 1e-13 && fine_d > 1e-13).then(|| (coarse / fine_d).log2());
            observed = [order_of(qp, dp), order_of(qa, da)].into_iter().flatten().reduce(f64::min);
        }
        let order = observed.map_or(NOMINAL_ORDER, |p| if p.is_finite() { p.clamp(1.0, NOMINAL_ORDER) } else { NOMINAL_ORDER });
        let scale = 2f64.powf(order) - 1.0;
        Ok(Some(ErrorEstimate {
            position: dp / scale,
            angle: da / scale,
            position_difference: dp,
            angle_difference: da,
            observed_order: observed,
            order,
            coarse_elements: m / 2,
            samples,
        }))
    }

    /// Re-linearization from `start` (default: the initial map, ζ = 0) to its end (see
    /// [`Relinearization`]).
    #[allow(clippy::too_many_arguments)]
    fn solve_candidate(
        &self,
        tr: &ShapeTranscription,
        reference: usize,
        winding: &Winding,
        start: Option<Vec<f64>>,
        accuracy: Accuracy,
        timings: &mut Timings,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<CandidateResult> {
        let mut run = Relinearization::new(self, tr, reference, winding, start, accuracy);
        while run.end.is_none() {
            run.step(tr, 1, timings, progress)?;
        }
        Ok(run.snapshot())
    }

    /// One re-linearization step of `run`, and its `Candidate` event once it ends.
    fn advance(
        &self,
        tr: &ShapeTranscription,
        run: &mut Relinearization,
        threads: usize,
        timings: &mut Timings,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<()> {
        run.step(tr, threads, timings, progress)?;
        if run.end.is_some() {
            let r = run.residual();
            progress(Progress::Candidate {
                reference: self.bundle.model.links[run.reference].name.clone(),
                winding: run.winding.clone(),
                orthogonal: r <= FLAT_C,
                constraint_residual: r,
                cost: run.j,
            });
        }
        Ok(())
    }

    /// The chosen candidate's verdict (regularity already checked).
    fn verdict(&self, r: &CandidateResult, geo: &[ShapeGeometry], rank_changes: Vec<ShapePoint>) -> Verdict {
        let rank_min = geo.iter().map(|g| g.rank_delta).min().unwrap_or(0);
        let rank_max = geo.iter().map(|g| g.rank_delta).max().unwrap_or(0);
        let (reg, reg_at) = r.regularity.clone().unwrap_or((0.0, vec![0.0; self.bundle.shape_dim()]));
        let reg_at = ShapePoint(reg_at);
        let cr = r.residual();
        let n = self.bundle.model.nv();
        let kind = verdict_kind(cr, Some(reg), r.singular.as_ref().map(|x| x.fraction)).unwrap_or(VerdictKind::None);
        let reason = match (kind, &r.singular) {
            (VerdictKind::FlatExcept, Some(set)) => format!(
                "orthogonal section (C/∫√G = {cr:.2e}) whose lift is singular on {:.1} % of S ({} of {} grid points, e.g. at s = {reg_at:.4}); regular elsewhere (min regularity {:.3}, median {:.3})",
                100.0 * set.fraction,
                (set.fraction * set.samples as f64).round(),
                set.samples,
                set.min_regularity_elsewhere,
                set.median_regularity_elsewhere
            ),
            _ => String::new(),
        };
        let reason = match kind {
            VerdictKind::FlatExcept => reason,
            VerdictKind::Flat => format!("orthogonal section (C/∫√G = {cr:.2e}) with a regular lift (min regularity {reg:.3})"),
            VerdictKind::Approximate => format!("no exactly orthogonal section on this mesh: C/∫√G = {cr:.2e} (small but not zero)"),
            VerdictKind::None if cr <= FLAT_C => {
                format!("the section is orthogonal (C/∫√G = {cr:.2e}) but its lift is singular at s = {reg_at:.4} (regularity {reg:.2e})")
            }
            VerdictKind::None if rank_max == n => {
                format!("Δ has full rank {n} = dim Q (almost everywhere): no section can be orthogonal to it, C/∫√G = {cr:.3}")
            }
            VerdictKind::None => format!("the best section found is not orthogonal: C/∫√G = {cr:.3e}"),
        };
        Verdict {
            verdict: kind,
            reason,
            constraint_residual: cr,
            constraint: r.constraint,
            shape_length: r.shape_length,
            cost: r.cost,
            rank_delta: rank_min,
            rank_delta_max: rank_max,
            rank_changes,
            min_regularity: reg,
            min_regularity_at: reg_at,
            singular_set: if kind == VerdictKind::FlatExcept { r.singular.clone() } else { None },
            regularity_grid: r.sampled.clone(),
            iterations: r.iterations,
            converged: r.converged,
        }
    }

    /// Shapes (on a grid: 64 points on one coordinate, 16 per coordinate on two, 8 on three)
    /// where rank Δ differs from its most common value.
    fn rank_changes(&self, reference: usize) -> Vec<ShapePoint> {
        self.rank_scan.get_or_init(|| self.scan_rank(reference)).clone()
    }

    /// [`Self::rank_changes`], computed.
    fn scan_rank(&self, reference: usize) -> Vec<ShapePoint> {
        let n = [64, 16, 8][self.bundle.shape_dim().clamp(1, 3) - 1];
        let samples: Vec<(Vec<f64>, usize)> = shape_grid(&self.bundle.space, n, 0.0)
            .into_iter()
            .map(|s| {
                let r = self.bundle.geometry(&s, reference).rank_delta;
                (s, r)
            })
            .collect();
        let mut counts = std::collections::HashMap::new();
        for (_, r) in &samples {
            *counts.entry(*r).or_insert(0) += 1;
        }
        let typical = counts.into_iter().max_by_key(|(_, c)| *c).map(|(r, _)| r).unwrap_or(0);
        samples.into_iter().filter(|(_, r)| *r != typical).map(|(s, _)| ShapePoint(s)).collect()
    }

    /// Regularity of the lift over S (minimum, and where).
    ///
    /// d = 1: at rest, the unactuated equations at shape s read b(s) · f = 0, with b = (momentum
    /// Jacobian · X) the balance direction and f the specific force of the flat output (|f| = |g|
    /// in the plane for two translations; f = a u - g for one). Regularity(s) = |b'(s) · f*| /
    /// (|b| |f*|) at the solution f*: for two translations the rate at which the balance
    /// direction turns with the shape (rad/rad), which for the aerial manipulator is d(output
    /// angle)/dψ. A sign change over S means a singular lift (0).
    ///
    /// d > 1: at rest, the d unactuated equations read c_i(s) · v = 0, with c_i the momentum of the
    /// unactuated field X_i in the Lie algebra (generatorsᵀ M X_i) and v the flat output's specific
    /// acceleration (translation part a − g, rotation part); v* spans their solutions at s (needs
    /// d < dim G). Regularity(s) = the smallest singular value of ∂e/∂s, e_i = c_i · v* / (|c_i| |v*|),
    /// with the configuration moving along the section; a sign change of det ∂e/∂s between grid
    /// neighbours means a singular lift (0).
    pub fn regularity(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64]) -> (f64, Vec<f64>) {
        if self.bundle.shape_dim() > 1 || !self.bundle.group.is_planar() {
            return self.regularity_nd(mesh, reference, winding, w);
        }
        let m1 = &mesh.factors()[0];
        // Eight samples per element (the section's own resolution), at least 64.
        let n = (8 * m1.elements).clamp(64, 4096);
        let mut min = (f64::INFINITY, 0.0);
        let mut prev: Option<(f64, f64)> = None;
        let mut first: Option<(f64, f64)> = None;
        for i in 0..n {
            let s = m1.lower() + m1.length() * (i as f64 + 0.5) / n as f64;
            let Some(rate) = self.balance_rate(mesh, reference, winding, w, s) else { continue };
            if rate.abs() < min.0 {
                min = (rate.abs(), s);
            }
            if let Some((ps, pr)) = prev
                && pr * rate < 0.0
            {
                let z = ps + (s - ps) * pr / (pr - rate);
                return (0.0, vec![z]);
            }
            if first.is_none() {
                first = Some((s, rate));
            }
            prev = Some((s, rate));
        }
        if let (Some((_, fr)), Some((_, lr)), ShapeDomain::Circle) = (first, prev, m1.domain)
            && fr * lr < 0.0
        {
            return (0.0, vec![0.0]);
        }
        if min.0.is_finite() { (min.0, vec![min.1]) } else { (0.0, vec![0.0]) }
    }

    fn balance_rate(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64], s: f64) -> Option<f64> {
        let b = self.bundle;
        let sd = [crate::real::variable(s)];
        let phi = transition_at(&b.group, mesh, w, winding, &sd);
        let q1 = b.configuration_at(&sd, &phi, reference);
        let kin = b.model.kinematics(&q1);
        // X: the projector's column of largest norm at the value (as `ukernel_column` picks it).
        let p = kernel_projector(&b.input_matrix_at(&kin));
        let norms = p.map(|x| x.re);
        let col = norms.column_iter().enumerate().fold((0, -1.0), |best, (c, v)| if v.norm() > best.1 { (c, v.norm()) } else { best }).0;
        let bm = b.model.momentum_jacobian(&kin) * p.column(col);
        let bv = [bm[0].re, bm[2].re];
        let bd = [bm[0].eps, bm[2].eps];
        let nb = (bv[0] * bv[0] + bv[1] * bv[1]).sqrt();
        if nb < 1e-12 {
            return None;
        }
        let g = [b.gravity.x, b.gravity.z];
        let fstar = match b.group {
            Group::Translation1 { axis } => {
                let den = bv[0] * axis[0] + bv[1] * axis[1];
                if den.abs() < 1e-12 * nb {
                    return None;
                }
                let a = (bv[0] * g[0] + bv[1] * g[1]) / den;
                [a * axis[0] - g[0], a * axis[1] - g[1]]
            }
            _ => {
                let gn = (g[0] * g[0] + g[1] * g[1]).sqrt().max(1.0);
                [-bv[1] / nb * gn, bv[0] / nb * gn]
            }
        };
        let nf = (fstar[0] * fstar[0] + fstar[1] * fstar[1]).sqrt();
        if nf < 1e-12 {
            return None;
        }
        Some((bd[0] * fstar[0] + bd[1] * fstar[1]) / (nb * nf))
    }

    /// The momenta c_i(s) = generatorsᵀ M X_i of the unactuated fields (rows), at the section's
    /// configuration over s, with X_i the projector's columns `cols` (chosen once per point).
    fn unactuated_momenta(
        &self,
        mesh: &TensorMesh,
        reference: usize,
        winding: &Winding,
        w: &[f64],
        s: &[f64],
        cols: Option<&[usize]>,
    ) -> (DMatrix<f64>, Vec<usize>) {
        let b = self.bundle;
        let phi = transition_at(&b.group, mesh, w, winding, s);
        let q = b.configuration_at(s, &phi, reference);
        let mut kin = b.model.kinematics(&q);
        let n = b.model.nv();
        let mut mm = DMatrix::zeros(n, n);
        b.model.mass_matrix_into(&mut kin, &mut mm);
        let f = b.input_matrix_at(&kin);
        let cols = cols.map(|c| c.to_vec()).unwrap_or_else(|| ukernel_columns(&f, b.shape_dim()));
        let p = kernel_projector(&f);
        let gens = b.generators(&q);
        let mg = gens.transpose() * mm;
        let mut c = DMatrix::zeros(cols.len(), b.group.dim());
        for (i, &col) in cols.iter().enumerate() {
            let ci = &mg * p.column(col);
            c.row_mut(i).copy_from(&ci.transpose());
        }
        (c, cols)
    }

    /// σ_min and det of the normalized static Jacobian ∂e/∂s at s (see [`Self::regularity`]).
    ///
    /// Where the consistent accelerations v (the null space of the d momenta c_i(s), dimension
    /// k = dim G − d) are one direction, e_i = ĉ_i · v* for that v*. Where they are several: SE(3)
    /// over a 2-D S (k = 4) takes the rest acceleration, a pure translation (see below); otherwise
    /// the best over them, max over unit v in the null space of σ_min[∂_s (ĉ_i · v)] (the Jacobian
    /// is linear in v; searched over directions of the null space, then refined).
    ///
    /// `fixed`: the projector columns that give the unactuated fields (one choice for a whole
    /// grid keeps their orientation, and so det's sign, continuous); None: chosen at s.
    fn static_jacobian(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64], s: &[f64], fixed: Option<&[usize]>) -> Option<(f64, f64)> {
        let d = s.len();
        let (c, cols) = self.unactuated_momenta(mesh, reference, winding, w, s, fixed);
        if d >= c.ncols() {
            return None;
        }
        let normalized = |c: &DMatrix<f64>| -> Option<DMatrix<f64>> {
            let mut out = c.clone();
            for i in 0..d {
                let nr = c.row(i).norm();
                if nr <= 1e-12 {
                    return None;
                }
                out.row_mut(i).scale_mut(1.0 / nr);
            }
            Some(out)
        };
        let cn = normalized(&c)?;
        // ∂ĉ/∂s_j by central differences (the projector's columns held).
        let h = 1e-5;
        let mut dc = Vec::with_capacity(d);
        for j in 0..d {
            let (mut sp, mut sm) = (s.to_vec(), s.to_vec());
            sp[j] += h;
            sm[j] -= h;
            let cp = normalized(&self.unactuated_momenta(mesh, reference, winding, w, &sp, Some(&cols)).0)?;
            let cm = normalized(&self.unactuated_momenta(mesh, reference, winding, w, &sm, Some(&cols)).0)?;
            dc.push((cp - cm) / (2.0 * h));
        }
        let jacobian = |v: &nalgebra::DVector<f64>| -> DMatrix<f64> { DMatrix::from_fn(d, d, |i, j| dc[j].row(i).dot(&v.transpose())) };
        let score = |jac: &DMatrix<f64>| jac.singular_values().iter().fold(f64::INFINITY, |a, b| a.min(*b));
        // Orthonormal basis of the null space of ĉ (Gram–Schmidt of the complement of its rows).
        let g = cn.ncols();
        let mut rows: Vec<nalgebra::DVector<f64>> = Vec::new();
        for i in 0..d {
            let mut r = cn.row(i).transpose();
            for b in &rows {
                r -= b * b.dot(&r);
            }
            let n = r.norm();
            if n > 1e-9 {
                rows.push(r / n);
            }
        }
        let mut null: Vec<nalgebra::DVector<f64>> = Vec::new();
        for k in 0..g {
            let mut v = nalgebra::DVector::from_fn(g, |i, _| if i == k { 1.0 } else { 0.0 });
            for b in rows.iter().chain(&null) {
                v -= b * b.dot(&v);
            }
            let n = v.norm();
            if n > 1e-6 {
                null.push(v / n);
            }
        }
        if null.len() <= 1 {
            // One consistent direction: the planar construction (a fixed vector projected, so
            // that its sign is continuous over S and det's sign changes mark singular lifts).
            let svd = c.clone().svd(false, true);
            let vt = svd.v_t?;
            let (imin, _) = svd.singular_values.iter().enumerate().fold((0, f64::INFINITY), |a, (i, v)| if *v < a.1 { (i, *v) } else { a });
            let vstar = if c.ncols() > svd.singular_values.len() {
                let mut v = nalgebra::DVector::from_fn(c.ncols(), |k, _| ((k * 7 + 3) % 5) as f64 + 1.0);
                for r in 0..vt.nrows() {
                    let row = vt.row(r).transpose();
                    v -= &row * row.dot(&v);
                }
                v
            } else {
                vt.row(imin).transpose()
            };
            let nv = vstar.norm();
            if nv < 1e-9 {
                return None;
            }
            let jac = jacobian(&(vstar / nv));
            return Some((score(&jac), jac.determinant()));
        }
        // Several (SE(3)): at rest the flat output's acceleration is a pure translation (gravity
        // absorbed as a proper acceleration, no angular acceleration), so v* = (v_t, 0) with v_t
        // in the null space of the momenta's translation block; for d = 2 the cross product of its
        // two rows (on T² the lift must be singular somewhere: s ↦ v_t(s) maps T² to S²).
        if self.bundle.group == Group::Se3 && d == 2 {
            let (a, b) = (cn.fixed_view::<1, 3>(0, 0).transpose(), cn.fixed_view::<1, 3>(1, 0).transpose());
            let vt = a.cross(&b);
            let nv = vt.norm();
            if nv < 1e-9 {
                return None;
            }
            let mut v = nalgebra::DVector::zeros(g);
            v.rows_mut(0, 3).copy_from(&(vt / nv));
            // det's sign follows the orientation of the unactuated fields: comparable between
            // neighbours only with the grid's fixed columns (NaN otherwise: σ_min alone then).
            let jac = jacobian(&v);
            return Some((score(&jac), if fixed.is_some() { jac.determinant() } else { f64::NAN }));
        }
        // Otherwise the best unit v = Σ a_k n_k over a fixed set of directions, then a shrinking
        // local search.
        let k = null.len();
        let at = |a: &[f64]| -> f64 {
            let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            let v = null.iter().zip(a).fold(nalgebra::DVector::zeros(g), |acc, (b, x)| acc + b * (*x / n));
            score(&jacobian(&v))
        };
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut uniform = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut best = (f64::NEG_INFINITY, vec![0.0; k]);
        for trial in 0..(16 * k) {
            let a: Vec<f64> = if trial < k { (0..k).map(|i| if i == trial { 1.0 } else { 0.0 }).collect() } else { (0..k).map(|_| uniform() - 0.5).collect() };
            let v = at(&a);
            if v > best.0 {
                best = (v, a);
            }
        }
        let mut step = 0.25;
        while step > 1e-3 {
            let mut improved = false;
            for i in 0..k {
                for sign in [1.0, -1.0] {
                    let mut a = best.1.clone();
                    a[i] += sign * step;
                    let v = at(&a);
                    if v > best.0 {
                        best = (v, a);
                        improved = true;
                    }
                }
            }
            if !improved {
                step *= 0.5;
            }
        }
        Some((best.0, 1.0))
    }

    /// The regularity of a solved `section`'s lift sampled on the grid its verdict used: each grid
    /// point's shape coordinates and σ_min of the static Jacobian (None where undefined). For
    /// plots and checks of where the lift is well conditioned.
    pub fn regularity_samples(&self, section: &Section) -> Result<RegularitySamples> {
        let reference = self.bundle.model.link_index(&section.reference_link).ok_or_else(|| Error::Model(format!("no link '{}'", section.reference_link)))?;
        let mesh = section.mesh.tensor();
        if section.coefficients.len() != mesh.scalar_dofs() * self.bundle.group.dim() {
            return Err(Error::Map("the section's coefficients do not fit its mesh and group".into()));
        }
        // The grid values only: the fold searches are not needed.
        let g = self.regularity_grid(&mesh, reference, &section.winding, &section.coefficients, true);
        Ok(g.grid.into_iter().zip(g.vals.into_iter().map(|v| v.map(|x| x.0))).collect())
    }

    /// [`Self::regularity`] with, for d > 1 (or SE(3)), the singular set (see [`SingularSet`]) and
    /// the samples behind it.
    ///
    /// `deciding`: only what decides the verdict word and the singular set's fraction (see
    /// [`Self::regularity_grid`]); the grid is returned to be completed with
    /// [`Self::complete_folds`] where the full report is wanted.
    fn regularity_and_singular_set(
        &self,
        mesh: &TensorMesh,
        reference: usize,
        winding: &Winding,
        w: &[f64],
        deciding: bool,
    ) -> ((f64, Vec<f64>), Option<SingularSamples>, Option<RegularityGrid>) {
        if self.bundle.shape_dim() == 1 && self.bundle.group.is_planar() {
            return (self.regularity(mesh, reference, winding, w), None, None);
        }
        let g = self.regularity_grid(mesh, reference, winding, w, deciding);
        let d = self.bundle.shape_dim();
        (g.minimum(d), Some((g.singular_set(), g.sampled(d))), Some(g))
    }

    /// The fold searches `grid` left out, done; its folds then are those of a full search.
    fn complete_folds(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64], g: &mut RegularityGrid) {
        let pending: Vec<(usize, usize)> = g.changes.iter().filter(|c| c.1.is_none()).map(|c| c.0).collect();
        if pending.is_empty() {
            return;
        }
        let threads = self.options.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
        let found = parallel_map(&pending, threads, &mut |_| {}, |&(a, b), _| self.fold_search(mesh, reference, winding, w, g, a, b));
        let mut found = found.into_iter();
        for c in g.changes.iter_mut().filter(|c| c.1.is_none()) {
            c.1 = found.next();
        }
        g.folds = g.changes.iter().filter_map(|c| c.1.clone().flatten()).collect();
    }

    /// σ_min and det of the static Jacobian at `s` with the grid's fixed columns (else per point).
    #[allow(clippy::too_many_arguments)]
    fn grid_value(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64], fixed: Option<&[usize]>, s: &[f64]) -> Option<(f64, f64)> {
        fixed.and_then(|f| self.static_jacobian(mesh, reference, winding, w, s, Some(f))).or_else(|| self.static_jacobian(mesh, reference, winding, w, s, None))
    }

    /// The fold on the segment between grid points a and b where det changes sign (SE(3)): σ_min
    /// is V-shaped at a fold, its bottom found by a golden-section search to a bracket below
    /// (2/3)¹² of the segment (about 14 evaluations); a fold where it is below
    /// SINGULAR_REGULARITY (else an orientation flip of the fixed columns).
    #[allow(clippy::too_many_arguments)]
    fn fold_search(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64], g: &RegularityGrid, a: usize, b: usize) -> Option<Fold> {
        let lengths: Vec<f64> = self.bundle.space.factors().iter().map(|f| Mesh::new(*f, 1).length()).collect();
        // The segment from a to b (across the wrap of a circle when b is behind).
        let (sa, mut sb) = (g.grid[a].clone(), g.grid[b].clone());
        for r in 0..sa.len() {
            if sb[r] < sa[r] - 0.5 * lengths[r] {
                sb[r] += lengths[r];
            }
        }
        let point = |t: f64| -> Vec<f64> { sa.iter().zip(&sb).map(|(x, y)| x + t * (y - x)).collect() };
        let value = |t: f64| self.grid_value(mesh, reference, winding, w, g.fixed.as_deref(), &point(t)).map_or(0.0, |v| v.0);
        let ratio = 0.5 * (5f64.sqrt() - 1.0);
        let (mut lo, mut hi) = (0.0, 1.0);
        let (mut m1, mut m2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
        let (mut v1, mut v2) = (value(m1), value(m2));
        while hi - lo > FOLD_BRACKET {
            if v1 <= v2 {
                (hi, m2, v2) = (m2, m1, v1);
                m1 = hi - ratio * (hi - lo);
                v1 = value(m1);
            } else {
                (lo, m1, v1) = (m1, m2, v2);
                m2 = lo + ratio * (hi - lo);
                v2 = value(m2);
            }
        }
        let t = 0.5 * (lo + hi);
        let v = value(t);
        (v < SINGULAR_REGULARITY).then(|| {
            // The part of the segment where σ_min < SINGULAR_REGULARITY, from the slopes of the
            // V between the fold and the two grid points.
            let (va, vb) = (g.vals[a].map_or(0.0, |x| x.0), g.vals[b].map_or(0.0, |x| x.0));
            let side = |value_end: f64, span: f64| if value_end > v { (SINGULAR_REGULARITY - v) * span / (value_end - v) } else { span };
            let (below, above) = (side(va, t), side(vb, 1.0 - t));
            let width = (below + above).clamp(0.0, 1.0);
            (a, b, v, point(t), width, [(t - below).max(0.0), t, (t + above).min(1.0)])
        })
    }

    /// The regularity's samples on the grid of [`Self::sample_grid`] (see [`RegularityGrid`]).
    ///
    /// `deciding`: where the grid already has a point below [`regular_threshold`] (or undefined),
    /// the lift is not regular whatever the folds, and a fold beside a singular grid point adds nothing
    /// to the singular set's fraction (its cell is counted): those searches are left for
    /// [`Self::complete_folds`] (they only refine the reported minimum and the listed points). The
    /// verdict word and the fraction are those of the full search.
    fn regularity_grid(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64], deciding: bool) -> RegularityGrid {
        let grid = self.sample_grid(mesh.factors()[0].elements);
        let threads = self.options.threads.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
        // One choice of the unactuated fields' projector columns for the whole grid (SE(3): see
        // [`Self::static_jacobian`]), where it spans them everywhere; else per point.
        let spatial = self.bundle.group == Group::Se3;
        let fixed = spatial.then(|| grid.first().map(|s0| self.unactuated_momenta(mesh, reference, winding, w, s0, None).1)).flatten();
        let vals = parallel_map(&grid, threads, &mut |_| {}, |s, _| self.grid_value(mesh, reference, winding, w, fixed.as_deref(), s));
        // Folds: det ∂e/∂s changes sign between neighbours. Planar: every sign change. SE(3): the
        // fixed columns' orientation can also flip between neighbours (σ_min stays large across),
        // so a sign change is a fold only where σ_min along the segment between them falls below
        // SINGULAR_REGULARITY (see [`Self::fold_search`]).
        let pairs: Vec<(usize, usize)> = Self::grid_neighbours(&self.bundle.space, grid.len())
            .into_iter()
            .filter(|&(a, b)| matches!((vals[a], vals[b]), (Some((_, da)), Some((_, db))) if da * db < 0.0))
            .collect();
        if !spatial {
            let folds = pairs.iter().map(|&(a, b)| (a, b, 0.0, grid[a].clone(), 1.0, [0.0, 0.0, 1.0])).collect();
            let changes = pairs.into_iter().map(|(a, b)| ((a, b), Some(Some((a, b, 0.0, grid[a].clone(), 1.0, [0.0, 0.0, 1.0]))))).collect();
            return RegularityGrid { grid, vals, folds, fixed, changes };
        }
        let not_regular = vals.iter().any(|v| v.is_none_or(|x| x.0 < regular_threshold(true)));
        let singular: Vec<bool> = vals.iter().map(|v| v.is_none_or(|x| x.0 < SINGULAR_REGULARITY)).collect();
        let deferred = |&(a, b): &(usize, usize)| deciding && not_regular && (singular[a] || singular[b]);
        let mut g = RegularityGrid { grid, vals, folds: Vec::new(), fixed, changes: Vec::new() };
        let now: Vec<(usize, usize)> = pairs.iter().filter(|p| !deferred(p)).copied().collect();
        let found = parallel_map(&now, threads, &mut |_| {}, |&(a, b), _| self.fold_search(mesh, reference, winding, w, &g, a, b));
        let mut found = found.into_iter();
        g.changes = pairs.iter().map(|p| (*p, if deferred(p) { None } else { found.next() })).collect();
        g.folds = g.changes.iter().filter_map(|c| c.1.clone().flatten()).collect();
        g
    }

    /// Grid neighbours (k, next along r) of a grid with `n` points per coordinate, wrapping on circles.
    fn grid_neighbours(space: &ShapeSpace, len: usize) -> Vec<(usize, usize)> {
        let d = space.dim();
        let n = (len as f64).powf(1.0 / d as f64).round() as usize;
        let mut out = Vec::new();
        for k in 0..len {
            let mut stride = 1;
            for r in 0..d {
                let i = (k / stride) % n;
                if i + 1 < n {
                    out.push((k, k + stride));
                } else if space.factors()[r] == ShapeDomain::Circle {
                    out.push((k, k + stride - n * stride));
                }
                stride *= n;
            }
        }
        out
    }

    /// [`Self::regularity`] for d > 1, on the grid of [`Self::sample_grid`].
    fn regularity_nd(&self, mesh: &TensorMesh, reference: usize, winding: &Winding, w: &[f64]) -> (f64, Vec<f64>) {
        self.regularity_grid(mesh, reference, winding, w, false).minimum(self.bundle.shape_dim())
    }

    /// The gauge h (y = g φ⁻¹ h): pinned by the user, or the default of pitfall 9 made intrinsic:
    /// flat-output origin at the √G-weighted mean of the COM over S, and zero mean rotation relative
    /// to the link whose orientation varies least (without winding) relative to the flat output.
    fn gauge(&self, mesh: &TensorMesh, points: &Points, reference: usize, winding: &Winding, w: &[f64]) -> Result<Motion<f64>> {
        let b = self.bundle;
        let group = b.group;
        if let Gauge::Pinned { shape, position, angle } = &self.options.gauge {
            let phi = transition_at(&group, mesh, w, winding, &[*shape]);
            let turn = Motion::of_planar(&Planar { angle: *angle, t: [0.0, 0.0] });
            let p = group.project(&Motion { r: turn.r, t: nalgebra::Vector3::from(*position) });
            return Ok(phi.compose(&p));
        }
        let mut wsum = 0.0;
        let mut com = nalgebra::Vector3::zeros();
        let nl = b.model.links.len();
        let mut angles: Vec<Vec<f64>> = vec![Vec::new(); nl];
        // Σ w R_l per link: the chordal mean orientation of each link relative to the flat output.
        let mut rotations = vec![nalgebra::Matrix3::zeros(); nl];
        let mut weights = Vec::new();
        // Where every link with mass moves rigidly with G, the configuration over s is φ(s) · q0(s):
        // its COM is φ(s) applied to q0(s)'s and each link's rotation is φ(s)'s times q0(s)'s, so
        // the kinematics at q0(s) serve every answer on these points (the fine one and the coarse
        // ones). Checked at the first point against the kinematics at φ(s) · q0(s).
        let rigid = points.geo.len() == points.quads.len() && b.model.links.iter().enumerate().all(|(l, link)| link.mass <= 0.0 || b.is_rigidly_moved(l));
        let at_q0 = rigid.then(|| points.link_rotations(b)).filter(|r0| {
            let (Some(qp), Some(r0)) = (points.quads.first(), r0.first()) else { return false };
            let phi = transition_at(&group, mesh, w, winding, &qp.s);
            let kin = b.model.kinematics(&b.configuration_at(&qp.s, &phi, reference));
            let com = phi.apply(&nalgebra::Vector3::from(points.geo[0].com));
            (com - b.model.com(&kin)).amax() <= 1e-9 * (1.0 + com.amax()) && r0.iter().zip(&kin.rot).all(|(r, k)| (phi.r * r - k).amax() <= 1e-9)
        });
        for (i, qp) in points.quads.iter().enumerate() {
            let wt = qp.volume_weight;
            let phi = transition_at(&group, mesh, w, winding, &qp.s);
            let (cm, rot) = match at_q0 {
                Some(r0) => (phi.apply(&nalgebra::Vector3::from(points.geo[i].com)), r0[i].iter().map(|r| phi.r * r).collect()),
                None => {
                    let q1 = b.configuration_at(&qp.s, &phi, reference);
                    let kin = b.model.kinematics(&q1);
                    (b.model.com(&kin), kin.rot)
                }
            };
            com += cm * wt;
            wsum += wt;
            for ((a, sum), r) in angles.iter_mut().zip(&mut rotations).zip(rot) {
                a.push(Motion { r, t: nalgebra::Vector3::zeros() }.planar().angle);
                *sum += r * wt;
            }
            weights.push(wt);
        }
        if !(wsum > 0.0) {
            return Err(Error::Numerical("zero shape length".into()));
        }
        let t = com / wsum;
        if group == Group::Se3 {
            // The link whose orientation varies least over S (largest mean resultant); its chordal
            // mean (the polar factor of Σ w R) as the flat output's orientation.
            let mut best: Option<(f64, nalgebra::Matrix3<f64>)> = None;
            for l in (0..nl).filter(|&l| b.model.links[l].mass > 0.0) {
                let m = rotations[l] / wsum;
                let svd = m.svd(true, true);
                let (Some(u), Some(vt)) = (svd.u, svd.v_t) else { continue };
                let mut r = u * vt;
                if r.determinant() < 0.0 {
                    let mut u = u;
                    u.column_mut(2).neg_mut();
                    r = u * vt;
                }
                let resultant = svd.singular_values.sum() / 3.0;
                if resultant > 0.5 && best.as_ref().is_none_or(|(b, _)| resultant > *b) {
                    best = Some((resultant, r));
                }
            }
            let r = best.map_or_else(nalgebra::Matrix3::identity, |(_, r)| r);
            return Ok(Motion { r, t });
        }
        let mut angle = 0.0;
        let one_dim = b.shape_dim() == 1;
        if group.has_rotation() {
            let mut best = (f64::INFINITY, 0.0);
            for l in 0..nl {
                if b.model.links[l].mass <= 0.0 {
                    continue;
                }
                if !one_dim {
                    // Circular mean and variance (a link that winds relative to the flat output
                    // has a near-zero mean resultant, so the largest variance).
                    let (sn, cs) = angles[l].iter().zip(&weights).fold((0.0, 0.0), |(sn, cs), (a, w)| (sn + w * a.sin(), cs + w * a.cos()));
                    let r = (sn * sn + cs * cs).sqrt() / wsum;
                    if r > 0.5 && 1.0 - r < best.0 {
                        best = (1.0 - r, sn.atan2(cs));
                    }
                    continue;
                }
                // unwrap and reject winding
                let mut un = Vec::with_capacity(angles[l].len());
                let mut prev = angles[l][0];
                let mut acc = prev;
                for &a in &angles[l] {
                    acc += crate::real::wrap_angle(a - prev);
                    prev = a;
                    un.push(acc);
                }
                let closing = crate::real::wrap_angle(angles[l][0] - prev);
                let total = acc + closing - un[0];
                if b.space.factors()[0] == ShapeDomain::Circle && total.abs() > 1.0 {
                    continue;
                }
                let mean = un.iter().zip(&weights).map(|(a, w)| a * w).sum::<f64>() / wsum;
                let var = un.iter().zip(&weights).map(|(a, w)| (a - mean).powi(2) * w).sum::<f64>() / wsum;
                if var < best.0 {
                    best = (var, mean);
                }
            }
            angle = best.1;
        }
        Ok(group.project(&Motion::of_planar(&Planar { angle, t: [t.x, t.z] })))
    }
}

fn report_geometry(progress: &mut dyn FnMut(Progress), reference: String, points: usize) {
    progress(Progress::Geometry { reference, points });
}

/// `f` over `items` on up to `threads` scoped threads (a shared work index), results in item
/// order; the workers' progress events reach `progress` on the calling thread as they happen.
fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    progress: &mut dyn FnMut(Progress),
    f: impl Fn(&T, &mut dyn FnMut(Progress)) -> R + Sync,
) -> Vec<R> {
    // One worker: on the calling thread (no spawn, no channel; the search calls this per step).
    if threads.clamp(1, items.len().max(1)) == 1 {
        return items.iter().map(|item| f(item, progress)).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<Progress>();
    let mut out: Vec<Option<R>> = (0..items.len()).map(|_| None).collect();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.clamp(1, items.len().max(1)))
            .map(|_| {
                let (tx, next, f) = (tx.clone(), &next, &f);
                scope.spawn(move || {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if i >= items.len() {
                            break;
                        }
                        mine.push((
                            i,
                            f(&items[i], &mut |p| {
                                let _ = tx.send(p);
                            }),
                        ));
                    }
                    mine
                })
            })
            .collect();
        drop(tx);
        for p in rx {
            progress(p);
        }
        for w in workers {
            match w.join() {
                Ok(done) => {
                    for (i, r) in done {
                        out[i] = Some(r);
                    }
                }
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
    });
    out.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The change of trivialization gives the geometry computed in the other link's
    /// trivialization, over the whole shape space (the solve checks one point only).
    #[test]
    fn change_of_trivialization_is_the_geometry_of_the_other_link() {
        let urdf = std::fs::read_to_string("robots/planar_aerial_manipulator.urdf").unwrap();
        let problem = crate::problem::Problem::parse(&std::fs::read_to_string("robots/planar_aerial_manipulator.yaml").unwrap()).unwrap();
        let bundle = crate::map::build_bundle(&urdf, &problem).unwrap();
        let solver = Solver::new(&bundle, &problem.solver).unwrap();
        let (base, arm) = (bundle.model.link_index("base_link").unwrap(), bundle.model.link_index("arm_link").unwrap());
        for i in 0..12 {
            let s = 0.1 + std::f64::consts::TAU * i as f64 / 12.0;
            let moved = solver.change_trivialization(&bundle.geometry(&[s], base), base, arm).unwrap();
            let direct = bundle.geometry(&[s], arm);
            for (a, b) in [(&moved.k, &direct.k), (&moved.metric, &direct.metric), (&moved.locked_inertia, &direct.locked_inertia), (&moved.t, &direct.t)] {
                assert!((a - b).amax() <= 1e-11 * b.amax(), "s = {s}: {a} vs {b}");
            }
            assert!((&moved.connection - &direct.connection).amax() <= 1e-11, "s = {s}");
            assert!((&moved.shape_metric - &direct.shape_metric).amax() <= 1e-11 * direct.shape_metric.amax(), "s = {s}");
            assert!((moved.com[0] - direct.com[0]).abs() + (moved.com[1] - direct.com[1]).abs() <= 1e-12, "s = {s}");
            assert_eq!(moved.rank_delta, direct.rank_delta);
            for (a, b) in moved.q.iter().zip(&direct.q) {
                assert!((a - b).abs() <= 1e-12, "s = {s}");
            }
        }
    }
}
