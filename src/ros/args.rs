//! ROS 2 command-line arguments (`--ros-args ... --`), parsed the way rcl does.
//!
//! ros2-client parses none of these, so a node binary calls [`split_args`] on its argv (without
//! the program name), hands the application part to its own parser (clap) and the ROS part to
//! [`parse_ros_args`]. See the ROS 2 design document "ROS command line arguments".
//!
//! Supported inside a `--ros-args` section:
//! * `-r`/`--remap [NODE:]FROM:=TO`, with the special rules `__node:=NAME` (alias `__name`) and
//!   `__ns:=/NAMESPACE`. As in rcl the *first* matching rule wins, also for `__node`/`__ns`.
//! * `-p`/`--param [NODE:]NAME:=VALUE` (VALUE is YAML) and `--params-file FILE`, merged in order
//!   of appearance (the last assignment of a parameter wins).
//! * `--log-level LEVEL` (the last one wins); the logger-specific form `--log-level NAME:=LEVEL`
//!   is validated and ignored.
//! * `-e`/`--enclave X` and the `--{enable,disable}-{rosout,stdout,external-lib}-logs` flags,
//!   accepted and ignored.
//!
//! Not supported (reported as errors): node-scoped `NODE:__node:=` / `NODE:__ns:=` rules,
//! `rostopic://` / `rosservice://` remap prefixes, name substitutions (`{node}`), and any other
//! argument.

use serde_yaml::Value;
use std::fmt;

/// Errors from parsing ROS arguments or resolving names.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ArgsError {
    #[error("unknown ROS argument `{0}`")]
    UnknownArgument(String),
    #[error("ROS argument `{0}` needs a value")]
    MissingValue(String),
    #[error("invalid remap rule `{rule}`: {reason}")]
    InvalidRemap { rule: String, reason: String },
    #[error("invalid parameter rule `{rule}`: {reason}")]
    InvalidParam { rule: String, reason: String },
    #[error("invalid log level `{0}` (expected unset, debug, info, warn, error or fatal)")]
    InvalidLogLevel(String),
    #[error("params file `{file}`: {reason}")]
    ParamsFile { file: String, reason: String },
    #[error("invalid node name `{name}`: {reason}")]
    InvalidNodeName { name: String, reason: String },
    #[error("invalid namespace `{namespace}`: {reason}")]
    InvalidNamespace { namespace: String, reason: String },
    #[error("invalid name `{name}`: {reason}")]
    InvalidName { name: String, reason: String },
}

/// A parameter value, as ROS 2 types it.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Bool(bool),
    Integer(i64),
    Double(f64),
    String(String),
    BoolArray(Vec<bool>),
    IntegerArray(Vec<i64>),
    DoubleArray(Vec<f64>),
    StringArray(Vec<String>),
}

/// A remap rule `[node:]from:=to` (names as written: possibly relative or `~`-private).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Remap {
    /// `Some(node)`: the rule applies only to the node of that name.
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

impl fmt::Display for Remap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(node) = &self.node {
            write!(f, "{node}:")?;
        }
        write!(f, "{}:={}", self.from, self.to)
    }
}

/// The parsed ROS arguments of a process.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// From `-r __node:=name` (or `__name`); the first such rule wins, as in rcl.
    pub node_name: Option<String>,
    /// From `-r __ns:=/ns`, normalized (no trailing `/`); the first such rule wins.
    pub namespace: Option<String>,
    /// Topic/service remap rules, in order of appearance.
    pub remaps: Vec<Remap>,
    /// `(node key, name, value)` in order of appearance, params files expanded in place. The node
    /// key is `None` for a plain `-p name:=value`, else as written (`node`, `/ns/node`, `/**`, ...).
    pub params: Vec<(Option<String>, String, ParamValue)>,
    /// From `--log-level LEVEL`, lower-cased; the last one wins.
    pub log_level: Option<String>,
}

/// Split argv (without the program name) into application arguments and ROS arguments.
///
/// ROS arguments are everything between `--ros-args` and a following `--` (or the end); several
/// `--ros-args` sections are allowed. The `--ros-args` flags and the `--` closing a section are
/// dropped; a `--` outside a section is an application argument. Returns `(app_args, ros_args)`.
pub fn split_args(args: &[String]) -> (Vec<String>, Vec<String>) {
    let mut app = Vec::new();
    let mut ros = Vec::new();
    let mut in_ros = false;
    for arg in args {
        if arg == "--ros-args" {
            in_ros = true;
        } else if in_ros && arg == "--" {
            in_ros = false;
        } else if in_ros {
            ros.push(arg.clone());
        } else {
            app.push(arg.clone());
        }
    }
    (app, ros)
}

