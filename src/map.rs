//! The flat-output map: everything needed to evaluate y(q) (the robot, the problem, the mesh and
//! coefficients of the section, the gauge) with the verdict and timings, as versioned JSON; and its
//! evaluation, including derivatives along a motion.
//!
//! Evaluation: y(q) = g_ref(q) · φ(s)⁻¹ · h, with g_ref the reference link's group component. As a
//! world pose: position (x, 0, z), orientation the rotation about +y by the output angle (identity
//! for a translation group), quaternion order [qx, qy, qz, qw]. Along a motion
//! ([`Evaluator::evaluate`] with rates): planar maps d/dt, d²/dt² of (x, z, angle); spatial maps
//! the world velocity and world angular velocity and their time derivatives ([`FlatOutputRate`]),
//! from world-frame rates of the base ([`Evaluator::rate_names`]).

use crate::bundle::Bundle;
use crate::error::{Error, Result};
use crate::fem::{Basis, Mesh, TensorMesh};
use crate::io::urdf::{BaseRequest, FreeFlyer, read};
use crate::lie::{Group, Motion};
use crate::model::FREE_FLYER_JOINTS;
use crate::pose::WorldPose;
use crate::problem::{FreeFlyerKind, Problem};
use crate::real::Real;
use crate::section::{SampledRegularity, Section, transition, transition_on_line};
use num_dual::Dual2_64;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The `format` of every map file.
pub const MAP_FORMAT: &str = "geoflat.flat_output_map";
/// The map file version this build writes.
pub const MAP_VERSION: u32 = 1;
/// Largest map file the command line reads (bytes; the map embeds its URDF).
pub const MAX_MAP_BYTES: u64 = 256 << 20;

/// The serialized map.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FlatOutputMap {
    /// Always [`MAP_FORMAT`].
    pub format: String,
    /// The file version ([`MAP_VERSION`]).
    pub version: u32,
    /// The robot's name in the URDF.
    pub robot: String,
    /// The symmetry group G.
    pub group: Group,
    /// The shape joint (d = 1), or the shape joints comma-separated.
    pub shape_joint: String,
    /// The shape joints in the order of the shape coordinates, when there are several (absent
    /// for d = 1).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shape_joints: Vec<String>,
    /// Generalized coordinates (joint names, free-flyer virtual joints included), in model order.
    pub coordinates: Vec<String>,
    /// The solved section and its verdict.
    pub section: Section,
    /// The problem it was solved for.
    pub problem: Problem,
    /// The URDF text it was solved for.
    pub urdf: String,
}

/// Build the model and bundle of a robot from URDF text and a problem. A problem without `base`
/// takes it from the URDF (a floating / planar root joint is a free-flyer, see
/// [`crate::io::urdf`]).
pub fn build_bundle(urdf: &str, problem: &Problem) -> Result<Bundle> {
    let request = match (&problem.base.joints, problem.base.free_flyer) {
        (_, Some(FreeFlyerKind::Planar)) => BaseRequest::FreeFlyer(FreeFlyer::Planar),
        (_, Some(FreeFlyerKind::Spatial)) => BaseRequest::FreeFlyer(FreeFlyer::Spatial),
        (Some(_), None) => BaseRequest::Joints,
        (None, None) => BaseRequest::FromUrdf,
    };
    let u = read(urdf, request)?;
    let mut resolved;
    let problem = if problem.base.joints.is_none() && problem.base.free_flyer.is_none() {
        resolved = problem.clone();
        resolved.base.free_flyer = match u.free_flyer {
            Some(FreeFlyer::Planar) => Some(FreeFlyerKind::Planar),
            Some(FreeFlyer::Spatial) => Some(FreeFlyerKind::Spatial),
            None => {
                return Err(Error::Problem(
                    "the problem has no `base`, and the URDF's root is fixed: list the base joints (`base: {joints: [...]}`) or declare `base: {free_flyer: planar}`".into(),
                ));
            }
        };
        &resolved
    } else {
        problem
    };
    // Links the problem names stay; other massless welded leaves carry no dynamics.
    let mut keep: Vec<&str> =
        problem.actuators.iter().filter_map(|a| a.force.as_ref().map(|f| f.link.as_str()).or(a.torque.as_ref().map(|t| t.link.as_str()))).collect();
    keep.push(problem.solver.reference_link.as_str());
    if let crate::problem::Cost::Frame { frame } = &problem.solver.cost {
        keep.push(frame.as_str());
    }
    Bundle::with_warnings(u.model.without_massless_leaves(&keep), problem, u.warnings)
}

impl FlatOutputMap {
    /// The map of a solved `section`.
    pub fn new(bundle: &Bundle, problem: &Problem, urdf: &str, section: Section) -> FlatOutputMap {
        FlatOutputMap {
            format: MAP_FORMAT.into(),
            version: MAP_VERSION,
            robot: bundle.model.name.clone(),
            group: bundle.group,
            shape_joint: bundle.shape_name(),
            shape_joints: if bundle.shape_dim() > 1 { bundle.shape_names().iter().map(|n| n.to_string()).collect() } else { Vec::new() },
            coordinates: (0..bundle.nq()).map(|c| bundle.model.coord_name(c).to_string()).collect(),
            section,
            problem: problem.clone(),
            urdf: urdf.to_string(),
        }
    }

    /// Reads a map file's text (any supported version; validated).
    pub fn from_json(text: &str) -> Result<FlatOutputMap> {
        let m: FlatOutputMap = serde_json::from_str(text).map_err(|e| Error::Map(e.to_string()))?;
        if m.format != MAP_FORMAT {
            return Err(Error::Map(format!("format is '{}', expected '{MAP_FORMAT}'", m.format)));
        }
        if m.version != MAP_VERSION {
            return Err(Error::Map(format!("version {} is not supported (this geoflat reads version {MAP_VERSION})", m.version)));
        }
        m.validate()?;
        Ok(m)
    }

