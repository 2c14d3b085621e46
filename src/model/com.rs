//! Centre of mass, total linear momentum and the gravity potential and force.

use super::spatial::mul_cv;
use super::{Data, Model};
use crate::real::Real;
use nalgebra::{DMatrix, DVector, Vector3};

impl Model {
    /// World position of the system centre of mass.
    pub fn com<T: Real>(&self, d: &Data<T>) -> Vector3<T> {
        let mut acc = Vector3::zeros();
        for (li, l) in self.links.iter().enumerate().filter(|(_, l)| l.mass != 0.0) {
            acc += (d.pos[li] + mul_cv(&d.rot[li], &l.com)).map(|x| x.mulc(l.mass));
        }
        acc.map(|x| x.mulc(1.0 / self.total_mass()))
    }

    /// Total linear-momentum Jacobian Σ_i m_i J_com,i (3 × nv): momentum = this · v.
    pub fn momentum_jacobian<T: Real>(&self, d: &Data<T>) -> DMatrix<T> {
        let mut acc = DMatrix::zeros(3, self.nv());
        for (li, l) in self.links.iter().enumerate() {
            if l.mass > 0.0 {
                acc += self.point_jacobian(d, li, &l.com) * T::c(l.mass);
            }
        }
        acc
    }

    /// Gravity potential P(q) = − Σ_i m_i g · c_i (J), with `g` the world gravity vector.
    pub fn potential<T: Real>(&self, d: &Data<T>, g: &Vector3<f64>) -> T {
        self.com(d).dot(&g.map(T::c)) * T::c(-self.total_mass())
    }

    /// Generalized gravity force ∂P/∂q = − (Σ_i m_i J_com,i)ᵀ g.
    pub fn gravity_force<T: Real>(&self, d: &Data<T>, g: &Vector3<f64>) -> DVector<T> {
        -(self.momentum_jacobian(d).transpose() * g.map(T::c))
    }
}
