//! URDF -> [`Model`] (the only module that reads URDF). [`xml`] reads the text (strict on what
//! the dynamics use, lenient on the rest); this module checks the tree, joint types, limits and
//! inertias, and decides the base.
//!
//! The base. A joint whose parent is an undeclared link named `world` hangs from the world. A
//! `floating` or `planar` joint from a massless root link (usually `world`) is the robot's
//! free-flyer: it is replaced by geoflat's virtual free-flyer joints (for a planar free-flyer
//! `free_flyer_x`, `free_flyer_z` and `free_flyer_pitch` between a virtual `world` link and the
//! joint's child: its coordinates are the child's pose in the world, as /odom gives it). A free-flyer requested for
//! a URDF without such a joint is attached to the URDF's root link; a `world` root welded to the
//! body by a fixed joint gives way to it.

pub mod xml;

use crate::error::{Error, Result, known_names};
use crate::model::{Joint, JointKind, Link, Model, rpy_to_matrix};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::{HashMap, VecDeque};
use xml::{RawJoint, RawJointKind, RawLink, RawRobot};

/// How the base moves when it is not made of URDF joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FreeFlyer {
    /// x–z plane translation and rotation about +y: virtual joints free_flyer_x/z/pitch.
    Planar,
    /// Translation and rotation in space (SE(3)): one floating joint `free_flyer` (see
    /// [`read_spatial`]).
    Spatial,
}

/// What the problem says about the base.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseRequest {
    /// The URDF's joints from the root (the problem lists base joints): a floating root joint is
    /// refused.
    Joints,
    /// This free-flyer.
    FreeFlyer(FreeFlyer),
    /// Whatever the URDF says: a floating / planar root joint is a free-flyer, otherwise the root
    /// is fixed.
    FromUrdf,
}

pub use crate::model::FREE_FLYER_JOINTS;

/// A model read from a URDF, with what was decided about its base and what was noticed on the
/// way.
#[derive(Clone, Debug)]
pub struct Urdf {
    pub model: Model,
    /// The free-flyer attached (None: the root is fixed in the world).
    pub free_flyer: Option<FreeFlyer>,
    /// The URDF joint that the free-flyer replaced, if any.
    pub root_joint: Option<String>,
    /// Things accepted but worth saying (non-unit axes, ignored elements, ...).
    pub warnings: Vec<String>,
}

/// Parse URDF text and build the model; `free_flyer` None takes the base from the URDF (see
/// [`BaseRequest::FromUrdf`]). Warnings are dropped; [`read`] keeps them.
pub fn parse(text: &str, free_flyer: Option<FreeFlyer>) -> Result<Model> {
    let request = free_flyer.map(BaseRequest::FreeFlyer).unwrap_or(BaseRequest::FromUrdf);
    read(text, request).map(|u| u.model)
}

/// Parse URDF text and build the model for a base request.
pub fn read(text: &str, request: BaseRequest) -> Result<Urdf> {
    let raw = xml::read(text)?;
    from_raw(raw, request)
}

/// Name of the spatial free-flyer's floating joint (coordinates `free_flyer_x` … `free_flyer_qw`).
pub const SPATIAL_FREE_FLYER_JOINT: &str = "free_flyer";

/// Parse URDF text into a model with a spatial free-flyer: one floating joint `free_flyer` from a
/// virtual `world` to the body (the child of a floating / planar root joint, or the root link),
/// whose coordinates are the body's pose in the world.
pub fn read_spatial(text: &str) -> Result<Urdf> {
    read(text, BaseRequest::FreeFlyer(FreeFlyer::Spatial))
}

/// Smallest mass accepted for a link that has one (kg); below it a mass is a units slip, and a
/// massless link is written with mass 0.
pub const MIN_MASS: f64 = 1e-9;
/// Largest |xyz| (m) and |rpy| (rad) of an origin.
pub const MAX_OFFSET: f64 = 1e4;
pub const MAX_ANGLE: f64 = 100.0;