    /// What a loaded map must satisfy before anything evaluates it, like a problem file: the
    /// embedded problem passes [`Problem::validate`], and the section's mesh, coefficients and gauge
    /// are in range and finite (the URDF and the coefficient count are checked by [`Self::evaluator`]).
    pub fn validate(&self) -> Result<()> {
        self.problem.validate().map_err(|e| Error::Map(format!("embedded problem: {e}")))?;
        let s = &self.section;
        if !(1..=512).contains(&s.mesh.elements) {
            return Err(Error::Map(format!("section.mesh.elements = {} must be in 1..=512", s.mesh.elements)));
        }
        if !(2..=16).contains(&s.quadrature) {
            return Err(Error::Map(format!("section.quadrature = {} must be in 2..=16", s.quadrature)));
        }
        for f in s.mesh.space.factors() {
            if let crate::bundle::ShapeDomain::Interval { lower, upper } = *f
                && !(lower.is_finite() && upper.is_finite() && lower < upper && lower.abs().max(upper.abs()) <= 1e9)
            {
                return Err(Error::Map(format!("section.mesh.domain [{lower}, {upper}] must be a finite interval with lower < upper")));
            }
        }
        if s.winding.max_abs() > 64 {
            return Err(Error::Map(format!("section.winding = {} must be in -64..=64", s.winding)));
        }
        if s.winding.turns.len() != s.mesh.dim() {
            return Err(Error::Map(format!("section.winding = {} has {} entries for a {}-dimensional mesh", s.winding, s.winding.turns.len(), s.mesh.dim())));
        }
        let a = s.winding.axis;
        let norm = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        if !norm.is_finite() || (norm - 1.0).abs() > 1e-9 {
            return Err(Error::Map(format!("section.winding's axis ({}, {}, {}) is not a unit vector", a[0], a[1], a[2])));
        }
        if let Some(x) = s.coefficients.iter().find(|x| !(x.is_finite() && x.abs() <= 1e9)) {
            return Err(Error::Map(format!("section.coefficients contain {x}: they must be finite and at most 1e9 in magnitude")));
        }
        let g = &s.gauge;
        if !g.r.iter().chain(g.t.iter()).all(|x| x.is_finite() && x.abs() <= 1e9) {
            return Err(Error::Map("section.gauge must be finite and at most 1e9 in magnitude".into()));
        }
        Ok(())
    }

    /// The shape joints' names, in the order of the shape coordinates.
    pub fn shape_joint_names(&self) -> Vec<String> {
        if self.shape_joints.is_empty() { vec![self.shape_joint.clone()] } else { self.shape_joints.clone() }
    }

    /// The map file's text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// An evaluator (rebuilds the model from the embedded URDF and problem).
    pub fn evaluator(&self) -> Result<Evaluator> {
        // The section's reference link must survive the pruning of unnamed massless links (maps
        // written before it may have picked one).
        let mut problem = self.problem.clone();
        problem.solver.reference_link = self.section.reference_link.clone();
        let bundle = build_bundle(&self.urdf, &problem)?;
        let reference = bundle
            .model
            .link_index(&self.section.reference_link)
            .ok_or_else(|| Error::Map(format!("reference link '{}' is not in the embedded URDF", self.section.reference_link)))?;
        if self.section.mesh.space != bundle.space {
            return Err(Error::Map(format!(
                "section.mesh is over {:?}, but the embedded robot's shape space ({}) is {:?}",
                self.section.mesh.space.factors(),
                bundle.shape_name(),
                bundle.space.factors()
            )));
        }
        let mesh = self.section.mesh.tensor();
        let expect = mesh.scalar_dofs() * bundle.group.dim();
        if self.section.coefficients.len() != expect {
            return Err(Error::Map(format!("{} coefficients, expected {expect}", self.section.coefficients.len())));
        }
        let line = (mesh.shape_dim() == 1).then(|| mesh.factors()[0].clone());
        let singular = SingularQuery::new(&self.section.mesh.space, &self.section.verdict)?;
        Ok(Evaluator { bundle, reference, section: self.section.clone(), mesh, line, singular })
    }
}

/// A configuration as users write it: base pose (free-flyer) and joint positions by name.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigurationInput {
    /// The free-flyer base's world pose (the identity when absent).
    #[serde(default)]
    pub base: Option<WorldPose>,
    /// Joint positions by name (rad or m).
    #[serde(default)]
    pub joints: BTreeMap<String, f64>,
    /// Optional rates for derivatives, by name ([`Evaluator::rate_names`]): joint rates, and a
    /// free-flyer's as entries: planar `free_flyer_x/z/pitch` (coordinate rates, missing ones 0);
    /// spatial `JOINT_x/y/z` (the base position's world velocity) and `JOINT_wx/wy/wz` (the base's
    /// world angular velocity ω, Ṙ = ω̂ R), every one required.
    #[serde(default)]
    pub joint_velocities: Option<BTreeMap<String, f64>>,
    /// Optional time derivatives of the same rates (with the velocities) for second derivatives
    /// (spatial: the base's world linear acceleration and ω̇).
    #[serde(default)]
    pub joint_accelerations: Option<BTreeMap<String, f64>>,
}

