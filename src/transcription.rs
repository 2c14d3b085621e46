//! The transcription of the orthogonality functional C and the cost J over a mesh: quadrature
//! points with their geometry (computed once per reference trivialization), element cliques, and
//! the element-by-element assembly of the quadratic models of C and J at a linearization point
//! into the sparse pattern of the step (no dense matrix of the mesh's size anywhere). The one
//! transcription, over shape spaces of dimension 1–3, is [`nd::ShapeTranscription`]; this module
//! holds what it shares (quadrature points, models, the SE(2) closed forms of Ω).
//!
//! Section parametrization (see [`crate::section`]): φ(s) = φ0(s) · exp(ζ(s)), ζ a Lie-algebra
//! spline with `dim G` coefficients per scalar degree of freedom (index `dof · dim G + k`). The
//! step's gauge keeps φ at the first node fixed: the first `dim G` coefficients are not unknowns.
//!
//! C = Σ_q c_q / √G(s_q) · [1, Ω]ᵀ K(s_q) [1, Ω] and J = Σ_q c_q / √G(s_q) · (Ω + 𝔸)ᵀ 𝕀 (Ω + 𝔸),
//! with Ω = φ⁻¹ φ′ the body velocity of the section along s (pitfall 2 for the weights).

pub mod nd;

use crate::fem::BasisAt;
use crate::geometry::ShapeGeometry;
use crate::lie::{Group, vcoef};
use crate::real::Real;
use num_dual::Dual64;

/// Largest Lie algebra handled by the fixed-size element kernels.
const MAX_DIM: usize = 3;

/// Geometry and basis at one quadrature point of one reference trivialization.
#[derive(Clone, Debug)]
pub struct QuadPoint {
    /// The shape coordinate.
    pub s: f64,
    /// The element it lies in.
    pub element: usize,
    /// c_q / √G(s_q)
    pub weight: f64,
    /// c_q · √G(s_q): the point's share of the shape space's length.
    pub sqrt_g_weight: f64,
    /// The geometry at the point.
    pub geo: ShapeGeometry,
    /// Connection in the cost (mechanical, or the chosen frame's flat connection).
    pub cost_connection: Vec<f64>,
    /// The basis at the point.
    pub basis: BasisAt<f64>,
}

/// Initial map's body velocity (a winding rotation about +y).
pub fn omega0(group: &Group, winding: i32) -> Vec<f64> {
    let mut o = vec![0.0; group.dim()];
    if winding != 0 && *group == Group::Se2 {
        o[2] = winding as f64;
    }
    o
}

/// The quadratic models of one linearization point, over the step's pattern.
pub struct Models {
    /// Hessian of C (the step pattern's values).
    pub d: Vec<f64>,
    /// Gradient of C.
    pub e: Vec<f64>,
    /// Hessian of J (the step pattern's values).
    pub a: Vec<f64>,
    /// Gradient of J.
    pub b: Vec<f64>,
}

/// A 2 × 2 matrix, rows first.
type Mat2<T> = [[T; 2]; 2];

fn mul2<T: Real>(a: &Mat2<T>, b: &Mat2<T>) -> Mat2<T> {
    let e = |i: usize, j: usize| a[i][0] * b[0][j] + a[i][1] * b[1][j];
    [[e(0, 0), e(0, 1)], [e(1, 0), e(1, 1)]]
}

/// Ω of SE(2) ([`crate::lie::Se2::winding_section_velocity`]) and its Jacobians with respect to
/// ζ and ζ′. With v = (ζ₁, ζ₂), w = ζ₃ and winding rate k, Ω = (A v + B v′, w′ + k), where
/// A = w′ R(−w) V′(w) + k N(w) V(w) and B = R(−w) V(w) (N(w) V(w) v is the translation of
/// Ad_{exp(−ζ)} (0, 0, k)): Ω is linear in v, v′ and w′. This holds the parts that depend on w
/// alone, as duals in w (R(−w) V(w), R(−w) V′(w), N(w) V(w)), shared by the shape directions of
/// one point.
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SVector;
    use num_dual::{Derivative, DualSVec64};

    /// The closed-form Jacobian of the SE(2) Ω against one 6-direction dual pass of `Se2::winding_section_velocity`.
    #[test]
    fn se2_jacobian_matches_duals() {
        let seed = |x: f64, k: usize| DualSVec64::<6>::new(x, Derivative::some(SVector::<f64, 6>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 })));
        for (i, w) in [0.0, 3e-3, -0.4, 1.7, -2.9].into_iter().enumerate() {
            let z = [0.3 - 0.1 * i as f64, -0.7 + 0.2 * i as f64, w];
            let dz = [1.1, -0.4 * i as f64, 0.6 - 0.3 * i as f64];
            for k in [0.0, 1.0, -1.0] {
                let (om, jz, jdz) = Se2At::new(z[2]).omega_jacobian([z[0], z[1]], dz, k);
                let od = crate::lie::Se2.winding_section_velocity(
                    [seed(z[0], 0), seed(z[1], 1), seed(z[2], 2)],
                    [seed(dz[0], 3), seed(dz[1], 4), seed(dz[2], 5)],
                    k,
                );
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
}
