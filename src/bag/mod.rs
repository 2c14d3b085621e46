//! rosbag2 bags without a ROS install: [`BagReader`] reads MCAP (`.mcap`) and sqlite3 (`.db3`)
//! storage, as a bag directory with its `metadata.yaml` or as one storage file; [`BagWriter`]
//! writes an MCAP bag directory as rosbag2 (Jazzy) does; [`decode`] and [`encode`] turn CDR payloads
//! into the serde message structs of [`crate::ros::msgs`] and back.
//!
//! Reading never panics on bad bytes: what cannot be read is skipped and reported as a warning
//! (a truncated MCAP yields every complete message before the damage).

mod mcap_read;
mod metadata;
pub mod schemas;
mod sqlite;
mod writer;

pub use writer::{BagWriter, Qos};

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// One serialized message of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BagMessage {
    pub topic: String,
    /// Receive (log) time, ns since the epoch.
    pub log_time: u64,
    /// Serialized CDR, including the 4-byte encapsulation header.
    pub data: Vec<u8>,
}

/// A topic of a bag.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    /// e.g. `sensor_msgs/msg/JointState`.
    pub msg_type: String,
    /// Number of messages the storage holds for it.
    pub count: u64,
}

/// The rosbag2 storage plugin of a bag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Storage {
    Mcap,
    Sqlite3,
}

impl Storage {
    /// The rosbag2 `storage_identifier`.
    pub fn identifier(self) -> &'static str {
        match self {
            Storage::Mcap => "mcap",
            Storage::Sqlite3 => "sqlite3",
        }
    }
}

/// Errors of bag I/O and CDR (de)serialization; each names the file (or the message type).
#[derive(thiserror::Error, Debug)]
pub enum BagError {
    #[error("{}: no such file or directory", .path.display())]
    NotFound { path: PathBuf },
    #[error("{}: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: bad metadata.yaml: {reason}", .path.display())]
    Metadata { path: PathBuf, reason: String },
    /// Not a bag, or not the storage format it claims to be.
    #[error("{}: {reason}", .path.display())]
    Format { path: PathBuf, reason: String },
    #[error("{}: unsupported: {reason}", .path.display())]
    Unsupported { path: PathBuf, reason: String },
    #[error("{}: sqlite3: {source}", .path.display())]
    Sqlite {
        path: PathBuf,
        #[source]
        source: rusqlite::Error,
    },
    #[error("{}: MCAP: {source}", .path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("cannot decode {msg_type}: {reason}")]
    Decode { msg_type: String, reason: String },
    #[error("cannot encode {msg_type}: {reason}")]
    Encode { msg_type: String, reason: String },
    /// Misuse of [`BagWriter`] (existing directory, unknown channel, duplicate topic, ...).
    #[error("{}: {reason}", .path.display())]
    Write { path: PathBuf, reason: String },
}

pub(crate) fn io_err(path: &Path, source: std::io::Error) -> BagError {
    if source.kind() == std::io::ErrorKind::NotFound {
        BagError::NotFound { path: path.to_path_buf() }
    } else {
        BagError::Io { path: path.to_path_buf(), source }
    }
}

const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// A rosbag2 bag opened for reading.
#[derive(Debug)]
pub struct BagReader {
    path: PathBuf,
    storage: Storage,
    files: Vec<PathBuf>,
    topics: Vec<TopicInfo>,
    /// Problems found when opening (metadata.yaml disagreeing with the storage, ...), reported by
    /// every [`BagReader::read`].
    notes: Vec<String>,
}

impl BagReader {
    /// A rosbag2 bag: the directory (metadata.yaml: storage_identifier, relative_file_paths,
    /// topics) or one .mcap / .db3 file directly (storage from the magic bytes, else the
    /// extension; works without metadata.yaml).
    pub fn open(path: &Path) -> Result<BagReader, BagError> {
        let meta = std::fs::metadata(path).map_err(|e| io_err(path, e))?;
        if meta.is_dir() { Self::open_dir(path) } else { Self::open_file(path) }
    }

    fn open_file(path: &Path) -> Result<BagReader, BagError> {
        let storage = sniff(path)?;
        let mut notes = Vec::new();
        let topics = storage_topics(storage, &[path.to_path_buf()], &mut notes)?;
        Ok(BagReader { path: path.to_path_buf(), storage, files: vec![path.to_path_buf()], topics, notes })
    }