/// A time derivative of the flat output: planar maps d/dt of (x, z, angle); spatial maps (G = SE(3)
/// or R³) of its world pose, as the world velocity of its origin and its world angular velocity ω
/// (Ṙ = ω̂ R) — for the acceleration their time derivatives (the same conventions as the lift's
/// 3-D samples).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FlatOutputRate {
    /// (x, z, angle) (m, m, rad per s or per s²).
    Planar([f64; 3]),
    /// World-frame parts.
    Spatial {
        /// d/dt of the position (m/s; m/s² for the acceleration).
        linear: [f64; 3],
        /// ω (rad/s), or ω̇ (rad/s²).
        angular: [f64; 3],
    },
}

/// The flat output as a world pose, with its time derivatives when asked.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FlatOutputPose {
    /// [x, y, z] in the world frame (m).
    pub position: [f64; 3],
    /// [qx, qy, qz, qw].
    pub orientation: [f64; 4],
    /// The first time derivative, when velocities were given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<FlatOutputRate>,
    /// The second, when accelerations were given (planar maps: also with velocities alone, the
    /// accelerations 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<FlatOutputRate>,
}

/// Evaluates a flat-output map.
#[derive(Clone, Debug)]
pub struct Evaluator {
    /// The robot's bundle, rebuilt from the map's URDF and problem.
    pub bundle: Bundle,
    /// The reference link of the section's trivialization.
    pub reference: usize,
    /// The solved section and its verdict.
    pub section: Section,
    /// The section's tensor mesh.
    pub mesh: TensorMesh,
    /// Its one factor when d = 1 (evaluated without the tensor product).
    line: Option<Mesh>,
    /// The singular set's query (`flat_except` maps).
    singular: Option<SingularQuery>,
}

impl Evaluator {
    /// y(q) as a group element (a motion of the world).
    pub fn flat_output<T: Real>(&self, q: &[T]) -> Motion<T> {
        let b = &self.bundle;
        let g = b.link_group_component(q, self.reference);
        let phi = match &self.line {
            Some(line) => transition_on_line(&b.group, line, &self.section.coefficients, &self.section.winding, q[b.shape_coords[0]]),
            None => transition(&b.group, &self.mesh, &self.section.coefficients, &self.section.winding, &b.shape_of(q)),
        };
        g.compose(&phi.inverse()).compose(&self.section.gauge.cast::<T>())
    }

    /// The configuration that puts the flat output at `y` with shape `s` (d coordinates):
    /// q = y h⁻¹ φ(s) · q0(s).
    pub fn configuration<T: Real>(&self, s: &[T], y: &Motion<T>) -> Vec<T> {
        self.bundle.configuration_at(s, &self.reference_element(s, y), self.reference)
    }

    /// The reference link's group component g = y h⁻¹ φ(s) of the configuration with shape `s`
    /// whose flat output is `y` (q = g · q0(s), see [`Bundle::configuration_at`]).
    pub fn reference_element<T: Real>(&self, s: &[T], y: &Motion<T>) -> Motion<T> {
        let b = &self.bundle;
        let phi = match &self.line {
            Some(line) => transition_on_line(&b.group, line, &self.section.coefficients, &self.section.winding, s[0]),
            None => transition(&b.group, &self.mesh, &self.section.coefficients, &self.section.winding, s),
        };
        y.compose_const(&self.section.gauge.inverse()).compose(&phi)
    }

    /// Whether shape s (the shape joints' values) is inside the map's singular set (None: outside,
    /// or the map has none, as every map but a `flat_except` one).
    pub fn singular_at(&self, s: &[f64]) -> Option<SingularPoint> {
        let names = || -> Vec<String> { self.bundle.shape_names().iter().map(|n| n.to_string()).collect() };
        let query = self.singular.as_ref()?;
        if s.len() != self.bundle.shape_dim() {
            return None;
        }
        // The names only for a refusal (the check runs on every evaluation).
        query.at(s).map(|(regularity, threshold, evidence)| SingularPoint { joints: names(), shape: s.to_vec(), regularity, threshold, evidence })
    }

    /// The singular set as boxes in shape coordinates ([lower corner, upper corner]; a box may
    /// reach past a circle's end, to be read wrapped): the field's cells and fold strips
    /// ([`RegularityField::singular_boxes`]), or for a map that lists only points, half a grid
    /// spacing around each. Empty where nothing is refused.
    pub fn singular_boxes(&self) -> Vec<[Vec<f64>; 2]> {
        match &self.singular {
            None => Vec::new(),
            Some(SingularQuery::Field(f)) => f.singular_boxes(),
            Some(SingularQuery::Listed { spacing, points, .. }) => points
                .iter()
                .map(|p| [p.iter().zip(spacing).map(|(x, h)| x - 0.5 * h).collect(), p.iter().zip(spacing).map(|(x, h)| x + 0.5 * h).collect()])
                .collect(),
        }
    }

    /// The configuration q refused where its shape is inside the singular set
    /// ([`Error::Singular`]); what `eval`, the lift and the services check before serving q.
    pub fn check_regular(&self, q: &[f64]) -> Result<()> {
        match self.singular.as_ref().and_then(|_| self.singular_at(&self.bundle.shape_of(q))) {
            Some(p) => Err(Error::Singular(Box::new(p))),
            None => Ok(()),
        }
    }

    /// y(q), refused inside the singular set (see [`Self::check_regular`]).
    pub fn served_flat_output(&self, q: &[f64]) -> Result<Motion<f64>> {
        self.check_regular(q)?;
        Ok(self.flat_output(q))
    }

    /// World pose of the flat output.
    pub fn pose(&self, y: &Motion<f64>) -> WorldPose {
        WorldPose::of_flat_output(y)
    }

