//! Spatial algebra in the world frame at the world origin, angular part first: motion and force
//! cross products, and rigid-body inertias stored as (mass, first moment, rotational inertia about
//! the origin) so that sums of inertias and inertia × motion cost a few 3-vector operations.

use crate::real::Real;
use nalgebra::{Matrix3, Vector3, Vector6};

#[inline]
pub fn top<T: Real>(v: &Vector6<T>) -> Vector3<T> {
    Vector3::new(v[0], v[1], v[2])
}

#[inline]
pub fn bottom<T: Real>(v: &Vector6<T>) -> Vector3<T> {
    Vector3::new(v[3], v[4], v[5])
}

#[inline]
pub fn join<T: Real>(a: &Vector3<T>, b: &Vector3<T>) -> Vector6<T> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Motion cross product v ×ₘ w (the derivative of a motion vector w carried by a body moving
/// with twist v).
#[inline]
pub fn cross_motion<T: Real>(v: &Vector6<T>, w: &Vector6<T>) -> Vector6<T> {
    let (a, b, c, d) = (top(v), bottom(v), top(w), bottom(w));
    join(&a.cross(&c), &(a.cross(&d) + b.cross(&c)))
}

/// Force cross product v ×* f of a twist and a wrench (moment first).
#[inline]
pub fn cross_force<T: Real>(v: &Vector6<T>, f: &Vector6<T>) -> Vector6<T> {
    let (a, b, n, l) = (top(v), bottom(v), top(f), bottom(f));
    join(&(a.cross(&n) + b.cross(&l)), &a.cross(&l))
}

/// A rigid-body inertia about the world origin: mass m, first moment h = m c (c the centre of
/// mass) and rotational inertia about the origin I_o = I_c − m [c]×² (world axes).
#[derive(Clone, Copy, Debug)]
pub struct Inertia<T: Real> {
    pub m: T,
    pub h: Vector3<T>,
    pub i: Matrix3<T>,
}

impl<T: Real> Inertia<T> {
    pub fn zero() -> Self {
        Inertia { m: T::zero(), h: Vector3::zeros(), i: Matrix3::zeros() }
    }

    /// The inertia of mass `m` with centre `c` and rotational inertia `ic` about it (world axes).
    pub fn from_com(m: T, c: &Vector3<T>, ic: &Matrix3<T>) -> Self {
        let h = c * m;
        // I_o = I_c − m [c]×² = I_c + (|c|² 1 − c cᵀ) m, symmetric.
        let cc = h.dot(c);
        let mut i = *ic;
        for a in 0..3 {
            i[(a, a)] += cc;
            for b in 0..=a {
                let v = i[(a, b)] - h[a] * c[b];
                i[(a, b)] = v;
                i[(b, a)] = v;
            }
        }
        Inertia { m, h, i }
    }

    /// The inertia of a link of mass `m`, centre `com` and rotational inertia `ic` (about the
    /// centre, link axes) at world pose (r, p).
    pub fn of_link(m: f64, com: &Vector3<f64>, ic: &Matrix3<f64>, r: &Matrix3<T>, p: &Vector3<T>) -> Self {
        let c = p + mul_cv(r, com);
        // R I Rᵀ, symmetric: (R I) row a · R row b.
        let ri = mul_cm(r, ic);
        let mut iw = Matrix3::zeros();
        for a in 0..3 {
            for b in 0..=a {
                let v = ri.row(a).dot(&r.row(b));
                iw[(a, b)] = v;
                iw[(b, a)] = v;
            }
        }
        Self::from_com(T::c(m), &c, &iw)
    }

    /// The momentum I v of twist v (angular momentum about the origin first).
    #[inline]
    pub fn apply(&self, v: &Vector6<T>) -> Vector6<T> {
        let (w, u) = (top(v), bottom(v));
        join(&(self.i * w + self.h.cross(&u)), &(u * self.m + w.cross(&self.h)))
    }

    pub fn add(&mut self, o: &Self) {
        self.m += o.m;
        self.h += o.h;
        self.i += o.i;
    }
}

/// Constant matrix times vector, m v.
#[inline]
pub fn cmul<T: Real>(m: &Matrix3<f64>, v: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        v.x.mulc(m[(0, 0)]) + v.y.mulc(m[(0, 1)]) + v.z.mulc(m[(0, 2)]),
        v.x.mulc(m[(1, 0)]) + v.y.mulc(m[(1, 1)]) + v.z.mulc(m[(1, 2)]),
        v.x.mulc(m[(2, 0)]) + v.y.mulc(m[(2, 1)]) + v.z.mulc(m[(2, 2)]),
    )
}

