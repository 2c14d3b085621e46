//! Library errors. Every error that user input can cause is one of these, with a message that says
//! what is wrong and where; none of them is a panic. [`Error`] is the core's (model, geometry,
//! solver, map, lift: no I/O); [`ShellError`] adds what the shells (CLI, ROS node, bags, line
//! protocols) meet around it: files and streams, DDS.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    #[error("malformed URDF: {0}")]
    Urdf(String),
    #[error("malformed problem file: {0}")]
    Problem(String),
    #[error("unknown {kind} '{name}'{hint}")]
    UnknownName { kind: &'static str, name: String, hint: String },
    #[error("invalid model: {0}")]
    Model(String),
    #[error("invalid inertia on link '{link}': {why}")]
    Inertia { link: String, why: String },
    #[error("actuation does not match the symmetry: rank F = {rank_f} but dim G = {dim_g} ({detail})")]
    RankMismatch { rank_f: usize, dim_g: usize, detail: String },
    #[error("unsupported by this version: {0}")]
    Unsupported(String),
    #[error("invalid flat-output map: {0}")]
    Map(String),
    #[error("invalid input: {0}")]
    Input(String),
    #[error("numerical failure: {0}")]
    Numerical(String),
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
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// An error of a shell: the core's, or one of reading/writing a file or stream, or of ROS 2 / DDS.
#[derive(Debug, Error)]
pub enum ShellError {
    #[error(transparent)]
    Core(#[from] Error),
    #[error("cannot read {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("cannot write {path}: {source}")]
    Write { path: String, source: std::io::Error },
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

pub type ShellResult<T> = std::result::Result<T, ShellError>;

/// " (known: a, b, c)" for an error message.
pub fn known_names<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    let v: Vec<&str> = names.into_iter().collect();
    if v.is_empty() { String::new() } else { format!(" (known: {})", v.join(", ")) }
}
