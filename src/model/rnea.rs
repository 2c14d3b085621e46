//! Inverse dynamics by the recursive Newton–Euler algorithm in the world frame, and forward
//! dynamics from it and the mass matrix. Generic over the scalar: on Taylor jets q(t), q̇(t) =
//! q(t)' and q̈(t) = q(t)'' it gives the jet of τ(t) along a motion.
//!
//! Conventions: gravity `g` (world, m/s²) enters as an upward acceleration of the world; τ =
//! M(q) q̈ + c(q, q̇) + ∂P/∂q in N for prismatic and N m for revolute coordinates.

use super::spatial::{cross_force, cross_motion, join};
use super::{Data, JointKind, Model};
use crate::real::Real;
use nalgebra::{DVector, Vector3, Vector6};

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
        self.link_inertias(d);
        d.v[0] = Vector6::zeros();
        d.a[0] = join(&Vector3::zeros(), &(-g.map(T::c)));
        for li in 1..nl {
            let Some(ji) = self.links[li].parent_joint else {
                d.v[li] = Vector6::zeros();
                d.a[li] = d.a[0];
                continue;
            };
            let j = &self.joints[ji];
            let (mut vi, mut ai) = (d.v[j.parent], d.a[j.parent]);
            let dofs = j.idx_v..j.idx_v + j.nv;
            if j.kind == JointKind::Floating {
                // Its subspace moves with the child: Ṡ = v_child × S, and v_child × v_J = v_parent × v_J.
                let mut vj = Vector6::zeros();
                for k in dofs {
                    vj += d.s[k] * qd[k];
                    ai += d.s[k] * qdd[k];
                }
                ai += cross_motion(&vi, &vj);
                vi += vj;
            } else {
                // Coordinates in order, each subspace carried by the ones before it.
                for k in dofs {
                    let vj = d.s[k] * qd[k];
                    vi += vj;
                    ai += d.s[k] * qdd[k] + cross_motion(&vi, &vj);
                }
            }
            let inertia = &d.inertia[li];
            d.f[li] = if self.links[li].is_massless() { Vector6::zeros() } else { inertia.apply(&ai) + cross_force(&vi, &inertia.apply(&vi)) };
            d.v[li] = vi;
            d.a[li] = ai;
        }
        for li in (1..nl).rev() {
            let Some(ji) = self.links[li].parent_joint else { continue };
            let j = &self.joints[ji];
            for k in j.idx_v..j.idx_v + j.nv {
                tau[k] = d.s[k].dot(&d.f[li]);
            }
            let fl = d.f[li];
            d.f[j.parent] += fl;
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
