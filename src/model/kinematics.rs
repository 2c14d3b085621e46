//! Forward kinematics: the world pose of every link and the world motion subspace of every velocity
//! coordinate, into the reusable [`Data`] workspace.
//!
//! Conventions: the motion subspace S_k of velocity coordinate k is the twist (ω, v at the world
//! origin) of the joint's child per unit v_k, so that the child's twist is the parent's plus
//! Σ S_k v_k over the joint. Within a planar joint the coordinates act in order (x, z, then the
//! pitch about the moved point); a floating joint's velocities are in the child frame, so its
//! six S_k move with the child.

use super::spatial::{Inertia, join};
use super::{JointKind, Model};
use crate::real::Real;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector6};

/// The workspace beside the immutable [`Model`]: kinematics results and the buffers of the
/// dynamics algorithms, sized once for the model and reused across calls.
#[derive(Clone, Debug)]
pub struct Data<T: Real> {
    /// World rotation and position of every link frame.
    pub rot: Vec<Matrix3<T>>,
    pub pos: Vec<Vector3<T>>,
    /// World motion subspace of every velocity coordinate (angular first, at the world origin).
    pub s: Vec<Vector6<T>>,
    /// Per link: twist, spatial acceleration and force (RNEA), inertia and composite inertia
    /// (CRBA), all in the world frame at the origin.
    pub(super) v: Vec<Vector6<T>>,
    pub(super) a: Vec<Vector6<T>>,
    pub(super) f: Vec<Vector6<T>>,
    pub(super) inertia: Vec<Inertia<T>>,
    pub(super) composite: Vec<Inertia<T>>,
}

impl<T: Real> Data<T> {
    /// A workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let (nl, nv) = (model.links.len(), model.nv());
        Data {
            rot: vec![Matrix3::identity(); nl],
            pos: vec![Vector3::zeros(); nl],
            s: vec![Vector6::zeros(); nv],
            v: vec![Vector6::zeros(); nl],
            a: vec![Vector6::zeros(); nl],
            f: vec![Vector6::zeros(); nl],
            inertia: vec![Inertia::zero(); nl],
            composite: vec![Inertia::zero(); nl],
        }
    }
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

/// `r` · Rot(axis, angle): by columns for an axis along ±x, ±y or ±z (most URDF joints), else
/// by Rodrigues.
#[inline]
fn rotated<T: Real>(r: &Matrix3<T>, axis: &Vector3<f64>, angle: T) -> Matrix3<T> {
    let i = match (axis.x != 0.0, axis.y != 0.0, axis.z != 0.0) {
        (true, false, false) => 0,
        (false, true, false) => 1,
        (false, false, true) => 2,
        _ => return r * axis_angle(axis, angle),
    };
    let (s, c) = if axis[i] > 0.0 { angle.sin_cos() } else { (-angle).sin_cos() };
    // Rot(e_i, θ) takes e_a to c e_a + s e_b and e_b to −s e_a + c e_b, (i, a, b) cyclic.
    let (a, b) = ((i + 1) % 3, (i + 2) % 3);
    let (ca, cb) = (r.column(a).into_owned(), r.column(b).into_owned());
    let mut out = *r;
    out.set_column(a, &(ca * c + cb * s));
    out.set_column(b, &(cb * c - ca * s));
    out
}

/// Rotation about y by `angle`.
fn rot_y<T: Real>(angle: T) -> Matrix3<T> {
    let (s, c) = (angle.sin(), angle.cos());
    Matrix3::new(c, T::zero(), s, T::zero(), T::one(), T::zero(), -s, T::zero(), c)
}

/// The rotation of quaternion (x, y, z, w), normalized.
pub fn quaternion_rotation<T: Real>(q: &[T]) -> Matrix3<T> {
    UnitQuaternion::new_normalize(Quaternion::new(q[3], q[0], q[1], q[2])).to_rotation_matrix().into_inner()
}

impl Model {
    /// A workspace for this model.
    pub fn data<T: Real>(&self) -> Data<T> {
        Data::new(self)
    }

    /// Forward kinematics at configuration `q` (length `nq()`) into a new workspace.
    pub fn kinematics<T: Real>(&self, q: &[T]) -> Data<T> {
        let mut d = Data::new(self);
        self.kinematics_into(q, &mut d);
        d
    }

    /// The joint's motion (rotation, translation) in its frame at its coordinates `q`.
    fn joint_motion<T: Real>(&self, ji: usize, q: &[T]) -> (Matrix3<T>, Vector3<T>) {
        let j = &self.joints[ji];
        let q = &q[j.idx_q..j.idx_q + j.nq];
        match j.kind {
            JointKind::Revolute | JointKind::Continuous => (rotated(&Matrix3::identity(), &j.axis, q[0]), Vector3::zeros()),
            JointKind::Prismatic => (Matrix3::identity(), castv::<T>(&j.axis) * q[0]),
            JointKind::Fixed => (Matrix3::identity(), Vector3::zeros()),
            JointKind::Planar => (rot_y(q[2]), Vector3::new(q[0], T::zero(), q[1])),
            JointKind::Floating => (quaternion_rotation(&q[3..7]), Vector3::new(q[0], q[1], q[2])),
        }
    }