    /// y, dy/dt, d²y/dt² of the planar coordinates (x, z, angle) along q(t) = q + q̇ t + q̈ t²/2
    /// at t = 0 (planar groups).
    pub fn along_motion(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let qt: Vec<Dual2_64> = (0..q.len()).map(|i| Dual2_64::new(q[i], qd[i], qdd[i])).collect();
        let y = self.flat_output(&qt).planar();
        let parts = [y.t[0], y.t[1], y.angle];
        let mut v = [[0.0; 3]; 3];
        for k in 0..3 {
            v[0][k] = parts[k].re;
            v[1][k] = parts[k].v1;
            v[2][k] = parts[k].v2;
        }
        if !self.bundle.group.has_rotation() {
            for row in v.iter_mut() {
                row[2] = 0.0;
            }
        }
        (v[0], v[1], v[2])
    }

    /// Generalized coordinates from a user configuration; every message names what is wrong.
    pub fn coordinates(&self, c: &ConfigurationInput) -> Result<Vec<f64>> {
        let b = &self.bundle;
        let m = &b.model;
        let free_flyer = m.free_flyer_coords();
        let mut q = vec![f64::NAN; m.nq()];
        for (name, v) in &c.joints {
            let Some(ci) = m.coord_of_joint(name) else {
                return Err(Error::UnknownName {
                    kind: "joint",
                    name: name.clone(),
                    hint: crate::error::known_names((0..m.nq()).map(|i| m.coord_name(i)).filter(|n| !FREE_FLYER_JOINTS.contains(n))),
                });
            };
            if m.joints[m.coords[ci]].is_virtual {
                return Err(Error::Input(format!("'{name}' is the free-flyer's: give the base pose in `base`")));
            }
            if !v.is_finite() {
                return Err(Error::Input(format!("joint '{name}' = {v} is not finite")));
            }
            q[ci] = *v;
        }
        if let Some(j) = m.joints.iter().find(|j| j.kind == crate::model::JointKind::Floating) {
            let Some(p) = c.base else {
                return Err(Error::Input("this robot has a free-flyer base: `base` {position, orientation} is required".into()));
            };
            if p.position.iter().chain(p.orientation.iter()).any(|x| !x.is_finite()) {
                return Err(Error::Input("base pose is not finite".into()));
            }
            let n = p.orientation.iter().map(|x| x * x).sum::<f64>().sqrt();
            if !(n >= 1e-9) {
                return Err(Error::Input("base pose: the orientation quaternion has zero norm".into()));
            }
            q[j.idx_q..j.idx_q + 3].copy_from_slice(&p.position);
            for (k, x) in p.orientation.iter().enumerate() {
                q[j.idx_q + 3 + k] = x / n;
            }
        } else if let Some(ff) = free_flyer {
            let Some(p) = c.base else {
                return Err(Error::Input("this robot has a free-flyer base: `base` {position, orientation} is required".into()));
            };
            if p.position.iter().chain(p.orientation.iter()).any(|x| !x.is_finite()) {
                return Err(Error::Input("base pose is not finite".into()));
            }
            let pitch = crate::pose::planar_angle(&p.orientation).map_err(|e| Error::Input(format!("base pose: {e}")))?;
            for (c, v) in ff.into_iter().zip([p.position[0], p.position[2], pitch]) {
                q[c] = v;
            }
        } else if c.base.is_some() {
            return Err(Error::Input("this robot's base is made of joints: give them in `joints`, not `base`".into()));
        }
        let missing: Vec<&str> = (0..m.nq()).filter(|&i| q[i].is_nan()).map(|i| m.coord_name(i)).collect();
        if !missing.is_empty() {
            return Err(Error::Input(format!("missing joint position(s): {}", missing.join(", "))));
        }
        Ok(q)
    }

    /// The shape joints' values from joint positions by name (a lift seed); every name must be
    /// known, and every shape joint given.
    pub fn shape_seed(&self, joints: &BTreeMap<String, f64>) -> Result<Vec<f64>> {
        let b = &self.bundle;
        let m = &b.model;
        for name in joints.keys() {
            if m.coord_of_joint(name).is_none() {
                return Err(Error::UnknownName { kind: "joint", name: name.clone(), hint: crate::error::known_names((0..m.nq()).map(|i| m.coord_name(i))) });
            }
        }
        b.shape_names()
            .into_iter()
            .map(|shape| match joints.get(shape) {
                Some(v) if v.is_finite() && v.abs() <= 1e6 => Ok(*v),
                Some(v) => Err(Error::Input(format!("seed {shape} = {v:e} is out of range (finite, at most 1e6 in magnitude)"))),
                None => Err(Error::Input(format!("the seed must give the shape joint '{shape}'"))),
            })
            .collect()
    }

    /// Evaluate one user configuration; one inside the singular set of a `flat_except` map is
    /// refused ([`Error::Singular`]).
    pub fn evaluate(&self, c: &ConfigurationInput) -> Result<FlatOutputPose> {
        let q = self.coordinates(c)?;
        self.check_regular(&q)?;
        if c.joint_velocities.is_none() && c.joint_accelerations.is_none() {
            let y = self.flat_output(&q);
            let WorldPose { position, orientation } = self.pose(&y);
            return Ok(FlatOutputPose { position, orientation, velocity: None, acceleration: None });
        }
        if !self.bundle.group.is_planar() {
            let Some(velocities) = &c.joint_velocities else {
                return Err(Error::Input("joint_accelerations need joint_velocities (the rates they are the derivatives of)".into()));
            };
            let qd = self.named_rates(velocities, "joint_velocities", true)?;
            let qdd = c.joint_accelerations.as_ref().map(|a| self.named_rates(a, "joint_accelerations", true)).transpose()?;
            let zero = vec![0.0; qd.len()];
            let (qt, qtt) = self.coordinate_rates(&q, &qd, qdd.as_deref().unwrap_or(&zero));
            let (y, v, a) = self.world_rates_along(&q, &qt, &qtt);
            let WorldPose { position, orientation } = self.pose(&y);
            return Ok(FlatOutputPose { position, orientation, velocity: Some(v), acceleration: qdd.map(|_| a) });
        }
        // Planar: velocity order is coordinate order (nq = nv), and a rate not given is 0.
        let none = BTreeMap::new();
        let qd = self.named_rates(c.joint_velocities.as_ref().unwrap_or(&none), "joint_velocities", false)?;
        let qdd = self.named_rates(c.joint_accelerations.as_ref().unwrap_or(&none), "joint_accelerations", false)?;
        let (y, yd, ydd) = self.along_motion(&q, &qd, &qdd);
        let WorldPose { position, orientation } = WorldPose::planar(y);
        Ok(FlatOutputPose { position, orientation, velocity: Some(FlatOutputRate::Planar(yd)), acceleration: Some(FlatOutputRate::Planar(ydd)) })
    }

