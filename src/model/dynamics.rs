//! Kinematics and dynamics on the tree, generic over the scalar: forward kinematics, point and
//! angular Jacobians, the mass matrix by the composite rigid body algorithm, and the gravity
//! potential. Spatial quantities are expressed in the world frame at the world origin, angular part
//! first (Featherstone's ordering).

use super::{JointKind, Model};
use crate::real::Real;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3, Vector6};

/// Result of forward kinematics (the mutable "data" beside the immutable model).
#[derive(Clone, Debug)]
pub struct Kinematics<T: Real> {
    /// World rotation and position of every link frame.
    pub rot: Vec<Matrix3<T>>,
    pub pos: Vec<Vector3<T>>,
    /// For every coordinate: its joint axis and joint origin in the world.
    pub axis: Vec<Vector3<T>>,
    pub origin: Vec<Vector3<T>>,
}

fn cast3<T: Real>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(T::c)
}

fn castv<T: Real>(v: &Vector3<f64>) -> Vector3<T> {
    v.map(T::c)
}

/// Rotation by `angle` about the unit `axis` (Rodrigues).
pub fn axis_angle<T: Real>(axis: &Vector3<f64>, angle: T) -> Matrix3<T> {
    let (s, c) = (angle.sin(), angle.cos());
    let k = castv::<T>(axis);
    let kx = Matrix3::new(T::zero(), -k.z, k.y, k.z, T::zero(), -k.x, -k.y, k.x, T::zero());
    Matrix3::identity() + kx * s + kx * kx * (T::one() - c)
}

fn skew<T: Real>(v: &Vector3<T>) -> Matrix3<T> {
    Matrix3::new(T::zero(), -v.z, v.y, v.z, T::zero(), -v.x, -v.y, v.x, T::zero())
}

impl Model {
    /// Forward kinematics at configuration `q` (length `nq()`).
    pub fn kinematics<T: Real>(&self, q: &[T]) -> Kinematics<T> {
        let n = self.links.len();
        let mut rot = Vec::with_capacity(n);
        let mut pos = Vec::with_capacity(n);
        let mut axis = vec![Vector3::zeros(); self.nq()];
        let mut origin = vec![Vector3::zeros(); self.nq()];
        rot.push(Matrix3::identity());
        pos.push(Vector3::zeros());
        for li in 1..n {
            let Some(ji) = self.links[li].parent_joint else {
                rot.push(Matrix3::identity());
                pos.push(Vector3::zeros());
                continue;
            };
            let j = &self.joints[ji];
            let rj = rot[j.parent] * cast3::<T>(&j.origin_rot);
            let pj = pos[j.parent] + rot[j.parent] * castv::<T>(&j.origin_pos);
            let (r, p) = match (j.kind, j.coord) {
                (JointKind::Revolute | JointKind::Continuous, Some(c)) => {
                    axis[c] = rj * castv::<T>(&j.axis);
                    origin[c] = pj;
                    (rj * axis_angle(&j.axis, q[c]), pj)
                }
                (JointKind::Prismatic, Some(c)) => {
                    axis[c] = rj * castv::<T>(&j.axis);
                    origin[c] = pj;
                    (rj, pj + axis[c] * q[c])
                }
                _ => (rj, pj),
            };
            rot.push(r);
            pos.push(p);
        }
        Kinematics { rot, pos, axis, origin }
    }

    /// World pose of one link, walking up the tree only (no allocation).
    pub fn link_pose<T: Real>(&self, q: &[T], link: usize) -> (Matrix3<T>, Vector3<T>) {
        let mut r = Matrix3::<T>::identity();
        let mut p = Vector3::<T>::zeros();
        let mut li = link;
        // Compose from the link upwards: X_world_link = X_1 X_2 ... X_k.
        while let Some(ji) = self.links[li].parent_joint {
            let j = &self.joints[ji];
            let (rm, pm) = match (j.kind, j.coord) {
                (JointKind::Revolute | JointKind::Continuous, Some(c)) => (axis_angle(&j.axis, q[c]), Vector3::zeros()),
                (JointKind::Prismatic, Some(c)) => (Matrix3::identity(), castv::<T>(&j.axis) * q[c]),
                _ => (Matrix3::identity(), Vector3::zeros()),
            };
            let ro = cast3::<T>(&j.origin_rot);
            // X_joint = (Ro, po) * (Rm, pm)
            let rj = ro * rm;
            let pj = castv::<T>(&j.origin_pos) + ro * pm;
            p = pj + rj * p;
            r = rj * r;
            li = j.parent;
        }
        (r, p)
    }

