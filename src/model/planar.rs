//! Kinematics and dynamics of planar models (every motion in the world x–z plane, see
//! [`Model::is_planar`]) in two dimensions, generic over the scalar; and inverse dynamics along a
//! motion given by its Taylor jet in time, where accelerations come from differentiating the jets of
//! the link poses (no velocity recursion).
//!
//! Conventions: a link's planar pose is its angle θ about +y and its origin (x, z); a link point
//! (x, _, z) is at origin + R(θ) (x, z) with R(θ) = [[cos θ, sin θ], [−sin θ, cos θ]]. For planar
//! bodies the Newton–Euler equations reduce to m c̈ = f and I_yy θ̈ = moment about +y at the COM.

use super::{JointKind, Model};
use crate::jet::Jet;
use crate::lie::Planar;
use crate::real::Real;
use nalgebra::{DMatrix, Vector3};

/// Planar poses of every link and the world geometry of every coordinate.
#[derive(Clone, Debug)]
pub struct PlanarFrames<T: Real> {
    pub angle: Vec<T>,
    /// (sin, cos) of each link's angle.
    pub sin_cos: Vec<(T, T)>,
    pub origin: Vec<[T; 2]>,
    /// Per coordinate: the joint's origin (world x, z).
    pub joint_origin: Vec<[T; 2]>,
    /// Per coordinate: +1 / −1 for a revolute joint about ±y; for a prismatic joint the world
    /// direction of motion.
    pub joint_axis: Vec<PlanarAxis<T>>,
}

/// A coordinate's motion in the plane.
#[derive(Clone, Copy, Debug)]
pub enum PlanarAxis<T> {
    Revolute(f64),
    Prismatic([T; 2]),
}

impl<T> PlanarAxis<T> {
    /// ∂θ_link/∂q_c for a coordinate supporting the link (±1 revolute, 0 prismatic).
    pub fn angle_rate(&self) -> f64 {
        match self {
            PlanarAxis::Revolute(s) => *s,
            PlanarAxis::Prismatic(_) => 0.0,
        }
    }
}