    /// The names of the rates `eval` takes for a spatial map, in velocity-coordinate order: a
    /// floating joint's `JOINT_x/y/z` (world linear velocity of the base position) and
    /// `JOINT_wx/wy/wz` (world angular velocity), a planar joint's coordinate names, every other
    /// moving joint's name.
    pub fn rate_names(&self) -> Vec<String> {
        let m = &self.bundle.model;
        let mut names = Vec::with_capacity(m.nv());
        for x in 0..m.nv() {
            let j = &m.joints[m.dofs[x]];
            let k = x - j.idx_v;
            names.push(match j.kind {
                crate::model::JointKind::Floating => format!("{}_{}", j.name, ["x", "y", "z", "wx", "wy", "wz"][k]),
                crate::model::JointKind::Planar => m.coord_name(j.idx_q + k).to_string(),
                _ => j.name.clone(),
            });
        }
        names
    }

    /// Rates by name ([`Self::rate_names`]; `field` names the input in messages) as a vector in
    /// velocity-coordinate order, each finite; with `every`, every rate is required (a spatial
    /// map), else one not given is 0 (a planar one).
    fn named_rates(&self, given: &BTreeMap<String, f64>, field: &str, every: bool) -> Result<Vec<f64>> {
        let names = self.rate_names();
        let mut v = vec![f64::NAN; names.len()];
        for (name, x) in given {
            let Some(i) = names.iter().position(|n| n == name) else {
                let m = &self.bundle.model;
                let hint = if m.joints.iter().any(|j| j.kind == crate::model::JointKind::Floating && name.starts_with(&j.name)) {
                    " (a free-flyer's rates are its world linear velocity JOINT_x/y/z and world angular velocity JOINT_wx/wy/wz, not quaternion rates)"
                        .to_string()
                } else {
                    String::new()
                };
                return Err(Error::UnknownName {
                    kind: "rate",
                    name: name.clone(),
                    hint: format!("{}{hint}", crate::error::known_names(names.iter().map(String::as_str))),
                });
            };
            if !x.is_finite() {
                return Err(Error::Input(format!("{field}: '{name}' = {x} is not finite")));
            }
            v[i] = *x;
        }
        if !every {
            return Ok(v.into_iter().map(|x| if x.is_nan() { 0.0 } else { x }).collect());
        }
        let missing: Vec<&str> = names.iter().zip(&v).filter(|(_, x)| x.is_nan()).map(|(n, _)| n.as_str()).collect();
        if !missing.is_empty() {
            return Err(Error::Input(format!("{field}: missing {} (a spatial map takes every rate)", missing.join(", "))));
        }
        Ok(v)
    }

    /// The coordinates' first and second time derivatives (length nq) from rates in velocity
    /// order ([`Self::rate_names`]) at q: one-coordinate and planar joints their own; a floating
    /// joint its position's (the given world velocity and acceleration) and its quaternion's,
    /// q̇ = ½ ω ⊗ q and q̈ = ½ (ω̇ ⊗ q + ω ⊗ q̇) for the world angular velocity ω.
    fn coordinate_rates(&self, q: &[f64], v: &[f64], a: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let m = &self.bundle.model;
        let (mut qd, mut qdd) = (vec![0.0; m.nq()], vec![0.0; m.nq()]);
        for j in &m.joints {
            let (iq, iv) = (j.idx_q, j.idx_v);
            if j.kind == crate::model::JointKind::Floating {
                qd[iq..iq + 3].copy_from_slice(&v[iv..iv + 3]);
                qdd[iq..iq + 3].copy_from_slice(&a[iv..iv + 3]);
                // (vector, scalar) ⊗ (vector, scalar) for a pure ω.
                let times = |w: &[f64], p: &[f64]| -> [f64; 4] {
                    let (w, u, s) = (nalgebra::Vector3::new(w[0], w[1], w[2]), nalgebra::Vector3::new(p[0], p[1], p[2]), p[3]);
                    let x = w * s + w.cross(&u);
                    [x.x, x.y, x.z, -w.dot(&u)]
                };
                let quat = &q[iq + 3..iq + 7];
                let dq = times(&v[iv + 3..iv + 6], quat).map(|x| 0.5 * x);
                let (p, r) = (times(&a[iv + 3..iv + 6], quat), times(&v[iv + 3..iv + 6], &dq));
                qd[iq + 3..iq + 7].copy_from_slice(&dq);
                for k in 0..4 {
                    qdd[iq + 3 + k] = 0.5 * (p[k] + r[k]);
                }
            } else {
                qd[iq..iq + j.nv].copy_from_slice(&v[iv..iv + j.nv]);
                qdd[iq..iq + j.nv].copy_from_slice(&a[iv..iv + j.nv]);
            }
        }
        (qd, qdd)
    }

