//! One Lie-group interface for every symmetry group geoflat handles, each a subgroup of the rigid
//! motions SE(3) of the world: translations Rⁿ (n = 1, 2, 3, along given orthonormal axes), SE(2)
//! (the world x–z plane, angles about +y, as [`super::Planar`]), SO(3) (unit quaternions) and SE(3)
//! (isometries).
//!
//! Conventions: an element g = (R, t) acts on world points by p ↦ R p + t. Lie-algebra coordinates
//! ξ ∈ R^dim map to a world twist (v, ω) (p ↦ ω × p + v): Rⁿ: ξ = the translation along the axes;
//! SE(2): [v_x, v_z, ω_y]; SO(3): ω; SE(3): [v, ω]. Ad and ad are those of SE(3) restricted to
//! the subalgebra (closed under both). dexp_ξ = Σ_k ad_ξ^k / (k+1)!, so that the body velocity of a
//! curve exp(ξ(t)) is exp(ξ)⁻¹ d/dt exp(ξ) = dexp_{−ξ} ξ̇.
//!
//! Every function is generic over the scalar (`f64` or dual numbers) except `log`.

use super::Planar;
use crate::real::Real;
use nalgebra::{Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A Lie group acting on the world by rigid motions.
pub trait LieGroup {
    /// An element with scalar `T`.
    type Element<T: Real>: Clone + std::fmt::Debug;

    /// Dimension of the group (and of ξ).
    fn dim(&self) -> usize;
    /// The identity element.
    fn identity<T: Real>(&self) -> Self::Element<T>;
    /// a · b (b first, then a, as motions of the world).
    fn compose<T: Real>(&self, a: &Self::Element<T>, b: &Self::Element<T>) -> Self::Element<T>;
    /// a⁻¹.
    fn inverse<T: Real>(&self, a: &Self::Element<T>) -> Self::Element<T>;
    /// The world motion (R, t) of an element.
    fn pose<T: Real>(&self, g: &Self::Element<T>) -> (Matrix3<T>, Vector3<T>);
    /// The exponential map of Lie-algebra coordinates ξ (length `dim()`).
    fn exp<T: Real>(&self, xi: &[T]) -> Self::Element<T>;
    /// Inverse of `exp` (rotation angles in (−π, π]).
    fn log(&self, g: &Self::Element<f64>) -> Vec<f64>;
    /// The world twist (v, ω) of algebra coordinates.
    fn twist<T: Real>(&self, xi: &[T]) -> (Vector3<T>, Vector3<T>);
    /// Algebra coordinates of a twist in the subalgebra (the orthogonal projection otherwise).
    fn coordinates_of_twist<T: Real>(&self, v: &Vector3<T>, w: &Vector3<T>) -> Vec<T>;
    /// The group component of a world pose (R, t): the element of G nearest to it in the group's
    /// own coordinates (Rⁿ: t along the axes; SE(2): the angle about +y and (t_x, t_z); SO(3): R;
    /// SE(3): (R, t)). Exact for poses in G.
    fn project<T: Real>(&self, r: &Matrix3<T>, t: &Vector3<T>) -> Self::Element<T>;

    /// Body velocity Ω = φ⁻¹ φ′ of a section φ(s) = φ0(s) · exp(ζ(s)) whose initial map φ0 has the
    /// constant body velocity `omega0` (a winding): Ω = Ad_{exp(−ζ)} ω0 + dexp_{−ζ} ζ′.
    fn section_velocity<T: Real>(&self, zeta: &[T], dzeta: &[T], omega0: &[f64]) -> Vec<T> {
        let minus: Vec<T> = zeta.iter().map(|z| -*z).collect();
        let mut out = self.dexp(&minus, dzeta);
        if omega0.iter().any(|o| *o != 0.0) {
            let o: Vec<T> = omega0.iter().map(|x| T::c(*x)).collect();
            let ad = self.adjoint(&self.exp(&minus), &o);
            for (a, b) in out.iter_mut().zip(ad) {
                *a += b;
            }
        }
        out
    }

    /// g · p.
    fn act<T: Real>(&self, g: &Self::Element<T>, p: &Vector3<T>) -> Vector3<T> {
        let (r, t) = self.pose(g);
        r * p + t
    }

    /// Ad_g ξ: the twist of g exp(sξ) g⁻¹ at s = 0.
    fn adjoint<T: Real>(&self, g: &Self::Element<T>, xi: &[T]) -> Vec<T> {
        let (r, t) = self.pose(g);
        let (v, w) = self.twist(xi);
        let rw = r * w;
        self.coordinates_of_twist(&(r * v + t.cross(&rw)), &rw)
    }

    /// ad_ξ η = [ξ, η].
    fn ad<T: Real>(&self, xi: &[T], eta: &[T]) -> Vec<T> {
        let ((v1, w1), (v2, w2)) = (self.twist(xi), self.twist(eta));
        self.coordinates_of_twist(&(w1.cross(&v2) - w2.cross(&v1)), &w1.cross(&w2))
    }

    /// dexp_ξ η = Σ_k ad_ξ^k η / (k+1)! (summed until the terms stop mattering; accurate for
    /// rotation angles up to a few π, where the terms grow at most like e^|ω|).
    fn dexp<T: Real>(&self, xi: &[T], eta: &[T]) -> Vec<T> {
        let mut term: Vec<T> = eta.to_vec();
        let mut sum = term.clone();
        for k in 1..60 {
            term = self.ad(xi, &term).into_iter().map(|x| x / T::c((k + 1) as f64)).collect();
            for (s, t) in sum.iter_mut().zip(&term) {
                *s += *t;
            }
            let size = term.iter().fold(0.0f64, |m, x| m.max(x.re().abs()));
            let scale = sum.iter().fold(0.0f64, |m, x| m.max(x.re().abs()));
            if size <= 1e-18 * scale.max(f64::MIN_POSITIVE) || size == 0.0 {
                break;
            }
        }
        sum
    }

    /// dexp_ξ⁻¹ η (the dim × dim matrix of dexp_ξ, solved). None where dexp_ξ is singular
    /// (rotation angles 2πk, k ≠ 0).
    fn dexp_inv(&self, xi: &[f64], eta: &[f64]) -> Option<Vec<f64>> {
        let n = self.dim();
        let mut m = nalgebra::DMatrix::zeros(n, n);
        for j in 0..n {
            let e: Vec<f64> = (0..n).map(|i| if i == j { 1.0 } else { 0.0 }).collect();
            m.set_column(j, &nalgebra::DVector::from_vec(self.dexp(xi, &e)));
        }
        m.lu().solve(&nalgebra::DVector::from_column_slice(eta)).map(|x| x.iter().copied().collect())
    }
}

/// Translations along 1 to 3 orthonormal world axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Translations {
    axes: [Vector3<f64>; 3],
    n: usize,
}

