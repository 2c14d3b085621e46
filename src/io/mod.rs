//! The io layer: the text formats around the core. URDF -> [`crate::model::Model`] ([`urdf`],
//! the only module that reads URDF), the JSON plans and lifted motions of the lift ([`plan`]) and
//! the line protocols of `eval`, `lift` and `mass-matrix` ([`lines`]). The core (model, geometry,
//! transcription, section, map, lift) reads and writes no files or streams; the one exception to
//! the layering left is the map, which serializes itself as JSON text and rebuilds its bundle from
//! the URDF text it carries (through [`urdf`]).

pub mod lines;
pub mod plan;
pub mod urdf;