    /// y at q and its world velocity and acceleration along q(t) = q + q̇ t + q̈ t²/2 (coordinate
    /// derivatives) at t = 0: (ṗ, ω) and (p̈, ω̇) of the flat output's pose as
    /// [`FlatOutputRate::Spatial`], ω̂ = Ṙ Rᵀ and (ω̇)^ = R̈ Rᵀ + Ṙ Ṙᵀ (the skew parts taken).
    pub fn world_rates_along(&self, q: &[f64], qd: &[f64], qdd: &[f64]) -> (Motion<f64>, FlatOutputRate, FlatOutputRate) {
        let qt: Vec<Dual2_64> = (0..q.len()).map(|i| Dual2_64::new(q[i], qd[i], qdd[i])).collect();
        let y = self.flat_output(&qt);
        let part = |k: usize| {
            let pick = |x: &Dual2_64| [x.re, x.v1, x.v2][k];
            (y.r.map(|x| pick(&x)), y.t.map(|x| pick(&x)))
        };
        let ((r, t), (r1, t1), (r2, t2)) = (part(0), part(1), part(2));
        let vee = |w: nalgebra::Matrix3<f64>| [0.5 * (w[(2, 1)] - w[(1, 2)]), 0.5 * (w[(0, 2)] - w[(2, 0)]), 0.5 * (w[(1, 0)] - w[(0, 1)])];
        let omega = vee(r1 * r.transpose());
        let omega_dot = vee(r2 * r.transpose() + r1 * r1.transpose());
        (
            Motion { r, t },
            FlatOutputRate::Spatial { linear: [t1.x, t1.y, t1.z], angular: omega },
            FlatOutputRate::Spatial { linear: [t2.x, t2.y, t2.z], angular: omega_dot },
        )
    }
}

/// How a shape was found inside a map's singular set.
#[derive(Clone, Debug, PartialEq)]
pub enum SingularEvidence {
    /// In the cell of a sample-grid point (its shape) whose regularity is below the threshold or
    /// undefined.
    Cell(Vec<f64>),
    /// In the strip of a fold between two sample-grid points (the fold's shape).
    Fold(Vec<f64>),
    /// Within half a grid spacing of a listed singular point (maps written before the regularity
    /// grid was stored list only the points).
    Listed(Vec<f64>),
}

/// A shape inside the singular set of a `flat_except` map: there the lift is singular, so the
/// flat output does not determine the configuration; the services, `eval` and the lift refuse it.
#[derive(Clone, Debug, PartialEq)]
pub struct SingularPoint {
    /// The shape joints' names.
    pub joints: Vec<String>,
    /// The shape (the joints' values as given).
    pub shape: Vec<f64>,
    /// The map's regularity there (see [`RegularityField::value_at`]; None for a map that stores
    /// only the singular points).
    pub regularity: Option<f64>,
    /// The regularity below which a shape is singular.
    pub threshold: f64,
    /// Why.
    pub evidence: SingularEvidence,
}

/// Joint names with values, `pan = 0.1000, tilt = 3.1416`.
fn named_values(names: &[String], v: &[f64]) -> String {
    names.iter().zip(v).map(|(n, x)| format!("{n} = {x:.4}")).collect::<Vec<_>>().join(", ")
}

impl std::fmt::Display for SingularPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the shape {} is inside the map's singular set", named_values(&self.joints, &self.shape))?;
        match self.regularity {
            Some(r) => write!(f, " (regularity {r:.2e} < {:.0e}", self.threshold)?,
            None => write!(f, " (regularity below {:.0e}", self.threshold)?,
        }
        match &self.evidence {
            SingularEvidence::Cell(at) => write!(f, ", sampled at {})", named_values(&self.joints, at))?,
            SingularEvidence::Fold(at) => write!(f, ", a fold of the lift at {})", named_values(&self.joints, at))?,
            SingularEvidence::Listed(at) => write!(f, ", near the listed singular point {})", named_values(&self.joints, at))?,
        }
        write!(f, ": the lift is singular there, so the flat output does not determine the configuration; refused")
    }
}

/// One shape coordinate of the sample grid: the factor's lower end, length, and whether it wraps.
#[derive(Clone, Copy, Debug)]
struct GridAxis {
    lower: f64,
    length: f64,
    circle: bool,
}

impl GridAxis {
    /// One per factor of `space`.
    fn of(space: &crate::fem::ShapeSpace) -> Vec<GridAxis> {
        space
            .factors()
            .iter()
            .map(|f| {
                let m = Mesh::new(*f, 1);
                GridAxis { lower: m.lower(), length: m.length(), circle: *f == crate::bundle::ShapeDomain::Circle }
            })
            .collect()
    }
}

/// The regularity of a map over S from its stored samples ([`SampledRegularity`]), with an
/// index of the folds by grid point: a grid point's value holds on its cell, and where a fold
/// strip lies between two grid points the regularity is the strip's (linear from the threshold at
/// its ends to its value at the fold), when smaller. A shape is in the singular set where this
/// value is below the threshold: exactly the cells and strips whose share of S the verdict reports.
#[derive(Clone, Debug)]
pub struct RegularityField {
    axes: Vec<GridAxis>,
    grid: SampledRegularity,
    /// Per grid point, the folds that have it at one end.
    by_point: BTreeMap<usize, Vec<usize>>,
}

