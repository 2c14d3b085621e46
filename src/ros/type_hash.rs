//! REP-2011 type hashes (`RIHS01_<64 hex>`) of the interfaces the node's endpoints carry, computed
//! from their definitions as rosidl computes them (rosidl_generator_type_description), so that ROS 2
//! tools see the same hash for the node's endpoints as for their own endpoints of the same types.
//!
//! The computation, as rosidl does it:
//! - every `.msg` (and the request and response parts of a `.srv`) becomes an *individual type
//!   description*: its type name (`pkg/msg/Name`) and its fields in order, each a name and a field
//!   type: a type id (type_description_interfaces/msg/FieldType: primitive kind plus 48 for a fixed
//!   array, 96 for a bounded and 144 for an unbounded sequence), a capacity (array size or sequence
//!   bound), a string capacity (`string<=N`) and the nested type's name. Constants are not fields;
//!   a message without fields gets rosidl's `uint8 structure_needs_at_least_one_member`.
//! - a service `pkg/srv/S` is the type with fields `request_message`, `response_message`,
//!   `event_message` (`S_Request`, `S_Response`, `S_Event`); `S_Event` has `info`
//!   (service_msgs/msg/ServiceEventInfo) and `request`, `response` as sequences of at most one.
//! - the hash of a type is SHA-256 over the JSON of its full description: `{"type_description": <the
//!   type>, "referenced_type_descriptions": [<every type it refers to, directly or not, sorted by
//!   name>]}`, keys in that order, fields `name`, `type` (`type_id`, `capacity`, `string_capacity`,
//!   `nested_type_name`) and no default values, separators `", "` and `": "` (Python's `json.dumps`
//!   with `separators=(', ', ': ')`).
//!
//! The definitions are embedded: geoflat_msgs from `msg/` of this repository, the standard ROS 2
//! types the node uses as their field lines (upstream's `.msg`/`.srv` files without comments,
//! constants and default values, none of which enters a hash), so the binary needs no ROS
//! installation. `tests/type_hash.rs` checks the parser and the hashes against rosidl's own output
//! (the `.json` files a ROS 2 installation ships); the unit tests below pin the announced hashes.
//!
//! rmw (rmw_dds_common) announces a hash in the USER_DATA QoS of every DDS endpoint as
//! `typehash=RIHS01_<hex>;`: for a topic the message type's; for a service the request type's on
//! the request topic and the response type's on the reply topic ([`user_data`]).

use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::sync::OnceLock;

/// type_description_interfaces/msg/FieldType ids of the primitive (value) types.
mod type_id {
    pub const NESTED_TYPE: u8 = 1;
    pub const INT8: u8 = 2;
    pub const UINT8: u8 = 3;
    pub const INT16: u8 = 4;
    pub const UINT16: u8 = 5;
    pub const INT32: u8 = 6;
    pub const UINT32: u8 = 7;
    pub const INT64: u8 = 8;
    pub const UINT64: u8 = 9;
    pub const FLOAT: u8 = 10;
    pub const DOUBLE: u8 = 11;
    pub const BOOLEAN: u8 = 15;
    pub const BYTE: u8 = 16;
    pub const STRING: u8 = 17;
    pub const WSTRING: u8 = 18;
    pub const BOUNDED_STRING: u8 = 21;
    pub const BOUNDED_WSTRING: u8 = 22;
    /// Added to the value type's id for a fixed-size array, a bounded and an unbounded sequence.
    pub const ARRAY: u8 = 48;
    pub const BOUNDED_SEQUENCE: u8 = 96;
    pub const UNBOUNDED_SEQUENCE: u8 = 144;
}

/// The type of one field (type_description_interfaces/msg/FieldType without its default value).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldType {
    pub type_id: u8,
    /// Size of a fixed array, bound of a bounded sequence, else 0.
    pub capacity: u64,
    /// Bound of a bounded (w)string or of the elements of a sequence of them, else 0.
    pub string_capacity: u64,
    /// `pkg/msg/Name` of a nested type (or of the elements of an array of them), else empty.
    pub nested_type_name: String,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Field {
    pub name: String,
    pub field_type: FieldType,
}

