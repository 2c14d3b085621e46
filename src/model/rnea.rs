//! Inverse dynamics by the recursive Newton–Euler algorithm in the link frames (Featherstone's
//! body-frame form), and forward dynamics from it and the mass matrix. Generic over the scalar: on
//! Taylor jets q(t), q̇(t) = q(t)' and q̈(t) = q(t)'' it gives the jet of τ(t) along a motion.
//!
//! Conventions: gravity `g` (world, m/s²) enters as an upward acceleration of the world; τ =
//! M(q) q̈ + c(q, q̇) + ∂P/∂q in N for prismatic and N m for revolute coordinates.
//!
//! Each link's twist v, spatial acceleration a and force f are in its own frame at its origin
//! (angular part first), so that link inertias are constants and joint motion subspaces are
//! constants for revolute, prismatic and floating joints: v_i = X_i v_parent + S q̇, a_i = X_i
//! a_parent + S q̈ + v_i ×ₘ S q̇, f_i = I_i a_i + v_i ×* I_i v_i, then τ = Sᵀ f_i and f_parent +=
//! X_iᵀ f_i from the leaves up. X_i is the joint's constant origin followed by its motion at q
//! (from the kinematics); a planar joint acts as its three coordinates in order (x, z, pitch), a
//! floating joint's velocities are in the child frame (linear, angular).

use super::kinematics::Body;
use super::spatial::{Axis, AxisRotation, Inertia, bottom, ccross, cmul, cmul_t, cross_force, join, top};
use super::{Data, Joint, JointKind, Model};
use crate::real::Real;
use nalgebra::{DVector, Matrix3, Vector3, Vector6};

/// A motion vector (ω, u) at the parent frame's origin, in the frame of joint `j` (its origin
/// applied: rotation Rₒ, offset pₒ): (Rₒᵀ ω, Rₒᵀ (u − pₒ × ω)).
#[inline]
fn motion_to_joint_frame<T: Real>(j: &Joint, m: &Vector6<T>) -> (Vector3<T>, Vector3<T>) {
    let (w, mut u) = (top(m), bottom(m));
    if j.origin_pos != Vector3::zeros() {
        u -= ccross(&j.origin_pos, &w);
    }
    if j.origin_rot == Matrix3::identity() { (w, u) } else { (cmul_t(&j.origin_rot, &w), cmul_t(&j.origin_rot, &u)) }
}

/// A force (n, l) at the joint frame's origin, in its axes, to the parent frame:
/// (Rₒ n + pₒ × Rₒ l, Rₒ l).
#[inline]
fn force_from_joint_frame<T: Real>(j: &Joint, n: &Vector3<T>, l: &Vector3<T>) -> Vector6<T> {
    let (mut n, l) = if j.origin_rot == Matrix3::identity() { (*n, *l) } else { (cmul(&j.origin_rot, n), cmul(&j.origin_rot, l)) };
    if j.origin_pos != Vector3::zeros() {
        n += ccross(&j.origin_pos, &l);
    }
    join(&n, &l)
}

/// Rᵀ x for a constant x.
#[inline]
fn tr_mul_c<T: Real>(r: &Matrix3<T>, x: &Vector3<f64>) -> Vector3<T> {
    Vector3::from_fn(|a, _| r[(0, a)].mulc(x.x) + r[(1, a)].mulc(x.y) + r[(2, a)].mulc(x.z))
}

/// (ω, u) to the frame moved by (R, p): (Rᵀ ω, Rᵀ (u − p × ω)).
#[inline]
fn motion_through<T: Real>(r: &Matrix3<T>, p: &Vector3<T>, w: &Vector3<T>, u: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
    (r.tr_mul(w), r.tr_mul(&(u - p.cross(w))))
}

/// (n, l) from the frame moved by (R, p) back: (R n + p × R l, R l).
#[inline]
fn force_through<T: Real>(r: &Matrix3<T>, p: &Vector3<T>, n: &Vector3<T>, l: &Vector3<T>) -> (Vector3<T>, Vector3<T>) {
    let l = r * l;
    (r * n + p.cross(&l), l)
}