/// Parse the ROS arguments (the second part of [`split_args`]).
pub fn parse_ros_args(ros_args: &[String]) -> Result<RosArgs, ArgsError> {
    let mut out = RosArgs::default();
    let mut it = ros_args.iter();
    while let Some(arg) = it.next() {
        let mut value = || it.next().ok_or_else(|| ArgsError::MissingValue(arg.clone()));
        match arg.as_str() {
            "-r" | "--remap" => parse_remap(value()?, &mut out)?,
            "-p" | "--param" => {
                let rule = value()?;
                let (node, name, value) = parse_param_rule(rule)?;
                out.params.push((node, name, value));
            }
            "--params-file" => load_params_file(value()?, &mut out.params)?,
            "--log-level" => {
                let v = value()?;
                match v.split_once(":=") {
                    // Logger-specific level: validated, then ignored.
                    Some((logger, level)) if !logger.is_empty() => {
                        log_level(level).ok_or_else(|| ArgsError::InvalidLogLevel(v.clone()))?;
                    }
                    _ => {
                        let level = log_level(v).ok_or_else(|| ArgsError::InvalidLogLevel(v.clone()))?;
                        out.log_level = Some(level);
                    }
                }
            }
            "-e" | "--enclave" => {
                value()?;
            }
            "--disable-rosout-logs"
            | "--enable-rosout-logs"
            | "--disable-stdout-logs"
            | "--enable-stdout-logs"
            | "--disable-external-lib-logs"
            | "--enable-external-lib-logs" => {}
            _ => return Err(ArgsError::UnknownArgument(arg.clone())),
        }
    }
    Ok(out)
}

impl RosArgs {
    /// Effective node name given the default.
    pub fn node_name_or(&self, default: &str) -> String {
        self.node_name.clone().unwrap_or_else(|| default.to_string())
    }

    /// Effective namespace given the default, normalized: leading `/`, no trailing `/`
    /// (the root namespace is `/`).
    pub fn namespace_or(&self, default: &str) -> String {
        normalize_namespace(self.namespace.as_deref().unwrap_or(default))
    }

    /// Value of parameter `name` for node `node` (last one wins; entries scoped to other nodes are
    /// ignored). `node` is the node's effective name, either plain (its namespace is then taken
    /// from `__ns`, else the root) or fully qualified (`/ns/node`).
    pub fn param(&self, node: &str, name: &str) -> Option<&ParamValue> {
        let (plain, fqn) = if node.contains('/') {
            let fqn = format!("/{}", node.trim_start_matches('/'));
            let plain = fqn.rsplit('/').next().unwrap_or_default().to_string();
            (plain, fqn)
        } else {
            (node.to_string(), qualify(node, &self.namespace_or("/")))
        };
        self.params.iter().rev().find(|(key, n, _)| n == name && key.as_deref().is_none_or(|k| key_matches(k, &plain, &fqn))).map(|(_, _, v)| v)
    }

    /// Fully qualified topic/service name of `name` for the node `node` in `namespace`: expands
    /// `~` (private: `/ns/node/...`) and relative names (`/ns/...`), keeps absolute names,
    /// validates the result, then applies the first matching remap rule (rules scoped to another
    /// node are skipped; both sides of a rule are expanded with the same node and namespace).
    pub fn resolve_name(&self, name: &str, node: &str, namespace: &str) -> Result<String, ArgsError> {
        check_token(node).map_err(|reason| ArgsError::InvalidNodeName { name: node.to_string(), reason })?;
        let ns = normalize_namespace(namespace);
        check_namespace(&ns).map_err(|reason| ArgsError::InvalidNamespace { namespace: namespace.to_string(), reason })?;
        let full = expand(name, node, &ns).map_err(|reason| ArgsError::InvalidName { name: name.to_string(), reason })?;
        for rule in &self.remaps {
            if rule.node.as_deref().is_some_and(|n| n != node) {
                continue;
            }
            let bad = |reason| ArgsError::InvalidRemap { rule: rule.to_string(), reason };
            if expand(&rule.from, node, &ns).map_err(bad)? == full {
                return expand(&rule.to, node, &ns).map_err(bad);
            }
        }
        Ok(full)
    }
}

