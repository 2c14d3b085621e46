//! The transcription over a shape space of dimension d = 1..3 (a tensor-product [`Basis`]): each
//! quadrature point carries d shape directions, the section's body velocity Ω_i = φ⁻¹ ∂_i φ along
//! each shape coordinate, and the trace of the pulled-back forms taken with the horizontal shape
//! metric 𝔾 (d × d), so that
//!
//!   C = Σ_q c_q √det 𝔾 · 𝔾^{ij} [e_i; Ω_i]ᵀ K [e_j; Ω_j],
//!   J = Σ_q c_q √det 𝔾 · 𝔾^{ij} (Ω_i + 𝔸_i)ᵀ 𝕀 (Ω_j + 𝔸_j),
//!
//! with K over the trivialized coordinates (d shape directions, then the Lie algebra) and 𝔸_i the
//! connection along ∂_i. At d = 1 these are the paper's 1-D C and J (c_q / √G weights).
//! Parametrization and gauge as there: φ = φ0 · exp(ζ), ζ with `dim G` coefficients per scalar dof,
//! the first node's values fixed; φ0 has the constant body velocity `o0[i]` along ∂_i.

use super::{Algebra, Models, QuadPoint, Se3At, se3_section_velocity};
use crate::error::{Error, Result};
use crate::fem::{Basis, LocalBasis, MAX_SHAPE_DIM, QuadraturePoint};
use crate::qp::{StepSolution, StepSolver, SymmetricPattern};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use nalgebra::DMatrix;

/// Largest Lie algebra handled by the planar element kernels (SE(3) has its own).
const MAX_DIM: usize = 3;

/// Points of one element that SE(3)'s kernel takes at a time (one element of the usual rule has
/// 6² = 36; measured at m = 2 with the 8 × 8 mesh's 576 points per element: 260 ms per assembly
/// in one pass, its 36 MB Z out of cache, against 50 ms for the same points on the fine mesh).
const SE3_POINT_CHUNK: usize = 36;

/// Largest shape-space dimension of SE(3)'s kernel (its element matrices grow like (6^d · 6)²).
const SE3_MAX_SHAPE_DIM: usize = 2;

/// Geometry and basis at one quadrature point of a d-dimensional shape space.
#[derive(Clone, Debug)]
pub struct ShapeQuadPoint {
    /// The shape point (d coordinates).
    pub s: Vec<f64>,
    /// The (tensor) element it lies in.
    pub element: usize,
    /// c_q √det 𝔾 · 𝔾⁻¹ (d × d): the quadrature weight of the trace's terms ij.
    pub weight: DMatrix<f64>,
    /// c_q √det 𝔾: the point's share of the shape space's volume.
    pub volume_weight: f64,
    /// K over (d shape directions, Lie algebra): (d + dim G) × (d + dim G).
    pub k: DMatrix<f64>,
    /// 𝕀 (dim G × dim G).
    pub locked_inertia: DMatrix<f64>,
    /// The connection in the cost (mechanical, or a frame's flat connection), dim G × d: column i
    /// is 𝔸(∂_i).
    pub cost_connection: DMatrix<f64>,
    /// The basis and its partial derivatives at the point.
    pub basis: LocalBasis<f64>,
}

impl ShapeQuadPoint {
    /// A point from its quadrature point, the horizontal shape metric 𝔾 (d × d, positive definite)
    /// and the blocks K, 𝕀, 𝔸 there, with the basis of `basis` at it.
    pub fn new(
        basis: &impl Basis,
        q: &QuadraturePoint,
        shape_metric: &DMatrix<f64>,
        k: DMatrix<f64>,
        locked_inertia: DMatrix<f64>,
        cost_connection: DMatrix<f64>,
    ) -> Result<ShapeQuadPoint> {
        let d = basis.shape_dim();
        let dim = locked_inertia.nrows();
        if shape_metric.shape() != (d, d) || k.shape() != (d + dim, d + dim) || cost_connection.shape() != (dim, d) {
            return Err(Error::Numerical(format!(
                "geometry of the wrong size at s = {:?}: 𝔾 {:?}, K {:?}, 𝔸 {:?} for d = {d}, dim G = {dim}",
                q.s,
                shape_metric.shape(),
                k.shape(),
                cost_connection.shape()
            )));
        }
        let degenerate = || Error::Numerical(format!("degenerate geometry at s = {:?} (horizontal shape metric not positive definite)", q.s));
        let chol = shape_metric.clone().cholesky().ok_or_else(degenerate)?;
        let det = chol.determinant();
        if !(det > 0.0) || !det.is_finite() {
            return Err(degenerate());
        }
        let volume_weight = q.weight * det.sqrt();
        let weight = chol.inverse() * volume_weight;
        Ok(ShapeQuadPoint { s: q.s.clone(), element: q.element, weight, volume_weight, k, locked_inertia, cost_connection, basis: basis.basis_at(&q.s) })
    }

    /// The point of a one-dimensional transcription (weights c/√G and c√G as they are).
    pub fn from_1d(q: &QuadPoint) -> ShapeQuadPoint {
        let b = &q.basis;
        ShapeQuadPoint {
            s: vec![q.s],
            element: q.element,
            weight: DMatrix::from_element(1, 1, q.weight),
            volume_weight: q.sqrt_g_weight,
            k: q.geo.k.clone(),
            locked_inertia: q.geo.locked_inertia.clone(),
            cost_connection: DMatrix::from_column_slice(q.cost_connection.len(), 1, &q.cost_connection),
            basis: LocalBasis { element: q.element, dofs: b.dofs.to_vec(), value: b.value.to_vec(), deriv: b.deriv.to_vec() },
        }
    }
}

/// Fixed-size geometry of one point (d ≤ 3, dim G ≤ N), laid out once by [`ShapeTranscription::new`]:
/// N = 3 for the planar kernels, 6 for SE(3)'s.
#[derive(Clone, Copy, Debug)]
struct Point<const N: usize> {
    /// 2 W (d × d).
    w2: [[f64; 3]; 3],
    /// K_{s_i s_j}.
    kss: [[f64; 3]; 3],
    /// K_{g_a s_j} at `kgs[j][a]`.
    kgs: [[f64; N]; 3],
    /// K_{s_i g_a} at `ksg[i][a]`.
    ksg: [[f64; N]; 3],
    /// K_{g_a g_b}.
    kgg: [[f64; N]; N],
    /// 𝕀.
    li: [[f64; N]; N],
    /// 𝔸(∂_j)^a at `conn[j][a]`.
    conn: [[f64; N]; 3],
}

impl<const N: usize> Point<N> {
    fn new(q: &ShapeQuadPoint, d: usize, dim: usize) -> Point<N> {
        let mut p =
            Point { w2: [[0.0; 3]; 3], kss: [[0.0; 3]; 3], kgs: [[0.0; N]; 3], ksg: [[0.0; N]; 3], kgg: [[0.0; N]; N], li: [[0.0; N]; N], conn: [[0.0; N]; 3] };
        for i in 0..d {
            for j in 0..d {
                p.w2[i][j] = 2.0 * q.weight[(i, j)];
                p.kss[i][j] = q.k[(i, j)];
            }
            for a in 0..dim {
                p.kgs[i][a] = q.k[(d + a, i)];
                p.ksg[i][a] = q.k[(i, d + a)];
                p.conn[i][a] = q.cost_connection[(a, i)];
            }
        }
        for a in 0..dim {
            for b in 0..dim {
                p.kgg[a][b] = q.k[(d + a, d + b)];
                p.li[a][b] = q.locked_inertia[(a, b)];
            }
        }
        p
    }
}

