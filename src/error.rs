//! Library errors. Every error that user input can cause is one of these, with a message that says
//! what is wrong and where; none of them is a panic.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Io { path: String, source: std::io::Error },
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
    #[error("ROS 2 / DDS: {0}")]
    Dds(String),
}

impl Error {
    /// A stable machine-readable name of the error's kind (for `--json` answers).
    pub fn kind(&self) -> &'static str {
        match self {
            Error::Io { .. } => "io",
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
            Error::Dds(_) => "dds",
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;

/// " (known: a, b, c)" for an error message.
pub fn known_names<'a>(names: impl IntoIterator<Item = &'a str>) -> String {
    let v: Vec<&str> = names.into_iter().collect();
    if v.is_empty() { String::new() } else { format!(" (known: {})", v.join(", ")) }
}