impl RegularityField {
    /// The field of `grid` over `space`, or why the two do not fit.
    pub fn new(space: &crate::fem::ShapeSpace, grid: &SampledRegularity) -> Result<RegularityField> {
        let axes = GridAxis::of(space);
        let n = grid.per_coordinate;
        let len = u32::try_from(axes.len()).ok().and_then(|d| n.checked_pow(d));
        if n == 0 || len != Some(grid.values.len()) {
            return Err(Error::Map(format!(
                "the regularity grid has {} values, expected {n}^{} = {:?}",
                grid.values.len(),
                axes.len(),
                len.unwrap_or(usize::MAX)
            )));
        }
        if !(grid.offset.is_finite() && (0.0..=1.0).contains(&grid.offset) && grid.singular_below.is_finite()) {
            return Err(Error::Map("the regularity grid's offset must be in [0, 1] and its threshold finite".into()));
        }
        let mut by_point: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, f) in grid.folds.iter().enumerate() {
            let ok = f.between.iter().all(|&k| k < grid.values.len())
                && [f.at, f.lower, f.upper, f.regularity].iter().all(|x| x.is_finite())
                && 0.0 <= f.lower
                && f.lower <= f.at
                && f.at <= f.upper
                && f.upper <= 1.0;
            if !ok {
                return Err(Error::Map(format!("regularity grid: fold {i} is out of range")));
            }
            for &k in &f.between {
                by_point.entry(k).or_default().push(i);
            }
        }
        Ok(RegularityField { axes, grid: grid.clone(), by_point })
    }

    /// The threshold below which a shape is singular.
    pub fn threshold(&self) -> f64 {
        self.grid.singular_below
    }

    /// The stored samples.
    pub fn samples(&self) -> &SampledRegularity {
        &self.grid
    }

    /// Grid point k's shape.
    pub fn point(&self, k: usize) -> Vec<f64> {
        let n = self.grid.per_coordinate as f64;
        self.indices(k).iter().zip(&self.axes).map(|(&i, a)| a.lower + a.length * (i as f64 + self.grid.offset) / n).collect()
    }

    /// The continuous grid coordinate of s on each axis (grid point i at i; circles wrapped to
    /// [−offset, n − offset)).
    fn coordinates(&self, s: &[f64]) -> Vec<f64> {
        let n = self.grid.per_coordinate as f64;
        self.axes
            .iter()
            .zip(s)
            .map(|(a, &x)| {
                let mut u = (x - a.lower) / a.length;
                if a.circle {
                    u = u.rem_euclid(1.0);
                }
                u * n - self.grid.offset
            })
            .collect()
    }

    /// Per axis, the index of the grid point whose cell holds the coordinate u.
    fn nearest(&self, u: &[f64]) -> Vec<usize> {
        let n = self.grid.per_coordinate;
        u.iter()
            .zip(&self.axes)
            .map(|(&x, a)| {
                let i = x.round();
                if a.circle { (i.rem_euclid(n as f64) as usize) % n } else { i.clamp(0.0, (n - 1) as f64) as usize }
            })
            .collect()
    }

    /// The grid point's number from per-axis indices.
    fn index(&self, idx: &[usize]) -> usize {
        idx.iter().rev().fold(0, |k, &i| k * self.grid.per_coordinate + i)
    }

    /// Per-axis indices of grid point k.
    fn indices(&self, k: usize) -> Vec<usize> {
        let n = self.grid.per_coordinate;
        let mut k = k;
        self.axes
            .iter()
            .map(|_| {
                let i = k % n;
                k /= n;
                i
            })
            .collect()
    }

    /// The regularity of fold f's strip at grid coordinates u, when u is on its segment's row
    /// within the strip.
    fn strip_value(&self, f: &crate::section::FoldStrip, u: &[f64], cell: &[usize]) -> Option<f64> {
        let (a, b) = (self.indices(f.between[0]), self.indices(f.between[1]));
        let r = (0..a.len()).find(|&r| a[r] != b[r])?;
        if (0..a.len()).any(|j| j != r && cell[j] != a[j]) {
            return None;
        }
        let n = self.grid.per_coordinate as f64;
        let mut t = u[r] - a[r] as f64;
        if self.axes[r].circle {
            // across the wrap when b is behind a
            t = (t + 0.5 * n).rem_euclid(n) - 0.5 * n;
        }
        if !(f.lower <= t && t <= f.upper) {
            return None;
        }
        let thr = self.grid.singular_below;
        let v = if t < f.at {
            thr + (f.regularity - thr) * (t - f.lower) / (f.at - f.lower)
        } else if t > f.at {
            thr + (f.regularity - thr) * (f.upper - t) / (f.upper - f.at)
        } else {
            f.regularity
        };
        Some(v.min(thr))
    }

    /// The regularity at shape s (0 where the sampled value is undefined), with where it comes
    /// from: the grid point's cell, or a fold strip (its fold's shape).
    fn evaluate(&self, s: &[f64]) -> (f64, SingularEvidence) {
        let u = self.coordinates(s);
        let cell = self.nearest(&u);
        let k = self.index(&cell);
        let mut best = (self.grid.values[k].unwrap_or(0.0), SingularEvidence::Cell(self.point(k)));
        for &i in self.by_point.get(&k).map(Vec::as_slice).unwrap_or(&[]) {
            let f = &self.grid.folds[i];
            if let Some(v) = self.strip_value(f, &u, &cell)
                && v < best.0
            {
                best = (v, SingularEvidence::Fold(self.fold_point(f)));
            }
        }
        best
    }

    /// The shape of fold f.
    fn fold_point(&self, f: &crate::section::FoldStrip) -> Vec<f64> {
        let (a, b) = (self.point(f.between[0]), self.point(f.between[1]));
        a.iter()
            .zip(&b)
            .zip(&self.axes)
            .map(|((x, y), ax)| {
                let mut y = *y;
                if ax.circle && y < x - 0.5 * ax.length {
                    y += ax.length;
                }
                x + f.at * (y - x)
            })
            .collect()
    }

    /// The regularity at shape s (0 where the sampled value is undefined).
    pub fn value_at(&self, s: &[f64]) -> f64 {
        self.evaluate(s).0
    }

    /// (regularity, evidence) where s is in the singular set (the regularity below the threshold).
    pub fn singular_at(&self, s: &[f64]) -> Option<(f64, SingularEvidence)> {
        let (v, e) = self.evaluate(s);
        (v < self.grid.singular_below).then_some((v, e))
    }

    /// The part of S inside the singular set, as boxes in shape coordinates ([lower corner, upper
    /// corner]; a box may reach past a circle's end, to be read wrapped): the singular cells,
    /// then the fold strips.
    pub fn singular_boxes(&self) -> Vec<[Vec<f64>; 2]> {
        let n = self.grid.per_coordinate as f64;
        let h: Vec<f64> = self.axes.iter().map(|a| a.length / n).collect();
        let thr = self.grid.singular_below;
        let cell_box = |k: usize| -> [Vec<f64>; 2] {
            let p = self.point(k);
            [p.iter().zip(&h).map(|(x, h)| x - 0.5 * h).collect(), p.iter().zip(&h).map(|(x, h)| x + 0.5 * h).collect()]
        };
        let singular = |k: usize| self.grid.values[k].is_none_or(|v| v < thr);
        let mut out: Vec<[Vec<f64>; 2]> = (0..self.grid.values.len()).filter(|&k| singular(k)).map(cell_box).collect();
        for f in &self.grid.folds {
            let (a, b) = (self.indices(f.between[0]), self.indices(f.between[1]));
            let Some(r) = (0..a.len()).find(|&r| a[r] != b[r]) else { continue };
            let [mut lo, mut hi] = cell_box(f.between[0]);
            let start = self.point(f.between[0])[r];
            lo[r] = start + f.lower * h[r];
            hi[r] = start + f.upper * h[r];
            out.push([lo, hi]);
        }
        out
    }
}

