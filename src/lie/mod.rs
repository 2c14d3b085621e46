//! The symmetry groups, as subgroups of the rigid motions SE(3) of the world, and [`Motion`], the
//! one element type the pipeline computes with (bundle, geometry, section, map, lift): a rigid
//! motion p ↦ R p + t of the world. The planar groups are the subgroups of the world x–z plane.
//!
//! Planar conventions: an element of SE(2) is a rotation about +y by an angle (positive turns +z
//! towards +x) and a translation (x, z): R(angle) = [[cos, 0, sin], [0, 1, 0], [−sin, 0, cos]].
//! Lie-algebra coordinates: R^1: [t] along the group's axis; R^2: [t_x, t_z]; SE(2): [v_x, v_z, w];
//! R^3: [t_x, t_y, t_z]; SE(3): [v, ω] (world twist p ↦ ω × p + v).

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

/// A rigid motion of the world, p ↦ r p + t (r a rotation matrix, t in m): the element type of
/// every symmetry group in the pipeline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion<T: Real> {
    /// The rotation.
    pub r: Matrix3<T>,
    /// The translation (m).
    pub t: Vector3<T>,
}

/// a b for 3 × 3 matrices, written out: nalgebra's generic product goes through its
/// uninitialized-buffer axpy path, several times slower on dual and jet scalars (measured in the lift).
#[inline]
pub fn mul3<T: Real>(a: &Matrix3<T>, b: &Matrix3<T>) -> Matrix3<T> {
    Matrix3::from_fn(|i, j| a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)])
}

/// a v for a 3 × 3 matrix, written out (see [`mul3`]).
#[inline]
pub fn mul3v<T: Real>(a: &Matrix3<T>, v: &Vector3<T>) -> Vector3<T> {
    Vector3::from_fn(|i, _| a[(i, 0)] * v[0] + a[(i, 1)] * v[1] + a[(i, 2)] * v[2])
}

impl<T: Real> Motion<T> {
    /// No motion.
    pub fn identity() -> Self {
        Motion { r: Matrix3::identity(), t: Vector3::zeros() }
    }
    /// self · o (o first, then self).
    pub fn compose(&self, o: &Motion<T>) -> Motion<T> {
        Motion { r: mul3(&self.r, &o.r), t: mul3v(&self.r, &o.t) + self.t }
    }
    /// self · c for a constant c (its products are scalings).
    pub fn compose_const(&self, c: &Motion<f64>) -> Motion<T> {
        let r = Matrix3::from_fn(|i, j| self.r[(i, 0)].mulc(c.r[(0, j)]) + self.r[(i, 1)].mulc(c.r[(1, j)]) + self.r[(i, 2)].mulc(c.r[(2, j)]));
        let t = Vector3::from_fn(|i, _| self.r[(i, 0)].mulc(c.t[0]) + self.r[(i, 1)].mulc(c.t[1]) + self.r[(i, 2)].mulc(c.t[2]));
        Motion { r, t: t + self.t }
    }
    /// self⁻¹.
    pub fn inverse(&self) -> Motion<T> {
        let rt = self.r.transpose();
        Motion { r: rt, t: -mul3v(&rt, &self.t) }
    }
    /// Apply to a world point.
    pub fn apply(&self, p: &Vector3<T>) -> Vector3<T> {
        mul3v(&self.r, p) + self.t
    }
    /// The value part (derivative parts of dual or jet scalars dropped).
    pub fn re(&self) -> Motion<f64> {
        Motion { r: self.r.map(|x| x.re()), t: self.t.map(|x| x.re()) }
    }
    /// A planar motion (rotation about +y) as a motion of the world.
    pub fn of_planar(p: &Planar<T>) -> Motion<T> {
        let (s, c) = p.angle.sin_cos();
        let (o, z) = (T::one(), T::zero());
        Motion { r: Matrix3::new(c, z, s, z, o, z, -s, z, c), t: Vector3::new(p.t[0], z, p.t[1]) }
    }
    /// The planar part: the angle about +y of r's x–z block and (t_x, t_z) (exact for motions of
    /// the x–z plane).
    pub fn planar(&self) -> Planar<T> {
        Planar { angle: planar_angle(self.r[(0, 2)], self.r[(0, 0)]), t: [self.t.x, self.t.z] }
    }
    /// The world twist (v, ω) of a curve through this motion whose derivative is `dot`
    /// (the right-trivialized velocity ġ g⁻¹: ω̂ = ṙ rᵀ, v = ṫ − ω × t).
    pub fn spatial_velocity(&self, dot: &Motion<T>) -> (Vector3<T>, Vector3<T>) {
        let w = mul3(&dot.r, &self.r.transpose());
        let half = T::c(0.5);
        let omega = Vector3::new((w[(2, 1)] - w[(1, 2)]) * half, (w[(0, 2)] - w[(2, 0)]) * half, (w[(1, 0)] - w[(0, 1)]) * half);
        (dot.t - omega.cross(&self.t), omega)
    }
    /// The body twist (v, ω) of a curve through this motion whose derivative is `dot`
    /// (the left-trivialized velocity g⁻¹ ġ: ω̂ = rᵀ ṙ, v = rᵀ ṫ).
    pub fn body_velocity(&self, dot: &Motion<T>) -> (Vector3<T>, Vector3<T>) {
        let rt = self.r.transpose();
        let w = mul3(&rt, &dot.r);
        let half = T::c(0.5);
        (mul3v(&rt, &dot.t), Vector3::new((w[(2, 1)] - w[(1, 2)]) * half, (w[(0, 2)] - w[(2, 0)]) * half, (w[(1, 0)] - w[(0, 1)]) * half))
    }
}

