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
#[derive(Clone, Debug, Serialize)]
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
    /// The origin of the reference trivialization: the reference link's origin, or the system
    /// COM (with the link's orientation). Absent: `com` for SE(3), `link_origin` otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_point: Option<ReferencePoint>,
    #[serde(default)]
    pub gauge: Gauge,
    /// Maximum re-linearization iterations.
    #[serde(default = "default_iterations")]
    pub max_iterations: usize,
    /// τ of the QP step: directions in which C curves less than τ relative to its stiffest one are
    /// decided by the cost (see `qp`). Balances round-off (~1e-16/τ) against bias (~τ).
    #[serde(default = "default_null_tolerance")]
    pub null_tolerance: f64,
    /// Refine the mesh (double `elements`) until the error estimate of the flat output, in m and
    /// rad, is at most this (up to 512 elements). Absent: solve on `elements` as given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<f64>,
    /// Threads for the geometry and the candidates (absent: every core).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    /// How the candidates are searched: `best_first` leaves a candidate unfinished once the
    /// lower estimate of its final cost is above the chosen one's; `coarse_to_fine` (default) does
    /// that on a mesh half as fine where the problem is large, and solves only the chosen
    /// candidate on the given mesh; `exhaustive` runs every candidate to its end first (slower;
    /// the same choice as `best_first` unless an estimate was wrong).
    #[serde(default, skip_serializing_if = "is_default")]
    pub search: Search,
}

/// See [`SolverOptions::search`].
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Search {
    /// Best first on a coarser mesh where the problem is large, then the chosen one refined.
    #[default]
    CoarseToFine,
    /// Best first, on the candidates' cost bounds.
    BestFirst,
    /// Every candidate to the end of its re-linearization.
    Exhaustive,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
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
    1e-7
}

impl Default for SolverOptions {
    fn default() -> Self {
        Self {
            elements: default_elements(),
            quadrature: default_quadrature(),
            cost: Cost::default(),
            reference_link: default_reference(),
            reference_point: None,
            gauge: Gauge::default(),
            max_iterations: default_iterations(),
            null_tolerance: default_null_tolerance(),
            tolerance: None,
            threads: None,
            search: Search::default(),
        }
    }
}

/// Where the reference trivialization puts the origin of G's element (its orientation is the
/// reference link's): both are equivariant, q ↦ g(q) with g(h · q) = h g(q).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ReferencePoint {
    /// The reference link's origin.
    LinkOrigin,
    /// The system centre of mass.
    Com,
}

/// The cost that picks among orthogonal sections.
#[derive(Clone, Debug, Serialize, PartialEq, Default)]
#[serde(untagged)]
pub enum Cost {
    /// The paper's momentum perturbation cost (mechanical connection): written `momentum`.
    #[default]
    #[serde(serialize_with = "momentum_tag::serialize")]
    Momentum,
    /// Canonical flat connection of a link's frame: `{frame: LINK}`.
    Frame { frame: String },
}

mod momentum_tag {
    use serde::Serializer;
    pub fn serialize<S: Serializer>(s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str("momentum")
    }
}

/// Gauge: `auto` (flat-output origin closest, in mean square over S, to the system COM; zero mean
/// rotation relative to the reference frame) or pinned: the flat output's pose relative to the
/// reference trivialization's frame at one shape.
#[derive(Clone, Debug, Serialize, PartialEq, Default)]
#[serde(untagged)]
pub enum Gauge {
    #[default]
    #[serde(serialize_with = "auto_tag::serialize")]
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
    use serde::Serializer;
    pub fn serialize<S: Serializer>(s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str("auto")
    }
}

/// A list of joint names, or `translation` / `rigid` (a clear word for anything else, where an
/// untagged enum would only say that no variant matched).
impl<'de> Deserialize<'de> for Symmetry {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Symmetry;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a list of base joint names, `translation` or `rigid`")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<Symmetry, E> {
                SymmetryKind::deserialize(serde::de::value::StrDeserializer::<E>::new(s)).map(Symmetry::Kind)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, seq: A) -> std::result::Result<Symmetry, A::Error> {
                Vec::<String>::deserialize(serde::de::value::SeqAccessDeserializer::new(seq)).map(Symmetry::Joints)
            }
        }
        d.deserialize_any(V)
    }
}