impl Translations {
    /// `axes`: 1 to 3 world directions; they are orthonormalized (Gram–Schmidt). None when
    /// they are dependent or there are none or more than 3.
    pub fn new(axes: &[Vector3<f64>]) -> Option<Translations> {
        if axes.is_empty() || axes.len() > 3 {
            return None;
        }
        let mut out = Translations { axes: [Vector3::zeros(); 3], n: 0 };
        for a in axes {
            let mut u = *a;
            for b in &out.axes[..out.n] {
                u -= b * b.dot(&u);
            }
            let n = u.norm();
            if !(n > 1e-9 * a.norm().max(1e-300)) {
                return None;
            }
            out.axes[out.n] = u / n;
            out.n += 1;
        }
        Some(out)
    }

    /// Translations along one unit direction (x, z) of the world x–z plane (not renormalized).
    pub(crate) fn planar_axis(axis: [f64; 2]) -> Translations {
        Translations { axes: [Vector3::new(axis[0], 0.0, axis[1]), Vector3::zeros(), Vector3::zeros()], n: 1 }
    }

    /// The translations of the world x–z plane (as the planar robots use them).
    pub fn planar() -> Translations {
        Translations { axes: [Vector3::x(), Vector3::z(), Vector3::zeros()], n: 2 }
    }

    /// The translations of space (x, y, z).
    pub fn spatial() -> Translations {
        Translations { axes: [Vector3::x(), Vector3::y(), Vector3::z()], n: 3 }
    }

