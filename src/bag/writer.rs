//! Writing a rosbag2 bag directory with MCAP storage, as rosbag2 (Jazzy) does: profile `ros2`,
//! uncompressed chunks, `ros2msg` schemas, channels with message encoding `cdr` and metadata
//! `offered_qos_profiles` + `topic_type_hash`, a `rosbag2` metadata record holding the
//! serialized bag information, and `metadata.yaml` (version 9).

use super::metadata::{self, QosText, Written, WrittenTopic};
use super::{BagError, io_err, schemas};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Offered QoS recorded for a topic. The default (reliable, volatile) is what most publishers
/// offer; latched topics (`/tf_static`, `/robot_description`) are transient-local.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    pub reliable: bool,
    pub transient_local: bool,
}

impl Default for Qos {
    fn default() -> Self {
        Qos { reliable: true, transient_local: false }
    }
}

impl Qos {
    /// Reliable + transient local, as robot_state_publisher and static TF broadcasters offer.
    pub fn latched() -> Qos {
        Qos { reliable: true, transient_local: true }
    }
}

struct Topic {
    name: String,
    msg_type: String,
    qos: Qos,
    type_hash: String,
    count: u64,
}

/// Writes `<dir>/<dirname>_0.mcap` and `<dir>/metadata.yaml`; call [`BagWriter::finish`] to
/// complete both (dropping the writer closes the MCAP file but writes no metadata.yaml).
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap_path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<String, u16>,
    /// channel id -> topic
    topics: BTreeMap<u16, Topic>,
    start: u64,
    end: u64,
    count: u64,
}