// ---------------------------------------------------------------------------------------------
// Remap rules

fn parse_remap(rule: &str, out: &mut RosArgs) -> Result<(), ArgsError> {
    let bad = |reason: String| ArgsError::InvalidRemap { rule: rule.to_string(), reason };
    let (lhs, to) = rule.split_once(":=").ok_or_else(|| bad("expected `FROM:=TO`".into()))?;
    if lhs.starts_with("rostopic://") || lhs.starts_with("rosservice://") {
        return Err(bad("`rostopic://` and `rosservice://` prefixes are not supported".into()));
    }
    let (node, from) = match lhs.split_once(':') {
        Some((node, from)) => {
            check_token(node).map_err(|r| bad(format!("node name `{node}`: {r}")))?;
            (Some(node.to_string()), from)
        }
        None => (None, lhs),
    };
    match from {
        "__node" | "__name" | "__ns" if node.is_some() => Err(bad(format!("node-scoped `{from}` rules are not supported"))),
        "__node" | "__name" => {
            check_token(to).map_err(|r| bad(format!("node name `{to}`: {r}")))?;
            out.node_name.get_or_insert_with(|| to.to_string());
            Ok(())
        }
        "__ns" => {
            if !to.starts_with('/') {
                return Err(bad(format!("namespace `{to}` must be absolute (start with `/`)")));
            }
            let ns = normalize_namespace(to);
            check_namespace(&ns).map_err(|r| bad(format!("namespace `{to}`: {r}")))?;
            out.namespace.get_or_insert(ns);
            Ok(())
        }
        _ => {
            // Check both sides as names, expanded for a dummy node in the root namespace.
            expand(from, "n", "/").map_err(|r| bad(format!("`{from}`: {r}")))?;
            expand(to, "n", "/").map_err(|r| bad(format!("`{to}`: {r}")))?;
            out.remaps.push(Remap { node, from: from.to_string(), to: to.to_string() });
            Ok(())
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Names

/// A name token: non-empty, alphanumerics and `_`, not starting with a digit.
fn check_token(tok: &str) -> Result<(), String> {
    if tok.is_empty() {
        return Err("empty".into());
    }
    if let Some(c) = tok.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_')) {
        return Err(format!("invalid character `{c}`"));
    }
    if tok.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(format!("`{tok}` starts with a digit"));
    }
    Ok(())
}

/// Checks a fully qualified name (`/a/b`) or, with `allow_root`, a namespace (`/` allowed).
fn check_absolute(name: &str, allow_root: bool) -> Result<(), String> {
    if let Some(c) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '/')) {
        return Err(format!("invalid character `{c}`"));
    }
    if !name.starts_with('/') {
        return Err("not absolute".into());
    }
    if name == "/" {
        return if allow_root { Ok(()) } else { Err("`/` is not a name".into()) };
    }
    if name.contains("//") {
        return Err("contains `//`".into());
    }
    if name.ends_with('/') {
        return Err("ends with `/`".into());
    }
    name[1..].split('/').try_for_each(check_token)
}

fn check_namespace(ns: &str) -> Result<(), String> {
    check_absolute(ns, true)
}

/// Leading `/`, no trailing `/`; empty is the root namespace.
fn normalize_namespace(ns: &str) -> String {
    format!("/{}", ns.trim_end_matches('/').trim_start_matches('/'))
}

/// `/ns/node` (or `/node` in the root namespace).
fn qualify(node: &str, ns: &str) -> String {
    if ns == "/" { format!("/{node}") } else { format!("{ns}/{node}") }
}

/// Expands `name` for node `node` in the (normalized, valid) namespace `ns` and validates it.
fn expand(name: &str, node: &str, ns: &str) -> Result<String, String> {
    if name.is_empty() {
        return Err("empty".into());
    }
    let full = if name == "~" {
        qualify(node, ns)
    } else if let Some(rest) = name.strip_prefix("~/") {
        format!("{}/{rest}", qualify(node, ns))
    } else if name.starts_with('~') {
        return Err("`~` must be followed by `/`".into());
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        qualify(name, ns)
    };
    check_absolute(&full, false)?;
    Ok(full)
}

// ---------------------------------------------------------------------------------------------
// Parameters