    /// The orthonormal axes.
    pub fn axes(&self) -> &[Vector3<f64>] {
        &self.axes[..self.n]
    }

    fn axis<T: Real>(&self, i: usize) -> Vector3<T> {
        self.axes[i].map(T::c)
    }
}

impl LieGroup for Translations {
    type Element<T: Real> = Vector3<T>;

    fn dim(&self) -> usize {
        self.n
    }
    fn identity<T: Real>(&self) -> Vector3<T> {
        Vector3::zeros()
    }
    fn compose<T: Real>(&self, a: &Vector3<T>, b: &Vector3<T>) -> Vector3<T> {
        a + b
    }
    fn inverse<T: Real>(&self, a: &Vector3<T>) -> Vector3<T> {
        -a
    }
    fn pose<T: Real>(&self, g: &Vector3<T>) -> (Matrix3<T>, Vector3<T>) {
        (Matrix3::identity(), *g)
    }
    fn exp<T: Real>(&self, xi: &[T]) -> Vector3<T> {
        (0..self.dim()).fold(Vector3::zeros(), |acc, i| acc + self.axis::<T>(i) * xi[i])
    }
    fn log(&self, g: &Vector3<f64>) -> Vec<f64> {
        self.axes().iter().map(|a| a.dot(g)).collect()
    }
    fn twist<T: Real>(&self, xi: &[T]) -> (Vector3<T>, Vector3<T>) {
        (self.exp(xi), Vector3::zeros())
    }
    fn coordinates_of_twist<T: Real>(&self, v: &Vector3<T>, _w: &Vector3<T>) -> Vec<T> {
        (0..self.dim()).map(|i| self.axis::<T>(i).dot(v)).collect()
    }
    /// The translation's components along the axes, back in the world.
    fn project<T: Real>(&self, _r: &Matrix3<T>, t: &Vector3<T>) -> Vector3<T> {
        (0..self.dim()).fold(Vector3::zeros(), |acc, i| {
            let a = self.axis::<T>(i);
            acc + a * a.dot(t)
        })
    }
    fn dexp<T: Real>(&self, _xi: &[T], eta: &[T]) -> Vec<T> {
        eta.to_vec()
    }
    fn section_velocity<T: Real>(&self, _zeta: &[T], dzeta: &[T], omega0: &[f64]) -> Vec<T> {
        dzeta.iter().zip(omega0).map(|(d, o)| *d + T::c(*o)).collect()
    }
}

/// Rigid motions of the world x–z plane (rotations about +y), elements as [`Planar`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se2;

/// R_y(a) in 3-D: (x, z) ↦ (cos a x + sin a z, −sin a x + cos a z), as [`Planar::rotate`].
fn rotation_y<T: Real>(a: T) -> Matrix3<T> {
    let (s, c) = a.sin_cos();
    let (o, l) = (T::zero(), T::one());
    Matrix3::new(c, o, s, o, l, o, -s, o, c)
}

/// J = [[0, 1], [−1, 0]] on (x, z): R(a) = cos a I + sin a J.
fn jmul<T: Real>(v: [T; 2]) -> [T; 2] {
    [v[1], -v[0]]
}

/// sin(w)/w, (1 − cos w)/w and their derivatives in w, with series near 0 (dual-safe). SE(2)'s
/// exp is t = V(w) v with V(w) = s1 I + s2 J.
pub(crate) fn vcoef<T: Real>(w: T) -> (T, T, T, T) {
    if w.re().abs() < 1e-2 {
        let w2 = w * w;
        let c = T::c;
        let s1 = T::one() - w2 / c(6.0) + w2 * w2 / c(120.0) - w2 * w2 * w2 / c(5040.0);
        let s2 = w * (c(0.5) - w2 / c(24.0) + w2 * w2 / c(720.0) - w2 * w2 * w2 / c(40320.0));
        let d1 = w * (-T::one() / c(3.0) + w2 / c(30.0) - w2 * w2 / c(840.0));
        let d2 = c(0.5) - w2 / c(8.0) + w2 * w2 / c(144.0) - w2 * w2 * w2 / c(5760.0);
        (s1, s2, d1, d2)
    } else {
        let (s, co) = (w.sin(), w.cos());
        let w2 = w * w;
        (s / w, (T::one() - co) / w, (w * co - s) / w2, (w * s - (T::one() - co)) / w2)
    }
}