    fn open_dir(dir: &Path) -> Result<BagReader, BagError> {
        let mpath = dir.join("metadata.yaml");
        let mut notes = Vec::new();
        if !mpath.exists() {
            // Without metadata.yaml (a recording that was killed, a hand-copied bag): read the
            // storage files that are there.
            let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
                .map_err(|e| io_err(dir, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3")))
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(BagError::Format { path: dir.to_path_buf(), reason: "not a rosbag2 bag: no metadata.yaml and no .mcap or .db3 file".into() });
            }
            let storage = sniff(&files[0])?;
            for f in &files[1..] {
                if sniff(f)? != storage {
                    return Err(BagError::Format { path: dir.to_path_buf(), reason: "no metadata.yaml, and the directory mixes .mcap and .db3 files".into() });
                }
            }
            notes.push(format!("{}: no metadata.yaml; read the {} storage file(s) found", dir.display(), files.len()));
            let topics = storage_topics(storage, &files, &mut notes)?;
            return Ok(BagReader { path: dir.to_path_buf(), storage, files, topics, notes });
        }
        let info = metadata::parse(&mpath)?;
        let mut files = Vec::new();
        for rel in &info.files {
            files.push(metadata::resolve_file(dir, &mpath, rel)?);
        }
        for f in &files {
            let found = sniff(f)?;
            if found != info.storage {
                return Err(BagError::Format {
                    path: f.clone(),
                    reason: format!("metadata.yaml says storage_identifier {}, but this is a {} file", info.storage.identifier(), found.identifier()),
                });
            }
        }
        let mut topics = storage_topics(info.storage, &files, &mut notes)?;
        // Reconcile with metadata.yaml: it names types the storage may lack (schemaless MCAP
        // channels) and topics without messages.
        for mt in &info.topics {
            match topics.iter_mut().find(|t| t.name == mt.name) {
                Some(t) => {
                    if t.msg_type.is_empty() {
                        t.msg_type = mt.msg_type.clone();
                    } else if !mt.msg_type.is_empty() && t.msg_type != mt.msg_type {
                        notes.push(format!(
                            "{}: topic {} has type {} in metadata.yaml but {} in the storage",
                            mpath.display(),
                            mt.name,
                            mt.msg_type,
                            t.msg_type
                        ));
                    }
                    if let Some(c) = mt.count
                        && c != t.count
                    {
                        notes.push(format!("{}: metadata.yaml says topic {} has {} messages, the storage holds {}", mpath.display(), mt.name, c, t.count));
                    }
                }
                None => {
                    if mt.count.unwrap_or(0) > 0 {
                        notes.push(format!(
                            "{}: metadata.yaml lists topic {} with {} messages, the storage has none",
                            mpath.display(),
                            mt.name,
                            mt.count.unwrap_or(0)
                        ));
                    }
                    topics.push(TopicInfo { name: mt.name.clone(), msg_type: mt.msg_type.clone(), count: 0 });
                }
            }
        }
        Ok(BagReader { path: dir.to_path_buf(), storage: info.storage, files, topics, notes })
    }

    /// The bag directory or storage file that was opened.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The storage files, in the order they are read.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    pub fn storage(&self) -> Storage {
        self.storage
    }

    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// Every readable message of the given topics (all if empty), in log-time order (stable: ties
    /// keep storage order), plus warnings for what could not be read. Never panics.
    pub fn read(&self, topics: &[&str]) -> (Vec<BagMessage>, Vec<String>) {
        let mut warnings = self.notes.clone();
        let want: Option<HashSet<&str>> = if topics.is_empty() { None } else { Some(topics.iter().copied().collect()) };
        if let Some(w) = &want {
            let known: HashSet<&str> = self.topics.iter().map(|t| t.name.as_str()).collect();
            let mut missing: Vec<&&str> = w.iter().filter(|t| !known.contains(**t)).collect();
            missing.sort();
            for m in missing {
                let names: Vec<&str> = self.topics.iter().map(|t| t.name.as_str()).collect();
                warnings.push(format!("{}: topic {} is not in the bag (topics: {})", self.path.display(), m, names.join(", ")));
            }
        }
        let mut out = Vec::new();
        for f in &self.files {
            match self.storage {
                Storage::Mcap => mcap_read::read_file(f, want.as_ref(), &mut out, &mut warnings),
                Storage::Sqlite3 => sqlite::read_file(f, want.as_ref(), &mut out, &mut warnings),
            }
        }
        if !out.is_sorted_by_key(|m| m.log_time) {
            out.sort_by_key(|m| m.log_time);
        }
        (out, warnings)
    }
}