/// The transcription of one mesh of a d-dimensional shape space and one reference trivialization.
///
/// The step's unknowns are the free coefficients in an order of this transcription's choosing
/// (banded where it can be, see [`Self::unknown`]); [`Self::apply`] maps a step back onto the
/// coefficients.
pub struct ShapeTranscription<'q> {
    algebra: Algebra,
    quads: &'q [ShapeQuadPoint],
    /// dim G.
    dim: usize,
    /// d.
    shape_dim: usize,
    /// Local functions per element (6^d).
    local: usize,
    /// Coefficient -> reduced unknown (None: fixed by the gauge).
    unknown: Vec<Option<usize>>,
    /// Scalar dofs of each element in local order: dofs[e * local..(e + 1) * local].
    dofs: Vec<usize>,
    /// Per element, the stored entries of its local Hessians: (position lo · l + hi in the
    /// row-major l × l upper triangle, position in the pattern's values), l = local · dim G.
    hessian_scatter: Vec<(usize, usize)>,
    /// hessian_scatter[hessian_start[e]..hessian_start[e + 1]] belong to element e.
    hessian_start: Vec<usize>,
    /// Per element, (local index, reduced unknown) of its free local coefficients.
    gradient_scatter: Vec<(usize, usize)>,
    gradient_start: Vec<usize>,
    /// Per element, the local upper-triangle Hessian entries and local gradient entries that are
    /// not scattered (fixed unknowns), to be zeroed after the element: `unread[unread_start[e]..]`,
    /// Hessian positions, then gradient ones offset by l · l.
    unread: Vec<usize>,
    unread_start: Vec<usize>,
    /// Quadrature points per element: quads[element_start[e]..element_start[e + 1]].
    element_start: Vec<usize>,
    /// The points' geometry as fixed-size blocks (dim G ≤ 3; empty for SE(3)).
    points: Vec<Point<3>>,
    /// The points' geometry for SE(3) (else empty).
    points6: Vec<Point<6>>,
    /// Per point: values, then ∂_0, …, ∂_{d−1} of the local functions ((1 + d) · local numbers).
    basis: Vec<f64>,
    solver: StepSolver,
}

/// Whether the unknowns of scalar dof `dof` come after all others: see [`unknown_order`].
type Late = Vec<bool>;

/// Coefficient → reduced unknown for the scalar dofs in `late` numbered last (each dof's `dim`
/// coefficients consecutive, dof order otherwise kept); the first `dim` coefficients (the first
/// node's values) are fixed by the gauge.
fn numbering(late: &Late, dim: usize) -> Vec<Option<usize>> {
    let mut unknown = vec![None; late.len() * dim];
    let mut next = 0;
    for pass in [false, true] {
        for (dof, &l) in late.iter().enumerate() {
            if l != pass {
                continue;
            }
            for k in 0..dim {
                let c = dof * dim + k;
                if c >= dim {
                    unknown[c] = Some(next);
                    next += 1;
                }
            }
        }
    }
    unknown
}

/// Envelope size (Σ over rows of the lower triangle of row − first column + 1) of the step's
/// matrix under `unknown`, for element cliques `dofs` (`local` per element).
fn envelope_size(unknown: &[Option<usize>], dofs: &[usize], local: usize, dim: usize) -> usize {
    let n = unknown.iter().flatten().count();
    let mut first: Vec<usize> = (0..n).collect();
    for clique in dofs.chunks(local) {
        let ids = || clique.iter().flat_map(|&dof| (0..dim).filter_map(move |k| unknown[dof * dim + k]));
        let Some(lo) = ids().min() else { continue };
        for i in ids() {
            first[i] = first[i].min(lo);
        }
    }
    first.iter().enumerate().map(|(i, f)| i + 1 - f).sum()
}

/// The order of the step's unknowns: coefficient order, or, where that has a smaller envelope,
/// with the dofs whose elements span more than half of the element numbering numbered last. On a
/// circle factor that is the slowest coordinate these are the first node (slice)'s, shared by the
/// first and the last elements: the step's matrix is then banded with a narrow border, whose
/// envelope is O(n · band), where coefficient order couples the wrap across the whole matrix.
fn unknown_order(dofs: &[usize], local: usize, scalar_dofs: usize, dim: usize) -> Vec<Option<usize>> {
    let elements = dofs.len() / local;
    let (mut lo, mut hi) = (vec![usize::MAX; scalar_dofs], vec![0; scalar_dofs]);
    for (e, clique) in dofs.chunks(local).enumerate() {
        for &dof in clique {
            lo[dof] = lo[dof].min(e);
            hi[dof] = hi[dof].max(e);
        }
    }
    let late: Late = (0..scalar_dofs).map(|i| lo[i] <= hi[i] && hi[i] - lo[i] > elements / 2).collect();
    let natural = numbering(&vec![false; scalar_dofs], dim);
    if elements <= 2 || !late.iter().any(|&l| l) {
        return natural;
    }
    let wrapped = numbering(&late, dim);
    if envelope_size(&wrapped, dofs, local, dim) < envelope_size(&natural, dofs, local, dim) { wrapped } else { natural }
}