/// One type and its fields (type_description_interfaces/msg/IndividualTypeDescription).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IndividualType {
    pub type_name: String,
    pub fields: Vec<Field>,
}

/// Why a definition cannot be read or a type cannot be described.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum TypeHashError {
    #[error("{type_name}: line {line}: {reason}")]
    Parse { type_name: String, line: usize, reason: String },
    #[error("'{0}' is not a type name of the form pkg/msg/Name or pkg/srv/Name")]
    BadTypeName(String),
    #[error("type {0} is not known")]
    Unknown(String),
    #[error("{0} is defined twice")]
    Duplicate(String),
}

/// A set of individual type descriptions, from which full descriptions and hashes are made.
#[derive(Clone, Debug, Default)]
pub struct Registry {
    types: BTreeMap<String, IndividualType>,
}

/// `pkg` and `Name` of `pkg/msg/Name` or `pkg/srv/Name`, checked to be ROS 2 names (which also
/// keeps every name in the JSON free of characters that would need escaping).
fn split_type_name(type_name: &str) -> Result<(&str, &str, &str), TypeHashError> {
    let bad = || TypeHashError::BadTypeName(type_name.to_string());
    let mut parts = type_name.split('/');
    let (Some(pkg), Some(kind), Some(name), None) = (parts.next(), parts.next(), parts.next(), parts.next()) else { return Err(bad()) };
    if !is_package_name(pkg) || !is_message_name(name) || !matches!(kind, "msg" | "srv") {
        return Err(bad());
    }
    Ok((pkg, kind, name))
}

/// rosidl's package (and field) names: `[a-z][a-z0-9_]*`, no `__`, no trailing `_`.
fn is_package_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_lowercase())
        && s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !s.contains("__")
        && !s.ends_with('_')
}

/// rosidl's message names: `[A-Z][A-Za-z0-9]*`.
fn is_message_name(s: &str) -> bool {
    s.starts_with(|c: char| c.is_ascii_uppercase()) && s.chars().all(|c| c.is_ascii_alphanumeric())
}

/// The value type of a field's type string (without its array part): type id, string capacity,
/// nested type name. `pkg`: the package of the message, for nested types named without one.
fn value_type(s: &str, pkg: &str) -> Result<(u8, u64, String), String> {
    use type_id::*;
    let primitive = match s {
        "bool" => Some(BOOLEAN),
        "byte" => Some(BYTE),
        // `char` is uint8 in ROS 2 interfaces (rosidl_adapter maps it so)
        "char" | "uint8" => Some(UINT8),
        "int8" => Some(INT8),
        "int16" => Some(INT16),
        "uint16" => Some(UINT16),
        "int32" => Some(INT32),
        "uint32" => Some(UINT32),
        "int64" => Some(INT64),
        "uint64" => Some(UINT64),
        "float32" => Some(FLOAT),
        "float64" => Some(DOUBLE),
        "string" => Some(STRING),
        "wstring" => Some(WSTRING),
        _ => None,
    };
    if let Some(id) = primitive {
        return Ok((id, 0, String::new()));
    }
    for (prefix, id) in [("string<=", BOUNDED_STRING), ("wstring<=", BOUNDED_WSTRING)] {
        if let Some(bound) = s.strip_prefix(prefix) {
            let n: u64 = bound.parse().ok().filter(|n| *n > 0).ok_or_else(|| format!("bad string bound in '{s}'"))?;
            return Ok((id, n, String::new()));
        }
    }
    let (nested_pkg, name) = match s.split_once('/') {
        Some((p, n)) => (p, n),
        None => (pkg, s),
    };
    if !is_package_name(nested_pkg) || !is_message_name(name) {
        return Err(format!("unknown type '{s}'"));
    }
    Ok((NESTED_TYPE, 0, format!("{nested_pkg}/msg/{name}")))
}