    /// Spatial motion subspace (world frame, at the world origin) of coordinate `c`.
    fn motion_subspace<T: Real>(&self, kin: &Kinematics<T>, c: usize) -> Vector6<T> {
        let a = kin.axis[c];
        match self.coord_kind(c) {
            JointKind::Prismatic => Vector6::new(T::zero(), T::zero(), T::zero(), a.x, a.y, a.z),
            _ => {
                let v = kin.origin[c].cross(&a);
                Vector6::new(a.x, a.y, a.z, v.x, v.y, v.z)
            }
        }
    }

    /// Spatial inertia of a link about the world origin, in world coordinates.
    fn spatial_inertia<T: Real>(&self, kin: &Kinematics<T>, li: usize) -> Matrix6<T> {
        let l = &self.links[li];
        if l.mass == 0.0 && l.inertia == Matrix3::zeros() {
            return Matrix6::zeros(); // a massless frame (common: sensor, tool and world links)
        }
        let m = T::c(l.mass);
        let r = kin.rot[li];
        let c = kin.pos[li] + r * castv::<T>(&l.com);
        let ic = r * cast3::<T>(&l.inertia) * r.transpose();
        let cx = skew(&c);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&(ic + cx * cx.transpose() * m));
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(cx * m));
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(cx.transpose() * m));
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * m));
        out
    }

    /// Mass matrix M(q) by the composite rigid body algorithm: composite inertias accumulated from
    /// the leaves, M_ij = S_i^T I^c_i S_j for j on the path to i.
    pub fn mass_matrix<T: Real>(&self, kin: &Kinematics<T>) -> DMatrix<T> {
        let n = self.nq();
        let nl = self.links.len();
        let mut composite: Vec<Matrix6<T>> = (0..nl).map(|li| self.spatial_inertia(kin, li)).collect();
        for li in (1..nl).rev() {
            if let Some(ji) = self.links[li].parent_joint {
                let p = self.joints[ji].parent;
                let add = composite[li];
                composite[p] += add;
            }
        }
        let s: Vec<Vector6<T>> = (0..n).map(|c| self.motion_subspace(kin, c)).collect();
        let mut m = DMatrix::zeros(n, n);
        for c in 0..n {
            let child = self.joints[self.coords[c]].child;
            let f = composite[child] * s[c];
            for &a in &self.support[child] {
                let v = s[a].dot(&f);
                m[(c, a)] = v;
                m[(a, c)] = v;
            }
        }
        m
    }

    /// Linear-velocity Jacobian (3 x nq, world frame) of a point given in a link's frame.
    pub fn point_jacobian<T: Real>(&self, kin: &Kinematics<T>, link: usize, point: &Vector3<f64>) -> DMatrix<T> {
        let p = kin.pos[link] + kin.rot[link] * castv::<T>(point);
        let mut j = DMatrix::zeros(3, self.nq());
        for &c in &self.support[link] {
            let col = match self.coord_kind(c) {
                JointKind::Prismatic => kin.axis[c],
                _ => kin.axis[c].cross(&(p - kin.origin[c])),
            };
            j.fixed_view_mut::<3, 1>(0, c).copy_from(&col);
        }
        j
    }

    /// Angular-velocity Jacobian (3 x nq, world frame) of a link.
    pub fn angular_jacobian<T: Real>(&self, kin: &Kinematics<T>, link: usize) -> DMatrix<T> {
        let mut j = DMatrix::zeros(3, self.nq());
        for &c in &self.support[link] {
            if self.coord_kind(c) != JointKind::Prismatic {
                j.fixed_view_mut::<3, 1>(0, c).copy_from(&kin.axis[c]);
            }
        }
        j
    }

    /// World position of the system centre of mass.
    pub fn com<T: Real>(&self, kin: &Kinematics<T>) -> Vector3<T> {
        let mut acc = Vector3::zeros();
        for (li, l) in self.links.iter().enumerate() {
            acc += (kin.pos[li] + kin.rot[li] * castv::<T>(&l.com)) * T::c(l.mass);
        }
        acc / T::c(self.total_mass())
    }

    /// Total linear-momentum Jacobian sum_i m_i J_com,i (3 x nq): momentum = this * qdot.
    pub fn momentum_jacobian<T: Real>(&self, kin: &Kinematics<T>) -> DMatrix<T> {
        let mut acc = DMatrix::zeros(3, self.nq());
        for (li, l) in self.links.iter().enumerate() {
            if l.mass > 0.0 {
                acc += self.point_jacobian(kin, li, &l.com) * T::c(l.mass);
            }
        }
        acc
    }

    /// Gravity potential P(q) = - sum_i m_i g . c_i (J), with `g` the world gravity vector.
    pub fn potential<T: Real>(&self, kin: &Kinematics<T>, g: &Vector3<f64>) -> T {
        self.com(kin).dot(&castv::<T>(g)) * T::c(-self.total_mass())
    }

    /// Generalized gravity force dP/dq = - (sum_i m_i J_com,i)^T g.
    pub fn gravity_force<T: Real>(&self, kin: &Kinematics<T>, g: &Vector3<f64>) -> DVector<T> {
        -(self.momentum_jacobian(kin).transpose() * castv::<T>(g))
    }
}

