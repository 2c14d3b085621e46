//! The commands of the `geoflat` binary, one module each: thin shells around the library.

use geoflat::error::{Error, ShellError};
use geoflat::map::FlatOutputMap;

pub mod eval;
pub mod lift;
pub mod mass_matrix;
pub mod plot;
pub mod replay;
pub mod solve;

pub fn read(path: &str) -> Result<String, ShellError> {
    std::fs::read_to_string(path).map_err(|e| ShellError::Read { path: path.into(), source: e })
}

/// A map file, refused unread when larger than [`geoflat::map::MAX_MAP_BYTES`].
pub fn read_map(path: &str) -> Result<FlatOutputMap, ShellError> {
    let len = std::fs::metadata(path).map_err(|e| ShellError::Read { path: path.into(), source: e })?.len();
    if len > geoflat::map::MAX_MAP_BYTES {
        return Err(Error::Map(format!("{path} has {len} bytes: a map file has at most {}", geoflat::map::MAX_MAP_BYTES)).into());
    }
    Ok(FlatOutputMap::from_json(&read(path)?)?)
}