fn is_massless(l: &RawLink) -> bool {
    l.inertial.is_none_or(|i| i.mass == 0.0 && i.inertia.iter().all(|&x| x == 0.0))
}

fn where_joint(j: &RawJoint) -> String {
    format!("joint '{}' (line {})", j.name, j.line)
}

fn where_link(l: &RawLink) -> String {
    if l.line == 0 { format!("link '{}'", l.name) } else { format!("link '{}' (line {})", l.name, l.line) }
}

/// Mass, COM and inertia (link frame) of a link, checked.
fn link_inertia(l: &RawLink, warnings: &mut Vec<String>) -> Result<(f64, Vector3<f64>, Matrix3<f64>)> {
    let Some(i) = &l.inertial else { return Ok((0.0, Vector3::zeros(), Matrix3::zeros())) };
    let bad = |why: String| Err(Error::Inertia { link: l.name.clone(), why: format!("{why} (<inertial> at line {})", i.line) });
    let mass = i.mass;
    if mass < 0.0 {
        return bad(format!("mass {mass} kg is negative"));
    }
    if mass > 0.0 && mass < MIN_MASS {
        return bad(format!("mass {mass:e} kg is below {MIN_MASS:e} kg: a units slip? (write 0 for a massless link)"));
    }
    let [ixx, ixy, ixz, iyy, iyz, izz] = i.inertia;
    let i_com = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
    let ev = SymmetricEigen::new(i_com).eigenvalues;
    let scale = ev.abs().max();
    if ev.min() < -1e-9 * scale {
        return bad(format!("the inertia tensor is not positive semidefinite (eigenvalues {:.3e}, {:.3e}, {:.3e} kg m²)", ev[0], ev[1], ev[2]));
    }
    let mut s = [ev[0], ev[1], ev[2]];
    s.sort_by(f64::total_cmp);
    if s[2] > (s[0] + s[1]) * (1.0 + 1e-6) + 1e-12 * scale {
        warnings.push(format!(
            "{}: principal moments {:.3e}, {:.3e}, {:.3e} kg m² violate the triangle inequality (no rigid body has them); used as given",
            where_link(l),
            s[0],
            s[1],
            s[2]
        ));
    }
    if mass == 0.0 && scale > 0.0 {
        warnings.push(format!("{}: zero mass with rotational inertia; used as given", where_link(l)));
    }
    check_origin(&i.origin, &|| format!("link '{}' <inertial> (line {})", l.name, i.line))?;
    let r = rpy_to_matrix(i.origin.rpy);
    Ok((mass, Vector3::from(i.origin.xyz), r * i_com * r.transpose()))
}

fn check_origin(o: &xml::Origin, what: &dyn Fn() -> String) -> Result<()> {
    if o.xyz.iter().any(|x| x.abs() > MAX_OFFSET) {
        return Err(Error::Urdf(format!("{}: <origin xyz=\"{:?}\"> is more than {MAX_OFFSET} m away", what(), o.xyz)));
    }
    if o.rpy.iter().any(|x| x.abs() > MAX_ANGLE) {
        return Err(Error::Urdf(format!("{}: <origin rpy=\"{:?}\"> has an angle beyond ±{MAX_ANGLE} rad", what(), o.rpy)));
    }
    Ok(())
}

/// Build the model from a read URDF.
pub fn from_raw(raw: RawRobot, request: BaseRequest) -> Result<Urdf> {
    build(raw, request)
}

