//! The transcription of the orthogonality functional C and the cost J over a mesh: quadrature
//! points with their geometry (computed once per reference trivialization), element cliques, and
//! the element-by-element assembly of the quadratic models of C and J at a linearization point
//! into the sparse pattern of the step (no dense matrix of the mesh's size anywhere). The one
//! transcription, over shape spaces of dimension 1–3, is [`nd::ShapeTranscription`]; this module
//! holds what it shares (quadrature points, models, the Lie algebra it works in, the fixed-size
//! closed forms of SE(2)'s and SE(3)'s Ω and their Jacobians).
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
use crate::lie::groups::{rotation_coefficients, se3_coefficients};
use crate::lie::{Group, LieGroup, vcoef};
use crate::real::Real;
use nalgebra::{SVector, Vector3};
use num_dual::{Derivative, Dual64, DualSVec64};

/// Largest planar Lie algebra handled by the fixed-size element kernels.
const MAX_DIM: usize = 3;

/// The Lie algebra of the symmetry group as the transcription needs it: its dimension and the
/// form of the section velocity Ω = Ad_{exp(−ζ)} ω0 + dexp_{−ζ} ζ′ (coordinates as in
/// [`crate::lie::groups`]: SE(2) [v_x, v_z, ω_y], SE(3) [v, ω]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algebra {
    /// Translations Rⁿ (n = 1..3): Ω = ζ′ + ω0.
    Abelian(usize),
    /// Rigid motions of the x–z plane.
    Se2,
    /// Rigid motions of space.
    Se3,
}

impl Algebra {
    /// dim G.
    pub fn dim(&self) -> usize {
        match self {
            Algebra::Abelian(n) => *n,
            Algebra::Se2 => 3,
            Algebra::Se3 => 6,
        }
    }

    /// Whether the group commutes.
    pub fn is_abelian(&self) -> bool {
        matches!(self, Algebra::Abelian(_))
    }

    /// Ω at one point for any ω0 (the group's [`LieGroup::section_velocity`]; `dim()` numbers each).
    pub fn section_velocity(&self, zeta: &[f64], dzeta: &[f64], omega0: &[f64]) -> Vec<f64> {
        match self {
            Algebra::Abelian(_) => dzeta.iter().zip(omega0).map(|(d, o)| d + o).collect(),
            Algebra::Se2 => crate::lie::Se2.section_velocity(zeta, dzeta, omega0),
            Algebra::Se3 => crate::lie::Se3.section_velocity(zeta, dzeta, omega0),
        }
    }
}

impl From<&Group> for Algebra {
    fn from(g: &Group) -> Algebra {
        match g {
            Group::Translation1 { .. } => Algebra::Abelian(1),
            Group::Translation2 => Algebra::Abelian(2),
            Group::Se2 => Algebra::Se2,
            Group::Translation3 => Algebra::Abelian(3),
            Group::Se3 => Algebra::Se3,
        }
    }
}

impl From<Group> for Algebra {
    fn from(g: Group) -> Algebra {
        Algebra::from(&g)
    }
}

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

