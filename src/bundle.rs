//! The principal bundle Q -> S = Q/G of a robot: which coordinates the symmetry group moves, the
//! shape coordinates, the group action, the reference trivialization q = g · q0(s) induced by a
//! link, and the actuated forces F. Built from a [`Model`] and a [`Problem`], with every
//! inconsistency between them reported as an [`Error`].

use crate::error::{Error, Result, known_names};
use crate::fem::ShapeSpace;
use crate::lie::{Group, Motion};
use crate::model::FREE_FLYER_JOINTS;
use crate::model::{Data, JointKind, Model, mul_cv};
use crate::problem::{ActuatorKind, FreeFlyerKind, Problem, ReferencePoint, Symmetry, SymmetryKind};
use crate::real::Real;
use nalgebra::{DMatrix, Vector3, Vector6};
use num_dual::Dual64;

/// The domain of one shape coordinate (a factor of the shape space).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum ShapeDomain {
    /// A continuous joint: S^1 = [0, 2 pi) periodic (rad).
    Circle,
    /// A joint with limits: [lower, upper] (rad or m).
    Interval {
        /// Lower limit (rad or m).
        lower: f64,
        /// Upper limit (rad or m).
        upper: f64,
    },
}

/// One input of an actuator.
#[derive(Clone, Debug)]
pub enum Input {
    /// Force along `dir` (link frame) at `point` (link frame).
    Force {
        /// The link it acts on.
        link: usize,
        /// Point of application in the link frame (m).
        point: Vector3<f64>,
        /// Unit direction in the link frame.
        dir: Vector3<f64>,
    },
    /// Torque about `axis` (link frame).
    Torque {
        /// The link it acts on.
        link: usize,
        /// Unit axis in the link frame.
        axis: Vector3<f64>,
    },
    /// Effort on a coordinate.
    Joint {
        /// The configuration coordinate it drives.
        coord: usize,
    },
}

/// A named actuator and the inputs it contributes.
#[derive(Clone, Debug)]
pub struct Actuator {
    /// The actuator's name in the problem file.
    pub name: String,
    /// Its inputs (one column of F each).
    pub inputs: Vec<Input>,
}

/// The bundle structure of one robot (immutable).
#[derive(Clone, Debug)]
pub struct Bundle {
    /// The multibody model (free-flyer joints included).
    pub model: Model,
    /// The symmetry group G.
    pub group: Group,
    /// Gravity in the world frame (m/s²).
    pub gravity: Vector3<f64>,
    /// Coordinates moved by G (the leading base joints), in chain order.
    pub sym_coords: Vec<usize>,
    /// The shape coordinates s_0, …, s_{d−1} (every coordinate G does not move), in model order.
    pub shape_coords: Vec<usize>,
    /// S = the product of one factor per shape coordinate (continuous joint: circle; joint with
    /// limits: interval).
    pub space: ShapeSpace,
    /// Link whose frame is moved by the symmetry coordinates (child of the last symmetry joint).
    pub sym_frame: usize,
    /// Pose of the symmetry frame when all symmetry coordinates are zero, and the world (x, z)
    /// displacement per unit of each prismatic symmetry coordinate (planar bases).
    sym_origin: Motion<f64>,
    sym_axes: Vec<[f64; 2]>,
    sym_revolute: Option<usize>,
    /// The floating joint whose pose G moves (a spatial free-flyer).
    floating: Option<usize>,
    /// The origin of the trivializations that links induce (see [`Bundle::link_group_component`]).
    pub reference_point: ReferencePoint,
    /// The actuators, in the problem file's order (the order of the inputs u).
    pub actuators: Vec<Actuator>,
    /// What was accepted but is worth saying (from the URDF and the problem).
    pub warnings: Vec<String>,
}

/// A configuration q = h · q0(s) of a floating-base bundle ([`Bundle::floating_configuration_at`]).
#[derive(Clone, Debug)]
pub struct FloatingConfiguration<T: Real> {
    /// q0(s): the shape, every other coordinate neutral (the floating joint at the identity).
    pub neutral: Vec<T>,
    /// The kinematics at q0(s).
    pub kinematics: Data<T>,
    /// h: the world motion of the floating joint's child from q0(s) to q.
    pub motion: Motion<T>,
    /// The floating joint.
    pub joint: usize,
}

impl<T: Real> FloatingConfiguration<T> {
    /// Kinematics for the forces at q, in the scalar `f` maps to (Taylor jets truncated): the
    /// joint motions at q, which are all the RNEA reads, and the world quantities at q0(s), which
    /// give the input matrix at q (it is invariant under moving the floating root,
    /// [`Model::move_floating_motion`]). Not q's link poses.
    pub fn forces_kinematics<U: Real>(&self, model: &Model, f: impl Fn(&T) -> U) -> Data<U> {
        let mut d = self.kinematics.map(&f);
        model.move_floating_motion(&mut d, self.joint, &Motion { r: self.motion.r.map(|x| f(&x)), t: self.motion.t.map(|x| f(&x)) });
        d
    }

