//! The symmetry groups of planar robots, as subgroups of the rigid motions of the world x–z plane.
//!
//! Conventions: an element is (angle, t) acting on world points (x, z) by p -> R(angle) p + t, with
//! R(a) = [[cos a, sin a], [-sin a, cos a]] on (x, z): rotation about +y, turning +z towards +x.
//! Lie algebra coordinates: R^1: [t] along the group's axis; R^2: [t_x, t_z]; SE(2): [v_x, v_z, w].

use crate::real::Real;

pub mod groups;
pub use groups::LieGroup;

/// A planar rigid motion (angle about +y, translation (x, z)).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Planar<T> {
    pub angle: T,
    pub t: [T; 2],
}

impl<T: Real> Planar<T> {
    pub fn identity() -> Self {
        Planar { angle: T::zero(), t: [T::zero(), T::zero()] }
    }
    /// R(angle) applied to (x, z).
    pub fn rotate(&self, v: [T; 2]) -> [T; 2] {
        let (s, c) = self.angle.sin_cos();
        [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
    }
    pub fn compose(&self, o: &Planar<T>) -> Planar<T> {
        let r = self.rotate(o.t);
        Planar { angle: self.angle + o.angle, t: [self.t[0] + r[0], self.t[1] + r[1]] }
    }
    pub fn inverse(&self) -> Planar<T> {
        let inv = Planar { angle: -self.angle, t: [T::zero(), T::zero()] };
        let r = inv.rotate(self.t);
        Planar { angle: -self.angle, t: [-r[0], -r[1]] }
    }
    /// Apply to a point (x, z).
    pub fn apply(&self, p: [T; 2]) -> [T; 2] {
        let r = self.rotate(p);
        [r[0] + self.t[0], r[1] + self.t[1]]
    }
    pub fn re(&self) -> Planar<f64> {
        Planar { angle: self.angle.re(), t: [self.t[0].re(), self.t[1].re()] }
    }
}

impl Planar<f64> {
    pub fn cast<T: Real>(&self) -> Planar<T> {
        Planar { angle: T::c(self.angle), t: [T::c(self.t[0]), T::c(self.t[1])] }
    }
}

/// J = [[0, 1], [-1, 0]]: R(a) = cos a I + sin a J.
fn jmul<T: Real>(v: [T; 2]) -> [T; 2] {
    [v[1], -v[0]]
}

/// sin(w)/w, (1 - cos w)/w and their derivatives, with series near 0.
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

/// The symmetry group G.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind")]
pub enum Group {
    /// Translations along one unit axis of the x–z plane.
    Translation1 { axis: [f64; 2] },
    /// Translations of the x–z plane.
    Translation2,
    /// Rigid motions of the x–z plane.
    Se2,
}

impl Group {
    pub fn dim(&self) -> usize {
        match self {
            Group::Translation1 { .. } => 1,
            Group::Translation2 => 2,
            Group::Se2 => 3,
        }
    }

    pub fn is_abelian(&self) -> bool {
        !matches!(self, Group::Se2)
    }

    pub fn has_rotation(&self) -> bool {
        matches!(self, Group::Se2)
    }

    pub fn name(&self) -> &'static str {
        match self {
            Group::Translation1 { .. } => "R1",
            Group::Translation2 => "R2",
            Group::Se2 => "SE2",
        }
    }

    /// Dimension of the translation part.
    pub fn translation_dim(&self) -> usize {
        match self {
            Group::Translation1 { .. } => 1,
            _ => 2,
        }
    }

    /// Exponential map from Lie algebra coordinates.
    pub fn exp<T: Real>(&self, xi: &[T]) -> Planar<T> {
        match self {
            Group::Translation1 { axis } => Planar { angle: T::zero(), t: [xi[0] * T::c(axis[0]), xi[0] * T::c(axis[1])] },
            Group::Translation2 => Planar { angle: T::zero(), t: [xi[0], xi[1]] },
            Group::Se2 => {
                let (s1, s2, _, _) = vcoef(xi[2]);
                let v = [xi[0], xi[1]];
                let jv = jmul(v);
                Planar { angle: xi[2], t: [v[0] * s1 + jv[0] * s2, v[1] * s1 + jv[1] * s2] }
            }
        }
    }

    /// Logarithm (angle wrapped to (-pi, pi]).
    pub fn log(&self, g: &Planar<f64>) -> Vec<f64> {
        match self {
            Group::Translation1 { axis } => vec![g.t[0] * axis[0] + g.t[1] * axis[1]],
            Group::Translation2 => vec![g.t[0], g.t[1]],
            Group::Se2 => {
                let w = crate::real::wrap_angle(g.angle);
                let (s1, s2, _, _) = vcoef(w);
                // V = s1 I + s2 J, V^-1 = (s1 I - s2 J) / (s1^2 + s2^2)
                let d = s1 * s1 + s2 * s2;
                let jt = jmul(g.t);
                vec![(s1 * g.t[0] - s2 * jt[0]) / d, (s1 * g.t[1] - s2 * jt[1]) / d, w]
            }
        }
    }

