//! Forward kinematics: the world pose of every link, the world motion subspace of every velocity
//! coordinate and every joint's motion in its frame (for the body-frame RNEA), into the reusable
//! [`Data`] workspace. Products with the model's constants (origins, axes) are scalings
//! ([`Real::mulc`]), and rotations about coordinate axes mix two columns.
//!
//! Conventions: the motion subspace S_k of velocity coordinate k is the twist (ω, v at the world
//! origin) of the joint's child per unit v_k, so that the child's twist is the parent's plus
//! Σ S_k v_k over the joint. Within a planar joint the coordinates act in order (x, z, then the
//! pitch about the moved point); a floating joint's velocities are in the child frame, so its
//! six S_k move with the child.

use super::spatial::{Axis, AxisRotation, Inertia, cmul, cmul_m, cscale, join, mul_cm, mul_cv};
use super::{JointKind, Model};
use crate::lie::Motion;
use crate::real::Real;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector6};

/// One link's state in the RNEA, in its frame at its origin: twist, spatial acceleration and
/// force; `rest` for a root at rest in the world (v = 0, a = −g).
#[derive(Clone, Copy, Debug)]
pub(super) struct Body<T: Real> {
    pub v: Vector6<T>,
    pub a: Vector6<T>,
    pub f: Vector6<T>,
    pub rest: bool,
}

/// The workspace beside the immutable [`Model`]: kinematics results and the buffers of the
/// dynamics algorithms, sized once for the model and reused across calls.
#[derive(Clone, Debug)]
pub struct Data<T: Real> {
    /// World rotation of every link frame.
    pub rot: Vec<Matrix3<T>>,
    /// World position of every link frame's origin (m).
    pub pos: Vec<Vector3<T>>,
    /// World motion subspace of every velocity coordinate (angular first, at the world origin).
    pub s: Vec<Vector6<T>>,
    /// Per joint: its motion (rotation, translation) in its frame at the configuration (identity
    /// for fixed joints), the child frame being the joint frame moved by it.
    pub(super) motion: Vec<(Matrix3<T>, Vector3<T>)>,
    /// Per link (RNEA): twist, spatial acceleration and force in the link frame at its origin.
    pub(super) body: Vec<Body<T>>,
    /// Per link (CRBA): inertia and composite inertia in the world frame at the origin.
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
            motion: vec![(Matrix3::identity(), Vector3::zeros()); model.joints.len()],
            body: Vec::new(),
            inertia: Vec::new(),
            composite: Vec::new(),
        }
    }

    /// The kinematics (link poses, motion subspaces, joint motions) in another scalar, every entry
    /// through `f` (Taylor jets truncated: the kinematics of the truncated configuration). The
    /// dynamics buffers start empty.
    pub fn map<U: Real>(&self, f: impl Fn(&T) -> U) -> Data<U> {
        Data {
            rot: self.rot.iter().map(|r| r.map(|x| f(&x))).collect(),
            pos: self.pos.iter().map(|p| p.map(|x| f(&x))).collect(),
            s: self.s.iter().map(|v| v.map(|x| f(&x))).collect(),
            motion: self.motion.iter().map(|(r, p)| (r.map(|x| f(&x)), p.map(|x| f(&x)))).collect(),
            body: Vec::new(),
            inertia: Vec::new(),
            composite: Vec::new(),
        }
    }

    /// The CRBA's per-link buffers, sized for `nl` links.
    pub(super) fn size_crba(&mut self, nl: usize) {
        if self.inertia.len() != nl {
            self.inertia.resize(nl, Inertia::zero());
            self.composite.resize(nl, Inertia::zero());
        }
    }
}

fn castv<T: Real>(v: &Vector3<f64>) -> Vector3<T> {
    v.map(T::c)
}

