//! Library errors. Every error that user input can cause is one of these, with a message that says
//! what is wrong and where; none of them is a panic. [`Error`] is the core's (model, geometry,
//! solver, map, lift: no I/O); [`ShellError`] adds what the shells (CLI, ROS node, bags, line
//! protocols) meet around it: files and streams, DDS.

use thiserror::Error;

/// An error of the core: of its input (URDF, problem, map, request) or of the numerics.
#[derive(Debug, Error)]
pub enum Error {
    /// The URDF text cannot be read as a robot (XML, missing elements, bad values).
    #[error("malformed URDF: {0}")]
    Urdf(String),
    /// The problem file (actuation, symmetry, solver settings) is not valid.
    #[error("malformed problem file: {0}")]
    Problem(String),
    /// A name (link, joint, actuator, …) that the robot or problem does not have.
    #[error("unknown {kind} '{name}'{hint}")]
    UnknownName {
        /// What was named ("link", "joint", …).
        kind: &'static str,
        /// The name given.
        name: String,
        /// The known names, or another hint (starts with a space, or empty).
        hint: String,
    },
    /// The robot model is not one the dynamics can use (a loop, no mass, …).
    #[error("invalid model: {0}")]
    Model(String),
    /// A link's inertia is not physical (not positive definite, triangle inequality).
    #[error("invalid inertia on link '{link}': {why}")]
    Inertia {
        /// The link.
        link: String,
        /// What is wrong with its inertia.
        why: String,
    },
    /// The inputs' rank differs from the symmetry group's dimension: no geometric flat output.
    #[error("actuation does not match the symmetry: rank F = {rank_f} but dim G = {dim_g} ({detail})")]
    RankMismatch {
        /// The rank of the input matrix F.
        rank_f: usize,
        /// The dimension of the symmetry group G.
        dim_g: usize,
        /// Where, and which inputs.
        detail: String,
    },
    /// A valid request this version does not handle (said what and why).
    #[error("unsupported by this version: {0}")]
    Unsupported(String),
    /// A flat-output map file that cannot be read or does not fit the robot.
    #[error("invalid flat-output map: {0}")]
    Map(String),
    /// A request or argument out of its range (NaN, a wrong length, an unknown option).
    #[error("invalid input: {0}")]
    Input(String),
    /// The numerics failed (a singular factorization, no convergence).
    #[error("numerical failure: {0}")]
    Numerical(String),
    /// A configuration inside the singular set of a `flat_except` map: refused.
    #[error("{0}")]
    Singular(Box<crate::map::SingularPoint>),
}

impl Error {
    /// A stable machine-readable name of the error's kind (for `--json` answers).
    pub fn kind(&self) -> &'static str {
        match self {
            Error::Urdf(_) => "urdf",
            Error::Problem(_) => "problem",
            Error::UnknownName { .. } => "unknown_name",
            Error::Model(_) => "model",
            Error::Inertia { .. } => "inertia",
            Error::RankMismatch { .. } => "rank_mismatch",
            Error::Unsupported(_) => "unsupported",
            Error::Map(_) => "map",
            Error::Input(_) => "input",
            Error::Numerical(_) => "numerical",
            Error::Singular(_) => "singular",
        }
    }
}

/// The core's result.
pub type Result<T> = std::result::Result<T, Error>;

/// An error of a shell: the core's, or one of reading/writing a file or stream, or of ROS 2 / DDS.
#[derive(Debug, Error)]
pub enum ShellError {
    /// The core's error.
    #[error(transparent)]
    Core(#[from] Error),
    /// A file or stream that cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file, or "stdin".
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A file or stream that cannot be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file or directory, or "stdout".
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// ROS 2 / DDS (a participant, endpoint or thread that cannot be created).
    #[error("ROS 2 / DDS: {0}")]
    Dds(String),
}

impl ShellError {
    /// A stable machine-readable name of the error's kind (the core's kinds, `io`, `dds`).
    pub fn kind(&self) -> &'static str {
        match self {
            ShellError::Core(e) => e.kind(),
            ShellError::Read { .. } | ShellError::Write { .. } => "io",
            ShellError::Dds(_) => "dds",
        }
    }
}

/// A shell's result.
pub type ShellResult<T> = std::result::Result<T, ShellError>;

/// " (known: a, b, c)" for an error message.
pub fn known_names<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    let v: Vec<&str> = names.into_iter().collect();
    if v.is_empty() { String::new() } else { format!(" (known: {})", v.join(", ")) }
}