/// Transposed constant matrix times vector, mᵀ v.
#[inline]
pub fn cmul_t<T: Real>(m: &Matrix3<f64>, v: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        v.x.mulc(m[(0, 0)]) + v.y.mulc(m[(1, 0)]) + v.z.mulc(m[(2, 0)]),
        v.x.mulc(m[(0, 1)]) + v.y.mulc(m[(1, 1)]) + v.z.mulc(m[(2, 1)]),
        v.x.mulc(m[(0, 2)]) + v.y.mulc(m[(1, 2)]) + v.z.mulc(m[(2, 2)]),
    )
}

/// Matrix times constant vector, r v.
#[inline]
pub fn mul_cv<T: Real>(r: &Matrix3<T>, v: &Vector3<f64>) -> Vector3<T> {
    Vector3::new(
        r[(0, 0)].mulc(v.x) + r[(0, 1)].mulc(v.y) + r[(0, 2)].mulc(v.z),
        r[(1, 0)].mulc(v.x) + r[(1, 1)].mulc(v.y) + r[(1, 2)].mulc(v.z),
        r[(2, 0)].mulc(v.x) + r[(2, 1)].mulc(v.y) + r[(2, 2)].mulc(v.z),
    )
}

/// Matrix times constant matrix, r m.
#[inline]
pub fn mul_cm<T: Real>(r: &Matrix3<T>, m: &Matrix3<f64>) -> Matrix3<T> {
    let mut out = Matrix3::zeros();
    for c in 0..3 {
        out.set_column(c, &mul_cv(r, &m.column(c).into_owned()));
    }
    out
}

/// Constant matrix times matrix, m r.
#[inline]
pub fn cmul_m<T: Real>(m: &Matrix3<f64>, r: &Matrix3<T>) -> Matrix3<T> {
    let mut out = Matrix3::zeros();
    for c in 0..3 {
        out.set_column(c, &cmul(m, &r.column(c).into_owned()));
    }
    out
}

/// Cross product a × b with a constant `a`.
#[inline]
pub fn ccross<T: Real>(a: &Vector3<f64>, b: &Vector3<T>) -> Vector3<T> {
    Vector3::new(b.z.mulc(a.y) - b.y.mulc(a.z), b.x.mulc(a.z) - b.z.mulc(a.x), b.y.mulc(a.x) - b.x.mulc(a.y))
}

/// A constant vector scaled by a scalar, v t.
#[inline]
pub fn cscale<T: Real>(v: &Vector3<f64>, t: T) -> Vector3<T> {
    Vector3::new(t.mulc(v.x), t.mulc(v.y), t.mulc(v.z))
}

/// A unit joint axis: a signed coordinate axis ±e_i (most URDF joints) or a general one.
#[derive(Clone, Copy, Debug)]
pub enum Axis {
    /// sign · e_i.
    Coordinate(usize, f64),
    General(Vector3<f64>),
}

impl Axis {
    #[inline]
    pub fn of(a: &Vector3<f64>) -> Axis {
        match (a.x != 0.0, a.y != 0.0, a.z != 0.0) {
            (true, false, false) => Axis::Coordinate(0, a.x.signum()),
            (false, true, false) => Axis::Coordinate(1, a.y.signum()),
            (false, false, true) => Axis::Coordinate(2, a.z.signum()),
            _ => Axis::General(*a),
        }
    }

    /// axis · t.
    #[inline]
    pub fn times<T: Real>(&self, t: T) -> Vector3<T> {
        match *self {
            Axis::Coordinate(i, s) => {
                let mut v = Vector3::zeros();
                v[i] = if s > 0.0 { t } else { -t };
                v
            }
            Axis::General(a) => cscale(&a, t),
        }
    }

    /// axis · x.
    #[inline]
    pub fn dot<T: Real>(&self, x: &Vector3<T>) -> T {
        match *self {
            Axis::Coordinate(i, s) => {
                if s > 0.0 {
                    x[i]
                } else {
                    -x[i]
                }
            }
            Axis::General(a) => x.x.mulc(a.x) + x.y.mulc(a.y) + x.z.mulc(a.z),
        }
    }

    /// x × (axis · t).
    #[inline]
    pub fn cross_times<T: Real>(&self, x: &Vector3<T>, t: T) -> Vector3<T> {
        match *self {
            Axis::Coordinate(i, s) => {
                // x × e_i = x_b e_a − x_a e_b, (i, a, b) cyclic.
                let (a, b) = ((i + 1) % 3, (i + 2) % 3);
                let t = if s > 0.0 { t } else { -t };
                let mut v = Vector3::zeros();
                v[a] = x[b] * t;
                v[b] = -(x[a] * t);
                v
            }
            Axis::General(a) => -ccross(&a, x) * t,
        }
    }
}

