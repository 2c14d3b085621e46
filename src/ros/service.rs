//! What the node serves, as pure functions of one map snapshot: the FlatOutputMap message and the
//! answers of `~/to_flat_output` and `~/lift_trajectory` (no DDS here, so they are testable alone).
//! Every answer is computed from one [`Served`] snapshot, so it never mixes two robots.

use super::msgs::*;
use crate::io::plan::{PlanSample, lift_plan, sequence};
use crate::lift::{LiftOptions, LiftedSample, Lifter};
use crate::map::{ConfigurationInput, Evaluator, FlatOutputMap};
use crate::model::{JointKind, Model};
use crate::pose::{WorldPose, WorldTwist};
use crate::section::VerdictKind;
use std::collections::BTreeMap;

/// One solved robot, immutable once built.
pub struct Served {
    pub generation: u32,
    pub map: FlatOutputMap,
    pub frame_id: String,
    pub stamp: Time,
    evaluator: Result<Evaluator, String>,
}

impl Served {
    pub fn new(generation: u32, map: FlatOutputMap, frame_id: &str) -> Served {
        let evaluator = if map.section.verdict.verdict == VerdictKind::None {
            Err(format!("robot '{}' has no geometric flat output (verdict none: {})", map.robot, map.section.verdict.reason))
        } else {
            map.evaluator().map_err(|e| e.to_string())
        };
        Served { generation, map, frame_id: frame_id.to_string(), stamp: Time::now(), evaluator }
    }

    /// The evaluator, or why the services refuse.
    pub fn evaluator(&self) -> std::result::Result<&Evaluator, &str> {
        self.evaluator.as_ref().map_err(|e| e.as_str())
    }

    /// The latched map message.
    pub fn map_msg(&self) -> FlatOutputMapMsg {
        let m = &self.map;
        let v = &m.section.verdict;
        let (winding_turns, winding_axis) = winding_fields(&m.section.winding);
        FlatOutputMapMsg {
            header: Header { stamp: self.stamp, frame_id: self.frame_id.clone() },
            robot: m.robot.clone(),
            generation: self.generation,
            verdict: match v.verdict {
                VerdictKind::Flat => "flat",
                VerdictKind::FlatExcept => "flat_except",
                VerdictKind::Approximate => "approximate",
                VerdictKind::None => "none",
            }
            .into(),
            reason: v.reason.clone(),
            constraint_residual: v.constraint_residual,
            cost: v.cost,
            min_regularity: v.min_regularity,
            singular_fraction: v.singular_set.as_ref().map_or(0.0, |x| x.fraction),
            singular_points: v.singular_set.as_ref().map_or_else(Vec::new, |x| x.points.iter().flat_map(|p| p.0.iter().copied()).collect()),
            singular_min_regularity_elsewhere: v.singular_set.as_ref().map_or(f64::NAN, |x| x.min_regularity_elsewhere),
            singular_median_regularity_elsewhere: v.singular_set.as_ref().map_or(f64::NAN, |x| x.median_regularity_elsewhere),
            error_estimate_position: m.section.error_estimate.as_ref().map_or(f64::NAN, |e| e.position),
            error_estimate_angle: m.section.error_estimate.as_ref().map_or(f64::NAN, |e| e.angle),
            group: m.group.name().into(),
            shape_dimension: m.shape_joint_names().len() as u32,
            shape_joints: m.shape_joint_names(),
            coordinates: m.coordinates.clone(),
            reference_link: m.section.reference_link.clone(),
            winding_turns,
            winding_axis,
            elements: m.section.mesh.elements as u32,
            coefficients: m.section.coefficients.clone(),
            map_json: m.to_json(),
        }
    }

    /// Configurations -> flat outputs; any bad configuration refuses the request.
    pub fn to_flat_output(&self, req: &ToFlatOutputRequest) -> ToFlatOutputResponse {
        let mut resp =
            ToFlatOutputResponse { robot: self.map.robot.clone(), generation: self.generation, frame_id: self.frame_id.clone(), ..Default::default() };
        match self.flat_outputs(req) {
            Ok(p) => {
                resp.success = true;
                resp.message = format!("{} flat output(s) of '{}'", p.len(), self.map.robot);
                resp.flat_outputs = p;
            }
            Err(e) => resp.message = e,
        }
        resp
    }

