//! The multibody model: an immutable kinematic tree (links, joints, generalized coordinates) built
//! once from a URDF, with kinematics and dynamics as functions of the configuration that are generic
//! over the scalar (`T: Real`) so that dual numbers differentiate them exactly.
//!
//! Conventions: world frame fixed, gravity given in it; link frames as in the URDF (child frame =
//! parent frame · joint origin · joint motion, axis in the joint frame); one generalized coordinate
//! per revolute / continuous (rad) / prismatic (m) joint, in tree order. A planar free-flyer is three
//! virtual joints `free_flyer_x`, `free_flyer_z` (prismatic) and `free_flyer_pitch` (continuous about
//! +y) between a virtual `world` link and the URDF root.

mod dynamics;
pub mod planar;
pub mod urdf;

pub use dynamics::Kinematics;

use nalgebra::{Matrix3, Vector3};

/// Kind of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

impl JointKind {
    /// The URDF type name.
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }
}

/// A rigid link. Inertia about the centre of mass, in the link frame (kg m^2); `com` in the link
/// frame (m).
#[derive(Clone, Debug)]
pub struct Link {
    pub name: String,
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
    /// The joint whose child this link is (None for the root).
    pub parent_joint: Option<usize>,
    /// Line of its `<link>` in the URDF (None for virtual links).
    pub line: Option<u32>,
}

/// A joint of the tree.
#[derive(Clone, Debug)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    pub parent: usize,
    pub child: usize,
    /// Fixed transform parent frame -> joint frame.
    pub origin_rot: Matrix3<f64>,
    pub origin_pos: Vector3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits (lower, upper) for revolute and prismatic joints.
    pub limits: Option<(f64, f64)>,
    /// Index of its generalized coordinate (None for fixed joints).
    pub coord: Option<usize>,
    /// Added by geoflat (free-flyer), not in the URDF.
    pub is_virtual: bool,
    /// Line of its `<joint>` in the URDF (None for virtual joints).
    pub line: Option<u32>,
}

/// The immutable model. Links are stored parents-first (`links[0]` is the root).
#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
    /// Joint index of each generalized coordinate, in tree order.
    pub coords: Vec<usize>,
    /// For each link, the coordinates on the path from the root to it (ascending).
    pub support: Vec<Vec<usize>>,
}

impl Model {
    /// Number of generalized coordinates.
    pub fn nq(&self) -> usize {
        self.coords.len()
    }

    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Coordinate index of the joint named `name`, if it is movable.
    pub fn coord_of_joint(&self, name: &str) -> Option<usize> {
        self.joint_index(name).and_then(|j| self.joints[j].coord)
    }

    pub fn coord_name(&self, c: usize) -> &str {
        &self.joints[self.coords[c]].name
    }

    pub fn coord_kind(&self, c: usize) -> JointKind {
        self.joints[self.coords[c]].kind
    }

    /// Whether the model has a (planar) free-flyer base: virtual joints free_flyer_x/z/pitch.
    pub fn has_free_flyer(&self) -> bool {
        self.joints.iter().any(|j| j.is_virtual)
    }

    /// Coordinates of the free-flyer's x, z and pitch (None without a free-flyer).
    pub fn free_flyer_coords(&self) -> Option<[usize; 3]> {
        let c = urdf::FREE_FLYER_JOINTS.map(|n| self.coord_of_joint(n));
        match c {
            [Some(x), Some(z), Some(p)] => Some([x, z, p]),
            _ => None,
        }
    }

    /// Coordinates of real (URDF) joints, in model order: every coordinate but the free-flyer's.
    pub fn joint_coords(&self) -> Vec<usize> {
        (0..self.nq()).filter(|&c| !self.joints[self.coords[c]].is_virtual).collect()
    }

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
        let massless = |l: &Link| l.mass == 0.0 && l.inertia == Matrix3::zeros();
        // prunable[l]: l and its whole subtree can go (children come after parents).
        let mut prunable = vec![true; n];
        for li in (0..n).rev() {
            let l = &self.links[li];
            let fixed_leaf = l.parent_joint.is_some_and(|j| self.joints[j].kind == JointKind::Fixed && !self.joints[j].is_virtual);
            if !(prunable[li] && fixed_leaf && massless(l) && !keep.contains(&l.name.as_str())) {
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
        let mut support = Vec::new();
        for li in 0..n {
            if !prunable[li] {
                new_index[li] = links.len();
                links.push(self.links[li].clone());
                support.push(self.support[li].clone());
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
        let coords = self.coords.iter().map(|&j| new_joint[j]).collect();
        Model { name: self.name.clone(), links, joints, coords, support }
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
