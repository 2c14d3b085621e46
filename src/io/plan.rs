//! Flat-output plans as users write them (JSON: timed world poses with optional time derivatives)
//! to [`FlatSample`]s, and lifted samples back to named JSON. Shared by the command line and the
//! ROS node; one bad sample gives that sample an error and never stops the rest.
//!
//! Input sample: `{"t": s, "pose": {"position": [x, y, z], "orientation": [qx, qy, qz, qw]},
//! "velocity": [...], "acceleration": [...], "jerk": [...], "snap": [...]}`. Derivatives are world
//! time derivatives of (x, z, angle about +y) for SE(2) — 3 numbers — and of (x, z) for a translation
//! group — 2 numbers. Orientation is required for SE(2) and must be a rotation about +y; it is
//! ignored for translation groups. Missing derivatives come from a C⁴ quintic spline through the
//! timed poses (x, z and the unwrapped angle).
//!
//! Spatial groups (SE(3), R³) take the 3-D form [`parse_spatial_sample`]: `{"t", "pose":
//! {"position", "orientation"}, "velocity", "acceleration", "jerk", "snap": [x, y, z] world
//! derivatives of the position, "angular_velocity", "angular_acceleration", "angular_jerk",
//! "angular_snap": [x, y, z] the world angular velocity and its first three derivatives}`, every
//! field required (no spline in 3-D).

use crate::bundle::Bundle;
use crate::lie::Group;
use crate::lift::{FlatSample, LiftedSample, Lifter, MotionSample};
use crate::pose::{WorldPose, planar_angle};
use crate::spline::QuinticSpline;
use serde_json::{Map, Value, json};

const DERIVATIVES: [&str; 4] = ["velocity", "acceleration", "jerk", "snap"];

/// Largest |t| of a sample (s): about 31 years, so time steps and their powers stay finite.
pub const MAX_TIME: f64 = 1e9;
/// Largest |value| of a position (m), angle (rad) or derivative in a sample.
pub const MAX_VALUE: f64 = 1e6;
/// Largest deviation of an orientation quaternion's norm from 1.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// A parsed sample: time, (x, z, angle) and whichever derivatives were given.
#[derive(Clone, Debug)]
pub struct PlanSample {
    pub t: f64,
    pub pose: [f64; 3],
    pub derivatives: [Option<[f64; 3]>; 4],
}

fn numbers(v: &Value, what: &str, n: usize) -> Result<Vec<f64>, String> {
    let a = v.as_array().ok_or_else(|| format!("`{what}` must be an array of {n} numbers"))?;
    if a.len() != n {
        return Err(format!("`{what}` has {} numbers, expected {n}", a.len()));
    }
    a.iter()
        .map(|x| match x.as_f64() {
            Some(f) if f.is_finite() && f.abs() <= MAX_VALUE => Ok(f),
            Some(f) if f.is_finite() => Err(format!("`{what}` contains {f}, out of range (at most {MAX_VALUE:e} in magnitude)")),
            _ => Err(format!("`{what}` contains {x}, which is not a finite number")),
        })
        .collect()
}

/// Parse one sample (a JSON object) for group `group`.
pub fn parse_sample(v: &Value, group: &Group) -> Result<PlanSample, String> {
    let o = v.as_object().ok_or("a sample must be a JSON object")?;
    for k in o.keys() {
        if !["t", "pose"].contains(&k.as_str()) && !DERIVATIVES.contains(&k.as_str()) {
            return Err(format!("unknown field `{k}` (known: t, pose, velocity, acceleration, jerk, snap)"));
        }
    }
    let t = o.get("t").and_then(Value::as_f64).ok_or("`t` (a number, seconds) is required")?;
    if !(t.is_finite() && t.abs() <= MAX_TIME) {
        return Err(format!("t = {t:e} is out of range (finite, at most {MAX_TIME:e} s in magnitude)"));
    }
    let pose = o.get("pose").and_then(Value::as_object).ok_or("`pose` {position, orientation} is required")?;
    let p = numbers(pose.get("position").ok_or("`pose.position` [x, y, z] is required")?, "pose.position", 3)?;
    let rot = group.has_rotation();
    let angle = match pose.get("orientation") {
        Some(q) => {
            let q = numbers(q, "pose.orientation", 4)?;
            if rot {
                let angle = planar_angle(&[q[0], q[1], q[2], q[3]]).map_err(|e| e.to_string())?;
                let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
                    return Err(format!("`pose.orientation` {q:?} has norm {norm:.4}: a unit quaternion is required (within {QUATERNION_NORM_TOLERANCE:e})"));
                }
                angle
            } else {
                0.0
            }
        }
        None if rot => return Err("`pose.orientation` [qx, qy, qz, qw] is required for an SE(2) flat output".into()),
        None => 0.0,
    };
    let width = if rot { 3 } else { 2 };
    let mut derivatives = [None; 4];
    for (k, name) in DERIVATIVES.iter().enumerate() {
        if let Some(d) = o.get(*name) {
            let d = numbers(d, name, width)
                .map_err(|e| if rot { format!("{e} ([ẋ, ż, θ̇]-style: x, z, angle)") } else { format!("{e} ([ẋ, ż]-style: x, z)") })?;
            derivatives[k] = Some([d[0], d[1], if rot { d[2] } else { 0.0 }]);
        }
    }
    Ok(PlanSample { t, pose: [p[0], p[2], angle], derivatives })
}

