//! The search for an orthogonal section: transcription over the mesh, iterative re-linearization of
//! the exponential map (Gauss–Newton on the spline coefficients), candidates (reference links and,
//! for rotation groups on S^1, initial maps winding 0, +1, -1 times), the gauge, and the verdict.
//!
//! Parametrization: φ(s) = φ0(s) · exp(ζ(s)) in the reference trivialization, φ0(s) = exp(k s e_ω)
//! (winding k), ζ a C² Lie-algebra spline. The flat output is y = g · φ(s)⁻¹ · h (pitfall 1), with
//! h the gauge (a constant group element applied on the right).

use crate::bundle::{Bundle, ShapeDomain, planar_pose};
use crate::error::{Error, Result};
use crate::fem::Mesh;
use crate::geometry::{ShapeGeometry, kernel_projector, ukernel_column};
use crate::lie::{Group, Planar};
use crate::problem::{Cost, Gauge, SolverOptions};
use crate::real::Real;
use crate::transcription::{QuadPoint, Transcription, omega0};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The verdict word.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VerdictKind {
    Flat,
    Approximate,
    None,
}

/// Threshold on C/∫√G below which a section counts as orthogonal.
pub const FLAT_C: f64 = 1e-6;
/// Threshold on C/∫√G below which a regular section is an approximate flat output.
pub const APPROX_C: f64 = 1e-2;
/// Minimum regularity for a valid lift.
pub const MIN_REGULARITY: f64 = 1e-3;

/// What the solve found, for one candidate or the chosen one.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Verdict {
    pub verdict: VerdictKind,
    pub reason: String,
    /// True C of the group-valued section divided by ∫√G ds (0 = orthogonal, 1 = Δ = TQ).
    pub constraint_residual: f64,
    pub constraint: f64,
    pub shape_length: f64,
    pub cost: f64,
    /// Rank of Δ at the quadrature points (min, max).
    pub rank_delta: usize,
    pub rank_delta_max: usize,
    /// Shapes where rank Δ differs from its typical value (sampled).
    pub rank_changes: Vec<f64>,
    /// Minimum over S of the lift's regularity (see `regularity`).
    pub min_regularity: f64,
    pub min_regularity_at: f64,
    pub iterations: usize,
    pub converged: bool,
}

/// Solver result: the section and how it was found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Section {
    pub reference_link: String,
    pub winding: i32,
    pub mesh: Mesh,
    pub quadrature: usize,
    /// Lie-algebra spline coefficients, index dof * dim G + k.
    pub coefficients: Vec<f64>,
    /// Gauge h: y = g φ⁻¹ h.
    pub gauge: Planar<f64>,
    pub verdict: Verdict,
    pub candidates: Vec<CandidateSummary>,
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
    /// Estimated error of the flat output's position (m) and orientation (rad).
    pub position: f64,
    pub angle: f64,
    /// Largest differences to the answer on the half-as-fine mesh (m, rad).
    pub position_difference: f64,
    pub angle_difference: f64,
    /// Observed convergence order, where a quarter-fine mesh could be solved.
    pub observed_order: Option<f64>,
    /// The order used to scale the difference.
    pub order: f64,
    pub coarse_elements: usize,
    pub samples: usize,
}

/// The outcome of refining to `solver.tolerance`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ToleranceOutcome {
    pub tolerance: f64,
    pub met: bool,
    pub elements: usize,
}

/// Largest mesh the refinement goes to (the problem file's own limit).
pub const MAX_ELEMENTS: usize = 512;
/// The convergence order of the C² quintic Hermite element for the section's values.
pub const NOMINAL_ORDER: f64 = 6.0;

