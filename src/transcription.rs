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
use crate::lie::{Group, vcoef};
use crate::qp::{StepSolution, StepSolver, SymmetricPattern};
use crate::real::Real;
use num_dual::Dual64;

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
    /// Coefficient index -> reduced unknown (None: fixed by the gauge).
    unknown: Vec<Option<usize>>,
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
        // Unknowns in coefficient order, except that on a circle the first node's free
        // coefficients (its derivatives, shared with the last element) come last: the step's
        // matrix is then banded with a narrow border, whose envelope is O(n·band).
        let wrap = if mesh.periodic() && mesh.elements > 1 { 2 * dim } else { 0 };
        let unknown: Vec<Option<usize>> = (0..mesh.scalar_dofs() * dim)
            .map(|g| match g {
                g if g < dim => None,
                g if g < dim + wrap => Some(n - wrap + g - dim),
                g => Some(g - dim - wrap),
            })
            .collect();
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
                        c.push(unknown[dof * dim + k]);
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
        Ok(Transcription { group, mesh: mesh.clone(), quads, dim, unknown, cliques, scatter, element_start, solver })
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
            scatter_element(&mut out, &self.cliques[e], &self.scatter[e], &gc[..l], &gj[..l], &hc[..l * l], &hj[..l * l]);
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
        for (wg, u) in w.iter_mut().zip(&self.unknown) {
            if let Some(i) = u {
                *wg += delta[*i];
                smax = smax.max(delta[*i].abs());
            }
        }
        smax
    }

    /// True (nonlinear) C and J of the group-valued section.
    pub fn functionals(&self, w: &[f64], o0: &[f64]) -> (f64, f64) {
        let d = self.dim;
        let (mut c, mut j) = (0.0, 0.0);
        for q in self.quads {
            let (z, dz) = self.spline_at(q, w);
            let mut om = [0.0; MAX_DIM];
            match self.group {
                Group::Se2 => om = se2_omega(z, dz, o0[2]),
                _ => om[..d].copy_from_slice(&self.group.omega(&z[..d], &dz[..d], o0)),
            }
            let om = &om[..d];
            c += q.weight * quad_c(q, om);
            j += q.weight * quad_j(q, om);
        }
        (c, j)
    }

    /// ∫√G ds over the shape space (quadrature).
    pub fn shape_length(&self) -> f64 {
        self.quads.iter().map(|q| q.sqrt_g_weight).sum()
    }
}

/// Adds one element's gradients (`gc`, `gj`, length l) and upper-triangular local Hessians (`hc`,
/// `hj`, l × l row-major, entries (i, j) with i ≤ j) into the global models: `clique` maps local to
/// global unknowns (None: fixed), `scatter[i * l + j]` is the position of (i, j) or (j, i), whichever
/// is upper, in the CSC values (usize::MAX: outside the pattern).
pub(crate) fn scatter_element(out: &mut Models, clique: &[Option<usize>], scatter: &[usize], gc: &[f64], gj: &[f64], hc: &[f64], hj: &[f64]) {
    let l = gc.len();
    for i in 0..l {
        let Some(gi) = clique[i] else { continue };
        out.e[gi] += gc[i];
        out.b[gi] += gj[i];
        for j in 0..l {
            let (lo, hi) = if i <= j { (i, j) } else { (j, i) };
            let pos = scatter[i * l + j];
            if pos != usize::MAX {
                out.d[pos] += hc[lo * l + hi];
                out.a[pos] += hj[lo * l + hi];
            }
        }
    }
}

/// Exact Ω at a point and its Jacobians with respect to ζ and ζ′.
#[allow(clippy::type_complexity)]
fn omega_jacobian(group: &Group, z: &[f64], dz: &[f64], o0: &[f64]) -> ([f64; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM]) {
    if !group.is_abelian() {
        // SE(2), the one non-abelian group.
        return se2_omega_jacobian([z[0], z[1], z[2]], [dz[0], dz[1], dz[2]], o0[2]);
    }
    // Ω = ζ′ + Ω0.
    let mut om = [0.0; MAX_DIM];
    let mut jdz = [[0.0; MAX_DIM]; MAX_DIM];
    for k in 0..z.len() {
        om[k] = dz[k] + o0[k];
        jdz[k][k] = 1.0;
    }
    (om, [[0.0; MAX_DIM]; MAX_DIM], jdz)
}

type Mat2<T> = [[T; 2]; 2];

fn mul2<T: Real>(a: &Mat2<T>, b: &Mat2<T>) -> Mat2<T> {
    let e = |i: usize, j: usize| a[i][0] * b[0][j] + a[i][1] * b[1][j];
    [[e(0, 0), e(0, 1)], [e(1, 0), e(1, 1)]]
}

