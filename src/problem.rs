//! The problem file (YAML or JSON): everything about the flat-output search that a URDF cannot say.
//! This schema is a contract; keys may be added, never renamed.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// World-frame gravity (m/s^2).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// Missing: from the URDF (a floating / planar root joint makes a free-flyer).
    #[serde(default)]
    pub base: Base,
    pub symmetry: Symmetry,
    pub actuators: Vec<Actuator>,
    #[serde(default)]
    pub solver: SolverOptions,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// How the base moves: URDF joints from the root link, or a free-flyer attached to the root.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_flyer: Option<FreeFlyerKind>,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum FreeFlyerKind {
    Planar,
    Spatial,
}

/// The symmetry group G: base joints whose motions form it, or for a free-flyer its kind.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Symmetry {
    Joints(Vec<String>),
    Kind(SymmetryKind),
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SymmetryKind {
    Translation,
    Rigid,
}

/// One actuator; it contributes its inputs (one per direction / axis / joint) to F.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force: Option<ForceActuator>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<TorqueActuator>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<String>,
}

/// Forces applied at `point` of `link` along `directions` (both in the link frame).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceActuator {
    pub link: String,
    #[serde(default)]
    pub point: [f64; 3],
    pub directions: Vec<[f64; 3]>,
}

/// Torques on `link` about `axes` (link frame).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueActuator {
    pub link: String,
    pub axes: Vec<[f64; 3]>,
}

/// The kind of one actuator entry, after validation.
#[derive(Clone, Debug)]
pub enum ActuatorKind<'a> {
    Force(&'a ForceActuator),
    Torque(&'a TorqueActuator),
    Joint(&'a str),
}

impl Actuator {
    pub fn kind(&self) -> Result<ActuatorKind<'_>> {
        match (&self.force, &self.torque, &self.joint) {
            (Some(f), None, None) => Ok(ActuatorKind::Force(f)),
            (None, Some(t), None) => Ok(ActuatorKind::Torque(t)),
            (None, None, Some(j)) => Ok(ActuatorKind::Joint(j)),
            _ => Err(Error::Problem(format!("actuator '{}' must have exactly one of force, torque, joint", self.name))),
        }
    }
}

/// Solver options (all optional).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverOptions {
    /// Finite elements per shape coordinate.
    #[serde(default = "default_elements")]
    pub elements: usize,
    /// Gauss points per element and coordinate.
    #[serde(default = "default_quadrature")]
    pub quadrature: usize,
    #[serde(default)]
    pub cost: Cost,
    /// Reference trivialization: `auto` or a link name.
    #[serde(default = "default_reference")]
    pub reference_link: String,
    #[serde(default)]
    pub gauge: Gauge,
    /// Maximum re-linearization iterations.
    #[serde(default = "default_iterations")]
    pub max_iterations: usize,
    /// Relative eigenvalue threshold below which the stationarity constraint counts as null.
    #[serde(default = "default_null_tolerance")]
    pub null_tolerance: f64,
}

fn default_elements() -> usize {
    8
}
fn default_quadrature() -> usize {
    6
}
fn default_reference() -> String {
    "auto".into()
}
fn default_iterations() -> usize {
    30
}
fn default_null_tolerance() -> f64 {
    1e-10
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            elements: default_elements(),
            quadrature: default_quadrature(),
            cost: Cost::default(),
            reference_link: default_reference(),
            gauge: Gauge::default(),
            max_iterations: default_iterations(),
            null_tolerance: default_null_tolerance(),
        }
    }
}

/// The cost that picks among orthogonal sections.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(untagged)]
pub enum Cost {
    /// The paper's momentum perturbation cost (mechanical connection): written `momentum`.
    #[default]
    #[serde(with = "momentum_tag")]
    Momentum,
    /// Canonical flat connection of a link's frame: `{frame: LINK}`.
    Frame { frame: String },
}

mod momentum_tag {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    pub fn serialize<S: Serializer>(s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str("momentum")
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<(), D::Error> {
        let s = String::deserialize(d)?;
        if s == "momentum" { Ok(()) } else { Err(D::Error::custom(format!("unknown cost '{s}' (use momentum or {{frame: LINK}})"))) }
    }
}

/// Gauge: `auto` (flat-output origin closest, in mean square over S, to the system COM; zero mean
/// rotation relative to the reference frame) or pinned: the flat output's pose relative to the
/// reference trivialization's frame at one shape.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(untagged)]
pub enum Gauge {
    #[default]
    #[serde(with = "auto_tag")]
    Auto,
    Pinned {
        /// Shape at which the offset is pinned.
        shape: f64,
        /// World-frame position offset (x, y, z; y ignored for planar groups).
        #[serde(default)]
        position: [f64; 3],
        /// Rotation offset about +y (rad), for rotation groups.
        #[serde(default)]
        angle: f64,
    },
}

mod auto_tag {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    pub fn serialize<S: Serializer>(s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str("auto")
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<(), D::Error> {
        let s = String::deserialize(d)?;
        if s == "auto" { Ok(()) } else { Err(D::Error::custom(format!("unknown gauge '{s}' (use auto or {{shape, position, angle}})"))) }
    }
}

impl Problem {
    /// Parse YAML (JSON is YAML too).
    pub fn parse(text: &str) -> Result<Problem> {
        let p: Problem = serde_yaml::from_str(text).map_err(|e| Error::Problem(e.to_string()))?;
        p.check()?;
        Ok(p)
    }

    fn check(&self) -> Result<()> {
        if self.gravity.iter().any(|x| !x.is_finite()) {
            return Err(Error::Problem("gravity must be finite".into()));
        }
        match (&self.base.joints, &self.base.free_flyer) {
            (Some(_), Some(_)) => {
                return Err(Error::Problem("base needs one of `joints: [...]` or `free_flyer: planar|spatial`, not both (or leave `base` out to take it from the URDF)".into()));
            }
            _ => {}
        }
        if self.actuators.is_empty() {
            return Err(Error::Problem("no actuators: at least one force, torque or joint effort is needed".into()));
        }
        let mut names = std::collections::HashSet::new();
        for a in &self.actuators {
            a.kind()?;
            if !names.insert(a.name.as_str()) {
                return Err(Error::Problem(format!("actuator name '{}' is used twice", a.name)));
            }
        }
        let s = &self.solver;
        if !(1..=512).contains(&s.elements) {
            return Err(Error::Problem(format!("solver.elements = {} must be in 1..=512", s.elements)));
        }
        if !(2..=16).contains(&s.quadrature) {
            return Err(Error::Problem(format!("solver.quadrature = {} must be in 2..=16", s.quadrature)));
        }
        if !(s.null_tolerance > 0.0 && s.null_tolerance < 1.0) {
            return Err(Error::Problem("solver.null_tolerance must be in (0, 1)".into()));
        }
        if let Gauge::Pinned { shape, position, angle } = &s.gauge {
            if !shape.is_finite() || !angle.is_finite() || position.iter().any(|x| !x.is_finite()) {
                return Err(Error::Problem("solver.gauge must be finite".into()));
            }
        }
        Ok(())
    }
}