    /// The floating joint's motion at q (its child's pose in its frame), o⁻¹ h o for its origin
    /// o ([`Model::moved_joint_motion`] from the identity at q0(s)): its body velocity is the
    /// joint's velocity coordinates.
    pub fn joint_motion(&self, model: &Model) -> Motion<T> {
        model.moved_joint_motion(self.joint, &self.motion, &Motion::identity())
    }
}

/// Gravity must leave G a symmetry. Its component along the world translations of G is absorbed
/// by them (a uniform field is a proper acceleration of the whole robot, as in ÿ + g); the rest
/// must not change the potential along G: ∂P⊥/∂q = 0 for every symmetry coordinate (checked at a
/// few configurations). A planar robot also needs gravity in its x–z plane. Returns warnings for
/// an unusual but valid gravity.
fn check_gravity(model: &Model, sym: &[usize], g: &Vector3<f64>) -> Result<Vec<String>> {
    let mut warnings = Vec::new();
    let gn = g.norm();
    if gn == 0.0 {
        warnings.push("gravity is zero (a robot in free fall or in space)".into());
        return Ok(warnings);
    }
    let spatial = model.joints.iter().any(|j| j.kind == JointKind::Floating);
    if !spatial && g.y.abs() > 1e-9 * gn {
        return Err(Error::Problem(format!(
            "gravity [{}, {}, {}] has a component along y, out of the x–z plane in which a planar robot moves (planar robots: gravity in x–z, usually [0, 0, -9.81])",
            g.x, g.y, g.z
        )));
    }
    if g.z > 0.0 && g.x.abs() < g.z {
        warnings.push(format!("gravity [{}, {}, {}] points up (+z); the convention is [0, 0, -9.81]", g.x, g.y, g.z));
    }
    // World translation directions of G, orthonormalized; g_perp is what they cannot absorb.
    let kin0 = model.kinematics(&model.neutral());
    let mut basis: Vec<Vector3<f64>> = if spatial { vec![Vector3::x(), Vector3::y(), Vector3::z()] } else { Vec::new() };
    for &c in sym.iter().filter(|_| !spatial) {
        if model.coord_kind(c) == JointKind::Prismatic {
            let mut a = kin0.s[c].fixed_rows::<3>(3).into_owned();
            for b in &basis {
                a -= *b * b.dot(&a);
            }
            if a.norm() > 1e-9 {
                basis.push(a.normalize());
            }
        }
    }
    let mut g_perp = *g;
    for b in &basis {
        g_perp -= *b * b.dot(g);
    }
    if g_perp.norm() <= 1e-12 * gn {
        return Ok(warnings);
    }
    let total_mass = model.total_mass();
    let zeros = vec![0.0; model.nq()];
    let mut worst: Option<(usize, f64, Vec<f64>)> = None;
    for trial in 0..4 {
        let q: Vec<f64> = (0..model.nq()).map(|c| ((c * 7 + trial * 13) % 17) as f64 / 17.0 * 2.0 - 1.0 + 0.1 * trial as f64).collect();
        let mut kin = model.kinematics(&q);
        let scale = total_mass * g_perp.norm() * kin.pos.iter().map(|p| p.norm()).fold(1.0, f64::max);
        let tau = model.inverse_dynamics(&mut kin, &zeros, &zeros, &g_perp);
        for &c in sym {
            let r = tau[c].abs() / scale;
            if r > 1e-9 && worst.as_ref().is_none_or(|w| r > w.1) {
                worst = Some((c, tau[c], q.clone()));
            }
        }
    }
    if let Some((c, tau, q)) = worst {
        let unit = if model.coord_kind(c) == JointKind::Prismatic { "N" } else { "N m" };
        let at: Vec<String> = (0..model.nq()).map(|k| format!("{} = {:.2}", model.coord_name(k), q[k])).collect();
        return Err(Error::Problem(format!(
            "the symmetry is not one: gravity [{}, {}, {}] changes the potential along symmetry joint '{}' (∂P/∂q = {tau:.4} {unit} at {}); gravity is absorbed only along translations of G, so G must not contain this motion",
            g.x,
            g.y,
            g.z,
            model.coord_name(c),
            at.join(", ")
        )));
    }
    Ok(warnings)
}

impl Bundle {
    /// The bundle of `model` under `problem`'s symmetry, shape space and actuation (checked: gravity, rank F = dim G).
    pub fn new(model: Model, problem: &Problem) -> Result<Bundle> {
        Bundle::with_warnings(model, problem, Vec::new())
    }

