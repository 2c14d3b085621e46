//! The multibody model: an immutable kinematic tree (links, joints, generalized coordinates) built
//! once from a URDF, with kinematics and dynamics as functions of the configuration that are generic
//! over the scalar (`T: Real`) so that dual numbers differentiate them exactly.
//!
//! Conventions: world frame fixed, gravity given in it; link frames as in the URDF (child frame =
//! parent frame · joint origin · joint motion, axis in the joint frame). Each joint has `nq`
//! configuration coordinates at `idx_q` and `nv` velocity coordinates at `idx_v`, in tree order
//! (Pinocchio's layout): one each for a revolute / continuous (rad) or prismatic (m) joint, none
//! for a fixed one, three (x, z, pitch; q̇ = v) for a planar joint in its frame's x–z plane, and
//! seven (translation, unit quaternion x, y, z, w) with six velocities (linear, angular, in the
//! child frame) for a floating joint. A planar free-flyer is three virtual joints `free_flyer_x`,
//! `free_flyer_z` (prismatic) and `free_flyer_pitch` (continuous about +y) between a virtual `world`
//! link and the URDF root; a spatial one is one floating joint `free_flyer`.
//!
//! [`Model`] is immutable; [`Data`] is the reusable workspace of the algorithms, one per file:
//! [`kinematics`] (poses and motion subspaces), [`crba`] (mass matrix and its derivatives),
//! [`rnea`] (inverse and forward dynamics), [`jacobian`] (point and angular Jacobians), [`com`]
//! (centre of mass, momentum, gravity). Spatial vectors are angular part first (Featherstone's
//! ordering): in the world frame at the world origin for the kinematics and the CRBA, in each link's
//! frame at its origin inside the RNEA (constant link inertias).

pub mod com;
pub mod configuration;
pub mod crba;
pub mod jacobian;
pub mod kinematics;
pub mod rnea;
mod spatial;

pub use kinematics::{Data, axis_angle};
pub(crate) use spatial::mul_cv;

/// Names of the planar free-flyer's virtual joints (x, z along the world axes, pitch about +y).
pub const FREE_FLYER_JOINTS: [&str; 3] = ["free_flyer_x", "free_flyer_z", "free_flyer_pitch"];

use nalgebra::{Matrix3, Vector3};

/// Kind of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis within limits: one coordinate (rad).
    Revolute,
    /// Rotation about the axis without limits: one coordinate (rad).
    Continuous,
    /// Translation along the axis: one coordinate (m).
    Prismatic,
    /// No motion: no coordinate.
    Fixed,
    /// Translation along the joint frame's x and z and rotation about its y: q = (x, z, pitch).
    Planar,
    /// Translation and rotation in space: q = (x, y, z, qx, qy, qz, qw) with a unit quaternion
    /// (normalized when used), v = (linear, angular velocity in the child frame).
    Floating,
}

impl JointKind {
    /// The URDF type name.
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
            JointKind::Planar => "planar",
            JointKind::Floating => "floating",
        }
    }

    /// Numbers of configuration and velocity coordinates (nq, nv).
    pub fn dims(self) -> (usize, usize) {
        match self {
            JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => (1, 1),
            JointKind::Fixed => (0, 0),
            JointKind::Planar => (3, 3),
            JointKind::Floating => (7, 6),
        }
    }
}

/// A rigid link. Inertia about the centre of mass, in the link frame (kg m^2); `com` in the link
/// frame (m).
#[derive(Clone, Debug)]
pub struct Link {
    /// Name in the URDF.
    pub name: String,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, in the link frame (kg m²).
    pub inertia: Matrix3<f64>,
    /// The joint whose child this link is (None for the root).
    pub parent_joint: Option<usize>,
    /// Line of its `<link>` in the URDF (None for virtual links).
    pub line: Option<u32>,
}

impl Link {
    /// No mass and no inertia: a frame (sensor, tool, world and virtual links).
    pub fn is_massless(&self) -> bool {
        self.mass == 0.0 && self.inertia == Matrix3::zeros()
    }
}

/// A joint of the tree.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Name in the URDF.
    pub name: String,
    /// Its type.
    pub kind: JointKind,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Fixed transform parent frame -> joint frame.
    pub origin_rot: Matrix3<f64>,
    /// Fixed translation parent frame -> joint frame (m).
    pub origin_pos: Vector3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits (lower, upper) for revolute and prismatic joints.
    pub limits: Option<(f64, f64)>,
    /// Numbers of its configuration and velocity coordinates and the index of the first of each.
    pub nq: usize,
    /// Number of velocity coordinates.
    pub nv: usize,
    /// Index of its first configuration coordinate in q.
    pub idx_q: usize,
    /// Index of its first velocity coordinate in v.
    pub idx_v: usize,
    /// Added by geoflat (free-flyer), not in the URDF.
    pub is_virtual: bool,
    /// Line of its `<joint>` in the URDF (None for virtual joints).
    pub line: Option<u32>,
}

