//! The transcription of the orthogonality functional C and the cost J over a mesh: quadrature
//! points with their geometry (computed once per reference trivialization), element cliques, and
//! the element-by-element assembly of the quadratic models of C and J at a linearization point
//! into the sparse pattern of the step (no dense matrix of the mesh's size anywhere).
//!
//! Section parametrization (see [`crate::section`]): φ(s) = φ0(s) · exp(ζ(s)), ζ a Lie-algebra
//! spline with `dim G` coefficients per scalar degree of freedom (index `dof · dim G + k`). The
//! step's gauge keeps φ at the first node fixed: the first `dim G` coefficients are not unknowns.
//!
//! C = Σ_q c_q / √G(s_q) · [1, Ω]ᵀ K(s_q) [1, Ω] and J = Σ_q c_q / √G(s_q) · (Ω + 𝔸)ᵀ 𝕀 (Ω + 𝔸),
//! with Ω = φ⁻¹ φ′ the body velocity of the section along s (pitfall 2 for the weights).

pub mod nd;

use crate::error::Result;
use crate::fem::{BasisAt, Mesh};
use crate::geometry::ShapeGeometry;
use crate::lie::Group;
use crate::qp::{StepSolution, StepSolver, SymmetricPattern};
use nalgebra::SVector;
use num_dual::{Derivative, DualSVec64};

/// Largest Lie algebra handled by the fixed-size element kernels.
const MAX_DIM: usize = 3;
/// Local degrees of freedom of one element (6 scalar Hermite functions × dim G).
const MAX_LOCAL: usize = 6 * MAX_DIM;

/// Geometry and basis at one quadrature point of one reference trivialization.
#[derive(Clone, Debug)]
pub struct QuadPoint {
    pub s: f64,
    pub element: usize,
    /// c_q / √G(s_q)
    pub weight: f64,
    /// c_q · √G(s_q): the point's share of the shape space's length.
    pub sqrt_g_weight: f64,
    pub geo: ShapeGeometry,
    /// Connection in the cost (mechanical, or the chosen frame's flat connection).
    pub cost_connection: Vec<f64>,
    pub basis: BasisAt<f64>,
}

/// Initial map's body velocity (a winding rotation about +y).
pub fn omega0(group: &Group, winding: i32) -> Vec<f64> {
    let mut o = vec![0.0; group.dim()];
    if winding != 0 && group.has_rotation() {
        o[2] = winding as f64;
    }
    o
}

/// The quadratic models of one linearization point, over the step's pattern.
pub struct Models {
    pub d: Vec<f64>,
    pub e: Vec<f64>,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
}

/// The transcription of one mesh and reference trivialization (shared by its candidates).
pub struct Transcription<'q> {
    group: Group,
    mesh: Mesh,
    quads: &'q [QuadPoint],
    dim: usize,
    /// Unknowns per element, local index i·dim + k -> reduced global index (None: fixed by the gauge).
    cliques: Vec<Vec<Option<usize>>>,
    /// Per element: value positions of (local i, local j), usize::MAX where the entry is not stored
    /// (a fixed unknown, or below the diagonal).
    scatter: Vec<Vec<usize>>,
    /// Quadrature points per element: quads[elements_start[e]..elements_start[e + 1]].
    element_start: Vec<usize>,
    solver: StepSolver,
}