fn parse_param_rule(rule: &str) -> Result<(Option<String>, String, ParamValue), ArgsError> {
    let bad = |reason: String| ArgsError::InvalidParam { rule: rule.to_string(), reason };
    let (lhs, text) = rule.split_once(":=").ok_or_else(|| bad("expected `NAME:=VALUE`".into()))?;
    let (node, name) = match lhs.split_once(':') {
        Some((node, name)) => {
            check_node_key(node).map_err(|r| bad(format!("node `{node}`: {r}")))?;
            (Some(node.to_string()), name)
        }
        None => (None, lhs),
    };
    check_param_name(name).map_err(|r| bad(format!("parameter name `{name}`: {r}")))?;
    let yaml: Value = serde_yaml::from_str(text).map_err(|e| bad(format!("invalid YAML value: {e}")))?;
    let value = to_param(&yaml).map_err(bad)?;
    Ok((node, name.to_string(), value))
}

/// Parameter names: dot-separated non-empty tokens, without whitespace, `:` or `=`.
fn check_param_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("empty".into());
    }
    if let Some(c) = name.chars().find(|c| c.is_whitespace() || *c == ':' || *c == '=') {
        return Err(format!("invalid character `{c}`"));
    }
    if name.split('.').any(str::is_empty) {
        return Err("empty component between dots".into());
    }
    Ok(())
}

/// Node keys of parameters: `node`, `/ns/node`, `ns/node`, with `*` and `**` wildcards.
fn check_node_key(key: &str) -> Result<(), String> {
    let body = key.strip_prefix('/').unwrap_or(key);
    for tok in body.split('/') {
        if tok.is_empty() {
            return Err("empty name component".into());
        }
        if let Some(c) = tok.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '*')) {
            return Err(format!("invalid character `{c}`"));
        }
    }
    Ok(())
}

fn to_param(v: &Value) -> Result<ParamValue, String> {
    Ok(match v {
        Value::Null => return Err("null is not a parameter value".into()),
        Value::Bool(b) => ParamValue::Bool(*b),
        Value::Number(n) => match n.as_i64() {
            Some(i) => ParamValue::Integer(i),
            None if n.is_u64() => return Err(format!("integer {n} does not fit in 64 bits")),
            None => ParamValue::Double(n.as_f64().unwrap_or(f64::NAN)),
        },
        Value::String(s) => ParamValue::String(s.clone()),
        Value::Sequence(seq) => to_array(seq)?,
        Value::Mapping(_) => return Err("a map is not a parameter value".into()),
        Value::Tagged(t) => return Err(format!("tagged value `{}` is not supported", t.tag)),
    })
}