/// Ω of SE(2) ([`se2_omega`]) and its Jacobians with respect to ζ and ζ′. With v = (ζ₁, ζ₂),
/// w = ζ₃ and winding rate k, Ω = (A v + B v′, w′ + k), where A = w′ R(−w) V′(w) + k N(w) V(w)
/// and B = R(−w) V(w) depend on w and w′ only (N(w) V(w) v is the translation of
/// Ad_{exp(−ζ)} (0, 0, k)): Ω is linear in v, v′ and w′, and one dual pass in w gives ∂A/∂w, ∂B/∂w.
#[allow(clippy::type_complexity)]
fn se2_omega_jacobian(z: [f64; 3], dz: [f64; 3], winding_rate: f64) -> ([f64; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM]) {
    Se2At::new(z[2]).omega_jacobian([z[0], z[1]], dz, winding_rate)
}

/// The parts of [`se2_omega_jacobian`] that depend on w = ζ₃ alone (as duals in w): R(−w) V(w),
/// R(−w) V′(w) and N(w) V(w), shared by the shape directions of one point.
pub(crate) struct Se2At {
    b: Mat2<Dual64>,
    rdv: Mat2<Dual64>,
    nv: Mat2<Dual64>,
}

impl Se2At {
    pub(crate) fn new(w: f64) -> Se2At {
        let (sn, cs) = w.sin_cos();
        // vcoef and its w-derivatives from one sin_cos: (sin w / w)′ = d₁, ((1 − cos w)/w)′ = d₂,
        // d₁′ = (−sin w − 2 d₁)/w, d₂′ = (cos w − 2 d₂)/w; the series (as duals) near 0.
        let (s1, s2, d1, d2) = if w.abs() < 1e-2 {
            vcoef(Dual64::new(w, 1.0))
        } else {
            let (s1, s2) = (sn / w, (1.0 - cs) / w);
            let (d1, d2) = ((cs - s1) / w, (sn - s2) / w);
            let d = Dual64::new;
            (d(s1, d1), d(s2, d2), d(d1, (-sn - 2.0 * d1) / w), d(d2, (cs - 2.0 * d2) / w))
        };
        let (sn, cs) = (Dual64::new(sn, cs), Dual64::new(cs, -sn));
        // V = s₁ I + s₂ J with J (a, b) = (b, −a); R(−w) as Planar::rotate by −w.
        let vm = [[s1, s2], [-s2, s1]];
        let dvm = [[d1, d2], [-d2, d1]];
        let r = [[cs, -sn], [sn, cs]];
        let nm = [[sn, cs], [-cs, sn]];
        Se2At { b: mul2(&r, &vm), rdv: mul2(&r, &dvm), nv: mul2(&nm, &vm) }
    }

    /// Ω and its Jacobians at v = (ζ₁, ζ₂), ζ′ = `dz` and winding rate k.
    #[allow(clippy::type_complexity)]
    pub(crate) fn omega_jacobian(
        &self,
        v: [f64; 2],
        dz: [f64; 3],
        winding_rate: f64,
    ) -> ([f64; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM], [[f64; MAX_DIM]; MAX_DIM]) {
        let (b, rdv, nv) = (&self.b, &self.rdv, &self.nv);
        let (dv, w1, k) = ([dz[0], dz[1]], dz[2], winding_rate);
        let mut om = [0.0; MAX_DIM];
        let mut jz = [[0.0; MAX_DIM]; MAX_DIM];
        let mut jdz = [[0.0; MAX_DIM]; MAX_DIM];
        for i in 0..2 {
            // A = w′ R(−w) V′(w) + k N(w) V(w), value and w-derivative.
            let a = |j: usize| (rdv[i][j].re * w1 + nv[i][j].re * k, rdv[i][j].eps * w1 + nv[i][j].eps * k);
            let (a0, a1) = (a(0), a(1));
            om[i] = a0.0 * v[0] + a1.0 * v[1] + b[i][0].re * dv[0] + b[i][1].re * dv[1];
            jz[i][0] = a0.0;
            jz[i][1] = a1.0;
            jdz[i][0] = b[i][0].re;
            jdz[i][1] = b[i][1].re;
            jz[i][2] = a0.1 * v[0] + a1.1 * v[1] + b[i][0].eps * dv[0] + b[i][1].eps * dv[1];
            jdz[i][2] = rdv[i][0].re * v[0] + rdv[i][1].re * v[1];
        }
        om[2] = w1 + k;
        jdz[2][2] = 1.0;
        (om, jz, jdz)
    }
}