    fn flat_outputs(&self, req: &ToFlatOutputRequest) -> Result<Vec<Pose>, String> {
        let ev = self.evaluator.as_ref().map_err(Clone::clone)?;
        let ff = ev.bundle.model.has_free_flyer();
        let n = req.configurations.len();
        if ff && req.base_poses.len() != n {
            return Err(format!("this robot has a free-flyer base: base_poses needs one pose per configuration ({n}), got {}", req.base_poses.len()));
        }
        if !ff && !req.base_poses.is_empty() {
            return Err("this robot's base is made of joints: give them in the configurations; base_poses must be empty".into());
        }
        let mut out = Vec::with_capacity(n);
        for (i, js) in req.configurations.iter().enumerate() {
            let joints = named(&js.name, &js.position).map_err(|e| format!("configuration {i}: {e}"))?;
            let base = if ff {
                let p = WorldPose::from(req.base_poses[i]);
                let p = if floating(&ev.bundle.model) { p.unit() } else { p.to_planar().map(|_| p) };
                Some(p.map_err(|e| format!("configuration {i}: base pose: {e}"))?)
            } else {
                None
            };
            let c = ConfigurationInput { base, joints, joint_velocities: None, joint_accelerations: None };
            let q = ev.coordinates(&c).map_err(|e| format!("configuration {i}: {e}"))?;
            let y = ev.served_flat_output(&q).map_err(|e| format!("configuration {i}: {e}"))?;
            out.push(Pose::from(ev.pose(&y)));
        }
        Ok(out)
    }

    /// A flat-output trajectory -> the lifted motion and feed-forward inputs. Request-level
    /// problems refuse the request; point-level problems flag that point only.
    pub fn lift_trajectory(&self, req: &LiftTrajectoryRequest) -> LiftTrajectoryResponse {
        let mut resp = LiftTrajectoryResponse { robot: self.map.robot.clone(), generation: self.generation, ..Default::default() };
        match self.lift(req, &mut resp) {
            Ok(()) => resp.success = true,
            Err(e) => resp.message = e,
        }
        resp
    }

    fn lift(&self, req: &LiftTrajectoryRequest, resp: &mut LiftTrajectoryResponse) -> Result<(), String> {
        let ev = self.evaluator.as_ref().map_err(Clone::clone)?;
        let lifter = Lifter::new(ev, LiftOptions::default()).map_err(|e| e.to_string())?;
        let pts = &req.trajectory.points;
        for (what, v) in [("jerks", req.jerks.len()), ("snaps", req.snaps.len())] {
            if v != 0 && v != pts.len() {
                return Err(format!("{what} has {v} entries: give one per trajectory point ({}) or none", pts.len()));
            }
        }
        let seed = if req.seed.name.is_empty() {
            None
        } else {
            Some(ev.shape_seed(&named(&req.seed.name, &req.seed.position).map_err(|e| format!("seed: {e}"))?).map_err(|e| format!("seed: {e}"))?)
        };
        let group = &ev.bundle.group;
        let lifted = if group.is_planar() { planar_lift(&lifter, req, seed) } else { spatial_lift(&lifter, req, seed) };
        let b = &ev.bundle;
        let m = &b.model;
        let joints = m.joint_coords();
        resp.input_names = b.input_layout().iter().flat_map(|(name, n)| (0..*n).map(move |i| format!("{name}[{i}]"))).collect();
        resp.joint_trajectory.header = Header { stamp: req.trajectory.header.stamp, frame_id: self.frame_id.clone() };
        resp.joint_trajectory.joint_names = joints.iter().map(|&c| m.coord_name(c).to_string()).collect();
        let base_link = match (m.joints.iter().find(|j| j.kind == JointKind::Floating), m.free_flyer_coords()) {
            (Some(j), _) => Some(j.child),
            (None, Some(ff)) => Some(m.joints[m.coords[ff[2]]].child),
            (None, None) => None,
        };
        if let Some(l) = base_link {
            resp.base_trajectory.header = resp.joint_trajectory.header.clone();
            resp.base_trajectory.joint_names = vec![m.links[l].name.clone()];
        }
        let mut ok = 0;
        for (p, (_, r)) in pts.iter().zip(&lifted) {
            let mut jp = JointTrajectoryPoint { time_from_start: p.time_from_start, ..Default::default() };
            let mut bp = MultiDofJointTrajectoryPoint { time_from_start: p.time_from_start, ..Default::default() };
            let lp = match r {
                Err(e) => LiftPoint { ok: false, message: e.clone(), residual: f64::NAN, regularity: f64::NAN, input_residual: f64::NAN, inputs: Vec::new() },
                Ok(s) => {
                    let (inputs, input_residual) = match &s.state {
                        Some(st) => {
                            jp.positions = joints.iter().map(|&c| st.q[c]).collect();
                            jp.velocities = joints.iter().map(|&c| st.qd[m.velocity_index(c)]).collect();
                            jp.accelerations = joints.iter().map(|&c| st.qdd[m.velocity_index(c)]).collect();
                            if let Some((pose, v, a)) = base_motion(m, st) {
                                bp.transforms = vec![Transform::from(pose)];
                                bp.velocities = vec![Twist::from(v)];
                                bp.accelerations = vec![Twist::from(a)];
                            }
                            (st.inputs.clone(), st.input_residual)
                        }
                        None => (Vec::new(), f64::NAN),
                    };
                    if s.ok() {
                        ok += 1;
                    }
                    LiftPoint {
                        ok: s.ok(),
                        message: s.message().unwrap_or_default(),
                        residual: s.residual.unwrap_or(f64::NAN),
                        regularity: s.regularity.unwrap_or(f64::NAN),
                        input_residual,
                        inputs,
                    }
                }
            };
            resp.joint_trajectory.points.push(jp);
            if base_link.is_some() {
                resp.base_trajectory.points.push(bp);
            }
            resp.points.push(lp);
        }
        resp.message = format!("lifted {} point(s) of '{}': {ok} ok, {} flagged", pts.len(), self.map.robot, pts.len() - ok);
        Ok(())
    }
}