/// Rotation by `angle` about the unit `axis` (Rodrigues).
pub fn axis_angle<T: Real>(axis: &Vector3<f64>, angle: T) -> Matrix3<T> {
    let (s, c) = angle.sin_cos();
    let k = castv::<T>(axis);
    let kx = Matrix3::new(T::zero(), -k.z, k.y, k.z, T::zero(), -k.x, -k.y, k.x, T::zero());
    Matrix3::identity() + kx * s + kx * kx * (T::one() - c)
}

/// The rotation Rot(axis, angle) about a coordinate axis ±e_i.
#[inline]
fn coordinate_rotation<T: Real>(i: usize, sign: f64, angle: T) -> AxisRotation<T> {
    let (s, c) = if sign > 0.0 { angle.sin_cos() } else { (-angle).sin_cos() };
    AxisRotation { i, s, c }
}

/// Rotation about y by `angle`.
fn rot_y<T: Real>(angle: T) -> Matrix3<T> {
    let (s, c) = angle.sin_cos();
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
            JointKind::Revolute | JointKind::Continuous => match Axis::of(&j.axis) {
                Axis::Coordinate(i, sign) => (coordinate_rotation(i, sign, q[0]).matrix(), Vector3::zeros()),
                Axis::General(a) => (axis_angle(&a, q[0]), Vector3::zeros()),
            },
            JointKind::Prismatic => (Matrix3::identity(), cscale(&j.axis, q[0])),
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
        let rj = if j.origin_rot == Matrix3::identity() { *rp } else { mul_cm(rp, &j.origin_rot) };
        let pj = if j.origin_pos == Vector3::zeros() { *pp } else { pp + mul_cv(rp, &j.origin_pos) };
        (rj, pj)
    }

    /// Forward kinematics at `q` into `d`: link poses, motion subspaces and joint motions.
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
            // A child of a root (the world frame) starts from its constant origin.
            let root = self.links[j.parent].parent_joint.is_none();
            let (rj, pj) = if root { (j.origin_rot.map(T::c), j.origin_pos.map(T::c)) } else { self.joint_frame(ji, &d.rot[j.parent], &d.pos[j.parent]) };
            let unrotated = root && j.origin_rot == Matrix3::identity();
            let k = j.idx_v;
            let zero = Vector3::zeros();
            let (r, p) = match j.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    let (r, w) = match Axis::of(&j.axis) {
                        Axis::Coordinate(i, sign) => {
                            let rm = coordinate_rotation(i, sign, q[j.idx_q]);
                            d.motion[ji].0 = rm.matrix();
                            let e = rj.column(i).into_owned();
                            (if unrotated { d.motion[ji].0 } else { rm.right_of(&rj) }, if sign > 0.0 { e } else { -e })
                        }
                        Axis::General(a) => {
                            let rm = axis_angle(&a, q[j.idx_q]);
                            d.motion[ji].0 = rm;
                            (rj * rm, mul_cv(&rj, &a))
                        }
                    };
                    d.s[k] = join(&w, &pj.cross(&w));
                    (r, pj)
                }
                JointKind::Prismatic => {
                    let x = q[j.idx_q];
                    d.motion[ji].1 = cscale(&j.axis, x);
                    let e = match Axis::of(&j.axis) {
                        Axis::Coordinate(i, sign) => {
                            let e = rj.column(i).into_owned();
                            if sign > 0.0 { e } else { -e }
                        }
                        Axis::General(a) => mul_cv(&rj, &a),
                    };
                    d.s[k] = join(&zero, &e);
                    (rj, pj + e * x)
                }
                JointKind::Fixed => (rj, pj),
                JointKind::Planar | JointKind::Floating => {
                    let (rm, pm) = self.joint_motion(ji, q);
                    let (r, p) = if unrotated { (rm, pj + pm) } else { (rj * rm, pj + rj * pm) };
                    if j.kind == JointKind::Planar {
                        d.s[k] = join(&zero, &rj.column(0).into_owned());
                        d.s[k + 1] = join(&zero, &rj.column(2).into_owned());
                        let w = rj.column(1).into_owned();
                        d.s[k + 2] = join(&w, &p.cross(&w));
                    } else {
                        for a in 0..3 {
                            let e = r.column(a).into_owned();
                            d.s[k + a] = join(&zero, &e);
                            d.s[k + 3 + a] = join(&e, &p.cross(&e));
                        }
                    }
                    d.motion[ji] = (rm, pm);
                    (r, p)
                }
            };
            d.rot[li] = r;
            d.pos[li] = p;
        }
    }

    /// The motion of floating joint `ji` (a child of a root) once its child is moved rigidly by the
    /// world motion `h`: o⁻¹ h o M, with o the joint's origin and M = `m` its motion before.
    pub fn moved_joint_motion<T: Real>(&self, ji: usize, h: &Motion<T>, m: &Motion<T>) -> Motion<T> {
        let j = &self.joints[ji];
        let o = Motion { r: j.origin_rot, t: j.origin_pos };
        let hm = h.compose(m);
        if o.r == Matrix3::identity() && o.t == Vector3::zeros() { hm } else { o.inverse().const_compose(&hm).compose_const(&o) }
    }

    /// Moves floating joint `ji` (a child of a root) by the world motion `h` in the joint motions
    /// of `d` only: its motion becomes [`Self::moved_joint_motion`]. The body-frame algorithms read
    /// the joint motions alone (the RNEA), so they see the configuration so moved. The world
    /// quantities (rot, pos, s) stay those before the move: they give whatever moving the floating
    /// root leaves unchanged, as the input matrix (each entry pairs a world wrench with a world
    /// motion subspace, and both move by Ad_h), without a pass over the tree.
    pub fn move_floating_motion<T: Real>(&self, d: &mut Data<T>, ji: usize, h: &Motion<T>) {
        let j = &self.joints[ji];
        debug_assert!(j.kind == JointKind::Floating && self.links[j.parent].parent_joint.is_none(), "not a floating root joint");
        let (r, t) = d.motion[ji];
        let m = self.moved_joint_motion(ji, h, &Motion { r, t });
        d.motion[ji] = (m.r, m.t);
    }

    /// World pose of one link, walking up the tree only (no allocation).
    pub fn link_pose<T: Real>(&self, q: &[T], link: usize) -> (Matrix3<T>, Vector3<T>) {
        let Some(first) = self.links[link].parent_joint else { return (Matrix3::identity(), Vector3::zeros()) };
        // X_world_link = X_1 X_2 ... X_k with X_j = (origin) · (motion), composed from the link
        // upwards: (r, p) ← X_j (r, p), starting from the last joint's motion.
        let (mut r, mut p) = self.joint_motion(first, q);
        let mut ji = first;
        loop {
            let j = &self.joints[ji];
            if j.origin_rot != Matrix3::identity() {
                r = cmul_m(&j.origin_rot, &r);
                p = cmul(&j.origin_rot, &p);
            }
            p += j.origin_pos.map(T::c);
            let Some(next) = self.links[j.parent].parent_joint else { break };
            ji = next;
            let j = &self.joints[ji];
            let x = &q[j.idx_q..j.idx_q + j.nq];
            match j.kind {
                JointKind::Revolute | JointKind::Continuous => match Axis::of(&j.axis) {
                    Axis::Coordinate(i, sign) => {
                        let rm = coordinate_rotation(i, sign, x[0]);
                        r = rm.left_of(&r);
                        p = rm.apply(&p);
                    }
                    Axis::General(a) => {
                        let rm = axis_angle(&a, x[0]);
                        r = rm * r;
                        p = rm * p;
                    }
                },
                JointKind::Prismatic => p += cscale(&j.axis, x[0]),
                JointKind::Fixed => {}
                JointKind::Planar | JointKind::Floating => {
                    let (rm, pm) = self.joint_motion(ji, q);
                    r = rm * r;
                    p = rm * p + pm;
                }
            }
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