/// [`Group::omega`] for SE(2) on fixed-size arrays (no allocation; the element kernels call it
/// once per quadrature point and step): Ω = Ad_{exp(−ζ)} Ω0 + exp(ζ)⁻¹ (exp ζ)′ with Ω0 =
/// (0, 0, `winding_rate`) and exp(ζ) = (ζ₃, V(ζ₃) (ζ₁, ζ₂)), V = s₁ I + s₂ J.
pub(crate) fn se2_omega<T: Real>(z: [T; 3], dz: [T; 3], winding_rate: f64) -> [T; 3] {
    let (s1, s2, d1, d2) = vcoef(z[2]);
    let (v, dv, w1) = ([z[0], z[1]], [dz[0], dz[1]], dz[2]);
    let (jv, jdv) = ([v[1], -v[0]], [dv[1], -dv[0]]);
    // t′ = V′(w) w′ v + V(w) v′, and the body velocity R(−w) t′.
    let dt = [(v[0] * d1 + jv[0] * d2) * w1 + dv[0] * s1 + jdv[0] * s2, (v[1] * d1 + jv[1] * d2) * w1 + dv[1] * s1 + jdv[1] * s2];
    let (sn, cs) = z[2].sin_cos();
    let mut out = [cs * dt[0] - sn * dt[1], sn * dt[0] + cs * dt[1], w1];
    if winding_rate != 0.0 {
        // Ad_{exp(ζ)⁻¹} (0, 0, k) = (−k J t⁻, k) with t⁻ = −R(−w) t the inverse's translation.
        let t = [v[0] * s1 + jv[0] * s2, v[1] * s1 + jv[1] * s2];
        let ti = [-(cs * t[0] - sn * t[1]), -(sn * t[0] + cs * t[1])];
        let k = T::c(winding_rate);
        out[0] -= k * ti[1];
        out[1] += k * ti[0];
        out[2] += k;
    }
    out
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SVector;
    use num_dual::{Derivative, DualSVec64};

    /// The closed-form Jacobian of the SE(2) Ω against one 6-direction dual pass of [`se2_omega`].
    #[test]
    fn se2_jacobian_matches_duals() {
        let seed = |x: f64, k: usize| DualSVec64::<6>::new(x, Derivative::some(SVector::<f64, 6>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 })));
        for (i, w) in [0.0, 3e-3, -0.4, 1.7, -2.9].into_iter().enumerate() {
            let z = [0.3 - 0.1 * i as f64, -0.7 + 0.2 * i as f64, w];
            let dz = [1.1, -0.4 * i as f64, 0.6 - 0.3 * i as f64];
            for k in [0.0, 1.0, -1.0] {
                let (om, jz, jdz) = se2_omega_jacobian(z, dz, k);
                let od = se2_omega([seed(z[0], 0), seed(z[1], 1), seed(z[2], 2)], [seed(dz[0], 3), seed(dz[1], 4), seed(dz[2], 5)], k);
                for r in 0..3 {
                    let g = od[r].eps.0.unwrap_or_else(SVector::zeros);
                    let close = |a: f64, b: f64| (a - b).abs() <= 1e-13 * (1.0 + b.abs());
                    assert!(close(om[r], od[r].re), "Ω{r} at w = {w}, k = {k}");
                    for c in 0..3 {
                        assert!(
                            close(jz[r][c], g[c]) && close(jdz[r][c], g[3 + c]),
                            "∂Ω{r}/∂(ζ{c}, ζ′{c}) at w = {w}, k = {k}: {} {} vs {} {}",
                            jz[r][c],
                            jdz[r][c],
                            g[c],
                            g[3 + c]
                        );
                    }
                }
            }
        }
    }

    /// The fixed-size SE(2) Ω is the group's, at small and large angles, with and without winding.
    #[test]
    fn se2_omega_matches_the_group() {
        let g = Group::Se2;
        for (i, w) in [0.0, 3e-3, -0.4, 1.7, -2.9].into_iter().enumerate() {
            let z = [0.3 - 0.1 * i as f64, -0.7 + 0.2 * i as f64, w];
            let dz = [1.1, -0.4 * i as f64, 0.6 - 0.3 * i as f64];
            for k in [0.0, 1.0, -1.0] {
                let a = se2_omega(z, dz, k);
                let b = g.omega(&z, &dz, &[0.0, 0.0, k]);
                for r in 0..3 {
                    assert!((a[r] - b[r]).abs() <= 1e-14 * (1.0 + b[r].abs()), "w = {w}, k = {k}: {a:?} vs {b:?}");
                }
            }
        }
    }
}
