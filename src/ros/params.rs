//! The node's ROS 2 parameters at run time: the answers of the rcl_interfaces parameter services
//! (list, get, get_types, describe, set, set_atomically) as pure functions of one [`Params`]
//! store, and the `/parameter_events` message of a change (no DDS here; the node serves them in
//! both service mappings through [`super::rpc`]).
//!
//! `elements`, `problem_file` and `problem` can be set at run time: the new problem is built first
//! ([`Params::problem`]); if that fails the set is refused with the reason and nothing changes,
//! else the node re-solves the current robot with it. `problem` (the YAML text) takes precedence
//! over `problem_file` unless it is empty. Every other parameter is read-only (start-up only).

use super::args::{ParamValue, RosArgs};
use crate::problem::Problem;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::*;
use std::collections::BTreeMap;

/// The parameters the node declares: name, read-only, description.
const DECLARED: [(&str, bool, &str); 13] = [
    ("problem_file", false, "path of the problem YAML (ignored while `problem` is a non-empty string)"),
    ("problem", false, "the problem YAML as a string; takes precedence over problem_file unless empty"),
    ("elements", false, "number of finite elements, overrides the problem's (1..=512)"),
    ("world_frame", true, "frame of the flat outputs"),
    ("joint_states_topic", true, "joint states of the live stream"),
    ("base_pose_topic", true, "base poses of the live stream"),
    ("base_pose_type", true, "odometry | pose_stamped"),
    ("pairing_tolerance", true, "s, joint state / base pose pairing"),
    ("flat_output_frame", true, "child frame of /tf"),
    ("input_reliability", true, "reliable | best_effort"),
    ("max_batch", true, "largest ToFlatOutput request (configurations or base poses)"),
    ("max_lift_points", true, "largest LiftTrajectory request (trajectory points)"),
    ("max_reply_bytes", true, "largest service reply (bytes); a larger one is refused"),
];

/// Current parameter values (unset parameters are absent).
#[derive(Clone, Debug, Default)]
pub struct Params {
    values: BTreeMap<String, ParamValue>,
    /// `--problem FILE` of the command line, used when neither parameter names a problem.
    problem_flag: Option<String>,
}

/// ROS 2's wire form of a value.
pub fn to_raw(v: Option<&ParamValue>) -> raw::ParameterValue {
    let mut r = raw::ParameterValue {
        ptype: raw::ParameterType::NOT_SET,
        boolean_value: false,
        int_value: 0,
        double_value: 0.0,
        string_value: String::new(),
        byte_array: Vec::new(),
        bool_array: Vec::new(),
        int_array: Vec::new(),
        double_array: Vec::new(),
        string_array: Vec::new(),
    };
    match v {
        None => {}
        Some(ParamValue::Bool(b)) => (r.ptype, r.boolean_value) = (raw::ParameterType::BOOL, *b),
        Some(ParamValue::Integer(i)) => (r.ptype, r.int_value) = (raw::ParameterType::INTEGER, *i),
        Some(ParamValue::Double(d)) => (r.ptype, r.double_value) = (raw::ParameterType::DOUBLE, *d),
        Some(ParamValue::String(s)) => (r.ptype, r.string_value) = (raw::ParameterType::STRING, s.clone()),
        Some(ParamValue::BoolArray(a)) => (r.ptype, r.bool_array) = (raw::ParameterType::BOOL_ARRAY, a.clone()),
        Some(ParamValue::IntegerArray(a)) => (r.ptype, r.int_array) = (raw::ParameterType::INTEGER_ARRAY, a.clone()),
        Some(ParamValue::DoubleArray(a)) => (r.ptype, r.double_array) = (raw::ParameterType::DOUBLE_ARRAY, a.clone()),
        Some(ParamValue::StringArray(a)) => (r.ptype, r.string_array) = (raw::ParameterType::STRING_ARRAY, a.clone()),
    }
    r
}

/// A value from the wire; `Ok(None)` for NOT_SET.
pub fn from_raw(r: &raw::ParameterValue) -> Result<Option<ParamValue>, String> {
    Ok(Some(match r.ptype {
        raw::ParameterType::NOT_SET => return Ok(None),
        raw::ParameterType::BOOL => ParamValue::Bool(r.boolean_value),
        raw::ParameterType::INTEGER => ParamValue::Integer(r.int_value),
        raw::ParameterType::DOUBLE => ParamValue::Double(r.double_value),
        raw::ParameterType::STRING => ParamValue::String(r.string_value.clone()),
        raw::ParameterType::BOOL_ARRAY => ParamValue::BoolArray(r.bool_array.clone()),
        raw::ParameterType::INTEGER_ARRAY => ParamValue::IntegerArray(r.int_array.clone()),
        raw::ParameterType::DOUBLE_ARRAY => ParamValue::DoubleArray(r.double_array.clone()),
        raw::ParameterType::STRING_ARRAY => ParamValue::StringArray(r.string_array.clone()),
        raw::ParameterType::BYTE_ARRAY => return Err("byte arrays are not a type of any geoflat parameter".into()),
        t => return Err(format!("unknown parameter type {t}")),
    }))
}