/// A solved section on one mesh, as the error estimate compares it.
struct Answer<'m> {
    mesh: &'m Mesh,
    winding: i32,
    w: &'m [f64],
    gauge: Planar<f64>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Timings {
    pub geometry: f64,
    pub assembly: f64,
    pub qp: f64,
    pub verification: f64,
    #[serde(default)]
    pub error_estimate: f64,
    pub total: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CandidateSummary {
    pub reference_link: String,
    pub winding: i32,
    pub constraint_residual: f64,
    pub cost: f64,
    /// Checked only while no better candidate has a regular lift (null: not checked).
    pub min_regularity: Option<f64>,
    /// Null where it depends on a regularity that was not checked.
    pub verdict: Option<VerdictKind>,
}

/// Progress events for long solves.
#[derive(Clone, Debug)]
pub enum Progress {
    Geometry {
        reference: String,
        points: usize,
    },
    Iteration {
        reference: String,
        winding: i32,
        iteration: usize,
        step: f64,
        constraint_residual: f64,
    },
    /// A candidate solved (its verdict needs the regularity, checked best first).
    Candidate {
        reference: String,
        winding: i32,
        orthogonal: bool,
        constraint_residual: f64,
        cost: f64,
    },
    /// A candidate in the same homotopy class as one already tried (the same section).
    Skipped {
        reference: String,
        winding: i32,
        same_as: String,
        same_as_winding: i32,
    },
    Regularity {
        reference: String,
        winding: i32,
        min_regularity: f64,
    },
    /// Refining to `solver.tolerance`: `done` false when the largest mesh is reached first.
    Refine {
        elements: usize,
        estimate: Option<f64>,
        tolerance: f64,
        done: bool,
    },
    /// The error estimate could not be computed (the map is still valid).
    EstimateFailed {
        reason: String,
    },
}

/// Transition map φ(s) = φ0(s) exp(ζ(s)) and its body velocity.
pub fn transition<T: Real>(group: &Group, mesh: &Mesh, w: &[f64], winding: i32, s: T) -> Planar<T> {
    let (z, _) = mesh.eval(w, group.dim(), s);
    let e = group.exp(&z);
    if winding != 0 {
        let phi0 = Planar { angle: s * T::c(winding as f64), t: [T::zero(), T::zero()] };
        phi0.compose(&e)
    } else {
        e
    }
}

/// One solved candidate (reference link, winding of the initial map).
struct CandidateResult {
    reference: usize,
    winding: i32,
    w: Vec<f64>,
    constraint: f64,
    cost: f64,
    shape_length: f64,
    iterations: usize,
    converged: bool,
    /// (minimum, where), once checked.
    regularity: Option<(f64, f64)>,
}

impl CandidateResult {
    fn residual(&self) -> f64 {
        self.constraint / self.shape_length
    }
}

/// The verdict word from the scale-free residual and, where it matters, the regularity.
fn verdict_kind(cr: f64, regularity: Option<f64>) -> Option<VerdictKind> {
    if cr > APPROX_C || !cr.is_finite() {
        return Some(VerdictKind::None);
    }
    let regular = regularity? >= MIN_REGULARITY;
    Some(match (cr <= FLAT_C, regular) {
        (true, true) => VerdictKind::Flat,
        (false, true) => VerdictKind::Approximate,
        _ => VerdictKind::None,
    })
}

/// The solver: a bundle and options.
pub struct Solver<'a> {
    pub bundle: &'a Bundle,
    pub options: SolverOptions,
    pub cost: Cost,
}

impl<'a> Solver<'a> {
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
        if let (Gauge::Pinned { shape, .. }, ShapeDomain::Interval { lower, upper }) = (&options.gauge, bundle.domain)
            && (*shape < lower || *shape > upper)
        {
            return Err(Error::Problem(format!("solver.gauge.shape = {shape} is outside the shape space [{lower}, {upper}]")));
        }
        Ok(Solver { bundle, options: options.clone(), cost: options.cost.clone() })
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

    fn windings(&self) -> Vec<i32> {
        if self.winds() { vec![0, 1, -1] } else { vec![0] }
    }

    /// Whether initial maps can wind: a rotation in G over a circle.
    fn winds(&self) -> bool {
        self.bundle.group.has_rotation() && self.bundle.domain == ShapeDomain::Circle
    }

