//! `metadata.yaml` (rosbag2_bagfile_information): reading any version leniently, writing version 9
//! as rosbag2 Jazzy does.

use super::{BagError, Storage, io_err};
use serde_yaml::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub(super) struct MetaTopic {
    pub name: String,
    pub msg_type: String,
    pub count: Option<u64>,
}

pub(super) struct BagInfo {
    pub storage: Storage,
    pub files: Vec<String>,
    pub topics: Vec<MetaTopic>,
}

pub(super) fn parse(path: &Path) -> Result<BagInfo, BagError> {
    let bad = |reason: String| BagError::Metadata { path: path.to_path_buf(), reason };
    let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
    let root: Value = serde_yaml::from_str(&text).map_err(|e| bad(format!("not valid YAML: {e}")))?;
    let info = root.get("rosbag2_bagfile_information").filter(|v| v.is_mapping()).ok_or_else(|| bad("no rosbag2_bagfile_information mapping".into()))?;
    let storage = match info.get("storage_identifier").map(|v| v.as_str()) {
        Some(Some("mcap")) => Storage::Mcap,
        Some(Some("sqlite3")) => Storage::Sqlite3,
        Some(Some(other)) => {
            return Err(BagError::Unsupported { path: path.to_path_buf(), reason: format!("storage_identifier '{other}' (supported: mcap, sqlite3)") });
        }
        Some(None) => return Err(bad("storage_identifier is not a string".into())),
        None => return Err(bad("no storage_identifier".into())),
    };
    for key in ["compression_mode", "compression_format"] {
        if let Some(v) = info.get(key).and_then(|v| v.as_str()).filter(|v| !v.is_empty()) {
            return Err(BagError::Unsupported {
                path: path.to_path_buf(),
                reason: format!("compressed bag ({key}: {v}); decompress it first (ros2 bag convert)"),
            });
        }
    }
    let files = info
        .get("relative_file_paths")
        .ok_or_else(|| bad("no relative_file_paths".into()))?
        .as_sequence()
        .ok_or_else(|| bad("relative_file_paths is not a list".into()))?
        .iter()
        .map(|v| v.as_str().map(str::to_string).ok_or_else(|| bad("relative_file_paths holds a non-string".into())))
        .collect::<Result<Vec<_>, _>>()?;
    if files.is_empty() {
        return Err(bad("relative_file_paths is empty".into()));
    }
    let mut topics = Vec::new();
    if let Some(list) = info.get("topics_with_message_count").filter(|v| !v.is_null()) {
        let list = list.as_sequence().ok_or_else(|| bad("topics_with_message_count is not a list".into()))?;
        for (i, t) in list.iter().enumerate() {
            let tm = t.get("topic_metadata").ok_or_else(|| bad(format!("topics_with_message_count[{i}] has no topic_metadata")))?;
            let name = tm.get("name").and_then(|v| v.as_str()).ok_or_else(|| bad(format!("topics_with_message_count[{i}].topic_metadata has no name")))?;
            let msg_type = tm.get("type").and_then(|v| v.as_str()).unwrap_or("").to_string();
            let count = t.get("message_count").and_then(|v| v.as_u64());
            topics.push(MetaTopic { name: name.to_string(), msg_type, count });
        }
    }
    Ok(BagInfo { storage, files, topics })
}

/// A relative_file_paths entry in `dir`; old rosbag2 versions wrote `<bagname>/<file>`.
pub(super) fn resolve_file(dir: &Path, mpath: &Path, rel: &str) -> Result<PathBuf, BagError> {
    let direct = dir.join(rel);
    if direct.is_file() {
        return Ok(direct);
    }
    if let Some(name) = Path::new(rel).file_name() {
        let flat = dir.join(name);
        if flat.is_file() {
            return Ok(flat);
        }
    }
    Err(BagError::Metadata { path: mpath.to_path_buf(), reason: format!("relative_file_paths lists {rel}, but {} does not exist", direct.display()) })
}

/// A YAML scalar: plain when unambiguous, else double-quoted (JSON escaping is valid YAML).
pub(super) fn scalar(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars().all(|c| c.is_ascii_alphanumeric() || "_/.-".contains(c))
        && s.starts_with(|c: char| c.is_ascii_alphabetic() || c == '/' || c == '_')
        && !matches!(s.to_ascii_lowercase().as_str(), "true" | "false" | "yes" | "no" | "on" | "off" | "null" | "y" | "n" | ".nan" | ".inf");
    if plain { s.to_string() } else { serde_json::to_string(s).unwrap_or_else(|_| "\"\"".into()) }
}

