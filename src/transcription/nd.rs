//! The transcription over a shape space of dimension d = 1..3 (a tensor-product [`Basis`]): each
//! quadrature point carries d shape directions, the section's body velocity Ω_i = φ⁻¹ ∂_i φ along
//! each shape coordinate, and the trace of the pulled-back forms taken with the horizontal shape
//! metric 𝔾 (d × d), so that
//!
//!   C = Σ_q c_q √det 𝔾 · 𝔾^{ij} [e_i; Ω_i]ᵀ K [e_j; Ω_j],
//!   J = Σ_q c_q √det 𝔾 · 𝔾^{ij} (Ω_i + 𝔸_i)ᵀ 𝕀 (Ω_j + 𝔸_j),
//!
//! with K over the trivialized coordinates (d shape directions, then the Lie algebra) and 𝔸_i the
//! connection along ∂_i. At d = 1 this is [`super::Transcription`]'s C and J (c_q / √G weights).
//! Parametrization and gauge as there: φ = φ0 · exp(ζ), ζ with `dim G` coefficients per scalar dof,
//! the first node's values fixed; φ0 has the constant body velocity `o0[i]` along ∂_i.

use super::{Models, QuadPoint, omega_jacobian, scatter_element};
use crate::error::{Error, Result};
use crate::fem::{Basis, LocalBasis, MAX_SHAPE_DIM, QuadraturePoint};
use crate::lie::Group;
use crate::qp::{StepSolution, StepSolver, SymmetricPattern};
use nalgebra::DMatrix;

/// Largest Lie algebra handled by the element kernels.
const MAX_DIM: usize = 3;

/// Geometry and basis at one quadrature point of a d-dimensional shape space.
#[derive(Clone, Debug)]
pub struct ShapeQuadPoint {
    pub s: Vec<f64>,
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

/// The transcription of one mesh of a d-dimensional shape space and one reference trivialization.
pub struct ShapeTranscription<'q> {
    group: Group,
    quads: &'q [ShapeQuadPoint],
    /// dim G.
    dim: usize,
    /// d.
    shape_dim: usize,
    scalar_dofs: usize,
    /// Local functions per element (6^d).
    local: usize,
    /// Unknowns per element, local index i·dim + k -> reduced global index (None: fixed by the gauge).
    cliques: Vec<Vec<Option<usize>>>,
    /// Per element: value positions of (local i, local j), usize::MAX where not stored.
    scatter: Vec<Vec<usize>>,
    /// Quadrature points per element: quads[element_start[e]..element_start[e + 1]].
    element_start: Vec<usize>,
    solver: StepSolver,
}