/// The fields of a 3-D sample (besides `t` and `pose`).
const SPATIAL_FIELDS: [&str; 8] = ["velocity", "acceleration", "jerk", "snap", "angular_velocity", "angular_acceleration", "angular_jerk", "angular_snap"];

/// Parse one 3-D sample (spatial groups): position and its derivatives to snap, orientation and
/// the world angular velocity with its first three derivatives, all required.
pub fn parse_spatial_sample(v: &Value) -> Result<MotionSample, String> {
    let o = v.as_object().ok_or("a sample must be a JSON object")?;
    for k in o.keys() {
        if !["t", "pose"].contains(&k.as_str()) && !SPATIAL_FIELDS.contains(&k.as_str()) {
            return Err(format!("unknown field `{k}` (known: t, pose, {})", SPATIAL_FIELDS.join(", ")));
        }
    }
    let t = o.get("t").and_then(Value::as_f64).ok_or("`t` (a number, seconds) is required")?;
    if !(t.is_finite() && t.abs() <= MAX_TIME) {
        return Err(format!("t = {t:e} is out of range (finite, at most {MAX_TIME:e} s in magnitude)"));
    }
    let pose = o.get("pose").and_then(Value::as_object).ok_or("`pose` {position, orientation} is required")?;
    let p = numbers(pose.get("position").ok_or("`pose.position` [x, y, z] is required")?, "pose.position", 3)?;
    let q = numbers(pose.get("orientation").ok_or("`pose.orientation` [qx, qy, qz, qw] is required")?, "pose.orientation", 4)?;
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!("`pose.orientation` {q:?} has norm {norm:.4}: a unit quaternion is required (within {QUATERNION_NORM_TOLERANCE:e})"));
    }
    let mut d = [nalgebra::Vector3::zeros(); 8];
    for (k, name) in SPATIAL_FIELDS.iter().enumerate() {
        let x = numbers(o.get(*name).ok_or_else(|| format!("`{name}` [x, y, z] is required for a 3-D flat output"))?, name, 3)?;
        d[k] = nalgebra::Vector3::new(x[0], x[1], x[2]);
    }
    let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2])).to_rotation_matrix().into_inner();
    let position = [nalgebra::Vector3::new(p[0], p[1], p[2]), d[0], d[1], d[2], d[3]];
    let angular = [d[4], d[5], d[6], d[7]];
    Ok(MotionSample::from_world_derivatives(t, &position, &r, &angular))
}

/// Parse a request `{"samples": [...]}` into per-sample results (see [`sequence`]).
pub fn parse_plan(request: &Value, group: &Group) -> Result<Vec<Result<PlanSample, String>>, String> {
    let samples = request.get("samples").and_then(Value::as_array).ok_or("the request must be a JSON object with an array `samples`")?;
    Ok(sequence(samples.iter().map(|v| parse_sample(v, group)).collect()))
}

/// Put parsed samples in sequence: angles unwrapped along the valid samples, and samples whose
/// time does not increase refused.
pub fn sequence(samples: Vec<Result<PlanSample, String>>) -> Vec<Result<PlanSample, String>> {
    let mut seq = Sequencer::default();
    samples.into_iter().map(|p| seq.next(p)).collect()
}

/// [`sequence`] one sample at a time.
#[derive(Clone, Debug, Default)]
pub struct Sequencer {
    last: Option<(f64, f64)>,
}

impl Sequencer {
    pub fn next(&mut self, parsed: Result<PlanSample, String>) -> Result<PlanSample, String> {
        let parsed = parsed.and_then(|mut s| {
            if let Some((t0, a0)) = self.last {
                if s.t <= t0 {
                    return Err(format!("t = {} is not after the previous sample's t = {t0}: samples must be in increasing time; this one was skipped", s.t));
                }
                s.pose[2] += std::f64::consts::TAU * ((a0 - s.pose[2]) / std::f64::consts::TAU).round();
            }
            Ok(s)
        });
        if let Ok(s) = &parsed {
            self.last = Some((s.t, s.pose[2]));
        }
        parsed
    }
}

