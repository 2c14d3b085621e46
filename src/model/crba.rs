//! The mass matrix by the composite rigid body algorithm, and its derivatives along every velocity
//! coordinate in closed form from the same composite inertias (no differentiation pass).
//!
//! M_ij = S_i · (I^c S_j) with I^c the composite inertia of the links that both coordinates move.
//! Moving along coordinate k carries every world quantity downstream of k rigidly (motion vectors
//! by S_k ×ₘ, inertias by S_k ×* I − I S_k ×ₘ), and S_i · I S_j is invariant when all three move,
//! which leaves
//! ∂M_ij/∂q_k = −[k does not move i] (S_k ×ₘ S_i) · (I^c S_j) − [k does not move j] (S_k ×ₘ S_j) · (I^c S_i)
//! with I^c the composite inertia of the links moved by i, j and k (zero unless the three are on
//! one path). For a floating joint these are derivatives along its velocity directions.

use super::spatial::{Inertia, cross_motion};
use super::{Data, Model};
use crate::real::Real;
use nalgebra::{DMatrix, Matrix3};

impl Model {
    /// World inertias of every link and the composite inertias of every subtree, into `d`
    /// (kinematics must be current).
    pub(super) fn composite_inertias<T: Real>(&self, d: &mut Data<T>) {
        for (li, l) in self.links.iter().enumerate() {
            d.inertia[li] = if l.mass == 0.0 && l.inertia == Matrix3::zeros() {
                Inertia::zero() // a massless frame (common: sensor, tool and world links)
            } else {
                let r = d.rot[li];
                let c = d.pos[li] + r * l.com.map(T::c);
                Inertia::from_com(T::c(l.mass), &c, &(r * l.inertia.map(T::c) * r.transpose()))
            };
            d.composite[li] = d.inertia[li];
        }
        for li in (1..self.links.len()).rev() {
            if let Some(ji) = self.links[li].parent_joint {
                let add = d.composite[li];
                d.composite[self.joints[ji].parent].add(&add);
            }
        }
    }

    /// Mass matrix M(q) (nv × nv) by the composite rigid body algorithm (kinematics in `d`).
    pub fn mass_matrix<T: Real>(&self, d: &mut Data<T>) -> DMatrix<T> {
        let mut m = DMatrix::zeros(self.nv(), self.nv());
        self.mass_matrix_into(d, &mut m);
        m
    }

    /// [`Model::mass_matrix`] into `m` (nv × nv).
    pub fn mass_matrix_into<T: Real>(&self, d: &mut Data<T>, m: &mut DMatrix<T>) {
        self.composite_inertias(d);
        for c in 0..self.nv() {
            let child = self.joints[self.dofs[c]].child;
            let f = d.composite[child].apply(&d.s[c]);
            for &a in &self.support[child] {
                if a > c {
                    break;
                }
                let v = d.s[a].dot(&f);
                m[(c, a)] = v;
                m[(a, c)] = v;
            }
        }
    }

    /// ∂M/∂q_k for every velocity coordinate k (`out[k]`, nv × nv each), from the composite
    /// inertias that [`Model::mass_matrix_into`] left in `d`.
    pub fn mass_matrix_derivatives_into<T: Real>(&self, d: &Data<T>, out: &mut [DMatrix<T>]) {
        let n = self.nv();
        for o in out.iter_mut() {
            o.fill(T::zero());
        }
        let child = |k: usize| self.joints[self.dofs[k]].child;
        // a's joint is b's or on the path to it.
        let above = |a: usize, b: usize| self.support[child(b)].contains(&a);
        let on_path = |a: usize, b: usize| above(a, b) || above(b, a);
        for k in 0..n {
            for i in 0..n {
                if !on_path(k, i) {
                    continue;
                }
                let ki = cross_motion(&d.s[k], &d.s[i]);
                let mi = self.moves(k, i);
                for j in 0..=i {
                    if !on_path(k, j) || !on_path(i, j) {
                        continue;
                    }
                    let mj = self.moves(k, j);
                    if mi && mj {
                        continue;
                    }
                    // The links moved by all three: the subtree of the deepest one's joint.
                    let deepest = [i, j, k].into_iter().max_by_key(|&x| self.support[child(x)].len()).unwrap_or(k);
                    let ic = &d.composite[child(deepest)];
                    let mut v = T::zero();
                    if !mi {
                        v -= ki.dot(&ic.apply(&d.s[j]));
                    }
                    if !mj {
                        v -= cross_motion(&d.s[k], &d.s[j]).dot(&ic.apply(&d.s[i]));
                    }
                    out[k][(i, j)] = v;
                    out[k][(j, i)] = v;
                }
            }
        }
    }
}