/// QoS of a recorded topic.
pub(super) struct QosText {
    pub reliable: bool,
    pub transient_local: bool,
}

const INFINITE: (u64, u64) = (9223372036, 854775807);

/// One offered QoS profile as a YAML block mapping, each line prefixed by `indent` (the first
/// line after `first`, which carries the sequence dash).
fn qos_lines(q: &QosText, first: &str, indent: &str) -> String {
    let mut s = String::new();
    let t = |s: &mut String, key: &str, pre: &str| {
        let _ = writeln!(s, "{pre}{key}:\n{indent}  sec: {}\n{indent}  nsec: {}", INFINITE.0, INFINITE.1);
    };
    // Offered QoS as the recorder sees it over discovery: history is not part of it.
    let _ = writeln!(s, "{first}history: unknown");
    let _ = writeln!(s, "{indent}depth: 0");
    let _ = writeln!(s, "{indent}reliability: {}", if q.reliable { "reliable" } else { "best_effort" });
    let _ = writeln!(s, "{indent}durability: {}", if q.transient_local { "transient_local" } else { "volatile" });
    t(&mut s, "deadline", indent);
    t(&mut s, "lifespan", indent);
    let _ = writeln!(s, "{indent}liveliness: automatic");
    t(&mut s, "liveliness_lease_duration", indent);
    let _ = writeln!(s, "{indent}avoid_ros_namespace_conventions: false");
    s
}

/// The MCAP channel metadata value `offered_qos_profiles` (YAML::Dump of the profile list).
pub(super) fn qos_channel_string(q: &QosText) -> String {
    qos_lines(q, "- ", "  ").trim_end().to_string()
}

pub(super) struct WrittenTopic<'a> {
    pub name: &'a str,
    pub msg_type: &'a str,
    pub qos: QosText,
    pub type_hash: &'a str,
    pub count: u64,
}

pub(super) struct Written<'a> {
    pub file: &'a str,
    pub start: u64,
    pub duration: u64,
    pub count: u64,
    pub topics: Vec<WrittenTopic<'a>>,
}

/// The body of rosbag2_bagfile_information (version 9), each line prefixed by `ind`.
pub(super) fn bag_info(w: &Written, ind: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{ind}version: 9");
    let _ = writeln!(s, "{ind}storage_identifier: mcap");
    let _ = writeln!(s, "{ind}duration:\n{ind}  nanoseconds: {}", w.duration);
    let _ = writeln!(s, "{ind}starting_time:\n{ind}  nanoseconds_since_epoch: {}", w.start);
    let _ = writeln!(s, "{ind}message_count: {}", w.count);
    if w.topics.is_empty() {
        let _ = writeln!(s, "{ind}topics_with_message_count: []");
    } else {
        let _ = writeln!(s, "{ind}topics_with_message_count:");
        for t in &w.topics {
            let _ = writeln!(s, "{ind}  - topic_metadata:");
            let i = format!("{ind}      ");
            let _ = writeln!(s, "{i}name: {}", scalar(t.name));
            let _ = writeln!(s, "{i}type: {}", scalar(t.msg_type));
            let _ = writeln!(s, "{i}serialization_format: cdr");
            let _ = writeln!(s, "{i}offered_qos_profiles:");
            s.push_str(&qos_lines(&t.qos, &format!("{i}  - "), &format!("{i}    ")));
            let _ = writeln!(s, "{i}type_description_hash: {}", if t.type_hash.is_empty() { "\"\"".to_string() } else { scalar(t.type_hash) });
            let _ = writeln!(s, "{ind}    message_count: {}", t.count);
        }
    }
    let _ = writeln!(s, "{ind}compression_format: \"\"");
    let _ = writeln!(s, "{ind}compression_mode: \"\"");
    let _ = writeln!(s, "{ind}relative_file_paths:\n{ind}  - {}", scalar(w.file));
    let _ = writeln!(s, "{ind}files:");
    let _ = writeln!(s, "{ind}  - path: {}", scalar(w.file));
    let _ = writeln!(s, "{ind}    starting_time:\n{ind}      nanoseconds_since_epoch: {}", w.start);
    let _ = writeln!(s, "{ind}    duration:\n{ind}      nanoseconds: {}", w.duration);
    let _ = writeln!(s, "{ind}    message_count: {}", w.count);
    let _ = writeln!(s, "{ind}custom_data: ~");
    let _ = writeln!(s, "{ind}ros_distro: jazzy");
    s
}

/// metadata.yaml as rosbag2 writes it.
pub(super) fn metadata_yaml(w: &Written) -> String {
    format!("rosbag2_bagfile_information:\n{}", bag_info(w, "  "))
}