impl<'q> ShapeTranscription<'q> {
    /// `algebra` (an [`Algebra`], or a [`crate::lie::Group`] converted to one), `quads` in element
    /// order (as [`Basis::quadrature`] gives them, each with its element's basis), `null_tolerance`
    /// the τ of the step.
    pub fn new(algebra: impl Into<Algebra>, basis: &impl Basis, quads: &'q [ShapeQuadPoint], null_tolerance: f64) -> Result<ShapeTranscription<'q>> {
        Self::with_order(algebra.into(), basis, quads, null_tolerance, true)
    }

    /// [`Self::new`]; `banded`: choose the unknowns' order (else coefficient order).
    fn with_order(algebra: Algebra, basis: &impl Basis, quads: &'q [ShapeQuadPoint], null_tolerance: f64, banded: bool) -> Result<ShapeTranscription<'q>> {
        let dim = algebra.dim();
        let se3 = algebra == Algebra::Se3;
        let shape_dim = basis.shape_dim();
        if quads.iter().any(|q| q.s.len() != shape_dim || q.locked_inertia.nrows() != dim || q.element >= basis.elements()) {
            return Err(Error::Numerical(format!("quadrature points that do not match a {shape_dim}-dimensional mesh and dim G = {dim}")));
        }
        if quads.windows(2).any(|w| w[1].element < w[0].element) {
            return Err(Error::Numerical("quadrature points out of element order".into()));
        }
        if !(1..=MAX_DIM).contains(&dim) && !se3 || shape_dim > MAX_SHAPE_DIM || se3 && shape_dim > SE3_MAX_SHAPE_DIM {
            return Err(Error::Unsupported(format!("a transcription with dim G = {dim} over a {shape_dim}-dimensional shape space")));
        }
        let (elements, local, scalar_dofs) = (basis.elements(), basis.local_dofs(), basis.scalar_dofs());
        let mut element_start = vec![0; elements + 1];
        for q in quads {
            element_start[q.element + 1] += 1;
        }
        for e in 0..elements {
            element_start[e + 1] += element_start[e];
        }
        let mut dofs = Vec::with_capacity(elements * local);
        let mut element = Vec::new();
        for e in 0..elements {
            basis.element_dofs_into(e, &mut element);
            dofs.extend_from_slice(&element);
        }
        if dofs.len() != elements * local || dofs.iter().any(|&d| d >= scalar_dofs) {
            return Err(Error::Numerical("a basis whose elements do not have local_dofs() functions among its scalar dofs".into()));
        }
        // The kernels evaluate ζ from the element's coefficients: each point's basis must be its element's.
        let foreign = |q: &ShapeQuadPoint| {
            q.basis.dofs[..] != dofs[q.element * local..(q.element + 1) * local] || q.basis.value.len() != local || q.basis.deriv.len() != shape_dim * local
        };
        if let Some(q) = quads.iter().find(|q| foreign(q)) {
            return Err(Error::Numerical(format!("the quadrature point at s = {:?} does not carry the basis of its element {}", q.s, q.element)));
        }
        let unknown = if banded { unknown_order(&dofs, local, scalar_dofs, dim) } else { numbering(&vec![false; scalar_dofs], dim) };
        let n = unknown.iter().flatten().count();
        let cliques: Vec<Vec<Option<usize>>> =
            dofs.chunks(local).map(|c| c.iter().flat_map(|&dof| (0..dim).map(move |k| dof * dim + k)).map(|g| unknown[g]).collect()).collect();
        let pattern = SymmetricPattern::from_cliques(n, cliques.iter().map(|c| c.as_slice()));
        let l = local * dim;
        let (mut hessian_scatter, mut hessian_start, mut gradient_scatter, mut gradient_start) = (Vec::new(), vec![0], Vec::new(), vec![0]);
        let (mut unread, mut unread_start) = (Vec::new(), vec![0]);
        for c in &cliques {
            for (i, gi) in c.iter().enumerate() {
                if gi.is_none() {
                    unread.push(l * l + i);
                }
                for (j, gj) in c.iter().enumerate().skip(i) {
                    if gi.is_none() || gj.is_none() {
                        unread.push(i * l + j);
                    }
                }
            }
            unread_start.push(unread.len());
            for (i, gi) in c.iter().enumerate() {
                let Some(gi) = gi else { continue };
                gradient_scatter.push((i, *gi));
                for (j, gj) in c.iter().enumerate() {
                    // Each ordered local pair whose global pair is upper (both, on the diagonal
                    // of a repeated unknown) adds the local upper entry.
                    if let Some(gj) = gj
                        && gi <= gj
                        && let Some(pos) = pattern.index(*gi, *gj)
                    {
                        hessian_scatter.push((i.min(j) * l + i.max(j), pos));
                    }
                }
            }
            hessian_start.push(hessian_scatter.len());
            gradient_start.push(gradient_scatter.len());
        }
        if se3 {
            // SE(3)'s kernel writes the element Hessians in block order (i, j, [C|J], k, m): local
            // pair (u, v) = (i·G + k, j·G + m), u ≤ v, at i · L·2G² + j · 2G² + k · G + m.
            let gg = dim * dim;
            for entry in &mut hessian_scatter {
                let (u, v) = (entry.0 / l, entry.0 % l);
                entry.0 = (u / dim) * local * 2 * gg + (v / dim) * 2 * gg + (u % dim) * dim + v % dim;
            }
            // Each element's entries in the order of the pattern's values (stable: repeated
            // positions keep their order), so that the scatter runs along the global columns
            // rather than jumping across the 2 × 6.7 MB of values at 8 × 8.
            for w in hessian_start.windows(2) {
                hessian_scatter[w[0]..w[1]].sort_by_key(|&(_, pos)| pos);
            }
        }
        let points = if se3 { Vec::new() } else { quads.iter().map(|q| Point::new(q, shape_dim, dim)).collect() };
        let points6 = if se3 { quads.iter().map(|q| Point::new(q, shape_dim, dim)).collect() } else { Vec::new() };
        let mut values = Vec::with_capacity(quads.len() * (1 + shape_dim) * local);
        for q in quads {
            values.extend_from_slice(&q.basis.value);
            values.extend_from_slice(&q.basis.deriv);
        }
        let solver = StepSolver::new(pattern, null_tolerance)?;
        Ok(ShapeTranscription {
            algebra,
            quads,
            dim,
            shape_dim,
            local,
            unknown,
            dofs,
            hessian_scatter,
            hessian_start,
            gradient_scatter,
            gradient_start,
            unread,
            unread_start,
            element_start,
            points,
            points6,
            basis: values,
            solver,
        })
    }

    /// The sparsity pattern of the step's matrices (of [`Models::d`] and [`Models::a`]).
    pub fn pattern(&self) -> &SymmetricPattern {
        self.solver.pattern()
    }

    /// Whether the step uses the envelope factorization (see [`StepSolver`]).
    pub fn uses_envelope(&self) -> bool {
        self.solver.uses_envelope()
    }

    /// The sizes of the step's factorization.
    pub fn step_statistics(&self) -> crate::qp::FactorStatistics {
        self.solver.statistics()
    }

    /// Number of spline coefficients (including the fixed first node's values).
    pub fn coefficients(&self) -> usize {
        self.unknown.len()
    }

    /// The step's unknown that moves spline coefficient `coefficient` (None: fixed by the gauge).
    pub fn unknown(&self, coefficient: usize) -> Option<usize> {
        self.unknown.get(coefficient).copied().flatten()
    }

    /// The quadratic models of C and J in the step δ at coefficients `w`; `o0[i]` is the initial
    /// map's body velocity along ∂_i.
    pub fn models(&self, w: &[f64], o0: &[Vec<f64>]) -> Models {
        if self.algebra == Algebra::Se3 {
            return self.models_se3_range(w, o0, 0..self.element_start.len() - 1);
        }
        match (self.shape_dim, self.dim) {
            (1, 1) => self.models_of::<1, 1, 6>(w, o0),
            (1, 2) => self.models_of::<1, 2, 6>(w, o0),
            (1, _) => self.models_of::<1, 3, 6>(w, o0),
            (2, 1) => self.models_of::<2, 1, 36>(w, o0),
            (2, 2) => self.models_of::<2, 2, 36>(w, o0),
            (2, _) => self.models_of::<2, 3, 36>(w, o0),
            (_, 1) => self.models_of::<3, 1, 216>(w, o0),
            (_, 2) => self.models_of::<3, 2, 216>(w, o0),
            _ => self.models_of::<3, 3, 216>(w, o0),
        }
    }

    /// [`Self::models`] on up to `threads` threads (SE(3): the elements split in contiguous
    /// ranges, each range's sums formed apart and added; the same models up to the order of the
    /// additions). Where one candidate runs alone, its steps use the cores the others would.
    pub fn models_on(&self, w: &[f64], o0: &[Vec<f64>], threads: usize) -> Models {
        let elements = self.element_start.len() - 1;
        if threads <= 1 || self.algebra != Algebra::Se3 || elements < 2 * threads {
            return self.models(w, o0);
        }
        let chunk = elements.div_ceil(threads);
        std::thread::scope(|scope| {
            let parts: Vec<_> = (0..threads)
                .map(|t| {
                    let range = (t * chunk).min(elements)..((t + 1) * chunk).min(elements);
                    scope.spawn(move || self.models_se3_range(w, o0, range))
                })
                .collect();
            let mut sum: Option<Models> = None;
            for part in parts {
                let m = part.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
                match &mut sum {
                    None => sum = Some(m),
                    Some(acc) => {
                        for (x, y) in
                            acc.d.iter_mut().zip(&m.d).chain(acc.a.iter_mut().zip(&m.a)).chain(acc.e.iter_mut().zip(&m.e)).chain(acc.b.iter_mut().zip(&m.b))
                        {
                            *x += y;
                        }
                    }
                }
            }
            sum.unwrap_or_else(|| self.models(w, o0))
        })
    }

    /// The SE(3) models' sums over the elements in `range`.
    fn models_se3_range(&self, w: &[f64], o0: &[Vec<f64>], range: std::ops::Range<usize>) -> Models {
        match self.shape_dim {
            1 => self.models_se3::<1, 6>(w, o0, range),
            _ => self.models_se3::<2, 36>(w, o0, range),
        }
    }

    /// The element's coefficients, local function i's at wl[i * G..(i + 1) * G].
    fn gather<const G: usize>(&self, e: usize, w: &[f64], wl: &mut [f64]) {
        for (i, &dof) in self.dofs[e * self.local..(e + 1) * self.local].iter().enumerate() {
            wl[i * G..(i + 1) * G].copy_from_slice(&w[dof * G..(dof + 1) * G]);
        }
    }

    /// ζ and ∂_r ζ (dz[r], r < D) at a point from its basis numbers `f` and the element's coefficients.
    fn spline_at<const D: usize, const G: usize, const L: usize, const N: usize>(f: &[f64], wl: &[f64]) -> ([f64; N], [[f64; N]; 3]) {
        let (mut z, mut dz) = ([0.0; N], [[0.0; N]; 3]);
        for i in 0..L {
            let c = &wl[i * G..(i + 1) * G];
            let v = f[i];
            for k in 0..G {
                z[k] += v * c[k];
            }
            for (r, dzr) in dz.iter_mut().enumerate().take(D) {
                let p = f[(1 + r) * L + i];
                for k in 0..G {
                    dzr[k] += p * c[k];
                }
            }
        }
        (z, dz)
    }

    /// [`Self::models`] for d = `D`, dim G = `G`, `L` = 6^D local functions. Per point, with
    /// B_r = ∂Ω_r/∂(local coefficients) (G × l, l = L·G): the Hessians Σ_r B_rᵀ Σ_s 2 W_rs K_gg B_s
    /// and Σ_r B_rᵀ Σ_s 2 W_rs 𝕀 B_s, the gradients Σ_r B_rᵀ Σ_s 2 W_rs (K_g,s + K_gg Ω_s) and
    /// Σ_r B_rᵀ Σ_s 2 W_rs 𝕀 (Ω_s + 𝔸_s) (Gauss–Newton). B, K B, 𝕀 B are stored by rows (G rows of
    /// l per direction) so that the Hessians' inner loops run along contiguous rows.
    fn models_of<const D: usize, const G: usize, const L: usize>(&self, w: &[f64], o0: &[Vec<f64>]) -> Models {
        let l = L * G;
        let p = self.solver.pattern();
        let mut out = Models { d: vec![0.0; p.nnz()], e: vec![0.0; p.n()], a: vec![0.0; p.nnz()], b: vec![0.0; p.n()] };
        // Element Hessians (upper triangles; entries are zeroed as they are scattered) and gradients.
        // One scratch allocation: the element's Hessians and gradients, then rows (r, a) of B_r,
        // of Σ_s 2 W_rs K_gg B_s and of Σ_s 2 W_rs 𝕀 B_s, then the element's coefficients.
        let rows = D * G * l;
        let mut scratch = vec![0.0; 2 * l * l + 2 * l + 3 * rows + l];
        let (hc, rest) = scratch.split_at_mut(l * l);
        let (hj, rest) = rest.split_at_mut(l * l);
        let (gc, rest) = rest.split_at_mut(l);
        let (gj, rest) = rest.split_at_mut(l);
        let (bl, rest) = rest.split_at_mut(rows);
        let (kb, rest) = rest.split_at_mut(rows);
        let (ib, wl) = rest.split_at_mut(rows);
        let se2 = self.algebra == Algebra::Se2;
        let stride = (1 + D) * L;
        let mut o = [[0.0; 3]; 3];
        for (r, or) in o0.iter().enumerate().take(D) {
            for (k, x) in or.iter().enumerate().take(G) {
                o[r][k] = *x;
            }
        }
        for e in 0..self.element_start.len() - 1 {
            self.gather::<G>(e, w, wl);
            for qi in self.element_start[e]..self.element_start[e + 1] {
                let pt = &self.points[qi];
                let f = &self.basis[qi * stride..(qi + 1) * stride];
                let (z, dz) = Self::spline_at::<D, G, L, 3>(f, wl);
                let frame = se2.then(|| super::Se2At::new(z[2]));
                let mut om = [[0.0; 3]; 3];
                for r in 0..D {
                    let (jz, jdz) = match &frame {
                        Some(fr) => {
                            let (o_r, jz, jdz) = fr.omega_jacobian([z[0], z[1]], dz[r], o[r][2]);
                            om[r] = o_r;
                            (jz, jdz)
                        }
                        None => {
                            let mut jdz = [[0.0; 3]; 3];
                            for k in 0..G {
                                om[r][k] = dz[r][k] + o[r][k];
                                jdz[k][k] = 1.0;
                            }
                            ([[0.0; 3]; 3], jdz)
                        }
                    };
                    let (value, partial) = (&f[..L], &f[(1 + r) * L..(2 + r) * L]);
                    for a in 0..G {
                        let row = &mut bl[(r * G + a) * l..(r * G + a + 1) * l];
                        for i in 0..L {
                            for k in 0..G {
                                row[i * G + k] = jz[a][k] * value[i] + jdz[a][k] * partial[i];
                            }
                        }
                    }
                }
                // Rows of Σ_s 2 W_rs K_gg B_s and Σ_s 2 W_rs 𝕀 B_s (the first term assigned); residuals rc_r, rj_r.
                let (mut rc, mut rj) = ([[0.0; 3]; 3], [[0.0; 3]; 3]);
                for r in 0..D {
                    for a in 0..G {
                        let (kr, ir) = (&mut kb[(r * G + a) * l..(r * G + a + 1) * l], &mut ib[(r * G + a) * l..(r * G + a + 1) * l]);
                        for s in 0..D {
                            let c = pt.w2[r][s];
                            let (mut kc, mut ic) = (pt.kgs[s][a], 0.0);
                            for b in 0..G {
                                kc += pt.kgg[a][b] * om[s][b];
                                ic += pt.li[a][b] * (om[s][b] + pt.conn[s][b]);
                                let (kv, iv) = (c * pt.kgg[a][b], c * pt.li[a][b]);
                                let src = &bl[(s * G + b) * l..(s * G + b + 1) * l];
                                if s == 0 && b == 0 {
                                    for ((x, y), v) in kr.iter_mut().zip(ir.iter_mut()).zip(src) {
                                        *x = kv * v;
                                        *y = iv * v;
                                    }
                                } else {
                                    for ((x, y), v) in kr.iter_mut().zip(ir.iter_mut()).zip(src) {
                                        *x += kv * v;
                                        *y += iv * v;
                                    }
                                }
                            }
                            rc[r][a] += c * kc;
                            rj[r][a] += c * ic;
                        }
                    }
                }
                for r in 0..D {
                    for a in 0..G {
                        let (brow, c, j) = (row(bl, r * G + a, l), rc[r][a], rj[r][a]);
                        for ((x, y), v) in gc.iter_mut().zip(gj.iter_mut()).zip(brow) {
                            *x += v * c;
                            *y += v * j;
                        }
                    }
                    // Upper triangle, row u: H_uv += Σ_a B_r[a][u] (K B)_r[a][v], v ≥ u.
                    for u in 0..l {
                        let bu: [f64; G] = std::array::from_fn(|a| bl[(r * G + a) * l + u]);
                        row_update::<G>(&mut hc[u * l + u..(u + 1) * l], &mut hj[u * l + u..(u + 1) * l], &bu, row(kb, r, G * l), row(ib, r, G * l), u, l);
                    }
                }
            }
            for &(loc, gi) in &self.gradient_scatter[self.gradient_start[e]..self.gradient_start[e + 1]] {
                out.e[gi] += gc[loc];
                out.b[gi] += gj[loc];
                gc[loc] = 0.0;
                gj[loc] = 0.0;
            }
            let entries = &self.hessian_scatter[self.hessian_start[e]..self.hessian_start[e + 1]];
            for &(loc, pos) in entries {
                out.d[pos] += hc[loc];
                out.a[pos] += hj[loc];
            }
            // Zero what this element wrote (the lower triangle is never written).
            for &(loc, _) in entries {
                hc[loc] = 0.0;
                hj[loc] = 0.0;
            }
            for &loc in &self.unread[self.unread_start[e]..self.unread_start[e + 1]] {
                if loc < l * l {
                    hc[loc] = 0.0;
                    hj[loc] = 0.0;
                } else {
                    gc[loc - l * l] = 0.0;
                    gj[loc - l * l] = 0.0;
                }
            }
        }
        out
    }

    /// [`Self::models`] for SE(3) (G = 6) at d = `D`, `L` = 6^D local functions. B_r =
    /// ∂Ω_r/∂(local coefficients) = Σ_α φ_αᵀ ⊗ C^r_α over the local functions' values and partials
    /// φ_0 = φ, φ_{1+t} = ∂_t φ, with C^r_0 = ∂Ω_r/∂ζ and C^r_{1+r} = ∂Ω_r/∂ζ′ = dexp_{−ζ} (else
    /// 0), so the Gauss–Newton Hessian Σ_rs B_rᵀ M_rs B_s (M_rs = 2 W_rs K_gg, or 2 W_rs 𝕀) is
    /// Σ_αβ φ_α φ_βᵀ ⊗ N_αβ with 6 × 6 blocks N_αβ = Σ_rs C^r_αᵀ M_rs C^s_β per point. Over an
    /// element's points the sum is one matrix product: H[i, (j, f, k, m)] = Σ_{(α, q)} φ_α^q[i] ·
    /// Z[(α, q), (j, f, k, m)] with Z = Σ_β N^f_αβ[k][m] φ_β^q[j] (f: C or J), taken in row blocks
    /// of i against the columns j ≥ the block's first (the upper block triangle), by faer's matmul.
    fn models_se3<const D: usize, const L: usize>(&self, w: &[f64], o0: &[Vec<f64>], range: std::ops::Range<usize>) -> Models {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            return unsafe { self.models_se3_avx2::<D, L>(w, o0, range) };
        }
        self.models_se3_body::<D, L>(w, o0, range)
    }

    /// [`Self::models_se3`] compiled for AVX2 (the per-point loops vectorize 4 wide; Rust does not
    /// contract floating-point operations, so the results are the same bit for bit).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn models_se3_avx2<const D: usize, const L: usize>(&self, w: &[f64], o0: &[Vec<f64>], range: std::ops::Range<usize>) -> Models {
        self.models_se3_body::<D, L>(w, o0, range)
    }