impl Motion<f64> {
    /// self · o for a motion o in any scalar, self constant (its products are scalings).
    pub fn const_compose<T: Real>(&self, o: &Motion<T>) -> Motion<T> {
        let r = Matrix3::from_fn(|i, j| o.r[(0, j)].mulc(self.r[(i, 0)]) + o.r[(1, j)].mulc(self.r[(i, 1)]) + o.r[(2, j)].mulc(self.r[(i, 2)]));
        let t = Vector3::from_fn(|i, _| o.t[0].mulc(self.r[(i, 0)]) + o.t[1].mulc(self.r[(i, 1)]) + o.t[2].mulc(self.r[(i, 2)]) + T::c(self.t[i]));
        Motion { r, t }
    }
    /// The angle (rad, in [0, π]) of the rotation between this motion's and `o`'s orientation.
    pub fn angle_to(&self, o: &Motion<f64>) -> f64 {
        let d = self.r.transpose() * o.r;
        let axis = Vector3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)]);
        (0.5 * axis.norm()).atan2(0.5 * (d.trace() - 1.0))
    }
    /// As constants of another scalar type.
    pub fn cast<T: Real>(&self) -> Motion<T> {
        Motion { r: self.r.map(T::c), t: self.t.map(T::c) }
    }
    /// The rotation as a unit quaternion [qx, qy, qz, qw].
    pub fn quaternion(&self) -> [f64; 4] {
        let q = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(self.r));
        [q.i, q.j, q.k, q.w]
    }
}

/// A motion in a map file: a planar motion as `{angle, t: [x, z]}` (the form maps of planar robots
/// have always had), any other as `{rotation: [qx, qy, qz, qw], translation: [x, y, z]}`.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
enum MotionFile {
    Planar { angle: f64, t: [f64; 2] },
    Spatial { rotation: [f64; 4], translation: [f64; 3] },
}

impl serde::Serialize for Motion<f64> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let r = &self.r;
        let planar = r[(1, 1)] == 1.0 && r[(0, 1)] == 0.0 && r[(1, 0)] == 0.0 && r[(1, 2)] == 0.0 && r[(2, 1)] == 0.0 && self.t.y == 0.0;
        // Zeros in row and column y, r_yy = 1 and t_y = 0: a motion of the x–z plane (its x–z block
        // is then a plane rotation, given by its angle).
        let p = self.planar();
        if planar {
            MotionFile::Planar { angle: p.angle, t: p.t }.serialize(s)
        } else {
            MotionFile::Spatial { rotation: self.quaternion(), translation: [self.t.x, self.t.y, self.t.z] }.serialize(s)
        }
    }
}

impl<'de> serde::Deserialize<'de> for Motion<f64> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(match MotionFile::deserialize(d)? {
            MotionFile::Planar { angle, t } => Motion::of_planar(&Planar { angle, t }),
            MotionFile::Spatial { rotation: q, translation: t } => {
                let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
                if !(n > 0.5 && n < 2.0) {
                    return Err(serde::de::Error::custom(format!("rotation {q:?} is not a unit quaternion")));
                }
                let u = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
                Motion { r: u.to_rotation_matrix().into_inner(), t: Vector3::from(t) }
            }
        })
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
    /// Translations of space.
    Translation3,
    /// Rigid motions of space.
    Se3,
}

impl Group {
    /// Dimension of the group (and of its Lie algebra coordinates).
    pub fn dim(&self) -> usize {
        match self {
            Group::Translation1 { .. } => 1,
            Group::Translation2 => 2,
            Group::Se2 | Group::Translation3 => 3,
            Group::Se3 => 6,
        }
    }

    /// Whether the group commutes (the translation groups).
    pub fn is_abelian(&self) -> bool {
        !self.has_rotation()
    }

    /// Whether the group rotates (SE(2), SE(3)).
    pub fn has_rotation(&self) -> bool {
        matches!(self, Group::Se2 | Group::Se3)
    }

    /// Whether the group is a subgroup of the motions of the world x–z plane.
    pub fn is_planar(&self) -> bool {
        !matches!(self, Group::Translation3 | Group::Se3)
    }

