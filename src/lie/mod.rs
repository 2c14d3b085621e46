//! The symmetry groups of planar robots, as subgroups of the rigid motions of the world x–z plane.
//!
//! Conventions: an element is (angle, t) acting on world points (x, z) by p -> R(angle) p + t, with
//! R(a) = [[cos a, sin a], [-sin a, cos a]] on (x, z): rotation about +y, turning +z towards +x.
//! Lie algebra coordinates: R^1: [t] along the group's axis; R^2: [t_x, t_z]; SE(2): [v_x, v_z, w].

use crate::real::Real;
use nalgebra::{Matrix3, Vector3};

pub mod groups;
pub(crate) use groups::vcoef;
pub use groups::{LieGroup, Se2, Se3, So3, Translations};

/// A planar rigid motion (angle about +y, translation (x, z)).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Planar<T> {
    /// Rotation about +y (rad; positive turns +z towards +x).
    pub angle: T,
    /// Translation (x, z) in the world (m).
    pub t: [T; 2],
}

impl<T: Real> Planar<T> {
    /// No motion.
    pub fn identity() -> Self {
        Planar { angle: T::zero(), t: [T::zero(), T::zero()] }
    }
    /// R(angle) applied to (x, z).
    pub fn rotate(&self, v: [T; 2]) -> [T; 2] {
        let (s, c) = self.angle.sin_cos();
        [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
    }
    /// self · o (o first, then self).
    pub fn compose(&self, o: &Planar<T>) -> Planar<T> {
        let r = self.rotate(o.t);
        Planar { angle: self.angle + o.angle, t: [self.t[0] + r[0], self.t[1] + r[1]] }
    }
    /// self⁻¹.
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
    /// The value part (derivative parts of dual or jet scalars dropped).
    pub fn re(&self) -> Planar<f64> {
        Planar { angle: self.angle.re(), t: [self.t[0].re(), self.t[1].re()] }
    }
}

impl Planar<f64> {
    /// As constants of another scalar type.
    pub fn cast<T: Real>(&self) -> Planar<T> {
        Planar { angle: T::c(self.angle), t: [T::c(self.t[0]), T::c(self.t[1])] }
    }
}

/// The symmetry group G.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind")]
pub enum Group {
    /// Translations along one unit axis of the x–z plane.
    Translation1 {
        /// The unit axis (x, z).
        axis: [f64; 2],
    },
    /// Translations of the x–z plane.
    Translation2,
    /// Rigid motions of the x–z plane.
    Se2,
}

impl Group {
    /// Dimension of the group (and of its Lie-algebra coordinates).
    pub fn dim(&self) -> usize {
        match self {
            Group::Translation1 { .. } => 1,
            Group::Translation2 => 2,
            Group::Se2 => 3,
        }
    }

    /// Whether the group commutes (the translation groups).
    pub fn is_abelian(&self) -> bool {
        !matches!(self, Group::Se2)
    }

    /// Whether the group rotates (SE(2)).
    pub fn has_rotation(&self) -> bool {
        matches!(self, Group::Se2)
    }

    /// The group's name in maps and messages: "R1", "R2", "SE2".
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
            Group::Translation1 { axis } => planar_translation(&Translations::planar_axis(*axis).exp(xi)),
            Group::Translation2 => planar_translation(&Translations::planar().exp(xi)),
            Group::Se2 => Se2.exp(xi),
        }
    }

    /// Logarithm (angle wrapped to (−π, π]).
    pub fn log(&self, g: &Planar<f64>) -> Vec<f64> {
        let t = Vector3::new(g.t[0], 0.0, g.t[1]);
        match self {
            Group::Translation1 { axis } => Translations::planar_axis(*axis).log(&t),
            Group::Translation2 => Translations::planar().log(&t),
            Group::Se2 => Se2.log(g),
        }
    }

    /// The group component of a planar pose (projection of a link's world pose onto G).
    pub fn project<T: Real>(&self, pose: &Planar<T>) -> Planar<T> {
        let t = Vector3::new(pose.t[0], T::zero(), pose.t[1]);
        match self {
            Group::Translation1 { axis } => planar_translation(&Translations::planar_axis(*axis).project(&Matrix3::identity(), &t)),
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

    /// Body velocity g⁻¹ dg of a curve with derivative (angle′, t′).
    pub fn body_velocity<T: Real>(&self, g: &Planar<T>, dangle: T, dt: [T; 2]) -> Vec<T> {
        self.from_twist(Se2.body_velocity(g, dangle, dt))
    }

    /// Right-trivialized velocity dg g⁻¹ of a curve with derivative (angle′, t′).
    pub fn spatial_velocity<T: Real>(&self, g: &Planar<T>, dangle: T, dt: [T; 2]) -> Vec<T> {
        self.from_twist([dt[0] - dangle * g.t[1], dt[1] + dangle * g.t[0], dangle])
    }

    /// Adjoint action Ad_g on Lie algebra coordinates (g in the group's own subgroup).
    pub fn adjoint<T: Real>(&self, g: &Planar<T>, xi: &[T]) -> Vec<T> {
        let a = Se2.adjoint(g, &self.twist(xi));
        self.from_twist([a[0], a[1], a[2]])
    }

    /// Body velocity of s ↦ φ0(s) exp(ζ(s)), where the initial map has constant body velocity
    /// `omega0` (a winding rotation): Ω = Ad_{exp(−ζ)} ω0 + dexp_{−ζ} ζ′ ([`LieGroup::section_velocity`]).
    pub fn omega<T: Real>(&self, zeta: &[T], dzeta: &[T], omega0: &[f64]) -> Vec<T> {
        match self {
            Group::Translation1 { axis } => Translations::planar_axis(*axis).section_velocity(zeta, dzeta, omega0),
            Group::Translation2 => Translations::planar().section_velocity(zeta, dzeta, omega0),
            Group::Se2 => Se2.section_velocity(zeta, dzeta, omega0),
        }
    }
}

/// A translation of the x–z plane as a planar motion.
fn planar_translation<T: Real>(t: &Vector3<T>) -> Planar<T> {
    Planar { angle: T::zero(), t: [t.x, t.z] }
}