    /// [`Self::models_se3`]'s body, inlined into each instruction-set variant.
    #[inline(always)]
    fn models_se3_body<const D: usize, const L: usize>(&self, w: &[f64], o0: &[Vec<f64>], range: std::ops::Range<usize>) -> Models {
        const G: usize = 6;
        const GG: usize = G * G;
        let l = L * G;
        let p = self.solver.pattern();
        let mut out = Models { d: vec![0.0; p.nnz()], e: vec![0.0; p.n()], a: vec![0.0; p.nnz()], b: vec![0.0; p.n()] };
        let o: Vec<[f64; 6]> = (0..D).map(|r| std::array::from_fn(|k| o0.get(r).and_then(|x| x.get(k)).copied().unwrap_or(0.0))).collect();
        let most = self.element_start.windows(2).map(|x| x[1] - x[0]).max().unwrap_or(0).min(SE3_POINT_CHUNK);
        let ncol = L * 2 * GG;
        // Φ (column-major, (1 + D)·Q × L), Z (row-major, (1 + D)·Q × ncol), H (row-major, L × ncol).
        let mut phi = vec![0.0; (1 + D) * most * L];
        let mut z = vec![0.0; (1 + D) * most * ncol];
        let mut h = vec![0.0; L * ncol];
        let (mut g, mut wl) = (vec![0.0; 2 * l], vec![0.0; l]);
        let stride = (1 + D) * L;
        for e in range {
            self.gather::<G>(e, w, &mut wl);
            let (e0, e1) = (self.element_start[e], self.element_start[e + 1]);
            g.fill(0.0);
            // The element's points in chunks of at most SE3_POINT_CHUNK (Z and Φ stay in cache
            // where an element holds many points: the error estimate's coarse meshes re-use the
            // fine points), H accumulated over them.
            let mut q0 = e0;
            while q0 < e1 {
                let q1 = (q0 + SE3_POINT_CHUNK).min(e1);
                let nq = q1 - q0;
                let np = (1 + D) * nq;
                let accum = if q0 == e0 { Accum::Replace } else { Accum::Add };
                for qi in q0..q1 {
                    let (pt, f) = (&self.points6[qi], &self.basis[qi * stride..(qi + 1) * stride]);
                    let (zeta, dz) = Self::spline_at::<D, G, L, 6>(f, &wl);
                    let at = Se3At::new(zeta);
                    let jd = &at.dexp;
                    let (mut om, mut jz) = ([[0.0; 6]; 3], [[[0.0; 6]; 6]; 3]);
                    for r in 0..D {
                        (om[r], jz[r]) = at.omega_jacobian(&dz[r], &o[r]);
                    }
                    // Per functional f (C: M = K_gg, ρ_r = Σ_s 2W_rs (K_{g s_s} + K_gg Ω_s); J: M = 𝕀,
                    // ρ_r = Σ_s 2W_rs 𝕀 (Ω_s + 𝔸_s)): S_r = Σ_s 2W_rs ∂Ω_s/∂ζ, and the blocks
                    // N_00 = Σ_r Jz_rᵀ M S_r, N_{0,1+s} = S_sᵀ M Jd = N_{1+s,0}ᵀ, N_{1+r,1+s} = 2W_rs Jdᵀ M Jd.
                    let mut s = [[[0.0; 6]; 6]; 3];
                    for (r, sr) in s.iter_mut().enumerate().take(D) {
                        for (t, jzt) in jz.iter().enumerate().take(D) {
                            let c = pt.w2[r][t];
                            for a in 0..G {
                                for b in 0..G {
                                    sr[a][b] += c * jzt[a][b];
                                }
                            }
                        }
                    }
                    // n[f][α][β]: the 6 × 6 block, rows k, columns m.
                    let mut n = [[[[0.0; GG]; 3]; 3]; 2];
                    for (fi, nf) in n.iter_mut().enumerate() {
                        let m = if fi == 0 { &pt.kgg } else { &pt.li };
                        let mjd = mat6(m, jd);
                        let ms: Vec<[[f64; 6]; 6]> = (0..D).map(|r| mat6(m, &s[r])).collect();
                        for r in 0..D {
                            add_tmat6(&mut nf[0][0], &jz[r], &ms[r], 1.0);
                            let x = tmat6(&s[r], &mjd);
                            for k in 0..G {
                                for mm in 0..G {
                                    nf[0][1 + r][k * G + mm] = x[k][mm];
                                    nf[1 + r][0][mm * G + k] = x[k][mm];
                                }
                            }
                        }
                        let jmj = tmat6(jd, &mjd);
                        for r in 0..D {
                            for t in 0..D {
                                let c = pt.w2[r][t];
                                for k in 0..G {
                                    for mm in 0..G {
                                        nf[1 + r][1 + t][k * G + mm] = c * jmj[k][mm];
                                    }
                                }
                            }
                        }
                        // Gradient: γ_0 = Σ_r Jz_rᵀ ρ_r, γ_{1+r} = Jdᵀ ρ_r; g[(i, k)] += Σ_α φ_α[i] γ_α[k].
                        let mut rho = [[0.0; 6]; 3];
                        for (r, rr) in rho.iter_mut().enumerate().take(D) {
                            for t in 0..D {
                                let c = pt.w2[r][t];
                                for a in 0..G {
                                    let mut x = if fi == 0 { pt.kgs[t][a] } else { 0.0 };
                                    for b in 0..G {
                                        x += m[a][b] * (om[t][b] + if fi == 0 { 0.0 } else { pt.conn[t][b] });
                                    }
                                    rr[a] += c * x;
                                }
                            }
                        }
                        let mut gamma = [[0.0; 6]; 4];
                        for r in 0..D {
                            for k in 0..G {
                                for a in 0..G {
                                    gamma[0][k] += jz[r][a][k] * rho[r][a];
                                    gamma[1 + r][k] += jd[a][k] * rho[r][a];
                                }
                            }
                        }
                        let gf = &mut g[fi * l..(fi + 1) * l];
                        for i in 0..L {
                            for (alpha, ga) in gamma.iter().enumerate().take(1 + D) {
                                let v = f[alpha * L + i];
                                for k in 0..G {
                                    gf[i * G + k] += v * ga[k];
                                }
                            }
                        }
                    }
                    // Rows (α, q) of Z and of Φ.
                    let ql = qi - q0;
                    for alpha in 0..=D {
                        let row = alpha * nq + ql;
                        let zr = &mut z[row * ncol..(row + 1) * ncol];
                        for (j, dst) in zr.chunks_exact_mut(2 * GG).enumerate() {
                            let fj: [f64; 3] = std::array::from_fn(|beta| if beta <= D { f[beta * L + j] } else { 0.0 });
                            for (nf, d) in n.iter().zip(dst.chunks_exact_mut(GG)) {
                                combine::<D>(d.try_into().expect("a 6 × 6 block"), &nf[alpha], &fj);
                            }
                        }
                        for i in 0..L {
                            phi[i * np + row] = f[alpha * L + i];
                        }
                    }
                }
                // H's upper block triangle by row blocks of i.
                let chunk = L.div_ceil(6).max(1);
                let mut i0 = 0;
                while i0 < L {
                    let i1 = (i0 + chunk).min(L);
                    let n0 = i0 * 2 * GG;
                    let rows = ncol - n0;
                    let dst = MatMut::from_column_major_slice_with_stride_mut(&mut h[i0 * ncol + n0..], rows, i1 - i0, ncol);
                    let lhs = MatRef::from_column_major_slice_with_stride(&z[n0..], rows, np, ncol);
                    let rhs = MatRef::from_column_major_slice_with_stride(&phi[i0 * np..], np, i1 - i0, np);
                    matmul(dst, accum, lhs, rhs, 1.0, Par::Seq);
                    i0 = i1;
                }
                q0 = q1;
            }
            for &(loc, gi) in &self.gradient_scatter[self.gradient_start[e]..self.gradient_start[e + 1]] {
                out.e[gi] += g[loc];
                out.b[gi] += g[l + loc];
            }
            for &(loc, pos) in &self.hessian_scatter[self.hessian_start[e]..self.hessian_start[e + 1]] {
                out.d[pos] += h[loc];
                out.a[pos] += h[loc + GG];
            }
        }
        out
    }

