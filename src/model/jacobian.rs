//! Point and angular Jacobians (world frame) from the motion subspaces of the kinematics: the
//! velocity of a world point p carried by a link is Σ_k (v_k + ω_k × p) v_k over its support.

use super::spatial::{bottom, top};
use super::{Data, Model};
use crate::real::Real;
use nalgebra::{DMatrix, Vector3};

impl Model {
    /// Linear-velocity Jacobian (3 × nv, world frame) of a point given in a link's frame.
    pub fn point_jacobian<T: Real>(&self, d: &Data<T>, link: usize, point: &Vector3<f64>) -> DMatrix<T> {
        let p = d.pos[link] + d.rot[link] * point.map(T::c);
        let mut j = DMatrix::zeros(3, self.nv());
        for &k in &self.support[link] {
            let s = &d.s[k];
            j.fixed_view_mut::<3, 1>(0, k).copy_from(&(bottom(s) + top(s).cross(&p)));
        }
        j
    }

    /// Angular-velocity Jacobian (3 × nv, world frame) of a link.
    pub fn angular_jacobian<T: Real>(&self, d: &Data<T>, link: usize) -> DMatrix<T> {
        let mut j = DMatrix::zeros(3, self.nv());
        for &k in &self.support[link] {
            j.fixed_view_mut::<3, 1>(0, k).copy_from(&top(&d.s[k]));
        }
        j
    }
}
