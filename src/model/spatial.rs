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
        let c = p + r * com.map(T::c);
        // R I Rᵀ, symmetric: (R I) row a · R row b.
        let ri = r * ic.map(T::c);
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