fn build(mut raw: RawRobot, request: BaseRequest) -> Result<Urdf> {
    let mut warnings = std::mem::take(&mut raw.warnings);
    if raw.links.is_empty() {
        return Err(Error::Urdf("the URDF has no links".into()));
    }
    // An undeclared `world` parent is the world.
    if !raw.links.iter().any(|l| l.name == "world") && raw.joints.iter().any(|j| j.parent == "world") {
        raw.links.insert(0, RawLink { name: "world".into(), line: 0, inertial: None });
    }
    let mut by_name: HashMap<&str, usize> = HashMap::new();
    for (i, l) in raw.links.iter().enumerate() {
        if let Some(&first) = by_name.get(l.name.as_str()) {
            return Err(Error::Urdf(format!("link '{}' is defined twice (lines {} and {})", l.name, raw.links[first].line, l.line)));
        }
        by_name.insert(l.name.as_str(), i);
    }
    let mut joint_names: HashMap<&str, usize> = HashMap::new();
    for j in &raw.joints {
        if let Some(&first) = joint_names.get(j.name.as_str()) {
            return Err(Error::Urdf(format!("joint '{}' is defined twice (lines {} and {})", j.name, first, j.line)));
        }
        joint_names.insert(j.name.as_str(), j.line as usize);
    }
    let link_names = || known_names(raw.links.iter().map(|l| l.name.as_str()).take(20));
    let mut parent_joint: Vec<Option<usize>> = vec![None; raw.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); raw.links.len()];
    for (ji, j) in raw.joints.iter().enumerate() {
        let find = |name: &str, kind: &'static str| {
            by_name.get(name).copied().ok_or_else(|| Error::UnknownName {
                kind,
                name: name.to_string(),
                hint: format!(" in {}{}", where_joint(j), link_names()),
            })
        };
        let p = find(&j.parent, "parent link")?;
        let c = find(&j.child, "child link")?;
        if p == c {
            return Err(Error::Urdf(format!("{} connects link '{}' to itself", where_joint(j), j.parent)));
        }
        if let Some(other) = parent_joint[c] {
            return Err(Error::Urdf(format!(
                "link '{}' is the child of two joints, '{}' (line {}) and '{}' (line {}): a URDF is a tree",
                j.child, raw.joints[other].name, raw.joints[other].line, j.name, j.line
            )));
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
        if let Some(m) = &j.mimic {
            return Err(Error::Unsupported(format!("{} mimics joint '{m}': mimic joints are not supported (model it as its own joint)", where_joint(j))));
        }
        if j.kind == RawJointKind::Spherical {
            return Err(Error::Unsupported(format!(
                "{} is a ball (spherical) joint, which URDF does not define; model it as three revolute joints",
                where_joint(j)
            )));
        }
    }
    let roots: Vec<usize> = (0..raw.links.len()).filter(|&i| parent_joint[i].is_none()).collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => return Err(Error::Urdf("the joints form a cycle: no link is the root".into())),
        many => {
            let names: Vec<String> = many.iter().take(10).map(|&i| where_link(&raw.links[i])).collect();
            return Err(Error::Urdf(format!(
                "the URDF is not one tree: {} links have no parent joint ({}{}); every link but the root needs one",
                many.len(),
                names.join(", "),
                if many.len() > 10 { ", ..." } else { "" }
            )));
        }
    };
    // The free-flyer: a floating / planar joint from a massless root, or the request.
    let root_float = match children[root].as_slice() {
        [j] if is_massless(&raw.links[root]) && matches!(raw.joints[*j].kind, RawJointKind::Floating | RawJointKind::Planar) => Some(*j),
        _ => None,
    };
    for (ji, j) in raw.joints.iter().enumerate() {
        if matches!(j.kind, RawJointKind::Floating | RawJointKind::Planar) && Some(ji) != root_float {
            return Err(Error::Unsupported(format!(
                "{} is {}, but only the base may float: a {} joint must be the only joint of a massless root link (usually `world`)",
                where_joint(j),
                j.kind.name(),
                j.kind.name()
            )));
        }
    }
    // body: the URDF link the free-flyer moves; drop: URDF joints the free-flyer replaces.
    let (free_flyer, body, replaced) = match (request, root_float) {
        (BaseRequest::Joints, Some(j)) => {
            let j = &raw.joints[j];
            return Err(Error::Problem(format!(
                "{} is {}: the URDF's base is a free-flyer, but the problem lists base joints; declare `base: {{free_flyer: planar}}` (or leave `base` out)",
                where_joint(j),
                j.kind.name()
            )));
        }
        (BaseRequest::FromUrdf, Some(ji)) => {
            let j = &raw.joints[ji];
            match j.kind {
                RawJointKind::Planar => (Some(FreeFlyer::Planar), by_name[j.child.as_str()], Some(ji)),
                // A floating root joint: the spatial free-flyer (as `base: {free_flyer: spatial}`).
                _ => (Some(FreeFlyer::Spatial), by_name[j.child.as_str()], Some(ji)),
            }
        }
        (BaseRequest::FreeFlyer(ff), Some(ji)) => (Some(ff), by_name[raw.joints[ji].child.as_str()], Some(ji)),
        (BaseRequest::FreeFlyer(ff), None) => {
            // A `world` root welded to one body gives way to the free-flyer.
            match children[root].as_slice() {
                [j] if raw.links[root].name == "world" && is_massless(&raw.links[root]) && raw.joints[*j].kind == RawJointKind::Fixed => {
                    let jj = &raw.joints[*j];
                    warnings.push(format!("{} welds '{}' to the world; the problem's free-flyer replaces it", where_joint(jj), jj.child));
                    (Some(ff), by_name[jj.child.as_str()], Some(*j))
                }
                _ => (Some(ff), root, None),
            }
        }
        (BaseRequest::Joints | BaseRequest::FromUrdf, None) => (None, root, None),
    };
    let mut links: Vec<Link> = Vec::new();
    let mut joints: Vec<Joint> = Vec::new();
    let joint = |name: &str, kind, parent, child, axis| Joint {
        name: name.into(),
        kind,
        parent,
        child,
        origin_rot: Matrix3::identity(),
        origin_pos: Vector3::zeros(),
        axis,
        limits: None,
        nq: 0,
        nv: 0,
        idx_q: 0,
        idx_v: 0,
        is_virtual: true,
        line: None,
    };
    let virtual_link = |name: String, parent_joint| Link { name, mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros(), parent_joint, line: None };
    if free_flyer.is_some() && raw.links[body].name == "world" {
        return Err(Error::Urdf(format!(
            "{} is the root and holds the robot by joints: a free-flyer needs the robot's body as the root (or a floating joint from `world` to it)",
            where_link(&raw.links[body])
        )));
    }
    if free_flyer == Some(FreeFlyer::Spatial) {
        links.push(virtual_link("world".into(), None));
        links.push(virtual_link(raw.links[body].name.clone(), Some(0)));
        joints.push(joint(SPATIAL_FREE_FLYER_JOINT, JointKind::Floating, 0, 1, Vector3::z()));
    }
    if free_flyer == Some(FreeFlyer::Planar) {
        if let Some(ji) = replaced {
            let j = &raw.joints[ji];
            if j.origin != xml::Origin::default() {
                warnings.push(format!(
                    "{}: its <origin> is ignored: the free-flyer's coordinates are the pose of '{}' in the world (as /odom gives it)",
                    where_joint(j),
                    j.child
                ));
            }
            if j.kind == RawJointKind::Planar {
                let a = Vector3::from(j.axis);
                if a.norm() < 1e-12 || a.cross(&Vector3::y()).norm() > 1e-6 * a.norm() {
                    return Err(Error::Unsupported(format!(
                        "{} is planar with normal {:?}: geoflat's planar robots move in the world x–z plane, so the normal (<axis>) must be along y",
                        where_joint(j),
                        j.axis
                    )));
                }
            }
        }
        let axes = [Vector3::x(), Vector3::z(), Vector3::y()];
        let kinds = [JointKind::Prismatic, JointKind::Prismatic, JointKind::Continuous];
        links.push(virtual_link("world".into(), None));
        for (k, name) in FREE_FLYER_JOINTS.iter().enumerate() {
            let child = links.len();
            let link_name = if k < 2 { format!("free_flyer_link_{k}") } else { raw.links[body].name.clone() };
            links.push(virtual_link(link_name, Some(joints.len())));
            joints.push(joint(name, kinds[k], child - 1, child, axes[k]));
        }
    }
    // Breadth-first from the body: parents before children; replaced joints and the links above
    // the body are left out.
    let mut model_index: Vec<Option<usize>> = vec![None; raw.links.len()];
    let mut queue = VecDeque::from([body]);
    while let Some(ul) = queue.pop_front() {
        let l = &raw.links[ul];
        let (mass, com, inertia) = link_inertia(l, &mut warnings)?;
        let line = (l.line > 0).then_some(l.line);
        let mi = if ul == body && free_flyer.is_some() {
            let idx = links.len() - 1; // the free-flyer's last virtual child is the body
            links[idx].mass = mass;
            links[idx].com = com;
            links[idx].inertia = inertia;
            links[idx].line = line;
            idx
        } else {
            links.push(Link { name: l.name.clone(), mass, com, inertia, parent_joint: None, line });
            links.len() - 1
        };
        model_index[ul] = Some(mi);
        if ul != body {
            let uj = parent_joint[ul].ok_or_else(|| Error::Urdf(format!("internal: {} has no parent joint", where_link(l))))?;
            let j = &raw.joints[uj];
            let parent = model_index[by_name[j.parent.as_str()]].ok_or_else(|| Error::Urdf(format!("internal: parent of {} not built", where_joint(j))))?;
            let kind = match j.kind {
                RawJointKind::Revolute => JointKind::Revolute,
                RawJointKind::Continuous => JointKind::Continuous,
                RawJointKind::Prismatic => JointKind::Prismatic,
                RawJointKind::Fixed => JointKind::Fixed,
                RawJointKind::Floating | RawJointKind::Planar | RawJointKind::Spherical => {
                    return Err(Error::Unsupported(format!("{} is {} inside the tree", where_joint(j), j.kind.name())));
                }
            };
            check_origin(&j.origin, &|| where_joint(j))?;
            let axis = Vector3::from(j.axis);
            let an = axis.norm();
            if kind != JointKind::Fixed {
                if an < 1e-12 {
                    return Err(Error::Urdf(format!("{}: <axis xyz=\"{:?}\"> is zero", where_joint(j), j.axis)));
                }
                if (an - 1.0).abs() > 1e-6 {
                    warnings.push(format!("{}: <axis xyz=\"{:?}\"> is not a unit vector (norm {an:.6}); normalized", where_joint(j), j.axis));
                }
            }
            let limits = match (kind, j.limit) {
                (JointKind::Revolute | JointKind::Prismatic, Some((lo, hi))) => {
                    if lo > hi {
                        return Err(Error::Urdf(format!("{}: <limit lower=\"{lo}\" upper=\"{hi}\"> has lower > upper", where_joint(j))));
                    }
                    // lower = upper (urdfdom's default 0, 0 when only effort/velocity are given)
                    // bounds nothing: the joint is unlimited.
                    (lo < hi).then_some((lo, hi))
                }
                _ => None,
            };
            links[mi].parent_joint = Some(joints.len());
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent,
                child: mi,
                origin_rot: rpy_to_matrix(j.origin.rpy),
                origin_pos: Vector3::from(j.origin.xyz),
                axis: if an > 0.0 { axis / an } else { Vector3::x() },
                limits,
                nq: 0,
                nv: 0,
                idx_q: 0,
                idx_v: 0,
                is_virtual: false,
                line: Some(j.line),
            });
        }
        for &cj in &children[ul] {
            if Some(cj) != replaced {
                queue.push_back(by_name[raw.joints[cj].child.as_str()]);
            }
        }
    }
    let model = Model::new(raw.name.clone(), links, joints);
    if model.total_mass() <= 0.0 {
        let massless: Vec<&str> = raw.links.iter().map(|l| l.name.as_str()).take(10).collect();
        return Err(Error::Urdf(format!(
            "no link has a mass: geoflat needs each body's <inertial> with a positive <mass> and its <inertia> (massless here: {}{})",
            massless.join(", "),
            if raw.links.len() > 10 { ", ..." } else { "" }
        )));
    }
    Ok(Urdf { model, free_flyer, root_joint: replaced.map(|j| raw.joints[j].name.clone()), warnings })
}