impl Se2 {
    /// [`LieGroup::section_velocity`] on fixed-size arrays for a winding about +y only
    /// (ω0 = (0, 0, `winding_rate`)), without allocation (the transcription's kernels call it per
    /// quadrature point and step): with exp(ζ) = (ζ₃, V(ζ₃) (ζ₁, ζ₂)), V = s₁ I + s₂ J,
    /// Ω = R(−w) (V′(w) w′ v + V(w) v′) + Ad_{exp(ζ)⁻¹} (0, 0, k).
    pub fn winding_section_velocity<T: Real>(&self, z: [T; 3], dz: [T; 3], winding_rate: f64) -> [T; 3] {
        let (s1, s2, d1, d2) = vcoef(z[2]);
        let (v, dv, w1) = ([z[0], z[1]], [dz[0], dz[1]], dz[2]);
        let (jv, jdv) = (jmul(v), jmul(dv));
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

    /// Body velocity g⁻¹ ġ of a curve with derivative (angle′, t′).
    pub fn body_velocity<T: Real>(&self, g: &Planar<T>, dangle: T, dt: [T; 2]) -> [T; 3] {
        let v = Planar { angle: -g.angle, t: [T::zero(), T::zero()] }.rotate(dt);
        [v[0], v[1], dangle]
    }
}

impl LieGroup for Se2 {
    type Element<T: Real> = Planar<T>;