/// A value (`what`, for messages) written either as one keyword (`keyword` → `word`) or as a mapping read into `M`
/// (with `deny_unknown_fields`, so an unknown key is refused by name, where an untagged enum would
/// only say that no variant matched) and converted by `from_map`.
fn keyword_or_mapping<'de, D, M, T>(
    d: D,
    what: &'static str,
    keyword: &'static str,
    word: T,
    expecting: &'static str,
    from_map: fn(M) -> T,
) -> std::result::Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    M: Deserialize<'de>,
{
    struct V<M, T> {
        what: &'static str,
        keyword: &'static str,
        word: T,
        expecting: &'static str,
        from_map: fn(M) -> T,
    }
    impl<'de, M: Deserialize<'de>, T> serde::de::Visitor<'de> for V<M, T> {
        type Value = T;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "`{}` or `{}`", self.keyword, self.expecting)
        }
        fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<T, E> {
            if s == self.keyword { Ok(self.word) } else { Err(E::custom(format!("unknown {} '{s}' (use {} or {})", self.what, self.keyword, self.expecting))) }
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, map: A) -> std::result::Result<T, A::Error> {
            M::deserialize(serde::de::value::MapAccessDeserializer::new(map)).map(self.from_map)
        }
    }
    d.deserialize_any(V { what, keyword, word, expecting, from_map })
}

/// `momentum` or `{frame: LINK}`.
impl<'de> Deserialize<'de> for Cost {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Frame {
            frame: String,
        }
        keyword_or_mapping(d, "cost", "momentum", Cost::Momentum, "{frame: LINK}", |f: Frame| Cost::Frame { frame: f.frame })
    }
}

/// `auto` or `{shape, position, angle}`.
impl<'de> Deserialize<'de> for Gauge {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Pinned {
            shape: f64,
            #[serde(default)]
            position: [f64; 3],
            #[serde(default)]
            angle: f64,
        }
        keyword_or_mapping(d, "gauge", "auto", Gauge::Auto, "{shape, position, angle}", |p: Pinned| Gauge::Pinned {
            shape: p.shape,
            position: p.position,
            angle: p.angle,
        })
    }
}

/// Deepest nesting of collections a problem file may have (the real ones nest 4 deep).
pub const MAX_YAML_DEPTH: usize = 32;
/// Largest problem file, in bytes.
pub const MAX_PROBLEM_BYTES: usize = 1 << 20;
/// Most actuator inputs (directions + axes + joints) in one problem: a planar robot has at most a
/// handful of independent ones, and each input is a column of F in every geometry evaluation.
pub const MAX_INPUTS: usize = 64;
/// Largest |value| of a physical number in the problem file (gravity, points, directions, gauge).
pub const MAX_ABS: f64 = 1e9;

/// A conservative estimate of the nesting depth of YAML text (flow brackets outside quotes and
/// comments, plus block levels by indentation and `- ` markers), computed in one pass before
/// the YAML parser (whose loader is recursive and slow on deep input) sees the text.
pub fn yaml_depth(text: &str) -> usize {
    let mut max = 0;
    let mut flow = 0usize;
    let mut indents: Vec<usize> = Vec::new();
    for line in text.lines() {
        let body = line.trim_start_matches(' ');
        let mut col = line.len() - body.len();
        let mut rest = body;
        if flow == 0 && !rest.is_empty() && !rest.starts_with('#') {
            while indents.last().is_some_and(|&i| i >= col) {
                indents.pop();
            }
            indents.push(col);
            // `- - - x`: each marker opens one more level.
            while let Some(r) = rest.strip_prefix("- ").or_else(|| rest.strip_prefix('-').filter(|r| r.is_empty())) {
                let trimmed = r.trim_start_matches(' ');
                col += rest.len() - trimmed.len();
                rest = trimmed;
                indents.push(col);
            }
        }
        let mut quote: Option<char> = None;
        // The last non-space character outside quotes: brackets and quotes only open where a value
        // starts (`a[1]` is a plain scalar).
        let mut prev: Option<char> = None;
        for (i, c) in rest.char_indices() {
            let at_value = matches!(prev, None | Some(':' | '-' | '[' | '{' | ','));
            match (quote, c) {
                (Some(q), c) if c == q => quote = None,
                (Some(_), _) => {}
                (None, '\'' | '"') if at_value => quote = Some(c),
                (None, '#') if i == 0 || rest[..i].ends_with(' ') => break,
                (None, '[' | '{') if at_value => flow += 1,
                (None, ']' | '}') if flow > 0 => flow -= 1,
                _ => {}
            }
            if quote.is_none() && c != ' ' {
                prev = Some(c);
            }
            max = max.max(flow + indents.len());
        }
        max = max.max(flow + indents.len());
    }
    max
}