/// The field type of a `.msg` type string such as `float64`, `string<=256`, `Pose[]`,
/// `geometry_msgs/Twist[<=3]`, `float64[36]`.
fn field_type(s: &str, pkg: &str) -> Result<FieldType, String> {
    let (base, array) = match s.find('[') {
        None => (s, None),
        Some(i) => {
            let spec = s[i + 1..].strip_suffix(']').ok_or_else(|| format!("bad array type '{s}'"))?;
            (&s[..i], Some(spec))
        }
    };
    let (id, string_capacity, nested_type_name) = value_type(base, pkg)?;
    let (offset, capacity) = match array {
        None => (0, 0),
        Some("") => (type_id::UNBOUNDED_SEQUENCE, 0),
        Some(spec) => {
            let (offset, n) = match spec.strip_prefix("<=") {
                Some(n) => (type_id::BOUNDED_SEQUENCE, n),
                None => (type_id::ARRAY, spec),
            };
            (offset, n.parse::<u64>().ok().filter(|n| *n > 0).ok_or_else(|| format!("bad array size in '{s}'"))?)
        }
    };
    Ok(FieldType { type_id: id + offset, capacity, string_capacity, nested_type_name })
}

/// The fields of a `.msg` text, as rosidl_adapter reads it: a comment starts at `#`; a line whose
/// rest (after the type) holds `=` is a constant; else `type name [default]`.
fn parse_fields(type_name: &str, pkg: &str, text: &str, first_line: usize) -> Result<Vec<Field>, TypeHashError> {
    let mut fields: Vec<Field> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let err = |reason: String| TypeHashError::Parse { type_name: type_name.to_string(), line: first_line + i, reason };
        let line = line.replace('\t', " ");
        let line = line.split('#').next().unwrap_or_default().trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(' ').ok_or_else(|| err(format!("'{line}' is not a field or constant")))?;
        let rest = rest.trim_start();
        if rest.contains('=') {
            continue; // a constant: not part of the type description
        }
        let name = rest.split(' ').next().unwrap_or_default();
        if !is_package_name(name) {
            return Err(err(format!("bad field name '{name}'")));
        }
        if fields.iter().any(|f| f.name == name) {
            return Err(err(format!("field '{name}' twice")));
        }
        fields.push(Field { name: name.to_string(), field_type: field_type(ty, pkg).map_err(err)? });
    }
    if fields.is_empty() {
        fields.push(Field {
            name: "structure_needs_at_least_one_member".into(),
            field_type: FieldType { type_id: type_id::UINT8, capacity: 0, string_capacity: 0, nested_type_name: String::new() },
        });
    }
    Ok(fields)
}

fn nested(name: &str) -> FieldType {
    FieldType { type_id: type_id::NESTED_TYPE, capacity: 0, string_capacity: 0, nested_type_name: name.to_string() }
}

impl Registry {
    fn insert(&mut self, t: IndividualType) -> Result<(), TypeHashError> {
        if self.types.contains_key(&t.type_name) {
            return Err(TypeHashError::Duplicate(t.type_name));
        }
        self.types.insert(t.type_name.clone(), t);
        Ok(())
    }

    /// Adds the message `pkg/msg/Name` defined by the `.msg` text `text`.
    pub fn add_msg(&mut self, type_name: &str, text: &str) -> Result<(), TypeHashError> {
        let (pkg, kind, _) = split_type_name(type_name)?;
        if kind != "msg" {
            return Err(TypeHashError::BadTypeName(type_name.to_string()));
        }
        let fields = parse_fields(type_name, pkg, text, 1)?;
        self.insert(IndividualType { type_name: type_name.to_string(), fields })
    }