    fn dim(&self) -> usize {
        3
    }
    fn identity<T: Real>(&self) -> Planar<T> {
        Planar::identity()
    }
    fn compose<T: Real>(&self, a: &Planar<T>, b: &Planar<T>) -> Planar<T> {
        a.compose(b)
    }
    fn inverse<T: Real>(&self, a: &Planar<T>) -> Planar<T> {
        a.inverse()
    }
    fn pose<T: Real>(&self, g: &Planar<T>) -> (Matrix3<T>, Vector3<T>) {
        (rotation_y(g.angle), Vector3::new(g.t[0], T::zero(), g.t[1]))
    }
    fn exp<T: Real>(&self, xi: &[T]) -> Planar<T> {
        let (s1, s2, _, _) = vcoef(xi[2]);
        let jv = jmul([xi[0], xi[1]]);
        Planar { angle: xi[2], t: [xi[0] * s1 + jv[0] * s2, xi[1] * s1 + jv[1] * s2] }
    }
    fn log(&self, g: &Planar<f64>) -> Vec<f64> {
        let w = crate::real::wrap_angle(g.angle);
        let (s1, s2, _, _) = vcoef(w);
        // V = s1 I + s2 J, V⁻¹ = (s1 I − s2 J) / (s1² + s2²)
        let d = s1 * s1 + s2 * s2;
        let jt = jmul(g.t);
        vec![(s1 * g.t[0] - s2 * jt[0]) / d, (s1 * g.t[1] - s2 * jt[1]) / d, w]
    }
    fn twist<T: Real>(&self, xi: &[T]) -> (Vector3<T>, Vector3<T>) {
        (Vector3::new(xi[0], T::zero(), xi[1]), Vector3::new(T::zero(), xi[2], T::zero()))
    }
    fn coordinates_of_twist<T: Real>(&self, v: &Vector3<T>, w: &Vector3<T>) -> Vec<T> {
        vec![v.x, v.z, w.y]
    }
    /// The angle about +y of R (exact for rotations about +y) and (t_x, t_z).
    fn project<T: Real>(&self, r: &Matrix3<T>, t: &Vector3<T>) -> Planar<T> {
        Planar { angle: r[(0, 2)].atan2(r[(0, 0)]), t: [t.x, t.z] }
    }
    fn adjoint<T: Real>(&self, g: &Planar<T>, xi: &[T]) -> Vec<T> {
        let rv = g.rotate([xi[0], xi[1]]);
        let jt = jmul(g.t);
        vec![rv[0] - xi[2] * jt[0], rv[1] - xi[2] * jt[1], xi[2]]
    }
    /// Closed form ([`Se2::winding_section_velocity`]), plus Ad_{exp(−ζ)} of ω0's translation part.
    fn section_velocity<T: Real>(&self, zeta: &[T], dzeta: &[T], omega0: &[f64]) -> Vec<T> {
        let mut out = self.winding_section_velocity([zeta[0], zeta[1], zeta[2]], [dzeta[0], dzeta[1], dzeta[2]], omega0[2]).to_vec();
        if omega0[0] != 0.0 || omega0[1] != 0.0 {
            let o = [T::c(omega0[0]), T::c(omega0[1]), T::zero()];
            let e = self.exp(zeta);
            for (a, b) in out.iter_mut().zip(self.adjoint(&e.inverse(), &o)) {
                *a += b;
            }
        }
        out
    }
}

/// ω̂ (the cross-product matrix).
fn hat<T: Real>(w: &Vector3<T>) -> Matrix3<T> {
    let o = T::zero();
    Matrix3::new(o, -w.z, w.y, w.z, o, -w.x, -w.y, w.x, o)
}

/// Σ_k (−1)^k θ^{2k} · coefficient(k), k = 0..7, by Horner in θ² (the Taylor series of the
/// rotation coefficients below, used for θ² < 1/4 where the closed forms cancel).
fn alternating_series<T: Real>(theta2: T, coefficient: impl Fn(usize) -> f64) -> T {
    (0..8).rev().fold(T::zero(), |acc, k| {
        let ck = if k % 2 == 0 { coefficient(k) } else { -coefficient(k) };
        acc * theta2 + T::c(ck)
    })
}

/// 1/n! for n < 24 (the series below need n ≤ 19).
const INV_FACTORIAL: [f64; 24] = {
    let mut a = [1.0; 24];
    let mut n = 1;
    while n < 24 {
        a[n] = a[n - 1] / n as f64;
        n += 1;
    }
    a
};

/// Below this θ² the rotation coefficients come from their series (truncation < 1e-17).
const SERIES_BELOW: f64 = 0.25;

/// (sin θ/θ, (1 − cos θ)/θ², (θ − sin θ)/θ³) from θ² (series near 0, dual-safe: no √0).
pub(crate) fn rotation_coefficients<T: Real>(theta2: T) -> (T, T, T) {
    if theta2.re() < SERIES_BELOW {
        (
            alternating_series(theta2, |k| INV_FACTORIAL[2 * k + 1]),
            alternating_series(theta2, |k| INV_FACTORIAL[2 * k + 2]),
            alternating_series(theta2, |k| INV_FACTORIAL[2 * k + 3]),
        )
    } else {
        let t = theta2.sqrt();
        let (s, co) = t.sin_cos();
        (s / t, (T::one() - co) / theta2, (t - s) / (theta2 * t))
    }
}

/// ((θ² + 2 cos θ − 2)/(2θ⁴), (2θ − 3 sin θ + θ cos θ)/(2θ⁵)): the higher coefficients of SE(3)'s
/// dexp (the Q block), from θ² as above.
pub(crate) fn se3_coefficients<T: Real>(theta2: T) -> (T, T) {
    if theta2.re() < SERIES_BELOW {
        (alternating_series(theta2, |k| INV_FACTORIAL[2 * k + 4]), alternating_series(theta2, |k| (k + 1) as f64 * INV_FACTORIAL[2 * k + 5]))
    } else {
        let t = theta2.sqrt();
        let (s, co) = t.sin_cos();
        let t4 = theta2 * theta2;
        ((theta2 + co * T::c(2.0) - T::c(2.0)) / (t4 * T::c(2.0)), (t * T::c(2.0) - s * T::c(3.0) + t * co) / (t4 * t * T::c(2.0)))
    }
}

/// dexp_ω η of SO(3) (the left Jacobian): η + (1 − cos θ)/θ² ω × η + (θ − sin θ)/θ³ ω × (ω × η).
fn so3_dexp<T: Real>(w: &Vector3<T>, eta: &Vector3<T>) -> Vector3<T> {
    let (_, b, c) = rotation_coefficients(w.norm_squared());
    let we = w.cross(eta);
    eta + we * b + w.cross(&we) * c
}

/// exp of a rotation vector as a unit quaternion (dual-safe at 0).
fn quaternion_exp<T: Real>(w: &Vector3<T>) -> UnitQuaternion<T> {
    // q = (cos(θ/2), sin(θ/2)/θ · ω); sin(θ/2)/θ = ½ sinc(θ/2).
    let h = w * T::c(0.5);
    let h2 = h.norm_squared();
    let (sinc, _, _) = rotation_coefficients(h2);
    let cos = if h2.re() < 1e-6 { T::one() - h2 / T::c(2.0) + h2 * h2 / T::c(24.0) } else { h2.sqrt().cos() };
    UnitQuaternion::new_unchecked(Quaternion::new(cos, h.x * sinc, h.y * sinc, h.z * sinc))
}

/// Rotations of the world (unit quaternions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct So3;

impl LieGroup for So3 {
    type Element<T: Real> = UnitQuaternion<T>;