    /// One step: δ on the reduced unknowns.
    pub fn step(&self, models: &Models) -> Result<StepSolution> {
        self.solver.solve(&models.d, &models.e, &models.a, &models.b)
    }

    /// [`Self::step`] with its factorization on up to `threads` threads.
    pub fn step_on(&self, models: &Models, threads: usize) -> Result<StepSolution> {
        self.solver.solve_on(&models.d, &models.e, &models.a, &models.b, threads)
    }

    /// Apply a reduced step to the coefficients; returns the largest change.
    pub fn apply(&self, w: &mut [f64], delta: &[f64]) -> f64 {
        let mut smax: f64 = 0.0;
        for (wg, u) in w.iter_mut().zip(&self.unknown) {
            if let Some(i) = u {
                *wg += delta[*i];
                smax = smax.max(delta[*i].abs());
            }
        }
        smax
    }

    /// True (nonlinear) C and J of the group-valued section.
    pub fn functionals(&self, w: &[f64], o0: &[Vec<f64>]) -> (f64, f64) {
        if self.algebra == Algebra::Se3 {
            return match self.shape_dim {
                1 => self.functionals_of::<1, 6, 6, 6>(&self.points6, w, o0),
                _ => self.functionals_of::<2, 6, 36, 6>(&self.points6, w, o0),
            };
        }
        let p = &self.points;
        match (self.shape_dim, self.dim) {
            (1, 1) => self.functionals_of::<1, 1, 6, 3>(p, w, o0),
            (1, 2) => self.functionals_of::<1, 2, 6, 3>(p, w, o0),
            (1, _) => self.functionals_of::<1, 3, 6, 3>(p, w, o0),
            (2, 1) => self.functionals_of::<2, 1, 36, 3>(p, w, o0),
            (2, 2) => self.functionals_of::<2, 2, 36, 3>(p, w, o0),
            (2, _) => self.functionals_of::<2, 3, 36, 3>(p, w, o0),
            (_, 1) => self.functionals_of::<3, 1, 216, 3>(p, w, o0),
            (_, 2) => self.functionals_of::<3, 2, 216, 3>(p, w, o0),
            _ => self.functionals_of::<3, 3, 216, 3>(p, w, o0),
        }
    }