    /// Adds the service `pkg/srv/Name` defined by the `.srv` text `text` (request `---`
    /// response): the types `Name`, `Name_Request`, `Name_Response` and `Name_Event`.
    pub fn add_srv(&mut self, type_name: &str, text: &str) -> Result<(), TypeHashError> {
        let (pkg, kind, _) = split_type_name(type_name)?;
        if kind != "srv" {
            return Err(TypeHashError::BadTypeName(type_name.to_string()));
        }
        let lines: Vec<&str> = text.lines().collect();
        let seps: Vec<usize> = lines.iter().enumerate().filter(|(_, l)| l.trim_end() == "---").map(|(i, _)| i).collect();
        let [sep] = seps[..] else {
            return Err(TypeHashError::Parse { type_name: type_name.into(), line: 0, reason: format!("a service has one '---' line, found {}", seps.len()) });
        };
        let (request, response) = (format!("{type_name}_Request"), format!("{type_name}_Response"));
        let event = format!("{type_name}_Event");
        let req_fields = parse_fields(&request, pkg, &lines[..sep].join("\n"), 1)?;
        let resp_fields = parse_fields(&response, pkg, &lines[sep + 1..].join("\n"), sep + 2)?;
        let bounded1 = |name: &str| FieldType { type_id: type_id::NESTED_TYPE + type_id::BOUNDED_SEQUENCE, capacity: 1, ..nested(name) };
        let event_fields = vec![
            Field { name: "info".into(), field_type: nested("service_msgs/msg/ServiceEventInfo") },
            Field { name: "request".into(), field_type: bounded1(&request) },
            Field { name: "response".into(), field_type: bounded1(&response) },
        ];
        let service_fields = vec![
            Field { name: "request_message".into(), field_type: nested(&request) },
            Field { name: "response_message".into(), field_type: nested(&response) },
            Field { name: "event_message".into(), field_type: nested(&event) },
        ];
        self.insert(IndividualType { type_name: type_name.to_string(), fields: service_fields })?;
        self.insert(IndividualType { type_name: request, fields: req_fields })?;
        self.insert(IndividualType { type_name: response, fields: resp_fields })?;
        self.insert(IndividualType { type_name: event, fields: event_fields })
    }

    /// Every type name in the registry (messages, services and their parts), sorted.
    pub fn type_names(&self) -> impl Iterator<Item = &str> {
        self.types.keys().map(String::as_str)
    }

    pub fn get(&self, type_name: &str) -> Option<&IndividualType> {
        self.types.get(type_name)
    }

    /// The names of every type `type_name` refers to, directly or through others, sorted.
    pub fn references(&self, type_name: &str) -> Result<BTreeSet<String>, TypeHashError> {
        let top = self.types.get(type_name).ok_or_else(|| TypeHashError::Unknown(type_name.to_string()))?;
        let mut found = BTreeSet::new();
        let mut queue: Vec<&str> = top.fields.iter().map(|f| f.field_type.nested_type_name.as_str()).filter(|n| !n.is_empty()).collect();
        while let Some(name) = queue.pop() {
            if found.insert(name.to_string()) {
                let t = self.types.get(name).ok_or_else(|| TypeHashError::Unknown(format!("{name} (referred to by {type_name})")))?;
                queue.extend(t.fields.iter().map(|f| f.field_type.nested_type_name.as_str()).filter(|n| !n.is_empty()));
            }
        }
        Ok(found)
    }

    /// The JSON that is hashed: the full type description without default values, exactly as
    /// rosidl serializes it for the hash.
    pub fn hashable_json(&self, type_name: &str) -> Result<String, TypeHashError> {
        let refs = self.references(type_name)?;
        let mut out = String::from("{\"type_description\": ");
        write_individual(&mut out, &self.types[type_name]);
        out.push_str(", \"referenced_type_descriptions\": [");
        for (i, r) in refs.iter().enumerate() {
            if i > 0 {
                out.push_str(", ");
            }
            write_individual(&mut out, &self.types[r.as_str()]);
        }
        out.push_str("]}");
        Ok(out)
    }

    /// `RIHS01_<sha256 hex>` of `type_name`.
    pub fn rihs01(&self, type_name: &str) -> Result<String, TypeHashError> {
        let digest = Sha256::digest(self.hashable_json(type_name)?.as_bytes());
        let mut s = String::from("RIHS01_");
        for b in digest {
            let _ = write!(s, "{b:02x}");
        }
        Ok(s)
    }
}

/// One individual type description in rosidl's JSON form (names are identifiers: no escaping).
fn write_individual(out: &mut String, t: &IndividualType) {
    let _ = write!(out, "{{\"type_name\": \"{}\", \"fields\": [", t.type_name);
    for (i, f) in t.fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let ft = &f.field_type;
        let _ = write!(
            out,
            "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": \"{}\"}}}}",
            f.name, ft.type_id, ft.capacity, ft.string_capacity, ft.nested_type_name
        );
    }
    out.push_str("]}");
}