    fn dim(&self) -> usize {
        3
    }
    fn identity<T: Real>(&self) -> UnitQuaternion<T> {
        UnitQuaternion::identity()
    }
    fn compose<T: Real>(&self, a: &UnitQuaternion<T>, b: &UnitQuaternion<T>) -> UnitQuaternion<T> {
        a * b
    }
    fn inverse<T: Real>(&self, a: &UnitQuaternion<T>) -> UnitQuaternion<T> {
        a.inverse()
    }
    fn pose<T: Real>(&self, g: &UnitQuaternion<T>) -> (Matrix3<T>, Vector3<T>) {
        (g.to_rotation_matrix().into_inner(), Vector3::zeros())
    }
    fn exp<T: Real>(&self, xi: &[T]) -> UnitQuaternion<T> {
        quaternion_exp(&Vector3::new(xi[0], xi[1], xi[2]))
    }
    fn log(&self, g: &UnitQuaternion<f64>) -> Vec<f64> {
        let w = g.scaled_axis();
        vec![w.x, w.y, w.z]
    }
    fn twist<T: Real>(&self, xi: &[T]) -> (Vector3<T>, Vector3<T>) {
        (Vector3::zeros(), Vector3::new(xi[0], xi[1], xi[2]))
    }
    fn coordinates_of_twist<T: Real>(&self, _v: &Vector3<T>, w: &Vector3<T>) -> Vec<T> {
        vec![w.x, w.y, w.z]
    }
    fn project<T: Real>(&self, r: &Matrix3<T>, _t: &Vector3<T>) -> UnitQuaternion<T> {
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
    }
    fn dexp<T: Real>(&self, xi: &[T], eta: &[T]) -> Vec<T> {
        so3_dexp(&Vector3::new(xi[0], xi[1], xi[2]), &Vector3::new(eta[0], eta[1], eta[2])).as_slice().to_vec()
    }
}

/// Rigid motions of the world (isometries: a unit quaternion and a translation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3;

/// SE(3)'s exp as a rotation matrix and translation, by Rodrigues: R = cos θ I + a ω̂ + b ω ωᵀ and
/// t = v + b ω × v + c ω × (ω × v), with (a, b, c) = (sin θ/θ, (1 − cos θ)/θ², (θ − sin θ)/θ³)
/// ([`rotation_coefficients`]; cos θ = 1 − b θ²). The same element as [`Se3`]'s exp, without
/// the quaternion.
pub(crate) fn se3_exp_matrix<T: Real>(xi: &[T]) -> (Matrix3<T>, Vector3<T>) {
    let (v, w) = (Vector3::new(xi[0], xi[1], xi[2]), Vector3::new(xi[3], xi[4], xi[5]));
    let theta2 = w.x * w.x + w.y * w.y + w.z * w.z;
    let (a, b, c) = rotation_coefficients(theta2);
    let cos = T::one() - b * theta2;
    let (aw, bw) = (w * a, w * b);
    let r = Matrix3::new(
        cos + bw.x * w.x,
        bw.x * w.y - aw.z,
        bw.x * w.z + aw.y,
        bw.y * w.x + aw.z,
        cos + bw.y * w.y,
        bw.y * w.z - aw.x,
        bw.z * w.x - aw.y,
        bw.z * w.y + aw.x,
        cos + bw.z * w.z,
    );
    let wv = w.cross(&v);
    let t = v + wv * b + w.cross(&wv) * c;
    (r, t)
}

/// V(ω) = I + (1 − cos θ)/θ² ω̂ + (θ − sin θ)/θ³ ω̂² (the translation part of SE(3)'s exp).
fn se3_v<T: Real>(w: &Vector3<T>) -> Matrix3<T> {
    let (_, b, c) = rotation_coefficients(w.norm_squared());
    let wh = hat(w);
    Matrix3::identity() + wh * b + wh * wh * c
}

impl LieGroup for Se3 {
    type Element<T: Real> = Isometry3<T>;

