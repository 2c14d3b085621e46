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
use nalgebra::DMatrix;

impl Model {
    /// World inertias of every link into `d` (kinematics must be current).
    pub(super) fn link_inertias<T: Real>(&self, d: &mut Data<T>) {
        d.size_crba(self.links.len());
        for (li, l) in self.links.iter().enumerate() {
            d.inertia[li] = if l.is_massless() {
                Inertia::zero() // a massless frame (common: sensor, tool and world links)
            } else {
                Inertia::of_link(l.mass, &l.com, &l.inertia, &d.rot[li], &d.pos[li])
            };
        }
    }

    /// World inertias of every link and the composite inertias of every subtree, into `d`.
    pub(super) fn composite_inertias<T: Real>(&self, d: &mut Data<T>) {
        self.link_inertias(d);
        d.composite.copy_from_slice(&d.inertia);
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
        if d.composite.len() != self.links.len() {
            return; // no composite inertias yet (no mass matrix computed in `d`)
        }
        let child: Vec<usize> = self.dofs.iter().map(|&j| self.joints[j].child).collect();
        let depth: Vec<usize> = child.iter().map(|&c| self.support[c].len()).collect();
        // above[a n + b]: a's joint is b's or on the path to it; moves as in Model::moves.
        let mut above = vec![false; n * n];
        let mut moves = vec![false; n * n];
        for b in 0..n {
            for &a in &self.support[child[b]] {
                above[a * n + b] = true;
            }
            for a in 0..n {
                moves[a * n + b] = self.moves(a, b);
            }
        }
        let on_path = |a: usize, b: usize| above[a * n + b] || above[b * n + a];
        // ics[x n + y] = I^c(child of x) S_y, cross[k n + i] = S_k ×ₘ S_i.
        let mut ics = vec![nalgebra::Vector6::zeros(); n * n];
        let mut cross = vec![nalgebra::Vector6::zeros(); n * n];
        for x in 0..n {
            for y in 0..n {
                if on_path(x, y) {
                    ics[x * n + y] = d.composite[child[x]].apply(&d.s[y]);
                    cross[x * n + y] = cross_motion(&d.s[x], &d.s[y]);
                }
            }
        }
        for k in 0..n {
            for i in 0..n {
                if !on_path(k, i) {
                    continue;
                }
                let mi = moves[k * n + i];
                for j in 0..=i {
                    let mj = moves[k * n + j];
                    if (mi && mj) || !on_path(k, j) || !on_path(i, j) {
                        continue;
                    }
                    // The links moved by all three: the subtree of the deepest one's joint.
                    let deepest = if depth[k] >= depth[i].max(depth[j]) {
                        k
                    } else if depth[i] >= depth[j] {
                        i
                    } else {
                        j
                    };
                    let mut v = T::zero();
                    if !mi {
                        v -= cross[k * n + i].dot(&ics[deepest * n + j]);
                    }
                    if !mj {
                        v -= cross[k * n + j].dot(&ics[deepest * n + i]);
                    }
                    out[k][(i, j)] = v;
                    out[k][(j, i)] = v;
                }
            }
        }
    }
}