    /// [`Bundle::new`], carrying the warnings of the URDF reader along.
    pub fn with_warnings(model: Model, problem: &Problem, mut model_warnings: Vec<String>) -> Result<Bundle> {
        let joint_names = || known_names(model.joints.iter().filter(|j| j.kind != JointKind::Fixed).map(|j| j.name.as_str()));
        let coord_named = |name: &str, what: &str| -> Result<usize> {
            match model.joint_index(name) {
                None => Err(Error::UnknownName { kind: "joint", name: name.into(), hint: format!(" in {what}{}", joint_names()) }),
                Some(j) => model.joints[j].coord().ok_or_else(|| Error::Problem(format!("joint '{name}' in {what} is fixed: it has no motion"))),
            }
        };
        // Base coordinates and symmetry coordinates.
        let (base, sym): (Vec<usize>, Vec<usize>) = match (&problem.base.joints, problem.base.free_flyer, &problem.symmetry) {
            (Some(joints), None, Symmetry::Joints(symj)) => {
                let base: Vec<usize> = joints.iter().map(|n| coord_named(n, "base.joints")).collect::<Result<_>>()?;
                let mut sym = Vec::new();
                for n in symj {
                    if !joints.contains(n) {
                        model.joint_index(n).ok_or_else(|| Error::UnknownName {
                            kind: "joint",
                            name: n.clone(),
                            hint: format!(" in symmetry{}", joint_names()),
                        })?;
                        return Err(Error::Problem(format!("symmetry joint '{n}' is missing from base.joints (the group moves the base)")));
                    }
                    sym.push(coord_named(n, "symmetry")?);
                }
                (base, sym)
            }
            (Some(_), None, Symmetry::Kind(k)) => {
                return Err(Error::Problem(
                    format!("symmetry: {k:?} is for a free-flyer base; with base joints list the symmetry joints, e.g. [base_x, base_z]").to_lowercase(),
                ));
            }
            (None, Some(FreeFlyerKind::Planar), Symmetry::Kind(k)) => {
                let base: Vec<usize> = FREE_FLYER_JOINTS.iter().map(|n| coord_named(n, "free_flyer")).collect::<Result<_>>()?;
                let sym = match k {
                    SymmetryKind::Translation => base[..2].to_vec(),
                    SymmetryKind::Rigid => base.clone(),
                };
                (base, sym)
            }
            (None, Some(FreeFlyerKind::Planar), Symmetry::Joints(_)) => {
                return Err(Error::Problem("with a free-flyer base, symmetry is `translation` or `rigid`".into()));
            }
            (None, Some(FreeFlyerKind::Spatial), Symmetry::Kind(SymmetryKind::Rigid)) => {
                let j =
                    model.joint_index(crate::io::urdf::SPATIAL_FREE_FLYER_JOINT).filter(|&j| model.joints[j].kind == JointKind::Floating).ok_or_else(|| {
                        Error::Problem(
                            "base: {free_flyer: spatial} needs the model's floating free-flyer joint (read the URDF with the spatial free-flyer)".into(),
                        )
                    })?;
                let coords: Vec<usize> = (model.joints[j].idx_q..model.joints[j].idx_q + 7).collect();
                (coords.clone(), coords)
            }
            (None, Some(FreeFlyerKind::Spatial), Symmetry::Kind(SymmetryKind::Translation)) => {
                return Err(Error::Unsupported(
                    "a spatial free-flyer with translation symmetry (G = R^3) has SO(3) in its shape space, which geoflat cannot mesh: use `symmetry: rigid` (G = SE(3))".into(),
                ));
            }
            (None, Some(FreeFlyerKind::Spatial), Symmetry::Joints(_)) => {
                return Err(Error::Problem("with a free-flyer base, symmetry is `translation` or `rigid`".into()));
            }
            _ => return Err(Error::Problem("base needs exactly one of joints or free_flyer".into())),
        };
        if sym.is_empty() {
            return Err(Error::Problem("symmetry is empty: list the base joints whose motions form G".into()));
        }
        let floating = match problem.base.free_flyer {
            Some(FreeFlyerKind::Spatial) => Some(model.coords[sym[0]]),
            _ => None,
        };
        // Base joints must form a chain from the root, symmetry joints leading (a floating joint is
        // one joint from the root).
        let root = 0usize;
        let mut expect_parent = root;
        for (i, &c) in base.iter().enumerate().filter(|_| floating.is_none()) {
            let j = &model.joints[model.coords[c]];
            if j.parent != expect_parent {
                let mut p = j.parent;
                let mut ok = false;
                // allow fixed joints in between
                while let Some(pj) = model.links[p].parent_joint {
                    if model.joints[pj].kind != JointKind::Fixed {
                        break;
                    }
                    p = model.joints[pj].parent;
                    if p == expect_parent {
                        ok = true;
                        break;
                    }
                }
                if !ok {
                    return Err(Error::Problem(format!(
                        "base joint '{}' does not continue the base chain from the root link '{}' (base joints must be listed root first)",
                        j.name, model.links[root].name
                    )));
                }
            }
            if i < sym.len() && base[i] != sym[i] {
                return Err(Error::Problem("symmetry joints must be the first base joints from the root, in chain order".into()));
            }
            expect_parent = j.child;
        }
        if floating.is_none()
            && let Err(why) = model.planarity()
        {
            return Err(Error::Unsupported(format!("the robot is not planar: {why}; this version solves planar robots (x–z plane)")));
        }
        let gravity = Vector3::from(problem.gravity);
        let mut warnings = check_gravity(&model, &sym, &gravity)?;
        // Classify the group.
        let kin = model.kinematics(&model.neutral());
        let sym_frame = model.joints[model.coords[*sym.last().unwrap_or(&0)]].child;
        let mut sym_axes = Vec::new();
        let mut sym_revolute = None;
        for (i, &c) in sym.iter().enumerate().filter(|_| floating.is_none()) {
            match model.coord_kind(c) {
                JointKind::Prismatic => {
                    if sym_revolute.is_some() {
                        return Err(Error::Unsupported("a rotation symmetry joint must come after the translation joints".into()));
                    }
                    let a = kin.s[c].fixed_rows::<3>(3).into_owned();
                    sym_axes.push([a.x, a.z]);
                }
                _ => {
                    if i + 1 != sym.len() || sym_revolute.is_some() {
                        return Err(Error::Unsupported("the rotation symmetry joint must be the last symmetry joint".into()));
                    }
                    sym_revolute = Some(c);
                }
            }
        }
        let group = match (sym_axes.len(), sym_revolute) {
            _ if floating.is_some() => Group::Se3,
            (1, None) => {
                let a = sym_axes[0];
                let n = (a[0] * a[0] + a[1] * a[1]).sqrt();
                Group::Translation1 { axis: [a[0] / n, a[1] / n] }
            }
            (2, r) => {
                let det = sym_axes[0][0] * sym_axes[1][1] - sym_axes[0][1] * sym_axes[1][0];
                if det.abs() < 1e-9 {
                    return Err(Error::Problem("the two translation symmetry joints are parallel".into()));
                }
                if r.is_some() { Group::Se2 } else { Group::Translation2 }
            }
            (n, r) => {
                return Err(Error::Unsupported(format!(
                    "symmetry of {n} translation(s){}: planar groups are R^1, R^2 (two translations) and SE(2) (two translations then a rotation about y)",
                    if r.is_some() { " and a rotation" } else { "" }
                )));
            }
        };
        let shape_coords: Vec<usize> = (0..model.nq()).filter(|c| !sym.contains(c)).collect();
        if shape_coords.is_empty() || shape_coords.len() > crate::fem::MAX_SHAPE_DIM {
            let names: Vec<&str> = shape_coords.iter().map(|&c| model.coord_name(c)).collect();
            return Err(Error::Unsupported(format!(
                "the shape space has dimension {} ({}): this version meshes shape spaces of dimension 1 to {}",
                shape_coords.len(),
                if names.is_empty() { "none".to_string() } else { names.join(", ") },
                crate::fem::MAX_SHAPE_DIM
            )));
        }
        let mut factors = Vec::with_capacity(shape_coords.len());
        for &c in &shape_coords {
            let sj = &model.joints[model.coords[c]];
            factors.push(match (sj.kind, sj.limits) {
                (JointKind::Continuous, _) => ShapeDomain::Circle,
                (_, Some((lower, upper))) => ShapeDomain::Interval { lower, upper },
                _ => {
                    return Err(Error::Model(format!(
                        "shape joint '{}'{} ({}) has no <limit lower upper>: a shape coordinate on an interval needs its limits (or make it continuous)",
                        sj.name,
                        sj.line.map(|l| format!(" (line {l})")).unwrap_or_default(),
                        sj.kind.name()
                    )));
                }
            });
        }
        let space = ShapeSpace::new(factors).map_err(|e| Error::Model(format!("shape space: {e}")))?;
        let sym_origin = Motion { r: kin.rot[sym_frame], t: kin.pos[sym_frame] };
        // Actuators.
        let link_named = |name: &str, what: &str| -> Result<usize> {
            model.link_index(name).ok_or_else(|| Error::UnknownName {
                kind: "link",
                name: name.into(),
                hint: format!(
                    " in actuator '{what}'{}",
                    known_names(model.links.iter().filter(|l| !l.name.starts_with("free_flyer_link")).map(|l| l.name.as_str()))
                ),
            })
        };
        let vec3 = |v: &[f64; 3], what: &str| -> Result<Vector3<f64>> {
            let x = Vector3::from(*v);
            if x.iter().any(|e| !e.is_finite()) || x.norm() < 1e-12 {
                return Err(Error::Problem(format!("{what}: direction {v:?} must be finite and nonzero")));
            }
            Ok(x / x.norm())
        };
        let mut actuators = Vec::new();
        for a in &problem.actuators {
            let inputs = match a.kind()? {
                ActuatorKind::Force(f) => {
                    let link = link_named(&f.link, &a.name)?;
                    if f.point.iter().any(|x| !x.is_finite()) || f.directions.is_empty() {
                        return Err(Error::Problem(format!("actuator '{}': point must be finite and directions non-empty", a.name)));
                    }
                    f.directions.iter().map(|d| Ok(Input::Force { link, point: Vector3::from(f.point), dir: vec3(d, &a.name)? })).collect::<Result<Vec<_>>>()?
                }
                ActuatorKind::Torque(t) => {
                    let link = link_named(&t.link, &a.name)?;
                    if t.axes.is_empty() {
                        return Err(Error::Problem(format!("actuator '{}': axes must be non-empty", a.name)));
                    }
                    t.axes.iter().map(|d| Ok(Input::Torque { link, axis: vec3(d, &a.name)? })).collect::<Result<Vec<_>>>()?
                }
                ActuatorKind::Joint(j) => vec![Input::Joint { coord: coord_named(j, &format!("actuator '{}'", a.name))? }],
            };
            actuators.push(Actuator { name: a.name.clone(), inputs });
        }
        warnings.extend(std::mem::take(&mut model_warnings));
        let reference_point = problem.solver.reference_point.unwrap_or(if group == Group::Se3 { ReferencePoint::Com } else { ReferencePoint::LinkOrigin });
        let b = Bundle {
            model,
            group,
            gravity,
            sym_coords: sym,
            shape_coords,
            space,
            sym_frame,
            sym_origin,
            sym_axes,
            sym_revolute,
            floating,
            reference_point,
            actuators,
            warnings,
        };
        b.check_equivariance()?;
        b.check_actuation()?;
        b.check_inertia()?;
        Ok(b)
    }