/// Storage of one file from its first bytes (or, for an empty or unreadable head, its
/// extension); an error names the file when it is neither.
fn sniff(path: &Path) -> Result<Storage, BagError> {
    use std::io::Read;
    let mut head = [0u8; 16];
    let mut f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(io_err(path, e)),
        }
    }
    let head = &head[..n];
    if head.starts_with(MCAP_MAGIC) {
        return Ok(Storage::Mcap);
    }
    if head == SQLITE_MAGIC {
        return Ok(Storage::Sqlite3);
    }
    if head.starts_with(&[0x28, 0xb5, 0x2f, 0xfd]) {
        return Err(BagError::Unsupported {
            path: path.to_path_buf(),
            reason: "a zstd-compressed file (rosbag2 file compression); decompress it first (zstd -d)".into(),
        });
    }
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    let what = match ext {
        "mcap" => "not an MCAP file (bad magic bytes)",
        "db3" => "not a sqlite3 database (bad magic bytes)",
        _ => "not a rosbag2 storage file (neither MCAP nor sqlite3 magic bytes)",
    };
    let reason = if n == 0 { format!("{what}: the file is empty") } else { format!("{what}: starts with {}", hex(head)) };
    Err(BagError::Format { path: path.to_path_buf(), reason })
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect::<Vec<_>>().join(" ")
}

/// Topics of the storage files, merged by name in order of first appearance.
fn storage_topics(storage: Storage, files: &[PathBuf], notes: &mut Vec<String>) -> Result<Vec<TopicInfo>, BagError> {
    let mut topics: Vec<TopicInfo> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    for f in files {
        let found = match storage {
            Storage::Mcap => mcap_read::topics(f, notes)?,
            Storage::Sqlite3 => sqlite::topics(f, notes)?,
        };
        for t in found {
            match index.get(&t.name) {
                Some(&i) => {
                    let have = &mut topics[i];
                    if have.msg_type.is_empty() {
                        have.msg_type = t.msg_type.clone();
                    } else if !t.msg_type.is_empty() && have.msg_type != t.msg_type {
                        notes.push(format!(
                            "{}: topic {} has type {} here but {} before; kept {}",
                            f.display(),
                            t.name,
                            t.msg_type,
                            have.msg_type,
                            have.msg_type
                        ));
                    }
                    have.count += t.count;
                }
                None => {
                    index.insert(t.name.clone(), topics.len());
                    topics.push(t);
                }
            }
        }
    }
    Ok(topics)
}

/// Last path segment of a Rust type name, for messages (`geoflat::ros::msgs::JointState` ->
/// `JointState`).
fn short_type_name<T>() -> String {
    let full = std::any::type_name::<T>();
    let base = full.split('<').next().unwrap_or(full);
    base.rsplit("::").next().unwrap_or(base).to_string()
}

/// CDR payload (after the 4-byte encapsulation header: 00 01 = CDR_LE, 00 00 = CDR_BE) to a
/// message. Up to 3 zero bytes of trailing alignment padding are accepted; more left over, or too
/// few bytes, is a schema mismatch.
pub fn decode<T: serde::de::DeserializeOwned>(data: &[u8]) -> Result<T, BagError> {
    use rustdds::serialization::{Error as CdrError, RepresentationIdentifier as Rep, deserialize_from_cdr_with_rep_id};
    let err = |reason: String| BagError::Decode { msg_type: short_type_name::<T>(), reason };
    if data.len() < 4 {
        return Err(err(format!("{} bytes is too short for the 4-byte CDR encapsulation header", data.len())));
    }
    let rep = match (data[0], data[1]) {
        (0, 1) => Rep::CDR_LE,
        (0, 0) => Rep::CDR_BE,
        (a, b) => {
            return Err(err(format!("unsupported encapsulation {a:02x} {b:02x} (only CDR_LE 00 01 and CDR_BE 00 00 are supported)")));
        }
    };
    let payload = &data[4..];
    match deserialize_from_cdr_with_rep_id::<T>(payload, rep) {
        Ok((v, used)) => {
            let left = &payload[used.min(payload.len())..];
            if left.is_empty() || (left.len() < 4 && left.iter().all(|&b| b == 0)) {
                Ok(v)
            } else {
                Err(err(format!("schema mismatch: {} bytes left over after the message ({} of {} payload bytes used)", left.len(), used, payload.len())))
            }
        }
        Err(CdrError::Eof) => Err(err(format!("schema mismatch: data too short ({} payload bytes)", payload.len()))),
        Err(e) => Err(err(format!("schema mismatch: {e}"))),
    }
}

/// Message to CDR_LE with the encapsulation header (00 01 00 00).
pub fn encode<T: serde::Serialize>(msg: &T) -> Result<Vec<u8>, BagError> {
    use rustdds::serialization::{RepresentationIdentifier as Rep, to_writer_with_rep_id};
    let mut out = Vec::with_capacity(64 + std::mem::size_of_val(msg) * 2);
    out.extend_from_slice(&[0, 1, 0, 0]);
    to_writer_with_rep_id(&mut out, msg, Rep::CDR_LE).map_err(|e| BagError::Encode { msg_type: short_type_name::<T>(), reason: e.to_string() })?;
    Ok(out)
}