/// The standard ROS 2 interfaces the node's endpoints use, and those they refer to: upstream's
/// definitions (ROS 2 Kilted; unchanged since Iron for these types) as field lines.
const STANDARD: &[(&str, &str)] = &[
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec"),
    ("builtin_interfaces/msg/Duration", "int32 sec\nuint32 nanosec"),
    ("std_msgs/msg/String", "string data"),
    ("std_msgs/msg/Header", "builtin_interfaces/Time stamp\nstring frame_id"),
    ("geometry_msgs/msg/Point", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs/msg/Vector3", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs/msg/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w"),
    ("geometry_msgs/msg/Pose", "Point position\nQuaternion orientation"),
    ("geometry_msgs/msg/PoseStamped", "std_msgs/Header header\nPose pose"),
    ("geometry_msgs/msg/PoseWithCovariance", "Pose pose\nfloat64[36] covariance"),
    ("geometry_msgs/msg/Twist", "Vector3 linear\nVector3 angular"),
    ("geometry_msgs/msg/TwistWithCovariance", "Twist twist\nfloat64[36] covariance"),
    ("geometry_msgs/msg/Transform", "Vector3 translation\nQuaternion rotation"),
    ("geometry_msgs/msg/TransformStamped", "std_msgs/Header header\nstring child_frame_id\nTransform transform"),
    ("sensor_msgs/msg/JointState", "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort"),
    ("nav_msgs/msg/Odometry", "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist"),
    ("tf2_msgs/msg/TFMessage", "geometry_msgs/TransformStamped[] transforms"),
    ("trajectory_msgs/msg/JointTrajectory", "std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points"),
    (
        "trajectory_msgs/msg/JointTrajectoryPoint",
        "float64[] positions\nfloat64[] velocities\nfloat64[] accelerations\nfloat64[] effort\nbuiltin_interfaces/Duration time_from_start",
    ),
    ("trajectory_msgs/msg/MultiDOFJointTrajectory", "std_msgs/Header header\nstring[] joint_names\nMultiDOFJointTrajectoryPoint[] points"),
    (
        "trajectory_msgs/msg/MultiDOFJointTrajectoryPoint",
        "geometry_msgs/Transform[] transforms\ngeometry_msgs/Twist[] velocities\ngeometry_msgs/Twist[] accelerations\nbuiltin_interfaces/Duration time_from_start",
    ),
    ("service_msgs/msg/ServiceEventInfo", "uint8 event_type\nbuiltin_interfaces/Time stamp\nchar[16] client_gid\nint64 sequence_number"),
    (
        "rcl_interfaces/msg/ParameterEvent",
        "builtin_interfaces/Time stamp\nstring node\nParameter[] new_parameters\nParameter[] changed_parameters\nParameter[] deleted_parameters",
    ),
    ("rcl_interfaces/msg/Parameter", "string name\nParameterValue value"),
    (
        "rcl_interfaces/msg/ParameterValue",
        "uint8 type\nbool bool_value\nint64 integer_value\nfloat64 double_value\nstring string_value\nbyte[] byte_array_value\n\
         bool[] bool_array_value\nint64[] integer_array_value\nfloat64[] double_array_value\nstring[] string_array_value",
    ),
    (
        "rcl_interfaces/msg/ParameterDescriptor",
        "string name\nuint8 type\nstring description\nstring additional_constraints\nbool read_only\nbool dynamic_typing\n\
         FloatingPointRange[<=1] floating_point_range\nIntegerRange[<=1] integer_range",
    ),
    ("rcl_interfaces/msg/FloatingPointRange", "float64 from_value\nfloat64 to_value\nfloat64 step"),
    ("rcl_interfaces/msg/IntegerRange", "int64 from_value\nint64 to_value\nuint64 step"),
    ("rcl_interfaces/msg/ListParametersResult", "string[] names\nstring[] prefixes"),
    ("rcl_interfaces/msg/SetParametersResult", "bool successful\nstring reason"),
    ("rcl_interfaces/msg/Log", "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\nstring function\nuint32 line"),
    ("rcl_interfaces/srv/ListParameters", "string[] prefixes\nuint64 depth\n---\nListParametersResult result"),
    ("rcl_interfaces/srv/GetParameters", "string[] names\n---\nParameterValue[] values"),
    ("rcl_interfaces/srv/GetParameterTypes", "string[] names\n---\nuint8[] types"),
    ("rcl_interfaces/srv/DescribeParameters", "string[] names\n---\nParameterDescriptor[] descriptors"),
    ("rcl_interfaces/srv/SetParameters", "Parameter[] parameters\n---\nSetParametersResult[] results"),
    ("rcl_interfaces/srv/SetParametersAtomically", "Parameter[] parameters\n---\nSetParametersResult result"),
    ("rmw_dds_common/msg/Gid", "char[16] data"),
    ("rmw_dds_common/msg/NodeEntitiesInfo", "string<=256 node_namespace\nstring<=256 node_name\nGid[] reader_gid_seq\nGid[] writer_gid_seq"),
    ("rmw_dds_common/msg/ParticipantEntitiesInfo", "Gid gid\nNodeEntitiesInfo[] node_entities_info_seq"),
];