    /// Number of configuration coordinates.
    pub fn nq(&self) -> usize {
        self.model.nq()
    }

    /// d, the dimension of the shape space.
    pub fn shape_dim(&self) -> usize {
        self.shape_coords.len()
    }

    /// The shape joints' names, comma-separated (one name for d = 1).
    pub fn shape_name(&self) -> String {
        self.shape_names().join(", ")
    }

    /// The shape joints' names, in the order of the shape coordinates.
    pub fn shape_names(&self) -> Vec<&str> {
        self.shape_coords.iter().map(|&c| self.model.coord_name(c)).collect()
    }

    /// The shape coordinates of a configuration.
    pub fn shape_of<T: Real>(&self, q: &[T]) -> Vec<T> {
        self.shape_coords.iter().map(|&c| q[c]).collect()
    }

    /// Number of actuator inputs.
    pub fn n_inputs(&self) -> usize {
        self.actuators.iter().map(|a| a.inputs.len()).sum()
    }

    /// Whether a (URDF) link is carried rigidly by the group action: the symmetry frame or below it.
    pub fn is_rigidly_moved(&self, link: usize) -> bool {
        let mut cur = link;
        loop {
            if cur == self.sym_frame {
                return !self.model.links[link].parent_joint.map(|j| self.model.joints[j].is_virtual && link != self.sym_frame_root()).unwrap_or(false)
                    && !self.model.links[link].name.starts_with("free_flyer_link");
            }
            match self.model.links[cur].parent_joint {
                Some(j) => cur = self.model.joints[j].parent,
                None => return false,
            }
        }
    }

