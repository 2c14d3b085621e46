//! URDF -> [`Model`] conversion (the only module that knows urdf-rs). Validates the tree, joint
//! types and inertias, and inserts the virtual joints of a planar free-flyer.

use super::{Joint, JointKind, Link, Model, rpy_to_matrix};
use crate::error::{Error, Result, known_names};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::HashMap;

/// How the base moves when it is not made of URDF joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FreeFlyer {
    /// x–z plane translation and rotation about +y: virtual joints free_flyer_x/z/pitch.
    Planar,
}

/// Names of the planar free-flyer's virtual joints.
pub const FREE_FLYER_JOINTS: [&str; 3] = ["free_flyer_x", "free_flyer_z", "free_flyer_pitch"];

/// Parse URDF text (urdf-rs) and build the model.
pub fn parse(text: &str, free_flyer: Option<FreeFlyer>) -> Result<Model> {
    if text.trim().is_empty() {
        return Err(Error::Urdf("the URDF is empty".into()));
    }
    let robot = urdf_rs::read_from_string(text).map_err(|e| Error::Urdf(e.to_string()))?;
    from_robot(&robot, free_flyer)
}

fn check_inertia(name: &str, mass: f64, i: &Matrix3<f64>) -> Result<()> {
    let bad = |why: String| Err(Error::Inertia { link: name.to_string(), why });
    if !mass.is_finite() || mass < 0.0 {
        return bad(format!("mass {mass} must be finite and non-negative"));
    }
    if i.iter().any(|x| !x.is_finite()) {
        return bad("inertia has a non-finite entry".into());
    }
    let ev = SymmetricEigen::new(*i).eigenvalues;
    let scale = ev.abs().max().max(1e-300);
    if ev.min() < -1e-9 * scale {
        return bad(format!("inertia tensor is not positive semidefinite (eigenvalues {:.3e}, {:.3e}, {:.3e})", ev[0], ev[1], ev[2]));
    }
    let mut s = ev.as_slice().to_vec();
    s.sort_by(f64::total_cmp);
    if s[2] > s[0] + s[1] + 1e-9 * scale {
        return bad("principal moments violate the triangle inequality (no physical body has them)".into());
    }
    if mass == 0.0 && scale > 1e-300 && ev.max() > 0.0 {
        return bad("zero mass with nonzero rotational inertia".into());
    }
    Ok(())
}