/// R(a) v on (x, z).
pub fn rotate<T: Real>(a: T, v: [T; 2]) -> [T; 2] {
    let (s, c) = (a.sin(), a.cos());
    [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
}

/// R(a) v from (sin a, cos a).
fn rotate_sc<T: Real>(sc: (T, T), v: [T; 2]) -> [T; 2] {
    let (s, c) = sc;
    [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
}

/// (sin, cos) of a + b.
fn add_angle<T: Real>(a: (T, T), b: (T, T)) -> (T, T) {
    (a.0 * b.1 + a.1 * b.0, a.1 * b.1 - a.0 * b.0)
}

/// Angle about +y of a rotation about y.
fn y_angle(r: &nalgebra::Matrix3<f64>) -> f64 {
    r[(0, 2)].atan2(r[(0, 0)])
}

impl Model {
    /// Planar poses at configuration `q` (the model must be planar).
    pub fn planar_frames<T: Real>(&self, q: &[T]) -> PlanarFrames<T> {
        let n = self.links.len();
        let mut angle = vec![T::zero(); n];
        let mut sin_cos = vec![(T::zero(), T::one()); n];
        let mut origin = vec![[T::zero(); 2]; n];
        let mut joint_origin = vec![[T::zero(); 2]; self.nq()];
        let mut joint_axis = vec![PlanarAxis::Revolute(1.0); self.nq()];
        for li in 1..n {
            let Some(ji) = self.links[li].parent_joint else { continue };
            let j = &self.joints[ji];
            let (pa, po, psc) = (angle[j.parent], origin[j.parent], sin_cos[j.parent]);
            let off = rotate_sc(psc, [T::c(j.origin_pos.x), T::c(j.origin_pos.z)]);
            let p = [po[0] + off[0], po[1] + off[1]];
            let alpha = y_angle(&j.origin_rot);
            let (mut a, mut sc) = (pa, psc);
            if alpha != 0.0 {
                a += T::c(alpha);
                sc = add_angle(sc, (T::c(alpha.sin()), T::c(alpha.cos())));
            }
            let p = match (j.kind, j.coord) {
                (JointKind::Revolute | JointKind::Continuous, Some(c)) => {
                    let sign = j.axis.y.signum();
                    joint_origin[c] = p;
                    joint_axis[c] = PlanarAxis::Revolute(sign);
                    let qa = q[c] * T::c(sign);
                    a += qa;
                    sc = add_angle(sc, qa.sin_cos());
                    p
                }
                (JointKind::Prismatic, Some(c)) => {
                    let d = rotate_sc(sc, [T::c(j.axis.x), T::c(j.axis.z)]);
                    joint_origin[c] = p;
                    joint_axis[c] = PlanarAxis::Prismatic(d);
                    [p[0] + d[0] * q[c], p[1] + d[1] * q[c]]
                }
                _ => p,
            };
            angle[li] = a;
            sin_cos[li] = sc;
            origin[li] = p;
        }
        PlanarFrames { angle, sin_cos, origin, joint_origin, joint_axis }
    }

    /// Planar pose (angle wrapped to (−π, π], origin) of one link, walking up the tree only.
    pub fn planar_link_pose<T: Real>(&self, q: &[T], link: usize) -> Planar<T> {
        let mut sc = (T::zero(), T::one());
        let mut p = [T::zero(); 2];
        let mut li = link;
        // X_world_link = X_1 X_2 ... X_k, composed from the link upwards.
        while let Some(ji) = self.links[li].parent_joint {
            let j = &self.joints[ji];
            let alpha = y_angle(&j.origin_rot);
            let mut jsc = if alpha == 0.0 { (T::zero(), T::one()) } else { (T::c(alpha.sin()), T::c(alpha.cos())) };
            let mut jp = [T::c(j.origin_pos.x), T::c(j.origin_pos.z)];
            match (j.kind, j.coord) {
                (JointKind::Revolute | JointKind::Continuous, Some(c)) => jsc = add_angle(jsc, (q[c] * T::c(j.axis.y.signum())).sin_cos()),
                (JointKind::Prismatic, Some(c)) => {
                    let d = rotate_sc(jsc, [T::c(j.axis.x), T::c(j.axis.z)]);
                    jp = [jp[0] + d[0] * q[c], jp[1] + d[1] * q[c]];
                }
                _ => {}
            }
            let r = rotate_sc(jsc, p);
            p = [jp[0] + r[0], jp[1] + r[1]];
            sc = add_angle(jsc, sc);
            li = j.parent;
        }
        Planar { angle: sc.0.atan2(sc.1), t: p }
    }

    /// World (x, z) of a link point given in the link frame.
    pub fn planar_point<T: Real>(&self, fr: &PlanarFrames<T>, link: usize, point: &Vector3<f64>) -> [T; 2] {
        let r = rotate_sc(fr.sin_cos[link], [T::c(point.x), T::c(point.z)]);
        [fr.origin[link][0] + r[0], fr.origin[link][1] + r[1]]
    }

    /// ∂p/∂q_c of a world point p carried by `link` (zero for coordinates not supporting it).
    pub fn planar_point_velocity<T: Real>(&self, fr: &PlanarFrames<T>, c: usize, p: &[T; 2]) -> [T; 2] {
        match fr.joint_axis[c] {
            PlanarAxis::Revolute(sign) => {
                let o = fr.joint_origin[c];
                let s = T::c(sign);
                // ŷ × r in the x–z plane = (r_z, −r_x).
                [(p[1] - o[1]) * s, -(p[0] - o[0]) * s]
            }
            PlanarAxis::Prismatic(d) => d,
        }
    }

    /// Inverse dynamics along a motion: τ(t) = M q̈ + c + ∂P/∂q for q(t) given by its Taylor jet
    /// (gravity `g`, world); coefficients k ≤ N − 3 of τ are exact. Computed as
    /// τ_c = Σ_links ∂c_i/∂q_c · m_i (c̈_i − g) + ∂θ_i/∂q_c · I_yy,i θ̈_i with the COM and angle
    /// accelerations taken from the jets.
    pub fn inverse_dynamics_along<const N: usize>(&self, fr: &PlanarFrames<Jet<N>>, g: &Vector3<f64>) -> Vec<Jet<N>> {
        let mut tau = vec![Jet::<N>::constant(0.0); self.nq()];
        for (li, l) in self.links.iter().enumerate() {
            if l.mass == 0.0 && l.inertia[(1, 1)] == 0.0 {
                continue;
            }
            let c = self.planar_point(fr, li, &l.com);
            let m = l.mass;
            let f = [(c[0].shift().shift() - Jet::constant(g.x)).scale(m), (c[1].shift().shift() - Jet::constant(g.z)).scale(m)];
            let moment = fr.angle[li].shift().shift().scale(l.inertia[(1, 1)]);
            for &k in &self.support[li] {
                let v = self.planar_point_velocity(fr, k, &c);
                tau[k] += v[0] * f[0] + v[1] * f[1] + moment.scale(fr.joint_axis[k].angle_rate());
            }
        }
        tau
    }
}

/// The kernel direction N of Fᵀ (F: nq × k generalized-force columns) as a smooth function of F:
/// for k = nq − 1 the generalized cross product (cofactors, N_i = (−1)ⁱ det F without row i),
/// otherwise the column of the projector I − F (FᵀF)⁻¹ Fᵀ chosen at the value part.
pub fn kernel_vector<T: Real>(f: &DMatrix<T>) -> Vec<T> {
    let (n, k) = f.shape();
    if k + 1 == n && n <= 4 {
        // Cofactors by explicit minors (no allocation).
        return (0..n)
            .map(|i| {
                let mut r = [0usize; 3];
                for (slot, row) in r.iter_mut().zip((0..n).filter(|&row| row != i)) {
                    *slot = row;
                }
                let e = |a: usize, b: usize| f[(r[a], b)];
                let d = match k {
                    1 => e(0, 0),
                    2 => e(0, 0) * e(1, 1) - e(0, 1) * e(1, 0),
                    _ => {
                        e(0, 0) * (e(1, 1) * e(2, 2) - e(1, 2) * e(2, 1)) - e(0, 1) * (e(1, 0) * e(2, 2) - e(1, 2) * e(2, 0))
                            + e(0, 2) * (e(1, 0) * e(2, 1) - e(1, 1) * e(2, 0))
                    }
                };
                if i % 2 == 0 { d } else { -d }
            })
            .collect();
    }
    if k + 1 == n {
        return (0..n)
            .map(|i| {
                let d = f.clone().remove_row(i).determinant();
                if i % 2 == 0 { d } else { -d }
            })
            .collect();
    }
    let p = crate::geometry::kernel_projector(f);
    let col = crate::geometry::ukernel_column(&f.map(|x| x.re()));
    p.column(col).iter().copied().collect()
}