fn ok() -> raw::SetParametersResult {
    raw::SetParametersResult { successful: true, reason: String::new() }
}

fn refused(reason: String) -> raw::SetParametersResult {
    raw::SetParametersResult { successful: false, reason }
}

/// What a successful set changed: the new problem to solve (if it changed) and the event.
pub struct Change {
    pub problem: Option<Problem>,
    pub event_new: Vec<raw::Parameter>,
    pub event_changed: Vec<raw::Parameter>,
}

impl Params {
    /// The declared parameters' values for node `node` from `--ros-args`.
    pub fn from_args(ros: &RosArgs, node: &str, problem_flag: Option<String>) -> Params {
        let values = DECLARED.iter().filter_map(|(n, _, _)| ros.param(node, n).map(|v| (n.to_string(), v.clone()))).collect();
        Params { values, problem_flag }
    }

    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name)
    }

    /// The problem these values name (the start-up rules; see the module doc).
    pub fn problem(&self) -> Result<Problem, String> {
        let text = match (self.get("problem"), self.get("problem_file")) {
            (Some(ParamValue::String(yaml)), _) if !yaml.trim().is_empty() => yaml.clone(),
            (Some(ParamValue::String(_)), _) | (None, _) => match self.get("problem_file") {
                Some(ParamValue::String(path)) => std::fs::read_to_string(path).map_err(|e| format!("cannot read problem_file {path}: {e}"))?,
                Some(other) => return Err(format!("parameter `problem_file` must be a path, got {other:?}")),
                None => match &self.problem_flag {
                    Some(path) => std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?,
                    None => return Err("no problem: set `-p problem_file:=PROBLEM.yaml` (or `-p problem:=<yaml>`, or `--problem FILE`)".into()),
                },
            },
            (Some(other), _) => return Err(format!("parameter `problem` must be the problem YAML as a string, got {other:?}")),
        };
        let mut p = Problem::parse(&text).map_err(|e| e.to_string())?;
        if let Some(v) = self.get("elements") {
            match v {
                ParamValue::Integer(m) if (1..=512).contains(m) => p.solver.elements = *m as usize,
                other => return Err(format!("parameter `elements` must be an integer in 1..=512, got {other:?}")),
            }
        }
        Ok(p)
    }

    pub fn list(&self, req: &ListParametersRequest) -> ListParametersResponse {
        let names = DECLARED
            .iter()
            .map(|(n, _, _)| n.to_string())
            .filter(|n| req.prefixes.is_empty() || req.prefixes.iter().any(|p| n == p || n.starts_with(&format!("{p}."))))
            .collect();
        ListParametersResponse { result: ListParametersResult { names, prefixes: Vec::new() } }
    }

    pub fn get_values(&self, req: &GetParametersRequest) -> GetParametersResponse {
        GetParametersResponse { values: req.names.iter().map(|n| to_raw(self.get(n))).collect() }
    }

    pub fn get_types(&self, req: &GetParameterTypesRequest) -> GetParameterTypesResponse {
        GetParameterTypesResponse { values: req.names.iter().map(|n| to_raw(self.get(n)).ptype).collect() }
    }

    pub fn describe(&self, req: &DescribeParametersRequest) -> DescribeParametersResponse {
        let values = req
            .names
            .iter()
            .map(|n| {
                let d = DECLARED.iter().find(|(m, _, _)| m == n);
                raw::ParameterDescriptor {
                    name: n.clone(),
                    r#type: to_raw(self.get(n)).ptype,
                    description: d.map(|d| d.2.to_string()).unwrap_or_else(|| "not a parameter of this node".into()),
                    additional_constraints: String::new(),
                    read_only: d.is_none_or(|d| d.1),
                    dynamic_typing: false,
                    floating_point_range: Vec::new(),
                    integer_range: if n == "elements" { vec![raw::IntegerRange { from_value: 1, to_value: 512, step: 1 }] } else { Vec::new() },
                }
            })
            .collect();
        DescribeParametersResponse { values }
    }

    /// Sets `params` all together, or none of them: the reason of the first refusal.
    pub fn set_all(&mut self, params: &[raw::Parameter]) -> Result<Change, String> {
        let mut next = self.clone();
        let mut event_new = Vec::new();
        let mut event_changed = Vec::new();
        for p in params {
            let Some((_, read_only, _)) = DECLARED.iter().find(|(n, _, _)| *n == p.name) else {
                return Err(format!("`{}` is not a parameter of this node", p.name));
            };
            if *read_only {
                return Err(format!("`{}` is read-only: set it with --ros-args at start-up", p.name));
            }
            let v = from_raw(&p.value).map_err(|e| format!("`{}`: {e}", p.name))?.ok_or_else(|| format!("`{}` cannot be unset", p.name))?;
            match next.values.insert(p.name.clone(), v) {
                None => event_new.push(p.clone()),
                Some(_) => event_changed.push(p.clone()),
            }
        }
        let problem = next.problem()?;
        let changed = !params.is_empty();
        *self = next;
        Ok(Change { problem: changed.then_some(problem), event_new, event_changed })
    }

    /// rcl's set_parameters: each parameter on its own (one result each). Returns the changes of
    /// the accepted ones, in order.
    pub fn set_each(&mut self, req: &SetParametersRequest) -> (SetParametersResponse, Vec<Change>) {
        let mut results = Vec::new();
        let mut changes = Vec::new();
        for p in &req.parameter {
            match self.set_all(std::slice::from_ref(p)) {
                Ok(c) => {
                    results.push(ok());
                    changes.push(c);
                }
                Err(e) => results.push(refused(e)),
            }
        }
        (SetParametersResponse { results }, changes)
    }

    /// rcl's set_parameters_atomically.
    pub fn set_atomically(&mut self, req: &SetParametersRequest) -> (SetParametersAtomicallyResponse, Option<Change>) {
        match self.set_all(&req.parameter) {
            Ok(c) => (SetParametersAtomicallyResponse { result: ok() }, Some(c)),
            Err(e) => (SetParametersAtomicallyResponse { result: refused(e) }, None),
        }
    }
}