/// A planar rotation Rot(e_i, φ) given by (i, sin φ, cos φ): it takes e_a to c e_a + s e_b and
/// e_b to −s e_a + c e_b, (i, a, b) cyclic.
#[derive(Clone, Copy, Debug)]
pub struct AxisRotation<T: Real> {
    pub i: usize,
    pub s: T,
    pub c: T,
}

impl<T: Real> AxisRotation<T> {
    /// The rotation matrix.
    pub fn matrix(&self) -> Matrix3<T> {
        let (a, b) = ((self.i + 1) % 3, (self.i + 2) % 3);
        let mut m = Matrix3::zeros();
        m[(self.i, self.i)] = T::one();
        m[(a, a)] = self.c;
        m[(b, b)] = self.c;
        m[(b, a)] = self.s;
        m[(a, b)] = -self.s;
        m
    }

    /// The rotation read back from its matrix (entries (a, a) and (b, a)).
    #[inline]
    pub fn from_matrix(i: usize, m: &Matrix3<T>) -> Self {
        let (a, b) = ((i + 1) % 3, (i + 2) % 3);
        AxisRotation { i, s: m[(b, a)], c: m[(a, a)] }
    }

    /// R u.
    #[inline]
    pub fn apply(&self, u: &Vector3<T>) -> Vector3<T> {
        let (a, b) = ((self.i + 1) % 3, (self.i + 2) % 3);
        let mut v = *u;
        v[a] = self.c * u[a] - self.s * u[b];
        v[b] = self.s * u[a] + self.c * u[b];
        v
    }

    /// Rᵀ u.
    #[inline]
    pub fn apply_t(&self, u: &Vector3<T>) -> Vector3<T> {
        let (a, b) = ((self.i + 1) % 3, (self.i + 2) % 3);
        let mut v = *u;
        v[a] = self.c * u[a] + self.s * u[b];
        v[b] = self.c * u[b] - self.s * u[a];
        v
    }

    /// Rᵀ x for a constant x.
    #[inline]
    pub fn apply_t_c(&self, x: &Vector3<f64>) -> Vector3<T> {
        let (a, b) = ((self.i + 1) % 3, (self.i + 2) % 3);
        let mut v = Vector3::zeros();
        v[self.i] = T::c(x[self.i]);
        v[a] = self.c.mulc(x[a]) + self.s.mulc(x[b]);
        v[b] = self.c.mulc(x[b]) - self.s.mulc(x[a]);
        v
    }

    /// r R (columns a and b of r mixed).
    #[inline]
    pub fn right_of(&self, r: &Matrix3<T>) -> Matrix3<T> {
        let (a, b) = ((self.i + 1) % 3, (self.i + 2) % 3);
        let (ca, cb) = (r.column(a).into_owned(), r.column(b).into_owned());
        let mut out = *r;
        out.set_column(a, &(ca * self.c + cb * self.s));
        out.set_column(b, &(cb * self.c - ca * self.s));
        out
    }

    /// R r (rows a and b of r mixed).
    #[inline]
    pub fn left_of(&self, r: &Matrix3<T>) -> Matrix3<T> {
        let mut out = *r;
        for k in 0..3 {
            out.set_column(k, &self.apply(&r.column(k).into_owned()));
        }
        out
    }
}

impl Inertia<f64> {
    /// The momentum I v of a twist v on any scalar, with this constant inertia.
    #[inline]
    pub fn apply_to<T: Real>(&self, v: &Vector6<T>) -> Vector6<T> {
        let (w, u) = (top(v), bottom(v));
        let i = &self.i;
        // Most link inertias are diagonal about the link origin, many links have their centre there.
        let iw = if i[(0, 1)] == 0.0 && i[(0, 2)] == 0.0 && i[(1, 2)] == 0.0 && i[(1, 0)] == 0.0 && i[(2, 0)] == 0.0 && i[(2, 1)] == 0.0 {
            Vector3::new(w.x.mulc(i[(0, 0)]), w.y.mulc(i[(1, 1)]), w.z.mulc(i[(2, 2)]))
        } else {
            cmul(i, &w)
        };
        let mu = u.map(|x| x.mulc(self.m));
        if self.h == Vector3::zeros() { join(&iw, &mu) } else { join(&(iw + ccross(&self.h, &u)), &(mu - ccross(&self.h, &w))) }
    }
}