impl Joint {
    /// Index of its generalized coordinate for a one-coordinate joint (None for fixed joints; the
    /// first coordinate of a planar or floating joint).
    pub fn coord(&self) -> Option<usize> {
        (self.nq > 0).then_some(self.idx_q)
    }
}

/// The immutable model. Links are stored parents-first (`links[0]` is the root).
#[derive(Clone, Debug)]
pub struct Model {
    /// Name in the URDF.
    pub name: String,
    /// The links, the root first, parents before children.
    pub links: Vec<Link>,
    /// The joints (virtual free-flyer joints included).
    pub joints: Vec<Joint>,
    /// Joint index of each configuration coordinate, in tree order.
    pub coords: Vec<usize>,
    /// Joint index of each velocity coordinate, in tree order.
    pub dofs: Vec<usize>,
    /// Name of each configuration coordinate: the joint's for one-coordinate joints, with a
    /// suffix (`_x`, `_z`, `_pitch`; `_x` … `_qw`) for planar and floating joints.
    pub coord_names: Vec<String>,
    /// For each link, the velocity coordinates on the path from the root to it (ascending).
    pub support: Vec<Vec<usize>>,
}

impl Model {
    /// Assemble a model from links (parents first) and joints whose `nq`, `nv` are set: fills
    /// `idx_q`, `idx_v`, the coordinate lists and the supports.
    pub fn new(name: String, links: Vec<Link>, mut joints: Vec<Joint>) -> Model {
        let (mut coords, mut dofs, mut coord_names) = (Vec::new(), Vec::new(), Vec::new());
        let mut support = vec![Vec::new(); links.len()];
        for li in 0..links.len() {
            let Some(ji) = links[li].parent_joint else { continue };
            let j = &mut joints[ji];
            (j.nq, j.nv) = j.kind.dims();
            j.idx_q = coords.len();
            j.idx_v = dofs.len();
            coords.extend(std::iter::repeat_n(ji, j.nq));
            dofs.extend(std::iter::repeat_n(ji, j.nv));
            match j.kind {
                JointKind::Planar => coord_names.extend(["x", "z", "pitch"].map(|s| format!("{}_{s}", j.name))),
                JointKind::Floating => coord_names.extend(["x", "y", "z", "qx", "qy", "qz", "qw"].map(|s| format!("{}_{s}", j.name))),
                _ => coord_names.extend(std::iter::repeat_n(j.name.clone(), j.nq)),
            }
            let mut s = support[j.parent].clone();
            s.extend(j.idx_v..j.idx_v + j.nv);
            support[li] = s;
        }
        Model { name, links, joints, coords, dofs, coord_names, support }
    }

    /// Number of configuration coordinates.
    pub fn nq(&self) -> usize {
        self.coords.len()
    }

    /// Number of velocity coordinates.
    pub fn nv(&self) -> usize {
        self.dofs.len()
    }

    /// Index of the link named `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Coordinate index of the joint named `name`, if it is movable.
    pub fn coord_of_joint(&self, name: &str) -> Option<usize> {
        self.joint_index(name).and_then(|j| self.joints[j].coord())
    }

    /// Name of configuration coordinate `c` (its joint's, or `JOINT_x` etc. for multi-coordinate joints).
    pub fn coord_name(&self, c: usize) -> &str {
        &self.coord_names[c]
    }

    /// Type of the joint of configuration coordinate `c`.
    pub fn coord_kind(&self, c: usize) -> JointKind {
        self.joints[self.coords[c]].kind
    }

    /// Whether the model has a (planar) free-flyer base: virtual joints free_flyer_x/z/pitch.
    pub fn has_free_flyer(&self) -> bool {
        self.joints.iter().any(|j| j.is_virtual)
    }

    /// Coordinates of the free-flyer's x, z and pitch (None without a free-flyer).
    pub fn free_flyer_coords(&self) -> Option<[usize; 3]> {
        let c = FREE_FLYER_JOINTS.map(|n| self.coord_of_joint(n));
        match c {
            [Some(x), Some(z), Some(p)] => Some([x, z, p]),
            _ => None,
        }
    }

    /// The velocity coordinate of configuration coordinate `c` of a one-coordinate or planar
    /// joint (the same index when no floating joint precedes it).
    pub fn velocity_index(&self, c: usize) -> usize {
        let j = &self.joints[self.coords[c]];
        j.idx_v + (c - j.idx_q).min(j.nv.saturating_sub(1))
    }