/// A plan sample with every derivative given, as a flat sample (the line-by-line lift, where no
/// spline through later samples is available).
pub fn full_sample(s: &PlanSample) -> Result<FlatSample, String> {
    let mut d = [[0.0; 3]; 5];
    d[0] = s.pose;
    for k in 0..4 {
        d[k + 1] = s.derivatives[k].ok_or_else(|| {
            format!("`{}` is missing: a single-sample line needs velocity, acceleration, jerk and snap (missing derivatives come from a spline only in a whole plan `{{\"samples\": [...]}}`)", DERIVATIVES[k])
        })?;
    }
    Ok(FlatSample::from_derivatives(s.t, &d))
}

/// Parsed samples of a plan, and each sample's `t` as written (NaN where there is none).
pub type ParsedPlan = (Vec<Result<PlanSample, String>>, Vec<f64>);

/// A whole plan `{"samples": [...]}` parsed from JSON text one sample at a time: only the parsed
/// samples are kept (no JSON tree of the whole request), then put in [`sequence`]. Also each
/// sample's `t` as written (NaN where there is no number), for the answers to refused samples.
pub fn parse_plan_text(text: &str, group: &Group) -> Result<ParsedPlan, String> {
    use serde::de::{DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
    type Parsed = ParsedPlan;
    struct Samples<'g>(&'g Group);
    impl<'de> DeserializeSeed<'de> for Samples<'_> {
        type Value = Parsed;
        fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
            d.deserialize_seq(self)
        }
    }
    impl<'de> Visitor<'de> for Samples<'_> {
        type Value = Parsed;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an array `samples`")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut seqr = Sequencer::default();
            let (mut out, mut times) = (Vec::new(), Vec::new());
            while let Some(v) = seq.next_element::<Value>()? {
                times.push(v.get("t").and_then(Value::as_f64).filter(|t| t.is_finite()).unwrap_or(f64::NAN));
                out.push(seqr.next(parse_sample(&v, self.0)));
            }
            Ok((out, times))
        }
    }
    struct Request<'g>(&'g Group);
    impl<'de> Visitor<'de> for Request<'_> {
        type Value = Parsed;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a JSON object with an array `samples`")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut samples = None;
            while let Some(k) = map.next_key::<String>()? {
                if k != "samples" {
                    return Err(serde::de::Error::custom(format!("unknown key `{k}` in the request (known: samples)")));
                }
                if samples.is_some() {
                    return Err(serde::de::Error::custom("`samples` is given twice"));
                }
                samples = Some(map.next_value_seed(Samples(self.0))?);
            }
            samples.ok_or_else(|| serde::de::Error::custom("the request must be a JSON object with an array `samples`"))
        }
    }
    let mut de = serde_json::Deserializer::from_str(text);
    let plan = de.deserialize_map(Request(group)).map_err(|e| format!("bad request: {e}"))?;
    de.end().map_err(|e| format!("bad request: {e}"))?;
    Ok(plan)
}

/// Completes plan samples with missing derivatives from a quintic spline through the valid samples'
/// poses, one sample at a time (memory: the spline, O(1) per sample).
pub struct Completer {
    spline: Option<Result<QuinticSpline, String>>,
}

impl Completer {
    pub fn new(plan: &[Result<PlanSample, String>]) -> Completer {
        let valid = || plan.iter().filter_map(|p| p.as_ref().ok());
        let needs_spline = valid().any(|s| s.derivatives.iter().any(Option::is_none));
        let spline = if needs_spline {
            let times: Vec<f64> = valid().map(|s| s.t).collect();
            let values: Vec<Vec<f64>> = (0..3).map(|c| valid().map(|s| s.pose[c]).collect()).collect();
            Some(QuinticSpline::interpolate(&times, &values).map_err(|e| format!("derivatives are missing and {e}")))
        } else {
            None
        };
        Completer { spline }
    }

    pub fn complete(&self, p: Result<PlanSample, String>) -> Result<FlatSample, String> {
        let s = p?;
        let mut d = [[0.0; 3]; 5];
        d[0] = s.pose;
        let fit = match (&self.spline, s.derivatives.iter().any(Option::is_none)) {
            (Some(Ok(sp)), true) => Some(sp.derivatives(s.t)),
            (Some(Err(e)), true) => return Err(e.clone()),
            _ => None,
        };
        for k in 0..4 {
            d[k + 1] = match (s.derivatives[k], &fit) {
                (Some(v), _) => v,
                (None, Some(f)) => [f[0][k + 1], f[1][k + 1], f[2][k + 1]],
                (None, None) => [0.0; 3],
            };
        }
        if d.iter().flatten().any(|x| !x.is_finite()) {
            return Err("the spline's derivatives at this sample are not finite (sample times too far apart or too close for the poses)".into());
        }
        Ok(FlatSample::from_derivatives(s.t, &d))
    }
}

