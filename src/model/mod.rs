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

    /// Whether every motion stays in the world x–z plane: revolute axes along ±y, prismatic axes
    /// and joint offsets in the plane, fixed rotations about y only (checked in the root frame,
    /// which is the world for these models).
    pub fn is_planar(&self) -> bool {
        let tol = 1e-9;
        let y = Vector3::y();
        let rot_about_y = |r: &Matrix3<f64>| (r * y - y).norm() < tol;
        self.joints.iter().all(|j| {
            let axis_ok = match j.kind {
                JointKind::Revolute | JointKind::Continuous => j.axis.cross(&y).norm() < tol,
                JointKind::Prismatic => j.axis.dot(&y).abs() < tol,
                JointKind::Fixed => true,
            };
            axis_ok && rot_about_y(&j.origin_rot) && j.origin_pos.y.abs() < tol
        }) && self.links.iter().all(|l| l.com.y.abs() < tol || l.mass == 0.0)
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