impl Model {
    /// τ = RNEA(q, q̇, q̈) with kinematics at q in `d`; `qd`, `qdd` have length `nv()`.
    pub fn inverse_dynamics<T: Real>(&self, d: &mut Data<T>, qd: &[T], qdd: &[T], g: &Vector3<f64>) -> DVector<T> {
        let mut tau = DVector::zeros(self.nv());
        self.inverse_dynamics_into(d, qd, qdd, g, tau.as_mut_slice());
        tau
    }

    /// [`Model::inverse_dynamics`] into `tau` (length `nv()`).
    pub fn inverse_dynamics_into<T: Real>(&self, d: &mut Data<T>, qd: &[T], qdd: &[T], g: &Vector3<f64>, tau: &mut [T]) {
        let nl = self.links.len();
        let zero = Vector3::zeros();
        // Roots (the world frame) at rest: v = 0, a = −g upwards.
        let rest = Body { v: Vector6::zeros(), a: join(&zero, &(-g.map(T::c))), f: Vector6::zeros(), rest: true };
        d.body.clear();
        d.body.push(rest);
        for li in 1..nl {
            let Some(ji) = self.links[li].parent_joint else {
                d.body.push(rest);
                continue;
            };
            let j = &self.joints[ji];
            let parent = &d.body[j.parent];
            // A child of a root has no motion of the parent to carry: v = 0 (and v ×ₘ S q̇ = 0).
            let moving = !parent.rest;
            let (mut w, mut u) = if moving { motion_to_joint_frame(j, &parent.v) } else { (zero, zero) };
            let (mut aw, mut au) = if moving { motion_to_joint_frame(j, &parent.a) } else { (zero, zero) };
            // Else the parent's acceleration is the constant −g, in the joint frame's axes.
            let gj = if moving { Vector3::zeros() } else { j.origin_rot.tr_mul(&-g) };
            let (rm, pm) = &d.motion[ji];
            let k = j.idx_v;
            match j.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    let axis = Axis::of(&j.axis);
                    match axis {
                        Axis::Coordinate(i, _) => {
                            let rm = AxisRotation::from_matrix(i, rm);
                            if moving {
                                (w, u) = (rm.apply_t(&w), rm.apply_t(&u));
                                (aw, au) = (rm.apply_t(&aw), rm.apply_t(&au));
                            } else {
                                au = rm.apply_t_c(&gj);
                            }
                        }
                        Axis::General(_) => {
                            if moving {
                                (w, u) = (rm.tr_mul(&w), rm.tr_mul(&u));
                                (aw, au) = (rm.tr_mul(&aw), rm.tr_mul(&au));
                            } else {
                                au = tr_mul_c(rm, &gj);
                            }
                        }
                    }
                    // S = (axis, 0): v += S q̇, a += S q̈ + v ×ₘ S q̇.
                    if moving {
                        aw += axis.cross_times(&w, qd[k]);
                        au += axis.cross_times(&u, qd[k]);
                    }
                    w += axis.times(qd[k]);
                    aw += axis.times(qdd[k]);
                }
                JointKind::Prismatic => {
                    let axis = Axis::of(&j.axis);
                    if moving {
                        u -= pm.cross(&w);
                        au -= pm.cross(&aw);
                        au += axis.cross_times(&w, qd[k]);
                    } else {
                        au = gj.map(T::c);
                    }
                    // S = (0, axis).
                    u += axis.times(qd[k]);
                    au += axis.times(qdd[k]);
                }
                JointKind::Fixed => {
                    if !moving {
                        au = gj.map(T::c);
                    }
                }
                JointKind::Planar => {
                    if !moving {
                        au = gj.map(T::c);
                    }
                    // x along e_x, then z along e_z (frames translated only), then the pitch.
                    for (c, dof) in [(0, k), (2, k + 1)] {
                        let mut e = Vector3::zeros();
                        e[c] = pm[c];
                        u -= e.cross(&w);
                        au -= e.cross(&aw);
                        let t = Axis::Coordinate(c, 1.0);
                        u += t.times(qd[dof]);
                        au += t.times(qdd[dof]) + t.cross_times(&w, qd[dof]);
                    }
                    let rm = AxisRotation::from_matrix(1, rm);
                    (w, u, aw, au) = (rm.apply_t(&w), rm.apply_t(&u), rm.apply_t(&aw), rm.apply_t(&au));
                    let y = Axis::Coordinate(1, 1.0);
                    w += y.times(qd[k + 2]);
                    aw += y.times(qdd[k + 2]) + y.cross_times(&w, qd[k + 2]);
                    au += y.cross_times(&u, qd[k + 2]);
                }
                JointKind::Floating => {
                    if moving {
                        (aw, au) = motion_through(rm, pm, &aw, &au);
                    } else {
                        au = tr_mul_c(rm, &gj);
                    }
                    // S q̇ = (angular, linear) of the body-frame velocities; v_child ×ₘ S q̇ =
                    // X v_parent ×ₘ S q̇.
                    let (vl, vw) = (Vector3::new(qd[k], qd[k + 1], qd[k + 2]), Vector3::new(qd[k + 3], qd[k + 4], qd[k + 5]));
                    aw += Vector3::new(qdd[k + 3], qdd[k + 4], qdd[k + 5]);
                    au += Vector3::new(qdd[k], qdd[k + 1], qdd[k + 2]);
                    if moving {
                        (w, u) = motion_through(rm, pm, &w, &u);
                        aw += w.cross(&vw);
                        au += w.cross(&vl) + u.cross(&vw);
                    }
                    w += vw;
                    u += vl;
                }
            }
            let (v, a) = (join(&w, &u), join(&aw, &au));
            let l = &self.links[li];
            let f = if l.is_massless() {
                Vector6::zeros()
            } else {
                let inertia = Inertia::from_com(l.mass, &l.com, &l.inertia);
                inertia.apply_to(&a) + cross_force(&v, &inertia.apply_to(&v))
            };
            d.body.push(Body { v, a, f, rest: false });
        }
        for li in (1..nl).rev() {
            let Some(ji) = self.links[li].parent_joint else { continue };
            let j = &self.joints[ji];
            let f = d.body[li].f;
            let (mut n, mut l) = (top(&f), bottom(&f));
            let (rm, pm) = &d.motion[ji];
            let k = j.idx_v;
            match j.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    let axis = Axis::of(&j.axis);
                    tau[k] = axis.dot(&n);
                    match axis {
                        Axis::Coordinate(i, _) => {
                            let rm = AxisRotation::from_matrix(i, rm);
                            (n, l) = (rm.apply(&n), rm.apply(&l));
                        }
                        Axis::General(_) => (n, l) = (rm * n, rm * l),
                    }
                }
                JointKind::Prismatic => {
                    tau[k] = Axis::of(&j.axis).dot(&l);
                    n += pm.cross(&l);
                }
                JointKind::Fixed => {}
                JointKind::Planar => {
                    tau[k + 2] = n.y;
                    let rm = AxisRotation::from_matrix(1, rm);
                    (n, l) = (rm.apply(&n), rm.apply(&l));
                    tau[k] = l.x;
                    tau[k + 1] = l.z;
                    n += pm.cross(&l);
                }
                JointKind::Floating => {
                    for c in 0..3 {
                        tau[k + c] = l[c];
                        tau[k + 3 + c] = n[c];
                    }
                    (n, l) = force_through(rm, pm, &n, &l);
                }
            }
            let fp = force_from_joint_frame(j, &n, &l);
            d.body[j.parent].f += fp;
        }
    }

    /// Forward dynamics q̈ = M⁻¹ (τ − c(q, q̇) − ∂P/∂q) for applied generalized forces `tau`.
    /// None when M is not positive definite at q.
    pub fn forward_dynamics<T: Real>(&self, d: &mut Data<T>, qd: &[T], tau: &DVector<T>, g: &Vector3<f64>) -> Option<DVector<T>> {
        let zero = vec![T::zero(); self.nv()];
        let bias = self.inverse_dynamics(d, qd, &zero, g);
        let m = self.mass_matrix(d);
        let chol = m.cholesky()?;
        Some(chol.solve(&(tau - bias)))
    }
}