/// The initial map's body velocity along one shape direction: `turns` about the unit `axis` (in
/// the reference frame; SE(2) turns about +y whatever the axis). Zero in translation groups.
pub fn omega0(group: &Group, turns: i32, axis: &[f64; 3]) -> Vec<f64> {
    let mut o = vec![0.0; group.dim()];
    if turns != 0 {
        match group {
            Group::Se2 => o[2] = turns as f64,
            Group::Se3 => (0..3).for_each(|i| o[3 + i] = turns as f64 * axis[i]),
            _ => {}
        }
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

/// Ω = Ad_{exp(−ζ)} ω0 + dexp_{−ζ} ζ′ of SE(3) on fixed-size arrays, without allocation (the
/// same map as [`crate::lie::Se3`]'s `section_velocity`). With ξ = −ζ = (v, w), θ = |w|,
/// J(w) x = x + B w × x + C w × (w × x) (SO(3)'s dexp, also SE(3)'s V), dexp_ξ η =
/// (J η_v + Q(v, w) η_ω, J η_ω) with Q as in [`crate::lie::Se3`]'s dexp written with cross
/// products, and Ad_{exp ξ} (o_v, o_ω) = (R o_v + t × R o_ω, R o_ω), R x = x + A w × x + B w × (w × x),
/// t = J v; A = sin θ/θ, B = (1 − cos θ)/θ², C = (θ − sin θ)/θ³.
pub(crate) fn se3_section_velocity<T: Real>(zeta: &[T; 6], dzeta: &[T; 6], omega0: &[f64; 6]) -> [T; 6] {
    let v = Vector3::new(-zeta[0], -zeta[1], -zeta[2]);
    let w = Vector3::new(-zeta[3], -zeta[4], -zeta[5]);
    let (ev, ew) = (Vector3::new(dzeta[0], dzeta[1], dzeta[2]), Vector3::new(dzeta[3], dzeta[4], dzeta[5]));
    let (a, b, c) = rotation_coefficients(w.norm_squared());
    let (q1, q2) = se3_coefficients(w.norm_squared());
    let jac = |x: &Vector3<T>| {
        let wx = w.cross(x);
        x + wx * b + w.cross(&wx) * c
    };
    // Q x = ½ v×x + C (w×v×x + v×w×x + w×v×w×x) + q1 (w×w×v×x + v×w×w×x − 3 w×v×w×x)
    //       + q2 (w×v×w×w×x + w×w×v×w×x), × right-associated.
    let (vx, wx) = (v.cross(&ew), w.cross(&ew));
    let (wvx, vwx, wwx) = (w.cross(&vx), v.cross(&wx), w.cross(&wx));
    let wvwx = w.cross(&vwx);
    let (wwvx, vwwx) = (w.cross(&wvx), v.cross(&wwx));
    let (wvwwx, wwvwx) = (w.cross(&vwwx), w.cross(&wvwx));
    let q = vx * T::c(0.5) + (wvx + vwx + wvwx) * c + (wwvx + vwwx - wvwx * T::c(3.0)) * q1 + (wvwwx + wwvwx) * q2;
    let mut top = jac(&ev) + q;
    let mut bottom = jac(&ew);
    if omega0.iter().any(|x| *x != 0.0) {
        let rot = |x: &Vector3<T>| {
            let wx = w.cross(x);
            x + wx * a + w.cross(&wx) * b
        };
        let (ov, ow) = (Vector3::new(omega0[0], omega0[1], omega0[2]).map(T::c), Vector3::new(omega0[3], omega0[4], omega0[5]).map(T::c));
        let row = rot(&ow);
        top += rot(&ov) + jac(&v).cross(&row);
        bottom += row;
    }
    [top.x, top.y, top.z, bottom.x, bottom.y, bottom.z]
}

/// SE(3)'s Ω and its Jacobians at one point ζ: ∂Ω/∂ζ′ = dexp_{−ζ} (shared by the shape
/// directions, from six real evaluations of the linear map), ∂Ω/∂ζ from one pass of six-direction
/// duals per direction (exact).
pub(crate) struct Se3At {
    zeta: [f64; 6],
    /// dexp_{−ζ}, rows first.
    pub(crate) dexp: [[f64; 6]; 6],
}

impl Se3At {
    pub(crate) fn new(zeta: [f64; 6]) -> Se3At {
        let mut dexp = [[0.0; 6]; 6];
        for k in 0..6 {
            let e: [f64; 6] = std::array::from_fn(|i| if i == k { 1.0 } else { 0.0 });
            let col = se3_section_velocity(&zeta, &e, &[0.0; 6]);
            for (row, x) in dexp.iter_mut().zip(col) {
                row[k] = x;
            }
        }
        Se3At { zeta, dexp }
    }

    /// Ω and ∂Ω/∂ζ (rows first) at ζ′ = `dzeta` and initial-map velocity `omega0`.
    pub(crate) fn omega_jacobian(&self, dzeta: &[f64; 6], omega0: &[f64; 6]) -> ([f64; 6], [[f64; 6]; 6]) {
        let z: [DualSVec64<6>; 6] =
            std::array::from_fn(|k| DualSVec64::new(self.zeta[k], Derivative::some(SVector::<f64, 6>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 }))));
        let dz = dzeta.map(DualSVec64::from_re);
        let od = se3_section_velocity(&z, &dz, omega0);
        let mut jz = [[0.0; 6]; 6];
        for (row, x) in jz.iter_mut().zip(&od) {
            if let Some(g) = &x.eps.0 {
                row.copy_from_slice(g.as_slice());
            }
        }
        (od.map(|x| x.re), jz)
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

    /// SE(3)'s fixed-size Ω and its Jacobians against one 12-direction dual pass of the group's
    /// generic `section_velocity` (dexp and Ad composed, allocating), for rotation angles from 0
    /// to ~3 rad, with and without a winding ω0 (a rotation about a body axis, plus a drift).
    #[test]
    fn se3_jacobian_matches_duals() {
        use crate::lie::{LieGroup, Se3};
        let seed = |x: f64, k: usize| DualSVec64::<12>::new(x, Derivative::some(SVector::<f64, 12>::from_fn(|i, _| if i == k { 1.0 } else { 0.0 })));
        let axis = Vector3::new(0.3, -0.8, 0.52).normalize();
        let omegas = [[0.0; 6], [0.0, 0.0, 0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, -2.0], [0.4, -0.2, 0.7, 1.0, 0.0, 0.5]];
        let mut worst: f64 = 0.0;
        for (i, theta) in [0.0, 1e-9, 3e-3, 0.2, 0.49, 0.51, 1.3, 2.4, 3.0].into_iter().enumerate() {
            let w = axis * theta;
            let f = i as f64;
            let z = [0.3 - 0.1 * f, -0.7 + 0.2 * f, 0.25 * f - 1.0, w.x, w.y, w.z];
            let dz = [1.1, -0.4 * f, 0.6 - 0.3 * f, 0.2 + 0.1 * f, -0.9, 0.35];
            let at = Se3At::new(z);
            for o in &omegas {
                let (om, jz) = at.omega_jacobian(&dz, o);
                let zd: Vec<_> = (0..6).map(|k| seed(z[k], k)).collect();
                let dzd: Vec<_> = (0..6).map(|k| seed(dz[k], 6 + k)).collect();
                let od = Se3.section_velocity(&zd, &dzd, o);
                for r in 0..6 {
                    let g = od[r].eps.0.unwrap_or_else(SVector::zeros);
                    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
                    assert!(close(om[r], od[r].re), "Ω{r} at θ = {theta}, ω0 = {o:?}: {} vs {}", om[r], od[r].re);
                    for c in 0..6 {
                        worst = worst.max((jz[r][c] - g[c]).abs()).max((at.dexp[r][c] - g[6 + c]).abs());
                        assert!(
                            close(jz[r][c], g[c]) && close(at.dexp[r][c], g[6 + c]),
                            "∂Ω{r}/∂(ζ{c}, ζ′{c}) at θ = {theta}, ω0 = {o:?}: {} {} vs {} {}",
                            jz[r][c],
                            at.dexp[r][c],
                            g[c],
                            g[6 + c]
                        );
                    }
                }
            }
        }
        println!("largest Jacobian difference {worst:.1e}");
    }
}