    /// The group component of a planar pose (projection of a link's world pose onto G).
    pub fn project<T: Real>(&self, pose: &Planar<T>) -> Planar<T> {
        match self {
            Group::Translation1 { axis } => {
                let a = [T::c(axis[0]), T::c(axis[1])];
                let u = pose.t[0] * a[0] + pose.t[1] * a[1];
                Planar { angle: T::zero(), t: [u * a[0], u * a[1]] }
            }
            Group::Translation2 => Planar { angle: T::zero(), t: pose.t },
            Group::Se2 => *pose,
        }
    }

    /// Lie algebra element as a planar twist (v_x, v_z, w).
    pub fn twist<T: Real>(&self, xi: &[T]) -> [T; 3] {
        match self {
            Group::Translation1 { axis } => [xi[0] * T::c(axis[0]), xi[0] * T::c(axis[1]), T::zero()],
            Group::Translation2 => [xi[0], xi[1], T::zero()],
            Group::Se2 => [xi[0], xi[1], xi[2]],
        }
    }

    /// Coordinates of a planar twist that lies in the Lie algebra.
    pub fn from_twist<T: Real>(&self, tw: [T; 3]) -> Vec<T> {
        match self {
            Group::Translation1 { axis } => vec![tw[0] * T::c(axis[0]) + tw[1] * T::c(axis[1])],
            Group::Translation2 => vec![tw[0], tw[1]],
            Group::Se2 => vec![tw[0], tw[1], tw[2]],
        }
    }

    /// Body velocity g^-1 dg of a curve with derivative (angle', t').
    pub fn body_velocity<T: Real>(&self, g: &Planar<T>, dangle: T, dt: [T; 2]) -> Vec<T> {
        let inv = Planar { angle: -g.angle, t: [T::zero(), T::zero()] };
        let v = inv.rotate(dt);
        self.from_twist([v[0], v[1], dangle])
    }

    /// Right-trivialized velocity dg g^-1 of a curve with derivative (angle', t').
    pub fn spatial_velocity<T: Real>(&self, g: &Planar<T>, dangle: T, dt: [T; 2]) -> Vec<T> {
        let jt = jmul(g.t);
        self.from_twist([dt[0] - dangle * jt[0], dt[1] - dangle * jt[1], dangle])
    }

    /// Adjoint action Ad_g on Lie algebra coordinates.
    pub fn adjoint<T: Real>(&self, g: &Planar<T>, xi: &[T]) -> Vec<T> {
        let tw = self.twist(xi);
        let rv = g.rotate([tw[0], tw[1]]);
        let jt = jmul(g.t);
        self.from_twist([rv[0] - tw[2] * jt[0], rv[1] - tw[2] * jt[1], tw[2]])
    }

    /// Body velocity of s -> omega0_map(s) exp(zeta(s)), where the initial map has constant body
    /// velocity `omega0` (a winding rotation): Omega = Ad_{exp(-zeta)} omega0 + dexp(zeta, zeta').
    pub fn omega<T: Real>(&self, zeta: &[T], dzeta: &[T], omega0: &[f64]) -> Vec<T> {
        match self {
            Group::Translation1 { .. } | Group::Translation2 => zeta.iter().zip(dzeta).zip(omega0).map(|((_, d), o)| *d + T::c(*o)).collect(),
            Group::Se2 => {
                let e = self.exp(zeta);
                let (s1, s2, d1, d2) = vcoef(zeta[2]);
                let v = [zeta[0], zeta[1]];
                let dv = [dzeta[0], dzeta[1]];
                let jv = jmul(v);
                let jdv = jmul(dv);
                let w1 = dzeta[2];
                // t' = V'(w) w' v + V(w) v'
                let dt = [(v[0] * d1 + jv[0] * d2) * w1 + dv[0] * s1 + jdv[0] * s2, (v[1] * d1 + jv[1] * d2) * w1 + dv[1] * s1 + jdv[1] * s2];
                let mut out = self.body_velocity(&e, w1, dt);
                if omega0.iter().any(|x| *x != 0.0) {
                    let o: Vec<T> = omega0.iter().map(|x| T::c(*x)).collect();
                    let ad = self.adjoint(&e.inverse(), &o);
                    for (a, b) in out.iter_mut().zip(ad) {
                        *a += b;
                    }
                }
                out
            }
        }
    }
}