impl BagWriter {
    /// Creates the bag directory (refusing an existing non-empty one) and its MCAP file.
    pub fn create(dir: &Path) -> Result<BagWriter, BagError> {
        match std::fs::read_dir(dir) {
            Ok(mut entries) => {
                if entries.next().is_some() {
                    return Err(BagError::Write { path: dir.to_path_buf(), reason: "exists and is not empty; not overwriting a bag".into() });
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
            }
            Err(e) => return Err(io_err(dir, e)),
        }
        let name = match dir.file_name() {
            Some(n) => n.to_string_lossy().into_owned(),
            None => std::fs::canonicalize(dir).ok().and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).unwrap_or_else(|| "rosbag2".into()),
        };
        let file_name = format!("{name}_0.mcap");
        let mcap_path = dir.join(&file_name);
        let file = File::create_new(&mcap_path).map_err(|e| io_err(&mcap_path, e))?;
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("geoflat ", env!("CARGO_PKG_VERSION"), " (rosbag2 mcap storage)"))
            .compression(None)
            .chunk_size(Some(768 * 1024));
        let mcap = opts.create(BufWriter::new(file)).map_err(|source| BagError::Mcap { path: mcap_path.clone(), source })?;
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            file_name,
            mcap_path,
            mcap,
            schemas: HashMap::new(),
            topics: BTreeMap::new(),
            start: u64::MAX,
            end: 0,
            count: 0,
        })
    }

    /// Adds a topic with the default QoS; `schema` is the ros2msg text (see [`schemas`]).
    /// Returns the channel id for [`BagWriter::write`].
    pub fn add_topic(&mut self, name: &str, msg_type: &str, schema: &str) -> Result<u16, BagError> {
        self.add_topic_with_qos(name, msg_type, schema, Qos::default())
    }

    pub fn add_topic_with_qos(&mut self, name: &str, msg_type: &str, schema: &str, qos: Qos) -> Result<u16, BagError> {
        let werr = |reason: String| BagError::Write { path: self.mcap_path.clone(), reason };
        if name.is_empty() || msg_type.is_empty() {
            return Err(werr("a topic needs a name and a type".into()));
        }
        if self.topics.values().any(|t| t.name == name) {
            return Err(werr(format!("topic {name} was already added")));
        }
        let path = self.mcap_path.clone();
        let merr = |source| BagError::Mcap { path: path.clone(), source };
        let schema_id = match self.schemas.get(msg_type) {
            Some(&id) => id,
            None => {
                let encoding = if schema.starts_with(concat!("================================================================================", "\nIDL: ")) {
                    "ros2idl"
                } else {
                    "ros2msg"
                };
                let id = self.mcap.add_schema(msg_type, encoding, schema.as_bytes()).map_err(merr)?;
                self.schemas.insert(msg_type.to_string(), id);
                id
            }
        };
        let type_hash = schemas::type_hash(msg_type).unwrap_or("").to_string();
        let mut meta = BTreeMap::new();
        meta.insert(
            "offered_qos_profiles".to_string(),
            metadata::qos_channel_string(&QosText { reliable: qos.reliable, transient_local: qos.transient_local }),
        );
        meta.insert("topic_type_hash".to_string(), type_hash.clone());
        let id = self.mcap.add_channel(schema_id, name, "cdr", &meta).map_err(merr)?;
        self.topics.insert(id, Topic { name: name.into(), msg_type: msg_type.into(), qos, type_hash, count: 0 });
        Ok(id)
    }

    /// Writes one serialized message (CDR with its encapsulation header, see [`super::encode`])
    /// received at `log_time` (ns since the epoch).
    pub fn write(&mut self, channel: u16, log_time: u64, data: &[u8]) -> Result<(), BagError> {
        let Some(topic) = self.topics.get_mut(&channel) else {
            return Err(BagError::Write { path: self.mcap_path.clone(), reason: format!("unknown channel id {channel}") });
        };
        if data.len() < 4 || data[0] != 0 {
            return Err(BagError::Write {
                path: self.mcap_path.clone(),
                reason: format!("message on {} is not CDR with an encapsulation header (use bag::encode)", topic.name),
            });
        }
        let header = mcap::records::MessageHeader { channel_id: channel, sequence: 0, log_time, publish_time: log_time };
        self.mcap.write_to_known_channel(&header, data).map_err(|source| BagError::Mcap { path: self.mcap_path.clone(), source })?;
        topic.count += 1;
        self.count += 1;
        self.start = self.start.min(log_time);
        self.end = self.end.max(log_time);
        Ok(())
    }

    /// [`super::encode`]s `msg` and writes it.
    pub fn write_msg<T: serde::Serialize>(&mut self, channel: u16, log_time: u64, msg: &T) -> Result<(), BagError> {
        let data = super::encode(msg)?;
        self.write(channel, log_time, &data)
    }

    /// Completes the MCAP file (summary, rosbag2 metadata record) and writes metadata.yaml.
    pub fn finish(mut self) -> Result<(), BagError> {
        let (start, duration) = if self.count == 0 { (i64::MAX as u64, 0) } else { (self.start, self.end - self.start) };
        let written = Written {
            file: &self.file_name,
            start,
            duration,
            count: self.count,
            topics: self
                .topics
                .values()
                .map(|t| WrittenTopic {
                    name: &t.name,
                    msg_type: &t.msg_type,
                    qos: QosText { reliable: t.qos.reliable, transient_local: t.qos.transient_local },
                    type_hash: &t.type_hash,
                    count: t.count,
                })
                .collect(),
        };
        let yaml = metadata::metadata_yaml(&written);
        let serialized = metadata::bag_info(&written, "");
        let merr = |source| BagError::Mcap { path: self.mcap_path.clone(), source };
        let mut record = BTreeMap::new();
        record.insert("serialized_metadata".to_string(), serialized);
        self.mcap.write_metadata(&mcap::records::Metadata { name: "rosbag2".into(), metadata: record }).map_err(merr)?;
        self.mcap.finish().map_err(merr)?;
        let file = self.mcap.into_inner().into_inner().map_err(|e| io_err(&self.mcap_path, e.into_error()))?;
        file.sync_all().map_err(|e| io_err(&self.mcap_path, e))?;
        let mpath = self.dir.join("metadata.yaml");
        let tmp = self.dir.join("metadata.yaml.tmp");
        (|| {
            let mut f = File::create(&tmp)?;
            f.write_all(yaml.as_bytes())?;
            f.sync_all()?;
            std::fs::rename(&tmp, &mpath)
        })()
        .map_err(|e| io_err(&mpath, e))?;
        Ok(())
    }
}