    /// How many times `link` turns relative to `base` as the shape goes once around S (0 unless
    /// initial maps can wind). A candidate (link, k) searches the sections whose flat output turns
    /// `relative_winding(link, base) − k` times relative to `base`: its homotopy class.
    fn relative_winding(&self, link: usize, base: usize) -> i32 {
        if !self.winds() || link == base {
            return 0;
        }
        let b = self.bundle;
        let n = 64;
        let mut total = 0.0;
        let mut prev: Option<f64> = None;
        let mut first = 0.0;
        for i in 0..n {
            let s = std::f64::consts::TAU * i as f64 / n as f64;
            let q = b.configuration_at(s, &Planar::identity(), base);
            let kin = b.model.kinematics(&q);
            let a = planar_pose(&kin.rot[link], &kin.pos[link]).angle;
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
    }

    fn quad_points(&self, mesh: &Mesh, reference: usize) -> Result<Vec<QuadPoint>> {
        let quads = mesh
            .quadrature_points(self.options.quadrature)
            .into_iter()
            .map(|(s, c, e)| self.quad_point(mesh, s, c, e, reference, self.bundle.geometry(s, reference)))
            .collect();
        self.checked(quads, reference)
    }

    /// A quadrature point (weight c, element e) with its geometry in `reference`'s trivialization.
    fn quad_point(&self, mesh: &Mesh, s: f64, c: f64, element: usize, reference: usize, geo: ShapeGeometry) -> QuadPoint {
        let sg = geo.shape_metric.max(1e-300).sqrt();
        let cost_connection = match &self.cost {
            Cost::Frame { frame } => match self.bundle.model.link_index(frame) {
                Some(l) => self.bundle.frame_connection(s, reference, l).1,
                None => geo.connection.iter().cloned().collect(),
            },
            Cost::Momentum => geo.connection.iter().cloned().collect(),
        };
        QuadPoint { s, element, weight: c / sg, sqrt_g_weight: c * sg, geo, cost_connection, basis: mesh.basis(s) }
    }

    fn checked(&self, quads: Vec<QuadPoint>, reference: usize) -> Result<Vec<QuadPoint>> {
        if quads.iter().any(|q| !(q.geo.shape_metric > 0.0) || q.geo.k.iter().any(|x| !x.is_finite())) {
            let name = &self.bundle.model.links[reference].name;
            return Err(Error::Numerical(format!("degenerate geometry in the trivialization of '{name}' (horizontal shape metric not positive)")));
        }
        Ok(quads)
    }

    /// The quadrature points of `link`'s trivialization from those of `base`'s, by the change of
    /// trivialization instead of the geometry anew. With g_link = g χ(s) (χ and a = χ′χ⁻¹ from
    /// [`Bundle::frame_connection`]), body velocities are ξ = Ad_χ ξ′ − a ṡ, so every quadratic
    /// form on (ṡ, ξ) — the metric, K — is pulled back by J = [[1, 0], [−a, Ad_χ]]; the locked
    /// inertia, connection and m follow from the metric, G and rank Δ are invariant. Checked at the
    /// first point against the geometry computed in `link`'s trivialization (any disagreement
    /// beyond round-off, e.g. a model whose projection onto G is not equivariant: computed anew).
    fn retrivialized(&self, mesh: &Mesh, base_quads: &[QuadPoint], base: usize, link: usize) -> Result<Vec<QuadPoint>> {
        let points = mesh.quadrature_points(self.options.quadrature);
        let moved: Option<Vec<QuadPoint>> = (points.len() == base_quads.len())
            .then(|| {
                points
                    .into_iter()
                    .zip(base_quads)
                    .map(|((s, c, e), q)| Some(self.quad_point(mesh, s, c, e, link, self.change_trivialization(&q.geo, base, link)?)))
                    .collect()
            })
            .flatten();
        let agrees = match (&moved, base_quads.first()) {
            (Some(m), Some(q)) => {
                let direct = self.bundle.geometry(q.s, link);
                let close = |a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>| (a - b).amax() <= 1e-9 * b.amax().max(1e-300);
                close(&m[0].geo.k, &direct.k)
                    && close(&m[0].geo.locked_inertia, &direct.locked_inertia)
                    && (&m[0].geo.connection - &direct.connection).amax() <= 1e-9 * direct.connection.amax().max(1.0)
                    && (m[0].geo.shape_metric - direct.shape_metric).abs() <= 1e-9 * direct.shape_metric.abs()
            }
            _ => false,
        };
        match moved {
            Some(m) if agrees => self.checked(m, link),
            _ => self.quad_points(mesh, link),
        }
    }

    /// See [`Self::retrivialized`]; None where the coordinates are not (ṡ, Lie algebra).
    fn change_trivialization(&self, geo: &ShapeGeometry, base: usize, link: usize) -> Option<ShapeGeometry> {
        let b = self.bundle;
        let group = b.group;
        let dim = group.dim();
        let n = dim + 1;
        if geo.metric.nrows() != n || geo.k.nrows() != n || geo.t.ncols() != n {
            return None;
        }
        let (chi, a) = b.frame_connection(geo.s, base, link);
        let mut jc = nalgebra::DMatrix::zeros(n, n);
        jc[(0, 0)] = 1.0;
        for k in 0..dim {
            let mut e = vec![0.0; dim];
            e[k] = 1.0;
            let col = group.adjoint(&chi, &e);
            for r in 0..dim {
                jc[(r + 1, k + 1)] = col[r];
            }
            jc[(k + 1, 0)] = -a[k];
        }
        let metric = jc.transpose() * &geo.metric * &jc;
        let k = jc.transpose() * &geo.k * &jc;
        let locked_inertia = metric.view((1, 1), (dim, dim)).into_owned();
        let ia = metric.view((1, 0), (dim, 1)).column(0).into_owned();
        let connection = locked_inertia.clone().cholesky()?.solve(&ia);
        let m = metric[(0, 0)];
        let shape_metric = m - ia.dot(&connection);
        let com = chi.inverse().apply(geo.com);
        // T′ = [dq0′/ds | generators at q0′] at the link's own q0′(s) (kinematics only).
        let qd = b.configuration_at(crate::real::variable(geo.s), &Planar::identity(), link);
        let q: Vec<f64> = qd.iter().map(|x| x.re).collect();
        let mut t = nalgebra::DMatrix::zeros(n, n);
        for (i, x) in qd.iter().enumerate() {
            t[(i, 0)] = x.eps;
        }
        t.view_mut((0, 1), (n, dim)).copy_from(&b.generators(&q));
        Some(ShapeGeometry { s: geo.s, q, t, metric, m, locked_inertia, connection, shape_metric, rank_delta: geo.rank_delta, k, com })
    }

    /// Solve: try the candidates (one per homotopy class), verify the best, keep it.
    ///
    /// Every answer carries its error estimate (see [`ErrorEstimate`]); with `solver.tolerance`
    /// the mesh is refined (elements doubled, the chosen candidate re-solved) until the estimate
    /// is below it, or the mesh reaches the largest allowed size.
    pub fn solve(&self, progress: &mut dyn FnMut(Progress)) -> Result<Section> {
        let t0 = Instant::now();
        let mut section = self.solve_on(self.options.elements, None, progress)?;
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
                let (reference, winding) = (self.bundle.model.link_index(&section.reference_link).unwrap_or(0), section.winding);
                let mut refined = self.solve_on(elements, Some((reference, winding)), progress)?;
                refined.candidates = section.candidates.clone();
                section = refined;
            }
            let met = section.error_estimate.as_ref().is_some_and(|e| e.position.max(e.angle) <= tolerance);
            section.tolerance = Some(ToleranceOutcome { tolerance, met, elements: section.mesh.elements });
        }
        section.timings_ms.total = t0.elapsed().as_secs_f64() * 1e3;
        Ok(section)
    }

    /// One solve on `elements` elements: every candidate (or only `only`), verified, with its
    /// error estimate.
    fn solve_on(&self, elements: usize, only: Option<(usize, i32)>, progress: &mut dyn FnMut(Progress)) -> Result<Section> {
        let t0 = Instant::now();
        let mesh = Mesh::new(self.bundle.domain, elements);
        let mut timings = Timings::default();
        let links = match only {
            Some((link, _)) => vec![link],
            None => self.reference_candidates(),
        };
        let Some(&base) = links.first() else {
            return Err(Error::Model("no reference link to try".into()));
        };
        let name = |l: usize| self.bundle.model.links[l].name.clone();
        // One candidate per homotopy class, in link order.
        let mut plan: Vec<(usize, Vec<i32>)> = Vec::new();
        let mut classes: Vec<(i32, usize, i32)> = Vec::new();
        for link in links {
            let rel = self.relative_winding(link, base);
            let mut todo = Vec::new();
            let windings = match only {
                Some((_, k)) => vec![k],
                None => self.windings(),
            };
            for k in windings {
                let class = rel - k;
                if let Some((_, l0, k0)) = classes.iter().find(|c| c.0 == class) {
                    progress(Progress::Skipped { reference: name(link), winding: k, same_as: name(*l0), same_as_winding: *k0 });
                } else {
                    classes.push((class, link, k));
                    todo.push(k);
                }
            }
            if !todo.is_empty() {
                plan.push((link, todo));
            }
        }
        // Geometry, then the candidates, each spread over the cores. Below 16 elements a thread
        // costs more than it saves (measured: m = 8 is 10 % slower on 2).
        let cores = || if elements < 16 { 1 } else { std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1) };
        let threads = self.options.threads.unwrap_or_else(cores);
        // Geometry in the first link's trivialization, its points in chunks beside the scan of
        // rank Δ over S (a property of Δ ⊂ TQ, the same in every trivialization, so done once);
        // the other links' by the change of trivialization (a kinematic evaluation per point).
        let tg = Instant::now();
        let (first, p) = (plan[0].0, self.options.quadrature);
        report_geometry(progress, name(first), mesh.elements * p);
        let points = mesh.quadrature_points(p);
        let chunk = points.len().div_ceil(if threads > 1 { 2 * threads } else { 1 }).max(1);
        let mut geo_jobs: Vec<Option<&[QuadratureNode]>> = points.chunks(chunk).map(Some).collect();
        geo_jobs.push(None);
        let geometry = parallel_map(&geo_jobs, threads, progress, |job, _| match job {
            Some(pts) => (pts.iter().map(|&(s, c, e)| self.quad_point(&mesh, s, c, e, first, self.bundle.geometry(s, first))).collect(), Vec::new()),
            None => (Vec::new(), self.rank_changes(base)),
        });
        let mut first_quads = Vec::with_capacity(points.len());
        let mut rank_changes = Vec::new();
        for (job, (q, ranks)) in geo_jobs.iter().zip(geometry) {
            match job {
                Some(_) => first_quads.extend(q),
                None => rank_changes = ranks,
            }
        }
        let mut quads: Vec<(usize, Vec<QuadPoint>)> = vec![(first, self.checked(first_quads, first)?)];
        for (link, _) in &plan[1..] {
            report_geometry(progress, name(*link), mesh.elements * p);
            let moved = self.retrivialized(&mesh, &quads[0].1, first, *link)?;
            quads.push((*link, moved));
        }
        timings.geometry += tg.elapsed().as_secs_f64() * 1e3;
        let transcriptions =
            quads.iter().map(|(_, q)| Transcription::new(self.bundle.group, &mesh, q, self.options.null_tolerance)).collect::<Result<Vec<_>>>()?;
        let jobs: Vec<(usize, usize, i32)> = plan.iter().enumerate().flat_map(|(i, (link, ks))| ks.iter().map(move |k| (i, *link, *k))).collect();
        let solved = parallel_map(&jobs, threads, progress, |&(i, link, winding), report| {
            let mut t = Timings::default();
            let r = self.solve_candidate(&transcriptions[i], link, winding, None, &mut t, report);
            if let Ok(r) = &r {
                report(Progress::Candidate {
                    reference: name(link),
                    winding,
                    orthogonal: r.residual() <= FLAT_C,
                    constraint_residual: r.residual(),
                    cost: r.cost,
                });
            }
            (r, t)
        });
        drop(transcriptions);
        let mut results: Vec<CandidateResult> = Vec::with_capacity(jobs.len());
        for (r, t) in solved {
            timings.assembly += t.assembly;
            timings.qp += t.qp;
            results.push(r?);
        }
        // Verification, best first: the orthogonal candidates by cost, then the nearly orthogonal
        // ones by residual; the first with a regular lift wins. Otherwise the smallest residual.
        let tv = Instant::now();
        let by = |key: fn(&CandidateResult) -> f64, keep: fn(f64) -> bool, results: &[CandidateResult]| {
            let mut v: Vec<usize> = (0..results.len()).filter(|&i| keep(results[i].residual())).collect();
            v.sort_by(|&a, &b| key(&results[a]).total_cmp(&key(&results[b])));
            v
        };
        let mut order = by(|r| r.cost, |cr| cr <= FLAT_C, &results);
        order.extend(by(|r| r.residual(), |cr| cr > FLAT_C && cr <= APPROX_C, &results));
        let mut chosen = None;
        for i in order {
            let reg = self.regularity(&mesh, results[i].reference, results[i].winding, &results[i].w);
            results[i].regularity = Some(reg);
            progress(Progress::Regularity { reference: name(results[i].reference), winding: results[i].winding, min_regularity: reg.0 });
            if reg.0 >= MIN_REGULARITY {
                chosen = Some(i);
                break;
            }
        }
        let chosen = match chosen {
            Some(i) => i,
            None => (0..results.len()).min_by(|&a, &b| results[a].residual().total_cmp(&results[b].residual())).unwrap_or(0),
        };
        if results[chosen].regularity.is_none() {
            let r = &results[chosen];
            results[chosen].regularity = Some(self.regularity(&mesh, r.reference, r.winding, &r.w));
        }
        let candidates = results
            .iter()
            .map(|r| CandidateSummary {
                reference_link: name(r.reference),
                winding: r.winding,
                constraint_residual: r.residual(),
                cost: r.cost,
                min_regularity: r.regularity.map(|x| x.0),
                verdict: verdict_kind(r.residual(), r.regularity.map(|x| x.0)),
            })
            .collect();
        let best = results.swap_remove(chosen);
        let ref_quads = quads.iter().find(|(l, _)| *l == best.reference).map(|(_, q)| q.as_slice()).unwrap_or(&[]);
        let verdict = self.verdict(&best, ref_quads, rank_changes);
        let gauge = self.gauge(&mesh, ref_quads, best.reference, best.winding, &best.w)?;
        timings.verification += tv.elapsed().as_secs_f64() * 1e3;
        let te = Instant::now();
        let answer = Answer { mesh: &mesh, winding: best.winding, w: &best.w, gauge };
        let error_estimate = match self.error_estimate(&answer, best.reference, ref_quads) {
            Ok(e) => e,
            Err(e) => {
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
            mesh,
            quadrature: self.options.quadrature,
            coefficients: best.w,
            gauge,
            verdict,
            candidates,
            timings_ms: timings,
        })
    }

    /// The answer on `elements` elements for one candidate (no search, no verification), from
    /// the answer `fine` on a mesh that nests it (`fine_quads` its quadrature points).
    ///
    /// Where the fine mesh subdivides this one, its quadrature points serve as a composite rule
    /// (the fine elements' Gauss points inside each coarse element: at least as exact as the
    /// coarse element's own rule, with no new geometry), and the re-linearization starts from the
    /// fine answer's nodal values at the shared nodes (its restriction), which is within the
    /// discretization error of the coarse answer, so few steps remain. Otherwise the coarse mesh
    /// gets its own quadrature points and starts from the initial map.
    fn coarse_answer(&self, elements: usize, reference: usize, fine: &Answer, fine_quads: &[QuadPoint]) -> Result<(Mesh, Vec<f64>, Planar<f64>)> {
        let mesh = Mesh::new(self.bundle.domain, elements);
        let ratio = fine.mesh.elements / elements;
        let nested = ratio >= 1 && fine.mesh.elements.is_multiple_of(elements) && fine_quads.len() == fine.mesh.elements * self.options.quadrature;
        let (quads, start) = if nested {
            let quads: Vec<QuadPoint> = fine_quads.iter().map(|q| QuadPoint { element: q.element / ratio, basis: mesh.basis(q.s), ..q.clone() }).collect();
            let dim = self.bundle.group.dim();
            // Node j of the coarse mesh is node j·ratio of the fine one; both carry (value, first,
            // second derivative in s) per Lie-algebra component.
            let mut w = vec![0.0; mesh.scalar_dofs() * dim];
            for (c, x) in w.iter_mut().enumerate() {
                let (node, rest) = (c / (3 * dim), c % (3 * dim));
                *x = fine.w[node * ratio * 3 * dim + rest];
            }
            (quads, Some(w))
        } else {
            (self.quad_points(&mesh, reference)?, None)
        };
        let tr = Transcription::new(self.bundle.group, &mesh, &quads, self.options.null_tolerance)?;
        let r = self.solve_candidate(&tr, reference, fine.winding, start, &mut Timings::default(), &mut |_| {})?;
        let gauge = self.gauge(&mesh, &quads, reference, fine.winding, &r.w)?;
        Ok((mesh, r.w, gauge))
    }

    /// See [`ErrorEstimate`]. None when the mesh has a single element.
    fn error_estimate(&self, fine: &Answer, reference: usize, quads: &[QuadPoint]) -> Result<Option<ErrorEstimate>> {
        let m = fine.mesh.elements;
        if m < 2 {
            return Ok(None);
        }
        let group = self.bundle.group;
        let samples = (8 * m).clamp(64, 4096);
        let grid: Vec<f64> = (0..samples).map(|i| fine.mesh.lower() + fine.mesh.length() * (i as f64 + 0.5) / samples as f64).collect();
        let y = |a: &Answer, s: f64| transition(&group, a.mesh, a.w, a.winding, s).inverse().compose(&a.gauge);
        let yf: Vec<Planar<f64>> = grid.iter().map(|&s| y(fine, s)).collect();
        let difference = |a: &Answer| {
            let (mut dp, mut da) = (0.0f64, 0.0f64);
            for (s, f) in grid.iter().zip(&yf) {
                let c = y(a, *s);
                dp = dp.max(((c.t[0] - f.t[0]).powi(2) + (c.t[1] - f.t[1]).powi(2)).sqrt());
                da = da.max(crate::real::wrap_angle(c.angle - f.angle).abs());
            }
            (dp, da)
        };
        // The half and quarter meshes solved side by side.
        let quarter = || (m / 4 >= 2).then(|| self.coarse_answer(m / 4, reference, fine, quads));
        let (half, quarter) = if self.options.threads == Some(1) || m < 16 {
            (self.coarse_answer(m / 2, reference, fine, quads), quarter())
        } else {
            std::thread::scope(|scope| {
                let quarter = scope.spawn(quarter);
                let half = self.coarse_answer(m / 2, reference, fine, quads);
                (half, quarter.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            })
        };
        let (hm, hw, hg) = half?;
        let half = Answer { mesh: &hm, winding: fine.winding, w: &hw, gauge: hg };
        let (dp, da) = difference(&half);
        // The observed order from the quarter mesh: per component above round-off, the smaller
        // order (the larger estimate) counts.
        let mut observed = None;
        if let Some(quarter) = quarter {
            let (qm, qw, qg) = quarter?;
            let quarter = Answer { mesh: &qm, winding: fine.winding, w: &qw, gauge: qg };
            let (mut qp, mut qa) = (0.0f64, 0.0f64);
            for s in &grid {
                let (a, b) = (y(&quarter, *s), y(&half, *s));
                qp = qp.max(((a.t[0] - b.t[0]).powi(2) + (a.t[1] - b.t[1]).powi(2)).sqrt());
                qa = qa.max(crate::real::wrap_angle(a.angle - b.angle).abs());
            }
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

    /// Re-linearization from `start` (default: the initial map, ζ = 0): Gauss–Newton steps on the spline coefficients until
    /// the step vanishes or the true C and J stop improving.
    fn solve_candidate(
        &self,
        tr: &Transcription,
        reference: usize,
        winding: i32,
        start: Option<Vec<f64>>,
        timings: &mut Timings,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<CandidateResult> {
        let group = self.bundle.group;
        let o0 = omega0(&group, winding);
        let shape_length = tr.shape_length();
        let mut w = start.filter(|w| w.len() == tr.coefficients()).unwrap_or_else(|| vec![0.0; tr.coefficients()]);
        let (mut c, mut j) = tr.functionals(&w, &o0);
        let mut iterations = 0;
        let mut converged = false;
        let mut last_step = f64::INFINITY;
        let rname = self.bundle.model.links[reference].name.clone();
        let max_it = if group.is_abelian() { 2 } else { self.options.max_iterations.max(1) };
        for it in 0..max_it {
            let ta = Instant::now();
            let models = tr.models(&w, &o0);
            timings.assembly += ta.elapsed().as_secs_f64() * 1e3;
            let tq = Instant::now();
            let step = tr.step(&models)?;
            timings.qp += tq.elapsed().as_secs_f64() * 1e3;
            let smax = tr.apply(&mut w, &step.delta);
            iterations = it + 1;
            if !w.iter().all(|x| x.is_finite()) {
                return Err(Error::Numerical("re-linearization diverged".into()));
            }
            let (c_prev, j_prev) = (c, j);
            (c, j) = tr.functionals(&w, &o0);
            progress(Progress::Iteration { reference: rname.clone(), winding, iteration: iterations, step: smax, constraint_residual: c / shape_length });
            let wmax = w.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1.0);
            // A small step that shrank tenfold: the iteration contracts, what remains is far below it.
            let small = smax <= 1e-6 * wmax && smax <= 0.1 * last_step;
            // C and J at round-off level of their quadrature sums: nothing left to improve.
            let stalled = it > 0 && (c - c_prev).abs() <= 1e-14 * shape_length && (j - j_prev).abs() <= 1e-13 * j_prev.abs();
            last_step = smax;
            if small || stalled {
                converged = true;
                break;
            }
        }
        Ok(CandidateResult { reference, winding, w, constraint: c, cost: j, shape_length, iterations, converged, regularity: None })
    }

    /// The chosen candidate's verdict (regularity already checked).
    fn verdict(&self, r: &CandidateResult, quads: &[QuadPoint], rank_changes: Vec<f64>) -> Verdict {
        let rank_min = quads.iter().map(|q| q.geo.rank_delta).min().unwrap_or(0);
        let rank_max = quads.iter().map(|q| q.geo.rank_delta).max().unwrap_or(0);
        let (reg, reg_at) = r.regularity.unwrap_or((0.0, 0.0));
        let cr = r.residual();
        let n = self.bundle.nq();
        let kind = verdict_kind(cr, Some(reg)).unwrap_or(VerdictKind::None);
        let reason = match kind {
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
            iterations: r.iterations,
            converged: r.converged,
        }
    }

    /// Shapes (on a dense grid) where rank Δ differs from its most common value.
    fn rank_changes(&self, reference: usize) -> Vec<f64> {
        let mesh = Mesh::new(self.bundle.domain, 1);
        let n = 64;
        let samples: Vec<(f64, usize)> = (0..n)
            .map(|i| {
                let s = mesh.lower() + mesh.length() * i as f64 / n as f64;
                (s, self.bundle.geometry(s, reference).rank_delta)
            })
            .collect();
        let mut counts = std::collections::HashMap::new();
        for (_, r) in &samples {
            *counts.entry(*r).or_insert(0) += 1;
        }
        let typical = counts.into_iter().max_by_key(|(_, c)| *c).map(|(r, _)| r).unwrap_or(0);
        samples.into_iter().filter(|(_, r)| *r != typical).map(|(s, _)| s).collect()
    }

    /// Regularity of the lift over S (minimum, and where). At rest, the unactuated equations at shape
    /// s read b(s) · f = 0, with b = (momentum Jacobian · X) the balance direction and f the
    /// specific force of the flat output (|f| = |g| in the plane for two translations; f = a u - g
    /// for one). Regularity(s) = |b'(s) · f*| / (|b| |f*|) at the solution f*: for two translations
    /// the rate at which the balance direction turns with the shape (rad/rad), which for the aerial
    /// manipulator is d(output angle)/dψ. A sign change over S means a singular lift (0).
    pub fn regularity(&self, mesh: &Mesh, reference: usize, winding: i32, w: &[f64]) -> (f64, f64) {
        let b = self.bundle;
        // Eight samples per element (the section's own resolution), at least 64.
        let n = (8 * mesh.elements).clamp(64, 4096);
        let mut min = (f64::INFINITY, 0.0);
        let mut prev: Option<(f64, f64)> = None;
        let mut first: Option<(f64, f64)> = None;
        for i in 0..n {
            let s = mesh.lower() + mesh.length() * (i as f64 + 0.5) / n as f64;
            let Some(rate) = self.balance_rate(mesh, reference, winding, w, s) else { continue };
            if rate.abs() < min.0 {
                min = (rate.abs(), s);
            }
            if let Some((ps, pr)) = prev
                && pr * rate < 0.0
            {
                let z = ps + (s - ps) * pr / (pr - rate);
                return (0.0, z);
            }
            if first.is_none() {
                first = Some((s, rate));
            }
            prev = Some((s, rate));
        }
        if let (Some((_, fr)), Some((_, lr)), ShapeDomain::Circle) = (first, prev, b.domain)
            && fr * lr < 0.0
        {
            return (0.0, 0.0);
        }
        if min.0.is_finite() { min } else { (0.0, 0.0) }
    }

    fn balance_rate(&self, mesh: &Mesh, reference: usize, winding: i32, w: &[f64], s: f64) -> Option<f64> {
        let b = self.bundle;
        let sd = crate::real::variable(s);
        let phi = transition(&b.group, mesh, w, winding, sd);
        let q1 = b.configuration_at(sd, &phi, reference);
        let q1r: Vec<f64> = q1.iter().map(|x| x.re).collect();
        let col = ukernel_column(&b.input_matrix(&q1r));
        let f = b.input_matrix(&q1);
        let x = kernel_projector(&f).column(col).into_owned();
        let kin = b.model.kinematics(&q1);
        let bm = b.model.momentum_jacobian(&kin) * x;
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

    /// The gauge h (y = g φ⁻¹ h): pinned by the user, or the default of pitfall 9 made intrinsic:
    /// flat-output origin at the √G-weighted mean of the COM over S, and zero mean rotation relative
    /// to the link whose orientation varies least (without winding) relative to the flat output.
    fn gauge(&self, mesh: &Mesh, quads: &[QuadPoint], reference: usize, winding: i32, w: &[f64]) -> Result<Planar<f64>> {
        let b = self.bundle;
        let group = b.group;
        if let Gauge::Pinned { shape, position, angle } = &self.options.gauge {
            let phi = transition(&group, mesh, w, winding, *shape);
            let p = group.project(&Planar { angle: *angle, t: [position[0], position[2]] });
            return Ok(phi.compose(&p));
        }
        let mut wsum = 0.0;
        let mut com = [0.0, 0.0];
        let nl = b.model.links.len();
        let mut angles: Vec<Vec<f64>> = vec![Vec::new(); nl];
        let mut weights = Vec::new();
        for qp in quads {
            let wt = qp.sqrt_g_weight;
            let phi = transition(&group, mesh, w, winding, qp.s);
            let q1 = b.configuration_at(qp.s, &phi, reference);
            let kin = b.model.kinematics(&q1);
            let cm = b.model.com(&kin);
            com[0] += wt * cm.x;
            com[1] += wt * cm.z;
            wsum += wt;
            for (l, a) in angles.iter_mut().enumerate() {
                a.push(planar_pose(&kin.rot[l], &kin.pos[l]).angle);
            }
            weights.push(wt);
        }
        if !(wsum > 0.0) {
            return Err(Error::Numerical("zero shape length".into()));
        }
        let t = [com[0] / wsum, com[1] / wsum];
        let mut angle = 0.0;
        if group.has_rotation() {
            let mut best = (f64::INFINITY, 0.0);
            for l in 0..nl {
                if b.model.links[l].mass <= 0.0 {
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
                if b.domain == ShapeDomain::Circle && total.abs() > 1.0 {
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
        Ok(group.project(&Planar { angle, t }))
    }
}

/// (s, weight, element) of one quadrature point, as [`Mesh::quadrature_points`] gives them.
type QuadratureNode = (f64, f64, usize);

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
            let moved = solver.change_trivialization(&bundle.geometry(s, base), base, arm).unwrap();
            let direct = bundle.geometry(s, arm);
            for (a, b) in [(&moved.k, &direct.k), (&moved.metric, &direct.metric), (&moved.locked_inertia, &direct.locked_inertia), (&moved.t, &direct.t)] {
                assert!((a - b).amax() <= 1e-11 * b.amax(), "s = {s}: {a} vs {b}");
            }
            assert!((&moved.connection - &direct.connection).amax() <= 1e-11, "s = {s}");
            assert!((moved.shape_metric - direct.shape_metric).abs() <= 1e-11 * direct.shape_metric, "s = {s}");
            assert!((moved.com[0] - direct.com[0]).abs() + (moved.com[1] - direct.com[1]).abs() <= 1e-12, "s = {s}");
            assert_eq!(moved.rank_delta, direct.rank_delta);
            for (a, b) in moved.q.iter().zip(&direct.q) {
                assert!((a - b).abs() <= 1e-12, "s = {s}");
            }
        }
    }
}