fn to_array(seq: &[Value]) -> Result<ParamValue, String> {
    if seq.is_empty() {
        return Err("an empty array has no element type".into());
    }
    let elements = seq
        .iter()
        .map(|v| match to_param(v) {
            Ok(p @ (ParamValue::Bool(_) | ParamValue::Integer(_) | ParamValue::Double(_) | ParamValue::String(_))) => Ok(p),
            Ok(_) => Err("nested arrays are not parameter values".to_string()),
            Err(e) => Err(format!("array element: {e}")),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let all = |f: fn(&ParamValue) -> bool| elements.iter().all(f);
    if all(|p| matches!(p, ParamValue::Bool(_))) {
        Ok(ParamValue::BoolArray(elements.iter().map(|p| matches!(p, ParamValue::Bool(true))).collect()))
    } else if all(|p| matches!(p, ParamValue::Integer(_))) {
        Ok(ParamValue::IntegerArray(elements.iter().map(|p| if let ParamValue::Integer(i) = p { *i } else { 0 }).collect()))
    } else if all(|p| matches!(p, ParamValue::Integer(_) | ParamValue::Double(_))) {
        Ok(ParamValue::DoubleArray(
            elements
                .iter()
                .map(|p| match p {
                    ParamValue::Integer(i) => *i as f64,
                    ParamValue::Double(x) => *x,
                    _ => 0.0,
                })
                .collect(),
        ))
    } else if all(|p| matches!(p, ParamValue::String(_))) {
        Ok(ParamValue::StringArray(elements.iter().map(|p| if let ParamValue::String(s) = p { s.clone() } else { String::new() }).collect()))
    } else {
        Err("array elements must all be booleans, all numbers or all strings".into())
    }
}

/// Appends the parameters of a ROS 2 params file, in file order.
fn load_params_file(file: &str, out: &mut Vec<(Option<String>, String, ParamValue)>) -> Result<(), ArgsError> {
    let bad = |reason: String| ArgsError::ParamsFile { file: file.to_string(), reason };
    let text = std::fs::read_to_string(file).map_err(|e| bad(format!("cannot read: {e}")))?;
    let doc: Value = serde_yaml::from_str(&text).map_err(|e| bad(format!("invalid YAML: {e}")))?;
    let Value::Mapping(nodes) = doc else {
        return Err(bad("expected a map from node names to `ros__parameters`".into()));
    };
    for (key, value) in &nodes {
        let key = key_string(key).map_err(bad)?;
        walk_node(key, value, out).map_err(bad)?;
    }
    Ok(())
}

fn key_string(key: &Value) -> Result<String, String> {
    match key {
        Value::String(s) => Ok(s.clone()),
        other => Err(format!("key `{}` is not a string", serde_yaml::to_string(other).unwrap_or_default().trim())),
    }
}

/// A node entry: a map holding `ros__parameters` and/or nested (namespace/node) maps.
fn walk_node(path: String, value: &Value, out: &mut Vec<(Option<String>, String, ParamValue)>) -> Result<(), String> {
    let missing = |found: &str| format!("no `ros__parameters` for node `{path}`{found}");
    let Value::Mapping(map) = value else {
        return Err(missing(""));
    };
    if map.is_empty() {
        return Err(missing(""));
    }
    check_node_key(&path).map_err(|r| format!("node `{path}`: {r}"))?;
    for (key, value) in map {
        let key = key_string(key)?;
        if key == "ros__parameters" {
            let Value::Mapping(params) = value else {
                return Err(format!("node `{path}`: `ros__parameters` must be a map"));
            };
            flatten(&path, "", params, out)?;
        } else if value.is_mapping() {
            let child = if path.ends_with('/') { format!("{path}{key}") } else { format!("{path}/{key}") };
            walk_node(child, value, out)?;
        } else {
            return Err(missing(&format!(" (found `{key}`)")));
        }
    }
    Ok(())
}

/// Nested maps flatten to dotted names.
fn flatten(node: &str, prefix: &str, map: &serde_yaml::Mapping, out: &mut Vec<(Option<String>, String, ParamValue)>) -> Result<(), String> {
    for (key, value) in map {
        let key = key_string(key)?;
        let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
        if let Value::Mapping(sub) = value {
            flatten(node, &name, sub, out)?;
        } else {
            check_param_name(&name).map_err(|r| format!("node `{node}`, parameter name `{name}`: {r}"))?;
            let value = to_param(value).map_err(|r| format!("node `{node}`, parameter `{name}`: {r}"))?;
            out.push((Some(node.to_string()), name, value));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Node-key matching

/// Does the params node key `key` select the node `node` whose fully qualified name is `fqn`?
/// A key without `/` matches the plain name (`*` is a wildcard); other keys match the fully
/// qualified name token by token (relative ones from the root, as rcl does), `*` matching within
/// a token and `**` any number of tokens.
fn key_matches(key: &str, node: &str, fqn: &str) -> bool {
    if !key.contains('/') {
        return glob(key.as_bytes(), node.as_bytes());
    }
    let pattern: Vec<&str> = key.trim_start_matches('/').split('/').collect();
    let tokens: Vec<&str> = fqn.trim_start_matches('/').split('/').collect();
    tokens_match(&pattern, &tokens)
}

fn tokens_match(pattern: &[&str], tokens: &[&str]) -> bool {
    match pattern.split_first() {
        None => tokens.is_empty(),
        Some((&"**", rest)) => (0..=tokens.len()).any(|i| tokens_match(rest, &tokens[i..])),
        Some((p, rest)) => tokens.first().is_some_and(|t| glob(p.as_bytes(), t.as_bytes())) && tokens_match(rest, &tokens[1..]),
    }
}

/// `*` matches any run of characters.
fn glob(p: &[u8], s: &[u8]) -> bool {
    match p.split_first() {
        None => s.is_empty(),
        Some((b'*', rest)) => (0..=s.len()).any(|i| glob(rest, &s[i..])),
        Some((c, rest)) => s.first() == Some(c) && glob(rest, &s[1..]),
    }
}

fn log_level(level: &str) -> Option<String> {
    let level = level.to_ascii_lowercase();
    ["unset", "debug", "info", "warn", "error", "fatal"].contains(&level.as_str()).then_some(level)
}