/// Flat samples with every derivative: given ones as they are, missing ones from a quintic spline
/// through the valid samples' poses.
pub fn complete(plan: Vec<Result<PlanSample, String>>) -> Vec<Result<FlatSample, String>> {
    let c = Completer::new(&plan);
    plan.into_iter().map(|p| c.complete(p)).collect()
}

/// Lift a parsed request; results in request order.
pub fn lift_plan(lifter: &Lifter, plan: Vec<Result<PlanSample, String>>, seed: Option<Vec<f64>>) -> Vec<(f64, Result<LiftedSample, String>)> {
    let mut out = Vec::with_capacity(plan.len());
    lift_plan_each(lifter, plan, seed, |_, t, r| out.push((t, r)));
    out
}

/// Lift a parsed request, handing each result (with its index and time) to `emit` in request
/// order as soon as it is lifted (no vector of results: memory is the plan and the spline).
pub fn lift_plan_each(
    lifter: &Lifter,
    plan: Vec<Result<PlanSample, String>>,
    seed: Option<Vec<f64>>,
    mut emit: impl FnMut(usize, f64, Result<LiftedSample, String>),
) {
    let completer = Completer::new(&plan);
    let mut stream = lifter.stream(seed);
    for (k, p) in plan.into_iter().enumerate() {
        let t = p.as_ref().map_or(f64::NAN, |s| s.t);
        match completer.complete(p) {
            Ok(s) => emit(k, t, Ok(stream.push(&s))),
            Err(e) => emit(k, t, Err(e)),
        }
    }
}

/// A lifted sample as named JSON (see the README for the fields).
pub fn lifted_json(bundle: &Bundle, t: f64, r: &Result<LiftedSample, String>) -> Value {
    let s = match r {
        Err(e) if t.is_finite() => return json!({"t": t, "ok": false, "error": e}),
        Err(e) => return json!({"ok": false, "error": e}),
        Ok(s) => s,
    };
    let mut o = Map::new();
    o.insert("t".into(), json!(s.t));
    if let Some(st) = &s.state {
        let m = &bundle.model;
        let joints = m.joint_coords();
        let named = |v: &[f64]| -> Map<String, Value> { joints.iter().map(|&c| (m.coord_name(c).to_string(), json!(v[c]))).collect() };
        let named_rates = |v: &[f64]| -> Map<String, Value> { joints.iter().map(|&c| (m.coord_name(c).to_string(), json!(v[m.velocity_index(c)]))).collect() };
        if let Some(j) = m.joints.iter().find(|j| j.kind == crate::model::JointKind::Floating) {
            // A spatial free-flyer: world position, quaternion (x, y, z, w); body twist (linear,
            // angular, in the body frame) and its time derivative.
            let (iq, iv) = (j.idx_q, j.idx_v);
            o.insert("base".into(), json!({"position": &st.q[iq..iq + 3], "orientation": &st.q[iq + 3..iq + 7]}));
            o.insert("base_velocity".into(), json!(&st.qd[iv..iv + 6]));
            o.insert("base_acceleration".into(), json!(&st.qdd[iv..iv + 6]));
        } else if let Some(idx) = m.free_flyer_coords() {
            let base = WorldPose::planar(idx.map(|i| st.q[i]));
            o.insert("base".into(), json!({"position": base.position, "orientation": base.orientation}));
            o.insert("base_velocity".into(), json!(idx.map(|i| st.qd[i])));
            o.insert("base_acceleration".into(), json!(idx.map(|i| st.qdd[i])));
        }
        o.insert("joints".into(), Value::Object(named(&st.q)));
        o.insert("joint_velocities".into(), Value::Object(named_rates(&st.qd)));
        o.insert("joint_accelerations".into(), Value::Object(named_rates(&st.qdd)));
        let mut inputs = Map::new();
        let mut k = 0;
        for (name, count) in bundle.input_layout() {
            inputs.insert(name.to_string(), json!(st.inputs[k..k + count]));
            k += count;
        }
        o.insert("inputs".into(), Value::Object(inputs));
        o.insert("input_residual".into(), json!(st.input_residual));
    }
    o.insert("residual".into(), json!(s.residual));
    o.insert("regularity".into(), json!(s.regularity));
    o.insert("ok".into(), json!(s.ok()));
    if let Some(msg) = s.message() {
        o.insert("message".into(), json!(msg));
    }
    if let crate::lift::LiftStatus::InSingularSet(p) = &s.status {
        o.insert("singular".into(), crate::io::lines::singular_json(p));
    }
    Value::Object(o)
}