/// Motion cross product v ×ₘ w of spatial vectors (angular first).
fn cross_motion<T: Real>(v: &Vector6<T>, w: &Vector6<T>) -> Vector6<T> {
    let (a, b) = (v.fixed_rows::<3>(0).into_owned(), v.fixed_rows::<3>(3).into_owned());
    let (c, d) = (w.fixed_rows::<3>(0).into_owned(), w.fixed_rows::<3>(3).into_owned());
    let top = a.cross(&c);
    let bottom = a.cross(&d) + b.cross(&c);
    Vector6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
}

/// Force cross product v ×* f of a spatial velocity and a spatial force (moment first).
fn cross_force<T: Real>(v: &Vector6<T>, f: &Vector6<T>) -> Vector6<T> {
    let (a, b) = (v.fixed_rows::<3>(0).into_owned(), v.fixed_rows::<3>(3).into_owned());
    let (n, l) = (f.fixed_rows::<3>(0).into_owned(), f.fixed_rows::<3>(3).into_owned());
    let top = a.cross(&n) + b.cross(&l);
    let bottom = a.cross(&l);
    Vector6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
}

impl Model {
    /// Inverse dynamics by the recursive Newton–Euler algorithm (world frame at the origin):
    /// τ = M(q) q̈ + c(q, q̇) + ∂P/∂q, the generalized forces that produce `qdd` at (q, `qd`) under
    /// gravity `g` (world, m/s²). Units: N for prismatic, N m for revolute coordinates.
    pub fn inverse_dynamics<T: Real>(&self, kin: &Kinematics<T>, qd: &[T], qdd: &[T], g: &Vector3<f64>) -> DVector<T> {
        let nl = self.links.len();
        let mut v = vec![Vector6::<T>::zeros(); nl];
        let mut a = vec![Vector6::<T>::zeros(); nl];
        let mut f = vec![Vector6::<T>::zeros(); nl];
        // Gravity as an upward acceleration of the world.
        a[0] = Vector6::new(T::zero(), T::zero(), T::zero(), T::c(-g.x), T::c(-g.y), T::c(-g.z));
        for li in 1..nl {
            let Some(ji) = self.links[li].parent_joint else {
                a[li] = a[0];
                continue;
            };
            let j = &self.joints[ji];
            let (mut vi, mut ai) = (v[j.parent], a[j.parent]);
            if let Some(c) = j.coord {
                let s = self.motion_subspace(kin, c);
                let vj = s * qd[c];
                vi += vj;
                ai += s * qdd[c] + cross_motion(&vi, &vj);
            }
            let inertia = self.spatial_inertia(kin, li);
            f[li] = inertia * ai + cross_force(&vi, &(inertia * vi));
            v[li] = vi;
            a[li] = ai;
        }
        let mut tau = DVector::zeros(self.nq());
        for li in (1..nl).rev() {
            let Some(ji) = self.links[li].parent_joint else { continue };
            let j = &self.joints[ji];
            if let Some(c) = j.coord {
                tau[c] = self.motion_subspace(kin, c).dot(&f[li]);
            }
            let fl = f[li];
            f[j.parent] += fl;
        }
        tau
    }

    /// Forward dynamics q̈ = M⁻¹ (τ − c(q, q̇) − ∂P/∂q) for applied generalized forces `tau`.
    /// None when M is not positive definite at q.
    pub fn forward_dynamics<T: Real>(&self, kin: &Kinematics<T>, qd: &[T], tau: &DVector<T>, g: &Vector3<f64>) -> Option<DVector<T>> {
        let zero = vec![T::zero(); self.nq()];
        let bias = self.inverse_dynamics(kin, qd, &zero, g);
        let m = self.mass_matrix(kin);
        let chol = m.cholesky()?;
        Some(chol.solve(&(tau - bias)))
    }
}
