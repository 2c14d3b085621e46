//! The configuration manifold: the neutral configuration, q ⊕ v (integrate) and q1 ⊖ q0
//! (difference), joint by joint, as Pinocchio defines them.
//!
//! Conventions: one-coordinate joints and the planar joint (whose velocities are its coordinate
//! rates) add; a continuous joint's difference is wrapped to (−π, π]. A floating joint's
//! q = (x, y, z, qx, qy, qz, qw) is the pose M = (R, p) and its v = (linear, angular) velocity in
//! the child frame, so q ⊕ v = M · exp(v) and q1 ⊖ q0 = log(M0⁻¹ M1) in SE(3) (see [`crate::lie`]).

use super::kinematics::quaternion_rotation;
use super::{JointKind, Model};
use crate::lie::{LieGroup, Motion, Se3};
use crate::real::{Real, wrap_angle};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use num_dual::Dual64;

/// The pose of a floating joint's coordinates (the quaternion normalized).
fn floating_pose(q: &[f64]) -> Isometry3<f64> {
    let r = UnitQuaternion::from_quaternion(Quaternion::new(q[6], q[3], q[4], q[5]));
    Isometry3::from_parts(Translation3::new(q[0], q[1], q[2]), r)
}

fn write_floating(m: &Isometry3<f64>, out: &mut [f64]) {
    let (t, r) = (m.translation.vector, m.rotation);
    out[..7].copy_from_slice(&[t.x, t.y, t.z, r.i, r.j, r.k, r.w]);
}

impl Model {
    /// The neutral configuration: every coordinate 0, every quaternion the identity.
    pub fn neutral(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.nq()];
        for j in self.joints.iter().filter(|j| j.kind == JointKind::Floating) {
            q[j.idx_q + 6] = 1.0;
        }
        q
    }

    /// q ⊕ v: the configuration reached from `q` (length `nq()`) by moving with the constant
    /// velocity `v` (length `nv()`) for unit time.
    pub fn integrate(&self, q: &[f64], v: &[f64]) -> Vec<f64> {
        let mut out = q.to_vec();
        for j in &self.joints {
            let (iq, iv) = (j.idx_q, j.idx_v);
            match j.kind {
                JointKind::Fixed => {}
                JointKind::Floating => {
                    let m = floating_pose(&q[iq..iq + 7]) * Se3.exp::<f64>(&v[iv..iv + 6]);
                    write_floating(&m, &mut out[iq..iq + 7]);
                }
                _ => {
                    for k in 0..j.nq {
                        out[iq + k] = q[iq + k] + v[iv + k];
                    }
                }
            }
        }
        out
    }

    /// q1 ⊖ q0: the constant velocity (length `nv()`) that moves `q0` to `q1` in unit time
    /// (the inverse of [`Model::integrate`]; for a floating joint the rotation between the two
    /// must be below π).
    pub fn difference(&self, q0: &[f64], q1: &[f64]) -> Vec<f64> {
        let mut v = vec![0.0; self.nv()];
        for j in &self.joints {
            let (iq, iv) = (j.idx_q, j.idx_v);
            match j.kind {
                JointKind::Fixed => {}
                JointKind::Floating => {
                    let rel = floating_pose(&q0[iq..iq + 7]).inverse() * floating_pose(&q1[iq..iq + 7]);
                    v[iv..iv + 6].copy_from_slice(&Se3.log(&rel));
                }
                JointKind::Continuous => v[iv] = wrap_angle(q1[iq] - q0[iq]),
                _ => {
                    for k in 0..j.nq {
                        v[iv + k] = q1[iq + k] - q0[iq + k];
                    }
                }
            }
        }
        v
    }

    /// The tangent vector (length `nv()`) of a curve q(ε) given as dual numbers (q and dq/dε):
    /// dq/dε for one-coordinate and planar joints; for a floating joint the body twist
    /// (Rᵀ ṗ, (Rᵀ Ṙ)^∨) of its pose, as its velocity coordinates are.
    pub fn tangent(&self, q: &[Dual64]) -> Vec<f64> {
        self.velocity_along(q, |x| Dual64::from(x.eps)).iter().map(|x| x.re).collect()
    }

    /// [`Self::tangent`] in any scalar that carries a curve's derivative: `d` maps a quantity to
    /// its derivative along the curve (dual numbers: the ε part; Taylor jets: the shift), so that
    /// the result is the velocity (length `nv()`) in the same scalar.
    pub fn velocity_along<T: Real>(&self, q: &[T], d: impl Fn(&T) -> T) -> Vec<T> {
        let mut v = vec![T::zero(); self.nv()];
        for j in &self.joints {
            let (iq, iv) = (j.idx_q, j.idx_v);
            match j.kind {
                JointKind::Fixed => {}
                JointKind::Floating => {
                    let r = quaternion_rotation(&q[iq + 3..iq + 7]);
                    let pose = Motion { r, t: Vector3::new(q[iq], q[iq + 1], q[iq + 2]) };
                    let dot = Motion { r: r.map(|x| d(&x)), t: pose.t.map(|x| d(&x)) };
                    let (lin, ang) = pose.body_velocity(&dot);
                    v[iv..iv + 3].copy_from_slice(lin.as_slice());
                    v[iv + 3..iv + 6].copy_from_slice(ang.as_slice());
                }
                _ => {
                    for k in 0..j.nq {
                        v[iv + k] = d(&q[iq + k]);
                    }
                }
            }
        }
        v
    }
}