/// Build the model from a parsed URDF.
pub fn from_robot(robot: &urdf_rs::Robot, free_flyer: Option<FreeFlyer>) -> Result<Model> {
    if robot.links.is_empty() {
        return Err(Error::Urdf("the URDF has no links".into()));
    }
    let mut by_name: HashMap<&str, usize> = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if by_name.insert(l.name.as_str(), i).is_some() {
            return Err(Error::Urdf(format!("link '{}' is defined twice", l.name)));
        }
    }
    let mut parent_of: HashMap<usize, usize> = HashMap::new(); // child link -> urdf joint index
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let link_names = || known_names(robot.links.iter().map(|l| l.name.as_str()));
    for (ji, j) in robot.joints.iter().enumerate() {
        let p = *by_name.get(j.parent.link.as_str()).ok_or_else(|| Error::UnknownName {
            kind: "parent link",
            name: j.parent.link.clone(),
            hint: format!(" in joint '{}'{}", j.name, link_names()),
        })?;
        let c = *by_name.get(j.child.link.as_str()).ok_or_else(|| Error::UnknownName {
            kind: "child link",
            name: j.child.link.clone(),
            hint: format!(" in joint '{}'{}", j.name, link_names()),
        })?;
        if parent_of.insert(c, ji).is_some() {
            return Err(Error::Urdf(format!("link '{}' has two parent joints: the URDF must be a tree", j.child.link)));
        }
        children[p].push(ji);
        match j.joint_type {
            urdf_rs::JointType::Floating | urdf_rs::JointType::Planar | urdf_rs::JointType::Spherical => {
                return Err(Error::Unsupported(format!(
                    "joint '{}' is of type {:?}; use revolute/continuous/prismatic/fixed joints, or declare the base as a free_flyer in the problem file",
                    j.name, j.joint_type
                )));
            }
            _ => {}
        }
        if j.mimic.is_some() {
            return Err(Error::Unsupported(format!("joint '{}' mimics another joint (mimic joints are not supported)", j.name)));
        }
    }
    let roots: Vec<usize> = (0..robot.links.len()).filter(|i| !parent_of.contains_key(i)).collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots.iter().map(|&i| robot.links[i].name.as_str()).collect();
        return Err(Error::Urdf(format!("the URDF must have exactly one root link, found {}: {}", roots.len(), names.join(", "))));
    }
    let mut links = Vec::new();
    let mut joints: Vec<Joint> = Vec::new();
    let mut coords = Vec::new();
    // Virtual free-flyer chain.
    if let Some(FreeFlyer::Planar) = free_flyer {
        let axes = [Vector3::x(), Vector3::z(), Vector3::y()];
        let kinds = [JointKind::Prismatic, JointKind::Prismatic, JointKind::Continuous];
        links.push(Link { name: "world".into(), mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros(), parent_joint: None });
        for k in 0..3 {
            let child = links.len();
            let name = if k < 2 { format!("free_flyer_link_{k}") } else { robot.links[roots[0]].name.clone() };
            links.push(Link { name, mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros(), parent_joint: Some(joints.len()) });
            coords.push(joints.len());
            joints.push(Joint {
                name: FREE_FLYER_JOINTS[k].into(),
                kind: kinds[k],
                parent: child - 1,
                child,
                origin_rot: Matrix3::identity(),
                origin_pos: Vector3::zeros(),
                axis: axes[k],
                limits: None,
                coord: Some(k),
                is_virtual: true,
            });
        }
    }
    // Breadth-first from the root: parents before children.
    let mut urdf_to_model: HashMap<usize, usize> = HashMap::new();
    let mut queue = std::collections::VecDeque::from([roots[0]]);
    while let Some(ul) = queue.pop_front() {
        let l = &robot.links[ul];
        let mass = l.inertial.mass.value;
        let ii = &l.inertial.inertia;
        let i_origin = Matrix3::new(ii.ixx, ii.ixy, ii.ixz, ii.ixy, ii.iyy, ii.iyz, ii.ixz, ii.iyz, ii.izz);
        check_inertia(&l.name, mass, &i_origin)?;
        let r = rpy_to_matrix(*l.inertial.origin.rpy);
        let inertia = r * i_origin * r.transpose();
        let com = Vector3::from(*l.inertial.origin.xyz);
        if com.iter().any(|x| !x.is_finite()) {
            return Err(Error::Inertia { link: l.name.clone(), why: "non-finite inertial origin".into() });
        }
        let mi = if parent_of.contains_key(&ul) {
            let idx = links.len();
            links.push(Link { name: l.name.clone(), mass, com, inertia, parent_joint: None });
            idx
        } else if free_flyer.is_some() {
            let idx = links.len() - 1; // the free-flyer's last virtual child is the root
            links[idx].mass = mass;
            links[idx].com = com;
            links[idx].inertia = inertia;
            idx
        } else {
            links.push(Link { name: l.name.clone(), mass, com, inertia, parent_joint: None });
            0
        };
        urdf_to_model.insert(ul, mi);
        if let Some(&uj) = parent_of.get(&ul) {
            let j = &robot.joints[uj];
            let parent = urdf_to_model[&by_name[j.parent.link.as_str()]];
            let kind = match j.joint_type {
                urdf_rs::JointType::Revolute => JointKind::Revolute,
                urdf_rs::JointType::Continuous => JointKind::Continuous,
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                _ => JointKind::Fixed,
            };
            let axis = Vector3::from(*j.axis.xyz);
            let an = axis.norm();
            if kind != JointKind::Fixed && (!an.is_finite() || an < 1e-12) {
                return Err(Error::Urdf(format!("joint '{}' has a zero or non-finite axis", j.name)));
            }
            let xyz = Vector3::from(*j.origin.xyz);
            let rpy = *j.origin.rpy;
            if xyz.iter().chain(rpy.iter()).any(|x| !x.is_finite()) {
                return Err(Error::Urdf(format!("joint '{}' has a non-finite origin", j.name)));
            }
            let limits = match kind {
                JointKind::Revolute | JointKind::Prismatic => {
                    let (lo, hi) = (j.limit.lower, j.limit.upper);
                    if !(lo.is_finite() && hi.is_finite()) || lo >= hi {
                        return Err(Error::Urdf(format!("joint '{}' ({kind:?}) needs limits lower < upper, found [{lo}, {hi}]", j.name)));
                    }
                    Some((lo, hi))
                }
                _ => None,
            };
            let coord = if kind == JointKind::Fixed {
                None
            } else {
                coords.push(joints.len());
                Some(coords.len() - 1)
            };
            links[mi].parent_joint = Some(joints.len());
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child: mi,
                origin_rot: rpy_to_matrix(rpy),
                origin_pos: xyz,
                axis: axis / an.max(1e-300),
                limits,
                coord,
                is_virtual: false,
            });
        }
        for &cj in &children[ul] {
            queue.push_back(by_name[robot.joints[cj].child.link.as_str()]);
        }
    }
    let mut names = std::collections::HashSet::new();
    for j in &joints {
        if !names.insert(j.name.as_str()) {
            return Err(Error::Urdf(format!("joint '{}' is defined twice", j.name)));
        }
    }
    let mut support = vec![Vec::new(); links.len()];
    for li in 0..links.len() {
        let mut path = Vec::new();
        let mut cur = li;
        while let Some(ji) = links[cur].parent_joint {
            if let Some(c) = joints[ji].coord {
                path.push(c);
            }
            cur = joints[ji].parent;
        }
        path.sort_unstable();
        support[li] = path;
    }
    let model = Model { name: robot.name.clone(), links, joints, coords, support };
    if model.total_mass() <= 0.0 {
        return Err(Error::Inertia { link: "(all)".into(), why: "the robot has zero total mass".into() });
    }
    Ok(model)
}