    /// Coordinates of real (URDF) joints, in model order: every coordinate but the free-flyer's.
    pub fn joint_coords(&self) -> Vec<usize> {
        (0..self.nq()).filter(|&c| !self.joints[self.coords[c]].is_virtual).collect()
    }

    /// Sum of the link masses (kg).
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.mass).sum()
    }

    /// Whether every motion stays in planes parallel to the world x–z plane (see
    /// [`Model::planarity`]).
    pub fn is_planar(&self) -> bool {
        self.planarity().is_ok()
    }

    /// Whether every motion stays in planes parallel to the world x–z plane: revolute axes along
    /// ±y, prismatic axes perpendicular to y, fixed rotations of joint origins about y (so every
    /// frame keeps its y axis along the world's). Offsets along y of joints and centres of mass do
    /// not matter: bodies then move in parallel x–z planes. Otherwise the first joint that leaves
    /// the plane, named with its line in the URDF.
    pub fn planarity(&self) -> std::result::Result<(), String> {
        let tol = 1e-9;
        let y = Vector3::y();
        for j in &self.joints {
            let at = || match j.line {
                Some(l) => format!("joint '{}' (line {l})", j.name),
                None => format!("joint '{}'", j.name),
            };
            let ry = j.origin_rot * y;
            if (ry - y).norm() > tol {
                return Err(format!(
                    "{} has an <origin rpy> that turns its frame's y axis to ({:.3}, {:.3}, {:.3}): planar robots keep every frame's y axis along the world's (rotations about y only)",
                    at(),
                    ry.x,
                    ry.y,
                    ry.z
                ));
            }
            let a = j.axis;
            match j.kind {
                JointKind::Revolute | JointKind::Continuous if a.cross(&y).norm() > tol => {
                    return Err(format!(
                        "{} ({}) turns about ({:.3}, {:.3}, {:.3}): revolute axes of a planar robot are along ±y",
                        at(),
                        j.kind.name(),
                        a.x,
                        a.y,
                        a.z
                    ));
                }
                JointKind::Floating => return Err(format!("{} is floating: it moves in space", at())),
                JointKind::Prismatic if a.dot(&y).abs() > tol => {
                    return Err(format!(
                        "{} (prismatic) slides along ({:.3}, {:.3}, {:.3}): prismatic axes of a planar robot are perpendicular to y",
                        at(),
                        a.x,
                        a.y,
                        a.z
                    ));
                }
                _ => {}
            }
        }
        Ok(())
    }
}

impl Model {
    /// The model without its massless leaves: links with no mass and no inertia hanging by fixed
    /// joints with nothing massive below them (sensor, tool and marker frames), except the links
    /// named in `keep`. They carry no dynamics, and a robot description may hold thousands of them;
    /// coordinates are unchanged. Links keep their order (parents first).
    pub fn without_massless_leaves(&self, keep: &[&str]) -> Model {
        let n = self.links.len();
        // prunable[l]: l and its whole subtree can go (children come after parents).
        let mut prunable = vec![true; n];
        for li in (0..n).rev() {
            let l = &self.links[li];
            let fixed_leaf = l.parent_joint.is_some_and(|j| self.joints[j].kind == JointKind::Fixed && !self.joints[j].is_virtual);
            if !(prunable[li] && fixed_leaf && l.is_massless() && !keep.contains(&l.name.as_str())) {
                prunable[li] = false;
                // An ancestor with a kept descendant is kept too.
                let mut cur = li;
                while let Some(j) = self.links[cur].parent_joint {
                    cur = self.joints[j].parent;
                    if !prunable[cur] {
                        break;
                    }
                    prunable[cur] = false;
                }
            }
        }
        if !prunable.iter().any(|&p| p) {
            return self.clone();
        }
        let mut new_index = vec![usize::MAX; n];
        let mut links = Vec::new();
        for li in 0..n {
            if !prunable[li] {
                new_index[li] = links.len();
                links.push(self.links[li].clone());
            }
        }
        let mut joints = Vec::new();
        let mut new_joint = vec![usize::MAX; self.joints.len()];
        for (ji, j) in self.joints.iter().enumerate() {
            if !prunable[j.child] {
                new_joint[ji] = joints.len();
                let mut j = j.clone();
                j.parent = new_index[j.parent];
                j.child = new_index[j.child];
                joints.push(j);
            }
        }
        for l in &mut links {
            l.parent_joint = l.parent_joint.map(|j| new_joint[j]);
        }
        Model::new(self.name.clone(), links, joints)
    }
}

/// Rotation from URDF roll-pitch-yaw (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)).
pub fn rpy_to_matrix(rpy: [f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}