/// The singular set's query of a map: its regularity field where stored, else its listed points
/// with half a grid spacing around each.
#[derive(Clone, Debug)]
enum SingularQuery {
    Field(RegularityField),
    Listed { axes: Vec<GridAxis>, spacing: Vec<f64>, points: Vec<Vec<f64>>, threshold: f64 },
}

impl SingularQuery {
    /// The query of a verdict over `space`; None where nothing is refused (no singular set).
    fn new(space: &crate::fem::ShapeSpace, verdict: &crate::section::Verdict) -> Result<Option<SingularQuery>> {
        let Some(set) = &verdict.singular_set else { return Ok(None) };
        if let Some(grid) = &verdict.regularity_grid {
            return Ok(Some(SingularQuery::Field(RegularityField::new(space, grid)?)));
        }
        let axes = GridAxis::of(space);
        let n = (set.samples.max(1) as f64).powf(1.0 / axes.len().max(1) as f64).round().max(1.0);
        let spacing = axes.iter().map(|a| a.length / n).collect();
        let points = set.points.iter().map(|p| p.0.clone()).filter(|p| p.len() == axes.len()).collect();
        Ok(Some(SingularQuery::Listed { axes, spacing, points, threshold: crate::section::SINGULAR_REGULARITY }))
    }

    fn at(&self, s: &[f64]) -> Option<(Option<f64>, f64, SingularEvidence)> {
        match self {
            SingularQuery::Field(f) => f.singular_at(s).map(|(v, e)| (Some(v), f.threshold(), e)),
            SingularQuery::Listed { axes, spacing, points, threshold } => {
                let near = |p: &Vec<f64>| {
                    p.iter().zip(s).zip(axes.iter().zip(spacing)).all(|((x, y), (a, h))| {
                        let mut d = y - x;
                        if a.circle {
                            d -= a.length * (d / a.length).round();
                        }
                        d.abs() <= 0.5 * h
                    })
                };
                points.iter().find(|p| near(p)).map(|p| (None, *threshold, SingularEvidence::Listed(p.clone())))
            }
        }
    }
}

impl FlatOutputMap {
    /// The map's regularity over S as sampled by the solver (absent for d = 1 planar maps and
    /// maps written before it was stored).
    pub fn regularity_field(&self) -> Result<Option<RegularityField>> {
        self.section.verdict.regularity_grid.as_ref().map(|g| RegularityField::new(&self.section.mesh.space, g)).transpose()
    }

    /// The map's regularity at shape s (the shape joints' values), where stored (see
    /// [`RegularityField::value_at`]; for many shapes, build the field once).
    pub fn regularity_at(&self, s: &[f64]) -> Option<f64> {
        self.regularity_field().ok().flatten().filter(|_| s.len() == self.section.mesh.dim()).map(|f| f.value_at(s))
    }

    /// Whether shape s is inside the singular set of a `flat_except` map (None: outside, or the
    /// map has none). Builds the query each call: for many shapes, [`Evaluator::singular_at`].
    pub fn singular_at(&self, s: &[f64]) -> Option<SingularPoint> {
        let q = SingularQuery::new(&self.section.mesh.space, &self.section.verdict).ok().flatten()?;
        singular_point(&q, &self.shape_joint_names(), s)
    }
}

fn singular_point(q: &SingularQuery, joints: &[String], s: &[f64]) -> Option<SingularPoint> {
    if s.len() != joints.len() {
        return None;
    }
    q.at(s).map(|(regularity, threshold, evidence)| SingularPoint { joints: joints.to_vec(), shape: s.to_vec(), regularity, threshold, evidence })
}