/// geoflat's own interfaces, from `msg/` of this repository.
const GEOFLAT: &[(&str, &str)] = &[
    ("geoflat_msgs/msg/FlatOutputMap", include_str!("../../msg/msg/FlatOutputMap.msg")),
    ("geoflat_msgs/msg/LiftPoint", include_str!("../../msg/msg/LiftPoint.msg")),
    ("geoflat_msgs/srv/ToFlatOutput", include_str!("../../msg/srv/ToFlatOutput.srv")),
    ("geoflat_msgs/srv/LiftTrajectory", include_str!("../../msg/srv/LiftTrajectory.srv")),
];

/// A registry of `definitions` (`pkg/msg/Name` or `pkg/srv/Name`, definition text).
pub fn registry_of(definitions: &[(&str, &str)]) -> Result<Registry, TypeHashError> {
    let mut r = Registry::default();
    for (name, text) in definitions {
        match split_type_name(name)?.1 {
            "srv" => r.add_srv(name, text)?,
            _ => r.add_msg(name, text)?,
        }
    }
    Ok(r)
}

/// Every interface the node uses: the standard ones and geoflat_msgs.
pub fn interfaces() -> &'static Registry {
    static REGISTRY: OnceLock<Registry> = OnceLock::new();
    REGISTRY.get_or_init(|| {
        let all: Vec<(&str, &str)> = STANDARD.iter().chain(GEOFLAT).copied().collect();
        // The embedded definitions are fixed: a unit test proves they parse and resolve.
        registry_of(&all).expect("the embedded interface definitions parse")
    })
}

/// The ROS type name (`pkg/msg/Name`, `pkg/srv/Name_Request`) of a DDS type name as rmw names
/// them (`pkg::msg::dds_::Name_`, `pkg::srv::dds_::Name_Request_`).
pub fn ros_type_name(dds_type: &str) -> Option<String> {
    let mut parts = dds_type.split("::");
    let (Some(pkg), Some(kind), Some("dds_"), Some(name), None) = (parts.next(), parts.next(), parts.next(), parts.next(), parts.next()) else {
        return None;
    };
    Some(format!("{pkg}/{kind}/{}", name.strip_suffix('_')?))
}

/// The RIHS01 hash of the DDS type `dds_type`, if it is one of [`interfaces`].
pub fn rihs01_of_dds_type(dds_type: &str) -> Option<String> {
    let name = ros_type_name(dds_type)?;
    interfaces().rihs01(&name).ok()
}