    /// The root frame that the free-flyer's virtual joints carry (a real link).
    pub fn sym_frame_root(&self) -> usize {
        self.model
            .links
            .iter()
            .enumerate()
            .rev()
            .find(|(_, l)| l.parent_joint.map(|j| self.model.joints[j].is_virtual).unwrap_or(false))
            .map(|(i, _)| i)
            .unwrap_or(0)
    }

    /// Actuator names and their input counts, in the order of the input vector u (and of the
    /// columns of [`Bundle::input_matrix`]).
    pub fn input_layout(&self) -> Vec<(&str, usize)> {
        self.actuators.iter().map(|a| (a.name.as_str(), a.inputs.len())).collect()
    }

    /// A few sample shapes spread over S (n per factor along a diagonal, each factor at its own
    /// offset so the samples are not aligned).
    pub fn sample_shapes(&self, n: usize) -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| {
                self.space
                    .factors()
                    .iter()
                    .enumerate()
                    .map(|(r, f)| {
                        let frac = |offset: f64| ((i as f64 + offset + 0.29 * r as f64) / n as f64).fract();
                        match *f {
                            ShapeDomain::Circle => frac(0.37) * std::f64::consts::TAU,
                            ShapeDomain::Interval { lower, upper } => lower + (upper - lower) * frac(0.5),
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// F must be G-equivariant. Translations carry every direction along; a rotation in G (SE(2))
    /// does not turn the links above the symmetry frame, nor the world axes of the translation
    /// joints, so inputs acting there are refused.
    fn check_equivariance(&self) -> Result<()> {
        if self.floating.is_some() {
            // SE(3) moves the whole robot: every input on a link of it, or on a shape joint, turns with it.
            for a in &self.actuators {
                for input in &a.inputs {
                    match input {
                        Input::Joint { coord } if self.sym_coords.contains(coord) => {
                            return Err(Error::Problem(format!(
                                "actuator '{}' pushes the free-flyer coordinate '{}' directly, along a world-fixed direction: the actuation is not G-equivariant (use a force or torque on a link)",
                                a.name,
                                self.model.coord_name(*coord)
                            )));
                        }
                        Input::Force { link, .. } | Input::Torque { link, .. } if !self.is_at_or_below_sym_frame(*link) => {
                            return Err(Error::Problem(format!(
                                "actuator '{}' acts on '{}', which the free-flyer does not carry",
                                a.name, self.model.links[*link].name
                            )));
                        }
                        _ => {}
                    }
                }
            }
            return Ok(());
        }
        let Some(rot) = self.sym_revolute else { return Ok(()) };
        let rot_name = self.model.coord_name(rot);
        for a in &self.actuators {
            for input in &a.inputs {
                let link = match input {
                    Input::Force { link, .. } | Input::Torque { link, .. } => *link,
                    Input::Joint { coord } => {
                        if self.sym_coords.contains(coord) && *coord != rot {
                            return Err(Error::Problem(format!(
                                "actuator '{}' pushes joint '{}' along a world-fixed axis, which the rotation '{rot_name}' of G does not turn: the actuation is not G-equivariant (use a force on a link below the symmetry joints)",
                                a.name,
                                self.model.coord_name(*coord)
                            )));
                        }
                        continue;
                    }
                };
                if !self.is_at_or_below_sym_frame(link) {
                    return Err(Error::Problem(format!(
                        "actuator '{}' acts on link '{}', which the rotation '{rot_name}' of G does not turn: the actuation is not G-equivariant (attach it to '{}' or a link below)",
                        a.name, self.model.links[link].name, self.model.links[self.sym_frame].name
                    )));
                }
            }
        }
        Ok(())
    }

    fn is_at_or_below_sym_frame(&self, link: usize) -> bool {
        let mut cur = link;
        loop {
            if cur == self.sym_frame {
                return true;
            }
            match self.model.links[cur].parent_joint {
                Some(j) => cur = self.model.joints[j].parent,
                None => return false,
            }
        }
    }

    fn check_actuation(&self) -> Result<()> {
        let dim_g = self.group.dim();
        let mut rank = 0;
        for s in self.sample_shapes(5) {
            let q = self.configuration(&s, &Motion::identity());
            let f = self.input_matrix(&q);
            let sv = f.clone().svd(false, false).singular_values;
            let smax = sv.max();
            rank = rank.max(sv.iter().filter(|x| **x > 1e-9 * smax.max(1e-300)).count());
        }
        if rank != dim_g {
            let names: Vec<String> =
                self.actuators.iter().map(|a| format!("{} ({} input{})", a.name, a.inputs.len(), if a.inputs.len() == 1 { "" } else { "s" })).collect();
            return Err(Error::RankMismatch {
                rank_f: rank,
                dim_g,
                detail: format!(
                    "actuators: {}; G = {} from {}; geometric flat outputs need exactly dim G independent inputs{}",
                    names.join(", "),
                    self.group.name(),
                    self.sym_coords.iter().map(|&c| self.model.coord_name(c)).collect::<Vec<_>>().join(", "),
                    if self.group.is_planar() { " (directions out of the x–z plane contribute nothing to a planar robot)" } else { "" }
                ),
            });
        }
        Ok(())
    }

    fn check_inertia(&self) -> Result<()> {
        for s in self.sample_shapes(3) {
            let q = self.configuration(&s, &Motion::identity());
            let mut kin = self.model.kinematics(&q);
            let m = self.model.mass_matrix(&mut kin);
            let scale = m.diagonal().max().max(1e-300);
            let ev = m.clone().symmetric_eigen();
            let (imin, vmin) = ev.eigenvalues.iter().enumerate().fold((0, f64::INFINITY), |a, (i, v)| if *v < a.1 { (i, *v) } else { a });
            if vmin <= 1e-10 * scale {
                let v = ev.eigenvectors.column(imin);
                let (c, _) = v.iter().enumerate().fold((0, 0.0), |a, (i, x)| if x.abs() > a.1 { (i, x.abs()) } else { a });
                return Err(Error::Model(format!(
                    "the mass matrix is singular: moving joint '{}' costs no kinetic energy (the links it moves have no mass or inertia for that motion)",
                    self.model.coord_name(c)
                )));
            }
        }
        Ok(())
    }

    /// World pose of the symmetry frame as a function of the symmetry coordinates.
    fn sym_pose<T: Real>(&self, q: &[T]) -> Motion<T> {
        if let Some(j) = self.floating {
            let j = &self.model.joints[j];
            let c = &q[j.idx_q..j.idx_q + 7];
            let local = Motion { r: crate::model::kinematics::quaternion_rotation(&c[3..7]), t: Vector3::new(c[0], c[1], c[2]) };
            return Motion { r: j.origin_rot.map(T::c), t: j.origin_pos.map(T::c) }.compose(&local);
        }
        let mut p = self.sym_origin.planar().cast::<T>();
        for (k, &c) in self.sym_coords.iter().enumerate().take(self.sym_axes.len()) {
            p.t[0] += q[c] * T::c(self.sym_axes[k][0]);
            p.t[1] += q[c] * T::c(self.sym_axes[k][1]);
        }
        if let Some(c) = self.sym_revolute {
            p.angle += q[c] * T::c(self.model.joints[self.model.coords[c]].axis.y);
        }
        Motion::of_planar(&p)
    }

    /// Symmetry coordinates that put the symmetry frame at `pose` (inverse of `sym_pose`).
    fn set_sym_pose<T: Real>(&self, q: &mut [T], pose: &Motion<T>) {
        if let Some(j) = self.floating {
            let j = &self.model.joints[j];
            let origin = Motion { r: j.origin_rot.map(T::c), t: j.origin_pos.map(T::c) };
            let local = origin.inverse().compose(pose);
            let u = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(local.r));
            let c = &mut q[j.idx_q..j.idx_q + 7];
            c[..3].copy_from_slice(local.t.as_slice());
            c[3..].copy_from_slice(&[u.i, u.j, u.k, u.w]);
            return;
        }
        let pose = pose.planar();
        let origin = self.sym_origin.planar();
        let d = [pose.t[0] - T::c(origin.t[0]), pose.t[1] - T::c(origin.t[1])];
        match self.sym_axes.len() {
            1 => {
                let a = self.sym_axes[0];
                let n2 = a[0] * a[0] + a[1] * a[1];
                q[self.sym_coords[0]] = (d[0] * T::c(a[0]) + d[1] * T::c(a[1])) / T::c(n2);
            }
            _ => {
                let (a, b) = (self.sym_axes[0], self.sym_axes[1]);
                let det = a[0] * b[1] - a[1] * b[0];
                q[self.sym_coords[0]] = (d[0] * T::c(b[1]) - d[1] * T::c(b[0])) / T::c(det);
                q[self.sym_coords[1]] = (d[1] * T::c(a[0]) - d[0] * T::c(a[1])) / T::c(det);
            }
        }
        if let Some(c) = self.sym_revolute {
            q[c] = (pose.angle - T::c(origin.angle)) / T::c(self.model.joints[self.model.coords[c]].axis.y);
        }
    }

    /// The left action of G on configurations: h · q.
    pub fn act<T: Real>(&self, h: &Motion<T>, q: &[T]) -> Vec<T> {
        let mut out = q.to_vec();
        let p = h.compose(&self.sym_pose(q));
        self.set_sym_pose(&mut out, &p);
        out
    }

    /// Group component of link `link` at configuration `q`: the trivialization that link induces,
    /// the link's pose projected onto G, with the origin at the system COM when
    /// [`Bundle::reference_point`] says so.
    pub fn link_group_component<T: Real>(&self, q: &[T], link: usize) -> Motion<T> {
        match self.reference_point {
            ReferencePoint::LinkOrigin => {
                let (r, t) = self.model.link_pose(q, link);
                self.group.project(&Motion { r, t })
            }
            ReferencePoint::Com => self.group_component_in(&self.model.kinematics(q), link),
        }
    }

    /// [`Self::link_group_component`] from kinematics at q.
    pub fn group_component_in<T: Real>(&self, kin: &Data<T>, link: usize) -> Motion<T> {
        let t = match self.reference_point {
            ReferencePoint::LinkOrigin => kin.pos[link],
            ReferencePoint::Com => self.model.com(kin),
        };
        self.group.project(&Motion { r: kin.rot[link], t })
    }

    /// q0(s): shape `s` (d coordinates), every other coordinate neutral.
    fn neutral_at<T: Real>(&self, s: &[T]) -> Vec<T> {
        let mut q: Vec<T> = self.model.neutral().into_iter().map(T::c).collect();
        for (&c, x) in self.shape_coords.iter().zip(s) {
            q[c] = *x;
        }
        q
    }

    /// Configuration with shape `s` (d coordinates) whose reference-link group component is `g`:
    /// q = g · q0(s).
    pub fn configuration_at<T: Real>(&self, s: &[T], g: &Motion<T>, reference: usize) -> Vec<T> {
        let q = self.neutral_at(s);
        let g1 = self.link_group_component(&q, reference);
        self.act(&g.compose(&g1.inverse()), &q)
    }

    /// [`Self::configuration_at`] in parts, from one kinematics pass, for a floating base whose
    /// joint is a child of a root (None otherwise): q = h · q0(s) with h = g · g1(s)⁻¹, g1 from the
    /// kinematics at q0(s). The forces at q come from that kinematics
    /// ([`FloatingConfiguration::forces_kinematics`]), and q itself is [`Self::act`] of h on q0(s).
    pub fn floating_configuration_at<T: Real>(&self, s: &[T], g: &Motion<T>, reference: usize) -> Option<FloatingConfiguration<T>> {
        let joint = self.floating?;
        if self.model.links[self.model.joints[joint].parent].parent_joint.is_some() {
            return None;
        }
        let neutral = self.neutral_at(s);
        let kinematics = self.model.kinematics(&neutral);
        let g1 = self.group_component_in(&kinematics, reference);
        let motion = g.compose(&g1.inverse());
        Some(FloatingConfiguration { neutral, kinematics, motion, joint })
    }

    /// Configuration in the trivialization of the symmetry frame itself.
    pub fn configuration<T: Real>(&self, s: &[T], g: &Motion<T>) -> Vec<T> {
        self.configuration_at(s, g, self.sym_frame)
    }

    /// Generalized forces of all inputs, as columns (nv x inputs).
    pub fn input_matrix<T: Real>(&self, q: &[T]) -> DMatrix<T> {
        self.input_matrix_at(&self.model.kinematics(q))
    }

    /// World wrench (moment about the origin first) of input `inp` per unit input, with
    /// kinematics in `d`, and the link that carries it (None for joint efforts).
    fn input_wrench<T: Real>(&self, d: &Data<T>, inp: &Input) -> Option<(usize, Vector6<T>)> {
        match inp {
            Input::Force { link, point, dir } => {
                let p = d.pos[*link] + mul_cv(&d.rot[*link], point);
                let f = mul_cv(&d.rot[*link], dir);
                let n = p.cross(&f);
                Some((*link, Vector6::new(n.x, n.y, n.z, f.x, f.y, f.z)))
            }
            Input::Torque { link, axis } => {
                let a = mul_cv(&d.rot[*link], axis);
                Some((*link, Vector6::new(a.x, a.y, a.z, T::zero(), T::zero(), T::zero())))
            }
            Input::Joint { .. } => None,
        }
    }

    fn inputs(&self) -> impl Iterator<Item = &Input> {
        self.actuators.iter().flat_map(|a| a.inputs.iter())
    }

    /// [`Bundle::input_matrix`] from kinematics in `d`: column entries S_x · W of each input's
    /// world wrench W over the coordinates x supporting its link.
    pub fn input_matrix_at<T: Real>(&self, d: &Data<T>) -> DMatrix<T> {
        let mut f = DMatrix::zeros(self.model.nv(), self.n_inputs());
        for (k, inp) in self.inputs().enumerate() {
            match (inp, self.input_wrench(d, inp)) {
                (Input::Joint { coord }, _) => f[(self.model.velocity_index(*coord), k)] = T::one(),
                (_, Some((link, w))) => {
                    for &x in &self.model.support[link] {
                        f[(x, k)] = d.s[x].dot(&w);
                    }
                }
                _ => {}
            }
        }
        f
    }

    /// ∂F/∂q_k for every coordinate k (`out[k]`), with kinematics in `d`: the wrench moves with its
    /// link, so ∂(S_x · W)/∂q_k = −(S_k ×ₘ S_x) · W when k moves the link but not S_x.
    pub fn input_matrix_derivatives_into(&self, d: &Data<f64>, out: &mut [DMatrix<f64>]) {
        for o in out.iter_mut() {
            o.fill(0.0);
        }
        let m = &self.model;
        for (col, inp) in self.inputs().enumerate() {
            let Some((link, w)) = self.input_wrench(d, inp) else { continue };
            for &k in &m.support[link] {
                for &x in &m.support[link] {
                    if !m.moves(k, x) {
                        let sk = &d.s[k];
                        let sx = &d.s[x];
                        let (a, b, c, e) = (sk.fixed_rows::<3>(0), sk.fixed_rows::<3>(3), sx.fixed_rows::<3>(0), sx.fixed_rows::<3>(3));
                        let top = a.cross(&c);
                        let bottom = a.cross(&e) + b.cross(&c);
                        out[k][(x, col)] = -(top.dot(&w.fixed_rows::<3>(0)) + bottom.dot(&w.fixed_rows::<3>(3)));
                    }
                }
            }
        }
    }

    /// Infinitesimal generators of the Lie algebra basis at q (nv x dim G: the velocity of
    /// exp(εξ) · q at ε = 0 in velocity coordinates, see [`Model::tangent`]), by dual numbers.
    pub fn generators(&self, q: &[f64]) -> DMatrix<f64> {
        let dim = self.group.dim();
        let qd: Vec<Dual64> = q.iter().map(|x| Dual64::from_re(*x)).collect();
        let mut out = DMatrix::zeros(self.model.nv(), dim);
        for k in 0..dim {
            let xi: Vec<Dual64> = (0..dim).map(|i| Dual64::new(0.0, if i == k { 1.0 } else { 0.0 })).collect();
            let h = self.group.exp(&xi);
            let moved = self.act(&h, &qd);
            out.set_column(k, &nalgebra::DVector::from_vec(self.model.tangent(&moved)));
        }
        out
    }
}