    /// [`Self::functionals`] for d = `D`, dim G = `G`, `L` = 6^D local functions, the points'
    /// geometry in blocks of `N` ≥ G.
    fn functionals_of<const D: usize, const G: usize, const L: usize, const N: usize>(&self, points: &[Point<N>], w: &[f64], o0: &[Vec<f64>]) -> (f64, f64) {
        let stride = (1 + D) * L;
        let mut wl = vec![0.0; L * G];
        // SE(2)'s closed form takes the initial map's rotation rate; any other Ω0 the group's.
        let winding_only = o0.iter().all(|o| o.iter().take(2).all(|x| *x == 0.0));
        let o6: Vec<[f64; 6]> = o0.iter().map(|o| std::array::from_fn(|k| o.get(k).copied().unwrap_or(0.0))).collect();
        let (mut c, mut j) = (0.0, 0.0);
        for e in 0..self.element_start.len() - 1 {
            self.gather::<G>(e, w, &mut wl);
            for qi in self.element_start[e]..self.element_start[e + 1] {
                let (pt, f) = (&points[qi], &self.basis[qi * stride..(qi + 1) * stride]);
                let (z, dz) = Self::spline_at::<D, G, L, N>(f, &wl);
                let mut om = [[0.0; N]; 3];
                for r in 0..D {
                    match self.algebra {
                        Algebra::Se2 if winding_only => {
                            om[r][..3].copy_from_slice(&crate::lie::Se2.winding_section_velocity([z[0], z[1], z[2]], [dz[r][0], dz[r][1], dz[r][2]], o0[r][2]))
                        }
                        Algebra::Se3 => {
                            om[r][..6].copy_from_slice(&se3_section_velocity(&std::array::from_fn(|k| z[k]), &std::array::from_fn(|k| dz[r][k]), &o6[r]))
                        }
                        _ => om[r][..G].copy_from_slice(&self.algebra.section_velocity(&z[..G], &dz[r][..G], &o0[r])),
                    }
                }
                let (qc, qj) = point_functionals::<D, G, N>(pt, &om);
                c += qc;
                j += qj;
            }
        }
        (c, j)
    }

    /// The volume ∫ √det 𝔾 ds of the shape space (quadrature).
    pub fn shape_volume(&self) -> f64 {
        self.quads.iter().map(|q| q.volume_weight).sum()
    }
}