    /// The joint frame's world pose from its parent's (rotation and position of the parent).
    #[inline]
    fn joint_frame<T: Real>(&self, ji: usize, rp: &Matrix3<T>, pp: &Vector3<T>) -> (Matrix3<T>, Vector3<T>) {
        let j = &self.joints[ji];
        // Most origins have no rotation, virtual joints not even an offset.
        let rj = if j.origin_rot == Matrix3::identity() { *rp } else { rp * cast3::<T>(&j.origin_rot) };
        let pj = if j.origin_pos == Vector3::zeros() { *pp } else { pp + rp * castv::<T>(&j.origin_pos) };
        (rj, pj)
    }

    /// The child's world pose from the joint frame's (rj, pj) at coordinates `q`.
    #[inline]
    fn child_pose<T: Real>(&self, ji: usize, rj: &Matrix3<T>, pj: &Vector3<T>, q: &[T]) -> (Matrix3<T>, Vector3<T>) {
        let j = &self.joints[ji];
        let c = j.idx_q;
        match j.kind {
            JointKind::Revolute | JointKind::Continuous => (rotated(rj, &j.axis, q[c]), *pj),
            JointKind::Prismatic => (*rj, pj + rj * castv::<T>(&j.axis) * q[c]),
            JointKind::Fixed => (*rj, *pj),
            _ => {
                let (rm, pm) = self.joint_motion(ji, q);
                (rj * rm, pj + rj * pm)
            }
        }
    }

    /// Forward kinematics at `q` into `d`: link poses and motion subspaces.
    pub fn kinematics_into<T: Real>(&self, q: &[T], d: &mut Data<T>) {
        d.rot[0] = Matrix3::identity();
        d.pos[0] = Vector3::zeros();
        for li in 1..self.links.len() {
            let Some(ji) = self.links[li].parent_joint else {
                d.rot[li] = Matrix3::identity();
                d.pos[li] = Vector3::zeros();
                continue;
            };
            let j = &self.joints[ji];
            let (rj, pj) = self.joint_frame(ji, &d.rot[j.parent], &d.pos[j.parent]);
            let (r, p) = self.child_pose(ji, &rj, &pj, q);
            let k = j.idx_v;
            let zero = Vector3::zeros();
            match j.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    let w = rj * castv::<T>(&j.axis);
                    d.s[k] = join(&w, &pj.cross(&w));
                }
                JointKind::Prismatic => d.s[k] = join(&zero, &(rj * castv::<T>(&j.axis))),
                JointKind::Fixed => {}
                JointKind::Planar => {
                    d.s[k] = join(&zero, &rj.column(0).into_owned());
                    d.s[k + 1] = join(&zero, &rj.column(2).into_owned());
                    let w = rj.column(1).into_owned();
                    d.s[k + 2] = join(&w, &p.cross(&w));
                }
                JointKind::Floating => {
                    for a in 0..3 {
                        let e = r.column(a).into_owned();
                        d.s[k + a] = join(&zero, &e);
                        d.s[k + 3 + a] = join(&e, &p.cross(&e));
                    }
                }
            }
            d.rot[li] = r;
            d.pos[li] = p;
        }
    }

    /// World pose of one link, walking up the tree only (no allocation).
    pub fn link_pose<T: Real>(&self, q: &[T], link: usize) -> (Matrix3<T>, Vector3<T>) {
        let (i, o) = (Matrix3::<T>::identity(), Vector3::<T>::zeros());
        let Some(first) = self.links[link].parent_joint else { return (i, o) };
        // The joint's pose in its parent's frame: X_joint = (Ro, po) · (Rm, pm).
        let local = |ji: usize| {
            let (ro, po) = self.joint_frame(ji, &i, &o);
            self.child_pose(ji, &ro, &po, q)
        };
        // Compose from the link upwards: X_world_link = X_1 X_2 ... X_k.
        let (mut r, mut p) = local(first);
        let mut li = self.joints[first].parent;
        while let Some(ji) = self.links[li].parent_joint {
            let (rj, pj) = local(ji);
            p = pj + rj * p;
            r = rj * r;
            li = self.joints[ji].parent;
        }
        (r, p)
    }

    /// Whether moving along velocity coordinate `k` moves the motion subspace of `x` (k acts
    /// before x: an earlier joint on x's path, an earlier coordinate of the same planar joint, or
    /// another velocity of the same floating joint).
    pub fn moves(&self, k: usize, x: usize) -> bool {
        let (jk, jx) = (self.dofs[k], self.dofs[x]);
        if jk == jx {
            return match self.joints[jk].kind {
                JointKind::Floating => k != x,
                _ => k < x,
            };
        }
        self.support[self.joints[jx].child].contains(&k)
    }
}