/// Whether the robot's base is a spatial free-flyer (a floating joint).
fn floating(m: &Model) -> bool {
    m.joints.iter().any(|j| j.kind == JointKind::Floating)
}

/// The free-flyer base's world pose, world-frame velocity and acceleration in a lifted state
/// (None for a joint base): planar coordinates as they are, a floating joint's body twist turned
/// into the world frame.
fn base_motion(m: &Model, st: &crate::lift::LiftedState) -> Option<(WorldPose, WorldTwist, WorldTwist)> {
    if let Some(pose) = WorldPose::of_floating_base(m, &st.q) {
        let j = m.joints.iter().find(|j| j.kind == JointKind::Floating)?;
        let (v, a) = (&st.qd[j.idx_v..j.idx_v + 6], &st.qdd[j.idx_v..j.idx_v + 6]);
        return Some((pose, WorldTwist::of_body(&pose, v), WorldTwist::of_body_acceleration(&pose, v, a)));
    }
    let ff = m.free_flyer_coords()?;
    Some((WorldPose::planar(ff.map(|c| st.q[c])), WorldTwist::planar(ff.map(|c| st.qd[c])), WorldTwist::planar(ff.map(|c| st.qdd[c]))))
}

/// The given derivatives of point `k` (velocity, acceleration, jerk, snap), each checked finite.
fn point_derivatives(req: &LiftTrajectoryRequest, k: usize) -> Result<[Option<&Twist>; 4], String> {
    let p = &req.trajectory.points[k];
    let given = [p.velocities.first(), p.accelerations.first(), req.jerks.get(k), req.snaps.get(k)];
    for (i, d) in given.iter().enumerate() {
        if d.is_some_and(|tw| !tw.is_finite()) {
            return Err(format!("point {k}: {} is not finite", DERIVATIVE_NAMES[i]));
        }
    }
    Ok(given)
}

const DERIVATIVE_NAMES: [&str; 4] = ["velocity", "acceleration", "jerk", "snap"];

/// The planar lift: poses as (x, z, angle about +y), missing derivatives from a spline.
fn planar_lift(lifter: &Lifter, req: &LiftTrajectoryRequest, seed: Option<Vec<f64>>) -> Vec<(f64, Result<LiftedSample, String>)> {
    let group = &lifter.bundle().group;
    let samples: Vec<Result<PlanSample, String>> = (0..req.trajectory.points.len())
        .map(|k| {
            let p = &req.trajectory.points[k];
            let tr = p.transforms.first().ok_or_else(|| format!("point {k} has no transform"))?;
            let pose = WorldPose::from(*tr);
            if !pose.position.iter().all(|x| x.is_finite()) {
                return Err(format!("point {k}: translation is not finite"));
            }
            let pose = pose.to_flat_output(group).map_err(|e| format!("point {k}: {e}"))?;
            let given = point_derivatives(req, k)?;
            let derivatives = given.map(|d| d.map(|tw| WorldTwist::from(*tw).to_flat_output(group)));
            Ok(PlanSample { t: p.time_from_start.secs(), pose, derivatives })
        })
        .collect();
    lift_plan(lifter, sequence(samples), seed)
}