    fn dim(&self) -> usize {
        6
    }
    fn identity<T: Real>(&self) -> Isometry3<T> {
        Isometry3::identity()
    }
    fn compose<T: Real>(&self, a: &Isometry3<T>, b: &Isometry3<T>) -> Isometry3<T> {
        a * b
    }
    fn inverse<T: Real>(&self, a: &Isometry3<T>) -> Isometry3<T> {
        a.inverse()
    }
    fn pose<T: Real>(&self, g: &Isometry3<T>) -> (Matrix3<T>, Vector3<T>) {
        (g.rotation.to_rotation_matrix().into_inner(), g.translation.vector)
    }
    fn exp<T: Real>(&self, xi: &[T]) -> Isometry3<T> {
        let (v, w) = (Vector3::new(xi[0], xi[1], xi[2]), Vector3::new(xi[3], xi[4], xi[5]));
        Isometry3::from_parts(Translation3::from(se3_v(&w) * v), quaternion_exp(&w))
    }
    fn log(&self, g: &Isometry3<f64>) -> Vec<f64> {
        let w = g.rotation.scaled_axis();
        let v = se3_v(&w).lu().solve(&g.translation.vector).unwrap_or_else(Vector3::zeros);
        vec![v.x, v.y, v.z, w.x, w.y, w.z]
    }
    fn twist<T: Real>(&self, xi: &[T]) -> (Vector3<T>, Vector3<T>) {
        (Vector3::new(xi[0], xi[1], xi[2]), Vector3::new(xi[3], xi[4], xi[5]))
    }
    fn coordinates_of_twist<T: Real>(&self, v: &Vector3<T>, w: &Vector3<T>) -> Vec<T> {
        vec![v.x, v.y, v.z, w.x, w.y, w.z]
    }
    fn project<T: Real>(&self, r: &Matrix3<T>, t: &Vector3<T>) -> Isometry3<T> {
        Isometry3::from_parts(Translation3::from(*t), So3.project(r, t))
    }
    /// Closed form: [J(ω) η_v + Q(v, ω) η_ω; J(ω) η_ω], J the SO(3) dexp and
    /// Q = ½V + a(WV + VW + WVW) + b(WWV + VWW − 3WVW) + c(WVWW + WWVW), V = v̂, W = ω̂ (Barfoot's
    /// left Jacobian of SE(3) in the (v, ω) order used here).
    fn dexp<T: Real>(&self, xi: &[T], eta: &[T]) -> Vec<T> {
        let (v, w) = (Vector3::new(xi[0], xi[1], xi[2]), Vector3::new(xi[3], xi[4], xi[5]));
        let (ev, ew) = (Vector3::new(eta[0], eta[1], eta[2]), Vector3::new(eta[3], eta[4], eta[5]));
        let theta2 = w.norm_squared();
        let (_, _, a) = rotation_coefficients(theta2);
        let (b, c) = se3_coefficients(theta2);
        let (vh, wh) = (hat(&v), hat(&w));
        let (wv, vw, ww) = (wh * vh, vh * wh, wh * wh);
        let wvw = wv * wh;
        let q = vh * T::c(0.5) + (wv + vw + wvw) * a + (ww * vh + vw * wh - wvw * T::c(3.0)) * b + (wvw * wh + wh * wvw) * c;
        let top = so3_dexp(&w, &ev) + q * ew;
        let bottom = so3_dexp(&w, &ew);
        vec![top.x, top.y, top.z, bottom.x, bottom.y, bottom.z]
    }
}