    /// The group's name in maps and messages: "R1", "R2", "SE2", "R3", "SE3".
    pub fn name(&self) -> &'static str {
        match self {
            Group::Translation1 { .. } => "R1",
            Group::Translation2 => "R2",
            Group::Se2 => "SE2",
            Group::Translation3 => "R3",
            Group::Se3 => "SE3",
        }
    }

    /// Dimension of the translation part.
    pub fn translation_dim(&self) -> usize {
        match self {
            Group::Translation1 { .. } => 1,
            Group::Translation2 | Group::Se2 => 2,
            Group::Translation3 | Group::Se3 => 3,
        }
    }

    /// The translation subgroup's implementation (every group's translations).
    fn translations(&self) -> Translations {
        match self {
            Group::Translation1 { axis } => Translations::planar_axis(*axis),
            Group::Translation2 | Group::Se2 => Translations::planar(),
            Group::Translation3 | Group::Se3 => Translations::spatial(),
        }
    }

    /// Exponential map from Lie algebra coordinates.
    pub fn exp<T: Real>(&self, xi: &[T]) -> Motion<T> {
        match self {
            Group::Se2 => Motion::of_planar(&Se2.exp(xi)),
            Group::Se3 => {
                let (r, t) = groups::se3_exp_matrix(xi);
                Motion { r, t }
            }
            _ => Motion { r: Matrix3::identity(), t: self.translations().exp(xi) },
        }
    }

    /// Logarithm (rotation angles in (−π, π]).
    pub fn log(&self, g: &Motion<f64>) -> Vec<f64> {
        match self {
            Group::Se2 => Se2.log(&g.planar()),
            Group::Se3 => Se3.log(&Se3.project(&g.r, &g.t)),
            _ => self.translations().log(&g.t),
        }
    }

    /// The group component of a world pose (a link's pose projected onto G): SE(3): the pose;
    /// SE(2): the angle about +y of its x–z block and (t_x, t_z); translations: t along the axes.
    pub fn project<T: Real>(&self, pose: &Motion<T>) -> Motion<T> {
        match self {
            Group::Se3 => *pose,
            Group::Se2 => Motion::of_planar(&pose.planar()),
            _ => Motion { r: Matrix3::identity(), t: self.translations().project(&pose.r, &pose.t) },
        }
    }

    /// Lie algebra coordinates as a world twist (v, ω).
    pub fn twist<T: Real>(&self, xi: &[T]) -> (Vector3<T>, Vector3<T>) {
        match self {
            Group::Se2 => Se2.twist(xi),
            Group::Se3 => Se3.twist(xi),
            _ => self.translations().twist(xi),
        }
    }

    /// Coordinates of a world twist (v, ω) in the Lie algebra (its projection otherwise).
    pub fn from_twist<T: Real>(&self, v: &Vector3<T>, w: &Vector3<T>) -> Vec<T> {
        match self {
            Group::Se2 => Se2.coordinates_of_twist(v, w),
            Group::Se3 => Se3.coordinates_of_twist(v, w),
            _ => self.translations().coordinates_of_twist(v, w),
        }
    }

    /// Right-trivialized velocity ġ g⁻¹ of a curve through `g` with derivative `dot`, in
    /// Lie algebra coordinates.
    pub fn spatial_velocity<T: Real>(&self, g: &Motion<T>, dot: &Motion<T>) -> Vec<T> {
        let (v, w) = g.spatial_velocity(dot);
        self.from_twist(&v, &w)
    }

    /// Body velocity g⁻¹ ġ of a curve through `g` with derivative `dot`, in Lie algebra
    /// coordinates.
    pub fn body_velocity<T: Real>(&self, g: &Motion<T>, dot: &Motion<T>) -> Vec<T> {
        let (v, w) = g.body_velocity(dot);
        self.from_twist(&v, &w)
    }

    /// Adjoint action Ad_g on Lie algebra coordinates (g in the group).
    pub fn adjoint<T: Real>(&self, g: &Motion<T>, xi: &[T]) -> Vec<T> {
        let (v, w) = self.twist(xi);
        let rw = g.r * w;
        self.from_twist(&(g.r * v + g.t.cross(&rw)), &rw)
    }

    /// Body velocity of s ↦ φ0(s) exp(ζ(s)), where the initial map has constant body velocity
    /// `omega0` (a winding rotation): Ω = Ad_{exp(−ζ)} ω0 + dexp_{−ζ} ζ′ ([`LieGroup::section_velocity`]).
    pub fn omega<T: Real>(&self, zeta: &[T], dzeta: &[T], omega0: &[f64]) -> Vec<T> {
        match self {
            Group::Se2 => Se2.section_velocity(zeta, dzeta, omega0),
            Group::Se3 => Se3.section_velocity(zeta, dzeta, omega0),
            _ => self.translations().section_velocity(zeta, dzeta, omega0),
        }
    }
}

/// atan2(y, x) whose derivative parts stay finite where x = 0: dual numbers differentiate atan2
/// as atan(y / x), so where |y| > |x| the angle is π/2 − atan(x / y) plus the right constant.
fn planar_angle<T: Real>(y: T, x: T) -> T {
    if x.re().abs() >= y.re().abs() {
        return y.atan2(x);
    }
    let g = -(x / y).atan();
    g + T::c(y.re().atan2(x.re()) - g.re())
}