/// The spatial lift: full poses (unit quaternions; the identity orientation for translation
/// groups) with every world-frame derivative given per point (no spline in 3-D).
fn spatial_lift(lifter: &Lifter, req: &LiftTrajectoryRequest, seed: Option<Vec<f64>>) -> Vec<(f64, Result<LiftedSample, String>)> {
    let rotates = lifter.bundle().group.has_rotation();
    let mut stream = lifter.stream(seed);
    (0..req.trajectory.points.len())
        .map(|k| {
            let p = &req.trajectory.points[k];
            let t = p.time_from_start.secs();
            let sample = (|| {
                let tr = p.transforms.first().ok_or_else(|| format!("point {k} has no transform"))?;
                let mut pose = WorldPose::from(*tr);
                if !rotates {
                    pose.orientation = [0.0, 0.0, 0.0, 1.0];
                }
                let given = point_derivatives(req, k)?;
                let mut d = [WorldTwist { linear: [0.0; 3], angular: [0.0; 3] }; 4];
                for (i, g) in given.iter().enumerate() {
                    let tw = g.ok_or_else(|| {
                        format!("point {k}: the {} is missing: a 3-D flat output needs velocities, accelerations, jerks and snaps at every point (no spline in 3-D)", DERIVATIVE_NAMES[i])
                    })?;
                    d[i] = WorldTwist::from(*tw);
                }
                pose.motion_sample(t, &d).map_err(|e| format!("point {k}: {e}"))
            })();
            (t, sample.map(|s| stream.push_motion(&s)))
        })
        .collect()
}

/// Joint positions by name from parallel arrays; lengths must agree, names must be unique.
fn named(names: &[String], positions: &[f64]) -> Result<BTreeMap<String, f64>, String> {
    if names.len() != positions.len() {
        return Err(format!("{} joint names but {} positions", names.len(), positions.len()));
    }
    let mut out = BTreeMap::new();
    for (n, p) in names.iter().zip(positions) {
        if out.insert(n.clone(), *p).is_some() {
            return Err(format!("joint '{n}' is given twice"));
        }
    }
    Ok(out)
}

/// Request limits (node parameters `max_batch`, `max_lift_points`, `max_reply_bytes`), checked
/// before any work: a request over a limit is refused with the limit named.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Most configurations (and base poses) in one ToFlatOutput request.
    pub max_batch: usize,
    /// Most points (and jerks, snaps) in one LiftTrajectory request.
    pub max_lift_points: usize,
    /// Largest reply, in bytes of its serialized payload (encapsulation and request header
    /// included); a bigger answer is replaced by a refusal naming this limit.
    pub max_reply_bytes: usize,
}

/// The documented maximum reply size (the default of `max_reply_bytes`): 64 MiB.
pub const MAX_REPLY_BYTES: usize = 64 << 20;

impl Default for Limits {
    fn default() -> Limits {
        Limits { max_batch: 100_000, max_lift_points: 20_000, max_reply_bytes: MAX_REPLY_BYTES }
    }
}

impl Limits {
    /// From the node parameters; a bad value is an error naming the parameter.
    pub fn from_params(ros: &super::args::RosArgs, node: &str) -> Result<Limits, String> {
        use super::args::ParamValue;
        let mut l = Limits::default();
        for (name, slot, max) in [
            ("max_batch", &mut l.max_batch, 100_000_000usize),
            ("max_lift_points", &mut l.max_lift_points, 10_000_000),
            ("max_reply_bytes", &mut l.max_reply_bytes, 1 << 31),
        ] {
            match ros.param(node, name) {
                None => {}
                Some(ParamValue::Integer(v)) if *v >= 1 && (*v as u64) <= max as u64 => *slot = *v as usize,
                Some(other) => return Err(format!("parameter `{name}` must be an integer in 1..={max}, got {other:?}")),
            }
        }
        Ok(l)
    }
}

/// A request as it arrived: decoded, or why its payload is not a valid request. Its
/// deserialization never fails, so that ros2-client still hands over the request id (the header
/// before the payload) and the request can be answered with the reason.
#[derive(Clone, Debug, PartialEq)]
pub enum Decoded<R> {
    Request(R),
    Undecodable(String),
}

impl<'de, R: serde::de::DeserializeOwned> serde::Deserialize<'de> for Decoded<R> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        // Truncated payloads, sequence counts past the end, invalid UTF-8, bad booleans: the
        // deserializer's error becomes the reason (serde's sequence visitors cap preallocation,
        // so a huge count costs nothing before the data runs out).
        Ok(match R::deserialize(d) {
            Ok(r) => Decoded::Request(r),
            Err(e) => Decoded::Undecodable(e.to_string()),
        })
    }
}