/// The USER_DATA an rmw gives an endpoint of DDS type `dds_type`: `typehash=RIHS01_<hex>;`
/// (rmw_dds_common's encoding); `None` for a type not in [`interfaces`].
pub fn user_data(dds_type: &str) -> Option<Vec<u8>> {
    rihs01_of_dds_type(dds_type).map(|h| format!("typehash={h};").into_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The hashes of every type the node's endpoints announce, as rosidl computed them: from the
    /// `.json` files of the ROS 2 Kilted wheels (`share/<pkg>/msg|srv/*.json`), of geoflat_msgs
    /// built by rosidl from `msg/` (tests/ros/build_rclpy_env.sh), and for tf2_msgs/TFMessage
    /// (no wheel) from rosidl_generator_type_description run over upstream's TFMessage.msg
    /// (tests/ros/rosidl_type_hash.py). tests/type_hash.rs recomputes them with rosidl when it is
    /// there; these literals keep the check where it is not.
    const ANNOUNCED: &[(&str, &str)] = &[
        ("std_msgs::msg::dds_::String_", "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"),
        ("geoflat_msgs::msg::dds_::FlatOutputMap_", "RIHS01_4f7f3dd174cbb9574862965c60e2f73fa9326b067b4be2978baf8d45a50cf734"),
        ("sensor_msgs::msg::dds_::JointState_", "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"),
        ("nav_msgs::msg::dds_::Odometry_", "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"),
        ("geometry_msgs::msg::dds_::PoseStamped_", "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"),
        ("rcl_interfaces::msg::dds_::ParameterEvent_", "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204"),
        ("rcl_interfaces::msg::dds_::Log_", "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac"),
        ("rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_", "RIHS01_91a0593bacdcc50ea9bdcf849a938b128412cc1ea821245c663bcd26f83c295e"),
        ("tf2_msgs::msg::dds_::TFMessage_", "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"),
        ("geoflat_msgs::srv::dds_::ToFlatOutput_Request_", "RIHS01_e2d9e7a5efd757b9670e648927ba33d0c1c66b9c5e3225a8cfc67571f4911a01"),
        ("geoflat_msgs::srv::dds_::ToFlatOutput_Response_", "RIHS01_97e0ca7db3d8dde4a3b33ee2c44f8ed4d9d4da6296323366e2673f6b1792ed75"),
        ("geoflat_msgs::srv::dds_::LiftTrajectory_Request_", "RIHS01_0634923668a2118a25d249b72b3d51d54d938dc6acc022e96ecc60405c5f6aff"),
        ("geoflat_msgs::srv::dds_::LiftTrajectory_Response_", "RIHS01_8e7e982fc9573a65e9ee63b31510965fc57af79f2a1898e5534c8a23eb371b46"),
        ("rcl_interfaces::srv::dds_::ListParameters_Request_", "RIHS01_a1b0b5d6b967a5b8ac5bc8563c3ea678f349e312a6a4967227c5a96bc5ce38df"),
        ("rcl_interfaces::srv::dds_::ListParameters_Response_", "RIHS01_31b937b82de3612426be79f231e386259f97e8dc843e3f2845288b4bfa296bdd"),
        ("rcl_interfaces::srv::dds_::GetParameters_Request_", "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6"),
        ("rcl_interfaces::srv::dds_::GetParameters_Response_", "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a"),
        ("rcl_interfaces::srv::dds_::GetParameterTypes_Request_", "RIHS01_87d7ec5ef545d4daa289d500025d31fb2437bc8b8365ca367161c4dac4be33fd"),
        ("rcl_interfaces::srv::dds_::GetParameterTypes_Response_", "RIHS01_ac1335dce67c478e669434f6ac2fbff34fcd529580f272d3006785ba8b54e47f"),
        ("rcl_interfaces::srv::dds_::DescribeParameters_Request_", "RIHS01_05dd1c2bc87dec2627105c8070d6f9725c781a4f2ab852975bf105462b82b644"),
        ("rcl_interfaces::srv::dds_::DescribeParameters_Response_", "RIHS01_ad6747319613c6131589e062e095b469a46cc764f7d0f12a001a49e6cd893995"),
        ("rcl_interfaces::srv::dds_::SetParameters_Request_", "RIHS01_130d46386b7e84ea9ecf60608a4d83cbe5e5cb7c6cc5b712b7a4e3a6c254e932"),
        ("rcl_interfaces::srv::dds_::SetParameters_Response_", "RIHS01_7a0e8140a0b8d98308fa81a5403a766e610af29a239caf54b7553227906fc266"),
        ("rcl_interfaces::srv::dds_::SetParametersAtomically_Request_", "RIHS01_db0bd950ed5ed867a0e90b225e44dea382d762c0762ff3e0ee842190042a59e5"),
        ("rcl_interfaces::srv::dds_::SetParametersAtomically_Response_", "RIHS01_31b1a38c5b0b9d893ee24da45f69638f4561c78461d82d52750f429b534502b8"),
    ];

    #[test]
    fn embedded_definitions_parse_and_resolve() {
        let r = interfaces();
        for name in r.type_names() {
            r.references(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        assert!(r.get("geoflat_msgs/srv/LiftTrajectory_Event").is_some());
    }

    #[test]
    fn announced_hashes_are_rosidls() {
        for (dds, want) in ANNOUNCED {
            assert_eq!(rihs01_of_dds_type(dds).as_deref(), Some(*want), "{dds}");
        }
    }

    #[test]
    fn json_is_rosidls_form() {
        assert_eq!(
            interfaces().hashable_json("std_msgs/msg/String").unwrap(),
            r#"{"type_description": {"type_name": "std_msgs/msg/String", "fields": [{"name": "data", "type": {"type_id": 17, "capacity": 0, "string_capacity": 0, "nested_type_name": ""}}]}, "referenced_type_descriptions": []}"#
        );
        assert_eq!(user_data("std_msgs::msg::dds_::String_").unwrap(), b"typehash=RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18;");
    }

    #[test]
    fn field_types() {
        let t = |s: &str| field_type(s, "p").unwrap();
        assert_eq!(t("float64[36]"), FieldType { type_id: 11 + 48, capacity: 36, string_capacity: 0, nested_type_name: String::new() });
        assert_eq!(t("string<=256"), FieldType { type_id: 21, capacity: 0, string_capacity: 256, nested_type_name: String::new() });
        assert_eq!(t("string<=5[<=3]"), FieldType { type_id: 21 + 96, capacity: 3, string_capacity: 5, nested_type_name: String::new() });
        assert_eq!(t("Pose[]"), FieldType { type_id: 1 + 144, capacity: 0, string_capacity: 0, nested_type_name: "p/msg/Pose".into() });
        assert_eq!(t("char").type_id, 3);
        assert_eq!(t("byte[]").type_id, 16 + 144);
        for bad in ["float128", "int32[0]", "string<=0", "int32[x]", "int32[3", "a/b/c", "Pkg/Name", "p/name"] {
            assert!(field_type(bad, "p").is_err(), "{bad}");
        }
    }

    #[test]
    fn constants_comments_and_empty_messages() {
        let mut r = Registry::default();
        r.add_msg("p/msg/A", "# file comment\nuint8 X=1\nuint8 Y = 2  # c\nstring s \"x\" # default\n\tint32 n 3\n").unwrap();
        assert_eq!(r.get("p/msg/A").unwrap().fields.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(), ["s", "n"]);
        r.add_srv("p/srv/E", "# nothing\n---\n").unwrap();
        assert_eq!(r.get("p/srv/E_Request").unwrap().fields[0].name, "structure_needs_at_least_one_member");
        assert!(r.add_srv("p/srv/F", "int32 a\n").is_err());
        assert_eq!(r.add_msg("p/msg/A", "int32 a"), Err(TypeHashError::Duplicate("p/msg/A".into())));
        assert!(r.add_msg("p/msg/B", "int32 a\nint32 a").is_err());
        assert!(r.rihs01("p/msg/Nope").is_err());
    }

    #[test]
    fn dds_type_names() {
        assert_eq!(ros_type_name("std_msgs::msg::dds_::String_").as_deref(), Some("std_msgs/msg/String"));
        assert_eq!(ros_type_name("geoflat_msgs::srv::dds_::ToFlatOutput_Request_").as_deref(), Some("geoflat_msgs/srv/ToFlatOutput_Request"));
        assert_eq!(ros_type_name("std_msgs::msg::String"), None);
        assert_eq!(rihs01_of_dds_type("unknown_msgs::msg::dds_::X_"), None);
    }
}