/// Row u of the upper triangles: hc[v] += Σ_a bu[a] kb[a][v], hj[v] += Σ_a bu[a] ib[a][v] for
/// v in u..l, where `kb`, `ib` hold G rows of length l (G ≤ 3). The rows are separate slices of
/// one length (no aliasing, no bounds checks) so that the loop vectorizes.
#[inline(always)]
fn row_update<const G: usize>(hc: &mut [f64], hj: &mut [f64], bu: &[f64; G], kb: &[f64], ib: &[f64], u: usize, l: usize) {
    let n = l - u;
    let (hc, hj) = (&mut hc[..n], &mut hj[..n]);
    // Rows beyond G repeat row 0 (their terms are skipped at compile time).
    let (k0, i0) = (&kb[u..l], &ib[u..l]);
    let (k1, i1) = if G > 1 { (&kb[l + u..2 * l], &ib[l + u..2 * l]) } else { (k0, i0) };
    let (k2, i2) = if G > 2 { (&kb[2 * l + u..3 * l], &ib[2 * l + u..3 * l]) } else { (k0, i0) };
    let (k0, k1, k2, i0, i1, i2) = (&k0[..n], &k1[..n], &k2[..n], &i0[..n], &i1[..n], &i2[..n]);
    let b = |a: usize| if a < G { bu[a] } else { 0.0 };
    let (b0, b1, b2) = (b(0), b(1), b(2));
    for v in 0..n {
        let (mut sc, mut sj) = (b0 * k0[v], b0 * i0[v]);
        if G > 1 {
            sc += b1 * k1[v];
            sj += b1 * i1[v];
        }
        if G > 2 {
            sc += b2 * k2[v];
            sj += b2 * i2[v];
        }
        hc[v] += sc;
        hj[v] += sj;
    }
}

/// d = Σ_{β ≤ D} f[β] n[β] over 6 × 6 blocks (a function of its own, so that its arguments do
/// not alias and the loop vectorizes).
#[inline(always)]
fn combine<const D: usize>(d: &mut [f64; 36], n: &[[f64; 36]; 3], f: &[f64; 3]) {
    let (n0, n1, n2) = (&n[0], &n[1], &n[2]);
    let (f0, f1, f2) = (f[0], f[1], f[2]);
    let mut out = [0.0; 36];
    if D == 1 {
        for ((o, a), b) in out.iter_mut().zip(n0).zip(n1) {
            *o = f0 * a + f1 * b;
        }
    } else {
        for (((o, a), b), c) in out.iter_mut().zip(n0).zip(n1).zip(n2) {
            *o = f0 * a + f1 * b + f2 * c;
        }
    }
    *d = out;
}

/// A B of 6 × 6 matrices (rows first).
fn mat6(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
    let mut c = [[0.0; 6]; 6];
    for i in 0..6 {
        for k in 0..6 {
            let x = a[i][k];
            for j in 0..6 {
                c[i][j] += x * b[k][j];
            }
        }
    }
    c
}