impl<R: serde::Serialize> serde::Serialize for Decoded<R> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Decoded::Request(r) => r.serialize(s),
            Decoded::Undecodable(e) => Err(serde::ser::Error::custom(format!("undecodable request: {e}"))),
        }
    }
}

impl<R: ros2_client::Message> ros2_client::Message for Decoded<R> {}

/// What a service needs to refuse a request before any work.
pub trait ServiceRequest: Sized {
    /// The limit this request exceeds, as the refusal message.
    fn over_limit(&self, limits: &Limits) -> Option<String>;
}

impl ServiceRequest for ToFlatOutputRequest {
    fn over_limit(&self, l: &Limits) -> Option<String> {
        let (c, b) = (self.configurations.len(), self.base_poses.len());
        (c > l.max_batch || b > l.max_batch)
            .then(|| format!("{c} configuration(s) and {} base pose(s): over the limit max_batch = {} (node parameter); split the batch", b, l.max_batch))
    }
}

impl ServiceRequest for LiftTrajectoryRequest {
    fn over_limit(&self, l: &Limits) -> Option<String> {
        let n = [self.trajectory.points.len(), self.jerks.len(), self.snaps.len()].into_iter().max().unwrap_or(0);
        (n > l.max_lift_points)
            .then(|| format!("{n} trajectory point(s): over the limit max_lift_points = {} (node parameter); split the trajectory", l.max_lift_points))
    }
}

/// A reply that says no.
pub trait ServiceReply: serde::Serialize {
    fn refusal(message: String) -> Self;
    fn message(&self) -> &str;
}

impl ServiceReply for ToFlatOutputResponse {
    fn refusal(message: String) -> Self {
        ToFlatOutputResponse { message, ..Default::default() }
    }
    fn message(&self) -> &str {
        &self.message
    }
}

impl ServiceReply for LiftTrajectoryResponse {
    fn refusal(message: String) -> Self {
        LiftTrajectoryResponse { message, ..Default::default() }
    }
    fn message(&self) -> &str {
        &self.message
    }
}

/// The request to work on, or the refusal to send at once (undecodable or over a limit).
pub fn admit<Req: ServiceRequest, Resp: ServiceReply>(req: Decoded<Req>, limits: &Limits) -> Result<Req, Resp> {
    match req {
        Decoded::Undecodable(e) => Err(Resp::refusal(format!("undecodable request: {e}"))),
        Decoded::Request(r) => match r.over_limit(limits) {
            Some(why) => Err(Resp::refusal(why)),
            None => Ok(r),
        },
    }
}

/// Octets of `resp` as sent: 4 of encapsulation, 16 of Cyclone request header, the CDR payload.
pub fn reply_bytes<Resp: serde::Serialize>(resp: &Resp) -> Result<usize, String> {
    struct Count(usize);
    impl std::io::Write for Count {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0 += b.len();
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let mut n = Count(0);
    // the header is 16 octets (8-aligned), so the payload's padding is the same after it
    rustdds::serialization::to_writer_with_rep_id(&mut n, resp, rustdds::RepresentationIdentifier::CDR_LE).map_err(|e| e.to_string())?;
    Ok(4 + 16 + n.0)
}

/// `resp`, or a refusal naming `max_reply_bytes` when it would be bigger (or cannot be encoded).
pub fn fit_reply<Resp: ServiceReply>(resp: Resp, limits: &Limits) -> Resp {
    match reply_bytes(&resp) {
        Ok(n) if n <= limits.max_reply_bytes => resp,
        Ok(n) => Resp::refusal(format!(
            "the reply would be {n} bytes: over the limit max_reply_bytes = {} (node parameter); ask for less per request",
            limits.max_reply_bytes
        )),
        Err(e) => Resp::refusal(format!("the reply cannot be encoded: {e}")),
    }
}

/// At most one log line per `every` for a kind of event, with the count of those not logged.
#[derive(Debug)]
pub struct LogLimiter {
    every: std::time::Duration,
    last: Option<std::time::Instant>,
    suppressed: u64,
}

impl LogLimiter {
    pub fn new(every: std::time::Duration) -> LogLimiter {
        LogLimiter { every, last: None, suppressed: 0 }
    }

    /// `Some(number not logged since the last line)` if a line may be logged at `now`.
    pub fn allow(&mut self, now: std::time::Instant) -> Option<u64> {
        match self.last {
            Some(t) if now.duration_since(t) < self.every => {
                self.suppressed += 1;
                None
            }
            _ => {
                self.last = Some(now);
                Some(std::mem::take(&mut self.suppressed))
            }
        }
    }
}