/// The `/parameter_events` message of `change` on node `fq_node`.
pub fn event(fq_node: &str, change: &Change) -> raw::ParameterEvent {
    raw::ParameterEvent {
        stamp: ros2_client::builtin_interfaces::Time::now(),
        node: fq_node.to_string(),
        new_parameters: change.event_new.clone(),
        changed_parameters: change.event_changed.clone(),
        deleted_parameters: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(name: &str, v: ParamValue) -> raw::Parameter {
        raw::Parameter { name: name.into(), value: to_raw(Some(&v)) }
    }

    fn rocket() -> Params {
        let ros =
            super::super::args::parse_ros_args(&["-p".to_string(), format!("problem_file:={}/robots/planar_rocket.yaml", env!("CARGO_MANIFEST_DIR"))]).unwrap();
        Params::from_args(&ros, "geoflat", None)
    }

    #[test]
    fn set_elements_is_checked_and_refusals_change_nothing() {
        let mut p = rocket();
        let base = p.problem().unwrap().solver.elements;
        let (r, ch) = p.set_each(&SetParametersRequest {
            parameter: vec![param("elements", ParamValue::Integer(0)), param("world_frame", ParamValue::String("map".into()))],
        });
        assert!(!r.results[0].successful && r.results[0].reason.contains("1..=512"), "{:?}", r.results[0].reason);
        assert!(!r.results[1].successful && r.results[1].reason.contains("read-only"));
        assert!(ch.is_empty() && p.get("elements").is_none() && p.problem().unwrap().solver.elements == base);
        let (r, ch) = p.set_atomically(&SetParametersRequest {
            parameter: vec![param("elements", ParamValue::Integer(12)), param("problem_file", ParamValue::String("/nonexistent.yaml".into()))],
        });
        assert!(!r.result.successful && r.result.reason.contains("/nonexistent.yaml") && ch.is_none());
        assert!(p.get("elements").is_none());
        let (r, ch) = p.set_each(&SetParametersRequest { parameter: vec![param("elements", ParamValue::Integer(12))] });
        assert!(r.results[0].successful);
        assert_eq!(ch[0].problem.as_ref().unwrap().solver.elements, 12);
        assert_eq!(ch[0].event_new.len(), 1);
        assert_eq!(
            p.get_values(&GetParametersRequest { names: vec!["elements".into(), "nope".into()] })
                .values
                .iter()
                .map(|v| (v.ptype, v.int_value))
                .collect::<Vec<_>>(),
            [(2, 12), (0, 0)]
        );
    }
}