impl<'q> ShapeTranscription<'q> {
    /// `quads` in element order (as [`Basis::quadrature`] gives them), `null_tolerance` the τ of the step.
    pub fn new(group: Group, basis: &impl Basis, quads: &'q [ShapeQuadPoint], null_tolerance: f64) -> Result<ShapeTranscription<'q>> {
        let dim = group.dim();
        let shape_dim = basis.shape_dim();
        if quads.iter().any(|q| q.s.len() != shape_dim || q.locked_inertia.nrows() != dim || q.element >= basis.elements()) {
            return Err(Error::Numerical(format!("quadrature points that do not match a {shape_dim}-dimensional mesh and dim G = {dim}")));
        }
        if quads.windows(2).any(|w| w[1].element < w[0].element) {
            return Err(Error::Numerical("quadrature points out of element order".into()));
        }
        let elements = basis.elements();
        let n = basis.scalar_dofs() * dim - dim;
        let mut element_start = vec![0; elements + 1];
        for q in quads {
            element_start[q.element + 1] += 1;
        }
        for e in 0..elements {
            element_start[e + 1] += element_start[e];
        }
        let mut dofs = Vec::new();
        let cliques: Vec<Vec<Option<usize>>> = (0..elements)
            .map(|e| {
                basis.element_dofs_into(e, &mut dofs);
                let mut c = Vec::with_capacity(dofs.len() * dim);
                for &dof in &dofs {
                    for k in 0..dim {
                        let g = dof * dim + k;
                        c.push(if g < dim { None } else { Some(g - dim) });
                    }
                }
                c
            })
            .collect();
        let pattern = SymmetricPattern::from_cliques(n, cliques.iter().map(|c| c.as_slice()));
        let scatter = cliques
            .iter()
            .map(|c| {
                let mut s = Vec::with_capacity(c.len() * c.len());
                for gi in c {
                    for gj in c {
                        s.push(match (gi, gj) {
                            (Some(i), Some(j)) if i <= j => pattern.index(*i, *j).unwrap_or(usize::MAX),
                            _ => usize::MAX,
                        });
                    }
                }
                s
            })
            .collect();
        let solver = StepSolver::new(pattern, null_tolerance)?;
        let (scalar_dofs, local) = (basis.scalar_dofs(), basis.local_dofs());
        Ok(ShapeTranscription { group, quads, dim, shape_dim, scalar_dofs, local, cliques, scatter, element_start, solver })
    }

    /// The sparsity pattern of the step's matrices (of [`Models::d`] and [`Models::a`]).
    pub fn pattern(&self) -> &SymmetricPattern {
        self.solver.pattern()
    }

    /// Number of spline coefficients (including the fixed first node's values).
    pub fn coefficients(&self) -> usize {
        self.scalar_dofs * self.dim
    }

    /// ζ and ∂_r ζ (dz[r][k], r < d) at a quadrature point.
    fn spline_at(&self, q: &ShapeQuadPoint, w: &[f64]) -> ([f64; MAX_DIM], [[f64; MAX_DIM]; MAX_SHAPE_DIM]) {
        let (l, dim) = (q.basis.len(), self.dim);
        let mut z = [0.0; MAX_DIM];
        let mut dz = [[0.0; MAX_DIM]; MAX_SHAPE_DIM];
        for i in 0..l {
            for k in 0..dim {
                let c = w[q.basis.dofs[i] * dim + k];
                z[k] += q.basis.value[i] * c;
                for (r, dzr) in dz[..self.shape_dim].iter_mut().enumerate() {
                    dzr[k] += q.basis.deriv[r * l + i] * c;
                }
            }
        }
        (z, dz)
    }

    /// Ω_r along every shape direction at a quadrature point.
    fn omegas(&self, q: &ShapeQuadPoint, w: &[f64], o0: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let (z, dz) = self.spline_at(q, w);
        dz[..self.shape_dim].iter().zip(o0).map(|(dzr, o)| self.group.omega(&z[..self.dim], &dzr[..self.dim], o)).collect()
    }

    /// The quadratic models of C and J in the step δ at coefficients `w`; `o0[i]` is the initial
    /// map's body velocity along ∂_i.
    pub fn models(&self, w: &[f64], o0: &[Vec<f64>]) -> Models {
        match self.dim {
            1 => self.models_of::<1>(w, o0),
            2 => self.models_of::<2>(w, o0),
            _ => self.models_of::<3>(w, o0),
        }
    }

    /// [`Self::models`] for dim G = `G`: per point, B_i = ∂Ω_i/∂(local coefficients) and
    /// Y_i = Σ_j W_ij B_j; the Hessians 2 Σ_i B_iᵀ K_gg Y_i, 2 Σ_i B_iᵀ 𝕀 Y_i and the gradients
    /// 2 Σ_ij W_ij B_iᵀ (K_g,j + K_gg Ω_j), 2 Σ_ij W_ij B_iᵀ 𝕀 (Ω_j + 𝔸_j) (Gauss–Newton).
    fn models_of<const G: usize>(&self, w: &[f64], o0: &[Vec<f64>]) -> Models {
        let (d, l) = (self.shape_dim, self.local * G);
        let p = self.solver.pattern();
        let mut out = Models { d: vec![0.0; p.nnz()], e: vec![0.0; p.n()], a: vec![0.0; p.nnz()], b: vec![0.0; p.n()] };
        let mut hc = vec![0.0; l * l];
        let mut hj = vec![0.0; l * l];
        let mut gc = vec![0.0; l];
        let mut gj = vec![0.0; l];
        // Per direction: B_i, Y_i, 2 K_gg Y_i, 2 𝕀 Y_i (G rows of l), and the residuals.
        let mut bl = vec![[0.0; G]; d * l];
        let mut yl = vec![[0.0; G]; d * l];
        let mut kb = vec![[0.0; G]; d * l];
        let mut ib = vec![[0.0; G]; d * l];
        for e in 0..self.element_start.len() - 1 {
            hc.fill(0.0);
            hj.fill(0.0);
            gc.fill(0.0);
            gj.fill(0.0);
            for q in &self.quads[self.element_start[e]..self.element_start[e + 1]] {
                let (z, dz) = self.spline_at(q, w);
                let nl = q.basis.len();
                let mut om = [[0.0; G]; MAX_SHAPE_DIM];
                for r in 0..d {
                    let (o, jz, jdz) = omega_jacobian(&self.group, &z[..G], &dz[r][..G], &o0[r]);
                    om[r].copy_from_slice(&o[..G]);
                    let (value, partial) = (&q.basis.value, q.basis.partial(r));
                    for i in 0..nl {
                        for k in 0..G {
                            let col = &mut bl[r * l + i * G + k];
                            for row in 0..G {
                                col[row] = jz[row][k] * value[i] + jdz[row][k] * partial[i];
                            }
                        }
                    }
                }
                let kgg = |a: usize, b: usize| q.k[(d + a, d + b)];
                let li = |a: usize, b: usize| q.locked_inertia[(a, b)];
                // Residuals: rc_i = 2 Σ_j W_ij (K_g,j + K_gg Ω_j), rj_i = 2 Σ_j W_ij 𝕀 (Ω_j + 𝔸_j).
                let mut rc = [[0.0; G]; MAX_SHAPE_DIM];
                let mut rj = [[0.0; G]; MAX_SHAPE_DIM];
                for j in 0..d {
                    let mut kc = [0.0; G];
                    let mut ic = [0.0; G];
                    for a in 0..G {
                        kc[a] = q.k[(d + a, j)];
                        for b in 0..G {
                            kc[a] += kgg(a, b) * om[j][b];
                            ic[a] += li(a, b) * (om[j][b] + q.cost_connection[(b, j)]);
                        }
                    }
                    for i in 0..d {
                        let wij = 2.0 * q.weight[(i, j)];
                        for a in 0..G {
                            rc[i][a] += wij * kc[a];
                            rj[i][a] += wij * ic[a];
                        }
                    }
                }
                for i in 0..d {
                    for c in 0..l {
                        let mut y = [0.0; G];
                        for j in 0..d {
                            let wij = q.weight[(i, j)];
                            for a in 0..G {
                                y[a] += wij * bl[j * l + c][a];
                            }
                        }
                        yl[i * l + c] = y;
                        let (mut ky, mut iy) = ([0.0; G], [0.0; G]);
                        for a in 0..G {
                            for b in 0..G {
                                ky[a] += 2.0 * kgg(a, b) * y[b];
                                iy[a] += 2.0 * li(a, b) * y[b];
                            }
                        }
                        kb[i * l + c] = ky;
                        ib[i * l + c] = iy;
                    }
                }
                for i in 0..d {
                    let (bi, kbi, ibi) = (&bl[i * l..(i + 1) * l], &kb[i * l..(i + 1) * l], &ib[i * l..(i + 1) * l]);
                    for u in 0..l {
                        let bu = bi[u];
                        for a in 0..G {
                            gc[u] += bu[a] * rc[i][a];
                            gj[u] += bu[a] * rj[i][a];
                        }
                        let (hcu, hju) = (&mut hc[u * l..(u + 1) * l], &mut hj[u * l..(u + 1) * l]);
                        for v in u..l {
                            let (mut sc, mut sj) = (0.0, 0.0);
                            for a in 0..G {
                                sc += bu[a] * kbi[v][a];
                                sj += bu[a] * ibi[v][a];
                            }
                            hcu[v] += sc;
                            hju[v] += sj;
                        }
                    }
                }
            }
            scatter_element(&mut out, &self.cliques[e], &self.scatter[e], &gc, &gj, &hc, &hj);
        }
        out
    }

    /// One step: δ on the reduced unknowns.
    pub fn step(&self, models: &Models) -> Result<StepSolution> {
        self.solver.solve(&models.d, &models.e, &models.a, &models.b)
    }

    /// Apply a reduced step to the coefficients; returns the largest change.
    pub fn apply(&self, w: &mut [f64], delta: &[f64]) -> f64 {
        let mut smax: f64 = 0.0;
        for (i, x) in delta.iter().enumerate() {
            w[self.dim + i] += x;
            smax = smax.max(x.abs());
        }
        smax
    }

    /// True (nonlinear) C and J of the group-valued section.
    pub fn functionals(&self, w: &[f64], o0: &[Vec<f64>]) -> (f64, f64) {
        let (mut c, mut j) = (0.0, 0.0);
        for q in self.quads {
            let om = self.omegas(q, w, o0);
            let (qc, qj) = point_functionals(q, &om);
            c += qc;
            j += qj;
        }
        (c, j)
    }

    /// The volume ∫ √det 𝔾 ds of the shape space (quadrature).
    pub fn shape_volume(&self) -> f64 {
        self.quads.iter().map(|q| q.volume_weight).sum()
    }
}

/// The point's weighted terms Σ_ij W_ij [e_i; Ω_i]ᵀ K [e_j; Ω_j] and Σ_ij W_ij (Ω_i + 𝔸_i)ᵀ 𝕀 (Ω_j + 𝔸_j).
fn point_functionals(q: &ShapeQuadPoint, om: &[Vec<f64>]) -> (f64, f64) {
    let (d, dim) = (om.len(), q.locked_inertia.nrows());
    // [e_i; Ω_i] over the trivialized coordinates.
    let r = |i: usize, a: usize| if a < d { if a == i { 1.0 } else { 0.0 } } else { om[i][a - d] };
    let (mut c, mut j) = (0.0, 0.0);
    for i in 0..d {
        for jj in 0..d {
            let wij = q.weight[(i, jj)];
            let mut ci = 0.0;
            for a in 0..d + dim {
                for b in 0..d + dim {
                    ci += r(i, a) * q.k[(a, b)] * r(jj, b);
                }
            }
            let mut ji = 0.0;
            for a in 0..dim {
                for b in 0..dim {
                    ji += (om[i][a] + q.cost_connection[(a, i)]) * q.locked_inertia[(a, b)] * (om[jj][b] + q.cost_connection[(b, jj)]);
                }
            }
            c += wij * ci;
            j += wij * ji;
        }
    }
    (c, j)
}