impl<'q> Transcription<'q> {
    /// `quads` in element order (as [`Mesh::quadrature`] gives them), `null_tolerance` the τ of the step.
    pub fn new(group: Group, mesh: &Mesh, quads: &'q [QuadPoint], null_tolerance: f64) -> Result<Transcription<'q>> {
        let dim = group.dim();
        let n = mesh.scalar_dofs() * dim - dim;
        let mut element_start = vec![0; mesh.elements + 1];
        for q in quads {
            element_start[q.element + 1] += 1;
        }
        for e in 0..mesh.elements {
            element_start[e + 1] += element_start[e];
        }
        let cliques: Vec<Vec<Option<usize>>> = (0..mesh.elements)
            .map(|e| {
                let dofs = mesh.element_dofs(e);
                let mut c = Vec::with_capacity(6 * dim);
                for dof in dofs {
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
        Ok(Transcription { group, mesh: mesh.clone(), quads, dim, cliques, scatter, element_start, solver })
    }

    /// Number of spline coefficients (including the fixed first node's values).
    pub fn coefficients(&self) -> usize {
        self.mesh.scalar_dofs() * self.dim
    }

    /// ζ and ζ′ at a quadrature point.
    fn spline_at(&self, q: &QuadPoint, w: &[f64]) -> ([f64; MAX_DIM], [f64; MAX_DIM]) {
        let mut z = [0.0; MAX_DIM];
        let mut dz = [0.0; MAX_DIM];
        for i in 0..6 {
            for k in 0..self.dim {
                let c = w[q.basis.dofs[i] * self.dim + k];
                z[k] += q.basis.value[i] * c;
                dz[k] += q.basis.deriv[i] * c;
            }
        }
        (z, dz)
    }

    /// The quadratic models of C and J in the step δ at coefficients `w`, initial map velocity `o0`.
    pub fn models(&self, w: &[f64], o0: &[f64]) -> Models {
        match self.dim {
            1 => self.models_of::<1>(w, o0),
            2 => self.models_of::<2>(w, o0),
            _ => self.models_of::<3>(w, o0),
        }
    }

    /// [`Self::models`] for dim G = `D` (loops of known length).
    fn models_of<const D: usize>(&self, w: &[f64], o0: &[f64]) -> Models {
        let l = 6 * D;
        let p = self.solver.pattern();
        let mut out = Models { d: vec![0.0; p.nnz()], e: vec![0.0; p.n()], a: vec![0.0; p.nnz()], b: vec![0.0; p.n()] };
        let mut hc = [0.0; MAX_LOCAL * MAX_LOCAL];
        let mut hj = [0.0; MAX_LOCAL * MAX_LOCAL];
        for e in 0..self.mesh.elements {
            hc[..l * l].fill(0.0);
            hj[..l * l].fill(0.0);
            let mut gc = [0.0; MAX_LOCAL];
            let mut gj = [0.0; MAX_LOCAL];
            for q in &self.quads[self.element_start[e]..self.element_start[e + 1]] {
                let (z, dz) = self.spline_at(q, w);
                let (om, jz, jdz) = omega_jacobian(&self.group, &z[..D], &dz[..D], o0);
                let w2 = 2.0 * q.weight;
                // K_gs, K_gg, 𝕀 and 𝔸 of the point as fixed-size arrays.
                let mut ksg = [0.0; D];
                let mut kgg = [[0.0; D]; D];
                let mut li = [[0.0; D]; D];
                for r in 0..D {
                    ksg[r] = q.geo.k[(r + 1, 0)];
                    for c in 0..D {
                        kgg[r][c] = q.geo.k[(r + 1, c + 1)];
                        li[r][c] = q.geo.locked_inertia[(r, c)];
                    }
                }
                // B = ∂Ω/∂(local coefficients): D × l.
                let mut bl = [[0.0; MAX_LOCAL]; D];
                for i in 0..6 {
                    let (v, dv) = (q.basis.value[i], q.basis.deriv[i]);
                    for k in 0..D {
                        for r in 0..D {
                            bl[r][i * D + k] = jz[r][k] * v + jdz[r][k] * dv;
                        }
                    }
                }
                // Residual vectors K_gs + K_gg Ω and 𝕀 (Ω + 𝔸), and K_gg B, 𝕀 B, all times 2 c/√G.
                let mut rc = [0.0; D];
                let mut rj = [0.0; D];
                let mut kb = [[0.0; MAX_LOCAL]; D];
                let mut ib = [[0.0; MAX_LOCAL]; D];
                for r in 0..D {
                    rc[r] = ksg[r];
                    for c in 0..D {
                        rc[r] += kgg[r][c] * om[c];
                        rj[r] += li[r][c] * (om[c] + q.cost_connection[c]);
                        let (kv, iv) = (w2 * kgg[r][c], w2 * li[r][c]);
                        for j in 0..l {
                            kb[r][j] += kv * bl[c][j];
                            ib[r][j] += iv * bl[c][j];
                        }
                    }
                    rc[r] *= w2;
                    rj[r] *= w2;
                }
                for i in 0..l {
                    let mut bi = [0.0; D];
                    for r in 0..D {
                        bi[r] = bl[r][i];
                        gc[i] += bi[r] * rc[r];
                        gj[i] += bi[r] * rj[r];
                    }
                    let (hci, hji) = (&mut hc[i * l..(i + 1) * l], &mut hj[i * l..(i + 1) * l]);
                    for j in i..l {
                        let (mut sc, mut sj) = (0.0, 0.0);
                        for r in 0..D {
                            sc += bi[r] * kb[r][j];
                            sj += bi[r] * ib[r][j];
                        }
                        hci[j] += sc;
                        hji[j] += sj;
                    }
                }
            }
            let (clique, scatter) = (&self.cliques[e], &self.scatter[e]);
            for i in 0..l {
                let Some(gi) = clique[i] else { continue };
                out.e[gi] += gc[i];
                out.b[gi] += gj[i];
                for j in 0..l {
                    // Local (i, j) with i ≤ j holds the upper triangle of the local block; the
                    // global position is stored for (i, j) or (j, i), whichever is upper.
                    let (lo, hi) = if i <= j { (i, j) } else { (j, i) };
                    let pos = scatter[i * l + j];
                    if pos != usize::MAX {
                        out.d[pos] += hc[lo * l + hi];
                        out.a[pos] += hj[lo * l + hi];
                    }
                }
            }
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
    pub fn functionals(&self, w: &[f64], o0: &[f64]) -> (f64, f64) {
        let d = self.dim;
        let (mut c, mut j) = (0.0, 0.0);
        for q in self.quads {
            let (z, dz) = self.spline_at(q, w);
            let om = self.group.omega(&z[..d], &dz[..d], o0);
            c += q.weight * quad_c(q, &om);
            j += q.weight * quad_j(q, &om);
        }
        (c, j)
    }

    /// ∫√G ds over the shape space (quadrature).
    pub fn shape_length(&self) -> f64 {
        self.quads.iter().map(|q| q.sqrt_g_weight).sum()
    }
}

/// Exact Ω at a point and its Jacobians with respect to ζ and ζ′ (forward-mode duals).
#[allow(clippy::type_complexity)]
fn omega_jacobian(group: &Group, z: &[f64], dz: &[f64], o0: &[f64]) -> ([f64; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM]) {
    let d = z.len();
    let mut om = [0.0; MAX_DIM];
    let mut jz = [[0.0; MAX_DIM]; MAX_DIM];
    let mut jdz = [[0.0; MAX_DIM]; MAX_DIM];
    if group.is_abelian() {
        // Ω = ζ′ + Ω0.
        for k in 0..d {
            om[k] = dz[k] + o0[k];
            jdz[k][k] = 1.0;
        }
        return (om, jz, jdz);
    }
    // One pass with the 2·dim directions (ζ, ζ′) carried together.
    let seed = |x: f64, k: usize| {
        DualSVec64::<{ 2 * MAX_DIM }>::new(x, Derivative::some(SVector::<f64, { 2 * MAX_DIM }>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 })))
    };
    let zd: Vec<_> = (0..d).map(|i| seed(z[i], i)).collect();
    let dzd: Vec<_> = (0..d).map(|i| seed(dz[i], d + i)).collect();
    let od = group.omega(&zd, &dzd, o0);
    for r in 0..d {
        om[r] = od[r].re;
        if let Some(g) = &od[r].eps.0 {
            for k in 0..d {
                jz[r][k] = g[k];
                jdz[r][k] = g[d + k];
            }
        }
    }
    (om, jz, jdz)
}

fn quad_c(q: &QuadPoint, om: &[f64]) -> f64 {
    let d = om.len();
    let k = &q.geo.k;
    let v = |i: usize| if i == 0 { 1.0 } else { om[i - 1] };
    let mut acc = 0.0;
    for i in 0..=d {
        for j in 0..=d {
            acc += v(i) * k[(i, j)] * v(j);
        }
    }
    acc
}

fn quad_j(q: &QuadPoint, om: &[f64]) -> f64 {
    let d = om.len();
    let li = &q.geo.locked_inertia;
    let mut acc = 0.0;
    for i in 0..d {
        for j in 0..d {
            acc += (om[i] + q.cost_connection[i]) * li[(i, j)] * (om[j] + q.cost_connection[j]);
        }
    }
    acc
}