impl Problem {
    /// Parse YAML (JSON is YAML too), then [`Problem::validate`]. The text is refused before the
    /// YAML parser sees it when it is larger than [`MAX_PROBLEM_BYTES`] or nests deeper than
    /// [`MAX_YAML_DEPTH`]; unknown keys anywhere are refused by name.
    pub fn parse(text: &str) -> Result<Problem> {
        if text.len() > MAX_PROBLEM_BYTES {
            return Err(Error::Problem(format!("{} bytes: a problem file has at most {MAX_PROBLEM_BYTES} bytes", text.len())));
        }
        let depth = yaml_depth(text);
        if depth > MAX_YAML_DEPTH {
            return Err(Error::Problem(format!("nested {depth} levels deep: a problem file nests at most {MAX_YAML_DEPTH} levels")));
        }
        let p: Problem = serde_yaml::from_str(text).map_err(|e| Error::Problem(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Everything about a parsed problem that its types cannot say: also run on the problem
    /// embedded in a flat-output map when the map is loaded.
    pub fn validate(&self) -> Result<()> {
        self.check()?;
        let finite = |what: &str, v: &[f64]| -> Result<()> {
            match v.iter().find(|x| !(x.is_finite() && x.abs() <= MAX_ABS)) {
                Some(x) => Err(Error::Problem(format!("{what} contains {x}: numbers must be finite and at most {MAX_ABS:e} in magnitude"))),
                None => Ok(()),
            }
        };
        finite("gravity", &self.gravity)?;
        let mut inputs = 0usize;
        for a in &self.actuators {
            match a.kind()? {
                ActuatorKind::Force(f) => {
                    finite(&format!("actuator '{}' point", a.name), &f.point)?;
                    for d in &f.directions {
                        finite(&format!("actuator '{}' direction", a.name), d)?;
                    }
                    inputs += f.directions.len();
                    if f.directions.is_empty() {
                        return Err(Error::Problem(format!("actuator '{}' has no directions", a.name)));
                    }
                }
                ActuatorKind::Torque(t) => {
                    for d in &t.axes {
                        finite(&format!("actuator '{}' axis", a.name), d)?;
                    }
                    inputs += t.axes.len();
                    if t.axes.is_empty() {
                        return Err(Error::Problem(format!("actuator '{}' has no axes", a.name)));
                    }
                }
                ActuatorKind::Joint(_) => inputs += 1,
            }
        }
        if inputs > MAX_INPUTS {
            return Err(Error::Problem(format!("{inputs} actuator inputs (directions, axes and joints): at most {MAX_INPUTS} are supported")));
        }
        let s = &self.solver;
        if !(1..=1000).contains(&s.max_iterations) {
            return Err(Error::Problem(format!("solver.max_iterations = {} must be in 1..=1000", s.max_iterations)));
        }
        if let Gauge::Pinned { shape, position, angle } = &s.gauge {
            finite("solver.gauge", &[*shape, *angle, position[0], position[1], position[2]])?;
        }
        Ok(())
    }

    fn check(&self) -> Result<()> {
        if self.gravity.iter().any(|x| !x.is_finite()) {
            return Err(Error::Problem("gravity must be finite".into()));
        }
        if let (Some(_), Some(_)) = (&self.base.joints, &self.base.free_flyer) {
            return Err(Error::Problem(
                "base needs one of `joints: [...]` or `free_flyer: planar|spatial`, not both (or leave `base` out to take it from the URDF)".into(),
            ));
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
        if let Some(t) = s.tolerance
            && !(t > 0.0 && t.is_finite())
        {
            return Err(Error::Problem(format!("solver.tolerance = {t} must be a positive number (metres and radians of the flat output)")));
        }
        if let Some(t) = s.threads
            && !(1..=256).contains(&t)
        {
            return Err(Error::Problem(format!("solver.threads = {t} must be in 1..=256 (leave it out for every core)")));
        }
        if !(s.null_tolerance > 0.0 && s.null_tolerance < 1.0) {
            return Err(Error::Problem("solver.null_tolerance must be in (0, 1)".into()));
        }
        if let Gauge::Pinned { shape, position, angle } = &s.gauge
            && (!shape.is_finite() || !angle.is_finite() || position.iter().any(|x| !x.is_finite()))
        {
            return Err(Error::Problem("solver.gauge must be finite".into()));
        }
        Ok(())
    }
}