/// Aᵀ B of 6 × 6 matrices.
fn tmat6(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> [[f64; 6]; 6] {
    let mut c = [[0.0; 6]; 6];
    for k in 0..6 {
        for i in 0..6 {
            let x = a[k][i];
            for j in 0..6 {
                c[i][j] += x * b[k][j];
            }
        }
    }
    c
}

/// acc += s · Aᵀ B, acc a row-major 6 × 6 block.
fn add_tmat6(acc: &mut [f64; 36], a: &[[f64; 6]; 6], b: &[[f64; 6]; 6], s: f64) {
    let c = tmat6(a, b);
    for i in 0..6 {
        for j in 0..6 {
            acc[i * 6 + j] += s * c[i][j];
        }
    }
}

/// Row `k` (of length `l`) of a row-major matrix.
fn row(m: &[f64], k: usize, l: usize) -> &[f64] {
    &m[k * l..(k + 1) * l]
}

/// The point's weighted terms Σ_ij W_ij [e_i; Ω_i]ᵀ K [e_j; Ω_j] and Σ_ij W_ij (Ω_i + 𝔸_i)ᵀ 𝕀 (Ω_j + 𝔸_j).
fn point_functionals<const D: usize, const G: usize, const N: usize>(p: &Point<N>, om: &[[f64; N]; 3]) -> (f64, f64) {
    let (mut c, mut j) = (0.0, 0.0);
    for i in 0..D {
        for jj in 0..D {
            // [e_i; Ω_i]ᵀ K [e_jj; Ω_jj] = K_{s_i s_jj} + Ω_iᵀ K_{g s_jj} + K_{s_i g} Ω_jj + Ω_iᵀ K_gg Ω_jj.
            let mut ci = p.kss[i][jj];
            let mut ji = 0.0;
            for a in 0..G {
                ci += om[i][a] * p.kgs[jj][a] + p.ksg[i][a] * om[jj][a];
                for b in 0..G {
                    ci += om[i][a] * p.kgg[a][b] * om[jj][b];
                    ji += (om[i][a] + p.conn[i][a]) * p.li[a][b] * (om[jj][b] + p.conn[jj][b]);
                }
            }
            // w2 holds 2 W.
            c += 0.5 * p.w2[i][jj] * ci;
            j += 0.5 * p.w2[i][jj] * ji;
        }
    }
    (c, j)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bundle::ShapeDomain;
    use crate::fem::{ShapeSpace, TensorMesh};

    /// Random geometry at the Gauss points of `mesh`: 𝔾 = LLᵀ + I, K = PᵀP (P: 2 × (d + dim G)),
    /// 𝕀 = MMᵀ + I, 𝔸 arbitrary.
    fn synthetic(mesh: &TensorMesh, dim: usize, seed: u64) -> Vec<ShapeQuadPoint> {
        let d = mesh.shape_dim();
        let mut state = seed;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        mesh.quadrature(6)
            .iter()
            .map(|q| {
                let mut rand = |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| next());
                let (l, p, m, a) = (rand(d, d), rand(2, d + dim), rand(dim, dim), rand(dim, d));
                let g = &l * l.transpose() + DMatrix::identity(d, d);
                ShapeQuadPoint::new(mesh, q, &g, p.transpose() * &p, &m * m.transpose() + DMatrix::identity(dim, dim), a).unwrap()
            })
            .collect()
    }

    /// SE(3)'s models (Kronecker blocks, one matrix product per element, block-order scatter)
    /// against the plain dense Gauss–Newton assembly Σ_q Σ_rs B_rᵀ 2W_rs M B_s and Σ_r B_rᵀ ρ_r,
    /// with B_r = ∂Ω_r/∂(coefficients) built from [`Se3At`] (whose Jacobians are checked against
    /// duals in transcription.rs), on 1-D and 2-D meshes with a winding ω0 in each direction.
    #[test]
    fn se3_models_match_the_dense_assembly() {
        use crate::transcription::Se3At;
        let interval = ShapeDomain::Interval { lower: -0.5, upper: 1.0 };
        for (factors, elements) in [(vec![ShapeDomain::Circle], vec![3]), (vec![ShapeDomain::Circle, interval], vec![3, 2])] {
            let mesh = TensorMesh::new(&ShapeSpace::new(factors).unwrap(), &elements).unwrap();
            let (d, dim) = (mesh.shape_dim(), 6);
            let quads = synthetic(&mesh, dim, 11);
            let tr = ShapeTranscription::new(Algebra::Se3, &mesh, &quads, 1e-7).unwrap();
            let nc = tr.coefficients();
            let w: Vec<f64> = (0..nc).map(|i| if i < dim { 0.0 } else { 0.4 * (((i * 7919) % 23) as f64 / 11.0 - 1.0) }).collect();
            let o0: Vec<Vec<f64>> =
                (0..d).map(|r| (0..dim).map(|k| if k == 3 + (r + 1) % 3 { 1.0 - 2.0 * r as f64 } else { 0.1 * k as f64 * r as f64 }).collect()).collect();
            let models = tr.models(&w, &o0);
            let (mut hd, mut ha) = (DMatrix::<f64>::zeros(nc, nc), DMatrix::<f64>::zeros(nc, nc));
            let (mut ge, mut gb) = (vec![0.0; nc], vec![0.0; nc]);
            for q in &quads {
                let b = &q.basis;
                let n = b.len();
                let mut zeta = [0.0; 6];
                let mut dz = vec![[0.0; 6]; d];
                for (i, &dof) in b.dofs.iter().enumerate() {
                    for k in 0..6 {
                        zeta[k] += b.value[i] * w[dof * 6 + k];
                        for (r, dzr) in dz.iter_mut().enumerate() {
                            dzr[k] += b.deriv[r * n + i] * w[dof * 6 + k];
                        }
                    }
                }
                let at = Se3At::new(zeta);
                let mut bm = Vec::new();
                let mut om = Vec::new();
                for r in 0..d {
                    let o: [f64; 6] = std::array::from_fn(|k| o0[r][k]);
                    let (omr, jz) = at.omega_jacobian(&dz[r], &o);
                    let mut br = DMatrix::<f64>::zeros(6, nc);
                    for (i, &dof) in b.dofs.iter().enumerate() {
                        for a in 0..6 {
                            for k in 0..6 {
                                br[(a, dof * 6 + k)] += jz[a][k] * b.value[i] + at.dexp[a][k] * b.deriv[r * n + i];
                            }
                        }
                    }
                    bm.push(br);
                    om.push(nalgebra::DVector::from_column_slice(&omr));
                }
                let kgg = q.k.view((d, d), (6, 6)).into_owned();
                for r in 0..d {
                    let (mut rc, mut rj) = (nalgebra::DVector::<f64>::zeros(6), nalgebra::DVector::<f64>::zeros(6));
                    for s in 0..d {
                        let c = 2.0 * q.weight[(r, s)];
                        hd += bm[r].transpose() * &kgg * &bm[s] * c;
                        ha += bm[r].transpose() * &q.locked_inertia * &bm[s] * c;
                        rc += (q.k.view((d, s), (6, 1)).into_owned() + &kgg * &om[s]) * c;
                        rj += &q.locked_inertia * (&om[s] + q.cost_connection.column(s)) * c;
                    }
                    let (gc, gj) = (bm[r].transpose() * rc, bm[r].transpose() * rj);
                    for c in 0..nc {
                        ge[c] += gc[c];
                        gb[c] += gj[c];
                    }
                }
            }
            let scale = hd.amax().max(ha.amax());
            let mut worst: f64 = 0.0;
            for c1 in dim..nc {
                let i = tr.unknown(c1).unwrap();
                worst = worst.max((models.e[i] - ge[c1]).abs()).max((models.b[i] - gb[c1]).abs());
                for c2 in dim..nc {
                    let j = tr.unknown(c2).unwrap();
                    match tr.pattern().index(i, j) {
                        Some(k) => worst = worst.max((models.d[k] - hd[(c1, c2)]).abs()).max((models.a[k] - ha[(c1, c2)]).abs()),
                        None => assert!(hd[(c1, c2)] == 0.0 && ha[(c1, c2)] == 0.0, "{elements:?}: entry ({c1}, {c2}) outside the pattern"),
                    }
                }
            }
            assert!(worst <= 1e-12 * scale, "{elements:?}: SE(3) models differ from the dense assembly by {worst:e} (of {scale:e})");
        }
    }

    /// On a circle the first node's free coefficients are numbered last (a banded matrix with a
    /// border, a smaller envelope than coefficient order), and the models and the step do not
    /// depend on the order: the same to round-off, mapped through `apply`.
    #[test]
    fn the_step_is_invariant_to_the_unknown_order() {
        let interval = ShapeDomain::Interval { lower: -0.5, upper: 1.0 };
        for (factors, elements, reordered) in [
            (vec![ShapeDomain::Circle], vec![6], true),
            (vec![ShapeDomain::Circle], vec![2], false),
            (vec![interval], vec![5], false),
            (vec![interval, ShapeDomain::Circle], vec![2, 6], true),
            (vec![ShapeDomain::Circle, interval], vec![4, 2], false),
        ] {
            let mesh = TensorMesh::new(&ShapeSpace::new(factors).unwrap(), &elements).unwrap();
            for group in [Algebra::Abelian(2), Algebra::Se2, Algebra::Se3] {
                let dim = group.dim();
                let quads = synthetic(&mesh, dim, 5 + elements[0] as u64);
                let banded = ShapeTranscription::new(group, &mesh, &quads, 1e-7).unwrap();
                let natural = ShapeTranscription::with_order(group, &mesh, &quads, 1e-7, false).unwrap();
                let nc = banded.coefficients();
                let moved = (dim..nc).any(|c| banded.unknown(c) != Some(c - dim));
                assert_eq!(moved, reordered, "{elements:?}, {group:?}: reordered");
                if reordered {
                    let size = |t: &ShapeTranscription| envelope_size(&t.unknown, &t.dofs, t.local, dim);
                    assert!(size(&banded) < size(&natural), "{elements:?}: envelope {} vs {}", size(&banded), size(&natural));
                }
                let o0: Vec<Vec<f64>> = (0..mesh.shape_dim()).map(|r| (0..dim).map(|k| if k + 1 == dim { r as f64 - 1.0 } else { 0.0 }).collect()).collect();
                let w: Vec<f64> = (0..nc).map(|i| if i < dim { 0.0 } else { 0.05 * ((i * 7 % 11) as f64 - 5.0) }).collect();
                let (mb, mn) = (banded.models(&w, &o0), natural.models(&w, &o0));
                let (sb, sn) = (banded.step(&mb).unwrap().delta, natural.step(&mn).unwrap().delta);
                let scale = sn.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let (mut model, mut step) = (0.0f64, 0.0f64);
                for c in dim..nc {
                    let (i, j) = (banded.unknown(c).unwrap(), natural.unknown(c).unwrap());
                    model = model.max((mb.e[i] - mn.e[j]).abs()).max((mb.b[i] - mn.b[j]).abs());
                    for c2 in dim..nc {
                        let (i2, j2) = (banded.unknown(c2).unwrap(), natural.unknown(c2).unwrap());
                        match (banded.pattern().index(i, i2), natural.pattern().index(j, j2)) {
                            (Some(x), Some(y)) => model = model.max((mb.d[x] - mn.d[y]).abs()).max((mb.a[x] - mn.a[y]).abs()),
                            (None, None) => {}
                            other => panic!("{elements:?}: patterns differ at ({c}, {c2}): {other:?}"),
                        }
                    }
                    step = step.max((sb[i] - sn[j]).abs());
                }
                // Models: sums in the same order, to round-off. Step: a solve regularized at
                // τ = 1e-7, whose round-off grows like 1e-16/τ (1e-9 relative; 1e-6 allowed).
                let mscale = mn.d.iter().chain(&mn.a).chain(&mn.e).chain(&mn.b).fold(0.0f64, |m, x| m.max(x.abs()));
                assert!(model <= 1e-13 * mscale, "{elements:?}, {group:?}: models differ by {model:e} of {mscale:e}");
                assert!(step <= 1e-6 * scale, "{elements:?}, {group:?}: steps differ by {step:e} of {scale:e}");
                // apply moves the same coefficients by the same amounts.
                let (mut wb, mut wn) = (w.clone(), w.clone());
                banded.apply(&mut wb, &sb);
                natural.apply(&mut wn, &sn);
                assert!(wb.iter().zip(&wn).all(|(x, y)| (x - y).abs() <= 1e-6 * scale));
            }
        }
    }
}
